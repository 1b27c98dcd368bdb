//! Whole simulated runs: users on the obstacle course, reproducibility, and the recording.

mod common;

use rollator::config::Calibration;
use rollator::dataset::Dataset;
use rollator::sensors::Sample;
use rollator::sim::simulator::{Floor, SimSettings, Simulator};
use rollator::sim::user::{UserPhase, UserProfile};
use std::path::Path;

/// Runs without images (the users' behaviour does not depend on them) and returns the collisions.
fn walk(user: UserProfile, seed: u64) -> (usize, bool) {
    let mut s = SimSettings::new("obstacle-course", Floor::Clean, user, seed, 240.0);
    s.render_depth = false;
    s.render_rgb = false;
    let mut sim = Simulator::new(s, &Calibration::builtin()).unwrap();
    let mut out = Vec::new();
    sim.advance(f64::INFINITY, &mut out).unwrap();
    let collisions = sim.collisions().len();
    (collisions, sim.user().phase() == UserPhase::Arrived)
}

#[test]
fn a_sighted_user_walks_the_obstacle_course_without_collisions() {
    for seed in 1..=4 {
        let (n, done) = walk(UserProfile::sighted(), seed);
        assert!(done, "seed {seed}: the route was not completed");
        assert_eq!(n, 0, "seed {seed}: a sighted user collided {n} times");
    }
}

#[test]
fn an_impaired_user_without_brakes_collides_sometimes() {
    let runs: Vec<(usize, bool)> = (1..=6)
        .map(|seed| walk(UserProfile::impaired(), seed))
        .collect();
    let total: usize = runs.iter().map(|r| r.0).sum();
    println!(
        "impaired collisions per run: {:?}",
        runs.iter().map(|r| r.0).collect::<Vec<_>>()
    );
    assert!(
        runs.iter().all(|r| r.1),
        "every run completes the route: {runs:?}"
    );
    assert!(total > 0, "six impaired runs without a single collision");
    // "Sometimes": not in every run, and not a pile-up.
    assert!(total <= 6 * 10, "{runs:?}");
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    common::files_under(dir)
        .into_iter()
        .map(|f| {
            (
                f.display().to_string(),
                std::fs::read(dir.join(&f)).unwrap(),
            )
        })
        .collect()
}

#[test]
fn same_seed_same_recording_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let cal = Calibration::builtin();
    let mut s = SimSettings::new("corner", Floor::Dusty, UserProfile::impaired(), 7, 1.2);
    s.frame_rate_hz = 5.0;
    s.rgb_rate_hz = 5.0;
    let bar = rollator::progress::Silent;
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    rollator::runs::record::record(&s, &cal, &a, false, &bar).unwrap();
    rollator::runs::record::record(&s, &cal, &b, false, &bar).unwrap();
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa.len(), fb.len());
    for ((na, da), (nb, db)) in fa.iter().zip(&fb) {
        assert_eq!(na, nb);
        assert!(da == db, "{na} differs between two runs with the same seed");
    }
    // Another seed changes the noise (and the user).
    s.seed = 8;
    let c = dir.path().join("c");
    rollator::runs::record::record(&s, &cal, &c, false, &bar).unwrap();
    let fc = files(&c);
    let depth = |f: &[(String, Vec<u8>)]| {
        f.iter()
            .find(|(n, _)| n.starts_with("depth/"))
            .unwrap()
            .1
            .clone()
    };
    assert_ne!(depth(&fa), depth(&fc));
    // The recording is a valid dataset with everything the issue lists.
    let ds = Dataset::open(&a).unwrap();
    assert_eq!(ds.depth_index().len(), 6);
    assert_eq!(ds.rgb_index().len(), 6);
    assert!(ds.encoder_readings().len() >= 100);
    assert!(ds.ground_truth().unwrap().len() >= 100);
    assert_eq!(ds.accelerometer().len(), 6);
    for f in [
        "collisions.txt",
        "occupancy.txt",
        "occupancy.png",
        "path.png",
        "calibration/walker.toml",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    rollator::dataset::validate(&a).unwrap();
}

/// A table's lip (0.72-0.76 m, above the wheels) is met by the frame; its leg is met by a wheel.
#[test]
fn table_lips_hit_the_frame_and_legs_hit_the_wheels() {
    use rollator::geometry::Pose2;
    use rollator::sim::contact::{body_parts, classify, CollisionCategory, Touch};
    use rollator::sim::world::{BodyPart, Rect2, SolidKind, World};
    let toml = r#"
name = "one table"
[floor]
[[table]]
name = "t"
center = [3.0, 0.0]
size = [1.0, 0.8]
top_height = 0.74
top_thickness = 0.03
leg_size = 0.05
leg_inset = 0.05
[route]
start = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]
"#;
    let world = World::parse(Path::new("t.toml"), toml).unwrap();
    let cal = Calibration::builtin();
    let shapes = body_parts(&cal.walker, &cal.kinect);
    let parts: Vec<BodyPart> = shapes
        .iter()
        .map(|s| BodyPart {
            name: format!("{:?}", s.part),
            rect: Rect2::new(s.centre.x, s.centre.y, s.half_length, s.half_width, 0.0),
            z_min: s.z_min,
            z_max: s.z_max,
        })
        .collect();
    let touches = |pose: Pose2| -> Vec<(Touch, SolidKind)> {
        world
            .contacts(&pose, &parts)
            .iter()
            .map(|c| {
                (
                    Touch {
                        part: shapes[c.part].part,
                        point: pose.inverse_transform_point(c.point),
                        solid: c.solid,
                    },
                    c.kind,
                )
            })
            .collect()
    };
    let front_x = cal.walker.frame.length_m - cal.walker.frame.rear_overhang_m;
    // Nose 3 cm under the table top, short of the legs (inset 5 cm): only the frame meets the lip.
    let t = touches(Pose2::new(2.5 - front_x + 0.03, 0.0, 0.0));
    assert!(!t.is_empty());
    assert!(t.iter().all(|(_, k)| *k == SolidKind::TableTop), "{t:?}");
    let only: Vec<Touch> = t.iter().map(|(x, _)| *x).collect();
    assert_eq!(classify(&only, front_x), Some(CollisionCategory::Front));
    // Alongside the table, the right rear wheel against a leg (legs at x 2.55..2.6, y 0.3..0.35).
    let t = touches(Pose2::new(2.575, 0.325 + 0.385 + 0.02, 0.0));
    assert!(t.iter().any(|(_, k)| *k == SolidKind::TableLeg), "{t:?}");
    let only: Vec<Touch> = t.iter().map(|(x, _)| *x).collect();
    assert_eq!(classify(&only, front_x), Some(CollisionCategory::Wheel));
}

