// Security checks of the web app, run by `node --test tests/browser/`.
//
//  (a) index.html's Content-Security-Policy: scripts only from 'self' (plus 'wasm-unsafe-eval' for
//      the engine), no 'unsafe-inline' / 'unsafe-eval', hosts or data:/blob: scripts;
//      default-src 'self', object-src 'none' (or 'self'), base-uri 'self' (or 'none'), no inline
//      styles allowed; the meta comes before every script and stylesheet (it covers only what
//      follows it);
//  (b) index.html and every web/*.html: no inline <script>, no inline event handler attributes,
//      no style blocks or attributes, no javascript: URLs, no third-party script, style or link
//      URLs; every web/*.js imports only relative modules that exist in web/ or pkg/ (no http(s)
//      import, no CDN), and builds no code from strings (eval, new Function, string timers);
//  (c) in chromium, the policy is enforced on the app: an injected inline script, an inline
//      handler, eval, new Function, a data: script, a third-party script, an <object> and a
//      <base> are all refused (their globals stay undefined, a securitypolicyviolation fires for
//      each), while the app itself loads the engine and shows its screens without a violation;
//  (d) the LLM API key never reaches a recording or the console: a live session fed from a
//      recording that makes the engine ask the vision LLM (fixtures/sessions/l2-ground.mcap, as
//      live sensors) with a distinctive key, against a fake endpoint that answers 401 echoing the
//      key, then 500, then valid replies; the recording's bytes, its decoded inputs, every console
//      message and the page's text hold neither the key nor its base64, URL-safe base64 or UTF-16
//      forms, while the requests did carry it (Authorization only) and the recording holds the
//      LLM answers;
//  (e) no tracked (or new, unignored) file holds an `sk-...` key but the marked test keys below.
//
// Needs pkg/ (bash scripts/build.sh) and chromium, like the other browser tests.

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { openPage, ROOT, startHarness, stopHarness, WAIT_MS } from './harness.mjs';
import { VALID_CONTENT } from './llm-server.mjs';
import { LlmClient } from '../../web/llm.js';
import * as wasm from '../../pkg/touvigation.js';

const KEY = 'sk-rec-SECRET-9f8e7d6c5b4a3210';
/** Test keys that may appear in the repository: each is a made-up fixture, marked SECRET, in tests/. */
const ALLOWED_TEST_KEYS = new Map([
  ['sk-test-SECRET-7f3a9c0d1e2b4a6f', 'tests/browser/llm-client.test.mjs'],
  ['sk-browser-SECRET-5d41402abc4b2a76', 'tests/browser/llm-settings.test.mjs'],
  [KEY, 'tests/browser/security.test.mjs'],
]);
const LLM_ENDPOINT = 'https://llm.test.invalid/v1';
const LIVE_SESSION = 'fixtures/sessions/l2-ground.mcap';

/** A same-origin script (served by a route) that tries to make code from strings. */
const PROBE = `
const attempt = (f) => { try { f(); return 'ran'; } catch (e) { return e.name; } };
window.__cspProbe = {
  eval: attempt(() => (0, eval)('window.__cspEval = true')),
  fn: attempt(() => new Function('window.__cspFunction = true')()),
};
setTimeout('window.__cspTimer = true', 0);
`;

const read = (rel) => fs.readFileSync(path.join(ROOT, rel), 'utf8');
const webFiles = (ext) => fs.readdirSync(path.join(ROOT, 'web')).filter((f) => f.endsWith(ext)).map((f) => `web/${f}`);
const htmlFiles = () => ['index.html', ...webFiles('.html')];

// ---- parsing, just enough for these checks ------------------------------------------------

