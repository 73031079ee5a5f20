//! The LiDAR depth map: one ray per depth pixel from the true camera pose, ARKit z-depth
//! (distance along the optical axis), range-proportional noise, whole-millimetre quantisation,
//! dropouts, flying pixels at depth edges, and a 0/1/2 confidence from range, incidence and reflectivity.
//!
//! Speed: the image is cut into 16 x 16 pixel tiles; per frame each tile keeps only the
//! primitives whose bounds meet the tile's view pyramid within range, and every ray slab-tests
//! those bounds before the exact parry3d cast.

use glam::{Quat, Vec3};

use super::options::DepthOptions;
use super::scene::{Primitive, Scene};
use crate::input::Intrinsics;
use crate::rng::Rng;

const TILE_PX: usize = 16;

/// A rendered depth map: metres (0.0 = no return) and confidence, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    pub width_px: u32,
    pub height_px: u32,
    pub depth_m: Vec<f32>,
    pub confidence: Vec<u8>,
}

/// A clean hit per pixel before noise.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelHit {
    depth_m: f32,
    range_m: f32,
    cos_incidence: f32,
    reflectivity: f32,
}

const NO_HIT: PixelHit = PixelHit { depth_m: 0.0, range_m: 0.0, cos_incidence: 0.0, reflectivity: 0.0 };

/// The depth camera: per-pixel ray directions (camera frame) and tile pyramids, computed once.
#[derive(Debug, Clone)]
pub struct DepthCamera {
    pub intrinsics: Intrinsics,
    dirs: Vec<Vec3>,
    tiles_x: usize,
    tiles_y: usize,
    /// Inward normals of each tile's four side planes (camera frame).
    tile_planes: Vec<[Vec3; 4]>,
}

