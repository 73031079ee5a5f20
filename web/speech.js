// Saying the engine's utterances: aloud (Web Speech or the native shell's synthesiser) and/or
// through aria-live regions for the user's own screen reader, never flooding either.
//
// The engine already rate-limits what it says; this module only makes sure the host never
// builds a backlog: at most one utterance is spoken and at most one waits. A newer utterance
// replaces the waiting one (a waiting warning or urgent one is only replaced by one at least as
// important), `interrupt` cuts off whatever is being said, and a waiting utterance older than
// STALE_S of session time when its turn comes is dropped, since guidance about where the user
// was is worse than none.
//
// Browsers (and WKWebView) block speechSynthesis until a user gesture. Until the first tap or key
// press the newest important utterance is held (not dropped) and spoken from inside that gesture
// — a user who taps "Start" must hear the first instruction — and `needsGesture` lets the UI
// say "Tap anywhere to turn on speech".
//
// A screen reader and our own speech talk over each other (DESIGN.md §4), so `setMode` routes
// guidance to aria-live regions instead ('screen-reader'), or to both. The live regions follow
// the same no-flood rules: an announcement replaces the waiting one and polite ones keep a
// minimum gap. See docs/voice.md.
//
// The voice is chosen by language (the engine's `en` / `zh`), never by name.

const LANG_TAGS = { en: 'en-US', zh: 'zh-CN' };
const PRIORITY = { info: 0, guidance: 1, warning: 2, urgent: 3 };
export const MODES = Object.freeze(['speech', 'screen-reader', 'both']);
/** A waiting utterance this much older (session seconds) than the playback clock is dropped. */
export const STALE_S = 2.5;
/**
 * An utterance held until the first gesture is still said if at most this old: the user who has
 * just tapped must hear where things stand, but not an instruction from long ago.
 */
export const HELD_STALE_S = 10;
/** Minimum time between two polite live-region announcements (a screen reader queues them). */
export const POLITE_GAP_MS = 2000;
/** If an utterance never reports `end` (some engines drop events), give up on it after this. */
const WATCHDOG_BASE_S = 4;
const WATCHDOG_PER_CHAR_S = 0.12;
const HISTORY_MAX = 200;
/** Events that carry user activation (HTML spec): touch only activates on pointerup/touchend. */
const GESTURE_EVENTS = ['pointerdown', 'pointerup', 'touchend', 'keydown', 'click'];

/** `en` -> `en-US`, `zh` -> `zh-CN`; any other tag is passed through. */
export function langTag(language) {
  return LANG_TAGS[language] ?? String(language || 'en');
}

