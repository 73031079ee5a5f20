//! The 2D traversability grid: one cell per 5 cm voxel column, classified from the voxels
//! between the floor and head height, inflated by the body radius, with the distance to the
//! nearest obstacle kept for the planner's clearance cost.
//!
//! Unknown, free and blocked stay apart: the planner may cross unknown space (the map is never
//! complete), but guidance can tell the user when the route ahead has not been seen yet.
//! Only block columns the voxel map reports changed are re-derived.


use super::voxel::{Occupancy, VoxelMap, BLOCK_SIDE, VOXEL_M};

/// Cell size in metres (one voxel column).
pub const CELL_M: f32 = VOXEL_M;
/// Something standing at least this far above the floor is an obstacle (below: thresholds,
/// cables, rug edges, floor noise).
pub const OBSTACLE_MIN_ABOVE_FLOOR_M: f32 = 0.10;
/// Space is needed this far above the head.
pub const HEAD_MARGIN_M: f32 = 0.05;
/// Half of a floor band around the floor height in which returns count as floor.
pub const FLOOR_BAND_M: f32 = 0.075;
/// A return or a cleared ray this far below the floor, with no floor seen in the column, is a drop-off.
pub const DROP_BELOW_FLOOR_M: f32 = 0.15;
/// Body radius: half the shoulder breadth (0.23 of stature, Winter) plus a margin for sway.
pub const SHOULDER_HALF_RATIO: f32 = 0.115;
pub const BODY_MARGIN_M: f32 = 0.05;
/// Distances to obstacles are computed up to this far (the clearance cost's reach).
pub const MAX_CLEARANCE_M: f32 = 1.0;
/// New space around a growing grid, in cells, so growth is rare.
const GROW_MARGIN_CELLS: i32 = 40;
/// Largest grid side accepted (200 m); columns beyond are ignored.
const MAX_SIDE_CELLS: i32 = 4000;

/// What the sensors say about a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum CellClass {
    Unknown = 0,
    Free = 1,
    /// Something between the floor + 10 cm and head height.
    Obstacle = 2,
    /// No floor, but returns well below it: stairs down, a ledge.
    DropOff = 3,
}

impl CellClass {
    pub fn is_blocking(self) -> bool {
        matches!(self, CellClass::Obstacle | CellClass::DropOff)
    }
}

/// Body radius for a person of this height.
pub fn body_radius_m(user_height_m: f32) -> f32 {
    SHOULDER_HALF_RATIO * user_height_m + BODY_MARGIN_M
}

/// The grid in world x (columns) and z (rows); cell (i, j) spans
/// x in [(origin_x + i) * CELL_M, ...) and z in [(origin_z + j) * CELL_M, ...).
#[derive(Debug, Clone, Default)]
pub struct TraversabilityGrid {
    origin_cell: (i32, i32),
    width: i32,
    height: i32,
    class: Vec<CellClass>,
    /// Distance from the cell centre to the nearest blocking cell centre, capped.
    clearance_m: Vec<f32>,
    /// Cells whose class changed since the distances were last brought up to date:
    /// (min x, min z, max x, max z) in grid cells.
    dirty: Option<(i32, i32, i32, i32)>,
    /// Bumped on every change, so consumers (the planner, the drawing) know to refresh.
    revision: u64,
}

/// Summary counts for tests and the developer view.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GridCounts {
    pub unknown: u32,
    pub free: u32,
    pub obstacle: u32,
    pub drop_off: u32,
}

impl TraversabilityGrid {
    pub fn width(&self) -> u32 {
        self.width as u32
    }
    pub fn height(&self) -> u32 {
        self.height as u32
    }
    /// World (x, z) of the grid's corner cell (its minimum corner), metres.
    pub fn origin_m(&self) -> (f32, f32) {
        (self.origin_cell.0 as f32 * CELL_M, self.origin_cell.1 as f32 * CELL_M)
    }
    pub fn revision(&self) -> u64 {
        self.revision
    }
    pub fn classes(&self) -> &[CellClass] {
        &self.class
    }
    pub fn clearances_m(&self) -> &[f32] {
        &self.clearance_m
    }

    /// A grid from given classes (row-major, rows along +z) with its clearances computed: for
    /// tests, benchmarks and hosts that bring their own floor plan. `None` if the sizes disagree.
    pub fn from_classes(origin_cell: (i32, i32), width: u32, height: u32, classes: Vec<CellClass>) -> Option<TraversabilityGrid> {
        let n = width as usize * height as usize;
        if classes.len() != n || width as i32 > MAX_SIDE_CELLS || height as i32 > MAX_SIDE_CELLS || n == 0 {
            return None;
        }
        let mut g = TraversabilityGrid {
            origin_cell,
            width: width as i32,
            height: height as i32,
            class: classes,
            clearance_m: vec![MAX_CLEARANCE_M; n],
            dirty: Some((0, 0, width as i32 - 1, height as i32 - 1)),
            revision: 1,
        };
        g.refresh_clearance();
        Some(g)
    }

