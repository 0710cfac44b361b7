//! Command-line interface (clap derive). `main.rs` only parses and calls [`run`].

use std::io::Write;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use crate::bench::{self, Kernel, RayKind, Settings};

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
}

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
}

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
    }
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
    if let Some(&n) = a.spheres.iter().find(|&&n| n > 1 << 20) {
        bail!("--spheres {n} is more than the bench supports (1048576)");
    }
    if a.threads.is_empty() || a.threads.contains(&0) {
        bail!("--threads needs thread counts of at least 1");
    }
    if !(a.seconds > 0.0 && a.seconds.is_finite()) {
        bail!("--seconds must be a positive number, got {}", a.seconds);
    }
    if a.n_rays < 8 {
        bail!("--n-rays must be at least 8");
    }
    let cells = (a.spheres.len() * a.kernel.len() * a.threads.len()) as f64;
    let budget = a.seconds / cells;
    let mut out = std::io::stdout().lock();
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
            seconds: a.seconds,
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
    if !all_agree {
        eprintln!("error: the layouts disagree on some hit (see the agree column)");
        return Ok(EXIT_CHECK_FAILED);
    }
    Ok(0)
}
