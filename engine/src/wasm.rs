//! The one thin wasm-bindgen module. Everything here converts between JS values and engine
//! types; no pipeline logic lives here. Depth and confidence arrive as typed arrays (copied into
//! engine-owned buffers by wasm-bindgen), never through serde.

use std::io::Cursor;

use serde::Serialize;
use wasm_bindgen::prelude::*;

use crate::input::{CameraFrame, Input};
use crate::replay::Replayer;
use crate::session::{self, SessionMeta};
use crate::{Config, Emitted};

#[wasm_bindgen(start)]
pub fn start() {
    console_error_panic_hook::set_once();
}

/// Plain JS objects (not Maps) for structured outputs.
fn to_js<T: Serialize>(value: &T) -> JsValue {
    let serializer = serde_wasm_bindgen::Serializer::json_compatible();
    value.serialize(&serializer).unwrap_or(JsValue::NULL)
}

fn emitted_to_js(e: Option<Emitted>) -> JsValue {
    e.map(|e| to_js(&e)).unwrap_or(JsValue::UNDEFINED)
}

/// `null` when accepted, else `{ code, message }` (the engine has already emitted a warning).
fn result_to_js(r: Result<(), crate::InputError>) -> JsValue {
    match r {
        Ok(()) => JsValue::NULL,
        Err(e) => to_js(&serde_json::json!({ "code": e.code(), "message": e.to_string() })),
    }
}

fn config_from_js(config: JsValue) -> Result<Config, JsError> {
    if config.is_undefined() || config.is_null() {
        return Ok(Config::default());
    }
    let c: Config = serde_wasm_bindgen::from_value(config).map_err(|e| JsError::new(&format!("bad config: {e}")))?;
    Ok(c.sanitized())
}

#[wasm_bindgen(js_name = Engine)]
pub struct WasmEngine {
    inner: crate::Engine,
}

#[wasm_bindgen(js_class = Engine)]
impl WasmEngine {
    /// `config`: `{ user_height_m, language: "en" | "zh", seed, speech_rate }`, all optional.
    #[wasm_bindgen(constructor)]
    pub fn new(config: JsValue) -> Result<WasmEngine, JsError> {
        Ok(WasmEngine { inner: crate::Engine::new(config_from_js(config)?) })
    }

    /// A camera frame: `frame` is the JSON part (`timestamp_s`, `world_from_camera`,
    /// `intrinsics`, `tracking`, `depth_size`), depth in metres and confidence as typed arrays
    /// (pass empty arrays for a frame without depth).
    #[wasm_bindgen(js_name = handleFrame)]
    pub fn handle_frame(&mut self, t_s: f64, frame: JsValue, depth_m: &[f32], confidence: &[u8]) -> JsValue {
        match serde_wasm_bindgen::from_value::<CameraFrame>(frame) {
            Ok(mut f) => {
                f.depth_m = depth_m.to_vec();
                f.confidence = confidence.to_vec();
                result_to_js(self.inner.handle_input(t_s, Input::Frame(f)))
            }
            Err(e) => result_to_js(Err(self.inner.report_malformed(t_s, "frame", &e.to_string()))),
        }
    }

    /// The same with depth as 16-bit millimetres (the iOS bridge's compact fallback); 0 is no depth.
    #[wasm_bindgen(js_name = handleFrameMillimetres)]
    pub fn handle_frame_millimetres(&mut self, t_s: f64, frame: JsValue, depth_mm: &[u16], confidence: &[u8]) -> JsValue {
        let depth_m: Vec<f32> = depth_mm.iter().map(|&mm| mm as f32 / 1000.0).collect();
        self.handle_frame(t_s, frame, &depth_m, confidence)
    }

