//! The four BSDFs, evaluated and sampled in lanes: each lane may hold a different material
//! (its parameters gathered from the scene's [`MaterialParams`] table), and each
//! material's formulas run for the lanes that hold it. At width 1 that is a plain match on
//! the material.
//!
//! Conventions: `wo` points from the surface toward where the light goes (the camera side
//! of a camera path), `wi` toward where it comes from; both unit. `n` is the geometric unit
//! normal (outward for spheres). Diffuse, glossy and mirror surfaces are two-sided; glass
//! uses the side of `n` to tell entering from leaving.

use std::f32::consts::TAU;

use crate::lanes::{Bits, F, I, Int, Lanes, M, Mask, Real, Row, V, V3, math, rows};
use crate::material::{Fresnel, Material, Sampling, Transport};
use crate::sampler::{Draws, Slot};
use crate::warp::{
    INV_PI, UNIFORM_HEMISPHERE_PDF, angle_between, cosine_hemisphere, facing, reflect, to_world,
    uniform_hemisphere,
};

/// Rejection attempts before a lobe sample gives up (and the path ends). Each attempt is
/// accepted with probability > 0.6 for σ <= 90°, so 64 failures have probability < 1e-25.
const MAX_TRIES: usize = 64;

/// A material as lanes read it: one record of eight words ([`Row`]), gathered whole. Word
/// 0 is the kind with the Schlick flag of glass ([`KIND_BITS`], [`SCHLICK_BIT`]); words 1–3
/// the albedo (diffuse, glossy), reflectance (mirror) or tint (glass); words 4–7 the
/// parameters of the kind: the Gaussian lobe's width σ, `1/2σ²`, `1/C(σ)` and its Rayleigh
/// mass on [0, π] (glossy), or the index of refraction (glass).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaterialParams(Row);

/// Where [`MaterialParams`] keeps each word.
const TAG: usize = 0;
const COLOUR: usize = 1;
const SIGMA: usize = 4;
const INV_2S2: usize = 5;
const NORM: usize = 6;
const TRUNC: usize = 7;
const IOR: usize = 4;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Kind {
    #[default]
    Diffuse,
    Glossy,
    Mirror,
    Glass,
}

/// A material's kind and Schlick flag as one integer ([`MaterialParams`]' word 0): the kind
/// in the low bits.
const KIND_BITS: i32 = 0b11;
const SCHLICK_BIT: i32 = 0b100;
const _: () = assert!(Kind::Glass as i32 <= KIND_BITS);

impl MaterialParams {
    pub fn of(m: &Material) -> MaterialParams {
        let mut row = Row::default();
        let (tag, colour) = match *m {
            Material::Diffuse { albedo } => (Kind::Diffuse as i32, albedo),
            Material::Glossy { albedo, lobe } => {
                row.0[SIGMA] = lobe.sigma;
                row.0[INV_2S2] = lobe.inv_2s2();
                row.0[NORM] = lobe.norm();
                row.0[TRUNC] = lobe.trunc();
                (Kind::Glossy as i32, albedo)
            }
            Material::Mirror { reflectance } => (Kind::Mirror as i32, reflectance),
            Material::Glass { ior, tint, fresnel } => {
                row.0[IOR] = ior;
                let schlick = if fresnel == Fresnel::Schlick {
                    SCHLICK_BIT
                } else {
                    0
                };
                (Kind::Glass as i32 | schlick, tint)
            }
        };
        row.set_int(TAG, tag);
        row.0[COLOUR..COLOUR + 3].copy_from_slice(&colour.to_array());
        MaterialParams(row)
    }
}

/// Each lane's material.
#[derive(Clone, Copy, Debug, Default)]
pub struct Bsdf<L: Lanes> {
    pub diffuse: M<L>,
    pub glossy: M<L>,
    pub mirror: M<L>,
    pub glass: M<L>,
    colour: V<L>,
    sigma: F<L>,
    inv_2s2: F<L>,
    norm: F<L>,
    trunc: F<L>,
    ior: F<L>,
    /// Glass lanes that use Schlick's reflectance.
    schlick: M<L>,
}

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample<L: Lanes> {
    pub wi: V<L>,
    /// `f · |cos θi| / pdf`.
    pub weight: V<L>,
    /// Density per steradian (meaningless for delta samples).
    pub pdf: F<L>,
    /// Density with which sampling from `wi` would draw `wo` (the reverse direction, which
    /// BDPT's MIS quantities need); meaningless for delta samples.
    pub rev_pdf: F<L>,
    pub delta: M<L>,
    /// Lanes that have a sample (not below the horizon, not a lobe sample that gave up).
    pub ok: M<L>,
}

