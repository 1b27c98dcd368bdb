//! The walker's calibration files: `walker.toml`, `encoders.toml`, `kinect.toml`, `brakes.toml`.
//! Each value carries its unit in its key name; defaults live in the files in `calibration/`.

use super::load::{Validate, Validator};
use crate::geometry::Pose3;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// `walker.toml`: the frame, its mass properties and the parameters of the dynamics (thesis ch. 5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkerCalibration {
    pub frame: FrameGeometry,
    pub wheels: WheelGeometry,
    pub mass: MassProperties,
    pub damping: Damping,
    pub handles: Handles,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameGeometry {
    pub length_m: f64,
    pub width_m: f64,
    pub rear_wheel_protrusion_m: f64,
    /// Distance from the rear axle to the rear edge of the frame (the frame extends forward from there).
    pub rear_overhang_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelGeometry {
    pub rear_wheel_diameter_m: f64,
    pub front_castor_diameter_m: f64,
    /// Between the rear wheels' floor contact points.
    pub rear_track_m: f64,
    pub front_track_m: f64,
    /// Rear axle to front castor axles.
    pub wheelbase_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassProperties {
    pub mass_kg: f64,
    /// About the vertical axis through the rear-axle midpoint.
    pub inertia_kg_m2: f64,
    /// Share of the total weight (mass_kg * g) carried by the two rear wheels together; the rest
    /// rests on the front castors. Sets the rear wheels' normal loads, hence their traction limit
    /// and creep in the simulator (`sim::floor`). The thesis assumes the centre of mass on the rear
    /// axle for the yaw dynamics (which would be 1.0) but never measured the load split.
    #[serde(default = "default_rear_load_fraction")]
    pub rear_load_fraction: f64,
}

/// Frame (17.9 kg) about midway between the axles, the 2 x 6.8 kg handle weights about 0.1 m ahead
/// of the rear axle on a 0.6 m wheelbase: (0.5 * 17.9 + 0.83 * 13.6) / 31.5 = 0.64, rounded to 0.65.
fn default_rear_load_fraction() -> f64 {
    0.65
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Viscous translational damping D.
    pub linear_n_s_per_m: f64,
    /// Viscous rotational damping D_phi.
    pub angular_n_m_s_per_rad: f64,
    /// Coulomb rolling resistance of all four wheels together.
    pub rolling_friction_n: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Handles {
    pub height_m: f64,
    pub width_m: f64,
    /// r_b: lever arm of a brake force about the rear-axle midpoint (half the contact track).
    pub brake_lever_m: f64,
    /// alpha = r_h / r_b, r_h being the lateral offset of each handle from the centre line.
    pub alpha: f64,
}

impl WalkerCalibration {
    pub fn rear_wheel_radius_m(&self) -> f64 {
        self.wheels.rear_wheel_diameter_m / 2.0
    }
}

impl Validate for WalkerCalibration {
    fn validate(&self, v: &mut Validator) {
        v.section("frame", |v| {
            v.positive("length_m", self.frame.length_m);
            v.positive("width_m", self.frame.width_m);
            v.within(
                "rear_wheel_protrusion_m",
                self.frame.rear_wheel_protrusion_m,
                0.0,
                0.5,
            );
            v.within(
                "rear_overhang_m",
                self.frame.rear_overhang_m,
                0.0,
                self.frame.length_m.max(0.0),
            );
        });
        v.section("wheels", |v| {
            v.within(
                "rear_wheel_diameter_m",
                self.wheels.rear_wheel_diameter_m,
                0.02,
                1.0,
            );
            v.within(
                "front_castor_diameter_m",
                self.wheels.front_castor_diameter_m,
                0.02,
                1.0,
            );
            v.within("rear_track_m", self.wheels.rear_track_m, 0.1, 2.0);
            v.within("front_track_m", self.wheels.front_track_m, 0.1, 2.0);
            v.positive("wheelbase_m", self.wheels.wheelbase_m);
        });
        v.section("mass", |v| {
            v.positive("mass_kg", self.mass.mass_kg);
            v.positive("inertia_kg_m2", self.mass.inertia_kg_m2);
            v.within(
                "rear_load_fraction",
                self.mass.rear_load_fraction,
                0.05,
                1.0,
            );
        });
        v.section("damping", |v| {
            v.non_negative("linear_n_s_per_m", self.damping.linear_n_s_per_m);
            v.non_negative("angular_n_m_s_per_rad", self.damping.angular_n_m_s_per_rad);
            v.non_negative("rolling_friction_n", self.damping.rolling_friction_n);
        });
        v.section("handles", |v| {
            v.positive("height_m", self.handles.height_m);
            v.positive("width_m", self.handles.width_m);
            v.positive("brake_lever_m", self.handles.brake_lever_m);
            v.within("alpha", self.handles.alpha, 0.0, 3.0);
        });
    }
}

/// `encoders.toml`: how raw counts become wheel rotation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderCalibration {
    /// Counts per wheel revolution; fractional when a gearbox sits between encoder and wheel.
    pub counts_per_revolution: f64,
    /// +1 when the counter increases as the wheel rolls forward, -1 when it decreases.
    pub sign_left: i8,
    pub sign_right: i8,
    /// Width of the board's counters in bits; values wrap around modulo 2^bits.
    pub counter_bits: u32,
    /// How often the board reports the counters.
    pub sample_rate_hz: f64,
    /// A wheel faster than this between two readings is a glitch, not motion.
    pub max_wheel_speed_m_per_s: f64,
}

/// The checks encoders.toml and an [odometry] table share: wheel signs and counter width.
fn check_counter(v: &mut Validator, sign_left: i8, sign_right: i8, counter_bits: u32) {
    v.check(
        sign_left == 1 || sign_left == -1,
        "sign_left",
        "1 or -1",
        sign_left,
    );
    v.check(
        sign_right == 1 || sign_right == -1,
        "sign_right",
        "1 or -1",
        sign_right,
    );
    v.check(
        (2..=64).contains(&counter_bits),
        "counter_bits",
        "an integer in [2, 64]",
        counter_bits,
    );
}

impl Validate for EncoderCalibration {
    fn validate(&self, v: &mut Validator) {
        v.positive("counts_per_revolution", self.counts_per_revolution);
        check_counter(v, self.sign_left, self.sign_right, self.counter_bits);
        v.positive("sample_rate_hz", self.sample_rate_hz);
        v.positive("max_wheel_speed_m_per_s", self.max_wheel_speed_m_per_s);
    }
}

/// A pinhole camera: image size and intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeIntrinsics {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
}

impl PinholeIntrinsics {
    pub fn validate(&self, v: &mut Validator) {
        v.check(
            (16..=8192).contains(&self.width_px),
            "width_px",
            "an image width in [16, 8192]",
            self.width_px,
        );
        v.check(
            (16..=8192).contains(&self.height_px),
            "height_px",
            "an image height in [16, 8192]",
            self.height_px,
        );
        v.positive("fx_px", self.fx_px);
        v.positive("fy_px", self.fy_px);
        v.within("cx_px", self.cx_px, 0.0, self.width_px as f64);
        v.within("cy_px", self.cy_px, 0.0, self.height_px as f64);
    }

    /// Horizontal field of view in radians.
    pub fn horizontal_fov_rad(&self) -> f64 {
        2.0 * (self.width_px as f64 / (2.0 * self.fx_px)).atan()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthCamera {
    #[serde(flatten)]
    pub intrinsics: PinholeIntrinsics,
    pub min_range_m: f64,
    pub max_range_m: f64,
}

/// Where the Kinect sits on the walker. Walker frame: origin at the rear-axle midpoint on the
/// floor, x forward, y left, z up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    pub height_m: f64,
    pub ahead_of_rear_axle_m: f64,
    pub left_of_centre_m: f64,
    /// Positive tilts the optical axis down toward the floor.
    pub pitch_down_rad: f64,
    /// Positive turns the optical axis to the left.
    pub yaw_left_rad: f64,
    /// Positive rolls the camera clockwise as seen from behind it.
    pub roll_rad: f64,
}

impl CameraMount {
    /// The camera's pose on the walker (`walker_from_camera`), camera frame z forward, x right, y down.
    pub fn walker_from_camera(&self) -> Pose3 {
        // A level camera looking along walker +x: its axes expressed in the walker frame.
        let level = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        let level = Rotation3::from_matrix_unchecked(level);
        let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw_left_rad);
        // Pitching down rotates the forward axis toward -z: a positive rotation about walker +y.
        let pitch = Rotation3::from_axis_angle(&Vector3::y_axis(), self.pitch_down_rad);
        // Roll about the camera's own optical axis (camera z).
        let roll = Rotation3::from_axis_angle(&Vector3::z_axis(), self.roll_rad);
        let r = yaw * pitch * level * roll;
        Pose3::from_parts(
            Translation3::new(
                self.ahead_of_rear_axle_m,
                self.left_of_centre_m,
                self.height_m,
            ),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }
}

/// `kinect.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinectCalibration {
    pub depth: DepthCamera,
    pub rgb: PinholeIntrinsics,
    pub mount: CameraMount,
    /// Frames per second of both streams.
    pub frame_rate_hz: f64,
}

impl Validate for KinectCalibration {
    fn validate(&self, v: &mut Validator) {
        v.section("depth", |v| {
            self.depth.intrinsics.validate(v);
            v.positive("min_range_m", self.depth.min_range_m);
            v.ordered(
                "min_range_m",
                self.depth.min_range_m,
                "max_range_m",
                self.depth.max_range_m,
            );
        });
        v.section("rgb", |v| self.rgb.validate(v));
        v.section("mount", |v| {
            v.within("height_m", self.mount.height_m, 0.0, 3.0);
            v.within(
                "ahead_of_rear_axle_m",
                self.mount.ahead_of_rear_axle_m,
                -2.0,
                2.0,
            );
            v.within("left_of_centre_m", self.mount.left_of_centre_m, -1.0, 1.0);
            v.within("pitch_down_rad", self.mount.pitch_down_rad, -1.2, 1.2);
            v.within("yaw_left_rad", self.mount.yaw_left_rad, -1.6, 1.6);
            v.within("roll_rad", self.mount.roll_rad, -1.6, 1.6);
        });
        v.within("frame_rate_hz", self.frame_rate_hz, 0.1, 240.0);
    }
}

/// `brakes.toml`: one magnetic particle brake per rear wheel (thesis ch. 3.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeCalibration {
    /// PWM duty (0 = off, 1 = full) at the points of the torque curve, strictly increasing.
    pub curve_duty: Vec<f64>,
    /// Brake torque at those duties; the first one is the drag torque at 0%.
    pub curve_torque_n_m: Vec<f64>,
    pub max_torque_n_m: f64,
    /// First-order time constant of the torque following a command.
    pub response_time_s: f64,
    /// Torque difference between rising and falling current at the same duty (datasheet hysteresis).
    pub hysteresis_n_m: f64,
    /// PWM resolution of the board (255 on the Arduino).
    pub pwm_steps: u32,
}

