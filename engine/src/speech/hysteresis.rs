//! Direction hysteresis: a new clock direction one sector away from the one the user last heard
//! is said only once it has persisted, so sway across a sector boundary (12 / 1 o'clock) never
//! makes the speech alternate.

use crate::phrase::hour;

/// How long a one-sector change must persist before it is said. Walking sway is about one
/// stride period (roughly 1 s at the study's 0.14 m/s pace, half a second each way), so a real
/// change survives 0.6 s while a sway swing back across the boundary does not.
pub const DIRECTION_DWELL_S: f64 = 0.6;

#[derive(Debug, Clone, Default)]
pub(super) struct DirectionHysteresis {
    /// The clock hour of the last direction the user heard.
    last_spoken_hour: Option<u8>,
    /// The direction stages currently offer, and since when without interruption.
    candidate: Option<(u8, f64)>,
}

impl DirectionHysteresis {
    /// A stage offered a phrase facing `clock` at `now_s`.
    pub(super) fn note_offered(&mut self, clock: u8, now_s: f64) {
        let h = hour(clock);
        if self.candidate.is_none_or(|(c, _)| c != h) {
            self.candidate = Some((h, now_s));
        }
    }

    pub(super) fn note_spoken(&mut self, clock: u8) {
        self.last_spoken_hour = Some(hour(clock));
        self.candidate = None;
    }

    /// The earliest time a phrase facing `clock` may be said: unlimited unless it is exactly one
    /// sector from what was last said. A larger change is a real turn and goes out at once.
    pub(super) fn ready_at_s(&self, clock: u8) -> f64 {
        let h = hour(clock);
        let Some(last) = self.last_spoken_hour else {
            return f64::NEG_INFINITY;
        };
        if sector_distance(h, last) != 1 {
            return f64::NEG_INFINITY;
        }
        match self.candidate {
            Some((c, since_s)) if c == h => since_s + DIRECTION_DWELL_S,
            // Not what stages currently offer: it is stale and must not be said.
            _ => f64::INFINITY,
        }
    }

    pub(super) fn reset(&mut self) {
        *self = DirectionHysteresis::default();
    }
}

/// Sectors between two clock hours the short way round (12 and 1 are one apart).
pub(crate) fn sector_distance(a: u8, b: u8) -> u8 {
    let d = (i16::from(a) - i16::from(b)).rem_euclid(12) as u8;
    d.min(12 - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sector_distance_wraps() {
        assert_eq!(sector_distance(12, 1), 1);
        assert_eq!(sector_distance(1, 12), 1);
        assert_eq!(sector_distance(11, 1), 2);
        assert_eq!(sector_distance(6, 12), 6);
        assert_eq!(sector_distance(3, 3), 0);
    }

    #[test]
    fn one_sector_change_waits_for_dwell() {
        let mut h = DirectionHysteresis::default();
        assert_eq!(h.ready_at_s(1), f64::NEG_INFINITY); // nothing said yet
        h.note_spoken(12);
        h.note_offered(1, 10.0);
        assert!((h.ready_at_s(1) - 10.6).abs() < 1e-9);
        h.note_offered(1, 10.3); // same direction again: still counting from 10.0
        assert!((h.ready_at_s(1) - 10.6).abs() < 1e-9);
        h.note_offered(12, 10.4);
        h.note_offered(1, 10.5); // interrupted: counting restarts
        assert!((h.ready_at_s(1) - 11.1).abs() < 1e-9);
        assert_eq!(h.ready_at_s(2), f64::NEG_INFINITY); // two sectors: a real turn
        assert_eq!(h.ready_at_s(12), f64::NEG_INFINITY); // what was said
    }
}
