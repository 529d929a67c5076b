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
}
