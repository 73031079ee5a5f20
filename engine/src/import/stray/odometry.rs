//! `odometry.csv` and `camera_matrix.csv` of a Stray Scanner export.
//!
//! Layouts seen in the wild (all comma separated, fields padded with a space):
//! - 1.2 and later: header `timestamp, frame, x, y, z, qx, qy, qz, qw`;
//! - 2026 and later: the same plus per-frame intrinsics
//!   `fx, fy, cx, cy, distortion_center_x, distortion_center_y` (the last two may be empty);
//! - before 1.2: no header and only `x, y, z, qx, qy, qz, qw` (no timestamps: unsupported).
//!
//! Columns are found by header name, so extra or reordered columns are fine.

use std::path::Path;

use crate::import::error::{ImportError, SkipReason};

/// One parsed pose record: OpenCV camera axes, as written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Row {
    pub line: usize,
    pub timestamp_s: f64,
    pub frame: u64,
    pub position_m: [f32; 3],
    pub orientation_xyzw: [f32; 4],
    /// Per-frame `fx, fy, cx, cy` for the colour image, when the layout has them and they parse.
    pub intrinsics: Option<[f32; 4]>,
}

/// A record that could not be used, with its frame number when that much was readable.
pub(crate) type BadRow = (Option<u64>, SkipReason);

#[derive(Debug)]
pub(crate) struct Odometry {
    pub rows: Vec<Result<Row, BadRow>>,
    /// The layout has per-frame intrinsics columns.
    pub has_intrinsics: bool,
    /// Human-readable name of the layout found.
    pub layout: &'static str,
}

#[derive(Debug, Clone, Copy)]
struct Columns {
    timestamp: usize,
    frame: usize,
    position: [usize; 3],
    orientation: [usize; 4],
    intrinsics: Option<[usize; 4]>,
}

impl Columns {
    fn required_len(&self) -> usize {
        let all = [self.timestamp, self.frame, self.position[0], self.position[1], self.position[2]];
        all.into_iter().chain(self.orientation).max().unwrap_or(0) + 1
    }
}

fn fields(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

fn unsupported(path: &Path, detail: String) -> ImportError {
    ImportError::UnsupportedLayout { path: path.to_path_buf(), detail }
}

fn columns_from_header(path: &Path, header: &[&str]) -> Result<Columns, ImportError> {
    let names: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
    let find = |aliases: &[&str]| names.iter().position(|n| aliases.contains(&n.as_str()));
    let need = |aliases: &[&str]| {
        find(aliases).ok_or_else(|| {
            let name = aliases.first().copied().unwrap_or("?");
            unsupported(path, format!("no `{name}` column (columns: {})", header.join(", ")))
        })
    };
    let intrinsics = match (find(&["fx"]), find(&["fy"]), find(&["cx"]), find(&["cy"])) {
        (Some(a), Some(b), Some(c), Some(d)) => Some([a, b, c, d]),
        _ => None,
    };
    Ok(Columns {
        timestamp: need(&["timestamp", "t"])?,
        frame: need(&["frame"])?,
        position: [need(&["x", "tx"])?, need(&["y", "ty"])?, need(&["z", "tz"])?],
        orientation: [need(&["qx"])?, need(&["qy"])?, need(&["qz"])?, need(&["qw", "w"])?],
        intrinsics,
    })
}

fn positional_columns(path: &Path, count: usize) -> Result<Columns, ImportError> {
    match count {
        7 => Err(unsupported(
            path,
            "7 columns without a header (`x, y, z, qx, qy, qz, qw`, Stray Scanner before 1.2): \
             these files have no timestamps"
                .into(),
        )),
        n if n >= 9 => Ok(Columns {
            timestamp: 0,
            frame: 1,
            position: [2, 3, 4],
            orientation: [5, 6, 7, 8],
            intrinsics: (n >= 13).then_some([9, 10, 11, 12]),
        }),
        n => Err(unsupported(path, format!("{n} columns without a header"))),
    }
}

pub(crate) fn parse(path: &Path, text: &str) -> Result<Odometry, ImportError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty());
    let Some((first_no, first)) = lines.next() else {
        return Err(unsupported(path, "the file is empty".into()));
    };
    let first_fields = fields(first);
    let headerless = first_fields.first().is_some_and(|f| f.parse::<f64>().is_ok());
    let (columns, layout) = if headerless {
        (positional_columns(path, first_fields.len())?, "headerless 9-column")
    } else {
        let c = columns_from_header(path, &first_fields)?;
        (c, if c.intrinsics.is_some() { "header with per-frame intrinsics" } else { "header, 9 columns" })
    };
    let mut rows = Vec::new();
    if headerless {
        rows.push(parse_row(first_no, &first_fields, &columns));
    }
    for (line_no, line) in lines {
        rows.push(parse_row(line_no, &fields(line), &columns));
    }
    Ok(Odometry { rows, has_intrinsics: columns.intrinsics.is_some(), layout })
}

