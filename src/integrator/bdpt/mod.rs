//! Light tracing and bidirectional path tracing.
//!
//! Every pixel sample traces one light subpath (from a sphere light: a uniform point on it,
//! a cosine-distributed direction from either face — emitters are two-sided — or from the
//! outer face only where the inner one cannot be seen, [`crate::light::LightDesc`]) and, for
//! BDPT, one camera subpath, and joins them into every path of 1..=`max_depth` segments:
//!
//! * (0, t): the camera subpath hits an emitter (or leaves the scene);
//! * (1, t): next-event estimation from a camera vertex;
//! * (s, 1): a light subpath vertex (or the light point itself, s = 1) connected to the
//!   pinhole camera and splatted onto the pixel it projects to;
//! * (s, t), s, t >= 2: a light vertex joined to a camera vertex.
//!
//! Connections never pass through a delta (mirror, glass) vertex. Each contribution is
//! weighted by [`super::mis`] (power, balance or the paper's uniform weighting), from running
//! quantities stored with the vertices, so a connection costs O(1). Light tracing alone
//! (`--method lt`) uses only the (s, 1) strategies, unweighted; it cannot make paths whose
//! first camera vertex is specular (a surface seen in a mirror through a pinhole), nor see
//! the background.
//!
//! By concept: [`light_subpath`] starts and extends light subpaths, [`camera_subpath`]
//! camera subpaths, [`connect`] evaluates every strategy, [`pending`] holds contributions
//! until their shadow rays are traced; [`vertex`] is a vertex as connections read it and
//! its stored record, which [`light_store`] keeps for a tile's light vertices (and the
//! wavefront for a wave's camera vertices, for the joins). All of it is written once over
//! the lane width;
//! [`reference`] runs it one sample at a time, in pbrt-v4's order (camera subpath, light
//! subpath, then every (s, t)), and [`wavefront`] eight samples at a time, in waves.

pub mod camera_subpath;
pub mod connect;
pub mod light_store;
pub mod light_subpath;
pub mod pending;
pub mod reference;
pub mod vertex;
pub mod wavefront;

use super::mis::MisMode;
use crate::integrator::{TileJob, TileSamples};
use crate::material::Sampling;
use crate::sampler::Filter;
use crate::scene::Scene;

/// Settings of light tracing and BDPT.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BdptConfig {
    /// Longest path, in segments (the same meaning as for the path tracer).
    pub max_depth: u32,
    pub mis: MisMode,
    pub sampling: Sampling,
    /// Russian roulette starts at this many segments (on both subpaths).
    pub rr_start: u32,
    /// Light tracing only: the (s, 1) strategies, unweighted.
    pub light_only: bool,
    /// Keep every contribution with its strategy (for per-strategy images).
    pub record_strategies: bool,
}

impl Default for BdptConfig {
    fn default() -> Self {
        BdptConfig {
            max_depth: 16,
            mis: MisMode::Power,
            sampling: Sampling::Importance,
            rr_start: 3,
            light_only: false,
            record_strategies: false,
        }
    }
}

/// What every step of a subpath and every connection reads.
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    pub scene: &'a Scene,
    pub cfg: &'a BdptConfig,
    /// The pixel filter splats spread by.
    pub filter: Filter,
}

impl<'a> Ctx<'a> {
    /// Resets `out` for `job` and returns the tile's context, or `None` when the tile stays
    /// empty: a light tracer in a scene without lights has no path to start.
    pub fn begin_tile(
        job: &TileJob<'a>,
        cfg: &'a BdptConfig,
        out: &mut TileSamples,
    ) -> Option<Self> {
        out.reset(job.tile, job.first, job.n);
        out.light_paths = job.slots() as u64;
        if job.scene.lights().is_empty() && cfg.light_only {
            return None;
        }
        Some(Ctx {
            scene: job.scene,
            cfg,
            filter: job.sampling.filter,
        })
    }
}

/// Tag mixed into the seed of light subpaths, so they do not share streams with camera
/// subpaths.
const LIGHT_STREAM: u64 = 0x4c49_4748_5400_0000;

use crate::bsdf::Bsdf;
use crate::integrator::mis::SubpathMis;
use crate::lanes::{F, I, Int, Lanes, M, Mask, Real, V, V3};
use crate::material::Transport;
use crate::sampler::{Draws, Slot};

/// The parts of a subpath that scattering changes.
pub(super) struct Subpath<'p, L: Lanes> {
    pub beta: &'p mut V<L>,
    pub mis: &'p mut SubpathMis<L>,
    pub draws: &'p mut Draws<L>,
    /// What Russian roulette weighs the throughput by: 1 for camera subpaths, whose
    /// throughput starts at 1; the inverse of the emitted throughput for light subpaths,
    /// which otherwise carry tens of units and would never be cut.
    pub rr_scale: F<L>,
    /// Segments so far.
    pub depth: I<L>,
}

/// Samples the next direction at the vertices (`wo`, `n`) of the lanes of `live`,
/// updating throughput and MIS quantities, with Russian roulette from `rr_start` segments;
/// returns the directions and the lanes whose subpath goes on.
#[inline(always)]
pub(super) fn scatter<L: Lanes>(
    ctx: Ctx,
    bsdf: &Bsdf<L>,
    (wo, n): (V<L>, V<L>),
    transport: Transport,
    sub: Subpath<L>,
    live: M<L>,
) -> (V<L>, M<L>) {
    let cfg = ctx.cfg;
    let bs = bsdf.sample(wo, n, sub.draws, live, (cfg.sampling, transport));
    let cos_out = bs.wi.dot(n).abs();
    let mut alive = live & bs.ok & cos_out.gt(F::<L>::zero());
    if !cfg.light_only {
        let mut mis = *sub.mis;
        mis.scatter(cfg.mis, cos_out, (bs.pdf, bs.rev_pdf), bs.delta);
        let m = L::mask_to_d(alive);
        sub.mis.dvcm = crate::lanes::D::<L>::select(m, mis.dvcm, sub.mis.dvcm);
        sub.mis.dvc = crate::lanes::D::<L>::select(m, mis.dvc, sub.mis.dvc);
    }
    let mut beta = V3::select(alive, sub.beta.mul_v(bs.weight), *sub.beta);
    let rr = alive & !sub.depth.lt(I::<L>::splat(cfg.rr_start as i32));
    if rr.any() {
        let q = (beta.max_element() * sub.rr_scale).min(F::<L>::splat(0.95));
        let survive = sub.draws.get1(Slot::Roulette, rr).lt(q);
        alive = alive & (!rr | survive);
        beta = V3::select(rr & survive, beta / q, beta);
    }
    alive = alive & beta.max_element().gt(F::<L>::zero());
    *sub.beta = beta;
    (bs.wi, alive)
}