export class Speaker {
  /**
   * @param {object} [opts]
   * @param {() => number} [opts.now_s] the session clock, for dropping stale utterances
   * @param {() => void} [opts.onChange] called whenever speaking / paused / enabled / mode /
   *   needsGesture flip and when the voice list loads (to update buttons and hints)
   * @param {'web' | 'live-region' | NativeSpeechBackend} [opts.backend] what speaks aloud:
   *   Web Speech (default), nothing (everything goes to the live regions), or the native shell
   * @param {'speech' | 'screen-reader' | 'both'} [opts.mode]
   * @param {LiveRegionAnnouncer | { polite: HTMLElement, assertive: HTMLElement }} [opts.announcer]
   *   the live regions for the screen-reader mode (required with backend 'live-region')
   * @param {Window} [opts.win] the window (tests pass a fake one)
   */
  constructor({ now_s = () => 0, onChange = () => {}, backend = 'web', mode = 'speech', announcer = null, win = globalThis.window } = {}) {
    this.win = win;
    this.now_s = now_s;
    this.onChange = onChange;
    this.voice = makeVoice(backend, win, () => this.onChange());
    /** The Web Speech synthesiser when that is the backend (kept for callers that read it). */
    this.synth = this.voice instanceof WebVoice ? this.voice.synth : null;
    this.announcer = announcer == null || announcer instanceof LiveRegionAnnouncer ? announcer : new LiveRegionAnnouncer({ ...announcer, now_s });
    if (backend === 'live-region' && !this.announcer) throw new TypeError("Speaker: backend 'live-region' needs an announcer");
    this.announcer?.subscribe((item) => {
      this.stats.announced += 1;
      this.record(item, 'live-region');
    });
    this.enabled = true;
    this.mode = 'speech';
    this.setModeQuietly(mode);
    this.unlocked = !this.voice?.needsGesture;
    this.paused = false;
    this.rate = 1;
    this.current = null; // { emitted, startedMs }
    this.pending = null; // { t_s, output }
    this.held = null; // the newest important utterance offered before the first gesture
    /** The last error a backend reported for an utterance (`synthesis-failed`, ...), else null. */
    this.lastError = null;
    this.stats = { spoken: 0, droppedStale: 0, replaced: 0, interrupted: 0, announced: 0, heldForGesture: 0, droppedLocked: 0, failed: 0, noVoice: 0 };
    /** What was said, newest last, at most HISTORY_MAX: `{ t_s, text, language, priority, via }`. */
    this.history = [];
    if (!this.unlocked && win) {
      this.unlockHandler = (e) => {
        // A touch's pointerdown carries no user activation; its pointerup / touchend will.
        if (e?.type === 'pointerdown' && e.pointerType !== 'mouse') return;
        this.unlock();
      };
      for (const type of GESTURE_EVENTS) win.addEventListener(type, this.unlockHandler, true);
    }
  }

  /** Something can speak aloud (false with no Web Speech, or with backend 'live-region'). */
  get available() {
    return this.voice !== null;
  }

  get speaking() {
    return this.current !== null;
  }

  /** Speech would be heard but waits for a tap or key press: show "Tap anywhere to turn on speech". */
  get needsGesture() {
    return !this.unlocked && this.enabled && this.voiceRouted;
  }

  /** Utterances go to the voice (a backend exists and the mode is not screen-reader only). */
  get voiceRouted() {
    return this.voice !== null && this.mode !== 'screen-reader';
  }

  /** Utterances go to the live regions (screen-reader or both; always when nothing speaks). */
  get regionRouted() {
    return this.announcer !== null && (this.mode !== 'speech' || this.voice === null);
  }

  /** The voice the web backend would use for `language` (null: none installed, or not web). */
  voiceFor(language) {
    return this.voice instanceof WebVoice ? pickVoice(this.voice.voices(), language) : null;
  }

  /** Turn speaking aloud on or off ("Speak utterances aloud"); the live regions are not affected. */
  setEnabled(on) {
    this.enabled = Boolean(on);
    if (!this.enabled) this.stopVoice();
    this.onChange();
  }

  /** 'speech' (aloud), 'screen-reader' (live regions only) or 'both'. */
  setMode(mode) {
    this.setModeQuietly(mode);
    // Our voice must not talk over the screen reader the user just switched to.
    if (!this.voiceRouted) this.stopVoice();
    if (!this.regionRouted) this.announcer?.cancel();
    this.onChange();
  }

  setModeQuietly(mode) {
    if (!MODES.includes(mode)) throw new RangeError(`Speaker: unknown mode ${JSON.stringify(mode)} (expected ${MODES.join(', ')})`);
    this.mode = mode;
  }

  /** The session's speech rate (`config.speech_rate`), clamped like the engine clamps it. */
  setRate(rate) {
    const r = Number(rate);
    this.rate = Number.isFinite(r) ? Math.min(4, Math.max(0.25, r)) : 1;
  }

  /**
   * Speech may start now (call it from a tap or key handler; the capture-phase listeners on the
   * window call it on the first one). The held utterance is spoken synchronously, inside the
   * gesture, which is what unlocks iOS.
   */
  unlock() {
    if (this.unlocked) return;
    this.unlocked = true;
    if (this.unlockHandler) for (const type of GESTURE_EVENTS) this.win.removeEventListener(type, this.unlockHandler, true);
    const h = this.held;
    this.held = null;
    if (h && this.enabled && this.voiceRouted && this.now_s() - h.t_s <= HELD_STALE_S) this.speakAloud(h, false);
    else {
      if (h) this.stats.droppedStale += 1;
      this.voice?.prime();
    }
    this.onChange();
  }

