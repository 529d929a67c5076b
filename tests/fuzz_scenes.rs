//! Fuzzing the scene parser and validator: mutated published and test scenes (extreme and
//! non-finite numbers, path-like and odd strings, deleted, duplicated and injected lines,
//! random bytes) must each be accepted or refused with an error — never a panic, an abort or
//! a hang. Accepted small scenes are also built and stepped once.
//!
//! `TFLIP_FUZZ_CASES` sets the number of inputs (default 20,000 in the suite; README gives the
//! documented 100,000-input run). A watchdog aborts the process, printing the input, if one
//! input takes more than 20 s.
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tflip::scene;
use tflip::sim::rng::Rng;

const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "3",
    "0.5",
    "1e-300",
    "-1e-300",
    "1e300",
    "-1e300",
    "1e308",
    "1.7976931348623157e308",
    "nan",
    "inf",
    "-inf",
    "+nan",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "4294967296",
    "65536",
    "65537",
    "3000",
    "1e9",
    "1000000000",
    "1e-9",
    "5e-324",
    "0.0",
    "-0.0",
    "100000",
    "2000",
    "29",
    "30",
    "31",
    "-30",
];
const STRINGS: &[&str] = &[
    "",
    "../x",
    "../../x",
    "/abs/x",
    ".",
    "..",
    "nan",
    "face-edge",
    "face",
    "isotropic",
    "faces-only",
    "face-literal",
    "pcg-amg",
    "bicgstab-amg",
    "lu",
    "j<=i",
    "all",
    "zero",
    "unchanged",
    "x",
    "z",
    "é",
    "a/b",
    "spiral",
];
const SNIPPETS: &[&str] = &[
    "[[emitters]]\nregion = { min = [1, 1, 1], max = [3, 3, 3] }\nrate = 1e300\nend = 1e308",
    "[[emitters]]\nregion = { min = [1, 1, 1], max = [3, 3, 3] }\nrate = 1e8\nend = 1e6\nvelocity = [1e300, 0.0, 0.0]",
    "[[emitters]]\nregion = { min = [1, 1, 1], max = [3, 3, 3] }\nrate = 100.0\nend = 1.0\nforce = [inf, 0.0, 0.0]",
    "[[tensors]]\nkind = \"circular\"\ncentre = [nan, 1e308]\nk_min = 0\nk_max = 2\neigenvalues = [1.0, 0.1, 0.1]",
    "[[tensors]]\nkind = \"tubes\"\nk_min = 0\nk_max = 2\nbackground = 0.1\ncount = 1000000000\nradius = 1e300\nangle_min = 0.0\nangle_max = 89.0\nseed = 1",
    "[[tensors]]\nkind = \"paraboloid\"\nlambda3 = 1e-300",
    "[[tensors]]\nkind = \"uniform\"\ntensor = { isotropic = 1e300 }",
    "[[tensors]]\nkind = \"layer\"\naxis = \"q\"\nindex = -1\ntensor = { eigenvalues = [1.0, 1.0, 0.0] }",
    "[[solids]]\nmin = [-9223372036854775808, 0, 0]\nmax = [9223372036854775807, 1, 1]",
    "[effects]\ntop_push = 1e300\nradial = { centre = [inf, 0.0, 0.0], strength = 1e300 }",
    "[grid]\nsize = [65536, 65536, 65536]",
    "[time]\ndt = 1e-300\nframes = 18446744073709551615",
];

fn pick<'a>(rng: &mut Rng, v: &[&'a str]) -> &'a str {
    v[(rng.next_u64() % v.len() as u64) as usize]
}

/// Byte ranges `[start, end)` of tokens.
type Spans = Vec<(usize, usize)>;

/// Byte ranges of number-like and string tokens.
fn tokens(text: &str) -> (Spans, Spans) {
    let b = text.as_bytes();
    let (mut nums, mut strs) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'#' {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'"' {
            let s = i + 1;
            i += 1;
            while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
                i += 1;
            }
            strs.push((s, i));
            i += 1;
        } else if b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit()) {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || matches!(b[i], b'.' | b'-' | b'+' | b'_')) {
                i += 1;
            }
            nums.push((s, i));
        } else {
            i += 1;
        }
    }
    (nums, strs)
}

