//! The sensor readings resource: the latest orientation of every sensor, every sample of
//! this frame, and each sensor's status.

use bevy_ecs::prelude::*;
use bevy_platform::collections::HashMap;
use mocap_core::glam::Quat;
use mocap_core::solve::SensorKey;
use std::collections::VecDeque;

/// One orientation sample: `sensor → sensor-world` (Z-up), at `time` seconds on its
/// source's clock (sensor time for the simulated suit; for serial links the host time it
/// was taken at, from a binary sensor's own clock, else its arrival: see
/// `mocap_ingest::device_clock`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedOrientation {
    /// Source clock, seconds.
    pub time: f64,
    /// The orientation (after host fusion for raw sensors).
    pub orientation: Quat,
}

/// Every accepted sample, as a message stream (for full-rate consumers like the recorder).
#[derive(Message, Clone, Copy, Debug, PartialEq)]
pub struct SensorSample {
    /// The sensor.
    pub key: SensorKey,
    /// The sample.
    pub sample: TimedOrientation,
}

/// A sensor id arrived that no actor maps: sent once per sensor, not per sample.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct UnknownSensor {
    /// The sensor.
    pub key: SensorKey,
}

/// A raw sensor's gyro reached its full-scale range: it turned faster than it measures,
/// so its orientation is off by the turn it missed. The host filter levels it again from
/// the accelerometer within seconds; its heading is found again from the body by each
/// actor's heading correction ([`mocap_core::solve::HeadingCorrector::heading_lost`], on
/// this message), or stays off until a new calibration with the correction off. Sent
/// once per burst of clipped samples
/// ([`mocap_core::fusion::HostFusion::gyro_clip_bursts`]); also counted in
/// [`SensorState::gyro_clipped`].
#[derive(Message, Clone, Copy, Debug, PartialEq)]
pub struct GyroClipped {
    /// The sensor.
    pub key: SensorKey,
    /// The gyro's range, °/s.
    pub range_dps: f32,
    /// Bursts so far for this sensor (1 for the first).
    pub bursts: u64,
}

/// Status and data of one sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorState {
    /// Name of the link it arrives on (port path or `sim/linkN`).
    pub link_name: String,
    /// Latest accepted sample.
    pub latest: Option<TimedOrientation>,
    /// Samples accepted this frame, in time order.
    pub this_frame: Vec<TimedOrientation>,
    /// A raw sensor's accelerometer samples this frame, in time order: (time, specific
    /// force in m/s² turned into the sensor-world frame (Z up) by the fused orientation).
    /// They decide the actor's flights ([`crate::root::ActorFreeFall`]).
    pub specific_forces: Vec<(f64, mocap_core::glam::Vec3)>,
    /// Samples accepted since start.
    pub samples: u64,
    /// Samples rejected by the plugin: non-finite or degenerate after decoding or
    /// fusion, or timed impossibly ([`SensorState::plausible_time`]).
    pub rejected: u64,
    /// Samples known missing (sequence gaps, binary protocol).
    pub missed: u64,
    /// Samples per second over the last second of the sensor's own clock (so a slow app
    /// frame rate does not distort it).
    pub rate_hz: f64,
    /// App time of the last accepted sample, seconds.
    pub last_seen: f64,
    /// No sample for longer than [`crate::MocapSettings::stale_after`].
    pub stale: bool,
    /// The sensor sends raw data (fused on the host).
    pub raw: bool,
    /// How many times a raw sensor's gyro reached its full-scale range (bursts; see
    /// [`mocap_core::fusion::HostFusion::gyro_clip_bursts`]): it turned faster than it
    /// measures (see [`GyroClipped`]).
    pub gyro_clipped: u64,
    /// Whether the unknown-sensor check has looked at this sensor yet.
    pub(crate) mapping_checked: bool,
    arrivals: VecDeque<f64>,
    last_sequence: Option<u8>,
    /// A sample time that cannot follow the latest and the app time it came at, held
    /// until the next sample confirms it ([`SensorState::plausible_time`]).
    held_time: Option<(f64, f64)>,
    /// Added to the sensor's times since its clock stepped back, seconds.
    clock_offset: f64,
    /// Whether a refused sample time was logged.
    time_warned: bool,
}

