//! The scripted walk's route on the ground-truth geometry: furniture footprints rasterised into a
//! clearance grid, cells closer than the body radius blocked, 8-connected Dijkstra from the start
//! to the best standing point within reach of the target, then string pulling to a few segments.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::{Vec2, Vec3};
use serde::Serialize;

use super::room::Room;

/// Fixed-point cost of one metre (2^20), so long routes keep exact relative lengths.
const COST_ONE_M: f64 = (1u64 << 20) as f64;
/// Beyond the body radius, clearance up to this much more is still penalised (keeps routes
/// off furniture edges as a careful walker would).
const COMFORT_MARGIN_M: f32 = 0.4;
const COMFORT_WEIGHT: f32 = 1.5;
/// Terminal cost per metre the standing distance differs from the preferred one.
const STANDING_WEIGHT: f64 = 3.0;

#[derive(Debug, Clone, PartialEq)]
pub struct RouteOptions {
    pub body_radius_m: f32,
    pub cell_m: f32,
    pub reach_min_m: f32,
    pub reach_max_m: f32,
    pub reach_preferred_m: f32,
}

impl From<&super::options::WalkOptions> for RouteOptions {
    fn from(w: &super::options::WalkOptions) -> Self {
        RouteOptions {
            body_radius_m: w.body_radius_m,
            cell_m: w.grid_cell_m,
            reach_min_m: w.reach_min_m,
            reach_max_m: w.reach_max_m,
            reach_preferred_m: w.reach_preferred_m,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Route {
    /// Floor points `(x, z)` in the room frame: the start, the corners, the standing point.
    pub waypoints_m: Vec<Vec2>,
    pub standing_point_m: Vec2,
    pub length_m: f32,
    /// Cells on the raw grid path before simplification.
    pub grid_path_cells: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    #[error("the start has no free grid cell within reach (everything near it is within the body radius of furniture)")]
    StartBlocked,
    #[error("no free standing point {min_m}..{max_m} m from the target")]
    NoStandingPoint { min_m: f32, max_m: f32 },
    #[error("no collision-free route from the start to within reach of the target")]
    Unreachable,
    /// A deliberate deviation (`walk.wrong_turn`, `walk.overshoot`) that cannot be walked here.
    #[error("cannot place {option}: {detail}")]
    Deviation { option: &'static str, detail: String },
}

/// Clearance (horizontal distance to the nearest obstacle footprint or wall) at cell centres.
#[derive(Debug, Clone)]
pub struct ClearanceGrid {
    pub cell_m: f32,
    pub nx: usize,
    pub nz: usize,
    pub clearance_m: Vec<f32>,
}

impl ClearanceGrid {
    /// Clearances are exact up to `cap_m` and `cap_m` beyond it.
    pub fn build(room: &Room, cell_m: f32, cap_m: f32) -> ClearanceGrid {
        let nx = (room.size_m.x / cell_m).ceil().max(1.0) as usize;
        let nz = (room.size_m.y / cell_m).ceil().max(1.0) as usize;
        let mut grid = ClearanceGrid { cell_m, nx, nz, clearance_m: vec![cap_m; nx * nz] };
        for iz in 0..nz {
            for ix in 0..nx {
                let p = grid.center(ix, iz);
                let walls = p.x.min(p.y).min(room.size_m.x - p.x).min(room.size_m.y - p.y);
                grid.clearance_m[iz * nx + ix] = walls.min(cap_m);
            }
        }
        for shape in room.obstacle_parts() {
            let b = shape.bounds();
            let lo = grid.cell_of(Vec2::new(b.min_m.x - cap_m, b.min_m.z - cap_m));
            let hi = grid.cell_of(Vec2::new(b.max_m.x + cap_m, b.max_m.z + cap_m));
            for iz in lo.1..=hi.1 {
                for ix in lo.0..=hi.0 {
                    let d = shape.footprint_distance(grid.center(ix, iz));
                    let c = &mut grid.clearance_m[iz * nx + ix];
                    if d < *c {
                        *c = d;
                    }
                }
            }
        }
        grid
    }

    pub fn center(&self, ix: usize, iz: usize) -> Vec2 {
        Vec2::new((ix as f32 + 0.5) * self.cell_m, (iz as f32 + 0.5) * self.cell_m)
    }

    /// The cell containing `p`, clamped into the grid.
    pub fn cell_of(&self, p: Vec2) -> (usize, usize) {
        let ix = (p.x / self.cell_m).floor().clamp(0.0, (self.nx - 1) as f32) as usize;
        let iz = (p.y / self.cell_m).floor().clamp(0.0, (self.nz - 1) as f32) as usize;
        (ix, iz)
    }

    pub fn clearance_at(&self, p: Vec2) -> f32 {
        let (ix, iz) = self.cell_of(p);
        self.clearance_m[iz * self.nx + ix]
    }

    /// Whether the straight segment stays on cells with at least `min_m` clearance.
    pub fn segment_clear(&self, a: Vec2, b: Vec2, min_m: f32) -> bool {
        let len = a.distance(b);
        let n = (len / (self.cell_m * 0.25)).ceil().max(1.0) as usize;
        (0..=n).all(|i| self.clearance_at(a.lerp(b, i as f32 / n as f32)) >= min_m)
    }
}

/// Plan from the room's start to a standing point within reach of `target_m` (bottom centre).
pub fn plan_route(room: &Room, target_m: Vec3, opts: &RouteOptions) -> Result<Route, RouteError> {
    let r = opts.body_radius_m;
    let grid = ClearanceGrid::build(room, opts.cell_m, r + COMFORT_MARGIN_M + opts.cell_m);
    let (nx, nz) = (grid.nx, grid.nz);
    let free = |i: usize| grid.clearance_m[i] >= r;
    let target = Vec2::new(target_m.x, target_m.z);
    let start = room.start.position_m;

    // Start cell: the start's own cell, or the nearest free cell within 0.6 m reachable in a straight line.
    let start_clearance = room.clearance_m(start);
    let (sx, sz) = grid.cell_of(start);
    let start_cell = if free(sz * nx + sx) {
        sz * nx + sx
    } else {
        let reach = (0.6 / opts.cell_m).ceil() as i64;
        let mut best: Option<(f32, usize)> = None;
        for dz in -reach..=reach {
            for dx in -reach..=reach {
                let (ix, iz) = (sx as i64 + dx, sz as i64 + dz);
                if ix < 0 || iz < 0 || ix >= nx as i64 || iz >= nz as i64 {
                    continue;
                }
                let i = iz as usize * nx + ix as usize;
                let d = grid.center(ix as usize, iz as usize).distance(start);
                if free(i) && d <= 0.6 && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, i));
                }
            }
        }
        best.ok_or(RouteError::StartBlocked)?.1
    };

    let goal_cost = |i: usize| -> Option<u64> {
        let (ix, iz) = (i % nx, i / nx);
        let d = grid.center(ix, iz).distance(target);
        if d < opts.reach_min_m || d > opts.reach_max_m || !free(i) {
            return None;
        }
        Some(((d - opts.reach_preferred_m).abs() as f64 * STANDING_WEIGHT * COST_ONE_M) as u64)
    };
    if !(0..nx * nz).any(|i| goal_cost(i).is_some()) {
        return Err(RouteError::NoStandingPoint { min_m: opts.reach_min_m, max_m: opts.reach_max_m });
    }

    let step_cost = |i: usize, diagonal: bool| -> u64 {
        let base = if diagonal { std::f64::consts::SQRT_2 } else { 1.0 } * opts.cell_m as f64;
        let extra = (1.0 - (grid.clearance_m[i] - r) / COMFORT_MARGIN_M).clamp(0.0, 1.0) * COMFORT_WEIGHT;
        (base * (1.0 + extra as f64) * COST_ONE_M).round() as u64
    };
    let mut dist = vec![u64::MAX; nx * nz];
    let mut parent = vec![usize::MAX; nx * nz];
    let mut heap = BinaryHeap::new();
    dist[start_cell] = 0;
    heap.push(Reverse((0u64, start_cell)));
    let mut best: Option<(u64, usize)> = None;
    while let Some(Reverse((g, i))) = heap.pop() {
        if g > dist[i] {
            continue;
        }
        if best.is_some_and(|(b, _)| g >= b) {
            break;
        }
        if let Some(term) = goal_cost(i) {
            let total = g.saturating_add(term);
            if best.is_none_or(|(b, _)| total < b) {
                best = Some((total, i));
            }
        }
        let (ix, iz) = ((i % nx) as i64, (i / nx) as i64);
        for (dx, dz) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
            let (jx, jz) = (ix + dx, iz + dz);
            if jx < 0 || jz < 0 || jx >= nx as i64 || jz >= nz as i64 {
                continue;
            }
            let j = jz as usize * nx + jx as usize;
            if !free(j) {
                continue;
            }
            let diagonal = dx != 0 && dz != 0;
            // No corner cutting: both side cells must be free for a diagonal move.
            if diagonal && !(free(iz as usize * nx + jx as usize) && free(jz as usize * nx + ix as usize)) {
                continue;
            }
            let ng = g.saturating_add(step_cost(j, diagonal));
            if ng < dist[j] {
                dist[j] = ng;
                parent[j] = i;
                heap.push(Reverse((ng, j)));
            }
        }
    }
    let (_, goal) = best.ok_or(RouteError::Unreachable)?;

