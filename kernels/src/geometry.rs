//! A scene's geometry: a sphere list and a plane list, one id space (spheres first).

use glam::{DVec3, Vec3};
use wide::f32x8;

use crate::plane::Planes;
use crate::ray::{Hit, Hit8, Ray, Ray8};
use crate::sphere::Spheres;

/// Which primitive a hit id names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prim {
    Sphere(usize),
    Plane(usize),
}

/// How the spheres are searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accel {
    /// Every ray against every sphere, eight at a time.
    Flat,
    /// A bounding volume hierarchy (see [`crate::bvh`]).
    Bvh,
    /// The hierarchy from [`Accel::CROSSOVER`] compact spheres up, the flat list below.
    Auto,
}

impl Accel {
    /// Compact spheres from which [`Accel::Auto`] builds a hierarchy: between where it
    /// starts to pay for coherent packets (about 55 spheres) and for random ones (about
    /// 256), since a render traces both (`neumann bench --accel flat,bvh`,
    /// docs/results.md).
    pub const CROSSOVER: usize = 128;

    pub fn name(self) -> &'static str {
        match self {
            Accel::Flat => "flat",
            Accel::Bvh => "bvh",
            Accel::Auto => "auto",
        }
    }
}

/// Spheres and planes in one id space: sphere `i` has id `i`, plane `j` has id
/// `spheres().len() + j`. The pushes keep that order (every sphere before the first plane),
/// so an id never changes once given. On an exact tie in `t` the smaller id wins in every
/// kernel, whatever order primitives are visited in.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    spheres: Spheres,
    planes: Planes,
}

impl Geometry {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sphere (see [`Spheres::push`]) and returns its id.
    ///
    /// # Panics
    /// If a plane was added before: the planes' ids would shift.
    pub fn push_sphere(&mut self, centre: Vec3, radius: f32, hint: Vec3) -> u32 {
        self.push_sphere_f64(centre.as_dvec3(), radius as f64, hint.as_dvec3())
    }

    /// Adds a sphere given in f64 (see [`Spheres::push_f64`]) and returns its id.
    ///
    /// # Panics
    /// If a plane was added before: the planes' ids would shift.
    pub fn push_sphere_f64(&mut self, centre: DVec3, radius: f64, hint: DVec3) -> u32 {
        assert!(
            self.planes.is_empty(),
            "spheres are added before planes (sphere ids come first)"
        );
        self.spheres.push_f64(centre, radius, hint) as u32
    }

    /// Adds a plane (see [`Planes::push`]) and returns its id.
    pub fn push_plane(&mut self, point: Vec3, normal: Vec3) -> u32 {
        self.plane_base() + self.planes.push(point, normal) as u32
    }

    /// Searches the spheres as `accel` says ([`Accel::Auto`] decides by the number of
    /// compact spheres) and returns the choice made, `Flat` or `Bvh`. Answers are the same
    /// either way, bit for bit. Adding a sphere afterwards drops a hierarchy.
    pub fn set_accel(&mut self, accel: Accel) -> Accel {
        let bvh = match accel {
            Accel::Flat => false,
            Accel::Bvh => true,
            Accel::Auto => self.spheres.compact_len() >= Accel::CROSSOVER,
        };
        if bvh {
            self.spheres.build_bvh();
        } else {
            self.spheres.drop_bvh();
        }
        self.accel()
    }

    /// How the spheres are searched now: `Bvh` if a hierarchy is built, else `Flat`.
    pub fn accel(&self) -> Accel {
        if self.spheres.bvh().is_some() {
            Accel::Bvh
        } else {
            Accel::Flat
        }
    }

    /// The spheres: sphere `i` has id `i`.
    #[inline]
    pub fn spheres(&self) -> &Spheres {
        &self.spheres
    }

    /// The planes: plane `j` has id `spheres().len() + j`.
    #[inline]
    pub fn planes(&self) -> &Planes {
        &self.planes
    }

    /// Number of primitives.
    pub fn len(&self) -> usize {
        self.spheres.len() + self.planes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Decodes a hit id.
    #[inline]
    pub fn prim(&self, id: u32) -> Prim {
        let id = id as usize;
        if id < self.spheres.len() {
            Prim::Sphere(id)
        } else {
            Prim::Plane(id - self.spheres.len())
        }
    }

    fn plane_base(&self) -> u32 {
        self.spheres.len() as u32
    }

    /// Closest hit of one ray (scalar reference).
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Hit {
        let mut hit = Hit::none(ray.tmax);
        self.spheres.intersect(ray, &mut hit);
        self.planes.intersect(ray, &mut hit, self.plane_base());
        hit
    }

    /// Whether anything is hit in `(tmin, tmax)` (scalar reference).
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.spheres.occluded(ray) || self.planes.occluded(ray)
    }

    /// Closest hits of a packet of eight rays.
    #[inline]
    pub fn intersect8(&self, rays: &Ray8) -> Hit8 {
        let mut hit = Hit8::none(rays);
        self.spheres.intersect8(rays, &mut hit);
        self.planes.intersect8(rays, &mut hit, self.plane_base());
        hit
    }

    /// Occlusion of a packet of eight rays, as a lane mask (all bits set = blocked).
    /// Inactive lanes are never blocked.
    #[inline]
    pub fn occluded8(&self, rays: &Ray8) -> f32x8 {
        let mut blocked = f32x8::ZERO;
        // Lanes that can never be blocked: inactive, or an empty / NaN interval.
        let settled = !(rays.active & rays.tmin.simd_lt(rays.tmax));
        self.spheres.occluded8(rays, &mut blocked, settled);
        self.planes.occluded8(rays, &mut blocked, settled);
        blocked & rays.active
    }

    /// Closest hit of one ray, eight primitives per step.
    #[inline]
    pub fn intersect_wide(&self, ray: &Ray) -> Hit {
        let mut hit = Hit::none(ray.tmax);
        self.spheres.intersect_wide(ray, &mut hit);
        self.planes.intersect_wide(ray, &mut hit, self.plane_base());
        hit
    }

    /// Occlusion of one ray, eight primitives per step.
    #[inline]
    pub fn occluded_wide(&self, ray: &Ray) -> bool {
        self.spheres.occluded_wide(ray) || self.planes.occluded_wide(ray)
    }

    /// Geometric normal of primitive `id` at point `x` (unit length; outward for spheres).
    pub fn normal(&self, id: u32, x: Vec3) -> Vec3 {
        match self.prim(id) {
            Prim::Sphere(i) => (x - self.spheres.centre(i)) / self.spheres.radius(i),
            Prim::Plane(j) => self.planes.normal(j),
        }
    }
}
