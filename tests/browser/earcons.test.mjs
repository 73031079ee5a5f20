// web/earcons.js in chromium: with a spy AudioContext (what would be played, when, panned how)
// and with a real OfflineAudioContext rendering (loudness, length, stereo side).

import assert from 'node:assert/strict';
import { after, before, describe, test } from 'node:test';
import { openPage, startHarness, stopHarness } from './harness.mjs';

const BLANK = '/__voice-test.html';
const BLANK_HTML = `<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'self'; script-src 'self'; style-src 'self'">
<title>earcon test</title></head><body></body></html>`;

let h;
before(async () => {
  h = await startHarness();
});
after(async () => {
  await stopHarness(h);
});

async function openBlank() {
  const p = await openPage(h.browser, 'about:blank');
  await p.context.route(`${h.baseUrl}${BLANK}`, (r) => r.fulfill({ contentType: 'text/html; charset=utf-8', body: BLANK_HTML }));
  await p.page.goto(`${h.baseUrl}${BLANK}`);
  return p;
}

/**
 * In the page: `window.__make(opts)` builds Earcons on a spy AudioContext driven by
 * `window.__clock` ({ t: context seconds, ms: the module's milliseconds }); `window.__played(e)`
 * lists the oscillators as `{ f, start, stop, pan }`.
 */
async function setupSpy(page) {
  await page.evaluate(async () => {
    const m = await import('/web/earcons.js');
    window.__m = m;
    window.__clock = { t: 0, ms: 0 };
    const param = (value) => ({
      value,
      calls: [],
      setValueAtTime(v, t) {
        this.calls.push(['set', v, t]);
      },
      linearRampToValueAtTime(v, t) {
        this.calls.push(['lin', v, t]);
      },
      exponentialRampToValueAtTime(v, t) {
        this.calls.push(['exp', v, t]);
      },
    });
    const node = (extra) => ({
      connect(n) {
        this.out = n;
        return n;
      },
      ...extra,
    });
    const spyContext = () => {
      const ctx = {
        state: 'running',
        oscs: [],
        get currentTime() {
          return window.__clock.t;
        },
        destination: node({ kind: 'destination' }),
        createGain() {
          return node({ kind: 'gain', gain: param(1) });
        },
        createOscillator() {
          const o = node({
            kind: 'osc',
            type: 'sine',
            frequency: param(440),
            start(t) {
              this.startT = t;
            },
            stop(t) {
              this.stopT = t;
            },
          });
          ctx.oscs.push(o);
          return o;
        },
        createStereoPanner() {
          return node({ kind: 'panner', pan: param(0) });
        },
      };
      return ctx;
    };
    window.__make = (opts = {}) => {
      const e = new m.Earcons({ createContext: spyContext, now: () => window.__clock.ms, ...opts });
      e.unlock();
      return e;
    };
    window.__played = (e) =>
      e.ctx.oscs.map((o) => {
        const after = o.out.out; // osc -> envelope -> (panner ->) master
        return { f: o.frequency.value, start: o.startT, stop: o.stopT, pan: after.kind === 'panner' ? after.pan.value : 0, peak: Math.max(...o.out.gain.calls.map((c) => c[1])) };
      });
    window.__advance = (s) => {
      window.__clock.t += s;
      window.__clock.ms += s * 1000;
    };
  });
}

