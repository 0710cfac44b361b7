//! Scalar, packet and wide kernels give the same answers, lane for lane, on random scenes
//! and adversarial rays, in full and partial packets.
//!
//! The three layouts evaluate the same IEEE operations in the same order (fused
//! multiply-adds exactly where the build fuses them), so beyond the required agreement
//! (same primitive, t within 1e-5 relative) they are expected to agree bit for bit; both
//! properties are asserted and the counts printed (`cargo test -- --nocapture`).

mod common;

use common::{Gen, random_ray, random_scene};
use neumann_kernels::{Hit, LANES, Ray, Ray8};
use wide::f32x8;

#[derive(Default, Debug)]
struct Tally {
    cases: usize,
    hits: usize,
    bit_equal: usize,
    within_tol: usize,
    /// Different primitive, but both hits within 1e-5 relative of each other: a near-tie
    /// between two surfaces, where rounding may pick either.
    near_ties: usize,
    blocked: usize,
    occlusion_equal: usize,
    failures: Vec<String>,
}

fn close(a: f32, b: f32) -> bool {
    a == b || (a - b).abs() <= 1e-5 * a.abs().max(b.abs())
}

impl Tally {
    fn compare(&mut self, what: &str, ray: &Ray, reference: Hit, other: Hit) {
        self.cases += 1;
        if reference.is_hit() {
            self.hits += 1;
        }
        let same_bits = reference.prim == other.prim && reference.t.to_bits() == other.t.to_bits();
        if same_bits {
            self.bit_equal += 1;
        }
        if reference.prim == other.prim && (close(reference.t, other.t) || !reference.is_hit()) {
            self.within_tol += 1;
        } else if reference.is_hit() && other.is_hit() && close(reference.t, other.t) {
            self.near_ties += 1;
        } else if self.failures.len() < 10 {
            self.failures.push(format!(
                "{what}: {ray:?}: scalar {reference:?} vs {other:?}"
            ));
        }
    }
}

fn run(seed: u64, scenes: usize, rays_per_scene: usize) -> Tally {
    let mut g = Gen::new(seed);
    let mut tally = Tally::default();
    for _ in 0..scenes {
        let (geo, offset, half) = random_scene(&mut g);
        let rays: Vec<Ray> = (0..rays_per_scene)
            .map(|_| random_ray(&mut g, &geo, offset, half))
            .collect();
        // Packets of every fill level 1..=8, in a random mix.
        let mut i = 0;
        while i < rays.len() {
            let fill = if g.chance(0.5) {
                LANES
            } else {
                1 + g.below(LANES)
            };
            let chunk = &rays[i..(i + fill).min(rays.len())];
            let packet = Ray8::from_rays(chunk);
            let hits8 = geo.intersect8(&packet);
            let blocked8 = geo.occluded8(&packet).to_bitmask();
            for (l, ray) in chunk.iter().enumerate() {
                let reference = geo.intersect(ray);
                tally.compare("packet", ray, reference, hits8.lane(l));
                tally.compare("wide", ray, reference, geo.intersect_wide(ray));
                let occ = geo.occluded(ray);
                let occ8 = blocked8 & (1 << l) != 0;
                let occw = geo.occluded_wide(ray);
                tally.blocked += occ as usize;
                if occ == occ8 && occ == occw {
                    tally.occlusion_equal += 1;
                } else if tally.failures.len() < 10 {
                    tally.failures.push(format!(
                        "occlusion: {ray:?}: scalar {occ}, packet {occ8}, wide {occw}"
                    ));
                }
                // Occlusion must agree with the closest hit: blocked iff something is hit
                // in (tmin, tmax).
                if occ != reference.is_hit() && tally.failures.len() < 10 {
                    tally.failures.push(format!(
                        "occluded() = {occ} but intersect() = {reference:?} for {ray:?}"
                    ));
                }
            }
            // Inactive lanes never hit and are never blocked.
            assert_eq!(
                blocked8 >> chunk.len(),
                0,
                "an inactive lane reported blocked"
            );
            for l in chunk.len()..LANES {
                assert!(!hits8.lane(l).is_hit(), "an inactive lane reported a hit");
            }
            i += fill;
        }
    }
    tally
}

