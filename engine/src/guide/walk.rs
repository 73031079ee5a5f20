//! Walking guidance: from the user's pose and the current route, what to say now.
//!
//! Every camera frame is evaluated (60 Hz), so a deviation is answered on the frame that shows
//! it. Geometry uses the body's turning axis, estimated `CHEST_FORWARD_M` behind the chest
//! camera along the facing, so turning on the spot does not look like walking. The rules, in
//! order:
//! 1. Arrived: within reach of the target -> `Arrived` (said at once), guidance ends.
//! 2. Off the route: farther than `OFF_ROUTE_M` from the current segment -> replan, `OffRoute`.
//! 3. Past a turn: carried on along the previous segment `OVERSHOOT_M` beyond its corner ->
//!    `PassedTurn`.
//! 4. The wrong way: turned on the spot `WRONG_TURN_DEG` further away from the way to go than
//!    the best the user had reached since the direction was given; or walked `WRONG_WALK_M` in a
//!    direction more than `WRONG_ANGLE_DEG` off it (off the leg they were sent along while short
//!    of its waypoint; `KEEP_SIDE_SLACK_DEG` more on the side they were told to keep to; unless
//!    the route from the new spot is no longer: then it was a detour and is accepted, see
//!    `Requests`).
//! 4b. Stopped facing the way after hearing a walk, most of it not walked: something the map
//!    does not show is there -> a felt obstacle, replan, `Detour` (see `BLOCKED_STILL_S`).
//! 5. Turn needed (not ahead) -> `TurnAndWalk`.
//! 6. Ahead: the step count to the end of the segment as it goes down, then the next turn.
//! Obstacles beside the next two metres of the route are described once each; a leg that runs
//! mostly through unmapped floor is announced once.
//! Deviations are judged against what the user heard (`on_spoken`), not what was offered.

use std::collections::VecDeque;

use glam::Vec2;

use super::clock::{clock_hour, is_ahead, signed_angle_deg};
use super::leg::{BLOCKED_FACING_DEG, BLOCKED_STILL_S, STILL_M};
use super::steps::StepLength;
use crate::input::TargetBox;
use crate::map::{body_radius_m, CellClass, TraversabilityGrid, CELL_M};
use crate::phrase::{Phrase, Side};
use crate::plan::route::{distance_to_box_m, reach_m, Route};
use crate::speech::SpeechClass;

/// The chest camera sits this far in front of the body's turning axis (sternum depth).
pub const CHEST_FORWARD_M: f32 = 0.12;
/// A waypoint counts as reached this close (the next direction is given from here)...
pub const CORNER_M: f32 = 0.45;
/// ...and the user stands at it this close (deviations are judged from here).
pub const AT_CORNER_M: f32 = 0.35;
/// Slower than this the body has stopped (turning on the spot moves it a few cm/s at most).
const STOPPED_M_S: f32 = 0.15;
/// Farther than this from the route is off it (the route keeps ~0.25-0.5 m from furniture).
pub const OFF_ROUTE_M: f32 = 0.6;
/// Beyond a corner by this much, still heading along the old segment: past the turn.
pub const OVERSHOOT_M: f32 = 0.03;
/// ...while moving forward at least this fast (standing at the corner is not overshooting).
pub const OVERSHOOT_MIN_SPEED_M_S: f32 = 0.1;
/// Walking this far in a wrong direction shows a wrong turn (less is a weight shift).
pub const WRONG_WALK_M: f32 = 0.25;
pub const WRONG_ANGLE_DEG: f32 = 50.0;
/// Turning on the spot this much further away than the best alignment reached: the wrong way
/// (chest sway is about 3 degrees).
pub const WRONG_TURN_DEG: f32 = 8.0;
/// A way at least this far round (the 6 o'clock hour), or said as "6 o'clock", is behind the
/// user, who may turn either way to it: the long way round first takes the angle up toward 180
/// degrees, which is no turning away. (In the closed loop "Turn to 6 o'clock" was followed by
/// "Wrong way" 0.1 s into the turn: the end of the user's last turn had brought the way round to
/// 150 degrees on the left, and they turned right.)
const EITHER_WAY_DEG: f32 = 165.0;
/// Told "keep left" (an obstacle beside the way), a user who steps to that side is doing as
/// asked: walking up to this much further off the way to go, to that side and within this far
/// of where they heard it, is not the wrong way. (The study's participants, shifting left as
/// told after a turn that over-rotated, heard "Wrong way" at once, in 4 of 24 traces.)
const KEEP_SIDE_SLACK_DEG: f32 = 30.0;
const KEEP_SIDE_WITHIN_M: f32 = 1.5;
/// After a wrong-way correction, the next one waits this long: the user needs time to hear it
/// and turn back. (Leaving the route and passing a turn are not held.) Times, not frame counts:
/// a phone saving battery sends 10 frames a second, not 60.
const TURN_CORRECTION_COOLDOWN_S: f64 = 3.0;
/// Only when a real turn is asked for (below this the user is about aligned).
const TURN_NEEDED_DEG: f32 = 20.0;
/// Arrival: within reach plus this margin (the hand stage re-checks with the hand).
pub const ARRIVE_MARGIN_M: f32 = 0.05;
/// Obstacles are described when they are this close to the route ahead...
pub const OBSTACLE_LOOKAHEAD_M: f32 = 2.0;
/// ...and within this of the route line, beyond the body radius.
pub const OBSTACLE_NEAR_ROUTE_M: f32 = 0.35;
/// The route ahead is looked at this far for unmapped floor.
pub const UNMAPPED_LOOKAHEAD_M: f32 = 1.5;
/// Step counts are spoken when they reach these values (and at every segment start); at the
/// detailed verbosity every count is (the speech scheduler filters, see `Verbosity::says`).
pub const SPOKEN_COUNTS: [u32; 6] = [10, 5, 4, 3, 2, 1];
/// A turn counts as progressing while the angle to the waypoint shrinks by this much...
const TURN_PROGRESS_DEG: f32 = 3.0;
/// ...at least once in this long (the reaction to an instruction is covered by its speech,
/// during which the direction is held anyway).
const TURN_STALLED_S: f64 = 1.5;
/// From the end of an utterance to the start of the movement it asks for (about a second;
/// the simulated study sweeps 0.5-1.5 s). A turn judged stalled before the user could start
/// it was re-instructed every 4 s in the closed loop, each new instruction stopping the turn
/// it came to correct.
pub const REACTION_S: f64 = 1.0;
/// People turning to a clock hour turn past it by 17 degrees on average (SD 4; Ahmetovic et al.
/// 2018): a user who turned onto the way as asked and stopped up to this far past it walks on.
/// With the 20 degree exit of the ahead sector, "Turn to 1 o'clock" and "Turn to 11 o'clock"
/// alternated for 20 s in the closed-loop study, every turn overshooting the last.
const TURNED_IN_AHEAD_DEG: f32 = 30.0;
/// Body positions kept for the speed estimate: this much time (12 frames at 60 Hz).
const MOTION_WINDOW_S: f64 = 11.0 / 60.0;
/// A body turning faster than this is still carrying out a turn (people turn at 60-90 degrees
/// a second): a new clock hour said now would count from a facing that is gone by the time it
/// is heard. In the closed loop, "Turn to 11 o'clock" said while the user swung on past the
/// way by 40 degrees was carried out from where the swing ended, another 40 degrees off.
const TURNING_DEG_S: f32 = 30.0;
/// Frame times are compared with this slack (they are sums of float frame periods).
const TIME_EPS_S: f64 = 1e-6;
/// A new route that leaves the leg being walked by more than this is said as a new direction.
const REROUTE_DEG: f32 = 30.0;
/// When the route changed because something moved into the leg being walked, this far ahead or
/// nearer (a long cane reaches 0.9 m; a step more to hear "Stop" and react), "Stop" comes first...
pub const STOP_AHEAD_M: f32 = 1.2;
/// ...when they are walking the leg at least this fast...
pub const STOP_MIN_SPEED_M_S: f32 = 0.25;
/// ...and it is not this close to the target (the object, and the table it stands on). The
/// corridor is the torso's half width: an obstacle beside the shoulder is brushed past, and is
/// described instead ("Chair ahead, keep left").
const TARGET_SUPPORT_M: f32 = 1.0;
const STOP_CORRIDOR_M: f32 = 0.15;
/// A body moving within this of the heard leg's direction is walking it (gait sway and veer
/// stay within it; a corner cut by the route is about 25 degrees).
const WALKING_LEG_DEG: f32 = 15.0;
/// Waypoints of two routes this close are one (the planner's cells are 5 cm).
const SAME_WAYPOINT_M: f32 = 0.3;
const MAX_DESCRIBED_OBSTACLES: usize = 64;
/// A user who heard a direction, faces its way (within `BLOCKED_FACING_DEG`), has walked less
/// than `BLOCKED_WALKED_FRACTION` of the steps they were told and has stood still for
/// `BLOCKED_STILL_S` has met something the map does not show (a cane on a table's leg, a bag):
/// the way is felt blocked and planned around, by a search leg's rule and thresholds
/// (`leg.rs`). In the closed loop, "Straight ahead, 4 steps" was said into such an obstacle for
/// 50 s. A user who walked most of their steps and stopped short of the turn walked what they
/// were told (a search leg is judged by metres walked instead).
const BLOCKED_WALKED_FRACTION: f32 = 0.5;
/// Standing: moving less than `STILL_M` and turning less than this.
const STILL_TURN_DEG: f32 = 10.0;

/// One thing to say, with how it ranks.
#[derive(Debug, Clone, PartialEq)]
pub struct Say {
    pub phrase: Phrase,
    pub class: SpeechClass,
}

