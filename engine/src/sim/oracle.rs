//! A simulated vision LLM: answers the engine's identification requests from the room's ground
//! truth, with a configurable error rate and latency (default 3.2 s, as the paper measured), and
//! optional failures (timeouts, malformed answers) for fault injection.
//!
//! Errors are the ones that matter for a blind user: asked about a distractor of the target's
//! shape, a wrong answer names the target ("thermos cup" for a water bottle); asked about the
//! target, it names a distractor. Each request errs independently (the engine asks twice with
//! different views for exactly this reason); a persistent per-object bias would be harsher and is
//! not modelled.
//!
//! A model sees only the pixels it is sent: below a crop size it cannot tell a thermos from a
//! steel bottle and guesses. The answer errs more, up to a coin toss, as the largest box of the
//! request's views shrinks from `clear_crop_side` to `blind_crop_side` (fractions of the image
//! side), and says so with a lower confidence. No source measures a vision LLM's accuracy
//! against crop size for cup-like objects; the study sweeps both sizes (`llm_crop_scale`).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::room::{Room, Target};
use super::scene::Owner;
use crate::ground::LlmRequest;
use crate::input::{Input, LlmError, LlmErrorKind, LlmReply};
use crate::rng::Rng;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OracleOptions {
    /// Chance an answer names the wrong object.
    pub error_rate: f64,
    /// Answer latency: log-normal with this mean and standard deviation (seconds), at least `min_latency_s`.
    pub latency_mean_s: f64,
    pub latency_sd_s: f64,
    pub min_latency_s: f64,
    /// Chance a request times out at the host (reported as a timeout error after `timeout_after_s`).
    pub timeout_rate: f64,
    pub timeout_after_s: f64,
    /// Chance the answer is not valid JSON.
    pub malformed_rate: f64,
    /// Largest view box side (fraction of the image side) from which answers are as good as
    /// `error_rate` says ...
    pub clear_crop_side: f32,
    /// ... and at or below which they are a guess (half of them wrong).
    pub blind_crop_side: f32,
}

