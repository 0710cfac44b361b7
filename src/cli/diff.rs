//! `neumann diff`: error metrics between two images, and a heat map of the difference.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Result, bail};

use super::positive_finite;
use crate::image_io;
use crate::metrics::{self, Metrics};

#[derive(clap::Args, Debug)]
pub(super) struct DiffArgs {
    /// The image to judge.
    a: PathBuf,
    /// The reference.
    b: PathBuf,
    /// ε of the relative MSE, mean((a − b)² / (b² + ε)).
    #[arg(long, default_value_t = metrics::RELMSE_EPSILON)]
    epsilon: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Write a false-colour map of the per-pixel error |a − b| (mean over channels), with
    /// a colour bar, to this PNG.
    #[arg(long)]
    heatmap: Option<PathBuf>,
}

pub(super) fn run(a: DiffArgs) -> Result<i32> {
    if !positive_finite(a.epsilon) {
        bail!("--epsilon must be a positive number, got {}", a.epsilon);
    }
    let (wa, ha, ia) = image_io::read_linear(&a.a)?;
    let (wb, hb, ib) = image_io::read_linear(&a.b)?;
    if (wa, ha) != (wb, hb) {
        bail!(
            "{} is {wa}×{ha} but {} is {wb}×{hb}: sizes must match",
            a.a.display(),
            a.b.display()
        );
    }
    if let Some(p) = &a.heatmap {
        if image_io::format_of(p).ok() != Some(image::ImageFormat::Png) {
            bail!("{}: --heatmap writes a .png file", p.display());
        }
        image_io::check_writable(p)?;
    }
    let m = metrics::compare(&ia, &ib, wa, ha, a.epsilon);
    if let Some(p) = &a.heatmap {
        let err: Vec<f32> = ia
            .chunks(3)
            .zip(ib.chunks(3))
            .map(|(x, y)| (x.iter().zip(y).map(|(p, q)| (p - q).abs()).sum::<f32>()) / 3.0)
            .collect();
        let title = format!("|a − b|: {} vs {}", a.a.display(), a.b.display());
        crate::tools::plot::heatmap(p, &err, wa, ha, &title)?;
    }
    print(&a, &m, wa, ha)?;
    Ok(0)
}

fn print(a: &DiffArgs, m: &Metrics, w: u32, h: u32) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(out, "{}", serde_json::to_string(m)?)?;
        return Ok(());
    }
    writeln!(out, "{} vs {} ({w}×{h})", a.a.display(), a.b.display())?;
    writeln!(out, "rmse     {:.6e}", m.rmse)?;
    writeln!(out, "relmse   {:.6e}  (ε = {})", m.relmse, a.epsilon)?;
    writeln!(out, "mae      {:.6e}", m.mae)?;
    writeln!(out, "max_abs  {:.6e}", m.max_abs)?;
    writeln!(out, "mean     {:.6e} vs {:.6e}", m.mean_a, m.mean_b)?;
    writeln!(out, "nan      {} vs {} pixels", m.nan_a, m.nan_b)?;
    writeln!(out, "inf      {} vs {} pixels", m.inf_a, m.inf_b)?;
    Ok(())
}
