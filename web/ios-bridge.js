// The page's side of the iOS native bridge (docs/bridge.md, protocol version 1). The native shell
// (ios/) owns the sensors and the voice; this module decodes its messages into engine inputs with
// session times and hands them to a LiveSession (web/live.js), and turns the page's requests
// (speak, haptics, recognition, saving a recording) into host messages. It only adapts: no
// guidance logic lives here.

export const PROTOCOL_VERSION = 1;
/** `window.webkit.messageHandlers.<name>`: the WKScriptMessageHandler the host registers. */
export const HANDLER_NAME = 'touvigation';
/** The WKURLSchemeHandler scheme that serves depth payloads. */
export const DEPTH_URL_SCHEME = 'touvigation-depth:';
/** Bytes of a recording per `save_recording` message, before base64 (about 350 KB of text). */
export const RECORDING_CHUNK_BYTES = 256 * 1024;

export const HAPTIC_PATTERNS = Object.freeze(['tick', 'success', 'warning']);
export const LANGUAGES = Object.freeze(['en', 'zh']);
export const PRIORITIES = Object.freeze(['info', 'guidance', 'warning', 'urgent']);
const SESSION_ACTIONS = ['start', 'pause', 'resume', 'stop'];
const TRACKING_STATES = ['normal', 'limited', 'not_available'];
const DEPTH_BYTES_PER_PIXEL = { float32: 4, uint16_mm: 2 };
const CAPABILITIES = ['depth_url', 'base64', 'detector', 'hand_pose', 'pedometer', 'speech_recognition', 'speech_synthesis', 'haptics'];
/** Engine inputs a host may send as they are (`input` messages); frames need their own message. */
const PASSTHROUGH_INPUTS = ['target', 'settings', 'user_command', 'detections', 'hand_pose', 'steps', 'llm_reply', 'llm_error'];

// Structural bounds only: they keep a broken host from making the page allocate without limit.
// The engine validates the values themselves (docs/inputs.md), once.
const MAX_DEPTH_PIXELS = 1 << 20;
const MAX_MESSAGE_CHARS = 8 << 20;
const MAX_TEXT_CHARS = 64 * 1024;
const MAX_ITEMS = 4096;
const MAX_SPEAK_CHARS = 4096;
const RECORDING_NAME = /^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$/;
/** Timers are caught up in a bounded loop: each firing clears or moves its deadline. */
const MAX_TIMER_FIRINGS = 64;
/** Consecutive failed depth fetches before the page asks the host for the inline fallback. */
const FAILURES_BEFORE_FALLBACK = 3;
const BAD_MESSAGE_REPORT_INTERVAL_S = 1;

const LITTLE_ENDIAN = new Uint8Array(new Uint16Array([1]).buffer)[0] === 1;

/** Sentences for the user (a screen reader reads them as they are). */
const USER_MESSAGES = {
  no_host: 'The Touvigation iPhone app is not connected, so the camera and the voice cannot be used on this page.',
  hello_timeout: 'The Touvigation iPhone app did not answer. Please close the app and open it again.',
  version_mismatch: 'This version of the Touvigation page does not match the Touvigation iPhone app, so guidance cannot start. Please update the app.',
  post_failed: 'The page could not talk to the Touvigation iPhone app. Please close the app and open it again.',
};

/** A failure of the bridge itself; `code` is stable (`no_host`, `hello_timeout`, `version_mismatch`, `post_failed`, `stopped`). */
export class BridgeError extends Error {
  constructor(code, message, detail = {}) {
    super(message);
    this.name = 'BridgeError';
    this.code = code;
    this.detail = detail;
  }
}

// ---------------------------------------------------------------------------------------------
// Decoding: pure functions, so they can be fuzzed. They never throw: the result is `{ error }`.

class Malformed extends Error {}

const isObject = (v) => v !== null && typeof v === 'object' && !Array.isArray(v);
const clip = (s, n = 40) => (s.length > n ? `${s.slice(0, n)}...` : s);

function fail(field, expected) {
  throw new Malformed(`${field}: expected ${expected}`);
}

function finite(v, field) {
  if (typeof v !== 'number' || !Number.isFinite(v)) fail(field, 'a finite number');
  return v;
}

function count(v, field, { min = 0, max = Number.MAX_SAFE_INTEGER } = {}) {
  if (!Number.isInteger(v) || v < min || v > max) fail(field, `a whole number from ${min} to ${max}`);
  return v;
}

function text(v, field, max = MAX_TEXT_CHARS) {
  if (typeof v !== 'string' || v.length > max) fail(field, `a string of at most ${max} characters`);
  return v;
}

function flag(v, field, fallback) {
  if (v === undefined && fallback !== undefined) return fallback;
  if (typeof v !== 'boolean') fail(field, 'true or false');
  return v;
}

function oneOf(v, field, allowed) {
  if (!allowed.includes(v)) fail(field, `one of ${allowed.join(', ')}`);
  return v;
}

function object(v, field) {
  if (!isObject(v)) fail(field, 'an object');
  return v;
}

function numbers(v, n, field) {
  if (!Array.isArray(v) || v.length !== n) fail(field, `${n} finite numbers`);
  // Array.from, not map: map skips the holes of a sparse array, which must fail here.
  return Array.from(v, (x, i) => finite(x, `${field}[${i}]`));
}

