//! Far sightings: detector boxes of what may be the wanted object that the depth cannot place.
//!
//! LiDAR places a small object to about 5 m, but a detector finds a thermos-sized box from
//! farther (a 20 cm tall object is 60 px tall at 4.5 m on a 1440 px image). The study's
//! closed loop showed the target detected from the start of a search, again and again, and
//! never placed, while the search walked elsewhere (docs/study.md). Such a box still gives a
//! bearing, and the object's size prior gives a rough range (the box's angular height against
//! the prior height), so each one is a ray with a guess along it. Rays of one object, seen from
//! places a little apart, narrow the guess down: the point nearest all rays (least squares),
//! held to the size guesses along rays that are nearly parallel. The search walks toward a lead
//! that a few boxes agree on (`guide/explore.rs`), until the depth can place the object and the
//! usual checks (candidate, LLM, lock) take over. A lead is never a lock: it only says where to
//! look from closer. Its boxes are kept as views, so the LLM can be asked what it shows, for a
//! glimpse that orders the leads (`GroundStage`). World frame, horizontal (x, z) metres.

use glam::{Vec2, Vec3};

use super::vocab::Wanted;
use super::vote::{View, ViewBins};
use crate::input::{Detection, Intrinsics, Pose};

/// Boxes that must agree before a lead is walked to: one or two are often the detector's false
/// positives, which do not repeat in one place.
pub const MIN_LEAD_HITS: u32 = 3;
/// A lead in view this long (counted over the frames it was in view) without a box is
/// forgotten: there was nothing, or the object moved. Time looking elsewhere does not count:
/// the study's search walked to nearer look-alikes for a minute while the thermos on a chair
/// seat was a lead behind the user, and forgot it on the way (docs/study.md).
const LEAD_IN_VIEW_MEMORY_S: f64 = 30.0;
/// ...and one not seen for this long is forgotten anyway: the room has changed since.
const LEAD_MEMORY_S: f64 = 180.0;
/// A frame counts at most this much time in view (frames far apart say little in between).
const MAX_IN_VIEW_STEP_S: f64 = 0.5;
/// Leads kept at most (the stalest goes first), and rays per lead (the oldest go first).
const MAX_LEADS: usize = 16;
const MAX_RAYS: usize = 24;
/// Entities remembered per lead as seen beside it (the oldest go first).
const MAX_BESIDE: usize = 16;
/// A box joins a lead when its ray passes this close to the lead's point, plus a fraction of the
/// distance (bearing jitter of small boxes, pose drift).
const JOIN_GATE_M: f32 = 0.4;
const JOIN_GATE_FRAC: f32 = 0.12;
/// ...and its own range guess is within this fraction of the distance to the lead's point.
const JOIN_RANGE_FRAC: f32 = 0.6;
/// Range guesses are kept within these (nearer, the depth would have placed it; farther, the
/// box would be a few pixels).
const MIN_RANGE_M: f32 = 1.5;
const MAX_RANGE_M: f32 = 15.0;
/// Without a size prior (an unknown word), a box the depth cannot place is guessed this far.
const UNKNOWN_RANGE_M: f32 = 6.0;
/// Weight of each ray's range guess against its bearing in the least-squares point: the
/// bearing is good to a degree or so, the guess only to tens of percent. Rays that cross at
/// 14 degrees (2 m apart, 7 m away) place the object to 0.3 m whatever the guesses; rays
/// within a degree or two of each other (seen from one spot) leave it at the guesses.
const RANGE_PRIOR_WEIGHT: f32 = 0.003;

/// One box as a horizontal ray from the camera, with a range guess along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin_m: Vec2,
    /// Unit, horizontal.
    pub direction: Vec2,
    pub range_m: f32,
    pub t_s: f64,
}

impl Ray {
    pub fn guess_m(&self) -> Vec2 {
        self.origin_m + self.direction * self.range_m
    }
}

