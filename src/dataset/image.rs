//! PNG images of a dataset: 8-bit RGB colour and 16-bit grayscale depth (TUM's encoding).

use super::config::ImageSize;
use super::error::DatasetError;
use super::storage::Storage;
use crate::sensors::{DepthImage, RgbImage};
use std::fs::File;
use std::io::{BufReader, Read, Write};
use std::path::Path;

/// What a PNG's IHDR chunk says: enough to check size and bit depth without decoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PngHeader {
    pub width: u32,
    pub height: u32,
    /// PNG colour type code: 0 gray, 2 RGB, 3 palette, 4 gray+alpha, 6 RGBA.
    pub color_type: u8,
    /// Bits per channel (1, 2, 4, 8 or 16).
    pub bit_depth: u8,
}

impl PngHeader {
    pub fn size(&self) -> ImageSize {
        ImageSize {
            width: self.width,
            height: self.height,
        }
    }

    /// E.g. `16-bit grayscale`, for messages.
    pub fn describe(&self) -> String {
        let kind = match self.color_type {
            0 => "grayscale",
            2 => "RGB",
            3 => "palette",
            4 => "grayscale+alpha",
            6 => "RGBA",
            _ => "unknown colour type",
        };
        format!("{}-bit {kind}", self.bit_depth)
    }
}

const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Reads only the first 26 bytes of a PNG (signature and IHDR): fast enough to check thousands.
pub fn read_png_header(path: &Path) -> Result<PngHeader, DatasetError> {
    let mut f =
        File::open(path).map_err(|e| DatasetError::file(path, format!("cannot open: {e}")))?;
    let mut b = [0u8; 26];
    f.read_exact(&mut b)
        .map_err(|_| DatasetError::file(path, "not a PNG file (too short)"))?;
    if b[..8] != SIGNATURE || &b[12..16] != b"IHDR" {
        return Err(DatasetError::file(path, "not a PNG file (bad signature)"));
    }
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    Ok(PngHeader {
        width: be(16),
        height: be(20),
        bit_depth: b[24],
        color_type: b[25],
    })
}

/// Why a header cannot be an rgb image, if it cannot.
pub fn check_rgb_header(h: &PngHeader) -> Result<(), String> {
    if ![0, 2, 3, 4, 6].contains(&h.color_type) {
        return Err(format!("unknown PNG colour type {}", h.color_type));
    }
    if h.bit_depth == 16 {
        return Err(format!(
            "rgb images must be 8-bit, found {} (a depth image in the rgb stream?)",
            h.describe()
        ));
    }
    Ok(())
}

/// Why a header cannot be a depth image, if it cannot.
pub fn check_depth_header(h: &PngHeader) -> Result<(), String> {
    if h.color_type != 0 || h.bit_depth != 16 {
        return Err(format!(
            "depth images must be 16-bit grayscale PNG, found {}",
            h.describe()
        ));
    }
    Ok(())
}

/// Why a size is not the expected one, if it is not.
pub fn check_size(found: ImageSize, expected: Option<ImageSize>) -> Result<(), String> {
    match expected {
        Some(e) if e != found => Err(format!(
            "image is {}x{}, expected {}x{}",
            found.width, found.height, e.width, e.height
        )),
        _ => Ok(()),
    }
}

fn decode(
    path: &Path,
    transformations: png::Transformations,
) -> Result<(Vec<u8>, png::OutputInfo), DatasetError> {
    let f = File::open(path).map_err(|e| DatasetError::file(path, format!("cannot open: {e}")))?;
    let mut decoder = png::Decoder::new(BufReader::new(f));
    decoder.set_transformations(transformations);
    let mut reader = decoder
        .read_info()
        .map_err(|e| DatasetError::file(path, format!("not a readable PNG: {e}")))?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| DatasetError::file(path, format!("corrupt PNG data: {e}")))?;
    Ok((buf, info))
}

