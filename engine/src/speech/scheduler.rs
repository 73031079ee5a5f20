//! The speech scheduler: stages offer, the engine polls.

use crate::output::{Priority, Utterance};
use crate::phrase::Phrase;
use crate::Language;

use super::class::{held_direction, spoken_direction, SpeechClass, SpeechItem};
use super::duration::estimate_speech_duration_s;
use super::hysteresis::DirectionHysteresis;
use super::memory::{ContentMemory, History};

/// Silence after progress or description speech ends before the next progress or description
/// starts. Sentences closer than about a second run together and the listener loses the step
/// count; at the study's 0.14 m/s a step takes several seconds, so no count is skipped.
pub const MIN_GAP_S: f64 = 1.2;
/// Silence before a correction. Just enough to separate it from the previous sentence: a
/// deviation must be answered within 100 ms once the channel is free (paper 4.3.3).
pub const CORRECTION_GAP_S: f64 = 0.1;
/// The same content is not said again within this window unless asked (repeat) or, for safety
/// and corrections, the situation went away and came back. Long enough to cover a few step
/// updates at walking pace, short enough to restate an instruction the user has not followed.
pub const DEDUPE_WINDOW_S: f64 = 8.0;
/// A safety or correction content that has not been offered for this long went away; when it is
/// offered again the situation re-arose and it is said even within the dedupe window. Stages
/// offer at about 10 Hz, so ten missed updates mean it really stopped.
pub const REAROSE_ABSENCE_S: f64 = 1.0;

/// What became of an offer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OfferOutcome {
    /// Waiting to be said (it may still be replaced by something fresher or more important).
    Queued,
    /// Said recently: nothing to say. Pending items of its class are dropped, since this is the
    /// freshest state and the user already knows it.
    Duplicate,
    /// Paused: only safety speaks, everything else is dropped.
    Muted,
    /// Not said at the user's verbosity setting.
    Omitted,
}

#[derive(Debug, Clone, PartialEq)]
struct LastSpoken {
    phrase: Phrase,
    priority: Priority,
}

/// Decides what to say and when. One pending phrase per class, a bounded content memory: memory
/// does not grow with the number of offers.
#[derive(Debug, Clone)]
pub struct SpeechScheduler {
    now_s: f64,
    clock_started: bool,
    speech_rate: f32,
    verbosity: crate::config::Verbosity,
    /// The freshest offer of each class, indexed by `SpeechClass::index`.
    pending: [Option<Phrase>; 4],
    repeat_requested: bool,
    last_spoken: Option<LastSpoken>,
    /// Estimated end of the current or last utterance.
    speaking_until_s: f64,
    paused: bool,
    memory: ContentMemory,
    direction: DirectionHysteresis,
}

impl Default for SpeechScheduler {
    fn default() -> Self {
        SpeechScheduler::new()
    }
}

impl SpeechScheduler {
    pub fn new() -> SpeechScheduler {
        SpeechScheduler {
            now_s: 0.0,
            clock_started: false,
            speech_rate: 1.0,
            verbosity: crate::config::Verbosity::Normal,
            pending: [None, None, None, None],
            repeat_requested: false,
            last_spoken: None,
            speaking_until_s: f64::NEG_INFINITY,
            paused: false,
            memory: ContentMemory::default(),
            direction: DirectionHysteresis::default(),
        }
    }

    /// The host's speech rate multiplier (`Config::speech_rate`), used to estimate durations.
    pub fn set_speech_rate(&mut self, speech_rate: f32) {
        self.speech_rate = speech_rate;
    }

    pub fn set_verbosity(&mut self, verbosity: crate::config::Verbosity) {
        self.verbosity = verbosity;
    }

    /// A stage would like `item` said. Offer as often as the state is updated: the scheduler
    /// keeps only the freshest item of each class and drops lower classes when a higher one
    /// arrives. `t_s` that is not finite or goes backwards counts as no time passing.
    pub fn offer(&mut self, t_s: f64, item: SpeechItem) -> OfferOutcome {
        let now_s = self.advance(t_s);
        if self.paused && item.class != SpeechClass::Safety {
            return OfferOutcome::Muted;
        }
        if !self.verbosity.says(&item.phrase) {
            return OfferOutcome::Omitted;
        }
        if let Some(clock) = held_direction(&item.phrase) {
            self.direction.note_offered(clock, now_s);
            self.drop_pending_directions_except(clock);
        }
        let history = self.memory.note_offered(&item.phrase, now_s, DEDUPE_WINDOW_S);
        let slot = item.class.index();
        if is_duplicate(item.class, history, now_s) {
            self.pending[slot] = None;
            return OfferOutcome::Duplicate;
        }
        for lower in &mut self.pending[..slot] {
            *lower = None;
        }
        self.pending[slot] = Some(item.phrase);
        OfferOutcome::Queued
    }

