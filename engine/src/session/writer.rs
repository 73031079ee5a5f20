//! Writing a session. Inputs are validated for what the format needs (time order, buffer sizes);
//! content validation is the engine's job, so a recording keeps even inputs the engine rejects.

use std::io::{Seek, Write};

use mcap::records::MessageHeader;
use mcap::{WriteOptions, Writer};
use serde_json::json;

use super::{log_time_ns, proto, SessionError, SessionMeta, PROFILE};
use super::{METADATA_NAME, TOPIC_CALIBRATION, TOPIC_CONFIDENCE, TOPIC_DEPTH, TOPIC_INPUT, TOPIC_POSE};
use crate::input::{CameraFrame, Input};

/// JSON schema for the input channel (documentation for Foxglove; the engine's serde types are
/// the real definition).
const INPUT_SCHEMA: &str = r#"{"title":"touvigation.Input","type":"object","properties":{"t_s":{"type":"number"},"depth_seq":{"type":"integer"},"input":{"type":"object","properties":{"type":{"type":"string"}},"required":["type"]}},"required":["t_s","input"]}"#;

struct Channels {
    input: u16,
    depth: u16,
    confidence: u16,
    pose: u16,
    calibration: u16,
}

pub struct SessionWriter<W: Write + Seek> {
    mcap: Writer<W>,
    channels: Channels,
    last_t_s: f64,
    depth_seq: u32,
    input_seq: u32,
}

fn write_err(e: mcap::McapError) -> SessionError {
    SessionError::Write(e.to_string())
}

