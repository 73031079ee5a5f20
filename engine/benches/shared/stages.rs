//! The motor loop per 60 Hz frame: the whole engine, and each stage of it timed on its own.
//!
//! One [`Engine`] gets every input as a host would (due timers fired first, outputs drained):
//! that is the motor loop. A frame's *tick* is everything the engine does from that frame until
//! the next one: the frame, the detections, pedometer, hand poses and commands that arrive
//! before the next frame, the timers and the drain.
//!
//! Beside it the stages run again, each on its own state, so that each can be timed alone:
//!
//! - ingest: a second engine that is never asked for anything gets every frame with its depth
//!   stripped: validation and `handle_input`'s own work (tracking, frame store, stall timer,
//!   speech flush) for a frame without depth;
//! - depth fusion: `VoxelMap::integrate` on each depth frame with normal tracking;
//! - grid update: `FloorEstimate::add` + `TraversabilityGrid::update_columns` after it (the
//!   same steps as `map::Mapper::on_frame`);
//! - replan: `plan::route::RoutePlanner::plan` on that grid from the camera position to the
//!   locked target, after every depth frame (the walking stage replans at most every 0.2 s and
//!   at least every 1 s, so 10 Hz is more often than the engine does); then once more on the
//!   same grid, which reuses the planning grid: the search alone;
//! - guidance: `guide::walk::WalkGuide::update` on every tracked frame once a route exists,
//!   with the detections' labelled bearings;
//! - phrasing: the speech scheduler's `offer` of what the guide said and its `poll_spoken`
//!   (which renders the text), every frame; `Phrase::text` alone for each phrase said.

use glam::Vec2;
use touvigation::guide::facing;
use touvigation::guide::stage::labelled_bearings;
use touvigation::guide::walk::{View, WalkGuide};
use touvigation::input::{CameraFrame, Detections, Input, TargetBox};
use touvigation::map::{FloorEstimate, TraversabilityGrid, VoxelMap};
use touvigation::plan::route::RoutePlanner;
use touvigation::speech::{SpeechItem, SpeechScheduler};
use touvigation::{Config, Engine, Language, TrackingState};

use super::stats::{line, Samples};
use super::{Clock, Log};

/// The budget of the whole motor loop per 60 Hz frame, median, in wasm.
pub const BUDGET_MS: f64 = 4.0;

/// Every sample, by stage.
#[derive(Debug, Default)]
pub struct Times {
    pub ingest: Samples,
    pub fusion: Samples,
    pub grid: Samples,
    pub replan: Samples,
    pub replan_search: Samples,
    pub guidance: Samples,
    pub phrasing: Samples,
    pub phrase_text: Samples,
    pub frame_depth: Samples,
    pub frame_no_depth: Samples,
    pub tick: Samples,
    pub tick_depth: Samples,
    pub tick_no_depth: Samples,
    pub detections: Samples,
    pub other_inputs: Samples,
}

/// The engine as a host drives it, with the current tick's time summed up.
pub struct MotorLoop {
    pub engine: Engine,
    tick_us: Option<(f64, bool)>,
}

impl MotorLoop {
    pub fn new() -> MotorLoop {
        MotorLoop { engine: Engine::new(Config::default()), tick_us: None }
    }

    /// Feed one input (already cloned by the caller: cloning is not the engine's work). Returns
    /// the microseconds the engine took, timers and drain included.
    pub fn feed(&mut self, clock: Clock, times: &mut Times, t_s: f64, input: Input) -> f64 {
        let kind = kind_of(&input);
        if kind != Kind::Other && kind != Kind::Detections {
            self.close_tick(times);
            self.tick_us = Some((0.0, kind == Kind::FrameDepth));
        }
        let t0 = clock();
        fire_timers(&mut self.engine, t_s);
        let t1 = clock();
        let _ = self.engine.handle_input(t_s, input);
        let t2 = clock();
        while self.engine.poll_output().is_some() {}
        let t3 = clock();
        match kind {
            Kind::FrameDepth => times.frame_depth.push(t2 - t1),
            Kind::FrameNoDepth => times.frame_no_depth.push(t2 - t1),
            Kind::Detections => times.detections.push(t2 - t1),
            Kind::Other => times.other_inputs.push(t2 - t1),
        }
        if let Some((us, _)) = self.tick_us.as_mut() {
            *us += t3 - t0;
        }
        t3 - t0
    }

