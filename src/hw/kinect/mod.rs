//! The Kinect v1 through libfreenect, loaded at run time with `dlopen` (feature `kinect`).
//!
//! [`Kinect::open`] loads the library (`libfreenect.so.0.5`, Debian's soname, unless a path is
//! given, e.g. fakenect's replacement `/usr/lib/x86_64-linux-gnu/fakenect/libfreenect.so`),
//! opens device `index`, sets the depth mode (raw 11-bit disparity converted to metres with
//! [`disparity::raw_to_metres`], or libfreenect's registered millimetres) and RGB 640x480, and
//! installs callbacks. [`Kinect::start`] starts the streams and a thread that runs
//! `freenect_process_events_timeout` and polls the accelerometer; callbacks copy every frame into
//! a bounded queue that drops the OLDEST frame when full (counted, [`Kinect::dropped`]).
//! [`Kinect::next_frame`] takes the next frame.
//!
//! # Safety rule for the pipeline
//! Every error from this driver (stall, device gone, ...) means no fresh depth: the caller must
//! stop feeding the pipeline and let it release the brakes. The pipeline's watchdog
//! ([`crate::pipeline::Pipeline::watchdog`]) does exactly that when no frame arrives in time, so
//! the loop must keep calling it while [`Kinect::next_frame`] returns errors. A stream with no
//! depth or RGB frame for longer than [`KinectOptions::stall_after`] (200 ms by default) gives
//! [`KinectError::Stalled`].

mod disparity;
pub mod fakenect;
mod ffi;

pub use disparity::{
    metres_to_raw, quantisation_step_m, raw_to_metres, DepthTable, DISPARITY_A, DISPARITY_B,
    RAW_MAX_VALID, RAW_NO_RETURN,
};

use crate::sensors::{AccelSample, DepthFrame, DepthImage, RgbFrame, RgbImage};
use ffi::{Api, FreenectContext, FreenectDevice, FreenectFrameMode};
use libloading::Library;
use nalgebra::Vector3;
use std::collections::VecDeque;
use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The library loaded when [`Kinect::open`] gets no path: Debian's libfreenect soname.
pub const DEFAULT_LIBRARY: &str = "libfreenect.so.0.5";
/// The frame width and height this driver uses (FREENECT_RESOLUTION_MEDIUM).
pub const WIDTH: usize = 640;
pub const HEIGHT: usize = 480;

/// What went wrong with the Kinect. Any of them must make the pipeline release the brakes (see
/// the module documentation).
#[derive(Debug, thiserror::Error)]
pub enum KinectError {
    #[error("cannot load libfreenect from {library}: {message} (apt-get install libfreenect-dev)")]
    LibraryNotFound { library: PathBuf, message: String },
    #[error("{library} has no symbol {symbol}: not a libfreenect")]
    MissingSymbol {
        library: PathBuf,
        symbol: &'static str,
    },
    #[error("freenect_init failed with {code}")]
    InitFailed { code: i32 },
    #[error("no Kinect with index {index}: {found} device(s) connected")]
    NoDevice { index: u32, found: u32 },
    #[error("cannot open Kinect {index}: freenect_open_device returned {code}")]
    OpenFailed { index: u32, code: i32 },
    #[error("the device does not support {mode}")]
    ModeUnsupported { mode: &'static str },
    #[error("cannot start the {stream} stream: libfreenect returned {code}")]
    StartFailed { stream: &'static str, code: i32 },
    #[error("no depth or RGB frame for {since_s:.3} s: release the brakes")]
    Stalled { since_s: f64 },
    #[error("no frame within {waited_s:.3} s")]
    Timeout { waited_s: f64 },
    #[error("the Kinect is gone: freenect_process_events returned {code}")]
    DeviceGone { code: i32 },
    #[error("the event thread could not be started: {0}")]
    Thread(std::io::Error),
}

/// Depth as 11-bit disparity converted to metres, or libfreenect's registration to the RGB image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthMode {
    /// FREENECT_DEPTH_11BIT, converted with [`raw_to_metres`]; 2047 becomes 0.0.
    #[default]
    Raw11Bit,
    /// FREENECT_DEPTH_REGISTERED: millimetres aligned to the RGB image, 0 = no value. Needs the
    /// device's registration data (a real Kinect; fakenect 0.5.3 does not support it).
    RegisteredMm,
}

/// How [`Kinect::open`] sets the device up.
#[derive(Debug, Clone, PartialEq)]
pub struct KinectOptions {
    /// `None`: no depth stream.
    pub depth: Option<DepthMode>,
    /// RGB 640x480 (FREENECT_VIDEO_RGB, FREENECT_RESOLUTION_MEDIUM).
    pub rgb: bool,
    /// Accelerometer poll period; `None`: not polled.
    pub accel_period: Option<Duration>,
    /// Frames the queue holds; when full the oldest is dropped. At least 1.
    pub capacity: usize,
    /// No depth or RGB frame for this long is a stall.
    pub stall_after: Duration,
}

impl Default for KinectOptions {
    fn default() -> Self {
        KinectOptions {
            depth: Some(DepthMode::Raw11Bit),
            rgb: true,
            accel_period: Some(Duration::from_millis(100)),
            capacity: 8,
            stall_after: Duration::from_millis(200),
        }
    }
}

/// When a frame was taken: libfreenect's 32-bit device timestamp (the Kinect's own clock; it wraps)
/// and the host's monotonic receive time in seconds since [`Kinect::open`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamp {
    pub device: u32,
    pub host_s: f64,
}

