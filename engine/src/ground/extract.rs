//! Placing a 2D detector box in 3D: the depth pixels inside the box, reduced to the object in
//! front (background and the surface around it are dropped), unprojected to the world frame.
//!
//! A box around a cup on a table also holds the wall behind it and a strip of table top. The
//! object is the dominant depth cluster, weighted toward the box centre; pixels more than a
//! tolerance from it are background. LiDAR sees only the front surface, so the footprint is
//! completed as a square as deep as it is wide (exact for the cylinders most small objects are).

use glam::{Vec2, Vec3};

use crate::input::CameraFrame;

/// Depth histogram bin.
const BIN_M: f32 = 0.05;
/// Depths beyond this are not used for objects (LiDAR is reliable to about 5 m).
pub const MAX_OBJECT_RANGE_M: f32 = 6.0;
const MIN_RANGE_M: f32 = 0.1;
/// At most this many pixels are examined per box (the box is strided to fit).
const MAX_SAMPLES: usize = 1024;
/// Fewer object pixels than this and the box is not placed.
const MIN_OBJECT_PIXELS: usize = 5;
/// Each box side is pulled in by this fraction: box edges are mostly background.
const SHRINK: f32 = 0.05;
/// A box edge this close (normalised) to the image border is cut by it (detector boxes jitter
/// by a percent or two).
const EDGE_NORM: f32 = 0.03;

/// One box placed in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxMeasurement {
    pub centre_m: Vec3,
    pub half_m: Vec3,
    /// Distance from the camera to the object's front surface.
    pub range_m: f32,
    /// Fraction of the examined pixels with a high-confidence depth (`R_depth` of the view score).
    pub depth_reliability: f32,
    pub pixels: usize,
    /// The detector box touches the image border: the object runs out of the picture, so its
    /// measured size (and the centre along the cut) is only a part of it.
    pub truncated: bool,
}

impl BoxMeasurement {
    /// Horizontal extent and height: the measured `S_real`.
    pub fn size_m(&self) -> (f32, f32) {
        (2.0 * self.half_m.x.max(self.half_m.z), 2.0 * self.half_m.y)
    }
}

