//! A walk frame by frame on one time axis: speed, heading rate, brake duties, the distance to
//! what lies ahead, and the collision events as lines across all of them. The top views show
//! where a walk went; this shows when, and what the brakes were doing then.

use crate::pipeline::StepReport;
use crate::plot::{plot_over_time, PlotError, Series, TimeMark, TimePanel, PALETTE};
use crate::sim::contact::CollisionEvent;
use std::path::Path;

/// One frame of a walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moment {
    pub t: f64,
    /// As the pipeline measured it (the encoders).
    pub speed_m_per_s: f64,
    pub yaw_rate_rad_per_s: f64,
    /// The duties sent, 0-1.
    pub left: f64,
    pub right: f64,
    /// Walker front to the nearest mapped obstacle straight ahead; `None` when clear (or when
    /// the step did not get that far).
    pub ahead_m: Option<f64>,
}

impl Moment {
    /// The frame at `t` as its pipeline step reported it.
    pub fn of_step(t: f64, report: &StepReport) -> Self {
        Moment {
            t,
            speed_m_per_s: report.motion.speed_m_per_s,
            yaw_rate_rad_per_s: report.motion.yaw_rate_rad_per_s,
            left: report.command.left,
            right: report.command.right,
            ahead_m: report.decision.and_then(|d| d.front_distance_m),
        }
    }
}

/// Draws `moments` as four panels on one time axis, each collision event a line across them
/// (red: rear wheel, orange: side, purple: front, as on the maps).
pub fn plot_timeline(
    file: &Path,
    title: &str,
    moments: &[Moment],
    collisions: &[CollisionEvent],
) -> Result<(), PlotError> {
    let series = |f: fn(&Moment) -> f64| -> Vec<(f64, f64)> {
        moments.iter().map(|m| (m.t, f(m))).collect()
    };
    let speed = series(|m| m.speed_m_per_s);
    let yaw = series(|m| m.yaw_rate_rad_per_s.to_degrees());
    let left = series(|m| m.left);
    let right = series(|m| m.right);
    let ahead = series(|m| m.ahead_m.unwrap_or(f64::NAN));
    let line = |name, points, color| Series {
        name,
        points,
        color,
        width: 2,
    };
    let panels = [
        TimePanel {
            y_desc: "speed [m/s]",
            series: vec![line("", &speed, PALETTE[1])],
            y_range: None,
        },
        TimePanel {
            y_desc: "heading rate [deg/s]",
            series: vec![line("", &yaw, PALETTE[2])],
            y_range: None,
        },
        TimePanel {
            y_desc: "brake duty",
            series: vec![
                line("left", &left, PALETTE[0]),
                line("right", &right, PALETTE[1]),
            ],
            y_range: Some((0.0, 1.05)),
        },
        TimePanel {
            y_desc: "obstacle ahead [m]",
            series: vec![line("", &ahead, PALETTE[4])],
            y_range: None,
        },
    ];
    let marks: Vec<TimeMark> = collisions
        .iter()
        .map(|e| TimeMark {
            t: e.t,
            color: crate::runs::record::collision_marker(e).color,
        })
        .collect();
    plot_over_time(file, title, &panels, &marks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::contact::CollisionCategory;

    #[test]
    fn a_timeline_with_a_gap_ahead_and_a_collision_is_drawn() {
        // 60 s at 30 frames a second, as a walk's: a frame is under a pixel wide.
        let moments: Vec<Moment> = (0..1800)
            .map(|i| {
                let t = i as f64 / 30.0;
                Moment {
                    t,
                    speed_m_per_s: 0.8,
                    yaw_rate_rad_per_s: (t * 0.5).sin() * 0.3,
                    // A one-frame flip 0 -> 1 -> 0 at 2 s, then half from 5 s.
                    left: if i == 60 {
                        1.0
                    } else if t > 5.0 {
                        0.5
                    } else {
                        0.0
                    },
                    right: 0.0,
                    ahead_m: (!(3.0..=6.0).contains(&t)).then_some(3.0 - 0.04 * t),
                }
            })
            .collect();
        let hit = CollisionEvent {
            t: 40.0,
            category: CollisionCategory::Front,
            x: 0.0,
            y: 0.0,
            solid: 0,
            episode: 0,
        };
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("timeline.png");
        plot_timeline(&file, "test", &moments, &[hit]).unwrap();
        let mut reader = png::Decoder::new(std::fs::File::open(&file).unwrap())
            .read_info()
            .unwrap();
        let mut pixels = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!(info.width, 1200);
        assert_eq!(info.color_type, png::ColorType::Rgb);
        // The collision's line is drawn in the front category's colour.
        let purple = [148u8, 103, 189];
        let rgb = &pixels[..info.buffer_size()];
        assert!(rgb.chunks_exact(3).any(|p| p == purple));
        // The left duty (red) stays inside its panel, the third of four 220 px panels under a
        // 50 px title, even at the one-frame flip (a wide polyline's mitre would spike out).
        let red = [214u8, 39, 40];
        let rows: Vec<usize> = rgb
            .chunks_exact(3)
            .enumerate()
            .filter(|(_, p)| *p == red)
            .map(|(i, _)| i / info.width as usize)
            .collect();
        assert!(!rows.is_empty());
        let (top, bottom) = (50 + 2 * 220, 50 + 3 * 220);
        assert!(
            rows.iter().all(|&y| y >= top && y < bottom - 15),
            "red drawn on rows {:?}..{:?}",
            rows.iter().min(),
            rows.iter().max()
        );
        // Nothing to draw is an error, not a blank picture.
        assert!(plot_timeline(&file, "empty", &[], &[]).is_err());
    }
}
