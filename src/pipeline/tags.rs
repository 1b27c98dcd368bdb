//! AprilTag detection on its own thread, beside the loop: the costliest step (about 9 ms a whole
//! colour frame, 2 ms in the regions where the localizer's mapped tags should be) never holds up
//! a frame's brake command. Each colour frame goes with the localizer's forecasts as of its step
//! ([`tag_forecasts`]).
//!
//! Two hand-offs:
//! - [`Handoff::NextFrame`] (the simulator, a recording): the tags of the colour frame that went
//!   with frame k are used at frame k + 1, waited for if need be. Deterministic: the same seed
//!   gives the same bits however fast the machine.
//! - [`Handoff::WhenReady`] (the devices): a step takes whatever the detector has finished and
//!   never waits; a colour frame that comes while the detector is busy is skipped (counted).

use crate::config::{KinectCalibration, LandmarkConfig, RegionConfig};
use crate::landmarks::{LandmarkError, RejectionCounts, SearchCounts, TagForecast, TagFrontEnd};
use crate::localize::Localizer;
use crate::sensors::{DepthFrame, LandmarkObservation, RgbFrame};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handoff {
    /// The tags of a frame's colour image are used by that frame (the frame waits for them).
    SameFrame,
    /// ... by the next frame (waited for if need be): deterministic, and the detector runs
    /// while the frame is stepped.
    NextFrame,
    /// ... by the first frame after they are found: a frame never waits (the devices).
    WhenReady,
}

/// What the detector did, for summaries and benches.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DetectionStats {
    /// Colour frames handed to the detector.
    pub submitted: u64,
    /// Colour frames skipped because the detector was still busy (only when ready).
    pub skipped_busy: u64,
    /// Detector results used by a step.
    pub used: u64,
    /// Wall-clock seconds the detector spent (on its own thread).
    pub detect_seconds: f64,
    /// Wall-clock ms from a colour frame's arrival to its tags being used by a step.
    pub latency_ms: Vec<f64>,
    /// How the frames were searched (whole, in predicted regions, not at all), as of the last
    /// result used.
    pub search: SearchCounts,
}

struct Job {
    rgb: RgbFrame,
    depth: DepthFrame,
    /// The mapped tags as the walker expects to see them (`None`: search the whole frame).
    forecasts: Option<Vec<TagForecast>>,
    arrived: Instant,
}

struct Done {
    observations: Vec<LandmarkObservation>,
    counts: RejectionCounts,
    search: SearchCounts,
    seconds: f64,
    arrived: Instant,
}

pub struct TagStage {
    handoff: Handoff,
    jobs: Option<SyncSender<Job>>,
    done: Receiver<Done>,
    worker: Option<JoinHandle<()>>,
    in_flight: bool,
    counts: RejectionCounts,
    stats: DetectionStats,
    regions: RegionConfig,
}

impl TagStage {
    /// Starts the detector thread (the detector is built there: the C library's state stays on
    /// one thread).
    pub fn start(
        config: &LandmarkConfig,
        kinect: &KinectCalibration,
        handoff: Handoff,
    ) -> Result<Self, LandmarkError> {
        let (jobs_tx, jobs_rx) = sync_channel::<Job>(1);
        let (done_tx, done_rx) = sync_channel::<Done>(1);
        let (ready_tx, ready_rx) = sync_channel::<Result<(), LandmarkError>>(1);
        let regions = config.regions.clone();
        let (config, kinect) = (config.clone(), *kinect);
        let worker = std::thread::Builder::new()
            .name("tag-detector".into())
            .spawn(move || {
                let mut front_end = match TagFrontEnd::new(&config, &kinect) {
                    Ok(f) => {
                        let _ = ready_tx.send(Ok(()));
                        f
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                for job in jobs_rx {
                    let clock = Instant::now();
                    let tags = front_end.observe_forecast(
                        &job.rgb,
                        Some(&job.depth),
                        job.forecasts.as_deref(),
                    );
                    let done = Done {
                        observations: tags.observations,
                        counts: *front_end.counts(),
                        search: *front_end.search_counts(),
                        seconds: clock.elapsed().as_secs_f64(),
                        arrived: job.arrived,
                    };
                    if done_tx.send(done).is_err() {
                        return;
                    }
                }
            })
            .map_err(|e| LandmarkError::Config(format!("cannot start the tag detector: {e}")))?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                return Err(LandmarkError::Config(
                    "the tag detector thread ended at start".into(),
                ))
            }
        }
        Ok(TagStage {
            handoff,
            jobs: Some(jobs_tx),
            done: done_rx,
            worker: Some(worker),
            in_flight: false,
            counts: RejectionCounts::default(),
            stats: DetectionStats::default(),
            regions,
        })
    }

    /// The detector `config`'s localizer needs: `None` when it uses no landmarks.
    pub fn for_config(
        config: &crate::config::RunConfig,
        calibration: &crate::config::Calibration,
        handoff: Handoff,
    ) -> Result<Option<Self>, LandmarkError> {
        if !config.localizer.kind.uses_landmarks() {
            return Ok(None);
        }
        Self::start(&config.landmarks, &calibration.kinect, handoff).map(Some)
    }

