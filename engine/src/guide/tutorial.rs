//! The clock-direction tutorial, as in the paper's study procedure: first orientation (the user
//! is asked for a clock direction and hears a tone once they face it), then locomotion (walk a
//! few steps straight ahead and hear the count go down). It runs on the same frames as guidance,
//! so it works on a phone and in the desktop simulated walk alike.
//!
//! A pure state machine: the engine gives it the facing, position and the free floor ahead on
//! each frame; it answers with things to say and earcons to play.

use glam::Vec2;
use serde::{Deserialize, Serialize};

use super::clock::signed_angle_deg;
use crate::phrase::{Phrase, Side};

/// The directions asked for, each relative to where the user faces when asked: a right turn,
/// a turn around, a left turn and a small turn, so every kind of clock turn is practised once.
pub const ORIENTATION_CLOCKS: [u8; 4] = [3, 6, 9, 2];
/// Facing within this of the asked direction counts (the 12 o'clock sector's half width).
pub const ALIGNED_DEG: f32 = 15.0;
/// ...held this long, so a turn sweeping through the direction does not count.
pub const ALIGNED_HOLD_S: f64 = 0.5;
/// A hint ("a little more to your right") after this long without facing it, then as often.
pub const HINT_AFTER_S: f64 = 8.0;
/// A direction not found in this long is left, so the tutorial never gets stuck.
pub const TRIAL_TIMEOUT_S: f64 = 30.0;
/// Steps walked in the locomotion part (fewer when the floor ahead is shorter).
pub const WALK_STEPS: u32 = 4;
/// The free floor that must stay ahead of the last step.
pub const WALK_MARGIN_M: f32 = 0.6;
/// Locomotion needs room for at least this many steps.
pub const MIN_WALK_STEPS: u32 = 2;
/// Walking that does not finish in this long ends the tutorial anyway.
pub const WALK_TIMEOUT_S: f64 = 40.0;
/// A step counts once this fraction of a step length is walked (people shorten the last steps).
const STEP_FRACTION: f32 = 0.8;

/// Earcons the engine asks the host to play (`Output::Earcon`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EarconKind {
    /// The user faces the direction asked for.
    Aligned,
    /// One more step counted.
    Progress,
    /// The tutorial is complete.
    Done,
}

/// What the tutorial wants done on this frame.
#[derive(Debug, Clone, PartialEq)]
pub enum TutorialEvent {
    Say(Phrase),
    Earcon(EarconKind),
    /// The tutorial is over (completed); the engine goes back to idle.
    Finished,
}

/// One frame's view of the user.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TutorialView {
    pub t_s: f64,
    /// Horizontal facing (world x, z), unit length.
    pub facing: Vec2,
    /// Camera position on the floor plane (world x, z).
    pub position_m: Vec2,
    /// Free floor straight ahead (from the traversability grid).
    pub free_ahead_m: f32,
    pub step_length_m: f32,
}

#[derive(Debug, Clone, PartialEq)]
enum Part {
    /// Waiting for the first frame with a facing.
    Starting,
    Orienting { trial: usize, want: Vec2, asked_s: f64, aligned_since_s: Option<f64>, hinted_s: f64 },
    Walking { start_m: Vec2, steps: u32, counted: u32, started_s: f64 },
    Done,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Tutorial {
    part: Part,
    /// Directions faced within the time (of `ORIENTATION_CLOCKS.len()`).
    pub faced: usize,
}

impl Default for Tutorial {
    fn default() -> Self {
        Tutorial::new()
    }
}

impl Tutorial {
    pub fn new() -> Tutorial {
        Tutorial { part: Part::Starting, faced: 0 }
    }

    pub fn finished(&self) -> bool {
        self.part == Part::Done
    }

    /// Where the tutorial is, for the snapshot: `starting`, `orienting`, `walking` or `done`.
    pub fn phase(&self) -> &'static str {
        match self.part {
            Part::Starting => "starting",
            Part::Orienting { .. } => "orienting",
            Part::Walking { .. } => "walking",
            Part::Done => "done",
        }
    }

