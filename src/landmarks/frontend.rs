//! From RGB (and depth) frames to range-bearing observations of tags in the walker frame.
//!
//! Steps per frame: grey conversion, the library's detector with its pose estimate, screening
//! ([`screen`]: decoding quality, duplicates, image border, pose sanity), depth refinement of
//! the range at the tag centre, and the change to the walker frame, where the range is
//! horizontal (the landmark map is 2-D).

use super::detect::{
    check_config, rgb_to_gray_regions_into, GrayImage, Region, TagDetection, TagDetector,
};
use super::regions::{RegionPlan, RegionPlanner, TagForecast, TagPrior};
use super::LandmarkError;
use crate::config::{KinectCalibration, LandmarkConfig, Validate, Validator};
use crate::geometry::Pose3;
use crate::sensors::{DepthFrame, DepthImage, LandmarkObservation, RgbFrame};
use nalgebra::{Point3, Vector3};
use serde::Serialize;
use std::collections::HashMap;
use std::path::Path;

/// Tolerance on the rotation's determinant and orthonormality.
const ROTATION_TOLERANCE: f64 = 1e-6;
/// A depth reading further than this fraction from the pose's z is not the tag (an occluder, a
/// wrong return): the pose's range is kept.
const DEPTH_CONSISTENCY: f64 = 0.15;
/// Half the side of the depth window at the tag centre (5 x 5 pixels), shrunk for far tags so
/// the window stays inside the tag's inner half.
const DEPTH_WINDOW_HALF_PX: i64 = 2;
/// The largest half side the window grows to when it holds too few valid depths.
const DEPTH_WINDOW_MAX_HALF_PX: i64 = 8;
/// Fewer valid depths than this in the window: no depth for the tag.
const MIN_DEPTH_SAMPLES: usize = 3;
/// Half the span a detected tag's remembered height is searched over (its detections' mean,
/// give or take the pose estimate's and the mount's errors), metres.
const KNOWN_HEIGHT_HALF_SPAN_M: f64 = 0.06;
/// The foreshortening last seen, scaled by this: the view turns a little between frames.
const FORESHORTENING_MARGIN: f64 = 0.8;

/// What the front-end remembers of a tag it has accepted.
#[derive(Debug, Clone, Copy, Default)]
struct Remembered {
    height_sum_m: f64,
    detections: u32,
    /// The last detection's shortest side over a facing tag's side at its depth.
    foreshortening: f64,
}

/// How the frames were searched (see `[landmarks.regions]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SearchCounts {
    /// Frames searched whole.
    pub whole_frames: u64,
    /// Frames searched in predicted regions only.
    pub region_frames: u64,
    /// Frames in which no mapped tag was expected in view: nothing searched.
    pub idle_frames: u64,
    /// Regions searched, over all region frames.
    pub regions: u64,
    /// Pixels searched in regions, over all region frames.
    pub region_pixels: u64,
    /// Region frames that found none of the tags they expected: the next frame is searched whole.
    pub lost: u64,
}

impl SearchCounts {
    pub fn add(&mut self, o: &SearchCounts) {
        self.whole_frames += o.whole_frames;
        self.region_frames += o.region_frames;
        self.idle_frames += o.idle_frames;
        self.regions += o.regions;
        self.region_pixels += o.region_pixels;
        self.lost += o.lost;
    }
}

/// Why a detection is not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// More bits corrected than `max_hamming`.
    Hamming,
    /// `decision_margin` below `min_decision_margin`.
    DecisionMargin,
    /// The id was decoded more than once in the frame: which one is the landmark is ambiguous.
    DuplicateId,
    /// A corner within `min_border_px` of the image edge (or not finite): the tag may be cut.
    NearBorder,
    /// Intrinsics were known but the library gave no pose.
    NoPose,
    /// The pose's rotation is not a rotation (det != +1, not orthonormal, or not finite).
    BadRotation,
    /// The pose's object-space error above `max_pose_error`.
    PoseError,
    /// The tag is not in front of the camera, or its range is not a positive finite number.
    BadRange,
}

