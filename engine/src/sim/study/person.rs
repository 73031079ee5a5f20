//! A simulated blind or low-vision participant, drawn per trial from the published figures in
//! DESIGN.md section 6. What the literature does not give is a [`Swept`] parameter: the study
//! reports its results across a range of each, never one tuned value.

use serde::Serialize;

use crate::rng::Rng;

/// Parameters no source gives; each has a low, default and high level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Swept {
    /// Spread of a clock turn without a stop cue (on top of the published over-rotation).
    pub clock_turn_sd_deg: f32,
    /// From the end of an utterance to the start of the movement it asks for.
    pub reaction_s: f32,
    /// Where the hand ends up when moved by a said amount: spread per axis.
    pub reach_noise_m: f32,
    /// Hand speed of the systematic sweep when the hand misses.
    pub sweep_speed_m_s: f32,
    /// Turning speed when asked to scan slowly.
    pub scan_rate_deg_s: f32,
    /// Scales the veering magnitudes (initial heading error, bias, per-step noise).
    pub veer_scale: f32,
    /// Scales the box sizes from which the simulated detector starts to find an object and
    /// finds it reliably (`DetectorOptions::min_box_side`, `full_box_side`): below 1 a detector
    /// that sees smaller, farther objects (more input pixels, tiling), above 1 a weaker one. No
    /// source gives a YOLO-class detector's recall on a 7.5 cm bottle 5-12 m away, and it
    /// decides how soon a search ends (Touvigation conditions only).
    pub detector_size_scale: f32,
    /// Scales the crop sizes below which the simulated LLM errs more and at which it guesses
    /// (`OracleOptions::clear_crop_side`, `blind_crop_side`): no source gives a vision LLM's
    /// accuracy on a 20-pixel thermos (Touvigation with the LLM only).
    pub llm_crop_scale: f32,
}

impl Default for Swept {
    fn default() -> Self {
        Swept { clock_turn_sd_deg: 20.0, reaction_s: 1.0, reach_noise_m: 0.04, sweep_speed_m_s: 0.10, scan_rate_deg_s: 25.0, veer_scale: 1.0, detector_size_scale: 1.0, llm_crop_scale: 1.0 }
    }
}

/// One swept parameter at one level, for the sensitivity table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPoint {
    pub parameter: &'static str,
    pub value: f32,
}

impl Swept {
    /// Set one parameter by its name in the sensitivity table, within a sane range.
    pub fn set(&mut self, name: &str, value: f32) -> Result<(), String> {
        let (slot, range): (&mut f32, std::ops::RangeInclusive<f32>) = match name {
            "clock_turn_sd_deg" => (&mut self.clock_turn_sd_deg, 0.0..=90.0),
            "reaction_s" => (&mut self.reaction_s, 0.0..=10.0),
            "reach_noise_m" => (&mut self.reach_noise_m, 0.0..=0.5),
            "sweep_speed_m_s" => (&mut self.sweep_speed_m_s, 0.01..=1.0),
            "scan_rate_deg_s" => (&mut self.scan_rate_deg_s, 1.0..=180.0),
            "veer_scale" => (&mut self.veer_scale, 0.0..=10.0),
            "detector_size_scale" => (&mut self.detector_size_scale, 0.05..=10.0),
            "llm_crop_scale" => (&mut self.llm_crop_scale, 0.0..=10.0),
            _ => return Err(format!("no swept parameter named {name:?}")),
        };
        if !range.contains(&value) {
            return Err(format!("{name} must be from {} to {}", range.start(), range.end()));
        }
        *slot = value;
        Ok(())
    }

    /// Every swept parameter at its low and high level, the others at their defaults.
    pub fn one_at_a_time() -> Vec<(SweepPoint, Swept)> {
        let d = Swept::default();
        let mut out = Vec::new();
        let mut add = |parameter: &'static str, values: [f32; 2], set: fn(&mut Swept, f32)| {
            for value in values {
                let mut s = d;
                set(&mut s, value);
                out.push((SweepPoint { parameter, value }, s));
            }
        };
        add("clock_turn_sd_deg", [10.0, 30.0], |s, v| s.clock_turn_sd_deg = v);
        add("reaction_s", [0.5, 1.5], |s, v| s.reaction_s = v);
        add("reach_noise_m", [0.02, 0.08], |s, v| s.reach_noise_m = v);
        add("sweep_speed_m_s", [0.05, 0.20], |s, v| s.sweep_speed_m_s = v);
        add("scan_rate_deg_s", [15.0, 40.0], |s, v| s.scan_rate_deg_s = v);
        add("veer_scale", [0.5, 2.0], |s, v| s.veer_scale = v);
        add("detector_size_scale", [0.5, 1.5], |s, v| s.detector_size_scale = v);
        add("llm_crop_scale", [0.5, 1.5], |s, v| s.llm_crop_scale = v);
        out
    }
}

