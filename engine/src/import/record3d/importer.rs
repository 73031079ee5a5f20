//! Record3D "EXR + JPG" export directory to the engine's input log.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::metadata::{self, Metadata};
use super::FORMAT;
use crate::import::assemble::{collect, Assembler, Sink};
use crate::import::error::{ImportError, SkipReason};
use crate::import::exr_io::decode_depth;
use crate::import::fsio::{check_dir, count_files, numbered_files, read_frame_file, read_text};
use crate::import::png_io::GrayImage;
use crate::import::report::{ImportReport, Imported};
use crate::input::{CameraFrame, DepthSize, Intrinsics, Pose, TrackingState};

/// Import a Record3D EXR + JPG export directory into a list of inputs.
pub fn import(dir: &Path) -> Result<Imported, ImportError> {
    collect(|sink| import_each(dir, sink))
}

/// Import a Record3D export, handing each input to `sink` as soon as it is decoded.
pub fn import_each(dir: &Path, sink: &mut Sink<'_>) -> Result<ImportReport, ImportError> {
    check_dir(dir)?;
    let meta_path = first_existing(dir, "metadata.json", "metadata");
    let meta = metadata::parse(&meta_path, &read_text(&meta_path)?)?;
    let depth_dir = first_existing(dir, "depth", "rgbd");
    let depth_files = numbered_files(&depth_dir, "exr")?;
    if depth_files.is_empty() && count_files(&depth_dir, "depth") > 0 {
        // An unpacked `.r3d`: LZFSE-compressed float32 depth, which we cannot decode.
        return Err(ImportError::UnsupportedLayout {
            path: depth_dir,
            detail: "LZFSE-compressed .depth files (an unpacked .r3d) are not supported: export \"EXR + JPG\" from Record3D".into(),
        });
    }

    let mut asm = Assembler::new(FORMAT, sink);
    asm.set_rgb_size(meta.rgb_size_px);
    for note in &meta.notes {
        asm.note(note.clone());
    }
    for (index, pose) in meta.poses.iter().enumerate() {
        asm.count_read();
        let frame_no = Some(index as u64);
        match build_frame(&meta, index, pose, &depth_dir, &depth_files, &asm) {
            Ok(f) => asm.push(frame_no, f)?,
            Err(reason) => asm.skip(frame_no, reason),
        }
    }
    for &index in depth_files.keys().filter(|&&i| i >= meta.poses.len() as u64) {
        asm.count_read();
        asm.skip(Some(index), SkipReason::NoPose);
    }
    let rgb = count_files(&dir.join("rgb"), "jpg") + count_files(&depth_dir, "jpg");
    if rgb > 0 {
        asm.note(format!("{rgb} colour JPGs ignored: the engine takes depth and poses only"));
    }
    asm.finish()
}

fn build_frame(
    meta: &Metadata,
    index: usize,
    pose: &Result<[f32; 7], String>,
    depth_dir: &Path,
    depth_files: &BTreeMap<u64, PathBuf>,
    asm: &Assembler<'_, '_>,
) -> Result<CameraFrame, SkipReason> {
    let bad = |detail: String| SkipReason::BadRecord { line: None, detail: format!("metadata poses[{index}]: {detail}") };
    let pose = pose.as_ref().map_err(|e| bad(e.clone()))?;
    let timestamp_s = meta.timestamps_s.get(index).copied().ok_or_else(|| bad("no timestamp".into()))?;
    asm.check_timestamp(timestamp_s)?;
    let k = meta
        .per_frame_k
        .as_ref()
        .and_then(|list| list.get(index).copied().flatten())
        .or(meta.k)
        .ok_or_else(|| bad("no intrinsics for this frame".into()))?;
    let depth = load_depth(depth_dir, depth_files, index as u64)?;
    if let Some((dw, dh)) = meta.depth_size_px {
        if (dw, dh) != (depth.width_px, depth.height_px) {
            return Err(SkipReason::DepthSizeMismatch {
                width_px: depth.width_px,
                height_px: depth.height_px,
                expected_width_px: dw,
                expected_height_px: dh,
            });
        }
    }
    let (w, h) = meta.rgb_size_px;
    Ok(CameraFrame {
        timestamp_s,
        // OpenGL camera axes are ARKit's: no conversion.
        world_from_camera: Pose { position_m: [pose[4], pose[5], pose[6]], orientation_xyzw: [pose[0], pose[1], pose[2], pose[3]] },
        intrinsics: Intrinsics { fx: k[0], fy: k[1], cx: k[2], cy: k[3], width_px: w, height_px: h },
        tracking: TrackingState::Normal,
        depth_size: Some(DepthSize { width_px: depth.width_px, height_px: depth.height_px }),
        depth_m: depth.pixels,
        confidence: Vec::new(),
    })
}

fn load_depth(depth_dir: &Path, files: &BTreeMap<u64, PathBuf>, index: u64) -> Result<GrayImage<f32>, SkipReason> {
    let path = files.get(&index).cloned().unwrap_or_else(|| depth_dir.join(format!("{index}.exr")));
    match read_frame_file(&path) {
        Ok(Some(bytes)) => decode_depth(&bytes).map_err(|error| SkipReason::BadDepth { path, error }),
        Ok(None) => Err(SkipReason::MissingDepth { path }),
        Err(error) => Err(SkipReason::BadDepth { path, error }),
    }
}

/// `dir/primary`, or `dir/alternative` when only that exists (the `.r3d` archive and some
/// export versions name them differently); errors then name the primary.
fn first_existing(dir: &Path, primary: &str, alternative: &str) -> PathBuf {
    let first = dir.join(primary);
    let other = dir.join(alternative);
    if !first.exists() && other.exists() {
        other
    } else {
        first
    }
}
