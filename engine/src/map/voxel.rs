//! Sparse voxel occupancy map: 5 cm voxels in hashed 8x8x8 blocks, log-odds per voxel, depth
//! fused with free-space clearing along each ray so things that moved or were mis-seen fade out.
//!
//! Why these choices:
//! - 5 cm voxels: the body radius is ~25 cm and a chair leg ~3 cm; 5 cm keeps legs visible after
//!   one frame while a room (12 x 13 x 3 m) stays near 4 000 blocks (6 MB).
//! - Blocks of 8^3 (40 cm): one hash lookup serves a whole neighbourhood of a ray, and a block
//!   column (40 x 40 cm) is the unit the traversability grid re-derives when it changes.
//! - Pixel stride 2: at the 5 m range limit two depth pixels are 4.7 cm apart (fx ~ 211 px at
//!   256 wide), less than a voxel, so the stride loses no voxel and quarters the work.
//! - Endpoints are deduplicated per voxel before any update, and rays are cast only to one endpoint
//!   per 20 cm cell (the coarse level): neighbouring rays clear the same voxels anyway, and this
//!   cut fusion from 4.2 to 1.6 ms a frame (median, L1 session) at 470 instead of 1 530 rays.
//! - Integer log-odds (tenths): hits +0.85, misses -0.4, clamped to [-2.0, 3.5] as OctoMap does,
//!   so a voxel seen occupied many times needs several clear views before it is dropped, and a
//!   moved object disappears within about a second of 10 Hz views.
//!
//! Iteration order never depends on hashing: blocks live in a `Vec` in creation order and changed
//! block columns are reported sorted, so replays are identical natively and in wasm.

use std::collections::{BTreeSet, HashMap};
use std::hash::{BuildHasherDefault, Hasher};

use glam::{IVec3, Vec3};

use crate::input::CameraFrame;

pub const VOXEL_M: f32 = 0.05;
pub const BLOCK_SIDE: i32 = 8;
const BLOCK_VOXELS: usize = (BLOCK_SIDE * BLOCK_SIDE * BLOCK_SIDE) as usize;
/// Depth pixels used per frame: every `PIXEL_STRIDE`-th in both directions (see module docs).
pub const PIXEL_STRIDE: usize = 2;
/// ARKit LiDAR returns are reliable to about 5 m; beyond that they are not fused.
pub const MAX_RANGE_M: f32 = 5.0;
/// Returns closer than this are the user's own body or clothing.
pub const MIN_RANGE_M: f32 = 0.15;
/// Lowest ARKit confidence fused (0 low, 1 medium, 2 high): low-confidence pixels sit on edges
/// and grazing surfaces, where depth smears between foreground and background.
pub const MIN_CONFIDENCE: u8 = 1;
/// Clearing stops this far (in voxels) before the hit, so grazing rays do not erase the floor or
/// a table top they skim just before the return.
const CLEAR_STOP_VOXELS: f32 = 1.5;
/// Rays are cast to one endpoint per cell of this many voxels a side.
const COARSE_SHIFT: u32 = 2;

/// Log-odds in tenths.
const LOG_ODDS_HIT: i8 = 9;
const LOG_ODDS_MISS: i8 = -4;
const LOG_ODDS_MIN: i8 = -20;
const LOG_ODDS_MAX: i8 = 35;
/// Never observed.
const UNKNOWN: i8 = i8::MIN;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Occupancy {
    Unknown,
    Free,
    Occupied,
}

fn classify(log_odds: i8) -> Occupancy {
    match log_odds {
        UNKNOWN => Occupancy::Unknown,
        l if l > 0 => Occupancy::Occupied,
        _ => Occupancy::Free,
    }
}

/// Work done by one [`VoxelMap::integrate`] call.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FusionStats {
    /// Depth pixels that passed range and confidence checks.
    pub points: u32,
    /// Distinct endpoint voxels updated as hits.
    pub endpoints: u32,
    /// Rays cast for clearing.
    pub rays: u32,
    /// Voxel miss updates applied (each voxel at most once a frame).
    pub cleared: u32,
}

#[derive(Clone)]
struct Block {
    log_odds: [i8; BLOCK_VOXELS],
    /// The frame that last updated each voxel: a voxel is updated at most once per frame, and a
    /// hit in this frame protects it from this frame's clearing rays.
    stamp: [u32; BLOCK_VOXELS],
}

