//! The documented edge-case semantics of the kernels, checked on all three layouts.

mod common;

use common::Gen;
use glam::DVec3;
use neumann_kernels::{Geometry, Hit, LANES, Ray, Ray8, RayBatch, Vec3, first_lanes};
use proptest::prelude::*;

/// Same primitive and the same bits of `t` (so NaN equals NaN).
fn same(a: Hit, b: Hit) -> bool {
    a.prim == b.prim && a.t.to_bits() == b.t.to_bits()
}

/// The closest hit from all three layouts, asserting they agree.
fn hit(geo: &Geometry, ray: &Ray) -> Hit {
    let h = geo.intersect(ray);
    let hw = geo.intersect_wide(ray);
    assert!(same(h, hw), "wide differs for {ray:?}: {h:?} vs {hw:?}");
    let h8 = geo.intersect8(&Ray8::from_rays(&[*ray; LANES]));
    for l in 0..LANES {
        assert!(same(h, h8.lane(l)), "packet lane {l} differs for {ray:?}");
    }
    let occ = geo.occluded(ray);
    assert_eq!(occ, geo.occluded_wide(ray));
    assert_eq!(
        geo.occluded8(&Ray8::from_rays(&[*ray; LANES])).to_bitmask(),
        if occ { 0xff } else { 0 }
    );
    assert_eq!(
        occ,
        h.is_hit(),
        "occluded() disagrees with intersect() for {ray:?}"
    );
    h
}

fn unit_sphere() -> Geometry {
    let mut geo = Geometry::new();
    geo.push_sphere(Vec3::ZERO, 1.0, Vec3::new(0.0, 0.0, -5.0));
    geo
}

#[test]
fn outside_ray_gets_the_entry_point() {
    let geo = unit_sphere();
    let h = hit(
        &geo,
        &Ray::new(Vec3::new(0.0, 0.0, -3.0), Vec3::Z, 0.0, f32::INFINITY),
    );
    assert_eq!((h.prim, h.t), (0, 2.0));
}

#[test]
fn ray_inside_a_sphere_gets_the_exit_point() {
    let geo = unit_sphere();
    let h = hit(
        &geo,
        &Ray::new(Vec3::new(0.0, 0.0, 0.5), Vec3::Z, 0.0, f32::INFINITY),
    );
    assert_eq!((h.prim, h.t), (0, 0.5));
    let h = hit(
        &geo,
        &Ray::new(Vec3::new(0.0, 0.0, 0.5), -Vec3::Z, 0.0, f32::INFINITY),
    );
    assert_eq!((h.prim, h.t), (0, 1.5));
}

#[test]
fn ray_leaving_from_the_surface_does_not_rehit_it() {
    let geo = unit_sphere();
    let mut g = Gen::new(1);
    for _ in 0..10_000 {
        let n = g.dir();
        let o = n; // on the surface, up to rounding
        let mut d = g.dir();
        if d.dot(n) < 0.0 {
            d = -d;
        }
        // An outgoing ray with the offset a renderer would use: tmin = 1e-4.
        let h = hit(&geo, &Ray::new(o, d, 1e-4, f32::INFINITY));
        assert!(!h.is_hit(), "{o:?} {d:?} re-hit at {}", h.t);
        // Going inward it hits the far side, at about 2 cos θ. The chord of a grazing ray is
        // ill-conditioned (a radial error δ of the origin moves it by ~δ/cos θ), so compare
        // with the exact chord of the f32 ray, away from grazing.
        let ray = Ray::new(o, -d, 1e-4, f32::INFINITY);
        let h = hit(&geo, &ray);
        let cos = d.dot(n);
        if cos > 1e-2 {
            let (o64, d64) = (o.as_dvec3(), (-d).as_dvec3());
            let b = o64.dot(d64);
            let disc = b * b - d64.dot(d64) * (o64.dot(o64) - 1.0);
            let exact = (-b + disc.sqrt()) / d64.dot(d64);
            assert!(
                (h.t as f64 - exact).abs() <= 1e-5,
                "{} vs {exact} for {ray:?}",
                h.t
            );
        }
    }
}

