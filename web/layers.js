// The default layers of the top-down view, bottom to top. Each is `{ id, draw(ctx, view, snapshot, theme) }`
// (see map-view.js). Keep each one self-contained so new ones slot in between.

import { horizontalFacing, niceLength, rotate } from './geometry.js';

export function defaultLayers() {
  return [gridLayer, occupancyLayer, pointsLayer, entitiesLayer, targetLayer, routeLayer, trailLayer, detectionsLayer, poseLayer, scaleBarLayer, compassLayer];
}

/** A metric grid whose spacing follows the zoom (1, 2 or 5 x 10^k m). */
export const gridLayer = {
  id: 'grid',
  draw(ctx, view, _snap, theme) {
    const step = niceLength((80 * view.dpr) / view.pxPerM);
    const [x0, z0] = view.toWorld(0, 0);
    const [x1, z1] = view.toWorld(view.width, view.height);
    ctx.strokeStyle = theme.grid;
    ctx.lineWidth = 1 * view.dpr;
    ctx.beginPath();
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
      const [sx] = view.toScreen(x, 0);
      ctx.moveTo(Math.round(sx) + 0.5, 0);
      ctx.lineTo(Math.round(sx) + 0.5, view.height);
    }
    for (let z = Math.ceil(z0 / step) * step; z <= z1; z += step) {
      const [, sy] = view.toScreen(0, z);
      ctx.moveTo(0, Math.round(sy) + 0.5);
      ctx.lineTo(view.width, Math.round(sy) + 0.5);
    }
    ctx.stroke();
  },
};

// Colours of the engine's grid codes (0 unknown, 1 free, 2 obstacle, 3 drop-off, 4 too close to
// pass); unknown is left transparent so the metric grid shows through.
const OCCUPANCY_THEME_KEYS = [null, 'free', 'obstacle', 'dropOff', 'tooClose'];

/** The engine's traversability grid: free floor, obstacles, drop-offs and the body-radius margin. */
export const occupancyLayer = {
  id: 'occupancy',
  canvas: null,
  painted: null,
  draw(ctx, view, snap, theme) {
    const m = snap?.map;
    const cells = snap?.grid_cells;
    if (!m || !cells || !m.grid_width || cells.length !== m.grid_width * m.grid_height) return;
    const key = `${m.grid_revision}:${m.grid_width}x${m.grid_height}:${theme.free}`;
    if (this.painted !== key) {
      this.painted = key;
      this.canvas ??= document.createElement('canvas');
      this.canvas.width = m.grid_width;
      this.canvas.height = m.grid_height;
      const c2 = this.canvas.getContext('2d');
      const img = c2.createImageData(m.grid_width, m.grid_height);
      const rgba = OCCUPANCY_THEME_KEYS.map((k) => (k ? parseColour(theme[k]) : [0, 0, 0, 0]));
      for (let i = 0; i < cells.length; i++) {
        const c = rgba[cells[i]] ?? rgba[0];
        img.data.set(c, i * 4);
      }
      c2.putImageData(img, 0, 0);
    }
    // Grid column i is world x, row j is world z; the view maps +z down the screen like rows.
    const [sx, sy] = view.toScreen(m.grid_origin_m[0], m.grid_origin_m[1]);
    const size = m.grid_cell_m * view.pxPerM;
    ctx.imageSmoothingEnabled = false;
    ctx.globalAlpha = 0.85;
    ctx.drawImage(this.canvas, sx, sy, m.grid_width * size, m.grid_height * size);
  },
};

/** Grounded entities: footprints with their label; candidates and rejected ones marked. */
export const entitiesLayer = {
  id: 'entities',
  draw(ctx, view, snap, theme) {
    const entities = snap?.ground?.entities ?? [];
    ctx.font = `${11 * view.dpr}px system-ui, sans-serif`;
    ctx.lineWidth = 1 * view.dpr;
    for (const e of entities) {
      if (e.hits < 3 || e.status === 'target') continue;
      const [x0, z0] = view.toScreen(e.min_m[0], e.min_m[2]);
      const [x1, z1] = view.toScreen(e.max_m[0], e.max_m[2]);
      const s = Math.max(3 * view.dpr, x1 - x0);
      ctx.strokeStyle = theme.detection;
      ctx.setLineDash(e.status === 'rejected' ? [2 * view.dpr, 2 * view.dpr] : []);
      ctx.strokeRect((x0 + x1) / 2 - s / 2, (z0 + z1) / 2 - s / 2, s, s);
      if (e.status === 'candidate' || e.status === 'rejected') {
        ctx.fillStyle = theme.text;
        const mark = e.status === 'candidate' ? '?' : '×';
        ctx.fillText(`${e.label} ${mark}`, x1 + 3 * view.dpr, z0);
      }
    }
    ctx.setLineDash([]);
  },
};

