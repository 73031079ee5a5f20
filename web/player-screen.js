// The session player and developer view (#player): plays a recorded or simulated session
// through the engine in real time and shows what the engine sees and says. The JS only adapts
// (load, clock, draw, speak); all guidance logic is in the engine.
//
// It is one screen of the app (web/app-shell.js): it loads the embedded default session the
// first time it is shown (so a phone that opens on the guide never fetches it), pauses when
// another screen is shown, and its keyboard shortcuts apply only while it is shown.

import { CameraView, depthLegendGradient, FAR_M } from './camera-view.js';
import { describeMap, formatSeconds, valueText } from './describe.js';
import { MapView } from './map-view.js';
import { human, OutputPanel } from './outputs.js';
import { Playback, SPEEDS } from './playback.js';
import { readSessionFile, fetchSession, installDropTarget } from './sessions.js';
import { Speaker } from './speech.js';
import { reducedMotion, watchTheme } from './theme.js';

export const DEFAULT_SESSION = 'fixtures/sessions/l1-default.mcap';
const SEEK_STEP_S = 5;
const FINE_SEEK_STEP_S = 1;
const MAP_LABEL_INTERVAL_MS = 3000;
const SPEAK_PREF_KEY = 'touvigation.speak';
const RATE_PREF_KEY = 'touvigation.speechRate';

const $ = (id) => document.getElementById(id);
const els = {
  sessionName: $('session-name'),
  play: $('play'),
  back: $('back'),
  forward: $('forward'),
  restart: $('restart'),
  seek: $('seek'),
  time: $('time'),
  speed: $('speed'),
  file: $('file'),
  speak: $('speak'),
  speechRate: $('speech-rate'),
  repeat: $('repeat'),
  speechPause: $('speech-pause'),
  speechStop: $('speech-stop'),
  cameraCaption: $('camera-caption'),
  depthScale: $('depth-scale'),
  depthFar: $('depth-far'),
  logCount: $('log-count'),
  shortcuts: $('shortcuts'),
  map: $('map'),
  camera: $('camera'),
  detections: $('detections'),
  log: $('log'),
  saying: $('saying'),
  urgent: $('urgent'),
  stage: $('status-stage'),
  tracking: $('status-tracking'),
  object: $('status-object'),
  playback: $('status-playback'),
  frames: $('status-frames'),
  inputs: $('status-inputs'),
  route: $('status-route'),
  next: $('status-next'),
  step: $('status-step'),
};

/** What is asked for and how far identification has come: "thermos cup: locked, 12 things seen". */
function describeObject(snap) {
  const wanted = snap.requested_object;
  if (!wanted) return '–';
  const entities = snap.ground?.entities ?? [];
  const seen = entities.filter((e) => e.hits >= 3).length;
  const checking = entities.filter((e) => e.status === 'candidate').length;
  const state = snap.target ? 'locked' : checking ? `checking ${checking}` : 'searching';
  return `${wanted}: ${state}, ${seen} thing${seen === 1 ? '' : 's'} seen`;
}

/** The route in words: length, segments, whether it reaches the target. */
function describeRoute(snap) {
  const r = snap.walk?.route;
  if (!r) return snap.walk?.plan_failure ? `none (${human(snap.walk.plan_failure)})` : '–';
  const segments = Math.max(0, r.waypoints_m.length - 1);
  const end = r.reaches_target ? 'to a spot within reach' : `to the nearest reachable spot, ${r.end_to_target_m.toFixed(1)} m short`;
  return `${r.length_m.toFixed(1)} m in ${segments} segment${segments === 1 ? '' : 's'}, ${end}`;
}

/** Set text only when it changed (keeps DOM churn and screen-reader noise down). */
function setText(el, text) {
  if (el.textContent !== text) el.textContent = text;
}

function errorText(e) {
  return e instanceof Error ? e.message : String(e);
}

