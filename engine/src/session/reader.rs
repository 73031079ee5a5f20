//! Reading a session: a linear pass over MCAP records that keeps every complete record and,
//! when the file ends early, says exactly where.

use std::borrow::Cow;
use std::collections::BTreeMap;

use mcap::records::Record;

use super::{proto, SessionError, SessionMeta, METADATA_NAME, TOPIC_CONFIDENCE, TOPIC_DEPTH, TOPIC_INPUT};
use crate::input::{DepthSize, Input};

const MAGIC: &[u8] = mcap::MAGIC;
/// opcode (1) + length (8)
const RECORD_PREFIX_LEN: usize = 9;
/// Depth maps waiting for their frame; a well-formed session needs one at a time.
const MAX_PENDING_IMAGES: usize = 64;

/// Where and why reading stopped before the end of a complete file.
#[derive(Debug, Clone, PartialEq)]
pub struct Truncation {
    /// Byte offset of the first byte that could not be used.
    pub offset: u64,
    pub reason: String,
}

/// A complete record that could not be turned into an input (kept out of replay, reported).
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedRecord {
    pub offset: u64,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    pub meta: SessionMeta,
    pub inputs: Vec<(f64, Input)>,
    pub truncated: Option<Truncation>,
    pub skipped: Vec<SkippedRecord>,
}

impl Session {
    pub fn duration_s(&self) -> f64 {
        self.inputs.last().map(|(t, _)| *t).unwrap_or(0.0)
    }
}

#[derive(Default)]
struct State {
    meta: Option<SessionMeta>,
    /// channel id -> topic
    topics: BTreeMap<u16, String>,
    depth: BTreeMap<u32, (DepthSize, Vec<f32>)>,
    confidence: BTreeMap<u32, Vec<u8>>,
    inputs: Vec<(f64, Input)>,
    skipped: Vec<SkippedRecord>,
    ended: bool,
}

/// Read a whole session from memory. A file cut off mid-record returns what came before the cut
/// with `truncated` set; a file that is not a session, or of another format version, is an error.
pub fn read_session(bytes: &[u8]) -> Result<Session, SessionError> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(SessionError::NotMcap);
    }
    let mut state = State::default();
    let mut offset = MAGIC.len();
    let mut truncated = None;
    while offset < bytes.len() && !state.ended {
        let rest = &bytes[offset..];
        if rest.len() < RECORD_PREFIX_LEN {
            truncated = Some(Truncation { offset: offset as u64, reason: "file ends inside a record header".into() });
            break;
        }
        let op = rest[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&rest[1..RECORD_PREFIX_LEN]);
        let len = u64::from_le_bytes(len_bytes);
        let available = (rest.len() - RECORD_PREFIX_LEN) as u64;
        if len > available {
            truncated = Some(Truncation {
                offset: offset as u64,
                reason: format!("record of {len} bytes is cut off after {available} bytes"),
            });
            break;
        }
        let body = &rest[RECORD_PREFIX_LEN..RECORD_PREFIX_LEN + len as usize];
        state.parse(offset as u64, op, body)?;
        offset += RECORD_PREFIX_LEN + len as usize;
    }
    if truncated.is_none() && !state.ended {
        truncated = Some(Truncation { offset: bytes.len() as u64, reason: "file ends without a data-end record".into() });
    }
    let meta = state.meta.ok_or_else(|| SessionError::NotASession(format!("no {METADATA_NAME} metadata record")))?;
    Ok(Session { meta, inputs: state.inputs, truncated, skipped: state.skipped })
}

/// MCAP opcodes the reader uses; every other record (schemas, indexes, statistics, summary
/// offsets, attachments) is passed over unparsed.
const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_METADATA: u8 = 0x0c;
const OP_DATA_END: u8 = 0x0f;

/// A length-prefixed field of an MCAP record body.
#[derive(Clone, Copy)]
enum Field {
    Fixed(usize),
    /// u32 length, then that many bytes (strings, schema data).
    Prefixed32,
    /// u64 length, then that many bytes (a chunk's records).
    Prefixed64,
    /// u32 byte length, then string-to-string pairs filling it.
    StringMap,
}