/// One sample from the Kinect. The frame's `t` is [`Stamp::host_s`].
#[derive(Debug, Clone, PartialEq)]
pub enum KinectFrame {
    Depth(DepthFrame, Stamp),
    Rgb(RgbFrame, Stamp),
    /// `device` is the last frame's device timestamp (the accelerometer has none of its own).
    Accel(AccelSample, Stamp),
}

impl KinectFrame {
    pub fn stamp(&self) -> Stamp {
        match self {
            KinectFrame::Depth(_, s) | KinectFrame::Rgb(_, s) | KinectFrame::Accel(_, s) => *s,
        }
    }
}

/// Converts libfreenect's `freenect_get_mks_accel` output (m/s^2 in the accelerometer's axes) to
/// the specific force in our camera frame (z forward, x right, y down).
///
/// libfreenect scales the raw counts by 9.80665 / 819 per axis and, for a level Kinect at rest,
/// reports about +9.81 on its y axis, i.e. its x and y axes are the camera's x and y turned by
/// 180 degrees about the optical axis (y up). So ours = (-x, -y, z): a level camera gives
/// (0, -9.81, 0). NOTE: the sign convention is taken from libfreenect's documented behaviour, not
/// yet checked on our own device; the fakenect dump writer uses the exact inverse.
pub fn mks_to_camera(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(-x, -y, z)
}

/// The inverse of [`mks_to_camera`].
pub fn camera_to_mks(f: &Vector3<f64>) -> (f64, f64, f64) {
    (-f.x, -f.y, f.z)
}

