//! A* on an 8-connected grid without corner cutting.
//!
//! Costs are fixed-point integers: a straight step is 2^24, a diagonal step round(sqrt(2) * 2^24).
//! Integer costs make equal-f ties exact (they are broken toward larger g, which expands fewer
//! nodes), and the 2^24 scale keeps the rounding of sqrt(2) below 1e-7 per diagonal step, so path
//! lengths match the published Moving AI optima (coarse scales such as 1000/1414 do not).
//! Search state (g and a generation stamp per cell) is kept between queries and never cleared.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::grid::{Cell, Grid, MOVES};

pub const COST_ORTHOGONAL: u64 = 1 << 24;
/// round(sqrt(2) * 2^24)
pub const COST_DIAGONAL: u64 = 23_726_566;

#[derive(Debug, Clone, PartialEq)]
pub struct PathResult {
    /// Cells from start to goal inclusive.
    pub cells: Vec<Cell>,
    /// Fixed-point cost including extra cell costs.
    pub cost: u64,
    /// Geometric length in cells (orthogonal 1, diagonal sqrt 2), without extra costs.
    pub length_cells: f64,
    pub expanded: u32,
}

/// Reusable A* search state for grids up to the size it last saw.
#[derive(Debug, Default)]
pub struct AStar {
    g: Vec<u64>,
    parent: Vec<u32>,
    stamp: Vec<u32>,
    closed_stamp: Vec<u32>,
    generation: u32,
    heap: BinaryHeap<(Reverse<u128>, u32)>,
}


fn octile(a: Cell, b: Cell) -> u64 {
    let dx = (a.x as i64 - b.x as i64).unsigned_abs();
    let dy = (a.y as i64 - b.y as i64).unsigned_abs();
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    COST_DIAGONAL * lo + COST_ORTHOGONAL * (hi - lo)
}

/// Heap key: smaller f first, then larger g.
fn key(f: u64, g: u64) -> Reverse<u128> {
    Reverse(((f as u128) << 64) | (u64::MAX - g) as u128)
}

impl AStar {
    pub fn new() -> AStar {
        AStar::default()
    }

    fn prepare(&mut self, n: usize) {
        if self.g.len() < n {
            self.g.resize(n, 0);
            self.parent.resize(n, u32::MAX);
            self.stamp.resize(n, 0);
            self.closed_stamp.resize(n, 0);
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            // Stamps wrapped: clear once every 4 billion queries.
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.closed_stamp.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
        self.heap.clear();
    }

    /// Shortest path from `start` to the first reached cell of `goals` (`is_goal`), guided by the
    /// octile distance to `target` (pass the goal itself for a single goal; for a goal region
    /// the heuristic must not overestimate, so pass a cell of the region nearest the start or use
    /// `find_path_dijkstra`).
    pub fn find_path(&mut self, grid: &Grid, start: Cell, goal: Cell) -> Option<PathResult> {
        self.search(grid, start, |c| c == goal, |c| octile(c, goal))
    }

    /// Shortest path to any cell for which `is_goal` holds (no heuristic: uniform-cost search).
    pub fn find_path_to_any(&mut self, grid: &Grid, start: Cell, is_goal: impl Fn(Cell) -> bool) -> Option<PathResult> {
        self.search(grid, start, is_goal, |_| 0)
    }

    /// Shortest path to any cell of a goal region, guided by `h`, which must never exceed the
    /// true remaining cost (e.g. the straight-line distance to the region, in fixed-point units).
    pub fn find_path_to_region(
        &mut self,
        grid: &Grid,
        start: Cell,
        is_goal: impl Fn(Cell) -> bool,
        h: impl Fn(Cell) -> u64,
    ) -> Option<PathResult> {
        self.search(grid, start, is_goal, h)
    }

    fn search(&mut self, grid: &Grid, start: Cell, is_goal: impl Fn(Cell) -> bool, h: impl Fn(Cell) -> u64) -> Option<PathResult> {
        if !grid.is_passable(start) {
            return None;
        }
        let n = grid.width() as usize * grid.height() as usize;
        self.prepare(n);
        let gen = self.generation;
        let w = grid.width() as i64;
        let s = grid.index(start);
        self.g[s] = 0;
        self.parent[s] = u32::MAX;
        self.stamp[s] = gen;
        self.heap.push((key(h(start), 0), s as u32));
        let mut expanded = 0u32;
        while let Some((Reverse(k), node)) = self.heap.pop() {
            let node = node as usize;
            let g_node = u64::MAX - (k as u64);
            if self.closed_stamp[node] == gen || g_node != self.g[node] {
                continue; // stale entry
            }
            self.closed_stamp[node] = gen;
            expanded += 1;
            let cell = grid.cell(node);
            if is_goal(cell) {
                return Some(self.reconstruct(grid, node, expanded));
            }
            let (x, y) = (cell.x as i64, cell.y as i64);
            let mut mask = grid.moves_at(node);
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let Some(&(dx, dy, diagonal)) = MOVES.get(k) else { break };
                let (nx, ny) = (x + dx, y + dy);
                let next = (ny * w + nx) as usize;
                if self.closed_stamp[next] == gen {
                    continue;
                }
                let step = if diagonal { COST_DIAGONAL } else { COST_ORTHOGONAL };
                let g_next = g_node + step + grid.extra_cost(next);
                if self.stamp[next] != gen || g_next < self.g[next] {
                    self.stamp[next] = gen;
                    self.g[next] = g_next;
                    self.parent[next] = node as u32;
                    let f = g_next + h(grid.cell(next));
                    self.heap.push((key(f, g_next), next as u32));
                }
            }
        }
        None
    }

