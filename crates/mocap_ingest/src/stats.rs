//! Per-link and per-sensor statistics: rates over a sliding window, bytes, decode errors by
//! kind, sequence gaps, reconnects, last-seen ages.
//!
//! The reader thread updates a [`LinkAccumulator`] under a mutex once per read; callers take
//! [`LinkStats`] snapshots, in which rates and ages are computed at the moment of the call.

use mocap_core::protocol::{DecodeError, ErrorCounts};
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Where a link is in its life.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkState {
    /// Trying to open the port (first time or after a loss).
    Connecting,
    /// Open and reading.
    Connected,
    /// Lost or never opened; the message says why. Reopen attempts continue.
    Disconnected(String),
    /// Removed by the application; the thread has ended.
    Removed,
}

impl LinkState {
    /// Short name for tables and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            LinkState::Connecting => "connecting",
            LinkState::Connected => "connected",
            LinkState::Disconnected(_) => "disconnected",
            LinkState::Removed => "removed",
        }
    }
}

/// Counts events in a sliding time window.
#[derive(Clone, Debug, Default)]
pub(crate) struct RateWindow {
    events: VecDeque<(Instant, u64)>,
    first: Option<Instant>,
}

impl RateWindow {
    pub(crate) fn push(&mut self, at: Instant, amount: u64, window: Duration) {
        self.first.get_or_insert(at);
        self.events.push_back((at, amount));
        while self
            .events
            .front()
            .is_some_and(|&(t, _)| at.duration_since(t) > window)
        {
            self.events.pop_front();
        }
    }

    /// Events per second over the last `window` (or since the first event, if younger).
    pub(crate) fn rate(&self, now: Instant, window: Duration) -> f64 {
        let Some(first) = self.first else { return 0.0 };
        let span = now.duration_since(first).min(window).as_secs_f64();
        if span < 1e-3 {
            return 0.0;
        }
        let total: u64 = self
            .events
            .iter()
            .filter(|&&(t, _)| now.duration_since(t) <= window)
            .map(|&(_, n)| n)
            .sum();
        total as f64 / span
    }
}

/// Statistics of one sensor, as of a [`LinkStats`] snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorStats {
    /// The sensor.
    pub id: SensorId,
    /// Samples received (accepted by the decoder and the plausibility gates).
    pub samples: u64,
    /// Receive rate over the sliding window, Hz.
    pub rate_hz: f64,
    /// Samples known to be missing: sequence-number gaps (binary protocol), estimated from
    /// the device clock across outages longer than the sequence wrap.
    pub missed: u64,
    /// Rejected lines/frames that could still be attributed to this sensor, and samples
    /// the plausibility gates rejected (`ErrorCounts::implausible`).
    pub errors: ErrorCounts,
    /// Time since the last accepted sample.
    pub last_seen_age: Duration,
    /// The latest sample.
    pub last: DecodedSample,
}

/// Statistics of one link, as of the moment [`crate::Ingest::stats`] was called.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkStats {
    /// Device path.
    pub port: String,
    /// Current state.
    pub state: LinkState,
    /// Bytes read since the link was added.
    pub bytes: u64,
    /// Bytes per second over the sliding window.
    pub bytes_per_s: f64,
    /// How many times the link was reopened after being connected.
    pub reconnects: u64,
    /// Duration of the most recent outage (loss → reconnected).
    pub last_outage: Option<Duration>,
    /// Every rejected line/frame on this link, by kind.
    pub errors: ErrorCounts,
    /// Samples dropped because the channel was full (nobody drained it).
    pub queue_dropped: u64,
    /// The latest open/read error, kept after recovery for diagnosis.
    pub last_error: Option<String>,
    /// `true` when bytes arrive but nothing decodes: wrong baud rate or protocol.
    pub garbage_only: bool,
    /// Sensors heard on this link, sorted by id.
    pub sensors: Vec<SensorStats>,
}

#[derive(Clone, Debug)]
struct SensorAccumulator {
    samples: u64,
    rate: RateWindow,
    missed: u64,
    errors: ErrorCounts,
    last_seen: Instant,
    last: DecodedSample,
    /// Device-clock period between consecutive samples, µs (running estimate).
    period_us: Option<f64>,
}

/// The mutable statistics of one link, owned by its reader thread behind a mutex.
#[derive(Debug)]
pub(crate) struct LinkAccumulator {
    pub(crate) port: String,
    pub(crate) state: LinkState,
    window: Duration,
    bytes: u64,
    byte_rate: RateWindow,
    pub(crate) reconnects: u64,
    pub(crate) lost_at: Option<Instant>,
    pub(crate) last_outage: Option<Duration>,
    errors: ErrorCounts,
    pub(crate) queue_dropped: u64,
    pub(crate) last_error: Option<String>,
    samples_since_connect: u64,
    bytes_since_connect: u64,
    sensors: Vec<(SensorId, SensorAccumulator)>,
}

