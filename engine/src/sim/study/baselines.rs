//! The two comparison conditions of the paper's study, acted by the same simulated person with
//! the same body, cane and collisions as the Touvigation condition; only the information differs.
//!
//! - Describe on demand (how the paper's Doubao condition behaves): the person asks, and after the
//!   assistant's latency hears a one-shot description of the target with a metric distance and a
//!   clock direction, computed from where the camera was when they asked, and stale from then on.
//!   Out of the camera's view the assistant does not see it; the person turns and asks again.
//!   Close enough, the person searches the surface ahead by hand.
//! - Unassisted with a coarse hint ("on a table"): the person trails the walls of the room, then
//!   crosses it in lanes, and searches by hand every surface of the hinted kind they come upon.
//!
//! Assumptions no source gives (the assistant's distance error, the tactile confusion of two
//! steel bottles, the lane spacing) are constants here, listed in the study report.

use glam::{Vec2, Vec3};

use super::super::body::{BodyState, Walker};
use super::super::geometry::{wrap_angle, yaw_of_direction};
use super::super::room::{ObjectKind, Room, Target};
use super::contact::{Touch, Touchables};
use super::guided::{clock_to_rad, sweep_offset};
use super::mover::{Mover, Stride, TURN_RATE_RAD_S};
use super::person::Person;
use super::Ending;
use crate::rng::Rng;

/// The assistant's answer latency: log-normal, median 3.2 s as the paper measured.
const DESCRIBE_LATENCY_S: (f64, f64) = (3.2, 0.8);
/// Its metric distance estimate from one image: spread as a fraction of the distance.
const DESCRIBE_DISTANCE_SD: f64 = 0.2;
/// It sees what is within this half angle of the camera axis and this range.
const DESCRIBE_HALF_FOV_RAD: f32 = 0.55;
const DESCRIBE_RANGE_M: f32 = 12.0;
/// It names a look-alike as the target this often when both are in view (the oracle's rate).
const DESCRIBE_CONFUSION: f64 = 0.05;
/// Not in view: the person turns this far and asks again.
const ASK_TURN_RAD: f32 = std::f32::consts::FRAC_PI_3;
/// Not seen from here after a full turn: the person walks this far into the room.
const WALK_ON_M: f32 = 2.5;
/// A description this close ("right in front of you") starts a hand search.
const HAND_SEARCH_M: f32 = 1.1;
/// The person stops this short of a described position to search by hand.
const STOP_SHORT_M: f32 = 0.45;
/// A hand search covers a square this far each way around the point searched, in rows this far
/// apart (an open hand), at this multiple of the guided sweep's speed (searching a surface is a
/// quicker, wider movement than homing in on a said spot).
const HAND_SEARCH_HALF_M: f32 = 0.30;
const HAND_SEARCH_ROW_M: f32 = 0.10;
const HAND_SEARCH_SPEED_FACTOR: f32 = 2.5;
/// Taking a steel water bottle for the thermos by touch alone.
pub const TACTILE_CONFUSION: f64 = 0.25;
/// Lanes across the room, and the inset of the wall-trailing loop.
const LANE_SPACING_M: f32 = 1.6;
const TRAIL_INSET_M: f32 = 0.55;
/// A surface of the hinted kind within this of the body is searched.
const SURFACE_NEAR_M: f32 = 0.75;
/// Waypoints not reached in this long are given up.
const WAYPOINT_GIVE_UP_S: f64 = 25.0;

fn lognormal(rng: &mut Rng, (median, sd): (f64, f64)) -> f64 {
    let sigma = (1.0 + (sd / median).powi(2)).ln().sqrt();
    median * (sigma * rng.normal()).exp()
}

/// What the person is doing, shared by both baselines.
#[derive(Debug, Clone, PartialEq)]
enum Doing {
    Stand {
        until_s: f64,
    },
    /// `left_rad`: a turn asked for as a clock hour, made the way it was asked (signed,
    /// positive to the left) even where the over-rotation takes it past 180 degrees; None:
    /// the shorter way to `to_yaw` (a heading the person chose).
    Turn {
        to_yaw: f32,
        left_rad: Option<f32>,
    },
    Walk {
        heading_rad: f32,
        left_m: f32,
        since_s: f64,
    },
    /// Sweep a surface by hand around `centre` (room frame, at the surface height).
    Search {
        centre: Vec3,
        t0_s: f64,
    },
}

/// The body plus what both baselines do with it.
struct Common {
    person: Person,
    mover: Mover,
    touch: Touchables,
    rng: Rng,
    doing: Doing,
    last_t_s: Option<f64>,
    ending: Option<(f64, Ending)>,
    wrong_touches: u32,
    touched: Vec<usize>,
    log: Option<Vec<String>>,
}

