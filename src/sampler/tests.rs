//! The samplers' distributions: stratification of every draw the integrators use, each
//! draw's uniformity, independence across dimensions, and the filters' densities.

use super::*;
use crate::lanes::W1;

/// The pair of `slot` at `vertex` for samples `0..n` of pixel `pixel`.
fn pairs(kind: SamplerKind, n: u32, pixel: u64, slot: Slot, vertex: i32) -> Vec<[f32; 2]> {
    let s = Sampler::new(kind, 5, n);
    (0..n as u64)
        .map(|i| {
            let mut d = Draws::<W1>::new(&s, |_| (pixel, i));
            d.set_vertex(vertex);
            d.get2(slot, true)
        })
        .collect()
}

/// Slots of 2-D pairs the integrators draw, at vertices 0, 1 and the last of the budget.
const PAIRS: [(Slot, i32); 5] = [
    (Slot::Camera, -1),
    (Slot::LightPoint, 0),
    (Slot::BsdfDir, 0),
    (Slot::LightPoint, 1),
    (Slot::BsdfDir, VERTICES - 1),
];

/// Whether every elementary interval of area `1/points.len()` (`2^a × 2^b` cells, `a + b
/// = m`) holds exactly one point.
fn is_02_net(points: &[[f32; 2]]) -> bool {
    let m = points.len().trailing_zeros();
    assert_eq!(1 << m, points.len());
    (0..=m).all(|a| {
        let (nx, ny) = (1u64 << a, 1u64 << (m - a));
        let mut seen = vec![false; points.len()];
        points.iter().all(|p| {
            let cell =
                ((p[1] as f64 * ny as f64) as u64 * nx + (p[0] as f64 * nx as f64) as u64) as usize;
            !std::mem::replace(&mut seen[cell], true)
        })
    })
}

/// Sobol pairs: the first 2^m samples of a pixel, and every aligned run of 2^m, put one
/// point in each elementary interval, for every pair the integrators use.
#[test]
fn sobol_pairs_are_02_nets() {
    for (slot, vertex) in PAIRS {
        for pixel in [0u64, 1, 12345, 1 << 40] {
            let all = pairs(SamplerKind::Sobol, 1024, pixel, slot, vertex);
            for m in 0..=10 {
                let run = 1usize << m;
                for start in (0..all.len()).step_by(run).take(4) {
                    assert!(
                        is_02_net(&all[start..start + run]),
                        "{slot:?} v{vertex} pixel {pixel}: samples {start}..+{run}"
                    );
                }
            }
        }
    }
}

/// The light choice's and the lobe's numbers, the two dimensions of one Sobol sequence,
/// are a (0,2)-net together, as a pair is.
#[test]
fn sobol_one_dimensional_numbers_pair_up() {
    let s = Sampler::new(SamplerKind::Sobol, 4, 1);
    for vertex in [0, 1, VERTICES - 1] {
        let points: Vec<[f32; 2]> = (0..256u64)
            .map(|i| {
                let mut d = Draws::<W1>::new(&s, |_| (31, i));
                d.set_vertex(vertex);
                [
                    d.get1(Slot::LightChoice, true),
                    d.get1(Slot::BsdfLobe, true),
                ]
            })
            .collect();
        for m in 0..=8 {
            assert!(is_02_net(&points[..1 << m]), "v{vertex} m {m}");
        }
    }
}

/// Sobol 1-D numbers: each run of 2^m holds one point in each interval of length 2^-m.
#[test]
fn sobol_numbers_are_stratified() {
    let s = Sampler::new(SamplerKind::Sobol, 9, 1);
    for slot in [Slot::LightChoice, Slot::BsdfLobe, Slot::Roulette] {
        for vertex in [0, 3, VERTICES - 1] {
            let u: Vec<f32> = (0..256u64)
                .map(|i| {
                    let mut d = Draws::<W1>::new(&s, |_| (77, i));
                    d.set_vertex(vertex);
                    d.get1(slot, true)
                })
                .collect();
            for m in 0..=8 {
                let mut seen = vec![false; 1 << m];
                for &x in &u[..1 << m] {
                    let k = (x as f64 * (1 << m) as f64) as usize;
                    assert!(
                        !std::mem::replace(&mut seen[k], true),
                        "{slot:?} v{vertex} m {m}"
                    );
                }
            }
        }
    }
}