impl Rejection {
    pub fn name(&self) -> &'static str {
        match self {
            Rejection::Hamming => "hamming",
            Rejection::DecisionMargin => "decision_margin",
            Rejection::DuplicateId => "duplicate_id",
            Rejection::NearBorder => "near_border",
            Rejection::NoPose => "no_pose",
            Rejection::BadRotation => "bad_rotation",
            Rejection::PoseError => "pose_error",
            Rejection::BadRange => "bad_range",
        }
    }

    /// For a person checking the tags on their walls.
    pub fn describe(&self, config: &LandmarkConfig) -> String {
        match self {
            Rejection::Hamming => format!("more than {} bit errors", config.max_hamming),
            Rejection::DecisionMargin => format!(
                "decision margin below {} (blurred, dim or not a tag)",
                config.min_decision_margin
            ),
            Rejection::DuplicateId => "the same id more than once in the image".to_string(),
            Rejection::NearBorder => format!(
                "a corner within {} px of the image edge (the tag may be cut)",
                config.min_border_px
            ),
            Rejection::NoPose => "no pose estimate".to_string(),
            Rejection::BadRotation => "the pose's rotation is not a rotation".to_string(),
            Rejection::PoseError => format!("pose error above {}", config.max_pose_error),
            Rejection::BadRange => "not in front of the camera at a finite range".to_string(),
        }
    }
}

/// How many detections (or frames) each rule turned away, and how the depth refinement went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RejectionCounts {
    pub hamming: u64,
    pub decision_margin: u64,
    pub duplicate_id: u64,
    pub near_border: u64,
    pub no_pose: u64,
    pub bad_rotation: u64,
    pub pose_error: u64,
    pub bad_range: u64,
    /// Frames whose RGB image could not be used (size other than the calibration's, data not
    /// `width * height * 3` bytes, too small): no detections at all.
    pub bad_image: u64,
    /// Frames whose depth image could not be used (size other than the calibration's, wrong
    /// length): their tags keep the pose's range.
    pub bad_depth: u64,
    /// Accepted tags without enough valid depth at their centre: the pose's range kept.
    pub depth_missing: u64,
    /// Accepted tags whose depth disagreed with the pose by more than 15%: the pose's range kept.
    pub depth_inconsistent: u64,
    /// Accepted tags whose range came from the depth image.
    pub depth_refined: u64,
    /// Detections turned into observations.
    pub accepted: u64,
}

impl RejectionCounts {
    pub fn count(&mut self, r: Rejection) {
        *match r {
            Rejection::Hamming => &mut self.hamming,
            Rejection::DecisionMargin => &mut self.decision_margin,
            Rejection::DuplicateId => &mut self.duplicate_id,
            Rejection::NearBorder => &mut self.near_border,
            Rejection::NoPose => &mut self.no_pose,
            Rejection::BadRotation => &mut self.bad_rotation,
            Rejection::PoseError => &mut self.pose_error,
            Rejection::BadRange => &mut self.bad_range,
        } += 1;
    }

    /// Detections rejected by any rule (frames and depth outcomes not included).
    pub fn rejected(&self) -> u64 {
        self.hamming
            + self.decision_margin
            + self.duplicate_id
            + self.near_border
            + self.no_pose
            + self.bad_rotation
            + self.pose_error
            + self.bad_range
    }

    pub fn add(&mut self, o: &RejectionCounts) {
        self.hamming += o.hamming;
        self.decision_margin += o.decision_margin;
        self.duplicate_id += o.duplicate_id;
        self.near_border += o.near_border;
        self.no_pose += o.no_pose;
        self.bad_rotation += o.bad_rotation;
        self.pose_error += o.pose_error;
        self.bad_range += o.bad_range;
        self.bad_image += o.bad_image;
        self.bad_depth += o.bad_depth;
        self.depth_missing += o.depth_missing;
        self.depth_inconsistent += o.depth_inconsistent;
        self.depth_refined += o.depth_refined;
        self.accepted += o.accepted;
    }
}

