//! Every sampled distribution against its density (chi-square goodness of fit), and the
//! glossy lobe's energy conservation and reciprocity.

mod common;

use std::f64::consts::{PI, TAU};

use common::{chi2, chi2_z};
use glam::{DVec3, Vec3};
use neumann::lanes::W1;
use neumann::light::{LightDesc, Lights};
use neumann::material::{Fresnel, GaussianLobe, Material, Sampling, Transport, fresnel};
use neumann::rng::Rng;
use neumann::warp;

fn angle_between(a: Vec3, b: Vec3) -> f32 {
    warp::angle_between::<W1>(a.into(), b.into())
}

fn reflect(w: Vec3, n: Vec3) -> Vec3 {
    warp::reflect::<W1>(w.into(), n.into()).into()
}

fn to_world(local: Vec3, n: Vec3) -> Vec3 {
    warp::to_world::<W1>(local.into(), n.into()).into()
}

fn uniform_sphere(u: [f32; 2]) -> Vec3 {
    warp::uniform_sphere::<W1>(u).into()
}

/// Light 0 sampled from `x` with numbers `u`: the point and the direction toward it, and
/// its density.
fn light_sample(lights: &Lights, x: Vec3, u: [f32; 2]) -> Option<(Vec3, Vec3, f32)> {
    let s = lights.sample::<W1>(0, x.into(), u);
    s.ok.then(|| (s.point.into(), s.wi.into(), s.pdf))
}

fn light_pdf(lights: &Lights, x: Vec3, y: Vec3) -> f32 {
    lights.pdf::<W1>(0, x.into(), y.into())
}

/// Bins directions by (cos θ, φ) in the frame of `axis`, `nt × np` bins over
/// cos θ ∈ [zmin, 1] (directions below go to an "elsewhere" bin), and compares with
/// `density` (per steradian, in world directions) integrated over each bin by the midpoint
/// rule on a 24×24 grid. Returns the Wilson–Hilferty z of the chi-square.
fn fit_range(
    axis: Vec3,
    zmin: f64,
    n: u64,
    nt: usize,
    np: usize,
    mut sample: impl FnMut(&mut Rng) -> Option<Vec3>,
    density: impl Fn(Vec3) -> f64,
) -> f64 {
    let (t, b) = axis.any_orthonormal_pair();
    let span = 1.0 - zmin;
    let bin = |w: Vec3| {
        let l = Vec3::new(w.dot(t), w.dot(b), w.dot(axis));
        let zf = (l.z as f64 - zmin) / span;
        if zf < 0.0 {
            return None;
        }
        let ct = (zf * nt as f64).floor().clamp(0.0, nt as f64 - 1.0) as usize;
        let phi = (l.y as f64).atan2(l.x as f64).rem_euclid(TAU);
        let cp = (phi / TAU * np as f64).floor().clamp(0.0, np as f64 - 1.0) as usize;
        Some(ct * np + cp)
    };
    let mut counts = vec![0u64; nt * np];
    let mut rng = Rng::seeded(0xC41);
    for _ in 0..n {
        if let Some(i) = sample(&mut rng).and_then(bin) {
            counts[i] += 1;
        }
    }
    let sub = 24;
    let mut prob = vec![0.0; nt * np];
    for (i, p) in prob.iter_mut().enumerate() {
        let (ct, cp) = (i / np, i % np);
        let (dz, dphi) = (span / nt as f64, TAU / np as f64);
        for a in 0..sub {
            for c in 0..sub {
                let z = zmin + (ct as f64 + (a as f64 + 0.5) / sub as f64) * dz;
                let phi = (cp as f64 + (c as f64 + 0.5) / sub as f64) * dphi;
                let s = (1.0 - z * z).max(0.0).sqrt();
                let l = DVec3::new(s * phi.cos(), s * phi.sin(), z);
                let w = (t.as_dvec3() * l.x + b.as_dvec3() * l.y + axis.as_dvec3() * l.z).as_vec3();
                *p += density(w) * dz * dphi / (sub * sub) as f64;
            }
        }
    }
    let (c2, dof) = chi2(&counts, &prob, n);
    chi2_z(c2, dof)
}

fn fit(
    axis: Vec3,
    n: u64,
    nt: usize,
    np: usize,
    sample: impl FnMut(&mut Rng) -> Option<Vec3>,
    density: impl Fn(Vec3) -> f64,
) -> f64 {
    fit_range(axis, -1.0, n, nt, np, sample, density)
}

const N: u64 = 400_000;

