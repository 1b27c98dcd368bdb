//! The data that flows between sources (recordings, the simulator, the real walker) and the pipeline.
//!
//! Every sample carries `t`, seconds on the source's clock. Units are SI; images keep the
//! sensor's layout (row-major, top-left first).

use crate::geometry::Pose3;
use nalgebra::Vector3;

/// Seconds on the source's clock.
pub type Time = f64;

/// Cumulative raw counter values of both rear-wheel encoders as the board reports them.
/// They may wrap around at the counter width; [`crate::localize::Odometer`] unwraps them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderReading {
    pub t: Time,
    pub left: i64,
    pub right: i64,
}

/// Odometry as velocities, the way landmark datasets such as UTIAS MR.CLAM record it: forward
/// speed of the walker-frame origin (the rear-axle midpoint) along the walker's +x, m/s, and turn
/// rate, rad/s (counter-clockwise positive). Each sample holds from its `t` until the next one
/// (zero-order hold); [`crate::localize::velocity_deltas`] turns a stream into wheel travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocitySample {
    pub t: Time,
    pub v_m_per_s: f64,
    pub omega_rad_per_s: f64,
}

/// A depth image in metres; 0.0 marks a pixel without a valid return (the Kinect's convention).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    pub width: usize,
    pub height: usize,
    /// Row-major, `width * height` values.
    pub metres: Vec<f32>,
}

impl DepthImage {
    pub fn new(width: usize, height: usize) -> Self {
        DepthImage {
            width,
            height,
            metres: vec![0.0; width * height],
        }
    }
    /// Depth at column `u`, row `v`, or `None` outside the image or where there is no return.
    pub fn at(&self, u: usize, v: usize) -> Option<f32> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let d = self.metres[v * self.width + u];
        (d > 0.0 && d.is_finite()).then_some(d)
    }
}

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl RgbImage {
    pub fn new(width: usize, height: usize) -> Self {
        RgbImage {
            width,
            height,
            data: vec![0; width * height * 3],
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    pub t: Time,
    pub image: DepthImage,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RgbFrame {
    pub t: Time,
    pub image: RgbImage,
}

/// Specific force measured by the Kinect's accelerometer, m/s^2 in the camera frame
/// (z forward, x right, y down). At rest it points opposite to gravity: (0, -9.81, 0) for a level camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelSample {
    pub t: Time,
    pub specific_force: Vector3<f64>,
}

/// Brake command as PWM duty in [0, 1] for each rear wheel's brake (the board maps it to 0-255).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakeCommand {
    pub t: Time,
    pub left: f64,
    pub right: f64,
}

impl BrakeCommand {
    /// Both brakes released: the fail-safe state.
    pub fn released(t: Time) -> Self {
        BrakeCommand {
            t,
            left: 0.0,
            right: 0.0,
        }
    }
}

/// A landmark seen from the walker: range in metres and bearing in radians (counter-clockwise from
/// the walker's +x) of the landmark's centre, in the walker frame (origin at the rear-axle midpoint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkObservation {
    pub t: Time,
    pub id: u32,
    pub range: f64,
    pub bearing: f64,
}

/// A ground-truth pose (`world_from_body` of whatever body the dataset declares).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruthPose {
    pub t: Time,
    pub pose: Pose3,
}

/// One timestamped sample from the walker's sensors, as a source yields it: the devices, the
/// simulator or a recording. The one type every source, recorder and loop speaks.
#[derive(Debug, Clone, PartialEq)]
pub enum Sample {
    Encoder(EncoderReading),
    /// Velocity odometry (landmark datasets record it instead of encoder counts).
    Velocity(VelocitySample),
    Accel(AccelSample),
    Depth(DepthFrame),
    Rgb(RgbFrame),
    /// A landmark seen elsewhere (a recording's `landmarks.txt`).
    Landmark(LandmarkObservation),
    /// Where the walker truly was (a simulator or a motion-capture system knows it).
    GroundTruth(GroundTruthPose),
}

