//! The engine against arbitrary input sequences: a seeded generator that mostly behaves like a
//! host (frames at 60 Hz from a wandering pose, depth, detections, hand poses, steps, spoken
//! commands, LLM answers, settings, pinned targets), so the engine gets deep into every stage,
//! and corrupts a quarter of what it sends (NaN and huge numbers, poses kilometres away, time
//! going backwards, wrong buffer sizes, over-long text, garbage JSON), with timer wake-ups at
//! odd times and a host that sometimes stops draining outputs.
//!
//! Properties: nothing panics; every output has a finite time, no earlier than the one before;
//! utterances are non-empty sentences of bounded length; the output queue stays within
//! [`MAX_QUEUED_OUTPUTS`]; the snapshot stays finite and bounded, and so does the map.

use std::panic::{catch_unwind, AssertUnwindSafe};

use glam::{Quat, Vec3};

use super::{Tally, Violation};
use crate::engine::MAX_QUEUED_OUTPUTS;
use crate::input::{
    CommandSource, DepthSize, Detection, Detections, HandJoint, HandPose, ImageOrigin, Input, LlmError, LlmErrorKind, LlmReply, SettingsPatch, Steps,
    TargetBox, TrackingState, UserCommand,
};
use crate::output::Output;
use crate::rng::Rng;
use crate::{Config, Engine};

/// Longest utterance the engine may say (the reach context is the longest phrase, ~300 chars).
pub const MAX_UTTERANCE_CHARS: usize = 1000;

const COMMANDS: [&str; 18] = [
    "find the thermos cup",
    "find the cup",
    "帮我找保温杯",
    "stop",
    "pause",
    "resume",
    "repeat",
    "that's not it",
    "I can't feel it",
    "我摸不到",
    "what's around me",
    "where is it",
    "start the tutorial",
    "skip",
    "",
    "   ",
    "find the",
    "find the find the find the",
];

const LABELS: [&str; 8] = ["cup", "bottle", "thermos cup", "chair", "person", "dining table", "", "a very long label that goes on and on"];

/// What one case does to the engine.
#[derive(Debug, Clone)]
pub enum Case {
    Input(f64, Input),
    Timeout(f64),
    Malformed(f64, String),
    Snapshot,
    /// The host drains every output now (otherwise outputs pile up between drains).
    Drain,
}

/// The generator's host state: a body wandering the room, its clocks and counters.
pub struct Generator {
    rng: Rng,
    t_s: f64,
    frame_ts: f64,
    position_m: Vec3,
    yaw_rad: f32,
    steps: u64,
    next_llm_id: u64,
}

