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
//! instead of one per ratio.
//!
//! The quantities are f64: with the power heuristic they are products of squared density
//! ratios along the path, which leave f32's range on long paths or tiny lights (a 7-segment
//! path with density 1e-35 already overflows it).

use crate::lanes::{D, F, Lanes, M, Real};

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
    /// The heuristic applied to density ratios.
    #[inline(always)]
    pub fn mis<T: Real>(self, x: T) -> T {
        match self {
            MisMode::Power => x * x,
            MisMode::Balance => x,
            MisMode::Uniform => T::select(x.gt(T::zero()), T::one(), T::zero()),
        }
    }
}

/// The running MIS quantities of a subpath at its current vertex.
#[derive(Clone, Copy, Debug, Default)]
pub struct SubpathMis<L: Lanes> {
    pub dvcm: D<L>,
    pub dvc: D<L>,
}

/// One end of a connection, as its weight reads it: the density with which this end's
/// BSDF takes the connection's direction (`fwd`), the density of its own predecessor's
/// direction given the connection (`rev`), and the connection's cosine at this end.
#[derive(Clone, Copy, Debug)]
pub struct End<L: Lanes> {
    pub fwd: F<L>,
    pub rev: F<L>,
    pub cos: F<L>,
}

/// A camera path's hit on an emitter point `y` (strategy (0, t)).
#[derive(Clone, Copy, Debug)]
pub struct EmitterHit<L: Lanes> {
    /// `t = 2`: the emitter seen directly, where the only other strategy is (1, 1), which
    /// picks `y` by area with density `area_pdf`.
    pub direct: M<L>,
    pub area_pdf: F<L>,
    /// Otherwise: next-event estimation from the previous camera vertex would pick `y` with
    /// `nee_pdf_w` per steradian there (`cos_light` at `y`, `dist2` the segment's squared
    /// length), and a light subpath starting at `y` toward that vertex with
    /// `emission_pdf_w`.
    pub nee_pdf_w: F<L>,
    pub cos_light: F<L>,
    pub dist2: F<L>,
    pub emission_pdf_w: F<L>,
}

/// Next-event estimation at a camera vertex (strategy (1, t)).
#[derive(Clone, Copy, Debug)]
pub struct NextEvent<L: Lanes> {
    /// The light point was chosen with `nee_pdf_w` per steradian at the vertex.
    pub nee_pdf_w: F<L>,
    /// The vertex's end of the connection.
    pub bsdf: End<L>,
    /// A light subpath from the light point toward the vertex has `emission_pdf_w`;
    /// `cos_light` at the light point.
    pub emission_pdf_w: F<L>,
    pub cos_light: F<L>,
}

impl<L: Lanes> SubpathMis<L> {
    /// Camera subpaths whose first ray has density `cam_pdf_w` per steradian (image
    /// normalised).
    #[inline(always)]
    pub fn camera(m: MisMode, cam_pdf_w: F<L>) -> Self {
        SubpathMis {
            dvcm: m.mis(D::<L>::one() / L::widen(cam_pdf_w)),
            dvc: D::<L>::zero(),
        }
    }

    /// Light subpaths at their first hit `y1`, emitted from `y0` with density
    /// `emission_pdf_w` (light selection × area × direction), where next-event estimation
    /// from `y1` would pick `y0` with density `nee_pdf_w` per steradian at `y1`; `cos_y0`,
    /// `cos_y1` are the cosines of the segment at either end.
    #[inline(always)]
    pub fn light_first_hit(
        m: MisMode,
        nee_pdf_w: F<L>,
        emission_pdf_w: F<L>,
        cos: [F<L>; 2],
    ) -> Self {
        let (nee, emit) = (L::widen(nee_pdf_w), L::widen(emission_pdf_w));
        let (c0, c1) = (L::widen(cos[0]), L::widen(cos[1]));
        let inv = D::<L>::one() / (emit * c1);
        SubpathMis {
            dvcm: m.mis(nee * c0 * inv),
            dvc: m.mis(c0 * inv),
        }
    }

    /// Arriving at new vertices over segments of squared length `dist2`, with cosine `cos`
    /// (> 0) at the new vertex.
    #[inline(always)]
    pub fn hit(&mut self, m: MisMode, dist2: F<L>, cos: F<L>) {
        let inv = D::<L>::one() / m.mis(L::widen(cos));
        self.dvcm *= m.mis(L::widen(dist2)) * inv;
        self.dvc *= inv;
    }

