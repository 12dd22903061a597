//! What can go wrong with VMC: starting a socket or encoding ([`VmcError`]) and the
//! datagrams and messages a receiver drops, counted by kind ([`VmcErrorKind`]).

use std::net::SocketAddr;

/// Why a VMC sender or receiver could not do what it was asked.
#[derive(Debug, thiserror::Error)]
pub enum VmcError {
    /// The UDP port could not be bound.
    #[error(
        "cannot listen for VMC on UDP {addr}: {source} (is another VMC receiver already using the port? pick another one)"
    )]
    Bind {
        /// The address that was tried.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The socket could not be configured or the thread not started.
    #[error("cannot start VMC on {addr}: {source}")]
    Start {
        /// The bound address.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A target is not `HOST`, `HOST:PORT` or `[IPv6]:PORT`, or does not resolve.
    #[error("VMC target `{target}`: {reason}")]
    BadTarget {
        /// The target as given.
        target: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No target to send to.
    #[error("no VMC target to send to")]
    NoTarget,
    /// OSC encoding failed (a name the OSC string rules refuse).
    #[error("cannot encode the VMC bundle: {0}")]
    Encode(String),
}

/// Why a datagram, or a message inside one, was dropped by a receiver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VmcErrorKind {
    /// Not an OSC packet (rosc could not decode it), or empty.
    Undecodable,
    /// A VMC message whose arguments are missing or of the wrong type.
    BadArguments,
    /// A position or rotation component that is NaN or infinite.
    NonFinite,
    /// A rotation whose norm is not 1 within 0.01 (an all-zero quaternion too).
    BadRotation,
}

impl VmcErrorKind {
    /// Every kind, in counter order.
    pub const ALL: [VmcErrorKind; 4] = [
        VmcErrorKind::Undecodable,
        VmcErrorKind::BadArguments,
        VmcErrorKind::NonFinite,
        VmcErrorKind::BadRotation,
    ];

    /// A short snake-case name (`bad_arguments`), as in JSON output.
    pub fn name(self) -> &'static str {
        match self {
            VmcErrorKind::Undecodable => "undecodable",
            VmcErrorKind::BadArguments => "bad_arguments",
            VmcErrorKind::NonFinite => "non_finite",
            VmcErrorKind::BadRotation => "bad_rotation",
        }
    }
}

/// Dropped datagrams and messages, per kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VmcErrorCounts {
    counts: [u64; VmcErrorKind::ALL.len()],
}

impl VmcErrorCounts {
    /// Counts one more of `kind`.
    pub fn add(&mut self, kind: VmcErrorKind) {
        let i = kind as usize;
        self.counts[i] = self.counts[i].saturating_add(1);
    }

    /// How many of `kind`.
    pub fn get(&self, kind: VmcErrorKind) -> u64 {
        self.counts[kind as usize]
    }

    /// All kinds together.
    pub fn total(&self) -> u64 {
        self.counts.iter().fold(0u64, |a, &b| a.saturating_add(b))
    }

    /// `(kind, count)` for every kind with a non-zero count.
    pub fn nonzero(&self) -> impl Iterator<Item = (VmcErrorKind, u64)> + '_ {
        VmcErrorKind::ALL
            .iter()
            .map(|&k| (k, self.get(k)))
            .filter(|&(_, n)| n > 0)
    }
}
