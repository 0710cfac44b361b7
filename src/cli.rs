//! Command-line interface (clap derive). `main.rs` only parses and calls [`run`].

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use crate::bench::{self, Kernel, RayKind, Settings};
use crate::image_io;
use crate::integrator::mis::MisMode;
use crate::integrator::pt::PtConfig;
use crate::integrator::{Method, strategy_of};
use crate::material::Sampling;
use crate::render::{self, Budget, Job};
use crate::scene::{Scene, limits};
use crate::tracer::Backend;

#[derive(Parser, Debug)]
#[command(
    name = "neumann",
    version,
    about = "A physically based CPU path tracer that traces rays in 8-wide SIMD packets",
    long_about = "neumann renders scenes of spheres and planes by Monte Carlo solution of the \
rendering equation. Rays travel through explicit 8-wide SIMD packets, checked against a \
scalar reference path."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print the version, the SIMD instruction set of this build, lane width and threads.
    Info,
    /// Time scalar vs packet vs wide ray intersection and check that they agree.
    #[command(
        long_about = "Time the three intersection layouts on synthetic scenes: \
scalar (one ray at a time, the reference), packet (8 rays per SIMD packet, each primitive \
broadcast) and wide (one ray against 8 primitives per SIMD step). Spheres sit in a 20-unit \
cube, one per random cell of a grid; the first six planes are the walls of a box around it. \
While timing, the hits of all layouts are compared bit for bit; the command exits with \
status 1 if any layout disagrees."
    )]
    Bench(BenchArgs),
    /// Render a scene file to a PNG (tone-mapped) and/or an EXR (linear).
    #[command(
        long_about = "Render a scene file with the path tracer. The PNG is tone-mapped \
(exposure, clamp, sRGB); the EXR holds the linear radiance. Both are written to a temporary \
file and renamed, so a failed render leaves nothing behind. Ctrl-C stops at the next wave and \
still writes the samples taken so far. Without -o or --hdr the PNG goes to SCENE's name with \
.png, in the current directory."
    )]
    Render(RenderArgs),
    /// Compare two images (EXR or PNG): RMSE, relative MSE, MAE, max error, means, NaN/inf.
    Diff(DiffArgs),
    /// Error against time (or spp) for several methods and backends: CSV, charts, table.
    #[command(
        long_about = "Render a scene progressively with each (method, backend) pair, \
measuring the error against a reference after every pass (passes grow geometrically, so the \
checkpoints are log-spaced in time). Writes DIR/curve.csv (method,backend,seconds,spp,rays,\
rmse,relmse), DIR/curve.svg and DIR/curve.png (log-log relative MSE against time or spp, \
with a 1/x guide), and prints the time each series needs to reach --target and its \
efficiency 1/(relMSE x seconds) relative to PT on the scalar backend. The budget is the \
total, split evenly over the series. A reference rendered here uses another seed than the \
curves and is cached in DIR under a hash of the scene file and the reference settings."
    )]
    Curve(CurveArgs),
    /// Time one scene on several backends in alternating rounds: speed-up with quartiles.
    #[command(
        long_about = "Render a scene again and again with each backend at each thread \
count, in rounds: every round renders it once with each (threads, backend) pair, back to \
back, the backends' order reversed every other round. Prints each pair's median and best \
samples per second and its speed-up over the first backend: the median of the per-round \
ratios, with their quartiles, so that a shared machine's drift between rounds cancels out. \
Every image is compared bit for bit with the first; the command exits with status 1 if \
any differs. The times are render times (the scene is loaded once, and no image is \
written)."
    )]
    Speedup(SpeedupArgs),
}

#[derive(clap::Args, Debug)]
pub struct SpeedupArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Integration method.
    #[arg(long, value_enum, default_value_t = Method::Pt)]
    pub method: Method,
    /// MIS heuristic of BDPT.
    #[arg(long, value_enum, default_value_t = MisMode::Power)]
    pub mis: MisMode,
    /// Samples per pixel of every render.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    /// Image width [default: the scene's render.width].
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height [default: the scene's render.height].
    #[arg(long)]
    pub height: Option<u32>,
    /// Backends, comma-separated; the first is the one the speed-ups are taken against.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "scalar,packet"
    )]
    pub backends: Vec<Backend>,
    /// Worker thread counts, comma-separated [default: 1 and all cores].
    #[arg(long, value_delimiter = ',')]
    pub threads: Option<Vec<usize>>,
    /// Rounds (each renders every thread count × backend once).
    #[arg(long, default_value_t = 7)]
    pub rounds: usize,
    /// Random seed [default: the scene's render.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Longest path in segments [default: the scene's].
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Next-event estimation (path tracing only).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub nee: OnOff,
    /// Also write the rows (every round's samples per second included) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Most rounds of `neumann speedup`.