impl<L: Lanes> BsdfSample<L> {
    fn none() -> Self {
        BsdfSample {
            wi: V3::zero(),
            weight: V3::zero(),
            pdf: F::<L>::zero(),
            rev_pdf: F::<L>::zero(),
            delta: M::<L>::from_bool(false),
            ok: M::<L>::from_bool(false),
        }
    }

    /// `s` in the lanes of `m`, `self` in the others.
    #[inline(always)]
    fn merge(self, m: M<L>, s: BsdfSample<L>) -> Self {
        let f = |a: F<L>, b: F<L>| F::<L>::select(m, a, b);
        BsdfSample {
            wi: V3::select(m, s.wi, self.wi),
            weight: V3::select(m, s.weight, self.weight),
            pdf: f(s.pdf, self.pdf),
            rev_pdf: f(s.rev_pdf, self.rev_pdf),
            delta: (m & s.delta) | (!m & self.delta),
            ok: (m & s.ok) | (!m & self.ok),
        }
    }
}

/// `f(wo, wi)` and the densities of sampling `wi` from `wo` and `wo` from `wi`.
#[derive(Clone, Copy, Debug)]
pub struct BsdfEval<L: Lanes> {
    pub f: V<L>,
    pub pdf: F<L>,
    pub rev_pdf: F<L>,
    /// Lanes where `f` is not zero (never for delta materials).
    pub ok: M<L>,
}

#[inline(always)]
fn c<L: Lanes>(x: f32) -> F<L> {
    F::<L>::splat(x)
}

impl<L: Lanes> Bsdf<L> {
    /// Lane `l` takes material `ids[l]` of `table`.
    #[inline(always)]
    pub fn gather(table: &[MaterialParams], ids: I<L>) -> Self {
        let w = rows::<L>(|l| &table[ids.lane(l) as usize].0);
        let tag = w[TAG].to_bits();
        let kind = |k: Kind| (tag & I::<L>::splat(KIND_BITS)).eq(I::<L>::splat(k as i32));
        Bsdf {
            diffuse: kind(Kind::Diffuse),
            glossy: kind(Kind::Glossy),
            mirror: kind(Kind::Mirror),
            glass: kind(Kind::Glass),
            colour: V3::new(w[COLOUR], w[COLOUR + 1], w[COLOUR + 2]),
            sigma: w[SIGMA],
            inv_2s2: w[INV_2S2],
            norm: w[NORM],
            trunc: w[TRUNC],
            ior: w[IOR],
            schlick: (tag & I::<L>::splat(SCHLICK_BIT)).eq(I::<L>::splat(SCHLICK_BIT)),
        }
    }

    /// Lanes whose BSDF is a delta distribution (no light sampling, no connections).
    #[inline(always)]
    pub fn is_delta(&self) -> M<L> {
        self.mirror | self.glass
    }

    /// The Gaussian lobe's density per steradian at angle `theta` from its axis.
    #[inline(always)]
    pub(crate) fn lobe_density(&self, theta: F<L>) -> F<L> {
        math::exp_neg(-theta * theta * self.inv_2s2) * self.norm
    }

