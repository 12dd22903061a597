//! A headless take from power-on: host fusion, the timed calibration procedure, then the
//! recorder, fed with one call per decoded sample. `mocap record` runs this for real
//! links and for the simulated suit; tests run it too.
//!
//! Samples before the calibration finishes are kept (up to [`MAX_PENDING`]) and handed to
//! the recorder when it starts, so the raw take holds the calibration poses (a later
//! [`resolve`](crate::resolve()) can calibrate again) and frame 0 has readings around it.
//! The take starts at a fixed time ([`TakeStart::At`], e.g. the simulated clip's first
//! frame) or when the calibration is done ([`TakeStart::AfterCalibration`]).

use crate::error::RecordError;
use crate::recorder::{Recorder, RecorderSettings};
use mocap_core::fusion::smoothing::SmoothingSettings;
use mocap_core::fusion::{FilterKind, HostFusion};
use mocap_core::sample::{DecodedSample, Payload};
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{
    BodyMap, Calibration, CalibrationError, CalibrationPhase, CalibrationSession,
    CalibrationSettings, SensorKey,
};
use std::collections::VecDeque;

/// Most samples kept while waiting for the calibration (about 100 s of 10 sensors at
/// 100 Hz); older ones are dropped.
pub const MAX_PENDING: usize = 100_000;

/// When frame 0 is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TakeStart {
    /// At this time (seconds on the samples' clock); it must not be before the
    /// calibration ends, or the frames before it are solved with held readings.
    At(f64),
    /// When the calibration procedure finishes.
    AfterCalibration,
}

/// What [`TakeSession::update`] reports.
#[derive(Clone, Debug, PartialEq)]
pub enum SessionEvent {
    /// The calibration succeeded and the recorder started; frame 0 is at `take_start`.
    Calibrated {
        /// The calibration.
        calibration: Calibration,
        /// Time of frame 0, seconds.
        take_start: f64,
    },
    /// The calibration failed; a new attempt started at the given time.
    CalibrationFailed {
        /// Why (the message says what to do).
        error: CalibrationError,
        /// When the new attempt started, seconds.
        retry_at: f64,
    },
    /// A raw sensor's gyro reached its full-scale range: it turned faster than it
    /// measures, so its orientation is off by the turn it missed for a few seconds (the
    /// host filter levels it again; the recorder's heading correction finds its heading
    /// from the body, [`crate::FrameSampler::heading_lost`]; with the correction off a
    /// new calibration sets it again). Once per burst of clipped samples.
    GyroClipped {
        /// The sensor.
        key: SensorKey,
        /// Its name in the body map (`right_hand`), if it has one.
        name: Option<String>,
        /// The gyro's range, °/s.
        range_dps: f32,
        /// When the burst began, seconds.
        time: f64,
        /// Bursts so far for this sensor.
        bursts: u64,
    },
}

/// One headless take. See the [module docs](self).
pub struct TakeSession {
    map: BodyMap,
    settings: CalibrationSettings,
    skeleton: Skeleton,
    fusion: HostFusion,
    calibration: CalibrationSession,
    pending: VecDeque<(SensorKey, f64, mocap_core::glam::Quat, DecodedSample)>,
    recorder_settings: Option<RecorderSettings>,
    start: TakeStart,
    recorder: Option<Recorder>,
    /// Gyro clipping not reported yet.
    clipped: VecDeque<SessionEvent>,
}

impl TakeSession {
    /// A session whose calibration starts at `now` (seconds); `recorder` holds the
    /// output settings (its `take_start` and `calibration` are filled in here).
    pub fn new(
        map: BodyMap,
        calibration: CalibrationSettings,
        filter: FilterKind,
        mut recorder: RecorderSettings,
        start: TakeStart,
        now: f64,
    ) -> Self {
        recorder.host_filter = filter;
        let skeleton = recorder.skeleton.clone();
        let session = Self::procedure(&map, calibration, &skeleton, now);
        TakeSession {
            map,
            settings: calibration,
            skeleton,
            fusion: HostFusion::new(filter),
            calibration: session,
            pending: VecDeque::new(),
            recorder_settings: Some(recorder),
            start,
            recorder: None,
            clipped: VecDeque::new(),
        }
    }

