// Browser test of live-session recording (web/recording.js, web/guide-screen.js), run by
// `node --test tests/browser/`: a live session on the guide screen is recorded; Stop offers a
// timestamped .mcap download (and "Save on the phone" inside the iOS app); the recording's
// replay (`replayTranscript`) says exactly what the live session said, at the same times; and
// "Open in the player" replays it on #player through the player's own path, to the same outputs.
//
// Sources: whatever the guide picks on a desktop (the simulated walk when pkg/ has SimWalk,
// driven with the arrow keys; otherwise a session without sensors, driven by typed commands);
// the fake iOS host (tests/browser/fake-ios-host.js) in scripted mode; and, when pkg/ has
// `sessionInputs`, a recorded session fed as live sensors (`?live=`) and played by the fake
// iOS host through the bridge protocol. Needs pkg/ (bash scripts/build.sh).

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { installFakeIosHost, routeFakeDepth } from './fake-ios-host.js';
import { openPage, OUT, ROOT, startHarness, stopHarness, WAIT_MS } from './harness.mjs';
import * as wasm from '../../pkg/touvigation.js';

const SHORT_SESSION = 'fixtures/sessions/l1-short.mcap';
const NAME = /^touvigation-[a-z]+-\d{4}-\d\d-\d\dT\d\d-\d\d-\d\d\.mcap$/;

let h;
before(async () => {
  h = await startHarness();
  wasm.initSync({ module: fs.readFileSync(path.join(ROOT, 'pkg/touvigation_bg.wasm')) });
});
after(async () => {
  await stopHarness(h);
});

const hasSessionInputs = () => typeof wasm.sessionInputs === 'function';

/** A transcript line (engine/src/transcript.rs) as `{ t_s, type, text? }`. */
function parseLine(line) {
  const m = /^\s*(-?[\d.]+) (\S+) ?(.*)$/.exec(line);
  assert.ok(m, `transcript line: ${line}`);
  const entry = { t_s: Number(m[1]), type: m[2] };
  if (entry.type === 'utterance') {
    const u = /^(\S+) (\S+)( interrupt)? (".*")$/.exec(m[3]);
    assert.ok(u, `utterance line: ${line}`);
    Object.assign(entry, { priority: u[1], language: u[2], interrupt: Boolean(u[3]), text: JSON.parse(u[4]) });
  }
  return entry;
}

/** The same for a live output. */
function liveEntry({ t_s, output }) {
  const entry = { t_s, type: output.type };
  if (output.type === 'utterance') Object.assign(entry, { priority: output.priority, language: output.language, interrupt: output.interrupt === true, text: output.text });
  return entry;
}

/** Two output lists agree: same outputs in the same order, times within the transcript's rounding. */
function assertSameOutputs(actual, expected, what) {
  const show = (l) => l.map((e) => `${e.t_s.toFixed(3)} ${e.type} ${e.text ?? ''}`).join('\n');
  assert.equal(actual.length, expected.length, `${what}: ${actual.length} vs ${expected.length} outputs\n${show(actual)}\n---\n${show(expected)}`);
  for (let i = 0; i < actual.length; i++) {
    const a = actual[i];
    const e = expected[i];
    assert.ok(Math.abs(a.t_s - e.t_s) <= 0.0006, `${what}: output ${i} at ${a.t_s} vs ${e.t_s}`);
    assert.deepEqual({ ...a, t_s: 0 }, { ...e, t_s: 0 }, `${what}: output ${i}`);
  }
}

/** After Stop: the offer, the recording's replay against the live outputs; returns what it found. */
async function checkRecording(page, { phone = false } = {}) {
  await page.waitForFunction(() => window.touvigation.live().recording && !document.getElementById('recording').hidden, null, { timeout: WAIT_MS });
  const r = await page.evaluate(async () => {
    const pkg = await import('/pkg/touvigation.js');
    const a = document.getElementById('recording-download');
    const bytes = window.touvigation.recordingBytes();
    return {
      name: a.download,
      href: a.getAttribute('href'),
      label: a.textContent,
      summary: document.querySelector('#recording [data-part="summary"]').textContent,
      savePhoneHidden: document.getElementById('recording-save-phone').hidden,
      transcript: pkg.replayTranscript(bytes),
      live: window.touvigation.liveOutputs(),
      bytes: bytes.length,
    };
  });
  assert.match(r.name, NAME);
  assert.match(r.href, /^blob:/);
  assert.equal(r.label, 'Download recording (.mcap)');
  assert.match(r.summary, /: \d+\.\d s, \d+ inputs, /);
  assert.equal(r.savePhoneHidden, !phone, phone ? 'Save on the phone is offered in the iOS app' : 'no Save on the phone outside the iOS app');
  const utterances = r.live.filter((e) => e.output.type === 'utterance');
  assert.ok(utterances.length >= 2, `live utterances: ${JSON.stringify(r.live)}`);
  assertSameOutputs(r.transcript.map(parseLine), r.live.map(liveEntry), 'replayTranscript vs live');
  return r;
}

