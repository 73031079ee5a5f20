//! The simulator end to end: determinism, both study rooms, validation and clean replay of what
//! it produces, depth against the room geometry, the fault models, the session round trip, and
//! bad room files. Rates and durations are kept low: the crate is unoptimised in tests.

use std::io::Cursor;

use glam::{Vec2, Vec3};
use touvigation::input::{validate_input, Input, ValidationState};
use touvigation::session::read_session;
use touvigation::sim::detect::{CameraView, DetectorModel};
use touvigation::sim::route::RouteError;
use touvigation::sim::{
    simulate, write_session, Activity, Deviation, DeviationKind, FrameTruth, Overshoot, Room, RoomError, Scene, SimError, SimOptions,
    Simulation, WorldFrame, WrongTurn,
};
use touvigation::{Config, Engine, Output};

fn room_text(name: &str) -> String {
    let path = format!("{}/../fixtures/rooms/{name}.json", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

fn room(name: &str) -> Room {
    Room::from_json(&room_text(name)).unwrap()
}

/// Cheap options: no depth unless asked, a slow detector.
fn quick(seed: u64) -> SimOptions {
    SimOptions { depth_hz: 0.0, detector_hz: 2.0, ..SimOptions::with_seed(seed) }
}

fn session_bytes(sim: &Simulation) -> Vec<u8> {
    write_session(sim, Cursor::new(Vec::new())).unwrap().into_inner()
}

/// Feed every input through validation (in order, keeping state as the engine does) and through
/// an engine with its timers fired; returns the engine's warnings.
fn validate_and_replay(config: Config, inputs: &[(f64, Input)]) -> Vec<String> {
    let mut state = ValidationState::default();
    for (i, (t, input)) in inputs.iter().enumerate() {
        if let Err(e) = validate_input(*t, input, &state) {
            panic!("input {i} ({}) at {t} s is invalid: {e}", input.kind());
        }
        state.last_t_s = Some(*t);
        match input {
            Input::Frame(f) => state.last_frame_timestamp_s = Some(f.timestamp_s),
            Input::Steps(s) => state.last_steps = Some(s.cumulative),
            _ => {}
        }
    }
    let mut engine = Engine::new(config);
    let mut warnings = Vec::new();
    for (t, input) in inputs {
        while let Some(deadline) = engine.next_timeout().filter(|d| d <= t) {
            engine.handle_timeout(deadline);
        }
        if let Err(e) = engine.handle_input(*t, input.clone()) {
            warnings.push(format!("rejected {} at {t}: {e}", input.kind()));
        }
        while let Some(out) = engine.poll_output() {
            if let Output::Warning(w) = out.output {
                warnings.push(format!("{} at {}: {}", w.code, out.t_s, w.message));
            }
        }
    }
    warnings
}

#[test]
fn same_seed_same_bytes_and_different_seeds_differ() {
    let room = room("L1");
    let opts = SimOptions { depth_hz: 1.0, max_duration_s: 3.0, ..quick(7) };
    let a = session_bytes(&simulate(&room, 3, &opts).unwrap());
    let b = session_bytes(&simulate(&room, 3, &opts).unwrap());
    assert!(a == b, "same seed gave different sessions");
    let c = session_bytes(&simulate(&room, 3, &SimOptions { seed: 8, ..opts.clone() }).unwrap());
    assert!(a != c, "different seeds gave the same session");
}

#[test]
fn every_target_of_both_rooms_simulates_validates_and_replays_without_warnings() {
    for name in ["L1", "L2"] {
        let room = room(name);
        assert_eq!(room.targets.len(), 6, "{name}");
        for number in 1..=6 {
            let sim = simulate(&room, number, &SimOptions { depth_hz: 0.1, ..quick(number as u64) }).unwrap();
            let s = &sim.summary;
            let what = format!("{name} target {number}");
            // The walk finishes inside the study's four-minute cap, and comfortably.
            assert!(s.duration_s == s.walk_end_s && s.duration_s < 90.0, "{what}: {s:?}");
            assert!(s.touch_s.is_some_and(|t| t < s.duration_s), "{what}");
            let warnings = validate_and_replay(sim.meta.config.clone(), &sim.inputs);
            assert!(warnings.is_empty(), "{what}: {warnings:?}");

            // The user command comes near the start, the target lock half a second later.
            let command = sim.inputs.iter().find(|(_, i)| matches!(i, Input::UserCommand(_)));
            assert!(command.is_some_and(|(t, _)| *t < 2.0), "{what}");
            let locks: Vec<f64> = sim.inputs.iter().filter(|(_, i)| matches!(i, Input::Target(_))).map(|(t, _)| *t).collect();
            assert_eq!(locks, vec![command.unwrap().0 + 0.5], "{what}");

            // Hand joints only while reaching, and the reach is seen.
            let lift_s = s.reach_start_s.unwrap() + 0.3;
            let hands: Vec<f64> = sim.inputs.iter().filter(|(_, i)| matches!(i, Input::HandPose(_))).map(|(t, _)| *t).collect();
            assert!(hands.len() >= 3, "{what}: {} hand poses", hands.len());
            assert!(hands.iter().all(|t| *t >= lift_s && *t <= s.duration_s + 0.1), "{what}: {hands:?} before {lift_s}");
            for (_, i) in &sim.inputs {
                if let Input::HandPose(h) = i {
                    assert_eq!(h.joints.len(), 21);
                    assert!(h.joints.iter().all(|j| (0.0..=1.0).contains(&j.x) && (0.0..=1.0).contains(&j.y)));
                }
            }

            // The target is detected at some point (the person scans and faces it).
            assert!(s.counts.target_detections > 0, "{what}: target never detected");

            // Pedometer: monotone, about the route length in steps plus shuffles while turning.
            let steps: Vec<u64> = sim.inputs.iter().filter_map(|(_, i)| if let Input::Steps(s) = i { Some(s.cumulative) } else { None }).collect();
            assert!(steps.windows(2).all(|w| w[0] <= w[1]), "{what}");
            let walked = s.route.length_m / s.step_length_m;
            let last = *steps.last().unwrap() as f32;
            let turning_max = 8.0 + 4.0 * s.route.waypoints_m.len() as f32 + 4.0;
            assert!(last >= 0.9 * walked && last <= walked + turning_max, "{what}: {last} steps for {walked} walking steps");
        }
    }
}

#[test]
fn session_round_trips_through_read_session() {
    let room = room("L2");
    let sim = simulate(&room, 1, &SimOptions { depth_hz: 2.0, max_duration_s: 2.0, ..quick(3) }).unwrap();
    let bytes = session_bytes(&sim);
    let session = read_session(&bytes).unwrap();
    assert_eq!(session.truncated, None);
    assert!(session.skipped.is_empty());
    assert_eq!(session.meta, sim.meta);
    assert_eq!(session.meta.source, "simulator");
    assert!(session.meta.description.contains("L2") && session.meta.description.contains("seed 3"));
    assert_eq!(session.inputs, sim.inputs);
    let depth = sim.inputs.iter().filter(|(_, i)| matches!(i, Input::Frame(f) if f.depth_size.is_some())).count();
    // Depth on the frames at 0, 0.5, 1, 1.5 and 2 s.
    assert_eq!(depth, 5);
    // About 147 KB per depth frame (16-bit depth + 8-bit confidence) plus the 60 Hz poses.
    assert!(bytes.len() > 5 * 147_000 && bytes.len() < 5 * 147_000 + 200_000, "{} bytes", bytes.len());
}

/// A bare 6 x 8 m room; the person stands at `(start_x, start_z)` facing `yaw_deg` from north (-z),
/// toward the wall z = 0.
fn box_room(start_x: f32, start_z: f32, yaw_deg: f32) -> Room {
    let json = format!(
        r#"{{"format": "touvigation-room", "version": 1, "name": "box", "size_m": [6.0, 8.0], "ceiling_height_m": 3.0,
          "start": {{"position_m": [{start_x}, {start_z}], "yaw_deg": {yaw_deg}}},
          "target_object": {{"label": "thermos cup", "class": "cup", "radius_m": 0.037, "height_m": 0.2}},
          "targets": [{{"id": "T1", "support": "floor", "position_m": [5.5, 0.0, 7.5]}}]}}"#
    );
    Room::from_json(&json).unwrap()
}

