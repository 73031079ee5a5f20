//! The scripted walk: stand still while tracking initialises, scan by turning slowly on the spot,
//! walk the planned route (turning on the spot at each corner), face the target, lean / crouch
//! and reach the right hand to it, hold. Open loop: it ignores what the engine says.

use glam::{Quat, Vec2, Vec3};

use serde::Serialize;

use super::body::{Activity, ArmState, BodyModel, BodyState, Walker};
use super::geometry::{direction_of_yaw, smoothstep, wrap_angle, yaw_of_direction};
use super::options::{Overshoot, WalkOptions, WrongTurn};
use super::room::{Room, Target};
use super::route::{plan_route, polyline_clearance_m, Route, RouteError, RouteOptions};
use crate::input::Intrinsics;
use crate::rng::Rng;

/// Reach timeline (seconds into the reach): the hand leaves the hip, arrives in front of the
/// target, closes onto it.
const REACH_LIFT_START_S: f64 = 0.3;
const REACH_PRE_GRASP_S: f64 = 1.8;
const REACH_TOUCH_S: f64 = 2.6;
/// Leaning / crouching takes this long from the start of the reach.
const REACH_BEND_S: f64 = 1.2;
/// The hand stops this far short of the target (along the approach) before closing in.
const PRE_GRASP_BACKOFF_M: f32 = 0.12;
/// A heading more than this far off the route is off the route (deviation ground truth).
pub const DEVIATION_HEADING_DEG: f32 = 15.0;
/// Back within this distance of the corner counts as back at it.
pub const BACK_AT_CORNER_M: f32 = 0.05;
/// Segments shorter than this are not walked (and their corners carry no deviation).
const MIN_SEGMENT_M: f32 = 0.02;

/// Trapezoidal motion profile over a distance (metres or radians).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Profile {
    dist: f64,
    peak: f64,
    accel: f64,
    t_acc: f64,
    dur: f64,
}

impl Profile {
    fn new(dist: f64, vmax: f64, accel: f64) -> Profile {
        let dist = dist.abs();
        let d_acc = vmax * vmax / (2.0 * accel);
        if dist >= 2.0 * d_acc {
            let t_acc = vmax / accel;
            Profile { dist, peak: vmax, accel, t_acc, dur: 2.0 * t_acc + (dist - 2.0 * d_acc) / vmax }
        } else {
            let peak = (dist * accel).sqrt();
            let t_acc = peak / accel;
            Profile { dist, peak, accel, t_acc, dur: 2.0 * t_acc }
        }
    }

    /// Distance covered and speed at time `t` into the motion.
    fn at(&self, t: f64) -> (f64, f64) {
        let t = t.clamp(0.0, self.dur);
        let d_acc = 0.5 * self.accel * self.t_acc * self.t_acc;
        if t < self.t_acc {
            (0.5 * self.accel * t * t, self.accel * t)
        } else if t <= self.dur - self.t_acc {
            (d_acc + self.peak * (t - self.t_acc), self.peak)
        } else {
            let r = self.dur - t;
            (self.dist - 0.5 * self.accel * r * r, self.accel * r)
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Stand,
    Turn { delta_rad: f64, profile: Profile, scanning: bool },
    Walk { to: Vec2, profile: Profile },
    Reach,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Action {
    start_s: f64,
    dur_s: f64,
    motion: Motion,
    position: Vec2,
    yaw: f32,
    progress: f32,
}

/// How the body ends up for the grasp, decided once at planning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachPlan {
    pub stance_m: Vec2,
    pub yaw_rad: f32,
    pub lean_rad: f32,
    pub crouch_m: f32,
    pub palm_goal_m: Vec3,
    pub pre_grasp_m: Vec3,
    pub approach: Vec3,
}

/// Which deliberate deviation (`walk.wrong_turn`, `walk.overshoot`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviationKind {
    WrongTurn,
    Overshoot,
}

/// Ground truth of one deliberate deviation. Positions are room-frame floor points `(x, z)` like
/// the route's; times are session times of frames (`i / fps`, dropped frames included), judged
/// on the body (its floor position and heading, without the camera's sway).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Deviation {
    pub kind: DeviationKind,
    /// 1-based corner: `route.waypoints_m[corner]`.
    pub corner: usize,
    pub corner_m: [f32; 2],
    /// The route's heading leaving the corner (yaw, radians, 0 = -z, positive = left).
    pub route_heading_rad: f32,
    /// The heading of the deviation leg away from the corner (the wrong heading, or the
    /// incoming heading carried on past the corner).
    pub leg_heading_rad: f32,
    /// How far the leg goes past the corner (`walk_m` / `extra_m`) and where it stops.
    pub leg_m: f32,
    pub far_point_m: [f32; 2],
    /// First frame off the route. Wrong turn: the heading is more than 15 deg outside the arc the
    /// correct turn sweeps (from the arrival heading to the route heading), or the wrong-way turn
    /// has ended with the heading still more than 15 deg off the route heading. Overshoot: the
    /// body is past the corner along the incoming direction.
    pub begins_s: f64,
    /// When the walker has stopped at the far point (it then turns around).
    pub turn_back_s: f64,
    /// First frame after the turn back with the body within 5 cm of the corner.
    pub back_at_corner_s: f64,
    /// First frame back on the route: within 5 cm of the corner and heading within 15 deg of the
    /// route heading (after the turn at the corner).
    pub ends_s: f64,
}

