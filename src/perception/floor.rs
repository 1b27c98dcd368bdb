//! The floor plane from gravity: the camera's roll and pitch from the accelerometer.

use crate::geometry::Pose3;
use nalgebra::{UnitQuaternion, Vector3};

/// Accelerometer readings with a norm outside [`MIN_ACCEL_NORM`, `MAX_ACCEL_NORM`] are not
/// gravity alone: the walker is bumping over a threshold or being jerked, and the direction
/// would tilt the floor by tens of degrees. Such frames keep the nominal mount.
pub const MIN_ACCEL_NORM: f64 = 7.0;
pub const MAX_ACCEL_NORM: f64 = 12.0;

/// Where a frame's camera orientation came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FloorSource {
    /// The nominal mount: no accelerometer reading was given.
    #[default]
    Nominal,
    /// Roll and pitch from the accelerometer, yaw and position from the mount.
    Gravity,
    /// A reading was given but rejected (norm far from g, or not finite, or the camera upside
    /// down relative to the mount); the nominal mount was used.
    RejectedAccel,
}

/// The camera's pose relative to the floor for one frame. The floor is the plane z = 0 of the
/// walker frame (x forward, y left, z up), so a point's height above the floor is its walker z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorEstimate {
    pub walker_from_camera: Pose3,
    /// Camera height above the floor (the mount's; the accelerometer says nothing about it).
    pub height_m: f64,
    pub source: FloorSource,
}

impl FloorEstimate {
    /// The nominal mount, unchanged.
    pub fn nominal(walker_from_camera: &Pose3) -> Self {
        Self::with_source(walker_from_camera, FloorSource::Nominal)
    }

    fn with_source(walker_from_camera: &Pose3, source: FloorSource) -> Self {
        FloorEstimate {
            walker_from_camera: *walker_from_camera,
            height_m: walker_from_camera.translation.vector.z,
            source,
        }
    }

    /// Corrects the nominal mount's roll and pitch with the gravity direction in `accel`
    /// (specific force in the camera frame, m/s^2).
    ///
    /// At rest the accelerometer measures the specific force f = -g, i.e. +|g| along the
    /// world's up direction, so u = f / |f| is "up" expressed in the camera frame. With the
    /// nominal rotation R0 (`walker_from_camera`) that up direction lands at a = R0 u in the
    /// walker frame, which should be +z; the difference is the mount's roll/pitch error (the
    /// frame bent, the camera knocked, the walker on a slope). The correction is the smallest
    /// rotation D with D a = z: its axis a x z is horizontal, so D has no twist about the
    /// vertical (in the swing-twist decomposition), and the corrected R = D R0 keeps the mount's
    /// yaw (the accelerometer cannot observe yaw anyway). For a camera that is only pitched or
    /// rolled relative to the mount, R is exactly the true rotation. The position stays the
    /// mount's, so the floor is z = 0 and the camera `height_m` above it.
    ///
    /// A reading whose norm lies outside [`MIN_ACCEL_NORM`, `MAX_ACCEL_NORM`] (or that is not
    /// finite, or points "up" opposite to the mount's, where the smallest rotation is undefined)
    /// is rejected: the nominal mount is returned with [`FloorSource::RejectedAccel`].
    pub fn from_gravity(walker_from_camera_nominal: &Pose3, accel: Option<&Vector3<f64>>) -> Self {
        let Some(f) = accel else {
            return Self::nominal(walker_from_camera_nominal);
        };
        let n = f.norm();
        let rejected = || Self::with_source(walker_from_camera_nominal, FloorSource::RejectedAccel);
        if !(n.is_finite() && (MIN_ACCEL_NORM..=MAX_ACCEL_NORM).contains(&n)) {
            return rejected();
        }
        let r0 = walker_from_camera_nominal.rotation;
        let up_walker = r0 * (f / n);
        // Beyond 90 degrees from the mount's up something is wrong with the reading or the
        // mount; near 180 degrees the correction axis is undefined.
        if up_walker.z <= 0.0 {
            return rejected();
        }
        let Some(d) = UnitQuaternion::rotation_between(&up_walker, &Vector3::z()) else {
            return rejected();
        };
        let mut pose = *walker_from_camera_nominal;
        pose.rotation = d * r0;
        Self::with_source(&pose, FloorSource::Gravity)
    }
}
