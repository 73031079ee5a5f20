//! The participant's body in the room, shared by every condition: walking with veering, turning,
//! the long cane and collisions with furniture, posture and the right hand. Policies (what to do)
//! live in the walkers; physics (what happens) lives here, so the conditions differ only in the
//! information the person has.

use glam::{Vec2, Vec3};

use super::super::body::{Activity, ArmState, BodyModel, BodyState};
use super::super::geometry::{direction_of_yaw, wrap_angle};
use super::super::room::Room;
use super::super::route::ClearanceGrid;
use super::person::Person;
use crate::rng::Rng;

/// The cane reaches about this far ahead of the body.
pub const CANE_M: f32 = 0.9;
/// Clearance (from the body axis to furniture) at which the body touches it.
pub const CONTACT_M: f32 = 0.12;
/// A person whose cane found an obstacle walks up to it carefully and stops this far from it.
const CANE_STOP_M: f32 = 0.18;
/// After a collision the person backs off this far.
const BACK_OFF_M: f32 = 0.2;
/// Turning on the spot when told to turn.
pub const TURN_RATE_RAD_S: f32 = 60.0 * std::f32::consts::PI / 180.0;
/// The hand moves at this speed toward a goal (a guided arm movement).
const HAND_SPEED_M_S: f32 = 0.3;
/// A person leans this far to reach before shuffling closer, this far at most, and this fast.
const COMFORT_LEAN_RAD: f32 = 0.2;
const MAX_LEAN_RAD: f32 = 0.7;
/// The most a person shuffles forward toward one hand goal while reaching, and never while the
/// goal is closer than this horizontally (that would step onto what they reach for).
const SHUFFLE_M: f32 = 0.25;
const SHUFFLE_MIN_AHEAD_M: f32 = 0.35;
/// A goal still out of reach below the shoulders after leaning is reached by bending the knees
/// further, at this rate, down to this fraction of stature (a deep squat).
const KNEEL_RATE_M_S: f32 = 0.3;
const DEEP_SQUAT_OF_STATURE: f32 = 0.38;
const LEAN_RATE_RAD_S: f32 = 1.0;
/// One pedometer step per this much turning on the spot.
const TURN_STEP_RAD: f32 = std::f32::consts::FRAC_PI_4;

/// What one walking tick did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stride {
    Moved,
    /// The cane found something ahead: the person stopped short of it.
    Blocked,
    /// The body hit furniture the cane missed; the person backed off.
    Collided,
}

pub struct Mover {
    pub pos_m: Vec2,
    pub yaw_rad: f32,
    gait: f32,
    amplitude: f32,
    pub crouch_m: f32,
    pub lean_rad: f32,
    /// The right palm's goal and where it is now (room frame); `None`: the arm hangs.
    pub palm_goal_m: Option<Vec3>,
    pub palm_m: Option<Vec3>,
    /// How far the person has shuffled toward the goal they shuffled for.
    shuffled: Option<(Vec3, f32)>,
    activity: Activity,
    grid: ClearanceGrid,
    room_size_m: Vec2,
    /// Whether the current obstacle encounter was noticed by the cane (drawn once per encounter).
    encounter: Option<bool>,
    pub collisions: u32,
    pub body: BodyModel,
}

impl Mover {
    pub fn new(room: &Room, body: BodyModel) -> Mover {
        Mover {
            pos_m: room.start.position_m,
            yaw_rad: room.start.yaw_rad,
            gait: 0.0,
            amplitude: 0.0,
            crouch_m: 0.0,
            lean_rad: 0.0,
            palm_goal_m: None,
            shuffled: None,
            palm_m: None,
            activity: Activity::Standing,
            grid: ClearanceGrid::build(room, 0.05, 2.0),
            room_size_m: room.size_m,
            encounter: None,
            collisions: 0,
            body,
        }
    }

    pub fn clearance_m(&self, p: Vec2) -> f32 {
        self.grid.clearance_at(p)
    }

