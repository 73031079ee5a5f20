// The host side of the vision-LLM link (web/llm.js), run by `node --test tests/browser/`.
//
// Drives the real HTTP path (Node's global fetch) against the scripted server in llm-server.mjs:
// the request's shape, image consent, every scripted answer mapped to the one engine input
// (`llm_reply` / `llm_error`), exactly one retry where one is due, timeouts, cancellation (the
// server sees the abort), that the API key never reaches anything returned or the console, and
// the broker's concurrency limit, cancels and disabled mode. Where a test waits for a timeout the
// per-attempt timeout is 200 ms (elsewhere a roomy 5 s, so a loaded machine cannot turn a
// prompt answer into a timeout) and the retry backoff 10 ms, so the file runs in a few seconds.

import { after, before, beforeEach, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import util from 'node:util';
import {
  chatCompletionsUrl,
  createLlmBroker,
  cropRect,
  LLM_ERROR_KINDS,
  LlmBroker,
  LlmClient,
  MAX_REPLY_BYTES,
  RecentFrames,
  redact,
  requestTimeout_s,
  stripCodeFence,
} from '../../web/llm.js';
import { MALFORMED_CONTENT, startLlmServer, VALID_CONTENT, VALID_OBJECT } from './llm-server.mjs';

const SCHEMA = {
  type: 'object',
  additionalProperties: false,
  required: ['label', 'confidence', 'material', 'shape', 'texture', 'size', 'tactile_features', 'sits_on', 'nearby_objects'],
  properties: {
    label: { type: 'string' },
    confidence: { type: 'number' },
    material: { type: 'string' },
    shape: { type: 'string' },
    texture: { type: 'string' },
    size: { type: 'string' },
    tactile_features: { type: 'array', items: { type: 'string' } },
    sits_on: { type: 'string' },
    nearby_objects: { type: 'array', items: { type: 'string' } },
  },
};
const KEY = 'sk-test-SECRET-7f3a9c0d1e2b4a6f';
const KEY_PARTS = ['SECRET-7f3a', '7f3a9c0d1e2b4a6f'];
const TIMEOUT_S = 0.2; // where a test waits for timeouts
const ROOMY_S = 5; // elsewhere
const BACKOFF_MS = 10;
const IMG = (n) => `data:image/jpeg;base64,/9j/${'A'.repeat(8)}${n}==`;

function request(id, extra = {}) {
  return {
    id,
    entity_id: 12,
    purpose: 'identify',
    schema_name: 'touvigation_object_v1',
    system: 'You describe objects so that a blind person can recognise them by touch.',
    prompt: 'The object is about 0.10 m wide and 0.12 m tall, on a surface 0.74 m above the floor.',
    views: [
      { frame_timestamp_s: 101.234, box_norm: [0.4, 0.3, 0.6, 0.7], azimuth_deg: 120, quality: 0.72 },
      { frame_timestamp_s: 102.5, box_norm: [0.1, 0.2, 0.3, 0.4], azimuth_deg: 150, quality: 0.6 },
      { frame_timestamp_s: 103.75, box_norm: [0.5, 0.5, 0.9, 0.9], azimuth_deg: 180, quality: 0.5 },
    ],
    timeout_s: ROOMY_S,
    ...extra,
  };
}

let server;
const consoleLines = [];
const originalConsole = {};

before(async () => {
  server = await startLlmServer();
  // Everything written to the console, to check the key never reaches it.
  for (const m of ['log', 'info', 'warn', 'error', 'debug', 'trace', 'dir']) {
    originalConsole[m] = console[m];
    console[m] = (...args) => {
      consoleLines.push(args.map((a) => (typeof a === 'string' ? a : util.inspect(a, { depth: 8 }))).join(' '));
      originalConsole[m].apply(console, args);
    };
  }
  console.log('llm-client.test: console capture on');
  await new LlmClient({ endpoint: server.url, model: 'warm-up' }).answer(request(0), { schema: SCHEMA }); // first fetch: JIT, sockets
});

after(async () => {
  Object.assign(console, originalConsole);
  await server?.close();
});

beforeEach(() => server.reset());

const client = (opts = {}) =>
  new LlmClient({ endpoint: `${server.url}/v1`, model: 'test-model', apiKey: KEY, sendImages: true, backoffMs: BACKOFF_MS, ...opts });

function assertNoKey(value, what) {
  const text = typeof value === 'string' ? value : `${JSON.stringify(value)} ${util.inspect(value, { depth: 8, showHidden: true })}`;
  assert.ok(!text.includes(KEY), `${what} holds the key: ${text}`);
  for (const part of KEY_PARTS) assert.ok(!text.includes(part), `${what} holds part of the key (${part}): ${text}`);
}

describe('pure helpers', () => {
  test('chatCompletionsUrl normalises the endpoint', () => {
    assert.equal(chatCompletionsUrl('https://api.openai.com/v1'), 'https://api.openai.com/v1/chat/completions');
    assert.equal(chatCompletionsUrl('http://localhost:11434/v1//'), 'http://localhost:11434/v1/chat/completions');
    assert.equal(chatCompletionsUrl(' http://localhost:8080/v1/chat/completions/ '), 'http://localhost:8080/v1/chat/completions');
    assert.equal(chatCompletionsUrl(''), null);
    assert.equal(chatCompletionsUrl('localhost:11434'), null, 'no scheme');
    assert.equal(chatCompletionsUrl('ftp://example.com/v1'), null);
  });

  test('stripCodeFence removes one surrounding fence and nothing else', () => {
    assert.equal(stripCodeFence('```json\n{"a":1}\n```'), '{"a":1}');
    assert.equal(stripCodeFence('  ```\n{"a":1}\n```\n'), '{"a":1}');
    assert.equal(stripCodeFence('```JSON\n{\n  "a": 1\n}\n```'), '{\n  "a": 1\n}');
    assert.equal(stripCodeFence('```{"a":1}```'), '{"a":1}');
    assert.equal(stripCodeFence('{"a":1}'), '{"a":1}');
    assert.equal(stripCodeFence(' {"a":1} \n'), ' {"a":1} \n', 'unfenced text is verbatim, whitespace included');
    assert.equal(stripCodeFence('Here it is:\n```json\n{"a":1}\n```'), 'Here it is:\n```json\n{"a":1}\n```', 'prose around a fence is not repaired');
    assert.equal(stripCodeFence('```json\n{"a":1}\n```\n```json\n{"b":2}\n```'), '```json\n{"a":1}\n```\n```json\n{"b":2}\n```', 'two fences: verbatim');
  });

  test('redact hides keys, bearer tokens and URL secrets', () => {
    assert.equal(redact(`bad key ${KEY}!`, [KEY]), 'bad key [redacted]!');
    assert.equal(redact('Authorization: Bearer abc.def-123'), 'Authorization: Bearer [redacted]');
    assert.equal(redact('Incorrect API key provided: sk-proj-abc1***************wxyz.'), 'Incorrect API key provided: [redacted].');
    assert.equal(redact('GET https://h/v1?api-key=zzz&x=1'), 'GET https://h/v1?api-key=[redacted]&x=1');
    assert.equal(redact('https://user:pw@host/v1'), 'https://[redacted]@host/v1');
    assert.ok(redact('x'.repeat(5000)).length < 400, 'cut short');
  });

  test('requestTimeout_s: the request timeout, 8 s by default, clamped', () => {
    assert.equal(requestTimeout_s({ timeout_s: 2.5 }), 2.5);
    assert.equal(requestTimeout_s({}), 8);
    assert.equal(requestTimeout_s({ timeout_s: -1 }), 8);
    assert.equal(requestTimeout_s({ timeout_s: 'x' }), 8);
    assert.equal(requestTimeout_s({ timeout_s: 1e9 }), 120);
  });

  test('cropRect grows the box 30%, clamps it and scales the longest side to 512 px', () => {
    // A box in the middle of a 1920x1440 image: 384x288 px, grown to 499x374, no scaling needed.
    const r = cropRect(1920, 1440, [0.4, 0.4, 0.6, 0.6]);
    assert.deepEqual([r.sw, r.sh, r.dw, r.dh, r.whole], [499, 374, 499, 374, false]);
    assert.ok(Math.abs(r.sx + r.sw / 2 - 960) <= 1 && Math.abs(r.sy + r.sh / 2 - 720) <= 1, 'centred on the box');
    // A big box: scaled so the longest side is 512.
    const big = cropRect(1920, 1440, [0.1, 0.1, 0.9, 0.6]);
    assert.equal(Math.max(big.dw, big.dh), 512);
    assert.ok(Math.abs(big.dw / big.dh - big.sw / big.sh) < 0.01, 'aspect kept');
    // At the corner: clamped to the image.
    const corner = cropRect(1000, 800, [0.9, 0.9, 1, 1]);
    assert.ok(corner.sx + corner.sw <= 1000 && corner.sy + corner.sh <= 800 && corner.sx >= 0 && corner.sy >= 0);
    assert.equal(corner.sx + corner.sw, 1000);
    // No usable box: the whole frame.
    for (const box of [null, undefined, [0.5, 0.5, 0.5, 0.9], [NaN, 0, 1, 1], [0.6, 0.2, 0.4, 0.3], [1, 1, 2, 2]]) {
      const w = cropRect(1920, 1440, box);
      assert.deepEqual([w.sx, w.sy, w.sw, w.sh, w.dw, w.dh, w.whole], [0, 0, 1920, 1440, 512, 384, true], `box ${JSON.stringify(box)}`);
    }
    // A tiny box still gives at least a small crop.
    const tiny = cropRect(640, 480, [0.5, 0.5, 0.501, 0.501]);
    assert.ok(tiny.sw >= 32 && tiny.sh >= 32 && !tiny.whole);
  });

  test('RecentFrames finds a frame by timestamp and forgets old ones', async () => {
    const closed = [];
    const frames = new RecentFrames({ capacity: 2, crop: async (src, box) => `data:image/jpeg;base64,${src.name}${box ? box.join(',') : ''}` });
    const src = (name) => ({ name, close: () => closed.push(name) });
    frames.put(1.0, src('a'));
    frames.put(2.0, src('b'));
    assert.equal(await frames.imageSource(1.0005, [0, 0, 1, 1]), 'data:image/jpeg;base64,a0,0,1,1');
    frames.put(3.0, src('c'));
    assert.deepEqual(closed, ['a']);
    assert.equal(await frames.imageSource(1.0, [0, 0, 1, 1]), null, 'evicted');
    assert.equal(await frames.imageSource(2.5, null), null, 'no frame at that time');
    assert.equal(await frames.imageSource(3.0, null), 'data:image/jpeg;base64,c');
  });
});

describe('LlmClient over HTTP', () => {
  test('sends an OpenAI chat-completions request with the schema, the text and the images', async () => {
    const images = [IMG(1), IMG(2)];
    const input = await client().answer(request(7), { schema: SCHEMA, images });
    assert.deepEqual(input, { type: 'llm_reply', id: 7, text: VALID_CONTENT });
    assert.equal(server.requests.length, 1);
    const r = server.requests[0];
    assert.equal(r.method, 'POST');
    assert.equal(r.path, '/v1/chat/completions');
    assert.equal(r.headers['content-type'], 'application/json');
    assert.equal(r.headers.authorization, `Bearer ${KEY}`);
    const b = r.body;
    assert.equal(b.model, 'test-model');
    assert.equal(b.temperature, 0);
    assert.deepEqual(b.response_format, { type: 'json_schema', json_schema: { name: 'touvigation_object_v1', strict: true, schema: SCHEMA } });
    assert.equal(b.messages.length, 2);
    assert.deepEqual(b.messages[0], { role: 'system', content: request(7).system });
    assert.equal(b.messages[1].role, 'user');
    const [text, ...imageParts] = b.messages[1].content;
    assert.deepEqual(text, { type: 'text', text: `${request(7).prompt}\nImages attached: 2 of 3 views.` });
    assert.deepEqual(imageParts, images.map((url) => ({ type: 'image_url', image_url: { url, detail: 'low' } })));
    assert.deepEqual(Object.keys(b).sort(), ['messages', 'model', 'response_format', 'temperature']);
  });

  test('without consent no image is sent; without a key no Authorization header', async () => {
    const c = client({ apiKey: '', sendImages: false, endpoint: `${server.url}/v1/chat/completions/` });
    assert.equal(c.hasKey, false);
    const input = await c.answer(request(8), { schema: SCHEMA, images: [IMG(1), IMG(2), IMG(3)] });
    assert.equal(input.type, 'llm_reply');
    const r = server.requests[0];
    assert.equal(r.path, '/v1/chat/completions');
    assert.equal(r.headers.authorization, undefined);
    assert.deepEqual(r.body.messages[1].content, [{ type: 'text', text: `${request(8).prompt}\nImages attached: 0 of 3 views.` }]);
    assert.ok(!r.raw.includes('data:image'), 'no image anywhere in the body');
  });

  // [name, script, expected input (id 1), expected number of HTTP requests]; `hang` cases run
  // with a short timeout.
  const cases = [
    ['valid', ['valid'], { type: 'llm_reply', text: VALID_CONTENT }, 1],
    ['malformed JSON content passes through verbatim', ['malformed'], { type: 'llm_reply', text: MALFORMED_CONTENT }, 1],
    ['a fenced reply loses its fence', ['fenced'], { type: 'llm_reply', text: VALID_CONTENT }, 1],
    ['refusal', ['refusal'], { type: 'llm_error', kind: 'refused', message: /refused: I'm sorry/ }, 1],
    ['content filter', ['content_filter'], { type: 'llm_error', kind: 'refused', message: /content filter/ }, 1],
    ['a JSON body that is not a chat completion', ['non_chat'], { type: 'llm_error', kind: 'invalid', message: /not a chat completion/ }, 1],
    ['an HTML page', ['html'], { type: 'llm_error', kind: 'invalid', message: /not JSON/ }, 1],
    ['a reply over the engine limit', ['long'], { type: 'llm_error', kind: 'invalid', message: new RegExp(`over the ${MAX_REPLY_BYTES}`) }, 1],
    ['500 then success: one retry', ['500', 'valid'], { type: 'llm_reply', text: VALID_CONTENT }, 2],
    ['429 then success: one retry', ['429', 'valid'], { type: 'llm_reply', text: VALID_CONTENT }, 2],
    ['500 twice: http', ['500', '500', 'valid'], { type: 'llm_error', kind: 'http', message: /^HTTP 500 Internal Server Error \(server_error\) \(2 attempts\)$/ }, 2],
    ['401: no retry', ['401', 'valid'], { type: 'llm_error', kind: 'http', message: /^HTTP 401 Unauthorized \(invalid_api_key\)$/ }, 1],
    ['400: no retry', ['400', 'valid'], { type: 'llm_error', kind: 'http', message: /^HTTP 400 Bad Request/ }, 1],
    ['refusal: no retry', ['refusal', 'valid'], { type: 'llm_error', kind: 'refused' }, 1],
    ['a hang, then success: one retry', ['hang', 'valid'], { type: 'llm_reply', text: VALID_CONTENT }, 2, 0.5],
    ['hangs twice: timeout', ['hang', 'hang', 'valid'], { type: 'llm_error', kind: 'timeout', message: /no reply within 0\.2 s \(2 attempts\)/ }, 2],
    ['closed twice: network', ['close', 'close', 'valid'], { type: 'llm_error', kind: 'network', message: /request failed/ }, 2],
    ['closed, then success', ['close', 'valid'], { type: 'llm_reply', text: VALID_CONTENT }, 2],
  ];
  for (const [name, script, want, attempts, timeout_s = script[0] === 'hang' ? TIMEOUT_S : ROOMY_S] of cases) {
    test(`maps: ${name}`, async () => {
      server.script(script);
      const t0 = performance.now();
      const input = await client().answer(request(1, { timeout_s }), { schema: SCHEMA, images: [IMG(1)] });
      const elapsedMs = performance.now() - t0;
      assert.equal(input.type, want.type, JSON.stringify(input));
      assert.equal(input.id, 1);
      if (want.text !== undefined) assert.equal(input.text, want.text);
      if (want.kind) {
        assert.equal(input.kind, want.kind, JSON.stringify(input));
        assert.ok(LLM_ERROR_KINDS.includes(input.kind));
        assert.equal(typeof input.message, 'string');
        assert.deepEqual(Object.keys(input).sort(), ['id', 'kind', 'message', 'type']);
      } else {
        assert.deepEqual(Object.keys(input).sort(), ['id', 'text', 'type']);
      }
      if (want.message) assert.match(input.message, want.message);
      assert.equal(server.requests.length, attempts, `HTTP requests: ${server.requests.map((r) => r.answeredWith)}`);
      // Every attempt is the same request.
      for (const r of server.requests) assert.equal(r.raw, server.requests[0].raw);
      if (script[0] === 'hang') assert.ok(server.requests[0].aborted, 'the timed-out attempt was aborted');
      if (want.kind === 'timeout') assert.ok(elapsedMs >= 2 * TIMEOUT_S * 1000, `two timeouts took ${elapsedMs} ms`);
      assertNoKey(input, 'the engine input');
    });
  }

  test('a 401 that echoes the key does not leak it', async () => {
    server.script(['401']);
    const input = await client().answer(request(2), { schema: SCHEMA });
    assert.equal(input.kind, 'http');
    assert.ok(server.requests[0].raw.length > 0);
    assertNoKey(input, 'the 401 error');
  });

  test('the default timeout is the request timeout, per attempt', async () => {
    server.script(['hang', 'hang']);
    const t0 = performance.now();
    const input = await client({ maxRetries: 0 }).answer(request(3, { timeout_s: 0.1 }), { schema: SCHEMA });
    const ms = performance.now() - t0;
    assert.equal(input.kind, 'timeout');
    assert.match(input.message, /^no reply within 0\.1 s$/);
    assert.equal(server.requests.length, 1);
    assert.ok(ms >= 95 && ms < 1000, `${ms} ms`);
  });

  test('cancel aborts the request in flight, the server sees it, and answer resolves null', async () => {
    server.script(['hang', 'valid']);
    const c = client();
    const pending = c.answer(request(4), { schema: SCHEMA });
    await waitFor(() => server.requests.length === 1);
    const aborted = server.nextAbort();
    assert.deepEqual(c.inFlightIds(), [4]);
    assert.equal(c.cancel(4), true);
    assert.equal(await pending, null);
    await aborted;
    assert.equal(server.requests[0].aborted, true);
    await sleep(50);
    assert.equal(server.requests.length, 1, 'no retry after a cancel');
    assert.deepEqual(c.inFlightIds(), []);
    assert.equal(c.cancel(4), false);
  });

  test('cancel during the retry backoff stops the retry', async () => {
    server.script(['500', 'valid']);
    const c = client({ backoffMs: 2000 });
    const t0 = performance.now();
    const pending = c.answer(request(5), { schema: SCHEMA });
    await waitFor(() => server.requests.length === 1);
    await sleep(30);
    c.cancel(5);
    assert.equal(await pending, null);
    assert.ok(performance.now() - t0 < 1000, 'the backoff was cut short');
    await sleep(50);
    assert.equal(server.requests.length, 1);
  });

  test('no endpoint or no model: disabled, no request', async () => {
    for (const opts of [{ endpoint: '' }, { endpoint: 'not a url' }, { model: ' ' }]) {
      const input = await client(opts).answer(request(6), { schema: SCHEMA });
      assert.equal(input.type, 'llm_error');
      assert.equal(input.kind, 'disabled', JSON.stringify(opts));
    }
    assert.equal(server.requests.length, 0);
  });

  test('a network failure (nothing listening) is network, after one retry', async () => {
    const gone = await startLlmServer();
    const url = gone.url;
    await gone.close();
    const input = await new LlmClient({ endpoint: `${url}/v1`, model: 'm', apiKey: KEY, backoffMs: BACKOFF_MS }).answer(request(9), { schema: SCHEMA });
    assert.equal(input.kind, 'network');
    assert.match(input.message, /ECONNREFUSED|fetch failed/);
    assertNoKey(input, 'the network error');
  });

  test('the client object itself does not show the key', () => {
    const c = client();
    assertNoKey(c, 'the client');
    assertNoKey(String(c), 'String(client)');
    assert.deepEqual(JSON.parse(JSON.stringify(c)), { endpoint: `${server.url}/v1`, model: 'test-model', sendImages: true, hasKey: true });
  });
});

describe('LlmBroker', () => {
  const outputs = (...list) => list.map((output, i) => ({ t_s: i, output }));
  const llmRequest = (id, extra) => ({ type: 'llm_request', ...request(id, extra) });

  test('limits concurrency and delivers one input per request', async () => {
    server.script(['slow', 'slow', 'slow', 'slow', 'slow']);
    const delivered = [];
    const broker = new LlmBroker({ client: client(), schemaFor: () => SCHEMA, deliver: (i) => delivered.push(i), maxInFlight: 2 });
    const n = broker.handleOutputs(outputs(...[1, 2, 3, 4, 5].map((id) => llmRequest(id)), { type: 'utterance', text: 'hi' }));
    assert.equal(n, 5);
    assert.equal(broker.active.size, 2);
    assert.equal(broker.queue.length, 3);
    await broker.idle();
    assert.deepEqual(delivered.map((d) => d.id).sort(), [1, 2, 3, 4, 5]);
    assert.ok(delivered.every((d) => d.type === 'llm_reply' && d.text === VALID_CONTENT));
    assert.equal(server.requests.length, 5);
    assert.equal(server.maxActive, 2, 'the server never saw more than 2 at once');
    assert.equal(broker.stats.maxInFlight, 2);
  });

  test('llm_cancel: a queued request is never sent, an in-flight one is aborted; nothing is delivered', async () => {
    server.script(['hang', 'hang', 'hang']);
    const delivered = [];
    const broker = new LlmBroker({ client: client(), schemaFor: () => SCHEMA, deliver: (i) => delivered.push(i), maxInFlight: 2 });
    broker.handleOutputs(outputs(llmRequest(1), llmRequest(2), llmRequest(3)));
    await waitFor(() => server.requests.length === 2);
    broker.handleOutputs(outputs({ type: 'llm_cancel', id: 3 })); // queued
    const aborted = server.nextAbort();
    broker.handleOutputs(outputs({ type: 'llm_cancel', id: 1 }, { type: 'llm_cancel', id: 2 }));
    await broker.idle();
    await aborted;
    await waitFor(() => server.requests.every((r) => r.aborted));
    await sleep(50);
    assert.equal(server.requests.length, 2, 'the queued request was never sent');
    assert.deepEqual(delivered, []);
    assert.equal(broker.stats.cancelled, 3);
    assert.equal(broker.handleOutput({ type: 'llm_cancel', id: 99 }), true, 'an unknown id is ignored');
  });

  test('resolves views to images through imageSource; missing frames are skipped', async () => {
    const calls = [];
    const imageSource = async (ts, box) => {
      calls.push([ts, box]);
      if (ts === 102.5) return null; // the frame is gone
      if (ts === 103.75) throw new Error('decode failed');
      return IMG(ts);
    };
    const delivered = [];
    const views = [...request(1).views, { frame_timestamp_s: 104, box_norm: [0, 0, 1, 1], azimuth_deg: 0, quality: 0.1 }];
    const broker = new LlmBroker({ client: client(), schemaFor: (name) => (name === 'touvigation_object_v1' ? SCHEMA : null), imageSource, deliver: (i) => delivered.push(i) });
    broker.handleOutputs(outputs(llmRequest(11, { views })));
    await broker.idle();
    assert.deepEqual(calls, views.map((v) => [v.frame_timestamp_s, v.box_norm]));
    const content = server.requests[0].body.messages[1].content;
    assert.match(content[0].text, /\nImages attached: 2 of 4 views\.$/);
    assert.deepEqual(content.slice(1).map((p) => p.image_url.url), [IMG(101.234), IMG(104)]);
    assert.deepEqual(delivered, [{ type: 'llm_reply', id: 11, text: VALID_CONTENT }]);
  });

  test('without image consent imageSource is never called', async () => {
    let called = 0;
    const delivered = [];
    const broker = new LlmBroker({ client: client({ sendImages: false }), schemaFor: () => SCHEMA, imageSource: async () => (called += 1, IMG(0)), deliver: (i) => delivered.push(i) });
    broker.handleOutputs(outputs(llmRequest(12)));
    await broker.idle();
    assert.equal(called, 0);
    assert.equal(server.requests[0].body.messages[1].content.length, 1);
    assert.equal(delivered[0].type, 'llm_reply');
  });

  test('disabled: each request is answered llm_error disabled at once, with no HTTP', async () => {
    const delivered = [];
    const broker = new LlmBroker({ client: null, schemaFor: () => SCHEMA, deliver: (i) => delivered.push(i) });
    assert.equal(broker.enabled, false);
    broker.handleOutputs(outputs(llmRequest(21), llmRequest(22)));
    assert.deepEqual(delivered, [], 'not from inside the output loop');
    await Promise.resolve();
    assert.deepEqual(delivered.map((d) => [d.type, d.id, d.kind]), [['llm_error', 21, 'disabled'], ['llm_error', 22, 'disabled']]);
    // Enabled in settings but no endpoint: disabled too (from the client).
    const b2 = createLlmBroker({ settings: { enabled: true, endpoint: '', model: 'm', apiKey: KEY }, schemaFor: () => JSON.stringify(SCHEMA), deliver: (i) => delivered.push(i) });
    b2.handleOutputs(outputs(llmRequest(23)));
    await b2.idle();
    assert.deepEqual([delivered[2].id, delivered[2].kind], [23, 'disabled']);
    // Not enabled at all.
    const b3 = createLlmBroker({ settings: { enabled: false, endpoint: server.url, model: 'm' }, schemaFor: () => SCHEMA, deliver: (i) => delivered.push(i) });
    b3.handleOutputs(outputs(llmRequest(24)));
    await b3.idle();
    await Promise.resolve();
    assert.deepEqual([delivered[3].id, delivered[3].kind], [24, 'disabled']);
    assert.equal(server.requests.length, 0);
    assertNoKey(delivered, 'disabled errors');
  });

  test('turning the LLM off answers what is in flight with disabled', async () => {
    server.script(['hang']);
    const delivered = [];
    const broker = createLlmBroker({
      settings: { enabled: true, endpoint: `${server.url}/v1`, model: 'm', apiKey: KEY, sendImages: false },
      schemaFor: () => JSON.stringify(SCHEMA),
      deliver: (i) => delivered.push(i),
      backoffMs: BACKOFF_MS,
    });
    broker.handleOutputs(outputs(llmRequest(31)));
    await waitFor(() => server.requests.length === 1);
    assert.deepEqual(server.requests[0].body.response_format.json_schema.schema, SCHEMA, 'the engine schema string, parsed');
    broker.updateSettings({ enabled: false });
    await broker.idle();
    await sleep(20);
    assert.deepEqual(delivered.map((d) => [d.id, d.kind]), [[31, 'disabled']]);
    assert.ok(server.requests[0].aborted);
  });

  test('an unknown schema name is answered without HTTP', async () => {
    const delivered = [];
    const broker = new LlmBroker({ client: client(), schemaFor: () => null, deliver: (i) => delivered.push(i) });
    broker.handleOutputs(outputs(llmRequest(41, { schema_name: 'nope' })));
    await broker.idle();
    assert.equal(delivered[0].kind, 'disabled');
    assert.match(delivered[0].message, /no reply schema named nope/);
    assert.equal(server.requests.length, 0);
  });
});

test('the key was never written to the console', () => {
  // Runs last in this file (tests run in order): everything above has used the key. The capture
  // works (the canary from before() is there) and web/llm.js writes nothing at all.
  assert.equal(consoleLines[0], 'llm-client.test: console capture on');
  for (const line of consoleLines) assertNoKey(line, 'the console');
  assert.deepEqual(consoleLines.slice(1), [], 'web/llm.js wrote to the console');
});

async function waitFor(cond, ms = 2000) {
  const t0 = performance.now();
  while (!cond()) {
    if (performance.now() - t0 > ms) throw new Error('timed out waiting');
    await sleep(5);
  }
}

function sleep(ms) {
  return new Promise((r) => setTimeout(r, ms));
}
