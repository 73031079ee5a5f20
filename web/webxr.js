// The Android Chrome WebXR adapter: an `immersive-ar` session's poses, camera model and depth
// turned into the engine's `frame` inputs (docs/inputs.md) and fed to a LiveSession
// (web/live.js). It only translates: what the engine does with the frames, and what it says, is
// the engine's. See docs/webxr.md for the coordinate conversions and what phones without depth get.
//
// The pure parts (support check, intrinsics from the projection matrix, pose conversion, depth
// resampling) are exported on their own so they can be tested and fuzzed without a browser.

/** Features asked for. `local-floor` is required: the engine's world is metres with +y up from the floor. */
export const REQUIRED_FEATURES = Object.freeze(['local-floor']);
/**
 * Optional: depth for the map, hit-test to confirm the floor is found, dom-overlay so the guidance
 * screen stays on top of the camera view, camera-access for a detector hook that needs pixels.
 */
export const OPTIONAL_FEATURES = Object.freeze(['depth-sensing', 'hit-test', 'dom-overlay', 'camera-access']);
/** CPU depth: the engine needs the values in JS memory, not in a GPU texture. */
export const DEPTH_SENSING = Object.freeze({
  usagePreference: Object.freeze(['cpu-optimized']),
  dataFormatPreference: Object.freeze(['luminance-alpha', 'float32']),
});

/**
 * Largest depth map fed (pixels). ARCore gives 160x90 to 256x144; the engine accepts up to
 * 1 Mpx, but an emulator or a future phone with a bigger buffer is resampled down to about
 * ARKit's 256x192 so a frame costs the engine what an iPhone frame costs.
 */
export const MAX_DEPTH_PIXELS = 256 * 192;
/** Granted depth that has not delivered a buffer for this long is reported once (session seconds). */
export const DEPTH_SILENCE_REPORT_S = 3;
/** A hit this far below the camera, on an upward-facing surface, is taken as the floor (a table top is nearer). */
export const FLOOR_BELOW_CAMERA_M = 0.9;
/** Distinct per-frame error messages reported to `onError`; the rest are only counted. */
const MAX_FRAME_ERRORS_REPORTED = 5;

/** The plain sentences the user hears or reads; one place so they stay consistent. */
export const MESSAGES = Object.freeze({
  supported: 'AR is available on this device.',
  insecure: 'AR needs a secure page: open Touvigation over https:// (or from localhost).',
  noWebXr:
    'This browser has no WebXR. Touvigation’s live guidance needs Chrome on an Android phone with ARCore (Google Play Services for AR); iPhone browsers and Android WebView do not offer WebXR AR.',
  noImmersiveAr:
    'This browser has WebXR but cannot start AR on this device. Touvigation’s live guidance needs Chrome on an ARCore phone (Google Play Services for AR installed and up to date).',
  starting: 'Starting AR. Allow camera access if Chrome asks.',
  didNotStart: 'AR did not start.',
  runningDepth: 'AR started with depth sensing: the guide can map the room.',
  noDepth:
    'This phone does not give depth to the browser; Touvigation needs an ARCore depth-capable phone (most recent Android phones with Google Play Services for AR) to map the room and find obstacles. Only the phone’s position is used for now.',
  depthSilent: 'Depth sensing was granted but no depth has arrived yet; keep the camera pointed at the room.',
  floorFound: 'The floor was found.',
  paused: 'AR is paused: the camera view is hidden. It goes on when you come back.',
  blurred: 'A system prompt covers the AR view; tracking goes on.',
  resumed: 'AR resumed.',
  stopped: 'AR stopped.',
  endedBySystem: 'The AR session ended (the back button, the screen lock or the browser closed it). Start it again to go on.',
  alreadyRunning: 'AR is already running.',
  notAllowed: 'AR was not allowed: start it with a tap on the Start AR button, and allow camera access when Chrome asks.',
  notSupported:
    'This phone or browser cannot start AR. Touvigation’s live guidance needs Chrome on an ARCore phone (Google Play Services for AR installed and up to date).',
  otherSession: 'Another AR session is already running; close it first.',
  noFloorSpace: 'This phone cannot give AR positions relative to the floor (no local-floor space), so guidance cannot start.',
  noWebGl: 'The browser could not create the WebGL surface AR needs; close other tabs or restart Chrome and try again.',
});

// ---------------------------------------------------------------------------------------------
// Support

