//! Resampling sensor readings to exact frame times and solving a pose per frame.
//!
//! Frame `k` of a take is at `take_start + k / fps` seconds on the *sensor* clock (the
//! timestamps the readings carry), whatever the application's frame rate. Each sensor
//! keeps the readings around the next frame time; at a frame time its orientation is the
//! slerp between the two readings that bracket it (the nearest reading when the time is
//! outside them), then [`BodySolver::solve`] makes the pose.
//!
//! A frame is emitted once every calibrated sensor has a reading at or after its time,
//! or once the newest reading of any sensor is [`FrameSampler::max_latency`] past it (a
//! silent sensor then holds its last orientation), so one dead link cannot stall the take.
//! Readings older than a sensor's newest are ignored (links deliver in order).
//!
//! Before the body is filled in, each frame's measured segments go through the heading
//! corrector ([`mocap_core::solve::HeadingCorrector`], [`FrameSampler::with_heading`]),
//! which keeps every sensor's heading consistent with the body over long takes; it
//! starts afresh with each calibration.
//!
//! Each solved frame then goes through the root-motion solver
//! ([`mocap_core::solve::RootMotion`], [`FrameSampler::with_root_motion`]): frames are made
//! in time order at exact frame times, so the root moves the same way whatever the
//! application's frame rate. Raw sensors' accelerometer samples
//! ([`FrameSampler::push_specific_force`]) tell it when the body is in flight
//! ([`mocap_core::solve::FreeFallDetector`]): a jump rises and lands under gravity.
//!
//! Calibrations take effect at the time given with them: frame `k` is solved with the
//! newest calibration whose time is at or before the frame's (the first one for frames
//! before all of them).

use mocap_core::fusion::{FilterKind, filter_for};
use mocap_core::glam::Quat;
use mocap_core::glam::Vec3;
use mocap_core::skeleton::{Pose, Skeleton};
use mocap_core::solve::{
    AccelerationTilt, BodySolver, Calibration, FreeFallDetector, HeadingCorrector, HeadingSettings,
    RootMotion, RootMotionSettings, SensorKey, flight::mass_share, measure_segments,
};
use std::collections::VecDeque;

/// Most readings kept per sensor while no frame can be emitted (no calibration yet).
const MAX_HISTORY: usize = 4096;

/// Turns timestamped readings into poses at exact frame times.
#[derive(Clone, Debug)]
pub struct FrameSampler {
    solver: BodySolver,
    root: RootMotion,
    free_fall: FreeFallDetector,
    heading: HeadingCorrector,
    /// `from` time of the calibration the corrector learned with.
    heading_calibration: Option<f64>,
    fps: f64,
    take_start: f64,
    max_latency: f64,
    next_frame: u64,
    frame_limit: Option<u64>,
    calibrations: Vec<(f64, Calibration)>,
    sensors: Vec<(SensorKey, VecDeque<(f64, Quat)>)>,
    newest: f64,
    /// Sensors whose heading was lost and when, until the frame at or after that time
    /// tells the heading corrector (each loss at its own frame, so a take is solved the
    /// same whatever batches its readings came in).
    heading_losses: VecDeque<(SensorKey, f64)>,
    /// The tilt raw sensors' host filter has from the body's acceleration, taken out
    /// ([`FrameSampler::with_acceleration_tilt`]); `None`: off.
    tilt: Option<AccelerationTilt>,
    /// Sensors that sent raw samples (fused on the host).
    raw_sensors: Vec<SensorKey>,
    /// The raw sensors' host filters: every sensor's, and overrides for some
    /// ([`FrameSampler::with_acceleration_tilt`]); the tilt is taken out of those whose
    /// filter it models.
    host_filters: (FilterKind, Vec<(SensorKey, FilterKind)>),
}

