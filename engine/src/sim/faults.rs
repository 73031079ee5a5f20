//! Fault injection: a simulated session in which something goes wrong, the engine in the loop,
//! and everything it says kept. The scenarios (engine/tests/faults.rs, golden transcripts in
//! fixtures/golden/faults/) check that each fault is said, that no direction is given on data
//! the engine cannot trust, and that guidance resumes once the fault is over.
//!
//! Sensor faults are applied to the simulator's input stream on its way to the engine, the way a
//! broken host or sensor would deliver it; physical changes (the target moved, a person stepping
//! into the route) are [`SceneChange`]s, so the depth camera and the detector see them.

use std::collections::VecDeque;

use super::ground_eval::answer_request;
use super::oracle::{LlmOracle, OracleOptions};
use super::options::SimOptions;
use super::room::Room;
use super::run::{SceneChange, Simulator};
use super::{session_meta, simulator, SimError};
use crate::input::{CameraFrame, Input, SettingsPatch, TrackingState};
use crate::output::{Emitted, Output};
use crate::session::SessionMeta;
use crate::Engine;

/// Something wrong with what the sensors deliver, over a window of session time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorFault {
    /// Tracking is lost: frames say `not_available` and carry the pose where it was lost (what
    /// ARKit reports while it cannot localise), depth included. From `to_s` it has relocalised.
    TrackingLost { from_s: f64, to_s: f64 },
    /// Frames come without depth (the LiDAR covered or throttled).
    DepthDropout { from_s: f64, to_s: f64 },
    /// No frames at all (the camera froze), and so nothing computed from frames either.
    FrozenCamera { from_s: f64, to_s: f64 },
    /// Each pair of frames is delivered the wrong way round: the later frame first, the earlier
    /// one after it, late (filed at the later frame's session time, as the host files late input).
    TimestampsOutOfOrder { from_s: f64, to_s: f64 },
    /// Every `every`-th frame has a broken pose: NaN, then a position kilometres away, in turn.
    BadPoses { from_s: f64, to_s: f64, every: u32 },
    /// From `from_s` frames come at `hz` only (battery saving). Frames with depth are kept (a
    /// phone that lowers its frame rate still gives depth with its frames; the simulator's depth
    /// rate is below `hz` in the tests), and detections and hand poses of dropped frames go with them.
    FrameRate { from_s: f64, hz: f64 },
}

impl SensorFault {
    fn window(&self) -> (f64, f64) {
        match *self {
            SensorFault::TrackingLost { from_s, to_s }
            | SensorFault::DepthDropout { from_s, to_s }
            | SensorFault::FrozenCamera { from_s, to_s }
            | SensorFault::TimestampsOutOfOrder { from_s, to_s }
            | SensorFault::BadPoses { from_s, to_s, .. } => (from_s, to_s),
            SensorFault::FrameRate { from_s, .. } => (from_s, f64::INFINITY),
        }
    }

    fn active(&self, t_s: f64) -> bool {
        let (from, to) = self.window();
        t_s >= from && t_s < to
    }
}

/// One scenario: a scripted walk (the simulator's default walker) in `room` to target
/// `target_number`, with sensor faults, scene changes and, when `oracle` is set, the simulated
/// LLM answering the engine (with its own faults: timeouts, garbage, the wrong object).
#[derive(Debug, Clone)]
pub struct Scenario {
    pub target_number: usize,
    pub opts: SimOptions,
    pub oracle: Option<OracleOptions>,
    pub faults: Vec<SensorFault>,
    pub changes: Vec<(f64, SceneChange)>,
}

/// What a scenario gave: the inputs exactly as the engine got them (replaying them gives the
/// same outputs) and every output with its time.
#[derive(Debug, Clone)]
pub struct ScenarioRun {
    pub meta: SessionMeta,
    pub inputs: Vec<(f64, Input)>,
    pub outputs: Vec<Emitted>,
    /// The room position of the target at the end (it may have been moved).
    pub target_room_m: [f32; 3],
}

/// Applies the sensor faults to the stream, in order.
struct Injector {
    faults: Vec<SensorFault>,
    /// The last pose tracked normally: what ARKit keeps reporting while tracking is lost.
    last_good_pose: Option<crate::input::Pose>,
    /// A frame held back to be delivered after the next one.
    held: Option<CameraFrame>,
    /// Per thinning fault, the period of the last frame kept.
    kept_period: Vec<Option<i64>>,
    /// Frame timestamps dropped by thinning whose detections or hand poses may still come.
    thinned: VecDeque<f64>,
    bad_count: u32,
    latest_t_s: f64,
}

impl Injector {
    fn new(faults: Vec<SensorFault>) -> Injector {
        let n = faults.len();
        Injector { faults, last_good_pose: None, held: None, kept_period: vec![None; n], thinned: VecDeque::new(), bad_count: 0, latest_t_s: 0.0 }
    }