/// What the guide asks of the engine besides speech.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Requests {
    /// The user left the route or went the wrong way: plan again from here, now.
    pub replan: bool,
    /// A wrong-way correction stands only if the new route from here is longer than this
    /// (metres); otherwise the user found another way and it is dropped.
    pub wrong_way_unless_route_within_m: Option<f32>,
    /// The user is within reach: hand over to the reach stage.
    pub arrived: bool,
    /// The user stands stopped facing the way (see `BLOCKED_STILL_S`): something the map does
    /// not show is here (world x, z); the stage plans around it, and the guide says the new way
    /// as a detour.
    pub felt_obstacle_m: Option<Vec2>,
}

/// The reference a deviation is judged against: where the user stood when they heard a
/// direction (or reached a corner), and how well they have lined up since.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reference {
    at_m: Vec2,
    /// The waypoint the direction pointed at.
    waypoint_m: Vec2,
    best_abs_angle_deg: f32,
    /// The facing when `best_abs_angle_deg` was reached: turning on the spot away from the way
    /// is judged by the body's own rotation since then, not only by the way's bearing, which
    /// swings by itself as a user walks past a waypoint a little aside.
    best_facing: Vec2,
    /// Route length left from `at_m`.
    remaining_m: f32,
    /// The direction heard named the 6 o'clock hour, which has no side: the user may turn
    /// either way (`EITHER_WAY_DEG`).
    said_behind: bool,
}

/// What the latest frame showed, for pinning what is spoken to where it was heard.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Latest {
    body_m: Vec2,
    waypoint_m: Vec2,
    angle_deg: f32,
    facing: Vec2,
    remaining_m: f32,
}

/// A detection's label, the world bearing of its box centre from the camera (unit x, z) and
/// half its box's width as an angle.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledBearing {
    pub label: String,
    pub bearing: Vec2,
    pub half_width_deg: f32,
}

/// What the guide sees on one frame.
pub struct View<'a> {
    /// Session time of the frame.
    pub t_s: f64,
    pub position_m: Vec2,
    pub facing: Vec2,
    pub route: &'a Route,
    /// Bumped by the engine whenever the route object changes (replan or hysteresis trim).
    pub route_serial: u64,
    pub target: &'a TargetBox,
    pub object: &'a str,
    pub grid: &'a TraversabilityGrid,
    pub user_height_m: f32,
    /// Labels of detections and their world bearing (unit x, z from the camera), newest frame.
    pub labelled_bearings: &'a [LabelledBearing],
    /// When the user can start to act on what was last said: the end of its speech plus
    /// [`REACTION_S`]. Until then nobody turns, so no turn can have stalled.
    pub act_from_s: f64,
}

#[derive(Debug, Clone)]
pub struct WalkGuide {
    pub steps: StepLength,
    /// Index of the waypoint being walked to in the current route.
    target_waypoint: usize,
    route_serial: u64,
    /// The corner just passed and the direction of the segment that led to it.
    last_corner: Option<(Vec2, Vec2)>,
    was_ahead: bool,
    offered_clock: Option<u8>,
    /// While a turn asked for is being made: its side, the smallest |angle| to the waypoint so
    /// far, and when it last shrank.
    turn_progress: Option<(f32, f32, f64)>,
    /// The turn the lock asked for ("found, at 11 o'clock", or "To go round, turn to 4
    /// o'clock"), taken as this guide's own first turn on its next frame while the way is
    /// within an hour of it (not asked for again as the user makes it).
    found_turn: Option<u8>,
    /// The waypoint the user turned toward as asked: while it is the one walked to, the ahead
    /// sector is `TURNED_IN_AHEAD_DEG` wide (until a corner or a correction), so the
    /// over-rotation that ends a turn is walked, not corrected.
    turned_in: Option<Vec2>,
    reference: Option<Reference>,
    /// The leg the user was last sent along (from, toward).
    leg: Option<(Vec2, Vec2)>,
    /// The same leg, kept when a new route makes the engine forget it (`forget_direction`)
    /// until another is said: the user walks what they heard, and the new way may still be
    /// queued behind it. What stands on it is what they will walk into (`rerouted`).
    heard_leg: Option<(Vec2, Vec2)>,
    latest: Option<Latest>,
    last_count: Option<u32>,
    told_next_turn: bool,
    told_unreachable: bool,
    overshoot_told_at: Option<Vec2>,
    /// A corner whose reference waits for the user to get there (and the closest they came).
    rebase_at_corner: Option<(Vec2, f32)>,
    /// When the last turned-the-wrong-way correction was given (body positions are not
    /// enough: turning on the spot goes nowhere), to not repeat it for every few degrees.
    wrong_way_at_s: Option<f64>,
    corrected_at_m: Option<Vec2>,
    described_obstacles: Vec<Vec2>,
    told_unmapped_for: Option<usize>,
    /// Obstacles the user was stopped for (they are walked around on the new route).
    stopped_for: Vec<Vec2>,
    /// Recent body positions and facings (unit x, z) with their times, for speeds and the turn rate.
    body_history_m: VecDeque<(f64, Vec2, Vec2)>,
    /// The latest frame's time.
    now_s: f64,
    arrived: bool,
    /// Since when the body has stood (moved less than `STILL_M`, turned less than
    /// `STILL_TURN_DEG`), where, and facing which way.
    still_since: Option<(f64, Vec2, Vec2)>,
    /// The way ahead was felt blocked: the next route is said as a detour.
    detour_pending: bool,
    /// The last walk the user heard: when it was said, where they stood and how far it asked
    /// (its steps at the learned step length; the countdown while walking it is the same
    /// walk). `None` after a turn-only instruction (they wait for the walk).
    walk_told: Option<(f64, Vec2, f32)>,
    /// Where the body stood and faced when it was last felt blocked: blocked again there, facing
    /// the same way, is not a new obstacle.
    felt_at: Option<(Vec2, Vec2)>,
    /// The side the user was last told to keep to, and where they heard it.
    keep_side: Option<(Side, Vec2)>,
}

impl WalkGuide {
    pub fn new(user_height_m: f32) -> WalkGuide {
        WalkGuide::with_steps(StepLength::new(user_height_m))
    }

    fn with_steps(steps: StepLength) -> WalkGuide {
        WalkGuide {
            steps,
            target_waypoint: 1,
            route_serial: u64::MAX,
            last_corner: None,
            was_ahead: false,
            offered_clock: None,
            turn_progress: None,
            found_turn: None,
            turned_in: None,
            reference: None,
            leg: None,
            heard_leg: None,
            latest: None,
            last_count: None,
            told_next_turn: false,
            told_unreachable: false,
            overshoot_told_at: None,
            rebase_at_corner: None,
            wrong_way_at_s: None,
            stopped_for: Vec::new(),
            now_s: 0.0,
            corrected_at_m: None,
            described_obstacles: Vec::new(),
            told_unmapped_for: None,
            body_history_m: VecDeque::new(),
            arrived: false,
            still_since: None,
            detour_pending: false,
            walk_told: None,
            felt_at: None,
            keep_side: None,
        }
    }

    pub fn arrived(&self) -> bool {
        self.arrived
    }

    /// Forget the walk (new target, or the user stopped guidance); keeps the learned step length.
    pub fn restart(&mut self) {
        *self = WalkGuide::with_steps(self.steps.clone());
    }

    /// The body's turning axis from the chest camera position and the facing.
    pub fn body_m(camera_m: Vec2, facing: Vec2) -> Vec2 {
        camera_m - facing * CHEST_FORWARD_M
    }

    /// Steps to the end of the current segment and its clock direction, for the snapshot.
    pub fn current(&self) -> Option<(u32, u8)> {
        let l = self.latest?;
        Some((self.steps.steps_for(l.waypoint_m.distance(l.body_m)), clock_hour(l.angle_deg)))
    }

    /// Something was said: directions count from where the user stood when they heard them.
    pub fn on_spoken(&mut self, phrase: &Phrase) {
        if let (Phrase::ObstacleAhead { keep, .. }, Some(l)) = (phrase, self.latest) {
            self.keep_side = Some((*keep, l.body_m));
        }
        if let Phrase::Found { clock, way, .. } = phrase {
            self.found_turn = Some(way.unwrap_or(*clock));
        }
        let is_direction = matches!(
            phrase,
            Phrase::TurnTo { .. }
                | Phrase::TurnAndWalk { .. }
                | Phrase::WalkAhead { .. }
                | Phrase::StepsLeft { .. }
                | Phrase::ThenTurn { .. }
                | Phrase::WrongWay { .. }
                | Phrase::PassedTurn { .. }
                | Phrase::OffRoute { .. }
                | Phrase::Detour { .. }
        );
        if is_direction {
            let walk_steps = match phrase {
                Phrase::TurnAndWalk { steps, .. } | Phrase::WalkAhead { steps } | Phrase::OffRoute { steps, .. } | Phrase::Detour { steps, .. } => Some(*steps),
                _ => None,
            };
            // The count going down is the same walk: a user whose own count ends a step short
            // of the turn stops just after "2 more steps", and was not stopped by anything.
            if let (Some(steps), Some(l)) = (walk_steps, self.latest) {
                self.walk_told = Some((self.now_s, l.body_m, steps as f32 * self.steps.s_hat_m()));
            } else if !matches!(phrase, Phrase::ThenTurn { .. } | Phrase::StepsLeft { .. }) {
                self.walk_told = None;
            }
            self.rebase();
            // "Then turn to 6 o'clock" is the next leg's turn, at the corner: the leg walked now
            // has not been said as behind. (It is said only with the leg ahead, below
            // TURN_NEEDED_DEG, where turning on the spot is not judged at all.)
            let clock = match phrase {
                Phrase::Detour { clock, .. } => Some(*clock),
                other => crate::speech::spoken_direction(other),
            };
            if let Some(r) = self.reference.as_mut() {
                r.said_behind = clock == Some(6);
            }
            // The leg stays the one first given toward this waypoint: a turn instruction
            // repeated while the user drifts must not move the line they are judged against.
            let corrective = matches!(phrase, Phrase::WrongWay { .. } | Phrase::PassedTurn { .. } | Phrase::OffRoute { .. } | Phrase::Detour { .. });
            let same_waypoint = matches!((self.leg, self.latest), (Some((_, to)), Some(l)) if to.distance(l.waypoint_m) < SAME_WAYPOINT_M);
            if corrective || !same_waypoint {
                self.set_leg();
            }
        }
    }