/// Over-rotation on turns with a stop cue: +17 deg mean, about 4 deg SD (Ahmetovic et al. 2018).
const OVER_ROTATION_DEG: (f64, f64) = (17.0, 4.0);
/// Stature (Pheasant): men 1.755 m (SD 0.07), women 1.625 m (SD 0.065).
const STATURE_M: [(f64, f64); 2] = [(1.755, 0.07), (1.625, 0.065)];
/// Palm breadth (Pheasant): men about 82 mm, women about 73 mm, SD 5 mm.
const PALM_M: [(f64, f64); 2] = [(0.082, 0.005), (0.073, 0.005)];
/// Stride of visually impaired adults 1.14 +/- 0.21 m (Gait & Posture 2010): a step is half.
const STEP_M: (f64, f64) = (0.57, 0.105);
/// Walking with a cane and voice guidance: about 0.55 m/s; spread as blindfolded walking's
/// (0.84 +/- 0.28, a third).
const SPEED_M_S: (f64, f64) = (0.55, 0.18);
/// Walked distance without vision: about 8 % error, no bias (Rieser et al. 1990).
pub const DISTANCE_ERROR_SD: f64 = 0.08;
/// Long-cane obstacle detection 55-66 % (Kim & Wall Emerson 2018).
const CANE_DETECTION: (f64, f64) = (0.55, 0.66);
/// Veering (Kallie, Schrater & Legge 2007: initial heading error + a personal bias + per-step
/// noise, the last the largest). The paper gives the structure; magnitudes scale with
/// [`Swept::veer_scale`].
const INITIAL_HEADING_SD_DEG: f64 = 3.0;
const BIAS_SD_DEG_PER_STEP: f64 = 0.5;
const STEP_NOISE_SD_DEG: f64 = 2.5;

