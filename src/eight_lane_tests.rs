//! Width 8 against width 1, lane by lane and bit for bit: the shading code (BSDFs, light
//! sampling, the camera, hit points) called on eight lanes gives in every lane what it
//! gives on that lane alone, and a wavefront tile gives what the reference gives for it.
//! CI runs these again in a build for plain x86-64, where every f32x8 operation is two
//! SSE operations.

use std::sync::atomic::AtomicBool;

use glam::Vec3;

use crate::integrator::PixelSampling;
use crate::integrator::bdpt::{self, BdptConfig};
use crate::integrator::mis::MisMode;
use crate::integrator::pt::{self, PtConfig};
use crate::integrator::{StrategyRecord, Tile, TileJob, TileSamples};
use crate::lanes::{F, I, Int, M, Mask, Real, V, V3, W1, W8};
use crate::material::{Sampling, Transport};
use crate::rng::Rng;
use crate::sampler::{Draws, Filter, FilterKind, Sampler, SamplerKind};
use crate::scene::Scene;
use crate::tracer::{PacketTracer, ScalarTracer, Tracer};

/// Every material kind, two glossy widths, a plane, and two lights of very different size
/// (the larger one big enough to put shading points inside it).
const SCENE: &str = r#"
[render]
width = 20
height = 14
spp = 2
max_depth = 7

[camera]
eye = [0.0, 1.0, 4.0]
look_at = [0.0, 0.6, 0.0]
fov = 50.0

[materials.matte]
type = "diffuse"
albedo = [0.7, 0.6, 0.5]

[materials.satin]
type = "glossy"
albedo = [0.8, 0.8, 0.7]
sigma = 25.0

[materials.polish]
type = "glossy"
albedo = [0.9, 0.7, 0.5]
sigma = 3.0

[materials.chrome]
type = "mirror"
reflectance = [0.95, 0.9, 0.9]

[materials.glass]
type = "glass"
ior = 1.5

[materials.lamp]
type = "diffuse"
albedo = [0.0, 0.0, 0.0]

[[plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "matte"

# A wall through the big light, its centre behind: in front, only its cap can be seen.
[[plane]]
point = [0.0, 0.0, -0.5]
normal = [0.0, 0.0, 1.0]
material = "matte"

[[sphere]]
centre = [-1.0, 0.4, 0.0]
radius = 0.4
material = "satin"

[[sphere]]
centre = [0.0, 0.4, -0.5]
radius = 0.4
material = "polish"

[[sphere]]
centre = [1.0, 0.4, 0.0]
radius = 0.4
material = "chrome"

[[sphere]]
centre = [0.2, 0.35, 0.9]
radius = 0.35
material = "glass"

[[sphere]]
centre = [0.5, 2.2, 0.5]
radius = 0.05
material = "lamp"
emission = [400.0, 380.0, 300.0]

[[sphere]]
centre = [-1.5, 1.8, -1.0]
radius = 0.6
material = "lamp"
emission = [3.0, 4.0, 5.0]
"#;

fn scene() -> Scene {
    Scene::parse(SCENE, "eight_lane_tests.toml").expect("the test scene parses")
}

fn unit(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 2.0 - 1.0;
        if (0.01..=1.0).contains(&v.length_squared()) {
            return v.normalize();
        }
    }
}

/// Eight lanes of `f(l)`.
fn v8(f: impl Fn(usize) -> Vec3) -> V<W8> {
    V3::new(
        F::<W8>::from_fn(|l| f(l).x),
        F::<W8>::from_fn(|l| f(l).y),
        F::<W8>::from_fn(|l| f(l).z),
    )
}

fn v1(v: Vec3) -> V<W1> {
    V3::new(v.x, v.y, v.z)
}

/// Asserts lane `l` of the eight-lane values equals the one-lane values, bit for bit.
struct Lane<'a> {
    l: usize,
    what: &'a str,
}