/** The locked target's footprint and the region within reach of it (where the route ends). */
export const targetLayer = {
  id: 'target',
  draw(ctx, view, snap, theme) {
    const t = snap?.target;
    if (!t) return;
    const reach = snap.walk?.reach_m ?? 0;
    const [x0, z0] = view.toScreen(t.min_m[0], t.min_m[2]);
    const [x1, z1] = view.toScreen(t.max_m[0], t.max_m[2]);
    const r = reach * view.pxPerM;
    ctx.strokeStyle = theme.target;
    ctx.lineWidth = 1.5 * view.dpr;
    ctx.setLineDash([4 * view.dpr, 3 * view.dpr]);
    ctx.beginPath();
    // The box grown by the reach: a rounded rectangle (Minkowski sum with a disc).
    ctx.roundRect(x0 - r, z0 - r, x1 - x0 + 2 * r, z1 - z0 + 2 * r, r);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = theme.target;
    const s = Math.max(4 * view.dpr, x1 - x0);
    ctx.fillRect((x0 + x1) / 2 - s / 2, (z0 + z1) / 2 - s / 2, s, s);
    ctx.font = `${12 * view.dpr}px system-ui, sans-serif`;
    ctx.fillText(t.label, x1 + r + 4 * view.dpr, z0);
  },
};

/** The planned route: straight segments from the user to the standing spot. */
export const routeLayer = {
  id: 'route',
  draw(ctx, view, snap, theme) {
    const pts = snap?.walk?.route?.waypoints_m;
    if (!pts || pts.length < 2) return;
    ctx.strokeStyle = theme.route;
    ctx.fillStyle = theme.route;
    ctx.lineWidth = 3 * view.dpr;
    ctx.lineJoin = 'round';
    if (!snap.walk.route.reaches_target) ctx.setLineDash([6 * view.dpr, 4 * view.dpr]);
    ctx.beginPath();
    pts.forEach((p, i) => {
      const [sx, sy] = view.toScreen(p[0], p[1]);
      if (i === 0) ctx.moveTo(sx, sy);
      else ctx.lineTo(sx, sy);
    });
    ctx.stroke();
    ctx.setLineDash([]);
    for (const p of pts.slice(1)) {
      const [sx, sy] = view.toScreen(p[0], p[1]);
      ctx.beginPath();
      ctx.arc(sx, sy, 3.5 * view.dpr, 0, 2 * Math.PI);
      ctx.fill();
    }
  },
};

/** `#rrggbb` (as the CSS custom properties give it) to `[r, g, b, 255]`. */
function parseColour(hex) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex.trim());
  return m ? [parseInt(m[1], 16), parseInt(m[2], 16), parseInt(m[3], 16), 255] : [136, 136, 136, 255];
}

/** Depth points seen so far; those above chest height are tinted so furniture tops and walls read apart. */
export const pointsLayer = {
  id: 'points',
  draw(ctx, view, snap, theme) {
    const points = snap?.points_world_m;
    if (!points || points.length === 0) return;
    const size = Math.max(1.5 * view.dpr, Math.min(4 * view.dpr, 0.05 * view.pxPerM));
    const half = size / 2;
    const cameraY = snap.world_from_camera?.position_m?.[1];
    const highY = Number.isFinite(cameraY) ? cameraY : Infinity;
    ctx.globalAlpha = 0.75;
    ctx.fillStyle = theme.points;
    for (const p of points) {
      if (p[1] >= highY) continue;
      const [sx, sy] = view.toScreen(p[0], p[2]);
      ctx.fillRect(sx - half, sy - half, size, size);
    }
    ctx.fillStyle = theme.pointsHigh;
    for (const p of points) {
      if (p[1] < highY) continue;
      const [sx, sy] = view.toScreen(p[0], p[2]);
      ctx.fillRect(sx - half, sy - half, size, size);
    }
  },
};

