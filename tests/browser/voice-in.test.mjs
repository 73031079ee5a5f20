// web/voice-in.js in chromium: the probe (a fake SpeechRecognition that works, is refused, never
// starts, throws, or fails after starting; and the real headless one), final vs interim
// results, push-to-talk, the typed fallback and the native (WKWebView) path.

import assert from 'node:assert/strict';
import { after, before, describe, test } from 'node:test';
import { openHtmlPage, startHarness, stopHarness } from './harness.mjs';

const BLANK = '/__voice-test.html';
const BLANK_HTML = `<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'self'; script-src 'self'; style-src 'self'">
<title>voice test</title></head><body>
<button id="talk" type="button">Hold to talk</button>
<form id="typed"><label for="cmd">Command</label><input id="cmd"><button>Send</button></form>
</body></html>`;

let h;
before(async () => {
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

function openBlank({ init = null, initArg } = {}) {
  return openHtmlPage(h, BLANK, BLANK_HTML, { init, initArg });
}

/**
 * Runs before the page's scripts: a SpeechRecognition whose start() does what `behaviour` says
 * ('works', 'not-allowed', 'never-starts', 'throws', 'audio-capture-after-start'), and
 * optionally a WKWebView's `window.webkit.messageHandlers`.
 */
function installFakeRecognition({ behaviour, wkwebview = false }) {
  window.__recs = [];
  class FakeRecognition {
    constructor() {
      Object.assign(this, { lang: '', continuous: false, interimResults: false, maxAlternatives: 1, started: false, stopped: false, aborted: false });
      Object.assign(this, { onstart: null, onerror: null, onend: null, onresult: null });
      window.__recs.push(this);
    }
    fire(type, props = {}) {
      this[`on${type}`]?.(Object.assign(new Event(type), props));
    }
    start() {
      if (behaviour === 'throws') throw new DOMException('recognition has already started', 'InvalidStateError');
      this.started = true;
      if (behaviour === 'never-starts') return;
      setTimeout(() => {
        if (behaviour === 'not-allowed') {
          this.fire('error', { error: 'not-allowed' });
          this.fire('end');
          return;
        }
        this.fire('start');
        if (behaviour === 'audio-capture-after-start') {
          setTimeout(() => {
            this.fire('error', { error: 'audio-capture' });
            this.fire('end');
          }, 50);
        }
      }, 10);
    }
    stop() {
      this.stopped = true;
      setTimeout(() => this.fire('end'), 5);
    }
    abort() {
      this.aborted = true;
      setTimeout(() => {
        this.fire('error', { error: 'aborted' });
        this.fire('end');
      }, 5);
    }
    /** Test control: results as Chrome delivers them (a list of alternatives lists, resultIndex). */
    result(items, resultIndex = 0) {
      const results = items.map(({ transcript, isFinal }) => Object.assign([{ transcript, confidence: 0.9 }], { isFinal }));
      this.fire('result', { results, resultIndex });
    }
  }
  window.SpeechRecognition = FakeRecognition;
  window.webkitSpeechRecognition = FakeRecognition;
  if (wkwebview) window.webkit = { messageHandlers: {} };
}

/** In the page: a VoiceInput recording its callbacks in window.__log. */
async function makeInput(page, opts = {}) {
  await page.evaluate(async (o) => {
    const { VoiceInput } = await import('/web/voice-in.js');
    window.__log = { commands: [], states: [], interim: [], native: [] };
    const native = o.native
      ? {
          startRecognition: (lang) => {
            if (window.__bridgeDown) throw new Error('the iPhone app is not connected yet');
            window.__log.native.push(`start ${lang}`);
          },
          stopRecognition: () => window.__log.native.push('stop'),
        }
      : null;
    window.__v = new VoiceInput({
      language: o.language ?? 'en',
      onCommand: (text, source) => window.__log.commands.push([text, source]),
      onState: (state, message) => window.__log.states.push(message ? `${state}: ${message}` : state),
      onInterim: (text) => window.__log.interim.push(text),
      native,
      probeTimeoutMs: 300,
      settleMs: 150,
    });
  }, opts);
}

const log = (page) => page.evaluate(() => window.__log);

describe('voice input (web/voice-in.js)', () => {
  test('probe: a recogniser that starts and stays up is available, and is released', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeRecognition, initArg: { behaviour: 'works' } });
    try {
      await makeInput(page);
      const r = await page.evaluate(() => window.__v.probe());
      assert.deepEqual(r, { available: true, via: 'web', reason: null });
      const rec = await page.evaluate(() => ({ n: __recs.length, lang: __recs[0].lang, aborted: __recs[0].aborted }));
      assert.deepEqual(rec, { n: 1, lang: 'en-US', aborted: true }, 'the probe stops what it started');
      assert.deepEqual((await log(page)).states, ['probing', 'ready']);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  for (const [behaviour, what, reason] of [
    ['not-allowed', 'is refused', 'not-allowed'],
    ['never-starts', 'never reports start', 'start-timeout'],
    ['throws', 'throws on start()', 'start-threw: InvalidStateError recognition has already started'],
    ['audio-capture-after-start', 'starts, then has no microphone', 'audio-capture'],
  ]) {
    test(`probe: a recogniser that ${what} is unavailable (${reason})`, async () => {
      const { page, context, errors } = await openBlank({ init: installFakeRecognition, initArg: { behaviour } });
      try {
        await makeInput(page);
        const r = await page.evaluate(() => window.__v.probe());
        assert.deepEqual(r, { available: false, via: null, reason });
        assert.deepEqual((await log(page)).states, ['probing', `unavailable: ${reason}`]);
        assert.equal(await page.evaluate(() => window.__v.listen()), false, 'listen refuses once known unavailable');
        assert.deepEqual(errors, []);
      } finally {
        await context.close();
      }
    });
  }

  test('listening: only final results become commands; interim ones are shown; en-US / zh-CN', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeRecognition, initArg: { behaviour: 'works' } });
    try {
      await makeInput(page);
      await page.evaluate(() => {
        __v.listen({ continuous: true });
        const rec = __recs.at(-1);
        rec.result([{ transcript: 'find the', isFinal: false }]);
        rec.result([{ transcript: 'find the cup', isFinal: true }]);
        // Chrome's continuous list: earlier finals stay in `results`, resultIndex marks the new part.
        rec.result([{ transcript: 'find the cup', isFinal: true }, { transcript: ' sto', isFinal: false }], 1);
        rec.result([{ transcript: 'find the cup', isFinal: true }, { transcript: ' stop', isFinal: true }], 0);
      });
      let l = await log(page);
      assert.deepEqual(l.commands, [['find the cup', 'voice'], ['stop', 'voice']], 'each final result once, trimmed');
      assert.deepEqual(l.interim, ['find the', '', 'sto', '']);
      const rec0 = await page.evaluate(() => ({ lang: __recs[0].lang, continuous: __recs[0].continuous, interim: __recs[0].interimResults }));
      assert.deepEqual(rec0, { lang: 'en-US', continuous: true, interim: true });
      await page.evaluate(() => __v.stop());
      await page.waitForFunction(() => __v.state === 'ready');
      // A phrase with nothing heard: a message, and recognition still works.
      await page.evaluate(() => {
        __v.setLanguage('zh');
        __v.listen();
        __recs.at(-1).fire('error', { error: 'no-speech' });
        __recs.at(-1).fire('end');
      });
      l = await log(page);
      assert.deepEqual(l.states, ['listening', 'ready', 'listening', 'listening: nothing was heard', 'ready']);
      assert.equal(await page.evaluate(() => __recs.at(-1).lang), 'zh-CN');
      // abort drops what was heard; a network error mid-phrase makes it unavailable.
      await page.evaluate(() => {
        __v.listen();
        const rec = __recs.at(-1);
        __v.abort();
        rec.result([{ transcript: '停', isFinal: true }]);
        __v.listen();
        __recs.at(-1).fire('error', { error: 'network' });
      });
      l = await log(page);
      assert.deepEqual(l.commands.length, 2, 'nothing from the aborted attempt');
      // A network error while listening ends that attempt only: the next press tries again.
      assert.equal(l.states.at(-1), 'ready: network');
      assert.equal(await page.evaluate(() => { __v.listen(); return __v.state; }), 'listening');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('push-to-talk: hold with the pointer, a tap listens for one phrase, the keyboard toggles; aria-pressed follows', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeRecognition, initArg: { behaviour: 'works' } });
    try {
      await makeInput(page);
      await page.evaluate(() => __v.bindPushToTalk(document.getElementById('talk')));
      assert.equal(await page.getAttribute('#talk', 'aria-pressed'), 'false');
      const box = await page.locator('#talk').boundingBox();
      await page.mouse.move(box.x + 5, box.y + 5);
      await page.mouse.down();
      assert.equal(await page.evaluate(() => __v.state), 'listening');
      assert.equal(await page.getAttribute('#talk', 'aria-pressed'), 'true');
      assert.equal(await page.evaluate(() => __recs.at(-1).continuous), true, 'held: listen until released');
      await page.waitForTimeout(450);
      await page.mouse.up();
      await page.waitForFunction(() => __v.state === 'ready');
      assert.equal(await page.getAttribute('#talk', 'aria-pressed'), 'false');
      // A tap (VoiceOver's double-tap looks like this): listening goes on until a phrase is heard.
      await page.mouse.down();
      await page.mouse.up();
      await page.waitForTimeout(50);
      assert.equal(await page.evaluate(() => __v.state), 'listening', 'a tap keeps listening');
      await page.evaluate(() => __recs.at(-1).result([{ transcript: 'repeat', isFinal: true }]));
      await page.waitForFunction(() => __v.state === 'ready');
      assert.deepEqual((await log(page)).commands, [['repeat', 'voice']]);
      // A tap, then a press while listening stops it.
      await page.mouse.click(box.x + 5, box.y + 5);
      assert.equal(await page.evaluate(() => __v.state), 'listening');
      await page.mouse.click(box.x + 5, box.y + 5);
      await page.waitForFunction(() => __v.state === 'ready');
      await page.focus('#talk');
      await page.keyboard.press('Enter');
      assert.equal(await page.evaluate(() => __v.state), 'listening', 'Enter starts');
      await page.keyboard.press('Enter');
      await page.waitForFunction(() => __v.state === 'ready');
      assert.equal(await page.evaluate(() => __recs.length), 4);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('typed fallback: submitting the field sends a typed command', async () => {
    const { page, context, errors } = await openBlank();
    try {
      await page.evaluate(async () => {
        const { bindTypedCommand } = await import('/web/voice-in.js');
        window.__typed = [];
        bindTypedCommand(document.getElementById('typed'), document.getElementById('cmd'), (text, source) => window.__typed.push([text, source]));
      });
      await page.fill('#cmd', '  where is my cup  ');
      await page.press('#cmd', 'Enter');
      await page.press('#cmd', 'Enter'); // empty: nothing
      await page.fill('#cmd', '帮我找杯子');
      await page.click('#typed button');
      assert.deepEqual(await page.evaluate(() => window.__typed), [['where is my cup', 'typed'], ['帮我找杯子', 'typed']]);
      assert.equal(await page.inputValue('#cmd'), '');
      assert.equal(page.url(), `${h.baseUrl}${BLANK}`, 'the form did not navigate');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('WKWebView: the native recogniser is used instead of SpeechRecognition; native results', async () => {
    const { page, context, errors } = await openBlank({ init: installFakeRecognition, initArg: { behaviour: 'works', wkwebview: true } });
    try {
      await makeInput(page, { native: true, language: 'zh' });
      const r = await page.evaluate(() => __v.probe());
      assert.deepEqual(r, { available: true, via: 'native', reason: null });
      await page.evaluate(() => {
        __v.listen();
        __v.handleNativeResult({ text: '帮我找', final: false, language: 'zh' });
        __v.handleNativeResult({ text: '帮我找杯子', final: true, language: 'zh' });
        __v.stop();
        __v.handleNativeResult({ text: '停', final: true, language: 'zh' }); // a final after release still counts
      });
      let l = await log(page);
      assert.deepEqual(l.native, ['start zh-CN', 'stop']);
      assert.deepEqual(l.commands, [['帮我找杯子', 'voice'], ['停', 'voice']]);
      assert.deepEqual(l.interim, ['帮我找', '']);
      assert.equal(await page.evaluate(() => __recs.length), 0, 'SpeechRecognition was never started');
      // A bridge that is not connected yet fails this press only.
      const down = await page.evaluate(() => {
        window.__bridgeDown = true;
        const started = __v.listen();
        window.__bridgeDown = false;
        return { started, state: __v.state, last: __log.states.at(-1) };
      });
      assert.deepEqual(down, { started: false, state: 'ready', last: 'ready: native-start-failed: the iPhone app is not connected yet' });
      await page.evaluate(() => {
        __v.listen();
        __v.handleNativeError({ error: 'not-allowed', message: 'Speech recognition permission denied' });
      });
      l = await log(page);
      assert.equal(l.native.at(-1), 'start zh-CN', 'the next press starts it');
      assert.equal(l.states.at(-1), 'unavailable: not-allowed');
      // Without a native recogniser a WKWebView has no voice input.
      await makeInput(page);
      assert.deepEqual(await page.evaluate(() => __v.probe()), { available: false, via: null, reason: 'wkwebview-without-native-recogniser' });
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('real headless chromium: what webkitSpeechRecognition does (reported)', async (t) => {
    const { page, context, errors } = await openBlank();
    try {
      const r = await page.evaluate(async () => {
        const { VoiceInput } = await import('/web/voice-in.js');
        const v = new VoiceInput({});
        const t0 = performance.now();
        const result = await v.probe();
        return { exists: { SpeechRecognition: 'SpeechRecognition' in window, webkitSpeechRecognition: 'webkitSpeechRecognition' in window }, result, ms: Math.round(performance.now() - t0) };
      });
      t.diagnostic(`headless chromium SpeechRecognition: ${JSON.stringify(r)}`);
      if (!r.result.available) assert.ok(r.result.reason, 'an unavailable recogniser says why');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
