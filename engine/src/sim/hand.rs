//! The reaching hand as the host's hand-pose detector reports it: 21 joints in MediaPipe /
//! Apple Vision order, built from the arm state's wrist, palm direction and thumb side with
//! anthropometric proportions, projected into the image (normalised, origin bottom-left) with
//! per-joint noise and confidence. Also the arm's solids, so the depth map and the object
//! detector see (and are occluded by) the arm.

use glam::Vec3;

use super::body::{ArmState, BodyModel, BodyState};
use super::detect::CameraView;
use super::geometry::Shape;
use super::options::HandOptions;
use super::scene::{Owner, Primitive, Scene};
use crate::input::{Chirality, HandJoint, HandPose, HAND_JOINT_COUNT};
use crate::rng::Rng;

/// Hand length (wrist crease to middle fingertip) and palm breadth, fractions of stature (Pheasant).
pub const HAND_LENGTH_RATIO: f32 = 0.108;
pub const PALM_BREADTH_RATIO: f32 = 0.05;
/// Radii of the arm's capsules: upper arm and forearm in a sleeve, the hand.
const UPPER_ARM_RADIUS_M: f32 = 0.05;
const FOREARM_RADIUS_M: f32 = 0.04;
const HAND_RADIUS_M: f32 = 0.028;
/// Skin and sleeve return less light than painted walls.
const ARM_REFLECTIVITY: f32 = 0.35;
/// Each finger joint bends this much toward the palm during a grasp: a relaxed, half-open hand.
const FINGER_CURL_RAD: f32 = 0.35;

/// Per finger (index, middle, ring, pinky): knuckle position along the palm and across it
/// (fractions of hand length / palm breadth, + toward the thumb), and phalanx lengths
/// (fractions of hand length).
const FINGERS: [(f32, f32, [f32; 3]); 4] = [
    (0.44, 0.36, [0.22, 0.13, 0.09]),
    (0.45, 0.12, [0.24, 0.15, 0.10]),
    (0.43, -0.12, [0.22, 0.14, 0.10]),
    (0.40, -0.36, [0.18, 0.11, 0.09]),
];

/// The 21 joints (room frame) in MediaPipe order: wrist, thumb CMC/MCP/IP/tip, then index,
/// middle, ring and pinky MCP/PIP/DIP/tip.
pub fn hand_joints(arm: &ArmState, height_m: f32) -> [Vec3; HAND_JOINT_COUNT] {
    let len = HAND_LENGTH_RATIO * height_m;
    let breadth = PALM_BREADTH_RATIO * height_m;
    let f = arm.palm_forward.normalize_or(Vec3::NEG_Z);
    let side = arm.thumb_side.normalize_or(Vec3::Y);
    // The palm faces across the grasp; fingers curl toward it.
    let palm_normal = f.cross(side).normalize_or(Vec3::X);
    let mut out = [arm.wrist_m; HAND_JOINT_COUNT];
    let w = arm.wrist_m;
    // Thumb: from the base of the palm, out toward the thumb side and forward.
    let thumb_dir = (f * 0.6 + side * 0.7 + palm_normal * 0.2).normalize_or(f);
    let cmc = w + f * (0.12 * len) + side * (0.22 * breadth);
    let mcp = cmc + thumb_dir * (0.22 * len);
    let ip = mcp + (thumb_dir * 0.6 + f * 0.5).normalize_or(f) * (0.16 * len);
    let tip = ip + (f * 0.8 + palm_normal * 0.3).normalize_or(f) * (0.12 * len);
    out[1] = cmc;
    out[2] = mcp;
    out[3] = ip;
    out[4] = tip;
    for (k, (along, across, phalanges)) in FINGERS.iter().enumerate() {
        let base = 5 + 4 * k;
        let mut p = w + f * (along * len) + side * (across * breadth);
        let mut dir = f;
        out[base] = p;
        for (j, seg) in phalanges.iter().enumerate() {
            dir = (dir * libm::cosf(FINGER_CURL_RAD) + palm_normal * libm::sinf(FINGER_CURL_RAD)).normalize_or(f);
            p += dir * (seg * len);
            out[base + 1 + j] = p;
        }
    }
    out
}