pub const MAX_ROUNDS: usize = 1000;

#[derive(clap::Args, Debug)]
pub struct CurveArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Reference image (EXR) to measure against.
    #[arg(long, conflicts_with_all = ["reference_spp", "reference_method"])]
    pub reference: Option<PathBuf>,
    /// Render (and cache) the reference at this many spp.
    #[arg(long, default_value_t = 4096)]
    pub reference_spp: u32,
    /// Method of a rendered reference.
    #[arg(long, value_enum, default_value_t = Method::Bdpt)]
    pub reference_method: Method,
    /// Methods, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "pt,lt,bdpt")]
    pub methods: Vec<Method>,
    /// Backends, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "scalar,packet"
    )]
    pub backends: Vec<Backend>,
    /// Total render time in seconds, split evenly over the series.
    #[arg(long, default_value_t = 30.0)]
    pub budget: f64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "curve")]
    pub out: PathBuf,
    /// relMSE the table reports the time to reach.
    #[arg(long, default_value_t = 1e-2)]
    pub target: f64,
    /// x axis of the chart.
    #[arg(long, value_enum, default_value_t = crate::curve::XAxis::Time)]
    pub x: crate::curve::XAxis,
    /// Image width.
    #[arg(long, default_value_t = 256)]
    pub width: u32,
    /// Image height.
    #[arg(long, default_value_t = 192)]
    pub height: u32,
    /// Longest path in segments [default: the scene's].
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Seed of the curves.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(clap::Args, Debug)]
pub struct DiffArgs {
    /// The image to judge.
    pub a: PathBuf,
    /// The reference.
    pub b: PathBuf,
    /// ε of the relative MSE, mean((a − b)² / (b² + ε)).
    #[arg(long, default_value_t = crate::metrics::RELMSE_EPSILON)]
    pub epsilon: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write a false-colour map of the per-pixel error |a − b| (mean over channels), with
    /// a colour bar, to this PNG.
    #[arg(long)]
    pub heatmap: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// The scene file (TOML; see scenes/README.md).
    pub scene: PathBuf,
    /// Output PNG (tone-mapped, sRGB).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Output EXR (linear radiance, f32).
    #[arg(long)]
    pub hdr: Option<PathBuf>,
    /// Samples per pixel [default: the scene's render.spp].
    #[arg(long, conflicts_with = "time")]
    pub spp: Option<u32>,
    /// Render for this many seconds instead of a fixed spp.
    #[arg(long)]
    pub time: Option<f64>,
    /// Image width [default: the scene's render.width].
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height [default: the scene's render.height].
    #[arg(long)]
    pub height: Option<u32>,
    /// Integration method: path tracing, light tracing, or bidirectional path tracing.
    #[arg(long, value_enum, default_value_t = Method::Pt)]
    pub method: Method,
    /// MIS heuristic of BDPT (uniform = the paper's equal weighting of the strategies that
    /// could have made each path).
    #[arg(long, value_enum, default_value_t = MisMode::Power)]
    pub mis: MisMode,
    /// Write one EXR per BDPT strategy (s, t) into this directory (s{s}_t{t}.exr, paths of
    /// up to 6 segments), and a PNG contact sheet (rows: path length 1, 2, … from the top;
    /// columns: s = 0, 1, … from the left).
    #[arg(long)]
    pub strategies: Option<PathBuf>,
    /// With --strategies, also write each strategy's unweighted contribution
    /// (s{s}_t{t}_unweighted.exr).
    #[arg(long, requires = "strategies")]
    pub strategies_unweighted: bool,
    /// Intersection backend; all give the same image.
    #[arg(long, value_enum, default_value_t = Backend::Packet)]
    pub backend: Backend,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Random seed [default: the scene's render.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Longest path in segments (1 = emitters seen directly) [default: the scene's].
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Next-event estimation (light sampling) combined with BSDF sampling by MIS (path
    /// tracing only; BDPT always uses it as one of its strategies).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub nee: OnOff,
    /// How diffuse and glossy BSDFs draw directions.
    #[arg(long, value_enum, default_value_t = Sampling::Importance)]
    pub bsdf_sampling: Sampling,
    /// PNG exposure in stops [default: the scene's render.exposure].
    #[arg(long, allow_hyphen_values = true)]
    pub exposure: Option<f32>,
    /// Write the summary as one JSON object to this file.
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Process exit status after an interrupted render (its image was written).
pub const EXIT_INTERRUPTED: i32 = 130;

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Sphere counts to time, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,9,64,1024")]
    pub spheres: Vec<usize>,
    /// Number of planes (the first six form a box around the spheres).
    #[arg(long, default_value_t = 6)]
    pub planes: usize,
    /// Ray distribution.
    #[arg(long, value_enum, default_value_t = RayKind::Random)]
    pub rays: RayKind,
    /// Query kinds to time, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "closest,any")]
    pub kernel: Vec<Kernel>,
    /// Worker thread counts to time, comma-separated (e.g. 1,2 to see the scaling).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub threads: Vec<usize>,
    /// Approximate total time budget in seconds.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Rays per scene.
    #[arg(long, default_value_t = 1 << 16)]
    pub n_rays: usize,
    /// Seed of the scenes and rays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object per line instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also chart Mrays/s against the number of spheres (closest hit, every layout, log x)
    /// to this SVG; a PNG is written beside it.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Most rays per bench scene (16 Mi rays hold 512 MiB in packets, plus the hits).
pub const MAX_BENCH_RAYS: usize = 1 << 24;

/// Process exit status for a run that completed but found a failed check.
pub const EXIT_CHECK_FAILED: i32 = 1;

/// Runs a command; returns the process exit status.
pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Info => {
            info(&mut std::io::stdout())?;
            Ok(0)
        }
        Command::Bench(args) => bench_cmd(args),
        Command::Render(args) => render_cmd(args),
        Command::Diff(args) => diff_cmd(args),
        Command::Curve(args) => curve_cmd(args),
        Command::Speedup(args) => speedup_cmd(args),
    }
}

/// The image size limits every command that renders applies.
fn check_size(w: u32, h: u32) -> Result<()> {
    for (name, v) in [("--width", w), ("--height", h)] {
        if v == 0 || v > limits::MAX_SIDE {
            bail!("{name} must be in 1..={}, got {v}", limits::MAX_SIDE);
        }
    }
    if w as u64 * h as u64 > limits::MAX_PIXELS {
        bail!("{w}×{h} exceeds the limit of {} pixels", limits::MAX_PIXELS);
    }
    Ok(())
}

/// `--max-depth`, or the scene's, checked.
fn check_depth(arg: Option<u32>, scene: &Scene) -> Result<u32> {
    let d = arg.unwrap_or(scene.settings().max_depth);
    if d == 0 || d > limits::MAX_DEPTH {
        bail!("--max-depth must be in 1..={}, got {d}", limits::MAX_DEPTH);
    }
    Ok(d)
}

/// A thread count, checked.
fn check_threads(t: usize) -> Result<usize> {
    if t == 0 || t > limits::MAX_THREADS {
        bail!("--threads must be in 1..={}, got {t}", limits::MAX_THREADS);
    }
    Ok(t)
}

fn curve_cmd(a: CurveArgs) -> Result<i32> {
    check_size(a.width, a.height)?;
    if !(a.budget > 0.0 && a.budget.is_finite()) {
        bail!(
            "--budget must be a positive number of seconds, got {}",
            a.budget
        );
    }
    if !(a.target > 0.0 && a.target.is_finite()) {
        bail!("--target must be positive, got {}", a.target);
    }
    if a.reference_spp == 0 || a.reference_spp > limits::MAX_SPP {
        bail!("--reference-spp must be in 1..={}", limits::MAX_SPP);
    }
    let scene = Scene::load(&a.scene)?;
    let max_depth = check_depth(a.max_depth, &scene)?;
    let threads = check_threads(a.threads.unwrap_or_else(rayon::current_num_threads))?;
    let settings = crate::curve::Settings {
        scene: a.scene.clone(),
        width: a.width,
        height: a.height,
        methods: a.methods.clone(),
        backends: a.backends.clone(),
        budget: a.budget,
        threads,
        out: a.out.clone(),
        target: a.target,
        x: a.x,
        reference: match &a.reference {
            Some(p) => crate::curve::Reference::File(p.clone()),
            None => crate::curve::Reference::Render {
                spp: a.reference_spp,
                method: a.reference_method,
            },
        },
        seed: a.seed,
        max_depth,
    };
    let mut err = std::io::stderr().lock();
    let points = crate::curve::run(&settings, scene, &mut err)?;
    let mut out = std::io::stdout().lock();
    crate::curve::table(&points, a.target, &mut out)?;
    writeln!(
        out,
        "-> {0}/curve.csv, {0}/curve.svg, {0}/curve.png",
        a.out.display()
    )?;
    Ok(0)
}

fn speedup_cmd(a: SpeedupArgs) -> Result<i32> {
    let scene = Scene::load(&a.scene)?;
    let (w, h) = (
        a.width.unwrap_or(scene.settings().width),
        a.height.unwrap_or(scene.settings().height),
    );
    check_size(w, h)?;
    if a.spp == 0 || a.spp > limits::MAX_SPP {
        bail!("--spp must be in 1..={}, got {}", limits::MAX_SPP, a.spp);
    }
    if a.rounds == 0 || a.rounds > MAX_ROUNDS {
        bail!("--rounds must be in 1..={MAX_ROUNDS}, got {}", a.rounds);
    }
    for (i, b) in a.backends.iter().enumerate() {
        if a.backends[..i].contains(b) {
            bail!("--backends names {} twice", b.name());
        }
    }
    let threads = match &a.threads {
        Some(t) => t.clone(),
        None => {
            let all = rayon::current_num_threads();
            if all > 1 { vec![1, all] } else { vec![1] }
        }
    };
    for (i, &t) in threads.iter().enumerate() {
        check_threads(t)?;
        if threads[..i].contains(&t) {
            bail!("--threads names {t} twice");
        }
    }
    let max_depth = check_depth(a.max_depth, &scene)?;
    if let Some(p) = &a.json {
        image_io::check_writable(p)?;
    }
    let settings = crate::speedup::Settings {
        method: a.method,
        mis: a.mis,
        pt: PtConfig {
            max_depth,
            nee: a.nee == OnOff::On,
            ..PtConfig::default()
        },
        spp: a.spp,
        seed: a.seed.unwrap_or(scene.settings().seed),
        threads,
        backends: a.backends.clone(),
        rounds: a.rounds,
    };
    let scene = scene.with_size(w, h);
    install_ctrlc();
    let bar = (!a.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(0);
        if let Ok(s) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {pos}/{len} renders",
        ) {
            b.set_style(s);
        }
        b
    });
    let rows = crate::speedup::run(&scene, &settings, &STOP, &mut |done, total| {
        if let Some(b) = &bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{} ({}): {w}×{h}, {} spp, {} rounds, {}",
        a.scene.display(),
        a.method.name(),
        a.spp,
        a.rounds,
        neumann_kernels::simd_isa()
    )?;
    crate::speedup::table(&rows, a.backends[0], &mut out)?;
    if let Some(p) = &a.json {
        let mut s = serde_json::to_string(&rows)?;
        s.push('\n');
        image_io::write_atomic(p, s.as_bytes())?;
    }
    Ok(if rows.iter().all(|r| r.identical) {
        0
    } else {
        EXIT_CHECK_FAILED
    })
}

