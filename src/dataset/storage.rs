//! Where a [`super::DatasetWriter`]'s bytes go: the file system, or, in the fault soak, a disk
//! that fills up ([`crate::sim::inject::DiskGate`]). The writer only ever creates files and
//! writes to them through this seam, so that a failing write can be injected and its retry
//! tested.

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

/// Creates files for writing.
pub trait Storage: Send {
    /// Creates `path` (truncating it) and returns a writer to it.
    fn create(&self, path: &Path) -> io::Result<Box<dyn Write + Send>>;
}

/// The file system.
#[derive(Debug, Clone, Copy, Default)]
pub struct FileSystem;

impl Storage for FileSystem {
    fn create(&self, path: &Path) -> io::Result<Box<dyn Write + Send>> {
        Ok(Box::new(File::create(path)?))
    }
}