    /// When the host will have finished saying everything emitted so far (estimated).
    pub fn speaking_until_s(&self) -> f64 {
        self.speaking_until_s
    }

    /// What to say at `t_s`, if anything. Call after offers and whenever `next_wakeup_s` is due;
    /// at most one utterance comes out per call.
    pub fn poll(&mut self, t_s: f64, language: Language) -> Option<Utterance> {
        self.poll_spoken(t_s, language).map(|(_, u)| u)
    }

    /// Like `poll`, with the phrase that was said: stages judge the user against what they
    /// actually heard, not against what was offered.
    pub fn poll_spoken(&mut self, t_s: f64, language: Language) -> Option<(Phrase, Utterance)> {
        let now_s = self.advance(t_s);
        let (phrase, priority, interrupt) = self.take_due(now_s)?;
        let u = self.speak(now_s, phrase.clone(), priority, interrupt, language);
        Some((phrase, u))
    }

    /// When `poll` will next have something to say (never earlier than the latest `t_s`), or
    /// `None` when nothing is waiting.
    pub fn next_wakeup_s(&self) -> Option<f64> {
        if self.pending[SpeechClass::Safety.index()].is_some() || self.repeat_due() {
            return Some(self.now_s);
        }
        SpeechClass::HIGHEST_FIRST
            .iter()
            .filter_map(|&class| self.pending[class.index()].as_ref().map(|p| self.ready_at_s(class, p)))
            .filter(|t| *t < f64::INFINITY)
            .reduce(f64::min)
            .map(|t| t.max(self.now_s))
    }

    /// Say the last utterance again at the next poll, even though it is a duplicate and even
    /// inside the gap: the user asked. Returns false when nothing has been said yet.
    pub fn repeat(&mut self, t_s: f64) -> bool {
        self.advance(t_s);
        self.repeat_requested = self.last_spoken.is_some();
        self.repeat_requested
    }

    /// Only safety speaks until `resume`; everything else waiting is dropped (stages re-offer
    /// the current state at their next update).
    pub fn pause(&mut self) {
        self.paused = true;
        self.repeat_requested = false;
        for class in [SpeechClass::Correction, SpeechClass::Progress, SpeechClass::Description] {
            self.pending[class.index()] = None;
        }
    }

    /// Speech resumes. What was said before the pause may be said again at once: the user has
    /// probably moved, and needs the current instruction rather than silence.
    pub fn resume(&mut self) {
        self.paused = false;
        self.memory.clear();
        self.direction.reset();
    }

    /// The task ended: nothing waiting is said and the next task starts with a clean memory.
    /// The last utterance is kept so `repeat` still works.
    pub fn stop(&mut self) {
        self.pending = [None, None, None, None];
        self.repeat_requested = false;
        self.paused = false;
        self.memory.clear();
        self.direction.reset();
    }

    /// Tell the scheduler about speech the engine emitted directly (command replies such as
    /// "Paused."), so gaps, deduplication and `repeat` account for it.
    pub fn note_spoken(&mut self, t_s: f64, phrase: &Phrase, utterance: &Utterance) {
        let now_s = self.advance(t_s);
        self.record_spoken(now_s, phrase, utterance);
    }

    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Items waiting to be said (at most one per class).
    pub fn pending_len(&self) -> usize {
        self.pending.iter().flatten().count()
    }

    /// Contents in the deduplication memory (bounded by `MAX_REMEMBERED_CONTENTS`).
    pub fn remembered_len(&self) -> usize {
        self.memory.len()
    }

    /// Session time as the scheduler sees it: the latest finite `t_s`, never going back.
    fn advance(&mut self, t_s: f64) -> f64 {
        if t_s.is_finite() && (!self.clock_started || t_s > self.now_s) {
            self.now_s = t_s;
            self.clock_started = true;
        }
        self.now_s
    }

    fn repeat_due(&self) -> bool {
        self.repeat_requested && self.last_spoken.is_some()
    }