/// Stratified: each dimension's `n` samples fill its `n` strata, a pair's the cells of its
/// grid, for square and non-square counts.
#[test]
fn stratified_samples_fill_their_strata() {
    for n in [1u32, 7, 16, 24, 100] {
        let st = Strata::new(n);
        assert_eq!(n % st.nx, 0);
        for (slot, vertex) in PAIRS {
            let p = pairs(SamplerKind::Stratified, n, 31, slot, vertex);
            let ny = n / st.nx;
            let mut seen = vec![false; n as usize];
            for q in &p {
                let cell =
                    (q[1] as f64 * ny as f64) as u32 * st.nx + (q[0] as f64 * st.nx as f64) as u32;
                assert!(
                    !std::mem::replace(&mut seen[cell as usize], true),
                    "n {n} {slot:?}"
                );
            }
        }
        let s = Sampler::new(SamplerKind::Stratified, 2, n);
        let mut seen = vec![false; n as usize];
        for i in 0..n as u64 {
            let mut d = Draws::<W1>::new(&s, |_| (5, i));
            d.set_vertex(2);
            let k = (d.get1(Slot::Roulette, true) as f64 * n as f64) as usize;
            assert!(!std::mem::replace(&mut seen[k], true), "n {n}");
        }
    }
}

/// The star discrepancy of a 2-D point set, exactly (over the boxes [0, x) × [0, y) with
/// corners at the points' coordinates and 1).
fn star_discrepancy(p: &[[f32; 2]]) -> f64 {
    let mut xs: Vec<f64> = p.iter().map(|q| q[0] as f64).chain([1.0]).collect();
    let mut ys: Vec<f64> = p.iter().map(|q| q[1] as f64).chain([1.0]).collect();
    xs.sort_by(f64::total_cmp);
    ys.sort_by(f64::total_cmp);
    let n = p.len() as f64;
    let mut worst = 0.0f64;
    for &x in &xs {
        for &y in &ys {
            let open = p
                .iter()
                .filter(|q| (q[0] as f64) < x && (q[1] as f64) < y)
                .count();
            let closed = p
                .iter()
                .filter(|q| (q[0] as f64) <= x && (q[1] as f64) <= y)
                .count();
            let area = x * y;
            worst = worst
                .max(area - open as f64 / n)
                .max(closed as f64 / n - area);
        }
    }
    worst
}

/// Every pair the integrators use has a lower star discrepancy (mean over pixels) under
/// the stratified and Sobol samplers than under the independent one: at 64 samples, by a
/// quarter at least.
#[test]
fn pairs_have_lower_star_discrepancy_than_independent_ones() {
    for (slot, vertex) in PAIRS {
        let mean = |kind| {
            (0..20u64)
                .map(|px| star_discrepancy(&pairs(kind, 64, px, slot, vertex)))
                .sum::<f64>()
                / 20.0
        };
        let ind = mean(SamplerKind::Independent);
        for kind in [SamplerKind::Stratified, SamplerKind::Sobol] {
            let d = mean(kind);
            println!(
                "{slot:?} v{vertex}: {} D* {d:.4}, independent {ind:.4}",
                kind.name()
            );
            assert!(
                d < 0.75 * ind,
                "{slot:?} v{vertex} {}: {d} vs {ind}",
                kind.name()
            );
        }
    }
}

