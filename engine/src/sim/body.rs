//! The simulated person: a body state per time step (what a walker produces) and the body
//! kinematics that turn it into a chest camera pose, a shoulder and an arm (what the sensors see).
//!
//! Swapping the scripted walk for a closed-loop walker means implementing [`Walker`]; the
//! sensor rendering only ever sees [`BodyState`]s.

use glam::{Quat, Vec2, Vec3};
use serde::Serialize;

use super::geometry::direction_of_yaw;
use super::options::CameraOptions;
use crate::rng::Rng;

/// Winter (after Drillis & Contini 1966), fractions of stature.
pub const SHOULDER_RATIO: f32 = 0.818;
pub const HIP_RATIO: f32 = 0.530;
pub const UPPER_ARM_RATIO: f32 = 0.186;
pub const FOREARM_RATIO: f32 = 0.146;
/// Half the shoulder width (biacromial breadth about 0.23 of stature).
pub const HALF_SHOULDER_RATIO: f32 = 0.115;
/// Wrist to palm centre, fraction of stature (hand length is about 0.108).
pub const PALM_OFFSET_RATIO: f32 = 0.03;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Activity {
    Standing,
    Scanning,
    Turning,
    Walking,
    Reaching,
    Touching,
}

/// Where the reaching (right) arm is, room frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArmState {
    pub elbow_m: Vec3,
    pub wrist_m: Vec3,
    pub palm_center_m: Vec3,
    /// Unit direction from the wrist along the palm to the fingers.
    pub palm_forward: Vec3,
    /// Unit direction of the thumb side of the hand (perpendicular to `palm_forward`).
    pub thumb_side: Vec3,
}

/// The body at one instant, room frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BodyState {
    /// Floor point under the body axis `(x, z)`.
    pub position_m: Vec2,
    /// Facing (0 faces -z, positive turns left).
    pub yaw_rad: f32,
    /// Forward torso lean about the hips.
    pub lean_rad: f32,
    /// How far the hips are lowered (knees bent).
    pub crouch_m: f32,
    /// Continuous gait progress: +1 per step (walking) or per `turn_step_deg` (turning on the spot).
    pub gait_progress: f32,
    /// 0 standing still .. 1 walking at full speed; scales sway and bob.
    pub gait_amplitude: f32,
    /// True cumulative steps taken (before the pedometer's misses).
    pub steps: u64,
    /// Whether the step counted last was a shuffle on the spot.
    pub turning_steps: bool,
    pub activity: Activity,
    pub arm: Option<ArmState>,
}

impl BodyState {
    pub fn standing(position_m: Vec2, yaw_rad: f32) -> BodyState {
        BodyState {
            position_m,
            yaw_rad,
            lean_rad: 0.0,
            crouch_m: 0.0,
            gait_progress: 0.0,
            gait_amplitude: 0.0,
            steps: 0,
            turning_steps: false,
            activity: Activity::Standing,
            arm: None,
        }
    }
}

/// Anything that moves the simulated person. Called with non-decreasing session times.
pub trait Walker {
    /// The body at session time `t_s`.
    fn body_at(&mut self, t_s: f64) -> BodyState;
    /// When the walk is over (`None`: it has not decided yet; a closed-loop walker may not know).
    fn end_s(&self) -> Option<f64>;
    /// When the hand first touched the target, if it has.
    fn touched_at_s(&self) -> Option<f64> {
        None
    }
}

/// Body proportions and the chest mount.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyModel {
    pub height_m: f32,
    pub chest_height_m: f32,
    pub chest_forward_m: f32,
    pub pitch_down_rad: f32,
    pub mount_roll_rad: f32,
    sway_lateral_m: f32,
    bob_vertical_m: f32,
    sway_yaw_rad: f32,
    sway_roll_rad: f32,
    wobble_rad: f32,
    wobble_phase: [f32; 6],
}

