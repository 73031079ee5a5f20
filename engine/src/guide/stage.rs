//! The walking stage as the engine runs it: keeps the route planned (on target lock, as the map
//! changes, and at once when the user leaves it), feeds the step-length learner (while
//! searching too), and asks the walking guide what to say on every tracked frame.

use glam::Vec2;
use serde::{Deserialize, Serialize};

use super::clock::{clock_hour, facing, signed_angle_deg};
use super::walk::{LabelledBearing, Requests, Say, View, WalkGuide};
use crate::input::{CameraFrame, Detections, TargetBox, TrackingState};
use crate::map::Mapper;
use crate::phrase::Phrase;
use crate::plan::route::{reach_m, PlanFailure, Route, RoutePlanner};
use crate::speech::SpeechClass;

/// The map changes with every depth frame; replanning more often than this gains nothing.
pub const REPLAN_MIN_INTERVAL_S: f64 = 0.2;
/// Replan at least this often (the user's position moves the start).
pub const REPLAN_MAX_INTERVAL_S: f64 = 1.0;
/// "Found" says where the way starts when it leaves more than this from the object's direction.
const WAY_ROUND_DEG: f32 = 90.0;
/// A waypoint this close to the user is where the route starts, not where it goes.
const WAY_START_M: f32 = 0.25;

/// The clock hour (from `facing`) where `route` starts from `from_m` (world x, z), when its
/// first leg leaves more than `WAY_ROUND_DEG` from `to_object` (the object's offset from
/// `from_m`): the way goes round what the object stands on. None when the way sets off toward
/// it, or when the first leg is shorter than `min_leg_m`: a side step of a stride between two
/// chairs before the way turns toward the object is not "the way round" (the study's closed
/// loop turned a participant to it and then back).
pub fn way_round_clock(route: &Route, from_m: Vec2, facing: Vec2, to_object: Vec2, min_leg_m: f32) -> Option<u8> {
    let first_m = route.waypoints_m.iter().map(|w| Vec2::from_array(*w)).find(|w| w.distance(from_m) >= WAY_START_M)?;
    let to_way = first_m - from_m;
    if to_way.length() < min_leg_m {
        return None;
    }
    (signed_angle_deg(to_object, to_way).abs() > WAY_ROUND_DEG).then(|| clock_hour(signed_angle_deg(facing, to_way)))
}

/// "Looking for a way" is not repeated more often than this while no route exists.
const NO_ROUTE_REPEAT_S: f64 = 8.0;
/// Never silent: a user who stands still (moved less than `STILL_MOVE_M`, turned less than
/// `STILL_TURN_DEG`) this long after the last walking instruction hears the way again. A user
/// waits for guidance; without it they wait forever.
pub const REPROMPT_S: f64 = 6.0;
const STILL_MOVE_M: f32 = 0.2;
const STILL_TURN_DEG: f32 = 15.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkSnapshot {
    pub route: Option<Route>,
    /// The standing region: within `reach_m` of the target box.
    pub reach_m: f32,
    pub step_length_m: f32,
    pub step_samples: u32,
    /// Steps to the end of the current segment and its clock direction.
    pub steps_to_turn: Option<u32>,
    pub clock: Option<u8>,
    pub arrived: bool,
    pub plan_failure: Option<PlanFailure>,
}

#[derive(Debug)]
pub struct WalkStage {
    planner: RoutePlanner,
    guide: WalkGuide,
    user_height_m: f32,
    route_serial: u64,
    last_plan_s: Option<f64>,
    planned_revision: Option<u64>,
    plan_failure: Option<PlanFailure>,
    told_no_route_s: Option<f64>,
    current: Option<(u32, u8)>,
    /// Since when the user has stood still with nothing said, where, and facing which way.
    still_since: Option<(f64, Vec2, Vec2)>,
}

impl WalkStage {
    pub fn new(user_height_m: f32) -> WalkStage {
        WalkStage {
            planner: RoutePlanner::default(),
            guide: WalkGuide::new(user_height_m),
            user_height_m,
            route_serial: 0,
            last_plan_s: None,
            planned_revision: None,
            plan_failure: None,
            told_no_route_s: None,
            current: None,
            still_since: None,
        }
    }

