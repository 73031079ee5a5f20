//! Mapping: depth fused into a sparse voxel map, the floor found, and a 2D traversability grid
//! derived from both for the planner.

mod floor;
mod stage;
mod traversability;
mod voxel;

pub use floor::{FloorEstimate, CAMERA_HEIGHT_RATIO};
pub use stage::{MapSummary, Mapper, CELL_DROP_OFF, CELL_FREE, CELL_OBSTACLE, CELL_TOO_CLOSE, CELL_UNKNOWN};
pub use traversability::{body_radius_m, CellClass, GridCounts, TraversabilityGrid, CELL_M};
pub use voxel::{voxel_centre_m, voxel_of, FusionStats, Occupancy, VoxelMap, BLOCK_SIDE, MAX_BLOCKS, MAX_RANGE_M, VOXEL_M};
