//! The simulator: world, walker dynamics, simulated user and sensors, advanced in fixed physics
//! steps, each sensor emitting at its own rate. The brake command is the only input from outside,
//! so the braking pipeline closes the loop through [`Simulator::set_brake_command`].

use super::contact::{
    body_parts, BodyPart, CollisionEvent, CollisionTracker, ContactRecord, ContactTally, Motion,
    Touch,
};
use super::kinect::{KinectRenderer, RenderOptions, MAX_DEPTH_DECIMATION};
use super::user::{ObstacleSense, SimUser, UserFeel, UserPhase, UserProfile};
use super::world::{self, World};
use super::{AppliedHandleForces, EncoderSim, FloorCondition, WalkerSim, WalkerState};
use crate::config::Calibration;
use crate::geometry::pose3_from_pose2;
use crate::sensors::{
    AccelSample, BrakeCommand, DepthFrame, EncoderReading, GroundTruthPose, RgbFrame, Sample,
};
use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The floor the walker rolls on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Floor {
    #[default]
    Clean,
    Dusty,
}

impl Floor {
    pub fn condition(&self) -> FloorCondition {
        match self {
            Floor::Clean => FloorCondition::clean(),
            Floor::Dusty => FloorCondition::dusty(),
        }
    }
}

/// Everything that determines a simulated run (stored in a recording's dataset.toml, so the run
/// can be reproduced bit for bit with the same calibration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// A built-in world's name or a world file's path.
    pub world: String,
    pub floor: Floor,
    /// The user's parameters (the profile before per-individual variation, which the seed draws).
    pub user: UserProfile,
    pub seed: u64,
    /// The run stops after this long even if the route is not done.
    pub duration_s: f64,
    pub physics_step_s: f64,
    pub encoder_rate_hz: f64,
    /// Depth and accelerometer frames per second.
    pub frame_rate_hz: f64,
    /// RGB frames per second; at most the frame rate, each RGB frame taken with a depth frame.
    /// Lower than the depth rate when storage matters (tag detection runs at its own, lower rate).
    pub rgb_rate_hz: f64,
    pub ground_truth_rate_hz: f64,
    pub render_depth: bool,
    pub render_rgb: bool,
    /// Per-channel sensor noise of the RGB camera (linear light, standard deviation); the
    /// renderer's default when absent. Noise is what makes RGB PNGs large.
    #[serde(default = "default_rgb_noise")]
    pub rgb_noise_sigma: f64,
    /// Render only every k-th depth row and column (1..=64; 1, the default, renders every
    /// pixel): [`DepthOptions::decimation`](super::kinect::DepthOptions::decimation). The
    /// frames stay full size with the unrendered pixels 0 ("no return"); a braking pipeline
    /// whose perception decimates by the same k sees the same points (up to the edge-drop
    /// caveat documented on [`KinectRenderer::render_depth`]) at little more than 1/k^2 of the
    /// cost, which is what makes closed-loop trials run many times faster than real time.
    #[serde(default = "default_depth_decimation")]
    pub depth_decimation: u32,
}

fn default_rgb_noise() -> f64 {
    super::kinect::RgbOptions::default().noise_sigma as f64
}

fn default_depth_decimation() -> u32 {
    1
}

