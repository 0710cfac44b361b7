//! Criterion benchmark of appending shadow rays made in SIMD lanes to a wave's ray batch:
//! 4096 packets of eight rays, each lane kept with probability 3/4 (as BDPT's lane joins
//! keep about three quarters), appended lane by lane with [`RayBatch::push`] for each kept
//! lane, or a packet at a time with [`RayBatch::push_lanes`] (one permute a field).
//! `cargo bench --bench batch`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use neumann::rng::Rng;
use neumann_kernels::{LANES, Ray, Ray8, RayBatch, Vec3};

fn append(c: &mut Criterion) {
    let mut rng = Rng::stream(4, 5, 6);
    let n = 4096;
    let v3 = |rng: &mut Rng| Vec3::new(rng.f32(), rng.f32(), rng.f32());
    let packets: Vec<(Ray8, u32)> = (0..n)
        .map(|_| {
            let rays: Vec<Ray> = (0..LANES)
                .map(|_| Ray::new(v3(&mut rng), v3(&mut rng).normalize(), 0.0, rng.f32()))
                .collect();
            let keep = (0..LANES).fold(0, |m, l| m | u32::from(rng.f32() < 0.75) << l);
            (Ray8::from_rays(&rays), keep)
        })
        .collect();
    let kept: u64 = packets.iter().map(|p| p.1.count_ones() as u64).sum();
    let mut g = c.benchmark_group("batch/append");
    g.throughput(Throughput::Elements(kept));
    let mut batch = RayBatch::new();
    g.bench_function(BenchmarkId::from_parameter("lane_by_lane"), |b| {
        b.iter(|| {
            batch.clear();
            for (p, keep) in &packets {
                let mut bits = *keep;
                while bits != 0 {
                    let l = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    batch.push(p.lane(l));
                }
            }
            black_box(&batch);
        })
    });
    g.bench_function(BenchmarkId::from_parameter("push_lanes"), |b| {
        b.iter(|| {
            batch.clear();
            for (p, keep) in &packets {
                batch.push_lanes(p, *keep);
            }
            black_box(&batch);
        })
    });
    g.finish();
}

criterion_group!(benches, append);
criterion_main!(benches);
