// The Android Chrome WebXR adapter (web/webxr.js), run by `node --test tests/browser/webxr.test.mjs`.
//
// Two halves. In Node: the pure conversions (intrinsics from a projection matrix against an
// independent projection, pose and tracking, depth resampling for luminance-alpha,
// unsigned-short and float32 buffers with identity, rotated (portrait phone) and cropping
// transforms, holes, bad buffers, a fuzz run) and the start-up failures with fake navigators.
// In chromium (playwright-core, scripts/serve.mjs): iwer's WebXR runtime with an emulated ARCore
// phone and a synthetic room (tests/browser/iwer-setup.js) feeding a real LiveSession on the wasm
// engine: support detection, a 1 m walk with a 90 degree turn (poses, timestamps, intrinsics,
// depth against the room, the engine's own points and floor), luminance-alpha depth in a rotated
// portrait buffer, a phone without depth, tracking lost and limited, visibility (paused), the
// detector hook, and the session ending (by the system and by stop()).
//
// What iwer does not emulate, and how it is covered: iwer has no depth of its own (it asks a
// Synthetic Environment Module, @iwer/sem, not installed), so iwer-setup.js supplies a ray-cast
// room; iwer's depth is always float32 with an identity normDepthBufferFromNormView, so
// luminance-alpha and the rotated buffer are patched in (and resampleDepth is tested directly);
// iwer never reports emulatedPosition or a lost pose, so getViewerPose is wrapped; dom-overlay,
// camera-access, permission prompts and user activation are not emulated at all.

import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import {
  cameraFrameJson,
  depthOutputSize,
  intrinsicsFromProjection,
  MAX_DEPTH_PIXELS,
  MESSAGES,
  OPTIONAL_FEATURES,
  poseFromTransform,
  REQUIRED_FEATURES,
  resampleDepth,
  trackingOf,
  WebXrSource,
  webxrSupport,
} from '../../web/webxr.js';
import { openPage, startHarness, stopHarness } from './harness.mjs';

// ------------------------------------------------------------------------------------------
// Node: pure functions

/** A projection matrix (column-major, OpenGL) for given pinhole intrinsics, built from first principles. */
function projectionFor({ fx, fy, cx, cy, width_px: w, height_px: h }, near = 0.1, far = 100) {
  const p = new Float32Array(16);
  p[0] = (2 * fx) / w;
  p[5] = (2 * fy) / h;
  p[8] = 1 - (2 * cx) / w; // x_ndc = P0 X/d - P8
  p[9] = (2 * cy) / h - 1; // y_ndc = P5 Y/d - P9, with v counted from the top
  p[10] = -(far + near) / (far - near);
  p[11] = -1;
  p[14] = (-2 * far * near) / (far - near);
  return p;
}

/** Pixel (u, v from the top-left) of a camera-space point through projection P and a w x h viewport, the GL way. */
function projectGl(P, [X, Y, Z], w, h) {
  const clip = [0, 1, 3].map((r) => P[r] * X + P[4 + r] * Y + P[8 + r] * Z + P[12 + r]);
  const ndc_x = clip[0] / clip[2];
  const ndc_y = clip[1] / clip[2];
  return [((ndc_x + 1) / 2) * w, ((1 - ndc_y) / 2) * h];
}

function u16Bytes(values) {
  const bytes = new Uint8Array(values.length * 2);
  values.forEach((v, i) => {
    bytes[2 * i] = v & 0xff; // luminance: low byte
    bytes[2 * i + 1] = v >> 8; // alpha: high byte
  });
  return bytes.buffer;
}

/** The column-major matrix of a rotation about z by `deg` then a translation. */
function zRotation(deg, tx = 0, ty = 0, scale = 1) {
  const c = Math.cos((deg * Math.PI) / 180) * scale;
  const s = Math.sin((deg * Math.PI) / 180) * scale;
  return [c, s, 0, 0, -s, c, 0, 0, 0, 0, 1, 0, tx, ty, 0, 1];
}