impl BodyModel {
    /// `rng` draws the session's mount pitch and wobble phases.
    pub fn new(height_m: f32, camera: &CameraOptions, rng: &mut Rng) -> BodyModel {
        let pitch = camera.pitch_down_deg as f64 + rng.range(-1.0, 1.0) * camera.pitch_spread_deg as f64;
        let mut wobble_phase = [0.0f32; 6];
        for p in &mut wobble_phase {
            *p = rng.range(0.0, std::f64::consts::TAU) as f32;
        }
        BodyModel {
            height_m,
            chest_height_m: camera.chest_height_ratio * height_m,
            chest_forward_m: camera.chest_forward_m,
            pitch_down_rad: (pitch as f32).to_radians(),
            mount_roll_rad: camera.mount_roll_deg.to_radians(),
            sway_lateral_m: camera.sway_lateral_m,
            bob_vertical_m: camera.bob_vertical_m,
            sway_yaw_rad: camera.sway_yaw_deg.to_radians(),
            sway_roll_rad: camera.sway_roll_deg.to_radians(),
            wobble_rad: camera.wobble_deg.to_radians(),
            wobble_phase,
        }
    }

    pub fn hip_height_m(&self) -> f32 {
        HIP_RATIO * self.height_m
    }
    pub fn upper_arm_m(&self) -> f32 {
        UPPER_ARM_RATIO * self.height_m
    }
    pub fn forearm_m(&self) -> f32 {
        FOREARM_RATIO * self.height_m
    }
    pub fn palm_offset_m(&self) -> f32 {
        PALM_OFFSET_RATIO * self.height_m
    }

    /// The torso frame: hip centre and rotation (yaw, sway, lean), room frame.
    fn torso(&self, s: &BodyState) -> (Vec3, Quat) {
        let stride = std::f32::consts::PI * s.gait_progress; // one side-to-side cycle per two steps
        let step = 2.0 * stride;
        let a = s.gait_amplitude;
        let yaw = s.yaw_rad + a * self.sway_yaw_rad * libm::sinf(stride);
        let rot_yaw = Quat::from_rotation_y(yaw);
        let right = rot_yaw * Vec3::X;
        let hip = Vec3::new(s.position_m.x, self.hip_height_m() - s.crouch_m, s.position_m.y)
            + right * (a * self.sway_lateral_m * libm::sinf(stride))
            + Vec3::Y * (a * self.bob_vertical_m * libm::cosf(step));
        let rot = rot_yaw * Quat::from_rotation_x(-s.lean_rad) * Quat::from_rotation_z(a * self.sway_roll_rad * libm::sinf(stride));
        (hip, rot)
    }

    /// A point given in the torso frame (x right, y up from the hips, -z forward).
    pub fn torso_point(&self, s: &BodyState, local: Vec3) -> Vec3 {
        let (hip, rot) = self.torso(s);
        hip + rot * local
    }

    /// The right shoulder joint.
    pub fn right_shoulder(&self, s: &BodyState) -> Vec3 {
        let up = (SHOULDER_RATIO - HIP_RATIO) * self.height_m;
        self.torso_point(s, Vec3::new(HALF_SHOULDER_RATIO * self.height_m, up, 0.0))
    }

    /// Where the right hand hangs at rest (beside the hip, out of the camera's view).
    pub fn hand_rest(&self, s: &BodyState) -> Vec3 {
        self.torso_point(s, Vec3::new(HALF_SHOULDER_RATIO * self.height_m * 1.1, -0.02 * self.height_m, -0.06))
    }