/// State shared by the callbacks, the event thread and the [`Kinect`] handle.
struct Shared {
    epoch: Instant,
    depth_mode: DepthMode,
    depth_table: DepthTable,
    capacity: usize,
    queue: Mutex<VecDeque<KinectFrame>>,
    ready: Condvar,
    dropped: AtomicU64,
    /// Host seconds (f64 bits) of the last depth or RGB frame.
    last_frame_s: AtomicU64,
    last_device_ts: AtomicU64,
    /// Tilt in degrees (f64 bits) from the last accelerometer poll; NaN before the first.
    tilt_deg: AtomicU64,
    /// The code `freenect_process_events` failed with, once it has.
    gone: Mutex<Option<i32>>,
    stop: AtomicBool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Shared {
    fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    fn push(&self, frame: KinectFrame) {
        let mut q = lock(&self.queue);
        while q.len() >= self.capacity {
            q.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        q.push_back(frame);
        drop(q);
        self.ready.notify_all();
    }

    fn frame_arrived(&self, device_ts: u32) -> Stamp {
        let host_s = self.now_s();
        self.last_frame_s.store(host_s.to_bits(), Ordering::Relaxed);
        self.last_device_ts
            .store(u64::from(device_ts), Ordering::Relaxed);
        Stamp {
            device: device_ts,
            host_s,
        }
    }
}

/// A raw device pointer handed to the event thread.
struct DevicePtr(*mut FreenectDevice);
// SAFETY: libfreenect's context and device may be used from the thread running
// process_events while the owner starts/stops streams, which is how its own examples work.
unsafe impl Send for DevicePtr {}
struct ContextPtr(*mut FreenectContext);
// SAFETY: as above.
unsafe impl Send for ContextPtr {}

/// An open Kinect. Dropping it stops the streams, joins the event thread, closes the device and
/// shuts libfreenect down.
pub struct Kinect {
    api: Arc<Api>,
    ctx: *mut FreenectContext,
    dev: *mut FreenectDevice,
    shared: Arc<Shared>,
    options: KinectOptions,
    depth_on: bool,
    rgb_on: bool,
    thread: Option<JoinHandle<()>>,
    // Declared last: the library is unloaded only after everything above is gone.
    _library: Library,
}

impl std::fmt::Debug for Kinect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kinect")
            .field("options", &self.options)
            .field("depth_on", &self.depth_on)
            .field("rgb_on", &self.rgb_on)
            .finish_non_exhaustive()
    }
}

unsafe extern "C" fn depth_callback(dev: *mut FreenectDevice, data: *mut c_void, ts: u32) {
    // SAFETY: the user pointer is the `Shared` kept alive by the `Kinect` (set in `open`, the
    // device closed before it is freed); libfreenect hands a buffer of the mode's size
    // (640 x 480 u16 for both depth modes we set, in host byte order).
    unsafe {
        let Some(shared) = user_shared(dev) else {
            return;
        };
        if data.is_null() {
            return;
        }
        // Stamped on entry: the conversion below is part of the latency the walker sees.
        let stamp = shared.frame_arrived(ts);
        // Read as bytes: the buffer need not be 2-byte aligned (fakenect 0.5.3 passes a pointer
        // just past the PGM header, an odd address).
        let bytes = std::slice::from_raw_parts(data as *const u8, WIDTH * HEIGHT * 2);
        let px = bytes
            .chunks_exact(2)
            .map(|b| u16::from_ne_bytes([b[0], b[1]]));
        let metres: Vec<f32> = match shared.depth_mode {
            DepthMode::Raw11Bit => px.map(|raw| shared.depth_table.metres(raw)).collect(),
            DepthMode::RegisteredMm => px.map(|mm| f32::from(mm) * 1e-3).collect(),
        };
        shared.push(KinectFrame::Depth(
            DepthFrame {
                t: stamp.host_s,
                image: DepthImage {
                    width: WIDTH,
                    height: HEIGHT,
                    metres,
                },
            },
            stamp,
        ));
    }
}

unsafe extern "C" fn video_callback(dev: *mut FreenectDevice, data: *mut c_void, ts: u32) {
    // SAFETY: as in `depth_callback`; the RGB mode's buffer is 640 x 480 x 3 bytes.
    unsafe {
        let Some(shared) = user_shared(dev) else {
            return;
        };
        if data.is_null() {
            return;
        }
        let bytes = std::slice::from_raw_parts(data as *const u8, WIDTH * HEIGHT * 3);
        let stamp = shared.frame_arrived(ts);
        shared.push(KinectFrame::Rgb(
            RgbFrame {
                t: stamp.host_s,
                image: RgbImage {
                    width: WIDTH,
                    height: HEIGHT,
                    data: bytes.to_vec(),
                },
            },
            stamp,
        ));
    }
}

/// The `Shared` behind a device's user pointer.
///
/// # Safety
/// Only for devices opened by [`Kinect::open`], while that `Kinect` lives.
unsafe fn user_shared<'a>(dev: *mut FreenectDevice) -> Option<&'a Shared> {
    let api = CALLBACK_API.with(|a| a.get())?;
    // SAFETY: see the function's contract; `api` points into an `Arc<Api>` kept by the Kinect.
    unsafe {
        let p = ((*api).get_user)(dev) as *const Shared;
        p.as_ref()
    }
}

