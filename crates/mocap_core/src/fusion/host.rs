//! Orientation for every sample of a body's sensors: fused sensors report it, raw IMU
//! sensors get a host filter each ([`HostFusion`]). The plugin's live ingest, the CLI's
//! headless takes and `mocap_record`'s re-solve of raw takes share it, so a re-solve with
//! the same filter reproduces the live result.
//!
//! The time step of a raw sample is the difference of device timestamps (µs, wrapping)
//! when the wire carries them, else of the sample timestamps; a step that is not in
//! (0, 0.5] s (first sample, clock jump, long outage) is replaced by the sensor's previous
//! step (0.01 s at first). A sensor with a magnetometer in its first sample gets a 9-axis
//! filter, otherwise a 6-axis one.
//!
//! Fused sensors' orientations (a DMP's quaternions) go through an
//! [`OrientationSmoother`] each ([`HostFusion::set_smoothing`], adaptive by default): it
//! steadies their sample-to-sample noise without making fast motion lag. Host-fused
//! orientations are not smoothed again: the filter already is one.

use super::smoothing::{OrientationSmoother, SmoothingSettings};
use super::{FilterKind, FusionMode, OrientationFilter};
use crate::sample::{DecodedSample, Payload, RawImu};
use crate::solve::SensorKey;
use glam::Quat;

struct SensorFilter {
    key: SensorKey,
    filter: Box<dyn OrientationFilter>,
    last: Option<(f64, Option<u32>)>,
    dt: f64,
    /// Bursts of samples whose gyro reached its full-scale range.
    clipped_bursts: u64,
    /// When the last clipped sample was taken, seconds.
    last_clipped: Option<f64>,
}

/// A gyro rate within this fraction of its full-scale range counts as clipped.
pub const CLIPPED_FRACTION: f32 = 0.995;

/// Whether a raw sample's gyro reached its full-scale range on some axis (within
/// [`CLIPPED_FRACTION`]): the sensor turned faster than it measures, so the turn it did
/// not measure is missing from the fused heading.
pub fn gyro_clipped(raw: &RawImu) -> bool {
    let full_scale = raw.gyro_range.full_scale_dps().to_radians();
    raw.gyro.abs().max_element() >= CLIPPED_FRACTION * full_scale
}

/// Whether a sensor's `bursts`-th clipped burst is worth telling the user: the first
/// three, then the 10th, 100th, ... (a looping take that clips every round would
/// otherwise fill the screen or the log).
pub fn clip_burst_worth_telling(bursts: u64) -> bool {
    bursts > 0 && (bursts <= 3 || 10u64.pow(bursts.ilog10()) == bursts)
}

/// Clipped samples closer together than this, seconds, belong to one burst (a fast turn
/// hovering about the range clips on and off).
pub const CLIP_BURST_GAP: f64 = 0.25;

/// The filter `key` is fused by: its entry in `overrides`, else `default`.
pub fn filter_for(
    default: FilterKind,
    overrides: &[(SensorKey, FilterKind)],
    key: SensorKey,
) -> FilterKind {
    overrides
        .iter()
        .find(|(k, _)| *k == key)
        .map_or(default, |&(_, kind)| kind)
}

/// One filter per raw sensor.
pub struct HostFusion {
    kind: FilterKind,
    overrides: Vec<(SensorKey, FilterKind)>,
    /// Raw sensors' filters, sorted by key (found by binary search: every sample looks
    /// its sensor up, and a crowd of actors has hundreds).
    sensors: Vec<SensorFilter>,
    smoothing: SmoothingSettings,
    /// Fused sensors' smoothers, sorted by key.
    smoothers: Vec<(SensorKey, OrientationSmoother)>,
    rejected: u64,
}

impl HostFusion {
    /// Filters of `kind` for raw sensors.
    pub fn new(kind: FilterKind) -> Self {
        HostFusion {
            kind,
            overrides: Vec::new(),
            sensors: Vec::new(),
            smoothing: SmoothingSettings::default(),
            smoothers: Vec::new(),
            rejected: 0,
        }
    }

    /// Smoothing of fused sensors' orientations (default: adaptive); sensors start
    /// afresh with the new settings.
    pub fn set_smoothing(&mut self, settings: SmoothingSettings) {
        self.smoothing = settings;
        self.smoothers.clear();
    }

    /// The smoothing of fused sensors' orientations.
    pub fn smoothing(&self) -> &SmoothingSettings {
        &self.smoothing
    }

    /// The filter kind (for sensors without an override).
    pub fn kind(&self) -> FilterKind {
        self.kind
    }

    /// Uses `kind` for `key` instead (takes effect when the sensor's filter is made, at its
    /// first raw sample).
    pub fn set_kind_for(&mut self, key: SensorKey, kind: FilterKind) {
        self.overrides.retain(|(k, _)| *k != key);
        self.overrides.push((key, kind));
    }

