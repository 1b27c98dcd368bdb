//! The walker's outline on the floor, rear wheels included, and how far a point is from it.
//!
//! The thesis's corridor is as wide as the frame (0.69 m); the rear wheels stick out 6.5 cm on each
//! side beyond it and caught something in 83% of the thesis's collisions (ch. 6.4). When one
//! wheel is braked the walker pivots about a point near that wheel, and the rear wheels and the
//! frame's sides sweep ground the corridor never looked at. So the footprint here is the union of
//! the frame, the rear axle with its wheels, and the front castors, as the simulator's bodies are
//! (`sim::contact::body_parts`; a test checks that every simulated part lies inside it).

use crate::config::WalkerCalibration;
use nalgebra::Vector2;

/// An axis-aligned rectangle in the walker frame (rear-axle midpoint, x forward, y left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
}

impl Rect {
    /// Distance from `p` to the rectangle, negative inside (minus the distance to the nearest
    /// edge).
    pub fn signed_distance(&self, p: Vector2<f64>) -> f64 {
        let dx = (self.x_min - p.x).max(p.x - self.x_max);
        let dy = (self.y_min - p.y).max(p.y - self.y_max);
        if dx <= 0.0 && dy <= 0.0 {
            dx.max(dy)
        } else {
            dx.max(0.0).hypot(dy.max(0.0))
        }
    }
}

/// The walker's outline as a union of rectangles, with a circle around it for quick rejection.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    rects: Vec<Rect>,
    /// The rectangle around all of them.
    bounds: Rect,
    /// Centre and radius of a circle holding every rectangle.
    centre: Vector2<f64>,
    radius: f64,
}

impl Footprint {
    pub fn new(rects: Vec<Rect>) -> Self {
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for r in &rects {
            lo = lo.inf(&Vector2::new(r.x_min, r.y_min));
            hi = hi.sup(&Vector2::new(r.x_max, r.y_max));
        }
        let (centre, radius) = if rects.is_empty() {
            (Vector2::zeros(), 0.0)
        } else {
            (0.5 * (lo + hi), 0.5 * (hi - lo).norm())
        };
        let bounds = Rect {
            x_min: lo.x,
            x_max: hi.x,
            y_min: lo.y,
            y_max: hi.y,
        };
        Footprint {
            rects,
            bounds,
            centre,
            radius,
        }
    }

    /// The walker of `walker.toml`: frame, rear axle out to the wheels' outer faces, castors.
    pub fn from_walker(walker: &WalkerCalibration) -> Self {
        let f = &walker.frame;
        let w = &walker.wheels;
        let half = 0.5 * f.width_m;
        let wheel_r = 0.5 * w.rear_wheel_diameter_m;
        let outer = half + f.rear_wheel_protrusion_m;
        let castor_r = 0.5 * w.front_castor_diameter_m;
        // The castors' forks: 2 cm either side of their contact line (as the simulator's bodies).
        let castor_y = 0.5 * w.front_track_m + 0.02;
        Footprint::new(vec![
            Rect {
                x_min: -f.rear_overhang_m,
                x_max: f.length_m - f.rear_overhang_m,
                y_min: -half,
                y_max: half,
            },
            Rect {
                x_min: -wheel_r,
                x_max: wheel_r,
                y_min: -outer,
                y_max: outer,
            },
            Rect {
                x_min: w.wheelbase_m - castor_r,
                x_max: w.wheelbase_m + castor_r,
                y_min: -castor_y,
                y_max: castor_y,
            },
        ])
    }

    /// The frame alone, without wheels or castors: the thesis's corridor outline (for the
    /// experiments and tests that show what the wheels add).
    pub fn frame_only(walker: &WalkerCalibration) -> Self {
        let f = &walker.frame;
        Footprint::new(vec![Rect {
            x_min: -f.rear_overhang_m,
            x_max: f.length_m - f.rear_overhang_m,
            y_min: -0.5 * f.width_m,
            y_max: 0.5 * f.width_m,
        }])
    }

    pub fn rects(&self) -> &[Rect] {
        &self.rects
    }

    /// The centre of the circle around the footprint (walker frame).
    pub fn centre(&self) -> Vector2<f64> {
        self.centre
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// [`Footprint::clearance`] when it may be below `limit`; `None` when `p` is farther than
    /// `limit` outside the rectangle around the footprint (so certainly clear of it by `limit`).
    #[inline]
    pub fn clearance_within(&self, p: Vector2<f64>, limit: f64) -> Option<f64> {
        let b = &self.bounds;
        let l = limit.max(0.0);
        if p.x < b.x_min - l || p.x > b.x_max + l || p.y < b.y_min - l || p.y > b.y_max + l {
            None
        } else {
            Some(self.clearance(p))
        }
    }

    /// Signed distance from `p` (walker frame) to the footprint: negative inside.
    pub fn clearance(&self, p: Vector2<f64>) -> f64 {
        self.rects
            .iter()
            .map(|r| r.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
    }
}