#[test]
fn cosine_sampling_fits() {
    let n = Vec3::new(0.2, 0.9, -0.3).normalize();
    let m = Material::Diffuse {
        albedo: Vec3::splat(0.5),
    };
    let wo = Vec3::new(0.5, 0.7, 0.1).normalize();
    let z = fit(
        n,
        N,
        20,
        20,
        |r| {
            m.sample(wo, n, r, Sampling::Importance, Transport::Radiance)
                .map(|s| s.wi)
        },
        |w| m.pdf(wo, w, n, Sampling::Importance) as f64,
    );
    println!("cosine: z = {z:.2}");
    assert!(z < 4.0, "z = {z}");
    // And uniform hemisphere sampling.
    let z = fit(
        n,
        N,
        20,
        20,
        |r| {
            m.sample(wo, n, r, Sampling::Uniform, Transport::Radiance)
                .map(|s| s.wi)
        },
        |w| m.pdf(wo, w, n, Sampling::Uniform) as f64,
    );
    assert!(z < 4.0, "uniform: z = {z}");
}

/// Directions from `sample` binned in (θ, φ) around `axis` (θ, not cos θ, because narrow
/// lobes live within a few σ of the axis; out to 6σ, the rest is "elsewhere"), against
/// `density` (per steradian) integrated over each bin.
fn lobe_z(
    sigma_deg: f32,
    axis: Vec3,
    mut sample: impl FnMut(&mut Rng) -> Option<Vec3>,
    density: impl Fn(Vec3) -> f64,
) -> f64 {
    let (nt, np) = (24usize, 12usize);
    let tmax = (6.0 * sigma_deg.to_radians() as f64).min(PI);
    let mut counts = vec![0u64; nt * np];
    let (t, b) = axis.any_orthonormal_pair();
    let mut rng = Rng::seeded(5);
    for _ in 0..N {
        let Some(w) = sample(&mut rng) else { continue };
        let theta = angle_between(w, axis) as f64;
        if theta >= tmax {
            continue;
        }
        let phi = (w.dot(b) as f64).atan2(w.dot(t) as f64).rem_euclid(TAU);
        let i = ((theta / tmax * nt as f64) as usize).min(nt - 1) * np
            + ((phi / TAU * np as f64) as usize).min(np - 1);
        counts[i] += 1;
    }
    let (ta, ba, aa) = (t.as_dvec3(), b.as_dvec3(), axis.as_dvec3());
    let dir = |theta: f64, phi: f64| {
        let l = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        (ta * l.x + ba * l.y + aa * l.z).as_vec3()
    };
    // Midpoint in both (never evaluated on a bin edge, where the horizon may fall), fine
    // enough in φ to follow the horizon's cut through a bin.
    let (m, sub) = (48usize, 48usize);
    let (dth, dphi) = (tmax / nt as f64 / m as f64, TAU / np as f64 / sub as f64);
    let mut prob = vec![0.0; nt * np];
    for (i, p) in prob.iter_mut().enumerate() {
        let (it, ip) = (i / np, i % np);
        for a in 0..m {
            let theta = ((it * m + a) as f64 + 0.5) * dth;
            for c in 0..sub {
                let phi = ((ip * sub + c) as f64 + 0.5) * dphi;
                *p += density(dir(theta, phi)) * theta.sin() * dth * dphi;
            }
        }
    }
    let (c2, dof) = chi2(&counts, &prob, N);
    chi2_z(c2, dof)
}

