//! Reading a dataset: all text files up front (they are small), images only on demand.

use super::config::{DatasetConfig, ImageSize, DATASET_TOML};
use super::error::DatasetError;
use super::image::{decode_depth, decode_rgb};
use super::text::{
    parse_accelerometer, parse_brakes, parse_encoders, parse_image_index, parse_landmarks,
    parse_velocity, ImageEntry,
};
use super::tum::{read_tum_trajectory, Trajectory};
use crate::config::{line_of_key, parse_toml, ConfigError};
use crate::sensors::{
    AccelSample, BrakeCommand, DepthFrame, EncoderReading, GroundTruthPose, LandmarkObservation,
    RgbFrame, Sample, Time, VelocitySample,
};
use std::path::{Path, PathBuf};

/// The streams of a dataset, in the order that breaks timestamp ties in [`Dataset::records`]:
/// sensor readings first (odometry: encoders, then velocity; inertial, landmarks, depth, colour), then the brake command
/// that a controller would issue in response, and ground truth (for evaluation) last.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stream {
    Encoders,
    Velocity,
    Accelerometer,
    Landmarks,
    Depth,
    Rgb,
    Brakes,
    GroundTruth,
}

impl Stream {
    pub const ALL: [Stream; 8] = [
        Stream::Encoders,
        Stream::Velocity,
        Stream::Accelerometer,
        Stream::Landmarks,
        Stream::Depth,
        Stream::Rgb,
        Stream::Brakes,
        Stream::GroundTruth,
    ];

    /// The stream's file name (ground truth: the default; see [`DatasetConfig::groundtruth_file`]).
    pub fn file_name(self) -> &'static str {
        match self {
            Stream::Encoders => "encoders.txt",
            Stream::Velocity => "velocity.txt",
            Stream::Accelerometer => "accelerometer.txt",
            Stream::Landmarks => "landmarks.txt",
            Stream::Depth => "depth.txt",
            Stream::Rgb => "rgb.txt",
            Stream::Brakes => "brakes.txt",
            Stream::GroundTruth => super::config::DEFAULT_GROUNDTRUTH,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Stream::Encoders => "encoders",
            Stream::Velocity => "velocity",
            Stream::Accelerometer => "accelerometer",
            Stream::Landmarks => "landmarks",
            Stream::Depth => "depth",
            Stream::Rgb => "rgb",
            Stream::Brakes => "brakes",
            Stream::GroundTruth => "groundtruth",
        }
    }
}

/// An rgb image not yet decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbRef {
    pub t: Time,
    pub path: PathBuf,
    pub expected_size: Option<ImageSize>,
}

impl RgbRef {
    pub fn load(&self) -> Result<RgbFrame, DatasetError> {
        Ok(RgbFrame {
            t: self.t,
            image: decode_rgb(&self.path, self.expected_size)?,
        })
    }
}

/// A depth image not yet decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthRef {
    pub t: Time,
    pub path: PathBuf,
    pub depth_scale: f64,
    pub expected_size: Option<ImageSize>,
}

impl DepthRef {
    pub fn load(&self) -> Result<DepthFrame, DatasetError> {
        Ok(DepthFrame {
            t: self.t,
            image: decode_depth(&self.path, self.depth_scale, self.expected_size)?,
        })
    }
}

/// One line of any stream: a sensor sample, or what only a recording holds (an image not yet
/// decoded, a brake command that was sent).
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    Sample(Sample),
    /// An rgb image, when [`ReadOptions::decode_images`] is off.
    RgbRef(RgbRef),
    /// A depth image, when [`ReadOptions::decode_images`] is off.
    DepthRef(DepthRef),
    Brake(BrakeCommand),
}

impl Record {
    pub fn t(&self) -> Time {
        match self {
            Record::Sample(s) => s.t(),
            Record::RgbRef(r) => r.t,
            Record::DepthRef(r) => r.t,
            Record::Brake(r) => r.t,
        }
    }

