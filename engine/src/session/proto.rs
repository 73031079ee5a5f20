//! Just enough protobuf to write and read the three Foxglove well-known schemas a session uses
//! (`foxglove.RawImage`, `foxglove.PoseInFrame`, `foxglove.CameraCalibration`), plus the
//! `FileDescriptorSet` bytes MCAP needs as their schema data, so Foxglove shows depth and pose
//! natively. Field numbers follow foxglove/schemas.

/// Protobuf wire types.
const VARINT: u8 = 0;
const FIXED64: u8 = 1;
const LEN: u8 = 2;
const FIXED32: u8 = 5;

#[derive(Default)]
pub struct Enc {
    pub buf: Vec<u8>,
}

impl Enc {
    fn key(&mut self, field: u32, wire: u8) {
        self.varint(((field as u64) << 3) | wire as u64);
    }
    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.buf.push((v as u8) | 0x80);
            v >>= 7;
        }
        self.buf.push(v as u8);
    }
    pub fn uint(&mut self, field: u32, v: u64) {
        if v != 0 {
            self.key(field, VARINT);
            self.varint(v);
        }
    }
    pub fn fixed32(&mut self, field: u32, v: u32) {
        if v != 0 {
            self.key(field, FIXED32);
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    pub fn double(&mut self, field: u32, v: f64) {
        if v.to_bits() != 0 {
            self.key(field, FIXED64);
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    pub fn bytes(&mut self, field: u32, v: &[u8]) {
        self.key(field, LEN);
        self.varint(v.len() as u64);
        self.buf.extend_from_slice(v);
    }
    pub fn string(&mut self, field: u32, v: &str) {
        if !v.is_empty() {
            self.bytes(field, v.as_bytes());
        }
    }
    pub fn message(&mut self, field: u32, f: impl FnOnce(&mut Enc)) {
        let mut inner = Enc::default();
        f(&mut inner);
        self.bytes(field, &inner.buf);
    }
    pub fn packed_doubles(&mut self, field: u32, vs: &[f64]) {
        if vs.is_empty() {
            return;
        }
        let mut raw = Vec::with_capacity(vs.len() * 8);
        for v in vs {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        self.bytes(field, &raw);
    }
    pub fn timestamp(&mut self, field: u32, t_ns: u64) {
        self.message(field, |m| {
            m.uint(1, t_ns / 1_000_000_000);
            m.uint(2, t_ns % 1_000_000_000);
        });
    }
}

/// One decoded field: its number and value.
#[allow(dead_code)] // every wire type is decoded; the schemas read today use only some
pub enum Value<'a> {
    Varint(u64),
    Fixed64(u64),
    Fixed32(u32),
    Len(&'a [u8]),
}

/// Iterate the top-level fields of a message; `Err` on malformed bytes.
pub fn fields(mut buf: &[u8]) -> impl Iterator<Item = Result<(u32, Value<'_>), &'static str>> {
    std::iter::from_fn(move || {
        if buf.is_empty() {
            return None;
        }
        let step = (|| {
            let key = read_varint(&mut buf)?;
            let field = u32::try_from(key >> 3).map_err(|_| "field number too large")?;
            let value = match (key & 7) as u8 {
                VARINT => Value::Varint(read_varint(&mut buf)?),
                FIXED64 => Value::Fixed64(u64::from_le_bytes(take::<8>(&mut buf)?)),
                FIXED32 => Value::Fixed32(u32::from_le_bytes(take::<4>(&mut buf)?)),
                LEN => {
                    let len = usize::try_from(read_varint(&mut buf)?).map_err(|_| "length too large")?;
                    if len > buf.len() {
                        return Err("length past end of message");
                    }
                    let (head, tail) = buf.split_at(len);
                    buf = tail;
                    Value::Len(head)
                }
                _ => return Err("unsupported wire type"),
            };
            Ok((field, value))
        })();
        if step.is_err() {
            buf = &[]; // stop after the first error
        }
        Some(step)
    })
}

fn read_varint(buf: &mut &[u8]) -> Result<u64, &'static str> {
    let mut v: u64 = 0;
    for shift in (0..64).step_by(7) {
        let (&b, rest) = buf.split_first().ok_or("truncated varint")?;
        *buf = rest;
        v |= ((b & 0x7f) as u64) << shift;
        if b < 0x80 {
            return Ok(v);
        }
    }
    Err("varint too long")
}

fn take<const N: usize>(buf: &mut &[u8]) -> Result<[u8; N], &'static str> {
    if buf.len() < N {
        return Err("truncated fixed-width field");
    }
    let (head, tail) = buf.split_at(N);
    *buf = tail;
    let mut out = [0u8; N];
    out.copy_from_slice(head);
    Ok(out)
}

/// A decoded `foxglove.RawImage` (the fields the session reader needs).
#[derive(Debug, Default)]
pub struct RawImage<'a> {
    pub width: u32,
    pub height: u32,
    pub encoding: String,
    pub step: u32,
    pub data: &'a [u8],
}

pub fn encode_raw_image(t_ns: u64, frame_id: &str, width: u32, height: u32, encoding: &str, step: u32, data: &[u8]) -> Vec<u8> {
    let mut e = Enc::default();
    e.timestamp(1, t_ns);
    e.fixed32(2, width);
    e.fixed32(3, height);
    e.string(4, encoding);
    e.fixed32(5, step);
    e.bytes(6, data);
    e.string(7, frame_id);
    e.buf
}

pub fn decode_raw_image(buf: &[u8]) -> Result<RawImage<'_>, &'static str> {
    let mut img = RawImage::default();
    for f in fields(buf) {
        match f? {
            (2, Value::Fixed32(v)) => img.width = v,
            (3, Value::Fixed32(v)) => img.height = v,
            (4, Value::Len(s)) => img.encoding = String::from_utf8_lossy(s).into_owned(),
            (5, Value::Fixed32(v)) => img.step = v,
            (6, Value::Len(d)) => img.data = d,
            _ => {}
        }
    }
    Ok(img)
}

pub fn encode_pose_in_frame(t_ns: u64, frame_id: &str, position: [f64; 3], orientation_xyzw: [f64; 4]) -> Vec<u8> {
    let mut e = Enc::default();
    e.timestamp(1, t_ns);
    e.string(2, frame_id);
    e.message(3, |pose| {
        pose.message(1, |p| {
            for (i, v) in position.iter().enumerate() {
                p.double(i as u32 + 1, *v);
            }
        });
        pose.message(2, |q| {
            for (i, v) in orientation_xyzw.iter().enumerate() {
                q.double(i as u32 + 1, *v);
            }
        });
    });
    e.buf
}

/// `foxglove.CameraCalibration` for a pinhole camera without distortion.
pub fn encode_camera_calibration(t_ns: u64, frame_id: &str, width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Vec<u8> {
    let mut e = Enc::default();
    e.timestamp(1, t_ns);
    e.fixed32(2, width);
    e.fixed32(3, height);
    e.string(4, "plumb_bob");
    e.packed_doubles(5, &[0.0; 5]);
    e.packed_doubles(6, &[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]);
    e.packed_doubles(7, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    e.packed_doubles(8, &[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]);
    e.string(9, frame_id);
    e.buf
}

// ---- FileDescriptorSet for the schemas above ----

const TYPE_DOUBLE: u64 = 1;
const TYPE_INT64: u64 = 3;
const TYPE_INT32: u64 = 5;
const TYPE_FIXED32: u64 = 7;
const TYPE_STRING: u64 = 9;
const TYPE_MESSAGE: u64 = 11;
const TYPE_BYTES: u64 = 12;
const LABEL_OPTIONAL: u64 = 1;
const LABEL_REPEATED: u64 = 3;

struct Field(&'static str, u64, u64, u64, &'static str); // name, number, label, type, type_name

fn descriptor(name: &str, fields: &[Field]) -> Vec<u8> {
    let mut d = Enc::default();
    d.string(1, name);
    for Field(fname, number, label, ty, type_name) in fields {
        d.message(2, |f| {
            f.string(1, fname);
            f.uint(3, *number);
            f.uint(4, *label);
            f.uint(5, *ty);
            f.string(6, type_name);
        });
    }
    d.buf
}

fn file(name: &str, package: &str, deps: &[&str], messages: &[Vec<u8>]) -> Vec<u8> {
    let mut f = Enc::default();
    f.string(1, name);
    f.string(2, package);
    for dep in deps {
        f.string(3, dep);
    }
    for m in messages {
        f.bytes(4, m);
    }
    f.string(12, "proto3");
    f.buf
}

fn timestamp_file() -> Vec<u8> {
    file(
        "google/protobuf/timestamp.proto",
        "google.protobuf",
        &[],
        &[descriptor("Timestamp", &[Field("seconds", 1, LABEL_OPTIONAL, TYPE_INT64, ""), Field("nanos", 2, LABEL_OPTIONAL, TYPE_INT32, "")])],
    )
}

const TS: &str = ".google.protobuf.Timestamp";

fn set(files: &[Vec<u8>]) -> Vec<u8> {
    let mut s = Enc::default();
    for f in files {
        s.bytes(1, f);
    }
    s.buf
}

pub fn raw_image_descriptor_set() -> Vec<u8> {
    let msg = descriptor(
        "RawImage",
        &[
            Field("timestamp", 1, LABEL_OPTIONAL, TYPE_MESSAGE, TS),
            Field("frame_id", 7, LABEL_OPTIONAL, TYPE_STRING, ""),
            Field("width", 2, LABEL_OPTIONAL, TYPE_FIXED32, ""),
            Field("height", 3, LABEL_OPTIONAL, TYPE_FIXED32, ""),
            Field("encoding", 4, LABEL_OPTIONAL, TYPE_STRING, ""),
            Field("step", 5, LABEL_OPTIONAL, TYPE_FIXED32, ""),
            Field("data", 6, LABEL_OPTIONAL, TYPE_BYTES, ""),
        ],
    );
    set(&[timestamp_file(), file("foxglove/RawImage.proto", "foxglove", &["google/protobuf/timestamp.proto"], &[msg])])
}

pub fn pose_in_frame_descriptor_set() -> Vec<u8> {
    let xyz = |name| descriptor(name, &[Field("x", 1, LABEL_OPTIONAL, TYPE_DOUBLE, ""), Field("y", 2, LABEL_OPTIONAL, TYPE_DOUBLE, ""), Field("z", 3, LABEL_OPTIONAL, TYPE_DOUBLE, "")]);
    let quat = descriptor(
        "Quaternion",
        &[
            Field("x", 1, LABEL_OPTIONAL, TYPE_DOUBLE, ""),
            Field("y", 2, LABEL_OPTIONAL, TYPE_DOUBLE, ""),
            Field("z", 3, LABEL_OPTIONAL, TYPE_DOUBLE, ""),
            Field("w", 4, LABEL_OPTIONAL, TYPE_DOUBLE, ""),
        ],
    );
    let pose = descriptor(
        "Pose",
        &[Field("position", 1, LABEL_OPTIONAL, TYPE_MESSAGE, ".foxglove.Vector3"), Field("orientation", 2, LABEL_OPTIONAL, TYPE_MESSAGE, ".foxglove.Quaternion")],
    );
    let pif = descriptor(
        "PoseInFrame",
        &[
            Field("timestamp", 1, LABEL_OPTIONAL, TYPE_MESSAGE, TS),
            Field("frame_id", 2, LABEL_OPTIONAL, TYPE_STRING, ""),
            Field("pose", 3, LABEL_OPTIONAL, TYPE_MESSAGE, ".foxglove.Pose"),
        ],
    );
    set(&[
        timestamp_file(),
        file("foxglove/Vector3.proto", "foxglove", &[], &[xyz("Vector3")]),
        file("foxglove/Quaternion.proto", "foxglove", &[], &[quat]),
        file("foxglove/Pose.proto", "foxglove", &["foxglove/Quaternion.proto", "foxglove/Vector3.proto"], &[pose]),
        file("foxglove/PoseInFrame.proto", "foxglove", &["foxglove/Pose.proto", "google/protobuf/timestamp.proto"], &[pif]),
    ])
}

pub fn camera_calibration_descriptor_set() -> Vec<u8> {
    let msg = descriptor(
        "CameraCalibration",
        &[
            Field("timestamp", 1, LABEL_OPTIONAL, TYPE_MESSAGE, TS),
            Field("frame_id", 9, LABEL_OPTIONAL, TYPE_STRING, ""),
            Field("width", 2, LABEL_OPTIONAL, TYPE_FIXED32, ""),
            Field("height", 3, LABEL_OPTIONAL, TYPE_FIXED32, ""),
            Field("distortion_model", 4, LABEL_OPTIONAL, TYPE_STRING, ""),
            Field("D", 5, LABEL_REPEATED, TYPE_DOUBLE, ""),
            Field("K", 6, LABEL_REPEATED, TYPE_DOUBLE, ""),
            Field("R", 7, LABEL_REPEATED, TYPE_DOUBLE, ""),
            Field("P", 8, LABEL_REPEATED, TYPE_DOUBLE, ""),
        ],
    );
    set(&[timestamp_file(), file("foxglove/CameraCalibration.proto", "foxglove", &["google/protobuf/timestamp.proto"], &[msg])])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_image_round_trips() {
        let data = [1u8, 2, 3, 4, 5, 6];
        let bytes = encode_raw_image(1_500_000_000, "camera", 3, 1, "16UC1", 6, &data);
        let img = decode_raw_image(&bytes).unwrap();
        assert_eq!((img.width, img.height, img.step, img.encoding.as_str(), img.data), (3, 1, 6, "16UC1", &data[..]));
    }

    #[test]
    fn malformed_bytes_are_errors_not_panics() {
        for bad in [&[0x0a, 0xff][..], &[0x32, 0x05, 1, 2][..], &[0xff; 12][..], &[0x0d, 1, 2][..]] {
            assert!(decode_raw_image(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn descriptor_sets_parse_as_protobuf() {
        for set in [raw_image_descriptor_set(), pose_in_frame_descriptor_set(), camera_calibration_descriptor_set()] {
            let files: Vec<_> = fields(&set).collect::<Result<_, _>>().unwrap();
            assert!(files.len() >= 2);
        }
    }
}