function list(v, field, max = MAX_ITEMS) {
  if (!Array.isArray(v) || v.length > max) fail(field, `a list of at most ${max}`);
  return v;
}

function hostTime(m, type) {
  const t = finite(m.host_time_s, `${type}.host_time_s`);
  if (t < 0) fail(`${type}.host_time_s`, 'a time not before 0');
  return t;
}

/** The depth URL may only name the host's scheme or this page's own origin (a test host). */
function depthUrl(v) {
  const url = text(v, 'frame.depth.url', 2048);
  const isPath = url.startsWith('/') && !url.startsWith('//') && !url.includes('\\');
  if (!url.startsWith(`${DEPTH_URL_SCHEME}//`) && !isPath) fail('frame.depth.url', `a ${DEPTH_URL_SCHEME} URL or a same-origin path`);
  return url;
}

/** base64 text to bytes, or null when it is not valid base64. */
export function decodeBase64(s) {
  if (typeof s !== 'string') return null;
  let binary;
  try {
    binary = atob(s);
  } catch {
    return null;
  }
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
  return bytes;
}

/** Bytes to base64 text (in slices: `String.fromCharCode` takes a bounded argument list). */
export function encodeBase64(bytes) {
  const SLICE = 0x8000;
  let binary = '';
  for (let i = 0; i < bytes.length; i += SLICE) binary += String.fromCharCode.apply(null, bytes.subarray(i, i + SLICE));
  return btoa(binary);
}

/** Little-endian values from `bytes[offset..]` into a fresh, aligned typed array. */
function littleEndian(bytes, offset, n, Type) {
  const size = Type.BYTES_PER_ELEMENT;
  const copy = bytes.slice(offset, offset + n * size);
  if (LITTLE_ENDIAN) return new Type(copy.buffer);
  const view = new DataView(copy.buffer);
  const out = new Type(n);
  for (let i = 0; i < n; i++) out[i] = size === 4 ? view.getFloat32(i * 4, true) : view.getUint16(i * 2, true);
  return out;
}

/** The bytes of an ArrayBuffer or of any view of one (its own range, not its elements), or null. */
function bytesOf(buffer) {
  if (ArrayBuffer.isView(buffer)) return buffer instanceof Uint8Array ? buffer : new Uint8Array(buffer.buffer, buffer.byteOffset, buffer.byteLength);
  if (buffer instanceof ArrayBuffer || Object.prototype.toString.call(buffer) === '[object ArrayBuffer]') return new Uint8Array(buffer);
  return null;
}

function isDepthSize(d) {
  return isObject(d) && typeof d.format === 'string' && Object.hasOwn(DEPTH_BYTES_PER_PIXEL, d.format) && Number.isInteger(d.width_px) && Number.isInteger(d.height_px) && d.width_px > 0 && d.height_px > 0 && d.width_px * d.height_px <= MAX_DEPTH_PIXELS;
}

/**
 * A depth payload (docs/bridge.md "Payload layout") to typed arrays:
 * `{ format, values: Float32Array (metres) | Uint16Array (mm), confidence: Uint8Array | null }`,
 * or `{ error }` when its size does not fit `depth` (`{format, width_px, height_px, confidence}`),
 * when `buffer` is not bytes (an ArrayBuffer or a view of one) or `depth` is not such a size.
 */
export function decodeDepthPayload(buffer, depth) {
  const bytes = bytesOf(buffer);
  if (!bytes) return { error: 'depth payload is not bytes (an ArrayBuffer or a typed array)' };
  if (!isDepthSize(depth)) return { error: 'depth payload has no valid size: format, width_px and height_px must be a depth format and whole numbers' };
  const pixels = depth.width_px * depth.height_px;
  const depthBytes = pixels * DEPTH_BYTES_PER_PIXEL[depth.format];
  const expected = depthBytes + (depth.confidence ? pixels : 0);
  if (bytes.length !== expected) {
    return { error: `depth payload is ${bytes.length} bytes, expected ${expected} for ${depth.width_px}x${depth.height_px} ${depth.format}${depth.confidence ? ' with confidence' : ''}` };
  }
  const values = littleEndian(bytes, 0, pixels, depth.format === 'float32' ? Float32Array : Uint16Array);
  const confidence = depth.confidence ? bytes.slice(depthBytes, depthBytes + pixels) : null;
  return { format: depth.format, values, confidence };
}

function decodeDepth(d) {
  object(d, 'frame.depth');
  const width_px = count(d.width_px, 'frame.depth.width_px', { min: 1, max: 16_384 });
  const height_px = count(d.height_px, 'frame.depth.height_px', { min: 1, max: 16_384 });
  if (width_px * height_px > MAX_DEPTH_PIXELS) fail('frame.depth', `at most ${MAX_DEPTH_PIXELS} pixels`);
  const format = oneOf(d.format, 'frame.depth.format', Object.keys(DEPTH_BYTES_PER_PIXEL));
  const hasUrl = d.url !== undefined;
  if (hasUrl === (d.depth_base64 !== undefined)) fail('frame.depth', 'exactly one of url and depth_base64');
  if (hasUrl) {
    return { source: 'url', url: depthUrl(d.url), format, width_px, height_px, confidence: flag(d.confidence, 'frame.depth.confidence', false) };
  }
  const depthBytes = decodeBase64(d.depth_base64);
  if (!depthBytes) fail('frame.depth.depth_base64', 'base64 text');
  const confidenceBytes = d.confidence_base64 === undefined ? null : decodeBase64(d.confidence_base64);
  if (d.confidence_base64 !== undefined && !confidenceBytes) fail('frame.depth.confidence_base64', 'base64 text');
  const joined = new Uint8Array(depthBytes.length + (confidenceBytes?.length ?? 0));
  joined.set(depthBytes);
  if (confidenceBytes) joined.set(confidenceBytes, depthBytes.length);
  const payload = decodeDepthPayload(joined, { format, width_px, height_px, confidence: confidenceBytes !== null });
  if (payload.error) throw new Malformed(`frame.depth: ${payload.error}`);
  return { source: 'base64', width_px, height_px, ...payload };
}

