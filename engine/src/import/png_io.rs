//! Grayscale PNG decoding and encoding: 16-bit depth in millimetres, 8-bit confidence.

use std::io::Cursor;

use super::error::DecodeError;
use crate::input::MAX_DEPTH_PIXELS;

/// A decoded single-channel image, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage<T> {
    pub width_px: u32,
    pub height_px: u32,
    pub pixels: Vec<T>,
}

/// Decoder memory limit: the largest accepted image at 16 bits plus slack for chunks.
const DECODE_LIMIT_BYTES: usize = MAX_DEPTH_PIXELS * 2 + (1 << 20);

fn png_error(e: impl std::fmt::Display) -> DecodeError {
    DecodeError::Png(e.to_string())
}

/// Decode a PNG that must be single-channel with `bits` bits per sample; returns the raw rows.
fn decode_gray(bytes: &[u8], bits: png::BitDepth, expected: &'static str) -> Result<(u32, u32, Vec<u8>, usize), DecodeError> {
    let mut decoder = png::Decoder::new_with_limits(Cursor::new(bytes), png::Limits { bytes: DECODE_LIMIT_BYTES });
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().map_err(png_error)?;
    let info = reader.info();
    let (w, h) = (info.width, info.height);
    let pixels = w as u64 * h as u64;
    if pixels == 0 || pixels > MAX_DEPTH_PIXELS as u64 {
        return Err(DecodeError::BadSize { width_px: w as u64, height_px: h as u64, max_pixels: MAX_DEPTH_PIXELS });
    }
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != bits {
        return Err(DecodeError::WrongPixelFormat {
            expected,
            found: format!("{:?} at {} bits", info.color_type, info.bit_depth as u8),
        });
    }
    let size = reader.output_buffer_size().ok_or_else(|| png_error("image too large"))?;
    let mut buf = vec![0u8; size];
    let out = reader.next_frame(&mut buf).map_err(png_error)?;
    Ok((w, h, buf, out.line_size))
}

/// A 16-bit grayscale PNG (Stray and ARKit depth in millimetres).
pub fn decode_gray16(bytes: &[u8]) -> Result<GrayImage<u16>, DecodeError> {
    let (w, h, buf, line) = decode_gray(bytes, png::BitDepth::Sixteen, "16-bit grayscale")?;
    let (wu, hu) = (w as usize, h as usize);
    let mut pixels = Vec::with_capacity(wu * hu);
    for row in 0..hu {
        let Some(bytes) = buf.get(row * line..row * line + wu * 2) else {
            return Err(png_error("short image data"));
        };
        let (samples, _) = bytes.as_chunks::<2>();
        pixels.extend(samples.iter().map(|&b| u16::from_be_bytes(b)));
    }
    Ok(GrayImage { width_px: w, height_px: h, pixels })
}

/// An 8-bit grayscale PNG (Stray confidence, 0 low, 1 medium, 2 high).
pub fn decode_gray8(bytes: &[u8]) -> Result<GrayImage<u8>, DecodeError> {
    let (w, h, buf, line) = decode_gray(bytes, png::BitDepth::Eight, "8-bit grayscale")?;
    let (wu, hu) = (w as usize, h as usize);
    let mut pixels = Vec::with_capacity(wu * hu);
    for row in 0..hu {
        let Some(bytes) = buf.get(row * line..row * line + wu) else {
            return Err(png_error("short image data"));
        };
        pixels.extend_from_slice(bytes);
    }
    Ok(GrayImage { width_px: w, height_px: h, pixels })
}

fn encode(width_px: u32, height_px: u32, depth: png::BitDepth, data: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width_px, height_px);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(depth);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(data).map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Encode a 16-bit grayscale PNG.
pub fn encode_gray16(width_px: u32, height_px: u32, pixels: &[u16]) -> Result<Vec<u8>, String> {
    let data: Vec<u8> = pixels.iter().flat_map(|v| v.to_be_bytes()).collect();
    encode(width_px, height_px, png::BitDepth::Sixteen, &data)
}

/// Encode an 8-bit grayscale PNG.
pub fn encode_gray8(width_px: u32, height_px: u32, pixels: &[u8]) -> Result<Vec<u8>, String> {
    encode(width_px, height_px, png::BitDepth::Eight, pixels)
}

/// Millimetres to metres; 0 (no reading) stays 0.
pub fn depth_m_from_mm(mm: &[u16]) -> Vec<f32> {
    mm.iter().map(|&v| v as f32 / 1000.0).collect()
}

/// Metres to millimetres, rounded; missing (non-finite, zero or negative) becomes 0 and
/// anything beyond 65.535 m saturates.
pub fn depth_mm_from_m(depth_m: &[f32]) -> Vec<u16> {
    depth_m
        .iter()
        .map(|&d| if d.is_finite() && d > 0.0 { (d * 1000.0).round().min(u16::MAX as f32) as u16 } else { 0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray16_round_trip() {
        let px: Vec<u16> = (0..12).map(|i| i * 5000).collect();
        let png = encode_gray16(4, 3, &px).unwrap();
        let img = decode_gray16(&png).unwrap();
        assert_eq!((img.width_px, img.height_px), (4, 3));
        assert_eq!(img.pixels, px);
    }

    #[test]
    fn gray8_is_not_gray16() {
        let png = encode_gray8(2, 2, &[0, 1, 2, 1]).unwrap();
        assert_eq!(decode_gray8(&png).unwrap().pixels, vec![0, 1, 2, 1]);
        assert!(matches!(decode_gray16(&png), Err(DecodeError::WrongPixelFormat { .. })));
    }

    #[test]
    fn truncated_and_garbage_are_errors() {
        let png = encode_gray16(16, 16, &[1234; 256]).unwrap();
        for cut in [0, 8, 20, png.len() / 2, png.len() - 13] {
            assert!(decode_gray16(&png[..cut]).is_err(), "cut at {cut}");
        }
        assert!(decode_gray16(b"definitely not a png").is_err());
    }

    #[test]
    fn mm_conversion_quantises_and_saturates() {
        let mm = depth_mm_from_m(&[1.2344, f32::NAN, -1.0, 0.0, 70.0]);
        assert_eq!(mm, vec![1234, 0, 0, 0, u16::MAX]);
        assert_eq!(depth_m_from_mm(&[1500, 0]), vec![1.5, 0.0]);
    }
}