impl Block {
    fn new() -> Block {
        Block { log_odds: [UNKNOWN; BLOCK_VOXELS], stamp: [0; BLOCK_VOXELS] }
    }
}

/// FxHash: a fixed, platform-independent hasher (std's default is randomly seeded per process,
/// which is harmless for lookups but we avoid it so no behaviour can ever depend on it).
#[derive(Default, Clone, Copy)]
struct FxHasher(u64);

impl Hasher for FxHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
}

type FxBuild = BuildHasherDefault<FxHasher>;

/// Block coordinates of a voxel, and the voxel's index inside its block.
fn split(v: IVec3) -> (IVec3, usize) {
    let b = IVec3::new(v.x.div_euclid(BLOCK_SIDE), v.y.div_euclid(BLOCK_SIDE), v.z.div_euclid(BLOCK_SIDE));
    let l = v - b * BLOCK_SIDE;
    (b, ((l.y * BLOCK_SIDE + l.z) * BLOCK_SIDE + l.x) as usize)
}

/// Pack a voxel key into a sortable u64 (21 bits an axis: +-52 km at 5 cm).
fn pack(v: IVec3) -> u64 {
    let f = |c: i32| ((c + (1 << 20)) as u64) & 0x1F_FFFF;
    (f(v.x) << 42) | (f(v.y) << 21) | f(v.z)
}

fn unpack(k: u64) -> IVec3 {
    let f = |s: u32| (((k >> s) & 0x1F_FFFF) as i32) - (1 << 20);
    IVec3::new(f(42), f(21), f(0))
}

/// Voxel key of a world point (metres).
pub fn voxel_of(p_world_m: Vec3) -> IVec3 {
    (p_world_m / VOXEL_M).floor().as_ivec3()
}

/// Centre of a voxel in world metres.
pub fn voxel_centre_m(v: IVec3) -> Vec3 {
    (v.as_vec3() + Vec3::splat(0.5)) * VOXEL_M
}

/// Voxels whose world coordinates stay inside this range are mapped; anything beyond (a pose
/// kilometres away, a corrupt translation that passed validation) is ignored.
const MAX_COORD_VOXELS: i32 = 1 << 19;
/// At most this many blocks (2.5 KiB each: 160 MiB, the volume of a dozen rooms of 10 x 10 x
/// 3 m) are kept, so poses that wander (a broken host, a session of hours) cannot grow memory
/// without bound. Once full, space not yet mapped stays unknown and the engine says so.
pub const MAX_BLOCKS: usize = 65_536;

#[derive(Default)]
pub struct VoxelMap {
    index: HashMap<IVec3, u32, FxBuild>,
    keys: Vec<IVec3>,
    /// Boxed one by one: a `Vec<Block>` doubled its 2.5 KiB-a-block buffer as the map grew
    /// (20 MiB to 40 MiB at 8,192 blocks in the 30-minute soak), and wasm memory, which never
    /// shrinks, held old and new at once. Growing now moves pointers.
    blocks: Vec<Box<Block>>,
    /// Block columns (x, z) with a voxel that changed class since the last `take_changed_columns`.
    changed_columns: BTreeSet<(i32, i32)>,
    /// Block rows (y) present per block column, for the grid's column scans.
    column_rows: HashMap<(i32, i32), Vec<i32>, FxBuild>,
    frame: u32,
    last_block: Option<(IVec3, u32)>,
    scratch_endpoints: Vec<u64>,
    /// (coarse cell, endpoint) pairs: one clearing ray per coarse cell.
    scratch_rays: Vec<(u64, u64)>,
}

impl std::fmt::Debug for VoxelMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VoxelMap").field("blocks", &self.blocks.len()).field("frame", &self.frame).finish()
    }
}

impl VoxelMap {
    pub fn new() -> VoxelMap {
        VoxelMap::default()
    }

    pub fn block_count(&self) -> usize {
        self.blocks.len()
    }

    /// No block can be added: new space is no longer mapped.
    pub fn is_full(&self) -> bool {
        self.blocks.len() >= MAX_BLOCKS
    }

