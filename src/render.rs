//! Rendering a scene: tiles × passes of samples, in parallel, into a [`Film`].
//!
//! The image is cut into 16×16 tiles; samples are taken in passes of a few per pixel, each
//! pass a parallel loop over tiles whose results are added to the film in tile order as
//! they complete ([`InOrder`]). Because every sample owns its random stream and is added in
//! sample order, the image depends only on (scene, settings, seed, number of samples): not
//! on the thread count, the pass size, or the backend.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::film::{Film, FilmBand};
use crate::integrator::bdpt::{self, BdptConfig};
use crate::integrator::mis::MisMode;
use crate::integrator::pt::{self, PtConfig};
use crate::integrator::{Method, RayCounts, Tile, TileJob, TileSamples};
use crate::scene::Scene;
use crate::tracer::{Backend, Tracer};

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
        }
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

/// Most bands the film is cut into for adding a pass's tiles ([`InOrder`]).
const MAX_BANDS: u32 = 64;

/// A pass's tile results, added to the film in tile order as they complete, band by band
/// of the film ([`Film::bands`]: whole rows of tiles): each band has its own lock and its
/// own next tile in order. A worker that finishes a tile hands it in, then goes through
/// the bands: one it can lock, it brings up to date, adding its next tiles in order as
/// far as they are finished; one another worker holds, it leaves to that one, which looks
/// again once it lets go. So every pixel's sums are those of adding the tiles one by one in
/// tile order (whatever the thread count and timing), several workers add to different
/// bands at once, each tile is added while its results are still in cache, and only the
/// tiles in flight hold buffers.
struct InOrder<'f> {
    queue: Mutex<Queue>,
    bands: Vec<Mutex<FilmBand<'f>>>,
    band_pixels: u32,
    width: u32,
}

struct Queue {
    /// Finished tiles (with whether they completed) not yet added to every band.
    done: Vec<Option<Arc<(TileSamples, bool)>>>,
    /// Per tile, the bands that have still to take it.
    left: Vec<usize>,
    /// Per band, the first tile it has not taken; only the holder of the band's lock moves
    /// it.
    next: Vec<usize>,
    spare: Vec<TileSamples>,
    rays: RayCounts,
    light_paths: u64,
    /// Every tile handed in so far completed (none was stopped early).
    complete: bool,
}

/// What a pass left behind ([`InOrder::into_parts`]).
struct Merged {
    rays: RayCounts,
    light_paths: u64,
    invalid: u64,
    complete: bool,
    spare: Vec<TileSamples>,
}

impl Merged {
    /// Adds the pass's light subpaths and dropped samples to the film's counts.
    fn settle(&self, film: &mut Film) {
        film.invalid += self.invalid;
        film.light_paths += self.light_paths;
    }
}

impl<'f> InOrder<'f> {
    /// For a pass of `tiles` tiles on `threads` workers. One or two workers add to one band
    /// (adding takes under a tenth of a tile's time, so they seldom wait for each other, and
    /// a tile's splats need no grouping); more add to bands of whole tile rows, about four
    /// per worker. The bands change no sum, only who may add at once.
    fn new(tiles: usize, film: &'f mut Film, spare: Vec<TileSamples>, threads: usize) -> Self {
        let rows = film.height.div_ceil(TILE).max(1);
        let want = if threads <= 2 {
            1
        } else {
            (4 * threads as u32).min(MAX_BANDS)
        };
        let band_rows = rows.div_ceil(want) * TILE;
        let width = film.width;
        let band_pixels = band_rows * width;
        let bands: Vec<_> = film
            .bands(band_pixels as usize)
            .into_iter()
            .map(Mutex::new)
            .collect();
        InOrder {
            queue: Mutex::new(Queue {
                done: (0..tiles).map(|_| None).collect(),
                left: vec![bands.len(); tiles],
                next: vec![0; bands.len()],
                spare,
                rays: RayCounts::default(),
                light_paths: 0,
                complete: true,
            }),
            bands,
            band_pixels,
            width,
        }
    }

