// Voice commands in: the browser's SpeechRecognition where it really works, the native shell's
// recogniser (iOS: SFSpeechRecognizer) in a WKWebView, and a typed fallback everywhere.
//
// The text is not parsed here: it goes to the engine as a `user_command` (docs/inputs.md
// "Commands understood"), which understands English and Mandarin. Only final results become
// commands; interim ones are shown, never sent, so a half-heard "stop the..." cannot act.
//
// SpeechRecognition existing proves nothing (headless Chromium has it and refuses every start;
// WKWebView may expose it and fail), so `probe()` starts a recogniser and watches what happens.
// See docs/voice.md.

import { langTag } from './speech.js';

/** Errors that mean recognition cannot work here (until the user changes a setting). */
export const UNAVAILABLE_ERRORS = Object.freeze(['not-allowed', 'service-not-allowed', 'network', 'audio-capture', 'language-not-supported']);
/** Errors that, once recognition has worked, only end this attempt. */
export const TRANSIENT_ERRORS = Object.freeze(['network']);
/** A recogniser that has not reported `start` by then is treated as unavailable. */
export const PROBE_TIMEOUT_MS = 3000;
/**
 * After `start`, how long the probe waits for a failure before calling it working: Chromium
 * reports `start` and then `audio-capture` or `network` a few hundred milliseconds later.
 */
export const PROBE_SETTLE_MS = 800;
/**
 * A push-to-talk press shorter than this is a tap, not a hold: listening goes on until one phrase
 * is heard (or the next press). VoiceOver's double-tap is such a press: its pointer goes down and
 * up at once, and a blind user must still be able to talk.
 */
export const TAP_MS = 350;

/** A page inside a WKWebView (the iOS shell): `window.webkit.messageHandlers` exists there. */
export function isWKWebView(win) {
  return Boolean(win?.webkit?.messageHandlers);
}

/** The browser's recogniser constructor, if any. */
function recognitionClass(win) {
  return win?.SpeechRecognition ?? win?.webkitSpeechRecognition ?? null;
}

export class VoiceInput {
  /**
   * @param {object} opts
   * @param {'en' | 'zh'} [opts.language]
   * @param {(text: string, source: 'voice') => void} [opts.onCommand] a final result: send it as
   *   `{ type: 'user_command', text, source }`
   * @param {(state: 'probing' | 'ready' | 'listening' | 'unavailable', message?: string) => void} [opts.onState]
   * @param {(text: string) => void} [opts.onInterim] what is being heard, not yet final (show it)
   * @param {Window} [opts.win]
   * @param {{ startRecognition: (lang: string) => void, stopRecognition: () => void,
   *   probe?: () => Promise<{ available: boolean, reason?: string }> } | null} [opts.native]
   *   the shell's recogniser; it reports back through handleNativeResult / handleNativeError /
   *   handleNativeEnd
   * @param {number} [opts.probeTimeoutMs]
   * @param {number} [opts.settleMs]
   */
  constructor({ language = 'en', onCommand = () => {}, onState = () => {}, onInterim = () => {}, win = globalThis.window, native = null, probeTimeoutMs = PROBE_TIMEOUT_MS, settleMs = PROBE_SETTLE_MS } = {}) {
    this.language = language;
    this.onCommand = onCommand;
    this.onState = onState;
    this.onInterim = onInterim;
    this.win = win;
    this.native = native;
    this.probeTimeoutMs = probeTimeoutMs;
    this.settleMs = settleMs;
    /** 'unknown' (not probed) | 'probing' | 'ready' | 'listening' | 'unavailable'. */
    this.state = 'unknown';
    /** Which recogniser: 'web' | 'native' | null (none chosen yet, or none works). */
    this.via = null;
    /** Why recognition is unavailable (an error code such as `not-allowed`), else null. */
    this.reason = null;
    this.interim = '';
    this.rec = null;
    this.probing = null;
    /** Stop after the next final result (a tapped, not held, push-to-talk). */
    this.oneShot = false;
    this.listeners = new Set();
    this.stats = { commands: 0, interim: 0, errors: 0 };
  }

