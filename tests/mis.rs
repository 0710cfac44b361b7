//! The BDPT weights of all strategies that can make a path sum to one, and each equals the
//! weight computed by brute force from the explicit per-vertex densities (Veach's formula),
//! for the power and balance heuristics and the paper's uniform weighting.

// Vertex indices are the point of these loops.
#![allow(clippy::needless_range_loop)]

use glam::{DVec3, Vec3};
use neumann::integrator::mis::{self, EmitterHit, End, MisMode, NextEvent, SubpathMis};
use neumann::lanes::W1;
use neumann::light::{LightDesc, Lights};
use neumann::material::{Fresnel, GaussianLobe, Material, Sampling};
use neumann::rng::Rng;

/// A path x0 (eye) .. xk (on the light): positions, normals, materials (None for the eye
/// and the light point).
struct Path {
    x: Vec<Vec3>,
    n: Vec<Vec3>,
    m: Vec<Option<Material>>,
}

fn random_dir(r: &mut Rng) -> Vec3 {
    let z = 2.0 * r.f32() - 1.0;
    let p = r.f32() * std::f32::consts::TAU;
    let s = (1.0 - z * z).sqrt();
    Vec3::new(s * p.cos(), s * p.sin(), z)
}

fn random_material(r: &mut Rng) -> Material {
    match r.below(5) {
        0 | 1 => Material::Diffuse {
            albedo: Vec3::splat(0.7),
        },
        2 => Material::Glossy {
            albedo: Vec3::splat(0.8),
            lobe: GaussianLobe::new((5.0 + 60.0 * r.f32()).to_radians()),
        },
        3 => Material::Mirror {
            reflectance: Vec3::ONE,
        },
        _ => Material::Glass {
            ior: 1.5,
            tint: Vec3::ONE,
            fresnel: Fresnel::Exact,
        },
    }
}

const IMAGE_AREA: f32 = 1.7;

/// Image-normalised camera density per steradian of a direction at angle θ to the view axis.
fn cam_pdf_w(cos: f32) -> f32 {
    1.0 / (IMAGE_AREA * cos * cos * cos)
}

struct Setup {
    path: Path,
    lights: Lights,
    forward: Vec3,
}

fn random_setup(r: &mut Rng, k: usize) -> Setup {
    // Vertices scattered in a box; the light a sphere somewhere else; the eye looks at x1.
    let mut x = vec![Vec3::new(0.0, 0.0, 5.0)];
    let mut n = vec![Vec3::ZERO];
    let mut m = vec![None];
    for _ in 1..k {
        x.push(
            Vec3::new(
                2.0 * r.f32() - 1.0,
                2.0 * r.f32() - 1.0,
                2.0 * r.f32() - 1.0,
            ) * 2.0,
        );
        n.push(random_dir(r));
        m.push(Some(random_material(r)));
    }
    let c = DVec3::new(0.0, 4.0, 0.0) + random_dir(r).as_dvec3();
    let radius = 0.2 + r.f32() as f64;
    let ln = random_dir(r);
    x.push((c + ln.as_dvec3() * radius).as_vec3());
    n.push(ln);
    m.push(None);
    let lights = Lights::new(
        &[
            LightDesc {
                // Lights that start subpaths from one face or from both.
                outward_only: r.f32() < 0.5,
                ..LightDesc::new(0, c, radius, Vec3::ONE)
            },
            LightDesc::new(1, DVec3::new(9.0, 0.0, 0.0), 1.0, Vec3::splat(3.0)),
        ],
        2,
    );
    let forward = (x[1] - x[0]).normalize();
    Setup {
        path: Path { x, n, m },
        lights,
        forward,
    }
}

fn is_delta(m: &Option<Material>) -> bool {
    m.as_ref().is_some_and(|m| m.is_delta())
}

/// Unit direction from `a` to `b`.
fn dir(a: Vec3, b: Vec3) -> Vec3 {
    (b - a).normalize()
}

/// |cos| at vertex `i` of the segment toward vertex `j`.
fn cosv(p: &Path, i: usize, j: usize) -> f32 {
    dir(p.x[i], p.x[j]).dot(p.n[i]).abs()
}

fn d2(p: &Path, i: usize, j: usize) -> f32 {
    (p.x[i] - p.x[j]).length_squared()
}

/// BSDF density at vertex i of the direction to `to`, the fixed direction pointing to `from`
/// (1 for delta vertices, which cancels between strategies sampling through them).
fn bsdf_pdf(p: &Path, i: usize, from: usize, to: usize) -> f32 {
    let m = p.m[i].as_ref().unwrap();
    if m.is_delta() {
        return 1.0;
    }
    m.pdf(
        dir(p.x[i], p.x[from]),
        dir(p.x[i], p.x[to]),
        p.n[i],
        Sampling::Importance,
    )
}

