//! `touvigation fuzz`: the seeded fuzzers of `touvigation::fuzz` run long (a million cases each
//! by default), with memory measured by the counting allocator: per case for the session reader
//! (what one file can make it allocate), and across the run for the engine (live heap at
//! checkpoints: flat, or it leaks). Exits non-zero on any broken property, naming seed and case.

use std::time::Instant;

use touvigation::fuzz::{inputs, session, Tally};

use crate::alloc::{live_bytes, peak_bytes, reset_peak};

#[derive(clap::Args)]
pub struct FuzzArgs {
    /// What to fuzz: `session` (the session reader), `inputs` (the engine), or `all`.
    #[arg(long, default_value = "all")]
    target: String,
    /// Cases per target.
    #[arg(long, default_value_t = 1_000_000)]
    iterations: u64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Cases one engine lives in the inputs fuzz (0: one engine for the whole run).
    #[arg(long, default_value_t = 0)]
    episode: u64,
    /// Engine memory is sampled this often (cases).
    #[arg(long, default_value_t = 100_000)]
    checkpoint: u64,
}

/// What one session-reader case may allocate at most: the reader keeps what it reads, so a
/// file's worth plus the decoded inputs, never what a corrupt length field claims.
const MAX_CASE_BYTES: usize = 64 << 20;

pub fn run(a: &FuzzArgs) -> Result<(), String> {
    let targets: Vec<&str> = match a.target.as_str() {
        "all" => vec!["session", "inputs"],
        t @ ("session" | "inputs") => vec![t],
        other => return Err(format!("unknown fuzz target {other:?} (session, inputs or all)")),
    };
    // Panics are caught and reported as violations; the default hook would print each one.
    std::panic::set_hook(Box::new(|_| {}));
    for t in targets {
        match t {
            "session" => fuzz_session(a)?,
            _ => fuzz_inputs(a)?,
        }
    }
    Ok(())
}

fn mib(bytes: usize) -> f64 {
    bytes as f64 / (1 << 20) as f64
}

fn print_tally(t: &Tally) {
    for (k, n) in &t.0 {
        println!("  {k:<40} {n:>9}");
    }
}

fn fuzz_session(a: &FuzzArgs) -> Result<(), String> {
    println!("fuzz session reader: seed {}, {} cases", a.seed, a.iterations);
    let start = Instant::now();
    let (mut worst, mut worst_case, mut worst_len) = (0usize, 0u64, 0usize);
    let mut open: Option<(u64, usize, usize)> = None;
    let mut close = |open: &mut Option<(u64, usize, usize)>| {
        if let Some((case, base, len)) = open.take() {
            let used = peak_bytes().saturating_sub(base);
            if used > worst {
                (worst, worst_case, worst_len) = (used, case, len);
            }
        }
    };
    let tally = session::run(a.seed, a.iterations, 64, |case, len| {
        close(&mut open);
        reset_peak();
        open = Some((case, live_bytes(), len));
    });
    close(&mut open);
    let tally = tally.map_err(|v| format!("session reader: {v}"))?;
    let s = start.elapsed().as_secs_f64();
    print_tally(&tally);
    println!("  cases {}, {:.1} s, {:.1} us a case", tally.total() - tally.get("replayed"), s, 1e6 * s / a.iterations.max(1) as f64);
    println!("  most one case allocated: {:.2} MiB (case {worst_case}, a {worst_len}-byte file)", mib(worst));
    if worst > MAX_CASE_BYTES {
        return Err(format!("session reader: case {worst_case} allocated {:.1} MiB, over {} MiB", mib(worst), MAX_CASE_BYTES >> 20));
    }
    println!("  no property broken");
    Ok(())
}

fn fuzz_inputs(a: &FuzzArgs) -> Result<(), String> {
    println!("fuzz engine inputs: seed {}, {} cases, {}", a.seed, a.iterations, if a.episode == 0 { "one engine".to_string() } else { format!("a new engine every {} cases", a.episode) });
    let start = Instant::now();
    let live_at_start = live_bytes();
    let mut samples = Vec::new();
    let run = inputs::run(a.seed, a.iterations, a.episode, a.checkpoint, |case, engine| {
        let live = live_bytes() - live_at_start.min(live_bytes());
        samples.push((case, live));
        println!(
            "  {case:>9} cases  live heap {:>8.2} MiB  voxel blocks {:>6}  grid {}x{}  {:.0} s",
            mib(live),
            engine.mapper().voxels().block_count(),
            engine.mapper().grid().width(),
            engine.mapper().grid().height(),
            start.elapsed().as_secs_f64()
        );
    })
    .map_err(|v| format!("engine inputs: {v}"))?;
    let s = start.elapsed().as_secs_f64();
    print_tally(&run.tally);
    println!("  cases {}, outputs {}, {:.1} s, {:.1} us a case", run.tally.total(), run.outputs, s, 1e6 * s / a.iterations.max(1) as f64);
    println!(
        "  largest map: {} voxel blocks (cap {}), {} grid cells; peak heap {:.1} MiB",
        run.max_voxel_blocks,
        touvigation::map::MAX_BLOCKS,
        run.max_grid_cells,
        mib(peak_bytes())
    );
    println!("  no property broken");
    Ok(())
}
