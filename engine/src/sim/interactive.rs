//! The simulated walk driven live by a person at a desktop: the host's controls (arrow keys,
//! on-screen buttons) turn and move the simulated body, and the sensor simulator renders what a
//! chest-worn phone would report, step by step as wall time passes. The desktop app feeds these
//! inputs to the engine exactly as it feeds a phone's, so guidance and the clock-direction
//! tutorial can be tried without a phone.
//!
//! Unlike the scripted and closed-loop walkers this one has no end: the host stops it. Ground
//! truth per frame is discarded as it is made (an endless session must not grow), and the
//! simulated LLM can answer the engine's requests from what the detector really saw.

use std::cell::RefCell;
use std::rc::Rc;

use glam::Vec2;
use serde::Serialize;

use super::body::{Activity, BodyModel, BodyState, Walker};
use super::geometry::direction_of_yaw;
use super::oracle::{LlmOracle, OracleOptions};
use super::{Room, SimError, SimOptions, Simulator};
use crate::ground::LlmRequest;
use crate::input::Input;
use crate::rng::Rng;
use crate::session::SessionMeta;
use crate::Config;

/// The longest wall-clock step taken at once: a background tab that wakes up resumes rather
/// than rendering minutes of frames in one go.
pub const MAX_STEP_S: f64 = 0.5;
/// Controls beyond these are clamped: a brisk walk and a quick turn on the spot.
pub const MAX_WALK_M_S: f32 = 1.2;
pub const MAX_TURN_RAD_S: f32 = 2.5;
/// The body stops this far from walls and furniture (half a shoulder width and a little).
pub const BODY_RADIUS_M: f32 = 0.22;
/// Turning on the spot is counted as a shuffle step per this much rotation (pedometers count them).
const TURN_STEP_RAD: f32 = 0.6;
/// An interactive session runs until the host stops it; this only bounds the simulator's clock.
const MAX_SESSION_S: f64 = 4.0 * 3600.0;

/// What the person does now: the host sets it before each step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Controls {
    /// Positive turns left (counter-clockwise seen from above), like the body yaw.
    pub turn_rad_s: f32,
    /// Forward speed; negative steps back.
    pub walk_m_s: f32,
}

impl Controls {
    fn clamped(self) -> Controls {
        let clamp = |v: f32, max: f32| if v.is_finite() { v.clamp(-max, max) } else { 0.0 };
        Controls { turn_rad_s: clamp(self.turn_rad_s, MAX_TURN_RAD_S), walk_m_s: clamp(self.walk_m_s, MAX_WALK_M_S) }
    }
}

/// Where the person really is (room frame), for the desktop view and tests.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Truth {
    pub t_s: f64,
    pub position_m: [f32; 2],
    pub yaw_rad: f32,
    /// Bottom centre of the target object, room frame.
    pub target_m: [f32; 3],
    /// Horizontal distance from the body axis to the target.
    pub target_distance_m: f32,
    /// Whether the last step was stopped by a wall or furniture.
    pub blocked: bool,
    pub steps: u64,
}

/// The body the controls move, shared between the walker (called by the simulator per frame)
/// and the host side.
struct Body {
    controls: Controls,
    state: BodyState,
    last_t_s: Option<f64>,
    step_m: f32,
    blocked: bool,
}

struct ControlledWalker {
    room: Room,
    body: Rc<RefCell<Body>>,
}

