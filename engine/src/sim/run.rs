//! The sensor loop: one camera frame per `1 / fps` from the walker's body state, with depth,
//! detector, hand-pose and pedometer inputs on their own rates and latencies, merged into one
//! time-ordered input stream. Streaming (an iterator), so a long session never has to sit in memory.

use std::collections::VecDeque;

use glam::{Quat, Vec3};
use serde::Serialize;

use super::body::{Activity, BodyModel, BodyState, Walker};
use super::depth::DepthCamera;
use super::detect::{CameraView, DetectorModel};
use super::hand::{arm_primitives, detect_hand};
use super::options::{SimOptions, WorldFrame};
use super::geometry::Shape;
use super::room::{ObjectKind, Part, Room, RoomObject, Target};
use super::scene::{Owner, Scene};
use super::tracking::TrackingModel;
use crate::input::{
    CameraFrame, CommandSource, DepthSize, Detections, Input, Intrinsics, Pose, Steps, TargetBox, TrackingState, UserCommand,
};
use crate::rng::Rng;

/// Ticks within this much of a frame time count as on it (frame times are `i / fps` in f64).
const TICK_EPS_S: f64 = 1e-9;
/// One detector run's boxes with what each really is.
type DetectorTruth = Vec<([f32; 4], Option<Owner>)>;
/// Detector runs whose truth is kept (an hour at 10 Hz): a bound for endless sessions.
const MAX_DETECTION_LOG: usize = 36_000;

/// A change to the room during a session, applied at the first frame at or after its time:
/// what the fault-injection scenarios use to move the target while it is out of view or to put
/// a person or a chair into the route. The depth camera and the detector see it from then on.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneChange {
    /// Someone moved the target object: its bottom centre is now here (room frame).
    MoveTarget { to_room_m: Vec3 },
    /// An upright box obstacle (a person stepping in, a chair pushed out), placed or, when one
    /// with this label is already there, moved. `class` is what the detector calls it.
    PlaceObstacle { label: String, class: Option<String>, center_room_m: Vec3, half_extents_m: Vec3 },
}

/// Ground truth for one simulated frame (emitted or dropped).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameTruth {
    pub t_s: f64,
    /// True `world_from_camera` in the room frame.
    pub camera_room: Pose,
    /// What the frame reported (in the session's world frame, drift included).
    pub reported: Pose,
    pub tracking: TrackingState,
    pub activity: Activity,
    pub body_position_m: [f32; 2],
    /// The body's heading (yaw about +y, 0 = facing -z, positive = left), room frame, without sway.
    pub body_yaw_rad: f32,
    pub dropped: bool,
    pub has_depth: bool,
    /// Whether the hand-pose detector reported a hand on this frame.
    pub hand_reported: bool,
    /// Why the hand-pose detector, run on this frame, reported nothing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_miss: Option<super::hand::HandMiss>,
    /// Whether the arm was raised (reaching) on this frame.
    pub arm_raised: bool,
    /// The palm centre (room frame) while the arm is raised.
    pub palm_center_room_m: Option<[f32; 3]>,
    pub true_steps: u64,
    pub counted_steps: u64,
}

/// Counts kept while the stream is produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct SimCounts {
    pub frames: u64,
    pub dropped_frames: u64,
    pub depth_frames: u64,
    pub detector_runs: u64,
    pub detections: u64,
    pub target_detections: u64,
    pub hand_poses: u64,
    pub step_updates: u64,
    pub limited_frames: u64,
}

/// The target lock's box is the object's bounding box grown by this much (rounding of the frame change).
const LOCK_MARGIN_M: f32 = 0.0005;

/// The target lock the simulator sent: when, and the box (session world frame).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetLock {
    pub t_s: f64,
    pub target: TargetBox,
}

/// The target lock still to send: when, the label, and the object's true box in the room frame
/// (centre and half extents; the object is a vertical cylinder, so a turn about +y keeps the box).
#[derive(Debug, Clone, PartialEq)]
struct PendingLock {
    t_s: f64,
    label: String,
    centre_room_m: Vec3,
    half_m: Vec3,
}

