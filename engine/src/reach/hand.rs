//! The hand in 3D: the host's 21 2D joints (Apple Vision or MediaPipe order and names,
//! normalised, origin bottom-left as Vision gives them or top-left as MediaPipe does) lifted
//! with the depth map (median of the valid depths in a 3x3 window), the intrinsics scaled to the
//! depth map and `world_from_camera`, then checked for plausibility and smoothed.

use glam::{Vec2, Vec3};

use crate::input::{CameraFrame, HandJoint, HandPose, ImageOrigin, HAND_JOINT_COUNT};

pub const WRIST: usize = 0;
pub const INDEX_TIP: usize = 8;
/// Index, middle, ring and little finger knuckles: with the wrist they outline the palm.
pub const KNUCKLES: [usize; 4] = [5, 9, 13, 17];
/// Joints below this confidence are not used.
pub const MIN_JOINT_CONFIDENCE: f32 = 0.3;
/// A chest camera cannot see a hand farther than an arm's length plus a lean.
pub const MAX_HAND_RANGE_M: f32 = 1.3;
/// Nearer than this, LiDAR depth is unreliable.
pub const MIN_HAND_RANGE_M: f32 = 0.08;

/// Canonical joint order (MediaPipe's), with the names hosts use: MediaPipe (`INDEX_FINGER_TIP`),
/// Apple Vision's Swift names (`indexTip`) and raw keys (`VNHLKITIP`). Compared lower case
/// without separators.
const NAMES: [&[&str]; HAND_JOINT_COUNT] = [
    &["wrist", "vnhlkwri"],
    &["thumbcmc", "vnhlktcmc"],
    &["thumbmcp", "thumbmp", "vnhlktmp"],
    &["thumbip", "vnhlktip"],
    &["thumbtip", "vnhlkttip"],
    &["indexfingermcp", "indexmcp", "vnhlkimcp"],
    &["indexfingerpip", "indexpip", "vnhlkipip"],
    &["indexfingerdip", "indexdip", "vnhlkidip"],
    &["indexfingertip", "indextip", "vnhlkitip"],
    &["middlefingermcp", "middlemcp", "vnhlkmmcp"],
    &["middlefingerpip", "middlepip", "vnhlkmpip"],
    &["middlefingerdip", "middledip", "vnhlkmdip"],
    &["middlefingertip", "middletip", "vnhlkmtip"],
    &["ringfingermcp", "ringmcp", "vnhlkrmcp"],
    &["ringfingerpip", "ringpip", "vnhlkrpip"],
    &["ringfingerdip", "ringdip", "vnhlkrdip"],
    &["ringfingertip", "ringtip", "vnhlkrtip"],
    &["pinkymcp", "littlemcp", "vnhlkpmcp"],
    &["pinkypip", "littlepip", "vnhlkppip"],
    &["pinkydip", "littledip", "vnhlkpdip"],
    &["pinkytip", "littletip", "vnhlkptip"],
];

/// The canonical index of a joint name, if it is one.
pub fn joint_index(name: &str) -> Option<usize> {
    let key: String = name.chars().filter(|c| c.is_ascii_alphanumeric()).map(|c| c.to_ascii_lowercase()).collect();
    NAMES.iter().position(|aliases| aliases.contains(&key.as_str()))
}

/// The joints in canonical order: as given when unnamed, reordered by their names when every
/// joint is named. `None` when names are partial, unknown or repeated.
pub fn canonical_joints(pose: &HandPose) -> Option<Vec<HandJoint>> {
    if pose.joints.len() != HAND_JOINT_COUNT {
        return None;
    }
    let named = pose.joints.iter().filter(|j| j.name.is_some()).count();
    if named == 0 {
        return Some(pose.joints.clone());
    }
    if named != HAND_JOINT_COUNT {
        return None;
    }
    let mut out: Vec<Option<HandJoint>> = vec![None; HAND_JOINT_COUNT];
    for j in &pose.joints {
        let i = joint_index(j.name.as_deref().unwrap_or_default())?;
        if out[i].replace(j.clone()).is_some() {
            return None;
        }
    }
    out.into_iter().collect()
}

