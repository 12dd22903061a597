//! A SlimeVR tracker written for the tests from the format in docs/PROTOCOL.md ("SlimeVR
//! trackers (UDP)"), independent of `mocap_ingest::slimevr::wire`: every byte is laid
//! out here by hand, so a mistake in the server's decoder cannot cancel out with the same
//! mistake in an encoder it shares.
#![allow(dead_code)]

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// Packet types (tracker → server).
pub const HEARTBEAT: u32 = 0;
pub const HANDSHAKE: u32 = 3;
pub const ACCEL: u32 = 4;
pub const PING: u32 = 10;
pub const BATTERY: u32 = 12;
pub const SENSOR_INFO: u32 = 15;
pub const ROTATION_DATA: u32 = 17;
pub const SIGNAL: u32 = 19;
pub const FEATURE_FLAGS: u32 = 22;
pub const BUNDLE: u32 = 100;
/// Server → tracker: vibrate, the server's call for the calibration poses.
pub const VIBRATE: u32 = 2;

pub struct Tracker {
    pub sock: UdpSocket,
    pub server: SocketAddr,
    pub mac: [u8; 6],
    /// Next packet number.
    pub number: u64,
    pub bundles: bool,
    /// Vibrate packets received (12 bytes: type 2, packet number), by [`Tracker::answer`].
    pub vibrations: u64,
}

pub fn mac_string(mac: [u8; 6]) -> String {
    mac.iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(":")
}

/// `type` and `number` as the 12-byte big-endian header.
pub fn header(kind: u32, number: u64) -> Vec<u8> {
    let mut v = kind.to_be_bytes().to_vec();
    v.extend_from_slice(&number.to_be_bytes());
    v
}

/// Fields of a rotation data packet: sensor, data type 1, x, y, z, w (BE f32), accuracy 0.
pub fn rotation_fields(imu: u8, xyzw: [f32; 4]) -> Vec<u8> {
    let mut v = vec![imu, 1];
    for f in xyzw {
        v.extend_from_slice(&f.to_bits().to_be_bytes());
    }
    v.push(0);
    v
}

/// A bundle: header, then per packet a u16 length and (type u32, fields).
pub fn bundle(number: u64, packets: &[(u32, Vec<u8>)]) -> Vec<u8> {
    let mut v = header(BUNDLE, number);
    for (kind, fields) in packets {
        let len = (4 + fields.len()) as u16;
        v.extend_from_slice(&len.to_be_bytes());
        v.extend_from_slice(&kind.to_be_bytes());
        v.extend_from_slice(fields);
    }
    v
}

pub fn handshake_datagram(mac: [u8; 6]) -> Vec<u8> {
    let mut v = header(HANDSHAKE, 0);
    for word in [4u32, 10, 2, 0, 0, 0, 22] {
        // board, IMU, MCU, three unused words, protocol version
        v.extend_from_slice(&word.to_be_bytes());
    }
    let fw = b"test-fw 1.0";
    v.push(fw.len() as u8);
    v.extend_from_slice(fw);
    v.extend_from_slice(&mac);
    v.push(0); // tracker type
    for s in [&b"vendor"[..], b"", b"product", b"", b""] {
        v.push(s.len() as u8);
        v.extend_from_slice(s);
    }
    v
}

impl Tracker {
    pub fn new(server: SocketAddr, mac: [u8; 6]) -> Tracker {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("bind a tracker socket");
        sock.set_read_timeout(Some(Duration::from_millis(50)))
            .expect("timeout");
        Tracker {
            sock,
            server,
            mac,
            number: 1,
            bundles: false,
            vibrations: 0,
        }
    }

    pub fn send(&self, datagram: &[u8]) {
        self.sock.send_to(datagram, self.server).expect("send");
    }

    fn recv(&self) -> Option<Vec<u8>> {
        let mut buf = [0u8; 256];
        match self.sock.recv_from(&mut buf) {
            Ok((n, _)) => Some(buf[..n].to_vec()),
            Err(_) => None,
        }
    }

    /// Sends the handshake (every 500 ms) until the server answers with `3` + greeting.
    pub fn connect(&mut self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        let mut last_sent: Option<Instant> = None;
        while Instant::now() < end {
            if last_sent.is_none_or(|t| t.elapsed() >= Duration::from_millis(500)) {
                self.send(&handshake_datagram(self.mac));
                last_sent = Some(Instant::now());
            }
            if let Some(d) = self.recv()
                && d.len() >= 13
                && d[0] == 3
                && &d[1..13] == b"Hey OVR =D 5"
            {
                return true;
            }
        }
        false
    }

    /// Asks for the server's feature flags; `bundles` follows bit 0 of its answer.
    pub fn negotiate(&mut self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            let mut d = header(FEATURE_FLAGS, self.next());
            d.push(0);
            self.send(&d);
            let until = Instant::now() + Duration::from_millis(300);
            while Instant::now() < until {
                if let Some(r) = self.recv()
                    && r.len() >= 13
                    && r[..4] == FEATURE_FLAGS.to_be_bytes()
                {
                    self.bundles = r[12] & 1 != 0;
                    return true;
                }
            }
        }
        false
    }

    pub fn next(&mut self) -> u64 {
        let n = self.number;
        self.number += 1;
        n
    }

    /// Sends one tick of orientations: one bundle if negotiated, else one datagram each.
    pub fn send_rotations(&mut self, rotations: &[(u8, [f32; 4])]) {
        if self.bundles {
            let packets: Vec<_> = rotations
                .iter()
                .map(|&(imu, q)| (ROTATION_DATA, rotation_fields(imu, q)))
                .collect();
            let n = self.next();
            self.send(&bundle(n, &packets));
        } else {
            for &(imu, q) in rotations {
                let mut d = header(ROTATION_DATA, self.next());
                d.extend_from_slice(&rotation_fields(imu, q));
                self.send(&d);
            }
        }
    }

    /// One rotation datagram with an explicit packet number.
    pub fn rotation_datagram(number: u64, imu: u8, q: [f32; 4]) -> Vec<u8> {
        let mut d = header(ROTATION_DATA, number);
        d.extend_from_slice(&rotation_fields(imu, q));
        d
    }

    /// Answers heartbeats and echoes pings that arrived (without blocking long).
    pub fn answer(&mut self) {
        self.sock
            .set_read_timeout(Some(Duration::from_millis(1)))
            .ok();
        while let Some(d) = self.recv() {
            if d.len() >= 12 && d[..4] == 1u32.to_be_bytes() {
                let h = header(HEARTBEAT, self.next());
                self.send(&h);
            } else if d.len() >= 16 && d[..4] == PING.to_be_bytes() {
                self.send(&d);
            } else if d.len() == 12 && d[..4] == VIBRATE.to_be_bytes() {
                self.vibrations += 1;
            }
        }
        self.sock
            .set_read_timeout(Some(Duration::from_millis(50)))
            .ok();
    }
}

/// A deterministic stream of unit quaternions (xorshift), as x, y, z, w.
pub struct Quats(pub u64);

impl Quats {
    fn unit(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    pub fn next_xyzw(&mut self) -> [f32; 4] {
        loop {
            let v = [self.unit(), self.unit(), self.unit(), self.unit()];
            let n = v.iter().map(|c| c * c).sum::<f32>().sqrt();
            if n > 0.1 {
                return v.map(|c| c / n);
            }
        }
    }
}
