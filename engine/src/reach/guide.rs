//! Hand guidance: `o = ClosestPoint(hand, aim box) - hand` (parry3d; the aim box is the target
//! box less its bottom 5 cm, `offset_to_aim`, so the hand comes in above what the object stands
//! on), in the body frame (right, up, forward), said in the user's own units: palms below one
//! forearm, forearms above (forearm = 0.146 x stature, palm breadth = 0.05 x stature), left /
//! right rather than clock hours. Left and right have hysteresis, so sensor noise around the
//! target never flips them.

use glam::{Vec2, Vec3};
use parry3d::math::Pose;
use parry3d::query::PointQuery;
use parry3d::shape::Cuboid;

use crate::input::TargetBox;
use crate::phrase::Side;

/// Forearm length (elbow to wrist) as a fraction of stature (Drillis and Contini).
pub const FOREARM_RATIO: f32 = 0.146;
/// Palm breadth across the knuckles as a fraction of stature.
pub const PALM_RATIO: f32 = 0.05;
/// Within this along an axis the hand is aligned on it (half a palm at 1.70 m).
pub const ALIGNED_M: f32 = 0.04;
/// Once a side was said, the other side is said only beyond this: noise of a few centimetres
/// around the target must not make it alternate.
pub const SIDE_SWITCH_M: f32 = 0.07;

/// A distance in body units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Amount {
    Palms(u32),
    Forearms(u32),
}

pub fn amount(distance_m: f32, user_height_m: f32) -> Amount {
    let (palm, forearm) = (PALM_RATIO * user_height_m, FOREARM_RATIO * user_height_m);
    let d = distance_m.abs();
    if d < forearm {
        Amount::Palms(((d / palm).round() as u32).max(1))
    } else {
        Amount::Forearms(((d / forearm).round() as u32).max(1))
    }
}

/// Which way along the vertical.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vertical {
    Up,
    Down,
}

/// Which way along the body's forward axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Along {
    Ahead,
    /// Back toward the body: a hand that went past the object (sent two forearms ahead, it
    /// overshoots by up to half a forearm).
    Back,
}

/// One hand cue: what to move, most important first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HandCue {
    pub lateral: Option<(Side, Amount)>,
    pub vertical: Option<(Vertical, Amount)>,
    pub forward: Option<(Along, Amount)>,
}

impl HandCue {
    pub fn is_empty(&self) -> bool {
        self.lateral.is_none() && self.vertical.is_none() && self.forward.is_none()
    }
}

/// The hand is guided in above what the object stands on: toward the target box less this much
/// of its bottom (at most a third of its height). Toward the box itself, a hand level with its
/// bottom or up to `ALIGNED_M` below was told only "ahead", which on a shelf is under the board
/// the object stands on: the study's participants reached in under the corner shelf's middle
/// board, the hand 10 cm below the thermos as the engine saw it 3 cm below (docs/study.md).
pub const APPROACH_ABOVE_BOTTOM_M: f32 = 0.05;

/// The offset from `hand_m` to the nearest point of the target box, world frame.
pub fn offset_to_box(hand_m: Vec3, target: &TargetBox) -> Vec3 {
    offset_to_cuboid(hand_m, Vec3::from_array(target.min_m), Vec3::from_array(target.max_m))
}

/// The offset from `hand_m` to where the hand is guided: the nearest point of the target box
/// above the bottom `APPROACH_ABOVE_BOTTOM_M`, world frame.
pub fn offset_to_aim(hand_m: Vec3, target: &TargetBox) -> Vec3 {
    let (lo, hi) = (Vec3::from_array(target.min_m), Vec3::from_array(target.max_m));
    let raise_m = APPROACH_ABOVE_BOTTOM_M.min((hi.y - lo.y) / 3.0).max(0.0);
    offset_to_cuboid(hand_m, lo + Vec3::Y * raise_m, hi)
}

fn offset_to_cuboid(hand_m: Vec3, lo: Vec3, hi: Vec3) -> Vec3 {
    let half = ((hi - lo) * 0.5).max(Vec3::splat(1e-4));
    let centre = (lo + hi) * 0.5;
    let cuboid = Cuboid::new(half);
    let pose = Pose::from_translation(centre);
    let proj = cuboid.project_point(&pose, hand_m, true);
    proj.point - hand_m
}

/// The offset in the body frame: (right, up, forward) metres, for a body facing `facing` (x, z).
pub fn body_frame(offset_world: Vec3, facing: Vec2) -> Vec3 {
    let f = facing.normalize_or(Vec2::new(0.0, -1.0));
    let right = Vec2::new(-f.y, f.x);
    let h = Vec2::new(offset_world.x, offset_world.z);
    Vec3::new(h.dot(right), offset_world.y, h.dot(f))
}

/// Turns offsets into cues, remembering the last side said.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CueMaker {
    side: Option<Side>,
}

impl CueMaker {
    pub fn reset(&mut self) {
        self.side = None;
    }

    /// The cue for a body-frame offset (right, up, forward).
    pub fn cue(&mut self, o: Vec3, user_height_m: f32) -> HandCue {
        let lateral = self.lateral(o.x).map(|side| (side, amount(o.x, user_height_m)));
        let vertical = (o.y.abs() > ALIGNED_M).then(|| (if o.y > 0.0 { Vertical::Up } else { Vertical::Down }, amount(o.y, user_height_m)));
        let forward = (o.z.abs() > ALIGNED_M).then(|| (if o.z > 0.0 { Along::Ahead } else { Along::Back }, amount(o.z, user_height_m)));
        HandCue { lateral, vertical, forward }
    }

