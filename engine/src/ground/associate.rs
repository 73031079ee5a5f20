//! Matching one frame's detector boxes to the 3D entities: every entity's world box is
//! projected into the detection frame and its screen-space AABB intersected with each box
//! (paper 4.2.1). Pairs are assigned greedily by overlap, one to one, so two cups side by side
//! on one table keep two entities. A box that also measured a depth must agree with the
//! entity's distance, so a cup in front of another one is not mistaken for it.

use glam::{Affine3A, Vec3};

use super::entity::Entity;
use super::extract::BoxMeasurement;
use crate::input::{CameraFrame, Detection};

/// Below this overlap (intersection over union) a box does not match an entity...
pub const MIN_IOU: f32 = 0.10;
/// ...unless the centre of each lies inside the other (small boxes jitter more than they overlap).
const CONTAINED_SCORE: f32 = MIN_IOU;
/// A box's measured range may differ from the entity's by this much plus a fraction of the range.
const RANGE_GATE_M: f32 = 0.30;
const RANGE_GATE_FRAC: f32 = 0.15;

/// An entity's box as the camera of `frame` sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    /// Normalised image AABB, origin top-left (may extend beyond [0, 1]).
    pub box_norm: [f32; 4],
    /// Distance from the camera to the box centre.
    pub range_m: f32,
    /// Whether every corner is in front of the camera and the AABB lies inside the image.
    pub fully_in_view: bool,
}

/// The 8 corners of an axis-aligned box.
pub fn box_corners(min_m: Vec3, max_m: Vec3) -> [Vec3; 8] {
    std::array::from_fn(|i| {
        Vec3::new(
            if i & 1 == 0 { min_m.x } else { max_m.x },
            if i & 2 == 0 { min_m.y } else { max_m.y },
            if i & 4 == 0 { min_m.z } else { max_m.z },
        )
    })
}

/// Project a world box into `frame` (its full-image intrinsics). `None` when it is behind the camera.
pub fn project_box(camera_from_world: &Affine3A, frame: &CameraFrame, min_m: Vec3, max_m: Vec3) -> Option<Projected> {
    let k = &frame.intrinsics;
    let (w, h) = (k.width_px.max(1) as f32, k.height_px.max(1) as f32);
    let mut lo = glam::Vec2::splat(f32::INFINITY);
    let mut hi = glam::Vec2::splat(f32::NEG_INFINITY);
    let mut in_front = 0;
    for corner in box_corners(min_m, max_m) {
        let Some(px) = k.project(camera_from_world.transform_point3(corner)) else { continue };
        in_front += 1;
        lo = lo.min(px);
        hi = hi.max(px);
    }
    if in_front == 0 || !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let box_norm = [lo.x / w, lo.y / h, hi.x / w, hi.y / h];
    let centre = camera_from_world.transform_point3((min_m + max_m) * 0.5);
    let fully_in_view = in_front == 8 && box_norm[0] >= 0.0 && box_norm[1] >= 0.0 && box_norm[2] <= 1.0 && box_norm[3] <= 1.0;
    Some(Projected { box_norm, range_m: centre.length(), fully_in_view })
}

