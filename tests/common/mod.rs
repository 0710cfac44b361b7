//! Shared helpers for the integration tests: rendering a scene file, statistics.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use neumann::film::Film;
use neumann::integrator::Method;
use neumann::integrator::mis::MisMode;
use neumann::integrator::pt::PtConfig;
use neumann::material::Material;
use neumann::render::{self, Budget, Job};
use neumann::sampler::{Filter, SamplerKind};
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

/// A diffuse plane of albedo `rho` under a sphere light of radius `r` and radiance `le`
/// whose centre is `d` above it, seen (8×8 pixels) through so narrow a field of view that
/// the irradiance is constant over the image to 1e-7: π L r²/d².
pub fn sphere_light_over_plane(rho: f64, le: f64, r: f64, d: f64) -> Scene {
    let src = format!(
        r#"
[camera]
eye = [0.0, 1.5, 4.0]
look_at = [0.0, 0.0, 0.0]
fov = 0.01
[materials.floor]
type = "diffuse"
albedo = [{rho}, {rho}, {rho}]
[materials.black]
type = "diffuse"
albedo = [0.0, 0.0, 0.0]
[[plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "floor"
[[sphere]]
centre = [0.0, {d}, 0.0]
radius = {r}
material = "black"
emission = [{le}, {le}, {le}]
"#
    );
    Scene::parse(&src, "irradiance.toml")
        .unwrap()
        .with_size(8, 8)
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
    pub sampler: SamplerKind,
    pub filter: Filter,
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
            sampler: SamplerKind::Independent,
            filter: Filter::default(),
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
            max_depth: o.max_depth.unwrap_or(scene.settings().max_depth),
            nee: o.nee,
            ..PtConfig::default()
        },
        mis: o.mis,
        strategies: None,
        sampler: o.sampler,
        filter: o.filter,
        range: None,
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
/// below 5 (a pool still below 5 joins the bin of smallest expectation, so no observation
/// is ever dropped). Returns (chi², degrees of freedom).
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
    if pool_o > 0.0 && pool_e < 1e-3 * n.sqrt() {
        // Samples landed where the density says almost nothing can: certainly wrong.
        return (f64::INFINITY, 1.0);
    }
    if pool_e >= 5.0 || pairs.is_empty() {
        pairs.push((pool_o, pool_e));
    } else if pool_o > 0.0 || pool_e > 0.0 {
        let smallest = pairs
            .iter_mut()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("not empty");
        smallest.0 += pool_o;
        smallest.1 += pool_e;
    }
    let chi2 = pairs.iter().map(|(o, e)| (o - e) * (o - e) / e).sum();
    (chi2, (pairs.len() as f64 - 1.0).max(1.0))
}

/// Pixels light tracing cannot render: some primary ray through them hits a specular surface
/// first (a pinhole cannot be connected to through a delta vertex), a glossy lobe narrower
/// than 10° (reachable in principle, but every light subpath would have to leave it toward
/// the pinhole: at these sample counts its estimate is dominated by rare spikes), or leaves
/// the scene (light subpaths never start at the background). Found by tracing a grid of
/// primary rays, four per pixel width, over the pixel filter's footprint (`radius` pixels
/// around the pixel's centre: ½ is the pixel itself).
pub fn lt_blind(scene: &Scene, radius: f32) -> Vec<bool> {
    let (w, h) = (scene.camera().width, scene.camera().height);
    let mut blind = vec![false; (w * h) as usize];
    let n = (8.0 * radius).ceil() as u32;
    for y in 0..h {
        for x in 0..w {
            for k in 0..n * n {
                let at = |i: u32| 0.5 - radius + 2.0 * radius * (i as f32 + 0.5) / n as f32;
                let (fx, fy) = (at(k % n), at(k / n));
                let (o, d) = scene.camera().ray(x as f32 + fx, y as f32 + fy);
                let hit = scene.geometry().intersect(&neumann::kernels::Ray::new(
                    o,
                    d,
                    0.0,
                    f32::INFINITY,
                ));
                let hard = hit.is_hit()
                    && match scene.material_of(hit.prim) {
                        Material::Glossy { lobe, .. } => lobe.sigma < 10f32.to_radians(),
                        m => m.is_delta(),
                    };
                if !hit.is_hit() || hard {
                    blind[(y * w + x) as usize] = true;
                }
            }
        }
    }
    blind
}

/// Per-block statistics of `k` independent renders over one region of the image: each
/// block's mean over the region's pixels in it, the standard error of that mean (spread
/// across renders / √k), and how many of its pixels the region holds (a block with none is
/// not to be compared).
#[derive(Clone, Debug)]
pub struct Blocks {
    pub mean: Vec<[f64; 3]>,
    pub se: Vec<[f64; 3]>,
    pub pixels: Vec<u32>,
}

/// [`Blocks`] of `b × b` pixels over each region of `regions` (a flag per pixel), from the
/// same `k` renders (seeds `o.seed .. o.seed + k`). Every render is checked for invalid
/// samples and NaN/inf pixels.
pub fn region_stats(scene: &Scene, o: Opts, k: u64, b: u32, regions: &[&[bool]]) -> Vec<Blocks> {
    let (w, h) = (scene.camera().width, scene.camera().height);
    let nb = ((w / b) * (h / b)) as usize;
    let block = |x: u32, y: u32| ((y / b) * (w / b) + x / b) as usize;
    let inside = |x: u32, y: u32| x < w / b * b && y < h / b * b;
    let pixels: Vec<Vec<u32>> = regions
        .iter()
        .map(|r| {
            let mut n = vec![0u32; nb];
            for y in 0..h {
                for x in 0..w {
                    if inside(x, y) && r[(y * w + x) as usize] {
                        n[block(x, y)] += 1;
                    }
                }
            }
            n
        })
        .collect();
    let mut sum = vec![vec![[0.0f64; 3]; nb]; regions.len()];
    let mut sum2 = sum.clone();
    for seed in 0..k {
        let f: Film = render(
            scene,
            Opts {
                seed: o.seed + seed,
                ..o
            },
        );
        assert_eq!(f.invalid, 0, "invalid samples");
        let rgb = f.rgb();
        assert!(rgb.iter().all(|v| v.is_finite()), "NaN/inf pixel");
        for (q, region) in regions.iter().enumerate() {
            let mut m = vec![[0.0f64; 3]; nb];
            for y in 0..h {
                for x in 0..w {
                    let (i, j) = ((y * w + x) as usize, block(x, y));
                    if inside(x, y) && region[i] {
                        for c in 0..3 {
                            m[j][c] += rgb[i * 3 + c] as f64 / pixels[q][j] as f64;
                        }
                    }
                }
            }
            for (j, m) in m.iter().enumerate() {
                for c in 0..3 {
                    sum[q][j][c] += m[c];
                    sum2[q][j][c] += m[c] * m[c];
                }
            }
        }
    }
    let kf = k as f64;
    (0..regions.len())
        .map(|q| {
            let mean: Vec<[f64; 3]> = sum[q].iter().map(|s| s.map(|v| v / kf)).collect();
            let se = sum2[q]
                .iter()
                .zip(&mean)
                .map(|(s2, m)| {
                    std::array::from_fn(|c| {
                        ((s2[c] / kf - m[c] * m[c]).max(0.0) * kf / (kf - 1.0) / kf).sqrt()
                    })
                })
                .collect();
            Blocks {
                mean,
                se,
                pixels: pixels[q].clone(),
            }
        })
        .collect()
}

/// Every pixel of `scene`'s image, as a region.
pub fn all_pixels(scene: &Scene) -> Vec<bool> {
    vec![true; (scene.camera().width * scene.camera().height) as usize]
}

/// The pixels light tracing can render ([`lt_blind`]'s complement), as a region.
pub fn lt_visible(scene: &Scene, radius: f32) -> Vec<bool> {
    lt_blind(scene, radius).into_iter().map(|b| !b).collect()
}

/// How far apart two estimates are, in standard errors of their difference.
pub fn z(a: f64, ea: f64, b: f64, eb: f64) -> f64 {
    (a - b).abs() / (ea * ea + eb * eb).sqrt().max(1e-12)
}
