//! Image error metrics against a reference.

/// Differences between an image `a` and a reference `b` (linear RGB, same size).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// sqrt(mean((a − b)²)) over every channel of every pixel where both are finite.
    pub rmse: f64,
    /// mean((a − b)² / (b² + ε)) over the same values: the relative MSE.
    pub relmse: f64,
    /// mean(|a − b|).
    pub mae: f64,
    /// max |a − b|.
    pub max_abs: f64,
    /// Means of each image over its finite values.
    pub mean_a: f64,
    pub mean_b: f64,
    /// Pixels with a NaN (resp. infinite) channel in each image.
    pub nan_a: u64,
    pub nan_b: u64,
    pub inf_a: u64,
    pub inf_b: u64,
    pub width: u32,
    pub height: u32,
}

/// The ε of the relative MSE unless another is given.
pub const RELMSE_EPSILON: f64 = 1e-2;

/// Compares `a` with the reference `b`, both RGB interleaved, `width × height`.
///
/// # Panics
/// If the buffers do not hold `width × height` RGB pixels.
pub fn compare(a: &[f32], b: &[f32], width: u32, height: u32, eps: f64) -> Metrics {
    let n = width as usize * height as usize;
    assert_eq!(a.len(), 3 * n, "image a has the wrong size");
    assert_eq!(b.len(), 3 * n, "image b has the wrong size");
    let count = |img: &[f32], f: fn(f32) -> bool| {
        img.chunks(3).filter(|p| p.iter().any(|&v| f(v))).count() as u64
    };
    let (mut se, mut rel, mut ae, mut max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut sa, mut sb, mut na, mut nb, mut k) = (0.0f64, 0.0f64, 0u64, 0u64, 0u64);
    for (&x, &y) in a.iter().zip(b) {
        if x.is_finite() {
            sa += x as f64;
            na += 1;
        }
        if y.is_finite() {
            sb += y as f64;
            nb += 1;
        }
        if x.is_finite() && y.is_finite() {
            let (x, y) = (x as f64, y as f64);
            let d = x - y;
            se += d * d;
            rel += d * d / (y * y + eps);
            ae += d.abs();
            max = max.max(d.abs());
            k += 1;
        }
    }
    let kf = k.max(1) as f64;
    Metrics {
        rmse: (se / kf).sqrt(),
        relmse: rel / kf,
        mae: ae / kf,
        max_abs: max,
        mean_a: sa / na.max(1) as f64,
        mean_b: sb / nb.max(1) as f64,
        nan_a: count(a, f32::is_nan),
        nan_b: count(b, f32::is_nan),
        inf_a: count(a, f32::is_infinite),
        inf_b: count(b, f32::is_infinite),
        width,
        height,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_image_against_itself_is_exactly_zero() {
        let a: Vec<f32> = (0..48)
            .map(|i| (i as f32 * 0.37).sin().abs() * 5.0)
            .collect();
        let m = compare(&a, &a, 4, 4, RELMSE_EPSILON);
        assert_eq!((m.rmse, m.relmse, m.mae, m.max_abs), (0.0, 0.0, 0.0, 0.0));
        assert_eq!(m.mean_a, m.mean_b);
    }

    #[test]
    fn constant_offset() {
        let b = vec![1.0f32; 3 * 6];
        let a = vec![1.5f32; 3 * 6];
        let m = compare(&a, &b, 3, 2, 1e-2);
        assert!((m.rmse - 0.5).abs() < 1e-12 && (m.mae - 0.5).abs() < 1e-12);
        assert!((m.relmse - 0.25 / 1.01).abs() < 1e-12);
        assert!((m.mean_a - 1.5).abs() < 1e-12 && (m.mean_b - 1.0).abs() < 1e-12);
        assert_eq!(m.max_abs, 0.5);
    }

    #[test]
    fn single_hot_pixel() {
        let b = vec![0.0f32; 3 * 100];
        let mut a = b.clone();
        a[3 * 42 + 1] = 10.0;
        let m = compare(&a, &b, 10, 10, 1e-2);
        assert_eq!(m.max_abs, 10.0);
        assert!((m.rmse - (100.0f64 / 300.0).sqrt()).abs() < 1e-12);
        assert!((m.relmse - 100.0 / 1e-2 / 300.0).abs() < 1e-6);
        assert!((m.mae - 10.0 / 300.0).abs() < 1e-12);
    }

    #[test]
    fn nan_and_inf_pixels_are_counted_and_left_out() {
        let b = vec![1.0f32; 3 * 4];
        let mut a = b.clone();
        a[0] = f32::NAN;
        a[4] = f32::NAN; // same pixel 1 twice? no: pixel 1
        a[9] = f32::INFINITY;
        let m = compare(&a, &b, 2, 2, 1e-2);
        assert_eq!((m.nan_a, m.inf_a, m.nan_b, m.inf_b), (2, 1, 0, 0));
        assert_eq!(m.rmse, 0.0, "the finite values agree");
    }
}
