//! The simulated suit as a host receives it: every tick's bytes on every link go through
//! the same streaming decoder and plausibility gates a serial link thread runs
//! ([`GatedDecoder`]), so a consumer of the simulated suit sees what it would see from
//! real links: decoded samples and the lines the gates or the decoder refused.
//!
//! The one place the plugin's in-process suit, `mocap record --simulate` and `mocap
//! simulate --vmc` turn a [`SuitStream`] into readings.

use super::links::LinkFaults;
use super::stream::SuitStream;
use super::suit::{SimError, Suit};
use crate::protocol::{DecodeError, GateSettings, GatedDecoder, Protocol};
use crate::sample::DecodedSample;

/// A [`SuitStream`] with a decoder and gates per link.
#[derive(Debug)]
pub struct ReceivedSuit {
    stream: SuitStream,
    decoders: Vec<GatedDecoder>,
    bytes: Vec<Vec<u8>>,
}

impl ReceivedSuit {
    /// `suit` sending in `protocol` (text lines with `decimals` digits) with `faults` on
    /// every link, received through gates with `gates`.
    pub fn new(
        suit: Suit,
        protocol: Protocol,
        decimals: u8,
        faults: LinkFaults,
        gates: GateSettings,
    ) -> Result<Self, SimError> {
        let stream = SuitStream::new(suit, protocol, decimals, faults)?;
        let decoders = (0..stream.link_count())
            .map(|_| GatedDecoder::new(protocol, gates))
            .collect();
        Ok(ReceivedSuit {
            stream,
            decoders,
            bytes: Vec::new(),
        })
    }

    /// The stream (its suit, links and injected faults).
    pub fn stream(&self) -> &SuitStream {
        &self.stream
    }

    /// The suit.
    pub fn suit(&self) -> &Suit {
        self.stream.suit()
    }

    /// Calls the actor to the calibration poses again, now ([`Suit::recall_prelude`]).
    pub fn recall_prelude(&mut self) -> bool {
        self.stream.recall_prelude()
    }

    /// Advances one tick: `sink(link, result)` gets every sample decoded and accepted on
    /// each link, or why a line was refused, link by link in arrival order. Returns the
    /// tick's time (seconds on the suit's clock), which is also the samples' arrival time.
    pub fn tick(&mut self, mut sink: impl FnMut(u16, Result<DecodedSample, DecodeError>)) -> f64 {
        let t = self.stream.suit().time();
        self.bytes.iter_mut().for_each(Vec::clear);
        self.stream.tick(&mut self.bytes);
        for (l, bytes) in self.bytes.iter().enumerate() {
            if let Some(decoder) = self.decoders.get_mut(l) {
                decoder.feed(bytes, t, |r| sink(l as u16, r));
            }
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{SuitConfig, load_clip};

    #[test]
    fn every_sensor_arrives_decoded_on_its_link() {
        let (skeleton, clip) = load_clip(
            &std::fs::read(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../assets/clips/cmu_131_01.bvh"
            ))
            .unwrap(),
            1.75,
        )
        .unwrap();
        let suit = Suit::new(SuitConfig::default(), skeleton, clip).unwrap();
        let sensors = suit.sensors().len();
        let links = suit.link_count();
        let mut received = ReceivedSuit::new(
            suit,
            Protocol::Text,
            2,
            LinkFaults::default(),
            GateSettings::default(),
        )
        .unwrap();
        let mut seen = std::collections::HashSet::new();
        let mut errors = 0;
        let mut last = -1.0;
        for _ in 0..200 {
            let t = received.tick(|link, r| match r {
                Ok(s) => {
                    assert!((link as usize) < links);
                    seen.insert((link, s.sensor));
                }
                Err(_) => errors += 1,
            });
            assert!(t > last, "tick times increase");
            last = t;
        }
        assert_eq!(seen.len(), sensors, "every sensor decoded once confirmed");
        assert_eq!(errors, 0, "a fault-free stream decodes cleanly");
    }
}
