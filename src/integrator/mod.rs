//! Integrators, each written once over the [`crate::tracer::Tracer`] seam.

pub mod bdpt;
pub mod mis;
pub mod pt;
mod wave;

use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;

use crate::lanes::{F, Lanes, M, Mask, Real, lanes};
use crate::sampler::{Draws, Filter, Sampler, Slot};
use crate::scene::Scene;
use crate::tracer::Tracer;

/// How a render's samples draw their numbers, and where in their pixels they fall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelSampling {
    pub sampler: Sampler,
    pub filter: Filter,
}

impl PixelSampling {
    /// Independent numbers and the pixel's own box: the default.
    pub fn independent(seed: u64) -> PixelSampling {
        PixelSampling {
            sampler: Sampler::independent(seed),
            filter: Filter::default(),
        }
    }
}

/// The samples `at(l)` of the lanes of width `L`, each worked out once (a sample's pixel
/// and index take integer divisions).
#[inline(always)]
pub(crate) fn samples_at<L: Lanes>(at: impl Fn(usize) -> pt::SampleAt) -> [pt::SampleAt; 8] {
    std::array::from_fn(|l| {
        if l < L::N {
            at(l)
        } else {
            pt::SampleAt::default()
        }
    })
}

/// Samples `at(l)` start at the camera: their draws, and the image positions they look
/// through (the pixel's centre, offset by the filter).
#[inline(always)]
pub(crate) fn camera_sample<L: Lanes>(
    ps: &PixelSampling,
    at: impl Fn(usize) -> pt::SampleAt,
) -> (Draws<L>, F<L>, F<L>) {
    let mut draws = Draws::<L>::new(&ps.sampler, |l| {
        let a = at(l);
        (a.pixel, a.index)
    });
    let [u, v] = draws.get2(Slot::Camera, M::<L>::from_bool(true));
    let f = &ps.filter;
    let x = lanes::<L>(|l| at(l).x as f32 + 0.5) + lanes::<L>(|l| f.offset(u.lane(l)));
    let y = lanes::<L>(|l| at(l).y as f32 + 0.5) + lanes::<L>(|l| f.offset(v.lane(l)));
    (draws, x, y)
}

/// A tile's samples to render: which, of which scene, with which tracer.
#[derive(Clone, Copy)]
pub struct TileJob<'a> {
    pub scene: &'a Scene,
    pub tracer: &'a dyn Tracer,
    pub tile: Tile,
    /// Samples `first .. first + n` of every pixel.
    pub first: u32,
    pub n: u32,
    pub sampling: PixelSampling,
    /// Raised to stop the render (checked between waves, or between pixels).
    pub stop: &'a AtomicBool,
}

impl TileJob<'_> {
    /// The tile's samples in slot order: its pixels row by row, each pixel's samples in
    /// order.
    pub(crate) fn samples(&self) -> impl Iterator<Item = pt::SampleAt> + '_ {
        (0..self.slots() as u32).map(|slot| self.sample(slot))
    }

    /// The sample in slot `slot` (below [`TileJob::slots`]).
    #[inline]
    pub(crate) fn sample(&self, slot: u32) -> pt::SampleAt {
        let (t, width) = (self.tile, self.scene.camera().width);
        let (p, k) = (slot / self.n, slot % self.n);
        let (x, y) = (t.x0 + p % t.w, t.y0 + p / t.w);
        pt::SampleAt {
            slot,
            pixel: y as u64 * width as u64 + x as u64,
            index: (self.first + k) as u64,
            x,
            y,
        }
    }

    /// The tile's samples eight at a time: the lanes holding one (as bits), and the sample
    /// of each lane (lanes past the last sample repeat it).
    pub(crate) fn sample_packets(
        &self,
    ) -> impl Iterator<Item = (u32, impl Fn(usize) -> pt::SampleAt + '_)> + '_ {
        let n = self.slots() as u32;
        (0..n).step_by(neumann_kernels::LANES).map(move |first| {
            let lanes = (n - first).min(neumann_kernels::LANES as u32);
            let at = move |l: usize| self.sample(first + (l as u32).min(lanes - 1));
            ((1u32 << lanes) - 1, at)
        })
    }

    /// Samples in the tile.
    pub(crate) fn slots(&self) -> usize {
        (self.tile.w * self.tile.h * self.n) as usize
    }

    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// A rectangle of pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub w: u32,
    pub h: u32,
}