/// What a person walks when meaning to walk `metres` blind.
pub fn walked_distance(metres: f32, rng: &mut Rng) -> f32 {
    let scale = (1.0 + DISTANCE_ERROR_SD * rng.normal()).clamp(0.7, 1.3) as f32;
    metres.max(0.0) * scale
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Person {
    pub height_m: f32,
    pub palm_m: f32,
    pub step_m: f32,
    pub speed_m_s: f32,
    /// This person's mean over-rotation on a turn.
    pub over_rotation_rad: f32,
    pub cane_detection: f64,
    /// Heading bias added at every step.
    pub veer_bias_rad: f32,
    pub initial_heading_sd_rad: f32,
    pub step_noise_sd_rad: f32,
    pub swept: Swept,
}

impl Person {
    pub fn draw(swept: Swept, rng: &mut Rng) -> Person {
        let sex = rng.below(2) as usize;
        let normal = |rng: &mut Rng, (m, sd): (f64, f64)| m + sd * rng.normal();
        let height_m = normal(rng, STATURE_M[sex]).clamp(1.45, 2.0) as f32;
        let palm_m = normal(rng, PALM_M[sex]).clamp(0.06, 0.10) as f32;
        let step_m = (normal(rng, STEP_M) * height_m as f64 / 1.70).clamp(0.30, 0.85) as f32;
        let speed_m_s = normal(rng, SPEED_M_S).clamp(0.25, 1.0) as f32;
        let over_rotation_rad = normal(rng, OVER_ROTATION_DEG).to_radians() as f32;
        let cane_detection = rng.range(CANE_DETECTION.0, CANE_DETECTION.1);
        let v = swept.veer_scale as f64;
        let veer_bias_rad = (BIAS_SD_DEG_PER_STEP * v * rng.normal()).to_radians() as f32;
        Person {
            height_m,
            palm_m,
            step_m,
            speed_m_s,
            over_rotation_rad,
            cane_detection,
            veer_bias_rad,
            initial_heading_sd_rad: (INITIAL_HEADING_SD_DEG * v).to_radians() as f32,
            step_noise_sd_rad: (STEP_NOISE_SD_DEG * v).to_radians() as f32,
            swept,
        }
    }

    /// Forearm length (elbow to wrist), 0.146 of stature (Drillis & Contini).
    pub fn forearm_m(&self) -> f32 {
        super::super::body::FOREARM_RATIO * self.height_m
    }

    /// A walk of `metres` along `heading_rad` as this person sets off: the distance with the
    /// error of walking blind, the heading with an initial error.
    pub fn set_off(&self, heading_rad: f32, metres: f32, rng: &mut Rng) -> (f32, f32) {
        let metres = walked_distance(metres, rng);
        (heading_rad + (self.initial_heading_sd_rad as f64 * rng.normal()) as f32, metres)
    }

    /// The heading after walking `moved_m`: the personal bias and per-step noise of veering.
    pub fn veer(&self, heading_rad: f32, moved_m: f32, rng: &mut Rng) -> f32 {
        let steps = moved_m / self.step_m.max(0.1);
        heading_rad + self.veer_bias_rad * steps + (self.step_noise_sd_rad as f64 * rng.normal() * (steps as f64).sqrt()) as f32
    }

    /// The angle a person turns when asked to turn by `asked_rad`: over-rotation in the turn's
    /// direction plus the clock-reading spread. Small corrections are not over-rotated.
    pub fn executed_turn(&self, asked_rad: f32, rng: &mut Rng) -> f32 {
        if asked_rad.abs() < 10f32.to_radians() {
            return asked_rad;
        }
        let over = self.over_rotation_rad * (asked_rad.abs() / std::f32::consts::FRAC_PI_2).min(1.0);
        asked_rad + asked_rad.signum() * over + (self.swept.clock_turn_sd_deg as f64 * rng.normal()).to_radians() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn people_are_drawn_within_the_published_ranges() {
        let mut rng = Rng::new(5);
        let people: Vec<Person> = (0..400).map(|_| Person::draw(Swept::default(), &mut rng)).collect();
        let mean = |f: &dyn Fn(&Person) -> f32| people.iter().map(f).sum::<f32>() / people.len() as f32;
        assert!((mean(&|p| p.height_m) - 1.69).abs() < 0.02);
        assert!((mean(&|p| p.step_m) - 0.565).abs() < 0.03);
        assert!((mean(&|p| p.speed_m_s) - 0.55).abs() < 0.03);
        assert!((mean(&|p| p.over_rotation_rad.to_degrees()) - 17.0).abs() < 1.0);
        assert!(people.iter().all(|p| (0.55..=0.66).contains(&p.cane_detection)));
        let p = &people[0];
        let mut r = Rng::new(1);
        let turns: Vec<f32> = (0..500).map(|_| p.executed_turn(std::f32::consts::FRAC_PI_2, &mut r)).collect();
        let m = turns.iter().sum::<f32>() / 500.0;
        assert!((m - std::f32::consts::FRAC_PI_2 - p.over_rotation_rad).abs() < 0.05, "over-rotation is in the turn's direction");
        assert_eq!(p.executed_turn(0.05, &mut r), 0.05, "small corrections are made as asked");
    }

    #[test]
    fn a_swept_parameter_is_set_by_name_within_its_range() {
        let mut s = Swept::default();
        assert_eq!(s.set("detector_size_scale", 0.5), Ok(()));
        assert_eq!(s.detector_size_scale, 0.5);
        assert!(s.set("detector_size_scale", f32::NAN).is_err());
        assert!(s.set("reaction_s", -1.0).is_err());
        assert!(s.set("walking_speed", 1.0).is_err());
        for (p, _) in Swept::one_at_a_time() {
            assert_eq!(Swept::default().set(p.parameter, p.value), Ok(()), "{p:?}");
        }
    }

    #[test]
    fn the_sweep_varies_one_parameter_at_a_time() {
        let points = Swept::one_at_a_time();
        assert_eq!(points.len(), 16);
        let d = Swept::default();
        for (p, s) in points {
            let changed = [s.clock_turn_sd_deg != d.clock_turn_sd_deg, s.reaction_s != d.reaction_s, s.reach_noise_m != d.reach_noise_m, s.sweep_speed_m_s != d.sweep_speed_m_s, s.scan_rate_deg_s != d.scan_rate_deg_s, s.veer_scale != d.veer_scale, s.detector_size_scale != d.detector_size_scale, s.llm_crop_scale != d.llm_crop_scale];
            assert_eq!(changed.iter().filter(|c| **c).count(), 1, "{p:?}");
        }
    }
}