impl FrameSampler {
    /// Frames at `fps` from `take_start` (seconds, sensor clock) on `skeleton`; a frame
    /// waits at most `max_latency` seconds for a lagging sensor.
    pub fn new(skeleton: Skeleton, fps: f64, take_start: f64, max_latency: f64) -> Self {
        FrameSampler {
            root: RootMotion::new(&skeleton, RootMotionSettings::default()),
            free_fall: FreeFallDetector::new(),
            heading: HeadingCorrector::new(&skeleton, HeadingSettings::default()),
            heading_calibration: None,
            solver: BodySolver::new(skeleton),
            fps,
            take_start,
            max_latency,
            next_frame: 0,
            frame_limit: None,
            calibrations: Vec::new(),
            sensors: Vec::new(),
            newest: f64::NEG_INFINITY,
            heading_losses: VecDeque::new(),
            tilt: None,
            raw_sensors: Vec::new(),
            host_filters: (FilterKind::default(), Vec::new()),
        }
    }

    /// Stop after `frames` frames.
    pub fn with_frame_limit(mut self, frames: Option<u64>) -> Self {
        self.frame_limit = frames;
        self
    }

    /// Root motion of the frames (default: floor contact).
    pub fn with_root_motion(mut self, settings: RootMotionSettings) -> Self {
        self.root.set_settings(settings);
        self
    }

    /// Heading correction of the frames (default: from the body's constraints).
    pub fn with_heading(mut self, settings: HeadingSettings) -> Self {
        self.heading.set_settings(settings);
        self
    }

    /// Takes out of raw sensors' orientations the tilt their host filter has from the
    /// body's own acceleration ([`AccelerationTilt`]), given the filters that fused them
    /// (`default`, and `overrides` per sensor): only of sensors whose filter it models
    /// ([`FilterKind::accelerometer_time_constant`]; with none of them such a filter, or
    /// `None`, it is off, the default).
    pub fn with_acceleration_tilt(
        mut self,
        host_filters: Option<(FilterKind, Vec<(SensorKey, FilterKind)>)>,
    ) -> Self {
        self.tilt = None;
        if let Some((default, overrides)) = host_filters {
            let tau = std::iter::once(default)
                .chain(overrides.iter().map(|&(_, kind)| kind))
                .find_map(FilterKind::accelerometer_time_constant);
            let skeleton = self.solver.skeleton();
            self.tilt = tau.map(|tau| AccelerationTilt::new(skeleton, tau));
            self.host_filters = (default, overrides);
        }
        self
    }

    /// The heading corrector (its current per-sensor corrections).
    pub fn heading(&self) -> &HeadingCorrector {
        &self.heading
    }

    /// How long a frame waits for a lagging sensor, seconds.
    pub fn max_latency(&self) -> f64 {
        self.max_latency
    }

    /// Time of frame `k`, seconds.
    pub fn frame_time(&self, k: u64) -> f64 {
        self.take_start + k as f64 / self.fps
    }

    /// Index of the next frame to emit (= frames emitted so far).
    pub fn next_frame(&self) -> u64 {
        self.next_frame
    }

    /// Whether the frame limit has been reached.
    pub fn done(&self) -> bool {
        self.frame_limit.is_some_and(|n| self.next_frame >= n)
    }

    /// Newest reading time seen, seconds (−∞ before the first).
    pub fn newest(&self) -> f64 {
        self.newest
    }

    /// Whether any calibration was given.
    pub fn has_calibration(&self) -> bool {
        !self.calibrations.is_empty()
    }

    /// Uses `calibration` for frames at or after `from` seconds.
    pub fn set_calibration(&mut self, calibration: Calibration, from: f64) {
        let at = self.calibrations.partition_point(|(t, _)| *t <= from);
        self.calibrations.insert(at, (from, calibration));
    }

