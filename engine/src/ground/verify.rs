//! Checking the locked target against what the depth camera sees. The lock needs no detector,
//! but when the spot is clearly in view and the depth camera sees *through* the box (to the wall
//! or table behind it) frame after frame, the object is not there any more: it was moved, or the
//! lock was wrong. Pixels nearer than the box are occluders (a hand, a person) and prove nothing.

use glam::Vec3;

use super::associate::project_box;
use crate::input::CameraFrame;

/// The box must be within this range to be judged (nearer, LiDAR fails; farther, it is a few pixels).
const MIN_RANGE_M: f32 = 0.5;
const MAX_RANGE_M: f32 = 4.0;
/// The box is judged grown by this horizontally: tracking drift (about 1 % of the distance
/// walked) moves the camera's idea of where a box is by as much, and a lock must not be dropped
/// because the object sits 8 cm beside where a drifted pose projects it. A moved object is
/// moved by more than this.
const DRIFT_TOLERANCE_M: f32 = 0.10;
/// The lower part of the box is not sampled: it holds the surface the object stood on.
const IGNORE_BOTTOM_FRAC: f32 = 0.2;
/// Depth this far beyond the box's far side counts as seen through...
const THROUGH_MARGIN_M: f32 = 0.25;
/// ...and within this of its extent as the object.
const HIT_MARGIN_M: f32 = 0.10;
const MIN_SAMPLES: usize = 8;
/// A frame contradicts the lock when this share of samples sees through it...
const THROUGH_FRACTION: f32 = 0.7;
/// ...and supports it when this share hits it (of rays through the box, grown for drift: a
/// 7.5 cm thermos fills about a quarter of its grown box's width).
const HIT_FRACTION: f32 = 0.1;
/// ...or when this share of the rays through the object's own box (not grown) hits it. Close
/// up the grown box is mostly the room beside the object: a 7.5 cm thermos 0.8 m away filled
/// an eighth of it, and a hand reaching for it hid enough of the rest for the lock to be
/// dropped with the object in plain view (the study's closed loop, L2 target 1).
const CORE_HIT_FRACTION: f32 = 0.2;
/// Contradicting frames needed, over at least this long, with no supporting frame between.
pub const CONTRADICTIONS_NEEDED: u32 = 6;
pub const CONTRADICTION_SPAN_S: f64 = 1.0;

/// What one depth frame says about the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Evidence {
    /// Not judged: out of view, too near or far, occluded, too few pixels.
    None,
    Present,
    Absent,
}

/// Judge the world box `[min_m, max_m]` against one depth frame.
pub fn judge(frame: &CameraFrame, min_m: Vec3, max_m: Vec3) -> Evidence {
    let Some(size) = frame.depth_size else { return Evidence::None };
    let (w, h) = (size.width_px as usize, size.height_px as usize);
    if w == 0 || h == 0 || frame.depth_m.len() < w * h {
        return Evidence::None;
    }
    let camera_from_world = frame.world_from_camera.to_affine().inverse();
    let grow = Vec3::new(DRIFT_TOLERANCE_M, 0.0, DRIFT_TOLERANCE_M);
    let (min_m, max_m) = (min_m - grow, max_m + grow);
    let lifted_min = Vec3::new(min_m.x, min_m.y + IGNORE_BOTTOM_FRAC * (max_m.y - min_m.y), min_m.z);
    let Some(p) = project_box(&camera_from_world, frame, lifted_min, max_m) else { return Evidence::None };
    if !p.fully_in_view || p.range_m < MIN_RANGE_M || p.range_m > MAX_RANGE_M {
        return Evidence::None;
    }
    let u0 = (p.box_norm[0] * w as f32).ceil() as usize;
    let u1 = ((p.box_norm[2] * w as f32).floor() as usize).min(w);
    let v0 = (p.box_norm[1] * h as f32).ceil() as usize;
    let v1 = ((p.box_norm[3] * h as f32).floor() as usize).min(h);
    let k = frame.intrinsics.scaled_to(w as u32, h as u32);
    let world_from_camera = frame.world_from_camera.to_affine();
    let origin_m = world_from_camera.translation.into();
    let (core_min_m, core_max_m) = (lifted_min + grow, max_m - grow);
    let (mut through, mut hit, mut valid) = (0usize, 0usize, 0usize);
    // The same counts for the rays through the object's own box.
    let (mut core_hit, mut core_valid) = (0usize, 0usize);
    for v in v0..v1 {
        for u in u0..u1 {
            let i = v * w + u;
            let d = frame.depth_m[i];
            if !(d > 0.0 && d.is_finite()) || frame.confidence.get(i).is_some_and(|&c| c < 1) {
                continue;
            }
            // The pixel's ray in the world, scaled so that its parameter is depth. Only rays
            // that cross the box say anything about it: the projected box's rectangle also
            // holds pixels beside the box, which at close range are most of it and see the
            // room behind; counted as seeing through, they dropped a lock on an object that was
            // there.
            let ray = world_from_camera.transform_vector3(k.unproject(u as f32 + 0.5, v as f32 + 0.5, 1.0));
            let Some((enter, exit)) = ray_box_depths(origin_m, ray, lifted_min, max_m) else { continue };
            let core = ray_box_depths(origin_m, ray, core_min_m, core_max_m).is_some();
            if d > exit + THROUGH_MARGIN_M {
                valid += 1;
                through += 1;
            } else if d < enter - HIT_MARGIN_M {
                valid += 1; // an occluder (a hand, a person): proves nothing, weakens both
            } else if d <= exit + HIT_MARGIN_M && (origin_m + ray * d).y >= lifted_min.y {
                valid += 1;
                hit += 1;
                core_hit += usize::from(core);
            } else {
                // Just beyond the box, or below its lifted bottom: the surface the object stood
                // on (a table top under it), neither the object nor proof of its absence;
                // counted as the object it kept a lock on a table the object had been taken from.
                continue;
            }
            core_valid += usize::from(core);
        }
    }
    if valid < MIN_SAMPLES {
        return Evidence::None;
    }
    let core_share = if core_valid >= MIN_SAMPLES { core_hit as f32 / core_valid as f32 } else { 0.0 };
    let (through, hit) = (through as f32 / valid as f32, hit as f32 / valid as f32);
    if hit >= HIT_FRACTION || core_share >= CORE_HIT_FRACTION {
        Evidence::Present
    } else if through >= THROUGH_FRACTION {
        Evidence::Absent
    } else {
        Evidence::None
    }
}

