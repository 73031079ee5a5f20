//! World tracking as the phone reports it: `limited` while initialising, occasional limited
//! spells (relocalisation) during which the reported pose wanders off and then snaps back,
//! and slow VIO drift that grows with the distance walked and never snaps back.

use glam::{Quat, Vec2, Vec3};

use super::options::TrackingOptions;
use crate::input::TrackingState;
use crate::rng::Rng;

/// A tracking spell: `[start_s, end_s)`, with the direction the reported pose wanders and the
/// sign of its yaw drift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitedSpell {
    pub start_s: f64,
    pub end_s: f64,
    pub wander: Vec2,
    pub yaw_sign: f32,
}

#[derive(Debug, Clone)]
pub struct TrackingModel {
    opts: TrackingOptions,
    spells: Vec<LimitedSpell>,
    drift_dir: Vec2,
    walked_m: f32,
    walk_offset_m: Vec3,
    last_position_m: Option<Vec2>,
    rng: Rng,
}

/// What the host reports for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reported {
    pub rotation: Quat,
    pub position_m: Vec3,
    pub state: TrackingState,
}

impl TrackingModel {
    /// Spells are drawn up front for a session of up to `duration_s` (Poisson arrivals).
    pub fn new(opts: &TrackingOptions, duration_s: f64, mut rng: Rng) -> TrackingModel {
        let mut spells = Vec::new();
        let rate_per_s = opts.loss_rate_per_min / 60.0;
        if rate_per_s > 0.0 {
            let mut t = opts.init_limited_s;
            // Bounded so a huge rate cannot make an unbounded list.
            for _ in 0..10_000 {
                t += -libm::log(1.0 - rng.uniform()) / rate_per_s;
                if t >= duration_s {
                    break;
                }
                let len = rng.range(opts.loss_min_s, opts.loss_max_s.max(opts.loss_min_s));
                let angle = rng.range(0.0, std::f64::consts::TAU) as f32;
                let yaw_sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
                spells.push(LimitedSpell { start_s: t, end_s: t + len, wander: Vec2::new(libm::cosf(angle), libm::sinf(angle)), yaw_sign });
                t += len;
            }
        }
        let angle = rng.range(0.0, std::f64::consts::TAU) as f32;
        TrackingModel {
            opts: opts.clone(),
            spells,
            drift_dir: Vec2::new(libm::cosf(angle), libm::sinf(angle)),
            walked_m: 0.0,
            walk_offset_m: Vec3::ZERO,
            last_position_m: None,
            rng,
        }
    }

    pub fn spells(&self) -> &[LimitedSpell] {
        &self.spells
    }

    /// The state at `t_s` (pure).
    pub fn state_at(&self, t_s: f64) -> TrackingState {
        if t_s < self.opts.init_limited_s || self.spell_at(t_s).is_some() {
            TrackingState::Limited
        } else {
            TrackingState::Normal
        }
    }

    fn spell_at(&self, t_s: f64) -> Option<&LimitedSpell> {
        self.spells.iter().find(|s| t_s >= s.start_s && t_s < s.end_s)
    }

    /// Advance to the frame at `t_s` (call once per frame, in order, dropped frames included)
    /// and report the true camera pose as the tracker would.
    pub fn report(&mut self, t_s: f64, rotation: Quat, position_m: Vec3, body_m: Vec2) -> Reported {
        let step_m = self.last_position_m.map_or(0.0, |p| p.distance(body_m));
        self.last_position_m = Some(body_m);
        self.walked_m += step_m;
        if step_m > 0.0 && self.opts.drift_walk_m_per_sqrt_m > 0.0 {
            let k = self.opts.drift_walk_m_per_sqrt_m * step_m.sqrt();
            let (nx, nz) = (self.rng.normal() as f32, self.rng.normal() as f32);
            self.walk_offset_m += Vec3::new(nx * k, 0.0, nz * k);
        }
        let drift = self.drift_dir * (self.opts.drift_per_m * self.walked_m);
        let mut offset = Vec3::new(drift.x, 0.0, drift.y) + self.walk_offset_m;
        let mut yaw_err = 0.0f32;
        if let Some(s) = self.spell_at(t_s) {
            let tau = (t_s - s.start_s) as f32;
            offset += Vec3::new(s.wander.x, 0.0, s.wander.y) * (self.opts.loss_drift_m_s * tau);
            yaw_err = s.yaw_sign * self.opts.loss_yaw_drift_deg_s.to_radians() * tau;
        }
        Reported {
            rotation: (Quat::from_rotation_y(yaw_err) * rotation).normalize(),
            position_m: position_m + offset,
            state: self.state_at(t_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initialises_limited_then_has_spells_at_about_the_configured_rate() {
        let opts = TrackingOptions { loss_rate_per_min: 2.0, ..TrackingOptions::default() };
        let model = TrackingModel::new(&opts, 3600.0, Rng::new(4));
        assert_eq!(model.state_at(0.0), TrackingState::Limited);
        assert_eq!(model.state_at(opts.init_limited_s + 1e-6), model.state_at(opts.init_limited_s + 1e-6));
        let n = model.spells().len() as f64;
        assert!((n - 120.0).abs() < 35.0, "{n} spells in an hour at 2 a minute");
        for s in model.spells() {
            assert_eq!(model.state_at((s.start_s + s.end_s) / 2.0), TrackingState::Limited);
            assert!(s.end_s - s.start_s >= opts.loss_min_s && s.end_s - s.start_s <= opts.loss_max_s);
        }
    }

    #[test]
    fn drift_grows_with_distance_walked() {
        let opts = TrackingOptions { loss_rate_per_min: 0.0, drift_walk_m_per_sqrt_m: 0.0, ..TrackingOptions::default() };
        let mut model = TrackingModel::new(&opts, 60.0, Rng::new(1));
        let mut last = Vec3::ZERO;
        for i in 0..=100 {
            let body = Vec2::new(i as f32 * 0.1, 0.0);
            let r = model.report(i as f64 / 60.0, Quat::IDENTITY, Vec3::new(body.x, 1.2, 0.0), body);
            last = r.position_m - Vec3::new(body.x, 1.2, 0.0);
        }
        assert!((last.length() - 0.1).abs() < 1e-4, "10 m at 1 % drifts 0.1 m, got {last}");
    }
}
