//! PT, LT and BDPT converge to the same image on every shipped scene, on both backends;
//! scalar and packet BDPT agree bit for bit; no method or MIS mode produces NaN or inf.

mod common;

use common::{Opts, load, render, shipped_scenes};
use neumann::film::Film;
use neumann::integrator::Method;
use neumann::integrator::mis::MisMode;
use neumann::material::Material;
use neumann::scene::Scene;
use neumann::tracer::Backend;

/// Pixels light tracing cannot render: some primary ray through them hits a specular surface
/// first (a pinhole cannot be connected to through a delta vertex), a glossy lobe narrower
/// than 10° (reachable in principle, but every light subpath would have to leave it toward
/// the pinhole: at these sample counts its estimate is dominated by rare spikes), or leaves
/// the scene (light subpaths never start at the background). Found by tracing a 4×4 grid of
/// primary rays per pixel.
fn lt_blind(scene: &Scene) -> Vec<bool> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let mut blind = vec![false; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            for k in 0..16 {
                let (fx, fy) = ((k % 4) as f32 + 0.5, (k / 4) as f32 + 0.5);
                let (o, d) = scene.camera.ray(x as f32 + fx / 4.0, y as f32 + fy / 4.0);
                let hit =
                    scene
                        .geometry
                        .intersect(&neumann::kernels::Ray::new(o, d, 0.0, f32::INFINITY));
                let hard = hit.is_hit()
                    && match scene.material_of(hit.prim) {
                        Material::Glossy { lobe, .. } => lobe.sigma < 10f32.to_radians(),
                        m => m.is_delta(),
                    };
                if !hit.is_hit() || hard {
                    blind[(y * w + x) as usize] = true;
                }
            }
        }
    }
    blind
}

/// Block means over `k` independent renders (seeds `base..base+k`) and their standard
/// errors (spread across renders / √k).
fn block_stats(scene: &Scene, o: Opts, k: u64, b: u32) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let nb = ((w / b) * (h / b)) as usize;
    let mut sum = vec![[0.0f64; 3]; nb];
    let mut sum2 = vec![[0.0f64; 3]; nb];
    for seed in 0..k {
        let f: Film = render(
            scene,
            Opts {
                seed: o.seed + seed,
                ..o
            },
        );
        assert_eq!(f.invalid, 0, "invalid samples");
        let rgb = f.rgb();
        assert!(rgb.iter().all(|v| v.is_finite()), "NaN/inf pixel");
        for by in 0..h / b {
            for bx in 0..w / b {
                let mut m = [0.0f64; 3];
                for y in by * b..(by + 1) * b {
                    for x in bx * b..(bx + 1) * b {
                        let i = ((y * w + x) * 3) as usize;
                        for c in 0..3 {
                            m[c] += rgb[i + c] as f64 / (b * b) as f64;
                        }
                    }
                }
                let j = (by * (w / b) + bx) as usize;
                for c in 0..3 {
                    sum[j][c] += m[c];
                    sum2[j][c] += m[c] * m[c];
                }
            }
        }
    }
    let kf = k as f64;
    let mean: Vec<[f64; 3]> = sum.iter().map(|s| s.map(|v| v / kf)).collect();
    let se = sum2
        .iter()
        .zip(&mean)
        .map(|(s2, m)| {
            let mut e = [0.0; 3];
            for c in 0..3 {
                e[c] = ((s2[c] / kf - m[c] * m[c]).max(0.0) * kf / (kf - 1.0) / kf).sqrt();
            }
            e
        })
        .collect();
    (mean, se)
}

/// Scenes where the path tracer cannot be expected to converge at a test's sample count, by
/// design: caustic.toml's caustic is light from a radius-0.05 lamp focused by a glass ball,
/// which a path tracer reaches only when a BSDF-sampled ray refracts twice and hits the lamp.
/// Its estimate there is a sum of rare, huge samples, so neither its mean nor its standard
/// error can be trusted at any count a test can afford (16×12 pixels: at 512 spp the
/// caustic block came out at 0.44× BDPT's value, at 2048 spp another at 2.3×, while BDPT and
/// LT agree). There BDPT is checked against light tracing instead.
const PT_CANNOT: &[&str] = &["caustic.toml"];

fn z(a: f64, ea: f64, b: f64, eb: f64) -> f64 {
    (a - b).abs() / (ea * ea + eb * eb).sqrt().max(1e-12)
}