    /// What reaches the engine for one input from the simulator (nothing, it, or more).
    fn feed(&mut self, t_s: f64, input: Input, out: &mut VecDeque<(f64, Input)>) {
        let Input::Frame(mut frame) = input else {
            // Detections and hand poses are computed from frames: a frozen camera has none, and
            // a frame the host never got has none either.
            let of_frame = match &input {
                Input::Detections(d) => Some(d.frame_timestamp_s),
                Input::HandPose(h) => Some(h.frame_timestamp_s),
                _ => None,
            };
            let frozen = self.faults.iter().any(|f| matches!(f, SensorFault::FrozenCamera { .. }) && f.active(t_s));
            let thinned = of_frame.is_some_and(|ts| self.thinned.iter().any(|d| *d == ts));
            if !(of_frame.is_some() && (frozen || thinned)) {
                self.deliver(t_s, input, out);
            }
            return;
        };
        // Detector and hand latencies are well under a second.
        while self.thinned.front().is_some_and(|ts| *ts < frame.timestamp_s - 2.0) {
            self.thinned.pop_front();
        }
        let mut hold = false;
        let mut tracking_lost = false;
        for (k, fault) in self.faults.iter().enumerate() {
            match *fault {
                SensorFault::FrameRate { from_s, hz } if t_s >= from_s => {
                    // One frame per period of 1 / hz, the first in it.
                    let period = ((t_s - from_s) * hz + 1e-4).floor() as i64;
                    if self.kept_period[k] == Some(period) && frame.depth_size.is_none() {
                        self.thinned.push_back(frame.timestamp_s);
                        return;
                    }
                    self.kept_period[k] = Some(period);
                }
                _ if !fault.active(t_s) => {}
                SensorFault::FrozenCamera { .. } => return,
                SensorFault::DepthDropout { .. } => {
                    frame.depth_size = None;
                    frame.depth_m.clear();
                    frame.confidence.clear();
                }
                SensorFault::TrackingLost { .. } => tracking_lost = true,
                SensorFault::TimestampsOutOfOrder { .. } => hold = self.held.is_none(),
                SensorFault::BadPoses { every, .. } => {
                    self.bad_count += 1;
                    if self.bad_count % every.max(1) == 0 {
                        if (self.bad_count / every.max(1)) % 2 == 0 {
                            frame.world_from_camera.position_m[0] = f32::NAN;
                        } else {
                            frame.world_from_camera.position_m[2] = 3.0e6;
                        }
                    }
                }
                SensorFault::FrameRate { .. } => {}
            }
        }
        if tracking_lost {
            frame.world_from_camera = self.last_good_pose.unwrap_or(frame.world_from_camera);
            frame.tracking = TrackingState::NotAvailable;
        } else if frame.tracking == TrackingState::Normal && frame.world_from_camera.position_m.iter().all(|c| c.is_finite() && c.abs() < 1e3) {
            self.last_good_pose = Some(frame.world_from_camera);
        }
        if hold {
            self.held = Some(frame);
            return;
        }
        self.deliver(t_s, Input::Frame(frame), out);
        if let Some(late) = self.held.take() {
            self.deliver(t_s, Input::Frame(late), out);
        }
    }

    fn deliver(&mut self, t_s: f64, input: Input, out: &mut VecDeque<(f64, Input)>) {
        // A late input is filed at the latest session time so far, as the hosts do.
        self.latest_t_s = self.latest_t_s.max(t_s);
        out.push_back((self.latest_t_s, input));
    }
}

/// Run a scenario with the engine in the loop (the LLM oracle, when set, answers its requests
/// from ground truth as in the grounding evaluation).
pub fn run(room: &Room, scenario: &Scenario) -> Result<ScenarioRun, SimError> {
    let (mut sim, _) = simulator(room, scenario.target_number, &scenario.opts)?;
    for (at, change) in &scenario.changes {
        sim.schedule(*at, change.clone());
    }
    let meta = session_meta(room, scenario.target_number, &scenario.opts);
    let mut engine = Engine::new(meta.config.clone());
    let mut inputs = Vec::new();
    let mut outputs = Vec::new();
    let mut oracle = match &scenario.oracle {
        Some(o) => {
            let target = room.target(scenario.target_number).cloned().ok_or(SimError::NoSuchTarget {
                room: room.name.clone(),
                number: scenario.target_number,
                count: room.targets.len(),
            })?;
            let settings = Input::Settings(SettingsPatch { llm_enabled: Some(true), ..Default::default() });
            let _ = engine.handle_input(0.0, settings.clone());
            inputs.push((0.0, settings));
            Some(LlmOracle::new(room, &target, o.clone(), scenario.opts.seed))
        }
        None => None,
    };
    let mut injector = Injector::new(scenario.faults.clone());
    let mut queue = VecDeque::new();
    // Answers to requests made near the end would come after the walk's last frame: the
    // session ends with its frames.
    let end_s = sim.end_s();
    while let Some((t_s, input)) = sim.next().filter(|(t_s, _)| *t_s <= end_s) {
        injector.feed(t_s, input, &mut queue);
        while let Some((t_s, input)) = queue.pop_front() {
            // The host wakes the engine at its deadlines between inputs (bounded, as in replay).
            for _ in 0..16 {
                let Some(deadline) = engine.next_timeout().filter(|d| *d <= t_s) else { break };
                engine.handle_timeout(deadline);
                pass_outputs(&mut engine, &mut sim, &mut oracle, &mut outputs);
            }
            let _ = engine.handle_input(t_s, input.clone());
            inputs.push((t_s, input));
            pass_outputs(&mut engine, &mut sim, &mut oracle, &mut outputs);
        }
    }
    Ok(ScenarioRun { meta, inputs, outputs, target_room_m: sim.target_position_m().to_array() })
}

fn pass_outputs(engine: &mut Engine, sim: &mut Simulator<'_>, oracle: &mut Option<LlmOracle>, outputs: &mut Vec<Emitted>) {
    while let Some(e) = engine.poll_output() {
        if let (Output::LlmRequest(req), Some(o)) = (&e.output, oracle.as_mut()) {
            answer_request(sim, o, e.t_s, req);
        }
        outputs.push(e);
    }
}
