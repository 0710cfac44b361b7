//! f32 precision of the kernels against exact (f64) intersections of the same f32 inputs.

mod common;

use common::Gen;
use glam::DVec3;
use neumann_kernels::{Geometry, Ray, Ray8, Vec3};

/// Exact ray–sphere intersection in f64 with the sphere as described (f64), the ray as
/// traced (f32 values, exact in f64).
fn exact_sphere(ray: &Ray, c: DVec3, r: f64) -> Option<f64> {
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    let f = o - c;
    let a = d.dot(d);
    let b = f.dot(d);
    let l = f - d * (b / a);
    let h = r * r - l.dot(l);
    if h < 0.0 {
        return None;
    }
    let q = -(b + (a * h).sqrt().copysign(b));
    let (t0, t1) = ((f.dot(f) - r * r) / q, q / a);
    let (tn, tf) = (t0.min(t1), t0.max(t1));
    let tmin = ray.tmin as f64;
    [tn, tf].into_iter().find(|&t| t > tmin)
}

fn exact_closest(spheres: &[(DVec3, f64)], ray: &Ray) -> Option<(f64, u32)> {
    spheres
        .iter()
        .enumerate()
        .filter_map(|(i, &(c, r))| exact_sphere(ray, c, r).map(|t| (t, i as u32)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The textbook f32 intersection (`C = f·f - r²` with `f = o - c`, discriminant `b² - aC`),
/// for comparison only.
fn textbook(ray: &Ray, c: Vec3, r: f32) -> Option<f32> {
    let f = ray.origin - c;
    let a = ray.dir.dot(ray.dir);
    let b = f.dot(ray.dir);
    let cc = f.dot(f) - r * r;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    [(-b - s) / a, (-b + s) / a]
        .into_iter()
        .find(|&t| t > ray.tmin)
}

/// smallpt's box: six radius-1e5 spheres whose surfaces near the box are the wall planes
/// x = 1, x = 99, y = 0, y = 81.6, z = 0, z = 170. Each sphere's centre lies 1e5 from its
/// wall on the side of the box, so the box is inside all six spheres and rays leave them.
/// Returns the geometry, the spheres as described (f64) and each wall plane as
/// (point, unit normal pointing out of the box).
/// Spheres as (centre, radius) and planes as (point, normal), in f64.
type Described = (Vec<(DVec3, f64)>, [(DVec3, DVec3); 6]);

fn smallpt_walls() -> (Geometry, Described) {
    let mut geo = Geometry::new();
    let hint = DVec3::new(50.0, 40.8, 81.6);
    let walls = [
        (
            DVec3::new(1e5 + 1.0, 40.8, 81.6),
            DVec3::new(1.0, 0.0, 0.0),
            -DVec3::X,
        ),
        (
            DVec3::new(-1e5 + 99.0, 40.8, 81.6),
            DVec3::new(99.0, 0.0, 0.0),
            DVec3::X,
        ),
        (
            DVec3::new(50.0, 40.8, 1e5),
            DVec3::new(0.0, 0.0, 0.0),
            -DVec3::Z,
        ),
        (
            DVec3::new(50.0, 40.8, -1e5 + 170.0),
            DVec3::new(0.0, 0.0, 170.0),
            DVec3::Z,
        ),
        (
            DVec3::new(50.0, 1e5, 81.6),
            DVec3::new(0.0, 0.0, 0.0),
            -DVec3::Y,
        ),
        (
            DVec3::new(50.0, -1e5 + 81.6, 81.6),
            DVec3::new(0.0, 81.6, 0.0),
            DVec3::Y,
        ),
    ];
    let mut planes = [(DVec3::ZERO, DVec3::ZERO); 6];
    let mut spheres = Vec::new();
    for (i, (c, p, n)) in walls.into_iter().enumerate() {
        geo.push_sphere_f64(c, 1e5, hint);
        spheres.push((c, 1e5));
        planes[i] = (p, n);
    }
    (geo, (spheres, planes))
}

#[test]
fn smallpt_walls_are_hit_within_1e3() {
    let (geo, (spheres, planes)) = smallpt_walls();
    // The same walls without anchors (as if the scene gave no useful hint): the
    // perpendicular-distance form alone, for comparison.
    let mut plain = Geometry::new();
    for &(c, r) in &spheres {
        plain.push_sphere_f64(c, r, DVec3::splat(1e30));
    }
    let (mut worst_plain, mut plain_wrong) = (0.0f64, 0);
    let mut g = Gen::new(7);
    let n = 200_000;
    let (mut worst, mut worst_textbook) = (0.0f64, 0.0f64);
    let mut sum_err = 0.0f64;
    let mut worst_ray = None;
    for i in 0..n {
        // Points anywhere inside the box, a quarter of them within 0.01 of some wall. The
        // walls are spheres, so near the edges they bulge up to 0.05 inward from the planes:
        // keep only points inside all six spheres (inside the box proper).
        let o = loop {
            let mut o = Vec3::new(g.range(1.0, 99.0), g.range(0.0, 81.6), g.range(0.0, 170.0));
            if i % 4 == 0 {
                let (p, nrm) = planes[g.below(6)];
                let along = (o.as_dvec3() - p).dot(nrm);
                o -= (nrm * (along + g.range(1e-4, 1e-2) as f64)).as_vec3();
            }
            if spheres
                .iter()
                .all(|&(c, r)| (o.as_dvec3() - c).length() < r)
            {
                break o;
            }
        };
        let ray = Ray::new(o, g.dir(), 0.0, f32::INFINITY);
        let (t_exact, prim) = exact_closest(&spheres, &ray).expect("inside a closed box");
        assert!(t_exact < 200.0, "a ray left the box: {ray:?}");
        // All three layouts (bit-identical, see agreement.rs) against the exact value.
        let hit = geo.intersect(&ray);
        let hit8 = geo.intersect8(&Ray8::from_rays(&[ray])).lane(0);
        let hitw = geo.intersect_wide(&ray);
        assert_eq!(hit, hit8);
        assert_eq!(hit, hitw);
        assert_eq!(hit.prim, prim, "wrong wall for {ray:?}");
        let err = (hit.t as f64 - t_exact).abs();
        sum_err += err;
        if err > worst {
            worst = err;
            worst_ray = Some(ray);
        }
        let hp = plain.intersect(&ray);
        if hp.prim == prim {
            worst_plain = worst_plain.max((hp.t as f64 - t_exact).abs());
        } else {
            plain_wrong += 1;
        }
        let i = prim as usize;
        if let Some(t) = textbook(&ray, geo.spheres().centre(i), geo.spheres().radius(i)) {
            worst_textbook = worst_textbook.max((t as f64 - t_exact).abs());
        }
    }
    println!(
        "smallpt walls, {n} rays: max |t - exact| = {worst:.2e} (mean {:.2e}), \
         without anchors {worst_plain:.2e} and {plain_wrong} wrong walls, textbook f32 {worst_textbook:.2e}; worst ray {worst_ray:?}",
        sum_err / n as f64
    );
    assert!(worst <= 1e-3, "max error {worst} for {worst_ray:?}");
    // The rays must be hard enough that the simpler forms fail on them, or the bound
    // above proves nothing about the anchors.
    assert!(
        worst_plain > 1.0 && plain_wrong > n / 100,
        "without anchors only {worst_plain} and {plain_wrong} wrong walls"
    );
    assert!(worst_textbook > 1.0, "textbook f32 only {worst_textbook}");
}

#[test]
fn perpendicular_rays_hit_walls_at_the_plane_distance() {
    // Along a wall's normal through the sphere's axis the sphere touches the wall plane,
    // so the analytic distance to the plane is the exact answer.
    let (geo, (spheres, planes)) = smallpt_walls();
    let mut g = Gen::new(8);
    let mut worst = 0.0f64;
    for _ in 0..20_000 {
        let i = g.below(6);
        let (p, nrm) = planes[i];
        let (c, r) = spheres[i];
        // A point inside the box on the axis of the sphere, which meets the wall at c + r n.
        let depth = g.range(1e-3, 80.0) as f64;
        let o = (c + nrm * (r - depth)).as_vec3();
        let hit = geo.intersect(&Ray::new(o, nrm.as_vec3(), 0.0, f32::INFINITY));
        assert_eq!(hit.prim, i as u32);
        let plane_dist = (p - o.as_dvec3()).dot(nrm);
        worst = worst.max((hit.t as f64 - plane_dist).abs());
    }
    println!("axis rays: max |t - plane distance| = {worst:.2e}");
    assert!(worst <= 1e-3, "{worst}");
}

#[test]
fn tiny_and_far_spheres_keep_relative_precision() {
    let mut g = Gen::new(9);
    let (mut worst_rel, mut worst_rim) = (0.0f64, 0.0f64);
    let (mut hits, mut rim) = (0, 0);
    for case in 0..20_000 {
        // A radius-1e-3 sphere seen from ~100 away; or a unit sphere 1e6 from the origin.
        let (offset, r, dist) = if case % 2 == 0 {
            (Vec3::ZERO, 1e-3f32, 100.0f32)
        } else {
            (g.dir() * 1e6, 1.0, 10.0)
        };
        let c = offset + g.in_box(1.0);
        let mut geo = Geometry::new();
        geo.push_sphere(c, r, offset);
        let (c64, r64) = (c.as_dvec3(), r as f64);
        let o = c + g.dir() * dist;
        // Aim at a random point of the visible cap.
        let target = c + g.dir() * r;
        let ray = Ray::new(o, (target - o).normalize(), 0.0, f32::INFINITY);
        let hit = geo.intersect(&ray);
        match exact_sphere(&ray, c64, r64) {
            Some(t) if hit.is_hit() => {
                hits += 1;
                worst_rel = worst_rel.max((hit.t as f64 - t).abs() / t);
            }
            None if !hit.is_hit() => {}
            // Hit in one, miss in the other: allowed only for a ray that grazes the rim,
            // where the line's distance from the centre is r to within f32 rounding.
            _ => {
                rim += 1;
                let (o64, d64) = (ray.origin.as_dvec3(), ray.dir.as_dvec3().normalize());
                let f = o64 - c64;
                let line_dist = (f - d64 * f.dot(d64)).length();
                worst_rim = worst_rim.max((line_dist - r64).abs() / r64);
            }
        }
    }
    println!(
        "tiny/far spheres: {hits} hits, max relative error {worst_rel:.2e}; {rim} rim \
         disagreements, all within {worst_rim:.1e} r of tangency"
    );
    assert!(hits > 15_000, "{hits}");
    assert!(worst_rel <= 1e-5, "{worst_rel}");
    // The f32 ray itself is only defined to about |o - c|·2^-24 ≈ 6e-6 = 6e-3 r at the tiny
    // sphere (origin 100 away, direction rounded to 24 bits), so no f32 method can resolve
    // tangency more finely; disagreements must be rare and that close to the rim.
    assert!(rim <= 20_000 / 100, "{rim} hit/miss disagreements");
    assert!(
        worst_rim <= 1e-2,
        "a disagreement {worst_rim} r away from tangency"
    );
}

#[test]
fn exact_precision_reference_is_consistent() {
    // The f64 reference itself: a ray through the centre of a unit sphere from distance 3.
    let ray = Ray::new(Vec3::new(0.0, 0.0, -3.0), Vec3::Z, 0.0, f32::INFINITY);
    let t = exact_sphere(&ray, DVec3::ZERO, 1.0).unwrap();
    assert!((t - 2.0).abs() < 1e-12);
}
