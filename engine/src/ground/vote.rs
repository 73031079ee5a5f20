//! Multi-view voting (paper 4.2.2).
//!
//! Layer 1 bins an entity's views by the camera's azimuth around it (60 degree bins) and keeps
//! the best few per bin by the view quality
//! `q = w1*S_det + w2*min(1, A/A0) + w3*R_depth + w4*C - w5*|dP|/dt`.
//! Layer 3 fuses the evidence per label:
//! `S(L) = 0.10*P_det(L) + 0.25*(sum_v q_v c_v [n_v = L] / sum_v q_v) + 0.65*P_llm(L)`,
//! renormalised over the first two terms when no LLM answered.
//!
//! The weights of `q` (the paper does not give them) and why:
//! - `w1 = 0.30` detector score: the detector's own belief is the best single cue;
//! - `w2 = 0.20` box area against `A0 = 0.01` (a box a tenth of the image on each side): small
//!   boxes are few pixels for the LLM and flicker most, and beyond `A0` more area adds nothing;
//! - `w3 = 0.20` depth reliability (high-confidence depth pixels in the box): the view also
//!   measures `S_real` and `H_real`, which are only as good as its depth;
//! - `w4 = 0.15` centre proximity: lens distortion and clipping are worst at the image edge;
//! - `w5 = 0.15` per rad/s of camera rotation: blur. A slow scan (30 deg/s) costs 0.08, a quick
//!   turn (2 rad/s) costs 0.30, as much as the whole detector term.

use serde::{Deserialize, Serialize};

use super::entity::Entity;

pub const W_SCORE: f32 = 0.30;
pub const W_AREA: f32 = 0.20;
pub const W_DEPTH: f32 = 0.20;
pub const W_CENTRE: f32 = 0.15;
pub const W_MOTION_PER_RAD_S: f32 = 0.15;
pub const AREA_REF: f32 = 0.01;
/// Azimuth bin width (paper: 60 degrees).
pub const BIN_DEG: f32 = 60.0;
pub const BINS: usize = 6;
/// Views kept per bin.
pub const VIEWS_PER_BIN: usize = 3;
/// Quality never goes below this, so a blurred view still counts a little in the agreement sum.
const MIN_Q: f32 = 0.01;

/// Fusion weights (paper: alpha, beta, gamma).
pub const ALPHA_DET: f32 = 0.10;
pub const BETA_VIEWS: f32 = 0.25;
pub const GAMMA_LLM: f32 = 0.65;

/// One view of an entity: a detector box on a frame, scored for the vote and for the LLM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct View {
    pub frame_timestamp_s: f64,
    pub box_norm: [f32; 4],
    /// Label key the detector gave in this view (`n_v`) and its score (`c_v`).
    pub label: String,
    pub score: f32,
    /// Camera azimuth around the entity, degrees in [0, 360).
    pub azimuth_deg: f32,
    pub quality: f32,
    /// Whether an LLM request already used this view.
    #[serde(default)]
    pub sent: bool,
}

/// Inputs of the view quality score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewTerms {
    pub score: f32,
    pub area_norm: f32,
    pub depth_reliability: f32,
    /// 1 at the image centre, 0 at a corner.
    pub centre_proximity: f32,
    pub angular_speed_rad_s: f32,
}

pub fn view_quality(t: ViewTerms) -> f32 {
    let q = W_SCORE * t.score.clamp(0.0, 1.0)
        + W_AREA * (t.area_norm / AREA_REF).clamp(0.0, 1.0)
        + W_DEPTH * t.depth_reliability.clamp(0.0, 1.0)
        + W_CENTRE * t.centre_proximity.clamp(0.0, 1.0)
        - W_MOTION_PER_RAD_S * t.angular_speed_rad_s.clamp(0.0, 20.0);
    if q.is_finite() {
        q.max(MIN_Q)
    } else {
        MIN_Q
    }
}

/// Centre proximity `C` of a normalised box.
pub fn centre_proximity(box_norm: [f32; 4]) -> f32 {
    let cx = 0.5 * (box_norm[0] + box_norm[2]) - 0.5;
    let cy = 0.5 * (box_norm[1] + box_norm[3]) - 0.5;
    (1.0 - (cx * cx + cy * cy).sqrt() / std::f32::consts::FRAC_1_SQRT_2).clamp(0.0, 1.0)
}

/// Azimuth bin of an angle in degrees.
pub fn bin_of(azimuth_deg: f32) -> usize {
    let a = azimuth_deg.rem_euclid(360.0);
    if a.is_finite() {
        ((a / BIN_DEG) as usize).min(BINS - 1)
    } else {
        0
    }
}

