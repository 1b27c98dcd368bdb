//! `[landmarks]` of `rollator.toml`: the AprilTag detector, the rules that reject unreliable
//! detections, and the range-bearing measurement noise the landmark filters assume.

use super::load::Validator;
use serde::{Deserialize, Serialize};

/// The tag families the apriltag library can detect, by the names it (and `family`) uses.
pub const TAG_FAMILIES: &[&str] = &[
    "tag36h11",
    "tag25h9",
    "tag16h5",
    "tagCircle21h7",
    "tagCircle49h12",
    "tagStandard41h12",
    "tagStandard52h13",
    "tagCustom48h12",
];

/// The AprilTag front-end's settings. Defaults suit the worlds' 0.165 m tag36h11 tags seen by
/// the Kinect's 640 x 480 RGB camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandmarkConfig {
    /// One of [`TAG_FAMILIES`].
    pub family: String,
    /// Edge of the tag's black square (what the library's pose estimate scales with).
    pub tag_size_m: f64,
    /// The library's `quad_decimate`: quads are searched on an image this many times smaller
    /// (faster; decoding still uses full resolution, but far tags are lost).
    pub decimation: f64,
    /// The library's `quad_sigma`: Gaussian blur before the quad search (0 = none).
    pub sigma: f64,
    pub threads: u32,
    /// The library's `refine_edges`: snap quad edges to the strongest gradient (better corners).
    pub refine_edges: bool,
    /// Bit errors corrected when decoding; also the largest accepted.
    pub max_hamming: u32,
    /// The library's confidence in the decoded bits; below it, a detection is noise or a blurred tag.
    pub min_decision_margin: f64,
    /// Largest object-space error of the pose estimate (m^2 summed over the corners' rays).
    pub max_pose_error: f64,
    /// Corners within this many pixels of the image edge: the tag may be cut and its pose wrong.
    pub min_border_px: u32,
    /// Range sigma = range_sigma_m + range_sigma_per_m * range.
    pub range_sigma_m: f64,
    pub range_sigma_per_m: f64,
    /// Bearing sigma = bearing_sigma_rad + bearing_sigma_per_m * range.
    pub bearing_sigma_rad: f64,
    pub bearing_sigma_per_m: f64,
    /// `[landmarks.regions]`: searching only where mapped tags should appear.
    pub regions: RegionConfig,
}

/// `[landmarks.regions]`: where the localizer has a map, each colour frame is searched only in
/// the rectangles where mapped tags should appear (projected through the pose and its
/// uncertainty), each at the decimation the tag's predicted size allows; the whole frame every
/// `full_search_interval_s` (to find new tags) and after a frame that found none of the tags
/// it expected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegionConfig {
    /// `false`: every frame is searched whole.
    pub enabled: bool,
    /// A whole-frame search at least this often (seconds of the frames' clock; 0 = every
    /// frame).
    pub full_search_interval_s: f64,
    /// The region holds the tag anywhere within this many standard deviations of its predicted
    /// position.
    pub sigmas: f64,
    /// A pose error no filter models (the mount, the frame's timing; a particle spread can be
    /// much smaller than the filter's error), added to the localizer's.
    pub min_position_sigma_m: f64,
    pub min_heading_sigma_rad: f64,
    /// A region is searched at the coarsest decimation (up to 4) that leaves the tag's smallest
    /// predicted side at least this many pixels.
    pub min_decimated_side_px: f64,
    /// Regions costing more than this fraction of a whole-frame search (the library's time goes
    /// with the pixels over the decimation squared): the whole frame is searched at once.
    pub max_cost_fraction: f64,
    /// Mapped tags predicted farther than this (m) are not searched for (the periodic
    /// whole-frame search still finds them).
    pub max_range_m: f64,
    /// Heights (m) a tag never detected may have its centre at; once detected its height is
    /// known.
    pub unseen_height_m: [f64; 2],
}

impl Default for RegionConfig {
    fn default() -> Self {
        RegionConfig {
            enabled: true,
            full_search_interval_s: 1.0,
            sigmas: 3.0,
            min_position_sigma_m: 0.05,
            min_heading_sigma_rad: 0.035,
            min_decimated_side_px: 12.0,
            max_cost_fraction: 0.5,
            max_range_m: 5.0,
            unseen_height_m: [0.0, 2.5],
        }
    }
}