impl Sample {
    pub fn t(&self) -> Time {
        match self {
            Sample::Encoder(s) => s.t,
            Sample::Velocity(s) => s.t,
            Sample::Accel(s) => s.t,
            Sample::Depth(s) => s.t,
            Sample::Rgb(s) => s.t,
            Sample::Landmark(s) => s.t,
            Sample::GroundTruth(s) => s.t,
        }
    }
}

/// Why a source or sink stopped working.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceError {
    #[error("the {device} is gone: {reason}")]
    DeviceGone {
        device: &'static str,
        reason: String,
    },
    /// The link to a device went quiet (no report within its watchdog): the brakes cannot be
    /// commanded until it reports again, but the walk goes on. Reported once per loss.
    #[error("the {device} link is lost: nothing heard for {since_s:.3} s")]
    LinkLost { device: &'static str, since_s: f64 },
    #[error("{0}")]
    Other(String),
}

/// Samples in: the devices, the simulator, a recording. All on one clock (seconds).
pub trait SampleSource {
    /// The next sample, waiting at most `timeout_s`. `Ok(None)`: none came in time, or (for a
    /// source that delivers in batches, like the simulator's time slices) the batch is over.
    fn next_sample(&mut self, timeout_s: f64) -> Result<Option<Sample>, SourceError>;
    /// Now, on the samples' clock.
    fn now(&self) -> Time;
    /// Whether the source is exhausted (a simulated walk's end, a recording's last line; a real
    /// walker runs until stopped).
    fn finished(&self) -> bool {
        false
    }
    /// When the sample last returned reached the laptop, if known (latency is measured from
    /// then); `None`: when it was returned.
    fn arrived(&self) -> Option<std::time::Instant> {
        None
    }
    /// Whether samples come at the world's pace (the devices). A real-time source has its frames
    /// acted on as they arrive and its recorder may drop rather than hold the walker up; the
    /// others (simulator, recording) are deterministic: a frame is acted on once everything of
    /// its instant has been read, and a recorder is waited for.
    fn real_time(&self) -> bool {
        true
    }
    /// The walker's true pose now, where the source knows it (a simulator), for evaluation only.
    fn truth(&self) -> Option<crate::geometry::Pose2> {
        None
    }
}

/// Brake commands out: the board, the simulated brakes, a log.
pub trait CommandSink {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError>;
}

/// Both halves of a walker: samples in, brake commands out.
pub trait WalkerIo: SampleSource + CommandSink {}

impl<T: SampleSource + CommandSink + ?Sized> WalkerIo for T {}

/// A source and a separate sink as one walker (a recording replayed into a command log).
pub struct Paired<S, K> {
    pub source: S,
    pub sink: K,
}

impl<S: SampleSource, K> SampleSource for Paired<S, K> {
    fn next_sample(&mut self, timeout_s: f64) -> Result<Option<Sample>, SourceError> {
        self.source.next_sample(timeout_s)
    }
    fn now(&self) -> Time {
        self.source.now()
    }
    fn finished(&self) -> bool {
        self.source.finished()
    }
    fn arrived(&self) -> Option<std::time::Instant> {
        self.source.arrived()
    }
    fn real_time(&self) -> bool {
        self.source.real_time()
    }
    fn truth(&self) -> Option<crate::geometry::Pose2> {
        self.source.truth()
    }
}

impl<S, K: CommandSink> CommandSink for Paired<S, K> {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError> {
        self.sink.send_brakes(command)
    }
}

/// A sink that keeps every command (a replay's log, what a test checks).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommandLog {
    pub commands: Vec<BrakeCommand>,
}

impl CommandSink for CommandLog {
    fn send_brakes(&mut self, command: &BrakeCommand) -> Result<(), SourceError> {
        self.commands.push(*command);
        Ok(())
    }
}