/// A contribution that lands on an arbitrary pixel (light tracing: a light subpath vertex
/// seen by the camera), to be divided by the number of light subpaths per pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Splat {
    pub pixel: u32,
    pub value: Vec3,
}

/// One contribution of one strategy, kept only when per-strategy images are asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrategyRecord {
    /// Index of the strategy (see [`strategy_index`]).
    pub strategy: u32,
    /// A sample slot of the tile (camera-side strategies) or a pixel (splats).
    pub target: u32,
    pub splat: bool,
    pub weighted: Vec3,
    pub unweighted: Vec3,
}

/// Index of strategy (s, t) among all strategies of paths of at most `L` segments, ordered by
/// path length `s + t - 1` and then by `s`: (0,2), (1,1), (0,3), (1,2), (2,1), …
#[inline]
pub fn strategy_index(s: u32, t: u32) -> usize {
    let len = (s + t - 1) as usize;
    (len - 1) * (len + 2) / 2 + s as usize
}

/// Number of strategies for paths of 1..=`max_len` segments.
pub fn strategy_count(max_len: u32) -> usize {
    let l = max_len as usize;
    l * (l + 3) / 2
}

/// (s, t) of strategy index `i`.
pub fn strategy_of(i: usize) -> (u32, u32) {
    let mut len = 1;
    while strategy_index(0, len as u32 + 2) <= i {
        len += 1;
    }
    let s = i - strategy_index(0, len as u32 + 1);
    (s as u32, (len + 1 - s) as u32)
}

/// The samples of one tile: `values[p * n + k]` is sample `first + k` of the tile's pixel
/// `p` (row-major within the tile), plus light-tracing splats onto any pixel.
#[derive(Clone, Debug, Default)]
pub struct TileSamples {
    pub tile: Tile,
    pub first: u32,
    pub n: u32,
    pub values: Vec<Vec3>,
    pub rays: RayCounts,
    /// Splats in the order they were made; after [`TileSamples::group_splats`], grouped by
    /// film band (in that order within each band).
    pub splats: Vec<Splat>,
    /// Band `b`'s splats are `splats[splat_bands[b] .. splat_bands[b + 1]]` once grouped.
    pub splat_bands: Vec<u32>,
    /// Where the grouping sorts into, and each splat's band (kept, as the buffer is, from
    /// tile to tile).
    grouped: Vec<Splat>,
    band_of: Vec<u8>,
    /// Light subpaths traced (one per sample of a bidirectional method, none for PT).
    pub light_paths: u64,
    pub records: Vec<StrategyRecord>,
}

impl TileSamples {
    /// Empties `self` for samples `first .. first + n` of `tile`, keeping its buffers: a
    /// render reuses the few it needs (one per tile in flight) from tile to tile, so it
    /// neither allocates nor page-faults its results' memory afresh, and writes it while
    /// it is still in cache.
    pub fn reset(&mut self, tile: Tile, first: u32, n: u32) {
        self.tile = tile;
        self.first = first;
        self.n = n;
        self.values.clear();
        self.values
            .resize((tile.w * tile.h * n) as usize, Vec3::ZERO);
        self.rays = RayCounts::default();
        self.splats.clear();
        self.splat_bands.clear();
        self.light_paths = 0;
        self.records.clear();
    }