thread_local! {
    /// The API of the Kinect whose event thread this is (callbacks run on that thread).
    static CALLBACK_API: std::cell::Cell<Option<*const Api>> = const { std::cell::Cell::new(None) };
}

impl Kinect {
    /// Loads libfreenect (`library`, or [`DEFAULT_LIBRARY`]), opens device `index` and sets its
    /// modes. Streams start with [`Kinect::start`].
    ///
    /// Under fakenect, `FAKENECT_PATH` must be set before the first frame is processed (fakenect
    /// reads it in its first `freenect_process_events` and exits the process if it is unset).
    pub fn open(
        library: Option<&Path>,
        index: u32,
        options: KinectOptions,
    ) -> Result<Kinect, KinectError> {
        let lib_path = library.map_or_else(|| PathBuf::from(DEFAULT_LIBRARY), Path::to_path_buf);
        // SAFETY: loading runs the library's initialisers; libfreenect's are plain.
        let lib = unsafe { Library::new(&lib_path) }.map_err(|e| KinectError::LibraryNotFound {
            library: lib_path.clone(),
            message: e.to_string(),
        })?;
        // SAFETY: the symbols are libfreenect's, with the signatures of its header.
        let api = unsafe { Api::load(&lib) }.map_err(|symbol| KinectError::MissingSymbol {
            library: lib_path.clone(),
            symbol,
        })?;
        let api = Arc::new(api);
        let mut ctx: *mut FreenectContext = std::ptr::null_mut();
        // SAFETY: out-pointer to a local; no USB context of our own.
        let code = unsafe { (api.init)(&mut ctx, std::ptr::null_mut()) };
        if code < 0 || ctx.is_null() {
            return Err(KinectError::InitFailed { code });
        }
        // From here on, `Kinect`'s Drop cleans up; build it before anything else can fail.
        let shared = Arc::new(Shared {
            epoch: Instant::now(),
            depth_mode: options.depth.unwrap_or_default(),
            depth_table: DepthTable::new(),
            capacity: options.capacity.max(1),
            queue: Mutex::new(VecDeque::new()),
            ready: Condvar::new(),
            dropped: AtomicU64::new(0),
            last_frame_s: AtomicU64::new(0f64.to_bits()),
            last_device_ts: AtomicU64::new(0),
            tilt_deg: AtomicU64::new(f64::NAN.to_bits()),
            gone: Mutex::new(None),
            stop: AtomicBool::new(false),
        });
        let mut kinect = Kinect {
            api,
            ctx,
            dev: std::ptr::null_mut(),
            shared,
            options,
            depth_on: false,
            rgb_on: false,
            thread: None,
            _library: lib,
        };
        let api = Arc::clone(&kinect.api);
        // SAFETY: ctx is a live context.
        unsafe { (api.set_log_level)(ctx, ffi::FREENECT_LOG_ERROR) };
        // SAFETY: ctx is a live context.
        let found = unsafe { (api.num_devices)(ctx) }.max(0) as u32;
        if index >= found {
            return Err(KinectError::NoDevice { index, found });
        }
        let c_index = i32::try_from(index).map_err(|_| KinectError::NoDevice { index, found })?;
        let mut dev: *mut FreenectDevice = std::ptr::null_mut();
        // SAFETY: out-pointer to a local.
        let code = unsafe { (api.open_device)(ctx, &mut dev, c_index) };
        if code < 0 || dev.is_null() {
            return Err(KinectError::OpenFailed { index, code });
        }
        kinect.dev = dev;
        // SAFETY: dev is open; `shared` outlives the device (closed in Drop before it is freed).
        unsafe {
            (api.set_user)(dev, Arc::as_ptr(&kinect.shared) as *mut c_void);
        }
        if let Some(mode) = kinect.options.depth {
            let (format, name) = match mode {
                DepthMode::Raw11Bit => (ffi::FREENECT_DEPTH_11BIT, "depth 640x480 11-bit"),
                DepthMode::RegisteredMm => {
                    (ffi::FREENECT_DEPTH_REGISTERED, "depth 640x480 registered")
                }
            };
            // SAFETY: plain calls on the open device.
            unsafe {
                let m = (api.find_depth_mode)(ffi::FREENECT_RESOLUTION_MEDIUM, format);
                check_mode(&m, WIDTH * HEIGHT * 2, name)?;
                if (api.set_depth_mode)(dev, m) < 0 {
                    return Err(KinectError::ModeUnsupported { mode: name });
                }
                (api.set_depth_callback)(dev, Some(depth_callback));
            }
        }
        if kinect.options.rgb {
            let name = "video RGB 640x480";
            // SAFETY: plain calls on the open device.
            unsafe {
                let m =
                    (api.find_video_mode)(ffi::FREENECT_RESOLUTION_MEDIUM, ffi::FREENECT_VIDEO_RGB);
                check_mode(&m, WIDTH * HEIGHT * 3, name)?;
                if (api.set_video_mode)(dev, m) < 0 {
                    return Err(KinectError::ModeUnsupported { mode: name });
                }
                (api.set_video_callback)(dev, Some(video_callback));
            }
        }
        Ok(kinect)
    }

