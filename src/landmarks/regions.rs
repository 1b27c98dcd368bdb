//! Where to look for tags in a colour frame: each mapped tag's predicted image rectangle, from
//! its position in the walker frame, that position's uncertainty (the pose's and the map's), the
//! tag's height (remembered from earlier detections) and the camera mount; searched at the
//! coarsest decimation the predicted tag size allows.
//!
//! Searching a few such rectangles instead of the whole frame is what brings detection from
//! several milliseconds to about one (docs/LANDMARKS.md, "Predicted regions").

use super::detect::{Region, MIN_IMAGE_SIDE_PX};
use crate::config::{LandmarkConfig, PinholeIntrinsics, RegionConfig};
use crate::geometry::{Pose2, Pose3};
use nalgebra::{Matrix2, Matrix3, Point3, SymmetricEigen, Vector2};

/// Pixels added around a predicted rectangle beyond the screening border, so that the
/// library's edge refinement has the pixels around the tag's outline.
const PAD_PX: f64 = 4.0;
/// The decimations a region is searched at: powers of two, so that regions aligned to their
/// tiles stay aligned when merged (at the finer decimation).
const DECIMATIONS: [f64; 3] = [1.0, 2.0, 4.0];
/// The library's threshold tile, pixels of the decimated image.
const TILE_PX: f64 = 4.0;
/// The near plane the uncertainty box is clipped to (m in front of the camera).
const MIN_CAMERA_Z_M: f64 = 0.05;

/// A mapped tag as the walker expects to see it: its centre in the walker frame (x forward, y
/// left, metres) and the covariance of that position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagForecast {
    pub id: u32,
    pub walker_xy: Vector2<f64>,
    pub covariance: Matrix2<f64>,
}

impl TagForecast {
    /// A tag the localizer expects at `walker_xy` with covariance `covariance`, with the
    /// floors of `config` added: a pose error of `min_position_sigma_m` and
    /// `min_heading_sigma_rad` that no filter models (the mount, the frame's timing, a particle
    /// spread far smaller than the filter's error).
    pub fn new(
        id: u32,
        walker_xy: Vector2<f64>,
        covariance: Matrix2<f64>,
        config: &RegionConfig,
    ) -> TagForecast {
        // The floor's heading error moves the tag across the line of sight: along (y, -x).
        let across = Vector2::new(walker_xy.y, -walker_xy.x);
        let floor = Matrix2::identity() * config.min_position_sigma_m.powi(2)
            + across * across.transpose() * config.min_heading_sigma_rad.powi(2);
        TagForecast {
            id,
            walker_xy,
            covariance: covariance + floor,
        }
    }

    /// A tag mapped at `tag_xy` (world frame, covariance `tag_cov`) seen from the pose estimate
    /// `pose` (covariance `pose_cov` over x, y, heading), the two errors independent; with the
    /// floors of [`Self::new`].
    pub fn from_map(
        pose: &Pose2,
        pose_cov: &Matrix3<f64>,
        id: u32,
        tag_xy: &Vector2<f64>,
        tag_cov: &Matrix2<f64>,
        config: &RegionConfig,
    ) -> TagForecast {
        let (walker_xy, covariance) =
            pose.inverse_transform_point_with_covariance(*tag_xy, pose_cov, tag_cov);
        TagForecast::new(id, walker_xy, covariance, config)
    }
}

/// What earlier detections tell of a tag beyond its map position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagPrior {
    /// Height of its centre above the floor.
    pub height_m: f64,
    /// Half the range of heights the centre may lie in (m).
    pub height_half_span_m: f64,
    /// Its shortest side over the side it would have facing the camera (it is seen obliquely),
    /// in (0, 1]: the region's decimation is chosen for the side this short.
    pub foreshortening: f64,
}

/// A tag never detected may be seen this obliquely (60 degrees off its normal).
pub const UNSEEN_FORESHORTENING: f64 = 0.5;