/// Where a few far boxes agree the object may be.
#[derive(Debug, Clone, PartialEq)]
pub struct Lead {
    /// Drawn from the entities' ids (`GroundStage`): a request about it names one object.
    pub id: u32,
    pub point_m: Vec2,
    pub hits: u32,
    pub first_s: f64,
    pub last_s: f64,
    /// Time in view since the last box (see [`LEAD_IN_VIEW_MEMORY_S`]), and when a frame last
    /// counted.
    in_view_unseen_s: f64,
    checked_s: f64,
    rays: Vec<Ray>,
    /// Entities the depth placed in a frame that also gave this lead a box: another object
    /// than the lead's, since a detector gives one object one box. One of them on the lead's
    /// ray does not account for it (the study's thermos on a chair, a paper cup on the next
    /// chair 0.7 m nearer: the cup, placed and ruled out, hid the thermos for two minutes).
    beside: Vec<u32>,
    /// Its boxes as views for the LLM, the best of each direction.
    views: ViewBins,
    /// What the LLM said the lead's views show (label keys), one per answer.
    pub glimpses: Vec<String>,
    /// Requests sent about it, answered or not.
    asked: usize,
}

impl Lead {
    fn new(id: u32, ray: Ray, view: View) -> Lead {
        let mut views = ViewBins::default();
        views.insert(view);
        Lead {
            id,
            point_m: ray.guess_m(),
            hits: 1,
            first_s: ray.t_s,
            last_s: ray.t_s,
            in_view_unseen_s: 0.0,
            checked_s: ray.t_s,
            rays: vec![ray],
            beside: Vec::new(),
            views,
            glimpses: Vec::new(),
            asked: 0,
        }
    }

    /// The largest box side (fraction of the image side) among the `k` views a request would take.
    pub fn unsent_box_side(&self, k: usize) -> Option<f32> {
        self.views.unsent_box_side(k)
    }

    /// The `k` best views not sent yet, marked sent, for a request about it (counted in `asked`).
    pub fn views_for_request(&mut self, k: usize) -> Vec<View> {
        self.asked += 1;
        self.views.take_unsent(k)
    }

    /// Requests sent about it (`views_for_request`), answered or not.
    pub fn asked(&self) -> usize {
        self.asked
    }

    /// How far the lead's point is from where its latest box was seen.
    pub fn range_m(&self) -> f32 {
        self.rays.last().map_or(0.0, |r| r.origin_m.distance(self.point_m))
    }

    fn note_beside(&mut self, entity_ids: &[u32]) {
        for id in entity_ids {
            if !self.beside.contains(id) {
                if self.beside.len() >= MAX_BESIDE {
                    self.beside.remove(0);
                }
                self.beside.push(*id);
            }
        }
    }

    fn add(&mut self, ray: Ray, view: View) {
        if self.rays.len() >= MAX_RAYS {
            self.rays.remove(0);
        }
        self.rays.push(ray);
        self.views.insert(view);
        self.hits = self.hits.saturating_add(1);
        self.last_s = self.last_s.max(ray.t_s);
        self.in_view_unseen_s = 0.0;
        if let Some(p) = nearest_point(&self.rays) {
            self.point_m = p;
        }
    }
}

