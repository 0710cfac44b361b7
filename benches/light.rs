//! Criterion benchmark of next-event light sampling: cornell.toml's lamp sampled from 4096
//! random points in the box, by the one shading code at width one (the reference
//! integrators' way) and at width eight (the wavefront's). `cargo bench --bench light`.

use std::hint::black_box;
use std::path::Path;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use neumann::lanes::{F, I, Int, Lanes, V, W1, W8, lanes};
use neumann::light::Lights;
use neumann::rng::Rng;
use neumann::scene::Scene;

/// Samples the light from every point, `L::N` at a time; returns a checksum.
fn sample_all<L: Lanes>(lights: &Lights, points: &[[f32; 5]]) -> f32 {
    let mut sum = F::<L>::default();
    for chunk in points.chunks(L::N) {
        let q = |k: usize| move |l: usize| chunk[l.min(chunk.len() - 1)][k];
        let x: V<L> = neumann::lanes::V3::new(lanes::<L>(q(0)), lanes::<L>(q(1)), lanes::<L>(q(2)));
        let s = lights.sample::<L>(I::<L>::splat(0), x, [lanes::<L>(q(3)), lanes::<L>(q(4))]);
        sum += s.pdf;
    }
    (0..L::N).map(|l| neumann::lanes::Real::lane(sum, l)).sum()
}

fn light_sampling(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml");
    let scene = Scene::load(&path).expect("shipped scene");
    let lights: &Lights = scene.lights();
    let mut rng = Rng::stream(1, 2, 3);
    let n = 4096;
    let points: Vec<[f32; 5]> = (0..n)
        .map(|_| {
            [
                rng.f32() * 2.0 - 1.0,
                rng.f32() * 1.6,
                rng.f32() * 2.0 - 1.0,
                rng.f32(),
                rng.f32(),
            ]
        })
        .collect();
    let mut g = c.benchmark_group("light/sample");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(BenchmarkId::from_parameter("one_lane"), |b| {
        b.iter(|| black_box(sample_all::<W1>(lights, black_box(&points))))
    });
    g.bench_function(BenchmarkId::from_parameter("eight_lanes"), |b| {
        b.iter(|| black_box(sample_all::<W8>(lights, black_box(&points))))
    });
    g.finish();
}

criterion_group!(benches, light_sampling);
criterion_main!(benches);
