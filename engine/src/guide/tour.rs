//! The search tour: where to scan next, and the way there on the route planner. Straight legs
//! chosen one clock hour at a time stop at the first piece of furniture and lead a veering
//! walker into table edges; the tour walks a clear route (the planner keeps it off the
//! furniture) to the spot that brings the most furniture not yet seen close within the
//! detector's range, plus the walk there (the camera sees ahead on the way). In the simulated
//! study it collides half as often as straight legs but locks a little less often
//! (docs/study.md). World (x, z) metres throughout.

use glam::Vec2;

use super::explore::{unseen_obstacle_m2, COVERAGE_WEIGHT, NOVELTY_CAP_M, NOVELTY_WEIGHT};
use crate::input::TargetBox;
use crate::map::{CellClass, TraversabilityGrid, CELL_M};
use crate::plan::route::RoutePlanner;

/// Scan spots are considered on a lattice this fine: finer buys nothing at a 3.5 m range.
const LATTICE_M: f32 = 0.5;
/// A spot needs this much room around the body (beyond its radius) to stand and turn.
const TURN_ROOM_M: f32 = 0.15;
/// The walk there counts for a spot, up to this far: the camera sees ahead while the user walks,
/// and each scan costs a half turn, the instruction and the reaction to it (about 14 s), so a
/// far spot beats a near one. Farther, a spot waits for a later scan nearer it. (Scored per
/// metre instead, the tour chose near spots and locked less often: docs/study.md.)
const MAX_WALK_M: f32 = 7.0;
/// Spots closer than this to the user or to a spot already scanned see what was seen there
/// (the detector's range is 3.5 m).
const MIN_SPOT_M: f32 = 2.0;
/// The best few spots by straight-line distance are planned; the route length decides.
const PLANNED: usize = 6;
/// Spots worth less than this (no furniture to see, little new ground) are not toured to.
const MIN_GAIN: f32 = 2.0;
/// A route to a spot ends at most this far from it (the planner's standing region is the reach
/// around a point; anything short of this is where to scan).
pub const SPOT_REACHED_M: f32 = 1.0;

/// A scan spot and what it is worth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    pub at_m: Vec2,
    pub gain: f32,
}

/// What walking to `at` and scanning there is worth: furniture brought within range for the
/// first time, and distance from every spot already scanned (new ground).
pub fn gain(grid: &TraversabilityGrid, at: Vec2, visited: &[Vec2]) -> f32 {
    let novelty = visited.iter().map(|v| v.distance(at)).fold(f32::INFINITY, f32::min).min(NOVELTY_CAP_M);
    COVERAGE_WEIGHT * unseen_obstacle_m2(grid, at, visited) + NOVELTY_WEIGHT * novelty
}

/// Candidate spots on mapped free floor with room to turn, best first by `score` over the
/// straight-line distance.
pub fn candidates(grid: &TraversabilityGrid, from_m: Vec2, visited: &[Vec2], body_radius_m: f32) -> Vec<Spot> {
    let stride = ((LATTICE_M / CELL_M).round() as u32).max(1);
    let mut spots = Vec::new();
    let mut j = stride / 2;
    while j < grid.height() {
        let mut i = stride / 2;
        while i < grid.width() {
            if grid.class_at(i, j) == CellClass::Free && grid.clearance_at_m(i, j) >= body_radius_m + TURN_ROOM_M {
                let (x, z) = grid.centre_m(i, j);
                let at_m = Vec2::new(x, z);
                let apart = at_m.distance(from_m) >= MIN_SPOT_M && visited.iter().all(|v| v.distance(at_m) >= MIN_SPOT_M);
                if apart {
                    let gain = gain(grid, at_m, visited);
                    if gain >= MIN_GAIN {
                        spots.push(Spot { at_m, gain });
                    }
                }
            }
            i += stride;
        }
        j += stride;
    }
    let score = |s: &Spot| score(s.gain, s.at_m.distance(from_m));
    spots.sort_by(|a, b| score(b).total_cmp(&score(a)));
    spots
}

/// What a spot is worth `walk_m` away: its gain plus the walk, which is worth walking up to
/// `MAX_WALK_M` and costs beyond it.
fn score(gain: f32, walk_m: f32) -> f32 {
    gain + walk_m.min(MAX_WALK_M) - (walk_m - MAX_WALK_M).max(0.0)
}

/// A spot chosen and the route's waypoints there (the user first).
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    pub spot: Spot,
    pub waypoints_m: Vec<Vec2>,
}

/// The best spot by `score` over its route's length, among the best few by straight line.
pub fn plan(planner: &mut RoutePlanner, grid: &TraversabilityGrid, from_m: Vec2, visited: &[Vec2], body_radius_m: f32, user_height_m: f32) -> Option<Tour> {
    let mut best: Option<(f32, Tour)> = None;
    for spot in candidates(grid, from_m, visited, body_radius_m).into_iter().take(PLANNED) {
        let Some(waypoints_m) = route_to(planner, grid, from_m, spot.at_m, user_height_m) else {
            continue;
        };
        let length_m: f32 = waypoints_m.windows(2).map(|w| w[0].distance(w[1])).sum();
        let rate = score(spot.gain, length_m);
        if best.as_ref().is_none_or(|(r, _)| rate > *r) {
            best = Some((rate, Tour { spot, waypoints_m }));
        }
    }
    best.map(|(_, tour)| tour)
}

