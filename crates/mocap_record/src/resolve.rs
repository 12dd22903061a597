//! Solving a raw take again: `raw take → BVH` (or a glTF binary, when the output ends in
//! `.glb`, as [`crate::recover`] writes it), with the recorded calibration, another
//! one, or a fresh calibration from the poses at the start of the raw stream, and the
//! recorded orientations or a host filter re-run on the raw IMU samples (and fused
//! sensors' readings smoothed again, or not at all).
//!
//! The same [`FrameSampler`] as the live recorder makes the frames, so resolving with
//! the recorded calibration and orientations reproduces the take. The take keeps its
//! span: with the recorded frame rate, its recorded frame count; at another rate, every
//! frame from `take_start` to the recorded last frame (or, after a crash, the last
//! sample).
//!
//! A re-run filter starts at the first sample of the raw take. When the live filter
//! started there too (the CLI's raw takes begin at the first sample), the recorded
//! calibration still fits; otherwise pass [`CalibrationChoice::Recalibrate`].

use crate::error::{FormatError, RecordError};
use crate::files::{Existing, Output, check_paths};
use crate::gltf_out::GlbOptions;
use crate::header::TakeLayout;
use crate::raw::{RawEvent, RawReader, RawSample};
use crate::record::Tail;
use crate::sampler::FrameSampler;
use mocap_core::bvh::EulerOrder;
use mocap_core::fusion::smoothing::SmoothingSettings;
use mocap_core::fusion::{FilterKind, HostFusion, gyro_clipped};
use mocap_core::glam::Quat;
use mocap_core::sample::Payload;
use mocap_core::skeleton::{Joint, Pose};
use mocap_core::solve::{
    BodyMap, Calibration, CalibrationSession, CalibrationSettings, HeadingSettings,
    RootMotionSettings, SensorBinding, SensorKey,
};
use std::collections::VecDeque;
use std::path::Path;

/// Which calibration to solve with.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum CalibrationChoice {
    /// The ones recorded in the raw take (including changes during it).
    #[default]
    Recorded,
    /// This one, for the whole take.
    Use(Calibration),
    /// Run the calibration procedure on the raw stream from its first sample (the person
    /// must have done the poses then, as with `mocap record`); the sensors are the
    /// recorded calibration's.
    Recalibrate(CalibrationSettings),
}

/// How to solve a raw take.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolveOptions {
    /// Frame rate; `None` keeps the recorded one.
    pub fps: Option<f64>,
    /// Rotation channel order; `None` keeps the recorded one.
    pub order: Option<EulerOrder>,
    /// The calibration.
    pub calibration: CalibrationChoice,
    /// Re-run this filter on raw IMU samples; `None` uses the orientations the
    /// application fused live. Fused sensors are not affected; a take without raw samples
    /// is refused ([`RecordError::Settings`]: the choice would change nothing).
    pub filter: Option<FilterKind>,
    /// Smooth fused sensors' orientations again from their readings with these settings
    /// (e.g. [`SmoothingSettings::OFF`]); `None` uses the orientations the application
    /// smoothed live. Raw sensors are not affected; a take without fused orientations is
    /// refused, as for `filter`.
    pub smoothing: Option<SmoothingSettings>,
    /// Whether an existing BVH at the output path may be replaced. Default: refuse.
    pub existing: Existing,
    /// See [`crate::RecorderSettings::max_latency`].
    pub max_latency: f64,
    /// Root motion, as when recording ([`crate::RecorderSettings::root_motion`]).
    pub root_motion: RootMotionSettings,
    /// Heading correction, as when recording ([`crate::RecorderSettings::heading`]).
    pub heading: HeadingSettings,
    /// Raw sensors' tilt from the body's acceleration taken out, as when recording
    /// ([`crate::RecorderSettings::acceleration_tilt`]), for `filter`'s low-pass, or with
    /// the recorded orientations (`filter: None`) for the filters the raw take says fused
    /// them live (a take written before it said so: the default filter, VQF). Default on.
    pub acceleration_tilt: bool,
}