describe('pure conversions', () => {
  test('features and depth request are the documented ones', () => {
    assert.deepEqual([...REQUIRED_FEATURES], ['local-floor']);
    assert.deepEqual([...OPTIONAL_FEATURES], ['depth-sensing', 'hit-test', 'dom-overlay', 'camera-access']);
  });

  test('intrinsics from the projection matrix reproject points where GL draws them (v grows down)', () => {
    const k = { fx: 1450.5, fy: 1452.25, cx: 700.25, cy: 1010.75, width_px: 1440, height_px: 2000 };
    const P = projectionFor(k);
    const got = intrinsicsFromProjection(P, 1440, 2000);
    for (const key of Object.keys(k)) assert.ok(Math.abs(got[key] - k[key]) < 1e-2, `${key}: ${got[key]} vs ${k[key]}`);
    // A point up and to the right of the optical axis lands right of and above (smaller v than) the principal point.
    for (const p of [[0.3, 0.4, -2], [-0.5, -0.2, -1.5], [0, 0, -3]]) {
      const [u_gl, v_gl] = projectGl(P, p, 1440, 2000);
      const d = -p[2];
      const u = got.cx + (got.fx * p[0]) / d;
      const v = got.cy - (got.fy * p[1]) / d;
      assert.ok(Math.abs(u - u_gl) < 1e-2 && Math.abs(v - v_gl) < 1e-2, `(${u}, ${v}) vs GL (${u_gl}, ${v_gl})`);
    }
  });

  test('pose from a view transform keeps the axes and normalises the quaternion; tracking', () => {
    const pose = poseFromTransform({ position: { x: 1, y: 1.4, z: -2, w: 1 }, orientation: { x: 0, y: 0.7072, z: 0, w: 0.7072 } });
    assert.deepEqual(pose.position_m, [1, 1.4, -2]);
    assert.ok(Math.abs(Math.hypot(...pose.orientation_xyzw) - 1) < 1e-12);
    assert.ok(Math.abs(pose.orientation_xyzw[1] - Math.SQRT1_2) < 1e-9);
    assert.equal(poseFromTransform({ position: { x: NaN, y: 0, z: 0 }, orientation: { x: 0, y: 0, z: 0, w: 1 } }), null);
    assert.equal(poseFromTransform({ position: { x: 0, y: 0, z: 0 }, orientation: { x: 0, y: 0, z: 0, w: 0 } }), null);
    assert.equal(trackingOf(null), 'not_available');
    assert.equal(trackingOf({ emulatedPosition: true }), 'limited');
    assert.equal(trackingOf({ emulatedPosition: false }), 'normal');
    assert.deepEqual(Object.keys(cameraFrameJson({ timestamp_s: 1, world_from_camera: pose, intrinsics: {}, tracking: 'normal' })), [
      'timestamp_s',
      'world_from_camera',
      'intrinsics',
      'tracking',
    ]);
  });

  test('resampleDepth: float32, identity: the buffer itself, holes as 0', () => {
    const values = [1, 2, 3, 4, 0, NaN, -1, Infinity, 9, 10, 11, 12];
    const out = resampleDepth({ width: 4, height: 3, data: new Float32Array(values).buffer, rawValueToMeters: 1, format: 'float32' }, 4, 3);
    assert.deepEqual(Array.from(out), [1, 2, 3, 4, 0, 0, 0, 0, 9, 10, 11, 12]);
  });

  test('resampleDepth: luminance-alpha and unsigned-short are 16-bit values, little-endian, times rawValueToMeters', () => {
    const mm = [1000, 2000, 65535, 0, 258, 1];
    for (const format of ['luminance-alpha', 'unsigned-short']) {
      const out = resampleDepth({ width: 3, height: 2, data: u16Bytes(mm), rawValueToMeters: 0.001, format }, 3, 2);
      const want = [1, 2, 65.535, 0, 0.258, 0.001];
      out.forEach((v, i) => assert.ok(Math.abs(v - want[i]) < 1e-6 * Math.max(1, want[i]), `${format} [${i}]: ${v} vs ${want[i]}`));
    }
    // A typed-array view that does not start at its buffer's beginning is read from its own offset.
    const padded = new Uint8Array(2 + 12);
    padded.set(new Uint8Array(u16Bytes(mm)), 2);
    const out = resampleDepth({ width: 3, height: 2, data: padded.subarray(2), rawValueToMeters: 0.001, format: 'luminance-alpha' }, 3, 2);
    assert.ok(Math.abs(out[0] - 1) < 1e-6 && Math.abs(out[4] - 0.258) < 1e-6);
  });

  test('resampleDepth: a 90 degree rotated buffer (portrait phone, landscape sensor) comes back view-aligned', () => {
    // The view is 4 wide, 6 tall; the sensor buffer is 6 wide, 4 tall: buffer (x, y) = (v, 1 - u).
    const W = 4;
    const H = 6;
    const view = Array.from({ length: W * H }, (_, i) => 100 + i); // distinct mm per view pixel
    const buffer = new Array(W * H);
    for (let br = 0; br < W; br++) {
      for (let bc = 0; bc < H; bc++) {
        const v = (bc + 0.5) / H;
        const u = 1 - (br + 0.5) / W;
        buffer[br * H + bc] = view[Math.floor(v * H) * W + Math.floor(u * W)];
      }
    }
    const matrix = zRotation(-90, 0, 1);
    const out = resampleDepth({ width: H, height: W, data: u16Bytes(buffer), rawValueToMeters: 0.001, normDepthBufferFromNormView: { matrix }, format: 'luminance-alpha' }, W, H);
    out.forEach((v, i) => assert.ok(Math.abs(v - view[i] / 1000) < 1e-6, `pixel ${i}: ${v} vs ${view[i] / 1000}`));
    // The wrong way round (the inverse rotation) would not match: the check above is not vacuous.
    const wrong = resampleDepth({ width: H, height: W, data: u16Bytes(buffer), rawValueToMeters: 0.001, normDepthBufferFromNormView: zRotation(90, 1, 0), format: 'luminance-alpha' }, W, H);
    assert.ok(Array.from(wrong).some((v, i) => Math.abs(v - view[i] / 1000) > 1e-6));
    // The output size for such a buffer is portrait, like the view.
    assert.deepEqual(depthOutputSize(160, 90, { matrix }, 1080, 1920), { width_px: 90, height_px: 160 });
  });

  test('resampleDepth: a scaling (cropping) transform, which a rigid transform could not say, is applied', () => {
    // The view sees the middle half of an 8-wide buffer: x' = 0.5 u + 0.25.
    const buffer = Float32Array.from({ length: 8 }, (_, i) => i + 1);
    const matrix = [0.5, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.25, 0, 0, 1];
    const out = resampleDepth({ width: 8, height: 1, data: buffer.buffer, rawValueToMeters: 1, normDepthBufferFromNormView: matrix, format: 'float32' }, 4, 1);
    assert.deepEqual(Array.from(out), [3, 4, 5, 6]);
  });

  test('depthOutputSize: the buffer size when view-aligned, the view aspect otherwise, at most MAX_DEPTH_PIXELS', () => {
    assert.deepEqual(depthOutputSize(160, 120, null, 640, 480), { width_px: 160, height_px: 120 });
    const big = depthOutputSize(1024, 768, null, 1024, 768);
    assert.ok(big.width_px * big.height_px <= MAX_DEPTH_PIXELS * 1.01 && Math.abs(big.width_px / big.height_px - 4 / 3) < 0.02);
  });

  test('resampleDepth rejects what it cannot read, with a reason', () => {
    const base = { width: 2, height: 2, data: new Float32Array(4).buffer, rawValueToMeters: 1, format: 'float32' };
    assert.throws(() => resampleDepth({ ...base, data: new Float32Array(3).buffer }, 2, 2), /needs 16/);
    assert.throws(() => resampleDepth({ ...base, format: 'rgba8' }, 2, 2), /unknown depth data format/);
    assert.throws(() => resampleDepth({ ...base, width: 0 }, 2, 2), /positive whole size/);
    assert.throws(() => resampleDepth(base, 2.5, 2), /positive whole size/);
    assert.throws(() => resampleDepth({ ...base, rawValueToMeters: NaN }, 2, 2), /rawValueToMeters/);
    assert.throws(() => resampleDepth({ ...base, normDepthBufferFromNormView: [1, 0, 0] }, 2, 2), /4x4/);
  });

  test('resampleDepth fuzz: any transform gives finite depths drawn from the buffer, never a throw', () => {
    let seed = 12345;
    const rand = () => {
      seed = (seed * 1103515245 + 12345) % 2147483648;
      return seed / 2147483648;
    };
    for (let run = 0; run < 300; run++) {
      const width = 1 + Math.floor(rand() * 20);
      const height = 1 + Math.floor(rand() * 20);
      const format = ['float32', 'luminance-alpha', 'unsigned-short'][run % 3];
      const count = width * height;
      const raw = Array.from({ length: count }, () => Math.floor(rand() * 9000));
      const data = format === 'float32' ? new Float32Array(raw.map((v) => (rand() < 0.1 ? NaN : v / 1000))).buffer : u16Bytes(raw);
      const scale = rand() < 0.1 ? 1e9 : 0.2 + rand() * 3;
      const tx = rand() < 0.05 ? NaN : rand() * 4 - 2;
      const matrix = zRotation(rand() * 360, tx, rand() * 4 - 2, scale);
      const out_w = 1 + Math.floor(rand() * 30);
      const out_h = 1 + Math.floor(rand() * 30);
      const rawValueToMeters = format === 'float32' ? 1 : 0.001;
      const allowed = new Set([0, ...(format === 'float32' ? Array.from(new Float32Array(data)) : raw.map((v) => Math.fround(v * 0.001)))]);
      const out = resampleDepth({ width, height, data, rawValueToMeters, normDepthBufferFromNormView: matrix, format }, out_w, out_h);
      assert.equal(out.length, out_w * out_h);
      for (const v of out) {
        assert.ok(Number.isFinite(v) && v >= 0, `run ${run}: ${v}`);
        assert.ok(allowed.has(v) || allowed.has(Math.fround(v)), `run ${run}: ${v} is not a buffer value`);
      }
    }
  });
});

