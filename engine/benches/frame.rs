//! The motor loop per 60 Hz frame, the soak and the engine's start, natively:
//! `cargo bench --bench frame`. The wasm counterpart is `bench_4_*` .. `bench_6_*` in
//! tests/wasm_bench.rs; both share benches/shared/ (docs/benchmarks.md).
//!
//! Environment:
//! - `TOUVIGATION_SOAK_MIN`: simulated minutes of the soak (default 30; 0 skips it);
//! - `TOUVIGATION_FRAME_WALKS`: walks in the per-frame session (default 2: L1-1 and L2-1).
//!
//! The counting allocator of shared/heap.rs is this binary's global allocator (a relaxed
//! atomic add per allocation; every figure here is measured with it).

use std::time::Instant;

use touvigation::{Config, Engine};

#[path = "shared/mod.rs"]
mod shared;

use shared::walks::{rooms, Walks};
use shared::{soak, stages, stats};

/// The seed of the per-frame session's walks.
const FRAME_SEED: u64 = 7;
const START_REPEATS: usize = 200;

fn env_number(name: &str, default: f64) -> f64 {
    match std::env::var(name) {
        Ok(v) => v.trim().parse().unwrap_or_else(|_| {
            eprintln!("{name}={v:?} is not a number; using {default}");
            default
        }),
        Err(_) => default,
    }
}

fn main() {
    let origin = Instant::now();
    let clock = move || origin.elapsed().as_secs_f64() * 1e6;
    let log = |line: &str| println!("{line}");

    start_time(&clock);

    let walks = env_number("TOUVIGATION_FRAME_WALKS", 2.0).max(1.0) as usize;
    let rooms = rooms();
    let session = Walks::new(&rooms, FRAME_SEED, f64::INFINITY, walks);
    let t0 = clock();
    let times = stages::run(&clock, session);
    println!(
        "native motor loop: {walks} simulated walk(s) (seed {FRAME_SEED}), {} frames, {:.1} s of wall time (simulation included)",
        times.tick.len(),
        (clock() - t0) / 1e6
    );
    stages::report(&log, "native", &times);

    let minutes = env_number("TOUVIGATION_SOAK_MIN", 30.0);
    if minutes > 0.0 {
        soak::run(&clock, &log, "native", minutes, &|| None, "");
    } else {
        println!("native soak skipped (TOUVIGATION_SOAK_MIN=0)");
    }
}

/// `Engine::new` with the default configuration, the heap it allocates and its inline size.
fn start_time(clock: &dyn Fn() -> f64) {
    let mut samples = stats::Samples::default();
    let mut heap_bytes = 0;
    for _ in 0..START_REPEATS {
        let before = shared::heap::live_bytes();
        let t0 = clock();
        let engine = std::hint::black_box(Engine::new(Config::default()));
        let us = clock() - t0;
        heap_bytes = shared::heap::live_bytes() - before;
        drop(engine);
        samples.push(us);
    }
    println!(
        "native {} (heap allocated by new: {heap_bytes} B; size_of::<Engine>() {} B)",
        stats::line("Engine::new", &samples.summary()),
        std::mem::size_of::<Engine>()
    );
}