impl RegionConfig {
    pub fn validate(&self, v: &mut Validator) {
        v.within(
            "full_search_interval_s",
            self.full_search_interval_s,
            0.0,
            3600.0,
        );
        v.within("sigmas", self.sigmas, 1.0, 10.0);
        v.within("min_position_sigma_m", self.min_position_sigma_m, 0.0, 10.0);
        v.within(
            "min_heading_sigma_rad",
            self.min_heading_sigma_rad,
            0.0,
            1.0,
        );
        v.within(
            "min_decimated_side_px",
            self.min_decimated_side_px,
            4.0,
            1000.0,
        );
        v.within("max_cost_fraction", self.max_cost_fraction, 0.0, 1.0);
        v.within("max_range_m", self.max_range_m, 0.5, 100.0);
        let [lo, hi] = self.unseen_height_m;
        v.check(
            lo.is_finite()
                && hi.is_finite()
                && lo <= hi
                && (-1.0..=10.0).contains(&lo)
                && hi <= 10.0,
            "unseen_height_m",
            "[low, high] with -1 <= low <= high <= 10",
            format!("{:?}", self.unseen_height_m),
        );
    }
}

impl Default for LandmarkConfig {
    fn default() -> Self {
        LandmarkConfig {
            family: "tag36h11".to_string(),
            tag_size_m: 0.165,
            decimation: 2.0,
            sigma: 0.0,
            threads: 1,
            refine_edges: true,
            max_hamming: 1,
            min_decision_margin: 30.0,
            max_pose_error: 1e-4,
            min_border_px: 4,
            range_sigma_m: 0.02,
            range_sigma_per_m: 0.02,
            bearing_sigma_rad: 0.01,
            bearing_sigma_per_m: 0.005,
            regions: RegionConfig::default(),
        }
    }
}

impl LandmarkConfig {
    /// Records every problem of the section under the validator's current key path.
    pub fn validate(&self, v: &mut Validator) {
        v.check(
            TAG_FAMILIES.contains(&self.family.as_str()),
            "family",
            &format!("one of {}", TAG_FAMILIES.join(", ")),
            format!("\"{}\"", self.family),
        );
        v.within("tag_size_m", self.tag_size_m, 0.005, 5.0);
        v.within("decimation", self.decimation, 1.0, 8.0);
        v.within("sigma", self.sigma, 0.0, 10.0);
        v.check(
            (1..=64).contains(&self.threads),
            "threads",
            "an integer in [1, 64]",
            self.threads,
        );
        // The library's decoding table grows steeply with the corrected bits (3 is already
        // hundreds of MB for the large families).
        v.check(
            self.max_hamming <= 3,
            "max_hamming",
            "an integer in [0, 3]",
            self.max_hamming,
        );
        v.within("min_decision_margin", self.min_decision_margin, 0.0, 1000.0);
        v.positive("max_pose_error", self.max_pose_error);
        v.check(
            self.min_border_px <= 1000,
            "min_border_px",
            "an integer in [0, 1000]",
            self.min_border_px,
        );
        // The filters invert the covariance: the constant parts must be positive.
        v.positive("range_sigma_m", self.range_sigma_m);
        v.non_negative("range_sigma_per_m", self.range_sigma_per_m);
        v.positive("bearing_sigma_rad", self.bearing_sigma_rad);
        v.non_negative("bearing_sigma_per_m", self.bearing_sigma_per_m);
        v.section("regions", |v| self.regions.validate(v));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(c: &LandmarkConfig) -> Vec<String> {
        let mut v = Validator::new();
        v.section("landmarks", |v| c.validate(v));
        match v.finish(std::path::Path::new("rollator.toml"), "") {
            Ok(()) => Vec::new(),
            Err(e) => e.to_string().lines().map(String::from).collect(),
        }
    }

    #[test]
    fn defaults_are_valid() {
        assert!(problems(&LandmarkConfig::default()).is_empty());
    }

    #[test]
    fn an_unknown_family_names_the_key_and_the_accepted_names() {
        let c = LandmarkConfig {
            family: "tag99h1".into(),
            ..LandmarkConfig::default()
        };
        let p = problems(&c);
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(p[0].contains("landmarks.family"), "{}", p[0]);
        assert!(
            p[0].contains("tag36h11") && p[0].contains("tagStandard41h12"),
            "{}",
            p[0]
        );
        assert!(p[0].contains("tag99h1"), "{}", p[0]);
    }

    #[test]
    fn bad_numbers_are_each_reported() {
        let c = LandmarkConfig {
            tag_size_m: 0.0,
            decimation: 0.5,
            threads: 0,
            max_hamming: 7,
            max_pose_error: f64::NAN,
            range_sigma_m: 0.0,
            bearing_sigma_per_m: -1.0,
            ..LandmarkConfig::default()
        };
        let p = problems(&c).join("\n");
        for key in [
            "tag_size_m",
            "decimation",
            "threads",
            "max_hamming",
            "max_pose_error",
            "range_sigma_m",
            "bearing_sigma_per_m",
        ] {
            assert!(p.contains(&format!("landmarks.{key}")), "{key}: {p}");
        }
    }
}