    /// The observations to use at this step: the detector's last result, if it is due (waited
    /// for) or finished (taken).
    pub fn take(&mut self) -> Vec<LandmarkObservation> {
        if !self.in_flight {
            return Vec::new();
        }
        let done = match self.handoff {
            Handoff::SameFrame | Handoff::NextFrame => self.done.recv().ok(),
            Handoff::WhenReady => match self.done.try_recv() {
                Ok(d) => Some(d),
                Err(TryRecvError::Empty) => return Vec::new(),
                Err(TryRecvError::Disconnected) => None,
            },
        };
        self.in_flight = false;
        let Some(done) = done else {
            return Vec::new();
        };
        self.counts = done.counts;
        self.stats.search = done.search;
        self.stats.used += 1;
        self.stats.detect_seconds += done.seconds;
        self.stats
            .latency_ms
            .push(done.arrived.elapsed().as_secs_f64() * 1e3);
        done.observations
    }

    /// Hands a colour frame (and the depth frame that refines its ranges) to the detector, with
    /// where `localizer` (its pose estimate and map, as of this frame) expects the mapped tags
    /// (none given, or none kept: the whole frame is searched).
    pub fn submit(
        &mut self,
        rgb: RgbFrame,
        depth: &DepthFrame,
        arrived: Instant,
        localizer: Option<&dyn Localizer>,
    ) {
        if self.in_flight {
            // Only when ready: the previous frame's tags are not taken yet.
            self.stats.skipped_busy += 1;
            return;
        }
        let Some(jobs) = &self.jobs else { return };
        let job = Job {
            rgb,
            depth: depth.clone(),
            forecasts: localizer.and_then(|l| tag_forecasts(l, &self.regions)),
            arrived,
        };
        if jobs.send(job).is_ok() {
            self.in_flight = true;
            self.stats.submitted += 1;
        }
    }

    pub fn handoff(&self) -> Handoff {
        self.handoff
    }

    /// What the front-end has accepted and rejected, by reason, as of its last result used.
    pub fn counts(&self) -> RejectionCounts {
        self.counts
    }

    pub fn stats(&self) -> &DetectionStats {
        &self.stats
    }
}

/// The localizer's mapped tags as the walker expects to see them; `None` when it keeps no
/// landmark map (dead reckoning driving while a FastSLAM shadow needs the tags, say): the
/// detector then searches whole frames.
pub fn tag_forecasts(localizer: &dyn Localizer, config: &RegionConfig) -> Option<Vec<TagForecast>> {
    localizer.keeps_landmarks().then(|| {
        localizer
            .landmarks_from_walker()
            .into_iter()
            .map(|l| TagForecast::new(l.id, l.mean, l.covariance, config))
            .collect()
    })
}

impl Drop for TagStage {
    fn drop(&mut self) {
        // Closing the job queue ends the worker after its current job; taking what it still
        // hands over until it hangs up keeps it from blocking on a result nobody will take.
        self.jobs = None;
        while self.done.recv().is_ok() {}
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LoadedConfig;
    use crate::sensors::{DepthImage, RgbImage};

    fn stage(handoff: Handoff) -> TagStage {
        let loaded = LoadedConfig::builtin();
        TagStage::start(&loaded.run.landmarks, &loaded.calibration.kinect, handoff).unwrap()
    }

    fn frames(t: f64) -> (RgbFrame, DepthFrame) {
        let k = LoadedConfig::builtin().calibration.kinect;
        let (w, h) = (k.rgb.width_px as usize, k.rgb.height_px as usize);
        (
            RgbFrame {
                t,
                image: RgbImage::new(w, h),
            },
            DepthFrame {
                t,
                image: DepthImage::new(w, h),
            },
        )
    }

    #[test]
    fn when_ready_a_busy_detector_skips_the_frame_and_a_step_never_waits_for_it() {
        let mut s = stage(Handoff::WhenReady);
        let (rgb, depth) = frames(0.0);
        s.submit(rgb.clone(), &depth, Instant::now(), None);
        // Its result not taken yet: the next colour frame is skipped, not queued.
        s.submit(rgb, &depth, Instant::now(), None);
        assert_eq!((s.stats().submitted, s.stats().skipped_busy), (1, 1));
        // Steps take whatever is finished; the blank frame's result comes, with no tags.
        let mut polls = 0;
        while s.stats().used == 0 {
            assert!(s.take().is_empty());
            polls += 1;
            assert!(polls < 100_000, "the detector never answered");
            std::thread::yield_now();
        }
        assert_eq!(s.counts().accepted, 0);
    }

    #[test]
    fn only_a_localizer_that_keeps_a_landmark_map_gives_forecasts() {
        use crate::config::LocalizerKind;
        use crate::localize::{build_localizer, LocalizerSetup};
        let loaded = LoadedConfig::builtin();
        let c = &loaded.calibration;
        let odometry = crate::config::OdometryCalibration::from_walker(&c.walker, &c.encoders);
        let setup = LocalizerSetup::new(&loaded.run.localizer, &odometry, 1);
        let regions = &loaded.run.landmarks.regions;
        let dr = build_localizer(LocalizerKind::DeadReckoning, &setup).unwrap();
        assert!(tag_forecasts(dr.as_ref(), regions).is_none());
        // FastSLAM mapping with nothing mapped yet: a forecast of no tags (regions: none).
        let fs = build_localizer(LocalizerKind::FastSlam2, &setup).unwrap();
        assert_eq!(tag_forecasts(fs.as_ref(), regions), Some(Vec::new()));
    }

    #[test]
    fn next_frame_hands_every_result_to_the_following_step() {
        let mut s = stage(Handoff::NextFrame);
        assert!(s.take().is_empty(), "nothing submitted, nothing waited for");
        for k in 0..3 {
            let (rgb, depth) = frames(k as f64);
            s.submit(rgb, &depth, Instant::now(), None);
            s.take();
        }
        assert_eq!((s.stats().submitted, s.stats().used), (3, 3));
        assert_eq!(s.stats().skipped_busy, 0);
    }
}