fn diff_cmd(a: DiffArgs) -> Result<i32> {
    if !(a.epsilon > 0.0 && a.epsilon.is_finite()) {
        bail!("--epsilon must be a positive number, got {}", a.epsilon);
    }
    let (wa, ha, ia) = image_io::read_linear(&a.a)?;
    let (wb, hb, ib) = image_io::read_linear(&a.b)?;
    if (wa, ha) != (wb, hb) {
        bail!(
            "{} is {wa}×{ha} but {} is {wb}×{hb}: sizes must match",
            a.a.display(),
            a.b.display()
        );
    }
    if let Some(p) = &a.heatmap {
        if image_io::format_of(p).ok() != Some(image::ImageFormat::Png) {
            bail!("{}: --heatmap writes a .png file", p.display());
        }
        image_io::check_writable(p)?;
    }
    let m = crate::metrics::compare(&ia, &ib, wa, ha, a.epsilon);
    if let Some(p) = &a.heatmap {
        let err: Vec<f32> = ia
            .chunks(3)
            .zip(ib.chunks(3))
            .map(|(x, y)| (x.iter().zip(y).map(|(p, q)| (p - q).abs()).sum::<f32>()) / 3.0)
            .collect();
        crate::plot::heatmap(
            p,
            &err,
            wa,
            ha,
            &format!("|a − b|: {} vs {}", a.a.display(), a.b.display()),
        )?;
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", serde_json::to_string(&m)?)?;
    } else {
        writeln!(out, "{} vs {} ({wa}×{ha})", a.a.display(), a.b.display())?;
        writeln!(out, "rmse     {:.6e}", m.rmse)?;
        writeln!(out, "relmse   {:.6e}  (ε = {})", m.relmse, a.epsilon)?;
        writeln!(out, "mae      {:.6e}", m.mae)?;
        writeln!(out, "max_abs  {:.6e}", m.max_abs)?;
        writeln!(out, "mean     {:.6e} vs {:.6e}", m.mean_a, m.mean_b)?;
        writeln!(out, "nan      {} vs {} pixels", m.nan_a, m.nan_b)?;
        writeln!(out, "inf      {} vs {} pixels", m.inf_a, m.inf_b)?;
    }
    Ok(0)
}

