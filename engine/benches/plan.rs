//! Planning cost: `cargo bench --bench plan`.
//!
//! 1. Every Moving AI `.scen` file in ../shared/data/movingai with its `.map`: each scenario is
//!    solved by our `AStar` and by the `pathfinding` crate's `astar` under the same rules
//!    (8-connected, no corner cutting, the same fixed-point integer costs 2^24 / 23726566 and the
//!    octile heuristic, so both are exact). Both lengths must equal the published optimum within
//!    1e-3. The two run interleaved, scenario by scenario (alternating which goes first), so they
//!    see the same machine state; times are medians over scenarios x repeats. `string_pull` is
//!    timed on our paths.
//! 2. An L2-sized plan: fixtures/sessions/l2-short.mcap replayed through the engine, its mapped
//!    grid (passable = unknown or free) embedded in a 190x310 grid (9.45 x 15.5 m at 5 cm), and
//!    A* + `string_pull` timed between deterministic far-apart free cells (pathfinding beside it).
//!
//! Times vary on shared machines: compare figures from the same run.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use touvigation::map::{CELL_FREE, CELL_UNKNOWN};
use touvigation::plan::movingai::{parse_map, parse_scenarios, Scenario};
use touvigation::plan::{line_of_sight, string_pull, AStar, Cell, Grid, COST_DIAGONAL, COST_ORTHOGONAL};
use touvigation::replay::Replayer;
use touvigation::session::read_session;

const REPEATS: usize = 5;
const L2_WIDTH: u32 = 190;
const L2_HEIGHT: u32 = 310;
const L2_PAIRS: usize = 200;

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The same moves as our A*: straight steps, and diagonals only when both orthogonal
/// neighbours are passable.
const MOVES: [(i32, i32); 8] = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)];

fn octile(a: (i32, i32), b: (i32, i32)) -> u64 {
    let dx = (a.0 - b.0).unsigned_abs() as u64;
    let dy = (a.1 - b.1).unsigned_abs() as u64;
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    COST_DIAGONAL * lo + COST_ORTHOGONAL * (hi - lo)
}

fn path_length(cells: impl Iterator<Item = (i32, i32)>) -> f64 {
    let mut length = 0.0;
    let mut previous: Option<(i32, i32)> = None;
    for c in cells {
        if let Some(p) = previous {
            length += if p.0 != c.0 && p.1 != c.1 { std::f64::consts::SQRT_2 } else { 1.0 };
        }
        previous = Some(c);
    }
    length
}

struct PfResult {
    length_cells: f64,
    cost: u64,
    expanded: u32,
}

/// `pathfinding::prelude::astar` on `grid` with our rules and costs. Successors are a
/// non-allocating iterator, nodes `(i32, i32)` (the crate's own grid examples use this).
fn pathfinding_astar(grid: &Grid, start: Cell, goal: Cell) -> Option<PfResult> {
    let goal = (goal.x as i32, goal.y as i32);
    let mut calls = 0u32;
    let passable = |x: i32, y: i32| grid.is_passable_at(x as i64, y as i64);
    let (path, cost) = pathfinding::prelude::astar(
        &(start.x as i32, start.y as i32),
        |&(x, y)| {
            calls += 1;
            MOVES.iter().filter_map(move |&(dx, dy)| {
                let (nx, ny) = (x + dx, y + dy);
                if !passable(nx, ny) {
                    return None;
                }
                if dx != 0 && dy != 0 {
                    if !(passable(nx, y) && passable(x, ny)) {
                        return None;
                    }
                    Some(((nx, ny), COST_DIAGONAL))
                } else {
                    Some(((nx, ny), COST_ORTHOGONAL))
                }
            })
        },
        |&p| octile(p, goal),
        |&p| p == goal,
    )?;
    Some(PfResult { length_cells: path_length(path.into_iter()), cost, expanded: calls + 1 })
}

/// The same search with successors collected into a `Vec` each expansion, as in the crate's
/// documentation examples (a common way to call it; costs one allocation an expansion).
fn pathfinding_astar_vec(grid: &Grid, start: Cell, goal: Cell) -> Option<u64> {
    let goal = (goal.x as i32, goal.y as i32);
    let passable = |x: i32, y: i32| grid.is_passable_at(x as i64, y as i64);
    pathfinding::prelude::astar(
        &(start.x as i32, start.y as i32),
        |&(x, y)| {
            let mut out = Vec::new();
            for (dx, dy) in MOVES {
                let (nx, ny) = (x + dx, y + dy);
                if !passable(nx, ny) || (dx != 0 && dy != 0 && !(passable(nx, y) && passable(x, ny))) {
                    continue;
                }
                out.push(((nx, ny), if dx != 0 && dy != 0 { COST_DIAGONAL } else { COST_ORTHOGONAL }));
            }
            out
        },
        |&p| octile(p, goal),
        |&p| p == goal,
    )
    .map(|(_, cost)| cost)
}

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/movingai")
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let repeats = if quick { 1 } else { REPEATS };
    moving_ai(repeats);
    l2_plan(repeats);
}

