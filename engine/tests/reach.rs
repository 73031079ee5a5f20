//! The hand stage on simulated walks: every target position in both rooms (table, shelf, sofa,
//! chair, floor), the scripted walker reaching with the right hand (21 joints from the
//! simulator, with noise). The reach stage's transcript is golden
//! (`fixtures/golden/reach/`, `UPDATE_GOLDEN=1` rewrites it); "That is the thermos cup." fires
//! only with the true palm within 10 cm of the target, and never for a look-alike.
#![cfg(not(target_arch = "wasm32"))]

use std::path::PathBuf;

use glam::Vec3;
use touvigation::input::{Input, TargetBox};
use touvigation::output::{Output, Stage};
use touvigation::sim::options::SimOptions;
use touvigation::sim::room::Room;
use touvigation::sim::{simulate, Simulation};
use touvigation::{Config, Emitted, Engine};

fn room(name: &str) -> Room {
    let path = format!("{}/../fixtures/rooms/{name}.json", env!("CARGO_MANIFEST_DIR"));
    Room::from_json(&std::fs::read_to_string(&path).expect("room file")).expect("valid room")
}

fn replay(sim: &Simulation, replace_target: Option<&TargetBox>) -> Vec<Emitted> {
    replay_engine(sim, replace_target).1
}

fn replay_engine(sim: &Simulation, replace_target: Option<&TargetBox>) -> (Engine, Vec<Emitted>) {
    let mut engine = Engine::new(Config { user_height_m: sim.meta.config.user_height_m, seed: sim.meta.config.seed, ..Config::default() });
    let mut out = Vec::new();
    for (t, input) in &sim.inputs {
        while let Some(d) = engine.next_timeout().filter(|d| d <= t) {
            engine.handle_timeout(d);
        }
        let input = match (input, replace_target) {
            (Input::Target(_), Some(b)) => Input::Target(b.clone()),
            (i, _) => i.clone(),
        };
        let _ = engine.handle_input(*t, input);
        while let Some(e) = engine.poll_output() {
            if matches!(e.output, Output::StageChanged { to: Stage::Done, .. }) && std::env::var_os("REACH_DEBUG").is_some() {
                eprintln!("target now {:?}", engine.target());
                for en in engine.snapshot().ground.entities.iter().filter(|x| x.hits >= 3) {
                    eprintln!("entity {} {} {:?} {:?} hits {}", en.id, en.label, en.min_m, en.max_m, en.hits);
                }
                eprintln!("reach {:?}", engine.snapshot().reach.hand_m);
            }
            out.push(e);
        }
    }
    (engine, out)
}

/// Distance from a point to an axis-aligned box.
fn to_box(p: Vec3, lo: Vec3, hi: Vec3) -> f32 {
    (lo - p).max(p - hi).max(Vec3::ZERO).length()
}

fn reached_at(out: &[Emitted]) -> Option<f64> {
    out.iter().find(|e| matches!(&e.output, Output::StageChanged { to: Stage::Done, .. })).map(|e| e.t_s)
}

