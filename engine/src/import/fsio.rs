//! Bounded file access for the importers and exporters.

use std::collections::BTreeMap;
use std::io::{ErrorKind, Read};
use std::path::{Path, PathBuf};

use super::error::{DecodeError, ExportError, ImportError};

/// Largest text or metadata file read (an hour at 60 fps is about 50 MB of odometry).
pub const MAX_TEXT_BYTES: u64 = 512 * 1024 * 1024;
/// Largest single depth or confidence image file read.
pub const MAX_IMAGE_BYTES: u64 = 64 * 1024 * 1024;

fn io_error(path: &Path, e: &std::io::Error) -> ImportError {
    if e.kind() == ErrorKind::NotFound {
        ImportError::Missing { path: path.to_path_buf() }
    } else {
        ImportError::Io { path: path.to_path_buf(), detail: e.to_string() }
    }
}

/// The export directory must exist and be a directory; said up front so the error names it
/// rather than the first file looked for inside it.
pub fn check_dir(dir: &Path) -> Result<(), ImportError> {
    let meta = std::fs::metadata(dir).map_err(|e| io_error(dir, &e))?;
    if !meta.is_dir() {
        return Err(ImportError::Io { path: dir.to_path_buf(), detail: "not a directory (give the export directory)".into() });
    }
    Ok(())
}

/// Read a whole file of at most `max` bytes.
pub fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>, ImportError> {
    let file = std::fs::File::open(path).map_err(|e| io_error(path, &e))?;
    let len = file.metadata().map_err(|e| io_error(path, &e))?.len();
    if len > max {
        return Err(ImportError::TooLarge { path: path.to_path_buf(), len, max });
    }
    let mut bytes = Vec::with_capacity(len as usize);
    // `take` guards against a file that grows while it is read.
    file.take(max + 1).read_to_end(&mut bytes).map_err(|e| io_error(path, &e))?;
    if bytes.len() as u64 > max {
        return Err(ImportError::TooLarge { path: path.to_path_buf(), len: bytes.len() as u64, max });
    }
    Ok(bytes)
}

/// Read a UTF-8 text file (a leading byte-order mark is dropped).
pub fn read_text(path: &Path) -> Result<String, ImportError> {
    let bytes = read_bounded(path, MAX_TEXT_BYTES)?;
    let text = String::from_utf8(bytes)
        .map_err(|e| ImportError::Io { path: path.to_path_buf(), detail: format!("not UTF-8 text: {e}") })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// Open a file for seeking reads (the MP4 box walk), with its length; `None` when it cannot be.
pub fn open_with_len(path: &Path) -> Option<(std::fs::File, u64)> {
    let file = std::fs::File::open(path).ok()?;
    let len = file.metadata().ok()?.len();
    Some((file, len))
}

/// Read one per-frame image file; `Ok(None)` when it does not exist.
pub fn read_frame_file(path: &Path) -> Result<Option<Vec<u8>>, DecodeError> {
    match read_bounded(path, MAX_IMAGE_BYTES) {
        Ok(bytes) => Ok(Some(bytes)),
        Err(ImportError::Missing { .. }) => Ok(None),
        Err(e) => Err(DecodeError::Read(e.to_string())),
    }
}

/// Files `dir/<number>.<ext>` by number (`000012.png` and `12.png` are both frame 12).
/// Other names (`12(1).png`, `.DS_Store`) are ignored. A missing directory gives an empty map.
pub fn numbered_files(dir: &Path, ext: &str) -> Result<BTreeMap<u64, PathBuf>, ImportError> {
    let mut files = BTreeMap::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(files),
        Err(e) => return Err(io_error(dir, &e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| io_error(dir, &e))?;
        let path = entry.path();
        let Some(number) = frame_number(&path, ext) else { continue };
        // Two names for one number (`1.png`, `01.png`): keep the first in name order.
        match files.get(&number) {
            Some(existing) if existing <= &path => {}
            _ => {
                files.insert(number, path);
            }
        }
    }
    Ok(files)
}

fn frame_number(path: &Path, ext: &str) -> Option<u64> {
    let file_ext = path.extension()?.to_str()?;
    if !file_ext.eq_ignore_ascii_case(ext) {
        return None;
    }
    let stem = path.file_stem()?.to_str()?;
    if stem.is_empty() || stem.len() > 18 || !stem.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    stem.parse().ok()
}

/// Count files in `dir` with extension `ext` (for notes about ignored files).
pub fn count_files(dir: &Path, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter(|e| e.path().extension().and_then(|x| x.to_str()).is_some_and(|x| x.eq_ignore_ascii_case(ext)))
                .count()
        })
        .unwrap_or(0)
}

fn export_io(path: &Path, e: &std::io::Error) -> ExportError {
    ExportError::Io { path: path.to_path_buf(), detail: e.to_string() }
}

/// Create `dir` (and parents) and the given subdirectories; refuse a non-empty `dir`, so no
/// stale frame of an earlier export can end up in a later import.
pub fn prepare_export_dir(dir: &Path, subdirs: &[&str]) -> Result<(), ExportError> {
    match std::fs::read_dir(dir) {
        Ok(mut entries) => {
            if entries.next().is_some() {
                return Err(ExportError::NotEmpty { path: dir.to_path_buf() });
            }
        }
        Err(e) if e.kind() == ErrorKind::NotFound => {
            std::fs::create_dir_all(dir).map_err(|e| export_io(dir, &e))?;
        }
        Err(e) => return Err(export_io(dir, &e)),
    }
    for sub in subdirs {
        let path = dir.join(sub);
        std::fs::create_dir_all(&path).map_err(|e| export_io(&path, &e))?;
    }
    Ok(())
}

pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    std::fs::write(path, bytes).map_err(|e| export_io(path, &e))
}
