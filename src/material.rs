//! Materials (BSDFs): diffuse, the paper's glossy Gaussian lobe, mirror, glass.
//!
//! Conventions: `wo` points from the surface toward where the light goes (the camera side
//! of a camera path), `wi` toward where it comes from; both unit. `n` is the geometric unit
//! normal (outward for spheres). Diffuse, glossy and mirror surfaces are two-sided; glass
//! uses the side of `n` to tell entering from leaving.

use std::f32::consts::TAU;

use glam::Vec3;

use crate::rng::Rng;
use crate::sampling::{
    INV_PI, UNIFORM_HEMISPHERE_PDF, angle_between, cosine_hemisphere, reflect, to_world,
    uniform_hemisphere,
};

/// How non-delta BSDFs draw directions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// Cosine for diffuse, the Gaussian lobe for glossy.
    Importance,
    /// Uniform over the hemisphere (the paper's first, failing, estimator).
    Uniform,
}

/// Which quantity a path carries: radiance (camera paths) or importance (light paths).
/// Refraction is not symmetric: radiance crossing into a denser medium is compressed by
/// `(η_t/η_i)²`, importance is not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    Radiance,
    Importance,
}

/// The paper's strongly reflective lobe: a Gaussian in the angle θ to the mirror direction,
/// `k(θ) = exp(-θ²/2σ²) / C(σ)`, normalised over the whole sphere of directions
/// (`∫ k dω = 1`). It is sampled exactly: θ from the Rayleigh density
/// `θ exp(-θ²/2σ²)/σ²` truncated to [0, π] by inversion, accepted with probability
/// `sin θ / θ`, which leaves θ with density `∝ exp(-θ²/2σ²) sin θ` — that is, the direction
/// has density `k` per steradian, exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianLobe {
    /// Width in radians.
    pub sigma: f32,
    inv_2s2: f32,
    /// `1 / C(σ)`.
    norm: f32,
    /// Rayleigh mass on [0, π]: `1 - exp(-π²/2σ²)`.
    trunc: f32,
}

/// Rejection attempts before a lobe sample gives up (and the path ends). Each attempt is
/// accepted with probability > 0.6 for σ <= 90°, so 64 failures have probability < 1e-25.
const MAX_TRIES: usize = 64;

impl GaussianLobe {
    pub fn new(sigma: f32) -> Self {
        let s = sigma as f64;
        // C(σ) = 2π ∫_0^π exp(-θ²/2σ²) sin θ dθ by composite Simpson over the part of
        // [0, π] where the integrand is not negligible.
        let hi = (12.0 * s).min(std::f64::consts::PI);
        let n = 8192;
        let h = hi / n as f64;
        let g = |t: f64| (-t * t / (2.0 * s * s)).exp() * t.sin();
        let mut sum = g(0.0) + g(hi);
        for i in 1..n {
            sum += g(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        let c = std::f64::consts::TAU * sum * h / 3.0;
        GaussianLobe {
            sigma,
            inv_2s2: (1.0 / (2.0 * s * s)) as f32,
            norm: (1.0 / c) as f32,
            trunc: -(-(std::f64::consts::PI * std::f64::consts::PI) / (2.0 * s * s)).exp_m1()
                as f32,
        }
    }

    /// `1 / 2σ²`.
    pub fn inv_2s2(&self) -> f32 {
        self.inv_2s2
    }

    /// `1 / C(σ)`, the normalisation.
    pub fn norm(&self) -> f32 {
        self.norm
    }

    /// The Rayleigh mass on [0, π], `1 - exp(-π²/2σ²)`.
    pub fn trunc(&self) -> f32 {
        self.trunc
    }

    /// Density per steradian of a direction at angle `theta` from the lobe axis.
    #[inline]
    pub fn density(&self, theta: f32) -> f32 {
        (-theta * theta * self.inv_2s2).exp() * self.norm
    }

    /// A direction around +z with density [`GaussianLobe::density`], or `None` if the
    /// rejection loop gives up (probability < 1e-25).
    pub fn sample(&self, rng: &mut Rng) -> Option<Vec3> {
        for _ in 0..MAX_TRIES {
            let u = rng.f32();
            let theta = self.sigma * (-2.0 * (-u * self.trunc).ln_1p()).sqrt();
            let accept = rng.f32();
            let (s, c) = theta.sin_cos();
            let phi = TAU * rng.f32();
            if accept * theta <= s || theta == 0.0 {
                let (sp, cp) = crate::sampling::sin_cos(phi);
                return Some(Vec3::new(s * cp, s * sp, c));
            }
        }
        None
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// Lambertian: `f = albedo / π`.
    Diffuse { albedo: Vec3 },
    /// `f = albedo · k(θ) / max(cos θi, cos θo)`, θ the angle between `wi` and the mirror
    /// direction of `wo`. Reciprocal (the angle is symmetric under reflection, and so is the
    /// max), energy-conserving (`∫ f cos θi dωi <= albedo ∫ k = albedo`), and a mirror in the
    /// limit σ → 0 (where θi = θo). Sampled from `k` over the whole sphere; a sample below
    /// the horizon carries zero, which keeps the estimator unbiased.
    Glossy { albedo: Vec3, lobe: GaussianLobe },
    /// A perfect mirror.
    Mirror { reflectance: Vec3 },
    /// A smooth dielectric with exact Fresnel reflectance.
    Glass { ior: f32, tint: Vec3 },
}

/// One sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// `f · |cos θi| / pdf`.
    pub weight: Vec3,
    /// Density per steradian (meaningless for delta samples).
    pub pdf: f32,
    /// Density with which sampling from `wi` would draw `wo` (the reverse direction, which
    /// BDPT's MIS quantities need); meaningless for delta samples.
    pub rev_pdf: f32,
    pub delta: bool,
}

/// The normal flipped to the side of `wo`, and `cos θo` against it.
#[inline]
pub(crate) fn facing(wo: Vec3, n: Vec3) -> (Vec3, f32) {
    let c = wo.dot(n);
    if c < 0.0 { (-n, -c) } else { (n, c) }
}

/// Unpolarised Fresnel reflectance of a dielectric interface.
#[inline]
pub fn fresnel(cos_i: f32, cos_t: f32, eta_i: f32, eta_t: f32) -> f32 {
    let rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    0.5 * (rs * rs + rp * rp)
}

impl Material {
    /// Whether the BSDF is a delta distribution (no light sampling, no connections).
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self, Material::Mirror { .. } | Material::Glass { .. })
    }

