//! PT, LT and BDPT at equal time on the stability suite's hard scenes (`tests/scenes/`): each
//! method renders each scene for 2 s on 2 threads at 64×48 with three seeds, and the median
//! (and range) of its relative MSE against a 4096-spp BDPT render with another seed is
//! printed as a markdown table: where fireflies carry the error, one render says little.
//! Also writes `target/equal-time/where-methods-fail.png`: the first five scenes (rows) by
//! PT, LT and BDPT (columns), first seed, shown ×3. About 6 minutes.
//! `cargo bench --bench equal_time`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use image::RgbImage;
use neumann::image_io;
use neumann::integrator::Method;
use neumann::integrator::mis::MisMode;
use neumann::integrator::pt::PtConfig;
use neumann::metrics::{RELMSE_EPSILON, compare};
use neumann::render::{Budget, Job, render};
use neumann::sampler::{Filter, SamplerKind};
use neumann::scene::Scene;
use neumann::tracer::Backend;

const W: u32 = 64;
const H: u32 = 48;
const SECONDS: f64 = 2.0;
const REFERENCE_SPP: u32 = 4096;
const REFERENCE_SEED: u64 = 4242;
/// Renders per method and scene, seeds `seed`, `seed + 1`, ….
const SEEDS: u64 = 3;
/// How much larger the sheet shows each image.
const ZOOM: u32 = 3;

/// The scenes, in the table's order; the first five make the sheet, each at its exposure.
const CASES: [(&str, f32); 14] = [
    ("tiny_light", 0.0),
    ("cap_light", -2.5),
    ("mirror_caustic", 0.0),
    ("light_in_glass", 0.0),
    ("glossy_grazing", 0.0),
    ("glossy_narrow", 0.0),
    ("albedo_one", 0.0),
    ("camera_in_sphere", 0.0),
    ("tangent_coincident", 0.0),
    ("huge_tiny", 0.0),
    ("far_origin", 0.0),
    ("horizon", 0.0),
    ("look_down", 0.0),
    ("look_up", 0.0),
];
const SHEET_ROWS: usize = 5;
const METHODS: [Method; 3] = [Method::Pt, Method::Lt, Method::Bdpt];

fn job(method: Method, budget: Budget, seed: u64, scene: &Scene) -> Job {
    Job {
        backend: Backend::Packet,
        threads: 2,
        seed,
        budget,
        method,
        pt: PtConfig {
            max_depth: scene.settings().max_depth,
            ..PtConfig::default()
        },
        mis: MisMode::Power,
        strategies: None,
        sampler: SamplerKind::Independent,
        filter: Filter::default(),
        range: None,
    }
}

/// Linear RGB of a render.
fn rgb(scene: &Scene, job: &Job) -> Result<Vec<f32>> {
    let stop = AtomicBool::new(false);
    Ok(render(scene, job, &stop, &|_, _| {})?.film.rgb())
}

fn main() -> Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = root.join("target/equal-time");
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create", out.display()))?;
    let mut sheet = RgbImage::new(3 * W * ZOOM, SHEET_ROWS as u32 * H * ZOOM);
    println!("| scene | PT | LT | BDPT |\n|---|---:|---:|---:|");
    for (row, (name, exposure)) in CASES.iter().enumerate() {
        let path: PathBuf = root.join("tests/scenes").join(format!("{name}.toml"));
        let scene = Scene::load(&path)?.with_size(W, H);
        let seed = scene.settings().seed;
        let reference = rgb(
            &scene,
            &job(
                Method::Bdpt,
                Budget::Spp(REFERENCE_SPP),
                REFERENCE_SEED,
                &scene,
            ),
        )?;
        let mut line = format!("| {name} |");
        for (col, &method) in METHODS.iter().enumerate() {
            let mut errors = Vec::new();
            let mut first = Vec::new();
            for k in 0..SEEDS {
                let job = job(method, Budget::Seconds(SECONDS), seed + k, &scene);
                let image = rgb(&scene, &job)?;
                errors.push(compare(&image, &reference, W, H, RELMSE_EPSILON).relmse);
                if k == 0 {
                    first = image;
                }
            }
            errors.sort_by(f64::total_cmp);
            let (lo, mid, hi) = (
                errors[0],
                errors[errors.len() / 2],
                errors[errors.len() - 1],
            );
            line += &format!(" {mid:.1e} ({lo:.1e}–{hi:.1e}) |");
            let image = first;
            if row < SHEET_ROWS {
                let shown = image_io::tonemap(&image, W, H, *exposure)?;
                let big = image::imageops::resize(
                    &shown,
                    W * ZOOM,
                    H * ZOOM,
                    image::imageops::FilterType::Nearest,
                );
                let (x, y) = (col as u32 * W * ZOOM, row as u32 * H * ZOOM);
                image::imageops::replace(&mut sheet, &big, x as i64, y as i64);
            }
        }
        println!("{line}");
    }
    let file = out.join("where-methods-fail.png");
    image_io::write_atomic(&file, &image_io::png_bytes(&sheet)?)?;
    println!("-> {}", file.display());
    Ok(())
}
