//! Fuzzing without a fuzzer: seeded, deterministic generators of hostile input for the session
//! reader ([`session`]) and for the engine's input stream ([`inputs`]), with the properties each
//! case must keep. `touvigation fuzz` runs them for millions of cases (and measures memory,
//! which the library cannot); `cargo test` runs a few thousand (engine/tests/fuzz.rs). The JS
//! bridge decoder has its own generator (tests/fuzz/bridge-gen.mjs). A property broken is a
//! [`Violation`] naming the seed and case, so any failure replays exactly.

pub mod inputs;
pub mod session;

use std::collections::BTreeMap;

/// A broken property: which case, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub seed: u64,
    pub case: u64,
    pub what: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "seed {} case {}: {}", self.seed, self.case, self.what)
    }
}

/// How a run's cases came out, by outcome name (for the report: a fuzzer that only ever
/// produces one outcome tests nothing).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally(pub BTreeMap<String, u64>);

impl Tally {
    pub fn add(&mut self, outcome: impl Into<String>) {
        *self.0.entry(outcome.into()).or_default() += 1;
    }

    pub fn get(&self, outcome: &str) -> u64 {
        self.0.get(outcome).copied().unwrap_or(0)
    }

    pub fn total(&self) -> u64 {
        self.0.values().sum()
    }
}
