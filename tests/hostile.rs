//! Hostile input: mutated versions of every shipped scene file go to the loader, which must
//! return an error or a valid scene — never panic — and every valid one must render (tiny,
//! by every method) without a panic or a NaN.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};

use common::{Opts, render, shipped_scenes};
use neumann::integrator::Method;
use neumann::rng::Rng;
use neumann::scene::Scene;

/// Number-looking tokens replaced by hostile values.
const HOSTILE: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-320",
    "4294967297",
    "9223372036854775807",
    "-9223372036854775808",
    "1e7",
    "16385",
    "\"text\"",
    "[]",
    "[1, 2]",
    "{}",
    "true",
];

fn mutate(src: &str, r: &mut Rng) -> String {
    let b = src.as_bytes();
    match r.below(9) {
        // Truncated anywhere (on a char boundary).
        0 => {
            let mut k = r.below(b.len() + 1);
            while !src.is_char_boundary(k) {
                k -= 1;
            }
            src[..k].to_string()
        }
        // Random bytes flipped (may make invalid UTF-8, which parse() cannot see; keep
        // ASCII so that the text reaches the parser).
        1 => {
            let mut v = b.to_vec();
            for _ in 0..1 + r.below(8) {
                let i = r.below(v.len());
                const ALPHABET: &[u8] = b" =[]{}\",.#\n0123456789eE+-abcxyz";
                v[i] = ALPHABET[r.below(ALPHABET.len())];
            }
            String::from_utf8_lossy(&v).into_owned()
        }
        // A number swapped for a hostile value.
        2..=4 => {
            let nums: Vec<(usize, usize)> = number_spans(src);
            if nums.is_empty() {
                return src.to_string();
            }
            let (s, e) = nums[r.below(nums.len())];
            format!(
                "{}{}{}",
                &src[..s],
                HOSTILE[r.below(HOSTILE.len())],
                &src[e..]
            )
        }
        // A line duplicated (duplicate keys, repeated tables).
        5 => {
            let lines: Vec<&str> = src.lines().collect();
            let i = r.below(lines.len());
            let mut out: Vec<&str> = lines.clone();
            out.insert(i, lines[i]);
            out.join("\n")
        }
        // Deep nesting.
        6 => {
            let d = 1 + r.below(100_000);
            format!("{src}\nnested = {}{}\n", "[".repeat(d), "]".repeat(d))
        }
        // A very long string as a material name or key.
        7 => {
            let long = "x".repeat(1 + r.below(1 << 20));
            src.replacen("material = \"", &format!("material = \"{long}"), 1)
        }
        // Two lines swapped.
        _ => {
            let mut lines: Vec<&str> = src.lines().collect();
            let (i, j) = (r.below(lines.len()), r.below(lines.len()));
            lines.swap(i, j);
            lines.join("\n")
        }
    }
}

/// Byte ranges of number literals.
fn number_spans(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut v = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        if starts && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let s0 = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b"._eE+-".contains(&b[i])) {
                i += 1;
            }
            v.push((s0, i));
        } else {
            i += 1;
        }
    }
    v
}

#[test]
fn mutated_scene_files_never_panic_the_loader_or_the_renderer() {
    let sources: Vec<String> = shipped_scenes()
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    let mut r = Rng::seeded(0x0405_711e);
    let (mut ok, mut err, mut rendered, mut panics) = (0, 0, 0, Vec::new());
    let n = 12_000;
    for case in 0..n {
        let src = mutate(&sources[case % sources.len()], &mut r);
        match catch_unwind(AssertUnwindSafe(|| Scene::parse(&src, "fuzz.toml"))) {
            Err(_) => panics.push(format!("loader panicked on case {case}")),
            Ok(Err(e)) => {
                err += 1;
                assert!(e.to_string().starts_with("fuzz.toml"), "{e}");
            }
            Ok(Ok(scene)) => {
                ok += 1;
                // A valid scene renders: every method, tiny, one thread (every fourth valid
                // scene, so mutations of every source get rendered).
                if ok % 4 == 1 {
                    rendered += 1;
                    let scene = scene.with_size(4, 3);
                    for method in [Method::Pt, Method::Lt, Method::Bdpt] {
                        let o = Opts {
                            spp: 1,
                            threads: 1,
                            method,
                            max_depth: Some(4),
                            ..Opts::default()
                        };
                        match catch_unwind(AssertUnwindSafe(|| render(&scene, o))) {
                            Err(_) => {
                                panics.push(format!("render panicked on case {case} ({method:?})"))
                            }
                            Ok(f) => assert!(
                                f.rgb().iter().all(|v| v.is_finite()),
                                "case {case} {method:?}: NaN/inf pixel"
                            ),
                        }
                    }
                }
            }
        }
    }
    println!(
        "{n} mutated scenes: {ok} valid ({rendered} rendered by PT, LT and BDPT), {err} \
         rejected with a message, {} panics",
        panics.len()
    );
    assert!(panics.is_empty(), "{}", panics.join("\n"));
    assert!(
        ok > 100 && err > 1000,
        "the mutations should produce both outcomes: {ok} / {err}"
    );
}
