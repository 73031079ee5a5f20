//! The seeded sensor simulator: what a chest-mounted LiDAR phone delivers while a person walks
//! through a modelled room to a thermos cup and reaches for it, as engine [`Input`]s.
//!
//! - [`room`]: the room file format (`fixtures/rooms/*.json`, `docs/rooms.md`) and its validation.
//! - [`walk`] + [`route`] + [`body`]: a scripted, open-loop walker (stand, scan, walk the planned
//!   route, face the target, reach) and the body kinematics that put the camera on the chest.
//!   The scripted walk can take a deliberate wrong turn or overshoot at a corner
//!   ([`WalkOptions::wrong_turn`](options::WalkOptions), `overshoot`) with [`Deviation`] ground truth.
//!   Anything implementing [`Walker`] can drive the sensors instead (a closed-loop walker that
//!   follows the engine's guidance plugs in through [`Simulator::new`]).
//! - [`depth`], [`detect`], [`hand`], [`tracking`]: the sensors and their fault models.
//! - [`run`]: the frame loop that merges them into one time-ordered input stream.
//!
//! Same room, target and [`SimOptions`] (seed included) give the same inputs, bit for bit: the
//! only randomness is [`crate::rng::Rng`], forked per sensor so that changing one sensor's rate
//! does not reshuffle another's faults. There is no clock and no I/O here; the CLI
//! (`touvigation simulate`) reads the room and writes the session. See `docs/simulator.md`.
//!
//! ```
//! use touvigation::sim::{simulate, Room, SimOptions};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/rooms/L1.json");
//! let room = Room::from_json(&std::fs::read_to_string(path)?)?;
//! let opts = SimOptions { depth_hz: 0.0, detector_hz: 1.0, max_duration_s: 3.0, ..SimOptions::with_seed(7) };
//! let sim = simulate(&room, 3, &opts)?;
//! assert!(sim.inputs.len() > 150);
//! assert_eq!(sim.meta.source, "simulator");
//! # Ok(())
//! # }
//! ```

pub mod body;
pub mod depth;
pub mod detect;
pub mod distractors;
pub mod faults;
pub mod geometry;
pub mod ground_eval;
pub mod hand;
pub mod interactive;
pub mod options;
pub mod oracle;
pub mod room;
pub mod route;
pub mod run;
pub mod scene;
pub mod study;
pub mod tracking;
pub mod walk;

use std::io::{Seek, Write};

use serde::Serialize;

pub use body::{Activity, ArmState, BodyModel, BodyState, Walker};
pub use depth::{DepthCamera, DepthImage};
pub use detect::{CameraView, DetectorModel, DetectorRun};
pub use options::{SimOptions, WorldFrame};
pub use room::{Room, RoomError, RoomFile, Target};
pub use route::{Route, RouteError};
pub use options::{Overshoot, WrongTurn};
pub use run::{FrameTruth, SceneChange, SimCounts, Simulator, TargetLock};
pub use scene::Scene;
pub use walk::{Deviation, DeviationKind, ScriptedWalk};

use crate::input::Input;
use crate::rng::Rng;
use crate::session::{SessionError, SessionMeta, SessionWriter};
use crate::Config;