/// Decodes a 16-bit depth PNG into metres: raw / `depth_scale`, 0 = no data.
pub fn decode_depth(
    path: &Path,
    depth_scale: f64,
    expected: Option<ImageSize>,
) -> Result<DepthImage, DatasetError> {
    let h = read_png_header(path)?;
    check_depth_header(&h).map_err(|m| DatasetError::file(path, m))?;
    check_size(h.size(), expected).map_err(|m| DatasetError::file(path, m))?;
    let (buf, info) = decode(path, png::Transformations::IDENTITY)?;
    let (w, hgt) = (info.width as usize, info.height as usize);
    let mut metres = Vec::with_capacity(w * hgt);
    for row in buf.chunks_exact(info.line_size).take(hgt) {
        metres.extend(
            row[..2 * w]
                .chunks_exact(2)
                .map(|p| (u16::from_be_bytes([p[0], p[1]]) as f64 / depth_scale) as f32),
        );
    }
    Ok(DepthImage {
        width: w,
        height: hgt,
        metres,
    })
}

/// Decodes an 8-bit colour PNG to RGB; RGBA drops alpha, grayscale and palette images expand.
pub fn decode_rgb(path: &Path, expected: Option<ImageSize>) -> Result<RgbImage, DatasetError> {
    let h = read_png_header(path)?;
    check_rgb_header(&h).map_err(|m| DatasetError::file(path, m))?;
    check_size(h.size(), expected).map_err(|m| DatasetError::file(path, m))?;
    let (buf, info) = decode(path, png::Transformations::EXPAND)?;
    if info.bit_depth != png::BitDepth::Eight {
        return Err(DatasetError::file(
            path,
            format!("rgb images must be 8-bit, decoded {:?}", info.bit_depth),
        ));
    }
    let (w, hgt) = (info.width as usize, info.height as usize);
    let mut data = Vec::with_capacity(w * hgt * 3);
    for row in buf.chunks_exact(info.line_size).take(hgt) {
        match info.color_type {
            png::ColorType::Rgb => data.extend_from_slice(&row[..3 * w]),
            png::ColorType::Rgba => {
                for p in row[..4 * w].chunks_exact(4) {
                    data.extend_from_slice(&p[..3]);
                }
            }
            png::ColorType::Grayscale => {
                for &g in &row[..w] {
                    data.extend_from_slice(&[g, g, g]);
                }
            }
            png::ColorType::GrayscaleAlpha => {
                for p in row[..2 * w].chunks_exact(2) {
                    data.extend_from_slice(&[p[0], p[0], p[0]]);
                }
            }
            png::ColorType::Indexed => {
                return Err(DatasetError::file(path, "palette image was not expanded"))
            }
        }
    }
    Ok(RgbImage {
        width: w,
        height: hgt,
        data,
    })
}

/// Writes a PNG atomically (a temporary file created, the image encoded in memory and written to
/// it, then renamed) so that a crash or a full disk never leaves a half-written image under its
/// final name; a failed write removes its temporary file.
pub(crate) fn write_png(
    storage: &dyn Storage,
    path: &Path,
    width: usize,
    height: usize,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), DatasetError> {
    let err = |e: &dyn std::fmt::Display| DatasetError::file(path, format!("cannot write: {e}"));
    let (w, h) = (
        u32::try_from(width).map_err(|e| err(&e))?,
        u32::try_from(height).map_err(|e| err(&e))?,
    );
    // The file first: a disk that refuses it costs no encoding.
    let tmp = path.with_extension("png.part");
    let mut file = storage.create(&tmp).map_err(|e| err(&e))?;
    let mut bytes = Vec::with_capacity(data.len() / 2);
    let encoded = (|| -> Result<(), png::EncodingError> {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        enc.set_compression(png::Compression::Default);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut wr = enc.write_header()?;
        wr.write_image_data(data)?;
        wr.finish()
    })()
    .map_err(|e| err(&e));
    let written = encoded.and_then(|()| {
        file.write_all(&bytes)
            .and_then(|()| file.flush())
            .map_err(|e| err(&e))
    });
    drop(file);
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path).map_err(|e| err(&e))) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(())
}