    /// Any other input as a plain object tagged by `type` (see docs/inputs.md).
    #[wasm_bindgen(js_name = handleInput)]
    pub fn handle_input(&mut self, t_s: f64, input: JsValue) -> JsValue {
        match serde_wasm_bindgen::from_value::<Input>(input) {
            Ok(input) => result_to_js(self.inner.handle_input(t_s, input)),
            Err(e) => result_to_js(Err(self.inner.report_malformed(t_s, "input", &e.to_string()))),
        }
    }

    #[wasm_bindgen(js_name = handleTimeout)]
    pub fn handle_timeout(&mut self, t_s: f64) {
        self.inner.handle_timeout(t_s);
    }

    #[wasm_bindgen(js_name = nextTimeout)]
    pub fn next_timeout(&self) -> Option<f64> {
        self.inner.next_timeout()
    }

    /// The next output `{ t_s, output: { type, ... } }`, or `undefined`.
    #[wasm_bindgen(js_name = pollOutput)]
    pub fn poll_output(&mut self) -> JsValue {
        emitted_to_js(self.inner.poll_output())
    }

    pub fn snapshot(&self) -> JsValue {
        to_js(&self.inner.snapshot())
    }

    /// The latest depth image; see `Player.latestDepth`.
    #[wasm_bindgen(js_name = latestDepth)]
    pub fn latest_depth(&self) -> JsValue {
        depth_to_js(self.inner.latest_depth_frame())
    }

    /// The traversability grid, one code byte per cell, row-major (`snapshot().map` gives the
    /// size and origin; codes: 0 unknown, 1 free, 2 obstacle, 3 drop-off, 4 too close to pass).
    #[wasm_bindgen(js_name = gridCells)]
    pub fn grid_cells(&self) -> Vec<u8> {
        self.inner.mapper().cell_codes(self.inner.config().user_height_m)
    }
}

/// Depth buffers go out as typed arrays (copies), never through serde.
fn depth_to_js(frame: Option<(f64, &CameraFrame)>) -> JsValue {
    let Some((t_s, f, size)) = frame.and_then(|(t, f)| f.depth_size.map(|s| (t, f, s))) else { return JsValue::UNDEFINED };
    let obj = js_sys::Object::new();
    let set = |k: &str, v: &JsValue| {
        let _ = js_sys::Reflect::set(&obj, &JsValue::from_str(k), v);
    };
    set("t_s", &JsValue::from_f64(t_s));
    set("timestamp_s", &JsValue::from_f64(f.timestamp_s));
    set("width", &JsValue::from_f64(size.width_px as f64));
    set("height", &JsValue::from_f64(size.height_px as f64));
    set("depth_m", &js_sys::Float32Array::from(f.depth_m.as_slice()).into());
    set("confidence", &js_sys::Uint8Array::from(f.confidence.as_slice()).into());
    obj.into()
}

/// A recorded session opened for playback: a replayer over its inputs.
#[wasm_bindgen]
pub struct Player {
    replayer: Replayer<Vec<(f64, Input)>>,
    meta: SessionMeta,
    truncated: Option<session::Truncation>,
    skipped: usize,
}

