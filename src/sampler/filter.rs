//! Pixel filters, by filter importance sampling (as pbrt-v4): a camera sample's offset from
//! its pixel's centre is drawn with the filter as its density, and every sample weighs 1,
//! so a pixel's mean converges to the filter-weighted image around its centre. Light
//! tracing's splats land on every pixel whose filter covers them, weighted by the filter's
//! value there, so every method converges to the same image.
//!
//! Every filter is separable, `f(x, y) = g(x) g(y)` with `g` a density on `[-r, r]`:
//! `box` (uniform; radius ½ is the pixel itself), `tent` (`(r - |x|)/r²`) and `gaussian`
//! (a normal density of standard deviation `r/3`, truncated to `[-r, r]`).

use std::sync::OnceLock;

/// The shape of a filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum FilterKind {
    /// Uniform over a square of side 2·radius (radius ½: the pixel itself).
    #[default]
    Box,
    /// Falls linearly to zero at the radius.
    Tent,
    /// A normal density of standard deviation radius/3, truncated at the radius.
    Gaussian,
}

impl FilterKind {
    pub const ALL: [FilterKind; 3] = [FilterKind::Box, FilterKind::Tent, FilterKind::Gaussian];

    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Box => "box",
            FilterKind::Tent => "tent",
            FilterKind::Gaussian => "gaussian",
        }
    }

    pub fn parse(s: &str) -> Option<FilterKind> {
        FilterKind::ALL.into_iter().find(|k| k.name() == s)
    }

    /// The radius a filter of this shape has when none is given, in pixels.
    pub fn default_radius(self) -> f32 {
        match self {
            FilterKind::Box => 0.5,
            FilterKind::Tent => 1.0,
            FilterKind::Gaussian => 1.5,
        }
    }
}

/// A pixel filter: its shape and radius in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filter {
    pub kind: FilterKind,
    pub radius: f32,
}

impl Default for Filter {
    /// The box of one pixel.
    fn default() -> Self {
        Filter::new(FilterKind::Box, None)
    }
}

impl Filter {
    /// A filter of shape `kind`, of radius `radius` or the shape's default.
    pub fn new(kind: FilterKind, radius: Option<f32>) -> Filter {
        Filter {
            kind,
            radius: radius.unwrap_or(kind.default_radius()),
        }
    }

    /// The pixel's own box: a sample lands in the pixel it belongs to, weight 1.
    pub fn is_pixel_box(&self) -> bool {
        self.kind == FilterKind::Box && self.radius == 0.5
    }

    /// How far beyond the image's edge a point can still reach a pixel, in pixels.
    pub fn margin(&self) -> f64 {
        (self.radius as f64 - 0.5).max(0.0)
    }

    /// The offset from a pixel's centre along one axis for a uniform `u` in [0, 1):
    /// distributed with density `g`. The box's is `r (2u - 1)`, so that with radius ½
    /// `centre + offset` is, bit for bit, `corner + u`.
    #[inline]
    pub fn offset(&self, u: f32) -> f32 {
        let r = self.radius;
        match self.kind {
            FilterKind::Box => r * (2.0 * u - 1.0),
            FilterKind::Tent => {
                let u = u as f64;
                let t = if u < 0.5 {
                    (2.0 * u).sqrt() - 1.0
                } else {
                    1.0 - (2.0 - 2.0 * u).sqrt()
                };
                (r as f64 * t) as f32
            }
            FilterKind::Gaussian => (r as f64 * gaussian().inverse(u as f64)) as f32,
        }
    }

    /// The filter's density `g` along one axis at offset `x` from a pixel's centre: zero
    /// outside `[-r, r)`.
    #[inline]
    pub fn g(&self, x: f64) -> f64 {
        let r = self.radius as f64;
        if !(x >= -r && x < r) {
            return 0.0;
        }
        match self.kind {
            FilterKind::Box => 0.5 / r,
            FilterKind::Tent => (r - x.abs()) / (r * r),
            FilterKind::Gaussian => gaussian().density(x / r) / r,
        }
    }

    /// The pixels whose filter covers the image point `(ix + fx, iy + fy)` (`ix, iy` its
    /// pixel, possibly just off the image, `fx, fy` in [0, 1]) within a `width × height`
    /// image, with the filter's weight for each, in row-major order.
    pub fn footprint(
        &self,
        (ix, iy): (i32, i32),
        (fx, fy): (f32, f32),
        (width, height): (u32, u32),
        mut each: impl FnMut(u32, f32),
    ) {
        let reach = self.radius.ceil() as i32 + 1;
        let axis = |i: i32, f: f32, n: u32| {
            let lo = (i - reach).max(0);
            let hi = (i + reach).min(n as i32 - 1);
            (lo..=hi).map(move |j| (j, self.g(i as f64 + f as f64 - (j as f64 + 0.5))))
        };
        for (y, wy) in axis(iy, fy, height) {
            if wy == 0.0 {
                continue;
            }
            for (x, wx) in axis(ix, fx, width) {
                if wx != 0.0 {
                    each(y as u32 * width + x as u32, (wx * wy) as f32);
                }
            }
        }
    }
}