impl Walker for ControlledWalker {
    fn body_at(&mut self, t_s: f64) -> BodyState {
        let mut b = self.body.borrow_mut();
        let dt_s = b.last_t_s.map_or(0.0, |last| (t_s - last).clamp(0.0, MAX_STEP_S)) as f32;
        b.last_t_s = Some(t_s);
        let c = b.controls;
        let yaw = b.state.yaw_rad + c.turn_rad_s * dt_s;
        let heading = direction_of_yaw(yaw);
        let from = b.state.position_m;
        let to = from + heading * (c.walk_m_s * dt_s);
        // Blocked by walls and furniture: the person stops against them rather than passing through.
        let moved = if self.room.clearance_m(to) >= BODY_RADIUS_M || self.room.clearance_m(to) > self.room.clearance_m(from) {
            to
        } else {
            from
        };
        b.blocked = c.walk_m_s != 0.0 && moved == from;
        let walked_m = moved.distance(from);
        let step_m = b.step_m;
        let s = &mut b.state;
        s.yaw_rad = yaw;
        s.position_m = moved;
        let turning = walked_m == 0.0 && c.turn_rad_s != 0.0;
        s.gait_progress += if turning { (c.turn_rad_s * dt_s).abs() / TURN_STEP_RAD } else { walked_m / step_m };
        s.steps = s.gait_progress.max(0.0) as u64;
        s.turning_steps = turning;
        s.gait_amplitude = (walked_m / dt_s.max(1e-3) / 0.55).clamp(0.0, 1.0);
        s.activity = if walked_m > 0.0 {
            Activity::Walking
        } else if turning {
            Activity::Turning
        } else {
            Activity::Standing
        };
        *s
    }

    fn end_s(&self) -> Option<f64> {
        None
    }
}

/// A live simulated session: step it with the controls, take the inputs.
pub struct InteractiveSim {
    sim: Simulator<'static>,
    body: Rc<RefCell<Body>>,
    /// The next input, already made but later than the last step's end.
    held: Option<(f64, Input)>,
    t_s: f64,
    target_m: glam::Vec3,
    oracle: LlmOracle,
    meta: SessionMeta,
}

impl InteractiveSim {
    /// `target_number` is 1-based, as the CLI counts.
    pub fn new(room: &Room, target_number: usize, seed: u64, user_height_m: f32) -> Result<InteractiveSim, SimError> {
        let target = room.target(target_number).ok_or_else(|| SimError::NoSuchTarget { room: room.name.clone(), number: target_number, count: room.targets.len() })?.clone();
        let opts = SimOptions {
            seed,
            user_height_m: user_height_m.clamp(1.0, 2.3),
            max_duration_s: MAX_SESSION_S,
            // The person at the desk asks; nothing is pinned.
            command_at_s: None,
            target_lock_at_s: None,
            ..SimOptions::default()
        };
        let body_model = BodyModel::new(opts.user_height_m, &opts.camera, &mut Rng::fork(seed, "body"));
        let body = Rc::new(RefCell::new(Body {
            controls: Controls::default(),
            state: BodyState::standing(room.start.position_m, room.start.yaw_rad),
            last_t_s: None,
            step_m: opts.walk.step_length_ratio * opts.user_height_m,
            blocked: false,
        }));
        let walker = ControlledWalker { room: room.clone(), body: body.clone() };
        let sim = Simulator::new(room, &target, &opts, Box::new(walker), body_model);
        let description = format!(
            "interactive simulated walk in room {} to target {} ({}), seed {seed}, user height {:.2} m",
            room.name, target_number, target.id, opts.user_height_m
        );
        let meta = SessionMeta {
            config: Config { user_height_m: opts.user_height_m, seed, ..Config::default() },
            source: "simulator".to_string(),
            description,
        };
        let oracle = LlmOracle::new(room, &target, OracleOptions::default(), seed);
        Ok(InteractiveSim { sim, body, held: None, t_s: 0.0, target_m: target.position_m, oracle, meta })
    }

    pub fn meta(&self) -> &SessionMeta {
        &self.meta
    }

    /// Session seconds simulated so far.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Move the body with `controls` for `dt_s` (clamped to 0..MAX_STEP_S) and return the sensor
    /// inputs made in that interval, in time order.
    pub fn step(&mut self, dt_s: f64, controls: Controls) -> Vec<(f64, Input)> {
        let dt_s = if dt_s.is_finite() { dt_s.clamp(0.0, MAX_STEP_S) } else { 0.0 };
        self.body.borrow_mut().controls = controls.clamped();
        let until_s = self.t_s + dt_s;
        let mut out = Vec::new();
        loop {
            let Some((t, input)) = self.held.take().or_else(|| self.sim.next()) else { break };
            if t > until_s {
                self.held = Some((t, input));
                break;
            }
            out.push((t, input));
        }
        self.t_s = until_s;
        // Ground truth is only needed by evaluations; an endless session must not keep it.
        drop(self.sim.take_truth());
        out
    }

