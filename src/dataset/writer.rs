//! Writing a dataset, one sample at a time, as a recorder or the simulator produces it.

use super::config::{DatasetConfig, DATASET_TOML};
use super::error::DatasetError;
use super::image::{check_size, write_png};
use super::reader::Stream;
use super::storage::{FileSystem, Storage};
use super::tum::tum_line;
use crate::config::{Validate, Validator};
use crate::sensors::{
    AccelSample, BrakeCommand, DepthFrame, EncoderReading, GroundTruthPose, LandmarkObservation,
    RgbFrame, Sample, Time, VelocitySample,
};
use std::io::Write;
use std::path::{Path, PathBuf};

/// How [`DatasetWriter::create_with`] treats a directory that already holds a dataset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriterOptions {
    /// Delete the existing dataset's files (the known text files and the `rgb/` and `depth/`
    /// directories) instead of refusing. Other files in the directory are left alone.
    pub overwrite: bool,
}

/// What a writer wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WriteStats {
    pub rgb: usize,
    pub depth: usize,
    pub encoders: usize,
    pub velocity: usize,
    pub accelerometer: usize,
    pub brakes: usize,
    pub landmarks: usize,
    pub ground_truth: usize,
    /// Depth pixels written as 0 (no data) because they were 0 or NaN.
    pub depth_no_data_pixels: u64,
}

/// The largest |t| accepted: timestamps are stored in integer microseconds.
const MAX_ABS_TIME: f64 = 1e12;

/// Timestamps are written with microsecond resolution, as TUM does.
fn micros(t: Time) -> i64 {
    (t * 1e6).round() as i64
}

/// `1311868164.363181`: the text of a timestamp, from its microseconds so that the file name,
/// the index line and the monotonicity check all agree.
fn format_micros(us: i64) -> String {
    let sign = if us < 0 { "-" } else { "" };
    let a = us.unsigned_abs();
    format!("{sign}{}.{:06}", a / 1_000_000, a % 1_000_000)
}

/// Bytes a text stream gathers before it writes them out (as a `BufWriter` would).
const TEXT_CHUNK: usize = 8 << 10;

/// Bytes a text stream keeps while its writes fail (a full disk), before it refuses more lines:
/// minutes of encoder reports.
const TEXT_BACKLOG: usize = 4 << 20;

/// One output text file, created when its first line is written out. Lines are gathered in
/// `pending` and written out in chunks; a write that fails keeps the bytes not yet written for
/// the next attempt, so the file always holds a prefix of the stream's text (never a line twice,
/// never a line torn in the middle once the rest arrives).
struct TextStream {
    file: PathBuf,
    header: &'static str,
    /// Whether equal timestamps are allowed (landmarks of one image).
    strict: bool,
    out: Option<Box<dyn Write + Send>>,
    pending: Vec<u8>,
    started: bool,
    last_us: Option<i64>,
}

impl TextStream {
    fn new(file: PathBuf, header: &'static str, strict: bool) -> Self {
        TextStream {
            file,
            header,
            strict,
            out: None,
            pending: Vec::new(),
            started: false,
            last_us: None,
        }
    }

    /// Checks that `t` is usable and later than the previous sample; returns its microseconds.
    fn check_t(&self, t: Time) -> Result<i64, DatasetError> {
        if !t.is_finite() || t.abs() > MAX_ABS_TIME {
            return Err(DatasetError::BadSample {
                file: self.file.clone(),
                t,
                message: "timestamp is not a finite number of seconds below 1e12".into(),
            });
        }
        let us = micros(t);
        if let Some(last) = self.last_us {
            if us < last || (self.strict && us == last) {
                return Err(DatasetError::NotIncreasing {
                    file: self.file.clone(),
                    t,
                    previous: last as f64 * 1e-6,
                });
            }
        }
        Ok(us)
    }

    fn io_err(&self, e: std::io::Error) -> DatasetError {
        DatasetError::file(&self.file, format!("cannot write: {e}"))
    }

