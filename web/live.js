// A live session: the wasm engine fed by a sensor adapter (the iOS bridge, WebXR, the simulated
// walk), with every input recorded as it is given. Adapters only translate their platform's data
// into the engine's inputs (docs/inputs.md) and call `frame` / `input`; this module owns the
// session clock, the engine's timers, the output drain and the recording, so all three hosts
// behave the same and a recording replays to the same transcript.

/** Engine outputs are drained after every input; the engine's queue is bounded, so this is cheap. */
const MAX_OUTPUTS_PER_DRAIN = 4096;
/** Timers fired in one catch-up (each firing moves the deadline on; this only bounds a bug). */
const MAX_TIMER_FIRINGS = 64;
/**
 * The recording is kept in wasm memory until Stop; past this size (about 17 minutes of iOS
 * depth at 10 Hz) it is closed and kept as it is, and guidance goes on unrecorded, rather than
 * letting memory run out under the engine. Frames are never dropped from a recording: it must
 * replay exactly.
 */
export const MAX_RECORDING_BYTES = 256 * 1024 * 1024;
/** What an input other than a frame costs in the recording, roughly (its JSON envelope). */
const INPUT_RECORD_BYTES = 400;

function errorText(e) {
  return e instanceof Error ? e.message : String(e);
}

/** Milliseconds -> seconds on a monotonic clock; injectable so tests can drive time. */
const defaultClock = () => performance.now() / 1000;

export class LiveSession {
  /**
   * @param {object} opts
   * @param {{Engine: Function, Recorder: Function}} opts.pkg the wasm package (pkg/touvigation.js)
   * @param {object} [opts.config] engine config: `{ user_height_m, language, seed, speech_rate }`
   * @param {string} [opts.source] where the inputs come from: `ios`, `webxr`, `simulator`, ...
   * @param {string} [opts.description] stored in the recording's metadata
   * @param {boolean} [opts.record] keep a recording of every input (default true)
   * @param {(emitted: {t_s: number, output: object}) => void} [opts.onOutput] each engine output
   * @param {() => number} [opts.clock] monotonic seconds (default `performance.now() / 1000`)
   * @param {(message: string) => void} [opts.onProblem] the recording stopped at its size
   *   limit, or the engine failed (then the session is closed): a sentence for the user
   * @param {number} [opts.maxRecordingBytes]
   */
  constructor({
    pkg,
    config = {},
    source = 'live',
    description = '',
    record = true,
    onOutput = () => {},
    clock = defaultClock,
    onProblem = () => {},
    maxRecordingBytes = MAX_RECORDING_BYTES,
  }) {
    this.pkg = pkg;
    this.config = { ...config };
    this.source = source;
    this.engine = new pkg.Engine(this.config);
    this.recorder = record ? new pkg.Recorder({ config: this.config, source, description }) : null;
    this.recordError = null;
    this.recordedBytes = 0;
    this.maxRecordingBytes = maxRecordingBytes;
    /** The recording closed early (size limit), kept until asked for. */
    this.heldRecording = null;
    this.onProblem = onProblem;
    /** The engine threw (a wasm trap): nothing more can be fed. */
    this.broken = null;
    this.onOutput = onOutput;
    this.clock = clock;
    this.start_clock_s = clock();
    this.last_t_s = 0;
    this.counts = { frames: 0, depthFrames: 0, inputs: 0, rejected: 0, outputs: 0, recorded: 0 };
    this.closed = false;
  }

  /** Session seconds now, on the host's monotonic clock. */
  now_s() {
    return Math.max(this.last_t_s, this.clock() - this.start_clock_s);
  }

  /** Session times never go backwards: a late-arriving message is filed at the latest time. */
  sessionTime(t_s) {
    const t = Number.isFinite(t_s) ? Math.max(t_s, this.last_t_s) : this.now_s();
    this.last_t_s = t;
    return t;
  }

  /**
   * A camera frame. `frame` is the JSON part (`timestamp_s`, `world_from_camera`, `intrinsics`,
   * `tracking`, `depth_size`); depth in metres (Float32Array) and confidence (Uint8Array 0/1/2)
   * may be null for a frame without depth.
   */
  frame(t_s, frame, depth_m = null, confidence = null) {
    if (this.closed) return;
    const t = this.sessionTime(t_s);
    this.fireDueTimers(t);
    const depth = depth_m ?? new Float32Array(0);
    const conf = confidence ?? new Uint8Array(0);
    this.record(depth.length * 4 + conf.length + INPUT_RECORD_BYTES, (r) => r.writeFrame(t, frame, depth, conf));
    const res = this.guard(() => this.engine.handleFrame(t, frame, depth, conf));
    this.counts.frames += 1;
    if (depth.length > 0) this.counts.depthFrames += 1;
    this.account(res);
    this.pump(t);
  }

  /** The same with depth as 16-bit millimetres (0 = no depth). Recorded as the metres the engine sees. */
  frameMillimetres(t_s, frame, depth_mm, confidence = null) {
    const depth_m = new Float32Array(depth_mm.length);
    for (let i = 0; i < depth_mm.length; i++) depth_m[i] = depth_mm[i] / 1000;
    this.frame(t_s, frame, depth_m, confidence);
  }

