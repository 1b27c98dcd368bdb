//! Helpers the command-line tests share: run the built binary from the crate root.

use std::path::PathBuf;
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn rollator(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rollator"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

/// The command's stdout, after checking it succeeded (its stderr in the failure message).
pub fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}
