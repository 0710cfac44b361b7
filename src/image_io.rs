//! Images in and out: PNG (tone-mapped: exposure, clamp, sRGB, 8 bit) and OpenEXR (linear
//! f32), both through the `image` crate. Files are written to a temporary file in the
//! target directory and renamed into place, so a failed or interrupted run never leaves a
//! truncated image.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use image::{ImageBuffer, ImageFormat, Rgb, RgbImage};

/// sRGB transfer function (linear → encoded), on [0, 1].
#[inline]
pub fn srgb_encode(c: f32) -> f32 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB decoding (encoded → linear).
#[inline]
pub fn srgb_decode(c: f32) -> f32 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The image format implied by a file name.
pub fn format_of(path: &Path) -> Result<ImageFormat> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Ok(ImageFormat::Png),
        Some("exr") => Ok(ImageFormat::OpenExr),
        _ => bail!(
            "{}: unsupported image type (use .png or .exr)",
            path.display()
        ),
    }
}

/// Tone-maps linear RGB (interleaved f32): exposure, clamp to [0, 1], sRGB, 8 bit; NaN and
/// inf become black.
pub fn tonemap(rgb: &[f32], width: u32, height: u32, exposure: f32) -> Result<RgbImage> {
    let scale = exposure.exp2();
    let bytes: Vec<u8> = rgb
        .iter()
        .map(|&c| {
            let v = if c.is_finite() { c * scale } else { 0.0 };
            (srgb_encode(v.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8
        })
        .collect();
    RgbImage::from_raw(width, height, bytes).ok_or_else(|| anyhow!("bad image size"))
}

/// Encodes an 8-bit image as PNG.
pub fn png_bytes(img: &RgbImage) -> Result<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// Encodes linear RGB (interleaved f32) as a tone-mapped 8-bit sRGB PNG.
pub fn encode_png(rgb: &[f32], width: u32, height: u32, exposure: f32) -> Result<Vec<u8>> {
    png_bytes(&tonemap(rgb, width, height, exposure)?)
}

/// Encodes linear RGB (interleaved f32) as OpenEXR (from the caller's buffer, no copy).
pub fn encode_exr(rgb: &[f32], width: u32, height: u32) -> Result<Vec<u8>> {
    let img = ImageBuffer::<Rgb<f32>, &[f32]>::from_raw(width, height, rgb)
        .ok_or_else(|| anyhow!("bad image size"))?;
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::OpenExr)?;
    Ok(out.into_inner())
}

/// Encodes an image for `path` by its extension.
pub fn encode_for(
    path: &Path,
    rgb: &[f32],
    width: u32,
    height: u32,
    exposure: f32,
) -> Result<Vec<u8>> {
    match format_of(path)? {
        ImageFormat::Png => encode_png(rgb, width, height, exposure),
        _ => encode_exr(rgb, width, height),
    }
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    dir.join(format!(".{name}.tmp-{}", std::process::id()))
}

/// Checks, before any work, that `path` can be written: its directory exists and accepts a
/// new file (a probe file is created and removed at once), and it is not a directory.
pub fn check_writable(path: &Path) -> Result<()> {
    if path.is_dir() {
        bail!("{}: is a directory", path.display());
    }
    let tmp = temp_path(path);
    std::fs::File::create(&tmp)
        .with_context(|| format!("{}: cannot write here", path.display()))?;
    std::fs::remove_file(&tmp).ok();
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    let result = (|| -> Result<()> {
        std::fs::write(&tmp, bytes)?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    if result.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    result.with_context(|| format!("{}: cannot write", path.display()))
}

/// Reads an image as linear RGB f32: EXR as stored, PNG (and other 8/16-bit formats)
/// decoded from sRGB, a partial film (`render --partial`, `merge --partial`) as its mean.
pub fn read_linear(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    if let Ok(head) = read_prefix(path, crate::partial::MAGIC.len())
        && crate::partial::Partial::is_partial(&head)
    {
        let p = crate::partial::Partial::read(path)?;
        return Ok((p.film.width, p.film.height, p.film.rgb()));
    }
    let img =
        image::open(path).with_context(|| format!("{}: cannot read image", path.display()))?;
    let (w, h) = (img.width(), img.height());
    let linear = matches!(format_of(path), Ok(ImageFormat::OpenExr));
    let rgb = img.to_rgb32f().into_raw();
    let rgb = if linear {
        rgb
    } else {
        rgb.into_iter().map(srgb_decode).collect()
    };
    Ok((w, h, rgb))
}

/// The first `n` bytes of a file (fewer if it is shorter).
fn read_prefix(path: &Path, n: usize) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut head = Vec::with_capacity(n);
    std::fs::File::open(path)?
        .take(n as u64)
        .read_to_end(&mut head)?;
    Ok(head)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips() {
        for i in 0..=100 {
            let c = i as f32 / 100.0;
            assert!((srgb_decode(srgb_encode(c)) - c).abs() < 1e-5);
        }
    }

    #[test]
    fn exr_and_png_round_trip() {
        let dir = std::env::temp_dir().join(format!("neumann-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rgb = vec![0.0, 0.5, 1.0, 2.0, 0.25, 0.125];
        let exr = dir.join("a.exr");
        write_atomic(&exr, &encode_exr(&rgb, 2, 1).unwrap()).unwrap();
        let (w, h, back) = read_linear(&exr).unwrap();
        assert_eq!((w, h), (2, 1));
        assert_eq!(back, rgb);
        let png = dir.join("a.png");
        write_atomic(&png, &encode_png(&rgb, 2, 1, 0.0).unwrap()).unwrap();
        let (_, _, back) = read_linear(&png).unwrap();
        for (a, b) in back.iter().zip(&rgb) {
            assert!((a - b.min(1.0)).abs() < 0.01, "{a} {b}");
        }
        assert!(
            std::fs::read_dir(&dir).unwrap().all(|e| !e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains(".tmp-"))
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
