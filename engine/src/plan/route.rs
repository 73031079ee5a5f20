//! Routes on the traversability grid: from the user's cell to an approach region (a free
//! standing spot within reach of the target), with a clearance cost that keeps routes off the
//! furniture, string-pulled to a few straight segments, and replanned with hysteresis.
//!
//! World (x, z) in metres throughout; the grid's cell (i, j) is world x and z (see
//! `map::TraversabilityGrid`).

use glam::Vec2;
use serde::{Deserialize, Serialize};

use super::astar::{AStar, COST_ORTHOGONAL};
use super::grid::{Cell, Grid};
use super::smooth::{line_of_sight, string_pull};
use crate::input::TargetBox;
use crate::map::{body_radius_m, CellClass, TraversabilityGrid, CELL_M};

/// A standing spot is within reach when the target box is at most this far away horizontally,
/// as a fraction of body height (shoulder to fingertip is ~0.44 of stature, Winter); at 1.70 m
/// this is the ~0.75 m at which the hand stage takes over.
pub const REACH_RATIO: f32 = 0.44;
/// Beyond the body radius, clearance costs up to this much extra per cell...
pub const CLEARANCE_COST_CELLS: f32 = 2.0;
/// ...fading to nothing this far out, so routes keep about an arm's width from furniture.
pub const CLEARANCE_BAND_M: f32 = 0.5;
/// Unknown cells may be crossed (the map is never complete) at this extra cost per cell.
pub const UNKNOWN_COST_CELLS: f32 = 0.5;
/// A start inside the body-radius margin (the user brushed a wall) is moved to the nearest
/// passable cell up to this far away.
pub const START_SNAP_M: f32 = 0.6;
/// Keep the current route unless the new one is shorter by this fraction...
pub const KEEP_RATIO: f32 = 0.15;
/// ...and by at least this much: near-equal alternatives must not make the route flip.
pub const KEEP_MARGIN_M: f32 = 0.5;
/// The first cell within reach is on the reach boundary, where a walker who stops a few
/// centimetres short (step counts are whole steps, distances are felt) is told "1 more step" again
/// and again. The route's end is carried this much further in, where the floor allows, so that
/// arrival (at the boundary) is passed on the way rather than aimed at.
pub const APPROACH_DEPTH_M: f32 = 0.3;
/// The deepened end keeps at least this far from the target's footprint (the body's front).
pub const APPROACH_MIN_TO_TARGET_M: f32 = 0.3;
/// The last leg is carried on straight when it heads at least this much toward the target
/// (cosine); otherwise the end moves toward the target, one short extra leg.
const APPROACH_STRAIGHT_COS: f32 = 0.7;
/// Deepening probes the grid in these increments.
const APPROACH_PROBE_M: f32 = 0.05;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Route {
    /// Start (the user), turns, and the standing spot, world (x, z).
    pub waypoints_m: Vec<[f32; 2]>,
    pub length_m: f32,
    /// False when no standing spot within reach exists: the route then ends at the reachable
    /// spot nearest the target.
    pub reaches_target: bool,
    /// How far the end of the route is from the target box, horizontally.
    pub end_to_target_m: f32,
}

impl Route {
    pub fn end_m(&self) -> Option<Vec2> {
        self.waypoints_m.last().map(|p| Vec2::from_array(*p))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanFailure {
    /// No grid yet (no floor found).
    NoMap,
    /// The user is outside the mapped grid or boxed in.
    StartBlocked,
}

/// Horizontal distance from a point to the target box's footprint.
pub fn distance_to_box_m(p: Vec2, target: &TargetBox) -> f32 {
    let dx = (target.min_m[0] - p.x).max(p.x - target.max_m[0]).max(0.0);
    let dz = (target.min_m[2] - p.y).max(p.y - target.max_m[2]).max(0.0);
    (dx * dx + dz * dz).sqrt()
}

pub fn reach_m(user_height_m: f32) -> f32 {
    REACH_RATIO * user_height_m
}

/// Reusable planner state (search buffers, the planning grid, the current route).
#[derive(Debug, Default)]
pub struct RoutePlanner {
    astar: AStar,
    grid: Option<Grid>,
    grid_key: Option<(u64, [u32; 6], u64)>,
    origin_m: Vec2,
    route: Option<Route>,
    /// Obstacles the user ran into that the map does not show, oldest first, and a count of
    /// every change to them (part of the grid's key).
    felt: Vec<FeltObstacle>,
    felt_revision: u64,
}

/// Something the user was stopped by that the map may not show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeltObstacle {
    /// World (x, z) and how far around it the body's centre keeps out.
    pub centre_m: Vec2,
    pub radius_m: f32,
    /// When it was felt (session time).
    pub felt_s: f64,
}

/// At most this many felt obstacles are kept (the oldest is dropped): the map catches up with
/// most of them, and a wrong one must not wall the user in for the rest of the session.
pub const MAX_FELT_OBSTACLES: usize = 8;

impl RoutePlanner {
    pub fn route(&self) -> Option<&Route> {
        self.route.as_ref()
    }

