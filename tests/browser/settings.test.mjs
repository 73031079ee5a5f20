// Browser test of the Settings screen (web/settings.js, index.html #settings), run by
// `node --test tests/browser/`: every control is labelled and grouped, a change is applied at
// once, said ("Saved.") and kept across a reload; an out-of-range height is refused and
// explained; corrupt or partly bad storage falls back to the defaults with a notice and no
// error; and a change made while live guidance runs reaches the engine as a `settings` input
// (only the fields that changed), and the speech mode and language reach the speaker and the
// live text. Needs pkg/ (bash scripts/build.sh).

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { openPage, startHarness, stopHarness, WAIT_MS } from './harness.mjs';

const KEY = 'touvigation.settings';
const DEFAULTS = { user_height_m: 1.7, language: 'en', speech_rate: 1, verbosity: 'normal', speech_mode: 'both', earcons: true, beacon: true, sim_room: 'L1', sim_target: 1 };

let h;
before(async () => {
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

const settings = (page) => page.evaluate(() => window.touvigation.settings());

async function openSettings(url = '#settings', opts = {}) {
  const r = await openPage(h.browser, h.baseUrl + url, opts);
  await r.page.waitForFunction(() => window.touvigation?.screen() === 'settings', null, { timeout: WAIT_MS });
  return r;
}

/** Set a field's value and commit it the way a user does (leaving the field fires `change`). */
async function setField(page, selector, value) {
  await page.fill(selector, String(value));
  await page.locator(selector).dispatchEvent('change');
}

describe('settings', () => {
  test('the form is labelled and grouped, changes are saved at once and survive a reload', async () => {
    const { page, context, errors } = await openSettings();
    try {
      assert.deepEqual(await settings(page), DEFAULTS);
      // Every control has a label, and sits in a fieldset with a legend.
      const controls = await page.$$eval('#settings-form input, #settings-form select', (els) =>
        els.map((el) => ({
          name: el.name,
          label: (el.labels?.[0]?.textContent ?? '').trim(),
          legend: el.closest('fieldset')?.querySelector('legend')?.textContent.trim() ?? '',
        })),
      );
      assert.equal(controls.length, 13, `controls: ${JSON.stringify(controls)}`);
      for (const c of controls) {
        assert.ok(c.label, `${c.name} has a label`);
        assert.ok(c.legend, `${c.name} is in a fieldset with a legend`);
      }
      assert.equal(await page.inputValue('#setting-height'), '1.70');

      await setField(page, '#setting-height', '1.85');
      assert.equal(await page.textContent('#settings-status'), 'Saved.');
      assert.equal(await page.getAttribute('#settings-status', 'role'), 'status');
      await page.selectOption('#setting-language', 'zh');
      await setField(page, '#setting-rate', '1.5');
      assert.equal(await page.getAttribute('#setting-rate', 'aria-valuetext'), '1.50 times normal speed');
      await page.check('input[name="verbosity"][value="detailed"]');
      await page.check('input[name="speech_mode"][value="screen-reader"]');
      await page.uncheck('#setting-earcons');
      await page.selectOption('#setting-sim-target', '4');
      const want = { ...DEFAULTS, user_height_m: 1.85, language: 'zh', speech_rate: 1.5, verbosity: 'detailed', speech_mode: 'screen-reader', earcons: false, sim_target: 4 };
      assert.deepEqual(await settings(page), want);
      const stored = JSON.parse(await page.evaluate((k) => localStorage.getItem(k), KEY));
      assert.deepEqual(stored, { version: 1, settings: want });

      // Out of range: refused, explained, the old value kept.
      await setField(page, '#setting-height', '3.1');
      assert.equal(await page.getAttribute('#setting-height', 'aria-invalid'), 'true');
      assert.match(await page.textContent('#height-error'), /from 1\.0 to 2\.3; it stays 1\.85 m/);
      assert.equal((await settings(page)).user_height_m, 1.85);

      await page.reload();
      await page.waitForFunction(() => window.touvigation?.screen() === 'settings', null, { timeout: WAIT_MS });
      assert.deepEqual(await settings(page), want);
      assert.equal(await page.inputValue('#setting-height'), '1.85');
      assert.equal(await page.inputValue('#setting-language'), 'zh');
      assert.equal(await page.isChecked('input[name="speech_mode"][value="screen-reader"]'), true);
      assert.equal(await page.isChecked('#setting-earcons'), false);
      assert.equal(await page.textContent('#notice'), '', 'no notice for good settings');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('corrupt storage falls back to the defaults with a notice, and never throws', async () => {
    const cases = [
      { stored: '{not json', notice: /could not be read, so the defaults are used/, want: DEFAULTS },
      { stored: '"just a string"', notice: /could not be read/, want: DEFAULTS },
      {
        stored: JSON.stringify({ version: 1, settings: { user_height_m: 9, language: 'fr', speech_rate: 1.25, earcons: 'yes', sim_target: 2 } }),
        notice: /not valid and were reset to their defaults: height, language, sounds\./,
        want: { ...DEFAULTS, speech_rate: 1.25, sim_target: 2 },
      },
      { stored: JSON.stringify({ version: 99, settings: { verbosity: 'brief' } }), notice: /from another version of the app \(99\)/, want: { ...DEFAULTS, verbosity: 'brief' } },
    ];
    for (const c of cases) {
      const init = ([key, value]) => {
        // Only before the first load: the page may then save over it.
        if (!sessionStorage.getItem('seeded')) {
          localStorage.setItem(key, value);
          sessionStorage.setItem('seeded', '1');
        }
      };
      const { page, context, errors } = await openSettings('#settings', { init, initArg: [KEY, c.stored] });
      try {
        assert.deepEqual(await settings(page), c.want, c.stored);
        assert.match(await page.textContent('#notice'), c.notice);
        assert.equal(await page.getAttribute('#notice', 'role'), 'status');
        assert.equal(await page.textContent('#alerts'), '');
        // The form shows the values in use, and still saves.
        assert.equal(await page.inputValue('#setting-height'), c.want.user_height_m.toFixed(2));
        await setField(page, '#setting-height', '1.6');
        assert.equal(JSON.parse(await page.evaluate((k) => localStorage.getItem(k), KEY)).settings.user_height_m, 1.6);
        assert.deepEqual(errors, []);
      } finally {
        await context.close();
      }
    }
    // Storage that throws on every access (blocked): defaults, no notice, changes last the visit.
    const blocked = () => {
      Object.defineProperty(window, 'localStorage', { get() { throw new DOMException('blocked', 'SecurityError'); } });
    };
    const { page, context, errors } = await openSettings('#settings', { init: blocked });
    try {
      assert.deepEqual(await settings(page), DEFAULTS);
      await setField(page, '#setting-height', '1.6');
      assert.match(await page.textContent('#settings-status'), /Applied for this visit; this browser does not allow saving settings\./);
      assert.equal((await settings(page)).user_height_m, 1.6);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('changes reach the engine as a settings input while live guidance runs', async () => {
    const { page, context, errors } = await openPage(h.browser, `${h.baseUrl}#guide`);
    try {
      await page.waitForFunction(() => window.touvigation?.live().prepared, null, { timeout: WAIT_MS });
      await page.click('#guide-start');
      await page.waitForFunction(() => window.touvigation.live().running, null, { timeout: WAIT_MS });
      const first = (await page.evaluate(() => window.touvigation.live())).settingsSent;
      // The start sends every engine setting (and llm_enabled).
      assert.deepEqual(first[0], { type: 'settings', user_height_m: 1.7, language: 'en', speech_rate: 1, verbosity: 'normal' });
      assert.ok(first.some((i) => i.llm_enabled === false || i.llm_enabled === true), JSON.stringify(first));

      // Through the screen links, as a user would; guidance keeps running.
      await page.click('nav a[href="#settings"]');
      await page.waitForFunction(() => window.touvigation.screen() === 'settings');
      await setField(page, '#setting-height', '1.62');
      await page.selectOption('#setting-language', 'zh');
      await page.check('input[name="verbosity"][value="brief"]');
      await page.check('input[name="speech_mode"][value="speech"]');
      await page.uncheck('#setting-beacon'); // not an engine setting: nothing is sent
      const live = await page.evaluate(() => window.touvigation.live());
      assert.equal(live.running, true);
      // Only what changed, one input per change (a height change restarts the step model).
      assert.deepEqual(live.settingsSent.slice(first.length), [
        { type: 'settings', user_height_m: 1.62 },
        { type: 'settings', language: 'zh' },
        { type: 'settings', verbosity: 'brief' },
      ]);
      assert.equal(live.counts.rejected, 0, 'the engine took them');
      assert.equal(live.speech.mode, 'speech');
      assert.equal(await page.getAttribute('#live-panel', 'lang'), 'zh');
      assert.equal(await page.getAttribute('#command-text', 'lang'), 'zh');

      // The recording holds them (when this build can list a recording's inputs).
      await page.click('nav a[href="#guide"]');
      await page.click('#guide-start'); // Stop
      await page.waitForFunction(() => window.touvigation.live().recording, null, { timeout: WAIT_MS });
      const recorded = await page.evaluate(async () => {
        const pkg = await import('/pkg/touvigation.js');
        if (typeof pkg.sessionInputs !== 'function') return null;
        const bytes = window.touvigation.recordingBytes();
        return pkg.sessionInputs(bytes).inputs.filter((i) => i.input.type === 'settings').map((i) => i.input);
      });
      if (recorded) {
        assert.ok(recorded.some((i) => i.user_height_m !== undefined && Math.abs(i.user_height_m - 1.62) < 1e-6 && Object.keys(i).length === 2), JSON.stringify(recorded));
        assert.ok(recorded.some((i) => i.language === 'zh'), JSON.stringify(recorded));
      }
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
