//! End-to-end rendering properties: backends and thread counts agree, analytic scenes come
//! out right, and smallpt's huge-sphere walls render like plane walls.

mod common;

use common::{Opts, block_mean, load, render, scene_path, shipped_scenes, sphere_light_over_plane};
use neumann::film::Film;
use neumann::tracer::Backend;

/// Relative RMSE of `a` against `b`: sqrt(mean((a - b)² / (b² + 1e-2))) over all channels.
fn rel_rmse(a: &Film, b: &Film) -> f64 {
    let (ra, rb) = (a.rgb(), b.rgb());
    let s: f64 = ra
        .iter()
        .zip(&rb)
        .map(|(&x, &y)| {
            let (x, y) = (x as f64, y as f64);
            (x - y) * (x - y) / (y * y + 1e-2)
        })
        .sum();
    (s / ra.len() as f64).sqrt()
}

fn assert_clean(f: &Film, what: &str) {
    assert_eq!(f.invalid, 0, "{what}: {} invalid samples", f.invalid);
    assert!(
        f.rgb().iter().all(|v| v.is_finite()),
        "{what}: a pixel is NaN or inf"
    );
}

#[test]
fn backends_and_thread_counts_agree_on_every_shipped_scene() {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 7, "{scenes:?}");
    for path in scenes {
        let scene = load(&path, 32, 24);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let o = Opts::default();
        let packet = render(&scene, o);
        let scalar = render(
            &scene,
            Opts {
                backend: Backend::Scalar,
                ..o
            },
        );
        let wide = render(
            &scene,
            Opts {
                backend: Backend::Wide,
                ..o
            },
        );
        let one = render(&scene, Opts { threads: 1, ..o });
        for f in [&packet, &scalar, &wide, &one] {
            assert_clean(f, &name);
        }
        let e = rel_rmse(&packet, &scalar);
        println!("{name}: relative RMSE packet vs scalar {e:.1e}");
        assert!(e <= 1e-4, "{name}: packet vs scalar relative RMSE {e}");
        assert!(rel_rmse(&wide, &scalar) <= 1e-4, "{name}: wide vs scalar");
        // The kernels are bit-identical, so in fact the images are too.
        assert_eq!(
            packet.rgb(),
            scalar.rgb(),
            "{name}: packet and scalar differ in some bit"
        );
        assert_eq!(
            wide.rgb(),
            scalar.rgb(),
            "{name}: wide and scalar differ in some bit"
        );
        assert_eq!(packet.rgb(), one.rgb(), "{name}: 1 and 2 threads differ");
        assert!(packet.rgb().iter().any(|&v| v > 0.0), "{name}: black image");
    }
}

#[test]
fn furnace_matches_its_analytic_value() {
    // L = Le (1 + a + … + a^(D-1)) for albedo a, emission Le, at most D segments.
    let scene = load(&scene_path("furnace.toml"), 16, 12);
    for nee in [true, false] {
        for depth in [1u32, 3, 32] {
            let expect = 2.0 * (1.0 - 0.5f64.powi(depth as i32));
            let f = render(
                &scene,
                Opts {
                    spp: 64,
                    nee,
                    max_depth: Some(depth),
                    seed: 7,
                    ..Opts::default()
                },
            );
            assert_clean(&f, "furnace");
            let (m, v) = block_mean(&f, 0, 0, 16, 12);
            for c in 0..3 {
                let se = v[c].sqrt();
                println!(
                    "furnace nee={nee} D={depth}: {:.5} ± {se:.5} (expect {expect:.5})",
                    m[c]
                );
                if depth == 1 {
                    assert!(
                        (m[c] - 1.0).abs() < 1e-12,
                        "one segment sees exactly Le: {}",
                        m[c]
                    );
                } else {
                    // Before Russian roulette starts every path carries exactly the same
                    // value (cosine sampling of a diffuse BSDF weighs albedo), so the
                    // standard error can be 0: allow rounding.
                    let tol = 4.0 * se + 1e-9 * expect;
                    assert!((m[c] - expect).abs() <= tol, "{} vs {expect} ± {se}", m[c]);
                    assert!(se < 0.01 * expect, "too noisy to mean anything: {se}");
                }
            }
        }
    }
}

