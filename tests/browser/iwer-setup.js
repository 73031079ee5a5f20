// An emulated ARCore phone for tests/browser/webxr.test.mjs, imported inside the test page
// (`await import('/tests/browser/iwer-setup.js')`): iwer's WebXR runtime with a phone-like
// device (one view, `immersive-ar`, local-floor, hit-test, dom-overlay and, optionally,
// depth-sensing) and a tiny synthetic room standing in for iwer's Synthetic Environment Module
// (@iwer/sem is not installed, and it needs a GPU scene): the floor (y = 0) and a wall at
// z = WALL_Z facing the camera. The room answers iwer's depth and hit-test queries by ray
// casting, so the depth that reaches the adapter is exact and checkable.
//
// What iwer itself cannot do is patched in here, each in one place, so the test can say so:
// - iwer always reports `float32` depth: `format: 'luminance-alpha'` makes the session report
//   that format and the room write 16-bit millimetres (rawValueToMeters 0.001);
// - iwer's normDepthBufferFromNormView is always the identity: `portraitDepth: true` hands the
//   adapter the buffer rotated by 90 degrees with the matching transform, as a portrait phone
//   does with ARCore's landscape depth;
// - iwer's viewer pose is always fully tracked: `setTracking('limited' | 'lost')` wraps
//   getViewerPose (emulatedPosition true, or no pose).

import * as IWER from '/node_modules/iwer/build/iwer.module.js';

/** The synthetic room: floor at y = 0, a wall at z = WALL_Z (normal +z). */
export const WALL_Z = -4;
/** Rays that hit nothing within this range give no depth (0). */
export const FAR_M = 20;

const { XRDevice, XRFrame, XRRigidTransform, metaQuest3, P_DEVICE, P_SESSION } = IWER;

/** Quaternion product a * b, [x, y, z, w]. */
function quatMultiply(a, b) {
  const [ax, ay, az, aw] = a;
  const [bx, by, bz, bw] = b;
  return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz];
}

/** Orientation for a heading (yaw about +y, positive turns left) and a pitch (about the camera's x, negative looks down). */
export function orientationFrom(yaw_deg, pitch_deg) {
  const y = (yaw_deg * Math.PI) / 360;
  const p = (pitch_deg * Math.PI) / 360;
  return quatMultiply([0, Math.sin(y), 0, Math.cos(y)], [Math.sin(p), 0, 0, Math.cos(p)]);
}

/** Rotate vector v by unit quaternion q. */
export function rotate(q, v) {
  const [x, y, z, w] = q;
  const r = quatMultiply(quatMultiply(q, [v[0], v[1], v[2], 0]), [-x, -y, -z, w]);
  return [r[0], r[1], r[2]];
}

/** Distance along `direction` (not normalised) from `origin` to the room, or 0 for none within FAR_M. */
export function castRay(origin, direction) {
  let best = Infinity;
  if (direction[1] < -1e-9) best = Math.min(best, -origin[1] / direction[1]);
  if (direction[2] < -1e-9 && origin[2] > WALL_Z) best = Math.min(best, (WALL_Z - origin[2]) / direction[2]);
  return best > 0 && best * Math.hypot(...direction) <= FAR_M ? best : 0;
}

/** World-from-camera rotation (3x3, column-major) and position of a rigid column-major view matrix (camera-from-world). */
function worldFromView(view) {
  // view = [R | t] maps world to camera; its inverse is [R^T | -R^T t].
  const r = [view[0], view[4], view[8], view[1], view[5], view[9], view[2], view[6], view[10]]; // R^T, column-major
  const t = [view[12], view[13], view[14]];
  const position = [-(r[0] * t[0] + r[3] * t[1] + r[6] * t[2]), -(r[1] * t[0] + r[4] * t[1] + r[7] * t[2]), -(r[2] * t[0] + r[5] * t[1] + r[8] * t[2])];
  return { r, position };
}

