use super::*;
use crate::config::LoadedConfig;
use crate::sim::simulator::{Floor, SimSettings, Simulator};
use crate::sim::user::UserProfile;

const WATCHDOG_S: f64 = 0.15;

/// A walk with a fault every 1-2 s and a host that commands both brakes at half after every
/// slice, whatever happens: what the injector itself does, without any loop's fail-safe.
struct Run {
    episodes: Vec<Episode>,
    /// (time, counts) of every encoder report handed on.
    encoders: Vec<(Time, i64, i64)>,
    /// Stamps of every other sample handed on, by kind (depth, accelerometer, ground truth).
    depth: Vec<Time>,
    accel: Vec<Time>,
    truth: Vec<Time>,
    /// Whether the recorder's disk was full, after every slice.
    disk_full: Vec<(Time, bool)>,
    link_losses: Vec<Time>,
    delivered: Delivered,
    bits: u32,
}

fn run(seed: u64, duration_s: f64) -> Run {
    run_kinds(seed, duration_s, FaultKind::ALL.to_vec())
}

fn run_kinds(seed: u64, duration_s: f64, kinds: Vec<FaultKind>) -> Run {
    let loaded = LoadedConfig::builtin();
    let mut settings = SimSettings::new(
        "obstacle-course",
        Floor::Dusty,
        UserProfile::impaired(),
        seed,
        duration_s,
    );
    settings.render_rgb = false;
    settings.depth_decimation = 8;
    let sim = Simulator::new(settings, &loaded.calibration).unwrap();
    let bits = loaded.calibration.encoders.counter_bits;
    let mut s = InjectorSettings::new(seed, bits, WATCHDOG_S);
    s.gap_s = (1.0, 2.0);
    s.wait_for_braking_s = 0.0;
    s.kinds = kinds;
    let disk = DiskGate::new();
    let mut io = Injector::new(SimSource::new(sim), s).with_disk(disk.clone());
    let mut out = Run {
        episodes: Vec::new(),
        encoders: Vec::new(),
        depth: Vec::new(),
        accel: Vec::new(),
        truth: Vec::new(),
        disk_full: Vec::new(),
        link_losses: Vec::new(),
        delivered: Delivered::default(),
        bits,
    };
    while !io.finished() {
        match io.next_sample(0.05) {
            Ok(Some(Sample::Encoder(r))) => out.encoders.push((r.t, r.left, r.right)),
            Ok(Some(Sample::Depth(f))) => out.depth.push(f.t),
            Ok(Some(Sample::Accel(a))) => out.accel.push(a.t),
            Ok(Some(Sample::GroundTruth(g))) => out.truth.push(g.t),
            Ok(Some(_)) => {}
            Ok(None) => {
                let now = io.now();
                out.disk_full.push((now, disk.is_full()));
                io.send_brakes(&BrakeCommand {
                    t: now,
                    left: 0.5,
                    right: 0.5,
                })
                .unwrap();
            }
            Err(SourceError::LinkLost { .. }) => out.link_losses.push(io.now()),
            Err(e) => panic!("{e}"),
        }
    }
    out.episodes = io.episodes().to_vec();
    out.delivered = io.delivered();
    out
}

#[test]
fn every_kind_comes_once_per_round_and_a_seed_gives_the_same_faults() {
    let a = run(3, 50.0);
    assert!(a.episodes.len() >= 18, "{}", a.episodes.len());
    for round in a.episodes.chunks_exact(FaultKind::ALL.len()) {
        let mut kinds: Vec<_> = round.iter().map(|e| e.kind).collect();
        kinds.sort();
        assert_eq!(kinds, FaultKind::ALL.to_vec());
    }
    for w in a.episodes.windows(2) {
        let gap = w[1].start - w[0].end;
        assert!((0.9..=2.1).contains(&gap), "gap {gap} s: {w:?}");
    }
    let b = run(3, 50.0);
    assert_eq!(a.episodes, b.episodes);
    assert_ne!(a.episodes, run(4, 50.0).episodes);
}