/// The rules of [`Rejection`] applied to one image's detections (`width` x `height` px), one
/// verdict per detection, `None` = keep. Each detection gets the first rule it fails, in the
/// order hamming, decision margin, duplicate id, border, pose (no pose, rotation, error, in
/// front of the camera). Duplicates are counted among the detections whose decoding passed
/// (a low-margin ghost does not hide a real tag), and every detection of a duplicated id is
/// rejected. With `need_pose` false (no intrinsics known) the pose rules are skipped.
pub fn screen(
    config: &LandmarkConfig,
    detections: &[TagDetection],
    width: usize,
    height: usize,
    need_pose: bool,
) -> Vec<Option<Rejection>> {
    let decoding = |d: &TagDetection| {
        if d.hamming > config.max_hamming {
            Some(Rejection::Hamming)
        } else if d.decision_margin >= config.min_decision_margin {
            None
        } else {
            // Also a NaN margin.
            Some(Rejection::DecisionMargin)
        }
    };
    let mut verdicts: Vec<Option<Rejection>> = detections.iter().map(decoding).collect();
    let mut seen: HashMap<u32, usize> = HashMap::new();
    for (d, v) in detections.iter().zip(&verdicts) {
        if v.is_none() {
            *seen.entry(d.id).or_default() += 1;
        }
    }
    let (w, h, b) = (width as f64, height as f64, config.min_border_px as f64);
    for (d, v) in detections.iter().zip(verdicts.iter_mut()) {
        if v.is_some() {
            continue;
        }
        let inside = d.corners.iter().all(|&[x, y]| {
            x.is_finite() && y.is_finite() && x >= b && y >= b && x <= w - b && y <= h - b
        });
        *v = if seen.get(&d.id).copied().unwrap_or(0) > 1 {
            Some(Rejection::DuplicateId)
        } else if !inside {
            Some(Rejection::NearBorder)
        } else if !need_pose {
            None
        } else {
            match &d.pose {
                None => Some(Rejection::NoPose),
                Some(p) if !p.is_rotation(ROTATION_TOLERANCE) => Some(Rejection::BadRotation),
                Some(p) if p.error.is_nan() || p.error > config.max_pose_error => {
                    Some(Rejection::PoseError)
                }
                Some(p) if p.translation().z > 0.0 && p.translation().norm().is_finite() => None,
                Some(_) => Some(Rejection::BadRange),
            }
        };
    }
    verdicts
}

/// Range (horizontal, m) and bearing (rad, counter-clockwise from walker +x) of a point given in
/// the camera frame; `None` unless both are finite and the range positive.
pub fn walker_range_bearing(
    walker_from_camera: &Pose3,
    camera_point: &Vector3<f64>,
) -> Option<(f64, f64)> {
    let q = walker_from_camera * Point3::from(*camera_point);
    let range = q.x.hypot(q.y);
    let bearing = q.y.atan2(q.x);
    (range.is_finite() && range > 0.0 && bearing.is_finite()).then_some((range, bearing))
}

/// A detection that was not used, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RejectedTag {
    pub detection: TagDetection,
    pub reason: Rejection,
}

/// What one RGB frame gave.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameTags {
    /// One per accepted detection, in the same order as `detections`.
    pub observations: Vec<LandmarkObservation>,
    /// The accepted detections.
    pub detections: Vec<TagDetection>,
    /// The rest, with their reasons.
    pub rejects: Vec<RejectedTag>,
    /// This frame's counts.
    pub rejected: RejectionCounts,
    /// How this frame was searched.
    pub search: SearchCounts,
}

/// Turns Kinect frames into landmark observations. The RGB and depth cameras are taken to share
/// the mount's optical centre and axes (as the simulator renders them; the real Kinect's 2.5 cm
/// between them is ignored), each with its own intrinsics.
#[derive(Debug)]
pub struct TagFrontEnd {
    detector: TagDetector,
    kinect: KinectCalibration,
    walker_from_camera: Pose3,
    gray: GrayImage,
    counts: RejectionCounts,
    planner: RegionPlanner,
    /// Per id, from its accepted detections.
    remembered: HashMap<u32, Remembered>,
    /// The time of the last whole-frame search.
    last_whole_t: Option<f64>,
    /// Found in the last frame searched: the tags being tracked.
    tracked: Vec<u32>,
    /// The last region search found none of the tracked tags it expected.
    lost: bool,
    search: SearchCounts,
}

impl TagFrontEnd {
    pub fn new(config: &LandmarkConfig, kinect: &KinectCalibration) -> Result<Self, LandmarkError> {
        check_config(config)?;
        let mut v = Validator::new();
        kinect.validate(&mut v);
        v.finish(Path::new("kinect calibration"), "")
            .map_err(|e| LandmarkError::Config(e.to_string()))?;
        let walker_from_camera = kinect.mount.walker_from_camera();
        Ok(TagFrontEnd {
            detector: TagDetector::new(config)?,
            kinect: *kinect,
            walker_from_camera,
            gray: GrayImage::default(),
            counts: RejectionCounts::default(),
            planner: RegionPlanner::new(config, &kinect.rgb, &walker_from_camera),
            remembered: HashMap::new(),
            last_whole_t: None,
            tracked: Vec::new(),
            lost: false,
            search: SearchCounts::default(),
        })
    }