/// Ideal sensors, standing still (no scan) for the first second.
fn standing_still(seed: u64) -> SimOptions {
    let mut o = SimOptions::ideal(seed);
    o.walk.initial_wait_s = 5.0;
    o.walk.scan_turn_deg = 0.0;
    o.depth_hz = 4.0;
    o.detector_hz = 0.0;
    o.max_duration_s = 0.3;
    o
}

/// A depth pixel: (measured depth, confidence, expected z-depth, expected range, cos incidence).
type Px = (f32, u8, f32, f32, f32);

/// The first depth frame with its true camera pose and per-pixel analytic (z-depth, range, cos incidence)
/// against the room's planes.
fn depth_against_planes(room: &Room, opts: &SimOptions) -> Vec<Px> {
    let sim = simulate(room, 1, opts).unwrap();
    let (frame, truth) = sim
        .inputs
        .iter()
        .find_map(|(_, i)| if let Input::Frame(f) = i { f.depth_size.map(|_| f.clone()) } else { None })
        .zip(sim.truth.first().copied())
        .unwrap();
    let size = frame.depth_size.unwrap();
    let k = frame.intrinsics.scaled_to(size.width_px, size.height_px);
    let q = truth.camera_room.rotation();
    let p = truth.camera_room.translation();
    let (w, d, h) = (room.size_m.x, room.size_m.y, room.ceiling_height_m);
    let planes = [(Vec3::Y, 0.0), (Vec3::NEG_Y, -h), (Vec3::Z, 0.0), (Vec3::NEG_Z, -d), (Vec3::X, 0.0), (Vec3::NEG_X, -w)];
    let mut out = Vec::new();
    for v in 0..size.height_px as usize {
        for u in 0..size.width_px as usize {
            let cam_dir = k.unproject(u as f32 + 0.5, v as f32 + 0.5, 1.0).normalize();
            let dir = q * cam_dir;
            // Inward normal n, plane n.x = c: the ray reaches it where n.(p + t dir) = c.
            let (t, n) = planes
                .iter()
                .filter_map(|(n, c)| {
                    let den = n.dot(dir);
                    (den < -1e-6).then(|| ((c - n.dot(p)) / den, *n))
                })
                .fold((f32::INFINITY, Vec3::ZERO), |a, b| if b.0 < a.0 { b } else { a });
            let i = v * size.width_px as usize + u;
            out.push((frame.depth_m[i], frame.confidence[i], t * -cam_dir.z, t, n.dot(dir).abs()));
        }
    }
    out
}

