//! Per-frame ingest cost: `cargo bench --bench ingest [-- SESSION.mcap]`.
//! Replays a session (default: the embedded L1 session) several times and prints the median and
//! p99 cost of `handle_input` for frames with depth, frames without, and other inputs, plus
//! `snapshot()`. Times vary on shared machines: compare runs made side by side.

use std::time::Instant;

use touvigation::input::Input;
use touvigation::session::read_session;
use touvigation::{Config, Engine};

const REPEATS: usize = 5;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn report(name: &str, mut samples_us: Vec<f64>) {
    samples_us.sort_by(f64::total_cmp);
    println!(
        "{name:<22} n={:<7} median {:>8.2} us   p99 {:>8.2} us   max {:>8.2} us",
        samples_us.len(),
        percentile(&samples_us, 0.5),
        percentile(&samples_us, 0.99),
        samples_us.last().copied().unwrap_or(f64::NAN)
    );
}

fn main() {
    let path = std::env::args()
        .skip(1)
        .find(|a| a.ends_with(".mcap"))
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/sessions/l1-default.mcap").to_string());
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("cannot read {path}: {e}");
            std::process::exit(1);
        }
    };
    let t0 = Instant::now();
    let session = match read_session(&bytes) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        }
    };
    let read_ms = t0.elapsed().as_secs_f64() * 1e3;
    println!("session {path}: {} inputs, {:.1} s, {:.1} MB, read in {read_ms:.1} ms", session.inputs.len(), session.duration_s(), bytes.len() as f64 / 1e6);

    let (mut depth, mut pose_only, mut other, mut snap) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..REPEATS {
        let mut engine = Engine::new(Config::default());
        for (i, (t, input)) in session.inputs.iter().enumerate() {
            let input = input.clone(); // cloned outside the timed region
            let kind = match &input {
                Input::Frame(f) if f.depth_size.is_some() => 0,
                Input::Frame(_) => 1,
                _ => 2,
            };
            let start = Instant::now();
            let _ = engine.handle_input(*t, input);
            let us = start.elapsed().as_secs_f64() * 1e6;
            [&mut depth, &mut pose_only, &mut other][kind].push(us);
            while engine.poll_output().is_some() {}
            if i % 60 == 0 {
                let start = Instant::now();
                std::hint::black_box(engine.snapshot());
                snap.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    report("frame with depth", depth);
    report("frame, pose only", pose_only);
    report("other input", other);
    report("snapshot()", snap);
    map_stages(&session.inputs);
}

/// The mapping stage alone, split into its parts, on the session's depth frames.
fn map_stages(inputs: &[(f64, Input)]) {
    use touvigation::map::{FloorEstimate, TraversabilityGrid, VoxelMap};
    let height_m = Config::default().user_height_m;
    let (mut fuse, mut grid_update) = (Vec::new(), Vec::new());
    let mut totals = [0u64; 4];
    for _ in 0..REPEATS {
        let (mut voxels, mut floor, mut grid) = (VoxelMap::new(), FloorEstimate::default(), TraversabilityGrid::default());
        for (_, input) in inputs {
            let Input::Frame(f) = input else { continue };
            if f.depth_size.is_none() || f.tracking != touvigation::TrackingState::Normal {
                continue;
            }
            let start = Instant::now();
            let stats = voxels.integrate(f);
            fuse.push(start.elapsed().as_secs_f64() * 1e6);
            totals = [totals[0] + stats.points as u64, totals[1] + stats.endpoints as u64, totals[2] + stats.rays as u64, totals[3] + stats.cleared as u64];
            let start = Instant::now();
            let moved = floor.add(voxels.last_endpoints(), f.world_from_camera.position_m[1], height_m);
            if let Some(floor_y_m) = floor.floor_y_m() {
                let columns = if moved { voxels.columns() } else { voxels.take_changed_columns() };
                grid.update_columns(&voxels, &columns, floor_y_m, height_m);
            }
            grid_update.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    let n = fuse.len().max(1) as u64;
    println!(
        "map: per depth frame on average {} points, {} endpoint voxels, {} clearing rays, {} voxels cleared",
        totals[0] / n,
        totals[1] / n,
        totals[2] / n,
        totals[3] / n
    );
    report("map: depth fusion", fuse);
    report("map: floor + grid", grid_update);
}
