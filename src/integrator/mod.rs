//! Integrators, each written once over the [`crate::tracer::Tracer`] seam.

pub mod mis;
pub mod pt;

use glam::Vec3;
use neumann_kernels::Ray;

/// A ray leaving surface point `x` (normal `n`, offset bound `err`) in direction `dir`
/// (unit): the origin is pushed off the surface by `err` to the side `dir` goes.
#[inline]
pub fn spawn(x: Vec3, n: Vec3, err: f32, dir: Vec3) -> Ray {
    let side = if dir.dot(n) >= 0.0 { err } else { -err };
    Ray::new(x + n * side, dir, 0.0, f32::INFINITY)
}

/// A shadow ray from surface point `x` to the point `y` whose own offset bound is `err_y`:
/// it ends `err_y` before `y`, exactly, never at a fraction of its length. `None` when the
/// two points are closer than their bounds.
#[inline]
pub fn shadow_ray(x: Vec3, n: Vec3, err: f32, y: Vec3, err_y: f32) -> Option<Ray> {
    let side = if (y - x).dot(n) >= 0.0 { err } else { -err };
    let o = x + n * side;
    let d = y - o;
    let dist = d.length();
    let tmax = dist - err_y;
    if !(tmax > 0.0) {
        return None;
    }
    Some(Ray::new(o, d / dist, 0.0, tmax))
}

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RayCounts {
    pub camera: u64,
    pub bounce: u64,
    pub shadow: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.camera + self.bounce + self.shadow
    }

    pub fn add(&mut self, o: &RayCounts) {
        self.camera += o.camera;
        self.bounce += o.bounce;
        self.shadow += o.shadow;
    }
}
