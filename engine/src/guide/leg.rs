//! An exploration leg being walked (see `explore.rs` for how one is chosen): when it is done, and
//! when the user must be turned back toward its end. World (x, z) metres, facing as a unit
//! horizontal vector, angles in degrees.
//!
//! A correction is what costs most on a leg: the user stops to listen, and the turn starts
//! again. So a user still turning toward the end is left alone; only one who walks off, or who
//! stands facing away after the instruction was heard out and the turn stopped, is corrected.

use glam::Vec2;

use super::clock::{clock_hour, signed_angle_deg};

/// A leg not walked in this long is over anyway (the user may not have heard it).
pub const LEG_TIMEOUT_S: f64 = 20.0;
/// A leg is done within this fraction of its length from its end (at least this).
const ARRIVED_FRACTION: f32 = 0.3;
const ARRIVED_MIN_M: f32 = 0.6;
/// Off course: walked this far more than this many degrees away from the leg's end, or
/// (before walking) facing that far away once the instruction was heard out and a moment passed.
const OFF_COURSE_M: f32 = 0.5;
const OFF_COURSE_DEG: f32 = 50.0;
/// "Heard out": this long after the engine's estimate of the end of its speech.
pub const ACT_GRACE_S: f64 = 2.5;
/// A user turning toward the leg's end is not corrected: only when their facing has not come
/// this much closer to it for this long.
const TURN_PROGRESS_DEG: f32 = 5.0;
const TURN_STALLED_S: f64 = 1.5;
/// Corrections on a leg are at least this far apart (each one restarts the leg's clock).
const CORRECTION_INTERVAL_S: f64 = 5.0;
/// A user who walked at least this fraction of the leg (and `STOPPED_AFTER_MIN_M`) toward its
/// end and then stood still this long has walked the steps they were told: they scan where they
/// are. (Waiting for the leg's timeout left them standing for up to 10 s; their steps, not the
/// map, decide where a leg ends, and the next scan sees as well from 1 m short.)
const STOPPED_AFTER_FRACTION: f32 = 0.4;
const STOPPED_AFTER_MIN_M: f32 = 0.8;
const STOPPED_S: f64 = 1.5;
/// Less movement than this is standing (chest sway, turning on the spot).
pub(crate) const STILL_M: f32 = 0.15;
/// A user who heard the leg, turned to within this of its way, and then stood this long
/// without getting this far along it has met something in the way (a cane on a table edge, a
/// bag the map missed). Telling them the same leg again only turns them back into it.
pub(crate) const BLOCKED_FACING_DEG: f32 = 35.0;
pub(crate) const BLOCKED_STILL_S: f64 = 2.5;
const BLOCKED_WALKED_M: f32 = 0.5;

/// A leg toward `end_m`, said (or last corrected) at `said_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExploreLeg {
    end_m: Vec2,
    length_m: f32,
    /// Where the user was when it was said (or last corrected).
    from_m: Vec2,
    said_s: f64,
    /// The smallest angle between the user's facing and the way to the end since the leg was
    /// said, and when it last came `TURN_PROGRESS_DEG` closer.
    best_off_deg: f32,
    improved_s: f64,
    /// Where the user last moved `STILL_M` from, and when.
    moved_at_m: Vec2,
    moved_s: f64,
    /// When the leg (or its last correction) was first known to be heard out.
    heard_s: Option<f64>,
}

/// What a pose on the leg means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegStep {
    OnCourse,
    /// At (or near) the end, or out of time: scan here.
    Done,
    /// Turn back toward the end: this clock hour from the present facing, this far to go.
    Correct { clock: u8, to_end_m: f32 },
    /// Stopped facing the leg's way, as at an obstacle: this way (unit world x, z) is blocked.
    Blocked { toward: Vec2 },
}