impl<W: Write + Seek> SessionWriter<W> {
    pub fn new(w: W, meta: &SessionMeta) -> Result<SessionWriter<W>, SessionError> {
        let mut mcap = WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("touvigation/", env!("CARGO_PKG_VERSION")))
            .use_chunks(false)
            .compression(None)
            .create(w)
            .map_err(write_err)?;
        mcap.write_metadata(&mcap::records::Metadata { name: METADATA_NAME.into(), metadata: meta.to_record() })
            .map_err(write_err)?;
        let input_schema = mcap.add_schema("touvigation.Input", "jsonschema", INPUT_SCHEMA.as_bytes()).map_err(write_err)?;
        let image_schema = mcap.add_schema("foxglove.RawImage", "protobuf", &proto::raw_image_descriptor_set()).map_err(write_err)?;
        let pose_schema = mcap.add_schema("foxglove.PoseInFrame", "protobuf", &proto::pose_in_frame_descriptor_set()).map_err(write_err)?;
        let calib_schema =
            mcap.add_schema("foxglove.CameraCalibration", "protobuf", &proto::camera_calibration_descriptor_set()).map_err(write_err)?;
        let none = Default::default();
        let channels = Channels {
            input: mcap.add_channel(input_schema, TOPIC_INPUT, "json", &none).map_err(write_err)?,
            depth: mcap.add_channel(image_schema, TOPIC_DEPTH, "protobuf", &none).map_err(write_err)?,
            confidence: mcap.add_channel(image_schema, TOPIC_CONFIDENCE, "protobuf", &none).map_err(write_err)?,
            pose: mcap.add_channel(pose_schema, TOPIC_POSE, "protobuf", &none).map_err(write_err)?,
            calibration: mcap.add_channel(calib_schema, TOPIC_CALIBRATION, "protobuf", &none).map_err(write_err)?,
        };
        Ok(SessionWriter { mcap, channels, last_t_s: 0.0, depth_seq: 0, input_seq: 0 })
    }

    /// Append one input at session time `t_s` (seconds, non-negative, non-decreasing).
    pub fn write(&mut self, t_s: f64, input: &Input) -> Result<(), SessionError> {
        if !t_s.is_finite() || t_s < 0.0 || t_s < self.last_t_s || t_s > 1e9 {
            return Err(SessionError::BadTime { t_s });
        }
        self.last_t_s = t_s;
        let t_ns = log_time_ns(t_s);
        let mut envelope = json!({ "t_s": t_s, "input": input });
        if let Input::Frame(frame) = input {
            self.write_frame_channels(t_ns, frame)?;
            if frame.depth_size.is_some() {
                envelope["depth_seq"] = json!(self.depth_seq);
            }
        }
        let data = serde_json::to_vec(&envelope).map_err(|e| SessionError::BadInput(e.to_string()))?;
        self.input_seq = self.input_seq.wrapping_add(1);
        self.message(self.channels.input, self.input_seq, t_ns, &data)
    }

    /// Flush everything written so far to the underlying writer (for live recording).
    pub fn flush(&mut self) -> Result<(), SessionError> {
        self.mcap.flush().map_err(write_err)
    }

    /// Write the summary and footer and hand back the writer.
    pub fn finish(mut self) -> Result<W, SessionError> {
        self.mcap.finish().map_err(write_err)?;
        Ok(self.mcap.into_inner())
    }

    fn message(&mut self, channel_id: u16, sequence: u32, t_ns: u64, data: &[u8]) -> Result<(), SessionError> {
        let header = MessageHeader { channel_id, sequence, log_time: t_ns, publish_time: t_ns };
        self.mcap.write_to_known_channel(&header, data).map_err(write_err)
    }

    fn write_frame_channels(&mut self, t_ns: u64, frame: &CameraFrame) -> Result<(), SessionError> {
        let p = frame.world_from_camera.position_m.map(f64::from);
        let q = frame.world_from_camera.orientation_xyzw.map(f64::from);
        let pose = proto::encode_pose_in_frame(t_ns, "world", p, q);
        let Some(size) = frame.depth_size else {
            return self.message(self.channels.pose, 0, t_ns, &pose);
        };
        let pixels = size.width_px as usize * size.height_px as usize;
        if frame.depth_m.len() != pixels || !(frame.confidence.is_empty() || frame.confidence.len() == pixels) {
            return Err(SessionError::BadInput(format!(
                "depth {}x{} with {} depth and {} confidence values",
                size.width_px,
                size.height_px,
                frame.depth_m.len(),
                frame.confidence.len()
            )));
        }
        self.depth_seq = self.depth_seq.wrapping_add(1);
        let seq = self.depth_seq;
        let (encoding, bytes_per_px, data) = encode_depth(&frame.depth_m);
        let depth = proto::encode_raw_image(t_ns, "camera", size.width_px, size.height_px, encoding, size.width_px * bytes_per_px, &data);
        self.message(self.channels.depth, seq, t_ns, &depth)?;
        if !frame.confidence.is_empty() {
            let conf = proto::encode_raw_image(t_ns, "camera", size.width_px, size.height_px, "mono8", size.width_px, &frame.confidence);
            self.message(self.channels.confidence, seq, t_ns, &conf)?;
        }
        let k = frame.intrinsics.scaled_to(size.width_px, size.height_px);
        let calib = proto::encode_camera_calibration(
            t_ns,
            "camera",
            size.width_px,
            size.height_px,
            k.fx as f64,
            k.fy as f64,
            k.cx as f64,
            k.cy as f64,
        );
        self.message(self.channels.calibration, seq, t_ns, &calib)?;
        self.message(self.channels.pose, seq, t_ns, &pose)
    }
}

/// Depth as `16UC1` millimetres when that is lossless (every value is a whole number of mm
/// below 65.536 m, as LiDAR and Stray data are), else `32FC1` metres. Both little-endian.
fn encode_depth(depth_m: &[f32]) -> (&'static str, u32, Vec<u8>) {
    let as_mm = |d: f32| -> Option<u16> {
        let mm = (d * 1000.0).round();
        (d.is_finite() && (0.0..=65535.0).contains(&mm) && mm as f32 / 1000.0 == d).then_some(mm as u16)
    };
    if depth_m.iter().all(|&d| as_mm(d).is_some()) {
        let mut out = Vec::with_capacity(depth_m.len() * 2);
        for &d in depth_m {
            out.extend_from_slice(&as_mm(d).unwrap_or(0).to_le_bytes());
        }
        ("16UC1", 2, out)
    } else {
        let mut out = Vec::with_capacity(depth_m.len() * 4);
        for &d in depth_m {
            out.extend_from_slice(&d.to_le_bytes());
        }
        ("32FC1", 4, out)
    }
}
