// A seeded, structure-aware fuzzer for the iOS bridge's decoders (web/ios-bridge.js,
// docs/bridge.md): `decodeHostMessage`, `decodeBase64` and `decodeDepthPayload`.
//
// Case `i` of seed `s` is a pure function of `(s, i)` (`generateCase`), so a failure found at
// iteration 734512 of a long run is reproduced alone: `node scripts/fuzz-bridge.mjs --seed s
// --show 734512`. A case is a valid message of one of the twelve host message types, then (most
// of the time) mutated: fields dropped or added (`__proto__`, `constructor`, ...), values of the
// wrong type, NaN / Infinity / -0 / huge numbers, long strings and arrays (bounded just past the
// decoder's limits), nested junk, a changed `type`; then sent as an object, as its JSON text,
// truncated or garbled JSON text, random bytes, or replaced by null / a number / an array /
// something hostile (a throwing getter, a Proxy, a cycle). Some cases feed `decodeBase64` and
// `decodeDepthPayload` directly.
//
// `checkCase` runs one case and returns `{ outcome, violations }`. The properties:
//  - nothing throws: the decoders' documented failure is a `{ error }` result (null for
//    `decodeBase64`), never an exception;
//  - every rejection is one of the decoder's own reasons: a field that is not what docs/bridge.md
//    says (its `Malformed`), bad JSON, too long, not an object, no type, an unknown type. The
//    catch-all "message could not be read" (an exception inside a decoder: a TypeError is a bug)
//    is allowed only for hostile inputs that throw themselves;
//  - a valid message decodes, to its kind, and its JSON text decodes to the same result;
//  - what a decoded message holds has the documented shape: finite numbers where docs/bridge.md
//    says numbers, whole numbers where it says int, only the documented keys, no object shared
//    with the input (the engine never gets the host's objects);
//  - the input is not changed, and Object.prototype / Array.prototype get no new properties.
//
// `runFuzz` drives `iterations` cases and counts outcomes (scripts/fuzz-bridge.mjs,
// tests/browser/bridge-fuzz.test.mjs).

import { decodeBase64, decodeDepthPayload, decodeHostMessage, encodeBase64 } from '../../web/ios-bridge.js';

export const MESSAGE_TYPES = Object.freeze(['hello', 'accessibility', 'frame', 'detections', 'hand_pose', 'steps', 'speech_result', 'speech_state', 'session_state', 'error', 'recording_saved', 'input']);
const KIND_OF_TYPE = { error: 'host_error', detections: 'input', hand_pose: 'input', steps: 'input', input: 'input' };
const PASSTHROUGH_INPUTS = ['target', 'settings', 'user_command', 'detections', 'hand_pose', 'steps', 'llm_reply', 'llm_error'];
const CAPABILITIES = ['depth_url', 'base64', 'detector', 'hand_pose', 'pedometer', 'speech_recognition', 'speech_synthesis', 'haptics'];
const TRACKING = ['normal', 'limited', 'not_available'];
const LANGUAGES = ['en', 'zh'];
const BYTES_PER_PIXEL = { float32: 4, uint16_mm: 2 };
/** The decoder's structural limits (web/ios-bridge.js), probed just past them. */
const LIMITS = { text: 64 * 1024, items: 4096, joints: 64, message: 8 << 20 };
/** Keys that attack prototypes or shadow built-ins. */
const EVIL_KEYS = ['__proto__', 'constructor', 'prototype', 'toString', 'valueOf', 'hasOwnProperty', 'toJSON', 'then', 'length', 'type', 'polluted'];
const EDGE_NUMBERS = [NaN, Infinity, -Infinity, -0, 0, -1, 1e308, -1e308, Number.MAX_VALUE, Number.MIN_VALUE, 5e-324, 2 ** 53, 2 ** 53 + 2, -(2 ** 53), Number.MAX_SAFE_INTEGER, 2 ** 31, 2 ** 32, -(2 ** 31), 0.5, 1.5, 16_384, 16_385, 1 << 20, 1e21, 1e-7];
const NEAR_WORDS = ['', ' ', 'Normal', 'normal ', 'NORMAL', 'en-US', 'EN', 'zh-CN', 'float64', 'uint16', 'Float32', 'true', 'false', 'null', '0', '1', 'NaN', 'undefined', 'left ', 'unknown', 'hello', 'frame', 'input', '__proto__', 'constructor', 'prototype', 'toString', 'touvigation-depth:', 'touvigation-depth://frame/1', '//evil.example/x', 'https://evil.example/depth', 'javascript:alert(1)', '/\\evil', 'data:,x', '\u0000', '\ud800', '\u202e', '../../etc/passwd', '%00', '{}', '[]'];

// ---- the random source --------------------------------------------------------------------

/** splitmix32: small, fast and good enough to spread one seed over many cases. */
export class Rng {
  constructor(seed) {
    this.state = seed >>> 0;
  }

  u32() {
    this.state = (this.state + 0x9e3779b9) >>> 0;
    let z = this.state;
    z = Math.imul(z ^ (z >>> 16), 0x85ebca6b);
    z = Math.imul(z ^ (z >>> 13), 0xc2b2ae35);
    return (z ^ (z >>> 16)) >>> 0;
  }

  /** [0, 1) */
  float() {
    return this.u32() / 4294967296;
  }

  /** A whole number in [lo, hi]. */
  int(lo, hi) {
    return lo + Math.floor(this.float() * (hi - lo + 1));
  }

  chance(p) {
    return this.float() < p;
  }

  pick(list) {
    return list[Math.floor(this.float() * list.length)];
  }

  /** A number in [lo, hi). */
  range(lo, hi) {
    return lo + this.float() * (hi - lo);
  }
}

/** The generator for case `index` of `seed`: independent of every other case. */
export function caseRng(seed, index) {
  const r = new Rng((seed >>> 0) ^ Math.imul(index >>> 0, 0x27d4eb2d));
  r.u32();
  return new Rng(r.u32() ^ (index / 4294967296) >>> 0);
}

// ---- valid messages ----------------------------------------------------------------------

const CHARS = 'abcdefghijklmnopqrstuvwxyz ABCDEFGHIJ0123456789.,-_:/\'"\\\n\t{}[]é中文杯🙂\u0000\u001f\u2028';

