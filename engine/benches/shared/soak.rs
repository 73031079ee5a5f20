//! The soak: a long chained session (`walks::Walks`) through ONE engine at 60 Hz, memory sampled
//! at the start, every `SAMPLE_EVERY_S` of session time and at the end, the motor loop's time per
//! frame summed up per window.
//!
//! Memory is the engine's own bytes (counted by `heap`: each input is cloned inside the engine's
//! scope and the outputs are drained inside it), the whole program's live heap (simulator and
//! bench included), and whatever extra figure the caller probes (in wasm the byte length of the
//! `WebAssembly.Memory`, which only grows). Beside the bytes, the sizes of the engine's growing
//! parts that its public API shows are printed, to tell what grows if anything does.

use touvigation::{Config, Engine, Input};

use super::heap;
use super::stages::fire_timers;
use super::stats::Samples;
use super::walks::{rooms, Walks};
use super::{Clock, Log};

/// Memory is sampled every 5 simulated minutes.
pub const SAMPLE_EVERY_S: f64 = 300.0;
/// A tick longer than a whole 60 Hz frame is listed (the first few of them).
pub const SLOW_TICK_US: f64 = 1e6 / 60.0;
const SLOW_TICKS_LISTED: usize = 12;
/// Seeds of the chained walks start here (the per-frame bench uses seed 7).
pub const FIRST_SEED: u64 = 11;

/// One memory sample.
#[derive(Debug, Clone)]
pub struct Sample {
    pub t_s: f64,
    pub engine_bytes: i64,
    /// The part of `engine_bytes` in allocations of 1 MiB or more.
    pub engine_big_bytes: i64,
    pub live_bytes: i64,
    pub extra_bytes: Option<u64>,
    pub parts: String,
}

/// What the engine holds that can grow, as its public API shows it.
fn parts(engine: &Engine) -> String {
    let snap = engine.snapshot();
    let ground = engine.ground();
    let history: usize = ground.entities().iter().map(|e| e.history.len()).sum();
    format!(
        "voxel blocks {}, grid {}x{}, entities {}, entity history {}, trail {}, depth sample {}, frames {}, stage {:?}",
        engine.mapper().voxels().block_count(),
        snap.map.grid_width,
        snap.map.grid_height,
        ground.entities().len(),
        history,
        snap.trail_world_m.len(),
        snap.points_world_m.len(),
        snap.frames_accepted,
        snap.stage,
    )
}

fn sample(engine: &Engine, t_s: f64, extra: &dyn Fn() -> Option<u64>) -> Sample {
    Sample { t_s, engine_bytes: heap::engine_bytes(), engine_big_bytes: heap::engine_big_bytes(), live_bytes: heap::live_bytes(), extra_bytes: extra(), parts: parts(engine) }
}

fn mb(bytes: i64) -> f64 {
    bytes as f64 / 1e6
}

fn print_sample(log: Log, label: &str, s: &Sample, extra_name: &str) {
    let extra = s.extra_bytes.map_or(String::new(), |b| format!(", {extra_name} {:.2} MB ({b} B)", b as f64 / 1e6));
    log(&format!(
        "{label} soak t={:>6.1} min: engine {:.2} MB ({} B; {:.2} MB of it in allocations of 1 MiB or more), live heap {:.2} MB{extra}; {}",
        s.t_s / 60.0,
        mb(s.engine_bytes),
        s.engine_bytes,
        mb(s.engine_big_bytes),
        mb(s.live_bytes),
        s.parts
    ));
}

