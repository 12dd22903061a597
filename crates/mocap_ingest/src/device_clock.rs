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
//! negative, so the smallest `arrival − device time` over a recent window (10 s) is the
//! offset with the link's fastest delivery in it; each sample is placed at its device time
//! plus that offset. The window follows the two clocks' drift (crystals differ by up to
//! about 100 ppm: 1 ms per 10 s) and a sample's time never runs back. A device clock
//! that jumps (the sensor restarted) starts a new window. What is left is the link's
//! fastest delivery itself, the same for every sample of that link; samples of the text
//! protocol carry no clock and keep their arrival time.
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

use std::collections::VecDeque;

/// How far back the fastest delivery is looked for, seconds of the sensor's clock.
pub const WINDOW: f64 = 10.0;
/// An `arrival − device time` this far from the window's smallest means the device
/// clock jumped (the sensor restarted), seconds: a new window starts.
pub const MAX_STEP: f64 = 1.0;

/// One sensor's clock, mapped onto the host's (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct DeviceClock {
    /// The last raw device time and the unwrapped device time it stands for, µs.
    last_raw: Option<(u32, u64)>,
    /// (device time, arrival − device time), seconds, with increasing offsets: the
    /// window's smallest offset first.
    lows: VecDeque<(f64, f64)>,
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
        if self
            .lows
            .front()
            .is_some_and(|&(_, low)| (offset - low).abs() > MAX_STEP)
        {
            self.lows.clear();
        }
        while self.lows.back().is_some_and(|&(_, low)| low >= offset) {
            self.lows.pop_back();
        }
        self.lows.push_back((device, offset));
        while self.lows.front().is_some_and(|&(d, _)| d < device - WINDOW) {
            self.lows.pop_front();
        }
        let low = self.lows.front().map_or(offset, |&(_, low)| low);
        let time = (device + low).max(self.last_time).min(arrival);
        self.last_time = time;
        arrival - time
    }
}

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

    #[test]
    fn jittered_bursty_arrivals_are_placed_when_the_samples_were_taken() {
        // 100 Hz for 60 s on a sensor clock 80 ppm fast that starts 3 s before it wraps;
        // each sample arrives 4 ms plus up to 25 ms late, in packets: a sample whose
        // delivery would come before the previous one's waits for it.
        let mut clock = DeviceClock::new();
        let mut seed = 7;
        let start_us = u32::MAX - 3_000_000;
        let mut last_arrival = f64::NEG_INFINITY;
        let (mut worst, mut worst_raw) = (0.0f64, 0.0f64);
        for k in 0..6000u32 {
            let taken = f64::from(k) * 0.01;
            let device_us = start_us.wrapping_add((f64::from(k) * 10_000.0 * (1.0 + 80e-6)) as u32);
            let arrival = (taken + 0.004 + 0.025 * uniform(&mut seed)).max(last_arrival);
            last_arrival = arrival;
            let placed = arrival - clock.lateness(arrival, device_us);
            if taken >= 1.0 {
                worst = worst.max((placed - (taken + 0.004)).abs());
                worst_raw = worst_raw.max((arrival - (taken + 0.004)).abs());
            }
        }
        assert!(worst_raw > 0.02, "{worst_raw}");
        assert!(
            worst < 0.0015,
            "placed {worst} s off (arrivals: {worst_raw} s)"
        );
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