/// The way from `from_m` to a spot on the map: waypoints, the user first, or `None` when the
/// planner finds no way that ends near the spot.
pub fn route_to(planner: &mut RoutePlanner, grid: &TraversabilityGrid, from_m: Vec2, spot_m: Vec2, user_height_m: f32) -> Option<Vec<Vec2>> {
    // The planner's goal is a standing spot within reach of a box: a point-sized box on the floor.
    const HALF_M: f32 = 0.05;
    let goal =
        TargetBox { label: String::new(), min_m: [spot_m.x - HALF_M, 0.0, spot_m.y - HALF_M], max_m: [spot_m.x + HALF_M, 2.0 * HALF_M, spot_m.y + HALF_M] };
    planner.clear();
    let route = planner.plan(grid, from_m, &goal, user_height_m).ok()?;
    let waypoints: Vec<Vec2> = route.waypoints_m.iter().map(|p| Vec2::from_array(*p)).collect();
    let ends_near = waypoints.last().is_some_and(|e| e.distance(spot_m) <= SPOT_REACHED_M);
    (route.reaches_target && ends_near && waypoints.len() >= 2).then_some(waypoints)
}

/// A glimpse's route ends at most this far from it: the lead's place is a guess from the box's
/// size, and from there the scan sees it close enough for the depth.
pub const LEAD_ROUTE_END_M: f32 = 2.5;

/// The way from `from_m` toward what may be the object at `lead_m` (world x, z; it stands on
/// something, so the goal is a standing spot within reach of it, or the reachable one nearest
/// it): waypoints, the user first, or `None` when no way ends within [`LEAD_ROUTE_END_M`].
pub fn route_toward(planner: &mut RoutePlanner, grid: &TraversabilityGrid, from_m: Vec2, lead_m: Vec2, user_height_m: f32) -> Option<Vec<Vec2>> {
    const HALF_M: f32 = 0.1;
    let goal = TargetBox { label: String::new(), min_m: [lead_m.x - HALF_M, 0.4, lead_m.y - HALF_M], max_m: [lead_m.x + HALF_M, 1.0, lead_m.y + HALF_M] };
    planner.clear();
    let route = planner.plan(grid, from_m, &goal, user_height_m).ok()?;
    let waypoints: Vec<Vec2> = route.waypoints_m.iter().map(|p| Vec2::from_array(*p)).collect();
    let ends_near = waypoints.last().is_some_and(|e| e.distance(lead_m) <= LEAD_ROUTE_END_M);
    (ends_near && waypoints.len() >= 2).then_some(waypoints)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guide::explore::tests::sized_grid as grid;

    #[test]
    fn the_tour_goes_around_furniture_to_the_unseen_side_of_the_room() {
        // 8 x 10 m. A 6.5 m wide table block across the middle (z 4 to 5) with a gap on the east
        // side, already seen close from the south; a shelf against the north wall no scan came
        // near. The way north goes around the block's east end.
        let block = |x: f32, z: f32| (0.0..6.5).contains(&x) && (4.0..5.0).contains(&z);
        let shelf = |x: f32, z: f32| (2.0..4.0).contains(&x) && (0.0..0.6).contains(&z);
        let g = grid(8.0, 10.0, |x, z| block(x, z) || shelf(x, z));
        let start = Vec2::new(2.0, 8.5);
        let mut planner = RoutePlanner::default();
        let visited = [start, Vec2::new(1.5, 6.5), Vec2::new(4.5, 6.5)];
        let tour = plan(&mut planner, &g, start, &visited, 0.3, 1.70).expect("a tour");
        assert!(tour.spot.at_m.y < 4.0, "north of the block, where the shelf is: {tour:?}");
        let first = tour.waypoints_m[1];
        assert!(first.x > 6.4 && first.y > 3.5, "around the block's east end first: {tour:?}");
        // Every straight segment stays on free floor.
        for w in tour.waypoints_m.windows(2) {
            for k in 0..=20 {
                let p = w[0].lerp(w[1], k as f32 / 20.0);
                let (i, j) = g.cell_of(p.x, p.y).expect("on the map");
                assert_eq!(g.class_at(i, j), CellClass::Free, "{p} on {tour:?}");
            }
        }
    }

    #[test]
    fn spots_already_scanned_and_empty_floor_are_not_toured_to() {
        // An empty 5 x 5 m room scanned from its middle and each corner: nothing new to see.
        let g = grid(5.0, 5.0, |_, _| false);
        let visited = [Vec2::new(2.5, 2.5), Vec2::new(1.0, 1.0), Vec2::new(4.0, 1.0), Vec2::new(1.0, 4.0), Vec2::new(4.0, 4.0)];
        for s in candidates(&g, Vec2::new(2.5, 2.5), &visited, 0.3) {
            assert!(s.gain >= MIN_GAIN && g.cell_of(s.at_m.x, s.at_m.y).is_some());
            assert!(visited.iter().all(|v| v.distance(s.at_m) > 0.3), "not back to a scanned spot: {s:?}");
        }
        assert!(gain(&g, Vec2::new(1.0, 1.0), &visited) < MIN_GAIN, "a scanned corner is worth nothing");
    }

    #[test]
    fn a_spot_behind_a_closed_wall_has_no_route() {
        // Two rooms with no door between them: the far one's furniture is not walkable to.
        let g = grid(10.0, 4.0, |x, z| (x - 5.0).abs() < CELL_M || (8.0..9.0).contains(&x) && (1.0..2.0).contains(&z));
        let mut planner = RoutePlanner::default();
        assert!(route_to(&mut planner, &g, Vec2::new(2.0, 2.0), Vec2::new(7.0, 2.0), 1.70).is_none());
        let tour = plan(&mut planner, &g, Vec2::new(2.0, 2.0), &[Vec2::new(2.0, 2.0)], 0.3, 1.70);
        assert!(tour.as_ref().is_none_or(|t| t.spot.at_m.x < 5.0), "{tour:?}");
    }
}