fn emission_pdf_w(s: &Setup, toward: usize) -> f32 {
    let p = &s.path;
    let k = p.x.len() - 1;
    let l = s.lights.get(0);
    let area = 1.0 / (4.0 * std::f32::consts::PI * (l.radius * l.radius) as f32);
    let solid = if s.lights.get(0).outward_only {
        std::f32::consts::PI
    } else {
        std::f32::consts::TAU
    };
    s.lights.get(0).pmf * area * cosv(p, k, toward) / solid
}

fn light_pdf(s: &Setup, x: Vec3, y: Vec3) -> f32 {
    s.lights.pdf::<W1>(0, x.into(), y.into())
}

fn area_pdf(s: &Setup) -> f32 {
    let l = s.lights.get(0);
    s.lights.get(0).pmf / (4.0 * std::f32::consts::PI * (l.radius * l.radius) as f32)
}

/// Brute-force density of strategy (s, t) for the path (Veach), or 0 if it cannot make it.
fn strategy_pdf(st: &Setup, s: usize, t: usize) -> f64 {
    let p = &st.path;
    let k = p.x.len() - 1;
    assert_eq!(s + t, k + 1);
    // Validity: connection ends must not be delta.
    if t >= 2 && s >= 1 && is_delta(&p.m[t - 1]) {
        return 0.0;
    }
    if s >= 2 && is_delta(&p.m[t]) {
        return 0.0;
    }
    let mut pdf = 1.0f64;
    // Camera side: x1 .. x_{t-1}.
    for i in 1..t {
        let fwd = if i == 1 {
            cam_pdf_w(dir(p.x[0], p.x[1]).dot(st.forward)) as f64 * cosv(p, 1, 0) as f64
                / d2(p, 0, 1) as f64
        } else {
            bsdf_pdf(p, i - 1, i - 2, i) as f64 * cosv(p, i, i - 1) as f64 / d2(p, i - 1, i) as f64
        };
        pdf *= fwd;
    }
    if s == 0 {
        return pdf;
    }
    if s == 1 && t >= 2 {
        // Next-event estimation from x_{t-1} picks x_k.
        let nee = light_pdf(st, p.x[k - 1], p.x[k]) as f64 * cosv(p, k, k - 1) as f64
            / d2(p, k - 1, k) as f64;
        return pdf * nee;
    }
    // Light side: x_k down to x_t.
    for i in (t..=k).rev() {
        let back = if i == k {
            area_pdf(st) as f64
        } else if i == k - 1 {
            emission_pdf_w(st, k - 1) as f64 / area_pdf(st) as f64 * cosv(p, i, i + 1) as f64
                / d2(p, i, i + 1) as f64
        } else {
            bsdf_pdf(p, i + 1, i + 2, i) as f64 * cosv(p, i, i + 1) as f64 / d2(p, i + 1, i) as f64
        };
        pdf *= back;
    }
    pdf
}

fn heuristic(m: MisMode, x: f64) -> f64 {
    match m {
        MisMode::Power => x * x,
        MisMode::Balance => x,
        MisMode::Uniform => (x > 0.0) as u8 as f64,
    }
}