    /// Smoothing of fused sensors' orientations (default: adaptive, see
    /// [`mocap_core::fusion::smoothing`]).
    pub fn with_smoothing(mut self, smoothing: SmoothingSettings) -> Self {
        self.fusion.set_smoothing(smoothing);
        self
    }

    fn procedure(
        map: &BodyMap,
        settings: CalibrationSettings,
        skeleton: &Skeleton,
        now: f64,
    ) -> CalibrationSession {
        CalibrationSession::for_skeleton(map.clone(), settings, skeleton, now)
    }

    /// Feeds one decoded sample from `key` taken at `time` seconds.
    pub fn push(&mut self, key: SensorKey, time: f64, sample: &DecodedSample) {
        let bursts_before = self.fusion.gyro_clip_bursts(key);
        let orientation = self.fusion.orientation(key, time, sample);
        let bursts = self.fusion.gyro_clip_bursts(key);
        if let (Payload::Raw(raw), true) = (sample.payload, bursts > bursts_before) {
            // This sample began a burst of clipped gyro samples.
            self.clipped.push_back(SessionEvent::GyroClipped {
                key,
                name: self.map.binding(key).map(|b| b.name.clone()),
                range_dps: raw.gyro_range.full_scale_dps(),
                time,
                bursts,
            });
        }
        let q = match (orientation, sample.payload) {
            (Some(q), _) => q,
            (None, Payload::Status(_)) => mocap_core::glam::Quat::IDENTITY,
            (None, _) => return,
        };
        match &mut self.recorder {
            Some(r) => r.push_sample(key, time, q, sample),
            None => {
                if orientation.is_some() {
                    self.calibration.push(key, q, time);
                }
                if self.pending.len() >= MAX_PENDING {
                    self.pending.pop_front();
                }
                self.pending.push_back((key, time, q, *sample));
            }
        }
    }

    /// The calibration phase at `now` (for a countdown display); `Done` once recording.
    pub fn phase(&self, now: f64) -> CalibrationPhase {
        match self.recorder {
            Some(_) => CalibrationPhase::Done,
            None => self.calibration.phase(now),
        }
    }

    /// Advances the calibration to `now`; starts the recorder when it succeeds. Reports
    /// one event per call: the calibration's first, then gyro clipping in the order it
    /// happened.
    pub fn update(&mut self, now: f64) -> Result<Option<SessionEvent>, RecordError> {
        if self.recorder.is_some() {
            return Ok(self.clipped.pop_front());
        }
        match self.calibration.update(now) {
            None => Ok(self.clipped.pop_front()),
            Some(Err(error)) => {
                self.calibration = Self::procedure(&self.map, self.settings, &self.skeleton, now);
                self.pending.clear();
                Ok(Some(SessionEvent::CalibrationFailed {
                    error,
                    retry_at: now,
                }))
            }
            Some(Ok(calibration)) => {
                let take_start = match self.start {
                    TakeStart::At(t) => t,
                    TakeStart::AfterCalibration => now,
                };
                let mut settings = self
                    .recorder_settings
                    .take()
                    .ok_or(RecordError::WriterGone)?;
                settings.take_start = take_start;
                settings.calibration = Some(calibration.clone());
                let mut recorder = Recorder::start(settings)?;
                for (key, time, q, sample) in self.pending.drain(..) {
                    recorder.push_sample(key, time, q, &sample);
                }
                recorder.end_frame();
                self.recorder = Some(recorder);
                Ok(Some(SessionEvent::Calibrated {
                    calibration,
                    take_start,
                }))
            }
        }
    }

    /// The recorder, once the calibration is done.
    pub fn recorder(&mut self) -> Option<&mut Recorder> {
        self.recorder.as_mut()
    }

    /// The recorder's counters, once the calibration is done.
    pub fn recorder_progress(&self) -> Option<crate::Progress> {
        self.recorder.as_ref().map(Recorder::progress)
    }

    /// Hands the samples pushed since the last call to the writer (once per loop round).
    pub fn end_frame(&mut self) {
        if let Some(r) = &mut self.recorder {
            r.end_frame();
        }
    }

    /// Gives up the recorder (to stop or wait on it); `None` before the calibration.
    pub fn into_recorder(self) -> Option<Recorder> {
        self.recorder
    }

    /// Samples the host filters rejected.
    pub fn rejected_samples(&self) -> u64 {
        self.fusion.rejected()
    }
}
