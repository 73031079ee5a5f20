// The live guidance screens (#guide and #tutorial): one large Start / Stop button, push-to-talk,
// typed commands, speech controls, "Now saying", a short status, the simulated walk's controls
// on a desktop, the recording offer and the transcript. All guidance is the engine's: this
// module starts a live session on the best sensor source, carries the user's words and settings
// to the engine and its outputs to speech, the live regions, earcons and the LLM broker.
//
// Sources, best first: a recording played as live sensors (`?live=<path>`, for development and
// tests), the iOS host (web/ios-bridge.js), WebXR immersive AR (web/webxr.js), the simulated walk
// (web/sim-walk.js, desktop). With none, a session still runs without sensors so commands get
// answers, and the screen says why there are no sensors. The helper modules are loaded when a
// live screen is first shown, each on its own: one that is missing or throws only takes its own
// feature away, and the screen says so.

import { createLlmBroker } from './llm.js';
import { llmReady } from './llm-settings.js';
import { LiveSession } from './live.js';
import { human, OutputPanel } from './outputs.js';
import { RecordingOffer, RecordingSource, recordingName } from './recording.js';
import { engineConfig, settingsInput, ENGINE_FIELDS } from './settings.js';
import { bindSimControls, SimWalkSource, simWalkAvailable } from './sim-walk.js';
import * as speech from './speech.js';

export const TUTORIAL_COMMAND = 'start the tutorial';
const MAX_KEPT_OUTPUTS = 5000;
const SNAPSHOT_INTERVAL_MS = 250;
const LOOP_INTERVAL_MS = 100;
/** Bound on timers fired in one catch-up (each firing clears or moves its deadline). */
/** The source in a recording's file name. */
const RECORDING_TAGS = { ios: 'iphone', webxr: 'webxr', simulator: 'sim', recording: 'replayed', none: 'commands' };
const SOURCE_NAMES = { ios: 'the phone (iOS app)', webxr: 'the phone camera (WebXR)', simulator: 'the simulated walk', recording: 'a recording', none: 'no sensors' };

function errorText(e) {
  return e instanceof Error ? e.message : String(e);
}

/**
 * Speech through the iOS host's synthesiser (which queues and interrupts by itself, and hands
 * over to VoiceOver when it runs), with the Speaker's controls: pause holds new speech, the
 * mode routes to the live regions too.
 */
class NativeSpeech {
  constructor(bridge, announcer) {
    this.bridge = bridge;
    this.announcer = announcer;
    this.available = true;
    this.enabled = true;
    this.paused = false;
    this.mode = 'speech';
    this.rate = 1;
    this.speaking = false;
    this.needsGesture = false;
    /** VoiceOver runs: the host says everything through it, so the live regions stay empty (no double reading). */
    this.voiceOver = false;
    this.stats = { spoken: 0, failed: 0 };
  }

  speak(emitted, { force = false } = {}) {
    const u = emitted.output;
    if (force) this.paused = false;
    if (this.announcer && this.mode !== 'speech' && !this.voiceOver) this.announcer.announce({ text: u.text, language: u.language, priority: u.priority, t_s: emitted.t_s }, { force });
    // With VoiceOver running the host reads `speak` through VoiceOver itself, so it is the only
    // path left in screen-reader mode (the live regions are kept empty then).
    const routed = this.mode !== 'screen-reader' || this.voiceOver;
    if (!this.enabled || !routed || this.paused) return;
    try {
      this.bridge.speak({ text: u.text, language: u.language, rate: this.rate, priority: u.priority, interrupt: force || u.interrupt === true });
      this.stats.spoken += 1;
    } catch {
      this.stats.failed += 1; // the bridge reports its own failures through onError
    }
  }

  stop() {
    this.announcer?.cancel();
    this.bridge.stopSpeaking();
    this.paused = false;
  }

  /** The host's synthesiser cannot hold a word: pausing stops it, and new speech waits for resume. */
  pause() {
    this.paused = true;
    this.bridge.stopSpeaking();
  }

  resume() {
    this.paused = false;
  }

  togglePause() {
    if (this.paused) this.resume();
    else this.pause();
  }

  setEnabled(on) {
    this.enabled = on;
    if (!on) this.bridge.stopSpeaking();
  }

  setMode(mode) {
    this.mode = mode;
    if (mode === 'screen-reader') this.bridge.stopSpeaking();
  }

  setRate(rate) {
    this.rate = rate;
  }

  tick() {}
}

/** `en-US` -> `en`: the iOS bridge takes the engine's language codes. */
const engineLanguage = (tag) => (String(tag).toLowerCase().startsWith('zh') ? 'zh' : 'en');

/**
 * A source's error, whatever its shape — a sentence and maybe `{ fatal }` (WebXR), an object
 * `{ code, message, fatal }` (the iOS bridge), an Error — as `{ message, fatal }`.
 */
function sourceError(e, detail) {
  if (typeof e === 'string') return { message: e, fatal: detail?.fatal !== false };
  if (e instanceof Error) return { message: e.message, fatal: true };
  return { message: String(e?.message ?? e), fatal: e?.fatal !== false };
}