    /// The leg the user was sent along: from where they heard it toward the waypoint it named.
    fn set_leg(&mut self) {
        if let Some(l) = self.latest {
            self.leg = Some((l.body_m, l.waypoint_m));
            self.heard_leg = self.leg;
        }
    }

    fn rebase(&mut self) {
        if let Some(l) = self.latest {
            self.reference = Some(Reference {
                at_m: l.body_m,
                waypoint_m: l.waypoint_m,
                best_abs_angle_deg: l.angle_deg.abs(),
                best_facing: l.facing,
                remaining_m: l.remaining_m,
                said_behind: false,
            });
        }
    }

    /// The stage found the user's new way no longer than the old: judge from here on.
    pub fn accept_detour(&mut self) {
        self.rebase();
    }

    /// The instruction for where the user stands now, to be said again: the user has stopped
    /// and heard nothing for a while (a turn asked for was made, but the walk it led to was
    /// never said, or was missed). The turn and the steps, or the steps straight ahead.
    pub fn repeat_instruction(&mut self) -> Option<Phrase> {
        if self.arrived {
            return None;
        }
        let l = self.latest.as_ref()?;
        let (angle, to_go_m, waypoint_m) = (l.angle_deg, (l.waypoint_m - l.body_m).length(), l.waypoint_m);
        let clock = clock_hour(angle);
        let steps = self.steps.steps_for(to_go_m);
        self.last_count = Some(steps);
        if self.ahead(angle, waypoint_m) {
            self.offered_clock = Some(12);
            return Some(Phrase::WalkAhead { steps });
        }
        self.offered_clock = Some(clock);
        self.turn_progress = Some((angle.signum(), angle.abs(), self.now_s));
        Some(Phrase::TurnAndWalk { clock, steps })
    }

    /// Whether the way to `waypoint_m`, `angle_deg` off the facing, counts as straight ahead.
    fn ahead(&self, angle_deg: f32, waypoint_m: Vec2) -> bool {
        let turned_in = self.turned_in.is_some_and(|w| w.distance(waypoint_m) < SAME_WAYPOINT_M);
        is_ahead(angle_deg, self.was_ahead) || self.was_ahead && turned_in && angle_deg.abs() < TURNED_IN_AHEAD_DEG
    }

    pub fn update(&mut self, v: &View) -> (Vec<Say>, Requests) {
        let mut say = Vec::new();
        let mut req = Requests::default();
        let body = WalkGuide::body_m(v.position_m, v.facing);
        self.now_s = v.t_s;
        self.body_history_m.push_back((v.t_s, body, v.facing));
        while self.body_history_m.front().is_some_and(|(t, ..)| v.t_s - t > MOTION_WINDOW_S + TIME_EPS_S) {
            self.body_history_m.pop_front();
        }
        let moved = self.still_since.is_none_or(|(_, p, f)| !stands_as((p, f), body, v.facing));
        if moved {
            self.still_since = Some((v.t_s, body, v.facing));
        }
        if self.arrived {
            return (say, req);
        }
        let route_changed = v.route_serial != self.route_serial;
        if route_changed {
            self.route_serial = v.route_serial;
            self.target_waypoint = 1;
            // Whether a turn was passed is judged on the route that had it, not on a new one
            // whose corners lie elsewhere, unless the new one keeps that corner.
            if let Some((corner, _)) = self.last_corner {
                let kept = v.route.waypoints_m.iter().any(|p| Vec2::from_array(*p).distance(corner) < SAME_WAYPOINT_M);
                if !kept {
                    self.last_corner = None;
                }
            }
        }
        let pts: Vec<Vec2> = v.route.waypoints_m.iter().map(|p| Vec2::from_array(*p)).collect();

        // 1. Arrival.
        if v.route.reaches_target && distance_to_box_m(body, v.target) <= reach_m(v.user_height_m) + ARRIVE_MARGIN_M {
            self.arrived = true;
            req.arrived = true;
            let c = v.target.centre_m();
            let clock = clock_hour(signed_angle_deg(v.facing, Vec2::new(c.x, c.z) - body));
            // "Stop" must be heard at once: the user is walking into the furniture it stands on.
            say.push(Say { phrase: Phrase::Arrived { object: v.object.to_string(), clock }, class: SpeechClass::Safety });
            return (say, req);
        }

        // Advance past waypoints the user has reached; each corner starts a new reference.
        while self.target_waypoint + 1 < pts.len() && pts.get(self.target_waypoint).is_some_and(|w| w.distance(body) < CORNER_M) {
            let corner = pts.get(self.target_waypoint).copied();
            self.target_waypoint += 1;
            // A replan that still runs through the corner just passed (the user stands within
            // reach of it) passes it again: it is the same corner, and its reference, still
            // to be taken up (`rebase_at_corner`), must not be dropped.
            if corner.is_some_and(|b| self.last_corner.is_some_and(|(c, _)| c.distance(b) < SAME_WAYPOINT_M)) {
                continue;
            }
            if let (Some(&a), Some(b)) = (pts.get(self.target_waypoint - 2), corner) {
                self.last_corner = Some((b, (b - a).normalize_or_zero()));
            }
            self.turned_in = None;
            self.told_next_turn = false;
            self.last_count = None;
            self.overshoot_told_at = None;
            // A guided user is judged from the corner on (once there: walking the last
            // half metre to it is no mistake); one never told anything is not.
            self.rebase_at_corner = if self.reference.is_some() { self.last_corner.map(|(c, _)| (c, f32::INFINITY)) } else { None };
            self.reference = None;
        }
        let (Some(&from), Some(&to)) = (pts.get(self.target_waypoint - 1), pts.get(self.target_waypoint)) else {
            return (say, req);
        };
        // While the way heard is no longer the engine's, every frame (see `rerouted`).
        if route_changed || self.leg.is_none() {
            if let Some(s) = self.rerouted(v, body, to) {
                say.push(s);
                return (say, req);
            }
        }
        let to_go = to - body;
        let angle = signed_angle_deg(v.facing, to_go);
        let clock = clock_hour(angle);
        let steps = self.steps.steps_for(to_go.length());
        let rest_m: f32 = pts.windows(2).skip(self.target_waypoint).map(|w| w[0].distance(w[1])).sum();
        self.latest = Some(Latest { body_m: body, waypoint_m: to, angle_deg: angle, facing: v.facing, remaining_m: to_go.length() + rest_m });
        if route_changed && std::mem::take(&mut self.detour_pending) {
            // The way around what stopped the user, from where they stand: a new direction.
            self.forget_direction();
            self.offered_clock = Some(clock);
            self.last_count = Some(steps);
            if !self.ahead(angle, to) {
                self.turn_progress = Some((angle.signum(), angle.abs(), v.t_s));
            }
            say.push(Say { phrase: Phrase::Detour { clock, steps, then_scan: false }, class: SpeechClass::Correction });
            return (say, req);
        }
        match self.reference.as_mut() {
            Some(r) if r.waypoint_m.distance(to) < SAME_WAYPOINT_M => {
                if angle.abs() < r.best_abs_angle_deg {
                    r.best_abs_angle_deg = angle.abs();
                    r.best_facing = v.facing;
                }
            }
            // A different waypoint (a new route): judge from here.
            Some(_) => self.rebase(),
            // A corner reached by a user who had been guided: judge from the corner, once they
            // stand at it or start moving away from it.
            None => {
                if let Some((corner, closest_m)) = self.rebase_at_corner {
                    let d = corner.distance(body);
                    // At the corner, moving away from it, or stopped short of it (to turn).
                    if d < AT_CORNER_M || d > closest_m + 0.02 || self.body_speed_m_s() < STOPPED_M_S {
                        self.rebase_at_corner = None;
                        self.rebase();
                        self.set_leg();
                    } else {
                        self.rebase_at_corner = Some((corner, closest_m.min(d)));
                    }
                }
            }
        }

        if !v.route.reaches_target && !self.told_unreachable {
            self.told_unreachable = true;
            let end = pts.last().copied().unwrap_or(body) - body;
            let phrase = Phrase::Unreachable {
                object: v.object.to_string(),
                clock: clock_hour(signed_angle_deg(v.facing, end)),
                steps: self.steps.steps_for(v.route.length_m),
            };
            say.push(Say { phrase, class: SpeechClass::Correction });
        }

        // 2. Off the route: judged against the leg the user was sent along (the route itself is
        // re-planned from wherever the user is, so it always starts under their feet).
        let (leg_from, leg_to) = self.leg.unwrap_or((from, to));
        let off_leg_m = distance_to_line_m(body, leg_from, leg_to);
        if off_leg_m > OFF_ROUTE_M && self.corrected_at_m.is_none_or(|p| p.distance(body) > OFF_ROUTE_M) {
            self.corrected_at_m = Some(body);
            req.replan = true;
            say.push(Say { phrase: Phrase::OffRoute { clock, steps }, class: SpeechClass::Correction });
            self.offered_clock = Some(clock);
            self.turn_progress = Some((angle.signum(), angle.abs(), v.t_s));
            self.was_ahead = false;
            self.turned_in = None;
            return (say, req);
        }

        // 3. Past the turn.
        if let Some(phrase) = self.past_the_turn(v, body, clock, angle) {
            say.push(Say { phrase, class: SpeechClass::Correction });
            self.offered_clock = Some(clock);
            self.turn_progress = Some((angle.signum(), angle.abs(), v.t_s));
            self.was_ahead = false;
            self.turned_in = None;
            return (say, req);
        }

        // 4. The wrong way.
        if let Some((phrase, remaining_when_told_m)) = self.wrong_way(body, v.facing, angle, to_go, clock) {
            self.corrected_at_m = Some(body);
            req.replan = true;
            req.wrong_way_unless_route_within_m = Some(remaining_when_told_m);
            say.push(Say { phrase, class: SpeechClass::Correction });
            self.rebase();
            self.offered_clock = Some(clock);
            self.turn_progress = Some((angle.signum(), angle.abs(), v.t_s));
            self.was_ahead = false;
            self.turned_in = None;
            return (say, req);
        }

        // 4b. Stopped by something the map does not show: around it.
        if let Some(felt_m) = self.felt_blocked(v, body, angle, to) {
            self.detour_pending = true;
            req.felt_obstacle_m = Some(felt_m);
            return (say, req);
        }

        // 5. A turn is needed. While the user turns toward it as asked (same side, the angle
        // shrinking), the clock hour passes 2, 1, ... on its own: a new instruction then would
        // only stop them mid-turn, so the one given stands until they overshoot or stop turning.
        let found_turn = self.found_turn.take();
        if !self.ahead(angle, to) {
            // The lock's "at 11 o'clock" (or "turn to 4 o'clock") stands as if this guide had
            // said it, while the way is within an hour of it: "Turn to 11 o'clock. Walk 8
            // steps." said 0.2 s into the turn stopped the user, who then turned 11 o'clock
            // again from there (and was told "Turn to 2 o'clock").
            if let Some(found) = found_turn.filter(|_| self.offered_clock.is_none()) {
                if crate::speech::sector_distance(found, clock) <= 1 {
                    self.offered_clock = Some(clock);
                    self.turn_progress = Some((angle.signum(), angle.abs(), v.t_s));
                }
            }
            let turning_as_asked = match self.turn_progress.as_mut() {
                Some((side, best, since_s)) if angle.signum() == *side => {
                    if angle.abs() < *best - TURN_PROGRESS_DEG {
                        *best = angle.abs();
                        *since_s = v.t_s;
                    }
                    v.t_s - (*since_s).max(v.act_from_s) < TURN_STALLED_S - TIME_EPS_S
                }
                _ => false,
            };
            // Mid-turn, the hour is said once the turn has settled.
            let swinging = self.turn_rate_deg_s() > TURNING_DEG_S;
            if self.offered_clock != Some(clock) && !turning_as_asked && !swinging {
                say.push(Say { phrase: Phrase::TurnAndWalk { clock, steps }, class: SpeechClass::Progress });
                self.offered_clock = Some(clock);
                self.turn_progress = Some((angle.signum(), angle.abs(), v.t_s));
                self.last_count = Some(steps);
                self.turned_in = None;
            }
            self.was_ahead = false;
            return (say, req);
        }
        // Arrived in the ahead sector by turning as asked (not by walking into it).
        if self.turn_progress.is_some() {
            self.turned_in = Some(to);
        }
        self.turn_progress = None;

        // 6. Ahead: counting down, then the next turn.
        let set_off = !self.was_ahead && self.last_count != Some(steps);
        if set_off {
            say.push(Say { phrase: Phrase::WalkAhead { steps }, class: SpeechClass::Progress });
            self.last_count = Some(steps);
        } else if self.last_count.is_some_and(|c| steps < c) {
            say.push(Say { phrase: Phrase::StepsLeft { steps }, class: SpeechClass::Progress });
            self.last_count = Some(steps);
        }
        self.was_ahead = true;
        self.offered_clock = Some(12);
        // Not with "Straight ahead, 2 steps." itself: one waiting item per class, it replaced
        // the walk it previews, and the user, told only "Then turn to 9 o'clock.", stood.
        if steps <= 2 && !self.told_next_turn && !set_off {
            if let Some(&after) = pts.get(self.target_waypoint + 1) {
                let turn = signed_angle_deg(to - from, after - to);
                if turn.abs() >= 30.0 {
                    self.told_next_turn = true;
                    // Progress, not description: it replaces the step count it comes with.
                    say.push(Say { phrase: Phrase::ThenTurn { clock: clock_hour(turn) }, class: SpeechClass::Progress });
                }
            }
        }
        if let Some(s) = self.obstacle_near_route(v, body, from, to) {
            say.push(s);
        } else if let Some(s) = self.unmapped_ahead(v, body, to) {
            say.push(s);
        }
        (say, req)
    }

