//! Touvigation engine: guides a blind or low-vision person to pick up a named object.
//!
//! A deterministic sans-IO state machine (see `../shared/DESIGN.md` section 2): the host feeds
//! timestamped [`Input`]s, drains [`Output`]s, and wakes the engine at [`Engine::next_timeout`].
//! No clock, no I/O, no unseeded randomness lives in this crate.

pub mod command;
pub mod config;
pub mod engine;
pub mod frames;
pub mod fuzz;
pub mod ground;
pub mod guide;
pub mod import;
pub mod input;
pub mod map;
pub mod output;
pub mod phrase;
pub mod plan;
pub mod reach;
pub mod replay;
pub mod rng;
pub mod session;
pub mod sim;
pub mod snapshot;
pub mod speech;
pub mod transcript;
#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use config::{Config, Language};
pub use engine::Engine;
pub use input::{Input, InputError, TrackingState};
pub use output::{Emitted, Output};
pub use snapshot::Snapshot;