impl Lane<'_> {
    fn f(&self, name: &str, eight: F<W8>, one: f32) {
        assert_eq!(
            eight.lane(self.l).to_bits(),
            one.to_bits(),
            "{}: {name} in lane {} ({} vs {one})",
            self.what,
            self.l,
            eight.lane(self.l)
        );
    }

    fn v(&self, name: &str, eight: V<W8>, one: V<W1>) {
        self.f(name, eight.x, one.x);
        self.f(name, eight.y, one.y);
        self.f(name, eight.z, one.z);
    }

    fn m(&self, name: &str, eight: M<W8>, one: bool) {
        assert_eq!(
            eight.is_set(self.l),
            one,
            "{}: {name} in lane {}",
            self.what,
            self.l
        );
    }

    fn i(&self, name: &str, eight: I<W8>, one: i32) {
        assert_eq!(
            eight.lane(self.l),
            one,
            "{}: {name} in lane {}",
            self.what,
            self.l
        );
    }
}

/// Evaluating, and sampling (with each lane's own sample and vertex, of every sampler, some
/// lanes idle), every material kind in mixed lanes gives each lane what it gives alone, in
/// both sampling modes and both transport directions; the streams advance alike.
#[test]
fn eight_lane_bsdfs_match_one_lane() {
    let scene = scene();
    let kinds = scene.material_names().len() as i32;
    let mut rng = Rng::seeded(11);
    for round in 0..3000u64 {
        let ids: [i32; 8] = std::array::from_fn(|_| rng.below(kinds as usize) as i32);
        let wo: [Vec3; 8] = std::array::from_fn(|_| unit(&mut rng));
        let wi: [Vec3; 8] = std::array::from_fn(|_| unit(&mut rng));
        let n: [Vec3; 8] = std::array::from_fn(|_| unit(&mut rng));
        let live = rng.below(256) as u32 | 1;
        let sampling = [Sampling::Importance, Sampling::Uniform][round as usize % 2];
        let transport = [Transport::Radiance, Transport::Importance][round as usize / 2 % 2];
        let b8 = scene.bsdfs::<W8>(I::<W8>::from_fn(|l| ids[l]));
        let e8 = b8.eval(v8(|l| wo[l]), v8(|l| wi[l]), v8(|l| n[l]), sampling);
        let p8 = b8.pdf(v8(|l| wo[l]), v8(|l| wi[l]), v8(|l| n[l]), sampling);
        // Each lane its own sample (pixel, index) and vertex, of each sampler in turn.
        let sampler = Sampler::new(SamplerKind::ALL[round as usize % 3], round, 37);
        let coords: [(u64, u64); 8] = std::array::from_fn(|l| (round * 8 + l as u64, l as u64 * 5));
        let vertex: [i32; 8] = std::array::from_fn(|l| (round as i32 + l as i32 * 3) % 20);
        let mut r8 = Draws::<W8>::new(&sampler, |l| coords[l]);
        r8.set_vertex(I::<W8>::from_fn(|l| vertex[l]));
        let live8 = <M<W8> as Mask>::from_bitmask(live);
        let s8 = b8.sample(
            v8(|l| wo[l]),
            v8(|l| n[l]),
            &mut r8,
            live8,
            (sampling, transport),
        );
        let after8 = r8.extra(<M<W8> as Mask>::from_bool(true));
        for l in 0..8 {
            let at = Lane {
                l,
                what: &format!("round {round}, material {}", ids[l]),
            };
            let b1 = scene.bsdfs::<W1>(ids[l]);
            let e1 = b1.eval(v1(wo[l]), v1(wi[l]), v1(n[l]), sampling);
            at.v("f", e8.f, e1.f);
            at.f("pdf", e8.pdf, e1.pdf);
            at.f("rev_pdf", e8.rev_pdf, e1.rev_pdf);
            at.m("ok", e8.ok, e1.ok);
            at.f(
                "pdf()",
                p8,
                b1.pdf(v1(wo[l]), v1(wi[l]), v1(n[l]), sampling),
            );
            let mut r1 = Draws::<W1>::new(&sampler, |_| coords[l]);
            r1.set_vertex(vertex[l]);
            let s1 = b1.sample(
                v1(wo[l]),
                v1(n[l]),
                &mut r1,
                live & (1 << l) != 0,
                (sampling, transport),
            );
            at.m("sample ok", s8.ok, s1.ok);
            if live & (1 << l) != 0 {
                at.v("sample wi", s8.wi, s1.wi);
                at.v("sample weight", s8.weight, s1.weight);
                at.f("sample pdf", s8.pdf, s1.pdf);
                at.f("sample rev_pdf", s8.rev_pdf, s1.rev_pdf);
                at.m("sample delta", s8.delta, s1.delta);
            }
            at.f("the next number drawn", after8, r1.extra(true));
        }
    }
}

