//! What can go wrong on the SlimeVR server: starting it ([`SlimeError`]) and the datagrams
//! it drops, counted by kind ([`SlimeErrorKind`], [`SlimeErrorCounts`]).

use super::wire::WireError;
use std::net::SocketAddr;

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum SlimeError {
    /// The UDP port could not be bound.
    #[error(
        "cannot listen for SlimeVR trackers on UDP {addr}: {source} (is the SlimeVR server or another `mocap` already running? pick another port with --udp-port)"
    )]
    Bind {
        /// The address that was tried.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The socket could not be configured or the thread not started.
    #[error("cannot start the SlimeVR server on {addr}: {source}")]
    Start {
        /// The bound address.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
}

/// Why a datagram, or a packet inside one, was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SlimeErrorKind {
    /// Shorter than the 12-byte header.
    TooShort,
    /// Longer than [`super::wire::MAX_DATAGRAM`].
    Oversized,
    /// A packet shorter than its type's fields.
    Truncated,
    /// Bundle lengths that do not add up, or a packet type not allowed in a bundle.
    BadBundle,
    /// A packet type the protocol does not define.
    UnknownType,
    /// A handshake without a MAC address.
    BadHandshake,
    /// Data from an address that never handshook (a tracker that still thinks it is
    /// connected to a server that restarted: it will search again after its timeout).
    UnknownSender,
    /// A handshake from a new tracker while the tracker table is full of live trackers.
    TooManyTrackers,
    /// A sample of a new IMU id on a tracker that already has the most sensors allowed.
    TooManySensors,
    /// A quaternion component that is NaN or infinite.
    NonFinite,
    /// A quaternion whose norm is not 1 within [`super::NORM_TOLERANCE`].
    BadNorm,
}

impl SlimeErrorKind {
    /// Every kind, in counter order.
    pub const ALL: [SlimeErrorKind; 11] = [
        Self::TooShort,
        Self::Oversized,
        Self::Truncated,
        Self::BadBundle,
        Self::UnknownType,
        Self::BadHandshake,
        Self::UnknownSender,
        Self::TooManyTrackers,
        Self::TooManySensors,
        Self::NonFinite,
        Self::BadNorm,
    ];

    /// Short snake_case name for tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::TooShort => "too_short",
            Self::Oversized => "oversized",
            Self::Truncated => "truncated",
            Self::BadBundle => "bad_bundle",
            Self::UnknownType => "unknown_type",
            Self::BadHandshake => "bad_handshake",
            Self::UnknownSender => "unknown_sender",
            Self::TooManyTrackers => "too_many_trackers",
            Self::TooManySensors => "too_many_sensors",
            Self::NonFinite => "non_finite",
            Self::BadNorm => "bad_norm",
        }
    }

    fn index(self) -> usize {
        Self::ALL.iter().position(|k| *k == self).unwrap_or(0)
    }
}

impl From<WireError> for SlimeErrorKind {
    fn from(e: WireError) -> Self {
        match e {
            WireError::TooShort => Self::TooShort,
            WireError::Oversized => Self::Oversized,
            WireError::Truncated(_) => Self::Truncated,
            WireError::BadBundle | WireError::NotInBundle(_) => Self::BadBundle,
            WireError::UnknownType(_) => Self::UnknownType,
            WireError::BadHandshake => Self::BadHandshake,
        }
    }
}

/// One counter per [`SlimeErrorKind`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SlimeErrorCounts([u64; SlimeErrorKind::ALL.len()]);

impl SlimeErrorCounts {
    /// Counts one more of `kind`.
    pub fn add(&mut self, kind: SlimeErrorKind) {
        let c = &mut self.0[kind.index()];
        *c = c.saturating_add(1);
    }

    /// How many of `kind`.
    pub fn get(&self, kind: SlimeErrorKind) -> u64 {
        self.0[kind.index()]
    }

    /// All kinds together.
    pub fn total(&self) -> u64 {
        self.0.iter().fold(0u64, |a, b| a.saturating_add(*b))
    }

    /// The kinds with a non-zero count.
    pub fn nonzero(&self) -> impl Iterator<Item = (SlimeErrorKind, u64)> + '_ {
        SlimeErrorKind::ALL
            .iter()
            .map(|k| (*k, self.get(*k)))
            .filter(|(_, n)| *n > 0)
    }
}
