//! When a sample was taken, from its sensor's own clock ([`DeviceClock`]).
//!
//! A reading reaches the host some time after the sensor took it, and that time varies:
//! a Bluetooth serial module (the thesis' HC-05) sends what its UART gave it in radio
//! packets when the link's schedule lets it, so lines arrive late by a few to tens of
//! milliseconds, several at once, and each link differently. Stamped with their arrival,
//! samples of a limb turning at 300 °/s are off by 3° for every 10 ms of that jitter,
//! and sensors on different links are compared at moments that were not the same.
//!
//! Frames of the binary protocol carry the sensor's clock (`device_time_us`, µs, wrapping
//! at 2³²). The arrival time is that clock plus an offset plus a delay that is never
//! negative, so the smallest `arrival − device time` over a recent window is the offset
//! with the link's fastest delivery in it; each sample is placed at its device time plus
//! that offset. The window is ten blocks of one second of device time, each with its
//! fastest delivery; a line through them, lowered to lie under all of them (the one still
//! filling too), follows the two clocks' drift (a crystal is within about 100 ppm, a
//! ceramic resonator as on many Arduino Pro Minis within 0.5 %: 50 ms per 10 s), and a
//! sample's time never runs back.
//! A device clock that goes back or jumps forward (the sensor restarted) starts a new
//! window; a delivery however late (a link that stalls) does not. What is left is the
//! sensor's fastest delivery itself, the same for all its samples (a slave's lines take
//! one hop more, through its master); samples of the text protocol carry no clock and
//! keep their arrival time.
//!
//! ```
//! use mocap_ingest::device_clock::DeviceClock;
//! let mut clock = DeviceClock::new();
//! // Samples taken every 10 ms arrive 5 ms late, the third 18 ms late.
//! let mut late = Vec::new();
//! for (k, delay) in [0.005, 0.005, 0.018, 0.005].into_iter().enumerate() {
//!     let taken = k as f64 * 0.01;
//!     late.push(clock.lateness(taken + delay, (taken * 1e6) as u32));
//! }
//! // The third is placed 13 ms before its arrival, with the others' delivery.
//! assert!((late[2] - 0.013).abs() < 1e-6);
//! assert!(late[0] == 0.0 && late[3] == 0.0);
//! ```

use std::collections::{HashMap, VecDeque};
use std::hash::Hash;

/// How far back the fastest delivery is looked for, seconds of the sensor's clock.
pub const WINDOW: f64 = 10.0;
/// The window is kept as blocks of this much device time, seconds, each with its fastest
/// delivery.
pub const BLOCK: f64 = 1.0;
/// A delivery this much faster than the link's fastest means the device clock jumped
/// forward (the sensor restarted), seconds: a new window starts.
pub const MAX_STEP: f64 = 1.0;

/// One sensor's clock, mapped onto the host's (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct DeviceClock {
    /// The last raw device time and the unwrapped device time it stands for, µs.
    last_raw: Option<(u32, u64)>,
    /// The fastest delivery of each [`BLOCK`] of device time: (block start, device time
    /// of its fastest delivery, arrival − device time), seconds; the last one is the
    /// block still filling.
    lows: VecDeque<(f64, f64, f64)>,
    /// The previous sample's time (arrival clock), seconds.
    last_time: f64,
}

impl DeviceClock {
    /// A clock that has seen no sample.
    pub fn new() -> Self {
        DeviceClock::default()
    }