fn moving_ai(repeats: usize) {
    let dir = data_dir();
    let mut scen_files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(entries) => entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "scen")).collect(),
        Err(e) => {
            eprintln!("Moving AI data missing at {}: {e}", dir.display());
            std::process::exit(1);
        }
    };
    scen_files.sort();
    println!("Moving AI, {} scenario files in {} ({repeats} repeats, ours and pathfinding interleaved per scenario)", scen_files.len(), dir.display());
    println!(
        "{:<28} {:>5} {:>9} {:>9} {:>7} {:>7} {:>9} {:>7} {:>9} {:>9} {:>13} {:>8}",
        "scenario file", "scen", "ours us", "pf us", "ratio", "r(sum)", "pfVec us", "ratio", "mean ours", "mean pf", "exp ours/pf", "pull us"
    );
    let (mut all_ours, mut all_pf, mut all_pfv, mut all_pull) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut sum_ours_all, mut sum_pf_all) = (0.0, 0.0);
    let mut astar = AStar::new();
    for scen_path in scen_files {
        let scenarios: Vec<Scenario> = parse_scenarios(&std::fs::read_to_string(&scen_path).expect("scenario file")).expect("scenarios parse");
        let map_name = &scenarios[0].map;
        let grid = parse_map(&std::fs::read_to_string(dir.join(map_name)).expect("map file")).expect("map parses");

        // Check both against the published optimum first (also warms caches and the allocator).
        let (mut exp_ours, mut exp_pf) = (0u64, 0u64);
        let mut paths = Vec::with_capacity(scenarios.len());
        for s in &scenarios {
            let ours = astar.find_path(&grid, s.start, s.goal).expect("ours finds a path");
            let pf = pathfinding_astar(&grid, s.start, s.goal).expect("pathfinding finds a path");
            assert!(
                (ours.length_cells - s.optimal_length).abs() < 1e-3 && (pf.length_cells - s.optimal_length).abs() < 1e-3,
                "{}: {:?} -> {:?}: ours {}, pathfinding {}, published {}",
                scen_path.display(),
                s.start,
                s.goal,
                ours.length_cells,
                pf.length_cells,
                s.optimal_length
            );
            assert_eq!(ours.cost, pf.cost, "equal fixed-point costs");
            assert_eq!(Some(ours.cost), pathfinding_astar_vec(&grid, s.start, s.goal));
            exp_ours += ours.expanded as u64;
            exp_pf += pf.expanded as u64;
            paths.push(ours.cells);
        }

        let (mut t_ours, mut t_pf, mut t_pfv) = (Vec::new(), Vec::new(), Vec::new());
        let (mut sum_ours, mut sum_pf) = (0.0, 0.0);
        for rep in 0..repeats {
            for (i, s) in scenarios.iter().enumerate() {
                let mut run_ours = || {
                    let t = Instant::now();
                    black_box(astar.find_path(black_box(&grid), s.start, s.goal));
                    t.elapsed().as_secs_f64() * 1e6
                };
                let run_pf = || {
                    let t = Instant::now();
                    black_box(pathfinding_astar(black_box(&grid), s.start, s.goal));
                    t.elapsed().as_secs_f64() * 1e6
                };
                let (a, b) = if (rep + i) % 2 == 0 {
                    let a = run_ours();
                    (a, run_pf())
                } else {
                    let b = run_pf();
                    (run_ours(), b)
                };
                let t = Instant::now();
                black_box(pathfinding_astar_vec(black_box(&grid), s.start, s.goal));
                t_pfv.push(t.elapsed().as_secs_f64() * 1e6);
                sum_ours += a;
                sum_pf += b;
                t_ours.push(a);
                t_pf.push(b);
            }
        }
        let mut t_pull = Vec::new();
        for _ in 0..repeats {
            for p in &paths {
                let t = Instant::now();
                let w = black_box(string_pull(&grid, black_box(p)));
                t_pull.push(t.elapsed().as_secs_f64() * 1e6);
                debug_assert!(w.windows(2).all(|pair| line_of_sight(&grid, pair[0], pair[1])));
            }
        }
        let (m_ours, m_pf, m_pfv, m_pull) = (median(t_ours.clone()), median(t_pf.clone()), median(t_pfv.clone()), median(t_pull.clone()));
        let n = scenarios.len() as u64;
        let runs = (n as usize * repeats) as f64;
        println!(
            "{:<28} {:>5} {:>9.2} {:>9.2} {:>6.2}x {:>6.2}x {:>9.2} {:>6.2}x {:>9.2} {:>9.2} {:>13} {:>8.2}",
            scen_path.file_name().unwrap().to_string_lossy(),
            n,
            m_ours,
            m_pf,
            m_pf / m_ours,
            sum_pf / sum_ours,
            m_pfv,
            m_pfv / m_ours,
            sum_ours / runs,
            sum_pf / runs,
            format!("{:.1}/{:.1}", exp_ours as f64 / n as f64, exp_pf as f64 / n as f64),
            m_pull
        );
        all_pfv.extend(t_pfv);
        sum_ours_all += sum_ours;
        sum_pf_all += sum_pf;
        all_ours.extend(t_ours);
        all_pf.extend(t_pf);
        all_pull.extend(t_pull);
    }
    let (m_ours, m_pf, m_pfv) = (median(all_ours.clone()), median(all_pf.clone()), median(all_pfv.clone()));
    let runs = all_ours.len() as f64;
    println!(
        "{:<28} {:>5} {:>9.2} {:>9.2} {:>6.2}x {:>6.2}x {:>9.2} {:>6.2}x {:>9.2} {:>9.2} {:>13} {:>8.2}",
        "all",
        all_ours.len() / repeats.max(1),
        m_ours,
        m_pf,
        m_pf / m_ours,
        sum_pf_all / sum_ours_all,
        m_pfv,
        m_pfv / m_ours,
        sum_ours_all / runs,
        sum_pf_all / runs,
        "",
        median(all_pull)
    );
    println!("  ours/pf us: medians a query; ratio = median pathfinding / median ours; r(sum) = total pathfinding time / total ours;");
    println!("  pfVec: pathfinding with successors collected into a Vec (crate docs style), run right after the pair; mean = mean us a query;");
    println!("  exp: mean expansions a query (ties between equal (f, g) entries break differently, so single queries differ by a few); lengths equal the published optimum within 1e-3, costs equal");
    println!("  p99 ours {:.2} us, p99 pathfinding {:.2} us", percentile(all_ours, 0.99), percentile(all_pf, 0.99));
}