    pub fn clear(&mut self) {
        self.route = None;
    }

    /// Something the user cannot walk through at `centre_m` (world x, z), `radius_m` around,
    /// that the map may not show (the cane found it, the user stopped at it), felt at `t_s`:
    /// routes keep out of it until `forget_felt_before` drops it. Non-finite or non-positive
    /// input is ignored.
    pub fn add_felt_obstacle(&mut self, centre_m: Vec2, radius_m: f32, t_s: f64) {
        if !centre_m.is_finite() || !(radius_m > 0.0 && radius_m.is_finite()) || !t_s.is_finite() {
            return;
        }
        if self.felt.len() >= MAX_FELT_OBSTACLES {
            self.felt.remove(0);
        }
        self.felt.push(FeltObstacle { centre_m, radius_m: radius_m.min(1.0), felt_s: t_s });
        self.felt_revision += 1;
    }

    /// Drop what was felt before `t_s`: a person who stood in a doorway, or a bag picked up,
    /// must not close the way for the rest of the session.
    pub fn forget_felt_before(&mut self, t_s: f64) {
        let before = self.felt.len();
        self.felt.retain(|f| f.felt_s >= t_s);
        if self.felt.len() != before {
            self.felt_revision += 1;
        }
    }

    pub fn felt_obstacles(&self) -> &[FeltObstacle] {
        &self.felt
    }

    /// Plan from `from_m` to the target on the current map. Keeps the previous route (from the
    /// user's current position on it) when it is still clear and not much longer than the new best.
    pub fn plan(
        &mut self,
        map: &TraversabilityGrid,
        from_m: Vec2,
        target: &TargetBox,
        user_height_m: f32,
    ) -> Result<&Route, PlanFailure> {
        if map.width() == 0 {
            return Err(PlanFailure::NoMap);
        }
        self.refresh_grid(map, target, user_height_m);
        let Some(grid) = self.grid.as_ref() else { return Err(PlanFailure::NoMap) };
        let start = snap_start(grid, self.cell_of(from_m), (START_SNAP_M / CELL_M) as u32).ok_or(PlanFailure::StartBlocked)?;
        let reach = reach_m(user_height_m);
        let origin = self.origin_m;
        let centre = move |c: Cell| origin + (Vec2::new(c.x as f32, c.y as f32) + 0.5) * CELL_M;
        let in_reach = |c: Cell| distance_to_box_m(centre(c), target) <= reach;
        // Admissible: any goal is at least (distance to the box - reach) away, and octile >= Euclid.
        let h = |c: Cell| (((distance_to_box_m(centre(c), target) - reach).max(0.0) / CELL_M) as f64 * COST_ORTHOGONAL as f64 * 0.999) as u64;
        let found = self.astar.find_path_to_region(grid, start, in_reach, h);
        let (path, reaches) = match found {
            Some(p) => (p, true),
            None => {
                // No standing spot within reach: go to the reachable cell nearest the target.
                let nearest = nearest_reachable(&mut self.astar, grid, start, |c| distance_to_box_m(centre(c), target));
                match nearest {
                    Some(p) => (p, false),
                    None => return Err(PlanFailure::StartBlocked),
                }
            }
        };
        let mut waypoints: Vec<[f32; 2]> = string_pull(grid, &path.cells).into_iter().map(|c| centre(c).to_array()).collect();
        // Start from where the user is, not the centre of their cell.
        if let Some(first) = waypoints.first_mut() {
            *first = from_m.to_array();
        }
        if reaches {
            deepen_end(grid, origin, &mut waypoints, target);
        }
        let end_to_target_m = waypoints.last().map_or(f32::INFINITY, |e| distance_to_box_m(Vec2::from_array(*e), target));
        let fresh = Route { length_m: polyline_length_m(&waypoints), waypoints_m: waypoints, reaches_target: reaches, end_to_target_m };
        let keep = self.route.as_ref().and_then(|old| remaining_if_clear(old, from_m, start, grid, origin)).filter(|old| {
            old.reaches_target == fresh.reaches_target && old.length_m <= fresh.length_m * (1.0 + KEEP_RATIO) + KEEP_MARGIN_M
        });
        self.route = Some(keep.unwrap_or(fresh));
        self.route.as_ref().ok_or(PlanFailure::NoMap)
    }

