//! Materials as a scene describes them: diffuse, the paper's glossy Gaussian lobe, mirror,
//! glass. Their BSDFs are evaluated and sampled in lanes by [`crate::bsdf`]; the methods
//! here are that code at width one, for one direction at a time.

use glam::Vec3;

use crate::bsdf::{Bsdf, MaterialParams};
use crate::lanes::{Int, W1};
use crate::rng::Rng;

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
    pub fn density(&self, theta: f32) -> f32 {
        Bsdf::<W1>::of(&Material::Glossy {
            albedo: Vec3::ONE,
            lobe: *self,
        })
        .lobe_density(theta)
    }

    /// A direction around +z with density [`GaussianLobe::density`], or `None` if the
    /// rejection loop gives up (probability < 1e-25).
    pub fn sample(&self, rng: &mut Rng) -> Option<Vec3> {
        let glossy = Material::Glossy {
            albedo: Vec3::ONE,
            lobe: *self,
        };
        let (d, found) = Bsdf::<W1>::of(&glossy).lobe_direction(rng.lane(), true);
        found.then(|| d.into())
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
    /// A smooth dielectric: Fresnel reflectance exactly, or by Schlick's approximation.
    Glass {
        ior: f32,
        tint: Vec3,
        fresnel: Fresnel,
    },
}

/// How glass computes its reflectance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Fresnel {
    /// The Fresnel equations for unpolarised light.
    #[default]
    Exact,
    /// Schlick's `R₀ + (1 - R₀)(1 - cos θ)⁵`, θ the angle on the outer side (smallpt's).
    Schlick,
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

/// Unpolarised Fresnel reflectance of a dielectric interface.
pub fn fresnel(cos_i: f32, cos_t: f32, eta_i: f32, eta_t: f32) -> f32 {
    crate::bsdf::fresnel::<W1>(cos_i, cos_t, eta_i, eta_t)
}

impl Material {
    /// Whether the BSDF is a delta distribution (no light sampling, no connections).
    pub fn is_delta(&self) -> bool {
        matches!(self, Material::Mirror { .. } | Material::Glass { .. })
    }

    fn bsdf(&self) -> Bsdf<W1> {
        Bsdf::<W1>::of(self)
    }

    /// `f(wo, wi)` (zero for delta materials).
    pub fn eval(&self, wo: Vec3, wi: Vec3, n: Vec3) -> Vec3 {
        self.bsdf()
            .eval(wo.into(), wi.into(), n.into(), Sampling::Importance)
            .f
            .into()
    }

    /// `f(wo, wi)` with the densities with which [`Material::sample`] draws `wi` from `wo`
    /// and `wo` from `wi`; `None` where `f` is zero (and for delta materials).
    pub fn eval_pdfs(
        &self,
        wo: Vec3,
        wi: Vec3,
        n: Vec3,
        sampling: Sampling,
    ) -> Option<(Vec3, f32, f32)> {
        let e = self.bsdf().eval(wo.into(), wi.into(), n.into(), sampling);
        e.ok.then(|| (e.f.into(), e.pdf, e.rev_pdf))
    }

    /// Density per steradian with which [`Material::sample`] draws `wi` (non-delta).
    pub fn pdf(&self, wo: Vec3, wi: Vec3, n: Vec3, sampling: Sampling) -> f32 {
        self.bsdf().pdf(wo.into(), wi.into(), n.into(), sampling)
    }

    /// Draws `wi` for `wo`; `None` when the sample carries nothing (below the horizon, or a
    /// lobe sample that gave up).
    pub fn sample(
        &self,
        wo: Vec3,
        n: Vec3,
        rng: &mut Rng,
        sampling: Sampling,
        transport: Transport,
    ) -> Option<BsdfSample> {
        let s = self
            .bsdf()
            .sample(wo.into(), n.into(), rng.lane(), true, (sampling, transport));
        s.ok.then(|| BsdfSample {
            wi: s.wi.into(),
            weight: s.weight.into(),
            pdf: s.pdf,
            rev_pdf: s.rev_pdf,
            delta: s.delta,
        })
    }
}

impl Bsdf<W1> {
    /// The BSDF of one material.
    pub fn of(m: &Material) -> Self {
        Bsdf::gather(&[MaterialParams::of(m)], <i32 as Int>::splat(0))
    }
}
