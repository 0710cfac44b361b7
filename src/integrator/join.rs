//! BDPT's inner joins (strategies (s, t), s, t >= 2): a camera vertex joined to a light
//! vertex of the same sample.
//!
//! [`join`] joins one pair: the reference, and all the scalar backend uses. The packet
//! backend defers a wave's camera vertices and joins them eight pairs at a time in SIMD
//! lanes ([`join8`]), bit for bit the same as [`join`]: lanes 0–3 take one camera vertex
//! against four of its slot's light vertices, lanes 4–7 the next camera vertex (or the same
//! one's next four light vertices). Each slot's light vertices are laid out four at a time,
//! field by field ([`LightBlock`]), so a batch loads each light field with one vector load
//! a half and broadcasts each camera field, with no gathers.
//!
//! The lanes take diffuse, importance-sampled ends (walls and matte objects). A join with a
//! glossy end, or with uniform direction sampling, goes through [`join`], in its place in
//! the order.
//!
//! [`splat8`] takes eight light vertices of a wave to the camera (strategies (s, 1)) the
//! same way. Both hand their results on as lane vectors, which the caller appends to the
//! wave's shadow batch with one permute a field (`RayBatch::push_lanes`) rather than a lane
//! at a time.

use glam::{DVec3, Vec3};
use neumann_kernels::{Ray, Ray8};
use wide::{f32x8, f64x4, i32x8};

use super::mis::{self, MisMode, SubpathMis};
use super::shadow_ray;
use crate::camera::Camera;
use crate::material::{Material, Sampling, facing};
use crate::num::positive;
use crate::sampling::INV_PI;

/// Lanes of a half batch: the light vertices of one [`LightBlock`].
pub(super) const HALF: usize = 4;
const LANES: usize = 2 * HALF;

/// One end of a join: a non-delta subpath vertex.
#[derive(Clone, Copy, Debug)]
pub(super) struct End<'a> {
    pub mat: &'a Material,
    pub x: Vec3,
    pub n: Vec3,
    /// Toward the subpath's previous vertex.
    pub w: Vec3,
    /// Offset bound of `x`.
    pub err: f32,
    /// Throughput up to this vertex (its own BSDF not included).
    pub beta: Vec3,
    pub mis: SubpathMis,
}

/// A join's shadow ray, its contribution (MIS weight included) and the weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Joined {
    pub ray: Ray,
    pub value: Vec3,
    pub weight: f32,
}

/// A shadow ray between two surface points, each offset off its own surface toward the
/// other by its bound.
#[inline(always)]
fn join_ray(x: Vec3, nx: Vec3, ex: f32, y: Vec3, ny: Vec3, ey: f32) -> Option<Ray> {
    let d = y - x;
    let y_off = y + ny * if d.dot(ny) <= 0.0 { ey } else { -ey };
    shadow_ray(x, nx, ex, y_off, 0.0)
}

/// Camera vertex `z` joined to light vertex `y`: `None` where the join carries nothing or
/// the two points are closer than their offset bounds.
#[inline(always)]
pub(super) fn join(m: MisMode, sampling: Sampling, z: &End, y: &End) -> Option<Joined> {
    let d = y.x - z.x;
    let dist2 = d.length_squared();
    if !positive(dist2) {
        return None;
    }
    let dir = d / dist2.sqrt();
    let (f_cam, cam_fwd, cam_rev) = z.mat.eval_pdfs(z.w, dir, z.n, sampling)?;
    let (f_light, light_fwd, light_rev) = y.mat.eval_pdfs(y.w, -dir, y.n, sampling)?;
    let (cos_cam, cos_light) = (dir.dot(z.n).abs(), dir.dot(y.n).abs());
    let w = mis::weight_connect(
        m, &z.mis, &y.mis, cam_fwd, cam_rev, light_fwd, light_rev, cos_cam, cos_light, dist2,
    );
    let value = z.beta * f_cam * f_light * y.beta * (cos_cam * cos_light / dist2 * w);
    if !positive(value.max_element()) {
        return None;
    }
    let ray = join_ray(z.x, z.n, z.err, y.x, y.n, y.err)?;
    Some(Joined {
        ray,
        value,
        weight: w,
    })
}