    /// A new target (or guidance restarted): plan afresh.
    pub fn restart(&mut self) {
        self.planner.clear();
        self.guide.restart();
        self.last_plan_s = None;
        self.planned_revision = None;
        self.plan_failure = None;
        self.told_no_route_s = None;
        self.current = None;
        self.still_since = None;
    }

    /// Steps for a distance at the user's learned step length.
    /// The step length learned so far (the height prior until walking teaches it).
    pub fn step_length_m(&self) -> f32 {
        self.guide.steps.s_hat_m()
    }

    pub fn steps_for(&self, distance_m: f32) -> u32 {
        self.guide.steps.steps_for(distance_m)
    }

    pub fn on_steps(&mut self, cumulative: u64) {
        self.guide.steps.on_steps(cumulative);
    }

    /// Camera frames while searching and walking (the engine decides): the step length is the
    /// user's, and searching is most of the walking before a lock, with its legs said in steps
    /// too (a slow, cautious walker's steps are far shorter than the height prior).
    pub fn on_camera(&mut self, frame: &CameraFrame) {
        if frame.tracking != TrackingState::Normal {
            self.guide.steps.on_tracking_gap();
            return;
        }
        let p = frame.world_from_camera.position_m;
        self.guide.steps.on_position(Vec2::new(p[0], p[2]));
    }

    /// Something the user was stopped by at `centre_m` (world x, z), at `t_s`: routes keep out
    /// of it until it is forgotten.
    pub fn add_felt_obstacle(&mut self, centre_m: glam::Vec2, radius_m: f32, t_s: f64) {
        self.planner.add_felt_obstacle(centre_m, radius_m, t_s);
    }

    pub fn forget_felt_before(&mut self, t_s: f64) {
        self.planner.forget_felt_before(t_s);
    }

    pub fn arrived(&self) -> bool {
        self.guide.arrived()
    }

    /// See `WalkGuide::resume_after_tracking_loss`.
    pub fn resume_after_tracking_loss(&mut self) {
        self.guide.resume_after_tracking_loss();
    }

    /// Something was said (see `WalkGuide::on_spoken`).
    pub fn on_spoken(&mut self, phrase: &Phrase) {
        self.guide.on_spoken(phrase);
    }

    /// One accepted frame while walking. Returns what to say and what the engine must do.
    pub fn on_frame(
        &mut self,
        t_s: f64,
        frame: &CameraFrame,
        mapper: &Mapper,
        target: &TargetBox,
        object: &str,
        detections: Option<&Detections>,
        act_from_s: f64,
    ) -> (Vec<Say>, Requests) {
        // (The step-length learner has this frame already: see `on_camera`.)
        if frame.tracking != TrackingState::Normal {
            return (Vec::new(), Requests::default());
        }
        let p = frame.world_from_camera.position_m;
        let position_m = Vec2::new(p[0], p[2]);
        let Some(facing) = facing(frame.world_from_camera.rotation()) else {
            return (Vec::new(), Requests::default());
        };

        let mut say = Vec::new();
        if self.due(t_s, mapper.grid().revision()) {
            self.replan(t_s, mapper, position_m, target);
        }
        let Some(route) = self.planner.route().cloned() else {
            if self.told_no_route_s.is_none_or(|at| t_s - at >= NO_ROUTE_REPEAT_S) {
                self.told_no_route_s = Some(t_s);
                say.push(Say { phrase: Phrase::NoRouteYet, class: SpeechClass::Description });
            }
            return (say, Requests::default());
        };
        let bearings = labelled_bearings(frame, detections);
        let view = View {
            t_s,
            position_m,
            facing,
            route: &route,
            route_serial: self.route_serial,
            target,
            object,
            grid: mapper.grid(),
            user_height_m: self.user_height_m,
            labelled_bearings: &bearings,
            act_from_s,
        };
        let (mut more, req) = self.guide.update(&view);
        self.current = self.guide.current();
        if let Some(felt_m) = req.felt_obstacle_m {
            self.planner.add_felt_obstacle(felt_m, crate::engine::FELT_RADIUS_M, t_s);
            let before = self.route_serial;
            self.replan(t_s, mapper, position_m, target);
            if self.route_serial == before {
                self.guide.cancel_detour();
            }
        }
        if req.replan {
            // Plan from here at once, so the next frame already guides along the new route.
            self.replan(t_s, mapper, position_m, target);
            if let Some(limit_m) = req.wrong_way_unless_route_within_m {
                // The user walked off somewhere: if the way from here is no longer than it was
                // from where they were told, they found another way. Guide along it instead.
                let detour = self.planner.route().is_some_and(|r| r.reaches_target && r.length_m <= limit_m);
                if detour {
                    more.retain(|s| !matches!(s.phrase, Phrase::WrongWay { .. }));
                    self.guide.accept_detour();
                }
            }
        }
        say.append(&mut more);
        if let Some(phrase) = self.reprompt(t_s, position_m, facing, !say.is_empty(), act_from_s) {
            say.push(Say { phrase, class: SpeechClass::Progress });
        }
        (say, req)
    }