impl BrakeCalibration {
    pub fn drag_torque_n_m(&self) -> f64 {
        self.curve_torque_n_m.first().copied().unwrap_or(0.0)
    }

    /// Torque for a duty in [0, 1], piecewise linear along the curve, clamped to its ends.
    pub fn torque_for_duty(&self, duty: f64) -> f64 {
        let (d, t) = (&self.curve_duty, &self.curve_torque_n_m);
        if !duty.is_finite() || duty <= d[0] {
            return t[0];
        }
        for i in 1..d.len() {
            if duty <= d[i] {
                let f = (duty - d[i - 1]) / (d[i] - d[i - 1]);
                return (t[i - 1] + f * (t[i] - t[i - 1])).min(self.max_torque_n_m);
            }
        }
        t[t.len() - 1].min(self.max_torque_n_m)
    }

    /// The smallest duty that gives at least `torque` (0 for torques at or below the drag).
    pub fn duty_for_torque(&self, torque: f64) -> f64 {
        let (d, t) = (&self.curve_duty, &self.curve_torque_n_m);
        if !torque.is_finite() || torque <= t[0] {
            return d[0].max(0.0);
        }
        for i in 1..d.len() {
            if torque <= t[i] {
                let f = (torque - t[i - 1]) / (t[i] - t[i - 1]);
                return d[i - 1] + f * (d[i] - d[i - 1]);
            }
        }
        d[d.len() - 1]
    }
}