/// The point nearest all rays (squared perpendicular distances), pulled toward each ray's range
/// guess with [`RANGE_PRIOR_WEIGHT`]: a 2x2 system that is well posed even for parallel rays.
pub fn nearest_point(rays: &[Ray]) -> Option<Vec2> {
    let (mut a, mut b) = ([[0.0f32; 2]; 2], [0.0f32; 2]);
    for r in rays {
        let (ux, uy) = (r.direction.x, r.direction.y);
        // I - u u^T projects onto the ray's normal; the prior adds w I.
        let p = [[1.0 - ux * ux + RANGE_PRIOR_WEIGHT, -ux * uy], [-ux * uy, 1.0 - uy * uy + RANGE_PRIOR_WEIGHT]];
        let (o, g) = (r.origin_m, r.guess_m());
        let n = [(1.0 - ux * ux) * o.x - ux * uy * o.y, -ux * uy * o.x + (1.0 - uy * uy) * o.y];
        for i in 0..2 {
            for j in 0..2 {
                a[i][j] += p[i][j];
            }
        }
        b[0] += n[0] + RANGE_PRIOR_WEIGHT * g.x;
        b[1] += n[1] + RANGE_PRIOR_WEIGHT * g.y;
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if !(det.abs() > 1e-6) {
        return None;
    }
    let p = Vec2::new((b[0] * a[1][1] - a[0][1] * b[1]) / det, (a[0][0] * b[1] - a[1][0] * b[0]) / det);
    p.is_finite().then_some(p)
}

/// The ray of a box in the frame taken from `world_from_camera` with `intrinsics` (full image),
/// with the range guessed from the wanted object's size prior. `None` for a box that gives no
/// usable bearing (degenerate, looking straight up or down, not finite).
pub fn ray_of(det: &Detection, world_from_camera: &Pose, intrinsics: &Intrinsics, wanted: &Wanted, t_s: f64) -> Option<Ray> {
    let [x0, y0, x1, y1] = det.box_norm;
    let (w, h) = (intrinsics.width_px as f32, intrinsics.height_px as f32);
    let (box_w_px, box_h_px) = ((x1 - x0) * w, (y1 - y0) * h);
    if !(box_w_px > 0.5 && box_h_px > 0.5) || intrinsics.fx <= 0.0 || intrinsics.fy <= 0.0 {
        return None;
    }
    let camera_dir = intrinsics.unproject(0.5 * (x0 + x1) * w, 0.5 * (y0 + y1) * h, 1.0).try_normalize()?;
    let world_dir: Vec3 = world_from_camera.rotation() * camera_dir;
    let horizontal = Vec2::new(world_dir.x, world_dir.z);
    let cos_elevation = horizontal.length();
    // Looking steeply down: the object is close (and the depth should have had it).
    if !(cos_elevation > 0.3) {
        return None;
    }
    let range_m = match wanted.concept {
        Some(c) => {
            // Geometric means of the prior's ranges, and of the two guesses: the box's height
            // and width each err, in their own ways (a lid cut off, a jittering edge).
            let (h_m, w_m) = ((c.height_m.0 * c.height_m.1).sqrt(), (c.width_m.0 * c.width_m.1).sqrt());
            (intrinsics.fy * h_m / box_h_px * (intrinsics.fx * w_m / box_w_px)).sqrt()
        }
        None => UNKNOWN_RANGE_M,
    };
    let range_m = (range_m * cos_elevation).clamp(MIN_RANGE_M, MAX_RANGE_M);
    let origin = world_from_camera.translation();
    let ray = Ray { origin_m: Vec2::new(origin.x, origin.z), direction: horizontal / cos_elevation, range_m, t_s };
    (ray.origin_m.is_finite() && ray.direction.is_finite() && range_m.is_finite()).then_some(ray)
}

/// The far sightings of the present search.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FarSightings {
    leads: Vec<Lead>,
    /// Ids of the leads dropped since the last `take_dropped`.
    dropped: Vec<u32>,
}

impl FarSightings {
    pub fn clear(&mut self) {
        self.leads.clear();
        self.dropped.clear();
    }

    /// The ids of the leads dropped (reached, explained, forgotten, crowded out) since the last
    /// call: a request about one of them would order nothing.
    pub fn take_dropped(&mut self) -> Vec<u32> {
        std::mem::take(&mut self.dropped)
    }

    /// Keeps the leads `keep` says, noting the others' ids.
    fn retain_noting(&mut self, mut keep: impl FnMut(&Lead) -> bool) {
        let dropped = &mut self.dropped;
        self.leads.retain(|l| {
            let kept = keep(l);
            if !kept {
                dropped.push(l.id);
            }
            kept
        });
    }

    pub fn leads(&self) -> &[Lead] {
        &self.leads
    }

    pub fn lead_mut(&mut self, id: u32) -> Option<&mut Lead> {
        self.leads.iter_mut().find(|l| l.id == id)
    }

