//! Timings in wasm, in headless Chromium: not tests, so only built with `--features bench-wasm`
//! (scripts/bench.sh; `npm test` never builds it). Run:
//!   WASM_BINDGEN_USE_BROWSER=1 wasm-pack test --release --headless --chrome \
//!     --chromedriver /usr/bin/chromedriver engine --features bench-wasm --test wasm_bench -- --nocapture
//! Times come from `performance.now()`, whose resolution the browser coarsens (printed first);
//! where one operation is shorter than that, a batch is timed and the mean per operation given.
//! Figures are the native benches' (benches/ingest.rs, benches/plan.rs, benches/frame.rs)
//! counterparts. `bench_4` .. `bench_6` (the motor loop per frame, the engine's start, the soak)
//! share benches/shared/ with benches/frame.rs, whose counting allocator is this module's global
//! allocator too. Compile-time environment (read with `option_env!`, so changing it rebuilds):
//! `TOUVIGATION_SOAK_MIN` (simulated minutes of the soak, default 30, 0 skips it) and
//! `TOUVIGATION_FRAME_WALKS` (walks in the per-frame session, default 2). A long soak needs the
//! runner's page timeout raised: `WASM_BINDGEN_TEST_TIMEOUT=3600` (scripts/bench.sh sets it).
#![cfg(all(target_arch = "wasm32", feature = "bench-wasm"))]

#[path = "../benches/shared/mod.rs"]
mod shared;

use touvigation::input::Input;
use touvigation::map::{FloorEstimate, TraversabilityGrid, VoxelMap, CELL_FREE, CELL_UNKNOWN};
use touvigation::plan::movingai::{parse_map, parse_scenarios};
use touvigation::plan::{string_pull, AStar, Cell, Grid, COST_DIAGONAL, COST_ORTHOGONAL};
use touvigation::replay::Replayer;
use touvigation::session::read_session;
use touvigation::TrackingState;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::*;

const L1_SHORT: &[u8] = include_bytes!("../../fixtures/sessions/l1-short.mcap");
const L2_SHORT: &[u8] = include_bytes!("../../fixtures/sessions/l2-short.mcap");

macro_rules! movingai {
    ($map:literal, $scen:literal) => {
        (
            $scen,
            include_str!(concat!("../../../shared/data/movingai/", $map)),
            include_str!(concat!("../../../shared/data/movingai/", $scen)),
        )
    };
}

/// The Moving AI files of ../shared/data/movingai (include_str! needs them by name).
const MOVING_AI: [(&str, &str, &str); 4] = [
    movingai!("maze-32-32-2.map", "maze-32-32-2-random-1.scen"),
    movingai!("room-32-32-4.map", "room-32-32-4-even-1.scen"),
    movingai!("room-32-32-4.map", "room-32-32-4-random-1.scen"),
    movingai!("room-64-64-8.map", "room-64-64-8-random-1.scen"),
];

const REPEATS: usize = 5;

struct Clock {
    performance: js_sys::Object,
    now: js_sys::Function,
}

impl Clock {
    fn new() -> Clock {
        let global = js_sys::global();
        let performance: js_sys::Object = js_sys::Reflect::get(&global, &"performance".into()).expect("performance").unchecked_into();
        let now: js_sys::Function = js_sys::Reflect::get(&performance, &"now".into()).expect("performance.now").unchecked_into();
        Clock { performance, now }
    }

    fn ms(&self) -> f64 {
        self.now.call0(&self.performance).expect("performance.now()").as_f64().expect("a number")
    }

