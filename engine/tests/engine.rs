//! The engine core against good and bad input of every kind.
#![cfg(not(target_arch = "wasm32"))]

use touvigation::input::*;
use touvigation::output::{Output, Priority, Stage};
use touvigation::{Config, Emitted, Engine, InputError, Language};

fn frame(ts: f64, tracking: TrackingState) -> CameraFrame {
    let (w, h) = (16u32, 12u32);
    CameraFrame {
        timestamp_s: ts,
        world_from_camera: Pose { position_m: [ts as f32 * 0.5, 1.2, 0.0], orientation_xyzw: [0.0, 0.0, 0.0, 1.0] },
        intrinsics: Intrinsics { fx: 1450.0, fy: 1450.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 },
        tracking,
        depth_size: Some(DepthSize { width_px: w, height_px: h }),
        depth_m: vec![2.0; (w * h) as usize],
        confidence: vec![2; (w * h) as usize],
    }
}

fn drain(e: &mut Engine) -> Vec<Emitted> {
    std::iter::from_fn(|| e.poll_output()).collect()
}

/// Keep a camera running at 10 Hz from `from_t` to `to_t` (session s; sensor time = session + 9)
/// and collect everything said: speech is scheduled, so it comes out as time passes.
fn run_frames(e: &mut Engine, from_t: f64, to_t: f64, tracking: TrackingState) -> Vec<Emitted> {
    let mut out = Vec::new();
    let mut t = from_t;
    while t <= to_t + 1e-9 {
        for _ in 0..16 {
            let Some(due) = e.next_timeout().filter(|d| *d <= t) else {
                break;
            };
            e.handle_timeout(due);
        }
        assert!(e.next_timeout().is_none_or(|d| d > t), "a timer that does not move: {:?} at {t}", e.next_timer());
        e.handle_input(t, Input::Frame(frame(t + 9.0, tracking))).unwrap();
        out.extend(drain(e));
        t += 0.1;
    }
    out
}

fn warnings(out: &[Emitted]) -> Vec<String> {
    out.iter()
        .filter_map(|e| match &e.output {
            Output::Warning(w) => Some(w.code.clone()),
            _ => None,
        })
        .collect()
}

fn texts(out: &[Emitted]) -> Vec<String> {
    out.iter()
        .filter_map(|e| match &e.output {
            Output::Utterance(u) => Some(u.text.clone()),
            _ => None,
        })
        .collect()
}

/// An engine that has accepted one good frame at t = 1.
fn running() -> Engine {
    let mut e = Engine::new(Config::default());
    e.handle_input(1.0, Input::Frame(frame(10.0, TrackingState::Normal))).unwrap();
    drain(&mut e);
    e
}

fn assert_rejected(mut e: Engine, t: f64, input: Input, code: &str) {
    let before = e.snapshot();
    let err = e.handle_input(t, input).expect_err("must be rejected");
    assert_eq!(err.code(), code, "{err}");
    let out = drain(&mut e);
    assert_eq!(warnings(&out), vec![code.to_string()], "one warning with the error's code");
    let after = e.snapshot();
    assert_eq!(after.inputs_rejected, before.inputs_rejected + 1);
    assert_eq!(after.frames_accepted, before.frames_accepted, "a rejected input changes nothing");
    assert_eq!(after.world_from_camera, before.world_from_camera);
}

#[test]
fn accepts_a_good_frame_and_exposes_it() {
    let mut e = Engine::new(Config::default());
    e.handle_input(0.0, Input::Frame(frame(5.0, TrackingState::Normal))).unwrap();
    let s = e.snapshot();
    assert_eq!(s.frames_accepted, 1);
    assert_eq!(s.depth_frames_accepted, 1);
    assert_eq!(s.tracking, Some(TrackingState::Normal));
    assert_eq!(s.trail_world_m.len(), 1);
    assert!(!s.points_world_m.is_empty(), "depth points are sampled into the world");
    // 2 m straight ahead of an identity pose at (2.5, 1.2, 0) lies at z = -2.
    assert!(s.points_world_m.iter().all(|p| (p[2] + 2.0).abs() < 1e-3));
    assert_eq!(texts(&drain(&mut e)), vec!["Ready. Say what you are looking for."]);
}