    /// `f(wo, wi)` of a non-delta material (zero for delta materials).
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, n: Vec3) -> Vec3 {
        let (nf, cos_o) = facing(wo, n);
        let cos_i = wi.dot(nf);
        if cos_i <= 0.0 || cos_o <= 0.0 {
            return Vec3::ZERO;
        }
        match self {
            Material::Diffuse { albedo } => *albedo * INV_PI,
            Material::Glossy { albedo, lobe } => {
                let r = reflect(wo, nf);
                *albedo * (lobe.density(angle_between(wi, r)) / cos_i.max(cos_o))
            }
            _ => Vec3::ZERO,
        }
    }

    /// `f(wo, wi)` together with the densities with which [`Material::sample`] draws `wi`
    /// from `wo` and `wo` from `wi`, as MIS at a connection needs all three; `None` where `f`
    /// is zero (and for delta materials). One lobe evaluation serves all three for glossy
    /// surfaces: the angle between `wi` and the mirror direction of `wo` is the angle
    /// between `wo` and the mirror direction of `wi`.
    #[inline(always)]
    pub fn eval_pdfs(
        &self,
        wo: Vec3,
        wi: Vec3,
        n: Vec3,
        sampling: Sampling,
    ) -> Option<(Vec3, f32, f32)> {
        let (nf, cos_o) = facing(wo, n);
        let cos_i = wi.dot(nf);
        if cos_i <= 0.0 || cos_o <= 0.0 {
            return None;
        }
        let (f, fwd, rev) = match (self, sampling) {
            (Material::Diffuse { albedo }, Sampling::Importance) => {
                (*albedo * INV_PI, cos_i * INV_PI, cos_o * INV_PI)
            }
            (Material::Diffuse { albedo }, Sampling::Uniform) => (
                *albedo * INV_PI,
                UNIFORM_HEMISPHERE_PDF,
                UNIFORM_HEMISPHERE_PDF,
            ),
            (Material::Glossy { albedo, lobe }, _) => {
                let k = lobe.density(angle_between(wi, reflect(wo, nf)));
                let p = match sampling {
                    Sampling::Importance => k,
                    Sampling::Uniform => UNIFORM_HEMISPHERE_PDF,
                };
                (*albedo * (k / cos_i.max(cos_o)), p, p)
            }
            _ => return None,
        };
        (f != Vec3::ZERO).then_some((f, fwd, rev))
    }

    /// Density per steradian with which [`Material::sample`] draws `wi` (non-delta).
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3, n: Vec3, sampling: Sampling) -> f32 {
        let (nf, _) = facing(wo, n);
        let cos_i = wi.dot(nf);
        match (self, sampling) {
            (Material::Diffuse { .. } | Material::Glossy { .. }, Sampling::Uniform)
                if cos_i > 0.0 =>
            {
                UNIFORM_HEMISPHERE_PDF
            }
            (Material::Diffuse { .. }, Sampling::Importance) => cos_i.max(0.0) * INV_PI,
            (Material::Glossy { lobe, .. }, Sampling::Importance) => {
                lobe.density(angle_between(wi, reflect(wo, nf)))
            }
            _ => 0.0,
        }
    }

    /// Draws `wi` for `wo`; `None` when the sample carries nothing (below the horizon, or a
    /// lobe sample that gave up).
    #[inline(always)]
    pub fn sample(
        &self,
        wo: Vec3,
        n: Vec3,
        rng: &mut Rng,
        sampling: Sampling,
        transport: Transport,
    ) -> Option<BsdfSample> {
        match self {
            Material::Diffuse { albedo } => sample_diffuse(*albedo, wo, n, rng, sampling),
            Material::Glossy { albedo, lobe } => match sampling {
                Sampling::Importance => sample_lobe(*albedo, lobe, wo, n, rng),
                Sampling::Uniform => {
                    let (nf, _) = facing(wo, n);
                    let wi = to_world(uniform_hemisphere([rng.f32(), rng.f32()]), nf);
                    let f = self.eval(wo, wi, n);
                    Some(BsdfSample {
                        wi,
                        weight: f * (wi.dot(nf).max(0.0) / UNIFORM_HEMISPHERE_PDF),
                        pdf: UNIFORM_HEMISPHERE_PDF,
                        rev_pdf: UNIFORM_HEMISPHERE_PDF,
                        delta: false,
                    })
                }
            },
            Material::Mirror { reflectance } => {
                let (nf, _) = facing(wo, n);
                Some(BsdfSample::delta(reflect(wo, nf), *reflectance))
            }
            Material::Glass { ior, tint } => Some(sample_glass(*ior, *tint, wo, n, rng, transport)),
        }
    }
}

