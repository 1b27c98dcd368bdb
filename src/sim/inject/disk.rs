//! A disk that fills up: storage for a [`crate::dataset::DatasetWriter`] whose file creations and
//! writes fail with "no space left on device" while the gate says full, as a recorder's disk does
//! when it fills and is then cleared.

use crate::dataset::Storage;
use std::fs::File;
use std::io::{self, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Whether the disk is full; clones share it (the injector sets it, the writer's storage reads it).
#[derive(Debug, Clone, Default)]
pub struct DiskGate {
    full: Arc<AtomicBool>,
}

impl DiskGate {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn set_full(&self, full: bool) {
        self.full.store(full, Ordering::SeqCst);
    }

    pub fn is_full(&self) -> bool {
        self.full.load(Ordering::SeqCst)
    }

    /// Storage on this disk.
    pub fn storage(&self) -> Box<dyn Storage> {
        Box::new(GatedStorage { gate: self.clone() })
    }

    fn check(&self) -> io::Result<()> {
        if self.is_full() {
            Err(io::Error::new(
                io::ErrorKind::StorageFull,
                "no space left on device (injected)",
            ))
        } else {
            Ok(())
        }
    }
}

struct GatedStorage {
    gate: DiskGate,
}

impl Storage for GatedStorage {
    fn create(&self, path: &Path) -> io::Result<Box<dyn Write + Send>> {
        self.gate.check()?;
        Ok(Box::new(GatedFile {
            file: File::create(path)?,
            gate: self.gate.clone(),
        }))
    }
}

struct GatedFile {
    file: File,
    gate: DiskGate,
}

impl Write for GatedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.gate.check()?;
        self.file.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.gate.check()?;
        self.file.flush()
    }
}