function makeRoom(format) {
  return class SyntheticRoom {
    constructor() {
      this.version = 'touvigation-test-room';
      this.planesVisible = false;
      this.boundingBoxesVisible = false;
      this.meshesVisible = false;
      this.trackedPlanes = new Set();
      this.trackedMeshes = new Set();
      this.environmentCanvas = document.createElement('canvas');
      this.depthQueries = 0;
    }

    render() {}

    loadEnvironment() {}

    loadDefaultEnvironment() {}

    deleteAll() {}

    /** iwer's hit test: a ray (global pose matrix, along its -z) against the room; hits face up (floor) or +z (wall). */
    computeHitTestResults(ray) {
      const origin = [ray[12], ray[13], ray[14]];
      const direction = [-ray[8], -ray[9], -ray[10]];
      const t = castRay(origin, direction);
      if (!t) return [];
      const p = origin.map((o, i) => o + t * direction[i]);
      const onFloor = Math.abs(p[1]) < 1e-6;
      // Floor hits keep the identity orientation (+y up); wall hits turn +y to +z.
      const q = onFloor ? { x: 0, y: 0, z: 0, w: 1 } : { x: Math.SQRT1_2, y: 0, z: 0, w: Math.SQRT1_2 };
      return [new XRRigidTransform({ x: p[0], y: p[1], z: p[2], w: 1 }, q).matrix];
    }

    /** iwer's depth query: z-depth per pixel, row-major, top row first (normalised view coordinates). */
    computeDepthBuffer(viewMatrix, projectionMatrix, width, height) {
      this.depthQueries += 1;
      const { r, position } = worldFromView(viewMatrix);
      const P = projectionMatrix;
      const mm = format !== 'float32';
      const data = mm ? new Uint16Array(width * height) : new Float32Array(width * height);
      for (let row = 0; row < height; row++) {
        const ndc_y = 1 - ((row + 0.5) / height) * 2;
        for (let col = 0; col < width; col++) {
          const ndc_x = ((col + 0.5) / width) * 2 - 1;
          // Camera ray with unit depth along -z, so the ray parameter is the z-depth.
          const c = [(ndc_x + P[8]) / P[0], (ndc_y + P[9]) / P[5], -1];
          const d = [r[0] * c[0] + r[3] * c[1] + r[6] * c[2], r[1] * c[0] + r[4] * c[1] + r[7] * c[2], r[2] * c[0] + r[5] * c[1] + r[8] * c[2]];
          const z_m = castRay(position, d);
          data[row * width + col] = mm ? Math.round(z_m * 1000) : z_m;
        }
      }
      return { data: data.buffer, width, height, rawValueToMeters: mm ? 0.001 : 1 };
    }
  };
}

/** Rotate a view-aligned buffer into a "landscape sensor" buffer: buffer (bx, by) = (vy, 1 - vx). */
function toPortraitBuffer(info) {
  const W = info.width;
  const H = info.height;
  const bytes = info.data.byteLength / (W * H);
  const src = bytes === 4 ? new Uint32Array(info.data) : new Uint16Array(info.data);
  const dst = new src.constructor(W * H);
  const Wb = H; // buffer width
  const Hb = W;
  for (let br = 0; br < Hb; br++) {
    for (let bc = 0; bc < Wb; bc++) {
      const vy = (bc + 0.5) / Wb;
      const vx = 1 - (br + 0.5) / Hb;
      dst[br * Wb + bc] = src[Math.floor(vy * H) * W + Math.floor(vx * W)];
    }
  }
  // x' = v, y' = 1 - u: a rotation by -90 degrees about z and a shift of 1 in y.
  const transform = new XRRigidTransform({ x: 0, y: 1, z: 0, w: 1 }, { x: 0, y: 0, z: -Math.SQRT1_2, w: Math.SQRT1_2 });
  return { width: Wb, height: Hb, data: dst.buffer, rawValueToMeters: info.rawValueToMeters, normDepthBufferFromNormView: transform, dataFormat: info.dataFormat };
}

/**
 * Install the emulated phone as `navigator.xr`. Options: `depth` (offer depth-sensing),
 * `hitTest`, `format` ('float32' | 'luminance-alpha'), `portraitDepth`, `fovy_deg`.
 * Returns controls: `setPose(position_m, yaw_deg, pitch_deg)`, `pose()`, `setTracking(mode)`,
 * `device`, `activeSession()`.
 */
export function installEmulatedPhone({ depth = true, hitTest = true, format = 'float32', portraitDepth = false, fovy_deg = 60 } = {}) {
  const features = ['viewer', 'local', 'local-floor', 'dom-overlay'];
  if (hitTest) features.push('hit-test');
  if (depth) features.push('depth-sensing');
  const config = {
    ...metaQuest3,
    name: 'Emulated ARCore phone',
    supportedSessionModes: ['inline', 'immersive-ar'],
    supportedFeatures: features,
  };
  // One camera: no eye offset, no stereo (iwer still lists a second, zero-width view).
  const device = new XRDevice(config, { ipd: 0, stereoEnabled: false, fovy: (fovy_deg * Math.PI) / 180 });
  // Chromium has a native navigator.xr (without AR); replace it.
  device.installRuntime({ forceInstall: true });
  if (depth || hitTest) device.installSEM(makeRoom(format));

  if (format !== 'float32') {
    const xr = navigator.xr;
    const request = xr.requestSession.bind(xr);
    xr.requestSession = async (mode, init) => {
      const session = await request(mode, init);
      session[P_SESSION].depthSensingDataFormat = format;
      return session;
    };
  }
  let tracking = 'normal';
  const getViewerPose = XRFrame.prototype.getViewerPose;
  XRFrame.prototype.getViewerPose = function (space) {
    const pose = getViewerPose.call(this, space);
    if (tracking === 'lost') return null;
    if (tracking === 'limited') return { transform: pose.transform, views: pose.views, emulatedPosition: true };
    return pose;
  };
  if (portraitDepth) {
    const getDepthInformation = XRFrame.prototype.getDepthInformation;
    XRFrame.prototype.getDepthInformation = function (view) {
      const info = getDepthInformation.call(this, view);
      return info ? toPortraitBuffer(info) : info;
    };
  }

  const setPose = (position_m, yaw_deg = 0, pitch_deg = 0) => {
    device.position.set(...position_m);
    device.quaternion.set(...orientationFrom(yaw_deg, pitch_deg));
    // iwer moves the viewer space at the next frame's start, after it has computed that frame's
    // depth; moving it now keeps depth and pose of one frame in step.
    device[P_DEVICE].updateViews();
  };
  setPose([0, 1.5, 0], 0, 0);
  return {
    device,
    IWER,
    setPose,
    pose: () => ({ position_m: [device.position.x, device.position.y, device.position.z], orientation_xyzw: [device.quaternion.x, device.quaternion.y, device.quaternion.z, device.quaternion.w] }),
    setTracking: (mode) => {
      tracking = mode;
    },
    activeSession: () => device.activeSession,
    depthQueries: () => device.sem?.depthQueries ?? 0,
  };
}