#[test]
fn depth_agrees_with_the_room_geometry() {
    let room = box_room(3.0, 2.0, 0.0);
    let px = depth_against_planes(&room, &standing_still(1));
    let mut compared = 0;
    for (measured, _, expected, range, _) in &px {
        if *range > 6.5 || *range < 0.2 {
            assert_eq!(*measured, 0.0);
            continue;
        }
        assert!((measured - expected).abs() <= 0.0015, "measured {measured}, expected {expected}");
        compared += 1;
    }
    assert!(compared > 40_000, "{compared}");
    // The wall straight ahead: the camera is 2.0 - chest_forward from it.
    let centre = px[96 * 256 + 128];
    let ahead = 2.0 - SimOptions::default().camera.chest_forward_m;
    let pitch = SimOptions::default().camera.pitch_down_deg.to_radians();
    // The optical axis is pitched down; if it meets the wall the z-depth is ahead / cos(pitch).
    assert!((centre.0 - ahead / libm::cosf(pitch)).abs() < 0.01, "{centre:?}");
}

#[test]
fn confidence_drops_at_grazing_angles_and_long_range() {
    // Near the west wall and turned 20 degrees toward it: the wall ahead is seen head-on from
    // about 2 m, the west wall at grazing angles from the same distances.
    let near = depth_against_planes(&box_room(0.8, 2.0, 20.0), &standing_still(1));
    let mean = |f: &dyn Fn(&Px) -> bool, px: &[Px]| {
        let sel: Vec<f32> = px.iter().filter(|p| f(p) && p.0 > 0.0).map(|p| p.1 as f32).collect();
        (sel.iter().sum::<f32>() / sel.len().max(1) as f32, sel.len())
    };
    let (frontal, n1) = mean(&|p| p.3 < 2.8 && p.4 > 0.8, &near);
    let (grazing, n2) = mean(&|p| p.3 < 2.8 && p.4 < 0.35, &near);
    assert!(n1 > 1000 && n2 > 100, "{n1} {n2}");
    assert!(frontal > 1.9 && grazing < 1.2, "frontal {frontal}, grazing {grazing}");
    // The same wall seen head-on from 5.2 m.
    let far = depth_against_planes(&box_room(3.0, 5.3, 0.0), &standing_still(1));
    let (far_frontal, n3) = mean(&|p| p.3 > 5.0 && p.4 > 0.8, &far);
    assert!(n3 > 1000 && far_frontal < 0.5, "far frontal {far_frontal} over {n3}");
}

#[test]
fn detector_fault_rates_are_near_the_configured_ones() {
    let json = r#"{"format": "touvigation-room", "version": 1, "name": "desk", "size_m": [4.0, 4.0], "ceiling_height_m": 2.5,
      "start": {"position_m": [2.0, 3.5], "yaw_deg": 0},
      "target_object": {"label": "thermos cup", "class": "cup", "radius_m": 0.037, "height_m": 0.2},
      "objects": [{"id": "desk", "parts": [{"shape": "box", "center_m": [2.0, 0.72, 2.0], "size_m": [1.2, 0.04, 0.6]}]}],
      "targets": [{"id": "T1", "support": "desk", "position_m": [2.0, 0.74, 2.0]}]}"#;
    let room = Room::from_json(json).unwrap();
    let target = room.target(1).unwrap();
    let scene = Scene::new(&room, Some(target));
    let model = DetectorModel::new(&room, Some(target));
    let k = touvigation::input::Intrinsics { fx: 1450.0, fy: 1450.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 };
    // A metre from the cup, level with it, looking straight at it.
    let cam = CameraView { rotation: glam::Quat::IDENTITY, position: Vec3::new(2.0, 0.84, 3.0), intrinsics: k };
    let o = SimOptions::default().detector;
    let mut rng = touvigation::rng::Rng::new(11);
    let runs = 4000;
    let (mut missed, mut flickered, mut detected, mut false_pos) = (0, 0, 0, 0);
    for _ in 0..runs {
        let run = model.run(&scene, &[], &cam, 0.0, &o, &mut rng);
        assert!(run.target.visible_fraction > 0.9, "{:?}", run.target);
        match &run.target_detection {
            None => missed += 1,
            Some(d) => {
                detected += 1;
                flickered += (d.label != "cup") as usize;
            }
        }
        false_pos += run.detections.len() - run.target_detection.is_some() as usize;
    }
    let rate = |n: usize, of: usize| n as f64 / of as f64;
    assert!((rate(missed, runs) - o.miss_rate).abs() < 0.02, "miss {}", rate(missed, runs));
    assert!((rate(flickered, detected) - o.flicker_rate).abs() < 0.02, "flicker {}", rate(flickered, detected));
    assert!((rate(false_pos, runs) - o.false_positive_rate).abs() < 0.015, "false positives {}", rate(false_pos, runs));
    // Fast turning blurs: at the half-rate speed about half as many detections.
    let mut blurred = 0;
    for _ in 0..2000 {
        blurred += model.run(&scene, &[], &cam, o.blur_half_rad_s, &o, &mut rng).target_detection.is_some() as usize;
    }
    assert!((rate(blurred, 2000) - 0.5 * (1.0 - o.miss_rate)).abs() < 0.04, "blurred {}", rate(blurred, 2000));
}

