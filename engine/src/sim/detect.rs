//! The host's object detector, simulated: objects with a detector class are visible when rays
//! from the camera reach sample points inside them through their own surface; visible objects
//! become 2D boxes with realistic faults (misses that grow with occlusion, small size and motion
//! blur; box jitter; label flicker between similar classes; false positives).

use glam::{Quat, Vec2, Vec3};
use serde::Serialize;

use super::geometry::{smoothstep, Shape};
use super::options::DetectorOptions;
use super::room::{Room, Target};
use super::scene::{Owner, Primitive, Scene};
use crate::input::{Detection, Intrinsics};
use crate::rng::Rng;

/// At most this many visibility samples per object.
const MAX_SAMPLES: usize = 48;
/// Classes a hallucinating detector reports in a room like these.
const FALSE_POSITIVE_CLASSES: &[&str] = &["cup", "bottle", "chair", "book", "tv", "potted plant", "vase", "cell phone", "handbag", "laptop"];

/// Classes a COCO detector confuses with each other (used when the room gives none).
pub fn default_confusions(class: &str) -> &'static [&'static str] {
    match class {
        "cup" => &["bottle", "vase", "wine glass", "bowl"],
        "bottle" => &["cup", "vase", "wine glass"],
        "vase" => &["cup", "bottle", "potted plant"],
        "wine glass" => &["cup", "bottle"],
        "bowl" => &["cup"],
        "chair" => &["couch", "bench"],
        "couch" => &["chair", "bed", "bench"],
        "bench" => &["chair", "couch", "dining table"],
        "dining table" => &["bench", "desk"],
        "book" => &["laptop", "cell phone"],
        "tv" => &["laptop", "refrigerator"],
        "sports ball" => &["orange", "apple"],
        "potted plant" => &["vase"],
        _ => &[],
    }
}

/// A camera for projection: true pose (room frame) and full-image intrinsics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    pub rotation: Quat,
    pub position: Vec3,
    pub intrinsics: Intrinsics,
}