#[test]
fn rejects_bad_time() {
    assert_rejected(running(), f64::NAN, Input::Steps(Steps { cumulative: 1 }), "non_finite_time");
    assert_rejected(running(), f64::INFINITY, Input::Steps(Steps { cumulative: 1 }), "non_finite_time");
    assert_rejected(running(), 0.5, Input::Steps(Steps { cumulative: 1 }), "time_went_backwards");
}

#[test]
fn rejects_bad_frames() {
    let good = || frame(11.0, TrackingState::Normal);
    let mut f = good();
    f.timestamp_s = 10.0;
    assert_rejected(running(), 2.0, Input::Frame(f), "frame_timestamp_not_increasing");
    let mut f = good();
    f.timestamp_s = f64::NAN;
    assert_rejected(running(), 2.0, Input::Frame(f), "non_finite");
    let mut f = good();
    f.world_from_camera.position_m[1] = f32::NAN;
    assert_rejected(running(), 2.0, Input::Frame(f), "non_finite");
    let mut f = good();
    f.world_from_camera.position_m[0] = 1e12;
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
    let mut f = good();
    f.world_from_camera.orientation_xyzw = [0.0, 0.0, 0.0, 0.0];
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
    let mut f = good();
    f.world_from_camera.orientation_xyzw = [f32::INFINITY, 0.0, 0.0, 1.0];
    assert_rejected(running(), 2.0, Input::Frame(f), "non_finite");
    let mut f = good();
    f.intrinsics.fx = -1.0;
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
    let mut f = good();
    f.intrinsics.cy = f32::NAN;
    assert_rejected(running(), 2.0, Input::Frame(f), "non_finite");
    let mut f = good();
    f.intrinsics.width_px = 0;
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
    let mut f = good();
    f.intrinsics.cx = 5000.0;
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
    let mut f = good();
    f.depth_m.truncate(7);
    assert_rejected(running(), 2.0, Input::Frame(f), "depth_size_mismatch");
    let mut f = good();
    f.confidence.push(1);
    assert_rejected(running(), 2.0, Input::Frame(f), "confidence_size_mismatch");
    let mut f = good();
    f.depth_size = None;
    assert_rejected(running(), 2.0, Input::Frame(f), "depth_without_size");
    let mut f = good();
    f.depth_size = Some(DepthSize { width_px: 100_000, height_px: 100_000 });
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
    let mut f = good();
    f.depth_size = Some(DepthSize { width_px: 0, height_px: 12 });
    assert_rejected(running(), 2.0, Input::Frame(f), "out_of_range");
}

#[test]
fn depth_holes_are_not_errors() {
    let mut e = running();
    let mut f = frame(11.0, TrackingState::Normal);
    f.depth_m[0] = f32::NAN;
    f.depth_m[1] = 0.0;
    f.depth_m[2] = -3.0;
    f.depth_m[3] = f32::INFINITY;
    f.confidence[4] = 200;
    e.handle_input(2.0, Input::Frame(f)).unwrap();
    assert!(e.snapshot().points_world_m.iter().all(|p| p.iter().all(|c| c.is_finite())));
}