    /// Most of the next metre and a half of the route has not been seen: say so once per leg.
    fn unmapped_ahead(&mut self, v: &View, body: Vec2, to: Vec2) -> Option<Say> {
        if self.told_unmapped_for == Some(self.target_waypoint) {
            return None;
        }
        let dir = (to - body).normalize_or_zero();
        let len_m = (to - body).length().min(UNMAPPED_LOOKAHEAD_M);
        if dir == Vec2::ZERO || len_m < 0.5 {
            return None;
        }
        let (mut unknown, mut total) = (0, 0);
        let mut along = 0.3;
        while along <= len_m {
            let p = body + dir * along;
            total += 1;
            let known = v.grid.cell_of(p.x, p.y).is_some_and(|(i, j)| v.grid.class_at(i, j) != CellClass::Unknown);
            unknown += (!known) as u32;
            along += CELL_M;
        }
        if total == 0 || (unknown as f32) < 0.5 * total as f32 {
            return None;
        }
        self.told_unmapped_for = Some(self.target_waypoint);
        Some(Say { phrase: Phrase::UnmappedAhead, class: SpeechClass::Description })
    }

    /// Body speed over the motion window (m/s at 60 Hz frames).
    fn body_speed_m_s(&self) -> f32 {
        self.body_velocity_m_s().length()
    }

    /// Body velocity over the motion window (zero until two frames apart in time).
    fn body_velocity_m_s(&self) -> Vec2 {
        match (self.body_history_m.front(), self.body_history_m.back()) {
            (Some((ta, a, _)), Some((tb, b, _))) if tb - ta > TIME_EPS_S => (*b - *a) / (tb - ta) as f32,
            _ => Vec2::ZERO,
        }
    }

    /// How fast the facing turns over the motion window (degrees a second, either way).
    fn turn_rate_deg_s(&self) -> f32 {
        match (self.body_history_m.front(), self.body_history_m.back()) {
            (Some((ta, _, a)), Some((tb, _, b))) if tb - ta > TIME_EPS_S => signed_angle_deg(*a, *b).abs() / (tb - ta) as f32,
            _ => 0.0,
        }
    }

    /// Body speed along `dir` over the motion window (m/s at 60 Hz frames).
    fn speed_along(&self, dir: Vec2) -> f32 {
        self.body_velocity_m_s().dot(dir)
    }

    /// The route changed. When it leaves the leg the user heard (something moved into it, or
    /// was just seen, or a corner was cut), by `REROUTE_DEG` or with its next waypoint farther
    /// than `OFF_ROUTE_M` from the leg's line (walking what they heard, the user would be off
    /// the new way before reaching it), that leg is no longer theirs to be judged against, and
    /// the new way is said as a direction, not as a correction ("Wrong way" or "Off the path"
    /// for walking what they were told). While the way they heard is no longer the engine's
    /// (from that change until a new one is said, `heard_leg`), a user walking it into an
    /// obstacle within `STOP_AHEAD_M` hears "Stop. Person right in front of you." first: a
    /// user still standing when the route changed, hearing the old way, then walks it (a
    /// person stepping in front of a user who had not started walking was otherwise walked
    /// into).
    fn rerouted(&mut self, v: &View, body: Vec2, new_to: Vec2) -> Option<Say> {
        let (from, to) = self.heard_leg?;
        let leg = (to - from).try_normalize()?;
        // A replan that keeps the waypoint being walked to is the same way (routes start under
        // the user's feet, so every replan is a new route): past a corner, the next waypoint is
        // far off the heard leg, and taking that for a new way forgot the corner's reference
        // while the user turned the wrong way there.
        // (Only while the leg is still the engine's: once forgotten, only the stop below is
        // left to judge, on every frame.)
        if self.leg.is_some() {
            let same_way = self.latest.is_some_and(|l| l.waypoint_m.distance(new_to) < SAME_WAYPOINT_M);
            let leaves = new_to.distance(body) > 0.0
                && (signed_angle_deg(leg, new_to - body).abs() >= REROUTE_DEG || distance_to_line_m(new_to, from, to) > OFF_ROUTE_M);
            if same_way || !leaves {
                return None;
            }
            self.forget_direction();
        }
        // Walking it, not a new way beside it (a user who heard the new way, or cut the corner
        // with the route, is not walking into what stands on the old one).
        let along_it = self.body_velocity_m_s().try_normalize().is_some_and(|d| signed_angle_deg(leg, d).abs() < WALKING_LEG_DEG);
        let walking_it = along_it && self.speed_along(leg) >= STOP_MIN_SPEED_M_S && distance_to_line_m(body, from, to) < OFF_ROUTE_M;
        if !walking_it {
            return None;
        }
        let p = self.newly_in_the_way(v, body, leg, to)?;
        // Stopped: what they walk next is the way said after this (again, if it was offered
        // already: "Stop" takes the place of what was waiting to be said).
        self.forget_direction();
        self.heard_leg = None;
        remember(&mut self.stopped_for, p);
        // Described now: not again as "ahead, keep left" while walking around it.
        remember(&mut self.described_obstacles, p);
        let label = label_towards(v, (p - v.position_m).normalize_or_zero());
        Some(Say { phrase: Phrase::StopObstacle { label }, class: SpeechClass::Safety })
    }

    /// The first obstacle on the leg `leg` (unit) ahead of `body`, within `STOP_AHEAD_M` and
    /// before `leg_to`, in the torso's corridor, not yet stopped for and not the target's own
    /// support (arrival says "Stop" there).
    fn newly_in_the_way(&self, v: &View, body: Vec2, leg: Vec2, leg_to: Vec2) -> Option<Vec2> {
        let look_m = STOP_AHEAD_M.min(body.distance(leg_to));
        let normal = Vec2::new(-leg.y, leg.x);
        let (p, _) = first_obstacle_beside(v.grid, body, leg, normal, look_m, STOP_CORRIDOR_M)?;
        let new = distance_to_box_m(p, v.target) >= TARGET_SUPPORT_M && !self.stopped_for.iter().any(|q| q.distance(p) < 0.5);
        new.then_some(p)
    }

