//! Runs the board firmware in simavr (through firmware/sim/rollator-sim.c, on simulated time)
//! and talks to it with the Rust codec: encoder reports every 10 ms with the counts of the
//! quadrature edges driven on its pins, a brake command engaging the PWM, replayed and corrupted
//! commands ignored, and the 150 ms watchdog releasing the brakes with an Error{1}.

mod skip;

use rollator::hw::protocol::{encode, FrameDecoder, Message, ERROR_WATCHDOG_RELEASE};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};

const MS: u64 = 1000;

fn works(tool: &str, arg: &str) -> bool {
    Command::new(tool)
        .arg(arg)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn skip_reason() -> Option<&'static str> {
    if !works("avr-gcc", "--version") {
        return Some("avr-gcc not installed (apt-get install gcc-avr avr-libc)");
    }
    if !works("cc", "--version") {
        return Some("no host C compiler for the simavr harness");
    }
    if !Path::new("/usr/include/simavr/sim_avr.h").exists()
        || !Path::new("/usr/include/libelf.h").exists()
    {
        return Some("simavr library missing (apt-get install libsimavr-dev libelf-dev)");
    }
    None
}

fn uart(script: &mut String, t_us: u64, bytes: &[u8]) {
    write!(script, "{t_us} uart").unwrap();
    for b in bytes {
        write!(script, " {b:02x}").unwrap();
    }
    script.push('\n');
}

fn pin(script: &mut String, t_us: u64, bit: u8, level: u8) {
    writeln!(script, "{t_us} pin D {bit} {level}").unwrap();
}

/// Quadrature cycles on one encoder, one edge per millisecond from `t_us`; channel A on `a`,
/// B on `b`, starting from both high. Forward, B leads A (states 11, 10, 00, 01); backward, A
/// leads.
fn quadrature(script: &mut String, t_us: u64, a: u8, b: u8, cycles: u64, forward: bool) -> u64 {
    let (first, second) = if forward { (b, a) } else { (a, b) };
    let mut t = t_us;
    for _ in 0..cycles {
        for (bit, level) in [(first, 0), (second, 0), (first, 1), (second, 1)] {
            pin(script, t, bit, level);
            t += MS;
        }
    }
    t
}

#[derive(Debug)]
struct Received {
    /// Simulated time at the frame's terminating 0x00, µs.
    t_us: u64,
    message: Message,
}