impl Default for OracleOptions {
    fn default() -> Self {
        OracleOptions {
            error_rate: 0.05,
            latency_mean_s: 3.2,
            latency_sd_s: 0.8,
            min_latency_s: 1.0,
            timeout_rate: 0.0,
            timeout_after_s: 16.0,
            malformed_rate: 0.0,
            clear_crop_side: 0.03,
            blind_crop_side: 0.01,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Known {
    label: String,
    class: Option<String>,
    material: String,
    tactile: String,
    min_m: Vec3,
    max_m: Vec3,
    support: String,
}

/// What the oracle was asked and what it said (for evaluation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OracleAnswer {
    pub request_id: u64,
    pub truth: Option<String>,
    pub said: Option<String>,
    pub erred: bool,
}

pub struct LlmOracle {
    objects: Vec<Known>,
    target_label: String,
    target_class: String,
    opts: OracleOptions,
    rng: Rng,
    pub answers: Vec<OracleAnswer>,
}

impl LlmOracle {
    pub fn new(room: &Room, target: &Target, opts: OracleOptions, seed: u64) -> LlmOracle {
        let support_label = |id: &str| room.object(id).map_or_else(|| if id == "floor" { "floor".to_string() } else { String::new() }, |o| o.label.clone());
        let mut objects: Vec<Known> = room
            .objects
            .iter()
            .map(|o| {
                let b = o.bounds();
                Known {
                    label: o.label.clone(),
                    class: o.class.clone(),
                    material: o.material.clone(),
                    tactile: o.tactile.clone(),
                    min_m: b.min_m,
                    max_m: b.max_m,
                    support: String::new(),
                }
            })
            .collect();
        let t = &room.target_object;
        let half = Vec3::new(t.radius_m, t.height_m * 0.5, t.radius_m);
        let centre = target.position_m + Vec3::Y * half.y;
        objects.push(Known {
            label: t.label.clone(),
            class: Some(t.class.clone()),
            material: t.material.clone(),
            tactile: t.tactile.clone(),
            min_m: centre - half,
            max_m: centre + half,
            support: support_label(&target.support),
        });
        LlmOracle { objects, target_label: t.label.clone(), target_class: t.class.clone(), opts, rng: Rng::fork(seed, "llm-oracle"), answers: Vec::new() }
    }

    /// The host's answer to `req` sent at `t_s`: when it arrives and what it is. `to_room` maps a
    /// session world point to the room frame. `seen` is what each of its views really shows (the owner of the detector box
    /// it was cropped from): the model judges the images, whatever the engine's box has become.
    /// Without it (no view resolved), the object at the entity's box is what it sees.
    pub fn answer(&mut self, t_s: f64, req: &LlmRequest, seen: &[Option<Owner>], to_room: impl Fn(Vec3) -> Vec3) -> (f64, Input) {
        let centre = to_room((Vec3::from_array(req.entity_min_m) + Vec3::from_array(req.entity_max_m)) * 0.5);
        let truth = match self.most_seen(seen) {
            Some(k) => Some(k.clone()),
            None => self.object_at(centre).cloned(),
        };
        let truth = truth.as_ref();
        if self.opts.timeout_rate > 0.0 && self.rng.chance(self.opts.timeout_rate) {
            self.answers.push(OracleAnswer { request_id: req.id, truth: truth.map(|k| k.label.clone()), said: None, erred: false });
            let at = t_s + self.opts.timeout_after_s;
            return (at, Input::LlmError(LlmError { id: req.id, kind: LlmErrorKind::Timeout, message: "simulated timeout".into() }));
        }
        let latency = self.latency();
        if req.purpose == crate::ground::llm::LlmPurpose::TouchRoute {
            return (t_s + latency, Input::LlmReply(LlmReply { id: req.id, text: self.touch_route(truth) }));
        }
        if self.opts.malformed_rate > 0.0 && self.rng.chance(self.opts.malformed_rate) {
            self.answers.push(OracleAnswer { request_id: req.id, truth: truth.map(|k| k.label.clone()), said: None, erred: true });
            return (t_s + latency, Input::LlmReply(LlmReply { id: req.id, text: "I think this is a thermos cup.".into() }));
        }
        let blur = self.blur(req);
        // A guess errs half the time; a model set to err more (fault injection) still does.
        let error_rate = self.opts.error_rate.max(self.opts.error_rate + (0.5 - self.opts.error_rate) * blur);
        let erred = error_rate > 0.0 && self.rng.chance(error_rate);
        let (label, material, tactile, support) = match truth {
            Some(k) if !erred => (k.label.clone(), k.material.clone(), k.tactile.clone(), k.support.clone()),
            Some(k) => {
                let wrong = self.wrong_label(k);
                (wrong, k.material.clone(), String::new(), k.support.clone())
            }
            None if erred => (self.target_label.clone(), String::new(), String::new(), String::new()),
            None => ("no distinct object".to_string(), String::new(), String::new(), String::new()),
        };
        let truth_label = truth.map(|k| k.label.clone());
        let confidence = if erred { self.rng.range(0.6, 0.9) } else { self.rng.range(0.75, 0.97) } * (1.0 - 0.4 * blur);
        self.answers.push(OracleAnswer { request_id: req.id, truth: truth_label, said: Some(label.clone()), erred });
        let text = serde_json::json!({
            "label": label,
            "confidence": (confidence * 100.0).round() / 100.0,
            "material": material,
            "shape": "",
            "texture": "",
            "size": "",
            "tactile_features": if tactile.is_empty() { vec![] } else { vec![tactile] },
            "sits_on": support,
            "nearby_objects": Vec::<String>::new(),
        })
        .to_string();
        (t_s + latency, Input::LlmReply(LlmReply { id: req.id, text }))
    }

    /// A touch route from ground truth: the surface the object stands on, then the object.
    fn touch_route(&mut self, truth: Option<&Known>) -> String {
        let (anchors, material, tactile) = match truth {
            Some(k) => {
                // As a vision model would say it: a floor has no edge to find.
                let surface = match k.support.as_str() {
                    "" => "the surface".to_string(),
                    "floor" => "the floor in front of your feet".to_string(),
                    s => format!("the {s} edge"),
                };
                (vec![surface, format!("the {}", k.label)], k.material.clone(), k.tactile.clone())
            }
            None => (vec!["the surface in front of you".to_string()], String::new(), String::new()),
        };
        serde_json::json!({
            "anchors": anchors,
            "object_position": "",
            "nearby_objects": Vec::<String>::new(),
            "material": material,
            "shape": "",
            "texture": "",
            "size": "",
            "tactile_features": if tactile.is_empty() { vec![] } else { vec![tactile] },
        })
        .to_string()
    }

    /// How far the request's best view is below a clear crop: 0 clear, 1 too small to tell.
    fn blur(&self, req: &LlmRequest) -> f64 {
        let side = req.views.iter().map(|v| crate::ground::vote::box_side(&v.box_norm)).reduce(f32::max);
        let (clear, blind) = (self.opts.clear_crop_side, self.opts.blind_crop_side);
        match side {
            Some(side) if clear > blind => f64::from(((clear - side) / (clear - blind)).clamp(0.0, 1.0)),
            _ => 0.0,
        }
    }

    fn latency(&mut self) -> f64 {
        let (m, s) = (self.opts.latency_mean_s.max(1e-3), self.opts.latency_sd_s.max(0.0));
        let sigma2 = (1.0 + (s / m).powi(2)).ln();
        let mu = m.ln() - 0.5 * sigma2;
        (mu + sigma2.sqrt() * self.rng.normal()).exp().max(self.opts.min_latency_s)
    }

    /// The object whose box holds `p` (grown 5 cm), else the nearest centre within 25 cm.
    /// The object most of the views show (ties: the earliest view, the best), if any resolved.
    fn most_seen(&self, seen: &[Option<Owner>]) -> Option<&Known> {
        let index = |o: &Owner| match o {
            Owner::Object(i) => Some(*i as usize),
            Owner::Target => self.objects.len().checked_sub(1),
            _ => None,
        };
        let resolved: Vec<usize> = seen.iter().flatten().filter_map(index).collect();
        let count = |i: usize| resolved.iter().filter(|j| **j == i).count();
        let best = resolved.iter().copied().fold(None, |best: Option<usize>, i| match best {
            Some(b) if count(b) >= count(i) => Some(b),
            _ => Some(i),
        })?;
        self.objects.get(best)
    }

    fn object_at(&self, p: Vec3) -> Option<&Known> {
        let inside = self.objects.iter().filter(|k| p.cmpge(k.min_m - Vec3::splat(0.05)).all() && p.cmple(k.max_m + Vec3::splat(0.05)).all());
        // Small things sit inside furniture boxes (a cup on a table): the smallest box wins.
        let volume = |k: &Known| (k.max_m - k.min_m).x * (k.max_m - k.min_m).y * (k.max_m - k.min_m).z;
        if let Some(k) = inside.min_by(|a, b| volume(a).total_cmp(&volume(b))) {
            return Some(k);
        }
        self.objects
            .iter()
            .map(|k| ((k.min_m + k.max_m) * 0.5 - p, k))
            .map(|(d, k)| (d.length(), k))
            .filter(|(d, _)| *d < 0.25)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, k)| k)
    }