/// Place `box_norm` (normalised, origin top-left, of the full image) with `frame`'s depth.
/// `None` when the frame has no depth there or too few pixels belong to one object.
pub fn measure_box(frame: &CameraFrame, box_norm: [f32; 4]) -> Option<BoxMeasurement> {
    let size = frame.depth_size?;
    let (w, h) = (size.width_px as usize, size.height_px as usize);
    if w == 0 || h == 0 || frame.depth_m.len() < w * h {
        return None;
    }
    let k = frame.intrinsics.scaled_to(size.width_px, size.height_px);
    let [x0, y0, x1, y1] = box_norm;
    let (sx, sy) = ((x1 - x0) * SHRINK, (y1 - y0) * SHRINK);
    let u0 = (((x0 + sx) * w as f32).floor().max(0.0) as usize).min(w - 1);
    let u1 = (((x1 - sx) * w as f32).ceil().max(0.0) as usize).min(w);
    let v0 = (((y0 + sy) * h as f32).floor().max(0.0) as usize).min(h - 1);
    let v1 = (((y1 - sy) * h as f32).ceil().max(0.0) as usize).min(h);
    if u1 <= u0 || v1 <= v0 {
        return None;
    }
    let area = (u1 - u0) * (v1 - v0);
    let stride = ((area as f32 / MAX_SAMPLES as f32).sqrt().ceil() as usize).max(1);
    let centre = Vec2::new((u0 + u1) as f32 * 0.5, (v0 + v1) as f32 * 0.5);
    let half = Vec2::new((u1 - u0) as f32 * 0.5, (v1 - v0) as f32 * 0.5).max(Vec2::ONE);

    let mut samples: Vec<(f32, f32, f32, f32)> = Vec::new(); // u, v, depth, weight
    let (mut examined, mut confident) = (0usize, 0usize);
    for v in (v0..v1).step_by(stride) {
        for u in (u0..u1).step_by(stride) {
            examined += 1;
            let i = v * w + u;
            let d = frame.depth_m[i];
            let conf = frame.confidence.get(i).copied().unwrap_or(2);
            if !(d > MIN_RANGE_M && d < MAX_OBJECT_RANGE_M) || conf < 1 {
                continue;
            }
            confident += (conf >= 2) as usize;
            let (uc, vc) = (u as f32 + 0.5, v as f32 + 0.5);
            let n = ((Vec2::new(uc, vc) - centre) / half).abs();
            let weight = (1.0 - n.x).max(0.0) * (1.0 - n.y).max(0.0) + 0.05;
            samples.push((uc, vc, d, weight));
        }
    }
    if samples.len() < MIN_OBJECT_PIXELS {
        return None;
    }
    let d_min = samples.iter().map(|s| s.2).fold(f32::INFINITY, f32::min);
    let bins = ((MAX_OBJECT_RANGE_M - d_min) / BIN_M).ceil().max(1.0) as usize + 1;
    let mut hist = vec![0.0f32; bins];
    for s in &samples {
        let b = (((s.2 - d_min) / BIN_M) as usize).min(bins - 1);
        hist[b] += s.3;
    }
    // The mode of the 3-bin smoothed histogram; ties go to the nearer bin (the object in front).
    let smoothed = |b: usize| hist[b] + if b > 0 { hist[b - 1] } else { 0.0 } + hist.get(b + 1).copied().unwrap_or(0.0);
    let mode = (0..bins).fold((0usize, f32::MIN), |best, b| if smoothed(b) > best.1 { (b, smoothed(b)) } else { best }).0;
    let lo = d_min + mode.saturating_sub(1) as f32 * BIN_M;
    let hi = d_min + (mode + 2) as f32 * BIN_M;
    let (sum_wd, sum_w) = samples.iter().filter(|s| s.2 >= lo && s.2 < hi).fold((0.0, 0.0), |(a, b), s| (a + s.2 * s.3, b + s.3));
    if sum_w <= 0.0 {
        return None;
    }
    let d0 = sum_wd / sum_w;
    // The object is as deep as it is wide, roughly: a chair keeps its back, a cup loses the wall.
    let width_m = (u1 - u0) as f32 / k.fx.max(1e-3) * d0;
    let world_from_camera = frame.world_from_camera.to_affine();
    // Seen from above (a chest camera looking down at a table), an upright object's top is
    // nearer the camera than its base by its height times the sine of the pitch: keep that
    // spread too, or only the top of a bottle is measured and it looks like a cap.
    let height_m = (v1 - v0) as f32 / k.fy.max(1e-3) * d0;
    let axis_world = world_from_camera.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
    let tolerance_m = (0.06 + 0.02 * d0).max(0.5 * width_m).max(0.6 * height_m * axis_world.y.abs()).min(1.0);
    let camera_pos = world_from_camera.translation;
    let points: Vec<Vec3> = samples
        .iter()
        .filter(|s| (s.2 - d0).abs() <= tolerance_m)
        .map(|s| world_from_camera.transform_point3(k.unproject(s.0, s.1, s.2)))
        .collect();
    if points.len() < MIN_OBJECT_PIXELS {
        return None;
    }
    // Robust extents: 5th to 95th percentile along the camera's horizontal right axis, the
    // vertical, and the horizontal viewing direction.
    let centroid = points.iter().copied().sum::<Vec3>() / points.len() as f32;
    let view = centroid - Vec3::from(camera_pos);
    let view_h = Vec2::new(view.x, view.z).try_normalize().unwrap_or(Vec2::new(0.0, -1.0));
    let right_h = Vec2::new(-view_h.y, view_h.x);
    let along = |p: &Vec3, axis: Vec2| p.x * axis.x + p.z * axis.y;
    let (r_lo, r_hi) = percentiles(points.iter().map(|p| along(p, right_h)).collect());
    let (f_lo, _) = percentiles(points.iter().map(|p| along(p, view_h)).collect());
    let (y_lo, y_hi) = percentiles(points.iter().map(|p| p.y).collect());
    let side = (r_hi - r_lo).max(0.02);
    let mid_r = 0.5 * (r_lo + r_hi);
    let mid_f = f_lo + 0.5 * side;
    let centre_h = right_h * mid_r + view_h * mid_f;
    let half_y = (0.5 * (y_hi - y_lo)).max(0.01);
    let centre_m = Vec3::new(centre_h.x, 0.5 * (y_lo + y_hi), centre_h.y);
    let half_m = Vec3::new(0.5 * side, half_y, 0.5 * side);
    if !(centre_m.is_finite() && half_m.is_finite()) {
        return None;
    }
    Some(BoxMeasurement {
        centre_m,
        half_m,
        range_m: d0,
        depth_reliability: confident as f32 / examined.max(1) as f32,
        pixels: points.len(),
        truncated: x0 <= EDGE_NORM || y0 <= EDGE_NORM || x1 >= 1.0 - EDGE_NORM || y1 >= 1.0 - EDGE_NORM,
    })
}