/// Set by Ctrl-C; renders stop at the next wave.
pub static STOP: AtomicBool = AtomicBool::new(false);
/// Set while the outputs are written, which a second Ctrl-C then no longer cuts short.
static WRITING: AtomicBool = AtomicBool::new(false);

fn install_ctrlc() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A second Ctrl-C while the first is being honoured exits at once, unless the
        // outputs are being written (exiting then would leave a temporary file behind).
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) && !WRITING.load(Ordering::SeqCst) {
                std::process::exit(EXIT_INTERRUPTED);
            }
        });
    });
}

/// The summary of a render, printed and written by `--stats-json`.
#[derive(Debug, serde::Serialize)]
pub struct Summary {
    pub scene: String,
    pub method: &'static str,
    pub mis: Option<MisMode>,
    pub backend: Backend,
    pub threads: usize,
    pub width: u32,
    pub height: u32,
    /// Mean samples per pixel held by the image.
    pub spp: f64,
    pub seconds: f64,
    pub cpu_seconds: Option<f64>,
    pub samples_per_s: f64,
    pub rays: crate::integrator::RayCounts,
    pub mrays_per_s: f64,
    /// Fraction of shadow rays that travelled in full 8-wide packets.
    pub shadow_full_packet_fraction: f64,
    pub invalid_samples: u64,
    pub interrupted: bool,
    pub seed: u64,
    pub nee: bool,
    pub bsdf_sampling: Sampling,
    pub max_depth: u32,
}

