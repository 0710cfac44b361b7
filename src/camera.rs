//! The pinhole camera, with an optional near plane where primary rays start.

use crate::num::positive64;
use glam::{DVec3, Vec3};

use crate::lanes::{Bits, D, F, I, Lanes, M, Real, V, V3, VD, narrow3, widen3};
use crate::spawn::{Rays, offset};

/// A pinhole camera. Primary rays start on the near plane (`near` along the view direction,
/// perpendicular to it), which is how smallpt starts its rays 140 units in front of the eye.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov: f64,
    pub near: f64,
    pub width: u32,
    pub height: u32,
    tan_half: f64,
    /// Pixels per unit of `right·v / forward·v` (horizontal) and `up·v / forward·v`.
    px_per_x: f64,
    px_per_y: f64,
    /// f32 copies for primary rays: eye, and the image-plane vectors scaled so that
    /// `d = f + rx·x + uy·y` for pixel coordinates (x, y).
    f32_eye: Vec3,
    f32_base: Vec3,
    f32_dx: Vec3,
    f32_dy: Vec3,
    f32_near: f32,
}

impl Camera {
    /// `forward` and `up` need not be unit or orthogonal (validated non-parallel).
    pub fn new(
        eye: DVec3,
        forward: DVec3,
        up: DVec3,
        fov: f64,
        near: f64,
        width: u32,
        height: u32,
    ) -> Camera {
        let forward = forward.normalize();
        let right = forward.cross(up).normalize();
        let up = right.cross(forward);
        let tan_half = (fov.to_radians() * 0.5).tan();
        let aspect = width as f64 / height as f64;
        // d = forward + right·sx + up·sy with sx = (2x/W - 1)·t·aspect, sy = (1 - 2y/H)·t.
        let dx = right * (2.0 * tan_half * aspect / width as f64);
        let dy = up * (-2.0 * tan_half / height as f64);
        let base = forward - right * (tan_half * aspect) + up * tan_half;
        Camera {
            eye,
            forward,
            right,
            up,
            fov,
            near,
            width,
            height,
            tan_half,
            px_per_x: width as f64 / (2.0 * tan_half * aspect),
            px_per_y: height as f64 / (2.0 * tan_half),
            f32_eye: eye.as_vec3(),
            f32_base: base.as_vec3(),
            f32_dx: dx.as_vec3(),
            f32_dy: dy.as_vec3(),
            f32_near: near as f32,
        }
    }

    pub fn resized(&self, width: u32, height: u32) -> Camera {
        Camera::new(
            self.eye,
            self.forward,
            self.up,
            self.fov,
            self.near,
            width,
            height,
        )
    }

    /// Where the central primary ray starts.
    pub fn start_point(&self) -> DVec3 {
        self.eye + self.forward * self.near
    }

    /// What [`Camera::ray`] computes with, in f32: the eye, the ray toward pixel (0, 0),
    /// the steps per pixel along x and y, and the near distance.
    pub fn f32_frame(&self) -> (Vec3, Vec3, Vec3, Vec3, f32) {
        (
            self.f32_eye,
            self.f32_base,
            self.f32_dx,
            self.f32_dy,
            self.f32_near,
        )
    }

    /// The primary ray through image position `(x, y)` in pixels (`(0, 0)` is the top-left
    /// corner of the image): its origin on the near plane and its unit direction.
    #[inline]
    pub fn ray(&self, x: f32, y: f32) -> (Vec3, Vec3) {
        let d = self.f32_base + self.f32_dx * x + self.f32_dy * y;
        // d·forward = 1, so eye + d·near lies on the near plane.
        let origin = self.f32_eye + d * self.f32_near;
        (origin, d.normalize())
    }

    /// The image position `(x, y)` that offset `v` from the eye projects to, and the depth
    /// `v·forward` (so `cos = depth / |v|`); `None` behind the eye or off the image. One
    /// division: `v` need not be unit.
    #[inline]
    pub fn project(&self, v: DVec3) -> Option<(f64, f64, f64)> {
        let depth = v.dot(self.forward);
        if !positive64(depth) {
            return None;
        }
        let inv = 1.0 / depth;
        let (w, h) = (self.width as f64, self.height as f64);
        let x = v.dot(self.right) * inv * self.px_per_x + 0.5 * w;
        let y = 0.5 * h - v.dot(self.up) * inv * self.px_per_y;
        if !(x >= 0.0 && y >= 0.0 && x < w && y < h) {
            return None;
        }
        Some((x, y, depth))
    }