impl Common {
    fn new(room: &Room, target: &Target, person: Person, mover: Mover, rng: Rng) -> Common {
        Common {
            touch: Touchables::new(room, target),
            person,
            mover,
            rng,
            doing: Doing::Stand { until_s: 1.0 },
            last_t_s: None,
            ending: None,
            wrong_touches: 0,
            touched: Vec::new(),
            log: None,
        }
    }

    fn note(&mut self, t_s: f64, what: impl FnOnce(&Common) -> String) {
        if self.log.is_some() {
            let line = format!(
                "  {t_s:7.3}   walker at ({:.2}, {:.2}) facing {:.0} deg: {}",
                self.mover.pos_m.x,
                self.mover.pos_m.y,
                self.mover.yaw_rad.to_degrees(),
                what(self)
            );
            if let Some(l) = self.log.as_mut() {
                l.push(line);
            }
        }
    }

    fn dt(&mut self, t_s: f64) -> f32 {
        let dt = self.last_t_s.map_or(0.0, |l| (t_s - l) as f32).clamp(0.0, 0.1);
        self.last_t_s = Some(t_s);
        dt
    }

    /// Walk `metres` along `heading` with the distance error of walking blind.
    fn walk(&mut self, t_s: f64, heading_rad: f32, metres: f32) -> Doing {
        let (heading_rad, left_m) = self.person.set_off(heading_rad, metres, &mut self.rng);
        Doing::Walk { heading_rad, left_m, since_s: t_s }
    }

    /// Advance the current action; true when it is finished.
    fn advance(&mut self, t_s: f64, dt: f32) -> bool {
        match self.doing.clone() {
            Doing::Stand { until_s } => {
                self.mover.stand();
                t_s >= until_s
            }
            Doing::Turn { to_yaw, left_rad: None } => self.mover.turn_toward(to_yaw, TURN_RATE_RAD_S, dt, false),
            Doing::Turn { to_yaw, left_rad: Some(left_rad) } => {
                let left_rad = self.mover.turn_by(left_rad, TURN_RATE_RAD_S, dt);
                let done = left_rad.abs() < 1e-4;
                if !done {
                    self.doing = Doing::Turn { to_yaw, left_rad: Some(left_rad) };
                }
                done
            }
            Doing::Walk { heading_rad, left_m, since_s } => {
                let before = self.mover.pos_m;
                let (stride, moved) = self.mover.walk(heading_rad, self.person.speed_m_s, self.person.step_m, dt, &self.person, &mut self.rng);
                let heading = self.person.veer(heading_rad, moved, &mut self.rng);
                let left = left_m - before.distance(self.mover.pos_m);
                self.doing = Doing::Walk { heading_rad: heading, left_m: left, since_s };
                left <= 0.0 || stride != Stride::Moved
            }
            Doing::Search { centre, t0_s } => {
                let (right, forward) = self.mover.axes();
                let speed = self.person.swept.sweep_speed_m_s * HAND_SEARCH_SPEED_FACTOR;
                match sweep_offset(HAND_SEARCH_HALF_M, HAND_SEARCH_ROW_M, (t_s - t0_s) as f32 * speed) {
                    Some((r, f)) => {
                        self.mover.palm_goal_m = Some(centre + right * r + forward * f);
                        self.mover.move_hand(dt, Some(speed * 2.0));
                        false
                    }
                    None => {
                        self.mover.lower_hand();
                        true
                    }
                }
            }
        }
    }

    /// A touch while searching by hand: the target ends the trial; a look-alike may be taken
    /// for it.
    fn check_touch(&mut self, t_s: f64) {
        let Some(palm) = self.mover.palm_m else {
            return;
        };
        match self.touch.touched(palm) {
            Some(Touch::Target) => self.ending = Some((t_s, Ending::Success)),
            Some(Touch::Other { index, label }) if !self.touched.contains(&index) => {
                self.touched.push(index);
                self.wrong_touches += 1;
                if label == super::super::distractors::DISTRACTOR_LABEL && self.rng.chance(TACTILE_CONFUSION) {
                    self.ending = Some((t_s, Ending::WrongTarget));
                }
            }
            _ => {}
        }
    }

    /// A hand search of the surface ahead at the height of whatever is there.
    fn search_ahead(&mut self, t_s: f64, distance_m: f32, surface_y_m: f32) -> Doing {
        let (_, forward) = self.mover.axes();
        let c = Vec3::new(self.mover.pos_m.x, surface_y_m, self.mover.pos_m.y) + forward * distance_m;
        Doing::Search { centre: c, t0_s: t_s }
    }
}

