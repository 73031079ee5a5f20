// The user's settings: one versioned JSON value in localStorage, validated field by field on
// load (a bad or missing field gets its default, corrupt storage never throws), and the
// Settings screen's form, which applies every change at once and says "Saved" politely.
//
// The vision-LLM settings (endpoint, model, key, image consent) keep their own keys
// (`touvigation.llm.*`, web/llm-settings.js); their form is embedded on the same screen. The
// API key lives only there: it is never part of these settings, of an engine input, a log line
// or a recording.

export const SETTINGS_KEY = 'touvigation.settings';
export const SETTINGS_VERSION = 1;

export const LIMITS = Object.freeze({
  user_height_m: { min: 1.0, max: 2.3 },
  speech_rate: { min: 0.5, max: 2 },
  sim_target: { min: 1, max: 6 },
});
const CHOICES = {
  language: ['en', 'zh'],
  verbosity: ['brief', 'normal', 'detailed'],
  speech_mode: ['speech', 'screen-reader', 'both'],
  sim_room: ['L1', 'L2'],
};
const BOOLEANS = ['earcons', 'beacon'];

export const DEFAULT_SETTINGS = Object.freeze({
  user_height_m: 1.7,
  language: 'en',
  speech_rate: 1,
  verbosity: 'normal',
  // Both: our voice for people without a screen reader, the live region for those with one
  // (they turn our voice off here, since the two talk over each other).
  speech_mode: 'both',
  earcons: true,
  beacon: true,
  sim_room: 'L1',
  sim_target: 1,
});

const NAMES = {
  user_height_m: 'height',
  language: 'language',
  speech_rate: 'speech rate',
  verbosity: 'detail',
  speech_mode: 'speech output',
  earcons: 'sounds',
  beacon: 'beacon tick',
  sim_room: 'simulated room',
  sim_target: 'simulated target',
};

/** The browser's localStorage, or null where it is blocked (private mode, sandboxed frames). */
export function browserStorage() {
  try {
    return globalThis.localStorage ?? null;
  } catch {
    return null;
  }
}

/** A valid value for `field`, or undefined. Numbers are rounded to hundredths. */
function validField(field, v) {
  if (field in CHOICES) return CHOICES[field].includes(v) ? v : undefined;
  if (BOOLEANS.includes(field)) return typeof v === 'boolean' ? v : undefined;
  const n = typeof v === 'string' && v.trim() !== '' ? Number(v) : v;
  if (typeof n !== 'number' || !Number.isFinite(n)) return undefined;
  const lim = LIMITS[field];
  if (!lim || n < lim.min || n > lim.max) return undefined;
  if (field === 'sim_target') return Number.isInteger(n) ? n : undefined;
  return Number(n.toFixed(2)); // the form's precision; keeps 1.7 from becoming 1.7000000000000002
}

/**
 * Settings from any value: each known field kept when valid, else its default.
 * Returns `{ settings, invalid: [field names that were present but bad] }`.
 */
export function validateSettings(value) {
  const src = value && typeof value === 'object' && !Array.isArray(value) ? value : {};
  const settings = { ...DEFAULT_SETTINGS };
  const invalid = [];
  for (const field of Object.keys(DEFAULT_SETTINGS)) {
    if (!(field in src)) continue;
    const v = validField(field, src[field]);
    if (v === undefined) invalid.push(field);
    else settings[field] = v;
  }
  return { settings, invalid };
}

/**
 * Load from `storage` (a Storage or null). Never throws. `notice`: a sentence for the user when
 * what was stored could not be used in full (null when all was well or nothing was stored).
 */
export function loadSettings(storage) {
  let raw = null;
  try {
    raw = storage?.getItem(SETTINGS_KEY) ?? null;
  } catch {
    return { settings: { ...DEFAULT_SETTINGS }, notice: null };
  }
  if (raw === null) return { settings: { ...DEFAULT_SETTINGS }, notice: null };
  let parsed;
  try {
    parsed = JSON.parse(raw);
  } catch {
    parsed = undefined;
  }
  if (!parsed || typeof parsed !== 'object' || typeof parsed.settings !== 'object' || parsed.settings === null) {
    return { settings: { ...DEFAULT_SETTINGS }, notice: 'Your saved settings could not be read, so the defaults are used. Change them on the Settings screen.' };
  }
  const { settings, invalid } = validateSettings(parsed.settings);
  if (parsed.version !== SETTINGS_VERSION) {
    return { settings, notice: `Your saved settings are from another version of the app (${String(parsed.version)}); what could be read is kept, the rest are defaults.` };
  }
  if (invalid.length > 0) {
    return { settings, notice: `Some saved settings were not valid and were reset to their defaults: ${invalid.map((f) => NAMES[f]).join(', ')}.` };
  }
  return { settings, notice: null };
}

/** Store; returns false when storage is blocked or full (the settings then last this visit). */
export function saveSettings(storage, settings) {
  try {
    if (!storage) return false;
    storage.setItem(SETTINGS_KEY, JSON.stringify({ version: SETTINGS_VERSION, settings: validateSettings(settings).settings }));
    return true;
  } catch {
    return false;
  }
}

