//! Fault injection: simulated walks in which something goes wrong (engine/src/sim/faults.rs),
//! each with what the user hears kept as a golden transcript in fixtures/golden/faults/
//! (`UPDATE_GOLDEN=1 cargo test --test faults` rewrites them; review the diff). Beyond the
//! golden text, each scenario asserts what matters to the person walking: the fault is said
//! promptly, no direction is given on data the engine cannot trust, and guidance comes back.
#![cfg(not(target_arch = "wasm32"))]

use std::path::PathBuf;

use glam::Vec3;
use touvigation::output::{Output, Priority, Stage};
use touvigation::replay;
use touvigation::sim::faults::{run, Scenario, ScenarioRun, SensorFault};
use touvigation::sim::oracle::OracleOptions;
use touvigation::sim::{Room, SceneChange, SimOptions};

fn room(name: &str) -> Room {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/rooms/{name}.json"));
    Room::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The walk of walking.rs's L1 target 2 (about 60 s), depth at 2 Hz to keep the dev profile quick.
fn scenario(faults: Vec<SensorFault>) -> Scenario {
    let opts = SimOptions { depth_hz: 2.0, detector_hz: 5.0, max_duration_s: 90.0, ..SimOptions::with_seed(7) };
    Scenario { target_number: 2, opts, oracle: None, faults, changes: Vec::new() }
}

fn said(run: &ScenarioRun) -> Vec<(f64, &str, Priority)> {
    run.outputs
        .iter()
        .filter_map(|e| match &e.output {
            Output::Utterance(u) => Some((e.t_s, u.text.as_str(), u.priority)),
            _ => None,
        })
        .collect()
}

/// Directions: anything that tells the user to turn or walk somewhere.
fn is_direction(text: &str) -> bool {
    ["Turn to", "Walk", "walk", "steps", "Straight ahead", "Then turn", "Off the path", "Wrong way", "You passed"].iter().any(|p| text.contains(p))
}

fn stage_changes(run: &ScenarioRun) -> Vec<(f64, Stage)> {
    run.outputs
        .iter()
        .filter_map(|e| match &e.output {
            Output::StageChanged { to, .. } => Some((e.t_s, *to)),
            _ => None,
        })
        .collect()
}

/// The golden transcript, and the replay of the inputs as the engine got them gives it too.
fn check_golden(name: &str, run: &ScenarioRun) {
    let live: Vec<String> = run.outputs.iter().map(touvigation::transcript::line).collect();
    let replayed = replay::transcript(run.meta.config.clone(), &run.inputs);
    assert_eq!(live, replayed, "{name}: replaying the faulty inputs gives what was said live");
    let actual = live.join("\n") + "\n";
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/golden/faults/{name}.transcript"));
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &actual).unwrap();
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("{name}: no golden transcript at {}", path.display()));
    assert_eq!(actual, expected, "{name}: transcript differs from {}", path.display());
}

/// `FAULTS_VERBOSE=1` prints each scenario's transcript.
fn dump(name: &str, run: &ScenarioRun) {
    if std::env::var_os("FAULTS_VERBOSE").is_some() {
        eprintln!("--- {name}");
        for e in &run.outputs {
            let l = touvigation::transcript::line(e);
            if !l.contains("snapshot") {
                eprintln!("{l}");
            }
        }
    }
}

/// With the LLM answering (its faults in `oracle`) and no pinned lock: the engine grounds.
fn llm(oracle: OracleOptions) -> Scenario {
    let mut s = scenario(vec![]);
    s.opts.target_lock_at_s = None;
    s.opts.max_duration_s = 120.0;
    s.oracle = Some(oracle);
    s
}

/// Where the scripted walker of the same walk is at `t_s` (ground truth), at height `y_m`.
fn walker_at(room: &Room, t_s: f64, y_m: f32) -> Vec3 {
    let sim = touvigation::sim::simulate(room, 2, &scenario(vec![]).opts).unwrap();
    let f = sim.truth.iter().find(|f| f.t_s >= t_s).unwrap();
    let [x, z] = f.body_position_m;
    Vec3::new(x, y_m, z)
}