    /// A box's ray and view: joins the lead it passes closest to (within the gate), or starts
    /// one with `new_id` (then true). `beside`: the entities placed in the same frame (see
    /// [`Lead::beside`]).
    pub fn add(&mut self, ray: Ray, view: View, beside: &[u32], new_id: u32) -> bool {
        let joined = self
            .leads
            .iter_mut()
            .filter_map(|l| {
                let to = l.point_m - ray.origin_m;
                let along = to.dot(ray.direction);
                let off = ray.direction.perp_dot(to).abs();
                let distance = to.length();
                let fits = along > 0.0 && off <= JOIN_GATE_M + JOIN_GATE_FRAC * distance && (ray.range_m - distance).abs() <= JOIN_RANGE_FRAC * distance;
                fits.then_some((off, l))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match joined {
            Some((_, lead)) => {
                lead.add(ray, view);
                lead.note_beside(beside);
                false
            }
            None => {
                if self.leads.len() >= MAX_LEADS {
                    if let Some(stalest) = self.leads.iter().enumerate().min_by(|a, b| a.1.last_s.total_cmp(&b.1.last_s)).map(|(i, _)| i) {
                        let gone = self.leads.remove(stalest);
                        self.dropped.push(gone.id);
                    }
                }
                let mut lead = Lead::new(new_id, ray, view);
                lead.note_beside(beside);
                self.leads.push(lead);
                true
            }
        }
    }

    /// On a detector frame at `t_s`, before its boxes: forget leads in view (`in_view` of the
    /// lead's point) too long without a box or not seen for very long, and those within
    /// `reached_m` of `position_m`: from there the depth can place the object, so the usual
    /// entity takes over (or there was nothing).
    pub fn prune(&mut self, t_s: f64, position_m: Vec2, reached_m: f32, in_view: impl Fn(Vec2) -> bool) {
        for l in &mut self.leads {
            let step_s = (t_s - l.checked_s).clamp(0.0, MAX_IN_VIEW_STEP_S);
            l.checked_s = l.checked_s.max(t_s);
            if in_view(l.point_m) {
                l.in_view_unseen_s += step_s;
            }
        }
        self.retain_noting(|l| l.in_view_unseen_s <= LEAD_IN_VIEW_MEMORY_S && t_s - l.last_s <= LEAD_MEMORY_S && l.point_m.distance(position_m) > reached_m);
    }

    /// Forget leads an entity now accounts for: an object placed (and judged by the usual
    /// checks) on the latest ray's gate near the lead's point, unless it was seen beside the
    /// lead. `placed`: entity ids and where they are.
    pub fn covered_by(&mut self, placed: &[(u32, Vec2)]) {
        self.retain_noting(|l| {
            let Some(last) = l.rays.last() else {
                return false;
            };
            !placed.iter().filter(|(id, _)| !l.beside.contains(id)).any(|(_, p)| {
                let to = *p - last.origin_m;
                let distance = to.length();
                let on_ray = to.dot(last.direction) > 0.0 && last.direction.perp_dot(to).abs() <= JOIN_GATE_M + JOIN_GATE_FRAC * distance;
                on_ray && (distance - l.point_m.distance(last.origin_m)).abs() <= JOIN_RANGE_FRAC * distance
            })
        });
    }

    /// Leads enough boxes agree on, most boxes first.
    pub fn agreed_leads(&self) -> Vec<&Lead> {
        let mut list: Vec<&Lead> = self.agreed_unordered().collect();
        list.sort_by(|a, b| b.hits.cmp(&a.hits).then(a.first_s.total_cmp(&b.first_s)));
        list
    }

    /// The same, in no particular order (without the sort, for a check on every frame).
    pub fn agreed_unordered(&self) -> impl Iterator<Item = &Lead> {
        self.leads.iter().filter(|l| l.hits >= MIN_LEAD_HITS)
    }

    /// Their points.
    #[cfg(test)]
    pub fn agreed(&self) -> Vec<Vec2> {
        self.agreed_leads().into_iter().map(|l| l.point_m).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn view(t_s: f64, box_side: f32) -> View {
        View { frame_timestamp_s: t_s, box_norm: [0.5, 0.5, 0.5 + 0.4 * box_side, 0.5 + box_side], label: "cup".into(), score: 0.5, azimuth_deg: 0.0, quality: 0.5, sent: false }
    }

    /// A box of 2 % of the image side; a new lead takes the next id.
    fn add(far: &mut FarSightings, ray: Ray, beside: &[u32]) {
        let id = far.leads().iter().map(|l| l.id + 1).max().unwrap_or(1);
        far.add(ray, view(ray.t_s, 0.02), beside, id);
    }

    fn ray(origin: (f32, f32), towards: (f32, f32), range_m: f32, t_s: f64) -> Ray {
        let o = Vec2::new(origin.0, origin.1);
        Ray { origin_m: o, direction: (Vec2::new(towards.0, towards.1) - o).normalize(), range_m, t_s }
    }

    #[test]
    fn crossing_rays_find_the_object_despite_wrong_range_guesses() {
        let object = (4.0, -6.0);
        // Both guesses 40 % too far; the bearings cross at the object.
        let rays = [ray((0.0, 0.0), object, 1.4 * 7.21, 0.0), ray((2.0, 0.0), object, 1.4 * 6.32, 1.0)];
        let p = nearest_point(&rays).expect("well posed");
        assert!(p.distance(Vec2::new(object.0, object.1)) < 0.5, "{p}");
        // One ray alone: on the ray, at its guess.
        let one = nearest_point(&rays[..1]).expect("the prior makes it well posed");
        assert!(one.distance(rays[0].guess_m()) < 1e-3, "{one}");
    }

    #[test]
    fn boxes_of_one_place_make_one_lead_and_others_their_own() {
        let mut far = FarSightings::default();
        for k in 0..4 {
            // Walking toward it while it stays in view.
            add(&mut far, ray((0.2 * k as f32, 0.0), (4.0, -6.0), 7.0 - 0.2 * k as f32, k as f64 * 0.1), &[]);
        }
        add(&mut far, ray((0.0, 0.0), (-5.0, 2.0), 5.0, 0.5), &[]); // a false positive elsewhere
        assert_eq!(far.leads().len(), 2);
        assert_eq!(far.agreed().len(), 1, "one box is not a lead");
        assert!(far.agreed()[0].distance(Vec2::new(4.0, -6.0)) < 1.0);
        far.prune(200.0, Vec2::ZERO, 2.0, |_| false);
        assert!(far.leads().is_empty(), "leads not seen for three minutes are forgotten");
    }

    #[test]
    fn a_lead_is_forgotten_after_half_a_minute_in_view_without_a_box_not_while_out_of_view() {
        let object = Vec2::new(4.0, -6.0);
        let mut far = FarSightings::default();
        for k in 0..3 {
            add(&mut far, ray((0.0, 0.0), (4.0, -6.0), 7.2, k as f64 * 0.1), &[]);
        }
        // Two minutes of frames looking the other way (the user walked to a nearer look-alike):
        // still a lead.
        let mut t_s = 0.3;
        while t_s < 120.0 {
            far.prune(t_s, Vec2::ZERO, 2.0, |p| p.x < 0.0);
            t_s += 0.2;
        }
        assert_eq!(far.agreed().len(), 1, "out of view is not looked at");
        assert!(far.agreed()[0].distance(object) < 1.0);
        // Looked at, without a box, for 25 s: kept; past 30 s: gone.
        let start_s = t_s;
        while t_s < start_s + 25.0 {
            far.prune(t_s, Vec2::ZERO, 2.0, |_| true);
            t_s += 0.2;
        }
        assert_eq!(far.agreed().len(), 1, "a detector misses small far boxes now and then");
        // A box again starts the count over.
        add(&mut far, ray((0.5, 0.0), (4.0, -6.0), 7.0, t_s), &[]);
        let seen_s = t_s;
        while t_s < seen_s + 25.0 {
            far.prune(t_s, Vec2::ZERO, 2.0, |_| true);
            t_s += 0.2;
        }
        assert_eq!(far.agreed().len(), 1, "counted from the last box");
        while t_s < seen_s + 31.0 {
            far.prune(t_s, Vec2::ZERO, 2.0, |_| true);
            t_s += 0.2;
        }
        assert!(far.agreed().is_empty(), "half a minute looked at without a box");
    }

    #[test]
    fn a_lead_an_entity_accounts_for_is_dropped() {
        let mut far = FarSightings::default();
        for k in 0..3 {
            add(&mut far, ray((0.0, 0.0), (0.0, -8.0), 8.0, k as f64), &[]);
        }
        far.covered_by(&[(1, Vec2::new(3.0, -5.0))]);
        assert_eq!(far.agreed().len(), 1, "an object off the ray is another one");
        // The range guess was 2 m long: the object placed on the ray at 6 m is it.
        far.covered_by(&[(2, Vec2::new(0.1, -6.0))]);
        assert!(far.agreed().is_empty());
    }

    #[test]
    fn an_entity_placed_beside_the_lead_does_not_cover_it() {
        // A paper cup on a chair 0.7 m nearer than the thermos, on nearly the same bearing:
        // the depth places the cup (entity 7) in the frames whose far box is the thermos.
        let mut far = FarSightings::default();
        for k in 0..3 {
            add(&mut far, ray((0.0, 0.0), (0.0, -6.0), 6.0, k as f64), &[7]);
        }
        let cup = Vec2::new(0.1, -5.3);
        far.covered_by(&[(7, cup)]);
        assert_eq!(far.agreed().len(), 1, "the cup was seen beside the lead: another object");
        // An entity never seen in the lead's frames, in the same place, is taken for the lead's
        // object (its boxes from afar were the depth's to place).
        far.covered_by(&[(7, cup), (8, cup)]);
        assert!(far.agreed().is_empty());
    }

    #[test]
    fn a_lead_reached_is_dropped() {
        let mut far = FarSightings::default();
        for k in 0..3 {
            add(&mut far, ray((0.0, 0.0), (0.0, -6.0), 6.0, k as f64), &[]);
        }
        far.prune(3.0, Vec2::new(0.0, -3.0), 2.0, |_| true);
        assert_eq!(far.agreed().len(), 1);
        far.prune(3.0, Vec2::new(0.0, -4.5), 2.0, |_| true);
        assert!(far.agreed().is_empty());
    }

    #[test]
    fn a_box_gives_its_bearing_and_a_size_prior_range() {
        // A 1920 x 1440 camera, fx = fy = 1400 px, level, facing -z (north) from (1, 1.3, 2).
        let k = Intrinsics { fx: 1400.0, fy: 1400.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 };
        let pose = Pose::from_rotation_translation(Quat::IDENTITY, Vec3::new(1.0, 1.3, 2.0));
        let thermos = Wanted::new("thermos");
        // A 7.5 x 20 cm thermos 6 m ahead: 17.5 x 46.7 px, centred.
        let (w, h) = (1400.0 * 0.075 / 6.0 / 1920.0, 1400.0 * 0.20 / 6.0 / 1440.0);
        let det = Detection { label: "bottle".into(), score: 0.5, box_norm: [0.5 - w / 2.0, 0.5 - h / 2.0, 0.5 + w / 2.0, 0.5 + h / 2.0] };
        let r = ray_of(&det, &pose, &k, &thermos, 3.0).expect("a usable box");
        assert!(r.direction.distance(Vec2::new(0.0, -1.0)) < 1e-3 && r.origin_m == Vec2::new(1.0, 2.0));
        assert!((4.5..9.0).contains(&r.range_m), "the size prior guesses 6 m within its spread: {}", r.range_m);
        let flat = Detection { box_norm: [0.5, 0.5, 0.5, 0.6], ..det.clone() };
        assert_eq!(ray_of(&flat, &pose, &k, &thermos, 3.0), None, "a zero-width box has no bearing");
        let nan = Detection { box_norm: [f32::NAN, 0.5, 0.6, 0.6], ..det };
        assert_eq!(ray_of(&nan, &pose, &k, &thermos, 3.0), None);
    }
}
