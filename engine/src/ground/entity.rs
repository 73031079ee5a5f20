//! A 3D entity: one physical object as the grounding stage knows it, built from detector boxes
//! placed with depth. It keeps a robust box estimate, the detector's label evidence, the best
//! views per viewing direction (layer 1 of the vote) and what the LLM said about it.

use std::collections::VecDeque;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::extract::BoxMeasurement;
use super::llm::ObjectReport;
use super::vote::{View, ViewBins};

/// Box estimates kept per entity; the entity's box is their per-axis median.
const MAX_MEASUREMENTS: usize = 15;
/// A measurement from this fraction of the nearest range so far, or nearer, starts the box over.
const CLOSER_LOOK_FRACTION: f32 = 0.6;
/// Observations kept for inspection (the evidence sums cover all of them).
const MAX_HISTORY: usize = 32;
/// Different detector labels kept per entity (the rest are lumped as noise).
const MAX_LABELS: usize = 8;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EntityStatus {
    /// Seen, not (yet) a candidate for what the user wants.
    Tracking,
    /// Might be what the user wants; identification under way.
    Candidate,
    /// Identified as something else than what the user wants.
    Rejected,
    /// The locked target.
    Target,
}

/// One detector box matched to an entity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub t_s: f64,
    pub label: String,
    pub score: f32,
    pub range_m: Option<f32>,
}

/// Detector evidence for one label key.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelEvidence {
    pub key: String,
    pub score_sum: f32,
    pub count: u32,
}

/// One answer of the LLM about this entity.
#[derive(Debug, Clone, PartialEq)]
pub struct Opinion {
    pub key: String,
    pub confidence: f32,
    pub report: ObjectReport,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Entity {
    pub id: u32,
    pub centre_m: Vec3,
    pub half_m: Vec3,
    measurements: VecDeque<(Vec3, Vec3)>,
    pub first_seen_s: f64,
    pub last_seen_s: f64,
    /// Detector boxes matched to it.
    pub hits: u32,
    /// Times it should have been seen (in view, close, unoccluded) and was not.
    pub misses: u32,
    pub labels: Vec<LabelEvidence>,
    pub views: ViewBins,
    pub history: VecDeque<Observation>,
    pub opinions: Vec<Opinion>,
    /// LLM answers about crops too small to tell look-alikes apart (`stage.rs`
    /// `GLIMPSE_CROP_SIDE`): they order the search's leads, and never lock or rule out.
    pub glimpses: Vec<Opinion>,
    /// LLM requests that failed (timeout, error, invalid reply).
    pub llm_failures: u32,
    pub status: EntityStatus,
    /// Distance from the camera at the last observation.
    pub range_m: f32,
    /// The nearest it was ever measured from: how well its size is known.
    pub closest_m: f32,
    /// Some box of it was cut by the image border (close up, or at the edge of the picture):
    /// its measured height may be only the part that was in view.
    pub seen_cut: bool,
}

impl Entity {
    pub fn new(id: u32, t_s: f64, m: &BoxMeasurement) -> Entity {
        Entity {
            id,
            centre_m: m.centre_m,
            half_m: m.half_m,
            measurements: VecDeque::from([(m.centre_m, m.half_m)]),
            first_seen_s: t_s,
            last_seen_s: t_s,
            hits: 0,
            misses: 0,
            labels: Vec::new(),
            views: ViewBins::default(),
            history: VecDeque::new(),
            opinions: Vec::new(),
            glimpses: Vec::new(),
            llm_failures: 0,
            status: EntityStatus::Tracking,
            range_m: m.range_m,
            closest_m: m.range_m,
            seen_cut: m.truncated,
        }
    }

    pub fn min_m(&self) -> Vec3 {
        self.centre_m - self.half_m
    }

    pub fn max_m(&self) -> Vec3 {
        self.centre_m + self.half_m
    }

    /// Horizontal extent and height (`S_real`).
    pub fn size_m(&self) -> (f32, f32) {
        (2.0 * self.half_m.x.max(self.half_m.z), 2.0 * self.half_m.y)
    }

