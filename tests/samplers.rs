//! Every sampler and filter keeps the estimators unbiased: the white furnace and the
//! irradiance under a sphere light, per sampler, over independent seeds (a sampler's
//! samples within a pixel are not independent, so the spread is taken across seeds).

mod common;

use common::{Opts, load, render, scene_path, sphere_light_over_plane};
use neumann::sampler::{Filter, FilterKind, SamplerKind};
use neumann::scene::Scene;

/// The image mean of `k` renders with seeds `seed..`, and its standard error from their
/// spread.
fn mean_over_seeds(scene: &Scene, o: Opts, k: u64) -> ([f64; 3], [f64; 3]) {
    let means: Vec<[f64; 3]> = (0..k)
        .map(|s| {
            let f = render(
                scene,
                Opts {
                    seed: o.seed + s,
                    ..o
                },
            );
            assert_eq!(f.invalid, 0, "invalid samples");
            let rgb = f.rgb();
            let n = (rgb.len() / 3) as f64;
            std::array::from_fn(|c| {
                rgb.iter()
                    .skip(c)
                    .step_by(3)
                    .map(|&v| v as f64)
                    .sum::<f64>()
                    / n
            })
        })
        .collect();
    let mut m = [0.0; 3];
    let mut se = [0.0; 3];
    for c in 0..3 {
        m[c] = means.iter().map(|v| v[c]).sum::<f64>() / k as f64;
        let var = means.iter().map(|v| (v[c] - m[c]).powi(2)).sum::<f64>() / (k - 1) as f64;
        se[c] = (var / k as f64).sqrt();
    }
    (m, se)
}

const SAMPLINGS: [(SamplerKind, FilterKind); 4] = [
    (SamplerKind::Stratified, FilterKind::Box),
    (SamplerKind::Sobol, FilterKind::Box),
    (SamplerKind::Sobol, FilterKind::Tent),
    (SamplerKind::Stratified, FilterKind::Gaussian),
];

#[test]
fn furnace_matches_its_analytic_value_with_every_sampler() {
    // L = Le (1 + a + … + a^(D-1)) for albedo a = 1/2, emission Le = 1.
    let scene = load(&scene_path("furnace.toml"), 16, 12);
    for (sampler, filter) in SAMPLINGS {
        for (nee, depth) in [(true, 3u32), (false, 3), (true, 32), (false, 32)] {
            let expect = 2.0 * (1.0 - 0.5f64.powi(depth as i32));
            let o = Opts {
                spp: 16,
                nee,
                max_depth: Some(depth),
                seed: 40,
                sampler,
                filter: Filter::new(filter, None),
                ..Opts::default()
            };
            let (m, se) = mean_over_seeds(&scene, o, 16);
            for c in 0..3 {
                println!(
                    "furnace {sampler:?} {filter:?} nee={nee} D={depth}: {:.5} ± {:.5} (expect \
                     {expect:.5})",
                    m[c], se[c]
                );
                // Before roulette every path carries exactly the same value: allow rounding.
                let tol = 4.0 * se[c] + 1e-9 * expect;
                assert!(
                    (m[c] - expect).abs() <= tol,
                    "{sampler:?} {filter:?}: {} vs {expect}",
                    m[c]
                );
            }
        }
    }
}

/// A diffuse plane point below a sphere light, as in tests/render.rs: ρ L r²/d².
#[test]
fn irradiance_under_a_sphere_light_matches_the_formula_with_every_sampler() {
    let (rho, le, r, d) = (0.8f64, 5.0f64, 0.5f64, 2.0f64);
    let scene = sphere_light_over_plane(rho, le, r, d);
    let expect = rho * le * r * r / (d * d);
    for (sampler, filter) in SAMPLINGS {
        for nee in [true, false] {
            let o = Opts {
                spp: 64,
                nee,
                max_depth: Some(2),
                seed: 9,
                sampler,
                filter: Filter::new(filter, None),
                ..Opts::default()
            };
            let (m, se) = mean_over_seeds(&scene, o, 16);
            for c in 0..3 {
                println!(
                    "irradiance {sampler:?} {filter:?} nee={nee}: {:.5} ± {:.5} (expect {expect:.5})",
                    m[c], se[c]
                );
                assert!(
                    (m[c] - expect).abs() <= 4.0 * se[c],
                    "{sampler:?} {filter:?} nee={nee}: {} vs {expect} ± {}",
                    m[c],
                    se[c]
                );
                assert!(
                    se[c] < 0.05 * expect,
                    "too noisy to mean anything: {}",
                    se[c]
                );
            }
        }
    }
}
