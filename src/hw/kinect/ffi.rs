//! The part of libfreenect's C API this driver uses, declared by hand from
//! `/usr/include/libfreenect.h` (libfreenect 0.5.3, Debian `libfreenect-dev`) and resolved at run
//! time with `dlopen` (no link-time dependency). Each item says which header lines it mirrors.

use libloading::Library;
use std::ffi::{c_double, c_int, c_void};

/// `struct _freenect_context` (header line 176): opaque.
#[repr(C)]
pub struct FreenectContext {
    _private: [u8; 0],
}

/// `struct _freenect_device` (header line 179): opaque.
#[repr(C)]
pub struct FreenectDevice {
    _private: [u8; 0],
}

// `freenect_resolution` (lines 77-82), an enum passed as a C int.
pub const FREENECT_RESOLUTION_MEDIUM: c_int = 1;
// `freenect_video_format` (lines 86-95).
pub const FREENECT_VIDEO_RGB: c_int = 0;
// `freenect_depth_format` (lines 99-107).
pub const FREENECT_DEPTH_11BIT: c_int = 0;
pub const FREENECT_DEPTH_REGISTERED: c_int = 4;
// `freenect_loglevel` (lines 201-210).
pub const FREENECT_LOG_ERROR: c_int = 1;
// `#define FREENECT_COUNTS_PER_G 819` (line 42).
pub const FREENECT_COUNTS_PER_G: f64 = 819.0;

/// `freenect_frame_mode` (lines 130-145). Its anonymous union of three 32-bit members (lines
/// 133-137: a plain `int32_t` placeholder, a `freenect_video_format` and a
/// `freenect_depth_format`) is the one 32-bit `format` field here.
/// 24 bytes; passed and returned by value.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FreenectFrameMode {
    pub reserved: u32,
    pub resolution: c_int,
    pub format: i32,
    pub bytes: i32,
    pub width: i16,
    pub height: i16,
    pub data_bits_per_pixel: i8,
    pub padding_bits_per_pixel: i8,
    pub framerate: i8,
    pub is_valid: i8,
}

/// `freenect_raw_tilt_state` (lines 168-174): three `int16_t` accelerometer counts, an `int8_t`
/// tilt angle (half degrees), one byte of padding, and `freenect_tilt_status_code` as a C int.
/// 12 bytes: this is also the content of a fakenect `a-*.dump` file.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FreenectRawTiltState {
    pub accelerometer_x: i16,
    pub accelerometer_y: i16,
    pub accelerometer_z: i16,
    pub tilt_angle: i8,
    pub tilt_status: c_int,
}

/// `struct timeval` (from `<sys/time.h>`, used by `freenect_process_events_timeout`, line 271).
#[repr(C)]
pub struct Timeval {
    pub tv_sec: libc::time_t,
    pub tv_usec: libc::suseconds_t,
}

/// `freenect_depth_cb` / `freenect_video_cb` (lines 386 and 388).
pub type FrameCallback = unsafe extern "C" fn(*mut FreenectDevice, *mut c_void, u32);