export class PlayerScreen {
  /**
   * @param {Function} Player the wasm package's Player
   * @param {{ messages: import('./main.js').Messages, isActive: () => boolean, onFileDropped: () => void }} opts
   *   `messages`: the page's alert and notice regions; `isActive`: whether this screen is shown
   *   (shortcuts apply only then); `onFileDropped`: a session file was dropped on any screen.
   */
  constructor(Player, { messages, isActive, onFileDropped }) {
    this.messages = messages;
    this.isActive = isActive;
    this.onFileDropped = onFileDropped;
    this.activated = false;
    this.opened = 0; // sessions opened: the default is not opened over one the user chose
    this.speaker = new Speaker({ now_s: () => this.playback.t_s, onChange: () => this.updateSpeechControls() });
    this.outputPanel = new OutputPanel({ log: els.log, polite: els.saying, assertive: els.urgent, speaker: this.speaker });
    this.mapView = new MapView(els.map);
    this.cameraView = new CameraView(els.camera, els.detections, els.cameraCaption);
    this.playback = new Playback(Player, {
      onOutputs: (list, opts) => this.outputPanel.add(list, opts),
      onReset: () => {
        this.outputPanel.clear();
        this.mapView.resetView();
        this.speaker.stop();
      },
      onEnded: () => {
        this.updateControls();
        this.speaker.stop();
      },
    });
    this.snapshot = null;
    this.snapshotCostMs = 0;
    this.lastSnapshotMs = -Infinity;
    this.lastMapLabelMs = -Infinity;
    this.pendingSeek = null;
    this.seekDragging = false;
    this.reducedMotion = reducedMotion();
    this.error = null;
  }

  start() {
    this.wireControls();
    this.wireKeyboard();
    installDropTarget(document, (file) => {
      this.onFileDropped();
      this.openFile(file);
    });
    watchTheme((theme) => {
      this.mapView.setTheme(theme);
      this.cameraView.setTheme(theme);
    });
    window.matchMedia('(prefers-reduced-motion: reduce)').addEventListener('change', (e) => {
      this.reducedMotion = e.matches;
    });
    els.depthScale.style.backgroundImage = depthLegendGradient();
    setText(els.depthFar, `${FAR_M} m or more`);
    requestAnimationFrame((t) => this.frame(t));
  }

  /** The screen is shown: the first time, open the default session (or `?session=`). */
  activate() {
    if (this.activated) return;
    this.activated = true;
    if (this.opened === 0) this.openDefault();
  }

  /** Another screen is shown: stop playing and speaking (it would talk over live guidance). */
  deactivate() {
    if (this.playback.playing) this.playback.pause();
    this.speaker.stop();
    this.updateControls();
  }

  /** Open session bytes from elsewhere in the app (a live recording) and play them. */
  openBytes(bytes, name) {
    this.activated = true;
    this.open(bytes, name, { autoplay: true });
  }

  // ---- loading -------------------------------------------------------------------------------

  async openDefault() {
    const requested = new URLSearchParams(location.search).get('session');
    const url = requested || DEFAULT_SESSION;
    setText(els.sessionName, `Loading ${url}…`);
    let bytes;
    const opened = this.opened;
    try {
      bytes = await fetchSession(url);
    } catch (e) {
      if (this.opened !== opened) return; // the user opened another session meanwhile
      setText(els.sessionName, 'No session loaded.');
      const which = requested ? 'The requested session' : 'The default session';
      this.fail(
        `${which} ${url} is missing or could not be fetched (${errorText(e)}). ` +
          'Open a session file with “Open session file”, or drop one on the page.' +
          (requested ? '' : ' The default session is generated at build time (see docs/app.md).'),
      );
      this.updateControls();
      return;
    }
    if (this.opened !== opened) return;
    this.open(bytes, url.split('/').pop(), { autoplay: true });
  }

  async openFile(file) {
    let bytes;
    try {
      bytes = await readSessionFile(file);
    } catch (e) {
      this.fail(`Could not read “${file.name}”: ${errorText(e)}.`);
      return;
    }
    this.open(bytes, file.name, { autoplay: true });
  }

