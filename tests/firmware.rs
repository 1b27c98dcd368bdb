//! Builds the board firmware (firmware/) with avr-gcc into a temporary directory, so the tree
//! keeps no build products, and checks it fits the ATmega328P: 32 KB of flash (less the
//! bootloader is the user's concern), 2 KB of RAM.

mod skip;

use std::path::Path;
use std::process::Command;

fn on_path(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// text, data and bss of an ELF as `avr-size` (Berkeley format) reports them.
fn avr_size(elf: &Path) -> (u64, u64, u64) {
    let out = Command::new("avr-size")
        .arg(elf)
        .output()
        .expect("avr-size runs");
    assert!(out.status.success(), "avr-size failed: {out:?}");
    let text = String::from_utf8(out.stdout).expect("avr-size prints text");
    let numbers: Vec<u64> = text
        .lines()
        .nth(1)
        .expect("avr-size prints a line per file")
        .split_whitespace()
        .take(3)
        .map(|n| n.parse().expect("avr-size prints numbers"))
        .collect();
    (numbers[0], numbers[1], numbers[2])
}

#[test]
fn firmware_builds_and_fits_the_atmega328p() {
    if !on_path("avr-gcc") || !on_path("avr-size") {
        skip::skip("avr-gcc not installed (apt-get install gcc-avr avr-libc)");
        return;
    }
    let out = tempfile::tempdir().expect("temp dir");
    let firmware = Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware");
    let status = Command::new("make")
        .arg("-C")
        .arg(&firmware)
        .arg(format!("OUT={}", out.path().display()))
        .args(["clean", "all"])
        .status()
        .expect("make runs");
    assert!(status.success(), "make -C firmware failed");
    let hex = out.path().join("rollator-board.hex");
    let hex_text = std::fs::read_to_string(&hex).expect("the .hex exists");
    assert!(hex_text.starts_with(':') && hex_text.trim_end().ends_with(":00000001FF"));
    let (text, data, bss) = avr_size(&out.path().join("rollator-board.elf"));
    println!("firmware: text {text} B, data {data} B, bss {bss} B");
    // Flash holds the code and the initial values of .data.
    assert!(text + data < 32 * 1024, "flash {} B", text + data);
    // RAM holds .data and .bss, and the stack needs some of what is left.
    assert!(data + bss < 2 * 1024 - 256, "RAM {} B", data + bss);
}