    /// A fused sensor's orientation through its smoother.
    fn smooth(&mut self, key: SensorKey, time: f64, q: Quat) -> Quat {
        if self.smoothing.mode == super::smoothing::SmoothingMode::Off {
            return q;
        }
        let i = match self.smoothers.binary_search_by(|(k, _)| k.cmp(&key)) {
            Ok(i) => i,
            Err(i) => {
                let smoother = OrientationSmoother::new(self.smoothing);
                self.smoothers.insert(i, (key, smoother));
                i
            }
        };
        self.smoothers[i].1.smooth(time, q)
    }

    /// A fused sensor's reading noise as its smoother measures it (degrees, σ per axis;
    /// [`OrientationSmoother::noise_deg`]): `None` for a sensor without a smoother (raw,
    /// not seen yet, or smoothing off) or before its noise is measured (three readings).
    pub fn noise_deg(&self, key: SensorKey) -> Option<f32> {
        let i = self.smoothers.binary_search_by(|(k, _)| k.cmp(&key)).ok()?;
        let smoother = &self.smoothers[i].1;
        smoother.noise_measured().then(|| smoother.noise_deg())
    }

    /// How many times a raw sensor's gyro reached its full-scale range (bursts of clipped
    /// samples, each less than [`CLIP_BURST_GAP`] after the last; 0 for a sensor without
    /// raw samples). A clipped gyro
    /// reports less turn than the sensor made: the host filter's inclination recovers
    /// from the accelerometer, its heading does not (docs/FUSION.md, "A gyro that
    /// saturates").
    pub fn gyro_clip_bursts(&self, key: SensorKey) -> u64 {
        self.sensors
            .binary_search_by(|s| s.key.cmp(&key))
            .map_or(0, |i| self.sensors[i].clipped_bursts)
    }

    /// Every raw sensor whose gyro reached its range, with its bursts (see
    /// [`HostFusion::gyro_clip_bursts`]), in key order.
    pub fn gyro_clipped_sensors(&self) -> Vec<(SensorKey, u64)> {
        self.sensors
            .iter()
            .filter(|s| s.clipped_bursts > 0)
            .map(|s| (s.key, s.clipped_bursts))
            .collect()
    }

