//! A synthetic room for localizer tests: walls and boxes, a ray-cast depth scan, and a loop walk
//! whose left wheel under-reads while braked.

use super::{integrate_arc, Localizer, Observations, OdometryDelta};
use crate::geometry::Pose2;
use crate::map::ViewRegion;
use nalgebra::Vector2;

pub const TRACK: f64 = 0.64;

/// Wall segments of a 7 x 5 m room with boxes in it.
pub fn walls() -> Vec<(Vector2<f64>, Vector2<f64>)> {
    let v = Vector2::new;
    let mut w = vec![
        (v(-1.5, -2.5), v(6.0, -2.5)),
        (v(6.0, -2.5), v(6.0, 2.5)),
        (v(6.0, 2.5), v(-1.5, 2.5)),
        (v(-1.5, 2.5), v(-1.5, -2.5)),
    ];
    for (cx, cy) in [(2.0, 0.4), (3.5, -1.5), (4.8, 1.3), (1.0, -1.8), (0.5, 2.1)] {
        let (a, b, c, d) = (
            v(cx - 0.3, cy - 0.3),
            v(cx + 0.3, cy - 0.3),
            v(cx + 0.3, cy + 0.3),
            v(cx - 0.3, cy + 0.3),
        );
        w.extend([(a, b), (b, c), (c, d), (d, a)]);
    }
    w
}

pub fn view() -> ViewRegion {
    ViewRegion {
        camera: Pose2::new(0.41, 0.0, 0.0),
        half_fov_rad: 0.5,
        min_range_m: 0.8,
        max_range_m: 4.0,
    }
}

/// A depth scan's obstacle points (walker frame) from `pose`: rays across the field of view to
/// the nearest wall.
pub fn scan(pose: &Pose2) -> Vec<Vector2<f64>> {
    let cam = *pose * view().camera;
    let walls = walls();
    let mut pts = Vec::new();
    for k in 0..160 {
        let a = cam.heading - 0.5 + k as f64 / 159.0;
        let d = Vector2::new(a.cos(), a.sin());
        let o = cam.translation();
        let mut best = f64::INFINITY;
        for (p, q) in &walls {
            let e = q - p;
            let den = d.x * e.y - d.y * e.x;
            if den.abs() < 1e-12 {
                continue;
            }
            let w = p - o;
            let t = (w.x * e.y - w.y * e.x) / den;
            let u = (w.x * d.y - w.y * d.x) / den;
            if t > 0.0 && (0.0..=1.0).contains(&u) {
                best = best.min(t);
            }
        }
        if (0.8..4.0).contains(&best) {
            pts.push(pose.inverse_transform_point(o + best * d));
        }
    }
    pts
}

pub struct Walk {
    pub pf_error: f64,
    pub dr_error: f64,
}

/// Drives the room's loop with the left wheel under-reading by `slip` while braked; errors are
/// RMS over the frames.
pub fn walk(f: &mut dyn Localizer, slip: f64) -> Walk {
    let start = Pose2::new(-0.5, -0.6, 0.0);
    f.reset(start, 0.0);
    let (mut truth, mut dr) = (start, start);
    let (mut se_pf, mut se_dr, mut n) = (0.0, 0.0, 0);
    let mut wheels = Vec::new();
    for _ in 0..350 {
        wheels.push((0.01, 0.01));
    }
    let quarter = |w: &mut Vec<(f64, f64)>| {
        let (r_in, r_out) = (0.9 - TRACK / 2.0, 0.9 + TRACK / 2.0);
        for _ in 0..150 {
            let dphi = std::f64::consts::FRAC_PI_2 / 150.0;
            w.push((r_in * dphi, r_out * dphi));
        }
    };
    quarter(&mut wheels);
    for _ in 0..20 {
        wheels.push((0.01, 0.01));
    }
    quarter(&mut wheels);
    for _ in 0..300 {
        wheels.push((0.01, 0.01));
    }
    for (k, (l, r)) in wheels.into_iter().enumerate() {
        let t = (k + 1) as f64 * 0.01;
        truth = integrate_arc(&truth, l, r, TRACK);
        let braked = l == r && k > 100;
        let ml = if braked { l * (1.0 - slip) } else { l };
        dr = integrate_arc(&dr, ml, r, TRACK);
        f.predict(&OdometryDelta {
            t,
            dt: 0.01,
            left_m: ml,
            right_m: r,
            brake_left: if braked { 0.6 } else { 0.0 },
            brake_right: 0.0,
        });
        if k % 10 == 9 {
            let pts = scan(&truth);
            f.correct(&Observations {
                t,
                obstacle_points: &pts,
                ..Default::default()
            });
            let est = f.estimate().pose;
            se_pf += (est.translation() - truth.translation()).norm_squared();
            se_dr += (dr.translation() - truth.translation()).norm_squared();
            n += 1;
        }
    }
    Walk {
        pf_error: (se_pf / n as f64).sqrt(),
        dr_error: (se_dr / n as f64).sqrt(),
    }
}

/// Motion noise for the synthetic robots of the filter tests, whose odometry slips unmodelled
/// (4 % on straights, or a 20 % heading bias): 10-100x the variances of the shipped model, which
/// is fitted to the simulated walker's free-rolling wheels and would call such slip impossible.
pub fn slipping_robot_noise() -> crate::config::MotionNoiseConfig {
    crate::config::MotionNoiseConfig {
        rot_var_per_rad: 0.00025,
        rot_var_per_m: 0.000025,
        travel_var_per_m: 0.000025,
        travel_var_per_rad: 0.00000625,
        ..Default::default()
    }
}