    fn cell_of(&self, p_m: Vec2) -> Option<Cell> {
        let grid = self.grid.as_ref()?;
        world_cell(self.origin_m, p_m).filter(|c| grid.contains(*c))
    }

    /// Rebuild the planning grid when the map or the target changed: passable = free or unknown
    /// with room for the body; extra cost for unknown cells and for cells near obstacles. The
    /// grid reaches beyond the mapped area to the target's surroundings (unknown there), so a
    /// target seen from afar can be planned to before the floor around it is mapped.
    fn refresh_grid(&mut self, map: &TraversabilityGrid, target: &TargetBox, user_height_m: f32) {
        let key = (map.revision(), target_key(target), self.felt_revision);
        if self.grid_key == Some(key) && self.grid.is_some() {
            return;
        }
        let radius_m = body_radius_m(user_height_m);
        let (mox, moz) = map.origin_m();
        let cell = |v: f32| (v / CELL_M).floor() as i64;
        let margin_m = reach_m(user_height_m) + TARGET_MARGIN_M;
        let (map_i0, map_j0) = (cell(mox + 0.5 * CELL_M), cell(moz + 0.5 * CELL_M));
        let i0 = map_i0.min(cell(target.min_m[0] - margin_m));
        let j0 = map_j0.min(cell(target.min_m[2] - margin_m));
        let i1 = (map_i0 + map.width() as i64).max(cell(target.max_m[0] + margin_m) + 1);
        let j1 = (map_j0 + map.height() as i64).max(cell(target.max_m[2] + margin_m) + 1);
        let (w, h) = ((i1 - i0).clamp(1, MAX_PLAN_SIDE_CELLS) as u32, (j1 - j0).clamp(1, MAX_PLAN_SIDE_CELLS) as u32);
        let unknown_cost = (UNKNOWN_COST_CELLS * COST_ORTHOGONAL as f32) as u64;
        let n = w as usize * h as usize;
        // Passability first, in one vector: the grid derives its move masks from it once.
        let (mut passable, mut extra) = (vec![false; n], vec![0u64; n]);
        for y in 0..h {
            for x in 0..w {
                let k = y as usize * w as usize + x as usize;
                let (mi, mj) = (i0 + x as i64 - map_i0, j0 + y as i64 - map_j0);
                let inside = mi >= 0 && mj >= 0 && mi < map.width() as i64 && mj < map.height() as i64;
                if !inside {
                    passable[k] = true;
                    extra[k] = unknown_cost;
                    continue;
                }
                let (class, clearance_m) = (map.class_at(mi as u32, mj as u32), map.clearance_at_m(mi as u32, mj as u32));
                let walkable = matches!(class, CellClass::Free | CellClass::Unknown) && clearance_m >= radius_m;
                passable[k] = walkable;
                if !walkable {
                    continue;
                }
                let near = (1.0 - (clearance_m - radius_m) / CLEARANCE_BAND_M).clamp(0.0, 1.0);
                let mut cost = near * CLEARANCE_COST_CELLS;
                if class == CellClass::Unknown {
                    cost += UNKNOWN_COST_CELLS;
                }
                extra[k] = (cost * COST_ORTHOGONAL as f32) as u64;
            }
        }
        // Felt obstacles close the cells whose centres they cover (only the few cells each one
        // spans are visited).
        for f in &self.felt {
            let span = |c: f32, lo: i64, n: u32| ((cell(c - f.radius_m) - lo).max(0), (cell(c + f.radius_m) - lo).min(n as i64 - 1));
            let ((x0, x1), (y0, y1)) = (span(f.centre_m.x, i0, w), span(f.centre_m.y, j0, h));
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let centre_m = Vec2::new((i0 + x) as f32 + 0.5, (j0 + y) as f32 + 0.5) * CELL_M;
                    if f.centre_m.distance(centre_m) <= f.radius_m {
                        let k = y as usize * w as usize + x as usize;
                        passable[k] = false;
                        extra[k] = 0;
                    }
                }
            }
        }
        let Some(mut grid) = Grid::from_passable(w, h, passable) else { return };
        for (k, cost) in extra.into_iter().enumerate() {
            if cost > 0 {
                grid.set_extra_cost(grid.cell(k), cost);
            }
        }
        self.origin_m = Vec2::new(i0 as f32 * CELL_M, j0 as f32 * CELL_M);
        self.grid = Some(grid);
        self.grid_key = Some(key);
    }
}

