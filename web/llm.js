// The host side of the vision-LLM link: an OpenAI-compatible chat-completions client, a broker
// that turns the engine's `llm_request` / `llm_cancel` outputs into HTTP calls and feeds back one
// `llm_reply` or `llm_error` input per request, and the camera crops sent with a request.
//
// The engine decides what to ask and parses the answer strictly; this module only carries it.
// It never parses, repairs or guesses at the reply (it removes one surrounding Markdown code
// fence, which some local servers add), and the API key never leaves the request's
// Authorization header: it is not logged, not put in error text and not in anything returned.
// See docs/llm-host.md.

/** Error kinds the engine understands (`llm_error.kind`). */
export const LLM_ERROR_KINDS = Object.freeze(['timeout', 'network', 'http', 'disabled', 'invalid', 'refused']);
/** Per-attempt timeout when the request has no usable `timeout_s`. */
export const DEFAULT_TIMEOUT_S = 8;
/** The engine's input limit for `llm_reply.text` (UTF-8 bytes); longer replies are `invalid`. */
export const MAX_REPLY_BYTES = 64 * 1024;
/** Error messages are cut to this many characters. */
const MAX_MESSAGE_CHARS = 300;
const MIN_TIMEOUT_S = 0.05;
const MAX_TIMEOUT_S = 120;

// ---- pure helpers ------------------------------------------------------------------------------

/**
 * Text that is safe to show, log or hand to the engine: every occurrence of the given secrets,
 * bearer tokens, `sk-...` style keys, key-like URL parameters and URL credentials are replaced
 * by `[redacted]`, and the result is cut to a few hundred characters.
 *
 * ```js
 * redact('401: Incorrect API key provided: sk-abc123***', ['sk-abc123xyz']) // '401: Incorrect API key provided: [redacted]'
 * ```
 * @param {unknown} text
 * @param {string[]} [secrets]
 */