  get available() {
    return this.state === 'ready' || this.state === 'listening';
  }

  get listening() {
    return this.state === 'listening';
  }

  /** `en` / `zh`; takes effect at the next listen. */
  setLanguage(language) {
    this.language = language;
  }

  /** `fn(state, message)` on every state change, besides `onState`; returns the unsubscribe function. */
  subscribe(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  /**
   * Find out whether voice input works here: `{ available, via, reason }`. Starting a browser
   * recogniser may ask for the microphone, so call this from the user's action (a first press of
   * the talk button) or where a permission prompt is expected.
   */
  probe() {
    if (!this.probing) {
      this.probing = this.runProbe().finally(() => {
        this.probing = null;
      });
    }
    return this.probing;
  }

  async runProbe() {
    this.setState('probing');
    const web = recognitionClass(this.win);
    let result;
    if (isWKWebView(this.win)) {
      // DESIGN.md §4: SpeechRecognition in a WKWebView is treated as unavailable.
      result = this.native ? await this.probeNative() : { available: false, via: null, reason: 'wkwebview-without-native-recogniser' };
    } else if (web) {
      result = await this.probeWeb(web);
      if (!result.available && this.native) result = await this.probeNative();
    } else {
      result = this.native ? await this.probeNative() : { available: false, via: null, reason: 'not-supported' };
    }
    this.via = result.available ? result.via : null;
    this.reason = result.available ? null : result.reason;
    this.setState(result.available ? 'ready' : 'unavailable', this.reason ?? undefined);
    return { available: result.available, via: this.via, reason: this.reason };
  }

  async probeNative() {
    if (typeof this.native.probe !== 'function') return { available: true, via: 'native' };
    try {
      const r = await this.native.probe();
      return r?.available ? { available: true, via: 'native' } : { available: false, via: null, reason: r?.reason ?? 'native-unavailable' };
    } catch (e) {
      return { available: false, via: null, reason: `native-probe-failed: ${e?.message ?? e}` };
    }
  }

  probeWeb(Ctor) {
    return new Promise((resolve) => {
      let rec = null;
      let started = false;
      let done = false;
      let timeout = null;
      let settle = null;
      const finish = (available, reason) => {
        if (done) return;
        done = true;
        clearTimeout(timeout);
        clearTimeout(settle);
        if (rec) {
          detach(rec);
          try {
            rec.abort();
          } catch {
            // Already stopped: nothing to release.
          }
        }
        resolve(available ? { available: true, via: 'web' } : { available: false, via: null, reason });
      };
      try {
        rec = new Ctor();
      } catch (e) {
        finish(false, `constructor-threw: ${e?.message ?? e}`);
        return;
      }
      rec.lang = langTag(this.language);
      rec.continuous = false;
      rec.interimResults = false;
      rec.maxAlternatives = 1;
      rec.onstart = () => {
        started = true;
        settle = setTimeout(() => finish(true), this.settleMs);
      };
      rec.onerror = (e) => {
        const code = e?.error || 'error';
        if (UNAVAILABLE_ERRORS.includes(code)) finish(false, code);
        else if (started) finish(true); // `no-speech`, `aborted`: it listened, so it works
        else finish(false, code);
      };
      rec.onend = () => (started ? finish(true) : finish(false, 'ended-before-start'));
      timeout = setTimeout(() => finish(false, 'start-timeout'), this.probeTimeoutMs);
      try {
        rec.start();
      } catch (e) {
        finish(false, `start-threw: ${e?.name ?? ''} ${e?.message ?? e}`.trim());
      }
    });
  }

  /**
   * Start listening (push-to-talk pressed). `continuous`: keep listening until stop() (hold to
   * talk); otherwise the recogniser stops after one phrase. Returns false if nothing can listen.
   * Works without probe(): the first listen then finds out.
   */
  listen({ continuous = false } = {}) {
    if (this.state === 'listening') return true;
    if (this.state === 'unavailable') return false;
    const via = this.via ?? this.chooseUntried();
    if (!via) {
      this.markUnavailable('not-supported');
      return false;
    }
    this.via = via;
    this.interim = '';
    this.oneShot = false;
    if (via === 'native') {
      try {
        this.native.startRecognition(langTag(this.language));
      } catch (e) {
        // The shell's bridge is not connected (yet): this press fails, the next one tries again.
        this.setState(this.state === 'unknown' ? 'ready' : this.state, `native-start-failed: ${e?.message ?? e}`);
        return false;
      }
      this.setState('listening');
      return true;
    }
    return this.listenWeb(continuous);
  }

  chooseUntried() {
    if (isWKWebView(this.win)) return this.native ? 'native' : null;
    if (recognitionClass(this.win)) return 'web';
    return this.native ? 'native' : null;
  }

  listenWeb(continuous) {
    const Ctor = recognitionClass(this.win);
    let rec;
    try {
      rec = new Ctor();
    } catch (e) {
      this.markUnavailable(`constructor-threw: ${e?.message ?? e}`);
      return false;
    }
    rec.lang = langTag(this.language);
    rec.continuous = continuous;
    rec.interimResults = true;
    rec.maxAlternatives = 1;
    const handledFinal = new Set();
    rec.onresult = (e) => {
      let interim = '';
      for (let i = e.resultIndex ?? 0; i < e.results.length; i += 1) {
        const r = e.results[i];
        const text = String(r?.[0]?.transcript ?? '');
        if (!r?.isFinal) interim += text;
        else if (!handledFinal.has(i)) {
          handledFinal.add(i);
          this.command(text);
        }
      }
      this.showInterim(interim);
    };
    rec.onerror = (e) => this.handleError(e?.error || 'error', e?.message);
    rec.onend = () => {
      if (this.rec !== rec) return;
      this.rec = null;
      this.endListening();
    };
    this.rec = rec;
    try {
      rec.start();
    } catch (e) {
      this.rec = null;
      this.markUnavailable(`start-threw: ${e?.name ?? ''} ${e?.message ?? e}`.trim());
      return false;
    }
    this.setState('listening');
    return true;
  }

  /** Push-to-talk released: stop listening; what was said still arrives as a final result. */
  stop() {
    if (this.state !== 'listening') return;
    if (this.via === 'native') {
      this.callNativeStop();
      this.endListening();
    } else this.rec?.stop();
  }

  /** Cancel: stop listening and drop what was heard. */
  abort() {
    if (this.state !== 'listening') return;
    if (this.via === 'native') this.callNativeStop();
    else if (this.rec) {
      const rec = this.rec;
      this.rec = null;
      detach(rec);
      rec.abort();
    }
    this.endListening();
  }

  toggle({ continuous = false } = {}) {
    if (this.listening) this.stop();
    else this.listen({ continuous });
  }

  /** The shell's recogniser heard something. Only `final` results become commands. */
  handleNativeResult({ text, final = false } = {}) {
    if (final) this.command(String(text ?? ''));
    else this.showInterim(String(text ?? ''));
  }

  /** The shell's recogniser failed: `{ error }` uses the Web Speech codes (`not-allowed`, ...). */
  handleNativeError({ error = 'error', message } = {}) {
    this.handleError(error, message);
    if (this.state === 'listening') this.endListening();
  }

  /** The shell's recogniser stopped by itself (end of phrase, time limit). */
  handleNativeEnd() {
    if (this.state === 'listening') this.endListening();
  }

  callNativeStop() {
    try {
      this.native.stopRecognition();
    } catch {
      // The bridge is gone; there is nothing left to stop.
    }
  }

  handleError(code, message) {
    this.stats.errors += 1;
    // Losing the speech service for a moment (no network, the host's recogniser busy) is not
    // losing voice input for the rest of the visit: the next press tries again.
    if (TRANSIENT_ERRORS.includes(code) && this.available) {
      if (this.rec) {
        detach(this.rec);
        this.rec = null;
      }
      this.setState('ready', describeError(code, message));
      return;
    }
    if (UNAVAILABLE_ERRORS.includes(code)) {
      if (this.rec) {
        detach(this.rec);
        this.rec = null;
      }
      this.markUnavailable(code);
      return;
    }
    // `no-speech`, `nomatch`, `aborted`: this attempt heard nothing; recognition still works.
    if (code !== 'aborted') this.setState(this.state, describeError(code, message));
  }

  command(text) {
    const t = text.trim();
    this.showInterim('');
    if (!t) return;
    this.stats.commands += 1;
    this.onCommand(t, 'voice');
    if (this.oneShot) this.stop();
  }

  showInterim(text) {
    const t = text.trim();
    if (t === this.interim) return;
    this.interim = t;
    if (t) this.stats.interim += 1;
    this.onInterim(t);
  }

  endListening() {
    this.showInterim('');
    if (this.state === 'listening') this.setState('ready');
  }

  markUnavailable(reason) {
    this.reason = reason;
    this.via = null;
    this.setState('unavailable', reason);
  }

  setState(state, message) {
    this.state = state;
    this.onState(state, message);
    for (const fn of this.listeners) fn(state, message);
  }

  /**
   * Wire a push-to-talk button. `hold` (default): listen while the pointer is held; a shorter
   * press (TAP_MS) listens for one phrase, and a press while listening stops. A click from the
   * keyboard or a switch (no pointer: `detail` 0) toggles, as does every click with
   * `hold: false`. The button's `aria-pressed` follows the listening state. Returns the unbind
   * function.
   */
  bindPushToTalk(button, { hold = true } = {}) {
    let downAt = null; // when the press that started listening began
    const down = (e) => {
      if (!hold || e.button !== 0) return;
      if (this.listening) {
        downAt = null;
        this.stop();
        return;
      }
      button.setPointerCapture?.(e.pointerId);
      downAt = this.listen({ continuous: true }) ? e.timeStamp : null;
    };
    const up = (e) => {
      if (!hold || downAt === null) return;
      const tapped = e.timeStamp - downAt < TAP_MS;
      downAt = null;
      if (tapped) this.oneShot = true;
      else this.stop();
    };
    const click = (e) => {
      // detail 0: keyboard, switch access or a screen reader's activation: toggle.
      if (hold && e.detail !== 0) return;
      this.toggle();
    };
    const pressed = (state) => button.setAttribute('aria-pressed', state === 'listening' ? 'true' : 'false');
    pressed(this.state);
    button.addEventListener('pointerdown', down);
    button.addEventListener('pointerup', up);
    button.addEventListener('pointercancel', up);
    button.addEventListener('click', click);
    const unsubscribe = this.subscribe(pressed);
    return () => {
      button.removeEventListener('pointerdown', down);
      button.removeEventListener('pointerup', up);
      button.removeEventListener('pointercancel', up);
      button.removeEventListener('click', click);
      unsubscribe();
    };
  }
}

function detach(rec) {
  rec.onstart = null;
  rec.onresult = null;
  rec.onerror = null;
  rec.onend = null;
}

function describeError(code, message) {
  const text = { 'no-speech': 'nothing was heard', nomatch: 'not understood' }[code] ?? code;
  return message ? `${text}: ${message}` : text;
}

/**
 * The typed fallback: submitting `form` sends the text of `input` as a command (source
 * 'typed') and empties the field. Returns the unbind function.
 */
export function bindTypedCommand(form, input, onCommand) {
  const submit = (e) => {
    e.preventDefault();
    const text = input.value.trim();
    if (!text) return;
    onCommand(text, 'typed');
    input.value = '';
  };
  form.addEventListener('submit', submit);
  return () => form.removeEventListener('submit', submit);
}