#[test]
fn bounds_are_strict_on_both_sides() {
    // A plane at z = 1 exactly and a unit sphere whose near point is at t = 2 exactly.
    let mut geo = Geometry::new();
    geo.push_plane(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z);
    let o = Vec3::ZERO;
    let up = |t: f32| f32::from_bits(t.to_bits() + 1);
    assert!(
        !hit(&geo, &Ray::new(o, Vec3::Z, 0.0, 1.0)).is_hit(),
        "t == tmax counts"
    );
    assert_eq!(hit(&geo, &Ray::new(o, Vec3::Z, 0.0, up(1.0))).t, 1.0);
    assert!(
        !hit(&geo, &Ray::new(o, Vec3::Z, 1.0, 5.0)).is_hit(),
        "t == tmin counts"
    );
    let geo = unit_sphere();
    let o = Vec3::new(0.0, 0.0, -3.0);
    assert!(!hit(&geo, &Ray::new(o, Vec3::Z, 0.0, 2.0)).is_hit());
    assert_eq!(hit(&geo, &Ray::new(o, Vec3::Z, 0.0, up(2.0))).t, 2.0);
    // With tmin at the entry point, the exit point is next.
    assert_eq!(hit(&geo, &Ray::new(o, Vec3::Z, 2.0, 10.0)).t, 4.0);
    // tmax = +inf is unbounded; an empty or inverted interval hits nothing.
    assert!(hit(&geo, &Ray::new(o, Vec3::Z, 0.0, f32::INFINITY)).is_hit());
    assert!(!hit(&geo, &Ray::new(o, Vec3::Z, 5.0, 1.0)).is_hit());
}

#[test]
fn rays_parallel_to_a_plane_never_hit_it() {
    let mut g = Gen::new(2);
    for _ in 0..20_000 {
        let n = g.dir();
        let mut geo = Geometry::new();
        geo.push_plane(g.in_box(10.0), n);
        // A direction in the plane, from an orthonormal basis (so n·d is a few ulp).
        let (t, b) = n.any_orthonormal_pair();
        let phi = g.range(0.0, std::f32::consts::TAU);
        let d = (t * phi.cos() + b * phi.sin()) * g.log(1e-3, 1e3);
        let o = g.in_box(10.0);
        let h = hit(&geo, &Ray::new(o, d, 0.0, f32::INFINITY));
        assert!(!h.is_hit(), "{n:?} {d:?} {} {h:?}", n.dot(d) / d.length());
        assert!(!hit(&geo, &Ray::new(o, d, 0.0, f32::MAX)).is_hit());
    }
    // Off parallel by more than the documented 2^-21 it does hit.
    let mut geo = Geometry::new();
    geo.push_plane(Vec3::ZERO, Vec3::Y);
    let d = Vec3::new(1.0, -1e-5, 0.0);
    let h = hit(&geo, &Ray::new(Vec3::Y, d, 0.0, f32::INFINITY));
    assert!((h.t - 1e5).abs() < 1.0, "{h:?}");
}