fn mutate(rng: &mut Rng, seed: &str) -> String {
    let mut t = seed.to_string();
    for _ in 0..1 + rng.next_u64() % 3 {
        let (nums, strs) = tokens(&t);
        let lines: Vec<&str> = t.lines().collect();
        let choice = rng.next_u64() % 8;
        t = match choice {
            0..=2 if !nums.is_empty() => {
                let (s, e) = nums[(rng.next_u64() % nums.len() as u64) as usize];
                format!("{}{}{}", &t[..s], pick(rng, NUMBERS), &t[e..])
            }
            3 if !strs.is_empty() => {
                let (s, e) = strs[(rng.next_u64() % strs.len() as u64) as usize];
                format!("{}{}{}", &t[..s], pick(rng, STRINGS), &t[e..])
            }
            4 if !lines.is_empty() => {
                let k = (rng.next_u64() % lines.len() as u64) as usize;
                lines.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, l)| *l).collect::<Vec<_>>().join("\n")
            }
            5 if !lines.is_empty() => {
                let k = (rng.next_u64() % lines.len() as u64) as usize;
                let mut v = lines.clone();
                v.insert(k, lines[k]);
                v.join("\n")
            }
            6 => format!("{t}\n{}\n", pick(rng, SNIPPETS)),
            _ => {
                let mut b = t.into_bytes();
                if !b.is_empty() {
                    let k = (rng.next_u64() % b.len() as u64) as usize;
                    b[k] = (rng.next_u64() % 128) as u8;
                }
                String::from_utf8_lossy(&b).into_owned()
            }
        };
    }
    t
}

fn seeds() -> Vec<String> {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut v = Vec::new();
    for dir in ["scenes", "tests/scenes"] {
        let mut paths: Vec<_> = std::fs::read_dir(format!("{root}/{dir}")).unwrap().map(|e| e.unwrap().path()).collect();
        paths.sort();
        for p in paths.into_iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
            v.push(std::fs::read_to_string(p).unwrap());
        }
    }
    v
}

#[derive(Default, Debug)]
struct Tally {
    inputs: usize,
    refused: usize,
    accepted: usize,
    built: usize,
    stepped: usize,
    step_errors: usize,
    panics: Vec<String>,
}

#[test]
fn mutated_scenes_are_accepted_or_refused_never_crash_or_hang() {
    let cases: usize = std::env::var("TFLIP_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000);
    let seeds = seeds();
    assert!(seeds.len() >= 20, "scenes/ and tests/scenes/ give the seeds");
    // Watchdog: the start time (ms since `t0`, +1) of the input being processed, 0 when idle.
    let t0 = std::time::Instant::now();
    let busy = Arc::new(AtomicU64::new(0));
    let current = Arc::new(Mutex::new(String::new()));
    {
        let (busy, current) = (busy.clone(), current.clone());
        std::thread::spawn(move || loop {
            std::thread::sleep(std::time::Duration::from_millis(500));
            let s = busy.load(Ordering::SeqCst);
            if s > 0 && t0.elapsed().as_millis() as u64 + 1 - s > 20_000 {
                eprintln!("fuzz: an input took more than 20 s (a hang):\n{}", current.lock().unwrap());
                std::process::abort();
            }
        });
    }
    let prev_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {})); // panics are collected and reported below
    let mut rng = Rng::new(0x7f11_2026);
    let mut tally = Tally::default();
    for _ in 0..cases {
        let seed = &seeds[(rng.next_u64() % seeds.len() as u64) as usize];
        let text = mutate(&mut rng, seed);
        *current.lock().unwrap() = text.clone();
        busy.store(t0.elapsed().as_millis() as u64 + 1, Ordering::SeqCst);
        tally.inputs += 1;
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let Ok(s) = scene::parse(&text, "fuzz.toml") else { return (false, false, false, false) };
            // Build and step only what is small (the suite's time); validation covers the rest.
            if s.resources(1).cells > 16 * 16 * 16 || s.initial_particles() > 40_000 {
                return (true, false, false, false);
            }
            let mut sim = scene::build(s);
            let ok = sim.pipeline.step(&mut sim.state).is_ok();
            (true, true, true, !ok)
        }));
        busy.store(0, Ordering::SeqCst);
        match outcome {
            Ok((accepted, built, stepped, step_error)) => {
                if accepted {
                    tally.accepted += 1;
                } else {
                    tally.refused += 1;
                }
                tally.built += built as usize;
                tally.stepped += stepped as usize;
                tally.step_errors += step_error as usize;
            }
            Err(p) => {
                let msg =
                    p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
                tally.panics.push(format!("panic: {msg}\n--- input ---\n{text}"));
            }
        }
    }
    std::panic::set_hook(prev_hook);
    eprintln!(
        "fuzz: {} inputs in {:.1} s: {} refused, {} accepted ({} built, {} stepped, {} step errors), {} panics",
        tally.inputs,
        t0.elapsed().as_secs_f64(),
        tally.refused,
        tally.accepted,
        tally.built,
        tally.stepped,
        tally.step_errors,
        tally.panics.len()
    );
    assert!(tally.panics.is_empty(), "{} panics; first:\n{}", tally.panics.len(), tally.panics[0]);
    assert!(tally.accepted > cases / 20 && tally.refused > cases / 20, "the mutations should give both outcomes: {tally:?}");
    assert!(tally.stepped > 0, "some accepted inputs should be stepped: {tally:?}");
}