    /// Pixels per unit of `right·v / forward·v` and of `up·v / forward·v` (as
    /// [`Camera::project`] uses them).
    pub fn px_per(&self) -> (f64, f64) {
        (self.px_per_x, self.px_per_y)
    }

    /// Half the width and height of the near-plane rectangle where primary rays start.
    fn near_half_extents(&self) -> (f64, f64) {
        let aspect = self.width as f64 / self.height as f64;
        let half_h = self.near * self.tan_half;
        (half_h * aspect, half_h)
    }

    /// Whether every primary ray starts outside the sphere at `c` of radius `r` (by a
    /// relative margin of 1e-3): the closest point of the near-plane rectangle where they
    /// start (the eye, for `near = 0`) lies outside it.
    pub fn starts_outside(&self, c: DVec3, r: f64) -> bool {
        let (half_w, half_h) = self.near_half_extents();
        let centre = self.start_point();
        let q = c - centre;
        let a = q.dot(self.right).clamp(-half_w, half_w);
        let b = q.dot(self.up).clamp(-half_h, half_h);
        let closest = centre + self.right * a + self.up * b;
        (c - closest).length() > r * (1.0 + 1e-3)
    }

    /// Whether every primary ray starts strictly in front of the plane `n · y = offset`
    /// (by a relative margin of 1e-5): every corner of the near-plane rectangle (the eye,
    /// for `near = 0`) does.
    pub fn starts_in_front_of(&self, n: DVec3, offset: f64) -> bool {
        let (half_w, half_h) = self.near_half_extents();
        let centre = self.start_point();
        [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
            .iter()
            .all(|&(a, b)| {
                let y = centre + self.right * (a * half_w) + self.up * (b * half_h);
                n.dot(y) - offset > 1e-5 * (y.abs().max_element() + offset.abs())
            })
    }

    /// Area of the image plane at unit distance from the eye.
    pub fn image_plane_area(&self) -> f64 {
        let aspect = self.width as f64 / self.height as f64;
        4.0 * self.tan_half * self.tan_half * aspect
    }
}

/// An image position: pixel `(ix, iy)` (possibly just off the image) and the position
/// within it, `(fx, fy)` in [0, 1].
#[derive(Clone, Copy, Debug, Default)]
pub struct Raster<L: Lanes> {
    pub ix: I<L>,
    pub iy: I<L>,
    pub fx: F<L>,
    pub fy: F<L>,
}

/// Where [`Camera::see`] clamps the pixel coordinates of points far off the image.
const OFF_IMAGE: f64 = (1 << 20) as f64;

/// Points as the camera sees them ([`Camera::see`]).
#[derive(Clone, Copy, Debug)]
pub struct Seen<L: Lanes> {
    /// Lanes whose point projects into the image, beyond the near plane, with a shadow ray
    /// of positive length.
    pub ok: M<L>,
    /// Where in the image it projects to.
    pub raster: Raster<L>,
    /// From the point (pushed off its surface) to the eye, ending at the near plane.
    pub ray: Rays<L>,
    /// Squared distance from the eye, cosine at the camera, unit direction toward the eye.
    pub dist2: F<L>,
    pub cos_cam: F<L>,
    pub to_eye: V<L>,
}

impl Camera {
    /// Primary rays through image positions `(x, y)` in pixels: their origins on the near
    /// plane, their unit directions, and the cosines to the view axis.
    #[inline(always)]
    pub fn rays<L: Lanes>(&self, x: F<L>, y: F<L>) -> (V<L>, V<L>, F<L>) {
        let v = |v: Vec3| V3::broadcast(v.x, v.y, v.z);
        let d = v(self.f32_base) + v(self.f32_dx) * x + v(self.f32_dy) * y;
        // d·forward = 1, so eye + d·near lies on the near plane.
        let origin = v(self.f32_eye) + d * F::<L>::splat(self.f32_near);
        let d = d.normalize();
        (origin, d, d.dot(v(self.forward.as_vec3())))
    }

    /// The image-normalised density per steradian of a primary ray at `cos` to the view
    /// axis: `1 / (A cos³θ)`, `A` the image-plane area at unit distance.
    #[inline(always)]
    pub fn pdf_w<L: Lanes>(&self, cos: F<L>) -> F<L> {
        F::<L>::one() / (F::<L>::splat(self.image_plane_area() as f32) * cos * cos * cos)
    }