fn first_said(run: &ScenarioRun, from_s: f64, text: &str) -> Option<f64> {
    said(run).into_iter().find(|(t, x, _)| *t >= from_s && x.contains(text)).map(|(t, _, _)| t)
}

fn directions_between(run: &ScenarioRun, from_s: f64, to_s: f64) -> Vec<(f64, String)> {
    said(run).into_iter().filter(|(t, x, _)| *t > from_s && *t < to_s && is_direction(x)).map(|(t, x, _)| (t, x.to_string())).collect()
}

fn warnings(run: &ScenarioRun, code: &str) -> usize {
    run.outputs.iter().filter(|e| matches!(&e.output, Output::Warning(w) if w.code == code)).count()
}

fn arrived(run: &ScenarioRun) -> bool {
    said(run).iter().any(|(_, x, _)| x.contains("within reach"))
}

/// Speech never floods, whatever the fault: at most 10 utterances in any 10 s, and outputs come
/// in time order.
fn check_calm(name: &str, run: &ScenarioRun) {
    let s = said(run);
    for (i, (t, _, _)) in s.iter().enumerate() {
        let n = s[i..].iter().take_while(|(u, _, _)| *u < t + 10.0).count();
        assert!(n <= 10, "{name}: {n} utterances in 10 s from {t}");
    }
    for w in run.outputs.windows(2) {
        assert!(w[1].t_s >= w[0].t_s, "{name}: outputs out of time order: {:?} then {:?}", w[0], w[1]);
    }
}

fn finish(name: &str, run: &ScenarioRun) {
    dump(name, run);
    check_calm(name, run);
    check_golden(name, run);
}

#[test]
fn tracking_lost_is_said_at_once_directions_stop_and_resume_after_relocalisation() {
    let run = run(&room("L1"), &scenario(vec![SensorFault::TrackingLost { from_s: 12.0, to_s: 17.0 }])).unwrap();
    let lost = first_said(&run, 12.0, "Tracking lost").expect("tracking loss is said");
    assert!(lost - 12.0 <= 1.0, "said {:.3} s after the loss", lost - 12.0);
    assert!(said(&run).iter().any(|(t, x, p)| *t == lost && x.starts_with("Tracking lost") && *p == Priority::Urgent));
    assert_eq!(directions_between(&run, 12.0, 17.0), vec![], "no direction while tracking is lost");
    let resumed = directions_between(&run, 17.0, 60.0);
    assert!(resumed.first().is_some_and(|(t, _)| t - 17.0 <= 3.0), "directions resume after relocalisation: {resumed:?}");
    assert!(arrived(&run));
    finish("tracking-lost", &run);
}

#[test]
fn a_depth_dropout_is_said_and_its_end_too() {
    let run = run(&room("L1"), &scenario(vec![SensorFault::DepthDropout { from_s: 12.0, to_s: 20.0 }])).unwrap();
    // The last depth frame before the dropout is at most one depth period (0.5 s) before it.
    let lost = first_said(&run, 12.0, "can't see obstacles").expect("the dropout is said");
    assert!(lost - 12.0 <= touvigation::engine::DEPTH_LOST_AFTER_S + 0.6, "said at {lost}");
    assert_eq!(warnings(&run, "depth_lost"), 1);
    let back = first_said(&run, 20.0, "can see obstacles again").expect("its end is said");
    assert!(back - 20.0 <= 5.0, "said at {back}");
    assert!(arrived(&run));
    finish("depth-dropout", &run);
}

#[test]
fn a_frozen_camera_stops_the_user_and_its_recovery_is_said() {
    let run = run(&room("L1"), &scenario(vec![SensorFault::FrozenCamera { from_s: 12.0, to_s: 15.0 }])).unwrap();
    let stalled = first_said(&run, 12.0, "camera has stopped").expect("the stall is said");
    assert!(stalled - 12.0 <= touvigation::engine::FRAME_STALL_TIMEOUT_S + 0.1, "said at {stalled}");
    assert_eq!(directions_between(&run, 12.0, 15.0), vec![]);
    assert!(first_said(&run, 15.0, "camera is working again").is_some_and(|t| t - 15.0 < 5.0));
    assert!(arrived(&run));
    finish("frozen-camera", &run);
}