/// Whether every length prefix of a record body stays inside it. The `mcap` parser trusts
/// them: a channel whose topic claimed 4 GiB made it allocate 4 GiB before failing (found by
/// `touvigation fuzz`), so nothing reaches it unchecked.
fn fields_fit(op: u8, body: &[u8]) -> bool {
    use Field::*;
    let layout: &[Field] = match op {
        OP_HEADER => &[Prefixed32, Prefixed32],
        OP_CHANNEL => &[Fixed(4), Prefixed32, Prefixed32, StringMap],
        OP_METADATA => &[Prefixed32, StringMap],
        OP_CHUNK => &[Fixed(28), Prefixed32, Prefixed64],
        _ => &[],
    };
    let mut at = 0usize;
    let take = |at: &mut usize, n: u64| -> Option<()> {
        let end = (*at as u64).checked_add(n).filter(|e| *e <= body.len() as u64)?;
        *at = end as usize;
        Some(())
    };
    let le = |at: usize, n: usize| -> Option<u64> {
        let b = body.get(at..at + n)?;
        Some(b.iter().rev().fold(0u64, |v, &x| (v << 8) | x as u64))
    };
    for f in layout {
        let ok = match *f {
            Fixed(n) => take(&mut at, n as u64),
            Prefixed32 => le(at, 4).and_then(|n| take(&mut at, 4).and_then(|_| take(&mut at, n))),
            Prefixed64 => le(at, 8).and_then(|n| take(&mut at, 8).and_then(|_| take(&mut at, n))),
            StringMap => le(at, 4).and_then(|n| {
                take(&mut at, 4)?;
                let end = (at as u64).checked_add(n).filter(|e| *e <= body.len() as u64)? as usize;
                while at < end {
                    for _ in 0..2 {
                        let len = le(at, 4)?;
                        take(&mut at, 4)?;
                        if at as u64 + len > end as u64 {
                            return None;
                        }
                        take(&mut at, len)?;
                    }
                }
                Some(())
            }),
        };
        if ok.is_none() {
            return false;
        }
    }
    true
}

impl State {
    /// One record body: the ones a session needs are checked and parsed, the rest passed over.
    fn parse(&mut self, offset: u64, op: u8, body: &[u8]) -> Result<(), SessionError> {
        if !matches!(op, OP_HEADER | OP_FOOTER | OP_CHANNEL | OP_MESSAGE | OP_CHUNK | OP_METADATA | OP_DATA_END) {
            return Ok(());
        }
        if !fields_fit(op, body) {
            self.skip(offset, format!("record (opcode {op:#04x}) has a length field past its end"));
            return Ok(());
        }
        match mcap::read::parse_record(op, body) {
            Ok(record) => self.record(offset, record)?,
            Err(e) => self.skip(offset, format!("unparseable record (opcode {op:#04x}): {e}")),
        }
        Ok(())
    }

    fn skip(&mut self, offset: u64, reason: String) {
        self.skipped.push(SkippedRecord { offset, reason });
    }

    fn record(&mut self, offset: u64, record: Record<'_>) -> Result<(), SessionError> {
        match record {
            Record::Metadata(m) if m.name == METADATA_NAME => self.meta = Some(SessionMeta::from_record(&m.metadata)?),
            Record::Channel(c) => {
                self.topics.insert(c.id, c.topic);
            }
            Record::Message { header, data } => self.message(offset, header.channel_id, header.sequence, &data),
            Record::Chunk { header, data } => {
                if !header.compression.is_empty() {
                    return Err(SessionError::CompressedChunk(header.compression));
                }
                self.chunk(offset, &data)?;
            }
            Record::DataEnd(_) | Record::Footer(_) => self.ended = true,
            _ => {}
        }
        Ok(())
    }