#[test]
fn broken_rays_never_hit_and_never_panic() {
    let mut geo = unit_sphere();
    geo.push_sphere_f64(DVec3::new(0.0, 1e5 + 2.0, 0.0), 1e5, DVec3::ZERO);
    geo.push_plane(Vec3::new(0.0, -2.0, 0.0), Vec3::Y);
    let bad = [0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
    let o = Vec3::new(0.0, 0.0, -3.0);
    for &x in &bad {
        for axis in 0..3 {
            let mut d = Vec3::Z;
            d[axis] = x;
            if x == 0.0 {
                d = Vec3::ZERO;
            }
            assert!(
                !hit(&geo, &Ray::new(o, d, 0.0, f32::INFINITY)).is_hit(),
                "dir {d:?}"
            );
            let mut o2 = o;
            if x != 0.0 {
                o2[axis] = x;
                assert!(!hit(&geo, &Ray::new(o2, Vec3::Z, 0.0, f32::INFINITY)).is_hit());
            }
        }
    }
    for (tmin, tmax) in [(f32::NAN, 10.0), (0.0, f32::NAN), (f32::NAN, f32::NAN)] {
        assert!(!hit(&geo, &Ray::new(o, Vec3::Z, tmin, tmax)).is_hit());
    }
}

#[test]
fn degenerate_primitives_are_never_hit() {
    let mut geo = Geometry::new();
    geo.push_sphere(Vec3::ZERO, 0.0, Vec3::ZERO);
    geo.push_sphere(Vec3::ZERO, -1.0, Vec3::ZERO);
    geo.push_sphere(Vec3::ZERO, f32::NAN, Vec3::ZERO);
    geo.push_plane(Vec3::ZERO, Vec3::ZERO);
    let mut g = Gen::new(3);
    for _ in 0..1000 {
        let o = g.in_box(5.0);
        assert!(!hit(&geo, &Ray::new(o, -o, 0.0, f32::INFINITY)).is_hit());
    }
}

#[test]
fn huge_and_tiny_spheres_are_hit_where_expected() {
    // A radius-1e6 sphere whose top is the plane y = 0 (the ground), and a radius-1e-4 sphere.
    let mut geo = Geometry::new();
    geo.push_sphere_f64(DVec3::new(0.0, -1e6, 0.0), 1e6, DVec3::new(0.0, 1.0, 0.0));
    geo.push_sphere(Vec3::new(0.0, 1.0, 0.0), 1e-4, Vec3::ZERO);
    let h = hit(
        &geo,
        &Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y, 0.0, f32::INFINITY),
    );
    assert_eq!(h.prim, 1);
    assert!((h.t - (4.0 - 1e-4)).abs() < 1e-6, "{h:?}");
    let h = hit(
        &geo,
        &Ray::new(Vec3::new(0.5, 5.0, 0.0), -Vec3::Y, 0.0, f32::INFINITY),
    );
    assert_eq!(h.prim, 0);
    // The ground at x = 0.5 sits 0.5²/2e6 below 0.
    assert!((h.t as f64 - (5.0 + 0.125e-6)).abs() < 1e-5, "{h:?}");
}

/// `push_lanes` with any pattern of kept lanes, mixed with `push`, builds the batch that
/// `push` alone builds from the kept rays: the same rays in the same order, the same
/// packets, and only their lanes active.
#[test]
fn push_lanes_appends_exactly_the_kept_lanes() {
    let mut g = Gen::new(11);
    for round in 0..300 {
        let mut got = RayBatch::new();
        let mut want = RayBatch::new();
        for _ in 0..(round % 12) {
            if g.range(0.0, 1.0) < 0.3 {
                let r = Ray::new(g.in_box(3.0), g.dir(), 0.0, g.range(0.1, 9.0));
                got.push(r);
                want.push(r);
                continue;
            }
            let rays: Vec<Ray> = (0..LANES)
                .map(|_| Ray::new(g.in_box(3.0), g.dir(), g.range(0.0, 0.1), 5.0))
                .collect();
            // Every pattern shows up, all and none included.
            let keep = (g.range(0.0, 256.0) as u32).min(255) | if round % 7 == 0 { !0 } else { 0 };
            got.push_lanes(&Ray8::from_rays(&rays), keep);
            for (l, r) in rays.iter().enumerate() {
                if keep & (1 << l) != 0 {
                    want.push(*r);
                }
            }
        }
        assert_eq!(got.len(), want.len(), "round {round}");
        assert_eq!(got.num_packets(), want.num_packets(), "round {round}");
        for k in 0..got.num_packets() {
            assert_eq!(
                got.packet(k).active_bits(),
                first_lanes(want.len() - k * LANES).to_bitmask(),
                "round {round} packet {k}"
            );
        }
        let (a, b): (Vec<Ray>, Vec<Ray>) = (got.iter().collect(), want.iter().collect());
        assert_eq!(a, b, "round {round}");
    }
}

