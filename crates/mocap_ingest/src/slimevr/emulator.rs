//! A simulated SlimeVR tracker: the client side of the protocol, behaving like the tracker
//! firmware, so `mocap simulate --slimevr` can stand in for real trackers.
//!
//! Until a server answers, it sends a discovery handshake every second (to the address it
//! was given, which may be a broadcast address). Once answered, it talks to whoever
//! answered: sends each IMU's sensor info every second until acknowledged, asks for the
//! server's feature flags every 500 ms (up to 15 times), answers heartbeats and echoes
//! pings, sends battery (every 10 s) and signal strength (every 2 s), and sends
//! orientations: one bundle per tick when the server reads bundles, otherwise one datagram
//! per IMU. Hearing nothing from the server for 3 s, it goes back to searching, keeping
//! its packet numbers, as the firmware does.

use super::wire::{self, Mac, TrackerPacket, to_tracker};
use std::io;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// A tracker gives up on a server it has not heard from for this long.
pub const SERVER_TIMEOUT: Duration = Duration::from_secs(3);

/// The MAC address `mocap simulate --slimevr` (and the plugin's tests) give the
/// simulated tracker of suit sensor `index`: locally administered `02:6d:6f:63:HI:LO`
/// ("moc"), one tracker per sensor, IMU id 0.
pub fn simulated_mac(index: usize) -> Mac {
    Mac([0x02, 0x6d, 0x6f, 0x63, (index >> 8) as u8, index as u8])
}

/// One simulated tracker with one or more IMUs.
pub struct EmulatedTracker {
    socket: UdpSocket,
    target: SocketAddr,
    server: Option<SocketAddr>,
    mac: Mac,
    imus: Vec<u8>,
    acked: Vec<bool>,
    number: u64,
    last_discovery: Option<Instant>,
    last_heard: Instant,
    last_info: Option<Instant>,
    bundles: Option<bool>,
    flag_requests: u32,
    last_flags: Option<Instant>,
    last_battery: Option<Instant>,
    last_signal: Option<Instant>,
    out: Vec<u8>,
    sent: u64,
    connects: u64,
    vibrations: u64,
}