    /// Grid cell holding a world (x, z) position, if inside.
    pub fn cell_of(&self, x_m: f32, z_m: f32) -> Option<(u32, u32)> {
        let i = (x_m / CELL_M).floor() as i64 - self.origin_cell.0 as i64;
        let j = (z_m / CELL_M).floor() as i64 - self.origin_cell.1 as i64;
        (i >= 0 && j >= 0 && i < self.width as i64 && j < self.height as i64).then_some((i as u32, j as u32))
    }

    /// World (x, z) of a cell centre.
    pub fn centre_m(&self, i: u32, j: u32) -> (f32, f32) {
        (((self.origin_cell.0 + i as i32) as f32 + 0.5) * CELL_M, ((self.origin_cell.1 + j as i32) as f32 + 0.5) * CELL_M)
    }

    pub fn class_at(&self, i: u32, j: u32) -> CellClass {
        self.idx(i as i32, j as i32).and_then(|k| self.class.get(k).copied()).unwrap_or(CellClass::Unknown)
    }

    pub fn clearance_at_m(&self, i: u32, j: u32) -> f32 {
        self.idx(i as i32, j as i32).and_then(|k| self.clearance_m.get(k).copied()).unwrap_or(0.0)
    }

    pub fn counts(&self) -> GridCounts {
        let mut c = GridCounts::default();
        for &k in &self.class {
            match k {
                CellClass::Unknown => c.unknown += 1,
                CellClass::Free => c.free += 1,
                CellClass::Obstacle => c.obstacle += 1,
                CellClass::DropOff => c.drop_off += 1,
            }
        }
        c
    }

    fn idx(&self, i: i32, j: i32) -> Option<usize> {
        (i >= 0 && j >= 0 && i < self.width && j < self.height).then(|| (j * self.width + i) as usize)
    }

    /// Make sure the world cells [x0, x1) x [z0, z1) are inside the grid; false if that would
    /// make it larger than allowed.
    fn ensure(&mut self, x0: i32, z0: i32, x1: i32, z1: i32) -> bool {
        let (ox, oz) = self.origin_cell;
        if self.width > 0 && x0 >= ox && z0 >= oz && x1 <= ox + self.width && z1 <= oz + self.height {
            return true;
        }
        let (nx0, nz0, nx1, nz1) = if self.width == 0 {
            (x0 - GROW_MARGIN_CELLS, z0 - GROW_MARGIN_CELLS, x1 + GROW_MARGIN_CELLS, z1 + GROW_MARGIN_CELLS)
        } else {
            (
                if x0 < ox { x0 - GROW_MARGIN_CELLS } else { ox },
                if z0 < oz { z0 - GROW_MARGIN_CELLS } else { oz },
                if x1 > ox + self.width { x1 + GROW_MARGIN_CELLS } else { ox + self.width },
                if z1 > oz + self.height { z1 + GROW_MARGIN_CELLS } else { oz + self.height },
            )
        };
        let (w, h) = (nx1 - nx0, nz1 - nz0);
        if w > MAX_SIDE_CELLS || h > MAX_SIDE_CELLS {
            return false;
        }
        let mut class = vec![CellClass::Unknown; (w * h) as usize];
        let mut clearance = vec![MAX_CLEARANCE_M; (w * h) as usize];
        for j in 0..self.height {
            for i in 0..self.width {
                let (src, dst) = ((j * self.width + i) as usize, ((j + oz - nz0) * w + (i + ox - nx0)) as usize);
                if let (Some(c), Some(d)) = (self.class.get(src), self.clearance_m.get(src)) {
                    class[dst] = *c;
                    clearance[dst] = *d;
                }
            }
        }
        if let Some((a, b, c, d)) = self.dirty {
            self.dirty = Some((a + ox - nx0, b + oz - nz0, c + ox - nx0, d + oz - nz0));
        }
        self.origin_cell = (nx0, nz0);
        self.width = w;
        self.height = h;
        self.class = class;
        self.clearance_m = clearance;
        true
    }

