// The desktop "simulated walk" source: the engine's interactive simulator (`SimWalk` in the wasm
// package) renders what a chest-worn LiDAR phone would report while a person at the keyboard
// turns and walks the simulated body. Its inputs go to the live session exactly like a phone's,
// so guidance and the tutorial can be tried, recorded and replayed without a phone.
//
// Controls: Up walks forward, Left / Right turn, while held (on the guide and tutorial screens,
// outside text fields); the on-screen buttons do the same while pressed, and a click (or Enter /
// Space on a focused button) takes one step or turns one clock hour (30 degrees).
//
// Time: the simulator has its own session clock, advanced by wall time (at most MAX_STEP_S per
// tick, so a background tab resumes rather than rendering minutes at once). The live session
// uses this clock (`clock_s`), so the times it records are the simulator's.

/** A slow, careful walk (blindfolded adults walk about 0.84 m/s; with voice guidance about 0.55). */
export const WALK_M_S = 0.6;
/** About one clock hour (30 degrees) in half a second. */
export const TURN_RAD_S = Math.PI / 6 / 0.5;
const MAX_STEP_S = 0.5;
const PULSE_S = { walk: 0.9, left: 0.5, right: 0.5 };
const KEYS = { ArrowUp: 'walk', ArrowLeft: 'left', ArrowRight: 'right' };

/** Whether this build of the wasm package has the interactive simulator. */
export function simWalkAvailable(pkg) {
  return typeof pkg?.SimWalk === 'function';
}

export class SimWalkSource {
  /**
   * @param {object} o
   * @param {object} o.pkg the wasm package
   * @param {{frame: Function, input: Function}} o.session the live session to feed
   * @param {'L1'|'L2'} [o.room] @param {number} [o.target] 1..6 @param {number} [o.seed]
   * @param {number} [o.user_height_m]
   * @param {(message: string) => void} [o.onError] the simulator failed (it stops)
   */
  constructor({ pkg, session, room = 'L1', target = 1, seed = 1, user_height_m = 1.7, onError = () => {} }) {
    this.kind = 'simulator';
    this.pkg = pkg;
    this.session = session;
    this.options = { room, target, seed, user_height_m };
    this.label = `simulated walk (room ${room}, target ${target})`;
    this.onError = onError;
    this.walk = null;
    this.t_s = 0;
    this.lastWallMs = null;
    this.held = new Set();
    this.pulses = new Map(); // kind -> sim time it ends
    this.running = false;
    this.blocked = false;
  }

  /** Session seconds simulated so far (the live session's clock). */
  clock_s() {
    return this.t_s;
  }

  async start() {
    if (!simWalkAvailable(this.pkg)) throw new Error('the simulator is not in this build of the engine (pkg/ has no SimWalk)');
    this.walk = new this.pkg.SimWalk({ ...this.options });
    this.running = true;
    this.lastWallMs = null;
  }

  /** Where the recording says it came from. */
  description() {
    try {
      const meta = this.walk?.meta?.();
      if (meta?.description) return `Simulated walk: ${meta.description}`;
    } catch {
      // meta is only for the description
    }
    return `Simulated walk in room ${this.options.room}, target ${this.options.target}, seed ${this.options.seed}`;
  }

  stop() {
    this.running = false;
    this.held.clear();
    this.pulses.clear();
    try {
      this.walk?.free?.();
    } catch {
      // already freed
    }
    this.walk = null;
  }

  /** Advance by wall time and feed what the phone would have sensed; call every frame / timer tick. */
  tick(nowMs) {
    if (!this.running || !this.walk) return;
    if (this.lastWallMs === null) {
      this.lastWallMs = nowMs;
      return;
    }
    const dt_s = Math.min(MAX_STEP_S, Math.max(0, (nowMs - this.lastWallMs) / 1000));
    this.lastWallMs = nowMs;
    if (dt_s <= 0) return;
    let inputs;
    try {
      inputs = this.walk.step(dt_s, this.controls());
    } catch (e) {
      this.fail(e);
      return;
    }
    this.t_s += dt_s;
    for (const [kind, end] of this.pulses) if (end <= this.t_s) this.pulses.delete(kind);
    for (const item of inputs ?? []) {
      this.t_s = Math.max(this.t_s, item.t_s);
      if (item.input?.type === 'frame') this.session.frame(item.t_s, item.input, item.depth_m ?? null, item.confidence ?? null);
      else this.session.input(item.t_s, item.input);
    }
  }

