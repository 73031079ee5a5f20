//! Scheduler behaviour, driven in virtual time: offers at the motor loop's 10 Hz, polls every 10 ms.
// Compiled only for tests (declared `#[cfg(test)] mod tests;` in the parent module, and
// gated here too): its unwrap()/expect() calls are test assertions, never in the engine.
#![cfg(test)]

use super::*;
use crate::output::{Priority, Utterance};
use crate::phrase::{Phrase, Side};
use crate::Language;

const EN: Language = Language::English;
const POLL_STEP_MS: u64 = 10;

fn item(class: SpeechClass, phrase: Phrase) -> SpeechItem {
    SpeechItem::new(class, phrase)
}
fn progress(phrase: Phrase) -> SpeechItem {
    item(SpeechClass::Progress, phrase)
}
fn correction(phrase: Phrase) -> SpeechItem {
    item(SpeechClass::Correction, phrase)
}

fn secs(ms: u64) -> f64 {
    ms as f64 / 1000.0
}

/// Drive `s` from `from_ms` to `to_ms`: every 10 ms, offer what `offers(ms)` returns, then poll.
fn simulate(
    s: &mut SpeechScheduler,
    from_ms: u64,
    to_ms: u64,
    mut offers: impl FnMut(u64) -> Vec<SpeechItem>,
) -> Vec<(f64, Utterance)> {
    let mut said = Vec::new();
    for ms in (from_ms..to_ms).step_by(POLL_STEP_MS as usize) {
        let t_s = secs(ms);
        for it in offers(ms) {
            s.offer(t_s, it);
        }
        if let Some(u) = s.poll(t_s, EN) {
            said.push((t_s, u));
        }
    }
    said
}

/// A scheduler that has just said `phrase` at `t_s` (so the channel is busy for its duration).
fn after_saying(t_s: f64, phrase: Phrase) -> SpeechScheduler {
    let mut s = SpeechScheduler::new();
    assert_eq!(s.offer(t_s, progress(phrase)), OfferOutcome::Queued);
    assert!(s.poll(t_s, EN).is_some());
    s
}

fn texts(said: &[(f64, Utterance)]) -> Vec<&str> {
    said.iter().map(|(_, u)| u.text.as_str()).collect()
}

#[test]
fn first_offer_is_said_at_once() {
    let mut s = SpeechScheduler::new();
    s.offer(0.0, progress(Phrase::TurnAndWalk { clock: 2, steps: 4 }));
    let u = s.poll(0.0, EN).expect("said");
    assert_eq!(u.text, "Turn to 2 o'clock. Walk 4 steps.");
    assert_eq!((u.priority, u.interrupt), (Priority::Guidance, false));
    assert_eq!(s.poll(0.0, EN), None);
    assert_eq!(s.next_wakeup_s(), None);
}

#[test]
fn classes_map_to_priorities_and_safety_and_corrections_interrupt_progress() {
    // Said while a progress sentence is still being spoken: safety and corrections cut it off
    // (the user is going wrong now), progress and description wait for it.
    let cases = [
        (SpeechClass::Safety, Priority::Urgent, true),
        (SpeechClass::Correction, Priority::Warning, true),
        (SpeechClass::Progress, Priority::Guidance, false),
        (SpeechClass::Description, Priority::Info, false),
    ];
    for (class, priority, interrupt) in cases {
        let mut s = after_saying(0.0, Phrase::UnmappedAhead);
        s.offer(0.5, item(class, Phrase::StepsLeft { steps: 3 }));
        let wake = s.next_wakeup_s().expect("pending");
        let u = s.poll(wake, EN).expect("said");
        assert_eq!((u.priority, u.interrupt), (priority, interrupt), "{class:?}");
    }
}

#[test]
fn interrupts_come_only_from_safety_and_corrections_in_a_busy_walk() {
    let mut s = SpeechScheduler::new();
    let said = simulate(&mut s, 0, 30_000, |ms| {
        let phase = (ms / 1000) % 6;
        if ms % 100 != 0 {
            return vec![];
        }
        let mut v = vec![progress(Phrase::StepsLeft { steps: (30 - ms / 1000) as u32 })];
        if phase == 2 {
            v.push(correction(Phrase::WrongWay { clock: 6 }));
        }
        if phase == 4 && ms % 1000 == 0 {
            v.push(item(SpeechClass::Safety, Phrase::StopObstacle { label: Some("chair".into()) }));
        }
        if phase == 5 {
            v.push(item(SpeechClass::Description, Phrase::DistanceMetres { metres: 2.0, steps: 3 }));
        }
        v
    });
    assert!(said.iter().any(|(_, u)| u.priority == Priority::Urgent));
    assert!(said.iter().any(|(_, u)| u.priority == Priority::Warning));
    for (_, u) in &said {
        if u.priority == Priority::Urgent {
            assert!(u.interrupt, "{u:?}");
        }
        if u.priority < Priority::Warning {
            assert!(!u.interrupt, "{u:?}");
        }
    }
}

