//! The clock-direction tutorial end to end: a person in the interactive simulator who does what
//! the structured cues say (turn to the clock hour, stop at the tone, walk the steps) hears the
//! four directions confirmed by a tone, then the countdown, and the engine returns to idle.
#![cfg(not(target_arch = "wasm32"))]

use touvigation::guide::tutorial::EarconKind;
use touvigation::input::{CommandSource, UserCommand};
use touvigation::output::{Cue, Stage};
use touvigation::sim::interactive::{Controls, InteractiveSim};
use touvigation::sim::Room;
use touvigation::{Engine, Input, Output};

const TURN_RAD_S: f32 = 1.2;
const WALK_M_S: f32 = 0.5;

fn room(name: &str) -> Room {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/rooms/{name}.json"));
    Room::from_json(&std::fs::read_to_string(path).expect("room file")).expect("room")
}

/// Yaw change (positive left, as the body's yaw) for a clock hour (positive to the right).
fn yaw_for_clock(clock: u8) -> f32 {
    let right_deg = clock as f32 * 30.0;
    let right_deg = if right_deg > 180.0 { right_deg - 360.0 } else { right_deg };
    -right_deg.to_radians()
}

#[derive(Default)]
struct Heard {
    texts: Vec<String>,
    earcons: Vec<EarconKind>,
    stages: Vec<Stage>,
}

/// Runs the tutorial with a cooperative person; returns what was heard.
fn run(room_name: &str, turn_over: f32) -> Heard {
    let room = room(room_name);
    let mut sim = InteractiveSim::new(&room, 1, 11, 1.7).expect("sim");
    let mut engine = Engine::new(sim.meta().config.clone());
    let mut heard = Heard::default();
    let mut controls = Controls::default();
    let mut turn_left_rad = 0.0_f32;
    let mut walking = false;
    // Look around first so the map sees the floor ahead (the tutorial's walk needs free floor).
    for _ in 0..20 {
        for (t, input) in sim.step(0.1, controls) {
            engine.handle_input(t, input).expect("valid sensor input");
        }
    }
    let t0 = sim.t_s();
    engine
        .handle_input(t0, Input::UserCommand(UserCommand { text: "start the tutorial".into(), source: CommandSource::Voice }))
        .expect("command");
    for _ in 0..1800 {
        for (t, input) in sim.step(0.05, controls) {
            engine.handle_input(t, input).expect("valid sensor input");
        }
        if engine.next_timeout().is_some_and(|d| d <= sim.t_s()) {
            engine.handle_timeout(sim.t_s());
        }
        while let Some(e) = engine.poll_output() {
            match e.output {
                Output::Utterance(u) => {
                    heard.texts.push(u.text.clone());
                    match u.cue {
                        Some(Cue::Turn { clock }) => {
                            // People over-rotate a little; the tone tells them to stop.
                            turn_left_rad = yaw_for_clock(clock) * turn_over;
                        }
                        Some(Cue::Walk { .. }) => walking = true,
                        Some(Cue::Stop) => walking = false,
                        _ => {}
                    }
                }
                Output::Earcon { kind } => {
                    heard.earcons.push(kind);
                    if kind == EarconKind::Aligned {
                        turn_left_rad = 0.0;
                    }
                }
                Output::StageChanged { to, .. } => heard.stages.push(to),
                _ => {}
            }
        }
        let dt = 0.05;
        let turn = turn_left_rad.signum() * TURN_RAD_S.min(turn_left_rad.abs() / dt);
        turn_left_rad -= turn * dt;
        controls = Controls { turn_rad_s: turn, walk_m_s: if walking { WALK_M_S } else { 0.0 } };
        if heard.stages.last() == Some(&Stage::Idle) {
            break;
        }
    }
    heard
}

#[test]
fn a_cooperative_person_completes_the_tutorial() {
    let heard = run("L1", 1.0);
    assert_eq!(heard.stages, vec![Stage::Tutorial, Stage::Idle], "{:?}", heard.texts);
    assert_eq!(heard.earcons.iter().filter(|k| **k == EarconKind::Aligned).count(), 4, "{:?}", heard.texts);
    let texts = heard.texts.join(" | ");
    assert!(texts.contains("Clock directions tutorial") && texts.contains("Turn to 3 o'clock."), "{texts}");
    assert!(texts.contains("Turn to 6 o'clock.") && texts.contains("Turn to 9 o'clock.") && texts.contains("Turn to 2 o'clock."), "{texts}");
    // Either the walk with its countdown, or (no free floor ahead) the honest short ending.
    if texts.contains("Now walk") {
        assert!(texts.contains("1.") && texts.contains("Well done. You found 4 of 4 directions."), "{texts}");
        assert_eq!(heard.earcons.last(), Some(&EarconKind::Done));
    } else {
        assert!(texts.contains("not enough free floor ahead"), "{texts}");
    }
}

#[test]
fn overshooting_turns_get_a_hint_back() {
    // Turning 60 % too far each time: the tone never comes on the way; the hint says which way back.
    let heard = run("L2", 1.6);
    let texts = heard.texts.join(" | ");
    assert!(texts.contains("Keep turning to your"), "{texts}");
}