#[test]
fn tracking_initialises_limited_and_frames_keep_their_rates() {
    let room = room("L1");
    let mut opts = SimOptions { max_duration_s: 20.0, ..quick(5) };
    opts.tracking.loss_rate_per_min = 30.0;
    let sim = simulate(&room, 2, &opts).unwrap();
    let frames: Vec<_> = sim.inputs.iter().filter_map(|(_, i)| if let Input::Frame(f) = i { Some(f) } else { None }).collect();
    assert_eq!(frames[0].tracking, touvigation::TrackingState::Limited);
    assert!(frames.iter().any(|f| f.tracking == touvigation::TrackingState::Normal));
    // About ten spells in 20 s at 30 a minute: limited again after initialisation.
    let init = opts.tracking.init_limited_s + opts.frame_clock_offset_s;
    assert!(frames.iter().any(|f| f.timestamp_s > init + 0.1 && f.tracking == touvigation::TrackingState::Limited));
    let n = frames.len() as f64;
    assert!((n - 20.0 * 60.0).abs() < 20.0, "{n} frames in 20 s at 60 Hz");
    let dets = sim.inputs.iter().filter(|(_, i)| matches!(i, Input::Detections(_))).count();
    assert!((38..=41).contains(&dets), "{dets} detector runs in 20 s at 2 Hz");
    assert!(validate_and_replay(sim.meta.config.clone(), &sim.inputs).is_empty());
}

#[test]
fn arkit_world_frame_starts_at_the_origin() {
    let room = room("L2");
    let opts = SimOptions { max_duration_s: 1.0, world_frame: WorldFrame::ArkitSession, ..quick(2) };
    let sim = simulate(&room, 4, &opts).unwrap();
    let first = sim.inputs.iter().find_map(|(_, i)| if let Input::Frame(f) = i { Some(f.world_from_camera) } else { None }).unwrap();
    assert!(first.translation().length() < 1e-4, "{first:?}");
    let fwd = first.rotation() * Vec3::NEG_Z;
    assert!(fwd.x.abs() < 1e-4 && fwd.z < 0.0, "first heading is -z: {fwd}");
}

#[test]
fn bad_targets_and_options_are_errors() {
    let room = room("L1");
    assert!(matches!(simulate(&room, 0, &quick(1)), Err(SimError::NoSuchTarget { number: 0, count: 6, .. })));
    assert!(matches!(simulate(&room, 7, &quick(1)), Err(SimError::NoSuchTarget { number: 7, .. })));
    let bad = SimOptions { user_height_m: 0.3, ..quick(1) };
    assert!(matches!(simulate(&room, 1, &bad), Err(SimError::Options { field: "user_height_m", .. })));
    let bad = SimOptions { fps: f64::NAN, ..quick(1) };
    assert!(matches!(simulate(&room, 1, &bad), Err(SimError::Options { .. })));
}

