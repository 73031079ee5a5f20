// The user's vision-LLM settings: stored in localStorage (keys `touvigation.llm.*`), edited in a
// small labelled form, and told to the engine as `{ type: "settings", llm_enabled }`.
//
// The API key is kept only in this browser's localStorage. The form never renders it as text:
// it lives only in the password field's value. Camera images leave the device only when the
// user ticks "Send camera images to the LLM" (off by default). See docs/llm-host.md.

import { chatCompletionsUrl } from './llm.js';

export const LLM_KEY_PREFIX = 'touvigation.llm.';
export const DEFAULT_LLM_SETTINGS = Object.freeze({ enabled: false, endpoint: '', model: '', apiKey: '', sendImages: false });
const FIELDS = Object.keys(DEFAULT_LLM_SETTINGS);
const BOOLEAN = new Set(['enabled', 'sendImages']);

/** The browser's localStorage, or null where it is blocked (private mode, sandboxed frames). */
export function browserStorage() {
  try {
    return globalThis.localStorage ?? null;
  } catch {
    return null;
  }
}

/** Settings from `storage` (a Storage or null); missing or unreadable values are the defaults. */
export function loadLlmSettings(storage) {
  const s = { ...DEFAULT_LLM_SETTINGS };
  for (const field of FIELDS) {
    let v = null;
    try {
      v = storage?.getItem(LLM_KEY_PREFIX + field) ?? null;
    } catch {
      v = null;
    }
    if (v === null) continue;
    s[field] = BOOLEAN.has(field) ? v === 'true' : v;
  }
  return s;
}

/** Store settings (normalised: trimmed text, booleans); an empty key is removed. Returns them. */
export function saveLlmSettings(storage, settings) {
  const s = normaliseLlmSettings(settings);
  for (const field of FIELDS) {
    try {
      if (BOOLEAN.has(field)) storage?.setItem(LLM_KEY_PREFIX + field, s[field] ? 'true' : 'false');
      else if (s[field] === '') storage?.removeItem(LLM_KEY_PREFIX + field);
      else storage?.setItem(LLM_KEY_PREFIX + field, s[field]);
    } catch {
      // Storage blocked or full: the settings last this visit only.
    }
  }
  return s;
}

export function normaliseLlmSettings(settings) {
  const s = { ...DEFAULT_LLM_SETTINGS, ...settings };
  return {
    enabled: s.enabled === true,
    endpoint: String(s.endpoint ?? '').trim(),
    model: String(s.model ?? '').trim(),
    apiKey: String(s.apiKey ?? '').trim(),
    sendImages: s.sendImages === true,
  };
}

/** Enabled, with an http(s) endpoint and a model: requests can be made. */
export function llmReady(settings) {
  return settings.enabled === true && chatCompletionsUrl(settings.endpoint) !== null && String(settings.model ?? '').trim() !== '';
}

/** The engine input for these settings: the engine asks only when the host can answer. */
export function llmSettingsInput(settings) {
  return { type: 'settings', llm_enabled: llmReady(settings) };
}

/** The settings in words, without the key (the form's status line). */
export function describeLlmSettings(settings) {
  if (!settings.enabled) return 'The vision LLM is off.';
  if (chatCompletionsUrl(settings.endpoint) === null) {
    return settings.endpoint ? 'On, but the endpoint is not an http or https URL.' : 'On, but it needs an endpoint and a model.';
  }
  if (!settings.model) return 'On, but it needs a model.';
  const url = new URL(settings.endpoint);
  const images = settings.sendImages ? 'camera images are sent' : 'text only, no camera images';
  const key = settings.apiKey ? 'with an API key' : 'no API key';
  const local = ['localhost', '127.0.0.1', '[::1]'].includes(url.hostname);
  const clear = settings.apiKey && url.protocol === 'http:' && !local ? ' Warning: over http the key crosses the network unencrypted.' : '';
  return `On: ${settings.model} at ${url.host}, ${key}; ${images}.${clear}`;
}

