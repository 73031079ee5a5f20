//! The simulated study (`touvigation study`): trials are deterministic, the participant acts on
//! the engine's structured cues, the baselines run, and the report has the paper's layout.
#![cfg(not(target_arch = "wasm32"))]

use std::path::PathBuf;

use touvigation::sim::study::report::{distance_svg, participant_table, summary_table};
use touvigation::sim::study::{run_trial, summarise, Condition, Ending, StudySettings, TrialOutcome};
use touvigation::sim::Room;

fn room(name: &str) -> Room {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../fixtures/rooms/{name}.json"));
    Room::from_json(&std::fs::read_to_string(path).expect("room file")).expect("room")
}

#[test]
fn baseline_trials_are_deterministic_and_scored_as_the_paper_scores_them() {
    let r = room("L1");
    let settings = StudySettings::default();
    for condition in [Condition::DescribeOnDemand, Condition::Unassisted] {
        let a = run_trial(&r, 2, 7, condition, &settings).expect("trial");
        let b = run_trial(&r, 2, 7, condition, &settings).expect("trial");
        assert_eq!(a, b, "{condition:?}: same seed, same trial");
        assert!(a.time_s > 0.0 && a.time_s <= settings.cap_s);
        if a.ending != Ending::Success {
            assert_eq!(a.time_s, settings.cap_s, "failures are scored at the cap");
        }
        assert_eq!(a.distance_m.len(), settings.cap_s as usize + 1, "one distance a second");
        assert!(a.distance_m[0] > 1.0, "the start is not at the target");
    }
}

#[test]
fn the_touvigation_participant_acts_on_the_engines_cues() {
    // 25 s with the whole engine and sensors in the loop: the command is spoken, the person
    // hears "turn slowly to scan" and turns.
    let r = room("L2");
    let settings = StudySettings { cap_s: 25.0, trace: true, ..StudySettings::default() };
    let o = run_trial(&r, 5, 1, Condition::Touvigation, &settings).expect("trial");
    assert!(o.trace.iter().any(|l| l.contains("walker: Scan")), "the scan cue was acted on: {:#?}", &o.trace[..o.trace.len().min(40)]);
    assert!(o.trace.iter().any(|l| l.contains("Scanning")), "the body turned on the spot");
    // Each identification request is traced with what the simulated model will answer and
    // what its views really show (the thermos, 4 m off, is asked about in the first seconds).
    let asks = o.trace.iter().filter(|l| l.contains("engine asks the LLM (Identify)")).count();
    let answers: Vec<&String> = o.trace.iter().filter(|l| l.contains("the LLM will say")).collect();
    assert!(asks > 0 && answers.len() == asks, "{asks} requests, answers traced: {answers:#?}");
    assert!(answers.iter().any(|l| l.contains("(it shows thermos cup)")), "{answers:#?}");
    assert!(o.time_s <= 25.0);
    let again = run_trial(&r, 5, 1, Condition::Touvigation, &settings).expect("trial");
    assert_eq!(o.ending, again.ending);
    assert_eq!(o.distance_m, again.distance_m, "deterministic with the engine in the loop");
}

/// The points `(x, z)` written as "(x, z)" in a trace line, in order.
fn points(line: &str) -> Vec<(f32, f32)> {
    line.split('(')
        .skip(1)
        .filter_map(|part| {
            let inner = part.split(')').next()?;
            let mut xz = inner.split(", ");
            let x = xz.next()?.parse().ok()?;
            let z = xz.next()?.parse().ok()?;
            Some((x, z))
        })
        .collect()
}

/// A far lead the LLM has named the thermos by most answers, in a "far sightings" trace line:
/// where it is.
fn named_far_lead(line: &str) -> Option<(f32, f32)> {
    line.split("(#").skip(1).find_map(|lead| {
        let lead = lead.split(')').next()?;
        let (at, said) = lead.split_once(" said ")?;
        let answers: Vec<&str> = said.split('/').collect();
        let thermos = answers.iter().filter(|a| a.contains("thermos")).count();
        if 2 * thermos <= answers.len() {
            return None;
        }
        let mut parts = at.split(' ').skip(1);
        let x = parts.next()?.trim_end_matches(',').parse().ok()?;
        let z = parts.next()?.parse().ok()?;
        Some((x, z))
    })
}