/// A deviation as planned (continuous times), turned into frame times by [`ScriptedWalk::deviations`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct DeviationPlan {
    kind: DeviationKind,
    corner: usize,
    corner_m: Vec2,
    heading_in: f32,
    heading_out: f32,
    leg_heading: f32,
    leg_dir: Vec2,
    leg_m: f32,
    far_m: Vec2,
    start_s: f64,
    turn_end_s: f64,
    turn_back_s: f64,
}

/// Speeds the builder walks and turns at.
struct Pace {
    speed: f64,
    accel: f64,
    turn_rate: f64,
    pause_s: f64,
}

/// The scripted, open-loop walker.
#[derive(Debug, Clone)]
pub struct ScriptedWalk {
    actions: Vec<Action>,
    body: BodyModel,
    route: Route,
    reach: ReachPlan,
    speed_m_s: f32,
    step_m: f32,
    turn_step_rad: f32,
    turn_rate_rad_s: f32,
    end_s: f64,
    touch_s: f64,
    reach_start_s: f64,
    deviations: Vec<DeviationPlan>,
}

impl ScriptedWalk {
    /// Plan the route and the motion. `intrinsics` (full image) decide how far the person must
    /// bend for the camera to see the target and the hand; `rng` draws the session's walking speed.
    pub fn plan(
        room: &Room,
        target: &Target,
        opts: &WalkOptions,
        body: BodyModel,
        intrinsics: &Intrinsics,
        rng: &mut Rng,
    ) -> Result<ScriptedWalk, RouteError> {
        let route = plan_route(room, target.position_m, &RouteOptions::from(opts))?;
        let speed = opts.speed_m_s * (1.0 + (rng.range(-1.0, 1.0) as f32) * opts.speed_spread);
        let step_m = opts.step_length_ratio * body.height_m;
        let turn_rate = opts.turn_rate_deg_s.to_radians() as f64;
        let turn_step_rad = opts.turn_step_deg.to_radians();
        let target_center = target.position_m + Vec3::Y * (room.target_object.height_m * 0.5);
        let reach = plan_reach(room, target, &route, &body, intrinsics);

        let mut b = Builder { actions: Vec::new(), t: 0.0, pos: room.start.position_m, yaw: room.start.yaw_rad, progress: 0.0, turn_step_rad, step_m };
        b.stand(opts.initial_wait_s as f64);
        if opts.scan_turn_deg.abs() > 0.5 {
            let delta = opts.scan_turn_deg.to_radians() as f64;
            let rate = opts.scan_rate_deg_s.to_radians() as f64;
            b.turn(delta, rate, true);
            b.stand(opts.pause_after_turn_s as f64);
        }
        check_deviations(room, &route, opts)?;
        let mut deviations = Vec::new();
        let pace = Pace { speed: speed as f64, accel: opts.accel_m_s2 as f64, turn_rate, pause_s: opts.pause_after_turn_s as f64 };
        for (i, w) in route.waypoints_m.windows(2).enumerate() {
            let (from, to) = (w[0], w[1]);
            if from.distance(to) < MIN_SEGMENT_M {
                continue;
            }
            let heading = yaw_of_direction(to - from);
            // Segment i leaves waypoint i: corner i when i >= 1.
            if let Some(d) = opts.wrong_turn.filter(|d| d.at_corner == i) {
                deviations.push(b.wrong_turn(from, heading, &d, &pace));
            }
            let delta = wrap_angle(heading - b.yaw) as f64;
            if delta.abs() > 2f64.to_radians() {
                b.turn(delta, turn_rate, false);
                b.stand(opts.pause_after_turn_s as f64);
            }
            // ...and ends at waypoint i + 1.
            match opts.overshoot.filter(|d| d.at_corner == i + 1) {
                Some(d) => deviations.push(b.overshoot(to, heading, route_heading_from(&route, i + 1, heading), &d, &pace)),
                None => b.walk(to, speed as f64, opts.accel_m_s2 as f64),
            }
        }
        let face = yaw_of_direction(Vec2::new(target_center.x, target_center.z) - b.pos);
        let delta = wrap_angle(face - b.yaw) as f64;
        if delta.abs() > 1f64.to_radians() {
            b.turn(delta, turn_rate, false);
        }
        b.stand(opts.look_s as f64);
        let reach_start = b.t;
        let reach_dur = REACH_TOUCH_S + opts.hold_s as f64;
        b.push(Motion::Reach, reach_dur, b.pos, b.yaw);
        b.t += reach_dur;
        let reach = ReachPlan { stance_m: b.pos, yaw_rad: b.yaw, ..reach };
        Ok(ScriptedWalk {
            deviations,
            end_s: b.t,
            touch_s: reach_start + REACH_TOUCH_S,
            reach_start_s: reach_start,
            actions: b.actions,
            body,
            route,
            reach,
            speed_m_s: speed,
            step_m,
            turn_step_rad,
            turn_rate_rad_s: turn_rate as f32,
        })
    }

