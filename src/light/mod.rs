//! Sphere lights: choosing one, sampling a point on it as seen from a shading point, and the
//! density of that (per steradian at the shading point, selection included).
//!
//! From outside a light, directions are drawn uniformly in the cone the sphere subtends
//! (pbrt's construction: the point on the sphere is built from the sampled cone angle, in
//! f64); from inside, points are drawn uniformly over the sphere's area. Emitters are
//! two-sided: every point of the sphere emits `emission` in every direction.
//!
//! Planes are infinite and opaque, so where one cuts a light's sphere, a point in front of
//! it sees at most the cap in front ([`Cut`]): smallpt's light, a radius-600 sphere whose
//! cap 0.27 deep pokes through the ceiling, fills 1.4 % of its cone as seen from the back
//! wall. From such a point, points are drawn uniformly over the cap's area where that beats
//! the cone: where the cap is shallow (at most a quarter of the radius deep, so nearly
//! flat) and the point at least twice the cap's radius from the cap's rim centre (so
//! distance and angle vary little over it). Light subpaths start on the cap of a cut in
//! front of which every camera ray starts: light leaving the rest of the sphere can never
//! cross the plane to reach the camera.
//!
//! The scene describes its lights ([`LightDesc`]); this module knows nothing of scenes.

use std::f64::consts::{PI, TAU};

use glam::{DVec3, Vec3};

use crate::offset::PointErr;
mod sample;

pub use self::sample::LightPoint;
pub(crate) use self::sample::{cap_normal, emission};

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
    /// Selection probability per unit area of where light subpaths start on it:
    /// `pmf / (4π r²)`, or over the area of the cap of `start_cut`.
    pub area_pdf: f32,
    /// See [`LightDesc::outward_only`].
    pub outward_only: bool,
    /// The offset bound of points on it.
    pub err: PointErr,
    /// The opaque planes that cut it in caps shallow enough to be sampled by area,
    /// smallest cap first.
    pub cuts: Vec<Cut>,
    /// The cut in front of which every camera ray starts, if any: light subpaths start on
    /// its cap.
    pub start_cut: Option<Cut>,
    inv_radius: f64,
}

/// An opaque plane through a light's sphere, seen from the side away from the centre:
/// from a point strictly in front of it, every other point of the sphere is behind the
/// plane, so only the cap `axis · (y - centre) >= r (1 - height)` can be seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cut {
    /// The plane's unit normal on the cap's side.
    pub axis: DVec3,
    /// `axis · p` for the points `p` of the plane.
    pub offset: f64,
    /// The cap's height over the radius, in (0, 1].
    pub height: f64,
    /// The centre of the cap's rim, on the plane.
    pub rim_centre: DVec3,
    /// The square of twice the rim's radius: the cap is sampled from no nearer.
    pub reach2: f64,
}

/// The deepest cap, over the radius, sampled by area.
const MAX_CAP_HEIGHT: f64 = 0.25;

impl SphereLight {
    /// The cuts of this light by the planes (point, normal) given, smallest cap first
    /// (both sides of a plane through the centre).
    fn cuts_by(&self, planes: &[(DVec3, DVec3)]) -> Vec<Cut> {
        let r = self.radius;
        let mut cuts = Vec::new();
        for &(p, n) in planes {
            let n = n.normalize();
            // Signed distance of the centre; the cap lies on the other side.
            let sd = n.dot(self.centre - p);
            let height = (r - sd.abs()) / r;
            if height.is_nan() || height <= 0.0 {
                continue;
            }
            for axis in [n, -n] {
                if axis.dot(self.centre - p) <= 0.0 {
                    cuts.push(Cut {
                        axis,
                        offset: axis.dot(p),
                        height,
                        rim_centre: self.centre + axis * (r - r * height),
                        reach2: 4.0 * r * r * height * (2.0 - height),
                    });
                }
            }
        }
        cuts.sort_by(|a, b| a.height.total_cmp(&b.height));
        cuts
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
    /// The most cuts of any light.
    max_cuts: usize,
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
                cuts: Vec::new(),
                start_cut: None,
                inv_radius: 1.0 / d.radius,
            });
            acc += u;
            cdf.push(acc);
        }
        Lights {
            list,
            cdf,
            of_sphere,
            max_cuts: 0,
        }
    }

    /// Records where the opaque planes (point, unit normal) given cut the lights, so that
    /// sampling skips what they hide. `camera_in_front` tells whether every camera ray
    /// starts strictly in front of a cut.
    pub fn cut_by(&mut self, planes: &[(DVec3, DVec3)], camera_in_front: impl Fn(&Cut) -> bool) {
        for l in &mut self.list {
            let all = l.cuts_by(planes);
            l.start_cut = all.iter().find(|&k| camera_in_front(k)).copied();
            if let Some(k) = l.start_cut {
                let cap = TAU * l.radius * l.radius * k.height;
                l.area_pdf = (l.pmf as f64 / cap) as f32;
            }
            l.cuts = all
                .into_iter()
                .filter(|k| k.height <= MAX_CAP_HEIGHT)
                .collect();
            self.max_cuts = self.max_cuts.max(l.cuts.len());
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
            counts[lights.choose::<crate::lanes::W1>(k as f32 / SELECT_UNITS as f32) as usize] += 1;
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