/** Import an optional module; `{ module, error }` (error: a sentence) and never a throw. */
async function optional(path) {
  try {
    return { module: await import(path), error: null };
  } catch (e) {
    return { module: null, error: errorText(e) };
  }
}

export class LiveController {
  /**
   * @param {object} o
   * @param {object} o.pkg the wasm package
   * @param {import('./settings.js').SettingsStore} o.settings
   * @param {{ settings(): object }} o.llm the vision-LLM settings form's handle
   * @param {{ set(key: string, message: string): void, clear(key: string): void }} o.alerts
   * @param {{ current: string|null, go(name: string): void }} o.router
   * @param {(bytes: Uint8Array, name: string) => void} o.openInPlayer
   */
  constructor({ pkg, settings, llm, alerts, router, openInPlayer, doc = document, win = window }) {
    this.pkg = pkg;
    this.settings = settings;
    this.llm = llm;
    this.alerts = alerts;
    this.router = router;
    this.doc = doc;
    this.win = win;
    const $ = (id) => doc.getElementById(id);
    this.els = {
      guideStart: $('guide-start'),
      tutorialStart: $('tutorial-start'),
      guideState: $('guide-state'),
      tutorialState: $('tutorial-state'),
      panel: $('live-panel'),
      talk: $('talk'),
      talkNote: $('talk-note'),
      commandForm: $('command-form'),
      commandText: $('command-text'),
      repeat: $('live-repeat'),
      speechPause: $('live-speech-pause'),
      speechStop: $('live-speech-stop'),
      saying: $('live-saying'),
      urgent: $('live-urgent'),
      announcePolite: $('live-announce-polite'),
      announceAssertive: $('live-announce-assertive'),
      speechHint: $('speech-hint'),
      log: $('live-log'),
      stage: $('live-stage'),
      tracking: $('live-tracking'),
      source: $('live-source'),
      object: $('live-object'),
      warnings: $('live-warnings'),
      simPanel: $('sim-panel'),
      simTruth: $('sim-truth'),
      recording: $('recording'),
      overlay: $('main'),
    };
    this.session = null;
    this.source = null;
    this.bridge = null;
    this.mode = 'guide'; // or 'tutorial': which screen's button shows Stop
    this.starting = null; // the start in progress (a promise)
    this.pendingCommands = [];
    this.outputs = [];
    this.settingsSent = [];
    this.batch = [];
    this.lastSnapshotMs = -Infinity;
    this.lastRecording = null;
    this.helpers = null; // the optional modules, once loaded
    this.sourceKind = null;
    this.sourceReason = '';
    this.liveBytes = null;
    this.voice = null;
    this.voiceState = 'unavailable';
    this.earcons = null;
    this.broker = null;
    this.llmEnabledSent = null;
    this.seed = 0;

    const now_s = () => this.session?.now_s() ?? 0;
    // The screen reader's regions, fed by the speaker in the screen-reader and both modes; the
    // visible "Now saying" is the panel's (not live, so nothing is announced twice).
    this.announcer = typeof speech.LiveRegionAnnouncer === 'function' ? new speech.LiveRegionAnnouncer({ polite: this.els.announcePolite, assertive: this.els.announceAssertive, now_s }) : null;
    this.speaker = new speech.Speaker({ now_s, onChange: () => this.updateSpeechControls(), mode: settings.get().speech_mode, announcer: this.announcer });
    this.speech = this.speaker;
    this.panel = new OutputPanel({ log: this.els.log, polite: this.els.saying, assertive: this.els.urgent, speaker: { speak: (e, o) => this.speech.speak(e, o) } });
    this.offer = new RecordingOffer(this.els.recording, {
      onOpenInPlayer: (bytes, name) => openInPlayer(bytes, name),
      saveOnPhone: null,
    });
  }

  // ---- setup ---------------------------------------------------------------------------------

  start() {
    const e = this.els;
    e.guideStart.addEventListener('click', () => this.toggle('guide'));
    e.tutorialStart.addEventListener('click', () => this.toggle('tutorial'));
    e.repeat.addEventListener('click', () => this.panel.repeat());
    e.speechPause.addEventListener('click', () => this.speech.togglePause());
    e.speechStop.addEventListener('click', () => this.speech.stop());
    this.bindTalkButton();
    bindSimControls(e.simPanel, {
      current: () => (this.source instanceof SimWalkSource && this.source.running ? this.source : null),
      active: () => this.isShown(),
      doc: this.doc,
    });
    this.settings.subscribe((s, changed) => this.settingsChanged(s, changed));
    this.applySettings(this.settings.get());
    this.updateButtons();
    this.updateSpeechControls();
    // The engine's timers must fire without animation frames too (a background tab, a locked
    // screen where the host keeps running): a timer as well as requestAnimationFrame.
    const loop = (t) => {
      this.tick(t);
      this.win.requestAnimationFrame(loop);
    };
    this.win.requestAnimationFrame(loop);
    this.win.setInterval(() => this.tick(performance.now()), LOOP_INTERVAL_MS);
  }

  isShown() {
    return this.router.current === 'guide' || this.router.current === 'tutorial';
  }

