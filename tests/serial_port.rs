//! The board driver on a port opened by name through the `serialport` crate (feature `serial`),
//! as `rollator deploy --board /dev/ttyACM0` opens it, with a simulated board on the other end of
//! a pseudo-terminal.
#![cfg(all(feature = "serial", target_os = "linux"))]

use rollator::hw::board::{BoardError, BoardEvent};
use rollator::hw::serial::{open_board, SerialError};
use rollator::hw::sim_board::{board_at_path, stop};
use rollator::sensors::BrakeCommand;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[test]
fn a_board_opened_by_path_takes_commands_reports_counts_and_notices_a_cut_link() {
    let (board, path, slave) = board_at_path().unwrap();
    board.left_count.store(40, Ordering::Relaxed);
    board.right_count.store(-3, Ordering::Relaxed);
    let mut host = open_board(path.to_str().unwrap()).unwrap();
    drop(slave);

    let start = Instant::now();
    let mut last = None;
    while start.elapsed() < Duration::from_millis(200) {
        host.send_brakes(&BrakeCommand {
            t: 0.0,
            left: 1.0,
            right: 0.25,
        })
        .unwrap();
        if let Some(BoardEvent::Encoders { reading, .. }) =
            host.poll(Duration::from_millis(20)).unwrap()
        {
            last = Some(reading);
        }
    }
    let r = last.expect("encoder reports arrived over the port");
    assert_eq!((r.left, r.right), (40, -3));
    assert_eq!(board.pwm(), (255, 64));
    assert_eq!(host.counts().rejected(), 0);

    // Cut the cable: the host says so, the board releases on its own.
    board.link_cut.store(true, Ordering::Relaxed);
    let cut = Instant::now();
    let lost = loop {
        match host.poll(Duration::from_millis(5)) {
            Err(BoardError::LinkLost { since_s }) => break since_s,
            Err(e) => panic!("{e}"),
            Ok(_) => assert!(cut.elapsed() < Duration::from_secs(2), "never noticed"),
        }
    };
    assert!(lost >= 0.15, "lost after {lost} s");
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(board.pwm(), (0, 0));
    stop(&board);
}

#[test]
fn a_missing_port_is_a_clear_error_naming_it() {
    let Err(e) = open_board("/dev/rollator-no-such-port") else {
        panic!("a port that does not exist opened");
    };
    let SerialError::Open { path, .. } = &e;
    assert_eq!(path, "/dev/rollator-no-such-port");
    assert!(e.to_string().contains("/dev/rollator-no-such-port"), "{e}");
}
