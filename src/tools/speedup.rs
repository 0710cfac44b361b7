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
    pub sampler: SamplerKind,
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
    /// Samples per second of each round, in round order.
    pub samples_per_s: Vec<f64>,
    pub median_samples_per_s: f64,
    pub best_samples_per_s: f64,
    /// Quartiles of the per-round ratio to the first backend at the same thread count
    /// (`None` for the first backend itself).
    pub speedup_quartiles: Option<[f64; 3]>,
    /// Every image of this row equals the first image of the run bit for bit.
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
    if s.backends.is_empty() || s.threads.is_empty() || s.rounds == 0 {
        bail!("nothing to time: give at least one backend, thread count and round");
    }
    let pairs: Vec<(usize, Backend)> = s
        .threads
        .iter()
        .flat_map(|&t| s.backends.iter().map(move |&b| (t, b)))
        .collect();
    let mut rows: Vec<Row> = pairs
        .iter()
        .map(|&(threads, backend)| Row {
            threads,
            backend,
            samples_per_s: vec![0.0; s.rounds],
            median_samples_per_s: 0.0,
            best_samples_per_s: 0.0,
            speedup_quartiles: None,
            identical: true,
        })
        .collect();
    let total = s.rounds * pairs.len();
    let mut reference: Option<Vec<u32>> = None;
    let mut done = 0;
    for round in 0..s.rounds {
        for (ti, &threads) in s.threads.iter().enumerate() {
            let order: Vec<usize> = if round % 2 == 0 {
                (0..s.backends.len()).collect()
            } else {
                (0..s.backends.len()).rev().collect()
            };
            for bi in order {
                let job = Job {
                    backend: s.backends[bi],
                    threads,
                    seed: s.seed,
                    budget: Budget::Spp(s.spp),
                    method: s.method,
                    pt: s.pt,
                    mis: s.mis,
                    strategies: None,
                    sampler: s.sampler,
                    filter: Filter::default(),
                };
                let out = render::render(scene, &job, stop, &|_, _| {})?;
                if out.interrupted {
                    bail!("interrupted after {done} of {total} renders; nothing reported");
                }
                let (_, _, samples) = out.film.sample_counts();
                let bits: Vec<u32> = out.film.rgb().iter().map(|x| x.to_bits()).collect();
                let row = &mut rows[ti * s.backends.len() + bi];
                row.samples_per_s[round] = samples as f64 / out.seconds;
                match &reference {
                    None => reference = Some(bits),
                    Some(r) => row.identical &= *r == bits,
                }
                done += 1;
                progress(done, total);
            }
        }
    }
    let nb = s.backends.len();
    for ti in 0..s.threads.len() {
        let first = rows[ti * nb].samples_per_s.clone();
        for row in &mut rows[ti * nb..(ti + 1) * nb] {
            let v = &row.samples_per_s;
            row.median_samples_per_s = quartiles(v).map_or(0.0, |q| q[1]);
            row.best_samples_per_s = v.iter().copied().fold(0.0, f64::max);
            if row.backend != s.backends[0] {
                let ratios: Vec<f64> = v.iter().zip(&first).map(|(x, y)| x / y).collect();
                row.speedup_quartiles = quartiles(&ratios);
            }
        }
    }
    Ok(rows)
}

/// The rows as a table.
pub fn table(rows: &[Row], reference: Backend, out: &mut dyn std::io::Write) -> Result<()> {
    writeln!(
        out,
        "{:>7}  {:<7}  {:>9}  {:>9}  {:>8}  {:>13}  image",
        "threads", "backend", "median", "best", "speed-up", "quartiles"
    )?;
    writeln!(
        out,
        "{:>7}  {:<7}  {:>9}  {:>9}",
        "", "", "M samp/s", "M samp/s"
    )?;
    for r in rows {
        let (speedup, q) = match r.speedup_quartiles {
            Some([q1, m, q3]) => (format!("{m:.3}×"), format!("{q1:.3}–{q3:.3}")),
            None => ("1".into(), "reference".into()),
        };
        writeln!(
            out,
            "{:>7}  {:<7}  {:>9.3}  {:>9.3}  {:>8}  {:>13}  {}",
            r.threads,
            r.backend.name(),
            r.median_samples_per_s / 1e6,
            r.best_samples_per_s / 1e6,
            speedup,
            q,
            if r.identical { "identical" } else { "DIFFERS" }
        )?;
    }
    writeln!(
        out,
        "speed-up: median of the per-round ratios to {} at the same thread count",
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
            sampler: SamplerKind::Independent,
        };
        let mut calls = 0;
        let rows = run(&scene, &s, &AtomicBool::new(false), &mut |d, t| {
            calls += 1;
            assert_eq!((d, t), (calls, 12));
        })
        .expect("runs");
        assert_eq!(calls, 12);
        assert_eq!(rows.len(), 4);
        for r in &rows {
            assert!(r.identical, "{r:?}");
            assert!(r.samples_per_s.iter().all(|&x| x > 0.0 && x.is_finite()));
            assert!(r.best_samples_per_s >= r.median_samples_per_s);
            match (r.backend, r.speedup_quartiles) {
                (Backend::Scalar, None) => {}
                (Backend::Packet, Some([a, b, c])) => assert!(0.0 < a && a <= b && b <= c),
                other => panic!("unexpected {other:?}"),
            }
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
            sampler: SamplerKind::Independent,
        };
        assert!(run(&scene, &s, &AtomicBool::new(false), &mut |_, _| {}).is_err());
    }
}