#[wasm_bindgen]
impl Player {
    /// Open MCAP bytes. Throws for files that are not sessions; a truncated file opens with
    /// `truncation()` set.
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: &[u8]) -> Result<Player, JsError> {
        let s = session::read_session(bytes).map_err(|e| JsError::new(&e.to_string()))?;
        Ok(Player {
            replayer: Replayer::new(s.meta.config.clone(), s.inputs),
            meta: s.meta,
            truncated: s.truncated,
            skipped: s.skipped.len(),
        })
    }

    pub fn duration(&self) -> f64 {
        self.replayer.inputs().last().map(|(t, _)| *t).unwrap_or(0.0)
    }

    #[wasm_bindgen(js_name = inputCount)]
    pub fn input_count(&self) -> usize {
        self.replayer.inputs().len()
    }

    pub fn position(&self) -> usize {
        self.replayer.position()
    }

    /// Session time of the next input to be fed, or `undefined` at the end.
    #[wasm_bindgen(js_name = nextInputTime)]
    pub fn next_input_time(&self) -> Option<f64> {
        self.replayer.inputs().get(self.replayer.position()).map(|(t, _)| *t)
    }

    #[wasm_bindgen(js_name = isDone)]
    pub fn is_done(&self) -> bool {
        self.replayer.is_done()
    }

    /// `{ config, source, description }`.
    pub fn meta(&self) -> JsValue {
        to_js(&self.meta)
    }

    /// `{ offset, reason }` when the file was cut off, else `null`.
    pub fn truncation(&self) -> JsValue {
        match &self.truncated {
            Some(t) => to_js(&serde_json::json!({ "offset": t.offset, "reason": t.reason })),
            None => JsValue::NULL,
        }
    }

    #[wasm_bindgen(js_name = skippedRecords)]
    pub fn skipped_records(&self) -> usize {
        self.skipped
    }

    /// Feed every input up to session time `t_s`; returns how many were fed.
    #[wasm_bindgen(js_name = advanceTo)]
    pub fn advance_to(&mut self, t_s: f64) -> usize {
        self.replayer.advance_to(t_s)
    }

    /// Seek: backwards restarts a fresh engine and replays (deterministic), forwards feeds.
    pub fn seek(&mut self, t_s: f64) -> usize {
        let behind = self.replayer.position() > 0
            && self.replayer.inputs().get(self.replayer.position() - 1).is_some_and(|(t, _)| *t > t_s);
        if behind {
            self.replayer.reset();
        }
        self.replayer.advance_to(t_s)
    }

    #[wasm_bindgen(js_name = pollOutput)]
    pub fn poll_output(&mut self) -> JsValue {
        emitted_to_js(self.replayer.engine_mut().poll_output())
    }

    pub fn snapshot(&self) -> JsValue {
        to_js(&self.replayer.engine().snapshot())
    }

    /// The latest depth image `{ t_s, timestamp_s, width, height, depth_m: Float32Array,
    /// confidence: Uint8Array }` (`t_s` session time, `timestamp_s` the sensor's), or `undefined`.
    #[wasm_bindgen(js_name = latestDepth)]
    pub fn latest_depth(&self) -> JsValue {
        depth_to_js(self.replayer.engine().latest_depth_frame())
    }

    /// The traversability grid as code bytes; see `Engine.gridCells`.
    #[wasm_bindgen(js_name = gridCells)]
    pub fn grid_cells(&self) -> Vec<u8> {
        let engine = self.replayer.engine();
        engine.mapper().cell_codes(engine.config().user_height_m)
    }
}

/// Records inputs as a session in memory; `finish()` returns the MCAP bytes.
#[wasm_bindgen]
pub struct Recorder {
    writer: Option<session::SessionWriter<Cursor<Vec<u8>>>>,
}

fn session_err(e: session::SessionError) -> JsError {
    JsError::new(&e.to_string())
}

#[wasm_bindgen]
impl Recorder {
    /// `meta`: `{ config, source, description }`, all optional.
    #[wasm_bindgen(constructor)]
    pub fn new(meta: JsValue) -> Result<Recorder, JsError> {
        let meta: SessionMeta = if meta.is_undefined() || meta.is_null() {
            SessionMeta::default()
        } else {
            serde_wasm_bindgen::from_value(meta).map_err(|e| JsError::new(&format!("bad session meta: {e}")))?
        };
        let writer = session::SessionWriter::new(Cursor::new(Vec::new()), &meta).map_err(session_err)?;
        Ok(Recorder { writer: Some(writer) })
    }

    fn writer(&mut self) -> Result<&mut session::SessionWriter<Cursor<Vec<u8>>>, JsError> {
        self.writer.as_mut().ok_or_else(|| JsError::new("recorder already finished"))
    }

