// A fake native iOS host for the browser tests (docs/bridge.md). `installFakeIosHost` is an
// init script (`openPage(browser, url, { init: installFakeIosHost, initArg })`): it runs in the
// page before the page's own scripts, so it must be self-contained (Playwright sends its source).
// It installs `window.webkit.messageHandlers.touvigation`, records every page → native message
// and answers the page's hello. In `play` mode it then plays a recorded session through the
// protocol, the way the Swift host would send live sensor data; in `scripted` mode the test sends
// messages itself through `window.__fakeIosHost.send`.
//
// Chromium cannot fetch a custom scheme, so depth URLs point at `/__fake_depth/...` on the test
// server, answered by the test through `page.route` (`routeFakeDepth` below): `play/<i>/<format>`
// is input `i` of the played session, other names are what the test registered.

/**
 * @param {object} [options]
 * @param {'play'|'scripted'} [options.mode] `play`: play `sessionUrl` once the page starts the session
 * @param {string} [options.sessionUrl] the recording to play (same origin)
 * @param {number} [options.protocol_version] what the fake host says in its hello (1)
 * @param {boolean} [options.answerHello] false: never answer (the page's timeout)
 * @param {number} [options.host_time_base_s] host clock at the hello (session time 0)
 * @param {'url'|'base64'|'alternate'} [options.depth] how depth frames are sent
 * @param {'float32'|'uint16_mm'|'alternate'} [options.format] depth format (uint16 only where lossless)
 */
export function installFakeIosHost(options) {
  const opt = {
    mode: 'scripted',
    sessionUrl: null,
    pkgUrl: '/pkg/touvigation.js',
    depthUrlBase: '/__fake_depth/',
    protocol_version: 1,
    answerHello: true,
    host_time_base_s: 0,
    depth: 'url',
    format: 'float32',
    ...(options || {}),
  };
  const posted = [];
  let resolveDone;
  const host = {
    options: opt,
    posted,
    sent: 0,
    undelivered: 0,
    threw: [],
    plan: { url: 0, base64: 0, float32: 0, uint16_mm: 0, lossy: 0 },
    playError: null,
    done: new Promise((resolve) => {
      resolveDone = resolve;
    }),
    /** Deliver one message now, as `evaluateJavaScript("window.touvigationBridge.receive(...)")` does. */
    send(msg) {
      const bridge = window.touvigationBridge;
      if (!bridge || typeof bridge.receive !== 'function') {
        host.undelivered += 1;
        return false;
      }
      host.sent += 1;
      try {
        bridge.receive(msg);
      } catch (e) {
        // The bridge promises never to throw into the host: a throw here fails the test.
        host.threw.push(String(e && e.stack ? e.stack : e));
      }
      return true;
    },
    /** Deliver messages one task apart (each evaluateJavaScript call is its own task). */
    async sendAll(list) {
      for (const m of list) {
        await nextTask();
        host.send(m);
      }
    },
    /** The messages of one type the page posted. */
    postedOf(type) {
      return posted.filter((m) => m.type === type);
    },
  };

  function nextTask() {
    return new Promise((resolve) => {
      const ch = new MessageChannel();
      ch.port1.onmessage = () => resolve();
      ch.port2.postMessage(0);
    });
  }

  function hello() {
    return {
      type: 'hello',
      protocol_version: opt.protocol_version,
      host: 'fake-ios-host',
      host_version: 'test',
      host_time_s: opt.host_time_base_s,
      capabilities: { depth_url: true, base64: true, detector: true, hand_pose: true, pedometer: true, speech_recognition: true, speech_synthesis: true, haptics: true },
    };
  }

  const handler = {
    postMessage(body) {
      // WebKit hands the native side a copy of JSON-like values, never the page's objects.
      const copy = JSON.parse(JSON.stringify(body));
      posted.push(copy);
      if (copy.type === 'hello' && opt.answerHello) setTimeout(() => host.send(hello()), 0);
      if (copy.type === 'session' && copy.action === 'start' && opt.mode === 'play' && !host.playing) {
        host.playing = play().then(
          () => resolveDone(),
          (e) => {
            host.playError = String(e && e.stack ? e.stack : e);
            resolveDone();
          },
        );
      }
    },
  };
  Object.defineProperty(window, 'webkit', { value: { messageHandlers: { touvigation: handler } }, configurable: true });
  window.__fakeIosHost = host;

  function base64(bytes) {
    let binary = '';
    for (let i = 0; i < bytes.length; i += 0x8000) binary += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return btoa(binary);
  }

  // Whole millimetres carry these metres exactly (the engine reads `mm as f32 / 1000`).
  function losslessMillimetres(depth_m) {
    for (let i = 0; i < depth_m.length; i++) {
      const d = depth_m[i];
      const mm = Math.round(d * 1000);
      if (!(mm >= 0 && mm <= 65535) || Math.fround(mm / 1000) !== d) return false;
    }
    return true;
  }

  async function frameMessage(index, seq, t, input, depth_m, confidence, nthDepth) {
    const msg = {
      type: 'frame',
      seq,
      host_time_s: t,
      timestamp_s: input.timestamp_s,
      world_from_camera: input.world_from_camera,
      intrinsics: input.intrinsics,
      tracking: input.tracking,
    };
    if (!depth_m || depth_m.length === 0) return msg;
    const transport = opt.depth === 'alternate' ? (nthDepth % 2 === 0 ? 'url' : 'base64') : opt.depth;
    let format = opt.format === 'alternate' ? ((nthDepth >> 1) % 2 === 0 ? 'float32' : 'uint16_mm') : opt.format;
    if (format === 'uint16_mm' && !losslessMillimetres(depth_m)) {
      host.plan.lossy += 1;
      format = 'float32';
    }
    host.plan[transport] += 1;
    host.plan[format] += 1;
    const size = input.depth_size;
    const hasConfidence = Boolean(confidence && confidence.length > 0);
    const url = `${opt.depthUrlBase}play/${index}/${format}`;
    msg.depth = { width_px: size.width_px, height_px: size.height_px, format };
    if (transport === 'url') {
      msg.depth.url = url;
      msg.depth.confidence = hasConfidence;
    } else {
      // The fake's stand-in for native memory: the same bytes the URL would serve, inline.
      const bytes = new Uint8Array(await (await fetch(url)).arrayBuffer());
      const depthBytes = size.width_px * size.height_px * (format === 'float32' ? 4 : 2);
      msg.depth.depth_base64 = base64(bytes.subarray(0, depthBytes));
      if (hasConfidence) msg.depth.confidence_base64 = base64(bytes.subarray(depthBytes));
    }
    return msg;
  }

  async function play() {
    const mod = await import(opt.pkgUrl);
    await mod.default();
    const bytes = new Uint8Array(await (await fetch(opt.sessionUrl)).arrayBuffer());
    const { inputs } = mod.sessionInputs(bytes);
    const base = opt.host_time_base_s;
    let seq = 0;
    let nthDepth = 0;
    for (let i = 0; i < inputs.length; i++) {
      const { t_s, input, depth_m, confidence } = inputs[i];
      const t = base + t_s;
      let msg;
      if (input.type === 'frame') {
        msg = await frameMessage(i, seq++, t, input, depth_m, confidence, nthDepth);
        if (msg.depth) nthDepth += 1;
      } else if (input.type === 'detections') {
        msg = { type: 'detections', host_time_s: t, frame_timestamp_s: input.frame_timestamp_s, items: input.items };
      } else if (input.type === 'hand_pose') {
        msg = { type: 'hand_pose', host_time_s: t, ...input };
      } else if (input.type === 'steps') {
        msg = { type: 'steps', host_time_s: t, cumulative: input.cumulative };
      } else if (input.type === 'user_command' && input.source === 'voice') {
        const language = /[\u3400-\u9fff]/.test(input.text) ? 'zh' : 'en';
        // What SFSpeechRecognizer streams: a partial first, then the final result.
        await nextTask();
        host.send({ type: 'speech_result', host_time_s: t, text: input.text.split(' ')[0], final: false, language });
        msg = { type: 'speech_result', host_time_s: t, text: input.text, final: true, language };
      } else {
        msg = { type: 'input', host_time_s: t, input };
      }
      await nextTask();
      host.send(msg);
    }
    await nextTask();
    host.send({ type: 'session_state', state: 'stopped', reason: 'ended' });
  }
}