#[test]
fn gaussian_lobe_sampling_fits_at_normal_and_grazing_incidence() {
    let n = Vec3::Y;
    for sigma in [0.01f32, 1.0, 5.0, 20.0, 60.0, 90.0] {
        let m = Material::Glossy {
            albedo: Vec3::ONE,
            lobe: GaussianLobe::new(sigma.to_radians()),
        };
        let GaussianLobeOf(lobe) = GaussianLobeOf::of(&m);
        // The lobe alone, around an oblique axis: rotationally symmetric, no horizon.
        let axis = Vec3::new(0.3, 0.8, -0.52).normalize();
        let z = lobe_z(
            sigma,
            axis,
            |r| Some(to_world(lobe.sample(r)?, axis)),
            |w| lobe.density(angle_between(w, axis)) as f64,
        );
        println!("lobe sigma {sigma}°: z = {z:.2}");
        assert!(z < 4.0, "lobe sigma {sigma}: z = {z}");
        // The renderer's sampler, Material::sample, around the mirror direction of wo: at
        // grazing incidence the horizon cuts the lobe and the samples below it are dropped,
        // so the density is Material::pdf restricted to the upper hemisphere.
        for incidence in [0.0f32, 60.0, 89.0] {
            let a = incidence.to_radians();
            let wo = Vec3::new(a.sin(), a.cos(), 0.0);
            let z = lobe_z(
                sigma,
                reflect(wo, n),
                |r| {
                    m.sample(wo, n, r, Sampling::Importance, Transport::Radiance)
                        .map(|s| s.wi)
                },
                |w| {
                    if w.dot(n) > 0.0 {
                        m.pdf(wo, w, n, Sampling::Importance) as f64
                    } else {
                        0.0
                    }
                },
            );
            println!("glossy sigma {sigma}° incidence {incidence}°: z = {z:.2}");
            assert!(z < 4.0, "sigma {sigma}, incidence {incidence}: z = {z}");
        }
    }
    // In world coordinates binned about the normal (tests the frame independently of the
    // lobe's own), and Material::pdf against the sampler's reported pdf.
    for (sigma, incidence) in [(20.0f32, 0.0f32), (20.0, 80.0), (45.0, 85.0)] {
        let a = incidence.to_radians();
        let wo = Vec3::new(a.sin(), a.cos(), 0.0);
        let m = Material::Glossy {
            albedo: Vec3::ONE,
            lobe: GaussianLobe::new(sigma.to_radians()),
        };
        let z = fit_range(
            n,
            0.0,
            N,
            24,
            24,
            |r| {
                m.sample(wo, n, r, Sampling::Importance, Transport::Radiance)
                    .map(|s| s.wi)
            },
            |w| m.pdf(wo, w, n, Sampling::Importance) as f64,
        );
        println!("glossy world frame sigma {sigma}° incidence {incidence}°: z = {z:.2}");
        assert!(z < 4.0, "z = {z}");
        let mut rng = Rng::seeded(9);
        for _ in 0..1000 {
            if let Some(s) = m.sample(wo, n, &mut rng, Sampling::Importance, Transport::Radiance) {
                let p = m.pdf(wo, s.wi, n, Sampling::Importance);
                assert!((s.pdf - p).abs() <= 1e-4 * p, "{} vs {p}", s.pdf);
            }
        }
    }
}

struct GaussianLobeOf(GaussianLobe);
impl GaussianLobeOf {
    fn of(m: &Material) -> Self {
        match m {
            Material::Glossy { lobe, .. } => GaussianLobeOf(*lobe),
            _ => unreachable!(),
        }
    }
}

/// The directional albedo ∫ f(wo, wi) cos θi dωi of `m` by quadrature of `eval` in the
/// frame of the mirror direction (θ out to 8σ or π), fine enough for a 0.01° lobe.
fn glossy_albedo_by_quadrature(m: &Material, sigma: f32, wo: Vec3, n: Vec3) -> f64 {
    let axis = reflect(wo, n);
    let (t, b) = axis.any_orthonormal_pair();
    let tmax = (8.0 * sigma.to_radians() as f64).min(PI);
    let (nt, np) = (600usize, 256usize);
    let (dt, dp) = (tmax / nt as f64, TAU / np as f64);
    let mut sum = 0.0;
    for i in 0..nt {
        let theta = (i as f64 + 0.5) * dt;
        for j in 0..np {
            let phi = (j as f64 + 0.5) * dp;
            let l = DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            let wi = (t.as_dvec3() * l.x + b.as_dvec3() * l.y + axis.as_dvec3() * l.z)
                .normalize()
                .as_vec3();
            let cos_i = wi.dot(n).max(0.0) as f64;
            sum += m.eval(wo, wi, n).x as f64 * cos_i * theta.sin() * dt * dp;
        }
    }
    sum
}