/** Where the camera has been. */
export const trailLayer = {
  id: 'trail',
  draw(ctx, view, snap, theme) {
    const trail = snap?.trail_world_m;
    if (!trail || trail.length < 1) return;
    ctx.strokeStyle = theme.trail;
    ctx.fillStyle = theme.trail;
    ctx.lineWidth = 2.5 * view.dpr;
    ctx.lineJoin = 'round';
    ctx.lineCap = 'round';
    ctx.beginPath();
    trail.forEach((p, i) => {
      const [sx, sy] = view.toScreen(p[0], p[2]);
      if (i === 0) ctx.moveTo(sx, sy);
      else ctx.lineTo(sx, sy);
    });
    const pos = snap.world_from_camera?.position_m;
    if (pos) ctx.lineTo(...view.toScreen(pos[0], pos[2]));
    ctx.stroke();
    // Start of the trail.
    const [s0x, s0y] = view.toScreen(trail[0][0], trail[0][2]);
    ctx.beginPath();
    ctx.arc(s0x, s0y, 3.5 * view.dpr, 0, Math.PI * 2);
    ctx.fill();
  },
};

/**
 * The detector's latest boxes as bearings: a dashed ray from the camera through each box centre,
 * labelled at its end. The boxes are 2D, so a ray says which way, not how far.
 */
export const detectionsLayer = {
  id: 'detections',
  draw(ctx, view, snap, theme) {
    const items = snap?.detections?.items;
    const pose = snap?.world_from_camera;
    const k = snap?.intrinsics;
    if (!items?.length || !pose || !k || !(k.fx > 0) || !(k.fy > 0)) return;
    const [sx, sy] = view.toScreen(pose.position_m[0], pose.position_m[2]);
    const d = view.dpr;
    const reach = Math.max(90 * d, 2.5 * view.pxPerM);
    ctx.strokeStyle = theme.detection;
    ctx.fillStyle = theme.detection;
    ctx.lineWidth = 2 * d;
    ctx.setLineDash([6 * d, 4 * d]);
    ctx.font = `${12 * d}px system-ui, sans-serif`;
    ctx.textBaseline = 'middle';
    const placed = []; // label anchors so far, to keep labels of close bearings apart
    const lineH = 14 * d;
    for (const item of items) {
      const dir = detectionBearing(item, pose, k);
      if (!dir) continue;
      const ex = sx + dir[0] * reach;
      const ey = sy + dir[1] * reach;
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.lineTo(ex, ey);
      ctx.stroke();
      const lx = ex + (dir[0] >= 0 ? 4 : -4) * d;
      let ly = ey;
      while (placed.some(([px, py]) => Math.abs(px - lx) < 60 * d && Math.abs(py - ly) < lineH)) ly += lineH;
      placed.push([lx, ly]);
      ctx.textAlign = dir[0] >= 0 ? 'left' : 'right';
      ctx.fillText(item.label, lx, ly);
    }
  },
};

/** Horizontal world direction [dx, dz] (unit) through a box centre, or null. */
export function detectionBearing(item, pose, k) {
  const [x0, y0, x1, y1] = item.box_norm;
  const u = ((x0 + x1) / 2) * k.width_px;
  const v = ((y0 + y1) / 2) * k.height_px;
  // Pixel to camera (ARKit axes): x right, y up, the camera looks along -z.
  const ray = [(u - k.cx) / k.fx, -(v - k.cy) / k.fy, -1];
  const w = rotate(normalised(pose.orientation_xyzw), ray);
  const len = Math.hypot(w[0], w[2]);
  return len > 1e-6 ? [w[0] / len, w[2] / len] : null;
}