#[test]
fn higher_class_replaces_lower_pending() {
    let mut s = after_saying(0.0, Phrase::UnmappedAhead);
    s.offer(0.1, item(SpeechClass::Description, Phrase::DistanceMetres { metres: 2.0, steps: 3 }));
    s.offer(0.2, progress(Phrase::StepsLeft { steps: 3 }));
    s.offer(0.3, correction(Phrase::WrongWay { clock: 6 }));
    assert_eq!(s.pending_len(), 1);
    let said = simulate(&mut s, 400, 20_000, |_| vec![]);
    assert_eq!(texts(&said), ["Wrong way. Turn back to 6 o'clock."]);
}

#[test]
fn lower_class_waits_behind_higher() {
    let mut s = after_saying(0.0, Phrase::UnmappedAhead); // 8 words: 3.2 s, said as progress
    s.offer(0.1, correction(Phrase::WrongWay { clock: 6 }));
    s.offer(0.2, progress(Phrase::StepsLeft { steps: 3 }));
    let said = simulate(&mut s, 300, 20_000, |_| vec![]);
    assert_eq!(texts(&said), ["Wrong way. Turn back to 6 o'clock.", "3 more steps."]);
    // The correction cuts into the progress sentence at once.
    let correction_at = said[0].0;
    assert!(correction_at <= 0.3 + 1e-9 && said[0].1.interrupt, "{correction_at}");
    // "Wrong way. Turn back to 6 o'clock." is 7 words (2.8 s), then the 1.2 s gap.
    let progress_at = said[1].0;
    assert!(progress_at >= correction_at + 4.0 - 1e-9 && progress_at <= correction_at + 4.01 + 1e-9, "{progress_at}");
}

#[test]
fn newest_of_a_class_replaces_older() {
    let mut s = after_saying(0.0, Phrase::UnmappedAhead);
    s.offer(0.1, progress(Phrase::StepsLeft { steps: 5 }));
    s.offer(0.2, progress(Phrase::StepsLeft { steps: 4 }));
    s.offer(0.3, progress(Phrase::StepsLeft { steps: 3 }));
    let said = simulate(&mut s, 400, 20_000, |_| vec![]);
    assert_eq!(texts(&said), ["3 more steps."]);
}

#[test]
fn gap_counts_from_estimated_end_of_speech() {
    let mut s = after_saying(0.0, Phrase::TurnAndWalk { clock: 2, steps: 4 }); // 7 words: 2.8 s
    s.offer(0.1, progress(Phrase::StepsLeft { steps: 3 }));
    let wake = s.next_wakeup_s().expect("pending");
    assert!((wake - (2.8 + MIN_GAP_S)).abs() < 1e-9, "{wake}");
    assert_eq!(s.poll(wake - 0.01, EN), None);
    assert_eq!(s.poll(wake, EN).map(|u| u.text).as_deref(), Some("3 more steps."));
}

#[test]
fn speech_rate_and_language_change_the_estimate() {
    let mut fast = SpeechScheduler::new();
    fast.set_speech_rate(2.0);
    fast.offer(0.0, progress(Phrase::TurnAndWalk { clock: 2, steps: 4 }));
    assert!(fast.poll(0.0, EN).is_some());
    fast.offer(0.1, progress(Phrase::StepsLeft { steps: 3 }));
    assert!((fast.next_wakeup_s().unwrap_or(f64::NAN) - (1.4 + MIN_GAP_S)).abs() < 1e-9);

    let mut zh = SpeechScheduler::new();
    zh.offer(0.0, progress(Phrase::TurnAndWalk { clock: 2, steps: 4 }));
    assert_eq!(zh.poll(0.0, Language::Mandarin).map(|u| u.text).as_deref(), Some("转到2点钟方向，走4步。"));
    zh.offer(0.1, progress(Phrase::StepsLeft { steps: 3 }));
    assert!((zh.next_wakeup_s().unwrap_or(f64::NAN) - (2.5 + MIN_GAP_S)).abs() < 1e-9);
}