    /// Starts the streams chosen in the options, then the event thread (so no frame is processed
    /// before every stream runs). Calling it again restarts stopped streams.
    pub fn start(&mut self) -> Result<(), KinectError> {
        let api = Arc::clone(&self.api);
        if self.options.depth.is_some() && !self.depth_on {
            // SAFETY: the device is open.
            let code = unsafe { (api.start_depth)(self.dev) };
            if code < 0 {
                return Err(KinectError::StartFailed {
                    stream: "depth",
                    code,
                });
            }
            self.depth_on = true;
        }
        if self.options.rgb && !self.rgb_on {
            // SAFETY: the device is open.
            let code = unsafe { (api.start_video)(self.dev) };
            if code < 0 {
                return Err(KinectError::StartFailed {
                    stream: "video",
                    code,
                });
            }
            self.rgb_on = true;
        }
        // The stall clock starts now.
        let now = self.shared.now_s();
        self.shared
            .last_frame_s
            .store(now.to_bits(), Ordering::Relaxed);
        if self.thread.is_none() {
            let shared = Arc::clone(&self.shared);
            let api = Arc::clone(&self.api);
            let ctx = ContextPtr(self.ctx);
            let dev = DevicePtr(self.dev);
            let accel_period = self.options.accel_period;
            let handle = std::thread::Builder::new()
                .name("kinect-events".into())
                .spawn(move || event_loop(api, ctx, dev, shared, accel_period))
                .map_err(KinectError::Thread)?;
            self.thread = Some(handle);
        }
        Ok(())
    }

    /// Stops the depth and RGB streams (the event thread keeps running until drop).
    pub fn stop(&mut self) {
        // SAFETY: the device is open.
        unsafe {
            if self.depth_on {
                (self.api.stop_depth)(self.dev);
                self.depth_on = false;
            }
            if self.rgb_on {
                (self.api.stop_video)(self.dev);
                self.rgb_on = false;
            }
        }
    }