    /// How much later than it was taken (with the link's fastest delivery) a sample that
    /// arrived at `arrival` seconds (host clock) with device time `device_us` is, seconds,
    /// at least 0: its time is `arrival − lateness`.
    pub fn lateness(&mut self, arrival: f64, device_us: u32) -> f64 {
        if !arrival.is_finite() {
            return 0.0;
        }
        let total = match self.last_raw {
            // A clock moving on (wrapping at 2³² µs, 71.6 min).
            Some((raw, total)) if device_us.wrapping_sub(raw) < 1 << 31 => {
                total + u64::from(device_us.wrapping_sub(raw))
            }
            // A clock that went back: the sensor restarted (or a frame was reordered).
            Some(_) => {
                self.lows.clear();
                u64::from(device_us)
            }
            None => u64::from(device_us),
        };
        self.last_raw = Some((device_us, total));
        let device = total as f64 * 1e-6;
        let offset = arrival - device;
        // A delivery faster by more than MAX_STEP than the link has been: the device clock
        // jumped forward. (A slow delivery, however late, is only late: a link that
        // stalls keeps what it learnt.)
        if self
            .offset_at(device)
            .is_some_and(|low| offset < low - MAX_STEP)
        {
            self.lows.clear();
        }
        match self.lows.back_mut() {
            Some((start, at, low)) if device - *start < BLOCK => {
                if offset < *low {
                    (*at, *low) = (device, offset);
                }
            }
            _ => {
                // Two whole blocks in a row whose fastest delivery was more than MAX_STEP
                // late: not a stall (a stall ends with fast deliveries) but a device
                // clock that restarted without going back (just before it wrapped).
                let late = |b: Option<&(f64, f64, f64)>| {
                    b.is_some_and(|&(_, d, low)| {
                        self.offset_at(d).is_some_and(|line| low > line + MAX_STEP)
                    })
                };
                let n = self.lows.len();
                if n >= 2 && late(self.lows.get(n - 1)) && late(self.lows.get(n - 2)) {
                    self.lows.clear();
                }
                self.lows.push_back((device, device, offset));
            }
        }
        while self
            .lows
            .front()
            .is_some_and(|&(start, _, _)| start < device - WINDOW)
        {
            self.lows.pop_front();
        }
        let low = self.offset_at(device).map_or(offset, |l| l.min(offset));
        let time = (device + low).max(self.last_time).min(arrival);
        self.last_time = time;
        arrival - time
    }

    /// The fastest delivery at device time `device`: a line through the finished blocks'
    /// fastest deliveries (the clocks' drift, fast or slow), lowered to lie under every
    /// one of them and under the fastest delivery yet of the block still filling (a
    /// slope from the first few blocks is uncertain by their scatter over seconds: left
    /// above a delivery seen since, it would place the samples after it late by that).
    /// Its slope is the median of the slopes between pairs of blocks at least
    /// [`MIN_BASELINE`] apart (a block the link stalled in does not tilt it, nor do two
    /// close blocks' small differences), at most [`MAX_DRIFT`]; the smallest delivery
    /// seen while no such pair is finished.
    fn offset_at(&self, device: f64) -> Option<f64> {
        let finished = self.lows.len().saturating_sub(1);
        let blocks = || self.lows.iter().take(finished);
        let mut slopes: Vec<f64> = Vec::with_capacity(finished * finished.saturating_sub(1) / 2);
        for (i, &(_, di, oi)) in blocks().enumerate() {
            for &(_, dj, oj) in blocks().skip(i + 1) {
                if dj - di >= MIN_BASELINE {
                    slopes.push((oj - oi) / (dj - di));
                }
            }
        }
        if slopes.is_empty() {
            return self.lows.iter().map(|&(_, _, low)| low).reduce(f64::min);
        }
        slopes.sort_by(f64::total_cmp);
        let slope = slopes[slopes.len() / 2].clamp(-MAX_DRIFT, MAX_DRIFT);
        let d0 = self.lows[0].1;
        let intercept = self
            .lows
            .iter()
            .map(|&(_, d, low)| low - slope * (d - d0))
            .reduce(f64::min)?;
        Some(intercept + slope * (device - d0))
    }
}

/// The clocks of several sensors, by key: how late each sample is, from its own
/// sensor's clock when it carries one (0 when it does not: it keeps its arrival).
#[derive(Clone, Debug)]
pub struct SensorClocks<K>(HashMap<K, DeviceClock>);

impl<K> Default for SensorClocks<K> {
    fn default() -> Self {
        SensorClocks(HashMap::new())
    }
}

impl<K: Eq + Hash> SensorClocks<K> {
    /// [`DeviceClock::lateness`] of a sample of `sensor` that arrived at `arrival`
    /// seconds with device time `device_us`; 0 without one.
    pub fn lateness(&mut self, sensor: K, arrival: f64, device_us: Option<u32>) -> f64 {
        device_us.map_or(0.0, |device| {
            self.0.entry(sensor).or_default().lateness(arrival, device)
        })
    }

    /// Forgets every sensor's clock (a link that connected again).
    pub fn clear(&mut self) {
        self.0.clear();
    }
}