/// The Gaussian filter's shape: a normal density of standard deviation ⅓, truncated to
/// [-1, 1] (scaled by the radius), with its inverse distribution function tabulated at
/// `N + 1` points, with slopes, for cubic Hermite interpolation.
struct Gaussian {
    norm: f64,
    x: Vec<f64>,
    slope: Vec<f64>,
}

const SIGMA: f64 = 1.0 / 3.0;
const N: usize = 4096;

fn gaussian() -> &'static Gaussian {
    static G: OnceLock<Gaussian> = OnceLock::new();
    G.get_or_init(Gaussian::new)
}

/// erf(x), from its everywhere-convergent series of positive terms,
/// `2/√π · e^(-x²) · Σ 2ⁿ x^(2n+1) / (1·3·…·(2n+1))` (no cancellation; |x| ≤ 3 here).
fn erf(x: f64) -> f64 {
    let (mut term, mut sum, mut n) = (x, x, 0.0);
    while term.abs() > 1e-17 * sum.abs() {
        n += 1.0;
        term *= 2.0 * x * x / (2.0 * n + 1.0);
        sum += term;
    }
    2.0 / std::f64::consts::PI.sqrt() * (-x * x).exp() * sum
}

impl Gaussian {
    fn new() -> Gaussian {
        let s = SIGMA * std::f64::consts::SQRT_2;
        let e1 = erf(1.0 / s);
        let norm = 1.0 / (SIGMA * (2.0 * std::f64::consts::PI).sqrt() * e1);
        let cdf = |x: f64| 0.5 * (erf(x / s) / e1 + 1.0);
        let mut g = Gaussian {
            norm,
            x: Vec::with_capacity(N + 1),
            slope: Vec::with_capacity(N + 1),
        };
        for i in 0..=N {
            let u = i as f64 / N as f64;
            // Bisection to full precision: the table is made once.
            let (mut lo, mut hi) = (-1.0f64, 1.0f64);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if cdf(mid) < u { lo = mid } else { hi = mid }
            }
            let x = 0.5 * (lo + hi);
            g.x.push(x);
            g.slope.push(1.0 / g.density(x));
        }
        g
    }

    /// The density on [-1, 1].
    fn density(&self, x: f64) -> f64 {
        if x.abs() > 1.0 {
            return 0.0;
        }
        self.norm * (-x * x / (2.0 * SIGMA * SIGMA)).exp()
    }

    /// The inverse distribution function at `u` in [0, 1].
    fn inverse(&self, u: f64) -> f64 {
        let t = u * N as f64;
        let i = (t as usize).min(N - 1);
        let t = t - i as f64;
        let h = 1.0 / N as f64;
        let (p0, p1) = (self.x[i], self.x[i + 1]);
        let (m0, m1) = (self.slope[i] * h, self.slope[i + 1] * h);
        let (t2, t3) = (t * t, t * t * t);
        let x = (2.0 * t3 - 3.0 * t2 + 1.0) * p0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * p1
            + (t3 - t2) * m1;
        x.clamp(-1.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_known_values() {
        for (x, want) in [
            (0.0, 0.0),
            (0.5, 0.520_499_877_813_046_5),
            (1.0, 0.842_700_792_949_714_9),
            (2.0, 0.995_322_265_018_952_7),
            (3.0, 0.999_977_909_503_001_4),
        ] {
            assert!((erf(x) - want).abs() < 1e-15, "erf({x}) = {}", erf(x));
        }
    }

    /// The tabulated inverse lands where the distribution function says, between the
    /// table's points too: the offsets' distribution is the filter's to 1e-7.
    #[test]
    fn gaussian_inverse_inverts_the_distribution() {
        let g = gaussian();
        let s = SIGMA * std::f64::consts::SQRT_2;
        let cdf = |x: f64| 0.5 * (erf(x / s) / erf(1.0 / s) + 1.0);
        for k in 0..=10_000 {
            let u = k as f64 / 10_000.0;
            let x = g.inverse(u);
            assert!((cdf(x) - u).abs() < 1e-7, "u {u}: x {x}, cdf {}", cdf(x));
        }
    }
}
