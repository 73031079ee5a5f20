//! The mapping stage as the engine runs it: every depth frame with normal tracking is fused,
//! the floor re-estimated, and the grid re-derived where the map changed (everywhere when the
//! floor layer moved).

use serde::{Deserialize, Serialize};

use super::floor::FloorEstimate;
use super::traversability::{body_radius_m, CellClass, GridCounts, TraversabilityGrid, CELL_M};
use super::voxel::{FusionStats, VoxelMap};
use crate::input::{CameraFrame, TrackingState};

/// Grid cell codes handed to drawing hosts (one byte a cell, row-major, rows along +z).
pub const CELL_UNKNOWN: u8 = 0;
pub const CELL_FREE: u8 = 1;
pub const CELL_OBSTACLE: u8 = 2;
pub const CELL_DROP_OFF: u8 = 3;
/// Free or unknown, but closer to an obstacle than the body radius: the body would touch it.
pub const CELL_TOO_CLOSE: u8 = 4;

#[derive(Debug, Default)]
pub struct Mapper {
    voxels: VoxelMap,
    floor: FloorEstimate,
    grid: TraversabilityGrid,
    last_fusion: FusionStats,
    frames_fused: u64,
}

/// What the snapshot says about the map (the cells themselves go to hosts as bytes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSummary {
    pub frames_fused: u64,
    pub blocks: u32,
    pub floor_y_m: Option<f32>,
    /// World (x, z) of the grid's minimum corner.
    pub grid_origin_m: [f32; 2],
    pub grid_cell_m: f32,
    pub grid_width: u32,
    pub grid_height: u32,
    pub grid_revision: u64,
    pub free_cells: u32,
    pub obstacle_cells: u32,
    pub drop_off_cells: u32,
    pub unknown_cells: u32,
}

impl Mapper {
    /// A mapper that already holds `grid` (tests of the stages that read the map).
    #[cfg(test)]
    pub(crate) fn with_grid(grid: TraversabilityGrid) -> Mapper {
        Mapper { grid, ..Mapper::default() }
    }

    pub fn on_frame(&mut self, frame: &CameraFrame, user_height_m: f32) {
        if frame.tracking != TrackingState::Normal || frame.depth_size.is_none() {
            return;
        }
        self.last_fusion = self.voxels.integrate(frame);
        self.frames_fused += 1;
        let camera_y_m = frame.world_from_camera.position_m[1];
        let floor_moved = self.floor.add(self.voxels.last_endpoints(), camera_y_m, user_height_m);
        let Some(floor_y_m) = self.floor.floor_y_m() else { return };
        let columns = if floor_moved {
            let _ = self.voxels.take_changed_columns();
            self.voxels.columns()
        } else {
            self.voxels.take_changed_columns()
        };
        self.grid.update_columns(&self.voxels, &columns, floor_y_m, user_height_m);
    }

    pub fn voxels(&self) -> &VoxelMap {
        &self.voxels
    }
    pub fn grid(&self) -> &TraversabilityGrid {
        &self.grid
    }
    pub fn floor_y_m(&self) -> Option<f32> {
        self.floor.floor_y_m()
    }
    pub fn last_fusion(&self) -> FusionStats {
        self.last_fusion
    }

    pub fn summary(&self) -> MapSummary {
        let GridCounts { unknown, free, obstacle, drop_off } = self.grid.counts();
        let (ox, oz) = self.grid.origin_m();
        MapSummary {
            frames_fused: self.frames_fused,
            blocks: self.voxels.block_count() as u32,
            floor_y_m: self.floor.floor_y_m(),
            grid_origin_m: [ox, oz],
            grid_cell_m: CELL_M,
            grid_width: self.grid.width(),
            grid_height: self.grid.height(),
            grid_revision: self.grid.revision(),
            free_cells: free,
            obstacle_cells: obstacle,
            drop_off_cells: drop_off,
            unknown_cells: unknown,
        }
    }

    /// One code byte per grid cell (see the `CELL_*` constants), for drawing.
    pub fn cell_codes(&self, user_height_m: f32) -> Vec<u8> {
        let radius_m = body_radius_m(user_height_m);
        self.grid
            .classes()
            .iter()
            .zip(self.grid.clearances_m())
            .map(|(&c, &d)| match c {
                CellClass::Obstacle => CELL_OBSTACLE,
                CellClass::DropOff => CELL_DROP_OFF,
                _ if d < radius_m => CELL_TOO_CLOSE,
                CellClass::Free => CELL_FREE,
                CellClass::Unknown => CELL_UNKNOWN,
            })
            .collect()
    }
}