    /// The smallest step `performance.now()` makes, in microseconds.
    fn resolution_us(&self) -> f64 {
        let mut best = f64::INFINITY;
        for _ in 0..20 {
            let t0 = self.ms();
            let mut t1 = self.ms();
            while t1 == t0 {
                t1 = self.ms();
            }
            best = best.min(t1 - t0);
        }
        best * 1e3
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn clock_line(clock: &Clock) -> f64 {
    let isolated = js_sys::Reflect::get(&js_sys::global(), &"crossOriginIsolated".into()).ok().and_then(|v| v.as_bool());
    let resolution = clock.resolution_us();
    console_log!("wasm bench: performance.now() resolution {resolution:.1} us (crossOriginIsolated {isolated:?})");
    resolution
}

#[wasm_bindgen_test]
fn bench_1_depth_fusion_and_grid_update() {
    let clock = Clock::new();
    let resolution_us = clock_line(&clock);
    let session = read_session(L1_SHORT).expect("l1-short opens");
    let height_m = session.meta.config.user_height_m;
    let (mut fuse, mut grid_update) = (Vec::new(), Vec::new());
    let (mut fuse_total_ms, mut grid_total_ms, mut frames) = (0.0, 0.0, 0usize);
    let mut size = None;
    for _ in 0..REPEATS {
        let (mut voxels, mut floor, mut grid) = (VoxelMap::new(), FloorEstimate::default(), TraversabilityGrid::default());
        for (_, input) in &session.inputs {
            let Input::Frame(f) = input else { continue };
            if f.depth_size.is_none() || f.tracking != TrackingState::Normal {
                continue;
            }
            size = f.depth_size;
            let t0 = clock.ms();
            voxels.integrate(f);
            let t1 = clock.ms();
            let moved = floor.add(voxels.last_endpoints(), f.world_from_camera.position_m[1], height_m);
            if let Some(floor_y_m) = floor.floor_y_m() {
                let columns = if moved { voxels.columns() } else { voxels.take_changed_columns() };
                grid.update_columns(&voxels, &columns, floor_y_m, height_m);
            }
            let t2 = clock.ms();
            fuse.push((t1 - t0) * 1e3);
            grid_update.push((t2 - t1) * 1e3);
            fuse_total_ms += t1 - t0;
            grid_total_ms += t2 - t1;
            frames += 1;
        }
    }
    let n = frames.max(1) as f64;
    console_log!(
        "wasm map (l1-short, {} depth frames x {REPEATS}, depth {:?}): depth fusion median {:.0} us, mean {:.0} us a frame; floor + grid median {:.0} us, mean {:.0} us (timer resolution {resolution_us:.0} us)",
        frames / REPEATS,
        size,
        median(fuse),
        fuse_total_ms * 1e3 / n,
        median(grid_update),
        grid_total_ms * 1e3 / n
    );
}

const MOVES: [(i32, i32); 8] = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)];

fn octile(a: (i32, i32), b: (i32, i32)) -> u64 {
    let dx = (a.0 - b.0).unsigned_abs() as u64;
    let dy = (a.1 - b.1).unsigned_abs() as u64;
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    COST_DIAGONAL * lo + COST_ORTHOGONAL * (hi - lo)
}

