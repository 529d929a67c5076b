//! `tflip bench-machine`: what the second (and every further) thread gives on this machine,
//! for the memory access patterns the step's kernels make.
//!
//! Each probe does a fixed amount of work on data of its own: once on one thread, then on
//! every thread of rayon's pool at once (each thread the same work on its own copy of the
//! data), in alternated rounds, the minimum of each. The throughput ratio is
//! `threads × t₁ / t_all`: the thread count where the threads do not slow each other, 1
//! where a shared resource (memory, a shared cache, the host) was already saturated by one.
//! Nothing here touches the simulator; it tells which of the step's parallel stages can
//! scale here at all (the particle transfers and the triangular solves read and write far
//! beyond a core's own cache). The probes' data take about 121 MiB per thread (printed in
//! the header), allocated before any timing.
use clap::Args;
use std::time::Instant;

#[derive(Args)]
pub struct BenchMachineArgs {
    /// Alternated rounds of one thread and all threads; the minimum of each is printed.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
}

/// One probe: its name, the data each thread works on, how its rate is printed, and the
/// work (on thread `t`'s data).
struct Probe<'a> {
    name: &'a str,
    working_set: &'a str,
    /// The rate from the seconds of one thread's work, e.g. "24.1 GB/s".
    rate: Box<dyn Fn(f64) -> String + 'a>,
    work: Box<dyn Fn(usize) -> f64 + Sync + 'a>,
}

/// `n` pseudo-random indices below `m` (the simulator's seeded generator: the same every run).
fn indices(n: usize, m: usize, seed: u64) -> Vec<u32> {
    let mut rng = tflip_sim::rng::Rng::new(seed);
    (0..n).map(|_| (rng.next_u64() % m as u64) as u32).collect()
}

/// A single cycle through `0..n` in a pseudo-random order: `next[i]` is the element after
/// `i` (a pointer chase: every read waits for the one before).
fn cycle(n: usize, seed: u64) -> Vec<u32> {
    let mut order: Vec<u32> = (0..n as u32).collect();
    let r = indices(n, usize::MAX >> 1, seed);
    for i in (1..n).rev() {
        order.swap(i, r[i] as usize % (i + 1));
    }
    let mut next = vec![0u32; n];
    for i in 0..n {
        next[order[i] as usize] = order[(i + 1) % n];
    }
    next
}

fn sum_stream(v: &[f64]) -> f64 {
    let mut s = [0.0; 8];
    for c in v.chunks_exact(8) {
        for k in 0..8 {
            s[k] += c[k];
        }
    }
    s.iter().sum()
}

fn sum_gather(v: &[f64], idx: &[u32]) -> f64 {
    let mut s = [0.0; 4];
    for c in idx.chunks_exact(4) {
        for k in 0..4 {
            s[k] += v[c[k] as usize];
        }
    }
    s.iter().sum()
}

fn chase(next: &[u32], steps: usize) -> f64 {
    let mut i = 0u32;
    for _ in 0..steps {
        i = next[i as usize];
    }
    i as f64
}

fn multiply_add(rounds: usize) -> f64 {
    let mut a = [1.0f64, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7];
    for _ in 0..rounds {
        for v in a.iter_mut() {
            *v = std::hint::black_box(*v) * 0.999_999 + 1e-7;
        }
    }
    a.iter().sum()
}

pub fn run(a: BenchMachineArgs) -> Result<(), String> {
    if a.rounds == 0 {
        return Err("--rounds must be at least 1".into());
    }
    let threads = rayon::current_num_threads();
    const STREAM: usize = 8 << 20; // f64s: 64 MiB, beyond a core's caches and most L3s
    const FAR: usize = 1 << 20; // f64s: 8 MiB
    const NEAR: usize = 128 << 10; // f64s: 1 MiB
    const READS: usize = 4 << 20;
    const CHASE: usize = 4 << 20; // u32s: 16 MiB
    const STEPS: usize = 1 << 20;
    const ROUNDS: usize = 20_000_000;
    let per_thread = |make: &dyn Fn(usize) -> Vec<f64>| (0..threads).map(make).collect::<Vec<_>>();
    let stream = per_thread(&|t| (0..STREAM).map(|i| (i + t) as f64).collect());
    let far = per_thread(&|t| (0..FAR).map(|i| (i + t) as f64).collect());
    let near = per_thread(&|t| (0..NEAR).map(|i| (i + t) as f64).collect());
    let far_idx: Vec<Vec<u32>> = (0..threads).map(|t| indices(READS, FAR, 12_345 + t as u64)).collect();
    let near_idx: Vec<Vec<u32>> = (0..threads).map(|t| indices(READS, NEAR, 999 + t as u64)).collect();
    let next: Vec<Vec<u32>> = (0..threads).map(|t| cycle(CHASE, 777 + t as u64)).collect();
    let reads_rate = |s: f64| format!("{:.0} M reads/s", READS as f64 / s / 1e6);
    let probes = [
        Probe {
            name: "stream read",
            working_set: "64 MiB",
            rate: Box::new(|s| format!("{:.1} GB/s", (STREAM * 8) as f64 / s / 1e9)),
            work: Box::new(|t| sum_stream(&stream[t])),
        },
        Probe {
            name: "random reads",
            working_set: "8 MiB",
            rate: Box::new(reads_rate),
            work: Box::new(|t| sum_gather(&far[t], &far_idx[t])),
        },
        Probe {
            name: "random reads",
            working_set: "1 MiB",
            rate: Box::new(reads_rate),
            work: Box::new(|t| sum_gather(&near[t], &near_idx[t])),
        },
        Probe {
            name: "dependent reads (pointer chase)",
            working_set: "16 MiB",
            rate: Box::new(|s| format!("{:.0} ns/read", s / STEPS as f64 * 1e9)),
            work: Box::new(|t| chase(&next[t], STEPS)),
        },
        Probe {
            name: "multiply-add chains",
            working_set: "registers",
            rate: Box::new(|s| format!("{:.2} G multiply-adds/s", (8 * ROUNDS) as f64 / s / 1e9)),
            work: Box::new(|_| multiply_add(ROUNDS)),
        },
    ];
    let bytes = 8 * (STREAM + FAR + NEAR) + 4 * (2 * READS + CHASE);
    println!(
        "# tflip bench-machine: {}, {threads} rayon threads, the minimum of {} alternated rounds, {} MiB of data a thread",
        tflip_harness::machine::description(),
        a.rounds,
        bytes >> 20
    );
    println!("| probe | per thread | one thread | {threads} threads, each the same work | throughput {threads} / 1 |");
    println!("|---|---|---|---|---|");
    for p in &probes {
        let (mut one, mut all) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..a.rounds {
            let t = Instant::now();
            std::hint::black_box((p.work)(0));
            one = one.min(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let work = &p.work;
            std::hint::black_box(rayon::broadcast(|ctx| work(ctx.index())));
            all = all.min(t.elapsed().as_secs_f64());
        }
        println!(
            "| {} | {} | {:.2} ms ({}) | {:.2} ms ({} each) | {:.2} |",
            p.name,
            p.working_set,
            one * 1e3,
            (p.rate)(one),
            all * 1e3,
            (p.rate)(all),
            threads as f64 * one / all
        );
    }
    Ok(())
}
