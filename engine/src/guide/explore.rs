//! Search guidance when scanning on the spot finds nothing. A small object is too small for the
//! detector from across a room, and a blind user cannot tell where the room is open or where
//! they have already been; the engine can. After a turn on the spot without a candidate it
//! sends the user on: toward a glimpse of what may be the object if there is one; otherwise on
//! a route to the scan spot that brings the most furniture and walls (anything the object could
//! stand on or against) within a small object's detection range for the first time, from its
//! own map (`tour.rs`), one straight leg at a time and a scan only at the spot; straight rays
//! where no route is found. It says how many steps to walk.

use glam::Vec2;

use super::tour;
use crate::map::{CellClass, TraversabilityGrid, CELL_M};
use crate::plan::route::RoutePlanner;

/// A full turn on the spot where the search starts; a half turn at each spot a leg led to,
/// since the way there was seen while walking it (docs/study.md has the side-by-side runs).
pub const FULL_SCAN_RAD: f32 = std::f32::consts::TAU;
pub const LATER_SCAN_RAD: f32 = std::f32::consts::PI;
/// Moving this far from where the scan started starts a new scan.
const MOVED_M: f32 = 0.8;
/// Directions are tried every clock hour, each up to this far, in this increment.
const LOOK_AHEAD_M: f32 = 7.0;
const RAY_STEP_M: f32 = 0.2;
/// A leg is at most this long (then the user scans again), and at least this long to be worth it.
const MAX_LEG_M: f32 = 6.0;
const MIN_LEG_M: f32 = 1.0;
/// A turn of a tour's route may come sooner (a step around a chair), but not this soon.
const MIN_TOUR_LEG_M: f32 = 0.3;
/// Toward a glimpse, a leg may be this long, and ends this far from it (close enough to see it
/// well, not so close it is below the camera's view).
const MAX_LEAD_LEG_M: f32 = 5.0;
const LEAD_STANDOFF_M: f32 = 1.5;
/// A look from closer at what the LLM named the wanted thing ends this far from it (its crops
/// several times larger than from 3 m, and from another side), and is given only from farther
/// than `LOOK_CLOSER_FROM_M`, as a leg of at least `MIN_LOOK_CLOSER_LEG_M`.
pub const LOOK_CLOSER_STANDOFF_M: f32 = 1.0;
pub const LOOK_CLOSER_FROM_M: f32 = 1.6;
const MIN_LOOK_CLOSER_LEG_M: f32 = 0.5;
pub const LOOK_CLOSER_WITHIN_M: f32 = 6.0;
/// What was looked at from closer is not walked to again (an entity's centre moves a little
/// as views add up).
const LOOKED_AT_SAME_M: f32 = 0.3;
/// A way under way that ends this close to a named far lead already heads for it: its point
/// is a guess from bearings (`sighting.rs`), and a route toward a lead ends short of it.
const NAMED_ON_THE_WAY_M: f32 = 2.5;
/// Glimpses tried with the route planner per decision (each is a plan).
const LEADS_PLANNED: usize = 3;
/// The leg stops short of what blocks it by this much.
const STOP_SHORT_M: f32 = 0.6;
/// How much new ground counts against leg length, and how far it counts.
pub(crate) const NOVELTY_WEIGHT: f32 = 3.0;
pub(crate) const NOVELTY_CAP_M: f32 = 6.0;
/// A leg may go on from a glimpse to the next without a scan only where the user stands this
/// close to a spot already scanned: its surroundings were seen from there. A new spot is
/// always scanned (skipping those too locked 36 of 48 trials instead of 43).
const UNSCANNED_NEAR_M: f32 = 3.0;
/// Scan spots remembered (the oldest are forgotten).
const MAX_VISITED: usize = 32;
/// A small object (a cup, 7 x 25 cm) is about 50 px across at this range on a 1920 px wide
/// image, which is where detectors find it reliably; beyond, it shrinks below their minimum.
pub const SEEN_CLOSE_M: f32 = 3.5;
/// Each square metre of furniture brought within `SEEN_CLOSE_M` for the first time is worth this
/// many metres of new ground: a small table top (0.7 m2) outweighs a leg to empty floor 4 m
/// further on, since furniture is where the object is. (Walls, one cell thick on the map, add
/// about 2 per metre.)
pub(crate) const COVERAGE_WEIGHT: f32 = 20.0;
/// Coverage is counted on every other grid cell (10 cm): enough for square metres.
const COVERAGE_STRIDE: u32 = 2;

/// Where the user scanned and how far they turned.
#[derive(Debug, Clone, Default)]
pub struct Explorer {
    anchor_m: Option<Vec2>,
    last_facing: Option<Vec2>,
    scanned_rad: f32,
    /// Every turn since the search (re)started, on the spot or walking: never reset by a move.
    turned_rad: f32,
    visited_m: Vec<Vec2>,
    /// The scan spot a tour is walking to (`tour.rs`).
    goal_m: Option<Vec2>,
    /// The leg being walked went on from a lead without a scan (`next_lead_leg_unscanned`).
    skipped_scan: bool,
    /// Where `look_closer` sent the user to look: once each.
    looked_at_m: Vec<Vec2>,
    /// Far leads `toward_named` headed for (ids): once each.
    headed_for: Vec<u32>,
}

/// One leg: a direction (world, unit) and a distance; `then_scan`: the user scans at its end
/// (otherwise another leg of the same tour follows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    pub direction: Vec2,
    pub distance_m: f32,
    pub then_scan: bool,
}