impl Validate for BrakeCalibration {
    fn validate(&self, v: &mut Validator) {
        let (d, t) = (&self.curve_duty, &self.curve_torque_n_m);
        v.check(d.len() >= 2, "curve_duty", "at least two points", d.len());
        v.check(
            d.len() == t.len(),
            "curve_torque_n_m",
            &format!("as many points as curve_duty ({})", d.len()),
            t.len(),
        );
        v.check(
            d.iter().all(|x| (0.0..=1.0).contains(x)),
            "curve_duty",
            "duties in [0, 1]",
            format!("{d:?}"),
        );
        v.check(
            d.windows(2).all(|w| w[1] > w[0]),
            "curve_duty",
            "strictly increasing duties",
            format!("{d:?}"),
        );
        v.check(
            t.iter().all(|x| x.is_finite() && *x >= 0.0),
            "curve_torque_n_m",
            "torques >= 0",
            format!("{t:?}"),
        );
        v.check(
            t.windows(2).all(|w| w[1] >= w[0]),
            "curve_torque_n_m",
            "non-decreasing torques",
            format!("{t:?}"),
        );
        v.positive("max_torque_n_m", self.max_torque_n_m);
        v.within("response_time_s", self.response_time_s, 0.0, 1.0);
        v.non_negative("hysteresis_n_m", self.hysteresis_n_m);
        v.check(
            (1..=65535).contains(&self.pwm_steps),
            "pwm_steps",
            "an integer in [1, 65535]",
            self.pwm_steps,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_camera_looks_forward_with_y_down() {
        let m = CameraMount {
            height_m: 0.495,
            ahead_of_rear_axle_m: 0.41,
            left_of_centre_m: 0.0,
            pitch_down_rad: 0.0,
            yaw_left_rad: 0.0,
            roll_rad: 0.0,
        };
        let w = m.walker_from_camera();
        let fwd = w.rotation * Vector3::z();
        let down = w.rotation * Vector3::y();
        let right = w.rotation * Vector3::x();
        assert!((fwd - Vector3::x()).norm() < 1e-12);
        assert!((down + Vector3::z()).norm() < 1e-12);
        assert!((right + Vector3::y()).norm() < 1e-12);
        // A point 2 m ahead on the optical axis is 2.41 m ahead of the axle at camera height.
        let p = w * nalgebra::Point3::new(0.0, 0.0, 2.0);
        assert!((p.coords - Vector3::new(2.41, 0.0, 0.495)).norm() < 1e-12);
    }

    #[test]
    fn pitching_down_sends_the_optical_axis_to_the_floor() {
        let m = CameraMount {
            height_m: 0.5,
            ahead_of_rear_axle_m: 0.0,
            left_of_centre_m: 0.0,
            pitch_down_rad: 0.3,
            yaw_left_rad: 0.2,
            roll_rad: 0.0,
        };
        let fwd = m.walker_from_camera().rotation * Vector3::z();
        assert!((fwd.z - (-0.3f64.sin())).abs() < 1e-12, "{fwd}");
        assert!(fwd.y > 0.0, "yaw left should point the axis left: {fwd}");
    }

    fn brakes() -> BrakeCalibration {
        BrakeCalibration {
            curve_duty: vec![0.0, 1.0],
            curve_torque_n_m: vec![0.068, 3.944],
            max_torque_n_m: 3.95,
            response_time_s: 0.035,
            hysteresis_n_m: 0.0,
            pwm_steps: 255,
        }
    }

    #[test]
    fn brake_curve_matches_the_thesis_line_and_inverts() {
        let b = brakes();
        // Thesis code: torque = 0.068 + 0.0152 * pwm, pwm 0..255.
        for pwm in [0.0, 10.0, 128.0, 255.0] {
            let t = b.torque_for_duty(pwm / 255.0);
            assert!((t - (0.068 + 0.0152 * pwm)).abs() < 1e-9, "{pwm} {t}");
            assert!((b.duty_for_torque(t) - pwm / 255.0).abs() < 1e-9);
        }
        assert_eq!(b.duty_for_torque(0.0), 0.0);
        assert_eq!(b.duty_for_torque(f64::NAN), 0.0);
        assert_eq!(b.duty_for_torque(100.0), 1.0);
        assert_eq!(b.torque_for_duty(-1.0), 0.068);
    }
}

/// What turns encoder counts into wheel travel: the part of `walker.toml` and `encoders.toml`
/// that dead reckoning needs, in one place so a dataset can carry it for another robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometryCalibration {
    pub counts_per_revolution: f64,
    pub wheel_diameter_left_m: f64,
    pub wheel_diameter_right_m: f64,
    /// Between the wheels' floor contact points.
    pub track_m: f64,
    pub sign_left: i8,
    pub sign_right: i8,
    pub counter_bits: u32,
    pub max_wheel_speed_m_per_s: f64,
}

impl OdometryCalibration {
    pub fn from_walker(walker: &WalkerCalibration, encoders: &EncoderCalibration) -> Self {
        OdometryCalibration {
            counts_per_revolution: encoders.counts_per_revolution,
            wheel_diameter_left_m: walker.wheels.rear_wheel_diameter_m,
            wheel_diameter_right_m: walker.wheels.rear_wheel_diameter_m,
            track_m: walker.wheels.rear_track_m,
            sign_left: encoders.sign_left,
            sign_right: encoders.sign_right,
            counter_bits: encoders.counter_bits,
            max_wheel_speed_m_per_s: encoders.max_wheel_speed_m_per_s,
        }
    }

