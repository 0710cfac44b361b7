//! Rendering a scene: tiles × passes of samples, in parallel, into a [`Film`].
//!
//! The image is cut into 16×16 tiles; samples are taken in passes of a few per pixel, each
//! pass a parallel loop over tiles whose results are added to the film in tile order as
//! they complete ([`InOrder`]). Because every sample owns its random stream and is added in
//! sample order, the image depends only on (scene, settings, seed, number of samples): not
//! on the thread count, the pass size, or the backend.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use crate::film::Film;
use crate::integrator::bdpt::{self, BdptConfig};
use crate::integrator::mis::MisMode;
use crate::integrator::pt::{self, PtConfig};
use crate::integrator::{Method, PixelSampling, RayCounts, Tile, TileJob, TileSamples};
use crate::sampler::{Filter, Sampler, SamplerKind};
use crate::scene::Scene;
use crate::tracer::{Backend, Tracer};

mod in_order;

use in_order::{InOrder, Merged};

/// Side of a tile in pixels.
pub const TILE: u32 = 16;

/// Paths per tile and pass the pass size aims for (so waves fill many packets).
const PATHS_PER_TILE: u32 = 2048;

/// How long to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// Exactly this many samples per pixel.
    Spp(u32),
    /// Passes until this many seconds have passed (at least one pass).
    Seconds(f64),
}

/// Everything a render needs besides the scene.
#[derive(Clone, Debug)]
pub struct Job {
    pub backend: Backend,
    pub threads: usize,
    pub seed: u64,
    pub budget: Budget,
    pub method: Method,
    /// Settings shared by all methods (max depth, NEE, BSDF sampling, RR) live here.
    pub pt: PtConfig,
    /// MIS heuristic for BDPT.
    pub mis: MisMode,
    /// Keep one image per BDPT strategy of paths up to this many segments.
    pub strategies: Option<u32>,
    /// Where the samples' numbers come from, and how they spread over their pixels.
    pub sampler: SamplerKind,
    pub filter: Filter,
    /// Only these sample indices of every pixel (a shard of a [`Budget::Spp`] render).
    pub range: Option<std::ops::Range<u32>>,
}

impl Job {
    /// A path-tracing job with default settings.
    pub fn pt(backend: Backend, threads: usize, seed: u64, budget: Budget, pt: PtConfig) -> Job {
        Job {
            backend,
            threads,
            seed,
            budget,
            method: Method::Pt,
            pt,
            mis: MisMode::Power,
            strategies: None,
            sampler: SamplerKind::Independent,
            filter: Filter::default(),
            range: None,
        }
    }

    /// The sample indices the job renders: its range, or all of a sample budget's.
    pub fn samples(&self) -> anyhow::Result<std::ops::Range<u32>> {
        match (&self.range, self.budget) {
            (None, Budget::Spp(n)) => Ok(0..n),
            (None, Budget::Seconds(_)) => Ok(0..crate::scene::limits::MAX_SPP),
            (Some(r), Budget::Spp(n)) if r.start < r.end && r.end <= n => Ok(r.clone()),
            (Some(r), Budget::Spp(n)) => {
                anyhow::bail!(
                    "the sample range {}..{} is not within 0..{n}",
                    r.start,
                    r.end
                )
            }
            (Some(_), Budget::Seconds(_)) => {
                anyhow::bail!("a sample range needs a sample count, not a time budget")
            }
        }
    }

    /// The samples' numbers and filter. The stratified sampler stratifies over the
    /// job's samples per pixel, which a time budget does not fix.
    pub fn sampling(&self) -> anyhow::Result<PixelSampling> {
        let spp = match (self.budget, self.sampler) {
            (Budget::Spp(n), _) => n,
            (Budget::Seconds(_), SamplerKind::Stratified) => anyhow::bail!(
                "the stratified sampler needs a sample count to stratify over: give --spp, \
                 not --time"
            ),
            (Budget::Seconds(_), _) => 1,
        };
        Ok(PixelSampling {
            sampler: Sampler::new(self.sampler, self.seed, spp),
            filter: self.filter,
        })
    }

