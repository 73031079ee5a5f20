//! The Touvigation condition's participant: does what the engine's cues say (not its words),
//! each after the utterance has been spoken and a reaction time, with the person's own errors:
//! over-rotation and clock-reading spread on turns, veering and step-length error on walks, the
//! cane, and hand moves by the said palms / forearms of their own body with endpoint noise. When
//! the hand is left without a cue it sweeps the area systematically.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use glam::Vec3;

use super::super::body::{BodyState, Walker};
use super::super::geometry::wrap_angle;
use super::contact::{Touch, Touchables};
use super::mover::{Mover, Stride, TURN_RATE_RAD_S};
use super::person::Person;
use super::Ending;
use crate::output::{BodyMeasure, BodyUnit, Cue};
use crate::phrase::{HeightZone, Posture, Side};
use crate::rng::Rng;

/// A hand left this long without a new cue starts sweeping.
const SWEEP_AFTER_S: f64 = 2.5;
/// The sweep covers a square this far each way around where the hand was sent.
const SWEEP_HALF_M: f32 = 0.16;
/// Spacing of the sweep's rows (about a palm).
const SWEEP_ROW_M: f32 = 0.05;
/// A sweeping hand goes down to a furniture top at most this far below it (an arm held out
/// over a table at about chest height finds the table).
const SWEEP_LOWER_M: f32 = 0.4;
/// Told the hand is on it with nothing under the palm, the person feels around this long and
/// then says so.
const NOT_FELT_AFTER_S: f64 = 4.0;
/// Blocked this long on a walk, the person sidesteps.
const BLOCKED_SIDESTEP_S: f64 = 3.0;
/// "Keep left": this far at this angle to that side (about a quarter metre aside), then on.
const KEEP_SIDE_SHIFT_M: f32 = 0.6;
const KEEP_SIDE_VEER_RAD: f32 = 0.4;

/// Cues the harness has passed on, with the time each can be acted on (spoken, then reacted to).
#[derive(Debug, Default)]
pub struct Inbox {
    pub cues: VecDeque<(f64, Cue)>,
    /// Times a new direction starts being spoken: the person stops turning or walking to
    /// listen, so the clock hour they then act on is relative to where they faced when it was said.
    pub holds: VecDeque<f64>,
    /// Times a "walk straight ahead" starts being spoken: a person walking on keeps walking (it
    /// is a count update), but one who is turning or scanning stops to listen, as for any new
    /// direction.
    pub soft_holds: VecDeque<f64>,
    pub ending: Option<(f64, Ending)>,
    pub wrong_touches: u32,
    pub collisions: u32,
    pub lock_s: Option<f64>,
    pub reach_s: Option<f64>,
    /// What the person says to the engine, and when ("that's not it").
    pub says: VecDeque<(f64, String)>,
    /// With tracing on: what the walker did and why, for `study --trace`.
    pub log: Option<Vec<String>>,
}