export function redact(text, secrets = []) {
  let s = String(text ?? '');
  for (const secret of secrets) {
    if (typeof secret === 'string' && secret.length > 0) s = s.split(secret).join('[redacted]');
  }
  s = s
    .replace(/\b(Bearer|Basic)\s+[^\s,;"']+/gi, '$1 [redacted]')
    .replace(/\b(?:sk|rk|pk)-[A-Za-z0-9_*-]{3,}/g, '[redacted]')
    .replace(/([?&](?:api[-_]?key|key|token|access_token|auth)=)[^&#\s]+/gi, '$1[redacted]')
    .replace(/\/\/[^/\s:@]+:[^/\s@]+@/g, '//[redacted]@');
  return s.length > MAX_MESSAGE_CHARS ? `${s.slice(0, MAX_MESSAGE_CHARS)}…` : s;
}

/**
 * `${endpoint}/chat/completions` with trailing slashes removed; an endpoint that already ends in
 * `/chat/completions` is kept. Returns null for anything that is not an http(s) URL.
 * @param {string} endpoint
 */
export function chatCompletionsUrl(endpoint) {
  const base = String(endpoint ?? '').trim().replace(/\/+$/, '');
  if (!base) return null;
  let url;
  try {
    url = new URL(base);
  } catch {
    return null;
  }
  if (url.protocol !== 'http:' && url.protocol !== 'https:') return null;
  return /\/chat\/completions$/.test(base) ? base : `${base}/chat/completions`;
}

/**
 * The content with one surrounding Markdown code fence (```json ... ``` or ``` ... ```) removed;
 * anything else verbatim. Nothing inside is touched.
 * @param {string} content
 */
export function stripCodeFence(content) {
  const m = /^\s*```([A-Za-z0-9_+-]*)[ \t]*\r?\n([\s\S]*?)\r?\n?[ \t]*```\s*$/.exec(content) ?? /^\s*```()([^\n`][^\n]*?)```\s*$/.exec(content);
  if (!m || m[2].includes('```')) return content;
  return m[2];
}

/** The per-attempt timeout in seconds for a request (`timeout_s`, clamped; 8 s when absent). */
export function requestTimeout_s(request) {
  const t = Number(request?.timeout_s);
  if (!Number.isFinite(t) || t <= 0) return DEFAULT_TIMEOUT_S;
  return Math.min(MAX_TIMEOUT_S, Math.max(MIN_TIMEOUT_S, t));
}

/**
 * The chat-completions request body for an engine `llm_request`. `images` (data URLs) are
 * attached only when `sendImages` is true; the user text always ends with
 * "Images attached: N of M views.".
 */
export function chatBody(request, { model, schema, images = [], sendImages = false }) {
  const attached = sendImages ? images.filter((u) => typeof u === 'string' && u.startsWith('data:image/')) : [];
  const views = Array.isArray(request.views) ? request.views.length : 0;
  const prompt = String(request.prompt ?? '');
  const text = `${prompt}${prompt === '' || prompt.endsWith('\n') ? '' : '\n'}Images attached: ${attached.length} of ${views} views.`;
  return {
    model,
    messages: [
      { role: 'system', content: String(request.system ?? '') },
      {
        role: 'user',
        content: [{ type: 'text', text }, ...attached.map((url) => ({ type: 'image_url', image_url: { url, detail: 'low' } }))],
      },
    ],
    response_format: { type: 'json_schema', json_schema: { name: request.schema_name, strict: true, schema } },
    temperature: 0,
  };
}

/**
 * The engine input for a 2xx body: `llm_reply` with the message content (one code fence
 * removed), `refused` for a refusal or a content filter, `invalid` for anything that is not a
 * chat completion with a string content (or is longer than the engine accepts).
 */
export function interpretCompletion(id, bodyText) {
  let data;
  try {
    data = JSON.parse(bodyText);
  } catch {
    return llmError(id, 'invalid', 'the reply is not JSON');
  }
  const choice = Array.isArray(data?.choices) ? data.choices[0] : undefined;
  if (!choice || typeof choice !== 'object') return llmError(id, 'invalid', 'the reply is not a chat completion (no choices)');
  const message = choice.message;
  if (typeof message?.refusal === 'string' && message.refusal !== '') return llmError(id, 'refused', `the model refused: ${message.refusal}`);
  if (choice.finish_reason === 'content_filter') return llmError(id, 'refused', 'the reply was stopped by a content filter');
  if (typeof message?.content !== 'string') return llmError(id, 'invalid', 'the reply has no message content string');
  const text = stripCodeFence(message.content);
  const bytes = new TextEncoder().encode(text).length;
  if (bytes > MAX_REPLY_BYTES) return llmError(id, 'invalid', `the reply is ${bytes} bytes, over the ${MAX_REPLY_BYTES} the engine accepts`);
  return { type: 'llm_reply', id, text };
}

function llmError(id, kind, message) {
  return { type: 'llm_error', id, kind, message: String(message).slice(0, 2 * MAX_MESSAGE_CHARS) };
}

/** A short, safe detail from an error body: the `error.code` / `error.type` identifier only. */
function errorCode(bodyText) {
  try {
    const e = JSON.parse(bodyText)?.error;
    const code = e?.code ?? e?.type;
    return typeof code === 'string' && /^[A-Za-z0-9_.-]{1,40}$/.test(code) ? code : null;
  } catch {
    return null;
  }
}

function errorDetail(e) {
  const parts = [e?.message ?? String(e)];
  const c = e?.cause;
  if (c) parts.push(c.code ?? '', c.message ?? String(c));
  return parts.filter(Boolean).join(': ');
}

// ---- the client ------------------------------------------------------------------------------

/**
 * One OpenAI-compatible chat-completions endpoint.
 *
 * ```js
 * const client = new LlmClient({ endpoint: 'http://localhost:11434/v1', model: 'llava', sendImages: false });
 * const input = await client.answer(request, { schema, images }); // llm_reply / llm_error, or null if cancelled
 * ```
 */
export class LlmClient {
  #apiKey;
  #fetch;
  /** id -> { cancelled, abort: (() => void) | null, wake: (() => void) | null } */
  #inFlight = new Map();

  /**
   * @param {{ endpoint: string, model: string, apiKey?: string, sendImages?: boolean,
   *   fetch?: typeof fetch, maxRetries?: number, backoffMs?: number }} opts
   */
  constructor({ endpoint, model, apiKey = '', sendImages = false, fetch = globalThis.fetch, maxRetries = 1, backoffMs = 500 }) {
    this.endpoint = String(endpoint ?? '');
    this.url = chatCompletionsUrl(this.endpoint);
    this.model = String(model ?? '').trim();
    this.sendImages = sendImages === true;
    this.maxRetries = Math.max(0, Math.floor(Number(maxRetries) || 0));
    this.backoffMs = Math.max(0, Number(backoffMs) || 0);
    this.#apiKey = String(apiKey ?? '').trim();
    this.#fetch = fetch;
  }

  /** Whether requests carry an Authorization header (the key itself is never exposed). */
  get hasKey() {
    return this.#apiKey !== '';
  }

  /** What JSON.stringify and the console see: no key. */
  toJSON() {
    return { endpoint: this.endpoint, model: this.model, sendImages: this.sendImages, hasKey: this.hasKey };
  }

  /**
   * Ask the endpoint. Resolves to the one engine input for this request, or null when it was
   * cancelled (nothing is to be sent to the engine). Never rejects for network or server trouble.
   * @param {{ id: number, system: string, prompt: string, schema_name: string, views?: object[], timeout_s?: number }} request
   * @param {{ schema: object, images?: string[] }} opts  `images`: data URLs, used only with sendImages
   */
  async answer(request, { schema, images = [] } = {}) {
    if (!schema || typeof schema !== 'object') throw new TypeError('LlmClient.answer needs the reply schema object');
    const id = request.id;
    if (!this.url || !this.model) return llmError(id, 'disabled', this.url ? 'no model is set' : 'no endpoint (an http or https URL) is set');
    const body = JSON.stringify(chatBody(request, { model: this.model, schema, images, sendImages: this.sendImages }));
    const timeout_s = requestTimeout_s(request);
    const ctl = { cancelled: false, abort: null, wake: null };
    this.cancel(id); // a second request with the same id replaces the first
    this.#inFlight.set(id, ctl);
    try {
      let last = null;
      for (let attempt = 0; attempt <= this.maxRetries; attempt += 1) {
        if (attempt > 0) await this.#sleep(this.backoffMs, ctl);
        if (ctl.cancelled) return null;
        const r = await this.#attempt(id, body, timeout_s, ctl);
        if (ctl.cancelled) return null;
        last = r.input;
        if (!r.retry) return last;
      }
      const tries = this.maxRetries + 1;
      return tries > 1 ? { ...last, message: `${last.message} (${tries} attempts)` } : last;
    } finally {
      if (this.#inFlight.get(id) === ctl) this.#inFlight.delete(id);
    }
  }

  /** Abort request `id` (the attempt in flight and any retry to come). Returns whether it was in flight. */
  cancel(id) {
    const ctl = this.#inFlight.get(id);
    if (!ctl) return false;
    ctl.cancelled = true;
    ctl.abort?.();
    ctl.wake?.();
    this.#inFlight.delete(id);
    return true;
  }

  /** Ids of requests in flight (including ones waiting to retry). */
  inFlightIds() {
    return [...this.#inFlight.keys()];
  }

  async #attempt(id, body, timeout_s, ctl) {
    const ac = new AbortController();
    let timedOut = false;
    ctl.abort = () => ac.abort();
    const timer = setTimeout(() => {
      timedOut = true;
      ac.abort();
    }, timeout_s * 1000);
    const headers = { 'Content-Type': 'application/json' };
    if (this.#apiKey) headers.Authorization = `Bearer ${this.#apiKey}`;
    const fetchFn = this.#fetch; // called unbound: a browser's fetch throws when `this` is not the window
    try {
      const res = await fetchFn(this.url, { method: 'POST', headers, body, signal: ac.signal, cache: 'no-store', credentials: 'omit' });
      const text = await res.text();
      if (!res.ok) {
        const code = errorCode(text);
        const status = `HTTP ${res.status}${res.statusText ? ` ${res.statusText}` : ''}${code ? ` (${code})` : ''}`;
        return { retry: res.status === 429 || res.status >= 500, input: llmError(id, 'http', this.#safe(status)) };
      }
      return { retry: false, input: this.#scrub(interpretCompletion(id, text)) };
    } catch (e) {
      if (timedOut) return { retry: true, input: llmError(id, 'timeout', `no reply within ${timeout_s} s`) };
      return { retry: true, input: llmError(id, 'network', this.#safe(`the request failed: ${errorDetail(e)}`)) };
    } finally {
      clearTimeout(timer);
      ctl.abort = null;
    }
  }

  #sleep(ms, ctl) {
    return new Promise((resolve) => {
      const done = () => {
        clearTimeout(timer);
        ctl.wake = null;
        resolve();
      };
      const timer = setTimeout(done, ms);
      ctl.wake = done;
    });
  }

  #safe(text) {
    return redact(text, [this.#apiKey]);
  }

  /**
   * The key out of what a 2xx answer hands the engine (and so the recording): a server that
   * echoes it in a refusal or in the reply itself must not get it written down. A reply's
   * content is JSON for the engine, so only the key itself is replaced there.
   */
  #scrub(input) {
    if (!this.#apiKey) return input;
    if (input.type === 'llm_reply') return { ...input, text: input.text.split(this.#apiKey).join('[redacted]') };
    return { ...input, message: this.#safe(input.message) };
  }
}

// ---- the broker ------------------------------------------------------------------------------

/**
 * Answers the engine's LLM requests: give it the engine's outputs (`handleOutputs`), it starts a
 * request for each `llm_request` (at most `maxInFlight` at a time, the rest wait in order),
 * aborts on `llm_cancel`, and calls `deliver(input)` once per request that was not cancelled.
 *
 * - `client`: an LlmClient, or null when the user has not enabled the LLM (each request is then
 *   answered at once with `llm_error` kind `disabled`).
 * - `schemaFor(name)`: the reply schema object for `schema_name` (the engine's `llmSchema`).
 * - `imageSource(frame_timestamp_s, box_norm)`: a data URL for a view, or null when the frame
 *   is gone; called only when the client sends images.
 */
export class LlmBroker {
  constructor({ client = null, schemaFor, imageSource = async () => null, deliver, maxInFlight = 2 }) {
    this.client = client;
    this.schemaFor = schemaFor;
    this.imageSource = imageSource;
    this.deliver = deliver;
    this.maxInFlight = Math.max(1, Math.floor(maxInFlight));
    /** Requests waiting for a slot, oldest first. */
    this.queue = [];
    /** id -> { request, client, cancelled } */
    this.active = new Map();
    this.stats = { requested: 0, delivered: 0, cancelled: 0, maxInFlight: 0, deliverFailures: 0 };
    this.idleWaiters = [];
  }

  get enabled() {
    return this.client !== null;
  }

  /** Offer engine outputs (`{ t_s, output }` or bare outputs); returns how many were LLM outputs. */
  handleOutputs(list) {
    let n = 0;
    for (const e of list) if (this.handleOutput(e)) n += 1;
    return n;
  }

  handleOutput(emitted) {
    const out = emitted?.output ?? emitted;
    if (out?.type === 'llm_request') {
      this.request(out);
      return true;
    }
    if (out?.type === 'llm_cancel') {
      this.cancel(out.id);
      return true;
    }
    return false;
  }

  request(request) {
    this.stats.requested += 1;
    if (this.active.has(request.id) || this.queue.some((r) => r.id === request.id)) this.cancel(request.id); // the newest wins
    if (!this.client) {
      this.#deliverSoon(llmError(request.id, 'disabled', 'the vision LLM is not enabled'));
      return;
    }
    this.queue.push(request);
    this.#pump();
  }

  /** Cancel request `id`: drop it if waiting, abort it if in flight; nothing is delivered for it. */
  cancel(id) {
    const dropped = this.#drop(id);
    if (dropped) {
      this.stats.cancelled += 1;
      this.#pump();
    }
    return dropped;
  }

  /** Cancel everything (a new session, a reset); nothing is delivered. */
  cancelAll() {
    for (const id of [...this.queue.map((r) => r.id), ...this.active.keys()]) this.cancel(id);
  }

  /**
   * Use another client (settings changed). With null (disabled), every waiting and in-flight
   * request is answered `disabled` so the engine is not left waiting; otherwise requests in
   * flight finish on the old client and the next ones use the new one.
   */
  setClient(client) {
    this.client = client;
    if (!client) {
      for (const id of [...this.active.keys(), ...this.queue.map((r) => r.id)]) {
        this.#drop(id);
        this.#deliverSoon(llmError(id, 'disabled', 'the vision LLM was turned off'));
      }
    }
    this.#pump();
  }

  #drop(id) {
    const i = this.queue.findIndex((r) => r.id === id);
    if (i >= 0) {
      this.queue.splice(i, 1);
      return true;
    }
    const job = this.active.get(id);
    if (!job) return false;
    job.cancelled = true;
    job.client.cancel(id);
    this.active.delete(id);
    return true;
  }

  /** Resolves when nothing waits or is in flight (tests, shutdown). */
  idle() {
    if (this.queue.length === 0 && this.active.size === 0) return Promise.resolve();
    return new Promise((resolve) => this.idleWaiters.push(resolve));
  }

  #pump() {
    while (this.client && this.active.size < this.maxInFlight && this.queue.length > 0) {
      const request = this.queue.shift();
      const job = { request, client: this.client, cancelled: false };
      this.active.set(request.id, job);
      this.stats.maxInFlight = Math.max(this.stats.maxInFlight, this.active.size);
      this.#run(job);
    }
    this.#settleIdle();
  }

  async #run(job) {
    const { request, client } = job;
    let input;
    try {
      const schema = this.schemaFor(request.schema_name);
      if (!schema || typeof schema !== 'object') {
        input = llmError(request.id, 'disabled', `the host has no reply schema named ${String(request.schema_name)}`);
      } else {
        const images = client.sendImages ? await this.#images(request) : [];
        if (!job.cancelled) input = await client.answer(request, { schema, images });
      }
    } catch (e) {
      input = llmError(request.id, 'disabled', `the host could not make the request: ${redact(errorDetail(e))}`);
    }
    if (this.active.get(request.id) === job) this.active.delete(request.id);
    if (!job.cancelled && input) this.#deliverNow(input);
    this.#pump();
  }

  async #images(request) {
    const views = Array.isArray(request.views) ? request.views : [];
    const urls = await Promise.all(
      views.map(async (v) => {
        try {
          const url = await this.imageSource(v.frame_timestamp_s, v.box_norm);
          return typeof url === 'string' ? url : null;
        } catch {
          return null; // the frame is gone or could not be encoded: the view is skipped
        }
      }),
    );
    return urls.filter((u) => u !== null);
  }

  #deliverSoon(input) {
    // Not from inside the caller's output-draining loop: the next microtask.
    queueMicrotask(() => this.#deliverNow(input));
  }

  #deliverNow(input) {
    try {
      this.deliver(input);
      this.stats.delivered += 1;
    } catch {
      this.stats.deliverFailures += 1;
    }
  }

  #settleIdle() {
    if (this.queue.length > 0 || this.active.size > 0) return;
    const waiters = this.idleWaiters;
    this.idleWaiters = [];
    for (const w of waiters) w();
  }
}

/**
 * The broker a live adapter uses, from the user's settings (web/llm-settings.js). Call
 * `broker.updateSettings(s)` when they change. `deliver(input)` feeds the engine, e.g.
 * `(input) => engine.handleInput(now_s(), input)`; `schemaFor` is the engine's `llmSchema`
 * (a JSON string, parsed here). Recorded sessions carry their replies: a replay needs no broker.
 */
export function createLlmBroker({ settings, schemaFor, imageSource, deliver, fetch = globalThis.fetch, maxInFlight = 2, backoffMs = 500 }) {
  const makeClient = (s) =>
    s?.enabled ? new LlmClient({ endpoint: s.endpoint, model: s.model, apiKey: s.apiKey, sendImages: s.sendImages === true, fetch, backoffMs }) : null;
  const schema = (name) => {
    const s = schemaFor(name);
    return typeof s === 'string' ? JSON.parse(s) : s;
  };
  const broker = new LlmBroker({ client: makeClient(settings), schemaFor: schema, imageSource, deliver, maxInFlight });
  broker.updateSettings = (s) => broker.setClient(makeClient(s));
  return broker;
}

// ---- camera crops ----------------------------------------------------------------------------

/** Growth of the box for context (1.3 = 30% wider and taller), longest output side, JPEG quality. */
export const CROP = Object.freeze({ grow: 1.3, maxSide: 512, minSide: 32, quality: 0.8 });

/**
 * The source rectangle (pixels) of a view's crop and the output size: the box grown by 30%
 * around its centre, at least `minSide` px, clamped to the image, longest side scaled to at most
 * `maxSide`. A missing or unusable box gives the whole frame (`whole: true`).
 */
export function cropRect(width, height, box_norm, { grow = CROP.grow, maxSide = CROP.maxSide, minSide = CROP.minSide } = {}) {
  const W = Math.floor(width);
  const H = Math.floor(height);
  let sx = 0;
  let sy = 0;
  let sw = W;
  let sh = H;
  let whole = true;
  const b = Array.isArray(box_norm) && box_norm.length === 4 ? box_norm.map(Number) : null;
  if (b && b.every(Number.isFinite)) {
    const [x0, y0, x1, y1] = [clamp01(b[0]), clamp01(b[1]), clamp01(b[2]), clamp01(b[3])];
    if (x1 > x0 && y1 > y0) {
      const cx = ((x0 + x1) / 2) * W;
      const cy = ((y0 + y1) / 2) * H;
      const w = Math.min(W, Math.max(minSide, (x1 - x0) * W * grow));
      const h = Math.min(H, Math.max(minSide, (y1 - y0) * H * grow));
      sx = Math.round(Math.min(W - w, Math.max(0, cx - w / 2)));
      sy = Math.round(Math.min(H - h, Math.max(0, cy - h / 2)));
      sw = Math.max(1, Math.min(W - sx, Math.round(w)));
      sh = Math.max(1, Math.min(H - sy, Math.round(h)));
      whole = false;
    }
  }
  const scale = Math.min(1, maxSide / Math.max(sw, sh));
  return { sx, sy, sw, sh, dw: Math.max(1, Math.round(sw * scale)), dh: Math.max(1, Math.round(sh * scale)), whole };
}

function clamp01(v) {
  return Math.min(1, Math.max(0, v));
}

/**
 * A view's JPEG crop as a `data:image/jpeg;base64,...` URL (see cropRect), or null when the
 * source has no pixels. `source`: anything a canvas draws (ImageBitmap, canvas, video, image,
 * VideoFrame) or an ImageData. Uses a document canvas when there is a document, else
 * OffscreenCanvas (workers).
 */
export async function cropToJpegDataUrl(source, box_norm, { quality = CROP.quality, ...opts } = {}) {
  let src = source;
  if (isImageData(source)) {
    src = makeCanvas(source.width, source.height);
    src.getContext('2d').putImageData(source, 0, 0);
  }
  const width = src.videoWidth || src.naturalWidth || src.displayWidth || src.width || 0;
  const height = src.videoHeight || src.naturalHeight || src.displayHeight || src.height || 0;
  if (!(width > 0 && height > 0)) return null;
  const r = cropRect(width, height, box_norm, opts);
  const canvas = makeCanvas(r.dw, r.dh);
  const ctx = canvas.getContext('2d');
  ctx.drawImage(src, r.sx, r.sy, r.sw, r.sh, 0, 0, r.dw, r.dh);
  if (typeof canvas.toDataURL === 'function') return canvas.toDataURL('image/jpeg', quality);
  const blob = await canvas.convertToBlob({ type: 'image/jpeg', quality });
  return `data:image/jpeg;base64,${base64(new Uint8Array(await blob.arrayBuffer()))}`;
}

function isImageData(s) {
  return typeof ImageData !== 'undefined' && s instanceof ImageData;
}

function makeCanvas(w, h) {
  if (typeof document !== 'undefined') {
    const c = document.createElement('canvas');
    c.width = w;
    c.height = h;
    return c;
  }
  return new OffscreenCanvas(w, h);
}

function base64(bytes) {
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

/**
 * The last few camera images by sensor timestamp, for `imageSource`: a live adapter `put`s each
 * frame's image; `imageSource(t, box)` crops the one with that timestamp (within `toleranceS`),
 * or gives null once it has been evicted. Evicted sources with a `close()` (ImageBitmap,
 * VideoFrame) are closed.
 */
export class RecentFrames {
  constructor({ capacity = 8, toleranceS = 0.002, crop = cropToJpegDataUrl } = {}) {
    this.capacity = Math.max(1, capacity);
    this.toleranceS = toleranceS;
    this.crop = crop;
    this.frames = []; // [{ timestamp_s, source }], oldest first
    this.imageSource = (timestamp_s, box_norm) => this.cropAt(timestamp_s, box_norm);
  }

  put(timestamp_s, source) {
    this.frames.push({ timestamp_s, source });
    while (this.frames.length > this.capacity) this.frames.shift().source?.close?.();
  }

  get(timestamp_s) {
    let best = null;
    for (const f of this.frames) {
      const d = Math.abs(f.timestamp_s - timestamp_s);
      if (d <= this.toleranceS && (!best || d < Math.abs(best.timestamp_s - timestamp_s))) best = f;
    }
    return best?.source ?? null;
  }

  async cropAt(timestamp_s, box_norm) {
    const source = this.get(timestamp_s);
    return source ? this.crop(source, box_norm) : null;
  }

  clear() {
    for (const f of this.frames) f.source?.close?.();
    this.frames = [];
  }
}
