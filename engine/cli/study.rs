//! `touvigation study`: the in-silico replication of the paper's user study. Every room in a
//! folder x every target position x N simulated participants x the conditions, with the 240 s
//! cap; trials run on all cores and the result does not depend on how many.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use clap::Args;
use touvigation::sim::room::Room;
use touvigation::sim::study::person::Swept;
use touvigation::sim::study::report::{by_condition, distance_svg, failures_line, participant_table, sensitivity_table, summary_table};
use touvigation::sim::study::{run_trial, summarise, Condition, StudySettings, TrialOutcome};

#[derive(Args)]
pub struct StudyArgs {
    /// Folder of room models (`*.json`).
    #[arg(long, default_value = "fixtures/rooms")]
    rooms: PathBuf,
    /// Simulated participants (seeds); each does every room, target position and condition.
    #[arg(long, default_value_t = 50)]
    seeds: u64,
    /// The first participant's seed: `--first-seed 51 --seeds 50` runs participants 51 to 100,
    /// so a long run can be split across machines (or sessions) and its `--verbose` lines joined.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    first_seed: u64,
    /// Conditions, comma-separated: touvigation, touvigation_offline, describe_on_demand, unassisted.
    #[arg(long, default_value = "touvigation,touvigation_offline,describe_on_demand,unassisted")]
    conditions: String,
    /// Print one JSON object: per condition trials, successes, mean_time_s, mean_success_time_s,
    /// timeouts, wrong_targets, collisions.
    #[arg(long)]
    json: bool,
    /// Worker threads (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// The cap in seconds (the paper's 240).
    #[arg(long, default_value_t = 240.0)]
    cap_s: f64,
    /// Write the report (Markdown) here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write the distance-over-time plot (SVG) here.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Also run the sensitivity sweep (each ungrounded parameter low and high) with this many
    /// seeds per point.
    #[arg(long)]
    sensitivity_seeds: Option<u64>,
    /// Also print one JSON line per trial (to stderr).
    #[arg(long)]
    verbose: bool,
    /// Run one trial (ROOM:TARGET:SEED:CONDITION) and print its transcript.
    #[arg(long)]
    trace: Option<String>,
    /// Set a swept parameter for the whole run (NAME=VALUE, repeatable), e.g.
    /// `--set detector_size_scale=0.5`; the names are the sensitivity table's.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

fn load_rooms(dir: &PathBuf) -> Result<Vec<Room>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "json")).collect();
    paths.sort();
    let mut rooms = Vec::new();
    for p in &paths {
        let text = std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
        rooms.push(Room::from_json(&text).map_err(|e| format!("{}: {e}", p.display()))?);
    }
    if rooms.is_empty() {
        return Err(format!("no room models (*.json) in {}", dir.display()));
    }
    Ok(rooms)
}

/// Participants `first, first + 1, ...`, `count` of them (`first` is at least 1: clap checks it).
fn seed_range(first: u64, count: u64) -> Result<std::ops::Range<u64>, String> {
    let end = first.checked_add(count).ok_or("--first-seed plus --seeds is too large")?;
    Ok(first..end)
}

/// Every trial of `conditions` x rooms x targets x seeds, in parallel, in a fixed order.
fn run_all(rooms: &[Room], seeds: std::ops::Range<u64>, conditions: &[Condition], settings: &StudySettings, workers: usize, verbose: bool) -> Result<Vec<TrialOutcome>, String> {
    let seeds = &seeds;
    let jobs: Vec<(Condition, usize, usize, u64)> = conditions
        .iter()
        .flat_map(|c| rooms.iter().enumerate().flat_map(move |(r, room)| (1..=room.targets.len()).flat_map(move |t| seeds.clone().map(move |s| (*c, r, t, s)))))
        .collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Result<TrialOutcome, String>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..workers.min(jobs.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(c, r, t, s)) = jobs.get(i) else { break };
                let out = run_trial(&rooms[r], t, s, c, settings).map_err(|e| e.to_string());
                if verbose {
                    if let Ok(o) = &out {
                        let mut v = serde_json::to_value(o).unwrap_or_default();
                        if let Some(m) = v.as_object_mut() {
                            m.remove("distance_m");
                        }
                        eprintln!("{v}");
                    }
                }
                if let Ok(mut v) = results.lock() {
                    v.push((i, out));
                }
            });
        }
    });
    let mut results = results.into_inner().map_err(|_| "a worker panicked".to_string())?;
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