    pub fn on_frame(&mut self, v: &TutorialView) -> Vec<TutorialEvent> {
        let mut out = Vec::new();
        if !v.facing.is_finite() || v.facing.length_squared() < 0.5 || !v.t_s.is_finite() {
            return out;
        }
        match self.part.clone() {
            Part::Starting => {
                // The first direction is part of the introduction: a separate prompt would cut it off.
                out.push(TutorialEvent::Say(Phrase::TutorialIntro { clock: ORIENTATION_CLOCKS[0] }));
                self.ask(0, v, None);
            }
            Part::Orienting { trial, want, asked_s, aligned_since_s, hinted_s } => {
                let error_deg = signed_angle_deg(v.facing, want);
                if error_deg.abs() <= ALIGNED_DEG {
                    let since = aligned_since_s.unwrap_or(v.t_s);
                    if v.t_s - since >= ALIGNED_HOLD_S {
                        self.faced += 1;
                        out.push(TutorialEvent::Earcon(EarconKind::Aligned));
                        self.next_trial(trial + 1, v, &mut out);
                    } else {
                        self.part = Part::Orienting { trial, want, asked_s, aligned_since_s: Some(since), hinted_s };
                    }
                } else if v.t_s - asked_s >= TRIAL_TIMEOUT_S {
                    out.push(TutorialEvent::Say(Phrase::TutorialSkip));
                    self.next_trial(trial + 1, v, &mut out);
                } else {
                    let hint_due = v.t_s - hinted_s >= HINT_AFTER_S;
                    if hint_due {
                        let side = if error_deg > 0.0 { Side::Right } else { Side::Left };
                        out.push(TutorialEvent::Say(Phrase::TutorialMore { side }));
                    }
                    let hinted_s = if hint_due { v.t_s } else { hinted_s };
                    self.part = Part::Orienting { trial, want, asked_s, aligned_since_s: None, hinted_s };
                }
            }
            Part::Walking { start_m, steps, counted, started_s } => {
                let walked_m = v.position_m.distance(start_m);
                let step_m = v.step_length_m.max(0.2);
                let now = (((walked_m / step_m) + (1.0 - STEP_FRACTION)).floor() as u32).min(steps);
                if now > counted {
                    if now >= steps {
                        out.push(TutorialEvent::Earcon(EarconKind::Done));
                        out.push(TutorialEvent::Say(Phrase::TutorialDone { faced: self.faced, asked: ORIENTATION_CLOCKS.len() }));
                        out.push(TutorialEvent::Finished);
                        self.part = Part::Done;
                        return out;
                    }
                    out.push(TutorialEvent::Earcon(EarconKind::Progress));
                    out.push(TutorialEvent::Say(Phrase::TutorialCount { steps: steps - now }));
                    self.part = Part::Walking { start_m, steps, counted: now, started_s };
                } else if v.t_s - started_s >= WALK_TIMEOUT_S {
                    out.push(TutorialEvent::Say(Phrase::TutorialDone { faced: self.faced, asked: ORIENTATION_CLOCKS.len() }));
                    out.push(TutorialEvent::Finished);
                    self.part = Part::Done;
                }
            }
            Part::Done => {}
        }
        out
    }

    /// Ask for direction `trial`; the prompt goes to `out` (`None`: it was already said).
    fn ask(&mut self, trial: usize, v: &TutorialView, out: Option<&mut Vec<TutorialEvent>>) {
        let clock = ORIENTATION_CLOCKS[trial];
        // 30 degrees an hour, clockwise seen from above. In (x, z) a standard rotation by a
        // positive angle gives a positive `signed_angle_deg`, which is to the user's right.
        let (s, c) = (clock as f32 * 30.0).to_radians().sin_cos();
        let want = Vec2::new(v.facing.x * c - v.facing.y * s, v.facing.x * s + v.facing.y * c);
        if let Some(out) = out {
            out.push(TutorialEvent::Say(Phrase::TutorialTurn { clock }));
        }
        self.part = Part::Orienting { trial, want, asked_s: v.t_s, aligned_since_s: None, hinted_s: v.t_s };
    }