function decodeFrame(m) {
  const host_time_s = hostTime(m, 'frame');
  const seq = count(m.seq, 'frame.seq');
  const pose = object(m.world_from_camera, 'frame.world_from_camera');
  const k = object(m.intrinsics, 'frame.intrinsics');
  // A fresh object with exactly the engine's fields: nothing unknown reaches the engine.
  const frame = {
    type: 'frame',
    timestamp_s: finite(m.timestamp_s, 'frame.timestamp_s'),
    world_from_camera: {
      position_m: numbers(pose.position_m, 3, 'frame.world_from_camera.position_m'),
      orientation_xyzw: numbers(pose.orientation_xyzw, 4, 'frame.world_from_camera.orientation_xyzw'),
    },
    intrinsics: {
      fx: finite(k.fx, 'frame.intrinsics.fx'),
      fy: finite(k.fy, 'frame.intrinsics.fy'),
      cx: finite(k.cx, 'frame.intrinsics.cx'),
      cy: finite(k.cy, 'frame.intrinsics.cy'),
      width_px: count(k.width_px, 'frame.intrinsics.width_px', { min: 1, max: 16_384 }),
      height_px: count(k.height_px, 'frame.intrinsics.height_px', { min: 1, max: 16_384 }),
    },
    tracking: oneOf(m.tracking, 'frame.tracking', TRACKING_STATES),
  };
  const depth = m.depth === undefined || m.depth === null ? null : decodeDepth(m.depth);
  if (depth) frame.depth_size = { width_px: depth.width_px, height_px: depth.height_px };
  return { kind: 'frame', seq, host_time_s, frame, depth };
}

function decodeDetections(m) {
  const host_time_s = hostTime(m, 'detections');
  const items = Array.from(list(m.items, 'detections.items'), (item, i) => {
    object(item, `detections.items[${i}]`);
    return {
      label: text(item.label, `detections.items[${i}].label`, 1024),
      score: finite(item.score, `detections.items[${i}].score`),
      box_norm: numbers(item.box_norm, 4, `detections.items[${i}].box_norm`),
    };
  });
  return { kind: 'input', host_time_s, input: { type: 'detections', frame_timestamp_s: finite(m.frame_timestamp_s, 'detections.frame_timestamp_s'), items } };
}

function decodeHandPose(m) {
  const host_time_s = hostTime(m, 'hand_pose');
  const joints = Array.from(list(m.joints, 'hand_pose.joints', 64), (j, i) => {
    object(j, `hand_pose.joints[${i}]`);
    const joint = { x: finite(j.x, `hand_pose.joints[${i}].x`), y: finite(j.y, `hand_pose.joints[${i}].y`), confidence: finite(j.confidence, `hand_pose.joints[${i}].confidence`) };
    if (j.name !== undefined) joint.name = text(j.name, `hand_pose.joints[${i}].name`, 64);
    return joint;
  });
  const input = { type: 'hand_pose', frame_timestamp_s: finite(m.frame_timestamp_s, 'hand_pose.frame_timestamp_s'), joints };
  // Vision's `.unknown` chirality carries no information: the engine takes an absent one.
  if (m.chirality !== undefined && m.chirality !== 'unknown') input.chirality = oneOf(m.chirality, 'hand_pose.chirality', ['left', 'right']);
  if (m.origin !== undefined) input.origin = oneOf(m.origin, 'hand_pose.origin', ['bottom_left', 'top_left']);
  return { kind: 'input', host_time_s, input };
}

function decodePassthrough(m) {
  const host_time_s = hostTime(m, 'input');
  const input = object(m.input, 'input.input');
  oneOf(input.type, 'input.input.type', PASSTHROUGH_INPUTS);
  let copy;
  try {
    // A plain-data copy: the engine gets JSON values only, never the host's objects.
    const json = JSON.stringify(input);
    if (json.length > 4 * MAX_TEXT_CHARS) fail('input.input', `at most ${4 * MAX_TEXT_CHARS} characters of JSON`);
    copy = JSON.parse(json);
  } catch (e) {
    if (e instanceof Malformed) throw e;
    fail('input.input', 'JSON values');
  }
  return { kind: 'input', host_time_s, input: copy };
}