function randomText(rng, max = 24) {
  let s = '';
  const n = rng.int(0, max);
  for (let i = 0; i < n; i++) s += rng.chance(0.03) ? String.fromCharCode(rng.int(0xd800, 0xdfff)) : rng.pick(CHARS);
  return s;
}

function word(rng, n = 12) {
  let s = '';
  const len = rng.int(1, n);
  for (let i = 0; i < len; i++) s += rng.pick('abcdefghijklmnopqrstuvwxyz0123456789');
  return s;
}

function randomBytes(rng, n) {
  const b = new Uint8Array(n);
  for (let i = 0; i < n; i++) b[i] = rng.u32() & 0xff;
  return b;
}

const time = (rng) => (rng.chance(0.1) ? 0 : rng.range(0, 1e6));
const unit = (rng) => rng.float();
const box = (rng) => {
  const x = unit(rng) * 0.5;
  const y = unit(rng) * 0.5;
  return [x, y, x + unit(rng) * 0.5, y + unit(rng) * 0.5];
};

/** A depth block and, for the inline fallback, the bytes it carries (for checking the decode). */
function validDepth(rng, seq) {
  const width_px = rng.int(1, 12);
  const height_px = rng.int(1, 9);
  const format = rng.pick(['float32', 'uint16_mm']);
  if (rng.chance(0.5)) {
    const url = rng.chance(0.7) ? `touvigation-depth://frame/${seq}` : `/__fake_depth/${seq}`;
    const depth = { width_px, height_px, format, url };
    if (rng.chance(0.6)) depth.confidence = rng.chance(0.5);
    return { depth, bytes: null };
  }
  const pixels = width_px * height_px;
  const depthBytes = randomBytes(rng, pixels * BYTES_PER_PIXEL[format]);
  const depth = { width_px, height_px, format, depth_base64: encodeBase64(depthBytes) };
  let confidenceBytes = null;
  if (rng.chance(0.5)) {
    confidenceBytes = randomBytes(rng, pixels).map((b) => b % 3);
    depth.confidence_base64 = encodeBase64(confidenceBytes);
  }
  return { depth, bytes: { depth: depthBytes, confidence: confidenceBytes } };
}

function validPassthrough(rng) {
  const type = rng.pick(PASSTHROUGH_INPUTS);
  switch (type) {
    case 'target':
      return { type, label: word(rng), min_m: [-0.1, 0.7, -1.5], max_m: [0.1, 0.9, -1.3] };
    case 'settings':
      return rng.chance(0.5) ? { type, llm_enabled: rng.chance(0.5) } : { type, user_height_m: rng.range(1, 2.3), language: rng.pick(LANGUAGES), speech_rate: rng.range(0.25, 4) };
    case 'user_command':
      return { type, text: randomText(rng, 40), source: rng.pick(['voice', 'typed', 'button']) };
    case 'detections':
      return { type, frame_timestamp_s: time(rng), items: [{ label: word(rng), score: unit(rng), box_norm: box(rng) }] };
    case 'hand_pose':
      return { type, frame_timestamp_s: time(rng), joints: Array.from({ length: 21 }, () => ({ x: unit(rng), y: unit(rng), confidence: unit(rng) })) };
    case 'steps':
      return { type, cumulative: rng.int(0, 10_000) };
    case 'llm_reply':
      return { type, id: rng.int(0, 100), text: JSON.stringify({ label: word(rng), confidence: unit(rng) }) };
    default:
      return { type, id: rng.int(0, 100), kind: rng.pick(['timeout', 'network', 'http', 'disabled', 'invalid', 'refused']), message: randomText(rng) };
  }
}

/** `{ message, bytes }`: a message every field of which docs/bridge.md allows. */
function validMessage(rng, type) {
  const t = time(rng);
  switch (type) {
    case 'hello': {
      const m = { type, protocol_version: rng.chance(0.9) ? 1 : rng.int(0, 5), host: 'touvigation-ios', host_version: `1.${rng.int(0, 9)} (${rng.int(1, 99)})` };
      if (rng.chance(0.9)) m.host_time_s = t;
      if (rng.chance(0.9)) m.capabilities = Object.fromEntries(CAPABILITIES.filter(() => rng.chance(0.7)).map((c) => [c, rng.chance(0.7)]));
      if (rng.chance(0.5)) m.voiceover_running = rng.chance(0.5);
      return { message: m };
    }
    case 'accessibility':
      return { message: { type, voiceover_running: rng.chance(0.5) } };
    case 'frame': {
      const seq = rng.int(0, 1e6);
      const w = rng.int(1, 1920);
      const h = rng.int(1, 1440);
      const m = {
        type,
        seq,
        host_time_s: t,
        timestamp_s: t,
        world_from_camera: { position_m: [rng.range(-5, 5), rng.range(0, 2), rng.range(-5, 5)], orientation_xyzw: [0, rng.range(-1, 1), 0, rng.range(-1, 1)] },
        intrinsics: { fx: rng.range(100, 2000), fy: rng.range(100, 2000), cx: w / 2, cy: h / 2, width_px: w, height_px: h },
        tracking: rng.pick(TRACKING),
      };
      if (rng.chance(0.6)) {
        const { depth, bytes } = validDepth(rng, seq);
        m.depth = depth;
        return { message: m, bytes };
      }
      if (rng.chance(0.2)) m.depth = null;
      return { message: m };
    }
    case 'detections':
      return { message: { type, host_time_s: t, frame_timestamp_s: t, items: Array.from({ length: rng.int(0, 5) }, () => ({ label: word(rng), score: unit(rng), box_norm: box(rng) })) } };
    case 'hand_pose': {
      const m = { type, host_time_s: t, frame_timestamp_s: t, joints: Array.from({ length: 21 }, (_, i) => ({ name: `VNHLK${i}`, x: unit(rng), y: unit(rng), confidence: unit(rng) })) };
      if (rng.chance(0.7)) m.chirality = rng.pick(['left', 'right', 'unknown']);
      if (rng.chance(0.5)) m.origin = rng.pick(['bottom_left', 'top_left']);
      return { message: m };
    }
    case 'steps':
      return { message: { type, host_time_s: t, cumulative: rng.int(0, 100_000) } };
    case 'speech_result': {
      const m = { type, host_time_s: t, text: randomText(rng, 60), final: rng.chance(0.5), language: rng.pick(LANGUAGES) };
      if (rng.chance(0.5)) m.confidence = unit(rng);
      return { message: m };
    }
    case 'speech_state': {
      const m = { type, recognition: rng.pick(['idle', 'listening', 'unavailable', 'not_authorized']) };
      if (rng.chance(0.7)) m.speaking = rng.chance(0.5);
      if (rng.chance(0.5)) m.language = rng.pick(LANGUAGES);
      if (rng.chance(0.3)) m.reason = randomText(rng);
      if (rng.chance(0.5)) m.host_time_s = t;
      return { message: m };
    }
    case 'session_state': {
      const m = { type, state: rng.pick(['running', 'paused', 'stopped']) };
      if (rng.chance(0.8)) m.reason = rng.pick(['started', 'resumed', 'screen_locked', 'backgrounded', 'ar_interrupted', 'requested', 'ended', word(rng)]);
      if (rng.chance(0.5)) m.host_time_s = t;
      return { message: m };
    }
    case 'error': {
      const m = { type, code: rng.pick(['camera_denied', 'lidar_unavailable', 'ar_failed', 'bad_message', word(rng)]) };
      if (rng.chance(0.8)) m.message = randomText(rng, 80);
      if (rng.chance(0.7)) m.fatal = rng.chance(0.3);
      if (rng.chance(0.3)) m.host_time_s = t;
      return { message: m };
    }
    case 'recording_saved':
      return { message: { type, name: `touvigation-${word(rng)}.mcap`, size_bytes: rng.int(0, 1e9) } };
    default:
      return { message: { type: 'input', host_time_s: t, input: validPassthrough(rng) } };
  }
}