#[test]
fn invalid_room_files_are_room_errors_never_panics() {
    let good = room_text("L1");
    type Check = fn(&RoomError) -> bool;
    let cases: Vec<(String, Check)> = vec![
        ("".into(), |e| matches!(e, RoomError::Json(_))),
        ("not json".into(), |e| matches!(e, RoomError::Json(_))),
        (good.replacen("\"version\": 1", "\"version\": 2", 1), |e| matches!(e, RoomError::UnsupportedVersion { found: 2 })),
        (good.replacen("\"touvigation-room\"", "\"blender-scene\"", 1), |e| matches!(e, RoomError::WrongFormat { .. })),
        (good.replacen("\"size_m\": [11.89, 12.5]", "\"size_m\": [11.89, 500]", 1), |e| matches!(e, RoomError::OutOfRange { .. })),
        (good.replacen("\"size_m\": [11.89, 12.5]", "\"size_m\": [3, 3]", 1), |e| matches!(e, RoomError::OutsideRoom { .. })),
        (good.replacen("\"ceiling_height_m\": 2.9", "\"ceiling_height_m\": 1e40", 1), |e| matches!(e, RoomError::Json(_) | RoomError::OutOfRange { .. })),
        (good.replacen("\"template\": \"small_table\"", "\"template\": \"big_table\"", 1), |e| matches!(e, RoomError::UnknownTemplate { .. })),
        (good.replacen("\"support\": \"storage_rack\"", "\"support\": \"missing\"", 1), |e| matches!(e, RoomError::UnknownSupport { .. })),
        (good.replacen("\"id\": \"table_r1c2\"", "\"id\": \"table_r1c1\"", 1), |e| matches!(e, RoomError::DuplicateId { .. })),
        (good.replacen("\"position_m\": [1.3, 11.6]", "\"position_m\": [3.2, 4.1]", 1), |e| matches!(e, RoomError::StartBlocked { .. })),
        (good.replacen("\"radius_m\": 0.037", "\"radius_m\": 5", 1), |e| matches!(e, RoomError::OutOfRange { .. })),
        (good.replacen("\"shape\": \"box\"", "\"shape\": \"torus\"", 1), |e| matches!(e, RoomError::Json(_))),
        (good.replacen("\"floor\": {", "\"flor\": {", 1), |e| matches!(e, RoomError::Json(_))),
        (good.replacen("\"material\": \"light wood laminate\"", "\"material\": \"wood\", \"reflectivity\": 2", 1), |e| matches!(e, RoomError::OutOfRange { .. })),
    ];
    for (i, (json, check)) in cases.iter().enumerate() {
        assert_ne!(json, &good, "case {i} did not change the file");
        match Room::from_json(json) {
            Ok(_) => panic!("case {i} was accepted"),
            Err(e) => assert!(check(&e), "case {i}: unexpected {e:?}"),
        }
    }
    // A target sunk into its table collides with it.
    let sunk = good.replacen("\"position_m\": [3.5, 0.74, 3.93]", "\"position_m\": [3.5, 0.70, 3.93]", 1);
    assert_ne!(sunk, good);
    assert!(matches!(Room::from_json(&sunk), Err(RoomError::TargetCollides { .. })));
    // Every prefix of a real file is an error, not a panic.
    for cut in (0..good.len()).step_by(97) {
        if let Some(prefix) = good.get(..cut) {
            assert!(Room::from_json(prefix).is_err(), "prefix of {cut} bytes accepted");
        }
    }
}

#[test]
fn the_route_keeps_clear_of_furniture() {
    for name in ["L1", "L2"] {
        let room = room(name);
        for number in 1..=6 {
            let target = room.target(number).unwrap();
            let route = touvigation::sim::route::plan_route(&room, target.position_m, &(&SimOptions::default().walk).into()).unwrap();
            let clearance = touvigation::sim::route::polyline_clearance_m(&room, &route.waypoints_m[1..]);
            assert!(clearance >= SimOptions::default().walk.body_radius_m - 0.08, "{name} {number}: {clearance}");
            let d = route.standing_point_m.distance(Vec2::new(target.position_m.x, target.position_m.z));
            assert!((0.4..=0.62).contains(&d), "{name} {number}: standing {d} m from the cup");
        }
    }
}

/// The frames' ground truth as (time, floor position, heading).
fn body_track(truth: &[FrameTruth]) -> Vec<(f64, Vec2, f32)> {
    truth.iter().map(|f| (f.t_s, Vec2::from_array(f.body_position_m), f.body_yaw_rad)).collect()
}

fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let x = a.rem_euclid(t);
    if x > std::f32::consts::PI {
        x - t
    } else {
        x
    }
}

fn yaw_of(d: Vec2) -> f32 {
    libm::atan2f(-d.x, -d.y)
}

/// Distance from `p` to the polyline.
fn polyline_distance(points: &[Vec2], p: Vec2) -> f32 {
    points
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let k = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
            p.distance(a + ab * k)
        })
        .fold(f32::INFINITY, f32::min)
}

/// Cheap walks with a deviation: no depth, a slow detector.
fn deviating(seed: u64, wrong_turn: Option<WrongTurn>, overshoot: Option<Overshoot>) -> SimOptions {
    let mut o = quick(seed);
    o.walk.wrong_turn = wrong_turn;
    o.walk.overshoot = overshoot;
    o
}

fn frame_at(truth: &[FrameTruth], t_s: f64) -> usize {
    truth.iter().position(|f| f.t_s == t_s).unwrap_or_else(|| panic!("no frame at {t_s}"))
}