// ------------------------------------------------------------------------------------------
// Node: support and start-up failures with fake navigators

function recordingSource(nav, extra = {}) {
  const states = [];
  const errors = [];
  const frames = [];
  const sink = { frame: (...a) => frames.push(a), input: () => {} };
  const src = new WebXrSource({ session: sink, nav, onState: (s) => states.push(s), onError: (m, info) => errors.push(info.fatal ? m : `not fatal: ${m}`), win: {}, ...extra });
  return { src, states, errors, frames };
}

function domException(name, message) {
  const e = new Error(message);
  e.name = name;
  return e;
}

describe('support and start-up failures (fake navigators)', () => {
  test('webxrSupport: no WebXR, insecure page, no AR, a throwing check, AR available', async () => {
    assert.deepEqual(await webxrSupport({}, { secureContext: true }), { immersiveAr: false, reason: MESSAGES.noWebXr });
    assert.deepEqual(await webxrSupport(undefined, { secureContext: true }), { immersiveAr: false, reason: MESSAGES.noWebXr });
    const yes = { xr: { isSessionSupported: async (mode) => mode === 'immersive-ar' } };
    assert.deepEqual(await webxrSupport(yes, { secureContext: false }), { immersiveAr: false, reason: MESSAGES.insecure });
    assert.deepEqual(await webxrSupport({ xr: { isSessionSupported: async () => false } }, { secureContext: true }), {
      immersiveAr: false,
      reason: MESSAGES.noImmersiveAr,
    });
    const blocked = await webxrSupport({ xr: { isSessionSupported: async () => Promise.reject(domException('SecurityError', 'blocked by permissions policy')) } }, { secureContext: true });
    assert.equal(blocked.immersiveAr, false);
    assert.match(blocked.reason, /could not say whether AR works here \(blocked by permissions policy\)/);
    assert.deepEqual(await webxrSupport(yes, { secureContext: true }), { immersiveAr: true, reason: MESSAGES.supported });
  });

  test('start(): each refusal is one plain sentence to onError, the state ends, nothing throws', async () => {
    const cases = [
      [domException('NotSupportedError', 'no'), MESSAGES.notSupported],
      [domException('SecurityError', 'no activation'), MESSAGES.notAllowed],
      [domException('NotAllowedError', 'denied'), MESSAGES.notAllowed],
      [domException('InvalidStateError', 'busy'), MESSAGES.otherSession],
      [new Error('the GPU process crashed.'), 'AR could not start: the GPU process crashed.'],
    ];
    for (const [error, message] of cases) {
      const r = recordingSource({ xr: { requestSession: async () => Promise.reject(error) } });
      assert.equal(await r.src.start(), false);
      assert.deepEqual(r.errors, [message]);
      assert.deepEqual(r.states.map((s) => s.state), ['starting', 'ended']);
      assert.equal(r.states.at(-1).message, MESSAGES.didNotStart);
    }
    const none = recordingSource({});
    assert.equal(await none.src.start(), false);
    assert.deepEqual(none.errors, [MESSAGES.noWebXr]);
  });

  test('start(): the request asks for the documented features; no local-floor ends the session with a reason', async () => {
    let init = null;
    let ended = 0;
    const listeners = {};
    const session = {
      addEventListener: (type, fn) => (listeners[type] = fn),
      removeEventListener: () => {},
      requestReferenceSpace: async () => Promise.reject(domException('NotSupportedError', 'no floor')),
      end: async () => {
        ended += 1;
        listeners.end?.();
      },
    };
    const overlayRoot = { id: 'overlay' };
    const r = recordingSource(
      {
        xr: {
          requestSession: async (mode, i) => {
            assert.equal(mode, 'immersive-ar');
            init = i;
            return session;
          },
        },
      },
      { overlayRoot },
    );
    assert.equal(await r.src.start(), false);
    assert.deepEqual(init.requiredFeatures, ['local-floor']);
    assert.deepEqual(init.optionalFeatures, ['depth-sensing', 'hit-test', 'dom-overlay', 'camera-access']);
    assert.deepEqual(init.depthSensing, { usagePreference: ['cpu-optimized'], dataFormatPreference: ['luminance-alpha', 'float32'] });
    assert.equal(init.domOverlay.root, overlayRoot);
    assert.deepEqual(r.errors, [MESSAGES.noFloorSpace]);
    assert.equal(ended, 1);
    assert.equal(r.states.at(-1).state, 'ended');
    // Without an overlay root, dom-overlay is not asked for.
    const bare = recordingSource({ xr: { requestSession: async (mode, i) => ((init = i), session) } });
    await bare.src.start();
    assert.deepEqual(init.optionalFeatures, ['depth-sensing', 'hit-test', 'camera-access']);
    assert.equal(init.domOverlay, undefined);
  });
});