    /// The counts over every frame observed so far.
    pub fn counts(&self) -> &RejectionCounts {
        &self.counts
    }

    pub fn config(&self) -> &LandmarkConfig {
        self.detector.config()
    }

    /// The tags of one RGB frame, their ranges refined by `depth` where it is usable. Bad input
    /// gives an empty result and a count, never a panic.
    pub fn observe(&mut self, rgb: &RgbFrame, depth: Option<&DepthFrame>) -> FrameTags {
        self.observe_forecast(rgb, depth, None)
    }

    /// How the frames have been searched so far.
    pub fn search_counts(&self) -> &SearchCounts {
        &self.search
    }

    /// [`Self::observe`], searching only where `forecasts` (the mapped tags as the walker
    /// expects to see them) say tags are, when `[landmarks.regions]` is enabled and no
    /// whole-frame search is due. `None`: no map or no pose, the whole frame is searched.
    pub fn observe_forecast(
        &mut self,
        rgb: &RgbFrame,
        depth: Option<&DepthFrame>,
        forecasts: Option<&[TagForecast]>,
    ) -> FrameTags {
        let mut out = FrameTags::default();
        self.observe_into(rgb, depth, forecasts, &mut out);
        self.counts.add(&out.rejected);
        self.search.add(&out.search);
        out
    }

    /// What to search: `None` for the whole frame.
    fn plan(&self, t: f64, forecasts: Option<&[TagForecast]>) -> Option<RegionPlan> {
        let config = &self.detector.config().regions;
        // Also due when the clock went back or is not a number.
        let due = self
            .last_whole_t
            .is_none_or(|t0| !(0.0..config.full_search_interval_s).contains(&(t - t0)));
        let forecasts = forecasts.filter(|_| config.enabled && !due && !self.lost)?;
        let plan = self.planner.plan(forecasts, |id| self.prior(id));
        (!plan.whole_frame).then_some(plan)
    }

    /// What the accepted detections of a tag tell: their mean height, the last one's
    /// foreshortening.
    fn prior(&self, id: u32) -> Option<TagPrior> {
        let r = self.remembered.get(&id)?;
        Some(TagPrior {
            height_m: r.height_sum_m / r.detections as f64,
            height_half_span_m: KNOWN_HEIGHT_HALF_SPAN_M,
            foreshortening: FORESHORTENING_MARGIN * r.foreshortening,
        })
    }

    /// Remembers an accepted detection of a tag whose centre is at `p` in the camera frame.
    fn remember(&mut self, d: &TagDetection, p: &Vector3<f64>) {
        let z = (self.walker_from_camera * Point3::from(*p)).z;
        let k = &self.kinect.rgb;
        let facing_px = k.fx_px.min(k.fy_px) * self.detector.config().tag_size_m / p.z;
        let shortest = (0..4)
            .map(|i| {
                let (a, b) = (d.corners[i], d.corners[(i + 1) % 4]);
                (a[0] - b[0]).hypot(a[1] - b[1])
            })
            .fold(f64::INFINITY, f64::min);
        let foreshortening = shortest / facing_px;
        if !(z.is_finite() && foreshortening.is_finite()) {
            return;
        }
        let r = self.remembered.entry(d.id).or_default();
        r.height_sum_m += z;
        r.detections += 1;
        r.foreshortening = foreshortening.clamp(0.05, 1.0);
    }

