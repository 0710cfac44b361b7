//! `neumann curve`: error against time (or samples) for several methods and backends, against
//! a reference image: a CSV, log–log charts (SVG and PNG), and a table of time to a target
//! error and relative efficiency.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};

use crate::image_io::{self, encode_exr, write_atomic};
use crate::integrator::Method;
use crate::integrator::mis::MisMode;
use crate::integrator::pt::PtConfig;
use crate::metrics::{RELMSE_EPSILON, compare};
use crate::render::{Budget, Job, render, render_observed};
use crate::scene::Scene;
use crate::tools::plot::{self, LogLog, Series};
use crate::tracer::Backend;

/// What the x axis of the chart is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum XAxis {
    /// Render time in seconds.
    Time,
    /// Samples per pixel.
    Spp,
}

/// Where the reference image comes from.
#[derive(Clone, Debug)]
pub enum Reference {
    File(PathBuf),
    /// Rendered here with this many spp by this method (cached in the output directory).
    Render {
        spp: u32,
        method: Method,
    },
}

#[derive(Clone, Debug)]
pub struct Settings {
    pub scene: PathBuf,
    pub width: u32,
    pub height: u32,
    pub methods: Vec<Method>,
    pub backends: Vec<Backend>,
    /// Total render time, split evenly over the (method, backend) series.
    pub budget: f64,
    pub threads: usize,
    pub out: PathBuf,
    pub x: XAxis,
    pub reference: Reference,
    pub seed: u64,
    pub max_depth: u32,
}

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub method: Method,
    pub backend: Backend,
    pub seconds: f64,
    pub spp: u32,
    pub rays: u64,
    pub rmse: f64,
    pub relmse: f64,
}

