//! Criterion benchmarks of whole renders: samples per second at 256×192 on 2 threads, for
//! smallpt.toml with `--nee off` (the estimator smallpt itself uses), smallpt.toml and
//! cornell.toml with NEE, spheres.toml (48 spheres of all four materials, two small lights)
//! and many.toml (1024 spheres), on the scalar and packet backends; and cornell.toml by BDPT
//! (at 16 spp: two passes) and by light tracing. `cargo bench --bench render`.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use neumann::integrator::Method;
use neumann::integrator::pt::PtConfig;
use neumann::render::{Budget, Job, render};
use neumann::scene::Scene;
use neumann::tracer::Backend;

fn renders(c: &mut Criterion) {
    let (w, h) = (256, 192);
    for (file, method, nee, spp) in [
        ("smallpt.toml", Method::Pt, false, 16),
        ("smallpt.toml", Method::Pt, true, 16),
        ("cornell.toml", Method::Pt, true, 16),
        ("spheres.toml", Method::Pt, true, 16),
        ("many.toml", Method::Pt, true, 2),
        ("cornell.toml", Method::Bdpt, true, 16),
        ("cornell.toml", Method::Lt, true, 8),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(file);
        let scene = Scene::load(&path).expect("shipped scene").with_size(w, h);
        let name = format!(
            "render/{}{}{}",
            file.trim_end_matches(".toml"),
            if nee { "" } else { "-nee-off" },
            match method {
                Method::Pt => "",
                Method::Lt => "-lt",
                Method::Bdpt => "-bdpt",
            }
        );
        let mut g = c.benchmark_group(name);
        g.throughput(Throughput::Elements((w * h * spp) as u64));
        g.sample_size(10);
        g.warm_up_time(Duration::from_millis(500));
        g.measurement_time(Duration::from_secs(3));
        for backend in [Backend::Scalar, Backend::Packet] {
            let job = Job {
                method,
                ..Job::pt(
                    backend,
                    2,
                    1,
                    Budget::Spp(spp),
                    PtConfig {
                        max_depth: scene.settings().max_depth,
                        nee,
                        ..PtConfig::default()
                    },
                )
            };
            let stop = AtomicBool::new(false);
            g.bench_with_input(BenchmarkId::new(backend.name(), spp), &spp, |b, _| {
                b.iter(|| render(&scene, &job, &stop, &|_, _| {}).expect("render"))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, renders);
criterion_main!(benches);
