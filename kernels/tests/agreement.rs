//! Scalar, packet and wide kernels give the same answers, lane for lane, on random scenes
//! and adversarial rays, in full and partial packets.
//!
//! The three layouts evaluate the same IEEE operations in the same order (fused
//! multiply-adds exactly where the build fuses them), so beyond the required agreement
//! (same primitive, t within 1e-5 relative) they are expected to agree bit for bit; both
//! properties are asserted and the counts printed (`cargo test -- --nocapture`).

mod common;

use common::{Gen, random_ray, random_scene};
use neumann_kernels::{Accel, Geometry, Hit, LANES, Ray, Ray8, Vec3};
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

/// A scene of `n` spheres for the hierarchy: clustered and uniform centres, radii from tiny
/// to large, some spheres nested inside or overlapping others, some sharing a centre, and
/// (depending on the draw) huge walls and planes as in [`random_scene`].
fn many_sphere_scene(g: &mut Gen, n: usize) -> (Geometry, Vec3, f32) {
    let offset = if g.chance(0.2) {
        g.in_box(1.0) * g.pick(&[1e3, 1e5])
    } else {
        Vec3::ZERO
    };
    let half = g.pick(&[1.0, 100.0]);
    let mut geo = Geometry::new();
    let clusters: Vec<Vec3> = (0..1 + g.below(8)).map(|_| g.in_box(half)).collect();
    let mut placed: Vec<(Vec3, f32)> = Vec::with_capacity(n);
    let typical = half / (n as f32).cbrt();
    for _ in 0..n {
        let (c, r) = match g.below(12) {
            0 if !placed.is_empty() => {
                // Nested in, or overlapping, an earlier sphere; or sharing its centre.
                let (pc, pr) = placed[g.below(placed.len())];
                let c = if g.chance(0.3) {
                    pc
                } else {
                    pc + g.dir() * pr * g.range(0.0, 1.2)
                };
                (c, pr * g.pick(&[0.1, 0.5, 0.99, 1.0, 1.5]))
            }
            1 => (g.in_box(half), g.log(1e-5, 1e-3) * typical),
            2 => (g.in_box(half), g.log(1.0, 20.0) * typical),
            3 | 4 => {
                let k = clusters[g.below(clusters.len())];
                (k + g.in_box(0.05 * half), g.log(1e-3, 0.3) * typical)
            }
            _ => (g.in_box(half), g.log(0.05, 0.5) * typical),
        };
        placed.push((c, r));
    }
    if g.chance(0.3) {
        let d = g.dir();
        placed.push((d * (1e5 + half * 1.2), 1e5));
    }
    for (c, r) in placed {
        geo.push_sphere(c + offset, r, offset);
    }
    for _ in 0..g.pick(&[0, 1, 3]) {
        geo.push_plane(g.in_box(half) + offset, g.dir());
    }
    (geo, offset, half)
}

/// Hits and blocks the hierarchy found in each layout, against the flat scalar reference.
#[derive(Default, Debug)]
struct BvhTally {
    rays: usize,
    hits: usize,
    blocked: usize,
    differ: Vec<String>,
}

impl BvhTally {
    fn same(&mut self, what: &str, ray: &Ray, flat: Hit, bvh: Hit) {
        if (flat.prim != bvh.prim || flat.t.to_bits() != bvh.t.to_bits()) && self.differ.len() < 10
        {
            self.differ
                .push(format!("{what}: {ray:?}: flat {flat:?}, bvh {bvh:?}"));
        }
    }

    fn same_block(&mut self, what: &str, ray: &Ray, flat: bool, bvh: bool) {
        if flat != bvh && self.differ.len() < 10 {
            self.differ
                .push(format!("{what} occlusion: {ray:?}: flat {flat}, bvh {bvh}"));
        }
    }
}

