//! The seeded fuzzers of `touvigation::fuzz`, briefly (the long runs are `touvigation fuzz`,
//! a million cases each; docs/robustness.md has the figures), plus the regressions they found.
//! The counting allocator of the CLI measures what one corrupt session can make the reader
//! allocate.
#![cfg(not(target_arch = "wasm32"))]

#[path = "../cli/alloc.rs"]
mod alloc;

#[global_allocator]
static ALLOCATOR: alloc::Counting = alloc::Counting;

use std::sync::Mutex;

use touvigation::fuzz::{inputs, session};
use touvigation::input::{Input, Intrinsics};
use touvigation::session::read_session;
use touvigation::{Config, Engine};

/// The allocator's peak is process-wide: tests that read it take turns.
static MEMORY: Mutex<()> = Mutex::new(());

#[test]
fn corrupt_sessions_never_panic_and_a_cut_recording_replays_up_to_the_cut() {
    let _turn = MEMORY.lock().unwrap_or_else(|e| e.into_inner());
    let mut worst = 0usize;
    let mut base = 0usize;
    let tally = session::run(11, 3000, 16, |_, _| {
        worst = worst.max(alloc::peak_bytes().saturating_sub(base));
        alloc::reset_peak();
        base = alloc::live_bytes();
    })
    .unwrap_or_else(|v| panic!("{v}"));
    // Every kind of outcome happens: a fuzzer that only ever gets one tests nothing.
    for outcome in ["read:complete", "read:truncated", "read:skipped_records", "rejected:NotASession", "replayed"] {
        assert!(tally.get(outcome) > 0, "{outcome} never happened: {tally:?}");
    }
    assert!(worst < 8 << 20, "one corrupt 23 kB session made the reader allocate {worst} bytes");
}

#[test]
fn a_length_field_claiming_gigabytes_is_not_believed() {
    let _turn = MEMORY.lock().unwrap_or_else(|e| e.into_inner());
    // The first channel record's topic length set to 4 GiB - 1 (the `mcap` parser allocated it).
    let mut bytes = session::seed_session();
    let at = (8..bytes.len() - 9).find(|&i| bytes[i] == 0x04 && bytes[i + 1..i + 9] == 37u64.to_le_bytes()).expect("a channel record");
    bytes[at + 9 + 4..at + 9 + 8].copy_from_slice(&u32::MAX.to_le_bytes());
    alloc::reset_peak();
    let before = alloc::live_bytes();
    let s = read_session(&bytes).expect("the rest of the file still reads");
    let used = alloc::peak_bytes() - before;
    assert!(used < 8 << 20, "{used} bytes allocated");
    assert!(s.skipped.iter().any(|r| r.reason.contains("length field past its end")), "{:?}", s.skipped);
}

#[test]
fn arbitrary_input_sequences_keep_every_property() {
    let run = inputs::run(5, 6000, 3000, 0, |_, _| {}).unwrap_or_else(|v| panic!("{v}"));
    // The generator reaches the engine's stages, not only its validation.
    for outcome in ["accepted:frame", "accepted:detections", "accepted:user_command", "accepted:target", "rejected:frame:non_finite", "rejected:frame:out_of_range", "timeout", "snapshot"] {
        assert!(run.tally.get(outcome) > 0, "{outcome} never happened: {:?}", run.tally);
    }
    assert!(run.outputs > 500, "{} outputs", run.outputs);
}

#[test]
fn a_focal_length_of_a_fraction_of_a_pixel_is_rejected() {
    // It passed as "positive" and put depth points at infinity in the snapshot.
    let mut e = Engine::new(Config::default());
    let mut frame = session::small_frame(1.0, [0.0, 1.2, 0.0], true);
    frame.intrinsics = Intrinsics { fx: 1e-30, ..frame.intrinsics };
    let err = e.handle_input(0.1, Input::Frame(frame)).expect_err("rejected");
    assert_eq!(err.code(), "out_of_range");
    assert!(e.snapshot().points_world_m.is_empty());
}