/// What to search in one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RegionPlan {
    /// The rectangles to search, none overlapping.
    pub regions: Vec<Region>,
    /// The tags searched for: wherever they are within their uncertainty, some of them is in
    /// the frame.
    pub searched: Vec<u32>,
    /// The tags that should be found: wherever they are within their uncertainty, the whole of
    /// them is in the frame (a tag leaving the frame at its edge is searched for, not expected).
    pub expected: Vec<u32>,
    /// The forecasts cannot be bounded in the image (a tag beside the camera) or the regions
    /// would cost more than `max_cost_fraction` of a whole-frame search: search the whole frame
    /// instead.
    pub whole_frame: bool,
}

impl RegionPlan {
    pub fn area(&self) -> usize {
        self.regions.iter().map(Region::area).sum()
    }

    /// What searching the regions costs: the library's time goes mostly with the pixels of
    /// the decimated image, the area over the decimation squared.
    pub fn cost(&self) -> f64 {
        self.regions
            .iter()
            .map(|r| r.area() as f64 / (r.decimation as f64 * r.decimation as f64))
            .sum()
    }
}

/// Projects forecasts into a camera's image as rectangles to search.
#[derive(Debug, Clone)]
pub struct RegionPlanner {
    config: RegionConfig,
    camera: PinholeIntrinsics,
    camera_from_walker: Pose3,
    tag_size_m: f64,
    /// Pixels kept clear around a tag (the screening border plus [`PAD_PX`]).
    margin_px: f64,
    /// The whole-frame search's decimation (`[landmarks] decimation`).
    whole_decimation: f64,
}

impl RegionPlanner {
    /// The regions of `config.regions`, for tags of `config`'s size and screening border, in
    /// the image of `camera` mounted at `walker_from_camera` (the colour camera's).
    pub fn new(
        config: &LandmarkConfig,
        camera: &PinholeIntrinsics,
        walker_from_camera: &Pose3,
    ) -> RegionPlanner {
        RegionPlanner {
            config: config.regions.clone(),
            camera: *camera,
            camera_from_walker: walker_from_camera.inverse(),
            tag_size_m: config.tag_size_m,
            margin_px: config.min_border_px as f64 + PAD_PX,
            whole_decimation: config.decimation.max(1.0),
        }
    }

    /// What is assumed of a tag never detected: its centre anywhere in `unseen_height_m`, seen
    /// up to 60 degrees off its normal.
    pub fn unseen(&self) -> TagPrior {
        let [lo, hi] = self.config.unseen_height_m;
        TagPrior {
            height_m: 0.5 * (lo + hi),
            height_half_span_m: 0.5 * (hi - lo),
            foreshortening: UNSEEN_FORESHORTENING,
        }
    }

    /// The regions in which the forecast tags should appear, merged where they overlap.
    /// `prior` gives what is known of a tag by id (`None`: never seen, [`Self::unseen`]).
    pub fn plan(
        &self,
        forecasts: &[TagForecast],
        prior: impl Fn(u32) -> Option<TagPrior>,
    ) -> RegionPlan {
        let (w, h) = (self.camera.width_px as f64, self.camera.height_px as f64);
        let mut plan = RegionPlan::default();
        let mut boxes: Vec<Box2> = Vec::new();
        for f in forecasts {
            // Nearest it may be: the range less its uncertainty along the line of sight.
            let along = f.walker_xy.normalize();
            let sigma = (along.transpose() * f.covariance * along)[(0, 0)]
                .max(0.0)
                .sqrt();
            if f.walker_xy.norm() - self.config.sigmas * sigma > self.config.max_range_m {
                continue;
            }
            let prior = prior(f.id).unwrap_or_else(|| self.unseen());
            match self.bound(f, &prior) {
                Bound::Outside => {}
                Bound::Unbounded => {
                    plan.whole_frame = true;
                    plan.searched.push(f.id);
                }
                Bound::Inside(b) => {
                    let clipped = b.clip(w, h);
                    if clipped.x1 > clipped.x0 && clipped.y1 > clipped.y0 {
                        boxes.push(clipped);
                        plan.searched.push(f.id);
                        if clipped == b {
                            plan.expected.push(f.id);
                        }
                    }
                }
            }
        }
        for ids in [&mut plan.searched, &mut plan.expected] {
            ids.sort_unstable();
            ids.dedup();
        }
        if plan.whole_frame {
            return plan;
        }
        let budget = self.config.max_cost_fraction * self.whole_cost();
        plan.regions = merge_regions(boxes.iter().map(|b| b.region(w, h)).collect());
        if plan.cost() > budget {
            // Too dear at the decimations the tags' sizes allow: no finer than the whole-frame
            // search (which then finds nothing the regions miss), before giving up on them.
            for b in &mut boxes {
                b.decimation = b.decimation.max(self.whole_decimation);
            }
            plan.regions = merge_regions(boxes.iter().map(|b| b.region(w, h)).collect());
        }
        plan.whole_frame = plan.cost() > budget;
        if plan.whole_frame {
            plan.regions.clear();
        }
        plan
    }