/// The heading with the most room ahead among eight a person could try with the cane.
pub fn open_heading(m: &Mover) -> f32 {
    (0..8)
        .map(|i| wrap_angle(m.yaw_rad + i as f32 * std::f32::consts::FRAC_PI_4))
        .map(|yaw| {
            let dir = super::super::geometry::direction_of_yaw(yaw);
            let free = (1..=20).take_while(|k| m.clearance_m(m.pos_m + dir * (*k as f32 * 0.15)) > 0.35).count();
            (free, yaw)
        })
        .max_by(|a, b| a.0.cmp(&b.0))
        .map_or(m.yaw_rad, |(_, yaw)| yaw)
}

/// The height of the surface around a floor point: the highest furniture top within a hand
/// search of it below chest height, or the floor. What a hand reaching forward finds first.
fn surface_height_at(room: &Room, p: Vec2) -> f32 {
    room.objects
        .iter()
        .filter(|o| o.kind == ObjectKind::Furniture)
        .flat_map(|o| o.parts.iter())
        .filter(|part| part.shape.footprint_distance(p) <= HAND_SEARCH_HALF_M)
        .map(|part| part.shape.bounds().max_m.y)
        .filter(|y| *y < 1.3)
        .fold(0.0, f32::max)
        + 0.03
}

/// The furniture parts whose tops a hand can find (every condition's hand search uses them).
pub(super) fn furniture_parts(room: &Room) -> Vec<crate::sim::geometry::Shape> {
    room.objects.iter().filter(|o| o.kind == ObjectKind::Furniture).flat_map(|o| o.parts.iter().map(|p| p.shape)).collect()
}

/// The palm centre's height above a top the hand rests on.
const PALM_ON_TOP_M: f32 = 0.03;

/// Where a palm at `p` lowered onto the furniture top under it (of the parts `here` under it)
/// rests (its height, the palm on the top), if such a top is at most `max_drop_m` below the
/// palm and not above it: a hand that feels nothing in the air over a table goes down to the
/// table and searches on it.
fn top_below(here: &[super::super::geometry::Bounds], p: Vec3, max_drop_m: f32) -> Option<f32> {
    here.iter().map(|b| b.max_m.y + PALM_ON_TOP_M).filter(|y| *y <= p.y + 0.02 && *y >= p.y - max_drop_m).reduce(f32::max)
}

/// A sweeping palm's goal: lowered onto a furniture top at most `max_drop_m` below it
/// (`top_below`: searching by touch is done on the surface, not in the air above it), then
/// kept out of the furniture as [`palm_goal_above_furniture`]; one look at the parts
/// under it for both.
pub(super) fn palm_sweep_goal(parts: &[crate::sim::geometry::Shape], from: Vec3, goal: Vec3, max_drop_m: f32) -> Vec3 {
    let here = parts_under(parts, goal);
    let goal = top_below(&here, goal, max_drop_m).map_or(goal, |y| Vec3::new(goal.x, y, goal.z));
    goal_above(&here, from, goal)
}

/// Where a palm at `from` moved to `goal` stops: on the first furniture top it comes down onto
/// (a hand cannot go through a chair seat: sent "two palms lower" over one, it rests on it;
/// the study's participants swept under seats a thermos stood on, and never touched it), and
/// out of any part the goal is inside ([`palm_out_of_furniture`]).
pub(super) fn palm_goal_above_furniture(parts: &[crate::sim::geometry::Shape], from: Vec3, goal: Vec3) -> Vec3 {
    goal_above(&parts_under(parts, goal), from, goal)
}

fn goal_above(here: &[super::super::geometry::Bounds], from: Vec3, goal: Vec3) -> Vec3 {
    let onto = here.iter().map(|b| b.max_m.y + PALM_ON_TOP_M).filter(|rest| goal.y < *rest && from.y >= rest - 0.01).reduce(f32::max);
    out_of(here, onto.map_or(goal, |y| Vec3::new(goal.x, y, goal.z)))
}

/// A palm goal inside a furniture part (or closer above its top than a palm rests) is on its
/// top, and on the top of whatever stands on that (a sofa's cushion on its base). A hand sent
/// to a height zone goes round what is in the way, into the space between a rack's shelves.
pub(super) fn palm_out_of_furniture(parts: &[crate::sim::geometry::Shape], goal: Vec3) -> Vec3 {
    out_of(&parts_under(parts, goal), goal)
}

fn parts_under(parts: &[crate::sim::geometry::Shape], p: Vec3) -> Vec<super::super::geometry::Bounds> {
    let under = Vec2::new(p.x, p.z);
    parts.iter().filter(|s| s.footprint_distance(under) <= 0.0).map(|s| s.bounds()).collect()
}