describe('earcons (web/earcons.js)', () => {
  test('stage tones are distinct, short and quiet; done rises, paused is low', async () => {
    const { page, context, errors } = await openBlank();
    try {
      await setupSpy(page);
      const r = await page.evaluate(() => {
        const e = __make();
        const out = {};
        for (const stage of ['searching', 'walking', 'reaching', 'paused', 'done', 'idle']) {
          const first = e.ctx.oscs.length;
          const played = e.stageChanged('walking', stage);
          const notes = __played(e).slice(first);
          out[stage] = { played, freqs: notes.map((n) => n.f), length_s: Math.max(...notes.map((n) => n.stop)) - Math.min(...notes.map((n) => n.start)), peak: Math.max(...notes.map((n) => n.peak)) };
          __advance(1);
        }
        return { out, volume: e.master.gain.value, unknown: e.stageChanged('idle', 'dancing') };
      });
      const sigs = Object.values(r.out).map((x) => x.freqs.join(','));
      assert.equal(new Set(sigs).size, sigs.length, `every stage sounds different: ${sigs.join(' | ')}`);
      for (const [stage, x] of Object.entries(r.out)) {
        assert.equal(x.played, true, stage);
        assert.ok(x.length_s < 0.25, `${stage} lasts ${x.length_s} s`);
        assert.ok(x.peak <= 1, `${stage} notes peak at the output gain`);
      }
      assert.ok(r.volume <= 0.25, `output gain ${r.volume}`);
      const done = r.out.done.freqs;
      assert.ok(done.every((f, i) => i === 0 || f > done[i - 1]), `done rises: ${done}`);
      assert.ok(Math.max(...r.out.paused.freqs) < 300, 'paused is a low tone');
      assert.equal(r.unknown, false);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('cues, aligned and the engine outputs (handleOutput)', async () => {
    const { page, context, errors } = await openBlank();
    try {
      await setupSpy(page);
      const r = await page.evaluate(() => {
        const e = __make();
        const names = [];
        const step = (fn) => {
          fn();
          names.push(e.history.at(-1)?.name ?? null);
          __advance(1);
        };
        step(() => e.handleOutput({ t_s: 1, output: { type: 'stage_changed', from: 'idle', to: 'searching' } }));
        step(() => e.handleOutput({ t_s: 2, output: { type: 'utterance', text: 'Stop.', language: 'en', priority: 'urgent', interrupt: true, cue: { kind: 'stop' } } }));
        step(() => e.handleOutput([{ t_s: 3, output: { type: 'utterance', text: 'You are there.', priority: 'guidance', cue: { kind: 'arrived', clock: 12 } } }]));
        step(() => e.handleOutput({ t_s: 4, output: { type: 'earcon', kind: 'aligned' } }));
        step(() => e.handleOutput({ t_s: 5, output: { type: 'earcon', kind: 'progress' } }));
        step(() => e.handleOutput({ t_s: 6, output: { type: 'earcon', kind: 'done' } }));
        const before = e.stats.played;
        e.handleOutput({ t_s: 7, output: { type: 'earcon', kind: 'fanfare' } });
        e.handleOutput({ t_s: 7, output: { type: 'utterance', text: 'Turn to 2 o’clock.', priority: 'guidance', cue: { kind: 'turn', clock: 2 } } });
        e.handleOutput({ t_s: 7, output: { type: 'warning', code: 'camera_stalled' } });
        const stop = __played(e).filter((n) => n.f === __m.BURSTS.stop[0].f);
        return { names, extra: e.stats.played - before, unknown: e.stats.unknown, stopBeeps: stop.length, stopGap: stop[1].start - stop[0].stop, aligned: Math.max(...__m.BURSTS.aligned.map((n) => n.f)) };
      });
      assert.deepEqual(r.names, ['searching', 'stop', 'arrived', 'aligned', 'progress', 'done']);
      assert.equal(r.extra, 0, 'unknown earcons, toneless cues and other outputs play nothing');
      assert.equal(r.unknown, 1);
      assert.equal(r.stopBeeps, 2, 'stop is a double low beep');
      assert.ok(r.stopGap > 0.02, 'with a gap between the beeps');
      assert.ok(r.aligned > 1000, 'aligned is a high tone');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('beacon: panned toward the bearing, lower behind, ticking faster as the target nears (bounded)', async (t) => {
    const { page, context, errors } = await openBlank();
    try {
      await setupSpy(page);
      const r = await page.evaluate(() => {
        const e = __make();
        const tick = (bearing_deg, distance_m) => {
          __advance(2);
          e.beacon({ bearing_deg, distance_m });
          return __played(e).at(-1);
        };
        const right = tick(60, 2);
        const left = tick(-90, 2);
        const ahead = tick(0, 2);
        const behind = tick(180, 2);
        const behindRight = tick(135, 2);
        // Ticks in 3 s of frames (60 per second) at each distance.
        const rate = (distance_m) => {
          const n0 = e.stats.ticks;
          for (let i = 0; i < 180; i += 1) {
            __advance(1 / 60);
            e.beacon({ bearing_deg: 10, distance_m });
          }
          return e.stats.ticks - n0;
        };
        const rates = { far: rate(8), mid: rate(3), near: rate(1), touching: rate(0.05) };
        const bad = e.beacon({ bearing_deg: NaN, distance_m: 1 });
        return { right, left, ahead, behind, behindRight, rates, bad };
      });
      t.diagnostic(`beacon ticks in 3 s: ${JSON.stringify(r.rates)}`);
      assert.ok(r.right.pan > 0.8 && r.right.pan < 0.9, `right bearing -> positive pan (${r.right.pan})`);
      assert.equal(r.left.pan, -1);
      assert.equal(r.ahead.pan, 0);
      assert.ok(Math.abs(r.behind.pan) < 1e-9);
      assert.ok(r.behindRight.pan > 0);
      assert.ok(r.behind.f < r.ahead.f && r.behindRight.f < r.ahead.f, 'lower in pitch when behind');
      assert.ok(r.rates.far < r.rates.mid && r.rates.mid < r.rates.near, `faster when nearer: ${JSON.stringify(r.rates)}`);
      assert.ok(r.rates.touching <= Math.ceil(3000 / 180) + 1, `bounded: ${r.rates.touching} ticks in 3 s`);
      assert.ok(r.rates.far >= 2, 'a far target still ticks');
      assert.equal(r.bad, false);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('rate limiting: bursts never overlap, a long wait is dropped, ticks wait for quiet; urgent speech quiets the beacon', async () => {
    const { page, context, errors } = await openBlank();
    try {
      await setupSpy(page);
      const r = await page.evaluate(() => {
        const e = __make();
        const a = e.cue('stop');
        const b = e.cue('arrived'); // waits for stop
        const c = e.stageChanged('reaching', 'done'); // would wait too long
        const tickDuringBurst = e.beacon({ bearing_deg: 0, distance_m: 1 });
        const notes = __played(e);
        const stopEnd = Math.max(...notes.filter((n) => n.f === __m.BURSTS.stop[0].f).map((n) => n.stop));
        const arrivedStart = Math.min(...notes.filter((n) => __m.BURSTS.arrived.some((x) => x.f === n.f)).map((n) => n.start));
        __advance(2);
        e.handleOutput({ t_s: 9, output: { type: 'utterance', text: 'Stop!', priority: 'urgent', interrupt: true } });
        __advance(1);
        const tickWhileUrgent = e.beacon({ bearing_deg: 0, distance_m: 1 });
        __advance(2.5);
        const tickAfter = e.beacon({ bearing_deg: 0, distance_m: 1 });
        return { a, b, c, tickDuringBurst, stopEnd, arrivedStart, stats: e.stats, tickWhileUrgent, tickAfter };
      });
      assert.deepEqual([r.a, r.b, r.c], [true, true, false]);
      assert.ok(r.arrivedStart >= r.stopEnd, `the second burst starts after the first ends (${r.arrivedStart} >= ${r.stopEnd})`);
      assert.equal(r.stats.deferred, 1);
      assert.equal(r.stats.dropped, 1);
      assert.equal(r.tickDuringBurst, false);
      assert.equal(r.tickWhileUrgent, false);
      assert.equal(r.tickAfter, true);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('disabled is silent; nothing sounds (or is created) before a gesture, which creates the real context', async () => {
    const { page, context, errors } = await openBlank();
    try {
      await setupSpy(page);
      const r = await page.evaluate(() => {
        const e = __make({ enabled: false });
        const played = [e.stageChanged('idle', 'searching'), e.cue('stop'), e.aligned(), e.beacon({ bearing_deg: 0, distance_m: 1 })];
        e.handleOutput({ output: { type: 'earcon', kind: 'done' } });
        const silent = e.ctx.oscs.length;
        e.setEnabled(true);
        return { played, silent, again: e.aligned() };
      });
      assert.deepEqual(r, { played: [false, false, false, false], silent: 0, again: true });
      await page.evaluate(() => {
        window.__real = new __m.Earcons();
        window.__before = [__real.ready, __real.aligned()];
      });
      assert.deepEqual(await page.evaluate(() => window.__before), [false, false]);
      await page.mouse.click(10, 10);
      const real = await page.evaluate(async () => {
        await new Promise((res) => setTimeout(res, 100));
        return { ready: __real.ready, state: __real.ctx.state, played: __real.aligned(), locked: __real.stats.locked };
      });
      assert.equal(real.ready, true, 'the first click created the AudioContext');
      assert.equal(real.played, true);
      assert.equal(real.locked, 1);
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });

  test('rendered (OfflineAudioContext): under 250 ms, peak <= 0.25, the beacon on the right side', async () => {
    const { page, context, errors } = await openBlank();
    try {
      const r = await page.evaluate(async () => {
        const { Earcons, BURSTS } = await import('/web/earcons.js');
        const rate = 44100;
        const render = async (play) => {
          const ctx = new OfflineAudioContext(2, rate * 0.6, rate);
          const e = new Earcons({ createContext: () => ctx, volume: 1 }); // asks for more than allowed
          e.unlock();
          play(e);
          const buf = await ctx.startRendering();
          const [l, rr] = [buf.getChannelData(0), buf.getChannelData(1)];
          let peak = 0;
          let first = -1;
          let last = -1;
          let el = 0;
          let er = 0;
          for (let i = 0; i < l.length; i += 1) {
            const a = Math.max(Math.abs(l[i]), Math.abs(rr[i]));
            peak = Math.max(peak, a);
            if (a > 1e-3) {
              if (first < 0) first = i;
              last = i;
            }
            el += l[i] * l[i];
            er += rr[i] * rr[i];
          }
          return { peak, length_s: (last - first) / rate, left: el, right: er };
        };
        const out = {};
        for (const name of Object.keys(BURSTS)) out[name] = await render((e) => e.play(name));
        out.beaconRight = await render((e) => e.beacon({ bearing_deg: 70, distance_m: 1 }));
        out.beaconLeft = await render((e) => e.beacon({ bearing_deg: -70, distance_m: 1 }));
        return out;
      });
      for (const [name, x] of Object.entries(r)) {
        assert.ok(x.peak > 0.01, `${name} is audible`);
        assert.ok(x.peak <= 0.25 + 1e-6, `${name} peaks at ${x.peak.toFixed(3)}`);
        assert.ok(x.length_s < 0.25, `${name} lasts ${x.length_s.toFixed(3)} s`);
      }
      assert.ok(r.beaconRight.right > 10 * r.beaconRight.left, 'a target on the right ticks in the right ear');
      assert.ok(r.beaconLeft.left > 10 * r.beaconLeft.right, 'and on the left in the left ear');
      assert.deepEqual(errors, []);
    } finally {
      await context.close();
    }
  });
});
