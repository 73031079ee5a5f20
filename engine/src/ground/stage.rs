//! The grounding stage: keeps the entities, decides which are candidates for what the user
//! wants, asks the LLM about them (never waiting for it), applies the fusion gate, and watches
//! the lock.
//!
//! Confirmation rules:
//! - With the LLM: a candidate (a detector label that is, or stands in for, the wanted object,
//!   and a plausible measured size) gets three requests with different views, sent as soon as
//!   the views exist. It is confirmed when the fused `S(L)` of the wanted label is at least
//!   [`LLM_GATE`] and leads the next label by [`GATE_MARGIN`], and the answers naming it
//!   outnumber all others by [`CONFIRM_VOTE_MARGIN`] (three unanimous answers, or four against
//!   one); it is rejected when another label passes the gate and its answers lead by
//!   [`REJECT_VOTE_MARGIN`]; otherwise more opinions are asked, up to six. Three agreeing
//!   answers are needed because with two, a look-alike named as the target by two wrong answers
//!   (error rate e: e^2 per look-alike, several look-alikes per room) is locked in about 2 % of
//!   searches: the first 504-session evaluation measured 94.4 % correct that way.
//! - A request whose views show the object too small to tell look-alikes apart
//!   ([`GLIMPSE_CROP_SIDE`]), or about a far entity whose size cannot be judged yet, is a
//!   glimpse: asked quietly, at most twice, its answers only order the search's leads.
//! - Without it (disabled, failing, or this entity's requests failed): the renormalised local
//!   score must reach [`OFFLINE_GATE`] over [`OFFLINE_MIN_HITS`] boxes and a second, with a
//!   plausible size; the user is told the identification is less certain.

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::associate::{assign, footprints_compatible, iou, match_score, overlap_3d, project_box};
use super::entity::{Entity, EntityStatus, Opinion};
use super::extract::{measure_box, BoxMeasurement};
use super::llm::{far_prompt, identify_prompt, parse_report, LlmPurpose, LlmRequest, Neighbour, ViewRef, LLM_ATTEMPT_TIMEOUT_S, LLM_DEADLINE_S, OBJECT_SCHEMA_NAME};
use super::sighting::{ray_of, FarSightings, Lead};
use super::verify::{judge, LockCheck};
use super::vocab::{label_key, Match, Wanted};
use super::vote::{bin_of, centre_proximity, fuse, view_quality, View, ViewTerms};
use crate::input::{CameraFrame, Detections, LlmError, LlmErrorKind, LlmReply, TargetBox, TrackingState};

/// A detection is placed with a depth frame at most this far from its own frame in time.
const DEPTH_MATCH_S: f64 = 0.06;
/// The detection's frame must be among the recent poses within this.
const POSE_MATCH_S: f64 = 0.02;
/// Entities kept at most; the least seen go first.
pub const MAX_ENTITIES: usize = 256;
/// A box whose placed centre is this close to an existing entity's box is that entity.
const SAME_OBJECT_MARGIN_M: f32 = 0.04;
/// Two boxes of one frame overlapping this much (intersection over union) are one object boxed
/// twice (under two labels); less, two objects.
const DUPLICATE_BOX_IOU: f32 = 0.3;
/// Two entities are in one place when this much of the smaller box lies inside the other.
const SAME_PLACE_OVERLAP: f32 = 0.5;
/// A look-alike already ruled out here: a rejected entity this close, centre to centre
/// (horizontal), at the same height to within the second, with a footprint of the same size.
/// The depth places one object 8-28 cm apart from spots and minutes apart (pose drift, the
/// front surface seen from another side), and the association then starts another entity for
/// it: in the study one steel bottle on the billiard table was placed four times and ruled out
/// four times, each time walked toward and announced. Two look-alikes of the study's rooms
/// stand 35 cm apart or more.
const RULED_OUT_HERE_M: f32 = 0.3;
const RULED_OUT_HERE_DY_M: f32 = 0.15;
/// Misses count only while the entity is this close and unoccluded.
const MISS_RANGE_M: f32 = 4.0;
/// An entity is forgotten when its misses exceed this plus twice its hits.
const MISS_ALLOWANCE: u32 = 4;

pub const MIN_CANDIDATE_HITS: u32 = 3;
/// Views per LLM request (the paper sends 3 snapshots).
pub const VIEWS_PER_REQUEST: usize = 3;
/// The first request waits until this many views exist (or [`FIRST_REQUEST_WAIT_S`] passed).
const FIRST_REQUEST_VIEWS: usize = 3;
const FIRST_REQUEST_WAIT_S: f64 = 1.0;
/// Opinions needed before the gate is applied, and the most requests one entity gets.
pub const OPINIONS_NEEDED: usize = 3;
pub const MAX_REQUESTS_PER_ENTITY: u32 = 6;
/// Besides the fused gate, the answers naming the wanted object must outnumber all others by
/// this many to confirm, and the others must outnumber them by [`REJECT_VOTE_MARGIN`] to reject.
pub const CONFIRM_VOTE_MARGIN: usize = 3;
pub const REJECT_VOTE_MARGIN: usize = 2;
pub const MAX_IN_FLIGHT: usize = 6;
pub const LLM_GATE: f32 = 0.45;
pub const GATE_MARGIN: f32 = 0.10;
pub const OFFLINE_GATE: f32 = 0.55;
pub const OFFLINE_MIN_HITS: u32 = 5;
pub const OFFLINE_MIN_SPAN_S: f64 = 1.0;
/// Slack on the size prior: LiDAR boxes of small objects are a few pixels wide. Candidates for
/// the LLM get the generous one (the LLM judges size itself); an offline lock, with nothing
/// else to tell a paper cup from a thermos, the strict one.
pub const SIZE_SLACK: f32 = 0.35;
pub const OFFLINE_SIZE_SLACK: f32 = 0.15;
/// Failures in a row after which the LLM counts as unavailable for a while.
const FAILURES_UNAVAILABLE: u32 = 3;
const UNAVAILABLE_FOR_S: f64 = 60.0;
/// An entity whose requests failed this often is judged offline.
const ENTITY_FAILURES_OFFLINE: u32 = 2;
/// Neighbours listed in a prompt, and how far they may be.
const PROMPT_NEIGHBOURS: usize = 5;
const NEIGHBOUR_RADIUS_M: f32 = 1.5;
/// A far sighting is dropped once the camera is this close to it: the depth places it there.
const FAR_LEAD_REACHED_M: f32 = 2.0;
/// A far lead in the picture counts as looked at (and its boxes as missed) only this close:
/// farther, the detector boxes a thermos-sized thing now and then at best (the study's thermos
/// on a chair seat 8 m off gave no box over a whole scan, and many from 6 m).
const LEAD_LOOKED_AT_WITHIN_M: f32 = 6.0;
/// Measured from this near, an entity's size is known well enough to rule it out as a lead.
const SIZE_KNOWN_WITHIN_M: f32 = 2.5;
/// A request whose largest view box is smaller than this (of the image side: a 20 cm thermos
/// about 4 m away) shows a vision model too few pixels to tell a thermos from a steel bottle.
/// Its answer is a glimpse: it orders the search's leads (a far cup named a paper cup is
/// walked to last) but neither locks nor rules out, and it is asked quietly, without holding
/// the user. Three glimpses of a look-alike, each wrong half the time, would otherwise lock it
/// one search in eight.
const GLIMPSE_CROP_SIDE: f32 = 0.025;
/// Glimpse requests per entity, one at a time: enough to rank a far lead; the look from closer
/// decides.
const MAX_GLIMPSES: usize = 2;
/// A far lead (`sighting.rs`) is glimpsed once its boxes are this large (of the image side: a
/// 20 cm thermos about 5 m away, the simulated model's answers wrong about a third of the
/// time). In 42 of 48 of the study's searches the thermos was boxed this large from beyond the
/// depth's reach a median of 36 s before the depth placed it, while the search walked to
/// nearer look-alikes first (docs/study.md); smaller crops are closer to a coin toss.
const FAR_GLIMPSE_MIN_SIDE: f32 = 0.02;
/// The box a far lead's request gives hosts that show what is being checked: it has no
/// measured box, so this square round its point, from the floor up this high (where it stands
/// on the way up is not known).
const FAR_BOX_HALF_M: f32 = 0.1;
const FAR_BOX_HEIGHT_M: f32 = 1.2;
/// A locked box is this much larger than the entity's box (its measurement error).
const LOCK_MARGIN_M: f32 = 0.01;