/**
 * Whether `immersive-ar` can be requested here, with a plain reason either way.
 * @param {Navigator|object} [nav] the navigator (injectable for tests)
 * @param {{secureContext?: boolean}} [opts] whether the page is a secure context (default: this page's)
 * @returns {Promise<{immersiveAr: boolean, reason: string}>}
 */
export async function webxrSupport(nav = globalThis.navigator, { secureContext = globalThis.isSecureContext } = {}) {
  // Browsers hide navigator.xr on insecure pages, so say why rather than "no WebXR".
  if (secureContext === false) return { immersiveAr: false, reason: MESSAGES.insecure };
  const xr = nav?.xr;
  if (!xr || typeof xr.isSessionSupported !== 'function') return { immersiveAr: false, reason: MESSAGES.noWebXr };
  try {
    const supported = await xr.isSessionSupported('immersive-ar');
    return supported ? { immersiveAr: true, reason: MESSAGES.supported } : { immersiveAr: false, reason: MESSAGES.noImmersiveAr };
  } catch (e) {
    // SecurityError: a permissions policy (xr-spatial-tracking) blocks WebXR, e.g. in an iframe.
    return { immersiveAr: false, reason: `The browser could not say whether AR works here (${errorText(e)}).` };
  }
}

// ---------------------------------------------------------------------------------------------
// Pure conversions

/**
 * Pinhole intrinsics from a WebXR view's projection matrix (column-major, OpenGL clip space)
 * and the pixel size of its viewport. The image is the viewport: pixel (0, 0) its top-left
 * corner, v growing downward, as the engine wants.
 *
 * With a camera point (X, Y, Z), d = -Z: x_ndc = P[0] X/d - P[8] and y_ndc = P[5] Y/d - P[9];
 * u = (x_ndc + 1) w/2 and, since v grows down while y_ndc grows up, v = (1 - y_ndc) h/2. Matching
 * u = cx + fx X/d and v = cy - fy Y/d (the engine's Y = -(v - cy) d / fy) gives the formulas
 * below. The camera-access explainer's v0 = (1 - P[9]) h/2 is the same point counted from the
 * bottom (GL window coordinates).
 */
export function intrinsicsFromProjection(projection_matrix, width_px, height_px) {
  const p = projection_matrix;
  return {
    fx: (p[0] * width_px) / 2,
    fy: (p[5] * height_px) / 2,
    cx: ((1 - p[8]) * width_px) / 2,
    cy: ((1 + p[9]) * height_px) / 2,
    width_px,
    height_px,
  };
}

/** Whether intrinsics are usable (finite, positive focal lengths, a real image). */
export function intrinsicsUsable(k) {
  return (
    [k.fx, k.fy, k.cx, k.cy].every(Number.isFinite) && k.fx > 0 && k.fy > 0 && Number.isInteger(k.width_px) && Number.isInteger(k.height_px) && k.width_px > 0 && k.height_px > 0
  );
}

/**
 * An XRRigidTransform (position + orientation, local-floor from view) as the engine's
 * `world_from_camera`. Both use metres, +y up and a camera looking along -z, so only the
 * quaternion's norm is tidied. Null when the transform is not finite.
 */
export function poseFromTransform(transform) {
  const p = transform?.position;
  const q = transform?.orientation;
  if (!p || !q) return null;
  const position_m = [p.x, p.y, p.z];
  const norm = Math.hypot(q.x, q.y, q.z, q.w);
  if (!position_m.every(Number.isFinite) || !Number.isFinite(norm) || norm < 1e-6) return null;
  return { position_m, orientation_xyzw: [q.x / norm, q.y / norm, q.z / norm, q.w / norm] };
}

/** The engine's tracking state for a viewer pose: emulated position (orientation only) is `limited`. */
export function trackingOf(viewer_pose) {
  if (!viewer_pose) return 'not_available';
  return viewer_pose.emulatedPosition ? 'limited' : 'normal';
}

/** Bytes per depth value for a WebXR depth data format. */
export function bytesPerDepthValue(format) {
  switch (format) {
    case 'float32':
      return 4;
    case 'luminance-alpha':
    case 'unsigned-short':
      return 2;
    default:
      throw new RangeError(`unknown depth data format "${format}"`);
  }
}