/// Function pointers resolved from the loaded library. They stay valid while the [`Library`]
/// they came from is loaded; [`super::Kinect`] keeps both together.
pub struct Api {
    /// line 221
    pub init: unsafe extern "C" fn(*mut *mut FreenectContext, *mut c_void) -> c_int,
    /// line 230
    pub shutdown: unsafe extern "C" fn(*mut FreenectContext) -> c_int,
    /// line 241
    pub set_log_level: unsafe extern "C" fn(*mut FreenectContext, c_int),
    /// line 271
    pub process_events_timeout: unsafe extern "C" fn(*mut FreenectContext, *mut Timeval) -> c_int,
    /// line 281
    pub num_devices: unsafe extern "C" fn(*mut FreenectContext) -> c_int,
    /// line 343
    pub open_device:
        unsafe extern "C" fn(*mut FreenectContext, *mut *mut FreenectDevice, c_int) -> c_int,
    /// line 365
    pub close_device: unsafe extern "C" fn(*mut FreenectDevice) -> c_int,
    /// line 374
    pub set_user: unsafe extern "C" fn(*mut FreenectDevice, *mut c_void),
    /// line 383
    pub get_user: unsafe extern "C" fn(*mut FreenectDevice) -> *mut c_void,
    /// line 399
    pub set_depth_callback: unsafe extern "C" fn(*mut FreenectDevice, Option<FrameCallback>),
    /// line 407
    pub set_video_callback: unsafe extern "C" fn(*mut FreenectDevice, Option<FrameCallback>),
    /// line 456
    pub start_depth: unsafe extern "C" fn(*mut FreenectDevice) -> c_int,
    /// line 465
    pub start_video: unsafe extern "C" fn(*mut FreenectDevice) -> c_int,
    /// line 474
    pub stop_depth: unsafe extern "C" fn(*mut FreenectDevice) -> c_int,
    /// line 483
    pub stop_video: unsafe extern "C" fn(*mut FreenectDevice) -> c_int,
    /// line 494
    pub update_tilt_state: unsafe extern "C" fn(*mut FreenectDevice) -> c_int,
    /// line 503
    pub get_tilt_state: unsafe extern "C" fn(*mut FreenectDevice) -> *mut FreenectRawTiltState,
    /// line 512
    pub get_tilt_degs: unsafe extern "C" fn(*mut FreenectRawTiltState) -> c_double,
    /// line 560
    pub get_mks_accel: unsafe extern "C" fn(
        *mut FreenectRawTiltState,
        *mut c_double,
        *mut c_double,
        *mut c_double,
    ),
    /// line 598
    pub find_video_mode: unsafe extern "C" fn(c_int, c_int) -> FreenectFrameMode,
    /// line 612
    pub set_video_mode: unsafe extern "C" fn(*mut FreenectDevice, FreenectFrameMode) -> c_int,
    /// line 650
    pub find_depth_mode: unsafe extern "C" fn(c_int, c_int) -> FreenectFrameMode,
    /// line 661
    pub set_depth_mode: unsafe extern "C" fn(*mut FreenectDevice, FreenectFrameMode) -> c_int,
}

impl Api {
    /// Resolves every symbol, or names the first one missing.
    ///
    /// # Safety
    /// `lib` must be a libfreenect (or fakenect) whose symbols have the signatures above; the
    /// returned pointers must not be used after `lib` is unloaded.
    pub unsafe fn load(lib: &Library) -> Result<Api, &'static str> {
        macro_rules! sym {
            ($name:literal) => {
                *lib.get(concat!($name, "\0").as_bytes())
                    .map_err(|_| $name)?
            };
        }
        Ok(Api {
            init: sym!("freenect_init"),
            shutdown: sym!("freenect_shutdown"),
            set_log_level: sym!("freenect_set_log_level"),
            process_events_timeout: sym!("freenect_process_events_timeout"),
            num_devices: sym!("freenect_num_devices"),
            open_device: sym!("freenect_open_device"),
            close_device: sym!("freenect_close_device"),
            set_user: sym!("freenect_set_user"),
            get_user: sym!("freenect_get_user"),
            set_depth_callback: sym!("freenect_set_depth_callback"),
            set_video_callback: sym!("freenect_set_video_callback"),
            start_depth: sym!("freenect_start_depth"),
            start_video: sym!("freenect_start_video"),
            stop_depth: sym!("freenect_stop_depth"),
            stop_video: sym!("freenect_stop_video"),
            update_tilt_state: sym!("freenect_update_tilt_state"),
            get_tilt_state: sym!("freenect_get_tilt_state"),
            get_tilt_degs: sym!("freenect_get_tilt_degs"),
            get_mks_accel: sym!("freenect_get_mks_accel"),
            find_video_mode: sym!("freenect_find_video_mode"),
            set_video_mode: sym!("freenect_set_video_mode"),
            find_depth_mode: sym!("freenect_find_depth_mode"),
            set_depth_mode: sym!("freenect_set_depth_mode"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn struct_layouts_match_the_c_abi() {
        // freenect_frame_mode: 4 + 4 + 4 + 4 + 2 + 2 + 4 x 1 bytes.
        assert_eq!(std::mem::size_of::<FreenectFrameMode>(), 24);
        // freenect_raw_tilt_state: fakenect checks `data_size == sizeof(state)` == 12.
        assert_eq!(std::mem::size_of::<FreenectRawTiltState>(), 12);
        assert_eq!(std::mem::offset_of!(FreenectRawTiltState, tilt_angle), 6);
        assert_eq!(std::mem::offset_of!(FreenectRawTiltState, tilt_status), 8);
    }
}