impl SimSettings {
    pub fn new(world: &str, floor: Floor, user: UserProfile, seed: u64, duration_s: f64) -> Self {
        SimSettings {
            world: world.to_string(),
            floor,
            user,
            seed,
            duration_s,
            physics_step_s: 0.001,
            encoder_rate_hz: 100.0,
            frame_rate_hz: 30.0,
            rgb_rate_hz: 30.0,
            ground_truth_rate_hz: 100.0,
            render_depth: true,
            render_rgb: true,
            rgb_noise_sigma: default_rgb_noise(),
            depth_decimation: default_depth_decimation(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    World(#[from] world::WorldError),
    #[error("simulator setting `{key}`: {message}")]
    Setting { key: &'static str, message: String },
    #[error("walker model: {0}")]
    Dynamics(#[from] super::DynamicsError),
    #[error("encoders: {0}")]
    Encoders(#[from] super::EncoderSimError),
    #[error("Kinect renderer: {0}")]
    Kinect(#[from] super::kinect::KinectError),
    #[error("the route of world `{0}` has fewer than one waypoint")]
    NoRoute(String),
}

/// The corner radius of the route the user follows: tighter than the world's own rounding,
/// because following a path with a look-ahead cuts its corners by about as much again.
const USER_TURN_RADIUS_M: f64 = 0.25;

/// The user's view of the room: obstacles in the band a walker can hit.
struct Sight<'a>(&'a World);

impl ObstacleSense for Sight<'_> {
    fn free_distance(
        &self,
        origin: Vector2<f64>,
        direction: Vector2<f64>,
        max: f64,
    ) -> Option<f64> {
        self.0
            .first_obstacle_along(origin, direction, (0.05, 1.0), max)
    }
}

/// Independent random streams, one per consumer, so adding one does not shift the others.
mod stream {
    pub const USER: u64 = 1;
    pub const DEPTH: u64 = 2;
    pub const RGB: u64 = 3;
    pub const ACCEL: u64 = 4;
}

fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// A sampler that fires every `period` seconds of simulated time, on a fixed grid.
#[derive(Debug, Clone, Copy)]
struct Every {
    period: f64,
    next: u64,
}

impl Every {
    fn new(rate_hz: f64) -> Self {
        Every {
            period: 1.0 / rate_hz,
            next: 0,
        }
    }
    /// True (once) when time `t` has reached the next grid point.
    fn due(&mut self, t: f64) -> bool {
        if t + 1e-9 >= self.next as f64 * self.period {
            self.next += 1;
            true
        } else {
            false
        }
    }
}

/// The simulated walker in its room with its user.
pub struct Simulator {
    settings: SimSettings,
    world: World,
    walker: WalkerSim,
    user: SimUser,
    encoders: EncoderSim,
    renderer: KinectRenderer,
    parts: Vec<world::BodyPart>,
    part_kinds: Vec<BodyPart>,
    tracker: CollisionTracker,
    brakes: BrakeCommand,
    step: u64,
    frames: Every,
    rgb_frames: Every,
    ground_truth: Every,
    last_velocity: Vector2<f64>,
    rng_depth: ChaCha8Rng,
    rng_rgb: ChaCha8Rng,
    rng_accel: ChaCha8Rng,
    encoder_buf: Vec<EncoderReading>,
    contacts: Vec<world::Contact>,
    touches: Vec<Touch>,
    /// Where the walker last touched something (walker frame, the mean of that step's touches).
    last_touch: Option<Vector2<f64>>,
}

impl Simulator {
    pub fn new(settings: SimSettings, calibration: &Calibration) -> Result<Self, SimError> {
        let mut render = RenderOptions::default();
        render.rgb.noise_sigma = settings.rgb_noise_sigma as f32;
        Self::with_render_options(settings, calibration, render)
    }

    /// [`Simulator::new`] with explicit render options, except their depth decimation: that is
    /// `settings.depth_decimation` (which a recording stores).
    pub fn with_render_options(
        settings: SimSettings,
        calibration: &Calibration,
        mut render: RenderOptions,
    ) -> Result<Self, SimError> {
        let check = |key: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(SimError::Setting {
                    key,
                    message: format!("expected a value in [{lo}, {hi}], found {v}"),
                })
            }
        };
        check("duration_s", settings.duration_s, 0.0, 86_400.0)?;
        check("physics_step_s", settings.physics_step_s, 1e-5, 1e-3)?;
        check(
            "encoder_rate_hz",
            settings.encoder_rate_hz,
            1.0,
            1.0 / settings.physics_step_s,
        )?;
        check("frame_rate_hz", settings.frame_rate_hz, 0.1, 60.0)?;
        check(
            "rgb_rate_hz",
            settings.rgb_rate_hz,
            0.01,
            settings.frame_rate_hz,
        )?;
        check(
            "ground_truth_rate_hz",
            settings.ground_truth_rate_hz,
            1.0,
            1.0 / settings.physics_step_s,
        )?;
        if !(1..=MAX_DEPTH_DECIMATION).contains(&settings.depth_decimation) {
            return Err(SimError::Setting {
                key: "depth_decimation",
                message: format!(
                    "expected an integer in [1, {MAX_DEPTH_DECIMATION}], found {}",
                    settings.depth_decimation
                ),
            });
        }
        render.depth.decimation = settings.depth_decimation;
        let world = World::load(&settings.world)?;
        let mut walker = WalkerSim::new(
            &calibration.walker,
            &calibration.brakes,
            settings.floor.condition(),
        )?;
        let route = world.route();
        let start = route.start;
        walker.set_pose(start);
        // The user walks the route as the world rounds it (the path checked to be walkable).
        let mut waypoints: Vec<Vector2<f64>> = Vec::new();
        for p in route.sample_poses(0.05, USER_TURN_RADIUS_M) {
            let q = p.translation();
            if waypoints.last().is_none_or(|l| (q - l).norm() > 1e-6) {
                waypoints.push(q);
            }
        }
        if waypoints.len() < 2 {
            return Err(SimError::NoRoute(world.name().to_string()));
        }
        let user = SimUser::new(
            settings.user.clone(),
            waypoints,
            rng_seed(settings.seed, stream::USER),
        );
        let encoders = EncoderSim::with_rate(&calibration.encoders, settings.encoder_rate_hz)?;
        let renderer = KinectRenderer::new(&calibration.kinect, render)?;
        let shapes = body_parts(&calibration.walker, &calibration.kinect);
        let parts = shapes
            .iter()
            .map(|s| world::BodyPart {
                name: format!("{:?}", s.part),
                rect: world::Rect2::new(s.centre.x, s.centre.y, s.half_length, s.half_width, 0.0),
                z_min: s.z_min,
                z_max: s.z_max,
            })
            .collect();
        let part_kinds = shapes.iter().map(|s| s.part).collect();
        let front_x = calibration.walker.frame.length_m - calibration.walker.frame.rear_overhang_m;
        Ok(Simulator {
            frames: Every::new(settings.frame_rate_hz),
            rgb_frames: Every::new(settings.rgb_rate_hz),
            ground_truth: Every::new(settings.ground_truth_rate_hz),
            rng_depth: rng_for(settings.seed, stream::DEPTH),
            rng_rgb: rng_for(settings.seed, stream::RGB),
            rng_accel: rng_for(settings.seed, stream::ACCEL),
            settings,
            world,
            walker,
            user,
            encoders,
            renderer,
            parts,
            part_kinds,
            tracker: CollisionTracker::new(front_x),
            brakes: BrakeCommand::released(0.0),
            step: 0,
            last_velocity: Vector2::zeros(),
            encoder_buf: Vec::new(),
            contacts: Vec::new(),
            touches: Vec::new(),
            last_touch: None,
        })
    }

    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn time(&self) -> f64 {
        self.step as f64 * self.settings.physics_step_s
    }
    pub fn walker(&self) -> &WalkerState {
        self.walker.state()
    }
    /// The collision events as the thesis counted them (`sim::contact::EventRules`).
    pub fn collisions(&self) -> &[CollisionEvent] {
        self.tracker.events()
    }
    /// Every raw contact, events and scrapes alike.
    pub fn contacts(&self) -> &[ContactRecord] {
        self.tracker.contacts()
    }
    /// Events by category, scrapes and raw contacts.
    pub fn contact_tally(&self) -> ContactTally {
        self.tracker.tally()
    }
    pub fn user(&self) -> &SimUser {
        &self.user
    }
    pub fn renderer(&self) -> &KinectRenderer {
        &self.renderer
    }

    /// The controller's brake command; it acts through the brakes' own response time. Non-finite
    /// or out-of-range duties are clamped to [0, 1] (NaN releases).
    pub fn set_brake_command(&mut self, cmd: BrakeCommand) {
        let clamp = |d: f64| {
            if d.is_finite() {
                d.clamp(0.0, 1.0)
            } else {
                0.0
            }
        };
        self.brakes = BrakeCommand {
            t: cmd.t,
            left: clamp(cmd.left),
            right: clamp(cmd.right),
        };
    }

    /// True once the user has arrived and stopped, or the duration is over.
    pub fn finished(&self) -> bool {
        let t = self.time();
        t >= self.settings.duration_s
            || (self.user.phase() == UserPhase::Arrived
                && self.walker.state().v_m_per_s.abs() < 0.02)
    }

    /// Runs the physics until time `until` (or the end), appending every sensor sample due on
    /// the way to `out` in time order.
    pub fn advance(&mut self, until: f64, out: &mut Vec<Sample>) -> Result<(), SimError> {
        let dt = self.settings.physics_step_s;
        while self.time() + 0.5 * dt < until && !self.finished() {
            self.physics_step(dt, out)?;
        }
        Ok(())
    }

    fn physics_step(&mut self, dt: f64, out: &mut Vec<Sample>) -> Result<(), SimError> {
        let t = self.time();
        // Sensors sample the state at the start of the step.
        self.emit_sensors(t, dt, out)?;
        let before = *self.walker.state();
        let feel = UserFeel {
            t,
            pose: before.pose(),
            speed: before.v_m_per_s,
            yaw_rate: before.omega_rad_per_s,
            brake_left: self.brakes.left,
            brake_right: self.brakes.right,
            in_contact: self.tracker.in_contact(),
            contact_at: self.last_touch.filter(|_| self.tracker.in_contact()),
        };
        let push = self.user.push(&feel, &Sight(&self.world));
        self.walker.step(
            dt,
            AppliedHandleForces::new(push.left_n, push.right_n),
            &self.brakes,
        )?;
        // Contact impedes motion: a step that would push a part into a solid is taken back and
        // the walker stops there (the user feels the bump and backs off).
        let after = self.walker.state().pose();
        self.world
            .contacts_into(&after, &self.parts, &mut self.contacts);
        self.touches.clear();
        for c in &self.contacts {
            let local = after.inverse_transform_point(c.point);
            self.touches.push(Touch {
                part: self.part_kinds[c.part],
                point: local,
                solid: c.solid,
            });
        }
        if !self.touches.is_empty() {
            let n = self.touches.len() as f64;
            self.last_touch = Some(self.touches.iter().map(|t| t.point).sum::<Vector2<f64>>() / n);
            let keep_t = self.walker.state().t;
            *self.walker.state_mut() = WalkerState {
                t: keep_t,
                ..before
            };
            self.walker.stop();
        }
        let now = t + dt;
        self.step += 1;
        // Collision events are kept by the tracker (`Simulator::collisions`), not streamed. It
        // judges a contact by the true motion after the contact's response.
        let s = self.walker.state();
        let motion = Motion {
            heading: s.heading_rad,
            speed: s.v_m_per_s,
            yaw_rate: s.omega_rad_per_s,
        };
        self.tracker
            .update(now, after.x, after.y, &motion, &self.touches);
        Ok(())
    }

    fn emit_sensors(&mut self, t: f64, dt: f64, out: &mut Vec<Sample>) -> Result<(), SimError> {
        let s = *self.walker.state();
        self.encoder_buf.clear();
        self.encoders.update(
            t,
            s.left.angle_rad,
            s.right.angle_rad,
            &mut self.encoder_buf,
        )?;
        out.extend(self.encoder_buf.drain(..).map(Sample::Encoder));
        let pose = s.pose();
        if self.ground_truth.due(t) {
            out.push(Sample::GroundTruth(GroundTruthPose {
                t,
                pose: pose3_from_pose2(&pose),
            }));
        }
        let (vx, vy) = s.world_velocity();
        let velocity = Vector2::new(vx, vy);
        let accel = (velocity - self.last_velocity) / dt;
        self.last_velocity = velocity;
        if self.frames.due(t) {
            let world_from_camera = self.renderer.world_from_camera(&pose);
            if self.settings.render_depth {
                let image = self.renderer.render_depth(
                    &self.world,
                    &world_from_camera,
                    &mut self.rng_depth,
                );
                out.push(Sample::Depth(DepthFrame { t, image }));
            }
            if self.settings.render_rgb && self.rgb_frames.due(t) {
                let world_from_rgb = self.renderer.world_from_rgb_camera(&world_from_camera);
                let image =
                    self.renderer
                        .render_rgb(&self.world, &world_from_rgb, &mut self.rng_rgb);
                out.push(Sample::Rgb(RgbFrame { t, image }));
            }
            let a = Vector3::new(accel.x, accel.y, 0.0);
            let f = self
                .renderer
                .accelerometer(&world_from_camera, &a, &mut self.rng_accel);
            out.push(Sample::Accel(AccelSample {
                t,
                specific_force: f,
            }));
        }
        Ok(())
    }
}

fn rng_seed(seed: u64, stream: u64) -> u64 {
    // SplitMix64 of (seed, stream): independent, fixed across crate versions.
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
