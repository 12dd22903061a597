//! Packet numbers: which datagrams of a tracker are new, repeated or late, and how many
//! samples each of its sensors missed.
//!
//! A tracker numbers every datagram it sends (one number per bundle), +1 each, across all
//! its sensors. [`PacketWindow`] remembers the last [`WINDOW`] numbers: a number seen before
//! is a **duplicate**, an unseen number below the highest is **late** (reordered; it fills
//! the gap it left), a number above the highest leaves a gap of skipped numbers. Neither
//! duplicates nor late samples are delivered (a newer orientation is already out).
//!
//! A gap cannot say which sensor the lost datagrams carried, so each sensor estimates it
//! from its own cadence ([`SensorCadence`]): how many of the tracker's numbers usually lie
//! between two of its samples (1 when the tracker bundles all its sensors per tick, 2 for
//! two sensors sent one after the other, ...). Between two samples that span `n` numbers
//! of which `h` were never received, the sensor missed `round(n / stride) − 1` samples,
//! and never more than `h`: exact for trackers that send their sensors in a regular
//! pattern, and a datagram that carried only battery or signal data does not count.
//! Packet number 0 is the handshake's, an echoed ping's, and a freshly booted tracker's
//! first packet: it is taken without sequence accounting.

/// How many recent packet numbers a tracker's window remembers.
pub const WINDOW: u64 = 128;

/// After this many datagrams in a row from before the window, the tracker is assumed to
/// have restarted its numbering (a reboot whose handshake was lost) and the window resyncs.
const RESYNC_AFTER: u32 = 32;

/// What a datagram's packet number says about it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrival {
    /// Newer than anything before (or unnumbered): deliver it.
    New,
    /// Seen before: drop it, count it as a duplicate.
    Duplicate,
    /// Older than the newest but not seen before: drop it, count it as reordered.
    Late,
}

/// Recent packet numbers of one tracker.
#[derive(Clone, Debug, Default)]
pub struct PacketWindow {
    highest: Option<u64>,
    /// Bit i: number `highest − i` was received.
    seen: u128,
    /// Datagrams received with a new number (unique, in order or late).
    received: u64,
    /// Numbers skipped and not (yet) filled by a late datagram.
    holes: u64,
    too_old_in_a_row: u32,
}

impl PacketWindow {
    /// Classifies the datagram numbered `n` and remembers it.
    pub fn arrive(&mut self, n: u64) -> Arrival {
        if n == 0 {
            return Arrival::New;
        }
        let Some(high) = self.highest else {
            self.highest = Some(n);
            self.seen = 1;
            self.received += 1;
            return Arrival::New;
        };
        if n > high {
            let d = n - high;
            self.seen = if d >= WINDOW { 0 } else { self.seen << d };
            self.seen |= 1;
            self.highest = Some(n);
            self.holes = self.holes.saturating_add(d - 1);
            self.received += 1;
            self.too_old_in_a_row = 0;
            return Arrival::New;
        }
        let back = high - n;
        if back >= WINDOW {
            self.too_old_in_a_row += 1;
            if self.too_old_in_a_row >= RESYNC_AFTER {
                *self = PacketWindow::default();
                return self.arrive(n);
            }
            return Arrival::Late;
        }
        self.too_old_in_a_row = 0;
        let bit = 1u128 << back;
        if self.seen & bit != 0 {
            return Arrival::Duplicate;
        }
        self.seen |= bit;
        self.received += 1;
        self.holes = self.holes.saturating_sub(1);
        Arrival::Late
    }

    /// The newest number received.
    pub fn highest(&self) -> Option<u64> {
        self.highest
    }

    /// Unique datagrams received with a number.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Numbers skipped and never filled: datagrams lost on the way.
    pub fn lost(&self) -> u64 {
        self.holes
    }
}

/// One sensor's place in its tracker's numbering.
#[derive(Clone, Debug, Default)]
pub struct SensorCadence {
    /// Packet number of its last sample, and the tracker's received count then.
    last: Option<(u64, u64)>,
    /// Typical packet numbers between two of its samples.
    stride: Option<f64>,
}

impl SensorCadence {
    /// Forgets the numbering (the tracker handshook again: numbers may restart).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// A new, in-order sample at packet number `n`; `received_before` is the tracker's
    /// [`PacketWindow::received`] count before this datagram. Returns the samples missed
    /// since the previous one.
    pub fn sample(&mut self, n: u64, received_before: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let received_now = received_before + 1;
        let Some((prev_n, prev_received)) = self.last.replace((n, received_now)) else {
            return 0;
        };
        if n <= prev_n {
            // Two samples of one sensor in one bundle, or numbering restarted.
            return 0;
        }
        let span = n - prev_n;
        let between = received_before.saturating_sub(prev_received);
        let holes = (span - 1).saturating_sub(between);
        if holes == 0 {
            let s = span as f64;
            self.stride = Some(match self.stride {
                None => s,
                Some(p) => p + 0.1 * (s - p),
            });
            return 0;
        }
        match self.stride {
            Some(stride) if stride >= 1.0 => {
                let expected = ((span as f64 / stride).round() as u64).saturating_sub(1);
                expected.min(holes)
            }
            _ => holes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_tells_new_duplicate_and_late() {
        let mut w = PacketWindow::default();
        assert_eq!(w.arrive(10), Arrival::New);
        assert_eq!(w.arrive(12), Arrival::New);
        assert_eq!(w.lost(), 1);
        assert_eq!(w.arrive(12), Arrival::Duplicate);
        assert_eq!(w.arrive(11), Arrival::Late);
        assert_eq!(w.lost(), 0);
        assert_eq!(w.arrive(11), Arrival::Duplicate);
        assert_eq!(w.arrive(0), Arrival::New);
        assert_eq!(w.received(), 3);
    }

    #[test]
    fn window_resyncs_after_a_silent_restart() {
        let mut w = PacketWindow::default();
        w.arrive(100_000);
        let mut news = 0;
        for n in 1..100 {
            if w.arrive(n) == Arrival::New {
                news += 1;
            }
        }
        assert!(news > 50, "{news}");
    }

    #[test]
    fn cadence_attributes_gaps_to_the_sensor_that_lost_them() {
        // Two sensors sent alternately: a at odd numbers, b at even ones; 7 (a) is lost.
        let mut w = PacketWindow::default();
        let (mut a, mut b) = (SensorCadence::default(), SensorCadence::default());
        let (mut ma, mut mb) = (0, 0);
        for n in 1..=20u64 {
            if n == 7 {
                continue;
            }
            let before = w.received();
            assert_eq!(w.arrive(n), Arrival::New);
            if n % 2 == 1 {
                ma += a.sample(n, before);
            } else {
                mb += b.sample(n, before);
            }
        }
        assert_eq!((ma, mb), (1, 0));
    }

    #[test]
    fn a_battery_packet_between_bundles_is_no_loss() {
        let mut w = PacketWindow::default();
        let mut s = SensorCadence::default();
        let mut missed = 0;
        for n in 1..=50u64 {
            let before = w.received();
            w.arrive(n);
            if n % 10 != 0 {
                missed += s.sample(n, before); // every 10th datagram is a battery packet
            }
        }
        // Now lose two bundles.
        for n in [53u64, 54] {
            let before = w.received();
            w.arrive(n);
            missed += s.sample(n, before);
        }
        assert_eq!(missed, 2);
    }
}