/// SplitMix64, for deterministic start/goal choices.
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn l2_plan(repeats: usize) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/sessions/l2-short.mcap");
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
    let session = read_session(&bytes).unwrap_or_else(|e| panic!("{path}: {e}"));
    let height_m = session.meta.config.user_height_m;
    let t = Instant::now();
    let mut replayer = Replayer::new(session.meta.config.clone(), &session.inputs[..]);
    replayer.run_to_end();
    let replay_ms = t.elapsed().as_secs_f64() * 1e3;
    let mapper = replayer.engine().mapper();
    let (w, h) = (mapper.grid().width(), mapper.grid().height());
    let codes = mapper.cell_codes(height_m);
    assert_eq!(codes.len(), (w * h) as usize);
    let count = |c: u8| codes.iter().filter(|&&x| x == c).count();
    println!(
        "\nL2 plan: l2-short.mcap replayed in {replay_ms:.0} ms ({} inputs); mapped grid {w}x{h} ({:.2} x {:.2} m): {} free, {} unknown, {} other",
        session.inputs.len(),
        w as f32 * 0.05,
        h as f32 * 0.05,
        count(CELL_FREE),
        count(CELL_UNKNOWN),
        codes.len() - count(CELL_FREE) - count(CELL_UNKNOWN)
    );
    // Embed (centred) in a 190x310 grid; outside the mapped area is unknown, hence passable.
    let (gw, gh) = (w.max(L2_WIDTH), h.max(L2_HEIGHT));
    if w < L2_WIDTH || h < L2_HEIGHT {
        println!("  the mapped grid is smaller than {L2_WIDTH}x{L2_HEIGHT}: embedded centred in a {gw}x{gh} grid, padding unknown (passable)");
    }
    if w > L2_WIDTH || h > L2_HEIGHT {
        println!("  the mapped grid is larger than {L2_WIDTH}x{L2_HEIGHT} in some side: planning on {gw}x{gh}");
    }
    let (ox, oy) = ((gw - w) / 2, (gh - h) / 2);
    let mut passable = vec![true; (gw * gh) as usize];
    let mut free = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let code = codes[(y * w + x) as usize];
            let (gx, gy) = (x + ox, y + oy);
            passable[(gy * gw + gx) as usize] = code == CELL_UNKNOWN || code == CELL_FREE;
            if code == CELL_FREE {
                free.push(Cell::new(gx, gy));
            }
        }
    }
    let grid = Grid::from_passable(gw, gh, passable).expect("grid");
    if free.len() < 2 {
        println!("  fewer than 2 free cells: no L2 plan to time");
        return;
    }
    // Far apart: at least 60% of the free cells' bounding-box diagonal (octile).
    let (min_x, max_x) = (free.iter().map(|c| c.x).min().unwrap(), free.iter().map(|c| c.x).max().unwrap());
    let (min_y, max_y) = (free.iter().map(|c| c.y).min().unwrap(), free.iter().map(|c| c.y).max().unwrap());
    let span = octile((min_x as i32, min_y as i32), (max_x as i32, max_y as i32));
    let mut rng = SplitMix(0x12);
    let mut astar = AStar::new();
    let mut pairs = Vec::new();
    let (mut tries, mut unreachable) = (0, 0);
    while pairs.len() < L2_PAIRS && tries < 100 * L2_PAIRS {
        tries += 1;
        let (a, b) = (free[rng.below(free.len())], free[rng.below(free.len())]);
        if octile((a.x as i32, a.y as i32), (b.x as i32, b.y as i32)) * 10 < span * 6 {
            continue;
        }
        match astar.find_path(&grid, a, b) {
            Some(p) => {
                let pf = pathfinding_astar(&grid, a, b).expect("pathfinding agrees a path exists");
                assert_eq!(p.cost, pf.cost, "equal costs on the L2 grid");
                assert!((p.length_cells - pf.length_cells).abs() < 1e-6);
                pairs.push((a, b, p.expanded, p.length_cells));
            }
            None => unreachable += 1,
        }
    }
    let (mut t_astar, mut t_pull, mut t_plan, mut t_pf) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for rep in 0..repeats {
        for (i, &(a, b, _, _)) in pairs.iter().enumerate() {
            let mut run_ours = || {
                let t0 = Instant::now();
                let p = astar.find_path(black_box(&grid), a, b).expect("path");
                let t1 = Instant::now();
                black_box(string_pull(&grid, &p.cells));
                let t2 = Instant::now();
                ((t1 - t0).as_secs_f64() * 1e6, (t2 - t1).as_secs_f64() * 1e6)
            };
            let run_pf = || {
                let t = Instant::now();
                black_box(pathfinding_astar(black_box(&grid), a, b));
                t.elapsed().as_secs_f64() * 1e6
            };
            let ((search, pull), pf) = if (rep + i) % 2 == 0 {
                let o = run_ours();
                (o, run_pf())
            } else {
                let pf = run_pf();
                (run_ours(), pf)
            };
            t_astar.push(search);
            t_pull.push(pull);
            t_plan.push(search + pull);
            t_pf.push(pf);
        }
    }
    let n = pairs.len().max(1) as f64;
    println!(
        "  {} start/goal pairs of free cells (>= 60% of the free area's diagonal apart; {unreachable} unreachable pairs skipped), mean length {:.1} cells ({:.2} m), mean expansions {:.0}",
        pairs.len(),
        pairs.iter().map(|p| p.3).sum::<f64>() / n,
        pairs.iter().map(|p| p.3).sum::<f64>() / n * 0.05,
        pairs.iter().map(|p| p.2 as f64).sum::<f64>() / n
    );
    let (m_astar, m_pf) = (median(t_astar.clone()), median(t_pf.clone()));
    println!("  A*               median {:>8.2} us   p99 {:>8.2} us", m_astar, percentile(t_astar, 0.99));
    println!("  string_pull      median {:>8.2} us   p99 {:>8.2} us", median(t_pull.clone()), percentile(t_pull, 0.99));
    println!("  A* + string_pull median {:>8.2} us   p99 {:>8.2} us", median(t_plan.clone()), percentile(t_plan, 0.99));
    println!("  pathfinding A*   median {:>8.2} us   p99 {:>8.2} us   ratio {:.2}x (side by side)", m_pf, percentile(t_pf, 0.99), m_pf / m_astar);
}