    /// `f(wo, wi)` with both densities, as MIS at a connection needs them; zero (`ok`
    /// clear) where `f` is zero and for delta materials. One lobe evaluation serves all
    /// three for glossy surfaces: the angle between `wi` and the mirror direction of `wo` is
    /// the angle between `wo` and the mirror direction of `wi`.
    #[inline(always)]
    pub fn eval(&self, wo: V<L>, wi: V<L>, n: V<L>, sampling: Sampling) -> BsdfEval<L> {
        let zero = F::<L>::zero();
        let (nf, cos_o) = facing::<L>(wo, n);
        let cos_i = wi.dot(nf);
        let front = cos_i.gt(zero) & cos_o.gt(zero);
        let uniform = c::<L>(UNIFORM_HEMISPHERE_PDF);
        let mut e = BsdfEval {
            f: V3::zero(),
            pdf: zero,
            rev_pdf: zero,
            ok: M::<L>::from_bool(false),
        };
        let diffuse = front & self.diffuse;
        if diffuse.any() {
            let f = self.colour * c::<L>(INV_PI);
            let (fwd, rev) = match sampling {
                Sampling::Importance => (cos_i * c::<L>(INV_PI), cos_o * c::<L>(INV_PI)),
                Sampling::Uniform => (uniform, uniform),
            };
            e = BsdfEval {
                f: V3::select(diffuse, f, e.f),
                pdf: F::<L>::select(diffuse, fwd, e.pdf),
                rev_pdf: F::<L>::select(diffuse, rev, e.rev_pdf),
                ok: diffuse,
            };
        }
        let glossy = front & self.glossy;
        if glossy.any() {
            let k = self.lobe_density(angle_between::<L>(wi, reflect::<L>(wo, nf)));
            let f = self.colour * (k / cos_i.max(cos_o));
            let p = match sampling {
                Sampling::Importance => k,
                Sampling::Uniform => uniform,
            };
            e = BsdfEval {
                f: V3::select(glossy, f, e.f),
                pdf: F::<L>::select(glossy, p, e.pdf),
                rev_pdf: F::<L>::select(glossy, p, e.rev_pdf),
                ok: e.ok | glossy,
            };
        }
        let ne = |a: F<L>| Real::ne(a, zero);
        let nonzero = ne(e.f.x) | ne(e.f.y) | ne(e.f.z);
        e.ok = e.ok & nonzero;
        e
    }

    /// The density per steradian with which [`Bsdf::sample`] draws `wi` for `wo` (non-delta
    /// materials; 0 for delta ones).
    #[inline(always)]
    pub fn pdf(&self, wo: V<L>, wi: V<L>, n: V<L>, sampling: Sampling) -> F<L> {
        let zero = F::<L>::zero();
        let (nf, _) = facing::<L>(wo, n);
        let cos_i = wi.dot(nf);
        match sampling {
            Sampling::Uniform => {
                let m = (self.diffuse | self.glossy) & cos_i.gt(zero);
                F::<L>::select(m, c::<L>(UNIFORM_HEMISPHERE_PDF), zero)
            }
            Sampling::Importance => {
                let mut p = F::<L>::select(self.diffuse, cos_i.max(zero) * c::<L>(INV_PI), zero);
                if self.glossy.any() {
                    let k = self.lobe_density(angle_between::<L>(wi, reflect::<L>(wo, nf)));
                    p = F::<L>::select(self.glossy, k, p);
                }
                p
            }
        }
    }

    /// Draws `wi` for `wo` in the lanes of `live`, each lane from its own sample's draws;
    /// `ok` is clear where the sample carries nothing.
    #[inline(always)]
    pub fn sample(
        &self,
        wo: V<L>,
        n: V<L>,
        draws: &mut Draws<L>,
        live: M<L>,
        mode: (Sampling, Transport),
    ) -> BsdfSample<L> {
        let (sampling, transport) = mode;
        let mut s = BsdfSample::none();
        let m = live & self.diffuse;
        if m.any() {
            s = s.merge(m, self.sample_diffuse(wo, n, draws, m, sampling));
        }
        let m = live & self.glossy;
        if m.any() {
            let g = match sampling {
                Sampling::Importance => self.sample_lobe(wo, n, draws, m),
                Sampling::Uniform => self.sample_glossy_uniform(wo, n, draws, m),
            };
            s = s.merge(m, g);
        }
        let m = live & self.mirror;
        if m.any() {
            let (nf, _) = facing::<L>(wo, n);
            s = s.merge(m, delta(reflect::<L>(wo, nf), self.colour));
        }
        let m = live & self.glass;
        if m.any() {
            s = s.merge(m, self.sample_glass(wo, n, draws, m, transport));
        }
        s
    }