/// Layer 1: the best views per azimuth bin.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ViewBins {
    bins: [Vec<View>; BINS],
}

impl ViewBins {
    pub fn insert(&mut self, view: View) {
        let bin = &mut self.bins[bin_of(view.azimuth_deg)];
        bin.push(view);
        // Best first; equal quality keeps the newer view (it reflects where the object is now).
        bin.sort_by(|a, b| b.quality.total_cmp(&a.quality).then(b.frame_timestamp_s.total_cmp(&a.frame_timestamp_s)));
        bin.truncate(VIEWS_PER_BIN);
    }

    pub fn all(&self) -> impl Iterator<Item = &View> {
        self.bins.iter().flatten()
    }

    pub fn len(&self) -> usize {
        self.bins.iter().map(Vec::len).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bins holding at least one view: how many directions the entity was seen from.
    pub fn bins_used(&self) -> usize {
        self.bins.iter().filter(|b| !b.is_empty()).count()
    }

    /// Top-K views not yet sent to the LLM: the best of each bin first (different sides of the
    /// object), then the next best. Marks them sent.
    pub fn take_unsent(&mut self, k: usize) -> Vec<View> {
        self.unsent_order(k)
            .into_iter()
            .map(|(b, r)| {
                let v = &mut self.bins[b][r];
                v.sent = true;
                v.clone()
            })
            .collect()
    }

    /// The largest box side (fraction of the image side) among the views [`Self::take_unsent`]
    /// would take: how much of the object a request would show.
    pub fn unsent_box_side(&self, k: usize) -> Option<f32> {
        self.unsent_order(k).into_iter().map(|(b, r)| box_side(&self.bins[b][r].box_norm)).reduce(f32::max)
    }

    /// (bin, rank) of the top-K unsent views, in the order [`Self::take_unsent`] sends them.
    fn unsent_order(&self, k: usize) -> Vec<(usize, usize)> {
        let mut order: Vec<(usize, usize)> = Vec::new();
        for rank in 0..VIEWS_PER_BIN {
            let mut tier: Vec<(usize, usize)> =
                (0..BINS).filter(|b| self.bins[*b].get(rank).is_some_and(|v| !v.sent)).map(|b| (b, rank)).collect();
            tier.sort_by(|a, b| self.bins[b.0][b.1].quality.total_cmp(&self.bins[a.0][a.1].quality));
            order.extend(tier);
        }
        order.truncate(k);
        order
    }

    /// A new question: every view may be sent again.
    pub fn mark_all_unsent(&mut self) {
        self.bins.iter_mut().flatten().for_each(|v| v.sent = false);
    }

    /// Views not yet sent to the LLM.
    pub fn unsent(&self) -> usize {
        self.all().filter(|v| !v.sent).count()
    }

    /// The multi-view agreement for label `key`: `sum_v q_v c_v [n_v = key] / sum_v q_v`.
    pub fn agreement(&self, key: &str) -> f32 {
        let total: f32 = self.all().map(|v| v.quality).sum();
        if total <= 0.0 {
            return 0.0;
        }
        self.all().filter(|v| v.label == key).map(|v| v.quality * v.score).sum::<f32>() / total
    }
}

/// The longer side of a normalised box (0 for a degenerate one).
pub fn box_side(box_norm: &[f32; 4]) -> f32 {
    let side = (box_norm[2] - box_norm[0]).max(box_norm[3] - box_norm[1]);
    if side.is_finite() { side.max(0.0) } else { 0.0 }
}

/// Layer 3 for one label: `S(L)`, and whether the LLM term was available.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fused {
    pub key: String,
    pub score: f32,
    pub with_llm: bool,
}

