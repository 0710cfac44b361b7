//! Criterion benchmark of next-event light sampling: cornell.toml's lamp sampled from 4096
//! random points in the box, one at a time ([`Lights::sample_one`], the scalar backend's
//! way) and eight at a time in SIMD lanes ([`Lights::sample8`], the packet backend's), through
//! [`Lights::sample_each`] as both integrators call it. `cargo bench --bench light`.

use std::hint::black_box;
use std::path::Path;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3;
use neumann::light::Lights;
use neumann::rng::Rng;
use neumann::scene::Scene;

fn light_sampling(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml");
    let scene = Scene::load(&path).expect("shipped scene");
    let lights: &Lights = scene.lights();
    let mut rng = Rng::stream(1, 2, 3);
    let n = 4096;
    let queries: Vec<(usize, Vec3, [f32; 2])> = (0..n)
        .map(|_| {
            let x = Vec3::new(
                rng.f32() * 2.0 - 1.0,
                rng.f32() * 1.6,
                rng.f32() * 2.0 - 1.0,
            );
            (lights.choose_one(rng.f32()), x, [rng.f32(), rng.f32()])
        })
        .collect();
    let mut g = c.benchmark_group("light/sample");
    g.throughput(Throughput::Elements(n as u64));
    let (mut out, mut valid) = (Vec::new(), Vec::new());
    for (name, lanes) in [("one_at_a_time", false), ("eight_lanes", true)] {
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                lights.sample_each(n, lanes, |k| queries[k], &mut out, &mut valid);
                black_box((&out, &valid));
            })
        });
    }
    g.finish();
}

criterion_group!(benches, light_sampling);
criterion_main!(benches);
