//! `touvigation grounding-eval`: many simulated sessions (every room in a folder x every target
//! position x N seeds), each run until the engine's first lock, judged against the ground truth.
//! Sessions run on all cores; the result does not depend on how many.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use clap::Args;
use touvigation::sim::ground_eval::{run_grounding_session, summarise, EvalSettings, GroundingOutcome, LockVerdict};
use touvigation::sim::oracle::OracleOptions;
use touvigation::sim::room::Room;

#[derive(Args)]
pub struct GroundingEvalArgs {
    /// Folder of room models (`*.json`).
    #[arg(long, default_value = "fixtures/rooms")]
    rooms: PathBuf,
    /// Seeds per room and target position.
    #[arg(long, default_value_t = 42)]
    seeds: u64,
    /// No LLM: identification from the detector and multi-view votes only.
    #[arg(long)]
    offline: bool,
    /// The simulated LLM's error rate (default 0.05).
    #[arg(long)]
    llm_error_rate: Option<f64>,
    /// No distractors of the target's shape are added.
    #[arg(long)]
    no_distractors: bool,
    /// Worker threads (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Also print one JSON line per session (to stderr).
    #[arg(long)]
    verbose: bool,
    /// Run one session (ROOM_NAME:TARGET:SEED) and print its transcript and the oracle's answers.
    #[arg(long)]
    trace: Option<String>,
}

pub fn run(args: &GroundingEvalArgs) -> Result<(), String> {
    let mut rooms = Vec::new();
    let entries = std::fs::read_dir(&args.rooms).map_err(|e| format!("cannot read {}: {e}", args.rooms.display()))?;
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "json")).collect();
    paths.sort();
    for p in &paths {
        let text = std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
        rooms.push(Room::from_json(&text).map_err(|e| format!("{}: {e}", p.display()))?);
    }
    if rooms.is_empty() {
        return Err(format!("no room models (*.json) in {}", args.rooms.display()));
    }
    let mut oracle = OracleOptions::default();
    if let Some(r) = args.llm_error_rate {
        if !(0.0..=1.0).contains(&r) {
            return Err("--llm-error-rate must be from 0 to 1".into());
        }
        oracle.error_rate = r;
    }
    let settings = EvalSettings {
        oracle: (!args.offline).then_some(oracle),
        distractor_beside: !args.no_distractors,
        distractors_elsewhere: if args.no_distractors { 0 } else { 2 },
        ..EvalSettings::default()
    };
    if let Some(spec) = &args.trace {
        let parts: Vec<&str> = spec.split(':').collect();
        let [name, t, s] = parts[..] else { return Err("--trace takes ROOM:TARGET:SEED".into()) };
        let room = rooms.iter().find(|r| r.name == name).ok_or_else(|| format!("no room named {name}"))?;
        let t: usize = t.parse().map_err(|_| "bad TARGET")?;
        let s: u64 = s.parse().map_err(|_| "bad SEED")?;
        let o = run_grounding_session(room, t, s, &EvalSettings { trace: true, ..settings }).map_err(|e| e.to_string())?;
        for line in &o.trace {
            println!("{line}");
        }
        println!("{:?} after {:?} s, error {:?} m", o.verdict, o.time_to_lock_s, o.lock_error_m);
        return Ok(());
    }
    let jobs: Vec<(usize, usize, u64)> = rooms
        .iter()
        .enumerate()
        .flat_map(|(r, room)| (1..=room.targets.len()).flat_map(move |t| (1..=args.seeds).map(move |s| (r, t, s))))
        .collect();
    let workers = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Result<GroundingOutcome, String>)>> = Mutex::new(Vec::new());
    let started = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..workers.min(jobs.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(r, t, s)) = jobs.get(i) else { break };
                let out = run_grounding_session(&rooms[r], t, s, &settings).map_err(|e| e.to_string());
                if args.verbose {
                    if let Ok(o) = &out {
                        eprintln!("{}", serde_json::to_string(o).unwrap_or_default());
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
    let mut outcomes = Vec::new();
    for (_, r) in results {
        outcomes.push(r?);
    }
    let summary = summarise(&outcomes, args.offline);
    let mut json = serde_json::to_value(&summary).map_err(|e| e.to_string())?;
    let per_room: serde_json::Map<String, serde_json::Value> = rooms
        .iter()
        .map(|room| {
            let mine: Vec<GroundingOutcome> = outcomes.iter().filter(|o| o.room == room.name).cloned().collect();
            (room.name.clone(), serde_json::to_value(summarise(&mine, args.offline)).unwrap_or_default())
        })
        .collect();
    let failures: Vec<serde_json::Value> = outcomes
        .iter()
        .filter(|o| o.verdict != LockVerdict::Correct)
        .map(|o| serde_json::json!({ "room": o.room, "target": o.target, "seed": o.seed, "verdict": o.verdict }))
        .collect();
    if let Some(obj) = json.as_object_mut() {
        obj.insert("per_room".into(), per_room.into());
        obj.insert("not_correct".into(), failures.into());
        obj.insert("wall_s".into(), ((started.elapsed().as_secs_f64() * 10.0).round() / 10.0).into());
    }
    println!("{}", serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?);
    Ok(())
}