impl ExploreLeg {
    pub fn new(end_m: Vec2, length_m: f32, from_m: Vec2, said_s: f64) -> ExploreLeg {
        ExploreLeg { end_m, length_m, from_m, said_s, best_off_deg: f32::INFINITY, improved_s: said_s, moved_at_m: from_m, moved_s: said_s, heard_s: None }
    }

    /// Where the leg ends (world x, z).
    pub fn end_m(&self) -> Vec2 {
        self.end_m
    }

    /// The body at `body_m` facing `facing` at `t_s`; `heard`: the last utterance has been heard
    /// out. A correction restarts the leg from here.
    pub fn on_pose(&mut self, t_s: f64, body_m: Vec2, facing: Vec2, heard: bool) -> LegStep {
        let to_end = self.end_m - body_m;
        // Never more than half the leg: a short leg around a chair would be over the moment it
        // is said, and the next one planned to the same turn again, frame after frame.
        let arrived = to_end.length() <= (ARRIVED_FRACTION * self.length_m).max(ARRIVED_MIN_M).min(0.5 * self.length_m);
        if body_m.distance(self.moved_at_m) >= STILL_M {
            self.moved_at_m = body_m;
            self.moved_s = t_s;
        }
        let walked_m = (body_m - self.from_m).dot((self.end_m - self.from_m).normalize_or_zero());
        let stopped = walked_m >= (STOPPED_AFTER_FRACTION * self.length_m).max(STOPPED_AFTER_MIN_M) && t_s - self.moved_s >= STOPPED_S;
        if arrived || stopped || t_s - self.said_s >= LEG_TIMEOUT_S {
            return LegStep::Done;
        }
        let off_deg = signed_angle_deg(facing, to_end);
        if off_deg.abs() < self.best_off_deg - TURN_PROGRESS_DEG {
            self.best_off_deg = off_deg.abs();
            self.improved_s = t_s;
        }
        // Judged from the latest of: the leg heard out, the turn ended, the user last moved.
        // Standing while listening, or while still turning toward the leg, is not being blocked.
        if heard && self.heard_s.is_none() {
            self.heard_s = Some(t_s);
        }
        let still_since_s = self.moved_s.max(self.improved_s).max(self.heard_s.unwrap_or(f64::INFINITY));
        if heard && self.best_off_deg <= BLOCKED_FACING_DEG && walked_m < BLOCKED_WALKED_M && t_s - still_since_s >= BLOCKED_STILL_S {
            if let Some(toward) = to_end.try_normalize() {
                return LegStep::Blocked { toward };
            }
        }
        let moved = body_m - self.from_m;
        let walking_off = moved.length() >= OFF_COURSE_M && signed_angle_deg(moved, to_end).abs() > OFF_COURSE_DEG;
        let turning_toward = t_s - self.improved_s < TURN_STALLED_S;
        let facing_off = off_deg.abs() > OFF_COURSE_DEG && !turning_toward && moved.length() < OFF_COURSE_M;
        if heard && t_s - self.said_s >= CORRECTION_INTERVAL_S && (walking_off || facing_off) {
            *self = ExploreLeg::new(self.end_m, self.length_m, body_m, t_s);
            return LegStep::Correct { clock: clock_hour(off_deg), to_end_m: to_end.length() };
        }
        LegStep::OnCourse
    }
}

/// A leg's instruction offered and not yet said (it waits while something else is said). The
/// clock hour is the way relative to where the user faced when it was offered; one who turns
/// meanwhile (a sidestep round what stopped them, the end of an earlier turn) would take it
/// from where they face once they hear it. The study's participant sidestepped while "Turn to
/// 11 o'clock" waited behind "That is a coffee mug, not the thermos cup.", then heard it facing
/// 135 degrees away from where it was meant, and walked off the other way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnsaidLeg {
    /// The way to walk (world, unit).
    pub direction: Vec2,
    pub clock: u8,
    pub steps: u32,
    pub then_scan: bool,
    /// Said as a way round what stopped the user.
    pub detour: bool,
}