    /// Re-derive the cells of these block columns from the voxel map.
    pub fn update_columns(&mut self, map: &VoxelMap, columns: &[(i32, i32)], floor_y_m: f32, user_height_m: f32) {
        let bands = Bands::new(floor_y_m, user_height_m);
        for &(bx, bz) in columns {
            let (x0, z0) = (bx * BLOCK_SIDE, bz * BLOCK_SIDE);
            if !self.ensure(x0, z0, x0 + BLOCK_SIDE, z0 + BLOCK_SIDE) {
                continue;
            }
            for (k, class) in classify_block_column(map, (bx, bz), &bands).into_iter().enumerate() {
                let (dx, dz) = (k as i32 % BLOCK_SIDE, k as i32 / BLOCK_SIDE);
                let (i, j) = (x0 + dx - self.origin_cell.0, z0 + dz - self.origin_cell.1);
                if let Some(k) = self.idx(i, j) {
                    if self.class[k] != class {
                        self.class[k] = class;
                        self.mark_dirty(i, j);
                    }
                }
            }
        }
        self.refresh_clearance();
    }

    fn mark_dirty(&mut self, i: i32, j: i32) {
        self.dirty = Some(match self.dirty {
            None => (i, j, i, j),
            Some((a, b, c, d)) => (a.min(i), b.min(j), c.max(i), d.max(j)),
        });
        self.revision += 1;
    }

    /// Bring clearance up to date around what changed: a two-pass 8-neighbour chamfer (weights
    /// 1 and sqrt 2, within 8% of Euclidean) over the changed box grown by the clearance reach,
    /// reading obstacles up to twice that reach away.
    fn refresh_clearance(&mut self) {
        let Some((a, b, c, d)) = self.dirty.take() else { return };
        let reach = (MAX_CLEARANCE_M / CELL_M).ceil() as i32;
        let (x0, z0) = ((a - 2 * reach).max(0), (b - 2 * reach).max(0));
        let (x1, z1) = ((c + 2 * reach).min(self.width - 1), (d + 2 * reach).min(self.height - 1));
        if x1 < x0 || z1 < z0 {
            return;
        }
        let (w, h) = ((x1 - x0 + 1) as usize, (z1 - z0 + 1) as usize);
        let cap = MAX_CLEARANCE_M / CELL_M;
        let mut dist = vec![cap; w * h];
        for j in 0..h {
            for i in 0..w {
                if let Some(k) = self.idx(x0 + i as i32, z0 + j as i32) {
                    if self.class[k].is_blocking() {
                        dist[j * w + i] = 0.0;
                    }
                }
            }
        }
        const D: f32 = std::f32::consts::SQRT_2;
        let get = |dist: &[f32], i: isize, j: isize| -> f32 {
            if i < 0 || j < 0 || i >= w as isize || j >= h as isize {
                cap
            } else {
                dist[j as usize * w + i as usize]
            }
        };
        for j in 0..h as isize {
            for i in 0..w as isize {
                let m = get(&dist, i - 1, j).min(get(&dist, i, j - 1)) + 1.0;
                let n = get(&dist, i - 1, j - 1).min(get(&dist, i + 1, j - 1)) + D;
                let k = j as usize * w + i as usize;
                dist[k] = dist[k].min(m).min(n);
            }
        }
        for j in (0..h as isize).rev() {
            for i in (0..w as isize).rev() {
                let m = get(&dist, i + 1, j).min(get(&dist, i, j + 1)) + 1.0;
                let n = get(&dist, i + 1, j + 1).min(get(&dist, i - 1, j + 1)) + D;
                let k = j as usize * w + i as usize;
                dist[k] = dist[k].min(m).min(n);
            }
        }
        // Write back only where every obstacle that matters was inside the window.
        for zz in (b - reach).max(0)..=(d + reach).min(self.height - 1) {
            for xx in (a - reach).max(0)..=(c + reach).min(self.width - 1) {
                let (i, j) = ((xx - x0) as usize, (zz - z0) as usize);
                if let (Some(k), Some(&dd)) = (self.idx(xx, zz), dist.get(j * w + i)) {
                    self.clearance_m[k] = (dd * CELL_M).min(MAX_CLEARANCE_M);
                }
            }
        }
    }
}

/// Voxel layers that matter for one column, from the floor height and the user's height.
struct Bands {
    floor_lo: i32,
    floor_hi: i32,
    obstacle_lo: i32,
    obstacle_hi: i32,
    drop_below: i32,
}