    /// Appends `line` (the timestamp already checked by [`Self::check_t`]). Fails, appending
    /// nothing, only when earlier lines could not be written out and the backlog is full.
    fn append(&mut self, storage: &dyn Storage, us: i64, line: &str) -> Result<(), DatasetError> {
        if self.pending.len() >= TEXT_BACKLOG {
            self.write_out(storage)?;
        }
        if !self.started {
            self.pending.extend_from_slice(self.header.as_bytes());
            self.started = true;
        }
        self.pending.extend_from_slice(line.as_bytes());
        self.pending.push(b'\n');
        self.last_us = Some(us);
        if self.pending.len() >= TEXT_CHUNK {
            // A failure keeps the bytes for the next line's attempt or the flush.
            let _ = self.write_out(storage);
        }
        Ok(())
    }

    /// Writes out every pending byte, creating the file first if need be.
    fn write_out(&mut self, storage: &dyn Storage) -> Result<(), DatasetError> {
        if self.pending.is_empty() {
            return Ok(());
        }
        if self.out.is_none() {
            let out = storage.create(&self.file).map_err(|e| self.io_err(e))?;
            self.out = Some(out);
        }
        let Some(out) = self.out.as_mut() else {
            return Ok(());
        };
        let mut written = 0;
        let result = loop {
            if written == self.pending.len() {
                break out.flush();
            }
            match out.write(&self.pending[written..]) {
                Ok(0) => break Err(std::io::ErrorKind::WriteZero.into()),
                Ok(n) => written += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => break Err(e),
            }
        };
        self.pending.drain(..written);
        result.map_err(|e| self.io_err(e))
    }
}

fn bad(file: &Path, t: Time, message: impl Into<String>) -> DatasetError {
    DatasetError::BadSample {
        file: file.to_path_buf(),
        t,
        message: message.into(),
    }
}

/// Writes a dataset directory. Each `write_*` either writes the whole sample or, when the sample
/// is invalid (time not increasing, NaN, out of range) or its image cannot be written (a full
/// disk), nothing, returning the error; what was written before stays intact, and a sample that
/// failed on the disk can be written again. Text files are flushed by [`Self::finish`] and on drop.
pub struct DatasetWriter {
    dir: PathBuf,
    config: DatasetConfig,
    rgb: TextStream,
    depth: TextStream,
    encoders: TextStream,
    velocity: TextStream,
    accel: TextStream,
    brakes: TextStream,
    landmarks: TextStream,
    ground_truth: TextStream,
    stats: WriteStats,
    storage: Box<dyn Storage>,
}

/// Files whose presence means a directory already holds a dataset.
fn dataset_files(config: &DatasetConfig) -> Vec<String> {
    let mut v: Vec<String> = Stream::ALL
        .iter()
        .map(|s| s.file_name().to_string())
        .collect();
    v.push(DATASET_TOML.to_string());
    v.push(config.groundtruth_file().to_string());
    v.sort();
    v.dedup();
    v
}

impl DatasetWriter {
    /// Creates a dataset in `dir` (created if needed) and writes `dataset.toml`. Refuses a
    /// directory that already holds a dataset.
    pub fn create(dir: impl AsRef<Path>, config: &DatasetConfig) -> Result<Self, DatasetError> {
        Self::create_with(dir, config, WriterOptions::default())
    }

