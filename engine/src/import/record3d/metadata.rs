//! Record3D's `metadata.json` (the same JSON as the `metadata` file inside an `.r3d`).
//!
//! Keys used: `w`, `h` (colour size the intrinsics are for), `dw`, `dh` (depth size), `fps`,
//! `K` (the 3x3 intrinsics as 9 numbers, column-major: `[fx, 0, 0, 0, fy, 0, cx, cy, 1]`),
//! `poses` (per frame `[qx, qy, qz, qw, tx, ty, tz]`, world from camera, OpenGL camera axes),
//! and, where present, `frameTimestamps` (seconds, one per frame) and
//! `perFrameIntrinsicCoeffs` (per frame `[fx, fy, cx, cy]`). Others (`initPose`,
//! `cameraType`, ...) are ignored.

use std::path::Path;

use serde_json::Value;

use crate::import::error::ImportError;

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Metadata {
    pub rgb_size_px: (u32, u32),
    pub depth_size_px: Option<(u32, u32)>,
    /// `fx, fy, cx, cy` from `K`, if it is there and readable.
    pub k: Option<[f32; 4]>,
    /// Per frame: `[qx, qy, qz, qw, tx, ty, tz]` or why it is unusable.
    pub poses: Vec<Result<[f32; 7], String>>,
    /// Per-frame source timestamps (from `frameTimestamps`, else `index / fps`).
    pub timestamps_s: Vec<f64>,
    pub per_frame_k: Option<Vec<Option<[f32; 4]>>>,
    pub notes: Vec<String>,
}

fn as_f32s(v: &Value) -> Option<Vec<f32>> {
    v.as_array()?.iter().map(|x| x.as_f64().map(|f| f as f32).filter(|f| f.is_finite())).collect()
}

fn dimension(v: Option<&Value>) -> Option<u32> {
    let v = v?;
    let d = v.as_u64().or_else(|| v.as_f64().filter(|f| f.fract() == 0.0 && *f >= 0.0 && *f < 1e9).map(|f| f as u64))?;
    (d > 0 && d <= 16_384).then_some(d as u32)
}

/// `fx, fy, cx, cy` from the 9-vector; column-major as Record3D writes it, but a row-major
/// one (as some converters write) is recognised by where its principal point sits.
fn k_from_vector(k: &[f32], notes: &mut Vec<String>) -> Option<[f32; 4]> {
    let k: [f32; 9] = k.try_into().ok()?;
    if k[6] == 0.0 && k[7] == 0.0 && k[2] != 0.0 && k[5] != 0.0 {
        notes.push("K is row-major (Record3D writes it column-major); read it as such".into());
        return Some([k[0], k[4], k[2], k[5]]);
    }
    Some([k[0], k[4], k[6], k[7]])
}

pub(crate) fn parse(path: &Path, text: &str) -> Result<Metadata, ImportError> {
    let err = |detail: String| ImportError::Metadata { path: path.to_path_buf(), detail };
    let json: Value = serde_json::from_str(text).map_err(|e| err(format!("not JSON: {e}")))?;
    let w = dimension(json.get("w")).ok_or_else(|| err("no usable `w` (colour width)".into()))?;
    let h = dimension(json.get("h")).ok_or_else(|| err("no usable `h` (colour height)".into()))?;
    let mut notes = Vec::new();
    let depth_size_px = match (dimension(json.get("dw")), dimension(json.get("dh"))) {
        (Some(dw), Some(dh)) => Some((dw, dh)),
        _ => {
            if json.get("dw").is_some() || json.get("dh").is_some() {
                // A bad declared size costs only the cross-check against the EXR files.
                notes.push("`dw`/`dh` unusable (not both positive whole numbers up to 16384); depth size taken from the files".into());
            }
            None
        }
    };
    let k = json.get("K").and_then(as_f32s).and_then(|k| k_from_vector(&k, &mut notes));

    let poses_json = json.get("poses").and_then(Value::as_array).ok_or_else(|| err("no `poses` array".into()))?;
    let poses: Vec<Result<[f32; 7], String>> = poses_json
        .iter()
        .map(|p| match as_f32s(p) {
            Some(v) => <[f32; 7]>::try_from(v.as_slice()).map_err(|_| {
                format!("pose has {} numbers, expected 7 (qx, qy, qz, qw, tx, ty, tz)", v.len())
            }),
            None => Err("pose is not a list of finite numbers".to_string()),
        })
        .collect();

    let per_frame_k = match json.get("perFrameIntrinsicCoeffs").and_then(Value::as_array) {
        Some(list) if list.len() == poses.len() => Some(
            list.iter().map(|c| as_f32s(c).and_then(|c| <[f32; 4]>::try_from(c.as_slice()).ok())).collect(),
        ),
        Some(list) => {
            notes.push(format!("perFrameIntrinsicCoeffs has {} entries for {} poses; using K", list.len(), poses.len()));
            None
        }
        None => None,
    };
    if k.is_none() && per_frame_k.is_none() {
        return Err(err("no intrinsics: `K` is missing or not 9 numbers, and there are no per-frame ones".into()));
    }

    let timestamps_s = timestamps(&json, poses.len(), &mut notes).ok_or_else(|| {
        err("no frame times: `frameTimestamps` is missing or unusable and `fps` is not a positive number".into())
    })?;
    Ok(Metadata { rgb_size_px: (w, h), depth_size_px, k, poses, timestamps_s, per_frame_k, notes })
}