function normalised(q) {
  const n = Math.hypot(q[0], q[1], q[2], q[3]) || 1;
  return [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
}

/** The current pose: a dot, the horizontal field of view, and a heading arrow. */
export const poseLayer = {
  id: 'pose',
  draw(ctx, view, snap, theme) {
    const pose = snap?.world_from_camera;
    if (!pose) return;
    const [sx, sy] = view.toScreen(pose.position_m[0], pose.position_m[2]);
    const facing = horizontalFacing(pose);
    const d = view.dpr;
    if (facing) {
      const angle = Math.atan2(facing[1], facing[0]); // screen angle: +x right, +z down
      const k = snap.intrinsics;
      const halfFov = k ? Math.atan2(k.width_px / 2, k.fx) : Math.PI / 5;
      const reach = Math.max(60 * d, 1.5 * view.pxPerM);
      ctx.fillStyle = theme.fov;
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.arc(sx, sy, reach, angle - halfFov, angle + halfFov);
      ctx.closePath();
      ctx.fill();

      const len = 26 * d;
      const tipX = sx + facing[0] * len;
      const tipY = sy + facing[1] * len;
      ctx.strokeStyle = theme.pose;
      ctx.fillStyle = theme.pose;
      ctx.lineWidth = 3 * d;
      ctx.lineCap = 'round';
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.lineTo(tipX, tipY);
      ctx.stroke();
      const head = 9 * d;
      ctx.beginPath();
      ctx.moveTo(tipX + facing[0] * head * 0.6, tipY + facing[1] * head * 0.6);
      ctx.lineTo(tipX - facing[1] * head * 0.6 - facing[0] * head * 0.4, tipY + facing[0] * head * 0.6 - facing[1] * head * 0.4);
      ctx.lineTo(tipX + facing[1] * head * 0.6 - facing[0] * head * 0.4, tipY - facing[0] * head * 0.6 - facing[1] * head * 0.4);
      ctx.closePath();
      ctx.fill();
    }
    ctx.fillStyle = theme.pose;
    ctx.strokeStyle = theme.bg;
    ctx.lineWidth = 2 * d;
    ctx.beginPath();
    ctx.arc(sx, sy, 7 * d, 0, Math.PI * 2);
    ctx.fill();
    ctx.stroke();
    if (snap.tracking && snap.tracking !== 'normal') {
      ctx.strokeStyle = theme.pose;
      ctx.setLineDash([4 * d, 4 * d]);
      ctx.beginPath();
      ctx.arc(sx, sy, 14 * d, 0, Math.PI * 2);
      ctx.stroke();
    }
  },
};

/** A scale bar in the bottom-left corner (screen space). */
export const scaleBarLayer = {
  id: 'scale-bar',
  draw(ctx, view, _snap, theme) {
    const d = view.dpr;
    const metres = niceLength((view.width * 0.22) / view.pxPerM);
    const px = metres * view.pxPerM;
    const x0 = 16 * d;
    const y0 = view.height - 18 * d;
    ctx.fillStyle = theme.bg;
    ctx.globalAlpha = 0.8;
    ctx.fillRect(x0 - 6 * d, y0 - 24 * d, px + 12 * d, 34 * d);
    ctx.globalAlpha = 1;
    ctx.strokeStyle = theme.text;
    ctx.lineWidth = 2 * d;
    ctx.beginPath();
    ctx.moveTo(x0, y0 - 6 * d);
    ctx.lineTo(x0, y0);
    ctx.lineTo(x0 + px, y0);
    ctx.lineTo(x0 + px, y0 - 6 * d);
    ctx.stroke();
    ctx.fillStyle = theme.text;
    ctx.font = `${13 * d}px system-ui, sans-serif`;
    ctx.textBaseline = 'bottom';
    ctx.fillText(formatMetres(metres), x0, y0 - 8 * d);
  },
};

/** "Forward" marker: which way -z (forward of the start pose) points on screen. */
export const compassLayer = {
  id: 'compass',
  draw(ctx, view, _snap, theme) {
    const d = view.dpr;
    const x = view.width - 22 * d;
    const y = 16 * d;
    ctx.strokeStyle = theme.text;
    ctx.fillStyle = theme.text;
    ctx.lineWidth = 2 * d;
    ctx.beginPath();
    ctx.moveTo(x, y + 30 * d);
    ctx.lineTo(x, y + 4 * d);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.lineTo(x - 5 * d, y + 9 * d);
    ctx.lineTo(x + 5 * d, y + 9 * d);
    ctx.closePath();
    ctx.fill();
    ctx.font = `${12 * d}px system-ui, sans-serif`;
    ctx.textAlign = 'right';
    ctx.textBaseline = 'top';
    ctx.fillText('−z', x - 8 * d, y + 2 * d);
  },
};

function formatMetres(m) {
  return m >= 1 ? `${m} m` : `${Math.round(m * 100)} cm`;
}
