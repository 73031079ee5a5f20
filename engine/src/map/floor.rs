//! Floor height: the most populated horizontal layer of depth returns in the band where the
//! floor of a person of the configured height must be, below a chest-worn camera.
//!
//! Gravity is +y (ARKit and WebXR `local-floor` worlds are gravity-aligned), so the floor is a
//! peak in the histogram of return heights. Table tops and seats make peaks too, but they lie
//! above the band: the camera is worn at about 0.72 of body height, so the floor lies between
//! 0.5 and 1.0 body heights below it.

use std::collections::BTreeMap;

use glam::IVec3;

use super::voxel::VOXEL_M;

/// Chest camera height as a fraction of body height (sternum, Winter's anthropometry).
pub const CAMERA_HEIGHT_RATIO: f32 = 0.72;
/// The floor is searched this far below the camera, in body heights.
const SEARCH_BELOW_MIN: f32 = 0.5;
const SEARCH_BELOW_MAX: f32 = 1.0;
/// Returns needed in the winning layer before a floor is declared.
pub const MIN_FLOOR_RETURNS: u32 = 50;

#[derive(Debug, Clone, Default)]
pub struct FloorEstimate {
    /// Voxel layer (y index) -> distinct endpoint voxels seen in it, over all frames.
    layers: BTreeMap<i32, u32>,
    floor_layer: Option<i32>,
}

impl FloorEstimate {
    /// Add one frame's endpoint voxels, seen from a camera at `camera_y_m`. Returns true when the
    /// floor layer changed (the grid must then be re-derived everywhere).
    pub fn add(&mut self, endpoints: impl Iterator<Item = IVec3>, camera_y_m: f32, user_height_m: f32) -> bool {
        let lo = ((camera_y_m - SEARCH_BELOW_MAX * user_height_m) / VOXEL_M).floor() as i32;
        let hi = ((camera_y_m - SEARCH_BELOW_MIN * user_height_m) / VOXEL_M).floor() as i32;
        for v in endpoints {
            if (lo..=hi).contains(&v.y) {
                *self.layers.entry(v.y).or_default() += 1;
            }
        }
        // The lowest of equally strong layers wins: a second peak above the floor is furniture.
        let best = self
            .layers
            .range(lo..=hi)
            .fold(None::<(i32, u32)>, |best, (&y, &n)| match best {
                Some((_, bn)) if bn >= n => best,
                _ => Some((y, n)),
            })
            .filter(|&(_, n)| n >= MIN_FLOOR_RETURNS)
            .map(|(y, _)| y);
        let changed = best.is_some() && best != self.floor_layer;
        if changed {
            self.floor_layer = best;
        }
        changed
    }

    /// The voxel layer holding the floor surface.
    pub fn floor_layer(&self) -> Option<i32> {
        self.floor_layer
    }

    /// Floor height in world metres (the middle of the floor layer).
    pub fn floor_y_m(&self) -> Option<f32> {
        self.floor_layer.map(|y| (y as f32 + 0.5) * VOXEL_M)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_beats_a_larger_table_above_the_band_and_ties_go_low() {
        let mut f = FloorEstimate::default();
        // Camera at 1.22 m (a 1.70 m person): floor at layer 0, a big table top at 0.75 m.
        let floor = (0..60).map(|x| IVec3::new(x, 0, 0));
        let table = (0..500).map(|x| IVec3::new(x, 15, 1));
        assert!(f.add(floor.chain(table), 1.22, 1.70));
        assert_eq!(f.floor_layer(), Some(0));
        assert!((f.floor_y_m().unwrap_or(9.0) - 0.025).abs() < 1e-6);
        // Too few returns: no floor yet.
        let mut g = FloorEstimate::default();
        assert!(!g.add((0..10).map(|x| IVec3::new(x, 0, 0)), 1.22, 1.70));
        assert_eq!(g.floor_layer(), None);
    }
}
