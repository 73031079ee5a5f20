//! Recorded sessions: the engine's input log as MCAP (see `docs/session-format.md`).
//!
//! Every input goes to the JSON channel `/touvigation/input`; depth and confidence go to
//! `foxglove.RawImage` channels, pose and calibration to their Foxglove schemas, so a session
//! opens in Foxglove as it is. Records are written unchunked: a file cut off mid-write keeps
//! every complete record, and the reader replays up to the cut.

mod proto;
mod reader;
mod writer;

pub use reader::{read_session, Session, SkippedRecord, Truncation};
pub use writer::SessionWriter;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::Config;

/// The session format version this build writes and reads. Bump on an incompatible change.
pub const FORMAT_VERSION: u32 = 1;
/// MCAP header profile of our sessions.
pub const PROFILE: &str = "touvigation";
pub const METADATA_NAME: &str = "touvigation.session";

pub const TOPIC_INPUT: &str = "/touvigation/input";
pub const TOPIC_DEPTH: &str = "/camera/depth";
pub const TOPIC_CONFIDENCE: &str = "/camera/confidence";
pub const TOPIC_POSE: &str = "/camera/pose";
pub const TOPIC_CALIBRATION: &str = "/camera/calibration";

/// What a session says about itself, kept in its metadata record.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SessionMeta {
    /// The engine config the session was recorded with; replay uses it.
    pub config: Config,
    /// Where the inputs came from: `simulator`, `ios`, `webxr`, `stray`, `record3d`, ...
    pub source: String,
    pub description: String,
}

impl SessionMeta {
    fn to_record(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("format_version".into(), FORMAT_VERSION.to_string());
        m.insert("engine_version".into(), env!("CARGO_PKG_VERSION").into());
        m.insert("config".into(), serde_json::to_string(&self.config).unwrap_or_default());
        m.insert("source".into(), self.source.clone());
        m.insert("description".into(), self.description.clone());
        m
    }

    fn from_record(m: &BTreeMap<String, String>) -> Result<SessionMeta, SessionError> {
        let version: u32 = m
            .get("format_version")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| SessionError::Malformed { offset: 0, detail: "metadata has no format_version".into() })?;
        if version != FORMAT_VERSION {
            return Err(SessionError::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
        }
        let config = match m.get("config") {
            Some(json) => serde_json::from_str::<Config>(json)
                .map_err(|e| SessionError::Malformed { offset: 0, detail: format!("metadata config: {e}") })?
                .sanitized(),
            None => Config::default(),
        };
        Ok(SessionMeta {
            config,
            source: m.get("source").cloned().unwrap_or_default(),
            description: m.get("description").cloned().unwrap_or_default(),
        })
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SessionError {
    #[error("not an MCAP file (bad magic)")]
    NotMcap,
    #[error("not a Touvigation session: {0}")]
    NotASession(String),
    #[error("session format version {found} is not supported (this build reads version {supported})")]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error("malformed session at byte {offset}: {detail}")]
    Malformed { offset: u64, detail: String },
    #[error("chunk compressed with {0} cannot be read by this build (write sessions uncompressed)")]
    CompressedChunk(String),
    #[error("cannot record input at session time {t_s}: times must be finite, non-negative and non-decreasing")]
    BadTime { t_s: f64 },
    #[error("cannot record input: {0}")]
    BadInput(String),
    #[error("MCAP write failed: {0}")]
    Write(String),
}

/// Session time in seconds to MCAP log time in nanoseconds.
fn log_time_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round() as u64
}

#[cfg(test)]
mod tests;
