// web/live.js in Chromium with the real wasm engine: timers fire with no input arriving, the
// recording stops at its size limit (kept, replayable) while guidance goes on, and an engine that
// throws closes the session once, with one message, instead of failing on every call.

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { openHtmlPage, startHarness, stopHarness } from './harness.mjs';

let h;
before(async () => {
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

describe('LiveSession (web/live.js)', () => {
  test('timers fire without inputs; the recording stops at its limit and still replays; a trap closes once', async () => {
    // A blank same-origin page under the app's CSP, where the modules are imported.
    const csp = "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'";
    const html = `<!doctype html><meta http-equiv="Content-Security-Policy" content="${csp}"><title>blank</title>`;
    const { page, context, errors } = await openHtmlPage(h, '/__blank', html);
    try {
      const r = await page.evaluate(async () => {
        const pkg = await import('/pkg/touvigation.js');
        await pkg.default();
        const { LiveSession } = await import('/web/live.js');
        let clock = 0;
        const outputs = [];
        const problems = [];
        const s = new LiveSession({ pkg, clock: () => clock, onOutput: (e) => outputs.push(e), onProblem: (m) => problems.push(m), maxRecordingBytes: 250_000 });
        const frame = (t) => ({
          timestamp_s: 100 + t,
          world_from_camera: { position_m: [0, 1.3, 0], orientation_xyzw: [0, 0, 0, 1] },
          intrinsics: { fx: 200, fy: 200, cx: 80, cy: 60, width_px: 160, height_px: 120 },
          tracking: 'normal',
          depth_size: { width_px: 160, height_px: 120 },
        });
        const depth = new Float32Array(160 * 120).fill(2);
        const conf = new Uint8Array(160 * 120).fill(2);
        for (let i = 0; i < 5; i++) {
          clock = i * 0.1;
          s.frame(clock, frame(clock), depth, conf);
        }
        // No frame for 3 s: only the timer can say the camera stopped.
        clock = 3;
        s.pump();
        const stalled = outputs.some((e) => e.output.type === 'warning' && e.output.code === 'camera_stalled');
        const recording = s.recording;
        const bytes = s.stopRecording();
        const transcript = pkg.replayTranscript(bytes);
        // A trapped engine: every later call would throw; the session closes with one message.
        s.engine.handleInput = () => {
          throw new Error('unreachable executed');
        };
        s.input(3.1, { type: 'user_command', text: 'stop', source: 'typed' });
        s.input(3.2, { type: 'user_command', text: 'stop', source: 'typed' });
        const closedAfterTrap = s.closed;
        const problemsAfterTrap = problems.length;
        s.close();
        return { stalled, recording, bytes: bytes.length, transcript, problems, closedAfterTrap, problemsAfterTrap };
      });
      assert.ok(r.stalled, 'the stall watchdog fired from pump() alone');
      assert.equal(r.recording, false, 'recording stopped at 250 kB (each depth frame is 96 kB)');
      assert.ok(r.bytes > 0, 'the recording made before the limit is kept');
      assert.ok(r.transcript.length > 0, 'and it replays');
      assert.match(r.problems[0], /recording reached its size limit/);
      assert.ok(r.closedAfterTrap);
      assert.equal(r.problemsAfterTrap, 2, 'one message for the limit, one for the failed engine');
      assert.match(r.problems[1], /engine failed/);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
