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
use crate::sampler::{Filter, SamplerKind};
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
    /// One series per sampler (and method and backend).
    pub samplers: Vec<SamplerKind>,
    /// The pixel filter of every series and of a rendered reference.
    pub filter: Filter,
}

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub method: Method,
    pub backend: Backend,
    pub sampler: SamplerKind,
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

/// What one series renders with.
#[derive(Clone, Copy, Debug)]
struct SeriesOf {
    method: Method,
    backend: Backend,
    sampler: SamplerKind,
}

fn job(s: &Settings, series: SeriesOf, seed: u64, budget: Budget) -> Job {
    Job {
        method: series.method,
        mis: MisMode::Power,
        strategies: None,
        sampler: series.sampler,
        filter: s.filter,
        ..Job::pt(
            series.backend,
            s.threads,
            seed,
            budget,
            PtConfig {
                max_depth: s.max_depth,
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
            let mut key = format!(
                "neumann {} {}x{} {} spp {} depth {} seed {}",
                env!("CARGO_PKG_VERSION"),
                s.width,
                s.height,
                method.name(),
                spp,
                s.max_depth,
                reference_seed(s.seed)
            );
            if !s.filter.is_pixel_box() {
                key += &format!(" filter {} {}", s.filter.kind.name(), s.filter.radius);
            }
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
            let of = SeriesOf {
                method: *method,
                backend: Backend::Packet,
                sampler: SamplerKind::Independent,
            };
            let out = render(
                scene,
                &job(s, of, reference_seed(s.seed), Budget::Spp(*spp)),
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
    let all: Vec<SeriesOf> = s
        .methods
        .iter()
        .flat_map(|&method| {
            s.samplers.iter().flat_map(move |&sampler| {
                s.backends.iter().map(move |&backend| SeriesOf {
                    method,
                    backend,
                    sampler,
                })
            })
        })
        .collect();
    let each = s.budget / all.len() as f64;
    let mut points = Vec::new();
    for of in all {
        let mine = series(s, &scene, &refimg, of, each)?;
        if let Some(last) = mine.last() {
            writeln!(
                log,
                "{} {} {}: {} spp, relMSE {:.3e}, {} checkpoints",
                of.method.name(),
                of.sampler.name(),
                of.backend.name(),
                last.spp,
                last.relmse,
                mine.len()
            )?;
        }
        points.extend(mine);
    }
    write_csv(&s.out.join("curve.csv"), &points)?;
    chart(s, &points)?;
    Ok(points)
}

/// One series' points within `seconds`. A progressive render measured after every pass,
/// except for the stratified sampler, whose strata are those of the render's sample count:
/// it renders 1, 2, 4, … spp afresh, each point that render's own time, while the next
/// (twice as long) fits in what is left.
fn series(
    s: &Settings,
    scene: &Scene,
    refimg: &[f32],
    of: SeriesOf,
    seconds: f64,
) -> Result<Vec<Point>> {
    let stop = AtomicBool::new(false);
    let mut mine = Vec::new();
    let mut measure = |c: &crate::render::Checkpoint| {
        let m = compare(&c.film.rgb(), refimg, s.width, s.height, RELMSE_EPSILON);
        mine.push(Point {
            method: of.method,
            backend: of.backend,
            sampler: of.sampler,
            seconds: c.seconds,
            spp: c.spp,
            rays: c.rays.total(),
            rmse: m.rmse,
            relmse: m.relmse,
        });
    };
    if of.sampler != SamplerKind::Stratified {
        let j = job(s, of, s.seed, Budget::Seconds(seconds));
        render_observed(scene, &j, &stop, &|_, _| {}, &mut measure)?;
        return Ok(mine);
    }
    let (mut spent, mut spp) = (0.0, 1u32);
    loop {
        let j = job(s, of, s.seed, Budget::Spp(spp));
        let out = render(scene, &j, &stop, &|_, _| {})?;
        measure(&crate::render::Checkpoint {
            film: &out.film,
            spp: out.spp,
            seconds: out.seconds,
            rays: out.rays,
        });
        spent += out.seconds;
        if spent + 2.0 * out.seconds > seconds || spp >= crate::scene::limits::MAX_SPP / 2 {
            return Ok(mine);
        }
        spp *= 2;
    }
}

fn write_csv(path: &Path, points: &[Point]) -> Result<()> {
    let mut text = String::from("method,sampler,backend,seconds,spp,rays,rmse,relmse\n");
    for p in points {
        text += &format!(
            "{},{},{},{:.6},{},{},{:.6e},{:.6e}\n",
            p.method.name(),
            p.sampler.name(),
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

/// A series' points, by (method, sampler, backend).
type Group<'a> = ((Method, SamplerKind, Backend), Vec<&'a Point>);

/// Groups points by series, in first-seen order.
fn by_series(points: &[Point]) -> Vec<Group<'_>> {
    let mut v: Vec<Group> = Vec::new();
    for p in points {
        let key = (p.method, p.sampler, p.backend);
        match v.iter_mut().find(|(k, _)| *k == key) {
            Some(e) => e.1.push(p),
            None => v.push((key, vec![p])),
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
    // A colour per (method, sampler); the scalar backend dashed.
    let mut pairs: Vec<(Method, SamplerKind)> = Vec::new();
    for ((m, k, _), _) in &groups {
        if !pairs.contains(&(*m, *k)) {
            pairs.push((*m, *k));
        }
    }
    let samplers = s.samplers.len() > 1;
    let series: Vec<Series> = groups
        .iter()
        .map(|((m, k, b), ps)| Series {
            name: match samplers {
                true => format!("{} {} ({})", label(*m), k.name(), b.name()),
                false => format!("{} ({})", label(*m), b.name()),
            },
            points: ps.iter().map(|p| (x(p), p.relmse)).collect(),
            dashed: *b == Backend::Scalar,
            colour: match samplers {
                true => pairs.iter().position(|q| *q == (*m, *k)).unwrap_or(0),
                false => match m {
                    Method::Pt => 0,
                    Method::Lt => 2,
                    Method::Bdpt => 1,
                },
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
        .find(|((m, _, b), _)| *m == Method::Pt && *b == Backend::Scalar)
        .or(groups.first())
        .and_then(|g| eff(&g.1))
        .unwrap_or(1.0);
    writeln!(
        out,
        "{:<8} {:<12} {:<8} {:>9} {:>6} {:>12} {:>16} {:>11}",
        "method",
        "sampler",
        "backend",
        "seconds",
        "spp",
        "relMSE",
        format!("t(relMSE={target:.0e})"),
        "efficiency"
    )?;
    for ((m, k, b), ps) in &groups {
        let last = ps.last().expect("non-empty group");
        let t = time_to(ps, target)
            .map(|t| format!("{t:.3} s"))
            .unwrap_or_else(|| "not reached".into());
        writeln!(
            out,
            "{:<8} {:<12} {:<8} {:>9.2} {:>6} {:>12.3e} {:>16} {:>10.2}×",
            m.name(),
            k.name(),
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
            sampler: SamplerKind::Independent,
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