    fn bdpt_config(&self) -> BdptConfig {
        BdptConfig {
            max_depth: self.pt.max_depth,
            mis: self.mis,
            sampling: self.pt.sampling,
            rr_start: self.pt.rr_start,
            light_only: self.method == Method::Lt,
            record_strategies: self.strategies.is_some(),
        }
    }
}

/// What a render produced.
#[derive(Clone, Debug)]
pub struct Output {
    pub film: Film,
    pub rays: RayCounts,
    pub seconds: f64,
    /// CPU time of the process during the render, where the OS reports it.
    pub cpu_seconds: Option<f64>,
    /// Stopped early by the stop flag.
    pub interrupted: bool,
    /// Completed passes × samples per pass (the spp every pixel has, if not interrupted).
    pub spp: u32,
}

/// The tiles covering a `width × height` image, row by row.
pub fn tiles(width: u32, height: u32) -> Vec<Tile> {
    let mut v = Vec::new();
    for y0 in (0..height).step_by(TILE as usize) {
        for x0 in (0..width).step_by(TILE as usize) {
            v.push(Tile {
                x0,
                y0,
                w: TILE.min(width - x0),
                h: TILE.min(height - y0),
            });
        }
    }
    v
}

/// CPU seconds used by this process so far (Linux: /proc/self/stat), if known.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may contain spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the full line, 12 and 13 here (0-based 11, 12).
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ is 100 on Linux
}

/// Renders `scene`. `progress(samples_done, samples_total)` is called after every tile
/// (total is 0 for a time budget). `stop` ends the render at the next wave; the film then
/// holds every completed tile-pass.
pub fn render(
    scene: &Scene,
    job: &Job,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> anyhow::Result<Output> {
    render_observed(scene, job, stop, progress, &mut |_| {})
}

/// The state of a render after a pass, for [`render_observed`].
pub struct Checkpoint<'a> {
    pub film: &'a Film,
    /// Samples per pixel so far.
    pub spp: u32,
    /// Render time so far, not counting time spent in the observer.
    pub seconds: f64,
    pub rays: RayCounts,
}

/// [`render`], calling `observe` after every completed pass. The time `observe` takes is not
/// counted as render time (nor against a time budget). With a time budget, passes grow
/// geometrically (each at most a quarter of the time so far), so checkpoints come at
/// log-spaced times.
pub fn render_observed(
    scene: &Scene,
    job: &Job,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64, u64) + Sync),
    observe: &mut dyn FnMut(&Checkpoint),
) -> anyhow::Result<Output> {
    let (w, h) = (scene.camera().width, scene.camera().height);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(job.threads)
        .build()?;
    let tracer = job.backend.tracer(scene.geometry());
    let pixels = w as u64 * h as u64;
    // Samples `first ..` of every pixel, as many as the budget says.
    let first = job.samples()?.start;
    let budget = match job.budget {
        Budget::Spp(_) => Budget::Spp(job.samples()?.len() as u32),
        b => b,
    };
    let pass = Pass {
        scene,
        job,
        sampling: job.sampling()?,
        tracer: tracer.as_ref(),
        bdpt: job.bdpt_config(),
        tiles: tiles(w, h),
        stop,
        progress,
        total: match budget {
            Budget::Spp(n) => n as u64 * pixels,
            Budget::Seconds(_) => 0,
        },
        done: AtomicU64::new(0),
    };
    let mut film = Film::new(w, h);
    if let Some(len) = job.strategies {
        film = film.with_strategies(len.min(job.pt.max_depth));
    }
    let mut rays = RayCounts::default();
    let start = Instant::now();
    // Time spent in `observe`, taken off the clock.
    let mut paused = 0.0f64;
    let render_time = |paused: f64| start.elapsed().as_secs_f64() - paused;
    let cpu0 = process_cpu_seconds();
    let (mut spp, mut interrupted) = (0u32, false);
    // Result buffers, one per tile in flight, reused from tile to tile and pass to pass.
    let mut spare: Vec<TileSamples> = Vec::new();
    loop {
        let n = pass_size(budget, spp, render_time(paused));
        if n == 0 {
            break;
        }
        let buffers = std::mem::take(&mut spare);
        let merged = pool.install(|| pass.run(first + spp, n, &mut film, buffers));
        merged.settle(&mut film);
        rays.add(&merged.rays);
        spare = merged.spare;
        if !merged.complete {
            interrupted = true;
            break;
        }
        spp += n;
        let t_obs = Instant::now();
        observe(&Checkpoint {
            film: &film,
            spp,
            seconds: render_time(paused),
            rays,
        });
        paused += t_obs.elapsed().as_secs_f64();
        let complete = matches!(budget, Budget::Spp(target) if spp >= target);
        if stop.load(Ordering::Relaxed) && !complete {
            interrupted = true;
            break;
        }
    }
    let cpu_seconds = match (cpu0, process_cpu_seconds()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    Ok(Output {
        film,
        rays,
        seconds: render_time(paused),
        cpu_seconds,
        interrupted,
        spp,
    })
}

/// Samples per pixel of the next pass, after `spp` in `elapsed` seconds (0: done).
fn pass_size(budget: Budget, spp: u32, elapsed: f64) -> u32 {
    let per_pass = (PATHS_PER_TILE / (TILE * TILE)).max(1);
    match budget {
        Budget::Spp(target) => per_pass.min(target - spp),
        Budget::Seconds(limit) => {
            if spp > 0 && elapsed >= limit {
                return 0;
            }
            // Start with one sample per pixel, then size passes to at most a quarter of the
            // time left (so the budget is kept to within a small fraction) and of the time so
            // far (so passes, and checkpoints, grow geometrically).
            let n = if spp == 0 {
                1
            } else {
                let per_spp = elapsed / spp as f64;
                let left = (limit - elapsed) / per_spp / 4.0;
                let grow = elapsed / per_spp / 4.0;
                (left.min(grow) as u32).clamp(1, per_pass)
            };
            n.min(crate::scene::limits::MAX_SPP - spp)
        }
    }
}

/// What every pass of a render shares.
struct Pass<'a> {
    scene: &'a Scene,
    job: &'a Job,
    sampling: PixelSampling,
    tracer: &'a dyn Tracer,
    bdpt: BdptConfig,
    tiles: Vec<Tile>,
    stop: &'a AtomicBool,
    progress: &'a (dyn Fn(u64, u64) + Sync),
    /// Samples the render will take (0 for a time budget), and has taken.
    total: u64,
    done: AtomicU64,
}

