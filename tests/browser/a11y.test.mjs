// Accessibility and screen tests of the app (index.html, web/app-shell.js, web/guide-screen.js),
// run by `node --test tests/browser/`:
// - the screens: links with aria-current, focus moves to the screen's heading, the title says
//   where you are, the back button goes back, the desktop opens on the player, the player stops
//   when another screen is shown, and its shortcuts do not fire elsewhere;
// - the guide: one very large Start button, every control labelled, touch targets of 48 px or
//   more, a sensible focus order;
// - axe-core (node_modules/axe-core) on every screen — guide idle and running, tutorial,
//   settings, player playing — in the light and the dark colour scheme: no violations.
//
// axe is injected with `page.evaluate(source)`, which the page's strict CSP allows (it is not a
// page script), so the app is checked under its real policy. Needs pkg/ (bash scripts/build.sh).

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { openPage, OUT, ROOT, startHarness, stopHarness, WAIT_MS } from './harness.mjs';

const AXE = fs.readFileSync(path.join(ROOT, 'node_modules/axe-core/axe.min.js'), 'utf8');
const MIN_TARGET_PX = 48;

let h;
before(async () => {
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

const screen = (page) => page.evaluate(() => window.touvigation?.screen());
const activeId = (page) => page.evaluate(() => document.activeElement?.id ?? null);

async function waitScreen(page, name) {
  await page.waitForFunction((n) => window.touvigation?.screen() === n, name, { timeout: WAIT_MS });
}

/** axe on the page as it is now; fails the test with a readable list of what is wrong. */
async function assertNoViolations(page, what) {
  await page.evaluate(AXE);
  const violations = await page.evaluate(async () => {
    const r = await window.axe.run(document, { resultTypes: ['violations'] });
    return r.violations.map((v) => ({ id: v.id, impact: v.impact, help: v.help, nodes: v.nodes.map((n) => `${n.target.join(' ')}: ${n.failureSummary}`) }));
  });
  const text = violations.map((v) => `- ${v.id} (${v.impact}): ${v.help}\n    ${v.nodes.join('\n    ')}`).join('\n');
  assert.equal(violations.length, 0, `${what}: ${violations.length} axe violations\n${text}`);
}

describe('screens and accessibility', () => {
  test('screens: links, aria-current, focus on the heading, title, back button', async () => {
    const { page, context, errors } = await openPage(h.browser, h.baseUrl);
    try {
      // A desktop (no iOS host, no WebXR AR) opens on the player, which plays the default session.
      await waitScreen(page, 'player');
      await page.waitForFunction(() => window.touvigation.state().playing, null, { timeout: WAIT_MS });
      assert.equal(await page.evaluate(() => location.hash), '#player');
      assert.match(await page.textContent('h1'), /^Touvigation/);
      assert.equal(await page.title(), 'Session player: Touvigation');
      const nav = await page.$$eval('nav[aria-label="Screens"] a', (as) => as.map((a) => ({ href: a.getAttribute('href'), text: a.textContent, current: a.getAttribute('aria-current') })));
      assert.deepEqual(nav.map((n) => n.href), ['#guide', '#tutorial', '#settings', '#player']);
      assert.deepEqual(nav.filter((n) => n.current === 'page').map((n) => n.href), ['#player']);
      // Each screen is a section with an h2 that names it; only the current one is shown.
      const screens = await page.$$eval('section.screen', (ss) => ss.map((s) => ({ id: s.id, h2: s.querySelector('h2')?.id, hidden: s.hidden, labelledby: s.getAttribute('aria-labelledby') })));
      assert.deepEqual(screens.map((s) => s.id), ['guide', 'tutorial', 'settings', 'player']);
      for (const s of screens) assert.equal(s.labelledby, s.h2);
      assert.deepEqual(screens.filter((s) => !s.hidden).map((s) => s.id), ['player']);

      await page.click('nav a[href="#guide"]');
      await waitScreen(page, 'guide');
      assert.equal(await activeId(page), 'guide-heading', 'focus moves to the new screen’s heading');
      assert.equal(await page.title(), 'Guide: Touvigation');
      assert.equal(await page.getAttribute('nav a[href="#guide"]', 'aria-current'), 'page');
      assert.equal(await page.getAttribute('nav a[href="#player"]', 'aria-current'), null);
      assert.equal(await page.isVisible('#live-panel'), true, 'the live panel shows with the guide');
      assert.equal((await page.evaluate(() => window.touvigation.state())).playing, false, 'the player stops when it is left');
      // The player's shortcuts do not fire here: Space and K do not play, M does not mute.
      const speak0 = await page.isChecked('#speak');
      await page.evaluate(() => document.activeElement.blur());
      for (const key of ['Space', 'k', 'm', 'End']) await page.keyboard.press(key);
      assert.equal((await page.evaluate(() => window.touvigation.state())).playing, false);
      assert.equal(await page.isChecked('#speak'), speak0);

      await page.click('nav a[href="#tutorial"]');
      await waitScreen(page, 'tutorial');
      assert.equal(await activeId(page), 'tutorial-heading');
      assert.equal(await page.isVisible('#live-panel'), true, 'the tutorial shares the live panel');
      await page.click('nav a[href="#settings"]');
      await waitScreen(page, 'settings');
      assert.equal(await activeId(page), 'settings-heading');
      assert.equal(await page.isVisible('#live-panel'), false);

      // The browser's back button goes back through the screens.
      await page.goBack();
      await waitScreen(page, 'tutorial');
      assert.equal(await activeId(page), 'tutorial-heading');
      await page.goBack();
      await waitScreen(page, 'guide');
      await page.goBack();
      await waitScreen(page, 'player');
      assert.equal(await activeId(page), 'player-heading');
      await page.goForward();
      await waitScreen(page, 'guide');
      // An unknown hash shows the default screen.
      await page.evaluate(() => {
        location.hash = 'no-such-screen';
      });
      await waitScreen(page, 'player');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('the guide: a very large Start button, labelled controls, 48 px targets, focus order', async () => {
    const { page, context, errors } = await openPage(h.browser, `${h.baseUrl}#guide`, { viewport: { width: 390, height: 844 } });
    try {
      await waitScreen(page, 'guide');
      await page.waitForFunction(() => window.touvigation.live().prepared, null, { timeout: WAIT_MS });
      const big = await page.locator('#guide-start').boundingBox();
      assert.ok(big.height >= 120 && big.width >= 300, `Start button ${big.width}x${big.height}`);
      const talk = await page.locator('#talk').boundingBox();
      assert.ok(talk.height >= 72, `talk button ${talk.width}x${talk.height}`);

      // Start, so the running state's controls show too.
      await page.click('#guide-start');
      await page.waitForFunction(() => window.touvigation.live().running, null, { timeout: WAIT_MS });
      await page.fill('#command-text', 'what is around me');
      await page.press('#command-text', 'Enter');
      await page.waitForFunction(() => document.querySelectorAll('#live-log li').length > 1, null, { timeout: WAIT_MS });
      const small = await page.evaluate((min) => {
        const out = [];
        for (const el of document.querySelectorAll('#guide button, #guide input, #guide a, #live-panel button, #live-panel input, #live-panel a[href], nav a')) {
          const r = el.getBoundingClientRect();
          if (r.width === 0 && r.height === 0) continue; // not shown
          if (r.width < min || r.height < min) out.push(`${el.id || el.textContent.trim()}: ${r.width.toFixed(0)}x${r.height.toFixed(0)}`);
        }
        return out;
      }, MIN_TARGET_PX);
      assert.deepEqual(small, [], 'touch targets of 48 px or more');

      // Every control has an accessible name (a label, aria-label or its text).
      const unnamed = await page.evaluate(() =>
        [...document.querySelectorAll('button, input, select, textarea, a[href]')]
          .filter((el) => !(el.labels?.length || el.getAttribute('aria-label') || el.getAttribute('aria-labelledby') || el.textContent.trim()))
          .map((el) => el.id || el.outerHTML.slice(0, 60)),
      );
      assert.deepEqual(unnamed, []);

      // Focus order: the skip link, the screen links, then the Start button and the talk controls.
      await page.focus('a.skip-link');
      const order = [];
      for (let i = 0; i < 9; i++) {
        await page.keyboard.press('Tab');
        order.push(await page.evaluate(() => document.activeElement.id || document.activeElement.getAttribute('href') || document.activeElement.textContent.trim()));
      }
      assert.deepEqual(order, ['#guide', '#tutorial', '#settings', '#player', 'guide-start', 'talk', 'command-text', 'command-send', 'live-repeat']);
      // The skip link goes straight to the Start button.
      await page.focus('a.skip-link');
      await page.keyboard.press('Enter');
      assert.equal(await activeId(page), 'guide-start');
      assert.equal(await page.evaluate(() => location.hash), '#guide', 'the skip link does not change the screen');
      await page.screenshot({ path: path.join(OUT, 'guide.png'), fullPage: true });
      await page.click('#guide-start'); // Stop
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  for (const colorScheme of ['light', 'dark']) {
    test(`axe finds nothing on any screen (${colorScheme})`, async () => {
      const context = await h.browser.newContext({ colorScheme, viewport: { width: 1280, height: 900 }, deviceScaleFactor: 1 });
      const page = await context.newPage();
      const errors = [];
      page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
      page.on('console', (m) => m.type() === 'error' && errors.push(`console: ${m.text()}`));
      try {
        await page.goto(`${h.baseUrl}#guide`);
        await waitScreen(page, 'guide');
        await page.waitForFunction(() => window.touvigation.live().prepared, null, { timeout: WAIT_MS });
        await assertNoViolations(page, `guide, idle (${colorScheme})`);

        await page.click('#guide-start');
        await page.waitForFunction(() => window.touvigation.live().running, null, { timeout: WAIT_MS });
        if ((await page.evaluate(() => window.touvigation.live().source)) === 'simulator') {
          await page.focus('#guide-start');
          await page.keyboard.down('ArrowUp');
          await page.waitForTimeout(800);
          await page.keyboard.up('ArrowUp');
        }
        await page.fill('#command-text', 'find the thermos cup');
        await page.press('#command-text', 'Enter');
        await page.waitForFunction(() => document.getElementById('live-saying').textContent + document.getElementById('live-urgent').textContent !== '', null, { timeout: WAIT_MS });
        await assertNoViolations(page, `guide, running (${colorScheme})`);
        await page.screenshot({ path: path.join(OUT, `guide-running-${colorScheme}.png`), fullPage: true });
        await page.click('#guide-start'); // Stop: the recording offer shows
        await page.waitForFunction(() => !document.getElementById('recording').hidden, null, { timeout: WAIT_MS });
        await assertNoViolations(page, `guide, stopped with a recording (${colorScheme})`);

        await page.click('nav a[href="#tutorial"]');
        await waitScreen(page, 'tutorial');
        await assertNoViolations(page, `tutorial (${colorScheme})`);

        await page.click('nav a[href="#settings"]');
        await waitScreen(page, 'settings');
        await page.click('#llm-settings summary');
        await page.fill('#setting-height', '3'); // an invalid value, explained
        await page.locator('#setting-height').dispatchEvent('change');
        await assertNoViolations(page, `settings (${colorScheme})`);
        await page.screenshot({ path: path.join(OUT, `settings-${colorScheme}.png`), fullPage: true });

        await page.click('nav a[href="#player"]');
        await waitScreen(page, 'player');
        await page.waitForFunction(() => window.touvigation.state().playing && window.touvigation.framesFed() > 0, null, { timeout: WAIT_MS });
        await assertNoViolations(page, `player, playing (${colorScheme})`);
        assert.deepEqual(errors, []);
      } finally {
        await context.close();
      }
    });
  }
});