    fn next_trial(&mut self, trial: usize, v: &TutorialView, out: &mut Vec<TutorialEvent>) {
        if trial < ORIENTATION_CLOCKS.len() {
            self.ask(trial, v, Some(out));
            return;
        }
        let room = ((v.free_ahead_m - WALK_MARGIN_M) / v.step_length_m.max(0.2)).floor();
        let steps = if room.is_finite() { (room.max(0.0) as u32).min(WALK_STEPS) } else { 0 };
        if steps < MIN_WALK_STEPS {
            // Never ask someone to walk into something: finish with the orientation part.
            out.push(TutorialEvent::Say(Phrase::TutorialNoRoom { faced: self.faced, asked: ORIENTATION_CLOCKS.len() }));
            out.push(TutorialEvent::Earcon(EarconKind::Done));
            out.push(TutorialEvent::Finished);
            self.part = Part::Done;
            return;
        }
        out.push(TutorialEvent::Say(Phrase::TutorialWalk { steps }));
        self.part = Part::Walking { start_m: v.position_m, steps, counted: 0, started_s: v.t_s };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(t_s: f64, yaw_deg: f32, position_m: Vec2) -> TutorialView {
        // Yaw positive to the right of -z: facing (sin, -cos).
        let r = yaw_deg.to_radians();
        TutorialView { t_s, facing: Vec2::new(r.sin(), -r.cos()), position_m, free_ahead_m: 4.0, step_length_m: 0.5 }
    }

    fn says(events: &[TutorialEvent]) -> Vec<Phrase> {
        events.iter().filter_map(|e| if let TutorialEvent::Say(p) = e { Some(p.clone()) } else { None }).collect()
    }

    #[test]
    fn each_asked_direction_is_to_the_correct_side() {
        let mut t = Tutorial::new();
        let ev = t.on_frame(&view(0.0, 0.0, Vec2::ZERO));
        assert_eq!(says(&ev), vec![Phrase::TutorialIntro { clock: 3 }]);
        let Part::Orienting { want, .. } = t.part else { panic!("orienting") };
        assert!((signed_angle_deg(view(0.0, 0.0, Vec2::ZERO).facing, want) - 90.0).abs() < 0.1, "3 o'clock is 90 degrees right");
        // Facing left of it gets a hint to the right after the hint delay.
        let ev = t.on_frame(&view(HINT_AFTER_S, 40.0, Vec2::ZERO));
        assert_eq!(says(&ev), vec![Phrase::TutorialMore { side: Side::Right }]);
    }

    #[test]
    fn a_full_tutorial_faces_four_directions_then_counts_down() {
        let mut t = Tutorial::new();
        let mut yaw = 0.0_f32;
        let mut t_s = 0.0;
        let mut earcons = Vec::new();
        let mut phrases = Vec::new();
        t.on_frame(&view(t_s, yaw, Vec2::ZERO));
        for clock in ORIENTATION_CLOCKS {
            // Turn there over 1 s, then hold.
            let start = yaw;
            let turn = clock as f32 * 30.0;
            let turn = if turn > 180.0 { turn - 360.0 } else { turn };
            for i in 1..=30 {
                t_s += 1.0 / 30.0;
                yaw = start + turn * (i as f32 / 30.0).min(1.0);
                let ev = t.on_frame(&view(t_s, yaw, Vec2::ZERO));
                earcons.extend(ev.iter().filter(|e| matches!(e, TutorialEvent::Earcon(_))).cloned());
                phrases.extend(says(&ev));
            }
            for _ in 0..20 {
                t_s += 1.0 / 30.0;
                let ev = t.on_frame(&view(t_s, yaw, Vec2::ZERO));
                earcons.extend(ev.iter().filter(|e| matches!(e, TutorialEvent::Earcon(_))).cloned());
                phrases.extend(says(&ev));
            }
        }
        assert_eq!(t.faced, 4, "{phrases:?}");
        assert_eq!(earcons.iter().filter(|e| **e == TutorialEvent::Earcon(EarconKind::Aligned)).count(), 4);
        assert!(phrases.contains(&Phrase::TutorialWalk { steps: 4 }), "{phrases:?}");
        // Walk forward: 3, 2, 1, then done.
        let r = yaw.to_radians();
        let dir = Vec2::new(r.sin(), -r.cos());
        let mut counts = Vec::new();
        let mut finished = false;
        for i in 1..=100 {
            t_s += 0.05;
            let ev = t.on_frame(&view(t_s, yaw, dir * (i as f32 * 0.025)));
            counts.extend(says(&ev));
            finished |= ev.contains(&TutorialEvent::Finished);
        }
        assert!(finished);
        assert_eq!(
            counts,
            vec![
                Phrase::TutorialCount { steps: 3 },
                Phrase::TutorialCount { steps: 2 },
                Phrase::TutorialCount { steps: 1 },
                Phrase::TutorialDone { faced: 4, asked: 4 }
            ]
        );
        assert!(t.finished());
    }

    #[test]
    fn no_room_ahead_skips_walking_and_a_lost_direction_times_out() {
        let mut t = Tutorial::new();
        let mut v = view(0.0, 0.0, Vec2::ZERO);
        v.free_ahead_m = 0.8;
        t.on_frame(&v);
        let mut last = Vec::new();
        for k in 1..=4 {
            v.t_s = k as f64 * (TRIAL_TIMEOUT_S + 0.1);
            last = t.on_frame(&v);
        }
        assert!(says(&last).contains(&Phrase::TutorialNoRoom { faced: 0, asked: 4 }), "{last:?}");
        assert!(last.contains(&TutorialEvent::Finished));
        // Bad frames do nothing.
        let mut t = Tutorial::new();
        assert!(t.on_frame(&TutorialView { facing: Vec2::NAN, ..view(0.0, 0.0, Vec2::ZERO) }).is_empty());
    }
}
