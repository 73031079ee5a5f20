//! Stray Scanner export directory to the engine's input log.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::odometry::{self, Row};
use super::{RGB_SIZE_PX, FORMAT};
use crate::import::assemble::{collect, Assembler, Sink};
use crate::import::axes::arkit_from_opencv;
use crate::import::error::{ImportError, SkipReason};
use crate::import::fsio::{check_dir, count_files, numbered_files, read_frame_file, read_text};
use crate::import::png_io::{decode_gray16, decode_gray8, depth_m_from_mm, GrayImage};
use crate::import::report::{ImportReport, Imported};
use crate::import::mp4;
use crate::input::{CameraFrame, DepthSize, Intrinsics, Pose, TrackingState};

/// Import a Stray Scanner export directory into a list of inputs.
pub fn import(dir: &Path) -> Result<Imported, ImportError> {
    collect(|sink| import_each(dir, sink))
}

/// Import a Stray Scanner export, handing each input to `sink` as soon as it is decoded
/// (so a long capture never sits in memory whole).
pub fn import_each(dir: &Path, sink: &mut Sink<'_>) -> Result<ImportReport, ImportError> {
    check_dir(dir)?;
    let odometry_path = dir.join("odometry.csv");
    let odometry = odometry::parse(&odometry_path, &read_text(&odometry_path)?)?;
    let mut asm = Assembler::new(FORMAT, sink);
    asm.note(format!("odometry.csv layout: {}", odometry.layout));

    let camera_matrix = read_camera_matrix(dir, odometry.has_intrinsics, &mut asm)?;
    let rgb_size = rgb_size(dir, &mut asm);
    asm.set_rgb_size(rgb_size);

    let depth_dir = dir.join("depth");
    let depth_files = numbered_files(&depth_dir, "png")?;
    if depth_files.is_empty() && count_files(&depth_dir, "npy") > 0 {
        return Err(ImportError::UnsupportedLayout {
            path: depth_dir,
            detail: "depth maps as .npy (early Stray Scanner versions) are not supported".into(),
        });
    }
    let confidence_files = numbered_files(&dir.join("confidence"), "png")?;
    let mut confidence = ConfidenceStats::default();
    let mut seen = BTreeSet::new();

    for row in odometry.rows {
        asm.count_read();
        let row = match row {
            Ok(row) => row,
            Err((frame, reason)) => {
                if let Some(f) = frame {
                    seen.insert(f);
                }
                asm.skip(frame, reason);
                continue;
            }
        };
        if !seen.insert(row.frame) {
            asm.skip(Some(row.frame), SkipReason::DuplicateFrame { frame: row.frame });
            continue;
        }
        if let Err(reason) = asm.check_timestamp(row.timestamp_s) {
            asm.skip(Some(row.frame), reason);
            continue;
        }
        let depth = match load_depth(&depth_dir, &depth_files, row.frame) {
            Ok(depth) => depth,
            Err(reason) => {
                asm.skip(Some(row.frame), reason);
                continue;
            }
        };
        let Some(k) = row.intrinsics.or(camera_matrix) else {
            let detail = "no intrinsics: the row has none and camera_matrix.csv is missing".to_string();
            asm.skip(Some(row.frame), SkipReason::BadRecord { line: Some(row.line), detail });
            continue;
        };
        let conf = confidence.load(confidence_files.get(&row.frame), &depth);
        asm.push(Some(row.frame), build_frame(&row, k, rgb_size, depth, conf))?;
    }

    for &frame in depth_files.keys().filter(|f| !seen.contains(f)) {
        asm.count_read();
        asm.skip(Some(frame), SkipReason::NoPose);
    }
    confidence.notes(&mut asm);
    if dir.join("imu.csv").is_file() {
        asm.note("imu.csv ignored: the engine takes no raw IMU input".into());
    }
    asm.finish()
}

fn read_camera_matrix(dir: &Path, has_row_intrinsics: bool, asm: &mut Assembler<'_, '_>) -> Result<Option<[f32; 4]>, ImportError> {
    let path = dir.join("camera_matrix.csv");
    match read_text(&path) {
        Ok(text) => {
            let (k, note) = odometry::parse_camera_matrix(&path, &text)?;
            if let Some(note) = note {
                asm.note(note);
            }
            Ok(Some(k))
        }
        // Per-frame intrinsics make the matrix file redundant.
        Err(ImportError::Missing { .. }) if has_row_intrinsics => Ok(None),
        Err(e) => Err(e),
    }
}

