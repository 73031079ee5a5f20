//! The `touvigation` command line: replay, inspect, simulate, import, plan and evaluate. It lives outside
//! `engine/src` because it does I/O and measures time, which the sans-IO library never does.

#[cfg(not(target_arch = "wasm32"))]
mod alloc;
#[cfg(not(target_arch = "wasm32"))]
mod commands;
#[cfg(not(target_arch = "wasm32"))]
mod fuzz;
#[cfg(not(target_arch = "wasm32"))]
mod grounding_eval;
#[cfg(not(target_arch = "wasm32"))]
mod study;
#[cfg(not(target_arch = "wasm32"))]
mod import;
#[cfg(not(target_arch = "wasm32"))]
mod map;
#[cfg(not(target_arch = "wasm32"))]
mod plan;
#[cfg(not(target_arch = "wasm32"))]
mod session_cmds;
#[cfg(not(target_arch = "wasm32"))]
mod simulate;

/// Counts heap bytes for `touvigation fuzz` (a few ns an allocation for every command).
#[cfg(not(target_arch = "wasm32"))]
#[global_allocator]
static ALLOCATOR: alloc::Counting = alloc::Counting;

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    commands::main()
}

#[cfg(target_arch = "wasm32")]
fn main() {}