/// The same as benches/plan.rs: `pathfinding`'s A* with our moves, costs and heuristic.
/// Returns (geometric length, fixed-point cost).
fn pathfinding_astar(grid: &Grid, start: Cell, goal: Cell) -> Option<(f64, u64)> {
    let goal = (goal.x as i32, goal.y as i32);
    let passable = |x: i32, y: i32| grid.is_passable_at(x as i64, y as i64);
    let (path, cost) = pathfinding::prelude::astar(
        &(start.x as i32, start.y as i32),
        |&(x, y)| {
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
    let length = path.windows(2).map(|w| if w[0].0 != w[1].0 && w[0].1 != w[1].1 { std::f64::consts::SQRT_2 } else { 1.0 }).sum();
    Some((length, cost))
}

#[wasm_bindgen_test]
fn bench_2_moving_ai_astar_vs_pathfinding() {
    let clock = Clock::new();
    let resolution_us = clock_line(&clock);
    console_log!("wasm Moving AI: batches of a file's scenarios, ours then pathfinding alternating, {REPEATS} repeats; us = median over repeats of the mean per query");
    console_log!("(med ours/pf: median of single interleaved queries, at the timer's resolution)");
    console_log!("{:<28} {:>5} {:>10} {:>10} {:>7} {:>9} {:>9} {:>7} {:>9}", "scenario file", "scen", "ours us", "pf us", "ratio", "med ours", "med pf", "ratio", "pull us");
    let mut astar = AStar::new();
    let (mut total_ours, mut total_pf, mut total_n) = (0.0, 0.0, 0usize);
    for (name, map, scen) in MOVING_AI {
        let grid = parse_map(map).expect("map");
        let scenarios = parse_scenarios(scen).expect("scenarios");
        let mut paths = Vec::new();
        for s in &scenarios {
            let ours = astar.find_path(&grid, s.start, s.goal).expect("ours");
            let (pf_length, pf_cost) = pathfinding_astar(&grid, s.start, s.goal).expect("pathfinding");
            assert!((ours.length_cells - s.optimal_length).abs() < 1e-3, "{name}: ours {} vs {}", ours.length_cells, s.optimal_length);
            assert!((pf_length - s.optimal_length).abs() < 1e-3, "{name}: pathfinding {pf_length} vs {}", s.optimal_length);
            assert_eq!(ours.cost, pf_cost);
            paths.push(ours.cells);
        }
        let n = scenarios.len() as f64;
        let (mut ours, mut pf, mut pull) = (Vec::new(), Vec::new(), Vec::new());
        for rep in 0..REPEATS {
            let run_ours = |astar: &mut AStar| {
                let t = clock.ms();
                for s in &scenarios {
                    std::hint::black_box(astar.find_path(&grid, s.start, s.goal));
                }
                (clock.ms() - t) * 1e3 / n
            };
            let run_pf = || {
                let t = clock.ms();
                for s in &scenarios {
                    std::hint::black_box(pathfinding_astar(&grid, s.start, s.goal));
                }
                (clock.ms() - t) * 1e3 / n
            };
            if rep % 2 == 0 {
                ours.push(run_ours(&mut astar));
                pf.push(run_pf());
            } else {
                pf.push(run_pf());
                ours.push(run_ours(&mut astar));
            }
            let t = clock.ms();
            for p in &paths {
                std::hint::black_box(string_pull(&grid, p));
            }
            pull.push((clock.ms() - t) * 1e3 / n);
        }
        let (mut single_ours, mut single_pf) = (Vec::new(), Vec::new());
        for rep in 0..REPEATS {
            for (i, s) in scenarios.iter().enumerate() {
                let mut run_ours = || {
                    let t = clock.ms();
                    std::hint::black_box(astar.find_path(&grid, s.start, s.goal));
                    (clock.ms() - t) * 1e3
                };
                let run_pf = || {
                    let t = clock.ms();
                    std::hint::black_box(pathfinding_astar(&grid, s.start, s.goal));
                    (clock.ms() - t) * 1e3
                };
                if (rep + i) % 2 == 0 {
                    single_ours.push(run_ours());
                    single_pf.push(run_pf());
                } else {
                    single_pf.push(run_pf());
                    single_ours.push(run_ours());
                }
            }
        }
        let (so, sp) = (median(single_ours), median(single_pf));
        total_ours += ours.iter().sum::<f64>() * n;
        total_pf += pf.iter().sum::<f64>() * n;
        total_n += scenarios.len();
        let (o, p) = (median(ours), median(pf));
        console_log!("{:<28} {:>5} {:>10.2} {:>10.2} {:>6.2}x {:>9.1} {:>9.1} {:>6.2}x {:>9.2}", name, scenarios.len(), o, p, p / o, so, sp, sp / so, median(pull));
    }
    console_log!(
        "{:<28} {:>5} {:>10.2} {:>10.2} {:>6.2}x   (all lengths equal the published optimum within 1e-3; timer resolution {resolution_us:.0} us)",
        "all (mean a query)",
        total_n,
        total_ours / (total_n * REPEATS) as f64,
        total_pf / (total_n * REPEATS) as f64,
        total_pf / total_ours
    );
}

/// SplitMix64, the same start/goal choice as benches/plan.rs.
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

#[wasm_bindgen_test]
fn bench_3_l2_plan() {
    let clock = Clock::new();
    let session = read_session(L2_SHORT).expect("l2-short opens");
    let height_m = session.meta.config.user_height_m;
    let mut replayer = Replayer::new(session.meta.config.clone(), &session.inputs[..]);
    let t = clock.ms();
    replayer.run_to_end();
    let replay_ms = clock.ms() - t;
    let mapper = replayer.engine().mapper();
    let (w, h) = (mapper.grid().width(), mapper.grid().height());
    let codes = mapper.cell_codes(height_m);
    let (gw, gh) = (w.max(190), h.max(310));
    let (ox, oy) = ((gw - w) / 2, (gh - h) / 2);
    let mut passable = vec![true; (gw * gh) as usize];
    let mut free = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let code = codes[(y * w + x) as usize];
            passable[((y + oy) * gw + x + ox) as usize] = code == CELL_UNKNOWN || code == CELL_FREE;
            if code == CELL_FREE {
                free.push(Cell::new(x + ox, y + oy));
            }
        }
    }
    let grid = Grid::from_passable(gw, gh, passable).expect("grid");
    assert!(free.len() >= 2, "no free cells mapped");
    let (min_x, max_x) = (free.iter().map(|c| c.x).min().unwrap(), free.iter().map(|c| c.x).max().unwrap());
    let (min_y, max_y) = (free.iter().map(|c| c.y).min().unwrap(), free.iter().map(|c| c.y).max().unwrap());
    let span = octile((min_x as i32, min_y as i32), (max_x as i32, max_y as i32));
    let mut rng = SplitMix(0x12);
    let mut astar = AStar::new();
    let mut pairs = Vec::new();
    let mut tries = 0;
    while pairs.len() < 200 && tries < 20_000 {
        tries += 1;
        let (a, b) = (free[rng.below(free.len())], free[rng.below(free.len())]);
        if octile((a.x as i32, a.y as i32), (b.x as i32, b.y as i32)) * 10 < span * 6 {
            continue;
        }
        if let Some(p) = astar.find_path(&grid, a, b) {
            pairs.push((a, b, p.cells));
        }
    }
    let n = pairs.len() as f64;
    let (mut t_astar, mut t_pull, mut t_pf) = (Vec::new(), Vec::new(), Vec::new());
    for rep in 0..REPEATS {
        let run_ours = |astar: &mut AStar| {
            let t = clock.ms();
            for (a, b, _) in &pairs {
                std::hint::black_box(astar.find_path(&grid, *a, *b));
            }
            (clock.ms() - t) * 1e3 / n
        };
        let run_pf = || {
            let t = clock.ms();
            for (a, b, _) in &pairs {
                std::hint::black_box(pathfinding_astar(&grid, *a, *b));
            }
            (clock.ms() - t) * 1e3 / n
        };
        if rep % 2 == 0 {
            t_astar.push(run_ours(&mut astar));
            t_pf.push(run_pf());
        } else {
            t_pf.push(run_pf());
            t_astar.push(run_ours(&mut astar));
        }
        let t = clock.ms();
        for (_, _, cells) in &pairs {
            std::hint::black_box(string_pull(&grid, cells));
        }
        t_pull.push((clock.ms() - t) * 1e3 / n);
    }
    let (a, p, pf) = (median(t_astar), median(t_pull), median(t_pf));
    console_log!(
        "wasm L2 plan: l2-short replayed in {replay_ms:.0} ms, mapped {w}x{h} embedded in {gw}x{gh}, {} far-apart free pairs; mean a plan (median of {REPEATS} batches): A* {a:.1} us, string_pull {p:.1} us, A* + string_pull {:.1} us; pathfinding A* {pf:.1} us ({:.2}x)",
        pairs.len(),
        a + p,
        pf / a
    );
}