    /// Leaving vertices in sampled directions with cosine `cos_out` (> 0), density
    /// `dir_pdf`, and reverse density `rev_pdf` (of sampling the arrival direction given the
    /// new one); `delta` lanes made a specular choice.
    #[inline(always)]
    pub fn scatter(
        &mut self,
        m: MisMode,
        cos_out: F<L>,
        (dir_pdf, rev_pdf): (F<L>, F<L>),
        delta: M<L>,
    ) {
        let (cos_out, dir_pdf, rev_pdf) = (L::widen(cos_out), L::widen(dir_pdf), L::widen(rev_pdf));
        let delta = L::mask_to_d(delta);
        let inv = D::<L>::one() / dir_pdf;
        let dvc = m.mis(cos_out * inv) * (self.dvc * m.mis(rev_pdf) + self.dvcm);
        let dvcm = m.mis(inv);
        self.dvc = D::<L>::select(delta, self.dvc * m.mis(cos_out), dvc);
        self.dvcm = D::<L>::select(delta, D::<L>::zero(), dvcm);
    }

    /// This subpath's factor in a connection at an end with reverse density `rev`:
    /// `dvcm + dvc · mis(rev)`.
    #[inline(always)]
    fn factor(&self, m: MisMode, rev: F<L>) -> D<L> {
        self.dvcm + self.dvc * m.mis(L::widen(rev))
    }
}

/// `d / (d + others)`, narrowed.
#[inline(always)]
fn share<L: Lanes>(d: D<L>, others: D<L>) -> F<L> {
    L::narrow(d / (others + d))
}

/// Weight of a camera path that hits an emitter (strategy (0, t)).
#[inline(always)]
pub fn weight_emitter_hit<L: Lanes>(m: MisMode, cam: &SubpathMis<L>, e: &EmitterHit<L>) -> F<L> {
    let one = D::<L>::one();
    let direct = L::narrow(one / (one + m.mis(L::widen(e.area_pdf)) * cam.dvcm));
    let d = m.mis(L::widen(e.dist2));
    let w_camera = m.mis(L::widen(e.nee_pdf_w) * L::widen(e.cos_light)) * cam.dvcm
        + m.mis(L::widen(e.emission_pdf_w)) * cam.dvc * d;
    F::<L>::select(e.direct, direct, L::narrow(d / (d + w_camera)))
}

/// Weight of next-event estimation at a camera vertex (strategy (1, t)).
#[inline(always)]
pub fn weight_nee<L: Lanes>(m: MisMode, cam: &SubpathMis<L>, e: &NextEvent<L>) -> F<L> {
    let cos_light = L::widen(e.cos_light);
    let d = m.mis(L::widen(e.nee_pdf_w) * cos_light);
    let w_light = m.mis(L::widen(e.bsdf.fwd) * cos_light);
    let w_camera =
        m.mis(L::widen(e.emission_pdf_w) * L::widen(e.bsdf.cos)) * cam.factor(m, e.bsdf.rev);
    L::narrow(d / (w_light + d + w_camera))
}

/// Weight of connecting light vertex `y` to the camera (strategy (s, 1), s >= 2): a camera
/// ray would take that direction with `cam_pdf_w` per steradian at the eye (`y.cos` at
/// `y`, `dist2` from the eye); `y.rev` is the density of `y`'s predecessor given the
/// camera direction.
#[inline(always)]
pub fn weight_to_camera<L: Lanes>(
    m: MisMode,
    light: &SubpathMis<L>,
    cam_pdf_w: F<L>,
    y: &End<L>,
    dist2: F<L>,
) -> F<L> {
    let d = m.mis(L::widen(dist2));
    let w_light = m.mis(L::widen(cam_pdf_w) * L::widen(y.cos)) * light.factor(m, y.rev);
    share::<L>(d, w_light)
}

/// Weight of splatting a light's start point to the camera (strategy (1, 1)): it was
/// chosen by area with `area_pdf`; a camera ray would reach it with `cam_pdf_w` per
/// steradian (`cos_y` at the point, `dist2` from the eye).
#[inline(always)]
pub fn weight_light_point_to_camera<L: Lanes>(
    m: MisMode,
    cam_pdf_w: F<L>,
    cos_y: F<L>,
    dist2: F<L>,
    area_pdf: F<L>,
) -> F<L> {
    let d = m.mis(L::widen(dist2) * L::widen(area_pdf));
    L::narrow(d / (d + m.mis(L::widen(cam_pdf_w) * L::widen(cos_y))))
}

/// Weight of joining camera vertex `z` and light vertex `y` (strategy (s, t), s, t >= 2),
/// `dist2` apart.
#[inline(always)]
pub fn weight_connect<L: Lanes>(
    m: MisMode,
    (cam, z): (&SubpathMis<L>, &End<L>),
    (light, y): (&SubpathMis<L>, &End<L>),
    dist2: F<L>,
) -> F<L> {
    let d = m.mis(L::widen(dist2));
    let w_light = m.mis(L::widen(z.fwd) * L::widen(y.cos)) * light.factor(m, y.rev);
    let w_camera = m.mis(L::widen(y.fwd) * L::widen(z.cos)) * cam.factor(m, z.rev);
    L::narrow(d / (w_light + d + w_camera))
}
