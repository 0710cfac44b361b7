//! Renders split by sample range: shards merged in any order make the single render's
//! film, and merges refuse what does not fit, naming the files.

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use common::scene_path;
use neumann::film::Film;
use neumann::integrator::Method;
use neumann::integrator::pt::PtConfig;
use neumann::partial::{Header, Partial};
use neumann::render::{self, Budget, Job};
use neumann::scene::Scene;
use neumann::tools::merge;
use neumann::tracer::Backend;

const SPP: u32 = 14;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("neumann-shards-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn job(method: Method, range: Option<std::ops::Range<u32>>) -> Job {
    Job {
        method,
        range,
        ..Job::pt(
            Backend::Packet,
            2,
            5,
            Budget::Spp(SPP),
            PtConfig {
                max_depth: 6,
                ..PtConfig::default()
            },
        )
    }
}

/// Renders samples `range` of cornell.toml (24×18) with `method` into a partial film at
/// `path`.
fn shard(method: Method, range: std::ops::Range<u32>, path: &Path) {
    let src = std::fs::read(scene_path("cornell.toml")).unwrap();
    let scene = Scene::load(&scene_path("cornell.toml"))
        .unwrap()
        .with_size(24, 18);
    let j = job(method, Some(range));
    let out = render::render(&scene, &j, &AtomicBool::new(false), &|_, _| {}).unwrap();
    let header = Header::of(&src, &j, &out.film).unwrap();
    std::fs::write(
        path,
        Partial {
            header,
            film: out.film,
        }
        .encode(),
    )
    .unwrap();
}

fn single(method: Method) -> Film {
    let scene = Scene::load(&scene_path("cornell.toml"))
        .unwrap()
        .with_size(24, 18);
    let j = job(method, None);
    render::render(&scene, &j, &AtomicBool::new(false), &|_, _| {})
        .unwrap()
        .film
}

/// The largest relative difference between two films' pixel means (and whether the
/// means are bit-identical).
fn worst(a: &Film, b: &Film) -> (f64, bool) {
    let (mut w, mut same) = (0.0f64, true);
    for i in 0..a.len() {
        let (x, y) = (a.mean(i), b.mean(i));
        same &= x == y;
        for c in 0..3 {
            let d = (x[c] - y[c]).abs() / y[c].abs().max(1e-300);
            if x[c] != y[c] {
                w = w.max(d);
            }
        }
        assert_eq!(a.count(i), b.count(i), "pixel {i}: sample counts");
    }
    (w, same)
}

