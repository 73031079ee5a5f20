// web/speech.js in chromium: the no-backlog queue, the gesture gate, voice choice by language,
// the screen-reader mode (live regions), the native backend. A fake speechSynthesis (installed
// before the page's scripts) records what would be spoken; the real one is only reported on.

import assert from 'node:assert/strict';
import { after, before, describe, test } from 'node:test';
import { openHtmlPage, startHarness, stopHarness } from './harness.mjs';

const BLANK = '/__voice-test.html';
const BLANK_HTML = `<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'self'; script-src 'self'; style-src 'self'">
<title>voice test</title></head><body></body></html>`;

let h;
before(async () => {
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

/** A blank same-origin page (under the app's CSP) where the modules are imported. */
function openBlank({ init = null, initArg } = {}) {
  return openHtmlPage(h, BLANK, BLANK_HTML, { init, initArg });
}

/** Runs in the page before its scripts: a speechSynthesis that records instead of speaking. */
function installFakeSynth(voices) {
  class FakeUtterance extends EventTarget {
    constructor(text = '') {
      super();
      Object.assign(this, { text, lang: '', voice: null, rate: 1, volume: 1 });
    }
  }
  class FakeSynth extends EventTarget {
    constructor() {
      super();
      Object.assign(this, { voiceList: voices.slice(), said: [], current: null, queue: [], paused: false, cancels: 0 });
    }
    get speaking() {
      return this.current !== null;
    }
    get pending() {
      return this.queue.length > 0;
    }
    getVoices() {
      return this.voiceList.slice();
    }
    speak(u) {
      this.said.push({ text: u.text, lang: u.lang, voice: u.voice?.name ?? null, rate: u.rate, inGesture: navigator.userActivation.isActive });
      // The silent primer ends at once, like an empty utterance does in a browser.
      if (u.text === '') setTimeout(() => u.dispatchEvent(new Event('end')), 0);
      else if (this.current) this.queue.push(u);
      else this.current = u;
    }
    /** Test control: the current utterance ends. */
    finish() {
      const u = this.current;
      this.current = this.queue.shift() ?? null;
      u?.dispatchEvent(new Event('end'));
    }
    fail(error) {
      const u = this.current;
      this.current = this.queue.shift() ?? null;
      const e = new Event('error');
      e.error = error;
      u?.dispatchEvent(e);
    }
    cancel() {
      const all = [this.current, ...this.queue].filter(Boolean);
      this.current = null;
      this.queue = [];
      this.cancels += 1;
      for (const u of all) {
        const e = new Event('error');
        e.error = 'interrupted';
        u.dispatchEvent(e);
      }
    }
    pause() {
      this.paused = true;
    }
    resume() {
      this.paused = false;
    }
    addVoices(more) {
      this.voiceList.push(...more);
      this.dispatchEvent(new Event('voiceschanged'));
    }
  }
  Object.defineProperty(window, 'speechSynthesis', { value: new FakeSynth(), configurable: true });
  window.SpeechSynthesisUtterance = FakeUtterance;
  window.__now = 0;
}

const EN_VOICES = [
  { name: 'Daniel', lang: 'en-GB', localService: true, default: false },
  { name: 'Samantha', lang: 'en-US', localService: true, default: true },
  { name: 'Google US English', lang: 'en-US', localService: false, default: false },
];

/** Spoken texts (the fake's record), without the silent primer. */
const said = (page) => page.evaluate(() => window.speechSynthesis.said.filter((s) => s.text !== '').map((s) => s.text));

describe('speech (web/speech.js)', () => {
  test('queue: one speaking, one waiting; replacement, priority, interrupt, stale drop', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeSynth, initArg: EN_VOICES });
    try {
      await page.evaluate(async () => {
        const { Speaker } = await import('/web/speech.js');
        const s = new Speaker({ now_s: () => window.__now });
        s.unlock();
        window.__s = s;
        window.__say = (text, priority = 'guidance', interrupt = false, t_s = window.__now) =>
          s.speak({ t_s, output: { type: 'utterance', text, language: 'en', priority, interrupt } });
      });
      await page.evaluate(() => {
        __say('A');
        __say('B'); // waits
        __say('C'); // replaces B
        __say('W', 'warning'); // replaces C
        __say('D'); // a waiting warning is not replaced by guidance
      });
      assert.deepEqual(await said(page), ['A']);
      assert.equal(await page.evaluate(() => __s.pending.output.text), 'W');
      await page.evaluate(() => speechSynthesis.finish());
      assert.deepEqual(await said(page), ['A', 'W'], 'the waiting one starts when the current ends');
      await page.evaluate(() => __say('U', 'urgent', true));
      assert.deepEqual(await said(page), ['A', 'W', 'U'], 'interrupt cuts off at once');
      await page.evaluate(() => {
        __say('E', 'guidance', false, 1);
        window.__now = 10; // E is now 9 s old
        speechSynthesis.finish();
      });
      assert.deepEqual(await said(page), ['A', 'W', 'U'], 'a stale waiting utterance is dropped');
      const r = await page.evaluate(() => ({ stats: __s.stats, history: __s.history, speaking: __s.speaking }));
      assert.equal(r.speaking, false);
      assert.equal(r.stats.spoken, 3);
      assert.equal(r.stats.replaced, 2);
      assert.equal(r.stats.interrupted, 1);
      assert.equal(r.stats.droppedStale, 1);
      assert.deepEqual(r.history.map((x) => `${x.via}:${x.text}:${x.priority}`), ['speech:A:guidance', 'speech:W:warning', 'speech:U:urgent']);
      // Repeat (force) speaks now even while paused; Stop forgets what waits.
      await page.evaluate(() => {
        __s.pause();
        __say('P');
      });
      assert.deepEqual(await said(page), ['A', 'W', 'U']);
      await page.evaluate(() => __s.speak({ t_s: 10, output: { text: 'R', language: 'en', priority: 'guidance' } }, { force: true }));
      assert.deepEqual(await said(page), ['A', 'W', 'U', 'R']);
      assert.equal(await page.evaluate(() => __s.paused), false);
      await page.evaluate(() => {
        __say('X');
        __s.stop();
        speechSynthesis.finish();
      });
      assert.deepEqual(await said(page), ['A', 'W', 'U', 'R']);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('gesture gate: the newest important utterance is held and spoken inside the first tap', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeSynth, initArg: EN_VOICES });
    try {
      await page.evaluate(async () => {
        const { Speaker } = await import('/web/speech.js');
        window.__changes = 0;
        const s = new Speaker({ now_s: () => window.__now, onChange: () => (window.__changes += 1) });
        window.__s = s;
        const say = (text, priority) => s.speak({ t_s: window.__now, output: { text, language: 'en', priority, interrupt: false } });
        say('Looking for the cup.', 'guidance');
        say('Careful, step down ahead.', 'warning');
        say('Keep going.', 'guidance'); // less important than the held warning
      });
      let r = await page.evaluate(() => ({ needsGesture: __s.needsGesture, unlocked: __s.unlocked, held: __s.held?.output.text }));
      assert.deepEqual(r, { needsGesture: true, unlocked: false, held: 'Careful, step down ahead.' });
      assert.deepEqual(await said(page), [], 'nothing is spoken before a gesture');
      await page.mouse.click(20, 20);
      r = await page.evaluate(() => ({ needsGesture: __s.needsGesture, said: speechSynthesis.said, stats: __s.stats, changes: __changes }));
      assert.equal(r.needsGesture, false);
      assert.deepEqual(r.said.map((x) => x.text), ['Careful, step down ahead.']);
      assert.equal(r.said[0].inGesture, true, 'spoken from inside the gesture (what iOS requires)');
      assert.equal(r.stats.heldForGesture, 3);
      assert.equal(r.stats.droppedLocked, 2, 'the first guidance (replaced) and the last (less important)');
      assert.ok(r.changes >= 2, 'onChange fires when held and when unlocked (to show / hide the hint)');

      // A browser that did not count the gesture answers not-allowed: locked again, held again.
      await page.evaluate(() => speechSynthesis.fail('not-allowed'));
      r = await page.evaluate(() => ({ needsGesture: __s.needsGesture, held: __s.held?.output.text }));
      assert.deepEqual(r, { needsGesture: true, held: 'Careful, step down ahead.' });
      await page.keyboard.press('Shift');
      assert.deepEqual(await said(page), ['Careful, step down ahead.', 'Careful, step down ahead.']);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('gesture gate: a held utterance that has grown old is dropped; the tap primes speech', async () => {
    const { page, context } = await openBlank({ init: installFakeSynth, initArg: EN_VOICES });
    try {
      await page.evaluate(async () => {
        const { Speaker, HELD_STALE_S } = await import('/web/speech.js');
        const s = new Speaker({ now_s: () => window.__now });
        window.__s = s;
        s.speak({ t_s: 0, output: { text: 'Old news.', language: 'en', priority: 'guidance' } });
        window.__now = HELD_STALE_S + 1;
      });
      await page.mouse.click(20, 20);
      const r = await page.evaluate(() => ({ said: speechSynthesis.said.map((x) => x.text), stale: __s.stats.droppedStale }));
      assert.deepEqual(r.said, [''], 'only the silent primer');
      assert.equal(r.stale, 1);
    } finally {
      await context.close();
    }
  });

  test('voice by language, a zh voice that loads late, and the rate', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeSynth, initArg: EN_VOICES });
    try {
      const r = await page.evaluate(async () => {
        const { Speaker, pickVoice } = await import('/web/speech.js');
        let changes = 0;
        const s = new Speaker({ onChange: () => (changes += 1) });
        s.unlock();
        const say = (text, language) => {
          s.speak({ t_s: 0, output: { text, language, priority: 'guidance' } });
          speechSynthesis.finish();
        };
        s.setRate(1.5);
        say('Hello.', 'en');
        say('你好。', 'zh'); // no Chinese voice yet
        const before = changes;
        speechSynthesis.addVoices([
          { name: 'Sinji', lang: 'zh-HK', localService: true, default: false },
          { name: 'Tingting', lang: 'zh-CN', localService: true, default: false },
        ]);
        const notified = changes > before;
        say('在你的两点钟方向。', 'zh');
        s.setRate(9);
        const high = s.rate;
        s.setRate('fast');
        const bad = s.rate;
        return {
          said: speechSynthesis.said.filter((x) => x.text),
          notified,
          noVoice: s.stats.noVoice,
          high,
          bad,
          cmn: pickVoice([{ name: 'x', lang: 'cmn-Hans-CN' }], 'zh')?.name,
          none: pickVoice([{ name: 'y', lang: 'fr-FR' }], 'en'),
          voiceFor: s.voiceFor('zh')?.name,
        };
      });
      assert.deepEqual(
        r.said.map((x) => [x.text, x.lang, x.voice, x.rate]),
        [
          ['Hello.', 'en-US', 'Samantha', 1.5],
          ['你好。', 'zh-CN', null, 1.5],
          ['在你的两点钟方向。', 'zh-CN', 'Tingting', 1.5],
        ],
      );
      assert.equal(r.notified, true, 'voiceschanged reaches onChange');
      assert.equal(r.noVoice, 1);
      assert.equal(r.high, 4);
      assert.equal(r.bad, 1);
      assert.equal(r.cmn, 'x');
      assert.equal(r.none, null);
      assert.equal(r.voiceFor, 'Tingting');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('screen-reader mode: live regions instead of speech, polite vs assertive, no flood', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeSynth, initArg: EN_VOICES });
    try {
      await page.evaluate(async () => {
        const { Speaker, LiveRegionAnnouncer } = await import('/web/speech.js');
        const polite = document.body.appendChild(document.createElement('p'));
        const assertive = document.body.appendChild(document.createElement('p'));
        polite.id = 'polite';
        assertive.id = 'assertive';
        const announcer = new LiveRegionAnnouncer({ polite, assertive, minGapMs: 400, now_s: () => window.__now });
        const s = new Speaker({ now_s: () => window.__now, mode: 'screen-reader', announcer });
        s.unlock();
        window.__s = s;
        window.__a = announcer;
        window.__say = (text, priority = 'guidance', language = 'en') => s.speak({ t_s: window.__now, output: { text, language, priority, interrupt: priority === 'urgent' } });
      });
      const regions = () =>
        page.evaluate(() => ({
          polite: document.getElementById('polite').textContent,
          assertive: document.getElementById('assertive').textContent,
          politeLive: document.getElementById('polite').getAttribute('aria-live'),
          assertiveLive: document.getElementById('assertive').getAttribute('aria-live'),
        }));
      await page.evaluate(() => {
        __say('Turn to 2 o’clock.');
        __say('Walk 3 steps.'); // inside the gap: waits
        __say('Walk 2 steps.'); // replaces it
      });
      assert.deepEqual(await regions(), { polite: 'Turn to 2 o’clock.', assertive: '', politeLive: 'polite', assertiveLive: 'assertive' });
      await page.waitForFunction(() => document.getElementById('polite').textContent === 'Walk 2 steps.', null, { timeout: 3000 });
      await page.evaluate(() => __say('Stop.', 'urgent'));
      assert.deepEqual(await regions(), { polite: '', assertive: 'Stop.', politeLive: 'polite', assertiveLive: 'assertive' }, 'urgent goes out at once, assertively');
      // Chinese text carries its language so the screen reader switches voice.
      await page.waitForTimeout(450);
      await page.evaluate(() => __say('向前走两步。', 'guidance', 'zh'));
      assert.equal(await page.evaluate(() => document.querySelector('#polite span').lang), 'zh');
      // Pause holds announcements (newest only); resume releases the newest.
      await page.evaluate(() => {
        __s.pause();
        __say('Held one.');
        __say('Held two.');
      });
      await page.waitForTimeout(500);
      assert.equal((await regions()).polite, '向前走两步。');
      await page.evaluate(() => __s.resume());
      await page.waitForFunction(() => document.getElementById('polite').textContent === 'Held two.', null, { timeout: 3000 });
      const r = await page.evaluate(() => ({ spoken: speechSynthesis.said.filter((x) => x.text), stats: __s.stats, a: __a.stats, history: __s.history.map((x) => `${x.via}:${x.text}`) }));
      assert.deepEqual(r.spoken, [], 'nothing is spoken aloud over the screen reader');
      assert.equal(r.stats.announced, 5);
      assert.equal(r.a.replaced, 2);
      assert.deepEqual(r.history, ['live-region:Turn to 2 o’clock.', 'live-region:Walk 2 steps.', 'live-region:Stop.', 'live-region:向前走两步。', 'live-region:Held two.']);

      // Both: spoken and announced. Switching back to screen-reader cuts our voice off.
      await page.evaluate(() => {
        __s.setMode('both');
        __say('Both ways.', 'warning');
      });
      assert.deepEqual(
        (await page.evaluate(() => speechSynthesis.said.filter((x) => x.text))).map((x) => x.text),
        ['Both ways.'],
      );
      assert.equal((await regions()).assertive, 'Both ways.');
      const cut = await page.evaluate(() => {
        const before = speechSynthesis.cancels;
        __s.setMode('screen-reader');
        return { cancelled: speechSynthesis.cancels > before, speaking: __s.speaking };
      });
      assert.deepEqual(cut, { cancelled: true, speaking: false });
      const bad = await page.evaluate(() => {
        try {
          __s.setMode('loud');
          return null;
        } catch (e) {
          return e.name;
        }
      });
      assert.equal(bad, 'RangeError');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test("backend 'live-region': nothing speaks, everything is announced, no gesture needed", async () => {
    const { page, context, errors } = await openBlank({ init: installFakeSynth, initArg: EN_VOICES });
    try {
      const r = await page.evaluate(async () => {
        const { Speaker } = await import('/web/speech.js');
        const polite = document.body.appendChild(document.createElement('p'));
        const assertive = document.body.appendChild(document.createElement('p'));
        const s = new Speaker({ backend: 'live-region', announcer: { polite, assertive } });
        s.speak({ t_s: 0, output: { text: 'Hello.', language: 'en', priority: 'info' } });
        return { available: s.available, needsGesture: s.needsGesture, polite: polite.textContent, spoken: speechSynthesis.said.length, via: s.history[0]?.via };
      });
      assert.deepEqual(r, { available: false, needsGesture: false, polite: 'Hello.', spoken: 0, via: 'live-region' });
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('native backend: speak/stop/onEnd by id, interrupt, pause without native pause, a failing bridge', async () => {
    const { page, context, errors } = await openBlank();
    try {
      const r = await page.evaluate(async () => {
        const { Speaker } = await import('/web/speech.js');
        const calls = [];
        let ended = null;
        let broken = false;
        const native = {
          speak(req) {
            if (broken) throw new Error('bridge gone');
            calls.push({ op: 'speak', ...req });
          },
          stop() {
            calls.push({ op: 'stop' });
          },
          onEnd(cb) {
            ended = cb;
          },
        };
        const s = new Speaker({ backend: native });
        s.setRate(1.25);
        const say = (text, priority = 'guidance', interrupt = false, language = 'en') => s.speak({ t_s: 0, output: { text, language, priority, interrupt } });
        const needsGesture = s.needsGesture;
        say('One.');
        say('Two.');
        const afterTwo = calls.length;
        ended(1); // the shell finished utterance 1
        ended(1); // a duplicate end means nothing
        say('停！', 'urgent', true, 'zh');
        s.pause(); // no native pause: stop it, say it again on resume
        const pausedStops = calls.filter((c) => c.op === 'stop').length;
        s.resume();
        broken = true;
        ended(4);
        say('Lost.');
        await new Promise((r) => setTimeout(r, 0));
        broken = false;
        say('After.');
        return { needsGesture, afterTwo, calls, pausedStops, stats: s.stats, history: s.history.map((x) => `${x.via}:${x.text}`), speaking: s.speaking };
      });
      assert.equal(r.needsGesture, false, 'the native synthesiser needs no tap');
      assert.equal(r.afterTwo, 1, 'one at a time');
      assert.deepEqual(
        r.calls.map((c) => (c.op === 'speak' ? `${c.id}:${c.text}:${c.lang}:${c.priority}:${c.interrupt}:${c.rate}` : 'stop')),
        ['1:One.:en-US:guidance:false:1.25', '2:Two.:en-US:guidance:false:1.25', 'stop', '3:停！:zh-CN:urgent:true:1.25', 'stop', '4:停！:zh-CN:urgent:true:1.25', '6:After.:en-US:guidance:false:1.25'],
      );
      assert.equal(r.pausedStops, 2);
      assert.equal(r.stats.failed, 1, 'the throwing bridge counts once and the queue moves on');
      assert.equal(r.history[0], 'native:One.');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('real chromium speechSynthesis: reported, and the default Speaker copes', async (t) => {
    const { page, context, errors } = await openBlank();
    try {
      await page.evaluate(async () => {
        const { Speaker } = await import('/web/speech.js');
        window.__s = new Speaker();
        window.__events = [];
      });
      await page.mouse.click(20, 20);
      const r = await page.evaluate(async () => {
        const s = window.__s;
        s.speak({ t_s: 0, output: { text: 'Hello.', language: 'en', priority: 'guidance' } });
        await new Promise((res) => setTimeout(res, 1500));
        s.tick(performance.now() + 60_000); // the watchdog releases an utterance that never ends
        // The calls web/main.js and web/outputs.js make, as before.
        s.setRate(1.5);
        s.setEnabled(false);
        s.setEnabled(true);
        s.togglePause();
        s.togglePause();
        s.speak({ t_s: 0, output: { text: 'Again.', language: 'en', priority: 'guidance' } }, { force: true });
        s.stop();
        const keys = ['spoken', 'droppedStale', 'replaced', 'interrupted'].every((k) => Number.isInteger(s.stats[k]));
        if (!keys || s.paused || s.rate !== 1.5 || !s.enabled || s.speaking) throw new Error('Speaker API changed');
        return { available: s.available, unlocked: s.unlocked, lastError: s.lastError, voices: speechSynthesis.getVoices().length, stats: s.stats, speaking: s.speaking };
      });
      t.diagnostic(`headless chromium speechSynthesis: ${JSON.stringify(r)}`);
      assert.equal(r.available, true);
      assert.equal(r.unlocked, true);
      assert.equal(r.speaking, false);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