// ---- mutations ---------------------------------------------------------------------------

/** A value of any shape, nested at most `depth` deep. */
function junk(rng, depth = 3) {
  const r = rng.int(0, depth > 0 ? 15 : 11);
  switch (r) {
    case 0: return null;
    case 1: return undefined;
    case 2: return rng.chance(0.5);
    case 3: return rng.pick(EDGE_NUMBERS);
    case 4: return rng.range(-1e6, 1e6);
    case 5: return rng.pick(NEAR_WORDS);
    case 6: return randomText(rng);
    case 7: return String(rng.pick(EDGE_NUMBERS));
    case 8: return rng.int(-1000, 1e6);
    case 9: return rng.pick([[], {}, [[]], [null], { length: 3 }, Object.create(null)]);
    case 10: return rng.pick(MESSAGE_TYPES);
    case 11: return new Array(rng.int(1, 5)); // holes
    case 12: return Array.from({ length: rng.int(0, 6) }, () => junk(rng, depth - 1));
    case 13: {
      const o = {};
      for (let i = rng.int(0, 4); i > 0; i--) setOwn(o, rng.chance(0.3) ? rng.pick(EVIL_KEYS) : word(rng, 6), junk(rng, depth - 1));
      return o;
    }
    case 14: return { __proto__: null, type: rng.pick(MESSAGE_TYPES), [word(rng, 4)]: junk(rng, depth - 1) };
    default: return nest(rng, rng.int(2, 40));
  }
}

/** A value nested `n` deep (arrays and objects alternating). */
function nest(rng, n) {
  let v = rng.pick([0, 'x', null, NaN]);
  for (let i = 0; i < n; i++) v = i % 2 ? [v] : { a: v };
  return v;
}

/** An own data property, even for `__proto__` (plain assignment would set the prototype); not an array's length. */
function setOwn(o, key, value) {
  if (Array.isArray(o) && key === 'length') return;
  Object.defineProperty(o, key, { value, writable: true, enumerable: true, configurable: true });
}

/** Remove item `i` (by hand: splice consults `constructor`, which a mutation may have replaced). */
function removeAt(a, i) {
  for (let j = i; j < a.length - 1; j++) a[j] = a[j + 1];
  a.length = Math.max(0, a.length - 1);
}

/** Every `{ parent, key }` slot in the message, at most 6 deep and 400 slots (long arrays are sampled). */
function slots(root) {
  const out = [];
  const walk = (node, depth) => {
    if (depth > 6 || out.length > 400) return;
    const keys = Array.isArray(node) ? Array.from({ length: Math.min(node.length, 24) }, (_, i) => i) : Object.keys(node);
    for (const key of keys) {
      out.push({ parent: node, key });
      const v = node[key];
      if (v !== null && typeof v === 'object' && !ArrayBuffer.isView(v)) walk(v, depth + 1);
    }
  };
  walk(root, 0);
  return out;
}

function containers(root) {
  const out = [root];
  for (const { parent, key } of slots(root)) {
    const v = parent[key];
    if (v !== null && typeof v === 'object') out.push(v);
  }
  return out;
}

function bigString(rng) {
  // Just under and just past the decoder's text limit; rare, so a run stays fast.
  return 'x'.repeat(rng.pick([LIMITS.text, LIMITS.text + 1, 1024, 1025, 4097, 64, 65, 128, 129, 2049]));
}

function bigArray(rng) {
  const n = rng.pick([21, 22, 64, 65, 257, LIMITS.items, LIMITS.items + 1]);
  // Long lists of numbers; objects only in the short ones (each is checked on its own: slow).
  const item = n > 65 || rng.chance(0.5) ? rng.range(0, 1) : { label: 'a', score: 0.5, box_norm: [0, 0, 1, 1] };
  return new Array(n).fill(item);
}

