//! Stability where methods fail: small hard scenes (`tests/scenes/`, plus the shipped glass
//! caustic), each rendered by every method. Asserted for every case and method: no NaN/inf pixel and no invalid sample, the
//! render ends within its sample budget, scalar and packet images are bit-identical, and the
//! per-block means agree with a reference within 4 standard errors — the analytic value where
//! there is one, otherwise BDPT with 4× the samples (or the scene a case must match) — except
//! where a method cannot make some light by construction, listed per case below.

mod common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use common::{Blocks, Opts, all_pixels, lt_visible, region_stats, render, z};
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
        cannot: &[],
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
        backends_agree(case, &scene, base);
        let regions = regions(case, &scene);
        let regions: Vec<&[bool]> = regions.iter().map(Vec::as_slice).collect();
        let reference = reference_stats(case, &scene, base, &regions);
        let mut line = format!("{:<24}", case.file);
        for method in [Method::Pt, Method::Lt, Method::Bdpt] {
            let r = region_of(method);
            // region_stats asserts no invalid sample and no NaN/inf pixel in every render.
            let spp = if method == Method::Lt { 64 } else { 32 };
            let o = Opts {
                method,
                spp,
                seed: 100 + method as u64 * 50,
                ..base
            };
            let stats = &region_stats(&scene, o, K, B, &[regions[r]])[0];
            if let Some((_, why)) = case.cannot.iter().find(|(m, _)| *m == method) {
                let short: String = why.chars().take(40).collect();
                line += &format!("  {method:?}: not compared ({short})");
                continue;
            }
            let (worst, compared) = compare(case, method, stats, &reference[r], &mut failures);
            if compared == 0 {
                failures.push(format!("{} {method:?}: no block compared", case.file));
            }
            line += &format!("  {method:?}: worst {worst:.2} SE over {compared} blocks");
        }
        println!("{line}");
    }
    println!("stability suite: {:.1} s", t0.elapsed().as_secs_f64());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The pixels each method is compared over: BDPT everywhere, LT where it can render
/// ([`lt_visible`]), PT everywhere but where a sub-pixel light is seen (where the case says
/// so).
fn regions(case: &Case, scene: &Scene) -> [Vec<bool>; 3] {
    let pt = if case.pt_skips_tiny_light_image {
        tiny_light_pixels(scene).into_iter().map(|t| !t).collect()
    } else {
        all_pixels(scene)
    };
    [all_pixels(scene), lt_visible(scene, 0.5), pt]
}

/// Which of [`regions`] a method is compared over.
fn region_of(method: Method) -> usize {
    match method {
        Method::Bdpt => 0,
        Method::Lt => 1,
        Method::Pt => 2,
    }
}

/// Scalar and packet render `case` bit for bit the same, by every method.
fn backends_agree(case: &Case, scene: &Scene, base: Opts) {
    for method in [Method::Pt, Method::Lt, Method::Bdpt] {
        let o = Opts {
            method,
            spp: 2,
            ..base
        };
        let p = render(scene, o);
        let s = render(
            scene,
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
}

/// What `case` is compared with, per block of each region.
fn reference_stats(case: &Case, scene: &Scene, base: Opts, regions: &[&[bool]]) -> Vec<Blocks> {
    let bdpt = Opts {
        method: Method::Bdpt,
        spp: 128,
        seed: 900,
        ..base
    };
    match &case.reference {
        Reference::Analytic(v) => {
            // Any render gives each region's pixel counts; the values are the analytic one.
            let mut blocks = region_stats(scene, Opts { spp: 1, ..bdpt }, 2, B, regions);
            for b in &mut blocks {
                b.mean.fill([*v; 3]);
                b.se.fill([0.0; 3]);
            }
            blocks
        }
        Reference::Bdpt => region_stats(scene, bdpt, K, B, regions),
        Reference::Scene(other) => region_stats(&load(other), bdpt, K, B, regions),
    }
}

/// Compares `method`'s blocks with the reference's wherever the region has pixels. Returns
/// the worst deviation in standard errors and the number of blocks compared; deviations
/// beyond 4 are pushed to `failures`.
fn compare(
    case: &Case,
    method: Method,
    stats: &Blocks,
    reference: &Blocks,
    failures: &mut Vec<String>,
) -> (f64, usize) {
    let (mut worst, mut compared) = (0.0f64, 0);
    for j in 0..stats.mean.len() {
        if stats.pixels[j] == 0 {
            continue;
        }
        compared += 1;
        for c in 0..3 {
            let (a, ea) = (stats.mean[j][c], stats.se[j][c]);
            let (b, eb) = (reference.mean[j][c], reference.se[j][c]);
            let tol = 4.0 * (ea * ea + eb * eb).sqrt() + 1e-9 * b.abs();
            worst = worst.max(if (a - b).abs() <= 1e-9 * b.abs() {
                0.0
            } else {
                z(a, ea, b, eb)
            });
            if (a - b).abs() > tol {
                failures.push(format!(
                    "{} {method:?} block {j} ch {c}: {a:.5} ± {ea:.5} vs reference {b:.5} ± {eb:.5}",
                    case.file
                ));
            }
        }
    }
    (worst, compared)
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