#[test]
fn same_progress_is_not_repeated_within_the_window() {
    let mut s = SpeechScheduler::new();
    let said = simulate(&mut s, 0, 20_000, |ms| {
        if ms % 100 == 0 {
            vec![progress(Phrase::StepsLeft { steps: 3 })]
        } else {
            vec![]
        }
    });
    let times: Vec<f64> = said.iter().map(|(t, _)| *t).collect();
    assert_eq!(times.len(), 3, "{times:?}");
    assert!(times.windows(2).all(|w| w[1] - w[0] >= DEDUPE_WINDOW_S - 1e-9), "{times:?}");
}

#[test]
fn progress_that_comes_back_is_still_a_duplicate() {
    let mut s = after_saying(0.0, Phrase::StepsLeft { steps: 3 });
    assert_eq!(s.offer(3.0, progress(Phrase::StepsLeft { steps: 3 })), OfferOutcome::Duplicate);
    assert_eq!(s.offer(3.1, progress(Phrase::StepsLeft { steps: 2 })), OfferOutcome::Queued);
}

#[test]
fn a_duplicate_drops_the_stale_pending_item_of_its_class() {
    let mut s = after_saying(0.0, Phrase::StepsLeft { steps: 3 });
    s.offer(0.2, progress(Phrase::StepsLeft { steps: 2 }));
    // Noise puts the count back to what was just said: the freshest state is already known.
    assert_eq!(s.offer(0.3, progress(Phrase::StepsLeft { steps: 3 })), OfferOutcome::Duplicate);
    assert_eq!(s.pending_len(), 0);
}

#[test]
fn a_persisting_correction_is_not_nagged_but_restated_after_the_window() {
    let mut s = SpeechScheduler::new();
    let wrong = || vec![correction(Phrase::WrongWay { clock: 6 })];
    let said = simulate(&mut s, 0, 7_900, |ms| if ms % 100 == 0 { wrong() } else { vec![] });
    assert_eq!(said.len(), 1);
    let later = simulate(&mut s, 7_900, 8_500, |ms| if ms % 100 == 0 { wrong() } else { vec![] });
    assert_eq!(later.len(), 1);
}

#[test]
fn a_correction_that_rearose_is_said_again_within_the_window() {
    let mut s = SpeechScheduler::new();
    let wrong = || vec![correction(Phrase::WrongWay { clock: 6 })];
    let first = simulate(&mut s, 0, 2_000, |ms| if ms % 100 == 0 { wrong() } else { vec![] });
    assert_eq!(first.len(), 1);
    // The user turns back (no wrong-way offers for 1.5 s), then goes wrong again.
    let gap = simulate(&mut s, 2_000, 3_500, |_| vec![]);
    assert!(gap.is_empty());
    let again = simulate(&mut s, 3_500, 4_000, |ms| if ms % 100 == 0 { wrong() } else { vec![] });
    assert_eq!(texts(&again), ["Wrong way. Turn back to 6 o'clock."]);
    assert!(again[0].0 < 3.5 + 0.1);
}

#[test]
fn a_safety_flicker_shorter_than_the_absence_is_not_repeated() {
    let mut s = SpeechScheduler::new();
    let stop = item(SpeechClass::Safety, Phrase::StopObstacle { label: None });
    s.offer(0.0, stop.clone());
    assert!(s.poll(0.0, EN).is_some());
    assert_eq!(s.offer(0.5, stop.clone()), OfferOutcome::Duplicate);
    assert_eq!(s.offer(0.5 + REAROSE_ABSENCE_S, stop), OfferOutcome::Queued);
}

#[test]
fn repeat_says_the_last_utterance_again_at_once() {
    let mut s = SpeechScheduler::new();
    assert!(!s.repeat(0.0));
    assert_eq!(s.poll(0.0, EN), None);
    s.offer(0.0, progress(Phrase::StepsLeft { steps: 3 }));
    let first = s.poll(0.0, EN).expect("said");
    assert!(s.repeat(0.5)); // inside the gap and the dedupe window
    assert_eq!(s.next_wakeup_s(), Some(0.5));
    let again = s.poll(0.5, EN).expect("repeated");
    assert_eq!(again.text, first.text);
    assert_eq!((again.priority, again.interrupt), (Priority::Guidance, true));
    assert_eq!(s.poll(0.6, EN), None);
    // A repeat is rendered in the language of the moment.
    assert!(s.repeat(1.0));
    assert_eq!(s.poll(1.0, Language::Mandarin).map(|u| u.text).as_deref(), Some("还有3步。"));
}

