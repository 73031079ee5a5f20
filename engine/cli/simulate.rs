//! `simulate`: render a seeded walk through a modelled room into a session file.

use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use touvigation::sim::{stream_session, DeviationKind, Overshoot, Room, SimOptions, WrongTurn};

#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Room file (JSON, see docs/rooms.md), e.g. fixtures/rooms/L1.json
    #[arg(long)]
    pub room: PathBuf,
    /// Target position, numbered 1.. in the room file's order
    #[arg(long)]
    pub target: usize,
    /// Seed of every random choice (same seed, same session byte for byte)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output session (.mcap)
    #[arg(long)]
    pub out: PathBuf,
    /// Simulator options (a SimOptions JSON; absent fields keep their defaults). Flags override it.
    #[arg(long)]
    pub options: Option<PathBuf>,
    /// Standing height of the simulated person, metres
    #[arg(long)]
    pub user_height: Option<f32>,
    /// Frames per second carrying depth (0 = no depth); each depth frame is about 147 KB
    #[arg(long)]
    pub depth_hz: Option<f64>,
    /// Stop after this many seconds of session time even if the walk is not over
    #[arg(long)]
    pub max_duration: Option<f64>,
    /// A deliberate wrong turn: at route corner CORNER (1..) turn DEG off the correct heading
    /// (positive = further left), walk METRES, then turn around and rejoin the route at the corner
    #[arg(long, value_name = "CORNER:DEG:METRES", value_parser = parse_wrong_turn)]
    pub wrong_turn: Option<WrongTurn>,
    /// A deliberate overshoot: walk METRES past route corner CORNER (1..), then come back to it
    #[arg(long, value_name = "CORNER:METRES", value_parser = parse_overshoot)]
    pub overshoot: Option<Overshoot>,
    /// Send no `target` input (by default the true target box is sent 0.5 s after the command)
    #[arg(long)]
    pub no_target_lock: bool,
    /// Ground the target instead of pinning it: run the engine in the loop with the simulated
    /// vision LLM answering its requests (answers are recorded as inputs). Implies --no-target-lock.
    #[arg(long)]
    pub llm_oracle: bool,
    /// The simulated LLM's error rate (with --llm-oracle; default 0.05).
    #[arg(long, value_name = "RATE")]
    pub llm_error_rate: Option<f64>,
    /// Add look-alike distractors: a steel bottle beside the target and N at other target spots.
    #[arg(long, value_name = "N")]
    pub distractors: Option<usize>,
}

fn parse_fields<const N: usize>(text: &str, shape: &str) -> Result<[String; N], String> {
    let parts: Vec<String> = text.split(':').map(|p| p.trim().to_string()).collect();
    parts.try_into().map_err(|_| format!("expected {shape}, got {text:?}"))
}

fn parse_num<T: std::str::FromStr>(what: &str, text: &str) -> Result<T, String> {
    text.parse().map_err(|_| format!("{what} {text:?} is not a number"))
}

fn parse_wrong_turn(text: &str) -> Result<WrongTurn, String> {
    let [c, d, m] = parse_fields::<3>(text, "CORNER:DEG:METRES")?;
    Ok(WrongTurn { at_corner: parse_num("CORNER", &c)?, turn_deg: parse_num("DEG", &d)?, walk_m: parse_num("METRES", &m)? })
}

fn parse_overshoot(text: &str) -> Result<Overshoot, String> {
    let [c, m] = parse_fields::<2>(text, "CORNER:METRES")?;
    Ok(Overshoot { at_corner: parse_num("CORNER", &c)?, extra_m: parse_num("METRES", &m)? })
}

pub fn run(args: &SimulateArgs) -> Result<(), String> {
    let text = std::fs::read_to_string(&args.room).map_err(|e| format!("cannot read {}: {e}", args.room.display()))?;
    let room = Room::from_json(&text).map_err(|e| format!("{}: {e}", args.room.display()))?;
    let mut opts = match &args.options {
        Some(path) => {
            let json = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            serde_json::from_str::<SimOptions>(&json).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => SimOptions::default(),
    };
    opts.seed = args.seed;
    if let Some(h) = args.user_height {
        opts.user_height_m = h;
    }
    if let Some(hz) = args.depth_hz {
        opts.depth_hz = hz;
    }
    if let Some(s) = args.max_duration {
        opts.max_duration_s = s;
    }
    if let Some(w) = args.wrong_turn {
        opts.walk.wrong_turn = Some(w);
    }
    if let Some(o) = args.overshoot {
        opts.walk.overshoot = Some(o);
    }
    if args.no_target_lock || args.llm_oracle {
        opts.target_lock_at_s = None;
    }
    let room = match (args.distractors, room.target(args.target).cloned()) {
        (Some(n), Some(target)) => touvigation::sim::distractors::with_similar_distractors(&room, &target, true, n, args.seed),
        _ => room,
    };
    let mut oracle = touvigation::sim::oracle::OracleOptions::default();
    if let Some(r) = args.llm_error_rate {
        if !(0.0..=1.0).contains(&r) {
            return Err("--llm-error-rate must be from 0 to 1".into());
        }
        oracle.error_rate = r;
    }
    let file = std::fs::File::create(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let started = Instant::now();
    let (writer, summary) = if args.llm_oracle {
        touvigation::sim::stream_session_with_llm(&room, args.target, &opts, oracle, BufWriter::new(file))
    } else {
        stream_session(&room, args.target, &opts, BufWriter::new(file))
    }
    .map_err(|e| e.to_string())?;
    let file = writer.into_inner().map_err(|e| format!("cannot write {}: {}", args.out.display(), e.error()))?;
    file.sync_all().map_err(|e| format!("cannot write {}: {e}", args.out.display()))?;
    let bytes = std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0);
    let c = summary.counts;
    println!(
        "{}: room {} target {} ({}) seed {}: {} frames ({} dropped), {} depth frames, {} detector runs ({} boxes, target in {}), {} hand poses, {} step updates, {:.1} s session (route {:.1} m), {} bytes, simulated in {:.2} s",
        args.out.display(),
        summary.room,
        summary.target_number,
        summary.target_id,
        summary.seed,
        c.frames,
        c.dropped_frames,
        c.depth_frames,
        c.detector_runs,
        c.detections,
        c.target_detections,
        c.hand_poses,
        c.step_updates,
        summary.duration_s,
        summary.route.length_m,
        bytes,
        started.elapsed().as_secs_f64(),
    );
    if let Some(lock) = &summary.target_lock {
        let (a, b) = (lock.target.min_m, lock.target.max_m);
        println!(
            "target lock at {:.2} s: {} in [{:.3}, {:.3}, {:.3}]..[{:.3}, {:.3}, {:.3}] m",
            lock.t_s, lock.target.label, a[0], a[1], a[2], b[0], b[1], b[2]
        );
    }
    for d in &summary.deviations {
        let kind = match d.kind {
            DeviationKind::WrongTurn => "wrong turn",
            DeviationKind::Overshoot => "overshoot",
        };
        println!(
            "{kind} at corner {} ({:.2}, {:.2}), {:.2} m: off the route {:.3} s, turns back {:.3} s, back at the corner {:.3} s, back on the route {:.3} s",
            d.corner, d.corner_m[0], d.corner_m[1], d.leg_m, d.begins_s, d.turn_back_s, d.back_at_corner_s, d.ends_s
        );
    }
    Ok(())
}
