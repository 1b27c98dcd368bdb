//! Writes a recorded dataset as a fakenect dump, so the real driver ([`super::Kinect`]) can be
//! run on it through fakenect's replacement libfreenect.
//!
//! The format, as libfreenect 0.5.3's `fakenect-record` writes it and its fakenect library reads
//! it (checked against the installed binaries: the record tool's format strings
//! `%s/%c-%f-%u.%s`, `P5 %d %d 65535`, `P6 %d %d 255`, `%s/INDEX.txt`; the library's
//! `%c-%lf-%u-%*s`, `FAKENECT_PATH`, its 12-byte check of accelerometer dumps):
//!
//! - `INDEX.txt`: one file name per line, in time order; fakenect plays one line per
//!   `freenect_process_events` call, sleeping to reproduce the recorded gaps, and returns -1
//!   after the last line (0.5.3 does not loop).
//! - `d-<seconds>-<timestamp>.pgm`: `P5 640 480 65535\n` then 640 x 480 raw 11-bit values as
//!   `uint16_t` in the HOST's byte order (little-endian on x86: record `fwrite`s libfreenect's
//!   buffer and fakenect `memcpy`s it back, despite PGM's big-endian convention).
//! - `r-<seconds>-<timestamp>.ppm`: `P6 640 480 255\n` then 640 x 480 x 3 RGB bytes.
//! - `a-<seconds>-<timestamp>.dump`: the 12 raw bytes of `freenect_raw_tilt_state`.
//!
//! `<seconds>` is the host time (`%f`), `<timestamp>` the device's 32-bit timestamp (`%u`).

use super::disparity::{metres_to_raw, RAW_MAX_VALID};
use super::ffi::{FreenectRawTiltState, FREENECT_COUNTS_PER_G};
use super::{camera_to_mks, HEIGHT, WIDTH};
use crate::geometry::GRAVITY_M_PER_S2;
use crate::sensors::Sample;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The device clock the written timestamps assume: the Kinect's 60 MHz frame clock.
pub const DEVICE_TICKS_PER_S: f64 = 60e6;
/// Host seconds of the dump's first record (fakenect does not sleep before a record when the
/// previous record's time is 0, so the dump starts at 1 s).
pub const DUMP_START_S: f64 = 1.0;

#[derive(Debug, thiserror::Error)]
pub enum FakenectError {
    /// The samples could not be read (a recording's file or image).
    #[error("{0}")]
    Source(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} already holds a fakenect dump (INDEX.txt)")]
    Exists { path: PathBuf },
    #[error("{stream} image at t = {t} s is {width}x{height}; fakenect plays only 640x480")]
    ImageSize {
        stream: &'static str,
        t: f64,
        width: usize,
        height: usize,
    },
}