  /** Stop speaking and forget what was waiting (aloud and in the live regions). Speech stays enabled. */
  stop() {
    this.announcer?.cancel();
    this.stopVoice();
  }

  stopVoice() {
    this.pending = null;
    this.held = null;
    this.current = null;
    if (this.voice) {
      this.voice.cancel();
      if (this.paused) this.voice.resume();
    }
    this.paused = false;
    this.announcer?.resume();
    this.onChange();
  }

  /** Pause speech (the current utterance holds); new utterances wait, newest only. */
  pause() {
    if ((!this.voice && !this.announcer) || this.paused) return;
    this.paused = true;
    if (this.current && this.voice && !this.voice.pause()) {
      // A backend that cannot pause: stop it and say it again on resume.
      this.pending = this.pending ?? this.current.emitted;
      this.current = null;
      this.voice.cancel();
    }
    this.announcer?.pause();
    this.onChange();
  }

  resume() {
    if (!this.paused) return;
    this.unpause();
    if (!this.current) this.next();
    this.onChange();
  }

  unpause() {
    this.paused = false;
    this.voice?.resume();
    this.announcer?.resume();
  }

  togglePause() {
    if (this.paused) this.resume();
    else this.pause();
  }

  /**
   * Offer an utterance. `emitted`: `{ t_s, output }` with the engine's
   * `{ text, language, priority, interrupt }` as `output`. `force` (Repeat) says it now even
   * while paused.
   */
  speak(emitted, { force = false } = {}) {
    const u = emitted?.output;
    if (!u || typeof u.text !== 'string' || u.text === '') return;
    if (force && this.paused) this.unpause();
    if (this.regionRouted) this.announcer.announce({ text: u.text, language: u.language, priority: u.priority, t_s: emitted.t_s }, { force });
    if (this.voiceRouted && this.enabled) this.speakAloud(emitted, force);
  }

  speakAloud(emitted, force) {
    const u = emitted.output;
    if (!this.unlocked) {
      this.stats.heldForGesture += 1;
      if (this.held && rank(this.held) > rank(emitted)) {
        this.stats.droppedLocked += 1;
        return;
      }
      if (this.held) this.stats.droppedLocked += 1;
      const first = this.held === null;
      this.held = emitted;
      if (first) this.onChange();
      return;
    }
    if (force || (u.interrupt && !this.paused)) {
      if (!force && this.current) this.stats.interrupted += 1;
      this.pending = null;
      this.cutOff();
      this.start(emitted);
      return;
    }
    if (this.current || this.paused) {
      if (this.pending && rank(this.pending) > rank(emitted) && !u.interrupt) return; // keep the more important one
      if (this.pending) this.stats.replaced += 1;
      this.pending = emitted;
      return;
    }
    this.start(emitted);
  }

  /** Call every animation frame: recovers from speech engines that never fire `end`. */
  tick(nowMs) {
    const c = this.current;
    if (!c || this.paused) return;
    const limitMs = (1000 * (WATCHDOG_BASE_S + WATCHDOG_PER_CHAR_S * c.emitted.output.text.length)) / this.rate;
    if (nowMs - c.startedMs > limitMs && !this.voice.busy()) this.finished(c, null);
  }

  cutOff() {
    // Forget the current one first: a backend may report its cancellation synchronously.
    const busy = this.current !== null || this.voice.busy();
    this.current = null;
    if (busy) this.voice.cancel();
  }

  start(emitted) {
    const out = emitted.output;
    const entry = { emitted, startedMs: now() };
    this.current = entry;
    this.stats.spoken += 1;
    this.record({ t_s: emitted.t_s, text: out.text, language: out.language, priority: out.priority }, this.voice.via);
    const req = { text: out.text, language: out.language, lang: langTag(out.language), rate: this.rate, priority: out.priority ?? 'guidance', interrupt: Boolean(out.interrupt) };
    const { voiceFound } = this.voice.speak(req, (error) => this.finished(entry, error));
    if (voiceFound === false) this.stats.noVoice += 1;
    this.onChange();
  }

