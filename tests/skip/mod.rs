//! A test that cannot run here says so. [`skip`] prints the reason and, when `.ci/run` asks for
//! it (`ROLLATOR_SKIPPED` names a file), appends the test's name and the reason to that file: the
//! run's summary then counts the test as skipped, not passed, and CI fails on a skip it should
//! not have.

use std::io::Write;

/// Records that the calling test cannot run, and why; the caller then returns.
pub fn skip(reason: &str) {
    // The test harness names each test's thread after the test.
    let thread = std::thread::current();
    let name = thread.name().unwrap_or("a test on an unnamed thread");
    eprintln!("SKIPPED {name}: {reason}");
    if let Some(path) = std::env::var_os("ROLLATOR_SKIPPED") {
        let line = format!("{name}: {reason}\n");
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| f.write_all(line.as_bytes()));
        if let Err(e) = written {
            panic!(
                "{name} cannot run ({reason}) and cannot say so in {}: {e}",
                std::path::Path::new(&path).display()
            );
        }
    }
}
