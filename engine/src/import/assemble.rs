//! Turns decoded frames into the engine's input log, in order: session time from the first
//! frame, strictly increasing frame timestamps, and every input checked by `validate_input`.

use super::error::{ImportError, SkipReason};
use super::report::{ImportReport, SkippedFrame};
use crate::input::{validate_input, CameraFrame, Input, ValidationState};

/// Where imported inputs go: a `Vec` or straight into a session writer.
pub type Sink<'a> = dyn FnMut(f64, Input) -> Result<(), String> + 'a;

pub(crate) struct Assembler<'a, 's> {
    report: ImportReport,
    state: ValidationState,
    sink: &'a mut Sink<'s>,
    /// Imported frames whose depth map has no usable pixel (all zero, NaN or negative).
    frames_without_depth: usize,
}

impl<'a, 's> Assembler<'a, 's> {
    pub(crate) fn new(format: &'static str, sink: &'a mut Sink<'s>) -> Self {
        Assembler { report: ImportReport::new(format), state: ValidationState::default(), sink, frames_without_depth: 0 }
    }

    pub(crate) fn count_read(&mut self) {
        self.report.frames_read += 1;
    }

    pub(crate) fn note(&mut self, note: String) {
        self.report.notes.push(note);
    }

    pub(crate) fn set_rgb_size(&mut self, size: (u32, u32)) {
        self.report.rgb_size_px = Some(size);
    }

    pub(crate) fn skip(&mut self, frame: Option<u64>, reason: SkipReason) {
        self.report.skipped.push(SkippedFrame { frame, reason });
    }

    /// Whether a frame at `timestamp_s` could still follow the frames taken so far.
    /// Checked before decoding its depth map so a duplicate costs nothing.
    pub(crate) fn check_timestamp(&self, timestamp_s: f64) -> Result<(), SkipReason> {
        if !timestamp_s.is_finite() {
            return Err(SkipReason::BadRecord { line: None, detail: format!("timestamp {timestamp_s} is not finite") });
        }
        match self.state.last_frame_timestamp_s {
            Some(previous_s) if timestamp_s <= previous_s => {
                Err(SkipReason::TimestampNotIncreasing { timestamp_s, previous_s })
            }
            _ => Ok(()),
        }
    }

    /// Validate and hand on one frame; a frame the engine would reject is skipped, not fatal.
    pub(crate) fn push(&mut self, frame_no: Option<u64>, frame: CameraFrame) -> Result<(), ImportError> {
        if let Err(reason) = self.check_timestamp(frame.timestamp_s) {
            self.skip(frame_no, reason);
            return Ok(());
        }
        // One depth size per session: a frame of another size is a broken or foreign file
        // (the formats hold one size per capture, and so do our exporters).
        if let (Some(expected), Some(size)) = (self.report.depth_size, frame.depth_size) {
            if expected != size {
                self.skip(
                    frame_no,
                    SkipReason::DepthSizeMismatch {
                        width_px: size.width_px,
                        height_px: size.height_px,
                        expected_width_px: expected.width_px,
                        expected_height_px: expected.height_px,
                    },
                );
                return Ok(());
            }
        }
        let has_depth = frame.depth_m.iter().any(|d| d.is_finite() && *d > 0.0);
        let first = self.report.first_timestamp_s.unwrap_or(frame.timestamp_s);
        let t_s = frame.timestamp_s - first;
        let timestamp_s = frame.timestamp_s;
        let depth_size = frame.depth_size;
        let input = Input::Frame(frame);
        if let Err(e) = validate_input(t_s, &input, &self.state) {
            self.skip(frame_no, SkipReason::Rejected(e));
            return Ok(());
        }
        (self.sink)(t_s, input).map_err(|detail| ImportError::Sink { t_s, detail })?;
        self.state.last_t_s = Some(t_s);
        self.state.last_frame_timestamp_s = Some(timestamp_s);
        let r = &mut self.report;
        if r.first_timestamp_s.is_none() {
            r.first_timestamp_s = Some(first);
            r.first_t_s = Some(t_s);
            r.depth_size = depth_size;
        }
        r.last_t_s = Some(t_s);
        r.frames_imported += 1;
        if !has_depth {
            self.frames_without_depth += 1;
        }
        Ok(())
    }

    /// The report, or `NoFrames` when nothing could be imported.
    pub(crate) fn finish(mut self) -> Result<ImportReport, ImportError> {
        if let (Some((w, h)), Some(d)) = (self.report.rgb_size_px, self.report.depth_size) {
            let (rgb, depth) = (w as f64 / h as f64, d.width_px as f64 / d.height_px as f64);
            if (rgb / depth - 1.0).abs() > 0.01 {
                self.note(format!(
                    "colour {w}x{h} and depth {}x{} differ in aspect ratio: check the intrinsics",
                    d.width_px, d.height_px
                ));
            }
        }
        if self.frames_without_depth > 0 {
            // Kept: the pose still counts for tracking; the note says why nothing is seen.
            self.note(format!("{} imported frames have no valid depth pixel (all zero, NaN or negative)", self.frames_without_depth));
        }
        if self.report.frames_imported == 0 {
            return Err(ImportError::NoFrames {
                read: self.report.frames_read,
                first_skip: self.report.skipped.first().map(|s| s.reason.to_string()),
            });
        }
        Ok(self.report)
    }
}

/// Run an importer that streams into a sink and collect its inputs.
pub(crate) fn collect(
    run: impl FnOnce(&mut Sink<'_>) -> Result<ImportReport, ImportError>,
) -> Result<super::Imported, ImportError> {
    let mut inputs = Vec::new();
    let mut sink = |t_s: f64, input: Input| {
        inputs.push((t_s, input));
        Ok(())
    };
    let report = run(&mut sink)?;
    Ok(super::Imported { inputs, report })
}