  open(bytes, name, { autoplay }) {
    const hadSession = this.playback.loaded;
    let info;
    try {
      info = this.playback.load(bytes, name);
    } catch (e) {
      this.fail(`“${name}” is not a session this player can open: ${errorText(e)}.${hadSession ? ' The previous session is still loaded.' : ''}`);
      return;
    }
    this.opened += 1;
    this.error = null;
    this.messages.clearAlert('player');
    this.sessionRate = info.meta?.config?.speech_rate ?? 1;
    this.applyRate();
    this.snapshot = null;
    this.lastSnapshotMs = -Infinity;
    this.lastMapLabelMs = -Infinity;
    const desc = info.meta?.description ? ` — ${info.meta.description}` : '';
    const source = info.meta?.source ? ` (${info.meta.source})` : '';
    setText(els.sessionName, `${name}${source}${desc}: ${formatSeconds(info.duration_s)} s, ${info.inputs} inputs.`);
    const notices = [];
    if (info.truncation) {
      notices.push(
        `This session file is truncated: it is cut off at byte ${info.truncation.offset} of ${info.bytes} (${info.truncation.reason}). ` +
          `It plays up to the cut, ${formatSeconds(info.duration_s)} s.`,
      );
    }
    if (info.skipped > 0) notices.push(`${info.skipped} record${info.skipped === 1 ? ' was' : 's were'} unreadable and skipped.`);
    if (info.inputs === 0) notices.push('This session has no inputs to play.');
    this.messages.setNotice('player', notices);
    els.seek.max = String(info.duration_s);
    if (autoplay) this.playback.play();
    this.updateControls();
    this.updateTime(true);
  }

  fail(message) {
    this.error = message;
    this.messages.setAlert('player', message);
  }

  // ---- controls ------------------------------------------------------------------------------

  wireControls() {
    els.play.addEventListener('click', () => {
      this.playback.toggle();
      if (!this.playback.playing) this.speaker.stop();
      this.updateControls();
    });
    els.back.addEventListener('click', () => this.seekBy(-SEEK_STEP_S));
    els.forward.addEventListener('click', () => this.seekBy(SEEK_STEP_S));
    els.restart.addEventListener('click', () => {
      this.playback.seek(0);
      this.playback.play();
      this.updateControls();
    });
    els.seek.addEventListener('input', () => {
      this.pendingSeek = Number(els.seek.value);
    });
    els.seek.addEventListener('change', () => {
      this.pendingSeek = Number(els.seek.value);
    });
    els.seek.addEventListener('pointerdown', () => {
      this.seekDragging = true;
    });
    for (const type of ['pointerup', 'pointercancel', 'blur']) {
      els.seek.addEventListener(type, () => {
        this.seekDragging = false;
      });
    }
    els.speed.addEventListener('change', () => {
      this.playback.setSpeed(Number(els.speed.value));
      this.updateControls();
    });
    els.file.addEventListener('change', () => {
      const file = els.file.files?.[0];
      if (file) this.openFile(file);
      els.file.value = '';
    });
    // The user's rate wins over the session's (screen reader users often listen fast).
    els.speechRate.value = loadPreference(RATE_PREF_KEY) ?? 'session';
    if (!els.speechRate.value) els.speechRate.value = 'session';
    els.speechRate.addEventListener('change', () => {
      savePreference(RATE_PREF_KEY, els.speechRate.value);
      this.applyRate();
    });
    els.speak.addEventListener('change', () => {
      this.speaker.setEnabled(els.speak.checked);
      savePreference(SPEAK_PREF_KEY, els.speak.checked ? '1' : '0');
    });
    if (!this.speaker.available) {
      els.speak.checked = false;
      els.speak.disabled = true;
      els.speak.nextElementSibling.textContent = 'Speak utterances aloud (not available in this browser)';
    } else {
      els.speak.checked = loadPreference(SPEAK_PREF_KEY) !== '0';
    }
    this.speaker.setEnabled(els.speak.checked);
    els.repeat.addEventListener('click', () => this.outputPanel.repeat());
    els.speechPause.addEventListener('click', () => this.speaker.togglePause());
    els.speechStop.addEventListener('click', () => this.speaker.stop());
  }

  setSpeed(speed) {
    this.playback.setSpeed(speed);
    this.updateControls();
  }

  /** One step slower (-1) or faster (+1) through SPEEDS. */
  stepSpeed(direction) {
    const i = SPEEDS.indexOf(this.playback.speed);
    const j = Math.min(SPEEDS.length - 1, Math.max(0, i + direction));
    this.setSpeed(SPEEDS[j]);
  }

  toggleSpeech() {
    if (els.speak.disabled) return;
    els.speak.checked = !els.speak.checked;
    els.speak.dispatchEvent(new Event('change'));
  }

  seekBy(delta_s) {
    if (!this.playback.loaded) return;
    this.seekTo(this.playback.t_s + delta_s);
  }

  seekTo(t_s) {
    this.playback.seek(t_s);
    this.speaker.stop();
    this.updateControls();
    this.updateTime(true);
  }

