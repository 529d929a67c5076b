//! Table 1 reproduced: each experiment run with its published grid, particles, Δt and
//! method, timed per frame on this machine.
use crate::experiments::{hms_string, Experiment, TABLE1};
use crate::runner::run;
use crate::shard::Shard;
use crate::HarnessError;
use serde::{Deserialize, Serialize};
use std::fmt::Write;
use std::path::Path;

pub struct Row {
    pub exp: Experiment,
    pub frames: usize,
    pub particles: usize,
    pub seconds_per_frame: f64,
    pub seconds: f64,
}

/// A row as written by a shard (`--json`) and read by the merge.
#[derive(Serialize, Deserialize)]
struct RowRecord {
    name: String,
    frames: usize,
    particles: usize,
    seconds_per_frame: f64,
    seconds: f64,
    /// The machine the row ran on (`machine::description`).
    #[serde(default)]
    machine: String,
}

/// The rows as JSON, each with the description of the machine that ran it.
pub fn to_json(rows: &[Row], machine: &str) -> String {
    let r: Vec<RowRecord> = rows
        .iter()
        .map(|r| RowRecord {
            name: r.exp.name.into(),
            frames: r.frames,
            particles: r.particles,
            seconds_per_frame: r.seconds_per_frame,
            seconds: r.seconds,
            machine: machine.to_string(),
        })
        .collect();
    serde_json::to_string_pretty(&r).expect("rows serialize") + "\n"
}

/// Merge shards' JSON (each a list of rows) into Table 1 order, with the distinct machine
/// descriptions found; a row twice is an error.
pub fn merge(jsons: &[(String, String)]) -> Result<(Vec<Row>, Vec<String>), HarnessError> {
    let mut rows: Vec<Row> = Vec::new();
    let mut machines: Vec<String> = Vec::new();
    for (file, text) in jsons {
        let recs: Vec<RowRecord> = serde_json::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        for r in recs {
            let exp = *TABLE1.iter().find(|e| e.name == r.name).ok_or_else(|| format!("{file}: unknown row '{}'", r.name))?;
            if rows.iter().any(|x| x.exp.name == r.name) {
                return Err(format!("{file}: row '{}' appears in more than one shard", r.name).into());
            }
            if !machines.contains(&r.machine) {
                machines.push(r.machine.clone());
            }
            rows.push(Row { exp, frames: r.frames, particles: r.particles, seconds_per_frame: r.seconds_per_frame, seconds: r.seconds });
        }
    }
    rows.sort_by_key(|r| TABLE1.iter().position(|e| e.name == r.exp.name));
    Ok((rows, machines))
}

/// Run the rows (all, or those whose name contains `only`; of those, the shard's) for
/// `frames` frames each (`None`: each scene's own frame count, 600).
pub fn run_table(
    scenes: &Path,
    frames: Option<usize>,
    only: Option<&str>,
    shard: Option<Shard>,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Vec<Row>, HarnessError> {
    let mut rows = Vec::new();
    let selected = TABLE1.iter().filter(|e| only.is_none_or(|o| e.name.contains(o) || e.scene.contains(o)));
    for (_, exp) in selected.enumerate().filter(|(k, _)| shard.is_none_or(|s| s.keeps(*k))) {
        let scene = tflip_scene::load(&scenes.join(exp.scene))?;
        let n = frames.unwrap_or(scene.time.frames);
        let r = run(scene, n, |f| progress(exp.name, f, n)).map_err(|e| format!("{}: {e}", exp.name))?;
        rows.push(Row {
            exp: *exp,
            frames: n,
            particles: r.metrics.last().map_or(r.particles_start, |m| m.particles),
            seconds_per_frame: r.seconds_per_frame(),
            seconds: r.seconds,
        });
    }
    if rows.is_empty() {
        return Err(format!("--only {:?} (with the shard) matches no experiment", only.unwrap_or("")).into());
    }
    Ok(rows)
}

/// The Markdown table: published beside measured, with this machine's description.
pub fn markdown(rows: &[Row], machine: &str) -> String {
    let mut s = format!(
        "Table 1 of the thesis (AMD Ryzen 5 3600, 6 cores) beside this run ({machine}).\n\
         Measured s/frame over the frames run; the 600-frame total is projected from it.\n\n\
         | experiment | grid | particles (published) | particles (run end) | tensor | Δt | published s/frame | measured s/frame | measured / published | published total | projected total (600 frames) | frames run |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let e = &r.exp;
        writeln!(
            s,
            "| {} ({}) | {}³ | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {} | {} | {} |",
            e.name,
            e.section,
            e.grid,
            e.particles,
            r.particles,
            e.tensor,
            e.dt,
            e.seconds_per_frame,
            r.seconds_per_frame,
            r.seconds_per_frame / e.seconds_per_frame,
            hms_string(e.total_seconds),
            hms_string(r.seconds_per_frame * 600.0),
            r.frames
        )
        .unwrap();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str, spf: f64) -> Row {
        Row { exp: *TABLE1.iter().find(|e| e.name == name).unwrap(), frames: 7, particles: 11, seconds_per_frame: spf, seconds: 7.0 * spf }
    }

    #[test]
    fn shards_merge_into_table_order_and_a_row_twice_is_refused() {
        let a = to_json(&[row("dam", 0.5), row("new (face+edge)", 0.1)], "machine A");
        let b = to_json(&[row("pool", 0.2)], "machine B");
        let (rows, machines) = merge(&[("a".into(), a.clone()), ("b".into(), b)]).unwrap();
        let names: Vec<&str> = rows.iter().map(|r| r.exp.name).collect();
        assert_eq!(names, ["pool", "dam", "new (face+edge)"]);
        assert_eq!(machines, ["machine A", "machine B"]);
        assert_eq!((rows[1].frames, rows[1].particles, rows[1].seconds_per_frame), (7, 11, 0.5));
        assert!(matches!(merge(&[("a".into(), a.clone()), ("again".into(), a)]), Err(e) if e.to_string().contains("more than one shard")));
        assert!(merge(&[(
            "x".into(),
            "[{\"name\": \"nope\", \"frames\": 1, \"particles\": 1, \"seconds_per_frame\": 1.0, \"seconds\": 1.0}]".into()
        )])
        .is_err());
    }

    /// The derived columns: measured / published and the 600-frame projection from the frames
    /// run (dam: 0.367 s/frame against 3.67 published is 0.100; 600 × 0.367 s = 0:03:40).
    #[test]
    fn derived_columns_are_the_ratio_and_the_600_frame_projection() {
        let md = markdown(&[row("dam", 0.367)], "test machine");
        let line = md.lines().find(|l| l.starts_with("| dam")).unwrap();
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert_eq!(cells[7], "3.670", "published s/frame: {line}");
        assert_eq!(cells[8], "0.367", "measured s/frame: {line}");
        assert_eq!(cells[9], "0.100", "ratio: {line}");
        assert_eq!(cells[10], "0:36:43", "published total: {line}");
        assert_eq!(cells[11], "0:03:40", "projected total: {line}");
        assert_eq!(cells[12], "7", "frames run: {line}");
        assert!(md.contains("test machine"));
    }
}