/// Overlap of two normalised boxes.
pub fn iou(a: [f32; 4], b: [f32; 4]) -> f32 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let union = (a[2] - a[0]).max(0.0) * (a[3] - a[1]).max(0.0) + (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

fn centre_in(a: [f32; 4], b: [f32; 4]) -> bool {
    let (cx, cy) = (0.5 * (a[0] + a[2]), 0.5 * (a[1] + a[3]));
    cx >= b[0] && cx <= b[2] && cy >= b[1] && cy <= b[3]
}

/// How well a detection matches a projected entity; `None` below the threshold.
pub fn match_score(det: &Detection, proj: &Projected, measured: Option<&BoxMeasurement>) -> Option<f32> {
    if let Some(m) = measured {
        // The measurement is the front surface; the entity's range is to its centre.
        if (m.range_m - proj.range_m).abs() > RANGE_GATE_M + RANGE_GATE_FRAC * proj.range_m {
            return None;
        }
    }
    let overlap = iou(det.box_norm, proj.box_norm);
    if overlap >= MIN_IOU {
        Some(overlap)
    } else if centre_in(det.box_norm, proj.box_norm) && centre_in(proj.box_norm, det.box_norm) {
        Some(CONTAINED_SCORE)
    } else {
        None
    }
}

/// Greedy one-to-one assignment: `(detection index, entity index)` pairs, best overlap first.
/// `scores[d]` lists `(entity index, score)` for detection `d`.
pub fn assign(scores: &[Vec<(usize, f32)>], entities: usize) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f32, usize, usize)> =
        scores.iter().enumerate().flat_map(|(d, row)| row.iter().map(move |(e, s)| (*s, d, *e))).collect();
    // Ties broken by indices, so the result never depends on sort stability.
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut det_used = vec![false; scores.len()];
    let mut ent_used = vec![false; entities];
    let mut out = Vec::new();
    for (_, d, e) in pairs {
        if !det_used[d] && e < entities && !ent_used[e] {
            det_used[d] = true;
            ent_used[e] = true;
            out.push((d, e));
        }
    }
    out
}

/// Entities whose box overlaps another's this much (3D IoU) with a compatible size are one object seen twice.
pub fn overlap_3d(a: &Entity, b: &Entity) -> f32 {
    let lo = a.min_m().max(b.min_m());
    let hi = a.max_m().min(b.max_m());
    let d = (hi - lo).max(Vec3::ZERO);
    let inter = d.x * d.y * d.z;
    let va = (a.half_m * 2.0).x * (a.half_m * 2.0).y * (a.half_m * 2.0).z;
    let vb = (b.half_m * 2.0).x * (b.half_m * 2.0).y * (b.half_m * 2.0).z;
    let union = va + vb - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(b: [f32; 4]) -> Detection {
        Detection { label: "cup".into(), score: 0.8, box_norm: b }
    }

    #[test]
    fn greedy_assignment_is_one_to_one_and_best_first() {
        // Two detections both overlap entity 0; the better one takes it, the other gets entity 1.
        let scores = vec![vec![(0, 0.6), (1, 0.5)], vec![(0, 0.7)]];
        let mut got = assign(&scores, 2);
        got.sort();
        assert_eq!(got, vec![(0, 1), (1, 0)]);
        assert_eq!(assign(&[vec![(5, 0.9)]], 2), vec![]);
    }

    #[test]
    fn scores_need_overlap_and_a_consistent_range() {
        let proj = Projected { box_norm: [0.4, 0.4, 0.5, 0.6], range_m: 3.0, fully_in_view: true };
        assert!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &proj, None).is_some_and(|s| s > 0.8));
        assert_eq!(match_score(&det([0.7, 0.7, 0.8, 0.8]), &proj, None), None);
        // A tiny box inside: matched through containment.
        let tiny = Projected { box_norm: [0.45, 0.45, 0.46, 0.47], range_m: 3.0, fully_in_view: true };
        assert_eq!(match_score(&det([0.44, 0.44, 0.48, 0.50]), &tiny, None), Some(CONTAINED_SCORE));
        let far = BoxMeasurement { centre_m: Vec3::ZERO, half_m: Vec3::splat(0.05), range_m: 4.5, depth_reliability: 1.0, pixels: 50 };
        assert_eq!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &proj, Some(&far)), None, "a cup 1.5 m behind is another cup");
    }

    #[test]
    fn iou_of_degenerate_boxes_is_zero() {
        assert_eq!(iou([0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5]), 0.0);
        assert_eq!(iou([0.6, 0.6, 0.4, 0.4], [0.0, 0.0, 1.0, 1.0]), 0.0);
        assert!((iou([0.0, 0.0, 0.5, 0.5], [0.0, 0.0, 0.5, 0.5]) - 1.0).abs() < 1e-6);
    }
}