    pub fn route(&self) -> &Route {
        &self.route
    }

    pub fn reach_plan(&self) -> &ReachPlan {
        &self.reach
    }

    pub fn body_model(&self) -> &BodyModel {
        &self.body
    }

    pub fn speed_m_s(&self) -> f32 {
        self.speed_m_s
    }

    /// When the reach begins (the arm leaves the hip `REACH_LIFT_START_S` later).
    pub fn reach_start_s(&self) -> Option<f64> {
        Some(self.reach_start_s)
    }

    /// Ground truth of the deliberate deviations, judged on the frames of a `fps` camera
    /// (frame `i` at `i / fps`, as [`super::Simulator`] takes them).
    pub fn deviations(&self, fps: f64) -> Vec<Deviation> {
        let thr = DEVIATION_HEADING_DEG.to_radians();
        let end_s = self.end_s;
        let first = |from_s: f64, pred: &dyn Fn(f64, &BodyState) -> bool| -> Option<f64> {
            let i0 = (from_s * fps).floor().max(0.0) as u64;
            (i0..).map(|i| i as f64 / fps).take_while(|t| *t <= end_s).find(|t| pred(*t, &self.state_at(*t)))
        };
        self.deviations
            .iter()
            .map(|p| {
                let off_route = |t: f64, s: &BodyState| match p.kind {
                    DeviationKind::WrongTurn => {
                        arc_distance(s.yaw_rad, p.heading_in, p.heading_out) > thr
                            || (t >= p.turn_end_s && wrap_angle(s.yaw_rad - p.heading_out).abs() > thr)
                    }
                    DeviationKind::Overshoot => (s.position_m - p.corner_m).dot(p.leg_dir) > 0.0,
                };
                let begins_s = first(p.start_s, &|t, s| t >= p.start_s && off_route(t, s)).unwrap_or(p.turn_end_s);
                let near = |s: &BodyState| s.position_m.distance(p.corner_m) <= BACK_AT_CORNER_M;
                let back_at_corner_s = first(p.turn_back_s, &|t, s| t > p.turn_back_s && near(s)).unwrap_or(end_s);
                let ends_s = first(back_at_corner_s, &|t, s| {
                    t >= back_at_corner_s && near(s) && wrap_angle(s.yaw_rad - p.heading_out).abs() <= thr
                })
                .unwrap_or(end_s);
                Deviation {
                    kind: p.kind,
                    corner: p.corner,
                    corner_m: p.corner_m.to_array(),
                    route_heading_rad: p.heading_out,
                    leg_heading_rad: p.leg_heading,
                    leg_m: p.leg_m,
                    far_point_m: p.far_m.to_array(),
                    begins_s,
                    turn_back_s: p.turn_back_s,
                    back_at_corner_s,
                    ends_s,
                }
            })
            .collect()
    }