/// The simulator as an iterator over `(session time, input)`, in the order a host would send them.
pub struct Simulator<'r> {
    opts: SimOptions,
    walker: Box<dyn Walker + 'r>,
    body: BodyModel,
    scene: Scene,
    detector: DetectorModel,
    depth_cam: DepthCamera,
    intrinsics: Intrinsics,
    tracking: TrackingModel,
    rng_frames: Rng,
    rng_depth: Rng,
    rng_detector: Rng,
    rng_hand: Rng,
    rng_steps: Rng,
    end_s: f64,
    frame_index: u64,
    finished: bool,
    next_depth_s: f64,
    next_detector_s: f64,
    next_hand_s: f64,
    last_rotation: Option<Quat>,
    world_from_room: Option<(Quat, Vec3)>,
    true_steps: u64,
    counted_steps: u64,
    steps_sent: Option<u64>,
    pending: VecDeque<(f64, u64, Input)>,
    seq: u64,
    truth: Vec<FrameTruth>,
    /// Every detector run's boxes with what each really is, by frame timestamp: what a vision
    /// model shown a crop of that box would see.
    detection_owners: Vec<(f64, DetectorTruth)>,
    counts: SimCounts,
    lock_pending: Option<PendingLock>,
    lock_sent: Option<TargetLock>,
    /// The room as it is now (scene changes edit it) and where the target stands.
    room: Room,
    target: Target,
    /// Scene changes still to come, in time order.
    changes: VecDeque<(f64, SceneChange)>,
}

impl<'r> Simulator<'r> {
    /// `walker` moves the person; `body` is the same body model the walker plans with.
    pub fn new(room: &Room, target: &Target, opts: &SimOptions, walker: Box<dyn Walker + 'r>, body: BodyModel) -> Simulator<'r> {
        let seed = opts.seed;
        let intrinsics = session_intrinsics(opts, &mut Rng::fork(seed, "intrinsics"));
        let c = &opts.camera;
        let depth_cam = DepthCamera::new(intrinsics.scaled_to(c.depth_width_px, c.depth_height_px));
        let end_s = walker.end_s().unwrap_or(opts.max_duration_s).min(opts.max_duration_s).max(0.0);
        let tracking = TrackingModel::new(&opts.tracking, end_s, Rng::fork(seed, "tracking"));
        let mut sim = Simulator {
            opts: opts.clone(),
            walker,
            body,
            scene: Scene::new(room, Some(target)),
            detector: DetectorModel::new(room, Some(target)).with_confusion_seed(seed),
            depth_cam,
            intrinsics,
            tracking,
            rng_frames: Rng::fork(seed, "frames"),
            rng_depth: Rng::fork(seed, "depth"),
            rng_detector: Rng::fork(seed, "detector"),
            rng_hand: Rng::fork(seed, "hand"),
            rng_steps: Rng::fork(seed, "pedometer"),
            end_s,
            frame_index: 0,
            finished: false,
            next_depth_s: 0.0,
            next_detector_s: 0.0,
            next_hand_s: 0.0,
            last_rotation: None,
            world_from_room: None,
            true_steps: 0,
            counted_steps: 0,
            steps_sent: None,
            pending: VecDeque::new(),
            seq: 0,
            truth: Vec::new(),
            detection_owners: Vec::new(),
            counts: SimCounts::default(),
            lock_pending: None,
            lock_sent: None,
            room: room.clone(),
            target: target.clone(),
            changes: VecDeque::new(),
        };
        if let Some(at) = opts.command_at_s.filter(|at| *at <= end_s) {
            let text = if opts.command_text.trim().is_empty() {
                format!("find the {}", room.target_object.label)
            } else {
                opts.command_text.clone()
            };
            sim.push(at, Input::UserCommand(UserCommand { text, source: CommandSource::Voice }));
        }
        // Sent once the first frame has fixed the world frame (it may be ARKit's).
        sim.lock_pending = opts.target_lock_at_s.filter(|at| *at <= end_s).map(|t_s| {
            let o = &room.target_object;
            let half_m = Vec3::new(o.radius_m, o.height_m * 0.5, o.radius_m);
            let centre_room_m = target.position_m + Vec3::Y * half_m.y;
            PendingLock { t_s, label: o.label.clone(), centre_room_m, half_m: half_m + Vec3::splat(LOCK_MARGIN_M) }
        });
        sim
    }

    /// Change the room at session time `at_s` (see [`SceneChange`]).
    pub fn schedule(&mut self, at_s: f64, change: SceneChange) {
        let i = self.changes.partition_point(|(t, _)| *t <= at_s);
        self.changes.insert(i, (at_s, change));
    }

    /// Where the target stands now (room frame, bottom centre).
    pub fn target_position_m(&self) -> Vec3 {
        self.target.position_m
    }

    fn apply_changes(&mut self, t_s: f64) {
        let mut changed = false;
        while self.changes.front().is_some_and(|(at, _)| *at <= t_s + TICK_EPS_S) {
            let Some((_, change)) = self.changes.pop_front() else { break };
            changed = true;
            match change {
                SceneChange::MoveTarget { to_room_m } => self.target.position_m = to_room_m,
                SceneChange::PlaceObstacle { label, class, center_room_m, half_extents_m } => {
                    let shape = Shape::Box { center_m: center_room_m, half_extents_m, yaw_rad: 0.0 };
                    let part = Part { name: None, shape, material: "fabric".into(), reflectivity: 0.5 };
                    match self.room.objects.iter_mut().find(|o| o.label == label) {
                        Some(o) => o.parts = vec![part],
                        None => self.room.objects.push(RoomObject {
                            id: format!("placed-{}", self.room.objects.len()),
                            kind: ObjectKind::Furniture,
                            label,
                            class,
                            material: "fabric".into(),
                            color: "grey".into(),
                            surface: String::new(),
                            tactile: String::new(),
                            obstacle: true,
                            group: None,
                            confusable_classes: Vec::new(),
                            parts: vec![part],
                        }),
                    }
                }
            }
        }
        if changed {
            self.scene = Scene::new(&self.room, Some(&self.target));
            self.detector = DetectorModel::new(&self.room, Some(&self.target)).with_confusion_seed(self.opts.seed);
        }
    }

    /// The target lock, once it is queued (from the first frame on).
    pub fn target_lock(&self) -> Option<&TargetLock> {
        self.lock_sent.as_ref()
    }

    /// The full-image intrinsics every frame carries (this session's calibration).
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// Session time of the last frame.
    pub fn end_s(&self) -> f64 {
        self.end_s
    }

    pub fn truth(&self) -> &[FrameTruth] {
        &self.truth
    }

    /// When the detector reported the target, and its box (normalised), for traces.
    pub fn target_detections(&self) -> impl Iterator<Item = (f64, [f32; 4])> + '_ {
        self.detection_owners
            .iter()
            .flat_map(|(t, boxes)| boxes.iter().filter(|(_, owner)| *owner == Some(Owner::Target)).map(move |(b, _)| (*t, *b)))
    }