    pub fn occupancy(&self, v: IVec3) -> Occupancy {
        let (b, i) = split(v);
        match self.index.get(&b) {
            Some(&bi) => self.blocks.get(bi as usize).map_or(Occupancy::Unknown, |blk| classify(blk.log_odds[i])),
            None => Occupancy::Unknown,
        }
    }

    /// Block columns changed since the last call, sorted; the caller re-derives what it drew from them.
    pub fn take_changed_columns(&mut self) -> Vec<(i32, i32)> {
        std::mem::take(&mut self.changed_columns).into_iter().collect()
    }

    /// The distinct endpoint voxels of the last integrated frame (for the floor estimate).
    pub fn last_endpoints(&self) -> impl Iterator<Item = IVec3> + '_ {
        self.scratch_endpoints.iter().map(|&k| unpack(k))
    }

    /// Block rows present in a block column, ascending.
    pub fn column_rows(&self, column: (i32, i32)) -> &[i32] {
        self.column_rows.get(&column).map_or(&[], |v| v.as_slice())
    }

    /// Visit every observed voxel of a block column as (voxel x, voxel y, voxel z, class), block
    /// by block: one hash lookup per block instead of one per voxel.
    pub fn for_each_known_in_column(&self, column: (i32, i32), mut visit: impl FnMut(i32, i32, i32, Occupancy)) {
        for &by in self.column_rows(column) {
            let b = IVec3::new(column.0, by, column.1);
            let Some(block) = self.index.get(&b).and_then(|&i| self.blocks.get(i as usize)) else { continue };
            for (i, &lo) in block.log_odds.iter().enumerate() {
                if lo == UNKNOWN {
                    continue;
                }
                let i = i as i32;
                let (lx, lz, ly) = (i % BLOCK_SIDE, (i / BLOCK_SIDE) % BLOCK_SIDE, i / (BLOCK_SIDE * BLOCK_SIDE));
                visit(b.x * BLOCK_SIDE + lx, b.y * BLOCK_SIDE + ly, b.z * BLOCK_SIDE + lz, classify(lo));
            }
        }
    }

    /// Every block column that holds a block, sorted.
    pub fn columns(&self) -> Vec<(i32, i32)> {
        let mut c: Vec<(i32, i32)> = self.column_rows.keys().copied().collect();
        c.sort_unstable();
        c
    }

    /// Fuse one frame's depth. Frames without depth or without normal tracking change nothing
    /// (the caller decides; this only needs a pose it can trust).
    pub fn integrate(&mut self, frame: &CameraFrame) -> FusionStats {
        let mut stats = FusionStats::default();
        let Some(size) = frame.depth_size else { return stats };
        let (w, h) = (size.width_px as usize, size.height_px as usize);
        if frame.depth_m.len() != w * h {
            return stats;
        }
        self.frame = self.frame.wrapping_add(1).max(1);
        let k = frame.intrinsics.scaled_to(size.width_px, size.height_px);
        let world_from_camera = frame.world_from_camera.to_affine();
        let origin_m = world_from_camera.translation.into();
        if !in_range(voxel_of(origin_m)) {
            return stats;
        }

        let mut endpoints = std::mem::take(&mut self.scratch_endpoints);
        endpoints.clear();
        for v in (PIXEL_STRIDE / 2..h).step_by(PIXEL_STRIDE) {
            for u in (PIXEL_STRIDE / 2..w).step_by(PIXEL_STRIDE) {
                let i = v * w + u;
                let depth_m = frame.depth_m[i];
                if !(MIN_RANGE_M..=MAX_RANGE_M).contains(&depth_m) {
                    continue;
                }
                if frame.confidence.get(i).is_some_and(|&c| c < MIN_CONFIDENCE) {
                    continue;
                }
                let p_world = world_from_camera.transform_point3(k.unproject(u as f32 + 0.5, v as f32 + 0.5, depth_m));
                let key = voxel_of(p_world);
                if in_range(key) {
                    stats.points += 1;
                    endpoints.push(pack(key));
                }
            }
        }
        endpoints.sort_unstable();
        endpoints.dedup();
        stats.endpoints = endpoints.len() as u32;

        // Hits first: they stamp their voxels, which keeps this frame's rays from clearing them.
        for &e in &endpoints {
            self.update(unpack(e), LOG_ODDS_HIT);
        }

        // Endpoints are sorted by x first, so equal coarse cells are not all adjacent: sort by
        // (coarse key, endpoint) and keep the first endpoint of each coarse key.
        let mut rays = std::mem::take(&mut self.scratch_rays);
        rays.clear();
        rays.extend(endpoints.iter().map(|&e| {
            let v = unpack(e);
            (pack(IVec3::new(v.x >> COARSE_SHIFT, v.y >> COARSE_SHIFT, v.z >> COARSE_SHIFT)), e)
        }));
        rays.sort_unstable();
        rays.dedup_by_key(|p| p.0);
        for &(_, e) in &rays {
            stats.cleared += self.clear_ray(origin_m, voxel_centre_m(unpack(e)));
            stats.rays += 1;
        }
        self.scratch_endpoints = endpoints;
        self.scratch_rays = rays;
        stats
    }

    /// Apply a miss to every voxel the segment passes, stopping short of the end (Amanatides-Woo).
    fn clear_ray(&mut self, from_m: Vec3, to_m: Vec3) -> u32 {
        let delta = to_m - from_m;
        let length_m = delta.length();
        let stop_m = length_m - CLEAR_STOP_VOXELS * VOXEL_M;
        if !(stop_m > 0.0) {
            return 0;
        }
        let dir = delta / length_m;
        let mut v = voxel_of(from_m);
        let step = IVec3::new(sign(dir.x), sign(dir.y), sign(dir.z));
        let next_boundary = |c: i32, s: i32| (c + (s > 0) as i32) as f32 * VOXEL_M;
        let t_to = |o: f32, d: f32, b: f32| if d != 0.0 { (b - o) / d } else { f32::INFINITY };
        let mut t_max = Vec3::new(
            t_to(from_m.x, dir.x, next_boundary(v.x, step.x)),
            t_to(from_m.y, dir.y, next_boundary(v.y, step.y)),
            t_to(from_m.z, dir.z, next_boundary(v.z, step.z)),
        );
        let inv = |d: f32| if d != 0.0 { VOXEL_M / d.abs() } else { f32::INFINITY };
        let t_delta = Vec3::new(inv(dir.x), inv(dir.y), inv(dir.z));
        let mut cleared = 0;
        let mut t = 0.0;
        // A ray of 5 m crosses at most ~3 * 100 voxels; the cap guards against float stalls.
        for _ in 0..(3.0 * MAX_RANGE_M / VOXEL_M) as usize + 8 {
            if t > stop_m {
                break;
            }
            cleared += self.update(v, LOG_ODDS_MISS) as u32;
            if t_max.x <= t_max.y && t_max.x <= t_max.z {
                v.x += step.x;
                t = t_max.x;
                t_max.x += t_delta.x;
            } else if t_max.y <= t_max.z {
                v.y += step.y;
                t = t_max.y;
                t_max.y += t_delta.y;
            } else {
                v.z += step.z;
                t = t_max.z;
                t_max.z += t_delta.z;
            }
        }
        cleared
    }

    fn block_index(&mut self, b: IVec3) -> Option<usize> {
        if let Some((key, i)) = self.last_block {
            if key == b {
                return Some(i as usize);
            }
        }
        let i = match self.index.get(&b) {
            Some(&i) => i,
            None if self.is_full() => return None,
            None => {
                let i = self.blocks.len() as u32;
                self.blocks.push(Box::new(Block::new()));
                self.keys.push(b);
                self.index.insert(b, i);
                let rows = self.column_rows.entry((b.x, b.z)).or_default();
                if let Err(at) = rows.binary_search(&b.y) {
                    rows.insert(at, b.y);
                }
                i
            }
        };
        self.last_block = Some((b, i));
        Some(i as usize)
    }

    /// One voxel update, at most once per voxel per frame. Returns whether it was applied.
    fn update(&mut self, v: IVec3, delta: i8) -> bool {
        let (b, i) = split(v);
        let Some(bi) = self.block_index(b) else { return false };
        let frame = self.frame;
        let Some(block) = self.blocks.get_mut(bi) else { return false };
        if block.stamp[i] == frame {
            return false;
        }
        block.stamp[i] = frame;
        let before = block.log_odds[i];
        let base = if before == UNKNOWN { 0 } else { before };
        let after = base.saturating_add(delta).clamp(LOG_ODDS_MIN, LOG_ODDS_MAX);
        block.log_odds[i] = after;
        if classify(before) != classify(after) {
            self.changed_columns.insert((b.x, b.z));
        }
        true
    }
}