#[test]
fn firmware_in_simavr_speaks_the_protocol() {
    if let Some(reason) = skip_reason() {
        skip::skip(reason);
        return;
    }
    let out = tempfile::tempdir().expect("temp dir");
    let firmware = Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware");
    let status = Command::new("make")
        .arg("-C")
        .arg(&firmware)
        .arg(format!("OUT={}", out.path().display()))
        .arg("sim")
        .status()
        .expect("make runs");
    assert!(status.success(), "make -C firmware sim failed");

    let mut script = String::new();
    // The encoder inputs idle high on their pull-ups; 10 cycles forward on the left (pins 2 and
    // 4), then 3 backward on the right (pins 3 and 5).
    let t = quadrature(&mut script, 20 * MS, 2, 4, 10, true);
    quadrature(&mut script, t, 3, 5, 3, false);
    // Brake commands every 20 ms from 200 ms to 400 ms.
    let engaged = Message::BrakeCommand {
        left_pwm: 200,
        right_pwm: 50,
    };
    let mut seq = 0u16;
    uart(&mut script, 199 * MS, &[0]);
    for i in 0..=10 {
        seq += 1;
        uart(&mut script, (200 + 20 * i) * MS, &encode(&engaged, seq));
    }
    let last_command_us = 400 * MS;
    // A replay of an old full-brake command and a corrupted one must change nothing.
    let full = Message::BrakeCommand {
        left_pwm: 255,
        right_pwm: 255,
    };
    uart(&mut script, 410 * MS, &encode(&full, 1));
    let mut corrupted = encode(&full, seq + 1);
    corrupted[4] ^= 0x10;
    uart(&mut script, 420 * MS, &corrupted);
    writeln!(script, "{} end", 700 * MS).unwrap();

    let mut child = Command::new(out.path().join("rollator-sim"))
        .arg(out.path().join("rollator-board.elf"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("the harness starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(script.as_bytes())
        .unwrap();
    let output = child.wait_with_output().expect("the harness runs");
    assert!(output.status.success(), "harness failed: {output:?}");
    let text = String::from_utf8(output.stdout).unwrap();

    let mut decoder = FrameDecoder::new();
    let mut received = Vec::new();
    let mut brakes: Vec<(u64, u8, u8)> = Vec::new();
    for line in text.lines() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let Some(t_us) = fields.first().and_then(|f| f.parse::<u64>().ok()) else {
            continue; // simavr's own messages
        };
        match fields.get(1) {
            Some(&"tx") => {
                let byte = u8::from_str_radix(fields[2], 16).unwrap();
                if let Some(result) = decoder.push_byte(byte) {
                    let (_, message) = result.expect("every frame from the board is valid");
                    received.push(Received { t_us, message });
                }
            }
            Some(&"brakes") => {
                let left: u8 = fields[2].parse().unwrap();
                let right: u8 = fields[3].parse().unwrap();
                // The two outputs are set a few cycles apart: one change, not two.
                match brakes.last_mut() {
                    Some(last) if t_us - last.0 < 50 => *last = (last.0, left, right),
                    _ => brakes.push((t_us, left, right)),
                }
            }
            _ => {}
        }
    }
    let counts = decoder.counts();
    assert_eq!(counts.rejected(), 0, "{counts:?}");

    // Reports every 10 ms on the board's clock, arriving every ~10 ms.
    let reports: Vec<(u64, u32, i32, i32)> = received
        .iter()
        .filter_map(|r| match r.message {
            Message::EncoderReport {
                board_time_us,
                left,
                right,
            } => Some((r.t_us, board_time_us, left, right)),
            _ => None,
        })
        .collect();
    assert!(reports.len() >= 68, "{} reports in 700 ms", reports.len());
    for pair in reports.windows(2) {
        let board_dt = pair[1].1.wrapping_sub(pair[0].1);
        assert!(
            (9_900..=10_100).contains(&board_dt),
            "board dt {board_dt} us"
        );
        let arrival_dt = pair[1].0 - pair[0].0;
        assert!(
            (8_000..=12_000).contains(&arrival_dt),
            "arrival dt {arrival_dt} us"
        );
    }
    // Counts: 2 per cycle (A edges), 10 cycles forward left, 3 backward right.
    let last = reports.last().unwrap();
    assert_eq!((last.2, last.3), (20, -6), "final counts");
    let midway = reports
        .iter()
        .find(|r| r.1 > 35_000 && r.1 < 45_000)
        .unwrap();
    assert!(midway.2 > 0 && midway.2 < 20 && midway.3 == 0, "{midway:?}");

    // Watchdog errors: one at boot (no command for 150 ms), one 150 ms after the last command.
    let errors: Vec<u64> = received
        .iter()
        .filter(|r| {
            r.message
                == Message::Error {
                    code: ERROR_WATCHDOG_RELEASE,
                }
        })
        .map(|r| r.t_us)
        .collect();
    assert_eq!(errors.len(), 2, "watchdog errors at {errors:?}");
    assert!((150 * MS..165 * MS).contains(&errors[0]), "{errors:?}");
    let release_due = last_command_us + 150 * MS;
    assert!(
        (release_due..release_due + 15 * MS).contains(&errors[1]),
        "{errors:?}"
    );

    // The brakes: released from boot, engaged by the first command, untouched by the replay and
    // the corrupted frame, released by the watchdog.
    assert_eq!(brakes.first().map(|b| (b.1, b.2)), Some((0, 0)));
    let changes: Vec<(u64, u8, u8)> = brakes[1..].to_vec();
    assert_eq!(changes.len(), 2, "brake changes {changes:?}");
    assert_eq!((changes[0].1, changes[0].2), (200, 50));
    assert!((200 * MS..205 * MS).contains(&changes[0].0), "{changes:?}");
    assert_eq!((changes[1].1, changes[1].2), (0, 0));
    assert!(
        (release_due..release_due + 5 * MS).contains(&changes[1].0),
        "{changes:?}"
    );
}
