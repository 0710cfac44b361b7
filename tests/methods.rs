//! PT, LT and BDPT converge to the same image on every shipped scene, on both backends;
//! scalar and packet BDPT agree bit for bit; no method or MIS mode produces NaN or inf.

mod common;

use common::{
    Blocks, Opts, all_pixels, load, lt_visible, region_stats, render, scene_path, shipped_scenes, z,
};
use std::path::Path;

use neumann::integrator::Method;
use neumann::integrator::mis::MisMode;
use neumann::sampler::{Filter, FilterKind, SamplerKind};
use neumann::scene::Scene;
use neumann::tracer::Backend;

/// Scenes where the path tracer cannot be expected to converge at a test's sample count, by
/// design: caustic.toml's caustic is light from a radius-0.05 lamp focused by a glass ball,
/// which a path tracer reaches only when a BSDF-sampled ray refracts twice and hits the lamp.
/// Its estimate there is a sum of rare, huge samples, so neither its mean nor its standard
/// error can be trusted at any count a test can afford (16×12 pixels: at 512 spp the
/// caustic block came out at 0.44× BDPT's value, at 2048 spp another at 2.3×, while BDPT and
/// LT agree). There BDPT is checked against light tracing instead.
const PT_CANNOT: &[&str] = &["caustic.toml"];

/// Scenes where light tracing cannot be expected to converge at a test's sample count, by
/// design: smallpt's light is a radius-600 sphere above the ceiling of which only a cap of
/// 2e-4 of its area reaches below it, and light subpaths start uniformly on the sphere (not
/// on the cap alone: the top rows of smallpt's camera rays start above the ceiling), so
/// almost none enters the room and a pixel's estimate is rare spikes (at 4096 spp, 16×12,
/// a third of the back wall's pixels have received nothing). The stability suite's
/// `cap_light` case, whose camera is below the ceiling, has them start on the cap.
const LT_CANNOT: &[&str] = &["smallpt.toml", "smallpt-planes.toml"];