impl DepthCamera {
    /// `intrinsics` already scaled to the depth map size.
    pub fn new(intrinsics: Intrinsics) -> DepthCamera {
        let (w, h) = (intrinsics.width_px as usize, intrinsics.height_px as usize);
        let ray = |u: f32, v: f32| intrinsics.unproject(u, v, 1.0).normalize();
        let mut dirs = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                dirs.push(ray(u as f32 + 0.5, v as f32 + 0.5));
            }
        }
        let tiles_x = w.div_ceil(TILE_PX);
        let tiles_y = h.div_ceil(TILE_PX);
        let mut tile_planes = Vec::with_capacity(tiles_x * tiles_y);
        for ty in 0..tiles_y {
            for tx in 0..tiles_x {
                let (u0, v0) = ((tx * TILE_PX) as f32, (ty * TILE_PX) as f32);
                let (u1, v1) = (((tx + 1) * TILE_PX).min(w) as f32, ((ty + 1) * TILE_PX).min(h) as f32);
                let corners = [ray(u0, v0), ray(u1, v0), ray(u1, v1), ray(u0, v1)];
                let centre = ray((u0 + u1) / 2.0, (v0 + v1) / 2.0);
                let mut planes = [Vec3::ZERO; 4];
                for i in 0..4 {
                    let n = corners[i].cross(corners[(i + 1) % 4]);
                    planes[i] = if n.dot(centre) < 0.0 { -n } else { n };
                }
                tile_planes.push(planes);
            }
        }
        DepthCamera { intrinsics, dirs, tiles_x, tiles_y, tile_planes }
    }

    /// Render from the true camera pose (`rotation`, `position`, room frame). `extra` are moving
    /// primitives (the arm). `rng` drives the noise and faults.
    pub fn render(
        &self,
        scene: &Scene,
        extra: &[Primitive],
        rotation: Quat,
        position: Vec3,
        opts: &DepthOptions,
        rng: &mut Rng,
    ) -> DepthImage {
        let hits = self.trace(scene, extra, rotation, position, opts.max_range_m);
        self.sense(&hits, opts, rng)
    }

    fn trace(&self, scene: &Scene, extra: &[Primitive], rotation: Quat, origin: Vec3, max_range_m: f32) -> Vec<PixelHit> {
        let (w, h) = (self.intrinsics.width_px as usize, self.intrinsics.height_px as usize);
        let statics = scene.primitives();
        let prim = |i: u32| -> &Primitive {
            let i = i as usize;
            if i < statics.len() {
                &statics[i]
            } else {
                &extra[i - statics.len()]
            }
        };
        let all = (statics.len() + extra.len()) as u32;
        // Cull by range once, then per tile by its pyramid.
        let near: Vec<u32> = (0..all).filter(|&i| prim(i).bounds.distance(origin) < max_range_m).collect();
        let mut hits = vec![NO_HIT; w * h];
        let mut candidates: Vec<u32> = Vec::with_capacity(near.len());
        for ty in 0..self.tiles_y {
            for tx in 0..self.tiles_x {
                let planes = self.tile_planes[ty * self.tiles_x + tx].map(|n| rotation * n);
                candidates.clear();
                for &i in &near {
                    let b = &prim(i).bounds;
                    let outside = planes.iter().any(|n| {
                        let p = Vec3::new(
                            if n.x >= 0.0 { b.max_m.x } else { b.min_m.x },
                            if n.y >= 0.0 { b.max_m.y } else { b.min_m.y },
                            if n.z >= 0.0 { b.max_m.z } else { b.min_m.z },
                        );
                        n.dot(p - origin) < 0.0
                    });
                    if !outside {
                        candidates.push(i);
                    }
                }
                for v in ty * TILE_PX..((ty + 1) * TILE_PX).min(h) {
                    for u in tx * TILE_PX..((tx + 1) * TILE_PX).min(w) {
                        let dir_cam = self.dirs[v * w + u];
                        let dir = rotation * dir_cam;
                        let inv = dir.recip();
                        let mut best_t = max_range_m;
                        let mut best: Option<(u32, Vec3)> = None;
                        for &i in &candidates {
                            let p = prim(i);
                            match p.bounds.ray_interval(origin, inv) {
                                Some((t_near, _)) if t_near < best_t => {}
                                _ => continue,
                            }
                            if let Some(hit) = p.cast(origin, dir, best_t) {
                                if hit.distance_m < best_t {
                                    best_t = hit.distance_m;
                                    best = Some((i, hit.normal));
                                }
                            }
                        }
                        if let Some((i, normal)) = best {
                            hits[v * w + u] = PixelHit {
                                depth_m: best_t * -dir_cam.z,
                                range_m: best_t,
                                cos_incidence: normal.dot(dir).abs().min(1.0),
                                reflectivity: prim(i).reflectivity,
                            };
                        }
                    }
                }
            }
        }
        hits
    }

    fn sense(&self, hits: &[PixelHit], o: &DepthOptions, rng: &mut Rng) -> DepthImage {
        let (w, h) = (self.intrinsics.width_px as usize, self.intrinsics.height_px as usize);
        let mut depth_m = vec![0.0f32; w * h];
        let mut confidence = vec![0u8; w * h];
        for (i, hit) in hits.iter().enumerate() {
            let d = hit.depth_m;
            if d <= 0.0 || hit.range_m < o.min_range_m {
                continue;
            }
            // Dropouts: random, and more on dark surfaces far away.
            let dark = hit.reflectivity < o.medium_reflectivity * 1.5 && hit.range_m > o.dark_dropout_range_m;
            let p_drop = o.dropout_rate as f64 + if dark { o.dark_dropout_rate as f64 } else { 0.0 };
            if p_drop > 0.0 && rng.chance(p_drop) {
                continue;
            }
            let mut value = d;
            let mut conf = confidence_of(hit, o);
            // Flying pixels where the depth jumps to a neighbour (right or below).
            let (u, v) = (i % w, i / w);
            let mut neighbour = None;
            if u + 1 < w && is_edge(d, hits[i + 1].depth_m, o.edge_jump_ratio) {
                neighbour = Some(hits[i + 1].depth_m);
            } else if v + 1 < h && is_edge(d, hits[i + w].depth_m, o.edge_jump_ratio) {
                neighbour = Some(hits[i + w].depth_m);
            }
            if let Some(n) = neighbour {
                if o.flying_pixel_rate > 0.0 && rng.chance(o.flying_pixel_rate as f64) {
                    value = d + (n - d) * rng.uniform() as f32;
                    conf = 0;
                } else {
                    conf = conf.min(1);
                }
            }
            let sd = (o.sigma_base_m + o.sigma_per_m * hit.range_m)
                * (1.0 + o.grazing_gain * (1.0 - hit.cos_incidence))
                * (1.0 + o.dark_gain * (1.0 - hit.reflectivity));
            if sd > 0.0 {
                value += sd * rng.normal() as f32;
            }
            depth_m[i] = quantise_mm(value);
            confidence[i] = if depth_m[i] > 0.0 { conf } else { 0 };
        }
        DepthImage { width_px: w as u32, height_px: h as u32, depth_m, confidence }
    }
}

fn is_edge(d: f32, other: f32, ratio: f32) -> bool {
    other > 0.0 && (d - other).abs() > ratio * d.min(other)
}

fn confidence_of(hit: &PixelHit, o: &DepthOptions) -> u8 {
    if hit.range_m <= o.high_range_m && hit.cos_incidence >= o.high_cos && hit.reflectivity >= o.high_reflectivity {
        2
    } else if hit.range_m <= o.medium_range_m && hit.cos_incidence >= o.medium_cos && hit.reflectivity >= o.medium_reflectivity {
        1
    } else {
        0
    }
}