    /// A diffuse direction: cosine-weighted, or uniform over the hemisphere.
    #[inline(always)]
    fn sample_diffuse(
        &self,
        wo: V<L>,
        n: V<L>,
        draws: &mut Draws<L>,
        m: M<L>,
        sampling: Sampling,
    ) -> BsdfSample<L> {
        let (nf, cos_o) = facing::<L>(wo, n);
        let u = draws.get2(Slot::BsdfDir, m);
        match sampling {
            Sampling::Importance => {
                let l = cosine_hemisphere::<L>(u);
                BsdfSample {
                    wi: to_world::<L>(l, nf),
                    weight: self.colour,
                    pdf: l.z * c::<L>(INV_PI),
                    rev_pdf: cos_o * c::<L>(INV_PI),
                    delta: M::<L>::from_bool(false),
                    ok: l.z.gt(F::<L>::zero()),
                }
            }
            Sampling::Uniform => {
                let l = uniform_hemisphere::<L>(u);
                BsdfSample {
                    wi: to_world::<L>(l, nf),
                    weight: self.colour * (c::<L>(2.0) * l.z),
                    pdf: c::<L>(UNIFORM_HEMISPHERE_PDF),
                    rev_pdf: c::<L>(UNIFORM_HEMISPHERE_PDF),
                    delta: M::<L>::from_bool(false),
                    ok: M::<L>::from_bool(true),
                }
            }
        }
    }

    /// A glossy direction drawn from the Gaussian lobe around the mirror direction of `wo`.
    #[inline(always)]
    fn sample_lobe(&self, wo: V<L>, n: V<L>, draws: &mut Draws<L>, m: M<L>) -> BsdfSample<L> {
        let (nf, cos_o) = facing::<L>(wo, n);
        let r = reflect::<L>(wo, nf);
        let (local, found) = self.lobe_direction(draws, m);
        let wi = to_world::<L>(local, r);
        let cos_i = wi.dot(nf);
        let zero = F::<L>::zero();
        // The lobe is symmetric: wo is at the same angle from the mirror direction of wi,
        // so the reverse density is the forward one.
        let pdf = self.lobe_density(angle_between::<L>(wi, r));
        BsdfSample {
            wi,
            weight: self.colour * (cos_i / cos_i.max(cos_o)),
            pdf,
            rev_pdf: pdf,
            delta: M::<L>::from_bool(false),
            ok: found & cos_i.gt(zero) & cos_o.gt(zero),
        }
    }

    /// A direction around +z with the lobe's density, exactly: θ from the Rayleigh density
    /// `θ exp(-θ²/2σ²)/σ²` truncated to [0, π] by inversion, accepted with probability
    /// `sin θ / θ`, which leaves θ with density `∝ exp(-θ²/2σ²) sin θ`. Lanes draw until
    /// they accept (three numbers a try); `found` is clear in lanes that gave up.
    #[inline(always)]
    pub(crate) fn lobe_direction(&self, draws: &mut Draws<L>, m: M<L>) -> (V<L>, M<L>) {
        let mut pending = m;
        let mut dir = V3::zero();
        for k in 0..MAX_TRIES {
            if !pending.any() {
                break;
            }
            // The first try takes the budget's numbers (θ and φ the direction's pair, the
            // acceptance the lobe's number), later tries extra ones.
            let ([u, v], accept) = if k == 0 {
                draws.get2_around(Slot::BsdfDir, Slot::BsdfLobe, pending)
            } else {
                let u = draws.extra(pending);
                let accept = draws.extra(pending);
                ([u, draws.extra(pending)], accept)
            };
            let theta = self.sigma * (c::<L>(-2.0) * math::ln_1p(-u * self.trunc)).sqrt();
            let (s, co) = math::sin_cos(theta);
            let phi = c::<L>(TAU) * v;
            let took = pending & ((accept * theta).le(s) | theta.eq(F::<L>::zero()));
            if took.any() {
                let (sp, cp) = math::sin_cos(phi);
                dir = V3::select(took, V3::new(s * cp, s * sp, co), dir);
            }
            pending = pending & !took;
        }
        (dir, m & !pending)
    }

