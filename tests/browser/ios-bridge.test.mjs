// The iOS native bridge (web/ios-bridge.js, docs/bridge.md), run by `node --test tests/browser/`.
//
// A fake native host (fake-ios-host.js) stands in for the Swift shell inside chromium, on a test
// page with the app's own Content-Security-Policy. Checks:
//  (a) a recorded session played through the protocol (fake host -> IosBridge -> LiveSession)
//      gives the engine the same inputs at the same session times, so the live outputs match the
//      original's replay transcript and the live recording replays to that transcript again
//      (fixtures/sessions/l1-short.mcap, and the synthetic room with a camera stall, whose
//      watchdog timer must fire at its deadline as in the replay);
//  (b) a protocol version mismatch, a silent host and a missing host are reported clearly;
//  (c) malformed and truncated messages and failed, wrong-sized and late depth fetches are
//      counted and reported, never thrown into the host, and the input order is kept;
//  (d) speak / haptic / recognition / session / save_recording are posted in the documented shapes
//      (and the accessibility message and feedSpeechCommands: false reach the page as documented);
//  (e) depth by URL, by base64 and as uint16 millimetres gives the engine the same input.
// (a) needs `sessionInputs` in pkg/ and is skipped, saying so, while pkg/ predates it.

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { ROOT, startHarness, stopHarness } from './harness.mjs';
import { depthPayload, installFakeIosHost, routeFakeDepth } from './fake-ios-host.js';
import { makeSyntheticSession } from './synthetic-session.mjs';
import * as wasm from '../../pkg/touvigation.js';

const SESSION = 'fixtures/sessions/l1-short.mcap';
const TEST_PAGE = '/__ios_bridge_test.html';
// The app's own policy, so the bridge is tested under what the page really allows.
const CSP = fs.readFileSync(path.join(ROOT, 'index.html'), 'utf8').match(/http-equiv="Content-Security-Policy" content="([^"]+)"/)?.[1];
const TEST_HTML = `<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="${CSP}"><title>iOS bridge test</title></head>
<body><main><h1>iOS bridge test</h1></main></body></html>`;

wasm.initSync({ module: fs.readFileSync(path.join(ROOT, 'pkg/touvigation_bg.wasm')) });

