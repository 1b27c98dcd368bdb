//! The host driver and a simulated board talking the protocol over a real pseudo-terminal.
#![cfg(unix)]

use rollator::hw::board::{Board, BoardError, BoardEvent};
use rollator::hw::protocol::ERROR_WATCHDOG_RELEASE;
use rollator::hw::sim_board::{board_on_pty, pty_pair, stop, PollReader};
use rollator::sensors::BrakeCommand;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

fn link() -> (
    Board,
    std::sync::Arc<rollator::hw::sim_board::SimBoardState>,
) {
    board_on_pty(10).expect("a pseudo-terminal")
}

/// Sends the brake duties every 20 ms (reading the reports between) for `how_long`.
fn command_for(host: &mut Board, how_long: Duration, left: f64, right: f64) {
    let start = Instant::now();
    while start.elapsed() < how_long {
        host.send_brakes(&BrakeCommand {
            t: 0.0,
            left,
            right,
        })
        .unwrap();
        let _ = host.poll(Duration::from_millis(20)).unwrap();
    }
}

#[test]
fn commands_reach_the_brakes_and_reports_come_back_every_10_ms() {
    let (mut host, board) = link();
    board.left_count.store(1234, Ordering::Relaxed);
    board.right_count.store(-77, Ordering::Relaxed);
    let start = Instant::now();
    let mut reports = Vec::new();
    while start.elapsed() < Duration::from_millis(300) {
        host.send_brakes(&BrakeCommand {
            t: 0.0,
            left: 0.5,
            right: 1.0,
        })
        .unwrap();
        if let Some(BoardEvent::Encoders {
            reading,
            board_time_us,
        }) = host.poll(Duration::from_millis(20)).unwrap()
        {
            reports.push((reading, board_time_us));
        }
    }
    assert!(reports.len() >= 10, "{} reports in 0.3 s", reports.len());
    let (r, _) = reports.last().unwrap();
    assert_eq!((r.left, r.right), (1234, -77));
    // Board time advances about 10 ms per report.
    let dt: Vec<u32> = reports.windows(2).map(|w| w[1].1 - w[0].1).collect();
    let median = {
        let mut d = dt.clone();
        d.sort();
        d[d.len() / 2]
    };
    assert!(
        (8_000..=20_000).contains(&median),
        "{median} us between reports"
    );
    assert_eq!(board.pwm(), (128, 255));
    assert_eq!(host.counts().rejected(), 0);
    stop(&board);
}

#[test]
fn a_cut_link_releases_the_brakes_on_both_sides_150_ms_after_the_last_command() {
    let (mut host, board) = link();
    // Braking hard, commands every 20 ms.
    command_for(&mut host, Duration::from_millis(200), 1.0, 1.0);
    assert_eq!(board.pwm(), (255, 255));
    // The cable is pulled. The board heard its last command at most 20 ms before (the loop above
    // sends one every 20 ms), so its 150 ms watchdog fires at most 150 ms after the cut.
    board.link_cut.store(true, Ordering::Relaxed);
    let cut = Instant::now();
    let mut board_released = None;
    let mut host_lost = None;
    while cut.elapsed() < Duration::from_millis(400) {
        let _ = host.send_brakes(&BrakeCommand {
            t: 0.0,
            left: 1.0,
            right: 1.0,
        });
        match host.poll(Duration::from_millis(5)) {
            Err(BoardError::LinkLost { .. }) => {
                host_lost.get_or_insert(cut.elapsed());
            }
            Err(e) => panic!("{e}"),
            Ok(_) => {}
        }
        if board.pwm() == (0, 0) {
            board_released.get_or_insert(cut.elapsed());
        }
    }
    let board_released = board_released.expect("the board never released its brakes");
    let host_lost = host_lost.expect("the host never reported the lost link");
    // The bound is 150 ms; the test allows 40 ms on top for the loops' granularity (2 ms board,
    // 5 ms host) and for a loaded test machine's scheduling, and says so when it uses them.
    let slack = Duration::from_millis(40);
    let bound = Duration::from_millis(150);
    assert!(
        board_released <= bound + slack,
        "board released after {board_released:?}"
    );
    assert!(
        host_lost <= bound + slack,
        "host noticed after {host_lost:?}"
    );
    for (who, after) in [("board", board_released), ("host", host_lost)] {
        if after > bound {
            eprintln!("{who} released {after:?} after the cut: within the slack, over 150 ms");
        }
    }
    assert!(
        host_lost >= Duration::from_millis(140),
        "host gave up too early: {host_lost:?}"
    );
    assert_eq!(board.watchdog_releases.load(Ordering::Relaxed), 1);
    // The link comes back: reports flow again, the board hears commands again.
    board.link_cut.store(false, Ordering::Relaxed);
    // (The board's watchdog error went out while the cable was pulled, so it is lost: the host
    // knows of the release from its own link check above, not from the board.)
    let back = Instant::now();
    let mut recovered = false;
    while back.elapsed() < Duration::from_millis(300) {
        host.send_brakes(&BrakeCommand {
            t: 0.0,
            left: 0.2,
            right: 0.0,
        })
        .unwrap();
        if let Ok(Some(BoardEvent::Encoders { .. })) = host.poll(Duration::from_millis(10)) {
            recovered = true;
        }
    }
    assert!(recovered, "no report after the link came back");
    assert_eq!(board.pwm(), (51, 0), "the board hears commands again");
    stop(&board);
}