    /// Surface points `x` (normal `n`, offset bound `err`) as the camera sees them: where
    /// each projects to (in the image, or within `margin` pixels of its edge), and the
    /// shadow ray toward the eye. The ray runs from `x`,
    /// pushed off its surface toward the eye, aimed at the eye from there (aimed from `x`,
    /// it would pass the eye by up to the offset and cross a surface through the eye before
    /// reaching it), and stops at the near plane, where camera rays start: geometry
    /// between the near plane and the eye is invisible to the camera. It ends the origin's
    /// offset bound short of that.
    #[inline(always)]
    pub fn see<L: Lanes>(&self, x: V<L>, n: V<L>, err: F<L>, margin: f64) -> Seen<L> {
        let dv = |v: DVec3| V3::broadcast(v.x, v.y, v.z);
        let (eye, fw) = (dv(self.eye), dv(self.forward));
        let (zero, one) = (D::<L>::zero(), D::<L>::one());
        let v = widen3::<L>(x) - eye;
        // Camera::project, in lanes.
        let depth = v.dot(fw);
        let inv = one / depth;
        let (w, h) = (self.width as f64, self.height as f64);
        let px =
            v.dot(dv(self.right)) * inv * D::<L>::splat(self.px_per_x) + D::<L>::splat(0.5 * w);
        let py = D::<L>::splat(0.5 * h) - v.dot(dv(self.up)) * inv * D::<L>::splat(self.px_per_y);
        let (lo, mw, mh) = (
            D::<L>::splat(-margin),
            D::<L>::splat(w + margin),
            D::<L>::splat(h + margin),
        );
        let in_image = depth.gt(zero) & px.ge(lo) & py.ge(lo) & px.lt(mw) & py.lt(mh);
        let beyond_near = !depth.le(D::<L>::splat(self.near));
        let d2 = v.length_squared();
        let inv_d = one / d2.sqrt();
        let to_eye = narrow3::<L>(-v * inv_d);
        let o = offset::<L>(x, n, err, to_eye);
        let to_o: VD<L> = eye - widen3::<L>(o);
        let dist_o = to_o.length();
        let depth_o = -to_o.dot(fw);
        let tmax = L::narrow(dist_o - D::<L>::splat(self.near) * dist_o / depth_o) - err;
        // The pixel and the position in it, in lanes. Lanes far off the image (never
        // splatted: not `ok`) are clamped to ±2²⁰ first, so that every width converts them
        // alike; an image position below w + margin always floors below 2²⁰.
        let big = D::<L>::splat(OFF_IMAGE);
        let cell = |v: D<L>| L::narrow(v.floor().max(-big).min(big)).to_int_exact();
        let raster = Raster {
            ix: cell(px),
            iy: cell(py),
            fx: L::narrow(px - px.floor()),
            fy: L::narrow(py - py.floor()),
        };
        Seen {
            ok: L::mask_to_f(in_image & beyond_near) & tmax.gt(F::<L>::zero()),
            raster,
            ray: Rays {
                o,
                d: narrow3::<L>(to_o / dist_o),
                tmax,
            },
            dist2: L::narrow(d2),
            cos_cam: L::narrow(depth * inv_d),
            to_eye,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_start_on_the_near_plane_and_project_back() {
        let c = Camera::new(
            DVec3::new(50.0, 52.0, 295.6),
            DVec3::new(0.0, -0.042612, -1.0),
            DVec3::Y,
            28.8,
            140.0,
            256,
            192,
        );
        for (x, y) in [(0.5, 0.5), (128.0, 96.0), (255.5, 191.5), (10.25, 170.0)] {
            let (o, d) = c.ray(x, y);
            let along = (o.as_dvec3() - c.eye).dot(c.forward);
            assert!((along - 140.0).abs() < 1e-3, "{along}");
            assert!((d.length() - 1.0).abs() < 1e-6);
            let (px, py, _) = c.project(d.as_dvec3()).unwrap();
            assert!((px - x as f64).abs() < 1e-3 && (py - y as f64).abs() < 1e-3);
        }
        // The centre ray looks along the view direction.
        let (_, d) = c.ray(128.0, 96.0);
        assert!(d.as_dvec3().dot(c.forward) > 1.0 - 1e-9);
    }
}