let h;
before(async () => {
  assert.ok(CSP, 'index.html has no Content-Security-Policy meta tag to mirror');
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

/** A page with the fake host installed and `/__fake_depth/` answered from Node. */
async function bridgePage(initArg, depthRoutes = {}, files = {}) {
  const context = await h.browser.newContext();
  await context.addInitScript(installFakeIosHost, initArg);
  const page = await context.newPage();
  const errors = [];
  page.on('console', (msg) => {
    // A depth URL answered 404 on purpose shows up as a resource error; nothing else may.
    if (msg.type() === 'error' && !/status of 404|status of 500|ERR_ABORTED|ERR_FAILED/.test(msg.text())) errors.push(`console: ${msg.text()}`);
  });
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  await page.route(`**${TEST_PAGE}`, (route) => route.fulfill({ status: 200, contentType: 'text/html; charset=utf-8', body: TEST_HTML }));
  for (const [route, body] of Object.entries(files)) await page.route(`**${route}`, (r) => r.fulfill({ status: 200, contentType: 'application/octet-stream', body }));
  const depth = await routeFakeDepth(page, depthRoutes);
  await page.goto(h.baseUrl + TEST_PAGE);
  return { page, context, errors, depth };
}

/** A plain sentence for a screen reader: capitalised, ends with a full stop, no code or markup. */
function assertSentence(text) {
  assert.match(text, /^[A-Z][^<>{}_`]*\.$/, `not a plain sentence: ${text}`);
}

/** What `touvigation replay` prints for an utterance (engine/src/transcript.rs). */
function utteranceBody(u) {
  return `utterance ${u.priority} ${u.language}${u.interrupt ? ' interrupt' : ''} ${JSON.stringify(u.text)}`;
}

/**
 * Play `bytes` (served at `sessionUrl`) through fake host -> IosBridge -> LiveSession and compare
 * with the original: inputs, replay transcripts, live outputs.
 */
async function playThrough(t, bytes, sessionUrl) {
  if (typeof wasm.sessionInputs !== 'function') {
    t.diagnostic('pkg/ has no sessionInputs yet: rebuild the engine (bash scripts/build.sh) to run this test');
    t.skip('pkg/ predates sessionInputs');
    return;
  }
  const decoded = wasm.sessionInputs(bytes);
  const frames = decoded.inputs.filter((e) => e.input.type === 'frame');
  const depthFrames = frames.filter((e) => e.depth_m?.length > 0).length;
  const { page, context, errors } = await bridgePage({ mode: 'play', sessionUrl, depth: 'alternate', format: 'alternate' }, { inputs: decoded.inputs }, { [sessionUrl]: bytes });
  try {
    const r = await page.evaluate(async (sessionUrl) => {
      const mod = await import('/pkg/touvigation.js');
      await mod.default();
      const { LiveSession } = await import('/web/live.js');
      const { IosBridge } = await import('/web/ios-bridge.js');
      const original = new Uint8Array(await (await fetch(sessionUrl)).arrayBuffer());
      const player = new mod.Player(original);
      const meta = player.meta();
      player.free();
      const outputs = [];
      const problems = [];
      const speech = [];
      const states = [];
      let bridge = null;
      const session = new LiveSession({
        pkg: mod,
        config: meta.config,
        source: 'ios',
        description: 'ios-bridge test',
        onOutput: (e) => outputs.push(e),
        clock: () => (bridge ? bridge.now_s() : 0),
      });
      // The fake plays faster than real time, so no wall-clock wake-ups (pumpInterval_ms 0),
      // and nothing may be given up: roomy depth timeout and queue.
      bridge = new IosBridge({
        session,
        pumpInterval_ms: 0,
        depthTimeout_ms: 60_000,
        maxQueue: 1_000_000,
        onError: (e) => problems.push(e),
        onSpeechResult: (s) => speech.push(s),
        onState: (s) => states.push(s),
      });
      const hello = await bridge.start();
      await window.__fakeIosHost.done;
      await bridge.whenIdle();
      const recording = session.stopRecording();
      // The recording against the original, input by input: same times, same JSON, same buffers.
      const a = mod.sessionInputs(original).inputs;
      const b = mod.sessionInputs(recording).inputs;
      const diffs = [];
      const same = (x, y) => x === y || (x?.length === y?.length && Array.prototype.every.call(x ?? [], (v, i) => Object.is(v, y[i])));
      for (let i = 0; i < Math.max(a.length, b.length) && diffs.length < 5; i++) {
        const x = a[i];
        const y = b[i];
        if (!x || !y) diffs.push(`input ${i}: missing on one side`);
        else if (!Object.is(x.t_s, y.t_s)) diffs.push(`input ${i}: t_s ${x.t_s} vs ${y.t_s}`);
        else if (JSON.stringify(x.input) !== JSON.stringify(y.input)) diffs.push(`input ${i}: ${JSON.stringify(x.input).slice(0, 200)} vs ${JSON.stringify(y.input).slice(0, 200)}`);
        else if (!same(x.depth_m, y.depth_m) || !same(x.confidence, y.confidence)) diffs.push(`input ${i}: depth or confidence differs`);
      }
      const host = window.__fakeIosHost;
      bridge.stop();
      return {
        hello,
        original: mod.replayTranscript(original),
        recorded: mod.replayTranscript(recording),
        live: outputs,
        problems,
        speech,
        states,
        stats: bridge.stats,
        counts: session.counts,
        plan: host.plan,
        threw: host.threw,
        playError: host.playError,
        postedTypes: host.posted.map((m) => m.type),
        diffs,
        inputs: [a.length, b.length],
      };
    }, sessionUrl);

    assert.equal(r.playError, null, r.playError);
    assert.deepEqual(r.threw, []);
    assert.equal(r.hello.protocol_version, 1);
    assert.equal(r.hello.capabilities.depth_url, true);
    assert.deepEqual(r.postedTypes.slice(0, 2), ['hello', 'session']);
    assert.deepEqual(r.problems, [], 'no problems reported');
    // Every transport and format was exercised.
    assert.ok(r.plan.url > 0 && r.plan.base64 > 0, `transports ${JSON.stringify(r.plan)}`);
    assert.ok(r.plan.float32 > 0 && r.plan.uint16_mm > 0, `formats ${JSON.stringify(r.plan)}`);
    assert.equal(r.stats.frames, frames.length);
    assert.equal(r.stats.depthFetched + r.stats.depthInline, depthFrames);
    assert.equal(r.stats.depthFetched, r.plan.url);
    assert.equal(r.stats.framesWithoutDepth + r.stats.malformed + r.stats.dropped + r.stats.sinkErrors, 0, JSON.stringify(r.stats));
    assert.equal(r.stats.fed, decoded.inputs.length);
    // Same inputs at the same times: the recording is the original, input for input.
    assert.deepEqual(r.inputs, [decoded.inputs.length, decoded.inputs.length]);
    assert.deepEqual(r.diffs, []);
    assert.ok(r.original.length > 0 && r.original.some((l) => / utterance /.test(l)), 'the original transcript says something');
    assert.deepEqual(r.recorded, r.original);
    // The live outputs are the original transcript's lines: time (to the printed ms), kind and,
    // for utterances, the full line.
    assert.equal(r.live.length, r.original.length, `live ${r.live.length} outputs, transcript ${r.original.length} lines`);
    r.live.forEach((e, i) => {
      const m = r.original[i].match(/^\s*(\S+) ((\S+).*)$/);
      assert.ok(Math.abs(Number(m[1]) - e.t_s) <= 0.0005 + 1e-9, `line ${i}: ${r.original[i]} vs t ${e.t_s}`);
      assert.equal(e.output.type, m[3], `line ${i}: ${r.original[i]}`);
      if (e.output.type === 'utterance') assert.equal(utteranceBody(e.output), m[2], `line ${i}`);
    });
    // Voice commands came as streaming recognition: a partial, then the final one.
    const voice = decoded.inputs.filter((e) => e.input.type === 'user_command' && e.input.source === 'voice');
    assert.deepEqual(
      r.speech.map((s) => [s.final, s.text, s.t_s]),
      voice.flatMap((c) => [
        [false, c.input.text.split(' ')[0], c.t_s],
        [true, c.input.text, c.t_s],
      ]),
    );
    assert.deepEqual(r.states.at(-1), { kind: 'session_state', state: 'stopped', reason: 'ended' });
    assert.equal(r.counts.rejected, 0);
    assert.deepEqual(errors, []);
    t.diagnostic(`${decoded.inputs.length} inputs, ${frames.length} frames (${depthFrames} with depth: ${JSON.stringify(r.plan)}), ${r.live.length} outputs; queue max ${r.stats.queueMax}`);
  } finally {
    await context.close();
  }
}

describe('iOS bridge', () => {
  test('(a) a recorded session played through the fake host gives the original transcript', async (t) => {
    await playThrough(t, fs.readFileSync(path.join(ROOT, SESSION)), `/${SESSION}`);
  });

  test('(a) a session with a camera stall and typed commands: the engine timers fire as in the replay', async (t) => {
    // The synthetic room of the app test: 1.6 s without frames (the stall watchdog), a tracking
    // glitch, typed and button commands (sent as passthrough inputs), depth not in whole mm.
    await playThrough(t, Buffer.from(await makeSyntheticSession()), '/__synthetic-session.mcap');
  });

  test('(b) a version mismatch, a silent host and a missing host are reported clearly', async () => {
    const mismatch = await bridgePage({ protocol_version: 2 });
    try {
      const r = await mismatch.page.evaluate(async () => {
        const { IosBridge, BridgeError } = await import('/web/ios-bridge.js');
        const calls = [];
        const sink = { frame: () => calls.push('frame'), frameMillimetres: () => calls.push('mm'), input: () => calls.push('input') };
        const problems = [];
        const bridge = new IosBridge({ session: sink, onError: (e) => problems.push(e), pumpInterval_ms: 0 });
        let rejected = null;
        try {
          await bridge.start();
        } catch (e) {
          rejected = { name: e.name, code: e.code, message: e.message, isBridgeError: e instanceof BridgeError, detail: e.detail };
        }
        // Data from an incompatible host is not used.
        window.__fakeIosHost.send({ type: 'steps', host_time_s: 1, cumulative: 3 });
        return { rejected, problems, posted: window.__fakeIosHost.posted, calls, stats: bridge.stats, state: bridge.state, threw: window.__fakeIosHost.threw };
      });
      assert.equal(r.rejected?.code, 'version_mismatch');
      assert.equal(r.rejected.isBridgeError, true);
      assert.equal(r.rejected.detail.host_protocol_version, 2);
      assertSentence(r.rejected.message);
      assert.match(r.rejected.message, /update/i);
      assert.equal(r.problems[0].code, 'version_mismatch');
      assert.equal(r.problems[0].fatal, true);
      assert.equal(r.problems[0].message, r.rejected.message);
      const sent = r.posted.find((m) => m.type === 'error');
      assert.deepEqual({ ...sent, message: typeof sent.message }, { type: 'error', code: 'version_mismatch', message: 'string', protocol_version: 1, host_protocol_version: 2 });
      assert.ok(!r.posted.some((m) => m.type === 'session'), 'no session was started');
      assert.deepEqual(r.calls, []);
      assert.equal(r.stats.dropped, 1);
      assert.equal(r.state, 'failed');
      assert.deepEqual(r.threw, []);
      assert.deepEqual(mismatch.errors, []);
    } finally {
      await mismatch.context.close();
    }

    const silent = await bridgePage({ answerHello: false });
    try {
      const r = await silent.page.evaluate(async () => {
        const { IosBridge } = await import('/web/ios-bridge.js');
        const sink = { frame() {}, frameMillimetres() {}, input() {} };
        const problems = [];
        const caught = async (bridge) => {
          try {
            await bridge.start();
            return null;
          } catch (e) {
            return { code: e.code, message: e.message };
          }
        };
        const timeout = await caught(new IosBridge({ session: sink, helloTimeout_ms: 150, onError: (e) => problems.push(e), pumpInterval_ms: 0 }));
        const noHost = await caught(new IosBridge({ session: sink, win: {}, onError: (e) => problems.push(e) }));
        return { timeout, noHost, problems, available: [IosBridge.available(window), IosBridge.available({}), IosBridge.available(null)] };
      });
      assert.equal(r.timeout.code, 'hello_timeout');
      assertSentence(r.timeout.message);
      assert.equal(r.noHost.code, 'no_host');
      assertSentence(r.noHost.message);
      assert.deepEqual(r.problems.map((p) => [p.code, p.fatal]), [['hello_timeout', true], ['no_host', true]]);
      assert.deepEqual(r.available, [true, false, false]);
    } finally {
      await silent.context.close();
    }
  });

  test('(c) malformed messages and failed depth are counted and reported, never thrown, order kept', async () => {
    const W = 4;
    const H = 3;
    const good = depthPayload(Float32Array.from({ length: W * H }, (_, i) => 1 + i / 8), new Uint8Array(W * H).fill(2), 'float32');
    const scripted = new Map([
      ['good', good],
      ['short', Buffer.alloc(10)],
      ['broken', { status: 500, body: 'server error' }],
      ['hang', { hang: true }],
      ['hang2', { hang: true }],
    ]);
    const { page, context, errors, depth } = await bridgePage({ host_time_base_s: 10 }, { scripted });
    try {
      const r = await page.evaluate(async ({ W, H }) => {
        const { IosBridge } = await import('/web/ios-bridge.js');
        const host = window.__fakeIosHost;
        const events = [];
        const sink = {
          frame: (t, f, d, c) => events.push(['frame', t, f.timestamp_s, d ? d.length : 0, c ? c.length : 0, f.depth_size ?? null]),
          frameMillimetres: (t, f, d, c) => events.push(['mm', t, f.timestamp_s, d.length, c ? c.length : 0, f.depth_size ?? null]),
          input: (t, i) => {
            if (i.cumulative === 99) throw new Error('the sink failed');
            events.push([i.type, t, i.cumulative ?? i.text]);
          },
        };
        const problems = [];
        const speech = [];
        const bridge = new IosBridge({ session: sink, onError: (e) => problems.push(e), onSpeechResult: (s) => speech.push(s), depthTimeout_ms: 1000, pumpInterval_ms: 0 });
        await bridge.start();

        const pose = { position_m: [0, 1.2, 0], orientation_xyzw: [0, 0, 0, 1] };
        const intrinsics = { fx: 4.5, fy: 4.5, cx: 2, cy: 1.5, width_px: W, height_px: H };
        const frame = (seq, t, depth) => ({ type: 'frame', seq, host_time_s: t, timestamp_s: t, world_from_camera: pose, intrinsics, tracking: 'normal', ...(depth ? { depth } : {}) });
        const url = (name, confidence = true) => ({ width_px: W, height_px: H, format: 'float32', url: `/__fake_depth/${name}`, confidence });
        const throwing = {};
        Object.defineProperty(throwing, 'type', {
          get() {
            throw new Error('a getter that throws');
          },
        });
        const malformed = [
          'not json',
          '{"type": "frame", "seq": 1, ',
          null,
          42,
          [],
          {},
          { type: 'nope' },
          throwing,
          { type: 'frame', seq: 1 },
          { ...frame(1, 10.05), world_from_camera: { position_m: [0, NaN, 0], orientation_xyzw: [0, 0, 0, 1] } },
          { ...frame(1, 10.05), world_from_camera: { position_m: [0, 1, 0], orientation_xyzw: [0, 0, 1] } },
          // eslint-disable-next-line no-sparse-arrays
          { ...frame(1, 10.05), world_from_camera: { position_m: [0, , 0], orientation_xyzw: [0, 0, 0, 1] } }, // a hole
          { ...frame(1, 10.05), tracking: 'great' },
          { ...frame(1, 10.05), host_time_s: 'soon' },
          frame(1, 10.05, { ...url('good'), depth_base64: 'AAAA' }),
          frame(1, 10.05, { ...url('good'), url: 'https://example.com/depth' }),
          frame(1, 10.05, { ...url('good'), url: '//example.com/depth' }),
          frame(1, 10.05, { width_px: W, height_px: H, format: 'float32', depth_base64: 'AAAA' }),
          frame(1, 10.05, { width_px: W, height_px: H, format: 'float32', depth_base64: '@@not base64@@' }),
          frame(1, 10.05, { width_px: 5000, height_px: 5000, format: 'uint16_mm', url: '/__fake_depth/good' }),
          frame(1, 10.05, { width_px: W, height_px: H, format: 'float16', url: '/__fake_depth/good' }),
          { type: 'steps', host_time_s: 10.06, cumulative: -1 },
          { type: 'steps', host_time_s: 10.06, cumulative: 1.5 },
          { type: 'detections', host_time_s: 10.06, frame_timestamp_s: 10, items: 'boxes' },
          { type: 'detections', host_time_s: 10.06, frame_timestamp_s: 10, items: [{ label: 'cup', score: 0.9, box_norm: [0, 0, 1] }] },
          { type: 'hand_pose', host_time_s: 10.06, frame_timestamp_s: 10, joints: {} },
          { type: 'speech_result', host_time_s: 10.06, text: 'stop', language: 'en' },
          { type: 'speech_result', host_time_s: 10.06, text: 'stop', final: true, language: 'fr' },
          { type: 'input', host_time_s: 10.06, input: { type: 'frame' } },
          { type: 'error', message: 'no code' },
          { type: 'session_state', state: 'asleep' },
        ];
        let threwOut = 0;
        for (const m of malformed) {
          try {
            bridge.receive(m);
          } catch {
            threwOut += 1;
          }
        }
        await host.sendAll([
          frame(0, 10.0),
          frame(1, 10.1, url('missing')), // 404
          { type: 'steps', host_time_s: 10.11, cumulative: 1 },
          frame(2, 10.2, url('short')), // a payload of the wrong size
          { type: 'steps', host_time_s: 10.21, cumulative: 2 },
          frame(3, 10.3, url('hang')), // never answers: the timeout
          { type: 'speech_result', host_time_s: 10.31, text: 'sto', final: false, language: 'en' },
          { type: 'speech_result', host_time_s: 10.32, text: 'stop', final: true, language: 'en' },
          frame(3, 10.33), // seq not increasing
        ]);
        // After three failures in a row (404, wrong size, timeout) the page asks for inline depth.
        await bridge.whenIdle();
        await host.sendAll([
          frame(5, 10.4, url('good')), // one frame missed (seq 4)
          { type: 'steps', host_time_s: 10.41, cumulative: 3 },
        ]);
        await bridge.whenIdle();
        const first = { events: events.splice(0), problems: problems.splice(0), speech, stats: bridge.stats, threwOut };
        bridge.stop();

        // A second bridge: a bounded queue behind a depth fetch that never ends, and a failing sink.
        const second = new IosBridge({ session: sink, onError: (e) => problems.push(e), depthTimeout_ms: 60_000, maxQueue: 3, pumpInterval_ms: 0 });
        await second.start();
        await host.sendAll([
          frame(0, 20.0, url('hang2')),
          { type: 'steps', host_time_s: 20.01, cumulative: 10 },
          { type: 'steps', host_time_s: 20.02, cumulative: 11 },
          { type: 'steps', host_time_s: 20.03, cumulative: 99 }, // the sink throws on this one
          { type: 'steps', host_time_s: 20.04, cumulative: 12 },
        ]);
        await second.whenIdle();
        const stats2 = second.stats;
        second.stop();
        // After stop, nothing more is taken: the receiver is gone, and a stale reference drops it.
        const delivered = host.send({ type: 'steps', host_time_s: 20.05, cumulative: 13 });
        second.receive({ type: 'steps', host_time_s: 20.05, cumulative: 13 });
        return { first, second: { events, problems, stats: stats2, statsAfterStop: second.stats, delivered }, posted: host.posted, threw: host.threw };
      }, { W, H });
      await depth.release();

      assert.deepEqual(r.threw, [], 'receive never threw into the host');
      const { first } = r;
      assert.equal(first.threwOut, 0);
      const MALFORMED = 31;
      assert.equal(first.stats.malformed, MALFORMED);
      const bad = first.problems.filter((p) => p.code === 'bad_message');
      assert.equal(bad.length, MALFORMED);
      for (const p of bad) {
        assert.equal(p.fatal, false);
        assert.match(p.message, /^A message from the iPhone app was not understood: .+\.$/);
      }
      assert.ok(bad.some((p) => /position_m\[1\]: expected a finite number/.test(p.message)), 'the reason names the field');
      assert.ok(bad.some((p) => /not valid JSON/.test(p.message)));
      assert.ok(bad.some((p) => /exactly one of url and depth_base64/.test(p.message)));
      assert.ok(bad.some((p) => /could not be read \(a getter that throws\)/.test(p.message)));
      // Order kept: every input waited for the frame before it; frames without their depth went on without a size.
      assert.deepEqual(first.events, [
        // Session time is host time minus the host's hello (10 s): computed the same way here.
        ['frame', 10.0 - 10, 10.0, 0, 0, null],
        ['frame', 10.1 - 10, 10.1, 0, 0, null],
        ['steps', 10.11 - 10, 1],
        ['frame', 10.2 - 10, 10.2, 0, 0, null],
        ['steps', 10.21 - 10, 2],
        ['frame', 10.3 - 10, 10.3, 0, 0, null],
        ['user_command', 10.32 - 10, 'stop'],
        ['frame', 10.4 - 10, 10.4, W * H, W * H, { width_px: W, height_px: H }],
        ['steps', 10.41 - 10, 3],
      ]);
      assert.deepEqual(first.speech.map((s) => [s.text, s.final]), [['sto', false], ['stop', true]]);
      const s = first.stats;
      assert.deepEqual(
        [s.frames, s.depthFetched, s.depthFailed, s.depthTimedOut, s.framesWithoutDepth, s.dropped, s.seqGaps, s.fed, s.fallbackRequested, s.queued],
        [5, 1, 2, 1, 3, 1, 1, 9, 1, 0],
      );
      // Fetches end in their own time: compare the reports as a set.
      const codes = first.problems.map((p) => p.code).filter((c) => c !== 'bad_message');
      assert.deepEqual(codes.sort(), ['depth_fetch_failed', 'depth_fetch_failed', 'depth_timeout', 'dropped']);
      const fetchFailures = first.problems.filter((p) => p.code === 'depth_fetch_failed').map((p) => p.message);
      assert.ok(fetchFailures.some((m) => /HTTP status 404/.test(m)), fetchFailures.join(' '));
      assert.ok(fetchFailures.some((m) => /10 bytes, expected 60/.test(m)), fetchFailures.join(' '));
      for (const p of first.problems) assert.match(p.message, /^[A-Z].*\.$/);
      // The host heard about it: one bad_message report (rate-limited, with a count) and the ask for the fallback.
      const reports = r.posted.filter((m) => m.type === 'error');
      assert.equal(reports.length, 1);
      assert.equal(reports[0].code, 'bad_message');
      assert.equal(reports[0].count, 1);
      assert.deepEqual(r.posted.filter((m) => m.type === 'depth_transport'), [{ type: 'depth_transport', transport: 'base64', format: 'uint16_mm' }]);

      // Bounded queue: the frame went on without depth once 4 messages waited; the order held.
      assert.deepEqual(r.second.events, [
        ['frame', 20.0 - 10, 20.0, 0, 0, null],
        ['steps', 20.01 - 10, 10],
        ['steps', 20.02 - 10, 11],
        ['steps', 20.04 - 10, 12],
      ]);
      assert.equal(r.second.stats.depthQueueFull, 1);
      assert.equal(r.second.stats.sinkErrors, 1);
      assert.equal(r.second.stats.fed, 4);
      assert.deepEqual(r.second.problems.map((p) => p.code), ['depth_queue_full', 'session_error', 'dropped']);
      assert.equal(r.second.delivered, false);
      assert.equal(r.second.statsAfterStop.dropped, r.second.stats.dropped + 1);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('(d) speak, haptic, recognition, session and save_recording are posted as documented', async () => {
    const { page, context, errors } = await bridgePage({});
    try {
      const r = await page.evaluate(async () => {
        const { IosBridge, RECORDING_CHUNK_BYTES } = await import('/web/ios-bridge.js');
        const host = window.__fakeIosHost;
        const states = [];
        const bridge = new IosBridge({ session: { frame() {}, frameMillimetres() {}, input() {} }, app_version: '0.1.0', pumpInterval_ms: 0, onState: (s) => states.push(s) });
        const helloAnswer = await bridge.start();
        host.send({ type: 'accessibility', voiceover_running: true });
        const installed = typeof window.touvigationBridge?.receive === 'function' && Object.isFrozen(window.touvigationBridge);
        const from = host.posted.length;
        bridge.speak({ text: "Turn to 2 o'clock.", language: 'en', rate: 1.25, priority: 'warning', interrupt: true });
        bridge.speak({ text: 'Around you: a chair at 2 o’clock, 3 steps.' });
        bridge.speakUtterance({ text: '停。', language: 'zh', priority: 'urgent', interrupt: true }, 0.8);
        bridge.stopSpeaking();
        for (const p of ['tick', 'success', 'warning']) bridge.haptic(p);
        bridge.startRecognition('zh');
        bridge.stopRecognition();
        bridge.pause();
        bridge.resume();
        bridge.log('info', 'guide screen opened');
        const bytes = new Uint8Array(2 * RECORDING_CHUNK_BYTES + 1234);
        for (let i = 0; i < bytes.length; i++) bytes[i] = (i * 7 + (i >> 8)) & 255;
        const saved = await bridge.saveRecording(bytes, 'session-2025-01-01.mcap');
        const rejected = [];
        const attempt = (f) => {
          try {
            f();
            rejected.push(null);
          } catch (e) {
            rejected.push(e.name);
          }
        };
        attempt(() => bridge.haptic('buzz'));
        attempt(() => bridge.speak({ text: '' }));
        attempt(() => bridge.speak({ text: 'Hello.', language: 'fr' }));
        attempt(() => bridge.speak({ text: 'Hello.', rate: 9 }));
        attempt(() => bridge.startRecognition('de'));
        // With the page's own voice-input logic submitting commands, results only reach the callback.
        const inputs = [];
        const results = [];
        const quiet = new IosBridge({ session: { frame() {}, frameMillimetres() {}, input: (t, i) => inputs.push(i) }, feedSpeechCommands: false, onSpeechResult: (r) => results.push(r.text), pumpInterval_ms: 0 });
        bridge.stop();
        const postedByFirst = host.posted.slice(from);
        await quiet.start();
        host.send({ type: 'speech_result', host_time_s: 1, text: 'stop', final: true, language: 'en' });
        await quiet.whenIdle();
        quiet.stop();
        const notFed = { inputs, results };
        let badName = null;
        await bridge.saveRecording(bytes, '../escape.mcap').catch((e) => {
          badName = e.name;
        });
        return { notFed, helloAnswer, states, hello: host.posted[0], start: host.posted[1], posted: postedByFirst, saved, rejected, badName, installed, removed: window.touvigationBridge === undefined, size: bytes.length };
      });
      assert.deepEqual(r.hello, { type: 'hello', protocol_version: 1, app_version: '0.1.0' });
      assert.deepEqual(r.start, { type: 'session', action: 'start' });
      assert.equal(r.helloAnswer.voiceover_running, false);
      assert.deepEqual(r.states, [{ kind: 'accessibility', voiceover_running: true }]);
      assert.equal(r.installed, true);
      const chunks = r.posted.filter((m) => m.type === 'save_recording');
      const rest = r.posted.filter((m) => m.type !== 'save_recording');
      assert.deepEqual(rest, [
        { type: 'speak', text: "Turn to 2 o'clock.", language: 'en', rate: 1.25, priority: 'warning', interrupt: true },
        { type: 'speak', text: 'Around you: a chair at 2 o’clock, 3 steps.', language: 'en', rate: 1, priority: 'guidance', interrupt: false },
        { type: 'speak', text: '停。', language: 'zh', rate: 0.8, priority: 'urgent', interrupt: true },
        { type: 'stop_speaking' },
        { type: 'haptic', pattern: 'tick' },
        { type: 'haptic', pattern: 'success' },
        { type: 'haptic', pattern: 'warning' },
        { type: 'start_recognition', language: 'zh' },
        { type: 'stop_recognition' },
        { type: 'session', action: 'pause' },
        { type: 'session', action: 'resume' },
        { type: 'log', level: 'info', message: 'guide screen opened' },
        { type: 'session', action: 'stop' },
      ]);
      assert.deepEqual(r.saved, { name: 'session-2025-01-01.mcap', chunks: 3, bytes: r.size });
      assert.deepEqual(
        chunks.map(({ base64: _b, ...c }) => c),
        [0, 1, 2].map((index) => ({ type: 'save_recording', name: 'session-2025-01-01.mcap', index, count: 3, total_bytes: r.size, last: index === 2 })),
      );
      const joined = Buffer.concat(chunks.map((c) => Buffer.from(c.base64, 'base64')));
      const expected = Buffer.alloc(r.size);
      for (let i = 0; i < r.size; i++) expected[i] = (i * 7 + (i >> 8)) & 255;
      assert.ok(joined.equals(expected), 'the chunks reassemble to the recording');
      assert.deepEqual(r.rejected, ['RangeError', 'TypeError', 'RangeError', 'RangeError', 'RangeError']);
      assert.equal(r.badName, 'RangeError');
      assert.equal(r.removed, true);
      assert.deepEqual(r.notFed, { inputs: [], results: ['stop'] });
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('(e) depth by URL, by base64 and as millimetres gives the engine the same input', async () => {
    const W = 16;
    const H = 12;
    const depth_mm = Uint16Array.from({ length: W * H }, (_, i) => (i % 37 === 5 ? 0 : 400 + i * 13));
    const depth_m = Float32Array.from(depth_mm, (mm) => mm / 1000);
    const confidence = Uint8Array.from({ length: W * H }, (_, i) => i % 3);
    const f32 = depthPayload(depth_m, confidence, 'float32');
    const mm = depthPayload(depth_m, confidence, 'uint16_mm');
    const scripted = new Map([
      ['e/float32', f32],
      ['e/uint16_mm', mm],
    ]);
    const inline = {
      float32: [f32.subarray(0, W * H * 4).toString('base64'), f32.subarray(W * H * 4).toString('base64')],
      uint16_mm: [mm.subarray(0, W * H * 2).toString('base64'), mm.subarray(W * H * 2).toString('base64')],
    };
    const { page, context, errors } = await bridgePage({}, { scripted });
    try {
      const r = await page.evaluate(async ({ W, H, inline }) => {
        const mod = await import('/pkg/touvigation.js');
        await mod.default();
        const { LiveSession } = await import('/web/live.js');
        const { IosBridge } = await import('/web/ios-bridge.js');
        const host = window.__fakeIosHost;
        const session = new LiveSession({ pkg: mod, config: { seed: 7 }, source: 'ios', clock: () => 0 });
        const problems = [];
        const bridge = new IosBridge({ session, onError: (e) => problems.push(e), pumpInterval_ms: 0 });
        await bridge.start();
        // Intrinsics scaled to the depth map, as the reference host sends them.
        const intrinsics = { fx: (1458.7 * W) / 1920, fy: (1458.7 * H) / 1440, cx: W / 2, cy: H / 2, width_px: W, height_px: H };
        const pose = { position_m: [1.3, 1.22, 11.48], orientation_xyzw: [-0.1322, -0.0042, -0.003, 0.9912] };
        const paths = [
          ['url float32', { width_px: W, height_px: H, format: 'float32', url: '/__fake_depth/e/float32', confidence: true }],
          ['url uint16_mm', { width_px: W, height_px: H, format: 'uint16_mm', url: '/__fake_depth/e/uint16_mm', confidence: true }],
          ['base64 float32', { width_px: W, height_px: H, format: 'float32', depth_base64: inline.float32[0], confidence_base64: inline.float32[1] }],
          ['base64 uint16_mm', { width_px: W, height_px: H, format: 'uint16_mm', depth_base64: inline.uint16_mm[0], confidence_base64: inline.uint16_mm[1] }],
        ];
        const seen = [];
        for (let i = 0; i < paths.length; i++) {
          const t = 0.1 * (i + 1);
          await host.sendAll([{ type: 'frame', seq: i, host_time_s: t, timestamp_s: 100 + t, world_from_camera: pose, intrinsics, tracking: 'normal', depth: paths[i][1] }]);
          await bridge.whenIdle();
          const d = session.latestDepth();
          seen.push({ path: paths[i][0], timestamp_s: d.timestamp_s, width: d.width, height: d.height, depth_m: Array.from(d.depth_m), confidence: Array.from(d.confidence) });
        }
        // A Vision hand pose with the raw joint names, bottom-left origin: the engine takes it.
        const names = ['VNHLKWRI', 'VNHLKTCMC', 'VNHLKTMP', 'VNHLKTIP', 'VNHLKTTIP', 'VNHLKIMCP', 'VNHLKIPIP', 'VNHLKIDIP', 'VNHLKITIP', 'VNHLKMMCP', 'VNHLKMPIP', 'VNHLKMDIP', 'VNHLKMTIP', 'VNHLKRMCP', 'VNHLKRPIP', 'VNHLKRDIP', 'VNHLKRTIP', 'VNHLKPMCP', 'VNHLKPPIP', 'VNHLKPDIP', 'VNHLKPTIP'];
        const joints = names.map((name, k) => ({ name, x: 0.4 + 0.01 * k, y: 0.3 + 0.005 * k, confidence: 0.9 })).reverse();
        await host.sendAll([
          { type: 'hand_pose', host_time_s: 0.45, frame_timestamp_s: 100.4, chirality: 'right', origin: 'bottom_left', joints },
          { type: 'detections', host_time_s: 0.46, frame_timestamp_s: 100.4, items: [{ label: 'cup', score: 0.8, box_norm: [0.4, 0.4, 0.6, 0.7] }] },
        ]);
        await bridge.whenIdle();
        const snapshot = session.snapshot();
        const recording = session.stopRecording();
        const recorded = typeof mod.sessionInputs === 'function' ? mod.sessionInputs(recording).inputs.map((e) => ({ t_s: e.t_s, input: e.input, depth_m: e.depth_m ? Array.from(e.depth_m) : null })) : null;
        bridge.stop();
        return { seen, problems, counts: session.counts, accepted: [snapshot.frames_accepted, snapshot.depth_frames_accepted], stats: bridge.stats, recorded };
      }, { W, H, inline });
      assert.deepEqual(r.problems, []);
      assert.equal(r.counts.rejected, 0, 'the engine took every input');
      assert.deepEqual(r.accepted, [4, 4]);
      assert.deepEqual([r.stats.depthFetched, r.stats.depthInline], [2, 2]);
      const expected = { width: W, height: H, depth_m: Array.from(depth_m), confidence: Array.from(confidence) };
      for (const s of r.seen) {
        const { path: _p, timestamp_s: _t, ...rest } = s;
        assert.deepEqual(rest, expected, `${s.path} gives the engine the same depth`);
      }
      assert.deepEqual(r.seen.map((s) => s.timestamp_s), [1, 2, 3, 4].map((i) => 100 + 0.1 * i));
      if (r.recorded) {
        // The recorded frames differ only in their times.
        const frames = r.recorded.filter((e) => e.input.type === 'frame');
        const strip = ({ input: { timestamp_s: _t, ...input }, depth_m }) => ({ input, depth_m });
        for (const f of frames.slice(1)) assert.deepEqual(strip(f), strip(frames[0]));
        assert.deepEqual(r.recorded.map((e) => e.input.type), ['frame', 'frame', 'frame', 'frame', 'hand_pose', 'detections']);
      }
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