    /// Adds one reading (`sensor → sensor-world`) taken at `time`.
    pub fn push(&mut self, key: SensorKey, time: f64, orientation: Quat) {
        if !(time.is_finite() && orientation.is_finite() && orientation.length_squared() > 0.5) {
            return;
        }
        let history = match self.sensors.iter_mut().position(|(k, _)| *k == key) {
            Some(i) => &mut self.sensors[i].1,
            None => {
                self.sensors.push((key, VecDeque::new()));
                &mut self.sensors.last_mut().expect("just pushed").1
            }
        };
        match history.back_mut() {
            Some((t, _)) if time < *t => return,
            Some((t, q)) if time == *t => *q = orientation,
            _ => history.push_back((time, orientation)),
        }
        if history.len() > MAX_HISTORY {
            history.pop_front();
        }
        self.newest = self.newest.max(time);
    }

    /// Adds one accelerometer sample of a raw sensor taken at `time`: specific force,
    /// m/s², in the sensor frame, with the sensor's fused orientation then
    /// (`sensor → sensor-world`, Z up). It decides the body's flights (module docs).
    pub fn push_specific_force(
        &mut self,
        key: SensorKey,
        time: f64,
        orientation: Quat,
        specific_force: Vec3,
    ) {
        if !self.raw_sensors.contains(&key) {
            self.raw_sensors.push(key);
        }
        let weight = self
            .calibrations
            .last()
            .and_then(|(_, c)| c.sensors.iter().find(|s| s.key == key))
            .map_or(0.0, |s| mass_share(s.joint));
        self.free_fall
            .push(key, time, orientation * specific_force, weight);
    }

    /// The sensor `key` lost its heading at `time`: a raw sample whose gyro reached its
    /// full-scale range ([`mocap_core::fusion::gyro_clipped`]). From the frame at or after
    /// `time` the heading corrector finds it again from the body
    /// ([`HeadingCorrector::heading_lost`]); a calibration after `time` sets it anyway.
    pub fn heading_lost(&mut self, key: SensorKey, time: f64) {
        if !time.is_finite() {
            return;
        }
        // At most as many as readings are kept (without a calibration nothing is
        // emitted; losses before one are dropped anyway).
        if self.heading_losses.len() >= MAX_HISTORY {
            self.heading_losses.pop_front();
        }
        self.heading_losses.push_back((key, time));
    }

    /// Emits (`frame index`, pose) for every frame that is ready.
    pub fn drain_ready(&mut self, mut emit: impl FnMut(u64, &Pose)) {
        while !self.done() && self.is_ready(self.frame_time(self.next_frame)) {
            if !self.emit_next(&mut emit) {
                break;
            }
        }
    }

    /// Emits every remaining frame at or before `end` seconds, ready or not (end of take).
    pub fn drain_until(&mut self, end: f64, mut emit: impl FnMut(u64, &Pose)) {
        while !self.done() && self.frame_time(self.next_frame) <= end + 1e-9 {
            if !self.emit_next(&mut emit) {
                break;
            }
        }
    }

    fn is_ready(&self, t: f64) -> bool {
        if self.newest - t >= self.max_latency {
            return true;
        }
        let Some(cal) = self.calibration_at(t) else {
            return false;
        };
        !cal.sensors.is_empty()
            && cal.sensors.iter().all(|s| {
                self.history(s.key)
                    .and_then(|h| h.back())
                    .is_some_and(|&(last, _)| last >= t)
            })
    }