    /// A new box estimate; the entity's box becomes the per-axis median of the recent ones,
    /// so one box that caught the table top or the wall does not move it.
    pub fn add_measurement(&mut self, m: &BoxMeasurement) {
        // Measured from much nearer than ever before, the box is far better than the ones from
        // afar (a box 4 m away takes in whatever stands behind the object), which go. Two
        // look-alikes side by side, placed as one from across the room, stayed one for the
        // study's whole trial however close the user came.
        if m.range_m < CLOSER_LOOK_FRACTION * self.closest_m {
            self.measurements.clear();
        }
        if self.measurements.len() >= MAX_MEASUREMENTS {
            self.measurements.pop_front();
        }
        self.measurements.push_back((m.centre_m, m.half_m));
        let axis = |f: &dyn Fn(&(Vec3, Vec3)) -> f32| {
            let mut v: Vec<f32> = self.measurements.iter().map(f).collect();
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        };
        self.centre_m = Vec3::new(axis(&|m| m.0.x), axis(&|m| m.0.y), axis(&|m| m.0.z));
        self.half_m = Vec3::new(axis(&|m| m.1.x), axis(&|m| m.1.y), axis(&|m| m.1.z));
        self.range_m = m.range_m;
        self.closest_m = self.closest_m.min(m.range_m);
    }

    /// Forget the measurements so far and start again from `m` (the box had grown over two
    /// objects).
    pub fn restart_measurements(&mut self, m: &BoxMeasurement) {
        self.measurements.clear();
        self.add_measurement(m);
    }

    /// A detector box matched to this entity, with its view for the vote.
    pub fn observe(&mut self, t_s: f64, label_key: &str, score: f32, range_m: Option<f32>, view: View) {
        self.hits += 1;
        self.misses = self.misses.saturating_sub(1);
        self.last_seen_s = t_s;
        match self.labels.iter().position(|l| l.key == label_key) {
            Some(i) => {
                self.labels[i].score_sum += score;
                self.labels[i].count += 1;
            }
            None if self.labels.len() < MAX_LABELS => {
                self.labels.push(LabelEvidence { key: label_key.to_string(), score_sum: score, count: 1 })
            }
            None => {}
        }
        self.views.insert(view);
        if self.history.len() >= MAX_HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(Observation { t_s, label: label_key.to_string(), score, range_m });
    }

    /// `P_det(L)`: the detector's mean score for label `key` over every matched box.
    pub fn p_det(&self, key: &str) -> f32 {
        let Some(l) = self.labels.iter().find(|l| l.key == key) else { return 0.0 };
        l.score_sum / self.hits.max(1) as f32
    }

    /// `P_llm(L)`: the mean confidence the LLM's answers give label `key` (0 without answers).
    pub fn p_llm(&self, key: &str) -> f32 {
        if self.opinions.is_empty() {
            return 0.0;
        }
        self.opinions.iter().filter(|o| o.key == key).map(|o| o.confidence).sum::<f32>() / self.opinions.len() as f32
    }

    /// Every label any source gave, detector first (deterministic order).
    pub fn candidate_labels(&self) -> Vec<String> {
        let mut keys: Vec<String> = self.labels.iter().map(|l| l.key.clone()).collect();
        for o in &self.opinions {
            if !keys.contains(&o.key) {
                keys.push(o.key.clone());
            }
        }
        keys
    }

    /// Whether a world point lies in the box grown by `margin_m`.
    pub fn contains(&self, p: Vec3, margin_m: f32) -> bool {
        let d = (p - self.centre_m).abs();
        d.cmple(self.half_m + Vec3::splat(margin_m)).all()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measured(x_m: f32, range_m: f32) -> BoxMeasurement {
        BoxMeasurement { centre_m: Vec3::new(x_m, 0.8, -range_m), half_m: Vec3::new(0.04, 0.1, 0.04), range_m, depth_reliability: 1.0, pixels: 100, truncated: false }
    }

    #[test]
    fn a_much_closer_look_replaces_the_box_measured_from_afar() {
        // Placed 10 cm off from across the room (its box took in a neighbour), then seen close.
        let mut e = Entity::new(7, 0.0, &measured(0.10, 4.0));
        for _ in 0..14 {
            e.add_measurement(&measured(0.10, 4.0));
        }
        // A little nearer: one more box among fifteen moves nothing.
        e.add_measurement(&measured(0.0, 3.0));
        assert!((e.centre_m.x - 0.10).abs() < 1e-6, "{:?}", e.centre_m);
        // From less than 60 % of the nearest range so far: the far boxes go.
        e.add_measurement(&measured(0.0, 1.5));
        assert!(e.centre_m.x.abs() < 1e-6 && (e.closest_m - 1.5).abs() < 1e-6, "{:?} {}", e.centre_m, e.closest_m);
    }
}