/// Choosing a light, sampling it from points outside and inside it, in front of the wall
/// that cuts the big one and on that wall, its density, its emission and the offset bound
/// of its points: each lane as alone.
#[test]
fn eight_lane_light_sampling_matches_one_lane() {
    let scene = scene();
    let lights = scene.lights();
    assert_eq!(lights.len(), 2);
    let big = lights.get(1);
    assert_eq!(big.cuts.len(), 1, "the wall cuts the big light");
    assert!(
        big.start_cut.is_some(),
        "light subpaths start on its cap (the tiles' test)"
    );
    let mut rng = Rng::seeded(5);
    let mut capped = 0;
    for round in 0..3000 {
        let x: [Vec3; 8] = std::array::from_fn(|l| match l % 4 {
            // Inside the big light.
            0 => big.centre.as_vec3() + unit(&mut rng) * (big.radius as f32 * 0.9 * rng.f32()),
            // Near the small one, or on the wall.
            1 if l < 4 => Vec3::new(0.5, 2.2, 0.5) + unit(&mut rng) * 0.2,
            1 => Vec3::new(rng.f32() * 4.0 - 2.0, rng.f32() * 2.5, -0.5),
            _ => Vec3::new(
                rng.f32() * 4.0 - 2.0,
                rng.f32() * 2.5,
                rng.f32() * 4.0 - 2.0,
            ),
        });
        let uc: [f32; 8] = std::array::from_fn(|_| rng.f32());
        let u: [[f32; 2]; 8] = std::array::from_fn(|_| [rng.f32(), rng.f32()]);
        let j8 = lights.choose::<W8>(F::<W8>::from_fn(|l| uc[l]));
        let x8 = v8(|l| x[l]);
        let u8 = [0, 1].map(|k| F::<W8>::from_fn(|l| u[l][k]));
        let s8 = lights.sample::<W8>(j8, x8, u8);
        let pdf8 = lights.pdf::<W8>(j8, x8, s8.point);
        let err8 = lights.point_errs::<W8>(j8, s8.point);
        let le8 = crate::light::emission::<W8>(lights, j8);
        for l in 0..8 {
            let at = Lane {
                l,
                what: &format!("round {round}"),
            };
            let j1 = lights.choose::<W1>(uc[l]);
            at.i("light", j8, j1);
            let s1 = lights.sample::<W1>(j1, v1(x[l]), u[l]);
            at.m("ok", s8.ok, s1.ok);
            at.v("point", s8.point, s1.point);
            at.v("normal", s8.normal, s1.normal);
            at.v("wi", s8.wi, s1.wi);
            at.f("pdf", s8.pdf, s1.pdf);
            at.v("emission", s8.emission, s1.emission);
            at.f("pdf()", pdf8, lights.pdf::<W1>(j1, v1(x[l]), s1.point));
            at.f("point_errs", err8, lights.point_errs::<W1>(j1, s1.point));
            at.v("emission()", le8, crate::light::emission::<W1>(lights, j1));
            let (_, h) = lights.cap_seen_from::<W1>(j1, x[l].as_dvec3().into());
            capped += (j1 == 1 && h > 0.0) as u32;
        }
    }
    assert!(capped > 1000, "{capped} lanes sampled the cap");
}