    fn wall_distance_m(&self, p: Vec2) -> f32 {
        p.x.min(p.y).min(self.room_size_m.x - p.x).min(self.room_size_m.y - p.y)
    }

    /// Stand still this tick.
    pub fn stand(&mut self) {
        self.amplitude = 0.0;
        self.activity = if self.palm_goal_m.is_some() { Activity::Reaching } else { Activity::Standing };
    }

    /// Turn toward `yaw` at `rate`; true once facing it.
    pub fn turn_toward(&mut self, yaw: f32, rate_rad_s: f32, dt_s: f32, scanning: bool) -> bool {
        let err = wrap_angle(yaw - self.yaw_rad);
        let step = err.clamp(-rate_rad_s * dt_s, rate_rad_s * dt_s);
        self.yaw_rad = wrap_angle(self.yaw_rad + step);
        self.gait += step.abs() / TURN_STEP_RAD;
        self.amplitude = 0.3;
        self.activity = if scanning { Activity::Scanning } else { Activity::Turning };
        (err - step).abs() < 1e-3
    }

    /// Turn on by what is left of a turn asked for, `left_rad` (signed, positive to the left),
    /// at `rate_rad_s` for `dt_s`, the way it was asked even past 180 degrees: what is left.
    pub fn turn_by(&mut self, left_rad: f32, rate_rad_s: f32, dt_s: f32) -> f32 {
        let step = left_rad.clamp(-rate_rad_s * dt_s, rate_rad_s * dt_s);
        self.turn_toward(self.yaw_rad + step, rate_rad_s, dt_s, false);
        left_rad - step
    }

    /// Walk along `heading_rad` for `dt_s` at `speed`, with the cane ahead. Returns what
    /// happened and the distance moved.
    pub fn walk(&mut self, heading_rad: f32, speed_m_s: f32, step_m: f32, dt_s: f32, person: &Person, rng: &mut Rng) -> (Stride, f32) {
        self.yaw_rad = heading_rad;
        let dir = direction_of_yaw(heading_rad);
        let ahead = (1..=6).map(|i| self.grid.clearance_at(self.pos_m + dir * (CANE_M * i as f32 / 6.0))).fold(f32::INFINITY, f32::min);
        if ahead >= CANE_STOP_M + 0.05 {
            self.encounter = None;
        } else if self.encounter.is_none() {
            // Walls are trailed on purpose and always found; furniture is found by the cane
            // with this person's detection rate.
            let wall = (1..=6).any(|i| {
                let p = self.pos_m + dir * (CANE_M * i as f32 / 6.0);
                self.wall_distance_m(p) <= self.grid.clearance_at(p) + 1e-3
            });
            self.encounter = Some(wall || rng.chance(person.cane_detection));
        }
        let d = speed_m_s * dt_s;
        let next = self.pos_m + dir * d;
        // Only a step toward the obstacle is stopped: along it (within 30 degrees) or away
        // from it is free. The clearance gradient is measured over a probe longer than a cell.
        // Walls: the cane always finds them, and nobody walks through one.
        if self.wall_distance_m(next) < CANE_STOP_M && self.wall_distance_m(next) < self.wall_distance_m(self.pos_m) {
            self.stand();
            return (Stride::Blocked, 0.0);
        }
        let (here, there) = (self.grid.clearance_at(self.pos_m), self.grid.clearance_at(next));
        let probe = self.grid.clearance_at(self.pos_m + dir * 0.15);
        let closing = there < here && here - probe > 0.5 * 0.15;
        if self.encounter == Some(true) && there < CANE_STOP_M && closing {
            self.stand();
            return (Stride::Blocked, 0.0);
        }
        if there < CONTACT_M && closing {
            // Walked into it: only furniture counts (trailing a wall is deliberate).
            if self.wall_distance_m(next) > self.grid.clearance_at(next) + 1e-3 {
                self.collisions += 1;
            }
            let back = self.pos_m - dir * BACK_OFF_M;
            if self.grid.clearance_at(back) >= self.grid.clearance_at(self.pos_m) {
                self.pos_m = back;
            }
            self.encounter = Some(true);
            self.stand();
            return (Stride::Collided, 0.0);
        }
        self.pos_m = next;
        self.gait += d / step_m.max(0.1);
        self.amplitude = 1.0;
        self.activity = Activity::Walking;
        (Stride::Moved, d)
    }