/// A compile-time number from the environment (`option_env!`), or `default`.
fn env_number(value: Option<&str>, default: f64) -> f64 {
    value.and_then(|v| v.trim().parse().ok()).unwrap_or(default)
}

/// The seed of the per-frame session's walks (as benches/frame.rs).
const FRAME_SEED: u64 = 7;

#[wasm_bindgen_test]
fn bench_4_motor_loop_per_frame() {
    let clock = Clock::new();
    let resolution_us = clock_line(&clock);
    let now_us = || clock.ms() * 1e3;
    let log = |line: &str| console_log!("{line}");
    let walks = env_number(option_env!("TOUVIGATION_FRAME_WALKS"), 2.0).max(1.0) as usize;
    let rooms = shared::walks::rooms();
    let session = shared::walks::Walks::new(&rooms, FRAME_SEED, f64::INFINITY, walks);
    let t0 = now_us();
    let times = shared::stages::run(&now_us, session);
    console_log!(
        "wasm motor loop: {walks} simulated walk(s) (seed {FRAME_SEED}), {} frames, {:.1} s of wall time (simulation included); timer resolution {resolution_us:.0} us: medians under it read as 0 or one step, means are the better figure there",
        times.tick.len(),
        (now_us() - t0) / 1e6
    );
    shared::stages::report(&log, "wasm", &times);
}