    /// The last tick is complete (call once after the last input).
    pub fn close_tick(&mut self, times: &mut Times) {
        if let Some((us, depth)) = self.tick_us.take() {
            times.tick.push(us);
            if depth {
                times.tick_depth.push(us)
            } else {
                times.tick_no_depth.push(us)
            }
        }
    }
}

impl Default for MotorLoop {
    fn default() -> Self {
        MotorLoop::new()
    }
}

/// Fire the engine's due timers before an input at `t_s` (as `replay::Replayer` does).
pub fn fire_timers(engine: &mut Engine, t_s: f64) {
    for _ in 0..64 {
        match engine.next_timeout() {
            Some(deadline) if deadline <= t_s => engine.handle_timeout(deadline),
            _ => break,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    FrameDepth,
    FrameNoDepth,
    Detections,
    Other,
}

fn kind_of(input: &Input) -> Kind {
    match input {
        Input::Frame(f) if f.depth_size.is_some() => Kind::FrameDepth,
        Input::Frame(_) => Kind::FrameNoDepth,
        Input::Detections(_) => Kind::Detections,
        _ => Kind::Other,
    }
}

/// The stages again, each on its own state, timed one by one.
pub struct Stages {
    height_m: f32,
    idle: Engine,
    voxels: VoxelMap,
    floor: FloorEstimate,
    grid: TraversabilityGrid,
    planner: RoutePlanner,
    route_serial: u64,
    guide: WalkGuide,
    speech: SpeechScheduler,
    target: Option<TargetBox>,
    detections: Option<Detections>,
}

impl Stages {
    pub fn new() -> Stages {
        let height_m = Config::default().user_height_m;
        Stages {
            height_m,
            idle: Engine::new(Config::default()),
            voxels: VoxelMap::new(),
            floor: FloorEstimate::default(),
            grid: TraversabilityGrid::default(),
            planner: RoutePlanner::default(),
            route_serial: 0,
            guide: WalkGuide::new(height_m),
            speech: SpeechScheduler::new(),
            target: None,
            detections: None,
        }
    }

    pub fn on_input(&mut self, clock: Clock, times: &mut Times, t_s: f64, input: &Input) {
        match input {
            Input::Frame(f) => self.on_frame(clock, times, t_s, f),
            Input::Target(b) => {
                self.target = Some(b.clone());
                self.planner.clear();
                self.guide.restart();
            }
            Input::Detections(d) => self.detections = Some(d.clone()),
            Input::Steps(s) => self.guide.steps.on_steps(s.cumulative),
            _ => {}
        }
    }

    fn on_frame(&mut self, clock: Clock, times: &mut Times, t_s: f64, frame: &CameraFrame) {
        let stripped = frame.clone_meta();
        let t0 = clock();
        let _ = self.idle.handle_input(t_s, Input::Frame(stripped));
        times.ingest.push(clock() - t0);
        while self.idle.poll_output().is_some() {}
        if frame.tracking != TrackingState::Normal {
            self.guide.steps.on_tracking_gap();
            return;
        }
        let p = frame.world_from_camera.position_m;
        let position_m = Vec2::new(p[0], p[2]);
        self.guide.steps.on_position(position_m);
        if frame.depth_size.is_some() {
            self.map(clock, times, frame);
            self.replan(clock, times, position_m);
        }
        self.guide_and_say(clock, times, t_s, frame, position_m);
    }

    /// Fusion, then floor and grid, as `map::Mapper::on_frame` does them.
    fn map(&mut self, clock: Clock, times: &mut Times, frame: &CameraFrame) {
        let t0 = clock();
        self.voxels.integrate(frame);
        let t1 = clock();
        let moved = self.floor.add(self.voxels.last_endpoints(), frame.world_from_camera.position_m[1], self.height_m);
        if let Some(floor_y_m) = self.floor.floor_y_m() {
            let columns = if moved {
                let _ = self.voxels.take_changed_columns();
                self.voxels.columns()
            } else {
                self.voxels.take_changed_columns()
            };
            self.grid.update_columns(&self.voxels, &columns, floor_y_m, self.height_m);
        }
        let t2 = clock();
        times.fusion.push(t1 - t0);
        times.grid.push(t2 - t1);
    }

    fn replan(&mut self, clock: Clock, times: &mut Times, from_m: Vec2) {
        let Some(target) = self.target.as_ref() else {
            return;
        };
        if self.grid.width() == 0 {
            return;
        }
        let before = self.planner.route().cloned();
        let t0 = clock();
        let changed = match self.planner.plan(&self.grid, from_m, target, self.height_m) {
            Ok(route) => before.as_ref() != Some(route),
            Err(_) => false,
        };
        let t1 = clock();
        // Again on the same grid: the planning grid is kept, so this is the search alone.
        let _ = self.planner.plan(&self.grid, from_m, target, self.height_m);
        times.replan_search.push(clock() - t1);
        times.replan.push(t1 - t0);
        if changed {
            self.route_serial += 1;
        }
    }

    fn guide_and_say(&mut self, clock: Clock, times: &mut Times, t_s: f64, frame: &CameraFrame, position_m: Vec2) {
        let (Some(target), Some(route)) = (self.target.as_ref(), self.planner.route()) else {
            return;
        };
        let Some(facing) = facing(frame.world_from_camera.rotation()) else {
            return;
        };
        let bearings = labelled_bearings(frame, self.detections.as_ref());
        let view = View {
            t_s,
            position_m,
            facing,
            route,
            route_serial: self.route_serial,
            target,
            object: &target.label,
            grid: &self.grid,
            user_height_m: self.height_m,
            labelled_bearings: &bearings,
            act_from_s: 0.0,
        };
        let t0 = clock();
        let (says, _requests) = self.guide.update(&view);
        let t1 = clock();
        times.guidance.push(t1 - t0);
        let mut spoken = Vec::new();
        let t2 = clock();
        for s in says {
            self.speech.offer(t_s, SpeechItem::new(s.class, s.phrase));
        }
        for _ in 0..4 {
            let Some((phrase, _utterance)) = self.speech.poll_spoken(t_s, Language::English) else {
                break;
            };
            spoken.push(phrase);
        }
        times.phrasing.push(clock() - t2);
        for phrase in spoken {
            let t0 = clock();
            std::hint::black_box(phrase.text(Language::English));
            times.phrase_text.push(clock() - t0);
            self.guide.on_spoken(&phrase);
        }
    }
}

impl Default for Stages {
    fn default() -> Self {
        Stages::new()
    }
}

/// Run `inputs` through the motor loop and the stages; returns every sample.
pub fn run(clock: Clock, inputs: impl Iterator<Item = (f64, Input)>) -> Times {
    let (mut motor, mut stages, mut times) = (MotorLoop::new(), Stages::new(), Times::default());
    for (t_s, input) in inputs {
        motor.feed(clock, &mut times, t_s, input.clone());
        stages.on_input(clock, &mut times, t_s, &input);
    }
    motor.close_tick(&mut times);
    times
}

/// Print every stage and the budget verdict. `label` says where it ran ("native", "wasm").
pub fn report(log: Log, label: &str, times: &Times) {
    let rows: [(&str, &Samples); 15] = [
        ("ingest (frame without depth)", &times.ingest),
        ("depth fusion (per depth frame)", &times.fusion),
        ("grid update (per depth frame)", &times.grid),
        ("replan (per depth frame)", &times.replan),
        ("replan again, same grid (search only)", &times.replan_search),
        ("guidance (per tracked frame)", &times.guidance),
        ("phrasing offer+poll (per frame)", &times.phrasing),
        ("Phrase::text (per phrase said)", &times.phrase_text),
        ("handle_input, frame with depth", &times.frame_depth),
        ("handle_input, frame without depth", &times.frame_no_depth),
        ("handle_input, detections", &times.detections),
        ("handle_input, other inputs", &times.other_inputs),
        ("motor loop per frame, all", &times.tick),
        ("motor loop per frame, with depth", &times.tick_depth),
        ("motor loop per frame, without depth", &times.tick_no_depth),
    ];
    for (name, samples) in rows {
        log(&format!("{label} {}", line(name, &samples.summary())));
    }
    let all = times.tick.summary();
    let depth = times.tick_depth.summary();
    let verdict = if all.median_us < BUDGET_MS * 1e3 { "PASS" } else { "FAIL" };
    log(&format!(
        "{label} budget: whole motor loop per 60 Hz frame median {:.3} ms (p99 {:.3} ms) against {BUDGET_MS} ms: {verdict}; frames with depth median {:.3} ms (p99 {:.3} ms): {}",
        all.median_us / 1e3,
        all.p99_us / 1e3,
        depth.median_us / 1e3,
        depth.p99_us / 1e3,
        if depth.median_us < BUDGET_MS * 1e3 { "under it too" } else { "over it" },
    ));
}
