//! The film: box-filtered pixels accumulated in f64 (sum, sum of squares and count per
//! pixel), so that 10^5 samples of a pixel add up without drift and the standard error of
//! every pixel is known; plus a splat buffer for light tracing (contributions that land on
//! any pixel, normalised by the number of light subpaths per pixel), and optionally one
//! image per BDPT strategy.

use glam::{DVec3, Vec3};

use crate::integrator::{SPLAT_BANDS, TileSamples, strategy_count, strategy_of};

/// Per-strategy images: weighted and unweighted sums, camera-side and splatted.
#[derive(Clone, Debug)]
pub struct StrategyFilms {
    /// Longest path the images cover.
    pub max_len: u32,
    weighted: Vec<Vec<DVec3>>,
    unweighted: Vec<Vec<DVec3>>,
}

impl StrategyFilms {
    pub fn count(&self) -> usize {
        self.weighted.len()
    }
}

#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    sum: Vec<DVec3>,
    sum2: Vec<DVec3>,
    count: Vec<u32>,
    /// Samples discarded because they were NaN or infinite.
    pub invalid: u64,
    splat: Vec<DVec3>,
    /// Light subpaths traced (for a bidirectional method: one per pixel sample).
    pub light_paths: u64,
    pub strategies: Option<StrategyFilms>,
}

/// A band of whole image rows of a film, starting at row `y0`.
struct Band<'a> {
    y0: usize,
    width: usize,
    sum: &'a mut [DVec3],
    sum2: &'a mut [DVec3],
    count: &'a mut [u32],
}