const IDENTITY = Object.freeze([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);

/** The 16 column-major numbers of `normDepthBufferFromNormView` (an XRRigidTransform, a matrix or null). */
function matrixOf(t) {
  if (t === null || t === undefined) return IDENTITY;
  // Use the full matrix, never position/orientation: Chrome's transform can scale (the view is
  // a crop of the camera image), which a rigid transform's parts cannot say.
  const m = t.matrix ?? t;
  if (m.length !== 16) throw new RangeError('normDepthBufferFromNormView must be a 4x4 matrix');
  return m;
}

function isIdentity(m) {
  for (let i = 0; i < 16; i++) if (Math.abs(m[i] - IDENTITY[i]) > 1e-6) return false;
  return true;
}

/**
 * The size of the view-aligned depth map fed to the engine: the buffer's own size when it is
 * already view-aligned with the view's shape, otherwise the buffer's pixel count with the view's
 * aspect (a portrait view of a landscape buffer gets a portrait map); at most MAX_DEPTH_PIXELS.
 */
export function depthOutputSize(depth_width_px, depth_height_px, norm_depth_from_norm_view, view_width_px, view_height_px) {
  const m = matrixOf(norm_depth_from_norm_view);
  const view_aspect = view_width_px / view_height_px;
  const same_shape = Math.abs(depth_width_px / depth_height_px - view_aspect) < 0.02 * view_aspect;
  let pixels = depth_width_px * depth_height_px;
  if (isIdentity(m) && same_shape && pixels <= MAX_DEPTH_PIXELS) return { width_px: depth_width_px, height_px: depth_height_px };
  pixels = Math.min(pixels, MAX_DEPTH_PIXELS);
  const width_px = Math.max(1, Math.round(Math.sqrt(pixels * view_aspect)));
  const height_px = Math.max(1, Math.round(pixels / width_px));
  return { width_px, height_px };
}

/**
 * Resample a WebXR CPU depth buffer into a view-aligned depth map in metres.
 *
 * Output pixel (i, j) (row j from the top) has its centre at normalised view coordinates
 * u = (i + 0.5) / out_w, v = (j + 0.5) / out_h (origin top-left, v down: the depth-sensing
 * spec's "normalized view coordinates", the same as the engine's rows). As in the spec's
 * getDepthInMeters, (u, v, 0, 1) is multiplied by normDepthBufferFromNormView, scaled by the
 * buffer's width and height, truncated and clamped to the buffer, read (nearest), and multiplied
 * by rawValueToMeters. Values are distances from the camera plane (z-depth), which is what the
 * engine's depth means too. Zero, negative and non-finite values become 0 (a hole).
 *
 * @param {{width: number, height: number, data: ArrayBuffer|ArrayBufferView, rawValueToMeters: number,
 *   normDepthBufferFromNormView?: {matrix: ArrayLike<number>}|ArrayLike<number>|null,
 *   format: 'luminance-alpha'|'unsigned-short'|'float32'}} depth
 * @param {number} out_w output width in pixels
 * @param {number} out_h output height in pixels
 * @returns {Float32Array} out_w * out_h depths in metres, row-major, top row first
 */
export function resampleDepth({ width, height, data, rawValueToMeters, normDepthBufferFromNormView = null, format }, out_w, out_h) {
  if (!(Number.isInteger(width) && Number.isInteger(height) && width > 0 && height > 0)) {
    throw new RangeError(`depth buffer size ${width}x${height} is not a positive whole size`);
  }
  if (!(Number.isInteger(out_w) && Number.isInteger(out_h) && out_w > 0 && out_h > 0)) {
    throw new RangeError(`output size ${out_w}x${out_h} is not a positive whole size`);
  }
  if (!(Number.isFinite(rawValueToMeters) && rawValueToMeters > 0)) {
    throw new RangeError(`rawValueToMeters ${rawValueToMeters} is not a positive number`);
  }
  const value_bytes = bytesPerDepthValue(format);
  const bytes = data instanceof ArrayBuffer ? new Uint8Array(data) : new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  if (bytes.byteLength < width * height * value_bytes) {
    throw new RangeError(`depth buffer holds ${bytes.byteLength} bytes, ${width}x${height} ${format} needs ${width * height * value_bytes}`);
  }
  // float32 is read through a DataView so an unaligned view works; WebXR data is little-endian.
  const floats = format === 'float32' ? new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength) : null;
  const m = matrixOf(normDepthBufferFromNormView);
  const out = new Float32Array(out_w * out_h);
  for (let j = 0; j < out_h; j++) {
    const v = (j + 0.5) / out_h;
    for (let i = 0; i < out_w; i++) {
      const u = (i + 0.5) / out_w;
      // Column-major: x' = m0 u + m4 v + m12, y' = m1 u + m5 v + m13 (z = 0, w = 1).
      const bx = m[0] * u + m[4] * v + m[12];
      const by = m[1] * u + m[5] * v + m[13];
      if (!Number.isFinite(bx) || !Number.isFinite(by)) continue; // a hole
      const col = Math.min(width - 1, Math.max(0, Math.trunc(bx * width)));
      const row = Math.min(height - 1, Math.max(0, Math.trunc(by * height)));
      const index = row * width + col;
      const raw = floats ? floats.getFloat32(index * 4, true) : bytes[index * 2] + bytes[index * 2 + 1] * 256;
      const depth_m = raw * rawValueToMeters;
      out[j * out_w + i] = Number.isFinite(depth_m) && depth_m > 0 ? depth_m : 0;
    }
  }
  return out;
}

