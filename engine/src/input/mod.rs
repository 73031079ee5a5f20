//! Everything the host can tell the engine, as one serde enum tagged by `"type"`.
//!
//! Bulk buffers (depth, confidence) are `#[serde(skip)]`: they cross the wasm boundary as
//! typed arrays and live in their own MCAP channels, never inside JSON.

mod validate;

pub use validate::{validate_input, InputError, ValidationState, MAX_DEPTH_PIXELS};

use serde::{Deserialize, Serialize};

/// One host input. `t` (session time in seconds) is passed beside it to `Engine::handle_input`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Input {
    Frame(CameraFrame),
    Detections(Detections),
    HandPose(HandPose),
    Steps(Steps),
    UserCommand(UserCommand),
    LlmReply(LlmReply),
    LlmError(LlmError),
    Settings(SettingsPatch),
    Target(TargetBox),
}

impl Input {
    /// Short name used in transcripts and warnings.
    pub fn kind(&self) -> &'static str {
        match self {
            Input::Frame(_) => "frame",
            Input::Detections(_) => "detections",
            Input::HandPose(_) => "hand_pose",
            Input::Steps(_) => "steps",
            Input::UserCommand(_) => "user_command",
            Input::LlmReply(_) => "llm_reply",
            Input::LlmError(_) => "llm_error",
            Input::Settings(_) => "settings",
            Input::Target(_) => "target",
        }
    }
}

/// The host pins the target as a world-frame, axis-aligned box (gravity is +y): a test harness
/// that knows the ground truth, or a host with its own lock (the user tapped the object and
/// LiDAR measured it). The grounding stage produces the same lock from detections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetBox {
    pub label: String,
    pub min_m: [f32; 3],
    pub max_m: [f32; 3],
}

impl TargetBox {
    pub fn centre_m(&self) -> glam::Vec3 {
        (glam::Vec3::from_array(self.min_m) + glam::Vec3::from_array(self.max_m)) * 0.5
    }
}

/// A rigid transform: `position_m` and a unit quaternion `[x, y, z, w]`.
/// Named by its spaces where it is used (`world_from_camera`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position_m: [f32; 3],
    pub orientation_xyzw: [f32; 4],
}

impl Pose {
    pub const IDENTITY: Pose = Pose { position_m: [0.0; 3], orientation_xyzw: [0.0, 0.0, 0.0, 1.0] };

    pub fn translation(&self) -> glam::Vec3 {
        glam::Vec3::from_array(self.position_m)
    }

    /// The rotation, renormalised (validation has already rejected far-from-unit quaternions).
    pub fn rotation(&self) -> glam::Quat {
        glam::Quat::from_array(self.orientation_xyzw).normalize()
    }

    pub fn to_affine(&self) -> glam::Affine3A {
        glam::Affine3A::from_rotation_translation(self.rotation(), self.translation())
    }

    pub fn from_rotation_translation(rotation: glam::Quat, translation: glam::Vec3) -> Pose {
        Pose { position_m: translation.to_array(), orientation_xyzw: rotation.to_array() }
    }
}

/// Pinhole intrinsics in pixels for an image of `width_px` x `height_px`
/// (ARKit gives them for the 1920x1440 colour image; the engine scales them to the depth map).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width_px: u32,
    pub height_px: u32,
}

impl Intrinsics {
    /// The same camera at another resolution (for example the depth map's).
    pub fn scaled_to(&self, width_px: u32, height_px: u32) -> Intrinsics {
        let sx = width_px as f32 / self.width_px.max(1) as f32;
        let sy = height_px as f32 / self.height_px.max(1) as f32;
        Intrinsics { fx: self.fx * sx, fy: self.fy * sy, cx: self.cx * sx, cy: self.cy * sy, width_px, height_px }
    }

    /// Pixel centre (u, v) at depth `depth_m` to ARKit camera space (x right, y up, -z forward).
    pub fn unproject(&self, u: f32, v: f32, depth_m: f32) -> glam::Vec3 {
        glam::Vec3::new((u - self.cx) * depth_m / self.fx, -(v - self.cy) * depth_m / self.fy, -depth_m)
    }