/** Apply one mutation in place (or return a replacement for the whole message); its name goes to `log`. */
function mutate(rng, m, log) {
  const all = slots(m);
  const slot = all.length ? rng.pick(all) : null;
  const r = rng.int(0, 13);
  if (r === 0 && slot) {
    log.push(`drop ${String(slot.key)}`);
    if (Array.isArray(slot.parent) && rng.chance(0.5)) removeAt(slot.parent, slot.key);
    else delete slot.parent[slot.key];
  } else if (r <= 3 && slot) {
    log.push(`junk ${String(slot.key)}`);
    slot.parent[slot.key] = junk(rng);
  } else if (r === 4 && slot) {
    log.push(`edge number ${String(slot.key)}`);
    slot.parent[slot.key] = rng.pick(EDGE_NUMBERS);
  } else if (r === 5 && slot) {
    log.push(`near word ${String(slot.key)}`);
    slot.parent[slot.key] = rng.pick(NEAR_WORDS);
  } else if (r === 6) {
    const target = rng.pick(containers(m));
    const key = rng.pick(EVIL_KEYS);
    log.push(`add ${key}`);
    if (key === '__proto__' && rng.chance(0.5)) {
      // A prototype swap on the host's object: inherited fields must not confuse the decoder.
      Object.setPrototypeOf(target, rng.chance(0.5) ? null : { polluted: 'yes', type: rng.pick(MESSAGE_TYPES), host_time_s: 1 });
    } else {
      setOwn(target, key, rng.chance(0.5) ? { polluted: 'yes' } : junk(rng));
    }
  } else if (r === 7) {
    const target = rng.pick(containers(m));
    const key = word(rng, 8);
    log.push(`add ${key}`);
    if (Array.isArray(target)) Array.prototype.push.call(target, junk(rng));
    else target[key] = junk(rng);
  } else if (r === 8) {
    log.push('retype');
    m.type = rng.chance(0.7) ? rng.pick(MESSAGE_TYPES) : rng.pick(NEAR_WORDS);
  } else if (r === 9 && slot) {
    const arrays = all.filter((s) => Array.isArray(s.parent[s.key]));
    const a = arrays.length ? rng.pick(arrays) : slot;
    log.push(`resize ${String(a.key)}`);
    const v = a.parent[a.key];
    if (Array.isArray(v) && rng.chance(0.6)) {
      if (rng.chance(0.3)) v.length = rng.int(0, v.length + 3); // shorter, or longer with holes
      else if (rng.chance(0.5)) Array.prototype.push.call(v, junk(rng)); // its prototype may be gone
      else delete v[rng.int(0, Math.max(0, v.length - 1))];
    } else {
      a.parent[a.key] = rng.chance(0.05) ? bigArray(rng) : Array.from({ length: rng.int(0, 8) }, () => junk(rng, 1));
    }
  } else if (r === 10 && slot && rng.chance(0.1)) {
    log.push(`big string ${String(slot.key)}`);
    slot.parent[slot.key] = bigString(rng);
  } else if (r === 11 && slot) {
    log.push(`nest ${String(slot.key)}`);
    slot.parent[slot.key] = rng.chance(0.01) ? nest(rng, 20_000) : nest(rng, rng.int(1, 200));
  } else if (r === 12 && slot) {
    log.push(`stringify ${String(slot.key)}`);
    slot.parent[slot.key] = jsonText(slot.parent[slot.key]) ?? 'undefined';
  } else {
    log.push('shuffle');
    const keys = Object.keys(m);
    const copy = { ...m };
    for (const k of keys) delete m[k];
    for (const k of keys.sort(() => rng.float() - 0.5)) m[k] = copy[k];
  }
}

/** Replaces the whole message with something that is not one (null, numbers, arrays, ...). */
function notAMessage(rng, m) {
  return rng.pick([
    () => null,
    () => undefined,
    () => rng.pick(EDGE_NUMBERS),
    () => true,
    () => [m],
    () => [],
    () => 10n,
    () => Symbol('m'),
    () => () => m,
    () => new Date(0),
    () => new Map([['type', 'steps']]),
    () => new Uint8Array(8),
    () => Object.assign(Object.create(null), m),
    () => 'null',
    () => '123',
    () => '"steps"',
    () => '[]',
    () => '',
    () => 'true',
  ])();
}

function randomByteString(rng) {
  let s = '';
  for (let i = rng.int(0, 64); i > 0; i--) s += String.fromCharCode(rng.chance(0.9) ? rng.int(0, 255) : rng.int(0, 0xffff));
  return s;
}

/**
 * Inputs that throw by themselves (a getter, a Proxy, a `toJSON`) or cannot be copied (a cycle,
 * a BigInt): the decoder must still answer `{ error }`.
 */
function hostile(rng, m) {
  switch (rng.int(0, 5)) {
    case 0: {
      const key = rng.pick(['type', ...Object.keys(m)]);
      Object.defineProperty(m, key, { get() { throw new Error('getter'); }, enumerable: true });
      return { input: m, name: `throwing getter ${key}` };
    }
    case 1:
      return { input: new Proxy(m, { get() { throw new TypeError('proxy'); } }), name: 'throwing proxy' };
    case 2: {
      const input = { type: 'input', host_time_s: 1, input: { type: 'settings' } };
      input.input.self = input.input;
      return { input, name: 'cyclic passthrough' };
    }
    case 3:
      return { input: { type: 'input', host_time_s: 1, input: { type: 'steps', cumulative: 10n } }, name: 'bigint passthrough' };
    case 4:
      return { input: { type: 'input', host_time_s: 1, input: { type: 'settings', toJSON() { throw new Error('toJSON'); } } }, name: 'throwing toJSON' };
    default: {
      const input = { ...m };
      Object.defineProperty(input, rng.pick(Object.keys(m)), { get: () => Symbol('x'), enumerable: true });
      return { input, name: 'symbol getter' };
    }
  }
}

/** JSON text, or null where there is none (a 20000-deep value overflows JSON.stringify's stack). */
function jsonText(v) {
  try {
    return JSON.stringify(v) ?? null;
  } catch {
    return null;
  }
}