impl Bands {
    fn new(floor_y_m: f32, user_height_m: f32) -> Bands {
        let layer = |y_m: f32| (y_m / VOXEL_M).floor() as i32;
        let floor_hi = layer(floor_y_m + FLOOR_BAND_M);
        Bands {
            floor_lo: layer(floor_y_m - FLOOR_BAND_M),
            floor_hi,
            // The first layer wholly `OBSTACLE_MIN_ABOVE_FLOOR_M` above the floor estimate, and
            // above the floor band. The estimate is a layer's middle, so the layer holding
            // estimate + 10 cm may begin only 5 cm above the real floor, where a polished
            // floor's range noise at 1-2 m reaches hundreds of times a second: scattered
            // obstacle cells that blocked direct routes (docs/walking.md).
            obstacle_lo: (((floor_y_m + OBSTACLE_MIN_ABOVE_FLOOR_M) / VOXEL_M).ceil() as i32).max(floor_hi + 1),
            obstacle_hi: layer(floor_y_m + user_height_m + HEAD_MARGIN_M),
            drop_below: layer(floor_y_m - DROP_BELOW_FLOOR_M),
        }
    }
}

/// What one voxel column holds, gathered in a single pass over its block column.
#[derive(Clone, Copy, Default)]
struct ColumnFlags {
    obstacle: bool,
    floor: bool,
    known_below: bool,
}

