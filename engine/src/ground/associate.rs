//! Matching one frame's detector boxes to the 3D entities: every entity's world box is
//! projected into the detection frame and its screen-space AABB intersected with each box
//! (paper 4.2.1). Pairs are assigned greedily by overlap, one to one, so two cups side by side
//! on one table keep two entities. A box that also measured a depth must agree with the
//! entity's distance, so a cup in front of another one is not mistaken for it, and its measured
//! position must lie on the entity's footprint, so a box that flickers off one of two bottles
//! side by side does not drag the other bottle's entity over to it.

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
/// A box's measured centre may lie this far (horizontally) outside the two footprints' half
/// widths, plus a fraction of the range: LiDAR and pose noise on a small object's placement.
/// Two thermos-sized bottles 18 cm apart stay apart to about 5 m.
const PLACE_GATE_M: f32 = 0.05;
const PLACE_GATE_FRAC: f32 = 0.01;
/// A footprint under this wide...
const SMALL_FOOTPRINT_M: f32 = 0.25;
/// ...is not the same object as one more than this many times wider.
const FOOTPRINT_RATIO: f32 = 2.5;

/// Whether two measured footprint widths can be one object: a cup on a table is not the table,
/// however the boxes overlap on screen. Big things seen in part (a chair's back) stay one.
pub fn footprints_compatible(a_m: f32, b_m: f32) -> bool {
    let (lo, hi) = (a_m.min(b_m), a_m.max(b_m));
    hi <= SMALL_FOOTPRINT_M || lo * FOOTPRINT_RATIO >= hi
}

/// An entity's box as the camera of `frame` sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    /// Normalised image AABB, origin top-left (may extend beyond [0, 1]).
    pub box_norm: [f32; 4],
    /// Distance from the camera to the box centre.
    pub range_m: f32,
    /// Whether every corner is in front of the camera and the AABB lies inside the image.
    pub fully_in_view: bool,
    /// The entity's world box, centre and half extents.
    pub centre_m: Vec3,
    pub half_m: Vec3,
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
    Some(Projected { box_norm, range_m: centre.length(), fully_in_view, centre_m: (min_m + max_m) * 0.5, half_m: (max_m - min_m) * 0.5 })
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
        let apart_m = glam::Vec2::new(m.centre_m.x - proj.centre_m.x, m.centre_m.z - proj.centre_m.z).length();
        let (entity_half_m, box_half_m) = (proj.half_m.x.max(proj.half_m.z), m.half_m.x.max(m.half_m.z));
        if apart_m > entity_half_m + box_half_m + PLACE_GATE_M + PLACE_GATE_FRAC * m.range_m || !footprints_compatible(2.0 * entity_half_m, 2.0 * box_half_m) {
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

/// How much of the smaller of two entity boxes lies inside the other (0..1): near 1 when one
/// object was placed twice, even if one of the two boxes is only its top.
pub fn overlap_3d(a: &Entity, b: &Entity) -> f32 {
    let lo = a.min_m().max(b.min_m());
    let hi = a.max_m().min(b.max_m());
    let d = (hi - lo).max(Vec3::ZERO);
    let volume = |e: &Entity| (e.half_m * 2.0).x * (e.half_m * 2.0).y * (e.half_m * 2.0).z;
    let smaller = volume(a).min(volume(b));
    if smaller > 0.0 {
        (d.x * d.y * d.z / smaller).min(1.0)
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
        let proj = Projected { box_norm: [0.4, 0.4, 0.5, 0.6], range_m: 3.0, fully_in_view: true, centre_m: Vec3::new(0.0, 0.0, -3.0), half_m: Vec3::splat(0.04) };
        assert!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &proj, None).is_some_and(|s| s > 0.8));
        assert_eq!(match_score(&det([0.7, 0.7, 0.8, 0.8]), &proj, None), None);
        // A tiny box inside: matched through containment.
        let tiny = Projected { box_norm: [0.45, 0.45, 0.46, 0.47], range_m: 3.0, fully_in_view: true, centre_m: Vec3::new(0.0, 0.0, -3.0), half_m: Vec3::splat(0.01) };
        assert_eq!(match_score(&det([0.44, 0.44, 0.48, 0.50]), &tiny, None), Some(CONTAINED_SCORE));
        let far = BoxMeasurement { centre_m: Vec3::new(0.0, 0.0, -4.5), half_m: Vec3::splat(0.04), range_m: 4.5, depth_reliability: 1.0, pixels: 50, truncated: false };
        assert_eq!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &proj, Some(&far)), None, "a cup 1.5 m behind is another cup");
        let on_it = BoxMeasurement { centre_m: Vec3::new(0.03, 0.0, -2.98), range_m: 2.95, ..far };
        assert!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &proj, Some(&on_it)).is_some(), "3 cm of placement noise is the same cup");
        let beside = BoxMeasurement { centre_m: Vec3::new(0.18, 0.0, -3.0), range_m: 2.96, ..far };
        assert_eq!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &proj, Some(&beside)), None, "a bottle 18 cm to the side is another bottle");
        let bench = Projected { half_m: Vec3::new(0.22, 0.1, 0.22), ..proj };
        assert_eq!(match_score(&det([0.41, 0.41, 0.5, 0.6]), &bench, Some(&on_it)), None, "a bottle on a bench is not the bench");
        assert!(footprints_compatible(0.3, 0.6) && footprints_compatible(0.05, 0.2) && !footprints_compatible(0.07, 0.44));
    }

    #[test]
    fn iou_of_degenerate_boxes_is_zero() {
        assert_eq!(iou([0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5]), 0.0);
        assert_eq!(iou([0.6, 0.6, 0.4, 0.4], [0.0, 0.0, 1.0, 1.0]), 0.0);
        assert!((iou([0.0, 0.0, 0.5, 0.5], [0.0, 0.0, 0.5, 0.5]) - 1.0).abs() < 1e-6);
    }
}