  /** Called when a live screen is shown: load the helpers and pick the source (once). */
  shown() {
    return this.prepare();
  }

  /** Load the optional modules and choose the source; idempotent, never rejects. */
  prepare() {
    this.preparing ??= this.loadHelpers().then(
      () => this.chooseSource(),
      (e) => this.alerts.set('guide', `The live guidance could not be prepared: ${errorText(e)}.`),
    );
    return this.preparing;
  }

  async loadHelpers() {
    const [ios, webxr, voice, earcons] = await Promise.all([
      this.win.webkit?.messageHandlers?.touvigation ? optional('./ios-bridge.js') : Promise.resolve({ module: null, error: 'not inside the iOS app' }),
      this.win.navigator?.xr ? optional('./webxr.js') : Promise.resolve({ module: null, error: 'this browser has no WebXR' }),
      optional('./voice-in.js'),
      optional('./earcons.js'),
    ]);
    this.helpers = { ios, webxr, voice, earcons };
    this.setUpEarcons(earcons);
    this.setUpVoice(voice);
    this.setUpTypedCommands(voice.module);
  }

  async chooseSource() {
    const params = new URLSearchParams(this.win.location.search);
    const live = params.get('live');
    const reasons = [];
    if (live) {
      if (RecordingSource.available(this.pkg)) {
        try {
          const res = await fetch(live, { cache: 'no-cache' });
          if (!res.ok) throw new Error(`HTTP ${res.status}`);
          this.liveBytes = { bytes: new Uint8Array(await res.arrayBuffer()), name: live.split('/').pop(), speed: Number(params.get('live_speed') ?? 1) };
          return this.setSource('recording', '');
        } catch (e) {
          reasons.push(`the recording ${live} could not be fetched (${errorText(e)})`);
        }
      } else {
        reasons.push('this build of the engine cannot play a recording as live sensors');
      }
      // Asked for by the URL: say why it is not used, whatever is picked instead.
      this.alerts.set('live-source', `The recording given with ?live= is not used: ${reasons.join('; ')}.`);
    }
    const IosBridge = this.helpers.ios.module?.IosBridge;
    try {
      if (IosBridge?.available?.(this.win)) return this.setSource('ios', '');
    } catch (e) {
      reasons.push(`the iOS bridge failed: ${errorText(e)}`);
    }
    if (this.win.webkit?.messageHandlers?.touvigation && !IosBridge) reasons.push(`the iOS bridge module could not be loaded (${this.helpers.ios.error})`);
    const xr = this.helpers.webxr.module;
    if (xr?.webxrSupport && xr.WebXrSource) {
      try {
        const support = await xr.webxrSupport(this.win.navigator);
        if (support?.immersiveAr) return this.setSource('webxr', '');
        if (support?.reason) reasons.push(`WebXR: ${String(support.reason).replace(/\.$/, '')}`);
      } catch (e) {
        reasons.push(`WebXR could not be checked: ${errorText(e)}`);
      }
    }
    if (simWalkAvailable(this.pkg)) return this.setSource('simulator', '');
    reasons.push('the simulated walk is not in this build of the engine (pkg/ has no SimWalk)');
    return this.setSource('none', `No sensors: ${reasons.join('; ')}. Commands still reach the engine.`);
  }

  setSource(kind, reason) {
    this.sourceKind = kind;
    this.sourceReason = reason;
    this.els.simPanel.hidden = kind !== 'simulator';
    const text = kind === 'none' ? 'No sensors (commands only)' : SOURCE_NAMES[kind];
    this.setText(this.els.source, text);
    if (reason) this.say(reason);
  }

  setUpEarcons({ module, error }) {
    const Earcons = module?.Earcons;
    if (!Earcons) {
      this.earconsError = error ?? 'web/earcons.js has no Earcons';
      return;
    }
    try {
      this.earcons = new Earcons({ enabled: this.settings.get().earcons, win: this.win });
    } catch (e) {
      this.earcons = null;
      this.earconsError = errorText(e);
    }
  }

  setUpVoice({ module, error }) {
    const VoiceInput = module?.VoiceInput;
    if (!VoiceInput) {
      this.setVoiceState('unavailable', `Voice input is not available (${error ?? 'web/voice-in.js has no VoiceInput'}). Type a command instead.`);
      return;
    }
    // Inside the iOS app, recognition is native (a WKWebView has no SpeechRecognition); the
    // bridge exists only while a session runs (talking starts one), so VoiceInput gets a
    // stand-in that forwards to the current bridge.
    const native = this.win.webkit?.messageHandlers?.touvigation
      ? {
          startRecognition: (tag) => {
            if (!this.bridge) throw new Error('the iPhone app is not connected yet');
            this.bridge.startRecognition(engineLanguage(tag));
          },
          stopRecognition: () => this.bridge?.stopRecognition(),
        }
      : null;
    try {
      this.voice = new VoiceInput({
        language: this.settings.get().language,
        onCommand: (text, source) => this.voiceCommand(text, source ?? 'voice'),
        onState: (state, message) => this.setVoiceState(state, message),
        onInterim: (text) => this.setText(this.els.talkNote, text ? `Heard: ${text}` : ''),
        win: this.win,
        native,
      });
      // No probe here: it may ask for the microphone, which only the user's press should do.
      this.setVoiceState('ready', '');
    } catch (e) {
      this.voice = null;
      this.setVoiceState('unavailable', `Voice input is not available: ${errorText(e)}. Type a command instead.`);
    }
  }

