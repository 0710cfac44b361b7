//! The starts of light subpaths, eight at a time in SIMD lanes (packet backend): what
//! `bdpt::emit_one_at_a_time` does for one sample before its first ray — a uniform point on the
//! chosen sphere light, a cosine-distributed direction from the chosen face, the emission
//! density, the point's offset bound, the point seen by the camera (strategy (1, 1)) and
//! the first ray — with the same operations in the same order, so every lane is bit for bit
//! the scalar code's answer. The random numbers are drawn by the caller, from each sample's
//! own stream, in the scalar order.
//!
//! Unlike a subpath vertex, a start needs no state besides its random numbers and its
//! light, so the lanes take every start and nothing is gathered from a path.

use std::f32::consts::TAU;

use glam::{DVec3, Vec3};
use neumann_kernels::Ray8;
use wide::{f32x8, f64x4};

use super::join::{Eye, HALF, Splat8, aim8, dot8, max_element8, mis4, see8, widen};
use super::mis::MisMode;
use crate::offset::{OFFSET_EPS, PointErr};
use crate::scene::Scene;

const LANES: usize = 2 * HALF;

/// A sphere light's fields as a start reads them.
#[derive(Clone, Copy, Debug)]
pub(super) struct EmitLight {
    centre: DVec3,
    radius: f64,
    emission: Vec3,
    area_pdf: f32,
    /// π for a light that emits from its outer face only, 2π for both faces.
    solid: f32,
    /// The constants of its points' offset bound ([`PointErr::at`]).
    err: PointErr,
}

impl EmitLight {
    /// Every light of `scene`, by index.
    pub(super) fn all(scene: &Scene) -> Vec<EmitLight> {
        let lights = scene.lights();
        (0..lights.len())
            .map(|j| {
                let l = &lights.get(j);
                EmitLight {
                    centre: l.centre,
                    radius: l.radius,
                    emission: l.emission,
                    area_pdf: lights.get(j).area_pdf,
                    solid: if lights.get(j).outward_only {
                        std::f32::consts::PI
                    } else {
                        TAU
                    },
                    err: l.err,
                }
            })
            .collect()
    }
}

/// The random numbers of eight starts, drawn in the scalar order: the light, two numbers
/// for the point, the face (`inward`, bit `l` for lane `l`), two for the direction.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Draws8 {
    pub light: [usize; LANES],
    pub point: [[f32; 2]; LANES],
    pub inward: u32,
    pub dir: [[f32; 2]; LANES],
}

/// Eight starts.
#[derive(Clone, Copy, Debug)]
pub(super) struct Emitted8 {
    /// Bit `l`: lane `l`'s start exists (a positive cosine and emission density); the
    /// others' samples carry no light subpath.
    pub valid: u32,
    /// The point on the light, and its first ray (`active` not set).
    pub y0: [f32x8; 3],
    pub rays: Ray8,
    pub cos_y0: f32x8,
    pub emission_pdf_w: f32x8,
    /// The throughput after emission and `1 / max(β₀)` (Russian roulette's scale).
    pub beta: [f32x8; 3],
    pub rr_scale: f32x8,
    /// The points seen by the camera (strategy (1, 1)): lanes set in `splat.bits` add
    /// their value to their pixel along their shadow ray.
    pub splat: Splat8,
}

/// The f32 lanes of a per-lane value.
#[inline(always)]
fn lanes(f: impl Fn(usize) -> f32) -> f32x8 {
    f32x8::new(std::array::from_fn(f))
}

