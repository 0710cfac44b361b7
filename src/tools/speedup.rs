//! `neumann speedup`: one scene rendered by several backends in alternating rounds, for
//! their samples per second and the speed-up over the first backend, on a shared machine.
//!
//! A machine whose speed drifts by ±20 % from one run to the next cannot compare two
//! renders timed minutes apart. Here every round renders the scene once with each backend
//! at each thread count, back to back (the order of the backends reversed every other
//! round, so neither always runs first), and the speed-up is the median of the per-round
//! ratios, with their quartiles: drift between rounds cancels out of a ratio. Every image is
//! compared bit for bit with the first one; the backends are meant to agree exactly.

use std::sync::atomic::AtomicBool;

use anyhow::{Result, bail};

use crate::integrator::Method;
use crate::integrator::mis::MisMode;
use crate::integrator::pt::PtConfig;
use crate::render::{self, Budget, Job};
use crate::sampler::{Filter, SamplerKind};
use crate::scene::Scene;
use crate::tracer::Backend;

/// What to time.
#[derive(Clone, Debug)]
pub struct Settings {
    pub method: Method,
    pub mis: MisMode,
    pub pt: PtConfig,
    pub spp: u32,
    pub seed: u64,
    pub threads: Vec<usize>,
    /// The first is the reference the others' speed-ups are taken against.
    pub backends: Vec<Backend>,
    pub rounds: usize,
    /// The first is the reference the others' cost is taken against, per backend.
    pub samplers: Vec<SamplerKind>,
}

/// The lower quartile, median and upper quartile of `v` (linear interpolation between
/// order statistics, as numpy's default), or `None` for no values.
pub fn quartiles(v: &[f64]) -> Option<[f64; 3]> {
    if v.is_empty() || v.iter().any(|x| x.is_nan()) {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let at = |q: f64| {
        let pos = q * (s.len() - 1) as f64;
        let (i, frac) = (pos.floor() as usize, pos - pos.floor());
        match s.get(i + 1) {
            Some(&next) => s[i] + (next - s[i]) * frac,
            None => s[i],
        }
    };
    Some([at(0.25), at(0.5), at(0.75)])
}

/// One backend at one thread count over all rounds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub threads: usize,
    pub backend: Backend,
    pub sampler: SamplerKind,
    /// Samples per second of each round, in round order.
    pub samples_per_s: Vec<f64>,
    pub median_samples_per_s: f64,
    pub best_samples_per_s: f64,
    /// Quartiles of the per-round ratio to the first backend at the same thread count and
    /// sampler (`None` for the first backend itself).
    pub speedup_quartiles: Option<[f64; 3]>,
    /// Quartiles of the per-round ratio to the first sampler at the same thread count and
    /// backend (`None` for the first sampler itself).
    pub sampler_quartiles: Option<[f64; 3]>,
    /// Every image of this row equals the first image of its sampler bit for bit.
    pub identical: bool,
}

