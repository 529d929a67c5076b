//! `tflip bench-system DIR...`: solve systems written by `tflip export-system` with tflip's
//! solvers and, in the same run, with PyAMG's smoothed aggregation (`--python`), and print
//! the ratio.
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use tflip_linsolve::{CsrMatrix, SolverKind, SolverParams};

#[derive(Args)]
pub struct BenchSystemArgs {
    /// Directories written by `tflip export-system`.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// tflip solvers to run (SPD-only solvers are skipped on unsymmetric matrices).
    #[arg(long, value_delimiter = ',', default_value = "bicgstab-ilu0,bicgstab-milu0,bicgstab-amg,pcg-ic0,pcg-milu0,pcg-amg")]
    solvers: Vec<SolverKind>,
    #[arg(long, default_value_t = 1e-10)]
    tol: f64,
    /// A Python with PyAMG (e.g. .venv/bin/python after `pip install -r
    /// pyref/bench/requirements.txt`); omit to skip PyAMG.
    #[arg(long)]
    python: Option<PathBuf>,
    /// Solve each system this many times with each solver (and PyAMG) and report the fastest
    /// (on a noisy machine the minimum is the steadiest figure); the AMG setup shown is the
    /// fastest of as many builds.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
}

fn header_and_lines(path: &Path) -> Result<(String, Vec<String>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines.next().ok_or_else(|| format!("{}: empty file", path.display()))?.to_string();
    Ok((header, lines.filter(|l| !l.starts_with('%')).map(str::to_string).collect()))
}

fn bad(path: &Path, what: &str) -> String {
    format!("{}: not a Matrix Market file of tflip export-system ({what})", path.display())
}

/// Read a `coordinate real general` Matrix Market matrix.
pub fn read_matrix(path: &Path) -> Result<CsrMatrix, String> {
    let (header, lines) = header_and_lines(path)?;
    if !header.to_lowercase().starts_with("%%matrixmarket matrix coordinate real general") {
        return Err(bad(path, "expected 'coordinate real general'"));
    }
    let size: Vec<usize> = lines
        .first()
        .ok_or_else(|| bad(path, "no size line"))?
        .split_whitespace()
        .map(|v| v.parse())
        .collect::<Result<_, _>>()
        .map_err(|_| bad(path, "size line"))?;
    let [nr, nc, nnz] = size[..] else { return Err(bad(path, "size line needs 3 numbers")) };
    if lines.len() != nnz + 1 {
        return Err(bad(path, &format!("{} entries for nnz = {nnz}", lines.len() - 1)));
    }
    let mut rows = vec![Vec::new(); nr];
    for (k, l) in lines[1..].iter().enumerate() {
        let f: Vec<&str> = l.split_whitespace().collect();
        let parse =
            || -> Option<(usize, usize, f64)> { Some((f.first()?.parse().ok()?, f.get(1)?.parse().ok()?, f.get(2)?.parse().ok()?)) };
        let (i, j, v) = parse().ok_or_else(|| bad(path, &format!("entry {}", k + 1)))?;
        if i == 0 || j == 0 || i > nr || j > nc {
            return Err(bad(path, &format!("entry {} index out of range", k + 1)));
        }
        rows[i - 1].push((j - 1, v));
    }
    Ok(CsrMatrix::from_rows(nc, rows))
}

/// Read an `array real general` Matrix Market column vector.
pub fn read_vector(path: &Path) -> Result<Vec<f64>, String> {
    let (header, lines) = header_and_lines(path)?;
    if !header.to_lowercase().starts_with("%%matrixmarket matrix array real general") {
        return Err(bad(path, "expected 'array real general'"));
    }
    let n: usize = lines.first().and_then(|l| l.split_whitespace().next()?.parse().ok()).ok_or_else(|| bad(path, "size line"))?;
    let v: Vec<f64> = lines[1..].iter().map(|l| l.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad(path, "value"))?;
    if v.len() != n {
        return Err(bad(path, &format!("{} values for n = {n}", v.len())));
    }
    Ok(v)
}