fn out_of(here: &[super::super::geometry::Bounds], mut goal: Vec3) -> Vec3 {
    for _ in 0..here.len() {
        match here.iter().find(|b| goal.y >= b.min_m.y && goal.y < b.max_m.y + PALM_ON_TOP_M) {
            Some(b) => goal.y = b.max_m.y + PALM_ON_TOP_M,
            None => break,
        }
    }
    goal
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Description {
    distance_m: f32,
    clock: u8,
}

pub struct DescribeWalker {
    c: Common,
    room: Room,
    /// The pending answer: when it arrives and what it says (`None`: not in view).
    answer: Option<(f64, Option<Description>)>,
    last: Option<Description>,
    /// After the reaction time: the heading to turn to, the metres to walk, and the turn as
    /// asked (see `Doing::Turn`).
    pending_walk: Option<(f32, f32, Option<f32>)>,
    pub asks: u32,
    /// Answers in a row that did not see it: after a full turn the person walks on.
    unseen: u32,
}

impl DescribeWalker {
    pub fn new(room: &Room, target: &Target, person: Person, mover: Mover, rng: Rng) -> DescribeWalker {
        DescribeWalker {
            c: Common::new(room, target, person, mover, rng),
            room: room.clone(),
            answer: None,
            last: None,
            pending_walk: None,
            asks: 0,
            unseen: 0,
        }
    }

    pub fn ending(&self) -> Option<(f64, Ending)> {
        self.c.ending
    }
    pub fn collisions(&self) -> u32 {
        self.c.mover.collisions
    }
    pub fn wrong_touches(&self) -> u32 {
        self.c.wrong_touches
    }

    /// What the assistant says about the camera's view at `t_s`.
    fn describe(&mut self, t_s: f64) -> Option<Description> {
        let (q, cam) = self.c.mover.body.camera_pose(&self.c.mover.state(), t_s);
        let axis = q * Vec3::NEG_Z;
        let visible = |p: Vec3| {
            let d = p - cam;
            let h = Vec2::new(d.x, d.z);
            let a = Vec2::new(axis.x, axis.z).normalize_or_zero();
            h.length() <= DESCRIBE_RANGE_M && h.normalize_or_zero().dot(a) >= DESCRIBE_HALF_FOV_RAD.cos()
        };
        let target = self.c.touch.target_centre();
        let lookalike =
            self.c.touch.others.iter().find(|(_, l, b)| l == super::super::distractors::DISTRACTOR_LABEL && visible(b.center())).map(|(_, _, b)| b.center());
        let seen = match (visible(target), lookalike) {
            (_, Some(l)) if self.c.rng.chance(DESCRIBE_CONFUSION) => l,
            (true, _) => target,
            (false, _) => return None,
        };
        let body = self.c.mover.pos_m;
        let to = Vec2::new(seen.x, seen.z) - body;
        let bearing = wrap_angle(yaw_of_direction(to) - self.c.mover.yaw_rad);
        // Clock hours are 30 degrees; 3 o'clock is a right turn (negative yaw).
        let clock = ((-bearing / (std::f32::consts::PI / 6.0)).round() as i32).rem_euclid(12) as u8;
        let clock = if clock == 0 { 12 } else { clock };
        let distance_m = (to.length() * (1.0 + DESCRIBE_DISTANCE_SD * self.c.rng.normal()) as f32).max(0.2);
        Some(Description { distance_m, clock })
    }

    fn ask(&mut self, t_s: f64) {
        self.asks += 1;
        let said = self.describe(t_s);
        let at = t_s + lognormal(&mut self.c.rng, DESCRIBE_LATENCY_S);
        self.c.note(t_s, |_| format!("asks; will hear at {at:.1}: {said:?}"));
        self.answer = Some((at, said));
        self.c.doing = Doing::Stand { until_s: f64::INFINITY };
    }

    fn next(&mut self, t_s: f64) {
        // Came to the end of a walk toward a close description: search by hand; otherwise ask.
        if let (Some(d), Doing::Walk { .. }) = (self.last, &self.c.doing) {
            if d.distance_m <= HAND_SEARCH_M + STOP_SHORT_M {
                self.last = None;
                let (_, forward) = self.c.mover.axes();
                let ahead = self.c.mover.pos_m + Vec2::new(forward.x, forward.z) * STOP_SHORT_M;
                let y = surface_height_at(&self.room, ahead);
                self.c.note(t_s, |_| format!("searches by hand at height {y:.2}"));
                self.c.doing = self.c.search_ahead(t_s, STOP_SHORT_M, y);
                return;
            }
        }
        self.last = None;
        self.ask(t_s);
    }
}

impl DescribeWalker {
    pub fn set_logging(&mut self, on: bool) {
        self.c.log = on.then(Vec::new);
    }
    pub fn take_log(&mut self) -> Vec<String> {
        self.c.log.take().unwrap_or_default()
    }
}

impl Walker for DescribeWalker {
    fn body_at(&mut self, t_s: f64) -> BodyState {
        let dt = self.c.dt(t_s);
        if self.c.ending.is_some() {
            return self.c.mover.state();
        }
        if let Some((at, said)) = self.answer {
            if t_s >= at {
                self.answer = None;
                let reaction = self.c.person.swept.reaction_s as f64;
                match said {
                    None => {
                        self.unseen += 1;
                        if self.unseen >= 6 {
                            // Turned all the way round: take a few steps into the room.
                            self.unseen = 0;
                            let heading = open_heading(&self.c.mover);
                            self.c.doing = Doing::Turn { to_yaw: heading, left_rad: None };
                            self.pending_walk = Some((heading, WALK_ON_M, None));
                        } else {
                            let to = wrap_angle(self.c.mover.yaw_rad + ASK_TURN_RAD);
                            self.c.doing = Doing::Turn { to_yaw: to, left_rad: None };
                        }
                    }
                    Some(d) => {
                        self.unseen = 0;
                        let asked = clock_to_rad(d.clock);
                        let turn = self.c.person.executed_turn(asked, &mut self.c.rng);
                        let heading = wrap_angle(self.c.mover.yaw_rad + turn);
                        self.c.doing = Doing::Stand { until_s: t_s + reaction };
                        self.last = Some(d);
                        // After the reaction: turn, then walk to just short of it.
                        self.pending_walk = Some((heading, (d.distance_m - STOP_SHORT_M).max(0.0), Some(turn)));
                    }
                }
            }
        }
        let done = self.c.advance(t_s, dt);
        self.c.check_touch(t_s);
        if done && self.c.ending.is_none() {
            match (self.pending_walk.take(), &self.c.doing) {
                (Some((heading, metres, turn)), Doing::Stand { .. }) => {
                    self.c.doing = Doing::Turn { to_yaw: heading, left_rad: turn };
                    self.pending_walk = Some((heading, metres, None));
                }
                (Some((heading, metres, _)), Doing::Turn { .. }) => self.c.doing = self.c.walk(t_s, heading, metres),
                (pending, _) => {
                    self.pending_walk = pending;
                    self.next(t_s);
                }
            }
        }
        self.c.mover.state()
    }

    fn end_s(&self) -> Option<f64> {
        None
    }
}

/// The unassisted person: trails the walls, then crosses the room in lanes, and searches by hand
/// every surface of the hinted kind they come upon (and, with the cane, the floor).
pub struct UnassistedWalker {
    c: Common,
    waypoints: Vec<Vec2>,
    next_waypoint: usize,
    waypoint_since_s: f64,
    /// Surfaces of the hinted kind: (object index, footprint shapes' top height), searched or not.
    surfaces: Vec<(usize, f32, bool)>,
    room: Room,
    /// Hand-search points left on the surface being searched.
    search_points: Vec<Vec3>,
    hint_floor: bool,
    detour: u32,
    pending_detour: Option<f32>,
}

impl UnassistedWalker {
    pub fn new(room: &Room, target: &Target, person: Person, mover: Mover, rng: Rng) -> UnassistedWalker {
        let hint = hint_noun(room, target);
        let hint_floor = hint == "floor";
        let surfaces = room
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| o.kind == ObjectKind::Furniture && o.label.split_whitespace().last().is_some_and(|w| w == hint))
            .map(|(i, o)| (i, o.bounds().max_m.y.min(1.3), false))
            .collect();
        let waypoints = search_waypoints(room);
        UnassistedWalker {
            c: Common::new(room, target, person, mover, rng),
            waypoints,
            next_waypoint: 0,
            waypoint_since_s: 0.0,
            surfaces,
            room: room.clone(),
            search_points: Vec::new(),
            hint_floor,
            detour: 0,
            pending_detour: None,
        }
    }

    pub fn ending(&self) -> Option<(f64, Ending)> {
        self.c.ending
    }
    pub fn collisions(&self) -> u32 {
        self.c.mover.collisions
    }
    pub fn wrong_touches(&self) -> u32 {
        self.c.wrong_touches
    }

    /// A surface of the hinted kind within reach that was not searched: the points a hand
    /// search covers along its edge nearest the person.
    fn surface_near(&mut self) -> Option<Vec<Vec3>> {
        let p = self.c.mover.pos_m;
        let room = &self.room;
        let (k, top) = self.surfaces.iter().enumerate().find_map(|(k, (i, top, searched))| {
            let o = room.objects.get(*i)?;
            let near = o.parts.iter().any(|part| part.shape.footprint_distance(p) <= SURFACE_NEAR_M);
            (!*searched && near).then_some((k, *top))
        })?;
        self.surfaces[k].2 = true;
        let o = &self.room.objects[self.surfaces[k].0];
        let b = o.bounds();
        // Hand searches every 0.6 m over the whole top (a person walks around the surface).
        let mut points = Vec::new();
        let (nx, nz) = (((b.max_m.x - b.min_m.x) / 0.6).ceil().max(1.0) as usize, ((b.max_m.z - b.min_m.z) / 0.6).ceil().max(1.0) as usize);
        for ix in 0..nx {
            for iz in 0..nz {
                let x = b.min_m.x + (ix as f32 + 0.5) * (b.max_m.x - b.min_m.x) / nx as f32;
                let z = b.min_m.z + (iz as f32 + 0.5) * (b.max_m.z - b.min_m.z) / nz as f32;
                points.push(Vec3::new(x, top + 0.03, z));
            }
        }
        points.sort_by(|a, b| b.distance(Vec3::new(p.x, a.y, p.y)).total_cmp(&a.distance(Vec3::new(p.x, b.y, p.y))));
        Some(points)
    }

    fn next(&mut self, t_s: f64) {
        // Searching a surface: go to where the next hand search reaches, then search.
        if let Some(point) = self.search_points.pop() {
            let p = self.c.mover.pos_m;
            let flat = Vec2::new(point.x, point.z);
            let d = flat.distance(p);
            if d > 0.75 {
                // Stand about half a metre from it, on the free side.
                let yaw = yaw_of_direction(flat - p);
                self.search_points.push(point);
                self.c.doing =
                    if wrap_angle(yaw - self.c.mover.yaw_rad).abs() > 0.2 { Doing::Turn { to_yaw: yaw, left_rad: None } } else { self.c.walk(t_s, yaw, (d - 0.55).min(1.5)) };
                return;
            }
            self.c.mover.yaw_rad = yaw_of_direction(flat - p);
            self.c.note(t_s, |_| format!("hand search at ({:.2}, {:.2}, {:.2})", point.x, point.y, point.z));
            self.c.doing = Doing::Search { centre: point, t0_s: t_s };
            return;
        }
        if let Some(points) = self.surface_near() {
            self.c.note(t_s, |_| format!("found a surface of the hinted kind: {} hand searches", points.len()));
            self.search_points = points;
            self.next(t_s);
            return;
        }
        let Some(&goal) = self.waypoints.get(self.next_waypoint) else {
            // Covered the room: start over (a person keeps going until the time is up).
            self.next_waypoint = 0;
            for s in &mut self.surfaces {
                s.2 = false;
            }
            self.c.doing = Doing::Stand { until_s: t_s + 1.0 };
            return;
        };
        let p = self.c.mover.pos_m;
        if goal.distance(p) < 0.5 || t_s - self.waypoint_since_s > WAYPOINT_GIVE_UP_S {
            self.c.note(t_s, |_| format!("waypoint {} ({:.2}, {:.2}) done", self.next_waypoint, goal.x, goal.y));
            self.next_waypoint += 1;
            self.waypoint_since_s = t_s;
            self.detour = 0;
            self.c.doing = Doing::Stand { until_s: t_s };
            return;
        }
        let yaw = yaw_of_direction(goal - p);
        if let Doing::Walk { left_m, .. } = self.c.doing {
            if left_m > 0.0 {
                // Stopped by the cane: go around, alternating sides further each time.
                self.detour += 1;
                let k = self.detour.div_ceil(2) as f32 * if self.detour % 2 == 1 { 1.0 } else { -1.0 };
                let side = wrap_angle(yaw + k * std::f32::consts::FRAC_PI_4);
                self.c.doing = Doing::Turn { to_yaw: side, left_rad: None };
                self.pending_detour = Some(side);
                return;
            }
        }
        if let Some(side) = self.pending_detour.take() {
            self.c.doing = self.c.walk(t_s, side, 0.7);
            return;
        }
        self.c.doing =
            if wrap_angle(yaw - self.c.mover.yaw_rad).abs() > 0.2 { Doing::Turn { to_yaw: yaw, left_rad: None } } else { self.c.walk(t_s, yaw, goal.distance(p).min(2.0)) };
    }

    /// The cane finds things on the floor ahead (a hint "on the floor").
    fn cane_floor(&mut self, t_s: f64) {
        if !self.hint_floor || !matches!(self.c.doing, Doing::Walk { .. }) {
            return;
        }
        let (_, forward) = self.c.mover.axes();
        let tip = Vec3::new(self.c.mover.pos_m.x, 0.05, self.c.mover.pos_m.y) + forward * 0.8;
        if let Some(found) = self.c.touch.near(tip, 0.35, 0.1).first().cloned() {
            let index = match &found {
                Touch::Target => usize::MAX,
                Touch::Other { index, .. } => *index,
            };
            if !self.c.touched.contains(&index) && self.c.rng.chance(self.c.person.cane_detection) {
                // Bend down and feel it.
                self.c.touched.push(index);
                self.c.doing = self.c.search_ahead(t_s, 0.8, 0.05);
            } else if !self.c.touched.contains(&index) {
                self.c.touched.push(index);
            }
        }
    }
}

