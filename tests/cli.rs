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