/** A minimal fake immersive-ar session, window and WebGL: enough for start() and hand-fed frames. */
function fakeXr({ delay_ms = 0 } = {}) {
  const listeners = {};
  const session = {
    ended: 0,
    rafs: 0,
    enabledFeatures: ['local-floor', 'viewer', 'local'],
    addEventListener: (type, fn) => (listeners[type] = fn),
    removeEventListener: (type) => delete listeners[type],
    requestReferenceSpace: async (type) => ({ type }),
    updateRenderState: () => {},
    requestAnimationFrame: () => ++session.rafs,
    end: async () => {
      session.ended += 1;
      listeners.end?.();
    },
  };
  const gl = { FRAMEBUFFER: 1, COLOR_BUFFER_BIT: 2, drawingBufferWidth: 640, drawingBufferHeight: 480, bindFramebuffer() {}, clearColor() {}, clear() {} };
  const win = {
    document: { createElement: () => ({ getContext: () => gl }), addEventListener() {}, removeEventListener() {} },
    XRWebGLLayer: class {
      getViewport() {
        return { x: 0, y: 0, width: 640, height: 480 };
      }
    },
  };
  const nav = { xr: { requestSession: () => new Promise((resolve) => setTimeout(() => resolve(session), delay_ms)) } };
  const projectionMatrix = projectionFor({ fx: 500, fy: 500, cx: 320, cy: 240, width_px: 640, height_px: 480 });
  const frameAt = (time_ms, { pose = true, emulated = false } = {}) => ({
    predictedDisplayTime: time_ms,
    getViewerPose: () =>
      pose
        ? { emulatedPosition: emulated, views: [{ projectionMatrix, transform: { position: { x: 1, y: 1.2, z: 0 }, orientation: { x: 0, y: 0, z: 0, w: 1 } } }] }
        : null,
  });
  return { session, win, nav, frameAt };
}

