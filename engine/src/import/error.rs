//! Typed errors of the importers and exporters. A malformed, truncated or hostile file becomes
//! one of these (or a [`SkipReason`] for one frame), never a panic.

use std::path::PathBuf;

use crate::input::InputError;

/// Why one depth or confidence image could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("cannot read the file: {0}")]
    Read(String),
    #[error("not a valid PNG: {0}")]
    Png(String),
    #[error("not a valid OpenEXR file: {0}")]
    Exr(String),
    #[error("expected {expected}, found {found}")]
    WrongPixelFormat { expected: &'static str, found: String },
    #[error("image is {width_px}x{height_px} px: empty or more than {max_pixels} pixels")]
    BadSize { width_px: u64, height_px: u64, max_pixels: usize },
    #[error("the EXR file has no channel")]
    NoChannel,
    #[error("the EXR decoder failed on this file")]
    DecoderPanicked,
}

/// Why one frame of an export was left out of the imported session.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkipReason {
    #[error("no depth map at {}", .path.display())]
    MissingDepth { path: PathBuf },
    #[error("depth map {}: {error}", .path.display())]
    BadDepth { path: PathBuf, error: DecodeError },
    /// Against the metadata's `dw` x `dh` (Record3D) or the first imported frame's size.
    #[error("depth map is {width_px}x{height_px} px, expected {expected_width_px}x{expected_height_px}")]
    DepthSizeMismatch { width_px: u32, height_px: u32, expected_width_px: u32, expected_height_px: u32 },
    #[error("a depth map without a pose")]
    NoPose,
    #[error("frame number {frame} appears more than once; the first one is kept")]
    DuplicateFrame { frame: u64 },
    #[error("{}{detail}", match .line { Some(l) => format!("line {l}: "), None => String::new() })]
    BadRecord { line: Option<usize>, detail: String },
    #[error("timestamp {timestamp_s} s does not increase past the previous frame's {previous_s} s")]
    TimestampNotIncreasing { timestamp_s: f64, previous_s: f64 },
    #[error("rejected by input validation: {0}")]
    Rejected(InputError),
}

impl SkipReason {
    /// Stable short code, used to group skips in reports.
    pub fn code(&self) -> &'static str {
        match self {
            SkipReason::MissingDepth { .. } => "missing_depth",
            SkipReason::BadDepth { .. } => "bad_depth",
            SkipReason::DepthSizeMismatch { .. } => "depth_size_mismatch",
            SkipReason::NoPose => "no_pose",
            SkipReason::DuplicateFrame { .. } => "duplicate_frame",
            SkipReason::BadRecord { .. } => "bad_record",
            SkipReason::TimestampNotIncreasing { .. } => "timestamp_not_increasing",
            SkipReason::Rejected(_) => "rejected",
        }
    }
}

/// Why an import failed as a whole.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportError {
    #[error("{} not found", .path.display())]
    Missing { path: PathBuf },
    #[error("{}: {detail}", .path.display())]
    Io { path: PathBuf, detail: String },
    #[error("{} is {len} bytes, more than the {max} bytes this importer reads", .path.display())]
    TooLarge { path: PathBuf, len: u64, max: u64 },
    #[error("{} line {line}: {detail}", .path.display())]
    Csv { path: PathBuf, line: usize, detail: String },
    #[error("{}: unsupported layout: {detail}", .path.display())]
    UnsupportedLayout { path: PathBuf, detail: String },
    #[error("{}: bad camera matrix: {detail}", .path.display())]
    CameraMatrix { path: PathBuf, detail: String },
    #[error("{}: bad metadata: {detail}", .path.display())]
    Metadata { path: PathBuf, detail: String },
    #[error("no frame could be imported ({read} read){}", match .first_skip { Some(s) => format!("; first skip: {s}"), None => String::new() })]
    NoFrames { read: usize, first_skip: Option<String> },
    #[error("the consumer refused the input at {t_s} s: {detail}")]
    Sink { t_s: f64, detail: String },
}

/// Why an export failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error("{}: {detail}", .path.display())]
    Io { path: PathBuf, detail: String },
    #[error("{} exists and is not empty; export into a new or empty directory", .path.display())]
    NotEmpty { path: PathBuf },
    #[error("nothing to export: the input log has no frame with a depth map")]
    NoFrames,
    #[error("encoding {what} failed: {detail}")]
    Encode { what: String, detail: String },
}
