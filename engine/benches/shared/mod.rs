//! Code shared by the native motor-loop bench (benches/frame.rs) and its wasm counterpart
//! (tests/wasm_bench.rs, which includes this folder with `#[path]`): the same simulated
//! session, the same stage split and the same soak, timed by the caller's clock.
//!
//! - [`walks`]: simulated walks through both study rooms chained into one long session.
//! - [`stages`]: the motor loop per 60 Hz frame, whole and stage by stage.
//! - [`heap`]: a counting global allocator (live bytes, and the bytes the engine owns).
//! - [`soak`]: a long session through one engine, memory sampled every few simulated minutes.
//! - [`stats`]: medians, percentiles and the printed lines.
#![allow(dead_code)] // each of the two benches uses a different part

pub mod heap;
pub mod soak;
pub mod stages;
pub mod stats;
pub mod walks;

/// Microseconds since some fixed origin (`Instant` natively, `performance.now()` in wasm).
pub type Clock<'a> = &'a dyn Fn() -> f64;

/// Where the printed lines go (`println!` natively, `console_log!` in wasm).
pub type Log<'a> = &'a dyn Fn(&str);