/** A case for `decodeHostMessage`. */
function messageCase(rng) {
  const type = rng.pick(MESSAGE_TYPES);
  const { message, bytes } = validMessage(rng, type);
  const mutations = [];
  const r = rng.float();
  if (r < 0.15) {
    // Valid, as an object or as JSON text.
    const json = rng.chance(0.3);
    return { target: 'message', type, valid: true, hostile: false, wrapper: json ? 'json' : 'object', input: json ? JSON.stringify(message) : message, message, bytes, mutations };
  }
  if (r < 0.17) {
    const h = hostile(rng, message);
    return { target: 'message', type, valid: false, hostile: true, wrapper: 'hostile', input: h.input, mutations: [h.name] };
  }
  let m = message;
  for (let n = rng.int(1, 3); n > 0; n--) mutate(rng, m, mutations);
  const w = rng.float();
  let wrapper = w < 0.2 ? 'json' : w < 0.26 ? 'json-truncated' : w < 0.29 ? 'json-garbled' : w < 0.31 ? 'json-proto' : w < 0.34 ? 'bytes' : w < 0.39 ? 'not-a-message' : w < 0.39002 ? 'oversize' : 'object';
  const text = wrapper.startsWith('json') || wrapper === 'oversize' ? jsonText(m) : '';
  if (text === null) wrapper = 'object'; // no JSON text for this one (nested too deep)
  let input = m;
  switch (wrapper) {
    case 'json':
      input = text;
      break;
    case 'json-truncated':
      input = text.slice(0, rng.int(0, Math.max(0, text.length - 1)));
      break;
    case 'json-garbled': {
      const at = rng.int(0, text.length);
      input = text.slice(0, at) + randomByteString(rng).slice(0, 4) + text.slice(at + 1);
      break;
    }
    case 'json-proto':
      input = `{"__proto__":{"polluted":"yes","type":"steps"},"constructor":{"prototype":{"polluted":"yes"}},${text.startsWith('{') ? text.slice(1) : '"x":1}'}`;
      break;
    case 'bytes':
      input = randomByteString(rng);
      break;
    case 'not-a-message':
      input = notAMessage(rng, m);
      break;
    case 'oversize':
      input = text + ' '.repeat(LIMITS.message);
      break;
    default:
      break;
  }
  if (wrapper === 'object' && rng.chance(0.02)) {
    m = Object.assign(Object.create(null), m); // a host object without a prototype
    input = m;
  }
  return { target: 'message', type, valid: false, hostile: false, wrapper, input, mutations };
}

/** A case for `decodeBase64`: valid base64 (of known bytes), base64 with faults, or not a string. */
function base64Case(rng) {
  const bytes = randomBytes(rng, rng.int(0, 40));
  const text = encodeBase64(bytes);
  const r = rng.int(0, 7);
  if (r <= 2) return { target: 'base64', type: 'base64', input: text, bytes, mutations: [] };
  if (r === 3) return { target: 'base64', type: 'base64', input: rng.pick([null, undefined, 12, [], {}, new Uint8Array(3), 10n]), mutations: ['not a string'] };
  if (r === 4) return { target: 'base64', type: 'base64', input: randomByteString(rng), mutations: ['random bytes'] };
  if (r === 5) return { target: 'base64', type: 'base64', input: text.replace(/=+$/, ''), bytes, mutations: ['no padding'] };
  if (r === 6) {
    const at = rng.int(0, text.length);
    return { target: 'base64', type: 'base64', input: text.slice(0, at) + rng.pick([' ', '\n', '\t', '-', '_', '.', '=', '==', '中', '\u0000', '%']) + text.slice(at), mutations: ['inserted character'] };
  }
  return { target: 'base64', type: 'base64', input: text.slice(0, rng.int(0, text.length)), mutations: ['truncated'] };
}

/** What decodeDepthPayload may decode: a known format and a whole, positive size of at most 1 Mpx. */
function describesDepth(d) {
  return d !== null && typeof d === 'object' && typeof d.format === 'string' && Object.hasOwn(BYTES_PER_PIXEL, d.format) && isCount(d.width_px, 1) && isCount(d.height_px, 1) && d.width_px * d.height_px <= 1 << 20;
}

/** A case for `decodeDepthPayload`: a (mostly) well-formed description and bytes of some size and kind. */
function depthPayloadCase(rng) {
  const format = rng.pick(['float32', 'uint16_mm']);
  const depth = { format, width_px: rng.int(1, 10), height_px: rng.int(1, 8), confidence: rng.chance(0.5) };
  const mutations = [];
  if (rng.chance(0.25)) {
    const key = rng.pick(['format', 'width_px', 'height_px', 'confidence']);
    depth[key] = junk(rng, 1);
    mutations.push(`junk ${key}`);
  }
  // A size that fits the description half of the time (junk in it fits nothing: a few bytes).
  const expected = describesDepth(depth) ? depth.width_px * depth.height_px * (BYTES_PER_PIXEL[depth.format] + (depth.confidence ? 1 : 0)) : rng.int(0, 64);
  const size = Math.max(0, rng.chance(0.5) ? expected : expected + rng.int(-5, 5));
  const bytes = randomBytes(rng, size);
  let buffer = bytes;
  const r = rng.int(0, 9);
  if (r <= 2) {
    buffer = bytes.buffer;
    mutations.push('ArrayBuffer');
  } else if (r === 3) {
    const big = new Uint8Array(size + 3);
    big.set(bytes, 1);
    buffer = big.subarray(1, 1 + size);
    mutations.push('unaligned view');
  } else if (r === 4 && size % 2 === 0) {
    buffer = new Uint16Array(bytes.buffer);
    mutations.push('Uint16Array');
  } else if (r === 5 && size % 4 === 0) {
    buffer = new Float32Array(bytes.buffer);
    mutations.push('Float32Array');
  } else if (r === 6) {
    buffer = new DataView(bytes.buffer);
    mutations.push('DataView');
  } else if (r === 7) {
    buffer = rng.pick([null, undefined, size, -1, 1.5, 'abcd', Array.from(bytes), { length: size }, {}, 2 ** 40]);
    mutations.push('not bytes');
  }
  return { target: 'depth_payload', type: 'depth_payload', input: buffer, depth, bytes, mutations, described: describesDepth(depth) };
}

/** Case `index` of `seed`: `{ target, type, input, ... }`, the same every time. */
export function generateCase(seed, index) {
  const rng = caseRng(seed, index);
  const r = rng.float();
  if (r < 0.05) return base64Case(rng);
  if (r < 0.1) return depthPayloadCase(rng);
  return messageCase(rng);
}

// ---- checking ----------------------------------------------------------------------------