    /// The body at `t_s` (pure: the scripted walk keeps no state between calls).
    pub fn state_at(&self, t_s: f64) -> BodyState {
        let t = t_s.clamp(0.0, self.end_s);
        let idx = self.actions.partition_point(|a| a.start_s <= t).saturating_sub(1);
        let Some(a) = self.actions.get(idx) else {
            return BodyState::standing(self.reach.stance_m, self.reach.yaw_rad);
        };
        let tau = (t - a.start_s).clamp(0.0, a.dur_s);
        let mut s = BodyState::standing(a.position, a.yaw);
        s.gait_progress = a.progress;
        match a.motion {
            Motion::Stand => {}
            Motion::Turn { delta_rad, profile, scanning } => {
                let (ang, rate) = profile.at(tau);
                s.yaw_rad = wrap_angle(a.yaw + (ang as f32) * (delta_rad.signum() as f32));
                s.gait_progress = a.progress + ang as f32 / self.turn_step_rad;
                s.gait_amplitude = 0.3 * (rate as f32 / self.turn_rate_rad_s).min(1.0);
                s.turning_steps = true;
                s.activity = if scanning { Activity::Scanning } else { Activity::Turning };
            }
            Motion::Walk { to, profile } => {
                let (d, v) = profile.at(tau);
                let frac = if profile.dist > 0.0 { (d / profile.dist) as f32 } else { 1.0 };
                s.position_m = a.position.lerp(to, frac);
                s.gait_progress = a.progress + d as f32 / self.step_m;
                s.gait_amplitude = (v as f32 / self.speed_m_s.max(0.05)).min(1.0);
                s.activity = Activity::Walking;
            }
            Motion::Reach => self.reach_state(&mut s, tau),
        }
        s.steps = s.gait_progress.max(0.0).floor() as u64;
        s
    }

    fn reach_state(&self, s: &mut BodyState, tau: f64) {
        let r = &self.reach;
        let bend = smoothstep((tau / REACH_BEND_S) as f32);
        s.lean_rad = r.lean_rad * bend;
        s.crouch_m = r.crouch_m * bend;
        s.activity = if tau >= REACH_TOUCH_S { Activity::Touching } else { Activity::Reaching };
        if tau < REACH_LIFT_START_S {
            return;
        }
        let rest = self.body.hand_rest(s);
        let rest_dir = (Quat::from_rotation_y(s.yaw_rad) * Vec3::new(0.0, -1.0, -0.3)).normalize();
        let (palm, dir) = if tau < REACH_PRE_GRASP_S {
            let k = smoothstep(((tau - REACH_LIFT_START_S) / (REACH_PRE_GRASP_S - REACH_LIFT_START_S)) as f32);
            // Lift along an arc: up and forward first, then onto the pre-grasp point.
            let mid = rest.lerp(r.pre_grasp_m, 0.5) + Vec3::Y * 0.08;
            let p = rest.lerp(mid, k).lerp(mid.lerp(r.pre_grasp_m, k), k);
            (p, rest_dir.lerp(r.approach, k).normalize_or(r.approach))
        } else {
            let k = smoothstep(((tau - REACH_PRE_GRASP_S) / (REACH_TOUCH_S - REACH_PRE_GRASP_S)) as f32);
            (r.pre_grasp_m.lerp(r.palm_goal_m, k), r.approach)
        };
        let wrist = palm - dir * self.body.palm_offset_m();
        let shoulder = self.body.right_shoulder(s);
        let elbow = self.body.elbow_for(shoulder, wrist, s.yaw_rad);
        // Vertical grasp: the thumb points up, perpendicular to the palm direction.
        let thumb = (Vec3::Y - dir * dir.y).normalize_or(Vec3::Y);
        s.arm = Some(ArmState { elbow_m: elbow, wrist_m: wrist, palm_center_m: palm, palm_forward: dir, thumb_side: thumb });
    }
}