const DECODERS = {
  hello(m) {
    const caps = m.capabilities === undefined ? {} : object(m.capabilities, 'hello.capabilities');
    const capabilities = {};
    for (const c of CAPABILITIES) capabilities[c] = caps[c] === true;
    return {
      kind: 'hello',
      protocol_version: count(m.protocol_version, 'hello.protocol_version'),
      host: text(m.host ?? '', 'hello.host', 128),
      host_version: text(m.host_version ?? '', 'hello.host_version', 128),
      host_time_s: m.host_time_s === undefined ? null : hostTime(m, 'hello'),
      capabilities,
      voiceover_running: flag(m.voiceover_running, 'hello.voiceover_running', false),
    };
  },
  accessibility(m) {
    return { kind: 'accessibility', voiceover_running: flag(m.voiceover_running, 'accessibility.voiceover_running') };
  },
  frame: decodeFrame,
  detections: decodeDetections,
  hand_pose: decodeHandPose,
  steps(m) {
    return { kind: 'input', host_time_s: hostTime(m, 'steps'), input: { type: 'steps', cumulative: count(m.cumulative, 'steps.cumulative') } };
  },
  speech_result(m) {
    const result = {
      kind: 'speech_result',
      host_time_s: hostTime(m, 'speech_result'),
      text: text(m.text, 'speech_result.text'),
      final: flag(m.final, 'speech_result.final'),
      language: oneOf(m.language, 'speech_result.language', LANGUAGES),
    };
    if (m.confidence !== undefined) result.confidence = finite(m.confidence, 'speech_result.confidence');
    return result;
  },
  speech_state(m) {
    const state = {
      kind: 'speech_state',
      recognition: oneOf(m.recognition, 'speech_state.recognition', ['idle', 'listening', 'unavailable', 'not_authorized']),
      speaking: flag(m.speaking, 'speech_state.speaking', false),
    };
    if (m.language !== undefined) state.language = oneOf(m.language, 'speech_state.language', LANGUAGES);
    if (m.reason !== undefined) state.reason = text(m.reason, 'speech_state.reason', 1024);
    if (m.host_time_s !== undefined) state.host_time_s = hostTime(m, 'speech_state');
    return state;
  },
  session_state(m) {
    const state = { kind: 'session_state', state: oneOf(m.state, 'session_state.state', ['running', 'paused', 'stopped']) };
    // Reasons are open-ended (a newer host may add one); they are shown, never acted on.
    state.reason = m.reason === undefined ? '' : text(m.reason, 'session_state.reason', 64);
    if (m.host_time_s !== undefined) state.host_time_s = hostTime(m, 'session_state');
    return state;
  },
  error(m) {
    return {
      kind: 'host_error',
      code: text(m.code, 'error.code', 64),
      message: text(m.message ?? '', 'error.message', 1024),
      fatal: flag(m.fatal, 'error.fatal', false),
    };
  },
  recording_saved(m) {
    return { kind: 'recording_saved', name: text(m.name, 'recording_saved.name', 128), size_bytes: count(m.size_bytes, 'recording_saved.size_bytes') };
  },
  input: decodePassthrough,
};

/**
 * One host message (an object, or its JSON text) to `{ kind, ... }` or `{ error }`. Kinds:
 * `hello`, `frame` (`{seq, host_time_s, frame, depth}` with `frame` the engine's frame JSON and
 * `depth` null, `{source: 'url', url, format, width_px, height_px, confidence}` or
 * `{source: 'base64', format, width_px, height_px, values, confidence}`), `input` (`{host_time_s,
 * input}`: detections, hand_pose, steps, passthrough), `speech_result`, `speech_state`,
 * `session_state`, `host_error`, `recording_saved`, `accessibility`. Never throws.
 */
export function decodeHostMessage(msg) {
  try {
    let m = msg;
    if (typeof m === 'string') {
      if (m.length > MAX_MESSAGE_CHARS) return { error: `message is longer than ${MAX_MESSAGE_CHARS} characters` };
      try {
        m = JSON.parse(m);
      } catch {
        return { error: 'message is not valid JSON' };
      }
    }
    if (!isObject(m)) return { error: `message is ${m === null ? 'null' : Array.isArray(m) ? 'an array' : `a ${typeof m}`}, not an object` };
    if (typeof m.type !== 'string') return { error: 'message has no type' };
    if (!Object.hasOwn(DECODERS, m.type)) return { error: `unknown message type "${clip(m.type)}"` };
    return DECODERS[m.type](m);
  } catch (e) {
    // Malformed is the expected case; anything else (a getter that throws, a cyclic object) too.
    return { error: e instanceof Malformed ? e.message : `message could not be read (${e?.message ?? e})` };
  }
}

// ---------------------------------------------------------------------------------------------

const defaultPerfNow = () => performance.now() / 1000;

function freshStats() {
  return {
    received: 0,
    frames: 0,
    seqGaps: 0,
    depthFetched: 0,
    depthInline: 0,
    depthFailed: 0,
    depthTimedOut: 0,
    depthQueueFull: 0,
    framesWithoutDepth: 0,
    fed: 0,
    speechResults: 0,
    malformed: 0,
    dropped: 0,
    queueMax: 0,
    postFailed: 0,
    sinkErrors: 0,
    fallbackRequested: 0,
  };
}

export class IosBridge {
  /** Whether the page runs inside the native shell (its message handler is installed). */
  static available(win = globalThis.window) {
    return typeof win?.webkit?.messageHandlers?.[HANDLER_NAME]?.postMessage === 'function';
  }