    pub fn take_truth(&mut self) -> Vec<FrameTruth> {
        std::mem::take(&mut self.truth)
    }

    pub fn counts(&self) -> SimCounts {
        self.counts
    }

    pub fn tracking(&self) -> &TrackingModel {
        &self.tracking
    }

    fn frame_time(&self, i: u64) -> f64 {
        i as f64 / self.opts.fps
    }

    /// Insert keeping `(t, seq)` order; latencies are short so this lands near the back.
    fn push(&mut self, t_s: f64, input: Input) {
        self.seq += 1;
        let key = (t_s, self.seq);
        let at = self.pending.partition_point(|(t, s, _)| (*t, *s) <= key);
        self.pending.insert(at, (t_s, self.seq, input));
    }

    /// Due on this frame: the first frame at or after each tick.
    fn due(next_s: &mut f64, t_s: f64, hz: f64) -> bool {
        if hz <= 0.0 || t_s + TICK_EPS_S < *next_s {
            return false;
        }
        let period = 1.0 / hz;
        // Skip ticks that fell on dropped frames rather than bursting to catch up.
        while *next_s <= t_s + TICK_EPS_S {
            *next_s += period;
        }
        true
    }

    fn step_frame(&mut self) {
        let i = self.frame_index;
        self.frame_index += 1;
        let t = self.frame_time(i);
        if t > self.end_s + TICK_EPS_S {
            self.finished = true;
            return;
        }
        self.apply_changes(t);
        let state = self.walker.body_at(t);
        let (rotation, position) = self.body.camera_pose(&state, t);
        let reported = self.tracking.report(t, rotation, position, state.position_m);
        let (world_rot, world_pos) = self.room_to_world(rotation, position, reported.rotation, reported.position_m);
        if let Some(lock) = self.lock_pending.take() {
            let centre = self.room_point_to_world(lock.centre_room_m);
            let target = TargetBox { label: lock.label, min_m: (centre - lock.half_m).to_array(), max_m: (centre + lock.half_m).to_array() };
            self.push(lock.t_s, Input::Target(target.clone()));
            self.lock_sent = Some(TargetLock { t_s: lock.t_s, target });
        }
        let angular_speed_rad_s = self.last_rotation.map_or(0.0, |q| q.angle_between(rotation) * self.opts.fps as f32);
        self.last_rotation = Some(rotation);
        let dropped = i > 0 && self.opts.tracking.frame_drop_rate > 0.0 && self.rng_frames.chance(self.opts.tracking.frame_drop_rate);
        let mut truth = FrameTruth {
            t_s: t,
            camera_room: Pose::from_rotation_translation(rotation, position),
            reported: Pose::from_rotation_translation(world_rot, world_pos),
            tracking: reported.state,
            activity: state.activity,
            body_position_m: state.position_m.to_array(),
            body_yaw_rad: state.yaw_rad,
            dropped,
            has_depth: false,
            hand_reported: false,
            hand_miss: None,
            arm_raised: state.arm.is_some(),
            palm_center_room_m: state.arm.map(|a| a.palm_center_m.to_array()),
            true_steps: state.steps,
            counted_steps: self.counted_steps,
        };
        self.count_steps(&state);
        truth.counted_steps = self.counted_steps;
        if dropped {
            self.counts.dropped_frames += 1;
            self.truth.push(truth);
            return;
        }
        let timestamp_s = self.opts.frame_clock_offset_s + t;
        let arm = arm_primitives(&self.body, &state);
        let mut frame = CameraFrame {
            timestamp_s,
            world_from_camera: truth.reported,
            intrinsics: self.intrinsics,
            tracking: reported.state,
            depth_size: None,
            depth_m: Vec::new(),
            confidence: Vec::new(),
        };
        if Self::due(&mut self.next_depth_s, t, self.opts.depth_hz) {
            let img = self.depth_cam.render(&self.scene, &arm, rotation, position, &self.opts.depth, &mut self.rng_depth);
            frame.depth_size = Some(DepthSize { width_px: img.width_px, height_px: img.height_px });
            frame.depth_m = img.depth_m;
            frame.confidence = img.confidence;
            truth.has_depth = true;
            self.counts.depth_frames += 1;
        }
        self.counts.frames += 1;
        self.counts.limited_frames += (reported.state != TrackingState::Normal) as u64;
        self.push(t, Input::Frame(frame));
        if self.steps_sent != Some(self.counted_steps) {
            self.steps_sent = Some(self.counted_steps);
            self.counts.step_updates += 1;
            self.push(t, Input::Steps(Steps { cumulative: self.counted_steps }));
        }
        let cam = CameraView { rotation, position, intrinsics: self.intrinsics };
        if Self::due(&mut self.next_detector_s, t, self.opts.detector_hz) {
            let run = self.detector.run(&self.scene, &arm, &cam, angular_speed_rad_s, &self.opts.detector, &mut self.rng_detector);
            self.counts.detector_runs += 1;
            self.counts.detections += run.detections.len() as u64;
            self.counts.target_detections += run.target_detection.is_some() as u64;
            let at = t + self.opts.detector.latency_s;
            if self.detection_owners.len() < MAX_DETECTION_LOG {
                self.detection_owners.push((timestamp_s, run.detections.iter().map(|d| d.box_norm).zip(run.owners).collect()));
            }
            self.push(at, Input::Detections(Detections { frame_timestamp_s: timestamp_s, items: run.detections }));
        }
        // The hand detector only runs while a hand could be in view (the host gates it the same way).
        if state.arm.is_some() && Self::due(&mut self.next_hand_s, t, self.opts.hand_hz) {
            let hand = detect_hand(&state, &self.body, &self.scene, &arm, &cam, timestamp_s, &self.opts.hand, &mut self.rng_hand);
            match hand {
                Ok(pose) => {
                    truth.hand_reported = true;
                    self.counts.hand_poses += 1;
                    self.push(t + self.opts.hand.latency_s, Input::HandPose(pose));
                }
                Err(miss) => truth.hand_miss = Some(miss),
            }
        }
        self.truth.push(truth);
    }

