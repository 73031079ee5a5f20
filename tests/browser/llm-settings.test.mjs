// Browser test of the vision-LLM settings form (web/llm-settings.js, mounted by web/main.js on
// the Settings screen) and of the camera crop encoder (web/llm.js cropToJpegDataUrl), run by `node --test tests/browser/`.
//
// Opens the player page (scripts/serve.mjs on a free port, Debian chromium via playwright-core),
// fills the form, reloads, and checks that the settings persist in localStorage under
// `touvigation.llm.*`, that the API key appears nowhere in the page except as the password
// field's value, that the form is labelled, and that typing in it neither plays nor reloads.
// Needs pkg/ (bash scripts/build.sh) and the default session, like app.test.mjs.

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import path from 'node:path';
import { ROOT, startHarness, stopHarness } from './harness.mjs';

const WAIT_MS = 30_000;
const KEY = 'sk-browser-SECRET-5d41402abc4b2a76';

let harness;
let baseUrl;
let browser;

before(async () => {
  harness = await startHarness();
  ({ baseUrl, browser } = harness);
});

after(async () => {
  await stopHarness(harness);
});

async function openPage(context) {
  const page = await context.newPage();
  const errors = [];
  page.on('console', (msg) => {
    if (msg.type() === 'error') errors.push(`console: ${msg.text()}`);
  });
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  await page.goto(`${baseUrl}#settings`); // the form is on the Settings screen
  await page.waitForSelector('#llm-enabled', { state: 'attached', timeout: WAIT_MS });
  return { page, errors };
}

