// Recordings of live sessions: every live session keeps one (web/live.js's Recorder); when it
// stops, the user is offered a download (.mcap, a Blob URL with a timestamped name), "Save on
// the phone" inside the iOS host, and "Open in the player", which replays it on the player
// screen through the same Playback path as any session file.
//
// Also a source that plays a recording back *as live sensors* (`?live=<path>` on the guide
// screen): its inputs are fed to a live session on their recorded times, so the live path can
// be tried and tested at a desktop with a real phone's data.

/** `touvigation-<source>-2026-12-14T18-54-05.mcap` (local time; no characters that file systems refuse). */
export function recordingName(date = new Date(), source = 'live') {
  const p = (n) => String(n).padStart(2, '0');
  const stamp = `${date.getFullYear()}-${p(date.getMonth() + 1)}-${p(date.getDate())}T${p(date.getHours())}-${p(date.getMinutes())}-${p(date.getSeconds())}`;
  const tag = String(source).toLowerCase().replace(/[^a-z0-9]+/g, '-').replace(/^-|-$/g, '') || 'live';
  return `touvigation-${tag}-${stamp}.mcap`;
}

function sizeText(bytes) {
  if (bytes >= 1e6) return `${(bytes / 1e6).toFixed(1)} MB`;
  if (bytes >= 1e3) return `${Math.round(bytes / 1e3)} kB`;
  return `${bytes} bytes`;
}

/**
 * The "Recording" box (markup in index.html): `root` holds `[data-part=summary]`, the download
 * link `[data-part=download]`, the buttons `[data-part=save-phone]` and `[data-part=open]`, and a
 * polite status line `[data-part=status]`.
 */
export class RecordingOffer {
  /**
   * @param {HTMLElement} root
   * @param {{ onOpenInPlayer(bytes: Uint8Array, name: string): void, saveOnPhone?: ((bytes: Uint8Array, name: string) => unknown) | null, urls?: typeof URL }} opts
   */
  constructor(root, { onOpenInPlayer, saveOnPhone = null, urls = URL }) {
    this.root = root;
    this.urls = urls;
    this.onOpenInPlayer = onOpenInPlayer;
    this.saveOnPhone = saveOnPhone;
    const part = (name) => root.querySelector(`[data-part="${name}"]`);
    this.els = { summary: part('summary'), download: part('download'), savePhone: part('save-phone'), open: part('open'), status: part('status') };
    this.current = null; // { bytes, name, url }
    this.els.open.addEventListener('click', () => {
      if (this.current) this.onOpenInPlayer(this.current.bytes, this.current.name);
    });
    this.els.savePhone.addEventListener('click', () => this.save());
  }

  /** Offer `bytes` (the previous offer's Blob URL is released). */
  show(bytes, { name, duration_s, inputs }) {
    this.clear();
    const url = this.urls.createObjectURL(new Blob([bytes], { type: 'application/octet-stream' }));
    this.current = { bytes, name, url };
    this.els.download.href = url;
    this.els.download.download = name;
    this.els.summary.textContent = `${name}: ${duration_s.toFixed(1)} s, ${inputs} inputs, ${sizeText(bytes.length)}.`;
    this.els.savePhone.hidden = typeof this.saveOnPhone !== 'function';
    this.root.hidden = false;
  }

  /** A sentence instead of an offer (the recording failed); the box stays visible. */
  showFailure(message) {
    this.clear();
    this.els.summary.textContent = message;
    for (const el of [this.els.download, this.els.savePhone, this.els.open]) el.hidden = true;
    this.root.hidden = false;
  }

  clear() {
    if (this.current?.url) this.urls.revokeObjectURL(this.current.url);
    this.current = null;
    this.els.download.removeAttribute('href');
    this.els.status.textContent = '';
    this.els.download.hidden = false;
    this.els.open.hidden = false;
    this.root.hidden = true;
  }

  async save() {
    const c = this.current;
    if (!c || typeof this.saveOnPhone !== 'function') return;
    this.say('Saving on the phone…');
    try {
      await this.saveOnPhone(c.bytes, c.name);
      this.say(`Saved ${c.name} on the phone.`);
    } catch (e) {
      this.say(`Could not save on the phone: ${e instanceof Error ? e.message : String(e)}.`);
    }
  }

  say(text) {
    this.els.status.textContent = text;
  }
}

/**
 * A recorded session's inputs fed to a live session on their own times (at `speed`× wall
 * time), as if the phone were sending them. Needs the package's `sessionInputs`.
 */
export class RecordingSource {
  static available(pkg) {
    return typeof pkg?.sessionInputs === 'function';
  }

  constructor({ pkg, session, bytes, name = 'recording', speed = 1, onEnded = () => {}, onError = () => {} }) {
    this.kind = 'recording';
    this.label = `recorded sensors from ${name}${speed !== 1 ? ` at ${speed}×` : ''}`;
    this.pkg = pkg;
    this.session = session;
    this.bytes = bytes;
    this.name = name;
    this.speed = Number.isFinite(speed) && speed > 0 ? Math.min(speed, 16) : 1;
    this.onEnded = onEnded;
    this.onError = onError;
    this.inputs = [];
    this.next = 0;
    this.t_s = 0;
    this.lastWallMs = null;
    this.running = false;
  }

  clock_s() {
    return this.t_s;
  }

  description() {
    return `Live session fed from the recording ${this.name}`;
  }

  async start() {
    if (!RecordingSource.available(this.pkg)) throw new Error('this build of the engine cannot read a recording’s inputs (pkg/ has no sessionInputs)');
    const parsed = this.pkg.sessionInputs(this.bytes); // throws the engine's reason for a bad file
    this.inputs = parsed.inputs ?? [];
    this.next = 0;
    this.running = true;
  }

  stop() {
    this.running = false;
  }

  tick(nowMs) {
    if (!this.running) return;
    if (this.lastWallMs === null) {
      this.lastWallMs = nowMs;
      return;
    }
    const dt_s = Math.min(0.5, Math.max(0, (nowMs - this.lastWallMs) / 1000)) * this.speed;
    this.lastWallMs = nowMs;
    this.t_s += dt_s;
    try {
      while (this.next < this.inputs.length && this.inputs[this.next].t_s <= this.t_s) {
        const { t_s, input, depth_m, confidence } = this.inputs[this.next++];
        if (input?.type === 'frame') this.session.frame(t_s, input, depth_m ?? null, confidence ?? null);
        else this.session.input(t_s, input);
      }
    } catch (e) {
      this.running = false;
      this.onError(`Feeding the recording stopped: ${e instanceof Error ? e.message : String(e)}.`);
      return;
    }
    if (this.next >= this.inputs.length) {
      this.running = false;
      this.onEnded();
    }
  }
}
