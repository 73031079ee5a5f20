//! What an import did: frames read, imported and skipped (with reasons), the time span.

use std::collections::BTreeMap;

use super::error::SkipReason;
use crate::input::{DepthSize, Input};

/// One frame left out, by its frame number in the export where it has one.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedFrame {
    pub frame: Option<u64>,
    pub reason: SkipReason,
}

/// The outcome of an import besides the inputs themselves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImportReport {
    /// `"stray"` or `"record3d"`.
    pub format: &'static str,
    /// Frames found in the export (pose records plus depth files without a pose).
    pub frames_read: usize,
    pub frames_imported: usize,
    pub skipped: Vec<SkippedFrame>,
    /// Things worth knowing that cost no frame (assumed image size, ignored files, ...).
    pub notes: Vec<String>,
    /// Session time of the first and last imported frame (the first is always 0).
    pub first_t_s: Option<f64>,
    pub last_t_s: Option<f64>,
    /// Source clock (`timestamp_s`) of the first imported frame; session time is measured from it.
    pub first_timestamp_s: Option<f64>,
    /// Depth map size of the first imported frame.
    pub depth_size: Option<DepthSize>,
    /// Colour image size the intrinsics are given for.
    pub rgb_size_px: Option<(u32, u32)>,
}

impl ImportReport {
    pub(crate) fn new(format: &'static str) -> ImportReport {
        ImportReport { format, ..ImportReport::default() }
    }

    /// Skips grouped by [`SkipReason::code`].
    pub fn skip_counts(&self) -> BTreeMap<&'static str, usize> {
        let mut counts = BTreeMap::new();
        for s in &self.skipped {
            *counts.entry(s.reason.code()).or_insert(0) += 1;
        }
        counts
    }

    /// Duration from the first to the last imported frame.
    pub fn duration_s(&self) -> f64 {
        match (self.first_t_s, self.last_t_s) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// One line: format, counts, span, sizes.
    pub fn summary(&self) -> String {
        let mut line = format!(
            "{}: {} of {} frames imported, {} skipped, {:.3} s",
            self.format,
            self.frames_imported,
            self.frames_read,
            self.skipped.len(),
            self.duration_s()
        );
        if let Some(d) = self.depth_size {
            line.push_str(&format!(", depth {}x{}", d.width_px, d.height_px));
        }
        if let Some((w, h)) = self.rgb_size_px {
            line.push_str(&format!(", intrinsics for {w}x{h}"));
        }
        line
    }
}

/// The result of an import: the engine's input log and the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    pub inputs: Vec<(f64, Input)>,
    pub report: ImportReport,
}

/// What an export wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExportSummary {
    pub frames_written: usize,
    /// Frames left out: no depth map, or a depth size other than the first frame's.
    pub frames_skipped: usize,
    /// Inputs that are not frames (detections, commands, ...): these formats cannot hold them.
    pub inputs_ignored: usize,
}
