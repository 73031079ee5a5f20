//! Grounding evaluation: one simulated session with the scripted walker, the engine in the loop
//! and (optionally) the simulated LLM oracle answering its requests; the first lock is judged
//! against the ground truth. `touvigation grounding-eval` runs many of these.

use glam::Vec3;
use serde::Serialize;

use super::distractors::with_similar_distractors;
use super::options::SimOptions;
use super::oracle::{LlmOracle, OracleOptions};
use super::room::Room;
use super::{simulator, SimError};
use crate::input::{Input, SettingsPatch};
use super::run::Simulator;
use crate::output::{Emitted, LockSource, Output};
use crate::{Config, Engine};

/// A lock whose centre is within this of the true target centre is the right object.
pub const CORRECT_LOCK_M: f32 = 0.15;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LockVerdict {
    Correct,
    /// On another object of the kind a detector confuses with the target (a distractor).
    Distractor,
    /// Somewhere else (a false positive placed on a wall, a table top).
    Elsewhere,
    None,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundingOutcome {
    pub room: String,
    pub target: usize,
    pub seed: u64,
    pub verdict: LockVerdict,
    /// From the user's command to the lock.
    pub time_to_lock_s: Option<f64>,
    pub certain: Option<bool>,
    /// Distance from the locked box centre to the true target centre.
    pub lock_error_m: Option<f32>,
    pub llm_requests: u64,
    pub oracle_errors: u64,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EvalSettings {
    /// `None`: offline (no LLM).
    pub oracle: Option<OracleOptions>,
    /// Distractors of the target's shape: one beside it, and this many at other target spots.
    pub distractor_beside: bool,
    pub distractors_elsewhere: usize,
    pub max_duration_s: f64,
    /// Keep the engine's transcript (and the oracle's answers) in the outcome.
    pub trace: bool,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings { oracle: Some(OracleOptions::default()), distractor_beside: true, distractors_elsewhere: 2, max_duration_s: 60.0, trace: false }
    }
}

/// Run one session until the first lock (or the end of the walk).
pub fn run_grounding_session(room: &Room, target_number: usize, seed: u64, settings: &EvalSettings) -> Result<GroundingOutcome, SimError> {
    let target = room
        .target(target_number)
        .ok_or_else(|| SimError::NoSuchTarget { room: room.name.clone(), number: target_number, count: room.targets.len() })?
        .clone();
    let room = with_similar_distractors(room, &target, settings.distractor_beside, settings.distractors_elsewhere, seed);
    let mut opts = SimOptions { seed, target_lock_at_s: None, max_duration_s: settings.max_duration_s, ..SimOptions::default() };
    // The scripted walk does not wait for the engine: at the end of the route the person stands
    // facing the target until the cap, as a person told "checking" would, instead of the
    // session ending before the answers arrive.
    opts.walk.look_s = settings.max_duration_s as f32;
    let (mut sim, _) = simulator(&room, target_number, &opts)?;
    let mut engine = Engine::new(Config { user_height_m: opts.user_height_m, seed, ..Config::default() });
    let mut oracle = settings.oracle.clone().map(|o| LlmOracle::new(&room, &target, o, seed));
    let enabled = oracle.is_some();
    let _ = engine.handle_input(0.0, Input::Settings(SettingsPatch { llm_enabled: Some(enabled), ..SettingsPatch::default() }));
    let command_s = opts.command_at_s.unwrap_or(0.0);
    let true_centre = target.position_m + Vec3::Y * (room.target_object.height_m * 0.5);
    let mut outcome = GroundingOutcome {
        room: room.name.clone(),
        target: target_number,
        seed,
        verdict: LockVerdict::None,
        time_to_lock_s: None,
        certain: None,
        lock_error_m: None,
        llm_requests: 0,
        oracle_errors: 0,
        trace: Vec::new(),
    };
    let trace = settings.trace;
    let mut lock: Option<(f64, bool)> = None;
    let _ = drive(&mut sim, &mut engine, &mut oracle, |_, _| Ok::<(), ()>(()), |e, o| {
        if trace {
            outcome.trace.push(crate::transcript::line(e));
            if let (Output::LlmRequest(req), Some(o)) = (&e.output, o) {
                outcome.trace.push(format!("          oracle answers {}: {:?}", req.id, o.answers.last()));
            }
        }
        if matches!(e.output, Output::LlmRequest(_)) {
            outcome.llm_requests += 1;
        }
        if let Output::TargetLocked(l) = &e.output {
            if l.source == LockSource::Grounded && lock.is_none() {
                lock = Some((e.t_s, l.certain));
                return true;
            }
        }
        false
    });
    if let Some((t, certain)) = lock {
        outcome.time_to_lock_s = Some(t);
        outcome.certain = Some(certain);
    }
    if let Some(t) = outcome.time_to_lock_s.as_mut() {
        *t -= command_s;
    }
    if let Some(o) = &oracle {
        outcome.oracle_errors = o.answers.iter().filter(|a| a.erred).count() as u64;
    }
    if settings.trace {
        outcome.trace.push(format!("          true target centre (room) {true_centre:?}"));
        for o in room.objects.iter().filter(|o| o.id.starts_with("distractor")) {
            let b = o.bounds();
            outcome.trace.push(format!("          {} centre (room) {:.2?}", o.id, (b.min_m + b.max_m) * 0.5));
        }
        for e in engine.ground().snapshot().entities {
            let c = room_from_world_at(&sim, e_last_seen(&engine, e.id)).transform_point3((Vec3::from_array(e.min_m) + Vec3::from_array(e.max_m)) * 0.5);
            let size = Vec3::from_array(e.max_m) - Vec3::from_array(e.min_m);
            outcome.trace.push(format!("          entity {} {:?} {} hits {} at room {:.2?} size {:.2?}", e.id, e.status, e.label, e.hits, c, size));
        }
    }
    // Judge the lock in the room frame, with the drift at the time of the lock: the object the
    // guidance leads to from there.
    if let Some(centre_world) = locked_centre(&engine) {
        let m = room_from_world_at(&sim, outcome.time_to_lock_s.unwrap_or(0.0) + command_s);
        let centre = m.transform_point3(centre_world);
        let error = centre.distance(true_centre);
        outcome.lock_error_m = Some(error);
        outcome.verdict = if error <= CORRECT_LOCK_M {
            LockVerdict::Correct
        } else if room.objects.iter().filter(|o| o.class.is_some()).any(|o| {
            let b = o.bounds();
            centre.cmpge(b.min_m - Vec3::splat(0.1)).all() && centre.cmple(b.max_m + Vec3::splat(0.1)).all()
        }) {
            LockVerdict::Distractor
        } else {
            LockVerdict::Elsewhere
        };
    }
    Ok(outcome)
}

/// Session world to room frame through the true and reported camera poses of the frame nearest
/// `t_s` (so tracking drift is accounted for).
fn room_from_world_at(sim: &Simulator<'_>, t_s: f64) -> glam::Affine3A {
    let truth = sim.truth();
    let i = truth.partition_point(|f| f.t_s < t_s).min(truth.len().saturating_sub(1));
    match truth.get(i) {
        Some(f) => f.camera_room.to_affine() * f.reported.to_affine().inverse(),
        None => glam::Affine3A::IDENTITY,
    }
}

fn e_last_seen(engine: &Engine, id: u32) -> f64 {
    engine.ground().entities().iter().find(|e| e.id == id).map_or(0.0, |e| e.last_seen_s)
}

fn locked_centre(engine: &Engine) -> Option<Vec3> {
    engine.target().map(|t| t.centre_m())
}

/// Run the simulator with the engine in the loop: every input goes to `record` and then to the
/// engine; every output to `watch` (which returns true to stop); the engine's LLM requests go to
/// the oracle, whose answers are queued in the simulator and so come back as inputs in time
/// order (and are recorded like any other input).
pub fn drive<E>(
    sim: &mut Simulator<'_>,
    engine: &mut Engine,
    oracle: &mut Option<LlmOracle>,
    mut record: impl FnMut(f64, &Input) -> Result<(), E>,
    mut watch: impl FnMut(&Emitted, Option<&LlmOracle>) -> bool,
) -> Result<(), E> {
    while let Some((t_s, input)) = sim.next() {
        // Bounded: a timer that did not move on would otherwise spin here.
        for _ in 0..16 {
            let Some(deadline) = engine.next_timeout().filter(|d| *d <= t_s) else { break };
            engine.handle_timeout(deadline);
            if pass_outputs(engine, sim, oracle, &mut watch) {
                return Ok(());
            }
        }
        record(t_s, &input)?;
        let _ = engine.handle_input(t_s, input);
        if pass_outputs(engine, sim, oracle, &mut watch) {
            return Ok(());
        }
    }
    Ok(())
}

fn pass_outputs(engine: &mut Engine, sim: &mut Simulator<'_>, oracle: &mut Option<LlmOracle>, watch: &mut impl FnMut(&Emitted, Option<&LlmOracle>) -> bool) -> bool {
    let mut stop = false;
    while let Some(e) = engine.poll_output() {
        if let (Output::LlmRequest(req), Some(o)) = (&e.output, oracle.as_mut()) {
            answer_request(sim, o, e.t_s, req);
        }
        stop |= watch(&e, oracle.as_ref());
    }
    stop
}

/// The oracle answers an LLM request sent at `t_s`; its answer is queued in the simulator and
/// comes back as an input in time order. The LLM sees the images: the objects that were really
/// in the views' boxes, and, for the entity's box, that view's true camera pose (wherever drift
/// has put the box).
pub fn answer_request(sim: &mut Simulator<'_>, oracle: &mut LlmOracle, t_s: f64, req: &crate::ground::LlmRequest) {
    let view_s = req.views.first().map_or(t_s, |v| v.frame_timestamp_s - sim.frame_clock_offset_s());
    let m = room_from_world_at(sim, view_s);
    let seen: Vec<_> = req.views.iter().map(|v| sim.detection_owner(v.frame_timestamp_s, v.box_norm)).collect();
    let (at, input) = oracle.answer(t_s, req, &seen, |p| m.transform_point3(p));
    sim.inject(at, input);
}

/// Summary over many outcomes, as `grounding-eval` prints it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundingSummary {
    pub sessions: usize,
    pub correct_lock: usize,
    pub distractor_lock: usize,
    pub elsewhere_lock: usize,
    pub no_lock: usize,
    pub correct_rate: f64,
    pub median_time_to_lock_s: Option<f64>,
    pub p90_time_to_lock_s: Option<f64>,
    pub mean_llm_requests: f64,
    pub oracle_errors: u64,
    pub offline: bool,
}

pub fn summarise(outcomes: &[GroundingOutcome], offline: bool) -> GroundingSummary {
    let count = |v: LockVerdict| outcomes.iter().filter(|o| o.verdict == v).count();
    let mut times: Vec<f64> = outcomes.iter().filter_map(|o| o.time_to_lock_s).collect();
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| (!times.is_empty()).then(|| times[((times.len() - 1) as f64 * p).round() as usize]);
    let n = outcomes.len().max(1) as f64;
    GroundingSummary {
        sessions: outcomes.len(),
        correct_lock: count(LockVerdict::Correct),
        distractor_lock: count(LockVerdict::Distractor),
        elsewhere_lock: count(LockVerdict::Elsewhere),
        no_lock: count(LockVerdict::None),
        correct_rate: count(LockVerdict::Correct) as f64 / n,
        median_time_to_lock_s: pct(0.5),
        p90_time_to_lock_s: pct(0.9),
        mean_llm_requests: outcomes.iter().map(|o| o.llm_requests as f64).sum::<f64>() / n,
        oracle_errors: outcomes.iter().map(|o| o.oracle_errors).sum(),
        offline,
    }
}