    fn wrong_label(&mut self, truth: &Known) -> String {
        let truth = truth.clone();
        let truth = &truth;
        if truth.label != self.target_label && truth.class.as_deref() == Some(self.target_class.as_str()) || similar_class(truth.class.as_deref(), &self.target_class) {
            return self.target_label.clone();
        }
        if truth.label == self.target_label {
            let similar: Vec<&Known> = self.objects.iter().filter(|k| k.label != self.target_label && similar_class(k.class.as_deref(), &self.target_class)).collect();
            if !similar.is_empty() {
                return similar[self.rng.below(similar.len() as u64) as usize].label.clone();
            }
            return "vase".into();
        }
        "unknown object".into()
    }
}

/// Classes a thermos-like target is confused with.
fn similar_class(class: Option<&str>, target_class: &str) -> bool {
    match class {
        Some(c) => c == target_class || matches!((c, target_class), ("bottle", "cup") | ("cup", "bottle") | ("vase", "cup") | ("vase", "bottle")),
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground::llm::{LlmPurpose, ViewRef};

    fn request(id: u64, box_side: f32) -> LlmRequest {
        let view = ViewRef { frame_timestamp_s: 1.0, box_norm: [0.5, 0.5, 0.5 + box_side * 0.4, 0.5 + box_side], azimuth_deg: 0.0, quality: 0.5 };
        LlmRequest {
            id,
            entity_id: 1,
            entity_min_m: [0.0; 3],
            entity_max_m: [0.0; 3],
            purpose: LlmPurpose::Identify,
            schema_name: String::new(),
            system: String::new(),
            prompt: String::new(),
            views: vec![view],
            timeout_s: 16.0,
        }
    }

    #[test]
    fn answers_about_small_crops_are_guesses_and_say_so() {
        let room = Room::from_json(include_str!("../../../fixtures/rooms/L1.json")).expect("L1 parses");
        let target = room.target(1).expect("target 1").clone();
        let mut oracle = LlmOracle::new(&room, &target, OracleOptions::default(), 7);
        let mut rate = |side: f32, first_id: u64| {
            let mut confidence = 0.0;
            for id in first_id..first_id + 2000 {
                let (_, input) = oracle.answer(0.0, &request(id, side), &[Some(Owner::Target)], |p| p);
                let Input::LlmReply(reply) = input else { panic!("{input:?}") };
                let v: serde_json::Value = serde_json::from_str(&reply.text).expect("JSON");
                confidence += v["confidence"].as_f64().expect("a confidence") / 2000.0;
            }
            let answers = &oracle.answers[oracle.answers.len() - 2000..];
            (answers.iter().filter(|a| a.erred).count() as f64 / 2000.0, confidence)
        };
        let (clear, clear_confidence) = rate(0.06, 0);
        let (between, _) = rate(0.02, 10_000);
        let (blind, blind_confidence) = rate(0.005, 20_000);
        assert!((clear - 0.05).abs() < 0.02, "{clear}");
        assert!((between - 0.275).abs() < 0.04, "halfway down: {between}");
        assert!((blind - 0.5).abs() < 0.04, "{blind}");
        assert!(blind_confidence < clear_confidence * 0.7, "{blind_confidence} vs {clear_confidence}");
    }
}