    /// The way again, for a user who has stood still this long with nothing said, counted from
    /// when they could act on what was last said (`act_from_s`: the end of its speech and a
    /// reaction). An instruction queued behind a long "found" sentence is heard seconds after it
    /// was decided; counted from then, the study's participants were told the turn again just
    /// as they began it, and turned twice.
    fn reprompt(&mut self, t_s: f64, position_m: Vec2, facing: Vec2, said: bool, act_from_s: f64) -> Option<Phrase> {
        let moved = self.still_since.is_none_or(|(_, p, f)| p.distance(position_m) > STILL_MOVE_M || f.angle_to(facing).abs().to_degrees() > STILL_TURN_DEG);
        if said || moved {
            self.still_since = Some((t_s, position_m, facing));
            return None;
        }
        let (since_s, ..) = self.still_since?;
        if t_s - since_s.max(act_from_s) < REPROMPT_S {
            return None;
        }
        self.still_since = Some((t_s, position_m, facing));
        let phrase = self.guide.repeat_instruction()?;
        self.current = self.guide.current();
        Some(phrase)
    }

    fn due(&self, t_s: f64, revision: u64) -> bool {
        match self.last_plan_s {
            None => true,
            Some(at) => {
                let since = t_s - at;
                since >= REPLAN_MAX_INTERVAL_S || (since >= REPLAN_MIN_INTERVAL_S && self.planned_revision != Some(revision))
            }
        }
    }

    /// Plan now, from `from_m` (world x, z), as the next frame would: the route the guide will
    /// follow, for saying where it starts with the lock itself.
    pub fn plan_now(&mut self, t_s: f64, mapper: &Mapper, from_m: Vec2, target: &TargetBox) -> Option<&Route> {
        self.replan(t_s, mapper, from_m, target);
        self.planner.route()
    }

    fn replan(&mut self, t_s: f64, mapper: &Mapper, from_m: Vec2, target: &TargetBox) {
        self.last_plan_s = Some(t_s);
        self.planned_revision = Some(mapper.grid().revision());
        let before = self.planner.route().cloned();
        match self.planner.plan(mapper.grid(), from_m, target, self.user_height_m) {
            Ok(route) => {
                self.plan_failure = None;
                // The guide counts waypoints from the route's start: any change is a new route.
                if before.as_ref() != Some(route) {
                    self.route_serial += 1;
                }
            }
            Err(f) => self.plan_failure = Some(f),
        }
    }

    pub fn snapshot(&self) -> WalkSnapshot {
        WalkSnapshot {
            route: self.planner.route().cloned(),
            reach_m: reach_m(self.user_height_m),
            step_length_m: self.guide.steps.s_hat_m(),
            step_samples: self.guide.steps.samples(),
            steps_to_turn: self.current.map(|c| c.0),
            clock: self.current.map(|c| c.1),
            arrived: self.guide.arrived(),
            plan_failure: self.plan_failure,
        }
    }
}