#[test]
fn a_far_lead_the_llm_names_the_thermos_takes_over_the_leg_under_way() {
    // L1, target 5 (the storage rack), participant 1: a tour leg is under way when an answer
    // about a far lead names it the thermos. The next leg heads there at once; before the
    // twentieth stop the tour went on to its spot.
    let r = room("L1");
    let settings = StudySettings { cap_s: 27.0, trace: true, ..StudySettings::default() };
    let o = run_trial(&r, 5, 1, Condition::Touvigation, &settings).expect("trial");
    let time = |l: &str| l.split_whitespace().next().and_then(|t| t.parse::<f64>().ok());
    let legs: Vec<(f64, Vec<(f32, f32)>)> =
        o.trace.iter().filter(|l| l.contains("engine search leg to")).filter_map(|l| Some((time(l)?, points(l)))).collect();
    let scans: Vec<f64> = o.trace.iter().filter(|l| l.contains("turn slowly to scan")).filter_map(|l| time(l)).collect();
    let distance = |p: (f32, f32), q: (f32, f32)| ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt();
    // Where the way under way ends: the route's end ("on to"), else the leg's.
    let way_end = |points: &[(f32, f32)]| points.last().copied();
    let (named_s, lead, before) = o
        .trace
        .iter()
        .filter(|l| l.contains("engine far sightings"))
        .find_map(|l| {
            let t = time(l)?;
            // Named while a leg is under way: said in the last 10 s, with no scan since.
            let (said_s, points) = legs.iter().rev().find(|(s, _)| *s < t)?;
            (t - said_s < 10.0 && !scans.iter().any(|s| (*said_s..t).contains(s))).then_some(())?;
            Some((t, named_far_lead(l)?, way_end(points)?))
        })
        .unwrap_or_else(|| panic!("no far lead named the thermos with a leg under way in this trial; pick another: {:#?}", o.trace));
    assert!(distance(before, lead) >= 2.0, "the way under way led elsewhere: to {before:?}, the lead at {lead:?}");
    let (leg_s, points) = legs.iter().find(|(s, _)| *s >= named_s).unwrap_or_else(|| panic!("no leg after the naming at {named_s} s: {legs:?}"));
    assert!(leg_s - named_s < 0.2, "a leg {:.2} s after the naming at {named_s} s", leg_s - named_s);
    let end = way_end(points).expect("a leg's end");
    assert!(distance(end, lead) < 1.5, "toward the lead at {lead:?}: {points:?}");
}

fn outcome(condition: Condition, seed: u64, ending: Ending, time_s: f64) -> TrialOutcome {
    TrialOutcome {
        condition,
        room: "L1".into(),
        target: 1,
        seed,
        ending,
        time_s,
        collisions: 1,
        wrong_touches: 0,
        lock_s: None,
        reach_s: None,
        distance_m: vec![5.0, 4.0, 3.0, 0.5],
        trace: Vec::new(),
    }
}

#[test]
fn the_summary_counts_failures_at_the_cap_and_the_report_has_the_papers_layout() {
    let outcomes = vec![
        outcome(Condition::Touvigation, 1, Ending::Success, 60.0),
        outcome(Condition::Touvigation, 2, Ending::Timeout, 240.0),
        outcome(Condition::Unassisted, 1, Ending::WrongTarget, 240.0),
        outcome(Condition::Unassisted, 2, Ending::Success, 100.0),
    ];
    let t: Vec<TrialOutcome> = outcomes.iter().filter(|o| o.condition == Condition::Touvigation).cloned().collect();
    let m = summarise(&t);
    assert_eq!((m.trials, m.successes, m.timeouts, m.wrong_targets), (2, 1, 1, 0));
    assert_eq!(m.mean_time_s, 150.0);
    assert_eq!(m.mean_success_time_s, Some(60.0));
    assert_eq!(m.collisions, 2);
    let table = summary_table(&outcomes);
    assert!(table.contains("| touvigation | 1/2 (50.0 %) | 150.0 s |"), "{table}");
    assert!(table.contains("48/48, 77.5 s") && table.contains("41/48, 105.9 s"), "the paper's figures beside ours");
    let per = participant_table(&outcomes);
    assert_eq!(per.lines().filter(|l| l.starts_with("| P")).count(), 2, "{per}");
    let svg = distance_svg(&outcomes);
    assert_eq!(svg.matches("<polyline").count(), 2);
    assert!(svg.contains("<title") && svg.contains("within reach"));
}