impl Default for ResolveOptions {
    fn default() -> Self {
        ResolveOptions {
            fps: None,
            order: None,
            calibration: CalibrationChoice::Recorded,
            filter: None,
            smoothing: None,
            max_latency: 0.25,
            existing: Existing::Refuse,
            root_motion: RootMotionSettings::default(),
            heading: HeadingSettings::default(),
            acceleration_tilt: true,
        }
    }
}

/// What [`resolve()`] made.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    /// Frames in the BVH.
    pub frames: u64,
    /// Its frame rate.
    pub fps: f64,
    /// The calibration that solved frame 0.
    pub calibration: Calibration,
    /// Whether the raw take ended normally (else it was cut by a crash, or damaged).
    pub complete: bool,
    /// Why reading stopped before the end record, if it did: the last record cut short
    /// (a crash mid-write) or a damaged record, after which nothing was read.
    pub tail: Option<Tail>,
    /// With the filter re-run on raw samples: each sensor whose gyro reached its range,
    /// the segment it is calibrated on, and its bursts of clipped samples
    /// ([`HostFusion::gyro_clip_bursts`]); the solve found each one's heading again from
    /// the body ([`crate::FrameSampler::heading_lost`]) unless heading correction is off.
    pub gyro_clipped: Vec<(SensorKey, Option<Joint>, u64)>,
}

/// What a first pass over the raw take finds.
struct Scan {
    layout: TakeLayout,
    first_calibration: Option<Calibration>,
    end: Option<(f64, u64)>,
    last_sample: Option<f64>,
    /// Why reading stopped before a clean end, if it did (a cut or a damaged record).
    tail: Option<Tail>,
    /// Whether it holds raw IMU samples (a filter can be re-run on) and fused orientations
    /// (that can be smoothed again).
    has_raw: bool,
    has_fused: bool,
}

fn open(raw: &Path) -> Result<RawReader, RecordError> {
    RawReader::open(raw).map_err(|e| RecordError::read(raw, e))
}

fn scan(raw: &Path) -> Result<Scan, RecordError> {
    let mut r = open(raw)?;
    let mut s = Scan {
        layout: r.layout().clone(),
        first_calibration: r.calibration().cloned(),
        end: None,
        last_sample: None,
        tail: None,
        has_raw: false,
        has_fused: false,
    };
    while let Some(e) = r.next_event().map_err(|e| RecordError::read(raw, e))? {
        match e {
            RawEvent::Sample(x) => {
                s.last_sample = Some(s.last_sample.map_or(x.time, |t: f64| t.max(x.time)));
                match x.sample.payload {
                    Payload::Raw(_) => s.has_raw = true,
                    Payload::Orientation(_) => s.has_fused = true,
                    Payload::Status(_) => {}
                }
            }
            RawEvent::Calibration { calibration, .. } => {
                s.first_calibration.get_or_insert(calibration);
            }
            RawEvent::End { time, frames } => s.end = Some((time, frames)),
        }
    }
    s.tail = r.tail();
    Ok(s)
}

/// Where a resolve takes each sample's orientation from: recorded, or derived again (raw
/// samples through a re-run filter, fused ones through other smoothing).
struct Orientations {
    /// Re-runs the filter on raw samples.
    raw: Option<HostFusion>,
    /// Smooths fused samples again.
    fused: Option<HostFusion>,
}

impl Orientations {
    fn new(filter: Option<FilterKind>, smoothing: Option<SmoothingSettings>) -> Self {
        Orientations {
            raw: filter.map(HostFusion::new),
            fused: smoothing.map(|s| {
                let mut f = HostFusion::new(FilterKind::default());
                f.set_smoothing(s);
                f
            }),
        }
    }

    /// The orientation a sample contributes, recorded or derived again.
    fn of(&mut self, s: &RawSample) -> Option<Quat> {
        let again = match s.sample.payload {
            Payload::Orientation(_) => self.fused.as_mut(),
            Payload::Raw(_) | Payload::Status(_) => self.raw.as_mut(),
        };
        match again {
            Some(f) => f.orientation(s.key, s.time, &s.sample),
            None => s.orientation,
        }
    }
}

