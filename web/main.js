// Touvigation in the browser: loads the wasm engine and builds the app's four screens (guide,
// tutorial, settings, player; web/app-shell.js routes between them). The JS only adapts
// (sensors, clock, speech, drawing); every guidance decision is the engine's.

import { defaultScreen, Router } from './app-shell.js';
import { LiveController } from './guide-screen.js';
import { mountLlmSettings } from './llm-settings.js';
import { PlayerScreen } from './player-screen.js';
import { bindSettingsForm, SettingsStore } from './settings.js';

export { DEFAULT_SESSION } from './player-screen.js';

const $ = (id) => document.getElementById(id);

function errorText(e) {
  return e instanceof Error ? e.message : String(e);
}

/**
 * The page's alert region (errors, `role="alert"`) and notice region (`role="status"`), shared
 * by the screens. Each part of the app owns a key, so clearing the player's error does not
 * clear the guide's. Messages are plain sentences.
 */
export class Messages {
  constructor(alerts, notice) {
    this.alerts = alerts;
    this.notice = notice;
    this.alertMap = new Map();
    this.noticeMap = new Map();
  }

  setAlert(key, message) {
    this.alertMap.set(key, [message]);
    this.render(this.alerts, this.alertMap);
  }

  clearAlert(key) {
    if (this.alertMap.delete(key)) this.render(this.alerts, this.alertMap);
  }

  /** `lines`: a sentence or a list of them ([] clears). */
  setNotice(key, lines) {
    const list = (Array.isArray(lines) ? lines : [lines]).filter(Boolean);
    if (list.length) this.noticeMap.set(key, list);
    else this.noticeMap.delete(key);
    this.render(this.notice, this.noticeMap);
  }

  render(region, map) {
    region.replaceChildren(
      ...[...map.values()].flat().map((line) => {
        const p = document.createElement('p');
        p.textContent = line;
        return p;
      }),
    );
  }
}

async function main() {
  const messages = new Messages($('alerts'), $('notice'));
  let pkg;
  try {
    pkg = await import('../pkg/touvigation.js');
    await pkg.default();
  } catch (e) {
    $('session-name').textContent = 'The engine is not available.';
    messages.setAlert(
      'engine',
      `The engine (pkg/touvigation.js) could not be loaded: ${errorText(e)}. ` +
        'Build it with: bash scripts/build.sh (wasm-pack build engine --target web --out-dir ../pkg).',
    );
    // The screens still switch, so the settings can be read; nothing can start without the engine.
    for (const id of ['guide-start', 'tutorial-start', 'talk', 'command-send']) $(id).disabled = true;
    new Router().start(await defaultScreen());
    return;
  }

  const settings = new SettingsStore();
  if (settings.loadNotice) messages.setNotice('settings', settings.loadNotice);
  bindSettingsForm($('settings-form'), settings, { status: $('settings-status') });

  let live = null;
  const router = new Router({
    onChange: (from, to) => {
      if (from === 'player') player.deactivate();
      if (to === 'player') player.activate();
      if (to === 'guide' || to === 'tutorial') live.shown();
    },
  });
  const player = new PlayerScreen(pkg.Player, {
    messages,
    isActive: () => router.current === 'player',
    onFileDropped: () => router.go('player'),
  });
  const alerts = { set: (key, m) => messages.setAlert(key, m), clear: (key) => messages.clearAlert(key) };
  let llm = null;
  live = new LiveController({
    pkg,
    settings,
    llm: { settings: () => llm?.settings() ?? {} },
    alerts,
    router,
    openInPlayer: (bytes, name) => {
      router.go('player');
      player.openBytes(bytes, name);
    },
  });
  // The player replays recorded sessions with their recorded LLM replies and never calls the
  // LLM; live sessions use these settings (the controller sends llm_enabled itself).
  llm = mountLlmSettings($('llm-settings-form'), {
    note: 'Live guidance uses these settings. The player replays recorded sessions with their recorded LLM replies and never calls the LLM.',
    onChange: (s) => live.llmChanged(s),
  });

  player.start();
  live.start();
  installTestHook({ player, live, router, settings, llm });
  router.start(await defaultScreen());
}

/** A frozen, read-only debug hook for the browser tests and the console (docs/app.md). */
function installTestHook({ player, live, router, settings, llm }) {
  window.touvigation = Object.freeze({
    ...player.hook(),
    /** The vision-LLM settings without the key (`hasKey` says whether one is stored). */
    llmSettings: () => llm.summary(),
    /** The current screen's name. */
    screen: () => router.current,
    /** The user's settings (web/settings.js). */
    settings: () => settings.get(),
    /** The live side: source, running, counts, settings inputs sent, the last recording. */
    live: () => live.state(),
    /** Every output `{ t_s, output }` of the current (or last) live session. */
    liveOutputs: () => live.outputs.slice(),
    /** A copy of the last live session's recording (MCAP bytes), or null. */
    recordingBytes: () => (live.lastRecording ? live.lastRecording.bytes.slice() : null),
  });
}

main().catch((e) => {
  const region = $('alerts');
  const p = document.createElement('p');
  p.textContent = `Unexpected error: ${errorText(e)}`;
  region.replaceChildren(p);
});