  finished(entry, error) {
    if (this.current !== entry) return; // cancelled earlier; its late event means nothing now
    this.current = null;
    if (error && error !== 'interrupted' && error !== 'canceled') {
      this.stats.failed += 1;
      this.lastError = error;
      // The browser did not count that gesture (a touch pointerdown, say): wait for a real one.
      if (error === 'not-allowed') this.relock(entry.emitted);
    }
    this.next();
    this.onChange();
  }

  relock(emitted) {
    this.unlocked = false;
    this.held = this.pending && rank(this.pending) >= rank(emitted) ? this.pending : emitted;
    this.pending = null;
    if (this.win && !this.unlockHandler) this.unlockHandler = () => this.unlock();
    if (this.win) for (const type of GESTURE_EVENTS) this.win.addEventListener(type, this.unlockHandler, true);
  }

  next() {
    if (this.paused || !this.pending || !this.unlocked) return;
    const p = this.pending;
    this.pending = null;
    if (this.now_s() - p.t_s > STALE_S && p.output.priority !== 'urgent') {
      this.stats.droppedStale += 1;
      return;
    }
    this.start(p);
  }

  record({ t_s, text, language, priority }, via) {
    this.history.push({ t_s, text, language, priority, via });
    if (this.history.length > HISTORY_MAX) this.history.splice(0, this.history.length - HISTORY_MAX);
  }
}

/**
 * The native shell's synthesiser (iOS: AVSpeechSynthesizer behind a WKWebView message handler).
 * @typedef {object} NativeSpeechBackend
 * @property {(req: { id: number, text: string, language: string, lang: string, rate: number,
 *   priority: string, interrupt: boolean }) => void} speak  say it; if something is being said,
 *   queue after it (the Speaker cancels first when it wants a cut-off). `rate` is on the Web
 *   Speech scale (1 = normal); the shell maps it to its own.
 * @property {() => void} stop  stop at once and forget anything queued
 * @property {(cb: (id: number, error?: string) => void) => void} onEnd  registered once; the shell
 *   calls `cb(id)` when utterance `id` finished, failed or was stopped
 * @property {() => void} [pause]  optional: pause mid-word (else pause stops and resume repeats)
 * @property {() => void} [resume]
 * @property {boolean} [needsGesture]  true if the shell also blocks speech before a gesture
 */

function makeVoice(backend, win, onVoices) {
  if (backend === 'live-region') return null;
  if (backend === 'web' || backend == null) {
    const synth = win && 'speechSynthesis' in win ? win.speechSynthesis : null;
    return synth && win.SpeechSynthesisUtterance ? new WebVoice(synth, win, onVoices) : null;
  }
  if (typeof backend === 'object' && ['speak', 'stop', 'onEnd'].every((m) => typeof backend[m] === 'function')) return new NativeVoice(backend);
  throw new TypeError("Speaker: backend must be 'web', 'live-region' or an object with speak(), stop() and onEnd()");
}

/** Web Speech behind the small interface the Speaker uses: speak/cancel/pause/resume/busy/prime. */
class WebVoice {
  constructor(synth, win, onVoices) {
    this.synth = synth;
    this.win = win;
    this.via = 'speech';
    this.needsGesture = true;
    // Voices load late (Chrome: an empty list until `voiceschanged`); each utterance picks its
    // voice when it starts, so a late zh voice is used from the next zh utterance on. The
    // notification lets the UI update a "no Chinese voice" note.
    const changed = () => onVoices();
    if (typeof synth.addEventListener === 'function') synth.addEventListener('voiceschanged', changed);
    else synth.onvoiceschanged = changed;
    this.voices(); // starts loading the list in Chrome
  }

