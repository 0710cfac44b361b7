//! Multiple importance sampling for bidirectional path tracing, carried as two running
//! quantities per subpath vertex (`dvcm`, `dvc`, in the notation of Georgiev's
//! "Implementing Vertex Connection and Merging" and SmallVCM, without the merging terms), so
//! that the weight of any connection is O(1).
//!
//! Strategy `(s, t)`: `s` light-subpath vertices (`y0` on the light, …) and `t` camera-subpath
//! vertices (`z0` = the eye, `z1` = the first hit, …), joined by one segment; the path has
//! `s + t - 1` segments. Every weight here is `1 / (1 + Σ_k r_k)` with `r_k = mis(p_k / p)`
//! over the other strategies `k` that could have made the same path (`mis(x) = x²` for the
//! power heuristic, `x` for the balance heuristic, and `[x > 0]` for the paper's uniform
//! weighting). Delta vertices cannot be connected, which the recursion encodes by zeroing
//! `dvcm` after a delta scattering.
//!
//! Differences from SmallVCM, all so that the weights match how this renderer samples:
//! * next-event estimation samples a light by the cone it subtends from the shading point,
//!   so its density depends on that point: it is evaluated where it is needed (at a light
//!   subpath's first hit, and where a camera path hits an emitter) instead of being a
//!   property of the light point;
//! * the camera density is normalised over the whole image (`1 / (A cos³θ)` per steradian,
//!   `A` the image-plane area at unit distance), which folds SmallVCM's "light subpath
//!   count" into it: every pixel sample traces one light subpath;
//! * a light subpath's start point can itself be splatted to the camera (strategy (1, 1)),
//!   so that light tracing alone renders directly visible lights.
//!
//! Russian roulette is not part of these densities: the weights stay a partition of unity
//! over the strategies, which is all unbiasedness needs.
//!
//! Each heuristic is multiplicative (`mis(a / b) = mis(a) / mis(b)`), so a weight
//! `1 / (1 + Σ mis(a_k / b))` is taken as `mis(b) / (mis(b) + Σ mis(a_k))`: one division
//! instead of one per ratio (they sat on the critical path of every join).
//!
//! The quantities are f64: with the power heuristic they are products of squared density
//! ratios along the path, which leave f32's range on long paths or tiny lights (a 7-segment
//! path with density 1e-35 already overflows it).

/// Which weighting heuristic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MisMode {
    /// Veach's power heuristic, exponent 2.
    Power,
    /// Veach's balance heuristic.
    Balance,
    /// Every strategy that can make the path weighs the same (the paper's weighting).
    Uniform,
}