    fn observe_into(
        &mut self,
        rgb: &RgbFrame,
        depth: Option<&DepthFrame>,
        forecasts: Option<&[TagForecast]>,
        out: &mut FrameTags,
    ) {
        let k = self.kinect.rgb;
        let (w, h) = (rgb.image.width, rgb.image.height);
        if (w, h) != (k.width_px as usize, k.height_px as usize) {
            out.rejected.bad_image += 1;
            return;
        }
        let plan = self.plan(rgb.t, forecasts);
        let whole = [Region::whole(
            w,
            h,
            self.detector.config().decimation as f32,
        )];
        let regions: &[Region] = plan.as_ref().map_or(&whole, |p| &p.regions);
        if rgb_to_gray_regions_into(&rgb.image, regions, &mut self.gray).is_err() {
            out.rejected.bad_image += 1;
            return;
        }
        let Ok(view) = self.gray.view() else {
            out.rejected.bad_image += 1;
            return;
        };
        let mut found = Vec::new();
        for r in regions {
            // Regions lie inside the image (planned so, and checked by the grey conversion).
            if let Ok(mut f) = self.detector.detect_region(&view, r, Some(&k)) {
                found.append(&mut f);
            }
        }
        match &plan {
            None => {
                out.search.whole_frames += 1;
                self.last_whole_t = Some(rgb.t);
                self.lost = false;
            }
            Some(p) => {
                if p.regions.is_empty() {
                    out.search.idle_frames += 1;
                } else {
                    out.search.region_frames += 1;
                    out.search.regions += p.regions.len() as u64;
                    out.search.region_pixels += p.area() as u64;
                }
                // Lost: tags found last frame were expected again and none of the expected
                // was found. (A mapped tag never found, say behind a wall, does not count.)
                let was_tracked = p.expected.iter().any(|id| self.tracked.contains(id));
                let any_expected = found.iter().any(|d| p.expected.contains(&d.id));
                if was_tracked && !any_expected {
                    out.search.lost += 1;
                    self.lost = true;
                }
            }
        }
        if !regions.is_empty() {
            self.tracked.clear();
            self.tracked.extend(found.iter().map(|d| d.id));
        }
        let verdicts = screen(self.detector.config(), &found, w, h, true);
        let depth = match depth.map(|d| &d.image) {
            Some(d) if self.depth_usable(d) => Some(d),
            Some(_) => {
                out.rejected.bad_depth += 1;
                None
            }
            None => None,
        };
        for (d, verdict) in found.into_iter().zip(verdicts) {
            let reject = |out: &mut FrameTags, d: TagDetection, reason: Rejection| {
                out.rejected.count(reason);
                out.rejects.push(RejectedTag {
                    detection: d,
                    reason,
                });
            };
            if let Some(reason) = verdict {
                reject(out, d, reason);
                continue;
            }
            let Some(mut p) = d.pose.as_ref().map(|p| p.translation()) else {
                reject(out, d, Rejection::NoPose);
                continue;
            };
            if let Some(depth) = depth {
                match self.depth_at(depth, &p) {
                    Some(z) if (z - p.z).abs() <= DEPTH_CONSISTENCY * p.z => {
                        p *= z / p.z;
                        out.rejected.depth_refined += 1;
                    }
                    Some(_) => out.rejected.depth_inconsistent += 1,
                    None => out.rejected.depth_missing += 1,
                }
            }
            match walker_range_bearing(&self.walker_from_camera, &p) {
                Some((range, bearing)) => {
                    self.remember(&d, &p);
                    out.observations.push(LandmarkObservation {
                        t: rgb.t,
                        id: d.id,
                        range,
                        bearing,
                    });
                    out.detections.push(d);
                    out.rejected.accepted += 1;
                }
                None => reject(out, d, Rejection::BadRange),
            }
        }
    }

    fn depth_usable(&self, d: &DepthImage) -> bool {
        let k = &self.kinect.depth.intrinsics;
        (d.width, d.height) == (k.width_px as usize, k.height_px as usize)
            && d.width.checked_mul(d.height) == Some(d.metres.len())
    }