  /**
   * @param {object} opts
   * @param {object} opts.session a LiveSession (or anything with `frame`, `frameMillimetres`,
   *   `input`, and optionally `pump` / `nextTimeout`) that receives the engine inputs
   * @param {Window} [opts.win] where the host's handler lives and `touvigationBridge` is installed
   * @param {(r: {text, final, language, host_time_s, t_s}) => void} [opts.onSpeechResult] every result, partial or final
   * @param {boolean} [opts.feedSpeechCommands] give final results to the session as voice
   *   `user_command`s at their host time (default true); false when the page's own voice-input
   *   logic submits them (then it must, or commands are lost; never both, or they count twice)
   * @param {(s: {kind, ...}) => void} [opts.onState] `speech_state`, `session_state`, `recording_saved`, `accessibility`
   * @param {(e: {code, message, fatal}) => void} [opts.onError] problems; fatal ones carry a sentence for the user
   * @param {typeof fetch} [opts.fetch] for depth payloads (default the window's)
   * @param {string} [opts.app_version] sent in the hello
   * @param {number} [opts.helloTimeout_ms] how long `start()` waits for the host's hello (3000)
   * @param {number} [opts.depthTimeout_ms] how long a frame waits for its depth (1000)
   * @param {number} [opts.maxQueue] messages held back behind a depth fetch (120)
   * @param {number} [opts.pumpInterval_ms] how often the engine's timers are woken on the host
   *   clock (250; 0 turns it off, for a host that plays faster than real time)
   * @param {() => number} [opts.perfNow] the page's monotonic seconds (for tests)
   */
  constructor({
    session,
    win = globalThis.window,
    onSpeechResult = () => {},
    feedSpeechCommands = true,
    onState = () => {},
    onError = () => {},
    fetch: fetchFn = null,
    app_version = '',
    helloTimeout_ms = 3000,
    depthTimeout_ms = 1000,
    maxQueue = 120,
    pumpInterval_ms = 250,
    perfNow = defaultPerfNow,
  } = {}) {
    this.session = session;
    this.win = win;
    this.onSpeechResult = onSpeechResult;
    this.feedSpeechCommands = feedSpeechCommands;
    this.onState = onState;
    this.onError = onError;
    this.fetchFn = fetchFn ?? ((url, init) => win.fetch(url, init));
    this.app_version = String(app_version);
    this.helloTimeout_ms = helloTimeout_ms;
    this.depthTimeout_ms = depthTimeout_ms;
    this.maxQueue = Math.max(1, maxQueue);
    this.pumpInterval_ms = pumpInterval_ms;
    this.perfNow = perfNow;

    /** `idle` → `connecting` → `ready` | `failed`; `stopped` at the end. */
    this.state = 'idle';
    this.host = null;
    this.counts = freshStats();
    this.queue = [];
    this.flushing = false;
    this.idleWaiters = [];
    this.pending = null;
    this.startPromise = null;
    this.pumpTimer = null;
    this.origin_host_s = null;
    this.latest_t_s = null;
    this.latest_perf_s = 0;
    this.now_floor_s = 0;
    this.lastSeq = -1;
    this.depthFailuresInRow = 0;
    this.badReport = { last_s: -Infinity, count: 0 };
    // Frozen so page code cannot swap the receiver under the host.
    this.receiver = Object.freeze({ receive: (msg) => this.receive(msg), protocol_version: PROTOCOL_VERSION });
  }

  /** Counters (a copy); see docs/bridge.md. */
  get stats() {
    return { ...this.counts, queued: this.queue.length };
  }

  /**
   * Install `window.touvigationBridge`, send the hello and, when the host answers with the same
   * protocol version, ask it to start the session. Resolves `{ protocol_version, host,
   * host_version, capabilities, voiceover_running }`; rejects with a `BridgeError` (`no_host`, `hello_timeout`,
   * `version_mismatch`, `post_failed`), also reported through `onError`.
   */
  start() {
    if (this.startPromise) return this.startPromise;
    this.startPromise = new Promise((resolve, reject) => {
      this.pending = { resolve, reject, timer: null };
      if (!IosBridge.available(this.win)) {
        this.failStart('no_host');
        return;
      }
      this.state = 'connecting';
      this.win.touvigationBridge = this.receiver;
      this.pending.timer = setTimeout(() => this.failStart('hello_timeout'), this.helloTimeout_ms);
      if (!this.post({ type: 'hello', protocol_version: PROTOCOL_VERSION, app_version: this.app_version })) this.failStart('post_failed');
    });
    return this.startPromise;
  }

  /**
   * Stop: the host stops its sensors, held-back messages are fed (frames still waiting for depth
   * go on without it) and later host messages are dropped.
   */
  stop() {
    if (this.state === 'stopped') return;
    if (this.state === 'ready') this.post({ type: 'session', action: 'stop' });
    if (this.pending) this.failStart('stopped');
    for (const entry of this.queue) if (entry.pending) this.giveUpDepth(entry, null);
    this.flush();
    clearInterval(this.pumpTimer);
    this.pumpTimer = null;
    if (this.win?.touvigationBridge === this.receiver) delete this.win.touvigationBridge;
    this.state = 'stopped';
  }

  /** Ask the host to pause or resume its sensors (the page keeps its session). */
  pause() {
    return this.state === 'ready' && this.post({ type: 'session', action: 'pause' });
  }

  resume() {
    return this.state === 'ready' && this.post({ type: 'session', action: 'resume' });
  }

