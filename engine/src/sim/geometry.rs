//! Shapes of the simulated world (room frame: metres, +y up, floor at y = 0) and the
//! ray / footprint queries on them. Exact ray casts go through parry3d; this module adds the
//! cheap axis-aligned bounds the renderer culls with.

use glam::{Quat, Vec2, Vec3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Capsule, Cuboid, Cylinder};
use serde::{Deserialize, Serialize};

/// A solid in the room frame. Boxes turn about +y only (rooms are gravity aligned);
/// cylinders stand along +y; capsules (the simulated arm) may point anywhere.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Shape {
    Box { center_m: Vec3, half_extents_m: Vec3, yaw_rad: f32 },
    Cylinder { center_m: Vec3, radius_m: f32, half_height_m: f32 },
    Capsule { a_m: Vec3, b_m: Vec3, radius_m: f32 },
}

/// An axis-aligned box `[min_m, max_m]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub min_m: Vec3,
    pub max_m: Vec3,
}

impl Bounds {
    pub const EMPTY: Bounds = Bounds { min_m: Vec3::splat(f32::MAX), max_m: Vec3::splat(f32::MIN) };

    pub fn union(self, other: Bounds) -> Bounds {
        Bounds { min_m: self.min_m.min(other.min_m), max_m: self.max_m.max(other.max_m) }
    }

    pub fn center(&self) -> Vec3 {
        (self.min_m + self.max_m) * 0.5
    }

    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min_m).all() && p.cmple(self.max_m).all()
    }

    /// Distance from `p` to the box (0 inside).
    pub fn distance(&self, p: Vec3) -> f32 {
        (p.clamp(self.min_m, self.max_m) - p).length()
    }

    /// The 8 corners.
    pub fn corners(&self) -> [Vec3; 8] {
        let (a, b) = (self.min_m, self.max_m);
        [
            Vec3::new(a.x, a.y, a.z),
            Vec3::new(b.x, a.y, a.z),
            Vec3::new(a.x, b.y, a.z),
            Vec3::new(b.x, b.y, a.z),
            Vec3::new(a.x, a.y, b.z),
            Vec3::new(b.x, a.y, b.z),
            Vec3::new(a.x, b.y, b.z),
            Vec3::new(b.x, b.y, b.z),
        ]
    }

    /// Slab test: the ray's parameter interval inside the box, if any, given `1/dir`.
    #[inline]
    pub fn ray_interval(&self, origin: Vec3, inv_dir: Vec3) -> Option<(f32, f32)> {
        let t1 = (self.min_m - origin) * inv_dir;
        let t2 = (self.max_m - origin) * inv_dir;
        let t_near = t1.min(t2).max_element();
        let t_far = t1.max(t2).min_element();
        if t_far >= t_near.max(0.0) {
            Some((t_near.max(0.0), t_far))
        } else {
            None
        }
    }
}

/// A ray hit: parameter along a unit direction (metres) and the outward surface normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    pub distance_m: f32,
    pub normal: Vec3,
}

/// `v` rotated about +y by `angle` given its cosine and sine (right-handed: +x turns toward -z).
#[inline]
pub fn rotate_y(v: Vec3, cos: f32, sin: f32) -> Vec3 {
    Vec3::new(v.x * cos + v.z * sin, v.y, -v.x * sin + v.z * cos)
}

impl Shape {
    pub fn bounds(&self) -> Bounds {
        match *self {
            Shape::Box { center_m, half_extents_m, yaw_rad } => {
                let (s, c) = (libm::sinf(yaw_rad).abs(), libm::cosf(yaw_rad).abs());
                let hx = half_extents_m.x * c + half_extents_m.z * s;
                let hz = half_extents_m.x * s + half_extents_m.z * c;
                let h = Vec3::new(hx, half_extents_m.y, hz);
                Bounds { min_m: center_m - h, max_m: center_m + h }
            }
            Shape::Cylinder { center_m, radius_m, half_height_m } => {
                let h = Vec3::new(radius_m, half_height_m, radius_m);
                Bounds { min_m: center_m - h, max_m: center_m + h }
            }
            Shape::Capsule { a_m, b_m, radius_m } => {
                let r = Vec3::splat(radius_m);
                Bounds { min_m: a_m.min(b_m) - r, max_m: a_m.max(b_m) + r }
            }
        }
    }