  setUpTypedCommands(voiceModule) {
    const onCommand = (text) => this.command(text, 'typed');
    if (typeof voiceModule?.bindTypedCommand === 'function') {
      try {
        voiceModule.bindTypedCommand(this.els.commandForm, this.els.commandText, onCommand);
        return;
      } catch {
        // fall back to the plain form below
      }
    }
    this.els.commandForm.addEventListener('submit', (e) => {
      e.preventDefault();
      const text = this.els.commandText.value.trim();
      if (!text) return;
      this.els.commandText.value = '';
      onCommand(text);
    });
  }

  // ---- push to talk --------------------------------------------------------------------------

  bindTalkButton() {
    const b = this.els.talk;
    let downMs = null;
    let wasListening = false;
    b.addEventListener('pointerdown', (e) => {
      if (e.button !== 0 || !this.voice) return;
      // Without a session, starting one needs a real user gesture (WebXR, audio): a touch's
      // pointerdown is not one, so the click below starts it and then listens.
      if (!this.session && e.pointerType !== 'mouse') return;
      downMs = performance.now();
      wasListening = this.voiceState === 'listening';
      if (!wasListening) this.listen({ continuous: true });
    });
    const up = () => {
      if (downMs === null) return;
      const heldMs = performance.now() - downMs;
      downMs = null;
      // Held: released means "done speaking". A tap toggles: the first starts, the next stops.
      if (heldMs >= 400 || wasListening) this.voice?.stop();
    };
    b.addEventListener('pointerup', up);
    b.addEventListener('pointercancel', up);
    b.addEventListener('click', (e) => {
      if (e.detail !== 0 && downMs === null && !this.session) {
        this.listen({ continuous: false }); // a touch press with no session yet (see pointerdown)
        return;
      }
      if (e.detail !== 0) return; // pointer presses were handled above
      if (this.voiceState === 'listening') this.voice?.stop();
      else this.listen({ continuous: false });
    });
    b.addEventListener('contextmenu', (e) => e.preventDefault());
  }

  async listen(opts) {
    if (!this.voice) return;
    // Talking starts guidance when it is not running yet: the user can do everything by voice.
    if (!this.session) await this.begin(this.router.current === 'tutorial' ? 'tutorial' : 'guide');
    try {
      this.voice.listen(opts);
    } catch (e) {
      this.setVoiceState('error', `Could not listen: ${errorText(e)}. Type a command instead.`);
    }
  }

  setVoiceState(state, message = '') {
    // Our own voice must not talk into the microphone: hold speech while listening.
    if (state === 'listening' && !this.speech.paused) {
      this.speech.pause?.();
      this.pausedForListening = true;
    } else if (state !== 'listening' && this.pausedForListening) {
      this.pausedForListening = false;
      this.speech.resume?.();
    }
    this.voiceState = state;
    const b = this.els.talk;
    const listening = state === 'listening';
    b.disabled = state === 'unavailable';
    b.setAttribute('aria-pressed', listening ? 'true' : 'false');
    this.setText(b, listening ? 'Listening… release or tap to stop' : state === 'unavailable' ? 'Voice input not available' : 'Hold to speak');
    let note = 'Hold while you speak, or tap once to start and again to stop.';
    if (state === 'unavailable') note = `Voice input is not available here${message && !/\s/.test(message) ? ` (${message})` : message ? `: ${message}` : ''}. Type a command below.`;
    else if (message) note = `Voice: ${message}.`;
    this.setText(this.els.talkNote, note);
  }

  /**
   * A final voice result. Inside the iOS app the bridge has already given it to the engine
   * (it arrives with the host's timing), so it is only shown; elsewhere it is sent.
   */
  voiceCommand(text, source) {
    // One command per press: stop listening, so our speech (held while the microphone is open)
    // resumes and the answer is heard before it goes stale.
    if (this.voiceState === 'listening') this.voice?.stop?.();
    if (this.bridge && this.session) this.panel.note('you:', `${text} (voice)`);
    else this.command(text, source);
  }

  /** The iOS host's recogniser state, told to VoiceInput (which owns the listening state). */
  nativeSpeechState(state) {
    if (!this.voice) return;
    if (state.recognition === 'idle') this.voice.handleNativeEnd?.();
    else if (state.recognition === 'unavailable' || state.recognition === 'not_authorized') {
      // Not authorised is for good; "unavailable" (busy, offline, locale not ready) may pass.
      this.voice.handleNativeError?.({ error: state.recognition === 'not_authorized' ? 'not-allowed' : 'network', message: state.reason });
    }
  }

  // ---- the session ---------------------------------------------------------------------------