  voices() {
    try {
      return Array.from(this.synth.getVoices() ?? []);
    } catch {
      return [];
    }
  }

  speak(req, done) {
    const u = new this.win.SpeechSynthesisUtterance(req.text);
    u.lang = req.lang;
    const voice = pickVoice(this.voices(), req.language);
    if (voice) u.voice = voice;
    u.rate = req.rate;
    let fired = false;
    const end = (ev) => {
      if (fired) return;
      fired = true;
      done(ev?.type === 'error' ? (ev.error ?? 'error') : null);
    };
    u.addEventListener('end', end);
    u.addEventListener('error', end);
    this.synth.speak(u);
    return { voiceFound: voice !== null };
  }

  cancel() {
    this.synth.cancel();
    if (this.synth.paused) this.synth.resume();
  }

  pause() {
    this.synth.pause();
    return true;
  }

  resume() {
    this.synth.resume();
  }

  busy() {
    return Boolean(this.synth.speaking || this.synth.pending);
  }

  /** An empty utterance from inside the first gesture: what unlocks speech on iOS. */
  prime() {
    const u = new this.win.SpeechSynthesisUtterance('');
    u.volume = 0;
    this.synth.speak(u);
  }
}

/** A NativeSpeechBackend adapted to the same interface; utterances are matched to `onEnd` by id. */
class NativeVoice {
  constructor(native) {
    this.native = native;
    this.via = 'native';
    this.needsGesture = native.needsGesture === true;
    this.nextId = 1;
    this.waiting = new Map();
    native.onEnd((id, error) => {
      const done = this.waiting.get(id);
      if (!done) return; // stopped earlier, or not ours
      this.waiting.delete(id);
      done(error ?? null);
    });
  }

  speak(req, done) {
    const id = this.nextId++;
    this.waiting.set(id, done);
    try {
      this.native.speak({ id, ...req });
    } catch (e) {
      // A broken bridge: count it as a failed utterance so the queue moves on.
      this.waiting.delete(id);
      queueMicrotask(() => done(String(e?.message ?? e)));
    }
    return { voiceFound: true };
  }

  cancel() {
    this.waiting.clear();
    this.native.stop();
  }

  pause() {
    if (typeof this.native.pause !== 'function') return false;
    this.native.pause();
    return true;
  }

  resume() {
    if (typeof this.native.resume === 'function') this.native.resume();
  }

  /** Unknown: the shell does not say; the watchdog then trusts its own clock. */
  busy() {
    return false;
  }

  prime() {}
}

/**
 * Writes announcements into two aria-live regions for the user's screen reader: polite (info,
 * guidance) and assertive (warning, urgent). Nothing queues: there is one waiting slot, a newer
 * announcement replaces it (a waiting warning/urgent one only by one as important), polite
 * announcements keep `minGapMs` after the previous write, and a waiting one that is more than
 * `staleS` of session time old when its turn comes is dropped (urgent ones never are).
 * Warning/urgent ones are written at once. Only one region holds text at a time; a fresh node is
 * written each time so repeated text is announced again.
 */
export class LiveRegionAnnouncer {
  /**
   * @param {{ polite: HTMLElement, assertive: HTMLElement, minGapMs?: number, staleS?: number,
   *   now_s?: () => number, now?: () => number }} opts `now_s`: the session clock (staleness);
   *   `now`: milliseconds (gaps; default performance.now)
   */
  constructor({ polite, assertive, minGapMs = POLITE_GAP_MS, staleS = STALE_S, now_s = () => 0, now: nowMs = now } = {}) {
    if (!polite || !assertive) throw new TypeError('LiveRegionAnnouncer needs { polite, assertive } elements');
    this.polite = polite;
    this.assertive = assertive;
    ensureLive(polite, 'polite');
    ensureLive(assertive, 'assertive');
    this.minGapMs = minGapMs;
    this.staleS = staleS;
    this.now_s = now_s;
    this.nowMs = nowMs;
    this.lastWriteMs = -Infinity;
    this.waiting = null;
    this.timer = null;
    this.paused = false;
    this.listeners = new Set();
    this.stats = { announced: 0, replaced: 0, droppedStale: 0 };
  }

