//! Sphere lights: choosing one, sampling a point on it as seen from a shading point, and the
//! density of that (per steradian at the shading point, selection included).
//!
//! From outside a light, directions are drawn uniformly in the cone the sphere subtends
//! (pbrt's construction: the point on the sphere is built from the sampled cone angle, in
//! f64); from inside, points are drawn uniformly over the sphere's area. Emitters are
//! two-sided: every point of the sphere emits `emission` in every direction.
//!
//! The scene describes its lights ([`LightDesc`]); this module knows nothing of scenes.

use std::f64::consts::{PI, TAU};

use glam::{DVec3, Vec3};

use crate::offset::PointErr;
use crate::sampling::one_minus_cos_cone;
mod sample;

pub use self::sample::LightPoint;
pub(crate) use self::sample::emission;

/// A light as the scene describes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightDesc {
    /// Index of the sphere (= its primitive id).
    pub sphere: usize,
    pub centre: DVec3,
    pub radius: f64,
    /// Emitted radiance, on both faces; at least one channel positive.
    pub emission: Vec3,
    /// Whether light subpaths leave from the outer face only. Emitters are two-sided, but
    /// light sent into an opaque sphere stays inside it and cannot reach a camera whose
    /// rays all start outside; where that holds, starting from the outer face only doubles
    /// the light subpaths that can carry anything.
    pub outward_only: bool,
    /// The offset bound of points on the light.
    pub err: PointErr,
}

impl LightDesc {
    /// A compact light emitting subpaths from both faces.
    pub fn new(sphere: usize, centre: DVec3, radius: f64, emission: Vec3) -> LightDesc {
        LightDesc {
            sphere,
            centre,
            radius,
            emission,
            outward_only: false,
            err: PointErr::compact(centre.as_vec3(), radius as f32),
        }
    }
}

/// One light, with its selection probability.
#[derive(Clone, Debug, PartialEq)]
pub struct SphereLight {
    /// Index of the sphere (= its primitive id).
    pub sphere: usize,
    pub centre: DVec3,
    pub radius: f64,
    pub emission: Vec3,
    /// Selection probability: exactly the probability with which [`Lights::choose`] picks
    /// it (at least 2⁻²⁴, so no light is never chosen).
    pub pmf: f32,
    /// Selection probability per unit area of its surface, `pmf / (4π r²)`.
    pub area_pdf: f32,
    /// See [`LightDesc::outward_only`].
    pub outward_only: bool,
    /// The offset bound of points on it.
    pub err: PointErr,
    inv_radius: f64,
}

impl SphereLight {
    /// Density with which a light subpath starts at a given point of the light in a given
    /// direction, per unit area and steradian (selection included): `cos` (to the normal on
    /// the emitting face) over π for a light that emits subpaths from its outer face only,
    /// over 2π for both faces.
    #[inline]
    pub fn emission_pdf(&self, cos: f32) -> f32 {
        let solid = if self.outward_only {
            std::f32::consts::PI
        } else {
            std::f32::consts::TAU
        };
        self.area_pdf * cos / solid
    }
}

/// Resolution of the light selection: [`Lights::choose`] takes a 24-bit uniform, so the
/// selection probabilities are multiples of 2⁻²⁴, exactly.
const SELECT_UNITS: u32 = 1 << 24;

/// All lights, with a selection distribution proportional to power (luminance of the
/// emission × surface area).
#[derive(Clone, Debug, Default)]
pub struct Lights {
    list: Vec<SphereLight>,
    /// Cumulative selection units (of [`SELECT_UNITS`]).
    cdf: Vec<u32>,
    /// Light index of each sphere (`u32::MAX` for spheres that do not emit).
    of_sphere: Vec<u32>,
}

/// A sampled light point.
#[derive(Clone, Copy, Debug, Default)]
pub struct LightSample {
    /// The point on the light and the light's outward normal there.
    pub point: Vec3,
    pub normal: Vec3,
    /// Unit direction from the shading point to `point`.
    pub wi: Vec3,
    /// Density per steradian at the shading point, light selection included.
    pub pdf: f32,
    pub emission: Vec3,
}

pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Whole selection units of [`SELECT_UNITS`] for lights of the given powers: one for every
/// light, the other `U - n` shared in proportion to power (rounded down), the remainder to
/// the most powerful light.
fn selection_units(power: &[f64]) -> Vec<u32> {
    // Scenes hold at most 2^20 primitives, fewer than the 2^24 units.
    assert!(power.len() < SELECT_UNITS as usize, "too many lights");
    let total: f64 = power.iter().sum();
    let share = (SELECT_UNITS - power.len() as u32) as f64;
    let mut units: Vec<u32> = power
        .iter()
        .map(|p| 1 + (p / total * share).floor() as u32)
        .collect();
    if let Some(big) = (0..units.len()).max_by(|&a, &b| power[a].total_cmp(&power[b])) {
        units[big] += SELECT_UNITS - units.iter().sum::<u32>();
    }
    units
}

impl Lights {
    /// The lights `descs` of a scene of `spheres` spheres.
    pub fn new(descs: &[LightDesc], spheres: usize) -> Lights {
        let mut of_sphere = vec![u32::MAX; spheres];
        for (j, d) in descs.iter().enumerate() {
            of_sphere[d.sphere] = j as u32;
        }
        // Power up to a constant (luminance >= 0.0722 max channel, so > 0 for a light).
        let power: Vec<f64> = descs
            .iter()
            .map(|d| luminance(d.emission) as f64 * d.radius * d.radius)
            .collect();
        let units = selection_units(&power);
        let mut list = Vec::with_capacity(descs.len());
        let mut cdf = Vec::with_capacity(descs.len());
        let mut acc = 0;
        for (u, d) in units.iter().zip(descs) {
            let pmf = *u as f64 / SELECT_UNITS as f64;
            list.push(SphereLight {
                sphere: d.sphere,
                centre: d.centre,
                radius: d.radius,
                emission: d.emission,
                pmf: pmf as f32,
                area_pdf: (pmf / (4.0 * PI * d.radius * d.radius)) as f32,
                outward_only: d.outward_only,
                err: d.err,
                inv_radius: 1.0 / d.radius,
            });
            acc += u;
            cdf.push(acc);
        }
        Lights {
            list,
            cdf,
            of_sphere,
        }
    }

    /// Light `j`.
    #[inline]
    pub fn get(&self, j: usize) -> &SphereLight {
        &self.list[j]
    }

