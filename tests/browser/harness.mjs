// Shared setup for the browser tests: the static server (scripts/serve.mjs on a free port) and
// Debian's chromium through playwright-core. Each test file calls `startHarness()` in `before`
// and `stopHarness()` in `after`.

import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

export const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
export const OUT = path.join(ROOT, 'tests/out');
export const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
export const LAUNCH_ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--disable-quic',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
];
export const WAIT_MS = 30_000;

function startServer() {
  return new Promise((resolve, reject) => {
    const child = spawn(process.execPath, [path.join(ROOT, 'scripts/serve.mjs'), '--port', '0'], {
      cwd: ROOT,
      stdio: ['ignore', 'pipe', 'pipe'],
    });
    let out = '';
    const timer = setTimeout(() => reject(new Error(`serve.mjs printed no URL: ${out}`)), 10_000);
    child.stdout.setEncoding('utf8');
    child.stdout.on('data', (chunk) => {
      out += chunk;
      const m = out.match(/Serving .* at (http:\/\/\S+)/);
      if (m) {
        clearTimeout(timer);
        resolve({ child, url: m[1] });
      }
    });
    child.stderr.on('data', (chunk) => {
      out += chunk;
    });
    child.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`serve.mjs exited with ${code}: ${out}`));
    });
  });
}

/** Starts the server and the browser: `{ baseUrl, browser, server }`. */
export async function startHarness() {
  assert.ok(fs.existsSync(path.join(ROOT, 'pkg/touvigation.js')), 'pkg/ is missing: build it with `bash scripts/build.sh`');
  assert.ok(fs.existsSync(CHROMIUM), `no chromium at ${CHROMIUM} (apt-get install chromium)`);
  fs.mkdirSync(OUT, { recursive: true });
  const { child: server, url: baseUrl } = await startServer();
  const browser = await chromium.launch({ executablePath: CHROMIUM, args: LAUNCH_ARGS });
  return { baseUrl, browser, server };
}

export async function stopHarness(h) {
  await h?.browser?.close();
  if (h?.server) {
    h.server.removeAllListeners('exit');
    h.server.kill('SIGTERM');
  }
}

/**
 * A fresh page at `url`, collecting console errors and page errors into `errors`. `init`: a
 * function run in the page before any of its scripts (`context.addInitScript`), for fakes such
 * as a `window.webkit.messageHandlers` host. `allow`: console error texts to ignore.
 */
export async function openPage(browser, url, { allow = [], init = null, initArg = undefined, viewport = { width: 1280, height: 900 } } = {}) {
  const context = await browser.newContext({ colorScheme: 'light', viewport, deviceScaleFactor: 1 });
  if (init) await context.addInitScript(init, initArg);
  const page = await context.newPage();
  const errors = [];
  page.on('console', (msg) => {
    if (msg.type() !== 'error') return;
    const text = msg.text();
    if (allow.some((a) => text.includes(a))) return;
    errors.push(`console: ${text}`);
  });
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  await page.goto(url);
  return { page, context, errors };
}

/**
 * A fresh same-origin page at `path` serving `html` (a blank page under a CSP, with whatever
 * controls a module test needs), for importing the app's modules in isolation.
 */
export async function openHtmlPage(h, path, html, { init = null, initArg = undefined } = {}) {
  const p = await openPage(h.browser, 'about:blank', { init, initArg });
  await p.context.route(`${h.baseUrl}${path}`, (r) => r.fulfill({ contentType: 'text/html; charset=utf-8', body: html }));
  await p.page.goto(`${h.baseUrl}${path}`);
  return p;
}
