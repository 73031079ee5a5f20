//! What the hand can touch: the target and the other small things in the room (look-alikes
//! included), as axis-aligned boxes.

use glam::Vec3;

use super::super::geometry::Bounds;
use super::super::room::{ObjectKind, Room, Target};

/// The palm centre this close to an object's box is a touch (fingers and palm are about a palm
/// breadth across).
pub const TOUCH_M: f32 = 0.04;

#[derive(Debug, Clone)]
pub struct Touchables {
    pub target: Bounds,
    /// Other small objects: (index, label, box).
    pub others: Vec<(usize, String, Bounds)>,
}

/// What the palm touches.
#[derive(Debug, Clone, PartialEq)]
pub enum Touch {
    Target,
    Other { index: usize, label: String },
}

impl Touchables {
    pub fn new(room: &Room, target: &Target) -> Touchables {
        let t = &room.target_object;
        let half = Vec3::new(t.radius_m, t.height_m * 0.5, t.radius_m);
        let centre = target.position_m + Vec3::Y * half.y;
        let others = room
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| o.kind == ObjectKind::Object && !o.obstacle)
            .map(|(i, o)| (i, o.label.clone(), o.bounds()))
            .collect();
        Touchables { target: Bounds { min_m: centre - half, max_m: centre + half }, others }
    }

    pub fn target_centre(&self) -> Vec3 {
        self.target.center()
    }

    /// The first thing the palm touches, the target first.
    pub fn touched(&self, palm_m: Vec3) -> Option<Touch> {
        if self.target.distance(palm_m) <= TOUCH_M {
            return Some(Touch::Target);
        }
        self.others.iter().find(|(_, _, b)| b.distance(palm_m) <= TOUCH_M).map(|(index, label, _)| Touch::Other { index: *index, label: label.clone() })
    }

    /// Small objects whose box lies within `radius_m` (horizontally) of `p` and at most `dy_m`
    /// above or below it, nearest first: what a hand sweeping a surface there finds.
    pub fn near(&self, p: Vec3, radius_m: f32, dy_m: f32) -> Vec<Touch> {
        let close = |b: &Bounds| {
            let c = b.center();
            glam::Vec2::new(c.x - p.x, c.z - p.z).length() <= radius_m && (b.min_m.y - p.y).abs() <= dy_m
        };
        let mut found: Vec<(f32, Touch)> = Vec::new();
        if close(&self.target) {
            found.push((self.target.distance(p), Touch::Target));
        }
        for (index, label, b) in &self.others {
            if close(b) {
                found.push((b.distance(p), Touch::Other { index: *index, label: label.clone() }));
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0));
        found.into_iter().map(|(_, t)| t).collect()
    }
}