    /// Answer an engine `llm_request` as the simulated vision LLM would (from what the detector
    /// boxes really showed); the answer arrives among the inputs of a later step.
    pub fn answer(&mut self, t_s: f64, request: &LlmRequest) {
        super::ground_eval::answer_request(&mut self.sim, &mut self.oracle, t_s, request);
    }

    pub fn truth(&self) -> Truth {
        let b = self.body.borrow();
        let p = b.state.position_m;
        Truth {
            t_s: self.t_s,
            position_m: p.to_array(),
            yaw_rad: b.state.yaw_rad,
            target_m: self.target_m.to_array(),
            target_distance_m: p.distance(Vec2::new(self.target_m.x, self.target_m.z)),
            blocked: b.blocked,
            steps: b.state.steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Engine, Output};

    fn room() -> Room {
        Room::from_json(include_str!("../../../fixtures/rooms/L1.json")).expect("L1 parses")
    }

    #[test]
    fn walking_forward_moves_the_body_and_makes_frames() {
        let room = room();
        let mut sim = InteractiveSim::new(&room, 1, 7, 1.7).expect("sim");
        let start = sim.truth();
        let mut frames = 0;
        let mut last_t = -1.0;
        for _ in 0..20 {
            for (t, input) in sim.step(0.1, Controls { turn_rad_s: 0.0, walk_m_s: 0.5 }) {
                assert!(t >= last_t, "inputs in time order");
                last_t = t;
                frames += matches!(input, Input::Frame(_)) as usize;
            }
        }
        let end = sim.truth();
        let moved = Vec2::from(end.position_m).distance(Vec2::from(start.position_m));
        assert!((0.5..=1.05).contains(&moved) || end.blocked, "walked {moved} m in 2 s at 0.5 m/s");
        assert!((115..=121).contains(&frames), "60 Hz for 2 s: {frames}");
    }

    #[test]
    fn the_engine_accepts_every_input_and_turns_are_seen() {
        let room = room();
        let mut sim = InteractiveSim::new(&room, 1, 3, 1.7).expect("sim");
        let mut engine = Engine::new(sim.meta().config.clone());
        let yaw0 = sim.truth().yaw_rad;
        for _ in 0..30 {
            for (t, input) in sim.step(0.1, Controls { turn_rad_s: 0.5, walk_m_s: 0.0 }) {
                assert!(engine.handle_input(t, input).is_ok());
            }
        }
        assert!((sim.truth().yaw_rad - yaw0 - 1.5).abs() < 0.05);
        while let Some(e) = engine.poll_output() {
            assert!(!matches!(e.output, Output::Warning(_)), "no warnings: {e:?}");
        }
        assert!(engine.snapshot().frames_accepted > 170);
    }

    #[test]
    fn bad_controls_and_steps_are_clamped() {
        let room = room();
        let mut sim = InteractiveSim::new(&room, 2, 1, 1.7).expect("sim");
        let p0 = sim.truth().position_m;
        // Only what is due at t = 0 (the first frame and what comes with it).
        assert!(sim.step(f64::NAN, Controls { turn_rad_s: f32::NAN, walk_m_s: f32::INFINITY }).iter().all(|(t, _)| *t == 0.0));
        assert_eq!(sim.t_s(), 0.0);
        assert_eq!(sim.truth().position_m, p0);
        // A huge step is one of at most MAX_STEP_S.
        let n = sim.step(1e9, Controls::default()).len();
        assert!(n < 60, "{n} inputs for one clamped step");
        assert!((sim.t_s() - MAX_STEP_S).abs() < 1e-9);
    }

    #[test]
    fn walls_stop_the_body() {
        let room = room();
        let mut sim = InteractiveSim::new(&room, 1, 5, 1.7).expect("sim");
        for _ in 0..400 {
            sim.step(0.1, Controls { turn_rad_s: 0.0, walk_m_s: 1.2 });
        }
        let t = sim.truth();
        assert!(room.clearance_m(Vec2::from(t.position_m)) >= BODY_RADIUS_M * 0.9, "inside the free space");
        assert!(t.blocked, "40 s of walking ends against something");
    }
}