    pub fn iter(&self) -> std::slice::Iter<'_, SphereLight> {
        self.list.iter()
    }

    /// The offset bound of a point `y` on light `j` (for ending shadow rays before it).
    #[inline]
    pub fn point_err(&self, j: usize, y: Vec3) -> f32 {
        self.list[j].err.at(y)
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

    /// Chooses a light with probability `pmf`, exactly for `u` a multiple of 2⁻²⁴ in
    /// [0, 1) (as [`crate::rng::Rng::f32`] draws).
    #[inline]
    pub fn choose_one(&self, u: f32) -> usize {
        let k = (u * SELECT_UNITS as f32) as u32;
        self.cdf
            .partition_point(|&c| c <= k)
            .min(self.list.len() - 1)
    }

    /// Samples light `j` as seen from `x`. `None` if `x` lies on the light's surface (a
    /// point never samples the light it sits on) or the sample degenerates.
    pub fn sample_one(&self, j: usize, x: Vec3, u: [f32; 2]) -> Option<LightSample> {
        // f64 throughout (a radius-600 light 600 away and a radius-1e-3 light 100 away both
        // need it). This runs once per shading point and its divisions and square roots
        // form one dependent chain, so the construction keeps that chain short: squared
        // distances where they do, and the direction taken from the sampled cone angle
        // rather than by normalising the point's offset.
        let l = &self.list[j];
        let (c, r, inv_r) = (l.centre, l.radius, l.inv_radius);
        let x64 = x.as_dvec3();
        let to_c = c - x64;
        let dc2 = to_c.length_squared();
        let dc = dc2.sqrt();
        if ((dc - r) * inv_r).abs() < 1e-5 {
            return None; // on the surface
        }
        let u0 = u[0] as f64;
        let (sp, cp) = crate::sampling::sin_cos(std::f32::consts::TAU * u[1]);
        let (sp, cp) = (sp as f64, cp as f64);
        let (point, normal, pdf_w, wi) = if dc > r {
            // Uniform in the cone: 1 - cos θ uniform in [0, 1 - cos θmax] (the same value
            // as `pdf` computes).
            let w = to_c * (1.0 / dc);
            let (t, b) = w.any_orthonormal_pair();
            let omc = one_minus_cos_cone(r * r, dc2);
            let one_minus_cos = u0 * omc;
            let cos_t = 1.0 - one_minus_cos;
            let sin2_t = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0);
            // The angle α at the centre between -w and the sampled point, in the form of
            // pbrt-v4 that stays accurate for tiny lights (no dc² - ds² cancellation).
            let dc_r = dc * inv_r; // 1 / sin θmax
            let cos_a = (sin2_t * dc_r + cos_t * (1.0 - sin2_t * dc_r * dc_r).max(0.0).sqrt())
                .clamp(-1.0, 1.0);
            let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
            let n = t * (sin_a * cp) + b * (sin_a * sp) - w * cos_a;
            // The point lies at angle θ from w, at the same azimuth as n.
            let wi = w * cos_t + (t * cp + b * sp) * sin2_t.sqrt();
            (c + n * r, n, 1.0 / (TAU * omc), wi)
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
            (p, n, dist2 / (cos_l * 4.0 * PI * r * r), d * inv_dist)
        };
        if !(wi.is_finite() && pdf_w.is_finite() && pdf_w > 0.0) {
            return None;
        }
        Some(LightSample {
            point: point.as_vec3(),
            normal: normal.as_vec3(),
            wi: wi.as_vec3(),
            pdf: (pdf_w * self.list[j].pmf as f64) as f32,
            emission: l.emission,
        })
    }

    /// Density per steradian (selection included) with which sampling from `x` produces the
    /// point `y` on light `j`: the value [`Lights::sample_one`] reports for it.
    pub fn pdf_one(&self, j: usize, x: Vec3, y: Vec3) -> f32 {
        let l = &self.list[j];
        let (c, r) = (l.centre, l.radius);
        let x64 = x.as_dvec3();
        let dc2 = (c - x64).length_squared();
        let dc = dc2.sqrt();
        if (dc - r).abs() / r < 1e-5 {
            return 0.0;
        }
        let pdf_w = if dc > r {
            1.0 / (TAU * one_minus_cos_cone(r * r, dc2))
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
        (pdf_w * self.list[j].pmf as f64) as f32
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// Lights on spheres of radius `r` at `(x, 0, 0)` emitting `e`; `e = 0` is a sphere
    /// that does not emit.
    pub(super) fn lights(spheres: &[(f64, f64, f32)]) -> Lights {
        let descs: Vec<LightDesc> = spheres
            .iter()
            .enumerate()
            .filter(|(_, s)| s.2 > 0.0)
            .map(|(i, &(x, r, e))| LightDesc::new(i, DVec3::new(x, 0.0, 0.0), r, Vec3::splat(e)))
            .collect();
        Lights::new(&descs, spheres.len())
    }

    /// Over every 24-bit uniform, `choose` picks each light exactly `pmf · 2^24` times, a
    /// light 1e-12 as powerful as its neighbour included (an f32 CDF rounds it away).
    #[test]
    fn choose_realises_pmf_exactly_even_for_negligible_lights() {
        let lights = lights(&[
            (0.0, 600.0, 1.0),
            (1e3, 1e-3, 0.5),
            (0.0, 1.0, 0.0), // not a light
            (2e3, 30.0, 2.0),
        ]);
        assert_eq!(lights.len(), 3);
        let mut counts = [0u64; 3];
        for k in 0..SELECT_UNITS {
            counts[lights.choose_one(k as f32 / SELECT_UNITS as f32)] += 1;
        }
        let mut sum = 0.0f64;
        for (j, &c) in counts.iter().enumerate() {
            assert!(c > 0, "light {j} is never chosen");
            assert_eq!(
                c as f64,
                lights.get(j).pmf as f64 * SELECT_UNITS as f64,
                "light {j}"
            );
            sum += lights.get(j).pmf as f64;
        }
        assert_eq!(sum, 1.0);
        // Proportional to power where power is resolvable.
        let p = [600.0f64 * 600.0, 1e-6 * 0.5, 900.0 * 2.0];
        let ratio = (lights.get(2).pmf as f64 / lights.get(0).pmf as f64) / (p[2] / p[0]);
        assert!((ratio - 1.0).abs() < 1e-5, "{ratio}");
        let r = 30.0f64;
        let area = lights.get(2).area_pdf as f64 * 4.0 * PI * r * r;
        assert!((area / lights.get(2).pmf as f64 - 1.0).abs() < 1e-6);
    }
}