  /** The body's motion now, from held keys, held buttons and pulses. */
  controls() {
    const on = (k) => this.held.has(k) || this.pulses.has(k);
    const turn = (on('left') ? 1 : 0) - (on('right') ? 1 : 0); // positive turns left, like the body yaw
    return { turn_rad_s: turn * TURN_RAD_S, walk_m_s: on('walk') ? WALK_M_S : 0 };
  }

  hold(kind) {
    this.held.add(kind);
  }

  release(kind) {
    this.held.delete(kind);
  }

  /** One step forward, or a turn of one clock hour. */
  pulse(kind) {
    this.pulses.set(kind, this.t_s + PULSE_S[kind]);
  }

  /** Where the simulated person really is: `{ position_m, yaw_rad, ... }`, or null. */
  truth() {
    try {
      return this.walk?.truth?.() ?? null;
    } catch {
      return null;
    }
  }

  /** The simulator can play the vision LLM (from what its detector saw): answers come with later steps. */
  get answersLlm() {
    return typeof this.walk?.answer === 'function';
  }

  answerLlm(t_s, request) {
    try {
      this.walk.answer(t_s, request);
    } catch (e) {
      this.fail(e);
    }
  }

  fail(e) {
    const message = e instanceof Error ? e.message : String(e);
    this.stop();
    this.onError(`The simulator stopped: ${message}.`);
  }
}

/**
 * Wire the on-screen buttons (`[data-sim]` = walk / left / right) and the arrow keys to whatever
 * `current()` returns (the running simulator or null). `active()`: whether the keys apply now
 * (the guide or tutorial screen is shown).
 */
export function bindSimControls(root, { current, active, doc = document }) {
  for (const button of root.querySelectorAll('[data-sim]')) {
    const kind = button.dataset.sim;
    let heldSinceMs = null;
    const release = () => {
      if (heldSinceMs === null) return;
      const heldMs = performance.now() - heldSinceMs;
      heldSinceMs = null;
      const sim = current();
      sim?.release(kind);
      if (heldMs < 250) sim?.pulse(kind); // a tap is one step or one clock hour
    };
    button.addEventListener('pointerdown', (e) => {
      if (e.button !== 0) return;
      heldSinceMs = performance.now();
      current()?.hold(kind);
    });
    for (const type of ['pointerup', 'pointercancel', 'pointerleave', 'blur']) button.addEventListener(type, release);
    button.addEventListener('click', (e) => {
      if (e.detail === 0) current()?.pulse(kind); // keyboard activation (Enter / Space)
    });
    button.addEventListener('contextmenu', (e) => e.preventDefault()); // a long touch must not open a menu
  }
  // Form fields and the scrolling transcript keep their own arrow keys.
  const inField = (t) => t instanceof Element && t.closest('input, select, textarea, .log, [contenteditable]:not([contenteditable="false"])');
  const keySinceMs = new Map(); // kind -> when its key went down (key repeat sends more keydowns)
  doc.addEventListener('keydown', (e) => {
    const kind = KEYS[e.key];
    if (!kind || e.altKey || e.ctrlKey || e.metaKey || !active() || inField(e.target)) return;
    const sim = current();
    if (!sim) return;
    e.preventDefault();
    if (!keySinceMs.has(kind)) keySinceMs.set(kind, performance.now());
    sim.hold(kind);
  });
  doc.addEventListener('keyup', (e) => {
    const kind = KEYS[e.key];
    if (!kind || !keySinceMs.has(kind)) return;
    const heldMs = performance.now() - keySinceMs.get(kind);
    keySinceMs.delete(kind);
    const sim = current();
    sim?.release(kind);
    if (heldMs < 250) sim?.pulse(kind); // a tap is one step or one clock hour
  });
  // Keys released while the window had no focus never send keyup.
  doc.defaultView?.addEventListener('blur', () => {
    const sim = current();
    for (const kind of keySinceMs.keys()) sim?.release(kind);
    keySinceMs.clear();
  });
}