  /** The big button of `mode`'s screen: start, or stop what runs. */
  toggle(mode) {
    if (this.session || this.starting) {
      if (this.session && mode === 'tutorial' && this.mode !== 'tutorial') {
        this.mode = 'tutorial';
        this.updateButtons();
        this.command(TUTORIAL_COMMAND, 'button');
        return;
      }
      this.end();
      return;
    }
    this.begin(mode);
  }

  /** Start a live session (a user gesture started this: WebXR needs one). */
  begin(mode) {
    if (this.starting) return this.starting;
    this.mode = mode;
    if (mode === 'tutorial') this.pendingCommands.push({ text: TUTORIAL_COMMAND, source: 'button' });
    this.starting = this.startSession().finally(() => {
      this.starting = null;
      this.updateButtons();
    });
    this.updateButtons();
    return this.starting;
  }

  async startSession() {
    this.cancelStart = false;
    await this.prepare();
    if (this.cancelStart) return; // Stop was pressed while the helpers loaded
    const s = this.settings.get();
    const kind = this.sourceKind ?? 'none';
    this.alerts.clear('guide');
    this.offer.clear();
    this.panel.clear();
    this.announcer?.clear();
    this.outputs = [];
    this.settingsSent = [];
    this.els.warnings.replaceChildren();
    this.seed = (Date.now() % 2147483647) >>> 0; // recorded in the session's config, so the replay is the same
    const holder = {};
    // The simulator, a played recording and the iOS host have their own clocks; the session
    // follows them (the host's, so typed commands and timers share its timeline).
    const clocks = { simulator: () => holder.source?.clock_s() ?? 0, recording: () => holder.source?.clock_s() ?? 0, ios: () => holder.source?.now_s() ?? 0 };
    let session;
    try {
      session = new LiveSession({
        pkg: this.pkg,
        config: engineConfig(s, this.seed),
        source: kind,
        description: this.describeSession(kind, s),
        onOutput: (e) => this.onOutput(e),
        clock: clocks[kind],
        onProblem: (message) => (session?.broken ? this.fail(message) : this.warnUser(message)),
      });
    } catch (e) {
      this.fail(`The engine could not start a live session: ${errorText(e)}.`);
      return;
    }
    this.session = session;
    this.startedAt = new Date();
    this.llmEnabledSent = null;
    this.sendSettings(s, ENGINE_FIELDS);
    let source = null;
    try {
      source = this.makeSource(kind, session, s);
      holder.source = source;
      this.source = source;
      this.broker = this.makeBroker(session, source);
      // WebXR resolves false (its reason already reported) rather than rejecting.
      const started = source ? await source.start() : null;
      if (started === false) throw new Error(this.lastSourceError ?? 'it did not start');
      // After the start: the simulator can only answer as the vision LLM once it runs.
      if (this.session === session) this.sendLlmEnabled();
      if (this.speech instanceof NativeSpeech && started?.voiceover_running === true) this.speech.voiceOver = true;
    } catch (e) {
      this.source = null;
      try {
        source?.stop?.();
      } catch {
        // it never started
      }
      if (this.session === session) {
        const reported = this.lastSourceError !== null && errorText(e) === this.lastSourceError;
        this.discard();
        if (!reported) this.fail(`Could not start ${SOURCE_NAMES[kind]}: ${errorText(e).replace(/\.$/, '')}.`);
      }
      return;
    }
    if (this.session !== session) return; // stopped while starting
    // The bridge that recorded it saves it, also after the session stopped (it only posts to the host).
    const bridge = this.bridge;
    this.offer.saveOnPhone = typeof bridge?.saveRecording === 'function' ? (bytes, name) => bridge.saveRecording(bytes, name) : null;
    const how = kind === 'simulator' ? ' Walk with the arrow keys or the buttons below.' : '';
    const what = this.mode === 'tutorial' ? 'The tutorial is starting.' : 'Say or type what to find, for example “find the thermos cup”.';
    const sensors = kind === 'none' ? `no sensors (${this.sourceReason.replace(/^No sensors: /, '').replace(/ Commands still reach the engine\.$/, '').replace(/\.$/, '')})` : SOURCE_NAMES[kind];
    this.say(`Guidance started with ${sensors}. ${what}${how}`);
    const pending = this.pendingCommands.splice(0);
    for (const c of pending) this.command(c.text, c.source);
  }

  describeSession(kind, s) {
    if (kind === 'simulator') return `Live guidance on a simulated walk (room ${s.sim_room}, target ${s.sim_target})`;
    if (kind === 'recording') return `Live guidance fed from ${this.liveBytes?.name ?? 'a recording'}`;
    return `Live guidance from ${SOURCE_NAMES[kind]}`;
  }