impl Explorer {
    /// Forget everything (a new search).
    pub fn reset(&mut self) {
        *self = Explorer::default();
    }

    /// The body's position and facing (world, horizontal) on an accepted frame while searching.
    pub fn on_pose(&mut self, position_m: Vec2, facing: Vec2) {
        let moved = self.anchor_m.is_none_or(|a| a.distance(position_m) > MOVED_M);
        if moved {
            self.anchor_m = Some(position_m);
            self.scanned_rad = 0.0;
        }
        if let Some(prev) = self.last_facing {
            let turn = prev.perp_dot(facing).atan2(prev.dot(facing));
            if turn.is_finite() {
                self.scanned_rad += turn.abs();
                self.turned_rad += turn.abs();
            }
        }
        self.last_facing = Some(facing);
    }

    pub fn scanned_rad(&self) -> f32 {
        self.scanned_rad
    }

    /// All turning since the search started (see `turned_rad`).
    pub fn turned_rad(&self) -> f32 {
        self.turned_rad
    }

    /// Whether the user has turned a full turn here, so the next leg can be given.
    pub fn scan_done(&self) -> bool {
        let needed = if self.visited_m.is_empty() { FULL_SCAN_RAD } else { LATER_SCAN_RAD };
        self.scanned_rad >= needed
    }

    /// After a full scan: the leg to walk next, if the map shows room to walk. Toward the first
    /// of `leads` (glimpses of what may be the object, world x, z) the map lets the user walk
    /// to; otherwise toward open, new ground along a straight ray. The scan spot is remembered
    /// and the turn count starts over. (The engine tours with `next_tour_leg`; this is its
    /// fallback where the planner finds no way.)
    pub fn next_leg(&mut self, grid: &TraversabilityGrid, position_m: Vec2, body_radius_m: f32, leads: &[Vec2]) -> Option<Leg> {
        if !self.finish_scan(position_m) {
            return None;
        }
        self.lead_leg(grid, position_m, body_radius_m, leads).or_else(|| self.ray_leg(grid, position_m, body_radius_m))
    }

    /// After a full scan: toward a glimpse as `next_leg` does; otherwise the first leg of a
    /// route to the scan spot worth most (`tour::plan`), which the following legs continue
    /// (`continue_tour`); straight rays only where no route is found.
    pub fn next_tour_leg(
        &mut self,
        grid: &TraversabilityGrid,
        planner: &mut RoutePlanner,
        position_m: Vec2,
        body_radius_m: f32,
        user_height_m: f32,
        leads: &[Vec2],
    ) -> Option<Leg> {
        if !self.finish_scan(position_m) {
            return None;
        }
        self.goal_m = None;
        if let Some(leg) = self.toward_lead(grid, planner, position_m, body_radius_m, user_height_m, leads) {
            return Some(leg);
        }
        if let Some(t) = tour::plan(planner, grid, position_m, &self.visited_m, body_radius_m, user_height_m) {
            if let Some(leg) = leg_along(&t.waypoints_m) {
                self.goal_m = (!leg.then_scan).then_some(t.spot.at_m);
                return Some(leg);
            }
        }
        self.ray_leg(grid, position_m, body_radius_m)
    }

    /// A leg of a tour ended short of its spot (at a turn of the route, or where the user
    /// stopped): the next leg there, replanned from here, with no scan in between. `None` once
    /// the spot is reached or no longer has a way to it: then the user scans where they are.
    pub fn continue_tour(&mut self, grid: &TraversabilityGrid, planner: &mut RoutePlanner, position_m: Vec2, user_height_m: f32) -> Option<Leg> {
        let goal = self.goal_m.take()?;
        if position_m.distance(goal) <= tour::SPOT_REACHED_M {
            return None;
        }
        let leg = leg_along(&tour::route_to(planner, grid, position_m, goal, user_height_m)?)?;
        self.goal_m = (!leg.then_scan).then_some(goal);
        Some(leg)
    }

    /// The user was stopped on the way to `leg_end_m` (the planner has been told what stopped
    /// them): the first leg of a way around to the tour's spot, or to the leg's end when the leg
    /// was not part of a tour; `None` when no way is found (the user then scans where they are).
    pub fn detour(&mut self, grid: &TraversabilityGrid, planner: &mut RoutePlanner, position_m: Vec2, leg_end_m: Vec2, user_height_m: f32) -> Option<Leg> {
        self.goal_m = Some(self.goal_m.unwrap_or(leg_end_m));
        self.continue_tour(grid, planner, position_m, user_height_m)
    }

    /// The scan spot being walked to, if a tour leg is under way.
    pub fn goal_m(&self) -> Option<Vec2> {
        self.goal_m
    }

    /// The far leads `toward_named` has headed for (ids), each once.
    pub fn headed_for(&self) -> &[u32] {
        &self.headed_for
    }