impl Pass<'_> {
    /// Samples `first .. first + n` of every pixel, on the current pool's workers, each
    /// tile added to `film` in tile order as it completes.
    fn run(&self, first: u32, n: u32, film: &mut Film, spare: Vec<TileSamples>) -> Merged {
        let merge = InOrder::new(self.tiles.len(), film, spare, self.job.threads);
        let next_tile = AtomicUsize::new(0);
        rayon::broadcast(|_| {
            // Tiles in order, to whichever worker is free: they complete nearly in order,
            // so few wait for an earlier one before they can be added.
            loop {
                let i = next_tile.fetch_add(1, Ordering::Relaxed);
                let Some(&t) = self.tiles.get(i) else { break };
                let mut out = merge.buffer();
                let complete = self.tile(t, first, n, &mut out);
                if complete {
                    let samples = (t.w * t.h * n) as u64;
                    let d = self.done.fetch_add(samples, Ordering::Relaxed);
                    (self.progress)(d + samples, self.total);
                }
                merge.finish(i, out, complete);
            }
        });
        merge.into_parts()
    }

    /// Renders samples `first .. first + n` of tile `t` into `out`; false if stopped.
    fn tile(&self, tile: Tile, first: u32, n: u32, out: &mut TileSamples) -> bool {
        let job = TileJob {
            scene: self.scene,
            tracer: self.tracer,
            tile,
            first,
            n,
            sampling: self.sampling,
            stop: self.stop,
        };
        let wavefront = self.job.backend.wavefront();
        match (self.job.method, wavefront) {
            (Method::Pt, false) => pt::reference::render_tile(&job, &self.job.pt, out),
            (Method::Pt, true) => pt::wavefront::render_tile(&job, &self.job.pt, out),
            (Method::Lt | Method::Bdpt, false) => {
                bdpt::reference::render_tile(&job, &self.bdpt, out)
            }
            (Method::Lt | Method::Bdpt, true) => {
                bdpt::wavefront::render_tile(&job, &self.bdpt, out)
            }
        }
        .is_some()
    }
}