  wireKeyboard() {
    document.addEventListener('keydown', (e) => {
      if (e.defaultPrevented || e.altKey || e.ctrlKey || e.metaKey || e.isComposing) return;
      if (!this.isActive()) return; // other screens have their own keys (the simulated walk's arrows)
      const target = e.target instanceof Element ? e.target : null;
      // Form fields keep their own keys: typing, the seek slider's arrows, select lists.
      if (target?.closest('input, select, textarea, [contenteditable]:not([contenteditable="false"])')) return;
      const onButton = target?.closest('button, a[href], summary');
      const inLog = target?.closest('#log');
      const action = this.shortcut(e, { onButton, inLog });
      if (action) {
        e.preventDefault();
        action();
      }
    });
  }

  /** The action for a key press, or null (the key keeps its usual meaning). */
  shortcut(e, { onButton, inLog }) {
    const key = e.key.length === 1 ? e.key.toLowerCase() : e.key;
    switch (key) {
      case ' ':
        return onButton ? null : () => els.play.click(); // buttons activate natively
      case 'k':
        return () => els.play.click();
      case 'ArrowLeft':
      case 'ArrowRight': {
        if (inLog) return null; // the log scrolls with the arrows
        const step = e.shiftKey ? FINE_SEEK_STEP_S : SEEK_STEP_S;
        return () => this.seekBy(key === 'ArrowLeft' ? -step : step);
      }
      case 'Home':
        return inLog ? null : () => els.restart.click();
      case 'End':
        return inLog || !this.playback.loaded ? null : () => this.seekTo(this.playback.duration_s);
      case '[':
        return () => this.stepSpeed(-1);
      case ']':
        return () => this.stepSpeed(1);
      case 'r':
        return () => this.outputPanel.repeat();
      case 'p':
        return () => this.speaker.togglePause();
      case 's':
        return () => this.speaker.stop();
      case 'm':
        return () => this.toggleSpeech();
      case 'o':
        return () => els.file.click();
      case 'l':
        return () => els.log.focus();
      case '?':
        return () => els.shortcuts.focus();
      default:
        return null;
    }
  }

  updateControls() {
    const pb = this.playback;
    const loaded = pb.loaded;
    for (const el of [els.play, els.back, els.forward, els.restart, els.seek, els.speed]) el.disabled = !loaded;
    setText(els.play, pb.playing ? 'Pause' : 'Play');
    let state = 'No session';
    if (loaded) state = pb.playing ? `Playing at ${pb.speed}×` : pb.done ? 'Finished' : 'Paused';
    setText(els.playback, state);
    if (els.speed.value !== String(pb.speed)) els.speed.value = String(pb.speed);
    this.updateSpeechControls();
  }

  updateSpeechControls() {
    const sp = this.speaker;
    const on = sp.available && sp.enabled;
    els.repeat.disabled = !this.outputPanel?.lastUtterance;
    els.speechPause.disabled = !on;
    els.speechStop.disabled = !on;
    setText(els.speechPause, sp.paused ? 'Resume speech' : 'Pause speech');
    els.speechPause.setAttribute('aria-pressed', sp.paused ? 'true' : 'false');
  }

  updateTime(force = false) {
    const pb = this.playback;
    if (!this.seekDragging || force) {
      const v = String(Math.round(pb.t_s * 10) / 10);
      if (els.seek.value !== v && this.pendingSeek === null) els.seek.value = v;
    }
    setText(els.time, `${formatSeconds(pb.t_s)} / ${formatSeconds(pb.duration_s)} s`);
    const vt = valueText(pb.t_s, pb.duration_s);
    if (els.seek.getAttribute('aria-valuetext') !== vt) els.seek.setAttribute('aria-valuetext', vt);
  }

  // ---- the frame loop ------------------------------------------------------------------------

  frame(nowMs) {
    requestAnimationFrame((t) => this.frame(t));
    if (this.pendingSeek !== null) {
      const t = this.pendingSeek;
      this.pendingSeek = null;
      this.seekTo(t);
    }
    const wasPlaying = this.playback.playing;
    this.playback.tick(nowMs);
    this.speaker.tick(nowMs);
    if (wasPlaying !== this.playback.playing) this.updateControls();
    this.updateTime();
    const hasUtterance = Boolean(this.outputPanel.lastUtterance);
    if (els.repeat.disabled === hasUtterance) this.updateSpeechControls();
    // Snapshots cost a copy of the point cloud: take them at most every few frame times.
    const minInterval = this.reducedMotion ? 250 : Math.max(33, 3 * this.snapshotCostMs);
    if (this.playback.loaded && this.playback.dirty && nowMs - this.lastSnapshotMs >= minInterval) {
      const t0 = performance.now();
      this.snapshot = this.playback.snapshot();
      this.snapshotCostMs = performance.now() - t0;
      this.lastSnapshotMs = nowMs;
      this.render(nowMs);
    }
  }