#[test]
fn the_target_lock_carries_the_true_box_before_the_walk() {
    let room = room("L1");
    let target = room.target(3).unwrap();
    let shape = room.target_shape(target);
    let inside = |b: &touvigation::input::TargetBox, p: Vec3| (0..3).all(|k| p[k] >= b.min_m[k] && p[k] <= b.max_m[k]);
    for frame in [WorldFrame::Room, WorldFrame::ArkitSession] {
        let opts = SimOptions { world_frame: frame, max_duration_s: 20.0, ..SimOptions::ideal(4) };
        let opts = SimOptions { depth_hz: 0.0, detector_hz: 1.0, ..opts };
        let sim = simulate(&room, 3, &opts).unwrap();
        let locks: Vec<_> = sim.inputs.iter().filter_map(|(t, i)| if let Input::Target(b) = i { Some((*t, b.clone())) } else { None }).collect();
        assert_eq!(locks.len(), 1, "{frame:?}");
        let (t, b) = &locks[0];
        assert_eq!(*t, 1.5, "0.5 s after the command");
        assert_eq!(b.label, room.target_object.label);
        let lock = sim.target_lock().unwrap();
        assert_eq!((lock.t_s, &lock.target), (*t, b));
        // Before the walk starts (the person is still standing or scanning).
        let walking = sim.truth.iter().find(|f| f.activity == Activity::Walking).unwrap().t_s;
        assert!(*t < walking, "{frame:?}: lock at {t}, walking from {walking}");
        // The box holds the cup in the frame the poses use, and is tight around it.
        let first = &sim.truth[0];
        let world_from_room = first.reported.to_affine() * first.camera_room.to_affine().inverse();
        for p in shape.outline_points() {
            let w = world_from_room.transform_point3(p);
            assert!(inside(b, w), "{frame:?}: {w} outside {b:?}");
        }
        let o = &room.target_object;
        let size = Vec3::from_array(b.max_m) - Vec3::from_array(b.min_m);
        assert!((size - Vec3::new(2.0 * o.radius_m, o.height_m, 2.0 * o.radius_m)).abs().max_element() < 0.002, "{size}");
    }
    // Off, it is not sent; nothing else changes.
    let base = SimOptions { max_duration_s: 4.0, ..quick(9) };
    let with = simulate(&room, 3, &base).unwrap();
    let without = simulate(&room, 3, &SimOptions { target_lock_at_s: None, ..base.clone() }).unwrap();
    assert!(without.inputs.iter().all(|(_, i)| !matches!(i, Input::Target(_))) && without.target_lock().is_none());
    let others: Vec<_> = with.inputs.iter().filter(|(_, i)| !matches!(i, Input::Target(_))).cloned().collect();
    assert_eq!(others, without.inputs);
    // A lock after the end of the session is not sent.
    let late = simulate(&room, 3, &SimOptions { target_lock_at_s: Some(10.0), ..base }).unwrap();
    assert!(late.target_lock().is_none());
}

/// For a route corner: the heading arriving, the heading leaving.
fn corner_headings(route: &[Vec2], k: usize) -> (f32, f32) {
    (yaw_of(route[k] - route[k - 1]), yaw_of(route[k + 1] - route[k]))
}

#[test]
fn a_wrong_turn_leaves_the_route_by_walk_m_and_comes_back() {
    for (name, number) in [("L1", 3), ("L2", 1)] {
        let room = room(name);
        let plain = simulate(&room, number, &SimOptions { max_duration_s: 0.5, ..quick(2) }).unwrap();
        let route = plain.summary.route.waypoints_m.clone();
        assert!(route.len() >= 3, "{name}: the route has no corner: {route:?}");
        let (h_in, h_out) = corner_headings(&route, 1);
        // The mirror of the correct turn (right instead of left), at least 40 degrees off.
        let correct = wrap(h_out - h_in).to_degrees();
        let turn_deg = (-2.0 * correct).clamp(-180.0, 180.0);
        let turn_deg = if turn_deg.abs() < 40.0 { 40.0f32.copysign(-correct) } else { turn_deg };
        let walk_m = 1.2;
        let wt = WrongTurn { at_corner: 1, turn_deg, walk_m };
        let sim = simulate(&room, number, &deviating(2, Some(wt), None)).unwrap();
        let what = format!("{name} {number} turning {turn_deg} instead of {correct}");
        assert_eq!(sim.summary.route, plain.summary.route, "{what}: the planned route is the same");
        let [d]: [Deviation; 1] = sim.deviations().try_into().unwrap();
        assert_eq!((d.kind, d.corner), (DeviationKind::WrongTurn, 1));
        assert_eq!(Vec2::from_array(d.corner_m), route[1]);
        assert!((wrap(d.route_heading_rad - h_out)).abs() < 1e-4);
        assert!(d.begins_s < d.turn_back_s && d.turn_back_s < d.back_at_corner_s && d.back_at_corner_s <= d.ends_s, "{what}: {d:?}");
        assert!(d.ends_s < sim.summary.walk_end_s && sim.summary.duration_s == sim.summary.walk_end_s, "{what}");

        let track = body_track(&sim.truth);
        let corner = route[1];
        // Off the route by about walk_m, and only between begin and end.
        let during = |t: f64| t >= d.begins_s && t <= d.ends_s;
        let far = track.iter().filter(|(t, _, _)| during(*t)).map(|(_, p, _)| p.distance(corner)).fold(0.0f32, f32::max);
        assert!((far - walk_m).abs() < 0.01, "{what}: {far} m from the corner");
        assert!(Vec2::from_array(d.far_point_m).distance(corner) - walk_m < 1e-3);
        let off = track.iter().map(|(_, p, _)| polyline_distance(&route, *p)).fold(0.0f32, f32::max);
        assert!(off > 0.7 * walk_m && off <= walk_m + 0.01, "{what}: {off} m off the route");
        for (t, p, _) in &track {
            if *t < d.begins_s || *t > d.ends_s {
                assert!(polyline_distance(&route, *p) < 0.01, "{what}: off the route at {t} s outside the deviation");
            }
        }
        // The ground truth times sit on the poses.
        let i = frame_at(&sim.truth, d.begins_s);
        let arc = |y: f32| {
            let delta = wrap(h_out - h_in);
            let u = wrap(y - h_in) * delta.signum();
            if (0.0..=delta.abs()).contains(&u) { 0.0 } else { wrap(y - h_in).abs().min(wrap(y - h_out).abs()) }
        };
        let (_, p, yaw) = track[i];
        assert!(p.distance(corner) < 1e-3, "{what}: begins at the corner");
        assert!(arc(yaw) > 15f32.to_radians() && arc(track[i - 1].2) <= 15f32.to_radians(), "{what}: heading {} then {}", track[i - 1].2, yaw);
        let j = frame_at(&sim.truth, d.back_at_corner_s);
        assert!(track[j].1.distance(corner) <= 0.05 && track[j - 1].1.distance(corner) > 0.05, "{what}");
        let k = frame_at(&sim.truth, d.ends_s);
        assert!(track[k].1.distance(corner) <= 0.05 && wrap(track[k].2 - h_out).abs() <= 15f32.to_radians(), "{what}");
        assert!(wrap(track[k - 1].2 - h_out).abs() > 15f32.to_radians() || track[k - 1].1.distance(corner) > 0.05, "{what}");
        // It still gets there, and every input is valid.
        assert!(sim.summary.touch_s.is_some_and(|t| t < sim.summary.duration_s));
        let last = track.last().unwrap().1;
        assert!(last.distance(sim.summary.route.standing_point_m) < 1e-3, "{what}");
        let warnings = validate_and_replay(sim.meta.config.clone(), &sim.inputs);
        assert!(warnings.is_empty(), "{what}: {warnings:?}");
        // The deviation costs time: turning, walking there and back.
        let extra = sim.summary.walk_end_s - simulate(&room, number, &quick(2)).unwrap().summary.walk_end_s;
        assert!(extra > 2.0 * walk_m as f64 / 0.6, "{what}: only {extra} s longer");
    }
}

