//! Personalised step length: a prior from body height, learned by an exponential moving average
//! of VIO displacement per pedometer step.
//!
//! Robustness: a sample is taken only over a stretch of real walking: at least
//! `MIN_SAMPLE_STEPS` steps and `MIN_SAMPLE_DISTANCE_M`, with a nearly straight track (turning on
//! the spot counts steps but goes nowhere), and a plausible ratio. A pedometer gap (distance
//! without steps, or a burst of steps after silence) resets the stretch instead of teaching a
//! wrong length. Standing still adds neither steps nor distance, so it changes nothing.

use glam::Vec2;

/// Step length is about 0.415 of body height at a comfortable walking pace (Hatano's rule,
/// used by pedometer makers for a default stride).
pub const STEP_LENGTH_RATIO: f32 = 0.415;
/// EMA weight of a new sample once enough are in: about the last five stretches count. Until
/// then the n-th sample weighs 1/(n+1), a running mean with the prior as one observation, so a
/// user far from the population prior is learned in a few stretches, not a few dozen.
pub const EMA_ALPHA: f32 = 0.2;
pub const MIN_SAMPLE_STEPS: u64 = 3;
pub const MIN_SAMPLE_DISTANCE_M: f32 = 1.0;
/// Net displacement over path length: below this the stretch had turns in it.
pub const MIN_STRAIGHTNESS: f32 = 0.8;
/// Plausible step lengths (m): anything else is a pedometer or tracking fault.
pub const MIN_STEP_M: f32 = 0.25;
pub const MAX_STEP_M: f32 = 1.1;
/// Camera movements smaller than this are sway, not walking.
const SWAY_M: f32 = 0.03;

#[derive(Debug, Clone)]
pub struct StepLength {
    s_hat_m: f32,
    samples: u32,
    /// The stretch being measured: steps at its start, where it started, the path walked.
    stretch_steps: Option<u64>,
    stretch_start_m: Option<Vec2>,
    stretch_path_m: f32,
    last_anchor_m: Option<Vec2>,
}

impl StepLength {
    pub fn new(user_height_m: f32) -> StepLength {
        StepLength {
            s_hat_m: (STEP_LENGTH_RATIO * user_height_m).clamp(MIN_STEP_M, MAX_STEP_M),
            samples: 0,
            stretch_steps: None,
            stretch_start_m: None,
            stretch_path_m: 0.0,
            last_anchor_m: None,
        }
    }

    /// Current estimate, metres per step.
    pub fn s_hat_m(&self) -> f32 {
        self.s_hat_m
    }

    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Steps for a horizontal distance: `max(1, round(d / s_hat))`.
    pub fn steps_for(&self, distance_m: f32) -> u32 {
        if !distance_m.is_finite() {
            return 1;
        }
        ((distance_m / self.s_hat_m).round() as u32).max(1)
    }

    /// A tracked horizontal camera position (world x, z).
    pub fn on_position(&mut self, p_m: Vec2) {
        let Some(anchor) = self.last_anchor_m else {
            self.last_anchor_m = Some(p_m);
            return;
        };
        let moved = p_m.distance(anchor);
        if moved < SWAY_M {
            return;
        }
        self.stretch_path_m += moved;
        self.last_anchor_m = Some(p_m);
        if self.stretch_start_m.is_none() {
            self.stretch_start_m = Some(anchor);
        }
    }

    /// Tracking was lost: positions before and after do not join up.
    pub fn on_tracking_gap(&mut self) {
        self.last_anchor_m = None;
        self.reset_stretch(None);
    }

    /// A cumulative pedometer count.
    pub fn on_steps(&mut self, cumulative: u64) {
        let Some(start_steps) = self.stretch_steps else {
            self.reset_stretch(Some(cumulative));
            return;
        };
        let steps = cumulative.saturating_sub(start_steps);
        if steps < MIN_SAMPLE_STEPS {
            return;
        }
        let path_m = self.stretch_path_m;
        let net_m = match (self.stretch_start_m, self.last_anchor_m) {
            (Some(a), Some(b)) => a.distance(b),
            _ => 0.0,
        };
        if path_m >= MIN_SAMPLE_DISTANCE_M && net_m >= MIN_STRAIGHTNESS * path_m {
            // Net displacement, not path length: a chest camera sways a few centimetres sideways
            // every stride, which adds to the path but not to where the user got.
            let sample_m = net_m / steps as f32;
            if (MIN_STEP_M..=MAX_STEP_M).contains(&sample_m) {
                self.samples += 1;
                let alpha = EMA_ALPHA.max(1.0 / (self.samples as f32 + 1.0));
                self.s_hat_m += alpha * (sample_m - self.s_hat_m);
            }
        }
        // Whatever the outcome, the next stretch starts here (a turn, a gap or a sample ends it).
        self.reset_stretch(Some(cumulative));
    }

    fn reset_stretch(&mut self, steps: Option<u64>) {
        self.stretch_steps = steps;
        self.stretch_start_m = self.last_anchor_m;
        self.stretch_path_m = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Walk `steps` steps of `true_step_m` along +x, reporting the pedometer every step.
    fn walk(s: &mut StepLength, from_x: f32, steps: u64, start_count: u64, true_step_m: f32) -> f32 {
        let mut x = from_x;
        for k in 1..=steps {
            for _ in 0..10 {
                x += true_step_m / 10.0;
                s.on_position(Vec2::new(x, 0.0));
            }
            s.on_steps(start_count + k);
        }
        x
    }

    #[test]
    fn prior_then_learns_the_users_step() {
        let mut s = StepLength::new(1.70);
        assert!((s.s_hat_m() - 0.7055).abs() < 1e-3);
        s.on_steps(0);
        s.on_position(Vec2::ZERO);
        walk(&mut s, 0.0, 60, 0, 0.55);
        assert!((s.s_hat_m() - 0.55).abs() < 0.03, "{}", s.s_hat_m());
        assert_eq!(s.steps_for(2.2), 4);
        assert_eq!(s.steps_for(0.1), 1);
        assert_eq!(s.steps_for(f32::NAN), 1);
    }

    #[test]
    fn turning_on_the_spot_and_standing_still_teach_nothing() {
        let mut s = StepLength::new(1.70);
        let prior = s.s_hat_m();
        s.on_steps(10);
        // Turning on the spot: 8 steps, the camera circles 10 cm.
        for k in 0..80 {
            let a = k as f32 * 0.1;
            s.on_position(Vec2::new(0.1 * a.cos(), 0.1 * a.sin()));
            if k % 10 == 9 {
                s.on_steps(10 + (k as u64 + 1) / 10);
            }
        }
        // Standing still with sway.
        for k in 0..100 {
            s.on_position(Vec2::new(0.01 * (k as f32).sin(), 0.0));
        }
        assert_eq!(s.s_hat_m(), prior);
        assert_eq!(s.samples(), 0);
    }

    #[test]
    fn a_pedometer_gap_is_not_a_giant_step() {
        let mut s = StepLength::new(1.70);
        s.on_steps(0);
        s.on_position(Vec2::ZERO);
        // 5 m walked while the pedometer reported nothing, then a burst of 4 steps.
        for k in 1..=100 {
            s.on_position(Vec2::new(k as f32 * 0.05, 0.0));
        }
        s.on_steps(4);
        assert_eq!(s.samples(), 0, "1.25 m/step is implausible and is dropped");
        s.on_tracking_gap();
        walk(&mut s, 5.0, 20, 4, 0.7);
        assert!(s.samples() > 0);
    }
}
