//! VMC out: one UDP socket sending each frame's bundle to every target.

use super::error::VmcError;
use super::message::{VmcStatus, performer_bundle, status_bundle};
use mocap_core::skeleton::{Pose, Skeleton};
use rosc::OscPacket;
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr, ToSocketAddrs, UdpSocket};

/// Reads a target: `HOST:PORT`, `[IPv6]:PORT`, or a bare `HOST` / IPv6 address, which
/// gets [`super::DEFAULT_PORT`]. Names are resolved; the first address is used.
pub fn parse_target(target: &str) -> Result<SocketAddr, VmcError> {
    let bad = |reason: String| VmcError::BadTarget {
        target: target.to_owned(),
        reason,
    };
    if let Ok(a) = target.parse::<SocketAddr>() {
        return Ok(a);
    }
    if let Ok(ip) = target.parse::<std::net::IpAddr>() {
        return Ok(SocketAddr::new(ip, super::DEFAULT_PORT));
    }
    let with_port = if target.contains(':') {
        target.to_owned()
    } else {
        format!("{target}:{}", super::DEFAULT_PORT)
    };
    with_port
        .to_socket_addrs()
        .map_err(|e| bad(e.to_string()))?
        .next()
        .ok_or_else(|| bad("the name has no address".into()))
}

/// Sends VMC bundles to a fixed list of targets. Send failures (a target whose port is
/// closed answers with ICMP, reported on a later send) are counted, not fatal.
pub struct VmcSender {
    socket: UdpSocket,
    targets: Vec<SocketAddr>,
    sent: u64,
    failed: u64,
    buf: Vec<u8>,
}

impl VmcSender {
    /// A sender on an ephemeral port to `targets` (at least one; IPv4 and IPv6 targets
    /// need a sender each).
    pub fn new(targets: Vec<SocketAddr>) -> Result<VmcSender, VmcError> {
        let first = *targets.first().ok_or(VmcError::NoTarget)?;
        let bind = if first.is_ipv4() {
            SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0))
        } else {
            SocketAddr::from((Ipv6Addr::UNSPECIFIED, 0))
        };
        if let Some(other) = targets.iter().find(|t| t.is_ipv4() != first.is_ipv4()) {
            return Err(VmcError::BadTarget {
                target: other.to_string(),
                reason: "mixes IPv4 and IPv6 targets in one sender".into(),
            });
        }
        let socket =
            UdpSocket::bind(bind).map_err(|source| VmcError::Bind { addr: bind, source })?;
        // Broadcast targets (a LAN's x.x.x.255) are allowed.
        let _ = socket.set_broadcast(true);
        Ok(VmcSender {
            socket,
            targets,
            sent: 0,
            failed: 0,
            buf: Vec::with_capacity(4096),
        })
    }

    /// The targets.
    pub fn targets(&self) -> &[SocketAddr] {
        &self.targets
    }

    /// Datagrams sent (one per target per frame).
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Sends that failed.
    pub fn failed(&self) -> u64 {
        self.failed
    }

    /// Sends one frame of `pose` on `skeleton` (see [`performer_bundle`]), `time` seconds.
    pub fn send_pose(
        &mut self,
        skeleton: &Skeleton,
        pose: &Pose,
        time: f64,
        status: VmcStatus,
    ) -> Result<(), VmcError> {
        self.send(&performer_bundle(skeleton, pose, time, status))
    }

    /// Sends `/VMC/Ext/OK` and `/VMC/Ext/T` only (no pose yet).
    pub fn send_status(&mut self, time: f64, status: VmcStatus) -> Result<(), VmcError> {
        self.send(&status_bundle(time, status))
    }

    /// Encodes `packet` once and sends it to every target.
    pub fn send(&mut self, packet: &OscPacket) -> Result<(), VmcError> {
        self.buf.clear();
        rosc::encoder::encode_into(packet, &mut self.buf)
            .map_err(|e| VmcError::Encode(e.to_string()))?;
        for t in &self.targets {
            match self.socket.send_to(&self.buf, t) {
                Ok(_) => self.sent += 1,
                Err(_) => self.failed += 1,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_get_the_default_port() {
        assert_eq!(
            parse_target("127.0.0.1").unwrap(),
            "127.0.0.1:39539".parse().unwrap()
        );
        assert_eq!(
            parse_target("127.0.0.1:9000").unwrap(),
            "127.0.0.1:9000".parse().unwrap()
        );
        assert_eq!(parse_target("::1").unwrap(), "[::1]:39539".parse().unwrap());
        assert_eq!(
            parse_target("localhost").unwrap().port(),
            crate::vmc::DEFAULT_PORT
        );
        assert!(parse_target("no such host.invalid:1").is_err());
        assert!(parse_target("127.0.0.1:99999").is_err());
    }
}