impl BsdfSample {
    /// A specular sample (its densities are meaningless).
    #[inline(always)]
    fn delta(wi: Vec3, weight: Vec3) -> BsdfSample {
        BsdfSample {
            wi,
            weight,
            pdf: 0.0,
            rev_pdf: 0.0,
            delta: true,
        }
    }
}

/// A diffuse direction: cosine-weighted, or uniform over the hemisphere.
#[inline(always)]
fn sample_diffuse(
    albedo: Vec3,
    wo: Vec3,
    n: Vec3,
    rng: &mut Rng,
    sampling: Sampling,
) -> Option<BsdfSample> {
    let (nf, cos_o) = facing(wo, n);
    let u = [rng.f32(), rng.f32()];
    match sampling {
        Sampling::Importance => {
            let l = cosine_hemisphere(u);
            if l.z <= 0.0 {
                return None;
            }
            Some(BsdfSample {
                wi: to_world(l, nf),
                weight: albedo,
                pdf: l.z * INV_PI,
                rev_pdf: cos_o * INV_PI,
                delta: false,
            })
        }
        Sampling::Uniform => {
            let l = uniform_hemisphere(u);
            Some(BsdfSample {
                wi: to_world(l, nf),
                weight: albedo * (2.0 * l.z),
                pdf: UNIFORM_HEMISPHERE_PDF,
                rev_pdf: UNIFORM_HEMISPHERE_PDF,
                delta: false,
            })
        }
    }
}

/// A glossy direction drawn from the Gaussian lobe around the mirror direction.
#[inline(always)]
fn sample_lobe(
    albedo: Vec3,
    lobe: &GaussianLobe,
    wo: Vec3,
    n: Vec3,
    rng: &mut Rng,
) -> Option<BsdfSample> {
    let (nf, cos_o) = facing(wo, n);
    let r = reflect(wo, nf);
    let wi = to_world(lobe.sample(rng)?, r);
    let cos_i = wi.dot(nf);
    if cos_i <= 0.0 || cos_o <= 0.0 {
        return None;
    }
    // The lobe is symmetric: wo is at the same angle from the mirror direction of wi, so
    // the reverse density is the forward one.
    let pdf = lobe.density(angle_between(wi, r));
    Some(BsdfSample {
        wi,
        weight: albedo * (cos_i / cos_i.max(cos_o)),
        pdf,
        rev_pdf: pdf,
        delta: false,
    })
}

/// Reflection or refraction at a smooth dielectric, chosen by the Fresnel reflectance.
/// Radiance crossing into the denser medium is scaled by `(η_i/η_t)²`; importance is not.
#[inline(always)]
fn sample_glass(
    ior: f32,
    tint: Vec3,
    wo: Vec3,
    n: Vec3,
    rng: &mut Rng,
    transport: Transport,
) -> BsdfSample {
    let cos_n = wo.dot(n);
    let entering = cos_n > 0.0;
    let (eta_i, eta_t, nf) = if entering {
        (1.0, ior, n)
    } else {
        (ior, 1.0, -n)
    };
    let c = cos_n.abs();
    let eta = eta_i / eta_t;
    let sin2_t = eta * eta * (1.0 - c * c).max(0.0);
    let u = rng.f32();
    if sin2_t >= 1.0 {
        return BsdfSample::delta(reflect(wo, nf), tint); // total internal reflection
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    if u < fresnel(c, cos_t, eta_i, eta_t) {
        return BsdfSample::delta(reflect(wo, nf), tint);
    }
    let wi = (-wo * eta + nf * (eta * c - cos_t)).normalize();
    let scale = match transport {
        Transport::Radiance => eta * eta,
        Transport::Importance => 1.0,
    };
    BsdfSample::delta(wi, tint * scale)
}