/// Where a ray `origin + t * dir` enters and leaves the axis-aligned box, `None` when it misses
/// it or the box is behind.
fn ray_box_depths(origin: Vec3, dir: Vec3, min_m: Vec3, max_m: Vec3) -> Option<(f32, f32)> {
    let (mut enter, mut exit) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        if dir[k].abs() < 1e-9 {
            if origin[k] < min_m[k] || origin[k] > max_m[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((min_m[k] - origin[k]) / dir[k], (max_m[k] - origin[k]) / dir[k]);
        enter = enter.max(a.min(b));
        exit = exit.min(a.max(b));
    }
    (exit >= enter && exit > 0.0).then_some((enter, exit))
}

/// Accumulates evidence against the lock.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LockCheck {
    first_absent_s: Option<f64>,
    absent_frames: u32,
}

impl LockCheck {
    /// Feed one frame's evidence; true when the target is judged gone.
    pub fn add(&mut self, t_s: f64, evidence: Evidence) -> bool {
        match evidence {
            Evidence::Present => *self = LockCheck::default(),
            Evidence::Absent => {
                self.first_absent_s.get_or_insert(t_s);
                self.absent_frames += 1;
            }
            Evidence::None => {}
        }
        self.absent_frames >= CONTRADICTIONS_NEEDED && self.first_absent_s.is_some_and(|t0| t_s - t0 >= CONTRADICTION_SPAN_S)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground::extract::tests::frame_with_boxes;

    #[test]
    fn present_absent_and_occluded_boxes() {
        let (c, h) = (Vec3::new(0.1, -0.2, -2.0), Vec3::new(0.05, 0.1, 0.05));
        let (lo, hi) = (c - h, c + h);
        assert_eq!(judge(&frame_with_boxes(4.0, &[(c, h)]), lo, hi), Evidence::Present);
        assert_eq!(judge(&frame_with_boxes(4.0, &[]), lo, hi), Evidence::Absent);
        // A hand in front of it hides it: no evidence either way.
        let hand = (Vec3::new(0.1, -0.2, -1.0), Vec3::new(0.2, 0.2, 0.02));
        assert_eq!(judge(&frame_with_boxes(4.0, &[hand]), lo, hi), Evidence::None);
        // Behind the camera or too far: not judged.
        assert_eq!(judge(&frame_with_boxes(4.0, &[]), lo + Vec3::Z * 5.0, hi + Vec3::Z * 5.0), Evidence::None);
        assert_eq!(judge(&frame_with_boxes(9.0, &[]), lo - Vec3::Z * 5.0, hi - Vec3::Z * 5.0), Evidence::None);
    }

    #[test]
    fn a_thin_object_close_up_is_there_though_a_hand_hides_most_of_it() {
        // A thermos 0.8 m ahead, its box grown for drift nearly four times its width, with a
        // hand in front hiding its left side and the rest of its grown box the wall behind:
        // 8 % of the rays through the grown box hit it and 75 % see through, but 47 % of those
        // through its own box hit it.
        let thermos = (Vec3::new(0.0, -0.25, -0.8), Vec3::new(0.037, 0.1, 0.037));
        let (lo, hi) = (thermos.0 - thermos.1, thermos.0 + thermos.1);
        let hand = (Vec3::new(-0.015, -0.25, -0.55), Vec3::new(0.028, 0.1, 0.01));
        assert_eq!(judge(&frame_with_boxes(3.0, &[thermos, hand]), lo, hi), Evidence::Present);
        // Taken away, with the hand still there: seen through.
        assert_eq!(judge(&frame_with_boxes(3.0, &[hand]), lo, hi), Evidence::Absent);
    }

    #[test]
    fn gone_only_after_repeated_contradiction_over_a_second() {
        let mut check = LockCheck::default();
        for i in 0..5 {
            assert!(!check.add(i as f64 * 0.1, Evidence::Absent));
        }
        assert!(!check.add(0.5, Evidence::Present), "a supporting frame resets it");
        let mut gone_at = None;
        for i in 0..30 {
            let t = 1.0 + i as f64 * 0.1;
            if check.add(t, Evidence::Absent) {
                gone_at = Some(t);
                break;
            }
        }
        assert_eq!(gone_at, Some(2.0));
    }
}