  makeSource(kind, session, s) {
    this.lastSourceError = null;
    // A stopped source's late callbacks (WebXR's end event, the bridge's drops) concern a session
    // that is over: they must not overwrite what the user was told about the stop.
    const current = () => this.session === session;
    const onError = (e, detail) => current() && this.sourceFailed(e, detail);
    const onState = (state) => current() && this.sourceState(state);
    switch (kind) {
      case 'simulator':
        return new SimWalkSource({ pkg: this.pkg, session, room: s.sim_room, target: s.sim_target, seed: this.seed, user_height_m: s.user_height_m, onError });
      case 'recording':
        return new RecordingSource({
          pkg: this.pkg,
          session,
          ...this.liveBytes,
          onError,
          onEnded: () => this.say('The recording has ended; press Stop to finish.'),
        });
      case 'ios': {
        const { IosBridge } = this.helpers.ios.module;
        this.bridge = new IosBridge({
          session,
          win: this.win,
          onSpeechResult: (r) => this.voice?.handleNativeResult?.(r),
          onState,
          onError,
          fetch: this.win.fetch.bind(this.win),
        });
        this.speech = new NativeSpeech(this.bridge, this.announcer);
        this.applySpeechSettings(s);
        return this.bridge;
      }
      case 'webxr': {
        const { WebXrSource } = this.helpers.webxr.module;
        return new WebXrSource({ session, overlayRoot: this.els.overlay, nav: this.win.navigator, onState, onError });
      }
      default:
        return null;
    }
  }

  makeBroker(session, source) {
    return createLlmBroker({
      settings: this.llm.settings(),
      schemaFor: (name) => this.pkg.llmSchema(name),
      imageSource: typeof source?.imageSource === 'function' ? (t, box) => source.imageSource(t, box) : async () => null,
      deliver: (input) => {
        if (this.session === session) session.input(undefined, input);
      },
    });
  }

  /** Stop: sensors off, the recording closed and offered. */
  end() {
    const session = this.session;
    if (!session) {
      this.pendingCommands = [];
      if (this.starting) this.cancelStart = true;
      this.updateButtons();
      return;
    }
    this.voice?.stop?.();
    try {
      this.source?.stop?.();
    } catch (e) {
      this.alerts.set('guide', `The sensors did not stop cleanly: ${errorText(e)}.`);
    }
    this.pendingCommands = [];
    let bytes = null;
    let failure = null;
    try {
      this.broker?.cancelAll();
      // An empty settings input at the stop time ends the recording there, so its replay fires
      // the same timers up to the stop as the user heard (replay fires none after the last input).
      session.fireDueTimers();
      session.input(undefined, { type: 'settings' });
      this.flush();
    } catch (e) {
      failure = errorText(e);
    }
    const duration_s = session.last_t_s;
    const inputs = session.counts.recorded;
    try {
      bytes = session.close(); // never throws; null when nothing could be kept
    } catch (e) {
      failure = errorText(e);
    }
    this.session = null;
    this.source = null;
    this.bridge = null;
    this.broker = null;
    this.speech.stop();
    this.speech = this.speaker;
    this.applySpeechSettings(this.settings.get());
    if (bytes) {
      const name = recordingName(this.startedAt ?? new Date(), RECORDING_TAGS[session.source] ?? session.source);
      this.lastRecording = { bytes, name };
      this.offer.show(bytes, { name, duration_s, inputs });
      const note = session.recordError ? ` Some inputs could not be recorded: ${session.recordError}.` : '';
      this.say(`Stopped. The recording (${duration_s.toFixed(0)} s) can be downloaded or opened in the player below.${note}`);
    } else {
      this.offer.showFailure(`Stopped. The recording could not be written${failure ? `: ${failure}` : ''}.`);
      this.say('Stopped. The recording could not be written.');
    }
    this.updateButtons();
  }

  /** Drop a session that never started (nothing worth offering). */
  discard() {
    try {
      this.session?.close();
    } catch {
      // nothing recorded worth keeping
    }
    this.session = null;
    this.broker = null;
    this.bridge = null;
    this.speech = this.speaker;
    this.pendingCommands = [];
  }

  /** A sensor source's problem: fatal ones are errors; the rest join the recent warnings. */
  sourceFailed(e, detail) {
    const { message, fatal } = sourceError(e, detail);
    this.lastSourceError = message;
    if (fatal) this.fail(message);
    else this.showWarning({ t_s: this.session?.now_s() ?? 0, output: { message, code: e?.code ?? 'source' } });
  }

  sourceState(state) {
    if (state?.kind === 'speech_state') {
      this.nativeSpeechState(state);
      return;
    }
    if (state?.kind === 'accessibility') {
      if (this.speech instanceof NativeSpeech) this.speech.voiceOver = state.voiceover_running === true;
      return;
    }
    if (state?.kind === 'recording_saved') {
      this.offer.say(`Saved ${state.name} on the phone.`);
      return;
    }
    if (state?.kind === 'session_state') {
      if (state.state === 'paused') this.say(`The phone paused the sensors (${human(state.reason)}).`);
      else if (state.state === 'running' && state.reason === 'resumed') this.say('The sensors are running again.');
      return;
    }
    if (typeof state === 'string') this.say(state);
    else if (state?.message) this.say(state.message);
  }

  /** Something that stops guidance: in the alert region (read by screen readers) and spoken. */
  fail(message) {
    this.alerts.set('guide', message);
    this.speakHost(message, 'urgent');
  }

  /** A problem guidance survives (the recording stopped at its limit): shown and spoken. */
  warnUser(message) {
    this.say(message);
    this.speakHost(message, 'warning');
  }

