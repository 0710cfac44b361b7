//! PT, LT and BDPT converge to the same image on every shipped scene, on both backends;
//! scalar and packet BDPT agree bit for bit; no method or MIS mode produces NaN or inf.

mod common;

use common::{Opts, block_stats, load, lt_blind, render, shipped_scenes};
use neumann::integrator::Method;
use neumann::integrator::mis::MisMode;
use neumann::tracer::Backend;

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
        let depth = scene.settings().max_depth.min(8);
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

/// Russian roulette on a light subpath weighs its throughput against the one it started
/// with, so how long light subpaths run does not depend on how bright the light is: cornell
/// with its lamp at 1/1000, 1 and 1000 times its emission traces the same number of light
/// rays (to rounding of the scaled throughputs), and its image scales with the emission.
/// (Weighing the raw throughput, the dim lamp's subpaths died at the first roulette and the
/// bright ones almost never did.)
#[test]
fn light_subpath_roulette_does_not_depend_on_the_lights_brightness() {
    use neumann::integrator::pt::PtConfig;
    use neumann::render::{self, Budget, Job};
    use neumann::scene::Scene;
    use std::sync::atomic::AtomicBool;

    let path = common::scene_path("cornell.toml");
    let src = std::fs::read_to_string(&path).unwrap();
    let lamp = "emission = [50.0, 45.0, 38.0]";
    assert!(src.contains(lamp), "cornell.toml's lamp changed");
    let run = |scale: f64, method: Method| {
        let e = [50.0, 45.0, 38.0].map(|c| c * scale);
        let text = src.replace(lamp, &format!("emission = [{}, {}, {}]", e[0], e[1], e[2]));
        let scene = Scene::parse(&text, "cornell.toml")
            .unwrap()
            .with_size(32, 24);
        let job = Job {
            method,
            ..Job::pt(Backend::Packet, 2, 7, Budget::Spp(8), PtConfig::default())
        };
        let out = render::render(&scene, &job, &AtomicBool::new(false), &|_, _| {}).unwrap();
        let f = &out.film;
        let mean = (0..f.len()).map(|i| f.mean(i).element_sum()).sum::<f64>() / f.len() as f64;
        (out.rays.light, mean)
    };
    for method in [Method::Lt, Method::Bdpt] {
        let (rays, mean) = run(1.0, method);
        assert!(rays > 32 * 24 * 8 * 2, "{method:?}: only {rays} light rays");
        for scale in [1e-3, 1e3] {
            let (r, m) = run(scale, method);
            let dr = (r as f64 / rays as f64 - 1.0).abs();
            assert!(
                dr < 0.01,
                "{method:?} ×{scale}: {r} light rays against {rays}"
            );
            let dm = (m / (mean * scale) - 1.0).abs();
            assert!(
                dm < 0.01,
                "{method:?} ×{scale}: mean {m} against {}",
                mean * scale
            );
        }
    }
}