fn recalibrate(
    raw: &Path,
    scan: &Scan,
    settings: CalibrationSettings,
    filter: Option<FilterKind>,
    smoothing: Option<SmoothingSettings>,
) -> Result<Calibration, RecordError> {
    let sensors = scan
        .first_calibration
        .as_ref()
        .ok_or(RecordError::NoCalibration)?;
    let map = BodyMap {
        bindings: sensors
            .sensors
            .iter()
            .map(|s| SensorBinding {
                key: s.key,
                joint: s.joint,
                name: s.joint.name().to_owned(),
            })
            .collect(),
    };
    let skeleton = &scan.layout.skeleton;
    let mut r = open(raw)?;
    let mut orientations = Orientations::new(filter, smoothing);
    let mut session = None;
    while let Some(e) = r.next_event().map_err(|e| RecordError::read(raw, e))? {
        let RawEvent::Sample(s) = e else { continue };
        let session = session.get_or_insert_with(|| {
            CalibrationSession::for_skeleton(map.clone(), settings, skeleton, s.time)
        });
        if let Some(q) = orientations.of(&s) {
            session.push(s.key, q, s.time);
        }
        if let Some(result) = session.update(s.time) {
            return result.map_err(|e| RecordError::Recalibration {
                reason: e.to_string(),
                countdown: settings.countdown,
            });
        }
    }
    Err(RecordError::Recalibration {
        reason: "the raw take ended before the calibration poses were complete".into(),
        countdown: settings.countdown,
    })
}

/// Solves the raw take `raw` and writes the BVH to `out` (atomically). `out` must not be
/// the raw take itself, and an existing `out` is replaced only with
/// [`ResolveOptions::existing`] set to [`Existing::Replace`].
pub fn resolve(raw: &Path, out: &Path, options: &ResolveOptions) -> Result<Resolved, RecordError> {
    check_paths(
        &[("raw take", raw)],
        &[Output {
            role: crate::recover::take_role(out),
            path: out,
            existing: Some(options.existing),
        }],
    )?;
    let scan = scan(raw)?;
    // Options that would change nothing are refused, not ignored.
    if options.filter.is_some() && !scan.has_raw {
        return Err(RecordError::Settings(
            "a host filter is re-run on raw IMU samples, and this take has none: no filter to choose (smoothing applies to fused orientations)".into(),
        ));
    }
    if options.smoothing.is_some() && !scan.has_fused {
        return Err(RecordError::Settings(
            "smoothing applies to fused orientations, and this take has none: nothing to smooth (a host filter is re-run on raw IMU samples)".into(),
        ));
    }
    let layout = &scan.layout;
    let fps = options.fps.unwrap_or(layout.fps);
    if !(fps.is_finite() && (crate::MIN_FPS..=crate::MAX_FPS).contains(&fps)) {
        return Err(RecordError::Settings(format!(
            "the frame rate must be between {} and {} fps, got {fps}",
            crate::MIN_FPS,
            crate::MAX_FPS
        )));
    }
    let order = options.order.unwrap_or(layout.order);
    let frames = match (scan.end, scan.last_sample) {
        (Some((_, n)), _) if fps == layout.fps => n,
        (Some((t, _)), _) | (None, Some(t)) if t >= layout.take_start => {
            ((t - layout.take_start) * fps + 1e-6).floor() as u64 + 1
        }
        _ => 0,
    };
    if frames == 0 {
        return Err(RecordError::no_frames(raw, scan.tail, layout.take_start));
    }
    let fixed = match &options.calibration {
        CalibrationChoice::Recorded => None,
        CalibrationChoice::Use(c) => Some(c.clone()),
        CalibrationChoice::Recalibrate(settings) => Some(recalibrate(
            raw,
            &scan,
            *settings,
            options.filter,
            options.smoothing,
        )?),
    };
    let reader = open(raw)?;
    // The raw sensors are fused again by `filter`, or were by the filters the take
    // recorded.
    let host_filters = match options.filter {
        Some(kind) => (kind, Vec::new()),
        None => {
            let (default, overrides) = reader.host_filters();
            (default, overrides.to_vec())
        }
    };
    let mut sampler = FrameSampler::new(
        layout.skeleton.clone(),
        fps,
        layout.take_start,
        options.max_latency,
    )
    .with_frame_limit(Some(frames))
    .with_root_motion(options.root_motion)
    .with_heading(options.heading)
    .with_acceleration_tilt(options.acceleration_tilt.then_some(host_filters));
    let first = match &fixed {
        Some(c) => Some(c.clone()),
        None => reader.calibration().cloned(),
    };
    if let Some(c) = &first {
        sampler.set_calibration(c.clone(), f64::NEG_INFINITY);
    }
    let used = first
        .or_else(|| scan.first_calibration.clone())
        .ok_or(RecordError::NoCalibration)?;
    let mut stream = FrameStream {
        reader,
        sampler,
        orientations: Orientations::new(options.filter, options.smoothing),
        recorded_calibrations: fixed.is_none(),
        queue: VecDeque::new(),
        at_end: false,
    };
    let take = crate::recover::TakeOut {
        path: out,
        existing: options.existing,
        order,
        fps,
        frames,
        glb: &GlbOptions::default(),
    };
    take.write(
        &layout.skeleton,
        raw,
        std::iter::from_fn(|| stream.next_frame().transpose()),
    )?;
    let gyro_clipped = stream
        .orientations
        .raw
        .as_ref()
        .map(HostFusion::gyro_clipped_sensors)
        .unwrap_or_default()
        .into_iter()
        .map(|(key, bursts)| {
            let joint = used.sensors.iter().find(|s| s.key == key).map(|s| s.joint);
            (key, joint, bursts)
        })
        .collect();
    Ok(Resolved {
        frames,
        fps,
        calibration: used,
        complete: scan.end.is_some() && scan.tail.is_none(),
        tail: scan.tail,
        gyro_clipped,
    })
}