    /// What a whole-frame search costs, in the units of [`RegionPlan::cost`].
    pub fn whole_cost(&self) -> f64 {
        let area = self.camera.width_px as f64 * self.camera.height_px as f64;
        area / (self.whole_decimation * self.whole_decimation)
    }

    /// The image rectangle holding the tag wherever it lies in its `sigmas` box (the
    /// covariance ellipse's bounding parallelogram), whichever way it faces, at any height in
    /// its span: the projection of the walker-frame box around all of that, clipped to the
    /// part in front of the camera.
    fn bound(&self, f: &TagForecast, prior: &TagPrior) -> Bound {
        let k = self.config.sigmas;
        let eigen = SymmetricEigen::new(f.covariance);
        // Half extents of the ellipse's bounding parallelogram along walker x and y.
        let mut half = Vector2::zeros();
        for i in 0..2 {
            let axis = eigen.eigenvectors.column(i) * k * eigen.eigenvalues[i].max(0.0).sqrt();
            half += axis.abs();
        }
        // The tag's centre to its farthest corner, in any orientation.
        let reach = self.tag_size_m * std::f64::consts::FRAC_1_SQRT_2;
        let lo = [
            f.walker_xy.x - half.x - reach,
            f.walker_xy.y - half.y - reach,
            prior.height_m - prior.height_half_span_m - reach,
        ];
        let hi = [
            f.walker_xy.x + half.x + reach,
            f.walker_xy.y + half.y + reach,
            prior.height_m + prior.height_half_span_m + reach,
        ];
        let corner = |bits: usize| {
            let pick = |axis: usize| {
                if bits >> axis & 1 == 0 {
                    lo[axis]
                } else {
                    hi[axis]
                }
            };
            self.camera_from_walker * Point3::new(pick(0), pick(1), pick(2))
        };
        let corners: [Point3<f64>; 8] = std::array::from_fn(corner);
        if !corners.iter().all(|p| p.iter().all(|v| v.is_finite())) {
            return Bound::Unbounded;
        }
        let mut b = Box2::empty();
        let mut project = |p: &Point3<f64>| {
            b.add(
                self.camera.fx_px * p.x / p.z + self.camera.cx_px,
                self.camera.fy_px * p.y / p.z + self.camera.cy_px,
            )
        };
        let mut farthest_z = f64::NEG_INFINITY;
        for p in corners.iter().filter(|p| p.z >= MIN_CAMERA_Z_M) {
            farthest_z = farthest_z.max(p.z);
            project(p);
        }
        if farthest_z < MIN_CAMERA_Z_M {
            return Bound::Outside;
        }
        // Where the box's edges cross the near plane.
        for i in 0..8 {
            for axis in 0..3 {
                let j = i | 1 << axis;
                if j == i {
                    continue;
                }
                let (a, c) = (corners[i], corners[j]);
                if (a.z < MIN_CAMERA_Z_M) != (c.z < MIN_CAMERA_Z_M) {
                    let t = (MIN_CAMERA_Z_M - a.z) / (c.z - a.z);
                    project(&(a + (c - a) * t));
                }
            }
        }
        if !(b.x0.is_finite() && b.x1.is_finite() && b.y0.is_finite() && b.y1.is_finite()) {
            return Bound::Unbounded;
        }
        // The shortest the tag's side can appear: at its farthest, as oblique as last seen.
        let facing_px = self.camera.fx_px.min(self.camera.fy_px) * self.tag_size_m / farthest_z;
        let side_px = facing_px * prior.foreshortening.clamp(0.05, 1.0);
        b.decimation = DECIMATIONS
            .into_iter()
            .rfind(|d| side_px / d >= self.config.min_decimated_side_px)
            .unwrap_or(1.0);
        Bound::Inside(b.grown(self.margin_px))
    }
}