  render(nowMs) {
    const snap = this.snapshot;
    this.mapView.draw(snap);
    this.cameraView.draw(snap, ...this.currentDepth());
    const n = this.outputPanel.outputs.length;
    setText(els.logCount, n ? `(${n})` : '');
    if (snap) {
      setText(els.stage, human(snap.stage));
      setText(els.tracking, human(snap.tracking));
      setText(els.object, describeObject(snap));
      setText(els.frames, `${snap.frames_accepted} (${snap.depth_frames_accepted} with depth)`);
      const dropped = snap.outputs_dropped ? `, ${snap.outputs_dropped} outputs dropped` : '';
      setText(els.inputs, `${snap.inputs_accepted} accepted, ${snap.inputs_rejected} rejected${dropped}`);
      setText(els.route, describeRoute(snap));
      const w = snap.walk;
      const n = w?.steps_to_turn;
      setText(els.next, n != null ? `${n} step${n === 1 ? '' : 's'}, ${w.clock} o'clock` : '–');
      setText(els.step, w ? `${w.step_length_m.toFixed(2)} m (${w.step_samples} learned)` : '–');
    }
    if (nowMs - this.lastMapLabelMs >= MAP_LABEL_INTERVAL_MS) {
      this.lastMapLabelMs = nowMs;
      els.map.setAttribute('aria-label', describeMap(snap, this.playback.t_s, this.playback.duration_s));
    }
  }

  /** Speech rate: the user's choice, or the session's `config.speech_rate` ("as recorded"). */
  applyRate() {
    const chosen = els.speechRate.value;
    this.speaker.setRate(chosen === 'session' ? (this.sessionRate ?? 1) : Number(chosen));
  }

  /** `[depth image or null, reason when null]` for the playback time. */
  currentDepth() {
    // The engine keeps the latest frame that carried depth; the JS never parses the session.
    const depth = this.playback.player?.latestDepth();
    return depth ? [depth, ''] : [null, 'no depth image yet'];
  }

  // ---- test hook -----------------------------------------------------------------------------

  /** The player's part of the read-only debug hook `window.touvigation` (docs/app.md). */
  hook() {
    const pb = this.playback;
    const fresh = () => (pb.player ? pb.player.snapshot() : null);
    return {
      /** Camera frames the engine has accepted (a fresh snapshot). */
      framesFed: () => fresh()?.frames_accepted ?? 0,
      /** Inputs fed to the engine so far (the player's position). */
      inputsFed: () => pb.position(),
      snapshot: fresh,
      /** Every output `{ t_s, output }` since the session (re)started. */
      outputs: () => this.outputPanel.outputs.slice(),
      drawCount: () => this.mapView.drawCount,
      cameraDrawCount: () => this.cameraView.depthDrawCount,
      depthImages: () => fresh()?.depth_frames_accepted ?? 0,
      speech: () => ({
        available: this.speaker.available,
        enabled: this.speaker.enabled,
        paused: this.speaker.paused,
        speaking: this.speaker.speaking,
        rate: this.speaker.rate,
        ...this.speaker.stats,
      }),
      state: () => ({
        loaded: pb.loaded,
        playing: pb.playing,
        done: pb.done,
        t_s: pb.t_s,
        duration_s: pb.duration_s,
        speed: pb.speed,
        speeds: SPEEDS.slice(),
        session: pb.info?.name ?? null,
        inputs: pb.info?.inputs ?? 0,
        truncation: pb.info?.truncation ?? null,
        error: this.error,
      }),
    };
  }
}

function loadPreference(key) {
  try {
    return window.localStorage.getItem(key);
  } catch {
    return null;
  }
}

function savePreference(key, value) {
  try {
    window.localStorage.setItem(key, value);
  } catch {
    // Storage blocked (private mode, file://): the choice lasts this visit only.
  }
}

