//! The engine's input log to a Record3D "EXR + JPG" export directory (depth and metadata;
//! there are no colour frames to write).

use std::path::Path;

use serde_json::json;

use crate::import::error::ExportError;
use crate::import::exr_io::encode_depth;
use crate::import::frames_to_export::export_frames;
use crate::import::fsio::{prepare_export_dir, write_file};
use crate::import::report::ExportSummary;
use crate::input::Input;

/// Write every frame with a depth map as `depth/<index>.exr` (one `float16` channel `R`, depth
/// in metres, so depth keeps about 3 significant digits) and `metadata.json` with `w`, `h`,
/// `dw`, `dh`, `fps`, column-major `K` (the first frame's), `poses`, `frameTimestamps` and
/// `perFrameIntrinsicCoeffs` (all rescaled to the first frame's colour size). No `rgb/` is
/// written. Non-frame inputs are ignored. `dir` must not exist or be empty.
pub fn export(dir: &Path, inputs: &[(f64, Input)]) -> Result<ExportSummary, ExportError> {
    let (frames, mut summary) = export_frames(inputs)?;
    prepare_export_dir(dir, &["depth"])?;
    let Some(first) = frames.first() else { return Err(ExportError::NoFrames) };
    let (w, h) = (first.frame.intrinsics.width_px, first.frame.intrinsics.height_px);
    let k0 = first.frame.intrinsics;
    let depth_size = first.size;
    let (mut poses, mut times, mut coeffs) = (Vec::new(), Vec::new(), Vec::new());
    for (index, f) in frames.iter().enumerate() {
        let (dw, dh) = (f.size.width_px, f.size.height_px);
        let exr = encode_depth(dw, dh, &f.frame.depth_m, true)
            .map_err(|detail| ExportError::Encode { what: format!("depth of frame {index}"), detail })?;
        write_file(&dir.join("depth").join(format!("{index}.exr")), &exr)?;
        let p = f.frame.world_from_camera;
        let q = p.orientation_xyzw;
        poses.push([q[0], q[1], q[2], q[3], p.position_m[0], p.position_m[1], p.position_m[2]]);
        times.push(f.frame.timestamp_s);
        let k = f.frame.intrinsics.scaled_to(w, h);
        coeffs.push([k.fx, k.fy, k.cx, k.cy]);
        summary.frames_written += 1;
    }
    let span_s = match (times.first(), times.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    let fps = if times.len() > 1 && span_s > 0.0 { (times.len() - 1) as f64 / span_s } else { 30.0 };
    let metadata = json!({
        "w": w,
        "h": h,
        "dw": depth_size.width_px,
        "dh": depth_size.height_px,
        "fps": fps,
        "K": [k0.fx, 0.0, 0.0, 0.0, k0.fy, 0.0, k0.cx, k0.cy, 1.0],
        "poses": poses,
        "frameTimestamps": times,
        "perFrameIntrinsicCoeffs": coeffs,
        "initPose": [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        "cameraType": 1,
    });
    write_file(&dir.join("metadata.json"), metadata.to_string().as_bytes())?;
    Ok(summary)
}
