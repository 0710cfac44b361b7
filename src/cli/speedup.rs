//! `neumann speedup`: one scene on several backends in alternating rounds.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{Result, bail};

use super::{
    EXIT_CHECK_FAILED, OnOff, check_depth, check_size, check_spp, check_threads, interrupt,
};
use crate::image_io;
use crate::integrator::Method;
use crate::integrator::mis::MisMode;
use crate::integrator::pt::PtConfig;
use crate::sampler::SamplerKind;
use crate::scene::Scene;
use crate::tools::speedup;
use crate::tracer::Backend;

pub(super) const ABOUT: &str = "Render a scene again and again with each backend at each thread \
count, in rounds: every round renders it once with each (threads, backend) pair, back to \
back, the backends' order reversed every other round. Prints each pair's median and best \
samples per second and its speed-up over the first backend: the median of the per-round \
ratios, with their quartiles, so that a shared machine's drift between rounds cancels out. \
Every image is compared bit for bit with the first; the command exits with status 1 if \
any differs. The times are render times (the scene is loaded once, and no image is \
written).";

#[derive(clap::Args, Debug)]
pub(super) struct SpeedupArgs {
    /// The scene file.
    scene: PathBuf,
    /// Integration method.
    #[arg(long, value_enum, default_value_t = Method::Pt)]
    method: Method,
    /// MIS heuristic of BDPT.
    #[arg(long, value_enum, default_value_t = MisMode::Power)]
    mis: MisMode,
    /// Samples per pixel of every render.
    #[arg(long, default_value_t = 16)]
    spp: u32,
    /// Image width [default: the scene's render.width].
    #[arg(long)]
    width: Option<u32>,
    /// Image height [default: the scene's render.height].
    #[arg(long)]
    height: Option<u32>,
    /// Backends, comma-separated; the first is the one the speed-ups are taken against.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "scalar,packet"
    )]
    backends: Vec<Backend>,
    /// Worker thread counts, comma-separated [default: 1 and all cores].
    #[arg(long, value_delimiter = ',')]
    threads: Option<Vec<usize>>,
    /// Rounds (each renders every thread count × backend once).
    #[arg(long, default_value_t = 7)]
    rounds: usize,
    /// Random seed [default: the scene's render.seed].
    #[arg(long)]
    seed: Option<u64>,
    /// Longest path in segments [default: the scene's].
    #[arg(long)]
    max_depth: Option<u32>,
    /// Samplers, comma-separated; the first is the one the others' cost is taken against.
    #[arg(
        long,
        alias = "sampler",
        value_enum,
        value_delimiter = ',',
        default_value = "independent"
    )]
    samplers: Vec<SamplerKind>,
    /// Next-event estimation (path tracing only).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    nee: OnOff,
    /// Also write the rows (every round's samples per second included) as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// No progress bar.
    #[arg(short, long)]
    quiet: bool,
}

/// Most rounds of `neumann speedup`.
const MAX_ROUNDS: usize = 1000;

pub(super) fn run(a: SpeedupArgs) -> Result<i32> {
    let scene = Scene::load(&a.scene)?;
    let (w, h) = (
        a.width.unwrap_or(scene.settings().width),
        a.height.unwrap_or(scene.settings().height),
    );
    check_size(w, h)?;
    check_spp(a.spp)?;
    if a.rounds == 0 || a.rounds > MAX_ROUNDS {
        bail!("--rounds must be in 1..={MAX_ROUNDS}, got {}", a.rounds);
    }
    for (i, b) in a.backends.iter().enumerate() {
        if a.backends[..i].contains(b) {
            bail!("--backends names {} twice", b.name());
        }
    }
    for (i, k) in a.samplers.iter().enumerate() {
        if a.samplers[..i].contains(k) {
            bail!("--samplers names {} twice", k.name());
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
    let settings = speedup::Settings {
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
        samplers: a.samplers.clone(),
    };
    let scene = scene.with_size(w, h);
    let bar = (!a.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(0);
        if let Ok(s) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {pos}/{len} renders",
        ) {
            b.set_style(s);
        }
        b
    });
    let rows = speedup::run(
        &scene,
        &settings,
        interrupt::stop_flag(),
        &mut |done, total| {
            if let Some(b) = &bar {
                b.set_length(total as u64);
                b.set_position(done as u64);
            }
        },
    )?;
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
    speedup::table(&rows, a.backends[0], &mut out)?;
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