/// A sample more than this many seconds after its sensor's latest (beyond the app time
/// that passed) is believed only once the next one continues from it: a link back after
/// an outage costs one sample, and a lone stamp from far in the future does not stop the
/// sensor's clock there ([`SensorState::plausible_time`]).
pub const MAX_TIME_JUMP: f64 = 1.0;

impl SensorState {
    pub(crate) fn new(link_name: String) -> Self {
        SensorState {
            link_name,
            latest: None,
            this_frame: Vec::new(),
            specific_forces: Vec::new(),
            samples: 0,
            rejected: 0,
            missed: 0,
            rate_hz: 0.0,
            last_seen: 0.0,
            stale: false,
            raw: false,
            gyro_clipped: 0,
            mapping_checked: false,
            arrivals: VecDeque::new(),
            last_sequence: None,
            held_time: None,
            clock_offset: 0.0,
            time_warned: false,
        }
    }

    /// What [`SensorState::plausible_time`] adds to this sensor's times since its clock
    /// stepped back, seconds.
    pub(crate) fn clock_offset(&self) -> f64 {
        self.clock_offset
    }

    /// Whether a sample stamped `time` (the sensor's clock, seconds), arriving at app
    /// time `now`, can follow the latest one, and the time it is kept at. A time that is
    /// not finite is refused. One not before the latest's and at most
    /// [`MAX_TIME_JUMP`] after it, or after it by no more than the app time that passed
    /// since (a sparse stream), is taken as it is. Any other (a stamp far ahead, or one
    /// before the latest) is held: the next sample believes it if it continues from it
    /// (not before it, at most [`MAX_TIME_JUMP`] plus the app time that passed after it),
    /// and the held one is not used; a held stamp the next sample does not confirm (a
    /// reordered or repeated one) is dropped.
    /// A clock that stepped back (a source restarted, a take replayed in a loop) is then
    /// continued from the sensor's latest time, so the sensor's times never run
    /// backwards. A sensor's first sample sets its clock. Refused and held samples count
    /// in [`SensorState::rejected`]; the first is logged once per sensor.
    pub(crate) fn plausible_time(&mut self, time: f64, now: f64) -> Option<f64> {
        let mapped = time + self.clock_offset;
        let held = self.held_time.take();
        let kept = match self.latest.map(|l| l.time) {
            _ if !mapped.is_finite() => None,
            None => Some(mapped),
            Some(latest)
                if mapped >= latest
                    && mapped - latest <= MAX_TIME_JUMP + (now - self.last_seen).max(0.0) =>
            {
                Some(mapped)
            }
            Some(latest) => match held
                .filter(|&(h, at)| mapped >= h && mapped - h <= MAX_TIME_JUMP + (now - at).max(0.0))
            {
                Some((h, _)) if h < latest => {
                    // The clock stepped back: continue it from the latest time.
                    self.clock_offset += latest - h;
                    Some(mapped + latest - h)
                }
                Some(_) => Some(mapped),
                None => {
                    self.held_time = Some((mapped, now));
                    None
                }
            },
        };
        if kept.is_none() {
            self.rejected += 1;
            if !self.time_warned {
                self.time_warned = true;
                bevy_log::warn!(
                    "mocap: a sample of {} is stamped {time} s, which cannot follow its latest: held until the next sample confirms its clock, dropped if it does not (counted as rejected)",
                    self.link_name
                );
            }
        }
        kept
    }

    /// Records an accepted sample that arrived at app time `now`.
    pub(crate) fn accept(&mut self, sample: TimedOrientation, sequence: Option<u8>, now: f64) {
        if let (Some(a), Some(b)) = (self.last_sequence, sequence) {
            self.missed += u64::from(b.wrapping_sub(a).wrapping_sub(1));
        }
        self.last_sequence = sequence.or(self.last_sequence);
        self.latest = Some(sample);
        self.this_frame.push(sample);
        self.samples += 1;
        self.last_seen = now;
        self.arrivals.push_back(sample.time);
    }

