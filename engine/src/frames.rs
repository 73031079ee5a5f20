//! The kept frame path: latest pose, a decimated camera trail and a voxel-deduplicated sample
//! of world-frame depth points for drawing. Later stages (mapping) read the same frames.

use std::collections::{BTreeMap, VecDeque};

use glam::Vec3;

use crate::input::{CameraFrame, Pose, TrackingState};

/// A new trail point is kept once the camera has moved this far from the last one.
pub const TRAIL_SPACING_M: f32 = 0.05;
pub const MAX_TRAIL_POINTS: usize = 4096;
/// Depth pixels are sampled on this stride (pixels) for the drawing sample.
pub const SAMPLE_STRIDE_PX: usize = 8;
/// The drawing sample keeps one point per cell of this size...
pub const SAMPLE_CELL_M: f32 = 0.10;
/// ...and at most this many cells, dropping the oldest first.
pub const MAX_SAMPLE_POINTS: usize = 20_000;
/// Depth beyond this is ignored for the sample (ARKit LiDAR is reliable to about 5 m).
pub const MAX_SAMPLE_RANGE_M: f32 = 5.0;
/// Lowest confidence (0 low, 1 medium, 2 high) a pixel needs to enter the sample.
pub const MIN_SAMPLE_CONFIDENCE: u8 = 1;

type CellKey = (i32, i32, i32);

/// Recent frame poses kept for placing detections (2 s at 60 Hz).
pub const POSE_RING_FRAMES: usize = 120;
/// Recent depth frames kept with their buffers (about 200 KB each at 256 x 192).
pub const DEPTH_RING_FRAMES: usize = 3;

fn nearest<'a>(frames: impl Iterator<Item = &'a CameraFrame>, timestamp_s: f64, tolerance_s: f64) -> Option<&'a CameraFrame> {
    frames
        .map(|f| ((f.timestamp_s - timestamp_s).abs(), f))
        .filter(|(dt, _)| *dt <= tolerance_s)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, f)| f)
}

#[derive(Debug, Default)]
pub struct FrameStore {
    /// The latest frame, without its depth buffers (those live in `latest_depth`).
    latest: Option<CameraFrame>,
    /// The last few frames that carried depth (depth arrives at a fraction of the pose rate),
    /// oldest first, with the session time each arrived: detections refer to a frame a few
    /// tens of milliseconds old and are placed in 3D with that frame's depth.
    depth_ring: VecDeque<(f64, CameraFrame)>,
    /// Poses of the recent frames (no buffers), oldest first: a detection's box is projected
    /// with the pose of the frame the detector ran on.
    pose_ring: VecDeque<CameraFrame>,
    frames_accepted: u64,
    depth_frames_accepted: u64,
    trail_world_m: Vec<[f32; 3]>,
    sample_cells: BTreeMap<CellKey, [f32; 3]>,
    sample_order: VecDeque<CellKey>,
}

impl FrameStore {
    /// Keep an accepted (validated) frame. Frames without usable tracking are kept as the latest
    /// frame but do not extend the trail or the point sample: their pose is not trustworthy.
    pub fn push(&mut self, t_s: f64, frame: CameraFrame) {
        self.frames_accepted += 1;
        if frame.depth_size.is_some() {
            self.depth_frames_accepted += 1;
        }
        if frame.tracking == TrackingState::Normal {
            self.extend_trail(&frame.world_from_camera);
            self.sample_points(&frame);
        }
        if self.pose_ring.len() >= POSE_RING_FRAMES {
            self.pose_ring.pop_front();
        }
        self.pose_ring.push_back(frame.clone_meta());
        if frame.depth_size.is_some() {
            let meta = frame.clone_meta();
            if self.depth_ring.len() >= DEPTH_RING_FRAMES {
                self.depth_ring.pop_front();
            }
            self.depth_ring.push_back((t_s, frame));
            self.latest = Some(meta);
        } else {
            self.latest = Some(frame);
        }
    }

    /// The recent frame whose sensor timestamp is nearest `timestamp_s`, if one is within `tolerance_s`.
    pub fn pose_at(&self, timestamp_s: f64, tolerance_s: f64) -> Option<&CameraFrame> {
        nearest(self.pose_ring.iter(), timestamp_s, tolerance_s)
    }

    /// The recent depth frame whose sensor timestamp is nearest `timestamp_s`, within `tolerance_s`.
    pub fn depth_at(&self, timestamp_s: f64, tolerance_s: f64) -> Option<&CameraFrame> {
        nearest(self.depth_ring.iter().map(|(_, f)| f), timestamp_s, tolerance_s)
    }