    pub fn stream(&self) -> Stream {
        match self {
            Record::Sample(Sample::Rgb(_)) | Record::RgbRef(_) => Stream::Rgb,
            Record::Sample(Sample::Depth(_)) | Record::DepthRef(_) => Stream::Depth,
            Record::Sample(Sample::Encoder(_)) => Stream::Encoders,
            Record::Sample(Sample::Velocity(_)) => Stream::Velocity,
            Record::Sample(Sample::Accel(_)) => Stream::Accelerometer,
            Record::Brake(_) => Stream::Brakes,
            Record::Sample(Sample::Landmark(_)) => Stream::Landmarks,
            Record::Sample(Sample::GroundTruth(_)) => Stream::GroundTruth,
        }
    }
}

/// Which streams [`Dataset::records_with`] yields, and whether images are decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    /// Decode images into `Record::Rgb`/`Record::Depth`; when off, yield `RgbRef`/`DepthRef`.
    pub decode_images: bool,
    pub rgb: bool,
    pub depth: bool,
    pub encoders: bool,
    pub velocity: bool,
    pub accelerometer: bool,
    pub brakes: bool,
    pub landmarks: bool,
    /// Off for a localizer under test, which must not see the answer.
    pub ground_truth: bool,
}

impl Default for ReadOptions {
    /// Everything, images decoded.
    fn default() -> Self {
        ReadOptions {
            decode_images: true,
            rgb: true,
            depth: true,
            encoders: true,
            velocity: true,
            accelerometer: true,
            brakes: true,
            landmarks: true,
            ground_truth: true,
        }
    }
}

impl ReadOptions {
    /// Every stream, images as references (not decoded).
    pub fn without_images() -> Self {
        ReadOptions {
            decode_images: false,
            ..Self::default()
        }
    }

    fn wants(&self, s: Stream) -> bool {
        match s {
            Stream::Encoders => self.encoders,
            Stream::Velocity => self.velocity,
            Stream::Accelerometer => self.accelerometer,
            Stream::Landmarks => self.landmarks,
            Stream::Depth => self.depth,
            Stream::Rgb => self.rgb,
            Stream::Brakes => self.brakes,
            Stream::GroundTruth => self.ground_truth,
        }
    }
}

/// Count and time span of one stream.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamSummary {
    pub stream: Stream,
    pub file: PathBuf,
    pub count: usize,
    pub first: Option<Time>,
    pub last: Option<Time>,
}

