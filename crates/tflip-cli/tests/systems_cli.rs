//! `tflip export-system`, `tflip bench-system`, `tflip bench-step` and `tflip bench-machine` end to end.
use std::process::Command;

fn tflip(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string())
}

const SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/comparison_face_edge.toml");

#[test]
fn exported_system_is_complete_and_solves_in_bench_system() {
    let dir = std::env::temp_dir().join(format!("tflip-export-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (ok, _, err) = tflip(&["export-system", SCENE, "--step", "2", "--out", d]);
    assert!(ok, "{err}");
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("system.json")).unwrap()).unwrap();
    let (n, nnz) = (meta["unknowns"].as_u64().unwrap() as usize, meta["nnz"].as_u64().unwrap() as usize);
    assert_eq!(n, 1600, "the 16×10×10 block's cells are the unknowns at step 2");
    let mtx = std::fs::read_to_string(dir.join("matrix.mtx")).unwrap();
    let lines: Vec<&str> = mtx.lines().filter(|l| !l.starts_with('%')).collect();
    assert!(mtx.starts_with("%%MatrixMarket matrix coordinate real general"));
    assert_eq!(lines[0], format!("{n} {n} {nnz}"));
    assert_eq!(lines.len(), 1 + nnz);
    let cells: Vec<usize> = std::fs::read_to_string(dir.join("unknown_cell.txt")).unwrap().lines().map(|l| l.parse().unwrap()).collect();
    assert_eq!(cells.len(), n);
    assert!(cells.windows(2).all(|w| w[0] < w[1]) && *cells.last().unwrap() < 30 * 30 * 30);
    assert!(!std::fs::read_dir(&dir).unwrap().any(|e| e.unwrap().path().to_string_lossy().ends_with(".tmp")), "temporary files left");
    // The direct and an iterative solver both reach their tolerance on the file's system.
    let (ok, out, err) = tflip(&["bench-system", d, "--solvers", "sparse-lu,bicgstab-ilu0"]);
    assert!(ok, "{err}");
    let rows: Vec<&str> = out.lines().filter(|l| l.contains("| sparse-lu |") || l.contains("| bicgstab-ilu0 |")).collect();
    assert_eq!(rows.len(), 2, "{out}");
    for r in rows {
        let res: f64 = r.split('|').nth(7).unwrap().trim().parse().unwrap_or_else(|_| panic!("no residual in {r}"));
        assert!(res <= 1e-10, "{r}");
    }
    // The AMG rows name the hierarchy's own setup time, a part of the solve's.
    let (ok, out, err) = tflip(&["bench-system", d, "--solvers", "bicgstab-amg"]);
    assert!(ok, "{err}");
    let row = out.lines().find(|l| l.contains("| bicgstab-amg (setup ")).unwrap_or_else(|| panic!("no AMG row with its setup: {out}"));
    let cols: Vec<&str> = row.split('|').map(str::trim).collect();
    let setup: f64 = cols[4].trim_start_matches("bicgstab-amg (setup ").trim_end_matches(" s)").parse().unwrap_or_else(|_| panic!("{row}"));
    let total: f64 = cols[5].parse().unwrap_or_else(|_| panic!("{row}"));
    assert!(setup > 0.0 && setup.is_finite() && total > 0.0, "{row}");
    // `--repeat N` solves N times and prints one row per solver, the fastest, saying so.
    let (ok, out, err) = tflip(&["bench-system", d, "--solvers", "bicgstab-ilu0,bicgstab-amg", "--repeat", "3"]);
    assert!(ok, "{err}");
    assert!(out.lines().next().is_some_and(|l| l.ends_with("the fastest of 3 solves each")), "{out}");
    assert_eq!(out.lines().filter(|l| l.contains("| bicgstab-ilu0 |")).count(), 1, "{out}");
    assert_eq!(out.lines().filter(|l| l.contains("| bicgstab-amg (setup ")).count(), 1, "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn export_and_bench_report_bad_input() {
    let (ok, _, err) = tflip(&["export-system", SCENE, "--step", "0", "--out", "/tmp/x"]);
    assert!(!ok && err.contains("--step must be at least 1"), "{err}");
    let empty = std::env::temp_dir().join(format!("tflip-empty-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let (ok, out, err) = tflip(&["bench-system", empty.to_str().unwrap()]);
    assert!(!ok && err.contains("matrix.mtx: no such file"), "{err}");
    assert!(out.is_empty(), "a folder that is not an export fails before the table: {out}");
    let (ok, _, err) = tflip(&["bench-system", empty.to_str().unwrap(), "--repeat", "0"]);
    assert!(!ok && err.contains("invalid value '0' for '--repeat"), "{err}");
    std::fs::write(empty.join("matrix.mtx"), "%%MatrixMarket matrix coordinate real general\n2 2 3\n1 1 1.0\n").unwrap();
    std::fs::write(empty.join("rhs.mtx"), "%%MatrixMarket matrix array real general\n2 1\n1\n1\n").unwrap();
    let (ok, _, err) = tflip(&["bench-system", empty.to_str().unwrap()]);
    assert!(!ok && err.contains("1 entries for nnz = 3"), "{err}");
    std::fs::remove_dir_all(&empty).ok();
}

#[test]
fn bench_step_prints_every_stage_against_the_measured_bandwidth() {
    let (ok, out, err) = tflip(&["bench-step", SCENE, "--steps", "2"]);
    assert!(ok, "{err}");
    assert!(out.contains("copy bandwidth measured now"), "{out}");
    for stage in ["sort", "p2g", "classify", "save-grid", "gravity", "surface-tensor", "projection", "g2p", "advect-tensor"] {
        let row = out.lines().find(|l| l.starts_with(&format!("| {stage} |"))).unwrap_or_else(|| panic!("no {stage} row:\n{out}"));
        let ratio: f64 = row.split('|').nth(6).unwrap().trim().parse().unwrap();
        assert!(ratio.is_finite() && ratio > 0.0, "{row}");
    }
}

/// `--scaling` runs the same steps on one thread and on two, both ending in the same state.
#[test]
fn bench_step_scaling_times_the_same_steps_on_one_and_two_threads() {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip"))
        .args(["bench-step", SCENE, "--steps", "2", "--scaling", "--rounds", "2"])
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("2 rounds (one thread, then 2)") && stdout.contains("every run ended in the same state"), "{stdout}");
    for stage in ["sort", "p2g", "projection", "g2p", "advect-tensor", "wall"] {
        let row = stdout.lines().find(|l| l.starts_with(&format!("| {stage} |"))).unwrap_or_else(|| panic!("no {stage} row:\n{stdout}"));
        let v: Vec<f64> = row.split('|').skip(2).take(3).map(|c| c.trim().parse().unwrap()).collect();
        assert!(v.iter().all(|x| x.is_finite() && *x > 0.0) && (v[2] - v[0] / v[1]).abs() <= 0.01 * v[2] + 0.005, "{row}");
    }
    let (ok, _, err) = tflip(&["bench-step", SCENE, "--steps", "1", "--scaling", "--rounds", "0"]);
    assert!(!ok && err.contains("--rounds must be at least 1"), "{err}");
    let (ok, _, err) = tflip(&["bench-step", SCENE, "--steps", "1", "--rounds", "2"]);
    assert!(!ok && err.contains("--scaling"), "--rounds without --scaling: {err}");
}

/// `bench-machine` times every probe on one thread and on all of the pool's, and its ratio is
/// the threads' throughput over one thread's (`threads × t₁ / t_all`, from the printed times).
#[test]
fn bench_machine_prints_each_probe_on_one_and_all_threads() {
    let out =
        Command::new(env!("CARGO_BIN_EXE_tflip")).args(["bench-machine", "--rounds", "1"]).env("RAYON_NUM_THREADS", "2").output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("2 rayon threads"), "{stdout}");
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| probe")).collect();
    assert_eq!(rows.len(), 5, "{stdout}");
    let ms = |cell: &str| -> f64 { cell.trim().split(" ms").next().unwrap().parse().unwrap() };
    for row in rows {
        let c: Vec<&str> = row.split('|').collect();
        let (one, all, ratio): (f64, f64, f64) = (ms(c[3]), ms(c[4]), c[5].trim().parse().unwrap());
        assert!(one > 0.0 && all > 0.0, "{row}");
        assert!((ratio - 2.0 * one / all).abs() <= 0.01 * ratio + 0.01, "{row}");
    }
    let (ok, _, err) = tflip(&["bench-machine", "--rounds", "0"]);
    assert!(!ok && err.contains("--rounds must be at least 1"), "{err}");
}
