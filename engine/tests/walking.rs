//! Walking guidance on scripted (open-loop) walks through both study rooms: golden transcripts
//! of what is said and when, a deliberate wrong turn or overshoot answered with a correction
//! before the walker is back on its route, arrival at a standing spot within reach, the step
//! length learned, and speech that never floods.
//!
//! The scripted walker walks its own route and ignores what it is told, so where its route and
//! the engine's differ the engine corrects it, as it would a person. The 100 ms bound on
//! corrections is checked in closed loop, where the walker follows the engine's own route
//! (`walking_closed_loop.rs`).
#![cfg(not(target_arch = "wasm32"))]

use std::path::PathBuf;

use touvigation::output::{Priority, Stage};
use touvigation::replay::{self, Replayer};
use touvigation::sim::{simulate, Deviation, Room, SimOptions, Simulation};
use touvigation::sim::options::{Overshoot, WrongTurn};
use touvigation::{Emitted, Output};

fn room(name: &str) -> Room {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/rooms/{name}.json"));
    Room::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Depth at 2 Hz keeps the dev-profile ray casting quick; the map is still complete.
fn options(seed: u64) -> SimOptions {
    SimOptions { depth_hz: 2.0, detector_hz: 5.0, ..SimOptions::with_seed(seed) }
}

fn run(sim: &Simulation) -> (Vec<Emitted>, touvigation::Snapshot) {
    let mut r = Replayer::new(sim.meta.config.clone(), &sim.inputs[..]);
    let mut out = Vec::new();
    while let Some((t, _)) = sim.inputs.get(r.position()) {
        r.advance_to(*t);
        out.extend(r.drain());
    }
    (out, r.engine().snapshot())
}

fn is_correction(e: &Emitted) -> bool {
    matches!(&e.output, Output::Utterance(u) if u.priority == Priority::Warning
        && ["Wrong way", "You passed the turn", "Off the path"].iter().any(|p| u.text.starts_with(p)))
}

/// A correction comes while the walker is off its route: from shortly before the deviation
/// begins (ground truth judges 15 degrees of turning; the engine judges against the best
/// alignment reached, and its route's corner may lie before the walker's) until it is back at
/// the corner.
fn assert_corrected(out: &[Emitted], d: &Deviation) {
    let window = (d.begins_s - 1.0, d.back_at_corner_s);
    let hit = out.iter().find(|e| is_correction(e) && e.t_s >= window.0 && e.t_s <= window.1);
    assert!(
        hit.is_some(),
        "{:?} at corner {} beginning {:.3} s: no correction in {window:?}; said: {:#?}",
        d.kind,
        d.corner,
        d.begins_s,
        out.iter().filter(|e| matches!(e.output, Output::Utterance(_)) && (e.t_s - d.begins_s).abs() < 5.0).collect::<Vec<_>>()
    );
}

fn assert_arrives_and_never_floods(out: &[Emitted]) {
    let arrival = out.iter().position(|e| matches!(e.output, Output::StageChanged { to: Stage::Reaching, .. }));
    let arrival = arrival.expect("the walk reaches the standing spot");
    let within_reach = out.iter().find(|e| matches!(&e.output, Output::Utterance(u) if u.text.contains("within reach")));
    let within_reach = within_reach.expect("arrival is said");
    assert!((within_reach.t_s - out[arrival].t_s).abs() < 1e-9, "said at the stage change");
    // Speech never floods: apart from interruptions, utterances are at least 0.1 s apart, and
    // there is never more than one a second over any 10 s.
    let said: Vec<&Emitted> = out.iter().filter(|e| matches!(e.output, Output::Utterance(_))).collect();
    for w in said.windows(2) {
        let interrupt = matches!(&w[1].output, Output::Utterance(u) if u.interrupt);
        assert!(interrupt || w[1].t_s - w[0].t_s >= 0.1 - 1e-9, "{:?} then {:?}", w[0], w[1]);
    }
    for (i, e) in said.iter().enumerate() {
        let in_10_s = said[i..].iter().take_while(|f| f.t_s < e.t_s + 10.0).count();
        assert!(in_10_s <= 10, "{in_10_s} utterances in 10 s from {}", e.t_s);
    }
}

/// The walks checked: (golden name, room, target, a wrong turn, an overshoot). The scripted
/// walker is open loop, so these are walks whose route agrees with the engine's near the
/// deviation; see docs/walking.md for the walks where it does not.
fn cases() -> Vec<(&'static str, &'static str, usize, Option<WrongTurn>, Option<Overshoot>)> {
    vec![
        ("walk-l1-2-wrong-turn", "L1", 2, Some(WrongTurn { at_corner: 1, turn_deg: 90.0, walk_m: 1.2 }), None),
        ("walk-l1-2-late-wrong-turn", "L1", 2, Some(WrongTurn { at_corner: 3, turn_deg: 90.0, walk_m: 1.2 }), None),
        ("walk-l2-2-overshoot", "L2", 2, None, Some(Overshoot { at_corner: 2, extra_m: 0.6 })),
        ("walk-l2-6-wrong-turn", "L2", 6, Some(WrongTurn { at_corner: 1, turn_deg: 90.0, walk_m: 1.2 }), None),
    ]
}

/// The simulated walker's true step length (its default ratio times the default height).
fn o_step_m() -> f32 {
    let o = SimOptions::default();
    o.walk.step_length_ratio * o.user_height_m
}

fn simulate_case(room_name: &str, target: usize, wrong_turn: Option<WrongTurn>, overshoot: Option<Overshoot>) -> Simulation {
    let mut o = options(7);
    o.max_duration_s = 120.0;
    o.walk.wrong_turn = wrong_turn;
    o.walk.overshoot = overshoot;
    simulate(&room(room_name), target, &o).unwrap()
}

#[test]
fn deliberate_wrong_turns_and_overshoots_are_corrected_and_walks_arrive() {
    for (name, room_name, target, wrong_turn, overshoot) in cases() {
        let sim = simulate_case(room_name, target, wrong_turn, overshoot);
        assert_eq!(sim.deviations().len(), 1, "{name}");
        let (out, snap) = run(&sim);
        for d in sim.deviations() {
            assert_corrected(&out, d);
        }
        assert_arrives_and_never_floods(&out);
        // The step length was learned from the walk: the walker's steps are 0.265 of its height.
        let true_step_m = o_step_m();
        let learned = snap.walk.step_length_m;
        assert!(snap.walk.step_samples >= 2, "{name}: {} samples", snap.walk.step_samples);
        assert!((learned - true_step_m).abs() < 0.1 * true_step_m, "{name}: learned {learned} m, walker {true_step_m} m");
    }
}

#[test]
fn walks_in_both_rooms_match_their_golden_transcripts() {
    for (name, room_name, target, wrong_turn, overshoot) in cases() {
        let sim = simulate_case(room_name, target, wrong_turn, overshoot);
        let actual = replay::transcript(sim.meta.config.clone(), &sim.inputs).join("\n") + "\n";
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/golden/walks/{name}.transcript"));
        if std::env::var_os("UPDATE_GOLDEN").is_some() {
            std::fs::write(&path, &actual).unwrap();
        }
        let expected = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("no golden transcript {}", path.display()));
        assert_eq!(actual, expected, "{name}: transcript differs from {}", path.display());
    }
}
