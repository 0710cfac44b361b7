//! Charts (plotters): log–log error curves, the intersection benchmark, error heat maps.
//! Every chart is drawn to memory, as SVG and as PNG, and written through a temporary file.
//! Text uses DejaVu Sans, embedded (its licence is `src/assets/DejaVuSans-LICENSE.txt`), so
//! charts look the same on machines without fonts.

use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::image_io::{png_bytes, write_atomic};

static FONT: Once = Once::new();

fn font() {
    FONT.call_once(|| {
        // Failure would only mean missing text; the bytes are a valid TTF.
        let _ = register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        );
    });
}

/// A named line of (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Dashed (e.g. a second backend of the same method).
    pub dashed: bool,
    /// Index into the palette, so that related series share a colour.
    pub colour: usize,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A log–log line chart.
pub struct LogLog<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
    /// A reference slope drawn as a thin grey line through (x, y): e.g. (-1, x0, y0) for 1/t.
    pub guide: Option<(f64, f64, f64, &'a str)>,
}

fn range(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite() && *x > 0.0) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    (lo <= hi).then_some((lo, hi))
}

fn draw_loglog<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &LogLog) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let pts = || c.series.iter().flat_map(|s| s.points.iter().copied());
    let (x0, x1) = range(pts().map(|p| p.0)).ok_or_else(|| anyhow!("no points to plot"))?;
    let (y0, y1) = range(pts().map(|p| p.1)).ok_or_else(|| anyhow!("no points to plot"))?;
    let (x0, x1) = (x0 / 1.3, x1 * 1.3);
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    // A long title (a build's full instruction-set name) takes a smaller font, to fit.
    let width = root.dim_in_pixel().0 as f64;
    let size = 22.0f64.min(1.8 * width / c.title.chars().count().max(1) as f64);
    let mut chart = ChartBuilder::on(&root)
        .caption(c.title, ("sans-serif", size))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc(c.x_label)
        .y_desc(c.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .x_label_formatter(&|v| tick_label(*v))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    if let Some((slope, gx, gy, name)) = c.guide {
        let line: Vec<(f64, f64)> = [x0, x1]
            .iter()
            .map(|&x| (x, gy * (x / gx).powf(slope)))
            .collect();
        chart
            .draw_series(LineSeries::new(
                line,
                RGBColor(150, 150, 150).stroke_width(1),
            ))
            .map_err(|e| anyhow!("{e}"))?
            .label(name)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(150, 150, 150)));
    }
    for s in c.series {
        let colour = PALETTE[s.colour % PALETTE.len()];
        let style = colour.stroke_width(if s.dashed { 2 } else { 3 });
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
            .collect();
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
                .map_err(|e| anyhow!("{e}"))?
                .label(&s.name)
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (7, 0)], colour.stroke_width(2))
                        + PathElement::new(vec![(12, 0), (20, 0)], colour.stroke_width(2))
                });
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(|e| anyhow!("{e}"))?
                .label(&s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                });
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
            .map_err(|e| anyhow!("{e}"))?;
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// A log axis's tick as a decimal with as many places as its first digit needs (0.001,
/// not 0.00; 100, not 100.0).
fn tick_label(v: f64) -> String {
    let decimals = (-v.log10() - 1e-9).ceil().max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// Writes a log–log chart as SVG and PNG (800 × 540).
pub fn loglog(svg: &Path, png: &Path, c: &LogLog) -> Result<()> {
    font();
    let size = (800, 540);
    let mut text = String::new();
    draw_loglog(
        SVGBackend::with_string(&mut text, size).into_drawing_area(),
        c,
    )?;
    write_atomic(svg, text.as_bytes())?;
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    draw_loglog(
        BitMapBackend::with_buffer(&mut buf, size).into_drawing_area(),
        c,
    )?;
    write_png(png, buf, size)
}

fn write_png(path: &Path, rgb: Vec<u8>, (w, h): (u32, u32)) -> Result<()> {
    let img = image::RgbImage::from_raw(w, h, rgb).ok_or_else(|| anyhow!("bad buffer"))?;
    write_atomic(path, &png_bytes(&img)?)
}

/// A false-colour map of per-pixel values (e.g. |a − b|) with a colour bar, as PNG.
pub fn heatmap(path: &Path, values: &[f32], w: u32, h: u32, title: &str) -> Result<()> {
    font();
    let bar = 110u32;
    let scale = (640.0 / w.max(h) as f64).clamp(1.0, 8.0);
    let (iw, ih) = ((w as f64 * scale) as u32, (h as f64 * scale) as u32);
    let size = (iw + bar + 20, ih + 60);
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let max = values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0f32, f32::max)
            .max(1e-12);
        let colour = |v: f32| {
            if !v.is_finite() {
                return RGBColor(255, 0, 255);
            }
            let t = (v / max).clamp(0.0, 1.0) as f64;
            let c = ViridisRGB::get_color(t);
            RGBColor(c.0, c.1, c.2)
        };
        root.draw(&Text::new(title, (10, 8), ("sans-serif", 18)))
            .map_err(|e| anyhow!("{e}"))?;
        let img = root.margin(36, 24, 10, bar as i32 + 10);
        for y in 0..h {
            for x in 0..w {
                let v = values[(y * w + x) as usize];
                let (x0, y0) = ((x as f64 * scale) as i32, (y as f64 * scale) as i32);
                let (x1, y1) = (
                    ((x + 1) as f64 * scale) as i32,
                    ((y + 1) as f64 * scale) as i32,
                );
                img.draw(&Rectangle::new([(x0, y0), (x1, y1)], colour(v).filled()))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
        // Colour bar with labels: 0 at the bottom, max at the top.
        let bx = iw as i32 + 24;
        let steps = 100;
        for k in 0..steps {
            let t = 1.0 - k as f32 / steps as f32;
            let y0 = 36 + (k * ih / steps) as i32;
            let y1 = 36 + ((k + 1) * ih / steps) as i32;
            root.draw(&Rectangle::new(
                [(bx, y0), (bx + 20, y1)],
                colour(t * max).filled(),
            ))
            .map_err(|e| anyhow!("{e}"))?;
        }
        for k in 0..=4 {
            let t = k as f32 / 4.0;
            let y = 36 + ((1.0 - t) * ih as f32) as i32;
            root.draw(&Text::new(
                format!("{:.2e}", t * max),
                (bx + 26, y - 7),
                ("sans-serif", 13),
            ))
            .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    write_png(path, buf, size)
}

#[cfg(test)]
mod tests {
    use super::tick_label;

    #[test]
    fn tick_labels_keep_the_first_digit() {
        for (v, want) in [
            (0.001, "0.001"),
            (0.002, "0.002"),
            (0.01, "0.01"),
            (0.1, "0.1"),
            (0.5, "0.5"),
            (1.0, "1"),
            (20.0, "20"),
            (1000.0, "1000"),
        ] {
            assert_eq!(tick_label(v), want);
        }
        // A power of ten that rounding left just below or above itself.
        assert_eq!(tick_label(0.001 * (1.0 - 1e-15)), "0.001");
        assert_eq!(tick_label(0.001 * (1.0 + 1e-15)), "0.001");
    }
}
