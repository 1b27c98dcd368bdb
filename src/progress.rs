//! Progress of a long job, reported without tying the library to a terminal crate: library
//! functions take `&dyn Progress`, the binary adapts it to its progress bars, tests pass
//! [`Silent`].

use std::sync::atomic::{AtomicU64, Ordering};

/// Where a long job reports how far it is. Shared between worker threads, so `Sync`.
pub trait Progress: Sync {
    /// The job has `total` units of work.
    fn set_length(&self, total: u64);
    /// `done` units are finished.
    fn set_position(&self, done: u64);
    /// `n` more units are finished.
    fn inc(&self, n: u64);
}

/// Reports nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn set_length(&self, _total: u64) {}
    fn set_position(&self, _done: u64) {}
    fn inc(&self, _n: u64) {}
}

/// Counts what was reported, for a caller that wants the numbers (and for tests).
#[derive(Debug, Default)]
pub struct Counter {
    total: AtomicU64,
    done: AtomicU64,
}

impl Counter {
    pub fn total(&self) -> u64 {
        self.total.load(Ordering::Relaxed)
    }
    pub fn done(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
    }
}

impl Progress for Counter {
    fn set_length(&self, total: u64) {
        self.total.store(total, Ordering::Relaxed);
    }
    fn set_position(&self, done: u64) {
        self.done.store(done, Ordering::Relaxed);
    }
    fn inc(&self, n: u64) {
        self.done.fetch_add(n, Ordering::Relaxed);
    }
}
