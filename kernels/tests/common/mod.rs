//! Seeded scene and ray generators shared by the kernel tests.
#![allow(dead_code)]

use neumann_kernels::{Geometry, Ray, Vec3};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

pub struct Gen(Xoshiro256PlusPlus);

impl Gen {
    pub fn new(seed: u64) -> Self {
        Gen(Xoshiro256PlusPlus::seed_from_u64(seed))
    }
    /// Uniform in [0, 1).
    pub fn f(&mut self) -> f32 {
        (self.0.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
    pub fn f64(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.0.next_u64() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f32) -> bool {
        self.f() < p
    }
    /// Log-uniform in [lo, hi].
    pub fn log(&mut self, lo: f32, hi: f32) -> f32 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.f()).exp()
    }
    pub fn in_box(&mut self, half: f32) -> Vec3 {
        Vec3::new(
            self.range(-half, half),
            self.range(-half, half),
            self.range(-half, half),
        )
    }
    /// Uniform on the unit sphere.
    pub fn dir(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }
    pub fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len())]
    }
}

/// A random scene: ordinary spheres in a box, and (depending on the draw) huge spheres used
/// as walls, tiny spheres, planes with random orientations, and an offset of up to 1e6 for
/// the whole scene.
pub fn random_scene(g: &mut Gen) -> (Geometry, Vec3, f32) {
    let offset = if g.chance(0.2) {
        g.in_box(1.0) * g.pick(&[1e3, 1e5, 1e6])
    } else {
        Vec3::ZERO
    };
    let half = g.pick(&[1.0, 10.0, 100.0]);
    let mut geo = Geometry::new();
    let n = g.pick(&[0, 1, 2, 7, 8, 9, 15, 16, 17, 33]);
    for _ in 0..n {
        let kind = g.below(10);
        let (c, r) = match kind {
            0 => {
                // Huge sphere as a wall just outside the box.
                let d = g.dir();
                let r = g.pick(&[1e4, 1e5]);
                (d * (r + half * g.range(1.0, 1.5)), r)
            }
            1 => (g.in_box(half), g.log(1e-4, 1e-2) * half),
            _ => (g.in_box(half), g.log(1e-2, 0.5) * half),
        };
        geo.push_sphere(c + offset, r, offset);
    }
    let m = g.pick(&[0, 0, 1, 3, 6, 9]);
    for _ in 0..m {
        let nrm = if g.chance(0.5) {
            // Axis-aligned, like box walls.
            let mut v = Vec3::ZERO;
            v[g.below(3)] = g.pick(&[-1.0, 1.0]);
            v
        } else {
            g.dir()
        };
        geo.push_plane(g.in_box(half) + offset, nrm);
    }
    (geo, offset, half)
}

/// A random ray for `geo`, drawn from ordinary and adversarial families.
pub fn random_ray(g: &mut Gen, geo: &Geometry, offset: Vec3, half: f32) -> Ray {
    let ns = geo.spheres().len();
    let np = geo.planes().len();
    let mut o = g.in_box(half * 1.5) + offset;
    let mut d = g.dir();
    match g.below(14) {
        // Aimed at a random point of a sphere's surface (hits, incl. the far side).
        0 | 1 if ns > 0 => {
            let i = g.below(ns);
            let x = geo.spheres().centre(i) + g.dir() * geo.spheres().radius(i);
            d = (x - o).normalize();
        }
        // Tangent or grazing: aimed at a point on the silhouette, nudged in or out.
        2 | 3 if ns > 0 => {
            let i = g.below(ns);
            let c = geo.spheres().centre(i);
            let r = geo.spheres().radius(i);
            let w = (c - o).normalize();
            let u = w.any_orthonormal_vector();
            let v = w.cross(u);
            let phi = g.range(0.0, std::f32::consts::TAU);
            let dist = (c - o).length();
            let s = if dist > r {
                r * (1.0 - (r / dist).powi(2)).sqrt()
            } else {
                r
            };
            let nudge = 1.0 + g.pick(&[0.0, 1e-7, -1e-7, 1e-5, -1e-5, 1e-3]);
            let x = c - w * (r * r / dist) + (u * phi.cos() + v * phi.sin()) * s * nudge;
            d = (x - o).normalize();
        }
        // Origin on a sphere's surface (a secondary ray).
        4 if ns > 0 => {
            let i = g.below(ns);
            o = geo.spheres().centre(i) + g.dir() * geo.spheres().radius(i);
        }
        // Origin inside a sphere.
        5 if ns > 0 => {
            let i = g.below(ns);
            o = geo.spheres().centre(i) + g.dir() * geo.spheres().radius(i) * g.range(0.0, 0.999);
        }
        // Parallel to a plane, or grazing it.
        6 if np > 0 => {
            let n = geo.planes().normal(g.below(np));
            let along = n.cross(g.dir()).normalize();
            let tilt = g.pick(&[0.0, 0.0, 1e-6, 1e-3]);
            d = (along + n * tilt).normalize();
        }
        // Origin on a plane.
        7 if np > 0 => {
            let j = g.below(np);
            let (p, n) = (geo.planes().point(j), geo.planes().normal(j));
            let t = n.any_orthonormal_vector();
            o = p + t * g.range(-half, half) + n.cross(t) * g.range(-half, half);
        }
        // Broken directions: zero, NaN, inf components.
        8 => {
            let bad = g.pick(&[0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY]);
            if bad == 0.0 {
                d = Vec3::ZERO;
            } else {
                d[g.below(3)] = bad;
            }
        }
        // NaN origin.
        9 => o[g.below(3)] = f32::NAN,
        // Not unit length.
        10 => d *= g.log(1e-3, 1e3),
        // Parallel, or all but parallel, to one or two axes: direction components of
        // exactly ±0, whose slab distances are infinite, or so tiny that `o / d`
        // overflows while `1 / d` does not.
        11 => {
            let k = g.below(3);
            let tiny = [0.0, -0.0, 1e-38, -1e-37, 3e-36];
            d[k] = g.pick(&tiny);
            if g.chance(0.5) {
                d[(k + 1) % 3] = g.pick(&tiny);
            }
            d = d.normalize();
        }
        _ => {}
    }
    let (tmin, tmax) = if g.chance(0.04) {
        // Degenerate intervals (empty, inverted, negative, NaN), which must miss and so
        // leave settled lanes beside live ones in a packet.
        g.pick(&[
            (0.5 * half, 0.5 * half),
            (half, 1e-3 * half),
            (-half, -1e-3 * half),
            (f32::NAN, half),
            (0.0, f32::NAN),
        ])
    } else {
        (
            g.pick(&[0.0, 0.0, 1e-4, 1e-3 * half]),
            g.pick(&[f32::INFINITY, f32::INFINITY, half, half * 0.1, f32::MAX]),
        )
    };
    Ray::new(o, d, tmin, tmax)
}