/// Frames made from the raw take as it is read.
struct FrameStream {
    reader: RawReader,
    sampler: FrameSampler,
    orientations: Orientations,
    recorded_calibrations: bool,
    queue: VecDeque<Pose>,
    at_end: bool,
}

impl FrameStream {
    fn next_frame(&mut self) -> Result<Option<Pose>, FormatError> {
        loop {
            if let Some(p) = self.queue.pop_front() {
                return Ok(Some(p));
            }
            if self.sampler.done() {
                return Ok(None);
            }
            if self.at_end {
                let q = &mut self.queue;
                self.sampler
                    .drain_until(f64::INFINITY, |_, p| q.push_back(*p));
                if self.queue.is_empty() {
                    return Err(FormatError::BadRecord {
                        index: self.sampler.next_frame(),
                        message: "no calibration for the remaining frames".into(),
                    });
                }
                continue;
            }
            match self.reader.next_event()? {
                None => self.at_end = true,
                Some(RawEvent::Sample(s)) => {
                    let q = self.orientations.of(&s);
                    if let Some(q) = q {
                        self.sampler.push(s.key, s.time, q);
                    }
                    if let (Payload::Raw(imu), Some(q)) = (s.sample.payload, q) {
                        self.sampler
                            .push_specific_force(s.key, s.time, q, imu.accel);
                        if gyro_clipped(&imu) {
                            self.sampler.heading_lost(s.key, s.time);
                        }
                    }
                }
                Some(RawEvent::Calibration { from, calibration }) => {
                    if self.recorded_calibrations {
                        self.sampler.set_calibration(calibration, from);
                    }
                }
                Some(RawEvent::End { .. }) => self.at_end = true,
            }
            let q = &mut self.queue;
            self.sampler.drain_ready(|_, p| q.push_back(*p));
        }
    }
}