    /// A leg toward `at_m` (world x, z), what the LLM named the wanted thing without a decision
    /// yet (`GroundingStage::named_undecided`), ending `LOOK_CLOSER_STANDOFF_M` from it, with a
    /// scan there: straight where the map is open, else the first leg of a route to it. `None`
    /// when neither is long enough to be worth it. Counts as the end of a scan where one was
    /// done.
    pub fn look_closer(&mut self, grid: &TraversabilityGrid, planner: &mut RoutePlanner, position_m: Vec2, body_radius_m: f32, user_height_m: f32, at_m: Vec2) -> Option<Leg> {
        if self.looked_at_m.iter().any(|p| p.distance(at_m) < LOOKED_AT_SAME_M) {
            return None;
        }
        let to = at_m - position_m;
        let dir = to.try_normalize()?;
        // Straight only where nothing stands between: a leg cut short by what hides it would
        // end where it is still hidden.
        let wanted_m = to.length() - LOOK_CLOSER_STANDOFF_M;
        let open = walkable_m(grid, position_m, dir, body_radius_m) - STOP_SHORT_M >= wanted_m;
        let straight_m = wanted_m.min(MAX_LEAD_LEG_M);
        let leg = if open && straight_m >= MIN_LOOK_CLOSER_LEG_M {
            self.goal_m = None;
            Leg { direction: dir, distance_m: straight_m, then_scan: true }
        } else {
            let waypoints = tour::route_toward(planner, grid, position_m, at_m, user_height_m)?;
            let mut leg = leg_along(&waypoints)?;
            let end = waypoints.last().copied()?;
            if leg.then_scan {
                // One straight segment: it stops short as the straight leg would.
                leg.distance_m = leg.distance_m.min((to.length() - LOOK_CLOSER_STANDOFF_M).max(MIN_TOUR_LEG_M));
            }
            self.goal_m = (!leg.then_scan).then_some(end);
            leg
        };
        // Where a scan was done, it ends here (as a leg after it would end it).
        self.finish_scan(position_m);
        self.skipped_scan = false;
        if self.looked_at_m.len() >= MAX_VISITED {
            self.looked_at_m.remove(0);
        }
        self.looked_at_m.push(at_m);
        Some(leg)
    }

    /// A far lead the LLM has just named the wanted thing (`GroundStage::named_far_lead`, world
    /// x, z): a leg toward it (as toward any lead) in place of the leg under way, whose end is
    /// `leg_end_m`, and of the tour it belongs to. A look from closer is what tells a far lead
    /// apart, and the study's searches walked on to a tour's spot or another lead for a median
    /// 25 s after such an answer (docs/study.md, twentieth stop). Once for each lead (`id`),
    /// whether a leg is found or not, so that a lead no leg reaches is not planned for on every
    /// frame; `None` too when the way under way already ends within `NAMED_ON_THE_WAY_M` of it.
    #[allow(clippy::too_many_arguments)]
    pub fn toward_named(
        &mut self,
        grid: &TraversabilityGrid,
        planner: &mut RoutePlanner,
        position_m: Vec2,
        body_radius_m: f32,
        user_height_m: f32,
        leg_end_m: Vec2,
        id: u32,
        at_m: Vec2,
    ) -> Option<Leg> {
        if self.headed_for.contains(&id) {
            return None;
        }
        if self.headed_for.len() >= MAX_VISITED {
            self.headed_for.remove(0);
        }
        self.headed_for.push(id);
        if std::iter::once(leg_end_m).chain(self.goal_m).any(|p| p.distance(at_m) < NAMED_ON_THE_WAY_M) {
            return None;
        }
        let goal = self.goal_m.take();
        let leg = self.toward_lead(grid, planner, position_m, body_radius_m, user_height_m, std::slice::from_ref(&at_m));
        if leg.is_none() {
            self.goal_m = goal;
        }
        leg
    }

    /// A leg ended with no tour to go on with: toward the next of `leads` at once, without the
    /// scan, if the user stands within `UNSCANNED_NEAR_M` of a spot already scanned and the last
    /// leg did not already skip one. A scan costs about 11 s (said, a half turn at 25 degrees a
    /// second, a reaction), and the study's searches went from look-alike to look-alike with one
    /// at each; the way to the next lead is seen while it is walked. `None`: scan here.
    pub fn next_lead_leg_unscanned(
        &mut self,
        grid: &TraversabilityGrid,
        planner: &mut RoutePlanner,
        position_m: Vec2,
        body_radius_m: f32,
        user_height_m: f32,
        leads: &[Vec2],
    ) -> Option<Leg> {
        if std::mem::take(&mut self.skipped_scan) || !self.visited_m.iter().any(|v| v.distance(position_m) < UNSCANNED_NEAR_M) {
            return None;
        }
        self.goal_m = None;
        let leg = self.toward_lead(grid, planner, position_m, body_radius_m, user_height_m, leads)?;
        self.skipped_scan = true;
        Some(leg)
    }

    /// The first leg toward the first of `leads` there is a way to: along a planned route, else
    /// a straight one where the map is open.
    fn toward_lead(&mut self, grid: &TraversabilityGrid, planner: &mut RoutePlanner, position_m: Vec2, body_radius_m: f32, user_height_m: f32, leads: &[Vec2]) -> Option<Leg> {
        self.lead_route_leg(grid, planner, position_m, body_radius_m, user_height_m, leads).or_else(|| self.lead_leg(grid, position_m, body_radius_m, leads))
    }

    /// Whether a scan is done; if so, remember where and start the turn count over.
    fn finish_scan(&mut self, position_m: Vec2) -> bool {
        if !self.scan_done() {
            return false;
        }
        self.skipped_scan = false;
        self.scanned_rad = 0.0;
        if self.visited_m.len() >= MAX_VISITED {
            self.visited_m.remove(0);
        }
        self.visited_m.push(position_m);
        true
    }

