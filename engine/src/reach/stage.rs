//! The reach stage: entered at arrival (about 0.75 m from the target, the walking stage's
//! approach region), left again when the user walks away (beyond [`EXIT_EXTRA_M`] more, after
//! [`MIN_DWELL_S`]) or the hand search fails (no progress for [`NO_PROGRESS_S`]); the walking
//! stage then brings the user back and the stage is entered afresh.
//!
//! On entry: a local re-orientation (small body turns until the torso faces the target), then
//! the height zone and posture ("At knee height. Squat down."); then hand cues about once a
//! second, the first followed by the touch route and the gist of the tactile description,
//! until the palm centre is within [`REACHED_M`] of the target box: "That is the thermos cup."

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::guide::{body_frame, distance_to_box, offset_to_aim, CueMaker, HandCue};
use super::hand::{lift_hand, OneEuro};
use super::tactile::TouchRoute;
use crate::ground::associate::project_box;
use crate::guide::clock::{clock_hour, facing, signed_angle_deg};
use crate::input::{CameraFrame, HandPose, TargetBox, TrackingState};
use crate::phrase::{HeightZone, Phrase, Posture, Side};
use crate::plan::route::{distance_to_box_m, reach_m};
use crate::speech::SpeechClass;

/// Reached: the palm centre this close to the target box (paper: 10 cm)...
pub const REACHED_M: f32 = 0.10;
/// ...as lifted, less this margin for the lift's error (a few centimetres of LiDAR noise and
/// palm thickness), so the true palm is within 10 cm when it is said.
pub const LIFT_MARGIN_M: f32 = 0.04;
/// Two consecutive hand fixes must agree before "reached" is said (one noisy lift is not a touch).
const REACHED_FIXES: u32 = 2;
/// Leaving: farther than the reach plus this, after at least the dwell.
pub const EXIT_EXTRA_M: f32 = 0.35;
pub const MIN_DWELL_S: f64 = 1.5;
/// Facing the target within this ends the re-orientation; beyond `ORIENT_START_DEG` it is asked for.
const ORIENT_DONE_DEG: f32 = 15.0;
const ORIENT_START_DEG: f32 = 25.0;
const ORIENT_REPEAT_S: f64 = 2.5;
/// The facing changing by this much counts as turning; not changing for this long, as still.
const ORIENT_TURNING_DEG: f32 = 3.0;
const ORIENT_STILL_S: f64 = 0.8;
/// Waiting for the user to stop turning ends after this long anyway (sway, a slow drift).
const ORIENT_WAIT_MAX_S: f64 = 5.0;
/// While the hand is guided, the body turned this far from the object is turned back first.
const REORIENT_DEG: f32 = 50.0;
/// The camera this close to the object (horizontally) is over it: no re-orientation.
const ORIENT_OVER_M: f32 = 0.45;
/// From this far off, the re-orientation is said as a clock hour.
const ORIENT_CLOCK_DEG: f32 = 45.0;
/// Hand cues at most this often after the last one was heard out (time to move the hand),
/// and repeated after this long without change.
const CUE_INTERVAL_S: f64 = 2.5;
const CUE_REPEAT_S: f64 = 4.0;
/// A hand that stayed within `SETTLED_M` for `SETTLED_S` has stopped moving; one still moving
/// is cued anyway this long after `CUE_INTERVAL_S` (a tremor, a sweep by touch).
const SETTLED_M: f32 = 0.03;
const SETTLED_S: f64 = 0.5;
const SETTLE_WAIT_MAX_S: f64 = 1.0;
/// No hand seen for this long: ask the user to hold it up in front.
const HAND_LOST_S: f64 = 4.0;
const SHOW_HAND_REPEAT_S: f64 = 6.0;
/// A hand sent toward an object out of the camera's view, or last seen this close to it, is
/// not asked back up.
const HAND_NEAR_UNSEEN_M: f32 = 0.4;
/// The hand got no closer (by `PROGRESS_M`) for this long: the search failed.
pub const NO_PROGRESS_S: f64 = 20.0;
const PROGRESS_M: f32 = 0.03;
/// A lifted hand this far from the last accepted one within `JUMP_WINDOW_S` is a bad lift
/// (the depth pixel hit the background) unless it repeats.
const JUMP_M: f32 = 0.35;
const JUMP_WINDOW_S: f64 = 0.4;
const JUMPS_TO_ACCEPT: u32 = 3;
/// Re-anchoring the target stops once the hand is this close to it.
const ANCHOR_UNTIL_HAND_M: f32 = 0.25;
/// A hand farther from the camera than the target's far side by this is the background behind it.
const BEHIND_TARGET_M: f32 = 0.15;
/// A palm lifted this close to where "reached" was said and the user felt nothing is not
/// taken for a touch again: there the depth camera saw the object, not the hand (a hand beside
/// or behind a thermos, its palm's pixels on the thermos in front of it).
const MISSED_SPOT_M: f32 = 0.05;
/// The spots remembered (the latest ones).
const MISSED_SPOTS: usize = 4;
/// "Feel around it" is said again at most this often (the hand sweeping by touch there is
/// doing what it asks).
const FEEL_AROUND_REPEAT_S: f64 = 10.0;
/// The touch route and the feel follow the first hand cue, or come this long after the height
/// was heard when no cue has been said by then (the hand not seen yet).
const FEEL_WAIT_S: f64 = 6.0;
/// Entered again for an object this close to the one whose touch route and feel were said (a
/// retry, or a return after walking away), the user has heard them: only the height is said.
const SAME_OBJECT_M: f32 = 0.3;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Orienting,
    Guiding,
    Reached,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ReachEvent {
    Say(SpeechClass, Phrase),
    Reached,
    /// Back to foot guidance (walked away, or the hand search failed).
    BackToWalking,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachSnapshot {
    pub phase: Option<Phase>,
    /// Smoothed hand point (index fingertip or wrist), world frame.
    pub hand_m: Option<[f32; 3]>,
    /// Offset from the hand to the target in the body frame (right, up, forward), metres.
    pub offset_body_m: Option<[f32; 3]>,
    pub route: Option<TouchRoute>,
}

#[derive(Debug, Default)]
pub struct ReachStage {
    phase: Option<Phase>,
    entered_s: f64,
    object: String,
    zone: Option<HeightZone>,
    said_orient_s: Option<f64>,
    /// When the facing last changed by `ORIENT_TURNING_DEG`, and the facing then.
    facing_changed: Option<(f64, Vec2)>,
    told_context: bool,
    /// The touch route ("find the table edge first ...") was said: with the feel, on its own
    /// (an LLM's new one), or this is a return to an object whose route was heard.
    told_route: bool,
    /// The route and the feel are still to be said (`feel_phrase`), from `feel_after_s`: once
    /// the first hand cue (or "show me your hand", "out of my view") has been heard out, or
    /// `FEEL_WAIT_S` after the height. Offered on every frame from then until it is spoken
    /// (`on_spoken`): a correction offered later replaces it, and pause drops it.
    feel_due: bool,
    feel_after_s: f64,
    /// When the last thing said (by any stage) will have been heard: the scheduler's estimate
    /// as of the last utterance.
    quiet_from_s: f64,
    /// A hand cue offered and not yet spoken: a correction offered now (the feel) drops it.
    cue_pending: bool,
    filter: Option<OneEuro>,
    last_hand_s: Option<f64>,
    jumps: u32,
    reached_fixes: u32,
    cues: CueMaker,
    last_cue: Option<(f64, HandCue)>,
    said_show_hand_s: Option<f64>,
    /// Until when this stage's last utterance is heard: a hand not shown while the user listens
    /// is not lost (asked to show it then, the user heard it after the height, just as they
    /// raised it).
    listening_until_s: f64,
    /// Until when the last sentence that sends the hand or the body somewhere was heard.
    instructed_until_s: f64,
    best_m: f32,
    best_at_s: f64,
    /// Where the smoothed hand has stayed within `SETTLED_M` of, and since when.
    settle: Option<(Vec3, f64)>,
    /// The lifted palm when "reached" was said; and the spots where the user then felt nothing.
    reached_palm_m: Option<Vec3>,
    missed_m: Vec<Vec3>,
    said_feel_around_s: Option<f64>,
    offset_body: Option<Vec3>,
    route: Option<TouchRoute>,
    /// The object (its words and box centre, world) whose whole context (the height, then the
    /// route and the feel) the user has heard, kept across entries: a retry that said it all
    /// again repeated 10 s just heard.
    heard: Option<(String, Vec3)>,
    /// This entry is a return to the object of `heard`.
    returned: bool,
    /// The target box's centre at entry (world).
    centre_m: Vec3,
    /// `route` is the LLM's (`set_route`), not the built-in one.
    route_from_llm: bool,
}

impl ReachStage {
    pub fn active(&self) -> bool {
        matches!(self.phase, Some(Phase::Orienting | Phase::Guiding))
    }

    /// Whether the target's box may still be re-anchored to the object as seen: until the hand
    /// comes near it (then the hand occludes it and its boxes are the hand's as much as its own).
    pub fn anchoring(&self) -> bool {
        self.active() && self.best_m > ANCHOR_UNTIL_HAND_M
    }

    pub fn route(&self) -> Option<&TouchRoute> {
        self.route.as_ref()
    }

    /// Enter the stage. `route` is the touch route known now (built in, or from the LLM's
    /// identification); a better one may come later with [`ReachStage::set_route`].
    /// Entered again for the object whose context was said (see [`SAME_OBJECT_M`]), the route
    /// heard then is kept and only the height and posture are said.
    pub fn enter(&mut self, t_s: f64, object: &str, target: &TargetBox, floor_y_m: Option<f32>, user_height_m: f32, route: TouchRoute) {
        let heard = self.heard.take().filter(|(o, at)| o == object && at.distance(target.centre_m()) <= SAME_OBJECT_M);
        let heard_route = self.route.take().filter(|_| heard.is_some()).map(|r| (r, self.route_from_llm));
        *self = ReachStage::default();
        self.returned = heard.is_some();
        self.heard = heard;
        self.phase = Some(Phase::Orienting);
        self.entered_s = t_s;
        self.best_at_s = t_s;
        self.best_m = f32::INFINITY;
        // Nothing of this stage has been heard yet.
        self.listening_until_s = f64::NEG_INFINITY;
        self.instructed_until_s = f64::NEG_INFINITY;
        self.object = object.to_string();
        self.zone = floor_y_m.map(|f| HeightZone::of((target.min_m[1] + target.max_m[1]) * 0.5 - f, user_height_m));
        let (route, from_llm) = heard_route.unwrap_or((route, false));
        self.route = Some(route);
        self.route_from_llm = from_llm;
        self.centre_m = target.centre_m();
    }

    /// Whether this entry returns to an object whose touch route and feel were said.
    pub fn returned(&self) -> bool {
        self.returned
    }

    /// Whether the LLM's touch route is still wanted: not on a return to an object whose route
    /// from the LLM the user heard.
    pub fn wants_llm_route(&self) -> bool {
        !(self.returned && self.route_from_llm)
    }

    /// A touch route from the LLM replaces the built-in one. Before the feel is said, it is
    /// said in the feel; after, it is said on its own, unless the user has heard its
    /// landmarks already: the LLM often
    /// names the same ones ("the small table edge, then the thermos cup") without the built-in
    /// route's "about 5 palms in", and in the study's hand stages that repeat (4 s, before any
    /// hand cue) followed the context in 13 of 28.
    pub fn set_route(&mut self, route: TouchRoute) -> Vec<ReachEvent> {
        // Before the feel, the route is said with it (the new one, then).
        let said = self.told_context && !self.feel_due;
        let heard = self.route.replace(route.clone()).filter(|_| self.told_route);
        self.route_from_llm = true;
        let nothing_new = heard.is_some_and(|h| same_landmarks(&h.anchors, &route.anchors) && (route.relation.trim().is_empty() || h.relation.trim().eq_ignore_ascii_case(route.relation.trim())));
        if said && self.active() && !nothing_new {
            return vec![ReachEvent::Say(SpeechClass::Description, Phrase::TouchRoute { anchors: route.anchors, relation: route.relation })];
        }
        Vec::new()
    }

    pub fn leave(&mut self) {
        self.phase = None;
    }

    /// "I can't feel it" after "reached": guide the hand on from where it is. Where "reached"
    /// was judged is not a touch any more (see [`MISSED_SPOT_M`]). False when nothing was
    /// reached.
    pub fn resume(&mut self, t_s: f64) -> bool {
        if self.phase != Some(Phase::Reached) {
            return false;
        }
        if let Some(p) = self.reached_palm_m.take() {
            if self.missed_m.len() >= MISSED_SPOTS {
                self.missed_m.remove(0);
            }
            self.missed_m.push(p);
        }
        self.phase = Some(Phase::Guiding);
        self.reached_fixes = 0;
        self.best_m = f32::INFINITY;
        self.best_at_s = t_s;
        self.settle = None;
        // The hand is where it was when "reached" was said: the first cue need not wait.
        self.cue_now();
        true
    }

    /// "I can't feel it" while the hand is being guided: the next cue is said as soon as the
    /// hand is seen, not after the usual interval.
    pub fn cue_now(&mut self) {
        if self.phase == Some(Phase::Guiding) {
            self.last_cue = None;
            self.instructed_until_s = f64::NEG_INFINITY;
        }
    }

    fn missed_here(&self, palm_m: Vec3) -> bool {
        self.missed_m.iter().any(|m| m.distance(palm_m) <= MISSED_SPOT_M)
    }

    /// A phrase was spoken until `until_s`: this stage's own sentences are heard out then.
    pub fn on_spoken(&mut self, phrase: &Phrase, until_s: f64) {
        // The scheduler's end of speech after this utterance (shorter than the last one's where
        // it cut that off).
        self.quiet_from_s = until_s;
        match phrase {
            Phrase::ReachContext { .. } => {
                self.spoken_until(until_s, true);
                // (Said again on "repeat", it does not put the feel off.)
                if self.feel_due {
                    self.feel_after_s = self.feel_after_s.min(until_s + FEEL_WAIT_S);
                }
            }
            Phrase::ReachTurn { .. } => self.spoken_until(until_s, true),
            Phrase::HandCue(_) => {
                self.spoken_until(until_s, true);
                self.cue_pending = false;
                self.feel_after_s = self.feel_after_s.min(until_s);
            }
            Phrase::ReachFeel { anchors, .. } => {
                // The route in it sends the hand nowhere the cues do not: the settle wait is
                // the cue's.
                self.spoken_until(until_s, false);
                self.feel_due = false;
                self.told_route |= !anchors.is_empty();
                self.heard = Some((self.object.clone(), self.centre_m));
            }
            // "Find the table edge first": said again, it sends the hand nowhere new; nor does
            // "hold your hand still" or "feel around it".
            Phrase::TouchRoute { .. } | Phrase::NotFelt | Phrase::FeelAround => self.spoken_until(until_s, false),
            // Not seen, the hand cannot be cued: the route and the feel are what helps now.
            Phrase::ShowHand | Phrase::HandOutOfView => self.feel_after_s = self.feel_after_s.min(until_s),
            _ => {}
        }
    }

    /// An utterance of this stage was spoken until `until_s` (the host's speech, estimated):
    /// the user cannot be expected to move the hand before hearing it out, so the search is
    /// judged from then. `asks_to_move`: it sends the hand or the body somewhere (the height,
    /// a turn, a cue), so the hand is judged settled only once it has moved after it.
    fn spoken_until(&mut self, until_s: f64, asks_to_move: bool) {
        if self.active() {
            self.best_at_s = self.best_at_s.max(until_s);
            self.listening_until_s = self.listening_until_s.max(until_s);
            if asks_to_move {
                self.instructed_until_s = self.instructed_until_s.max(until_s);
            }
            // The next cue is judged from the end of this one: a cue computed while the user is
            // still listening to the last one describes a hand that has not moved yet.
            if let Some((at, _)) = self.last_cue.as_mut() {
                *at = at.max(until_s);
            }
        }
    }

    /// The tactile description, again (the user asked).
    pub fn describe(&self) -> Option<Phrase> {
        self.route.as_ref().map(|r| Phrase::Tactile { description: r.description.clone(), generic: r.generic })
    }

    /// One frame while reaching: leaving, re-orientation, lost hand, failed search.
    pub fn on_frame(&mut self, t_s: f64, frame: &CameraFrame, target: &TargetBox, user_height_m: f32, act_from_s: f64) -> Vec<ReachEvent> {
        let mut out = Vec::new();
        if !self.active() || frame.tracking != TrackingState::Normal {
            return out;
        }
        // Offered once what came before is heard out: a correction cuts off what is being said.
        if self.feel_due && t_s >= self.feel_after_s.max(self.quiet_from_s) {
            match self.feel_phrase() {
                Some(feel) => {
                    // It drops a cue still waiting to be said: that cue is made again after it.
                    if std::mem::take(&mut self.cue_pending) {
                        self.last_cue = None;
                    }
                    out.push(ReachEvent::Say(SpeechClass::Correction, feel));
                }
                None => {
                    self.feel_due = false;
                    self.heard = Some((self.object.clone(), self.centre_m));
                }
            }
        }
        let p = frame.world_from_camera.translation();
        let camera_m = Vec2::new(p.x, p.z);
        let dwelt = t_s - self.entered_s >= MIN_DWELL_S;
        if dwelt && distance_to_box_m(camera_m, target) > reach_m(user_height_m) + EXIT_EXTRA_M {
            self.phase = None;
            out.push(ReachEvent::Say(SpeechClass::Correction, Phrase::MovedAway { object: self.object.clone() }));
            out.push(ReachEvent::BackToWalking);
            return out;
        }
        let Some(fw) = facing(frame.world_from_camera.rotation()) else {
            return out;
        };
        let c = target.centre_m();
        let to_target = Vec2::new(c.x - p.x, c.z - p.z);
        // A chest camera leaning over the object (a low one, reached for) may be level with it
        // or past it: its bearing from there says nothing about how the body faces it.
        let over_it = to_target.length() < ORIENT_OVER_M;
        // The bearing a turn changes is the one from the body's axis, not from the camera on
        // the chest in front of it: at arm's length the camera's exaggerates it by a third (a
        // thermos 40 degrees off read as 50, said as 10 o'clock, turned past, and so on back
        // and forth in the study's closed loop).
        let from_axis = Vec2::new(c.x, c.z) - crate::guide::walk::WalkGuide::body_m(camera_m, fw);
        let angle = if over_it { 0.0 } else { signed_angle_deg(fw, from_axis) };
        if self.facing_changed.is_none_or(|(_, f)| f.angle_to(fw).abs().to_degrees() >= ORIENT_TURNING_DEG) {
            self.facing_changed = Some((t_s, fw));
        }
        // Whether the user has stopped turning (the arrival, or the last turn asked for, said
        // where to face: while they turn, nothing is judged), or has been turning too long.
        // Standing still while an instruction is said and before the reaction to it is
        // listening, not having stopped: judged then, the arrival's own "at 2 o'clock" was
        // followed by "Turn to 2 o'clock" as the user started to turn, which stopped them.
        let stopped = t_s >= act_from_s + ORIENT_STILL_S && self.facing_changed.is_some_and(|(at, _)| t_s - at >= ORIENT_STILL_S);
        let asked_s = self.said_orient_s.unwrap_or(self.entered_s);
        let still = stopped || t_s - asked_s.max(act_from_s) >= ORIENT_WAIT_MAX_S;
        // Turned well away while reaching (an overshot turn), and stopped there: face it again first.
        if self.phase == Some(Phase::Guiding) && stopped && angle.abs() > REORIENT_DEG {
            self.phase = Some(Phase::Orienting);
            self.said_orient_s = None;
        }
        if self.phase == Some(Phase::Orienting) {
            // Facing it already while the arrival is still being heard: no turn is coming, so
            // the height and the feel can be said at once. (Once the user may act, a facing
            // that passes the target in a turn is no facing: wait for the turn to end.)
            let facing_it_listening = angle.abs() <= ORIENT_DONE_DEG && t_s < act_from_s;
            if !still && !facing_it_listening {
                return out;
            }
            if angle.abs() <= ORIENT_DONE_DEG || (angle.abs() < ORIENT_START_DEG && self.said_orient_s.is_none()) {
                self.phase = Some(Phase::Guiding);
                self.last_hand_s.get_or_insert(t_s);
                if !self.told_context {
                    out.extend(self.context());
                }
            } else if self.said_orient_s.is_none_or(|s| t_s - s >= ORIENT_REPEAT_S) {
                self.said_orient_s = Some(t_s);
                // "A little" is a small turn; a larger one is said as a clock hour, so it is
                // made in one go rather than a little at a time.
                let phrase = if angle.abs() >= ORIENT_CLOCK_DEG {
                    Phrase::TurnTo { clock: clock_hour(angle) }
                } else {
                    Phrase::ReachTurn { side: if angle > 0.0 { Side::Right } else { Side::Left } }
                };
                out.push(ReachEvent::Say(SpeechClass::Progress, phrase));
            }
            return out;
        }
        let since_hand = t_s - self.last_hand_s.unwrap_or(self.entered_s).max(self.listening_until_s);
        if since_hand >= HAND_LOST_S && self.said_show_hand_s.is_none_or(|s| t_s - s >= SHOW_HAND_REPEAT_S) {
            self.said_show_hand_s = Some(t_s);
            // Near an object the camera cannot see, the hand cannot be seen either: asking to
            // hold it up in front would take it away from the object.
            // Sent toward it by a cue, or last seen close to it.
            let sent = self.last_cue.is_some() || self.filter.and_then(|f| f.value()).is_some_and(|h| distance_to_box(h, target) <= HAND_NEAR_UNSEEN_M);
            let unseen = sent && !in_view(frame, target);
            let phrase = if unseen { Phrase::HandOutOfView } else { Phrase::ShowHand };
            out.push(ReachEvent::Say(SpeechClass::Progress, phrase));
            // Where the camera cannot guide the hand, the touch route can: what to find first
            // (in the feel, which follows this, while that is still to be said).
            if unseen && !self.told_route && !self.feel_due {
                if let Some(r) = self.route.as_ref().filter(|r| !r.anchors.is_empty()) {
                    self.told_route = true;
                    out.push(ReachEvent::Say(SpeechClass::Description, Phrase::TouchRoute { anchors: r.anchors.clone(), relation: r.relation.clone() }));
                }
            }
        }
        if t_s - self.best_at_s >= NO_PROGRESS_S {
            self.phase = None;
            out.push(ReachEvent::Say(SpeechClass::Correction, Phrase::ReachRetry { object: self.object.clone() }));
            out.push(ReachEvent::BackToWalking);
        }
        out
    }

    /// Height and posture: said once, on facing the target. The touch route and the gist of
    /// the feel follow the first hand cue (`feel_phrase`): said first, in one sentence with the
    /// height, they kept the hand still for about 10 s (the first cue came a median 18 s after
    /// "within reach" in the study's traces, docs/study.md), and the study's participants act
    /// on a sentence once they have heard it out.
    fn context(&mut self) -> Vec<ReachEvent> {
        self.told_context = true;
        let posture = self.zone.and_then(|zone| match zone {
            HeightZone::Ankle | HeightZone::Knee => Some(Posture::Squat),
            HeightZone::AboveHead => Some(Posture::ReachUp),
            _ => None,
        });
        // Back at the object after a retry or a walk away, the route and the feel were heard
        // (the height and posture are needed again: the user may have stood up).
        self.told_route = self.returned;
        self.feel_due = !self.returned;
        self.feel_after_s = f64::INFINITY;
        // Correction class: said before any hand cue (one waiting item per class would let the
        // first cue replace it), and it is what the user needs first at this scale.
        vec![ReachEvent::Say(SpeechClass::Correction, Phrase::ReachContext { zone: self.zone, posture })]
    }

    /// The touch route (unless the user has heard it) and the gist of how the object feels:
    /// the route as it is now, which may be the LLM's by then. `None` when there is neither.
    /// Said as a correction, as the height: next, before the next hand cue.
    fn feel_phrase(&self) -> Option<Phrase> {
        let route = self.route.as_ref()?;
        let (anchors, relation) = if self.told_route { (Vec::new(), String::new()) } else { (route.anchors.clone(), route.relation.clone()) };
        // The gist: this is said while the user is reaching, so it must be short; "describe
        // it" gives the whole description.
        let tactile = (!route.description.is_empty()).then(|| (tactile_gist(&route.description), route.generic));
        (!anchors.is_empty() || tactile.is_some()).then_some(Phrase::ReachFeel { anchors, relation, tactile })
    }

    /// A hand pose while reaching, with the depth frame it was seen in.
    pub fn on_hand(&mut self, t_s: f64, pose: &HandPose, depth: &CameraFrame, target: &TargetBox, user_height_m: f32) -> Vec<ReachEvent> {
        let mut out = Vec::new();
        if self.phase != Some(Phase::Guiding) || depth.tracking != TrackingState::Normal {
            return out;
        }
        let Some(hand) = lift_hand(pose, depth) else {
            return out;
        };
        let camera = depth.world_from_camera.translation();
        let target_far = Vec3::from_array(target.max_m).distance(camera).max(Vec3::from_array(target.min_m).distance(camera));
        if hand.range_m > target_far + BEHIND_TARGET_M {
            return out; // the lift went past the hand to what is behind it
        }
        let filter = self.filter.get_or_insert_with(|| OneEuro::new(1.5, 4.0, 1.0));
        if let (Some(prev), Some(last_s)) = (filter.value(), self.last_hand_s) {
            if prev.distance(hand.point_m) > JUMP_M && t_s - last_s < JUMP_WINDOW_S {
                self.jumps += 1;
                if self.jumps < JUMPS_TO_ACCEPT {
                    return out;
                }
                filter.reset();
            }
        }
        self.jumps = 0;
        self.last_hand_s = Some(t_s);
        let smoothed = filter.filter(t_s, hand.point_m);
        // Reached is judged by the palm centre as lifted (not smoothed: a touch must not wait).
        let palm = hand.palm_m.unwrap_or(hand.point_m);
        let missed_here = self.missed_here(palm);
        if distance_to_box(palm, target) <= REACHED_M - LIFT_MARGIN_M && !missed_here {
            self.reached_fixes += 1;
            if self.reached_fixes >= REACHED_FIXES {
                self.phase = Some(Phase::Reached);
                self.reached_palm_m = Some(palm);
                // Safety: said at once and never displaced by a later warning (one waiting item
                // per class), since the user must stop moving the hand and take the object.
                out.push(ReachEvent::Say(SpeechClass::Safety, Phrase::Reached { object: self.object.clone() }));
                out.push(ReachEvent::Reached);
                return out;
            }
        } else {
            self.reached_fixes = 0;
        }
        let d = distance_to_box(smoothed, target);
        if d < self.best_m - PROGRESS_M {
            self.best_m = d;
            self.best_at_s = t_s;
        }
        let Some(fw) = facing(depth.world_from_camera.rotation()) else {
            return out;
        };
        // Toward where the hand is guided in (above what the object stands on, `guide.rs`).
        let o = body_frame(offset_to_aim(smoothed, target), fw);
        self.offset_body = Some(o);
        let cue = self.cues.cue(o, user_height_m);
        if self.settle.is_none_or(|(p, _)| p.distance(smoothed) > SETTLED_M) {
            self.settle = Some((smoothed, t_s));
        }
        let due = self.settled(t_s)
            && match &self.last_cue {
                None => true,
                Some((at, last)) => t_s - at >= CUE_INTERVAL_S && (*last != cue || t_s - at >= CUE_REPEAT_S),
            };
        if due && !cue.is_empty() {
            self.last_cue = Some((t_s, cue.clone()));
            self.cue_pending = true;
            out.push(ReachEvent::Say(SpeechClass::Progress, Phrase::HandCue(cue)));
        } else if due && missed_here && self.said_feel_around_s.is_none_or(|s| t_s - s >= FEEL_AROUND_REPEAT_S) {
            // Nothing to steer by: as far as the camera can tell the hand is at the object,
            // and the user has said it is not. It is within a palm or two; touch finds it.
            self.last_cue = Some((t_s, cue));
            self.said_feel_around_s = Some(t_s);
            out.push(ReachEvent::Say(SpeechClass::Progress, Phrase::FeelAround));
        }
        out
    }

    /// Whether the hand is where the last instruction sent it, so a cue from it is not stale.
    /// A cue computed while the hand still moves (to the height the context gave, in a squat,
    /// or by the last cue) describes where it was: the study's participants were sent two
    /// forearms lower from a hand already lowered to the knee, onto the floor and out of view.
    /// The hand has settled once it moved after the instruction was heard out and then stayed
    /// still a moment; a hand that did not need to move, once `CUE_INTERVAL_S` has passed.
    /// A sentence that moves nothing (the touch route said again) does not restart the wait:
    /// it did, and a participant left without a cue began to sweep by touch, so the hand
    /// never stood still again before the wait's end.
    fn settled(&self, t_s: f64) -> bool {
        let heard_s = t_s - self.instructed_until_s;
        let Some((_, still_since_s)) = self.settle else {
            return false;
        };
        let still = t_s - still_since_s >= SETTLED_S;
        let moved_since_heard = still_since_s > self.instructed_until_s;
        (still && (moved_since_heard || heard_s >= CUE_INTERVAL_S)) || heard_s >= CUE_INTERVAL_S + SETTLE_WAIT_MAX_S
    }

    pub fn snapshot(&self) -> ReachSnapshot {
        ReachSnapshot {
            phase: self.phase,
            hand_m: self.filter.and_then(|f| f.value()).map(|v| v.to_array()),
            offset_body_m: self.offset_body.map(|v| v.to_array()),
            route: self.route.clone(),
        }
    }
}

/// The first clause or two of a tactile description, at most `TACTILE_GIST_WORDS` words: "Stainless
/// steel, with tall cylinder, cool smooth metal, ..." -> "Stainless steel, with tall cylinder".
pub fn tactile_gist(description: &str) -> String {
    const TACTILE_GIST_WORDS: usize = 8;
    const ENOUGH_WORDS: usize = 6;
    let mut out = String::new();
    let mut words = 0;
    for clause in description.split([',', '.', ';', '\u{ff0c}', '\u{3002}', '\u{ff1b}']).map(str::trim).filter(|c| !c.is_empty()) {
        let n = clause.split_whitespace().count().max(1);
        if !out.is_empty() && (words >= ENOUGH_WORDS || words + n > TACTILE_GIST_WORDS) {
            break;
        }
        if !out.is_empty() {
            out.push_str(if clause.is_ascii() { ", " } else { "\u{ff0c}" });
        }
        if out.is_empty() && n > TACTILE_GIST_WORDS {
            out = clause.split_whitespace().take(TACTILE_GIST_WORDS).collect::<Vec<_>>().join(" ");
            break;
        }
        out.push_str(clause);
        words += n;
    }
    out
}

/// The same touch landmarks, in the same order, as said: case, spacing, a leading article and
/// end punctuation aside, as labels are compared (`vocab::normalise`; "small table edge" is
/// said as "the small table edge", as the LLM names it).
fn same_landmarks(heard: &[String], new: &[String]) -> bool {
    use crate::ground::vocab::normalise;
    heard.len() == new.len() && heard.iter().zip(new).all(|(a, b)| normalise(a) == normalise(b))
}

/// Whether the centre of the target box's image is in the camera's image.
fn in_view(frame: &CameraFrame, target: &TargetBox) -> bool {
    let camera_from_world = frame.world_from_camera.to_affine().inverse();
    project_box(&camera_from_world, frame, Vec3::from_array(target.min_m), Vec3::from_array(target.max_m)).is_some_and(|p| {
        let (u, v) = (0.5 * (p.box_norm[0] + p.box_norm[2]), 0.5 * (p.box_norm[1] + p.box_norm[3]));
        (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground::extract::tests::frame_with_boxes;
    use crate::input::{HandJoint, ImageOrigin, Pose};
    use crate::reach::guide::Amount;

    /// A cup 0.6 m ahead of the camera (at the origin, looking down -z), a little below it (in view).
    fn target() -> TargetBox {
        TargetBox { label: "cup".into(), min_m: [-0.04, -0.22, -0.64], max_m: [0.04, -0.02, -0.56] }
    }

    /// Depth with the cup and a hand-sized box at `hand` (camera frame), and the hand pose whose
    /// joints all sit on the hand's image position (Vision's bottom-left origin).
    fn scene(t: f64, hand: Option<Vec3>) -> (CameraFrame, Option<HandPose>) {
        let tb = target();
        let cup = ((Vec3::from_array(tb.min_m) + Vec3::from_array(tb.max_m)) * 0.5, Vec3::new(0.04, 0.10, 0.04));
        let mut boxes = vec![cup];
        if let Some(h) = hand {
            boxes.push((h, Vec3::new(0.04, 0.04, 0.01)));
        }
        let mut f = frame_with_boxes(3.0, &boxes);
        f.timestamp_s = t;
        let pose = hand.map(|h| {
            let front = Vec3::new(h.x, h.y, h.z + 0.01);
            let px = f.intrinsics.project(front).unwrap_or_default();
            let (x, y) = (px.x / f.intrinsics.width_px as f32, 1.0 - px.y / f.intrinsics.height_px as f32);
            HandPose {
                frame_timestamp_s: t,
                chirality: None,
                origin: ImageOrigin::BottomLeft,
                joints: (0..21).map(|_| HandJoint { x, y, confidence: 0.9, name: None }).collect(),
            }
        });
        (f, pose)
    }

    /// The scene at `t` with the camera turned `left_deg` to the left of the cup.
    fn at(t: f64, left_deg: f32) -> CameraFrame {
        let (mut f, _) = scene(t, None);
        f.world_from_camera = Pose::from_rotation_translation(glam::Quat::from_rotation_y(left_deg.to_radians()), Vec3::ZERO);
        f
    }

    fn said(events: &[ReachEvent]) -> Vec<Phrase> {
        events.iter().filter_map(|e| if let ReachEvent::Say(_, p) = e { Some(p.clone()) } else { None }).collect()
    }

    /// The stage entered at 0 s for the cup, with no touch route or description yet.
    fn entered_bare() -> ReachStage {
        let mut s = ReachStage::default();
        s.enter(
            0.0,
            "cup",
            &target(),
            None,
            1.7,
            TouchRoute { anchors: vec![], relation: String::new(), nearby: vec![], description: String::new(), generic: true },
        );
        s
    }

    fn entered() -> (ReachStage, Vec<ReachEvent>) {
        let mut s = ReachStage::default();
        let route = TouchRoute {
            anchors: vec!["the table edge".into(), "cup".into()],
            relation: String::new(),
            nearby: vec![],
            description: "Smooth.".into(),
            generic: true,
        };
        // Entered a second before the tests' clock starts, standing still facing the cup: the
        // stage waits for the user to stand still before it judges the facing.
        s.enter(-1.0, "cup", &target(), Some(-1.2), 1.7, route);
        let mut ev = Vec::new();
        for t in [-0.9, -0.5, -0.05] {
            let (f, _) = scene(t, None);
            ev.extend(s.on_frame(t, &f, &target(), 1.7, f64::NEG_INFINITY));
        }
        (s, ev)
    }

    fn a_cue() -> Phrase {
        Phrase::HandCue(HandCue { lateral: Some((Side::Left, Amount::Palms(1))), vertical: None, forward: None })
    }

    /// What the stage says on a frame at `t` (no hand in view, facing the cup).
    fn frame_at(s: &mut ReachStage, t: f64) -> Vec<Phrase> {
        let (f, _) = scene(t, None);
        said(&s.on_frame(t, &f, &target(), 1.7, f64::NEG_INFINITY))
    }

    /// A hand cue heard out at `t` (the context's said before): what the stage says on the
    /// next frame. A feel it says is then spoken.
    fn after_a_cue(s: &mut ReachStage, t: f64) -> Vec<Phrase> {
        s.on_spoken(&a_cue(), t);
        let told = frame_at(s, t + 0.05);
        for p in told.iter().filter(|p| matches!(p, Phrase::ReachFeel { .. })) {
            s.on_spoken(p, t + 3.0);
        }
        told
    }

    #[test]
    fn an_llm_route_with_the_landmarks_heard_is_not_said_again() {
        let (mut s, ev) = entered();
        assert!(matches!(&said(&ev)[..], [Phrase::ReachContext { .. }]));
        assert!(matches!(&after_a_cue(&mut s, 0.5)[..], [Phrase::ReachFeel { anchors, .. }] if anchors.len() == 2));
        let route = |anchors: &[&str], relation: &str| TouchRoute {
            anchors: anchors.iter().map(|a| a.to_string()).collect(),
            relation: relation.into(),
            nearby: vec![],
            description: "Cool metal.".into(),
            generic: false,
        };
        // The same landmarks, differently cased or with an article, with no placement: nothing
        // new to hear (both are said "Find the table edge, then the cup").
        assert!(s.set_route(route(&["The table edge", "the cup "], "")).is_empty());
        assert_eq!(s.route().map(|r| r.description.clone()), Some("Cool metal.".to_string()), "the LLM's route is kept all the same");
        // The same landmarks with a placement the user has not heard: said.
        let placed = s.set_route(route(&["the table edge", "cup"], "two palms in, left of the mug"));
        assert!(matches!(&said(&placed)[..], [Phrase::TouchRoute { relation, .. }] if relation.contains("mug")), "{placed:?}");
        // Other landmarks: said.
        let other = s.set_route(route(&["the shelf edge", "cup"], ""));
        assert!(matches!(&said(&other)[..], [Phrase::TouchRoute { .. }]), "{other:?}");
        // Before the context is said, the route waits for it; after the height and before
        // the first cue, it is said with the feel.
        let mut quiet = entered_bare();
        assert!(quiet.set_route(route(&["the shelf edge", "cup"], "")).is_empty());
        let (mut s, _) = entered();
        assert!(s.set_route(route(&["the shelf edge", "cup"], "")).is_empty());
        let feel = after_a_cue(&mut s, 0.5);
        assert!(matches!(&feel[..], [Phrase::ReachFeel { anchors, .. }] if anchors[0] == "the shelf edge"), "the LLM's: {feel:?}");
    }

    #[test]
    fn back_at_the_same_object_after_a_retry_only_the_height_is_said_again() {
        let (mut s, ev) = entered();
        assert!(matches!(&said(&ev)[..], [Phrase::ReachContext { .. }]));
        assert!(matches!(&after_a_cue(&mut s, 0.5)[..], [Phrase::ReachFeel { anchors, tactile: Some(_), .. }] if !anchors.is_empty()));
        assert!(!s.returned());
        // The hand search failed (or the user walked away); the walk brought them back.
        let bare = TouchRoute { anchors: vec!["somewhere else".into()], relation: String::new(), nearby: vec![], description: "Rough.".into(), generic: true };
        let face = |s: &mut ReachStage, from: f64, target: &TargetBox| {
            let mut ev = Vec::new();
            for t in [from, from + 0.4, from + 0.85] {
                let (f, _) = scene(t, None);
                ev.extend(s.on_frame(t, &f, target, 1.7, f64::NEG_INFINITY));
            }
            said(&ev)
        };
        s.enter(30.0, "cup", &target(), Some(-1.2), 1.7, bare.clone());
        assert!(s.returned());
        let again = face(&mut s, 30.1, &target());
        assert!(matches!(&again[..], [Phrase::ReachContext { zone: Some(_), .. }]), "the height alone: {again:?}");
        assert!(after_a_cue(&mut s, 31.5).is_empty(), "no route or feel after the first cue either");
        assert_eq!(s.route().map(|r| r.anchors.clone()), Some(vec!["the table edge".to_string(), "cup".to_string()]), "the route heard is kept");
        assert!(s.wants_llm_route(), "the LLM's route never came: asked for again");
        let llm = TouchRoute { anchors: vec!["the mug".into()], relation: "left of it".into(), nearby: vec![], description: "Cool metal.".into(), generic: false };
        let told = s.set_route(llm);
        assert!(matches!(&said(&told)[..], [Phrase::TouchRoute { .. }]), "a new route is said: {told:?}");
        s.enter(45.0, "cup", &target(), Some(-1.2), 1.7, bare.clone());
        assert!(s.returned() && !s.wants_llm_route(), "the LLM's route was heard");
        assert_eq!(s.route().map(|r| r.anchors.clone()), Some(vec!["the mug".to_string()]));
        // Another object (a new lock half a metre away): everything is said.
        let mut other = target();
        for k in [0, 2] {
            other.min_m[k] += 0.5;
            other.max_m[k] += 0.5;
        }
        s.enter(60.0, "cup", &other, Some(-1.2), 1.7, bare.clone());
        assert!(!s.returned());
        assert_eq!(s.route().map(|r| r.anchors.clone()), Some(vec!["somewhere else".to_string()]));
        // Entered but left before facing it: nothing was heard of the new one, so a return to
        // it is a first time too.
        s.enter(90.0, "cup", &other, Some(-1.2), 1.7, bare);
        assert!(!s.returned(), "its context was never said");
    }

    #[test]
    fn facing_the_target_gives_the_height_first_and_the_route_and_feel_after_the_first_cue() {
        let (mut s, ev) = entered();
        assert_eq!(s.phase, Some(Phase::Guiding));
        let p = said(&ev);
        assert!(matches!(&p[..], [Phrase::ReachContext { zone: Some(_), .. }]), "the height alone: {p:?}");
        // Heard out at 2 s; a cue said from 3 s to 4 s: the route and the feel follow it, not
        // cutting it off, offered until spoken, and once.
        s.on_spoken(&p[0], 2.0);
        assert!(frame_at(&mut s, 2.5).is_empty());
        s.on_spoken(&a_cue(), 4.0);
        assert!(frame_at(&mut s, 3.9).iter().all(|p| !matches!(p, Phrase::ReachFeel { .. })), "not while the cue is said");
        let feel = frame_at(&mut s, 4.05);
        assert!(matches!(&feel[..], [Phrase::ReachFeel { anchors, tactile: Some(_), .. }] if anchors.len() == 2), "{feel:?}");
        assert_eq!(frame_at(&mut s, 4.1), feel, "offered again until spoken (a later correction may have replaced it)");
        s.on_spoken(&feel[0], 8.0);
        assert!(frame_at(&mut s, 9.0).iter().all(|p| !matches!(p, Phrase::ReachFeel { .. })), "once");
        // "Repeat" says the height again: the feel is not put off by it.
        let (mut s, ev) = entered();
        s.on_spoken(&said(&ev)[0], 2.0);
        s.on_spoken(&said(&ev)[0], 5.0);
        assert!(frame_at(&mut s, 2.0 + FEEL_WAIT_S + 0.05).iter().any(|p| matches!(p, Phrase::ReachFeel { .. })));
        // No cue (the hand not seen): the route and the feel come `FEEL_WAIT_S` after the height.
        let (mut s, ev) = entered();
        s.on_spoken(&said(&ev)[0], 2.0);
        assert!(frame_at(&mut s, 2.0 + FEEL_WAIT_S - 0.1).iter().all(|p| !matches!(p, Phrase::ReachFeel { .. })));
        assert!(frame_at(&mut s, 2.0 + FEEL_WAIT_S + 0.05).iter().any(|p| matches!(p, Phrase::ReachFeel { .. })));
        assert_eq!(
            tactile_gist("Stainless steel, with tall cylinder, cool smooth metal, slightly textured screw lid."),
            "Stainless steel, with tall cylinder, cool smooth metal"
        );
        assert_eq!(tactile_gist("About a hand tall, smooth and cool, metal, tall cylinder"), "About a hand tall, smooth and cool");
        assert_eq!(tactile_gist("smooth"), "smooth");
        assert_eq!(tactile_gist("a b c d e f g h i j"), "a b c d e f g h");
        assert_eq!(tactile_gist(""), "");
    }

    #[test]
    fn a_turned_body_is_turned_toward_the_target_first() {
        let mut s = entered_bare();
        let (mut f, _) = scene(0.1, None);
        // Camera turned 35 degrees left: the cup is a little to the right. Nothing is said
        // before the user has stood still a moment (they may still be turning as asked).
        f.world_from_camera = Pose::from_rotation_translation(glam::Quat::from_rotation_y(35f32.to_radians()), Vec3::ZERO);
        assert!(said(&s.on_frame(0.1, &f, &target(), 1.7, f64::NEG_INFINITY)).is_empty());
        let p = said(&s.on_frame(1.0, &f, &target(), 1.7, f64::NEG_INFINITY));
        assert_eq!(p, vec![Phrase::ReachTurn { side: Side::Right }]);
        assert_eq!(s.phase, Some(Phase::Orienting));
    }

    #[test]
    fn the_turn_asked_for_is_the_bodys_not_the_chest_cameras() {
        // The camera (on the chest, 12 cm in front of the body's axis) turned 50 degrees left of
        // the cup 0.6 m ahead of it: from the axis the cup is 42 degrees off, a small turn to the
        // right, not "Turn to 2 o'clock" (which, with the usual over-rotation, turns past it).
        let mut s = entered_bare();
        assert!(said(&s.on_frame(0.1, &at(0.1, 50.0), &target(), 1.7, f64::NEG_INFINITY)).is_empty());
        assert_eq!(said(&s.on_frame(1.0, &at(1.0, 50.0), &target(), 1.7, f64::NEG_INFINITY)), vec![Phrase::ReachTurn { side: Side::Right }]);
    }

    #[test]
    fn a_large_turn_is_a_clock_hour_not_repeated_while_it_is_made() {
        let mut s = entered_bare();
        // Turned 90 degrees left: "Turn to 3 o'clock", in one go.
        assert!(said(&s.on_frame(0.1, &at(0.1, 90.0), &target(), 1.7, f64::NEG_INFINITY)).is_empty());
        assert_eq!(said(&s.on_frame(1.0, &at(1.0, 90.0), &target(), 1.7, f64::NEG_INFINITY)), vec![Phrase::TurnTo { clock: 3 }]);
        // Turning toward it (slowly, 20 degrees a second) for 3 s: not told again.
        let mut t = 1.0;
        while t < 4.0 {
            t += 1.0 / 30.0;
            let p = said(&s.on_frame(t, &at(t, 90.0 - 20.0 * (t - 1.0) as f32), &target(), 1.7, f64::NEG_INFINITY));
            assert!(p.is_empty(), "told again while turning at {t:.2}: {p:?}");
        }
        // Stopped at 30 degrees left, short of the 15 that count as facing it: told the rest,
        // once, after standing still a moment.
        let mut told = Vec::new();
        while t < 6.9 {
            t += 1.0 / 30.0;
            told.extend(said(&s.on_frame(t, &at(t, 30.0), &target(), 1.7, f64::NEG_INFINITY)));
        }
        assert_eq!(told, vec![Phrase::ReachTurn { side: Side::Right }]);
    }

    /// Entered at 0 s without a touch route: what is said while the user faces `yaw(t)` degrees
    /// left of the target until `until_s`, able to act on what was said from `act_from_s`.
    fn told_while_facing(until_s: f64, act_from_s: f64, yaw: impl Fn(f64) -> f32) -> Vec<Phrase> {
        let mut s = ReachStage::default();
        let route = TouchRoute { anchors: vec![], relation: String::new(), nearby: vec![], description: String::new(), generic: true };
        s.enter(0.0, "cup", &target(), None, 1.7, route);
        let mut told = Vec::new();
        let mut t = 0.0;
        while t < until_s {
            t += 1.0 / 30.0;
            told.extend(said(&s.on_frame(t, &at(t, yaw(t)), &target(), 1.7, act_from_s)));
        }
        told
    }

    #[test]
    fn standing_still_while_the_arrival_is_said_is_not_judged_as_facing() {
        // Entered 90 degrees off (the arrival said "at 3 o'clock"); the user stands still while
        // it is said and reacts (until 4 s), then turns right onto it in 1.5 s.
        let told = told_while_facing(7.0, 4.0, |t| if t < 4.0 { 90.0 } else { (90.0 - 60.0 * (t - 4.0) as f32).max(0.0) });
        assert!(!told.iter().any(|p| matches!(p, Phrase::TurnTo { .. } | Phrase::ReachTurn { .. })), "not told to turn while listening: {told:?}");
        assert!(told.iter().any(|p| matches!(p, Phrase::ReachContext { .. })), "facing it: {told:?}");
    }

    #[test]
    fn a_turn_that_passes_the_target_is_not_taken_for_facing_it() {
        // 90 degrees off; the user turns right at 60 degrees a second through the target and
        // on to 40 degrees past it, then stands. Facing it for a moment mid-turn is not facing
        // it: the turn back comes once they stand, and the context only after that.
        let told = told_while_facing(5.0, 0.0, |t| (90.0 - 60.0 * t as f32).max(-40.0));
        assert!(matches!(told.first(), Some(Phrase::TurnTo { .. } | Phrase::ReachTurn { side: Side::Left })), "{told:?}");
        assert!(!told.iter().any(|p| matches!(p, Phrase::ReachContext { .. })), "{told:?}");
    }

    #[test]
    fn the_hand_is_guided_in_palms_without_flipping_and_reached_within_10_cm() {
        let (mut s, _) = entered();
        let tb = target();
        let mut t = 0.1;
        let mut cues = Vec::new();
        let mut reached_at = None;
        // From 25 cm left of the cup, moving right, with +-2 cm lateral jitter near the end.
        for i in 0..40 {
            t += 0.1;
            let x = (-0.30 + 0.01 * i as f32).min(-0.06) + if i % 2 == 0 { 0.015 } else { -0.015 };
            let (f, pose) = scene(t, Some(Vec3::new(x, -0.12, -0.50)));
            let ev = s.on_hand(t, pose.as_ref().expect("pose"), &f, &tb, 1.7);
            for p in said(&ev) {
                if let Phrase::HandCue(c) = p {
                    cues.push(c);
                }
            }
            if ev.contains(&ReachEvent::Reached) {
                reached_at = Some(i);
                break;
            }
        }
        assert!(!cues.is_empty());
        assert!(cues.iter().all(|c| c.lateral.is_none_or(|(side, _)| side == Side::Right)), "flipped: {cues:?}");
        assert!(matches!(cues[0].lateral, Some((Side::Right, Amount::Palms(2..=3)))), "{:?}", cues[0]);
        assert_eq!(reached_at, None, "6 cm beside the cup and 6 cm in front is not a touch");
        // Now the hand reaches the cup's side.
        let mut reached = false;
        for _ in 0..3 {
            t += 0.1;
            let (f, pose) = scene(t, Some(Vec3::new(-0.06, -0.12, -0.58)));
            reached |= s.on_hand(t, pose.as_ref().expect("pose"), &f, &tb, 1.7).contains(&ReachEvent::Reached);
        }
        assert!(reached);
        assert_eq!(s.phase, Some(Phase::Reached));
    }

    #[test]
    fn where_the_user_felt_nothing_is_not_a_touch_again() {
        let (mut s, _) = entered();
        let tb = target();
        let mut t = 0.0;
        let hold_at = |s: &mut ReachStage, hand: Vec3, from_s: f64, until_s: f64| {
            let mut ev = Vec::new();
            let mut t = from_s;
            while t < until_s {
                t += 0.1;
                let (f, pose) = scene(t, Some(hand));
                ev.extend(s.on_hand(t, pose.as_ref().expect("pose"), &f, &tb, 1.7));
            }
            ev
        };
        // The hand at the cup's left side: reached.
        let left = Vec3::new(-0.06, -0.12, -0.58);
        assert!(hold_at(&mut s, left, t, 0.5).contains(&ReachEvent::Reached));
        t = 0.5;
        // "I can't feel it": guided on, and the same spot is no touch.
        assert!(s.resume(t));
        assert!(!s.resume(t), "only once per touch said");
        assert_eq!(s.phase, Some(Phase::Guiding));
        let ev = hold_at(&mut s, left, t, 6.0);
        assert!(!ev.contains(&ReachEvent::Reached), "{ev:?}");
        // Nothing to steer by there: the user is told to feel around it, not left in silence,
        // and not every few seconds.
        assert_eq!(said(&ev).iter().filter(|p| **p == Phrase::FeelAround).count(), 1, "{ev:?}");
        t = 6.0;
        // The hand on the cup's other side: that is a touch.
        assert!(hold_at(&mut s, Vec3::new(0.06, -0.12, -0.58), t, 6.5).contains(&ReachEvent::Reached));
        assert_eq!(s.phase, Some(Phase::Reached));
    }

    #[test]
    fn a_hand_still_moving_after_an_instruction_is_cued_only_where_it_stops() {
        let (mut s, _) = entered();
        let tb = target();
        // The context ("at waist height ...") is heard out at 0.5 s. The hand waits 25 cm left
        // of the cup through the reaction, moves right from 1.5 s to 2.5 s, and stops 10 cm
        // left of it (6 cm from its side).
        s.spoken_until(0.5, true);
        let x_at = |t: f64| if t < 1.5 { -0.25 } else if t < 2.5 { -0.25 + 0.15 * (t - 1.5) as f32 } else { -0.10 };
        let mut cues = Vec::new();
        let mut t = 0.0;
        while t < 4.0 {
            t += 0.1;
            let (f, pose) = scene(t, Some(Vec3::new(x_at(t), -0.12, -0.50)));
            for p in said(&s.on_hand(t, pose.as_ref().expect("pose"), &f, &tb, 1.7)) {
                if let Phrase::HandCue(c) = p {
                    cues.push((t, c));
                }
            }
        }
        let (at, first) = cues.first().expect("a cue once the hand stopped");
        assert!(*at >= 2.5, "cued at {at:.1} s, while the hand still moved: {first:?}");
        assert_eq!(first.lateral, Some((Side::Right, Amount::Palms(1))), "from where it stopped, not from where it was: {first:?}");
    }

    #[test]
    fn a_sentence_that_moves_nothing_does_not_hold_back_the_cue() {
        let (mut s, _) = entered();
        let tb = target();
        // The height is heard out at 0.5 s; the hand moves from 1.5 s to 2.5 s and stops. The
        // touch route, said again from 2.6 s, is heard out at 5 s; from 3.2 s the user, still
        // without a cue, sweeps by touch (the hand never stands still again).
        s.spoken_until(0.5, true);
        let x_at = |t: f64| match t {
            t if t < 1.5 => -0.25,
            t if t < 2.5 => -0.25 + 0.15 * (t - 1.5) as f32,
            t if t < 3.2 => -0.10,
            t => -0.10 + 0.08 * ((t - 3.2) * 3.0).sin() as f32,
        };
        let mut first_cue = None;
        let mut t: f64 = 0.0;
        while t < 6.0 && first_cue.is_none() {
            t += 0.1;
            if (t - 2.6).abs() < 0.05 {
                s.spoken_until(5.0, false);
            }
            let (f, pose) = scene(t, Some(Vec3::new(x_at(t), -0.12, -0.50)));
            if said(&s.on_hand(t, pose.as_ref().expect("pose"), &f, &tb, 1.7)).iter().any(|p| matches!(p, Phrase::HandCue(_))) {
                first_cue = Some(t);
            }
        }
        let at = first_cue.expect("a cue");
        assert!((2.5..3.3).contains(&at), "cued at {at:.1} s: held back by the touch route, then by the sweep");
    }

    #[test]
    fn a_lost_hand_is_asked_for_and_a_stalled_search_goes_back_to_walking() {
        let (mut s, _) = entered();
        let tb = target();
        let mut t = 0.1;
        let mut asked = false;
        let mut back = false;
        while t < 30.0 && !back {
            t += 0.1;
            let (f, _) = scene(t, None);
            let ev = s.on_frame(t, &f, &tb, 1.7, f64::NEG_INFINITY);
            asked |= said(&ev).contains(&Phrase::ShowHand);
            back |= ev.contains(&ReachEvent::BackToWalking);
        }
        assert!(asked);
        // (entered at -1 s)
        assert!(back && t >= NO_PROGRESS_S - 1.0, "gave up at {t}");
        assert!(!s.active());
    }

    #[test]
    fn a_hand_not_shown_while_the_height_and_the_route_are_said_is_asked_for_only_after_them() {
        let (mut s, _) = entered();
        let tb = target();
        // The context is heard until 9 s.
        s.spoken_until(9.0, true);
        let mut asked_at = None;
        let mut t = 0.1;
        while t < 20.0 && asked_at.is_none() {
            t += 0.1;
            let (f, _) = scene(t, None);
            if said(&s.on_frame(t, &f, &tb, 1.7, f64::NEG_INFINITY)).contains(&Phrase::ShowHand) {
                asked_at = Some(t);
            }
        }
        let asked_at = asked_at.expect("asked for the hand in the end");
        assert!((9.0 + HAND_LOST_S..9.0 + HAND_LOST_S + 0.2).contains(&asked_at), "asked at {asked_at}");
    }

    #[test]
    fn a_body_turned_away_while_reaching_is_turned_back_without_the_context_again() {
        let (mut s, ev) = entered();
        assert!(said(&ev).iter().any(|p| matches!(p, Phrase::ReachContext { .. })));
        // Overshot a turn: now 90 degrees left of the cup, standing still.
        let mut told = Vec::new();
        for k in 0..30 {
            let t = 0.1 * k as f64;
            told.extend(said(&s.on_frame(t, &at(t, 90.0), &target(), 1.7, f64::NEG_INFINITY)));
        }
        assert_eq!(told, vec![Phrase::TurnTo { clock: 3 }]);
        assert_eq!(s.phase, Some(Phase::Orienting));
        // Facing it again: guided on, the context not repeated.
        let mut told = Vec::new();
        for k in 30..45 {
            let t = 0.1 * k as f64;
            told.extend(said(&s.on_frame(t, &at(t, 0.0), &target(), 1.7, f64::NEG_INFINITY)));
        }
        assert_eq!(s.phase, Some(Phase::Guiding));
        assert!(!told.iter().any(|p| matches!(p, Phrase::ReachContext { .. })), "{told:?}");
    }

    /// A hand seen left of and above the cup from `from` on, 10 Hz, until a cue is said for it
    /// (within 5 s): when.
    fn cue_the_hand(s: &mut ReachStage, from: f64) -> f64 {
        let mut t = from;
        while t < from + 5.0 {
            t += 0.1;
            let (f, pose) = scene(t, Some(Vec3::new(-0.25, -0.12, -0.50)));
            if said(&s.on_hand(t, pose.as_ref().expect("pose"), &f, &target(), 1.7)).iter().any(|p| matches!(p, Phrase::HandCue(_))) {
                return t;
            }
        }
        panic!("no cue within 5 s of {from} s");
    }

    #[test]
    fn a_hand_sent_toward_an_object_out_of_view_is_not_asked_back_up() {
        let (mut s, _) = entered();
        let tb = target();
        // A cue sends the hand toward the cup...
        let mut t = cue_the_hand(&mut s, 0.2);
        // ...then the chest tilts up and away (as it does in a squat over a low object): the cup
        // and the hand near it are out of the camera's view.
        let mut told = Vec::new();
        while t < 12.0 {
            t += 0.1;
            let (mut f, _) = scene(t, None);
            f.world_from_camera = Pose::from_rotation_translation(glam::Quat::from_rotation_x(70f32.to_radians()), Vec3::ZERO);
            assert!(!in_view(&f, &tb));
            told.extend(said(&s.on_frame(t, &f, &tb, 1.7, f64::NEG_INFINITY)));
        }
        assert!(told.contains(&Phrase::HandOutOfView), "{told:?}");
        assert!(!told.contains(&Phrase::ShowHand), "{told:?}");
        // The route is said in the feel, which follows "out of my view" once it is heard out;
        // not on its own before it (the feel, a correction, would drop it unsaid).
        assert!(!told.iter().any(|p| matches!(p, Phrase::TouchRoute { .. })), "{told:?}");
        s.on_spoken(&Phrase::HandOutOfView, t + 2.0);
        let (mut f, _) = scene(t + 2.1, None);
        f.world_from_camera = Pose::from_rotation_translation(glam::Quat::from_rotation_x(70f32.to_radians()), Vec3::ZERO);
        let feel = said(&s.on_frame(t + 2.1, &f, &tb, 1.7, f64::NEG_INFINITY));
        assert!(matches!(&feel[..], [Phrase::ReachFeel { anchors, .. }] if anchors.len() == 2), "{feel:?}");
    }

    #[test]
    fn the_feel_drops_a_cue_still_waiting_to_be_said_and_the_cue_is_made_again_after_it() {
        let (mut s, _) = entered();
        let tb = target();
        // A cue offered (the hand raised while something else is said) and not yet spoken...
        let t = cue_the_hand(&mut s, 0.2);
        // ...when the feel is due ("show me your hand" heard out): the feel is offered, a
        // correction that drops the waiting cue, so the cue is made again afterwards.
        s.on_spoken(&Phrase::ShowHand, t);
        assert!(frame_at(&mut s, t + 0.05).iter().any(|p| matches!(p, Phrase::ReachFeel { .. })));
        let (f, pose) = scene(t + 0.1, Some(Vec3::new(-0.25, -0.12, -0.50)));
        let again = said(&s.on_hand(t + 0.1, pose.as_ref().expect("pose"), &f, &tb, 1.7));
        assert!(again.iter().any(|p| matches!(p, Phrase::HandCue(_))), "the cue again at once: {again:?}");
    }

    #[test]
    fn walking_away_leaves_the_stage_after_the_dwell() {
        let (mut s, _) = entered();
        let tb = target();
        // (entered at -1 s)
        let (mut f, _) = scene(0.0, None);
        f.world_from_camera = Pose::from_rotation_translation(glam::Quat::IDENTITY, Vec3::new(0.0, 0.0, 1.5));
        assert!(!s.on_frame(0.0, &f, &tb, 1.7, f64::NEG_INFINITY).contains(&ReachEvent::BackToWalking), "within the dwell");
        let ev = s.on_frame(1.0, &f, &tb, 1.7, f64::NEG_INFINITY);
        assert!(ev.contains(&ReachEvent::BackToWalking));
        assert!(said(&ev).contains(&Phrase::MovedAway { object: "cup".into() }));
    }
}
