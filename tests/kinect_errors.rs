//! The Kinect driver's failures that need no hardware. Its own process: the real libfreenect and
//! fakenect share a soname and must not be loaded together.
#![cfg(feature = "kinect")]

mod skip;

use rollator::hw::kinect::{Kinect, KinectError, KinectOptions, DEFAULT_LIBRARY};
use std::path::Path;

#[test]
fn missing_library_path_is_library_not_found() {
    let e = Kinect::open(
        Some(Path::new("/nonexistent/libfreenect.so.0")),
        0,
        KinectOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, KinectError::LibraryNotFound { .. }), "{e}");
}

#[test]
fn real_library_without_a_device_is_no_device() {
    let lib = Path::new("/usr/lib/x86_64-linux-gnu/libfreenect.so.0.5");
    if !lib.exists() {
        skip::skip(&format!(
            "{DEFAULT_LIBRARY} missing (apt-get install libfreenect-dev libfreenect-bin)"
        ));
        return;
    }
    match Kinect::open(None, 0, KinectOptions::default()) {
        Err(KinectError::NoDevice { index: 0, found: 0 }) => {}
        // A machine without USB access at all fails earlier, in libusb's init.
        Err(KinectError::InitFailed { code }) => println!("libusb unavailable ({code})"),
        Ok(_) => skip::skip("a Kinect is connected"),
        Err(e) => panic!("{e}"),
    }
    // An index beyond the devices present is NoDevice too.
    match Kinect::open(None, 7, KinectOptions::default()) {
        Err(KinectError::NoDevice { index: 7, .. }) | Err(KinectError::InitFailed { .. }) => {}
        other => panic!("{other:?}"),
    }
}