/// What the surface under a confirmed target is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "name")]
pub enum Support {
    /// Named by the LLM or by an entity under it ("table").
    On(String),
    Floor,
    /// Only its height is known: base height above the floor, metres.
    Surface(f32),
    Unknown,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Confirmation {
    pub entity_id: u32,
    pub target: TargetBox,
    /// Whether the LLM took part (false: the user is told it is less certain).
    pub certain: bool,
    pub support: Support,
    /// The LLM's tactile description, when it gave one.
    pub report: Option<super::llm::ObjectReport>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum GroundEvent {
    LlmRequest(LlmRequest),
    LlmCancel {
        id: u64,
    },
    /// An entity might be the wanted object and is being checked. `quiet`: a look-alike was
    /// ruled out in its place (`ruled_out_here`), so this is most likely that one placed again,
    /// and the user is not told of it.
    Candidate {
        entity_id: u32,
        quiet: bool,
    },
    /// A checked candidate is something else (`label` as the LLM or detector named it);
    /// `quiet` as for [`GroundEvent::Candidate`]: the user was told already.
    Rejected {
        entity_id: u32,
        label: String,
        quiet: bool,
    },
    Confirmed(Confirmation),
    /// The LLM keeps failing: identification goes on without it.
    LlmUnavailable,
    /// An answer could not be used (invalid JSON, wrong fields): reported as a warning.
    LlmReplyInvalid {
        id: u64,
        problem: String,
    },
    /// The locked object is not where it was.
    TargetGone,
}

#[derive(Debug, Clone, PartialEq)]
struct Pending {
    id: u64,
    entity_id: u32,
    deadline_s: f64,
    /// Asked from crops too small to decide (`GLIMPSE_CROP_SIDE`).
    glimpse: bool,
    /// About a far lead (`entity_id` is the lead's id), always a glimpse.
    far: bool,
}

/// Counters for the snapshot and the evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundCounts {
    pub detection_sets: u64,
    pub boxes: u64,
    pub boxes_placed: u64,
    pub entities_created: u64,
    pub entities_forgotten: u64,
    pub llm_requests: u64,
    pub llm_replies: u64,
    pub llm_failures: u64,
    pub llm_late: u64,
    /// Boxes of the wanted kind the depth could not place, kept as far sightings.
    #[serde(default)]
    pub far_sightings: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EntitySnapshot {
    pub id: u32,
    pub label: String,
    pub score: f32,
    pub status: EntityStatus,
    pub min_m: [f32; 3],
    pub max_m: [f32; 3],
    pub hits: u32,
    pub views: usize,
    pub bins: usize,
    pub opinions: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundSnapshot {
    pub entities: Vec<EntitySnapshot>,
    pub llm_enabled: bool,
    pub llm_in_flight: usize,
    pub counts: GroundCounts,
}

#[derive(Debug, Default)]
pub struct GroundStage {
    entities: Vec<Entity>,
    next_entity_id: u32,
    wanted: Option<Wanted>,
    llm_enabled: bool,
    llm_unavailable_until_s: Option<f64>,
    consecutive_failures: u32,
    pending: Vec<Pending>,
    next_request_id: u64,
    /// Requests each entity got (for the cap).
    requests_sent: Vec<(u32, u32)>,
    lock_check: LockCheck,
    /// Boxes of what may be the wanted object that the depth could not place (`sighting.rs`).
    far: FarSightings,
    counts: GroundCounts,
    /// What became of each box of the last detection set (for the study's trace).
    box_fates: Vec<BoxFate>,
}

/// What one detector box went to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxFate {
    /// An entity took it (by overlap, or its placed centre lay inside the entity).
    Entity(u32),
    /// It started this entity.
    New(u32),
    /// Placed inside an entity another box of the frame had taken: neither.
    Inside(u32),
    /// The depth could not place it (a far sighting, if of the wanted kind).
    Unplaced,
    /// The frame's pose was missing or untrustworthy.
    NoPose,
}

impl GroundStage {
    pub fn set_llm_enabled(&mut self, enabled: bool) {
        self.llm_enabled = enabled;
        if enabled {
            self.llm_unavailable_until_s = None;
            self.consecutive_failures = 0;
        }
    }

    pub fn llm_enabled(&self) -> bool {
        self.llm_enabled
    }

    pub fn wanted(&self) -> Option<&Wanted> {
        self.wanted.as_ref()
    }

    pub fn entities(&self) -> &[Entity] {
        &self.entities
    }

    pub fn counts(&self) -> GroundCounts {
        self.counts
    }

    /// A new request from the user (or none: stopped). Candidates and verdicts about the old
    /// request no longer apply; requests in flight are cancelled.
    pub fn set_wanted(&mut self, wanted: Option<Wanted>) -> Vec<GroundEvent> {
        self.wanted = wanted;
        self.lock_check = LockCheck::default();
        for e in &mut self.entities {
            e.status = EntityStatus::Tracking;
            e.opinions.clear();
            e.glimpses.clear();
            e.llm_failures = 0;
            e.views.mark_all_unsent();
        }
        self.requests_sent.clear();
        self.far.clear();
        self.pending.drain(..).map(|p| GroundEvent::LlmCancel { id: p.id }).collect()
    }

    /// A target pinned by the host: the lock is watched the same way.
    pub fn on_pinned(&mut self) {
        self.lock_check = LockCheck::default();
    }

    /// The lock was released (target gone, stopped).
    pub fn release_lock(&mut self) {
        self.lock_check = LockCheck::default();
        for e in &mut self.entities {
            if e.status == EntityStatus::Target {
                e.status = EntityStatus::Rejected;
            }
        }
    }

    /// An id for an LLM request another stage makes (ids are unique across stages).
    pub fn allocate_request_id(&mut self) -> u64 {
        let id = self.next_request_id;
        self.next_request_id += 1;
        id
    }

    /// The best views of an entity (for another stage's LLM request).
    pub fn views_of(&self, entity_id: u32, k: usize) -> Vec<ViewRef> {
        let Some(e) = self.entities.iter().find(|e| e.id == entity_id) else {
            return Vec::new();
        };
        let mut views: Vec<&View> = e.views.all().collect();
        views.sort_by(|a, b| b.quality.total_cmp(&a.quality).then(b.frame_timestamp_s.total_cmp(&a.frame_timestamp_s)));
        views.into_iter().take(k).map(ViewRef::from).collect()
    }

    /// The entity that is the locked object as seen now: the locked entity itself when it is
    /// still tracked, else (a pinned target) the nearest recently seen entity within
    /// `radius_m` of the box centre whose label could be the wanted object. Its box carries the
    /// tracking drift the user's pose carries, which a box fixed long ago does not.
    pub fn current_box_of_target(&self, target: &TargetBox, locked_entity: Option<u32>, now_s: f64, radius_m: f32) -> Option<(u32, Vec3, Vec3)> {
        const RECENT_S: f64 = 1.0;
        let recent = |e: &&Entity| now_s - e.last_seen_s <= RECENT_S && e.hits >= MIN_CANDIDATE_HITS;
        if let Some(id) = locked_entity {
            return self.entities.iter().filter(recent).find(|e| e.id == id).map(|e| (e.id, e.min_m(), e.max_m()));
        }
        let wanted = self.wanted.as_ref()?;
        let c = target.centre_m();
        self.entities
            .iter()
            .filter(recent)
            .filter(|e| e.centre_m.distance(c) <= radius_m)
            .filter(|e| fuse(e, false).iter().take(2).any(|f| wanted.matches(&f.key) >= Match::Proxy))
            .min_by(|a, b| a.centre_m.distance(c).total_cmp(&b.centre_m.distance(c)))
            .map(|e| (e.id, e.min_m(), e.max_m()))
    }

    /// The earliest LLM deadline.
    pub fn next_deadline_s(&self) -> Option<f64> {
        self.pending.iter().map(|p| p.deadline_s).min_by(f64::total_cmp)
    }

    /// One set of detector boxes. `locked` tells whether a target is locked (then no new
    /// candidates are sought, but entities are still tracked for "what is around me").
    pub fn on_detections(&mut self, t_s: f64, dets: &Detections, frames: &crate::frames::FrameStore, floor_y_m: Option<f32>, locked: bool) -> Vec<GroundEvent> {
        self.counts.detection_sets += 1;
        self.counts.boxes += dets.items.len() as u64;
        let mut events = Vec::new();
        // (Refilled in place: this runs on every detection set.)
        self.box_fates.clear();
        self.box_fates.resize(dets.items.len(), BoxFate::NoPose);
        let Some(frame) = frames.pose_at(dets.frame_timestamp_s, POSE_MATCH_S) else {
            return events;
        };
        if frame.tracking != TrackingState::Normal {
            return events; // a box placed with an untrustworthy pose would put the object elsewhere
        }
        let depth = frames.depth_at(dets.frame_timestamp_s, DEPTH_MATCH_S);
        let angular_speed = frames.angular_speed_at(dets.frame_timestamp_s);
        let camera_from_world = frame.world_from_camera.to_affine().inverse();
        let camera_m = frame.world_from_camera.translation();

        let measured: Vec<Option<BoxMeasurement>> = dets.items.iter().map(|d| depth.and_then(|f| measure_box(f, d.box_norm))).collect();
        self.counts.boxes_placed += measured.iter().filter(|m| m.is_some()).count() as u64;
        let projected: Vec<_> = self.entities.iter().map(|e| project_box(&camera_from_world, frame, e.min_m(), e.max_m())).collect();
        let scores: Vec<Vec<(usize, f32)>> = dets
            .items
            .iter()
            .zip(&measured)
            .map(|(d, m)| projected.iter().enumerate().filter_map(|(i, p)| p.as_ref().and_then(|p| match_score(d, p, m.as_ref())).map(|s| (i, s))).collect())
            .collect();
        let pairs = assign(&scores, self.entities.len());
        let mut matched_entity = vec![false; self.entities.len()];
        let mut matched_det = vec![None; dets.items.len()];
        for (d, e) in &pairs {
            matched_entity[*e] = true;
            matched_det[*d] = Some(*e);
        }
        // Unmatched boxes: the same object as an entity whose projection missed (its box was
        // off), or a new entity.
        let mut new_entities = Vec::new();
        // Entities whose box has grown over two objects, seen apart in this frame.
        let mut over_two = Vec::new();
        for (d, m) in measured.iter().enumerate() {
            if matched_det[d].is_some() {
                continue;
            }
            let Some(m) = m else { continue };
            let (width_m, _) = m.size_m();
            if let Some(e) = self.entities.iter().position(|e| e.contains(m.centre_m, SAME_OBJECT_MARGIN_M) && footprints_compatible(e.size_m().0, width_m)) {
                if !matched_entity[e] {
                    matched_entity[e] = true;
                    matched_det[d] = Some(e);
                    continue;
                }
                // Another box of this frame took the entity. The detector boxes one object
                // once, or twice under two labels with boxes that overlap: a box apart from
                // that one is a second object that the entity's box has grown over. Dropped,
                // the study's thermos 0.28 m from a steel water bottle on a sofa seat was never
                // an entity: its boxes fell inside the bottle's, ruled out (docs/study.md).
                let taken_by = matched_det.iter().position(|m| *m == Some(e));
                let duplicate = taken_by.and_then(|t| dets.items.get(t)).is_none_or(|t| iou(dets.items[d].box_norm, t.box_norm) >= DUPLICATE_BOX_IOU);
                if duplicate {
                    if let (Some(fate), Some(entity)) = (self.box_fates.get_mut(d), self.entities.get(e)) {
                        *fate = BoxFate::Inside(entity.id);
                    }
                    continue;
                }
                over_two.push(e);
            }
            new_entities.push(d);
        }
        for (d, e) in matched_det.iter().enumerate() {
            let Some(e) = *e else { continue };
            let det = &dets.items[d];
            let entity = &mut self.entities[e];
            // A box cut by the image border measures part of the object: it confirms the
            // entity is there but does not reshape it (close up, a bottle's base is below the
            // picture and its top alone would make it a cap).
            match &measured[d] {
                Some(m) if m.truncated => entity.seen_cut = true,
                // Grown over two objects: it keeps the box of the one that took it, or the
                // other's entity, inside it, is taken for the same object placed twice
                // (`contradicted_in_place`) and neither is locked.
                Some(m) if over_two.contains(&e) => entity.restart_measurements(m),
                Some(m) => entity.add_measurement(m),
                None => {}
            }
            let view = make_view(dets.frame_timestamp_s, det, measured[d].as_ref(), entity.centre_m, camera_m, angular_speed);
            entity.observe(t_s, &label_key(&det.label), det.score, measured[d].map(|m| m.range_m), view);
        }
        for (d, fate) in self.box_fates.iter_mut().enumerate() {
            match (matched_det[d].and_then(|e| self.entities.get(e)), &measured[d]) {
                (Some(e), _) => *fate = BoxFate::Entity(e.id),
                (None, None) => *fate = BoxFate::Unplaced,
                (None, Some(_)) => {}
            }
        }
        self.far_sightings(t_s, dets, frame, &camera_from_world, angular_speed, &measured, &matched_det);
        // A request about a lead that is gone would order nothing and holds a slot in flight.
        let dropped = self.far.take_dropped();
        if !dropped.is_empty() {
            events.extend(self.cancel_where(|p| p.far && dropped.contains(&p.entity_id)));
        }
        for d in new_entities {
            let (Some(m), det) = (&measured[d], &dets.items[d]) else {
                continue;
            };
            let id = self.next_entity_id;
            self.next_entity_id = self.next_entity_id.wrapping_add(1);
            if let Some(fate) = self.box_fates.get_mut(d) {
                *fate = BoxFate::New(id);
            }
            let mut entity = Entity::new(id, t_s, m);
            let view = make_view(dets.frame_timestamp_s, det, Some(m), entity.centre_m, camera_m, angular_speed);
            entity.observe(t_s, &label_key(&det.label), det.score, Some(m.range_m), view);
            self.entities.push(entity);
            self.counts.entities_created += 1;
        }
        self.count_misses(&matched_entity, &projected, depth);
        events.extend(self.forget());
        if !locked {
            events.extend(self.evaluate(t_s, floor_y_m));
        }
        events
    }

    /// Boxes no entity took and the depth could not place, of a class that is or stands in for
    /// the wanted object: far sightings, to walk toward (`sighting.rs`).
    fn far_sightings(&mut self, t_s: f64, dets: &Detections, frame: &CameraFrame, camera_from_world: &glam::Affine3A, angular_speed: f32, measured: &[Option<BoxMeasurement>], matched: &[Option<usize>]) {
        let Some(wanted) = self.wanted.as_ref() else {
            return;
        };
        let camera_m = frame.world_from_camera.translation();
        let in_view = |lead_m: Vec2| lead_in_view(camera_from_world, &frame.intrinsics, camera_m.y, lead_m);
        self.far.prune(t_s, Vec2::new(camera_m.x, camera_m.z), FAR_LEAD_REACHED_M, in_view);
        // Entities of the wanted kind (or its stand-ins): the ones that may account for a lead.
        let of_kind = |e: &Entity| e.labels.iter().any(|l| wanted.matches(&l.key) >= Match::Proxy);
        // Placed objects of that kind are judged as entities; a lead toward one of them adds
        // nothing. (Skipped without leads: this runs every detector frame.)
        if !self.far.leads().is_empty() {
            let placed: Vec<(u32, Vec2)> = self
                .entities
                .iter()
                .filter(|e| e.hits >= MIN_CANDIDATE_HITS && of_kind(e))
                .map(|e| (e.id, Vec2::new(e.centre_m.x, e.centre_m.z)))
                .collect();
            self.far.covered_by(&placed);
        }
        let rays: Vec<_> = dets
            .items
            .iter()
            .enumerate()
            .filter(|(d, det)| {
                !matched.get(*d).is_some_and(|m| m.is_some())
                    && !measured.get(*d).is_some_and(|m| m.is_some())
                    && wanted.matches(&label_key(&det.label)) >= Match::Proxy
            })
            .filter_map(|(_, det)| {
                let ray = ray_of(det, &frame.world_from_camera, &frame.intrinsics, wanted, t_s)?;
                let guess = ray.guess_m();
                let view = make_view(dets.frame_timestamp_s, det, None, Vec3::new(guess.x, camera_m.y, guess.y), camera_m, angular_speed);
                Some((ray, view))
            })
            .collect();
        if rays.is_empty() {
            return;
        }
        // The entities this frame's boxes went to that could cover a lead: each is another
        // object than a far box's.
        let seen_now: Vec<u32> = matched.iter().flatten().filter_map(|i| self.entities.get(*i)).filter(|e| of_kind(e)).map(|e| e.id).collect();
        for (ray, view) in rays {
            // Leads take their ids from the entities' count: a request names one thing.
            if self.far.add(ray, view, &seen_now, self.next_entity_id) {
                self.next_entity_id = self.next_entity_id.wrapping_add(1);
            }
            self.counts.far_sightings += 1;
        }
    }

    /// Entities that should have been seen and were not.
    fn count_misses(&mut self, matched: &[bool], projected: &[Option<super::associate::Projected>], depth: Option<&CameraFrame>) {
        let Some(depth) = depth else { return };
        for (i, p) in projected.iter().enumerate() {
            let (Some(p), false) = (p, matched.get(i).copied().unwrap_or(true)) else {
                continue;
            };
            if !p.fully_in_view || p.range_m > MISS_RANGE_M {
                continue;
            }
            // Unoccluded: the depth at the box centre reaches the entity.
            let c = [(p.box_norm[0] + p.box_norm[2]) * 0.5, (p.box_norm[1] + p.box_norm[3]) * 0.5];
            let Some(d) = crate::reach::hand::median_depth_3x3(depth, glam::Vec2::from(c)) else {
                continue;
            };
            if let Some(e) = self.entities.get_mut(i) {
                if d + 0.15 >= p.range_m - e.half_m.max_element() {
                    e.misses += 1;
                }
            }
        }
    }

    fn forget(&mut self) -> Vec<GroundEvent> {
        let mut gone: Vec<u32> =
            self.entities.iter().filter(|e| e.status != EntityStatus::Target && e.misses > MISS_ALLOWANCE + 2 * e.hits).map(|e| e.id).collect();
        if self.entities.len() > MAX_ENTITIES {
            let mut by_weakness: Vec<&Entity> = self.entities.iter().filter(|e| e.status != EntityStatus::Target).collect();
            by_weakness.sort_by(|a, b| a.hits.cmp(&b.hits).then(a.last_seen_s.total_cmp(&b.last_seen_s)).then(a.id.cmp(&b.id)));
            gone.extend(by_weakness.iter().take(self.entities.len() - MAX_ENTITIES).map(|e| e.id));
        }
        if gone.is_empty() {
            return Vec::new();
        }
        self.entities.retain(|e| !gone.contains(&e.id));
        self.requests_sent.retain(|(id, _)| !gone.contains(id));
        self.counts.entities_forgotten += gone.len() as u64;
        self.cancel_where(|p| !p.far && gone.contains(&p.entity_id))
    }

    fn llm_active(&self, t_s: f64) -> bool {
        self.llm_enabled && self.llm_unavailable_until_s.is_none_or(|until| t_s >= until)
    }

    /// Candidates, requests and the gate.
    fn evaluate(&mut self, t_s: f64, floor_y_m: Option<f32>) -> Vec<GroundEvent> {
        let mut events = Vec::new();
        let Some(wanted) = self.wanted.clone() else {
            return events;
        };
        let llm = self.llm_active(t_s);
        // Most promising first, so the in-flight cap goes to them.
        // The local fusion of each entity, computed once per detector frame: it orders the
        // entities and judges each (only statuses change below, which it does not read).
        let mut order: Vec<(usize, Vec<super::vote::Fused>)> = self.entities.iter().enumerate().map(|(i, e)| (i, fuse(e, false))).collect();
        let best = |f: &[super::vote::Fused]| f.first().map_or(0.0, |f| f.score);
        order.sort_by(|a, b| best(&b.1).total_cmp(&best(&a.1)).then(a.0.cmp(&b.0)));
        for (i, local) in order {
            let e = &self.entities[i];
            if matches!(e.status, EntityStatus::Rejected | EntityStatus::Target) || e.hits < MIN_CANDIDATE_HITS {
                continue;
            }
            let level = detector_level(&local, &wanted);
            let (width, height) = e.size_m();
            let size_ok = size_plausible(e, &wanted);
            // Measured from afar, a thermos may look half its height: still a lead (`placed_leads`),
            // so the LLM is asked about it too, though only for a glimpse.
            let size_unknown = llm && e.closest_m > SIZE_KNOWN_WITHIN_M;
            if level == Match::None || !size_ok && !size_unknown {
                if e.status == EntityStatus::Candidate && !self.pending.iter().any(|p| p.entity_id == e.id) {
                    self.entities[i].status = EntityStatus::Tracking;
                }
                continue;
            }
            let offline = !llm || e.llm_failures >= ENTITY_FAILURES_OFFLINE && e.opinions.is_empty();
            let Some(best) = local.first() else { continue };
            if offline {
                let passes = e.hits >= OFFLINE_MIN_HITS
                    && e.last_seen_s - e.first_seen_s >= OFFLINE_MIN_SPAN_S
                    && best.score >= OFFLINE_GATE
                    && wanted.matches(&best.key) >= Match::Proxy
                    && wanted.size_fits(width, height, OFFLINE_SIZE_SLACK);
                if passes {
                    events.push(self.confirm(i, &wanted, false, floor_y_m));
                    return events;
                }
                continue;
            }
            let clear_next = e.views.unsent_box_side(VIEWS_PER_REQUEST).is_none_or(|side| side >= GLIMPSE_CROP_SIDE);
            if !size_ok || !clear_next && e.opinions.is_empty() {
                // Only glimpsed so far: nothing is decided from here, and the user hears nothing of it.
                events.extend(self.maybe_glimpse(i, t_s, &wanted, floor_y_m));
                continue;
            }
            if e.status != EntityStatus::Candidate {
                let entity_id = e.id;
                let quiet = self.ruled_out_here(e);
                self.entities[i].status = EntityStatus::Candidate;
                events.push(GroundEvent::Candidate { entity_id, quiet });
            }
            if self.entities[i].opinions.len() >= OPINIONS_NEEDED {
                let fused = fuse(&self.entities[i], true);
                let Some(top) = fused.first() else { continue };
                let margin = top.score - fused.get(1).map_or(0.0, |f| f.score);
                let agree = self.entities[i].opinions.iter().filter(|o| wanted.matches(&o.key) == Match::Exact).count();
                let dissent = self.entities[i].opinions.len() - agree;
                let gate = top.score >= LLM_GATE && margin >= GATE_MARGIN;
                let is_wanted = wanted.matches(&top.key) == Match::Exact;
                if gate && is_wanted && agree >= dissent + CONFIRM_VOTE_MARGIN && !self.contradicted_in_place(i, &wanted) {
                    events.push(self.confirm(i, &wanted, true, floor_y_m));
                    return events;
                }
                if gate && !is_wanted && dissent >= agree + REJECT_VOTE_MARGIN {
                    let label = self.entities[i].opinions.iter().find(|o| o.key == top.key).map_or(top.key.clone(), |o| o.report.label.clone());
                    let quiet = self.ruled_out_here(&self.entities[i]);
                    self.entities[i].status = EntityStatus::Rejected;
                    events.push(GroundEvent::Rejected { entity_id: self.entities[i].id, label, quiet });
                    let id = self.entities[i].id;
                    events.extend(self.cancel_for(id));
                    continue;
                }
                // Undecided with every request used: this entity stays unconfirmed (the search
                // goes on; a new request starts over).
            }
            if clear_next {
                events.extend(self.maybe_request(i, t_s, &wanted, floor_y_m));
            }
        }
        if llm {
            events.extend(self.far_glimpses(t_s, &wanted, floor_y_m));
        }
        events
    }

    /// Ask about the far leads whose boxes are large enough for a guess (`FAR_GLIMPSE_MIN_SIDE`),
    /// one request in flight each, `MAX_GLIMPSES` requests each (a failed one counts: new
    /// views would not mend the host): a glimpse, as for an entity seen only small, quiet and
    /// deciding nothing; its answers order the leads (`leads`).
    fn far_glimpses(&mut self, t_s: f64, wanted: &Wanted, floor_y_m: Option<f32>) -> Vec<GroundEvent> {
        // (This runs on every detection set: no sorting of the leads while no request can go.)
        if self.pending.len() >= MAX_IN_FLIGHT || self.far.leads().is_empty() {
            return Vec::new();
        }
        let ready: Vec<u32> = self
            .far
            .agreed_leads()
            .into_iter()
            .filter(|l| l.asked() < MAX_GLIMPSES && l.unsent_box_side(VIEWS_PER_REQUEST).is_some_and(|side| side >= FAR_GLIMPSE_MIN_SIDE))
            .map(|l| l.id)
            .collect();
        let mut events = Vec::new();
        for id in ready {
            if self.pending.len() >= MAX_IN_FLIGHT {
                break;
            }
            if self.pending.iter().any(|p| p.far && p.entity_id == id) {
                continue;
            }
            let Some(lead) = self.far.lead_mut(id) else { continue };
            let views = lead.views_for_request(VIEWS_PER_REQUEST);
            let (system, prompt) = far_prompt(id, lead.hits, lead.range_m(), Some(wanted), &views);
            // Before the floor is found it starts at y = 0, the phone's height at the start: the
            // box is for display, and a model asked sees the views.
            let (floor_m, p, half) = (floor_y_m.unwrap_or(0.0), lead.point_m, FAR_BOX_HALF_M);
            let box_m = ([p.x - half, floor_m, p.y - half], [p.x + half, floor_m + FAR_BOX_HEIGHT_M, p.y + half]);
            let asked = Pending { id: 0, entity_id: id, deadline_s: t_s + LLM_DEADLINE_S, glimpse: true, far: true };
            events.push(self.identify_request(asked, box_m, system, prompt, &views));
        }
        events
    }

    /// Whether another entity in the same place (its box overlaps this one's, a footprint of the
    /// same size) was named something else by the LLM: the same physical object placed twice,
    /// once from a box that was really of something behind it. Which is which is not known, so
    /// neither is locked; the object's own entity, seen from where it is, will be.
    fn contradicted_in_place(&self, i: usize, wanted: &Wanted) -> bool {
        let e = &self.entities[i];
        self.entities.iter().enumerate().any(|(j, other)| {
            j != i
                && overlap_3d(e, other) >= SAME_PLACE_OVERLAP
                && footprints_compatible(e.size_m().0, other.size_m().0)
                && other.opinions.iter().any(|o| wanted.matches(&o.key) != Match::Exact)
        })
    }

    /// Whether a look-alike was ruled out where `e` is (see [`RULED_OUT_HERE_M`]).
    fn ruled_out_here(&self, e: &Entity) -> bool {
        let at = Vec2::new(e.centre_m.x, e.centre_m.z);
        self.entities.iter().any(|o| {
            o.id != e.id
                && o.status == EntityStatus::Rejected
                && Vec2::new(o.centre_m.x, o.centre_m.z).distance(at) <= RULED_OUT_HERE_M
                && (o.centre_m.y - e.centre_m.y).abs() <= RULED_OUT_HERE_DY_M
                && footprints_compatible(e.size_m().0, o.size_m().0)
        })
    }

    /// Send the requests a candidate still needs, if views and the in-flight cap allow.
    fn maybe_request(&mut self, i: usize, t_s: f64, wanted: &Wanted, floor_y_m: Option<f32>) -> Vec<GroundEvent> {
        let mut events = Vec::new();
        let id = self.entities[i].id;
        loop {
            let e = &self.entities[i];
            let in_flight = self.pending.iter().filter(|p| p.entity_id == id && !p.glimpse).count();
            let sent = self.requests_sent.iter().find(|(eid, _)| *eid == id).map_or(0, |(_, n)| *n);
            let wanted_total = OPINIONS_NEEDED.max(e.opinions.len() + 1);
            let enough = e.opinions.len() + in_flight >= wanted_total;
            if enough || sent >= MAX_REQUESTS_PER_ENTITY || self.pending.len() >= MAX_IN_FLIGHT {
                return events;
            }
            if !views_ready(e, t_s, sent == 0) {
                return events;
            }
            match self.requests_sent.iter_mut().find(|(eid, _)| *eid == id) {
                Some((_, n)) => *n += 1,
                None => self.requests_sent.push((id, 1)),
            }
            events.push(self.send_request(i, t_s, wanted, floor_y_m, false));
        }
    }

    /// Ask about an entity seen only small, if it has views and no glimpse is in flight for it:
    /// the answer orders the leads (`leads`).
    fn maybe_glimpse(&mut self, i: usize, t_s: f64, wanted: &Wanted, floor_y_m: Option<f32>) -> Option<GroundEvent> {
        let e = &self.entities[i];
        let in_flight = self.pending.iter().any(|p| p.entity_id == e.id && p.glimpse);
        if in_flight || e.glimpses.len() >= MAX_GLIMPSES || self.pending.len() >= MAX_IN_FLIGHT {
            return None;
        }
        // Each glimpse waits for views as a first request does.
        if !views_ready(e, t_s, true) {
            return None;
        }
        Some(self.send_request(i, t_s, wanted, floor_y_m, true))
    }

    /// An identification request about entity `i` from its best unsent views.
    fn send_request(&mut self, i: usize, t_s: f64, wanted: &Wanted, floor_y_m: Option<f32>, glimpse: bool) -> GroundEvent {
        let neighbours = self.neighbours(i);
        let e = &mut self.entities[i];
        let views = e.views.take_unsent(VIEWS_PER_REQUEST);
        let (system, prompt) = identify_prompt(e, Some(wanted), floor_y_m, &neighbours, &views);
        let asked = Pending { id: 0, entity_id: e.id, deadline_s: t_s + LLM_DEADLINE_S, glimpse, far: false };
        let box_m = (e.min_m().to_array(), e.max_m().to_array());
        self.identify_request(asked, box_m, system, prompt, &views)
    }

    /// An identification request as `asked` says (its id is given here), awaited until it is
    /// answered, fails or times out.
    fn identify_request(&mut self, asked: Pending, (min_m, max_m): ([f32; 3], [f32; 3]), system: String, prompt: String, views: &[View]) -> GroundEvent {
        let request_id = self.next_request_id;
        self.next_request_id += 1;
        let entity_id = asked.entity_id;
        self.pending.push(Pending { id: request_id, ..asked });
        self.counts.llm_requests += 1;
        GroundEvent::LlmRequest(LlmRequest {
            id: request_id,
            entity_id,
            entity_min_m: min_m,
            entity_max_m: max_m,
            purpose: LlmPurpose::Identify,
            schema_name: OBJECT_SCHEMA_NAME.to_string(),
            system,
            prompt,
            views: views.iter().map(ViewRef::from).collect(),
            timeout_s: LLM_ATTEMPT_TIMEOUT_S,
        })
    }

    fn neighbours(&self, i: usize) -> Vec<Neighbour> {
        let c = self.entities[i].centre_m;
        let mut n: Vec<Neighbour> = self
            .entities
            .iter()
            .enumerate()
            .filter(|(j, e)| *j != i && e.hits >= MIN_CANDIDATE_HITS && e.centre_m.distance(c) <= NEIGHBOUR_RADIUS_M)
            .map(|(_, e)| Neighbour { label: display_label(e), distance_m: e.centre_m.distance(c) })
            .collect();
        n.sort_by(|a, b| a.distance_m.total_cmp(&b.distance_m).then(a.label.cmp(&b.label)));
        n.truncate(PROMPT_NEIGHBOURS);
        n
    }

    fn cancel_for(&mut self, entity_id: u32) -> Vec<GroundEvent> {
        self.cancel_where(|p| !p.far && p.entity_id == entity_id)
    }

    /// Cancels the pending requests `gone` says, at the host too.
    fn cancel_where(&mut self, gone: impl Fn(&Pending) -> bool) -> Vec<GroundEvent> {
        let mut events = Vec::new();
        self.pending.retain(|p| {
            let keep = !gone(p);
            if !keep {
                events.push(GroundEvent::LlmCancel { id: p.id });
            }
            keep
        });
        events
    }

    fn confirm(&mut self, i: usize, wanted: &Wanted, certain: bool, floor_y_m: Option<f32>) -> GroundEvent {
        let support = self.support_of(i, floor_y_m);
        let e = &mut self.entities[i];
        e.status = EntityStatus::Target;
        let report =
            e.opinions.iter().filter(|o| wanted.matches(&o.key) == Match::Exact).max_by(|a, b| a.confidence.total_cmp(&b.confidence)).map(|o| o.report.clone());
        let margin = Vec3::splat(LOCK_MARGIN_M);
        let target = TargetBox { label: wanted.spoken.clone(), min_m: (e.min_m() - margin).to_array(), max_m: (e.max_m() + margin).to_array() };
        self.lock_check = LockCheck::default();
        GroundEvent::Confirmed(Confirmation { entity_id: e.id, target, certain, support, report })
    }

    /// What the entity stands on: the LLM's word, an entity right under it, the floor, or its height.
    fn support_of(&self, i: usize, floor_y_m: Option<f32>) -> Support {
        let e = &self.entities[i];
        let said = e.opinions.iter().map(|o| o.report.sits_on.trim()).find(|s| !s.is_empty());
        if let Some(s) = said {
            let s = s.to_lowercase();
            return if matches!(s.as_str(), "floor" | "the floor" | "ground" | "地上" | "地板") { Support::Floor } else { Support::On(s) };
        }
        let base = e.min_m();
        let under = self.entities.iter().filter(|o| o.id != e.id && o.hits >= MIN_CANDIDATE_HITS).find(|o| {
            let top = o.max_m().y;
            (base.y - top).abs() < 0.08 && o.contains(Vec3::new(e.centre_m.x, o.centre_m.y, e.centre_m.z), 0.02)
        });
        if let Some(o) = under {
            return Support::On(display_label(o));
        }
        match floor_y_m {
            Some(f) if base.y - f < 0.10 => Support::Floor,
            Some(f) => Support::Surface(base.y - f),
            None => Support::Unknown,
        }
    }

    /// An answer arrived. Answers to requests no longer pending (cancelled, timed out, for an
    /// entity that is gone) are dropped.
    pub fn on_llm_reply(&mut self, t_s: f64, reply: &LlmReply, floor_y_m: Option<f32>, locked: bool) -> Vec<GroundEvent> {
        let Some(at) = self.pending.iter().position(|p| p.id == reply.id) else {
            self.counts.llm_late += 1;
            return Vec::new();
        };
        let p = self.pending.remove(at);
        let mut events = Vec::new();
        match parse_report(&reply.text) {
            Ok(report) => {
                self.counts.llm_replies += 1;
                self.consecutive_failures = 0;
                self.llm_unavailable_until_s = None;
                if p.far {
                    if let Some(lead) = self.far.lead_mut(p.entity_id) {
                        lead.glimpses.push(label_key(&report.label));
                    }
                } else if let Some(e) = self.entities.iter_mut().find(|e| e.id == p.entity_id) {
                    let opinion = Opinion { key: label_key(&report.label), confidence: report.confidence, report };
                    if p.glimpse { e.glimpses.push(opinion) } else { e.opinions.push(opinion) }
                }
            }
            Err(err) => {
                events.push(GroundEvent::LlmReplyInvalid { id: reply.id, problem: err.to_string() });
                events.extend(self.failed(t_s, p.entity_id));
            }
        }
        if !locked {
            events.extend(self.evaluate(t_s, floor_y_m));
        }
        events
    }

    pub fn on_llm_error(&mut self, t_s: f64, err: &LlmError, floor_y_m: Option<f32>, locked: bool) -> Vec<GroundEvent> {
        let Some(at) = self.pending.iter().position(|p| p.id == err.id) else {
            self.counts.llm_late += 1;
            return Vec::new();
        };
        let p = self.pending.remove(at);
        let mut events = Vec::new();
        if err.kind == LlmErrorKind::Disabled {
            // The host has no LLM configured: stop asking until it says otherwise.
            self.llm_enabled = false;
            events.extend(self.pending.drain(..).map(|p| GroundEvent::LlmCancel { id: p.id }));
            events.push(GroundEvent::LlmUnavailable);
        } else {
            events.extend(self.failed(t_s, p.entity_id));
        }
        if !locked {
            events.extend(self.evaluate(t_s, floor_y_m));
        }
        events
    }

    fn failed(&mut self, t_s: f64, entity_id: u32) -> Vec<GroundEvent> {
        self.counts.llm_failures += 1;
        self.consecutive_failures += 1;
        if let Some(e) = self.entities.iter_mut().find(|e| e.id == entity_id) {
            e.llm_failures += 1;
        }
        if self.consecutive_failures >= FAILURES_UNAVAILABLE && self.llm_unavailable_until_s.is_none_or(|u| t_s >= u) {
            self.llm_unavailable_until_s = Some(t_s + UNAVAILABLE_FOR_S);
            return vec![GroundEvent::LlmUnavailable];
        }
        Vec::new()
    }

    /// LLM deadlines: a request unanswered by its deadline failed (and is cancelled at the host).
    pub fn on_timeout(&mut self, t_s: f64, floor_y_m: Option<f32>, locked: bool) -> Vec<GroundEvent> {
        let expired: Vec<Pending> = self.pending.iter().filter(|p| p.deadline_s <= t_s).cloned().collect();
        if expired.is_empty() {
            return Vec::new();
        }
        self.pending.retain(|p| p.deadline_s > t_s);
        let mut events = Vec::new();
        for p in expired {
            events.push(GroundEvent::LlmCancel { id: p.id });
            events.extend(self.failed(t_s, p.entity_id));
        }
        if !locked {
            events.extend(self.evaluate(t_s, floor_y_m));
        }
        events
    }

    /// A depth frame while a target is locked: does the depth camera still see it?
    pub fn check_lock(&mut self, t_s: f64, frame: &CameraFrame, target: &TargetBox) -> Option<GroundEvent> {
        if frame.tracking != TrackingState::Normal {
            return None;
        }
        let evidence = judge(frame, Vec3::from_array(target.min_m), Vec3::from_array(target.max_m));
        if self.lock_check.add(t_s, evidence) {
            self.lock_check = LockCheck::default();
            // The entity is gone too: it would otherwise be matched again where nothing is.
            let centre = target.centre_m();
            self.entities.retain(|e| !(e.status == EntityStatus::Target || e.contains(centre, 0.0)));
            return Some(GroundEvent::TargetGone);
        }
        None
    }

    /// Whether a candidate is being checked (an LLM request in flight, glimpses aside: they
    /// decide nothing): the user should stay and keep looking, not walk off. A candidate waiting for views it may never get from here
    /// does not hold the user (walking on gives it new ones).
    pub fn checking(&self) -> bool {
        self.pending.iter().any(|p| !p.glimpse)
    }

    /// Where the wanted thing may be (world x, z), nearest first, farther than `min_range_m`
    /// from `position_m`: entities whose two best detector labels name it or a class that
    /// stands in for it, not ruled out, and far sightings a few boxes agree on (`sighting.rs`),
    /// which the depth has not placed yet. Walking closer lets the detector, the depth and the
    /// LLM look properly at what was only glimpsed from afar.
    ///
    /// Nearest first, not most seen first: every lead is a cup-like thing only the LLM can tell
    /// apart, and the look-alike seen most is the one nearest the user's past scans (the study
    /// walked back to a mug for a minute while the thermos was a far sighting). An entity seen
    /// close enough to know its size, and of a size the wanted thing cannot have, is no lead;
    /// one the LLM has answered against so far comes after every other, and one it has named
    /// the wanted thing but that is not locked (another entity in its place was named something
    /// else, see `contradicted_in_place`) before every other: a look from closer tells the two
    /// apart. A far sighting ranks by its glimpses the same way (`far_glimpses`).
    pub fn leads(&self, position_m: Vec2, min_range_m: f32) -> Vec<Vec2> {
        let Some(wanted) = self.wanted.as_ref() else {
            return Vec::new();
        };
        // (rank: 0 named the wanted thing, 1 unanswered or undecided, 2 answered against;
        // distance; where)
        let mut list: Vec<(u8, f32, Vec2)> = self
            .placed_leads()
            .into_iter()
            .map(|e| {
                let at = Vec2::new(e.centre_m.x, e.centre_m.z);
                (llm_rank(e, wanted), at.distance(position_m), at)
            })
            .collect();
        list.extend(self.far.agreed_leads().into_iter().map(|l| (far_rank(l, wanted), l.point_m.distance(position_m), l.point_m)));
        list.retain(|(_, d, _)| *d >= min_range_m);
        list.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        list.into_iter().map(|(_, _, at)| at).collect()
    }

    /// A placed lead the LLM has named the wanted thing more often than anything else, still
    /// undecided, with no request about it in flight, farther than `beyond_m` from
    /// `position_m` and within `within_m`: where to take a closer look (world x, z), the nearest
    /// first. The vote needs more answers than the views it had (a thermos on a chair seat,
    /// seen twice past the backrest, named twice), and the search, which leaves leads this
    /// close to the scan, walked on and lost it for a minute and a half (docs/study.md).
    pub fn named_undecided(&self, position_m: Vec2, beyond_m: f32, within_m: f32) -> Option<Vec2> {
        let wanted = self.wanted.as_ref()?;
        self.placed_leads()
            .into_iter()
            .filter(|e| !self.pending.iter().any(|p| p.entity_id == e.id && !p.glimpse))
            .filter(|e| llm_rank(e, wanted) == 0)
            .map(|e| Vec2::new(e.centre_m.x, e.centre_m.z))
            .filter(|at| (beyond_m..=within_m).contains(&at.distance(position_m)))
            .min_by(|a, b| a.distance(position_m).total_cmp(&b.distance(position_m)))
    }

    /// A far sighting the LLM has named the wanted thing more often than anything else
    /// (`far_glimpses`), farther than `beyond_m` from `position_m` and not among `skip` (ids):
    /// its id and where (world x, z), the nearest first. The search heads there at once
    /// (`Explorer::toward_named`). Checked on every frame of a search leg: no allocation.
    pub fn named_far_lead(&self, position_m: Vec2, beyond_m: f32, skip: &[u32]) -> Option<(u32, Vec2)> {
        let wanted = self.wanted.as_ref()?;
        self.far
            .agreed_unordered()
            .filter(|l| !skip.contains(&l.id) && far_rank(l, wanted) == 0)
            .map(|l| (l.id, l.point_m, l.point_m.distance(position_m)))
            .filter(|(_, _, d)| *d > beyond_m)
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(id, at, _)| (id, at))
    }

    /// The entities among [`Self::leads`]: what may be the wanted thing and is not ruled out.
    pub fn placed_leads(&self) -> Vec<&Entity> {
        let Some(wanted) = self.wanted.as_ref() else {
            return Vec::new();
        };
        self.entities
            .iter()
            .filter(|e| !matches!(e.status, EntityStatus::Rejected | EntityStatus::Target))
            // As a far sighting needs a few boxes to agree: one box may be the detector's false
            // positive, and the study walked toward single boxes seen a minute before.
            .filter(|e| e.hits >= MIN_CANDIDATE_HITS)
            .filter(|e| detector_level(&fuse(e, false), wanted) >= Match::Proxy)
            .filter(|e| wanted.size_fits_cut(e.size_m().0, 0.0, SIZE_SLACK))
            .filter(|e| e.closest_m > SIZE_KNOWN_WITHIN_M || size_plausible(e, wanted))
            // Most likely a look-alike ruled out already, placed again: the LLM is asked about
            // it as about any other, but it is not walked to unless an answer names it the
            // wanted thing.
            .filter(|e| !self.ruled_out_here(e) || e.opinions.iter().chain(&e.glimpses).any(|o| wanted.matches(&o.key) == Match::Exact))
            .collect()
    }

    /// Far sightings a few boxes agree on (world x, z), most boxes first.
    pub fn far_leads(&self) -> Vec<Vec2> {
        self.far_lead_details().into_iter().map(|l| l.point_m).collect()
    }

    /// The same leads, with what the LLM said of each (for the study's trace).
    pub fn far_lead_details(&self) -> Vec<&Lead> {
        if self.wanted.is_none() {
            return Vec::new();
        }
        self.far.agreed_leads()
    }

    /// What became of each box of the last detection set, in its order.
    pub fn box_fates(&self) -> &[BoxFate] {
        &self.box_fates
    }

    /// Entities worth naming around `position_m` (world x, z), nearest first.
    pub fn nearby(&self, position_m: Vec2, limit: usize) -> Vec<(String, Vec3)> {
        let mut list: Vec<(f32, String, Vec3)> = self
            .entities
            .iter()
            .filter(|e| e.hits >= MIN_CANDIDATE_HITS)
            .map(|e| (Vec2::new(e.centre_m.x, e.centre_m.z).distance(position_m), display_label(e), e.centre_m))
            .collect();
        list.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        list.into_iter().take(limit).map(|(_, l, c)| (l, c)).collect()
    }

    pub fn snapshot(&self) -> GroundSnapshot {
        GroundSnapshot {
            entities: self
                .entities
                .iter()
                .map(|e| EntitySnapshot {
                    id: e.id,
                    label: display_label(e),
                    score: fuse(e, self.llm_enabled).first().map_or(0.0, |f| f.score),
                    status: e.status,
                    min_m: e.min_m().to_array(),
                    max_m: e.max_m().to_array(),
                    hits: e.hits,
                    views: e.views.len(),
                    bins: e.views.bins_used(),
                    opinions: e.opinions.len(),
                })
                .collect(),
            llm_enabled: self.llm_enabled,
            llm_in_flight: self.pending.len(),
            counts: self.counts,
        }
    }
}

/// How well what the detector and the views call an entity (its two best local labels, of any
/// weight) matches the wanted thing: a chair once boxed as a "cup" is no cup.
fn detector_level(local: &[super::vote::Fused], wanted: &Wanted) -> Match {
    local.iter().take(2).filter(|f| f.score >= 0.2).map(|f| wanted.matches(&f.key)).max().unwrap_or(Match::None)
}

/// Whether a far lead at `lead_m` (world x, z; its height unknown) is in the picture of the
/// camera at `camera_from_world`, `camera_y_m` high, within [`LEAD_LOOKED_AT_WITHIN_M`]: on
/// the floor, at table height or on a shelf below the camera. The detector could have boxed it
/// there (unless something hides it).
fn lead_in_view(camera_from_world: &glam::Affine3A, intrinsics: &crate::input::Intrinsics, camera_y_m: f32, lead_m: Vec2) -> bool {
    const BELOW_CAMERA_M: [f32; 3] = [0.3, 0.7, 1.1];
    let (w, h) = (intrinsics.width_px as f32, intrinsics.height_px as f32);
    BELOW_CAMERA_M.iter().any(|below_m| {
        let p = camera_from_world.transform_point3(Vec3::new(lead_m.x, camera_y_m - below_m, lead_m.y));
        p.length() <= LEAD_LOOKED_AT_WITHIN_M && intrinsics.project(p).is_some_and(|px| (0.0..=w).contains(&px.x) && (0.0..=h).contains(&px.y))
    })
}

/// Whether the entity has unsent views enough for a request: `FIRST_REQUEST_VIEWS` for the
/// first, 2 for the next, or whatever there is once it has been seen `FIRST_REQUEST_WAIT_S`.
fn views_ready(e: &Entity, t_s: f64, first: bool) -> bool {
    let unsent = e.views.unsent();
    let waited = t_s - e.first_seen_s >= FIRST_REQUEST_WAIT_S;
    unsent >= if first { FIRST_REQUEST_VIEWS } else { 2 } || waited && unsent >= 1
}

/// Whether the entity's measured size fits the wanted thing (within [`SIZE_SLACK`]): a thing
/// only ever seen cut by the picture's edge may be taller than it measures.
fn size_plausible(e: &Entity, wanted: &Wanted) -> bool {
    let (width, height) = e.size_m();
    wanted.size_fits(width, height, SIZE_SLACK) || e.seen_cut && wanted.size_fits_cut(width, height, SIZE_SLACK)
}

/// The name to say for an entity: the LLM's label when it answered, else the best local label.
pub fn display_label(e: &Entity) -> String {
    if let Some(o) = e.opinions.iter().max_by(|a, b| a.confidence.total_cmp(&b.confidence)) {
        return o.report.label.trim().to_lowercase();
    }
    fuse(e, false).first().map_or_else(|| "object".to_string(), |f| f.key.clone())
}

fn make_view(frame_timestamp_s: f64, det: &crate::input::Detection, m: Option<&BoxMeasurement>, centre_m: Vec3, camera_m: Vec3, angular_speed: f32) -> View {
    let b = det.box_norm;
    let d = camera_m - centre_m;
    let azimuth_deg = libm::atan2f(d.x, d.z).to_degrees().rem_euclid(360.0);
    let quality = view_quality(ViewTerms {
        score: det.score,
        area_norm: (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0),
        depth_reliability: m.map_or(0.0, |m| m.depth_reliability),
        centre_proximity: centre_proximity(b),
        angular_speed_rad_s: angular_speed,
    });
    let azimuth_deg = if azimuth_deg.is_finite() { azimuth_deg } else { 0.0 };
    debug_assert!(bin_of(azimuth_deg) < super::vote::BINS);
    View { frame_timestamp_s, box_norm: b, label: label_key(&det.label), score: det.score, azimuth_deg, quality, sent: false }
}

/// How the LLM's answers about `e` (or, before any, its glimpses: a look from close enough
/// outranks glimpses from afar) rank it as a lead: 0 named the wanted thing more often than
/// not, 1 undecided or unanswered, 2 answered against more often than not.
fn llm_rank(e: &Entity, wanted: &Wanted) -> u8 {
    let said = if e.opinions.is_empty() { &e.glimpses } else { &e.opinions };
    rank_of(said.iter().map(|o| o.key.as_str()), wanted)
}

/// The same for a far lead's glimpses.
fn far_rank(l: &Lead, wanted: &Wanted) -> u8 {
    rank_of(l.glimpses.iter().map(String::as_str), wanted)
}

fn rank_of<'a>(said: impl Iterator<Item = &'a str>, wanted: &Wanted) -> u8 {
    let (mut agree, mut dissent) = (0usize, 0usize);
    for key in said {
        if wanted.matches(key) == Match::Exact {
            agree += 1;
        } else {
            dissent += 1;
        }
    }
    if agree > dissent {
        0
    } else if dissent > agree {
        2
    } else {
        1
    }
}