    /// Updates rate and staleness at app time `now`.
    pub(crate) fn refresh(&mut self, now: f64, stale_after: f64) {
        if let Some(newest) = self.latest.map(|l| l.time) {
            while self.arrivals.front().is_some_and(|&t| newest - t >= 1.0) {
                self.arrivals.pop_front();
            }
        }
        self.rate_hz = self.arrivals.len() as f64;
        self.stale = self.latest.is_some() && now - self.last_seen > stale_after;
    }
}

/// The latest orientation of every sensor heard so far, plus this frame's samples.
/// Updated in [`crate::MocapSystems::Ingest`] (`PreUpdate`).
#[derive(Resource, Default, Debug)]
pub struct SensorReadings {
    sensors: HashMap<SensorKey, SensorState>,
    reported_unknown: Vec<SensorKey>,
    /// Raw sensors with a sample this frame whose gyro was at its range (each once).
    clipped_this_frame: Vec<SensorKey>,
}

impl SensorReadings {
    /// Raw sensors that had a sample this frame whose gyro was at its range: each one's
    /// heading is told lost to the actors' heading correction every such frame, so the
    /// finding starts again after the burst's last clipped sample.
    pub(crate) fn clipped_this_frame(&self) -> &[SensorKey] {
        &self.clipped_this_frame
    }

    pub(crate) fn clipped_this_frame_mut(&mut self) -> &mut Vec<SensorKey> {
        &mut self.clipped_this_frame
    }

    /// A sensor's state.
    pub fn get(&self, key: SensorKey) -> Option<&SensorState> {
        self.sensors.get(&key)
    }

    /// A sensor's orientation at `time` (its clock) within this frame's samples: slerp
    /// between the two that bracket it, the nearest one outside them, the latest if the
    /// frame brought none.
    pub fn at(&self, key: SensorKey, time: f64) -> Option<Quat> {
        let s = self.sensors.get(&key)?;
        let frame = &s.this_frame;
        let after = frame.partition_point(|o| o.time <= time);
        match (after.checked_sub(1).map(|i| frame[i]), frame.get(after)) {
            (Some(a), Some(b)) if b.time > a.time => {
                let u = ((time - a.time) / (b.time - a.time)) as f32;
                Some(a.orientation.slerp(b.orientation, u).normalize())
            }
            (Some(a), _) => Some(a.orientation),
            (None, Some(b)) => Some(b.orientation),
            (None, None) => s.latest.map(|l| l.orientation),
        }
    }

    /// A sensor's latest orientation, `sensor → sensor-world`.
    pub fn latest(&self, key: SensorKey) -> Option<Quat> {
        self.sensors
            .get(&key)
            .and_then(|s| s.latest)
            .map(|s| s.orientation)
    }

    /// Every sensor, sorted by key.
    pub fn iter(&self) -> impl Iterator<Item = (SensorKey, &SensorState)> {
        let mut keys: Vec<_> = self.sensors.keys().copied().collect();
        keys.sort();
        keys.into_iter()
            .filter_map(|k| self.sensors.get(&k).map(|s| (k, s)))
    }

    pub(crate) fn entry(
        &mut self,
        key: SensorKey,
        link_name: impl FnOnce() -> String,
    ) -> &mut SensorState {
        self.sensors
            .entry(key)
            .or_insert_with(|| SensorState::new(link_name()))
    }

    pub(crate) fn states_mut(&mut self) -> impl Iterator<Item = &mut SensorState> {
        self.sensors.values_mut()
    }

    pub(crate) fn iter_mut(&mut self) -> impl Iterator<Item = (SensorKey, &mut SensorState)> {
        self.sensors.iter_mut().map(|(k, s)| (*k, s))
    }

    /// Marks `key` as reported unknown; `true` the first time.
    pub(crate) fn report_unknown_once(&mut self, key: SensorKey) -> bool {
        if self.reported_unknown.contains(&key) {
            false
        } else {
            self.reported_unknown.push(key);
            true
        }
    }
}
