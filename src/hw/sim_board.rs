//! A simulated board on the far end of a byte stream: the firmware's behaviour in Rust, for tests
//! over a pseudo-terminal. It sends an encoder report every 10 ms, applies newer valid brake
//! commands, and releases both brakes (sending `Error{1}` once) when no valid command came for
//! 150 ms, exactly as docs/PROTOCOL.md specifies for the firmware.

use super::protocol::{self, FrameDecoder, Message};
use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU16, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Shared state of a running simulated board.
#[derive(Debug, Default)]
pub struct SimBoardState {
    /// Brake PWM, left << 8 | right.
    pwm: AtomicU16,
    pub left_count: AtomicI32,
    pub right_count: AtomicI32,
    /// Cuts the link both ways (a cable pulled): the board keeps running its watchdog.
    pub link_cut: AtomicBool,
    stop: AtomicBool,
    pub watchdog_releases: AtomicI32,
}

impl SimBoardState {
    /// The brake PWM outputs (left, right), 0..=255.
    pub fn pwm(&self) -> (u8, u8) {
        let v = self.pwm.load(Ordering::Relaxed);
        ((v >> 8) as u8, v as u8)
    }
}

/// Runs the board on `port` (reads must time out or return 0 when idle) until stopped.
pub fn spawn(
    mut reader: impl Read + Send + 'static,
    mut writer: impl Write + Send + 'static,
) -> (Arc<SimBoardState>, std::thread::JoinHandle<()>) {
    let state = Arc::new(SimBoardState::default());
    let s = state.clone();
    let handle = std::thread::spawn(move || {
        let start = Instant::now();
        let mut decoder = FrameDecoder::new();
        let mut last_command = Instant::now();
        let mut released_by_watchdog = false;
        let mut next_report = Instant::now();
        let mut seq: u16 = 0;
        let mut buf = [0u8; 128];
        while !s.stop.load(Ordering::Relaxed) {
            let cut = s.link_cut.load(Ordering::Relaxed);
            let n = match reader.read(&mut buf) {
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) =>
                {
                    0
                }
                Err(_) => break,
            };
            if !cut {
                for frame in decoder.push(&buf[..n]) {
                    if let Ok((
                        _,
                        Message::BrakeCommand {
                            left_pwm,
                            right_pwm,
                        },
                    )) = frame
                    {
                        s.pwm.store(
                            ((left_pwm as u16) << 8) | right_pwm as u16,
                            Ordering::Relaxed,
                        );
                        last_command = Instant::now();
                        released_by_watchdog = false;
                    }
                }
            }
            let mut out = Vec::new();
            if last_command.elapsed().as_secs_f64() > protocol::WATCHDOG_TIMEOUT_S
                && !released_by_watchdog
            {
                s.pwm.store(0, Ordering::Relaxed);
                released_by_watchdog = true;
                s.watchdog_releases.fetch_add(1, Ordering::Relaxed);
                seq = seq.wrapping_add(1);
                out.extend(protocol::encode(
                    &Message::Error {
                        code: protocol::ERROR_WATCHDOG_RELEASE,
                    },
                    seq,
                ));
                // The board starts over: a restarted host counts from the beginning again.
                decoder.sequence_mut().reset();
            }
            if Instant::now() >= next_report {
                next_report += Duration::from_millis(10);
                seq = seq.wrapping_add(1);
                out.extend(protocol::encode(
                    &Message::EncoderReport {
                        board_time_us: start.elapsed().as_micros() as u32,
                        left: s.left_count.load(Ordering::Relaxed),
                        right: s.right_count.load(Ordering::Relaxed),
                    },
                    seq,
                ));
            }
            if !cut
                && !out.is_empty()
                && writer.write_all(&out).and_then(|_| writer.flush()).is_err()
            {
                break;
            }
        }
    });
    (state, handle)
}

/// Stops a simulated board's thread.
pub fn stop(state: &SimBoardState) {
    state.stop.store(true, Ordering::Relaxed);
}

/// A reader that waits at most `timeout_ms` for data, then returns `Ok(0)`: so a reader thread
/// can notice it was asked to stop. Unix only (poll(2)).
#[cfg(unix)]
pub struct PollReader {
    pub file: std::fs::File,
    pub timeout_ms: i32,
}

#[cfg(unix)]
impl Read for PollReader {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        use std::os::fd::AsRawFd;
        let mut p = libc::pollfd {
            fd: self.file.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd for the duration of the call.
        let r = unsafe { libc::poll(&mut p, 1, self.timeout_ms) };
        if r < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if r == 0 {
            return Ok(0);
        }
        if p.revents & (libc::POLLHUP | libc::POLLERR) != 0 && p.revents & libc::POLLIN == 0 {
            return Err(std::io::Error::new(
                ErrorKind::BrokenPipe,
                "the other end closed",
            ));
        }
        self.file.read(buf)
    }
}

/// A pseudo-terminal pair in raw mode: (master, slave). Unix only.
#[cfg(unix)]
pub fn pty_pair(timeout_ds: u8) -> std::io::Result<(std::fs::File, std::fs::File)> {
    use std::os::fd::FromRawFd;
    let (mut master, mut slave) = (0, 0);
    // SAFETY: openpty writes two descriptors we then own; termios is set on each before use.
    unsafe {
        if libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        ) != 0
        {
            return Err(std::io::Error::last_os_error());
        }
        for fd in [master, slave] {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(fd, &mut t) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::cfmakeraw(&mut t);
            t.c_cc[libc::VMIN] = 0;
            t.c_cc[libc::VTIME] = timeout_ds;
            if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
        Ok((
            std::fs::File::from_raw_fd(master),
            std::fs::File::from_raw_fd(slave),
        ))
    }
}

/// The device path of a pty's end (`/dev/pts/N`), for opening it by name like a serial port.
#[cfg(target_os = "linux")]
pub fn pty_path(end: &std::fs::File) -> std::io::Result<std::path::PathBuf> {
    use std::os::fd::AsRawFd;
    std::fs::read_link(format!("/proc/self/fd/{}", end.as_raw_fd()))
}

/// A host [`Board`](super::board::Board) linked to a simulated board over a fresh pty: what the
/// deploy loop sees of a real board on a serial port. The host's reader waits at most
/// `host_timeout_ms` at a time. The simulated board runs until [`stop`]ped.
#[cfg(unix)]
pub fn board_on_pty(
    host_timeout_ms: i32,
) -> std::io::Result<(super::board::Board, Arc<SimBoardState>)> {
    let (master, slave) = pty_pair(0)?;
    let state = spawn_on(slave)?;
    let host_writer = master.try_clone()?;
    let host = super::board::Board::new(
        PollReader {
            file: master,
            timeout_ms: host_timeout_ms,
        },
        host_writer,
    );
    Ok((host, state))
}

/// A simulated board behind a pty device path (`/dev/pts/N`), to be opened by name like a serial
/// port. The returned file is the path's end, held open so that the device stays there until the
/// opener has it; drop it then.
#[cfg(target_os = "linux")]
pub fn board_at_path() -> std::io::Result<(Arc<SimBoardState>, std::path::PathBuf, std::fs::File)> {
    let (master, slave) = pty_pair(0)?;
    let path = pty_path(&slave)?;
    Ok((spawn_on(master)?, path, slave))
}

/// A simulated board on its end of a pty, reading in 2 ms waits.
#[cfg(unix)]
fn spawn_on(end: std::fs::File) -> std::io::Result<Arc<SimBoardState>> {
    let writer = end.try_clone()?;
    let reader = PollReader {
        file: end,
        timeout_ms: 2,
    };
    Ok(spawn(reader, writer).0)
}