    /// The next frame, waiting up to `timeout`. Queued frames come first; then
    /// [`KinectError::DeviceGone`] once the event loop has failed (under fakenect: the dump
    /// ended), [`KinectError::Stalled`] when a started stream has had no depth or RGB frame for
    /// longer than [`KinectOptions::stall_after`], else [`KinectError::Timeout`].
    pub fn next_frame(&self, timeout: Duration) -> Result<KinectFrame, KinectError> {
        let deadline = Instant::now() + timeout;
        let mut q = lock(&self.shared.queue);
        loop {
            if let Some(f) = q.pop_front() {
                return Ok(f);
            }
            if let Some(code) = *lock(&self.shared.gone) {
                return Err(KinectError::DeviceGone { code });
            }
            if self.depth_on || self.rgb_on {
                let last = f64::from_bits(self.shared.last_frame_s.load(Ordering::Relaxed));
                let since_s = self.shared.now_s() - last;
                if since_s > self.options.stall_after.as_secs_f64() {
                    return Err(KinectError::Stalled { since_s });
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(KinectError::Timeout {
                    waited_s: timeout.as_secs_f64(),
                });
            }
            // Wake at least every 20 ms to check the stall rule.
            let wait = (deadline - now).min(Duration::from_millis(20));
            q = self
                .shared
                .ready
                .wait_timeout(q, wait)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// Frames dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// The tilt motor's angle in degrees (`freenect_get_tilt_degs`) at the last accelerometer
    /// poll, or `None` before the first.
    pub fn tilt_degs(&self) -> Option<f64> {
        let t = f64::from_bits(self.shared.tilt_deg.load(Ordering::Relaxed));
        (!t.is_nan()).then_some(t)
    }

    /// Seconds since [`Kinect::open`] on the host's monotonic clock (the time base of stamps).
    pub fn now_s(&self) -> f64 {
        self.shared.now_s()
    }
}

fn check_mode(m: &FreenectFrameMode, bytes: usize, mode: &'static str) -> Result<(), KinectError> {
    let ok = m.is_valid != 0
        && m.width as usize == WIDTH
        && m.height as usize == HEIGHT
        && m.bytes as usize == bytes;
    if ok {
        Ok(())
    } else {
        Err(KinectError::ModeUnsupported { mode })
    }
}

fn event_loop(
    api: Arc<Api>,
    ctx: ContextPtr,
    dev: DevicePtr,
    shared: Arc<Shared>,
    accel_period: Option<Duration>,
) {
    CALLBACK_API.with(|a| a.set(Some(Arc::as_ptr(&api))));
    let mut next_accel = Instant::now();
    while !shared.stop.load(Ordering::Relaxed) {
        let mut tv = ffi::Timeval {
            tv_sec: 0,
            tv_usec: 100_000,
        };
        // SAFETY: ctx is live until the Kinect is dropped, which joins this thread first.
        let code = unsafe { (api.process_events_timeout)(ctx.0, &mut tv) };
        if code < 0 {
            *lock(&shared.gone) = Some(code);
            shared.ready.notify_all();
            break;
        }
        if let Some(period) = accel_period {
            if Instant::now() >= next_accel {
                next_accel += period;
                // SAFETY: dev is open; the state pointer is libfreenect's own.
                unsafe {
                    if (api.update_tilt_state)(dev.0) >= 0 {
                        let state = (api.get_tilt_state)(dev.0);
                        if !state.is_null() {
                            let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
                            (api.get_mks_accel)(state, &mut x, &mut y, &mut z);
                            let tilt = (api.get_tilt_degs)(state);
                            shared.tilt_deg.store(tilt.to_bits(), Ordering::Relaxed);
                            let host_s = shared.now_s();
                            let device = shared.last_device_ts.load(Ordering::Relaxed) as u32;
                            shared.push(KinectFrame::Accel(
                                AccelSample {
                                    t: host_s,
                                    specific_force: mks_to_camera(x, y, z),
                                },
                                Stamp { device, host_s },
                            ));
                        }
                    }
                }
            }
        }
    }
    CALLBACK_API.with(|a| a.set(None));
}

impl Drop for Kinect {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if !self.dev.is_null() {
            self.stop();
            // SAFETY: the device is open and no thread uses it any more.
            unsafe { (self.api.close_device)(self.dev) };
            self.dev = std::ptr::null_mut();
        }
        if !self.ctx.is_null() {
            // SAFETY: the context is live and unused.
            unsafe { (self.api.shutdown)(self.ctx) };
            self.ctx = std::ptr::null_mut();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accel_axes_round_trip_and_level_camera() {
        let level = mks_to_camera(0.0, 9.81, 0.0);
        assert_eq!(level, Vector3::new(0.0, -9.81, 0.0));
        let f = Vector3::new(0.3, -9.7, 1.1);
        let (x, y, z) = camera_to_mks(&f);
        assert_eq!(mks_to_camera(x, y, z), f);
    }

    #[test]
    fn missing_library_is_library_not_found() {
        let e = Kinect::open(
            Some(Path::new("/nonexistent/libfreenect.so")),
            0,
            KinectOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, KinectError::LibraryNotFound { .. }), "{e}");
    }
}