  /** Resolves when no message is held back behind a depth fetch. */
  whenIdle() {
    if (this.queue.length === 0) return Promise.resolve();
    return new Promise((resolve) => this.idleWaiters.push(resolve));
  }

  /**
   * Session seconds now on the host's clock: the latest session time received plus the page's
   * monotonic time since it arrived; never decreasing. Give it to the LiveSession as its clock so
   * typed commands and timers share the host's timeline.
   */
  now_s() {
    if (this.latest_t_s === null) return this.now_floor_s;
    const t = this.latest_t_s + Math.max(0, this.perfNow() - this.latest_perf_s);
    this.now_floor_s = Math.max(this.now_floor_s, t);
    return this.now_floor_s;
  }

  /** Say `text` with the native synthesiser (or VoiceOver, when it runs). */
  speak({ text: words, language = 'en', rate = 1, priority = 'guidance', interrupt = false } = {}) {
    if (typeof words !== 'string' || words.length === 0 || words.length > MAX_SPEAK_CHARS) throw new TypeError(`speak: text must be 1 to ${MAX_SPEAK_CHARS} characters`);
    if (!LANGUAGES.includes(language)) throw new RangeError(`speak: language must be one of ${LANGUAGES.join(', ')}`);
    if (typeof rate !== 'number' || !(rate >= 0.25 && rate <= 4)) throw new RangeError('speak: rate must be from 0.25 to 4');
    if (!PRIORITIES.includes(priority)) throw new RangeError(`speak: priority must be one of ${PRIORITIES.join(', ')}`);
    return this.post({ type: 'speak', text: words, language, rate, priority, interrupt: interrupt === true });
  }

  /** An engine `utterance` output, said natively at the session's speech rate. */
  speakUtterance(utterance, rate = 1) {
    return this.speak({ text: utterance.text, language: utterance.language, rate, priority: utterance.priority, interrupt: utterance.interrupt === true });
  }

  stopSpeaking() {
    return this.post({ type: 'stop_speaking' });
  }

  haptic(pattern) {
    if (!HAPTIC_PATTERNS.includes(pattern)) throw new RangeError(`haptic: pattern must be one of ${HAPTIC_PATTERNS.join(', ')}`);
    return this.post({ type: 'haptic', pattern });
  }

  startRecognition(language = 'en') {
    if (!LANGUAGES.includes(language)) throw new RangeError(`startRecognition: language must be one of ${LANGUAGES.join(', ')}`);
    return this.post({ type: 'start_recognition', language });
  }

  stopRecognition() {
    return this.post({ type: 'stop_recognition' });
  }

  /** A line in the host's log (for field debugging; never pass secrets). */
  log(level, message) {
    if (!['debug', 'info', 'warning', 'error'].includes(level)) throw new RangeError('log: level must be debug, info, warning or error');
    return this.post({ type: 'log', level, message: String(message).slice(0, MAX_TEXT_CHARS) });
  }

  /**
   * Hand a recording (MCAP bytes) to the host, which writes `Documents/<name>` and offers the
   * share sheet. Sent in chunks of `RECORDING_CHUNK_BYTES`, one task apart so the page stays
   * responsive. Resolves `{ name, chunks, bytes }` once every chunk is posted.
   */
  async saveRecording(bytes, name) {
    if (!(bytes instanceof Uint8Array)) throw new TypeError('saveRecording: bytes must be a Uint8Array');
    if (typeof name !== 'string' || !RECORDING_NAME.test(name)) throw new RangeError('saveRecording: name must be 1 to 100 letters, digits, dots, dashes or underscores');
    const total = Math.max(1, Math.ceil(bytes.length / RECORDING_CHUNK_BYTES));
    for (let index = 0; index < total; index++) {
      const chunk = bytes.subarray(index * RECORDING_CHUNK_BYTES, (index + 1) * RECORDING_CHUNK_BYTES);
      const ok = this.post({ type: 'save_recording', name, index, count: total, total_bytes: bytes.length, base64: encodeBase64(chunk), last: index === total - 1 });
      if (!ok) throw new BridgeError('post_failed', USER_MESSAGES.post_failed, { name, index });
      if (index < total - 1) await new Promise((resolve) => setTimeout(resolve, 0));
    }
    return { name, chunks: total, bytes: bytes.length };
  }

  /** The host's entry point (`window.touvigationBridge.receive`). Never throws. */
  receive(msg) {
    try {
      this.handle(msg);
    } catch (e) {
      // The session (or a callback) threw: the message was understood, the failure is downstream.
      this.counts.sinkErrors += 1;
      this.report('session_error', `An input could not be given to the engine: ${e?.message ?? e}`);
    }
  }

  // -------------------------------------------------------------------------------------------

  handle(raw) {
    this.counts.received += 1;
    if (this.state === 'idle' || this.state === 'stopped') {
      this.drop(`a message arrived while the bridge is ${this.state}`);
      return;
    }
    const msg = decodeHostMessage(raw);
    if (msg.error) {
      this.malformed(msg.error);
      return;
    }
    if (msg.kind === 'hello') {
      this.onHostHello(msg);
      return;
    }
    if (this.state !== 'ready') {
      this.drop(this.state === 'failed' ? `${msg.kind} from an incompatible host` : `${msg.kind} before the host's hello`);
      return;
    }
    switch (msg.kind) {
      case 'frame':
        this.onFrame(msg);
        break;
      case 'input':
        this.enqueue({ t_s: this.sessionTime(msg.host_time_s), input: msg.input, pending: false });
        break;
      case 'speech_result':
        this.onSpeech(msg);
        break;
      case 'speech_state':
      case 'session_state':
      case 'recording_saved':
      case 'accessibility':
        this.safeCall(this.onState, msg);
        break;
      case 'host_error':
        this.safeCall(this.onError, { code: msg.code, message: msg.message, fatal: msg.fatal, from: 'host' });
        break;
      default:
        this.drop(`unhandled kind ${msg.kind}`);
    }
  }