    /// The camera's angular speed (rad/s) at the recent frame nearest `timestamp_s`, from it and
    /// the frame before: the motion-blur proxy of the view quality score.
    pub fn angular_speed_at(&self, timestamp_s: f64) -> f32 {
        let i = self.pose_ring.iter().position(|f| f.timestamp_s >= timestamp_s).unwrap_or(self.pose_ring.len());
        let (Some(a), Some(b)) = (i.checked_sub(1).and_then(|j| self.pose_ring.get(j)), self.pose_ring.get(i)) else {
            return 0.0;
        };
        let dt = (b.timestamp_s - a.timestamp_s) as f32;
        if dt <= 1e-4 {
            return 0.0;
        }
        let angle = a.world_from_camera.rotation().angle_between(b.world_from_camera.rotation());
        if angle.is_finite() {
            angle / dt
        } else {
            0.0
        }
    }

    /// The latest frame's pose, intrinsics and tracking; its depth buffers are empty (see
    /// [`FrameStore::latest_depth`]).
    pub fn latest(&self) -> Option<&CameraFrame> {
        self.latest.as_ref()
    }

    /// The latest frame that carried depth, with its buffers, and the session time it arrived.
    pub fn latest_depth(&self) -> Option<(f64, &CameraFrame)> {
        self.depth_ring.back().map(|(t_s, f)| (*t_s, f))
    }

    pub fn frames_accepted(&self) -> u64 {
        self.frames_accepted
    }

    pub fn depth_frames_accepted(&self) -> u64 {
        self.depth_frames_accepted
    }

    pub fn trail_world_m(&self) -> &[[f32; 3]] {
        &self.trail_world_m
    }

    /// The point sample in insertion order (deterministic).
    pub fn sample_world_m(&self) -> Vec<[f32; 3]> {
        self.sample_order.iter().filter_map(|k| self.sample_cells.get(k).copied()).collect()
    }

    fn extend_trail(&mut self, world_from_camera: &Pose) {
        let p = world_from_camera.translation();
        let far_enough = match self.trail_world_m.last() {
            Some(last) => p.distance(Vec3::from_array(*last)) >= TRAIL_SPACING_M,
            None => true,
        };
        if !far_enough {
            return;
        }
        if self.trail_world_m.len() >= MAX_TRAIL_POINTS {
            // Halve the resolution of the old trail rather than forget where the user came from.
            let kept: Vec<[f32; 3]> = self.trail_world_m.iter().step_by(2).copied().collect();
            self.trail_world_m = kept;
        }
        self.trail_world_m.push(p.to_array());
    }

    fn sample_points(&mut self, frame: &CameraFrame) {
        let Some(size) = frame.depth_size else { return };
        let (w, h) = (size.width_px as usize, size.height_px as usize);
        let k = frame.intrinsics.scaled_to(size.width_px, size.height_px);
        let world_from_camera = frame.world_from_camera.to_affine();
        for v in (SAMPLE_STRIDE_PX / 2..h).step_by(SAMPLE_STRIDE_PX) {
            for u in (SAMPLE_STRIDE_PX / 2..w).step_by(SAMPLE_STRIDE_PX) {
                let i = v * w + u;
                let depth_m = frame.depth_m[i];
                if !(depth_m > 0.0 && depth_m <= MAX_SAMPLE_RANGE_M) {
                    continue;
                }
                if frame.confidence.get(i).is_some_and(|&c| c < MIN_SAMPLE_CONFIDENCE) {
                    continue;
                }
                let p_camera = k.unproject(u as f32 + 0.5, v as f32 + 0.5, depth_m);
                let p_world = world_from_camera.transform_point3(p_camera);
                self.insert_sample(p_world);
            }
        }
    }

    fn insert_sample(&mut self, p_world: Vec3) {
        if !p_world.is_finite() {
            return;
        }
        let cell = (p_world / SAMPLE_CELL_M).floor();
        let key = (cell.x as i32, cell.y as i32, cell.z as i32);
        if self.sample_cells.insert(key, p_world.to_array()).is_some() {
            return; // refreshed an existing cell
        }
        self.sample_order.push_back(key);
        if self.sample_order.len() > MAX_SAMPLE_POINTS {
            if let Some(old) = self.sample_order.pop_front() {
                self.sample_cells.remove(&old);
            }
        }
    }
}