/// A joint's position in the image, normalised with the origin top-left.
pub fn top_left(j: &HandJoint, origin: ImageOrigin) -> Vec2 {
    match origin {
        ImageOrigin::BottomLeft => Vec2::new(j.x, 1.0 - j.y),
        ImageOrigin::TopLeft => Vec2::new(j.x, j.y),
    }
}

/// The valid depths (confidence at least medium) in the square window of `radius` (at most 2)
/// pixels around a normalised (top-left) image point, sorted, on the stack (this runs per
/// entity per depth frame); `None` off the image or without depth.
fn window_depths(frame: &CameraFrame, p: Vec2, radius: i64) -> Option<([f32; 25], usize)> {
    let radius = radius.clamp(0, 2);
    let size = frame.depth_size?;
    let (w, h) = (size.width_px as i64, size.height_px as i64);
    if !(p.is_finite() && (0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y)) {
        return None;
    }
    let u = ((p.x * w as f32) as i64).min(w - 1);
    let v = ((p.y * h as f32) as i64).min(h - 1);
    let mut vals = [0.0f32; 25];
    let mut n = 0;
    for dv in -radius..=radius {
        for du in -radius..=radius {
            let (x, y) = (u + du, v + dv);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            let i = (y * w + x) as usize;
            let d = frame.depth_m.get(i).copied().unwrap_or(f32::NAN);
            let conf_ok = frame.confidence.get(i).is_none_or(|&c| c >= 1);
            if d > 0.0 && d.is_finite() && conf_ok && n < vals.len() {
                vals[n] = d;
                n += 1;
            }
        }
    }
    vals[..n].sort_by(f32::total_cmp);
    Some((vals, n))
}

/// The median of the valid depths in the 3x3 window around a normalised (top-left) image point.
pub fn median_depth_3x3(frame: &CameraFrame, p: Vec2) -> Option<f32> {
    let (vals, n) = window_depths(frame, p, 1)?;
    (n > 0).then(|| vals[n / 2])
}

/// The near quartile of the valid depths in the 5x5 window around a normalised (top-left) image
/// point: a fingertip is the nearest thing around itself. A joint placed a few pixels off a
/// finger (detector noise, a coarse depth map) would otherwise be lifted onto the table or the
/// object behind the hand. A lone flying pixel does not pull it nearer: a quarter of the window
/// must agree.
pub fn near_depth_5x5(frame: &CameraFrame, p: Vec2) -> Option<f32> {
    let (vals, n) = window_depths(frame, p, 2)?;
    (n >= 3).then(|| vals[n / 4])
}

/// A normalised (top-left) image point lifted to the world with the frame's depth (the 3x3
/// median there).
pub fn lift(frame: &CameraFrame, p: Vec2) -> Option<Vec3> {
    lift_with(frame, p, median_depth_3x3(frame, p)?)
}

/// A fingertip lifted with the near quartile around it ([`near_depth_5x5`]): a finger is a few
/// depth pixels wide, so a joint placed a pixel off it would be lifted onto what is behind.
pub fn lift_fingertip(frame: &CameraFrame, p: Vec2) -> Option<Vec3> {
    lift_with(frame, p, near_depth_5x5(frame, p)?)
}

fn lift_with(frame: &CameraFrame, p: Vec2, d: f32) -> Option<Vec3> {
    let size = frame.depth_size?;
    let k = frame.intrinsics.scaled_to(size.width_px, size.height_px);
    let (u, v) = (p.x * size.width_px as f32, p.y * size.height_px as f32);
    let p_camera = k.unproject(u, v, d);
    Some(frame.world_from_camera.to_affine().transform_point3(p_camera))
}

/// A fingertip lifted more than this beyond the palm's range was not on the hand.
const FINGERTIP_BEHIND_PALM_M: f32 = 0.15;

/// Which joint the hand position came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandPoint {
    IndexTip,
    Palm,
    Wrist,
}

/// One lifted hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftedHand {
    /// The index fingertip, or the palm (the wrist) when the fingertip is not usable: what
    /// guidance steers.
    pub point_m: Vec3,
    pub point: HandPoint,
    /// The palm centre (wrist and knuckles), when it could be lifted: what "reached" is judged by.
    pub palm_m: Option<Vec3>,
    /// Distance from the camera.
    pub range_m: f32,
}