    /// Ground travel of the left wheel per count (pi d / counts; eq. 4.9 with the diameter, not the radius).
    pub fn metres_per_count_left(&self) -> f64 {
        std::f64::consts::PI * self.wheel_diameter_left_m / self.counts_per_revolution
    }

    pub fn metres_per_count_right(&self) -> f64 {
        std::f64::consts::PI * self.wheel_diameter_right_m / self.counts_per_revolution
    }

    /// The signed difference `new - old` of two raw counter values, unwrapped at the counter width
    /// (the shortest way round), before the wheel's sign is applied.
    pub fn count_delta(&self, old: i64, new: i64) -> i64 {
        if self.counter_bits >= 64 {
            return new.wrapping_sub(old);
        }
        let modulus = 1i128 << self.counter_bits;
        let mut d = (new as i128 - old as i128).rem_euclid(modulus);
        if d >= modulus / 2 {
            d -= modulus;
        }
        d as i64
    }
}

impl Validate for OdometryCalibration {
    fn validate(&self, v: &mut Validator) {
        v.positive("counts_per_revolution", self.counts_per_revolution);
        v.within(
            "wheel_diameter_left_m",
            self.wheel_diameter_left_m,
            0.005,
            2.0,
        );
        v.within(
            "wheel_diameter_right_m",
            self.wheel_diameter_right_m,
            0.005,
            2.0,
        );
        v.within("track_m", self.track_m, 0.02, 5.0);
        check_counter(v, self.sign_left, self.sign_right, self.counter_bits);
        v.positive("max_wheel_speed_m_per_s", self.max_wheel_speed_m_per_s);
    }
}

#[cfg(test)]
mod odometry_tests {
    use super::*;

    fn odo(bits: u32) -> OdometryCalibration {
        OdometryCalibration {
            counts_per_revolution: 256.0,
            wheel_diameter_left_m: 0.204,
            wheel_diameter_right_m: 0.204,
            track_m: 0.64,
            sign_left: 1,
            sign_right: 1,
            counter_bits: bits,
            max_wheel_speed_m_per_s: 3.0,
        }
    }

    #[test]
    fn counter_deltas_unwrap_at_the_width() {
        let o = odo(16);
        assert_eq!(o.count_delta(65530, 4), 10);
        assert_eq!(o.count_delta(4, 65530), -10);
        assert_eq!(o.count_delta(100, 300), 200);
        let o = odo(32);
        assert_eq!(o.count_delta(u32::MAX as i64, 0), 1);
        assert_eq!(o.count_delta(-5, 5), 10);
        let o = odo(64);
        assert_eq!(o.count_delta(i64::MAX, i64::MIN), 1);
    }

    #[test]
    fn a_count_is_two_and_a_half_millimetres() {
        let mpc = odo(32).metres_per_count_left();
        assert!((mpc - 0.0025).abs() < 0.00001, "{mpc}");
    }
}
