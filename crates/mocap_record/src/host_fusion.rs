//! Orientation for every sample: fused sensors report it, raw IMU sensors get a host
//! filter each ([`mocap_core::fusion`]). The live CLI and [`crate::resolve()`] share this,
//! so a re-solve with the same filter reproduces the live result.
//!
//! The time step of a raw sample is the difference of device timestamps (µs, wrapping)
//! when the wire carries them, else of the sample timestamps; a step that is not in
//! (0, 0.5] s (first sample, clock jump, long outage) is replaced by the sensor's previous
//! step (0.01 s at first). A sensor with a magnetometer in its first sample gets a 9-axis
//! filter, otherwise a 6-axis one.

use mocap_core::fusion::{FilterKind, FusionMode, OrientationFilter};
use mocap_core::glam::Quat;
use mocap_core::sample::{DecodedSample, Payload};
use mocap_core::solve::SensorKey;

struct SensorFilter {
    key: SensorKey,
    filter: Box<dyn OrientationFilter>,
    last: Option<(f64, Option<u32>)>,
    dt: f64,
}

/// One filter per raw sensor.
pub struct HostFusion {
    kind: FilterKind,
    overrides: Vec<(SensorKey, FilterKind)>,
    sensors: Vec<SensorFilter>,
    rejected: u64,
}

impl HostFusion {
    /// Filters of `kind` for raw sensors.
    pub fn new(kind: FilterKind) -> Self {
        HostFusion {
            kind,
            overrides: Vec::new(),
            sensors: Vec::new(),
            rejected: 0,
        }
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
            Payload::Orientation(q) => return Some(q),
            Payload::Status(_) => return None,
            Payload::Raw(raw) => raw,
        };
        let i = match self.sensors.iter().position(|s| s.key == key) {
            Some(i) => i,
            None => {
                let mode = if raw.mag.is_some() {
                    FusionMode::NineAxis
                } else {
                    FusionMode::SixAxis
                };
                let kind = self
                    .overrides
                    .iter()
                    .find(|(k, _)| *k == key)
                    .map_or(self.kind, |&(_, kind)| kind);
                self.sensors.push(SensorFilter {
                    key,
                    filter: kind.build_body_worn(mode),
                    last: None,
                    dt: 0.01,
                });
                self.sensors.len() - 1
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