    #[wasm_bindgen(js_name = writeFrame)]
    pub fn write_frame(&mut self, t_s: f64, frame: JsValue, depth_m: &[f32], confidence: &[u8]) -> Result<(), JsError> {
        let mut f: CameraFrame = serde_wasm_bindgen::from_value(frame).map_err(|e| JsError::new(&format!("bad frame: {e}")))?;
        f.depth_m = depth_m.to_vec();
        f.confidence = confidence.to_vec();
        self.writer()?.write(t_s, &Input::Frame(f)).map_err(session_err)
    }

    #[wasm_bindgen(js_name = writeInput)]
    pub fn write_input(&mut self, t_s: f64, input: JsValue) -> Result<(), JsError> {
        let input: Input = serde_wasm_bindgen::from_value(input).map_err(|e| JsError::new(&format!("bad input: {e}")))?;
        self.writer()?.write(t_s, &input).map_err(session_err)
    }

    pub fn finish(&mut self) -> Result<Vec<u8>, JsError> {
        let writer = self.writer.take().ok_or_else(|| JsError::new("recorder already finished"))?;
        Ok(writer.finish().map_err(session_err)?.into_inner())
    }
}

/// The replay transcript of a session, one line per output (what `touvigation replay` prints).
#[wasm_bindgen(js_name = replayTranscript)]
pub fn replay_transcript(bytes: &[u8]) -> Result<Vec<String>, JsError> {
    let s = session::read_session(bytes).map_err(session_err)?;
    Ok(crate::replay::transcript(s.meta.config, &s.inputs))
}

/// The JSON schema (as a JSON string) for answers to `llm_request`s with this `schema_name`;
/// the host passes it as the chat-completions `response_format`. Unknown names are an error.
#[wasm_bindgen(js_name = llmSchema)]
pub fn llm_schema(name: &str) -> Result<String, JsError> {
    crate::ground::schema_json(name).ok_or_else(|| JsError::new(&format!("no LLM answer schema named {name:?}")))
}

/// A session's inputs as plain JS values, for hosts that play a recording through their own
/// adapter (the fake iOS host in the browser tests, the recording-then-replay check):
/// `{ meta, truncated, skipped, inputs: [{ t_s, input, depth_m?, confidence? }] }`. `input` is the
/// engine `Input` JSON (for a frame without its buffers, which come as typed arrays).
#[wasm_bindgen(js_name = sessionInputs)]
pub fn session_inputs(bytes: &[u8]) -> Result<JsValue, JsError> {
    let s = session::read_session(bytes).map_err(session_err)?;
    let list = js_sys::Array::new();
    for (t_s, input) in &s.inputs {
        list.push(&input_to_js(*t_s, input));
    }
    let obj = js_sys::Object::new();
    let set = |k: &str, v: &JsValue| {
        let _ = js_sys::Reflect::set(&obj, &JsValue::from_str(k), v);
    };
    set("meta", &to_js(&s.meta));
    set("truncated", &s.truncated.as_ref().map(|t| to_js(&serde_json::json!({ "offset": t.offset, "reason": t.reason }))).unwrap_or(JsValue::NULL));
    set("skipped", &JsValue::from_f64(s.skipped.len() as f64));
    set("inputs", &list);
    Ok(obj.into())
}

/// One timed input as `{ t_s, input, depth_m?, confidence? }` (buffers as typed array copies).
fn input_to_js(t_s: f64, input: &Input) -> JsValue {
    let obj = js_sys::Object::new();
    let set = |k: &str, v: &JsValue| {
        let _ = js_sys::Reflect::set(&obj, &JsValue::from_str(k), v);
    };
    set("t_s", &JsValue::from_f64(t_s));
    set("input", &to_js(input));
    if let Input::Frame(f) = input {
        if !f.depth_m.is_empty() {
            set("depth_m", &js_sys::Float32Array::from(f.depth_m.as_slice()).into());
        }
        if !f.confidence.is_empty() {
            set("confidence", &js_sys::Uint8Array::from(f.confidence.as_slice()).into());
        }
    }
    obj.into()
}