    /// Raw samples a filter rejected (non-finite values).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The orientation (`sensor → sensor-world`) after `sample` from `key` at `time`
    /// seconds; `None` for status reports and rejected samples.
    pub fn orientation(
        &mut self,
        key: SensorKey,
        time: f64,
        sample: &DecodedSample,
    ) -> Option<Quat> {
        let raw = match sample.payload {
            Payload::Orientation(q) => return Some(self.smooth(key, time, q)),
            Payload::Status(_) => return None,
            Payload::Raw(raw) => raw,
        };
        let i = match self.sensors.binary_search_by(|s| s.key.cmp(&key)) {
            Ok(i) => i,
            Err(i) => {
                let mode = if raw.mag.is_some() {
                    FusionMode::NineAxis
                } else {
                    FusionMode::SixAxis
                };
                let kind = filter_for(self.kind, &self.overrides, key);
                let filter = SensorFilter {
                    key,
                    filter: kind.build_body_worn(mode),
                    last: None,
                    dt: 0.01,
                    clipped_bursts: 0,
                    last_clipped: None,
                };
                self.sensors.insert(i, filter);
                i
            }
        };
        let s = &mut self.sensors[i];
        let step = s
            .last
            .map(|(t, device)| match (device, sample.device_time_us) {
                (Some(a), Some(b)) => f64::from(b.wrapping_sub(a)) * 1e-6,
                _ => time - t,
            });
        if let Some(dt) = step
            && dt > 0.0
            && dt <= 0.5
        {
            s.dt = dt;
        }
        s.last = Some((time, sample.device_time_us));
        if gyro_clipped(&raw) {
            s.filter.gyro_clipped();
            if s.last_clipped.is_none_or(|t| time - t >= CLIP_BURST_GAP) {
                s.clipped_bursts += 1;
            }
            s.last_clipped = Some(time);
        }
        match s
            .filter
            .update_f32(raw.gyro, raw.accel, raw.mag, s.dt as f32)
        {
            Ok(()) => Some(s.filter.orientation()),
            Err(_) => {
                self.rejected += 1;
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::smoothing::OrientationSmoother;
    use crate::sample::{RawImu, SensorId, Status};
    use glam::Vec3;

    fn key(id: u8) -> SensorKey {
        SensorKey {
            link: 0,
            id: SensorId(id),
        }
    }

    fn sample(payload: Payload, device_time_us: Option<u32>) -> DecodedSample {
        DecodedSample {
            sensor: SensorId(b'm'),
            sequence: None,
            device_time_us,
            payload,
        }
    }

    #[test]
    fn fused_samples_are_smoothed_per_sensor_and_status_reports_have_none() {
        let mut f = HostFusion::new(FilterKind::Vqf);
        let fused = |q| sample(Payload::Orientation(q), None);
        // A fused sensor's readings go through a smoother of its own: the same outputs as
        // a standalone one, a jittering still sensor steadied; another sensor starts on
        // its own (its first reading passes as it is).
        let mut alone = OrientationSmoother::new(SmoothingSettings::default());
        let jitter = |k: u32| {
            let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
            Quat::from_rotation_x(0.4f32.to_radians() * sign)
        };
        let mut out = Quat::IDENTITY;
        for k in 0..200u32 {
            let t = f64::from(k) * 0.01;
            out = f.orientation(key(b'm'), t, &fused(jitter(k))).unwrap();
            assert_eq!(out, alone.smooth(t, jitter(k)));
        }
        assert!(out.angle_between(Quat::IDENTITY) < 0.05f32.to_radians());
        // The noise each smoother measured is the one its stream has.
        assert_eq!(f.noise_deg(key(b'm')), Some(alone.noise_deg()));
        assert!(alone.noise_deg() > 0.1, "{}", alone.noise_deg());
        assert_eq!(f.noise_deg(key(b's')), None);
        let q = Quat::from_rotation_z(0.4);
        assert_eq!(f.orientation(key(b's'), 2.0, &fused(q)), Some(q));
        // One reading is not enough to measure noise by.
        assert_eq!(f.noise_deg(key(b's')), None);
        // Off: every reading passes unchanged.
        f.set_smoothing(SmoothingSettings::OFF);
        for k in 200..210u32 {
            let t = f64::from(k) * 0.01;
            assert_eq!(
                f.orientation(key(b'm'), t, &fused(jitter(k))),
                Some(jitter(k))
            );
        }
        let status = Payload::Status(Status::default());
        assert_eq!(f.orientation(key(b'm'), 0.0, &sample(status, None)), None);
    }

    /// A sensor lying still, tilted 30° about x: its filter finds the tilt from gravity,
    /// and a non-finite sample is counted as rejected without disturbing it.
    #[test]
    fn a_raw_sensor_gets_its_own_filter_which_finds_the_tilt() {
        let tilt = Quat::from_rotation_x(30f32.to_radians());
        // Specific force at rest reads +g up, in the sensor frame.
        let accel = tilt.inverse() * Vec3::new(0.0, 0.0, 9.81);
        let raw = |accel: Vec3| {
            Payload::Raw(RawImu {
                gyro: Vec3::ZERO,
                accel,
                mag: None,
                gyro_range: Default::default(),
                accel_range: Default::default(),
            })
        };
        let mut f = HostFusion::new(FilterKind::Vqf);
        let mut last = None;
        for k in 0..400u32 {
            let t = f64::from(k) * 0.005;
            last = f.orientation(key(b'm'), t, &sample(raw(accel), Some(k * 5000)));
        }
        let q = last.expect("a raw sample gets an orientation");
        let up_in_sensor = q.inverse() * Vec3::Z;
        let expected = tilt.inverse() * Vec3::Z;
        assert!(
            up_in_sensor.angle_between(expected) < 1f32.to_radians(),
            "{up_in_sensor} vs {expected}"
        );
        assert_eq!(f.rejected(), 0);
        let bad = f.orientation(key(b'm'), 2.0, &sample(raw(Vec3::NAN), Some(2_000_000)));
        assert_eq!(bad, None);
        assert_eq!(f.rejected(), 1);
        let again = f.orientation(key(b'm'), 2.005, &sample(raw(accel), Some(2_005_000)));
        let up = again.unwrap().inverse() * Vec3::Z;
        assert!(up.angle_between(expected) < 1f32.to_radians());
        // Host-fused sensors are not smoothed: no reading noise to show.
        assert_eq!(f.noise_deg(key(b'm')), None);
    }

    /// A gyro at its range counts once per burst of clipped samples (on and off within
    /// 0.25 s is one), whichever axis and sign; rates below the range do not count, nor
    /// do fused sensors.
    #[test]
    fn gyro_bursts_at_the_range_are_counted() {
        use crate::protocol::binary::quantise;
        use crate::sample::GyroRange;
        let range = GyroRange::Dps2000;
        // What the wire carries for a rate beyond the range: the largest count.
        let lsb = range.rad_per_s_per_lsb();
        let at_range = f32::from(quantise(3000f32.to_radians(), lsb)) * lsb;
        let raw = |gyro: Vec3| {
            Payload::Raw(RawImu {
                gyro,
                accel: Vec3::new(0.0, 0.0, 9.81),
                mag: None,
                gyro_range: range,
                accel_range: Default::default(),
            })
        };
        let mut f = HostFusion::new(FilterKind::Vqf);
        let (x, y, z) = (Vec3::X * at_range, Vec3::Y * at_range, Vec3::Z * at_range);
        // (rate, time): a burst on two axes and both signs, off and on again within
        // 0.25 s (still one burst), 0.3 s without clipping, a second burst; rates just
        // under the range never count.
        let rates = [
            (Vec3::ZERO, 0.0),
            (Vec3::X * 1500f32.to_radians(), 0.005),
            (x, 0.01),
            (x - y, 0.015),
            (-z, 0.02),
            (Vec3::ZERO, 0.025),
            (x, 0.1),
            (Vec3::ZERO, 0.105),
            (-y, 0.405),
            (Vec3::ZERO, 0.41),
            (Vec3::Z * 1980f32.to_radians(), 0.415),
        ];
        let mut bursts = Vec::new();
        for (k, (g, t)) in rates.into_iter().enumerate() {
            f.orientation(key(b'm'), t, &sample(raw(g), Some(k as u32 * 5000)));
            bursts.push(f.gyro_clip_bursts(key(b'm')));
        }
        assert_eq!(bursts, [0, 0, 1, 1, 1, 1, 1, 1, 2, 2, 2]);
        let told: Vec<u64> = (0..=1000)
            .filter(|&n| clip_burst_worth_telling(n))
            .collect();
        assert_eq!(told, [1, 2, 3, 10, 100, 1000]);
        let fused = sample(Payload::Orientation(Quat::IDENTITY), None);
        f.orientation(key(b's'), 0.0, &fused);
        assert_eq!(f.gyro_clip_bursts(key(b's')), 0);
        assert_eq!(f.gyro_clip_bursts(key(b'x')), 0);
    }

    /// A sensor turns 90° about its X axis in 30 ms (3000 °/s) while its gyro reads at
    /// most its ±2000 °/s range, then holds still: the filter integrated 60° of the 90°.
    /// Told of the clip, the VQF levels itself from the accelerometer samples after it
    /// within a fraction of a second; untold, its low-passed gravity slides over its
    /// 3 s time constant.
    #[test]
    fn a_clipped_gyro_levels_again_at_once_from_the_accelerometer() {
        use crate::fusion::FusionMode;
        use crate::protocol::binary::quantise;
        use crate::sample::GyroRange;
        let range = GyroRange::Dps2000;
        let lsb = range.rad_per_s_per_lsb();
        let at_range = f32::from(quantise(3000f32.to_radians(), lsb)) * lsb;
        let g = Vec3::new(0.0, 0.0, 9.81);
        let mut told = HostFusion::new(FilterKind::Vqf);
        let mut untold = FilterKind::Vqf.build_body_worn(FusionMode::SixAxis);
        let tilt_error = |q: Quat, truth: Quat| {
            (q.inverse() * Vec3::Z)
                .angle_between(truth.inverse() * Vec3::Z)
                .to_degrees()
        };
        let mut errors = Vec::new();
        for k in 0..600u32 {
            let t = f64::from(k) * 0.01;
            // 3 s still, the turn over samples 300–302, then still at 90°.
            let turning = (300..303).contains(&k);
            let angle = (f64::from(k.saturating_sub(299).min(3)) * 30f64.to_radians()) as f32;
            let truth = Quat::from_rotation_x(angle);
            let gyro = if turning {
                Vec3::X * at_range
            } else {
                Vec3::ZERO
            };
            let raw = RawImu {
                gyro,
                accel: truth.inverse() * g,
                mag: None,
                gyro_range: range,
                accel_range: Default::default(),
            };
            let q = told
                .orientation(key(b'm'), t, &sample(Payload::Raw(raw), Some(k * 10_000)))
                .unwrap();
            untold.update_f32(raw.gyro, raw.accel, None, 0.01).unwrap();
            if [330, 350, 400, 599].contains(&k) {
                errors.push((
                    k,
                    tilt_error(q, truth),
                    tilt_error(untold.orientation(), truth),
                ));
            }
        }
        assert_eq!(told.gyro_clip_bursts(key(b'm')), 1);
        for &(k, told, untold) in &errors {
            println!(
                "{:.2} s after the turn: {told:.2}° told, {untold:.2}° untold",
                f64::from(k - 302) * 0.01
            );
        }
        // From 0.28 s after the turn on, told: within a degree; untold still 10°+ off.
        assert!(errors.iter().all(|&(_, told, _)| told < 1.0), "{errors:?}");
        assert!(
            errors[..3].iter().all(|&(_, _, untold)| untold > 10.0),
            "{errors:?}"
        );
    }
}