/// Over many pixels, every draw is uniform on [0, 1) (a chi-square over 32 bins), and two
/// different dimensions of a sample are uncorrelated (padding decorrelates them).
#[test]
fn draws_are_uniform_and_dimensions_uncorrelated() {
    for kind in SamplerKind::ALL {
        let s = Sampler::new(kind, 3, 16);
        let (mut bins, mut n) = (vec![0u64; 32], 0u64);
        let (mut sxy, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for pixel in 0..500u64 {
            for i in 0..16u64 {
                let mut d = Draws::<W1>::new(&s, |_| (pixel, i));
                let cam = d.get2(Slot::Camera, true);
                d.set_vertex(0);
                let light = d.get2(Slot::LightPoint, true);
                let rr = d.get1(Slot::Roulette, true);
                for u in [cam[0], cam[1], light[0], light[1], rr] {
                    assert!((0.0..1.0).contains(&u), "{u}");
                    bins[(u * 32.0) as usize] += 1;
                    n += 1;
                }
                let (x, y) = (cam[0] as f64 - 0.5, light[0] as f64 - 0.5);
                sxy += x * y;
                sx += x * x;
                sy += y * y;
            }
        }
        let e = n as f64 / 32.0;
        let chi2: f64 = bins.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
        // 31 degrees of freedom: far below the 1e-6 tail (about 80).
        assert!(chi2 < 80.0, "{}: chi² {chi2}", kind.name());
        let r = sxy / (sx * sy).sqrt();
        // 8000 pairs: |r| of independent numbers is about N(0, 1/√8000) = 0.011.
        assert!(r.abs() < 0.045, "{}: correlation {r}", kind.name());
    }
}

/// The draws of the independent sampler are the sample's stream, in order, whatever the
/// slots and vertices (so that images made before samplers existed are unchanged).
#[test]
fn the_independent_sampler_is_the_samples_stream() {
    let s = Sampler::independent(11);
    let mut d = Draws::<W1>::new(&s, |_| (4, 9));
    let mut r = crate::rng::Rng::stream(11, 4, 9);
    assert_eq!(d.get2(Slot::Camera, true), [r.f32(), r.f32()]);
    d.set_vertex(3);
    assert_eq!(d.get1(Slot::LightChoice, true), r.f32());
    assert_eq!(d.get2(Slot::BsdfDir, true), [r.f32(), r.f32()]);
    let (a, b, c) = (r.f32(), r.f32(), r.f32());
    assert_eq!(
        d.get2_around(Slot::BsdfDir, Slot::BsdfLobe, true),
        ([a, c], b)
    );
    assert_eq!(d.extra(true), r.f32());
}

/// Past the budget, draws come from the stream: independent of the sampler's kind.
#[test]
fn draws_past_the_budget_are_the_streams() {
    for kind in [SamplerKind::Stratified, SamplerKind::Sobol] {
        let s = Sampler::new(kind, 11, 8);
        let mut d = Draws::<W1>::new(&s, |_| (4, 2));
        let mut r = crate::rng::Rng::stream(11, 4, 2);
        d.set_vertex(VERTICES);
        assert_eq!(d.get2(Slot::LightPoint, true), [r.f32(), r.f32()]);
        assert_eq!(d.get1(Slot::Roulette, true), r.f32());
    }
}

/// The permutation behind the strata is one, for every size.
#[test]
fn strata_permutations_are_permutations() {
    for n in [1u32, 2, 3, 5, 8, 31, 64, 100, 1000] {
        for seed in [0u64, 1, 0xdead_beef_cafe] {
            let seed = [seed as u32 as i32, (seed >> 32) as u32 as i32];
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let p = stratified::permute::<W1>(i as i32, n, seed) as u32;
                assert!(p < n && !std::mem::replace(&mut seen[p as usize], true));
            }
        }
    }
}

/// The stratified numbers of eight lanes are, lane for lane and bit for bit, those of one
/// lane: for 1-D numbers and pairs, square, oblong and prime strata counts, samples of the
/// first and later sets of strata, with some lanes masked off.
#[test]
fn stratified_lanes_are_one_lane_numbers() {
    use crate::lanes::W8;
    use stratified::{LanePoint, values};
    let mut rng = crate::lanes::rng::LaneRng::<W1>::from_fn(|_| crate::lanes::rng::seeded_state(9));
    let mut u = || rng.f32_in(true);
    for n in [1u32, 2, 7, 12, 64, 97, 1000, 4096, 65_537] {
        let s = Strata::new(n);
        for round in 0..64 {
            let key: [i32; 8] = std::array::from_fn(|_| (u() * 16_777_216.0) as i32);
            let index: [i32; 8] = std::array::from_fn(|_| (u() * 3.0 * n as f32) as i32);
            let dim = round % 40;
            let on = 0xff_u32 ^ (1 << (round % 8));
            for (pair, both) in [(false, false), (true, false), (true, true)] {
                let at = LanePoint::<W8> {
                    key: I::<W8>::from_fn(|l| key[l]),
                    index: I::<W8>::from_fn(|l| index[l]),
                    dim: I::<W8>::splat(dim),
                    pair,
                };
                let lanes = values::<W8>(at, s, both, M::<W8>::from_bitmask(on));
                for l in (0..8).filter(|&l| on & 1 << l != 0) {
                    let one = LanePoint::<W1> {
                        key: key[l],
                        index: index[l],
                        dim,
                        pair,
                    };
                    let want = values::<W1>(one, s, both, true);
                    for c in 0..2 {
                        assert_eq!(
                            lanes[c].lane(l).to_bits(),
                            want[c].to_bits(),
                            "n {n} lane {l}"
                        );
                    }
                }
            }
        }
    }
}

