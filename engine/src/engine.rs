//! The sans-IO state machine: inputs in (`handle_input`, `handle_timeout`), outputs out
//! (`poll_output`), a deadline to wake it (`next_timeout`), and a `snapshot` to draw.

use std::collections::VecDeque;

use crate::command::{self, Command};
use crate::frames::FrameStore;
use crate::ground::{GroundEvent, GroundStage, Wanted};
use crate::guide::clock::{clock_hour, facing, signed_angle_deg};
use crate::guide::leg::{ExploreLeg, LegStep};
use crate::guide::WalkStage;
use crate::input::ValidationState;
use crate::input::{validate_input, CameraFrame, Detections, Input, InputError, TargetBox, TrackingState};
use crate::map::Mapper;
use crate::output::{Emitted, LockSource, Output, ReleaseReason, Stage, TargetLock, Warning};
use crate::phrase::{HeightZone, Phrase, Support};
use crate::reach::tactile::{offline_route, parse_touch_route, Placement, TouchRoute, TOUCH_ROUTE_SCHEMA_NAME};
use crate::reach::{ReachEvent, ReachStage};
use crate::snapshot::Snapshot;
use crate::speech::{SpeechClass, SpeechItem, SpeechScheduler};
use crate::Config;

/// If frames were flowing and none arrives for this long, the camera has stalled.
pub const FRAME_STALL_TIMEOUT_S: f64 = 1.0;
/// Frames without depth for this long, after depth had come, and the user is told obstacles are
/// not seen. Depth comes at 10-60 Hz on phones (2 Hz in the dev-profile tests); a throttled
/// LiDAR skips a few frames, not seconds.
pub const DEPTH_LOST_AFTER_S: f64 = 2.0;
/// ...or this many of its usual periods, when depth comes more sparsely (smoothed over the last
/// few gaps with this weight for the newest).
pub const DEPTH_LOST_PERIODS: f64 = 4.0;
const DEPTH_PERIOD_SMOOTHING: f64 = 0.2;
/// Limited tracking is said once it has lasted this long (shorter drops are ARKit's blips
/// while the phone swings; in the simulated study two of them a trial, each said twice with its
/// end, stopped the walker about 8 s).
pub const WEAK_SAID_AFTER_S: f64 = 1.5;
/// Outputs waiting to be drained are capped so a host that never polls cannot grow memory;
/// the oldest are dropped first and counted.
pub const MAX_QUEUED_OUTPUTS: usize = 4096;
/// Identical input warnings are not repeated to the user more often than this.
pub const WARNING_REPEAT_INTERVAL_S: f64 = 5.0;
/// While searching with nothing found, the user is reminded to keep scanning this often.
pub const STILL_LOOKING_INTERVAL_S: f64 = 15.0;
/// "Still looking" is not said while the user is turning as asked: this much turn since the
/// last reminder counts as scanning.
const SCANNING_PROGRESS_RAD: f32 = 0.35;
/// What stopped a user on a search leg is taken to be a disc this far ahead of the body
/// centre and this wide (the body's centre keeps out of it: an obstacle's edge about a cane's
/// tip ahead, plus the body's half-width), so the way around it starts at once.
pub const FELT_AHEAD_M: f32 = 0.45;
pub const FELT_RADIUS_M: f32 = 0.3;
/// A felt obstacle is forgotten this long after it was felt: a person who stood in a doorway
/// or a bag since picked up must not close the way for good (the map keeps what it sees).
pub const FELT_FOR_S: f64 = 120.0;

/// "What is around me" names at most this many things.
pub const SURROUNDINGS_ITEMS: usize = 4;

/// "Found" tells the way round only where its first leg would be said as 2 steps or more.
const WAY_FIRST_LEG_STEPS: f32 = 1.5;
/// Leads nearer than this are not walked toward (`GroundStage::leads`, `named_far_lead`):
/// there the depth places what is there, and the scan looks at it.
const LEADS_BEYOND_M: f32 = 2.0;

/// Timers the engine can ask to be woken for (a closed set, as in quinn-proto).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timer {
    FrameStall,
    /// Something is waiting to be said once the gap after the last utterance has passed.
    Speech,
    /// An LLM request reached its deadline unanswered.
    Llm,
}

pub struct Engine {
    config: Config,
    validation: ValidationState,
    frames: FrameStore,
    mapper: Mapper,
    /// The locked target: confirmed by the grounding stage, or pinned by the host.
    target: Option<TargetBox>,
    lock_source: Option<LockSource>,
    ground: GroundStage,
    /// When the user was last told something about the search (for the scan reminder).
    search_said_s: f64,
    /// Where the user scanned, and the exploration leg being walked (start, length, when said).
    explorer: crate::guide::explore::Explorer,
    explore_leg: Option<ExploreLeg>,
    /// The leg's instruction while it waits to be said (`UnsaidLeg`).
    unsaid_leg: Option<crate::guide::leg::UnsaidLeg>,
    /// Plans the search tour's routes (apart from the walking stage's planner, whose route to
    /// the target it must not disturb).
    tour_planner: crate::plan::route::RoutePlanner,
    /// How far the user had turned on the spot at the last "still looking" check.
    scanned_at_reminder_rad: f32,
    /// "Checking" has been said for the current request.
    told_checking: bool,
    told_llm_unavailable: bool,
    reach: ReachStage,
    /// What the grounding stage knew about the locked target (for the touch route).
    lock_support: Option<crate::ground::Support>,
    lock_report: Option<crate::ground::ObjectReport>,
    lock_entity: Option<u32>,
    /// The locked box's centre when it was locked: re-anchoring never moves it farther than
    /// drift could have.
    lock_origin: Option<glam::Vec3>,
    /// The touch-route request in flight.
    reach_llm: Option<u64>,
    walk: WalkStage,
    /// The clock-direction tutorial while it runs (stage `Tutorial`, or paused from it).
    tutorial: Option<crate::guide::tutorial::Tutorial>,
    speech: SpeechScheduler,
    tracking: Option<TrackingState>,
    stage: Stage,
    stage_before_pause: Stage,
    requested_object: Option<String>,
    last_detections: Option<Detections>,
    outputs: VecDeque<Emitted>,
    outputs_dropped: u64,
    last_spoken_warning: Option<(String, f64)>,
    frame_stall_deadline_s: Option<f64>,
    camera_stalled: bool,
    /// Session time of the last frame with depth, and whether its loss has been said.
    last_depth_s: Option<f64>,
    /// The usual time between depth frames (smoothed).
    depth_period_s: Option<f64>,
    depth_lost: bool,
    /// The map filled up (and the user was told obstacles in new space are not seen).
    told_map_full: bool,
    /// Time of the latest output, which no later output precedes.
    last_emitted_s: f64,
    /// Tracking has been normal at least once: before that, reaching normal is start-up, not a recovery.
    tracking_was_normal: bool,
    /// Since when tracking has been limited (it is said only once it lasts: `WEAK_SAID_AFTER_S`).
    limited_since_s: Option<f64>,
    /// A tracking problem was said, so its end is said too.
    told_tracking_trouble: bool,
    inputs_accepted: u64,
    inputs_rejected: u64,
    now_s: f64,
}