#[test]
fn every_target_position_is_reached_by_hand_and_confirmed_within_10_cm() {
    let golden_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/golden/reach");
    let mut failures = Vec::new();
    std::thread::scope(|scope| {
        let mut handles = Vec::new();
        for name in ["L1", "L2"] {
            for target in 1..=6usize {
                let golden_dir = golden_dir.clone();
                handles.push(scope.spawn(move || -> Result<(), String> {
                    let r = room(name);
                    // The hand rests on the object for 3 s (the default 1 s ends some sessions
                    // before the hand detector has seen the touch twice).
                    let mut opts = SimOptions { seed: 3, ..SimOptions::default() };
                    opts.walk.hold_s = 3.0;
                    let sim = simulate(&r, target, &opts).map_err(|e| e.to_string())?;
                    let out = replay(&sim, None);
                    let tag = format!("{name}-{target}");
                    let t_done = reached_at(&out).ok_or_else(|| format!("{tag}: never reached"))?;
                    // The true palm at that moment, against the true target box (room frame).
                    let tgt = r.target(target).ok_or("no target")?;
                    let o = &r.target_object;
                    let lo = tgt.position_m - Vec3::new(o.radius_m, 0.0, o.radius_m);
                    let hi = tgt.position_m + Vec3::new(o.radius_m, o.height_m, o.radius_m);
                    let frame = sim.truth.iter().rfind(|f| f.t_s <= t_done).ok_or("no frame")?;
                    let palm = frame.palm_center_room_m.map(Vec3::from_array).ok_or_else(|| format!("{tag}: arm down at reached"))?;
                    let d = to_box(palm, lo, hi);
                    if d > 0.10 {
                        return Err(format!("{tag}: reached said with the palm {d:.3} m from the cup"));
                    }
                    // Golden: the reach stage's lines.
                    let lines: Vec<String> = out
                        .iter()
                        .skip_while(|e| !matches!(&e.output, Output::StageChanged { to: Stage::Reaching, .. }))
                        .map(touvigation::transcript::line)
                        .collect();
                    let text = lines.join("\n") + "\n";
                    let path = golden_dir.join(format!("reach-{}.transcript", tag.to_lowercase()));
                    if std::env::var_os("UPDATE_GOLDEN").is_some() {
                        std::fs::create_dir_all(&golden_dir).map_err(|e| e.to_string())?;
                        std::fs::write(&path, &text).map_err(|e| e.to_string())?;
                    }
                    let expected = std::fs::read_to_string(&path).map_err(|e| format!("{tag}: {}: {e}", path.display()))?;
                    if text != expected {
                        return Err(format!("{tag}: reach transcript differs from {}", path.display()));
                    }
                    Ok(())
                }));
            }
        }
        for h in handles {
            match h.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failures.push(e),
                Err(_) => failures.push("a session panicked".into()),
            }
        }
    });
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn touching_a_look_alike_next_to_the_target_is_never_announced() {
    // The walker reaches for the cup at L1-1; the engine's target is a look-alike 30 cm to its
    // side (as if the lock had landed on a steel bottle there). The hand touches the wrong one.
    let mut r = room("L1");
    // A steel bottle of the cup's shape really stands there.
    let t1 = r.target(1).expect("L1-1").clone();
    let with = touvigation::sim::distractors::with_similar_distractors(&r, &t1, false, 0, 3);
    r = with;
    let shape = touvigation::sim::geometry::Shape::Cylinder {
        center_m: t1.position_m + Vec3::new(0.30, r.target_object.height_m * 0.5, 0.0),
        radius_m: r.target_object.radius_m,
        half_height_m: r.target_object.height_m * 0.5,
    };
    let mut bottle = r.objects.iter().find(|o| o.class.as_deref() == Some("bottle")).expect("a bottle in L1").clone();
    bottle.id = "look_alike".into();
    bottle.label = "steel water bottle".into();
    bottle.parts.truncate(1);
    bottle.parts[0].shape = shape;
    r.objects.push(bottle);
    // No tracking drift here: the pinned boxes (true ones, drift-free) must stay exact, or the
    // engine rightly finds the look-alike's box empty and grounds the cup itself (drift is the
    // re-anchoring's job, exercised by the test above).
    let mut opts = SimOptions { seed: 3, ..SimOptions::default() };
    opts.tracking.drift_per_m = 0.0;
    opts.tracking.drift_walk_m_per_sqrt_m = 0.0;
    let sim = simulate(&r, 1, &opts).expect("simulates");
    let lock = sim.target_lock().expect("pinned").target.clone();
    // Shift along the world direction of room +x (the world frame is the first camera's).
    let f0 = &sim.truth[0];
    let world_from_room = f0.reported.rotation() * f0.camera_room.rotation().inverse();
    let shift = world_from_room * Vec3::new(0.30, 0.0, 0.0);
    let look_alike = TargetBox {
        label: lock.label.clone(),
        min_m: (Vec3::from_array(lock.min_m) + shift).to_array(),
        max_m: (Vec3::from_array(lock.max_m) + shift).to_array(),
    };
    let honest = replay(&sim, None);
    assert!(reached_at(&honest).is_some(), "the same walk reaches the true target");
    let fooled = replay(&sim, Some(&look_alike));
    if std::env::var_os("REACH_DEBUG").is_some() {
        for e in &fooled {
            eprintln!("{}", touvigation::transcript::line(e));
        }
        eprintln!("fake box {look_alike:?}");
    }
    assert!(reached_at(&fooled).is_none(), "announced a touch of the wrong object");
    assert!(!fooled.iter().any(|e| matches!(&e.output, Output::Utterance(u) if u.text.starts_with("That is the"))));
    assert!(!fooled.iter().any(|e| matches!(&e.output, Output::TargetReleased { .. })), "the look-alike is there: the lock holds");
    assert!(fooled.iter().any(|e| matches!(&e.output, Output::StageChanged { to: Stage::Reaching, .. })), "the hand stage ran");
}