/// The room models the desktop app can walk in, built in.
const ROOMS: [(&str, &str); 2] = [("L1", include_str!("../../fixtures/rooms/L1.json")), ("L2", include_str!("../../fixtures/rooms/L2.json"))];

#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct SimWalkOptions {
    room: Option<String>,
    target: Option<usize>,
    seed: Option<u64>,
    user_height_m: Option<f32>,
}

#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct SimControls {
    turn_rad_s: f32,
    walk_m_s: f32,
}

/// The simulated walk for the desktop app: the host's controls move the simulated person and
/// each `step` returns the sensor inputs a chest-worn phone would have given meanwhile, as
/// `{ t_s, input, depth_m?, confidence? }` (feed them to the engine like a phone's).
#[wasm_bindgen]
pub struct SimWalk {
    inner: crate::sim::interactive::InteractiveSim,
}

#[wasm_bindgen]
impl SimWalk {
    /// `options`: `{ room: "L1" | "L2", target: 1..=6, seed, user_height_m }`, all optional.
    #[wasm_bindgen(constructor)]
    pub fn new(options: JsValue) -> Result<SimWalk, JsError> {
        let o: SimWalkOptions = if options.is_undefined() || options.is_null() {
            SimWalkOptions::default()
        } else {
            serde_wasm_bindgen::from_value(options).map_err(|e| JsError::new(&format!("bad simulated walk options: {e}")))?
        };
        let name = o.room.unwrap_or_else(|| "L1".to_string());
        let text = ROOMS
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(&name))
            .map(|(_, t)| *t)
            .ok_or_else(|| JsError::new(&format!("no built-in room {name:?} (there are L1 and L2)")))?;
        let room = crate::sim::Room::from_json(text).map_err(|e| JsError::new(&e.to_string()))?;
        let inner = crate::sim::interactive::InteractiveSim::new(&room, o.target.unwrap_or(1), o.seed.unwrap_or(1), o.user_height_m.unwrap_or(1.7))
            .map_err(|e| JsError::new(&e.to_string()))?;
        Ok(SimWalk { inner })
    }

    /// Move for `dt_s` seconds (at most 0.5) with `controls` `{ turn_rad_s (+ = left), walk_m_s }`.
    pub fn step(&mut self, dt_s: f64, controls: JsValue) -> Result<js_sys::Array, JsError> {
        let c: SimControls = if controls.is_undefined() || controls.is_null() {
            SimControls::default()
        } else {
            serde_wasm_bindgen::from_value(controls).map_err(|e| JsError::new(&format!("bad controls: {e}")))?
        };
        let controls = crate::sim::interactive::Controls { turn_rad_s: c.turn_rad_s, walk_m_s: c.walk_m_s };
        let list = js_sys::Array::new();
        for (t_s, input) in self.inner.step(dt_s, controls) {
            list.push(&input_to_js(t_s, &input));
        }
        Ok(list)
    }

    /// Let the simulated vision LLM answer an engine `llm_request` (the output's fields); the
    /// answer comes back as an `llm_reply` among a later step's inputs.
    pub fn answer(&mut self, t_s: f64, request: JsValue) -> Result<(), JsError> {
        let req: crate::ground::LlmRequest = serde_wasm_bindgen::from_value(request).map_err(|e| JsError::new(&format!("bad llm_request: {e}")))?;
        self.inner.answer(t_s, &req);
        Ok(())
    }

    /// `{ t_s, position_m: [x, z], yaw_rad, target_m, target_distance_m, blocked, steps }`, room frame.
    pub fn truth(&self) -> JsValue {
        to_js(&self.inner.truth())
    }

    /// The session metadata (`{ config, source, description }`) to record with.
    pub fn meta(&self) -> JsValue {
        to_js(self.inner.meta())
    }
}
