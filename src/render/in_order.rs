//! Adding a pass's tiles to the film in tile order as they complete, from any number of
//! workers at once.

use std::sync::{Arc, Mutex};

use super::TILE;
use crate::film::{Film, FilmBand};
use crate::integrator::{RayCounts, TileSamples};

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
pub(super) struct InOrder<'f> {
    queue: Mutex<Queue>,
    bands: Vec<Mutex<FilmBand<'f>>>,
    band_pixels: u32,
    width: u32,
}

pub(super) struct Queue {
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
pub(super) struct Merged {
    pub rays: RayCounts,
    pub light_paths: u64,
    pub invalid: u64,
    pub complete: bool,
    pub spare: Vec<TileSamples>,
}

impl Merged {
    /// Adds the pass's light subpaths and dropped samples to the film's counts.
    pub(super) fn settle(&self, film: &mut Film) {
        film.invalid += self.invalid;
        film.light_paths += self.light_paths;
    }
}

impl<'f> InOrder<'f> {
    /// For a pass of `tiles` tiles on `threads` workers. One or two workers add to one band
    /// (adding takes under a tenth of a tile's time, so they seldom wait for each other, and
    /// a tile's splats need no grouping); more add to bands of whole tile rows, about four
    /// per worker. The bands change no sum, only who may add at once.
    pub(super) fn new(
        tiles: usize,
        film: &'f mut Film,
        spare: Vec<TileSamples>,
        threads: usize,
    ) -> Self {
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
    pub(super) fn buffer(&self) -> TileSamples {
        self.queue().spare.pop().unwrap_or_default()
    }

    /// Hands in tile `i`'s results (`complete` unless the render was stopped in it).
    pub(super) fn finish(&self, i: usize, mut out: TileSamples, complete: bool) {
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
    pub(super) fn into_parts(self) -> Merged {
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

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::super::tiles;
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