/// FNV-1a, for a reference cache key that is stable across builds and Rust versions.
fn fnv(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

/// Seed of a reference this command renders: never one of the curves' seeds.
fn reference_seed(seed: u64) -> u64 {
    seed ^ 0x5245_4645_5245_4e43
}

fn job(
    backend: Backend,
    threads: usize,
    seed: u64,
    budget: Budget,
    method: Method,
    depth: u32,
) -> Job {
    Job {
        method,
        mis: MisMode::Power,
        strategies: None,
        ..Job::pt(
            backend,
            threads,
            seed,
            budget,
            PtConfig {
                max_depth: depth,
                ..PtConfig::default()
            },
        )
    }
}

/// The reference image (RGB), rendering and caching it if needed; and where it is.
fn reference(s: &Settings, scene: &Scene, log: &mut dyn Write) -> Result<(Vec<f32>, PathBuf)> {
    match &s.reference {
        Reference::File(p) => {
            let (w, h, rgb) = image_io::read_linear(p)?;
            if (w, h) != (s.width, s.height) {
                bail!(
                    "{}: the reference is {w}×{h} but the curves are rendered at {}×{} (use \
                     --width/--height)",
                    p.display(),
                    s.width,
                    s.height
                );
            }
            Ok((rgb, p.clone()))
        }
        Reference::Render { spp, method } => {
            let src = std::fs::read(&s.scene)
                .with_context(|| format!("{}: cannot read", s.scene.display()))?;
            let mut h = fnv(&src, 0xcbf2_9ce4_8422_2325);
            let key = format!(
                "neumann {} {}x{} {} spp {} depth {} seed {}",
                env!("CARGO_PKG_VERSION"),
                s.width,
                s.height,
                method.name(),
                spp,
                s.max_depth,
                reference_seed(s.seed)
            );
            h = fnv(key.as_bytes(), h);
            let path = s.out.join(format!("reference-{h:016x}.exr"));
            if path.exists() {
                let (w, hh, rgb) = image_io::read_linear(&path)?;
                if (w, hh) == (s.width, s.height) {
                    writeln!(log, "reference: {} (cached)", path.display())?;
                    return Ok((rgb, path));
                }
            }
            writeln!(
                log,
                "reference: rendering {} at {spp} spp ({key}) …",
                method.name()
            )?;
            let stop = AtomicBool::new(false);
            let out = render(
                scene,
                &job(
                    Backend::Packet,
                    s.threads,
                    reference_seed(s.seed),
                    Budget::Spp(*spp),
                    *method,
                    s.max_depth,
                ),
                &stop,
                &|_, _| {},
            )?;
            let rgb = out.film.rgb();
            write_atomic(&path, &encode_exr(&rgb, s.width, s.height)?)?;
            writeln!(log, "reference: {} ({:.1} s)", path.display(), out.seconds)?;
            Ok((rgb, path))
        }
    }
}

/// Renders every series of `scene` (loaded from `s.scene`, whose bytes also key the cached
/// reference), measuring at each pass; writes `curve.csv`, `curve.svg`,
/// `curve.png` into the output directory and returns the points.
pub fn run(s: &Settings, scene: Scene, log: &mut dyn Write) -> Result<Vec<Point>> {
    if s.methods.is_empty() || s.backends.is_empty() {
        bail!("need at least one method and one backend");
    }
    std::fs::create_dir_all(&s.out)
        .with_context(|| format!("{}: cannot create", s.out.display()))?;
    image_io::check_writable(&s.out.join("curve.csv"))?;
    let scene = scene.with_size(s.width, s.height);
    let (refimg, _) = reference(s, &scene, log)?;
    let series = s.methods.len() * s.backends.len();
    let each = s.budget / series as f64;
    let mut points = Vec::new();
    for &method in &s.methods {
        for &backend in &s.backends {
            let stop = AtomicBool::new(false);
            let mut mine = Vec::new();
            let out = render_observed(
                &scene,
                &job(
                    backend,
                    s.threads,
                    s.seed,
                    Budget::Seconds(each),
                    method,
                    s.max_depth,
                ),
                &stop,
                &|_, _| {},
                &mut |c| {
                    let m = compare(&c.film.rgb(), &refimg, s.width, s.height, RELMSE_EPSILON);
                    mine.push(Point {
                        method,
                        backend,
                        seconds: c.seconds,
                        spp: c.spp,
                        rays: c.rays.total(),
                        rmse: m.rmse,
                        relmse: m.relmse,
                    });
                },
            )?;
            if let Some(last) = mine.last() {
                writeln!(
                    log,
                    "{} {}: {:.1} s, {} spp, relMSE {:.3e}, {} checkpoints",
                    method.name(),
                    backend.name(),
                    out.seconds,
                    last.spp,
                    last.relmse,
                    mine.len()
                )?;
            }
            points.extend(mine);
        }
    }
    write_csv(&s.out.join("curve.csv"), &points)?;
    chart(s, &points)?;
    Ok(points)
}

fn write_csv(path: &Path, points: &[Point]) -> Result<()> {
    let mut text = String::from("method,backend,seconds,spp,rays,rmse,relmse\n");
    for p in points {
        text += &format!(
            "{},{},{:.6},{},{},{:.6e},{:.6e}\n",
            p.method.name(),
            p.backend.name(),
            p.seconds,
            p.spp,
            p.rays,
            p.rmse,
            p.relmse
        );
    }
    write_atomic(path, text.as_bytes())
}

fn label(m: Method) -> &'static str {
    match m {
        Method::Pt => "PT",
        Method::Lt => "LT",
        Method::Bdpt => "BDPT",
    }
}

/// Groups points by (method, backend), in first-seen order.
fn by_series(points: &[Point]) -> Vec<(Method, Backend, Vec<&Point>)> {
    let mut v: Vec<(Method, Backend, Vec<&Point>)> = Vec::new();
    for p in points {
        match v
            .iter_mut()
            .find(|(m, b, _)| *m == p.method && *b == p.backend)
        {
            Some(e) => e.2.push(p),
            None => v.push((p.method, p.backend, vec![p])),
        }
    }
    v
}

