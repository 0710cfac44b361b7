//! `neumann render`: a scene file to a PNG and/or an EXR, with a summary of the render.
//!
//! In five steps: resolve the settings (file, then flags), check every output before any
//! work, render, write the outputs (each atomically), summarise.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use neumann_kernels::Geometry;

use super::values::AccelArg;
use super::{
    EXIT_INTERRUPTED, OnOff, check_depth, check_size, check_spp, check_threads, interrupt,
};
use crate::film::Film;
use crate::image_io;
use crate::integrator::mis::MisMode;
use crate::integrator::pt::PtConfig;
use crate::integrator::{Method, RayCounts, strategy_of};
use crate::material::Sampling;
use crate::partial::{self, Partial};
use crate::render::{self, Budget, Job, Output};
use crate::sampler::{FilterKind, SamplerKind};
use crate::scene::{Scene, limits};
use crate::tracer::Backend;

pub(super) const ABOUT: &str = "Render a scene file by path tracing, light tracing or \
bidirectional path tracing. The PNG is tone-mapped (exposure, clamp, sRGB); the EXR holds the \
linear radiance. Both are written to a temporary file and renamed, so a failed render leaves \
nothing behind. Ctrl-C stops at the next wave and still writes the samples taken so far. \
Without -o or --hdr the PNG goes to SCENE's name with .png, in the current directory.";

/// Longest path covered by the per-strategy images of `--strategies`.
const STRATEGY_MAX_LEN: u32 = 6;