/// Camera rays, their density, and points seen by the camera (in view, behind it, beside
/// the image), each lane as alone.
#[test]
fn eight_lane_camera_matches_one_lane() {
    let scene = scene();
    let cam = scene.camera();
    let mut rng = Rng::seeded(9);
    for round in 0..2000 {
        let px: [f32; 8] = std::array::from_fn(|_| rng.f32() * cam.width as f32);
        let py: [f32; 8] = std::array::from_fn(|_| rng.f32() * cam.height as f32);
        let y: [Vec3; 8] = std::array::from_fn(|_| {
            Vec3::new(
                rng.f32() * 8.0 - 4.0,
                rng.f32() * 3.0,
                rng.f32() * 10.0 - 5.0,
            )
        });
        let n: [Vec3; 8] = std::array::from_fn(|_| unit(&mut rng));
        let err: [f32; 8] = std::array::from_fn(|_| rng.f32() * 1e-5);
        let (o8, d8, cos8) =
            cam.rays::<W8>(F::<W8>::from_fn(|l| px[l]), F::<W8>::from_fn(|l| py[l]));
        let pdf8 = cam.pdf_w::<W8>(cos8);
        // A filter's margin beyond the image's edge, in every other round.
        let margin = (round % 2) as f64 * 1.5;
        let seen8 = cam.see::<W8>(
            v8(|l| y[l]),
            v8(|l| n[l]),
            F::<W8>::from_fn(|l| err[l]),
            margin,
        );
        for l in 0..8 {
            let at = Lane {
                l,
                what: &format!("round {round}"),
            };
            let (o1, d1, cos1) = cam.rays::<W1>(px[l], py[l]);
            at.v("origin", o8, o1);
            at.v("direction", d8, d1);
            at.f("cos", cos8, cos1);
            at.f("pdf_w", pdf8, cam.pdf_w::<W1>(cos1));
            let seen1 = cam.see::<W1>(v1(y[l]), v1(n[l]), err[l], margin);
            at.m("seen", seen8.ok, seen1.ok);
            if seen1.ok {
                at.i("pixel x", seen8.raster.ix, seen1.raster.ix);
                at.i("pixel y", seen8.raster.iy, seen1.raster.iy);
                at.f("in pixel x", seen8.raster.fx, seen1.raster.fx);
                at.f("in pixel y", seen8.raster.fy, seen1.raster.fy);
                at.v("ray origin", seen8.ray.o, seen1.ray.o);
                at.v("ray direction", seen8.ray.d, seen1.ray.d);
                at.f("ray tmax", seen8.ray.tmax, seen1.ray.tmax);
                at.f("dist2", seen8.dist2, seen1.dist2);
                at.f("cos_cam", seen8.cos_cam, seen1.cos_cam);
                at.v("to_eye", seen8.to_eye, seen1.to_eye);
            }
        }
    }
}

/// The surface points of hits on spheres and the plane, eight rays at a time as one.
#[test]
fn eight_lane_hits_match_one_lane() {
    let scene = scene();
    let geo = scene.geometry();
    let mut rng = Rng::seeded(13);
    let eye = Vec3::new(0.0, 1.0, 4.0);
    let mut checked = 0;
    for _ in 0..2000 {
        let d: [Vec3; 8] = std::array::from_fn(|_| {
            // Downward: every ray meets the floor if nothing else.
            (Vec3::new(rng.f32() * 3.0 - 1.5, -0.1 - rng.f32() * 1.5, -4.0)).normalize()
        });
        let hit: [neumann_kernels::Hit; 8] = std::array::from_fn(|l| {
            geo.intersect(&neumann_kernels::Ray::new(eye, d[l], 0.0, f32::INFINITY))
        });
        if !hit.iter().all(neumann_kernels::Hit::is_hit) {
            continue;
        }
        let prim8 = I::<W8>::from_fn(|l| hit[l].prim as i32);
        let t8 = F::<W8>::from_fn(|l| hit[l].t);
        let s8 = scene.hits::<W8>(prim8, v8(|_| eye), v8(|l| d[l]), t8);
        for l in 0..8 {
            let at = Lane { l, what: "hit" };
            let s1 = scene.hits::<W1>(hit[l].prim as i32, v1(eye), v1(d[l]), hit[l].t);
            at.v("x", s8.x, s1.x);
            at.v("n", s8.n, s1.n);
            at.f("err", s8.err, s1.err);
            at.i("light", s8.light, s1.light);
            at.i("material", s8.material, s1.material);
        }
        checked += 1;
    }
    assert_eq!(checked, 2000, "every packet of eight rays hits");
}

/// Everything a tile's samples hold, the floats as bits; ray counts without the share of
/// full packets (which only packets have).
#[derive(Debug, PartialEq)]
struct TileBits {
    values: Vec<[u32; 3]>,
    splats: Vec<(u32, [u32; 3])>,
    rays: [u64; 4],
    light_paths: u64,
    records: usize,
}

fn tile_bits(t: &TileSamples) -> TileBits {
    let bits = |v: Vec3| v.to_array().map(f32::to_bits);
    let r = t.rays;
    TileBits {
        values: t.values.iter().map(|&v| bits(v)).collect(),
        splats: t.splats.iter().map(|s| (s.pixel, bits(s.value))).collect(),
        rays: [r.camera, r.bounce, r.shadow, r.light],
        light_paths: t.light_paths,
        records: t.records.len(),
    }
}

