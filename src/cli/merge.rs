//! `neumann merge`: partial films (shards of one render) into its images.

use std::path::PathBuf;

use anyhow::{Result, bail};

use crate::image_io;
use crate::partial::Partial;
use crate::scene::limits;
use crate::tools::merge::{self, ranges};

pub(super) const ABOUT: &str = "Add partial films (written by `render --partial`, each a range \
of the sample indices of one render) in sample order and write the images, and optionally a \
partial film of their union so that merges can be staged. Refuses, naming the files: films of \
different scenes or settings, overlapping ranges, a gap between ranges (unless --allow-gaps, \
which reports the missing ranges and writes what there is), a truncated or corrupted file, \
another format version. Images need every sample of the render unless --allow-gaps.";

#[derive(clap::Args, Debug)]
pub(super) struct MergeArgs {
    /// The partial films.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// Output PNG (tone-mapped, sRGB).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Output EXR (linear radiance, f32).
    #[arg(long)]
    hdr: Option<PathBuf>,
    /// Also write the merged partial film here (for a later merge).
    #[arg(long)]
    partial: Option<PathBuf>,
    /// Merge films whose ranges leave gaps, reporting the missing samples.
    #[arg(long)]
    allow_gaps: bool,
    /// PNG exposure in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
}

pub(super) fn run(a: MergeArgs) -> Result<i32> {
    if a.output.is_none() && a.hdr.is_none() && a.partial.is_none() {
        bail!("nothing to write: give -o, --hdr or --partial");
    }
    if a.exposure.is_nan() || a.exposure.abs() as f64 > limits::MAX_EXPOSURE {
        bail!(
            "--exposure must be in -{0}..={0} stops, got {1}",
            limits::MAX_EXPOSURE,
            a.exposure
        );
    }
    for (p, hdr) in a
        .output
        .iter()
        .map(|p| (p, false))
        .chain(a.hdr.iter().map(|p| (p, true)))
    {
        let want = if hdr {
            image::ImageFormat::OpenExr
        } else {
            image::ImageFormat::Png
        };
        if image_io::format_of(p)? != want {
            bail!(
                "{}: expects a .{} file",
                p.display(),
                if hdr { "exr" } else { "png" }
            );
        }
        image_io::check_writable(p)?;
    }
    if let Some(p) = &a.partial {
        image_io::check_writable(p)?;
    }
    let m = merge::merge(&a.parts, a.allow_gaps)?;
    let images = a.output.is_some() || a.hdr.is_some();
    if !m.missing.is_empty() {
        let what = format!(
            "the films lack samples {} of the render",
            ranges(&m.missing)
        );
        if images && !a.allow_gaps {
            bail!("{what}; the images need them all (--allow-gaps writes what there is)");
        }
        eprintln!("{what}");
    }
    if let Some(p) = &a.partial {
        let Some(header) = &m.header else {
            bail!("--partial: films with gaps between them have no single sample range");
        };
        image_io::write_atomic(p, &Partial::encode_parts(header, &m.film))?;
    }
    let rgb = m.film.rgb();
    for p in a.output.iter().chain(&a.hdr) {
        let bytes = image_io::encode_for(p, &rgb, m.film.width, m.film.height, a.exposure)?;
        image_io::write_atomic(p, &bytes)?;
    }
    let (_, _, samples) = m.film.sample_counts();
    eprintln!(
        "merged {} partial films: {}×{}, {:.1} spp",
        a.parts.len(),
        m.film.width,
        m.film.height,
        samples as f64 / m.film.len() as f64
    );
    Ok(0)
}