#[test]
fn pause_mutes_everything_but_safety_and_resume_restates() {
    let mut s = after_saying(0.0, Phrase::TurnAndWalk { clock: 2, steps: 4 });
    s.offer(0.5, progress(Phrase::StepsLeft { steps: 3 }));
    s.pause();
    assert!(s.is_paused());
    assert_eq!(s.pending_len(), 0);
    assert_eq!(s.offer(5.0, progress(Phrase::StepsLeft { steps: 3 })), OfferOutcome::Muted);
    assert_eq!(s.offer(5.0, correction(Phrase::WrongWay { clock: 6 })), OfferOutcome::Muted);
    assert_eq!(s.poll(10.0, EN), None);
    s.offer(10.0, item(SpeechClass::Safety, Phrase::StopObstacle { label: None }));
    assert_eq!(s.poll(10.0, EN).map(|u| u.priority), Some(Priority::Urgent));
    s.resume();
    // Said before the pause, but the user needs the current instruction now.
    assert_eq!(s.offer(15.0, progress(Phrase::TurnAndWalk { clock: 2, steps: 4 })), OfferOutcome::Queued);
    assert_eq!(s.poll(15.0, EN).map(|u| u.text).as_deref(), Some("Turn to 2 o'clock. Walk 4 steps."));
}

#[test]
fn stop_clears_everything_waiting() {
    let mut s = after_saying(0.0, Phrase::UnmappedAhead);
    s.offer(0.1, progress(Phrase::StepsLeft { steps: 3 }));
    s.offer(0.1, item(SpeechClass::Description, Phrase::NoRouteYet));
    s.pause();
    s.stop();
    assert!(!s.is_paused());
    assert_eq!(s.pending_len(), 0);
    assert_eq!(s.next_wakeup_s(), None);
    assert!(simulate(&mut s, 200, 20_000, |_| vec![]).is_empty());
    assert!(s.repeat(20.0), "the last utterance survives stop");
}

/// Offers alternate between straight ahead and 1 o'clock faster than the dwell.
fn noisy_direction(ms: u64, flip_every_ticks: u64) -> Vec<SpeechItem> {
    if ms % 100 != 0 {
        return vec![];
    }
    let tick = ms / 100;
    if (tick / flip_every_ticks) % 2 == 0 {
        vec![progress(Phrase::WalkAhead { steps: 5 })]
    } else {
        vec![progress(Phrase::TurnAndWalk { clock: 1, steps: 5 })]
    }
}

#[test]
fn noise_between_12_and_1_never_alternates() {
    for flip_every_ticks in 1..=5 {
        let mut s = SpeechScheduler::new();
        let said = simulate(&mut s, 0, 60_000, |ms| noisy_direction(ms, flip_every_ticks));
        assert!(!said.is_empty());
        for (t, u) in &said {
            assert_eq!(u.text, "Straight ahead, 5 steps.", "flip every {flip_every_ticks} ticks, at {t}");
        }
    }
}

#[test]
fn random_sub_dwell_noise_never_alternates() {
    let mut rng = crate::rng::Rng::new(7);
    let mut s = SpeechScheduler::new();
    // Runs of one to five 10 Hz updates (at most 0.5 s), random direction, random steps.
    let mut run_left = 0u64;
    let mut clock = 12u8;
    let said = simulate(&mut s, 0, 120_000, |ms| {
        if ms % 100 != 0 {
            return vec![];
        }
        if run_left == 0 {
            run_left = 1 + (rng.next_u64() % 5);
            clock = if clock == 12 { 1 } else { 12 };
        }
        run_left -= 1;
        vec![progress(Phrase::TurnAndWalk { clock, steps: 5 })]
    });
    let directions: Vec<&str> = texts(&said);
    assert!(directions.iter().all(|t| *t == directions[0]), "{directions:?}");
}