/// `WebAssembly.Memory` byte length: the module's whole linear memory, which never shrinks.
fn memory_bytes() -> Option<u64> {
    let memory: js_sys::WebAssembly::Memory = wasm_bindgen::memory().unchecked_into();
    let buffer: js_sys::ArrayBuffer = memory.buffer().unchecked_into();
    Some(buffer.byte_length() as u64)
}

#[wasm_bindgen_test]
fn bench_5_engine_start() {
    const BATCH: usize = 2000;
    let clock = Clock::new();
    let mut new_us = Vec::new();
    let mut wasm_new_us = Vec::new();
    for _ in 0..REPEATS {
        let t = clock.ms();
        for _ in 0..BATCH {
            std::hint::black_box(touvigation::Engine::new(touvigation::Config::default()));
        }
        new_us.push((clock.ms() - t) * 1e3 / BATCH as f64);
        let t = clock.ms();
        for _ in 0..BATCH {
            let _ = std::hint::black_box(touvigation::wasm::WasmEngine::new(wasm_bindgen::JsValue::UNDEFINED));
        }
        wasm_new_us.push((clock.ms() - t) * 1e3 / BATCH as f64);
    }
    console_log!(
        "wasm start: Engine::new {:.3} us, WasmEngine::new (config undefined) {:.3} us (mean of {BATCH}, median of {REPEATS} batches); size_of::<Engine>() {} B; WebAssembly.Memory now {} B",
        median(new_us),
        median(wasm_new_us),
        std::mem::size_of::<touvigation::Engine>(),
        memory_bytes().unwrap_or(0)
    );
}

#[wasm_bindgen::prelude::wasm_bindgen(inline_js = r#"
// The same bytes with a custom section appended: V8 reuses a module compiled from identical
// bytes, so each compile gets bytes of its own to be a cold one.
function with_custom_section(bytes, name) {
    const leb = n => { const out = []; do { let b = n & 0x7f; n >>>= 7; if (n) b |= 0x80; out.push(b); } while (n); return out; };
    const label = new TextEncoder().encode(name);
    const body = [...leb(label.length), ...label];
    const section = new Uint8Array([0, ...leb(body.length), ...body]);
    const out = new Uint8Array(bytes.byteLength + section.length);
    out.set(new Uint8Array(bytes), 0);
    out.set(section, bytes.byteLength);
    return out;
}