/** The engine's frame JSON for one view. */
export function cameraFrameJson({ timestamp_s, world_from_camera, intrinsics, tracking, depth_size = null }) {
  const frame = { timestamp_s, world_from_camera, intrinsics, tracking };
  if (depth_size) frame.depth_size = depth_size;
  return frame;
}

// ---------------------------------------------------------------------------------------------
// The session

/**
 * Feeds an `immersive-ar` session to a LiveSession-like sink (`frame(t_s, json, depth_m,
 * confidence)`, `input(t_s, obj)`, optionally `now_s()`).
 *
 * States (`state` and `onState({state, message, ...})`): `idle` -> `starting` -> `running` <->
 * `paused` -> `ended` (also reached when starting fails). Every failure reaches `onError(message,
 * { fatal, cause })` once as a plain sentence; no method throws and no promise rejects.
 */
export class WebXrSource {
  /**
   * @param {object} opts
   * @param {{frame: Function, input: Function, now_s?: Function}} opts.session the sink (a LiveSession)
   * @param {Element|null} [opts.overlayRoot] the element shown over the camera (dom-overlay); without it dom-overlay is not asked for
   * @param {Navigator|object} [opts.nav] the navigator (its `xr`)
   * @param {(state: object) => void} [opts.onState] state changes, each with a plain `message`
   * @param {(message: string, info: {fatal: boolean, cause?: unknown}) => void} [opts.onError] every error, once, as a
   *   sentence; `fatal` when AR did not start (or cannot go on), false when frames still flow
   * @param {((frame: XRFrame, view: XRView, ctx: object) => (Array|{items: Array}|null|Promise<Array|{items: Array}|null>))|null} [opts.detector]
   *   optional object detector run on frames: returns `detections` items (`{label, score, box_norm}`, normalised, origin top-left)
   * @param {object} [opts.win] the window (its `document`, `XRWebGLLayer`); injectable for tests
   */
  constructor({ session, overlayRoot = null, nav = globalThis.navigator, onState = () => {}, onError = () => {}, detector = null, win = globalThis }) {
    this.sink = session;
    this.overlayRoot = overlayRoot;
    this.nav = nav;
    this.onStateCallback = onState;
    this.onErrorCallback = onError;
    this.detector = detector;
    this.win = win;

    this.state = 'idle';
    this.xrSession = null;
    this.refSpace = null;
    this.gl = null;
    this.baseLayer = null;
    this.hitTestSource = null;
    this.features = noFeatures();
    this.depth_format = null; // the session's depthDataFormat, when depth is granted

    this.first_timestamp_s = null;
    this.session_offset_s = 0;
    this.last_timestamp_s = null;
    this.last_camera = null; // { world_from_camera, intrinsics } of the latest frame with a pose
    this.last_depth_t_s = null;
    this.depth_silence_reported = false;
    this.floor_found = false;
    this.latestHit = null;
    this.detector_busy = false;
    this.stopping = false;
    this.end_message = null;
    this.document_hidden = false;
    this.xr_hidden = false;
    this.frame_errors = new Set();

    this.counts = {
      frames_fed: 0,
      depth_frames_fed: 0,
      frames_without_pose: 0,
      repeated_times_dropped: 0,
      frame_errors: 0,
      detections_fed: 0,
      detector_errors: 0,
    };

    this.onXrFrame = this.onXrFrame.bind(this);
    this.onSessionEnd = this.onSessionEnd.bind(this);
    this.onXrVisibility = this.onXrVisibility.bind(this);
    this.onDocumentVisibility = this.onDocumentVisibility.bind(this);
  }

  /** State, granted features and counters, for a status line or a test. */
  status() {
    return { state: this.state, ...this.features, floor_found: this.floor_found, latest_hit: this.latestHit, counts: { ...this.counts } };
  }