    /// A glossy surface's direction drawn uniformly over the hemisphere.
    #[inline(always)]
    fn sample_glossy_uniform(
        &self,
        wo: V<L>,
        n: V<L>,
        draws: &mut Draws<L>,
        m: M<L>,
    ) -> BsdfSample<L> {
        let (nf, _) = facing::<L>(wo, n);
        let u = draws.get2(Slot::BsdfDir, m);
        let wi = to_world::<L>(uniform_hemisphere::<L>(u), nf);
        let f = self.eval(wo, wi, n, Sampling::Uniform).f;
        let cos = wi.dot(nf).max(F::<L>::zero());
        BsdfSample {
            wi,
            weight: f * (cos / c::<L>(UNIFORM_HEMISPHERE_PDF)),
            pdf: c::<L>(UNIFORM_HEMISPHERE_PDF),
            rev_pdf: c::<L>(UNIFORM_HEMISPHERE_PDF),
            delta: M::<L>::from_bool(false),
            ok: M::<L>::from_bool(true),
        }
    }

    /// Reflection or refraction at a smooth dielectric, chosen by the Fresnel reflectance.
    /// Radiance crossing into the denser medium is scaled by `(η_i/η_t)²`; importance is
    /// not.
    #[inline(always)]
    fn sample_glass(
        &self,
        wo: V<L>,
        n: V<L>,
        draws: &mut Draws<L>,
        m: M<L>,
        transport: Transport,
    ) -> BsdfSample<L> {
        let one = F::<L>::one();
        let cos_n = wo.dot(n);
        let entering = cos_n.gt(F::<L>::zero());
        let eta_i = F::<L>::select(entering, one, self.ior);
        let eta_t = F::<L>::select(entering, self.ior, one);
        let nf = V3::select(entering, n, -n);
        let co = cos_n.abs();
        let eta = eta_i / eta_t;
        let sin2_t = eta * eta * (one - co * co).max(F::<L>::zero());
        let u = draws.get1(Slot::BsdfLobe, m);
        let tir = sin2_t.ge(one);
        let cos_t = (one - F::<L>::select(tir, F::<L>::zero(), sin2_t)).sqrt();
        let mut r = fresnel::<L>(co, cos_t, eta_i, eta_t);
        if (m & self.schlick).any() {
            let s = schlick::<L>(self.ior, F::<L>::select(entering, co, cos_t));
            r = F::<L>::select(self.schlick, s, r);
        }
        let reflects = tir | u.lt(r);
        let refracted = (-wo * eta + nf * (eta * co - cos_t)).normalize();
        let scale = match transport {
            Transport::Radiance => eta * eta,
            Transport::Importance => one,
        };
        let wi = V3::select(reflects, reflect::<L>(wo, nf), refracted);
        let weight = V3::select(reflects, self.colour, self.colour * scale);
        delta(wi, weight)
    }
}

/// A specular sample (its densities are meaningless).
#[inline(always)]
fn delta<L: Lanes>(wi: V<L>, weight: V<L>) -> BsdfSample<L> {
    BsdfSample {
        wi,
        weight,
        pdf: F::<L>::zero(),
        rev_pdf: F::<L>::zero(),
        delta: M::<L>::from_bool(true),
        ok: M::<L>::from_bool(true),
    }
}

/// Schlick's approximation of a dielectric's reflectance, from the cosine on its outer
/// (index 1) side.
#[inline(always)]
pub fn schlick<L: Lanes>(ior: F<L>, cos_outside: F<L>) -> F<L> {
    let one = F::<L>::one();
    let r0 = (ior - one) / (ior + one);
    let r0 = r0 * r0;
    let c = one - cos_outside;
    let c2 = c * c;
    r0 + (one - r0) * (c2 * c2 * c)
}

/// Fresnel reflectance of unpolarised light at a smooth dielectric interface: `cos_i`,
/// `cos_t` the cosines on the incident and transmitted sides, `eta_i`, `eta_t` their
/// indices.
#[inline(always)]
pub fn fresnel<L: Lanes>(cos_i: F<L>, cos_t: F<L>, eta_i: F<L>, eta_t: F<L>) -> F<L> {
    let rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    c::<L>(0.5) * (rs * rs + rp * rp)
}