/// Renders `scene` `rounds` times with every (threads, backend) pair; `progress(done,
/// total)` after every render. Fails if a render is interrupted (`stop`).
pub fn run(
    scene: &Scene,
    s: &Settings,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<Row>> {
    if s.backends.is_empty() || s.threads.is_empty() || s.samplers.is_empty() || s.rounds == 0 {
        bail!("nothing to time: give at least one backend, sampler, thread count and round");
    }
    // Every thread count's renders, (sampler, backend) in order; rows in that order too.
    let variants: Vec<(SamplerKind, Backend)> = s
        .samplers
        .iter()
        .flat_map(|&k| s.backends.iter().map(move |&b| (k, b)))
        .collect();
    let mut rows: Vec<Row> = s
        .threads
        .iter()
        .flat_map(|&threads| {
            variants.iter().map(move |&(sampler, backend)| Row {
                threads,
                backend,
                sampler,
                samples_per_s: vec![0.0; s.rounds],
                median_samples_per_s: 0.0,
                best_samples_per_s: 0.0,
                speedup_quartiles: None,
                sampler_quartiles: None,
                identical: true,
            })
        })
        .collect();
    let total = s.rounds * rows.len();
    let mut reference: Vec<Option<Vec<u32>>> = vec![None; s.samplers.len()];
    let mut done = 0;
    for round in 0..s.rounds {
        for ti in 0..s.threads.len() {
            let order: Vec<usize> = if round % 2 == 0 {
                (0..variants.len()).collect()
            } else {
                (0..variants.len()).rev().collect()
            };
            for vi in order {
                let row = &mut rows[ti * variants.len() + vi];
                let job = Job {
                    backend: row.backend,
                    threads: row.threads,
                    seed: s.seed,
                    budget: Budget::Spp(s.spp),
                    method: s.method,
                    pt: s.pt,
                    mis: s.mis,
                    strategies: None,
                    sampler: row.sampler,
                    filter: Filter::default(),
                    range: None,
                };
                let out = render::render(scene, &job, stop, &|_, _| {})?;
                if out.interrupted {
                    bail!("interrupted after {done} of {total} renders; nothing reported");
                }
                let (_, _, samples) = out.film.sample_counts();
                let bits: Vec<u32> = out.film.rgb().iter().map(|x| x.to_bits()).collect();
                row.samples_per_s[round] = samples as f64 / out.seconds;
                match &mut reference[vi / s.backends.len()] {
                    r @ None => *r = Some(bits),
                    Some(r) => row.identical &= *r == bits,
                }
                done += 1;
                progress(done, total);
            }
        }
    }
    let ratios = |v: &[f64], base: &[f64]| {
        let r: Vec<f64> = v.iter().zip(base).map(|(x, y)| x / y).collect();
        quartiles(&r)
    };
    let (nv, nb) = (variants.len(), s.backends.len());
    let speeds: Vec<Vec<f64>> = rows.iter().map(|r| r.samples_per_s.clone()).collect();
    for (i, row) in rows.iter_mut().enumerate() {
        let (ti, vi) = (i / nv, i % nv);
        let v = &row.samples_per_s;
        row.median_samples_per_s = quartiles(v).map_or(0.0, |q| q[1]);
        row.best_samples_per_s = v.iter().copied().fold(0.0, f64::max);
        if vi % nb != 0 {
            row.speedup_quartiles = ratios(v, &speeds[ti * nv + vi - vi % nb]);
        }
        if vi >= nb {
            row.sampler_quartiles = ratios(v, &speeds[ti * nv + vi % nb]);
        }
    }
    Ok(rows)
}

/// The rows as a table.
pub fn table(rows: &[Row], reference: Backend, out: &mut dyn std::io::Write) -> Result<()> {
    let samplers = rows.iter().any(|r| r.sampler_quartiles.is_some());
    writeln!(
        out,
        "{:>7}  {:<11}  {:<7}  {:>9}  {:>9}  {:>8}  {:>13}  {:>21}  image",
        "threads",
        "sampler",
        "backend",
        "median",
        "best",
        "speed-up",
        "quartiles",
        "vs first sampler"
    )?;
    writeln!(
        out,
        "{:>7}  {:<11}  {:<7}  {:>9}  {:>9}",
        "", "", "", "M samp/s", "M samp/s"
    )?;
    let show = |q: Option<[f64; 3]>, none: &str| match q {
        Some([q1, m, q3]) => (format!("{m:.3}×"), format!("{q1:.3}–{q3:.3}")),
        None => ("1".into(), none.to_string()),
    };
    for r in rows {
        let (speedup, q) = show(r.speedup_quartiles, "reference");
        let vs = match (samplers, r.sampler_quartiles) {
            (false, _) => String::new(),
            (true, q) => {
                let (m, range) = show(q, "reference");
                format!("{m} ({range})")
            }
        };
        writeln!(
            out,
            "{:>7}  {:<11}  {:<7}  {:>9.3}  {:>9.3}  {:>8}  {:>13}  {:>21}  {}",
            r.threads,
            r.sampler.name(),
            r.backend.name(),
            r.median_samples_per_s / 1e6,
            r.best_samples_per_s / 1e6,
            speedup,
            q,
            vs,
            if r.identical { "identical" } else { "DIFFERS" }
        )?;
    }
    writeln!(
        out,
        "speed-up: median of the per-round ratios to {} at the same thread count and sampler; \
         vs first sampler: to the first sampler at the same thread count and backend",
        reference.name()
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        assert_eq!(quartiles(&[]), None);
        assert_eq!(quartiles(&[1.0, f64::NAN]), None);
        assert_eq!(quartiles(&[3.0]), Some([3.0, 3.0, 3.0]));
        // numpy.percentile([4, 1, 3, 2], [25, 50, 75]) = [1.75, 2.5, 3.25]
        assert_eq!(quartiles(&[4.0, 1.0, 3.0, 2.0]), Some([1.75, 2.5, 3.25]));
        // Odd count: the median is the middle value.
        assert_eq!(quartiles(&[5.0, 1.0, 9.0, 3.0, 7.0]), Some([3.0, 5.0, 7.0]));
    }

    /// A tiny scene timed over two rounds: every row filled, the reference without a
    /// ratio, the others with ordered quartiles, and the backends' images identical.
    #[test]
    fn speedup_times_every_pair_and_finds_the_images_identical() {
        let scene = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/cornell.toml"
        )))
        .expect("cornell.toml loads")
        .with_size(24, 16);
        let s = Settings {
            method: Method::Bdpt,
            mis: MisMode::Power,
            pt: PtConfig {
                max_depth: 4,
                ..PtConfig::default()
            },
            spp: 2,
            seed: 3,
            threads: vec![1, 2],
            backends: vec![Backend::Scalar, Backend::Packet],
            rounds: 3,
            samplers: vec![SamplerKind::Independent, SamplerKind::Sobol],
        };
        let mut calls = 0;
        let rows = run(&scene, &s, &AtomicBool::new(false), &mut |d, t| {
            calls += 1;
            assert_eq!((d, t), (calls, 24));
        })
        .expect("runs");
        assert_eq!(calls, 24);
        assert_eq!(rows.len(), 8);
        for r in &rows {
            assert!(r.identical, "{r:?}");
            assert!(r.samples_per_s.iter().all(|&x| x > 0.0 && x.is_finite()));
            assert!(r.best_samples_per_s >= r.median_samples_per_s);
            match (r.backend, r.speedup_quartiles) {
                (Backend::Scalar, None) => {}
                (Backend::Packet, Some([a, b, c])) => assert!(0.0 < a && a <= b && b <= c),
                other => panic!("unexpected {other:?}"),
            }
            assert_eq!(
                r.sampler_quartiles.is_some(),
                r.sampler == SamplerKind::Sobol
            );
        }
    }

    #[test]
    fn speedup_refuses_an_empty_plan() {
        let scene = Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/cornell.toml"
        )))
        .expect("cornell.toml loads");
        let s = Settings {
            method: Method::Pt,
            mis: MisMode::Power,
            pt: PtConfig::default(),
            spp: 1,
            seed: 1,
            threads: vec![1],
            backends: vec![],
            rounds: 1,
            samplers: vec![SamplerKind::Independent],
        };
        assert!(run(&scene, &s, &AtomicBool::new(false), &mut |_, _| {}).is_err());
    }
}