impl Engine {
    pub fn new(config: Config) -> Engine {
        let config = config.sanitized();
        Engine {
            walk: WalkStage::new(config.user_height_m),
            tutorial: None,
            speech: {
                let mut s = SpeechScheduler::new();
                s.set_speech_rate(config.speech_rate);
                s.set_verbosity(config.verbosity);
                s
            },
            config,
            validation: ValidationState::default(),
            frames: FrameStore::default(),
            mapper: Mapper::default(),
            target: None,
            lock_source: None,
            ground: GroundStage::default(),
            search_said_s: 0.0,
            explorer: crate::guide::explore::Explorer::default(),
            explore_leg: None,
            unsaid_leg: None,
            tour_planner: crate::plan::route::RoutePlanner::default(),
            scanned_at_reminder_rad: 0.0,
            told_checking: false,
            told_llm_unavailable: false,
            reach: ReachStage::default(),
            lock_support: None,
            lock_report: None,
            lock_entity: None,
            lock_origin: None,
            reach_llm: None,
            tracking: None,
            stage: Stage::Idle,
            stage_before_pause: Stage::Idle,
            requested_object: None,
            last_detections: None,
            outputs: VecDeque::new(),
            outputs_dropped: 0,
            last_spoken_warning: None,
            frame_stall_deadline_s: None,
            camera_stalled: false,
            last_depth_s: None,
            depth_period_s: None,
            depth_lost: false,
            told_map_full: false,
            last_emitted_s: f64::NEG_INFINITY,
            tracking_was_normal: false,
            limited_since_s: None,
            told_tracking_trouble: false,
            inputs_accepted: 0,
            inputs_rejected: 0,
            now_s: 0.0,
        }
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Feed one input at session time `t_s`. A rejected input changes nothing but emits a
    /// `Warning` output (and, at most every few seconds per kind, a spoken notice).
    pub fn handle_input(&mut self, t_s: f64, input: Input) -> Result<(), InputError> {
        if let Err(err) = validate_input(t_s, &input, &self.validation) {
            self.reject(t_s, input.kind(), &err);
            return Err(err);
        }
        self.now_s = t_s;
        self.validation.last_t_s = Some(t_s);
        self.inputs_accepted += 1;
        match input {
            Input::Frame(frame) => self.on_frame(t_s, frame),
            Input::Steps(steps) => {
                self.validation.last_steps = Some(steps.cumulative);
                self.walk.on_steps(steps.cumulative);
            }
            Input::UserCommand(c) => self.on_command(t_s, &c.text),
            Input::Settings(s) => {
                if let Some(h) = s.user_height_m {
                    self.config.user_height_m = h;
                    // The step prior, reach and body radius all scale with height.
                    self.walk = WalkStage::new(h);
                }
                if let Some(l) = s.language {
                    self.config.language = l;
                }
                if let Some(r) = s.speech_rate {
                    self.config.speech_rate = r;
                    self.speech.set_speech_rate(r);
                }
                if let Some(v) = s.verbosity {
                    self.config.verbosity = v;
                    self.speech.set_verbosity(v);
                }
                if let Some(enabled) = s.llm_enabled {
                    self.ground.set_llm_enabled(enabled);
                    if enabled {
                        self.told_llm_unavailable = false;
                    }
                }
            }
            Input::Detections(d) => {
                let floor = self.mapper.floor_y_m();
                let events = self.ground.on_detections(t_s, &d, &self.frames, floor, self.target.is_some());
                self.on_ground_events(t_s, events);
                self.last_detections = Some(d);
                self.reanchor_target(t_s);
            }
            Input::LlmReply(r) if self.reach_llm == Some(r.id) => self.on_touch_route_reply(t_s, &r.text),
            Input::LlmError(e) if self.reach_llm == Some(e.id) => {
                // The built-in route stays; nothing to tell the user.
                self.reach_llm = None;
            }
            Input::LlmReply(r) => {
                let events = self.ground.on_llm_reply(t_s, &r, self.mapper.floor_y_m(), self.target.is_some());
                self.on_ground_events(t_s, events);
            }
            Input::LlmError(e) => {
                let events = self.ground.on_llm_error(t_s, &e, self.mapper.floor_y_m(), self.target.is_some());
                self.on_ground_events(t_s, events);
            }
            Input::Target(b) => self.on_target(t_s, b),
            Input::HandPose(h) => self.on_hand_pose(t_s, &h),
        }
        self.flush_speech(t_s);
        Ok(())
    }

    /// Report an input the host could not even decode (bad JSON, wrong shape). Emits the same
    /// warning a rejected input does and returns the error to hand back.
    pub fn report_malformed(&mut self, t_s: f64, kind: &str, detail: &str) -> InputError {
        let err = InputError::Malformed(detail.chars().take(300).collect());
        self.reject(t_s, kind, &err);
        err
    }

    /// Wake the engine at `t_s` (at or after `next_timeout()`). Times before the last input count as that input's time.
    pub fn handle_timeout(&mut self, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        // A late wake-up (the host asked after a later input) is handled as "now": ignoring it
        // would leave a deadline in the past that `next_timeout` reports forever.
        let t_s = self.validation.last_t_s.map_or(t_s, |last| t_s.max(last));
        self.now_s = self.now_s.max(t_s);
        if let Some(deadline) = self.frame_stall_deadline_s {
            if t_s >= deadline && !self.camera_stalled {
                self.camera_stalled = true;
                self.frame_stall_deadline_s = None;
                self.warn(t_s, "camera_stalled", "no camera frame for over a second", Some("frame"));
                self.say(t_s, Phrase::CameraStalled);
            }
        }
        if self.ground.next_deadline_s().is_some_and(|d| t_s >= d) {
            let events = self.ground.on_timeout(t_s, self.mapper.floor_y_m(), self.target.is_some());
            self.on_ground_events(t_s, events);
        }
        self.flush_speech(t_s);
    }

    /// The earliest session time at which `handle_timeout` has work to do.
    pub fn next_timeout(&self) -> Option<f64> {
        self.next_timer().map(|(_, t)| t)
    }

    /// Which timer comes first, and when.
    pub fn next_timer(&self) -> Option<(Timer, f64)> {
        let stall = self.frame_stall_deadline_s.map(|t| (Timer::FrameStall, t));
        let speech = self.speech.next_wakeup_s().map(|t| (Timer::Speech, t));
        let llm = self.ground.next_deadline_s().map(|t| (Timer::Llm, t));
        // Earliest first; on equal times the order above (stall, speech, llm) wins.
        [stall, speech, llm].into_iter().flatten().fold(None, |best: Option<(Timer, f64)>, x| match best {
            Some(b) if b.1 <= x.1 => Some(b),
            _ => Some(x),
        })
    }

    pub fn poll_output(&mut self) -> Option<Emitted> {
        self.outputs.pop_front()
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot::build(self)
    }

    /// The map: voxels, floor and traversability grid.
    pub fn mapper(&self) -> &Mapper {
        &self.mapper
    }

    /// The latest frame that carried depth (with its buffers) and its session time, for hosts that draw it.
    pub fn latest_depth_frame(&self) -> Option<(f64, &CameraFrame)> {
        self.frames.latest_depth()
    }

    /// The walking stage (route, steps, guidance state) for the snapshot.
    pub fn walk(&self) -> &WalkStage {
        &self.walk
    }

    pub fn target(&self) -> Option<&TargetBox> {
        self.target.as_ref()
    }

    /// The reach stage (hand, offset, touch route).
    pub fn reach(&self) -> &ReachStage {
        &self.reach
    }

    /// The grounding stage (entities, LLM traffic).
    pub fn ground(&self) -> &GroundStage {
        &self.ground
    }

    /// The search leg being walked, if any: where it ends and the scan spot or glimpse its tour
    /// goes on to (world x, z). For the study's trace.
    pub(crate) fn search_leg_m(&self) -> Option<(glam::Vec2, Option<glam::Vec2>)> {
        self.explore_leg.as_ref().map(|leg| (leg.end_m(), self.explorer.goal_m()))
    }

    pub(crate) fn frames(&self) -> &FrameStore {
        &self.frames
    }
    pub(crate) fn tracking(&self) -> Option<TrackingState> {
        self.tracking
    }
    pub(crate) fn tutorial(&self) -> Option<&crate::guide::tutorial::Tutorial> {
        self.tutorial.as_ref()
    }

    pub(crate) fn stage(&self) -> Stage {
        self.stage
    }
    pub(crate) fn requested_object(&self) -> Option<&str> {
        self.requested_object.as_deref()
    }
    pub(crate) fn last_detections(&self) -> Option<&Detections> {
        self.last_detections.as_ref()
    }
    pub(crate) fn counters(&self) -> (u64, u64, u64) {
        (self.inputs_accepted, self.inputs_rejected, self.outputs_dropped)
    }
    pub(crate) fn now_s(&self) -> f64 {
        self.now_s
    }

    fn on_frame(&mut self, t_s: f64, frame: CameraFrame) {
        self.validation.last_frame_timestamp_s = Some(frame.timestamp_s);
        // "Say what you are looking for" only when nothing has been asked yet (a host may send
        // the command, or start the tutorial, before the camera's first frame).
        if self.frames.frames_accepted() == 0 && self.stage == Stage::Idle {
            self.say(t_s, Phrase::Ready);
        }
        if self.camera_stalled {
            self.camera_stalled = false;
            self.say(t_s, Phrase::CameraResumed);
        }
        self.frame_stall_deadline_s = Some(t_s + FRAME_STALL_TIMEOUT_S);
        self.on_tracking(t_s, frame.tracking);
        self.say_lasting_weak_tracking(t_s);
        self.watch_depth(t_s, &frame);
        self.mapper.on_frame(&frame, self.config.user_height_m);
        if !self.told_map_full && self.mapper.voxels().is_full() {
            self.told_map_full = true;
            self.warn(t_s, "map_full", "the map holds as much as it can; new space is not mapped", Some("frame"));
            self.say(t_s, Phrase::DepthLost);
        }
        // The step length is learned wherever the engine has the user walk: on search legs as
        // on the way to the target (not before anything is asked, nor from a reach's shuffles).
        if matches!(self.stage, Stage::Searching | Stage::Walking) {
            self.walk.on_camera(&frame);
        }
        self.tour_planner.forget_felt_before(t_s - FELT_FOR_S);
        self.walk.forget_felt_before(t_s - FELT_FOR_S);
        self.guide_walk(t_s, &frame);
        self.guide_reach(t_s, &frame);
        self.guide_tutorial(t_s, &frame);
        self.check_lock(t_s, &frame);
        self.remind_search(t_s, &frame);
        self.frames.push(t_s, frame);
    }

    /// Depth had been coming and frames now come without it (the LiDAR covered or throttled):
    /// the map sees no new obstacles, which a person walking on it must know. A device that never
    /// sent depth is not warned; frames that stop altogether are the camera stall's.
    fn watch_depth(&mut self, t_s: f64, frame: &CameraFrame) {
        if frame.depth_size.is_some() {
            // A gap already said to be a loss is not the usual rate: learned, it would stretch
            // the next loss's threshold to its length.
            if let Some(last_s) = self.last_depth_s.filter(|_| !self.depth_lost) {
                let gap_s = t_s - last_s;
                self.depth_period_s = Some(self.depth_period_s.map_or(gap_s, |p| p + DEPTH_PERIOD_SMOOTHING * (gap_s - p)));
            }
            self.last_depth_s = Some(t_s);
            if std::mem::take(&mut self.depth_lost) {
                self.say(t_s, Phrase::DepthResumed);
            }
            return;
        }
        // Not before the usual rate is known (two depth frames), and never for a gap the usual
        // rate explains (a recording made with sparse depth).
        let (Some(last_s), Some(period_s)) = (self.last_depth_s, self.depth_period_s) else {
            return;
        };
        let lost_after_s = DEPTH_LOST_AFTER_S.max(DEPTH_LOST_PERIODS * period_s);
        let moving = matches!(self.stage, Stage::Searching | Stage::Walking | Stage::Reaching);
        if !self.depth_lost && moving && t_s - last_s > lost_after_s {
            self.depth_lost = true;
            self.warn(t_s, "depth_lost", &format!("no depth for over {lost_after_s:.1} s"), Some("frame"));
            self.say(t_s, Phrase::DepthLost);
        }
    }

    /// While locked, a depth frame may show the object is gone.
    fn check_lock(&mut self, t_s: f64, frame: &CameraFrame) {
        // Once the hand has touched it, the task is over and the hand covers it anyway.
        if frame.depth_size.is_none() || self.stage == Stage::Done {
            return;
        }
        let Some(target) = self.target.as_ref() else {
            return;
        };
        if let Some(event) = self.ground.check_lock(t_s, frame, target) {
            self.on_ground_events(t_s, vec![event]);
        }
    }

    fn remind_search(&mut self, t_s: f64, frame: &CameraFrame) {
        if self.stage != Stage::Searching || self.target.is_some() || frame.tracking != TrackingState::Normal {
            return;
        }
        let Some(fw) = facing(frame.world_from_camera.rotation()) else {
            return;
        };
        let camera = frame.world_from_camera.translation();
        let body = crate::guide::walk::WalkGuide::body_m(glam::Vec2::new(camera.x, camera.z), fw);
        self.explorer.on_pose(body, fw);
        // A leg's instruction still waiting is kept to the way the user faces now.
        if self.explore_leg.is_some() {
            if let Some(phrase) = self.unsaid_leg.as_mut().and_then(|u| u.reaimed(fw)) {
                self.say(t_s, phrase);
            }
        }
        // A far lead the LLM has just named the wanted thing comes before the leg under way.
        if let Some(leg_end) = self.explore_leg.as_ref().map(ExploreLeg::end_m) {
            if let Some(leg) = self.named_lead_leg(body, leg_end) {
                self.start_leg(t_s, body, fw, leg, false);
                return;
            }
        }
        // At the end of a leg (close to its end, or time for it passed): scan here. On the way,
        // a user who heads elsewhere (they were still turning while the leg was said, or veered)
        // is turned back toward its end.
        if let Some(leg) = self.explore_leg.as_mut() {
            let heard = t_s >= self.speech.speaking_until_s() + crate::guide::leg::ACT_GRACE_S;
            match leg.on_pose(t_s, body, fw, heard) {
                LegStep::Done => {
                    self.explore_leg = None;
                    self.search_said_s = t_s;
                    // A tour goes on to its scan spot without a scan at each turn of its route.
                    let height_m = self.config.user_height_m;
                    // What the LLM named the wanted thing is looked at from closer first; then
                    // on to the next glimpse, unless an answer about one is awaited.
                    let next = self.look_closer_leg(body).or_else(|| self.explorer.continue_tour(self.mapper.grid(), &mut self.tour_planner, body, height_m)).or_else(|| {
                        let leads = if self.ground.checking() { Vec::new() } else { self.ground.leads(body, LEADS_BEYOND_M) };
                        let radius_m = crate::map::body_radius_m(height_m);
                        self.explorer.next_lead_leg_unscanned(self.mapper.grid(), &mut self.tour_planner, body, radius_m, height_m, &leads)
                    });
                    match next {
                        Some(next) => self.start_leg(t_s, body, fw, next, false),
                        None => self.say(t_s, Phrase::ScanAgain),
                    }
                }
                LegStep::Blocked { toward } => {
                    // The map shows the way clear; the user says otherwise by standing there.
                    let leg_end = leg.end_m();
                    self.explore_leg = None;
                    let felt_m = body + toward * FELT_AHEAD_M;
                    self.tour_planner.add_felt_obstacle(felt_m, FELT_RADIUS_M, t_s);
                    self.walk.add_felt_obstacle(felt_m, FELT_RADIUS_M, t_s);
                    let height_m = self.config.user_height_m;
                    match self.explorer.detour(self.mapper.grid(), &mut self.tour_planner, body, leg_end, height_m) {
                        Some(next) => self.start_leg(t_s, body, fw, next, true),
                        None => {
                            self.search_said_s = t_s;
                            self.say(t_s, Phrase::ScanAgain);
                        }
                    }
                }
                LegStep::Correct { clock, to_end_m } => {
                    let steps = self.walk.steps_for(to_end_m);
                    let then_scan = self.explorer.goal_m().is_none();
                    let direction = (leg.end_m() - body).try_normalize().unwrap_or(fw);
                    let unsaid = crate::guide::leg::UnsaidLeg { direction, clock, steps, then_scan, detour: false };
                    self.unsaid_leg = Some(unsaid);
                    self.say(t_s, unsaid.phrase());
                }
                LegStep::OnCourse => {}
            }
            return;
        }
        // A leg's clock hour is relative to where the user faces as they hear it: while
        // something else is being said they are still turning, so the leg waits for quiet.
        let quiet = t_s >= self.speech.speaking_until_s();
        if self.explorer.scan_done() && !self.ground.checking() && quiet {
            let height_m = self.config.user_height_m;
            let radius = crate::map::body_radius_m(height_m);
            if let Some(leg) = self.look_closer_leg(body) {
                self.start_leg(t_s, body, fw, leg, false);
                return;
            }
            let leads = self.ground.leads(body, LEADS_BEYOND_M);
            if let Some(leg) = self.explorer.next_tour_leg(self.mapper.grid(), &mut self.tour_planner, body, radius, height_m, &leads) {
                self.start_leg(t_s, body, fw, leg, false);
                return;
            }
        }
        if t_s - self.search_said_s >= STILL_LOOKING_INTERVAL_S {
            self.search_said_s = t_s;
            // A user turning as asked needs no reminder; one who stopped does.
            let scanned = self.explorer.turned_rad();
            // (The count starts again with a new search.)
            let since_rad = if scanned >= self.scanned_at_reminder_rad { scanned - self.scanned_at_reminder_rad } else { scanned };
            let scanning = since_rad >= SCANNING_PROGRESS_RAD;
            self.scanned_at_reminder_rad = scanned;
            if !scanning {
                self.say(t_s, Phrase::StillLooking);
            }
        }
    }

    /// A leg toward what the LLM named the wanted thing without a decision yet, if there is
    /// one to look at from closer (`Explorer::look_closer`).
    fn look_closer_leg(&mut self, body: glam::Vec2) -> Option<crate::guide::explore::Leg> {
        use crate::guide::explore::{LOOK_CLOSER_FROM_M, LOOK_CLOSER_WITHIN_M};
        let at = self.ground.named_undecided(body, LOOK_CLOSER_FROM_M, LOOK_CLOSER_WITHIN_M)?;
        let height_m = self.config.user_height_m;
        let radius_m = crate::map::body_radius_m(height_m);
        self.explorer.look_closer(self.mapper.grid(), &mut self.tour_planner, body, radius_m, height_m, at)
    }

    /// A leg toward a far lead the LLM has named the wanted thing, once for each such lead, in
    /// place of the leg under way, which ends at `leg_end` (`Explorer::toward_named`). Not
    /// while a candidate is checked: the user stays for that answer.
    fn named_lead_leg(&mut self, body: glam::Vec2, leg_end: glam::Vec2) -> Option<crate::guide::explore::Leg> {
        if self.ground.checking() {
            return None;
        }
        let (id, at) = self.ground.named_far_lead(body, LEADS_BEYOND_M, self.explorer.headed_for())?;
        let height_m = self.config.user_height_m;
        let radius_m = crate::map::body_radius_m(height_m);
        self.explorer.toward_named(self.mapper.grid(), &mut self.tour_planner, body, radius_m, height_m, leg_end, id, at)
    }

    /// Say a search leg from where the body stands and follow it; `detour`: it goes around
    /// something that stopped the user.
    fn start_leg(&mut self, t_s: f64, body: glam::Vec2, facing: glam::Vec2, leg: crate::guide::explore::Leg, detour: bool) {
        let clock = clock_hour(signed_angle_deg(facing, leg.direction));
        let steps = self.walk.steps_for(leg.distance_m);
        let end_m = body + leg.direction * leg.distance_m;
        self.explore_leg = Some(ExploreLeg::new(end_m, leg.distance_m, body, t_s));
        self.search_said_s = t_s;
        let unsaid = crate::guide::leg::UnsaidLeg { direction: leg.direction, clock, steps, then_scan: leg.then_scan, detour };
        self.unsaid_leg = Some(unsaid);
        self.say(t_s, unsaid.phrase());
    }

    fn on_ground_events(&mut self, t_s: f64, events: Vec<GroundEvent>) {
        for event in events {
            match event {
                GroundEvent::LlmRequest(r) => self.emit(t_s, Output::LlmRequest(r)),
                GroundEvent::LlmCancel { id } => self.emit(t_s, Output::LlmCancel { id }),
                GroundEvent::Candidate { quiet, .. } => {
                    if !quiet && !self.told_checking && self.stage == Stage::Searching {
                        self.told_checking = true;
                        self.search_said_s = t_s;
                        let object = self.wanted_words();
                        self.say(t_s, Phrase::Checking { object });
                    }
                }
                GroundEvent::Rejected { label, quiet, .. } => {
                    if !quiet && self.stage == Stage::Searching {
                        self.search_said_s = t_s;
                        let object = self.wanted_words();
                        let walking_on = self.explore_leg.is_some();
                        self.say(t_s, Phrase::NotIt { object, label, walking_on });
                    }
                }
                GroundEvent::Confirmed(c) => self.on_confirmed(t_s, c),
                GroundEvent::LlmUnavailable => {
                    if !self.told_llm_unavailable {
                        self.told_llm_unavailable = true;
                        self.warn(t_s, "llm_unavailable", "the vision LLM is not answering; identifying without it", Some("llm_reply"));
                        self.say(t_s, Phrase::CheckingUnavailable);
                    }
                }
                GroundEvent::LlmReplyInvalid { problem, .. } => self.warn(t_s, "llm_reply_invalid", &problem, Some("llm_reply")),
                GroundEvent::TargetGone => {
                    let object = self.wanted_words();
                    self.warn(t_s, "target_contradicted", "the depth camera sees through the locked target's box", None);
                    self.search_again(t_s, ReleaseReason::Contradicted);
                    self.say(t_s, Phrase::TargetGone { object });
                }
            }
        }
    }

    /// The locked target was not it (gone, or the user said so): it is ruled out (the ground
    /// stage rejects the entity) and the search starts over from a scan where the user stands.
    fn search_again(&mut self, t_s: f64, reason: ReleaseReason) {
        self.release_target(t_s, reason);
        self.walk.restart();
        self.told_checking = false;
        self.explorer.reset();
        self.explore_leg = None;
        self.search_said_s = t_s;
        if self.stage == Stage::Paused {
            self.stage_before_pause = Stage::Searching;
        } else {
            self.set_stage(t_s, Stage::Searching);
        }
    }

    /// What the user asked for, in their words.
    fn wanted_words(&self) -> String {
        self.requested_object.clone().or_else(|| self.target.as_ref().map(|t| t.label.clone())).unwrap_or_default()
    }

    fn on_confirmed(&mut self, t_s: f64, c: crate::ground::Confirmation) {
        let object = self.wanted_words();
        let (clock, steps) = self.clock_and_steps_to(c.target.centre_m()).unwrap_or((12, 1));
        let support = match c.support.clone() {
            crate::ground::Support::On(s) => Support::On(s),
            crate::ground::Support::Floor => Support::Floor,
            crate::ground::Support::Surface(h) => Support::AtHeight(HeightZone::of(h, self.config.user_height_m)),
            crate::ground::Support::Unknown => Support::Unknown,
        };
        self.emit(
            t_s,
            Output::TargetLocked(TargetLock {
                label: c.target.label.clone(),
                min_m: c.target.min_m,
                max_m: c.target.max_m,
                source: LockSource::Grounded,
                certain: c.certain,
                entity_id: Some(c.entity_id),
            }),
        );
        self.lock_support = Some(c.support.clone());
        self.lock_report = c.report.clone();
        self.lock_entity = Some(c.entity_id);
        self.lock_origin = None;
        self.target = Some(c.target);
        self.lock_source = Some(LockSource::Grounded);
        self.walk.restart();
        if self.stage == Stage::Paused {
            self.stage_before_pause = Stage::Walking;
        } else {
            self.set_stage(t_s, Stage::Walking);
        }
        let way = self.way_round_clock(t_s);
        self.say(t_s, Phrase::Found { object, support, clock, steps, certain: c.certain, way });
    }

    /// Where the way to the new target starts, as a clock hour, when it leaves more than a
    /// quarter turn from the target's own direction: a thermos at 10 o'clock on a chair
    /// whose front is the other side. Told only "at 10 o'clock", the user turns to it and is
    /// then told "Turn to 6 o'clock" (6 of 24 locks in the study's traces, two big turns
    /// where one would do).
    fn way_round_clock(&mut self, t_s: f64) -> Option<u8> {
        let f = self.frames.latest().filter(|f| f.tracking == TrackingState::Normal)?;
        let p = f.world_from_camera.translation();
        let fw = facing(f.world_from_camera.rotation())?;
        let from_m = glam::Vec2::new(p.x, p.z);
        let target = self.target.clone()?;
        let c = target.centre_m();
        let to_object = glam::Vec2::new(c.x, c.z) - from_m;
        let step_m = self.walk.step_length_m();
        let route = self.walk.plan_now(t_s, &self.mapper, from_m, &target)?;
        crate::guide::stage::way_round_clock(route, from_m, fw, to_object, WAY_FIRST_LEG_STEPS * step_m)
    }

    fn release_target(&mut self, t_s: f64, reason: ReleaseReason) {
        self.reach.leave();
        if let Some(id) = self.reach_llm.take() {
            self.emit(t_s, Output::LlmCancel { id });
        }
        if self.target.take().is_some() {
            self.lock_source = None;
            self.ground.release_lock();
            self.emit(t_s, Output::TargetReleased { reason });
        }
    }

    /// Clock direction (from the user's facing) and steps to a world point, from the latest pose.
    fn clock_and_steps_to(&self, point_m: glam::Vec3) -> Option<(u8, u32)> {
        let f = self.frames.latest()?;
        let p = f.world_from_camera.translation();
        let to = glam::Vec2::new(point_m.x - p.x, point_m.z - p.z);
        let clock = facing(f.world_from_camera.rotation()).map_or(12, |fw| clock_hour(signed_angle_deg(fw, to)));
        Some((clock, self.walk.steps_for(to.length())))
    }

    fn describe_surroundings(&mut self, t_s: f64) {
        let Some(p) = self.frames.latest().map(|f| f.world_from_camera.translation()) else {
            self.say_as(t_s, Phrase::NothingAround, SpeechClass::Correction);
            return;
        };
        let items: Vec<(String, u8, u32)> = self
            .ground
            .nearby(glam::Vec2::new(p.x, p.z), SURROUNDINGS_ITEMS)
            .into_iter()
            .filter_map(|(label, c)| self.clock_and_steps_to(c).map(|(clock, steps)| (label, clock, steps)))
            .collect();
        let phrase = if items.is_empty() { Phrase::NothingAround } else { Phrase::Surroundings { items } };
        self.say_as(t_s, phrase, SpeechClass::Correction);
    }

    fn on_tracking(&mut self, t_s: f64, to: TrackingState) {
        let from = self.tracking.replace(to);
        let was_normal = self.tracking_was_normal;
        self.tracking_was_normal |= to == TrackingState::Normal;
        let Some(from) = from else {
            return; // the first frame sets the state silently
        };
        if from == to {
            return;
        }
        self.emit(t_s, Output::TrackingChanged { from, to });
        if to == TrackingState::Normal && !was_normal {
            return; // ARKit starts limited while it initialises; "tracking is back" would confuse
        }
        match to {
            TrackingState::NotAvailable => {
                self.limited_since_s = None;
                self.told_tracking_trouble = true;
                self.say(t_s, Phrase::TrackingLost);
            }
            // Better than lost, and the user was told about the loss: say it at once.
            TrackingState::Limited if self.told_tracking_trouble => self.say(t_s, Phrase::TrackingLimited),
            // ARKit drops to limited for a fraction of a second when the view is briefly
            // featureless or the phone swings; guidance goes on through it. Said only if it lasts.
            TrackingState::Limited => self.limited_since_s = Some(t_s),
            TrackingState::Normal => {
                self.limited_since_s = None;
                if std::mem::take(&mut self.told_tracking_trouble) {
                    self.say(t_s, Phrase::TrackingRestored);
                    // Told to stand still: the way, again, from where they stand.
                    self.walk.resume_after_tracking_loss();
                }
            }
        }
    }

    /// Weak tracking that has lasted: now it matters (directions may drift), so it is said.
    fn say_lasting_weak_tracking(&mut self, t_s: f64) {
        if self.limited_since_s.is_some_and(|since| t_s - since >= WEAK_SAID_AFTER_S) {
            self.limited_since_s = None;
            self.told_tracking_trouble = true;
            self.say(t_s, Phrase::TrackingLimited);
        }
    }

    fn on_command(&mut self, t_s: f64, text: &str) {
        match command::parse(text) {
            Command::Find { object } => {
                self.tutorial = None;
                self.requested_object = Some(object.clone());
                // A target locked for another object no longer applies.
                if self.target.as_ref().is_some_and(|t| !same_object(&t.label, &object)) {
                    self.release_target(t_s, ReleaseReason::Cancelled);
                }
                let events = self.ground.set_wanted(Some(Wanted::new(&object)));
                self.on_ground_events(t_s, events);
                self.told_checking = false;
                self.explorer.reset();
                self.explore_leg = None;
                self.search_said_s = t_s;
                self.walk.restart();
                self.set_stage(t_s, if self.target.is_some() { Stage::Walking } else { Stage::Searching });
                // An answer to the user: said promptly (correction class), not queued behind progress.
                self.say_as(t_s, Phrase::LookingFor { object }, SpeechClass::Correction);
            }
            Command::Stop => {
                self.end_task(t_s);
                self.set_stage(t_s, Stage::Idle);
                self.say(t_s, Phrase::Stopped);
            }
            Command::Pause => {
                if self.stage != Stage::Paused {
                    self.stage_before_pause = self.stage;
                    self.set_stage(t_s, Stage::Paused);
                }
                self.speech.pause();
                self.say(t_s, Phrase::Paused);
            }
            Command::Resume => {
                if self.stage == Stage::Paused {
                    let back = self.stage_before_pause;
                    self.set_stage(t_s, back);
                }
                self.speech.resume();
                self.say_as(t_s, Phrase::Resumed, SpeechClass::Correction);
            }
            Command::Repeat => self.repeat_last(t_s),
            Command::DescribeSurroundings => self.describe_surroundings(t_s),
            Command::NotIt => {
                if self.target.is_some() && self.requested_object.is_some() {
                    let object = self.wanted_words();
                    self.search_again(t_s, ReleaseReason::RejectedByUser);
                    self.say_as(t_s, Phrase::UserRejected { object }, SpeechClass::Correction);
                } else {
                    // Nothing locked yet.
                    self.say_as(t_s, Phrase::NothingFoundYet, SpeechClass::Correction);
                }
            }
            Command::NotFelt => self.not_felt(t_s),
            Command::DescribeTarget => match self.reach.describe().or_else(|| self.target_description()) {
                Some(p) => self.say_as(t_s, p, SpeechClass::Correction),
                None => self.say_as(t_s, Phrase::NothingToRepeat, SpeechClass::Correction),
            },
            Command::Tutorial => {
                // The tutorial replaces whatever task was running: directions for two things at
                // once would be dangerous.
                self.end_task(t_s);
                self.tutorial = Some(crate::guide::tutorial::Tutorial::new());
                self.set_stage(t_s, Stage::Tutorial);
            }
            Command::Unknown { text } => self.say_as(t_s, Phrase::NotUnderstood { heard: text }, SpeechClass::Correction),
        }
    }

    /// "I can't feel it": after "That is the thermos cup", the hand is guided on (the lock
    /// stays: the object is the one asked for, the hand is not on it yet); while the hand is
    /// guided, the next cue comes at once; before that, the user hears where things stand.
    fn not_felt(&mut self, t_s: f64) {
        match self.stage {
            Stage::Done if self.target.is_some() && self.reach.resume(t_s) => {
                self.set_stage(t_s, Stage::Reaching);
                self.say(t_s, Phrase::NotFelt);
            }
            Stage::Reaching => {
                self.reach.cue_now();
                self.say(t_s, Phrase::NotFelt);
            }
            _ if self.target.is_none() => self.say_as(t_s, Phrase::NothingFoundYet, SpeechClass::Correction),
            // On the way: the last direction again.
            _ => self.repeat_last(t_s),
        }
    }

    /// The last instruction again ("repeat"), or that there is none.
    fn repeat_last(&mut self, t_s: f64) {
        if !self.speech.repeat(t_s) {
            self.say_as(t_s, Phrase::NothingToRepeat, SpeechClass::Correction);
        }
    }

    /// Drop the running task (search, walk, reach or tutorial) and silence what it queued.
    fn end_task(&mut self, t_s: f64) {
        self.tutorial = None;
        self.requested_object = None;
        self.release_target(t_s, ReleaseReason::Cancelled);
        let events = self.ground.set_wanted(None);
        self.on_ground_events(t_s, events);
        self.walk.restart();
        self.speech.stop();
    }

    /// The tutorial's turn on each well-tracked frame: it sees the facing, the position and the
    /// free floor ahead, and says, plays or finishes.
    fn guide_tutorial(&mut self, t_s: f64, frame: &CameraFrame) {
        use crate::guide::tutorial::{TutorialEvent, TutorialView};
        if self.stage != Stage::Tutorial || frame.tracking != TrackingState::Normal {
            return;
        }
        let Some(tutorial) = self.tutorial.as_mut() else {
            return;
        };
        let Some(facing) = facing(frame.world_from_camera.rotation()) else {
            return;
        };
        let p = frame.world_from_camera.translation();
        let position_m = glam::Vec2::new(p.x, p.z);
        let free_ahead_m = free_floor_ahead_m(self.mapper.grid(), position_m, facing, self.config.user_height_m);
        let view = TutorialView { t_s, facing, position_m, free_ahead_m, step_length_m: self.walk.step_length_m() };
        for event in tutorial.on_frame(&view) {
            match event {
                TutorialEvent::Say(phrase) => self.say(t_s, phrase),
                TutorialEvent::Earcon(kind) => self.emit(t_s, Output::Earcon { kind }),
                TutorialEvent::Finished => {
                    self.tutorial = None;
                    self.set_stage(t_s, Stage::Idle);
                }
            }
        }
    }

    fn set_stage(&mut self, t_s: f64, to: Stage) {
        if self.stage != to {
            let from = std::mem::replace(&mut self.stage, to);
            self.emit(t_s, Output::StageChanged { from, to });
        }
    }

    fn reject(&mut self, t_s: f64, kind: &str, err: &InputError) {
        self.inputs_rejected += 1;
        let t_out = if t_s.is_finite() { t_s.max(self.now_s) } else { self.now_s };
        self.warn(t_out, err.code(), &err.to_string(), Some(kind));
        // Speak about bad sensor data, but not for every bad frame of a burst.
        let key = format!("{kind}:{}", err.code());
        let recently = self.last_spoken_warning.as_ref().is_some_and(|(k, at)| *k == key && t_out - at < WARNING_REPEAT_INTERVAL_S);
        if !recently {
            self.last_spoken_warning = Some((key, t_out));
            self.say(t_out, Phrase::InputRejected);
        }
        // Rejections return early from `handle_input`, so their notice is flushed here, at the
        // time the warning carries.
        self.flush_speech(t_out);
    }

    fn warn(&mut self, t_s: f64, code: &str, message: &str, input: Option<&str>) {
        self.emit(t_s, Output::Warning(Warning { code: code.to_string(), message: message.to_string(), input: input.map(str::to_string) }));
    }

    /// Offer a phrase in its usual class; the scheduler decides when (and whether) it is said.
    fn say(&mut self, t_s: f64, phrase: Phrase) {
        self.speech.offer(t_s, SpeechItem::from_phrase(phrase));
    }

    fn say_as(&mut self, t_s: f64, phrase: Phrase, class: SpeechClass) {
        self.speech.offer(t_s, SpeechItem::new(class, phrase));
    }

    /// Emit whatever the scheduler has due now.
    fn flush_speech(&mut self, t_s: f64) {
        // A few at most: each poll says one thing and opens a gap after it.
        for _ in 0..4 {
            let Some((phrase, u)) = self.speech.poll_spoken(t_s, self.config.language) else {
                break;
            };
            if matches!(phrase, Phrase::Explore { .. } | Phrase::Detour { .. }) {
                self.unsaid_leg = None;
            }
            self.walk.on_spoken(&phrase);
            self.reach.on_spoken(&phrase, self.speech.speaking_until_s());
            self.emit(t_s, Output::Utterance(u));
        }
    }

    fn on_target(&mut self, t_s: f64, target: TargetBox) {
        if self.requested_object.is_none() {
            self.requested_object = Some(target.label.clone());
        }
        if self.ground.wanted().is_none() {
            let events = self.ground.set_wanted(Some(Wanted::new(&target.label)));
            self.on_ground_events(t_s, events);
        }
        self.ground.on_pinned();
        self.emit(
            t_s,
            Output::TargetLocked(TargetLock {
                label: target.label.clone(),
                min_m: target.min_m,
                max_m: target.max_m,
                source: LockSource::Pinned,
                certain: true,
                entity_id: None,
            }),
        );
        self.lock_source = Some(LockSource::Pinned);
        self.lock_support = None;
        self.lock_report = None;
        self.lock_entity = None;
        self.lock_origin = None;
        self.target = Some(target);
        self.walk.restart();
        if self.stage == Stage::Paused {
            self.stage_before_pause = Stage::Walking;
        } else {
            self.set_stage(t_s, Stage::Walking);
        }
    }

    /// Walking guidance on a frame, while walking.
    fn guide_walk(&mut self, t_s: f64, frame: &CameraFrame) {
        if self.stage != Stage::Walking {
            return;
        }
        let Some(target) = self.target.as_ref() else {
            return;
        };
        let object = self.requested_object.clone().unwrap_or_else(|| target.label.clone());
        let (says, req) = self.walk.on_frame(
            t_s,
            frame,
            &self.mapper,
            target,
            &object,
            self.last_detections.as_ref(),
            self.speech.speaking_until_s() + crate::guide::walk::REACTION_S,
        );
        for s in says {
            self.speech.offer(t_s, SpeechItem::new(s.class, s.phrase));
        }
        // What stopped the user stays in the search's map too (the target may be lost again).
        if let Some(felt_m) = req.felt_obstacle_m {
            self.tour_planner.add_felt_obstacle(felt_m, FELT_RADIUS_M, t_s);
        }
        if req.arrived {
            self.set_stage(t_s, Stage::Reaching);
            self.enter_reach(t_s, frame);
        }
    }

    /// The tactile description known before the reach stage (the LLM's identification, or the knowledge base).
    fn target_description(&self) -> Option<Phrase> {
        let wanted = crate::ground::Wanted::new(&self.wanted_words());
        let target = self.target.as_ref()?;
        let at = Placement { support: None, on_floor: false, body_m: glam::Vec2::ZERO, voxels: self.mapper.voxels() };
        let route = offline_route(&wanted, target, at, self.config.user_height_m, self.lock_report.as_ref());
        (!route.description.is_empty()).then_some(Phrase::Tactile { description: route.description, generic: route.generic })
    }

    /// Arrived within reach: the hand stage, with the built-in touch route now and the LLM's later.
    fn enter_reach(&mut self, t_s: f64, frame: &CameraFrame) {
        let Some(target) = self.target.clone() else {
            return;
        };
        let object = self.wanted_words();
        let wanted = crate::ground::Wanted::new(&object);
        let p = frame.world_from_camera.translation();
        let (support, on_floor) = match &self.lock_support {
            Some(crate::ground::Support::On(s)) => (Some(s.clone()), false),
            Some(crate::ground::Support::Floor) => (None, true),
            _ => (None, self.mapper.floor_y_m().is_some_and(|f| target.min_m[1] - f < 0.10)),
        };
        let at = Placement { support: support.as_deref(), on_floor, body_m: glam::Vec2::new(p.x, p.z), voxels: self.mapper.voxels() };
        let route = offline_route(&wanted, &target, at, self.config.user_height_m, self.lock_report.as_ref());
        self.reach.enter(t_s, &object, &target, self.mapper.floor_y_m(), self.config.user_height_m, route);
        // Back at the same object, the LLM's touch route for it was heard the first time.
        if self.ground.llm_enabled() && self.reach.wants_llm_route() {
            let id = self.ground.allocate_request_id();
            let views = self.lock_entity.map(|e| self.ground.views_of(e, 3)).unwrap_or_default();
            let (w, h) = (target.max_m[0] - target.min_m[0], target.max_m[1] - target.min_m[1]);
            let base = self.mapper.floor_y_m().map_or(String::new(), |f| format!(" Its base is {:.2} m above the floor.", (target.min_m[1] - f).max(0.0)));
            let prompt = format!(
                "The user stands within arm's reach of the {object} (about {w:.2} m wide, {h:.2} m tall).{base} It stands on: {}.\nGive a touch route for a blind person's hand from large to small landmarks (for example the table edge, then the object relative to it, in palms), the objects the hand may meet on the way, and how the {object} feels.",
                support.as_deref().unwrap_or(if on_floor { "the floor" } else { "unknown" })
            );
            self.reach_llm = Some(id);
            self.emit(
                t_s,
                Output::LlmRequest(crate::ground::LlmRequest {
                    id,
                    entity_id: self.lock_entity.unwrap_or(u32::MAX),
                    entity_min_m: target.min_m,
                    entity_max_m: target.max_m,
                    purpose: crate::ground::llm::LlmPurpose::TouchRoute,
                    schema_name: TOUCH_ROUTE_SCHEMA_NAME.to_string(),
                    system: "You guide a blind person's hand to an object by touch. Answer with only the JSON object the schema asks for.".to_string(),
                    prompt,
                    views,
                    timeout_s: crate::ground::llm::LLM_ATTEMPT_TIMEOUT_S,
                }),
            );
        }
    }

    fn on_touch_route_reply(&mut self, t_s: f64, text: &str) {
        self.reach_llm = None;
        match parse_touch_route(text) {
            Ok(r) => {
                let events = self.reach.set_route(TouchRoute::from_llm(&r));
                self.on_reach_events(t_s, events);
            }
            Err(e) => self.warn(t_s, "llm_reply_invalid", &e.to_string(), Some("llm_reply")),
        }
    }

    /// Within reach, the target's box is re-anchored to the object as the camera sees it now
    /// (paper 4.4): a lock made metres away carries the tracking drift of the walk since, which
    /// at arm's length is the difference between touching the cup and the one beside it.
    fn reanchor_target(&mut self, t_s: f64) {
        /// Farther than this from the lock, a box is another object, not the same one moved by drift.
        const MAX_SHIFT_M: f32 = 0.20;
        if self.stage != Stage::Reaching || !self.reach.anchoring() {
            return;
        }
        let Some(target) = self.target.as_mut() else {
            return;
        };
        let origin = *self.lock_origin.get_or_insert(target.centre_m());
        let Some((id, lo, hi)) = self.ground.current_box_of_target(target, self.lock_entity, t_s, MAX_SHIFT_M) else {
            return;
        };
        let centre = (lo + hi) * 0.5;
        if centre.distance(origin) > MAX_SHIFT_M {
            return;
        }
        // From now on the lock follows this entity only: hopping to whatever is nearest the
        // last anchor could walk it over to the next cup.
        self.lock_entity = Some(id);
        let margin = glam::Vec3::splat(0.01);
        target.min_m = (lo - margin).to_array();
        target.max_m = (hi + margin).to_array();
    }

    fn guide_reach(&mut self, t_s: f64, frame: &CameraFrame) {
        if self.stage != Stage::Reaching {
            return;
        }
        let Some(target) = self.target.as_ref() else {
            return;
        };
        let events = self.reach.on_frame(t_s, frame, target, self.config.user_height_m, self.speech.speaking_until_s() + crate::guide::walk::REACTION_S);
        self.on_reach_events(t_s, events);
    }

    fn on_hand_pose(&mut self, t_s: f64, h: &crate::input::HandPose) {
        if self.stage != Stage::Reaching {
            return;
        }
        let Some(target) = self.target.as_ref() else {
            return;
        };
        let Some(depth) = self.frames.depth_at(h.frame_timestamp_s, 0.06) else {
            return;
        };
        let events = self.reach.on_hand(t_s, h, depth, target, self.config.user_height_m);
        self.on_reach_events(t_s, events);
    }

    fn on_reach_events(&mut self, t_s: f64, events: Vec<ReachEvent>) {
        for e in events {
            match e {
                ReachEvent::Say(class, phrase) => self.say_as(t_s, phrase, class),
                ReachEvent::Reached => self.set_stage(t_s, Stage::Done),
                ReachEvent::BackToWalking => {
                    self.walk.restart();
                    if let Some(id) = self.reach_llm.take() {
                        self.emit(t_s, Output::LlmCancel { id });
                    }
                    self.set_stage(t_s, Stage::Walking);
                }
            }
        }
    }

    fn emit(&mut self, t_s: f64, output: Output) {
        // Outputs come in time order, always: a rejected input's warning is stamped with its
        // arrival time, which may be after the last accepted input's.
        let t_s = if t_s.is_finite() { t_s.max(self.last_emitted_s) } else { self.last_emitted_s.max(self.now_s) };
        self.last_emitted_s = t_s;
        if self.outputs.len() >= MAX_QUEUED_OUTPUTS {
            self.outputs.pop_front();
            self.outputs_dropped += 1;
        }
        self.outputs.push_back(Emitted { t_s, output });
    }
}

/// How far the floor straight ahead is known and free to walk (0 when the map has not seen it).
/// Cells closer to an obstacle than the body's radius count as not free.
fn free_floor_ahead_m(grid: &crate::map::TraversabilityGrid, from_m: glam::Vec2, facing: glam::Vec2, user_height_m: f32) -> f32 {
    const STEP_M: f32 = 0.05;
    const MAX_M: f32 = 5.0;
    let radius_m = crate::map::body_radius_m(user_height_m);
    let mut d = 0.0;
    // The first half metre is under and just in front of the chest, where the camera cannot see.
    while d < MAX_M {
        let p = from_m + facing * (d + STEP_M);
        let Some((i, j)) = grid.cell_of(p.x, p.y) else {
            break;
        };
        let free = grid.class_at(i, j) == crate::map::CellClass::Free && grid.clearance_at_m(i, j) >= radius_m;
        if !free && d >= 0.5 {
            break;
        }
        d += STEP_M;
    }
    d
}

fn same_object(label: &str, object: &str) -> bool {
    let (l, o) = (label.to_lowercase(), object.to_lowercase());
    l.contains(&o) || o.contains(&l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guide::explore::Leg;
    // The camera at (x, 1.3, z), turned `yaw_deg` to the right of north (-z).
    use crate::guide::stage::tests::frame;
    use glam::Vec2;

    fn said(e: &mut Engine) -> Vec<String> {
        std::iter::from_fn(|| e.poll_output())
            .filter_map(|o| match o.output {
                Output::Utterance(u) => Some(u.text),
                _ => None,
            })
            .collect()
    }

    /// A search leg due north is offered while "That is a coffee mug" is being said, the user
    /// facing north; until it is said they face `yaw_deg`. What they hear.
    fn leg_heard_facing(yaw_deg: f32) -> Vec<String> {
        let mut e = Engine::new(Config::default());
        e.stage = Stage::Searching;
        e.say(10.0, Phrase::NotIt { object: "thermos cup".into(), label: "coffee mug".into(), walking_on: false });
        e.flush_speech(10.0);
        assert_eq!(said(&mut e), vec!["That is a coffee mug, not the thermos cup. Keep scanning.".to_string()]);
        let north = Vec2::new(0.0, -1.0);
        e.start_leg(10.5, Vec2::ZERO, north, Leg { direction: north, distance_m: 2.0, then_scan: true }, false);
        let mut heard = Vec::new();
        for k in 0..80 {
            let t_s = 10.6 + k as f64 * 0.1;
            e.remind_search(t_s, &frame(t_s, 0.0, 0.0, yaw_deg));
            e.flush_speech(t_s);
            heard.extend(said(&mut e));
        }
        heard
    }

    #[test]
    fn a_leg_said_after_other_speech_takes_its_clock_hour_from_where_the_user_faces_then() {
        // Facing north throughout: straight ahead, as offered.
        let straight = leg_heard_facing(0.0);
        assert_eq!(straight.len(), 1, "{straight:?}");
        assert!(straight[0].contains("straight ahead"), "{straight:?}");
        // Turned to face east meanwhile (a sidestep): north is at 9 o'clock now.
        let turned = leg_heard_facing(90.0);
        assert_eq!(turned.len(), 1, "said once: {turned:?}");
        assert!(turned[0].starts_with("Turn to 9 o'clock."), "{turned:?}");
    }
}
