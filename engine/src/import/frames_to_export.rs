//! Which inputs an exporter can write: frames with a well-formed depth map, all of the first
//! such frame's depth size (both formats hold one depth size per export).

use super::error::ExportError;
use super::report::ExportSummary;
use crate::input::{CameraFrame, DepthSize, Input};

pub(crate) struct ExportFrame<'a> {
    pub frame: &'a CameraFrame,
    pub size: DepthSize,
}

pub(crate) fn export_frames(inputs: &[(f64, Input)]) -> Result<(Vec<ExportFrame<'_>>, ExportSummary), ExportError> {
    let mut summary = ExportSummary::default();
    let mut frames: Vec<ExportFrame<'_>> = Vec::new();
    for (_, input) in inputs {
        let Input::Frame(frame) = input else {
            summary.inputs_ignored += 1;
            continue;
        };
        let usable = frame.depth_size.filter(|s| {
            // u64: on wasm32 a hostile size could overflow usize.
            let pixels = s.width_px as u64 * s.height_px as u64;
            pixels > 0
                && frame.depth_m.len() as u64 == pixels
                && (frame.confidence.is_empty() || frame.confidence.len() as u64 == pixels)
                && frames.first().is_none_or(|f| f.size == *s)
                && frames.last().is_none_or(|f| frame.timestamp_s > f.frame.timestamp_s)
        });
        match usable {
            Some(size) => frames.push(ExportFrame { frame, size }),
            None => summary.frames_skipped += 1,
        }
    }
    if frames.is_empty() {
        return Err(ExportError::NoFrames);
    }
    Ok((frames, summary))
}