/** A structural fingerprint: types, -0, NaN, holes, own keys (also `__proto__`), null prototypes. */
export function fingerprint(v, seen = new Set(), budget = { n: 200_000 }, depth = 0) {
  if (--budget.n < 0 || depth > 400) return '…';
  if (v === null) return 'null';
  switch (typeof v) {
    case 'undefined': return 'u';
    case 'number': return Object.is(v, -0) ? '-0' : String(v);
    case 'string': return `s${v.length}:${v}`;
    case 'bigint': return `${v}n`;
    case 'boolean': return String(v);
    case 'symbol': return 'sym';
    case 'function': return 'fn';
    default: break;
  }
  if (seen.has(v)) return '<cycle>';
  if (ArrayBuffer.isView(v)) return `${v.constructor.name}(${new Uint8Array(v.buffer, v.byteOffset, v.byteLength).join(',')})`;
  if (v instanceof ArrayBuffer) return `ArrayBuffer(${new Uint8Array(v).join(',')})`;
  seen.add(v);
  let out = '';
  if (Array.isArray(v)) {
    out = '[';
    for (let i = 0; i < v.length; i++) out += `${i in v ? fingerprint(v[i], seen, budget, depth + 1) : '<hole>'},`;
    out += ']';
  } else {
    const proto = Object.getPrototypeOf(v);
    out = proto === null ? '{null-proto ' : proto === Object.prototype ? '{' : `{proto:${fingerprint(proto, seen, budget, depth + 1)} `;
    // v[k] is the own value, also for an own `__proto__` (hostile getters are never fingerprinted).
    for (const k of Object.keys(v)) out += `${k.length}:${k}=${fingerprint(v[k], seen, budget, depth + 1)},`;
    out += '}';
  }
  seen.delete(v);
  return out;
}

/** Every object reachable from `v` (bounded), to prove the result shares none with the input. */
function objectsOf(v, out = new Set(), budget = { n: 50_000 }, depth = 0) {
  if (v === null || typeof v !== 'object' || out.has(v) || --budget.n < 0 || depth > 400) return out;
  out.add(v);
  if (ArrayBuffer.isView(v)) return out;
  for (const k of Object.keys(v)) {
    const d = Object.getOwnPropertyDescriptor(v, k);
    if (d && 'value' in d) objectsOf(d.value, out, budget, depth + 1);
  }
  return out;
}

const PROTO_BASELINE = {
  object: Object.getOwnPropertyNames(Object.prototype).length,
  array: Object.getOwnPropertyNames(Array.prototype).length,
};

/** Object.prototype and Array.prototype have no new properties, and no `polluted` shows up anywhere. */
export function prototypeViolations() {
  const v = [];
  if (Object.getOwnPropertyNames(Object.prototype).length !== PROTO_BASELINE.object) v.push('Object.prototype got a new property');
  if (Object.getOwnPropertyNames(Array.prototype).length !== PROTO_BASELINE.array) v.push('Array.prototype got a new property');
  if ({}.polluted !== undefined || [].polluted !== undefined) v.push('a polluted property is inherited by every object');
  return v;
}

