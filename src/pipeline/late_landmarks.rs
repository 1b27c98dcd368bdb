//! Landmarks seen before the frame they are used with (the tag detector runs beside the loop and
//! hands a frame's tags to a later one) are moved into the walker frame of the step that uses
//! them, by the motion the pipeline estimated in between. Between two frames that motion comes
//! from the encoders and is good to millimetres; ignoring it puts a tag 10 cm off at 1 m/s and
//! 10 frames a second, which is enough to drag the map.

use crate::geometry::Pose2;
use crate::sensors::{LandmarkObservation, Time};
use nalgebra::Vector2;
use std::collections::VecDeque;

/// Frames of pose history kept (3 s at the Kinect's 30 Hz).
const HISTORY: usize = 90;

/// The pipeline's estimated pose at each recent frame.
#[derive(Debug, Clone, Default)]
pub struct PoseHistory {
    poses: VecDeque<(Time, Pose2)>,
}

impl PoseHistory {
    pub fn push(&mut self, t: Time, pose: Pose2) {
        if self.poses.len() == HISTORY {
            self.poses.pop_front();
        }
        self.poses.push_back((t, pose));
    }

    /// The pose at `t`: that of the newest frame at or before it (observations come stamped with
    /// their colour frame's time, which is a depth frame's).
    fn at(&self, t: Time) -> Option<Pose2> {
        self.poses
            .iter()
            .rev()
            .find(|(ft, _)| *ft <= t + 1e-9)
            .map(|(_, p)| *p)
    }

    /// `landmarks` as seen from `now_pose` at `now`: those of earlier frames moved by the
    /// estimated motion since; those of this instant, or older than the history, unchanged.
    pub fn bring_forward(
        &self,
        landmarks: &[LandmarkObservation],
        now: Time,
        now_pose: &Pose2,
    ) -> Vec<LandmarkObservation> {
        landmarks
            .iter()
            .map(|o| {
                if o.t >= now {
                    return *o;
                }
                let Some(then) = self.at(o.t) else {
                    return *o;
                };
                let seen = Vector2::new(o.range * o.bearing.cos(), o.range * o.bearing.sin());
                let p = now_pose.inverse_transform_point(then.transform_point(seen));
                LandmarkObservation {
                    t: now,
                    range: p.norm(),
                    bearing: p.y.atan2(p.x),
                    ..*o
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tag_seen_a_frame_ago_is_where_the_walker_sees_it_now() {
        let tag = Vector2::new(3.0, 1.0);
        let then = Pose2::new(0.0, 0.0, 0.1);
        let now = Pose2::new(0.12, 0.02, 0.16);
        let seen = then.inverse_transform_point(tag);
        let mut h = PoseHistory::default();
        h.push(0.9, Pose2::new(-0.1, 0.0, 0.05));
        h.push(1.0, then);
        let obs = LandmarkObservation {
            t: 1.0,
            id: 7,
            range: seen.norm(),
            bearing: seen.y.atan2(seen.x),
        };
        let moved = h.bring_forward(&[obs], 1.1, &now)[0];
        let expect = now.inverse_transform_point(tag);
        assert!((moved.range - expect.norm()).abs() < 1e-12);
        assert!((moved.bearing - expect.y.atan2(expect.x)).abs() < 1e-12);
        assert_eq!((moved.id, moved.t), (7, 1.1));
        // Of this instant: untouched.
        let same = LandmarkObservation { t: 1.1, ..obs };
        assert_eq!(h.bring_forward(&[same], 1.1, &now)[0], same);
    }
}