/// A diffuse plane point straight below a sphere light: E = π L r²/d², so the plane's
/// radiance is ρ E/π = ρ L r²/d². The camera's field of view is so narrow that the image
/// covers a patch a few 1e-4 across, where E is constant to 1e-7.
#[test]
fn irradiance_under_a_sphere_light_matches_the_formula() {
    let (rho, le, r, d) = (0.8f64, 5.0f64, 0.5f64, 2.0f64);
    let scene = sphere_light_over_plane(rho, le, r, d);
    let expect = rho * le * r * r / (d * d);
    for nee in [true, false] {
        let f = render(
            &scene,
            Opts {
                spp: 256,
                nee,
                max_depth: Some(2),
                seed: 3,
                ..Opts::default()
            },
        );
        assert_clean(&f, "irradiance");
        let (m, v) = block_mean(&f, 0, 0, 8, 8);
        for c in 0..3 {
            let se = v[c].sqrt();
            println!(
                "irradiance nee={nee}: {:.5} ± {se:.5} (expect {expect:.5})",
                m[c]
            );
            assert!(
                (m[c] - expect).abs() <= 4.0 * se,
                "nee={nee}: {} vs {expect} ± {se}",
                m[c]
            );
            assert!(se < 0.05 * expect, "nee={nee}: too noisy: {se}");
        }
    }
}

#[test]
fn smallpt_spheres_and_planes_agree_per_block() {
    // The same box, walls as radius-1e5 spheres or as planes; independent seeds.
    let (w, h, b) = (64u32, 48u32, 8u32);
    let o = Opts {
        spp: 96,
        seed: 11,
        ..Opts::default()
    };
    let spheres = render(&load(&scene_path("smallpt.toml"), w, h), o);
    let planes = render(
        &load(&scene_path("smallpt-planes.toml"), w, h),
        Opts { seed: 12, ..o },
    );
    assert_clean(&spheres, "smallpt");
    assert_clean(&planes, "smallpt-planes");
    let (mut worst, mut sum_a, mut sum_b) = (0.0f64, 0.0, 0.0);
    for by in (0..h).step_by(b as usize) {
        for bx in (0..w).step_by(b as usize) {
            let (ma, va) = block_mean(&spheres, bx, by, b, b);
            let (mb, vb) = block_mean(&planes, bx, by, b, b);
            for c in 0..3 {
                let z = (ma[c] - mb[c]).abs() / (va[c] + vb[c]).sqrt();
                worst = worst.max(z);
                sum_a += ma[c];
                sum_b += mb[c];
                assert!(
                    z <= 4.0,
                    "block ({bx},{by}) channel {c}: {} vs {} is {z:.1} standard errors apart",
                    ma[c],
                    mb[c]
                );
            }
        }
    }
    let (ga, gva) = block_mean(&spheres, 0, 0, w, h);
    let (gb, gvb) = block_mean(&planes, 0, 0, w, h);
    let gz: Vec<f64> = (0..3)
        .map(|c| (ga[c] - gb[c]) / (gva[c] + gvb[c]).sqrt())
        .collect();
    println!(
        "smallpt spheres vs planes: worst block {worst:.2} standard errors; image means \
         {:.5} vs {:.5} ({:+.2}%), whole-image z = {gz:.2?}",
        sum_a,
        sum_b,
        100.0 * (sum_a / sum_b - 1.0)
    );
    for z in gz {
        assert!(
            z.abs() <= 4.0,
            "whole image differs by {z:.1} standard errors"
        );
    }
}

/// Unbiased Monte Carlo: the path tracer's relative MSE falls as 1/spp. Least-squares slope
/// of log relMSE against log spp on cornell.toml (32×24), against an 8192-spp reference with
/// another seed, over spp = 4 … 256 (independent seeds).
#[test]
fn pt_relmse_falls_as_one_over_spp() {
    let scene = load(&scene_path("cornell.toml"), 32, 24);
    let reference = render(
        &scene,
        Opts {
            spp: 8192,
            seed: 999,
            ..Opts::default()
        },
    )
    .rgb();
    let mut pts = Vec::new();
    for (k, spp) in [4u32, 8, 16, 32, 64, 128, 256].into_iter().enumerate() {
        // Average the relMSE of 4 independent renders to steady each point.
        let mut rel = 0.0;
        for r in 0..4u64 {
            let img = render(
                &scene,
                Opts {
                    spp,
                    seed: 10 + 10 * k as u64 + r,
                    ..Opts::default()
                },
            );
            rel += neumann::metrics::compare(&img.rgb(), &reference, 32, 24, 1e-2).relmse / 4.0;
        }
        pts.push(((spp as f64).ln(), rel.ln()));
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    println!("PT relMSE against spp on cornell.toml: log-log slope {slope:.3}");
    assert!((slope + 1.0).abs() <= 0.1, "slope {slope}");
}
