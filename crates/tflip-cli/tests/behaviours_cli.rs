//! `tflip behaviours`: a short window end to end, and its errors.
use std::process::Command;

fn tflip(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tflip")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string())
}

#[test]
fn behaviours_prints_rows_and_refuses_bad_input() {
    let scenes = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes");
    let out = std::env::temp_dir().join(format!("tflip-behaviours-{}.md", std::process::id()));
    let (ok, stdout, err) = tflip(&[
        "behaviours",
        "--scenes",
        scenes,
        "--only",
        "discontinuous",
        "--frames",
        "3",
        "--reading",
        "acceleration",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    // Three frames are too few for the fluid to reach the field: the row says so and fails.
    assert!(stdout.contains("tensor advection read as Acceleration"), "{stdout}");
    assert!(
        stdout.contains("| 5.2.3 discontinuous |") && stdout.contains("not within 3 frames") && stdout.contains("**does not hold**"),
        "{stdout}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap().trim(), stdout.trim());
    // stderr is a pipe here: progress comes as whole lines, not carriage-return rewrites.
    assert!(!err.contains('\r') && err.lines().any(|l| l.ends_with(": frame 3/3")), "{err:?}");
    std::fs::remove_file(&out).ok();
    let (ok, _, err) = tflip(&["behaviours", "--scenes", scenes, "--only", "nothing"]);
    assert!(!ok && err.contains("no experiment matches 'nothing' (have cube, pool, dam, cloth"), "{err}");
    let (ok, _, err) = tflip(&["behaviours", "--reading", "sideways"]);
    assert!(!ok && err.contains("expected \"path\" or \"acceleration\", got 'sideways'"), "{err}");
    let (ok, _, err) = tflip(&["behaviours", "--frames", "0"]);
    assert!(!ok && err.contains("--frames must be at least 1"), "{err}");
}
