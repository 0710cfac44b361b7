//! `neumann bench`: the three intersection layouts timed on synthetic scenes, their hits
//! compared while they are timed.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::info::cpu_model;
use super::values::AccelArg;
use super::{EXIT_CHECK_FAILED, check_threads};
use crate::image_io;
use crate::scene::limits;
use crate::tools::bench::{self, Kernel, RayKind, Row, Settings};

pub(super) const ABOUT: &str = "Time the three intersection layouts on synthetic scenes: \
scalar (one ray at a time, the reference), packet (8 rays per SIMD packet, each primitive \
broadcast) and wide (one ray against 8 primitives per SIMD step). Spheres sit in a 20-unit \
cube, one per random cell of a grid; the first six planes are the walls of a box around it. \
While timing, the hits of all layouts are compared bit for bit; the command exits with \
status 1 if any layout disagrees.";

#[derive(clap::Args, Debug)]
pub(super) struct BenchArgs {
    /// Sphere counts to time, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,9,64,1024")]
    spheres: Vec<usize>,
    /// Number of planes (the first six form a box around the spheres).
    #[arg(long, default_value_t = 6)]
    planes: usize,
    /// Ray distribution.
    #[arg(long, value_enum, default_value_t = RayKind::Random)]
    rays: RayKind,
    /// Query kinds to time, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "closest,any")]
    kernel: Vec<Kernel>,
    /// Sphere search to time, comma-separated (e.g. flat,bvh to compare them).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "auto")]
    accel: Vec<AccelArg>,
    /// Worker thread counts to time, comma-separated (e.g. 1,2 to see the scaling).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    threads: Vec<usize>,
    /// Approximate total time budget in seconds.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Rays per scene.
    #[arg(long, default_value_t = 1 << 16)]
    n_rays: usize,
    /// Seed of the scenes and rays.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object per line instead of a table.
    #[arg(long)]
    json: bool,
    /// Also chart Mrays/s against the number of spheres (closest hit, every layout, log x)
    /// to this SVG; a PNG is written beside it.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Also write each sphere count's closest-hit case (spheres, rays and the reference's
    /// hits) to DIR/spheres-N.bin, for timing a peer renderer on the same rays
    /// (benches/embree/run.sh). Needs --planes 0.
    #[arg(long, value_name = "DIR")]
    export: Option<PathBuf>,
}

/// Most rays per bench scene (16 Mi rays hold 512 MiB in packets, plus the hits).
const MAX_BENCH_RAYS: usize = 1 << 24;

pub(super) fn run(a: BenchArgs) -> Result<i32> {
    check(&a)?;
    if let Some(p) = &a.plot {
        image_io::check_writable(p)?;
    }
    if let Some(dir) = &a.export {
        export(dir, &a)?;
    }
    let cells = (a.spheres.len() * a.kernel.len() * a.threads.len() * a.accel.len()) as f64;
    let budget = a.seconds / cells;
    let mut out = std::io::stdout().lock();
    let mut rows = Vec::new();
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
            header(&mut out, &s)?;
        }
        for (&kernel, &accel) in s
            .kernels
            .iter()
            .flat_map(|k| a.accel.iter().map(move |x| (k, &x.0)))
        {
            for &n in &s.spheres {
                let row = bench::measure(&s, n, kernel, accel, budget, &pool);
                if a.json {
                    writeln!(out, "{}", serde_json::to_string(&row)?)?;
                } else {
                    line(&mut out, &row)?;
                }
                out.flush()?;
                rows.push(row);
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
        chart(p, &rows)?;
    }
    if rows.iter().any(|r| !r.agree) {
        eprintln!("error: the layouts disagree on some hit (see the agree column)");
        return Ok(EXIT_CHECK_FAILED);
    }
    Ok(0)
}

/// Writes the `--export` files.
fn export(dir: &Path, a: &BenchArgs) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let s = Settings {
        spheres: a.spheres.clone(),
        planes: 0,
        rays: a.rays,
        kernels: vec![Kernel::Closest],
        threads: 1,
        n_rays: a.n_rays,
        seed: a.seed,
    };
    for &n in &a.spheres {
        let path = dir.join(format!("spheres-{n}.bin"));
        image_io::write_atomic(&path, &bench::export(n, &s))?;
    }
    Ok(())
}

/// The arguments' limits.
fn check(a: &BenchArgs) -> Result<()> {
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
    if a.export.is_some() && a.planes != 0 {
        bail!("--export needs --planes 0 (the exported scenes hold spheres only)");
    }
    if a.accel.is_empty() {
        bail!("--accel needs at least one of flat, bvh, auto");
    }
    if a.threads.is_empty() {
        bail!("--threads needs at least one thread count");
    }
    for &t in &a.threads {
        check_threads(t)?;
    }
    if !super::positive_finite(a.seconds) {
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
    Ok(())
}

/// The table's title and column heads for one thread count.
fn header(out: &mut dyn Write, s: &Settings) -> Result<()> {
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
        "{:<8} {:<5} {:>7} {:>7} {:>13} {:>13} {:>13} {:>8} {:>8} {:>11} {:>6} {:>6}",
        "kernel",
        "accel",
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
    Ok(())
}

/// One row of the table.
fn line(out: &mut dyn Write, row: &Row) -> Result<()> {
    writeln!(
        out,
        "{:<8} {:<5} {:>7} {:>7} {:>13.2} {:>13.2} {:>13.2} {:>8.2} {:>8.2} {:>11.2} {:>5.0}% {:>6}",
        row.kernel,
        row.accel,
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
    Ok(())
}

/// Mrays/s against spheres for every layout (first thread count and kernel), log–log.
fn chart(svg: &Path, rows: &[Row]) -> Result<()> {
    use crate::tools::plot::{self, LogLog, Series};
    let Some(first) = rows.first() else {
        bail!("nothing was measured");
    };
    let pick: Vec<&Row> = rows
        .iter()
        .filter(|r| r.kernel == first.kernel && r.threads == first.threads)
        .collect();
    // One series per layout and sphere search; the flat list's dashed beside a BVH's.
    let mut accels: Vec<&str> = pick.iter().map(|r| r.accel).collect();
    accels.dedup();
    type Layout = (&'static str, usize, fn(&Row) -> f64);
    let layouts: [Layout; 3] = [
        ("packet (8 rays × 1 primitive)", 1, |r| r.packet_mrays),
        ("wide (1 ray × 8 primitives)", 2, |r| r.wide_mrays),
        ("scalar", 0, |r| r.scalar_mrays),
    ];
    let mut series = Vec::new();
    for &accel in &accels {
        for (name, colour, f) in layouts {
            series.push(Series {
                name: if accels.len() > 1 {
                    format!("{name}, {accel}")
                } else {
                    name.into()
                },
                points: pick
                    .iter()
                    .filter(|r| r.accel == accel)
                    .map(|r| (r.spheres as f64, f(r)))
                    .collect(),
                dashed: accels.len() > 1 && accel == "flat",
                colour,
            });
        }
    }
    let title = format!(
        "{} hit, {} rays, {} planes, {} thread(s) — {}",
        first.kernel,
        first.rays,
        first.planes,
        first.threads,
        neumann_kernels::simd_isa()
    );
    plot::loglog(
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
