//! Input validation: everything the host sends is checked here, once, before any stage sees it.
//! A rejected input is never half-applied.

use super::*;
use crate::config::{MAX_USER_HEIGHT_M, MIN_USER_HEIGHT_M};

/// Largest depth map accepted (pixels). ARKit gives 256x192, WebXR phones less; this bounds memory.
pub const MAX_DEPTH_PIXELS: usize = 1024 * 1024;
/// Positions further than this from the world origin are tracking garbage, not a room.
pub const MAX_POSITION_M: f32 = 10_000.0;
/// Quaternions whose norm is further than this from 1 are rejected rather than renormalised.
pub const QUATERNION_NORM_TOLERANCE: f32 = 0.05;
/// Focal lengths accepted, in pixels.
pub const MIN_FOCAL_PX: f32 = 1.0;
pub const MAX_FOCAL_PX: f32 = 100_000.0;
/// Bounds on strings and lists so a hostile or broken host cannot grow the engine without limit.
pub const MAX_TEXT_BYTES: usize = 64 * 1024;
pub const MAX_DETECTIONS: usize = 256;
pub const MAX_LABEL_BYTES: usize = 128;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error("session time {t_s} is not a finite number")]
    NonFiniteTime { t_s: f64 },
    #[error("input at {t_s:.3} s arrived after {last_t_s:.3} s: time went backwards")]
    TimeWentBackwards { t_s: f64, last_t_s: f64 },
    #[error("frame timestamp {timestamp_s} does not increase past the previous frame's {previous_s}")]
    FrameTimestampNotIncreasing { timestamp_s: f64, previous_s: f64 },
    #[error("{field} is not finite")]
    NonFinite { field: &'static str },
    #[error("{field} is out of range: {detail}")]
    OutOfRange { field: &'static str, detail: String },
    #[error("depth map is {width_px}x{height_px} but carries {len} values")]
    DepthSizeMismatch { width_px: u32, height_px: u32, len: usize },
    #[error("confidence map has {len} values, expected {expected} or none")]
    ConfidenceSizeMismatch { len: usize, expected: usize },
    #[error("depth buffer given without its size")]
    DepthWithoutSize,
    #[error("hand pose has {count} joints, expected 21")]
    WrongJointCount { count: usize },
    #[error("pedometer went from {previous} to {cumulative} steps: counts only go up")]
    StepsWentBackwards { cumulative: u64, previous: u64 },
    #[error("{field} is too long ({len} > {max})")]
    TooLong { field: &'static str, len: usize, max: usize },
    #[error("malformed input: {0}")]
    Malformed(String),
}

impl InputError {
    /// Stable machine-readable code for warnings and the JS side.
    pub fn code(&self) -> &'static str {
        match self {
            InputError::NonFiniteTime { .. } => "non_finite_time",
            InputError::TimeWentBackwards { .. } => "time_went_backwards",
            InputError::FrameTimestampNotIncreasing { .. } => "frame_timestamp_not_increasing",
            InputError::NonFinite { .. } => "non_finite",
            InputError::OutOfRange { .. } => "out_of_range",
            InputError::DepthSizeMismatch { .. } => "depth_size_mismatch",
            InputError::ConfidenceSizeMismatch { .. } => "confidence_size_mismatch",
            InputError::DepthWithoutSize => "depth_without_size",
            InputError::WrongJointCount { .. } => "wrong_joint_count",
            InputError::StepsWentBackwards { .. } => "steps_went_backwards",
            InputError::TooLong { .. } => "too_long",
            InputError::Malformed(_) => "malformed",
        }
    }
}

/// What validation needs to remember between inputs.
#[derive(Debug, Clone, Default)]
pub struct ValidationState {
    pub last_t_s: Option<f64>,
    pub last_frame_timestamp_s: Option<f64>,
    pub last_steps: Option<u64>,
}

/// Check `input` at session time `t_s` against its own invariants and against `state`.
/// Does not update `state`; the engine does that once the input is accepted.
pub fn validate_input(t_s: f64, input: &Input, state: &ValidationState) -> Result<(), InputError> {
    if !t_s.is_finite() {
        return Err(InputError::NonFiniteTime { t_s });
    }
    if let Some(last_t_s) = state.last_t_s {
        if t_s < last_t_s {
            return Err(InputError::TimeWentBackwards { t_s, last_t_s });
        }
    }
    match input {
        Input::Frame(frame) => validate_frame(frame, state),
        Input::Detections(d) => validate_detections(d),
        Input::HandPose(h) => validate_hand(h),
        Input::Steps(s) => match state.last_steps {
            Some(previous) if s.cumulative < previous => {
                Err(InputError::StepsWentBackwards { cumulative: s.cumulative, previous })
            }
            _ => Ok(()),
        },
        Input::UserCommand(c) => check_len("user_command.text", c.text.len(), MAX_TEXT_BYTES),
        Input::LlmReply(r) => check_len("llm_reply.text", r.text.len(), MAX_TEXT_BYTES),
        Input::LlmError(e) => check_len("llm_error.message", e.message.len(), MAX_TEXT_BYTES),
        Input::Settings(s) => validate_settings(s),
        Input::Target(b) => validate_target(b),
    }
}

/// Largest target box side accepted: the engine guides to objects a hand can pick up, and a
/// box larger than this is a mis-measurement, not a thermos.
pub const MAX_TARGET_SIDE_M: f32 = 3.0;

fn validate_target(b: &TargetBox) -> Result<(), InputError> {
    if b.label.trim().is_empty() {
        return Err(out_of_range("target.label", "is empty".into()));
    }
    check_len("target.label", b.label.len(), MAX_LABEL_BYTES)?;
    finite("target.min_m", &b.min_m)?;
    finite("target.max_m", &b.max_m)?;
    for k in 0..3 {
        let side_m = b.max_m[k] - b.min_m[k];
        if !(0.0..=MAX_TARGET_SIDE_M).contains(&side_m) {
            return Err(out_of_range("target", format!("side {k} is {side_m} m (0 to {MAX_TARGET_SIDE_M} m)")));
        }
        if b.min_m[k].abs() > MAX_POSITION_M || b.max_m[k].abs() > MAX_POSITION_M {
            return Err(out_of_range("target", format!("is beyond {MAX_POSITION_M} m")));
        }
    }
    Ok(())
}

fn check_len(field: &'static str, len: usize, max: usize) -> Result<(), InputError> {
    if len > max {
        Err(InputError::TooLong { field, len, max })
    } else {
        Ok(())
    }
}

fn finite(field: &'static str, values: &[f32]) -> Result<(), InputError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(InputError::NonFinite { field })
    }
}