pub fn run(args: &StudyArgs) -> Result<(), String> {
    let rooms = load_rooms(&args.rooms)?;
    let mut conditions = Vec::new();
    for name in args.conditions.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        conditions.push(Condition::parse(name).ok_or_else(|| format!("unknown condition {name:?}"))?);
    }
    if !(1.0..=3600.0).contains(&args.cap_s) {
        return Err("--cap-s must be from 1 to 3600".into());
    }
    let mut swept = Swept::default();
    for spec in &args.set {
        let (name, value) = spec.split_once('=').ok_or_else(|| format!("--set takes NAME=VALUE, not {spec:?}"))?;
        let value: f32 = value.trim().parse().map_err(|_| format!("--set {name}: {value:?} is not a number"))?;
        swept.set(name.trim(), value)?;
    }
    let settings = StudySettings { cap_s: args.cap_s, swept, ..StudySettings::default() };
    if let Some(spec) = &args.trace {
        let parts: Vec<&str> = spec.split(':').collect();
        let [name, t, s, c] = parts[..] else { return Err("--trace takes ROOM:TARGET:SEED:CONDITION".into()) };
        let room = rooms.iter().find(|r| r.name == name).ok_or_else(|| format!("no room named {name}"))?;
        let t: usize = t.parse().map_err(|_| "bad TARGET")?;
        let s: u64 = s.parse().map_err(|_| "bad SEED")?;
        let c = Condition::parse(c).ok_or_else(|| format!("unknown condition {c:?}"))?;
        let o = run_trial(room, t, s, c, &StudySettings { trace: true, ..settings }).map_err(|e| e.to_string())?;
        for line in &o.trace {
            println!("{line}");
        }
        println!("{:?} at {:.1} s, {} collisions, {} wrong touches", o.ending, o.time_s, o.collisions, o.wrong_touches);
        return Ok(());
    }
    let workers = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let started = Instant::now();
    let outcomes = run_all(&rooms, seed_range(args.first_seed, args.seeds)?, &conditions, &settings, workers, args.verbose)?;
    let wall_s = started.elapsed().as_secs_f64();
    let mut sensitivity = Vec::new();
    if let Some(n) = args.sensitivity_seeds {
        for (point, swept) in Swept::one_at_a_time() {
            let s = StudySettings { swept, ..settings.clone() };
            let out = run_all(&rooms, seed_range(args.first_seed, n)?, &conditions, &s, workers, false)?;
            for (c, v) in by_condition(&out) {
                sensitivity.push((point, c, summarise(&v)));
            }
        }
    }
    if args.json {
        let mut obj = serde_json::Map::new();
        for (c, v) in by_condition(&outcomes) {
            obj.insert(c.name().into(), serde_json::to_value(summarise(&v)).map_err(|e| e.to_string())?);
        }
        println!("{}", serde_json::to_string_pretty(&obj).map_err(|e| e.to_string())?);
    } else {
        println!("{}", summary_table(&outcomes));
        println!("{}", failures_line(&outcomes));
    }
    eprintln!("{} trials in {wall_s:.1} s on {workers} threads", outcomes.len());
    if let Some(path) = &args.plot {
        std::fs::write(path, distance_svg(&outcomes)).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if let Some(path) = &args.report {
        let names: Vec<&str> = rooms.iter().map(|r| r.name.as_str()).collect();
        let mut md = format!(
            "# Simulated study\n\n`touvigation study --rooms {} --seeds {}{}` ({} rooms: {}; {} trials; {:.0} s on {workers} threads).\n\n## Summary\n\n{}\n{}\n\n## Per participant\n\n{}\n",
            args.rooms.display(),
            args.seeds,
            if args.first_seed == 1 { String::new() } else { format!(" --first-seed {}", args.first_seed) },
            rooms.len(),
            names.join(", "),
            outcomes.len(),
            wall_s,
            summary_table(&outcomes),
            failures_line(&outcomes),
            participant_table(&outcomes)
        );
        if !sensitivity.is_empty() {
            md.push_str(&format!("\n## Sensitivity ({} seeds per point)\n\n{}\n", args.sensitivity_seeds.unwrap_or(0), sensitivity_table(&sensitivity)));
        }
        std::fs::write(path, md).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}
