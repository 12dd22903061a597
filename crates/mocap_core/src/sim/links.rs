//! Link faults and encoding: turns a suit's samples into the bytes each link carries.
//!
//! Faults are applied per sample, independently per link, from the link's own random
//! stream: a **drop** loses the sample (its sequence number is still used, so the binary
//! protocol shows the gap); a **corruption** flips one random bit of the sample's bytes; a
//! **burst** inserts 4–40 random bytes before it; an **outage** silences the link for
//! [`LinkFaults::outage_duration`] seconds. [`FaultCounts`] says what was injected, so
//! tests can compare it with what the ingest's error counters saw.

use super::rng::SimRng;
use super::suit::{SimError, SimSample};
use crate::protocol::{Protocol, binary, text};
use crate::sample::Payload;

/// Fault rates of one link. `Default` is a clean link.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct LinkFaults {
    /// Probability that a sample is lost.
    pub drop_probability: f64,
    /// Probability that one bit of a sample's bytes is flipped.
    pub corrupt_probability: f64,
    /// Probability that a burst of garbage precedes a sample.
    pub burst_probability: f64,
    /// Probability per second that an outage starts.
    pub outage_per_second: f64,
    /// Length of an outage, seconds.
    pub outage_duration: f64,
}

/// What a link's encoder injected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct FaultCounts {
    /// Samples encoded and sent intact.
    pub sent: u64,
    /// Samples dropped.
    pub dropped: u64,
    /// Samples sent with a flipped bit.
    pub corrupted: u64,
    /// Garbage bursts inserted.
    pub bursts: u64,
    /// Samples lost to outages.
    pub outage_lost: u64,
}

/// Encodes one link's samples in a protocol, injecting faults.
#[derive(Clone, Debug)]
pub struct LinkEncoder {
    protocol: Protocol,
    decimals: u8,
    faults: LinkFaults,
    rng: SimRng,
    outage_until: f64,
    counts: FaultCounts,
    scratch: Vec<u8>,
}

impl LinkEncoder {
    /// An encoder for one link. Text lines carry `decimals` digits (the thesis used 2).
    pub fn new(protocol: Protocol, decimals: u8, faults: LinkFaults, seed: u64) -> Self {
        LinkEncoder {
            protocol,
            decimals,
            faults,
            rng: SimRng::new(seed),
            outage_until: f64::NEG_INFINITY,
            counts: FaultCounts::default(),
            scratch: Vec::new(),
        }
    }

    /// What was injected so far.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }

    /// Checks that the protocol can carry `sample`.
    pub fn check(&self, sample: &SimSample) -> Result<(), SimError> {
        match (self.protocol, sample.sample.payload) {
            (Protocol::Text, Payload::Raw(_) | Payload::Status(_)) => Err(SimError::TextNeedsFused),
            _ => Ok(()),
        }
    }

    /// Appends `sample`'s bytes (with faults) to `out`. `period` is the sample period, used
    /// to turn the per-second outage rate into a per-sample chance.
    pub fn encode(
        &mut self,
        sample: &SimSample,
        period: f64,
        out: &mut Vec<u8>,
    ) -> Result<(), SimError> {
        self.check(sample)?;
        let f = self.faults;
        if sample.time < self.outage_until {
            self.counts.outage_lost += 1;
            return Ok(());
        }
        if self.rng.chance(f.outage_per_second * period) {
            self.outage_until = sample.time + f.outage_duration;
            self.counts.outage_lost += 1;
            return Ok(());
        }
        if self.rng.chance(f.drop_probability) {
            self.counts.dropped += 1;
            return Ok(());
        }
        if self.rng.chance(f.burst_probability) {
            self.counts.bursts += 1;
            let n = 4 + (self.rng.unit() * 37.0) as usize;
            out.extend((0..n).map(|_| self.rng.next_u64() as u8));
        }
        self.scratch.clear();
        match sample.sample.payload {
            Payload::Orientation(q) if self.protocol == Protocol::Text => {
                text::encode_line(sample.sample.sensor, q, self.decimals, &mut self.scratch)
            }
            _ => binary::encode_frame(&sample.sample, &mut self.scratch),
        }
        if self.rng.chance(f.corrupt_probability) {
            self.counts.corrupted += 1;
            let i = (self.rng.unit() * self.scratch.len() as f64) as usize;
            let bit = (self.rng.unit() * 8.0) as u32;
            if let Some(b) = self.scratch.get_mut(i) {
                *b ^= 1 << bit.min(7);
            }
        } else {
            self.counts.sent += 1;
        }
        out.extend_from_slice(&self.scratch);
        Ok(())
    }
}

/// When a link's samples reach the host: a Bluetooth serial module sends what its UART
/// gave it in radio packets when the link's schedule lets it, so each sample arrives late
/// by a varying amount, and never before the one sent before it on the same link (a
/// serial stream keeps its order: a sample whose delay would bring it in earlier arrives
/// with it, in one packet). Delays are uniform in `[0, max_delay]` seconds, from the
/// link's own random stream. The host cannot see the delay itself; only a sensor clock
/// carried on the wire (binary protocol) tells it when a sample was taken.
#[derive(Clone, Debug)]
pub struct LinkDelivery {
    max_delay: f64,
    rng: SimRng,
    last: f64,
}