/// How an end takes part in lane joins.
#[derive(Clone, Copy, Debug, PartialEq)]
enum LaneBsdf {
    /// Diffuse, importance sampled: `f = albedo / π`; `nf` the normal on the side of `w`,
    /// `rev = cos_o / π` the density of sampling `w` from any direction.
    Lanes { nf: Vec3, f: Vec3, rev: f32 },
    /// Joined by [`join`].
    Scalar,
    /// Joins nothing ([`Material::eval_pdfs`] is `None` for every direction).
    Nothing,
}

#[inline(always)]
fn lane_bsdf(mat: &Material, sampling: Sampling, w: Vec3, n: Vec3) -> LaneBsdf {
    match (mat, sampling) {
        (Material::Diffuse { albedo }, Sampling::Importance) => {
            let (nf, cos_o) = facing(w, n);
            let f = *albedo * INV_PI;
            if cos_o <= 0.0 || f == Vec3::ZERO {
                LaneBsdf::Nothing
            } else {
                LaneBsdf::Lanes {
                    nf,
                    f,
                    rev: cos_o * INV_PI,
                }
            }
        }
        _ => LaneBsdf::Scalar,
    }
}

/// A camera vertex prepared for [`join8`].
#[derive(Clone, Copy, Debug)]
pub(super) struct CameraEnd {
    x: Vec3,
    n: Vec3,
    nf: Vec3,
    f: Vec3,
    beta: Vec3,
    err: f32,
    /// The camera factor of [`mis::weight_connect`]: `dvcm + dvc · mis(rev)`.
    term: f64,
}

/// A camera vertex as the joins take it.
#[derive(Clone, Copy, Debug)]
pub(super) enum Prepared {
    Lanes(CameraEnd),
    Scalar,
    Nothing,
}

impl CameraEnd {
    /// The vertex as an [`End`] again, with its material, direction `w` toward the
    /// previous vertex and MIS state.
    #[inline(always)]
    pub(super) fn end<'a>(&self, mat: &'a Material, w: Vec3, mis: SubpathMis) -> End<'a> {
        End {
            mat,
            x: self.x,
            n: self.n,
            w,
            err: self.err,
            beta: self.beta,
            mis,
        }
    }

    #[inline(always)]
    pub(super) fn prepare(m: MisMode, sampling: Sampling, z: &End) -> Prepared {
        match lane_bsdf(z.mat, sampling, z.w, z.n) {
            LaneBsdf::Lanes { nf, f, rev } => Prepared::Lanes(CameraEnd {
                x: z.x,
                n: z.n,
                nf,
                f,
                beta: z.beta,
                err: z.err,
                term: z.mis.dvcm + z.mis.dvc * m.mis(rev as f64),
            }),
            LaneBsdf::Scalar => Prepared::Scalar,
            LaneBsdf::Nothing => Prepared::Nothing,
        }
    }
}

/// Up to four consecutive light vertices of one slot, field by field, as [`join8`] reads
/// them.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LightBlock {
    x: [[f32; HALF]; 3],
    n: [[f32; HALF]; 3],
    nf: [[f32; HALF]; 3],
    f: [[f32; HALF]; 3],
    beta: [[f32; HALF]; 3],
    err: [f32; HALF],
    /// The light factor of [`mis::weight_connect`]: `dvcm + dvc · mis(rev)`.
    term: [f64; HALF],
    /// Segments from the light.
    pub depth: [i32; HALF],
    /// Bit `l`: lane `l` joins in lanes.
    pub lanes: u8,
    /// Bit `l`: lane `l` is joined by [`join`] instead.
    pub scalar: u8,
}