#[test]
fn a_cut_link_or_a_reset_board_releases_the_brakes_whatever_the_host_sends() {
    let r = run(5, 60.0);
    let mut board_faults = 0;
    for e in &r.episodes {
        let bound = match e.kind {
            FaultKind::LinkCut => WATCHDOG_S + 2.0 * SLICE_S,
            FaultKind::BoardReset => SLICE_S,
            _ => continue,
        };
        board_faults += 1;
        assert!(e.braking_at_start, "the host always brakes: {e:?}");
        let released = e.released_at.expect("released") - e.start;
        assert!(released <= bound, "{e:?}: {released} s");
        // The host's commands never reach a board that does not hear it: on only until the
        // release.
        assert!(e.engaged_during_s <= bound + SLICE_S, "{e:?}");
        // No encoder report crosses the link while it is down.
        assert!(
            !r.encoders.iter().any(|(t, ..)| *t > e.start && *t < e.end),
            "{e:?}"
        );
        // The host hears of it once, when the reports have been missing for its timeout.
        let told: Vec<_> = r
            .link_losses
            .iter()
            .filter(|&&t| t >= e.start && t <= e.end)
            .collect();
        assert_eq!(told.len(), 1, "{e:?}: {told:?}");
        assert!(*told[0] - e.start > WATCHDOG_S - 0.02, "{e:?}: {told:?}");
        if e.kind == FaultKind::BoardReset {
            // A reset board counts from 0 again.
            let (_, l, rr) = r
                .encoders
                .iter()
                .find(|(t, ..)| *t >= e.end)
                .copied()
                .expect("reports after the reset");
            let near_zero = |c: i64| c.min((1i64 << r.bits.min(62)) - c).abs() < 50;
            assert!(near_zero(l) && near_zero(rr), "{e:?}: {l} {rr}");
        }
    }
    assert!(board_faults >= 6, "{board_faults}");
    assert!(r.delivered.commands_lost > 0);
    assert_eq!(r.link_losses.len(), board_faults);
}

#[test]
fn spoiled_frames_are_counted_and_their_stamps_are_what_the_kind_says() {
    let r = run(6, 40.0);
    let misstamped = r
        .episodes
        .iter()
        .filter(|e| matches!(e.kind, FaultKind::FutureFrame | FaultKind::BackwardsFrame))
        .count() as u64;
    assert!(misstamped >= 2);
    assert_eq!(r.delivered.misstamped_depth, misstamped);
    for e in &r.episodes {
        if e.kind.spoils_a_frame() || e.kind == FaultKind::EncoderJump {
            assert_eq!(e.start, e.end, "one sample: {e:?}");
        }
    }
}

#[test]
fn a_full_disk_is_full_while_its_fault_lasts_and_only_then() {
    let r = run_kinds(8, 40.0, vec![FaultKind::DiskFull, FaultKind::NanFrame]);
    let windows: Vec<_> = r
        .episodes
        .iter()
        .filter(|e| e.kind == FaultKind::DiskFull)
        .map(|e| (e.start, e.end))
        .collect();
    assert!(windows.len() >= 5, "{:?}", r.episodes);
    for &(a, b) in &windows {
        assert!((0.5..=3.0 + SLICE_S).contains(&(b - a)), "{a} {b}");
    }
    let mut full_slices = 0;
    for &(t, full) in &r.disk_full {
        // Cleared by the first slice at or after the window's end.
        let within = windows.iter().any(|&(a, b)| t >= a && t < b);
        let edge = windows.iter().any(|&(_, b)| t >= b && t < b + SLICE_S);
        if !edge {
            assert_eq!(full, within, "t {t}: {windows:?}");
        }
        full_slices += full as u32;
    }
    assert!(full_slices > 50, "{full_slices}");
    // The disk is never left full once the walk is over.
    assert!(!r.disk_full.last().unwrap().1 || r.episodes.last().unwrap().end >= 40.0);
}

#[test]
fn a_link_loss_report_loses_none_of_the_samples_the_link_does_not_carry() {
    // Only link cuts: the Kinect's depth and accelerometer and the simulator's truth go on
    // through every one of them, so each stream must arrive without a gap. (The report comes
    // with the first sample of a slice, an encoder report today, which the cut link drops anyway;
    // the sample is held and handed on whatever its kind.)
    let r = run_kinds(9, 60.0, vec![FaultKind::LinkCut]);
    assert!(r.link_losses.len() >= 10, "{}", r.link_losses.len());
    for (name, stamps) in [
        ("depth", &r.depth),
        ("accel", &r.accel),
        ("truth", &r.truth),
    ] {
        assert!(stamps.len() > 100, "{name}");
        let mut gaps: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
        gaps.sort_by(f64::total_cmp);
        let median = gaps[gaps.len() / 2];
        let worst = *gaps.last().unwrap();
        assert!(
            worst < 1.5 * median,
            "{name}: a gap of {worst} s against {median} s usually"
        );
    }
}