    /// True `world_from_camera` (room frame) for a body state at time `t_s`: ARKit camera axes
    /// (x right, y up, looking along -z), mounted on the chest and pitched down.
    pub fn camera_pose(&self, s: &BodyState, t_s: f64) -> (Quat, Vec3) {
        let (hip, rot) = self.torso(s);
        let up = self.chest_height_m - self.hip_height_m();
        let position = hip + rot * Vec3::new(0.0, up, -self.chest_forward_m);
        let t = t_s as f32;
        let wob = |i: usize, f: f32| libm::sinf(std::f32::consts::TAU * f * t + self.wobble_phase[i]);
        let w = self.wobble_rad;
        let wobble_pitch = w * (0.7 * wob(0, 0.31) + 0.3 * wob(1, 0.83));
        let wobble_yaw = w * (0.7 * wob(2, 0.23) + 0.3 * wob(3, 0.67));
        let wobble_roll = w * 0.6 * (0.7 * wob(4, 0.27) + 0.3 * wob(5, 0.71));
        let step_pitch = s.gait_amplitude * 0.3 * self.sway_roll_rad * libm::cosf(std::f32::consts::TAU * s.gait_progress);
        let orientation = rot
            * Quat::from_rotation_y(wobble_yaw)
            * Quat::from_rotation_x(-(self.pitch_down_rad + wobble_pitch + step_pitch))
            * Quat::from_rotation_z(self.mount_roll_rad + wobble_roll);
        (orientation.normalize(), position)
    }

    /// Two-link arm from the right shoulder to `wrist`: the elbow bends down and outward.
    pub fn elbow_for(&self, shoulder: Vec3, wrist: Vec3, yaw_rad: f32) -> Vec3 {
        let (l1, l2) = (self.upper_arm_m(), self.forearm_m());
        let d_vec = wrist - shoulder;
        let d = d_vec.length();
        if d < 1e-4 {
            return shoulder - Vec3::Y * l1;
        }
        let u = d_vec / d;
        if d >= l1 + l2 {
            return shoulder + u * (l1 * d / (l1 + l2));
        }
        let a = ((l1 * l1 - l2 * l2 + d * d) / (2.0 * d)).clamp(-l1, l1);
        let h = (l1 * l1 - a * a).max(0.0).sqrt();
        let f = direction_of_yaw(yaw_rad);
        let right = Vec3::new(-f.y, 0.0, f.x);
        let pole = (Vec3::NEG_Y + right * 0.5).normalize();
        let perp = pole - u * pole.dot(u);
        let perp = if perp.length_squared() > 1e-8 { perp.normalize() } else { right };
        shoulder + u * a + perp * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_sits_on_the_chest_and_looks_down_ahead() {
        let body = BodyModel::new(1.70, &CameraOptions { pitch_spread_deg: 0.0, wobble_deg: 0.0, ..CameraOptions::default() }, &mut Rng::new(1));
        let s = BodyState::standing(Vec2::new(1.0, 2.0), 0.0);
        let (q, p) = body.camera_pose(&s, 0.0);
        assert!((p.y - 0.72 * 1.70).abs() < 1e-4, "{p}");
        assert!((p.z - (2.0 - CameraOptions::default().chest_forward_m)).abs() < 1e-4);
        let look = q * Vec3::NEG_Z;
        let pitch = libm::asinf(-look.y).to_degrees();
        assert!((pitch - 17.5).abs() < 1e-3, "pitch {pitch}");
        assert!(look.z < -0.9);
        // Image x stays horizontal, image y (up) leans back.
        let x = q * Vec3::X;
        assert!(x.y.abs() < 1e-5 && (x.x - 1.0).abs() < 1e-5);
    }

    #[test]
    fn arm_ik_keeps_segment_lengths() {
        let body = BodyModel::new(1.70, &CameraOptions::default(), &mut Rng::new(2));
        let s = BodyState::standing(Vec2::new(0.0, 0.0), 0.3);
        let sh = body.right_shoulder(&s);
        let wrist = sh + Vec3::new(-0.2, -0.3, -0.3);
        let e = body.elbow_for(sh, wrist, 0.3);
        assert!((e.distance(sh) - body.upper_arm_m()).abs() < 1e-3);
        assert!((e.distance(wrist) - body.forearm_m()).abs() < 1e-3);
        assert!(e.y < (sh.y + wrist.y) / 2.0, "elbow should hang down");
    }
}