impl LightBlock {
    /// Sets lane `l` to light vertex `y`.
    #[inline]
    pub(super) fn set(&mut self, l: usize, m: MisMode, sampling: Sampling, y: &End, depth: i32) {
        let bit = 1u8 << l;
        self.depth[l] = depth;
        match lane_bsdf(y.mat, sampling, y.w, y.n) {
            LaneBsdf::Lanes { nf, f, rev } => {
                for c in 0..3 {
                    self.x[c][l] = y.x[c];
                    self.n[c][l] = y.n[c];
                    self.nf[c][l] = nf[c];
                    self.f[c][l] = f[c];
                    self.beta[c][l] = y.beta[c];
                }
                self.err[l] = y.err;
                self.term[l] = y.mis.dvcm + y.mis.dvc * m.mis(rev as f64);
                self.lanes |= bit;
            }
            LaneBsdf::Scalar => self.scalar |= bit,
            LaneBsdf::Nothing => {}
        }
    }
}

/// The joins of one [`join8`] batch: lane `l` carries light if bit `l` of `bits` is set.
pub(super) struct Joined8 {
    pub bits: u32,
    /// The shadow rays (`active` not set).
    pub rays: Ray8,
    pub value: [f32x8; 3],
    pub weight: [f32; LANES],
}

impl Joined8 {
    /// Lane `l`'s join, if it carries light.
    #[cfg(test)]
    fn get(&self, l: usize) -> Option<Joined> {
        (self.bits & (1 << l) != 0).then(|| self.lane(l))
    }

    /// Lane `l`'s join, meaningful only if bit `l` of `bits` is set.
    #[cfg(test)]
    fn lane(&self, l: usize) -> Joined {
        let v = |c: usize| self.value[c].as_array()[l];
        Joined {
            ray: self.rays.lane(l),
            value: Vec3::new(v(0), v(1), v(2)),
            weight: self.weight[l],
        }
    }
}

/// The pinhole camera as [`splat8`] sees it (the fields of [`crate::camera::Camera`] that
/// [`crate::camera::Camera::project`] and BDPT's `see` read).
#[derive(Clone, Copy, Debug)]
pub(super) struct Eye {
    pub eye: DVec3,
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    pub px_per_x: f64,
    pub px_per_y: f64,
    pub width: u32,
    pub height: u32,
    pub near: f64,
    /// Image-plane area at unit distance, as f32.
    pub area: f32,
}

impl Eye {
    pub(super) fn of(cam: &Camera) -> Eye {
        let (px_per_x, px_per_y) = cam.px_per();
        Eye {
            eye: cam.eye,
            forward: cam.forward,
            right: cam.right,
            up: cam.up,
            px_per_x,
            px_per_y,
            width: cam.width,
            height: cam.height,
            near: cam.near,
            area: cam.image_plane_area() as f32,
        }
    }
}

/// The camera splats of one [`splat8`] batch: lane `l` adds to `pixel[l]` if bit `l` of
/// `bits` is set.
#[derive(Clone, Copy, Debug)]
pub(super) struct Splat8 {
    pub bits: u32,
    /// The shadow rays toward the eye (`active` not set).
    pub rays: Ray8,
    pub value: [f32x8; 3],
    pub weight: f32x8,
    pub pixel: [u32; LANES],
}

/// `v` of two f64 halves as f32 lanes.
#[inline(always)]
fn narrow(lo: f64x4, hi: f64x4) -> f32x8 {
    let (a, b) = (lo.to_array(), hi.to_array());
    f32x8::new(std::array::from_fn(|l| {
        if l < HALF {
            a[l] as f32
        } else {
            b[l - HALF] as f32
        }
    }))
}