#[test]
fn glossy_lobe_conserves_energy_and_is_reciprocal() {
    let n = Vec3::Z;
    for sigma in [0.01f32, 1.0, 10.0, 30.0, 60.0, 90.0] {
        let m = Material::Glossy {
            albedo: Vec3::ONE,
            lobe: GaussianLobe::new(sigma.to_radians()),
        };
        for incidence in [0.0f32, 30.0, 60.0, 80.0, 89.0] {
            let a = incidence.to_radians();
            let wo = Vec3::new(a.sin(), 0.0, a.cos());
            // Energy conservation is a property of eval(), which NEE and every connection
            // use: its albedo, by quadrature, must not exceed 1 (quadrature error < 1e-3).
            let quad = glossy_albedo_by_quadrature(&m, sigma, wo, n);
            assert!(
                quad <= 1.0 + 1e-3,
                "sigma {sigma} at {incidence}: albedo {quad}"
            );
            // The sampler's weights f cos / pdf must estimate that same albedo.
            let mut rng = Rng::seeded(sigma.to_bits() as u64 ^ incidence.to_bits() as u64);
            let k = 40_000;
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..k {
                let v = m
                    .sample(wo, n, &mut rng, Sampling::Importance, Transport::Radiance)
                    .map_or(0.0, |b| b.weight.x as f64);
                s += v;
                s2 += v * v;
            }
            let mean = s / k as f64;
            let se = ((s2 / k as f64 - mean * mean).max(0.0) / k as f64).sqrt();
            println!(
                "glossy albedo sigma {sigma}° at {incidence}°: {mean:.4} ± {se:.4}, quadrature {quad:.4}"
            );
            assert!(
                (mean - quad).abs() <= 4.0 * se + 2e-3,
                "sigma {sigma} at {incidence}: sampled {mean} ± {se} vs quadrature {quad}"
            );
            if sigma >= 10.0 {
                let (mut u, mut u2) = (0.0f64, 0.0f64);
                for _ in 0..k {
                    let b = m
                        .sample(wo, n, &mut rng, Sampling::Uniform, Transport::Radiance)
                        .unwrap();
                    let v = b.weight.x as f64;
                    u += v;
                    u2 += v * v;
                }
                let um = u / k as f64;
                let use_ = ((u2 / k as f64 - um * um).max(0.0) / k as f64).sqrt();
                let z = (um - mean).abs() / (se * se + use_ * use_).sqrt();
                assert!(z < 4.0, "uniform {um} ± {use_} vs importance {mean} ± {se}");
            }
        }
        // Reciprocity: f(a, b) = f(b, a), with b drawn from the lobe of a so that f is
        // not zero (independent hemisphere pairs would miss a narrow lobe).
        let mut rng = Rng::seeded(77);
        let mut nonzero = 0;
        for _ in 0..10_000 {
            let z = rng.f32();
            let p = rng.f32() * std::f32::consts::TAU;
            let s = (1.0 - z * z).sqrt();
            let a = Vec3::new(s * p.cos(), s * p.sin(), z);
            let Some(b) = m.sample(a, n, &mut rng, Sampling::Importance, Transport::Radiance)
            else {
                continue;
            };
            let (f1, f2) = (m.eval(a, b.wi, n).x, m.eval(b.wi, a, n).x);
            nonzero += (f1 > 0.0) as usize;
            assert!((f1 - f2).abs() <= 1e-4 * f1.max(f2) + 1e-30, "{f1} vs {f2}");
        }
        assert!(
            nonzero > 5_000,
            "sigma {sigma}: only {nonzero} pairs with f > 0"
        );
    }
}