    /// The median of the valid depths in a small window around where the camera-frame point `p`
    /// projects into the depth image, if there are enough of them. The window is 5 x 5 px,
    /// smaller for far tags (it stays in the tag's inner half); when it holds too few valid
    /// depths (a decimated depth image has one pixel in k x k) it grows, still within the
    /// inner half, up to 17 x 17.
    fn depth_at(&self, depth: &DepthImage, p: &Vector3<f64>) -> Option<f64> {
        let k = &self.kinect.depth.intrinsics;
        if p.z.is_nan() || p.z <= 0.0 {
            return None;
        }
        let u = (k.fx_px * p.x / p.z + k.cx_px).round();
        let v = (k.fy_px * p.y / p.z + k.cy_px).round();
        let on_image = |c: f64, n: usize| c.is_finite() && c >= 0.0 && c < n as f64;
        if !(on_image(u, depth.width) && on_image(v, depth.height)) {
            return None;
        }
        let (u, v) = (u as i64, v as i64);
        // The tag's inner half spans size / 4 either side of the centre.
        let quarter_px = k.fx_px.min(k.fy_px) * self.detector.config().tag_size_m / (4.0 * p.z);
        let inner = quarter_px
            .floor()
            .clamp(0.0, DEPTH_WINDOW_MAX_HALF_PX as f64) as i64;
        let mut values: Vec<f64> = Vec::new();
        let mut half = inner.min(DEPTH_WINDOW_HALF_PX);
        loop {
            values.clear();
            for y in (v - half).max(0)..=v + half {
                for x in (u - half).max(0)..=u + half {
                    if let Some(z) = depth.at(x as usize, y as usize) {
                        values.push(z as f64);
                    }
                }
            }
            let wanted = MIN_DEPTH_SAMPLES.min(((2 * inner + 1) * (2 * inner + 1)) as usize);
            if values.len() >= wanted {
                break;
            }
            if half >= inner {
                return None;
            }
            half += 1;
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        Some(if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::landmarks::TagPose;
    use nalgebra::{Matrix3, UnitQuaternion};

    fn det(id: u32, x: f64, margin: f64) -> TagDetection {
        let s = 20.0;
        TagDetection {
            id,
            hamming: 0,
            decision_margin: margin,
            corners: [
                [x - s, 100.0 + s],
                [x + s, 100.0 + s],
                [x + s, 100.0 - s],
                [x - s, 100.0 - s],
            ],
            center: [x, 100.0],
            pose: Some(TagPose {
                camera_from_tag: Pose3::from_parts(
                    Vector3::new(0.0, 0.0, 2.0).into(),
                    UnitQuaternion::identity(),
                ),
                rotation: Matrix3::identity(),
                error: 1e-6,
            }),
        }
    }

    #[test]
    fn each_rule_rejects_and_is_named() {
        let c = LandmarkConfig::default();
        let mut dets = vec![
            det(1, 100.0, 80.0),
            det(2, 200.0, 10.0),
            det(3, 300.0, 80.0),
            det(3, 400.0, 80.0),
            det(4, 630.0, 80.0),
            det(5, 100.0, 80.0),
            det(6, 100.0, 80.0),
            det(7, 100.0, 80.0),
            det(8, 100.0, 80.0),
            // A ghost of id 1 with a poor margin does not make id 1 a duplicate.
            det(1, 500.0, 5.0),
            det(9, 100.0, 80.0),
        ];
        dets[5].hamming = 2;
        dets[6].pose = None;
        dets[7].pose.as_mut().unwrap().rotation[(0, 0)] = -1.0;
        dets[8].pose.as_mut().unwrap().error = 0.1;
        dets[10]
            .pose
            .as_mut()
            .unwrap()
            .camera_from_tag
            .translation
            .vector
            .z = -2.0;
        let v = screen(&c, &dets, 640, 480, true);
        use Rejection::*;
        assert_eq!(
            v,
            vec![
                None,
                Some(DecisionMargin),
                Some(DuplicateId),
                Some(DuplicateId),
                Some(NearBorder),
                Some(Hamming),
                Some(NoPose),
                Some(BadRotation),
                Some(PoseError),
                Some(DecisionMargin),
                Some(BadRange),
            ]
        );
        // Without intrinsics only the pose rules go.
        let v = screen(&c, &dets, 640, 480, false);
        assert_eq!((v[6], v[7], v[8], v[10]), (None, None, None, None));
        let mut counts = RejectionCounts::default();
        v.iter().flatten().for_each(|r| counts.count(*r));
        assert_eq!(counts.duplicate_id, 2);
        assert_eq!(counts.rejected(), 6);
        assert_eq!(
            serde_json::to_string(&DuplicateId).unwrap(),
            "\"duplicate_id\""
        );
        assert_eq!(DuplicateId.name(), "duplicate_id");
    }

    #[test]
    fn the_front_end_is_send() {
        fn send<T: Send>() {}
        send::<TagFrontEnd>();
    }

    #[test]
    fn range_is_horizontal_and_bearing_counter_clockwise() {
        let m = crate::config::CameraMount {
            height_m: 0.5,
            ahead_of_rear_axle_m: 0.4,
            left_of_centre_m: 0.0,
            pitch_down_rad: 0.0,
            yaw_left_rad: 0.0,
            roll_rad: 0.0,
        };
        let wc = m.walker_from_camera();
        // 2 m ahead, 1 m to the left (camera -x), 0.3 m up (camera -y).
        let (r, b) = walker_range_bearing(&wc, &Vector3::new(-1.0, -0.3, 2.0)).unwrap();
        assert!((r - 2.4f64.hypot(1.0)).abs() < 1e-12, "{r}");
        assert!((b - 1.0f64.atan2(2.4)).abs() < 1e-12, "{b}");
        assert!(walker_range_bearing(&wc, &Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
        assert!(walker_range_bearing(&wc, &Vector3::new(0.0, 0.0, -0.4)).is_none());
    }
}
