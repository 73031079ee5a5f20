//! What a developer view draws. Built on demand; never mutates the engine.

use serde::{Deserialize, Serialize};

use crate::guide::WalkSnapshot;
use crate::input::{Detections, Intrinsics, Pose, TargetBox, TrackingState};
use crate::map::MapSummary;
use crate::output::Stage;
use crate::Engine;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub t_s: f64,
    pub stage: Stage,
    pub tracking: Option<TrackingState>,
    pub world_from_camera: Option<Pose>,
    pub intrinsics: Option<Intrinsics>,
    /// Camera positions, decimated, oldest first.
    pub trail_world_m: Vec<[f32; 3]>,
    /// Voxel-deduplicated depth points in the world frame.
    pub points_world_m: Vec<[f32; 3]>,
    pub requested_object: Option<String>,
    /// The detector's latest boxes, for drawing over the camera view.
    pub detections: Option<Detections>,
    /// The map's extent and counts; the grid cells come separately as bytes (`grid_cells`).
    pub map: MapSummary,
    /// The locked target box, world frame.
    pub target: Option<TargetBox>,
    /// Route, approach reach, step length and the current instruction, while walking.
    pub walk: WalkSnapshot,
    /// Entities, LLM traffic and grounding counters.
    pub ground: crate::ground::GroundSnapshot,
    /// The hand stage: phase, smoothed hand, body-frame offset to the target, touch route.
    pub reach: crate::reach::ReachSnapshot,
    /// Where the locked target is from the user, for a host's audio beacon (stereo-panned
    /// tick): while walking to it or reaching for it.
    pub beacon: Option<Beacon>,
    /// The clock-direction tutorial's phase while it runs (`starting`, `orienting`, `walking`).
    pub tutorial: Option<String>,
    pub frames_accepted: u64,
    pub depth_frames_accepted: u64,
    pub inputs_accepted: u64,
    pub inputs_rejected: u64,
    pub outputs_dropped: u64,
}

impl Snapshot {
    pub(crate) fn build(engine: &Engine) -> Snapshot {
        let frames = engine.frames();
        let latest = frames.latest();
        let (inputs_accepted, inputs_rejected, outputs_dropped) = engine.counters();
        Snapshot {
            t_s: engine.now_s(),
            stage: engine.stage(),
            tracking: engine.tracking(),
            world_from_camera: latest.map(|f| f.world_from_camera),
            intrinsics: latest.map(|f| f.intrinsics),
            trail_world_m: frames.trail_world_m().to_vec(),
            points_world_m: frames.sample_world_m(),
            requested_object: engine.requested_object().map(str::to_string),
            detections: engine.last_detections().cloned(),
            map: engine.mapper().summary(),
            target: engine.target().cloned(),
            walk: engine.walk().snapshot(),
            ground: engine.ground().snapshot(),
            reach: engine.reach().snapshot(),
            beacon: Beacon::of(engine),
            tutorial: engine.tutorial().map(|t| t.phase().to_string()),
            frames_accepted: frames.frames_accepted(),
            depth_frames_accepted: frames.depth_frames_accepted(),
            inputs_accepted,
            inputs_rejected,
            outputs_dropped,
        }
    }
}

/// The target's direction and distance from the chest camera, body-relative.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Beacon {
    /// Horizontal angle from the user's facing to the target centre: positive to the right,
    /// 0 ahead, +-180 behind.
    pub bearing_deg: f32,
    /// Horizontal distance from the camera to the target centre.
    pub distance_m: f32,
}

impl Beacon {
    fn of(engine: &Engine) -> Option<Beacon> {
        if !matches!(engine.stage(), Stage::Walking | Stage::Reaching) {
            return None;
        }
        let target = engine.target()?;
        let frame = engine.frames().latest()?;
        let facing = crate::guide::facing(frame.world_from_camera.rotation())?;
        let p = frame.world_from_camera.translation();
        let c = (glam::Vec3::from(target.min_m) + glam::Vec3::from(target.max_m)) * 0.5;
        let to = glam::Vec2::new(c.x - p.x, c.z - p.z);
        let bearing_deg = crate::guide::signed_angle_deg(facing, to);
        (bearing_deg.is_finite() && to.is_finite()).then_some(Beacon { bearing_deg, distance_m: to.length() })
    }
}
