//! Every scenario of the Moving AI benchmark files in ../shared/data/movingai/ is solved with the
//! published optimal length (tolerance 1e-3). Fails, never skips, without the data.
#![cfg(not(target_arch = "wasm32"))]

use std::path::Path;

use touvigation::plan::movingai::{parse_map, parse_scenarios};
use touvigation::plan::{string_pull, line_of_sight, AStar};

#[test]
fn every_scenario_matches_the_published_optimal_length() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/movingai");
    let mut scen_files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("Moving AI data missing at {}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "scen"))
        .collect();
    scen_files.sort();
    assert!(scen_files.len() >= 4, "expected the scenario files in {}", dir.display());
    let mut astar = AStar::new();
    let mut checked = 0;
    for scen_path in scen_files {
        let scenarios = parse_scenarios(&std::fs::read_to_string(&scen_path).unwrap()).unwrap();
        let map_name = &scenarios[0].map;
        let grid = parse_map(&std::fs::read_to_string(dir.join(map_name)).unwrap()).unwrap();
        for s in &scenarios {
            let path = astar.find_path(&grid, s.start, s.goal);
            let length = path.as_ref().map(|p| p.length_cells).unwrap_or(f64::INFINITY);
            assert!(
                (length - s.optimal_length).abs() < 1e-3,
                "{}: bucket {} {:?} -> {:?}: ours {length}, published {}",
                scen_path.display(),
                s.bucket,
                s.start,
                s.goal,
                s.optimal_length
            );
            if let Some(p) = path {
                let w = string_pull(&grid, &p.cells);
                assert!(w.windows(2).all(|pair| line_of_sight(&grid, pair[0], pair[1])));
            }
            checked += 1;
        }
    }
    assert!(checked > 1000, "only {checked} scenarios");
}