// One fieldset, so the group has a name for screen readers where the form sits on the Settings screen.
const FORM_HTML = `
  <fieldset class="llm-fieldset">
  <legend class="visually-hidden">Vision LLM</legend>
  <p class="llm-note" data-part="note"></p>
  <div class="llm-check">
    <input type="checkbox" id="llm-enabled" name="enabled">
    <label for="llm-enabled">Use a vision LLM to identify objects</label>
  </div>
  <div class="llm-field">
    <label for="llm-endpoint">Endpoint</label>
    <input type="url" id="llm-endpoint" name="endpoint" inputmode="url" autocomplete="off" spellcheck="false" autocapitalize="off"
      placeholder="http://localhost:11434/v1" aria-describedby="llm-endpoint-help">
    <p id="llm-endpoint-help" class="llm-help">An OpenAI-compatible chat-completions base URL: https://api.openai.com/v1, or a local server such as llama.cpp, Ollama or vLLM.</p>
  </div>
  <div class="llm-field">
    <label for="llm-model">Model</label>
    <input type="text" id="llm-model" name="model" autocomplete="off" spellcheck="false" autocapitalize="off" placeholder="gpt-4o-mini">
  </div>
  <div class="llm-field">
    <label for="llm-key">API key</label>
    <span class="llm-key-row">
      <input type="password" id="llm-key" name="apiKey" autocomplete="off" spellcheck="false" autocapitalize="off" aria-describedby="llm-key-help">
      <button type="button" id="llm-forget-key">Forget the key</button>
    </span>
    <p id="llm-key-help" class="llm-help">Optional for local servers. Kept only in this browser's local storage; never shown, logged or recorded in sessions.</p>
  </div>
  <div class="llm-check">
    <input type="checkbox" id="llm-images" name="sendImages" aria-describedby="llm-images-help">
    <label for="llm-images">Send camera images to the LLM</label>
  </div>
  <p id="llm-images-help" class="llm-help">When unchecked, only text about the object (its size, place and what the detector saw) is sent. When checked, crops of camera frames around the object are sent to the endpoint above: images leave this device only when this is checked.</p>
  <p id="llm-status" class="llm-status" role="status" aria-live="polite" aria-atomic="true"></p>
  </fieldset>
`;

/**
 * Build the settings form in `container` and keep it in sync with `storage`.
 * `onChange(settings)`: after every saved change; `onEngineInput(input)`: when the engine's
 * `llm_enabled` flips (feed it to a live engine; a replay must not). Returns a handle:
 * `settings()` (a copy, with the key), `engineInput()`, `summary()` (no key).
 */
export function mountLlmSettings(container, { storage = browserStorage(), onChange = () => {}, onEngineInput = () => {}, note = '' } = {}) {
  const form = document.createElement('form');
  form.className = 'llm-form';
  form.noValidate = true;
  form.innerHTML = FORM_HTML;
  const q = (id) => form.querySelector(`#${id}`);
  const f = { enabled: q('llm-enabled'), endpoint: q('llm-endpoint'), model: q('llm-model'), apiKey: q('llm-key'), sendImages: q('llm-images') };
  const status = q('llm-status');
  const noteEl = form.querySelector('[data-part="note"]');
  if (note) noteEl.textContent = note;
  else noteEl.remove();

  let settings = loadLlmSettings(storage);
  let ready = llmReady(settings);
  const show = () => {
    for (const field of FIELDS) {
      if (BOOLEAN.has(field)) f[field].checked = settings[field];
      else f[field].value = settings[field]; // the key only as the password field's value
    }
    render();
  };
  const render = () => {
    const text = describeLlmSettings(settings);
    if (status.textContent !== text) status.textContent = text;
    const badEndpoint = settings.endpoint !== '' && chatCompletionsUrl(settings.endpoint) === null;
    f.endpoint.setAttribute('aria-invalid', badEndpoint ? 'true' : 'false');
    q('llm-forget-key').disabled = settings.apiKey === '';
  };
  const read = () => {
    const s = {};
    for (const field of FIELDS) s[field] = BOOLEAN.has(field) ? f[field].checked : f[field].value;
    return s;
  };
  const changed = () => {
    onChange({ ...settings });
    const nowReady = llmReady(settings);
    if (nowReady !== ready) {
      ready = nowReady;
      onEngineInput(llmSettingsInput(settings));
    }
  };
  const commit = () => {
    settings = saveLlmSettings(storage, read());
    render();
    changed();
  };
  form.addEventListener('input', commit);
  form.addEventListener('change', commit);
  form.addEventListener('submit', (e) => e.preventDefault()); // Enter in a field must not reload the page
  q('llm-forget-key').addEventListener('click', () => {
    f.apiKey.value = '';
    commit();
    f.apiKey.focus();
  });
  // Another tab changed them.
  const onStorage = (e) => {
    if (e.key === null || e.key?.startsWith(LLM_KEY_PREFIX)) {
      settings = loadLlmSettings(storage);
      show();
      changed();
    }
  };
  globalThis.addEventListener?.('storage', onStorage);
  show();
  container.replaceChildren(form);

  return {
    form,
    settings: () => ({ ...settings }),
    engineInput: () => llmSettingsInput(settings),
    summary: () => ({ enabled: settings.enabled, endpoint: settings.endpoint, model: settings.model, sendImages: settings.sendImages, hasKey: settings.apiKey !== '', ready: llmReady(settings) }),
    destroy: () => globalThis.removeEventListener?.('storage', onStorage),
  };
}