/// 1, 2, 3 and 7 shards of PT, LT and BDPT renders, merged in several orders, make the
/// single render's film within 1e-12 relative per pixel. (Not bit for bit in general: the
/// merge adds each shard's f64 sums, the single render each sample in turn.)
#[test]
fn shards_merged_in_any_order_make_the_single_render() {
    let d = dir("orders");
    for method in [Method::Pt, Method::Lt, Method::Bdpt] {
        let whole = single(method);
        for n in [1u32, 2, 3, 7] {
            let files: Vec<PathBuf> = (0..n)
                .map(|i| {
                    let p = d.join(format!("{}-{n}-{i}.nfilm", method.name()));
                    let at = |k: u32| k * SPP / n;
                    shard(method, at(i)..at(i + 1), &p);
                    p
                })
                .collect();
            let orders: Vec<Vec<usize>> = vec![
                (0..n as usize).collect(),
                (0..n as usize).rev().collect(),
                (0..n as usize).map(|k| (k * 3 + 1) % n as usize).collect(),
            ];
            for order in orders {
                let mut o = order.clone();
                o.sort();
                o.dedup();
                if o.len() != n as usize {
                    continue;
                }
                let list: Vec<PathBuf> = order.iter().map(|&k| files[k].clone()).collect();
                let m = merge::merge(&list, false).unwrap();
                assert!(m.missing.is_empty());
                let (w, same) = worst(&m.film, &whole);
                println!(
                    "{} {n} shards, order {order:?}: worst relative {w:.1e}, bit-identical {same}",
                    method.name()
                );
                assert!(w <= 1e-12, "{}: {n} shards differ by {w}", method.name());
                assert_eq!(m.film.light_paths, whole.light_paths);
            }
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

/// A merge refuses, naming the files: another scene, other settings, overlapping ranges,
/// a gap (unless allowed, when it reports the missing samples), a truncated or corrupted
/// file, another version.
#[test]
fn merges_refuse_what_does_not_fit_and_name_the_files() {
    let d = dir("refuse");
    let (a, b, c) = (d.join("a.nfilm"), d.join("b.nfilm"), d.join("c.nfilm"));
    shard(Method::Pt, 0..7, &a);
    shard(Method::Pt, 7..14, &b);
    shard(Method::Pt, 5..9, &c);
    let err = |files: &[&PathBuf], allow: bool| {
        let list: Vec<PathBuf> = files.iter().map(|p| p.to_path_buf()).collect();
        match merge::merge(&list, allow) {
            Ok(_) => String::from("merged"),
            Err(e) => format!("{e:#}"),
        }
    };
    let name = |p: &PathBuf| p.display().to_string();
    assert_eq!(err(&[&a, &b], false), "merged");
    let e = err(&[&a, &c], false);
    assert!(
        e.contains("overlaps") && e.contains(&name(&a)) && e.contains(&name(&c)),
        "{e}"
    );
    let e = err(&[&a], false);
    assert_eq!(
        e, "merged",
        "a prefix of the samples is a valid staged merge"
    );
    // A gap between ranges.
    let late = d.join("late.nfilm");
    shard(Method::Pt, 10..14, &late);
    let e = err(&[&a, &late], false);
    assert!(e.contains("7..10") && e.contains("--allow-gaps"), "{e}");
    let m = merge::merge(&[a.clone(), late.clone()], true).unwrap();
    assert_eq!(m.missing, vec![7..10]);
    assert!(m.header.is_none());
    // Other settings: the seed.
    let seeded = d.join("seeded.nfilm");
    let mut p = Partial::read(&b).unwrap();
    p.header.settings.seed += 1;
    std::fs::write(&seeded, p.encode()).unwrap();
    let e = err(&[&a, &seeded], false);
    assert!(
        e.contains("different settings") && e.contains("seed") && e.contains(&name(&seeded)),
        "{e}"
    );
    // Another scene.
    let other = d.join("other.nfilm");
    let mut p = Partial::read(&b).unwrap();
    p.header.scene = "0123456789abcdef".into();
    std::fs::write(&other, p.encode()).unwrap();
    let e = err(&[&a, &other], false);
    assert!(
        e.contains("different scenes") && e.contains(&name(&other)),
        "{e}"
    );
    // Truncated, corrupted, another version.
    let bytes = std::fs::read(&b).unwrap();
    let bad = d.join("bad.nfilm");
    for (what, damaged, needle) in [
        (
            "truncated",
            bytes[..bytes.len() - 100].to_vec(),
            "truncated",
        ),
        (
            "corrupted",
            {
                let mut v = bytes.clone();
                let k = v.len() / 2;
                v[k] ^= 0x10;
                v
            },
            "checksum",
        ),
        (
            "version",
            {
                let mut v = bytes.clone();
                v[16] = 9;
                v
            },
            "version 9",
        ),
        (
            "not a film",
            b"P6\n1 1\n255\n...".to_vec(),
            "not a neumann partial film",
        ),
    ] {
        std::fs::write(&bad, &damaged).unwrap();
        let e = err(&[&a, &bad], false);
        assert!(e.contains(needle) && e.contains(&name(&bad)), "{what}: {e}");
    }
    std::fs::remove_dir_all(&d).ok();
}

/// 100 random corruptions of a partial film (flipped bits, overwritten runs, cuts,
/// extensions) are refused, and none panics.
#[test]
fn random_corruptions_are_refused_without_a_panic() {
    let d = dir("fuzz");
    let f = d.join("f.nfilm");
    shard(Method::Bdpt, 0..3, &f);
    let bytes = std::fs::read(&f).unwrap();
    assert!(Partial::decode(&bytes, "f").is_ok());
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut next = |n: usize| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % n as u64) as usize
    };
    for round in 0..100 {
        let mut v = bytes.clone();
        match round % 4 {
            0 => {
                let k = next(v.len());
                v[k] ^= 1 << next(8);
            }
            1 => {
                let (k, len) = (next(v.len()), 1 + next(64));
                for b in v.iter_mut().skip(k).take(len) {
                    *b = next(256) as u8;
                }
            }
            2 => v.truncate(next(v.len())),
            _ => v.extend((0..1 + next(100)).map(|_| next(256) as u8)),
        }
        if v == bytes {
            continue;
        }
        let r = std::panic::catch_unwind(|| Partial::decode(&v, "damaged").map(|_| ()));
        match r {
            Ok(Err(_)) => {}
            Ok(Ok(())) => panic!("round {round}: a damaged film was accepted"),
            Err(_) => panic!("round {round}: decoding a damaged film panicked"),
        }
    }
    std::fs::remove_dir_all(&d).ok();
}
