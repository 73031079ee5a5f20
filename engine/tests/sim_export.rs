//! The importers read what the simulator's sessions export to both real-phone layouts: a
//! simulated walk written as a Stray Scanner and as a Record3D export imports back with the same
//! poses, intrinsics and (to the formats' precision) depth, and maps to the same room.
#![cfg(not(target_arch = "wasm32"))]

mod common;

use common::*;


use touvigation::import;
use touvigation::input::{CameraFrame, Input};
use touvigation::map::{CELL_FREE, CELL_OBSTACLE};
use touvigation::replay::Replayer;
use touvigation::sim::{simulate, Room, SimOptions};
use touvigation::Config;


fn simulated_frames() -> Vec<(f64, Input)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/rooms/L2.json");
    let room = Room::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    let opts = SimOptions { depth_hz: 2.0, detector_hz: 1.0, max_duration_s: 8.0, ..SimOptions::with_seed(5) };
    let sim = simulate(&room, 2, &opts).unwrap();
    // The phone formats carry depth frames only: keep those (with normal tracking, which both
    // formats assume) and nothing else.
    sim.inputs
        .into_iter()
        .filter(|(_, i)| matches!(i, Input::Frame(f) if f.depth_size.is_some() && f.tracking == touvigation::TrackingState::Normal))
        .collect()
}

fn frames(inputs: &[(f64, Input)]) -> Vec<&CameraFrame> {
    inputs.iter().filter_map(|(_, i)| if let Input::Frame(f) = i { Some(f) } else { None }).collect()
}

/// Free and obstacle cell counts after replaying the frames.
fn mapped(inputs: &[(f64, Input)]) -> (usize, usize) {
    let mut r = Replayer::new(Config::default(), inputs);
    r.run_to_end();
    let codes = r.engine().mapper().cell_codes(1.7);
    (codes.iter().filter(|&&c| c == CELL_FREE).count(), codes.iter().filter(|&&c| c == CELL_OBSTACLE).count())
}

fn check_round_trip(name: &str, original: &[(f64, Input)], imported: &[(f64, Input)], depth_tolerance_m: f32) {
    let (a, b) = (frames(original), frames(imported));
    assert_eq!(a.len(), b.len(), "{name}: frame count");
    assert!(a.len() >= 10, "{name}: only {} depth frames simulated", a.len());
    for (fa, fb) in a.iter().zip(&b) {
        let (pa, pb) = (fa.world_from_camera, fb.world_from_camera);
        for k in 0..3 {
            assert!((pa.position_m[k] - pb.position_m[k]).abs() < 1e-4, "{name}: position {pa:?} vs {pb:?}");
        }
        let dot: f32 = (0..4).map(|k| pa.orientation_xyzw[k] * pb.orientation_xyzw[k]).sum();
        assert!(dot.abs() > 1.0 - 1e-5, "{name}: orientation {pa:?} vs {pb:?}");
        let (ka, kb) = (fa.intrinsics.scaled_to(256, 192), fb.intrinsics.scaled_to(256, 192));
        assert!((ka.fx - kb.fx).abs() < 0.05 && (ka.cx - kb.cx).abs() < 0.05, "{name}: intrinsics {ka:?} vs {kb:?}");
        assert_eq!(fa.depth_size, fb.depth_size);
        let worst = fa.depth_m.iter().zip(&fb.depth_m).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst <= depth_tolerance_m, "{name}: depth differs by up to {worst} m");
    }
    // Record3D's EXR export has no confidence map: compare maps on equal terms by giving the
    // original frames the confidence the import carries.
    let mut same_confidence = original.to_vec();
    for ((_, i), fb) in same_confidence.iter_mut().zip(&b) {
        if let Input::Frame(f) = i {
            f.confidence = fb.confidence.clone();
        }
    }
    let (m0, m1) = (mapped(&same_confidence), mapped(imported));
    assert!(m0.0 > 500 && m0.1 > 50, "{name}: the simulated walk maps a room: {m0:?}");
    let close = |x: usize, y: usize| (x as f64 - y as f64).abs() <= 0.02 * x.max(y) as f64;
    assert!(close(m0.0, m1.0) && close(m0.1, m1.1), "{name}: map {m0:?} vs imported {m1:?}");
}

#[test]
fn a_simulated_walk_survives_a_stray_scanner_export() {
    let original = simulated_frames();
    let dir = TempDir::new("sim-export-stray");
    import::stray::export(&dir.path(), &original).unwrap();
    let imported = import::stray::import(&dir.path()).unwrap();
    assert!(imported.report.skipped.is_empty(), "{}", imported.report.summary());
    // Stray stores millimetres: half a millimetre of rounding.
    check_round_trip("stray", &original, &imported.inputs, 0.0006);
}

#[test]
fn a_simulated_walk_survives_a_record3d_export() {
    let original = simulated_frames();
    let dir = TempDir::new("sim-export-record3d");
    import::record3d::export(&dir.path(), &original).unwrap();
    let imported = import::record3d::import(&dir.path()).unwrap();
    assert!(imported.report.skipped.is_empty(), "{}", imported.report.summary());
    // Record3D stores float16 metres: 11 significant bits, 2 mm at 4 m.
    check_round_trip("record3d", &original, &imported.inputs, 0.004);
}