/// The arm as moving solids for the renderer (shoulder to elbow, elbow to wrist, the hand).
pub fn arm_primitives(body: &BodyModel, state: &BodyState) -> Vec<Primitive> {
    let Some(arm) = state.arm else {
        return Vec::new();
    };
    let shoulder = body.right_shoulder(state);
    let fingertips = arm.palm_center_m + arm.palm_forward * (0.5 * HAND_LENGTH_RATIO * body.height_m);
    [
        (shoulder, arm.elbow_m, UPPER_ARM_RADIUS_M),
        (arm.elbow_m, arm.wrist_m, FOREARM_RADIUS_M),
        (arm.wrist_m, fingertips, HAND_RADIUS_M),
    ]
    .into_iter()
    .map(|(a, b, r)| Primitive::new(Shape::Capsule { a_m: a, b_m: b, radius_m: r }, Owner::Arm, ARM_REFLECTIVITY))
    .collect()
}

/// Why a hand-pose run produced nothing (for statistics and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HandMiss {
    NoArm,
    OutOfView,
    Occluded,
    Missed,
}

#[allow(clippy::too_many_arguments)]
/// One hand-pose detector run on a frame with timestamp `frame_timestamp_s`.
pub fn detect_hand(
    state: &BodyState,
    body: &BodyModel,
    scene: &Scene,
    arm: &[Primitive],
    cam: &CameraView,
    frame_timestamp_s: f64,
    o: &HandOptions,
    rng: &mut Rng,
) -> Result<HandPose, HandMiss> {
    let Some(arm_state) = state.arm else {
        return Err(HandMiss::NoArm);
    };
    let joints = hand_joints(&arm_state, body.height_m);
    let (w, h) = (cam.intrinsics.width_px as f32, cam.intrinsics.height_px as f32);
    let pixels: Vec<Option<glam::Vec2>> = joints.iter().map(|p| cam.project(*p).filter(|px| cam.in_image(*px))).collect();
    let in_view = pixels.iter().filter(|p| p.is_some()).count();
    if (in_view as f32) < o.min_joints_in_view * HAND_JOINT_COUNT as f32 {
        return Err(HandMiss::OutOfView);
    }
    // The detector needs to see the hand itself, not furniture in front of it.
    let palm = arm_state.palm_center_m;
    if !cam.sees(scene, arm, palm, Owner::Arm) {
        return Err(HandMiss::Occluded);
    }
    if o.miss_rate > 0.0 && rng.chance(o.miss_rate) {
        return Err(HandMiss::Missed);
    }
    let mut out = Vec::with_capacity(HAND_JOINT_COUNT);
    for (i, px) in pixels.iter().enumerate() {
        let (x, y, confidence) = match px {
            Some(px) => {
                // Fingertips are the hardest joints to place.
                let conf = if matches!(i, 4 | 8 | 12 | 16 | 20) { 0.75 } else { 0.9 };
                let c = (conf + 0.05 * rng.normal() as f32).clamp(0.3, 1.0);
                (px.x / w, 1.0 - px.y / h, c)
            }
            None => {
                // Outside the image the detector extrapolates: clamp to the border, low confidence.
                let raw = cam.project(joints[i]).unwrap_or(glam::Vec2::new(w * 0.5, h));
                (raw.x / w, 1.0 - raw.y / h, 0.1)
            }
        };
        let jx = o.jitter_norm * rng.normal() as f32;
        let jy = o.jitter_norm * rng.normal() as f32;
        out.push(HandJoint { x: (x + jx).clamp(0.0, 1.0), y: (y + jy).clamp(0.0, 1.0), confidence, name: None });
    }
    Ok(HandPose { frame_timestamp_s, chirality: Some(Chirality::Right), origin: Default::default(), joints: out })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_follow_the_palm_and_keep_finger_order() {
        let arm = ArmState {
            elbow_m: Vec3::new(0.2, 0.9, -0.2),
            wrist_m: Vec3::new(0.1, 0.8, -0.5),
            palm_center_m: Vec3::new(0.1, 0.8, -0.55),
            palm_forward: Vec3::NEG_Z,
            thumb_side: Vec3::Y,
        };
        let j = hand_joints(&arm, 1.7);
        assert_eq!(j[0], arm.wrist_m);
        // Fingertips are ahead of the wrist by most of a hand length; middle is the longest.
        let reach = |i: usize| arm.wrist_m.z - j[i].z;
        assert!(reach(12) > 0.1 && reach(12) < 0.2, "{}", reach(12));
        assert!(reach(12) > reach(20));
        // The index knuckle is on the thumb side (up) of the pinky knuckle.
        assert!(j[5].y > j[17].y);
        for p in j {
            assert!(p.distance(arm.wrist_m) < 0.2);
        }
    }
}