    /// Tracking is back after a loss the user was told about ("Stand still"): they stood, and
    /// the relocalised pose may have moved under them, so the way is said again from here, as
    /// a new direction, on the next frame.
    pub fn resume_after_tracking_loss(&mut self) {
        self.forget_direction();
    }

    /// A new route replaces the direction the user was given: nothing said so far is theirs to
    /// be judged against.
    fn forget_direction(&mut self) {
        self.leg = None;
        self.reference = None;
        self.rebase_at_corner = None;
        self.offered_clock = None;
        self.turn_progress = None;
        self.turned_in = None;
        self.was_ahead = false;
        self.last_count = None;
        self.corrected_at_m = None;
    }

    /// Stopped facing the way toward `to` after hearing it, having walked less than
    /// `BLOCKED_WALKED_FRACTION` of the steps told (see `BLOCKED_STILL_S`): where the obstacle
    /// is felt (world x, z). Judged once per stop, and not again where the body stands and
    /// faces as it did when last felt blocked.
    fn felt_blocked(&mut self, v: &View, body: Vec2, angle_deg: f32, to: Vec2) -> Option<Vec2> {
        let (since_s, ..) = self.still_since?;
        let (told_s, heard_at_m, told_m) = self.walk_told?;
        let stood_s = v.t_s - since_s.max(v.act_from_s).max(told_s);
        if self.detour_pending || stood_s < BLOCKED_STILL_S - TIME_EPS_S || angle_deg.abs() > BLOCKED_FACING_DEG {
            return None;
        }
        let dir = (to - body).try_normalize()?;
        if (body - heard_at_m).dot(dir) >= BLOCKED_WALKED_FRACTION * told_m {
            return None;
        }
        // A user who has neither moved nor turned since the last detour was said has not tried
        // it: they hear the way again (`REPROMPT_S`), they are not walled in by felt discs.
        if self.felt_at.is_some_and(|at| stands_as(at, body, v.facing)) {
            return None;
        }
        self.felt_at = Some((body, v.facing));
        self.still_since = Some((v.t_s, body, v.facing));
        Some(body + dir * crate::engine::FELT_AHEAD_M)
    }

    /// The stage found no other way around what the user felt: the way stands as it was.
    pub fn cancel_detour(&mut self) {
        self.detour_pending = false;
    }

    /// Carried on past the corner just reached, along the old direction.
    fn past_the_turn(&mut self, v: &View, body: Vec2, clock: u8, angle_deg: f32) -> Option<Phrase> {
        let (corner, dir) = self.last_corner?;
        // Past a corner with the way on still ahead is no mistake (the route was re-planned).
        if self.overshoot_told_at.is_some() || angle_deg.abs() < 30.0 {
            return None;
        }
        let beyond_m = (body - corner).dot(dir);
        let heading_on = signed_angle_deg(dir, v.facing).abs() < 30.0;
        if beyond_m > OVERSHOOT_M && heading_on && self.speed_along(dir) > OVERSHOOT_MIN_SPEED_M_S {
            self.overshoot_told_at = Some(body);
            return Some(Phrase::PassedTurn { clock });
        }
        None
    }

    /// Turning on the spot, or walking, away from where the user should go.
    fn wrong_way(&mut self, body: Vec2, facing: Vec2, angle_deg: f32, to_go: Vec2, clock: u8) -> Option<(Phrase, f32)> {
        let r = self.reference?;
        let walked = body - r.at_m;
        let cooled_down = self.wrong_way_at_s.is_none_or(|t| self.now_s - t >= TURN_CORRECTION_COOLDOWN_S - TIME_EPS_S);
        // Short of the waypoint along the leg the user was sent along, the walk is judged
        // against that leg: the way to a waypoint a step or two off swings by tens of degrees
        // for a few centimetres aside, and in the closed loop "Wrong way" came a moment after
        // "1 more step" to users walking the leg 15 degrees off it.
        let way = match self.leg {
            Some((from, to)) if (body - from).dot((to - from).normalize_or_zero()) < from.distance(to) => to - from,
            _ => to_go,
        };
        // signed_angle_deg(way, walked) > 0: walked to the right of the way.
        let off_deg = signed_angle_deg(way, walked);
        let keeping_as_told = self.keep_side.is_some_and(|(side, at)| body.distance(at) <= KEEP_SIDE_WITHIN_M && (off_deg < 0.0) == (side == Side::Left));
        let limit_deg = WRONG_ANGLE_DEG + if keeping_as_told { KEEP_SIDE_SLACK_DEG } else { 0.0 };
        if walked.length() >= WRONG_WALK_M && off_deg.abs() > limit_deg && cooled_down {
            self.wrong_way_at_s = Some(self.now_s);
            return Some((Phrase::WrongWay { clock }, r.remaining_m));
        }
        // Further from the way than at best, by a turn of the body: a user walking on past a
        // waypoint a step aside sees its bearing swing by 25 degrees without turning at all
        // ("3 more steps", then "Wrong way" in the closed loop).
        let turned_away = angle_deg.abs() > r.best_abs_angle_deg + WRONG_TURN_DEG && signed_angle_deg(r.best_facing, facing).abs() >= WRONG_TURN_DEG;
        let either_way = r.said_behind || r.best_abs_angle_deg >= EITHER_WAY_DEG;
        if walked.length() < WRONG_WALK_M && r.best_abs_angle_deg > TURN_NEEDED_DEG && !either_way && turned_away && cooled_down {
            // Turning on the spot changes no route length: always a correction.
            self.wrong_way_at_s = Some(self.now_s);
            return Some((Phrase::WrongWay { clock }, f32::NEG_INFINITY));
        }
        None
    }

    /// An obstacle cell close beside the next two metres of the route, not yet described.
    fn obstacle_near_route(&mut self, v: &View, body: Vec2, from: Vec2, to: Vec2) -> Option<Say> {
        let dir = (to - from).normalize_or_zero();
        if dir == Vec2::ZERO {
            return None;
        }
        let half_width_m = body_radius_m(v.user_height_m) + OBSTACLE_NEAR_ROUTE_M;
        let normal = Vec2::new(-dir.y, dir.x);
        let len_m = (to - body).length().min(OBSTACLE_LOOKAHEAD_M);
        let (p, lateral_m) = first_obstacle_beside(v.grid, body, dir, normal, len_m, half_width_m)?;
        if self.described_obstacles.iter().any(|q| q.distance(p) < 1.0) {
            return None;
        }
        remember(&mut self.described_obstacles, p);
        let bearing = (p - v.position_m).normalize_or_zero();
        let label = label_towards(v, bearing);
        // signed_angle_deg > 0 is to the user's right: an obstacle there means keep left.
        let on_right = signed_angle_deg(dir, normal * lateral_m.signum()) > 0.0;
        let keep = if on_right { Side::Left } else { Side::Right };
        Some(Say { phrase: Phrase::ObstacleAhead { label, keep }, class: SpeechClass::Description })
    }
}

/// Keep `p` among the obstacles already spoken of, forgetting the oldest beyond
/// `MAX_DESCRIBED_OBSTACLES` (both lists are bounded however long the walk).
fn remember(list: &mut Vec<Vec2>, p: Vec2) {
    if list.len() >= MAX_DESCRIBED_OBSTACLES {
        list.remove(0);
    }
    list.push(p);
}

/// Whether a body at `body_m` facing `facing` stands as it did at `at` (where, facing): moved
/// at most `STILL_M`, turned at most `STILL_TURN_DEG`.
fn stands_as(at: (Vec2, Vec2), body_m: Vec2, facing: Vec2) -> bool {
    !(at.0.distance(body_m) > STILL_M || signed_angle_deg(at.1, facing).abs() > STILL_TURN_DEG)
}

/// Distance from `p` to the ray from `a` through `b` (beyond `b` the line goes on: walking past
/// the waypoint is an overshoot, judged elsewhere, not leaving the route).
fn distance_to_line_m(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = (b - a).normalize_or_zero();
    if ab == Vec2::ZERO {
        return p.distance(a);
    }
    let t = (p - a).dot(ab).max(0.0);
    p.distance(a + ab * t)
}

/// The label of the detection (other than the target) whose box holds `bearing`, or whose
/// centre is within 10 degrees of it; of several, the one it is most central in (a person
/// standing in front of a chair is the person).
fn label_towards(v: &View, bearing: Vec2) -> Option<String> {
    v.labelled_bearings
        .iter()
        .filter(|l| l.label != v.object)
        .map(|l| (l, signed_angle_deg(l.bearing, bearing).abs() / l.half_width_deg.max(10.0)))
        .filter(|(_, off)| *off < 1.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(l, _)| l.label.clone())
}