  /**
   * Request the AR session and start feeding frames. Must be called from a user gesture (a
   * tap): browsers refuse `requestSession` otherwise. Resolves true once frames flow, false when
   * AR could not start (the reason went to onError).
   */
  async start() {
    if (this.state === 'starting' || this.state === 'running' || this.state === 'paused') {
      this.error(MESSAGES.alreadyRunning, { fatal: false });
      return false;
    }
    const xr = this.nav?.xr;
    if (!xr || typeof xr.requestSession !== 'function') {
      this.setState('ended', MESSAGES.didNotStart);
      this.error(MESSAGES.noWebXr, { fatal: true });
      return false;
    }
    this.resetSession();
    this.setState('starting', MESSAGES.starting);
    let xrSession;
    try {
      xrSession = await xr.requestSession('immersive-ar', this.sessionInit());
    } catch (e) {
      this.setState('ended', MESSAGES.didNotStart);
      this.error(requestErrorMessage(e), { fatal: true, cause: e });
      return false;
    }
    this.xrSession = xrSession;
    xrSession.addEventListener('end', this.onSessionEnd);
    xrSession.addEventListener('visibilitychange', this.onXrVisibility);
    this.win.document?.addEventListener('visibilitychange', this.onDocumentVisibility);
    try {
      await this.setUpSession(xrSession);
    } catch (e) {
      // Set-up failed after the session opened: say why once, then close the session.
      const message = e instanceof SetupError ? e.message : `AR could not start: ${errorText(e)}.`;
      this.error(message, { fatal: true, cause: e instanceof SetupError ? e.cause : e });
      this.end_message = MESSAGES.didNotStart;
      await this.endXrSession();
      return false;
    }
    if (this.state !== 'starting') return false; // ended while setting up
    if (this.stopping) {
      // stop() was called while the session was being requested: honour it now.
      await this.endXrSession();
      return false;
    }
    this.setState('running', this.features.depth_sensing ? MESSAGES.runningDepth : MESSAGES.noDepth);
    this.xrSession.requestAnimationFrame(this.onXrFrame);
    return true;
  }

  /** End the AR session (if any); resolves once it has ended. Frames stop being fed at once. */
  async stop() {
    this.stopping = true; // also seen by a start() still waiting for its session
    await this.endXrSession();
  }

  // --- set-up -------------------------------------------------------------------------------

  sessionInit() {
    const init = {
      requiredFeatures: [...REQUIRED_FEATURES],
      optionalFeatures: OPTIONAL_FEATURES.filter((f) => f !== 'dom-overlay' || this.overlayRoot),
      depthSensing: { usagePreference: [...DEPTH_SENSING.usagePreference], dataFormatPreference: [...DEPTH_SENSING.dataFormatPreference] },
    };
    if (this.overlayRoot) init.domOverlay = { root: this.overlayRoot };
    return init;
  }

  async setUpSession(xrSession) {
    try {
      this.refSpace = await xrSession.requestReferenceSpace('local-floor');
    } catch (e) {
      throw new SetupError(MESSAGES.noFloorSpace, e);
    }
    this.setUpLayer(xrSession);
    const granted = grantedFeatures(xrSession);
    this.features = {
      depth_sensing: depthGranted(xrSession, granted),
      hit_test: false,
      dom_overlay: Boolean(xrSession.domOverlayState?.type) || Boolean(granted?.includes('dom-overlay')),
      camera_access: Boolean(granted?.includes('camera-access')),
    };
    this.depth_format = this.features.depth_sensing ? safeGet(() => xrSession.depthDataFormat) : null;
    // Hit-test is a check that the floor is being found, not something guidance needs: a phone
    // or emulator without it is not an error.
    if (granted === null || granted.includes('hit-test')) {
      try {
        const viewerSpace = await xrSession.requestReferenceSpace('viewer');
        this.hitTestSource = await xrSession.requestHitTestSource({ space: viewerSpace });
        this.features.hit_test = true;
      } catch {
        this.hitTestSource = null;
      }
    }
  }

  setUpLayer(xrSession) {
    const doc = this.win.document;
    const Layer = this.win.XRWebGLLayer;
    const canvas = doc?.createElement('canvas');
    // xrCompatible at creation, so no makeXRCompatible round trip; nothing is drawn (the phone
    // shows the camera behind a cleared, transparent layer), so no antialias or depth buffer.
    const attrs = { xrCompatible: true, alpha: true, antialias: false, depth: false, stencil: false };
    const gl = canvas?.getContext('webgl2', attrs) ?? canvas?.getContext('webgl', attrs) ?? null;
    if (!gl || typeof Layer !== 'function') throw new SetupError(MESSAGES.noWebGl);
    this.gl = gl;
    // WebXR delivers animation frames only to a session with a base layer.
    this.baseLayer = new Layer(xrSession, gl);
    xrSession.updateRenderState({ baseLayer: this.baseLayer });
  }

