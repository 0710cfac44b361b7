//! The film: box-filtered pixels accumulated in f64 (sum, sum of squares and count per
//! pixel), so that 10^5 samples of a pixel add up without drift and the standard error of
//! every pixel is known; plus a splat buffer for light tracing (contributions that land on
//! any pixel, normalised by the number of light subpaths per pixel), and optionally one
//! image per BDPT strategy.

use glam::{DVec3, Vec3};

use crate::integrator::{Splat, TileSamples, strategy_count, strategy_of};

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
    pub(crate) sum: Vec<DVec3>,
    pub(crate) sum2: Vec<DVec3>,
    pub(crate) count: Vec<u32>,
    /// Samples discarded because they were NaN or infinite.
    pub invalid: u64,
    pub(crate) splat: Vec<DVec3>,
    /// Light subpaths traced (for a bidirectional method: one per pixel sample).
    pub light_paths: u64,
    pub strategies: Option<StrategyFilms>,
}

/// Adds sample `v` to pixel `i` of a film's sums (in f64) and count: `false`, and nothing
/// added, for a NaN/inf sample. The one place samples are accumulated ([`Film::add`],
/// [`FilmBand::add`]).
#[inline(always)]
fn accumulate(sum: &mut [DVec3], sum2: &mut [DVec3], count: &mut [u32], i: usize, v: Vec3) -> bool {
    if !v.is_finite() {
        return false;
    }
    let v = v.as_dvec3();
    sum[i] += v;
    sum2[i] += v * v;
    count[i] += 1;
    true
}

/// A band of whole rows of a [`Film`] (pixels `lo ..`, row-major), from [`Film::bands`].
pub struct FilmBand<'a> {
    lo: usize,
    width: usize,
    sum: &'a mut [DVec3],
    sum2: &'a mut [DVec3],
    count: &'a mut [u32],
    splat: &'a mut [DVec3],
    /// The strategy images, in the film's only band when it keeps them.
    strategies: Option<&'a mut StrategyFilms>,
    /// NaN/inf samples and splats dropped here.
    pub invalid: u64,
}

impl FilmBand<'_> {
    /// Adds tile `t`'s samples if the tile lies in this band, and `splats` (those of `t`
    /// that land in this band, in the order they were made); with strategy images, also
    /// the tile's records.
    pub fn add(&mut self, t: &TileSamples, splats: &[Splat]) {
        let w = self.width;
        let first = t.tile.y0 as usize * w;
        if first >= self.lo && first < self.lo + self.count.len() {
            let mut k = 0;
            for py in 0..t.tile.h as usize {
                for px in 0..t.tile.w as usize {
                    let i = first + py * w + t.tile.x0 as usize + px - self.lo;
                    for _ in 0..t.n {
                        if !accumulate(self.sum, self.sum2, self.count, i, t.values[k]) {
                            self.invalid += 1;
                        }
                        k += 1;
                    }
                }
            }
        }
        for s in splats {
            if s.value.is_finite() {
                self.splat[s.pixel as usize - self.lo] += s.value.as_dvec3();
            } else {
                self.invalid += 1;
            }
        }
        if let Some(st) = &mut self.strategies {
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

    /// Adds everything tile `t` made: its samples to its own pixels, its splats to theirs
    /// in the order they were made, its light subpath count and its strategy records;
    /// NaN/inf samples and splats are counted and dropped. The reference for the tests: a
    /// render adds a pass's tiles in tile order, band by band in parallel ([`Film::bands`]),
    /// which must sum every pixel as this does.
    #[cfg(test)]
    pub fn add_tile(&mut self, t: &TileSamples) {
        let len = self.len();
        let mut all = self.bands(len);
        all[0].add(t, &t.splats);
        let invalid = all[0].invalid;
        drop(all);
        self.invalid += invalid;
        self.light_paths += t.light_paths;
    }

    /// The film cut into bands of `pixels` pixels each (whole rows, in order; the last band
    /// may be shorter), which tiles can be added to independently: each band takes every
    /// tile's samples and splats that land in it ([`FilmBand::add`]). With strategy images
    /// there is one band, as their records land anywhere. Dropped samples are counted in
    /// each band's `invalid`, for the caller to add to the film's; so is the light subpath
    /// count.
    pub fn bands(&mut self, pixels: usize) -> Vec<FilmBand<'_>> {
        let width = self.width as usize;
        let n = self.count.len();
        let pixels = if self.strategies.is_some() {
            n.max(1)
        } else {
            pixels.max(1)
        };
        let mut strategies = self.strategies.as_mut();
        self.sum
            .chunks_mut(pixels)
            .zip(self.sum2.chunks_mut(pixels))
            .zip(self.count.chunks_mut(pixels))
            .zip(self.splat.chunks_mut(pixels))
            .enumerate()
            .map(|(b, (((sum, sum2), count), splat))| FilmBand {
                lo: b * pixels,
                width,
                sum,
                sum2,
                count,
                splat,
                strategies: strategies.take(),
                invalid: 0,
            })
            .collect()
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
        if !accumulate(&mut self.sum, &mut self.sum2, &mut self.count, i, v) {
            self.invalid += 1;
        }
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

    /// The bits of every sum and count, for tests that two films were added up alike.
    #[cfg(test)]
    pub(crate) fn bits(&self) -> Vec<u64> {
        let v3 = |v: &DVec3| v.to_array().map(f64::to_bits);
        let mut b: Vec<u64> = self
            .sum
            .iter()
            .chain(&self.sum2)
            .chain(&self.splat)
            .flat_map(v3)
            .collect();
        b.extend(self.count.iter().map(|&c| c as u64));
        b.extend([self.invalid, self.light_paths]);
        b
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
}