    /// Toward the first of `leads` (at most [`LEADS_PLANNED`]) the planner finds a way to, leg
    /// by leg without a scan at the route's turns (`continue_tour` goes on to its end). One
    /// nearer than a route would end is walked to straight where the map is open, in its turn:
    /// the nearest first.
    fn lead_route_leg(&mut self, grid: &TraversabilityGrid, planner: &mut RoutePlanner, position_m: Vec2, body_radius_m: f32, user_height_m: f32, leads: &[Vec2]) -> Option<Leg> {
        for lead in leads.iter().take(LEADS_PLANNED) {
            if lead.distance(position_m) < tour::LEAD_ROUTE_END_M {
                if let Some(leg) = self.lead_leg(grid, position_m, body_radius_m, std::slice::from_ref(lead)) {
                    self.goal_m = None;
                    return Some(leg);
                }
                continue;
            }
            let Some(waypoints) = tour::route_toward(planner, grid, position_m, *lead, user_height_m) else {
                continue;
            };
            let Some(leg) = leg_along(&waypoints) else {
                continue;
            };
            self.goal_m = (!leg.then_scan).then(|| waypoints.last().copied()).flatten();
            return Some(leg);
        }
        None
    }

    /// A straight leg toward the first of `leads` the map leaves open, ending
    /// `LEAD_STANDOFF_M` short of it. A lead nearer than that leg's least length (and not yet
    /// reached, see `FAR_LEAD_REACHED_M`) gets a short one to `LOOK_CLOSER_STANDOFF_M`: no
    /// longer leg reaches it and no box of it came from here, so it is out of view, and the
    /// study's search toured away from a thermos 2.4 m behind the user's scan.
    fn lead_leg(&self, grid: &TraversabilityGrid, position_m: Vec2, body_radius_m: f32, leads: &[Vec2]) -> Option<Leg> {
        leads.iter().find_map(|lead| {
            let to = *lead - position_m;
            let dir = to.try_normalize()?;
            let near = to.length() - LEAD_STANDOFF_M < MIN_LEG_M;
            let (standoff_m, min_leg_m) = if near { (LOOK_CLOSER_STANDOFF_M, MIN_LOOK_CLOSER_LEG_M) } else { (LEAD_STANDOFF_M, MIN_LEG_M) };
            let distance_m = (to.length() - standoff_m).min(walkable_m(grid, position_m, dir, body_radius_m) - STOP_SHORT_M).min(MAX_LEAD_LEG_M);
            (distance_m >= min_leg_m).then_some(Leg { direction: dir, distance_m, then_scan: true })
        })
    }

    fn ray_leg(&self, grid: &TraversabilityGrid, position_m: Vec2, body_radius_m: f32) -> Option<Leg> {
        let mut best: Option<(f32, Leg)> = None;
        for k in 0..12 {
            let a = k as f32 * std::f32::consts::PI / 6.0;
            let dir = Vec2::new(a.cos(), a.sin());
            let free = walkable_m(grid, position_m, dir, body_radius_m);
            let distance_m = (free - STOP_SHORT_M).min(MAX_LEG_M);
            if distance_m < MIN_LEG_M {
                continue;
            }
            let end = position_m + dir * distance_m;
            // New ground first: away from every spot already scanned (weighted above the
            // length, or legs bounce around the first spot where furniture keeps rays short).
            let novelty = self.visited_m.iter().map(|v| v.distance(end)).fold(f32::INFINITY, f32::min).min(NOVELTY_CAP_M);
            let coverage = unseen_obstacle_m2(grid, end, &self.visited_m);
            let score = distance_m + NOVELTY_WEIGHT * novelty + COVERAGE_WEIGHT * coverage;
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, Leg { direction: dir, distance_m, then_scan: true }));
            }
        }
        best.map(|(_, leg)| leg)
    }
}

/// The first leg along a route's waypoints (the user first): its first segment, at most
/// `MAX_LEG_M`; it ends with a scan only where it ends the route.
fn leg_along(waypoints_m: &[Vec2]) -> Option<Leg> {
    let [from, to, ..] = waypoints_m else {
        return None;
    };
    let segment = *to - *from;
    let length_m = segment.length();
    let direction = segment.try_normalize()?;
    if length_m < MIN_TOUR_LEG_M {
        return None;
    }
    Some(Leg { direction, distance_m: length_m.min(MAX_LEG_M), then_scan: waypoints_m.len() == 2 && length_m <= MAX_LEG_M })
}

/// Square metres of obstacle (furniture, walls: where an object stands) within `SEEN_CLOSE_M`
/// of `at` that no scan spot in `visited` had that close.
pub(crate) fn unseen_obstacle_m2(grid: &TraversabilityGrid, at: Vec2, visited: &[Vec2]) -> f32 {
    let (ox, oz) = grid.origin_m();
    let r_cells = (SEEN_CLOSE_M / CELL_M).ceil() as i64;
    let (ci, cj) = (((at.x - ox) / CELL_M).floor() as i64, ((at.y - oz) / CELL_M).floor() as i64);
    let (w, h) = (grid.width() as i64, grid.height() as i64);
    let stride = COVERAGE_STRIDE as i64;
    let near: Vec<Vec2> = visited.iter().copied().filter(|v| v.distance(at) < 2.0 * SEEN_CLOSE_M).collect();
    let r2 = SEEN_CLOSE_M * SEEN_CLOSE_M;
    let mut cells = 0u32;
    let mut j = (cj - r_cells).max(0) / stride * stride;
    while j <= (cj + r_cells).min(h - 1) {
        let mut i = (ci - r_cells).max(0) / stride * stride;
        while i <= (ci + r_cells).min(w - 1) {
            let (x, z) = grid.centre_m(i as u32, j as u32);
            let c = Vec2::new(x, z);
            if c.distance_squared(at) <= r2 && grid.class_at(i as u32, j as u32) == CellClass::Obstacle && near.iter().all(|v| v.distance_squared(c) > r2) {
                cells += 1;
            }
            i += stride;
        }
        j += stride;
    }
    cells as f32 * (CELL_M * COVERAGE_STRIDE as f32).powi(2)
}