    pub fn create_with(
        dir: impl AsRef<Path>,
        config: &DatasetConfig,
        options: WriterOptions,
    ) -> Result<Self, DatasetError> {
        let dir = dir.as_ref().to_path_buf();
        let toml_path = dir.join(DATASET_TOML);
        let mut v = Validator::new();
        config.validate(&mut v);
        v.finish(&toml_path, "")?;
        std::fs::create_dir_all(&dir)
            .map_err(|e| DatasetError::file(&dir, format!("cannot create: {e}")))?;
        let existing: Vec<String> = dataset_files(config)
            .into_iter()
            .filter(|f| dir.join(f).exists())
            .collect();
        if !existing.is_empty() {
            if !options.overwrite {
                return Err(DatasetError::file(
                    &dir,
                    format!(
                        "already holds a dataset ({}); pass the overwrite option to replace it",
                        existing.join(", ")
                    ),
                ));
            }
            for f in &existing {
                let p = dir.join(f);
                std::fs::remove_file(&p)
                    .map_err(|e| DatasetError::file(&p, format!("cannot remove: {e}")))?;
            }
            for d in ["rgb", "depth"] {
                let p = dir.join(d);
                if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                        .map_err(|e| DatasetError::file(&p, format!("cannot remove: {e}")))?;
                }
            }
        }
        let text = toml::to_string(config)
            .map_err(|e| DatasetError::file(&toml_path, format!("cannot serialize: {e}")))?;
        std::fs::write(
            &toml_path,
            format!("# rollator dataset (see datasets/README.md)\n{text}"),
        )
        .map_err(|e| DatasetError::file(&toml_path, format!("cannot write: {e}")))?;
        let f = |name: &str| dir.join(name);
        Ok(DatasetWriter {
            rgb: TextStream::new(
                f("rgb.txt"),
                "# color images\n# timestamp filename\n",
                true,
            ),
            depth: TextStream::new(
                f("depth.txt"),
                "# depth maps\n# timestamp filename\n",
                true,
            ),
            encoders: TextStream::new(
                f("encoders.txt"),
                "# rear-wheel encoders: cumulative raw counts\n# timestamp left_count right_count\n",
                true,
            ),
            velocity: TextStream::new(
                f("velocity.txt"),
                "# velocity odometry of the rear-axle midpoint, held until the next sample \
                 (m/s forward, rad/s CCW)\n# timestamp v omega\n",
                true,
            ),
            accel: TextStream::new(
                f("accelerometer.txt"),
                "# accelerometer data (m/s^2, camera frame)\n# timestamp ax ay az\n",
                true,
            ),
            brakes: TextStream::new(
                f("brakes.txt"),
                "# brake commands: PWM 0..=brake_pwm_steps\n# timestamp left_pwm right_pwm\n",
                true,
            ),
            landmarks: TextStream::new(
                f("landmarks.txt"),
                "# landmark observations (m, rad, walker frame)\n# timestamp id range bearing\n",
                false,
            ),
            ground_truth: TextStream::new(
                f(config.groundtruth_file()),
                "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n",
                true,
            ),
            dir,
            config: config.clone(),
            stats: WriteStats::default(),
            storage: Box::new(FileSystem),
        })
    }

    /// Writes through `storage` from now on (the fault soak's disk that fills up).
    pub fn with_storage(mut self, storage: Box<dyn Storage>) -> Self {
        self.storage = storage;
        self
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn stats(&self) -> &WriteStats {
        &self.stats
    }

    fn image_dir(&self, sub: &str) -> Result<PathBuf, DatasetError> {
        let d = self.dir.join(sub);
        std::fs::create_dir_all(&d)
            .map_err(|e| DatasetError::file(&d, format!("cannot create: {e}")))?;
        Ok(d)
    }

    /// Writes one sample to its stream.
    pub fn write_sample(&mut self, sample: &Sample) -> Result<(), DatasetError> {
        match sample {
            Sample::Encoder(r) => self.write_encoder(r),
            Sample::Velocity(v) => self.write_velocity(v),
            Sample::Accel(a) => self.write_accel(a),
            Sample::Depth(f) => self.write_depth(f).map(|_| ()),
            Sample::Rgb(f) => self.write_rgb(f),
            Sample::Landmark(l) => self.write_landmark(l),
            Sample::GroundTruth(g) => self.write_ground_truth(g),
        }
    }

    /// Writes `rgb/<t>.png` (8-bit RGB) and its line in `rgb.txt`.
    pub fn write_rgb(&mut self, frame: &RgbFrame) -> Result<(), DatasetError> {
        let us = self.rgb.check_t(frame.t)?;
        let img = &frame.image;
        let file = &self.rgb.file;
        if img.width == 0 || img.height == 0 || img.data.len() != img.width * img.height * 3 {
            return Err(bad(
                file,
                frame.t,
                format!(
                    "rgb image {}x{} holds {} bytes, expected {}",
                    img.width,
                    img.height,
                    img.data.len(),
                    img.width * img.height * 3
                ),
            ));
        }
        self.check_expected_size(Stream::Rgb, frame.t, img.width, img.height)?;
        let name = format!("rgb/{}.png", format_micros(us));
        self.image_dir("rgb")?;
        write_png(
            self.storage.as_ref(),
            &self.dir.join(&name),
            img.width,
            img.height,
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            &img.data,
        )?;
        self.rgb.append(
            self.storage.as_ref(),
            us,
            &format!("{} {name}", format_micros(us)),
        )?;
        self.stats.rgb += 1;
        Ok(())
    }

    fn check_expected_size(
        &self,
        s: Stream,
        t: Time,
        width: usize,
        height: usize,
    ) -> Result<(), DatasetError> {
        let found = super::config::ImageSize {
            width: width as u32,
            height: height as u32,
        };
        check_size(found, self.config.images).map_err(|m| {
            let file = if s == Stream::Rgb {
                &self.rgb.file
            } else {
                &self.depth.file
            };
            bad(file, t, m)
        })
    }

    /// Writes `depth/<t>.png` (16-bit, `depth_scale` units per metre) and its line in
    /// `depth.txt`. 0 and NaN become 0 (no data) and are counted; returns how many. A depth that
    /// is negative, infinite, too far for 16 bits, or so small that it would round to 0 is an
    /// error and nothing is written.
    pub fn write_depth(&mut self, frame: &DepthFrame) -> Result<usize, DatasetError> {
        let us = self.depth.check_t(frame.t)?;
        let img = &frame.image;
        let file = self.depth.file.clone();
        if img.width == 0 || img.height == 0 || img.metres.len() != img.width * img.height {
            return Err(bad(
                &file,
                frame.t,
                format!(
                    "depth image {}x{} holds {} values, expected {}",
                    img.width,
                    img.height,
                    img.metres.len(),
                    img.width * img.height
                ),
            ));
        }
        self.check_expected_size(Stream::Depth, frame.t, img.width, img.height)?;
        let scale = self.config.depth_scale;
        let mut bytes = Vec::with_capacity(img.metres.len() * 2);
        let mut no_data = 0usize;
        for (k, &m) in img.metres.iter().enumerate() {
            let raw = if m == 0.0 || m.is_nan() {
                no_data += 1;
                0u16
            } else {
                let r = (m as f64 * scale).round();
                if !(1.0..=65535.0).contains(&r) {
                    return Err(bad(
                        &file,
                        frame.t,
                        format!(
                            "depth {m} m at pixel ({}, {}) does not fit 16 bits at {scale} units \
                             per metre (range {} to {} m)",
                            k % img.width,
                            k / img.width,
                            0.5 / scale,
                            65535.0 / scale
                        ),
                    ));
                }
                r as u16
            };
            bytes.extend_from_slice(&raw.to_be_bytes());
        }
        let name = format!("depth/{}.png", format_micros(us));
        self.image_dir("depth")?;
        write_png(
            self.storage.as_ref(),
            &self.dir.join(&name),
            img.width,
            img.height,
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
            &bytes,
        )?;
        self.depth.append(
            self.storage.as_ref(),
            us,
            &format!("{} {name}", format_micros(us)),
        )?;
        self.stats.depth += 1;
        self.stats.depth_no_data_pixels += no_data as u64;
        Ok(no_data)
    }

    pub fn write_encoder(&mut self, r: &EncoderReading) -> Result<(), DatasetError> {
        let us = self.encoders.check_t(r.t)?;
        self.encoders.append(
            self.storage.as_ref(),
            us,
            &format!("{} {} {}", format_micros(us), r.left, r.right),
        )?;
        self.stats.encoders += 1;
        Ok(())
    }

    /// Writes one velocity sample; speed and turn rate must be finite.
    pub fn write_velocity(&mut self, v: &VelocitySample) -> Result<(), DatasetError> {
        let us = self.velocity.check_t(v.t)?;
        if !(v.v_m_per_s.is_finite() && v.omega_rad_per_s.is_finite()) {
            return Err(bad(
                &self.velocity.file,
                v.t,
                format!(
                    "speed {} m/s or turn rate {} rad/s is not finite",
                    v.v_m_per_s, v.omega_rad_per_s
                ),
            ));
        }
        self.velocity.append(
            self.storage.as_ref(),
            us,
            &format!(
                "{} {} {}",
                format_micros(us),
                v.v_m_per_s,
                v.omega_rad_per_s
            ),
        )?;
        self.stats.velocity += 1;
        Ok(())
    }

    pub fn write_accel(&mut self, a: &AccelSample) -> Result<(), DatasetError> {
        let us = self.accel.check_t(a.t)?;
        let f = a.specific_force;
        if !(f.x.is_finite() && f.y.is_finite() && f.z.is_finite()) {
            return Err(bad(
                &self.accel.file,
                a.t,
                format!("specific force ({}, {}, {}) is not finite", f.x, f.y, f.z),
            ));
        }
        self.accel.append(
            self.storage.as_ref(),
            us,
            &format!("{} {} {} {}", format_micros(us), f.x, f.y, f.z),
        )?;
        self.stats.accelerometer += 1;
        Ok(())
    }

    /// Writes duties in [0, 1] as integer PWM (rounded to `brake_pwm_steps`).
    pub fn write_brake(&mut self, b: &BrakeCommand) -> Result<(), DatasetError> {
        let us = self.brakes.check_t(b.t)?;
        let steps = self.config.brake_pwm_steps as f64;
        let mut pwm = [0u32; 2];
        for (k, (side, d)) in [("left", b.left), ("right", b.right)]
            .into_iter()
            .enumerate()
        {
            if !(0.0..=1.0).contains(&d) {
                return Err(bad(
                    &self.brakes.file,
                    b.t,
                    format!("{side} duty {d} is not in [0, 1]"),
                ));
            }
            pwm[k] = (d * steps).round() as u32;
        }
        self.brakes.append(
            self.storage.as_ref(),
            us,
            &format!("{} {} {}", format_micros(us), pwm[0], pwm[1]),
        )?;
        self.stats.brakes += 1;
        Ok(())
    }

    /// Landmarks seen in one image share its timestamp; each id at most once per instant.
    pub fn write_landmark(&mut self, o: &LandmarkObservation) -> Result<(), DatasetError> {
        let us = self.landmarks.check_t(o.t)?;
        if !(o.range.is_finite() && o.range >= 0.0) {
            return Err(bad(
                &self.landmarks.file,
                o.t,
                format!("range {} is not a finite number >= 0", o.range),
            ));
        }
        if !o.bearing.is_finite() {
            return Err(bad(
                &self.landmarks.file,
                o.t,
                format!("bearing {} is not finite", o.bearing),
            ));
        }
        self.landmarks.append(
            self.storage.as_ref(),
            us,
            &format!("{} {} {} {}", format_micros(us), o.id, o.range, o.bearing),
        )?;
        self.stats.landmarks += 1;
        Ok(())
    }

    pub fn write_ground_truth(&mut self, g: &GroundTruthPose) -> Result<(), DatasetError> {
        let us = self.ground_truth.check_t(g.t)?;
        let tr = g.pose.translation.vector;
        let q = g.pose.rotation.quaternion();
        if !(tr.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite())) {
            return Err(bad(&self.ground_truth.file, g.t, "pose is not finite"));
        }
        let line = tum_line(g.t, &g.pose);
        // tum_line formats the stamp itself; replace it with the microsecond text used everywhere.
        let rest = line.split_once(' ').map_or("", |(_, r)| r);
        self.ground_truth.append(
            self.storage.as_ref(),
            us,
            &format!("{} {rest}", format_micros(us)),
        )?;
        self.stats.ground_truth += 1;
        Ok(())
    }

    fn flush_all(&mut self) -> Result<(), DatasetError> {
        let storage = self.storage.as_ref();
        for s in [
            &mut self.rgb,
            &mut self.depth,
            &mut self.encoders,
            &mut self.velocity,
            &mut self.accel,
            &mut self.brakes,
            &mut self.landmarks,
            &mut self.ground_truth,
        ] {
            s.write_out(storage)?;
        }
        Ok(())
    }

    /// Flushes every file and reports what was written.
    pub fn finish(mut self) -> Result<WriteStats, DatasetError> {
        self.flush_all()?;
        Ok(self.stats.clone())
    }
}