describe('frame loop with a fake session (node)', () => {
  test('stop() while the session is still being requested ends it as soon as it arrives', async () => {
    const x = fakeXr({ delay_ms: 20 });
    const r = recordingSource(x.nav, { win: x.win });
    const starting = r.src.start();
    await r.src.stop();
    assert.equal(await starting, false);
    assert.equal(x.session.ended, 1);
    assert.deepEqual(r.states.map((s) => [s.state, s.message]).at(-1), ['ended', MESSAGES.stopped]);
    assert.deepEqual(r.errors, []);
  });

  test('repeated times are dropped, a lost pose repeats the last one as not_available, limited is emulatedPosition', async () => {
    const x = fakeXr();
    const r = recordingSource(x.nav, { win: x.win });
    assert.equal(await r.src.start(), true);
    r.src.onXrFrame(0, x.frameAt(1000, { pose: false })); // no pose yet: nothing to say
    r.src.onXrFrame(0, x.frameAt(1016));
    r.src.onXrFrame(0, x.frameAt(1016)); // repeated time
    r.src.onXrFrame(0, x.frameAt(1010)); // earlier time
    r.src.onXrFrame(0, x.frameAt(1033, { pose: false }));
    r.src.onXrFrame(0, x.frameAt(1050, { emulated: true }));
    assert.deepEqual(r.frames.map(([t_s, json]) => [Math.round(t_s * 1000), json.timestamp_s, json.tracking]), [
      [0, 1.016, 'normal'],
      [17, 1.033, 'not_available'],
      [34, 1.05, 'limited'],
    ]);
    assert.deepEqual(r.frames[1][1].world_from_camera, r.frames[0][1].world_from_camera);
    const k = r.frames[0][1].intrinsics;
    assert.deepEqual(Object.values(k).map((v) => Math.round(v * 1000) / 1000), [500, 500, 320, 240, 640, 480]);
    assert.equal(r.src.status().counts.repeated_times_dropped, 2);
    assert.equal(r.frames[0][2], null, 'no depth without depth sensing');
    await r.src.stop();
    r.src.onXrFrame(0, x.frameAt(1066)); // a late callback after the end feeds nothing
    assert.equal(r.frames.length, 3);
    assert.deepEqual(r.errors, []);
  });
});

// ------------------------------------------------------------------------------------------
// Chromium with iwer

const CSP = "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; style-src 'self'; img-src 'self' data: blob:; connect-src 'self'";
const PAGE = `<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="${CSP}"><title>WebXR adapter test</title></head>
<body><main id="overlay"><h1>Live guidance</h1></main></body></html>`;