fn sign(x: f32) -> i32 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

fn in_range(v: IVec3) -> bool {
    // Compare instead of `abs()`: a saturated float-to-int cast gives i32::MIN, whose abs overflows.
    v.cmpgt(IVec3::splat(-MAX_COORD_VOXELS)).all() && v.cmplt(IVec3::splat(MAX_COORD_VOXELS)).all()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::{DepthSize, Intrinsics, Pose, TrackingState};
    use glam::Quat;

    /// A 64x48 camera (fx 120 px, so stride-2 pixels are under a voxel apart at 2 m) at `position` looking along -z (yaw 0), every pixel at `depth_m`.
    fn flat_frame(position: Vec3, depth_m: f32) -> CameraFrame {
        let (w, h) = (64u32, 48u32);
        CameraFrame {
            timestamp_s: 0.0,
            world_from_camera: Pose::from_rotation_translation(Quat::IDENTITY, position),
            intrinsics: Intrinsics { fx: 120.0, fy: 120.0, cx: 32.0, cy: 24.0, width_px: w, height_px: h },
            tracking: TrackingState::Normal,
            depth_size: Some(DepthSize { width_px: w, height_px: h }),
            depth_m: vec![depth_m; (w * h) as usize],
            confidence: vec![2; (w * h) as usize],
        }
    }

    #[test]
    fn pack_round_trips() {
        for v in [IVec3::ZERO, IVec3::new(-1, 2, -3), IVec3::splat(-(1 << 19) + 1), IVec3::splat((1 << 19) - 1)] {
            assert_eq!(unpack(pack(v)), v);
        }
    }

    #[test]
    fn a_wall_is_occupied_and_the_space_before_it_free() {
        let mut map = VoxelMap::new();
        let stats = map.integrate(&flat_frame(Vec3::new(0.0, 1.2, 0.0), 2.0));
        assert!(stats.endpoints > 0 && stats.rays > 0 && stats.cleared > 0, "{stats:?}");
        // Depth is measured along -z, so the wall is the plane z = -2.
        assert_eq!(map.occupancy(voxel_of(Vec3::new(0.0, 1.2, -2.0))), Occupancy::Occupied);
        assert_eq!(map.occupancy(voxel_of(Vec3::new(0.0, 1.2, -1.0))), Occupancy::Free);
        assert_eq!(map.occupancy(voxel_of(Vec3::new(0.0, 1.2, -3.0))), Occupancy::Unknown);
        assert!(!map.take_changed_columns().is_empty());
        assert!(map.take_changed_columns().is_empty());
    }

    #[test]
    fn a_moved_object_is_cleared_by_later_views() {
        let mut map = VoxelMap::new();
        let at = voxel_of(Vec3::new(0.0, 1.2, -1.0));
        map.integrate(&flat_frame(Vec3::new(0.0, 1.2, 0.0), 1.0));
        assert_eq!(map.occupancy(at), Occupancy::Occupied);
        // The object is gone: the camera now sees the wall behind it.
        let mut frames_to_clear = 0;
        for _ in 0..20 {
            map.integrate(&flat_frame(Vec3::new(0.0, 1.2, 0.0), 3.0));
            frames_to_clear += 1;
            if map.occupancy(at) == Occupancy::Free {
                break;
            }
        }
        assert_eq!(map.occupancy(at), Occupancy::Free);
        assert!(frames_to_clear <= 4, "took {frames_to_clear} frames");
    }

    #[test]
    fn bad_depth_changes_nothing() {
        let mut map = VoxelMap::new();
        let mut f = flat_frame(Vec3::ZERO, f32::NAN);
        assert_eq!(map.integrate(&f).points, 0);
        f.depth_m.truncate(10);
        assert_eq!(map.integrate(&f), FusionStats::default());
        let far = flat_frame(Vec3::splat(1e9), 1.0);
        assert_eq!(map.integrate(&far).points, 0);
        assert_eq!(map.block_count(), 0);
    }
}