    /// Records inside an uncompressed chunk (files rewritten by other MCAP tools).
    fn chunk(&mut self, offset: u64, data: &Cow<'_, [u8]>) -> Result<(), SessionError> {
        // The same walk as the file's, with the same checks (a chunk is records back to back).
        let mut at = 0usize;
        while at < data.len() {
            let rest = &data[at..];
            let len = rest.get(1..RECORD_PREFIX_LEN).map(|b| b.iter().rev().fold(0u64, |v, &x| (v << 8) | x as u64));
            let Some(len) = len.filter(|n| *n <= (rest.len() - RECORD_PREFIX_LEN) as u64) else {
                self.skip(offset, "bad record inside chunk: cut off".into());
                break;
            };
            self.parse(offset, rest[0], &rest[RECORD_PREFIX_LEN..RECORD_PREFIX_LEN + len as usize])?;
            at += RECORD_PREFIX_LEN + len as usize;
        }
        Ok(())
    }

    fn message(&mut self, offset: u64, channel_id: u16, sequence: u32, data: &[u8]) {
        let topic = self.topics.get(&channel_id).cloned().unwrap_or_default();
        let result = match topic.as_str() {
            TOPIC_INPUT => self.input_message(data),
            TOPIC_DEPTH => decode_depth(data).map(|d| {
                self.depth.insert(sequence, d);
            }),
            TOPIC_CONFIDENCE => decode_confidence(data).map(|c| {
                self.confidence.insert(sequence, c);
            }),
            _ => Ok(()), // pose and calibration duplicate what the input carries
        };
        if let Err(reason) = result {
            self.skip(offset, format!("{topic} message {sequence}: {reason}"));
        }
        // A writer that crashed between a depth map and its frame leaves orphans; bound them.
        while self.depth.len() > MAX_PENDING_IMAGES {
            self.depth.pop_first();
        }
        while self.confidence.len() > MAX_PENDING_IMAGES {
            self.confidence.pop_first();
        }
    }

    fn input_message(&mut self, data: &[u8]) -> Result<(), String> {
        let mut envelope: serde_json::Value = serde_json::from_slice(data).map_err(|e| format!("invalid JSON: {e}"))?;
        let t_s = envelope.get("t_s").and_then(|v| v.as_f64()).ok_or("no t_s")?;
        let depth_seq = envelope.get("depth_seq").and_then(|v| v.as_u64()).map(|s| s as u32);
        let input_json = envelope.get_mut("input").map(serde_json::Value::take).ok_or("no input")?;
        let mut input: Input = serde_json::from_value(input_json).map_err(|e| format!("not an input: {e}"))?;
        if let (Input::Frame(frame), Some(seq)) = (&mut input, depth_seq) {
            let (size, depth_m) = self.depth.remove(&seq).ok_or(format!("frame refers to missing depth map {seq}"))?;
            if frame.depth_size != Some(size) {
                return Err(format!("frame says depth is {:?} but depth map {seq} is {size:?}", frame.depth_size));
            }
            frame.depth_m = depth_m;
            frame.confidence = self.confidence.remove(&seq).unwrap_or_default();
        }
        self.inputs.push((t_s, input));
        Ok(())
    }
}

fn decode_depth(data: &[u8]) -> Result<(DepthSize, Vec<f32>), String> {
    let img = proto::decode_raw_image(data)?;
    let pixels = img.width as usize * img.height as usize;
    let size = DepthSize { width_px: img.width, height_px: img.height };
    let depth_m: Vec<f32> = match img.encoding.as_str() {
        "16UC1" if img.data.len() == pixels * 2 => {
            img.data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]]) as f32 / 1000.0).collect()
        }
        "32FC1" if img.data.len() == pixels * 4 => {
            img.data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
        }
        other => return Err(format!("depth encoding {other} with {} bytes for {pixels} pixels", img.data.len())),
    };
    Ok((size, depth_m))
}

fn decode_confidence(data: &[u8]) -> Result<Vec<u8>, String> {
    let img = proto::decode_raw_image(data)?;
    let pixels = img.width as usize * img.height as usize;
    if img.encoding != "mono8" || img.data.len() != pixels {
        return Err(format!("confidence encoding {} with {} bytes for {pixels} pixels", img.encoding, img.data.len()));
    }
    Ok(img.data.to_vec())
}