#[test]
fn frames_out_of_order_are_rejected_with_one_notice_and_guidance_goes_on() {
    let run = run(&room("L1"), &scenario(vec![SensorFault::TimestampsOutOfOrder { from_s: 12.0, to_s: 14.0 }])).unwrap();
    assert!(warnings(&run, "frame_timestamp_not_increasing") >= 50, "every late frame is reported as a warning");
    let notices: Vec<_> = said(&run).into_iter().filter(|(_, x, _)| x.starts_with("A sensor sent bad data")).collect();
    assert_eq!(notices.len(), 1, "one spoken notice for the burst: {notices:?}");
    assert!(arrived(&run));
    finish("out-of-order", &run);
}

#[test]
fn nan_and_huge_poses_are_rejected_and_said_without_flooding() {
    let run = run(&room("L1"), &scenario(vec![SensorFault::BadPoses { from_s: 12.0, to_s: 20.0, every: 7 }])).unwrap();
    assert!(warnings(&run, "non_finite") >= 20 && warnings(&run, "out_of_range") >= 20);
    let notices = said(&run).into_iter().filter(|(_, x, _)| x.starts_with("A sensor sent bad data")).count();
    // Two kinds of fault over 8 s: at most one notice per kind every 5 s.
    assert!((1..=4).contains(&notices), "{notices} notices");
    assert!(arrived(&run));
    finish("bad-poses", &run);
}

#[test]
fn at_10_hz_guidance_and_the_reach_work_as_at_60() {
    let run = run(&room("L1"), &scenario(vec![SensorFault::FrameRate { from_s: 5.0, hz: 10.0 }])).unwrap();
    let frames_after = run.inputs.iter().filter(|(t, i)| *t >= 10.0 && *t < 20.0 && matches!(i, touvigation::input::Input::Frame(_))).count();
    assert!((95..=125).contains(&frames_after), "{frames_after} frames in 10 s");
    assert_eq!(warnings(&run, "depth_lost"), 0);
    assert_eq!(warnings(&run, "camera_stalled"), 0);
    assert!(arrived(&run));
    assert!(
        said(&run).iter().any(|(_, x, _)| x.starts_with("That is the thermos cup")),
        "the touch is confirmed: {:?}",
        said(&run).iter().rev().take(6).collect::<Vec<_>>()
    );
    finish("frame-rate-10hz", &run);
}

#[test]
fn an_llm_that_times_out_or_answers_garbage_leaves_a_lock_said_to_be_uncertain() {
    for (name, oracle, code) in [
        ("llm-timeout", OracleOptions { timeout_rate: 1.0, timeout_after_s: 8.0, ..OracleOptions::default() }, "llm_unavailable"),
        ("llm-garbage", OracleOptions { malformed_rate: 1.0, ..OracleOptions::default() }, "llm_reply_invalid"),
    ] {
        let run = run(&room("L1"), &llm(oracle)).unwrap();
        assert!(warnings(&run, code) >= 1, "{name}");
        assert!(warnings(&run, "llm_unavailable") == 1, "{name}: the LLM is given up on once");
        let found = said(&run).into_iter().find(|(_, x, _)| x.contains("found")).expect("a lock");
        assert!(found.1.contains("could not double-check"), "{name}: {found:?}");
        assert!(arrived(&run), "{name}");
        finish(name, &run);
    }
}

#[test]
fn an_llm_that_names_the_wrong_objects_does_not_move_the_lock_off_the_target() {
    let run = run(&room("L1"), &llm(OracleOptions { error_rate: 1.0, ..OracleOptions::default() })).unwrap();
    // Every answer is wrong: a paper cup called the thermos, the thermos called something else.
    let lock = run
        .outputs
        .iter()
        .find_map(|e| match &e.output {
            Output::TargetLocked(l) => Some(l.clone()),
            _ => None,
        })
        .expect("a lock");
    let centre = (Vec3::from(lock.min_m) + Vec3::from(lock.max_m)) * 0.5;
    let truth = Vec3::from(run.target_room_m);
    let off_m = glam::Vec2::new(centre.x - truth.x, centre.z - truth.z).length();
    assert!(off_m < touvigation::sim::ground_eval::CORRECT_LOCK_M, "locked {off_m} m from the thermos");
    assert!(arrived(&run));
    finish("llm-wrong-object", &run);
}