pub fn run(a: BenchSystemArgs) -> Result<(), String> {
    let repeat = a.repeat as usize;
    // A folder that is not an export fails before the table starts (a malformed file in one
    // still fails when it is read, after the systems before it).
    for d in &a.dirs {
        for f in ["matrix.mtx", "rhs.mtx"] {
            let p = d.join(f);
            if !p.is_file() {
                return Err(format!("{}: no such file (bench-system reads the folders `tflip export-system` writes)", p.display()));
            }
        }
    }
    println!(
        "# tflip bench-system: {}, {} rayon threads, rtol {:e}, {}",
        tflip_harness::machine::description(),
        rayon::current_num_threads(),
        a.tol,
        if repeat == 1 { "one solve each".to_string() } else { format!("the fastest of {repeat} solves each") }
    );
    println!("| system | unknowns | nnz | solver | seconds | iterations | rel. residual | PyAMG s / this s |");
    println!("|---|---|---|---|---|---|---|---|");
    let params = SolverParams { rel_tol: a.tol, max_iters: 2000 };
    for d in &a.dirs {
        let m = read_matrix(&d.join("matrix.mtx"))?;
        let b = read_vector(&d.join("rhs.mtx"))?;
        if b.len() != m.nrows {
            return Err(format!("{}: rhs has {} values for {} rows", d.display(), b.len(), m.nrows));
        }
        let name = d.file_name().map_or_else(|| d.display().to_string(), |n| n.to_string_lossy().into_owned());
        let symmetric = m.asymmetry() <= 1e-12;
        let pyamg = match &a.python {
            None => None,
            Some(py) => {
                let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pyref/bench/pyamg_solve.py");
                let out = Command::new(py)
                    .arg(&script)
                    .arg(d)
                    .arg(a.tol.to_string())
                    .arg(repeat.to_string())
                    .output()
                    .map_err(|e| format!("{}: {e}", py.display()))?;
                if !out.status.success() {
                    return Err(format!("PyAMG on {}: {}", d.display(), String::from_utf8_lossy(&out.stderr)));
                }
                let v: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| format!("PyAMG output: {e}"))?;
                Some(v)
            }
        };
        let py_total = pyamg.as_ref().map(|v| v["setup_s"].as_f64().unwrap_or(0.0) + v["solve_s"].as_f64().unwrap_or(0.0));
        // The AMG solvers build their hierarchy inside the timed solve, as PyAMG's total
        // includes its setup; the hierarchy is also built once alone, just before, to show
        // its share (the same deterministic hierarchy the solve builds).
        let amg_setup = if a.solvers.iter().any(|k| k.uses_amg()) {
            let mut best: Option<f64> = None;
            for _ in 0..repeat {
                let t = Instant::now();
                let h = tflip_linsolve::Amg::new(&m);
                let s = t.elapsed().as_secs_f64();
                if h.is_err() {
                    best = None;
                    break;
                }
                best = Some(best.map_or(s, |b| b.min(s)));
            }
            best
        } else {
            None
        };
        for &kind in &a.solvers {
            if kind.needs_spd() && !symmetric {
                println!("| {name} | {} | {} | {} | – | – | – | skipped: unsymmetric |", m.nrows, m.nnz(), kind.name());
                continue;
            }
            let mut x = vec![0.0; m.nrows];
            // The fastest of `repeat` solves (each from zero: the same deterministic result).
            let (mut r, mut s) = (None, f64::INFINITY);
            for _ in 0..repeat {
                let t = Instant::now();
                let res = kind.build(params).solve(&m, &b, &mut x);
                s = s.min(t.elapsed().as_secs_f64());
                let failed = res.is_err();
                r = Some(res);
                if failed {
                    break;
                }
            }
            let r = r.expect("at least one solve");
            let label = match amg_setup {
                Some(setup) if kind.uses_amg() => format!("{} (setup {} s)", kind.name(), secs(setup)),
                _ => kind.name().to_string(),
            };
            match r {
                Ok(info) => println!(
                    "| {name} | {} | {} | {label} | {} | {} | {:.2e} | {} |",
                    m.nrows,
                    m.nnz(),
                    secs(s),
                    info.iterations,
                    info.rel_residual,
                    py_total.map_or("–".into(), |p| format!("{:.2}", p / s))
                ),
                Err(e) => println!("| {name} | {} | {} | {} | {} | – | – | failed: {e} |", m.nrows, m.nnz(), kind.name(), secs(s)),
            }
        }
        if let (Some(v), Some(total)) = (&pyamg, py_total) {
            println!(
                "| {name} | {} | {} | PyAMG SA + {} (setup {} s) | {} | {} | {:.2e} | 1 |",
                m.nrows,
                m.nnz(),
                v["accel"].as_str().unwrap_or("?"),
                secs(v["setup_s"].as_f64().unwrap_or(f64::NAN)),
                secs(total),
                v["iterations"],
                v["rel_residual"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}

/// Seconds in fixed notation with three decimals, more below 0.1 s so that three
/// significant figures remain (a small system's millisecond solves are told apart): 0.450,
/// 0.00213, 1.500.
fn secs(s: f64) -> String {
    let digits = if s.is_finite() && s > 0.0 { (2 - s.log10().floor() as i64).max(3) as usize } else { 3 };
    format!("{s:.digits$}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn seconds_keep_three_significant_figures() {
        assert_eq!(super::secs(0.45), "0.450");
        assert_eq!(super::secs(0.002134), "0.00213");
        assert_eq!(super::secs(1.5), "1.500");
        assert_eq!(super::secs(f64::NAN), "NaN");
    }
}
