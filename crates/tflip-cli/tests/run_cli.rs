//! `tflip run` end to end on a published scene, and its errors.
use std::process::Command;

fn tflip(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).to_string())
}

#[test]
fn run_writes_frames_index_and_metrics() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/comparison_face_edge.toml");
    let dir = std::env::temp_dir().join(format!("tflip-run-{}", std::process::id()));
    let (ok, err) = tflip(&["run", scene, "--frames", "2", "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(err.contains("where the time went") && err.contains("projection"), "{err}");
    for f in ["particles_00001.vtu", "particles_00002.vtu", "grid_00002.vti", "particles.pvd", "grid.pvd"] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 7, "header + 2 frames on the 1/30 s clock at Δt = 0.01 (4 + 3 steps)");
    assert!(lines[0].starts_with("step,time_s,particles,fluid_cells,div_before_max,div_before_sum,div_max"));
    assert!(lines[0].contains("t_projection_s"));
    assert!(lines[1].starts_with("1,0.01,32000,1600,"), "{}", lines[1]);
    std::fs::remove_dir_all(&dir).ok();
}

/// The command runs inside its own thread pool (main.rs); that pool still takes its size
/// from RAYON_NUM_THREADS, as rayon's global one does (`bench-step` prints the count it ran
/// with).
#[test]
fn the_thread_count_follows_rayon_num_threads() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/scenes/pool_small.toml");
    for n in ["1", "3"] {
        let out = Command::new(env!("CARGO_BIN_EXE_tflip"))
            .args(["bench-step", scene, "--steps", "1"])
            .env("RAYON_NUM_THREADS", n)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(text.contains(&format!(", {n} rayon threads,")), "RAYON_NUM_THREADS={n}: {text}");
    }
}

#[test]
fn run_reports_bad_input() {
    let (ok, err) = tflip(&["run", "/nonexistent/scene.toml"]);
    assert!(!ok && err.contains("/nonexistent/scene.toml"), "{err}");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/pool.toml");
    let (ok, err) = tflip(&["run", scene, "--frames", "0"]);
    assert!(!ok && err.contains("--frames must be at least 1"), "{err}");
}

/// Inputs that once hung or escaped the output folder end at once with the file and key.
#[test]
fn run_refuses_runaway_and_escaping_scenes_before_running() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/scenes/pool_small.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("tflip-run-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("dt", base.replace("dt = 0.03", "dt = 1e-300"), "`time.dt`"),
        ("name", base.replace("name = \"pool_small\"", "name = \"../../escaped\""), "`name`"),
        ("frames", base.clone(), "`time.frames`"),
    ];
    for (what, text, key) in cases {
        assert!(what == "frames" || text != base, "{what}: mutation did not apply");
        let f = dir.join(format!("{what}.toml"));
        std::fs::write(&f, &text).unwrap();
        let t0 = std::time::Instant::now();
        let extra: &[&str] = if what == "frames" { &["--frames", "1000000000"] } else { &[] };
        let (ok, err) = tflip(&[&["run", f.to_str().unwrap()][..], extra].concat());
        assert!(!ok && err.contains(f.to_str().unwrap()) && err.contains(key), "{what}: {err}");
        assert!(t0.elapsed().as_secs() < 10, "{what}: took {:?}", t0.elapsed());
    }
    assert!(!std::path::Path::new("../escaped").exists() && !std::path::Path::new("../../escaped").exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// `TFLIP_MALLOC` (src/memory.rs) changes where freed memory goes, never a result: a run
/// with glibc's defaults and one with the kept memory write the same metrics, timings
/// aside; a value it does not know stops the command with the variable named.
#[test]
fn the_malloc_setting_changes_no_result() {
    let (default, kept) = (metrics_with("TFLIP_MALLOC", "default"), metrics_with("TFLIP_MALLOC", "keep"));
    assert!(default.len() > 2);
    assert_eq!(default, kept);
    refused("TFLIP_MALLOC", "huge");
}

/// The particle kernels' baseline build (`TFLIP_SIMD=baseline`) writes the metrics the
/// default (AVX2 where the CPU has it) writes, timings aside; an unknown value stops the
/// command with the variable named.
#[test]
fn the_simd_setting_changes_no_result() {
    let (auto, baseline) = (metrics_with("TFLIP_SIMD", "auto"), metrics_with("TFLIP_SIMD", "baseline"));
    assert!(auto.len() > 2);
    assert_eq!(auto, baseline);
    refused("TFLIP_SIMD", "avx512");
}

/// The metrics (timing columns dropped) of a 2-frame run of the small pool with `var=mode`.
fn metrics_with(var: &str, mode: &str) -> Vec<Vec<String>> {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/scenes/pool_small.toml");
    let dir = std::env::temp_dir().join(format!("tflip-{var}-{mode}-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_tflip"))
        .args(["run", scene, "--frames", "2", "--no-vtk", "--out", dir.to_str().unwrap()])
        .env(var, mode)
        .output()
        .unwrap();
    assert!(out.status.success(), "{var}={mode}: {}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&k| !header[k].starts_with("t_")).collect();
    assert!(keep.len() > 10 && keep.len() < header.len(), "{header:?}");
    lines.map(|l| keep.iter().map(|&k| l.split(',').nth(k).unwrap().to_string()).collect::<Vec<_>>()).collect()
}

/// `var=value` stops a command with the variable and value named.
fn refused(var: &str, value: &str) {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip")).args(["mask", "--method", "face"]).env(var, value).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains(&format!("{var}={value}")), "{err}");
}