    fn queue(&self) -> std::sync::MutexGuard<'_, Queue> {
        self.queue.lock().expect("a render worker panicked")
    }

    /// A result buffer for the next tile.
    fn buffer(&self) -> TileSamples {
        self.queue().spare.pop().unwrap_or_default()
    }

    /// Hands in tile `i`'s results (`complete` unless the render was stopped in it).
    fn finish(&self, i: usize, mut out: TileSamples, complete: bool) {
        let nb = self.bands.len();
        if complete {
            out.group_splats(self.band_pixels, nb);
        }
        // Starting at the band of the tile's own pixels, which has the most to take from it.
        let own = ((out.tile.y0 * self.width) / self.band_pixels) as usize;
        let own = own.min(nb - 1);
        {
            let mut q = self.queue();
            if complete {
                q.rays.add(&out.rays);
                q.light_paths += out.light_paths;
            } else {
                q.complete = false;
            }
            q.done[i] = Some(Arc::new((out, complete)));
        }
        for k in 0..nb {
            self.bring_up_to_date((own + k) % nb);
        }
    }

    /// Adds to band `b` every finished tile it has not taken yet, in order, unless another
    /// worker holds it. `try_lock` fails only while another worker adds to `b`; that one
    /// looks again after letting go, after this worker's tile was handed in, so no finished
    /// tile is left behind.
    fn bring_up_to_date(&self, b: usize) {
        while let Ok(mut band) = self.bands[b].try_lock() {
            loop {
                let (j, tile) = {
                    let mut q = self.queue();
                    let j = q.next[b];
                    let Some(tile) = q.done.get(j).and_then(Clone::clone) else {
                        break;
                    };
                    q.next[b] += 1;
                    (j, tile)
                };
                let (t, complete) = &*tile;
                if *complete {
                    band.add(t, t.band_splats(b));
                }
                drop(tile);
                // The last band to take a tile frees its buffer for the next.
                let mut q = self.queue();
                q.left[j] -= 1;
                if q.left[j] == 0
                    && let Some(tile) = q.done[j].take()
                    && let Ok((t, _)) = Arc::try_unwrap(tile)
                {
                    q.spare.push(t);
                }
            }
            drop(band);
            let q = self.queue();
            if !q.done.get(q.next[b]).is_some_and(Option::is_some) {
                break;
            }
        }
    }

    /// The pass's ray and light subpath counts, the samples it dropped, whether every tile
    /// completed, and the buffers for the next pass.
    fn into_parts(self) -> Merged {
        let q = self.queue.into_inner().expect("a render worker panicked");
        let tiles = q.done.len();
        assert!(
            q.next.iter().all(|&n| n == tiles),
            "every band takes every tile before the pass ends"
        );
        let invalid = self
            .bands
            .into_iter()
            .map(|b| b.into_inner().expect("a render worker panicked").invalid)
            .sum();
        Merged {
            rays: q.rays,
            light_paths: q.light_paths,
            invalid,
            complete: q.complete,
            spare: q.spare,
        }
    }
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
    let pass = Pass {
        scene,
        job,
        tracer: tracer.as_ref(),
        bdpt: job.bdpt_config(),
        tiles: tiles(w, h),
        stop,
        progress,
        total: match job.budget {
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
        let n = pass_size(job.budget, spp, render_time(paused));
        if n == 0 {
            break;
        }
        let merged = pool.install(|| pass.run(spp, n, &mut film, std::mem::take(&mut spare)));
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
        let complete = matches!(job.budget, Budget::Spp(target) if spp >= target);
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
            seed: self.job.seed,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::Splat;
    use crate::rng::Rng;
    use glam::Vec3;

    /// The results of every tile of a `w × h` film: random samples (some NaN), and splats
    /// clustered on a few pixels with values 12 decades apart, so that their f64 sums round
    /// and the order in which a pixel's additions come shows in its sums (a grouping that
    /// reverses each band's splats fails the test below).
    fn random_results(w: u32, h: u32, n: u32) -> Vec<TileSamples> {
        let mut rng = Rng::seeded(7);
        let value = |rng: &mut Rng| {
            let x = rng.f32();
            if x < 0.01 {
                Vec3::new(f32::NAN, 1.0, 1.0)
            } else {
                Vec3::new(x, x * x, 1.0 / (x + 1e-3)) * [1.0, 1e6, 1e12][rng.below(3)]
            }
        };
        tiles(w, h)
            .into_iter()
            .enumerate()
            .map(|(k, t)| {
                let mut out = TileSamples::default();
                out.reset(t, 0, n);
                for v in out.values.iter_mut() {
                    *v = value(&mut rng);
                }
                for _ in 0..500 {
                    let pixel = if rng.f32() < 0.5 {
                        rng.below(5) as u32 * 97
                    } else {
                        rng.below((w * h) as usize) as u32
                    };
                    let value = value(&mut rng);
                    out.splats.push(Splat { pixel, value });
                }
                out.light_paths = 10 + k as u64;
                out
            })
            .collect()
    }

    /// Tiles handed to [`InOrder`] in any order, from any number of threads, in one band or
    /// several, leave the film with the sums, bit for bit, of adding them one by one in tile
    /// order; a tile that did not complete is left out and reported.
    #[test]
    fn tiles_are_added_in_tile_order_whatever_order_they_finish_in() {
        let (w, h, n) = (70u32, 37u32, 3u32);
        let results = random_results(w, h, n);
        assert_eq!(results.len(), 15);
        let mut want = Film::new(w, h);
        for t in &results {
            want.add_tile(t);
        }
        assert!(want.invalid > 20, "some NaN samples and splats are dropped");
        // One thread (one band), in reverse order: nothing can be added until tile 0 comes.
        let mut film = Film::new(w, h);
        let merge = InOrder::new(results.len(), &mut film, Vec::new(), 1);
        for (i, t) in results.iter().enumerate().rev() {
            merge.finish(i, t.clone(), true);
            let want_next = if i == 0 { results.len() } else { 0 };
            assert!(merge.queue().next.iter().all(|&j| j == want_next));
        }
        assert_eq!(merge.bands.len(), 1);
        let merged = merge.into_parts();
        assert!(merged.complete);
        assert_eq!(merged.spare.len(), results.len());
        merged.settle(&mut film);
        assert_eq!(film.bits(), want.bits());
        // Four threads, each tile finished after a random pause.
        for round in 0..4u64 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(4)
                .build()
                .expect("pool");
            let mut film = Film::new(w, h);
            let merge = InOrder::new(results.len(), &mut film, Vec::new(), 4);
            assert_eq!(merge.bands.len(), 3, "three bands of one tile row each");
            let next = AtomicUsize::new(0);
            pool.broadcast(|_| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(t) = results.get(i) else { break };
                    let mut rng = Rng::stream(round, i as u64, 0);
                    std::thread::sleep(std::time::Duration::from_micros(rng.below(300) as u64));
                    merge.finish(i, t.clone(), true);
                }
            });
            let merged = merge.into_parts();
            assert!(merged.complete);
            merged.settle(&mut film);
            assert_eq!(film.bits(), want.bits(), "round {round}");
        }
        // Tile 4 stopped early: the others are added, it is not, and the pass reports it.
        let mut want = Film::new(w, h);
        for (i, t) in results.iter().enumerate() {
            if i != 4 {
                want.add_tile(t);
            }
        }
        let mut film = Film::new(w, h);
        let merge = InOrder::new(results.len(), &mut film, Vec::new(), 3);
        for (i, t) in results.iter().enumerate() {
            merge.finish(i, t.clone(), i != 4);
        }
        let merged = merge.into_parts();
        assert!(!merged.complete);
        merged.settle(&mut film);
        assert_eq!(film.bits(), want.bits());
    }
}
