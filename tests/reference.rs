//! neumann against another renderer's image: smallpt itself (tests/refs/README.md) on its
//! own scene, per 8×8 block.

mod common;

use common::{Opts, load, render, scene_path};
use neumann::film::Film;

/// The reference: linear RGB, rows from the top.
fn read_pfm(bytes: &[u8]) -> (u32, u32, Vec<f32>) {
    let mut fields = Vec::new();
    let mut at = 0;
    while fields.len() < 4 {
        let start = at;
        while !bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        fields.push(std::str::from_utf8(&bytes[start..at]).unwrap().to_string());
        at += 1;
    }
    assert_eq!(fields[0], "PF", "a colour PFM");
    let (w, h): (u32, u32) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    assert!(fields[3].parse::<f32>().unwrap() < 0.0, "little-endian");
    let data: Vec<f32> = bytes[at..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert_eq!(data.len(), (w * h * 3) as usize);
    let row = (w * 3) as usize;
    let rgb = (0..h as usize)
        .flat_map(|y| data[(h as usize - 1 - y) * row..][..row].iter().copied())
        .collect();
    (w, h, rgb)
}

/// Block means of `rgb` (channel by channel) and of the variance of one sample, from the
/// film's per-pixel sample variances.
fn blocks(f: &Film, rgb: &[f32], b: u32) -> Vec<([f64; 3], [f64; 3], [f64; 3])> {
    let (w, h) = (f.width, f.height);
    let mut out = Vec::new();
    for by in (0..h).step_by(b as usize) {
        for bx in (0..w).step_by(b as usize) {
            let (mut ours, mut theirs, mut var) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
            let n = (b * b) as f64;
            for y in by..by + b {
                for x in bx..bx + b {
                    let i = (y * w + x) as usize;
                    let (m, v) = (f.mean(i).to_array(), f.var_of_mean(i).to_array());
                    let spp = f.count(i) as f64;
                    for c in 0..3 {
                        ours[c] += m[c] / n;
                        theirs[c] += rgb[i * 3 + c] as f64 / n;
                        var[c] += v[c] * spp / (n * n);
                    }
                }
            }
            out.push((ours, theirs, var));
        }
    }
    out
}

/// smallpt's scene (with smallpt's Schlick glass) renders smallpt's image: every 8×8
/// block within 4 standard errors of the reference's (our spread plus the reference's,
/// whose per-sample variance is taken as ours at its 4,096 samples). Light sampling is off,
/// as in smallpt, so that the two estimators' variances are alike. The top row of blocks is
/// left out: smallpt starts its camera rays on a sphere of radius 140 around the eye, not
/// on the near plane, and its top four image rows see the light where ours see the ceiling.
#[test]
fn smallpt_scene_matches_smallpts_own_image() {
    let bytes = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/refs/smallpt_box_256x192_4096spp.pfm"),
    )
    .unwrap();
    let (w, h, reference) = read_pfm(&bytes);
    let scene = load(&scene_path("smallpt.toml"), w, h);
    let spp = 2048u32;
    let f = render(
        &scene,
        Opts {
            spp,
            nee: false,
            max_depth: Some(64),
            seed: 21,
            ..Opts::default()
        },
    );
    let (b, ref_spp) = (8u32, 4096.0f64);
    let (mut worst, mut failures, mut compared) = (0.0f64, Vec::new(), 0);
    let per_row = (w / b) as usize;
    for (j, (ours, theirs, var)) in blocks(&f, &reference, b).into_iter().enumerate() {
        if j < per_row {
            continue;
        }
        compared += 1;
        for c in 0..3 {
            let se = (var[c] * (1.0 / spp as f64 + 1.0 / ref_spp)).sqrt();
            let z = (ours[c] - theirs[c]).abs() / se;
            worst = worst.max(z);
            if z > 4.0 {
                failures.push(format!(
                    "block ({}, {}) channel {c}: {:.4} vs smallpt {:.4} ± {se:.4} ({z:.1} SE)",
                    j % per_row,
                    j / per_row,
                    ours[c],
                    theirs[c]
                ));
            }
        }
    }
    let mean = |v: &[f32], c: usize| {
        v.iter().skip(c).step_by(3).map(|&x| x as f64).sum::<f64>() / (w * h) as f64
    };
    let ours = f.rgb();
    println!(
        "smallpt: {compared} blocks, worst {worst:.2} SE; image means ours {:.4} {:.4} {:.4}, \
         smallpt {:.4} {:.4} {:.4}",
        mean(&ours, 0),
        mean(&ours, 1),
        mean(&ours, 2),
        mean(&reference, 0),
        mean(&reference, 1),
        mean(&reference, 2)
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
