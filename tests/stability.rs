//! Stability where methods fail: small hard scenes (`tests/scenes/`, plus the shipped glass
//! caustic), each rendered by every method. Asserted for every case and method: no NaN/inf pixel and no invalid sample, the
//! render ends within its sample budget, scalar and packet images are bit-identical, and the
//! per-block means agree with a reference within 4 standard errors — the analytic value where
//! there is one, otherwise BDPT with 4× the samples (or the scene a case must match) — except
//! where a method cannot make some light by construction, listed per case below.

mod common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use common::{Opts, block_stats, lt_blind, render};
use neumann::integrator::Method;
use neumann::scene::Scene;
use neumann::tracer::Backend;

fn case_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(name)
}

const W: u32 = 16;
const H: u32 = 12;
const B: u32 = 4;
/// Independent renders per estimate.
const K: u64 = 32;

/// What a case is compared with.
enum Reference {
    /// Every pixel has this value.
    Analytic(f64),
    /// BDPT with 4× the samples on the same scene.
    Bdpt,
    /// The same method on another scene (which the case must render like), BDPT with 4× the
    /// samples for PT.
    Scene(&'static str),
}

struct Case {
    file: &'static str,
    reference: Reference,
    /// Methods not compared, with the reason (they are still rendered and checked for
    /// NaN/inf and termination).
    cannot: &'static [(Method, &'static str)],
    /// PT is not compared in the blocks where a light smaller than a pixel is seen
    /// directly: a camera ray hits it with probability ~1e-4 per sample and then carries its
    /// whole radiance (150 000), so there PT's estimate is rare spikes; LT and BDPT splat the
    /// light point (strategy (1, 1)). Everywhere else PT is compared.
    pt_skips_tiny_light_image: bool,
}

const CASES: &[Case] = &[
    Case {
        file: "tiny_light.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: true,
    },
    Case {
        file: "cap_light.toml",
        reference: Reference::Bdpt,
        cannot: &[(
            Method::Lt,
            "light subpaths start uniformly on the radius-50 sphere, and only 2e-4 of its area is the cap below the ceiling: at test sample counts most blocks receive no particle at all",
        )],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "mirror_caustic.toml",
        reference: Reference::Bdpt,
        cannot: &[(
            Method::Pt,
            "the caustic is light → mirror → diffuse: next-event estimation cannot aim through the mirror and BSDF samples must hit a radius-0.03 light after it, so PT's estimate is rare spikes",
        )],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "../../scenes/caustic.toml",
        reference: Reference::Bdpt,
        cannot: &[(
            Method::Pt,
            "the caustic is light → glass → glass → diffuse from a radius-0.05 lamp: PT reaches it only when a BSDF sample refracts twice into the lamp (see PT_CANNOT in tests/methods.rs)",
        )],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "light_in_glass.toml",
        reference: Reference::Bdpt,
        cannot: &[(
            Method::Pt,
            "all light leaves through glass: next-event estimation is blocked by the glass and only BSDF samples that refract into the small light count",
        )],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "glossy_grazing.toml",
        reference: Reference::Bdpt,
        cannot: &[(
            Method::Lt,
            "the floor is seen at grazing angles: a light subpath must land its floor vertex in one of those pixels and the few that do carry most of the value (at 2048 spp the bottom-row blocks are still off by up to 2.8x)",
        )],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "glossy_narrow.toml",
        reference: Reference::Scene("glossy_mirror.toml"),
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "albedo_one.toml",
        reference: Reference::Analytic(8.0),
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "camera_in_sphere.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "tangent_coincident.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "huge_tiny.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "far_origin.toml",
        reference: Reference::Scene("far_reference.toml"),
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "horizon.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "look_down.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
    Case {
        file: "look_up.toml",
        reference: Reference::Bdpt,
        cannot: &[],
        pt_skips_tiny_light_image: false,
    },
];

fn load(name: &str) -> Scene {
    Scene::load(&case_path(name)).unwrap().with_size(W, H)
}

/// Pixels (with a one-pixel margin) onto which a light smaller than a pixel projects.
fn tiny_light_pixels(scene: &Scene) -> Vec<bool> {
    let cam = scene.camera();
    let mut m = vec![false; (W * H) as usize];
    for l in scene.lights().iter() {
        let v = l.centre - cam.eye;
        let pixel_angle = cam.fov.to_radians() / H as f64;
        if l.radius / v.length() > pixel_angle {
            continue;
        }
        if let Some((px, py, _)) = cam.project(v) {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (x, y) = (px as i64 + dx, py as i64 + dy);
                    if x >= 0 && y >= 0 && x < W as i64 && y < H as i64 {
                        m[(y as u32 * W + x as u32) as usize] = true;
                    }
                }
            }
        }
    }
    m
}

