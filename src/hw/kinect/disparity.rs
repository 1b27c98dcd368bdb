//! Raw 11-bit Kinect disparity <-> depth in metres.
//!
//! The formula is the common linear-in-inverse-depth fit (Nicolas Burrus's calibration, also used
//! by ROS's `openni`/`freenect` stacks):
//!
//! ```text
//! z = 1 / (A * raw + B),   A = -0.0030711016 1/m,  B = 3.3309495161 1/m
//! ```
//!
//! It is a fit to one device; against a calibrated Kinect it is typically within about 1 % of the
//! true depth over 0.5-4 m (the sensor's own noise at 4 m is of the same order). Because `1/z` is
//! linear in `raw`, one raw step changes `1/z` by `|A|`: the quantisation step in depth is
//! `|A| * z^2` (about 2 mm at 0.8 m, 49 mm at 4 m), and rounding to the nearest step errs by at
//! most half of that, i.e. `|1/z' - 1/z| <= |A| / 2`.
//!
//! `raw == 2047` (`FREENECT_DEPTH_RAW_NO_VALUE`) is "no return" and maps to 0.0, as does every
//! raw value at which the fit's denominator is not positive (`raw >= 1085`, i.e. beyond the fit).

/// `A` of `z = 1 / (A * raw + B)`, 1/m per raw step.
pub const DISPARITY_A: f64 = -0.003_071_101_6;
/// `B` of `z = 1 / (A * raw + B)`, 1/m.
pub const DISPARITY_B: f64 = 3.330_949_516_1;
/// `FREENECT_DEPTH_RAW_NO_VALUE` (libfreenect.h line 51): the pixel has no return.
pub const RAW_NO_RETURN: u16 = 2047;
/// The largest raw value with a positive denominator (z about 533 m); larger depths clamp here.
pub const RAW_MAX_VALID: u16 = 1084;

/// Depth in metres of a raw 11-bit disparity; 0.0 for "no return" and values outside the fit.
pub fn raw_to_metres(raw: u16) -> f32 {
    if raw > RAW_MAX_VALID {
        return 0.0;
    }
    let inv = DISPARITY_A * f64::from(raw) + DISPARITY_B;
    if inv <= 0.0 {
        return 0.0;
    }
    (1.0 / inv) as f32
}

/// [`raw_to_metres`] for every 11-bit value, so that a frame's 307,200 pixels are looked up
/// rather than divided (a division per pixel took 3 ms a frame in the driver's callback).
#[derive(Clone)]
pub struct DepthTable(Box<[f32; 2048]>);

impl DepthTable {
    pub fn new() -> Self {
        let mut t = Box::new([0.0f32; 2048]);
        for (raw, z) in t.iter_mut().enumerate() {
            *z = raw_to_metres(raw as u16);
        }
        DepthTable(t)
    }

    /// The same as [`raw_to_metres`] (values beyond 11 bits are no return too).
    pub fn metres(&self, raw: u16) -> f32 {
        self.0.get(usize::from(raw)).copied().unwrap_or(0.0)
    }
}

impl Default for DepthTable {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for DepthTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("DepthTable")
    }
}

/// The raw disparity nearest to depth `z` (metres), the inverse of [`raw_to_metres`]: 0.0,
/// negative and non-finite depths give [`RAW_NO_RETURN`]; depths nearer than `raw_to_metres(0)`
/// (about 0.30 m) clamp to 0 and farther than `raw_to_metres(RAW_MAX_VALID)` to `RAW_MAX_VALID`.
pub fn metres_to_raw(z: f32) -> u16 {
    if !z.is_finite() || z <= 0.0 {
        return RAW_NO_RETURN;
    }
    let raw = ((1.0 / f64::from(z)) - DISPARITY_B) / DISPARITY_A;
    raw.round().clamp(0.0, f64::from(RAW_MAX_VALID)) as u16
}

/// The depth quantisation step at depth `z`: `|A| * z^2` metres per raw step.
pub fn quantisation_step_m(z: f64) -> f64 {
    DISPARITY_A.abs() * z * z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_return_is_zero_and_back() {
        assert_eq!(raw_to_metres(RAW_NO_RETURN), 0.0);
        assert_eq!(raw_to_metres(2048), 0.0);
        assert_eq!(raw_to_metres(u16::MAX), 0.0);
        assert_eq!(raw_to_metres(RAW_MAX_VALID + 1), 0.0);
        assert_eq!(metres_to_raw(0.0), RAW_NO_RETURN);
        assert_eq!(metres_to_raw(-1.0), RAW_NO_RETURN);
        assert_eq!(metres_to_raw(f32::NAN), RAW_NO_RETURN);
        assert_eq!(metres_to_raw(f32::INFINITY), RAW_NO_RETURN);
    }

    #[test]
    fn the_table_is_the_formula_for_every_raw_value() {
        let table = DepthTable::new();
        for raw in 0..=u16::MAX {
            assert_eq!(
                table.metres(raw).to_bits(),
                raw_to_metres(raw).to_bits(),
                "{raw}"
            );
        }
    }

    #[test]
    fn known_values() {
        // 1 / 3.3309495161
        assert!((raw_to_metres(0) - 0.300_214).abs() < 1e-5);
        // 1 / (3.3309495161 - 0.0030711016 * 600) = 1 / 1.48828855
        assert!((raw_to_metres(600) - 0.671_913).abs() < 1e-5);
        // 1 / (3.3309495161 - 0.0030711016 * 1000) = 1 / 0.25984792
        assert!((raw_to_metres(1000) - 3.848_359).abs() < 1e-4);
        assert_eq!(metres_to_raw(1.0), 759); // (3.33095 - 1) / 0.0030711 = 758.9
        assert_eq!(metres_to_raw(2.0), 922); // 921.8
        assert_eq!(metres_to_raw(0.1), 0);
        assert_eq!(metres_to_raw(1000.0), RAW_MAX_VALID);
    }

    #[test]
    fn monotonic_over_the_valid_range() {
        let mut prev = 0.0;
        for raw in 0..=RAW_MAX_VALID {
            let z = raw_to_metres(raw);
            assert!(z > prev, "raw {raw}: {z} <= {prev}");
            prev = z;
        }
    }

    #[test]
    fn round_trip_within_half_a_step() {
        for raw in 0..=RAW_MAX_VALID {
            assert_eq!(metres_to_raw(raw_to_metres(raw)), raw);
        }
        let mut z = 0.31f32;
        while z < 10.0 {
            let back = f64::from(raw_to_metres(metres_to_raw(z)));
            let err = (1.0 / back - 1.0 / f64::from(z)).abs();
            assert!(err <= DISPARITY_A.abs() / 2.0 + 1e-6, "z {z}: {back}");
            assert!((back - f64::from(z)).abs() <= quantisation_step_m(back.max(f64::from(z))));
            z += 0.0137;
        }
    }
}
