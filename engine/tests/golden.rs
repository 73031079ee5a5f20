//! Golden transcripts: every transcript in fixtures/golden/ is exactly what its session of the
//! same name in fixtures/sessions/ replays to (fixtures/golden/walks/ holds the simulated walks of
//! engine/tests/walking.rs, which are simulated in the test instead of stored). `UPDATE_GOLDEN=1 cargo test --test golden`
//! rewrites them (review the diff before committing). The golden files drive the loop because
//! fixtures/sessions/ also holds the default session the build generates (not committed).
#![cfg(not(target_arch = "wasm32"))]

use std::path::{Path, PathBuf};

use touvigation::replay;
use touvigation::session::read_session;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures")
}

#[test]
fn every_session_replays_to_its_golden_transcript() {
    let golden_dir = fixtures().join("golden");
    let mut checked = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&golden_dir).expect("fixtures/golden exists").flatten().map(|e| e.path()).collect();
    entries.sort();
    for golden in entries.into_iter().filter(|p| p.extension().is_some_and(|e| e == "transcript")) {
        let name = golden.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        let path = fixtures().join("sessions").join(format!("{name}.mcap"));
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{name}: session {} missing: {e}", path.display()));
        let session = read_session(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        let actual = replay::transcript(session.meta.config.clone(), &session.inputs).join("\n") + "\n";
        let golden_path = fixtures().join("golden").join(format!("{name}.transcript"));
        if std::env::var_os("UPDATE_GOLDEN").is_some() {
            std::fs::write(&golden_path, &actual).unwrap();
        }
        let expected = std::fs::read_to_string(&golden_path)
            .unwrap_or_else(|_| panic!("{name}: no golden transcript at {}", golden_path.display()));
        assert_eq!(actual, expected, "{name}: transcript differs from {}", golden_path.display());
        // The final map is golden too, so mapping cannot drift unnoticed (and wasm checks the same file).
        let mut replayer = replay::Replayer::new(session.meta.config.clone(), &session.inputs[..]);
        replayer.run_to_end();
        let map = serde_json::to_string_pretty(&replayer.engine().mapper().summary()).unwrap() + "\n";
        let map_path = fixtures().join("golden").join(format!("{name}.map.json"));
        if std::env::var_os("UPDATE_GOLDEN").is_some() {
            std::fs::write(&map_path, &map).unwrap();
        }
        let expected_map = std::fs::read_to_string(&map_path).unwrap_or_else(|_| panic!("{name}: no {}", map_path.display()));
        assert_eq!(map, expected_map, "{name}: final map differs from {}", map_path.display());
        // Replaying twice gives the same lines: nothing outside the inputs leaks in.
        let again = replay::transcript(session.meta.config.clone(), &session.inputs).join("\n") + "\n";
        assert_eq!(again, actual);
        checked += 1;
    }
    assert!(checked >= 2, "only {checked} golden transcripts in {}", golden_dir.display());
}