impl Band<'_> {
    /// Adds a tile lying in this band; returns the number of invalid samples dropped.
    fn add_tile(&mut self, t: &TileSamples) -> u64 {
        let mut invalid = 0;
        let mut k = 0;
        for py in 0..t.tile.h as usize {
            for px in 0..t.tile.w as usize {
                let i = (t.tile.y0 as usize + py - self.y0) * self.width + t.tile.x0 as usize + px;
                for _ in 0..t.n {
                    let v = t.values[k];
                    k += 1;
                    if !v.is_finite() {
                        invalid += 1;
                        continue;
                    }
                    let v = v.as_dvec3();
                    self.sum[i] += v;
                    self.sum2[i] += v * v;
                    self.count[i] += 1;
                }
            }
        }
        invalid
    }
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        let n = width as usize * height as usize;
        Film {
            width,
            height,
            sum: vec![DVec3::ZERO; n],
            sum2: vec![DVec3::ZERO; n],
            count: vec![0; n],
            invalid: 0,
            splat: vec![DVec3::ZERO; n],
            light_paths: 0,
            strategies: None,
        }
    }

    /// Also keeps one image per strategy of paths up to `max_len` segments.
    pub fn with_strategies(mut self, max_len: u32) -> Film {
        let n = self.count.len();
        let k = strategy_count(max_len);
        self.strategies = Some(StrategyFilms {
            max_len,
            weighted: vec![vec![DVec3::ZERO; n]; k],
            unweighted: vec![vec![DVec3::ZERO; n]; k],
        });
        self
    }

    /// Pixels per band of the splat buffer (the last band may be shorter), as
    /// [`TileSamples::group_splats`] takes it.
    pub fn splat_band_pixels(&self) -> u32 {
        (self.splat.len().div_ceil(SPLAT_BANDS) as u32).max(1)
    }

    /// Adds what tiles contribute beyond their own pixels: splats onto any pixel, the light
    /// subpath count, and per-strategy records, in the order given. Each tile's splats
    /// must be grouped ([`TileSamples::group_splats`] with [`Film::splat_band_pixels`]);
    /// the bands are added in parallel (on the current rayon pool), each pixel's splats in
    /// tile order and then in the order they were made, so the sums do not depend on the
    /// thread count.
    pub fn add_splats(&mut self, tiles: &[&TileSamples]) {
        use rayon::prelude::*;
        let band_pixels = self.splat_band_pixels() as usize;
        for t in tiles {
            assert!(
                t.splat_bands.len() == SPLAT_BANDS + 1
                    && *t.splat_bands.last().expect("bands") as usize == t.splats.len(),
                "a tile's splats were not grouped"
            );
        }
        let invalid: u64 = self
            .splat
            .par_chunks_mut(band_pixels)
            .enumerate()
            .map(|(b, band)| {
                let lo = b * band_pixels;
                let mut invalid = 0;
                for t in tiles {
                    let range = t.splat_bands[b] as usize..t.splat_bands[b + 1] as usize;
                    for s in &t.splats[range] {
                        if s.value.is_finite() {
                            band[s.pixel as usize - lo] += s.value.as_dvec3();
                        } else {
                            invalid += 1;
                        }
                    }
                }
                invalid
            })
            .sum();
        self.invalid += invalid;
        for t in tiles {
            self.light_paths += t.light_paths;
            self.add_records(t);
        }
    }

    /// Adds a tile's per-strategy records (if the film keeps strategy images).
    fn add_records(&mut self, t: &TileSamples) {
        if let Some(st) = &mut self.strategies {
            let w = self.width as usize;
            for r in &t.records {
                let i = r.strategy as usize;
                if i >= st.weighted.len() || !r.weighted.is_finite() || !r.unweighted.is_finite() {
                    continue;
                }
                let pixel = if r.splat {
                    r.target as usize
                } else {
                    let p = (r.target / t.n) as usize;
                    (t.tile.y0 as usize + p / t.tile.w as usize) * w
                        + t.tile.x0 as usize
                        + p % t.tile.w as usize
                };
                st.weighted[i][pixel] += r.weighted.as_dvec3();
                st.unweighted[i][pixel] += r.unweighted.as_dvec3();
            }
        }
    }

    /// The factor that turns a pixel's splat sum into radiance: pixels / light subpaths.
    fn splat_scale(&self) -> f64 {
        if self.light_paths == 0 {
            0.0
        } else {
            self.len() as f64 / self.light_paths as f64
        }
    }

    /// Image `i` of the per-strategy films (weighted or not), RGB interleaved.
    pub fn strategy_rgb(&self, i: usize, weighted: bool) -> Option<Vec<f32>> {
        let st = self.strategies.as_ref()?;
        let (_, t) = strategy_of(i);
        let buf = if weighted {
            &st.weighted[i]
        } else {
            &st.unweighted[i]
        };
        let scale = self.splat_scale();
        Some(
            buf.iter()
                .enumerate()
                .flat_map(|(p, v)| {
                    let v = if t == 1 {
                        *v * scale
                    } else {
                        match self.count[p] {
                            0 => DVec3::ZERO,
                            c => *v / c as f64,
                        }
                    };
                    v.as_vec3().to_array()
                })
                .collect(),
        )
    }

    /// Adds one sample to pixel `i` (row-major); NaN/inf samples are counted and dropped.
    #[inline]
    pub fn add(&mut self, i: usize, v: Vec3) {
        if !v.is_finite() {
            self.invalid += 1;
            return;
        }
        let v = v.as_dvec3();
        self.sum[i] += v;
        self.sum2[i] += v * v;
        self.count[i] += 1;
    }

    /// Adds many tiles, in parallel over bands of `rows` image rows; `tiles` must be sorted by
    /// `y0` and each tile must lie within one band. Within a pixel, samples are added in the
    /// order of `tiles`, so the result is the same as adding them one by one.
    pub fn add_tiles(&mut self, tiles: &[&TileSamples], rows: u32) {
        use rayon::prelude::*;
        let w = self.width as usize;
        let rows = rows as usize;
        let chunk = rows * w;
        let bands: Vec<Band> = self
            .sum
            .chunks_mut(chunk)
            .zip(self.sum2.chunks_mut(chunk))
            .zip(self.count.chunks_mut(chunk))
            .enumerate()
            .map(|(b, ((sum, sum2), count))| Band {
                y0: b * rows,
                width: w,
                sum,
                sum2,
                count,
            })
            .collect();
        let invalid: u64 = bands
            .into_par_iter()
            .map(|mut band| {
                let lo = band.y0 as u32;
                let hi = lo + rows as u32;
                tiles
                    .iter()
                    .filter(|t| t.tile.y0 >= lo && t.tile.y0 < hi)
                    .map(|t| band.add_tile(t))
                    .sum::<u64>()
            })
            .sum();
        self.invalid += invalid;
    }

    pub fn len(&self) -> usize {
        self.count.len()
    }

    pub fn is_empty(&self) -> bool {
        self.count.is_empty()
    }

    /// Samples held by pixel `i`.
    pub fn count(&self, i: usize) -> u32 {
        self.count[i]
    }

    /// The pixel's estimate: the mean of its own samples plus its splats (zero for a pixel
    /// without samples).
    pub fn mean(&self, i: usize) -> DVec3 {
        let own = match self.count[i] {
            0 => DVec3::ZERO,
            n => self.sum[i] / n as f64,
        };
        own + self.splat[i] * self.splat_scale()
    }

    /// Estimated variance of the mean of pixel `i`'s own samples (sample variance / n);
    /// splats are not included (their variance is not per pixel).
    pub fn var_of_mean(&self, i: usize) -> DVec3 {
        let n = self.count[i] as f64;
        if n < 2.0 {
            return DVec3::splat(f64::INFINITY);
        }
        let m = self.sum[i] / n;
        ((self.sum2[i] / n - m * m).max(DVec3::ZERO)) * (n / (n - 1.0)) / n
    }

    /// The image: per-pixel means, RGB interleaved, f32.
    pub fn rgb(&self) -> Vec<f32> {
        (0..self.len())
            .flat_map(|i| self.mean(i).as_vec3().to_array())
            .collect()
    }

    /// (fewest, most, total) samples over all pixels.
    pub fn sample_counts(&self) -> (u32, u32, u64) {
        let min = self.count.iter().copied().min().unwrap_or(0);
        let max = self.count.iter().copied().max().unwrap_or(0);
        (min, max, self.count.iter().map(|&c| c as u64).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accumulation_does_not_drift() {
        // 10^5 samples of a constant that is not a short binary fraction.
        let mut f = Film::new(1, 1);
        let v = Vec3::new(0.1, 1.0 / 3.0, 12.345);
        for _ in 0..100_000 {
            f.add(0, v);
        }
        let m = f.mean(0);
        for (a, b) in m.to_array().iter().zip(v.as_dvec3().to_array()) {
            assert!(((a - b) / b).abs() < 1e-12, "{a} vs {b}");
        }
        // The variance of a constant is zero up to the rounding of sum2/n - mean².
        assert!(f.var_of_mean(0).max_element() < 1e-12 * m.max_element().powi(2));
    }

    #[test]
    fn invalid_samples_are_counted_not_added() {
        let mut f = Film::new(2, 1);
        f.add(0, Vec3::new(f32::NAN, 0.0, 0.0));
        f.add(0, Vec3::splat(f32::INFINITY));
        f.add(0, Vec3::ONE);
        assert_eq!(f.invalid, 2);
        assert_eq!(f.count(0), 1);
        assert_eq!(f.mean(0), DVec3::ONE);
        assert_eq!(f.sample_counts(), (0, 1, 1));
    }

    /// Splats added by bands in parallel sum, bit for bit, to the same pixels as added one
    /// at a time in tile order, on any number of threads; non-finite ones are counted.
    #[test]
    fn banded_splats_add_in_the_order_they_were_made() {
        use crate::integrator::{Splat, Tile};
        use crate::rng::Rng;
        // 37 × 11 pixels: bands of 51 pixels, the last one shorter.
        let (w, h) = (37u32, 11u32);
        let mut rng = Rng::seeded(5);
        let mut tiles: Vec<TileSamples> = (0..6)
            .map(|k| {
                let mut t = TileSamples::default();
                t.reset(
                    Tile {
                        x0: 0,
                        y0: 0,
                        w: 1,
                        h: 1,
                    },
                    0,
                    1,
                );
                t.light_paths = 10 + k;
                // Clustered pixels (many splats per pixel) and values of very different
                // sizes, so the order of additions shows in the sums.
                for _ in 0..3000 {
                    let pixel = if rng.f32() < 0.5 {
                        rng.below(7) as u32 * 50
                    } else {
                        rng.below((w * h) as usize) as u32
                    };
                    let x = rng.f32();
                    let value = if x < 0.01 {
                        Vec3::new(f32::NAN, 1.0, 1.0)
                    } else {
                        Vec3::new(x, x * x, 1.0 / (x + 1e-3)) * [1e-18, 1.0, 1e18][rng.below(3)]
                    };
                    t.splats.push(Splat { pixel, value });
                }
                t
            })
            .collect();
        let mut want = vec![DVec3::ZERO; (w * h) as usize];
        let mut invalid = 0;
        for t in &tiles {
            for s in &t.splats {
                if s.value.is_finite() {
                    want[s.pixel as usize] += s.value.as_dvec3();
                } else {
                    invalid += 1;
                }
            }
        }
        assert!(invalid > 100);
        let mut film = Film::new(w, h);
        let band = film.splat_band_pixels();
        assert_eq!(band, 51);
        for t in &mut tiles {
            t.group_splats(band);
            assert!(
                t.splats
                    .windows(2)
                    .all(|p| p[0].pixel / band <= p[1].pixel / band)
            );
        }
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let mut f = Film::new(w, h);
            let refs: Vec<&TileSamples> = tiles.iter().collect();
            pool.install(|| f.add_splats(&refs));
            assert_eq!(f.invalid, invalid, "{threads} threads");
            assert_eq!(f.light_paths, 10 + 11 + 12 + 13 + 14 + 15);
            for (i, (a, b)) in f.splat.iter().zip(&want).enumerate() {
                assert_eq!(
                    a.to_array().map(f64::to_bits),
                    b.to_array().map(f64::to_bits),
                    "pixel {i}"
                );
            }
            film = f;
        }
        assert!(film.splat.iter().filter(|v| **v != DVec3::ZERO).count() > 300);
    }
}