    fn lateral(&mut self, right_m: f32) -> Option<Side> {
        let wanted = if right_m > 0.0 { Side::Right } else { Side::Left };
        match self.side {
            // Keep saying the same side while the offset is on that side or just across it.
            Some(s) if s != wanted && right_m.abs() < SIDE_SWITCH_M => None,
            _ if right_m.abs() <= ALIGNED_M => None,
            _ => {
                self.side = Some(wanted);
                Some(wanted)
            }
        }
    }
}

/// Distance from a point to the box (0 inside).
pub fn distance_to_box(p: Vec3, target: &TargetBox) -> f32 {
    offset_to_box(p, target).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cup() -> TargetBox {
        TargetBox { label: "cup".into(), min_m: [-0.04, 0.74, -1.04], max_m: [0.04, 0.94, -0.96] }
    }

    #[test]
    fn units_are_palms_below_a_forearm_and_forearms_above() {
        // 1.70 m: palm 8.5 cm, forearm 24.8 cm.
        assert_eq!(amount(0.02, 1.7), Amount::Palms(1));
        assert_eq!(amount(0.17, 1.7), Amount::Palms(2));
        assert_eq!(amount(-0.20, 1.7), Amount::Palms(2));
        assert_eq!(amount(0.26, 1.7), Amount::Forearms(1));
        assert_eq!(amount(0.55, 1.7), Amount::Forearms(2));
        // A shorter person's palm is smaller: the same distance is more palms.
        assert_eq!(amount(0.17, 1.2), Amount::Palms(3));
    }

    #[test]
    fn the_offset_is_to_the_nearest_point_of_the_box_in_the_body_frame() {
        let o = offset_to_box(Vec3::new(0.3, 0.8, -1.0), &cup());
        assert!((o - Vec3::new(-0.26, 0.0, 0.0)).length() < 1e-5, "{o:?}");
        assert_eq!(offset_to_box(Vec3::new(0.0, 0.8, -1.0), &cup()), Vec3::ZERO);
        // Facing -z: right is +x; facing +x: right is +z.
        let o = Vec3::new(0.2, 0.1, -0.3);
        assert!((body_frame(o, Vec2::new(0.0, -1.0)) - Vec3::new(0.2, 0.1, 0.3)).length() < 1e-6);
        assert!((body_frame(o, Vec2::new(1.0, 0.0)) - Vec3::new(-0.3, 0.1, 0.2)).length() < 1e-6);
    }

    #[test]
    fn a_hand_level_with_the_bottom_of_the_object_is_guided_up_before_in() {
        let mut m = CueMaker::default();
        // 3 cm below the cup's bottom and 30 cm short of it: on a shelf, that is the board's
        // edge or under it. Come up a palm first.
        let o = body_frame(offset_to_aim(Vec3::new(0.0, 0.71, -0.66), &cup()), Vec2::new(0.0, -1.0));
        let c = m.cue(o, 1.7);
        assert_eq!(c.vertical, Some((Vertical::Up, Amount::Palms(1))), "{o:?}");
        assert_eq!(c.forward, Some((Along::Ahead, Amount::Forearms(1))));
        // Toward the box itself it was only "ahead".
        let o = body_frame(offset_to_box(Vec3::new(0.0, 0.71, -0.66), &cup()), Vec2::new(0.0, -1.0));
        assert_eq!(m.cue(o, 1.7).vertical, None);
        // At the cup's middle, or above it, nothing changes; nor does a flat box (a phone) more
        // than a third of its height.
        for p in [Vec3::new(0.0, 0.84, -0.66), Vec3::new(0.0, 1.2, -1.0)] {
            assert!((offset_to_aim(p, &cup()) - offset_to_box(p, &cup())).length() < 1e-5, "{p}");
        }
        let phone = TargetBox { label: "phone".into(), min_m: [-0.04, 0.74, -1.04], max_m: [0.04, 0.75, -0.96] };
        assert!((offset_to_aim(Vec3::new(0.0, 0.70, -1.0), &phone).y - (0.74 + 0.01 / 3.0 - 0.70)).abs() < 1e-5);
    }

    #[test]
    fn left_and_right_never_flip_on_noise_around_the_target() {
        let mut m = CueMaker::default();
        assert_eq!(m.cue(Vec3::new(-0.2, 0.0, 0.0), 1.7).lateral, Some((Side::Left, Amount::Palms(2))));
        // Noise of +-6 cm around the edge: never "right".
        for x in [0.05, -0.01, 0.06, 0.02, -0.05, 0.03] {
            let c = m.cue(Vec3::new(x, 0.0, 0.0), 1.7);
            assert_ne!(c.lateral.map(|l| l.0), Some(Side::Right), "{x}");
        }
        // Clearly to the right now: it switches.
        assert_eq!(m.cue(Vec3::new(0.12, 0.0, 0.0), 1.7).lateral.map(|l| l.0), Some(Side::Right));
        let c = m.cue(Vec3::new(0.0, -0.1, 0.3), 1.7);
        assert_eq!(c.vertical, Some((Vertical::Down, Amount::Palms(1))));
        assert_eq!(c.forward, Some((Along::Ahead, Amount::Forearms(1))));
        assert!(m.cue(Vec3::ZERO, 1.7).is_empty());
        // Past the object: back toward the body (before, a hand 30 cm past it was only ever
        // told left or right, and swept there).
        assert_eq!(m.cue(Vec3::new(0.0, 0.0, -0.3), 1.7).forward, Some((Along::Back, Amount::Forearms(1))));
        assert_eq!(m.cue(Vec3::new(0.0, 0.0, -0.03), 1.7).forward, None);
    }
}