  onHostHello(msg) {
    if (this.state !== 'connecting') {
      this.drop('a second hello from the host');
      return;
    }
    if (msg.protocol_version !== PROTOCOL_VERSION) {
      this.post({
        type: 'error',
        code: 'version_mismatch',
        message: `The page speaks bridge protocol ${PROTOCOL_VERSION}; the host speaks ${msg.protocol_version}.`,
        protocol_version: PROTOCOL_VERSION,
        host_protocol_version: msg.protocol_version,
      });
      this.failStart('version_mismatch', { host_protocol_version: msg.protocol_version, host: msg.host, host_version: msg.host_version });
      return;
    }
    this.state = 'ready';
    this.host = { protocol_version: msg.protocol_version, host: msg.host, host_version: msg.host_version, capabilities: msg.capabilities, voiceover_running: msg.voiceover_running };
    if (msg.host_time_s !== null) this.sessionTime(msg.host_time_s);
    const { resolve, timer } = this.pending;
    clearTimeout(timer);
    this.pending = null;
    if (this.pumpInterval_ms > 0) this.pumpTimer = setInterval(() => this.tick(), this.pumpInterval_ms);
    this.post({ type: 'session', action: 'start' });
    resolve({ ...this.host });
  }

  failStart(code, detail = {}) {
    if (!this.pending) return;
    const { reject, timer } = this.pending;
    clearTimeout(timer);
    this.pending = null;
    if (code !== 'stopped') this.state = 'failed';
    const message = USER_MESSAGES[code] ?? 'The bridge was stopped before the iPhone app answered.';
    const error = new BridgeError(code, message, detail);
    if (code !== 'stopped') this.safeCall(this.onError, { code, message, fatal: true, ...detail });
    reject(error);
  }

  /** Host seconds to session seconds (the origin is the host's hello, else the first message). */
  sessionTime(host_time_s) {
    if (this.origin_host_s === null) this.origin_host_s = host_time_s;
    const t_s = host_time_s - this.origin_host_s;
    if (this.latest_t_s === null || t_s >= this.latest_t_s) {
      this.latest_t_s = t_s;
      this.latest_perf_s = this.perfNow();
    }
    return t_s;
  }

  onFrame(msg) {
    if (msg.seq <= this.lastSeq) {
      this.drop(`frame seq ${msg.seq} after ${this.lastSeq}`);
      return;
    }
    if (this.lastSeq >= 0) this.counts.seqGaps += msg.seq - this.lastSeq - 1;
    this.lastSeq = msg.seq;
    this.counts.frames += 1;
    const entry = { t_s: this.sessionTime(msg.host_time_s), frame: msg.frame, seq: msg.seq, pending: false, depth: null, cancel: null };
    if (msg.depth?.source === 'base64') {
      entry.depth = msg.depth;
      this.counts.depthInline += 1;
    } else if (msg.depth?.source === 'url') {
      this.fetchDepth(entry, msg.depth);
    }
    this.enqueue(entry);
  }

  onSpeech(msg) {
    this.counts.speechResults += 1;
    const t_s = this.sessionTime(msg.host_time_s);
    this.safeCall(this.onSpeechResult, { text: msg.text, final: msg.final, language: msg.language, host_time_s: msg.host_time_s, t_s });
    if (this.feedSpeechCommands && msg.final && msg.text.trim() !== '') this.enqueue({ t_s, input: { type: 'user_command', text: msg.text, source: 'voice' }, pending: false });
  }

  fetchDepth(entry, depth) {
    entry.pending = true;
    const controller = typeof AbortController === 'function' ? new AbortController() : null;
    const timer = setTimeout(() => {
      this.counts.depthTimedOut += 1;
      this.giveUpDepth(entry, { code: 'depth_timeout', message: `The depth image of frame ${entry.seq} did not arrive within ${this.depthTimeout_ms} ms.` });
    }, this.depthTimeout_ms);
    entry.cancel = () => {
      clearTimeout(timer);
      controller?.abort();
    };
    const failed = (message) => {
      if (!entry.pending) return;
      this.counts.depthFailed += 1;
      this.giveUpDepth(entry, { code: 'depth_fetch_failed', message: `The depth image of frame ${entry.seq} could not be read: ${message}.` });
    };
    Promise.resolve()
      .then(() => this.fetchFn(depth.url, { signal: controller?.signal, cache: 'no-store' }))
      .then((res) => {
        if (!res.ok) throw new Error(`HTTP status ${res.status}`);
        return res.arrayBuffer();
      })
      .then((buffer) => {
        if (!entry.pending) return;
        const payload = decodeDepthPayload(buffer, depth);
        if (payload.error) {
          failed(payload.error);
          return;
        }
        clearTimeout(timer);
        entry.pending = false;
        entry.depth = payload;
        this.counts.depthFetched += 1;
        this.depthFailuresInRow = 0;
        this.flush();
      })
      .catch((e) => failed(e?.message ?? String(e)));
  }