#[test]
fn with_the_llm_the_touch_route_is_asked_for_on_entry_and_its_answer_is_said() {
    let r = room("L1");
    let mut opts = SimOptions { seed: 3, ..SimOptions::default() };
    opts.walk.hold_s = 3.0;
    // The route and the feel follow the first hand cue or "show me your hand", or come a few
    // seconds after the height (`reach::stage`): this person stands facing it a while before
    // raising the hand, as one waiting for them would (with the default 0.4 s, the hand is on
    // the thermos before either).
    opts.walk.look_s = 14.0;
    let sim = simulate(&r, 3, &opts).expect("simulates");
    let mut engine = Engine::new(Config { user_height_m: sim.meta.config.user_height_m, seed: 3, ..Config::default() });
    let settings = Input::Settings(touvigation::input::SettingsPatch { llm_enabled: Some(true), ..Default::default() });
    engine.handle_input(0.0, settings).expect("settings");
    let answer = serde_json::json!({
        "anchors": ["the rack's middle shelf", "the thermos cup"], "object_position": "two palms from the left upright",
        "nearby_objects": ["a water bottle"], "material": "stainless steel", "shape": "tall cylinder", "texture": "smooth",
        "size": "about a hand tall", "tactile_features": ["a ribbed screw lid"]
    })
    .to_string();
    let mut requests = Vec::new();
    let mut out = Vec::new();
    for (t, input) in &sim.inputs {
        while let Some(d) = engine.next_timeout().filter(|d| d <= t) {
            engine.handle_timeout(d);
        }
        let _ = engine.handle_input(*t, input.clone());
        while let Some(e) = engine.poll_output() {
            if let Output::LlmRequest(req) = &e.output {
                requests.push(req.clone());
                if req.schema_name == "touvigation_touch_route_v1" {
                    // Answered at once (as a fast local server would).
                    let reply = Input::LlmReply(touvigation::input::LlmReply { id: req.id, text: answer.clone() });
                    engine.handle_input(e.t_s.max(*t), reply).expect("reply accepted");
                }
            }
            out.push(e);
        }
    }
    let route_requests: Vec<_> = requests.iter().filter(|r| r.schema_name == "touvigation_touch_route_v1").collect();
    assert_eq!(route_requests.len(), 1, "one touch-route request on entering the hand stage");
    assert!(route_requests[0].prompt.contains("thermos cup"));
    assert!(touvigation::ground::schema_json(&route_requests[0].schema_name).is_some());
    let spoken: Vec<String> = out.iter().filter_map(|e| if let Output::Utterance(u) = &e.output { Some(u.text.clone()) } else { None }).collect();
    assert!(spoken.iter().any(|s| s.contains("Find the rack's middle shelf, then the thermos cup, two palms from the left upright")), "{spoken:#?}");
    // On entry the gist of the LLM's description (not the built-in "Typically: ..."); "describe
    // it" says the whole.
    assert!(spoken.iter().any(|s| s.to_lowercase().contains("stainless steel") && !s.contains("Typically")), "{spoken:#?}");
    let whole = engine.reach().describe().map(|p| p.text(touvigation::Language::English)).unwrap_or_default();
    assert!(whole.contains("with a ribbed screw lid"), "{whole}");
}