#[test]
fn a_real_one_sector_change_is_said_after_the_dwell() {
    let mut s = after_saying(0.0, Phrase::WalkAhead { steps: 5 });
    let said = simulate(&mut s, 3_000, 6_000, |ms| {
        if ms % 100 == 0 {
            vec![progress(Phrase::TurnAndWalk { clock: 1, steps: 5 })]
        } else {
            vec![]
        }
    });
    assert_eq!(texts(&said), ["Turn to 1 o'clock. Walk 5 steps."]);
    let at = said[0].0;
    assert!(at >= 3.0 + DIRECTION_DWELL_S - 1e-9 && at <= 3.0 + DIRECTION_DWELL_S + 0.011, "{at}");
}

#[test]
fn a_held_direction_wakes_the_engine_without_further_offers() {
    let mut s = after_saying(0.0, Phrase::WalkAhead { steps: 5 });
    s.offer(5.0, progress(Phrase::TurnTo { clock: 1 }));
    let wake = s.next_wakeup_s().expect("pending");
    assert!((wake - 5.6).abs() < 1e-9, "{wake}");
    assert_eq!(s.poll(5.5, EN), None);
    assert_eq!(s.poll(wake, EN).map(|u| u.text).as_deref(), Some("Turn to 1 o'clock."));
}

#[test]
fn a_turn_of_two_sectors_or_more_is_not_held() {
    let mut s = after_saying(0.0, Phrase::WalkAhead { steps: 5 });
    s.offer(5.0, progress(Phrase::TurnAndWalk { clock: 2, steps: 5 }));
    assert_eq!(s.poll(5.0, EN).map(|u| u.text).as_deref(), Some("Turn to 2 o'clock. Walk 5 steps."));
    s.offer(10.0, progress(Phrase::TurnAndWalk { clock: 10, steps: 5 }));
    assert!(s.poll(10.0, EN).is_some());
}

#[test]
fn corrections_go_out_within_100_ms_once_the_channel_is_free() {
    let corrections = [
        Phrase::WrongWay { clock: 1 }, // one sector from the last direction: never held
        Phrase::PassedTurn { clock: 11 },
        Phrase::OffRoute { clock: 1, steps: 2 },
    ];
    for phrase in corrections {
        // "Straight ahead, 5 steps." is 4 words: speech ends at 1.6 s, progress could follow at 2.8 s.
        let mut s = after_saying(0.0, Phrase::WalkAhead { steps: 5 });
        let offered_ms = 1_700;
        let said = simulate(&mut s, offered_ms, 5_000, |ms| {
            let mut v = noisy_direction(ms, 1);
            if ms >= offered_ms && ms % 100 == 0 {
                v.push(correction(phrase.clone()));
            }
            v
        });
        let first = said.first().expect("said");
        assert_eq!(first.1.priority, Priority::Warning, "{phrase:?}");
        assert!(first.0 - secs(offered_ms) <= 0.1 + 1e-9, "{phrase:?} at {}", first.0);
    }
}

#[test]
fn a_newer_correction_cuts_off_an_older_one_but_not_a_safety_message() {
    // The situation the older correction described has been overtaken: say the newer at once.
    let mut s = SpeechScheduler::new();
    s.offer(0.0, correction(Phrase::WrongWay { clock: 6 })); // 7 words: 2.8 s
    assert!(s.poll(0.0, EN).is_some());
    s.offer(0.5, correction(Phrase::PassedTurn { clock: 3 }));
    let u = s.poll(0.5, EN).expect("said at once");
    assert!(u.interrupt && u.text.starts_with("You passed the turn"), "{u:?}");
    // Behind a safety message a correction waits for its end plus the short gap.
    let mut s = SpeechScheduler::new();
    s.offer(0.0, item(SpeechClass::Safety, Phrase::StopObstacle { label: None })); // 6 words: 2.4 s
    assert!(s.poll(0.0, EN).is_some());
    s.offer(0.5, correction(Phrase::WrongWay { clock: 3 }));
    assert_eq!(s.poll(0.5, EN), None);
    let wake = s.next_wakeup_s().expect("pending");
    let spoken_s = estimate_speech_duration_s(&Phrase::StopObstacle { label: None }.text(EN), EN, 1.0);
    assert!((wake - (spoken_s + CORRECTION_GAP_S)).abs() < 1e-9, "{wake} vs {spoken_s}");
}

#[test]
fn safety_is_said_immediately_and_interrupts() {
    let mut s = after_saying(0.0, Phrase::Unreachable { object: "thermos cup".into(), clock: 2, steps: 3 });
    s.offer(0.3, correction(Phrase::WrongWay { clock: 6 }));
    s.offer(0.4, item(SpeechClass::Safety, Phrase::StopObstacle { label: Some("chair".into()) }));
    let u = s.poll(0.4, EN).expect("said at once");
    assert_eq!(u.text, "Stop. Chair right in front of you.");
    assert!(u.interrupt);
}