impl Generator {
    pub fn new(seed: u64) -> Generator {
        Generator { rng: Rng::new(seed), t_s: 0.0, frame_ts: 100.0, position_m: Vec3::new(0.0, 1.2, 0.0), yaw_rad: 0.0, steps: 0, next_llm_id: 0 }
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.rng.below(items.len() as u64) as usize]
    }

    fn chance(&mut self, p: f64) -> bool {
        self.rng.chance(p)
    }

    /// A number that breaks things, or an ordinary one.
    fn weird_f32(&mut self, ordinary: f32) -> f32 {
        *self.pick(&[ordinary, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, -1.0, 1e30, -1e30, 1e-30, 9_999.0, 10_001.0, f32::MAX, f32::MIN_POSITIVE])
    }

    fn next_time(&mut self) -> f64 {
        let dt = match self.rng.below(100) {
            0 => f64::NAN,
            1 => -0.5,
            2 => 0.0,
            3 => 5.0,
            4 => 1e6,
            5 => f64::NEG_INFINITY,
            _ => 1.0 / 60.0,
        };
        let t = self.t_s + dt;
        // The generator's own clock only moves forward (and stays finite); the case may not.
        // A jump forward is a real gap (the app in the background), so the clock follows it.
        if t.is_finite() && t > self.t_s {
            self.t_s = t;
        }
        if t.is_finite() {
            t
        } else {
            dt
        }
    }

    pub fn next_case(&mut self) -> Case {
        match self.rng.below(200) {
            0..=3 => return Case::Timeout(self.t_s + *self.pick(&[0.0, 0.3, 2.0, -1.0, f64::NAN, 1e9])),
            4 => return Case::Malformed(self.t_s, self.pick(&["{", "null", "[1,2]", "\u{0}\u{ffff}", "{\"type\":\"frame\"}"]).to_string()),
            5 => return Case::Snapshot,
            6..=9 => return Case::Drain,
            _ => {}
        }
        let t = self.next_time();
        let input = match self.rng.below(100) {
            0..=54 => self.frame(),
            55..=64 => self.detections(),
            65..=71 => self.hand_pose(),
            72..=75 => {
                self.steps += self.rng.below(3);
                let cumulative = if self.chance(0.05) { self.steps.saturating_sub(5) } else { self.steps };
                Input::Steps(Steps { cumulative })
            }
            76..=83 => {
                let text = if self.chance(0.02) { "find the ".repeat(8000) } else { self.pick(&COMMANDS).to_string() };
                Input::UserCommand(UserCommand { text, source: *self.pick(&[CommandSource::Voice, CommandSource::Button, CommandSource::Typed]) })
            }
            84..=88 => self.llm_reply(),
            89..=90 => Input::LlmError(LlmError {
                id: self.rng.below(self.next_llm_id + 2),
                kind: *self.pick(&[LlmErrorKind::Timeout, LlmErrorKind::Network, LlmErrorKind::Http, LlmErrorKind::Disabled, LlmErrorKind::Invalid, LlmErrorKind::Refused]),
                message: self.pick(&["timeout", "", "HTTP 500"]).to_string(),
            }),
            91..=95 => self.settings(),
            _ => self.target(),
        };
        Case::Input(t, input)
    }

    fn frame(&mut self) -> Input {
        // The body wanders; now and then a pose jumps far (a relocalisation gone wrong, a host bug).
        self.yaw_rad += self.rng.range(-0.05, 0.05) as f32;
        let forward = Vec3::new(-self.yaw_rad.sin(), 0.0, -self.yaw_rad.cos());
        self.position_m += forward * self.rng.range(0.0, 0.02) as f32;
        if self.chance(0.0005) {
            self.position_m = Vec3::new(self.rng.range(-9_000.0, 9_000.0) as f32, 1.2, self.rng.range(-9_000.0, 9_000.0) as f32);
        }
        let pitch = Quat::from_rotation_x(-0.3);
        let rotation = Quat::from_rotation_y(self.yaw_rad) * pitch;
        self.frame_ts += 1.0 / 60.0;
        let with_depth = self.chance(0.2);
        let mut f = super::session::small_frame(self.frame_ts, self.position_m.to_array(), with_depth);
        f.world_from_camera.orientation_xyzw = rotation.to_array();
        if with_depth {
            let (w, h) = (1 + self.rng.below(16) as u32, 1 + self.rng.below(12) as u32);
            f.depth_size = Some(DepthSize { width_px: w, height_px: h });
            f.depth_m = (0..w * h).map(|_| self.rng.range(0.2, 6.0) as f32).collect();
            f.confidence = if self.chance(0.5) { (0..w * h).map(|_| self.rng.below(3) as u8).collect() } else { Vec::new() };
        }
        f.tracking = *self.pick(&[TrackingState::Normal, TrackingState::Normal, TrackingState::Normal, TrackingState::Normal, TrackingState::Limited, TrackingState::NotAvailable]);
        if self.chance(0.25) {
            match self.rng.below(12) {
                0 => f.world_from_camera.position_m[self.rng.below(3) as usize] = self.weird_f32(0.0),
                1 => f.world_from_camera.orientation_xyzw[self.rng.below(4) as usize] = self.weird_f32(0.5),
                2 => f.world_from_camera.orientation_xyzw = [0.0; 4],
                3 => f.intrinsics.fx = self.weird_f32(200.0),
                4 => f.intrinsics.width_px = *self.pick(&[0, 1, 16_385, u32::MAX]),
                5 => f.intrinsics.cx = self.weird_f32(128.0),
                6 => f.timestamp_s = *self.pick(&[self.frame_ts - 1.0, f64::NAN, 0.0, self.frame_ts - 1.0 / 60.0]),
                7 => f.depth_m.truncate(self.rng.below(f.depth_m.len() as u64 + 1) as usize),
                8 => {
                    let v = self.weird_f32(2.0);
                    f.depth_m.iter_mut().for_each(|d| *d = v);
                }
                9 => f.depth_size = Some(DepthSize { width_px: *self.pick(&[0, 1025, 65_535, u32::MAX]), height_px: *self.pick(&[0, 1, 1025, u32::MAX]) }),
                10 => f.confidence = vec![255; self.rng.below(200) as usize],
                _ => f.depth_size = None,
            }
        }
        Input::Frame(f)
    }

    fn detections(&mut self) -> Input {
        let n = if self.chance(0.01) { 300 } else { self.rng.below(6) as usize };
        let items = (0..n)
            .map(|_| {
                let (x0, y0) = (self.rng.range(-0.05, 1.0) as f32, self.rng.range(-0.05, 1.0) as f32);
                let (x1, y1) = (x0 + self.rng.range(-0.05, 0.5) as f32, y0 + self.rng.range(-0.05, 0.5) as f32);
                let mut b = [x0, y0, x1, y1];
                if self.chance(0.05) {
                    b[self.rng.below(4) as usize] = self.weird_f32(0.5);
                }
                let score = if self.chance(0.05) { self.weird_f32(0.5) } else { self.rng.range(0.0, 1.0) as f32 };
                Detection { label: self.pick(&LABELS).to_string(), score, box_norm: b }
            })
            .collect();
        let frame_timestamp_s = if self.chance(0.1) { self.frame_ts - self.rng.range(0.0, 5.0) } else { self.frame_ts };
        Input::Detections(Detections { frame_timestamp_s, items })
    }

    fn hand_pose(&mut self) -> Input {
        let n = if self.chance(0.1) { self.rng.below(30) as usize } else { 21 };
        let joints = (0..n)
            .map(|_| HandJoint {
                x: if self.chance(0.02) { self.weird_f32(0.5) } else { self.rng.range(0.0, 1.0) as f32 },
                y: self.rng.range(0.0, 1.0) as f32,
                confidence: if self.chance(0.02) { self.weird_f32(0.9) } else { self.rng.range(0.0, 1.0) as f32 },
                name: None,
            })
            .collect();
        let origin = *self.pick(&[ImageOrigin::BottomLeft, ImageOrigin::TopLeft]);
        Input::HandPose(HandPose { frame_timestamp_s: self.frame_ts, chirality: None, origin, joints })
    }

    fn llm_reply(&mut self) -> Input {
        let id = self.rng.below(self.next_llm_id + 2);
        self.next_llm_id += 1;
        let label = self.pick(&LABELS).to_string();
        let text = match self.rng.below(6) {
            0 => format!(r#"{{"label":"{label}","confidence":{},"material":"steel","sits_on":"table"}}"#, self.rng.range(-1.0, 2.0)),
            1 => r#"{"anchors":["the table edge","the cup"],"material":"","tactile_features":[]}"#.to_string(),
            2 => "I think this is a thermos cup.".to_string(),
            3 => "{\"label\": ".to_string(),
            4 => format!("{{\"label\":{}}}", "[".repeat(200)),
            _ => "x".repeat(if self.chance(0.1) { 70_000 } else { 10 }),
        };
        Input::LlmReply(LlmReply { id, text })
    }

    fn settings(&mut self) -> Input {
        Input::Settings(SettingsPatch {
            user_height_m: self.chance(0.3).then(|| self.weird_f32(1.7)),
            language: self.chance(0.2).then(|| *self.pick(&[crate::Language::English, crate::Language::Mandarin])),
            speech_rate: self.chance(0.2).then(|| self.weird_f32(1.0)),
            llm_enabled: self.chance(0.3).then(|| self.chance(0.5)),
            verbosity: self.chance(0.2).then(|| *self.pick(&[crate::config::Verbosity::Brief, crate::config::Verbosity::Normal, crate::config::Verbosity::Detailed])),
        })
    }

    fn target(&mut self) -> Input {
        let c = self.position_m + Vec3::new(self.rng.range(-3.0, 3.0) as f32, -0.4, self.rng.range(-3.0, 3.0) as f32);
        let half = Vec3::splat(if self.chance(0.1) { 2.0 } else { 0.05 });
        let mut b = TargetBox { label: self.pick(&LABELS).to_string(), min_m: (c - half).to_array(), max_m: (c + half).to_array() };
        if self.chance(0.1) {
            b.min_m[self.rng.below(3) as usize] = self.weird_f32(0.0);
        }
        Input::Target(b)
    }
}