  /** Any other input (`detections`, `hand_pose`, `steps`, `user_command`, `llm_reply`, ...). */
  input(t_s, input) {
    if (this.closed) return;
    const t = this.sessionTime(t_s);
    this.fireDueTimers(t);
    this.record(INPUT_RECORD_BYTES, (r) => r.writeInput(t, input));
    const res = this.guard(() => this.engine.handleInput(t, input));
    this.counts.inputs += 1;
    this.account(res);
    this.pump(t);
  }

  /** A spoken or typed command, timed now. */
  command(text, source = 'typed') {
    this.input(undefined, { type: 'user_command', text, source });
  }

  /**
   * Fire every engine timer due by `t_s` at its own deadline, as replay does
   * (engine/src/replay.rs): a timer that fell due before an input is handled before it, so a
   * recording replays to exactly the transcript the user heard.
   */
  fireDueTimers(t_s = this.now_s()) {
    for (let i = 0; i < MAX_TIMER_FIRINGS && !this.closed; i++) {
      const deadline = this.nextTimeout();
      if (deadline === null || !(deadline <= t_s)) return;
      this.guard(() => this.engine.handleTimeout(deadline));
      this.last_t_s = Math.max(this.last_t_s, deadline);
      this.drain();
    }
  }

  /** Fire the engine's timers that are due by `t_s` (default now) and hand out its outputs. */
  pump(t_s = this.now_s()) {
    if (this.closed) return [];
    this.fireDueTimers(t_s);
    return this.drain();
  }

  /** Hand out the engine's queued outputs (to `onOutput`, and returned). */
  drain() {
    const out = [];
    for (let i = 0; i < MAX_OUTPUTS_PER_DRAIN; i++) {
      const emitted = this.closed ? undefined : this.guard(() => this.engine.pollOutput());
      if (emitted === undefined || emitted === null) break;
      out.push(emitted);
      this.counts.outputs += 1;
      this.onOutput(emitted);
    }
    return out;
  }

  /** When `pump` next has work (session seconds), or null. */
  nextTimeout() {
    if (this.closed) return null;
    const next = this.guard(() => this.engine.nextTimeout());
    return next === undefined || next === null ? null : next;
  }

  snapshot() {
    return this.closed ? null : this.guard(() => this.engine.snapshot());
  }

  latestDepth() {
    return this.closed ? undefined : this.guard(() => this.engine.latestDepth());
  }

  gridCells() {
    return this.closed ? new Uint8Array(0) : this.guard(() => this.engine.gridCells());
  }

  /** Whether a recording is still being written. */
  get recording() {
    return this.recorder !== null;
  }

  /**
   * End the recording and return it as MCAP bytes (Uint8Array), or null when none was kept.
   * The session itself goes on without recording. A recording closed early at its size limit
   * is returned here too.
   */
  stopRecording() {
    if (this.heldRecording) {
      const held = this.heldRecording;
      this.heldRecording = null;
      return held;
    }
    if (!this.recorder) return null;
    const r = this.recorder;
    this.recorder = null;
    try {
      return r.finish();
    } catch (e) {
      this.recordError ??= errorText(e);
      return null;
    } finally {
      try {
        r.free?.();
      } catch {
        // a trapped instance cannot free; the page is leaving it anyway
      }
    }
  }

  /** Stop: no more inputs are taken; returns the recording (or null). Never throws. */
  close() {
    if (this.closed && this.engine === null) return this.stopRecording();
    const bytes = this.stopRecording();
    this.closed = true;
    try {
      this.engine?.free?.();
    } catch {
      // after a trap the engine cannot be freed; nothing else holds it
    }
    this.engine = null;
    return bytes;
  }

  /**
   * Run an engine call. A throw is a wasm trap (a bug, or memory ran out): the engine cannot be
   * used again, so the session closes and says so once, instead of failing on every later call.
   */
  guard(call) {
    try {
      return call();
    } catch (e) {
      if (!this.broken) {
        this.broken = errorText(e);
        this.closed = true;
        this.onProblem(`The guidance engine failed (${this.broken}) and has stopped. Stop and start again; the recording so far can still be saved.`);
      }
      return undefined;
    }
  }

  record(bytes, write) {
    if (!this.recorder) return;
    if (this.recordedBytes + bytes > this.maxRecordingBytes) {
      this.heldRecording = this.stopRecording();
      const minutes = Math.round(this.last_t_s / 60);
      this.onProblem(`The recording reached its size limit after ${minutes} minute${minutes === 1 ? '' : 's'} and was stopped there; guidance goes on.`);
      return;
    }
    try {
      write(this.recorder);
      this.recordedBytes += bytes;
      this.counts.recorded += 1;
    } catch (e) {
      // An input the recorder cannot serialise is also one the engine rejects (same serde
      // types); the engine reports it as a warning. Keep the first reason for the UI.
      if (!this.recordError) this.recordError = errorText(e);
    }
  }

  account(res) {
    // The engine answers null, or `{ code, message }` for an input it rejected (and warns about).
    if (res !== null && res !== undefined) this.counts.rejected += 1;
  }
}
