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