/// The nearest obstacle cell in a corridor ahead: (its position, its signed lateral offset).
fn first_obstacle_beside(grid: &TraversabilityGrid, from: Vec2, dir: Vec2, normal: Vec2, len_m: f32, half_width_m: f32) -> Option<(Vec2, f32)> {
    let mut along = 0.3;
    while along <= len_m {
        let mut lateral = -half_width_m;
        while lateral <= half_width_m {
            let p = from + dir * along + normal * lateral;
            if let Some((i, j)) = grid.cell_of(p.x, p.y) {
                if grid.class_at(i, j) == CellClass::Obstacle {
                    return Some((p, lateral));
                }
            }
            lateral += CELL_M;
        }
        along += 2.0 * CELL_M;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 x 6 m grid of free floor (or unknown), with obstacle cells in `blocked` (world x, z boxes).
    pub(super) fn grid(unknown: bool, blocked: &[(f32, f32, f32, f32)]) -> TraversabilityGrid {
        let n = 120u32;
        let mut classes = vec![if unknown { CellClass::Unknown } else { CellClass::Free }; (n * n) as usize];
        for j in 0..n {
            for i in 0..n {
                let (x, z) = ((i as f32 + 0.5) * CELL_M, (j as f32 + 0.5) * CELL_M);
                if blocked.iter().any(|&(x0, z0, x1, z1)| x >= x0 && x <= x1 && z >= z0 && z <= z1) {
                    classes[(j * n + i) as usize] = CellClass::Obstacle;
                }
            }
        }
        TraversabilityGrid::from_classes((0, 0), n, n, classes).unwrap_or_default()
    }

    fn target() -> TargetBox {
        TargetBox { label: "cup".into(), min_m: [3.0, 0.8, 0.5], max_m: [3.1, 0.9, 0.6] }
    }

    /// Walk north (-z) along x = 3 from z = 5 at 0.5 m/s, 60 frames a second, until `until_z`.
    fn walk_north(guide: &mut WalkGuide, grid: &TraversabilityGrid, until_z: f32) -> Vec<Say> {
        let route = Route { waypoints_m: vec![[3.0, 5.0], [3.0, 1.2]], length_m: 3.8, reaches_target: true, end_to_target_m: 0.6 };
        let (t, facing) = (target(), Vec2::new(0.0, -1.0));
        let mut said = Vec::new();
        let mut z = 5.0;
        while z > until_z {
            // The camera is 12 cm ahead of the body.
            let position_m = Vec2::new(3.0, z - CHEST_FORWARD_M);
            let v = View {
                t_s: (5.0 - z) as f64 / 0.5,
                position_m,
                facing,
                route: &route,
                route_serial: 1,
                target: &t,
                object: "cup",
                grid,
                user_height_m: 1.7,
                labelled_bearings: &[],
                act_from_s: 0.0,
            };
            let (mut s, _) = guide.update(&v);
            for item in &s {
                guide.on_spoken(&item.phrase);
            }
            said.append(&mut s);
            z -= 0.5 / 60.0;
        }
        said
    }

    /// Everything said to a user standing at (3, 5) whose facing (degrees clockwise from north,
    /// the way to go) is `yaw(t)`, for `seconds` at 60 frames a second.
    fn standing(guide: &mut WalkGuide, seconds: f32, yaw: impl Fn(f32) -> f32) -> Vec<Phrase> {
        standing_heard(guide, seconds, 0.0, yaw)
    }

    /// As `standing`, the user able to act on what was said from `act_from_s`.
    fn standing_heard(guide: &mut WalkGuide, seconds: f32, act_from_s: f64, yaw: impl Fn(f32) -> f32) -> Vec<Phrase> {
        let route = Route { waypoints_m: vec![[3.0, 5.0], [3.0, 1.2]], length_m: 3.8, reaches_target: true, end_to_target_m: 0.6 };
        let (t, g) = (target(), grid(false, &[]));
        let mut said = Vec::new();
        for k in 0..(seconds * 60.0) as u32 {
            let r = yaw(k as f32 / 60.0).to_radians();
            let facing = Vec2::new(r.sin(), -r.cos());
            let position_m = Vec2::new(3.0, 5.0) + facing * CHEST_FORWARD_M;
            let v = View {
                t_s: k as f64 / 60.0,
                position_m,
                facing,
                route: &route,
                route_serial: 1,
                target: &t,
                object: "cup",
                grid: &g,
                user_height_m: 1.7,
                labelled_bearings: &[],
                act_from_s,
            };
            for item in guide.update(&v).0 {
                guide.on_spoken(&item.phrase);
                said.push(item.phrase);
            }
        }
        said
    }

    #[test]
    fn a_turn_is_not_judged_stalled_before_the_user_could_start_it() {
        // Facing east: "Turn to 9 o'clock". While it is said and the user reacts (until 3.5 s)
        // they sway 20 degrees to the right, which makes the way 8 o'clock; then they turn left
        // onto it at 60 degrees a second.
        let yaw = |t: f32| {
            if t < 3.5 {
                90.0 + 20.0 * (t / 3.5)
            } else {
                (110.0 - 60.0 * (t - 3.5)).max(5.0)
            }
        };
        let mut guide = WalkGuide::new(1.7);
        let said = standing_heard(&mut guide, 8.0, 3.5, yaw);
        let turns: Vec<&Phrase> = said.iter().filter(|p| matches!(p, Phrase::TurnAndWalk { .. })).collect();
        assert!(matches!(turns.as_slice(), [Phrase::TurnAndWalk { clock: 9, .. }]), "one instruction, not one per hour the sway passed: {said:?}");
        // Judged from when it was said, the sway read as a stalled turn and was re-instructed.
        let mut guide = WalkGuide::new(1.7);
        let said = standing_heard(&mut guide, 8.0, 0.0, yaw);
        assert!(said.iter().filter(|p| matches!(p, Phrase::TurnAndWalk { .. })).count() >= 2, "{said:?}");
    }

    #[test]
    fn a_turn_swinging_far_past_the_way_is_corrected_once_it_has_settled() {
        // Facing east: "Turn to 9 o'clock". Heard out after 2 s, the user turns left at 60
        // degrees a second and swings on to 60 degrees past north, where they stop (at 4.5 s).
        let mut guide = WalkGuide::new(1.7);
        let said = standing(&mut guide, 8.0, |t| (90.0 - 60.0 * (t - 2.0).max(0.0)).max(-60.0));
        let turns: Vec<&Phrase> = said.iter().filter(|p| matches!(p, Phrase::TurnAndWalk { .. })).collect();
        // The correction counts from where the swing ended (the way is 60 degrees right), not
        // from where it was when the way was passed (an hour said then is an hour short).
        assert!(matches!(turns.as_slice(), [Phrase::TurnAndWalk { clock: 9, .. }, Phrase::TurnAndWalk { clock: 2, .. }]), "{said:?}");
    }

    #[test]
    fn a_turn_that_ends_past_the_way_by_the_usual_over_rotation_is_walked() {
        // Facing east: "Turn to 9 o'clock". Heard out after 2 s, the user turns left at 60
        // degrees a second and stops 22 degrees past north (17 is the mean over-rotation).
        let mut guide = WalkGuide::new(1.7);
        let said = standing(&mut guide, 8.0, |t| (90.0 - 60.0 * (t - 2.0).max(0.0)).max(-22.0));
        assert!(matches!(said.first(), Some(Phrase::TurnAndWalk { clock: 9, .. })), "{said:?}");
        assert!(!said.iter().skip(1).any(|p| matches!(p, Phrase::TurnAndWalk { .. })), "no turn back for an overshoot: {said:?}");
        // Not turned in as asked: already facing 25 degrees off, the user is told to turn.
        let mut guide = WalkGuide::new(1.7);
        let said = standing(&mut guide, 2.0, |_| -25.0);
        assert!(matches!(said.first(), Some(Phrase::TurnAndWalk { clock: 1, .. })), "{said:?}");
        // Far past (40 degrees): corrected.
        let mut guide = WalkGuide::new(1.7);
        let said = standing(&mut guide, 8.0, |t| (90.0 - 60.0 * (t - 2.0).max(0.0)).max(-40.0));
        assert!(said.iter().skip(1).any(|p| matches!(p, Phrase::TurnAndWalk { clock: 1, .. } | Phrase::WrongWay { .. })), "{said:?}");
    }

    #[test]
    fn a_leg_through_unmapped_floor_is_announced_once() {
        let mut guide = WalkGuide::new(1.7);
        let said = walk_north(&mut guide, &grid(true, &[]), 2.0);
        assert_eq!(said.iter().filter(|s| s.phrase == Phrase::UnmappedAhead).count(), 1, "{said:?}");
        let mut guide = WalkGuide::new(1.7);
        let said = walk_north(&mut guide, &grid(false, &[]), 2.0);
        assert!(!said.iter().any(|s| s.phrase == Phrase::UnmappedAhead), "{said:?}");
    }
}

#[cfg(test)]
mod reroute_tests {
    use super::*;

    /// Walk north along x = 3 from z = 5 at 0.5 m/s; at 2 s the route turns east (serial 2),
    /// with `blocked` obstacle cells appearing then. Everything said from then on.
    fn rerouted_walk(blocked: &[(f32, f32, f32, f32)]) -> Vec<Phrase> {
        let target = TargetBox { label: "cup".into(), min_m: [5.0, 0.8, 1.0], max_m: [5.1, 0.9, 1.1] };
        let north = Route { waypoints_m: vec![[3.0, 5.0], [3.0, 1.0], [5.0, 1.0]], length_m: 6.0, reaches_target: true, end_to_target_m: 0.5 };
        let mut guide = WalkGuide::new(1.7);
        let (clear, after) = (super::tests::grid(false, &[]), super::tests::grid(false, blocked));
        let mut said = Vec::new();
        for k in 0..180 {
            let t_s = k as f64 / 60.0;
            let z = 5.0 - 0.5 * t_s as f32;
            let changed = t_s >= 2.0;
            let east = Route { waypoints_m: vec![[3.0, z], [5.0, z], [5.0, 1.0]], length_m: 6.0, reaches_target: true, end_to_target_m: 0.5 };
            let v = View {
                t_s,
                position_m: Vec2::new(3.0, z - CHEST_FORWARD_M),
                facing: Vec2::new(0.0, -1.0),
                route: if changed { &east } else { &north },
                route_serial: if changed { 2 } else { 1 },
                target: &target,
                object: "cup",
                grid: if changed { &after } else { &clear },
                user_height_m: 1.7,
                labelled_bearings: &[],
                act_from_s: 0.0,
            };
            for s in guide.update(&v).0 {
                guide.on_spoken(&s.phrase);
                if changed {
                    said.push(s.phrase);
                }
            }
        }
        said
    }

    #[test]
    fn a_route_that_changes_under_the_user_is_a_new_direction_not_a_correction() {
        let said = rerouted_walk(&[]);
        // First the new way. (This user walks on north for a second after hearing it, and is
        // then rightly told "Wrong way".)
        assert!(matches!(said.first(), Some(Phrase::TurnAndWalk { clock: 3, .. })), "{said:?}");
        assert!(!said.iter().any(|p| matches!(p, Phrase::OffRoute { .. } | Phrase::StopObstacle { .. })), "{said:?}");
    }

    #[test]
    fn something_moving_into_the_leg_being_walked_stops_the_user_first() {
        // A person 1 m ahead on the old leg (the user is at z = 4 at 2 s).
        let said = rerouted_walk(&[(2.8, 2.9, 3.2, 3.1)]);
        assert!(matches!(said.first(), Some(Phrase::StopObstacle { .. })), "{said:?}");
        assert!(said.iter().any(|p| matches!(p, Phrase::TurnAndWalk { .. })), "then the new way: {said:?}");
        assert_eq!(said.iter().filter(|p| matches!(p, Phrase::StopObstacle { .. })).count(), 1, "{said:?}");
    }

    /// Everything said on `route` to a user whose body (x, z) and facing (degrees clockwise
    /// from north) are `pose(t_s)` at 60 frames a second for `seconds`.
    fn said_along(route: &Route, grid: &TraversabilityGrid, target: &TargetBox, seconds: f64, pose: impl Fn(f64) -> (Vec2, f32)) -> Vec<Phrase> {
        said_on(seconds, (0.0, 0.0), target, pose, |_, _| (route.clone(), 1, grid)).into_iter().map(|(_, p)| p).collect()
    }

    /// Degrees clockwise from north (-z) as a unit (x, z) direction.
    fn heading(deg: f32) -> Vec2 {
        let r = deg.to_radians();
        Vec2::new(r.sin(), -r.cos())
    }

    /// Everything said to a user at (3, 5) on the route north who stands facing it for 3 s and
    /// then walks `walk_m` at 0.5 m/s heading `deg` (clockwise from north), on `grid`.
    fn stand_then_walk(grid: &TraversabilityGrid, deg: f32, walk_m: f32) -> Vec<Phrase> {
        let route = Route { waypoints_m: vec![[3.0, 5.0], [3.0, 1.2]], length_m: 3.8, reaches_target: true, end_to_target_m: 0.6 };
        let target = TargetBox { label: "cup".into(), min_m: [3.0, 0.8, 0.5], max_m: [3.1, 0.9, 0.6] };
        said_along(&route, grid, &target, 3.0 + (walk_m / 0.5) as f64, |t_s| {
            let walked_m = (0.5 * (t_s as f32 - 3.0)).max(0.0);
            (Vec2::new(3.0, 5.0) + heading(deg) * walked_m, if t_s < 3.0 { 0.0 } else { deg })
        })
    }

    #[test]
    fn a_walk_a_little_off_a_waypoint_a_step_ahead_is_not_the_wrong_way() {
        // Two steps north, then east, to a user facing east: "Turn to 9 o'clock. Walk 2
        // steps." They turn 65 degrees of the 90 and walk. Near the waypoint the way to it
        // swings past 50 degrees from their heading (at 0.6 m walked; they pass it 0.45 m
        // aside at 0.8 m), though they walk the leg they were told 25 degrees off.
        let route = Route { waypoints_m: vec![[3.0, 5.0], [3.0, 4.0], [5.0, 4.0]], length_m: 3.0, reaches_target: true, end_to_target_m: 0.6 };
        let (target, open) = (TargetBox { label: "cup".into(), min_m: [5.5, 0.8, 3.9], max_m: [5.6, 0.9, 4.0] }, super::tests::grid(false, &[]));
        // Listening for 3 s facing east, turning for 1 s, then walking at 0.5 m/s.
        let said = |heading_deg: f32| {
            said_along(&route, &open, &target, 5.5, |t_s| {
                let yaw = 90.0 + (heading_deg - 90.0) * ((t_s - 3.0) as f32).clamp(0.0, 1.0);
                (Vec2::new(3.0, 5.0) + heading(heading_deg) * (0.5 * (t_s as f32 - 4.0)).max(0.0), yaw)
            })
        };
        let wrong = |p: &[Phrase]| p.iter().any(|p| matches!(p, Phrase::WrongWay { .. }));
        let s = said(25.0);
        assert!(matches!(s.first(), Some(Phrase::TurnAndWalk { clock: 9, .. })), "{s:?}");
        assert!(!wrong(&s), "{s:?}");
        // Walking off 60 degrees the other way from the leg told is the wrong way.
        let s = said(-60.0);
        assert!(wrong(&s), "{s:?}");
    }

    #[test]
    fn a_way_behind_the_user_may_be_turned_to_either_way() {
        // Facing north at (3, 2); the way goes 3 m south and half a metre east: 170 degrees to
        // the right, "Turn to 6 o'clock". After 3 s listening the user turns left, the long
        // way round, at 60 degrees a second.
        let open = super::tests::grid(false, &[]);
        let said = |end: [f32; 2]| {
            let route = Route { waypoints_m: vec![[3.0, 2.0], end], length_m: 3.0, reaches_target: true, end_to_target_m: 0.6 };
            let target = TargetBox { label: "cup".into(), min_m: [end[0] - 0.05, 0.8, end[1] + 0.55], max_m: [end[0] + 0.05, 0.9, end[1] + 0.65] };
            said_along(&route, &open, &target, 4.0, |t_s| (Vec2::new(3.0, 2.0), -60.0 * (t_s as f32 - 3.0).max(0.0)))
        };
        let wrong = |p: &[Phrase]| p.iter().any(|p| matches!(p, Phrase::WrongWay { .. }));
        let behind = said([3.5, 5.0]);
        assert!(matches!(behind.first(), Some(Phrase::TurnAndWalk { clock: 6, .. })), "{behind:?}");
        assert!(!wrong(&behind), "{behind:?}");
        // Heard as 6 o'clock, a way the end of the user's last turn brings round to 152
        // degrees (they were still turning right, 20 degrees, as it was said) is still behind
        // them: turning back left is the long way round, not the wrong way.
        let route = Route { waypoints_m: vec![[3.0, 2.0], [3.42, 5.0]], length_m: 3.0, reaches_target: true, end_to_target_m: 0.6 };
        let target = TargetBox { label: "cup".into(), min_m: [3.37, 0.8, 5.55], max_m: [3.47, 0.9, 5.65] };
        let late_turn = said_along(&route, &open, &target, 5.0, |t_s| {
            let yaw = if t_s < 1.0 { 0.0 } else if t_s < 2.0 { 20.0 * (t_s as f32 - 1.0) } else { 20.0 - 60.0 * (t_s as f32 - 2.5).max(0.0) };
            (Vec2::new(3.0, 2.0), yaw)
        });
        assert!(matches!(late_turn.first(), Some(Phrase::TurnAndWalk { clock: 6, .. })), "{late_turn:?}");
        assert!(!wrong(&late_turn), "{late_turn:?}");
        // A way at 5 o'clock (140 degrees right) is turned to on the right: turning left is
        // the wrong way.
        let right_back = said([4.93, 4.3]);
        assert!(matches!(right_back.first(), Some(Phrase::TurnAndWalk { clock: 5, .. })), "{right_back:?}");
        assert!(wrong(&right_back), "{right_back:?}");
    }

    #[test]
    fn a_short_leg_is_said_before_the_turn_after_it() {
        // Facing north at (3, 5), the corner 0.8 m ahead, then east: "Straight ahead, 1 step."
        // and "Then turn to 3 o'clock.", never in the same frame (one waiting item per class:
        // the second would replace the first, and the user would not know to walk).
        let open = super::tests::grid(false, &[]);
        let way = route(&[[3.0, 5.0], [3.0, 4.2], [5.0, 4.2]]);
        let target = TargetBox { label: "cup".into(), min_m: [5.5, 0.8, 4.15], max_m: [5.6, 0.9, 4.25] };
        let said = said_on(2.0, (0.0, 0.0), &target, |_| (Vec2::new(3.0, 5.0), 0.0), |_, _| (way.clone(), 1, &open));
        let at = |f: &dyn Fn(&Phrase) -> bool| said.iter().find(|(_, p)| f(p)).map(|(t, _)| *t);
        let walk = at(&|p| matches!(p, Phrase::WalkAhead { steps: 1 }));
        let then = at(&|p| matches!(p, Phrase::ThenTurn { clock: 3 }));
        assert!(matches!((walk, then), (Some(w), Some(t)) if t > w), "{said:?}");
    }

    #[test]
    fn the_turn_asked_with_found_is_not_asked_again_as_the_user_makes_it() {
        // At (3, 5) facing north; the way round starts at 4 o'clock (south-east). "Found ...
        // To go round, turn to 4 o'clock." The user reacts after 1.5 s and turns right at 60
        // degrees a second until facing it (123 degrees).
        let open = super::tests::grid(false, &[]);
        let way = route(&[[3.0, 5.0], [4.5, 5.95], [5.0, 4.0]]);
        let target = TargetBox { label: "cup".into(), min_m: [4.9, 0.8, 3.4], max_m: [5.0, 0.9, 3.5] };
        let pose = |t_s: f64| (Vec2::new(3.0, 5.0), (60.0 * (t_s as f32 - 1.5)).clamp(0.0, 123.0));
        let found = Phrase::Found { object: "cup".into(), support: crate::phrase::Support::Unknown, clock: 10, steps: 3, certain: true, way: Some(4) };
        let said: Vec<Phrase> = said_after(Some(&found), 6.0, (0.0, 0.0), &target, pose, |_, _| (way.clone(), 1, &open)).into_iter().map(|(_, p)| p).collect();
        assert!(!said.iter().any(|p| matches!(p, Phrase::TurnAndWalk { .. } | Phrase::TurnTo { .. })), "{said:?}");
        assert!(matches!(said.first(), Some(Phrase::WalkAhead { .. })), "once facing it, the steps: {said:?}");
        // So with the object itself at 4 o'clock and the way there.
        let at_4 = Phrase::Found { object: "cup".into(), support: crate::phrase::Support::Unknown, clock: 4, steps: 3, certain: true, way: None };
        let said: Vec<Phrase> = said_after(Some(&at_4), 6.0, (0.0, 0.0), &target, pose, |_, _| (way.clone(), 1, &open)).into_iter().map(|(_, p)| p).collect();
        assert!(matches!(said.first(), Some(Phrase::WalkAhead { .. })), "{said:?}");
        // With the object at 1 o'clock and the way at 4 (not said), or nothing heard, the
        // guide asks for the turn.
        let at_1 = Phrase::Found { object: "cup".into(), support: crate::phrase::Support::Unknown, clock: 1, steps: 3, certain: true, way: None };
        for heard in [Some(&at_1), None] {
            let unasked: Vec<Phrase> = said_after(heard, 6.0, (0.0, 0.0), &target, pose, |_, _| (way.clone(), 1, &open)).into_iter().map(|(_, p)| p).collect();
            assert!(matches!(unasked.first(), Some(Phrase::TurnAndWalk { clock: 4, .. })), "{unasked:?}");
        }
    }

    #[test]
    fn a_user_told_to_keep_left_who_steps_left_is_not_told_the_wrong_way() {
        // A chair's corner 0.3-0.5 m right of the way, 1.1-1.4 m ahead: "keep left". The user
        // steps off 60 degrees to the left (the over-rotation of a turn and the shift).
        let chair = super::tests::grid(false, &[(3.3, 3.6, 3.5, 3.9)]);
        let wrong = |said: &[Phrase]| said.iter().any(|p| matches!(p, Phrase::WrongWay { .. }));
        let said = stand_then_walk(&chair, -60.0, 0.6);
        assert!(said.iter().any(|p| matches!(p, Phrase::ObstacleAhead { keep: Side::Left, .. })), "{said:?}");
        assert!(!wrong(&said), "{said:?}");
        // The same steps without the chair, or toward it, are the wrong way.
        let said = stand_then_walk(&super::tests::grid(false, &[]), -60.0, 0.6);
        assert!(wrong(&said), "{said:?}");
        let said = stand_then_walk(&chair, 60.0, 0.6);
        assert!(wrong(&said), "{said:?}");
    }

    /// Everything said at 60 frames a second for `seconds` to a user whose body (x, z) and
    /// facing (degrees clockwise from north) are `pose(t_s)`, with the route, its serial and
    /// the map of `world(t_s, body)`: when each phrase was said. It is heard then, or at the
    /// end of `busy_s` when said within it (the sentence before it is still being spoken), a
    /// safety stop always at once.
    fn said_on<'a>(
        seconds: f64,
        busy_s: (f64, f64),
        target: &TargetBox,
        pose: impl Fn(f64) -> (Vec2, f32),
        world: impl Fn(f64, Vec2) -> (Route, u64, &'a TraversabilityGrid),
    ) -> Vec<(f64, Phrase)> {
        said_after(None, seconds, busy_s, target, pose, world)
    }

    /// As `said_on`, with `heard` said (by the engine, not this guide) before the first frame.
    fn said_after<'a>(
        heard: Option<&Phrase>,
        seconds: f64,
        busy_s: (f64, f64),
        target: &TargetBox,
        pose: impl Fn(f64) -> (Vec2, f32),
        world: impl Fn(f64, Vec2) -> (Route, u64, &'a TraversabilityGrid),
    ) -> Vec<(f64, Phrase)> {
        let mut guide = WalkGuide::new(1.7);
        if let Some(p) = heard {
            guide.on_spoken(p);
        }
        let (mut said, mut queued) = (Vec::new(), Vec::new());
        for k in 0..(seconds * 60.0) as u32 {
            let t_s = k as f64 / 60.0;
            let (body, yaw_deg) = pose(t_s);
            let facing = heading(yaw_deg);
            let (route, route_serial, grid) = world(t_s, body);
            let v = View {
                t_s,
                position_m: body + facing * CHEST_FORWARD_M,
                facing,
                route: &route,
                route_serial,
                target,
                object: "cup",
                grid,
                user_height_m: 1.7,
                labelled_bearings: &[],
                act_from_s: 0.0,
            };
            for item in guide.update(&v).0 {
                said.push((t_s, item.phrase.clone()));
                if t_s >= busy_s.0 && t_s < busy_s.1 && item.class != SpeechClass::Safety {
                    queued.push(item.phrase);
                } else {
                    guide.on_spoken(&item.phrase);
                }
            }
            if t_s >= busy_s.1 {
                for phrase in queued.drain(..) {
                    guide.on_spoken(&phrase);
                }
            }
        }
        said
    }

    fn route(waypoints_m: &[[f32; 2]]) -> Route {
        let length_m = waypoints_m.windows(2).map(|w| Vec2::from_array(w[0]).distance(Vec2::from_array(w[1]))).sum();
        Route { waypoints_m: waypoints_m.to_vec(), length_m, reaches_target: true, end_to_target_m: 0.5 }
    }

    #[test]
    fn a_person_stepping_into_the_way_heard_is_said_once_the_user_walks_it_though_the_route_changed_before() {
        // Told "Straight ahead" from (3, 5) to the north; at 2 s, while that is still being
        // said, a person steps in 1.5 m ahead and the route goes round them to the east. The
        // new way waits behind the sentence (until 4 s); at 3 s the user starts walking what
        // they heard, north, toward the person, and the route is replanned (the same way
        // round) every half second.
        let target = TargetBox { label: "cup".into(), min_m: [3.0, 0.8, 0.5], max_m: [3.1, 0.9, 0.6] };
        let (clear, person) = (super::tests::grid(false, &[]), super::tests::grid(false, &[(2.8, 3.4, 3.2, 3.6)]));
        let walker = |walks: bool| {
            move |t_s: f64| {
                let walked_m = if walks { (0.5 * (t_s as f32 - 3.0)).max(0.0) } else { 0.0 };
                (Vec2::new(3.0, 5.0 - walked_m), 0.0)
            }
        };
        let said = |walks: bool| {
            said_on(4.2, (2.0, 4.0), &target, walker(walks), |t_s, body| {
                let at = body.to_array();
                if t_s < 2.0 {
                    (route(&[at, [3.0, 0.6]]), 1, &clear)
                } else {
                    (route(&[at, [4.0, 4.0], [4.0, 2.5], [3.05, 0.6]]), 2 + (t_s * 2.0) as u64, &person)
                }
            })
        };
        let stops = |s: &[(f64, Phrase)]| s.iter().filter(|(_, p)| matches!(p, Phrase::StopObstacle { .. })).map(|(t, _)| *t).collect::<Vec<_>>();
        let s = said(true);
        let stop = stops(&s);
        assert_eq!(stop.len(), 1, "{s:?}");
        // At least 1 m short of the person (z = 4.6, 3.8 s).
        assert!(stop[0] <= 3.8, "{s:?}");
        assert!(s.iter().any(|(t, p)| *t >= stop[0] && matches!(p, Phrase::TurnAndWalk { .. })), "then the new way: {s:?}");
        // The user who stays where they stand is told the new way, not stopped.
        let s = said(false);
        assert!(stops(&s).is_empty(), "{s:?}");
        assert!(s.iter().any(|(t, p)| *t >= 2.0 && matches!(p, Phrase::TurnAndWalk { .. })), "{s:?}");
    }

    #[test]
    fn a_replan_through_the_corner_just_reached_still_judges_the_turn_there() {
        // North from (3, 5) to a corner at (3, 3), then east ("Then turn to 3 o'clock" is said
        // on the way). The corner is reached (0.45 m) at 3.1 s, while other speech holds what
        // is said there; the route is replanned at 3.15 s, still through it, while the user
        // walks on to stop short of it at 3.25 s and turn left, the wrong way, at 60 degrees a
        // second.
        let target = TargetBox { label: "cup".into(), min_m: [5.5, 0.8, 2.9], max_m: [5.6, 0.9, 3.0] };
        let open = super::tests::grid(false, &[]);
        let s = said_on(5.0, (3.0, 6.0), &target, |t_s| {
            let z = 5.0 - 0.5 * (t_s as f32).min(3.25);
            (Vec2::new(3.0, z), -60.0 * ((t_s - 3.25) as f32).clamp(0.0, 1.5))
        }, |t_s, body| (route(&[body.to_array(), [3.0, 3.0], [5.0, 3.0]]), if t_s < 3.15 { 1 } else { 2 }, &open));
        let wrong = s.iter().find(|(_, p)| matches!(p, Phrase::WrongWay { .. })).map(|(t, _)| *t);
        assert!(wrong.is_some_and(|t| t > 3.25 && t < 4.75), "the wrong turn at the corner is corrected during it: {s:?}");
    }

    #[test]
    fn the_way_swinging_as_a_user_walks_past_a_waypoint_a_step_aside_is_no_turn_away() {
        // "1 more step" heard at (3, 5) facing north, the waypoint 0.3 m to the right and 0.65
        // m ahead (25 degrees). Walking on 23 cm without turning, its bearing is 35 degrees: the
        // way swung, the user did not turn away. Turning 20 degrees to the left where they
        // stood is turning away.
        let waypoint = Vec2::new(3.3, 4.35);
        let judged = |body: Vec2, facing_deg: f32| {
            let mut guide = WalkGuide::new(1.7);
            let heard_at = Vec2::new(3.0, 5.0);
            let best = signed_angle_deg(heading(0.0), waypoint - heard_at).abs();
            guide.reference = Some(Reference { at_m: heard_at, waypoint_m: waypoint, best_abs_angle_deg: best, best_facing: heading(0.0), remaining_m: 1.0, said_behind: false });
            let facing = heading(facing_deg);
            let angle = signed_angle_deg(facing, waypoint - body);
            guide.wrong_way(body, facing, angle, waypoint - body, clock_hour(angle)).map(|(p, _)| p)
        };
        assert_eq!(judged(Vec2::new(3.0, 4.77), 0.0), None);
        assert!(matches!(judged(Vec2::new(3.0, 5.0), -20.0), Some(Phrase::WrongWay { .. })));
    }
}
