//! Samples to steps: the one place where a stream of samples becomes a [`FrameInput`].
//!
//! A depth frame goes with the encoder readings up to its instant (later ones wait for the next
//! frame), the newest accelerometer sample, the colour frame of its instant or before (used once)
//! and the landmarks recorded since the previous step. When it is stepped depends on the source:
//! - as it arrives, for a real-time source (every millisecond of latency counts);
//! - once everything of its instant has been read, for a deterministic one (the simulator, a
//!   recording): when a later sample or the frame's own accelerometer sample comes, the source
//!   pauses, or it ends. The same recording then groups its samples the same way every time.

use super::FrameInput;
use crate::sensors::{
    AccelSample, DepthFrame, EncoderReading, LandmarkObservation, RgbFrame, Sample, Time,
};

#[derive(Debug, Default)]
pub struct FrameAssembler {
    on_arrival: bool,
    encoders: Vec<EncoderReading>,
    accel: Option<AccelSample>,
    rgb: Option<RgbFrame>,
    landmarks: Vec<LandmarkObservation>,
    pending: Option<DepthFrame>,
    ready: Option<DepthFrame>,
}

impl FrameAssembler {
    /// `on_arrival`: step a frame as soon as it arrives (a real-time source).
    pub fn new(on_arrival: bool) -> Self {
        FrameAssembler {
            on_arrival,
            ..FrameAssembler::default()
        }
    }

    /// Takes one sample; afterwards a frame may be ready ([`FrameAssembler::has_ready`]). A sample
    /// later than a held frame makes that frame ready and is handed back, to be pushed again
    /// once the frame is stepped.
    pub fn push(&mut self, sample: Sample) -> Option<Sample> {
        if let Some(p) = &self.pending {
            let own_accel = matches!(&sample, Sample::Accel(a) if a.t == p.t);
            if sample.t() > p.t && !own_accel {
                self.ready = self.pending.take();
                return Some(sample);
            }
        }
        self.add(sample);
        None
    }

    fn add(&mut self, sample: Sample) {
        match sample {
            Sample::Encoder(r) => self.encoders.push(r),
            Sample::Accel(a) => {
                let completes = self.pending.as_ref().is_some_and(|p| p.t == a.t);
                self.accel = Some(a);
                if completes {
                    self.ready = self.pending.take();
                }
            }
            Sample::Depth(f) => {
                if self.on_arrival {
                    self.ready = Some(f);
                } else {
                    // A second frame before the first was stepped: the first is stepped now.
                    if let Some(p) = self.pending.take() {
                        self.ready = Some(p);
                    }
                    self.pending = Some(f);
                }
            }
            Sample::Rgb(f) => self.rgb = Some(f),
            Sample::Landmark(l) => self.landmarks.push(l),
            Sample::Velocity(_) | Sample::GroundTruth(_) => {}
        }
    }

    /// Called when the source pauses or ends: a held frame is complete.
    pub fn flush(&mut self) {
        if self.ready.is_none() {
            self.ready = self.pending.take();
        }
    }

    /// Whether a frame is ready.
    pub fn has_ready(&self) -> bool {
        self.ready.is_some()
    }

    /// The ready frame and the colour frame that goes with it (of its instant or before, used
    /// once), for the tag detector.
    pub fn take_ready_rgb(&mut self) -> Option<(RgbFrame, &DepthFrame)> {
        let depth = self.ready.as_ref()?;
        match &self.rgb {
            Some(f) if f.t <= depth.t => self.rgb.take().map(|f| (f, depth)),
            _ => None,
        }
    }

    /// Lends the ready frame with its readings to `step`, then forgets what was used: the
    /// readings up to the frame's instant and the landmarks. The frame is handed back.
    pub fn step_ready<R>(
        &mut self,
        now: Time,
        extra_landmarks: &[LandmarkObservation],
        step: impl FnOnce(&FrameInput<'_>) -> R,
    ) -> Option<(R, DepthFrame)> {
        let depth = self.ready.take()?;
        let upto = self.encoders.partition_point(|r| r.t <= depth.t);
        let mut landmarks = std::mem::take(&mut self.landmarks);
        landmarks.extend_from_slice(extra_landmarks);
        let out = step(&FrameInput {
            now,
            depth: &depth,
            encoders: &self.encoders[..upto],
            accel: self.accel.as_ref(),
            landmarks: &landmarks,
        });
        self.encoders.drain(..upto);
        landmarks.clear();
        self.landmarks = landmarks;
        Some((out, depth))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::{DepthImage, RgbImage};
    use nalgebra::Vector3;

    fn enc(t: Time) -> Sample {
        Sample::Encoder(EncoderReading {
            t,
            left: (t * 100.0) as i64,
            right: 0,
        })
    }
    fn depth(t: Time) -> Sample {
        Sample::Depth(DepthFrame {
            t,
            image: DepthImage::new(2, 2),
        })
    }
    fn accel(t: Time) -> Sample {
        Sample::Accel(AccelSample {
            t,
            specific_force: Vector3::new(0.0, -9.8, t),
        })
    }
    fn rgb(t: Time) -> Sample {
        Sample::Rgb(RgbFrame {
            t,
            image: RgbImage::new(1, 1),
        })
    }

    /// What a step got: (frame time, encoder times, accel time, had rgb).
    fn step(a: &mut FrameAssembler) -> Option<(Time, Vec<Time>, Option<Time>, bool)> {
        let rgb = a.take_ready_rgb().is_some();
        a.step_ready(9.0, &[], |input| {
            (
                input.depth.t,
                input.encoders.iter().map(|r| r.t).collect(),
                input.accel.map(|x| x.t),
                rgb,
            )
        })
        .map(|(r, _)| r)
    }

    #[test]
    fn a_deterministic_frame_waits_for_its_instant_and_keeps_later_readings_for_the_next() {
        let mut a = FrameAssembler::new(false);
        for s in [enc(0.0), enc(0.01), depth(0.01), rgb(0.01)] {
            assert!(a.push(s).is_none());
            assert!(!a.has_ready(), "not before its own accelerometer sample");
        }
        // The frame's own accelerometer sample completes it.
        assert!(a.push(accel(0.01)).is_none());
        assert_eq!(
            step(&mut a),
            Some((0.01, vec![0.0, 0.01], Some(0.01), true))
        );
        // The next frame: a later encoder reading makes it ready and is handed back.
        assert!(a.push(depth(0.04)).is_none());
        let held = a.push(enc(0.05)).expect("handed back");
        assert_eq!(step(&mut a), Some((0.04, vec![], Some(0.01), false)));
        assert!(a.push(held).is_none());
        // The pause of a source completes a frame without an accelerometer sample.
        assert!(a.push(depth(0.06)).is_none());
        a.flush();
        assert_eq!(step(&mut a), Some((0.06, vec![0.05], Some(0.01), false)));
        assert_eq!(step(&mut a), None);
    }

    #[test]
    fn a_real_time_frame_is_ready_on_arrival_and_a_later_colour_frame_waits() {
        let mut a = FrameAssembler::new(true);
        a.push(enc(0.0));
        a.push(rgb(0.02));
        a.push(enc(0.02));
        a.push(depth(0.01));
        assert!(a.has_ready());
        // The reading after the frame's instant and the colour frame after it wait.
        assert_eq!(step(&mut a), Some((0.01, vec![0.0], None, false)));
        a.push(depth(0.03));
        assert_eq!(step(&mut a), Some((0.03, vec![0.02], None, true)));
    }
}