impl MisMode {
    /// The heuristic applied to a density ratio.
    #[inline]
    pub fn mis(self, x: f64) -> f64 {
        match self {
            MisMode::Power => x * x,
            MisMode::Balance => x,
            MisMode::Uniform => {
                if x > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// The running MIS quantities of a subpath at its current vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SubpathMis {
    pub dvcm: f64,
    pub dvc: f64,
}

impl SubpathMis {
    /// A camera subpath whose first ray has density `cam_pdf_w` per steradian (image
    /// normalised).
    #[inline]
    pub fn camera(m: MisMode, cam_pdf_w: f32) -> Self {
        SubpathMis {
            dvcm: m.mis(1.0 / cam_pdf_w as f64),
            dvc: 0.0,
        }
    }

    /// A light subpath at its first hit `y1`, emitted from `y0` with density
    /// `emission_pdf_w` (light selection × area × direction), where next-event estimation
    /// from `y1` would pick `y0` with density `nee_pdf_w` per steradian at `y1`;
    /// `cos_y0`, `cos_y1` are the cosines of the segment at either end.
    #[inline]
    pub fn light_first_hit(
        m: MisMode,
        nee_pdf_w: f32,
        emission_pdf_w: f32,
        cos_y0: f32,
        cos_y1: f32,
    ) -> Self {
        let (nee, emit, c0, c1) = (
            nee_pdf_w as f64,
            emission_pdf_w as f64,
            cos_y0 as f64,
            cos_y1 as f64,
        );
        let inv = 1.0 / (emit * c1);
        SubpathMis {
            dvcm: m.mis(nee * c0 * inv),
            dvc: m.mis(c0 * inv),
        }
    }

    /// Arriving at a new vertex over a segment of squared length `dist2`, with cosine `cos`
    /// (> 0) at the new vertex.
    #[inline]
    pub fn hit(&mut self, m: MisMode, dist2: f32, cos: f32) {
        let inv = 1.0 / m.mis(cos as f64);
        self.dvcm *= m.mis(dist2 as f64) * inv;
        self.dvc *= inv;
    }

    /// Leaving a vertex in a sampled direction with cosine `cos_out` (> 0), density
    /// `dir_pdf`, and reverse density `rev_pdf` (of sampling the arrival direction given the
    /// new one); `delta` for a specular choice.
    #[inline]
    pub fn scatter(&mut self, m: MisMode, cos_out: f32, dir_pdf: f32, rev_pdf: f32, delta: bool) {
        let (cos_out, dir_pdf, rev_pdf) = (cos_out as f64, dir_pdf as f64, rev_pdf as f64);
        if delta {
            self.dvcm = 0.0;
            self.dvc *= m.mis(cos_out);
        } else {
            let inv = 1.0 / dir_pdf;
            self.dvc = m.mis(cos_out * inv) * (self.dvc * m.mis(rev_pdf) + self.dvcm);
            self.dvcm = m.mis(inv);
        }
    }
}

/// Weight of a camera path that hits an emitter point `y` (strategy (0, t)).
///
/// For `t = 2` (the emitter seen directly) the only other strategy is (1, 1), which picks `y`
/// by area with density `area_pdf`. Otherwise next-event estimation from the previous camera
/// vertex would pick `y` with `nee_pdf_w` per steradian there (`cos_light` at `y`, `dist2`
/// the segment's squared length), and a light subpath starting at `y` toward that vertex with
/// `emission_pdf_w`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn weight_emitter_hit(
    m: MisMode,
    cam: &SubpathMis,
    direct_view: bool,
    area_pdf: f32,
    nee_pdf_w: f32,
    cos_light: f32,
    dist2: f32,
    emission_pdf_w: f32,
) -> f32 {
    if direct_view {
        return (1.0 / (1.0 + m.mis(area_pdf as f64) * cam.dvcm)) as f32;
    }
    let d = m.mis(dist2 as f64);
    let w_camera = m.mis(nee_pdf_w as f64 * cos_light as f64) * cam.dvcm
        + m.mis(emission_pdf_w as f64) * cam.dvc * d;
    (d / (d + w_camera)) as f32
}

/// Weight of next-event estimation at a camera vertex (strategy (1, t)): the light point was
/// chosen with `nee_pdf_w` per steradian; the vertex's BSDF would choose that direction with
/// `bsdf_pdf` and the reverse one with `bsdf_rev_pdf`; a light subpath from the light point
/// toward the vertex has `emission_pdf_w`; `cos_cam`, `cos_light` at either end.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn weight_nee(
    m: MisMode,
    cam: &SubpathMis,
    nee_pdf_w: f32,
    bsdf_pdf: f32,
    bsdf_rev_pdf: f32,
    emission_pdf_w: f32,
    cos_cam: f32,
    cos_light: f32,
) -> f32 {
    let (nee, emit, cos_light) = (nee_pdf_w as f64, emission_pdf_w as f64, cos_light as f64);
    let d = m.mis(nee * cos_light);
    let w_light = m.mis(bsdf_pdf as f64 * cos_light);
    let w_camera = m.mis(emit * cos_cam as f64) * (cam.dvcm + cam.dvc * m.mis(bsdf_rev_pdf as f64));
    (d / (w_light + d + w_camera)) as f32
}

/// Weight of connecting light vertex `y` to the camera (strategy (s, 1), s >= 2): a camera
/// ray would take that direction with `cam_pdf_w` per steradian at the eye (`cos_y` at `y`,
/// `dist2` from the eye); `y`'s BSDF samples the direction back toward its predecessor with
/// `light_rev_pdf` given the camera direction.
#[inline]
pub fn weight_to_camera(
    m: MisMode,
    light: &SubpathMis,
    cam_pdf_w: f32,
    cos_y: f32,
    dist2: f32,
    light_rev_pdf: f32,
) -> f32 {
    let d = m.mis(dist2 as f64);
    let w_light = m.mis(cam_pdf_w as f64 * cos_y as f64)
        * (light.dvcm + light.dvc * m.mis(light_rev_pdf as f64));
    (d / (w_light + d)) as f32
}

/// Weight of splatting a light's start point to the camera (strategy (1, 1)): it was chosen
/// by area with `area_pdf`; a camera ray would reach it with `cam_pdf_w` per steradian
/// (`cos_y` at the point, `dist2` from the eye).
#[inline]
pub fn weight_light_point_to_camera(
    m: MisMode,
    cam_pdf_w: f32,
    cos_y: f32,
    dist2: f32,
    area_pdf: f32,
) -> f32 {
    let d = m.mis(dist2 as f64 * area_pdf as f64);
    (d / (d + m.mis(cam_pdf_w as f64 * cos_y as f64))) as f32
}

/// Weight of joining camera vertex `z` and light vertex `y` (strategy (s, t), s, t >= 2):
/// `cam_pdf_w` is `z`'s BSDF density of the direction to `y`, `light_pdf_w` `y`'s of the
/// direction to `z`; `*_rev_pdf` each BSDF's density of its own predecessor given the
/// connection direction; `cos_cam`, `cos_light` the cosines at `z` and `y`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn weight_connect(
    m: MisMode,
    cam: &SubpathMis,
    light: &SubpathMis,
    cam_pdf_w: f32,
    cam_rev_pdf: f32,
    light_pdf_w: f32,
    light_rev_pdf: f32,
    cos_cam: f32,
    cos_light: f32,
    dist2: f32,
) -> f32 {
    let d = m.mis(dist2 as f64);
    let w_light = m.mis(cam_pdf_w as f64 * cos_light as f64)
        * (light.dvcm + light.dvc * m.mis(light_rev_pdf as f64));
    let w_camera = m.mis(light_pdf_w as f64 * cos_cam as f64)
        * (cam.dvcm + cam.dvc * m.mis(cam_rev_pdf as f64));
    (d / (w_light + d + w_camera)) as f32
}