/// Carry the route's end up to `APPROACH_DEPTH_M` further toward the target over passable
/// cells: straight on when the last leg already heads at the target, else as one short leg toward
/// it. A route of a single point (the user is already within reach) is left alone.
fn deepen_end(grid: &Grid, origin_m: Vec2, waypoints: &mut Vec<[f32; 2]>, target: &TargetBox) {
    let n = waypoints.len();
    if n < 2 {
        return;
    }
    let (prev, end) = (Vec2::from_array(waypoints[n - 2]), Vec2::from_array(waypoints[n - 1]));
    let nearest = Vec2::new(end.x.clamp(target.min_m[0], target.max_m[0]), end.y.clamp(target.min_m[2], target.max_m[2]));
    let (Some(along), Some(toward)) = ((end - prev).try_normalize(), (nearest - end).try_normalize()) else { return };
    let straight = along.dot(toward) >= APPROACH_STRAIGHT_COS;
    let dir = if straight { along } else { toward };
    let passable = |p: Vec2| world_cell(origin_m, p).is_some_and(|c| grid.is_passable(c));
    let probes = (APPROACH_DEPTH_M / APPROACH_PROBE_M).round() as u32;
    let mut best = end;
    for k in 1..=probes {
        let p = end + dir * (k as f32 * APPROACH_PROBE_M);
        let d = distance_to_box_m(p, target);
        if !passable(p) || d < APPROACH_MIN_TO_TARGET_M || d >= distance_to_box_m(best, target) {
            break;
        }
        best = p;
    }
    if best == end {
        return;
    }
    if straight {
        waypoints[n - 1] = best.to_array();
    } else {
        waypoints.push(best.to_array());
    }
}

/// The planning grid's cell holding world point `p_m` (x, z), for a grid whose corner is at
/// `origin_m`; `None` below or left of it (callers check the far sides against their grid).
fn world_cell(origin_m: Vec2, p_m: Vec2) -> Option<Cell> {
    let q = (p_m - origin_m) / CELL_M;
    (q.x >= 0.0 && q.y >= 0.0).then(|| Cell::new(q.x as u32, q.y as u32))
}

/// The planning grid reaches this far beyond the reach around the target.
const TARGET_MARGIN_M: f32 = 1.0;
/// Largest planning grid side (100 m).
const MAX_PLAN_SIDE_CELLS: i64 = 2000;

/// A hashable identity of a target box, to notice when it moved.
fn target_key(t: &TargetBox) -> [u32; 6] {
    let b = |v: f32| v.to_bits();
    [b(t.min_m[0]), b(t.min_m[1]), b(t.min_m[2]), b(t.max_m[0]), b(t.max_m[1]), b(t.max_m[2])]
}

fn polyline_length_m(points: &[[f32; 2]]) -> f32 {
    points.windows(2).map(|w| Vec2::from_array(w[0]).distance(Vec2::from_array(w[1]))).sum()
}