impl CameraView {
    /// Pixel of a room point; `None` behind the camera.
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        self.intrinsics.project(self.rotation.inverse() * (p - self.position))
    }

    pub fn in_image(&self, px: Vec2) -> bool {
        px.x >= 0.0 && px.y >= 0.0 && px.x <= self.intrinsics.width_px as f32 && px.y <= self.intrinsics.height_px as f32
    }

    /// Whether a ray from the camera toward `p` first meets `owner` (or nothing) — i.e. `p`,
    /// a point inside `owner`, is seen through `owner`'s own surface.
    pub fn sees(&self, scene: &Scene, extra: &[Primitive], p: Vec3, owner: Owner) -> bool {
        let d = p - self.position;
        let dist = d.length();
        if dist < 1e-3 {
            return false;
        }
        match scene.cast(self.position, d / dist, dist + 0.01, extra) {
            Some(hit) => hit.owner == owner,
            None => true,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Detectable {
    owner: Owner,
    /// Centre of the sample points: where viewing directions are measured from.
    centre: Vec3,
    class: String,
    confusable: Vec<String>,
    samples: Vec<Vec3>,
    outline: Vec<Vec3>,
}

/// What the detector could have seen of one object, before faults.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    pub owner: Owner,
    /// Fraction of the object's sample points that are in the image and unoccluded.
    pub visible_fraction: f32,
    /// The object's true box, normalised, origin top-left (`None` when not visible).
    pub box_norm: Option<[f32; 4]>,
}

/// One detector run: what the host receives, and the truth about the target.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorRun {
    pub detections: Vec<Detection>,
    /// What each detection is really of (`None`: a false positive), in the same order.
    pub owners: Vec<Option<Owner>>,
    pub target: Observation,
    /// The target's reported detection, if it was detected.
    pub target_detection: Option<Detection>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DetectorModel {
    items: Vec<Detectable>,
    target_index: Option<usize>,
    /// Seeds the per-object, per-direction label confusions (fixed for a session).
    confusion_seed: u64,
}

impl DetectorModel {
    /// Every object with a detector class, plus the target object at `target`.
    pub fn new(room: &Room, target: Option<&Target>) -> DetectorModel {
        let mut items = Vec::new();
        for (i, o) in room.objects.iter().enumerate() {
            let Some(class) = &o.class else { continue };
            let shapes: Vec<Shape> = o.parts.iter().map(|p| p.shape).collect();
            items.push(detectable(Owner::Object(i as u32), class, &o.confusable_classes, &shapes));
        }
        let mut target_index = None;
        if let Some(t) = target {
            target_index = Some(items.len());
            items.push(detectable(Owner::Target, &room.target_object.class, &[], &[room.target_shape(t)]));
        }
        DetectorModel { items, target_index, confusion_seed: 0 }
    }

    /// Seed the view-dependent confusions (the simulator passes the session seed).
    pub fn with_confusion_seed(mut self, seed: u64) -> DetectorModel {
        self.confusion_seed = seed;
        self
    }

    /// The wrong label object `k` gets from the 60 degree viewing direction of `cam`, if that
    /// direction has one.
    fn view_confusion<'a>(&self, k: usize, item: &'a Detectable, cam: &CameraView, o: &DetectorOptions) -> Option<&'a str> {
        if item.confusable.is_empty() || o.view_confusion_rate <= 0.0 {
            return None;
        }
        let d = cam.position - item.centre;
        let bin = (libm::atan2f(d.x, d.z).to_degrees().rem_euclid(360.0) / 60.0) as u64 % 6;
        let h = splitmix(self.confusion_seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ bin.wrapping_mul(0xbf58_476d_1ce4_e5b9));
        let u = (h >> 11) as f64 / (1u64 << 53) as f64;
        (u < o.view_confusion_rate).then(|| item.confusable[(h % item.confusable.len() as u64) as usize].as_str())
    }

    /// True visibility of every detectable object.
    pub fn observe(&self, scene: &Scene, extra: &[Primitive], cam: &CameraView) -> Vec<Observation> {
        self.items.iter().map(|d| observe_one(d, scene, extra, cam)).collect()
    }

    /// Run the simulated detector. `angular_speed_rad_s` of the camera blurs the image.
    pub fn run(
        &self,
        scene: &Scene,
        extra: &[Primitive],
        cam: &CameraView,
        angular_speed_rad_s: f32,
        o: &DetectorOptions,
        rng: &mut Rng,
    ) -> DetectorRun {
        let blur = 1.0 / (1.0 + (angular_speed_rad_s / o.blur_half_rad_s).powi(2));
        let w = cam.intrinsics.width_px as f32;
        let mut detections: Vec<(Detection, Option<Owner>)> = Vec::new();
        let mut target_obs = Observation { owner: Owner::Target, visible_fraction: 0.0, box_norm: None };
        let mut target_detection = None;
        for (k, item) in self.items.iter().enumerate() {
            let obs = observe_one(item, scene, extra, cam);
            let is_target = Some(k) == self.target_index;
            let detection = obs.box_norm.and_then(|b| {
                let vis = smoothstep((obs.visible_fraction - o.min_visible_fraction) / (o.full_visible_fraction - o.min_visible_fraction).max(1e-6));
                let vis = if obs.visible_fraction < o.min_visible_fraction { 0.0 } else { vis };
                let (bw, bh) = ((b[2] - b[0]) * w, (b[3] - b[1]) * cam.intrinsics.height_px as f32);
                let side = (bw.max(0.0) * bh.max(0.0)).sqrt() / w;
                let size = if side < o.min_box_side { 0.0 } else { smoothstep((side - o.min_box_side) / (o.full_box_side - o.min_box_side).max(1e-6)) };
                let quality = vis * size;
                let p = (1.0 - o.miss_rate) * (quality * blur) as f64;
                if !(p > 0.0 && (p >= 1.0 || rng.chance(p))) {
                    return None;
                }
                let score = (0.3 + 0.65 * quality + 0.05 * rng.normal() as f32).clamp(o.score_threshold, 0.99);
                let mut label = item.class.clone();
                let flicker = (o.flicker_rate + o.motion_flicker_per_rad_s * angular_speed_rad_s as f64).min(0.9);
                if let Some(wrong) = self.view_confusion(k, item, cam, o) {
                    if rng.chance(o.view_confusion_strength) {
                        label = wrong.to_string();
                    }
                } else if !item.confusable.is_empty() && flicker > 0.0 && rng.chance(flicker) {
                    let i = rng.below(item.confusable.len() as u64) as usize;
                    label = item.confusable[i].clone();
                }
                Some(Detection { label, score, box_norm: jitter_box(b, o, rng) })
            });
            if is_target {
                target_obs = obs;
                target_detection = detection.clone();
            }
            if let Some(d) = detection {
                detections.push((d, Some(item.owner)));
            }
        }
        let mut remaining = o.false_positive_rate;
        while remaining > 0.0 {
            if rng.chance(remaining.min(1.0)) {
                detections.push((false_positive(o, rng), None));
            }
            remaining -= 1.0;
        }
        detections.sort_by(|a, b| b.0.score.total_cmp(&a.0.score));
        let (detections, owners) = detections.into_iter().unzip();
        DetectorRun { detections, owners, target: target_obs, target_detection }
    }
}