#[test]
fn memory_is_bounded_under_a_flood_of_offers() {
    let mut s = SpeechScheduler::new();
    let mut said = 0;
    for i in 0..100_000u32 {
        let t_s = f64::from(i) * 0.001;
        let class = SpeechClass::HIGHEST_FIRST[(i % 4) as usize];
        let phrase = match i % 3 {
            0 => Phrase::StepsLeft { steps: i },
            1 => Phrase::ObstacleAhead { label: Some(format!("thing {i}")), keep: Side::Left },
            _ => Phrase::TurnAndWalk { clock: (i % 12) as u8, steps: i },
        };
        s.offer(t_s, item(class, phrase));
        assert!(s.pending_len() <= 4);
        if s.poll(t_s, EN).is_some() {
            said += 1;
        }
        assert!(s.poll(t_s, EN).is_none_or(|u| u.interrupt), "at most one non-safety utterance per instant");
    }
    assert!(s.remembered_len() <= MAX_REMEMBERED_CONTENTS);
    assert!(said > 0);
}

#[test]
fn bad_or_backwards_time_counts_as_no_time_passing() {
    let mut s = SpeechScheduler::new();
    // The very first time may be bad too.
    s.offer(f64::NAN, progress(Phrase::StepsLeft { steps: 3 }));
    assert!(s.poll(f64::NAN, EN).is_some());
    let mut s = after_saying(5.0, Phrase::TurnAndWalk { clock: 2, steps: 4 });
    assert_eq!(s.offer(f64::NAN, progress(Phrase::StepsLeft { steps: 3 })), OfferOutcome::Queued);
    for t_s in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 3.0, -1e300] {
        assert_eq!(s.poll(t_s, EN), None, "{t_s}");
        assert!(s.next_wakeup_s().is_some_and(f64::is_finite));
        assert!(!s.repeat(t_s) || s.poll(t_s, EN).is_some());
    }
    assert_eq!(s.offer(f64::INFINITY, progress(Phrase::StepsLeft { steps: 3 })), OfferOutcome::Queued);
    assert_eq!(s.poll(100.0, EN).map(|u| u.text).as_deref(), Some("3 more steps."));
}

#[test]
fn identical_inputs_give_identical_speech() {
    let run = || {
        let mut s = SpeechScheduler::new();
        simulate(&mut s, 0, 30_000, |ms| {
            let mut v = noisy_direction(ms, 3);
            if ms % 700 == 0 {
                v.push(correction(Phrase::OffRoute { clock: 4, steps: 2 }));
            }
            v
        })
    };
    assert_eq!(run(), run());
}

#[test]
fn speech_said_outside_the_scheduler_counts() {
    let mut s = SpeechScheduler::new();
    let paused = Utterance { text: Phrase::Paused.text(EN), language: EN, priority: Priority::Urgent, interrupt: true, cue: None };
    s.note_spoken(0.0, &Phrase::Paused, &paused); // 5 words: 2.0 s
    s.offer(0.1, progress(Phrase::StepsLeft { steps: 3 }));
    assert!((s.next_wakeup_s().unwrap_or(f64::NAN) - (2.0 + MIN_GAP_S)).abs() < 1e-9);
    assert!(s.repeat(0.2));
    assert_eq!(s.poll(0.2, EN).map(|u| u.text), Some(paused.text));
}

#[test]
fn default_classes() {
    assert_eq!(SpeechClass::for_phrase(&Phrase::StopObstacle { label: None }), SpeechClass::Safety);
    assert_eq!(SpeechClass::for_phrase(&Phrase::WrongWay { clock: 3 }), SpeechClass::Correction);
    assert_eq!(SpeechClass::for_phrase(&Phrase::StepsLeft { steps: 3 }), SpeechClass::Progress);
    assert_eq!(
        SpeechClass::for_phrase(&Phrase::DistanceMetres { metres: 1.0, steps: 2 }),
        SpeechClass::Description
    );
    assert_eq!(SpeechItem::from_phrase(Phrase::NoRouteYet).class, SpeechClass::Progress);
    assert!(SpeechClass::Safety > SpeechClass::Correction && SpeechClass::Progress > SpeechClass::Description);
}