#[test]
fn rejects_bad_detections_hands_steps_text_settings() {
    let det = |score: f32, b: [f32; 4], label: &str| {
        Input::Detections(Detections { frame_timestamp_s: 10.0, items: vec![Detection { label: label.into(), score, box_norm: b }] })
    };
    assert_rejected(running(), 2.0, det(f32::NAN, [0.1, 0.1, 0.2, 0.2], "cup"), "non_finite");
    assert_rejected(running(), 2.0, det(1.5, [0.1, 0.1, 0.2, 0.2], "cup"), "out_of_range");
    assert_rejected(running(), 2.0, det(0.5, [0.3, 0.1, 0.2, 0.2], "cup"), "out_of_range");
    assert_rejected(running(), 2.0, det(0.5, [0.1, 0.1, 0.2, 7.0], "cup"), "out_of_range");
    assert_rejected(running(), 2.0, det(0.5, [0.1, 0.1, 0.2, 0.2], &"x".repeat(1000)), "too_long");
    let many = Input::Detections(Detections {
        frame_timestamp_s: 10.0,
        items: vec![Detection { label: "cup".into(), score: 0.5, box_norm: [0.1, 0.1, 0.2, 0.2] }; 10_000],
    });
    assert_rejected(running(), 2.0, many, "too_long");

    let joint = HandJoint { x: 0.5, y: 0.5, confidence: 0.9, name: None };
    let hand = |joints: Vec<HandJoint>| Input::HandPose(HandPose { frame_timestamp_s: 10.0, chirality: None, origin: Default::default(), joints });
    assert_rejected(running(), 2.0, hand(vec![joint.clone(); 20]), "wrong_joint_count");
    let mut bad = vec![joint.clone(); 21];
    bad[8].x = f32::NAN;
    assert_rejected(running(), 2.0, hand(bad), "non_finite");
    let mut bad = vec![joint.clone(); 21];
    bad[0].confidence = 2.0;
    assert_rejected(running(), 2.0, hand(bad), "out_of_range");

    let mut e = running();
    e.handle_input(2.0, Input::Steps(Steps { cumulative: 10 })).unwrap();
    assert_rejected(e, 3.0, Input::Steps(Steps { cumulative: 9 }), "steps_went_backwards");

    let long = "a".repeat(100_000);
    assert_rejected(running(), 2.0, Input::UserCommand(UserCommand { text: long.clone(), source: CommandSource::Typed }), "too_long");
    assert_rejected(running(), 2.0, Input::LlmReply(LlmReply { id: 1, text: long }), "too_long");
    let settings = |h: f32| Input::Settings(SettingsPatch { user_height_m: Some(h), ..Default::default() });
    assert_rejected(running(), 2.0, settings(f32::NAN), "non_finite");
    assert_rejected(running(), 2.0, settings(9.0), "out_of_range");
    let rate = Input::Settings(SettingsPatch { speech_rate: Some(100.0), ..Default::default() });
    assert_rejected(running(), 2.0, rate, "out_of_range");
}