fn out_of_range(field: &'static str, detail: String) -> InputError {
    InputError::OutOfRange { field, detail }
}

fn validate_frame(frame: &CameraFrame, state: &ValidationState) -> Result<(), InputError> {
    if !frame.timestamp_s.is_finite() {
        return Err(InputError::NonFinite { field: "frame.timestamp_s" });
    }
    if let Some(previous_s) = state.last_frame_timestamp_s {
        if frame.timestamp_s <= previous_s {
            return Err(InputError::FrameTimestampNotIncreasing { timestamp_s: frame.timestamp_s, previous_s });
        }
    }
    validate_pose(&frame.world_from_camera)?;
    validate_intrinsics(&frame.intrinsics)?;
    validate_depth(frame)
}

pub(crate) fn validate_pose(pose: &Pose) -> Result<(), InputError> {
    finite("world_from_camera.position_m", &pose.position_m)?;
    finite("world_from_camera.orientation_xyzw", &pose.orientation_xyzw)?;
    if pose.position_m.iter().any(|c| c.abs() > MAX_POSITION_M) {
        return Err(out_of_range("world_from_camera.position_m", format!("{:?} is beyond {MAX_POSITION_M} m", pose.position_m)));
    }
    let norm = glam::Vec4::from_array(pose.orientation_xyzw).length();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(out_of_range("world_from_camera.orientation_xyzw", format!("quaternion norm {norm} is not 1")));
    }
    Ok(())
}

fn validate_intrinsics(k: &Intrinsics) -> Result<(), InputError> {
    finite("intrinsics", &[k.fx, k.fy, k.cx, k.cy])?;
    if k.width_px == 0 || k.height_px == 0 || k.width_px > 16_384 || k.height_px > 16_384 {
        return Err(out_of_range("intrinsics.size", format!("{}x{} px", k.width_px, k.height_px)));
    }
    // A focal length under a pixel (or above 100,000) is no camera: unprojecting with it puts
    // depth points at infinity (the fuzzer found 1e-30 passing as "positive").
    if !(MIN_FOCAL_PX..=MAX_FOCAL_PX).contains(&k.fx) || !(MIN_FOCAL_PX..=MAX_FOCAL_PX).contains(&k.fy) {
        return Err(out_of_range("intrinsics.focal", format!("fx {} fy {} must be {MIN_FOCAL_PX} to {MAX_FOCAL_PX} px", k.fx, k.fy)));
    }
    if k.cx < 0.0 || k.cy < 0.0 || k.cx > k.width_px as f32 || k.cy > k.height_px as f32 {
        return Err(out_of_range("intrinsics.principal_point", format!("({}, {}) is outside the image", k.cx, k.cy)));
    }
    Ok(())
}