/// The nearest passable cell to `start` within `radius` cells (the start itself if passable).
fn snap_start(grid: &Grid, start: Option<Cell>, radius: u32) -> Option<Cell> {
    let s = start?;
    if grid.is_passable(s) {
        return Some(s);
    }
    let mut best: Option<(u32, Cell)> = None;
    let r = radius as i64;
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (s.x as i64 + dx, s.y as i64 + dy);
            let d2 = (dx * dx + dy * dy) as u32;
            if d2 > radius * radius || !grid.is_passable_at(x, y) {
                continue;
            }
            if best.is_none_or(|(bd, _)| d2 < bd) {
                best = Some((d2, Cell::new(x as u32, y as u32)));
            }
        }
    }
    best.map(|(_, c)| c)
}

/// Path to the reachable cell that minimises `distance` (ties: the nearer one by path).
fn nearest_reachable(astar: &mut AStar, grid: &Grid, start: Cell, distance: impl Fn(Cell) -> f32) -> Option<super::astar::PathResult> {
    // Flood the reachable component once (uniform cost, never stopping), tracking the best cell.
    let best = std::cell::Cell::new((f32::INFINITY, start));
    let _ = astar.find_path_to_any(grid, start, |c| {
        let d = distance(c);
        if d < best.get().0 {
            best.set((d, c));
        }
        false
    });
    let (_, goal) = best.get();
    astar.find_path(grid, start, goal)
}

/// The old route from the user's position on (projected onto the route), if every remaining
/// segment is still clear on the new grid.
/// `start` is the user's (snapped) cell: a user brushing a wall stands in the body-radius margin,
/// where line of sight from their own cell would always fail.
fn remaining_if_clear(old: &Route, from_m: Vec2, start: Cell, grid: &Grid, origin_m: Vec2) -> Option<Route> {
    let pts: Vec<Vec2> = old.waypoints_m.iter().map(|p| Vec2::from_array(*p)).collect();
    let (seg, _) = nearest_segment(&pts, from_m)?;
    let mut waypoints = vec![from_m.to_array()];
    waypoints.extend(pts.iter().skip(seg + 1).map(|p| p.to_array()));
    let cell = |p: [f32; 2]| world_cell(origin_m, Vec2::from_array(p));
    for (k, pair) in waypoints.windows(2).enumerate() {
        let a = if k == 0 { start } else { cell(pair[0])? };
        let b = cell(pair[1])?;
        if !line_of_sight(grid, a, b) {
            return None;
        }
    }
    Some(Route { length_m: polyline_length_m(&waypoints), waypoints_m: waypoints, ..old.clone() })
}

/// Index of the polyline segment nearest `p`, and the distance to it.
pub fn nearest_segment(points: &[Vec2], p: Vec2) -> Option<(usize, f32)> {
    points
        .windows(2)
        .enumerate()
        .map(|(i, w)| (i, distance_to_segment_m(p, w[0], w[1])))
        .fold(None, |best: Option<(usize, f32)>, (i, d)| match best {
            Some((_, bd)) if bd <= d => best,
            _ => Some((i, d)),
        })
}

