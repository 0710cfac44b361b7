//! Shared helpers for the integration tests: rendering a scene file, statistics.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use neumann::film::Film;
use neumann::integrator::Method;
use neumann::integrator::mis::MisMode;
use neumann::integrator::pt::PtConfig;
use neumann::render::{self, Budget, Job};
use neumann::scene::Scene;
use neumann::tracer::Backend;

pub fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

/// Every shipped scene file.
pub fn shipped_scenes() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
    v.sort();
    v
}

pub fn load(path: &Path, w: u32, h: u32) -> Scene {
    Scene::load(path).unwrap().with_size(w, h)
}

#[derive(Clone, Copy, Debug)]
pub struct Opts {
    pub spp: u32,
    pub backend: Backend,
    pub threads: usize,
    pub seed: u64,
    pub nee: bool,
    pub max_depth: Option<u32>,
    pub method: Method,
    pub mis: MisMode,
}

impl Default for Opts {
    fn default() -> Self {
        Opts {
            spp: 4,
            backend: Backend::Packet,
            threads: 2,
            seed: 1,
            nee: true,
            max_depth: None,
            method: Method::Pt,
            mis: MisMode::Power,
        }
    }
}

pub fn render(scene: &Scene, o: Opts) -> Film {
    let job = Job {
        backend: o.backend,
        threads: o.threads,
        seed: o.seed,
        budget: Budget::Spp(o.spp),
        method: o.method,
        pt: PtConfig {
            max_depth: o.max_depth.unwrap_or(scene.render.max_depth),
            nee: o.nee,
            ..PtConfig::default()
        },
        mis: o.mis,
        strategies: None,
    };
    let stop = AtomicBool::new(false);
    render::render(scene, &job, &stop, &|_, _| {}).unwrap().film
}

/// Mean over a rectangle of pixels, per channel, and the variance of that mean (from the
/// per-pixel sample variances; samples of different pixels are independent).
pub fn block_mean(f: &Film, x0: u32, y0: u32, w: u32, h: u32) -> ([f64; 3], [f64; 3]) {
    let (mut m, mut v) = ([0.0; 3], [0.0; 3]);
    let n = (w * h) as f64;
    for y in y0..y0 + h {
        for x in x0..x0 + w {
            let i = (y * f.width + x) as usize;
            let (pm, pv) = (f.mean(i).to_array(), f.var_of_mean(i).to_array());
            for c in 0..3 {
                m[c] += pm[c] / n;
                v[c] += pv[c] / (n * n);
            }
        }
    }
    (m, v)
}

/// Wilson–Hilferty normal deviate of a chi-square statistic with `dof` degrees of freedom:
/// about N(0, 1) when the fit is good; large and positive when it is not.
pub fn chi2_z(chi2: f64, dof: f64) -> f64 {
    let k = dof;
    ((chi2 / k).powf(1.0 / 3.0) - (1.0 - 2.0 / (9.0 * k))) / (2.0 / (9.0 * k)).sqrt()
}

/// Pearson's chi-square of observed counts against expected probabilities (summing to at
/// most 1; the rest is an implicit "elsewhere" bin), pooling bins whose expected count is
/// below 5. Returns (chi², degrees of freedom).
pub fn chi2(observed: &[u64], prob: &[f64], n: u64) -> (f64, f64) {
    let n = n as f64;
    let mut obs_total = 0u64;
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (&o, &p) in observed.iter().zip(prob) {
        obs_total += o;
        let e = p * n;
        if e < 5.0 {
            pool_o += o as f64;
            pool_e += e;
        } else {
            pairs.push((o as f64, e));
        }
    }
    let rest_e = (1.0 - prob.iter().sum::<f64>()).max(0.0) * n;
    pool_o += (n - obs_total as f64).max(0.0);
    pool_e += rest_e;
    if pool_e >= 5.0 {
        pairs.push((pool_o, pool_e));
    } else if pool_o > 0.0 && pool_e < 1e-3 * n.sqrt() {
        // Samples landed where the density says almost nothing can: certainly wrong.
        return (f64::INFINITY, 1.0);
    }
    let chi2 = pairs.iter().map(|(o, e)| (o - e) * (o - e) / e).sum();
    (chi2, (pairs.len() as f64 - 1.0).max(1.0))
}