/// The value of [`SessionMeta::source`] for simulated sessions.
pub const SOURCE: &str = "simulator";

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("bad simulator option {field}: {detail}")]
    Options { field: &'static str, detail: String },
    #[error("room {room:?} has no target {number} (targets are numbered 1..={count})")]
    NoSuchTarget { room: String, number: usize, count: usize },
    #[error("cannot plan the walk: {0}")]
    Route(#[from] RouteError),
    #[error("cannot write the session: {0}")]
    Session(#[from] SessionError),
}

/// What a simulated walk was, beside its inputs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimSummary {
    pub room: String,
    pub target_number: usize,
    pub target_id: String,
    /// Bottom centre of the thermos cup, room frame.
    pub target_position_m: [f32; 3],
    pub seed: u64,
    pub route: Route,
    /// Cruise speed drawn for this session.
    pub speed_m_s: f32,
    pub step_length_m: f32,
    /// When the scripted walk ends (hold included) and when the hand touches the cup.
    pub walk_end_s: f64,
    pub touch_s: Option<f64>,
    /// When the reach begins (the arm leaves the hip a little after).
    pub reach_start_s: Option<f64>,
    /// Session time of the last frame (the walk end, or `max_duration_s` if that came first).
    pub duration_s: f64,
    pub counts: SimCounts,
    /// The `target` input sent (its time and box in the session's world frame), if any.
    pub target_lock: Option<TargetLock>,
    /// The deliberate deviations of the scripted walk (`walk.wrong_turn`, `walk.overshoot`), in
    /// walking order. Their times come from the plan and may lie past `duration_s` when
    /// `max_duration_s` cuts the walk short.
    pub deviations: Vec<Deviation>,
}

/// A whole simulated session in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    pub meta: SessionMeta,
    pub inputs: Vec<(f64, Input)>,
    pub summary: SimSummary,
    /// One entry per simulated frame, dropped ones included.
    pub truth: Vec<FrameTruth>,
}

impl Simulation {
    /// Ground truth of the walk's deliberate deviations (`summary.deviations`).
    pub fn deviations(&self) -> &[Deviation] {
        &self.summary.deviations
    }

    /// The target lock sent, if any (`summary.target_lock`).
    pub fn target_lock(&self) -> Option<&TargetLock> {
        self.summary.target_lock.as_ref()
    }
}

/// The planned parts of a simulation, before any frame is produced.
struct Plan<'r> {
    target: &'r Target,
    walk: ScriptedWalk,
}

fn plan<'r>(room: &'r Room, target_number: usize, opts: &SimOptions) -> Result<Plan<'r>, SimError> {
    opts.check().map_err(|p| SimError::Options { field: p.field, detail: p.detail })?;
    let target = room.target(target_number).ok_or_else(|| SimError::NoSuchTarget {
        room: room.name.clone(),
        number: target_number,
        count: room.targets.len(),
    })?;
    let body = BodyModel::new(opts.user_height_m, &opts.camera, &mut Rng::fork(opts.seed, "body"));
    // The reach is planned with the nominal calibration; the per-session offset is a few pixels.
    let c = &opts.camera;
    let k = crate::input::Intrinsics { fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy, width_px: c.image_width_px, height_px: c.image_height_px };
    let walk = ScriptedWalk::plan(room, target, &opts.walk, body, &k, &mut Rng::fork(opts.seed, "walk"))?;
    Ok(Plan { target, walk })
}

/// The session metadata a simulated session carries.
pub fn session_meta(room: &Room, target_number: usize, opts: &SimOptions) -> SessionMeta {
    let target = room.target(target_number);
    let description = format!(
        "simulated walk in room {} to target {} ({}: {}), seed {}, user height {:.2} m, depth {} Hz",
        room.name,
        target_number,
        target.map_or("?", |t| t.id.as_str()),
        target.map_or("", |t| t.description.as_str()),
        opts.seed,
        opts.user_height_m,
        opts.depth_hz,
    );
    SessionMeta {
        config: Config { user_height_m: opts.user_height_m, seed: opts.seed, ..Config::default() },
        source: SOURCE.to_string(),
        description,
    }
}

/// A streaming simulator for `target_number` (1-based) with the scripted walker, plus its summary
/// skeleton (counts and duration are filled in by [`finish_summary`]).
pub fn simulator<'r>(room: &'r Room, target_number: usize, opts: &SimOptions) -> Result<(Simulator<'r>, SimSummary), SimError> {
    let Plan { target, walk } = plan(room, target_number, opts)?;
    let summary = SimSummary {
        room: room.name.clone(),
        target_number,
        target_id: target.id.clone(),
        target_position_m: target.position_m.to_array(),
        seed: opts.seed,
        route: walk.route().clone(),
        speed_m_s: walk.speed_m_s(),
        step_length_m: opts.walk.step_length_ratio * opts.user_height_m,
        walk_end_s: walk.end_s().unwrap_or(0.0),
        touch_s: walk.touched_at_s(),
        reach_start_s: walk.reach_start_s(),
        duration_s: 0.0,
        counts: SimCounts::default(),
        target_lock: None,
        deviations: walk.deviations(opts.fps),
    };
    let body = walk.body_model().clone();
    let sim = Simulator::new(room, target, opts, Box::new(walk), body);
    Ok((sim, summary))
}

