//! `touvigation study` from the command line: the participants a run covers.

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_touvigation");
const ROOMS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/rooms");

fn study(args: &[&str]) -> Output {
    Command::new(BIN).arg("study").args(["--rooms", ROOMS, "--conditions", "unassisted", "--jobs", "2"]).args(args).output().unwrap_or_else(|e| panic!("cannot run {BIN}: {e}"))
}

/// The seeds of the trials a `--verbose` run printed, one JSON line each on stderr.
fn trial_seeds(out: &Output) -> Vec<u64> {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap_or_else(|e| panic!("{e}: {l}"))["seed"].as_u64().unwrap_or(0))
        .collect()
}

#[test]
fn first_seed_runs_the_participants_after_it_and_the_same_trials_as_a_full_run() {
    // Participants 2 and 3 of a run split at participant 2.
    let later = study(&["--seeds", "2", "--first-seed", "2", "--verbose", "--json"]);
    assert!(later.status.success(), "{}", String::from_utf8_lossy(&later.stderr));
    let mut seeds = trial_seeds(&later);
    seeds.sort_unstable();
    seeds.dedup();
    assert_eq!(seeds, vec![2, 3]);
    // Participant 2 does exactly what it does in a run from participant 1.
    let whole = study(&["--seeds", "2", "--verbose", "--json"]);
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    let lines_of = |out: &Output| -> Vec<String> {
        let mut v: Vec<String> = String::from_utf8_lossy(&out.stderr).lines().filter(|l| l.contains("\"seed\":2,")).map(str::to_string).collect();
        v.sort();
        v
    };
    let (a, b) = (lines_of(&later), lines_of(&whole));
    assert_eq!(a.len(), 12, "one trial per room and target position: {a:?}");
    assert_eq!(a, b);
}

#[test]
fn first_seed_zero_or_past_the_end_is_a_usage_error() {
    for first in ["0", "18446744073709551615"] {
        let out = study(&["--seeds", "2", "--first-seed", first]);
        assert!(!out.status.success(), "--first-seed {first} ran");
        assert!(String::from_utf8_lossy(&out.stderr).contains("--first-seed"), "{}", String::from_utf8_lossy(&out.stderr));
    }
}