    fn emit_next(&mut self, emit: &mut impl FnMut(u64, &Pose)) -> bool {
        let k = self.next_frame;
        let t = self.frame_time(k);
        // Borrowing only the list: the heading's losses are taken below.
        let Some((from, cal)) = calibration_in(&self.calibrations, t) else {
            return false;
        };
        let mut measured = measure_segments(cal, |key| self.sample(key, t));
        if let Some(tilt) = &mut self.tilt {
            // Every calibrated segment's site is followed; whether its sensor is raw is
            // asked only when correcting, so the take is solved the same whatever
            // batches its readings came in.
            for s in &cal.sensors {
                tilt.track(s.joint);
            }
        }
        // Headings lost by this frame's time (and since its calibration).
        let mut lost = Vec::new();
        self.heading_losses.retain(|&(key, at)| {
            if at > t {
                return true;
            }
            if at >= from
                && let Some(s) = cal.sensors.iter().find(|s| s.key == key)
            {
                lost.push(s.joint);
            }
            false
        });
        if self.heading_calibration != Some(from) {
            self.heading.reset();
            if let Some(tilt) = &mut self.tilt {
                tilt.reset();
            }
            self.heading_calibration = Some(from);
        }
        for joint in lost {
            self.heading.heading_lost(joint);
        }
        if let Some(tilt) = &self.tilt {
            let (raw, heading) = (&self.raw_sensors, &self.heading);
            let (default, overrides) = &self.host_filters;
            tilt.correct(&mut measured, |joint| {
                let s = cal.sensors.iter().find(|s| s.joint == joint)?;
                (raw.contains(&s.key) && tilt.models(filter_for(*default, overrides, s.key)))
                    .then(|| heading.correction(joint).map_or(0.0, |c| c.angle))
            });
        }
        self.heading.apply(t, &mut measured);
        let mut solved = self.solver.fill(measured);
        let accel = self.free_fall.at(t);
        self.root.apply_with(t, &mut solved, accel);
        if let Some(tilt) = &mut self.tilt {
            tilt.observe(t, &solved);
        }
        emit(k, &solved.pose);
        self.next_frame += 1;
        self.prune(self.frame_time(self.next_frame));
        true
    }

    fn calibration_at(&self, t: f64) -> Option<&Calibration> {
        self.calibration_entry(t).map(|(_, c)| c)
    }

    fn calibration_entry(&self, t: f64) -> Option<(f64, &Calibration)> {
        calibration_in(&self.calibrations, t)
    }

    fn history(&self, key: SensorKey) -> Option<&VecDeque<(f64, Quat)>> {
        self.sensors.iter().find(|(k, _)| *k == key).map(|(_, h)| h)
    }

    /// A sensor's orientation at `t`: slerp between the bracketing readings.
    fn sample(&self, key: SensorKey, t: f64) -> Option<Quat> {
        let h = self.history(key)?;
        let after = h.partition_point(|&(time, _)| time <= t);
        if after == 0 {
            return h.front().map(|&(_, q)| q);
        }
        let (ta, qa) = h[after - 1];
        // A reading exactly at `t` is used as it is, whether or not the next one has
        // arrived yet, so the result does not depend on when readings are handed over.
        let Some(&(tb, qb)) = h.get(after).filter(|_| ta < t) else {
            return Some(qa);
        };
        let u = ((t - ta) / (tb - ta)) as f32;
        Some(qa.slerp(qb, u).normalize())
    }

    /// Forgets readings no later frame needs.
    fn prune(&mut self, next_time: f64) {
        for (_, h) in &mut self.sensors {
            while h.len() >= 2 && h[1].0 <= next_time {
                h.pop_front();
            }
        }
        // Calibrations superseded before the next frame are no longer needed.
        let after = self
            .calibrations
            .partition_point(|(from, _)| *from <= next_time);
        if after > 1 {
            self.calibrations.drain(..after - 1);
        }
    }
}