pub fn distance_to_segment_m(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 x 6 m room (5 cm cells) with walls, a table in the middle holding the target, and
    /// optionally a wall splitting the room.
    fn room(split: bool) -> TraversabilityGrid {
        let n = 120u32;
        let mut classes = vec![CellClass::Free; (n * n) as usize];
        for j in 0..n {
            for i in 0..n {
                let wall = i == 0 || j == 0 || i == n - 1 || j == n - 1;
                let table = (50..70).contains(&i) && (50..70).contains(&j);
                let split_wall = split && i == 30 && j > 0;
                if wall || table || split_wall {
                    classes[(j * n + i) as usize] = CellClass::Obstacle;
                }
            }
        }
        TraversabilityGrid::from_classes((0, 0), n, n, classes).unwrap_or_default()
    }

    fn cup_on_table() -> TargetBox {
        // The table spans x, z in [2.5, 3.5]; the cup sits near its +x edge.
        TargetBox { label: "thermos cup".into(), min_m: [3.3, 0.75, 2.95], max_m: [3.4, 0.95, 3.05] }
    }

    #[test]
    fn plans_to_a_standing_spot_within_reach_on_the_arrival_side() {
        let grid = room(false);
        let mut planner = RoutePlanner::default();
        let target = cup_on_table();
        let from = Vec2::new(5.2, 3.0); // on the +x side of the table
        let route = planner.plan(&grid, from, &target, 1.7).cloned().unwrap();
        assert!(route.reaches_target);
        let end = route.end_m().unwrap();
        assert!(distance_to_box_m(end, &target) <= reach_m(1.7) + 1e-3, "{route:?}");
        assert!(end.x > 3.5, "arrives on the user's side: {end}");
        assert!(route.waypoints_m.len() <= 3, "a few straight segments: {route:?}");
        // Coming from the other side, it stands on the other side only if the cup is reachable
        // from there: it is not (the table is 1 m deep), so the route goes round.
        let from_west = Vec2::new(0.8, 3.0);
        let route = planner.plan(&grid, from_west, &target, 1.7).cloned().unwrap();
        assert!(route.reaches_target && route.waypoints_m.len() >= 3, "{route:?}");
    }

    #[test]
    fn routes_keep_clear_of_furniture() {
        let grid = room(false);
        let mut planner = RoutePlanner::default();
        let target = TargetBox { label: "cup".into(), min_m: [5.4, 0.0, 3.0], max_m: [5.5, 0.1, 3.1] };
        let route = planner.plan(&grid, Vec2::new(0.6, 3.0), &target, 1.7).cloned().unwrap();
        // Every point along the route is farther from the table than the body radius.
        let pts: Vec<Vec2> = route.waypoints_m.iter().map(|p| Vec2::from_array(*p)).collect();
        for w in pts.windows(2) {
            for k in 0..=20 {
                let p = w[0].lerp(w[1], k as f32 / 20.0);
                let (i, j) = grid.cell_of(p.x, p.y).unwrap_or((0, 0));
                assert!(grid.clearance_at_m(i, j) >= body_radius_m(1.7) - 0.05, "{p} too close");
            }
        }
    }

    #[test]
    fn unreachable_target_gives_the_nearest_reachable_spot() {
        let grid = room(true);
        let mut planner = RoutePlanner::default();
        // The user is boxed in the west strip; the cup is east of the wall.
        let route = planner.plan(&grid, Vec2::new(0.7, 3.0), &cup_on_table(), 1.7).cloned().unwrap();
        assert!(!route.reaches_target);
        let end = route.end_m().unwrap();
        assert!(end.x < 1.5 && end.x > 1.0, "as close as the wall allows: {end}");
    }

    #[test]
    fn the_route_does_not_flip_between_near_equal_alternatives() {
        let grid = room(false);
        let mut planner = RoutePlanner::default();
        let target = TargetBox { label: "cup".into(), min_m: [5.4, 0.0, 3.0], max_m: [5.5, 0.1, 3.1] };
        // Straight behind the table: going round north or south costs the same.
        let first = planner.plan(&grid, Vec2::new(0.6, 3.0), &target, 1.7).cloned().unwrap();
        let side = |r: &Route| r.waypoints_m.iter().map(|p| p[1]).sum::<f32>() > 3.0 * r.waypoints_m.len() as f32;
        for k in 0..20 {
            // Jitter the start across the symmetry line.
            let z = 3.0 + if k % 2 == 0 { 0.04 } else { -0.04 };
            let r = planner.plan(&grid, Vec2::new(0.6, z), &target, 1.7).cloned().unwrap();
            assert_eq!(side(&r), side(&first), "flipped at {k}");
        }
    }

    /// Points every 5 cm along a route.
    fn along(route: &Route) -> Vec<Vec2> {
        let pts: Vec<Vec2> = route.waypoints_m.iter().map(|p| Vec2::from_array(*p)).collect();
        pts.windows(2).flat_map(|w| (0..=20).map(move |k| w[0].lerp(w[1], k as f32 / 20.0))).collect()
    }

    #[test]
    fn the_route_ends_inside_reach_not_on_its_edge() {
        let grid = room(false);
        let mut planner = RoutePlanner::default();
        let target = cup_on_table();
        let route = planner.plan(&grid, Vec2::new(5.2, 3.0), &target, 1.7).cloned().unwrap();
        let end = route.end_m().unwrap();
        let to_target = distance_to_box_m(end, &target);
        // Carried in from the edge of reach (0.75 m) to where the table stops the body.
        assert!(to_target <= reach_m(1.7) - 0.2, "end {end} is {to_target} m from the cup: {route:?}");
        assert!(to_target >= APPROACH_MIN_TO_TARGET_M);
        let (i, j) = grid.cell_of(end.x, end.y).unwrap_or((0, 0));
        assert!(grid.clearance_at_m(i, j) >= body_radius_m(1.7) - 0.05, "the end stands clear of the table: {end}");
        assert!(route.waypoints_m.len() <= 3, "carried on straight, no extra turn: {route:?}");
        // Already within reach: at most a shuffle.
        let here = Vec2::new(3.85, 3.0);
        let route = planner.plan(&grid, here, &target, 1.7).cloned().unwrap();
        assert!(route.length_m <= 0.1, "{route:?}");
    }

    #[test]
    fn a_felt_obstacle_is_routed_around_and_bad_ones_are_ignored() {
        let grid = room(false);
        let mut planner = RoutePlanner::default();
        // Along the west side of the table, x = 1: a straight walk north to south.
        let target = TargetBox { label: "cup".into(), min_m: [0.95, 0.0, 5.0], max_m: [1.05, 0.1, 5.1] };
        let from = Vec2::new(1.0, 0.8);
        let straight = planner.plan(&grid, from, &target, 1.7).cloned().unwrap();
        assert_eq!(straight.waypoints_m.len(), 2, "{straight:?}");
        let bag = Vec2::new(1.0, 2.5);
        planner.add_felt_obstacle(Vec2::new(f32::NAN, 1.0), 0.3, 1.0);
        planner.add_felt_obstacle(bag, -1.0, 1.0);
        planner.add_felt_obstacle(bag, f32::INFINITY, 1.0);
        planner.add_felt_obstacle(bag, 0.3, f64::NAN);
        assert!(planner.felt_obstacles().is_empty());
        planner.add_felt_obstacle(bag, 0.3, 10.0);
        planner.clear();
        let around = planner.plan(&grid, from, &target, 1.7).cloned().unwrap();
        assert!(around.reaches_target && around.waypoints_m.len() >= 3, "{around:?}");
        assert!(along(&around).iter().all(|p| p.distance(bag) > 0.3 - CELL_M), "keeps out of it: {around:?}");
        // Forgotten in time, the way is straight again.
        planner.forget_felt_before(5.0);
        assert_eq!(planner.felt_obstacles().len(), 1, "felt at 10 s, kept");
        planner.forget_felt_before(10.5);
        assert!(planner.felt_obstacles().is_empty());
        planner.clear();
        assert_eq!(planner.plan(&grid, from, &target, 1.7).cloned().unwrap().waypoints_m.len(), 2);
        // Only the newest few are kept.
        planner.add_felt_obstacle(bag, 0.3, 20.0);
        for k in 0..MAX_FELT_OBSTACLES {
            planner.add_felt_obstacle(Vec2::new(0.3 + 0.01 * k as f32, 5.5), 0.1, 21.0);
        }
        assert_eq!(planner.felt_obstacles().len(), MAX_FELT_OBSTACLES);
        assert!(planner.felt_obstacles().iter().all(|f| f.centre_m.distance(bag) > 1.0), "the oldest went first");
    }

    #[test]
    fn no_map_and_blocked_starts_are_reported() {
        let mut planner = RoutePlanner::default();
        let empty = TraversabilityGrid::default();
        assert_eq!(planner.plan(&empty, Vec2::ZERO, &cup_on_table(), 1.7).err(), Some(PlanFailure::NoMap));
        let grid = room(false);
        assert_eq!(planner.plan(&grid, Vec2::new(3.0, 3.0), &cup_on_table(), 1.7).err(), Some(PlanFailure::StartBlocked));
        assert_eq!(planner.plan(&grid, Vec2::new(-50.0, 3.0), &cup_on_table(), 1.7).err(), Some(PlanFailure::StartBlocked));
    }
}