/// Strategy records grouped by the pixel of the strategy image they land on (a stable
/// sort: each pixel's in the order made, which is what its sum depends on).
fn by_target(t: &TileSamples) -> Vec<StrategyRecord> {
    let mut r = t.records.clone();
    r.sort_by_key(|r| (r.strategy, r.splat, r.target));
    r
}

/// Whole tiles (a full one and a ragged one at the image's corner) rendered by the
/// wavefront integrators on the packet tracer hold exactly what the references give on
/// the scalar tracer: path tracing with and without next-event estimation, light tracing,
/// BDPT under every MIS heuristic and both sampling modes, with strategy records; with
/// every sampler and filter.
#[test]
fn eight_lane_wavefront_tiles_match_the_reference() {
    let scene = scene();
    let (scalar, packet) = (
        ScalarTracer(scene.geometry()),
        PacketTracer(scene.geometry()),
    );
    let stop = AtomicBool::new(false);
    let tiles = [
        Tile {
            x0: 0,
            y0: 0,
            w: 16,
            h: 14,
        },
        Tile {
            x0: 16,
            y0: 0,
            w: 4,
            h: 14,
        },
    ];
    let pts = [
        PtConfig::default(),
        PtConfig {
            nee: false,
            sampling: Sampling::Uniform,
            ..PtConfig::default()
        },
    ];
    let bdpts = [
        BdptConfig {
            light_only: true,
            ..BdptConfig::default()
        },
        BdptConfig {
            record_strategies: true,
            ..BdptConfig::default()
        },
        BdptConfig {
            mis: MisMode::Balance,
            sampling: Sampling::Uniform,
            ..BdptConfig::default()
        },
        BdptConfig {
            mis: MisMode::Uniform,
            max_depth: 4,
            ..BdptConfig::default()
        },
    ];
    // Whether each configuration found some light: the comparisons are not of zeros.
    let (mut lit_pt, mut lit_bdpt) = ([false; 2], [false; 4]);
    // Every sampler, each with another filter.
    let samplings = [
        (SamplerKind::Independent, FilterKind::Box),
        (SamplerKind::Sobol, FilterKind::Tent),
        (SamplerKind::Stratified, FilterKind::Gaussian),
    ]
    .map(|(kind, filter)| PixelSampling {
        sampler: Sampler::new(kind, 77, 8),
        filter: Filter::new(filter, None),
    });
    for (tile, sampling) in tiles.into_iter().flat_map(|t| samplings.map(|s| (t, s))) {
        let job = |tracer: &'static str| TileJob {
            scene: &scene,
            tracer: if tracer == "scalar" {
                &scalar as &dyn Tracer
            } else {
                &packet
            },
            tile,
            first: 3,
            n: 5,
            sampling,
            stop: &stop,
        };
        let (mut want, mut got) = (TileSamples::default(), TileSamples::default());
        for (cfg, lit) in pts.iter().zip(&mut lit_pt) {
            pt::reference::render_tile(&job("scalar"), cfg, &mut want).expect("not stopped");
            pt::wavefront::render_tile(&job("packet"), cfg, &mut got).expect("not stopped");
            *lit |= want.values.iter().any(|v| *v != Vec3::ZERO);
            assert_eq!(
                tile_bits(&got),
                tile_bits(&want),
                "PT {cfg:?} {sampling:?} {tile:?}"
            );
        }
        for (cfg, lit) in bdpts.iter().zip(&mut lit_bdpt) {
            bdpt::reference::render_tile(&job("scalar"), cfg, &mut want).expect("not stopped");
            bdpt::wavefront::render_tile(&job("packet"), cfg, &mut got).expect("not stopped");
            *lit |= want.splats.iter().any(|s| s.value != Vec3::ZERO);
            assert_eq!(
                tile_bits(&got),
                tile_bits(&want),
                "{cfg:?} {sampling:?} {tile:?}"
            );
            assert_eq!(
                by_target(&got),
                by_target(&want),
                "{cfg:?} {sampling:?} {tile:?}"
            );
        }
    }
    assert_eq!((lit_pt, lit_bdpt), ([true; 2], [true; 4]));
}