/// Classes of the 8x8 voxel columns of a block column, index `dz * 8 + dx`.
fn classify_block_column(map: &VoxelMap, column: (i32, i32), bands: &Bands) -> [CellClass; (BLOCK_SIDE * BLOCK_SIDE) as usize] {
    let mut flags = [ColumnFlags::default(); (BLOCK_SIDE * BLOCK_SIDE) as usize];
    let (x0, z0) = (column.0 * BLOCK_SIDE, column.1 * BLOCK_SIDE);
    map.for_each_known_in_column(column, |vx, vy, vz, occ| {
        let Some(f) = flags.get_mut(((vz - z0) * BLOCK_SIDE + (vx - x0)) as usize) else { return };
        let occupied = occ == Occupancy::Occupied;
        if occupied && (bands.obstacle_lo..=bands.obstacle_hi).contains(&vy) {
            f.obstacle = true;
        }
        if occupied && (bands.floor_lo..=bands.floor_hi).contains(&vy) {
            f.floor = true;
        }
        if vy < bands.drop_below {
            f.known_below = true;
        }
    });
    flags.map(|f| {
        if f.obstacle {
            CellClass::Obstacle
        } else if f.floor {
            CellClass::Free
        } else if f.known_below {
            // A return well below floor level, or a ray that passed through space there, can
            // only happen where there is no floor: a drop.
            CellClass::DropOff
        } else {
            // Free air but no floor seen: not enough to walk on.
            CellClass::Unknown
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::{CameraFrame, DepthSize, Intrinsics, Pose, TrackingState};
    use glam::{Quat, Vec3};

    /// Depth of a flat floor at y = 0 plus optional box obstacles, seen by a camera at `eye`
    /// pitched down `pitch_rad`, computed by marching each pixel ray (test-only geometry).
    fn render(eye: Vec3, pitch_rad: f32, boxes: &[(Vec3, Vec3)], hole: Option<(Vec3, Vec3)>) -> CameraFrame {
        let (w, h) = (128u32, 96u32);
        let k = Intrinsics { fx: 110.0, fy: 110.0, cx: 64.0, cy: 48.0, width_px: w, height_px: h };
        let rot = Quat::from_rotation_x(-pitch_rad);
        let mut depth = vec![0.0f32; (w * h) as usize];
        for v in 0..h {
            for u in 0..w {
                let dir_cam = k.unproject(u as f32 + 0.5, v as f32 + 0.5, 1.0);
                let dir = rot * dir_cam;
                let mut t = 0.0;
                let mut hit = None;
                while t < 6.0 {
                    let p = eye + dir * t;
                    let in_hole = hole.is_some_and(|(lo, hi)| p.x > lo.x && p.x < hi.x && p.z > lo.z && p.z < hi.z);
                    let floor_y = if in_hole { -1.0 } else { 0.0 };
                    if p.y <= floor_y || boxes.iter().any(|(lo, hi)| p.cmpge(*lo).all() && p.cmple(*hi).all()) {
                        hit = Some(t);
                        break;
                    }
                    t += 0.01;
                }
                depth[(v * w + u) as usize] = hit.unwrap_or(0.0); // depth along -z of camera = t for unit -z
            }
        }
        CameraFrame {
            timestamp_s: 0.0,
            world_from_camera: Pose::from_rotation_translation(rot, eye),
            intrinsics: k,
            tracking: TrackingState::Normal,
            depth_size: Some(DepthSize { width_px: w, height_px: h }),
            depth_m: depth,
            confidence: vec![2; (w * h) as usize],
        }
    }

    fn grid_after(frames: &[CameraFrame]) -> (VoxelMap, TraversabilityGrid) {
        grid_after_with_floor(frames, 0.0)
    }

    fn grid_after_with_floor(frames: &[CameraFrame], floor_y_m: f32) -> (VoxelMap, TraversabilityGrid) {
        let mut map = VoxelMap::new();
        let mut grid = TraversabilityGrid::default();
        for f in frames {
            map.integrate(f);
            let cols = map.take_changed_columns();
            grid.update_columns(&map, &cols, floor_y_m, 1.7);
        }
        (map, grid)
    }

    #[test]
    fn what_stands_less_than_10_cm_above_the_floor_is_no_obstacle_wherever_the_estimate_falls_in_its_layer() {
        // The floor estimate is a layer's middle (`FloorEstimator::floor_y_m`): a floor at
        // y = 0, whose returns fall just below it, is estimated at -2.5 cm. A 6 cm mat (as high
        // as a polished floor's range noise reaches at 1-2 m) is floor; a 17 cm box is not.
        let eye = Vec3::new(0.0, 1.22, 0.0);
        let mat = (Vec3::new(-0.4, 0.0, -1.9), Vec3::new(0.4, 0.06, -1.5));
        let step = (Vec3::new(-0.4, 0.0, -2.6), Vec3::new(0.4, 0.17, -2.3));
        let f = render(eye, 0.6, &[mat, step], None);
        let (_, grid) = grid_after_with_floor(&[f], -0.5 * VOXEL_M);
        let class = |x: f32, z: f32| grid.cell_of(x, z).map_or(CellClass::Unknown, |(i, j)| grid.class_at(i, j));
        for x in [-0.3f32, 0.0, 0.3] {
            for z in [-1.85f32, -1.7, -1.55] {
                assert_ne!(class(x, z), CellClass::Obstacle, "the mat at ({x}, {z})");
            }
            assert_eq!(class(x, -2.32), CellClass::Obstacle, "the box's front at x {x}");
        }
        let bands = Bands::new(-0.5 * VOXEL_M, 1.7);
        assert!(bands.obstacle_lo as f32 * VOXEL_M >= -0.5 * VOXEL_M + OBSTACLE_MIN_ABOVE_FLOOR_M - 1e-6);
        assert!(bands.obstacle_lo > bands.floor_hi);
    }

    #[test]
    fn floor_is_free_a_box_is_blocked_and_clearance_grows_away_from_it() {
        let eye = Vec3::new(0.0, 1.22, 0.0);
        let table = (Vec3::new(-0.3, 0.0, -2.3), Vec3::new(0.3, 0.75, -1.9));
        let f = render(eye, 0.6, &[table], None);
        let (_map, grid) = grid_after(&[f]);
        let at = |x: f32, z: f32| grid.cell_of(x, z).map(|(i, j)| (grid.class_at(i, j), grid.clearance_at_m(i, j)));
        // The front face, seen head-on, is solid; the top, seen at 13 degrees, is sampled every
        // ~17 cm by stride-2 rows, so its columns may still be unknown, but never free.
        for x in [-0.25f32, -0.1, 0.0, 0.1, 0.25] {
            let (c, _) = at(x, -1.92).unwrap_or((CellClass::Unknown, 0.0));
            assert_eq!(c, CellClass::Obstacle, "front edge at x {x}");
            for z in [-2.25f32, -2.15, -2.05, -1.95] {
                let (c, _) = at(x, z).unwrap_or((CellClass::Unknown, 0.0));
                assert_ne!(c, CellClass::Free, "table top at ({x}, {z})");
            }
        }
        let (c, d) = at(0.0, -1.2).unwrap_or((CellClass::Unknown, 0.0));
        assert_eq!(c, CellClass::Free);
        assert!((d - 0.7).abs() < 0.1, "clearance {d}");
        assert!(grid.counts().free > 100, "{:?}", grid.counts());
    }

    #[test]
    fn a_drop_off_is_not_walkable() {
        let eye = Vec3::new(0.0, 1.22, 0.0);
        let hole = (Vec3::new(-1.0, 0.0, -2.2), Vec3::new(1.0, 0.0, -1.6));
        let f = render(eye, 0.7, &[], Some(hole));
        let (_, grid) = grid_after(&[f]);
        let (i, j) = grid.cell_of(0.0, -2.0).unwrap_or((0, 0));
        assert_eq!(grid.class_at(i, j), CellClass::DropOff);
        let (i, j) = grid.cell_of(0.0, -1.2).unwrap_or((0, 0));
        assert_eq!(grid.class_at(i, j), CellClass::Free);
    }
}