#[test]
fn an_overshoot_passes_the_corner_by_extra_m_and_comes_back() {
    for (name, number, corner) in [("L1", 3, 1), ("L2", 1, 1)] {
        let room = room(name);
        let extra_m = 0.8;
        let sim = simulate(&room, number, &deviating(6, None, Some(Overshoot { at_corner: corner, extra_m }))).unwrap();
        let what = format!("{name} {number} corner {corner}");
        let route = sim.summary.route.waypoints_m.clone();
        let [d]: [Deviation; 1] = sim.deviations().try_into().unwrap();
        assert_eq!((d.kind, d.corner), (DeviationKind::Overshoot, corner));
        let (c, prev) = (route[corner], route[corner - 1]);
        let dir = (c - prev).normalize();
        let (_, h_out) = corner_headings(&route, corner);
        let track = body_track(&sim.truth);
        let during = |t: f64| t >= d.begins_s && t <= d.ends_s;
        let past = track.iter().filter(|(t, _, _)| during(*t)).map(|(_, p, _)| (*p - c).dot(dir)).fold(f32::NEG_INFINITY, f32::max);
        assert!((past - extra_m).abs() < 0.01, "{what}: {past} m past the corner");
        assert!(track.iter().all(|(_, p, _)| polyline_distance(&[prev, c, c + dir * extra_m], *p) < 0.01 || polyline_distance(&route, *p) < 0.01));
        // Times on the poses: the first frame past the corner; back within 5 cm; back on the heading.
        let i = frame_at(&sim.truth, d.begins_s);
        assert!((track[i].1 - c).dot(dir) > 0.0 && (track[i - 1].1 - c).dot(dir) <= 0.0, "{what}");
        assert!(track[i].2 == track[i - 1].2, "{what}: walking straight through the corner");
        assert!(d.begins_s < d.turn_back_s && d.turn_back_s < d.back_at_corner_s && d.back_at_corner_s <= d.ends_s, "{what}: {d:?}");
        let far_i = frame_at(&sim.truth, (d.turn_back_s * 60.0).ceil() / 60.0);
        assert!(((track[far_i].1 - c).dot(dir) - extra_m).abs() < 0.01, "{what}: at the far point when turning back");
        let j = frame_at(&sim.truth, d.back_at_corner_s);
        assert!(track[j].1.distance(c) <= 0.05 && track[j - 1].1.distance(c) > 0.05, "{what}");
        let k = frame_at(&sim.truth, d.ends_s);
        assert!(track[k].1.distance(c) <= 0.05 && wrap(track[k].2 - h_out).abs() <= 15f32.to_radians(), "{what}");
        for (t, p, _) in &track {
            if *t < d.begins_s || *t > d.ends_s {
                assert!(polyline_distance(&route, *p) < 0.01, "{what}: off the route at {t} s");
            }
        }
        assert!(sim.summary.touch_s.is_some());
        let warnings = validate_and_replay(sim.meta.config.clone(), &sim.inputs);
        assert!(warnings.is_empty(), "{what}: {warnings:?}");
    }
}

