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
use wide::{f32x8, f64x4};

use crate::offset::PointErr;
use crate::sampling::one_minus_cos_cone;

/// Lanes of an `f64x4` half of [`Lights::sample8`].
const HALF4: usize = 4;

/// Lanes `h .. h + 4` of a per-lane value, as `f64x4`.
#[inline(always)]
fn lanes4(h: usize, f: impl Fn(usize) -> f64) -> f64x4 {
    f64x4::new(std::array::from_fn(|i| f(h + i)))
}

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

/// Four lanes of the cone construction of [`Lights::sample8`].
struct Cone4 {
    on_surface: u32,
    outside: u32,
    /// Lanes whose direction and density are finite and the density positive (the test
    /// of [`Lights::sample_one`]).
    ok: u32,
    /// The sample's fields as they are stored, narrowed to f32 (the selection included
    /// in the density).
    wi: [[f32; 4]; 3],
    p: [[f32; 4]; 3],
    n: [[f32; 4]; 3],
    pdf: [f32; 4],
}

/// `v` narrowed to f32, lane by lane.
#[inline(always)]
fn narrow4(v: f64x4) -> [f32; 4] {
    v.to_array().map(|x| x as f32)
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
    pub fn choose(&self, u: f32) -> usize {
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

    /// Samples `n` lights in order: query `i` asks for light `query(i).0` from point
    /// `query(i).1` with numbers `query(i).2`; the answer goes to `out[i]` if `valid[i]`
    /// (both resized to `n`). With `lanes` (the packet backend's choice) eight at a time
    /// through [`Lights::sample8`], otherwise one at a time through [`Lights::sample_one`]:
    /// the same samples, bit for bit. The samples are written where they are read from,
    /// field by field: handing them on as values (`Option`s) made every sample a copy of a
    /// just-written struct, which stalls on store forwarding.
    #[inline]
    pub fn sample_each(
        &self,
        n: usize,
        lanes: bool,
        query: impl Fn(usize) -> (usize, Vec3, [f32; 2]),
        out: &mut Vec<LightSample>,
        valid: &mut Vec<bool>,
    ) {
        out.clear();
        out.resize(n, LightSample::default());
        valid.clear();
        valid.resize(n, false);
        if !lanes {
            for i in 0..n {
                let (j, x, u) = query(i);
                if let Some(s) = self.sample_one(j, x, u) {
                    out[i] = s;
                    valid[i] = true;
                }
            }
            return;
        }
        for k in (0..n).step_by(8) {
            let m = (n - k).min(8);
            // Lanes past the last query repeat it; their samples are dropped.
            let q: [_; 8] = std::array::from_fn(|l| query(k + l.min(m - 1)));
            let bits = self.sample8(
                &q.map(|q| q.0),
                &q.map(|q| q.1),
                &q.map(|q| q.2),
                &mut out[k..k + m],
            );
            for (l, v) in valid[k..k + m].iter_mut().enumerate() {
                *v = bits & (1 << l) != 0;
            }
        }
    }

    /// [`Lights::sample_one`] for eight shading points at once, bit for bit (the packet
    /// backend's next-event estimation): lane `l` samples light `js[l]` from `xs[l]` with
    /// `us[l]`. The cone construction runs in `f64x4` lanes with the same operations in the
    /// same order; points inside their light take the scalar path. Lanes below
    /// `out.len()` (at most 8) are written; bit `l` of the answer is set where lane `l`'s
    /// sample exists.
    pub fn sample8(
        &self,
        js: &[usize; 8],
        xs: &[Vec3; 8],
        us: &[[f32; 2]; 8],
        out: &mut [LightSample],
    ) -> u8 {
        let u1 = f32x8::new(us.map(|u| u[1]));
        let (sp8, cp8) = (f32x8::splat(std::f32::consts::TAU) * u1).sin_cos();
        let (sp8, cp8) = (sp8.to_array(), cp8.to_array());
        // Both halves' arithmetic first, then the answers: the two f64 chains of divisions
        // and square roots are independent, and without branches between them they overlap.
        let halves = [
            self.cone4(0, js, xs, us, &sp8, &cp8),
            self.cone4(4, js, xs, us, &sp8, &cp8),
        ];
        let mut valid = 0;
        for (k, o) in out.iter_mut().enumerate() {
            let (c, i) = (&halves[k / 4], k % 4);
            if c.on_surface & (1 << i) != 0 {
                continue;
            }
            if c.outside & (1 << i) == 0 {
                if let Some(s) = self.sample_one(js[k], xs[k], us[k]) {
                    *o = s;
                    valid |= 1 << k;
                }
                continue;
            }
            if c.ok & (1 << i) != 0 {
                o.point = Vec3::new(c.p[0][i], c.p[1][i], c.p[2][i]);
                o.normal = Vec3::new(c.n[0][i], c.n[1][i], c.n[2][i]);
                o.wi = Vec3::new(c.wi[0][i], c.wi[1][i], c.wi[2][i]);
                o.pdf = c.pdf[i];
                o.emission = self.list[js[k]].emission;
                valid |= 1 << k;
            }
        }
        valid
    }

    /// The outside (cone) branch of [`Lights::sample_one`] for lanes `h .. h + 4` of a
    /// [`Lights::sample8`] call, with the masks of lanes on and outside their light.
    #[inline(always)]
    fn cone4(
        &self,
        h: usize,
        js: &[usize; 8],
        xs: &[Vec3; 8],
        us: &[[f32; 2]; 8],
        sp8: &[f32; 8],
        cp8: &[f32; 8],
    ) -> Cone4 {
        let light = |i: usize| &self.list[js[i]];
        // One light for all four lanes (always, with one light in the scene): its fields
        // broadcast instead of gathered lane by lane.
        let same = js[h + 1..h + HALF4].iter().all(|&j| j == js[h]);
        let field = |f: fn(&SphereLight) -> f64| {
            if same {
                f64x4::splat(f(light(h)))
            } else {
                lanes4(h, |i| f(light(i)))
            }
        };
        let (cx, cy, cz) = (
            field(|l| l.centre.x),
            field(|l| l.centre.y),
            field(|l| l.centre.z),
        );
        let (r, inv_r) = (field(|l| l.radius), field(|l| l.inv_radius));
        let (xx, xy, xz) = (
            lanes4(h, |i| xs[i].x as f64),
            lanes4(h, |i| xs[i].y as f64),
            lanes4(h, |i| xs[i].z as f64),
        );
        let (one, zero) = (f64x4::ONE, f64x4::ZERO);
        let max0 = |v: f64x4| v.max(zero);
        let (tx, ty, tz) = (cx - xx, cy - xy, cz - xz);
        let dc2 = tx * tx + ty * ty + tz * tz;
        let dc = dc2.sqrt();
        let on_surface = ((dc - r) * inv_r).abs().simd_lt(f64x4::splat(1e-5));
        let outside = dc.simd_gt(r);
        // The outside branch of `sample_one`.
        let inv = one / dc;
        let (wx, wy, wz) = (tx * inv, ty * inv, tz * inv);
        // DVec3::any_orthonormal_pair.
        let sign = one.copysign(wz);
        let a = -one / (sign + wz);
        let b = wx * wy * a;
        let (t_x, t_y, t_z) = (one + sign * wx * wx * a, sign * b, -sign * wx);
        let (b_x, b_y, b_z) = (b, sign + wy * wy * a, -wy);
        // one_minus_cos_cone(r², dc²).
        let sin2 = r * r / dc2;
        let omc = sin2 / (one + max0(one - sin2).sqrt());
        let one_minus_cos = lanes4(h, |i| us[i][0] as f64) * omc;
        let cos_t = one - one_minus_cos;
        let sin2_t = max0(one_minus_cos * (f64x4::splat(2.0) - one_minus_cos));
        let dc_r = dc * inv_r;
        let cos_a = sin2_t * dc_r + cos_t * max0(one - sin2_t * dc_r * dc_r).sqrt();
        let cos_a = cos_a.simd_lt(-one).select(-one, cos_a);
        let cos_a = cos_a.simd_gt(one).select(one, cos_a);
        let sin_a = max0(one - cos_a * cos_a).sqrt();
        let (sp, cp) = (lanes4(h, |i| sp8[i] as f64), lanes4(h, |i| cp8[i] as f64));
        let (s1, s2) = (sin_a * cp, sin_a * sp);
        let (nx, ny, nz) = (
            t_x * s1 + b_x * s2 - wx * cos_a,
            t_y * s1 + b_y * s2 - wy * cos_a,
            t_z * s1 + b_z * s2 - wz * cos_a,
        );
        let st = sin2_t.sqrt();
        let wi = [
            wx * cos_t + (t_x * cp + b_x * sp) * st,
            wy * cos_t + (t_y * cp + b_y * sp) * st,
            wz * cos_t + (t_z * cp + b_z * sp) * st,
        ];
        let pdf_w = one / (f64x4::splat(TAU) * omc);
        // `is_finite` in lanes: |x| < inf fails for inf and NaN.
        let inf = f64x4::splat(f64::INFINITY);
        let finite = |v: f64x4| v.abs().simd_lt(inf);
        let ok =
            finite(wi[0]) & finite(wi[1]) & finite(wi[2]) & finite(pdf_w) & pdf_w.simd_gt(zero);
        let pmf = if same {
            f64x4::splat(self.list[js[h]].pmf as f64)
        } else {
            lanes4(h, |i| self.list[js[i]].pmf as f64)
        };
        let pdf = pdf_w * pmf;
        Cone4 {
            on_surface: on_surface.to_bitmask(),
            outside: outside.to_bitmask(),
            ok: ok.to_bitmask(),
            wi: wi.map(narrow4),
            p: [cx + nx * r, cy + ny * r, cz + nz * r].map(narrow4),
            n: [nx, ny, nz].map(narrow4),
            pdf: narrow4(pdf),
        }
    }

    /// Density per steradian (selection included) with which sampling from `x` produces the
    /// point `y` on light `j`: the value [`Lights::sample_one`] reports for it.
    pub fn pdf(&self, j: usize, x: Vec3, y: Vec3) -> f32 {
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
mod tests {
    use super::*;

    /// Lights on spheres of radius `r` at `(x, 0, 0)` emitting `e`; `e = 0` is a sphere
    /// that does not emit.
    fn lights(spheres: &[(f64, f64, f32)]) -> Lights {
        let descs: Vec<LightDesc> = spheres
            .iter()
            .enumerate()
            .filter(|(_, s)| s.2 > 0.0)
            .map(|(i, &(x, r, e))| LightDesc::new(i, DVec3::new(x, 0.0, 0.0), r, Vec3::splat(e)))
            .collect();
        Lights::new(&descs, spheres.len())
    }

    #[test]
    fn eight_lane_sampling_matches_scalar_bit_for_bit() {
        use crate::rng::Rng;
        let lights = lights(&[
            (0.0, 600.0, 1.0),
            (1e3, 1e-3, 0.5),
            (-3.0, 1.0, 2.0),
            (2e3, 30.0, 2.0),
        ]);
        let mut rng = Rng::stream(11, 2, 3);
        let (mut some, mut inside) = (0, 0);
        for round in 0..50_000 {
            // Every fourth batch samples one light in all lanes (its fields broadcast).
            let one = (rng.f32() * 4.0) as usize;
            let js: [usize; 8] = std::array::from_fn(|_| {
                if round % 4 == 0 {
                    one
                } else {
                    (rng.f32() * 4.0) as usize
                }
            });
            let xs: [Vec3; 8] = std::array::from_fn(|l| {
                let light = &lights.get(js[l]);
                let dir = crate::sampling::uniform_sphere([rng.f32(), rng.f32()]).as_dvec3();
                // Far, near, just outside, on, and inside the light's surface.
                let k = [30.0, 2.0, 1.0 + 1e-4, 1.0, 0.5][(round + l) % 5];
                (light.centre + dir * light.radius * k).as_vec3()
            });
            let us: [[f32; 2]; 8] = std::array::from_fn(|_| [rng.f32(), rng.f32()]);
            let mut out = [LightSample::default(); 8];
            let valid = lights.sample8(&js, &xs, &us, &mut out);
            let got: [_; 8] = std::array::from_fn(|l| (valid & (1 << l) != 0).then_some(out[l]));
            for l in 0..8 {
                let want = lights.sample_one(js[l], xs[l], us[l]);
                let bits = |s: &LightSample| {
                    let v = |v: Vec3| v.to_array().map(f32::to_bits);
                    (
                        v(s.point),
                        v(s.normal),
                        v(s.wi),
                        s.pdf.to_bits(),
                        v(s.emission),
                    )
                };
                assert_eq!(
                    got[l].as_ref().map(bits),
                    want.as_ref().map(bits),
                    "round {round} lane {l}"
                );
                some += usize::from(want.is_some());
                let c = lights.get(js[l]).centre;
                inside += usize::from((xs[l].as_dvec3() - c).length() < lights.get(js[l]).radius);
            }
        }
        assert!(
            some > 250_000 && inside > 50_000,
            "{some} samples, {inside} inside"
        );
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
            counts[lights.choose(k as f32 / SELECT_UNITS as f32)] += 1;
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