    /// The pedometer: each new true step is counted unless missed (more often when shuffling on the spot).
    fn count_steps(&mut self, state: &BodyState) {
        while self.true_steps < state.steps {
            self.true_steps += 1;
            let p = &self.opts.pedometer;
            let miss = if state.turning_steps { p.turn_miss_rate } else { p.walk_miss_rate };
            if !(miss > 0.0 && self.rng_steps.chance(miss)) {
                self.counted_steps += 1;
            }
        }
    }

    /// Room-frame poses into the session's world frame (fixed by the first frame for ARKit's).
    fn room_to_world(&mut self, true_rot: Quat, true_pos: Vec3, rot: Quat, pos: Vec3) -> (Quat, Vec3) {
        match self.opts.world_frame {
            WorldFrame::Room => (rot, pos),
            WorldFrame::ArkitSession => {
                let (r, origin) = *self.world_from_room.get_or_insert_with(|| {
                    let fwd = true_rot * Vec3::NEG_Z;
                    let yaw = libm::atan2f(-fwd.x, -fwd.z);
                    (Quat::from_rotation_y(-yaw), true_pos)
                });
                ((r * rot).normalize(), r * (pos - origin))
            }
        }
    }
}

impl Simulator<'_> {
    /// Added to session time to make frame timestamps.
    pub fn frame_clock_offset_s(&self) -> f64 {
        self.opts.frame_clock_offset_s
    }

    /// What the detector box `box_norm` reported for the frame at `frame_timestamp_s` (session
    /// clock) really is: `None` for a false positive or a box it never reported.
    pub fn detection_owner(&self, frame_timestamp_s: f64, box_norm: [f32; 4]) -> Option<Owner> {
        let i = self.detection_owners.partition_point(|(t, _)| *t < frame_timestamp_s);
        let (t, boxes) = self.detection_owners.get(i)?;
        if *t != frame_timestamp_s {
            return None;
        }
        boxes.iter().find(|(b, _)| *b == box_norm).and_then(|(_, o)| *o)
    }

    /// Queue an input from outside the sensor loop (a host's LLM answer) at `t_s`; it comes out
    /// of the iterator in time order with the sensor inputs.
    pub fn inject(&mut self, t_s: f64, input: Input) {
        self.push(t_s, input);
    }

    /// A session world point in the room frame (ground truth, no drift).
    pub fn world_point_to_room(&self, p: Vec3) -> Vec3 {
        match (self.opts.world_frame, self.world_from_room) {
            (WorldFrame::ArkitSession, Some((r, origin))) => r.inverse() * p + origin,
            _ => p,
        }
    }

    /// A room-frame point in the session's world frame (ground truth, no drift); the ARKit frame
    /// is known from the first frame on.
    pub fn room_point_to_world(&self, p: Vec3) -> Vec3 {
        match (self.opts.world_frame, self.world_from_room) {
            (WorldFrame::ArkitSession, Some((r, origin))) => r * (p - origin),
            _ => p,
        }
    }
}