impl Inbox {
    fn note(&mut self, t_s: f64, what: impl FnOnce() -> String) {
        if let Some(log) = self.log.as_mut() {
            log.push(format!("  {t_s:7.3}   walker: {}", what()));
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Task {
    Idle,
    Scan { turned_rad: f32 },
    /// `left_rad`: the turn still to make, signed (positive to the left). A person told to
    /// turn right turns right, past the asked angle if they over-rotate: turning to the
    /// final heading by the shorter way would turn an over-rotated 5 o'clock (150 degrees
    /// asked, 200 turned) to the left.
    Turn { left_rad: f32, then: Box<Task> },
    /// `resume`: the heading and distance walked after this one (a side shift, then on).
    Walk { heading_rad: f32, left_m: f32, blocked_since_s: Option<f64>, resume: Option<(f32, f32)> },
    Hand,
    Sweep { centre: Vec3, t0_s: f64 },
}

pub struct GuidedWalker {
    pub inbox: Rc<RefCell<Inbox>>,
    person: Person,
    mover: Mover,
    touch: Touchables,
    rng: Rng,
    task: Task,
    last_t_s: Option<f64>,
    hand_cue_s: f64,
    touched: Vec<usize>,
    /// Furniture parts: the sweeping hand finds their tops, and no hand goes through them.
    surfaces: Vec<crate::sim::geometry::Shape>,
}

/// A clock hour as a turn (yaw positive = left): 3 o'clock is 90 degrees to the right.
pub fn clock_to_rad(clock: u8) -> f32 {
    let h = (clock % 12) as f32;
    let a = -h * std::f32::consts::PI / 6.0;
    wrap_angle(a)
}

impl GuidedWalker {
    pub fn new(person: Person, mover: Mover, touch: Touchables, surfaces: Vec<crate::sim::geometry::Shape>, rng: Rng) -> GuidedWalker {
        GuidedWalker {
            inbox: Rc::new(RefCell::new(Inbox::default())),
            person,
            mover,
            touch,
            rng,
            task: Task::Idle,
            last_t_s: None,
            hand_cue_s: 0.0,
            touched: Vec::new(),
            surfaces,
        }
    }

    fn turn_task(&mut self, clock: u8, then: Task) -> Task {
        let asked = clock_to_rad(clock);
        if asked.abs() < 1e-3 {
            return then;
        }
        let turn = self.person.executed_turn(asked, &mut self.rng);
        Task::Turn { left_rad: turn, then: Box::new(then) }
    }

    /// A walk of `steps` of the person's own steps.
    fn walk_task(&mut self, steps: u32, heading_rad: f32) -> Task {
        let (heading_rad, left_m) = self.person.set_off(heading_rad, steps as f32 * self.person.step_m, &mut self.rng);
        Task::Walk { heading_rad, left_m, blocked_since_s: None, resume: None }
    }

    fn measure_m(&mut self, m: Option<BodyMeasure>) -> f32 {
        let Some(m) = m else { return 0.0 };
        let unit = match m.unit {
            BodyUnit::Palm => self.person.palm_m,
            BodyUnit::Forearm => self.person.forearm_m(),
        };
        m.count as f32 * unit
    }

    fn noisy(&mut self, v: Vec3) -> Vec3 {
        let n = self.person.swept.reach_noise_m as f64;
        v + Vec3::new((n * self.rng.normal()) as f32, (n * self.rng.normal()) as f32, (n * self.rng.normal()) as f32)
    }

    fn act_on(&mut self, t_s: f64, cue: Cue) {
        let (p, yaw) = (self.mover.pos_m, self.mover.yaw_rad);
        self.inbox.borrow_mut().note(t_s, || format!("{cue:?} at ({:.2}, {:.2}) facing {:.0} deg", p.x, p.y, yaw.to_degrees()));
        match cue {
            Cue::Scan { .. } => {
                // "Or take a few steps" is left to the engine, which says where (an explicit
                // walk cue after a full turn); the person keeps turning.
                if !matches!(self.task, Task::Scan { .. }) {
                    self.task = Task::Scan { turned_rad: 0.0 };
                }
            }
            Cue::Found { clock, .. } | Cue::Turn { clock } => {
                self.task = self.turn_task(clock, Task::Idle);
            }
            Cue::Walk { clock, steps } => {
                // An update of the count while walking straight on keeps the walk going.
                if let (12, Task::Walk { heading_rad, .. }) = (clock, &self.task) {
                    let heading = *heading_rad;
                    let left_m = super::person::walked_distance(steps as f32 * self.person.step_m, &mut self.rng);
                    self.task = Task::Walk { heading_rad: heading, left_m, blocked_since_s: None, resume: None };
                    return;
                }
                let asked = clock_to_rad(clock);
                let turn = if asked.abs() < 1e-3 { 0.0 } else { self.person.executed_turn(asked, &mut self.rng) };
                let walk = self.walk_task(steps, wrap_angle(self.mover.yaw_rad + turn));
                self.task = if asked.abs() < 1e-3 { walk } else { Task::Turn { left_rad: turn, then: Box::new(walk) } };
            }
            Cue::Stop => self.task = Task::Idle,
            Cue::Keep { side } => {
                // A shift to that side for a stride or so, then on the way they were going
                // (not the rest of the walk at an angle: that walked them off the route).
                if let Task::Walk { heading_rad, left_m, .. } = self.task.clone() {
                    let veer = if side == Side::Left { KEEP_SIDE_VEER_RAD } else { -KEEP_SIDE_VEER_RAD };
                    let rest_m = left_m - KEEP_SIDE_SHIFT_M;
                    let resume = (rest_m > 0.0).then_some((heading_rad, rest_m));
                    self.task = Task::Walk { heading_rad: heading_rad + veer, left_m: KEEP_SIDE_SHIFT_M, blocked_since_s: None, resume };
                }
            }
            Cue::Arrived { clock } => {
                self.task = self.turn_task(clock, Task::Hand);
                self.mover.palm_goal_m = Some(self.mover.ready_palm());
                self.hand_cue_s = t_s;
            }
            Cue::ReachTurn { side } => {
                let turn = if side == Side::Left { 0.35 } else { -0.35 };
                self.task = Task::Turn { left_rad: turn, then: Box::new(Task::Hand) };
                self.hand_cue_s = t_s;
            }
            Cue::Posture { zone, posture } => {
                let h = self.person.height_m;
                match posture {
                    Some(Posture::Squat) => self.mover.crouch_m = 0.28 * h,
                    Some(Posture::BendOver) => self.mover.lean_rad = 0.5,
                    _ => {}
                }
                if let Some(z) = zone {
                    let y = zone_height(z) * h;
                    let mut p = self.mover.ready_palm();
                    p.y = y;
                    let goal = self.noisy(p);
                    self.mover.palm_goal_m = Some(super::baselines::palm_out_of_furniture(&self.surfaces, goal));
                }
                self.task = Task::Hand;
                self.hand_cue_s = t_s;
            }
            Cue::Hand { right, up, forward } => {
                let (r_axis, f_axis) = self.mover.axes();
                let (r, u, f) = (self.measure_m(right), self.measure_m(up), self.measure_m(forward));
                let from = self.mover.palm_m.unwrap_or_else(|| self.mover.ready_palm());
                let goal = from + r_axis * r + Vec3::Y * u + f_axis * f;
                let goal = self.noisy(goal);
                self.mover.palm_goal_m = Some(super::baselines::palm_goal_above_furniture(&self.surfaces, from, goal));
                self.task = Task::Hand;
                self.hand_cue_s = t_s;
            }
            Cue::ShowHand => {
                self.mover.palm_goal_m = Some(self.mover.ready_palm());
                self.task = Task::Hand;
                self.hand_cue_s = t_s;
            }
            Cue::Retry => {
                self.mover.lower_hand();
                self.task = Task::Idle;
            }
            Cue::FeelAround => {
                let centre = self.mover.palm_m.unwrap_or_else(|| self.mover.ready_palm());
                self.task = Task::Sweep { centre, t0_s: t_s };
            }
            Cue::Reached => {
                // The person closes the hand: whatever is under it is taken for the target.
                let palm = self.mover.palm_m.unwrap_or_else(|| self.mover.ready_palm());
                let near = self.touch.near(palm, 0.10, 0.15);
                let mut inbox = self.inbox.borrow_mut();
                match near.first() {
                    Some(Touch::Target) => inbox.ending = Some((t_s, Ending::Success)),
                    // A look-alike is taken for the thermos as often as in the baselines;
                    // otherwise the person feels it is not, and says so.
                    Some(Touch::Other { label, .. })
                        if label == super::super::distractors::DISTRACTOR_LABEL && self.rng.chance(super::baselines::TACTILE_CONFUSION) =>
                    {
                        inbox.ending = Some((t_s, Ending::WrongTarget))
                    }
                    Some(Touch::Other { .. }) => {
                        let reaction = self.person.swept.reaction_s as f64;
                        inbox.says.push_back((t_s + reaction, "that's not it".to_string()));
                        drop(inbox);
                        self.mover.lower_hand();
                        self.task = Task::Idle;
                    }
                    None => {
                        inbox.says.push_back((t_s + NOT_FELT_AFTER_S, "I can't feel it".to_string()));
                        drop(inbox);
                        self.task = Task::Sweep { centre: palm, t0_s: t_s };
                    }
                }
            }
        }
    }

    fn open_heading(&self) -> f32 {
        super::baselines::open_heading(&self.mover)
    }

    fn step(&mut self, t_s: f64, dt: f32) {
        match self.task.clone() {
            Task::Idle => self.mover.stand(),
            Task::Scan { turned_rad } => {
                let rate = self.person.swept.scan_rate_deg_s.to_radians();
                self.mover.turn_toward(self.mover.yaw_rad + 1.0, rate, dt, true);
                self.task = Task::Scan { turned_rad: turned_rad + rate * dt };
            }
            Task::Turn { left_rad, then } => {
                let left_rad = self.mover.turn_by(left_rad, TURN_RATE_RAD_S, dt);
                self.task = if left_rad.abs() < 1e-4 { *then } else { Task::Turn { left_rad, then } };
            }
            Task::Walk { heading_rad, left_m, blocked_since_s, resume } => {
                let speed = self.person.speed_m_s;
                let before = self.mover.pos_m;
                let (stride, moved) = self.mover.walk(heading_rad, speed, self.person.step_m, dt, &self.person, &mut self.rng);
                let heading = self.person.veer(heading_rad, moved, &mut self.rng);
                let left = left_m - before.distance(self.mover.pos_m);
                self.task = match stride {
                    Stride::Moved if left <= 0.0 => match resume {
                        Some((heading_rad, left_m)) => Task::Walk { heading_rad, left_m, blocked_since_s: None, resume: None },
                        None => Task::Idle,
                    },
                    Stride::Moved => Task::Walk { heading_rad: heading, left_m: left, blocked_since_s: None, resume },
                    Stride::Blocked | Stride::Collided => {
                        if blocked_since_s.is_none() {
                            let (p, c) = (self.mover.pos_m, self.mover.clearance_m(self.mover.pos_m));
                            self.inbox.borrow_mut().note(t_s, || {
                                format!("{stride:?} at ({:.2}, {:.2}), clearance {c:.2} m, heading {:.0} deg", p.x, p.y, heading_rad.to_degrees())
                            });
                        }
                        let since = blocked_since_s.unwrap_or(t_s);
                        if t_s - since > BLOCKED_SIDESTEP_S {
                            // Feel along the obstacle: half a metre to the clearer side.
                            let side = self.open_heading();
                            let walk = Task::Walk { heading_rad: side, left_m: 0.5, blocked_since_s: Some(t_s), resume: None };
                            Task::Turn { left_rad: wrap_angle(side - self.mover.yaw_rad), then: Box::new(walk) }
                        } else {
                            Task::Walk { heading_rad: heading, left_m: left, blocked_since_s: Some(since), resume }
                        }
                    }
                };
            }
            Task::Hand => {
                let arrived = self.mover.move_hand(dt, None);
                if arrived && t_s - self.hand_cue_s > SWEEP_AFTER_S {
                    let centre = self.mover.palm_m.unwrap_or_else(|| self.mover.ready_palm());
                    self.task = Task::Sweep { centre, t0_s: t_s };
                }
            }
            Task::Sweep { centre, t0_s } => {
                let (right, forward) = self.mover.axes();
                let speed = self.person.swept.sweep_speed_m_s;
                match sweep_offset(SWEEP_HALF_M, SWEEP_ROW_M, (t_s - t0_s) as f32 * speed) {
                    Some((r, f)) => {
                        let goal = centre + right * r + forward * f;
                        let from = self.mover.palm_m.unwrap_or(goal);
                        self.mover.palm_goal_m = Some(super::baselines::palm_sweep_goal(&self.surfaces, from, goal, SWEEP_LOWER_M));
                        self.mover.move_hand(dt, Some(speed * 2.0));
                    }
                    None => self.task = Task::Hand,
                }
            }
        }
    }

    fn check_touch(&mut self, t_s: f64) {
        let Some(palm) = self.mover.palm_m else {
            return;
        };
        match self.touch.touched(palm) {
            Some(Touch::Target) => {
                let mut inbox = self.inbox.borrow_mut();
                if inbox.ending.is_none() {
                    inbox.ending = Some((t_s, Ending::Success));
                }
            }
            Some(Touch::Other { index, label }) if !self.touched.contains(&index) => {
                self.touched.push(index);
                let sweeping = matches!(self.task, Task::Sweep { .. });
                let mut inbox = self.inbox.borrow_mut();
                inbox.wrong_touches += 1;
                inbox.note(t_s, || format!("touched the {label} ({}), palm at ({:.2}, {:.2}, {:.2})", if sweeping { "sweeping" } else { "moving the hand" }, palm.x, palm.y, palm.z));
            }
            _ => {}
        }
    }
}

/// Height zones as fractions of stature, the middle of each band the engine names.
fn zone_height(z: HeightZone) -> f32 {
    match z {
        HeightZone::Ankle => 0.08,
        HeightZone::Knee => 0.28,
        HeightZone::Waist => 0.51,
        HeightZone::Chest => 0.70,
        HeightZone::Shoulder => 0.85,
        HeightZone::AboveHead => 1.02,
    }
}

/// The sweep path after `s_m` of travel: rows `row_m` apart across a square `half_m` each way
/// around the start, nearest row first; `None` when done.
pub fn sweep_offset(half_m: f32, row_m: f32, s_m: f32) -> Option<(f32, f32)> {
    let width = 2.0 * half_m;
    let rows = (width / row_m).round() as usize + 1;
    let per_row = width + row_m;
    let row = (s_m / per_row) as usize;
    if row >= rows {
        return None;
    }
    let along = s_m - row as f32 * per_row;
    // Rows alternate around the centre: 0, +1, -1, +2, -2 ...
    let k = row.div_ceil(2) as f32 * if !row.is_multiple_of(2) { 1.0 } else { -1.0 };
    let f = k * row_m;
    let x = along.min(width);
    let r = if row.is_multiple_of(2) { -half_m + x } else { half_m - x };
    Some((r, f))
}

impl Walker for GuidedWalker {
    fn body_at(&mut self, t_s: f64) -> BodyState {
        let dt = self.last_t_s.map_or(0.0, |l| (t_s - l) as f32).clamp(0.0, 0.1);
        self.last_t_s = Some(t_s);
        let (hold, soft_hold) = {
            let mut inbox = self.inbox.borrow_mut();
            let mut hold = false;
            while inbox.holds.front().is_some_and(|h| *h <= t_s) {
                inbox.holds.pop_front();
                hold = true;
            }
            let mut soft = false;
            while inbox.soft_holds.front().is_some_and(|h| *h <= t_s) {
                inbox.soft_holds.pop_front();
                soft = true;
            }
            (hold, soft)
        };
        if hold && matches!(self.task, Task::Turn { .. } | Task::Walk { .. } | Task::Scan { .. })
            || soft_hold && matches!(self.task, Task::Turn { .. } | Task::Scan { .. })
        {
            self.task = Task::Idle;
        }
        loop {
            let next = {
                let mut inbox = self.inbox.borrow_mut();
                match inbox.cues.front() {
                    Some((ready, _)) if *ready <= t_s => inbox.cues.pop_front().map(|(_, c)| c),
                    _ => None,
                }
            };
            let Some(cue) = next else { break };
            self.act_on(t_s, cue);
        }
        if self.inbox.borrow().ending.is_none() {
            self.step(t_s, dt);
            self.check_touch(t_s);
            self.inbox.borrow_mut().collisions = self.mover.collisions;
        }
        self.mover.state()
    }

    fn end_s(&self) -> Option<f64> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A walker at L1's door for the person drawn with `swept`, changed by `adjust`.
    fn walker_at_the_door(swept: super::super::person::Swept, adjust: impl FnOnce(&mut Person)) -> GuidedWalker {
        let room = crate::sim::room::Room::from_json(include_str!("../../../../fixtures/rooms/L1.json")).expect("L1 parses");
        let target = room.targets[0].clone();
        let opts = crate::sim::options::SimOptions::default();
        let mut person = Person::draw(swept, &mut Rng::new(3));
        adjust(&mut person);
        let body = crate::sim::BodyModel::new(person.height_m, &opts.camera, &mut Rng::new(1));
        GuidedWalker::new(person, Mover::new(&room, body), Touchables::new(&room, &target), Vec::new(), Rng::new(5))
    }

    #[test]
    fn keep_left_shifts_the_walk_aside_and_carries_on_the_way_it_was_going() {
        let mut w = walker_at_the_door(super::super::person::Swept { veer_scale: 0.0, ..Default::default() }, |_| {});
        // At the door, facing north (-z): 6 steps ahead, then "keep left" after a stride.
        let (start, yaw0) = (w.mover.pos_m, w.mover.yaw_rad);
        let forward = glam::Vec2::new(-yaw0.sin(), -yaw0.cos());
        let left = glam::Vec2::new(forward.y, -forward.x);
        w.act_on(0.0, Cue::Walk { clock: 12, steps: 6 });
        let dt = 1.0 / 60.0;
        let mut t = 0.0;
        while t < 1.0 {
            w.step(t, dt as f32);
            t += dt;
        }
        w.act_on(t, Cue::Keep { side: Side::Left });
        while t < 15.0 && !matches!(w.task, Task::Idle) {
            w.step(t, dt as f32);
            t += dt;
        }
        let moved = w.mover.pos_m - start;
        let aside_m = moved.dot(left);
        assert!(matches!(w.task, Task::Idle), "the walk ended: {:?}", w.task);
        assert!((0.15..0.35).contains(&aside_m), "a quarter metre to the left: {aside_m} (moved {moved})");
        assert!(moved.dot(forward) > 1.5, "and on ahead: {moved}");
        assert!(wrap_angle(w.mover.yaw_rad - yaw0).abs() < 0.05, "facing the way it was going: {}", w.mover.yaw_rad - yaw0);
    }

    #[test]
    fn an_over_rotated_turn_past_6_o_clock_keeps_turning_the_way_asked() {
        // "Turn to 5 o'clock" (150 degrees right) turned 40 degrees too far: 190 degrees.
        let swept = super::super::person::Swept { clock_turn_sd_deg: 0.0, ..Default::default() };
        let mut w = walker_at_the_door(swept, |p| p.over_rotation_rad = 40f32.to_radians());
        let yaw0 = w.mover.yaw_rad;
        w.act_on(0.0, Cue::Turn { clock: 5 });
        let (dt, mut t, mut turned, mut leftward) = (1.0 / 60.0, 0.0, 0.0f32, false);
        while t < 10.0 && !matches!(w.task, Task::Idle) {
            let before = w.mover.yaw_rad;
            w.step(t, dt as f32);
            let step = wrap_angle(w.mover.yaw_rad - before);
            leftward |= step > 1e-6;
            turned += step;
            t += dt;
        }
        assert!(matches!(w.task, Task::Idle), "the turn ended: {:?}", w.task);
        assert!(!leftward, "never a moment to the left (positive yaw)");
        assert!((turned.to_degrees() + 190.0).abs() < 0.5, "190 degrees to the right: {}", turned.to_degrees());
        assert!((wrap_angle(w.mover.yaw_rad - yaw0).to_degrees() - 170.0).abs() < 0.5, "which faces 170 degrees to the left of the start");
    }

    #[test]
    fn clock_hours_turn_the_right_way() {
        assert!(clock_to_rad(12).abs() < 1e-6);
        assert!((clock_to_rad(3) + std::f32::consts::FRAC_PI_2).abs() < 1e-5, "3 o'clock is to the right (negative yaw)");
        assert!((clock_to_rad(9) - std::f32::consts::FRAC_PI_2).abs() < 1e-5);
        assert!((clock_to_rad(6).abs() - std::f32::consts::PI).abs() < 1e-5);
    }

    #[test]
    fn the_sweep_covers_the_square_row_by_row_and_ends() {
        let mut s = 0.0;
        let mut rows = std::collections::BTreeSet::new();
        while let Some((r, f)) = sweep_offset(SWEEP_HALF_M, SWEEP_ROW_M, s) {
            assert!(r.abs() <= SWEEP_HALF_M + 1e-4 && f.abs() <= SWEEP_HALF_M + SWEEP_ROW_M);
            rows.insert((f * 1000.0).round() as i32);
            s += 0.01;
        }
        assert!(rows.len() >= 6 && rows.contains(&0), "{rows:?}");
        assert!(s < 5.0);
    }
}