impl LinkDelivery {
    /// A link whose samples arrive up to `max_delay` seconds late (0: on time).
    pub fn new(max_delay: f64, seed: u64) -> Self {
        LinkDelivery {
            max_delay: if max_delay.is_finite() {
                max_delay.max(0.0)
            } else {
                0.0
            },
            rng: SimRng::new(seed),
            last: f64::NEG_INFINITY,
        }
    }

    /// When a sample sent at `t` seconds arrives.
    pub fn arrival(&mut self, t: f64) -> f64 {
        let at = (t + self.max_delay * self.rng.unit()).max(self.last);
        self.last = at;
        at
    }
}

/// What several links carry, each item held until its link delivers it
/// ([`LinkDelivery`], one per link, link `l` drawing from `seed ^ l`): the simulated
/// suit's late links, for the bytes of `mocap simulate --pty` and the samples of
/// `mocap record --simulate` alike.
#[derive(Clone, Debug)]
pub struct LateLinks<T> {
    links: Vec<LinkDelivery>,
    queued: Vec<std::collections::VecDeque<(f64, T)>>,
}

impl<T> LateLinks<T> {
    /// `links` links delivering up to `max_delay` seconds late (0: on time).
    pub fn new(links: usize, max_delay: f64, seed: u64) -> Self {
        LateLinks {
            links: (0..links)
                .map(|l| LinkDelivery::new(max_delay, seed ^ l as u64))
                .collect(),
            queued: (0..links).map(|_| Default::default()).collect(),
        }
    }

    /// Whether every link delivers on time (items need not wait at all).
    pub fn is_on_time(&self) -> bool {
        self.links.iter().all(|d| d.max_delay == 0.0)
    }

    /// `item` sent on `link` at `t` seconds (a link that does not exist takes nothing).
    pub fn send(&mut self, link: usize, t: f64, item: T) {
        if let (Some(d), Some(q)) = (self.links.get_mut(link), self.queued.get_mut(link)) {
            q.push_back((d.arrival(t), item));
        }
    }

    /// Drops what `link` still holds.
    pub fn forget(&mut self, link: usize) {
        if let Some(q) = self.queued.get_mut(link) {
            q.clear();
        }
    }

    /// The earliest arrival still waiting.
    pub fn next_arrival(&self) -> Option<f64> {
        self.queued
            .iter()
            .filter_map(|q| q.front().map(|&(at, _)| at))
            .reduce(f64::min)
    }

    /// Hands `take` every item that has arrived by `now` (link, arrival, item), each
    /// link's in order.
    pub fn deliver(&mut self, now: f64, mut take: impl FnMut(usize, f64, T)) {
        for (l, q) in self.queued.iter_mut().enumerate() {
            while let Some((at, item)) = q.pop_front_if(|(at, _)| *at <= now) {
                take(l, at, item);
            }
        }
    }
}

#[cfg(test)]
mod delivery_tests {
    use super::{LateLinks, LinkDelivery};

    #[test]
    fn late_links_hold_each_item_until_its_arrival_in_order() {
        let mut late = LateLinks::new(2, 0.025, 9);
        assert!(!late.is_on_time() && LateLinks::<u8>::new(2, 0.0, 9).is_on_time());
        for k in 0..100u32 {
            late.send((k % 2) as usize, f64::from(k) * 0.005, k);
        }
        late.send(5, 0.0, 999);
        let mut got = Vec::new();
        let mut now = 0.0;
        while let Some(next) = late.next_arrival() {
            assert!(next >= now - 1e-12);
            now = next;
            late.deliver(now, |l, at, k| got.push((l, at, k)));
        }
        assert_eq!(got.len(), 100, "the missing link took nothing");
        for l in 0..2 {
            let own: Vec<_> = got.iter().filter(|g| g.0 == l).collect();
            assert!(own.windows(2).all(|w| w[0].2 < w[1].2 && w[0].1 <= w[1].1));
            assert!(own.iter().all(|&&(_, at, k)| at >= f64::from(k) * 0.005));
        }
        late.send(0, 1.0, 1);
        late.forget(0);
        assert_eq!(late.next_arrival(), None);
    }

    #[test]
    fn samples_arrive_late_within_the_limit_and_in_order() {
        let mut d = LinkDelivery::new(0.025, 3);
        let mut last = f64::NEG_INFINITY;
        let mut bunched = 0;
        for k in 0..1000 {
            let t = f64::from(k) * 0.01;
            let a = d.arrival(t);
            assert!(a >= t && a >= last, "{a} for {t} after {last}");
            // Late only by the limit, or held behind the sample before it.
            assert!(a <= t + 0.025 || a == last);
            bunched += usize::from(a == last);
            last = a;
        }
        assert!(
            bunched > 50,
            "{bunched} samples arrived with the one before"
        );
        let mut on_time = LinkDelivery::new(0.0, 3);
        assert_eq!(on_time.arrival(1.5), 1.5);
    }
}
