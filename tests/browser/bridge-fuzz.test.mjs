// Fuzzing the iOS bridge's decoders (web/ios-bridge.js: decodeHostMessage, decodeBase64,
// decodeDepthPayload), run by `node --test tests/browser/`. No browser: the decoders are pure and
// import in Node. The generator and the properties are tests/fuzz/bridge-gen.mjs: 100000 seeded
// cases here (a few seconds); `node scripts/fuzz-bridge.mjs` runs a million, or any seed.
//
// Checks: (a) no case breaks a property (nothing throws, every rejection is one of the decoder's
// own reasons, valid messages decode to their kind with finite numbers and only documented keys,
// no object shared with the input, the input unchanged, no prototype polluted), and the run
// reached every kind and every rejection reason; (b) regressions: decodeDepthPayload threw
// RangeError / TypeError on sizes that are not whole numbers, on a null description and on a
// negative length, read a Uint16Array or Float32Array element by element instead of its bytes,
// and took a number as that many zero bytes; (c) hand-written hostile messages; (d) the checker
// itself flags what it is meant to (a NaN in a result, an exception turned into an error text).

import { describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { checkCase, fingerprint, generateCase, MESSAGE_TYPES, prototypeViolations, rejectionClass, runFuzz, shapeViolations } from '../fuzz/bridge-gen.mjs';
import { decodeBase64, decodeDepthPayload, decodeHostMessage, encodeBase64 } from '../../web/ios-bridge.js';

const SEED = 20_251_214;
const ITERATIONS = 100_000;

const KINDS = ['hello', 'accessibility', 'frame', 'input', 'speech_result', 'speech_state', 'session_state', 'host_error', 'recording_saved'];
const REASONS = ['malformed', 'not_json', 'not_object', 'no_type', 'unknown_type', 'unreadable'];

describe('bridge decoder fuzz', () => {
  test(`${ITERATIONS} seeded cases break no property`, () => {
    const r = runFuzz({ seed: SEED, iterations: ITERATIONS });
    const report = r.violations
      .map((v) => `seed ${v.seed} iteration ${v.iteration} (${v.type}, ${v.wrapper ?? 'direct'}: ${v.mutations.join(', ')}):\n  ${v.violations.join('\n  ')}\n  reproduce: node scripts/fuzz-bridge.mjs --seed ${v.seed} --show ${v.iteration}`)
      .join('\n');
    assert.equal(r.violations.length, 0, report);
    assert.equal(r.iterations, ITERATIONS);
    // The run reached every kind, every rejection reason and every generated type.
    for (const kind of KINDS) assert.ok(r.outcomes[`decoded:${kind}`] > 100, `decoded ${kind}: ${r.outcomes[`decoded:${kind}`]}`);
    for (const reason of REASONS) assert.ok(r.outcomes[`rejected:${reason}`] > 50, `rejected ${reason}: ${r.outcomes[`rejected:${reason}`]}`);
    for (const type of [...MESSAGE_TYPES, 'base64', 'depth_payload']) assert.ok(r.byType[type]?.decoded > 100 && r.byType[type]?.rejected > 100, `${type}: ${JSON.stringify(r.byType[type])}`);
    for (const o of ['base64:bytes', 'base64:null', 'depth_payload:decoded', 'depth_payload:error']) assert.ok(r.outcomes[o] > 100, `${o}: ${r.outcomes[o]}`);
    assert.equal(r.outcomes.threw, undefined, 'nothing threw');
  });

  test('a case is the same every time it is generated', () => {
    for (const i of [0, 1, 777, 99_999]) assert.equal(fingerprint(generateCase(SEED, i).input), fingerprint(generateCase(SEED, i).input));
    assert.notEqual(fingerprint(generateCase(SEED, 5).input), fingerprint(generateCase(SEED + 1, 5).input));
  });
});

describe('decodeDepthPayload regressions', () => {
  const d = (format, width_px, height_px, confidence = false) => ({ format, width_px, height_px, confidence });
  const call = (buffer, depth) => {
    try {
      return decodeDepthPayload(buffer, depth);
    } catch (e) {
      return { threw: `${e.name}: ${e.message}` };
    }
  };

  test('sizes that are not whole numbers, or no description, are an error, not an exception', () => {
    // 0.5 x 1 float32 pixels "fit" 2 bytes, and new Float32Array(2 bytes) threw RangeError.
    for (const [buffer, depth] of [
      [new Uint8Array(2), d('float32', 0.5, 1)],
      [new Uint8Array(3), d('uint16_mm', 3, 0.5)],
      [new Uint8Array(4), null],
      [new Uint8Array(4), undefined],
      [new Uint8Array(4), d(Object.create(null), 1, 1)],
      [new Uint8Array(4), d('float32', Object.create(null), 1)],
      [new Uint8Array(4), d('__proto__', 1, 1)],
      [new Uint8Array(4), d('float32', -1, -1)],
      [new Uint8Array(0), d('float32', 0, 5)],
    ]) {
      const r = call(buffer, depth);
      assert.equal(typeof r.error, 'string', `${JSON.stringify(depth)}: ${JSON.stringify(r)}`);
    }
  });

  test('only bytes are decoded: not a number, a string, an array or a negative length', () => {
    // new Uint8Array(4) from the number 4 was taken as four zero bytes; -1 threw RangeError.
    for (const buffer of [4, -1, 2 ** 40, 'abcd', [0, 0, 128, 63], { length: 4 }, null, undefined]) {
      const r = call(buffer, d('float32', 1, 1));
      assert.equal(typeof r.error, 'string', `${String(buffer)}: ${JSON.stringify(r)}`);
    }
  });

  test('a typed array of any kind is read as its bytes, also an unaligned view', () => {
    const bytes = new Uint8Array([1, 0, 2, 0, 3, 0, 4, 0]);
    // A Uint16Array was copied element by element (truncated to bytes) before.
    const wide = call(new Uint16Array(bytes.buffer), d('uint16_mm', 2, 2));
    assert.deepEqual(Array.from(wide.values), [1, 2, 3, 4]);
    const floats = new Float32Array([1.5, -2]);
    assert.deepEqual(Array.from(call(floats, d('float32', 2, 1)).values), [1.5, -2]);
    assert.deepEqual(Array.from(call(new DataView(floats.buffer), d('float32', 1, 2)).values), [1.5, -2]);
    const big = new Uint8Array(11);
    big.set(bytes, 3);
    const r = call(big.subarray(3, 9), d('uint16_mm', 2, 1, true));
    assert.deepEqual(Array.from(r.values), [1, 2]);
    assert.deepEqual(Array.from(r.confidence), [3, 0]);
    assert.deepEqual(Array.from(call(bytes.buffer, d('uint16_mm', 4, 1)).values), [1, 2, 3, 4]);
  });
});

describe('hostile messages', () => {
  test('__proto__ and constructor keys pollute nothing and reach nothing', () => {
    const text = '{"__proto__":{"polluted":"yes"},"constructor":{"prototype":{"polluted":"yes"}},"type":"input","host_time_s":1,"input":{"type":"settings","__proto__":{"polluted":"yes"},"llm_enabled":true}}';
    const r = decodeHostMessage(text);
    assert.equal(r.kind, 'input');
    assert.equal(r.input.llm_enabled, true);
    assert.equal(Object.getPrototypeOf(r.input), Object.prototype, 'the copy keeps the ordinary prototype');
    assert.equal(r.input.polluted, undefined);
    assert.deepEqual(prototypeViolations(), []);
    assert.equal(decodeHostMessage('{"type":"__proto__"}').error, 'unknown message type "__proto__"');
    assert.equal(decodeHostMessage('{"type":"constructor"}').error, 'unknown message type "constructor"');
    assert.equal(decodeHostMessage({ type: 'toString' }).error, 'unknown message type "toString"');
  });

  test('text past the message limit, deep nesting, cycles, BigInt and throwing getters are errors', () => {
    assert.match(decodeHostMessage(`{"type":"steps"}${' '.repeat(8 << 20)}`).error, /^message is longer than/);
    let deep = { type: 'settings' };
    for (let i = 0; i < 20_000; i++) deep = { type: 'settings', x: [deep] };
    assert.equal(rejectionClass(decodeHostMessage({ type: 'input', host_time_s: 1, input: deep }).error), 'malformed');
    assert.equal(decodeHostMessage(`${'['.repeat(100_000)}${']'.repeat(100_000)}`).error, 'message is an array, not an object');
    const cyclic = { type: 'settings' };
    cyclic.self = cyclic;
    assert.equal(decodeHostMessage({ type: 'input', host_time_s: 1, input: cyclic }).error, 'input.input: expected JSON values');
    assert.equal(decodeHostMessage({ type: 'input', host_time_s: 1, input: { type: 'steps', cumulative: 1n } }).error, 'input.input: expected JSON values');
    const getter = { type: 'steps', host_time_s: 1 };
    Object.defineProperty(getter, 'cumulative', { get() { throw new Error('boom'); } });
    assert.equal(rejectionClass(decodeHostMessage(getter).error), 'unreadable');
    assert.equal(rejectionClass(decodeHostMessage(new Proxy({}, { get() { throw new Error('boom'); } })).error), 'unreadable');
    for (const m of [null, undefined, 0, NaN, '', 'null', '[]', [], true, 1n, Symbol('x'), () => {}]) assert.equal(typeof decodeHostMessage(m).error, 'string', String(m));
  });

  test('NaN, Infinity and -0 never reach a decoded number field as non-finite', () => {
    for (const bad of [NaN, Infinity, -Infinity, '1', null, -1, undefined]) {
      assert.equal(rejectionClass(decodeHostMessage({ type: 'steps', host_time_s: bad, cumulative: 1 }).error), 'malformed', String(bad));
    }
    const r = decodeHostMessage({ type: 'steps', host_time_s: -0, cumulative: 0 });
    assert.equal(r.kind, 'input');
    assert.deepEqual(shapeViolations(r), []);
  });

  test('decodeBase64: bytes or null, never an exception', () => {
    const bytes = new Uint8Array([0, 255, 1, 254, 128]);
    assert.deepEqual(decodeBase64(encodeBase64(bytes)), bytes);
    for (const s of ['%%%', '中文', 'A', '\u0000', null, undefined, 1, {}, []]) assert.equal(decodeBase64(s), null, String(s));
  });
});

describe('the checker', () => {
  test('flags non-finite numbers, undocumented keys and shared objects in a result', () => {
    assert.ok(shapeViolations({ kind: 'input', host_time_s: NaN, input: { type: 'steps', cumulative: 1 } }).length > 0);
    assert.ok(shapeViolations({ kind: 'accessibility', voiceover_running: true, extra: 1 }).length > 0);
    assert.ok(shapeViolations({ kind: 'recording_saved', name: 'x', size_bytes: 1.5 }).length > 0);
    assert.ok(shapeViolations({ kind: 'nonsense' }).length > 0);
  });

  test('tells the decoder reasons from an exception caught inside it', () => {
    assert.equal(rejectionClass('frame.world_from_camera.position_m[2]: expected a finite number'), 'malformed');
    assert.equal(rejectionClass('frame.depth.depth_base64: expected base64 text'), 'malformed');
    assert.equal(rejectionClass("message could not be read (Cannot read properties of undefined (reading 'x'))"), 'unreadable');
    assert.equal(rejectionClass('TypeError: x is not a function'), 'unclassified');
  });

  test('a case that is valid but rejected is a violation', () => {
    // Find a valid case and break its expectation: the checker must notice.
    let c = null;
    for (let i = 0; !c; i++) {
      const x = generateCase(SEED, i);
      if (x.valid && x.type === 'steps' && x.wrapper === 'object') c = x;
    }
    assert.deepEqual(checkCase(c).violations, []);
    c.input.cumulative = -1; // no longer valid, but still marked so
    assert.match(checkCase(c).violations.join('\n'), /a valid steps message was rejected/);
  });
});