/// Weights of every strategy by the recursive quantities, as the integrator computes them.
fn recursive_weights(st: &Setup, mode: MisMode) -> Vec<f64> {
    let p = &st.path;
    let k = p.x.len() - 1;
    // Camera subpath states at x1 .. x_{k}.
    let mut cam = vec![SubpathMis::<W1>::default(); k + 1];
    let mut c = SubpathMis::<W1>::camera(mode, cam_pdf_w(dir(p.x[0], p.x[1]).dot(st.forward)));
    for i in 1..=k {
        c.hit(mode, d2(p, i - 1, i), cosv(p, i, i - 1));
        cam[i] = c;
        if i < k {
            let delta = is_delta(&p.m[i]);
            c.scatter(
                mode,
                cosv(p, i, i + 1),
                (bsdf_pdf(p, i, i - 1, i + 1), bsdf_pdf(p, i, i + 1, i - 1)),
                delta,
            );
        }
    }
    // Light subpath states at x_{k-1} .. x1.
    let mut light = vec![SubpathMis::<W1>::default(); k + 1];
    if k >= 2 {
        let nee = light_pdf(st, p.x[k - 1], p.x[k]);
        let mut l = SubpathMis::<W1>::light_first_hit(
            mode,
            nee,
            emission_pdf_w(st, k - 1),
            [cosv(p, k, k - 1), cosv(p, k - 1, k)],
        );
        light[k - 1] = l;
        for i in (1..k - 1).rev() {
            let j = i + 1; // scatter at x_j toward x_i
            let delta = is_delta(&p.m[j]);
            l.scatter(
                mode,
                cosv(p, j, i),
                (bsdf_pdf(p, j, j + 1, i), bsdf_pdf(p, j, i, j + 1)),
                delta,
            );
            l.hit(mode, d2(p, j, i), cosv(p, i, j));
            light[i] = l;
        }
    }
    let mut w = vec![0.0; k + 1]; // indexed by s
    for s in 0..=k {
        let t = k + 1 - s;
        w[s] = if s == 0 {
            let direct = k == 1;
            let hit = EmitterHit::<W1> {
                direct,
                area_pdf: area_pdf(st),
                nee_pdf_w: if direct {
                    0.0
                } else {
                    light_pdf(st, p.x[k - 1], p.x[k])
                },
                cos_light: cosv(p, k, k - 1),
                dist2: d2(p, k - 1, k),
                emission_pdf_w: emission_pdf_w(st, k - 1),
            };
            mis::weight_emitter_hit(mode, &cam[k], &hit) as f64
        } else if s == 1 && t >= 2 {
            let z = k - 1;
            if is_delta(&p.m[z]) {
                0.0
            } else {
                let nee = NextEvent::<W1> {
                    nee_pdf_w: light_pdf(st, p.x[z], p.x[k]),
                    bsdf: End {
                        fwd: bsdf_pdf(p, z, z - 1, k),
                        rev: bsdf_pdf(p, z, k, z - 1),
                        cos: cosv(p, z, k),
                    },
                    emission_pdf_w: emission_pdf_w(st, z),
                    cos_light: cosv(p, k, z),
                };
                mis::weight_nee(mode, &cam[z], &nee) as f64
            }
        } else if t == 1 {
            let cw = cam_pdf_w(dir(p.x[0], p.x[1]).dot(st.forward));
            let (c1, dd) = (cosv(p, 1, 0), d2(p, 0, 1));
            if s == 1 {
                mis::weight_light_point_to_camera::<W1>(mode, cw, c1, dd, area_pdf(st)) as f64
            } else if is_delta(&p.m[1]) {
                0.0
            } else {
                let y = End {
                    fwd: 0.0,
                    rev: bsdf_pdf(p, 1, 0, 2),
                    cos: c1,
                };
                mis::weight_to_camera(mode, &light[1], cw, &y, dd) as f64
            }
        } else {
            // Join camera vertex z = x_{t-1} and light vertex y = x_t.
            let (z, y) = (t - 1, t);
            if is_delta(&p.m[z]) || is_delta(&p.m[y]) {
                0.0
            } else {
                let ze = End {
                    fwd: bsdf_pdf(p, z, z - 1, y),
                    rev: bsdf_pdf(p, z, y, z - 1),
                    cos: cosv(p, z, y),
                };
                let ye = End {
                    fwd: bsdf_pdf(p, y, y + 1, z),
                    rev: bsdf_pdf(p, y, z, y + 1),
                    cos: cosv(p, y, z),
                };
                mis::weight_connect(mode, (&cam[z], &ze), (&light[y], &ye), d2(p, z, y)) as f64
            }
        };
    }
    w
}

#[test]
fn weights_sum_to_one_and_match_brute_force() {
    let mut r = Rng::seeded(2024);
    let mut checked = 0;
    let mut worst_sum = 0.0f64;
    let mut worst_each = 0.0f64;
    for case in 0..20_000 {
        let k = 1 + case % 7; // 1..=7 segments
        let st = random_setup(&mut r, k);
        // Only paths that carry light (f > 0): at every non-delta vertex both neighbours on
        // the same side of the surface; no coincident vertices.
        let p = &st.path;
        if p.x.windows(2).any(|w| (w[0] - w[1]).length() < 1e-2) {
            continue;
        }
        let carries = (1..k).all(|i| {
            is_delta(&p.m[i])
                || (dir(p.x[i], p.x[i - 1]).dot(p.n[i]) * dir(p.x[i], p.x[i + 1]).dot(p.n[i]) > 0.0
                    && bsdf_pdf(p, i, i - 1, i + 1) > 0.0
                    && bsdf_pdf(p, i, i + 1, i - 1) > 0.0)
        });
        if !carries {
            continue;
        }
        for mode in [MisMode::Power, MisMode::Balance, MisMode::Uniform] {
            let rec = recursive_weights(&st, mode);
            let pdfs: Vec<f64> = (0..=k).map(|s| strategy_pdf(&st, s, k + 1 - s)).collect();
            let total: f64 = pdfs.iter().map(|&q| heuristic(mode, q)).sum();
            if !(total > 0.0 && total.is_finite()) {
                continue;
            }
            let sum: f64 = rec.iter().sum();
            worst_sum = worst_sum.max((sum - 1.0).abs());
            assert!(
                (sum - 1.0).abs() <= 1e-4,
                "case {case}, k = {k}, {mode:?}: weights {rec:?} sum to {sum}; pdfs {pdfs:?}"
            );
            for s in 0..=k {
                let brute = heuristic(mode, pdfs[s]) / total;
                worst_each = worst_each.max((rec[s] - brute).abs());
                assert!(
                    (rec[s] - brute).abs() <= 1e-4,
                    "case {case}, k = {k}, {mode:?}, s = {s}: recursive {} vs brute force {brute}",
                    rec[s]
                );
            }
            checked += 1;
        }
    }
    println!(
        "{checked} paths × heuristics: |Σw - 1| <= {worst_sum:.1e}, |w - w_brute| <= {worst_each:.1e}"
    );
    assert!(checked > 10_000, "{checked}");
}
