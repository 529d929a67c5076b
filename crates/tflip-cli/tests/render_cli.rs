//! `tflip render` end to end: a run's folder to PNG pictures, and its errors.
use std::process::Command;

fn tflip(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string())
}

/// Width and height from a PNG's IHDR chunk (after the 8-byte signature).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn render_draws_the_frames_of_a_run() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/scenes/dam_small.toml");
    let dir = std::env::temp_dir().join(format!("tflip-render-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let (ok, _, err) = tflip(&["run", scene, "--frames", "2", "--out", d]);
    assert!(ok, "{err}");
    let (ok, out, err) = tflip(&["render", d, "--view", "x", "--pixels-per-cell", "8"]);
    assert!(ok, "{err}");
    assert!(out.contains("2 pictures") && err.contains("[2/2]"), "{out}{err}");
    let (ok, _, err) = tflip(&["render", d, "--frames", "2", "--slice", "j=4", "--out", &format!("{d}/sliced")]);
    assert!(ok, "{err}");
    // 15 cells at 8 px (or the default 640 / 15 = 42 px) along each picture axis, framed by
    // the margins (2 × 12) and the speed bar (120) across, the title (44) and margins down;
    // at least tall enough for the speed bar and legend (356).
    for (f, px) in [("pictures/frame_00001_x.png", 8), ("pictures/frame_00002_x.png", 8), ("sliced/frame_00002_y_j4.png", 42)] {
        let bytes = std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(png_size(&bytes), (15 * px + 24 + 120, (15 * px + 44 + 24).max(356)), "{f}");
    }
    let left: Vec<_> = std::fs::read_dir(dir.join("pictures")).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "only the two pictures, no temporary files: {left:?}");

    let (ok, _, err) = tflip(&["render", d, "--frames", "7"]);
    assert!(!ok && err.contains("frame 7 was not written (the run has frames 1..=2)"), "{err}");
    let (ok, _, err) = tflip(&["render", d, "--view", "z", "--slice", "i=3"]);
    assert!(!ok && err.contains("use --view x"), "{err}");
    let (ok, _, err) = tflip(&["render", d, "--slice", "k=15"]);
    assert!(!ok && err.contains("outside the grid"), "{err}");
    let (ok, _, err) = tflip(&["render", d, "--view", "w"]);
    assert!(!ok && err.contains("expected x, y or z"), "{err}");
    // A damaged grid index is an error; without one (a `--grid none` run) the solids are
    // just not drawn.
    std::fs::write(dir.join("grid.pvd"), "<DataSet timestep=\"x\" file=\"grid_00001.vti\"/>\n").unwrap();
    let (ok, _, err) = tflip(&["render", d, "--frames", "1"]);
    assert!(!ok && err.contains("grid.pvd") && err.contains("timestep 'x' is not a number"), "{err}");
    std::fs::remove_file(dir.join("grid.pvd")).unwrap();
    let (ok, _, err) = tflip(&["render", d, "--frames", "1"]);
    assert!(ok, "{err}");
    let (ok, _, err) = tflip(&["render", "/nonexistent/run"]);
    assert!(!ok && err.contains("/nonexistent/run: no particles.pvd"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
