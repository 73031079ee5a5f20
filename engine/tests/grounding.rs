//! Grounding end to end: the sensor simulator with look-alike distractors, the engine, and the
//! simulated LLM oracle answering its requests (as `touvigation grounding-eval` runs them).

mod common;

use std::process::Command;

use touvigation::sim::ground_eval::{run_grounding_session, EvalSettings, LockVerdict};
use touvigation::sim::room::Room;

fn room(name: &str) -> Room {
    let path = format!("{}/../fixtures/rooms/{name}.json", env!("CARGO_MANIFEST_DIR"));
    Room::from_json(&std::fs::read_to_string(&path).expect("room file")).expect("valid room")
}

#[test]
fn the_llm_vote_locks_the_thermos_not_the_steel_bottle_beside_it() {
    let l2 = room("L2");
    // L2-2: the thermos on the sofa seat, a steel bottle of the same shape 18-30 cm from it.
    let settings = EvalSettings::default();
    let a = run_grounding_session(&l2, 2, 1, &settings).expect("session");
    assert_eq!(a.verdict, LockVerdict::Correct, "{a:?}");
    assert_eq!(a.certain, Some(true));
    assert!(a.lock_error_m.is_some_and(|e| e < 0.10), "{a:?}");
    assert!(a.llm_requests >= 2);
    // Deterministic: the same seed gives the same outcome.
    let b = run_grounding_session(&l2, 2, 1, &settings).expect("session");
    assert_eq!(a, b);
}

#[test]
fn offline_identification_locks_and_says_it_is_less_certain() {
    let l1 = room("L1");
    let settings = EvalSettings { oracle: None, distractor_beside: false, distractors_elsewhere: 0, ..EvalSettings::default() };
    let o = run_grounding_session(&l1, 1, 1, &settings).expect("session");
    assert_ne!(o.verdict, LockVerdict::None, "{o:?}");
    assert_eq!(o.certain, Some(false));
    assert_eq!(o.llm_requests, 0);
}

#[test]
fn grounding_eval_prints_the_summary_json() {
    let dir = common::TempDir::new("grounding-eval");
    let rooms = dir.path().join("rooms");
    std::fs::create_dir_all(&rooms).expect("mkdir");
    std::fs::copy(format!("{}/../fixtures/rooms/L2.json", env!("CARGO_MANIFEST_DIR")), rooms.join("L2.json")).expect("copy");
    let out = Command::new(env!("CARGO_BIN_EXE_touvigation"))
        .args(["grounding-eval", "--rooms"])
        .arg(&rooms)
        .args(["--seeds", "1", "--offline", "--no-distractors"])
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["sessions"], 6);
    for key in ["correct_lock", "distractor_lock", "no_lock", "elsewhere_lock"] {
        assert!(v[key].is_u64(), "{key}: {v}");
    }
    let total: u64 = ["correct_lock", "distractor_lock", "no_lock", "elsewhere_lock"].iter().map(|k| v[k].as_u64().unwrap_or(0)).sum();
    assert_eq!(total, 6);
    assert!(v["median_time_to_lock_s"].is_number() || v["no_lock"] == 6);
    assert_eq!(v["offline"], true);
    assert!(v["per_room"]["L2"]["sessions"] == 6);
    let bad = Command::new(env!("CARGO_BIN_EXE_touvigation")).args(["grounding-eval", "--rooms", "/nonexistent"]).output().expect("runs");
    assert!(!bad.status.success());
}