impl EmulatedTracker {
    /// A tracker with MAC `mac` and IMU ids `imus` that looks for a server at `server`.
    pub fn new(mac: Mac, imus: &[u8], server: SocketAddr) -> io::Result<Self> {
        let bind = if server.is_ipv4() {
            SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0))
        } else {
            SocketAddr::from((std::net::Ipv6Addr::UNSPECIFIED, 0))
        };
        let socket = UdpSocket::bind(bind)?;
        socket.set_nonblocking(true)?;
        let _ = socket.set_broadcast(true);
        Ok(EmulatedTracker {
            socket,
            target: server,
            server: None,
            mac,
            imus: imus.to_vec(),
            acked: vec![false; imus.len()],
            number: 0,
            last_discovery: None,
            last_heard: Instant::now(),
            last_info: None,
            bundles: None,
            flag_requests: 0,
            last_flags: None,
            last_battery: None,
            last_signal: None,
            out: Vec::with_capacity(256),
            sent: 0,
            connects: 0,
            vibrations: 0,
        })
    }

    /// Its MAC address.
    pub fn mac(&self) -> Mac {
        self.mac
    }

    /// `true` once a server answered the handshake (and has not timed out since).
    pub fn is_connected(&self) -> bool {
        self.server.is_some()
    }

    /// Orientation datagrams sent so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Vibrate packets received from the server so far (the server's call for the
    /// calibration poses).
    pub fn vibrations(&self) -> u64 {
        self.vibrations
    }

    /// How many times a server answered its handshake.
    pub fn connects(&self) -> u64 {
        self.connects
    }

    fn next_number(&mut self) -> u64 {
        let n = self.number;
        self.number += 1;
        n
    }

    fn send(&mut self, to: SocketAddr) -> io::Result<()> {
        let r = self.socket.send_to(&self.out, to);
        self.out.clear();
        match r {
            Ok(_) => Ok(()),
            // A full buffer or no one listening (ICMP): the datagram is lost, as on Wi-Fi.
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::ConnectionRefused
                ) =>
            {
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    fn packet(&mut self, p: TrackerPacket, to: SocketAddr) -> io::Result<()> {
        let n = self.next_number();
        p.encode(n, &mut self.out);
        self.send(to)
    }

    /// Reads what the server sent and does the protocol's periodic work. Call it often
    /// (every tick).
    pub fn poll(&mut self, now: Instant) -> io::Result<()> {
        let mut buf = [0u8; 256];
        loop {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(x) => x,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::ConnectionRefused
                    ) =>
                {
                    break;
                }
                Err(e) => return Err(e),
            };
            self.receive(&buf[..n], from, now)?;
        }
        let Some(server) = self.server else {
            if self
                .last_discovery
                .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1))
            {
                self.last_discovery = Some(now);
                let mac = self.mac;
                TrackerPacket::Handshake {
                    board: 0,
                    imu: 0,
                    mcu: 0,
                    firmware: concat!("bevy_mocap-sim ", env!("CARGO_PKG_VERSION")),
                    mac,
                }
                .encode(0, &mut self.out);
                let target = self.target;
                self.send(target)?;
            }
            return Ok(());
        };
        if now.saturating_duration_since(self.last_heard) >= SERVER_TIMEOUT {
            self.server = None;
            self.acked.iter_mut().for_each(|a| *a = false);
            return Ok(());
        }
        if self.acked.iter().any(|a| !a)
            && self
                .last_info
                .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1))
        {
            self.last_info = Some(now);
            for i in 0..self.imus.len() {
                if !self.acked[i] {
                    let sensor = self.imus[i];
                    self.packet(
                        TrackerPacket::SensorInfo {
                            sensor,
                            status: 1,
                            imu_type: 0,
                        },
                        server,
                    )?;
                }
            }
        }
        if self.bundles.is_none()
            && self.flag_requests < 15
            && self
                .last_flags
                .is_none_or(|t| now.duration_since(t) >= Duration::from_millis(500))
        {
            self.last_flags = Some(now);
            self.flag_requests += 1;
            self.packet(TrackerPacket::FeatureFlags, server)?;
        }
        if self
            .last_signal
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(2))
        {
            self.last_signal = Some(now);
            self.packet(TrackerPacket::Signal(-50), server)?;
        }
        if self
            .last_battery
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(10))
        {
            self.last_battery = Some(now);
            self.packet(
                TrackerPacket::Battery {
                    voltage: 4.0,
                    level: 0.85,
                },
                server,
            )?;
        }
        Ok(())
    }

    fn receive(&mut self, d: &[u8], from: SocketAddr, now: Instant) -> io::Result<()> {
        if self.server.is_none() {
            if d.len() >= 13
                && d[0] == to_tracker::HANDSHAKE as u8
                && &d[1..13] == wire::HANDSHAKE_GREETING
            {
                self.server = Some(from);
                self.last_heard = now;
                self.bundles = None;
                self.flag_requests = 0;
                self.last_flags = None;
                self.last_info = None;
                self.connects += 1;
            }
            return Ok(());
        }
        if Some(from) != self.server || d.len() < 4 {
            return Ok(());
        }
        self.last_heard = now;
        match u32::from_be_bytes([d[0], d[1], d[2], d[3]]) {
            to_tracker::HEARTBEAT => self.packet(TrackerPacket::Heartbeat, from)?,
            to_tracker::VIBRATE => self.vibrations += 1,
            to_tracker::PING => {
                // Echo the datagram as it came.
                self.out.extend_from_slice(d);
                self.send(from)?;
            }
            to_tracker::SENSOR_INFO if d.len() >= 6 => {
                if let Some(i) = self.imus.iter().position(|s| *s == d[4]) {
                    self.acked[i] = true;
                }
            }
            to_tracker::FEATURE_FLAGS if d.len() >= 13 => {
                self.bundles = Some(d[12] & (wire::FEATURE_BUNDLES as u8) != 0);
            }
            _ => {}
        }
        Ok(())
    }

    /// Loses one tick's orientations of `count` IMUs on the way, as Wi-Fi does: their
    /// packet numbers are used up but nothing arrives. Nothing happens while not connected.
    pub fn lose_rotations(&mut self, count: usize) {
        if self.server.is_none() || count == 0 {
            return;
        }
        self.number += if self.bundles == Some(true) {
            1
        } else {
            count as u64
        };
    }

    /// Sends one tick's orientations, `(imu id, [x, y, z, w])`: one bundle when the server
    /// reads bundles, else one datagram each. Nothing is sent while not connected.
    pub fn send_rotations(&mut self, rotations: &[(u8, [f32; 4])]) -> io::Result<()> {
        let Some(server) = self.server else {
            return Ok(());
        };
        if rotations.is_empty() {
            return Ok(());
        }
        if self.bundles == Some(true) {
            let packets: Vec<TrackerPacket> = rotations
                .iter()
                .map(|&(sensor, xyzw)| TrackerPacket::Rotation { sensor, xyzw })
                .collect();
            let n = self.next_number();
            wire::encode_bundle(n, &packets, &mut self.out);
            self.sent += 1;
            return self.send(server);
        }
        for &(sensor, xyzw) in rotations {
            self.sent += 1;
            self.packet(TrackerPacket::Rotation { sensor, xyzw }, server)?;
        }
        Ok(())
    }
}
