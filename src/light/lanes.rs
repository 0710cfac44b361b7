//! [`Lights::sample8`]: next-event light sampling eight shading points at a time, the cone
//! construction in `f64x4` lanes, bit for bit [`Lights::sample_one`]'s answers.

use std::f64::consts::TAU;

use glam::Vec3;
use wide::{f32x8, f64x4};

use super::{LightSample, Lights, SphereLight};

/// Lanes of an `f64x4` half of [`Lights::sample8`].
const HALF4: usize = 4;

/// Lanes `h .. h + 4` of a per-lane value, as `f64x4`.
#[inline(always)]
fn lanes4(h: usize, f: impl Fn(usize) -> f64) -> f64x4 {
    f64x4::new(std::array::from_fn(|i| f(h + i)))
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

impl Lights {
    /// Samples `n` lights in order: query `i` asks for light `query(i).0` from point
    /// `query(i).1` with numbers `query(i).2`; the answer goes to `out[i]` if `valid[i]`
    /// (both resized to `n`). With `lanes` (the packet backend's choice) eight at a time
    /// through [`Lights::sample8`], otherwise one at a time through [`Lights::sample_one`]:
    /// the same samples, bit for bit. The samples are written where they are read from,
    /// field by field: handed on as values (`Option`s), every sample would be a copy of a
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
}

#[cfg(test)]
mod tests {
    use super::super::tests::lights;
    use super::*;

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
}