#[test]
fn packet_and_wide_agree_with_scalar_bit_for_bit() {
    // 20 000 scenes x 48 rays = 960 000 ray-scene cases, each compared twice
    // (packet and wide) plus three occlusion queries.
    let t = run(0x5eed_0001, 20_000, 48);
    println!("{t:#?}");
    assert!(
        t.failures.is_empty(),
        "disagreements:\n{}",
        t.failures.join("\n")
    );
    let rays = t.cases / 2;
    assert!(rays >= 100_000, "only {rays} cases");
    // The generator must actually produce hits and blocked rays, or the test proves little.
    assert!(t.hits > t.cases / 4, "too few hits: {}", t.hits);
    assert!(t.blocked > rays / 4, "too few blocked rays: {}", t.blocked);
    assert_eq!(t.occlusion_equal, rays);
    // Near-ties are allowed by the specification but none is expected, since the layouts
    // compute identical operations; and beyond the specification, every hit is bit-identical.
    assert!(t.near_ties <= t.cases / 10_000, "{} near-ties", t.near_ties);
    assert_eq!(
        t.bit_equal,
        t.cases,
        "{} of {} hits differ in some bit",
        t.cases - t.bit_equal,
        t.cases
    );
}

/// The `active` mask alone decides which lanes count: every lane holds a ray that (mostly)
/// hits, then arbitrary masks, gaps included, switch lanes off. Masked lanes must report
/// neither a hit nor a block; the others must still match the scalar answer.
#[test]
fn masked_lanes_are_ignored_whatever_ray_they_hold() {
    let mut g = Gen::new(0x5eed_0003);
    let mut masked_would_hit = 0;
    let mut masked_would_block = 0;
    for _ in 0..2_000 {
        let (geo, offset, half) = random_scene(&mut g);
        let rays: Vec<Ray> = (0..LANES)
            .map(|_| random_ray(&mut g, &geo, offset, half))
            .collect();
        let full = Ray8::from_rays(&rays);
        for mask in [
            g.below(256) as u32,
            0b1010_0110,
            0b0111_1110,
            0b1000_0001,
            0,
        ] {
            let mut p = full;
            let lanes: [f32; LANES] = std::array::from_fn(|l| {
                f32::from_bits(if mask & (1 << l) != 0 { u32::MAX } else { 0 })
            });
            p.active = f32x8::from(lanes);
            let h8 = geo.intersect8(&p);
            let b8 = geo.occluded8(&p).to_bitmask();
            for (l, ray) in rays.iter().enumerate() {
                if mask & (1 << l) != 0 {
                    let (a, b) = (h8.lane(l), geo.intersect(ray));
                    // Bits, not ==: a miss on a NaN interval reports t = NaN in both.
                    assert!(
                        a.prim == b.prim && a.t.to_bits() == b.t.to_bits(),
                        "mask {mask:#010b} lane {l}: {a:?} vs {b:?}"
                    );
                    assert_eq!(b8 & (1 << l) != 0, geo.occluded(ray), "mask {mask:#010b}");
                } else {
                    masked_would_hit += geo.intersect(ray).is_hit() as usize;
                    masked_would_block += geo.occluded(ray) as usize;
                    assert!(!h8.lane(l).is_hit(), "masked lane {l} hit ({mask:#010b})");
                    assert_eq!(b8 & (1 << l), 0, "masked lane {l} blocked ({mask:#010b})");
                }
            }
        }
    }
    // The property is only tested if masked lanes held rays that would have hit.
    assert!(masked_would_hit > 10_000, "{masked_would_hit}");
    assert!(masked_would_block > 10_000, "{masked_would_block}");
}
