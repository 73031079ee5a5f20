//! The engine inside wasm (run by `wasm-pack test --node` and `--headless --chrome`): the same
//! session replays to the same transcript as natively, and bad input is rejected, not a panic.
#![cfg(target_arch = "wasm32")]

use touvigation::input::*;
use touvigation::session::read_session;
use touvigation::{replay, Config, Engine};
use wasm_bindgen_test::*;

const SHORT_SESSION: &[u8] = include_bytes!("../../fixtures/sessions/l1-short.mcap");
const SHORT_GOLDEN: &str = include_str!("../../fixtures/golden/l1-short.transcript");
const SHORT_MAP: &str = include_str!("../../fixtures/golden/l1-short.map.json");
const GROUND_SESSION: &[u8] = include_bytes!("../../fixtures/sessions/l2-ground.mcap");
const GROUND_GOLDEN: &str = include_str!("../../fixtures/golden/l2-ground.transcript");

#[wasm_bindgen_test]
fn short_session_replays_to_the_native_golden_transcript() {
    let session = read_session(SHORT_SESSION).expect("default session opens in wasm");
    assert!(session.truncated.is_none());
    let lines = replay::transcript(session.meta.config.clone(), &session.inputs);
    assert_eq!(lines.join("\n") + "\n", SHORT_GOLDEN);
}

/// Grounding (entities, votes, recorded LLM answers, the lock) gives the same lines in wasm.
#[wasm_bindgen_test]
fn grounding_session_replays_to_the_native_golden_transcript() {
    let session = read_session(GROUND_SESSION).expect("grounding session opens in wasm");
    let lines = replay::transcript(session.meta.config.clone(), &session.inputs);
    assert!(lines.iter().any(|l| l.contains("target_locked") && l.contains("grounded")));
    assert_eq!(lines.join("\n") + "\n", GROUND_GOLDEN);
}

#[wasm_bindgen_test]
fn short_session_builds_the_native_map_in_wasm() {
    let session = read_session(SHORT_SESSION).expect("session opens in wasm");
    let mut replayer = replay::Replayer::new(session.meta.config.clone(), &session.inputs[..]);
    replayer.run_to_end();
    let map = serde_json::to_string_pretty(&replayer.engine().mapper().summary()).expect("json") + "\n";
    assert_eq!(map, SHORT_MAP);
}

#[wasm_bindgen_test]
fn truncated_session_replays_a_prefix_in_wasm() {
    let cut = &SHORT_SESSION[..SHORT_SESSION.len() / 2];
    let session = read_session(cut).expect("a cut session still opens");
    assert!(session.truncated.is_some());
    assert!(!session.inputs.is_empty());
}

#[wasm_bindgen_test]
fn the_wasm_binding_plays_a_session() {
    let mut player = touvigation::wasm::Player::new(SHORT_SESSION).expect("player");
    let fed = player.advance_to(5.0);
    assert!(fed > 100, "fed {fed}");
    assert!(!player.poll_output().is_undefined());
    assert!(touvigation::wasm::Player::new(b"not a session").is_err());
}

#[wasm_bindgen_test]
fn bad_frames_are_rejected_in_wasm_too() {
    let mut e = Engine::new(Config::default());
    let frame = CameraFrame {
        timestamp_s: 1.0,
        world_from_camera: Pose { position_m: [f32::NAN, 0.0, 0.0], orientation_xyzw: [0.0, 0.0, 0.0, 1.0] },
        intrinsics: Intrinsics { fx: 1450.0, fy: 1450.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 },
        tracking: TrackingState::Normal,
        depth_size: None,
        depth_m: vec![],
        confidence: vec![],
    };
    assert!(e.handle_input(0.0, Input::Frame(frame)).is_err());
    assert!(e.poll_output().is_some());
}