impl Walker for ScriptedWalk {
    fn body_at(&mut self, t_s: f64) -> BodyState {
        self.state_at(t_s)
    }

    fn end_s(&self) -> Option<f64> {
        Some(self.end_s)
    }

    fn touched_at_s(&self) -> Option<f64> {
        Some(self.touch_s)
    }
}

struct Builder {
    actions: Vec<Action>,
    t: f64,
    pos: Vec2,
    yaw: f32,
    progress: f32,
    turn_step_rad: f32,
    step_m: f32,
}

impl Builder {
    fn push(&mut self, motion: Motion, dur_s: f64, position: Vec2, yaw: f32) {
        self.actions.push(Action { start_s: self.t, dur_s, motion, position, yaw, progress: self.progress });
    }

    fn stand(&mut self, dur_s: f64) {
        if dur_s > 0.0 {
            self.push(Motion::Stand, dur_s, self.pos, self.yaw);
            self.t += dur_s;
        }
    }

    fn turn(&mut self, delta_rad: f64, rate: f64, scanning: bool) {
        let profile = Profile::new(delta_rad, rate, rate * 2.0);
        self.push(Motion::Turn { delta_rad, profile, scanning }, profile.dur, self.pos, self.yaw);
        self.t += profile.dur;
        self.yaw = wrap_angle(self.yaw + delta_rad as f32);
        self.progress += delta_rad.abs() as f32 / self.turn_step_rad;
    }

    fn walk(&mut self, to: Vec2, speed: f64, accel: f64) {
        let dist = self.pos.distance(to) as f64;
        let profile = Profile::new(dist, speed, accel);
        self.push(Motion::Walk { to, profile }, profile.dur, self.pos, self.yaw);
        self.t += profile.dur;
        self.pos = to;
        self.progress += dist as f32 / self.step_m;
    }
}

impl Builder {
    /// Stop, turn around and walk back to `corner`.
    fn turn_back(&mut self, corner: Vec2, p: &Pace) {
        self.stand(p.pause_s);
        let back = wrap_angle(yaw_of_direction(corner - self.pos) - self.yaw) as f64;
        if back.abs() > 2f64.to_radians() {
            self.turn(back, p.turn_rate, false);
            self.stand(p.pause_s);
        }
        self.walk(corner, p.speed, p.accel);
    }

    /// Standing at `corner`, turn the wrong way, walk the leg, come back to the corner.
    fn wrong_turn(&mut self, corner: Vec2, heading: f32, d: &WrongTurn, p: &Pace) -> DeviationPlan {
        let (start_s, heading_in) = (self.t, self.yaw);
        let wrong = wrong_heading(heading, d);
        let delta = wrap_angle(wrong - self.yaw) as f64;
        if delta.abs() > 2f64.to_radians() {
            self.turn(delta, p.turn_rate, false);
        }
        let turn_end_s = self.t;
        self.stand(p.pause_s);
        let leg_dir = direction_of_yaw(self.yaw);
        let far = corner + leg_dir * d.walk_m;
        self.walk(far, p.speed, p.accel);
        let turn_back_s = self.t;
        self.turn_back(corner, p);
        DeviationPlan {
            kind: DeviationKind::WrongTurn,
            corner: d.at_corner,
            corner_m: corner,
            heading_in,
            heading_out: heading,
            leg_heading: wrong,
            leg_dir,
            leg_m: d.walk_m,
            far_m: far,
            start_s,
            turn_end_s,
            turn_back_s,
        }
    }

    /// Walk the segment into `corner` on past it, stop, come back to the corner.
    fn overshoot(&mut self, corner: Vec2, heading_in: f32, heading_out: f32, d: &Overshoot, p: &Pace) -> DeviationPlan {
        let start_s = self.t;
        let leg_dir = (corner - self.pos).normalize_or(direction_of_yaw(heading_in));
        let far = corner + leg_dir * d.extra_m;
        self.walk(far, p.speed, p.accel);
        let turn_back_s = self.t;
        self.turn_back(corner, p);
        DeviationPlan {
            kind: DeviationKind::Overshoot,
            corner: d.at_corner,
            corner_m: corner,
            heading_in,
            heading_out,
            leg_heading: heading_in,
            leg_dir,
            leg_m: d.extra_m,
            far_m: far,
            start_s,
            turn_end_s: start_s,
            turn_back_s,
        }
    }
}