fn render_cmd(a: RenderArgs) -> Result<i32> {
    let scene = Scene::load(&a.scene)?;
    let (mut w, mut h) = (scene.settings().width, scene.settings().height);
    if let Some(x) = a.width {
        w = x;
    }
    if let Some(x) = a.height {
        h = x;
    }
    check_size(w, h)?;
    let budget = match (a.spp, a.time) {
        (Some(n), _) => {
            if n == 0 || n > limits::MAX_SPP {
                bail!("--spp must be in 1..={}, got {n}", limits::MAX_SPP);
            }
            Budget::Spp(n)
        }
        (None, Some(t)) => {
            if !(t.is_finite() && t > 0.0) {
                bail!("--time must be a positive number of seconds, got {t}");
            }
            Budget::Seconds(t)
        }
        (None, None) => Budget::Spp(scene.settings().spp),
    };
    let max_depth = check_depth(a.max_depth, &scene)?;
    let threads = check_threads(a.threads.unwrap_or_else(rayon::current_num_threads))?;
    let exposure = a.exposure.unwrap_or(scene.settings().exposure);
    if !(exposure.abs() as f64 <= limits::MAX_EXPOSURE) {
        bail!(
            "--exposure must be in -{0}..={0} stops, got {exposure}",
            limits::MAX_EXPOSURE
        );
    }
    // Outputs: named or default, all checked before any work.
    let mut png = a.output.clone();
    if png.is_none() && a.hdr.is_none() {
        let stem = a
            .scene
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        png = Some(PathBuf::from(format!("{stem}.png")));
    }
    let outputs: Vec<(PathBuf, bool)> = png
        .iter()
        .map(|p| (p.clone(), false))
        .chain(a.hdr.iter().map(|p| (p.clone(), true)))
        .collect();
    for (p, hdr) in &outputs {
        if p.is_dir() {
            bail!("{}: is a directory", p.display());
        }
        let want = if *hdr {
            image::ImageFormat::OpenExr
        } else {
            image::ImageFormat::Png
        };
        let got = image_io::format_of(p)?;
        if got != want {
            bail!(
                "{}: {} expects a .{} file",
                p.display(),
                if *hdr { "--hdr" } else { "-o" },
                if *hdr { "exr" } else { "png" }
            );
        }
        image_io::check_writable(p)?;
    }
    if let Some(p) = &a.stats_json {
        image_io::check_writable(p)?;
    }
    let mut named: Vec<&Path> = outputs.iter().map(|(p, _)| p.as_path()).collect();
    named.extend(a.stats_json.as_deref());
    for (i, p) in named.iter().enumerate() {
        let same = |q: &Path| std::path::absolute(p).ok() == std::path::absolute(q).ok();
        if named[..i].iter().any(|q| same(q)) {
            bail!("{}: named for two outputs", p.display());
        }
    }
    if let Some(d) = &a.strategies {
        if a.method == Method::Pt {
            bail!("--strategies needs --method bdpt or lt (the path tracer has no (s, t) split)");
        }
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
        image_io::check_writable(&d.join("contact.png"))?;
    }
    let scene = scene.with_size(w, h);
    let job = Job {
        backend: a.backend,
        threads,
        seed: a.seed.unwrap_or(scene.settings().seed),
        budget,
        method: a.method,
        pt: PtConfig {
            max_depth,
            nee: a.nee == OnOff::On,
            sampling: a.bsdf_sampling,
            ..PtConfig::default()
        },
        mis: a.mis,
        strategies: a.strategies.as_ref().map(|_| STRATEGY_MAX_LEN),
    };
    install_ctrlc();
    let bar = progress_bar(a.quiet, budget);
    let out = render::render(&scene, &job, &STOP, &|done, total| {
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
    WRITING.store(true, Ordering::SeqCst);
    let rgb = out.film.rgb();
    for (p, _) in &outputs {
        let bytes = image_io::encode_for(p, &rgb, w, h, exposure)?;
        image_io::write_atomic(p, &bytes)?;
    }
    if let Some(dir) = &a.strategies {
        write_strategies(&out.film, dir, a.strategies_unweighted, exposure)?;
    }
    let (min, max, total) = out.film.sample_counts();
    let pixels = (w as u64 * h as u64) as f64;
    let rays = out.rays;
    let summary = Summary {
        scene: a.scene.display().to_string(),
        method: a.method.name(),
        mis: (a.method == Method::Bdpt).then_some(a.mis),
        backend: a.backend,
        threads,
        width: w,
        height: h,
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
        max_depth,
    };
    if let Some(p) = &a.stats_json {
        let mut s = serde_json::to_string(&summary)?;
        s.push('\n');
        image_io::write_atomic(p, s.as_bytes())?;
    }
    if !a.quiet {
        let mut err = std::io::stderr().lock();
        if out.interrupted {
            writeln!(
                err,
                "interrupted: the image holds {:.2} samples per pixel on average \
                 ({min} to {max} per pixel)",
                summary.spp
            )?;
        }
        let names: Vec<String> = outputs
            .iter()
            .map(|(p, _)| p.display().to_string())
            .collect();
        writeln!(
            err,
            "{} ({}): {w}×{h}, {:.1} spp, {:.2} s ({}), {:.3} M samples/s, rays: {} camera, {} \
             bounce, {} light, {} shadow ({:.1}% in full packets), {:.1} Mrays/s, {} invalid \
             samples -> {}",
            summary.scene,
            summary.method,
            summary.spp,
            summary.seconds,
            match summary.cpu_seconds {
                Some(c) => format!("{c:.2} s CPU"),
                None => "CPU time unknown".into(),
            },
            summary.samples_per_s / 1e6,
            rays.camera,
            rays.bounce,
            rays.light,
            rays.shadow,
            100.0 * summary.shadow_full_packet_fraction,
            summary.mrays_per_s,
            summary.invalid_samples,
            names.join(", ")
        )?;
    }
    Ok(if out.interrupted { EXIT_INTERRUPTED } else { 0 })
}

/// Mrays/s against spheres for every layout (first thread count and kernel), log–log.
fn bench_plot(svg: &Path, rows: &[bench::Row]) -> Result<()> {
    use crate::plot::{LogLog, Series};
    let Some(first) = rows.first() else {
        bail!("nothing was measured");
    };
    let pick: Vec<&bench::Row> = rows
        .iter()
        .filter(|r| r.kernel == first.kernel && r.threads == first.threads)
        .collect();
    let line = |name: &str, colour: usize, f: fn(&bench::Row) -> f64| Series {
        name: name.into(),
        points: pick.iter().map(|r| (r.spheres as f64, f(r))).collect(),
        dashed: false,
        colour,
    };
    let series = vec![
        line("packet (8 rays × 1 primitive)", 1, |r| r.packet_mrays),
        line("wide (1 ray × 8 primitives)", 2, |r| r.wide_mrays),
        line("scalar", 0, |r| r.scalar_mrays),
    ];
    let title = format!(
        "{} hit, {} rays, {} planes, {} thread(s) — {}",
        first.kernel,
        first.rays,
        first.planes,
        first.threads,
        neumann_kernels::simd_isa()
    );
    crate::plot::loglog(
        svg,
        &svg.with_extension("png"),
        &LogLog {
            title: &title,
            x_label: "spheres",
            y_label: "Mrays/s",
            series: &series,
            guide: None,
        },
    )
}

/// Longest path covered by the per-strategy images of `--strategies`.
pub const STRATEGY_MAX_LEN: u32 = 6;

/// Writes the per-strategy EXRs and a PNG contact sheet (rows: path length; columns: s).
fn write_strategies(
    film: &crate::film::Film,
    dir: &Path,
    unweighted: bool,
    exposure: f32,
) -> Result<()> {
    let st = film
        .strategies
        .as_ref()
        .context("no strategy images were recorded")?;
    let (w, h) = (film.width, film.height);
    let rows = st.max_len;
    let cols = st.max_len + 1;
    let gap = 2;
    let mut sheet = image::RgbImage::new(cols * (w + gap), rows * (h + gap));
    for i in 0..st.count() {
        let (s, t) = strategy_of(i);
        let rgb = film.strategy_rgb(i, true).expect("recorded");
        image_io::write_atomic(
            &dir.join(format!("s{s}_t{t}.exr")),
            &image_io::encode_exr(&rgb, w, h)?,
        )?;
        if unweighted {
            let raw = film.strategy_rgb(i, false).expect("recorded");
            image_io::write_atomic(
                &dir.join(format!("s{s}_t{t}_unweighted.exr")),
                &image_io::encode_exr(&raw, w, h)?,
            )?;
        }
        let png = image_io::tonemap(&rgb, w, h, exposure)?;
        let (cx, cy) = (s * (w + gap), (s + t - 2) * (h + gap));
        image::imageops::replace(&mut sheet, &png, cx as i64, cy as i64);
    }
    image_io::write_atomic(&dir.join("contact.png"), &image_io::png_bytes(&sheet)?)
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

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

fn info(out: &mut dyn Write) -> Result<()> {
    let regs = neumann_kernels::registers_per_packet();
    writeln!(out, "neumann {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(out, "SIMD instruction set: {}", neumann_kernels::simd_isa())?;
    writeln!(
        out,
        "lane width: {} f32 lanes per packet ({} {} per operation)",
        neumann_kernels::LANES,
        regs,
        if regs == 1 {
            "256-bit ymm register"
        } else {
            "128-bit xmm registers"
        }
    )?;
    writeln!(
        out,
        "fused multiply-add: {}",
        if neumann_kernels::math::FUSED_MUL_ADD {
            "yes"
        } else {
            "no"
        }
    )?;
    writeln!(out, "rayon threads: {}", rayon::current_num_threads())?;
    writeln!(out, "CPU: {}", cpu_model())?;
    Ok(())
}

fn bench_cmd(a: BenchArgs) -> Result<i32> {
    if a.spheres.is_empty() {
        bail!("--spheres needs at least one count");
    }
    if let Some(&n) = a
        .spheres
        .iter()
        .find(|&&n| n.saturating_add(a.planes) > limits::MAX_PRIMITIVES)
    {
        bail!(
            "--spheres {n} with --planes {} is more than {} primitives",
            a.planes,
            limits::MAX_PRIMITIVES
        );
    }
    if a.threads.is_empty() {
        bail!("--threads needs at least one thread count");
    }
    for &t in &a.threads {
        check_threads(t)?;
    }
    if !(a.seconds > 0.0 && a.seconds.is_finite()) {
        bail!("--seconds must be a positive number, got {}", a.seconds);
    }
    if !(8..=MAX_BENCH_RAYS).contains(&a.n_rays) {
        bail!("--n-rays must be in 8..={MAX_BENCH_RAYS}, got {}", a.n_rays);
    }
    if let Some(p) = &a.plot
        && p.extension().and_then(|e| e.to_str()) != Some("svg")
    {
        bail!(
            "{}: --plot names the SVG (the PNG is written beside it)",
            p.display()
        );
    }
    let cells = (a.spheres.len() * a.kernel.len() * a.threads.len()) as f64;
    let budget = a.seconds / cells;
    let mut out = std::io::stdout().lock();
    if let Some(p) = &a.plot {
        image_io::check_writable(p)?;
    }
    let mut all_rows = Vec::new();
    let mut all_agree = true;
    for &threads in &a.threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("starting the thread pool")?;
        let s = Settings {
            spheres: a.spheres.clone(),
            planes: a.planes,
            rays: a.rays,
            kernels: a.kernel.clone(),
            threads,
            n_rays: a.n_rays,
            seed: a.seed,
        };
        if !a.json {
            writeln!(
                out,
                "# {} ({}), {} thread(s), {} rays, {} planes, {} rays per scene",
                cpu_model(),
                neumann_kernels::simd_isa(),
                s.threads,
                s.rays.name(),
                s.planes,
                s.n_rays
            )?;
            writeln!(
                out,
                "{:<8} {:>7} {:>7} {:>13} {:>13} {:>13} {:>8} {:>8} {:>11} {:>6} {:>6}",
                "kernel",
                "spheres",
                "prims",
                "scalar Mray/s",
                "packet Mray/s",
                "wide Mray/s",
                "packet×",
                "wide×",
                "Gtests/s/c",
                "hits",
                "agree"
            )?;
        }
        for &kernel in &s.kernels {
            for &n in &s.spheres {
                let row = bench::measure(&s, n, kernel, budget, &pool);
                all_agree &= row.agree;
                all_rows.push(row.clone());
                if a.json {
                    writeln!(out, "{}", serde_json::to_string(&row)?)?;
                } else {
                    writeln!(
                        out,
                        "{:<8} {:>7} {:>7} {:>13.2} {:>13.2} {:>13.2} {:>8.2} {:>8.2} {:>11.2} {:>5.0}% {:>6}",
                        row.kernel,
                        row.spheres,
                        row.spheres + row.planes,
                        row.scalar_mrays,
                        row.packet_mrays,
                        row.wide_mrays,
                        row.speedup,
                        row.wide_speedup,
                        row.packet_gtests_per_core,
                        row.hit_fraction * 100.0,
                        if row.agree { "yes" } else { "NO" }
                    )?;
                }
                out.flush()?;
            }
        }
    }
    if !a.json {
        let peak = bench::peak_fma8_per_s();
        writeln!(
            out,
            "# peak: {peak:.2} G f32x8 FMA/s per core; at {} multiply/FMA ops per pre-test of \
             8 ray-sphere pairs the packet kernel's ceiling is {:.2} G tests/s/core",
            bench::PRETEST_FMA_OPS,
            peak * 8.0 / bench::PRETEST_FMA_OPS
        )?;
    }
    if let Some(p) = &a.plot {
        bench_plot(p, &all_rows)?;
    }
    if !all_agree {
        eprintln!("error: the layouts disagree on some hit (see the agree column)");
        return Ok(EXIT_CHECK_FAILED);
    }
    Ok(0)
}