/** The engine's construction config (a live session records it in its metadata). */
export function engineConfig(settings, seed) {
  return { user_height_m: settings.user_height_m, language: settings.language, speech_rate: settings.speech_rate, verbosity: settings.verbosity, seed };
}

/** Which engine-facing fields differ between two settings (a height change restarts the step model, so only changes are sent). */
export const ENGINE_FIELDS = Object.freeze(['user_height_m', 'language', 'speech_rate', 'verbosity']);

/** The `settings` input: `fields` of `settings` (all engine fields by default), plus `llm_enabled` when given. */
export function settingsInput(settings, { fields = ENGINE_FIELDS, llmEnabled } = {}) {
  const input = { type: 'settings' };
  for (const f of fields) if (ENGINE_FIELDS.includes(f)) input[f] = settings[f];
  if (typeof llmEnabled === 'boolean') input.llm_enabled = llmEnabled;
  return input;
}

/** Settings that persist, tell whoever listens and never throw. */
export class SettingsStore {
  constructor(storage = browserStorage()) {
    this.storage = storage;
    const { settings, notice } = loadSettings(storage);
    this.value = settings;
    /** A sentence when the stored settings could not be used in full (shown once at start). */
    this.loadNotice = notice;
    this.listeners = new Set();
    this.persisted = true;
  }

  get() {
    return { ...this.value };
  }

  /** Apply a patch (invalid fields are ignored); returns the fields that changed. */
  update(patch) {
    const { settings } = validateSettings({ ...this.value, ...patch });
    const changed = Object.keys(settings).filter((k) => settings[k] !== this.value[k]);
    if (changed.length === 0) return changed;
    const from = this.value;
    this.value = settings;
    this.persisted = saveSettings(this.storage, settings);
    for (const fn of this.listeners) {
      try {
        fn(this.get(), changed, from);
      } catch (e) {
        console.error('settings listener failed', e); // one listener failing must not stop the others
      }
    }
    return changed;
  }

  /** `fn(settings, changedFields, previous)` after every change; returns an unsubscribe function. */
  subscribe(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }
}

/**
 * Bind the Settings screen's form (`form`, markup in index.html) to `store`. Each control
 * applies on `change` (select, radio and checkbox at once; text and number fields when they
 * are left or Enter is pressed), and `status` (a polite live region) says "Saved." A value out
 * of range is marked invalid, explained, and not applied.
 */
export function bindSettingsForm(form, store, { status }) {
  const el = (name) => form.elements.namedItem(name);
  const height = el('user_height_m');
  const heightError = form.querySelector('#height-error');
  const rate = el('speech_rate');
  const rateOut = form.querySelector('#speech-rate-value');

  const showRate = (v) => {
    const text = `${Number(v).toFixed(2)}×`;
    if (rateOut) rateOut.textContent = text;
    rate.setAttribute('aria-valuetext', `${Number(v).toFixed(2)} times normal speed`);
  };
  const render = (s) => {
    height.value = s.user_height_m.toFixed(2);
    height.setAttribute('aria-invalid', 'false');
    if (heightError) heightError.textContent = '';
    rate.value = String(s.speech_rate);
    showRate(s.speech_rate);
    for (const name of ['language', 'verbosity', 'speech_mode', 'sim_room']) setChoice(el(name), s[name]);
    el('sim_target').value = String(s.sim_target);
    el('earcons').checked = s.earcons;
    el('beacon').checked = s.beacon;
  };
  const say = (text) => {
    // A fresh node, so "Saved." is announced again after each change.
    const span = form.ownerDocument.createElement('span');
    span.textContent = text;
    status.replaceChildren(span);
  };
  const read = (name) => {
    const control = el(name);
    if (control instanceof RadioNodeList) return control.value;
    if (control.type === 'checkbox') return control.checked;
    if (name === 'sim_target') return Number(control.value);
    return control.value;
  };

  form.addEventListener('submit', (e) => e.preventDefault()); // Enter in a field must not reload
  rate.addEventListener('input', () => showRate(rate.value));
  form.addEventListener('change', (e) => {
    const name = e.target?.name;
    if (!name || !(name in DEFAULT_SETTINGS)) return;
    if (name === 'user_height_m') {
      const v = validField(name, height.value);
      if (v === undefined) {
        height.setAttribute('aria-invalid', 'true');
        const msg = `Height must be a number of metres from ${LIMITS.user_height_m.min.toFixed(1)} to ${LIMITS.user_height_m.max.toFixed(1)}; it stays ${store.get().user_height_m.toFixed(2)} m.`;
        if (heightError) heightError.textContent = msg;
        say(msg);
        return;
      }
      height.setAttribute('aria-invalid', 'false');
      if (heightError) heightError.textContent = '';
    }
    store.update({ [name]: read(name) });
    say(store.persisted ? 'Saved.' : 'Applied for this visit; this browser does not allow saving settings.');
  });
  store.subscribe((s) => render(s));
  render(store.get());
  return { render };
}

function setChoice(control, value) {
  if (!control) return;
  if (control instanceof RadioNodeList) {
    for (const r of control) r.checked = r.value === value;
  } else {
    control.value = value;
  }
}