/// The wrong heading of a wrong turn at a corner the route leaves at `heading`.
fn wrong_heading(heading: f32, d: &WrongTurn) -> f32 {
    wrap_angle(heading + d.turn_deg.to_radians())
}

/// The heading the route leaves waypoint `k` at (its first walked segment from there on).
fn route_heading_from(route: &Route, k: usize, fallback: f32) -> f32 {
    route
        .waypoints_m
        .get(k..)
        .unwrap_or(&[])
        .windows(2)
        .find(|w| w[0].distance(w[1]) >= MIN_SEGMENT_M)
        .map_or(fallback, |w| yaw_of_direction(w[1] - w[0]))
}

/// Angular distance of heading `y` from the arc a turn from `a` to `b` (the short way) sweeps.
fn arc_distance(y: f32, a: f32, b: f32) -> f32 {
    let delta = wrap_angle(b - a);
    let u = wrap_angle(y - a) * if delta < 0.0 { -1.0 } else { 1.0 };
    if (0.0..=delta.abs()).contains(&u) {
        0.0
    } else {
        wrap_angle(y - a).abs().min(wrap_angle(y - b).abs())
    }
}

/// The asked-for deviations exist on this route and their legs stay clear of furniture and walls.
fn check_deviations(room: &Room, route: &Route, opts: &WalkOptions) -> Result<(), RouteError> {
    let w = &route.waypoints_m;
    let corners = w.len().saturating_sub(2);
    let min_m = 0.5 * opts.body_radius_m;
    let err = |option: &'static str, detail: String| RouteError::Deviation { option, detail };
    let corner_ok = |option: &'static str, k: usize| -> Result<(), RouteError> {
        if k == 0 || k > corners {
            let has = match corners {
                0 => "the route has no corners (it is one straight segment)".to_string(),
                1 => "the route has only corner 1".to_string(),
                n => format!("the route has corners 1..={n}"),
            };
            return Err(err(option, format!("corner {k} asked for, but {has}")));
        }
        Ok(())
    };
    let leg_ok = |option: &'static str, corner: Vec2, far: Vec2| -> Result<(), RouteError> {
        let c = polyline_clearance_m(room, &[corner, far]);
        if c < min_m {
            return Err(err(
                option,
                format!("the leg from ({:.2}, {:.2}) to ({:.2}, {:.2}) comes within {c:.2} m of furniture or a wall (at least {min_m:.2} m needed)", corner.x, corner.y, far.x, far.y),
            ));
        }
        Ok(())
    };
    if let Some(d) = &opts.wrong_turn {
        let option = "walk.wrong_turn";
        corner_ok(option, d.at_corner)?;
        let (corner, next) = (w[d.at_corner], w[d.at_corner + 1]);
        if corner.distance(next) < MIN_SEGMENT_M {
            return Err(err(option, format!("corner {} is degenerate (the route leaves it by {:.3} m)", d.at_corner, corner.distance(next))));
        }
        let wrong = wrong_heading(yaw_of_direction(next - corner), d);
        leg_ok(option, corner, corner + direction_of_yaw(wrong) * d.walk_m)?;
    }
    if let Some(d) = &opts.overshoot {
        let option = "walk.overshoot";
        corner_ok(option, d.at_corner)?;
        let (prev, corner) = (w[d.at_corner - 1], w[d.at_corner]);
        if prev.distance(corner) < MIN_SEGMENT_M {
            return Err(err(option, format!("corner {} is degenerate (the route reaches it by {:.3} m)", d.at_corner, prev.distance(corner))));
        }
        leg_ok(option, corner, corner + (corner - prev).normalize() * d.extra_m)?;
    }
    Ok(())
}