#[derive(clap::Args, Debug)]
pub(super) struct RenderArgs {
    /// The scene file (TOML; see scenes/README.md).
    scene: PathBuf,
    /// Output PNG (tone-mapped, sRGB).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Output EXR (linear radiance, f32).
    #[arg(long)]
    hdr: Option<PathBuf>,
    /// Samples per pixel [default: the scene's render.spp].
    #[arg(long, conflicts_with = "time")]
    spp: Option<u32>,
    /// Render for this many seconds instead of a fixed spp.
    #[arg(long)]
    time: Option<f64>,
    /// Image width [default: the scene's render.width].
    #[arg(long)]
    width: Option<u32>,
    /// Image height [default: the scene's render.height].
    #[arg(long)]
    height: Option<u32>,
    /// Integration method: path tracing, light tracing, or bidirectional path tracing.
    #[arg(long, value_enum, default_value_t = Method::Pt)]
    method: Method,
    /// MIS heuristic of BDPT (uniform = the paper's equal weighting of the strategies that
    /// could have made each path).
    #[arg(long, value_enum, default_value_t = MisMode::Power)]
    mis: MisMode,
    /// Write one EXR per BDPT strategy (s, t) into this directory (s{s}_t{t}.exr, paths of
    /// up to 6 segments), and a PNG contact sheet (rows: path length 1, 2, … from the top;
    /// columns: s = 0, 1, … from the left).
    #[arg(long)]
    strategies: Option<PathBuf>,
    /// With --strategies, also write each strategy's unweighted contribution
    /// (s{s}_t{t}_unweighted.exr).
    #[arg(long, requires = "strategies")]
    strategies_unweighted: bool,
    /// Intersection backend; all give the same image.
    #[arg(long, value_enum, default_value_t = Backend::Packet)]
    backend: Backend,
    /// Sphere search: a hierarchy (bvh), every sphere (flat), or by the number of spheres
    /// (auto); all give the same image.
    #[arg(long, value_enum, default_value = "auto")]
    accel: AccelArg,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Random seed [default: the scene's render.seed].
    #[arg(long)]
    seed: Option<u64>,
    /// Longest path in segments (1 = emitters seen directly) [default: the scene's].
    #[arg(long)]
    max_depth: Option<u32>,
    /// Next-event estimation (light sampling) combined with BSDF sampling by MIS (path
    /// tracing only; BDPT always uses it as one of its strategies).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    nee: OnOff,
    /// How diffuse and glossy BSDFs draw directions.
    #[arg(long, value_enum, default_value_t = Sampling::Importance)]
    bsdf_sampling: Sampling,
    /// Where the samples' numbers come from [default: the scene's render.sampler, else
    /// independent].
    #[arg(long, value_enum)]
    sampler: Option<SamplerKind>,
    /// Pixel filter, by filter importance sampling [default: the scene's render.filter,
    /// else box].
    #[arg(long, value_enum)]
    filter: Option<FilterKind>,
    /// The filter's radius in pixels [default: the scene's render.filter_radius, else box
    /// 0.5, tent 1, gaussian 1.5 (standard deviation radius/3)].
    #[arg(long, allow_hyphen_values = true)]
    filter_radius: Option<f32>,
    /// PNG exposure in stops [default: the scene's render.exposure].
    #[arg(long, allow_hyphen_values = true)]
    exposure: Option<f32>,
    /// Write the summary as one JSON object to this file.
    #[arg(long)]
    stats_json: Option<PathBuf>,
    /// Render only sample indices A..B-1 of every pixel, of the --spp the render has (which
    /// the stratified sampler stratifies over).
    #[arg(long, conflicts_with_all = ["time", "shard"])]
    samples: Option<String>,
    /// Render shard I of N (I from 0): a contiguous 1/N of the sample indices. `auto` takes
    /// I and N from a Slurm job array (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or a
    /// Kubernetes indexed job (JOB_COMPLETION_INDEX, with --shards N).
    #[arg(long, conflicts_with = "time")]
    shard: Option<String>,
    /// Number of shards of `--shard auto` under a Kubernetes indexed job.
    #[arg(long)]
    shards: Option<u32>,
    /// Write the partial film (the f64 sums, the settings and the sample range) to this
    /// file, for `neumann merge`. Without -o or --hdr, no image is written.
    #[arg(long)]
    partial: Option<PathBuf>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
}

pub(super) fn run(a: RenderArgs) -> Result<i32> {
    let scene = Scene::load(&a.scene)?;
    let settings = Settings::resolve(&a, &scene)?;
    let outputs = Outputs::check(&a)?;
    let mut scene = scene.with_size(settings.width, settings.height);
    scene.set_accel(a.accel.0);
    let out = render(&scene, &settings.job, a.quiet)?;
    interrupt::writing_outputs();
    outputs.write(&out.film, settings.exposure)?;
    if let Some(p) = &a.partial {
        if out.interrupted {
            eprintln!("interrupted: no partial film written (its range would be incomplete)");
        } else {
            let header = partial_header(&a, &settings, &out.film)?;
            image_io::write_atomic(p, &Partial::encode_parts(&header, &out.film))?;
        }
    }
    let summary = Summary::of(&a, &settings, &out, scene.geometry());
    if let Some(p) = &a.stats_json {
        let mut s = serde_json::to_string(&summary)?;
        s.push('\n');
        image_io::write_atomic(p, s.as_bytes())?;
    }
    if !a.quiet {
        summary.print(&out.film, &outputs)?;
    }
    Ok(if out.interrupted { EXIT_INTERRUPTED } else { 0 })
}

/// The render's settings: the scene file's, overridden by the flags, checked.
struct Settings {
    width: u32,
    height: u32,
    exposure: f32,
    job: Job,
}

impl Settings {
    fn resolve(a: &RenderArgs, scene: &Scene) -> Result<Settings> {
        let file = scene.settings();
        let (width, height) = (
            a.width.unwrap_or(file.width),
            a.height.unwrap_or(file.height),
        );
        check_size(width, height)?;
        let budget = match (a.spp, a.time) {
            (Some(n), _) => Budget::Spp(check_spp(n)?),
            (None, Some(t)) => {
                if !super::positive_finite(t) {
                    bail!("--time must be a positive number of seconds, got {t}");
                }
                Budget::Seconds(t)
            }
            (None, None) => Budget::Spp(file.spp),
        };
        let exposure = a.exposure.unwrap_or(file.exposure);
        if exposure.is_nan() || exposure.abs() as f64 > limits::MAX_EXPOSURE {
            bail!(
                "--exposure must be in -{0}..={0} stops, got {exposure}",
                limits::MAX_EXPOSURE
            );
        }
        let job = Job {
            backend: a.backend,
            threads: check_threads(a.threads.unwrap_or_else(rayon::current_num_threads))?,
            seed: a.seed.unwrap_or(file.seed),
            budget,
            method: a.method,
            pt: PtConfig {
                max_depth: check_depth(a.max_depth, scene)?,
                nee: a.nee == OnOff::On,
                sampling: a.bsdf_sampling,
                ..PtConfig::default()
            },
            mis: a.mis,
            strategies: a.strategies.as_ref().map(|_| STRATEGY_MAX_LEN),
            sampler: a.sampler.unwrap_or(file.sampler),
            filter: super::filter_of(a.filter, a.filter_radius, file.filter)?,
            range: match budget {
                Budget::Spp(spp) => super::shard::range(
                    a.samples.as_deref(),
                    a.shard.as_deref(),
                    a.shards,
                    spp,
                    &|k| std::env::var(k).ok(),
                )?,
                Budget::Seconds(_) => None,
            },
        };
        Ok(Settings {
            width,
            height,
            exposure,
            job,
        })
    }
}

/// The header of the render's partial film.
fn partial_header(a: &RenderArgs, s: &Settings, film: &Film) -> Result<partial::Header> {
    let src =
        std::fs::read(&a.scene).with_context(|| format!("{}: cannot read", a.scene.display()))?;
    partial::Header::of(&src, &s.job, film)
}

/// Where the render's images go, checked before it starts.
struct Outputs {
    /// Each image and whether it is the EXR (else the PNG).
    images: Vec<(PathBuf, bool)>,
    strategies: Option<(PathBuf, bool)>,
}

impl Outputs {
    /// The named (or default) outputs, each writable, of the right type and named once.
    fn check(a: &RenderArgs) -> Result<Outputs> {
        let mut png = a.output.clone();
        if png.is_none() && a.hdr.is_none() && a.partial.is_none() {
            let stem = a.scene.file_stem().unwrap_or_default().to_string_lossy();
            png = Some(PathBuf::from(format!("{stem}.png")));
        }
        let images: Vec<(PathBuf, bool)> = png
            .into_iter()
            .map(|p| (p, false))
            .chain(a.hdr.iter().map(|p| (p.clone(), true)))
            .collect();
        for (p, hdr) in &images {
            check_image_path(p, *hdr)?;
        }
        for p in a.stats_json.iter().chain(&a.partial) {
            if p.is_dir() {
                bail!("{}: is a directory", p.display());
            }
            image_io::check_writable(p)?;
        }
        if a.partial.is_some() && a.time.is_some() {
            bail!(
                "--partial needs --spp (a partial film is a range of sample indices), not --time"
            );
        }
        if a.partial.is_some() && a.strategies.is_some() {
            bail!("--partial does not carry the per-strategy images of --strategies");
        }
        let mut named: Vec<&Path> = images.iter().map(|(p, _)| p.as_path()).collect();
        named.extend(a.stats_json.as_deref());
        named.extend(a.partial.as_deref());
        for (i, p) in named.iter().enumerate() {
            let same = |q: &Path| std::path::absolute(p).ok() == std::path::absolute(q).ok();
            if named[..i].iter().any(|q| same(q)) {
                bail!("{}: named for two outputs", p.display());
            }
        }
        if let Some(d) = &a.strategies {
            if a.method == Method::Pt {
                bail!(
                    "--strategies needs --method bdpt or lt (the path tracer has no (s, t) split)"
                );
            }
            std::fs::create_dir_all(d)
                .with_context(|| format!("{}: cannot create", d.display()))?;
            image_io::check_writable(&d.join("contact.png"))?;
        }
        Ok(Outputs {
            images,
            strategies: a.strategies.clone().map(|d| (d, a.strategies_unweighted)),
        })
    }