/// How far one can walk from `from` along `dir` on the map: blocking cells, or a known cell too
/// close to one for the body, end it. Unknown ground is not ruled out (it is where to look).
fn walkable_m(grid: &TraversabilityGrid, from: Vec2, dir: Vec2, body_radius_m: f32) -> f32 {
    let mut d = 0.0;
    while d < LOOK_AHEAD_M {
        let p = from + dir * (d + RAY_STEP_M);
        let Some((i, j)) = grid.cell_of(p.x, p.y) else {
            return d + RAY_STEP_M;
        };
        let class = grid.class_at(i, j);
        if class.is_blocking() || class == CellClass::Free && grid.clearance_at_m(i, j) < body_radius_m {
            return d;
        }
        d += RAY_STEP_M;
    }
    d
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A 6 m x 6 m room (origin at 0), walls all round, free inside; `blocked` takes metres.
    fn room_grid(blocked: impl Fn(f32, f32) -> bool) -> TraversabilityGrid {
        // 9 x 9 m: room for a leg of the longest length from a corner.
        let n = (9.0 / CELL_M).round() as u32;
        let classes = (0..n * n)
            .map(|k| {
                let (i, j) = ((k % n) as i32, (k / n) as i32);
                let (x, z) = ((i as f32 + 0.5) * CELL_M, (j as f32 + 0.5) * CELL_M);
                if i == 0 || j == 0 || i == n as i32 - 1 || j == n as i32 - 1 || blocked(x, z) {
                    CellClass::Obstacle
                } else {
                    CellClass::Free
                }
            })
            .collect();
        TraversabilityGrid::from_classes((0, 0), n, n, classes).expect("grid")
    }

    fn scan(e: &mut Explorer, at: Vec2) {
        for k in 0..=40 {
            let a = k as f32 * std::f32::consts::TAU / 40.0;
            e.on_pose(at, Vec2::new(a.cos(), a.sin()));
        }
    }

    #[test]
    fn no_leg_before_a_full_turn_then_toward_open_ground() {
        let grid = room_grid(|_, _| false);
        let mut e = Explorer::default();
        let corner = Vec2::new(0.8, 0.8);
        e.on_pose(corner, Vec2::X);
        e.on_pose(corner, Vec2::Y);
        assert!(e.next_leg(&grid, corner, 0.3, &[]).is_none(), "a quarter turn is not a scan");
        scan(&mut e, corner);
        let leg = e.next_leg(&grid, corner, 0.3, &[]).expect("a leg");
        assert!(leg.direction.x > -1e-3 && leg.direction.y > -1e-3, "from a corner, into the room: {leg:?}");
        assert!((leg.distance_m - MAX_LEG_M).abs() < 1e-3, "as far as a leg goes: {leg:?}");
    }

    #[test]
    fn a_half_turn_suffices_where_a_leg_led() {
        let grid = room_grid(|_, _| false);
        let mut e = Explorer::default();
        let start = Vec2::new(1.0, 1.0);
        scan(&mut e, start);
        let leg = e.next_leg(&grid, start, 0.3, &[]).expect("a leg");
        let there = start + leg.direction * leg.distance_m;
        e.on_pose(there, Vec2::X);
        for k in 0..=12 {
            let a = k as f32 * 0.9 * std::f32::consts::PI / 12.0;
            e.on_pose(there, Vec2::new(a.cos(), a.sin()));
        }
        assert!(!e.scan_done(), "less than half a turn");
        for k in 12..=14 {
            let a = k as f32 * std::f32::consts::PI / 13.0;
            e.on_pose(there, Vec2::new(a.cos(), a.sin()));
        }
        assert!(e.scan_done(), "half a turn");
    }

    #[test]
    fn from_one_glimpse_to_the_next_without_a_scan_near_a_scanned_spot_but_not_twice_in_a_row() {
        let grid = room_grid(|_, _| false);
        let (mut e, mut planner) = (Explorer::default(), RoutePlanner::default());
        let start = Vec2::new(1.0, 1.0);
        scan(&mut e, start);
        let (first, second, third) = (Vec2::new(4.0, 1.0), Vec2::new(4.0, 5.0), Vec2::new(1.0, 5.0));
        let leg = e.next_tour_leg(&grid, &mut planner, start, 0.3, 1.7, &[first, second]).expect("a leg");
        assert!(leg.direction.x > 0.9, "toward the first glimpse: {leg:?}");
        // Walked to it (it was a look-alike, gone from the leads): on to the next one at once.
        let there = start + leg.direction * leg.distance_m;
        e.on_pose(there, Vec2::X);
        assert!(!e.scan_done());
        let next = e.next_lead_leg_unscanned(&grid, &mut planner, there, 0.3, 1.7, &[second, third]).expect("a leg");
        assert!(next.direction.y > 0.7, "toward the second glimpse: {next:?}");
        // At its end, a scan first, however many glimpses are left.
        let after = there + next.direction * next.distance_m;
        e.on_pose(after, Vec2::Y);
        assert!(e.next_lead_leg_unscanned(&grid, &mut planner, after, 0.3, 1.7, &[third]).is_none(), "scan here");
        // Nothing left to walk to: a scan as before.
        assert!(e.next_lead_leg_unscanned(&grid, &mut planner, after, 0.3, 1.7, &[]).is_none());
        scan(&mut e, after);
        assert!(e.next_tour_leg(&grid, &mut planner, after, 0.3, 1.7, &[third]).is_some());
        // Far from every spot scanned (3 m and more), a spot gets its scan first.
        let mut elsewhere = e.clone();
        assert!(elsewhere.next_lead_leg_unscanned(&grid, &mut planner, Vec2::new(7.8, 7.8), 0.3, 1.7, &[second]).is_none(), "a new spot is scanned");
        // After a scan, a glimpse may be walked on from unscanned again.
        let last = e.next_lead_leg_unscanned(&grid, &mut planner, third + Vec2::new(0.0, -2.9), 0.3, 1.7, &[second]);
        assert!(last.is_some());
    }

    #[test]
    fn a_wall_ahead_shortens_or_rules_out_a_direction_and_new_ground_wins() {
        // A wall across the room at x = 3 m: the long way is along z.
        let grid = room_grid(|x, _| (x - 3.0).abs() < CELL_M);
        let mut e = Explorer::default();
        let at = Vec2::new(2.5, 1.0);
        scan(&mut e, at);
        let leg = e.next_leg(&grid, at, 0.3, &[]).expect("a leg");
        assert!(leg.direction.y > 0.8, "along the free side: {leg:?}");
        // Walked there and scanned again: it does not send the user back.
        let there = at + leg.direction * leg.distance_m;
        e.on_pose(there, Vec2::X);
        scan(&mut e, there);
        let next = e.next_leg(&grid, there, 0.3, &[]).expect("another leg");
        let end = there + next.direction * next.distance_m;
        assert!(end.distance(at) > 1.0 && end.distance(there) > 1.0, "to new ground, not back where it scanned: {next:?}");
    }

    #[test]
    fn a_glimpse_of_the_object_is_walked_toward_if_the_way_is_open() {
        let grid = room_grid(|x, _| (x - 3.0).abs() < CELL_M);
        let mut e = Explorer::default();
        let at = Vec2::new(1.0, 1.0);
        scan(&mut e, at);
        let leg = e.next_leg(&grid, at, 0.3, &[Vec2::new(1.0, 5.5)]).expect("a leg");
        assert!(leg.direction.y > 0.99 && (leg.distance_m - 3.0).abs() < 1e-3, "toward it, stopping 1.5 m short: {leg:?}");
        // Just behind the wall: the map rules it out and open ground is chosen instead.
        let near_wall = Vec2::new(2.5, 1.0);
        scan(&mut e, near_wall);
        let other = e.next_leg(&grid, near_wall, 0.3, &[Vec2::new(5.0, 1.0)]).expect("a leg");
        assert!(other.direction.x < 0.9, "not into the wall: {other:?}");
    }

    #[test]
    fn a_lead_nearer_than_a_lead_leg_but_not_reached_gets_a_short_leg_before_farther_ones() {
        // The study's thermos on a corner shelf, a far lead 2.4 m behind the scan that had just
        // ruled out the water bottle beside it: too near for the 1.5 m standoff and a 1 m leg,
        // too far for the depth to have placed it unseen. It was left for a tour elsewhere.
        let grid = room_grid(|_, _| false);
        let mut planner = RoutePlanner::default();
        let mut e = Explorer::default();
        let at = Vec2::new(2.0, 2.0);
        scan(&mut e, at);
        let near = Vec2::new(2.0, 4.4);
        let farther = Vec2::new(7.0, 2.0);
        let leg = e.next_tour_leg(&grid, &mut planner, at, 0.3, 1.70, &[near, farther]).expect("a leg");
        assert!(leg.direction.y > 0.99 && leg.then_scan, "straight toward the near lead, a scan there: {leg:?}");
        assert!((leg.distance_m - 1.4).abs() < 1e-3, "to 1 m from it: {leg:?}");
        assert!(e.goal_m().is_none(), "no tour goes on from it");
        // 1.4 m from it, a leg to 1 m would be under half a metre: on to the next lead.
        let close = Vec2::new(2.0, 3.0);
        scan(&mut e, close);
        let next = e.next_tour_leg(&grid, &mut planner, close, 0.3, 1.70, &[near, farther]).expect("a leg");
        assert!(next.direction.x > 0.5, "on to the farther lead: {next:?}");
    }

    #[test]
    fn what_the_llm_named_is_walked_to_for_a_closer_look_once() {
        // A wall across the room at x = 3 m from z = 0 to 4 m; the user at (1, 1).
        let grid = room_grid(|x, z| (x - 3.0).abs() < CELL_M && z < 4.0);
        let (mut e, mut planner) = (Explorer::default(), RoutePlanner::default());
        let at = Vec2::new(1.0, 1.0);
        scan(&mut e, at);
        // In the open, 3 m ahead: a straight leg that ends a metre from it, with a scan there.
        let named = Vec2::new(1.0, 4.0);
        let leg = e.look_closer(&grid, &mut planner, at, 0.3, 1.7, named).expect("a leg");
        assert!(leg.direction.y > 0.99 && (leg.distance_m - (3.0 - LOOK_CLOSER_STANDOFF_M)).abs() < 1e-3 && leg.then_scan, "{leg:?}");
        assert!(!e.scan_done(), "the scan was counted as done");
        assert!(e.look_closer(&grid, &mut planner, at, 0.3, 1.7, named + Vec2::new(0.1, 0.0)).is_none(), "looked at once");
        // Behind the wall: around it on a route, not into the wall.
        let behind = Vec2::new(4.0, 1.5);
        let leg = e.look_closer(&grid, &mut planner, at, 0.3, 1.7, behind).expect("a route leg");
        assert!(leg.direction.y > 0.5, "around the wall's open end first: {leg:?}");
    }

    /// A `w` x `h` m room (origin at 0), walls all round, free inside; `blocked` takes metres.
    pub(crate) fn sized_grid(w_m: f32, h_m: f32, blocked: impl Fn(f32, f32) -> bool) -> TraversabilityGrid {
        let (w, h) = ((w_m / CELL_M).round() as u32, (h_m / CELL_M).round() as u32);
        let classes = (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                let (x, z) = ((i as f32 + 0.5) * CELL_M, (j as f32 + 0.5) * CELL_M);
                if i == 0 || j == 0 || i == w - 1 || j == h - 1 || blocked(x, z) {
                    CellClass::Obstacle
                } else {
                    CellClass::Free
                }
            })
            .collect();
        TraversabilityGrid::from_classes((0, 0), w, h, classes).expect("grid")
    }

    /// The block-and-shelf room of the tour tests: 8 x 10 m, a table block across the middle
    /// with a gap at its east end, a shelf on the north wall.
    fn block_and_shelf_grid() -> TraversabilityGrid {
        let block = |x: f32, z: f32| (0.0..6.5).contains(&x) && (4.0..5.0).contains(&z);
        let shelf = |x: f32, z: f32| (2.0..4.0).contains(&x) && (0.0..0.6).contains(&z);
        sized_grid(8.0, 10.0, |x, z| block(x, z) || shelf(x, z))
    }

    /// Walk `first` and each leg `continue_tour` gives after it exactly as said, from `at`:
    /// the legs, and where the user ends.
    fn walk_tour(e: &mut Explorer, grid: &TraversabilityGrid, planner: &mut RoutePlanner, mut at: Vec2, first: Leg) -> (Vec<Leg>, Vec2) {
        let mut legs = vec![first];
        at += first.direction * first.distance_m;
        while let Some(next) = e.continue_tour(grid, planner, at, 1.70) {
            legs.push(next);
            at += next.direction * next.distance_m;
            assert!(legs.len() < 6, "{legs:?}");
        }
        (legs, at)
    }

    /// In the block-and-shelf room, scanned south of the block at two spots and then at
    /// `TOUR_START` in its south-west: the explorer and the first leg of the tour from there.
    fn touring_from_the_south_west() -> (TraversabilityGrid, RoutePlanner, Explorer, Leg) {
        let grid = block_and_shelf_grid();
        let mut planner = RoutePlanner::default();
        let mut e = Explorer::default();
        for at in [Vec2::new(1.5, 6.5), Vec2::new(4.5, 6.5)] {
            scan(&mut e, at);
            let _ = e.next_leg(&grid, at, 0.3, &[]);
        }
        scan(&mut e, TOUR_START);
        let first = e.next_tour_leg(&grid, &mut planner, TOUR_START, 0.3, 1.70, &[]).expect("a leg");
        (grid, planner, e, first)
    }

    const TOUR_START: Vec2 = Vec2::new(2.0, 8.5);

    #[test]
    fn a_tour_walks_around_furniture_leg_by_leg_and_scans_only_at_its_spot() {
        // 8 x 10 m; a table block across the middle with a gap at its east end, seen close from
        // the south; a shelf on the north wall not yet. The tour goes around the block's end.
        let (grid, mut planner, mut e, first) = touring_from_the_south_west();
        let start = TOUR_START;
        let goal = e.goal_m().expect("a spot to walk to");
        assert!(goal.y < 4.0 && !first.then_scan, "a spot north of the block, reached leg by leg: {first:?} to {goal}");
        // Walk each leg as said; the next comes without a scan until the last, which ends in one.
        let (legs, at) = walk_tour(&mut e, &grid, &mut planner, start, first);
        assert!(legs.len() >= 2 && legs.last().is_some_and(|l| l.then_scan), "{legs:?}");
        assert!(at.distance(goal) <= tour::SPOT_REACHED_M, "ended at {at}, spot {goal}");
        assert!(e.goal_m().is_none() && e.continue_tour(&grid, &mut planner, at, 1.70).is_none(), "the tour is over");
    }

    #[test]
    fn a_far_glimpse_behind_furniture_is_walked_to_around_it_without_scans_on_the_way() {
        // The same block; a glimpse of what may be the thermos on the shelf, 8 m north. A
        // straight leg would stop at the block; the route goes around its east end and ends
        // where the object can be seen close, with one scan there.
        let grid = block_and_shelf_grid();
        let mut planner = RoutePlanner::default();
        let mut e = Explorer::default();
        let start = TOUR_START;
        scan(&mut e, start);
        let lead = Vec2::new(3.0, 0.4);
        let first = e.next_tour_leg(&grid, &mut planner, start, 0.3, 1.70, &[lead]).expect("a leg");
        assert!(!first.then_scan && e.goal_m().is_some(), "leg by leg: {first:?}");
        assert!(first.direction.x > 0.5, "toward the block's open east end first: {first:?}");
        let (legs, at) = walk_tour(&mut e, &grid, &mut planner, start, first);
        assert!(legs.last().is_some_and(|l| l.then_scan), "one scan, at the end: {legs:?}");
        assert!(at.distance(lead) <= tour::LEAD_ROUTE_END_M, "ended at {at}, near the glimpse");
        // Already that close, a glimpse is left to the scan (the depth places it from there).
        scan(&mut e, at);
        let next = e.next_tour_leg(&grid, &mut planner, at, 0.3, 1.70, &[lead]);
        assert!(next.is_none_or(|l| (at + l.direction * l.distance_m).distance(lead) > 1.0), "not a walk onto it: {next:?}");
    }

    #[test]
    fn a_far_lead_named_the_wanted_thing_takes_over_a_tour_once_unless_the_tour_heads_there() {
        // The block-and-shelf room: a tour under way from the south-west toward a spot north of
        // the block; the LLM names a far lead east of the start the wanted thing.
        let (grid, mut planner, mut e, first) = touring_from_the_south_west();
        let start = TOUR_START;
        let spot = e.goal_m().expect("a tour's spot");
        let leg_end = start + first.direction * first.distance_m;
        let lead = Vec2::new(6.5, 8.5);
        assert!(spot.distance(lead) > NAMED_ON_THE_WAY_M && leg_end.distance(lead) > NAMED_ON_THE_WAY_M, "the tour heads elsewhere: {spot} {leg_end}");
        let leg = e.toward_named(&grid, &mut planner, start, 0.3, 1.70, leg_end, 7, lead).expect("a leg toward the lead");
        assert!(leg.direction.x > 0.99 && leg.then_scan, "straight toward it, a scan there: {leg:?}");
        let short_m = (start + leg.direction * leg.distance_m).distance(lead);
        assert!((0.3..=LEAD_STANDOFF_M + 1e-3).contains(&short_m), "ending short of it as any lead's leg: {leg:?}");
        assert!(e.goal_m().is_none(), "the tour is given up");
        // Once for each lead: the same lead named again is not headed for again.
        assert!(e.toward_named(&grid, &mut planner, start, 0.3, 1.70, leg_end, 7, lead).is_none());
        // A tour whose spot is near a named lead goes on as it was.
        let (grid, mut planner, mut e, first) = touring_from_the_south_west();
        let spot = e.goal_m().expect("a tour's spot");
        let near_spot = spot + Vec2::new(1.0, 0.0);
        assert!(e.toward_named(&grid, &mut planner, start, 0.3, 1.70, start + first.direction * first.distance_m, 8, near_spot).is_none());
        assert_eq!(e.goal_m(), Some(spot), "the tour goes on");
    }

    #[test]
    fn furniture_not_yet_seen_close_draws_the_leg() {
        // A long room; a 1 m table near the east end. From the middle, east and west are as open
        // (the table stops the east leg a little shorter), but only east brings it within range.
        let table = |x: f32, z: f32| (10.0..11.0).contains(&x) && (1.5..2.5).contains(&z);
        let grid = sized_grid(12.0, 4.0, table);
        let mut e = Explorer::default();
        let at = Vec2::new(6.0, 2.0);
        scan(&mut e, at);
        let leg = e.next_leg(&grid, at, 0.3, &[]).expect("a leg");
        assert!(leg.direction.x > 0.8, "toward the unseen table: {leg:?}");
        assert!(unseen_obstacle_m2(&grid, at + leg.direction * leg.distance_m, &[at]) > 0.9, "the table counts once seen close");
        assert!(unseen_obstacle_m2(&grid, at, &[at]) == 0.0, "nothing is new where the user already scanned");
    }

    #[test]
    fn a_user_stopped_on_a_leg_is_led_around_what_stopped_them_to_the_same_end() {
        // South of the block, walking west along it toward (1.0, 6.0); something the map does
        // not show stops them at (3.5, 6.0).
        let grid = block_and_shelf_grid();
        let mut planner = RoutePlanner::default();
        let mut e = Explorer::default();
        let (at, end) = (Vec2::new(4.0, 6.0), Vec2::new(1.0, 6.0));
        let bag = Vec2::new(3.55, 6.0);
        planner.add_felt_obstacle(bag, 0.3, 0.0);
        let first = e.detour(&grid, &mut planner, at, end, 1.70).expect("a way around");
        assert!(first.direction.dot(Vec2::NEG_X) < 0.95, "not straight on into it: {first:?}");
        let (legs, stop) = walk_tour(&mut e, &grid, &mut planner, at, first);
        for leg_pair in legs.iter().scan(at, |p, l| {
            let a = *p;
            *p += l.direction * l.distance_m;
            Some((a, *p))
        }) {
            let (a, b) = leg_pair;
            assert!((0..=20).all(|k| a.lerp(b, k as f32 / 20.0).distance(bag) > 0.25), "through it: {legs:?}");
        }
        assert!(stop.distance(end) <= tour::SPOT_REACHED_M, "ended at {stop}: {legs:?}");
        // With no way around at all (boxed in), no leg: the user scans where they are.
        let mut boxed = RoutePlanner::default();
        for k in 0..8 {
            let a = k as f32 * std::f32::consts::TAU / 8.0;
            boxed.add_felt_obstacle(at + Vec2::new(a.cos(), a.sin()) * 0.6, 0.35, 0.0);
        }
        assert!(Explorer::default().detour(&grid, &mut boxed, at, end, 1.70).is_none());
    }
}
