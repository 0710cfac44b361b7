//! What shading reads of a scene, in lanes: the surface point each lane's hit names, and
//! the materials there. Records per primitive and per material, each gathered whole.

use crate::bsdf::{Bsdf, MaterialParams};
use crate::lanes::{Bits, F, I, Int, Lanes, Mask, Real, Row, V, V3, rows};
use crate::offset::{OFFSET_EPS, PointErr, PointErrs, bound};

use super::Scene;

/// A primitive as a hit reads it: two records of eight words ([`Row`]), each gathered
/// whole. The first: the centre of a sphere or a point of a plane, `1 / radius` of a
/// sphere, the flags ([`PLANE`], [`ANCHORED`]), the light the primitive is (-1: none), its
/// material, and a sphere's offset-bound constant `k0`; the second: a sphere's offset-bound
/// anchor and `k1` ([`PointErr`]), or the normal of a plane.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PrimRecord {
    head: Row,
    tail: Row,
}

/// Where [`PrimRecord`] keeps each word: in the head, then in the tail.
const POINT: usize = 0;
const INV_RADIUS: usize = 3;
const FLAGS: usize = 4;
const LIGHT: usize = 5;
const MATERIAL: usize = 6;
const K0: usize = 7;
const ANCHOR_OR_NORMAL: usize = 0;
const K1: usize = 3;

/// Flag: the primitive is a plane.
const PLANE: i32 = 1;
/// Flag: a sphere's offset bound is anchored at its surface ([`PointErr`]).
const ANCHORED: i32 = 2;

impl PrimRecord {
    fn new(point: glam::Vec3, v: glam::Vec3, flags: i32, ids: (i32, i32)) -> Self {
        let mut r = PrimRecord::default();
        r.head.0[POINT..POINT + 3].copy_from_slice(&point.to_array());
        r.head.set_int(FLAGS, flags);
        r.head.set_int(LIGHT, ids.0);
        r.head.set_int(MATERIAL, ids.1);
        r.tail.0[ANCHOR_OR_NORMAL..ANCHOR_OR_NORMAL + 3].copy_from_slice(&v.to_array());
        r
    }

    pub(super) fn sphere(
        c: glam::Vec3,
        inv_radius: f32,
        err: PointErr,
        light: i32,
        material: i32,
    ) -> Self {
        let flags = if err.surface_anchor { ANCHORED } else { 0 };
        let mut r = PrimRecord::new(c, err.anchor, flags, (light, material));
        r.head.0[INV_RADIUS] = inv_radius;
        r.head.0[K0] = err.k0;
        r.tail.0[K1] = err.k1;
        r
    }

    pub(super) fn plane(p: glam::Vec3, n: glam::Vec3, material: i32) -> Self {
        PrimRecord::new(p, n, PLANE, (-1, material))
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
        let (head, tail) = (rows::<L>(|l| &r(l).head), rows::<L>(|l| &r(l).tail));
        let word = |k: usize| head[k].to_bits();
        let flag = |f: i32| (word(FLAGS) & I::<L>::splat(f)).eq(I::<L>::splat(f));
        let p = V3::new(head[POINT], head[POINT + 1], head[POINT + 2]);
        let v = V3::new(
            tail[ANCHOR_OR_NORMAL],
            tail[ANCHOR_OR_NORMAL + 1],
            tail[ANCHOR_OR_NORMAL + 2],
        );
        let x0 = o + d * t;
        let plane = flag(PLANE);
        let sphere = !plane;
        let (mut x, mut n, mut err) = (x0, V3::zero(), F::<L>::zero());
        if sphere.any() {
            n = (x0 - p) * head[INV_RADIUS];
            let e = PointErrs {
                anchored: flag(ANCHORED),
                anchor: v,
                k0: head[K0],
                k1: tail[K1],
            };
            err = bound::<L>(&e, x0);
        }
        if plane.any() {
            let xp = x0 - v * (x0 - p).dot(v);
            let ep = F::<L>::splat(OFFSET_EPS) * (max_abs::<L>(xp) + max_abs::<L>(p));
            x = V3::select(plane, xp, x);
            n = V3::select(plane, v, n);
            err = F::<L>::select(plane, ep, err);
        }
        Hits {
            x,
            n,
            err,
            light: word(LIGHT),
            material: word(MATERIAL),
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