fn bad(frame: Option<u64>, line: usize, detail: String) -> BadRow {
    (frame, SkipReason::BadRecord { line: Some(line), detail: format!("odometry.csv: {detail}") })
}

fn number<T: std::str::FromStr + Into<f64> + Copy>(f: &[&str], i: usize, name: &str) -> Result<T, String> {
    let raw = f.get(i).copied().unwrap_or("");
    let v: T = raw.parse().map_err(|_| format!("{name} `{raw}` is not a number"))?;
    if !v.into().is_finite() {
        return Err(format!("{name} is {raw}"));
    }
    Ok(v)
}

fn parse_row(line: usize, f: &[&str], c: &Columns) -> Result<Row, BadRow> {
    let frame = f.get(c.frame).and_then(|s| s.parse::<u64>().ok());
    if f.len() < c.required_len() {
        return Err(bad(frame, line, format!("short row: {} fields, the layout needs {}", f.len(), c.required_len())));
    }
    let Some(frame) = frame else {
        let raw = f.get(c.frame).copied().unwrap_or("");
        return Err(bad(None, line, format!("frame `{raw}` is not a frame number")));
    };
    let row = (|| -> Result<Row, String> {
        let timestamp_s: f64 = number(f, c.timestamp, "timestamp")?;
        let mut position_m = [0.0f32; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            position_m[k] = number(f, c.position[k], name)?;
        }
        let mut orientation_xyzw = [0.0f32; 4];
        for (k, name) in ["qx", "qy", "qz", "qw"].iter().enumerate() {
            orientation_xyzw[k] = number(f, c.orientation[k], name)?;
        }
        let intrinsics = c.intrinsics.and_then(|cols| {
            let mut k = [0.0f32; 4];
            for (slot, col) in k.iter_mut().zip(cols) {
                *slot = number(f, col, "intrinsic").ok()?;
            }
            Some(k)
        });
        Ok(Row { line, timestamp_s, frame, position_m, orientation_xyzw, intrinsics })
    })();
    row.map_err(|detail| bad(Some(frame), line, detail))
}