impl UnsaidLeg {
    pub fn phrase(&self) -> crate::phrase::Phrase {
        let UnsaidLeg { clock, steps, then_scan, .. } = *self;
        if self.detour {
            crate::phrase::Phrase::Detour { clock, steps, then_scan }
        } else {
            crate::phrase::Phrase::Explore { clock, steps, then_scan }
        }
    }

    /// The instruction again, its clock hour from `facing` (world, unit), if that hour differs
    /// from the one waiting.
    pub fn reaimed(&mut self, facing: Vec2) -> Option<crate::phrase::Phrase> {
        let clock = clock_hour(signed_angle_deg(facing, self.direction));
        (clock != self.clock).then(|| {
            self.clock = clock;
            self.phrase()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Facing `deg` degrees clockwise from north (-z).
    fn facing(deg: f32) -> Vec2 {
        let r = deg.to_radians();
        Vec2::new(r.sin(), -r.cos())
    }

    /// A 4 m leg due east from the origin, said at 0 s.
    fn east_leg() -> ExploreLeg {
        ExploreLeg::new(Vec2::new(4.0, 0.0), 4.0, Vec2::ZERO, 0.0)
    }

    #[test]
    fn a_user_turning_slowly_toward_the_end_is_not_corrected() {
        let mut leg = east_leg();
        // Facing north, listening until it is heard out at 4 s, then turning right at 20
        // degrees a second from 4.5 s (a slow turn: 4.5 s for the quarter turn).
        let mut t = 0.0;
        while t < 11.0 {
            let deg = (20.0 * (t - 4.5) as f32).clamp(0.0, 90.0);
            assert_eq!(leg.on_pose(t, Vec2::ZERO, facing(deg), t > 4.0), LegStep::OnCourse, "at {t:.2}");
            t += 1.0 / 30.0;
        }
    }

    #[test]
    fn a_user_standing_faced_away_after_hearing_it_is_turned_back() {
        let mut leg = east_leg();
        let mut said = None;
        let mut t = 0.0;
        while t < 10.0 && said.is_none() {
            if let LegStep::Correct { clock, to_end_m } = leg.on_pose(t, Vec2::ZERO, facing(0.0), t > 3.0) {
                said = Some((t, clock, to_end_m));
            }
            t += 1.0 / 30.0;
        }
        let (at, clock, to_end_m) = said.expect("a correction");
        assert!((CORRECTION_INTERVAL_S..CORRECTION_INTERVAL_S + 0.1).contains(&at), "{at}");
        assert_eq!(clock, 3);
        assert!((to_end_m - 4.0).abs() < 1e-3);
        // The next one no sooner than the interval after it.
        assert_eq!(leg.on_pose(at + 1.0, Vec2::ZERO, facing(0.0), true), LegStep::OnCourse);
    }

    #[test]
    fn walking_off_is_corrected_and_walking_on_ends_the_leg() {
        let mut leg = east_leg();
        // Walked 1 m north instead.
        assert_eq!(leg.on_pose(6.0, Vec2::new(0.0, -1.0), facing(0.0), true), LegStep::Correct { clock: 3, to_end_m: 17f32.sqrt() });
        let mut leg = east_leg();
        assert_eq!(leg.on_pose(6.0, Vec2::new(2.0, 0.0), facing(90.0), true), LegStep::OnCourse);
        assert_eq!(leg.on_pose(9.0, Vec2::new(3.0, 0.1), facing(90.0), true), LegStep::Done);
        let mut leg = east_leg();
        assert_eq!(leg.on_pose(LEG_TIMEOUT_S, Vec2::ZERO, facing(90.0), true), LegStep::Done, "out of time");
    }

    #[test]
    fn a_user_who_walked_their_steps_and_stopped_short_scans_there() {
        // Walked 2 of the 4 m (short steps) in 5 s, then stands.
        let mut leg = east_leg();
        let mut t = 0.0;
        while t < 5.0 {
            let x = (t as f32 - 1.0).clamp(0.0, 4.0) * 0.5;
            assert_eq!(leg.on_pose(t, Vec2::new(x, 0.0), facing(90.0), t > 1.0), LegStep::OnCourse, "walking at {t:.2}");
            t += 1.0 / 30.0;
        }
        let at = Vec2::new(2.0, 0.0);
        assert_eq!(leg.on_pose(t + STOPPED_S - 0.2, at, facing(90.0), true), LegStep::OnCourse, "a pause is not yet a stop");
        assert_eq!(leg.on_pose(t + STOPPED_S + 0.1, at, facing(90.0), true), LegStep::Done);
        // Standing still before walking a step, or after a step only, is not the end of a leg.
        let mut leg = east_leg();
        assert_eq!(leg.on_pose(4.0, Vec2::new(0.5, 0.0), facing(90.0), true), LegStep::OnCourse);
        assert_eq!(leg.on_pose(8.0, Vec2::new(0.5, 0.0), facing(90.0), true), LegStep::OnCourse);
    }

    #[test]
    fn standing_facing_the_leg_after_hearing_it_is_being_blocked() {
        // Turned to face east by 2 s, heard out at 3 s, then stopped by something 0.2 m on.
        let mut leg = east_leg();
        let mut t = 0.0;
        let mut blocked = None;
        while t < 8.0 && blocked.is_none() {
            let deg = (45.0 * t as f32).clamp(0.0, 90.0);
            let x = ((t as f32 - 3.0) * 0.4).clamp(0.0, 0.2);
            match leg.on_pose(t, Vec2::new(x, 0.0), facing(deg), t >= 3.0) {
                LegStep::Blocked { toward } => blocked = Some((t, toward)),
                step => assert_eq!(step, LegStep::OnCourse, "at {t:.2}"),
            }
            t += 1.0 / 30.0;
        }
        let (at, toward) = blocked.expect("blocked");
        // Counted from the last movement (the 0.2 m, done by 3.5 s), not from hearing it.
        assert!((3.4 + BLOCKED_STILL_S..3.5 + BLOCKED_STILL_S + 0.1).contains(&at), "{at}");
        assert!(toward.distance(Vec2::X) < 1e-3, "{toward}");
        // Standing as long while facing away (not yet turned) is not being blocked.
        let mut leg = east_leg();
        for k in 0..200 {
            let step = leg.on_pose(k as f64 * 0.05, Vec2::ZERO, facing(-90.0), true);
            assert!(!matches!(step, LegStep::Blocked { .. }), "{step:?}");
        }
        // Nor is a pause after walking most of the way (that is a stop short: scan there).
        let mut leg = east_leg();
        assert_eq!(leg.on_pose(1.0, Vec2::ZERO, facing(90.0), true), LegStep::OnCourse);
        assert_eq!(leg.on_pose(2.0, Vec2::new(2.0, 0.0), facing(90.0), true), LegStep::OnCourse);
        assert_eq!(leg.on_pose(5.0, Vec2::new(2.0, 0.0), facing(90.0), true), LegStep::Done);
    }

    #[test]
    fn a_short_leg_is_not_over_before_it_is_walked() {
        // A 0.4 m step around a chair: within the usual 0.6 m tolerance from its start.
        let mut leg = ExploreLeg::new(Vec2::new(0.4, 0.0), 0.4, Vec2::ZERO, 0.0);
        assert_eq!(leg.on_pose(0.1, Vec2::ZERO, facing(90.0), false), LegStep::OnCourse);
        assert_eq!(leg.on_pose(3.0, Vec2::new(0.25, 0.0), facing(90.0), true), LegStep::Done);
    }

    #[test]
    fn nothing_is_corrected_before_the_instruction_is_heard_out() {
        let mut leg = east_leg();
        for k in 0..300 {
            assert_eq!(leg.on_pose(k as f64 * 0.05, Vec2::new(0.0, -1.0), facing(0.0), false), LegStep::OnCourse);
        }
    }
}