/** `[{ name, attrs: Map, index, body }]` for every start tag (comments removed); `body` for scripts and styles. */
function tags(html) {
  const text = html.replace(/<!--[\s\S]*?-->/g, (c) => ' '.repeat(c.length));
  const out = [];
  for (const m of text.matchAll(/<([a-zA-Z][\w-]*)((?:\s+[^\s=>/]+(?:\s*=\s*(?:"[^"]*"|'[^']*'|[^\s>]+))?)*)\s*\/?>/g)) {
    const attrs = new Map();
    for (const a of m[2].matchAll(/([^\s=>/]+)(?:\s*=\s*(?:"([^"]*)"|'([^']*)'|([^\s>]+)))?/g)) attrs.set(a[1].toLowerCase(), a[2] ?? a[3] ?? a[4] ?? '');
    const name = m[1].toLowerCase();
    let body = null;
    if (name === 'script' || name === 'style') {
      const end = text.indexOf(`</${name}`, m.index + m[0].length);
      body = end < 0 ? text.slice(m.index + m[0].length) : text.slice(m.index + m[0].length, end);
    }
    out.push({ name, attrs, index: m.index, body });
  }
  return out;
}

/** The CSP meta's policy as `Map(directive -> [sources])`, and where the meta is. */
function metaCsp(html) {
  const metas = tags(html).filter((t) => t.name === 'meta' && t.attrs.get('http-equiv')?.toLowerCase() === 'content-security-policy');
  assert.equal(metas.length, 1, 'exactly one Content-Security-Policy meta');
  const policy = new Map();
  for (const part of metas[0].attrs.get('content').split(';')) {
    const [directive, ...sources] = part.trim().split(/\s+/);
    if (directive) policy.set(directive.toLowerCase(), sources);
  }
  return { policy, index: metas[0].index };
}

/** A URL attribute that stays on this origin: a relative path (no scheme, no `//host`). */
const isRelative = (url) => !/^[a-z][a-z0-9+.-]*:/i.test(url.trim()) && !url.trim().startsWith('//') && !url.includes('\\');

// ---- (a), (b): static checks ------------------------------------------------------------

describe('Content-Security-Policy of index.html', () => {
  const { policy, index } = metaCsp(read('index.html'));
  const sources = (d) => policy.get(d) ?? null;

  test('scripts only from the page itself, plus wasm compilation', () => {
    assert.deepEqual(sources('default-src'), ["'self'"]);
    assert.deepEqual([...sources('script-src')].sort(), ["'self'", "'wasm-unsafe-eval'"]);
    // Directives that would widen script-src for elements or attributes must not be there.
    for (const d of ['script-src-elem', 'script-src-attr']) assert.equal(sources(d), null, `${d} is not set`);
    for (const d of ['script-src', 'default-src']) {
      for (const s of sources(d)) assert.doesNotMatch(s, /^'(unsafe-inline|unsafe-eval|unsafe-hashes|strict-dynamic|nonce-.*|sha\d+-.*)'$|^(data|blob|https?|wss?|filesystem):|\*|\./i, `${d} ${s}`);
    }
  });

  test('no plugins, no <base> elsewhere, no inline styles', () => {
    const objects = sources('object-src');
    assert.ok(objects && objects.length > 0 && objects.every((s) => s === "'none'" || s === "'self'"), `object-src ${objects}`);
    const base = sources('base-uri');
    assert.ok(base && base.length > 0 && base.every((s) => s === "'none'" || s === "'self'"), `base-uri ${base}`);
    assert.ok(!sources('style-src').includes("'unsafe-inline'"), 'style-src has no unsafe-inline');
  });

  test('the policy comes before every script and stylesheet', () => {
    const first = tags(read('index.html')).find((t) => t.name === 'script' || (t.name === 'link' && t.attrs.get('rel') === 'stylesheet'));
    assert.ok(first && index < first.index, 'the CSP meta is above the first script or stylesheet');
  });
});

describe('markup and modules', () => {
  test('every page: scripts by same-origin src only, no inline handlers, styles or third-party URLs', () => {
    const problems = [];
    for (const file of htmlFiles()) {
      const all = tags(read(file));
      assert.ok(all.some((t) => t.name === 'script'), `${file} has scripts to check`);
      for (const t of all) {
        const where = `${file}: <${t.name}>`;
        for (const [name, value] of t.attrs) {
          if (/^on/.test(name)) problems.push(`${where} has the inline handler ${name}`);
          if (name === 'style') problems.push(`${where} has a style attribute (blocked by style-src)`);
          if (['href', 'src', 'action', 'formaction', 'data', 'srcset'].includes(name) && /^\s*javascript:/i.test(value)) problems.push(`${where} has a javascript: URL`);
        }
        if (t.name === 'script') {
          const src = t.attrs.get('src');
          if (src === undefined) problems.push(`${where} is inline`);
          else if (!isRelative(src)) problems.push(`${where} loads ${src}`);
          else if (!fs.existsSync(path.join(ROOT, path.dirname(file), src))) problems.push(`${where} src ${src} does not exist`);
          if (t.body.trim() !== '') problems.push(`${where} has inline code`);
        }
        if (t.name === 'style') problems.push(`${where} is an inline style block`);
        if (t.name === 'link') {
          const href = t.attrs.get('href') ?? '';
          const icon = /\bicon\b/.test(t.attrs.get('rel') ?? '');
          if (!isRelative(href) && !(icon && href.startsWith('data:'))) problems.push(`${where} links ${href}`);
        }
        if (['iframe', 'object', 'embed', 'base'].includes(t.name)) problems.push(`${where} is not expected in the app`);
      }
    }
    assert.deepEqual(problems, []);
  });

  test('every web/*.js imports only relative modules in web/ or pkg/, and builds no code from strings', () => {
    const problems = [];
    for (const file of webFiles('.js')) {
      const src = read(file);
      const specifiers = [
        ...[...src.matchAll(/(?:^|[;\s])(?:import|export)\s[^'"`;]*?\bfrom\s*['"]([^'"]+)['"]/g)].map((m) => m[1]),
        ...[...src.matchAll(/(?:^|[;\s])import\s*['"]([^'"]+)['"]/g)].map((m) => m[1]),
        ...[...src.matchAll(/\bimport\(\s*['"`]([^'"`]+)['"`]\s*\)/g)].map((m) => m[1]),
        // guide-screen.js imports its optional helpers through `optional(path)`.
        ...[...src.matchAll(/\boptional\(\s*['"]([^'"]+)['"]\s*\)/g)].map((m) => m[1]),
      ];
      for (const s of specifiers) {
        const resolved = path.relative(ROOT, path.resolve(ROOT, 'web', s));
        if (!/^\.\.?\//.test(s)) problems.push(`${file} imports ${s}`);
        else if (!/^(web|pkg)\//.test(resolved)) problems.push(`${file} imports ${s}, outside web/ and pkg/`);
        else if (!fs.existsSync(path.join(ROOT, resolved))) problems.push(`${file} imports ${s}, which does not exist`);
      }
      // An import() of anything but a literal is allowed only behind optional(), whose callers are checked above.
      for (const m of src.matchAll(/\bimport\(\s*([^'"`\s)][^)]*)\)/g)) {
        if (!(file === 'web/guide-screen.js' && m[1] === 'path')) problems.push(`${file} imports a computed specifier: import(${m[1]})`);
      }
      for (const re of [/(?<![\w.])eval\s*\(/, /\bnew\s+Function\s*\(/, /\bset(?:Timeout|Interval)\(\s*['"`]/, /\bimportScripts\s*\(/, /<[a-z][^>]*\son[a-z]+\s*=/i]) {
        if (re.test(src)) problems.push(`${file} matches ${re}`);
      }
      if (/['"`](?:https?:)?\/\/[^'"`\s]*\.(?:m?js|css)\b/.test(src)) problems.push(`${file} names a script or stylesheet on another host`);
    }
    assert.deepEqual(problems, []);
  });
});

// ---- (e): the repository --------------------------------------------------------------

describe('repository', () => {
  test('no file holds an sk- key but the marked test keys', () => {
    const files = execFileSync('git', ['ls-files', '-z', '--cached', '--others', '--exclude-standard'], { cwd: ROOT, maxBuffer: 64 << 20 })
      .toString('utf8')
      .split('\0')
      .filter(Boolean);
    assert.ok(files.length > 50, `git ls-files listed ${files.length} files`);
    const found = [];
    for (const file of files) {
      let text;
      try {
        text = fs.readFileSync(path.join(ROOT, file), 'latin1');
      } catch {
        continue; // listed but deleted in the working tree
      }
      for (const m of text.matchAll(/sk-[A-Za-z0-9_-]{20,}/g)) {
        const home = ALLOWED_TEST_KEYS.get(m[0]);
        // A test key may be named in its own test and in this one, nowhere else.
        if (!(home && (file === home || file === 'tests/browser/security.test.mjs'))) found.push(`${file}: ${m[0].slice(0, 8)}…`);
      }
    }
    assert.deepEqual(found, []);
    for (const key of ALLOWED_TEST_KEYS.keys()) assert.match(key, /^sk-[a-z]+-SECRET-[0-9a-f]{16}$/, 'allowed keys are marked test keys');
  });
});

// ---- (c), (d): in the browser -----------------------------------------------------------

/** The forms a key could take in bytes: UTF-8, UTF-16 (both orders), base64 at each alignment, URL-safe base64. */
function secretNeedles(secret) {
  const utf8 = Buffer.from(secret, 'utf8');
  const needles = [{ form: 'utf-8', bytes: utf8 }, { form: 'utf-16le', bytes: Buffer.from(secret, 'utf16le') }, { form: 'utf-16be', bytes: Buffer.from(secret, 'utf16le').swap16() }];
  for (let offset = 0; offset < 3; offset++) {
    const b64 = Buffer.concat([Buffer.alloc(offset), utf8]).toString('base64');
    // Only the characters that depend on the secret alone.
    const text = b64.slice(Math.ceil((8 * offset) / 6), Math.floor((8 * (offset + utf8.length)) / 6));
    needles.push({ form: `base64+${offset}`, bytes: Buffer.from(text) }, { form: `base64url+${offset}`, bytes: Buffer.from(text.replace(/\+/g, '-').replace(/\//g, '_')) });
  }
  // The random tail alone, in case a redaction kept part of it.
  needles.push({ form: 'tail', bytes: Buffer.from(secret.slice(-12)) });
  return needles;
}

function leaks(bytes, needles) {
  return needles.filter((n) => bytes.indexOf(n.bytes) >= 0).map((n) => n.form);
}

describe('in chromium', () => {
  let h;
  before(async () => {
    h = await startHarness();
    wasm.initSync({ module: fs.readFileSync(path.join(ROOT, 'pkg/touvigation_bg.wasm')) });
  });
  after(async () => {
    await stopHarness(h);
  });

  test('the policy is enforced: injected script, handlers, eval, plugins and <base> are refused', async () => {
    // Every violation from the first byte on, so the app's own are seen too.
    const init = () => {
      window.__violations = [];
      document.addEventListener('securitypolicyviolation', (e) => window.__violations.push({ directive: e.effectiveDirective, blocked: e.blockedURI, disposition: e.disposition }));
    };
    const { page, context, errors } = await openPage(h.browser, h.baseUrl, { init, allow: ['Refused to', 'Content Security Policy'] });
    try {
      await page.waitForFunction(() => window.touvigation?.state, null, { timeout: WAIT_MS }); // the engine's wasm compiled under the policy
      for (const screen of ['guide', 'tutorial', 'settings', 'player']) {
        await page.evaluate((s) => {
          location.hash = s;
        }, screen);
        await page.waitForFunction((s) => window.touvigation.screen() === s, screen, { timeout: WAIT_MS });
      }
      assert.deepEqual(await page.evaluate(() => window.__violations), [], 'the app itself breaks no directive');
      await context.route('https://cdn.test.invalid/**', (r) => r.fulfill({ status: 200, contentType: 'text/javascript', body: 'window.__cspThirdParty = true;' }));
      // A same-origin script is allowed (the control), but the code it makes from strings is not.
      // (page.evaluate's own code is exempt from the policy, so eval is tried from here.)
      await context.route(`${h.baseUrl}__csp_probe.js`, (r) => r.fulfill({ status: 200, contentType: 'text/javascript', body: PROBE }));

      const r = await page.evaluate(async () => {
        const loaded = (el) =>
          new Promise((resolve) => {
            el.addEventListener('load', () => resolve('loaded'));
            el.addEventListener('error', () => resolve('error'));
            setTimeout(() => resolve('timeout'), 2000);
          });
        const inline = document.createElement('script');
        inline.textContent = 'window.__cspInline = true;';
        document.head.append(inline);
        const data = document.createElement('script');
        data.src = 'data:text/javascript,window.__cspData=true';
        const dataLoad = loaded(data);
        document.head.append(data);
        const third = document.createElement('script');
        third.src = 'https://cdn.test.invalid/lib.js';
        const thirdLoad = loaded(third);
        document.head.append(third);
        const button = document.createElement('button');
        button.setAttribute('onclick', 'window.__cspHandler = true');
        document.body.append(button);
        button.click();
        button.remove();
        const probe = document.createElement('script');
        probe.src = '/__csp_probe.js';
        const probeLoad = loaded(probe);
        document.head.append(probe);
        const object = document.createElement('object');
        object.data = '/web/style.css';
        document.body.append(object);
        const base = document.createElement('base');
        base.href = 'https://evil.test.invalid/';
        document.head.prepend(base);
        const baseURI = document.baseURI;
        const scriptLoads = { data: await dataLoad, third: await thirdLoad, probe: await probeLoad };
        await new Promise((resolve) => setTimeout(resolve, 200)); // violation events are queued
        object.remove();
        base.remove();
        return {
          globals: ['__cspInline', '__cspData', '__cspThirdParty', '__cspHandler', '__cspEval', '__cspFunction', '__cspTimer'].filter((g) => window[g] !== undefined),
          probe: window.__cspProbe ?? null,
          scriptLoads,
          baseURI,
          violations: window.__violations,
        };
      });
      assert.deepEqual(r.globals, [], 'no injected code ran');
      assert.deepEqual(r.probe, { eval: 'EvalError', fn: 'EvalError' }, 'the same-origin probe ran, and eval and new Function threw');
      assert.deepEqual(r.scriptLoads, { data: 'error', third: 'error', probe: 'loaded' });
      assert.equal(new URL(r.baseURI).origin, new URL(h.baseUrl).origin, 'an injected <base> does not move relative URLs');
      const seen = (directive, blocked) => r.violations.some((v) => v.directive === directive && v.disposition === 'enforce' && (blocked === undefined || v.blocked.startsWith(blocked)));
      assert.ok(seen('script-src-elem', 'inline'), `inline script: ${JSON.stringify(r.violations)}`);
      assert.ok(seen('script-src-attr', 'inline'), `inline handler: ${JSON.stringify(r.violations)}`);
      assert.ok(seen('script-src', 'eval'), `eval: ${JSON.stringify(r.violations)}`);
      assert.ok(seen('script-src-elem', 'data'), `data: script: ${JSON.stringify(r.violations)}`);
      assert.ok(seen('script-src-elem', 'https://cdn.test.invalid'), `third-party script: ${JSON.stringify(r.violations)}`);
      assert.ok(seen('object-src'), `object: ${JSON.stringify(r.violations)}`);
      assert.ok(seen('base-uri'), `base: ${JSON.stringify(r.violations)}`);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('the LLM API key reaches neither the recording nor the console', async (t) => {
    // Settings in localStorage before the app reads them (about:blank has no storage).
    const init = ({ key, endpoint }) => {
      try {
        localStorage.setItem('touvigation.llm.enabled', 'true');
        localStorage.setItem('touvigation.llm.endpoint', endpoint);
        localStorage.setItem('touvigation.llm.model', 'test-model');
        localStorage.setItem('touvigation.llm.apiKey', key);
      } catch {
        // about:blank
      }
    };
    const { page, context, errors } = await openPage(h.browser, 'about:blank', {
      init,
      initArg: { key: KEY, endpoint: LLM_ENDPOINT },
      // The fake endpoint's 401 and 500 answers are logged by chromium as failed resources.
      allow: ['status of 401', 'status of 500'],
    });
    const consoleText = [];
    page.on('console', (m) => consoleText.push(`${m.type()}: ${m.text()} ${m.location()?.url ?? ''}`));
    page.on('pageerror', (e) => consoleText.push(`pageerror: ${e.message}\n${e.stack ?? ''}`));
    const requests = [];
    const script = ['401', '500', 'valid'];
    await context.route(`${LLM_ENDPOINT}/**`, async (route) => {
      const req = route.request();
      const cors = { 'Access-Control-Allow-Origin': '*', 'Access-Control-Allow-Headers': 'authorization, content-type', 'Access-Control-Allow-Methods': 'POST' };
      if (req.method() === 'OPTIONS') return route.fulfill({ status: 204, headers: cors });
      requests.push({ authorization: req.headers().authorization, body: req.postData() ?? '' });
      const json = (status, body) => route.fulfill({ status, contentType: 'application/json', headers: cors, body: JSON.stringify(body) });
      const step = script.shift() ?? 'valid';
      // Servers do echo keys in their errors (OpenAI's 401 names the key it got).
      if (step === '401') return json(401, { error: { message: `Incorrect API key provided: ${KEY}.`, type: 'invalid_request_error', code: 'invalid_api_key' } });
      if (step === '500') return json(500, { error: { message: `The server had an error with key ${KEY}.`, type: 'server_error', code: null } });
      return json(200, { id: 'chatcmpl-test', object: 'chat.completion', created: 0, model: 'test-model', choices: [{ index: 0, message: { role: 'assistant', content: VALID_CONTENT }, finish_reason: 'stop' }] });
    });
    try {
      await page.goto(`${h.baseUrl}?live=${LIVE_SESSION}&live_speed=4#guide`);
      await page.waitForFunction(() => window.touvigation?.live().prepared, null, { timeout: WAIT_MS });
      const before = await page.evaluate(() => ({ llm: window.touvigation.llmSettings(), source: window.touvigation.live().source }));
      assert.deepEqual(before, { llm: { enabled: true, endpoint: LLM_ENDPOINT, model: 'test-model', sendImages: false, hasKey: true, ready: true }, source: 'recording' });
      await page.click('#guide-start');
      await page.waitForFunction(() => window.touvigation.live().running, null, { timeout: WAIT_MS });
      // The recording's candidates make the engine ask from about 1 s in (4x: a quarter second).
      const start = Date.now();
      while (requests.length < 4 && Date.now() - start < WAIT_MS) await page.waitForTimeout(200);
      await page.waitForTimeout(800); // the last answers reach the engine
      assert.ok(requests.length >= 4, `LLM requests made: ${requests.length}`);
      await page.click('#guide-start'); // Stop: the recording is offered
      await page.waitForFunction(() => window.touvigation.live().recording, null, { timeout: WAIT_MS });

      const b64 = await page.evaluate(async () => {
        const url = await new Promise((resolve) => {
          const fr = new FileReader();
          fr.onload = () => resolve(fr.result);
          fr.readAsDataURL(new Blob([window.touvigation.recordingBytes()]));
        });
        return url.slice(url.indexOf(',') + 1);
      });
      const bytes = Buffer.from(b64, 'base64');
      const pageText = await page.evaluate(() => ({
        text: document.body.innerText,
        live: JSON.stringify(window.touvigation.live()),
        outputs: JSON.stringify(window.touvigation.liveOutputs()),
      }));

      // The key was used, where it belongs only.
      for (const r of requests) {
        assert.equal(r.authorization, `Bearer ${KEY}`);
        assert.ok(!r.body.includes(KEY) && !r.body.includes(KEY.slice(-12)), 'the request body does not carry the key');
      }
      // The recording holds the LLM answers (so it was exposed to the key's echo).
      const recorded = wasm.sessionInputs(new Uint8Array(bytes)).inputs.filter((i) => /^llm_/.test(i.input?.type));
      const http = recorded.filter((i) => i.input.type === 'llm_error' && i.input.kind === 'http');
      assert.ok(http.some((i) => /HTTP 401/.test(i.input.message)), `the 401 was recorded: ${JSON.stringify(recorded.map((i) => i.input))}`);
      const needles = secretNeedles(KEY);
      assert.deepEqual(leaks(bytes, needles), [], 'the recording bytes hold no form of the key');
      assert.deepEqual(leaks(Buffer.from(JSON.stringify(recorded)), needles), [], 'the recorded LLM inputs hold no form of the key');
      const logs = Buffer.from(consoleText.join('\n'));
      assert.ok(consoleText.some((t) => /status of 401/.test(t)), `the console was listened to: ${consoleText.join('\n')}`);
      assert.deepEqual(leaks(logs, needles), [], `the console holds no form of the key:\n${consoleText.join('\n')}`);
      for (const [what, text] of Object.entries(pageText)) assert.deepEqual(leaks(Buffer.from(text), needles), [], `the page's ${what}`);
      assert.deepEqual(errors, []);
      t.diagnostic(`${requests.length} LLM requests; ${recorded.length} LLM inputs in a recording of ${bytes.length} bytes; ${consoleText.length} console messages; ${needles.length} forms of the key searched`);
    } finally {
      await context.close();
    }
  });
});

// A server that echoes the key in a refusal or in the reply itself must not get it into the
// engine's input, and so into the recording.
test('a refusal or reply that echoes the key is redacted before it reaches the engine', async () => {
  const answers = [
    { role: 'assistant', content: null, refusal: `I will not use ${KEY}.` },
    { role: 'assistant', content: JSON.stringify({ label: KEY }) },
  ];
  for (const message of answers) {
    const fetch = async () => new Response(JSON.stringify({ id: 'x', object: 'chat.completion', created: 0, model: 'm', choices: [{ index: 0, message, finish_reason: 'stop' }] }), { status: 200 });
    const client = new LlmClient({ endpoint: LLM_ENDPOINT, model: 'm', apiKey: KEY, fetch });
    const input = await client.answer({ id: 1, schema_name: 'touvigation_object_v1', system: 's', prompt: 'p', views: [] }, { schema: { type: 'object' } });
    assert.ok(!JSON.stringify(input).includes(KEY), JSON.stringify(input));
  }
});