    /// Groups the splats into `bands` (1 to 256) bands of `band_pixels` pixels (the last
    /// one takes the rest), keeping their order within a band (a stable counting sort), so
    /// that each band of the film can take its splats from every tile in order, in parallel
    /// with the others ([`crate::film::Film::bands`]).
    pub fn group_splats(&mut self, band_pixels: u32, bands: usize) {
        assert!(
            (1..=256).contains(&bands),
            "{bands} bands: 1 to 256 are allowed"
        );
        // p / band_pixels as a multiply-shift: with m = ⌈2⁶⁴ / d⌉, ⌊p m / 2⁶⁴⌋ = ⌊p / d⌋
        // for every 32-bit p (a division per splat cost more than the rest of the sort).
        let m = (u64::MAX / band_pixels.max(1) as u64) as u128 + 1;
        let band = |s: &Splat| (((s.pixel as u128 * m) >> 64) as usize).min(bands - 1);
        let starts = &mut self.splat_bands;
        starts.clear();
        if bands == 1 {
            starts.extend([0, self.splats.len() as u32]);
            return;
        }
        starts.resize(bands + 1, 0);
        self.band_of.clear();
        self.band_of
            .extend(self.splats.iter().map(|s| band(s) as u8));
        for &b in &self.band_of {
            starts[b as usize + 1] += 1;
        }
        for b in 0..bands {
            starts[b + 1] += starts[b];
        }
        self.grouped.clear();
        self.grouped.resize(
            self.splats.len(),
            Splat {
                pixel: 0,
                value: Vec3::ZERO,
            },
        );
        let mut at = [0u32; 256];
        at[..bands].copy_from_slice(&starts[..bands]);
        for (s, &b) in self.splats.iter().zip(&self.band_of) {
            let k = &mut at[b as usize];
            self.grouped[*k as usize] = *s;
            *k += 1;
        }
        std::mem::swap(&mut self.splats, &mut self.grouped);
    }

    /// Band `b`'s splats, once grouped.
    pub fn band_splats(&self, b: usize) -> &[Splat] {
        &self.splats[self.splat_bands[b] as usize..self.splat_bands[b + 1] as usize]
    }
}

/// Integration method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Path tracing: camera → light, next-event estimation + BSDF sampling by MIS.
    Pt,
    /// Light tracing: light → camera, every non-specular vertex splatted to the camera.
    Lt,
    /// Bidirectional path tracing: every join of a light and a camera subpath, MIS-weighted.
    Bdpt,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Pt => "pt",
            Method::Lt => "lt",
            Method::Bdpt => "bdpt",
        }
    }
}

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RayCounts {
    pub camera: u64,
    pub bounce: u64,
    pub shadow: u64,
    /// Rays traced as light subpaths (emission and their bounces).
    pub light: u64,
    /// Shadow rays that travelled in full 8-wide packets.
    pub shadow_in_full_packets: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.camera + self.bounce + self.shadow + self.light
    }

    pub fn add(&mut self, o: &RayCounts) {
        self.camera += o.camera;
        self.bounce += o.bounce;
        self.shadow += o.shadow;
        self.light += o.light;
        self.shadow_in_full_packets += o.shadow_in_full_packets;
    }

    /// Counts a batch of `n` shadow rays (the last packet of a batch may be partial).
    pub fn add_shadow_batch(&mut self, n: usize) {
        self.shadow += n as u64;
        self.shadow_in_full_packets += (n / 8 * 8) as u64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// `group_splats` puts every splat in the band of its pixel (the last band taking the
    /// rest) and keeps the order they were made in within each band, for band sizes from 1
    /// pixel up to more than the image.
    #[test]
    fn splats_are_grouped_by_band_in_the_order_they_were_made() {
        let mut rng = Rng::seeded(3);
        for (band_pixels, bands) in [
            (1, 1),
            (1, 7),
            (37, 5),
            (1000, 12),
            (4096, 64),
            (u32::MAX, 3),
        ] {
            let mut t = TileSamples::default();
            for k in 0..3000u32 {
                let pixel = match k % 3 {
                    0 => rng.below(60_000) as u32,
                    1 => u32::MAX - rng.below(100) as u32,
                    _ => (rng.below(64) as u32) * band_pixels.min(1 << 20),
                };
                // The value records the order the splats were made in.
                t.splats.push(Splat {
                    pixel,
                    value: Vec3::splat(k as f32),
                });
            }
            let made = t.splats.clone();
            t.group_splats(band_pixels, bands);
            assert_eq!(t.splat_bands.len(), bands + 1);
            let want = |s: &Splat| ((s.pixel / band_pixels) as usize).min(bands - 1);
            for b in 0..bands {
                let got = t.band_splats(b);
                let expect: Vec<Splat> = made.iter().filter(|s| want(s) == b).copied().collect();
                assert_eq!(
                    got,
                    &expect[..],
                    "band {b} of {bands}, {band_pixels} pixels each"
                );
            }
        }
    }
}
