//! Criterion benchmarks of the intersection kernels: closest hit and any hit, scalar vs
//! packet vs wide, for 1..1024 spheres with and without the six box planes, coherent and
//! random rays. Throughput is in rays (criterion's `Throughput::Elements`).
//!
//! `cargo bench --bench intersect` runs everything (~10 min); filter with e.g.
//! `cargo bench --bench intersect -- 'closest/random/planes6/64'`.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use neumann::tools::bench::{Kernel, Output, RayKind, pass_on_this_thread, rays, scene};
use neumann::tracer::Backend;

const SPHERES: [usize; 7] = [1, 4, 9, 16, 64, 256, 1024];
const RAYS: usize = 1 << 14;

fn kernels(c: &mut Criterion) {
    for kernel in [Kernel::Closest, Kernel::Any] {
        for kind in [RayKind::Random, RayKind::Coherent] {
            for planes in [0, 6] {
                let name = format!("{}/{}/planes{planes}", kernel.name(), kind.name());
                let mut g = c.benchmark_group(name);
                g.throughput(Throughput::Elements(RAYS as u64));
                g.sample_size(10);
                g.warm_up_time(Duration::from_millis(300));
                g.measurement_time(Duration::from_millis(700));
                for &n in &SPHERES {
                    let geo = scene(n, planes, 1);
                    let batches = rays(kind, kernel, RAYS, 1);
                    let mut out = Output::for_batches(&batches);
                    for backend in [Backend::Scalar, Backend::Packet, Backend::Wide] {
                        let tracer = backend.tracer(&geo);
                        g.bench_with_input(BenchmarkId::new(backend.name(), n), &n, |b, _| {
                            b.iter(|| {
                                pass_on_this_thread(tracer.as_ref(), kernel, &batches, &mut out)
                            })
                        });
                    }
                }
                g.finish();
            }
        }
    }
}

criterion_group!(benches, kernels);
criterion_main!(benches);