/// The light vertices of `ya` (lanes 0–3) and `yb` (lanes 4–7) seen by the camera and
/// splatted to the pixels they project to (strategies (s, 1), s >= 2): BDPT's `see` and
/// `splat_to_camera` in SIMD lanes, bit for bit, for the lanes set in lanes
/// ([`LightBlock::lanes`]). `weighted` for BDPT's MIS weight (light tracing weighs 1).
#[inline(always)]
pub(super) fn splat8(
    m: MisMode,
    weighted: bool,
    cam: &Eye,
    ya: &LightBlock,
    yb: &LightBlock,
) -> Splat8 {
    let zero = f32x8::ZERO;
    let (yx, yn, ynf) = (cat3(&ya.x, &yb.x), cat3(&ya.n, &yb.n), cat3(&ya.nf, &yb.nf));
    let seen = see8(cam, yx);
    let to_eye = seen.to_eye;
    let err = cat(&ya.err, &yb.err);
    let o = offset(yx, yn, dot8(to_eye, yn).simd_ge(zero).select(err, -err));
    let rays = aim8(cam, o, err);
    let (dist2, cos_cam) = (seen.dist2, seen.cos_cam);
    // Diffuse `eval_pdfs` toward the eye (cos_o > 0 and f != 0 hold in lanes).
    let cos_i = dot8(to_eye, ynf);
    let cos_y = dot8(to_eye, yn).abs();
    let area = f32x8::splat(cam.area);
    let w8 = if weighted {
        // mis::weight_to_camera with camera_pdf_w(area, cos_cam) = 1 / (A cos³).
        let cam_pdf = f32x8::ONE / (area * cos_cam * cos_cam * cos_cam);
        let (cam_pdf_a, cos_y_a, dist2_a) =
            (cam_pdf.to_array(), cos_y.to_array(), dist2.to_array());
        let mut w = [0.0f32; LANES];
        for (k, y) in [ya, yb].into_iter().enumerate() {
            let hl = k * HALF;
            let d = mis4(m, widen(&dist2_a, hl));
            let w_light = mis4(m, widen(&cam_pdf_a, hl) * widen(&cos_y_a, hl)) * f64x4::new(y.term);
            let wh = (d / (w_light + d)).to_array();
            for (o, x) in w[hl..hl + HALF].iter_mut().zip(wh) {
                *o = x as f32;
            }
        }
        f32x8::new(w)
    } else {
        f32x8::ONE
    };
    // value = beta * f * (cos_y / (dist2 * area * cos_cam³) * w).
    let cos3 = cos_cam * cos_cam * cos_cam;
    let s = cos_y / (dist2 * area * cos3) * w8;
    let (ybeta, yf) = (cat3(&ya.beta, &yb.beta), cat3(&ya.f, &yb.f));
    let value: [f32x8; 3] = std::array::from_fn(|c| ybeta[c] * yf[c] * s);
    let ok = !cos_i.simd_le(zero) & rays.tmax.simd_gt(zero) & max_element8(value).simd_gt(zero);
    Splat8 {
        bits: ok.to_bitmask() & seen.bits,
        rays,
        value,
        weight: w8,
        pixel: seen.pixel,
    }
}

