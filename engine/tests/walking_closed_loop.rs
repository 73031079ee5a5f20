//! Closed loop: a simulated person who does what the engine says (turns toward the direction
//! given, walks the route the engine planned) except for one deliberate mistake: a wrong turn
//! or an overshoot at a chosen corner of the engine's own route. The sensors (depth, detector,
//! tracking, pedometer) are the simulator's; the walker reads the engine's route after every
//! frame. Checked: no correction at all on a walk that follows the guidance; on a deviation, a
//! correction within 100 ms of the pose that shows it; arrival within reach in both rooms.
#![cfg(not(target_arch = "wasm32"))]

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

use glam::Vec2;
use touvigation::output::{Priority, Stage};
use touvigation::rng::Rng;
use touvigation::sim::body::{Activity, BodyModel, BodyState, Walker};
use touvigation::sim::geometry::{direction_of_yaw, wrap_angle, yaw_of_direction};
use touvigation::sim::route::polyline_clearance_m;
use touvigation::sim::{Room, SimOptions, Simulator};
use touvigation::guide::{facing, WalkGuide};
use touvigation::input::{Input, TrackingState};
use touvigation::{Config, Emitted, Engine, Output};

const SPEED_M_S: f32 = 0.5;
const TURN_RATE_RAD_S: f32 = 45.0 * std::f32::consts::PI / 180.0;
/// The walker turns on the spot when the way to go is more than this off its heading.
const TURN_ON_SPOT_RAD: f32 = 0.35;
/// A waypoint this close is reached.
const REACHED_M: f32 = 0.3;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mistake {
    None,
    /// At the n-th corner (1-based), turn the other way by 90 degrees and walk this far.
    WrongTurn { corner: usize, walk_m: f32 },
    /// At the n-th corner, carry straight on this far.
    Overshoot { corner: usize, extra_m: f32 },
    /// After the n-th corner, veer off by this many degrees (to the left) and walk this far.
    Drift { corner: usize, veer_deg: f32, walk_m: f32 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Follow,
    WrongTurning { to_yaw: f32, walk_m: f32 },
    Walking { left_m: f32 },
    Stopped,
}

#[derive(Default)]
struct Shared {
    route: Option<Vec<[f32; 2]>>,
    /// Where the engine believes the body is (its frame drifts from the room's with VIO
    /// drift): a person follows directions relative to themselves, so the walker reads the
    /// route relative to this.
    engine_body_m: Option<Vec2>,
    arrived: bool,
    /// Session time of the first pose that shows the mistake, and of its first motion.
    mistake_starts_s: Option<f64>,
    mistake_shown_s: Option<f64>,
}

struct Follower {
    shared: Rc<RefCell<Shared>>,
    /// The room, to keep the mistake physically possible (the walker has no collisions).
    room: Room,
    mistake: Mistake,
    mode: Mode,
    pos: Vec2,
    yaw: f32,
    last_t: Option<f64>,
    gait: f32,
    step_m: f32,
    corners: usize,
    heading_to: Option<Vec2>,
    walking_to: Option<Vec2>,
    mistake_from: Option<(Vec2, f32, Vec2)>,
}

impl Follower {
    fn body(&self, activity: Activity, amplitude: f32) -> BodyState {
        let mut b = BodyState::standing(self.pos, self.yaw);
        b.gait_progress = self.gait;
        b.steps = self.gait.floor() as u64;
        b.gait_amplitude = amplitude;
        b.activity = activity;
        b.turning_steps = activity == Activity::Turning;
        b
    }

    fn turn_toward(&mut self, yaw: f32, dt: f32) -> bool {
        let err = wrap_angle(yaw - self.yaw);
        let step = err.clamp(-TURN_RATE_RAD_S * dt, TURN_RATE_RAD_S * dt);
        self.yaw = wrap_angle(self.yaw + step);
        self.gait += step.abs() / (45f32).to_radians();
        (err - step).abs() < 1e-3
    }

    fn walk(&mut self, dt: f32) -> f32 {
        let d = SPEED_M_S * dt;
        self.pos += direction_of_yaw(self.yaw) * d;
        self.gait += d / self.step_m;
        d
    }
}

impl Walker for Follower {
    fn body_at(&mut self, t_s: f64) -> BodyState {
        let dt = self.last_t.map_or(0.0, |l| (t_s - l) as f32).max(0.0);
        self.last_t = Some(t_s);
        let shared = self.shared.clone();
        let mut sh = shared.borrow_mut();
        if sh.arrived {
            self.mode = Mode::Stopped;
        }
        // Note when the mistake becomes visible: 15 degrees turned the wrong way, or the body
        // past the corner.
        if let (Some((corner, yaw0, dir_in)), None) = (self.mistake_from, sh.mistake_shown_s) {
            let shown = match self.mistake {
                Mistake::WrongTurn { .. } => wrap_angle(self.yaw - yaw0).abs() > 15f32.to_radians(),
                Mistake::Overshoot { .. } => (self.pos - corner).dot(dir_in) > 0.0,
                // Off the line it was walking by more than the engine's 0.6 m route tolerance.
                Mistake::Drift { .. } => {
                    let off = self.pos - corner;
                    (off - dir_in * off.dot(dir_in)).length() > 0.6
                }
                Mistake::None => false,
            };
            if shown {
                sh.mistake_shown_s = Some(t_s);
            }
        }
        match self.mode {
            Mode::Stopped => self.body(Activity::Standing, 0.0),
            Mode::WrongTurning { to_yaw, walk_m } => {
                if self.turn_toward(to_yaw, dt) {
                    self.mode = Mode::Walking { left_m: walk_m };
                }
                self.body(Activity::Turning, 0.0)
            }
            Mode::Walking { left_m } => {
                let d = self.walk(dt);
                self.mode = if left_m - d <= 0.0 { Mode::Follow } else { Mode::Walking { left_m: left_m - d } };
                self.body(Activity::Walking, 1.0)
            }
            Mode::Follow => {
                let (Some(route), Some(engine_body)) = (sh.route.clone(), sh.engine_body_m) else {
                    return self.body(Activity::Standing, 0.0);
                };
                let pts: Vec<Vec2> = route.iter().map(|p| self.pos + (Vec2::from_array(*p) - engine_body)).collect();
                let Some(&goal) = pts.iter().skip(1).find(|p| p.distance(self.pos) > REACHED_M).or(pts.last()) else {
                    return self.body(Activity::Standing, 0.0);
                };
                let dir = (goal - self.pos).normalize_or_zero();
                // A corner: the waypoint we walked to is reached and the way on turns by more
                // than 30 degrees.
                if let (Some(prev), Some(reached)) = (self.heading_to, self.walking_to) {
                    let turn = wrap_angle(yaw_of_direction(dir) - yaw_of_direction(prev));
                    if reached.distance(self.pos) <= REACHED_M && reached.distance(goal) > 0.05 && turn.abs() > 30f32.to_radians() {
                        self.corners += 1;
                        match self.mistake {
                            Mistake::WrongTurn { corner, walk_m } if corner == self.corners => {
                                // The other way: mirror the correct turn, and walk only as far as
                                // the room allows (a person stops short of a wall).
                                let to_yaw = wrap_angle(self.yaw - turn.signum() * 90f32.to_radians());
                                let dir_wrong = direction_of_yaw(to_yaw);
                                let mut walk_m = walk_m;
                                while walk_m > 0.3 && polyline_clearance_m(&self.room, &[self.pos, self.pos + dir_wrong * walk_m]) < 0.3 {
                                    walk_m -= 0.1;
                                }
                                self.mistake_from = Some((self.pos, self.yaw, prev));
                                sh.mistake_starts_s = Some(t_s);
                                self.mode = Mode::WrongTurning { to_yaw, walk_m };
                                self.heading_to = None;
                                self.walking_to = None;
                                return self.body(Activity::Turning, 0.0);
                            }
                            Mistake::Drift { corner, veer_deg, walk_m } if corner == self.corners => {
                                // Take the correct turn, but veer off it.
                                let to_yaw = wrap_angle(yaw_of_direction(dir) + veer_deg.to_radians());
                                self.mistake_from = Some((self.pos, self.yaw, dir));
                                sh.mistake_starts_s = Some(t_s);
                                self.mode = Mode::WrongTurning { to_yaw, walk_m };
                                self.heading_to = None;
                                self.walking_to = None;
                                return self.body(Activity::Turning, 0.0);
                            }
                            Mistake::Overshoot { corner, extra_m } if corner == self.corners => {
                                self.mistake_from = Some((reached, self.yaw, prev));
                                sh.mistake_starts_s = Some(t_s);
                                self.mode = Mode::Walking { left_m: extra_m + reached.distance(self.pos) };
                                self.heading_to = None;
                                self.walking_to = None;
                                return self.body(Activity::Walking, 1.0);
                            }
                            _ => {}
                        }
                    }
                }
                self.walking_to = Some(goal);
                self.heading_to = Some(dir);
                let want = yaw_of_direction(dir);
                if wrap_angle(want - self.yaw).abs() > TURN_ON_SPOT_RAD {
                    self.turn_toward(want, dt);
                    return self.body(Activity::Turning, 0.0);
                }
                self.turn_toward(want, dt);
                if goal.distance(self.pos) > 0.05 {
                    self.walk(dt.min(goal.distance(self.pos) / SPEED_M_S));
                }
                self.body(Activity::Walking, 1.0)
            }
        }
    }

    fn end_s(&self) -> Option<f64> {
        None
    }
}

struct Outcome {
    out: Vec<Emitted>,
    shared: Rc<RefCell<Shared>>,
}

fn walk(room_name: &str, target_number: usize, mistake: Mistake) -> Outcome {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/rooms/{room_name}.json"));
    let room = Room::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    let opts = SimOptions { depth_hz: 2.0, detector_hz: 5.0, max_duration_s: 150.0, ..SimOptions::with_seed(3) };
    let target = room.target(target_number).unwrap();
    let body = BodyModel::new(opts.user_height_m, &opts.camera, &mut Rng::fork(opts.seed, "body"));
    let shared = Rc::new(RefCell::new(Shared::default()));
    let follower = Follower {
        shared: shared.clone(),
        room: room.clone(),
        mistake,
        mode: Mode::Follow,
        pos: room.start.position_m,
        yaw: room.start.yaw_rad,
        last_t: None,
        gait: 0.0,
        step_m: opts.walk.step_length_ratio * opts.user_height_m,
        corners: 0,
        heading_to: None,
        walking_to: None,
        mistake_from: None,
    };
    let sim = Simulator::new(&room, target, &opts, Box::new(follower), body);
    let mut engine = Engine::new(Config { user_height_m: opts.user_height_m, seed: opts.seed, ..Config::default() });
    let mut out = Vec::new();
    for (t, input) in sim {
        while let Some(due) = engine.next_timeout().filter(|d| *d <= t) {
            engine.handle_timeout(due);
        }
        let body_estimate = match &input {
            Input::Frame(f) if f.tracking == TrackingState::Normal => facing(f.world_from_camera.rotation())
                .map(|fc| WalkGuide::body_m(Vec2::new(f.world_from_camera.position_m[0], f.world_from_camera.position_m[2]), fc)),
            _ => None,
        };
        let _ = engine.handle_input(t, input);
        let mut sh = shared.borrow_mut();
        if body_estimate.is_some() {
            sh.engine_body_m = body_estimate;
        }
        while let Some(e) = engine.poll_output() {
            if matches!(e.output, Output::StageChanged { to: Stage::Reaching, .. }) {
                sh.arrived = true;
            }
            out.push(e);
        }
        sh.route = engine.walk().snapshot().route.map(|r| r.waypoints_m);
        if sh.arrived && out.last().is_some_and(|e| t > e.t_s + 2.0) {
            break;
        }
    }
    Outcome { out, shared }
}

/// Corrections, and safety stops (walking off the route into furniture is answered with "Stop.
/// Chair right in front of you", which then holds the correction behind it).
fn corrections(out: &[Emitted]) -> Vec<&Emitted> {
    out.iter()
        .filter(|e| match &e.output {
            Output::Utterance(u) if u.priority == Priority::Warning => {
                ["Wrong way", "You passed the turn", "Off the path"].iter().any(|p| u.text.starts_with(p))
            }
            Output::Utterance(u) if u.priority == Priority::Urgent => u.text.starts_with("Stop.") && !u.text.contains("within reach"),
            _ => false,
        })
        .collect()
}

fn arrived(out: &[Emitted]) -> bool {
    out.iter().any(|e| matches!(&e.output, Output::Utterance(u) if u.text.contains("within reach")))
}

#[test]
fn a_walker_who_follows_the_guidance_is_never_corrected_and_arrives() {
    for (room, target) in [("L1", 3), ("L2", 1)] {
        let o = walk(room, target, Mistake::None);
        let said: Vec<String> = o.out.iter().map(touvigation::transcript::line).collect();
        assert!(arrived(&o.out), "{room}-{target}: no arrival; said {said:#?}");
        assert!(corrections(&o.out).is_empty(), "{room}-{target}: corrected a walker who followed: {:#?}", corrections(&o.out));
    }
}

#[test]
fn a_wrong_turn_an_overshoot_and_leaving_the_route_are_corrected_within_100_ms_of_the_pose_that_shows_them() {
    let cases = [
        ("L1", 3, Mistake::WrongTurn { corner: 1, walk_m: 1.2 }),
        ("L1", 3, Mistake::Overshoot { corner: 2, extra_m: 0.8 }),
        ("L2", 1, Mistake::WrongTurn { corner: 1, walk_m: 1.2 }),
        ("L2", 1, Mistake::Overshoot { corner: 1, extra_m: 0.8 }),
        // At corner 1 of L1-3 the engine's route moves a second after the corner (what the
        // turn shows), and the new way is said: drifting to the left there follows the new way
        // to within 22 degrees, no mistake. The same drift after the next corner is one.
        ("L1", 3, Mistake::Drift { corner: 2, veer_deg: 35.0, walk_m: 2.0 }),
        ("L1", 3, Mistake::Drift { corner: 1, veer_deg: -35.0, walk_m: 2.0 }),
        ("L2", 1, Mistake::Drift { corner: 1, veer_deg: 35.0, walk_m: 2.0 }),
    ];
    for (room, target, mistake) in cases {
        let o = walk(room, target, mistake);
        let sh = o.shared.borrow();
        let (Some(starts), Some(shown)) = (sh.mistake_starts_s, sh.mistake_shown_s) else {
            panic!("{room}-{target} {mistake:?}: the walker never made the mistake ({:?})", (sh.mistake_starts_s, sh.mistake_shown_s));
        };
        let first = corrections(&o.out).into_iter().find(|e| e.t_s >= starts).map(|e| e.t_s);
        let latency = first.map(|t| t - shown);
        if latency.is_none_or(|l| l > 0.1) {
            for e in o.out.iter().filter(|e| e.t_s > starts - 1.0 && e.t_s < shown + 4.0) {
                println!("  {}", touvigation::transcript::line(e));
            }
        }
        println!("{room}-{target} {mistake:?}: shown at {shown:.3} s, corrected {:+.3} s after", latency.unwrap_or(f64::NAN));
        assert!(
            latency.is_some_and(|l| l <= 0.1 + 1e-9),
            "{room}-{target} {mistake:?}: mistake from {starts:.3} s, shown {shown:.3} s, first correction {first:?}"
        );
        assert!(arrived(&o.out), "{room}-{target} {mistake:?}: no arrival after the correction");
    }
}