    let mut cells = vec![goal];
    let mut c = goal;
    while c != start_cell {
        c = parent[c];
        if c == usize::MAX {
            return Err(RouteError::Unreachable);
        }
        cells.push(c);
    }
    cells.reverse();
    let mut points = vec![start];
    points.extend(cells.iter().map(|&i| grid.center(i % nx, i / nx)));
    let waypoints = simplify(&grid, &points, r, start_clearance);
    let length_m = waypoints.windows(2).map(|w| w[0].distance(w[1])).sum();
    let standing = grid.center(goal % nx, goal / nx);
    Ok(Route { waypoints_m: waypoints, standing_point_m: standing, length_m, grid_path_cells: cells.len() })
}

/// Greedy string pulling: from each anchor, go straight to the farthest path point still in the clear.
fn simplify(grid: &ClearanceGrid, points: &[Vec2], r: f32, start_clearance: f32) -> Vec<Vec2> {
    let mut out = vec![points[0]];
    let mut anchor = 0;
    while anchor + 1 < points.len() {
        // Leaving the start may pass cells closer than the radius (the start itself may be).
        let min_m = if anchor == 0 { r.min(start_clearance - grid.cell_m) } else { r };
        let mut next = anchor + 1;
        for j in (anchor + 2..points.len()).rev() {
            if grid.segment_clear(points[anchor], points[j], min_m) {
                next = j;
                break;
            }
        }
        out.push(points[next]);
        anchor = next;
    }
    // Drop collinear leftovers.
    let mut cleaned: Vec<Vec2> = Vec::with_capacity(out.len());
    for p in out {
        if cleaned.last().is_some_and(|q| q.distance(p) < 1e-4) {
            continue;
        }
        cleaned.push(p);
    }
    cleaned
}

/// Smallest clearance (to furniture footprints and walls) along a polyline, sampled every 2 cm.
pub fn polyline_clearance_m(room: &Room, points: &[Vec2]) -> f32 {
    let mut min = f32::INFINITY;
    for w in points.windows(2) {
        let n = (w[0].distance(w[1]) / 0.02).ceil().max(1.0) as usize;
        for i in 0..=n {
            min = min.min(room.clearance_m(w[0].lerp(w[1], i as f32 / n as f32)));
        }
    }
    if points.len() == 1 {
        min = room.clearance_m(points[0]);
    }
    min
}