/// A host that stops commanding (hung, not unplugged) is released by the board's watchdog, and
/// the board tells it so: the error reaches the host over the intact link.
#[test]
fn a_silent_host_is_released_by_the_board_and_told_so() {
    let (mut host, board) = link();
    command_for(&mut host, Duration::from_millis(100), 1.0, 0.5);
    assert_eq!(board.pwm(), (255, 128));
    let quiet = Instant::now();
    let mut told = None;
    while quiet.elapsed() < Duration::from_millis(400) && told.is_none() {
        if let Ok(Some(BoardEvent::Error { code })) = host.poll(Duration::from_millis(10)) {
            told = Some((code, quiet.elapsed()));
        }
    }
    let (code, after) = told.expect("the board never reported its watchdog release");
    assert_eq!(code, ERROR_WATCHDOG_RELEASE);
    assert_eq!(board.pwm(), (0, 0), "released");
    assert_eq!(board.watchdog_releases.load(Ordering::Relaxed), 1);
    assert!(
        after >= Duration::from_millis(130),
        "released too early, {after:?} after the last command"
    );
    stop(&board);
}

#[test]
fn garbage_on_the_line_is_counted_and_never_taken_for_a_report() {
    use std::io::Write;
    let (master, slave) = pty_pair(0).unwrap();
    let mut board_side = slave.try_clone().unwrap();
    let host_write = master.try_clone().unwrap();
    let mut host = Board::new(
        PollReader {
            file: master,
            timeout_ms: 10,
        },
        host_write,
    );
    // Noise with zero bytes in it (frame ends), then one valid report.
    let mut noise: Vec<u8> = (0..2000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    noise.push(0);
    board_side.write_all(&noise).unwrap();
    let report = rollator::hw::protocol::encode(
        &rollator::hw::protocol::Message::EncoderReport {
            board_time_us: 5,
            left: 7,
            right: 8,
        },
        1,
    );
    board_side.write_all(&report).unwrap();
    board_side.flush().unwrap();
    let start = Instant::now();
    let mut events = Vec::new();
    while start.elapsed() < Duration::from_millis(120) {
        if let Ok(Some(e)) = host.poll(Duration::from_millis(10)) {
            events.push(e);
        }
    }
    let reports: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            BoardEvent::Encoders { reading, .. } => Some((reading.left, reading.right)),
            _ => None,
        })
        .collect();
    assert_eq!(reports, vec![(7, 8)], "{events:?}");
    assert!(host.counts().rejected() > 0, "{:?}", host.counts());
}