    /// Move the palm toward its goal (a hand reaches no further than the arm allows).
    pub fn move_hand(&mut self, dt_s: f32, speed_m_s: Option<f32>) -> bool {
        let Some(goal) = self.palm_goal_m else {
            self.palm_m = None;
            return true;
        };
        // Beyond the arm's reach a person leans a little, then shuffles a small step forward if
        // the floor ahead is free, and leans further only when it is not.
        let reach = 0.95 * (self.body.upper_arm_m() + self.body.forearm_m() + self.body.palm_offset_m());
        let lean_for = |m: &Mover, max: f32| {
            let mut lean = 0.0f32;
            while lean < max && m.body.right_shoulder(&m.state_with_lean(lean)).distance(goal) > reach {
                lean += 0.05;
            }
            lean
        };
        // A hand sent down toward the floor goes down first, squatting and then leaning all the
        // way: stepping forward brings the shoulder no nearer a point below it, and puts the feet
        // where the hand is going.
        let deepest_m = DEEP_SQUAT_OF_STATURE * self.body.height_m;
        let low = goal.y < self.body.right_shoulder(&self.state_with_lean(COMFORT_LEAN_RAD)).y - 0.7 * reach;
        let mut lean = lean_for(self, if low { MAX_LEAN_RAD } else { COMFORT_LEAN_RAD });
        let short_m = self.body.right_shoulder(&self.state_with_lean(lean)).distance(goal) - reach;
        if short_m > 0.01 && low && self.crouch_m < deepest_m {
            self.crouch_m = (self.crouch_m + KNEEL_RATE_M_S * dt_s).min(deepest_m);
        } else if short_m > 0.01 {
            let (_, forward) = self.axes();
            let ahead = Vec2::new(forward.x, forward.z);
            let done_m = self.shuffled.filter(|(g, _)| g.distance(goal) < 0.01).map_or(0.0, |(_, d)| d);
            let goal_ahead_m = (Vec2::new(goal.x, goal.z) - self.pos_m).dot(ahead);
            let step = (short_m + 0.02).min(SHUFFLE_M - done_m);
            let to = self.pos_m + ahead * step;
            if step > 0.005 && goal_ahead_m > SHUFFLE_MIN_AHEAD_M && self.grid.clearance_at(to) >= CONTACT_M + 0.04 {
                self.pos_m = to;
                self.gait += step / 0.3;
                self.shuffled = Some((goal, done_m + step));
            } else {
                lean = lean_for(self, MAX_LEAN_RAD);
                let low = goal.y < self.body.right_shoulder(&self.state_with_lean(lean)).y - 0.7 * reach;
                if low && self.body.right_shoulder(&self.state_with_lean(lean)).distance(goal) > reach {
                    self.crouch_m = (self.crouch_m + KNEEL_RATE_M_S * dt_s).min(deepest_m);
                }
            }
        }
        // Lean eases toward what the goal needs (and back up when it needs less).
        let want = lean.min(MAX_LEAN_RAD);
        self.lean_rad += (want - self.lean_rad).clamp(-LEAN_RATE_RAD_S * dt_s, LEAN_RATE_RAD_S * dt_s);
        let state = self.state_without_arm();
        let shoulder = self.body.right_shoulder(&state);
        let goal = shoulder + (goal - shoulder).clamp_length_max(reach);
        let from = self.palm_m.unwrap_or_else(|| self.body.hand_rest(&state));
        let step = speed_m_s.unwrap_or(HAND_SPEED_M_S) * dt_s;
        let to = from + (goal - from).clamp_length_max(step);
        self.palm_m = Some(to);
        self.activity = Activity::Reaching;
        to.distance(goal) < 0.005
    }