impl StreamSummary {
    /// Seconds from the first to the last sample (0 for fewer than two).
    pub fn duration(&self) -> f64 {
        match (self.first, self.last) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
    /// Mean sample rate in Hz, `None` for fewer than two samples.
    pub fn rate_hz(&self) -> Option<f64> {
        let d = self.duration();
        (self.count >= 2 && d > 0.0).then(|| (self.count - 1) as f64 / d)
    }
}

/// An opened dataset directory: configuration, every text stream parsed and checked, and the
/// image indices (the images themselves are decoded on demand).
#[derive(Debug, Clone)]
pub struct Dataset {
    dir: PathBuf,
    config: DatasetConfig,
    has_config_file: bool,
    rgb: Vec<ImageEntry>,
    depth: Vec<ImageEntry>,
    encoders: Vec<EncoderReading>,
    velocity: Vec<VelocitySample>,
    accel: Vec<AccelSample>,
    brakes: Vec<BrakeCommand>,
    landmarks: Vec<LandmarkObservation>,
    ground_truth: Option<Trajectory>,
}

/// Reads an optional text file: `None` when it does not exist.
fn read_optional(file: &Path) -> Result<Option<String>, DatasetError> {
    match std::fs::read_to_string(file) {
        Ok(s) => Ok(Some(s)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(DatasetError::file(file, format!("cannot read: {e}"))),
    }
}

impl Dataset {
    /// Opens `dir`, reading `dataset.toml` when there is one (defaults otherwise, as for a
    /// plain TUM sequence), and parses and checks every text file.
    pub fn open(dir: impl AsRef<Path>) -> Result<Dataset, DatasetError> {
        let dir = dir.as_ref();
        let toml_path = dir.join(DATASET_TOML);
        let (config, has_config_file) = match read_optional(&toml_path)? {
            Some(text) => {
                let config: DatasetConfig = parse_toml(&toml_path, &text)?;
                if let Some(c) = &config.calibration {
                    if !dir.join(c).is_dir() {
                        return Err(ConfigError::single(
                            &toml_path,
                            "calibration",
                            line_of_key(&text, "calibration"),
                            format!("directory `{}` does not exist", c.display()),
                        )
                        .into());
                    }
                }
                (config, true)
            }
            None => (DatasetConfig::default(), false),
        };
        let mut ds = Self::open_with_config(dir, config)?;
        ds.has_config_file = has_config_file;
        Ok(ds)
    }

    /// Opens `dir` with `config` in place of its `dataset.toml` (which is not read): for
    /// foreign sequences that need a setting, e.g. a differently named ground-truth file.
    pub fn open_with_config(
        dir: impl AsRef<Path>,
        config: DatasetConfig,
    ) -> Result<Dataset, DatasetError> {
        let dir = dir.as_ref().to_path_buf();
        if !dir.is_dir() {
            return Err(DatasetError::file(&dir, "is not a directory"));
        }
        let mut v = crate::config::Validator::new();
        crate::config::Validate::validate(&config, &mut v);
        v.finish(&dir.join(DATASET_TOML), "")?;

        let read = |s: Stream| {
            let f = dir.join(s.file_name());
            read_optional(&f).map(|t| t.map(|t| (f, t)))
        };
        let mut found = false;
        let mut index = |s: Stream| -> Result<Vec<ImageEntry>, DatasetError> {
            match read(s)? {
                Some((f, text)) => {
                    found = true;
                    parse_image_index(&dir, &f, &text)
                }
                None => Ok(Vec::new()),
            }
        };
        let rgb = index(Stream::Rgb)?;
        let depth = index(Stream::Depth)?;
        let encoders = match read(Stream::Encoders)? {
            Some((f, t)) => {
                found = true;
                parse_encoders(&f, &t, &config)?
            }
            None => Vec::new(),
        };
        let velocity = match read(Stream::Velocity)? {
            Some((f, t)) => {
                found = true;
                parse_velocity(&f, &t)?
            }
            None => Vec::new(),
        };
        let accel = match read(Stream::Accelerometer)? {
            Some((f, t)) => {
                found = true;
                parse_accelerometer(&f, &t)?
            }
            None => Vec::new(),
        };
        let brakes = match read(Stream::Brakes)? {
            Some((f, t)) => {
                found = true;
                parse_brakes(&f, &t, config.brake_pwm_steps)?
            }
            None => Vec::new(),
        };
        let landmarks = match read(Stream::Landmarks)? {
            Some((f, t)) => {
                found = true;
                parse_landmarks(&f, &t)?
            }
            None => Vec::new(),
        };
        let gt_file = dir.join(config.groundtruth_file());
        let ground_truth = if gt_file.exists() || config.groundtruth.is_some() {
            found = true;
            Some(read_tum_trajectory(&gt_file)?)
        } else {
            None
        };
        if !found {
            return Err(DatasetError::file(
                &dir,
                "holds no dataset: none of rgb.txt, depth.txt, encoders.txt, velocity.txt, \
                 accelerometer.txt, brakes.txt, landmarks.txt or the ground-truth file exists",
            ));
        }
        Ok(Dataset {
            dir,
            config,
            has_config_file: false,
            rgb,
            depth,
            encoders,
            velocity,
            accel,
            brakes,
            landmarks,
            ground_truth,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
    pub fn config(&self) -> &DatasetConfig {
        &self.config
    }
    /// Whether the directory has a `dataset.toml` (a plain TUM sequence has none).
    pub fn has_config_file(&self) -> bool {
        self.has_config_file
    }
    /// The calibration directory named in `dataset.toml`, resolved against the dataset.
    pub fn calibration_dir(&self) -> Option<PathBuf> {
        self.config.calibration.as_ref().map(|c| self.dir.join(c))
    }
    pub fn ground_truth(&self) -> Option<&Trajectory> {
        self.ground_truth.as_ref()
    }
    pub fn encoder_readings(&self) -> &[EncoderReading] {
        &self.encoders
    }
    /// The velocity odometry of `velocity.txt` (empty when the file is absent).
    pub fn velocities(&self) -> &[VelocitySample] {
        &self.velocity
    }
    pub fn brake_commands(&self) -> &[BrakeCommand] {
        &self.brakes
    }
    pub fn landmarks(&self) -> &[LandmarkObservation] {
        &self.landmarks
    }
    pub fn accelerometer(&self) -> &[AccelSample] {
        &self.accel
    }
    pub fn rgb_index(&self) -> &[ImageEntry] {
        &self.rgb
    }
    pub fn depth_index(&self) -> &[ImageEntry] {
        &self.depth
    }
    pub fn rgb_stamps(&self) -> Vec<Time> {
        self.rgb.iter().map(|e| e.t).collect()
    }
    pub fn depth_stamps(&self) -> Vec<Time> {
        self.depth.iter().map(|e| e.t).collect()
    }

    /// Decodes the `i`-th depth image (index order of `depth.txt`).
    pub fn load_depth(&self, i: usize) -> Result<DepthFrame, DatasetError> {
        self.depth_ref(i)?.load()
    }

    /// Decodes the `i`-th rgb image (index order of `rgb.txt`).
    pub fn load_rgb(&self, i: usize) -> Result<RgbFrame, DatasetError> {
        self.rgb_ref(i)?.load()
    }

    fn out_of_range(&self, s: Stream, i: usize, n: usize) -> DatasetError {
        DatasetError::file(
            self.dir.join(s.file_name()),
            format!("no image {i}: the index lists {n}"),
        )
    }

    pub fn depth_ref(&self, i: usize) -> Result<DepthRef, DatasetError> {
        let e = self
            .depth
            .get(i)
            .ok_or_else(|| self.out_of_range(Stream::Depth, i, self.depth.len()))?;
        Ok(DepthRef {
            t: e.t,
            path: e.path.clone(),
            depth_scale: self.config.depth_scale,
            expected_size: self.config.images,
        })
    }

    pub fn rgb_ref(&self, i: usize) -> Result<RgbRef, DatasetError> {
        let e = self
            .rgb
            .get(i)
            .ok_or_else(|| self.out_of_range(Stream::Rgb, i, self.rgb.len()))?;
        Ok(RgbRef {
            t: e.t,
            path: e.path.clone(),
            expected_size: self.config.images,
        })
    }

    /// Pairs rgb with depth images by TUM's rule (see [`super::associate`]); indices into
    /// [`Self::rgb_index`] and [`Self::depth_index`].
    pub fn associate_rgb_depth(&self, max_difference: f64) -> Vec<(usize, usize)> {
        super::associate(
            &self.rgb_stamps(),
            &self.depth_stamps(),
            max_difference,
            0.0,
        )
    }

    /// Number of samples of a stream.
    pub fn len(&self, s: Stream) -> usize {
        match s {
            Stream::Encoders => self.encoders.len(),
            Stream::Velocity => self.velocity.len(),
            Stream::Accelerometer => self.accel.len(),
            Stream::Landmarks => self.landmarks.len(),
            Stream::Depth => self.depth.len(),
            Stream::Rgb => self.rgb.len(),
            Stream::Brakes => self.brakes.len(),
            Stream::GroundTruth => self.ground_truth.as_ref().map_or(0, |g| g.len()),
        }
    }

    /// The timestamp of sample `i` of a stream.
    fn stamp(&self, s: Stream, i: usize) -> Option<Time> {
        match s {
            Stream::Encoders => self.encoders.get(i).map(|r| r.t),
            Stream::Velocity => self.velocity.get(i).map(|r| r.t),
            Stream::Accelerometer => self.accel.get(i).map(|r| r.t),
            Stream::Landmarks => self.landmarks.get(i).map(|r| r.t),
            Stream::Depth => self.depth.get(i).map(|r| r.t),
            Stream::Rgb => self.rgb.get(i).map(|r| r.t),
            Stream::Brakes => self.brakes.get(i).map(|r| r.t),
            Stream::GroundTruth => self
                .ground_truth
                .as_ref()
                .and_then(|g| g.stamps.get(i).copied()),
        }
    }

    /// The file a stream was read from.
    pub fn stream_file(&self, s: Stream) -> PathBuf {
        match s {
            Stream::GroundTruth => self.dir.join(self.config.groundtruth_file()),
            _ => self.dir.join(s.file_name()),
        }
    }

    /// Count and span of every stream present (non-empty), in [`Stream`] order.
    pub fn summary(&self) -> Vec<StreamSummary> {
        Stream::ALL
            .iter()
            .filter(|&&s| self.len(s) > 0)
            .map(|&s| StreamSummary {
                stream: s,
                file: self.stream_file(s),
                count: self.len(s),
                first: self.stamp(s, 0),
                last: self.stamp(s, self.len(s) - 1),
            })
            .collect()
    }

    /// First and last timestamp over all streams.
    pub fn time_span(&self) -> Option<(Time, Time)> {
        let s = self.summary();
        let first = s.iter().filter_map(|x| x.first).min_by(f64::total_cmp)?;
        let last = s.iter().filter_map(|x| x.last).max_by(f64::total_cmp)?;
        Some((first, last))
    }

    /// Every stream merged in timestamp order, images decoded one at a time as they are yielded.
    pub fn records(&self) -> Records<'_> {
        self.records_with(ReadOptions::default())
    }

    /// Like [`Self::records`], choosing streams and whether to decode images.
    ///
    /// Order: by timestamp; equal timestamps in [`Stream`] order (encoders, velocity, accelerometer,
    /// landmarks, depth, rgb, brakes, ground truth); within a stream, file order. An image that
    /// fails to decode yields an `Err` in its place and iteration continues.
    pub fn records_with(&self, options: ReadOptions) -> Records<'_> {
        Records {
            ds: self,
            options,
            next: [0; Stream::ALL.len()],
        }
    }
}

/// Iterator of [`Dataset::records_with`]: a merge of the in-memory streams, one per [`Stream`].
pub struct Records<'a> {
    ds: &'a Dataset,
    options: ReadOptions,
    next: [usize; Stream::ALL.len()],
}

impl Iterator for Records<'_> {
    type Item = Result<Record, DatasetError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut best: Option<(Time, usize)> = None;
        for (k, &s) in Stream::ALL.iter().enumerate() {
            if !self.options.wants(s) {
                continue;
            }
            if let Some(t) = self.ds.stamp(s, self.next[k]) {
                // Strictly less: an earlier stream wins a tie.
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, k));
                }
            }
        }
        let (_, k) = best?;
        let i = self.next[k];
        self.next[k] += 1;
        let ds = self.ds;
        let decode = self.options.decode_images;
        Some(match Stream::ALL[k] {
            Stream::Encoders => Ok(Record::Sample(Sample::Encoder(ds.encoders[i]))),
            Stream::Velocity => Ok(Record::Sample(Sample::Velocity(ds.velocity[i]))),
            Stream::Accelerometer => Ok(Record::Sample(Sample::Accel(ds.accel[i]))),
            Stream::Landmarks => Ok(Record::Sample(Sample::Landmark(ds.landmarks[i]))),
            Stream::Brakes => Ok(Record::Brake(ds.brakes[i])),
            Stream::GroundTruth => {
                let g = ds.ground_truth.as_ref()?;
                Ok(Record::Sample(Sample::GroundTruth(GroundTruthPose {
                    t: g.stamps[i],
                    pose: g.poses[i],
                })))
            }
            Stream::Depth => ds.depth_ref(i).and_then(|r| {
                if decode {
                    r.load().map(|f| Record::Sample(Sample::Depth(f)))
                } else {
                    Ok(Record::DepthRef(r))
                }
            }),
            Stream::Rgb => ds.rgb_ref(i).and_then(|r| {
                if decode {
                    r.load().map(|f| Record::Sample(Sample::Rgb(f)))
                } else {
                    Ok(Record::RgbRef(r))
                }
            }),
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n: usize = Stream::ALL
            .iter()
            .enumerate()
            .filter(|(_, &s)| self.options.wants(s))
            .map(|(k, &s)| self.ds.len(s).saturating_sub(self.next[k]))
            .sum();
        (n, Some(n))
    }
}