  resetSession() {
    this.features = noFeatures();
    this.depth_format = null;
    this.first_timestamp_s = null;
    this.last_timestamp_s = null;
    this.last_camera = null;
    this.last_depth_t_s = null;
    this.depth_silence_reported = false;
    this.floor_found = false;
    this.latestHit = null;
    this.stopping = false;
    this.end_message = null;
    this.xr_hidden = false;
    this.document_hidden = Boolean(this.win.document?.hidden);
    this.frame_errors.clear();
  }

  // --- frames -------------------------------------------------------------------------------

  onXrFrame(time_ms, frame) {
    if (!this.xrSession || this.state === 'ended') return;
    // Ask for the next frame first, so one bad frame cannot stop the loop.
    this.xrSession.requestAnimationFrame(this.onXrFrame);
    if (this.state !== 'running') return;
    try {
      this.processFrame(time_ms, frame);
    } catch (e) {
      this.frameError(e);
    }
  }

  processFrame(time_ms, frame) {
    const frame_time_ms = Number.isFinite(frame.predictedDisplayTime) ? frame.predictedDisplayTime : time_ms;
    const timestamp_s = frame_time_ms / 1000;
    // The engine rejects a frame whose timestamp does not increase; a repeated time is a repeat.
    if (!Number.isFinite(timestamp_s) || (this.last_timestamp_s !== null && timestamp_s <= this.last_timestamp_s)) {
      this.counts.repeated_times_dropped += 1;
      return;
    }
    this.clearLayer();
    const viewer_pose = frame.getViewerPose(this.refSpace);
    const view = viewer_pose?.views?.[0] ?? null; // handheld AR has one view (a headset's first eye in emulation)
    const camera = view ? this.cameraOf(view) : null;
    if (!camera) {
      this.counts.frames_without_pose += 1;
      // Tell the engine tracking is lost, at the last known pose; with no pose yet there is nothing to say.
      if (!this.last_camera) return;
      this.feed(timestamp_s, cameraFrameJson({ timestamp_s, ...this.last_camera, tracking: 'not_available' }), null);
      return;
    }
    this.last_camera = camera;
    const depth = this.features.depth_sensing ? this.depthOf(frame, view, camera.intrinsics) : null;
    const t_s = this.feed(timestamp_s, cameraFrameJson({ timestamp_s, ...camera, tracking: trackingOf(viewer_pose), depth_size: depth?.size }), depth?.depth_m ?? null);
    this.noteDepth(t_s, depth !== null);
    this.readHitTest(frame, camera.world_from_camera);
    if (this.detector) this.runDetector(frame, view, timestamp_s, t_s);
  }

  /** The camera pose and intrinsics of a view, or null when the pose or the projection is unusable. */
  cameraOf(view) {
    const world_from_camera = poseFromTransform(view.transform);
    if (!world_from_camera) return null;
    const viewport = this.baseLayer.getViewport(view);
    const width_px = Math.round(viewport?.width || this.gl.drawingBufferWidth);
    const height_px = Math.round(viewport?.height || this.gl.drawingBufferHeight);
    const intrinsics = intrinsicsFromProjection(view.projectionMatrix, width_px, height_px);
    if (!intrinsicsUsable(intrinsics)) {
      this.frameError(new Error(`the camera projection gives no usable focal length (${width_px}x${height_px} px)`));
      return null;
    }
    return { world_from_camera, intrinsics };
  }

  /** This frame's depth as `{ size, depth_m }`, or null (none yet, or unreadable: reported once). */
  depthOf(frame, view, intrinsics) {
    let info;
    try {
      info = frame.getDepthInformation(view);
    } catch (e) {
      this.frameError(e);
      return null;
    }
    if (!info) return null; // ARCore needs a few frames before the first depth map
    const format = this.depth_format ?? info.dataFormat ?? formatFromSize(info);
    const transform = info.normDepthBufferFromNormView ?? null;
    const size = depthOutputSize(info.width, info.height, transform, intrinsics.width_px, intrinsics.height_px);
    try {
      const depth_m = resampleDepth(
        { width: info.width, height: info.height, data: info.data, rawValueToMeters: info.rawValueToMeters, normDepthBufferFromNormView: transform, format },
        size.width_px,
        size.height_px,
      );
      return { size, depth_m };
    } catch (e) {
      this.frameError(e);
      return null;
    }
  }