    /// The item to say now: safety first, then a requested repeat, then the highest class that
    /// is past its gap and hysteresis.
    fn take_due(&mut self, now_s: f64) -> Option<(Phrase, Priority, bool)> {
        if let Some(phrase) = self.pending[SpeechClass::Safety.index()].take() {
            return Some((phrase, SpeechClass::Safety.priority(), true));
        }
        if std::mem::take(&mut self.repeat_requested) {
            if let Some(last) = &self.last_spoken {
                // A reply to the user's command: cut off whatever is being said.
                return Some((last.phrase.clone(), last.priority, true));
            }
        }
        let class = [SpeechClass::Correction, SpeechClass::Progress, SpeechClass::Description]
            .into_iter()
            .find(|&c| self.pending[c.index()].as_ref().is_some_and(|p| self.ready_at_s(c, p) <= now_s))?;
        let phrase = self.pending[class.index()].take()?;
        // A correction that cuts into progress or description speech says so to the host.
        let interrupt = class == SpeechClass::Correction && now_s < self.speaking_until_s;
        Some((phrase, class.priority(), interrupt))
    }

    /// Whether what is being said now (if anything) is less than a safety message: a correction
    /// must not wait for it (the user is going wrong now: a step count, or an older correction
    /// the situation has overtaken, can be cut off; a safety message cannot).
    fn speaking_below_safety(&self, now_s: f64) -> bool {
        now_s < self.speaking_until_s && self.last_spoken.as_ref().is_some_and(|l| l.priority < Priority::Urgent)
    }

    /// The earliest time a pending `phrase` of `class` may be said: after the class's gap from
    /// the end of the last speech and, for directions, after the hysteresis dwell.
    fn ready_at_s(&self, class: SpeechClass, phrase: &Phrase) -> f64 {
        let gap_ready_s = match class {
            SpeechClass::Safety => f64::NEG_INFINITY,
            SpeechClass::Correction if self.speaking_below_safety(self.now_s) => f64::NEG_INFINITY,
            SpeechClass::Correction => self.speaking_until_s + CORRECTION_GAP_S,
            SpeechClass::Progress | SpeechClass::Description => self.speaking_until_s + MIN_GAP_S,
        };
        let direction_ready_s = held_direction(phrase).map_or(f64::NEG_INFINITY, |c| self.direction.ready_at_s(c));
        gap_ready_s.max(direction_ready_s)
    }

    /// A newer direction makes pending phrases facing another way stale, whatever their class.
    fn drop_pending_directions_except(&mut self, clock: u8) {
        for slot in &mut self.pending {
            let stale = slot
                .as_ref()
                .and_then(held_direction)
                .is_some_and(|c| crate::phrase::hour(c) != crate::phrase::hour(clock));
            if stale {
                *slot = None;
            }
        }
    }

    fn speak(&mut self, now_s: f64, phrase: Phrase, priority: Priority, interrupt: bool, language: Language) -> Utterance {
        let utterance = Utterance { text: phrase.text(language), language, priority, interrupt, cue: phrase.cue() };
        self.record_spoken(now_s, &phrase, &utterance);
        utterance
    }

    fn record_spoken(&mut self, now_s: f64, phrase: &Phrase, utterance: &Utterance) {
        // An interrupting utterance starts now; any other is queued by the host behind what is
        // still being said.
        let start_s = if utterance.interrupt { now_s } else { now_s.max(self.speaking_until_s) };
        let duration_s = estimate_speech_duration_s(&utterance.text, utterance.language, self.speech_rate);
        self.speaking_until_s = start_s + duration_s;
        self.memory.note_spoken(phrase, now_s, DEDUPE_WINDOW_S);
        if let Some(clock) = spoken_direction(phrase) {
            self.direction.note_spoken(clock);
            // The user now faces by this direction; older offers pointing elsewhere are stale.
            self.drop_pending_directions_except(clock);
        }
        self.last_spoken = Some(LastSpoken { phrase: phrase.clone(), priority: utterance.priority });
    }
}

/// Said within the window, and (for safety and corrections) not a situation that went away and
/// came back.
fn is_duplicate(class: SpeechClass, history: History, now_s: f64) -> bool {
    let spoken_recently = history.last_spoken_s.is_some_and(|s| now_s - s < DEDUPE_WINDOW_S);
    let urgent = matches!(class, SpeechClass::Safety | SpeechClass::Correction);
    let rearose = urgent && history.previous_offer_s.is_none_or(|o| now_s - o >= REAROSE_ABSENCE_S);
    spoken_recently && !rearose
}
