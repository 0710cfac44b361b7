//! The built `neumann` binary: subcommands, output formats, exit codes.

use std::process::Command;

fn neumann(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_neumann"))
        .args(args)
        .output()
        .expect("the neumann binary runs")
}

#[test]
fn info_names_the_instruction_set_and_lanes() {
    let out = neumann(&["info"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(&format!("neumann {}", env!("CARGO_PKG_VERSION"))),
        "{text}"
    );
    assert!(text.contains(neumann::kernels::simd_isa()), "{text}");
    assert!(text.contains("8 f32 lanes per packet"), "{text}");
    assert!(text.contains("rayon threads:"), "{text}");
}

#[test]
fn bench_json_has_one_object_per_size_and_kernel() {
    let out = neumann(&[
        "bench",
        "--spheres",
        "1,9",
        "--planes",
        "6",
        "--kernel",
        "closest,any",
        "--seconds",
        "0.2",
        "--n-rays",
        "2048",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is one JSON object"))
        .collect();
    assert_eq!(rows.len(), 4);
    for r in &rows {
        for key in [
            "kernel",
            "spheres",
            "planes",
            "rays",
            "threads",
            "scalar_mrays",
            "packet_mrays",
            "wide_mrays",
            "speedup",
            "agree",
        ] {
            assert!(r.get(key).is_some(), "missing {key} in {r}");
        }
        assert_eq!(r["agree"], true);
        assert_eq!(r["rays"], "random");
        assert!(r["packet_mrays"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(rows[0]["kernel"], "closest");
    assert_eq!(rows[3]["kernel"], "any");
    assert_eq!(rows[1]["spheres"], 9);
}

#[test]
fn speedup_json_has_a_row_per_thread_count_and_backend() {
    let dir = scratch("speedup");
    let json = dir.join("speedup.json");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell.toml");
    let out = neumann(&[
        "speedup",
        scene,
        "--method",
        "bdpt",
        "--spp",
        "1",
        "--width",
        "16",
        "--height",
        "12",
        "--rounds",
        "2",
        "--threads",
        "1,2",
        "--backends",
        "scalar,packet,wide",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.matches("identical").count(), 6, "{text}");
    assert_eq!(text.matches("reference").count(), 2, "{text}");
    let rows: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let pairs: Vec<(u64, &str)> = rows
        .iter()
        .map(|r| {
            (
                r["threads"].as_u64().unwrap(),
                r["backend"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        pairs,
        [
            (1, "scalar"),
            (1, "packet"),
            (1, "wide"),
            (2, "scalar"),
            (2, "packet"),
            (2, "wide")
        ]
    );
    for r in &rows {
        assert_eq!(r["samples_per_s"].as_array().unwrap().len(), 2, "{r}");
        assert_eq!(r["identical"], true, "{r}");
        assert_eq!(
            r["speedup_quartiles"].is_null(),
            r["backend"] == "scalar",
            "{r}"
        );
    }
}

#[test]
fn speedup_rejects_bad_plans_with_a_message() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell.toml");
    for (args, msg) in [
        (vec!["--rounds", "0"], "--rounds must be in"),
        (
            vec!["--backends", "packet,packet"],
            "--backends names packet twice",
        ),
        (vec!["--threads", "2,2"], "--threads names 2 twice"),
        (vec!["--threads", "0"], "--threads must be in"),
        (vec!["--spp", "0"], "--spp must be in"),
    ] {
        let mut all = vec!["speedup", scene];
        all.extend(args);
        let out = neumann(&all);
        assert!(!out.status.success(), "{all:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(msg), "{all:?}: {err}");
    }
}

#[test]
fn bench_table_lists_every_size() {
    let out = neumann(&[
        "bench",
        "--spheres",
        "4,16",
        "--kernel",
        "closest",
        "--rays",
        "coherent",
        "--seconds",
        "0.2",
        "--n-rays",
        "1024",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("coherent rays"), "{text}");
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("closest")).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(rows.iter().all(|r| r.trim_end().ends_with("yes")), "{text}");
}

#[test]
fn bad_bench_arguments_exit_2_with_a_message() {
    for (args, needle) in [
        (vec!["bench", "--threads", "0"], "--threads"),
        (vec!["bench", "--seconds", "0"], "--seconds"),
        (vec!["bench", "--seconds=-1"], "--seconds"),
        (vec!["bench", "--spheres", "x"], "invalid value"),
        (vec!["bench", "--rays", "sideways"], "invalid value"),
        (
            vec!["bench", "--n-rays", "1152921504606846976"],
            "--n-rays must be in 8..=16777216",
        ),
        (
            vec!["bench", "--threads", "100000"],
            "--threads must be in 1..=1024",
        ),
        (
            vec!["bench", "--planes", "2000000"],
            "more than 1048576 primitives",
        ),
        (vec!["bench", "--plot", "chart.png"], "--plot names the SVG"),
        (vec!["bench", "--accel", "octree"], "invalid value"),
        (
            vec!["bench", "--export", "out"],
            "--export needs --planes 0",
        ),
        (vec!["frobnicate"], "unrecognized subcommand"),
    ] {
        let out = neumann(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn help_describes_every_subcommand() {
    let out = neumann(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("info") && text.contains("bench"), "{text}");
    let out = neumann(&["bench", "--help"]);
    let text = String::from_utf8(out.stdout).unwrap();
    for flag in [
        "--spheres",
        "--planes",
        "--rays",
        "--threads",
        "--seconds",
        "--json",
    ] {
        assert!(text.contains(flag), "bench --help lacks {flag}");
    }
}

/// A scratch directory for one test, removed when the test passes (a failing test's files
/// stay behind for a look).
struct Scratch(std::path::PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

#[test]
fn bench_export_writes_spheres_rays_and_hits() {
    let d = scratch("export");
    let out = neumann(&[
        "bench",
        "--spheres",
        "3",
        "--planes",
        "0",
        "--n-rays",
        "16",
        "--kernel",
        "closest",
        "--seconds",
        "0.01",
        "--export",
        d.0.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(d.0.join("spheres-3.bin")).unwrap();
    assert_eq!(&bytes[..8], b"NEUMANNR");
    let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!((word(8), word(12), word(16)), (1, 3, 16));
    // Header, 3 spheres of 4 floats, 16 rays of 8 floats, 16 hits of (id, t).
    assert_eq!(bytes.len(), 20 + 3 * 16 + 16 * 32 + 16 * 8);
}

/// The render summary's `accel` and hierarchy size, from `--stats-json`.
fn accel_of(stats: &std::path::Path) -> (String, u64) {
    let text = std::fs::read_to_string(stats).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    (
        v["accel"].as_str().unwrap().to_string(),
        v["bvh_bytes"].as_u64().unwrap(),
    )
}

#[test]
fn render_through_the_bvh_or_the_flat_list_gives_the_same_image() {
    let d = scratch("accel");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/many.toml");
    let mut images = Vec::new();
    for accel in ["flat", "bvh", "auto"] {
        let (png, stats) = (
            d.0.join(format!("{accel}.png")),
            d.0.join(format!("{accel}.json")),
        );
        let out = neumann(&[
            "render",
            scene,
            "--accel",
            accel,
            "--width",
            "32",
            "--height",
            "20",
            "--spp",
            "2",
            "--quiet",
            "-o",
            png.to_str().unwrap(),
            "--stats-json",
            stats.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (used, bytes) = accel_of(&stats);
        // many.toml's 1,024 spheres are above auto's crossover.
        assert_eq!(used, if accel == "flat" { "flat" } else { "bvh" });
        assert_eq!(bytes > 0, used == "bvh");
        images.push(std::fs::read(&png).unwrap());
    }
    assert!(images.windows(2).all(|w| w[0] == w[1]), "the images differ");
}

/// The sampler and filter come from the scene's `[render]`, flags override them, and the
/// summary names what was used.
#[test]
fn render_takes_its_sampler_and_filter_from_the_scene_or_the_flags() {
    let d = scratch("sampler");
    let scene = d.join("s.toml");
    std::fs::write(
        &scene,
        GOOD.replace("spp = 2", "spp = 2\nsampler = \"sobol\"\nfilter = \"tent\""),
    )
    .unwrap();
    let (stats, png) = (d.join("s.json"), d.join("s.png"));
    for (flags, want) in [
        (vec![], ("sobol", "tent", 1.0)),
        (vec!["--sampler", "stratified"], ("stratified", "tent", 1.0)),
        (vec!["--filter-radius", "2.5"], ("sobol", "tent", 2.5)),
        (vec!["--filter", "gaussian"], ("sobol", "gaussian", 1.5)),
    ] {
        let mut args = vec![
            "render",
            scene.to_str().unwrap(),
            "--quiet",
            "-o",
            png.to_str().unwrap(),
            "--stats-json",
            stats.to_str().unwrap(),
        ];
        args.extend(flags.iter().copied());
        let out = neumann(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let got = (
            v["sampler"].as_str().unwrap(),
            v["filter"].as_str().unwrap(),
            v["filter_radius"].as_f64().unwrap(),
        );
        assert_eq!(got, want, "{flags:?}");
    }
}

/// Shards rendered by the CLI merge into the single render's image; `merge` refuses
/// overlaps, gaps and damaged files with exit 2, naming them, and writes nothing then.
#[test]
fn shards_render_and_merge_from_the_command_line() {
    let d = scratch("shards");
    let scene = d.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let s = scene.to_str().unwrap();
    let part = |i: u32| d.join(format!("p{i}.nfilm"));
    for i in 0..3 {
        let shard = format!("{i}/3");
        let out = neumann(&[
            "render",
            s,
            "--spp",
            "6",
            "--method",
            "bdpt",
            "--shard",
            &shard,
            "--partial",
            part(i).to_str().unwrap(),
            "--quiet",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let whole = d.join("whole.exr");
    let out = neumann(&[
        "render",
        s,
        "--spp",
        "6",
        "--method",
        "bdpt",
        "--hdr",
        whole.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success());
    let merged = d.join("merged.exr");
    let staged = d.join("staged.nfilm");
    let p = |i| part(i).to_str().unwrap().to_owned();
    let out = neumann(&[
        "merge",
        &p(2),
        &p(0),
        &p(1),
        "--hdr",
        merged.to_str().unwrap(),
        "--partial",
        staged.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let diff = neumann(&[
        "diff",
        merged.to_str().unwrap(),
        whole.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&diff.stdout).unwrap();
    assert_eq!(v["max_abs"].as_f64(), Some(0.0), "{v}");
    // A merged partial film is a reference for diff too.
    let diff = neumann(&[
        "diff",
        staged.to_str().unwrap(),
        whole.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&diff.stdout).unwrap();
    assert_eq!(v["max_abs"].as_f64(), Some(0.0), "{v}");
    // Refusals.
    let damaged = d.join("damaged.nfilm");
    let mut bytes = std::fs::read(part(1)).unwrap();
    let k = bytes.len() - 20;
    bytes[k] ^= 4;
    std::fs::write(&damaged, &bytes).unwrap();
    let png = d.join("m.png");
    let pn = png.to_str().unwrap();
    let dm = damaged.to_str().unwrap().to_owned();
    let st = staged.to_str().unwrap().to_owned();
    for (args, needles) in [
        (
            vec![p(0), p(2)],
            vec![
                "unrendered".to_owned(),
                "2..4".into(),
                "--allow-gaps".into(),
            ],
        ),
        (
            vec![p(0), p(1)],
            vec!["lack samples 4..6".to_owned(), "--allow-gaps".into()],
        ),
        (
            vec![st.clone(), p(1)],
            vec!["overlaps".to_owned(), p(1), st.clone()],
        ),
        (
            vec![p(0), dm.clone(), p(2)],
            vec!["checksum".to_owned(), dm.clone()],
        ),
        (
            vec![s.to_owned()],
            vec!["not a neumann partial film".to_owned(), s.to_owned()],
        ),
    ] {
        let mut a = vec!["merge".to_owned()];
        a.extend(args.iter().cloned());
        a.extend(["-o".to_owned(), pn.to_owned()]);
        let a: Vec<&str> = a.iter().map(|x| x.as_str()).collect();
        let out = neumann(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(
                err.contains(n.as_str()),
                "{args:?}: expected {n:?} in {err}"
            );
        }
        assert!(!png.exists(), "{args:?}: wrote an image");
    }
    // With gaps allowed, the missing samples are reported and the image written.
    let out = neumann(&["merge", &p(0), &p(2), "-o", pn, "--allow-gaps"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.contains("lack samples 2..4"),
        "{err}"
    );
    assert!(png.exists());
    // Bad shard flags.
    for (args, needle) in [
        (vec!["--spp", "6", "--shard", "3/3"], "numbered 0 to N-1"),
        (vec!["--spp", "6", "--samples", "4..2"], "non-empty range"),
        (
            vec!["--spp", "6", "--shard", "auto"],
            "found neither a Slurm job array",
        ),
        (
            vec!["--time", "1", "--partial", "x.nfilm"],
            "--partial needs --spp",
        ),
    ] {
        let mut a = vec!["render", s, "-o", pn];
        a.extend(args.iter().copied());
        let out = neumann(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: expected {needle:?} in {err}"
        );
    }
}

fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("neumann-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

const GOOD: &str = r#"[render]
width = 8
height = 6
spp = 2

[camera]
eye = [0.0, 1.0, 4.0]
look_at = [0.0, 1.0, 0.0]
fov = 40.0

[materials.white]
type = "diffuse"
albedo = [0.8, 0.8, 0.8]

[[sphere]]
centre = [0.0, 1.0, 0.0]
radius = 1.0
material = "white"
emission = [1.0, 1.0, 1.0]

[[plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "white"
"#;

#[test]
fn render_writes_png_exr_and_stats() {
    let d = scratch("ok");
    let scene = d.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let (png, exr, stats) = (d.join("a.png"), d.join("a.exr"), d.join("s.json"));
    let out = neumann(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--hdr",
        exr.to_str().unwrap(),
        "--stats-json",
        stats.to_str().unwrap(),
        "--spp",
        "3",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (w, h, rgb) = neumann::image_io::read_linear(&exr).unwrap();
    assert_eq!((w, h), (8, 6));
    assert!(rgb.iter().all(|v| v.is_finite()) && rgb.iter().any(|&v| v > 0.0));
    assert_eq!(neumann::image_io::read_linear(&png).unwrap().0, 8);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    for key in [
        "spp",
        "seconds",
        "samples_per_s",
        "rays",
        "mrays_per_s",
        "invalid_samples",
        "backend",
        "method",
        "threads",
        "width",
        "height",
    ] {
        assert!(s.get(key).is_some(), "stats lack {key}: {s}");
    }
    assert_eq!(s["spp"], 3.0);
    assert_eq!(s["invalid_samples"], 0);
    assert_eq!(s["method"], "pt");
    assert_eq!(s["rays"]["camera"], 8 * 6 * 3);
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("Mrays/s") && err.contains("samples/s"),
        "{err}"
    );
    // Nothing else in the directory: no temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(&*d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 4, "{names:?}");
}

#[test]
fn bad_scenes_exit_2_naming_the_file_line_and_field_and_write_nothing() {
    let d = scratch("bad");
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "truncated",
            GOOD[..GOOD.len() / 2].to_string() + "[[sph",
            vec![":"],
        ),
        (
            "negative radius",
            GOOD.replace("radius = 1.0", "radius = -1.0"),
            vec![":17:10:", "sphere[0].radius must be > 0, got -1"],
        ),
        (
            "typo",
            GOOD.replace("radius = 1.0", "radus = 1.0"),
            vec![":17:1:", "unknown field `radus`", "did you mean `radius`?"],
        ),
        (
            "undefined material",
            GOOD.replace(
                "material = \"white\"\nemission",
                "material = \"whit\"\nemission",
            ),
            vec![
                ":18:",
                "sphere[0].material `whit` is not defined; did you mean `white`?",
            ],
        ),
        (
            "unknown material type",
            GOOD.replace("\"diffuse\"", "\"difuse\""),
            vec![
                ":12:",
                "unknown variant `difuse`",
                "did you mean `diffuse`?",
            ],
        ),
        (
            "nan",
            GOOD.replace("fov = 40.0", "fov = nan"),
            vec![":9:7:", "camera.fov"],
        ),
        (
            "inf centre",
            GOOD.replace("centre = [0.0, 1.0, 0.0]", "centre = [0.0, inf, 0.0]"),
            vec![":16:", "sphere[0].centre must be finite, got inf"],
        ),
        (
            "zero normal",
            GOOD.replace("normal = [0.0, 1.0, 0.0]", "normal = [0.0, 0.0, 0.0]"),
            vec![":23:", "plane[0].normal must not be zero"],
        ),
        (
            "parallel up",
            GOOD.replace("fov = 40.0", "fov = 40.0\nup = [0.0, 0.0, 1.0]"),
            vec![":10:", "camera.up is parallel to the view direction"],
        ),
        (
            "degenerate camera",
            GOOD.replace("look_at = [0.0, 1.0, 0.0]", "look_at = [0.0, 1.0, 4.0]"),
            vec![":8:", "camera.look_at must differ from camera.eye"],
        ),
        (
            "emitting plane",
            GOOD.replace(
                "normal = [0.0, 1.0, 0.0]",
                "normal = [0.0, 1.0, 0.0]\nemission = [1.0, 1.0, 1.0]",
            ),
            vec![":24:", "plane[0].emission: planes cannot emit light"],
        ),
        (
            "albedo > 1",
            GOOD.replace("albedo = [0.8, 0.8, 0.8]", "albedo = [0.8, 1.8, 0.8]"),
            vec![":11:", "materials.white.albedo must be <= 1"],
        ),
        (
            "huge image",
            GOOD.replace("width = 8", "width = 100000"),
            vec![":2:9:", "render.width must be in 1..=16384"],
        ),
        (
            "unknown sampler",
            GOOD.replace("spp = 2", "spp = 2\nsampler = \"halton\""),
            vec![
                ":5:11:",
                "render.sampler must be one of independent, stratified, sobol, got \"halton\"",
            ],
        ),
        (
            "unknown filter",
            GOOD.replace("spp = 2", "spp = 2\nfilter = \"mitchell\""),
            vec![":5:10:", "render.filter must be one of box, tent, gaussian"],
        ),
        (
            "zero filter radius",
            GOOD.replace("spp = 2", "spp = 2\nfilter = \"tent\"\nfilter_radius = 0.0"),
            vec![":6:17:", "render.filter_radius must be > 0"],
        ),
        (
            "nan filter radius",
            GOOD.replace("spp = 2", "spp = 2\nfilter_radius = nan"),
            vec![":5:17:", "render.filter_radius must be > 0"],
        ),
        (
            "unknown fresnel",
            GOOD.replace(
                "type = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]",
                "type = \"glass\"\nior = 1.5\nfresnel = \"shlick\"",
            ),
            vec![
                ":11:",
                "materials.white.fresnel must be \"exact\" or \"schlick\"",
            ],
        ),
    ];
    for (what, src, needles) in cases {
        let scene = d.join("bad.toml");
        std::fs::write(&scene, &src).unwrap();
        let png = d.join("out.png");
        let out = neumann(&[
            "render",
            scene.to_str().unwrap(),
            "-o",
            png.to_str().unwrap(),
        ]);
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.contains(scene.to_str().unwrap()),
            "{what}: the message must name the file: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{what}: expected {n:?} in {err}");
        }
        assert!(!png.exists(), "{what}: an output file was written");
    }
}

#[test]
fn bad_arguments_and_unwritable_outputs_exit_2_and_write_nothing() {
    let d = scratch("bad-args");
    let scene = d.join("good.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let s = scene.to_str().unwrap();
    let missing = d.join("no-such-dir").join("x.png");
    let png = d.join("x.png");
    let p = png.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["render", "/no/such/scene.toml"],
            "/no/such/scene.toml: cannot read",
        ),
        (
            vec!["render", s, "-o", missing.to_str().unwrap()],
            "cannot write here",
        ),
        (
            vec!["render", s, "-o", d.to_str().unwrap()],
            "is a directory",
        ),
        (vec!["render", s, "-o", "x.jpg"], "unsupported image type"),
        (vec!["render", s, "-o", p, "--spp", "0"], "--spp must be in"),
        (
            vec!["render", s, "-o", p, "--time", "0"],
            "--time must be a positive",
        ),
        (
            vec!["render", s, "-o", p, "--width", "0"],
            "--width must be in",
        ),
        (
            vec!["render", s, "-o", p, "--max-depth", "0"],
            "--max-depth must be in",
        ),
        (
            vec!["render", s, "-o", p, "--backend", "gpu"],
            "invalid value 'gpu'",
        ),
        (
            vec!["render", s, "-o", p, "--exposure", "1000"],
            "--exposure must be in -64..=64",
        ),
        (
            vec!["render", s, "-o", p, "--stats-json", p],
            "named for two outputs",
        ),
        (
            vec!["render", s, "-o", p, "--sampler", "halton"],
            "invalid value 'halton'",
        ),
        (
            vec!["render", s, "-o", p, "--filter", "mitchell"],
            "invalid value 'mitchell'",
        ),
        (
            vec!["render", s, "-o", p, "--filter-radius", "-1"],
            "--filter-radius must be a positive number",
        ),
        (
            vec!["render", s, "-o", p, "--filter-radius", "inf"],
            "--filter-radius must be a positive number",
        ),
        (
            vec![
                "render",
                s,
                "-o",
                p,
                "--sampler",
                "stratified",
                "--time",
                "1",
            ],
            "the stratified sampler needs a sample count",
        ),
        (
            vec!["curve", s, "--samplers", "sobol,halton"],
            "invalid value 'halton'",
        ),
        (
            vec![
                "curve",
                s,
                "--width",
                "16384",
                "--height",
                "16384",
                "--out",
                d.join("curve-huge").to_str().unwrap(),
            ],
            "exceeds the limit of 67108864 pixels",
        ),
        (
            vec!["curve", s, "--reference", p, "--reference-method", "pt"],
            "cannot be used with",
        ),
    ] {
        let out = neumann(&args);
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: expected {needle:?} in {err}"
        );
        assert!(!png.exists() && !missing.exists(), "{args:?}: wrote a file");
    }
}

#[test]
fn ctrl_c_stops_and_still_writes_the_image() {
    let d = scratch("int");
    let scene = d.join("s.toml");
    std::fs::write(
        &scene,
        GOOD.replace("width = 8", "width = 64")
            .replace("height = 6", "height = 48"),
    )
    .unwrap();
    let png = d.join("a.png");
    let stats = d.join("s.json");
    let child = Command::new(env!("CARGO_BIN_EXE_neumann"))
        .args([
            "render",
            scene.to_str().unwrap(),
            "-o",
            png.to_str().unwrap(),
            "--stats-json",
            stats.to_str().unwrap(),
            "--spp",
            "1000000",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted: the image holds"), "{err}");
    assert!(png.exists(), "the image was not written");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
    let spp = s["spp"].as_f64().unwrap();
    assert!(spp > 0.0 && spp < 1_000_000.0, "{spp}");
}

#[test]
fn curve_writes_csv_and_charts_that_agree_and_caches_its_reference() {
    let d = scratch("curve");
    let scene = d.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let out = d.join("out");
    let args = [
        "curve",
        scene.to_str().unwrap(),
        "--budget",
        "1.5",
        "--width",
        "16",
        "--height",
        "12",
        "--reference-spp",
        "64",
        "--methods",
        "pt,bdpt",
        "--backends",
        "packet,scalar",
        "--samplers",
        "independent,stratified",
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ];
    let first = neumann(&args);
    let err = String::from_utf8_lossy(&first.stderr).into_owned();
    assert!(first.status.success(), "{err}");
    assert!(err.contains("reference: rendering"), "{err}");
    let table = String::from_utf8(first.stdout).unwrap();
    assert!(
        table.contains("t(relMSE=1e-2)") && table.contains("efficiency"),
        "{table}"
    );
    let csv = std::fs::read_to_string(out.join("curve.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("method,sampler,backend,seconds,spp,rays,rmse,relmse")
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for method in ["pt", "bdpt"] {
        for sampler in ["independent", "stratified"] {
            for backend in ["packet", "scalar"] {
                let series = format!("{method},{sampler},{backend}");
                let n = rows.iter().filter(|r| r[..3].join(",") == series).count();
                assert!(n >= 2, "{series}: {n} checkpoints");
            }
        }
    }
    for r in &rows {
        let (secs, relmse): (f64, f64) = (r[3].parse().unwrap(), r[7].parse().unwrap());
        assert!(secs > 0.0 && relmse > 0.0 && relmse.is_finite(), "{r:?}");
    }
    // A stratified series renders 1, 2, 4, … spp afresh.
    let spp: Vec<u32> = rows
        .iter()
        .filter(|r| r[..3].join(",") == "pt,stratified,packet")
        .map(|r| r[4].parse().unwrap())
        .collect();
    assert!(spp.iter().enumerate().all(|(i, &n)| n == 1 << i), "{spp:?}");
    // The SVG marks every CSV row with one point.
    let svg = std::fs::read_to_string(out.join("curve.svg")).unwrap();
    assert_eq!(
        svg.matches("<circle").count(),
        rows.len(),
        "SVG points vs CSV rows"
    );
    assert!(svg.contains("relative MSE") && svg.contains("BDPT stratified (packet)"));
    assert!(neumann::image_io::read_linear(&out.join("curve.png")).is_ok());
    // Second run: the reference comes from the cache.
    let second = neumann(&args);
    let err = String::from_utf8_lossy(&second.stderr).into_owned();
    assert!(second.status.success() && err.contains("(cached)"), "{err}");
}

#[test]
fn diff_reports_metrics_and_rejects_mismatched_sizes() {
    let d = scratch("diff");
    let (a, b, c) = (d.join("a.exr"), d.join("b.exr"), d.join("c.exr"));
    let img = |v: f32, w: u32| {
        neumann::image_io::encode_exr(&vec![v; (3 * w * 2) as usize], w, 2).unwrap()
    };
    std::fs::write(&a, img(1.5, 3)).unwrap();
    std::fs::write(&b, img(1.0, 3)).unwrap();
    std::fs::write(&c, img(1.0, 4)).unwrap();
    let heat = d.join("heat.png");
    let out = neumann(&[
        "diff",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--json",
        "--heatmap",
        heat.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(String::from_utf8(out.stdout).unwrap().trim()).unwrap();
    for key in [
        "rmse", "relmse", "mae", "max_abs", "mean_a", "mean_b", "nan_a", "nan_b", "inf_a", "inf_b",
        "width", "height",
    ] {
        assert!(m.get(key).is_some(), "missing {key}");
    }
    assert!((m["rmse"].as_f64().unwrap() - 0.5).abs() < 1e-9);
    assert!(heat.exists());
    let same = neumann(&["diff", a.to_str().unwrap(), a.to_str().unwrap(), "--json"]);
    let m: serde_json::Value =
        serde_json::from_str(String::from_utf8(same.stdout).unwrap().trim()).unwrap();
    assert_eq!(m["rmse"], 0.0);
    assert_eq!(m["relmse"], 0.0);
    let bad = neumann(&["diff", a.to_str().unwrap(), c.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8(bad.stderr).unwrap();
    assert!(err.contains("3×2") && err.contains("4×2"), "{err}");
    let jpg = d.join("heat.jpg");
    let bad = neumann(&[
        "diff",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--heatmap",
        jpg.to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8(bad.stderr).unwrap();
    assert!(err.contains("--heatmap writes a .png file"), "{err}");
    assert!(!jpg.exists());
}
