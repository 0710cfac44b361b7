//! `neumann bench`: scalar vs packet vs wide intersection throughput on synthetic scenes,
//! with a check that all layouts found the same hits. The criterion benchmarks
//! (`benches/intersect.rs`) use the same scenes and rays.

use std::time::Instant;

use glam::Vec3;
use neumann_kernels::{Accel, Geometry, Hit8, LANES, Ray, Ray8, RayBatch, wide::f32x8};
use rayon::prelude::*;

use crate::rng::Rng;
use crate::tracer::{Backend, Tracer};

/// Half the side of the cube the spheres live in.
pub const HALF: f32 = 10.0;

/// Rays per batch handed to a tracer (and per rayon task).
pub const BATCH: usize = 4096;

/// Which rays to trace.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RayKind {
    /// Primary rays of a pinhole camera, in scanline order (neighbours in a packet are close).
    Coherent,
    /// Random origins in the cube, uniformly random directions.
    Random,
}

/// Closest hit or any hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// Closest hit (t and primitive id), rays unbounded.
    Closest,
    /// Any hit (occlusion) on segments of random length, as shadow rays are.
    Any,
}

impl Kernel {
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Closest => "closest",
            Kernel::Any => "any",
        }
    }
}

impl RayKind {
    pub fn name(self) -> &'static str {
        match self {
            RayKind::Coherent => "coherent",
            RayKind::Random => "random",
        }
    }
}