#[test]
fn pt_lt_and_bdpt_converge_to_the_same_image_on_every_scene() {
    let (w, h, b) = (16u32, 12u32, 4u32);
    let report = std::env::var("METHODS_REPORT").is_ok();
    let mut failures = Vec::new();
    for path in shipped_scenes() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let scene = load(&path, w, h);
        let depth = scene.render.max_depth.min(8);
        let base = Opts {
            spp: 64,
            seed: 100,
            max_depth: Some(depth),
            ..Opts::default()
        };
        let k = 32;
        let (pt, pt_se) = block_stats(&scene, base, k, b);
        let (bd, bd_se) = block_stats(
            &scene,
            Opts {
                method: Method::Bdpt,
                seed: 200,
                ..base
            },
            k,
            b,
        );
        let (lt, lt_se) = block_stats(
            &scene,
            Opts {
                method: Method::Lt,
                seed: 300,
                spp: 128,
                ..base
            },
            k,
            b,
        );
        let blind = lt_blind(&scene);
        let pt_ok = !PT_CANNOT.contains(&name.as_str());
        let (mut worst, mut lt_blocks) = ([0.0f64; 3], 0);
        for by in 0..h / b {
            for bx in 0..w / b {
                let j = (by * (w / b) + bx) as usize;
                let lt_ok = (by * b..(by + 1) * b)
                    .all(|y| (bx * b..(bx + 1) * b).all(|x| !blind[(y * w + x) as usize]));
                lt_blocks += lt_ok as usize;
                for c in 0..3 {
                    let pairs = [
                        (
                            pt_ok,
                            "PT",
                            pt[j][c],
                            pt_se[j][c],
                            "BDPT",
                            bd[j][c],
                            bd_se[j][c],
                        ),
                        (
                            pt_ok && lt_ok,
                            "PT",
                            pt[j][c],
                            pt_se[j][c],
                            "LT",
                            lt[j][c],
                            lt_se[j][c],
                        ),
                        (
                            lt_ok,
                            "BDPT",
                            bd[j][c],
                            bd_se[j][c],
                            "LT",
                            lt[j][c],
                            lt_se[j][c],
                        ),
                    ];
                    for (q, (on, an, a, ea, bn, bv, eb)) in pairs.into_iter().enumerate() {
                        if !on {
                            continue;
                        }
                        let zz = z(a, ea, bv, eb);
                        worst[q] = worst[q].max(zz);
                        if zz > 4.0 || (report && zz > 3.0) {
                            let msg = format!(
                                "{name} block {j} ch {c}: {an} {a:.4} ± {ea:.4} vs {bn} {bv:.4} ± {eb:.4} ({zz:.1} SE)"
                            );
                            println!("{msg}");
                            if zz > 4.0 {
                                failures.push(msg);
                            }
                        }
                    }
                }
            }
        }
        println!(
            "{name}: worst PT–BDPT {:.2}, PT–LT {:.2}, BDPT–LT {:.2} standard errors ({lt_blocks} of 12 blocks LT-visible{})",
            worst[0],
            worst[1],
            worst[2],
            if pt_ok {
                ""
            } else {
                "; PT not compared, see PT_CANNOT"
            }
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn scalar_and_packet_agree_for_every_method_and_no_mode_makes_nan() {
    for path in shipped_scenes() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let scene = load(&path, 24, 18);
        for method in [Method::Lt, Method::Bdpt] {
            let o = Opts {
                method,
                spp: 2,
                max_depth: Some(6),
                ..Opts::default()
            };
            let packet = render(&scene, o);
            let scalar = render(
                &scene,
                Opts {
                    backend: Backend::Scalar,
                    ..o
                },
            );
            let one = render(&scene, Opts { threads: 1, ..o });
            assert_eq!(
                packet.rgb(),
                scalar.rgb(),
                "{name} {method:?}: scalar and packet differ"
            );
            assert_eq!(
                packet.rgb(),
                one.rgb(),
                "{name} {method:?}: 1 and 2 threads differ"
            );
            for mis in [MisMode::Power, MisMode::Balance, MisMode::Uniform] {
                if method == Method::Lt && mis != MisMode::Power {
                    continue;
                }
                let f = render(&scene, Opts { mis, ..o });
                assert_eq!(f.invalid, 0, "{name} {method:?} {mis:?}: invalid samples");
                assert!(
                    f.rgb().iter().all(|v| v.is_finite()),
                    "{name} {method:?} {mis:?}: NaN or inf pixel"
                );
            }
        }
    }
}