#[test]
fn malformed_json_is_reported_like_any_bad_input() {
    let mut e = running();
    let bad = serde_json::from_str::<Input>(r#"{"type":"frame","timestamp_s":"soon"}"#).unwrap_err();
    let err = e.report_malformed(2.0, "frame", &bad.to_string());
    assert!(matches!(err, InputError::Malformed(_)));
    assert_eq!(warnings(&drain(&mut e)), vec!["malformed"]);
    for text in [r#"{}"#, r#"{"type":"teleport"}"#, r#"{"type":"steps","cumulative":-1}"#, "[1,2", "null"] {
        assert!(serde_json::from_str::<Input>(text).is_err(), "{text}");
    }
}

#[test]
fn a_burst_of_bad_frames_warns_each_time_but_speaks_once() {
    let mut e = running();
    for i in 0..20 {
        let mut f = frame(11.0 + i as f64, TrackingState::Normal);
        f.world_from_camera.position_m[0] = f32::NAN;
        let _ = e.handle_input(2.0 + i as f64 * 0.1, Input::Frame(f));
    }
    let out = drain(&mut e);
    assert_eq!(warnings(&out).len(), 20);
    assert_eq!(texts(&out).len(), 1, "speech never floods");
}

#[test]
fn tracking_changes_are_announced_and_lost_frames_do_not_extend_the_trail() {
    let mut e = running();
    e.handle_input(2.0, Input::Frame(frame(11.0, TrackingState::NotAvailable))).unwrap();
    let out = drain(&mut e);
    assert!(out.iter().any(|o| matches!(o.output, Output::TrackingChanged { to: TrackingState::NotAvailable, .. })));
    let lost = out.iter().find_map(|o| match &o.output {
        Output::Utterance(u) => Some(u.clone()),
        _ => None,
    });
    let lost = lost.unwrap();
    assert_eq!(lost.priority, Priority::Urgent);
    assert!(lost.interrupt);
    assert!(lost.text.starts_with("Tracking lost"));
    assert_eq!(e.snapshot().trail_world_m.len(), 1, "an untracked pose is not trusted");
    // Said after the urgent message has been heard (it is progress, not a correction).
    let out = run_frames(&mut e, 2.5, 9.0, TrackingState::Normal);
    assert_eq!(texts(&out), vec!["Tracking is back."]);
    assert!(e.snapshot().trail_world_m.len() > 1, "tracked poses extend the trail again");
}

#[test]
fn a_blip_of_limited_tracking_is_not_said_but_a_lasting_one_and_its_end_are() {
    let mut e = running();
    let mut out = run_frames(&mut e, 2.0, 4.0, TrackingState::Normal);
    // Half a second of limited tracking (ARKit while the phone swings): guidance goes on.
    out.extend(run_frames(&mut e, 4.1, 4.6, TrackingState::Limited));
    out.extend(run_frames(&mut e, 4.7, 9.0, TrackingState::Normal));
    assert!(out.iter().any(|o| matches!(o.output, Output::TrackingChanged { to: TrackingState::Limited, .. })), "the host still sees every change");
    assert!(texts(&out).iter().all(|t| !t.starts_with("Tracking")), "{:?}", texts(&out));
    // Limited for 3 s: said once it has lasted 1.5 s, and its end too.
    let out = run_frames(&mut e, 9.1, 12.0, TrackingState::Limited);
    let said: Vec<(f64, String)> = out
        .iter()
        .filter_map(|o| match &o.output {
            Output::Utterance(u) => Some((o.t_s, u.text.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(said.iter().map(|(_, t)| t.as_str()).collect::<Vec<_>>(), vec!["Tracking is weak. Move slowly."]);
    assert!((10.55..10.75).contains(&said[0].0), "after 1.5 s of it: {said:?}");
    let out = run_frames(&mut e, 12.1, 16.0, TrackingState::Normal);
    assert_eq!(texts(&out), vec!["Tracking is back."]);
    // From lost to limited: the user was told of the loss, so the better news comes at once.
    e.handle_input(16.1, Input::Frame(frame(25.1, TrackingState::NotAvailable))).unwrap();
    let mut out = drain(&mut e);
    out.extend(run_frames(&mut e, 16.2, 24.0, TrackingState::Limited));
    assert_eq!(texts(&out), vec!["Tracking lost. Stand still and point the phone at the room.", "Tracking is weak. Move slowly."]);
}

#[test]
fn a_stalled_camera_is_announced_by_timeout_and_recovery_too() {
    let mut e = running();
    assert_eq!(e.next_timeout(), Some(2.0));
    e.handle_timeout(1.5);
    assert!(drain(&mut e).is_empty(), "not yet due");
    e.handle_timeout(2.0);
    let out = drain(&mut e);
    assert_eq!(warnings(&out), vec!["camera_stalled"]);
    assert_eq!(texts(&out), vec!["The camera has stopped. Stand still."]);
    assert_eq!(e.next_timeout(), None, "said once, not every tick");
    e.handle_input(3.0, Input::Frame(frame(11.0, TrackingState::Normal))).unwrap();
    let mut out = drain(&mut e);
    assert_eq!(e.next_timeout().map(|t| t <= 4.0), Some(true), "the stall watchdog is armed again");
    out.extend(run_frames(&mut e, 3.1, 8.0, TrackingState::Normal));
    assert_eq!(texts(&out), vec!["The camera is working again."]);
}

#[test]
fn commands_drive_the_stage_and_repeat_pause_stop_always_work() {
    let mut e = running();
    let cmd = |text: &str| Input::UserCommand(UserCommand { text: text.into(), source: CommandSource::Voice });
    e.handle_input(2.0, cmd("find the thermos cup")).unwrap();
    let out = drain(&mut e);
    assert!(out.iter().any(|o| o.output == Output::StageChanged { from: Stage::Idle, to: Stage::Searching }));
    assert_eq!(texts(&out), vec!["Looking for the thermos cup. Turn slowly to scan the room."]);
    assert_eq!(e.snapshot().requested_object.as_deref(), Some("thermos cup"));
    e.handle_input(2.1, cmd("repeat")).unwrap();
    assert_eq!(texts(&drain(&mut e)), vec!["Looking for the thermos cup. Turn slowly to scan the room."]);
    e.handle_input(2.2, cmd("pause")).unwrap();
    assert_eq!(e.snapshot().stage, Stage::Paused);
    e.handle_input(2.3, cmd("continue")).unwrap();
    assert_eq!(e.snapshot().stage, Stage::Searching);
    e.handle_input(2.4, cmd("stop")).unwrap();
    assert_eq!(e.snapshot().stage, Stage::Idle);
    assert_eq!(e.snapshot().requested_object, None);
    // Something not understood is answered (promptly, but after "Stopped." has been said).
    let mut e = running();
    e.handle_input(1.5, cmd("banana")).unwrap();
    let mut out = drain(&mut e);
    out.extend(run_frames(&mut e, 1.6, 3.0, TrackingState::Normal));
    assert_eq!(texts(&out), vec!["Sorry, I did not understand \"banana\"."]);
}

#[test]
fn saying_that_is_not_it_rules_the_locked_object_out_and_searches_again() {
    let mut e = running();
    let cmd = |text: &str| Input::UserCommand(UserCommand { text: text.into(), source: CommandSource::Voice });
    // Nothing found yet: said so, nothing changes.
    e.handle_input(1.5, cmd("that's not it")).unwrap();
    let mut out = drain(&mut e);
    out.extend(run_frames(&mut e, 1.6, 2.0, TrackingState::Normal));
    assert_eq!(texts(&out), vec!["I have not found anything yet."]);
    e.handle_input(2.1, cmd("find the thermos cup")).unwrap();
    drain(&mut e);
    let cup = TargetBox { label: "thermos cup".into(), min_m: [0.5, -0.5, -2.0], max_m: [0.6, -0.3, -1.9] };
    e.handle_input(2.2, Input::Target(cup)).unwrap();
    drain(&mut e);
    assert_eq!(e.snapshot().stage, Stage::Walking);
    e.handle_input(2.3, cmd("That's not it.")).unwrap();
    let mut out = drain(&mut e);
    out.extend(run_frames(&mut e, 2.4, 4.0, TrackingState::Normal));
    assert!(out.iter().any(|o| o.output == Output::TargetReleased { reason: touvigation::output::ReleaseReason::RejectedByUser }), "{out:?}");
    assert!(out.iter().any(|o| o.output == Output::StageChanged { from: Stage::Walking, to: Stage::Searching }));
    assert!(texts(&out).contains(&"All right, that is not the thermos cup. Turn slowly to scan; I will keep looking.".to_string()), "{:?}", texts(&out));
    let snap = e.snapshot();
    assert_eq!(snap.stage, Stage::Searching);
    assert_eq!(snap.requested_object.as_deref(), Some("thermos cup"), "still looking for it");
}

#[test]
fn mandarin_config_speaks_mandarin_and_settings_switch_language() {
    let mut e = Engine::new(Config { language: Language::Mandarin, ..Config::default() });
    e.handle_input(0.0, Input::Frame(frame(1.0, TrackingState::Normal))).unwrap();
    e.handle_input(0.1, Input::UserCommand(UserCommand { text: "帮我找保温杯".into(), source: CommandSource::Voice })).unwrap();
    let t = texts(&drain(&mut e));
    assert_eq!(t[1], "正在寻找保温杯。请慢慢转身扫描房间。");
    e.handle_input(0.2, Input::Settings(SettingsPatch { language: Some(Language::English), ..Default::default() })).unwrap();
    e.handle_input(0.3, Input::UserCommand(UserCommand { text: "stop".into(), source: CommandSource::Button })).unwrap();
    assert_eq!(texts(&drain(&mut e)), vec!["Stopped."]);
}

#[test]
fn output_queue_is_bounded_for_a_host_that_never_polls() {
    let mut e = running();
    for i in 0..10_000 {
        let _ = e.handle_input(2.0 + i as f64 * 1e-3, Input::Steps(Steps { cumulative: 0 }));
        let _ = e.handle_input(f64::NAN, Input::Steps(Steps { cumulative: 0 }));
    }
    let s = e.snapshot();
    assert!(s.outputs_dropped > 0);
    assert!(drain(&mut e).len() <= touvigation::engine::MAX_QUEUED_OUTPUTS);
}

#[test]
fn config_out_of_range_is_clamped_not_fatal() {
    let e = Engine::new(Config { user_height_m: f32::NAN, speech_rate: 1e9, ..Config::default() });
    assert_eq!(e.config().user_height_m, 1.70);
    assert_eq!(e.config().speech_rate, 4.0);
}

/// Seeded random input sequences, valid and invalid mixed: the engine never panics and its
/// snapshot stays finite and bounded. (The long runs are `touvigation fuzz`: engine/tests/fuzz.rs.)
#[test]
fn random_input_sequences_never_panic() {
    let mut rng = touvigation::rng::Rng::new(42);
    let mut pick = |n: u64| rng.below(n);
    let mut e = Engine::new(Config::default());
    let mut t = 0.0;
    let weird = [0.0f32, -1.0, 1.0, f32::NAN, f32::INFINITY, -f32::INFINITY, 1e30, -1e-30, 0.5, 960.0];
    for i in 0..5_000 {
        t += [0.0, 0.016, 0.1, -0.5, 0.033, 1e3][pick(6) as usize];
        let t_in = if pick(30) == 0 { f64::NAN } else { t };
        let w = weird[pick(10) as usize];
        let input = match pick(8) {
            0 | 1 | 2 => {
                let ts = i as f64 * [1.0, 1.0, 1.0, -1.0, 0.0][pick(5) as usize];
                let mut f = frame(ts, [TrackingState::Normal, TrackingState::Limited, TrackingState::NotAvailable][pick(3) as usize]);
                if pick(3) == 0 {
                    f.world_from_camera.position_m[pick(3) as usize] = w;
                }
                if pick(3) == 0 {
                    f.world_from_camera.orientation_xyzw[pick(4) as usize] = weird[pick(10) as usize];
                }
                if pick(3) == 0 {
                    f.intrinsics.fx = weird[pick(10) as usize].abs();
                }
                if pick(4) == 0 {
                    f.depth_m.truncate(pick(300) as usize);
                }
                if pick(4) == 0 {
                    f.depth_m.iter_mut().for_each(|d| *d = w);
                }
                Input::Frame(f)
            }
            3 => Input::Detections(Detections {
                frame_timestamp_s: w as f64,
                items: vec![Detection { label: "cup".into(), score: w, box_norm: [w, 0.1, 0.2, w] }],
            }),
            4 => Input::HandPose(HandPose {
                frame_timestamp_s: 1.0,
                chirality: None,
                origin: Default::default(),
                joints: vec![HandJoint { x: w, y: 0.5, confidence: 0.5, name: None }; pick(25) as usize],
            }),
            5 => Input::Steps(Steps { cumulative: pick(100) }),
            6 => Input::UserCommand(UserCommand {
                text: ["find the cup", "stop", "", "帮我找", "repeat", "pause"][pick(6) as usize].into(),
                source: CommandSource::Voice,
            }),
            _ => Input::Settings(SettingsPatch { user_height_m: Some(w), ..Default::default() }),
        };
        let _ = e.handle_input(t_in, input);
        if pick(5) == 0 {
            e.handle_timeout(t_in + [0.0, 1.0, 5.0, f64::NAN][pick(4) as usize]);
        }
        if pick(3) == 0 {
            while e.poll_output().is_some() {}
        }
    }
    let s = e.snapshot();
    assert!(s.points_world_m.len() <= touvigation::frames::MAX_SAMPLE_POINTS);
    assert!(s.trail_world_m.iter().flatten().all(|c| c.is_finite()));
    assert!(s.inputs_accepted > 500 && s.inputs_rejected > 500, "{} accepted, {} rejected", s.inputs_accepted, s.inputs_rejected);
    assert!(s.frames_accepted > 50);
}