#[test]
fn packets_of_every_fill_level_match_scalar() {
    let mut geo = Geometry::new();
    let mut g = Gen::new(4);
    for _ in 0..13 {
        geo.push_sphere(g.in_box(5.0), g.range(0.2, 1.0), Vec3::ZERO);
    }
    for _ in 0..3 {
        geo.push_plane(g.in_box(6.0), g.dir());
    }
    let rays: Vec<Ray> = (0..200)
        .map(|_| Ray::new(g.in_box(8.0), g.dir(), 0.0, f32::INFINITY))
        .collect();
    let batch: RayBatch = rays.iter().copied().collect();
    assert_eq!(batch.num_packets(), 25);
    for k in 0..batch.num_packets() {
        let p = batch.packet(k);
        let h8 = geo.intersect8(&p);
        for l in 0..LANES.min(rays.len() - k * LANES) {
            assert_eq!(batch.get(k * LANES + l), rays[k * LANES + l]);
            assert_eq!(h8.lane(l), geo.intersect(&rays[k * LANES + l]));
        }
    }
    for fill in 0..=LANES {
        let p = Ray8::from_rays(&rays[..fill]);
        assert_eq!(p.active.to_bitmask(), first_lanes(fill).to_bitmask());
        let h8 = geo.intersect8(&p);
        let b8 = geo.occluded8(&p).to_bitmask();
        #[allow(clippy::needless_range_loop)]
        for l in 0..LANES {
            if l < fill {
                assert_eq!(h8.lane(l), geo.intersect(&rays[l]));
                assert_eq!(b8 & (1 << l) != 0, geo.occluded(&rays[l]));
            } else {
                assert!(!h8.lane(l).is_hit());
                assert_eq!(b8 & (1 << l), 0);
            }
        }
    }
}

#[test]
fn ties_go_to_the_first_primitive_in_every_layout() {
    // Two coincident planes and two coincident spheres: the lower id wins.
    let mut geo = Geometry::new();
    geo.push_sphere(Vec3::new(0.0, 0.0, 5.0), 1.0, Vec3::ZERO);
    geo.push_sphere(Vec3::new(0.0, 0.0, 5.0), 1.0, Vec3::ZERO);
    geo.push_plane(Vec3::new(0.0, 0.0, 2.0), -Vec3::Z);
    geo.push_plane(Vec3::new(0.0, 0.0, 2.0), -Vec3::Z);
    let h = hit(&geo, &Ray::new(Vec3::ZERO, Vec3::Z, 0.0, f32::INFINITY));
    assert_eq!((h.prim, h.t), (2, 2.0));
    let h = hit(&geo, &Ray::new(Vec3::ZERO, Vec3::Z, 2.5, f32::INFINITY));
    assert_eq!((h.prim, h.t), (0, 4.0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Shrinking counterexamples for the seeded generator of agreement.rs: one small scene,
    /// one ray, any floats.
    #[test]
    fn proptest_layouts_agree(
        spheres in prop::collection::vec(((-50f32..50f32, -50f32..50f32, -50f32..50f32), 1e-3f32..30f32), 0..12),
        planes in prop::collection::vec(((-50f32..50f32, -50f32..50f32, -50f32..50f32), (-1f32..1f32, -1f32..1f32, -1f32..1f32)), 0..4),
        o in (-60f32..60f32, -60f32..60f32, -60f32..60f32),
        d in (-1f32..1f32, -1f32..1f32, -1f32..1f32),
        tmin in prop_oneof![Just(0f32), 0f32..1f32],
        tmax in prop_oneof![Just(f32::INFINITY), 0f32..100f32],
    ) {
        let mut geo = Geometry::new();
        for ((x, y, z), r) in spheres {
            geo.push_sphere(Vec3::new(x, y, z), r, Vec3::ZERO);
        }
        for ((x, y, z), (a, b, c)) in planes {
            geo.push_plane(Vec3::new(x, y, z), Vec3::new(a, b, c).normalize_or_zero());
        }
        let ray = Ray::new(Vec3::new(o.0, o.1, o.2), Vec3::new(d.0, d.1, d.2), tmin, tmax);
        let h = geo.intersect(&ray);
        prop_assert_eq!(h, geo.intersect_wide(&ray));
        prop_assert_eq!(h, geo.intersect8(&Ray8::from_rays(&[ray])).lane(0));
        prop_assert_eq!(geo.occluded(&ray), h.is_hit());
        prop_assert_eq!(geo.occluded_wide(&ray), h.is_hit());
        prop_assert_eq!(geo.occluded8(&Ray8::from_rays(&[ray])).to_bitmask() == 1, h.is_hit());
    }
}