/// Fill in what only the finished stream knows.
pub fn finish_summary(summary: &mut SimSummary, sim: &Simulator<'_>) {
    summary.duration_s = sim.end_s();
    summary.counts = sim.counts();
    summary.target_lock = sim.target_lock().cloned();
}

/// Simulate the scripted walk to target `target_number` (1-based, as the CLI counts) in memory.
pub fn simulate(room: &Room, target_number: usize, opts: &SimOptions) -> Result<Simulation, SimError> {
    let (mut sim, mut summary) = simulator(room, target_number, opts)?;
    let inputs: Vec<(f64, Input)> = sim.by_ref().collect();
    finish_summary(&mut summary, &sim);
    Ok(Simulation { meta: session_meta(room, target_number, opts), inputs, summary, truth: sim.take_truth() })
}

/// Write a simulation as a session file (MCAP).
pub fn write_session<W: Write + Seek>(sim: &Simulation, w: W) -> Result<W, SimError> {
    write_inputs(&sim.meta, sim.inputs.iter().map(|(t, i)| (*t, i)), w)
}

/// Simulate straight into a session file without keeping the inputs (long, depth-heavy walks).
pub fn stream_session<W: Write + Seek>(room: &Room, target_number: usize, opts: &SimOptions, w: W) -> Result<(W, SimSummary), SimError> {
    let (mut sim, mut summary) = simulator(room, target_number, opts)?;
    let meta = session_meta(room, target_number, opts);
    let mut writer = SessionWriter::new(w, &meta)?;
    for (t, input) in sim.by_ref() {
        writer.write(t, &input)?;
    }
    finish_summary(&mut summary, &sim);
    Ok((writer.finish()?, summary))
}

/// Like [`stream_session`], with the engine in the loop and the simulated LLM oracle answering
/// its requests: the session records `settings {llm_enabled: true}` first and every answer as
/// an `llm_reply` / `llm_error` input, so replaying it gives the same grounding (natively and in
/// wasm) without an LLM.
pub fn stream_session_with_llm<W: Write + Seek>(
    room: &Room,
    target_number: usize,
    opts: &SimOptions,
    oracle: oracle::OracleOptions,
    w: W,
) -> Result<(W, SimSummary), SimError> {
    let (mut sim, mut summary) = simulator(room, target_number, opts)?;
    let meta = session_meta(room, target_number, opts);
    let target = room.target(target_number).cloned().ok_or_else(|| SimError::NoSuchTarget {
        room: room.name.clone(),
        number: target_number,
        count: room.targets.len(),
    })?;
    let mut writer = SessionWriter::new(w, &meta)?;
    let mut engine = crate::Engine::new(meta.config.clone());
    let settings = Input::Settings(crate::input::SettingsPatch { llm_enabled: Some(true), ..Default::default() });
    writer.write(0.0, &settings)?;
    let _ = engine.handle_input(0.0, settings);
    let mut oracle = Some(oracle::LlmOracle::new(room, &target, oracle, opts.seed));
    ground_eval::drive(&mut sim, &mut engine, &mut oracle, |t, input| writer.write(t, input), |_, _| false)?;
    finish_summary(&mut summary, &sim);
    Ok((writer.finish()?, summary))
}

fn write_inputs<'a, W: Write + Seek>(meta: &SessionMeta, inputs: impl Iterator<Item = (f64, &'a Input)>, w: W) -> Result<W, SimError> {
    let mut writer = SessionWriter::new(w, meta)?;
    for (t, input) in inputs {
        writer.write(t, input)?;
    }
    Ok(writer.finish()?)
}
