// Earcons: short, quiet tones for what a tone says faster than words — the task's stage, a
// stop, an arrival, facing the asked direction — and a stereo tick toward the target.
//
// Gentle by construction: every burst is under 250 ms, the output gain is at most 0.25, bursts
// never overlap (a burst asked for while one plays starts after it, or is dropped if it would
// wait too long), and beacon ticks only sound in the gaps. The AudioContext is created on the
// first user gesture (browsers refuse to start audio before one), so nothing sounds before
// it. See docs/voice.md.

export const MAX_GAIN = 0.25;
export const MAX_BURST_S = 0.25;
/** Silence kept between two bursts, so they read as separate sounds. */
export const BURST_GAP_S = 0.06;
/** A burst that would have to wait longer than this for the previous one is dropped. */
export const MAX_WAIT_S = 0.4;
/** Beacon tick interval: fastest at or under BEACON_NEAR_M, slowest at or over BEACON_FAR_M. */
export const BEACON_MIN_INTERVAL_MS = 180;
export const BEACON_MAX_INTERVAL_MS = 1200;
export const BEACON_NEAR_M = 0.5;
export const BEACON_FAR_M = 6;
/** After an urgent utterance the beacon is quiet this long, so the warning is heard alone. */
export const URGENT_QUIET_MS = 3000;
const GESTURE_EVENTS = ['pointerdown', 'pointerup', 'touchend', 'keydown', 'click'];
const HISTORY_MAX = 100;

// A burst is a list of notes `{ f: Hz, at: s from the burst's start, dur: s, wave?, level? }`,
// played one after another (notes never overlap, so the peak is the output gain). Tones were
// chosen to be told apart by contour: rising = progress, falling/low = halt.
const note = (f, at, dur, wave = 'sine', level = 1) => ({ f, at, dur, wave, level });
export const BURSTS = Object.freeze({
  // Stages.
  idle: [note(392, 0, 0.09), note(330, 0.1, 0.1)], // G4 -> E4: settled
  searching: [note(440, 0, 0.07), note(440, 0.11, 0.07)], // two even A4s: looking
  walking: [note(523, 0, 0.08), note(659, 0.09, 0.1)], // C5 -> E5: on the way
  reaching: [note(659, 0, 0.06), note(784, 0.07, 0.06), note(988, 0.14, 0.07)], // E5 G5 B5: close
  paused: [note(220, 0, 0.18, 'triangle')], // a low A3: on hold
  done: [note(523, 0, 0.06), note(659, 0.065, 0.06), note(784, 0.13, 0.06), note(1047, 0.195, 0.045)], // rising C major chime
  // Utterance cues.
  stop: [note(196, 0, 0.07, 'triangle'), note(196, 0.12, 0.07, 'triangle')], // double low beep
  arrived: [note(784, 0, 0.08), note(1047, 0.09, 0.12)], // G5 -> C6 chime
  found: [note(587, 0, 0.07), note(880, 0.08, 0.09)], // D5 -> A5
  retry: [note(330, 0, 0.08, 'triangle'), note(294, 0.1, 0.1, 'triangle')], // falling: try again
  // Tutorial.
  aligned: [note(1319, 0, 0.12)], // a clear high E6
  progress: [note(880, 0, 0.04, 'sine', 0.6)], // a soft tick
});
/** Which stage a `stage_changed.to` plays. */
const STAGE_BURST = { idle: 'idle', searching: 'searching', walking: 'walking', reaching: 'reaching', paused: 'paused', done: 'done' };
/**
 * Utterance cue kinds that get a tone (the others are said well enough). `reached` has none: the
 * `stage_changed` to `done` that comes with it plays the chime.
 */
const CUE_BURST = { stop: 'stop', arrived: 'arrived', found: 'found', retry: 'retry' };
/** Engine `earcon` outputs (the tutorial's). */
const EARCON_BURST = { aligned: 'aligned', progress: 'progress', done: 'done' };

