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
            frames_accepted: frames.frames_accepted(),
            depth_frames_accepted: frames.depth_frames_accepted(),
            inputs_accepted,
            inputs_rejected,
            outputs_dropped,
        }
    }
}