fn validate_depth(frame: &CameraFrame) -> Result<(), InputError> {
    let Some(size) = frame.depth_size else {
        if frame.depth_m.is_empty() && frame.confidence.is_empty() {
            return Ok(());
        }
        return Err(InputError::DepthWithoutSize);
    };
    let pixels = size.width_px as usize * size.height_px as usize;
    if pixels == 0 || pixels > MAX_DEPTH_PIXELS {
        return Err(out_of_range("depth_size", format!("{}x{} px", size.width_px, size.height_px)));
    }
    if frame.depth_m.len() != pixels {
        return Err(InputError::DepthSizeMismatch {
            width_px: size.width_px,
            height_px: size.height_px,
            len: frame.depth_m.len(),
        });
    }
    if !frame.confidence.is_empty() && frame.confidence.len() != pixels {
        return Err(InputError::ConfidenceSizeMismatch { len: frame.confidence.len(), expected: pixels });
    }
    // Individual NaN / zero / negative depth pixels are normal sensor holes, not a broken frame:
    // the consumers skip them. Confidence values above 2 are clamped by consumers likewise.
    Ok(())
}

fn validate_detections(d: &Detections) -> Result<(), InputError> {
    if !d.frame_timestamp_s.is_finite() {
        return Err(InputError::NonFinite { field: "detections.frame_timestamp_s" });
    }
    check_len("detections.items", d.items.len(), MAX_DETECTIONS)?;
    for item in &d.items {
        check_len("detection.label", item.label.len(), MAX_LABEL_BYTES)?;
        finite("detection.score", &[item.score])?;
        finite("detection.box_norm", &item.box_norm)?;
        if !(0.0..=1.0).contains(&item.score) {
            return Err(out_of_range("detection.score", format!("{}", item.score)));
        }
        let [x0, y0, x1, y1] = item.box_norm;
        let inside = |v: f32| (-0.01..=1.01).contains(&v);
        if !(inside(x0) && inside(y0) && inside(x1) && inside(y1)) || x1 < x0 || y1 < y0 {
            return Err(out_of_range("detection.box_norm", format!("{:?}", item.box_norm)));
        }
    }
    Ok(())
}

fn validate_hand(h: &HandPose) -> Result<(), InputError> {
    if !h.frame_timestamp_s.is_finite() {
        return Err(InputError::NonFinite { field: "hand_pose.frame_timestamp_s" });
    }
    if h.joints.len() != HAND_JOINT_COUNT {
        return Err(InputError::WrongJointCount { count: h.joints.len() });
    }
    for j in &h.joints {
        finite("hand_pose.joints", &[j.x, j.y, j.confidence])?;
        if !(0.0..=1.0).contains(&j.confidence) {
            return Err(out_of_range("hand_pose.joints.confidence", format!("{}", j.confidence)));
        }
        if j.name.as_ref().is_some_and(|n| n.len() > MAX_LABEL_BYTES) {
            return Err(out_of_range("hand_pose.joints.name", "too long".to_string()));
        }
    }
    // Named joints must name each of the 21 once (they may then come in any order).
    if h.joints.iter().any(|j| j.name.is_some()) && crate::reach::hand::canonical_joints(h).is_none() {
        return Err(out_of_range("hand_pose.joints.name", "names must cover the 21 joints once each".to_string()));
    }
    Ok(())
}

fn validate_settings(s: &SettingsPatch) -> Result<(), InputError> {
    if let Some(h) = s.user_height_m {
        finite("settings.user_height_m", &[h])?;
        if !(MIN_USER_HEIGHT_M..=MAX_USER_HEIGHT_M).contains(&h) {
            return Err(out_of_range("settings.user_height_m", format!("{h} m")));
        }
    }
    if let Some(r) = s.speech_rate {
        finite("settings.speech_rate", &[r])?;
        if !(0.25..=4.0).contains(&r) {
            return Err(out_of_range("settings.speech_rate", format!("{r}")));
        }
    }
    Ok(())
}