fn timestamps(json: &Value, count: usize, notes: &mut Vec<String>) -> Option<Vec<f64>> {
    if let Some(list) = json.get("frameTimestamps").and_then(Value::as_array) {
        let parsed: Option<Vec<f64>> = list.iter().map(|t| t.as_f64().filter(|t| t.is_finite())).collect();
        match parsed {
            Some(ts) if ts.len() == count => return Some(ts),
            Some(ts) => notes.push(format!("frameTimestamps has {} entries for {count} poses; using fps", ts.len())),
            None => notes.push("frameTimestamps holds a non-number; using fps".into()),
        }
    }
    let fps = json.get("fps")?.as_f64().filter(|f| f.is_finite() && *f > 0.0)?;
    Some((0..count).map(|i| i as f64 / fps).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("metadata.json")
    }

    #[test]
    fn column_major_k_and_fps_times() {
        let text = r#"{"w": 720, "h": 960, "dw": 192, "dh": 256, "fps": 60,
            "K": [600.5, 0, 0, 0, 601.5, 0, 360.25, 480.75, 1],
            "poses": [[0, 0, 0, 1, 0.1, 0.2, 0.3], [0, 0, 0, 1, 0.1, 0.2]],
            "initPose": [0, 0, 0, 1, 0, 0, 0], "cameraType": 1}"#;
        let m = parse(p(), text).unwrap();
        assert_eq!(m.rgb_size_px, (720, 960));
        assert_eq!(m.depth_size_px, Some((192, 256)));
        assert_eq!(m.k, Some([600.5, 601.5, 360.25, 480.75]));
        assert_eq!(m.poses[0], Ok([0.0, 0.0, 0.0, 1.0, 0.1, 0.2, 0.3]));
        assert!(m.poses[1].is_err());
        assert_eq!(m.timestamps_s, vec![0.0, 1.0 / 60.0]);
    }

    #[test]
    fn row_major_k_is_recognised_and_timestamps_preferred() {
        let text = r#"{"w": 1920, "h": 1440, "fps": 30, "K": [1500, 0, 960, 0, 1500, 720, 0, 0, 1],
            "poses": [[0, 0, 0, 1, 0, 0, 0]], "frameTimestamps": [123.5]}"#;
        let m = parse(p(), text).unwrap();
        assert_eq!(m.k, Some([1500.0, 1500.0, 960.0, 720.0]));
        assert_eq!(m.timestamps_s, vec![123.5]);
        assert_eq!(m.notes.len(), 1);
    }

    #[test]
    fn unusable_declared_depth_size_is_a_note_and_short_lists_are_errors() {
        let text = r#"{"w": 720, "h": 960, "dw": 1e15, "dh": 256, "fps": 30, "K": [600, 0, 0, 0, 600, 0, 360, 480, 1],
            "poses": [[0, 0, 0, 1, 0, 0, 0], [0, 0, 1], []], "perFrameIntrinsicCoeffs": [[1, 2, 3, 4], [1, 2, 3], "x"]}"#;
        let m = parse(p(), text).unwrap();
        assert_eq!(m.depth_size_px, None);
        assert!(m.notes.iter().any(|n| n.contains("dw")), "{:?}", m.notes);
        assert!(m.poses[1].is_err() && m.poses[2].is_err());
        assert_eq!(m.per_frame_k, Some(vec![Some([1.0, 2.0, 3.0, 4.0]), None, None]));
    }

    #[test]
    fn malformed_metadata_is_a_typed_error() {
        for bad in [
            "",
            "{",
            "[]",
            r#"{"h": 960, "K": [1,0,0,0,1,0,1,1,1], "poses": [], "fps": 30}"#,
            r#"{"w": 720, "h": 960, "poses": [], "fps": 30}"#,
            r#"{"w": 720, "h": 960, "K": [1,0,0,0,1,0,1,1,1], "fps": 30}"#,
            r#"{"w": 720, "h": 960, "K": [1,0,0,0,1,0,1,1,1], "poses": [[0,0,0,1,0,0,0]]}"#,
            r#"{"w": -720, "h": 960, "K": [1,0,0,0,1,0,1,1,1], "poses": [], "fps": 30}"#,
        ] {
            assert!(matches!(parse(p(), bad), Err(ImportError::Metadata { .. })), "{bad}");
        }
    }
}