/** "Open in the player": it plays there, and says the same at the same times. */
async function checkPlayer(page, r) {
  await page.click('#recording-open');
  await page.waitForFunction((name) => window.touvigation.screen() === 'player' && window.touvigation.state().session === name, r.name, { timeout: WAIT_MS });
  assert.equal(await page.evaluate(() => document.activeElement?.id), 'player-heading');
  await page.selectOption('#speed', '16');
  await page.waitForFunction(() => window.touvigation.state().done, null, { timeout: 60_000 });
  const played = await page.evaluate(() => window.touvigation.outputs());
  assertSameOutputs(played.map(liveEntry), r.live.map(liveEntry), 'player vs live');
  // The player's own times are the recording's, exactly.
  for (let i = 0; i < played.length; i++) assert.equal(played[i].t_s, r.live[i].t_s);
}

async function type(page, text) {
  await page.fill('#command-text', text);
  await page.press('#command-text', 'Enter');
}

describe('recording', () => {
  test('a live session on the guide is recorded, and replays to what was said', async (t) => {
    const { page, context, errors } = await openPage(h.browser, `${h.baseUrl}#guide`);
    try {
      await page.waitForFunction(() => window.touvigation?.live().prepared, null, { timeout: WAIT_MS });
      assert.equal(await page.isVisible('#recording'), false, 'nothing to offer before a session');
      await page.click('#guide-start');
      await page.waitForFunction(() => window.touvigation.live().running, null, { timeout: WAIT_MS });
      assert.equal(await page.textContent('#guide-start'), 'Stop');
      const source = (await page.evaluate(() => window.touvigation.live())).source;
      if (source === 'simulator') {
        // Walk and turn with the keys (focus off the text field, where arrows are the field's).
        await page.focus('#guide-start');
        await type(page, 'find the thermos cup');
        await page.focus('#guide-start');
        await page.keyboard.down('ArrowUp');
        await page.waitForTimeout(1500);
        await page.keyboard.up('ArrowUp');
        await page.keyboard.down('ArrowLeft');
        await page.waitForTimeout(800);
        await page.keyboard.up('ArrowLeft');
        await page.click('[data-sim="right"]'); // a tap turns one clock hour
        await page.waitForTimeout(1000);
        const live = await page.evaluate(() => window.touvigation.live());
        assert.ok(live.counts.frames > 10, `the simulator fed frames: ${JSON.stringify(live.counts)}`);
        assert.match(await page.textContent('#sim-truth'), /You are at x -?\d/);
      } else {
        t.diagnostic(`source: ${source} (${(await page.evaluate(() => window.touvigation.live())).sourceReason}); driven by typed commands only`);
        await type(page, 'what is around me');
        await page.waitForTimeout(600);
        await type(page, 'find the thermos cup');
        await page.waitForTimeout(600);
        await type(page, 'repeat');
      }
      await type(page, 'what is around me');
      await page.waitForTimeout(1200); // the engine's timers fire in between
      await page.click('#guide-start'); // Stop
      assert.equal(await page.textContent('#guide-start'), 'Start guidance');
      const r = await checkRecording(page);
      assert.match(await page.textContent('#guide-state'), /Stopped\. The recording \(\d+ s\) can be downloaded or opened in the player below\./);
      await page.screenshot({ path: path.join(OUT, 'recording.png'), fullPage: true });
      await checkPlayer(page, r);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('inside the iOS app: speech goes to the phone, and Stop offers Save on the phone', async () => {
    const { page, context, errors } = await openPage(h.browser, h.baseUrl, { init: installFakeIosHost, initArg: { mode: 'scripted' } });
    try {
      // The iOS host opens on the guide, not the player.
      await page.waitForFunction(() => window.touvigation?.screen() === 'guide', null, { timeout: WAIT_MS });
      await page.waitForFunction(() => window.touvigation.live().source === 'ios', null, { timeout: WAIT_MS });
      assert.equal(await page.evaluate(() => window.touvigation.state().loaded), false, 'the default session is not fetched on a phone');
      await page.click('#guide-start');
      await page.waitForFunction(() => window.touvigation.live().running, null, { timeout: WAIT_MS });
      // The host says "what is around me" (speech recognition, final result) and later a typed command arrives.
      await page.evaluate(() => window.__fakeIosHost.send({ type: 'speech_result', host_time_s: 0.5, text: 'what is around me', final: true, language: 'en' }));
      await page.waitForTimeout(300);
      await type(page, 'find the thermos cup');
      await page.waitForTimeout(800);
      const posted = await page.evaluate(() => window.__fakeIosHost.posted);
      const spoken = posted.filter((m) => m.type === 'speak');
      assert.ok(spoken.length >= 2, `speak messages: ${JSON.stringify(posted.map((m) => m.type))}`);
      assert.equal((await page.evaluate(() => window.touvigation.live())).speech.via, 'native');
      await page.click('#guide-start'); // Stop
      const r = await checkRecording(page, { phone: true });
      // The spoken command reached the engine once, through the bridge (the page only shows it).
      const heard = r.live.filter((e) => e.output.type === 'utterance' && /^I have not recognised anything yet/.test(e.output.text));
      assert.equal(heard.length, 1, JSON.stringify(r.live.map((e) => e.output.text ?? e.output.type)));
      await page.click('#recording-save-phone');
      await page.waitForFunction(() => window.__fakeIosHost.postedOf('save_recording').some((m) => m.last), null, { timeout: WAIT_MS });
      const chunks = await page.evaluate(() => window.__fakeIosHost.postedOf('save_recording'));
      assert.equal(chunks[0].name, r.name);
      assert.equal(chunks[0].total_bytes, r.bytes);
      assert.ok(posted.some((m) => m.type === 'hello'));
      await page.waitForFunction(() => /Sav/.test(document.querySelector('#recording [data-part="status"]').textContent), null, { timeout: WAIT_MS });
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('on an emulated ARCore phone (iwer): the guide uses WebXR, and the recording replays to what was said', async () => {
    // Land on another screen, install the emulated phone, then open the guide: it picks its source then.
    const { page, context, errors } = await openPage(h.browser, `${h.baseUrl}#settings`);
    try {
      await page.waitForFunction(() => window.touvigation?.screen() === 'settings', null, { timeout: WAIT_MS });
      await page.evaluate(async () => {
        const setup = await import('/tests/browser/iwer-setup.js');
        window.__emu = setup.installEmulatedPhone({ depth: true, hitTest: true });
        window.__emu.setPose([0, 1.4, 0], 0, -20);
      });
      await page.click('nav a[href="#guide"]');
      await page.waitForFunction(() => window.touvigation.live().prepared, null, { timeout: WAIT_MS });
      assert.equal((await page.evaluate(() => window.touvigation.live())).source, 'webxr');
      await page.click('#guide-start');
      await page.waitForFunction(() => window.touvigation.live().running && window.touvigation.live().counts.frames > 20, null, { timeout: WAIT_MS });
      await type(page, 'what is around me');
      for (let i = 1; i <= 20; i++) {
        await page.evaluate((f) => window.__emu.setPose([0, 1.4, -f], 45 * f, -20), i / 20);
        await page.waitForTimeout(50);
      }
      await type(page, 'find the thermos cup');
      await page.waitForTimeout(800);
      // iwer's emulated view covers the page (a real phone shows the overlay root on top), so Stop by keyboard.
      await page.focus('#guide-start');
      await page.keyboard.press('Enter');
      const r = await checkRecording(page);
      assert.match(r.name, /^touvigation-webxr-/);
      assert.equal(await page.evaluate(() => window.__emu.activeSession() ?? null), null, 'the AR session ended with Stop');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('a recorded session fed as live sensors records to the same transcript', async (t) => {
    if (!hasSessionInputs()) {
      t.skip('pkg/ has no sessionInputs yet (rebuild pkg/)');
      return;
    }
    const { page, context, errors } = await openPage(h.browser, `${h.baseUrl}?live=${SHORT_SESSION}&live_speed=8#guide`);
    try {
      await page.waitForFunction(() => window.touvigation?.live().prepared, null, { timeout: WAIT_MS });
      assert.equal((await page.evaluate(() => window.touvigation.live())).source, 'recording');
      await page.click('#guide-start');
      await page.waitForFunction(() => /The recording has ended/.test(document.getElementById('guide-state').textContent), null, { timeout: 120_000 });
      await page.click('#guide-start');
      const r = await checkRecording(page);
      assert.ok(r.live.length > 5, `outputs: ${r.live.length}`);
      await checkPlayer(page, r);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('the iOS host playing a recorded session: the page records what the engine said', async (t) => {
    if (!hasSessionInputs()) {
      t.skip('pkg/ has no sessionInputs yet (rebuild pkg/)');
      return;
    }
    const { inputs } = wasm.sessionInputs(fs.readFileSync(path.join(ROOT, SHORT_SESSION)));
    const context = await h.browser.newContext({ viewport: { width: 1280, height: 900 } });
    try {
      await context.addInitScript(installFakeIosHost, { mode: 'play', sessionUrl: `/${SHORT_SESSION}` });
      const page = await context.newPage();
      const errors = [];
      page.on('pageerror', (e) => errors.push(e.message));
      page.on('console', (m) => m.type() === 'error' && errors.push(m.text()));
      await routeFakeDepth(page, { inputs });
      await page.goto(h.baseUrl);
      await page.waitForFunction(() => window.touvigation?.live().source === 'ios', null, { timeout: WAIT_MS });
      await page.click('#guide-start');
      await page.evaluate(() => window.__fakeIosHost.done);
      await page.waitForTimeout(300);
      await page.click('#guide-start');
      const r = await checkRecording(page, { phone: true });
      assert.ok(r.live.length > 5, `outputs: ${r.live.length}`);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