#[test]
fn sphere_light_sampling_fits_from_outside_and_inside() {
    let smallpt = DVec3::new(50.0, 681.33, 81.6);
    for (c, r, x) in [
        (DVec3::new(0.0, 3.0, 0.0), 1.0, Vec3::ZERO),
        (DVec3::new(0.0, 3.0, 0.0), 0.01, Vec3::ZERO),
        (DVec3::new(1.0, 0.5, 0.0), 1.2, Vec3::new(1.1, 1.6, 0.0)), // x just outside
        (DVec3::new(0.0, 0.0, 0.0), 2.0, Vec3::new(0.3, -0.5, 0.8)), // x inside
        // smallpt's light (radius 600) from the ceiling just outside its cap, 0.015 away,
        // and from the middle of the room; a radius-1e-3 light 100 away.
        (smallpt, 600.0, Vec3::new(68.5, 81.6, 81.6)),
        (smallpt, 600.0, Vec3::new(30.0, 40.0, 60.0)),
        (DVec3::new(0.0, 100.0, 0.0), 1e-3, Vec3::new(0.0, 0.0, 0.0)),
    ] {
        let lights = Lights::new(&[LightDesc::new(0, c, r, Vec3::ONE)], 1);
        let axis = (c - x.as_dvec3()).normalize_or(DVec3::Y).as_vec3();
        let dc = (c - x.as_dvec3()).length();
        let z = if dc > r {
            // From outside, directions must be uniform in the cone the light subtends:
            // u = (1 - cos θ)/(1 - cos θmax) and φ uniform. θ comes from the accurate
            // small-angle formula, since the cone of a tiny light is ~1e-3 rad wide.
            let omc = warp::one_minus_cos_cone(r * r, (c - x.as_dvec3()).length_squared());
            let (nu, np) = (20usize, 16usize);
            let mut counts = vec![0u64; nu * np];
            let (t, b) = axis.any_orthonormal_pair();
            let mut rng = Rng::seeded(31);
            for _ in 0..N {
                let w = light_sample(&lights, x, [rng.f32(), rng.f32()]).unwrap().1;
                let theta = angle_between(w, axis) as f64;
                let u = 2.0 * (theta / 2.0).sin().powi(2) / omc;
                assert!(u <= 1.0 + 1e-3, "outside the cone: u = {u}");
                let phi = (w.dot(b) as f64).atan2(w.dot(t) as f64).rem_euclid(TAU);
                let i = ((u * nu as f64) as usize).min(nu - 1) * np
                    + ((phi / TAU * np as f64) as usize).min(np - 1);
                counts[i] += 1;
            }
            let prob = vec![1.0 / (nu * np) as f64; nu * np];
            let (c2, dof) = chi2(&counts, &prob, N);
            chi2_z(c2, dof)
        } else {
            fit(
                axis,
                N,
                30,
                16,
                |rng| light_sample(&lights, x, [rng.f32(), rng.f32()]).map(|s| s.1),
                |w| {
                    // Density of direction w: the pdf at the point where w leaves the sphere.
                    let (o, d) = (x.as_dvec3(), w.as_dvec3());
                    let f = o - c;
                    let b = f.dot(d);
                    let disc = b * b - (f.dot(f) - r * r);
                    let t = -b + disc.max(0.0).sqrt();
                    light_pdf(&lights, x, (o + d * t).as_vec3()) as f64
                },
            )
        };
        println!("light r={r} at {c:?} from {x:?}: z = {z:.2}");
        assert!(z < 4.0, "z = {z}");
        // The reported pdf equals pdf() for the sampled point, and the point is on the sphere.
        let mut rng = Rng::seeded(4);
        for _ in 0..1000 {
            let (point, wi, pdf) = light_sample(&lights, x, [rng.f32(), rng.f32()]).unwrap();
            let p = light_pdf(&lights, x, point);
            assert!((pdf - p).abs() <= 1e-3 * p, "{pdf} vs {p}");
            assert!(((point.as_dvec3() - c).length() - r).abs() < 1e-5 * (1.0 + r));
            // wi is the direction to that point (from outside it is built from the sampled
            // cone angle, not from the point), to far less than the cone's width.
            let to_p = (point - x).normalize();
            let width = if dc > r { (r / dc).asin() } else { 1.0 };
            let off = angle_between(to_p, wi) as f64;
            assert!(off < 1e-6 + 1e-3 * width, "wi {wi} off the point by {off}");
        }
    }
}

/// Where the ray `x + t w` first meets the sphere (c, r), if it does.
fn first_hit(x: DVec3, w: DVec3, c: DVec3, r: f64) -> Option<DVec3> {
    let f = x - c;
    let b = f.dot(w);
    let disc = b * b - (f.dot(f) - r * r);
    (disc >= 0.0 && -b - disc.sqrt() > 0.0).then(|| x + w * (-b - disc.sqrt()))
}