/// Depth decimation renders full-size frames with only every k-th row and column, changes
/// nothing else in the run, and is refused outside 1..=64.
#[test]
fn depth_decimation_renders_only_the_grid_and_changes_nothing_else() {
    let cal = Calibration::builtin();
    let run = |k: u32| {
        let mut s = SimSettings::new(
            "obstacle-course",
            Floor::Clean,
            UserProfile::impaired(),
            3,
            2.0,
        );
        s.render_rgb = false;
        s.frame_rate_hz = 5.0;
        s.rgb_rate_hz = 5.0;
        s.depth_decimation = k;
        let mut sim = Simulator::new(s, &cal).unwrap();
        let mut out = Vec::new();
        sim.advance(f64::INFINITY, &mut out).unwrap();
        out
    };
    let (full, sparse) = (run(1), run(4));
    assert_eq!(full.len(), sparse.len());
    let mut frames = 0;
    for (a, b) in full.iter().zip(&sparse) {
        match (a, b) {
            (Sample::Depth(a), Sample::Depth(b)) => {
                frames += 1;
                let (w, h) = (a.image.width, a.image.height);
                assert_eq!((b.image.width, b.image.height), (w, h));
                assert_eq!(b.image.metres.len(), w * h);
                let mut on_grid = 0;
                for (i, &z) in b.image.metres.iter().enumerate() {
                    if (i % w) % 4 == 0 && (i / w) % 4 == 0 {
                        on_grid += (z > 0.0) as usize;
                    } else {
                        assert_eq!(z, 0.0, "pixel {i} is off the grid");
                    }
                }
                let full_valid = a.image.metres.iter().filter(|&&z| z > 0.0).count();
                // About one in 16 of the full frame's returns.
                assert!(
                    (on_grid as f64 * 16.0 / full_valid as f64 - 1.0).abs() < 0.1,
                    "{on_grid} of {full_valid}"
                );
            }
            _ => assert_eq!(a, b),
        }
    }
    assert_eq!(frames, 10);
    for k in [0, 65] {
        let mut s = SimSettings::new("corner", Floor::Clean, UserProfile::sighted(), 1, 1.0);
        s.depth_decimation = k;
        let e = Simulator::new(s, &cal).err().expect("refused");
        assert!(e.to_string().contains("depth_decimation"), "{e}");
    }
}

/// Walked into the corner's front wall without brakes (the tester turns too late): what is
/// counted are events, each the first impeding contact of its episode, and the raw contacts
/// kept are at least as many.
#[test]
fn a_walk_into_a_wall_counts_events_among_the_raw_contacts() {
    use rollator::sim::contact::{ContactClass, EventRules};
    let mut s = SimSettings::new("corner-push", Floor::Clean, UserProfile::tester(), 1, 15.0);
    s.render_depth = false;
    s.render_rgb = false;
    let mut sim = Simulator::new(s, &Calibration::builtin()).unwrap();
    sim.advance(f64::INFINITY, &mut Vec::new()).unwrap();
    let tally = sim.contact_tally();
    let contacts = sim.contacts();
    let events = sim.collisions();
    assert!(
        tally.events() >= 1,
        "the walker met the front wall: {tally:?}"
    );
    assert_eq!(tally.events(), events.len());
    assert_eq!(tally.contacts, contacts.len());
    assert!(
        tally.contacts >= tally.events() + tally.scrapes,
        "{tally:?}"
    );
    let rules = EventRules::default();
    for e in events {
        // Its contact impeded the walk, and no other contact of its episode is an event.
        let mine: Vec<_> = contacts.iter().filter(|c| c.episode == e.episode).collect();
        let first = mine
            .iter()
            .find(|c| c.class == ContactClass::Event)
            .unwrap();
        assert_eq!(
            (first.t, first.solid, first.category),
            (e.t, e.solid, e.category)
        );
        assert!(rules.qualifies(first), "{first:?}");
        assert_eq!(
            mine.iter()
                .filter(|c| c.class == ContactClass::Event)
                .count(),
            1
        );
    }
    // Every raw contact's class follows from the rules and the order in its episode.
    for c in contacts {
        assert_eq!(c.class != ContactClass::Scrape, rules.qualifies(c), "{c:?}");
    }
}