/** Rejection reasons of decodeHostMessage, from its error text. */
export function rejectionClass(error) {
  if (/^message is longer than \d+ characters$/.test(error)) return 'too_long';
  if (error === 'message is not valid JSON') return 'not_json';
  if (/^message is (null|an array|a \w+), not an object$/.test(error)) return 'not_object';
  if (error === 'message has no type') return 'no_type';
  if (/^unknown message type ".*"$/s.test(error)) return 'unknown_type';
  if (/^message could not be read \(/.test(error)) return 'unreadable';
  // Malformed: `<field path>: expected ...` or `frame.depth: depth payload is ...`.
  if (/^[a-z_]+(\.[a-z0-9_]+|\[\d+\])*: (expected |depth payload is )/.test(error)) return 'malformed';
  return 'unclassified';
}

const isFinite = (x) => typeof x === 'number' && Number.isFinite(x);
const isCount = (x, min = 0, max = Number.MAX_SAFE_INTEGER) => Number.isInteger(x) && x >= min && x <= max;
const isTime = (x) => isFinite(x) && x >= 0;

/** Violations of the documented shape of a decoded message (docs/bridge.md, web/ios-bridge.js). */
export function shapeViolations(r) {
  const v = [];
  const need = (ok, what) => {
    if (!ok) v.push(`${r.kind}: ${what}`);
  };
  const keys = (o, allowed, what) => {
    const extra = Object.keys(o ?? {}).filter((k) => !allowed.includes(k));
    need(extra.length === 0, `${what} has undocumented keys ${extra.join(', ')}`);
  };
  const finiteList = (a, n, what) => need(Array.isArray(a) && a.length === n && a.every(isFinite), `${what} is not ${n} finite numbers`);
  switch (r.kind) {
    case 'hello':
      keys(r, ['kind', 'protocol_version', 'host', 'host_version', 'host_time_s', 'capabilities', 'voiceover_running'], 'hello');
      need(isCount(r.protocol_version), 'protocol_version is not a whole number');
      need(typeof r.host === 'string' && typeof r.host_version === 'string', 'host / host_version not strings');
      need(r.host_time_s === null || isTime(r.host_time_s), 'host_time_s not null or a finite time');
      need(Object.keys(r.capabilities).length === CAPABILITIES.length && CAPABILITIES.every((c) => typeof r.capabilities[c] === 'boolean'), 'capabilities not the 8 booleans');
      need(typeof r.voiceover_running === 'boolean', 'voiceover_running not a boolean');
      break;
    case 'accessibility':
      keys(r, ['kind', 'voiceover_running'], 'accessibility');
      need(typeof r.voiceover_running === 'boolean', 'voiceover_running not a boolean');
      break;
    case 'frame': {
      keys(r, ['kind', 'seq', 'host_time_s', 'frame', 'depth'], 'frame');
      need(isCount(r.seq), 'seq is not a whole number');
      need(isTime(r.host_time_s), 'host_time_s not a finite time');
      const f = r.frame;
      keys(f, ['type', 'timestamp_s', 'world_from_camera', 'intrinsics', 'tracking', 'depth_size'], 'frame.frame');
      need(f.type === 'frame' && isFinite(f.timestamp_s), 'frame.timestamp_s not finite');
      keys(f.world_from_camera, ['position_m', 'orientation_xyzw'], 'world_from_camera');
      finiteList(f.world_from_camera.position_m, 3, 'position_m');
      finiteList(f.world_from_camera.orientation_xyzw, 4, 'orientation_xyzw');
      const k = f.intrinsics;
      keys(k, ['fx', 'fy', 'cx', 'cy', 'width_px', 'height_px'], 'intrinsics');
      need([k.fx, k.fy, k.cx, k.cy].every(isFinite), 'intrinsics not finite');
      need(isCount(k.width_px, 1, 16_384) && isCount(k.height_px, 1, 16_384), 'intrinsics size not whole numbers in 1..16384');
      need(TRACKING.includes(f.tracking), 'tracking not one of the states');
      const d = r.depth;
      if (d === null) {
        need(f.depth_size === undefined, 'depth_size without depth');
        break;
      }
      need(isCount(d.width_px, 1, 16_384) && isCount(d.height_px, 1, 16_384) && d.width_px * d.height_px <= 1 << 20, 'depth size out of bounds');
      need(f.depth_size?.width_px === d.width_px && f.depth_size?.height_px === d.height_px, 'depth_size does not match the depth');
      need(Object.hasOwn(BYTES_PER_PIXEL, d.format), 'depth format unknown');
      if (d.source === 'url') {
        keys(d, ['source', 'url', 'format', 'width_px', 'height_px', 'confidence'], 'depth');
        need(typeof d.url === 'string' && (d.url.startsWith('touvigation-depth://') || (d.url.startsWith('/') && !d.url.startsWith('//') && !d.url.includes('\\'))), `depth url not the scheme or a same-origin path: ${String(d.url).slice(0, 60)}`);
        need(typeof d.confidence === 'boolean', 'depth.confidence not a boolean');
      } else {
        need(d.source === 'base64', 'depth source neither url nor base64');
        keys(d, ['source', 'format', 'width_px', 'height_px', 'values', 'confidence'], 'depth');
        const Type = d.format === 'float32' ? Float32Array : Uint16Array;
        need(d.values instanceof Type && d.values.length === d.width_px * d.height_px, 'depth values not width x height of the format');
        need(d.confidence === null || (d.confidence instanceof Uint8Array && d.confidence.length === d.width_px * d.height_px), 'confidence not null or width x height bytes');
      }
      break;
    }
    case 'input': {
      keys(r, ['kind', 'host_time_s', 'input'], 'input');
      need(isTime(r.host_time_s), 'host_time_s not a finite time');
      const i = r.input;
      need(PASSTHROUGH_INPUTS.includes(i?.type), `input type ${i?.type} not an engine input`);
      // Passthrough inputs are JSON copies: JSON has no NaN or Infinity, so every number is finite.
      const walk = (x, depth) => {
        if (depth > 64 || x === null || typeof x !== 'object') return need(typeof x !== 'number' || Number.isFinite(x), 'a number in the input is not finite');
        for (const value of Object.values(x)) walk(value, depth + 1);
      };
      walk(i, 0);
      break;
    }
    case 'speech_result':
      keys(r, ['kind', 'host_time_s', 'text', 'final', 'language', 'confidence'], 'speech_result');
      need(isTime(r.host_time_s) && typeof r.text === 'string' && typeof r.final === 'boolean' && LANGUAGES.includes(r.language), 'fields not of their types');
      need(r.confidence === undefined || isFinite(r.confidence), 'confidence not finite');
      break;
    case 'speech_state':
      keys(r, ['kind', 'recognition', 'speaking', 'language', 'reason', 'host_time_s'], 'speech_state');
      need(typeof r.speaking === 'boolean' && (r.host_time_s === undefined || isTime(r.host_time_s)), 'speaking / host_time_s');
      break;
    case 'session_state':
      keys(r, ['kind', 'state', 'reason', 'host_time_s'], 'session_state');
      need(typeof r.reason === 'string' && (r.host_time_s === undefined || isTime(r.host_time_s)), 'reason / host_time_s');
      break;
    case 'host_error':
      keys(r, ['kind', 'code', 'message', 'fatal'], 'host_error');
      need(typeof r.code === 'string' && typeof r.message === 'string' && typeof r.fatal === 'boolean', 'fields not of their types');
      break;
    case 'recording_saved':
      keys(r, ['kind', 'name', 'size_bytes'], 'recording_saved');
      need(typeof r.name === 'string' && isCount(r.size_bytes), 'name / size_bytes');
      break;
    default:
      v.push(`unknown kind ${String(r.kind)}`);
  }
  return v;
}

/** The decoded depth of a valid inline frame carries exactly the bytes that were sent. */
function depthBytesViolations(r, bytes) {
  if (!bytes) return [];
  const d = r.depth;
  const got = d && new Uint8Array(d.values.buffer, d.values.byteOffset, d.values.byteLength);
  const v = [];
  if (!got || got.length !== bytes.depth.length || got.some((b, i) => b !== bytes.depth[i])) v.push('frame: inline depth bytes changed in decoding');
  const conf = d?.confidence ?? null;
  if ((conf === null) !== (bytes.confidence === null) || (conf && conf.some((b, i) => b !== bytes.confidence[i]))) v.push('frame: inline confidence bytes changed in decoding');
  return v;
}

function checkMessage(c) {
  const plain = !c.hostile && typeof c.input === 'object' && c.input !== null;
  const before = plain ? fingerprint(c.input) : null;
  let r;
  try {
    r = decodeHostMessage(c.input);
  } catch (e) {
    return { outcome: 'threw', violations: [`decodeHostMessage threw ${e?.name}: ${e?.message}`] };
  }
  const v = [];
  if (r === null || typeof r !== 'object') return { outcome: 'bad_result', violations: [`result is not an object: ${typeof r}`] };
  if (plain && fingerprint(c.input) !== before) v.push('the input message was changed');
  let outcome;
  if (typeof r.error === 'string') {
    const cls = rejectionClass(r.error);
    outcome = `rejected:${cls}`;
    if (Object.keys(r).length !== 1) v.push(`an error result has other keys: ${Object.keys(r).join(', ')}`);
    if (r.error.length === 0 || r.error.length > 400) v.push(`error text of ${r.error.length} characters`);
    if (cls === 'unclassified') v.push(`not one of the decoder's reasons: ${r.error.slice(0, 200)}`);
    if (cls === 'unreadable' && !c.hostile) v.push(`a decoder threw on plain data: ${r.error.slice(0, 200)}`);
    if (c.valid) v.push(`a valid ${c.type} message was rejected: ${r.error.slice(0, 200)}`);
  } else if ('error' in r) {
    outcome = 'bad_result';
    v.push(`error is not a string: ${typeof r.error}`);
  } else {
    outcome = `decoded:${r.kind}`;
    v.push(...shapeViolations(r));
    if (c.valid) {
      const kind = KIND_OF_TYPE[c.type] ?? c.type;
      if (r.kind !== kind) v.push(`a valid ${c.type} message decoded as ${r.kind}`);
      v.push(...depthBytesViolations(r, c.bytes));
      if (c.wrapper === 'json') {
        const direct = decodeHostMessage(c.message);
        if (fingerprint(direct) !== fingerprint(r)) v.push(`${c.type}: its JSON text decodes differently from the object`);
      }
    }
    if (plain) {
      const mine = objectsOf(c.input);
      const shared = [...objectsOf(r)].filter((o) => mine.has(o));
      if (shared.length) v.push(`${r.kind}: the result shares ${shared.length} object(s) with the input`);
    }
  }
  return { outcome, violations: v };
}

function checkBase64(c) {
  let r;
  try {
    r = decodeBase64(c.input);
  } catch (e) {
    return { outcome: 'threw', violations: [`decodeBase64 threw ${e?.name}: ${e?.message}`] };
  }
  const v = [];
  if (r !== null && !(r instanceof Uint8Array)) v.push('decodeBase64 returned neither null nor bytes');
  if (typeof c.input !== 'string' && r !== null) v.push('decodeBase64 decoded something that is not a string');
  if (c.bytes && (c.mutations.length === 0 || c.mutations[0] === 'no padding')) {
    if (!r || r.length !== c.bytes.length || r.some((b, i) => b !== c.bytes[i])) v.push(`decodeBase64 did not round-trip ${c.mutations[0] ?? 'valid'} base64`);
  }
  return { outcome: r === null ? 'base64:null' : 'base64:bytes', violations: v };
}

function checkDepthPayload(c) {
  let r;
  try {
    r = decodeDepthPayload(c.input, c.depth);
  } catch (e) {
    return { outcome: 'threw', violations: [`decodeDepthPayload threw ${e?.name}: ${e?.message}`] };
  }
  const v = [];
  if (r === null || typeof r !== 'object') return { outcome: 'bad_result', violations: ['decodeDepthPayload returned no object'] };
  const isBytes = ArrayBuffer.isView(c.input) || c.input instanceof ArrayBuffer;
  const raw = isBytes ? (c.input instanceof ArrayBuffer ? new Uint8Array(c.input) : new Uint8Array(c.input.buffer, c.input.byteOffset, c.input.byteLength)) : null;
  const d = c.depth;
  const pixels = c.described ? d.width_px * d.height_px : NaN;
  const bpp = c.described ? BYTES_PER_PIXEL[d.format] : NaN;
  const withConfidence = Boolean(d.confidence);
  const fits = c.described && raw !== null && raw.length === pixels * bpp + (withConfidence ? pixels : 0);
  if (typeof r.error === 'string') {
    if (fits) v.push(`decodeDepthPayload rejected a payload of the right size: ${r.error}`);
    return { outcome: 'depth_payload:error', violations: v };
  }
  if (!raw) v.push(`decodeDepthPayload decoded something that is not bytes (${c.mutations.join(', ')})`);
  if (!c.described) v.push(`decodeDepthPayload accepted the description ${fingerprint(d)}`);
  if (raw && !fits) v.push('decodeDepthPayload accepted a payload of the wrong size');
  if (v.length) return { outcome: 'depth_payload:decoded', violations: v };
  const Type = d.format === 'float32' ? Float32Array : Uint16Array;
  const got = r.values instanceof Type ? new Uint8Array(r.values.buffer, r.values.byteOffset, r.values.byteLength) : null;
  if (!got || r.values.length !== pixels || got.some((b, i) => b !== raw[i])) v.push(`decodeDepthPayload changed the depth values (${c.mutations.join(', ') || 'Uint8Array'})`);
  const conf = r.confidence;
  if (withConfidence ? !(conf instanceof Uint8Array) || conf.length !== pixels || conf.some((b, i) => b !== raw[pixels * bpp + i]) : conf !== null) v.push('decodeDepthPayload changed the confidence');
  return { outcome: 'depth_payload:decoded', violations: v };
}

/** Run one case: `{ outcome, violations }` (violations empty when every property holds). */
export function checkCase(c) {
  const result = c.target === 'base64' ? checkBase64(c) : c.target === 'depth_payload' ? checkDepthPayload(c) : checkMessage(c);
  result.violations.push(...prototypeViolations());
  return result;
}

/**
 * `iterations` cases of `seed`. Returns `{ iterations, outcomes, byType, violations, peakHeapUsed,
 * elapsed_s }`; stops at `maxViolations`. `onSample(i, heapUsed)` every `sampleEvery` cases.
 */
export function runFuzz({ seed, iterations, start = 0, maxViolations = 10, sampleEvery = 50_000, onSample = () => {} }) {
  const t0 = process.hrtime.bigint();
  const outcomes = {};
  const byType = {};
  const violations = [];
  let peakHeapUsed = process.memoryUsage().heapUsed;
  let done = 0;
  for (let i = start; i < start + iterations; i++) {
    let c;
    try {
      c = generateCase(seed, i);
    } catch (e) {
      // The generator's own fault, reported like a violation so it is fixed, not hidden.
      violations.push({ seed, iteration: i, type: 'generator', mutations: [], violations: [`the generator threw ${e?.name}: ${e?.message}`] });
      if (violations.length >= maxViolations) break;
      continue;
    }
    const { outcome, violations: v } = checkCase(c);
    outcomes[outcome] = (outcomes[outcome] ?? 0) + 1;
    const t = (byType[c.type] ??= { cases: 0, decoded: 0, rejected: 0 });
    t.cases += 1;
    if (outcome.startsWith('rejected') || outcome.endsWith(':null') || outcome.endsWith(':error')) t.rejected += 1;
    else t.decoded += 1;
    done += 1;
    if (v.length) {
      violations.push({ seed, iteration: i, type: c.type, wrapper: c.wrapper, mutations: c.mutations, violations: v });
      if (violations.length >= maxViolations) break;
    }
    if (done % sampleEvery === 0) {
      const heap = process.memoryUsage().heapUsed;
      peakHeapUsed = Math.max(peakHeapUsed, heap);
      onSample(i + 1, heap);
    }
  }
  peakHeapUsed = Math.max(peakHeapUsed, process.memoryUsage().heapUsed);
  return { seed, iterations: done, outcomes, byType, violations, peakHeapUsed, elapsed_s: Number(process.hrtime.bigint() - t0) / 1e9 };
}
