//! The command line: one module per subcommand, each with its arguments (clap derive) and
//! the code that checks them, runs the library and reports. `main.rs` only parses and calls
//! [`run`]. The library's enums get their clap value parsers here ([`values`]), so the
//! library does not depend on clap.

mod bench;
mod curve;
mod diff;
mod info;
mod interrupt;
mod merge;
mod render;
mod shard;
mod speedup;
mod values;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};

use crate::sampler::{Filter, FilterKind};
use crate::scene::{Scene, limits};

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
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the version, the SIMD instruction set of this build, lane width and threads.
    Info,
    /// Time scalar vs packet vs wide ray intersection and check that they agree.
    #[command(long_about = bench::ABOUT)]
    Bench(bench::BenchArgs),
    /// Render a scene file to a PNG (tone-mapped) and/or an EXR (linear).
    #[command(long_about = render::ABOUT)]
    Render(render::RenderArgs),
    /// Compare two images (EXR or PNG): RMSE, relative MSE, MAE, max error, means, NaN/inf.
    Diff(diff::DiffArgs),
    /// Error against time (or spp) for several methods and backends: CSV, charts, table.
    #[command(long_about = curve::ABOUT)]
    Curve(curve::CurveArgs),
    /// Time one scene on several backends in alternating rounds: speed-up with quartiles.
    #[command(long_about = speedup::ABOUT)]
    Speedup(speedup::SpeedupArgs),
    /// Add partial films (shards of one render) and write the images.
    #[command(long_about = merge::ABOUT)]
    Merge(merge::MergeArgs),
}

/// Process exit status for a run that completed but found a failed check.
const EXIT_CHECK_FAILED: i32 = 1;

/// Process exit status after an interrupted render (its image was written).
const EXIT_INTERRUPTED: i32 = 130;

/// Runs a command; returns the process exit status.
pub fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Info => info::run(&mut std::io::stdout()),
        Command::Bench(args) => bench::run(args),
        Command::Render(args) => render::run(args),
        Command::Diff(args) => diff::run(args),
        Command::Curve(args) => curve::run(args),
        Command::Speedup(args) => speedup::run(args),
        Command::Merge(args) => merge::run(args),
    }
}

/// A switch given as `on` or `off`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum OnOff {
    On,
    Off,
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

/// `--spp`, checked.
fn check_spp(n: u32) -> Result<u32> {
    if n == 0 || n > limits::MAX_SPP {
        bail!("--spp must be in 1..={}, got {n}", limits::MAX_SPP);
    }
    Ok(n)
}

/// Whether `x` is a positive finite number (false for NaN).
fn positive_finite(x: f64) -> bool {
    x > 0.0 && x.is_finite()
}

/// The filter `--filter` and `--filter-radius` ask for, over the scene's `file`.
fn filter_of(kind: Option<FilterKind>, radius: Option<f32>, file: Filter) -> Result<Filter> {
    if let Some(r) = radius
        && !(positive_finite(r as f64) && r as f64 <= limits::MAX_FILTER_RADIUS)
    {
        bail!(
            "--filter-radius must be a positive number of pixels up to {}, got {r}",
            limits::MAX_FILTER_RADIUS
        );
    }
    Ok(match (kind, radius) {
        (Some(k), r) => Filter::new(k, r),
        (None, Some(r)) => Filter::new(file.kind, Some(r)),
        (None, None) => file,
    })
}