  /** Session seconds for a frame: XR time since the first frame, after the sink's clock at that frame. */
  sessionTime(timestamp_s) {
    if (this.first_timestamp_s === null) {
      this.first_timestamp_s = timestamp_s;
      // A LiveSession opened before AR started already has a clock; continue it rather than restart at 0.
      const now_s = typeof this.sink.now_s === 'function' ? this.sink.now_s() : 0;
      this.session_offset_s = Number.isFinite(now_s) ? now_s : 0;
    }
    return this.session_offset_s + (timestamp_s - this.first_timestamp_s);
  }

  feed(timestamp_s, frame_json, depth_m) {
    const t_s = this.sessionTime(timestamp_s);
    this.last_timestamp_s = timestamp_s;
    // Confidence is left empty: WebXR gives none, and the engine then treats every depth as high confidence.
    this.sink.frame(t_s, frame_json, depth_m, null);
    this.counts.frames_fed += 1;
    if (depth_m) this.counts.depth_frames_fed += 1;
    return t_s;
  }

  noteDepth(t_s, had_depth) {
    if (!this.features.depth_sensing) return;
    if (had_depth) {
      this.last_depth_t_s = t_s;
      return;
    }
    const since_s = t_s - (this.last_depth_t_s ?? this.session_offset_s);
    if (!this.depth_silence_reported && since_s >= DEPTH_SILENCE_REPORT_S) {
      this.depth_silence_reported = true;
      this.setState(this.state, MESSAGES.depthSilent);
    }
  }

  readHitTest(frame, world_from_camera) {
    if (!this.hitTestSource) return;
    let results;
    try {
      results = frame.getHitTestResults(this.hitTestSource);
    } catch {
      return; // no results for this frame (the source is new); not an error
    }
    const pose = results?.[0]?.getPose(this.refSpace);
    if (!pose) return;
    const { position: p, orientation: q } = pose.transform;
    // A hit pose's +y axis is the surface normal; its world y component is 1 - 2(qx^2 + qz^2).
    const normal_up = 1 - 2 * (q.x * q.x + q.z * q.z);
    const below_camera_m = world_from_camera.position_m[1] - p.y;
    const floor = normal_up > 0.9 && below_camera_m >= FLOOR_BELOW_CAMERA_M;
    this.latestHit = { timestamp_s: this.last_timestamp_s, position_m: [p.x, p.y, p.z], normal_up, below_camera_m, floor };
    if (floor && !this.floor_found) {
      this.floor_found = true;
      this.setState(this.state, MESSAGES.floorFound);
    }
  }

  runDetector(frame, view, timestamp_s, t_s) {
    if (this.detector_busy) return; // one detection at a time: a slow detector skips frames, never queues them
    let result;
    try {
      result = this.detector(frame, view, { timestamp_s, t_s, session: this.xrSession, gl: this.gl, refSpace: this.refSpace });
    } catch (e) {
      this.detectorError(e);
      return;
    }
    if (result && typeof result.then === 'function') {
      this.detector_busy = true;
      // Answers that arrive later are timed by the sink (now), still naming the frame they saw.
      Promise.resolve(result)
        .then((r) => this.feedDetections(r, timestamp_s, undefined), (e) => this.detectorError(e))
        .finally(() => {
          this.detector_busy = false;
        });
    } else {
      this.feedDetections(result, timestamp_s, t_s);
    }
  }

  feedDetections(result, frame_timestamp_s, t_s) {
    if (result === null || result === undefined || this.state === 'ended') return;
    const items = Array.isArray(result) ? result : result.items;
    if (!Array.isArray(items)) {
      this.detectorError(new TypeError('it returned something that is not a list of detections'));
      return;
    }
    try {
      this.sink.input(t_s, { type: 'detections', frame_timestamp_s, items });
      this.counts.detections_fed += 1;
    } catch (e) {
      this.detectorError(e);
    }
  }

