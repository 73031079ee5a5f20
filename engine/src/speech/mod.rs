//! Speech scheduling: which guidance sentence to say, and when.
//!
//! Stages offer [`SpeechItem`]s (a [`Phrase`](crate::phrase::Phrase) and a [`SpeechClass`]) as
//! often as they like (the motor loop runs at about 10 Hz); the [`SpeechScheduler`] decides what
//! is actually said: safety > correction > progress > description, a minimum gap between
//! utterances counted from the estimated end of speech, no repetition of the same content within
//! a window, and hysteresis so sway never makes it alternate between two clock directions
//! (DESIGN.md 1.10, paper 4.5). Deterministic: time only arrives as `t_s`.
//!
//! ```
//! use touvigation::phrase::Phrase;
//! use touvigation::speech::{SpeechClass, SpeechItem, SpeechScheduler};
//! use touvigation::Language;
//!
//! let mut speech = SpeechScheduler::new();
//! speech.offer(0.0, SpeechItem::new(SpeechClass::Progress, Phrase::TurnAndWalk { clock: 2, steps: 4 }));
//! let said = speech.poll(0.0, Language::English).map(|u| u.text);
//! assert_eq!(said.as_deref(), Some("Turn to 2 o'clock. Walk 4 steps."));
//! ```

mod class;
mod duration;
mod hysteresis;
mod memory;
mod scheduler;
#[cfg(test)]
mod tests;

pub use class::{SpeechClass, SpeechItem};
pub(crate) use class::spoken_direction;
pub(crate) use hysteresis::sector_distance;
pub use duration::{estimate_speech_duration_s, ENGLISH_WORDS_PER_S, MANDARIN_UNITS_PER_S};
pub use hysteresis::DIRECTION_DWELL_S;
pub use memory::MAX_REMEMBERED_CONTENTS;
pub use scheduler::{
    OfferOutcome, SpeechScheduler, CORRECTION_GAP_S, DEDUPE_WINDOW_S, MIN_GAP_S, REAROSE_ABSENCE_S,
};