#[test]
fn hard_scenes_render_stably_and_agree_with_their_references() {
    let t0 = Instant::now();
    let mut failures = Vec::new();
    for case in CASES {
        let scene = load(case.file);
        let depth = scene.settings().max_depth.min(8);
        let base = Opts {
            spp: 32,
            seed: 7,
            max_depth: Some(depth),
            ..Opts::default()
        };
        // Scalar and packet agree bit for bit, for every method.
        for method in [Method::Pt, Method::Lt, Method::Bdpt] {
            let o = Opts {
                method,
                spp: 2,
                ..base
            };
            let p = render(&scene, o);
            let s = render(
                &scene,
                Opts {
                    backend: Backend::Scalar,
                    ..o
                },
            );
            assert_eq!(
                p.rgb(),
                s.rgb(),
                "{}: {method:?} scalar and packet differ",
                case.file
            );
        }
        let (ref_mean, ref_se) = match &case.reference {
            Reference::Analytic(v) => {
                let n = ((W / B) * (H / B)) as usize;
                (vec![[*v; 3]; n], vec![[0.0; 3]; n])
            }
            Reference::Bdpt => block_stats(
                &scene,
                Opts {
                    method: Method::Bdpt,
                    spp: 128,
                    seed: 900,
                    ..base
                },
                K,
                B,
            ),
            Reference::Scene(other) => {
                let other = load(other);
                block_stats(
                    &other,
                    Opts {
                        method: Method::Bdpt,
                        spp: 128,
                        seed: 900,
                        ..base
                    },
                    K,
                    B,
                )
            }
        };
        let blind = lt_blind(&scene);
        let tiny = if case.pt_skips_tiny_light_image {
            tiny_light_pixels(&scene)
        } else {
            vec![false; (W * H) as usize]
        };
        let mut line = format!("{:<24}", case.file);
        for method in [Method::Pt, Method::Lt, Method::Bdpt] {
            // block_stats asserts no invalid sample and no NaN/inf pixel in every render.
            let spp = if method == Method::Lt { 64 } else { 32 };
            let (mean, se) = block_stats(
                &scene,
                Opts {
                    method,
                    spp,
                    seed: 100 + method as u64 * 50,
                    ..base
                },
                K,
                B,
            );
            if let Some((_, why)) = case.cannot.iter().find(|(m, _)| *m == method) {
                line += &format!("  {method:?}: not compared ({})", &why[..why.len().min(40)]);
                continue;
            }
            let mut worst = 0.0f64;
            let mut compared = 0;
            for by in 0..H / B {
                for bx in 0..W / B {
                    let j = (by * (W / B) + bx) as usize;
                    let lt_ok = (by * B..(by + 1) * B)
                        .all(|y| (bx * B..(bx + 1) * B).all(|x| !blind[(y * W + x) as usize]));
                    if method == Method::Lt && !lt_ok {
                        continue;
                    }
                    let sees_tiny = (by * B..(by + 1) * B)
                        .any(|y| (bx * B..(bx + 1) * B).any(|x| tiny[(y * W + x) as usize]));
                    if method == Method::Pt && sees_tiny {
                        continue;
                    }
                    compared += 1;
                    for c in 0..3 {
                        let (a, ea, b, eb) = (mean[j][c], se[j][c], ref_mean[j][c], ref_se[j][c]);
                        let tol = 4.0 * (ea * ea + eb * eb).sqrt() + 1e-9 * b.abs();
                        let z = (a - b).abs() / (ea * ea + eb * eb).sqrt().max(1e-12);
                        worst = worst.max(if (a - b).abs() <= 1e-9 * b.abs() {
                            0.0
                        } else {
                            z
                        });
                        if (a - b).abs() > tol {
                            failures.push(format!(
                                "{} {method:?} block {j} ch {c}: {a:.5} ± {ea:.5} vs reference {b:.5} ± {eb:.5}",
                                case.file
                            ));
                        }
                    }
                }
            }
            line += &format!("  {method:?}: worst {worst:.2} SE over {compared} blocks");
        }
        println!("{line}");
    }
    println!("stability suite: {:.1} s", t0.elapsed().as_secs_f64());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// 10^5 samples of a constant-radiance pixel accumulate to that value: one pixel of the
/// albedo-one furnace with a single segment (the camera sees Le, no randomness in the value),
/// 100 000 spp. Le = 0.1 is not a binary fraction, so every addition rounds: f64 sums keep the
/// mean to 1e-9 relative, f32 sums of 10^5 samples would drift by ~1e-4.
#[test]
fn a_hundred_thousand_samples_of_a_constant_pixel_stay_exact() {
    let src = std::fs::read_to_string(case_path("albedo_one.toml")).unwrap();
    let le = 0.1f32;
    let src = src.replace("emission = [1.0, 1.0, 1.0]", "emission = [0.1, 0.1, 0.1]");
    let scene = Scene::parse(&src, "albedo_one.toml")
        .unwrap()
        .with_size(1, 1);
    // Path tracing: every sample is exactly Le (BDPT splits the same value between two
    // strategies with weights that vary per sample, so its samples are not constant).
    let f = render(
        &scene,
        Opts {
            spp: 100_000,
            max_depth: Some(1),
            threads: 2,
            ..Opts::default()
        },
    );
    assert_eq!(f.count(0), 100_000);
    for v in f.mean(0).to_array() {
        let le = le as f64; // the f32 emission, exactly
        assert!((v - le).abs() <= 1e-9 * le, "{v} vs {le}");
    }
}
