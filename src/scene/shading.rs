//! What shading reads of a scene, in lanes: the surface point each lane's hit names, and
//! the materials there. One record per primitive and per material, gathered lane by lane.

use crate::bsdf::{Bsdf, MaterialParams};
use crate::lanes::{F, I, Int, Lanes, M, Mask, Real, V, V3, lanes};
use crate::offset::{OFFSET_EPS, PointErr, PointErrs, bound};

use super::Scene;

/// A primitive as a hit reads it.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PrimRecord {
    /// The centre of a sphere, a point of a plane.
    point: [f32; 3],
    /// The normal of a plane.
    normal: [f32; 3],
    /// `1 / radius` of a sphere.
    inv_radius: f32,
    plane: bool,
    /// A sphere's offset-bound constants.
    err: PointErr,
    /// The light the primitive is (-1: none).
    light: i32,
    material: i32,
}

impl PrimRecord {
    pub(super) fn sphere(
        c: glam::Vec3,
        inv_radius: f32,
        err: PointErr,
        light: i32,
        material: i32,
    ) -> Self {
        PrimRecord {
            point: c.to_array(),
            inv_radius,
            err,
            light,
            material,
            ..Default::default()
        }
    }

    pub(super) fn plane(p: glam::Vec3, n: glam::Vec3, material: i32) -> Self {
        PrimRecord {
            point: p.to_array(),
            normal: n.to_array(),
            plane: true,
            light: -1,
            material,
            ..Default::default()
        }
    }
}

/// Surface points of hits, one a lane.
#[derive(Clone, Copy, Debug)]
pub struct Hits<L: Lanes> {
    pub x: V<L>,
    /// Geometric unit normal (outward for spheres, as given for planes).
    pub n: V<L>,
    /// Offset along `n` that puts a point safely on one side of the surface as the kernels
    /// compute it ([`crate::offset`]).
    pub err: F<L>,
    /// The light each point lies on, or -1.
    pub light: I<L>,
    pub material: I<L>,
}

/// The largest magnitude of a vector's components.
#[inline(always)]
fn max_abs<L: Lanes>(v: V<L>) -> F<L> {
    v.abs().max_element()
}

impl Scene {
    /// The hits of primitives `prim` at `t` along `o + t d`: the points, their normals and
    /// offset bounds. On a sphere the kernels' `t` already puts `o + t d` within the bound
    /// of the surface (near the anchor, for huge spheres: `kernels/tests/precision.rs`), so
    /// the point is not reprojected, and the normal needs no square root; on a plane the
    /// point is projected onto the plane, whose bound is then small.
    #[inline(always)]
    pub fn hits<L: Lanes>(&self, prim: I<L>, o: V<L>, d: V<L>, t: F<L>) -> Hits<L> {
        let r = |l: usize| &self.prims[prim.lane(l) as usize];
        let field = |f: fn(&PrimRecord) -> f32| lanes::<L>(|l| f(r(l)));
        let flag = |f: fn(&PrimRecord) -> bool| {
            let mut bits = 0;
            for l in 0..L::N {
                bits |= (f(r(l)) as u32) << l;
            }
            M::<L>::from_bitmask(bits)
        };
        let p = V3::new(
            field(|r| r.point[0]),
            field(|r| r.point[1]),
            field(|r| r.point[2]),
        );
        let x0 = o + d * t;
        let plane = flag(|r| r.plane);
        let sphere = !plane;
        let (mut x, mut n, mut err) = (x0, V3::zero(), F::<L>::zero());
        if sphere.any() {
            n = (x0 - p) * field(|r| r.inv_radius);
            err = bound::<L>(&PointErrs::gather(|l| &r(l).err), x0);
        }
        if plane.any() {
            let np = V3::new(
                field(|r| r.normal[0]),
                field(|r| r.normal[1]),
                field(|r| r.normal[2]),
            );
            let xp = x0 - np * (x0 - p).dot(np);
            let ep = F::<L>::splat(OFFSET_EPS) * (max_abs::<L>(xp) + max_abs::<L>(p));
            x = V3::select(plane, xp, x);
            n = V3::select(plane, np, n);
            err = F::<L>::select(plane, ep, err);
        }
        Hits {
            x,
            n,
            err,
            light: I::<L>::from_fn(|l| r(l).light),
            material: I::<L>::from_fn(|l| r(l).material),
        }
    }

    /// The BSDFs of materials `ids`.
    #[inline(always)]
    pub fn bsdfs<L: Lanes>(&self, ids: I<L>) -> Bsdf<L> {
        Bsdf::gather(&self.material_params, ids)
    }

    /// The parameter records of the materials, by index.
    pub fn material_params(&self) -> &[MaterialParams] {
        &self.material_params
    }
}