describe('vision LLM settings', () => {
  test('the form is labelled, persists across a reload and never renders the key', async () => {
    const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
    try {
      const { page, errors } = await openPage(context);
      // Collapsed by default, opened from its summary.
      assert.equal(await page.textContent('#llm-settings summary'), 'Vision LLM settings');
      assert.equal(await page.isVisible('#llm-endpoint'), false);
      await page.click('#llm-settings summary');
      assert.equal(await page.isVisible('#llm-endpoint'), true);

      // Every control has a label; the key field is a password field without autocomplete.
      const controls = await page.$$eval('#llm-settings input, #llm-settings button', (els) =>
        els.map((el) => ({ id: el.id, name: el.labels?.[0]?.textContent.trim() || el.textContent.trim() })),
      );
      assert.deepEqual(controls.map((c) => c.id), ['llm-enabled', 'llm-endpoint', 'llm-model', 'llm-key', 'llm-forget-key', 'llm-images']);
      for (const c of controls) assert.ok(c.name, `${c.id} has a name`);
      assert.equal(controls.find((c) => c.id === 'llm-images').name, 'Send camera images to the LLM');
      assert.equal(await page.getAttribute('#llm-key', 'type'), 'password');
      assert.equal(await page.getAttribute('#llm-key', 'autocomplete'), 'off');
      assert.match(await page.textContent('#llm-images-help'), /images leave this device only when this is checked/);
      assert.equal(await page.getAttribute('#llm-images', 'aria-describedby'), 'llm-images-help');

      // Defaults: off, no image consent.
      assert.equal(await page.isChecked('#llm-enabled'), false);
      assert.equal(await page.isChecked('#llm-images'), false);
      assert.equal(await page.textContent('#llm-status'), 'The vision LLM is off.');
      assert.deepEqual(await page.evaluate(() => window.touvigation.llmSettings()), {
        enabled: false, endpoint: '', model: '', sendImages: false, hasKey: false, ready: false,
      });

      // Fill it in. Typing in the fields does not trigger page shortcuts (k plays, m mutes).
      await page.waitForFunction(() => window.touvigation?.screen() === 'settings', null, { timeout: WAIT_MS });
      await page.waitForFunction(() => !window.touvigation.state().playing);
      const speak0 = await page.isChecked('#speak');
      await page.check('#llm-enabled');
      assert.equal(await page.textContent('#llm-status'), 'On, but it needs an endpoint and a model.');
      await page.fill('#llm-endpoint', 'http://localhost:11434/v1');
      await page.fill('#llm-model', 'llava:13b-mk');
      await page.fill('#llm-key', KEY);
      await page.check('#llm-images');
      assert.equal(await page.evaluate(() => window.touvigation.state().playing), false, 'typing k did not start playback');
      assert.equal(await page.isChecked('#speak'), speak0, 'typing m did not toggle speech');
      await page.evaluate(() => {
        window.notReloaded = true;
      });
      await page.press('#llm-model', 'Enter'); // must not submit the form and reload the page
      await page.waitForTimeout(200);
      assert.equal(await page.textContent('#llm-status'), 'On: llava:13b-mk at localhost:11434, with an API key; camera images are sent.');
      const stored = await page.evaluate(() =>
        Object.fromEntries(Object.keys(localStorage).filter((k) => k.startsWith('touvigation.llm.')).map((k) => [k, localStorage.getItem(k)])),
      );
      assert.deepEqual(stored, {
        'touvigation.llm.enabled': 'true',
        'touvigation.llm.endpoint': 'http://localhost:11434/v1',
        'touvigation.llm.model': 'llava:13b-mk',
        'touvigation.llm.apiKey': KEY,
        'touvigation.llm.sendImages': 'true',
      });
      assert.equal(await page.evaluate(() => window.notReloaded), true);

      await page.screenshot({ path: path.join(ROOT, 'tests/out/llm-settings.png'), fullPage: false });

      // Reload: everything comes back.
      await page.reload();
      await page.waitForSelector('#llm-enabled', { state: 'attached', timeout: WAIT_MS });
      assert.equal(await page.isChecked('#llm-enabled'), true);
      assert.equal(await page.inputValue('#llm-endpoint'), 'http://localhost:11434/v1');
      assert.equal(await page.inputValue('#llm-model'), 'llava:13b-mk');
      assert.equal(await page.inputValue('#llm-key'), KEY);
      assert.equal(await page.isChecked('#llm-images'), true);
      const summary = await page.evaluate(() => window.touvigation.llmSettings());
      assert.deepEqual(summary, { enabled: true, endpoint: 'http://localhost:11434/v1', model: 'llava:13b-mk', sendImages: true, hasKey: true, ready: true });

      // The key is nowhere in the page but the password field's value: not in the markup
      // (attributes included), not in the text, not in any other control's value.
      await page.click('#llm-settings summary');
      const where = await page.evaluate((key) => {
        const found = [];
        if (document.documentElement.outerHTML.includes(key)) found.push('outerHTML');
        if (document.body.innerText.includes(key)) found.push('innerText');
        if (document.documentElement.textContent.includes(key)) found.push('textContent');
        for (const el of document.querySelectorAll('input, textarea, select, output')) if (String(el.value).includes(key)) found.push(`value of #${el.id}`);
        for (const el of document.querySelectorAll('*')) {
          for (const a of el.attributes) if (a.value.includes(key)) found.push(`attribute ${a.name} of ${el.tagName}`);
        }
        return found;
      }, KEY);
      assert.deepEqual(where, ['value of #llm-key']);

      // Forget the key: gone from the field and from storage; the rest stays.
      await page.click('#llm-forget-key');
      assert.equal(await page.inputValue('#llm-key'), '');
      assert.equal(await page.evaluate(() => localStorage.getItem('touvigation.llm.apiKey')), null);
      assert.equal(await page.evaluate(() => localStorage.getItem('touvigation.llm.model')), 'llava:13b-mk');
      assert.equal(await page.isDisabled('#llm-forget-key'), true);
      assert.match(await page.textContent('#llm-status'), /no API key/);

      // A bad endpoint is marked invalid and said so.
      await page.fill('#llm-endpoint', 'localhost:11434');
      assert.equal(await page.getAttribute('#llm-endpoint', 'aria-invalid'), 'true');
      assert.equal(await page.textContent('#llm-status'), 'On, but the endpoint is not an http or https URL.');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('cropToJpegDataUrl crops, grows and scales camera images to JPEG data URLs', async () => {
    const context = await browser.newContext();
    try {
      const { page, errors } = await openPage(context);
      const r = await page.evaluate(async () => {
        const { cropToJpegDataUrl } = await import('/web/llm.js');
        const c = document.createElement('canvas');
        c.width = 1600;
        c.height = 1200;
        const g = c.getContext('2d');
        g.fillStyle = '#000';
        g.fillRect(0, 0, 1600, 1200);
        g.fillStyle = '#f00';
        g.fillRect(400, 300, 800, 300); // the "object": exactly the box below
        const size = async (url) => {
          const img = new Image();
          img.src = url;
          await img.decode();
          const k = document.createElement('canvas');
          k.width = img.naturalWidth;
          k.height = img.naturalHeight;
          const kg = k.getContext('2d');
          kg.drawImage(img, 0, 0);
          const centre = kg.getImageData(k.width >> 1, k.height >> 1, 1, 1).data;
          const corner = kg.getImageData(1, 1, 1, 1).data;
          return { w: img.naturalWidth, h: img.naturalHeight, centreRed: centre[0] > 200 && centre[1] < 60, cornerDark: corner[0] < 60 };
        };
        const crop = await cropToJpegDataUrl(c, [0.25, 0.25, 0.75, 0.5]);
        const whole = await cropToJpegDataUrl(c, null);
        const fromImageData = await cropToJpegDataUrl(g.getImageData(0, 0, 320, 240), [0, 0, 0.5, 0.5]);
        const empty = await cropToJpegDataUrl(Object.assign(document.createElement('canvas'), { width: 0, height: 0 }), null);
        return {
          prefix: crop.slice(0, 23),
          crop: await size(crop),
          whole: await size(whole),
          imageData: await size(fromImageData),
          empty,
        };
      });
      assert.equal(r.prefix, 'data:image/jpeg;base64,');
      // 800x300 px grown by 30% = 1040x390, scaled to 512 wide.
      assert.deepEqual([r.crop.w, r.crop.h], [512, 192]);
      assert.ok(r.crop.centreRed && r.crop.cornerDark, `the object in the middle, context around it: ${JSON.stringify(r.crop)}`);
      assert.deepEqual([r.whole.w, r.whole.h], [512, 384]);
      assert.deepEqual([r.imageData.w, r.imageData.h], [208, 156]);
      assert.equal(r.empty, null);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