    /// Writes every image of `film`.
    fn write(&self, film: &Film, exposure: f32) -> Result<()> {
        let rgb = film.rgb();
        for (p, _) in &self.images {
            let bytes = image_io::encode_for(p, &rgb, film.width, film.height, exposure)?;
            image_io::write_atomic(p, &bytes)?;
        }
        if let Some((dir, unweighted)) = &self.strategies {
            write_strategies(film, dir, *unweighted, exposure)?;
        }
        Ok(())
    }
}

/// `p` is not a directory, has the extension its flag writes, and can be written.
fn check_image_path(p: &Path, hdr: bool) -> Result<()> {
    if p.is_dir() {
        bail!("{}: is a directory", p.display());
    }
    let (want, flag, ext) = if hdr {
        (image::ImageFormat::OpenExr, "--hdr", "exr")
    } else {
        (image::ImageFormat::Png, "-o", "png")
    };
    if image_io::format_of(p)? != want {
        bail!("{}: {flag} expects a .{ext} file", p.display());
    }
    image_io::check_writable(p)
}

/// Renders with a progress bar on a terminal (unless `quiet`).
fn render(scene: &Scene, job: &Job, quiet: bool) -> Result<Output> {
    let bar = progress_bar(quiet, job.budget);
    let out = render::render(scene, job, interrupt::stop_flag(), &|done, total| {
        if let Some(b) = &bar {
            if total > 0 {
                b.set_length(total);
            }
            b.set_position(done);
        }
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    Ok(out)
}

fn progress_bar(quiet: bool, budget: Budget) -> Option<indicatif::ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new(0);
    let style = match budget {
        Budget::Spp(_) => {
            "{elapsed_precise} [{wide_bar}] {percent:>3}% {human_pos}/{human_len} samples, ETA {eta}"
        }
        Budget::Seconds(_) => "{elapsed_precise} {spinner} {human_pos} samples",
    };
    if let Ok(s) = indicatif::ProgressStyle::with_template(style) {
        b.set_style(s);
    }
    Some(b)
}

/// Writes the per-strategy EXRs and a PNG contact sheet (rows: path length; columns: s).
fn write_strategies(film: &Film, dir: &Path, unweighted: bool, exposure: f32) -> Result<()> {
    let st = film
        .strategies
        .as_ref()
        .context("no strategy images were recorded")?;
    let (w, h) = (film.width, film.height);
    let gap = 2;
    let mut sheet = image::RgbImage::new((st.max_len + 1) * (w + gap), st.max_len * (h + gap));
    for i in 0..st.count() {
        let (s, t) = strategy_of(i);
        let rgb = film.strategy_rgb(i, true).expect("recorded");
        let exr = |name: String, rgb: &[f32]| {
            image_io::write_atomic(&dir.join(name), &image_io::encode_exr(rgb, w, h)?)
        };
        exr(format!("s{s}_t{t}.exr"), &rgb)?;
        if unweighted {
            let raw = film.strategy_rgb(i, false).expect("recorded");
            exr(format!("s{s}_t{t}_unweighted.exr"), &raw)?;
        }
        let png = image_io::tonemap(&rgb, w, h, exposure)?;
        let (cx, cy) = (s * (w + gap), (s + t - 2) * (h + gap));
        image::imageops::replace(&mut sheet, &png, cx as i64, cy as i64);
    }
    image_io::write_atomic(&dir.join("contact.png"), &image_io::png_bytes(&sheet)?)
}

/// The summary of a render, printed and written by `--stats-json`.
#[derive(Debug, serde::Serialize)]
struct Summary {
    scene: String,
    method: &'static str,
    mis: Option<MisMode>,
    backend: Backend,
    /// The sphere search used: `flat` or `bvh`.
    accel: &'static str,
    /// Bytes of the hierarchy's nodes and leaf blocks (0 for the flat list).
    bvh_bytes: usize,
    threads: usize,
    width: u32,
    height: u32,
    /// Mean samples per pixel held by the image.
    spp: f64,
    seconds: f64,
    cpu_seconds: Option<f64>,
    samples_per_s: f64,
    rays: RayCounts,
    mrays_per_s: f64,
    /// Fraction of shadow rays that travelled in full 8-wide packets.
    shadow_full_packet_fraction: f64,
    invalid_samples: u64,
    interrupted: bool,
    seed: u64,
    nee: bool,
    bsdf_sampling: Sampling,
    max_depth: u32,
    sampler: &'static str,
    filter: &'static str,
    filter_radius: f32,
}

impl Summary {
    fn of(a: &RenderArgs, s: &Settings, out: &Output, geo: &Geometry) -> Summary {
        let (_, _, total) = out.film.sample_counts();
        let pixels = (s.width as u64 * s.height as u64) as f64;
        let rays = out.rays;
        let job = &s.job;
        Summary {
            scene: a.scene.display().to_string(),
            method: job.method.name(),
            mis: (job.method == Method::Bdpt).then_some(job.mis),
            backend: job.backend,
            accel: geo.accel().name(),
            bvh_bytes: geo
                .spheres()
                .bvh()
                .map_or(0, |b| b.stats().node_bytes + b.stats().leaf_bytes),
            threads: job.threads,
            width: s.width,
            height: s.height,
            spp: total as f64 / pixels,
            seconds: out.seconds,
            cpu_seconds: out.cpu_seconds,
            samples_per_s: total as f64 / out.seconds,
            rays,
            mrays_per_s: rays.total() as f64 / out.seconds / 1e6,
            shadow_full_packet_fraction: if rays.shadow > 0 {
                rays.shadow_in_full_packets as f64 / rays.shadow as f64
            } else {
                0.0
            },
            invalid_samples: out.film.invalid,
            interrupted: out.interrupted,
            seed: job.seed,
            nee: job.pt.nee,
            bsdf_sampling: job.pt.sampling,
            max_depth: job.pt.max_depth,
            sampler: job.sampler.name(),
            filter: job.filter.kind.name(),
            filter_radius: job.filter.radius,
        }
    }

    /// The sphere search, with the hierarchy's size.
    fn accel_text(&self) -> String {
        match self.bvh_bytes {
            0 => self.accel.to_string(),
            b => format!("{} {:.1} KiB", self.accel, b as f64 / 1024.0),
        }
    }

    /// One line on stderr (two after an interruption).
    fn print(&self, film: &Film, outputs: &Outputs) -> Result<()> {
        let mut err = std::io::stderr().lock();
        if self.interrupted {
            let (min, max, _) = film.sample_counts();
            writeln!(
                err,
                "interrupted: the image holds {:.2} samples per pixel on average \
                 ({min} to {max} per pixel)",
                self.spp
            )?;
        }
        let names: Vec<String> = outputs
            .images
            .iter()
            .map(|(p, _)| p.display().to_string())
            .collect();
        let cpu = match self.cpu_seconds {
            Some(c) => format!("{c:.2} s CPU"),
            None => "CPU time unknown".into(),
        };
        let r = &self.rays;
        writeln!(
            err,
            "{} ({}, {}, {} sampler, {} filter {} px): {}×{}, {:.1} spp, {:.2} s ({cpu}), {:.3} M samples/s, rays: {} camera, {} \
             bounce, {} light, {} shadow ({:.1}% in full packets), {:.1} Mrays/s, {} invalid \
             samples -> {}",
            self.scene,
            self.method,
            self.accel_text(),
            self.sampler,
            self.filter,
            self.filter_radius,
            self.width,
            self.height,
            self.spp,
            self.seconds,
            self.samples_per_s / 1e6,
            r.camera,
            r.bounce,
            r.light,
            r.shadow,
            100.0 * self.shadow_full_packet_fraction,
            self.mrays_per_s,
            self.invalid_samples,
            names.join(", ")
        )?;
        Ok(())
    }
}