/// Behind an opaque plane through a sphere light, points see only the cap in front: the
/// cap's samples are uniform over what can be seen, each reports `pdf()`, lies on the sphere
/// and in front of the plane; and cap sampling estimates the same irradiance as cone
/// sampling with the plane's shadow, within 4 standard errors (the cut hides nothing the
/// plane does not). The directions' chi-square runs where the whole cap faces `x`: where
/// the sphere's silhouette is in view, the density's singularity along it defeats the
/// quadrature of the bins, and the irradiance is the check.
#[test]
fn cut_sphere_light_sampling_sees_what_the_plane_lets_through() {
    let smallpt = DVec3::new(50.0, 681.33, 81.6);
    let ceiling = (DVec3::new(0.0, 81.6, 0.0), DVec3::new(0.0, -1.0, 0.0));
    let buried = (
        DVec3::new(0.0, 1.0, 0.0),
        1.0,
        (DVec3::new(0.0, 0.25, 0.0), DVec3::Y),
    );
    let mut fitted = 0;
    for ((c, r, plane), x) in [
        // smallpt's light from the back wall and from the floor below it.
        ((smallpt, 600.0, ceiling), Vec3::new(50.0, 40.0, 0.5)),
        ((smallpt, 600.0, ceiling), Vec3::new(60.0, 0.5, 90.0)),
        // A light buried to 3/4 of its radius, from far below and from beside it.
        (buried, Vec3::new(0.3, -3.0, 0.2)),
        (buried, Vec3::new(1.5, 0.1, 0.3)),
    ] {
        let uncut = Lights::new(&[LightDesc::new(0, c, r, Vec3::ONE)], 1);
        let mut lights = uncut.clone();
        lights.cut_by(&[plane], |_| false);
        let (p0, n) = plane;
        let side = |y: DVec3| (y - p0).dot(n) * (x.as_dvec3() - p0).dot(n) >= 0.0;
        let (cap_axis, cap_height) = lights.cap_seen_from::<W1>(0, x.as_dvec3().into());
        assert!(cap_height > 0.0, "x sees the light through the cut");
        let cut = lights.get(0).cuts[0];
        assert_eq!((DVec3::from(cap_axis), cap_height), (cut.axis, cut.height));
        // The cone of directions to the cap around the one to its apex, bounded on a grid
        // of cap points, and whether all of them face x.
        let dir = |y: DVec3| (y - x.as_dvec3()).normalize();
        let towards = dir(c + cut.axis * r);
        let (t, b) = cut.axis.any_orthonormal_pair();
        let (mut zmin, mut faces) = (1.0f64, true);
        for i in 0..=64 {
            let z = 1.0 - cut.height * i as f64 / 64.0;
            for k in 0..64 {
                let phi = TAU * k as f64 / 64.0;
                let s = (1.0 - z * z).max(0.0).sqrt();
                let normal = cut.axis * z + (t * phi.cos() + b * phi.sin()) * s;
                let y = c + normal * r;
                zmin = zmin.min(dir(y).dot(towards));
                faces &= normal.dot(x.as_dvec3() - y) > 0.0;
            }
        }
        let axis = dir(c).as_vec3();
        if faces {
            let z = fit_range(
                towards.as_vec3(),
                (zmin - 0.05 * (1.0 - zmin)).max(-1.0),
                N,
                30,
                16,
                |rng| light_sample(&lights, x, [rng.f32(), rng.f32()]).map(|s| s.1),
                |w| {
                    first_hit(x.as_dvec3(), w.as_dvec3(), c, r)
                        .filter(|&y| side(y))
                        .map_or(0.0, |y| light_pdf(&lights, x, y.as_vec3()) as f64)
                },
            );
            println!("cut light r={r} at {c:?} from {x:?}: z = {z:.2}");
            assert!(z < 4.0, "z = {z}");
            fitted += 1;
        }
        // Irradiance at x (a normal toward the light) by both samplers.
        let estimate = |lights: &Lights, seed: u64| {
            let mut rng = Rng::seeded(seed);
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..N {
                let e = match light_sample(lights, x, [rng.f32(), rng.f32()]) {
                    Some((y, wi, pdf)) if side(y.as_dvec3()) => wi.dot(axis).max(0.0) / pdf,
                    _ => 0.0,
                } as f64;
                s1 += e;
                s2 += e * e;
            }
            let mean = s1 / N as f64;
            (mean, ((s2 / N as f64 - mean * mean) / N as f64).sqrt())
        };
        let (cap, se_cap) = estimate(&lights, 8);
        let (cone, se_cone) = estimate(&uncut, 9);
        println!("  irradiance: cap {cap} ± {se_cap}, cone {cone} ± {se_cone}");
        assert!(
            cap > 0.0 && se_cap < se_cone,
            "the cut must lower the noise"
        );
        assert!(
            (cap - cone).abs() <= 4.0 * (se_cap * se_cap + se_cone * se_cone).sqrt(),
            "cap {cap} ± {se_cap} against cone {cone} ± {se_cone}"
        );
        let mut rng = Rng::seeded(4);
        for _ in 0..1000 {
            let Some((point, _, pdf)) = light_sample(&lights, x, [rng.f32(), rng.f32()]) else {
                continue;
            };
            let p = light_pdf(&lights, x, point);
            assert!((pdf - p).abs() <= 1e-3 * p, "{pdf} vs {p}");
            assert!(((point.as_dvec3() - c).length() - r).abs() < 1e-5 * (1.0 + r));
            assert!((point.as_dvec3() - p0).dot(n).abs() < 1e-4 || side(point.as_dvec3()));
        }
    }
    assert_eq!(fitted, 3, "the cases whose whole cap faces the point");
    // Deep caps, and points near a cap, keep cone sampling.
    let (c, r, plane) = buried;
    let mut lights = Lights::new(&[LightDesc::new(0, c, r, Vec3::ONE)], 1);
    lights.cut_by(
        &[plane, (c, DVec3::Y), (DVec3::new(0.0, 0.0, -0.5), DVec3::Z)],
        |_| false,
    );
    assert_eq!(
        lights.get(0).cuts.len(),
        1,
        "only the shallow cap is sampled by area"
    );
    let near = DVec3::new(0.9, 0.2, 0.0);
    assert_eq!(lights.cap_seen_from::<W1>(0, near.into()).1, 0.0);
}

