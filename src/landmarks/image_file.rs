//! Grey images from PNG and JPEG files, for checking tags in photos (`rollator tags detect`).

use super::detect::{rgb_to_gray, GrayImage};
use super::LandmarkError;
use crate::dataset::{decode_rgb, DatasetError};
use std::path::Path;

/// Reads a PNG (8-bit, any colour type) or a baseline/progressive JPEG, told apart by their
/// first bytes. A JPEG's grey is its decoded luma plane, as the apriltag library's own JPEG
/// reader takes it (no round trip through RGB); a PNG's is the BT.601 luma of its RGB.
pub fn read_gray_image(path: &Path) -> Result<GrayImage, LandmarkError> {
    let err = |reason: String| LandmarkError::ImageFile {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        // The Rust decoder vets the file (a malformed one is an error, never handed to C); a
        // baseline JPEG is then decoded by the apriltag library's own reader, which is what its
        // expected detections were made with: decoders differ by a grey level here and there,
        // enough to lose a small grazing tag. The C decoder trusts its input, so a file it would
        // mishandle (`pjpeg_guard`) stays with the Rust decoder.
        let checked = decode_jpeg_luma(&bytes).map_err(err)?;
        if !super::pjpeg_guard::pjpeg_can_decode(&bytes) {
            return Ok(checked);
        }
        Ok(apriltag_jpeg_luma(&bytes)
            .filter(|g| g.width == checked.width && g.height == checked.height)
            .unwrap_or(checked))
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        let rgb = decode_rgb(path, None).map_err(|e| match e {
            DatasetError::File { message, .. } => err(message),
            other => err(other.to_string()),
        })?;
        rgb_to_gray(&rgb).map_err(|e| err(e.to_string()))
    } else {
        Err(err("neither a PNG nor a JPEG file".to_string()))
    }
}

/// The apriltag C library's baseline JPEG decoder (`pjpeg`, compiled into apriltag-sys's static
/// library), grey as the library's own test reads it. `None` when it refuses the file
/// (progressive JPEGs, for one).
fn apriltag_jpeg_luma(bytes: &[u8]) -> Option<GrayImage> {
    #[repr(C)]
    struct Pjpeg {
        _private: [u8; 0],
    }
    extern "C" {
        fn pjpeg_create_from_buffer(
            buf: *mut u8,
            buflen: std::os::raw::c_int,
            flags: u32,
            error: *mut std::os::raw::c_int,
        ) -> *mut Pjpeg;
        fn pjpeg_to_u8_baseline(pj: *mut Pjpeg) -> *mut apriltag_sys::image_u8_t;
        fn pjpeg_destroy(pj: *mut Pjpeg);
    }
    let len = std::os::raw::c_int::try_from(bytes.len()).ok()?;
    let mut copy = bytes.to_vec();
    // The decoder prints notes ("Unknown marker ...") with printf: send them to stderr so that
    // a program's stdout (`tags detect --json`) stays clean.
    let _stdout_to_stderr = StdoutToStderr::new();
    let mut error: std::os::raw::c_int = 0;
    // SAFETY: the buffer outlives the calls and is only read; every pointer returned is checked
    // for null and freed exactly once with the library's own destructor; the image is copied out
    // row by row within its declared width, height and stride.
    unsafe {
        let pj = pjpeg_create_from_buffer(copy.as_mut_ptr(), len, 0, &mut error);
        if pj.is_null() {
            return None;
        }
        if error != 0 {
            pjpeg_destroy(pj);
            return None;
        }
        let im = pjpeg_to_u8_baseline(pj);
        pjpeg_destroy(pj);
        if im.is_null() {
            return None;
        }
        let (w, h, stride) = ((*im).width, (*im).height, (*im).stride);
        let ok = w > 0 && h > 0 && stride >= w && !(*im).buf.is_null();
        let out = ok.then(|| {
            let (w, h, stride) = (w as usize, h as usize, stride as usize);
            let all = std::slice::from_raw_parts((*im).buf, stride * h);
            GrayImage {
                width: w,
                height: h,
                data: all
                    .chunks_exact(stride)
                    .flat_map(|r| &r[..w])
                    .copied()
                    .collect(),
            }
        });
        apriltag_sys::image_u8_destroy(im);
        out
    }
}

/// While alive, the C library's stdout goes to stderr (Unix; elsewhere it does nothing). For the
/// JPEG call only: the command line reads photos on one thread.
struct StdoutToStderr {
    #[cfg(unix)]
    saved: Option<std::os::raw::c_int>,
}

impl StdoutToStderr {
    fn new() -> Self {
        use std::io::Write;
        let _ = std::io::stdout().flush();
        #[cfg(unix)]
        {
            // SAFETY: plain descriptor calls; a failure leaves stdout as it was.
            let saved = unsafe {
                let saved = libc::dup(1);
                (saved >= 0 && libc::dup2(2, 1) >= 0).then_some(saved)
            };
            StdoutToStderr { saved }
        }
        #[cfg(not(unix))]
        StdoutToStderr {}
    }
}

impl Drop for StdoutToStderr {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Some(saved) = self.saved.take() {
            // SAFETY: flush C's buffered output into stderr, then put stdout back.
            unsafe {
                libc::fflush(std::ptr::null_mut());
                libc::dup2(saved, 1);
                libc::close(saved);
            }
        }
    }
}

fn decode_jpeg_luma(bytes: &[u8]) -> Result<GrayImage, String> {
    use jpeg_decoder::{ColorTransform, Decoder, PixelFormat};
    let mut d = Decoder::new(bytes);
    d.read_info()
        .map_err(|e| format!("not a readable JPEG: {e}"))?;
    let info = d.info().ok_or("not a readable JPEG: no frame header")?;
    let channels = match info.pixel_format {
        PixelFormat::L8 => 1,
        // Keep the components as stored: each output row is then the row's Y, Cb and Cr
        // planes one after the other (jpeg-decoder's `color_no_convert`); take Y.
        PixelFormat::RGB24 => {
            d.set_color_transform(ColorTransform::None);
            3
        }
        other => return Err(format!("unsupported JPEG pixel format {other:?}")),
    };
    let pixels = d
        .decode()
        .map_err(|e| format!("cannot decode the JPEG: {e}"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("the JPEG is {w} x {h} px"));
    }
    if pixels.len() != w * h * channels {
        return Err(format!(
            "the JPEG decoded to {} bytes for {w} x {h} px",
            pixels.len()
        ));
    }
    Ok(GrayImage {
        width: w,
        height: h,
        data: pixels
            .chunks_exact(w * channels)
            .flat_map(|row| &row[..w])
            .copied()
            .collect(),
    })
}