impl UnassistedWalker {
    pub fn set_logging(&mut self, on: bool) {
        self.c.log = on.then(Vec::new);
    }
    pub fn take_log(&mut self) -> Vec<String> {
        self.c.log.take().unwrap_or_default()
    }
}

impl Walker for UnassistedWalker {
    fn body_at(&mut self, t_s: f64) -> BodyState {
        let dt = self.c.dt(t_s);
        if self.c.ending.is_some() {
            return self.c.mover.state();
        }
        let done = self.c.advance(t_s, dt);
        self.c.check_touch(t_s);
        self.cane_floor(t_s);
        if done && self.c.ending.is_none() {
            self.next(t_s);
        }
        self.c.mover.state()
    }

    fn end_s(&self) -> Option<f64> {
        None
    }
}

/// The hint's noun: the last word of what the target stands on ("small table" gives "table").
pub fn hint_noun(room: &Room, target: &Target) -> String {
    if target.support == "floor" {
        return "floor".into();
    }
    room.object(&target.support).and_then(|o| o.label.split_whitespace().last().map(str::to_string)).unwrap_or_else(|| "floor".into())
}

/// The search route: a loop trailing the walls (inset), then lanes across the room.
fn search_waypoints(room: &Room) -> Vec<Vec2> {
    let (w, d) = (room.size_m.x, room.size_m.y);
    let i = TRAIL_INSET_M;
    let corners = [Vec2::new(i, i), Vec2::new(w - i, i), Vec2::new(w - i, d - i), Vec2::new(i, d - i)];
    // Start at the corner nearest the start and go round.
    let s = room.start.position_m;
    let first = (0..4).min_by(|a, b| corners[*a].distance(s).total_cmp(&corners[*b].distance(s))).unwrap_or(0);
    let mut out: Vec<Vec2> = (0..=4).map(|k| corners[(first + k) % 4]).collect();
    let lanes = ((w - 2.0 * i) / LANE_SPACING_M).floor().max(1.0) as usize;
    for k in 1..lanes {
        let x = i + k as f32 * LANE_SPACING_M;
        let (a, b) = (Vec2::new(x, i + 0.6), Vec2::new(x, d - i - 0.6));
        if k % 2 == 1 {
            out.extend([a, b]);
        } else {
            out.extend([b, a]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_turn_asked_as_a_clock_hour_is_made_the_way_asked_past_180_degrees() {
        let room = Room::from_json(include_str!("../../../../fixtures/rooms/L1.json")).expect("L1 parses");
        let target = room.targets[0].clone();
        let person = Person::draw(super::super::person::Swept::default(), &mut Rng::new(3));
        let body = crate::sim::BodyModel::new(person.height_m, &crate::sim::options::SimOptions::default().camera, &mut Rng::new(1));
        let mut c = Common::new(&room, &target, person, Mover::new(&room, body), Rng::new(5));
        let yaw0 = c.mover.yaw_rad;
        // "At 5 o'clock" turned 40 degrees past: 190 degrees to the right, never to the left.
        let turn = -190f32.to_radians();
        c.doing = Doing::Turn { to_yaw: wrap_angle(yaw0 + turn), left_rad: Some(turn) };
        let (dt, mut t, mut turned) = (1.0 / 60.0, 0.0, 0.0f32);
        let mut done = false;
        while t < 10.0 && !done {
            let before = c.mover.yaw_rad;
            done = c.advance(t, dt as f32);
            let step = wrap_angle(c.mover.yaw_rad - before);
            assert!(step <= 1e-6, "a moment to the left at {t:.2} s");
            turned += step;
            t += dt;
        }
        assert!(done && (turned.to_degrees() + 190.0).abs() < 0.5, "{}", turned.to_degrees());
        // A heading the person chose is turned to the shorter way.
        c.doing = Doing::Turn { to_yaw: wrap_angle(c.mover.yaw_rad - 200f32.to_radians()), left_rad: None };
        let before = c.mover.yaw_rad;
        c.advance(t, dt as f32);
        assert!(wrap_angle(c.mover.yaw_rad - before) > 0.0, "160 degrees to the left");
    }

    #[test]
    fn lognormal_latency_has_the_papers_median() {
        let mut rng = Rng::new(3);
        let mut v: Vec<f64> = (0..2001).map(|_| lognormal(&mut rng, DESCRIBE_LATENCY_S)).collect();
        v.sort_by(f64::total_cmp);
        assert!((v[1000] - 3.2).abs() < 0.15, "{}", v[1000]);
    }

    #[test]
    fn a_hand_sent_down_onto_a_chair_seat_rests_on_it() {
        use crate::sim::geometry::Shape;
        // A seat 0.435-0.465 m high, 0.46 x 0.44 m, centred at (9.1, 4.7).
        let seat = Shape::Box { center_m: Vec3::new(9.1, 0.45, 4.7), half_extents_m: Vec3::new(0.23, 0.015, 0.22), yaw_rad: 0.0 };
        let parts = [seat];
        // From above, sent to 0.40 m over the seat: stops with the palm on it.
        let g = palm_goal_above_furniture(&parts, Vec3::new(9.0, 0.7, 4.8), Vec3::new(9.1, 0.40, 4.8));
        assert!((g.y - 0.495).abs() < 1e-4, "{g}");
        assert_eq!((g.x, g.z), (9.1, 4.8));
        // Sent into the seat itself, from beside it: on it as well.
        let g = palm_goal_above_furniture(&parts, Vec3::new(8.7, 0.45, 4.7), Vec3::new(9.0, 0.45, 4.7));
        assert!((g.y - 0.495).abs() < 1e-4, "{g}");
        // From beside and below it, to under it (between the legs), or beside it: as sent.
        let under = Vec3::new(9.0, 0.30, 4.7);
        assert_eq!(palm_goal_above_furniture(&parts, Vec3::new(8.7, 0.30, 4.7), under), under);
        let beside = Vec3::new(8.7, 0.30, 4.7);
        assert_eq!(palm_goal_above_furniture(&parts, Vec3::new(8.6, 0.7, 4.7), beside), beside);
        // A rack's shelves with tops at 0.13, 0.51 and 0.91 m: a palm on the top one sent to
        // ankle height goes round into the space below and rests on the lowest; sent two palms
        // lower from there, it stays on it; between the shelves it is where it was sent.
        let shelf = |top: f32| Shape::Box { center_m: Vec3::new(11.5, top - 0.0125, 3.0), half_extents_m: Vec3::new(0.6, 0.0125, 0.225), yaw_rad: 0.0 };
        let rack = [shelf(0.13), shelf(0.51), shelf(0.91)];
        let g = palm_out_of_furniture(&rack, Vec3::new(11.5, 0.13, 3.0));
        assert!((g.y - 0.16).abs() < 1e-4, "{g}");
        let g = palm_goal_above_furniture(&rack, Vec3::new(11.5, 0.16, 3.0), Vec3::new(11.5, 0.0, 3.0));
        assert!((g.y - 0.16).abs() < 1e-4, "{g}");
        let between = Vec3::new(11.5, 0.3, 3.0);
        assert_eq!(palm_out_of_furniture(&rack, between), between);
        // A sofa: its cushion on its base; a palm sent into the base rests on the cushion.
        let base = Shape::Box { center_m: Vec3::new(2.0, 0.2, 5.0), half_extents_m: Vec3::new(0.8, 0.2, 0.4), yaw_rad: 0.0 };
        let cushion = Shape::Box { center_m: Vec3::new(2.0, 0.43, 5.0), half_extents_m: Vec3::new(0.8, 0.03, 0.32), yaw_rad: 0.0 };
        let g = palm_out_of_furniture(&[base, cushion], Vec3::new(2.0, 0.25, 5.0));
        assert!((g.y - 0.49).abs() < 1e-4, "{g}");
    }

    #[test]
    fn a_hand_feeling_over_a_table_goes_down_onto_it_but_not_through_or_far() {
        use crate::sim::geometry::Shape;
        // A table top 0.74-0.78 m high, 1 x 0.6 m, centred at (2, 3).
        let top = Shape::Box { center_m: Vec3::new(2.0, 0.76, 3.0), half_extents_m: Vec3::new(0.5, 0.02, 0.3), yaw_rad: 0.0 };
        let parts = [top];
        let below = |p: Vec3| top_below(&parts_under(&parts, p), p, 0.4);
        let y = below(Vec3::new(2.2, 1.05, 3.1)).expect("over the table");
        assert!((y - 0.81).abs() < 1e-4, "{y}");
        assert_eq!(below(Vec3::new(2.2, 0.70, 3.1)), None, "a hand under the top stays");
        assert_eq!(below(Vec3::new(2.2, 1.40, 3.1)), None, "a hand far above does not drop half a metre");
        assert_eq!(below(Vec3::new(3.0, 1.0, 3.1)), None, "beside the table");
        // The sweep's goal over the table is on it; under the top it stays where it was.
        let over = palm_sweep_goal(&parts, Vec3::new(2.2, 1.05, 3.1), Vec3::new(2.2, 1.05, 3.1), 0.4);
        assert!((over.y - 0.81).abs() < 1e-4, "{over}");
        let under = Vec3::new(2.2, 0.70, 3.1);
        assert_eq!(palm_sweep_goal(&parts, under, under, 0.4), under);
    }
}