/// Eight starts from `d`, of lights `lights` (indexed by [`Draws8::light`]); `weighted`
/// for BDPT's MIS weight of strategy (1, 1) (light tracing weighs 1).
#[inline(always)]
pub(super) fn emit8(
    m: MisMode,
    weighted: bool,
    cam: &Eye,
    lights: &[EmitLight],
    d: &Draws8,
) -> Emitted8 {
    let (zero, one) = (f32x8::ZERO, f32x8::ONE);
    let js = &d.light;
    // One light for all lanes (always, with one light in the scene): its fields broadcast
    // instead of gathered lane by lane.
    let same = js.iter().all(|&j| j == js[0]);
    let field = |f: fn(&EmitLight) -> f32| {
        if same {
            f32x8::splat(f(&lights[js[0]]))
        } else {
            lanes(|l| f(&lights[js[l]]))
        }
    };
    let field64 = |h: usize, f: fn(&EmitLight) -> f64| {
        if same {
            f64x4::splat(f(&lights[js[0]]))
        } else {
            f64x4::new(std::array::from_fn(|i| f(&lights[js[h + i]])))
        }
    };
    let bit = |mask: u32| {
        let m: [u32; LANES] = std::array::from_fn(|l| if mask >> l & 1 != 0 { !0 } else { 0 });
        wide::bytemuck::cast::<[u32; LANES], f32x8>(m)
    };
    // uniform_sphere(point).
    let (u0, u1) = (lanes(|l| d.point[l][0]), lanes(|l| d.point[l][1]));
    let z = one - f32x8::splat(2.0) * u0;
    let r = (one - z * z).max(zero).sqrt();
    let (s, c) = (f32x8::splat(TAU) * u1).sin_cos();
    let ns = [r * c, r * s, z];
    // y0 = (centre + ns · radius) in f64, as f32.
    let mut y0 = [[0.0f32; LANES]; 3];
    let nsa = ns.map(|v| v.to_array());
    for h in [0, HALF] {
        let rad = field64(h, |l| l.radius);
        let centre = [
            field64(h, |l| l.centre.x),
            field64(h, |l| l.centre.y),
            field64(h, |l| l.centre.z),
        ];
        for k in 0..3 {
            let v = (centre[k] + widen(&nsa[k], h) * rad).to_array();
            for i in 0..HALF {
                y0[k][h + i] = v[i] as f32;
            }
        }
    }
    let y0 = y0.map(f32x8::new);
    // The face, and cosine_hemisphere(dir) about it (to_world with glam's
    // any_orthonormal_pair).
    let inward = bit(d.inward);
    let face = ns.map(|v| inward.select(-v, v));
    let (v0, v1) = (lanes(|l| d.dir[l][0]), lanes(|l| d.dir[l][1]));
    let rl = v0.sqrt();
    let (s, c) = (f32x8::splat(TAU) * v1).sin_cos();
    let local = [rl * c, rl * s, (one - v0).max(zero).sqrt()];
    let [fx, fy, fz] = face;
    let sign = one | (fz & f32x8::splat(-0.0));
    let a = f32x8::splat(-1.0) / (sign + fz);
    let b = fx * fy * a;
    let t = [one + sign * fx * fx * a, sign * b, -sign * fx];
    let bt = [b, sign + fy * fy * a, -fy];
    let dir: [f32x8; 3] =
        std::array::from_fn(|k| t[k] * local[0] + bt[k] * local[1] + face[k] * local[2]);
    let cos_y0 = dot8(dir, face);
    let area_pdf = field(|l| l.area_pdf);
    let emission_pdf_w = area_pdf * cos_y0 / field(|l| l.solid);
    let valid = (cos_y0.simd_gt(zero) & emission_pdf_w.simd_gt(zero)).to_bitmask();
    // light_point_err(j, y0).
    let abs_max = |v: [f32x8; 3]| max_element8(v.map(|x| x.abs()));
    let my = abs_max(y0);
    let centre_scale = my + field(|l| l.err.k0) + field(|l| l.err.k1);
    let scale = if js.iter().any(|&j| lights[j].err.surface_anchor) {
        let anchor = [
            field(|l| l.err.anchor.x),
            field(|l| l.err.anchor.y),
            field(|l| l.err.anchor.z),
        ];
        let surface_scale = my + abs_max(std::array::from_fn(|k| y0[k] - anchor[k]));
        let surface = bit((0..LANES)
            .filter(|&l| lights[js[l]].err.surface_anchor)
            .fold(0, |m, l| m | 1 << l));
        surface.select(surface_scale, centre_scale)
    } else {
        centre_scale
    };
    let err = f32x8::splat(OFFSET_EPS) * scale;
    // Strategy (1, 1): `see`, the MIS weight and the importance.
    let seen = see8(cam, y0);
    // y0 pushed off the light by its bound, to the side of direction `w`.
    let offset = |w: [f32x8; 3]| {
        let s = dot8(w, ns).simd_ge(zero).select(err, -err);
        std::array::from_fn::<_, 3, _>(|k| y0[k] + ns[k] * s)
    };
    let seen_ray = aim8(cam, offset(seen.to_eye), err);
    let cos_y = dot8(seen.to_eye, ns).abs();
    let area = f32x8::splat(cam.area);
    let cos_cam = seen.cos_cam;
    let w8 = if weighted {
        // mis::weight_light_point_to_camera with camera_pdf_w(area, cos_cam).
        let cam_pdf = one / (area * cos_cam * cos_cam * cos_cam);
        let (cam_pdf, cos_y, dist2, area_pdf) = (
            cam_pdf.to_array(),
            cos_y.to_array(),
            seen.dist2.to_array(),
            area_pdf.to_array(),
        );
        let mut w = [0.0f32; LANES];
        for h in [0, HALF] {
            let dd = mis4(m, widen(&dist2, h) * widen(&area_pdf, h));
            let wh = (dd / (dd + mis4(m, widen(&cam_pdf, h) * widen(&cos_y, h)))).to_array();
            for (o, x) in w[h..h + HALF].iter_mut().zip(wh) {
                *o = x as f32;
            }
        }
        f32x8::new(w)
    } else {
        one
    };
    let emission = [
        field(|l| l.emission.x),
        field(|l| l.emission.y),
        field(|l| l.emission.z),
    ];
    let k = cos_y / (seen.dist2 * area * (cos_cam * cos_cam * cos_cam) * area_pdf) * w8;
    let value = emission.map(|e| e * k);
    let shows = seen_ray.tmax.simd_gt(zero) & max_element8(value).simd_gt(zero);
    // The first ray: spawn(y0, ns, err, dir).
    let start = offset(dir);
    let ratio = cos_y0 / emission_pdf_w;
    let beta = emission.map(|e| e * ratio);
    Emitted8 {
        valid,
        y0,
        rays: Ray8::unmasked(start, dir, zero, f32x8::splat(f32::INFINITY)),
        cos_y0,
        emission_pdf_w,
        beta,
        rr_scale: one / max_element8(beta),
        splat: Splat8 {
            bits: valid & seen.bits & shows.to_bitmask(),
            rays: seen_ray,
            value,
            weight: w8,
            pixel: seen.pixel,
        },
    }
}
