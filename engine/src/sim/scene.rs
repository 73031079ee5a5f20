//! The ray-castable scene: every solid of a room (floor, ceiling, perimeter walls, object parts,
//! the target object) as primitives with their owner and LiDAR reflectivity, indexed by a parry3d BVH.

use glam::Vec3;
use parry3d::bounding_volume::Aabb;
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::Ray;
use serde::Serialize;

use super::geometry::{Bounds, RayHit, Shape};
use super::room::{Room, Target};

/// Thickness of the floor, ceiling and wall slabs built around the room box.
pub const SLAB_M: f32 = 0.2;

/// What a primitive belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Owner {
    Floor,
    Ceiling,
    Wall,
    /// Index into `Room::objects`.
    Object(u32),
    /// The target object at the chosen target position.
    Target,
    /// The simulated person's arm and hand.
    Arm,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    pub shape: Shape,
    pub bounds: Bounds,
    pub owner: Owner,
    pub reflectivity: f32,
    cos_yaw: f32,
    sin_yaw: f32,
}

impl Primitive {
    pub fn new(shape: Shape, owner: Owner, reflectivity: f32) -> Primitive {
        let yaw = match shape {
            Shape::Box { yaw_rad, .. } => yaw_rad,
            _ => 0.0,
        };
        Primitive {
            shape,
            bounds: shape.bounds(),
            owner,
            reflectivity,
            cos_yaw: libm::cosf(yaw),
            sin_yaw: libm::sinf(yaw),
        }
    }

    /// Exact cast of a unit-direction ray.
    #[inline]
    pub fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<RayHit> {
        self.shape.cast_ray_prepared(origin, dir, max_m, self.cos_yaw, self.sin_yaw)
    }
}

/// A hit in the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneHit {
    pub distance_m: f32,
    pub normal: Vec3,
    pub owner: Owner,
    pub reflectivity: f32,
}

pub struct Scene {
    prims: Vec<Primitive>,
    bvh: Bvh,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene").field("primitives", &self.prims.len()).finish()
    }
}

impl Scene {
    /// The room's solids, plus the target object standing at `target` when given.
    pub fn new(room: &Room, target: Option<&Target>) -> Scene {
        let (w, d, h) = (room.size_m.x, room.size_m.y, room.ceiling_height_m);
        let t = SLAB_M;
        let slab = |c: Vec3, he: Vec3| Shape::Box { center_m: c, half_extents_m: he, yaw_rad: 0.0 };
        let mut prims = vec![
            Primitive::new(slab(Vec3::new(w / 2.0, -t / 2.0, d / 2.0), Vec3::new(w / 2.0 + t, t / 2.0, d / 2.0 + t)), Owner::Floor, room.floor.reflectivity),
            Primitive::new(slab(Vec3::new(w / 2.0, h + t / 2.0, d / 2.0), Vec3::new(w / 2.0 + t, t / 2.0, d / 2.0 + t)), Owner::Ceiling, room.walls.reflectivity),
        ];
        let walls = [
            (Vec3::new(w / 2.0, h / 2.0, -t / 2.0), Vec3::new(w / 2.0 + t, h / 2.0, t / 2.0)),
            (Vec3::new(w / 2.0, h / 2.0, d + t / 2.0), Vec3::new(w / 2.0 + t, h / 2.0, t / 2.0)),
            (Vec3::new(-t / 2.0, h / 2.0, d / 2.0), Vec3::new(t / 2.0, h / 2.0, d / 2.0)),
            (Vec3::new(w + t / 2.0, h / 2.0, d / 2.0), Vec3::new(t / 2.0, h / 2.0, d / 2.0)),
        ];
        for (c, he) in walls {
            prims.push(Primitive::new(slab(c, he), Owner::Wall, room.walls.reflectivity));
        }
        for (i, o) in room.objects.iter().enumerate() {
            for p in &o.parts {
                prims.push(Primitive::new(p.shape, Owner::Object(i as u32), p.reflectivity));
            }
        }
        if let Some(target) = target {
            prims.push(Primitive::new(room.target_shape(target), Owner::Target, room.target_object.reflectivity));
        }
        let aabbs: Vec<Aabb> = prims.iter().map(|p| Aabb::new(p.bounds.min_m, p.bounds.max_m)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Scene { prims, bvh }
    }

    pub fn primitives(&self) -> &[Primitive] {
        &self.prims
    }

    /// Nearest hit of a unit-direction ray among the scene and `extra` (moving) primitives.
    pub fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32, extra: &[Primitive]) -> Option<SceneHit> {
        let ray = Ray::new(origin, dir);
        let prims = &self.prims;
        let mut best = self
            .bvh
            .cast_ray(&ray, max_m, |leaf, best_m| prims.get(leaf as usize).and_then(|p| p.cast(origin, dir, best_m)).map(|h| h.distance_m))
            .and_then(|(leaf, _)| {
                let p = prims.get(leaf as usize)?;
                let hit = p.cast(origin, dir, max_m)?;
                Some(SceneHit { distance_m: hit.distance_m, normal: hit.normal, owner: p.owner, reflectivity: p.reflectivity })
            });
        for p in extra {
            let limit = best.map_or(max_m, |b| b.distance_m);
            if let Some(hit) = p.cast(origin, dir, limit) {
                if hit.distance_m < limit {
                    best = Some(SceneHit { distance_m: hit.distance_m, normal: hit.normal, owner: p.owner, reflectivity: p.reflectivity });
                }
            }
        }
        best
    }
}