#[test]
fn i_cannot_feel_it_after_that_is_the_thermos_cup_guides_the_hand_on() {
    let r = room("L1");
    let sim = simulate(&r, 1, &SimOptions { seed: 1, ..SimOptions::default() }).expect("simulates");
    let mut engine = Engine::new(Config { user_height_m: sim.meta.config.user_height_m, seed: 1, ..Config::default() });
    let say = |engine: &mut Engine, t: f64, text: &str| {
        let command = touvigation::input::UserCommand { text: text.into(), source: touvigation::input::CommandSource::Voice };
        engine.handle_input(t, Input::UserCommand(command)).expect("command accepted");
    };
    let mut out: Vec<Emitted> = Vec::new();
    let mut stage = Stage::Idle;
    let mut asked_while_searching = false;
    let mut asked_after_reached_s = None;
    for (t, input) in &sim.inputs {
        while let Some(d) = engine.next_timeout().filter(|d| d <= t) {
            engine.handle_timeout(d);
        }
        let _ = engine.handle_input(*t, input.clone());
        while let Some(e) = engine.poll_output() {
            if let Output::StageChanged { to, .. } = e.output {
                stage = to;
            }
            out.push(e);
        }
        if !asked_while_searching && stage == Stage::Searching {
            asked_while_searching = true;
            say(&mut engine, *t, "I can't feel it");
        }
        if asked_after_reached_s.is_none() && stage == Stage::Done {
            asked_after_reached_s = Some(*t);
            say(&mut engine, *t, "I can't feel it");
        }
    }
    // The recording ends as the touch is said: the answer is said once that has been heard.
    // The camera goes on (its last frame again, 10 a second), or the engine's "The camera has
    // stopped" would take the answer's place whenever the touch came a little later.
    let last_s = sim.inputs.last().map_or(0.0, |(t, _)| *t);
    let last_frame = sim.inputs.iter().rev().find_map(|(t, i)| if let Input::Frame(f) = i { Some((*t, f.clone())) } else { None });
    if let Some((frame_t_s, frame)) = last_frame {
        for k in 1..=50 {
            let t = last_s + 0.1 * k as f64;
            while let Some(d) = engine.next_timeout().filter(|d| *d <= t) {
                engine.handle_timeout(d);
            }
            let mut f = frame.clone();
            f.timestamp_s += t - frame_t_s;
            let _ = engine.handle_input(t, Input::Frame(f));
        }
    }
    let end_s = last_s + 10.0;
    while let Some(d) = engine.next_timeout().filter(|d| *d <= end_s) {
        engine.handle_timeout(d);
    }
    while let Some(e) = engine.poll_output() {
        out.push(e);
    }
    let spoken: Vec<(f64, String)> = out.iter().filter_map(|e| if let Output::Utterance(u) = &e.output { Some((e.t_s, u.text.clone())) } else { None }).collect();
    for (t, s) in &spoken { eprintln!("SPOKEN {t:.2} {s}"); }
    for e in &out { if let Output::StageChanged { .. } | Output::TargetLocked(_) = &e.output { eprintln!("EV {:.2} {:?}", e.t_s, e.output); } }
    eprintln!("AT {:?}", asked_after_reached_s);
    assert!(spoken.iter().any(|(_, s)| s == "I have not found anything yet."), "nothing to feel while searching: {spoken:#?}");
    let at = asked_after_reached_s.expect("the scripted walker reaches the thermos");
    // Still the thermos (no new search), guided on from where the hand is.
    assert!(out.iter().any(|e| e.t_s >= at && matches!(e.output, Output::StageChanged { from: Stage::Done, to: Stage::Reaching })), "{spoken:#?}");
    assert!(spoken.iter().any(|(t, s)| *t >= at && s.starts_with("Not there yet.")), "{spoken:#?}");
    assert!(!out.iter().any(|e| matches!(e.output, Output::TargetReleased { .. })), "the lock stays");
    assert!(engine.target().is_some());
}