/// Bytes with no valid sample before a link is declared to carry garbage only.
pub(crate) const GARBAGE_THRESHOLD_BYTES: u64 = 512;

impl LinkAccumulator {
    pub(crate) fn new(port: String, window: Duration) -> Self {
        LinkAccumulator {
            port,
            state: LinkState::Connecting,
            window,
            bytes: 0,
            byte_rate: RateWindow::default(),
            reconnects: 0,
            lost_at: None,
            last_outage: None,
            errors: ErrorCounts::default(),
            queue_dropped: 0,
            last_error: None,
            samples_since_connect: 0,
            bytes_since_connect: 0,
            sensors: Vec::new(),
        }
    }

    pub(crate) fn on_connected(&mut self, now: Instant) {
        if let Some(lost) = self.lost_at.take() {
            self.reconnects += 1;
            self.last_outage = Some(now.duration_since(lost));
        }
        self.state = LinkState::Connected;
        self.samples_since_connect = 0;
        self.bytes_since_connect = 0;
    }

    pub(crate) fn on_lost(&mut self, now: Instant, reason: String) {
        if self.state == LinkState::Connected {
            self.lost_at = Some(now);
        }
        self.state = LinkState::Disconnected(reason.clone());
        self.last_error = Some(reason);
    }

    pub(crate) fn on_bytes(&mut self, now: Instant, n: usize) {
        self.bytes += n as u64;
        self.bytes_since_connect += n as u64;
        self.byte_rate.push(now, n as u64, self.window);
    }

    /// `true` while the current connection has produced only garbage.
    pub(crate) fn garbage_only(&self) -> bool {
        self.samples_since_connect == 0 && self.bytes_since_connect >= GARBAGE_THRESHOLD_BYTES
    }

    pub(crate) fn on_error(&mut self, err: &DecodeError) {
        self.errors.add(err.kind);
        if let Some(id) = err.sensor
            && let Some((_, s)) = self.sensors.iter_mut().find(|(i, _)| *i == id)
        {
            s.errors.add(err.kind);
        }
    }

    pub(crate) fn on_sample(&mut self, now: Instant, sample: &DecodedSample) {
        self.samples_since_connect += 1;
        let window = self.window;
        let index = match self.sensors.iter().position(|(id, _)| *id == sample.sensor) {
            Some(i) => i,
            None => {
                self.sensors.push((
                    sample.sensor,
                    SensorAccumulator {
                        samples: 0,
                        rate: RateWindow::default(),
                        missed: 0,
                        errors: ErrorCounts::default(),
                        last_seen: now,
                        last: *sample,
                        period_us: None,
                    },
                ));
                self.sensors.sort_by_key(|(id, _)| *id);
                self.sensors
                    .iter()
                    .position(|(id, _)| *id == sample.sensor)
                    .unwrap_or(0)
            }
        };
        let s = &mut self.sensors[index].1;
        if s.samples > 0 && !matches!(sample.payload, Payload::Status(_)) {
            s.missed = s
                .missed
                .saturating_add(missed_between(&s.last, sample, &mut s.period_us));
        }
        s.samples += 1;
        s.rate.push(now, 1, window);
        s.last_seen = now;
        if !matches!(sample.payload, Payload::Status(_)) || s.samples == 1 {
            s.last = *sample;
        }
    }

    pub(crate) fn snapshot(&self, now: Instant) -> LinkStats {
        LinkStats {
            port: self.port.clone(),
            state: self.state.clone(),
            bytes: self.bytes,
            bytes_per_s: self.byte_rate.rate(now, self.window),
            reconnects: self.reconnects,
            last_outage: self.last_outage,
            errors: self.errors,
            queue_dropped: self.queue_dropped,
            last_error: self.last_error.clone(),
            garbage_only: self.garbage_only(),
            sensors: self
                .sensors
                .iter()
                .map(|(id, s)| SensorStats {
                    id: *id,
                    samples: s.samples,
                    rate_hz: s.rate.rate(now, self.window),
                    missed: s.missed,
                    errors: s.errors,
                    last_seen_age: now.duration_since(s.last_seen),
                    last: s.last,
                })
                .collect(),
        }
    }
}

/// Shortest device-clock spacing taken as a sample period, µs (no sensor samples faster
/// than 10 kHz).
const MIN_PERIOD_US: f64 = 100.0;

