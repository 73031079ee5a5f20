//! Just enough MP4 to learn the colour video's size: walk `moov/trak/tkhd` and take the first
//! track with a non-zero width and height (the video track). Reads box headers only, seeking
//! over the media data, so a multi-gigabyte `rgb.mp4` costs a few reads.

use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Enough boxes for any real file; a hostile one cannot loop us for long.
const MAX_BOXES: usize = 10_000;

/// Width and height in pixels of the first video track, `None` when the file cannot be read
/// or has none.
pub fn video_size(path: &Path) -> Option<(u32, u32)> {
    let (mut file, len) = super::fsio::open_with_len(path)?;
    video_size_in(&mut file, len)
}

/// [`video_size`] of an MP4 held by any seekable reader of `len` bytes.
pub fn video_size_in(file: &mut (impl Read + Seek), len: u64) -> Option<(u32, u32)> {
    let mut budget = MAX_BOXES;
    let moov = find_box(file, 0, len, b"moov", &mut budget)?;
    let mut start = moov.0;
    while let Some((trak_start, trak_end)) = find_box(file, start, moov.1, b"trak", &mut budget) {
        if let Some((tkhd_start, tkhd_end)) = find_box(file, trak_start, trak_end, b"tkhd", &mut budget) {
            if let Some(size) = tkhd_size(file, tkhd_start, tkhd_end) {
                return Some(size);
            }
        }
        start = trak_end;
    }
    None
}

/// The payload range of the first box of `kind` among the boxes in `[start, end)`.
fn find_box(f: &mut (impl Read + Seek), mut start: u64, end: u64, kind: &[u8; 4], budget: &mut usize) -> Option<(u64, u64)> {
    while start + 8 <= end {
        *budget = budget.checked_sub(1)?;
        f.seek(SeekFrom::Start(start)).ok()?;
        let mut header = [0u8; 8];
        f.read_exact(&mut header).ok()?;
        let size32 = u32::from_be_bytes([header[0], header[1], header[2], header[3]]) as u64;
        let (size, payload) = match size32 {
            0 => (end - start, start + 8),
            1 => {
                let mut large = [0u8; 8];
                f.read_exact(&mut large).ok()?;
                (u64::from_be_bytes(large), start + 16)
            }
            s => (s, start + 8),
        };
        let box_end = start.checked_add(size)?;
        if size < payload - start || box_end > end {
            return None;
        }
        if &header[4..8] == kind {
            return Some((payload, box_end));
        }
        start = box_end;
    }
    None
}

/// Width and height (16.16 fixed point) from a `tkhd` payload; `None` for a zero size.
fn tkhd_size(f: &mut (impl Read + Seek), start: u64, end: u64) -> Option<(u32, u32)> {
    f.seek(SeekFrom::Start(start)).ok()?;
    let mut version = [0u8; 1];
    f.read_exact(&mut version).ok()?;
    // version+flags 4, times and ids (20 or 32), reserved 8, layer..volume 8, matrix 36.
    let offset = 4 + if version[0] == 1 { 32 } else { 20 } + 8 + 8 + 36;
    if start + offset + 8 > end {
        return None;
    }
    f.seek(SeekFrom::Start(start + offset)).ok()?;
    let mut wh = [0u8; 8];
    f.read_exact(&mut wh).ok()?;
    let w = u32::from_be_bytes([wh[0], wh[1], wh[2], wh[3]]) >> 16;
    let h = u32::from_be_bytes([wh[4], wh[5], wh[6], wh[7]]) >> 16;
    (w > 0 && h > 0).then_some((w, h))
}

/// A minimal MP4 with one `trak` whose `tkhd` says `width` x `height` (for tests and for
/// exporters that want to record the colour size without having colour frames).
pub fn minimal_mp4(width: u32, height: u32) -> Vec<u8> {
    fn boxed(kind: &[u8; 4], payload: &[u8]) -> Vec<u8> {
        let mut b = ((payload.len() + 8) as u32).to_be_bytes().to_vec();
        b.extend_from_slice(kind);
        b.extend_from_slice(payload);
        b
    }
    let mut tkhd = vec![0u8; 4 + 20 + 8 + 8 + 36];
    tkhd.extend_from_slice(&(width << 16).to_be_bytes());
    tkhd.extend_from_slice(&(height << 16).to_be_bytes());
    let trak = boxed(b"trak", &boxed(b"tkhd", &tkhd));
    let mut file = boxed(b"ftyp", b"isom\0\0\0\0");
    file.extend(boxed(b"moov", &trak));
    file
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_track_size_and_survives_garbage() {
        let size = |bytes: &[u8]| video_size_in(&mut std::io::Cursor::new(bytes), bytes.len() as u64);
        let bytes = minimal_mp4(1920, 1440);
        assert_eq!(size(&bytes), Some((1920, 1440)));
        assert_eq!(size(&bytes[..bytes.len() - 6]), None);
        assert_eq!(size(b"\0\0\0\x01moov\xff\xff\xff\xff\xff\xff\xff\xff"), None);
        assert_eq!(size(b""), None);
        // A box claiming to hold itself forever (size 8, nested) ends by the box budget or bounds.
        assert_eq!(size(&b"\0\0\0\x08moov".repeat(3)), None);
        assert_eq!(minimal_mp4(0, 0).len(), bytes.len());
        assert_eq!(size(&minimal_mp4(0, 0)), None);
        assert_eq!(video_size(Path::new("/nonexistent/rgb.mp4")), None);
    }
}