/// Run the soak for `minutes` of session time. `extra` probes one more memory figure, named
/// `extra_name` in the printout.
pub fn run(clock: Clock, log: Log, label: &str, minutes: f64, extra: &dyn Fn() -> Option<u64>, extra_name: &str) -> Vec<Sample> {
    let rooms = rooms();
    let end_s = minutes * 60.0;
    let mut walks = Walks::new(&rooms, FIRST_SEED, end_s, usize::MAX);
    let started = clock();
    let mut engine = heap::in_engine(|| Engine::new(Config::default()));
    let mut samples = vec![sample(&engine, 0.0, extra)];
    print_sample(log, label, &samples[0], extra_name);
    let (mut next_mark_s, mut last_t_s) = (SAMPLE_EVERY_S, 0.0);
    let (mut window, mut tick_us, mut frames) = (Samples::default(), None::<(f64, f64)>, 0u64);
    let mut slow = SlowTicks::default();
    let handled = |engine: &mut Engine, t_s: f64, input: &Input| {
        heap::in_engine(|| {
            let input = input.clone();
            let t0 = clock();
            fire_timers(engine, t_s);
            let _ = engine.handle_input(t_s, input);
            while engine.poll_output().is_some() {}
            clock() - t0
        })
    };
    for (t_s, input) in walks.by_ref() {
        if t_s >= next_mark_s {
            samples.push(sample(&engine, next_mark_s, extra));
            print_sample(log, label, samples.last().expect("just pushed"), extra_name);
            print_window(log, label, next_mark_s, &window);
            window = Samples::default();
            next_mark_s += SAMPLE_EVERY_S;
        }
        if matches!(input, Input::Frame(_)) {
            if let Some((at_s, us)) = tick_us.take() {
                window.push(us);
                slow.note(&engine, at_s, us);
            }
            tick_us = Some((t_s, 0.0));
            frames += 1;
        }
        let us = handled(&mut engine, t_s, &input);
        if let Some((_, t)) = tick_us.as_mut() {
            *t += us;
        }
        last_t_s = t_s;
    }
    if let Some((at_s, us)) = tick_us {
        window.push(us);
        slow.note(&engine, at_s, us);
    }
    samples.push(sample(&engine, last_t_s, extra));
    print_sample(log, label, samples.last().expect("just pushed"), extra_name);
    print_window(log, label, last_t_s, &window);
    let wall_s = (clock() - started) / 1e6;
    log(&format!(
        "{label} soak: {:.1} simulated minutes, {frames} frames, {} walks ({}), in {wall_s:.0} s of wall time",
        last_t_s / 60.0,
        walks.walks_begun(),
        walks.log.iter().map(|(room, target, seed, _)| format!("{room}-{target}/s{seed}")).collect::<Vec<_>>().join(" "),
    ));
    print_growth(log, label, &samples, extra_name);
    slow.print(log, label, frames);
    samples
}

/// Ticks longer than a 60 Hz frame: how many, and the first few with the engine's state after them.
#[derive(Default)]
struct SlowTicks {
    count: u64,
    listed: Vec<String>,
}

impl SlowTicks {
    fn note(&mut self, engine: &Engine, at_s: f64, us: f64) {
        if us < SLOW_TICK_US {
            return;
        }
        self.count += 1;
        if self.listed.len() < SLOW_TICKS_LISTED {
            let snap = engine.snapshot();
            let route = snap.walk.route.as_ref().map_or(0, |r| r.waypoints_m.len());
            self.listed.push(format!(
                "{:.1} ms at {:.2} s ({:?}, grid {}x{}, route {route} waypoints, plan failure {:?})",
                us / 1e3,
                at_s,
                snap.stage,
                snap.map.grid_width,
                snap.map.grid_height,
                snap.walk.plan_failure
            ));
        }
    }

    fn print(&self, log: Log, label: &str, frames: u64) {
        log(&format!(
            "{label} soak: {} of {frames} frames took the engine longer than a 60 Hz frame ({:.1} ms){}",
            self.count,
            SLOW_TICK_US / 1e3,
            if self.listed.is_empty() { String::new() } else { format!("; the first: {}", self.listed.join("; ")) }
        ));
    }
}

fn print_window(log: Log, label: &str, until_s: f64, window: &Samples) {
    let s = window.summary();
    log(&format!(
        "{label} soak motor loop per frame up to {:.1} min: n={} median {:.1} us, p99 {:.1} us, mean {:.1} us, max {:.1} us",
        until_s / 60.0,
        s.n,
        s.median_us,
        s.p99_us,
        s.mean_us,
        s.max_us
    ));
}

/// Growth from the sample at 5 minutes to the last one.
fn print_growth(log: Log, label: &str, samples: &[Sample], extra_name: &str) {
    let (Some(from), Some(to)) = (samples.get(1), samples.last()) else { return };
    if samples.len() < 3 {
        log(&format!("{label} soak: too short for a growth figure (needs more than one {SAMPLE_EVERY_S} s window)"));
        return;
    }
    let extra = match (from.extra_bytes, to.extra_bytes) {
        (Some(a), Some(b)) => format!(", {extra_name} {:+} B", b as i64 - a as i64),
        _ => String::new(),
    };
    let max_engine = samples[1..].iter().map(|s| s.engine_bytes).max().unwrap_or(0);
    let min_engine = samples[1..].iter().map(|s| s.engine_bytes).min().unwrap_or(0);
    log(&format!(
        "{label} soak growth from {:.0} to {:.1} min: engine {:+} B ({:+.2}%; {:+} B in allocations of 1 MiB or more), live heap {:+} B{extra}; engine from {:.0} min on between {:.2} and {:.2} MB",
        from.t_s / 60.0,
        to.t_s / 60.0,
        to.engine_bytes - from.engine_bytes,
        100.0 * (to.engine_bytes - from.engine_bytes) as f64 / from.engine_bytes.max(1) as f64,
        to.engine_big_bytes - from.engine_big_bytes,
        to.live_bytes - from.live_bytes,
        from.t_s / 60.0,
        mb(min_engine),
        mb(max_engine),
    ));
}
