//! `touvigation plan --movingai MAP --scen SCEN`: the grid planner on Moving AI benchmark files,
//! one JSON line per scenario, so our lengths can be checked against the published optima and
//! timed. Timing lives here, in the CLI, because the engine library never reads a clock.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use touvigation::plan::movingai::{parse_map, parse_scenarios};
use touvigation::plan::{string_pull, AStar};

#[derive(clap::Args)]
pub struct PlanArgs {
    /// Moving AI map file (.map)
    #[arg(long)]
    pub movingai: PathBuf,
    /// Moving AI scenario file (.scen) for that map
    #[arg(long)]
    pub scen: PathBuf,
}

fn read(path: &PathBuf) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

pub fn run(args: &PlanArgs) -> Result<(), String> {
    let grid = parse_map(&read(&args.movingai)?).map_err(|e| format!("{}: {e}", args.movingai.display()))?;
    let scenarios = parse_scenarios(&read(&args.scen)?).map_err(|e| format!("{}: {e}", args.scen.display()))?;
    let mut astar = AStar::new();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let (mut matched, mut total) = (0usize, 0usize);
    for s in &scenarios {
        let started = Instant::now();
        let path = astar.find_path(&grid, s.start, s.goal);
        let elapsed_us = started.elapsed().as_secs_f64() * 1e6;
        let length = path.as_ref().map(|p| p.length_cells);
        let segments = path.as_ref().map(|p| string_pull(&grid, &p.cells).len().saturating_sub(1));
        let ok = length.is_some_and(|l| (l - s.optimal_length).abs() < 1e-3);
        matched += ok as usize;
        total += 1;
        let line = serde_json::json!({
            "bucket": s.bucket,
            "start": [s.start.x, s.start.y],
            "goal": [s.goal.x, s.goal.y],
            "optimal_length": s.optimal_length,
            "length": length,
            "matches": ok,
            "expanded": path.as_ref().map(|p| p.expanded),
            "segments": segments,
            "time_us": (elapsed_us * 10.0).round() / 10.0,
        });
        writeln!(out, "{line}").map_err(|e| format!("cannot write output: {e}"))?;
    }
    out.flush().map_err(|e| format!("cannot write output: {e}"))?;
    eprintln!("{matched} of {total} scenarios match the published optimal length within 1e-3");
    if matched == total {
        Ok(())
    } else {
        Err(format!("{} scenarios differ from the published optimum", total - matched))
    }
}