/// Glass reflects with the Fresnel reflectance (exact, or Schlick's for smallpt's glass) and
/// refracts by Snell's law.
#[test]
fn glass_chooses_reflection_with_fresnel_probability_and_obeys_snell() {
    let n = Vec3::Y;
    let ior = 1.5f32;
    let mut counts = Vec::new();
    let mut prob = Vec::new();
    // Cases where both outcomes are possible (total internal reflection carries no test).
    let mut informative = 0;
    let k = 20_000u64;
    let cases = 24.0;
    let mut rng = Rng::seeded(21);
    for (deg, inside, kind) in [0.0f32, 20.0, 40.0, 60.0, 75.0, 85.0]
        .into_iter()
        .flat_map(|d| [(d, false), (d, true)])
        .flat_map(|(d, i)| [(d, i, Fresnel::Exact), (d, i, Fresnel::Schlick)])
    {
        let m = Material::Glass {
            ior,
            tint: Vec3::ONE,
            fresnel: kind,
        };
        {
            let a = deg.to_radians();
            let wo = if inside {
                Vec3::new(a.sin(), -a.cos(), 0.0) // leaving the glass: below the surface
            } else {
                Vec3::new(a.sin(), a.cos(), 0.0)
            };
            let (eta_i, eta_t) = if inside { (ior, 1.0) } else { (1.0, ior) };
            let c = a.cos();
            let sin2_t = (eta_i / eta_t).powi(2) * (1.0 - c * c);
            let f = if sin2_t >= 1.0 {
                1.0
            } else {
                let cos_t = (1.0 - sin2_t).sqrt();
                match kind {
                    Fresnel::Exact => fresnel(c, cos_t, eta_i, eta_t),
                    Fresnel::Schlick => {
                        let r0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
                        r0 + (1.0 - r0) * (1.0 - if inside { cos_t } else { c }).powi(5)
                    }
                }
            };
            let mut refl = 0u64;
            for _ in 0..k {
                let s = m
                    .sample(wo, n, &mut rng, Sampling::Importance, Transport::Radiance)
                    .unwrap();
                assert!(s.delta);
                if s.wi.dot(n) * wo.dot(n) > 0.0 {
                    refl += 1;
                    assert!((s.wi - reflect(wo, if inside { -n } else { n })).length() < 1e-5);
                } else {
                    // Snell: η_i sin θi = η_t sin θt, and the radiance scale (η_i/η_t)².
                    let sin_t = s.wi.cross(n).length();
                    assert!(
                        (eta_i * a.sin() - eta_t * sin_t).abs() < 1e-4,
                        "{deg}° {inside}"
                    );
                    let scale = (eta_i / eta_t).powi(2);
                    assert!((s.weight.x - scale).abs() < 1e-5);
                }
            }
            if f < 1.0 {
                informative += 1;
                // Importance transport (light paths): the same refracted direction, without
                // the (η_i/η_t)² radiance scale. Its own generator keeps the counts above
                // independent of this check.
                let mut irng = Rng::seeded(1);
                let refracted = (0..1000)
                    .map(|_| {
                        m.sample(
                            wo,
                            n,
                            &mut irng,
                            Sampling::Importance,
                            Transport::Importance,
                        )
                        .unwrap()
                    })
                    .find(|s| s.wi.dot(n) * wo.dot(n) < 0.0)
                    .expect("no refraction in 1000 importance samples");
                let sin_t = refracted.wi.cross(n).length();
                assert!(
                    (eta_i * a.sin() - eta_t * sin_t).abs() < 1e-4,
                    "{deg}° {inside}"
                );
                assert!(
                    (refracted.weight - Vec3::ONE).abs().max_element() < 1e-6,
                    "{deg}° {inside}: importance weight {}",
                    refracted.weight
                );
            }
            counts.push(refl);
            counts.push(k - refl);
            prob.push(f as f64 / cases);
            prob.push((1.0 - f as f64) / cases);
        }
    }
    let total = k * cases as u64;
    let (c2, _) = chi2(&counts, &prob, total);
    // Independent binomials, one degree of freedom each that can vary.
    assert_eq!(
        informative, 18,
        "expected 6 total-internal-reflection cases of 24"
    );
    let z = chi2_z(c2, informative as f64);
    println!("glass: chi2 {c2:.1}, z = {z:.2}");
    assert!(z < 4.0, "z = {z}");
}

/// A diffuse material and a narrow and a wide glossy lobe.
fn non_delta_materials() -> [Material; 3] {
    [
        Material::Diffuse {
            albedo: Vec3::new(0.2, 0.5, 0.8),
        },
        Material::Glossy {
            albedo: Vec3::splat(0.9),
            lobe: GaussianLobe::new(5f32.to_radians()),
        },
        Material::Glossy {
            albedo: Vec3::splat(0.9),
            lobe: GaussianLobe::new(40f32.to_radians()),
        },
    ]
}

