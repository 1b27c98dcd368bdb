//! Errors of reading and writing recorded datasets: each names the file and, where there is one, the line.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{}: {message}", file.display())]
    File { file: PathBuf, message: String },
    #[error("{}:{line}: {message}", file.display())]
    Line {
        file: PathBuf,
        line: usize,
        message: String,
    },
    /// A writer refused a sample whose timestamp is not later than the stream's previous one.
    #[error("{}: timestamp {t} does not increase (previous {previous})", file.display())]
    NotIncreasing {
        file: PathBuf,
        t: f64,
        previous: f64,
    },
    /// A writer refused a sample with a NaN or out-of-range value.
    #[error("{}: sample at t = {t}: {message}", file.display())]
    BadSample {
        file: PathBuf,
        t: f64,
        message: String,
    },
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
}

impl DatasetError {
    pub fn file(file: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        DatasetError::File {
            file: file.into(),
            message: message.into(),
        }
    }
    pub fn line(file: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        DatasetError::Line {
            file: file.into(),
            line,
            message: message.into(),
        }
    }
}