impl Drop for DatasetWriter {
    /// A recorder that stops on an error still leaves every sample written so far readable.
    fn drop(&mut self) {
        let _ = self.flush_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_print_in_microseconds() {
        assert_eq!(
            format_micros(micros(1311868164.363181)),
            "1311868164.363181"
        );
        assert_eq!(format_micros(micros(0.5)), "0.500000");
        assert_eq!(format_micros(micros(-1.25)), "-1.250000");
        assert_eq!(format_micros(micros(-0.000001)), "-0.000001");
    }

    /// A disk that fills up for a while and is then cleared: the encoder lines written meanwhile
    /// wait in memory, the depth frames fail and are written again, and the dataset ends up
    /// holding every sample once, in order, with no temporary file left.
    #[test]
    fn a_full_disk_fails_the_images_keeps_the_lines_and_a_retry_writes_them() {
        use crate::dataset::{Dataset, DatasetConfig};
        use crate::sensors::DepthImage;
        use crate::sim::inject::DiskGate;
        let dir = tempfile::tempdir().unwrap();
        let disk = DiskGate::new();
        let config = DatasetConfig {
            images: None,
            ..DatasetConfig::default()
        };
        let mut w = DatasetWriter::create(dir.path(), &config)
            .unwrap()
            .with_storage(disk.storage());
        let mut image = DepthImage::new(8, 6);
        image.metres.fill(1.5);
        let mut failed = 0;
        for k in 0..3000 {
            let t = 10.0 + k as f64 * 0.01;
            disk.set_full((1000..1800).contains(&k));
            w.write_encoder(&EncoderReading {
                t,
                left: k,
                right: 2 * k,
            })
            .unwrap();
            if k % 3 == 0 {
                let frame = DepthFrame {
                    t,
                    image: image.clone(),
                };
                while let Err(e) = w.write_depth(&frame) {
                    assert!(e.to_string().contains("no space left"), "{e}");
                    failed += 1;
                    // The disk is cleared while the writer waits on it.
                    if failed % 5 == 0 {
                        disk.set_full(false);
                    }
                }
            }
        }
        assert!(failed > 100, "{failed}");
        let stats = w.finish().unwrap();
        assert_eq!((stats.encoders, stats.depth), (3000, 1000));
        let ds = Dataset::open(dir.path()).unwrap();
        let counts: Vec<i64> = ds.encoder_readings().iter().map(|r| r.left).collect();
        assert_eq!(counts, (0..3000).collect::<Vec<i64>>());
        assert_eq!(ds.depth_index().len(), 1000);
        assert_eq!(ds.load_depth(999).unwrap().image.metres, image.metres);
        let parts = std::fs::read_dir(dir.path().join("depth"))
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with(".part")
            })
            .count();
        assert_eq!(parts, 0);
    }

    /// While the disk stays full the lines wait, up to a bound; past it a line is refused and
    /// nothing of it is kept, and the lines held are written once the disk is back.
    #[test]
    fn lines_wait_for_a_full_disk_up_to_a_bound() {
        use crate::dataset::{Dataset, DatasetConfig};
        use crate::sim::inject::DiskGate;
        let dir = tempfile::tempdir().unwrap();
        let disk = DiskGate::new();
        let mut w = DatasetWriter::create(dir.path(), &DatasetConfig::default())
            .unwrap()
            .with_storage(disk.storage());
        disk.set_full(true);
        let mut k = 0i64;
        let refused = loop {
            let r = EncoderReading {
                t: 1.0 + k as f64 * 1e-3,
                left: k,
                right: k,
            };
            match w.write_encoder(&r) {
                Ok(()) => k += 1,
                Err(e) => break (k, e),
            }
            assert!(k < 1_000_000, "never refused");
        };
        assert!(refused.0 > 50_000, "{}", refused.0);
        assert!(
            refused.1.to_string().contains("encoders.txt"),
            "{}",
            refused.1
        );
        disk.set_full(false);
        w.finish().unwrap();
        let ds = Dataset::open(dir.path()).unwrap();
        assert_eq!(ds.encoder_readings().len() as i64, refused.0);
        assert_eq!(ds.encoder_readings().last().unwrap().left, refused.0 - 1);
    }
}