/// `eval_pdfs` is `eval` with `pdf` both ways, for every non-delta material and sampling
/// mode (the glossy reverse density through the lobe's symmetry, to rounding).
#[test]
fn eval_pdfs_matches_eval_and_pdf_both_ways() {
    let n = Vec3::new(0.1, 0.97, -0.2).normalize();
    let mats = non_delta_materials();
    let mut rng = Rng::seeded(123);
    let mut some = 0;
    for m in &mats {
        for sampling in [Sampling::Importance, Sampling::Uniform] {
            for _ in 0..20_000 {
                let wo = uniform_sphere([rng.f32(), rng.f32()]);
                // Half the pairs from the lobe, so glossy f is rarely zero.
                let wi = match m.sample(wo, n, &mut rng, Sampling::Importance, Transport::Radiance)
                {
                    Some(s) if rng.f32() < 0.5 => s.wi,
                    _ => uniform_sphere([rng.f32(), rng.f32()]),
                };
                let f = m.eval(wo, wi, n);
                match m.eval_pdfs(wo, wi, n, sampling) {
                    None => assert_eq!(f, Vec3::ZERO, "{m:?}: None but f = {f}"),
                    Some((g, fwd, rev)) => {
                        some += 1;
                        assert_eq!(g, f, "{m:?}");
                        assert_eq!(fwd, m.pdf(wo, wi, n, sampling), "{m:?}");
                        let r = m.pdf(wi, wo, n, sampling);
                        assert!(
                            (rev - r).abs() <= 1e-4 * r + 1e-30,
                            "{m:?}: rev {rev} vs {r}"
                        );
                    }
                }
            }
        }
    }
    assert!(some > 40_000, "only {some} pairs with f > 0");
}

/// A sample's own reverse density (which BDPT's MIS quantities take instead of evaluating
/// the BSDF again) is the density of sampling `wo` from `wi`, and its forward density is
/// that of `wi` from `wo`.
#[test]
fn sample_pdfs_match_pdf_both_ways() {
    let n = Vec3::new(0.1, 0.97, -0.2).normalize();
    let mats = non_delta_materials();
    let mut rng = Rng::seeded(321);
    let mut checked = 0;
    for m in &mats {
        for sampling in [Sampling::Importance, Sampling::Uniform] {
            for _ in 0..20_000 {
                let wo = uniform_sphere([rng.f32(), rng.f32()]);
                let Some(s) = m.sample(wo, n, &mut rng, sampling, Transport::Radiance) else {
                    continue;
                };
                checked += 1;
                for (got, want, what) in [
                    (s.pdf, m.pdf(wo, s.wi, n, sampling), "pdf"),
                    (s.rev_pdf, m.pdf(s.wi, wo, n, sampling), "rev_pdf"),
                ] {
                    assert!(
                        (got - want).abs() <= 1e-4 * want + 1e-30,
                        "{m:?} {sampling:?}: {what} {got} vs {want}"
                    );
                }
            }
        }
    }
    assert!(checked > 100_000, "only {checked} samples");
}

/// Light subpaths start on the cap a plane leaves of a light only where every camera ray
/// starts in front of that plane, their density then spread over the cap: in
/// cap_light.toml, not in smallpt-planes.toml, whose top rows start above the ceiling and
/// see the light's top.
#[test]
fn light_subpaths_start_on_the_cap_only_where_every_camera_ray_starts_in_front() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cap_light = common::load(&dir.join("tests/scenes/cap_light.toml"), 64, 48);
    let light = cap_light.lights().get(0);
    let cut = light.start_cut.expect("the camera is below the ceiling");
    let r = light.radius;
    assert!((cut.height * r - 0.02).abs() < 1e-9, "{}", cut.height * r);
    let over_cap = light.area_pdf as f64 * TAU * r * r * cut.height;
    assert!(
        (over_cap / light.pmf as f64 - 1.0).abs() < 1e-6,
        "{over_cap}"
    );
    let smallpt = common::load(&dir.join("scenes/smallpt-planes.toml"), 256, 192);
    let light = smallpt.lights().get(0);
    assert_eq!(light.start_cut, None);
    assert_eq!(
        light.cuts.len(),
        1,
        "the light is still sampled over the cap from the room"
    );
    let over_sphere = light.area_pdf as f64 * 4.0 * PI * light.radius * light.radius;
    assert!(
        (over_sphere / light.pmf as f64 - 1.0).abs() < 1e-6,
        "{over_sphere}"
    );
}