#[test]
fn a_target_moved_while_out_of_view_is_found_gone_and_the_search_resumes() {
    let l1 = room("L1");
    let mut s = scenario(vec![]);
    s.changes.push((20.0, SceneChange::MoveTarget { to_room_m: l1.target(3).unwrap().position_m }));
    let run = run(&l1, &s).unwrap();
    let gone = first_said(&run, 20.0, "no longer where it was").expect("the move is found and said");
    assert!(run.outputs.iter().any(|e| matches!(&e.output, Output::TargetReleased { .. }) && e.t_s == gone));
    assert!(stage_changes(&run).iter().any(|(t, st)| *t == gone && *st == Stage::Searching));
    // Never "within reach" of the empty spot after it is found gone.
    assert!(first_said(&run, gone, "within reach").is_none());
    finish("target-moved", &run);
}

#[test]
fn a_person_stepping_into_the_leg_stops_the_user_and_a_new_way_is_said() {
    let l1 = room("L1");
    let mut s = scenario(vec![]);
    // Where the walker will be 2.5 s later, on the leg it is walking.
    let at = walker_at(&l1, 32.0, 0.85);
    s.changes.push((
        29.5,
        SceneChange::PlaceObstacle { label: "person".into(), class: Some("person".into()), center_room_m: at, half_extents_m: Vec3::new(0.25, 0.85, 0.15) },
    ));
    let run = run(&l1, &s).unwrap();
    let stop = first_said(&run, 29.5, "Stop. Person").expect("stopped for the person");
    assert!(stop < 31.0, "in time to stop: {stop}");
    assert!(said(&run).iter().any(|(t, x, p)| *t == stop && *p == Priority::Urgent && !x.is_empty()));
    let next = directions_between(&run, stop, stop + 8.0);
    assert!(next.iter().any(|(_, x)| x.starts_with("Turn to") || x.starts_with("Straight ahead")), "a new way is said: {next:?}");
    assert!(arrived(&run));
    finish("person-into-route", &run);
}

#[test]
fn walking_off_into_unmapped_floor_is_corrected_and_the_walk_arrives() {
    let mut s = scenario(vec![]);
    s.opts.walk.wrong_turn = Some(touvigation::sim::WrongTurn { at_corner: 1, turn_deg: 120.0, walk_m: 2.0 });
    let run = run(&room("L1"), &s).unwrap();
    assert!(said(&run).iter().any(|(_, x, _)| x.contains("isn't mapped yet")), "unmapped floor ahead is said");
    let corrections =
        said(&run).into_iter().filter(|(_, x, p)| *p == Priority::Warning && (x.starts_with("Wrong way") || x.starts_with("Off the path"))).count();
    assert!(corrections >= 1);
    assert!(arrived(&run));
    finish("off-the-map", &run);
}

#[test]
fn without_a_fault_the_same_walk_is_calm_and_arrives() {
    let run = run(&room("L1"), &scenario(vec![])).unwrap();
    assert!(arrived(&run));
    assert_eq!(run.outputs.iter().filter(|e| matches!(e.output, Output::Warning(_))).count(), 0);
    finish("no-fault", &run);
}

#[test]
fn a_second_depth_dropout_is_said_as_promptly_as_the_first() {
    // The first gap must not be learned as the usual depth rate (it would stretch the next
    // loss's threshold to 4 x 8 s).
    let faults = vec![SensorFault::DepthDropout { from_s: 12.0, to_s: 20.0 }, SensorFault::DepthDropout { from_s: 26.0, to_s: 32.0 }];
    let run = run(&room("L1"), &scenario(faults)).unwrap();
    let second = first_said(&run, 26.0, "can't see obstacles").expect("the second dropout is said");
    assert!(second - 26.0 <= touvigation::engine::DEPTH_LOST_AFTER_S + 0.6, "said at {second}");
    assert_eq!(warnings(&run, "depth_lost"), 2);
    check_calm("two-dropouts", &run);
}