enum Bound {
    /// Behind the camera.
    Outside,
    /// Not a finite rectangle (a forecast that is not finite).
    Unbounded,
    Inside(Box2),
}

/// An axis-aligned pixel rectangle `[x0, x1) x [y0, y1)` in floating point, with the decimation
/// it is to be searched at.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box2 {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    decimation: f64,
}

impl Box2 {
    fn empty() -> Box2 {
        Box2 {
            x0: f64::INFINITY,
            y0: f64::INFINITY,
            x1: f64::NEG_INFINITY,
            y1: f64::NEG_INFINITY,
            decimation: 1.0,
        }
    }

    fn add(&mut self, u: f64, v: f64) {
        self.x0 = self.x0.min(u);
        self.y0 = self.y0.min(v);
        self.x1 = self.x1.max(u);
        self.y1 = self.y1.max(v);
    }

    fn grown(self, by: f64) -> Box2 {
        Box2 {
            x0: self.x0 - by,
            y0: self.y0 - by,
            x1: self.x1 + by,
            y1: self.y1 + by,
            ..self
        }
    }

    fn clip(self, w: f64, h: f64) -> Box2 {
        Box2 {
            x0: self.x0.max(0.0),
            y0: self.y0.max(0.0),
            x1: self.x1.min(w),
            y1: self.y1.min(h),
            ..self
        }
    }

    /// Whole pixels covering the box, at least [`MIN_IMAGE_SIDE_PX`] a side, inside a `w` x `h`
    /// image (the image is at least that size: the calibration is checked). The origin is
    /// aligned to the library's 4-pixel threshold tiles at the region's decimation, so that
    /// inside the region the image is binarised as a whole-frame search at that decimation
    /// binarises it.
    fn region(&self, w: f64, h: f64) -> Region {
        let align = TILE_PX * self.decimation;
        let span = |lo: f64, hi: f64, total: f64| {
            let min = MIN_IMAGE_SIDE_PX as f64;
            let lo = ((lo.max(0.0) / align).floor() * align).min(total - min);
            let hi = hi.ceil().min(total).max(lo + min);
            (lo as usize, (hi - lo) as usize)
        };
        let (x, width) = span(self.x0, self.x1, w);
        let (y, height) = span(self.y0, self.y1, h);
        Region {
            x,
            y,
            width,
            height,
            decimation: self.decimation as f32,
        }
    }
}

fn overlaps(a: &Region, b: &Region) -> bool {
    a.x < b.x + b.width && b.x < a.x + a.width && a.y < b.y + b.height && b.y < a.y + a.height
}

/// The smallest region holding both, searched at the finer of their decimations.
fn union(a: &Region, b: &Region) -> Region {
    let (x, y) = (a.x.min(b.x), a.y.min(b.y));
    Region {
        x,
        y,
        width: (a.x + a.width).max(b.x + b.width) - x,
        height: (a.y + a.height).max(b.y + b.height) - y,
        decimation: a.decimation.min(b.decimation),
    }
}