/// `S(L)` for every candidate label of the entity, best first. Without LLM answers (or with
/// `with_llm` false) the detector and multi-view terms are renormalised to sum to one.
///
/// A detector class is coarse: COCO says "bottle" for a thermos and for a water bottle alike.
/// With LLM answers, the detector's and views' evidence for a class counts for every LLM label
/// it stands in for (and the class itself is no longer a separate candidate), so the coarse
/// label neither outvotes the fine one nor takes sides between two fine ones.
pub fn fuse(entity: &Entity, with_llm: bool) -> Vec<Fused> {
    let with_llm = with_llm && !entity.opinions.is_empty();
    let local = |key: &str| ALPHA_DET * entity.p_det(key) + BETA_VIEWS * entity.views.agreement(key);
    let keys = entity.candidate_labels();
    let mut out: Vec<Fused> = if with_llm {
        let llm_keys: Vec<&String> = keys.iter().filter(|k| entity.opinions.iter().any(|o| &o.key == *k)).collect();
        keys.iter()
            .filter(|k| llm_keys.contains(k) || !llm_keys.iter().any(|l| covers(l, k)))
            .map(|key| {
                let support: f32 = if llm_keys.contains(&key) {
                    keys.iter().filter(|k| *k == key || covers(key, k)).map(|k| local(k)).sum()
                } else {
                    local(key)
                };
                let score = support + GAMMA_LLM * entity.p_llm(key);
                Fused { key: key.clone(), score: if score.is_finite() { score } else { 0.0 }, with_llm }
            })
            .collect()
    } else {
        keys.into_iter()
            .map(|key| {
                let score = local(&key) / (ALPHA_DET + BETA_VIEWS);
                Fused { key, score: if score.is_finite() { score } else { 0.0 }, with_llm }
            })
            .collect()
    };
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    out
}

/// Whether detector class `coarse` stands in for label `fine` (its proxy, or a broader concept).
fn covers(fine: &str, coarse: &str) -> bool {
    fine != coarse
        && super::vocab::CONCEPTS.iter().find(|c| c.key == fine).is_some_and(|c| c.proxies.contains(&coarse) || c.is_a.contains(&coarse))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(t: f64, label: &str, score: f32, az: f32, q: f32) -> View {
        View { frame_timestamp_s: t, box_norm: [0.4, 0.4, 0.5, 0.5], label: label.into(), score, azimuth_deg: az, quality: q, sent: false }
    }

    #[test]
    fn quality_rewards_clear_central_views_and_penalises_motion() {
        let still = ViewTerms { score: 0.8, area_norm: 0.02, depth_reliability: 1.0, centre_proximity: 1.0, angular_speed_rad_s: 0.0 };
        let q = view_quality(still);
        assert!((q - (0.24 + 0.2 + 0.2 + 0.15)).abs() < 1e-6);
        let turning = ViewTerms { angular_speed_rad_s: 2.0, ..still };
        assert!((q - view_quality(turning) - 0.30).abs() < 1e-6);
        let small = ViewTerms { area_norm: 0.001, ..still };
        assert!(view_quality(small) < q);
        let nan = ViewTerms { score: f32::NAN, ..still };
        assert!(view_quality(nan).is_finite());
        assert!(view_quality(ViewTerms { angular_speed_rad_s: 100.0, ..still }) >= MIN_Q);
        assert_eq!(centre_proximity([0.45, 0.45, 0.55, 0.55]), 1.0);
        assert!(centre_proximity([0.0, 0.0, 0.1, 0.1]) < 0.2);
    }

    #[test]
    fn bins_keep_the_best_views_per_direction_and_hand_out_distinct_sides_first() {
        let mut bins = ViewBins::default();
        for i in 0..5 {
            bins.insert(view(i as f64, "cup", 0.8, 10.0, 0.1 * i as f32));
        }
        bins.insert(view(9.0, "cup", 0.8, 130.0, 0.05));
        bins.insert(view(10.0, "bottle", 0.6, 250.0, 0.3));
        assert_eq!(bins.len(), 5, "3 in the first bin, 1 in each of two others");
        assert_eq!(bins.bins_used(), 3);
        assert_eq!(bin_of(-10.0), 5);
        assert_eq!(bin_of(f32::NAN), 0);
        let first = bins.take_unsent(3);
        // The best of each bin before the second best of any.
        let az: Vec<f32> = first.iter().map(|v| v.azimuth_deg).collect();
        assert_eq!(az, vec![10.0, 250.0, 130.0]);
        assert_eq!(bins.unsent(), 2);
        let second = bins.take_unsent(3);
        assert_eq!(second.len(), 2);
        assert!(second.iter().all(|v| v.azimuth_deg == 10.0));
        assert!(bins.take_unsent(3).is_empty());
    }

    #[test]
    fn agreement_weights_labels_by_quality_and_confidence() {
        let mut bins = ViewBins::default();
        bins.insert(view(0.0, "cup", 1.0, 10.0, 0.6));
        bins.insert(view(1.0, "bottle", 1.0, 70.0, 0.2));
        bins.insert(view(2.0, "cup", 0.5, 130.0, 0.2));
        assert!((bins.agreement("cup") - (0.6 + 0.1) / 1.0).abs() < 1e-6);
        assert!((bins.agreement("bottle") - 0.2).abs() < 1e-6);
        assert_eq!(bins.agreement("vase"), 0.0);
        assert_eq!(ViewBins::default().agreement("cup"), 0.0);
    }
}