/// Each detection's label with its horizontal world bearing from the camera (box centre ray).
/// Each detection's label with its box's horizontal world bearing and half width (for naming
/// obstacles; benches time the walking guide with the same).
pub fn labelled_bearings(frame: &CameraFrame, detections: Option<&Detections>) -> Vec<LabelledBearing> {
    let Some(d) = detections else {
        return Vec::new();
    };
    let k = frame.intrinsics;
    let rot = frame.world_from_camera.rotation();
    let bearing = |u: f32, v: f32| {
        let ray = rot * k.unproject(u * k.width_px as f32, v * k.height_px as f32, 1.0);
        let h = Vec2::new(ray.x, ray.z);
        (h.length() > 1e-3).then(|| h.normalize())
    };
    d.items
        .iter()
        .filter_map(|item| {
            let b = item.box_norm;
            let v = (b[1] + b[3]) * 0.5;
            let centre = bearing((b[0] + b[2]) * 0.5, v)?;
            let half_width_deg = match (bearing(b[0], v), bearing(b[2], v)) {
                (Some(l), Some(r)) => 0.5 * l.angle_to(r).abs().to_degrees(),
                _ => 0.0,
            };
            Some(LabelledBearing { label: item.label.clone(), bearing: centre, half_width_deg })
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::input::{Intrinsics, Pose};
    use crate::map::{CellClass, TraversabilityGrid};

    #[test]
    fn the_way_round_is_said_where_it_leaves_the_object_by_more_than_a_quarter_turn() {
        let route = |pts: &[[f32; 2]]| Route { waypoints_m: pts.to_vec(), length_m: 3.0, reaches_target: true, end_to_target_m: 0.6 };
        // At (3, 5) facing north (-z); the thermos 1 m away at 10 o'clock (north-west).
        let (from, north) = (Vec2::new(3.0, 5.0), Vec2::new(0.0, -1.0));
        let to_object = Vec2::new(-0.87, -0.5);
        // A way that sets off toward it, or a quarter turn from it: nothing more to say.
        // (Two steps of 0.6 m at least: a first leg of one step is a side step.)
        let two_steps_m = 0.9;
        assert_eq!(way_round_clock(&route(&[[3.0, 5.0], [2.2, 4.4], [2.0, 4.5]]), from, north, to_object, two_steps_m), None);
        assert_eq!(way_round_clock(&route(&[[3.0, 5.0], [3.4, 4.1], [2.0, 4.0]]), from, north, to_object, two_steps_m), None);
        // Round the chair: first south-east (4 o'clock), past a waypoint 0.2 m off.
        let round = route(&[[3.0, 5.0], [3.1, 5.15], [3.9, 5.5], [2.0, 5.6]]);
        assert_eq!(way_round_clock(&round, from, north, to_object, two_steps_m), Some(4));
        // Half a metre at 1 o'clock (97 degrees from the thermos), then toward it: a side step,
        // not a way round; a leg twice as long is.
        assert_eq!(way_round_clock(&route(&[[3.0, 5.0], [3.3, 4.6], [2.0, 4.2]]), from, north, to_object, two_steps_m), None);
        assert_eq!(way_round_clock(&route(&[[3.0, 5.0], [3.6, 4.2], [2.0, 4.2]]), from, north, to_object, two_steps_m), Some(1));
        // With nothing but a waypoint underfoot there is no bearing to give.
        assert_eq!(way_round_clock(&route(&[[3.0, 5.0], [3.1, 5.1]]), from, north, to_object, two_steps_m), None);
    }

    /// 6 x 6 m of free floor, the cup at its north end.
    fn mapper() -> Mapper {
        let n = 120u32;
        Mapper::with_grid(TraversabilityGrid::from_classes((0, 0), n, n, vec![CellClass::Free; (n * n) as usize]).unwrap_or_default())
    }

    fn cup() -> TargetBox {
        TargetBox { label: "cup".into(), min_m: [3.0, 0.8, 0.5], max_m: [3.1, 0.9, 0.6] }
    }

    /// The camera at (x, 1.3, z), turned `yaw_deg` to the right of north (-z).
    pub(crate) fn frame(t_s: f64, x: f32, z: f32, yaw_deg: f32) -> CameraFrame {
        let q = glam::Quat::from_rotation_y(-yaw_deg.to_radians());
        CameraFrame {
            timestamp_s: t_s,
            world_from_camera: Pose { position_m: [x, 1.3, z], orientation_xyzw: q.to_array() },
            intrinsics: Intrinsics { fx: 1400.0, fy: 1400.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 },
            tracking: TrackingState::Normal,
            depth_size: None,
            depth_m: Vec::new(),
            confidence: Vec::new(),
        }
    }

    /// Everything said from `t0_s` for `seconds` at 60 frames a second, the user at `pose(t)`.
    fn said(stage: &mut WalkStage, mapper: &Mapper, t0_s: f64, seconds: f64, pose: impl Fn(f64) -> (f32, f32, f32)) -> Vec<(f64, Phrase)> {
        said_heard(stage, mapper, t0_s, seconds, 0.0, pose)
    }

    /// As `said`, the user able to act on what was last said only from `act_from_s`.
    fn said_heard(stage: &mut WalkStage, mapper: &Mapper, t0_s: f64, seconds: f64, act_from_s: f64, pose: impl Fn(f64) -> (f32, f32, f32)) -> Vec<(f64, Phrase)> {
        let mut out = Vec::new();
        let mut k = 0;
        loop {
            let t = t0_s + k as f64 / 60.0;
            if t > t0_s + seconds {
                return out;
            }
            let (x, z, yaw) = pose(t);
            let (say, _) = stage.on_frame(t, &frame(t, x, z, yaw), mapper, &cup(), "cup", None, act_from_s);
            for s in say {
                stage.on_spoken(&s.phrase);
                out.push((t, s.phrase));
            }
            k += 1;
        }
    }

    #[test]
    fn a_user_stopped_facing_the_way_is_led_around_what_stopped_them() {
        // Told "Straight ahead" toward the cup 4.4 m north over open floor (as the map shows
        // it), the user stands facing that way: their cane is on something the map lacks.
        let (mut stage, mapper) = (WalkStage::new(1.7), mapper());
        let out = said(&mut stage, &mapper, 0.0, 12.0, |_| (3.0, 5.0, 0.0));
        assert!(matches!(out.first(), Some((t, Phrase::WalkAhead { .. })) if *t < 0.05), "{out:?}");
        let detours: Vec<&(f64, Phrase)> = out.iter().filter(|(_, p)| matches!(p, Phrase::Detour { .. })).collect();
        let [(t, Phrase::Detour { clock, steps, then_scan: false })] = detours.as_slice() else {
            panic!("one detour: {out:?}");
        };
        // 2.5 s after the instruction could be acted on; around the felt spot half a metre
        // ahead, to one side.
        assert!((2.5..2.6).contains(t) && [1, 2, 10, 11].contains(clock) && *steps >= 1, "{out:?}");
        let felt = Vec2::new(3.0, 5.0 - crate::guide::walk::CHEST_FORWARD_M - crate::engine::FELT_AHEAD_M);
        let route = stage.snapshot().route.unwrap_or_else(|| panic!("a route"));
        let clear_m = route.waypoints_m.windows(2).map(|w| crate::plan::route::distance_to_segment_m(felt, Vec2::from_array(w[0]), Vec2::from_array(w[1]))).fold(f32::INFINITY, f32::min);
        assert!(clear_m > crate::engine::FELT_RADIUS_M, "the new way keeps {clear_m:.2} m from it: {route:?}");
        // Still standing there, facing the same way, they have not tried the way around: it is
        // said again (after `REPROMPT_S`), and no second disc walls them in.
        assert!(out.iter().any(|(t, p)| *t > 8.0 && matches!(p, Phrase::TurnAndWalk { .. })), "{out:?}");
        assert_eq!(stage.planner.felt_obstacles().len(), 1, "{out:?}");
    }

    #[test]
    fn a_user_who_walked_most_of_the_steps_and_stopped_short_is_not_stopped_by_anything() {
        // "Straight ahead, 6 steps": they walk 2.4 m of the 3.9 m (their own count ends) and stand.
        let (mut stage, mapper) = (WalkStage::new(1.7), mapper());
        let out = said(&mut stage, &mapper, 0.0, 12.0, |t| (3.0, 5.0 - (0.5 * t as f32).min(2.4), 0.0));
        assert!(!out.iter().any(|(_, p)| matches!(p, Phrase::Detour { .. })), "{out:?}");
        // The way is said again instead, `REPROMPT_S` after the last count ("2 more steps" at 4.7 s).
        assert!(out.iter().any(|(t, p)| *t > 4.6 + REPROMPT_S && matches!(p, Phrase::WalkAhead { .. })), "{out:?}");
    }

    #[test]
    fn the_step_length_is_learned_from_any_walking_not_only_a_route() {
        // Searching: no route, no target, only camera frames and the pedometer. A cautious
        // walker with 0.45 m steps (the prior for 1.70 m is 0.71 m) walks 9 steps north.
        let mut stage = WalkStage::new(1.70);
        let prior_m = stage.step_length_m();
        for k in 0..=270 {
            let t = k as f64 / 60.0;
            let z = 5.5 - 0.45 * (t as f32 / 0.5);
            stage.on_camera(&frame(t, 3.0, z, 0.0));
            if k % 30 == 0 {
                stage.on_steps(k / 30);
            }
        }
        // Three 3-step stretches, each averaged in with the prior as one observation.
        let learned_m = stage.step_length_m();
        let expected_m = (prior_m + 3.0 * 0.45) / 4.0;
        assert!(prior_m > 0.65 && (learned_m - expected_m).abs() < 0.01, "prior {prior_m}, learned {learned_m}");
        assert_eq!(stage.snapshot().step_samples, 3);
        assert_eq!(stage.steps_for(3.6), 7);
        // Tracking lost: the frame is not walking, and the next positions start a new stretch.
        let mut lost = frame(10.0, 3.0, 0.0, 0.0);
        lost.tracking = TrackingState::Limited;
        stage.on_camera(&lost);
        stage.on_camera(&frame(10.1, 3.0, -3.0, 0.0));
        stage.on_steps(12);
        assert_eq!(stage.snapshot().step_samples, 3, "3 m in no time across a tracking gap is no sample");
    }

    #[test]
    fn a_user_standing_still_hears_the_way_again() {
        let (mut stage, mapper) = (WalkStage::new(1.7), mapper());
        // Facing east, 4 m south of the cup: told to turn to 10 or 11 o'clock and walk; then
        // they stand there, as a user who missed it would.
        let out = said(&mut stage, &mapper, 0.0, 20.0, |_| (3.0, 4.6, 90.0));
        let turns: Vec<f64> = out.iter().filter(|(_, p)| matches!(p, Phrase::TurnAndWalk { clock: 9, .. })).map(|(t, _)| *t).collect();
        assert!(!turns.is_empty() && turns[0] < 0.1, "the first instruction at once: {out:?}");
        assert_eq!(turns.len(), 4, "said again every {REPROMPT_S} s while they stand still: {out:?}");
        for w in turns.windows(2) {
            assert!((w[1] - w[0] - REPROMPT_S).abs() < 0.05, "{out:?}");
        }
    }

    #[test]
    fn the_way_is_said_again_only_after_the_user_could_act_on_it() {
        let (mut stage, mapper) = (WalkStage::new(1.7), mapper());
        // The instruction is decided at once but heard late (queued behind a long sentence):
        // the user can act on it from 5 s. Standing still, they hear it again 6 s after that,
        // not 6 s after it was decided, just as they would have started to turn.
        let act_from_s = 5.0;
        let out = said_heard(&mut stage, &mapper, 0.0, 12.0, act_from_s, |_| (3.0, 4.6, 90.0));
        let turns: Vec<f64> = out.iter().filter(|(_, p)| matches!(p, Phrase::TurnAndWalk { clock: 9, .. })).map(|(t, _)| *t).collect();
        assert_eq!(turns.len(), 2, "{out:?}");
        assert!((turns[1] - (act_from_s + REPROMPT_S)).abs() < 0.05, "{out:?}");
    }

    #[test]
    fn a_user_who_walks_as_asked_is_not_prompted_again() {
        let (mut stage, mapper) = (WalkStage::new(1.7), mapper());
        // Facing the cup and walking to it at 0.3 m/s: the count goes down, never repeated.
        let out = said(&mut stage, &mapper, 0.0, 9.0, |t| (3.05, 4.6 - 0.3 * t as f32, 0.0));
        let ahead = out.iter().filter(|(_, p)| matches!(p, Phrase::WalkAhead { .. })).count();
        assert_eq!(ahead, 1, "{out:?}");
        assert!(!out.iter().any(|(_, p)| matches!(p, Phrase::TurnAndWalk { .. })), "{out:?}");
    }
}