/// Samples missing between two consecutive samples of one sensor. Uses the sequence number;
/// when the device clock says more time passed than 256 samples span (an outage longer than
/// the 8-bit wrap), counts the wraps from the clock: the count nearest to the clock's that
/// agrees with the sequence gap modulo 256. The period estimate learns only from
/// consecutive samples spaced like the period (a frozen clock, dt = 0, or one that steps
/// teaches it nothing), so no clock can make the estimate absurd.
fn missed_between(prev: &DecodedSample, next: &DecodedSample, period_us: &mut Option<f64>) -> u64 {
    let (Some(a), Some(b)) = (prev.sequence, next.sequence) else {
        return 0;
    };
    let seq_gap = u64::from(b.wrapping_sub(a).wrapping_sub(1));
    let (Some(ta), Some(tb)) = (prev.device_time_us, next.device_time_us) else {
        return seq_gap;
    };
    let dt = f64::from(tb.wrapping_sub(ta));
    if seq_gap == 0 {
        *period_us = match *period_us {
            None if dt >= MIN_PERIOD_US => Some(dt),
            Some(p) if (0.25 * p..=4.0 * p).contains(&dt) => Some(p + 0.05 * (dt - p)),
            keep => keep,
        };
        return 0;
    }
    match *period_us {
        Some(p) if p >= MIN_PERIOD_US && dt > 256.0 * p => {
            // dt < 2³² µs and p ≥ 100 µs: at most ~43 million samples, no overflow.
            let by_clock = (dt / p).round() - 1.0;
            let wraps = ((by_clock - seq_gap as f64) / 256.0).round().max(0.0) as u64;
            seq_gap + 256 * wraps
        }
        _ => seq_gap,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::glam::Quat;

    fn sample(seq: u8, t: u32) -> DecodedSample {
        DecodedSample {
            sensor: SensorId(b'm'),
            sequence: Some(seq),
            device_time_us: Some(t),
            payload: Payload::Orientation(Quat::IDENTITY),
        }
    }

    #[test]
    fn sequence_gaps_count_missing_samples_across_wraps() {
        let mut p = None;
        assert_eq!(
            missed_between(&sample(254, 0), &sample(255, 5000), &mut p),
            0
        );
        assert_eq!(
            missed_between(&sample(255, 5000), &sample(2, 20_000), &mut p),
            2
        );
        // 10 s outage at 200 Hz: the clock tells 1999 samples were missed, not (seq gap) 207.
        let mut p = Some(5000.0);
        assert_eq!(
            missed_between(&sample(10, 0), &sample(218, 10_000_000), &mut p),
            1999
        );
        // A clock running 0.2 % fast still lands on the count the sequence agrees with.
        assert_eq!(
            missed_between(&sample(10, 0), &sample(218, 10_020_000), &mut p),
            1999
        );
    }

    #[test]
    fn a_frozen_then_stepping_device_clock_never_overflows_the_missed_count() {
        let mut acc = LinkAccumulator::new("pty".into(), Duration::from_secs(2));
        let now = Instant::now();
        let (mut seq, mut t) = (0u8, 0u32);
        // One second at 200 Hz...
        for _ in 0..200 {
            acc.on_sample(now, &sample(seq, t));
            seq = seq.wrapping_add(1);
            t += 5000;
        }
        // ...then the device clock freezes for 2000 samples (nothing lost)...
        for _ in 0..2000 {
            acc.on_sample(now, &sample(seq, t));
            seq = seq.wrapping_add(1);
        }
        // ...then steps a whole second per sample, while one sample is lost each time.
        for _ in 0..10 {
            seq = seq.wrapping_add(1); // lost
            t = t.wrapping_add(1_000_000);
            acc.on_sample(now, &sample(seq, t));
            seq = seq.wrapping_add(1);
        }
        assert_eq!(acc.snapshot(now).sensors[0].missed, 10);
    }

    #[test]
    fn rate_window_measures_recent_rate() {
        let t0 = Instant::now();
        let w = Duration::from_secs(2);
        let mut r = RateWindow::default();
        for i in 0..1000u64 {
            r.push(t0 + Duration::from_millis(i * 5), 1, w); // 200 Hz for 5 s
        }
        let rate = r.rate(t0 + Duration::from_millis(4995), w);
        assert!((rate - 200.0).abs() < 2.0, "{rate}");
        // Young streams divide by their age, not the whole window.
        let mut young = RateWindow::default();
        for i in 0..50u64 {
            young.push(t0 + Duration::from_millis(i * 10), 1, w);
        }
        let rate = young.rate(t0 + Duration::from_millis(500), w);
        assert!((rate - 100.0).abs() < 3.0, "{rate}");
    }
}
