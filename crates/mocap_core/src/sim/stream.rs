//! A suit and its links together: each tick, every link's bytes.

use super::links::{FaultCounts, LinkEncoder, LinkFaults};
use super::suit::{SimError, SimSample, Suit, SuitMode};
use crate::protocol::Protocol;

/// A [`Suit`] whose samples are encoded per link, in one protocol, with the same fault
/// rates on every link (each link draws its own faults).
#[derive(Clone, Debug)]
pub struct SuitStream {
    suit: Suit,
    encoders: Vec<LinkEncoder>,
    frame: Vec<SimSample>,
}

impl SuitStream {
    /// Wraps `suit`; text lines carry `decimals` digits.
    pub fn new(
        suit: Suit,
        protocol: Protocol,
        decimals: u8,
        faults: LinkFaults,
    ) -> Result<Self, SimError> {
        if protocol == Protocol::Text && suit.config().mode != SuitMode::Fused {
            return Err(SimError::TextNeedsFused);
        }
        let seed = suit.config().seed;
        let encoders = (0..suit.link_count())
            .map(|l| LinkEncoder::new(protocol, decimals, faults, seed ^ (0xF417 + l as u64) << 20))
            .collect();
        Ok(SuitStream {
            suit,
            encoders,
            frame: Vec::new(),
        })
    }

    /// The suit.
    pub fn suit(&self) -> &Suit {
        &self.suit
    }

    /// Calls the actor to the calibration poses again, now ([`Suit::recall_prelude`]).
    pub fn recall_prelude(&mut self) -> bool {
        self.suit.recall_prelude()
    }

    /// How many links.
    pub fn link_count(&self) -> usize {
        self.encoders.len()
    }

    /// What each link's encoder injected so far.
    pub fn fault_counts(&self) -> Vec<FaultCounts> {
        self.encoders.iter().map(LinkEncoder::counts).collect()
    }

    /// Advances one tick, appending each link's bytes to `links[link]` (missing entries
    /// are added), and returns the tick's samples with their ground truth.
    pub fn tick(&mut self, links: &mut Vec<Vec<u8>>) -> &[SimSample] {
        links.resize_with(self.encoders.len().max(links.len()), Vec::new);
        self.frame.clear();
        self.suit.step(&mut self.frame);
        let period = self.suit.period();
        for s in &self.frame {
            let link = self.suit.sensors()[s.sensor].link;
            // Protocol and mode were checked together in `new`.
            let _ = self.encoders[link].encode(s, period, &mut links[link]);
        }
        &self.frame
    }
}
