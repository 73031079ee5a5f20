//! Engine configuration, fixed at construction (settings inputs may change some of it later).

use serde::{Deserialize, Serialize};

pub const MIN_USER_HEIGHT_M: f32 = 1.0;
pub const MAX_USER_HEIGHT_M: f32 = 2.3;

/// Languages the engine phrases guidance in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Language {
    #[default]
    #[serde(rename = "en")]
    English,
    #[serde(rename = "zh")]
    Mandarin,
}

/// How much the engine says beyond what the user must act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verbosity {
    /// Only what to do now: no look-ahead turns ("Then turn to 3 o'clock") and no progress of
    /// identification ("Checking...", "That is a mug, not the thermos cup").
    Brief,
    #[default]
    Normal,
    /// Every step of a countdown, not only 10, 5, 4, 3, 2 and 1.
    Detailed,
}

impl Verbosity {
    /// Whether a phrase is said at this verbosity (safety and corrections always are).
    pub fn says(self, phrase: &crate::phrase::Phrase) -> bool {
        use crate::phrase::Phrase;
        match phrase {
            Phrase::ThenTurn { .. } | Phrase::Checking { .. } | Phrase::NotIt { .. } => self != Verbosity::Brief,
            Phrase::StepsLeft { steps } => self == Verbosity::Detailed || crate::guide::walk::SPOKEN_COUNTS.contains(steps),
            _ => true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Config {
    /// Standing height of the user; body proportions (chest, reach, step) scale from it.
    pub user_height_m: f32,
    pub language: Language,
    /// Seeds every stochastic choice the engine makes, so replays are identical.
    pub seed: u64,
    /// Speech rate multiplier the host applies; the scheduler uses it to estimate how long speech lasts.
    pub speech_rate: f32,
    pub verbosity: Verbosity,
}

impl Default for Config {
    fn default() -> Self {
        Config { user_height_m: 1.70, language: Language::English, seed: 0, speech_rate: 1.0, verbosity: Verbosity::Normal }
    }
}

impl Config {
    /// A config with out-of-range fields clamped into range (construction never fails).
    pub fn sanitized(mut self) -> Config {
        if !self.user_height_m.is_finite() {
            self.user_height_m = Config::default().user_height_m;
        }
        self.user_height_m = self.user_height_m.clamp(MIN_USER_HEIGHT_M, MAX_USER_HEIGHT_M);
        if !self.speech_rate.is_finite() {
            self.speech_rate = 1.0;
        }
        self.speech_rate = self.speech_rate.clamp(0.25, 4.0);
        self
    }
}