/// 5th and 95th percentiles.
fn percentiles(mut v: Vec<f32>) -> (f32, f32) {
    v.sort_by(f32::total_cmp);
    let at = |p: f32| v[((v.len() - 1) as f32 * p).round() as usize];
    (at(0.05), at(0.95))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::input::{DepthSize, Intrinsics, Pose, TrackingState};

    pub const W: u32 = 256;
    pub const H: u32 = 192;

    /// A camera at the origin looking down -z, 256 x 192 depth at ~ 60 degrees horizontal field of view.
    pub fn intrinsics() -> Intrinsics {
        Intrinsics { fx: 1440.0, fy: 1440.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 }
    }

    /// A frame whose depth sees a wall at `wall_m` and upright boxes (centre, half extents, camera frame).
    pub fn frame_with_boxes(wall_m: f32, boxes: &[(Vec3, Vec3)]) -> CameraFrame {
        let k = intrinsics().scaled_to(W, H);
        let mut depth = vec![wall_m; (W * H) as usize];
        for v in 0..H {
            for u in 0..W {
                let ray = k.unproject(u as f32 + 0.5, v as f32 + 0.5, 1.0);
                for (c, h) in boxes {
                    // The ray meets the box's front face (z = c.z + h.z) at this depth.
                    let d = -(c.z + h.z);
                    let p = ray * d;
                    if (p.x - c.x).abs() <= h.x && (p.y - c.y).abs() <= h.y && d < depth[(v * W + u) as usize] {
                        depth[(v * W + u) as usize] = d;
                    }
                }
            }
        }
        CameraFrame {
            timestamp_s: 1.0,
            world_from_camera: Pose::IDENTITY,
            intrinsics: intrinsics(),
            tracking: TrackingState::Normal,
            depth_size: Some(DepthSize { width_px: W, height_px: H }),
            depth_m: depth,
            confidence: vec![2; (W * H) as usize],
        }
    }

    /// The normalised image box of an upright box seen from the identity camera.
    pub fn image_box(c: Vec3, h: Vec3) -> [f32; 4] {
        let k = intrinsics();
        let front = -(c.z + h.z);
        let p0 = k.project(Vec3::new(c.x - h.x, c.y + h.y, -front)).unwrap_or_default();
        let p1 = k.project(Vec3::new(c.x + h.x, c.y - h.y, -front)).unwrap_or_default();
        [p0.x / 1920.0, p0.y / 1440.0, p1.x / 1920.0, p1.y / 1440.0]
    }

    #[test]
    fn a_cup_in_front_of_a_wall_is_measured_without_the_wall() {
        let (c, h) = (Vec3::new(0.2, -0.3, -2.5), Vec3::new(0.04, 0.1, 0.04));
        let frame = frame_with_boxes(4.0, &[(c, h)]);
        // The detector's box is 30 % larger than the object: wall pixels around it.
        let b = image_box(c, h);
        let grow = [(b[2] - b[0]) * 0.3, (b[3] - b[1]) * 0.3];
        let loose = [b[0] - grow[0], b[1] - grow[1], b[2] + grow[0], b[3] + grow[1]];
        let m = measure_box(&frame, loose).expect("placed");
        assert!((m.range_m - 2.46).abs() < 0.05, "range {}", m.range_m);
        let (width, height) = m.size_m();
        assert!((width - 0.08).abs() < 0.04, "width {width}");
        assert!((height - 0.2).abs() < 0.05, "height {height}");
        assert!(m.centre_m.distance(c) < 0.05, "centre {:?}", m.centre_m);
        assert!(m.depth_reliability > 0.9);
    }

    #[test]
    fn boxes_without_depth_or_outside_the_image_are_not_placed() {
        let mut frame = frame_with_boxes(4.0, &[]);
        frame.depth_m.iter_mut().for_each(|d| *d = f32::NAN);
        assert_eq!(measure_box(&frame, [0.4, 0.4, 0.6, 0.6]), None);
        let frame = frame_with_boxes(4.0, &[]);
        assert_eq!(measure_box(&frame, [1.2, 1.2, 1.5, 1.5]), None);
        assert_eq!(measure_box(&frame, [0.6, 0.6, 0.4, 0.4]), None);
        let mut short = frame.clone();
        short.depth_m.truncate(10);
        assert_eq!(measure_box(&short, [0.4, 0.4, 0.6, 0.6]), None);
    }
}