  /**
   * The app's own message through the current speech path, so a user who relies on our voice
   * (no screen reader) hears it too. It goes through the same speaker as guidance: no flood.
   */
  speakHost(text, priority) {
    try {
      const t_s = this.session?.now_s?.() ?? 0;
      this.speech?.speak?.({ t_s, output: { type: 'utterance', text, language: 'en', priority, interrupt: priority === 'urgent' } });
    } catch {
      // the message is already on screen and in the alert region
    }
  }

  /** A command from the user (voice, typed, a button). Starts guidance when it is not running. */
  command(text, source = 'typed') {
    const t = String(text ?? '').trim();
    if (!t) return;
    this.panel.note('you:', `${t} (${source})`);
    if (!this.session) {
      this.pendingCommands.push({ text: t, source });
      if (!this.starting) this.begin(this.router.current === 'tutorial' ? 'tutorial' : 'guide');
      return;
    }
    this.session.command(t, source);
    this.flush();
  }

  // ---- settings ------------------------------------------------------------------------------

  settingsChanged(s, changed) {
    this.applySettings(s);
    const engineFields = changed.filter((f) => ENGINE_FIELDS.includes(f));
    // Only what changed: a height change restarts the engine's step model.
    if (this.session && engineFields.length > 0) this.sendSettings(s, engineFields);
    if (this.session && changed.some((f) => f === 'sim_room' || f === 'sim_target') && this.sourceKind === 'simulator') {
      this.say('The simulated room and target apply from the next start.');
    }
  }

  /** The LLM settings form changed (its onChange). */
  llmChanged(llmSettings) {
    this.broker?.updateSettings(llmSettings);
    this.sendLlmEnabled();
  }

  sendSettings(s, fields) {
    if (!this.session) return;
    const input = settingsInput(s, { fields });
    this.settingsSent.push(input);
    this.session.input(undefined, input);
    this.flush();
  }

  /** The engine asks the LLM only when the host can answer: a configured LLM, or the simulator playing one. */
  sendLlmEnabled() {
    if (!this.session) return;
    const enabled = llmReady(this.llm.settings()) || this.source?.answersLlm === true;
    if (enabled === this.llmEnabledSent) return;
    this.llmEnabledSent = enabled;
    const input = { type: 'settings', llm_enabled: enabled };
    this.settingsSent.push(input);
    this.session.input(undefined, input);
    this.flush();
  }

  applySettings(s) {
    this.applySpeechSettings(s);
    // The live text is in the engine's language (each utterance also carries its own).
    this.els.panel.lang = s.language;
    this.els.commandText.lang = s.language;
    if (typeof this.voice?.setLanguage === 'function') this.voice.setLanguage(s.language);
    else if (this.voice) this.voice.language = s.language;
    this.earcons?.setEnabled?.(s.earcons);
  }

  applySpeechSettings(s) {
    const sp = this.speech;
    sp.setRate?.(s.speech_rate);
    // Our voice and a screen reader talk over each other: the user picks one, or both.
    if (typeof sp.setMode === 'function') sp.setMode(s.speech_mode);
    else sp.setEnabled?.(s.speech_mode !== 'screen-reader');
    this.updateSpeechControls();
  }

  // ---- outputs -------------------------------------------------------------------------------

  onOutput(emitted) {
    this.outputs.push(emitted);
    if (this.outputs.length > MAX_KEPT_OUTPUTS) this.outputs.splice(0, this.outputs.length - MAX_KEPT_OUTPUTS);
    this.batch.push(emitted);
    const out = emitted.output ?? {};
    this.route(emitted, out);
  }

  route(emitted, out) {
    if (this.earcons?.enabled) {
      try {
        this.earcons.handleOutput?.(emitted);
      } catch (e) {
        this.earcons = null;
        this.alerts.set('earcons', `Sounds were turned off after an error: ${errorText(e)}.`);
      }
    }
    switch (out.type) {
      case 'llm_request':
      case 'llm_cancel':
        if (this.broker?.enabled || !this.source?.answersLlm) this.broker?.handleOutput(emitted);
        else if (out.type === 'llm_request') this.source.answerLlm(emitted.t_s, out);
        break;
      case 'stage_changed':
        this.setText(this.els.stage, human(out.to));
        break;
      case 'tracking_changed':
        this.setText(this.els.tracking, human(out.to));
        break;
      case 'target_locked':
        this.setText(this.els.object, `${out.label}: locked`);
        break;
      case 'target_released':
        this.setText(this.els.object, `released (${human(out.reason)})`);
        break;
      case 'warning':
        this.showWarning(emitted);
        break;
      case 'haptic':
        this.bridge?.haptic?.(out.pattern ?? out);
        break;
      default:
        break;
    }
  }

  showWarning({ t_s, output }) {
    const li = this.doc.createElement('li');
    li.textContent = `${t_s.toFixed(1)} s: ${output.message} (${output.code})`;
    this.els.warnings.append(li);
    while (this.els.warnings.childElementCount > 3) this.els.warnings.firstElementChild.remove();
  }

  /** Hand the outputs gathered since the last flush to the panel (one announcement per burst). */
  flush() {
    if (this.batch.length === 0) return;
    const list = this.batch;
    this.batch = [];
    this.panel.add(list, { live: true });
    this.updateSpeechControls();
  }