  /** The frame goes on without depth (`problem` null: stopping, not a fault). */
  giveUpDepth(entry, problem) {
    if (!entry.pending) return;
    entry.pending = false;
    entry.cancel?.();
    entry.depth = null;
    this.counts.framesWithoutDepth += 1;
    if (problem) {
      this.report(problem.code, problem.message, { seq: entry.seq });
      this.depthFailuresInRow += 1;
      if (this.depthFailuresInRow === FAILURES_BEFORE_FALLBACK && this.counts.fallbackRequested === 0 && this.host?.capabilities?.base64) {
        this.counts.fallbackRequested += 1;
        this.post({ type: 'depth_transport', transport: 'base64', format: 'uint16_mm' });
      }
    }
    if (!this.flushing) this.flush();
  }

  enqueue(entry) {
    this.queue.push(entry);
    this.counts.queueMax = Math.max(this.counts.queueMax, this.queue.length);
    if (this.queue.length > this.maxQueue) {
      // The head is waiting for depth (else it would have been fed): the rest cannot wait longer.
      const head = this.queue.find((e) => e.pending);
      if (head) {
        this.counts.depthQueueFull += 1;
        this.giveUpDepth(head, { code: 'depth_queue_full', message: `Frame ${head.seq} went on without depth: ${this.queue.length} messages were waiting behind it.` });
      }
    }
    this.flush();
  }

  /** Feed, in order, everything not waiting for depth. */
  flush() {
    if (this.flushing) return;
    this.flushing = true;
    try {
      while (this.queue.length > 0 && !this.queue[0].pending) this.feed(this.queue.shift());
    } finally {
      this.flushing = false;
    }
    if (this.queue.length === 0 && this.idleWaiters.length > 0) {
      const waiters = this.idleWaiters;
      this.idleWaiters = [];
      for (const w of waiters) w();
    }
  }

  feed(entry) {
    try {
      this.catchUpTimers(entry.t_s);
      if (!entry.frame) {
        this.session.input(entry.t_s, entry.input);
      } else if (entry.depth) {
        const d = entry.depth;
        if (d.format === 'uint16_mm') this.session.frameMillimetres(entry.t_s, entry.frame, d.values, d.confidence);
        else this.session.frame(entry.t_s, entry.frame, d.values, d.confidence);
      } else {
        // Without its buffers the frame must not claim a depth size (the engine would reject it).
        const { depth_size: _unused, ...frame } = entry.frame;
        this.session.frame(entry.t_s, frame, null, null);
      }
      this.counts.fed += 1;
    } catch (e) {
      this.counts.sinkErrors += 1;
      this.report('session_error', `An input could not be given to the engine: ${e?.message ?? e}`);
    }
  }

  /**
   * Fire the engine's timers that fell due before `t_s`, each at its own deadline: what a replay
   * does (engine/src/replay.rs), so the live outputs and the recording's replay are the same.
   */
  catchUpTimers(t_s) {
    if (typeof this.session.nextTimeout !== 'function' || typeof this.session.pump !== 'function') return;
    for (let i = 0; i < MAX_TIMER_FIRINGS; i++) {
      const deadline = this.session.nextTimeout();
      if (deadline === null || deadline === undefined || !(deadline <= t_s)) return;
      this.session.pump(deadline);
    }
  }

  /** The periodic wake-up: timers due by now, but never past a message still held back. */
  tick() {
    if (this.state !== 'ready') return;
    const now = this.now_s();
    const limit = this.queue.length > 0 ? Math.min(now, this.queue[0].t_s) : now;
    try {
      this.catchUpTimers(limit);
    } catch (e) {
      this.counts.sinkErrors += 1;
      this.report('session_error', `The engine's timers could not run: ${e?.message ?? e}`);
    }
  }

  post(message) {
    try {
      this.win.webkit.messageHandlers[HANDLER_NAME].postMessage(message);
      return true;
    } catch (e) {
      this.counts.postFailed += 1;
      this.safeCall(this.onError, { code: 'post_failed', message: `A ${message.type} message could not be sent to the iPhone app: ${e?.message ?? e}`, fatal: false });
      return false;
    }
  }

  malformed(reason) {
    this.counts.malformed += 1;
    this.report('bad_message', `A message from the iPhone app was not understood: ${reason}.`);
    // Tell the host too, at most once a second, so a broken host build shows up on its side.
    this.badReport.count += 1;
    const now = this.perfNow();
    if (now - this.badReport.last_s >= BAD_MESSAGE_REPORT_INTERVAL_S && this.state !== 'idle' && this.state !== 'stopped') {
      this.post({ type: 'error', code: 'bad_message', message: reason, count: this.badReport.count });
      this.badReport = { last_s: now, count: 0 };
    }
  }

  drop(reason) {
    this.counts.dropped += 1;
    this.report('dropped', `A message from the iPhone app was dropped: ${reason}.`);
  }

  report(code, message, extra = {}) {
    this.safeCall(this.onError, { code, message, fatal: false, ...extra });
  }

  safeCall(fn, arg) {
    try {
      fn(arg);
    } catch {
      // A throwing app callback must not break the host's delivery; the app owns its own errors.
      this.counts.sinkErrors += 1;
    }
  }
}
