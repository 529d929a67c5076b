//! `tflip mask` end to end: the documented input forms, the output shape, clear errors.
use std::process::Command;

fn tflip(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

fn weights(stdout: &str) -> Vec<f64> {
    let v: serde_json::Value = serde_json::from_str(stdout).unwrap();
    v["weights"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn identity_block_prints_the_19_point_stencil() {
    let (ok, out, err) = tflip(&["mask", "--method", "face-edge", "--eigenvalues", "1,1,1"]);
    assert!(ok, "{err}");
    let w = weights(&out);
    assert_eq!(w.len(), 27);
    assert!((w[13] + 4.0).abs() < 1e-13);
    assert!((w[4] - 1.0 / 3.0).abs() < 1e-14 && (w[1] - 1.0 / 6.0).abs() < 1e-14 && w[0] == 0.0);
}

#[test]
fn tensors_file_and_h_scaling() {
    let dir = std::env::temp_dir().join(format!("tflip-mask-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("block.json");
    // Uniform planar block given as 27 matrices; offset (1,0,0) (index 22) gets a gain of 2.
    let mut ts = vec![[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1]; 27];
    ts[22] = [2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0];
    std::fs::write(&f, serde_json::json!({ "tensors": ts }).to_string()).unwrap();
    let (ok, out, err) = tflip(&["mask", "--method", "isotropic", "--tensors", f.to_str().unwrap(), "--h", "0.5"]);
    assert!(ok, "{err}");
    let w = weights(&out);
    assert!((w[13] + 24.0).abs() < 1e-12, "isotropic ignores T, scales 1/h²: {}", w[13]);
    let (ok, out, _) = tflip(&["mask", "--method", "faces-only", "--tensors", f.to_str().unwrap()]);
    assert!(ok);
    let w = weights(&out);
    // face towards (1,0,0): mean tensor xx = (1 + 2)/2 = 1.5; towards (0,0,1): zz = 0.1.
    assert!((w[22] - 1.5).abs() < 1e-14 && (w[14] - 0.1).abs() < 1e-14, "{w:?}");
    // Errors name the problem.
    ts[5] = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0];
    std::fs::write(&f, serde_json::json!({ "tensors": ts }).to_string()).unwrap();
    let (ok, _, err) = tflip(&["mask", "--method", "face", "--tensors", f.to_str().unwrap()]);
    assert!(!ok && err.contains("tensor 5") && err.contains("not positive definite"), "{err}");
    std::fs::write(&f, r#"{"tensors": [[1,0,0,0,1,0,0,0,1]]}"#).unwrap();
    let (ok, _, err) = tflip(&["mask", "--method", "face", "--tensors", f.to_str().unwrap()]);
    assert!(!ok && err.contains("expected 27 tensors, found 1"), "{err}");
    let (ok, _, err) = tflip(&["mask", "--method", "face", "--tensors", "/nonexistent.json"]);
    assert!(!ok && err.contains("/nonexistent.json"), "{err}");
    let (ok, _, err) = tflip(&["mask", "--method", "diagonal", "--eigenvalues", "1,1,1"]);
    assert!(!ok && err.contains("unknown projection method"), "{err}");
    let (ok, _, err) = tflip(&["mask", "--method", "face", "--eigenvalues", "1,1,1", "--e1", "1,1,0"]);
    assert!(!ok && err.contains("not orthonormal"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn nested_matrices_are_accepted_and_non_finite_weights_refused() {
    let dir = std::env::temp_dir().join(format!("tflip-mask-nested-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("nested.json");
    let flat = dir.join("flat.json");
    let planar = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.1]];
    std::fs::write(&f, serde_json::json!({ "tensors": vec![planar; 27] }).to_string()).unwrap();
    std::fs::write(&flat, serde_json::json!({ "tensors": vec![[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1]; 27] }).to_string()).unwrap();
    let (ok, nested_out, err) = tflip(&["mask", "--method", "face-edge", "--tensors", f.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, flat_out, err) = tflip(&["mask", "--method", "face-edge", "--tensors", flat.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert_eq!(weights(&nested_out), weights(&flat_out), "nested rows are read row by row");
    std::fs::write(&f, r#"{"tensors": [[[1,0],[0,1]]]}"#).unwrap();
    let (ok, _, err) = tflip(&["mask", "--method", "face", "--tensors", f.to_str().unwrap()]);
    assert!(!ok && err.contains("9 numbers row-major or 3 rows of 3"), "{err}");
    for h in ["1e-300", "1e-160"] {
        let (ok, out, err) = tflip(&["mask", "--method", "face-edge", "--eigenvalues", "1,1,1", "--h", h]);
        assert!(!ok && out.is_empty() && err.contains("beyond floating point") && err.contains(h), "--h {h}: {out} {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Fuzzing the mask's JSON input: mutated tensor files (extreme, non-finite and missing
/// numbers, cut and spliced text) end with the weights or an error, never a panic, a signal
/// or a hang. `TFLIP_FUZZ_MASK_CASES` sets the count (default 300).
#[test]
fn mutated_tensor_files_give_weights_or_errors_never_crashes() {
    let cases: usize = std::env::var("TFLIP_FUZZ_MASK_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(300);
    let dir = std::env::temp_dir().join(format!("tflip-mask-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("t.json");
    let flat = serde_json::json!({ "tensors": vec![[1.0, 0.2, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0, 0.1]; 27] }).to_string();
    let nested = serde_json::json!({ "tensors": vec![[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e-5]]; 27] }).to_string();
    let extremes = [
        "0.5",
        "2.0",
        "1e-3",
        "1e3",
        "1e308",
        "-1e308",
        "1e-308",
        "0",
        "-1",
        "NaN",
        "Infinity",
        "null",
        "\"1\"",
        "[]",
        "1e400",
        "5e-324",
        "123456789012345678901234567890",
    ];
    let mut rng = tflip_sim::rng::Rng::new(0x2026_1213);
    let mut next = move || rng.next_u64();
    let (mut ok_n, mut err_n) = (0, 0);
    for case in 0..cases {
        let mut t = if next() % 2 == 0 { flat.clone() } else { nested.clone() };
        for _ in 0..1 + next() % 3 {
            let numbers: Vec<(usize, usize)> = {
                let b = t.as_bytes();
                let mut v = Vec::new();
                let mut i = 0;
                while i < b.len() {
                    if b[i].is_ascii_digit() || b[i] == b'-' {
                        let s = i;
                        while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'-' | b'e' | b'+')) {
                            i += 1;
                        }
                        v.push((s, i));
                    } else {
                        i += 1;
                    }
                }
                v
            };
            t = match next() % 4 {
                0 | 1 if !numbers.is_empty() => {
                    let (s, e) = numbers[(next() % numbers.len() as u64) as usize];
                    format!("{}{}{}", &t[..s], extremes[(next() % extremes.len() as u64) as usize], &t[e..])
                }
                2 => t[..(next() % t.len() as u64) as usize].to_string(),
                _ => {
                    let k = (next() % t.len() as u64) as usize;
                    let mut b = t.into_bytes();
                    b.remove(k);
                    String::from_utf8_lossy(&b).into_owned()
                }
            };
        }
        std::fs::write(&f, &t).unwrap();
        let method = ["face-edge", "face", "faces-only", "isotropic", "face-literal"][case % 5];
        let t0 = std::time::Instant::now();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_tflip"))
            .args(["mask", "--method", method, "--tensors", f.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(t0.elapsed().as_secs() < 10, "case {case} took {:?}: {t}", t0.elapsed());
        match out.status.code() {
            Some(0) => {
                let w = weights(&String::from_utf8(out.stdout).unwrap());
                assert!(w.len() == 27 && w.iter().all(|x| x.is_finite()), "case {case}: {w:?} from {t}");
                ok_n += 1;
            }
            Some(1) => err_n += 1,
            other => panic!("case {case}: exit {other:?} ({}) for input {t}", String::from_utf8_lossy(&out.stderr)),
        }
    }
    eprintln!("mask fuzz: {cases} inputs, {ok_n} gave weights, {err_n} errors");
    assert!(ok_n > 0 && err_n > 0, "both outcomes expected: {ok_n} / {err_n}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `tflip mask | head -0`: a print to a closed pipe ends the process by SIGPIPE, quietly, as
/// other Unix tools end; it must not panic (Rust's default ignores SIGPIPE, so `println!`
/// would fail and panic, exit 101). The pipe's read end is closed before the process starts,
/// so its first print finds it closed, with no race.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn a_print_to_a_closed_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_tflip"))
        .args(["mask", "--method", "face-edge", "--eigenvalues", "1,1,1"])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.signal(), Some(13), "ended by SIGPIPE, not {:?}: {err}", out.status);
}