  /** `item`: `{ text, language?, priority?, t_s? }`. `force` (Repeat): now, even while paused. */
  announce(item, { force = false } = {}) {
    if (!item || typeof item.text !== 'string' || item.text === '') return;
    if (force || (!this.paused && isAssertive(item))) {
      this.drop();
      this.write(item);
      return;
    }
    if (this.waiting && rankOf(this.waiting.priority) > rankOf(item.priority)) return;
    if (this.waiting) this.stats.replaced += 1;
    this.waiting = item;
    this.schedule();
  }

  /** The announcement waiting for its gap (or for resume), if any. */
  get pending() {
    return this.waiting;
  }

  pause() {
    this.paused = true;
    this.clearTimer();
  }

  resume() {
    if (!this.paused) return;
    this.paused = false;
    this.schedule();
  }

  /** Forget what waits; what was written stays (it is also the visible "now saying"). */
  cancel() {
    this.drop();
  }

  /** Empty both regions and forget what waits. */
  clear() {
    this.drop();
    this.polite.replaceChildren();
    this.assertive.replaceChildren();
  }

  /** `fn(item, { assertive })` after each write; returns the unsubscribe function. */
  subscribe(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  schedule() {
    this.clearTimer();
    if (this.paused || !this.waiting) return;
    const waitMs = this.lastWriteMs + this.minGapMs - this.nowMs();
    if (waitMs <= 0 || isAssertive(this.waiting)) this.flush();
    else this.timer = setTimeout(() => this.flush(), waitMs);
  }

  flush() {
    this.timer = null;
    const item = this.waiting;
    if (this.paused || !item) return;
    this.waiting = null;
    if (Number.isFinite(item.t_s) && this.now_s() - item.t_s > this.staleS && item.priority !== 'urgent') {
      this.stats.droppedStale += 1;
      return;
    }
    this.write(item);
  }

  write(item) {
    const assertive = isAssertive(item);
    const span = this.polite.ownerDocument.createElement('span');
    span.textContent = item.text;
    if (item.language) span.lang = item.language;
    (assertive ? this.polite : this.assertive).replaceChildren();
    (assertive ? this.assertive : this.polite).replaceChildren(span);
    this.lastWriteMs = this.nowMs();
    this.stats.announced += 1;
    for (const fn of this.listeners) fn(item, { assertive });
  }

  drop() {
    this.waiting = null;
    this.clearTimer();
  }

  clearTimer() {
    if (this.timer !== null) clearTimeout(this.timer);
    this.timer = null;
  }
}

function ensureLive(el, politeness) {
  if (!el.hasAttribute('aria-live')) el.setAttribute('aria-live', politeness);
  if (!el.hasAttribute('aria-atomic')) el.setAttribute('aria-atomic', 'true');
}

function isAssertive(item) {
  return item.priority === 'warning' || item.priority === 'urgent';
}

function rankOf(priority) {
  return PRIORITY[priority] ?? 0;
}

function rank(emitted) {
  return rankOf(emitted.output.priority);
}

function now() {
  return globalThis.performance?.now() ?? Date.now();
}

/** The best voice for a language code (`en`, `zh`): same primary subtag; then our region (en-US, zh-CN), local, default. */
export function pickVoice(voices, language) {
  const want = String(language || 'en').toLowerCase();
  const primary = (v) => String(v.lang || '').toLowerCase().replace('_', '-').split('-')[0];
  const matches = voices.filter((v) => primary(v) === want || (want === 'zh' && primary(v) === 'cmn'));
  if (matches.length === 0) return null;
  const tag = (LANG_TAGS[want] ?? want).toLowerCase();
  const score = (v) =>
    (String(v.lang || '').toLowerCase().replace('_', '-') === tag ? 4 : 0) + (v.localService ? 2 : 0) + (v.default ? 1 : 0);
  return matches.slice().sort((a, b) => score(b) - score(a))[0];
}