#[test]
fn deviations_are_deterministic_and_bad_ones_are_clear_errors() {
    let room = room("L1");
    let both = deviating(3, Some(WrongTurn { at_corner: 2, turn_deg: 90.0, walk_m: 0.6 }), Some(Overshoot { at_corner: 1, extra_m: 0.5 }));
    let short = SimOptions { max_duration_s: 40.0, ..both.clone() };
    let a = simulate(&room, 3, &short).unwrap();
    let b = simulate(&room, 3, &short).unwrap();
    assert!(session_bytes(&a) == session_bytes(&b));
    assert_eq!(a.deviations(), b.deviations());
    let kinds: Vec<_> = a.deviations().iter().map(|d| (d.kind, d.corner)).collect();
    assert_eq!(kinds, vec![(DeviationKind::Overshoot, 1), (DeviationKind::WrongTurn, 2)], "in walking order");
    assert!(a.deviations()[0].ends_s < a.deviations()[1].begins_s);
    // Cut short by max_duration_s, the second deviation's times lie past the end.
    assert!(a.deviations()[1].begins_s > a.summary.duration_s);
    // The same corner for both is an option error.
    let mut same = both.clone();
    same.walk.overshoot = Some(Overshoot { at_corner: 2, extra_m: 0.5 });
    assert!(matches!(simulate(&room, 3, &same), Err(SimError::Options { field: "walk.overshoot.at_corner", .. })));
    // Blocked legs are errors: corner 2's overshoot runs into the furniture.
    let e = simulate(&room, 3, &deviating(3, None, Some(Overshoot { at_corner: 2, extra_m: 1.0 }))).unwrap_err();
    assert!(matches!(&e, SimError::Route(RouteError::Deviation { option: "walk.overshoot", .. })), "{e}");
    // More corners than the route has.
    let corners = simulate(&room, 3, &SimOptions { max_duration_s: 0.1, ..quick(3) }).unwrap().summary.route.waypoints_m.len() - 2;
    let e = simulate(&room, 3, &deviating(3, Some(WrongTurn { at_corner: corners + 1, turn_deg: 90.0, walk_m: 1.0 }), None)).unwrap_err();
    assert!(matches!(&e, SimError::Route(RouteError::Deviation { option: "walk.wrong_turn", .. })), "{e}");
    assert!(e.to_string().contains(&format!("corner {}", corners + 1)), "{e}");
    let e = simulate(&room, 3, &deviating(3, None, Some(Overshoot { at_corner: corners + 3, extra_m: 1.0 }))).unwrap_err();
    assert!(matches!(&e, SimError::Route(RouteError::Deviation { option: "walk.overshoot", .. })), "{e}");
    // Through a wall.
    let e = simulate(&room, 3, &deviating(3, None, Some(Overshoot { at_corner: 1, extra_m: 19.0 }))).unwrap_err();
    assert!(e.to_string().contains("furniture or a wall"), "{e}");
    // Bad values are option errors.
    let e = simulate(&room, 3, &deviating(3, Some(WrongTurn { at_corner: 0, turn_deg: 90.0, walk_m: 1.0 }), None)).unwrap_err();
    assert!(matches!(e, SimError::Options { field: "walk.wrong_turn.at_corner", .. }), "{e}");
    let e = simulate(&room, 3, &deviating(3, Some(WrongTurn { at_corner: 1, turn_deg: 5.0, walk_m: 1.0 }), None)).unwrap_err();
    assert!(matches!(e, SimError::Options { field: "walk.wrong_turn.turn_deg", .. }), "{e}");
    let e = simulate(&room, 3, &deviating(3, None, Some(Overshoot { at_corner: 1, extra_m: f32::NAN }))).unwrap_err();
    assert!(matches!(e, SimError::Options { field: "walk.overshoot.extra_m", .. }), "{e}");
    // In a --options file.
    let o: SimOptions = serde_json::from_str(r#"{"target_lock_at_s": null, "walk": {"wrong_turn": {"at_corner": 2, "turn_deg": -90, "walk_m": 1.5}, "overshoot": {"at_corner": 1, "extra_m": 0.7}}}"#).unwrap();
    assert_eq!(o.target_lock_at_s, None);
    assert_eq!(o.walk.wrong_turn, Some(WrongTurn { at_corner: 2, turn_deg: -90.0, walk_m: 1.5 }));
    assert_eq!(o.walk.overshoot, Some(Overshoot { at_corner: 1, extra_m: 0.7 }));
    assert!(serde_json::from_str::<SimOptions>(r#"{"walk": {"overshoot": {"corner": 1, "extra_m": 0.7}}}"#).is_err());
}