// ---------------------------------------------------------------------------------------------
// Node side: the depth payloads behind the fake host's URLs.

/** A depth payload (docs/bridge.md "Payload layout"): depth (LE float32 m or uint16 mm), then confidence. */
export function depthPayload(depth_m, confidence, format) {
  const pixels = depth_m.length;
  const conf = confidence && confidence.length > 0 ? confidence : null;
  const bpp = format === 'float32' ? 4 : 2;
  const out = Buffer.alloc(pixels * bpp + (conf ? pixels : 0));
  for (let i = 0; i < pixels; i++) {
    if (format === 'float32') out.writeFloatLE(depth_m[i], i * 4);
    else out.writeUInt16LE(Number.isFinite(depth_m[i]) ? Math.round(depth_m[i] * 1000) : 0, i * 2);
  }
  if (conf) out.set(conf, pixels * bpp);
  return out;
}

/**
 * Answer `/__fake_depth/...` on `page`: `play/<i>/<format>` from `inputs` (a `sessionInputs`
 * list), other names from `scripted` (`name -> Buffer | { status, body } | { hang: true }`).
 * Returns `release()`, which aborts requests left hanging.
 */
export async function routeFakeDepth(page, { inputs = null, scripted = new Map() } = {}) {
  const hanging = [];
  const served = [];
  await page.route('**/__fake_depth/**', async (route) => {
    const name = decodeURIComponent(new URL(route.request().url()).pathname.replace(/^\/__fake_depth\//, ''));
    served.push(name);
    const play = name.match(/^play\/(\d+)\/(float32|uint16_mm)$/);
    const entry = play ? inputs?.[Number(play[1])] : null;
    if (entry?.depth_m) {
      await route.fulfill({ status: 200, contentType: 'application/octet-stream', body: depthPayload(entry.depth_m, entry.confidence, play[2]) });
      return;
    }
    const s = scripted.get(name);
    if (s?.hang) {
      hanging.push(route);
      return;
    }
    if (Buffer.isBuffer(s)) await route.fulfill({ status: 200, contentType: 'application/octet-stream', body: s });
    else if (s) await route.fulfill({ status: s.status, contentType: 'application/octet-stream', body: s.body ?? '' });
    else await route.fulfill({ status: 404, contentType: 'text/plain', body: 'no such depth frame' });
  });
  return {
    served,
    release: async () => {
      for (const r of hanging.splice(0)) await r.abort().catch(() => {});
    },
  };
}