fn detectable(owner: Owner, class: &str, confusable: &[String], shapes: &[Shape]) -> Detectable {
    let per_axis = if shapes.len() > 2 { 2 } else { 3 };
    let mut samples: Vec<Vec3> = shapes.iter().flat_map(|s| s.interior_samples(per_axis)).collect();
    if samples.len() > MAX_SAMPLES {
        let stride = samples.len() as f32 / MAX_SAMPLES as f32;
        samples = (0..MAX_SAMPLES).filter_map(|i| samples.get((i as f32 * stride) as usize).copied()).collect();
    }
    let confusable = if confusable.is_empty() {
        default_confusions(class).iter().map(|s| s.to_string()).collect()
    } else {
        confusable.to_vec()
    };
    let centre = if samples.is_empty() { Vec3::ZERO } else { samples.iter().copied().sum::<Vec3>() / samples.len() as f32 };
    Detectable {
        owner,
        centre,
        class: class.to_string(),
        confusable,
        samples,
        outline: shapes.iter().flat_map(|s| s.outline_points()).collect(),
    }
}

fn observe_one(d: &Detectable, scene: &Scene, extra: &[Primitive], cam: &CameraView) -> Observation {
    let none = Observation { owner: d.owner, visible_fraction: 0.0, box_norm: None };
    let (w, h) = (cam.intrinsics.width_px as f32, cam.intrinsics.height_px as f32);
    // Cheap rejection: the outline's projection misses the image entirely.
    let mut lo = Vec2::splat(f32::MAX);
    let mut hi = Vec2::splat(f32::MIN);
    let mut all_in_front = true;
    for p in &d.outline {
        match cam.project(*p) {
            Some(px) => {
                lo = lo.min(px);
                hi = hi.max(px);
            }
            None => all_in_front = false,
        }
    }
    if lo.x > hi.x || (all_in_front && (hi.x < 0.0 || hi.y < 0.0 || lo.x > w || lo.y > h)) {
        return none;
    }
    let mut vis_lo = Vec2::splat(f32::MAX);
    let mut vis_hi = Vec2::splat(f32::MIN);
    let (mut visible, mut in_image) = (0usize, 0usize);
    for p in &d.samples {
        let Some(px) = cam.project(*p) else { continue };
        if !cam.in_image(px) {
            continue;
        }
        in_image += 1;
        if cam.sees(scene, extra, *p, d.owner) {
            visible += 1;
            vis_lo = vis_lo.min(px);
            vis_hi = vis_hi.max(px);
        }
    }
    if visible == 0 {
        return none;
    }
    let frac = visible as f32 / d.samples.len().max(1) as f32;
    let clip = |a: Vec2, b: Vec2| -> [f32; 4] {
        [(a.x / w).clamp(0.0, 1.0), (a.y / h).clamp(0.0, 1.0), (b.x / w).clamp(0.0, 1.0), (b.y / h).clamp(0.0, 1.0)]
    };
    let mostly_unoccluded = visible as f32 >= 0.8 * in_image as f32;
    let b = if all_in_front && mostly_unoccluded {
        clip(lo, hi)
    } else {
        // The visible part: samples sit at 80 % of the way to the surface, so grow their box.
        let c = (vis_lo + vis_hi) * 0.5;
        let half = (vis_hi - vis_lo) * 0.5 / 0.8 + Vec2::splat(2.0);
        let (mut a, mut b2) = (c - half, c + half);
        if all_in_front {
            a = a.max(lo);
            b2 = b2.min(hi);
        }
        clip(a, b2)
    };
    if b[2] <= b[0] || b[3] <= b[1] {
        return none;
    }
    Observation { owner: d.owner, visible_fraction: frac, box_norm: Some(b) }
}

fn jitter_box(b: [f32; 4], o: &DetectorOptions, rng: &mut Rng) -> [f32; 4] {
    if o.jitter_frac <= 0.0 && o.jitter_abs <= 0.0 {
        return b;
    }
    let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
    let mut j = |v: f32, size: f32| v + (o.jitter_frac * size + o.jitter_abs) * rng.normal() as f32;
    let (x0, y0, x1, y1) = (j(b[0], bw), j(b[1], bh), j(b[2], bw), j(b[3], bh));
    let (x0, x1) = (x0.min(x1).clamp(0.0, 1.0), x0.max(x1).clamp(0.0, 1.0));
    let (y0, y1) = (y0.min(y1).clamp(0.0, 1.0), y0.max(y1).clamp(0.0, 1.0));
    [x0, y0, x1, y1]
}

fn false_positive(o: &DetectorOptions, rng: &mut Rng) -> Detection {
    let class = FALSE_POSITIVE_CLASSES[rng.below(FALSE_POSITIVE_CLASSES.len() as u64) as usize];
    let (cx, cy) = (rng.range(0.1, 0.9) as f32, rng.range(0.1, 0.9) as f32);
    let (hw, hh) = (rng.range(0.015, 0.08) as f32, rng.range(0.015, 0.1) as f32);
    let score = (o.score_threshold + rng.range(0.0, 0.25) as f32).min(0.99);
    Detection {
        label: class.to_string(),
        score,
        box_norm: [(cx - hw).max(0.0), (cy - hh).max(0.0), (cx + hw).min(1.0), (cy + hh).min(1.0)],
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Intersection over union of two normalised boxes.
pub fn iou(a: [f32; 4], b: [f32; 4]) -> f32 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}
