//! The engine's input log to a Stray Scanner export directory (the newer layout, with
//! per-frame intrinsics), so recorded or simulated sessions can go through the same importer.

use std::fmt::Write as _;
use std::path::Path;

use super::RGB_SIZE_PX;
use crate::import::axes::opencv_from_arkit;
use crate::import::error::ExportError;
use crate::import::frames_to_export::{export_frames, ExportFrame};
use crate::import::fsio::{prepare_export_dir, write_file};
use crate::import::png_io::{depth_mm_from_m, encode_gray16, encode_gray8};
use crate::import::report::ExportSummary;
use crate::input::Input;

pub const ODOMETRY_HEADER: &str =
    "timestamp, frame, x, y, z, qx, qy, qz, qw, fx, fy, cx, cy, distortion_center_x, distortion_center_y";

/// Write every frame with a depth map as `depth/NNNNNN.png` (16-bit millimetres, so depth is
/// quantised to 1 mm and saturates at 65.535 m), `confidence/NNNNNN.png` when the frame has
/// one, `odometry.csv` (OpenCV camera axes, intrinsics rescaled to 1920x1440) and
/// `camera_matrix.csv` (the first frame's). `rgb.mp4` and `imu.csv` are not written.
/// Non-frame inputs are ignored. `dir` must not exist or be empty.
pub fn export(dir: &Path, inputs: &[(f64, Input)]) -> Result<ExportSummary, ExportError> {
    let (frames, mut summary) = export_frames(inputs)?;
    prepare_export_dir(dir, &["depth", "confidence"])?;
    let mut odometry = String::with_capacity(frames.len() * 160);
    odometry.push_str(ODOMETRY_HEADER);
    odometry.push('\n');
    let mut first_k = None;
    for (n, frame) in frames.iter().enumerate() {
        write_images(dir, n, frame)?;
        let k = frame.frame.intrinsics.scaled_to(RGB_SIZE_PX.0, RGB_SIZE_PX.1);
        first_k.get_or_insert(k);
        let p = frame.frame.world_from_camera.position_m;
        let q = opencv_from_arkit(glam::Quat::from_array(frame.frame.world_from_camera.orientation_xyzw));
        let _ = writeln!(
            odometry,
            "{}, {n:06}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, , ",
            frame.frame.timestamp_s, p[0], p[1], p[2], q.x, q.y, q.z, q.w, k.fx, k.fy, k.cx, k.cy
        );
        summary.frames_written += 1;
    }
    write_file(&dir.join("odometry.csv"), odometry.as_bytes())?;
    if let Some(k) = first_k {
        let matrix = format!("{}, 0.0, {}\n0.0, {}, {}\n0.0, 0.0, 1.0", k.fx, k.cx, k.fy, k.cy);
        write_file(&dir.join("camera_matrix.csv"), matrix.as_bytes())?;
    }
    Ok(summary)
}

fn write_images(dir: &Path, n: usize, frame: &ExportFrame<'_>) -> Result<(), ExportError> {
    let (w, h) = (frame.size.width_px, frame.size.height_px);
    let encode_err = |what: &str, detail: String| ExportError::Encode { what: format!("{what} of frame {n}"), detail };
    let depth = encode_gray16(w, h, &depth_mm_from_m(&frame.frame.depth_m)).map_err(|e| encode_err("depth", e))?;
    write_file(&dir.join("depth").join(format!("{n:06}.png")), &depth)?;
    if !frame.frame.confidence.is_empty() {
        let conf = encode_gray8(w, h, &frame.frame.confidence).map_err(|e| encode_err("confidence", e))?;
        write_file(&dir.join("confidence").join(format!("{n:06}.png")), &conf)?;
    }
    Ok(())
}