/// What [`write_dump`] wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DumpStats {
    pub depth: usize,
    pub rgb: usize,
    pub accel: usize,
    /// Depth pixels with a return whose depth lay outside what 11 bits encode (clamped).
    pub clamped_px: u64,
    /// Depth pixels without a return (written as 2047).
    pub no_return_px: u64,
    /// From the first record to the last, seconds.
    pub duration_s: f64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FakenectError + '_ {
    move |source| FakenectError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes the depth, RGB and accelerometer samples of `samples` (for example a recording's,
/// `Dataset::samples`; others are skipped) as a fakenect dump in `out` (created;
/// an existing `INDEX.txt` is an error). Depth in metres becomes raw 11-bit disparity with
/// [`metres_to_raw`] (0 = no return -> 2047, out of range clamped); accelerometer samples become
/// raw counts (819 per g) in libfreenect's axes ([`camera_to_mks`]).
pub fn write_dump<E: std::fmt::Display>(
    samples: impl IntoIterator<Item = Result<Sample, E>>,
    out: &Path,
) -> Result<DumpStats, FakenectError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let index_path = out.join("INDEX.txt");
    if index_path.exists() {
        return Err(FakenectError::Exists {
            path: out.to_path_buf(),
        });
    }
    let mut index = String::new();
    let mut stats = DumpStats::default();
    let mut t0 = None;
    let mut t_last = 0.0;
    for sample in samples {
        let sample = sample.map_err(|e| FakenectError::Source(e.to_string()))?;
        let t = sample.t();
        let t0 = *t0.get_or_insert(t);
        t_last = t;
        let rel = (t - t0).max(0.0);
        let secs = DUMP_START_S + rel;
        let ticks = ((rel * DEVICE_TICKS_PER_S).round() as u64 % (1u64 << 32)) as u32;
        let (name, bytes) = match sample {
            Sample::Depth(f) => {
                let img = &f.image;
                if img.width != WIDTH || img.height != HEIGHT {
                    return Err(FakenectError::ImageSize {
                        stream: "depth",
                        t,
                        width: img.width,
                        height: img.height,
                    });
                }
                let mut bytes = format!("P5 {WIDTH} {HEIGHT} 65535\n").into_bytes();
                bytes.reserve(WIDTH * HEIGHT * 2);
                for &z in &img.metres {
                    let raw = metres_to_raw(z);
                    if raw == super::RAW_NO_RETURN {
                        stats.no_return_px += 1;
                    } else if raw == 0 || raw == RAW_MAX_VALID {
                        let back = super::raw_to_metres(raw);
                        if (f64::from(back) - f64::from(z)).abs()
                            > super::quantisation_step_m(f64::from(back.max(z)))
                        {
                            stats.clamped_px += 1;
                        }
                    }
                    bytes.extend_from_slice(&raw.to_ne_bytes());
                }
                stats.depth += 1;
                (format!("d-{secs:.6}-{ticks}.pgm"), bytes)
            }
            Sample::Rgb(f) => {
                let img = &f.image;
                if img.width != WIDTH
                    || img.height != HEIGHT
                    || img.data.len() != WIDTH * HEIGHT * 3
                {
                    return Err(FakenectError::ImageSize {
                        stream: "rgb",
                        t,
                        width: img.width,
                        height: img.height,
                    });
                }
                let mut bytes = format!("P6 {WIDTH} {HEIGHT} 255\n").into_bytes();
                bytes.extend_from_slice(&img.data);
                stats.rgb += 1;
                (format!("r-{secs:.6}-{ticks}.ppm"), bytes)
            }
            Sample::Accel(a) => {
                let (x, y, z) = camera_to_mks(&a.specific_force);
                let counts = |v: f64| {
                    // fakenect.c and libfreenect scale the counts by standard gravity (their `GRAVITY`).
                    let c = (v / GRAVITY_M_PER_S2 * FREENECT_COUNTS_PER_G).round();
                    if c.is_finite() {
                        c.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
                    } else {
                        0
                    }
                };
                let state = FreenectRawTiltState {
                    accelerometer_x: counts(x),
                    accelerometer_y: counts(y),
                    accelerometer_z: counts(z),
                    tilt_angle: 0,
                    tilt_status: 0,
                };
                stats.accel += 1;
                (
                    format!("a-{secs:.6}-{ticks}.dump"),
                    tilt_state_bytes(&state),
                )
            }
            _ => continue,
        };
        let path = out.join(&name);
        let mut file = std::fs::File::create(&path).map_err(io(&path))?;
        file.write_all(&bytes).map_err(io(&path))?;
        index.push_str(&name);
        index.push('\n');
    }
    stats.duration_s = t0.map_or(0.0, |t0| t_last - t0);
    std::fs::write(&index_path, index).map_err(io(&index_path))?;
    Ok(stats)
}

/// The 12 bytes of `freenect_raw_tilt_state` as the C compiler lays it out (padding zeroed).
fn tilt_state_bytes(s: &FreenectRawTiltState) -> Vec<u8> {
    let mut b = Vec::with_capacity(12);
    b.extend_from_slice(&s.accelerometer_x.to_ne_bytes());
    b.extend_from_slice(&s.accelerometer_y.to_ne_bytes());
    b.extend_from_slice(&s.accelerometer_z.to_ne_bytes());
    b.extend_from_slice(&s.tilt_angle.to_ne_bytes());
    b.push(0);
    b.extend_from_slice(&s.tilt_status.to_ne_bytes());
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_state_is_twelve_bytes_in_c_layout() {
        let s = FreenectRawTiltState {
            accelerometer_x: 1,
            accelerometer_y: -819,
            accelerometer_z: 3,
            tilt_angle: -4,
            tilt_status: 4,
        };
        let b = tilt_state_bytes(&s);
        assert_eq!(b.len(), std::mem::size_of::<FreenectRawTiltState>());
        assert_eq!(&b[2..4], &(-819i16).to_ne_bytes());
        assert_eq!(b[6], (-4i8) as u8);
        assert_eq!(&b[8..12], &4i32.to_ne_bytes());
    }
}