/// `spheres` spheres, one per randomly chosen cell of a grid over the cube
/// `[-HALF, HALF]³` (radius a quarter of the cell), and `planes` planes: the first six are
/// the walls of a box just outside the cube, further ones tilted planes beyond it.
pub fn scene(spheres: usize, planes: usize, seed: u64) -> Geometry {
    let mut rng = Rng::stream(seed, 1, spheres as u64);
    let mut geo = Geometry::new();
    let g = (spheres as f64).cbrt().ceil().max(1.0) as usize;
    let g = if g * g * g < spheres { g + 1 } else { g };
    let cell = 2.0 * HALF / g as f32;
    let mut cells: Vec<usize> = (0..g * g * g).collect();
    for i in 0..spheres {
        let j = i + rng.below(cells.len() - i);
        cells.swap(i, j);
        let c = cells[i];
        let (x, y, z) = (c % g, (c / g) % g, c / (g * g));
        let jitter = |rng: &mut Rng, k: usize| -HALF + cell * (k as f32 + rng.range(0.3, 0.7));
        let centre = Vec3::new(
            jitter(&mut rng, x),
            jitter(&mut rng, y),
            jitter(&mut rng, z),
        );
        geo.push_sphere(centre, 0.25 * cell, Vec3::ZERO);
    }
    let wall = HALF + 1.0;
    for k in 0..planes {
        if k < 6 {
            let mut n = Vec3::ZERO;
            n[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
            geo.push_plane(-n * wall, n);
        } else {
            let n = random_dir(&mut rng);
            geo.push_plane(-n * (wall * 2.0), n);
        }
    }
    geo
}

fn random_dir(rng: &mut Rng) -> Vec3 {
    let z = rng.range(-1.0, 1.0);
    let phi = rng.range(0.0, std::f32::consts::TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// `n` rays of the given kind, cut into batches of [`BATCH`].
pub fn rays(kind: RayKind, kernel: Kernel, n: usize, seed: u64) -> Vec<RayBatch> {
    let mut rng = Rng::stream(seed, 2, kind as u64);
    let side = (n as f64).sqrt().ceil() as usize;
    let eye = Vec3::new(0.0, 0.0, -HALF - 0.5);
    let tan = (35f32).to_radians().tan();
    let all: Vec<Ray> = (0..n)
        .map(|i| {
            let (o, d) = match kind {
                RayKind::Random => (
                    Vec3::new(
                        rng.range(-HALF, HALF),
                        rng.range(-HALF, HALF),
                        rng.range(-HALF, HALF),
                    ),
                    random_dir(&mut rng),
                ),
                RayKind::Coherent => {
                    let (px, py) = (i % side, i / side);
                    let u = (2.0 * (px as f32 + 0.5) / side as f32 - 1.0) * tan;
                    let v = (1.0 - 2.0 * (py as f32 + 0.5) / side as f32) * tan;
                    (eye, Vec3::new(u, v, 1.0).normalize())
                }
            };
            let tmax = match kernel {
                Kernel::Closest => f32::INFINITY,
                Kernel::Any => rng.range(0.0, 2.0 * HALF),
            };
            Ray::new(o, d, 0.0, tmax)
        })
        .collect();
    all.chunks(BATCH)
        .map(|c| c.iter().copied().collect())
        .collect()
}

/// Output of one pass: a packet of hits (closest) or a byte of blocked bits (any) per
/// packet of each batch.
pub struct Output {
    pub hits: Vec<Vec<Hit8>>,
    pub blocked: Vec<Vec<u8>>,
    /// Rays in each batch.
    lens: Vec<usize>,
}

impl Output {
    pub fn for_batches(batches: &[RayBatch]) -> Self {
        Output {
            hits: batches
                .iter()
                .map(|b| vec![Hit8::none(&Ray8::EMPTY); b.num_packets()])
                .collect(),
            blocked: batches.iter().map(|b| vec![0; b.num_packets()]).collect(),
            lens: batches.iter().map(RayBatch::len).collect(),
        }
    }
}

impl Output {
    /// Rays that hit something (closest) or are blocked (any).
    fn count(&self, kernel: Kernel) -> usize {
        let mut n = 0;
        for (batch, &len) in self.lens.iter().enumerate() {
            for i in 0..len {
                let (k, l) = (i / LANES, i % LANES);
                n += match kernel {
                    Kernel::Closest => self.hits[batch][k].lane(l).is_hit() as usize,
                    Kernel::Any => (self.blocked[batch][k] >> l & 1) as usize,
                };
            }
        }
        n
    }
}

/// Traces every batch once on the calling thread (no pool hand-off: criterion times this
/// once per iteration, and a pass over 1 sphere takes only ~100 µs).
pub fn pass_on_this_thread(
    tracer: &dyn Tracer,
    kernel: Kernel,
    batches: &[RayBatch],
    out: &mut Output,
) {
    match kernel {
        Kernel::Closest => {
            for (b, h) in batches.iter().zip(&mut out.hits) {
                tracer.intersect(b, h);
            }
        }
        Kernel::Any => {
            for (b, h) in batches.iter().zip(&mut out.blocked) {
                tracer.occluded(b, h);
            }
        }
    }
}

/// Traces every batch once (in parallel on the current rayon pool).
pub fn pass(tracer: &dyn Tracer, kernel: Kernel, batches: &[RayBatch], out: &mut Output) {
    match kernel {
        Kernel::Closest => batches
            .par_iter()
            .zip(out.hits.par_iter_mut())
            .for_each(|(b, h)| tracer.intersect(b, h)),
        Kernel::Any => batches
            .par_iter()
            .zip(out.blocked.par_iter_mut())
            .for_each(|(b, h)| tracer.occluded(b, h)),
    }
}

/// Traces every batch `reps` times in one parallel region (so that thread start-up is
/// paid once per sample, not once per pass), into per-task scratch outputs.
pub fn timed_passes(tracer: &dyn Tracer, kernel: Kernel, batches: &[RayBatch], reps: usize) {
    let n = batches.len();
    (0..n * reps).into_par_iter().for_each_init(
        || {
            let packets = BATCH.div_ceil(LANES);
            (vec![Hit8::none(&Ray8::EMPTY); packets], vec![0u8; packets])
        },
        |(hits, blocked), i| {
            let b = &batches[i % n];
            match kernel {
                Kernel::Closest => tracer.intersect(b, hits),
                Kernel::Any => tracer.occluded(b, blocked),
            }
        },
    );
}

/// Whether two outputs agree: same primitive and bit-identical `t` for every closest hit,
/// the same bit for every occlusion query.
pub fn agree(kernel: Kernel, a: &Output, b: &Output) -> bool {
    let rays = |o: &Output, f: fn(&Hit8, u8, usize) -> (u32, u32)| -> Vec<(u32, u32)> {
        let mut v = Vec::new();
        for (batch, &len) in o.lens.iter().enumerate() {
            for i in 0..len {
                let (k, l) = (i / LANES, i % LANES);
                v.push(f(&o.hits[batch][k], o.blocked[batch][k], l));
            }
        }
        v
    };
    match kernel {
        Kernel::Closest => {
            let hit = |h: &Hit8, _: u8, l: usize| {
                let x = h.lane(l);
                (x.prim, x.t.to_bits())
            };
            rays(a, hit) == rays(b, hit)
        }
        Kernel::Any => {
            let bit = |_: &Hit8, b: u8, l: usize| ((b >> l & 1) as u32, 0);
            rays(a, bit) == rays(b, bit)
        }
    }
}

/// One row of the table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub kernel: &'static str,
    /// The sphere search used (`flat` or `bvh`; `auto` resolved).
    pub accel: &'static str,
    pub spheres: usize,
    pub planes: usize,
    pub rays: &'static str,
    pub threads: usize,
    pub scalar_mrays: f64,
    pub packet_mrays: f64,
    pub wide_mrays: f64,
    /// packet / scalar
    pub speedup: f64,
    /// wide / scalar
    pub wide_speedup: f64,
    /// Ray–primitive tests per second per thread in the packet layout, in billions.
    pub packet_gtests_per_core: f64,
    /// Fraction of rays that hit something (closest) or were blocked (any).
    pub hit_fraction: f64,
    pub agree: bool,
    /// Build time of the hierarchy, in milliseconds (0 for the flat list).
    pub build_ms: f64,
    /// Bytes of the hierarchy (nodes and leaf blocks) per sphere (0 for the flat list).
    pub bvh_bytes_per_sphere: f64,
}

/// Settings of one `bench` run.
#[derive(Clone, Debug)]
pub struct Settings {
    pub spheres: Vec<usize>,
    pub planes: usize,
    pub rays: RayKind,
    pub kernels: Vec<Kernel>,
    pub threads: usize,
    pub n_rays: usize,
    pub seed: u64,
}

/// Times scalar, packet and wide for one scene size and kernel. The three layouts are timed
/// in interleaved rounds (so that machine noise hits them alike) and the median round rate of
/// each is reported.
pub fn measure(
    s: &Settings,
    spheres: usize,
    kernel: Kernel,
    accel: Accel,
    budget: f64,
    pool: &rayon::ThreadPool,
) -> Row {
    let mut geo = scene(spheres, s.planes, s.seed);
    let t0 = Instant::now();
    let accel = geo.set_accel(accel);
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let bvh_bytes_per_sphere = geo.spheres().bvh().map_or(0.0, |b| {
        let st = b.stats();
        (st.node_bytes + st.leaf_bytes) as f64 / st.spheres as f64
    });
    let batches = rays(s.rays, kernel, s.n_rays, s.seed);
    let n: usize = batches.iter().map(RayBatch::len).sum();
    let layouts = [Backend::Scalar, Backend::Packet, Backend::Wide];
    let tracers: Vec<Box<dyn Tracer + '_>> = layouts.iter().map(|b| b.tracer(&geo)).collect();
    let mut outs: Vec<Output> = layouts
        .iter()
        .map(|_| Output::for_batches(&batches))
        .collect();
    // Warm-up pass doubles as the agreement check.
    let mut first = [0.0f64; 3];
    pool.install(|| {
        for (k, t) in tracers.iter().enumerate() {
            let t0 = Instant::now();
            pass(t.as_ref(), kernel, &batches, &mut outs[k]);
            first[k] = t0.elapsed().as_secs_f64();
        }
    });
    let ok = agree(kernel, &outs[0], &outs[1]) && agree(kernel, &outs[0], &outs[2]);
    let hit_fraction = outs[0].count(kernel) as f64 / n as f64;
    // Repeat passes so that one timed sample lasts at least ~20 ms.
    let reps: Vec<usize> = first
        .iter()
        .map(|&t| ((0.02 / t.max(1e-9)).ceil() as usize).max(1))
        .collect();
    let mut rates: [Vec<f64>; 3] = Default::default();
    let start = Instant::now();
    while rates[0].len() < 3 || start.elapsed().as_secs_f64() < budget {
        pool.install(|| {
            for (k, t) in tracers.iter().enumerate() {
                let t0 = Instant::now();
                timed_passes(t.as_ref(), kernel, &batches, reps[k]);
                rates[k].push((n * reps[k]) as f64 / t0.elapsed().as_secs_f64());
            }
        });
        if rates[0].len() >= 200 {
            break;
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2] / 1e6
    };
    let [mut a, mut b, mut c] = rates;
    let (scalar, packet, wide) = (med(&mut a), med(&mut b), med(&mut c));
    let prims = (geo.spheres().len() + geo.planes().len()) as f64;
    Row {
        kernel: kernel.name(),
        accel: accel.name(),
        spheres,
        planes: s.planes,
        rays: s.rays.name(),
        threads: s.threads,
        scalar_mrays: scalar,
        packet_mrays: packet,
        wide_mrays: wide,
        speedup: packet / scalar,
        wide_speedup: wide / scalar,
        packet_gtests_per_core: packet * prims / 1e3 / s.threads as f64,
        hit_fraction,
        agree: ok,
        build_ms: if accel == Accel::Bvh { build_ms } else { 0.0 },
        bvh_bytes_per_sphere,
    }
}

/// Version of the [`export`] format.
pub const EXPORT_VERSION: u32 = 1;

/// The closest-hit case of one scene size, for timing a peer renderer on the same spheres
/// and rays (`benches/embree/`). Little-endian: the bytes `NEUMANNR`, u32 version, u32
/// spheres, u32 rays; per sphere its centre and radius (4 × f32); per ray origin,
/// direction, tmin, tmax (8 × f32); per ray the reference's closest hit (i32 sphere id, -1
/// for none; f32 t). The scene has no planes: peers may have none.
pub fn export(spheres: usize, s: &Settings) -> Vec<u8> {
    let mut geo = scene(spheres, 0, s.seed);
    geo.set_accel(Accel::Auto);
    let batches = rays(s.rays, Kernel::Closest, s.n_rays, s.seed);
    let n: usize = batches.iter().map(RayBatch::len).sum();
    let mut out = Vec::with_capacity(20 + 16 * spheres + 40 * n);
    out.extend_from_slice(b"NEUMANNR");
    for v in [EXPORT_VERSION, spheres as u32, n as u32] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let f = |out: &mut Vec<u8>, xs: &[f32]| xs.iter().for_each(|x| out.extend(x.to_le_bytes()));
    let sp = geo.spheres();
    for i in 0..sp.len() {
        let c = sp.centre(i);
        f(&mut out, &[c.x, c.y, c.z, sp.radius(i)]);
    }
    let all: Vec<Ray> = batches.iter().flat_map(|b| b.iter()).collect();
    for r in &all {
        let (o, d) = (r.origin, r.dir);
        f(&mut out, &[o.x, o.y, o.z, d.x, d.y, d.z, r.tmin, r.tmax]);
    }
    for r in &all {
        let h = geo.intersect(r);
        let id = if h.is_hit() { h.prim as i32 } else { -1 };
        out.extend(id.to_le_bytes());
        f(&mut out, &[h.t]);
    }
    out
}

/// Peak rate of 8-wide fused multiply-adds on one core, in billions of f32x8 operations per
/// second: twelve independent chains, enough to cover the FMA latency on every current core.
pub fn peak_fma8_per_s() -> f64 {
    use std::hint::black_box;
    let m = black_box(f32x8::splat(0.999_999_9));
    let a = black_box(f32x8::splat(1e-7));
    let n = 4_000_000usize;
    let mut best = 0.0f64;
    for _ in 0..3 {
        let mut acc = black_box([f32x8::ONE; 12]);
        let t0 = Instant::now();
        for _ in 0..n {
            for x in acc.iter_mut() {
                *x = x.mul_add(m, a);
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        std::hint::black_box(acc);
        best = best.max((n * 12) as f64 / dt / 1e9);
    }
    best
}

/// Multiplies and FMAs per eight ray–sphere tests in the pre-test of the compact-sphere
/// kernel (6 for the cross product, 3 for its square, 1 for `Δ`); they need the FMA ports,
/// while its 3 subtractions, the sign-mask test and the loop can issue elsewhere. The
/// pre-test is all most (ray, sphere) pairs ever execute, so
/// `peak FMA rate × 8 / PRETEST_FMA_OPS` bounds the packet kernel's tests per second.
pub const PRETEST_FMA_OPS: f64 = 10.0;
