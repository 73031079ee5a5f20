//! String pulling: reduce a grid path to a few straight segments by line of sight, so guidance
//! speaks "walk 6 steps" instead of a staircase of cells.

use super::grid::{Cell, Grid};

/// Whether the straight segment between the centres of `a` and `b` crosses only passable cells.
/// Exact in integers; where it passes exactly through a cell corner, both cells beside the
/// corner must be passable (the same rule as A*'s no-corner-cutting).
pub fn line_of_sight(grid: &Grid, a: Cell, b: Cell) -> bool {
    let (mut x, mut y) = (a.x as i64, a.y as i64);
    if !grid.is_passable_at(x, y) {
        return false;
    }
    let (dx, dy) = ((b.x as i64 - x).abs(), (b.y as i64 - y).abs());
    let (sx, sy) = ((b.x as i64 - x).signum(), (b.y as i64 - y).signum());
    let (mut ix, mut iy) = (0i64, 0i64);
    while ix < dx || iy < dy {
        // Which cell border does the segment cross next: compare (ix + 1/2) / dx with (iy + 1/2) / dy.
        let decision = (1 + 2 * ix) * dy - (1 + 2 * iy) * dx;
        if decision == 0 {
            if !grid.is_passable_at(x + sx, y) || !grid.is_passable_at(x, y + sy) {
                return false;
            }
            x += sx;
            y += sy;
            ix += 1;
            iy += 1;
        } else if decision < 0 {
            x += sx;
            ix += 1;
        } else {
            y += sy;
            iy += 1;
        }
        if !grid.is_passable_at(x, y) {
            return false;
        }
    }
    true
}

/// Waypoints (start, turns, goal) of a grid path such that each consecutive pair has line of sight.
pub fn string_pull(grid: &Grid, path: &[Cell]) -> Vec<Cell> {
    let (Some(&first), Some(&last)) = (path.first(), path.last()) else {
        return Vec::new();
    };
    let mut waypoints = vec![first];
    let mut anchor = first;
    let mut previous = first;
    for &cell in &path[1..] {
        if !line_of_sight(grid, anchor, cell) {
            waypoints.push(previous);
            anchor = previous;
        }
        previous = cell;
    }
    if waypoints.last() != Some(&last) {
        waypoints.push(last);
    }
    waypoints
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::grid::tests::grid;
    use crate::plan::AStar;

    #[test]
    fn sight_is_blocked_by_walls_and_corners() {
        let g = grid(&["....", ".#..", "...."]);
        assert!(line_of_sight(&g, Cell::new(0, 0), Cell::new(3, 0)));
        assert!(!line_of_sight(&g, Cell::new(0, 1), Cell::new(3, 1)));
        assert!(!line_of_sight(&g, Cell::new(0, 0), Cell::new(2, 2)), "through the block's corner");
        assert!(line_of_sight(&g, Cell::new(0, 2), Cell::new(3, 2)));
    }

    #[test]
    fn an_l_shaped_route_pulls_to_one_turn() {
        let g = grid(&["......", "####..", "......", "......"]);
        let mut a = AStar::new();
        let p = a.find_path(&g, Cell::new(0, 0), Cell::new(0, 3)).unwrap();
        let w = string_pull(&g, &p.cells);
        assert!(w.len() <= 4, "{w:?}");
        for pair in w.windows(2) {
            assert!(line_of_sight(&g, pair[0], pair[1]));
        }
        assert_eq!(w.first(), Some(&Cell::new(0, 0)));
        assert_eq!(w.last(), Some(&Cell::new(0, 3)));
    }

    #[test]
    fn open_room_is_a_single_segment() {
        let g = grid(&["........"; 8]);
        let mut a = AStar::new();
        let p = a.find_path(&g, Cell::new(0, 0), Cell::new(7, 3)).unwrap();
        assert_eq!(string_pull(&g, &p.cells), vec![Cell::new(0, 0), Cell::new(7, 3)]);
    }
}
