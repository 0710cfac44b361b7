//! Sphere lights: choosing one, sampling a point on it as seen from a shading point, and the
//! density of that (per steradian at the shading point, selection included).
//!
//! From outside a light, directions are drawn uniformly in the cone the sphere subtends
//! (pbrt's construction: the point on the sphere is built from the sampled cone angle, in
//! f64); from inside, points are drawn uniformly over the sphere's area. Emitters are
//! two-sided: every point of the sphere emits `emission` in every direction.

use std::f64::consts::{PI, TAU};

use glam::{DVec3, Vec3};

use crate::scene::SphereObj;

#[derive(Clone, Debug, PartialEq)]
pub struct SphereLight {
    /// Index of the sphere (= its primitive id).
    pub sphere: usize,
    pub centre: DVec3,
    pub radius: f64,
    pub emission: Vec3,
    inv_radius: f64,
}

/// All lights, with a selection distribution proportional to power
/// (luminance of the emission × surface area).
#[derive(Clone, Debug, Default)]
pub struct Lights {
    pub list: Vec<SphereLight>,
    /// Selection probability of each light.
    pub pmf: Vec<f32>,
    cdf: Vec<f32>,
    /// Light index of each sphere (`u32::MAX` for spheres that do not emit).
    of_sphere: Vec<u32>,
}

/// A sampled light point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub light: usize,
    /// The point on the light and the light's outward normal there.
    pub point: Vec3,
    pub normal: Vec3,
    /// Unit direction from the shading point to `point`, and the distance.
    pub wi: Vec3,
    pub dist: f32,
    /// Density per steradian at the shading point, light selection included.
    pub pdf: f32,
    pub emission: Vec3,
}

pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl Lights {
    pub fn new(spheres: &[SphereObj]) -> Lights {
        let mut l = Lights {
            of_sphere: vec![u32::MAX; spheres.len()],
            ..Default::default()
        };
        let mut power = Vec::new();
        for (i, s) in spheres.iter().enumerate() {
            if s.emission.max_element() > 0.0 {
                l.of_sphere[i] = l.list.len() as u32;
                l.list.push(SphereLight {
                    sphere: i,
                    centre: s.centre,
                    radius: s.radius,
                    emission: s.emission,
                    inv_radius: 1.0 / s.radius,
                });
                // Power up to a constant; floor the luminance so a pure-blue light counts.
                let lum =
                    (luminance(s.emission) as f64).max(1e-3 * s.emission.max_element() as f64);
                power.push(lum * s.radius * s.radius);
            }
        }
        let total: f64 = power.iter().sum();
        let mut acc = 0.0;
        for p in &power {
            let q = p / total;
            l.pmf.push(q as f32);
            acc += q;
            l.cdf.push(acc as f32);
        }
        if let Some(last) = l.cdf.last_mut() {
            *last = 1.0;
        }
        l
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Light index of sphere `i`, if it emits.
    #[inline]
    pub fn of_sphere(&self, i: usize) -> Option<usize> {
        match self.of_sphere.get(i) {
            Some(&j) if j != u32::MAX => Some(j as usize),
            _ => None,
        }
    }

    /// Chooses a light with probability `pmf`.
    #[inline]
    pub fn choose(&self, u: f32) -> usize {
        self.cdf
            .partition_point(|&c| c <= u)
            .min(self.list.len() - 1)
    }

    /// Samples light `j` as seen from `x`. `None` if `x` lies on the light's surface (a
    /// point never samples the light it sits on) or the sample degenerates.
    pub fn sample_one(&self, j: usize, x: Vec3, u: [f32; 2]) -> Option<LightSample> {
        // f64 throughout (a radius-600 light 600 away and a radius-1e-3 light 100 away both
        // need it), with as few divisions and square roots as the construction allows: this
        // runs once per shading point.
        let l = &self.list[j];
        let (c, r, inv_r) = (l.centre, l.radius, l.inv_radius);
        let x64 = x.as_dvec3();
        let to_c = c - x64;
        let inv_dc = 1.0 / to_c.length();
        let dc = to_c.length_squared() * inv_dc;
        if ((dc - r) * inv_r).abs() < 1e-5 {
            return None; // on the surface
        }
        let u0 = u[0] as f64;
        let (sp, cp) = crate::sampling::sin_cos(std::f32::consts::TAU * u[1]);
        let (sp, cp) = (sp as f64, cp as f64);
        let (point, normal, pdf_w, wi, dist) = if dc > r {
            // Uniform in the cone: 1 - cos θ uniform in [0, 1 - cos θmax].
            let sin_max = r * inv_dc;
            let sin2_max = sin_max * sin_max;
            let omc = sin2_max / (1.0 + (1.0 - sin2_max).max(0.0).sqrt());
            let one_minus_cos = u0 * omc;
            let cos_t = 1.0 - one_minus_cos;
            let sin2_t = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0);
            // The angle α at the centre between -w and the sampled point, in the form of
            // pbrt-v4 that stays accurate for tiny lights (no dc² - ds² cancellation).
            let dc_r = dc * inv_r; // 1 / sin θmax
            let cos_a = (sin2_t * dc_r + cos_t * (1.0 - sin2_t * dc_r * dc_r).max(0.0).sqrt())
                .clamp(-1.0, 1.0);
            let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
            let w = to_c * inv_dc;
            let (t, b) = basis64(w);
            let n = t * (sin_a * cp) + b * (sin_a * sp) - w * cos_a;
            let p = c + n * r;
            let d = p - x64;
            let inv_dist = 1.0 / d.length();
            (
                p,
                n,
                1.0 / (TAU * omc),
                d * inv_dist,
                d.length_squared() * inv_dist,
            )
        } else {
            // Inside: uniform over the area.
            let z = 1.0 - 2.0 * u0;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let n = DVec3::new(s * cp, s * sp, z);
            let p = c + n * r;
            let d = p - x64;
            let dist2 = d.length_squared();
            let inv_dist = 1.0 / dist2.sqrt();
            let cos_l = n.dot(d).abs() * inv_dist;
            if cos_l <= 0.0 {
                return None;
            }
            (
                p,
                n,
                dist2 / (cos_l * 4.0 * PI * r * r),
                d * inv_dist,
                dist2 * inv_dist,
            )
        };
        if !(dist > 0.0 && pdf_w.is_finite() && pdf_w > 0.0) {
            return None;
        }
        Some(LightSample {
            light: j,
            point: point.as_vec3(),
            normal: normal.as_vec3(),
            wi: wi.as_vec3(),
            dist: dist as f32,
            pdf: (pdf_w * self.pmf[j] as f64) as f32,
            emission: l.emission,
        })
    }

    /// Density per steradian (selection included) with which sampling from `x` produces the
    /// point `y` on light `j`: the value [`Lights::sample_one`] reports for it.
    pub fn pdf(&self, j: usize, x: Vec3, y: Vec3) -> f32 {
        let l = &self.list[j];
        let (c, r) = (l.centre, l.radius);
        let x64 = x.as_dvec3();
        let dc = (c - x64).length();
        if (dc - r).abs() / r < 1e-5 {
            return 0.0;
        }
        let pdf_w = if dc > r {
            1.0 / (TAU * crate::sampling::one_minus_cos_cone(r, dc))
        } else {
            let y64 = y.as_dvec3();
            let n = (y64 - c) / r;
            let d = y64 - x64;
            let dist2 = d.length_squared();
            let cos_l = n.dot(d).abs() / dist2.sqrt();
            if cos_l <= 0.0 {
                return 0.0;
            }
            dist2 / (cos_l * 4.0 * PI * r * r)
        };
        (pdf_w * self.pmf[j] as f64) as f32
    }
}

/// Orthonormal pair around a unit f64 vector.
fn basis64(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}