/// Blocks closer than this (device seconds) do not set the drift: their fastest
/// deliveries' own scatter would.
pub const MIN_BASELINE: f64 = 1.5;
/// The largest drift between a sensor's clock and the host's believed: 1 % (a ceramic
/// resonator is within 0.5 %).
pub const MAX_DRIFT: f64 = 0.01;

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream of uniform numbers in [0, 1).
    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The worst error after the first 5 s (the clock's first blocks) of 100 Hz samples
    /// for 60 s on a sensor clock
    /// `drift` fast (negative: slow) that starts 3 s before it wraps; each sample arrives
    /// 4 ms plus up to 25 ms late, in packets (a sample whose delivery would come before
    /// the previous one's waits for it), and with `stall` the link holds everything back
    /// from 30 s to 31.5 s. Returns (placed, arrivals): how far the placed times and the
    /// arrivals are from when the samples were taken (plus the fastest delivery).
    fn worst(drift: f64, stall: bool, seed: u64) -> (f64, f64) {
        worst_from(drift, stall, seed, 5.0)
    }

    /// [`worst`] from `from` seconds on.
    fn worst_from(drift: f64, stall: bool, seed: u64, from: f64) -> (f64, f64) {
        let mut clock = DeviceClock::new();
        let mut seed = seed;
        let start_us = u32::MAX - 3_000_000;
        let mut last_arrival = f64::NEG_INFINITY;
        let (mut worst, mut worst_raw) = (0.0f64, 0.0f64);
        for k in 0..6000u32 {
            let taken = f64::from(k) * 0.01;
            let ticks = (f64::from(k) * 10_000.0 * (1.0 + drift)).round() as u32;
            let device_us = start_us.wrapping_add(ticks);
            let mut arrival = taken + 0.004 + 0.025 * uniform(&mut seed);
            if stall && (30.0..31.5).contains(&taken) {
                arrival = arrival.max(31.5);
            }
            let arrival = arrival.max(last_arrival);
            last_arrival = arrival;
            let placed = arrival - clock.lateness(arrival, device_us);
            if taken >= from {
                worst = worst.max((placed - (taken + 0.004)).abs());
                worst_raw = worst_raw.max((arrival - (taken + 0.004)).abs());
            }
        }
        (worst, worst_raw)
    }

    #[test]
    fn jittered_bursty_arrivals_are_placed_when_the_samples_were_taken() {
        // Crystals (±80 ppm) and ceramic resonators (±0.5 %), fast and slow.
        for seed in 1..=20 {
            for drift in [0.0, 80e-6, -80e-6, 0.005, -0.005] {
                let (placed, arrivals) = worst(drift, false, seed);
                // A resonator's drift is followed a little less closely than a crystal's.
                let bound = if drift.abs() > 1e-3 { 0.005 } else { 0.0025 };
                assert!(arrivals > 0.02, "{arrivals}");
                assert!(
                    placed < bound,
                    "seed {seed}, drift {drift}: placed {placed} s off (arrivals: {arrivals} s)"
                );
            }
            // From the first second on, before the drift is known, a crystal's samples are
            // placed within 3.5 ms (4.4 ms while the line was lowered under the finished
            // blocks only).
            for drift in [0.0, 80e-6, -80e-6] {
                let (placed, _) = worst_from(drift, false, seed, 1.0);
                assert!(
                    placed < 0.0035,
                    "seed {seed}, drift {drift}: {placed} s off from 1 s"
                );
            }
            // A link that stalls 1.5 s keeps its clock: the held-back samples are placed
            // when they were taken, not when the stall let them through.
            let (placed, arrivals) = worst(-80e-6, true, seed);
            assert!(arrivals > 1.0, "{arrivals}");
            assert!(placed < 0.003, "seed {seed}, after a stall: {placed} s off");
        }
    }

    #[test]
    fn a_restarted_sensor_starts_a_new_clock_and_times_never_run_back() {
        let mut clock = DeviceClock::new();
        let mut last = f64::NEG_INFINITY;
        let mut place = |arrival: f64, device_us: u32| {
            let t = arrival - clock.lateness(arrival, device_us);
            assert!(
                t >= last && t <= arrival,
                "{t} after {last}, arrival {arrival}"
            );
            last = t;
            t
        };
        for k in 0..200u32 {
            place(100.0 + f64::from(k) * 0.01 + 0.002, 50_000_000 + k * 10_000);
        }
        // The sensor restarts: its clock begins at 0 again, two seconds later.
        let first = place(104.0, 0);
        assert!((first - 104.0).abs() < 1e-9);
        for k in 1..100u32 {
            let t = place(104.0 + f64::from(k) * 0.01, k * 10_000);
            assert!((t - (104.0 + f64::from(k) * 0.01)).abs() < 1e-9);
        }
        assert_eq!(clock.lateness(f64::NAN, 1), 0.0);
    }
}