impl Iterator for Simulator<'_> {
    type Item = (f64, Input);

    fn next(&mut self) -> Option<(f64, Input)> {
        loop {
            // Every input a later frame makes is at or after that frame's time.
            let horizon = if self.finished { f64::INFINITY } else { self.frame_time(self.frame_index) };
            if self.pending.front().is_some_and(|(t, _, _)| *t < horizon) {
                return self.pending.pop_front().map(|(t, _, input)| (t, input));
            }
            if self.finished {
                return None;
            }
            self.step_frame();
        }
    }
}

/// This session's calibration: the nominal intrinsics with a small per-device offset.
fn session_intrinsics(opts: &SimOptions, rng: &mut Rng) -> Intrinsics {
    let c = &opts.camera;
    let focal = c.focal_jitter_px * rng.range(-1.0, 1.0) as f32;
    let (dx, dy) = (c.principal_jitter_px * rng.range(-1.0, 1.0) as f32, c.principal_jitter_px * rng.range(-1.0, 1.0) as f32);
    Intrinsics {
        fx: c.fx + focal,
        fy: c.fy + focal * (c.fy / c.fx),
        cx: c.cx + dx,
        cy: c.cy + dy,
        width_px: c.image_width_px,
        height_px: c.image_height_px,
    }
}