export async function module_start_times(repeats) {
    const url = './wasm-bindgen-test_bg.wasm';
    const t0 = performance.now();
    const bytes = await (await fetch(url)).arrayBuffer();
    const fetched_ms = performance.now() - t0;
    const compile = [];
    let module;
    for (let i = 0; i < repeats; i++) {
        const distinct = with_custom_section(bytes, `touvigation-bench-${i}`);
        const a = performance.now();
        module = await WebAssembly.compile(distinct);
        compile.push(performance.now() - a);
    }
    const imports = {};
    for (const imp of WebAssembly.Module.imports(module)) {
        if (imp.kind !== 'function') {
            return `wasm module start: ${bytes.byteLength} B, compile median ${compile.sort((x, y) => x - y)[repeats >> 1].toFixed(1)} ms; not instantiated (${imp.module}.${imp.name} is a ${imp.kind})`;
        }
        (imports[imp.module] ??= {})[imp.name] = () => undefined;
    }
    const instantiate = [];
    for (let i = 0; i < repeats; i++) {
        const a = performance.now();
        await WebAssembly.instantiate(module, imports);
        instantiate.push(performance.now() - a);
    }
    const median = v => v.slice().sort((x, y) => x - y)[v.length >> 1];
    return `wasm module start (this bench's own module, ${bytes.byteLength} B, fetched in ${fetched_ms.toFixed(1)} ms): WebAssembly.compile median ${median(compile).toFixed(1)} ms (cold: distinct bytes each time; min ${Math.min(...compile).toFixed(1)}, max ${Math.max(...compile).toFixed(1)}), WebAssembly.instantiate median ${median(instantiate).toFixed(2)} ms (${repeats} times, stand-in imports)`;
}
"#)]
extern "C" {
    fn module_start_times(repeats: u32) -> js_sys::Promise;
}

/// A settled promise's value and the task waiting for it.
type Settled = std::rc::Rc<std::cell::RefCell<(Option<wasm_bindgen::JsValue>, Option<std::task::Waker>)>>;
type OnSettle = wasm_bindgen::closure::Closure<dyn FnMut(wasm_bindgen::JsValue)>;

/// A promise's value, fulfilled or rejected (this crate does not depend on wasm-bindgen-futures).
struct Awaited {
    promise: js_sys::Promise,
    state: Settled,
    hooked: Option<[OnSettle; 2]>,
}

impl Awaited {
    fn new(promise: js_sys::Promise) -> Awaited {
        Awaited { promise, state: Default::default(), hooked: None }
    }
}

fn on_settle(state: Settled) -> OnSettle {
    wasm_bindgen::closure::Closure::new(move |value: wasm_bindgen::JsValue| {
        let waker = {
            let mut s = state.borrow_mut();
            s.0 = Some(value);
            s.1.take()
        };
        if let Some(w) = waker {
            w.wake();
        }
    })
}

impl std::future::Future for Awaited {
    type Output = wasm_bindgen::JsValue;

    fn poll(mut self: std::pin::Pin<&mut Self>, cx: &mut std::task::Context<'_>) -> std::task::Poll<wasm_bindgen::JsValue> {
        if let Some(value) = self.state.borrow_mut().0.take() {
            return std::task::Poll::Ready(value);
        }
        self.state.borrow_mut().1 = Some(cx.waker().clone());
        if self.hooked.is_none() {
            let hooked = [on_settle(self.state.clone()), on_settle(self.state.clone())];
            let _ = self.promise.then2(&hooked[0], &hooked[1]);
            self.hooked = Some(hooked);
        }
        std::task::Poll::Pending
    }
}

#[wasm_bindgen_test]
async fn bench_5b_module_start() {
    let line = Awaited::new(module_start_times(5)).await;
    console_log!("{}", line.as_string().unwrap_or_else(|| format!("{line:?}")));
}

#[wasm_bindgen_test]
fn bench_6_soak() {
    let minutes = env_number(option_env!("TOUVIGATION_SOAK_MIN"), 30.0);
    if minutes <= 0.0 {
        console_log!("wasm soak skipped (TOUVIGATION_SOAK_MIN=0)");
        return;
    }
    let clock = Clock::new();
    let now_us = || clock.ms() * 1e3;
    let log = |line: &str| console_log!("{line}");
    shared::soak::run(&now_us, &log, "wasm", minutes, &memory_bytes, "WebAssembly.Memory");
}
