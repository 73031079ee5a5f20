//! Single-channel OpenEXR depth maps (Record3D's "EXR + JPG" export: one float channel of
//! depth in metres per frame).

use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};

use exr::prelude::*;
// The prelude brings its own `Result`; ours is the standard one.
use std::result::Result;

use super::error::DecodeError;
use super::png_io::GrayImage;
use crate::input::MAX_DEPTH_PIXELS;

/// Channel names tried in order; otherwise the first channel is taken.
const DEPTH_CHANNELS: [&str; 5] = ["R", "Y", "Z", "depth", "D"];

fn exr_error(e: impl std::fmt::Display) -> DecodeError {
    DecodeError::Exr(e.to_string())
}

/// Decode the depth channel of the first layer; non-finite and negative values become 0
/// (no reading). The header is checked before any pixel is allocated.
pub fn decode_depth(bytes: &[u8]) -> Result<GrayImage<f32>, DecodeError> {
    // A hostile file must not take the importer down: contain any decoder panic.
    catch_unwind(AssertUnwindSafe(|| decode_depth_inner(bytes))).unwrap_or(Err(DecodeError::DecoderPanicked))
}

fn decode_depth_inner(bytes: &[u8]) -> Result<GrayImage<f32>, DecodeError> {
    let meta = MetaData::read_from_buffered(Cursor::new(bytes), false).map_err(exr_error)?;
    if meta.headers.is_empty() {
        return Err(DecodeError::NoChannel);
    }
    // Every layer is bounded, not just the first: the decoder may allocate for any of them.
    for header in &meta.headers {
        let (w, h) = (header.layer_size.width() as u64, header.layer_size.height() as u64);
        let pixels = w.saturating_mul(h);
        if pixels == 0 || pixels > MAX_DEPTH_PIXELS as u64 {
            return Err(DecodeError::BadSize { width_px: w, height_px: h, max_pixels: MAX_DEPTH_PIXELS });
        }
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .non_parallel()
        .from_buffered(Cursor::new(bytes))
        .map_err(exr_error)?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let channels = &layer.channel_data.list;
    let channel = DEPTH_CHANNELS
        .iter()
        .find_map(|name| channels.iter().find(|c| c.name.eq(name)))
        .or_else(|| channels.first())
        .ok_or(DecodeError::NoChannel)?;
    let samples: Vec<f32> =
        channel.sample_data.values_as_f32().map(|d| if d.is_finite() && d > 0.0 { d } else { 0.0 }).collect();
    if Some(samples.len()) != w.checked_mul(h) {
        return Err(exr_error(format!("{} samples for {w}x{h} pixels", samples.len())));
    }
    let (Ok(width_px), Ok(height_px)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(DecodeError::BadSize { width_px: w as u64, height_px: h as u64, max_pixels: MAX_DEPTH_PIXELS });
    };
    Ok(GrayImage { width_px, height_px, pixels: samples })
}

/// Encode depth in metres as a one-channel (`R`) EXR, `float16` (as Record3D's own files can
/// be) or `float32`. Missing depth (0 or non-finite) is written as 0.
pub fn encode_depth(width_px: u32, height_px: u32, depth_m: &[f32], half: bool) -> Result<Vec<u8>, String> {
    // The EXR writer asserts on a sample count that does not match the size; refuse first.
    if width_px == 0 || height_px == 0 || depth_m.len() as u64 != width_px as u64 * height_px as u64 {
        return Err(format!("{} depth values for {width_px}x{height_px} px", depth_m.len()));
    }
    let clean = depth_m.iter().map(|&d| if d.is_finite() && d > 0.0 { d } else { 0.0 });
    let samples = if half {
        FlatSamples::F16(clean.map(f16::from_f32).collect())
    } else {
        FlatSamples::F32(clean.collect())
    };
    let mut list = SmallVec::new();
    list.push(AnyChannel::new("R", samples));
    let image = Image::from_channels((width_px as usize, height_px as usize), AnyChannels::sort(list));
    let mut out = Cursor::new(Vec::new());
    image.write().non_parallel().to_buffered(&mut out).map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_and_full_round_trip() {
        let depth: Vec<f32> = (0..24).map(|i| 0.25 + i as f32 * 0.37).collect();
        for half in [true, false] {
            let bytes = encode_depth(6, 4, &depth, half).unwrap();
            let img = decode_depth(&bytes).unwrap();
            assert_eq!((img.width_px, img.height_px), (6, 4));
            for (a, b) in img.pixels.iter().zip(&depth) {
                let tol = if half { b * 1e-3 } else { 0.0 };
                assert!((a - b).abs() <= tol, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn nan_and_negative_become_zero() {
        let bytes = encode_depth(2, 1, &[1.0, 2.0], false).unwrap();
        assert_eq!(decode_depth(&bytes).unwrap().pixels, vec![1.0, 2.0]);
        let bytes = encode_depth(3, 1, &[f32::NAN, -2.0, 3.0], false).unwrap();
        assert_eq!(decode_depth(&bytes).unwrap().pixels, vec![0.0, 0.0, 3.0]);
    }

    #[test]
    fn truncated_and_garbage_are_errors() {
        let bytes = encode_depth(32, 24, &vec![1.5; 32 * 24], true).unwrap();
        for cut in [0, 4, 40, bytes.len() / 2, bytes.len() - 1] {
            assert!(decode_depth(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        assert!(decode_depth(b"\x76\x2f\x31\x01garbage").is_err());
        // A buffer that does not fill the size is refused, not handed to the writer.
        assert!(encode_depth(2, 2, &[1.0; 3], false).is_err());
        assert!(encode_depth(0, 2, &[], true).is_err());
    }
}