export class Earcons {
  /**
   * @param {object} [opts]
   * @param {boolean} [opts.enabled]
   * @param {number} [opts.volume] output gain, clamped to MAX_GAIN
   * @param {Window} [opts.win] whose gestures create the context
   * @param {() => BaseAudioContext} [opts.createContext] default: `new AudioContext()`; tests pass
   *   an OfflineAudioContext or a spy
   * @param {() => number} [opts.now] milliseconds, for the beacon's rate and the urgent quiet
   */
  constructor({ enabled = true, volume = 0.2, win = globalThis.window, createContext = null, now = defaultNow } = {}) {
    this.enabled = Boolean(enabled);
    this.volume = clampVolume(volume);
    this.win = win;
    this.createContext = createContext ?? (() => new (win.AudioContext ?? win.webkitAudioContext)());
    this.now = now;
    this.ctx = null;
    this.master = null;
    this.busyUntil_s = 0; // context time when the last scheduled burst ends
    this.lastTickMs = -Infinity;
    this.quietUntilMs = -Infinity;
    this.stats = { played: 0, ticks: 0, deferred: 0, dropped: 0, locked: 0, unknown: 0 };
    /** What was played, newest last: `{ name, at_s, freqs, pan }`. */
    this.history = [];
    this.unlockHandler = (e) => {
      // A touch's pointerdown carries no user activation (the context would stay suspended).
      if (e?.type === 'pointerdown' && e.pointerType !== 'mouse') return;
      this.unlock();
    };
    if (win && (win.AudioContext || win.webkitAudioContext || createContext)) {
      for (const type of GESTURE_EVENTS) win.addEventListener(type, this.unlockHandler, true);
    }
  }

  /** Audio can sound now (the context exists). */
  get ready() {
    return this.ctx !== null;
  }

  setEnabled(on) {
    this.enabled = Boolean(on);
  }

  setVolume(volume) {
    this.volume = clampVolume(volume);
    if (this.master) this.master.gain.value = this.volume;
  }

  /**
   * Create (or resume) the audio context. Call from a tap or key handler; the first gesture on
   * the window does it too.
   */
  unlock() {
    if (!this.ctx) {
      try {
        this.ctx = this.createContext();
      } catch {
        return false; // no Web Audio: earcons stay silent, the speech still says everything
      }
      this.master = this.ctx.createGain();
      this.master.gain.value = this.volume;
      this.master.connect(this.ctx.destination);
    }
    // The gesture listeners stay until the context really runs: a gesture the browser did not
    // count leaves it suspended, and the next one must try again.
    const running = () => {
      if (this.ctx?.state !== 'suspended' && this.win) for (const type of GESTURE_EVENTS) this.win.removeEventListener(type, this.unlockHandler, true);
    };
    if (this.ctx.state === 'suspended' && typeof this.ctx.resume === 'function') this.ctx.resume().then(running, () => {});
    else running();
    return true;
  }

  /** The engine's `stage_changed` (`from` unused: the tone says where the task is now). */
  stageChanged(_from, to) {
    return this.play(STAGE_BURST[to]);
  }

  /** An utterance's `cue.kind`; false when that cue has no tone. */
  cue(kind) {
    return this.play(CUE_BURST[kind]);
  }

  /** The user faces the asked direction (the clock-direction tutorial). */
  aligned() {
    return this.play('aligned');
  }

  /**
   * A tick toward the target; call it every frame. It sounds only when its interval (shorter as
   * the target nears) has passed, between bursts, and not just after an urgent utterance.
   * Panned by sin(bearing) (+ = right); an octave lower when the target is behind.
   * @param {{ bearing_deg: number, distance_m: number }} where body-relative, 0 = ahead
   */
  beacon({ bearing_deg, distance_m } = {}) {
    if (!this.enabled || !Number.isFinite(bearing_deg) || !Number.isFinite(distance_m)) return false;
    const nowMs = this.now();
    if (nowMs < this.quietUntilMs || nowMs - this.lastTickMs < beaconIntervalMs(distance_m)) return false;
    if (!this.ctx) {
      this.stats.locked += 1;
      return false;
    }
    const t = this.ctx.currentTime;
    if (t < this.busyUntil_s) return false; // a burst is playing: the tick would blur it
    const rad = (bearing_deg * Math.PI) / 180;
    const behind = Math.cos(rad) < 0;
    const pan = Math.max(-1, Math.min(1, Math.sin(rad)));
    this.lastTickMs = nowMs;
    this.render([note(behind ? 440 : 880, 0, 0.035, 'sine', 0.6)], t, pan);
    this.busyUntil_s = t + 0.035;
    this.stats.ticks += 1;
    this.remember('tick', t, [behind ? 440 : 880], pan);
    return true;
  }