  // ---- the loop ------------------------------------------------------------------------------

  tick(nowMs) {
    const session = this.session;
    if (session && !session.closed) {
      try {
        this.source?.tick?.(nowMs);
        session.fireDueTimers();
      } catch (e) {
        this.fail(`Live guidance stopped after an error: ${errorText(e)}.`);
        this.end();
        return;
      }
      this.flush();
      if (nowMs - this.lastSnapshotMs >= SNAPSHOT_INTERVAL_MS) {
        this.lastSnapshotMs = nowMs;
        this.renderSnapshot(session);
      }
    }
    this.speech.tick?.(nowMs);
    // The beacon decides its own rate (faster when near); it is offered the latest bearing often.
    if (this.session && this.beacon && this.earcons?.enabled && this.settings.get().beacon) {
      try {
        this.earcons.beacon?.(this.beacon);
      } catch {
        this.beacon = null; // a beacon that fails stays quiet until the next snapshot
      }
    }
  }

  renderSnapshot(session) {
    let snap;
    try {
      snap = session.snapshot();
    } catch {
      return;
    }
    this.setText(this.els.stage, snap.tutorial ? `${human(snap.stage)} (${human(snap.tutorial)})` : human(snap.stage));
    this.setText(this.els.tracking, human(snap.tracking));
    const wanted = snap.requested_object;
    if (wanted) this.setText(this.els.object, snap.target ? `${wanted}: locked` : `${wanted}: searching`);
    this.beacon = snap.beacon ?? null;
    if (this.source instanceof SimWalkSource) this.renderTruth(this.source.truth());
  }

  renderTruth(truth) {
    if (!truth?.position_m) return;
    const [x, z] = truth.position_m;
    const heading = ((((truth.yaw_rad ?? 0) * 180) / Math.PI) % 360 + 360) % 360;
    const dist = Number.isFinite(truth.target_distance_m) ? `, target ${truth.target_distance_m.toFixed(1)} m away` : '';
    const blocked = truth.blocked ? ' Blocked by something in the way.' : '';
    this.setText(this.els.simTruth, `You are at x ${x.toFixed(1)} m, z ${z.toFixed(1)} m, facing ${heading.toFixed(0)}°${dist}.${blocked}`);
  }

  // ---- view ----------------------------------------------------------------------------------

  updateButtons() {
    const running = Boolean(this.session || this.starting);
    const g = this.els.guideStart;
    const t = this.els.tutorialStart;
    this.setText(g, running ? 'Stop' : 'Start guidance');
    this.setText(t, running ? (this.mode === 'tutorial' ? 'Stop' : 'Start tutorial') : 'Start tutorial');
    g.classList.toggle('running', running);
    t.classList.toggle('running', running && this.mode === 'tutorial');
    if (!running) {
      this.setText(this.els.stage, '–');
      this.setText(this.els.tracking, '–');
      this.setText(this.els.object, '–');
    }
  }

  updateSpeechControls() {
    const sp = this.speech;
    const on = sp.available && sp.enabled;
    this.els.repeat.disabled = !this.panel?.lastUtterance;
    this.els.speechPause.disabled = !on;
    this.els.speechStop.disabled = !on;
    this.setText(this.els.speechPause, sp.paused ? 'Resume speech' : 'Pause speech');
    this.els.speechPause.setAttribute('aria-pressed', sp.paused ? 'true' : 'false');
    const hint = sp.needsGesture && this.session ? 'Tap anywhere or press a key to turn on speech.' : '';
    this.setText(this.els.speechHint, hint);
  }

  /** A host message (started, stopped, why there are no sensors) on both live screens. */
  say(text) {
    for (const el of [this.els.guideState, this.els.tutorialState]) {
      const p = this.doc.createElement('p');
      p.textContent = text;
      el.replaceChildren(p);
    }
  }

  setText(el, text) {
    if (el && el.textContent !== text) el.textContent = text;
  }

  /** For the test hook: what the live side is doing (never the LLM key). */
  state() {
    const s = this.session;
    return {
      prepared: this.helpers !== null && this.sourceKind !== null,
      source: this.sourceKind,
      sourceReason: this.sourceReason,
      helpers: this.helpers ? Object.fromEntries(Object.entries(this.helpers).map(([k, v]) => [k, v.module ? 'loaded' : v.error])) : null,
      voice: this.voiceState,
      speech: { mode: this.speech.mode ?? null, rate: this.speech.rate, enabled: this.speech.enabled, available: this.speech.available, via: this.speech === this.speaker ? 'speaker' : 'native' },
      earcons: this.earcons ? 'on' : (this.earconsError ?? 'off'),
      running: Boolean(s),
      starting: Boolean(this.starting),
      mode: this.mode,
      t_s: s ? s.now_s() : null,
      counts: s ? { ...s.counts } : null,
      settingsSent: this.settingsSent.map((i) => ({ ...i })),
      recording: this.lastRecording ? { name: this.lastRecording.name, bytes: this.lastRecording.bytes.length } : null,
    };
  }
}