    fn reconstruct(&self, grid: &Grid, goal: usize, expanded: u32) -> PathResult {
        let mut cells = vec![grid.cell(goal)];
        let mut node = goal;
        let mut length_cells = 0.0;
        while self.parent[node] != u32::MAX {
            let p = self.parent[node] as usize;
            let (a, b) = (grid.cell(p), grid.cell(node));
            length_cells += if a.x != b.x && a.y != b.y { std::f64::consts::SQRT_2 } else { 1.0 };
            cells.push(a);
            node = p;
        }
        cells.reverse();
        PathResult { cells, cost: self.g[goal], length_cells, expanded }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::grid::tests::grid;

    #[test]
    fn straight_and_diagonal_lengths() {
        let g = grid(&["....", "....", "...."]);
        let mut a = AStar::new();
        assert_eq!(a.find_path(&g, Cell::new(0, 0), Cell::new(3, 0)).unwrap().length_cells, 3.0);
        let p = a.find_path(&g, Cell::new(0, 0), Cell::new(3, 2)).unwrap();
        assert!((p.length_cells - (1.0 + 2.0 * std::f64::consts::SQRT_2)).abs() < 1e-9);
    }

    #[test]
    fn never_cuts_corners() {
        // Going from top-left to bottom-right around a single block must not squeeze diagonally past it.
        let g = grid(&["..", "#."]);
        let mut a = AStar::new();
        let p = a.find_path(&g, Cell::new(0, 0), Cell::new(1, 1)).unwrap();
        assert_eq!(p.length_cells, 2.0);
        let g = grid(&[".#", "#."]);
        assert!(a.find_path(&g, Cell::new(0, 0), Cell::new(1, 1)).is_none());
    }

    #[test]
    fn blocked_start_or_unreachable_goal() {
        let g = grid(&["#..", "###", "..."]);
        let mut a = AStar::new();
        assert!(a.find_path(&g, Cell::new(0, 0), Cell::new(2, 2)).is_none());
        assert!(a.find_path(&g, Cell::new(1, 0), Cell::new(2, 2)).is_none());
        assert!(a.find_path(&g, Cell::new(9, 9), Cell::new(2, 2)).is_none());
    }

    #[test]
    fn extra_cost_steers_away() {
        let mut g = grid(&[".....", ".....", "....."]);
        for x in 1..4 {
            g.set_extra_cost(Cell::new(x, 1), COST_ORTHOGONAL * 10);
        }
        let mut a = AStar::new();
        let p = a.find_path(&g, Cell::new(0, 1), Cell::new(4, 1)).unwrap();
        assert!(p.cells.iter().all(|c| c.y != 1 || c.x == 0 || c.x == 4));
    }

    #[test]
    fn state_is_reused_across_queries_and_grids() {
        let mut a = AStar::new();
        let big = grid(&["......", "......"]);
        let small = grid(&["..."]);
        for _ in 0..3 {
            assert_eq!(a.find_path(&big, Cell::new(0, 0), Cell::new(5, 1)).unwrap().cells.len(), 6);
            assert_eq!(a.find_path(&small, Cell::new(0, 0), Cell::new(2, 0)).unwrap().cells.len(), 3);
        }
    }
}