/// A ray through (or grazing, or just missing) one of the six points where a sphere
/// touches its bounding box, the one place where a box with no margin beyond the sphere
/// could cut off a hit that rounding puts just outside the exact sphere.
fn box_touching_ray(g: &mut Gen, geo: &Geometry, half: f32) -> Ray {
    let i = g.below(geo.spheres().len());
    let (c, r) = (geo.spheres().centre(i), geo.spheres().radius(i));
    let mut axis = Vec3::ZERO;
    axis[g.below(3)] = g.pick(&[-1.0, 1.0]);
    let nudge = 1.0 + g.pick(&[0.0, 1e-7, -1e-7, 3e-7, -3e-7, 1e-6, -1e-6]);
    let x = c + axis * (r * nudge);
    let d = if g.chance(0.7) {
        // Tangent there: perpendicular to the axis, slightly tilted at times.
        let t = (g.dir() - axis * g.dir().dot(axis)).normalize_or(axis.any_orthogonal_vector());
        (t + axis * g.pick(&[0.0, 0.0, 1e-6, -1e-6, 1e-4])).normalize()
    } else {
        g.dir()
    };
    let dist = g.log(1e-4, 10.0) * half.max(r);
    Ray::new(x - d * dist, d, 0.0, f32::INFINITY)
}

/// Every layout's hierarchy query against the flat scalar answer, for `rays` rays of
/// `scene` in packets of every fill.
fn compare_bvh(g: &mut Gen, scene: (Geometry, Vec3, f32), rays: usize, tally: &mut BvhTally) {
    let (flat, offset, half) = scene;
    let mut tree = flat.clone();
    tree.set_accel(Accel::Bvh);
    let rays: Vec<Ray> = (0..rays)
        .map(|_| {
            if g.chance(0.3) && !flat.spheres().is_empty() {
                box_touching_ray(g, &flat, half)
            } else {
                random_ray(g, &flat, offset, half)
            }
        })
        .collect();
    for chunk in rays.chunks(1 + g.below(LANES)) {
        let packet = Ray8::from_rays(chunk);
        let (hits8, blocked8) = (
            tree.intersect8(&packet),
            tree.occluded8(&packet).to_bitmask(),
        );
        for (l, ray) in chunk.iter().enumerate() {
            let reference = flat.intersect(ray);
            let occ = flat.occluded(ray);
            tally.rays += 1;
            tally.hits += reference.is_hit() as usize;
            tally.blocked += occ as usize;
            tally.same("scalar", ray, reference, tree.intersect(ray));
            tally.same("packet", ray, reference, hits8.lane(l));
            tally.same("wide", ray, reference, tree.intersect_wide(ray));
            tally.same_block("scalar", ray, occ, tree.occluded(ray));
            tally.same_block("packet", ray, occ, blocked8 & (1 << l) != 0);
            tally.same_block("wide", ray, occ, tree.occluded_wide(ray));
        }
    }
}

#[test]
fn hierarchy_gives_the_flat_lists_answers_bit_for_bit() {
    let mut g = Gen::new(0x5eed_0b7f);
    let mut tally = BvhTally::default();
    // The small adversarial scenes of the flat test, each in a hierarchy...
    for _ in 0..4_000 {
        let scene = random_scene(&mut g);
        compare_bvh(&mut g, scene, 24, &mut tally);
    }
    // ...and scenes of 1 to 100 000 spheres.
    for (n, scenes, rays) in [
        (1, 200, 40),
        (2, 200, 40),
        (9, 200, 40),
        (100, 100, 200),
        (1_000, 30, 800),
        (10_000, 6, 4_000),
        (100_000, 1, 20_000),
    ] {
        for _ in 0..scenes {
            let scene = many_sphere_scene(&mut g, n);
            compare_bvh(&mut g, scene, rays, &mut tally);
        }
    }
    println!(
        "{} rays, {} hits, {} blocked",
        tally.rays, tally.hits, tally.blocked
    );
    assert!(tally.differ.is_empty(), "{}", tally.differ.join("\n"));
    assert!(tally.hits > tally.rays / 4 && tally.blocked > tally.rays / 4);
}
