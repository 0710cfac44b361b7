//! The loader's resource limits: a scene declaring 10^6 spheres is refused by the file-size
//! limit before it is parsed, and the largest file allowed stays within the stated memory
//! bound. Its own test binary (one test), so the process's peak RSS is this test's.

use std::time::Instant;

use neumann::scene::{Scene, limits};

fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = s
        .lines()
        .find(|l| l.starts_with("VmHWM"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

/// Resets the peak-RSS mark to the current RSS (Linux ≥ 4.0: `clear_refs` "5"), so that
/// the 46 MB of text this test writes does not hide the loader's own growth.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// A scene whose spheres are dense inline tables, `n` of them.
fn scene_text(n: usize) -> String {
    let mut s = String::from("sphere = [\n");
    for i in 0..n {
        s += &format!(
            "{{centre = [{}, 0, 0], radius = 0.1, material = \"m\"}},\n",
            i % 1000
        );
    }
    s += "]\n[camera]\neye = [0, 0, 10]\nlook_at = [0, 0, 0]\nfov = 40\n[materials.m]\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n";
    s
}

#[test]
fn a_million_spheres_are_refused_and_the_largest_file_is_bounded() {
    let dir = std::env::temp_dir().join(format!("neumann-mem-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // 10^6 spheres: ~46 MB of text, refused by size before parsing.
    let big = dir.join("million.toml");
    std::fs::write(&big, scene_text(1_000_000)).unwrap();
    // The size check's own message: refused before any parsing.
    let e = Scene::load(&big).unwrap_err().to_string();
    assert!(e.contains("is more than the limit"), "{e}");
    std::fs::remove_file(&big).ok();
    // The densest file that fits under the limit: parsed, and memory stays bounded.
    // The longest entry (three-digit x) sets how many fit.
    let per = format!(
        "{{centre = [{}, 0, 0], radius = 0.1, material = \"m\"}},\n",
        999
    )
    .len();
    let n = (limits::MAX_FILE_BYTES as usize - 200) / per;
    let text = scene_text(n);
    assert!(text.len() as u64 <= limits::MAX_FILE_BYTES);
    let path = dir.join("limit.toml");
    std::fs::write(&path, &text).unwrap();
    drop(text);
    let reset = reset_peak();
    let before = peak_rss_mb();
    let t = Instant::now();
    let scene = Scene::load(&path).expect("a file within the limits loads");
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(scene.spheres().len(), n);
    drop(scene);
    std::fs::remove_dir_all(&dir).ok();
    if let (Some(b), Some(a)) = (before, peak_rss_mb()) {
        println!(
            "{n} spheres in a {:.1} MiB file: loaded in {secs:.2} s, peak RSS {a:.0} MB (was \
             {b:.0} MB before{})",
            limits::MAX_FILE_BYTES as f64 / (1 << 20) as f64,
            if reset {
                ", peak mark reset"
            } else {
                ", peak mark not resettable"
            }
        );
        // The stated bound: 64 bytes of memory per byte of scene file, plus the process.
        assert!(
            a - b <= 64.0 * limits::MAX_FILE_BYTES as f64 / 1e6,
            "peak grew by {} MB",
            a - b
        );
    }
}
