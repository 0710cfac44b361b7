//! `neumann curve`: error against time (or spp) for several methods and backends.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Result, bail};

use super::{check_depth, check_size, check_threads, positive_finite};
use crate::integrator::Method;
use crate::sampler::{Filter, FilterKind, SamplerKind};
use crate::scene::{Scene, limits};
use crate::tools::curve::{self, Reference, XAxis};
use crate::tracer::Backend;

pub(super) const ABOUT: &str = "Render a scene progressively with each (method, sampler, backend), \
measuring the error against a reference after every pass (passes grow geometrically, so the \
checkpoints are log-spaced in time). Writes DIR/curve.csv (method,sampler,backend,seconds,spp,rays,\
rmse,relmse), DIR/curve.svg and DIR/curve.png (log-log relative MSE against time or spp, \
with a 1/x guide), and prints the time each series needs to reach --target and its \
efficiency 1/(relMSE x seconds) relative to PT on the scalar backend. The budget is the \
total, split evenly over the series. A reference rendered here uses another seed than the \
curves and is cached in DIR under a hash of the scene file and the reference settings.";

#[derive(clap::Args, Debug)]
pub(super) struct CurveArgs {
    /// The scene file.
    scene: PathBuf,
    /// Reference image (EXR) to measure against.
    #[arg(long, conflicts_with_all = ["reference_spp", "reference_method"])]
    reference: Option<PathBuf>,
    /// Render (and cache) the reference at this many spp.
    #[arg(long, default_value_t = 4096)]
    reference_spp: u32,
    /// Method of a rendered reference.
    #[arg(long, value_enum, default_value_t = Method::Bdpt)]
    reference_method: Method,
    /// Methods, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "pt,lt,bdpt")]
    methods: Vec<Method>,
    /// Backends, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "scalar,packet"
    )]
    backends: Vec<Backend>,
    /// Total render time in seconds, split evenly over the series.
    #[arg(long, default_value_t = 30.0)]
    budget: f64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "curve")]
    out: PathBuf,
    /// relMSE the table reports the time to reach.
    #[arg(long, default_value_t = 1e-2)]
    target: f64,
    /// x axis of the chart.
    #[arg(long, value_enum, default_value_t = XAxis::Time)]
    x: XAxis,
    /// Image width.
    #[arg(long, default_value_t = 256)]
    width: u32,
    /// Image height.
    #[arg(long, default_value_t = 192)]
    height: u32,
    /// Longest path in segments [default: the scene's].
    #[arg(long)]
    max_depth: Option<u32>,
    /// Seed of the curves.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Samplers, comma-separated: one series per sampler (and method and backend). A
    /// stratified series renders 1, 2, 4, … spp afresh, since its strata are those of the
    /// render's sample count.
    #[arg(
        long,
        alias = "sampler",
        value_enum,
        value_delimiter = ',',
        default_value = "independent"
    )]
    samplers: Vec<SamplerKind>,
    /// Pixel filter of every series and of a rendered reference.
    #[arg(long, value_enum, default_value_t = FilterKind::Box)]
    filter: FilterKind,
    /// The filter's radius in pixels [default: box 0.5, tent 1, gaussian 1.5].
    #[arg(long, allow_hyphen_values = true)]
    filter_radius: Option<f32>,
}

pub(super) fn run(a: CurveArgs) -> Result<i32> {
    check_size(a.width, a.height)?;
    if !positive_finite(a.budget) {
        bail!(
            "--budget must be a positive number of seconds, got {}",
            a.budget
        );
    }
    if !positive_finite(a.target) {
        bail!("--target must be positive, got {}", a.target);
    }
    if a.reference_spp == 0 || a.reference_spp > limits::MAX_SPP {
        bail!("--reference-spp must be in 1..={}", limits::MAX_SPP);
    }
    let scene = Scene::load(&a.scene)?;
    let max_depth = check_depth(a.max_depth, &scene)?;
    let threads = check_threads(a.threads.unwrap_or_else(rayon::current_num_threads))?;
    let settings = curve::Settings {
        scene: a.scene.clone(),
        width: a.width,
        height: a.height,
        methods: a.methods.clone(),
        backends: a.backends.clone(),
        budget: a.budget,
        threads,
        out: a.out.clone(),
        x: a.x,
        reference: match &a.reference {
            Some(p) => Reference::File(p.clone()),
            None => Reference::Render {
                spp: a.reference_spp,
                method: a.reference_method,
            },
        },
        seed: a.seed,
        max_depth,
        samplers: a.samplers.clone(),
        filter: super::filter_of(Some(a.filter), a.filter_radius, Filter::default())?,
    };
    let mut err = std::io::stderr().lock();
    let points = curve::run(&settings, scene, &mut err)?;
    let mut out = std::io::stdout().lock();
    curve::table(&points, a.target, &mut out)?;
    writeln!(
        out,
        "-> {0}/curve.csv, {0}/curve.svg, {0}/curve.png",
        a.out.display()
    )?;
    Ok(0)
}