  /**
   * Wire engine outputs in one call: one `{ t_s, output }` or a list. Plays stage tones, cue
   * tones and the tutorial's `earcon` outputs; an urgent utterance quiets the beacon.
   */
  handleOutput(emitted) {
    const list = Array.isArray(emitted) ? emitted : [emitted];
    for (const e of list) {
      const out = e?.output ?? e;
      switch (out?.type) {
        case 'stage_changed':
          this.stageChanged(out.from, out.to);
          break;
        case 'utterance':
          if (out.priority === 'urgent') this.quietUntilMs = this.now() + URGENT_QUIET_MS;
          if (out.cue?.kind) this.cue(out.cue.kind);
          break;
        case 'earcon':
          if (EARCON_BURST[out.kind]) this.play(EARCON_BURST[out.kind]);
          else this.stats.unknown += 1;
          break;
        default:
          break;
      }
    }
  }

  /** Play a named burst after any burst still sounding. Returns whether it was scheduled. */
  play(name) {
    const burst = name ? BURSTS[name] : null;
    if (!burst || !this.enabled) return false;
    if (!this.ctx) {
      this.stats.locked += 1; // before the first gesture: a late earcon would mean nothing
      return false;
    }
    const t = this.ctx.currentTime;
    const start = this.busyUntil_s > t ? this.busyUntil_s + BURST_GAP_S : t;
    if (start - t > MAX_WAIT_S) {
      this.stats.dropped += 1;
      return false;
    }
    if (start > t) this.stats.deferred += 1;
    this.render(burst, start, 0);
    this.busyUntil_s = start + burstLength(burst);
    this.stats.played += 1;
    this.remember(name, start, burst.map((n) => n.f), 0);
    return true;
  }

  render(burst, start, pan) {
    const ctx = this.ctx;
    let out = this.master;
    if (pan !== 0 && typeof ctx.createStereoPanner === 'function') {
      const panner = ctx.createStereoPanner();
      panner.pan.value = pan;
      panner.connect(this.master);
      out = panner;
    }
    for (const n of burst) {
      const t0 = start + n.at;
      const osc = ctx.createOscillator();
      osc.type = n.wave;
      osc.frequency.value = n.f;
      const env = ctx.createGain();
      // 5 ms attack and an exponential fall: no clicks, nothing sustained.
      env.gain.setValueAtTime(0, t0);
      env.gain.linearRampToValueAtTime(n.level, t0 + 0.005);
      env.gain.exponentialRampToValueAtTime(0.0001, t0 + n.dur);
      osc.connect(env);
      env.connect(out);
      osc.start(t0);
      osc.stop(t0 + n.dur + 0.005);
    }
  }

  remember(name, at_s, freqs, pan) {
    this.history.push({ name, at_s, freqs, pan });
    if (this.history.length > HISTORY_MAX) this.history.splice(0, this.history.length - HISTORY_MAX);
  }
}

/** Milliseconds between beacon ticks at `distance_m`: linear from near (fast) to far (slow), bounded. */
export function beaconIntervalMs(distance_m) {
  const f = (Math.min(BEACON_FAR_M, Math.max(BEACON_NEAR_M, distance_m)) - BEACON_NEAR_M) / (BEACON_FAR_M - BEACON_NEAR_M);
  return BEACON_MIN_INTERVAL_MS + f * (BEACON_MAX_INTERVAL_MS - BEACON_MIN_INTERVAL_MS);
}

/** Seconds from a burst's start to the end of its last note. */
export function burstLength(burst) {
  return Math.max(...burst.map((n) => n.at + n.dur + 0.005));
}

function clampVolume(v) {
  const x = Number(v);
  return Number.isFinite(x) ? Math.min(MAX_GAIN, Math.max(0, x)) : 0.2;
}

function defaultNow() {
  return globalThis.performance?.now() ?? Date.now();
}