/// The colour size the intrinsics are for: `rgb.mp4`'s video track, else Stray's 1920x1440.
fn rgb_size(dir: &Path, asm: &mut Assembler<'_, '_>) -> (u32, u32) {
    let path = dir.join("rgb.mp4");
    if let Some(size) = mp4::video_size(&path) {
        return size;
    }
    let why = if path.exists() { "its size could not be read" } else { "it is absent" };
    asm.note(format!(
        "rgb.mp4: {why}; intrinsics taken as for {}x{} (Stray Scanner's colour size)",
        RGB_SIZE_PX.0, RGB_SIZE_PX.1
    ));
    RGB_SIZE_PX
}

fn depth_path(depth_dir: &Path, files: &BTreeMap<u64, PathBuf>, frame: u64) -> PathBuf {
    files.get(&frame).cloned().unwrap_or_else(|| depth_dir.join(format!("{frame:06}.png")))
}

fn load_depth(depth_dir: &Path, files: &BTreeMap<u64, PathBuf>, frame: u64) -> Result<GrayImage<f32>, SkipReason> {
    let path = depth_path(depth_dir, files, frame);
    let bytes = match read_frame_file(&path) {
        Ok(Some(bytes)) => bytes,
        Ok(None) => return Err(SkipReason::MissingDepth { path }),
        Err(error) => return Err(SkipReason::BadDepth { path, error }),
    };
    match decode_gray16(&bytes) {
        Ok(mm) => Ok(GrayImage { width_px: mm.width_px, height_px: mm.height_px, pixels: depth_m_from_mm(&mm.pixels) }),
        Err(error) => Err(SkipReason::BadDepth { path, error }),
    }
}

/// Confidence maps are optional per frame: problems are counted and noted, never fatal.
#[derive(Default)]
struct ConfidenceStats {
    missing: usize,
    bad: usize,
    first_bad: Option<String>,
}

impl ConfidenceStats {
    fn load(&mut self, path: Option<&PathBuf>, depth: &GrayImage<f32>) -> Vec<u8> {
        let Some(path) = path else {
            self.missing += 1;
            return Vec::new();
        };
        let decoded = read_frame_file(path).and_then(|b| match b {
            Some(bytes) => decode_gray8(&bytes),
            None => Err(crate::import::error::DecodeError::Read("vanished".into())),
        });
        match decoded {
            Ok(c) if (c.width_px, c.height_px) == (depth.width_px, depth.height_px) => c.pixels,
            Ok(c) => self.bad_one(path, format!("{}x{} px, depth is {}x{}", c.width_px, c.height_px, depth.width_px, depth.height_px)),
            Err(e) => self.bad_one(path, e.to_string()),
        }
    }

    fn bad_one(&mut self, path: &Path, why: String) -> Vec<u8> {
        self.bad += 1;
        if self.first_bad.is_none() {
            self.first_bad = Some(format!("{}: {why}", path.display()));
        }
        Vec::new()
    }

    fn notes(&self, asm: &mut Assembler<'_, '_>) {
        if self.missing > 0 {
            asm.note(format!("{} frames have no confidence map (imported without one)", self.missing));
        }
        if let Some(first) = &self.first_bad {
            asm.note(format!("{} confidence maps unusable (imported without one), first: {first}", self.bad));
        }
    }
}

fn build_frame(row: &Row, k: [f32; 4], rgb_size: (u32, u32), depth: GrayImage<f32>, confidence: Vec<u8>) -> CameraFrame {
    let q_cv = glam::Quat::from_array(row.orientation_xyzw);
    CameraFrame {
        timestamp_s: row.timestamp_s,
        world_from_camera: Pose { position_m: row.position_m, orientation_xyzw: arkit_from_opencv(q_cv).to_array() },
        intrinsics: Intrinsics { fx: k[0], fy: k[1], cx: k[2], cy: k[3], width_px: rgb_size.0, height_px: rgb_size.1 },
        tracking: TrackingState::Normal,
        depth_size: Some(DepthSize { width_px: depth.width_px, height_px: depth.height_px }),
        depth_m: depth.pixels,
        confidence,
    }
}