/// `fx, fy, cx, cy` from `camera_matrix.csv`: three rows of three numbers, row-major
/// `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`. A transposed matrix is accepted and reported.
pub(crate) fn parse_camera_matrix(path: &Path, text: &str) -> Result<([f32; 4], Option<String>), ImportError> {
    let err = |detail: String| ImportError::CameraMatrix { path: path.to_path_buf(), detail };
    let mut m = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let cells: Vec<&str> = if line.contains(',') { fields(line) } else { line.split_whitespace().collect() };
        let mut row = Vec::new();
        for cell in cells {
            let v: f32 = cell.parse().map_err(|_| err(format!("`{cell}` is not a number")))?;
            if !v.is_finite() {
                return Err(err(format!("{cell} is not finite")));
            }
            row.push(v);
        }
        let row: [f32; 3] =
            row.as_slice().try_into().map_err(|_| err(format!("a row has {} values, expected 3", row.len())))?;
        m.push(row);
        if m.len() > 3 {
            return Err(err("more than 3 rows".into()));
        }
    }
    let m: [[f32; 3]; 3] = m.as_slice().try_into().map_err(|_| err(format!("{} rows, expected 3", m.len())))?;
    let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
    let row_major = close(m[2][0], 0.0) && close(m[2][1], 0.0) && close(m[2][2], 1.0);
    let transposed = close(m[0][2], 0.0) && close(m[1][2], 0.0) && close(m[2][2], 1.0);
    let (k, note) = if row_major {
        ([m[0][0], m[1][1], m[0][2], m[1][2]], None)
    } else if transposed {
        ([m[0][0], m[1][1], m[2][0], m[2][1]], Some("camera_matrix.csv is transposed (column-major); read it as such".to_string()))
    } else {
        return Err(err("not a pinhole matrix: neither the last row nor the last column is (0, 0, 1)".into()));
    };
    if k[0] <= 0.0 || k[1] <= 0.0 {
        return Err(err(format!("focal lengths fx {} fy {} must be positive", k[0], k[1])));
    }
    Ok((k, note))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("odometry.csv")
    }

    #[test]
    fn nine_column_header_with_spaces() {
        let text = "timestamp, frame, x, y, z, qx, qy, qz, qw\n\
                    12.5, 000000, 0.1, 0.2, 0.3, 1, 0, 0, 0\n\
                    12.6, 000001, 0.1, 0.2, 0.3, 1, 0, 0, 0\n";
        let o = parse(p(), text).unwrap();
        assert!(!o.has_intrinsics);
        assert_eq!(o.rows.len(), 2);
        let r = o.rows[1].as_ref().unwrap();
        assert_eq!((r.frame, r.timestamp_s, r.line), (1, 12.6, 3));
        assert_eq!(r.position_m, [0.1, 0.2, 0.3]);
        assert_eq!(r.intrinsics, None);
    }

    #[test]
    fn newer_layout_with_intrinsics_and_empty_distortion() {
        let text = "timestamp, frame, x, y, z, qx, qy, qz, qw, fx, fy, cx, cy, distortion_center_x, distortion_center_y\r\n\
                    1.0, 000007, 0, 0, 0, 0, 0, 0, 1, 1600.5, 1601, 959.5, 719.5, , \r\n";
        let o = parse(p(), text).unwrap();
        assert!(o.has_intrinsics);
        let r = o.rows[0].as_ref().unwrap();
        assert_eq!(r.frame, 7);
        assert_eq!(r.intrinsics, Some([1600.5, 1601.0, 959.5, 719.5]));
    }

    #[test]
    fn bad_rows_are_skips_not_errors() {
        let text = "timestamp, frame, x, y, z, qx, qy, qz, qw\n\
                    1.0, 000000, 0, 0\n\
                    1.1, 000001, nan, 0, 0, 0, 0, 0, 1\n\
                    1.2, abc, 0, 0, 0, 0, 0, 0, 1\n\
                    1.3, 000003, 0, 0, 0, 0, 0, 0, 1\n";
        let o = parse(p(), text).unwrap();
        assert_eq!(o.rows.len(), 4);
        assert!(matches!(&o.rows[0], Err((Some(0), SkipReason::BadRecord { line: Some(2), .. }))));
        assert!(matches!(&o.rows[1], Err((Some(1), SkipReason::BadRecord { .. }))));
        assert!(matches!(&o.rows[2], Err((None, SkipReason::BadRecord { .. }))));
        assert!(o.rows[3].is_ok());
    }

    #[test]
    fn layouts_without_what_we_need_are_errors() {
        assert!(matches!(parse(p(), ""), Err(ImportError::UnsupportedLayout { .. })));
        assert!(matches!(parse(p(), "0.1, 0.2, 0.3, 0, 0, 0, 1\n"), Err(ImportError::UnsupportedLayout { .. })));
        assert!(matches!(parse(p(), "timestamp, x, y, z\n1, 2, 3, 4\n"), Err(ImportError::UnsupportedLayout { .. })));
        let o = parse(p(), "5.0, 3, 0, 0, 0, 0, 0, 0, 1\n").unwrap();
        assert_eq!(o.rows[0].as_ref().unwrap().frame, 3);
    }

    #[test]
    fn camera_matrix_layouts() {
        let k = "1600.0, 0.0, 959.5\n0.0, 1601.0, 719.5\n0.0, 0.0, 1.0";
        assert_eq!(parse_camera_matrix(p(), k).unwrap(), ([1600.0, 1601.0, 959.5, 719.5], None));
        let t = "1600 0 0\n0 1601 0\n959.5 719.5 1\n";
        let (kt, note) = parse_camera_matrix(p(), t).unwrap();
        assert_eq!(kt, [1600.0, 1601.0, 959.5, 719.5]);
        assert!(note.is_some());
        assert!(parse_camera_matrix(p(), "1, 0, 2\n0, 1, 2\n").is_err());
        assert!(parse_camera_matrix(p(), "1, 0, 2\n0, 1, 2\n5, 5, 5").is_err());
        assert!(parse_camera_matrix(p(), "nan, 0, 2\n0, 1, 2\n0, 0, 1").is_err());
        assert!(parse_camera_matrix(p(), "-1, 0, 2\n0, 1, 2\n0, 0, 1").is_err());
        assert!(parse_camera_matrix(p(), "1, 0, 2\n0, 1, 2\n0, 0, 1\n0, 0, 1").is_err());
        assert!(parse_camera_matrix(p(), "1, 0, 2, 4\n0, 1, 2\n0, 0, 1").is_err());
    }
}