/// Every filter's density integrates to 1 over its support, and the offsets drawn from
/// uniform numbers have that density (a chi-square over 40 bins).
#[test]
fn filters_integrate_to_one_and_their_samples_fit() {
    for kind in FilterKind::ALL {
        for radius in [0.5f32, 1.0, 1.7] {
            let f = Filter::new(kind, Some(radius));
            let r = radius as f64;
            let steps = 200_000;
            let h = 2.0 * r / steps as f64;
            let integral: f64 = (0..steps).map(|k| f.g(-r + (k as f64 + 0.5) * h) * h).sum();
            assert!(
                (integral - 1.0).abs() < 1e-6,
                "{kind:?} r {radius}: ∫ = {integral}"
            );
            let bins = 40;
            let mut count = vec![0u64; bins];
            let n = 200_000u64;
            let mut rng = crate::rng::Rng::seeded(radius.to_bits() as u64 ^ kind as u64);
            for _ in 0..n {
                let x = f.offset(rng.f32()) as f64;
                assert!(x >= -r && x <= r, "{kind:?}: offset {x} beyond {r}");
                let k = (((x + r) / (2.0 * r)) * bins as f64) as usize;
                count[k.min(bins - 1)] += 1;
            }
            let chi2: f64 = (0..bins)
                .map(|k| {
                    let (a, b) = (-r + 2.0 * r * k as f64 / bins as f64, 2.0 * r / bins as f64);
                    let p: f64 = (0..100)
                        .map(|j| f.g(a + (j as f64 + 0.5) * b / 100.0) * b / 100.0)
                        .sum();
                    let e = p * n as f64;
                    (count[k] as f64 - e).powi(2) / e
                })
                .sum();
            // 39 degrees of freedom: the 1e-6 tail is near 95.
            assert!(chi2 < 95.0, "{kind:?} r {radius}: chi² {chi2}");
        }
    }
}

/// The pixel's own box puts the whole of a splat on its pixel; a wider filter spreads it
/// over its footprint with weights that integrate (over positions in the pixel) to 1.
#[test]
fn footprints_spread_splats_by_the_filter() {
    let mut got = Vec::new();
    Filter::default().footprint((3, 2), (0.99, 0.0), (8, 8), |p, w| got.push((p, w)));
    assert_eq!(got, vec![(2 * 8 + 3, 1.0)]);
    for kind in [FilterKind::Tent, FilterKind::Gaussian] {
        let f = Filter::new(kind, None);
        // Averaged over positions within pixel (10, 10) of a big image, the weights it
        // gives pixel (11, 10) are the filter's mass over that pixel's offsets.
        let (mut total, mut all) = (0.0f64, 0.0f64);
        let k = 64;
        for a in 0..k {
            for b in 0..k {
                let at = ((a as f32 + 0.5) / k as f32, (b as f32 + 0.5) / k as f32);
                f.footprint((10, 10), at, (32, 32), |p, w| {
                    all += w as f64;
                    if p == 10 * 32 + 11 {
                        total += w as f64;
                    }
                });
            }
        }
        let (all, total) = (all / (k * k) as f64, total / (k * k) as f64);
        assert!(
            (all - 1.0).abs() < 1e-3,
            "{kind:?}: mean total weight {all}"
        );
        let want: f64 = {
            let gx: f64 = (0..1000)
                .map(|j| f.g(-0.5 - (j as f64 + 0.5) / 1000.0) / 1000.0)
                .sum();
            let gy: f64 = (0..1000)
                .map(|j| f.g(0.5 - (j as f64 + 0.5) / 1000.0) / 1000.0)
                .sum();
            gx * gy
        };
        assert!((total - want).abs() < 1e-3, "{kind:?}: {total} vs {want}");
    }
}