/** Resolves after `n` window animation frames (iwer runs one XR frame per window frame). */
export function animationFrames(n) {
  return new Promise((resolve) => {
    const step = () => (n-- <= 0 ? resolve() : requestAnimationFrame(step));
    requestAnimationFrame(step);
  });
}

/**
 * A real LiveSession (web/live.js on the wasm engine) behind a tap that keeps every frame the
 * adapter feeds (its JSON, depth size and length, and the emulated device's pose at that moment),
 * and a WebXrSource feeding it. Returns the pieces and `frames(n)`: resolves once `n` more frames
 * have been fed (rejects after `timeout_ms`).
 */
export async function openLiveSource(emu, { detector = null, overlayRoot = document.body, keepDepth = false } = {}) {
  const pkg = await import('/pkg/touvigation.js');
  await pkg.default();
  const { LiveSession } = await import('/web/live.js');
  const { WebXrSource } = await import('/web/webxr.js');
  const outputs = [];
  const live = new LiveSession({ pkg, source: 'webxr', description: 'webxr.test.mjs', onOutput: (o) => outputs.push(o) });
  const fed = [];
  const inputs = [];
  const sink = {
    frame(t_s, json, depth_m, confidence) {
      fed.push({
        t_s,
        json: structuredClone(json),
        depth_len: depth_m?.length ?? 0,
        confidence_len: confidence?.length ?? 0,
        depth_m: keepDepth && depth_m ? Array.from(depth_m) : null,
        device: emu.pose(),
      });
      live.frame(t_s, json, depth_m, confidence);
    },
    input(t_s, obj) {
      inputs.push({ t_s, obj: structuredClone(obj) });
      live.input(t_s, obj);
    },
    now_s: () => live.now_s(),
  };
  const states = [];
  const errors = [];
  const src = new WebXrSource({ session: sink, overlayRoot, detector, onState: (s) => states.push(s), onError: (m, info) => errors.push(info.fatal ? `fatal: ${m}` : m) });
  const frames = (n, timeout_ms = 10_000) =>
    new Promise((resolve, reject) => {
      const target = fed.length + n;
      const started = performance.now();
      const poll = () => {
        if (fed.length >= target) resolve();
        else if (performance.now() - started > timeout_ms) reject(new Error(`only ${fed.length - target + n} of ${n} frames fed in ${timeout_ms} ms`));
        else requestAnimationFrame(poll);
      };
      poll();
    });
  return { pkg, live, src, fed, inputs, outputs, states, errors, frames };
}

/**
 * Compare a fed depth map with the room as seen from the fed pose through the fed intrinsics,
 * unprojected the engine's way (pixel centres, X = (u - cx) d / fx, Y = -(v - cy) d / fy,
 * Z = -d, after scaling the intrinsics to the depth map). Returns the pixel count, how many had
 * depth on both sides, how many were a hole on one side only, and the largest difference.
 */
export function compareDepthWithRoom(json, depth_m) {
  const { width_px: W, height_px: H } = json.depth_size;
  const k = json.intrinsics;
  const sx = W / k.width_px;
  const sy = H / k.height_px;
  const q = json.world_from_camera.orientation_xyzw;
  const origin = json.world_from_camera.position_m;
  let compared = 0;
  let holes_mismatched = 0;
  let max_error_m = 0;
  for (let j = 0; j < H; j++) {
    for (let i = 0; i < W; i++) {
      const ray = [(i + 0.5 - k.cx * sx) / (k.fx * sx), -(j + 0.5 - k.cy * sy) / (k.fy * sy), -1];
      const expected_m = castRay(origin, rotate(q, ray));
      const got_m = depth_m[j * W + i];
      if ((expected_m > 0) !== (got_m > 0)) holes_mismatched += 1;
      else if (expected_m > 0) {
        compared += 1;
        max_error_m = Math.max(max_error_m, Math.abs(expected_m - got_m));
      }
    }
  }
  return { pixels: W * H, compared, holes_mismatched, max_error_m };
}