describe('in chromium with iwer', () => {
  let h;
  const pages = [];

  before(async () => {
    h = await startHarness();
  });
  after(async () => {
    for (const p of pages) await p.context.close().catch(() => {});
    await stopHarness(h);
  });

  /** A blank same-origin page under the app's CSP (served by a route, so no file is added to the app). */
  async function blankPage({ init = null } = {}) {
    const opened = await openPage(h.browser, 'about:blank', { init, viewport: { width: 640, height: 480 } });
    const url = `${h.baseUrl}__webxr-test.html`;
    await opened.context.route(url, (route) => route.fulfill({ status: 200, contentType: 'text/html; charset=utf-8', body: PAGE }));
    await opened.page.goto(url);
    pages.push(opened);
    return opened;
  }

  test('webxrSupport: supported with iwer, unsupported in plain chromium and without navigator.xr, with reasons', async () => {
    const plain = await blankPage();
    const native = await plain.page.evaluate(async () => (await import('/web/webxr.js')).webxrSupport());
    assert.deepEqual(native, { immersiveAr: false, reason: MESSAGES.noImmersiveAr });

    const iwer = await plain.page.evaluate(async () => {
      const emu = (await import('/tests/browser/iwer-setup.js')).installEmulatedPhone();
      return { support: await (await import('/web/webxr.js')).webxrSupport(), name: emu.device.name };
    });
    assert.deepEqual(iwer.support, { immersiveAr: true, reason: MESSAGES.supported });

    const noXr = await blankPage({
      init: () => {
        Object.defineProperty(Navigator.prototype, 'xr', { get: () => undefined, configurable: true });
      },
    });
    const none = await noXr.page.evaluate(async () => (await import('/web/webxr.js')).webxrSupport());
    assert.deepEqual(none, { immersiveAr: false, reason: MESSAGES.noWebXr });
    assert.deepEqual([...plain.errors, ...noXr.errors], []);
  });

  test('a 1 m walk turning 90 degrees: poses, timestamps, intrinsics and depth reach the engine, which accepts them', async (t) => {
    const { page, errors } = await blankPage();
    const r = await page.evaluate(async () => {
      const setup = await import('/tests/browser/iwer-setup.js');
      const emu = setup.installEmulatedPhone({ depth: true, hitTest: true });
      const s = await setup.openLiveSource(emu, { overlayRoot: document.getElementById('overlay'), keepDepth: true });
      const pitch_deg = -30; // looking down at the floor ahead, as a chest-worn phone might
      emu.setPose([0, 1.5, 0], 0, pitch_deg);
      const started = await s.src.start();
      await s.frames(3);
      const steps = 40;
      for (let i = 1; i <= steps; i++) {
        const f = i / steps;
        emu.setPose([0, 1.5, -f], 90 * f, pitch_deg);
        await s.frames(2);
      }
      const snap = s.live.snapshot();
      const lastWithDepth = s.fed.filter((f) => f.depth_m).at(-1);
      const depthChecks = s.fed.filter((f) => f.depth_m).map((f) => setup.compareDepthWithRoom(f.json, f.depth_m));
      const points = snap.points_world_m ?? [];
      const onRoom = points.filter(([, y, z]) => Math.abs(y) < 0.03 || Math.abs(z - setup.WALL_Z) < 0.03).length;
      const finalOrientation = setup.orientationFrom(90, pitch_deg);
      await s.src.stop();
      return {
        started,
        states: s.states,
        errors: s.errors,
        fed: s.fed.map(({ depth_m, ...rest }) => rest),
        lastDepthSize: lastWithDepth?.json.depth_size,
        depthChecks,
        warnings: s.outputs.filter((o) => o.output.type === 'warning').map((o) => o.output),
        counts: s.live.counts,
        snap: {
          frames_accepted: snap.frames_accepted,
          depth_frames_accepted: snap.depth_frames_accepted,
          inputs_rejected: snap.inputs_rejected,
          tracking: snap.tracking,
          world_from_camera: snap.world_from_camera,
          trail: snap.trail_world_m?.length ?? 0,
          floor_y_m: snap.map?.floor_y_m,
          points: points.length,
          onRoom,
        },
        finalOrientation,
        status: s.src.status(),
        recording: s.live.stopRecording()?.length ?? 0,
      };
    });
    const worst_m = Math.max(...r.depthChecks.map((c) => c.max_error_m));
    t.diagnostic(
      `${r.fed.length} frames fed (${r.depthChecks.length} with depth ${r.lastDepthSize?.width_px}x${r.lastDepthSize?.height_px}), ` +
        `largest depth error ${worst_m.toExponential(2)} m; engine: ${r.snap.frames_accepted} frames accepted, ${r.snap.points} points ` +
        `(${r.snap.onRoom} on the floor or wall), floor at ${r.snap.floor_y_m} m, trail ${r.snap.trail}; latest hit ${JSON.stringify(r.status.latest_hit)}`,
    );
    assert.equal(r.started, true, JSON.stringify(r.errors));
    assert.deepEqual(r.errors, []);
    assert.deepEqual(r.states.map((s) => s.state).filter((s, i, a) => s !== a[i - 1]), ['starting', 'running', 'ended']);
    const running = r.states.find((s) => s.state === 'running');
    assert.equal(running.message, MESSAGES.runningDepth);
    assert.equal(running.depth_sensing, true);
    assert.equal(running.hit_test, true);
    assert.equal(r.states.at(-1).message, MESSAGES.stopped);

    // Every fed pose is the emulated camera's pose at that frame.
    assert.ok(r.fed.length >= 83, `${r.fed.length} frames fed`);
    for (const f of r.fed) {
      const got = f.json.world_from_camera;
      got.position_m.forEach((v, i) => assert.ok(Math.abs(v - f.device.position_m[i]) < 1e-5, `position ${got.position_m} vs ${f.device.position_m}`));
      const dot = got.orientation_xyzw.reduce((sum, v, i) => sum + v * f.device.orientation_xyzw[i], 0);
      assert.ok(Math.abs(Math.abs(dot) - 1) < 1e-6, `orientation ${got.orientation_xyzw} vs ${f.device.orientation_xyzw}`);
      assert.equal(f.json.tracking, 'normal');
      assert.equal(f.confidence_len, 0);
    }
    // The walk ends 1 m ahead (-z), facing the old -x, still 1.5 m up.
    const last = r.fed.at(-1).json.world_from_camera;
    assert.deepEqual(last.position_m.map((v) => Math.round(v * 1000) / 1000), [0, 1.5, -1]);
    assert.ok(Math.abs(Math.abs(last.orientation_xyzw.reduce((s, v, i) => s + v * r.finalOrientation[i], 0)) - 1) < 1e-6);

    // Timestamps strictly increase; session time is XR time since the first frame (plus the sink's clock then).
    for (let i = 1; i < r.fed.length; i++) {
      const dt = r.fed[i].json.timestamp_s - r.fed[i - 1].json.timestamp_s;
      assert.ok(dt > 0, `timestamp ${i} did not increase`);
      assert.ok(Math.abs(r.fed[i].t_s - r.fed[i - 1].t_s - dt) < 1e-9, `session time step ${i}`);
    }
    assert.ok(r.fed[0].t_s >= 0 && r.fed[0].t_s < 30);

    // Intrinsics: the 640x480 viewport with iwer's 60 degree vertical field of view, centred.
    const fy = 240 / Math.tan(Math.PI / 6);
    for (const f of r.fed) {
      const k = f.json.intrinsics;
      assert.deepEqual([k.width_px, k.height_px], [640, 480]);
      assert.ok(Math.abs(k.fx - fy) < 0.01 && Math.abs(k.fy - fy) < 0.01 && Math.abs(k.cx - 320) < 1e-6 && Math.abs(k.cy - 240) < 1e-6, JSON.stringify(k));
    }

    // Depth: iwer's buffer (canvas / 4) fed at its own size, matching the room pixel by pixel.
    assert.deepEqual(r.lastDepthSize, { width_px: 160, height_px: 120 });
    assert.ok(r.depthChecks.length >= r.fed.length - 2, `${r.depthChecks.length} depth frames of ${r.fed.length}`);
    for (const c of r.depthChecks) {
      assert.ok(c.compared > 0.9 * c.pixels, JSON.stringify(c));
      assert.ok(c.holes_mismatched <= 0.005 * c.pixels, JSON.stringify(c));
      assert.ok(c.max_error_m < 1e-3, JSON.stringify(c));
    }

    // The engine took every frame, warned about none, and its own unprojection puts the points on the room.
    assert.deepEqual(r.warnings, []);
    assert.equal(r.counts.rejected, 0);
    assert.equal(r.snap.inputs_rejected, 0);
    assert.equal(r.snap.frames_accepted, r.fed.length);
    assert.equal(r.snap.depth_frames_accepted, r.depthChecks.length);
    assert.equal(r.snap.tracking, 'normal');
    assert.ok(r.snap.trail >= 15, `trail ${r.snap.trail}`);
    assert.ok(r.snap.points > 100, `${r.snap.points} points`);
    assert.ok(r.snap.onRoom >= 0.98 * r.snap.points, `${r.snap.onRoom} of ${r.snap.points} points on the floor or wall`);
    assert.ok(Math.abs(r.snap.floor_y_m) < 0.06, `the engine's floor at ${r.snap.floor_y_m} m`);
    assert.ok(r.recording > 0, 'the LiveSession recorded the frames');

    // The hit test found the floor ahead (the camera looks 30 degrees down).
    assert.equal(r.status.floor_found, true);
    assert.ok(r.states.some((s) => s.message === MESSAGES.floorFound));
    assert.deepEqual(errors, []);
  });

  test('luminance-alpha depth in a rotated (portrait) buffer reaches the engine view-aligned', async () => {
    const { page, errors } = await blankPage();
    const r = await page.evaluate(async () => {
      const setup = await import('/tests/browser/iwer-setup.js');
      const emu = setup.installEmulatedPhone({ depth: true, format: 'luminance-alpha', portraitDepth: true });
      const s = await setup.openLiveSource(emu, { keepDepth: true });
      emu.setPose([0.2, 1.3, 0.5], 20, -35);
      await s.src.start();
      await s.frames(6);
      await s.src.stop();
      const depthFrames = s.fed.filter((f) => f.depth_m);
      return {
        errors: s.errors,
        sizes: depthFrames.map((f) => f.json.depth_size),
        checks: depthFrames.map((f) => setup.compareDepthWithRoom(f.json, f.depth_m)),
        warnings: s.outputs.filter((o) => o.output.type === 'warning'),
        accepted: s.live.snapshot().depth_frames_accepted,
      };
    });
    assert.deepEqual(r.errors, []);
    assert.ok(r.sizes.length >= 5);
    // The rotated buffer is 120 wide, 160 tall; the view (640x480) is landscape, so the map is 160x120 again.
    for (const size of r.sizes) assert.deepEqual(size, { width_px: 160, height_px: 120 });
    for (const c of r.checks) {
      assert.ok(c.compared > 0.9 * c.pixels, JSON.stringify(c));
      assert.ok(c.holes_mismatched <= 0.005 * c.pixels, JSON.stringify(c));
      assert.ok(c.max_error_m <= 0.0006, JSON.stringify(c)); // millimetre rounding
    }
    assert.deepEqual(r.warnings, []);
    assert.equal(r.accepted, r.sizes.length);
    assert.deepEqual(errors, []);
  });

  test('a phone without depth sensing is told so plainly, and its poses still reach the engine', async () => {
    const { page, errors } = await blankPage();
    const r = await page.evaluate(async () => {
      const setup = await import('/tests/browser/iwer-setup.js');
      const emu = setup.installEmulatedPhone({ depth: false, hitTest: false });
      const s = await setup.openLiveSource(emu);
      await s.src.start();
      await s.frames(5);
      const snap = s.live.snapshot();
      await s.src.stop();
      return {
        states: s.states,
        errors: s.errors,
        depthSizes: s.fed.map((f) => f.json.depth_size ?? null),
        depthLens: s.fed.map((f) => f.depth_len),
        accepted: snap.frames_accepted,
        depthAccepted: snap.depth_frames_accepted,
        warnings: s.outputs.filter((o) => o.output.type === 'warning'),
      };
    });
    const running = r.states.find((s) => s.state === 'running');
    assert.equal(running.depth_sensing, false);
    assert.equal(running.message, MESSAGES.noDepth);
    assert.match(running.message, /does not give depth to the browser; Touvigation needs an ARCore depth-capable phone/);
    assert.equal(running.hit_test, false);
    assert.deepEqual(r.errors, []);
    assert.ok(r.depthSizes.every((d) => d === null) && r.depthLens.every((n) => n === 0));
    assert.ok(r.accepted >= 5);
    assert.equal(r.depthAccepted, 0);
    assert.deepEqual(r.warnings, []);
    assert.deepEqual(errors, []);
  });

  test('tracking lost and limited, hidden (XR session or page: paused) and resumed, the detector hook', async () => {
    const { page, errors } = await blankPage();
    const r = await page.evaluate(async () => {
      const setup = await import('/tests/browser/iwer-setup.js');
      const emu = setup.installEmulatedPhone({ depth: true });
      const detections = [{ label: 'cup', score: 0.9, box_norm: [0.4, 0.4, 0.6, 0.6] }];
      let calls = 0;
      const detector = (frame, view, ctx) => {
        calls += 1;
        if (calls === 3) throw new Error('model not loaded');
        // Every other call answers later, as a real detector would.
        return calls % 2 ? detections : new Promise((resolve) => setTimeout(() => resolve({ items: detections }), 5));
      };
      const s = await setup.openLiveSource(emu, { detector });
      emu.setPose([0, 1.4, 0], 0, -20);
      await s.src.start();
      await s.frames(4);
      const lostFrom = s.fed.length;
      emu.setTracking('lost');
      await setup.animationFrames(4);
      emu.setTracking('limited');
      await s.frames(3);
      emu.setTracking('normal');
      await s.frames(3);
      const trackingSeen = s.fed.slice(lostFrom).map((f) => f.json.tracking);
      const lostPoses = s.fed.slice(lostFrom).filter((f) => f.json.tracking === 'not_available').map((f) => f.json.world_from_camera.position_m);

      emu.device.updateVisibilityState('hidden');
      await setup.animationFrames(3);
      const pausedAt = s.fed.length;
      await setup.animationFrames(8);
      const fedWhilePaused = s.fed.length - pausedAt;
      emu.device.updateVisibilityState('visible');
      await s.frames(3);
      // The page itself hidden (another tab, the screen off) pauses too.
      Object.defineProperty(document, 'hidden', { value: true, configurable: true });
      document.dispatchEvent(new Event('visibilitychange'));
      const hiddenAt = s.fed.length;
      await setup.animationFrames(4);
      const fedWhileDocumentHidden = s.fed.length - hiddenAt;
      delete document.hidden;
      document.dispatchEvent(new Event('visibilitychange'));
      await s.frames(2);
      const snap = s.live.snapshot();
      await s.src.stop();
      return {
        states: s.states.map((x) => [x.state, x.message]),
        errors: s.errors,
        trackingSeen,
        lostPoses,
        fedWhilePaused,
        fedWhileDocumentHidden,
        detectionsFed: s.inputs.filter((i) => i.obj.type === 'detections').length,
        firstDetection: s.inputs.find((i) => i.obj.type === 'detections')?.obj,
        snapDetections: snap.detections,
        trackingOutputs: s.outputs.filter((o) => o.output.type === 'tracking_changed').map((o) => [o.output.from, o.output.to]),
        warnings: s.outputs.filter((o) => o.output.type === 'warning').map((o) => o.output.code),
        rejected: s.live.counts.rejected,
        fedTimes: s.fed.map((f) => f.json.timestamp_s),
      };
    });
    // Lost: frames at the last pose marked not_available; limited: emulatedPosition; then normal again.
    assert.ok(r.trackingSeen.includes('not_available') && r.trackingSeen.includes('limited'), r.trackingSeen.join());
    assert.equal(r.trackingSeen.at(-1), 'normal');
    for (const p of r.lostPoses) assert.deepEqual(p.map((v) => Math.round(v * 1e6) / 1e6), [0, 1.4, 0]);
    assert.deepEqual(r.trackingOutputs.slice(0, 3), [['normal', 'not_available'], ['not_available', 'limited'], ['limited', 'normal']]);

    // Hidden: paused, nothing fed; visible again: resumed and fed.
    assert.equal(r.fedWhilePaused, 0);
    assert.equal(r.fedWhileDocumentHidden, 0);
    const kinds = r.states.map(([state]) => state).filter((s, i, a) => s !== a[i - 1]);
    assert.deepEqual(kinds, ['starting', 'running', 'paused', 'running', 'paused', 'running', 'ended']);
    assert.ok(r.states.some(([state, message]) => state === 'paused' && message === MESSAGES.paused));
    assert.ok(r.states.some(([state, message]) => state === 'running' && message === MESSAGES.resumed));

    // The detector's boxes reach the engine (sync and async answers), its one failure is reported once.
    assert.ok(r.detectionsFed >= 3, `${r.detectionsFed} detection sets`);
    assert.equal(r.firstDetection.items[0].label, 'cup');
    assert.ok(r.fedTimes.includes(r.firstDetection.frame_timestamp_s));
    assert.ok(JSON.stringify(r.snapDetections).includes('cup'), JSON.stringify(r.snapDetections));
    assert.deepEqual(r.errors, ['The object detector failed: model not loaded.']);

    // The engine rejected nothing; the pause may make it say the camera stopped, nothing else.
    assert.equal(r.rejected, 0);
    assert.deepEqual(r.warnings.filter((c) => c !== 'camera_stalled'), []);
    for (let i = 1; i < r.fedTimes.length; i++) assert.ok(r.fedTimes[i] > r.fedTimes[i - 1]);
    assert.deepEqual(errors, []);
  });

  test('the session ended by the system (session.end()) is reported and frames stop', async () => {
    const { page, errors } = await blankPage();
    const r = await page.evaluate(async () => {
      const setup = await import('/tests/browser/iwer-setup.js');
      const emu = setup.installEmulatedPhone({ depth: true });
      const s = await setup.openLiveSource(emu);
      await s.src.start();
      await s.frames(3);
      await emu.activeSession().end(); // what the back button or the screen lock does
      const endedAt = s.fed.length;
      await setup.animationFrames(6);
      const afterEnd = s.fed.length - endedAt;
      const restarted = await s.src.start(); // a fresh session can be started again
      await s.frames(2);
      await s.src.stop();
      await s.src.stop(); // twice is harmless
      return { states: s.states.map((x) => [x.state, x.message]), errors: s.errors, afterEnd, restarted, fed: s.fed.length, times: s.fed.map((f) => f.t_s) };
    });
    assert.equal(r.afterEnd, 0);
    assert.deepEqual(r.states.slice(0, 3), [['starting', MESSAGES.starting], ['running', MESSAGES.runningDepth], ['ended', MESSAGES.endedBySystem]]);
    assert.equal(r.restarted, true);
    assert.deepEqual(r.states.at(-1), ['ended', MESSAGES.stopped]);
    assert.deepEqual(r.errors, []);
    for (let i = 1; i < r.times.length; i++) assert.ok(r.times[i] > r.times[i - 1], 'session time goes on across sessions');
    assert.deepEqual(errors, []);
  });
});