#[test]
fn pt_lt_and_bdpt_converge_to_the_same_image_on_every_scene() {
    let mut failures = Vec::new();
    for path in shipped_scenes() {
        agreement(&path, Opts::default(), &mut failures);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The methods agree with every sampler and filter too (each sampler with another filter,
/// on the scenes of diffuse, glossy and caustic light): the samplers keep every estimator
/// unbiased, and splats spread by the filter the camera samples by.
#[test]
fn pt_lt_and_bdpt_converge_to_the_same_image_with_every_sampler_and_filter() {
    let mut failures = Vec::new();
    for (sampler, filter) in [
        (SamplerKind::Sobol, FilterKind::Tent),
        (SamplerKind::Stratified, FilterKind::Gaussian),
    ] {
        for name in ["cornell.toml", "glossy.toml", "caustic.toml"] {
            let o = Opts {
                sampler,
                filter: Filter::new(filter, None),
                ..Opts::default()
            };
            agreement(&scene_path(name), o, &mut failures);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// PT, LT and BDPT of the scene at `path`, with the sampler and filter of `with`, compared
/// block by block over independent seeds; deviations go to `failures`.
fn agreement(path: &Path, with: Opts, failures: &mut Vec<String>) {
    let (w, h, b) = (16u32, 12u32, 4u32);
    let report = std::env::var("METHODS_REPORT").is_ok();
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let scene = load(path, w, h);
    let depth = scene.settings().max_depth.min(8);
    let base = Opts {
        spp: 64,
        seed: 100,
        max_depth: Some(depth),
        ..with
    };
    let k = 32;
    let stats = |scene: &Scene, regions: &[&[bool]], method, seed, spp| {
        let o = Opts {
            method,
            seed,
            spp,
            ..base
        };
        region_stats(scene, o, k, b, regions)
    };
    // Light tracing is compared over the pixels it can render, and without the
    // background's light, which its subpaths (starting on lights) cannot carry.
    let dark = without_background(path, w, h);
    let (all, visible) = (all_pixels(&scene), lt_visible(&scene, with.filter.radius));
    let (pt, bd) = match &dark {
        None => (
            stats(&scene, &[&all, &visible], Method::Pt, 100, 64),
            stats(&scene, &[&all, &visible], Method::Bdpt, 200, 64),
        ),
        Some(dark) => {
            let pair = |method, seed| {
                let mut v = stats(&scene, &[&all], method, seed, 64);
                v.extend(stats(dark, &[&visible], method, seed, 64));
                v
            };
            (pair(Method::Pt, 100), pair(Method::Bdpt, 200))
        }
    };
    let lt = &stats(
        dark.as_ref().unwrap_or(&scene),
        &[&visible],
        Method::Lt,
        300,
        128,
    )[0];
    let pt_ok = !PT_CANNOT.contains(&name.as_str());
    let lt_ok = !LT_CANNOT.contains(&name.as_str());
    let pairs = [
        ("PT", &pt[0], "BDPT", &bd[0], pt_ok),
        ("PT", &pt[1], "LT", lt, pt_ok && lt_ok),
        ("BDPT", &bd[1], "LT", lt, lt_ok),
    ];
    let label = format!(
        "{name} ({}, {})",
        with.sampler.name(),
        with.filter.kind.name()
    );
    let mut line = format!("{label}:");
    for (an, a, bn, bv, meant) in pairs {
        if !meant {
            let why = if pt_ok { "LT_CANNOT" } else { "PT_CANNOT" };
            line += &format!(" {an}–{bn} not compared (see {why});");
            continue;
        }
        let (worst, compared) = compare(&label, (an, a), (bn, bv), report, failures);
        if compared == 0 {
            failures.push(format!("{label}: {an}–{bn} compared no block"));
        }
        line += &format!(" {an}–{bn} worst {worst:.2} SE over {compared} blocks;");
    }
    println!("{line}");
}

/// The scene at `path` with its background turned off, or `None` if it has none.
fn without_background(path: &Path, w: u32, h: u32) -> Option<Scene> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut doc: toml::Table = text.parse().unwrap();
    let lit = doc
        .get("background")
        .and_then(|b| b.as_array())
        .is_some_and(|b| b.iter().any(|c| c.as_float().unwrap_or(0.0) != 0.0));
    if !lit {
        return None;
    }
    doc.insert("background".into(), toml::Value::Array(vec![0.0.into(); 3]));
    let dark = toml::to_string(&doc).unwrap();
    Some(
        Scene::parse(&dark, &path.display().to_string())
            .unwrap()
            .with_size(w, h),
    )
}

/// Compares two methods' block means wherever both have pixels, channel by channel; pushes
/// deviations beyond 4 standard errors to `failures` (and prints those beyond 3 when
/// `report`). Returns the worst deviation and the number of blocks compared.
fn compare(
    name: &str,
    (an, a): (&str, &Blocks),
    (bn, b): (&str, &Blocks),
    report: bool,
    failures: &mut Vec<String>,
) -> (f64, usize) {
    let (mut worst, mut compared) = (0.0f64, 0);
    for j in 0..a.mean.len() {
        if a.pixels[j] == 0 || b.pixels[j] == 0 {
            continue;
        }
        compared += 1;
        for c in 0..3 {
            let (x, ex, y, ey) = (a.mean[j][c], a.se[j][c], b.mean[j][c], b.se[j][c]);
            let zz = z(x, ex, y, ey);
            worst = worst.max(zz);
            if zz > 4.0 || (report && zz > 3.0) {
                let msg = format!(
                    "{name} block {j} ch {c}: {an} {x:.4} ± {ex:.4} vs {bn} {y:.4} ± {ey:.4} ({zz:.1} SE)"
                );
                println!("{msg}");
                if zz > 4.0 {
                    failures.push(msg);
                }
            }
        }
    }
    (worst, compared)
}

#[test]
fn scalar_and_packet_agree_for_every_method_and_no_mode_makes_nan() {
    for path in shipped_scenes() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let scene = load(&path, 24, 18);
        let samplings = [
            (SamplerKind::Independent, FilterKind::Box),
            (SamplerKind::Sobol, FilterKind::Gaussian),
            (SamplerKind::Stratified, FilterKind::Tent),
        ];
        for (method, (sampler, filter)) in [Method::Lt, Method::Bdpt]
            .into_iter()
            .flat_map(|m| samplings.map(|s| (m, s)))
        {
            let o = Opts {
                method,
                spp: 2,
                max_depth: Some(6),
                sampler,
                filter: Filter::new(filter, None),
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
                "{name} {method:?} {sampler:?} {filter:?}: scalar and packet differ"
            );
            assert_eq!(
                packet.rgb(),
                one.rgb(),
                "{name} {method:?} {sampler:?} {filter:?}: 1 and 2 threads differ"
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