/// Lift a hand pose with a depth frame. `None` when neither fingertip nor wrist lifts to a
/// plausible point (in front of the camera, within an arm's reach).
pub fn lift_hand(pose: &HandPose, frame: &CameraFrame) -> Option<LiftedHand> {
    let joints = canonical_joints(pose)?;
    let camera = frame.world_from_camera.translation();
    let plausible = |p: Vec3| {
        let r = p.distance(camera);
        (MIN_HAND_RANGE_M..=MAX_HAND_RANGE_M).contains(&r)
    };
    let lift_joint = |i: usize| {
        let j = &joints[i];
        (j.confidence >= MIN_JOINT_CONFIDENCE).then(|| lift(frame, top_left(j, pose.origin))).flatten().filter(|p| plausible(*p))
    };
    let palm_joints: Vec<&HandJoint> =
        std::iter::once(WRIST).chain(KNUCKLES).map(|i| &joints[i]).filter(|j| j.confidence >= MIN_JOINT_CONFIDENCE).collect();
    let palm_m = (palm_joints.len() >= 3)
        .then(|| {
            let c = palm_joints.iter().map(|j| top_left(j, pose.origin)).sum::<Vec2>() / palm_joints.len() as f32;
            lift(frame, c)
        })
        .flatten()
        .filter(|p| plausible(*p));
    // The fingertip steers; a fingertip lifted well behind the palm missed the finger and hit
    // what is behind the hand (a fingertip is at most a hand's length beyond the palm, less
    // toward the camera's axis). Then the palm steers, and the wrist only without a palm.
    let tip = {
        let j = &joints[INDEX_TIP];
        (j.confidence >= MIN_JOINT_CONFIDENCE).then(|| lift_fingertip(frame, top_left(j, pose.origin))).flatten().filter(|p| plausible(*p))
    }
    .filter(|t| palm_m.is_none_or(|palm| t.distance(camera) <= palm.distance(camera) + FINGERTIP_BEHIND_PALM_M));
    let (point_m, point) = match (tip, palm_m) {
        (Some(t), _) => (t, HandPoint::IndexTip),
        (None, Some(palm)) => (palm, HandPoint::Palm),
        (None, None) => (lift_joint(WRIST)?, HandPoint::Wrist),
    };
    Some(LiftedHand { point_m, point, palm_m, range_m: point_m.distance(camera) })
}

/// The One Euro filter (Casiez et al. 2012): strong smoothing while the hand is still, little
/// lag while it moves, so guidance neither jitters nor trails behind what the user hears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuro {
    pub min_cutoff_hz: f32,
    pub beta_s_per_m: f32,
    pub d_cutoff_hz: f32,
    state: Option<(f64, Vec3, Vec3)>,
}

impl OneEuro {
    pub fn new(min_cutoff_hz: f32, beta_s_per_m: f32, d_cutoff_hz: f32) -> OneEuro {
        OneEuro { min_cutoff_hz, beta_s_per_m, d_cutoff_hz, state: None }
    }

    pub fn reset(&mut self) {
        self.state = None;
    }

    pub fn value(&self) -> Option<Vec3> {
        self.state.map(|s| s.1)
    }

    pub fn filter(&mut self, t_s: f64, x: Vec3) -> Vec3 {
        let alpha = |cutoff: f32, dt: f32| {
            let tau = 1.0 / (std::f32::consts::TAU * cutoff.max(1e-3));
            1.0 / (1.0 + tau / dt.max(1e-4))
        };
        let out = match self.state {
            None => (x, Vec3::ZERO),
            Some((t0, prev, dprev)) => {
                let dt = (t_s - t0) as f32;
                if dt <= 0.0 {
                    return prev;
                }
                let dx = (x - prev) / dt;
                let a_d = alpha(self.d_cutoff_hz, dt);
                let d = dprev + (dx - dprev) * a_d;
                let cutoff = self.min_cutoff_hz + self.beta_s_per_m * d.length();
                let a = alpha(cutoff, dt);
                (prev + (x - prev) * a, d)
            }
        };
        self.state = Some((t_s, out.0, out.1));
        out.0
    }
}