fn chart(s: &Settings, points: &[Point]) -> Result<()> {
    let x = |p: &Point| match s.x {
        XAxis::Time => p.seconds,
        XAxis::Spp => p.spp as f64,
    };
    let groups = by_series(points);
    let series: Vec<Series> = groups
        .iter()
        .map(|(m, b, ps)| Series {
            name: format!("{} ({})", label(*m), b.name()),
            points: ps.iter().map(|p| (x(p), p.relmse)).collect(),
            dashed: *b == Backend::Scalar,
            colour: match m {
                Method::Pt => 0,
                Method::Lt => 2,
                Method::Bdpt => 1,
            },
        })
        .collect();
    // The 1/x guide through the middle point of the first series.
    let guide = series.first().and_then(|g| {
        let p = g.points.get(g.points.len() / 2)?;
        Some((-1.0, p.0, p.1, "1/x (unbiased Monte Carlo)"))
    });
    let name = s
        .scene
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let title = format!("{name}: relative MSE, {}×{}", s.width, s.height);
    let x_label = match s.x {
        XAxis::Time => "render time (s)",
        XAxis::Spp => "samples per pixel",
    };
    plot::loglog(
        &s.out.join("curve.svg"),
        &s.out.join("curve.png"),
        &LogLog {
            title: &title,
            x_label,
            y_label: "relative MSE",
            series: &series,
            guide,
        },
    )
}

/// Seconds at which a series first reaches `target` relMSE, interpolated log–log between
/// the checkpoints around it.
pub fn time_to(points: &[&Point], target: f64) -> Option<f64> {
    if let Some(p) = points.first()
        && p.relmse <= target
    {
        return Some(p.seconds);
    }
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if a.relmse > target && b.relmse <= target {
            let (la, lb) = (a.relmse.ln(), b.relmse.ln());
            let f = (target.ln() - la) / (lb - la);
            return Some((a.seconds.ln() + f * (b.seconds.ln() - a.seconds.ln())).exp());
        }
    }
    None
}

/// Writes the table: per series, its last relMSE, time to the target, and efficiency
/// 1/(relMSE · seconds) relative to PT on the scalar backend (or the first series).
pub fn table(points: &[Point], target: f64, out: &mut dyn Write) -> Result<()> {
    let groups = by_series(points);
    let eff = |ps: &[&Point]| ps.last().map(|p| 1.0 / (p.relmse * p.seconds));
    let base = groups
        .iter()
        .find(|(m, b, _)| *m == Method::Pt && *b == Backend::Scalar)
        .or(groups.first())
        .and_then(|g| eff(&g.2))
        .unwrap_or(1.0);
    writeln!(
        out,
        "{:<8} {:<8} {:>9} {:>6} {:>12} {:>16} {:>11}",
        "method",
        "backend",
        "seconds",
        "spp",
        "relMSE",
        format!("t(relMSE={target:.0e})"),
        "efficiency"
    )?;
    for (m, b, ps) in &groups {
        let last = ps.last().expect("non-empty group");
        let t = time_to(ps, target)
            .map(|t| format!("{t:.3} s"))
            .unwrap_or_else(|| "not reached".into());
        writeln!(
            out,
            "{:<8} {:<8} {:>9.2} {:>6} {:>12.3e} {:>16} {:>10.2}×",
            m.name(),
            b.name(),
            last.seconds,
            last.spp,
            last.relmse,
            t,
            eff(ps).unwrap_or(0.0) / base
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(seconds: f64, relmse: f64) -> Point {
        Point {
            method: Method::Pt,
            backend: Backend::Packet,
            seconds,
            spp: 1,
            rays: 0,
            rmse: 0.0,
            relmse,
        }
    }

    #[test]
    fn time_to_target_interpolates_log_log() {
        let ps = [pt(1.0, 1e-1), pt(10.0, 1e-2), pt(100.0, 1e-3)];
        let refs: Vec<&Point> = ps.iter().collect();
        assert!((time_to(&refs, 1e-2).unwrap() - 10.0).abs() < 1e-9);
        // Halfway in log relMSE between 1e-2 and 1e-3 is halfway in log time.
        let t = time_to(&refs, 10f64.powf(-2.5)).unwrap();
        assert!((t - 10f64.powf(1.5)).abs() < 1e-6, "{t}");
        assert_eq!(time_to(&refs, 1e-4), None);
        assert_eq!(time_to(&refs, 1.0), Some(1.0));
    }
}