    /// ARKit camera space to pixel coordinates; `None` behind the camera.
    pub fn project(&self, p_camera: glam::Vec3) -> Option<glam::Vec2> {
        let depth_m = -p_camera.z;
        if depth_m <= 1e-4 {
            return None;
        }
        Some(glam::Vec2::new(self.fx * p_camera.x / depth_m + self.cx, -self.fy * p_camera.y / depth_m + self.cy))
    }
}

/// ARKit's tracking states (WebXR maps `emulatedPosition` to `Limited`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingState {
    Normal,
    Limited,
    NotAvailable,
}

/// One camera frame. Depth, when present, is `depth_width_px * depth_height_px` metres (row-major,
/// top row first) with an optional confidence map of the same size (0 low, 1 medium, 2 high).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    /// Sensor capture time in seconds (the host's clock); must increase frame to frame.
    pub timestamp_s: f64,
    pub world_from_camera: Pose,
    pub intrinsics: Intrinsics,
    pub tracking: TrackingState,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_size: Option<DepthSize>,
    #[serde(skip)]
    pub depth_m: Vec<f32>,
    #[serde(skip)]
    pub confidence: Vec<u8>,
}

impl CameraFrame {
    /// A copy without the depth and confidence buffers (cheap: everything else is small).
    pub fn clone_meta(&self) -> CameraFrame {
        CameraFrame {
            timestamp_s: self.timestamp_s,
            world_from_camera: self.world_from_camera,
            intrinsics: self.intrinsics,
            tracking: self.tracking,
            depth_size: self.depth_size,
            depth_m: Vec::new(),
            confidence: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DepthSize {
    pub width_px: u32,
    pub height_px: u32,
}

/// The host detector's boxes for one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detections {
    /// Timestamp of the frame the detector ran on.
    pub frame_timestamp_s: f64,
    pub items: Vec<Detection>,
}

/// A 2D box in normalised image coordinates, origin top-left: `[x_min, y_min, x_max, y_max]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub label: String,
    pub score: f32,
    pub box_norm: [f32; 4],
}

/// 21 hand joints in MediaPipe order (wrist, thumb cmc..tip, index mcp..tip, ...), or in any
/// order when every joint carries its `name` (MediaPipe's `INDEX_FINGER_TIP`, Vision's `indexTip`
/// or `VNHLKITIP`), in normalised image coordinates with the origin bottom-left (Apple Vision's
/// convention, the default) or top-left (MediaPipe's: `origin: "top_left"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandPose {
    pub frame_timestamp_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chirality: Option<Chirality>,
    #[serde(default, skip_serializing_if = "ImageOrigin::is_bottom_left")]
    pub origin: ImageOrigin,
    pub joints: Vec<HandJoint>,
}

/// Where normalised image coordinates start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageOrigin {
    /// Apple Vision: y grows upward.
    #[default]
    BottomLeft,
    /// MediaPipe, detector boxes: y grows downward.
    TopLeft,
}

impl ImageOrigin {
    fn is_bottom_left(&self) -> bool {
        *self == ImageOrigin::BottomLeft
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Chirality {
    Left,
    Right,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandJoint {
    pub x: f32,
    pub y: f32,
    pub confidence: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
}

/// Number of hand joints every hand pose carries.
pub const HAND_JOINT_COUNT: usize = 21;

/// Pedometer: cumulative steps since the session started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Steps {
    pub cumulative: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UserCommand {
    pub text: String,
    #[serde(default)]
    pub source: CommandSource,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandSource {
    #[default]
    Voice,
    Typed,
    Button,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LlmReply {
    pub id: u64,
    pub text: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LlmError {
    pub id: u64,
    pub kind: LlmErrorKind,
    #[serde(default)]
    pub message: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LlmErrorKind {
    Timeout,
    Network,
    Http,
    Disabled,
    Invalid,
    /// The model refused to answer (structured-output refusal or content filter).
    Refused,
}

/// Settings the user can change while running; absent fields stay as they are.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SettingsPatch {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub user_height_m: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub language: Option<crate::Language>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speech_rate: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub llm_enabled: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verbosity: Option<crate::config::Verbosity>,
}