    /// Lowest and highest y of the shape.
    pub fn y_range(&self) -> (f32, f32) {
        let b = self.bounds();
        (b.min_m.y, b.max_m.y)
    }

    /// Exact ray cast (parry3d) against the solid; `dir` must be a unit vector.
    /// A ray starting inside the solid hits at distance 0.
    pub fn cast_ray(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<RayHit> {
        match *self {
            Shape::Box { center_m, half_extents_m, yaw_rad } => {
                let (s, c) = (libm::sinf(yaw_rad), libm::cosf(yaw_rad));
                self.cast_box(origin, dir, max_m, center_m, half_extents_m, c, s)
            }
            _ => self.cast_ray_prepared(origin, dir, max_m, 1.0, 0.0),
        }
    }

    /// [`Shape::cast_ray`] with the box's yaw cosine and sine already computed (hot path).
    #[inline]
    pub fn cast_ray_prepared(&self, origin: Vec3, dir: Vec3, max_m: f32, cos_yaw: f32, sin_yaw: f32) -> Option<RayHit> {
        match *self {
            Shape::Box { center_m, half_extents_m, .. } => {
                self.cast_box(origin, dir, max_m, center_m, half_extents_m, cos_yaw, sin_yaw)
            }
            Shape::Cylinder { center_m, radius_m, half_height_m } => {
                let ray = Ray::new(origin - center_m, dir);
                let hit = Cylinder::new(half_height_m, radius_m).cast_local_ray_and_get_normal(&ray, max_m, true)?;
                Some(RayHit { distance_m: hit.time_of_impact, normal: hit.normal })
            }
            Shape::Capsule { a_m, b_m, radius_m } => {
                let ray = Ray::new(origin, dir);
                let hit = Capsule::new(a_m, b_m, radius_m).cast_local_ray_and_get_normal(&ray, max_m, true)?;
                Some(RayHit { distance_m: hit.time_of_impact, normal: hit.normal })
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn cast_box(&self, origin: Vec3, dir: Vec3, max_m: f32, center: Vec3, half: Vec3, c: f32, s: f32) -> Option<RayHit> {
        // Into the box frame: rotate by -yaw.
        let o = rotate_y(origin - center, c, -s);
        let d = rotate_y(dir, c, -s);
        let hit = Cuboid::new(half).cast_local_ray_and_get_normal(&Ray::new(o, d), max_m, true)?;
        Some(RayHit { distance_m: hit.time_of_impact, normal: rotate_y(hit.normal, c, s) })
    }

    /// Horizontal distance from floor point `p` (x, z) to the shape's footprint (0 inside).
    pub fn footprint_distance(&self, p: Vec2) -> f32 {
        match *self {
            Shape::Box { center_m, half_extents_m, yaw_rad } => {
                let (s, c) = (libm::sinf(yaw_rad), libm::cosf(yaw_rad));
                let local = rotate_y(Vec3::new(p.x - center_m.x, 0.0, p.y - center_m.z), c, -s);
                let q = Vec2::new(local.x.abs() - half_extents_m.x, local.z.abs() - half_extents_m.z);
                q.max(Vec2::ZERO).length()
            }
            Shape::Cylinder { center_m, radius_m, .. } => {
                ((p - Vec2::new(center_m.x, center_m.z)).length() - radius_m).max(0.0)
            }
            Shape::Capsule { a_m, b_m, radius_m } => {
                let a = Vec2::new(a_m.x, a_m.z);
                let ab = Vec2::new(b_m.x, b_m.z) - a;
                let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
                ((p - (a + ab * t)).length() - radius_m).max(0.0)
            }
        }
    }

    /// Points strictly inside the solid spread through it (for visibility tests: a ray toward
    /// one of them reaches it only through the shape's own surface).
    pub fn interior_samples(&self, per_axis: usize) -> Vec<Vec3> {
        let n = per_axis.clamp(1, 5);
        let frac = |i: usize| if n == 1 { 0.0 } else { -0.8 + 1.6 * i as f32 / (n - 1) as f32 };
        let mut out = Vec::new();
        match *self {
            Shape::Box { center_m, half_extents_m, yaw_rad } => {
                let (s, c) = (libm::sinf(yaw_rad), libm::cosf(yaw_rad));
                for i in 0..n {
                    for j in 0..n {
                        for k in 0..n {
                            let local = half_extents_m * Vec3::new(frac(i), frac(j), frac(k));
                            out.push(center_m + rotate_y(local, c, s));
                        }
                    }
                }
            }
            Shape::Cylinder { center_m, radius_m, half_height_m } => {
                let around = 2 * n + 2;
                for j in 0..n {
                    let y = half_height_m * frac(j);
                    out.push(center_m + Vec3::new(0.0, y, 0.0));
                    for a in 0..around {
                        let ang = std::f32::consts::TAU * a as f32 / around as f32;
                        let r = radius_m * 0.8;
                        out.push(center_m + Vec3::new(r * libm::cosf(ang), y, r * libm::sinf(ang)));
                    }
                }
            }
            Shape::Capsule { a_m, b_m, .. } => {
                for i in 0..n {
                    let t = if n == 1 { 0.5 } else { i as f32 / (n - 1) as f32 };
                    out.push(a_m.lerp(b_m, t));
                }
            }
        }
        out
    }

    /// Points on the shape's outline used to project its image-space box.
    pub fn outline_points(&self) -> Vec<Vec3> {
        match *self {
            Shape::Box { center_m, half_extents_m, yaw_rad } => {
                let (s, c) = (libm::sinf(yaw_rad), libm::cosf(yaw_rad));
                let mut out = Vec::with_capacity(8);
                for sx in [-1.0f32, 1.0] {
                    for sy in [-1.0f32, 1.0] {
                        for sz in [-1.0f32, 1.0] {
                            out.push(center_m + rotate_y(half_extents_m * Vec3::new(sx, sy, sz), c, s));
                        }
                    }
                }
                out
            }
            Shape::Cylinder { center_m, radius_m, half_height_m } => {
                let mut out = Vec::with_capacity(24);
                for y in [-half_height_m, half_height_m] {
                    for a in 0..12 {
                        let ang = std::f32::consts::TAU * a as f32 / 12.0;
                        out.push(center_m + Vec3::new(radius_m * libm::cosf(ang), y, radius_m * libm::sinf(ang)));
                    }
                }
                out
            }
            Shape::Capsule { .. } => self.bounds().corners().to_vec(),
        }
    }

    /// The parry shape and pose, for intersection tests.
    pub fn to_parry(&self) -> (parry3d::math::Pose, parry3d::shape::SharedShape) {
        use parry3d::math::Pose;
        use parry3d::shape::SharedShape;
        match *self {
            Shape::Box { center_m, half_extents_m, yaw_rad } => (
                Pose::from_parts(center_m, Quat::from_rotation_y(yaw_rad)),
                SharedShape::cuboid(half_extents_m.x, half_extents_m.y, half_extents_m.z),
            ),
            Shape::Cylinder { center_m, radius_m, half_height_m } => {
                (Pose::from_translation(center_m), SharedShape::cylinder(half_height_m, radius_m))
            }
            Shape::Capsule { a_m, b_m, radius_m } => (Pose::identity(), SharedShape::capsule(a_m, b_m, radius_m)),
        }
    }

    /// Whether two solids overlap (touching counts); `false` when parry cannot tell.
    pub fn intersects(&self, other: &Shape) -> bool {
        let (pa, sa) = self.to_parry();
        let (pb, sb) = other.to_parry();
        parry3d::query::intersection_test(&pa, sa.as_ref(), &pb, sb.as_ref()).is_ok_and(|i| i.intersecting)
    }
}

/// Horizontal facing angle for a floor direction `(dx, dz)`: yaw 0 faces -z, positive yaw turns
/// left (counter-clockwise seen from above), so the facing direction is `(-sin yaw, -cos yaw)`.
pub fn yaw_of_direction(d: Vec2) -> f32 {
    libm::atan2f(-d.x, -d.y)
}

/// Unit floor direction `(x, z)` of a facing `yaw`.
pub fn direction_of_yaw(yaw_rad: f32) -> Vec2 {
    Vec2::new(-libm::sinf(yaw_rad), -libm::cosf(yaw_rad))
}

/// `a` wrapped into (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    let tau = std::f32::consts::TAU;
    let mut x = a % tau;
    if x > std::f32::consts::PI {
        x -= tau;
    } else if x <= -std::f32::consts::PI {
        x += tau;
    }
    x
}

pub fn smoothstep(x: f32) -> f32 {
    let t = x.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_ray_hits_rotated_face() {
        let b = Shape::Box { center_m: Vec3::new(0.0, 1.0, -3.0), half_extents_m: Vec3::new(1.0, 1.0, 0.5), yaw_rad: 0.3 };
        let hit = b.cast_ray(Vec3::new(0.0, 1.0, 0.0), Vec3::NEG_Z, 10.0).unwrap();
        // Face at local z = +0.5 rotated by 0.3 rad: along the ray through the centre it is 0.5/cos(0.3) away.
        assert!((hit.distance_m - (3.0 - 0.5 / libm::cosf(0.3))).abs() < 1e-4, "{hit:?}");
        assert!(hit.normal.z > 0.9);
        assert!(b.footprint_distance(Vec2::new(0.0, -3.0)) == 0.0);
        assert!((b.footprint_distance(Vec2::new(0.0, 0.0)) - (3.0 - 0.5 / libm::cosf(0.3)) * libm::cosf(0.3)).abs() < 1e-3);
    }

    #[test]
    fn cylinder_ray_and_bounds() {
        let c = Shape::Cylinder { center_m: Vec3::new(2.0, 0.1, 0.0), radius_m: 0.04, half_height_m: 0.1 };
        let hit = c.cast_ray(Vec3::new(0.0, 0.1, 0.0), Vec3::X, 10.0).unwrap();
        assert!((hit.distance_m - 1.96).abs() < 1e-3, "{hit:?}");
        assert!(c.cast_ray(Vec3::new(0.0, 0.5, 0.0), Vec3::X, 10.0).is_none());
        let b = c.bounds();
        assert!((b.max_m.y - 0.2).abs() < 1e-6 && (b.min_m.x - 1.96).abs() < 1e-6);
    }

    #[test]
    fn yaw_conventions() {
        assert!(yaw_of_direction(Vec2::new(0.0, -1.0)).abs() < 1e-6);
        assert!((yaw_of_direction(Vec2::new(-1.0, 0.0)) - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let d = direction_of_yaw(0.7);
        assert!((yaw_of_direction(d) - 0.7).abs() < 1e-5);
        // Quat::from_rotation_y agrees with direction_of_yaw for the -z forward axis.
        let f = Quat::from_rotation_y(0.7) * Vec3::NEG_Z;
        assert!((f.x - d.x).abs() < 1e-5 && (f.z - d.y).abs() < 1e-5);
        assert!((wrap_angle(3.5) - (3.5 - std::f32::consts::TAU)).abs() < 1e-6);
    }

    #[test]
    fn intersection_test_works() {
        let a = Shape::Box { center_m: Vec3::ZERO, half_extents_m: Vec3::splat(0.5), yaw_rad: 0.0 };
        let b = Shape::Cylinder { center_m: Vec3::new(0.0, 0.6, 0.0), radius_m: 0.04, half_height_m: 0.09 };
        assert!(!a.intersects(&b));
        let c = Shape::Cylinder { center_m: Vec3::new(0.0, 0.55, 0.0), radius_m: 0.04, half_height_m: 0.09 };
        assert!(a.intersects(&c));
    }
}