/// The rays from eight points `o` (already pushed off their surfaces) aimed at the eye and
/// ending at the near plane, less `err`: `bdpt::see`'s shadow ray, in `f64x4` halves.
#[inline(always)]
pub(super) fn aim8(cam: &Eye, o: [f32x8; 3], err: f32x8) -> Ray8 {
    let oa = o.map(|v| v.to_array());
    let dot = |a: &[f64x4; 3], b: &[f64x4; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let fw = [cam.forward.x, cam.forward.y, cam.forward.z].map(f64x4::splat);
    let (mut dir, mut reach) = ([[f64x4::ZERO; 3]; 2], [f64x4::ZERO; 2]);
    for k in 0..2 {
        let hl = k * HALF;
        let eye = [cam.eye.x, cam.eye.y, cam.eye.z];
        let to_o: [f64x4; 3] = std::array::from_fn(|c| f64x4::splat(eye[c]) - widen(&oa[c], hl));
        let dist = dot(&to_o, &to_o).sqrt();
        let depth = -dot(&to_o, &fw);
        dir[k] = to_o.map(|v| v / dist);
        reach[k] = dist - f64x4::splat(cam.near) * dist / depth;
    }
    let d = std::array::from_fn(|c| narrow(dir[0][c], dir[1][c]));
    Ray8::unmasked(o, d, f32x8::ZERO, narrow(reach[0], reach[1]) - err)
}

/// Eight points as the camera sees them ([`see8`]).
pub(super) struct Seen8 {
    /// Bit `l`: lane `l`'s point projects into the image, beyond the near plane.
    pub bits: u32,
    /// Unit direction toward the eye.
    pub to_eye: [f32x8; 3],
    /// Squared distance from the eye, cosine at the camera, the pixel.
    pub dist2: f32x8,
    pub cos_cam: f32x8,
    pub pixel: [u32; LANES],
}

/// BDPT's `see` of eight points `x` in SIMD lanes, bit for bit (its f64 projection a half,
/// four lanes, at a time); the caller offsets the shadow ray's origin and ends it.
#[inline(always)]
pub(super) fn see8(cam: &Eye, x: [f32x8; 3]) -> Seen8 {
    let (w, h) = (cam.width as f64, cam.height as f64);
    let (hw, hh) = (f64x4::splat(0.5 * w), f64x4::splat(0.5 * h));
    let sp = |v: DVec3| [f64x4::splat(v.x), f64x4::splat(v.y), f64x4::splat(v.z)];
    let (eye, fw, rt, up) = (sp(cam.eye), sp(cam.forward), sp(cam.right), sp(cam.up));
    let dot = |a: &[f64x4; 3], b: &[f64x4; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let near = f64x4::splat(cam.near);
    let z64 = f64x4::ZERO;
    let xa = x.map(|v| v.to_array());
    let mut seen = 0u32;
    let mut to_eye64 = [[z64; 3]; 2];
    let (mut d2s, mut cos64, mut pxs, mut pys) = ([z64; 2], [z64; 2], [z64; 2], [z64; 2]);
    for k in 0..2 {
        let hl = k * HALF;
        let v = [
            widen(&xa[0], hl) - eye[0],
            widen(&xa[1], hl) - eye[1],
            widen(&xa[2], hl) - eye[2],
        ];
        let depth = dot(&v, &fw);
        let inv = f64x4::ONE / depth;
        let px = dot(&v, &rt) * inv * f64x4::splat(cam.px_per_x) + hw;
        let py = hh - dot(&v, &up) * inv * f64x4::splat(cam.px_per_y);
        let ok = depth.simd_gt(z64)
            & px.simd_ge(z64)
            & py.simd_ge(z64)
            & px.simd_lt(f64x4::splat(w))
            & py.simd_lt(f64x4::splat(h))
            & !depth.simd_le(near);
        let d2 = dot(&v, &v);
        let d = d2.sqrt();
        let inv_d = f64x4::ONE / d;
        // -v exactly (a zero keeps its sign flipped), then scaled.
        let neg = f64x4::splat(-1.0);
        to_eye64[k] = [v[0] * neg * inv_d, v[1] * neg * inv_d, v[2] * neg * inv_d];
        d2s[k] = d2;
        cos64[k] = depth * inv_d;
        pxs[k] = px;
        pys[k] = py;
        seen |= ok.to_bitmask() << hl;
    }
    let (px, py) = (
        [pxs[0].to_array(), pxs[1].to_array()],
        [pys[0].to_array(), pys[1].to_array()],
    );
    Seen8 {
        bits: seen,
        to_eye: [
            narrow(to_eye64[0][0], to_eye64[1][0]),
            narrow(to_eye64[0][1], to_eye64[1][1]),
            narrow(to_eye64[0][2], to_eye64[1][2]),
        ],
        dist2: narrow(d2s[0], d2s[1]),
        cos_cam: narrow(cos64[0], cos64[1]),
        pixel: std::array::from_fn(|l| {
            let (x, y) = (px[l / HALF][l % HALF], py[l / HALF][l % HALF]);
            (y as u32).min(cam.height - 1) * cam.width + (x as u32).min(cam.width - 1)
        }),
    }
}

/// `a` in lanes 0–3, `b` in lanes 4–7.
#[inline(always)]
pub(super) fn pair_i32(a: i32, b: i32) -> i32x8 {
    i32x8::new([a, a, a, a, b, b, b, b])
}

/// Block `a`'s lanes in lanes 0–3, `b`'s in 4–7.
#[inline(always)]
pub(super) fn cat_i32(a: &[i32; HALF], b: &[i32; HALF]) -> i32x8 {
    i32x8::new([a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]])
}

/// `a` in lanes 0–3, `b` in lanes 4–7.
#[inline(always)]
fn pair(a: f32, b: f32) -> f32x8 {
    f32x8::new([a, a, a, a, b, b, b, b])
}

#[inline(always)]
fn pair3(a: Vec3, b: Vec3) -> [f32x8; 3] {
    [pair(a.x, b.x), pair(a.y, b.y), pair(a.z, b.z)]
}

/// Block `a`'s lanes in lanes 0–3, `b`'s in 4–7.
#[inline(always)]
fn cat(a: &[f32; HALF], b: &[f32; HALF]) -> f32x8 {
    f32x8::new([a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]])
}