/// Decide the grasp: the approach from the right shoulder, and the least lean / crouch that puts
/// the wrist within reach and both the target and the hand inside the camera image.
fn plan_reach(room: &Room, target: &Target, route: &Route, body: &BodyModel, k: &Intrinsics) -> ReachPlan {
    let h_cup = room.target_object.height_m;
    let radius = room.target_object.radius_m;
    let center = target.position_m + Vec3::Y * (h_cup * 0.5);
    let stance = route.standing_point_m;
    let yaw = yaw_of_direction(Vec2::new(center.x, center.z) - stance);
    let standing = BodyState::standing(stance, yaw);
    let shoulder0 = body.right_shoulder(&standing);
    let to_target = Vec2::new(center.x - shoulder0.x, center.z - shoulder0.z);
    let a2 = if to_target.length() > 1e-3 { to_target.normalize() } else { direction_of_yaw(yaw) };
    let approach = Vec3::new(a2.x, 0.0, a2.y);
    let grasp_y = target.position_m.y + (0.4 * h_cup).clamp(0.03, 0.1);
    let palm_goal = Vec3::new(center.x, grasp_y, center.z) - approach * (radius + 0.012);
    let pre_grasp = palm_goal - approach * PRE_GRASP_BACKOFF_M + Vec3::Y * 0.03;
    let wrist_goal = palm_goal - approach * body.palm_offset_m();
    let arm = body.upper_arm_m() + body.forearm_m();

    let in_view = |q: Quat, p: Vec3, world: Vec3| -> bool {
        let cam = q.inverse() * (world - p);
        match k.project(cam) {
            Some(px) => {
                let (mx, my) = (k.width_px as f32 * 0.08, k.height_px as f32 * 0.08);
                px.x > mx && px.y > my && px.x < k.width_px as f32 - mx && px.y < k.height_px as f32 - my
            }
            None => false,
        }
    };
    let max_crouch = 0.75 * body.hip_height_m();
    let mut best: Option<(f32, f32, f32)> = None; // (cost, lean, crouch)
    let mut best_reach_only: Option<(f32, f32, f32)> = None;
    let mut c = 0.0f32;
    while c <= max_crouch + 1e-6 {
        for lean_deg in (0..=76).step_by(2) {
            let lean = (lean_deg as f32).to_radians();
            let mut s = standing;
            s.lean_rad = lean;
            s.crouch_m = c;
            let cost = c / 0.1 + lean_deg as f32 / 10.0;
            let reachable = body.right_shoulder(&s).distance(wrist_goal) <= 0.95 * arm;
            if !reachable {
                continue;
            }
            if best_reach_only.is_none_or(|b| cost < b.0) {
                best_reach_only = Some((cost, lean, c));
            }
            let (q, p) = body.camera_pose(&s, 0.0);
            if in_view(q, p, center) && in_view(q, p, palm_goal) && best.is_none_or(|b| cost < b.0) {
                best = Some((cost, lean, c));
            }
        }
        c += 0.02;
    }
    let (_, lean, crouch) = best.or(best_reach_only).unwrap_or((0.0, 60f32.to_radians(), max_crouch));
    ReachPlan { stance_m: stance, yaw_rad: yaw, lean_rad: lean, crouch_m: crouch, palm_goal_m: palm_goal, pre_grasp_m: pre_grasp, approach }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_distance_is_zero_on_the_turn_and_grows_off_it() {
        let d = |deg: f32| deg.to_radians();
        // A left turn from 0 to 90 degrees.
        for y in [0.0, 30.0, 90.0] {
            assert!(arc_distance(d(y), 0.0, d(90.0)).abs() < 1e-6, "{y}");
        }
        assert!((arc_distance(d(-20.0), 0.0, d(90.0)) - d(20.0)).abs() < 1e-5);
        assert!((arc_distance(d(110.0), 0.0, d(90.0)) - d(20.0)).abs() < 1e-5);
        assert!((arc_distance(d(-135.0), 0.0, d(90.0)) - d(135.0)).abs() < 1e-5);
        // A right turn across +-180.
        assert!(arc_distance(d(-175.0), d(170.0), d(-160.0)).abs() < 1e-6);
        assert!((arc_distance(d(160.0), d(170.0), d(-160.0)) - d(10.0)).abs() < 1e-5);
    }

    #[test]
    fn profile_covers_distance_and_respects_peak() {
        for (d, v, a) in [(3.0, 0.5, 0.8), (0.1, 0.5, 0.8), (6.0, 0.52, 1.04)] {
            let p = Profile::new(d, v, a);
            let (end, v_end) = p.at(p.dur);
            assert!((end - d).abs() < 1e-9 && v_end.abs() < 1e-9, "{p:?}");
            let (mid, vm) = p.at(p.dur / 2.0);
            assert!((mid - d / 2.0).abs() < 1e-6 && vm <= v + 1e-9);
        }
    }
}