/// What a run did: outcomes, and the largest map it built.
#[derive(Debug, Clone, Default)]
pub struct Run {
    pub tally: Tally,
    pub max_voxel_blocks: usize,
    pub max_grid_cells: usize,
    pub outputs: u64,
}

/// Feed `cases` generated cases from `seed` to engines that live `episode` cases each (0: one
/// engine for the whole run). `checkpoint` is called every `every` cases with the case number
/// (the CLI measures memory there). Returns what happened, or the first broken property.
pub fn run(seed: u64, cases: u64, episode: u64, every: u64, mut checkpoint: impl FnMut(u64, &Engine)) -> Result<Run, Violation> {
    let mut gen = Generator::new(seed);
    let mut engine = Engine::new(Config::default());
    let mut out = Run::default();
    let mut last_t_s = f64::NEG_INFINITY;
    let mut undrained = 0usize;
    for case in 0..cases {
        if episode > 0 && case > 0 && case % episode == 0 {
            engine = Engine::new(Config { seed: case, ..Config::default() });
            last_t_s = f64::NEG_INFINITY;
            undrained = 0;
        }
        let c = gen.next_case();
        let fail = |what: String| Violation { seed, case, what };
        let step = catch_unwind(AssertUnwindSafe(|| match c {
            Case::Input(t, input) => {
                let kind = input.kind();
                match engine.handle_input(t, input) {
                    Ok(()) => format!("accepted:{kind}"),
                    Err(e) => format!("rejected:{kind}:{}", e.code()),
                }
            }
            Case::Timeout(t) => {
                engine.handle_timeout(t);
                "timeout".to_string()
            }
            Case::Malformed(t, text) => {
                engine.report_malformed(t, "input", &text);
                "malformed".to_string()
            }
            Case::Snapshot => {
                let s = engine.snapshot();
                let finite = s.trail_world_m.iter().flatten().all(|v| v.is_finite()) && s.points_world_m.iter().flatten().all(|v| v.is_finite());
                if finite && s.points_world_m.len() <= crate::frames::MAX_SAMPLE_POINTS {
                    "snapshot".to_string()
                } else {
                    "snapshot:BAD".to_string()
                }
            }
            Case::Drain => "drain".to_string(),
        }))
        .map_err(|p| fail(format!("panicked: {}", panic_text(&p))))?;
        if step == "snapshot:BAD" {
            return Err(fail("the snapshot holds non-finite or too many points".into()));
        }
        out.tally.add(step.clone());
        let drain = step == "drain" || undrained > 2 * MAX_QUEUED_OUTPUTS;
        if drain {
            let mut n = 0;
            while let Some(e) = engine.poll_output() {
                n += 1;
                out.outputs += 1;
                if !(e.t_s.is_finite() && e.t_s >= last_t_s) {
                    return Err(fail(format!("output at {} after one at {last_t_s}: {:?}", e.t_s, e.output)));
                }
                last_t_s = e.t_s;
                if let Output::Utterance(u) = &e.output {
                    if u.text.trim().is_empty() || u.text.chars().count() > MAX_UTTERANCE_CHARS {
                        return Err(fail(format!("utterance of {} chars: {:?}", u.text.chars().count(), u.text.chars().take(80).collect::<String>())));
                    }
                }
            }
            if n > MAX_QUEUED_OUTPUTS {
                return Err(fail(format!("{n} outputs were queued, over {MAX_QUEUED_OUTPUTS}")));
            }
            undrained = 0;
        } else {
            undrained += 1;
        }
        let voxels = engine.mapper().voxels().block_count();
        if voxels > crate::map::MAX_BLOCKS {
            return Err(fail(format!("{voxels} voxel blocks, over {}", crate::map::MAX_BLOCKS)));
        }
        out.max_voxel_blocks = out.max_voxel_blocks.max(voxels);
        let g = engine.mapper().grid();
        out.max_grid_cells = out.max_grid_cells.max(g.width() as usize * g.height() as usize);
        if every > 0 && (case + 1) % every == 0 {
            checkpoint(case + 1, &engine);
        }
    }
    Ok(out)
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_else(|| "(no message)".into())
}