/// The newest of `calibrations` (sorted by their `from` time) at or before `t`, with
/// that time; the first one for times before all of them.
fn calibration_in(calibrations: &[(f64, Calibration)], t: f64) -> Option<(f64, &Calibration)> {
    let after = calibrations.partition_point(|(from, _)| *from <= t);
    calibrations
        .get(after.saturating_sub(1))
        .map(|(from, c)| (*from, c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::frames::{ZUP_TO_YUP, angle_between};
    use mocap_core::sample::SensorId;
    use mocap_core::skeleton::Joint;
    use mocap_core::solve::{CalibrationMethod, SensorCalibration};

    fn key(link: u16) -> SensorKey {
        SensorKey {
            link,
            id: SensorId(b'm'),
        }
    }

    /// Two sensors on the head and the left forearm, identity mounting: the reading in the
    /// Z-up sensor-world is `ZUP_TO_YUP⁻¹ · segment_to_world`.
    fn setup(fps: f64, start: f64) -> FrameSampler {
        let cal = Calibration {
            method: CalibrationMethod::TwoPose,
            sensors: [(0, Joint::Head), (1, Joint::LeftLowerArm)]
                .map(|(l, joint)| SensorCalibration {
                    key: key(l),
                    joint,
                    world_from_sensor_world: ZUP_TO_YUP,
                    sensor_to_bone: Quat::IDENTITY,
                })
                .to_vec(),
        };
        let mut s = FrameSampler::new(Skeleton::humanoid(1.75).unwrap(), fps, start, 0.1);
        s.set_calibration(cal, f64::NEG_INFINITY);
        s
    }

    fn reading(angle: f64) -> Quat {
        ZUP_TO_YUP.inverse() * Quat::from_rotation_x(angle as f32)
    }

    #[test]
    fn frames_fall_on_exact_times_between_readings() {
        // Readings at 100 Hz turning 1 rad/s; frames at 240 Hz from t = 0.5.
        let mut s = setup(240.0, 0.5);
        let mut frames = Vec::new();
        for n in 0..101 {
            let t = n as f64 / 100.0;
            s.push(key(0), t, reading(t));
            s.push(key(1), t + 0.003, reading(-t));
            s.drain_ready(|k, p| frames.push((k, *p)));
        }
        // Frame k is ready once both sensors passed 0.5 + k/240; the forearm leads by 3 ms.
        let last_ready = ((1.0 - 0.5) * 240.0f64).floor() as u64;
        assert_eq!(frames.len() as u64, last_ready + 1);
        for (k, pose) in &frames {
            let t = 0.5 + *k as f64 / 240.0;
            let head = pose.rotation(Joint::Head);
            // The head's local rotation sits under Neck ← UpperChest ← ... (all identity
            // except Neck, part of the way to the head): world = neck_world · local.
            let neck = mocap_core::solve::body::estimate_neck(
                Quat::IDENTITY,
                Quat::from_rotation_x(t as f32),
            );
            let world = neck * head;
            let err = angle_between(world, Quat::from_rotation_x(t as f32));
            assert!(err < 1e-4, "frame {k}: {err}");
        }
    }

    #[test]
    fn a_silent_sensor_does_not_stall_frames_and_holds_its_value() {
        let mut s = setup(100.0, 0.0);
        let mut n = 0;
        s.push(key(1), 0.0, reading(0.3));
        for i in 0..50 {
            let t = i as f64 * 0.01 + 0.005;
            s.push(key(0), t, reading(t));
            s.drain_ready(|_, p| {
                n += 1;
                let arm = p.rotation(Joint::LeftLowerArm);
                assert!(arm.is_finite());
            });
        }
        // Frames up to 0.495 − 0.1 (the latency) are out, though sensor 1 went silent.
        assert_eq!(n, 40);
        s.drain_until(0.495, |_, _| n += 1);
        assert_eq!(n, 50);
    }

    #[test]
    fn frame_limit_and_missing_calibration() {
        let mut s = FrameSampler::new(Skeleton::humanoid(1.75).unwrap(), 100.0, 0.0, 0.1)
            .with_frame_limit(Some(3));
        for i in 0..20 {
            s.push(key(0), i as f64 * 0.01, reading(0.0));
        }
        let mut n = 0;
        s.drain_ready(|_, _| n += 1);
        assert_eq!(n, 0, "nothing is solved without a calibration");
        let cal = setup(100.0, 0.0).calibrations[0].1.clone();
        s.set_calibration(cal, 5.0);
        s.drain_ready(|_, _| n += 1);
        assert_eq!(n, 3);
        assert!(s.done());
    }
}
