//! Distractors of the target's shape, added to a room for grounding tests: one beside the target
//! on the same surface (the paper's hard case, two similar objects side by side) and others at
//! the room's other target positions. Each is a steel water bottle, a thermos-sized cylinder a
//! COCO detector calls "bottle" or "cup".

use glam::Vec3;

use super::geometry::Shape;
use super::room::{default_reflectivity, ObjectKind, Part, Room, RoomObject, Target};
use crate::rng::Rng;

pub const DISTRACTOR_LABEL: &str = "steel water bottle";
/// Beside the target: this far between the two centres (touching would make them one box).
const BESIDE_GAP_M: (f64, f64) = (0.18, 0.30);

/// A copy of `room` with `beside` (0 or 1) distractors next to `target` and `others` at other target positions.
pub fn with_similar_distractors(room: &Room, target: &Target, beside: bool, others: usize, seed: u64) -> Room {
    let mut rng = Rng::fork(seed, "distractors");
    let mut out = room.clone();
    let t = &room.target_object;
    let make = |id: String, base: Vec3| {
        let (radius_m, height_m) = (t.radius_m * 0.95, t.height_m * 1.05);
        let material = "brushed stainless steel".to_string();
        RoomObject {
            id,
            kind: ObjectKind::Object,
            label: DISTRACTOR_LABEL.to_string(),
            class: Some("bottle".to_string()),
            material: material.clone(),
            color: "silver".into(),
            surface: "smooth metal with a flip-top cap".into(),
            tactile: "tall cool metal cylinder with a flip-top cap and a carrying loop".into(),
            obstacle: false,
            group: None,
            confusable_classes: vec!["cup".into(), "vase".into()],
            parts: vec![Part {
                name: Some("body".into()),
                shape: Shape::Cylinder { center_m: base + Vec3::Y * (height_m * 0.5), radius_m, half_height_m: height_m * 0.5 },
                reflectivity: default_reflectivity(&material),
                material,
            }],
        }
    };
    if beside {
        let angle = rng.range(0.0, std::f64::consts::TAU) as f32;
        let gap = rng.range(BESIDE_GAP_M.0, BESIDE_GAP_M.1) as f32;
        let base = target.position_m + Vec3::new(angle.cos(), 0.0, angle.sin()) * gap;
        out.objects.push(make("distractor_beside".into(), base));
    }
    let mut spots: Vec<&Target> = room.targets.iter().filter(|o| o.id != target.id && o.position_m.distance(target.position_m) > 0.5).collect();
    for i in 0..others.min(spots.len()) {
        let k = rng.below(spots.len() as u64) as usize;
        let spot = spots.remove(k);
        out.objects.push(make(format!("distractor_{i}"), spot.position_m));
    }
    out
}