  clearLayer() {
    // Nothing is drawn; clearing keeps the layer transparent over the camera image.
    const gl = this.gl;
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.baseLayer.framebuffer);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT);
  }

  // --- events -------------------------------------------------------------------------------

  onXrVisibility() {
    const visibility = this.xrSession?.visibilityState;
    this.xr_hidden = visibility === 'hidden';
    if (visibility === 'visible-blurred' && this.state === 'running') {
      this.setState('running', MESSAGES.blurred);
      return;
    }
    this.updatePaused();
  }

  onDocumentVisibility() {
    this.document_hidden = Boolean(this.win.document?.hidden);
    this.updatePaused();
  }

  updatePaused() {
    const hidden = this.xr_hidden || this.document_hidden;
    if (hidden && this.state === 'running') this.setState('paused', MESSAGES.paused);
    else if (!hidden && this.state === 'paused') this.setState('running', MESSAGES.resumed);
  }

  onSessionEnd() {
    const message = this.end_message ?? (this.stopping ? MESSAGES.stopped : MESSAGES.endedBySystem);
    this.cleanUp();
    this.setState('ended', message);
  }

  async endXrSession() {
    const xrSession = this.xrSession;
    if (!xrSession) return;
    try {
      await xrSession.end();
    } catch {
      // Already ended (InvalidStateError): the end event has done, or will do, the clean-up.
    }
    // Some runtimes resolve end() before (or without) the end event; finish here once.
    if (this.xrSession === xrSession) this.onSessionEnd();
  }

  cleanUp() {
    const xrSession = this.xrSession;
    this.xrSession = null;
    if (xrSession) {
      xrSession.removeEventListener('end', this.onSessionEnd);
      xrSession.removeEventListener('visibilitychange', this.onXrVisibility);
    }
    this.win.document?.removeEventListener('visibilitychange', this.onDocumentVisibility);
    try {
      this.hitTestSource?.cancel?.();
    } catch {
      // Cancelling a source of an ended session may throw; it is gone either way.
    }
    this.hitTestSource = null;
    this.refSpace = null;
    this.baseLayer = null;
    this.gl = null;
  }

  // --- reporting ----------------------------------------------------------------------------

  setState(state, message) {
    this.state = state;
    callSafely(this.onStateCallback, { state, message, ...this.features, floor_found: this.floor_found });
  }

  /** `fatal`: AR did not start or cannot go on; otherwise one frame or the detector failed and frames still flow. */
  error(message, { fatal, cause = undefined }) {
    callSafely(this.onErrorCallback, message, { fatal, cause });
  }

  frameError(e) {
    this.counts.frame_errors += 1;
    const text = errorText(e);
    if (this.frame_errors.has(text) || this.frame_errors.size >= MAX_FRAME_ERRORS_REPORTED) return;
    this.frame_errors.add(text);
    this.error(`A camera frame could not be read: ${text}.`, { fatal: false, cause: e });
  }

  detectorError(e) {
    this.counts.detector_errors += 1;
    // Once per session: a broken detector fails on every frame.
    if (this.counts.detector_errors === 1) this.error(`The object detector failed: ${errorText(e)}.`, { fatal: false, cause: e });
  }
}

// ---------------------------------------------------------------------------------------------
// Helpers

function noFeatures() {
  return { depth_sensing: false, hit_test: false, dom_overlay: false, camera_access: false };
}

class SetupError extends Error {
  constructor(message, cause) {
    super(message);
    this.cause = cause;
  }
}

/** The features the session granted, or null when the browser does not say (older Chrome). */
function grantedFeatures(xrSession) {
  const f = safeGet(() => xrSession.enabledFeatures);
  return Array.isArray(f) || (f && typeof f.includes === 'function') ? Array.from(f) : null;
}

function depthGranted(xrSession, granted) {
  if (granted) return granted.includes('depth-sensing');
  // Without enabledFeatures, depthUsage tells: it throws on a session without depth sensing.
  return safeGet(() => xrSession.depthUsage) === 'cpu-optimized';
}

function formatFromSize(info) {
  const bytes = info.data?.byteLength ?? 0;
  return bytes === info.width * info.height * 4 ? 'float32' : 'luminance-alpha';
}

function safeGet(read) {
  try {
    return read();
  } catch {
    return undefined;
  }
}

function requestErrorMessage(e) {
  switch (e?.name) {
    case 'NotSupportedError':
      return MESSAGES.notSupported;
    case 'SecurityError':
    case 'NotAllowedError':
      return MESSAGES.notAllowed;
    case 'InvalidStateError':
      return MESSAGES.otherSession;
    default:
      return `AR could not start: ${errorText(e)}.`;
  }
}

function errorText(e) {
  const text = e instanceof Error || (e && typeof e.message === 'string') ? e.message : String(e);
  return text.replace(/[.\s]+$/, '') || 'unknown error';
}

function callSafely(callback, ...args) {
  try {
    callback?.(...args);
  } catch (e) {
    // A broken callback must not stop the frame loop; the console is the only place left to say so.
    console.error('webxr.js: a callback threw', e);
  }
}