#[inline(always)]
fn cat3(a: &[[f32; HALF]; 3], b: &[[f32; HALF]; 3]) -> [f32x8; 3] {
    [cat(&a[0], &b[0]), cat(&a[1], &b[1]), cat(&a[2], &b[2])]
}

/// `a − b` of lane vectors.
#[inline(always)]
fn sub3(a: [f32x8; 3], b: [f32x8; 3]) -> [f32x8; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `x + n·s` of lane vectors (a point pushed off its surface by `s` along `n`).
#[inline(always)]
fn offset(x: [f32x8; 3], n: [f32x8; 3], s: f32x8) -> [f32x8; 3] {
    [x[0] + n[0] * s, x[1] + n[1] * s, x[2] + n[2] * s]
}

/// `Vec3::max_element` of lane vectors: `max(max(x, y), z)` with
/// `max(a, b) = if a > b { a } else { b }`.
#[inline(always)]
pub(super) fn max_element8(v: [f32x8; 3]) -> f32x8 {
    let m = v[0].simd_gt(v[1]).select(v[0], v[1]);
    m.simd_gt(v[2]).select(m, v[2])
}

/// `a·b` of lane vectors, in glam's order: `(x x' + y y') + z z'`.
#[inline(always)]
pub(super) fn dot8(a: [f32x8; 3], b: [f32x8; 3]) -> f32x8 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub(super) fn mis4(m: MisMode, x: f64x4) -> f64x4 {
    match m {
        MisMode::Power => x * x,
        MisMode::Balance => x,
        MisMode::Uniform => x.simd_gt(f64x4::ZERO).select(f64x4::ONE, f64x4::ZERO),
    }
}

/// Lanes `h .. h + 4` of `v`, widened.
#[inline(always)]
pub(super) fn widen(v: &[f32; LANES], h: usize) -> f64x4 {
    f64x4::new([
        v[h] as f64,
        v[h + 1] as f64,
        v[h + 2] as f64,
        v[h + 3] as f64,
    ])
}

/// Camera vertex `za` joined to the four light vertices of `ya` (lanes 0–3) and `zb` to
/// those of `yb` (lanes 4–7), in SIMD lanes. A lane whose light vertex is set in lanes
/// ([`LightBlock::lanes`]) is [`join`] of its pair, bit for bit; the caller masks out the
/// other lanes.
#[inline(always)]
pub(super) fn join8(
    m: MisMode,
    za: &CameraEnd,
    ya: &LightBlock,
    zb: &CameraEnd,
    yb: &LightBlock,
) -> Joined8 {
    let zero = f32x8::ZERO;
    let (zx, zn, znf) = (pair3(za.x, zb.x), pair3(za.n, zb.n), pair3(za.nf, zb.nf));
    let (yx, yn, ynf) = (cat3(&ya.x, &yb.x), cat3(&ya.n, &yb.n), cat3(&ya.nf, &yb.nf));
    let d = sub3(yx, zx);
    let dist2 = dot8(d, d);
    let len = dist2.sqrt();
    let dir = [d[0] / len, d[1] / len, d[2] / len];
    // Diffuse at both ends (`Material::eval_pdfs`): f = albedo/π, fwd = cos_i/π.
    let cos_i_z = dot8(dir, znf);
    // (-dir)·nf: negation is exact, so this is -(dir·nf) but for the sign of a zero,
    // which only lanes the test below drops can have.
    let cos_i_y = dot8(dir, ynf) * f32x8::splat(-1.0);
    // `!(a <= 0)` keeps NaN going, as `eval_pdfs` does.
    let ok = dist2.simd_gt(zero) & !cos_i_z.simd_le(zero) & !cos_i_y.simd_le(zero);
    let inv_pi = f32x8::splat(INV_PI);
    let cam_fwd = (cos_i_z * inv_pi).to_array();
    let light_fwd = (cos_i_y * inv_pi).to_array();
    let cos_cam = dot8(dir, zn).abs();
    let cos_light = dot8(dir, yn).abs();
    // mis::weight_connect, four lanes (one half) at a time in f64.
    let (cos_cam_a, cos_light_a, dist2_a) =
        (cos_cam.to_array(), cos_light.to_array(), dist2.to_array());
    let mut w = [0.0f32; LANES];
    for (h, z, y) in [(0, za, ya), (HALF, zb, yb)] {
        let d2 = mis4(m, widen(&dist2_a, h));
        let w_light = mis4(m, widen(&cam_fwd, h) * widen(&cos_light_a, h)) * f64x4::new(y.term);
        let w_camera = mis4(m, widen(&light_fwd, h) * widen(&cos_cam_a, h)) * f64x4::splat(z.term);
        let wh = (d2 / (w_light + d2 + w_camera)).to_array();
        for (o, x) in w[h..h + HALF].iter_mut().zip(wh) {
            *o = x as f32;
        }
    }
    let w8 = f32x8::new(w);
    // value = z.beta * f_cam * f_light * y.beta * (cos_cam * cos_light / dist2 * w).
    let s = cos_cam * cos_light / dist2 * w8;
    let (zbeta, zf) = (pair3(za.beta, zb.beta), pair3(za.f, zb.f));
    let (ybeta, yf) = (cat3(&ya.beta, &yb.beta), cat3(&ya.f, &yb.f));
    let value: [f32x8; 3] = std::array::from_fn(|c| zbeta[c] * zf[c] * yf[c] * ybeta[c] * s);
    let ok = ok & max_element8(value).simd_gt(zero);
    // join_ray, then shadow_ray with err_y = 0.
    let ey = cat(&ya.err, &yb.err);
    let y_off = offset(yx, yn, dot8(d, yn).simd_le(zero).select(ey, -ey));
    let to = sub3(y_off, zx);
    let ez = pair(za.err, zb.err);
    let o = offset(zx, zn, dot8(to, zn).simd_ge(zero).select(ez, -ez));
    let dd = sub3(y_off, o);
    let dist = dot8(dd, dd).sqrt();
    let tmax = dist - zero;
    let ok = ok & tmax.simd_gt(zero);
    let rd = [dd[0] / dist, dd[1] / dist, dd[2] / dist];
    Joined8 {
        bits: ok.to_bitmask(),
        rays: Ray8::unmasked(o, rd, zero, tmax),
        value,
        weight: w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::GaussianLobe;
    use crate::rng::Rng;
    use crate::sampling::uniform_sphere;

    fn bits(j: &Joined) -> ([u32; 3], [u32; 3], u32, [u32; 3], u32) {
        let v = |v: Vec3| v.to_array().map(f32::to_bits);
        (
            v(j.ray.origin),
            v(j.ray.dir),
            j.ray.tmax.to_bits(),
            v(j.value),
            j.weight.to_bits(),
        )
    }

    /// Every lane of [`join8`] whose light vertex is set in lanes equals [`join`] of its pair
    /// bit for bit, and the others are marked for [`join`] (glossy, uniform sampling) or
    /// join nothing (black, lit from behind) exactly where `join` says so; on random pairs
    /// near and far, facing toward and away, for every MIS mode.
    #[test]
    fn eight_lane_joins_match_scalar_bit_for_bit() {
        let mats = [
            Material::Diffuse {
                albedo: Vec3::new(0.7, 0.2, 0.05),
            },
            Material::Diffuse {
                albedo: Vec3::new(0.0, 0.5, 0.0),
            },
            Material::Diffuse { albedo: Vec3::ZERO },
            Material::Glossy {
                albedo: Vec3::splat(0.8),
                lobe: GaussianLobe::new(0.1),
            },
        ];
        let mut rng = Rng::stream(5, 6, 7);
        let vertex = |rng: &mut Rng, toward: Vec3, at: Option<Vec3>| {
            let scale = [1e-3f32, 1.0, 50.0][(rng.f32() * 3.0) as usize];
            let r = |rng: &mut Rng| (rng.f32() - 0.5) * scale;
            let x = at.unwrap_or_else(|| toward + Vec3::new(r(rng), r(rng), r(rng)));
            let n = uniform_sphere([rng.f32(), rng.f32()]);
            let mut w = uniform_sphere([rng.f32(), rng.f32()]);
            // Most ends face the other end, so most joins carry light.
            if rng.f32() < 0.8 && (w.dot(n) < 0.0) != ((toward - x).dot(n) < 0.0) {
                w = -w;
            }
            let mat = &mats[[0, 0, 0, 1, 1, 2, 3][(rng.f32() * 7.0) as usize]];
            End {
                mat,
                x,
                n,
                w,
                err: 1e-6 * scale * rng.f32(),
                beta: Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 3.0,
                mis: SubpathMis {
                    dvcm: (rng.f32() as f64 * 40.0 - 20.0).exp(),
                    dvc: (rng.f32() as f64 * 40.0 - 20.0).exp(),
                },
            }
        };
        let (mut in_lanes, mut joined, mut scalar, mut nothing) = (0, 0, 0, 0);
        for round in 0..10_000 {
            let sampling = if round % 10 == 9 {
                Sampling::Uniform
            } else {
                Sampling::Importance
            };
            let centre = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 4.0;
            let zs = [
                vertex(&mut rng, centre, None),
                vertex(&mut rng, centre, None),
            ];
            let ys: Vec<End> = (0..LANES)
                .map(|l| {
                    // A zero-length join now and then.
                    let at = (rng.f32() < 0.05).then_some(zs[l / HALF].x);
                    vertex(&mut rng, zs[l / HALF].x, at)
                })
                .collect();
            for m in [MisMode::Power, MisMode::Balance, MisMode::Uniform] {
                let mut blocks = [LightBlock::default(); 2];
                for (l, y) in ys.iter().enumerate() {
                    blocks[l / HALF].set(l % HALF, m, sampling, y, 1);
                }
                let prepared = zs.map(|z| CameraEnd::prepare(m, sampling, &z));
                let (Prepared::Lanes(za), Prepared::Lanes(zb)) = (prepared[0], prepared[1]) else {
                    // A camera end the lanes do not take joins nothing, or goes through
                    // `join` whole.
                    for (z, p) in zs.iter().zip(prepared) {
                        if let Prepared::Nothing = p {
                            for y in &ys {
                                assert!(join(m, sampling, z, y).is_none(), "round {round}");
                            }
                        }
                    }
                    continue;
                };
                let got = join8(m, &za, &blocks[0], &zb, &blocks[1]);
                for (l, y) in ys.iter().enumerate() {
                    let (z, block, bit) = (&zs[l / HALF], &blocks[l / HALF], 1 << (l % HALF));
                    let want = join(m, sampling, z, y);
                    if block.lanes & bit != 0 {
                        in_lanes += 1;
                        assert_eq!(
                            got.get(l).as_ref().map(bits),
                            want.as_ref().map(bits),
                            "round {round} lane {l} {m:?}"
                        );
                        joined += usize::from(want.is_some());
                    } else if block.scalar & bit != 0 {
                        scalar += 1;
                    } else {
                        nothing += 1;
                        assert!(want.is_none(), "round {round} lane {l}: joins light");
                    }
                }
            }
        }
        assert!(in_lanes > 40_000, "only {in_lanes} lane joins");
        assert!(joined > 20_000, "only {joined} lane joins carried light");
        assert!(scalar > 10_000, "only {scalar} joins left to `join`");
        assert!(nothing > 5_000, "only {nothing} lanes joining nothing");
    }
}