/// Depth as a session stores it: whole millimetres in 16 bits (`mm as f32 / 1000.0`); 0 = no return.
pub fn quantise_mm(d_m: f32) -> f32 {
    if d_m.is_nan() || d_m <= 0.0005 {
        return 0.0;
    }
    let mm = libm::roundf(d_m * 1000.0).min(u16::MAX as f32) as u16;
    mm as f32 / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::room::Room;

    fn empty_room() -> Room {
        let json = r#"{
          "format": "touvigation-room", "version": 1, "name": "box",
          "size_m": [6.0, 8.0], "ceiling_height_m": 3.0,
          "start": {"position_m": [3.0, 4.0], "yaw_deg": 0},
          "target_object": {"label": "thermos cup", "class": "cup", "radius_m": 0.04, "height_m": 0.2},
          "objects": [{"id": "black", "material": "black leather", "parts": [{"shape": "box", "center_m": [5.0, 0.5, 1.0], "size_m": [1.0, 1.0, 1.0]}]}],
          "targets": [{"id": "T1", "support": "floor", "position_m": [1.0, 0.0, 6.0]}]
        }"#;
        Room::from_json(json).unwrap()
    }

    fn camera() -> DepthCamera {
        let k = Intrinsics { fx: 1450.0, fy: 1450.0, cx: 960.0, cy: 720.0, width_px: 1920, height_px: 1440 };
        DepthCamera::new(k.scaled_to(256, 192))
    }

    #[test]
    fn wall_at_known_distance_reads_as_flat_z_depth() {
        let room = empty_room();
        let scene = Scene::new(&room, None);
        // Camera 2.0 m from the north wall (z = 0), looking straight at it (-z), level.
        let depth = camera().render(&scene, &[], Quat::IDENTITY, Vec3::new(2.5, 1.5, 2.0), &DepthOptions { sigma_base_m: 0.0, sigma_per_m: 0.0, dropout_rate: 0.0, ..DepthOptions::default() }, &mut Rng::new(1));
        let (w, h) = (256usize, 192usize);
        // Every pixel sees the wall (the image spans +-34 degrees, the wall is 6 m wide and 3 m high).
        for v in [0, h / 2, h - 1] {
            for u in [0, w / 2, w - 1] {
                assert_eq!(depth.depth_m[v * w + u], 2.0, "pixel ({u}, {v})");
            }
        }
        assert_eq!(depth.confidence[(h / 2) * w + w / 2], 2);
    }

    #[test]
    fn noise_is_range_proportional_and_quantised() {
        let room = empty_room();
        let scene = Scene::new(&room, None);
        let cam = camera();
        let o = DepthOptions { dropout_rate: 0.0, flying_pixel_rate: 0.0, ..DepthOptions::default() };
        let sd_at = |dist: f32| {
            let img = cam.render(&scene, &[], Quat::IDENTITY, Vec3::new(2.5, 1.5, dist), &o, &mut Rng::new(9));
            let w = 256usize;
            let xs: Vec<f32> = (60..130).flat_map(|v| (90..160).map(move |u| (u, v))).map(|(u, v)| img.depth_m[v * w + u]).collect();
            assert!(xs.iter().all(|&x| (x * 1000.0 - libm::roundf(x * 1000.0)).abs() < 1e-3));
            let mean = xs.iter().sum::<f32>() / xs.len() as f32;
            ((xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32).sqrt(), mean)
        };
        let (sd1, m1) = sd_at(1.0);
        let (sd4, m4) = sd_at(4.0);
        assert!((m1 - 1.0).abs() < 0.002 && (m4 - 4.0).abs() < 0.005, "{m1} {m4}");
        assert!(sd4 > 2.0 * sd1, "sd at 1 m {sd1}, at 4 m {sd4}");
        assert!(sd1 > 0.003 && sd1 < 0.02, "{sd1}");
    }

    #[test]
    fn dark_and_grazing_surfaces_lose_confidence() {
        let room = empty_room();
        let scene = Scene::new(&room, None);
        let o = DepthOptions { dropout_rate: 0.0, dark_dropout_rate: 0.0, ..DepthOptions::default() };
        // Look east at the black leather box from 1.5 m: reflectivity 0.08 is below medium's 0.1, so low.
        let q = Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2);
        let img = camera().render(&scene, &[], q, Vec3::new(3.0, 0.5, 1.0), &o, &mut Rng::new(3));
        let c = img.confidence[96 * 256 + 128];
        let d = img.depth_m[96 * 256 + 128];
        assert!((d - 1.5).abs() < 0.05, "{d}");
        assert_eq!(c, 0);
        // The floor seen 5 degrees below the horizon from 0.3 m up (3.4 m away) is grazing: low confidence.
        let v = (96.0 + 1450.0 * 256.0 / 1920.0 * libm::tanf(5f32.to_radians())) as usize;
        let img = camera().render(&scene, &[], Quat::IDENTITY, Vec3::new(3.0, 0.3, 7.5), &o, &mut Rng::new(3));
        let d = img.depth_m[v * 256 + 128];
        assert!((d - 3.43).abs() < 0.15, "{d}");
        assert_eq!(img.confidence[v * 256 + 128], 0);
    }

    #[test]
    fn quantise_is_whole_millimetres() {
        assert_eq!(quantise_mm(1.23449), 1.234);
        assert_eq!(quantise_mm(0.0), 0.0);
        assert_eq!(quantise_mm(f32::NAN), 0.0);
        assert_eq!(quantise_mm(100.0), 65.535);
        assert_eq!(((quantise_mm(2.5) * 1000.0).round() as u16) as f32 / 1000.0, quantise_mm(2.5));
    }
}
