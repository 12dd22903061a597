//! Putting received VMC frames on one monotonic clock ([`Timeline`]).
//!
//! A sender that sends `/VMC/Ext/T` is timed by it: its frames keep the spacing the sender
//! gave them, whatever the network and a loaded machine do to arrival times. The sender's
//! clock is anchored to the host clock at the first frame (and again whenever it restarts:
//! jumps back by more than [`LATE_WINDOW`] or forward by more than [`MAX_GAP`]); frames
//! without a time are placed by their arrival. The result never decreases. `/VMC/Ext/T`
//! is an OSC float (f32): after a day of sender uptime its resolution is 8 ms, so long
//! sessions of a sender that counts from its start lose timing precision, not order.

use std::time::Instant;

/// A sender time this much older than the newest is a late (reordered) datagram, not a
/// restart, seconds.
pub const LATE_WINDOW: f64 = 1.0;
/// A sender time this much newer than the newest is a restart (or a paused sender),
/// seconds: the clock is anchored again.
pub const MAX_GAP: f64 = 2.0;

/// Maps (arrival, sender time) to seconds since an epoch, monotonic.
#[derive(Clone, Debug)]
pub struct Timeline {
    epoch: Instant,
    offset: Option<f64>,
    last_sender: f64,
    last_out: f64,
    last_host: f64,
}

impl Timeline {
    /// Times are seconds since `epoch`.
    pub fn new(epoch: Instant) -> Self {
        Timeline {
            epoch,
            offset: None,
            last_sender: f64::NEG_INFINITY,
            last_out: f64::NEG_INFINITY,
            last_host: 0.0,
        }
    }

    /// The time of a frame received at `host_time` carrying `sender_time`; `None` for a
    /// late datagram (older than the newest frame: a newer state is already out).
    pub fn time(&mut self, host_time: Instant, sender_time: Option<f64>) -> Option<f64> {
        let host = host_time
            .saturating_duration_since(self.epoch)
            .as_secs_f64();
        let out = match (sender_time.filter(|s| s.is_finite()), self.offset) {
            (Some(s), Some(offset)) if s <= self.last_sender + MAX_GAP => {
                if s < self.last_sender {
                    if self.last_sender - s <= LATE_WINDOW {
                        return None;
                    }
                    self.anchor(s, host)
                } else {
                    self.last_sender = s;
                    s + offset
                }
            }
            (Some(s), _) => self.anchor(s, host),
            (None, Some(_)) => self.last_out + (host - self.last_host).max(0.0),
            (None, None) => host,
        };
        let out = out.max(self.last_out);
        self.last_out = out;
        self.last_host = host;
        Some(out)
    }

    fn anchor(&mut self, sender: f64, host: f64) -> f64 {
        let at = host.max(self.last_out);
        self.offset = Some(at - sender);
        self.last_sender = sender;
        at
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn sender_time_sets_the_spacing_and_restarts_reanchor() {
        let epoch = Instant::now();
        let at = |s: f64| epoch + Duration::from_secs_f64(s);
        let mut t = Timeline::new(epoch);
        // Anchored at the first arrival; then the sender's spacing, whatever the arrivals.
        assert_eq!(t.time(at(5.0), Some(100.0)), Some(5.0));
        let second = t.time(at(5.5), Some(100.01)).unwrap();
        assert!((second - 5.01).abs() < 1e-9, "{second}");
        // A late datagram is refused.
        assert_eq!(t.time(at(5.6), Some(100.005)), None);
        // The sender restarted (time back to 0): anchored again, never earlier.
        let r = t.time(at(6.0), Some(0.0)).unwrap();
        assert!((r - 6.0).abs() < 1e-9);
        // No sender time: arrivals.
        let mut h = Timeline::new(epoch);
        assert_eq!(h.time(at(1.0), None), Some(1.0));
        assert_eq!(h.time(at(0.5), None), Some(1.0), "never backwards");
    }
}