    /// Put the arm down.
    pub fn lower_hand(&mut self) {
        self.palm_goal_m = None;
        self.shuffled = None;
        self.palm_m = None;
        self.crouch_m = 0.0;
        self.lean_rad = 0.0;
    }

    fn state_with_lean(&self, lean_rad: f32) -> BodyState {
        let mut s = self.state_without_arm();
        s.lean_rad = lean_rad;
        s
    }

    fn state_without_arm(&self) -> BodyState {
        let mut s = BodyState::standing(self.pos_m, self.yaw_rad);
        s.gait_progress = self.gait;
        s.steps = self.gait.max(0.0).floor() as u64;
        s.gait_amplitude = self.amplitude;
        s.turning_steps = matches!(self.activity, Activity::Turning | Activity::Scanning);
        s.activity = self.activity;
        s.crouch_m = self.crouch_m;
        s.lean_rad = self.lean_rad;
        s
    }

    /// The body as the sensors see it.
    pub fn state(&self) -> BodyState {
        let mut s = self.state_without_arm();
        if let Some(palm) = self.palm_m {
            let shoulder = self.body.right_shoulder(&s);
            let dir = {
                let d = palm - shoulder;
                Vec3::new(d.x, d.y * 0.3, d.z).normalize_or(Vec3::NEG_Z)
            };
            let wrist = palm - dir * self.body.palm_offset_m();
            let elbow = self.body.elbow_for(shoulder, wrist, s.yaw_rad);
            let thumb = (Vec3::Y - dir * dir.y).normalize_or(Vec3::Y);
            s.arm = Some(ArmState { elbow_m: elbow, wrist_m: wrist, palm_center_m: palm, palm_forward: dir, thumb_side: thumb });
        }
        s
    }

    /// The body frame's axes (right, forward) on the floor.
    pub fn axes(&self) -> (Vec3, Vec3) {
        let f = direction_of_yaw(self.yaw_rad);
        (Vec3::new(-f.y, 0.0, f.x), Vec3::new(f.x, 0.0, f.y))
    }

    /// A hand position in front of the chest, in the camera's view: where a person holds the
    /// hand when asked to show it.
    pub fn ready_palm(&self) -> Vec3 {
        let (right, forward) = self.axes();
        let chest = Vec3::new(self.pos_m.x, self.body.chest_height_m - self.crouch_m - 0.15, self.pos_m.y);
        chest + forward * 0.45 + right * 0.06
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::options::SimOptions;

    #[test]
    fn a_hand_sent_to_the_floor_goes_down_before_the_feet_step_forward() {
        let room = Room::from_json(include_str!("../../../../fixtures/rooms/L1.json")).expect("L1 parses");
        let opts = SimOptions::default();
        let body = BodyModel::new(1.70, &opts.camera, &mut Rng::new(1));
        let mut m = Mover::new(&room, body);
        // The start is in open floor; the middle of a thermos on the floor 0.45 m ahead, a little to the right:
        // within reach of a squat and a lean, so no step is needed.
        let (right, forward) = m.axes();
        let start = m.pos_m;
        let goal = Vec3::new(start.x, 0.12, start.y) + forward * 0.45 + right * 0.05;
        m.palm_goal_m = Some(goal);
        let mut reached = false;
        for _ in 0..600 {
            reached = m.move_hand(1.0 / 60.0, None);
            if reached {
                break;
            }
        }
        assert!(m.crouch_m > 0.3, "squatted: {}", m.crouch_m);
        assert!(m.pos_m.distance(start) < 0.05, "did not step onto it: moved {}", m.pos_m.distance(start));
        assert!(reached && m.palm_m.is_some_and(|p| p.distance(goal) < 0.05), "the palm is there: {:?} for {goal}", m.palm_m);
    }
}