/// Unions overlapping regions until none overlap: a tag in two regions would be found twice
/// (and rejected as a duplicate), and a tag cut by a neighbour's region can hide a whole one.
pub fn merge_regions(mut boxes: Vec<Region>) -> Vec<Region> {
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if overlaps(&boxes[i], &boxes[j]) {
                    let u = union(&boxes[i], &boxes[j]);
                    boxes[i] = u;
                    boxes.swap_remove(j);
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    boxes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LoadedConfig;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn planner() -> RegionPlanner {
        let c = LoadedConfig::builtin();
        let k = c.calibration.kinect;
        RegionPlanner::new(&c.run.landmarks, &k.rgb, &k.mount.walker_from_camera())
    }

    fn exact(id: u32, x: f64, y: f64) -> TagForecast {
        TagForecast {
            id,
            walker_xy: Vector2::new(x, y),
            covariance: Matrix2::zeros(),
        }
    }

    fn known(z: f64) -> impl Fn(u32) -> Option<TagPrior> {
        move |_| {
            Some(TagPrior {
                height_m: z,
                height_half_span_m: 0.0,
                foreshortening: 1.0,
            })
        }
    }

    /// Where the corners of a tag facing the walker project, for comparison.
    fn corners_px(p: &RegionPlanner, x: f64, y: f64, z: f64) -> Vec<(f64, f64)> {
        let s = p.tag_size_m / 2.0;
        [(-s, -s), (-s, s), (s, -s), (s, s)]
            .iter()
            .map(|&(dy, dz)| {
                let q = p.camera_from_walker * Point3::new(x, y + dy, z + dz);
                (
                    p.camera.fx_px * q.x / q.z + p.camera.cx_px,
                    p.camera.fy_px * q.y / q.z + p.camera.cy_px,
                )
            })
            .collect()
    }

    fn contains(r: &Region, (u, v): (f64, f64)) -> bool {
        u >= r.x as f64
            && u <= (r.x + r.width) as f64
            && v >= r.y as f64
            && v <= (r.y + r.height) as f64
    }

    #[test]
    fn a_known_tag_ahead_gets_a_region_holding_its_corners_with_a_margin() {
        let p = planner();
        let plan = p.plan(&[exact(3, 2.0, 0.3)], known(1.0));
        assert!(!plan.whole_frame);
        assert_eq!(plan.expected, vec![3]);
        assert_eq!(plan.searched, vec![3]);
        assert_eq!(plan.regions.len(), 1);
        let r = plan.regions[0];
        for c in corners_px(&p, 2.0, 0.3, 1.0) {
            assert!(contains(&r, c), "{c:?} outside {r:?}");
            assert!(c.0 - r.x as f64 >= p.margin_px - 1.0, "{c:?} {r:?}");
        }
        // Exactly placed, the region is the tag and its margins: small.
        assert!(r.area() < 130 * 130, "{r:?}");
    }

    #[test]
    fn uncertainty_grows_the_region_and_far_tags_are_searched_finer() {
        let p = planner();
        let mut f = exact(1, 3.0, 0.0);
        let tight = p.plan(&[f], known(1.0)).regions[0];
        f.covariance = Matrix2::new(0.01, 0.0, 0.0, 0.04);
        let loose = p.plan(&[f], known(1.0)).regions[0];
        assert!(loose.width > tight.width + 50, "{tight:?} {loose:?}");
        let near = p.plan(&[exact(1, 1.2, 0.0)], known(1.0)).regions[0];
        let far = p.plan(&[exact(1, 4.8, 0.0)], known(1.0)).regions[0];
        assert!(near.decimation > far.decimation, "{near:?} {far:?}");
        assert_eq!(far.decimation, 1.0);
        // Seen obliquely, the same near tag is searched finer.
        let oblique = |_| {
            Some(TagPrior {
                height_m: 1.0,
                height_half_span_m: 0.0,
                foreshortening: 0.3,
            })
        };
        let near_oblique = p.plan(&[exact(1, 1.2, 0.0)], oblique).regions[0];
        assert!(
            near_oblique.decimation < near.decimation,
            "{near_oblique:?}"
        );
    }

    #[test]
    fn tags_behind_or_beside_the_camera_get_no_region_or_the_whole_frame() {
        let p = planner();
        let behind = p.plan(&[exact(1, -2.0, 0.0)], known(1.0));
        assert!(behind.regions.is_empty() && behind.searched.is_empty() && !behind.whole_frame);
        let beside = p.plan(&[exact(1, 0.3, 3.0)], known(1.0));
        assert!(
            beside.regions.is_empty() && beside.searched.is_empty(),
            "{beside:?}"
        );
        // Beyond max_range_m (5 m): left to the whole-frame search.
        let far = p.plan(&[exact(1, 6.0, 0.0)], known(1.0));
        assert!(far.regions.is_empty() && far.searched.is_empty(), "{far:?}");
        // At the edge of the view: searched for, not expected.
        let edge = p.plan(&[exact(1, 2.0, 1.0)], known(0.4));
        assert_eq!(
            (edge.searched.len(), edge.expected.len()),
            (1, 0),
            "{edge:?}"
        );
        // Straddling the camera plane right ahead: bounded, and so large that most of the frame
        // is searched (coarsely: the tag is large).
        let camera = p.camera_from_walker.inverse().translation.vector;
        let straddle = p.plan(&[exact(1, camera.x + 0.05, camera.y)], known(camera.z));
        let most = straddle.regions.iter().any(|r| r.area() > 640 * 480 / 2);
        assert!(straddle.whole_frame || most, "{straddle:?}");
        // Not finite: the whole frame.
        let nan = p.plan(&[exact(1, f64::NAN, 0.0)], known(1.0));
        assert!(nan.whole_frame, "{nan:?}");
    }

    #[test]
    fn overlapping_regions_merge_and_regions_stay_inside_the_image() {
        let p = planner();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..500 {
            let n = rng.random_range(1..6);
            let f: Vec<TagForecast> = (0..n)
                .map(|i| {
                    let mut f = exact(i, rng.random_range(0.5..6.0), rng.random_range(-3.0..3.0));
                    let s = rng.random_range(0.0..0.3f64).powi(2);
                    f.covariance = Matrix2::new(s, 0.0, 0.0, s);
                    f
                })
                .collect();
            let plan = p.plan(&f, |_| None);
            for (i, a) in plan.regions.iter().enumerate() {
                assert!(a.x + a.width <= 640 && a.y + a.height <= 480, "{a:?}");
                assert!(a.width >= MIN_IMAGE_SIDE_PX && a.height >= MIN_IMAGE_SIDE_PX);
                for b in &plan.regions[i + 1..] {
                    let apart = a.x + a.width <= b.x
                        || b.x + b.width <= a.x
                        || a.y + a.height <= b.y
                        || b.y + b.height <= a.y;
                    assert!(apart, "{a:?} overlaps {b:?}");
                }
            }
            assert!(plan.cost() <= p.config.max_cost_fraction * p.whole_cost());
        }
    }

    #[test]
    fn the_forecast_covariance_is_the_pose_error_seen_from_the_walker() {
        // Monte Carlo: sample poses and tag positions, compare the walker-frame spread.
        let config = RegionConfig {
            min_position_sigma_m: 0.0,
            min_heading_sigma_rad: 0.0,
            ..RegionConfig::default()
        };
        let pose = Pose2::new(1.0, -2.0, 0.7);
        let pose_cov = Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.02, 0.001, 0.0, 0.001, 0.003);
        let tag = Vector2::new(4.0, 1.0);
        let tag_cov = Matrix2::new(0.004, 0.001, 0.001, 0.002);
        let f = TagForecast::from_map(&pose, &pose_cov, 7, &tag, &tag_cov, &config);
        let lp = pose_cov.cholesky().unwrap().l();
        let lt = tag_cov.cholesky().unwrap().l();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 20_000;
        let mut samples = Vec::with_capacity(n);
        for _ in 0..n {
            let e: nalgebra::Vector3<f64> = lp
                * nalgebra::Vector3::from_fn(|_, _| {
                    rng.sample::<f64, _>(rand_distr::StandardNormal)
                });
            let g: Vector2<f64> =
                lt * Vector2::from_fn(|_, _| rng.sample::<f64, _>(rand_distr::StandardNormal));
            let p = Pose2::new(pose.x + e.x, pose.y + e.y, pose.heading + e.z);
            samples.push(p.inverse_transform_point(tag + g));
        }
        let mean = samples.iter().sum::<Vector2<f64>>() / n as f64;
        let cov = samples
            .iter()
            .map(|s| (s - mean) * (s - mean).transpose())
            .sum::<Matrix2<f64>>()
            / (n - 1) as f64;
        assert!((mean - f.walker_xy).norm() < 0.01, "{mean} {}", f.walker_xy);
        // Linearised against sampled: within 10 % (the heading's curvature adds a little).
        let rel = (cov - f.covariance).norm() / f.covariance.norm();
        assert!(rel < 0.1, "{cov} vs {}", f.covariance);
        // The floors are added: a zero covariance becomes the floor's.
        let floored = TagForecast::from_map(
            &pose,
            &Matrix3::zeros(),
            7,
            &tag,
            &Matrix2::zeros(),
            &RegionConfig::default(),
        );
        let range = f.walker_xy.norm();
        let lateral = RegionConfig::default().min_heading_sigma_rad * range;
        assert!(
            floored.covariance.trace() >= lateral * lateral,
            "{}",
            floored.covariance
        );
    }
}
