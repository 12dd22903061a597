//! The server's state machine, without sockets or threads: datagrams in, replies and
//! events out. [`super::SlimeServer`] drives it from its thread; tests and benchmarks
//! drive it directly.
//!
//! Per tracker (one MAC address) it keeps the handshake, the packet-number window, the
//! trackers' own data (battery, signal, ping) and one entry per IMU id. A handshake
//! registers a tracker (or moves it to a new address, or restarts its numbering after a
//! reboot) and is answered; data from an address that never handshook is counted and
//! dropped, as the tracker would not listen to us anyway. Memory is bounded by
//! [`SlimeConfig::max_trackers`] × [`SlimeConfig::max_sensors_per_tracker`] sensors of
//! fixed size; nothing is allocated per datagram except replies.

use super::config::SlimeConfig;
use super::error::{SlimeErrorCounts, SlimeErrorKind};
use super::events::{SlimeEvent, SlimeSample, SlimeSensorId, TrackerEvent};
use super::sequence::{Arrival, PacketWindow, SensorCadence};
use super::stats::{RateRing, SlimeSensorStats, SlimeStats, TrackerStats};
use super::wire::{self, DATA_TYPE_NORMAL, FEATURE_BUNDLES, Handshake, Mac, Message, from_tracker};
use crossbeam_channel::{Sender, TrySendError};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use std::net::{Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};

/// Largest distance of a quaternion's norm from 1 that is accepted (trackers send unit
/// quaternions as floats, good to ~1e-6).
pub const NORM_TOLERANCE: f32 = 0.01;

/// A datagram to send.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reply {
    /// Where to.
    pub to: SocketAddr,
    /// The bytes.
    pub bytes: Vec<u8>,
}

#[derive(Debug)]
struct Sensor {
    imu: u8,
    samples: u64,
    missed: u64,
    duplicates: u64,
    reordered: u64,
    errors: SlimeErrorCounts,
    cadence: SensorCadence,
    rate: RateRing,
    last_seen: Instant,
    last_wxyz: Option<[f32; 4]>,
    last_accel: Option<[f32; 3]>,
    status: Option<u8>,
    imu_type: Option<u8>,
    temperature: Option<f32>,
}

impl Sensor {
    fn new(imu: u8, now: Instant) -> Self {
        Sensor {
            imu,
            samples: 0,
            missed: 0,
            duplicates: 0,
            reordered: 0,
            errors: SlimeErrorCounts::default(),
            cadence: SensorCadence::default(),
            rate: RateRing::default(),
            last_seen: now,
            last_wxyz: None,
            last_accel: None,
            status: None,
            imu_type: None,
            temperature: None,
        }
    }
}

#[derive(Debug)]
struct Tracker {
    mac: Mac,
    addr: SocketAddr,
    handshake: Handshake,
    window: PacketWindow,
    sensors: Vec<Sensor>,
    last_packet: Instant,
    stale: bool,
    data_since_handshake: bool,
    reconnects: u64,
    stale_count: u64,
    datagrams: u64,
    bytes: u64,
    duplicates: u64,
    reordered: u64,
    errors: SlimeErrorCounts,
    battery_voltage: Option<f32>,
    battery_level: Option<f32>,
    rssi: Option<i8>,
    ping: Option<Duration>,
    pending_ping: Option<(u32, Instant)>,
    next_heartbeat: Instant,
    next_ping: Instant,
    /// Calls for the calibration poses sent to it.
    calls: u64,
}

/// Where replies and events of one datagram go.
struct Out<'a> {
    tx: &'a Sender<SlimeEvent>,
    queue_dropped: &'a mut u64,
    replies: &'a mut Vec<Reply>,
}

impl Out<'_> {
    fn event(&mut self, e: SlimeEvent) {
        match self.tx.try_send(e) {
            Ok(()) | Err(TrySendError::Disconnected(_)) => {}
            Err(TrySendError::Full(_)) => *self.queue_dropped += 1,
        }
    }
    fn reply(&mut self, to: SocketAddr, build: impl FnOnce(&mut Vec<u8>)) {
        let mut bytes = Vec::with_capacity(64);
        build(&mut bytes);
        self.replies.push(Reply { to, bytes });
    }
}

/// What a datagram's header said, for the packets inside it.
#[derive(Clone, Copy)]
struct Datagram {
    number: u64,
    arrival: Arrival,
    received_before: u64,
    now: Instant,
}

/// The server's state: every tracker and sensor, and the counters.
pub struct ServerCore {
    config: SlimeConfig,
    local_addr: SocketAddr,
    tx: Sender<SlimeEvent>,
    trackers: Vec<Tracker>,
    datagrams: u64,
    bytes: u64,
    errors: SlimeErrorCounts,
    queue_dropped: u64,
    ping_seed: u32,
    /// A call for the calibration poses waits for the next tick.
    call_pending: bool,
}

impl ServerCore {
    /// A server with no trackers that sends its events into `tx`.
    pub fn new(config: SlimeConfig, local_addr: SocketAddr, tx: Sender<SlimeEvent>) -> Self {
        ServerCore {
            config,
            local_addr,
            tx,
            trackers: Vec::new(),
            datagrams: 0,
            bytes: 0,
            errors: SlimeErrorCounts::default(),
            queue_dropped: 0,
            ping_seed: 0x9E37_79B9,
            call_pending: false,
        }
    }

    /// Calls the wearer into the calibration poses: the next [`Self::tick`] sends a
    /// vibrate packet ([`wire::to_tracker::VIBRATE`]) once to every tracker connected and
    /// not stale then. The firmware ignores it; a simulated tracker
    /// ([`super::emulator::EmulatedTracker::vibrations`]) has its actor take the poses.
    pub fn call_for_calibration(&mut self) {
        self.call_pending = true;
    }

    /// Handles one datagram from `from` received at `now`; answers go into `replies`.
    pub fn handle(
        &mut self,
        from: SocketAddr,
        datagram: &[u8],
        now: Instant,
        replies: &mut Vec<Reply>,
    ) {
        self.datagrams += 1;
        self.bytes += datagram.len() as u64;
        let known = self.trackers.iter().position(|t| t.addr == from);
        let fail = |this: &mut Self, kind: SlimeErrorKind| match known {
            Some(i) => this.trackers[i].errors.add(kind),
            None => this.errors.add(kind),
        };
        if datagram.len() > wire::MAX_DATAGRAM {
            return fail(self, SlimeErrorKind::Oversized);
        }
        if datagram.len() < 12 {
            return fail(self, SlimeErrorKind::TooShort);
        }
        let kind = u32::from_be_bytes([datagram[0], datagram[1], datagram[2], datagram[3]]);
        if kind == from_tracker::HANDSHAKE {
            match wire::decode_payload(kind, &datagram[12..], false) {
                Ok(Message::Handshake(h)) => self.handshake(from, h, now, replies),
                Ok(_) => {}
                Err(e) => fail(self, e.into()),
            }
            return;
        }
        let Some(i) = known else {
            return self.errors.add(SlimeErrorKind::UnknownSender);
        };
        let mut number = [0u8; 8];
        number.copy_from_slice(&datagram[4..12]);
        let number = u64::from_be_bytes(number);
        let max_sensors = self.config.max_sensors_per_tracker;
        let bundles = self.config.bundles;
        let mut out = Out {
            tx: &self.tx,
            queue_dropped: &mut self.queue_dropped,
            replies,
        };
        let t = &mut self.trackers[i];
        t.datagrams += 1;
        t.bytes += datagram.len() as u64;
        t.last_packet = now;
        if t.stale {
            t.stale = false;
            out.event(SlimeEvent::Tracker(TrackerEvent::Returned { mac: t.mac }));
        }
        let received_before = t.window.received();
        let arrival = t.window.arrive(number);
        match arrival {
            Arrival::New => {}
            Arrival::Duplicate => t.duplicates += 1,
            Arrival::Late => t.reordered += 1,
        }
        t.data_since_handshake = true;
        let d = Datagram {
            number,
            arrival,
            received_before,
            now,
        };
        let decoded = wire::decode_datagram(datagram, |m| match m {
            Ok(msg) => apply(t, msg, d, max_sensors, bundles, &mut out),
            Err(e) => t.errors.add(e.into()),
        });
        if let Err(e) = decoded {
            t.errors.add(e.into());
        }
    }

    fn handshake(
        &mut self,
        from: SocketAddr,
        h: Handshake,
        now: Instant,
        replies: &mut Vec<Reply>,
    ) {
        let mut out = Out {
            tx: &self.tx,
            queue_dropped: &mut self.queue_dropped,
            replies,
        };
        // An address belongs to one tracker: whoever had it before has moved or rebooted.
        let nowhere = SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0));
        for t in self
            .trackers
            .iter_mut()
            .filter(|t| t.addr == from && t.mac != h.mac)
        {
            t.addr = nowhere;
        }
        let index = match self.trackers.iter().position(|t| t.mac == h.mac) {
            Some(i) => {
                let t = &mut self.trackers[i];
                if t.data_since_handshake || t.addr != from {
                    t.reconnects += 1;
                }
                t.addr = from;
                t.handshake = h;
                t.window = PacketWindow::default();
                t.sensors.iter_mut().for_each(|s| s.cadence.reset());
                t.data_since_handshake = false;
                t.last_packet = now;
                if t.stale {
                    t.stale = false;
                    out.event(SlimeEvent::Tracker(TrackerEvent::Returned { mac: h.mac }));
                }
                out.event(SlimeEvent::Tracker(TrackerEvent::Connected {
                    mac: h.mac,
                    addr: from,
                    again: true,
                }));
                i
            }
            None => {
                let fresh = Tracker {
                    mac: h.mac,
                    addr: from,
                    handshake: h,
                    window: PacketWindow::default(),
                    sensors: Vec::new(),
                    last_packet: now,
                    stale: false,
                    data_since_handshake: false,
                    reconnects: 0,
                    stale_count: 0,
                    datagrams: 0,
                    bytes: 0,
                    duplicates: 0,
                    reordered: 0,
                    errors: SlimeErrorCounts::default(),
                    battery_voltage: None,
                    battery_level: None,
                    rssi: None,
                    ping: None,
                    pending_ping: None,
                    next_heartbeat: now,
                    next_ping: now,
                    calls: 0,
                };
                let i = if self.trackers.len() < self.config.max_trackers.max(1) {
                    self.trackers.push(fresh);
                    self.trackers.len() - 1
                } else {
                    // Replace the tracker that has been stale the longest, if any.
                    let Some(i) = self
                        .trackers
                        .iter()
                        .enumerate()
                        .filter(|(_, t)| t.stale)
                        .min_by_key(|(_, t)| t.last_packet)
                        .map(|(i, _)| i)
                    else {
                        self.errors.add(SlimeErrorKind::TooManyTrackers);
                        return;
                    };
                    self.trackers[i] = fresh;
                    i
                };
                out.event(SlimeEvent::Tracker(TrackerEvent::Connected {
                    mac: h.mac,
                    addr: from,
                    again: false,
                }));
                i
            }
        };
        let to = self.trackers[index].addr;
        out.reply(to, wire::encode_handshake_reply);
    }

    /// Periodic work: heartbeats and pings to every tracker, stale detection. Call it
    /// every few tens of milliseconds.
    pub fn tick(&mut self, now: Instant, replies: &mut Vec<Reply>) {
        let mut out = Out {
            tx: &self.tx,
            queue_dropped: &mut self.queue_dropped,
            replies,
        };
        let call = core::mem::take(&mut self.call_pending);
        for t in &mut self.trackers {
            if t.addr.port() == 0 {
                continue;
            }
            if call && !t.stale {
                t.calls += 1;
                out.reply(t.addr, wire::encode_vibrate);
            }
            if now >= t.next_heartbeat {
                t.next_heartbeat = now + self.config.heartbeat_interval;
                out.reply(t.addr, wire::encode_heartbeat);
            }
            if now >= t.next_ping {
                t.next_ping = now + self.config.ping_interval;
                // xorshift: ids need only differ from one ping to the next.
                let mut x = self.ping_seed;
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                self.ping_seed = x;
                t.pending_ping = Some((x, now));
                out.reply(t.addr, |b| wire::encode_ping(b, x));
            }
            if !t.stale && now.saturating_duration_since(t.last_packet) >= self.config.stale_after {
                t.stale = true;
                t.stale_count += 1;
                out.event(SlimeEvent::Tracker(TrackerEvent::Stale { mac: t.mac }));
            }
        }
    }

    /// A snapshot of every counter, with ages and rates as of `now`.
    pub fn stats(&self, now: Instant) -> SlimeStats {
        let window = self.config.rate_window;
        SlimeStats {
            local_addr: self.local_addr,
            datagrams: self.datagrams,
            bytes: self.bytes,
            errors: self.errors,
            queue_dropped: self.queue_dropped,
            trackers: self
                .trackers
                .iter()
                .map(|t| TrackerStats {
                    mac: t.mac,
                    addr: t.addr,
                    firmware: t.handshake.firmware.as_str().to_owned(),
                    protocol_version: t.handshake.protocol_version,
                    board: t.handshake.board,
                    stale: t.stale,
                    reconnects: t.reconnects,
                    stale_count: t.stale_count,
                    datagrams: t.datagrams,
                    bytes: t.bytes,
                    lost: t.window.lost(),
                    duplicates: t.duplicates,
                    reordered: t.reordered,
                    errors: t.errors,
                    last_seen_age: now.saturating_duration_since(t.last_packet),
                    battery_voltage: t.battery_voltage,
                    battery_level: t.battery_level,
                    rssi_dbm: t.rssi,
                    ping: t.ping,
                    calibration_calls: t.calls,
                    sensors: t
                        .sensors
                        .iter()
                        .map(|s| SlimeSensorStats {
                            id: SlimeSensorId {
                                mac: t.mac,
                                imu: s.imu,
                            },
                            samples: s.samples,
                            rate_hz: s.rate.rate(window),
                            missed: s.missed,
                            duplicates: s.duplicates,
                            reordered: s.reordered,
                            errors: s.errors,
                            last_seen_age: now.saturating_duration_since(s.last_seen),
                            last_wxyz: s.last_wxyz,
                            last_accel: s.last_accel,
                            status: s.status,
                            imu_type: s.imu_type,
                            temperature: s.temperature,
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}

/// The sensor `imu` of `t`, created when new and there is room.
fn sensor(t: &mut Tracker, imu: u8, max: usize, now: Instant) -> Option<&mut Sensor> {
    let i = match t.sensors.binary_search_by_key(&imu, |s| s.imu) {
        Ok(i) => i,
        Err(i) => {
            if t.sensors.len() >= max {
                t.errors.add(SlimeErrorKind::TooManySensors);
                return None;
            }
            t.sensors.insert(i, Sensor::new(imu, now));
            i
        }
    };
    t.sensors.get_mut(i)
}

fn apply(
    t: &mut Tracker,
    msg: Message,
    d: Datagram,
    max_sensors: usize,
    bundles: bool,
    out: &mut Out,
) {
    let fresh = d.arrival == Arrival::New;
    match msg {
        Message::Rotation {
            sensor: imu,
            xyzw,
            data_type,
            ..
        } => {
            if data_type != DATA_TYPE_NORMAL {
                return;
            }
            let mac = t.mac;
            let Some(s) = sensor(t, imu, max_sensors, d.now) else {
                return;
            };
            match d.arrival {
                Arrival::Duplicate => {
                    s.duplicates += 1;
                    return;
                }
                Arrival::Late => {
                    s.reordered += 1;
                    s.missed = s.missed.saturating_sub(1);
                    return;
                }
                Arrival::New => {}
            }
            if xyzw.iter().any(|v| !v.is_finite()) {
                return s.errors.add(SlimeErrorKind::NonFinite);
            }
            let q = Quat::from_xyzw(xyzw[0], xyzw[1], xyzw[2], xyzw[3]);
            if (q.length() - 1.0).abs() > NORM_TOLERANCE {
                return s.errors.add(SlimeErrorKind::BadNorm);
            }
            s.missed = s
                .missed
                .saturating_add(s.cadence.sample(d.number, d.received_before));
            s.samples += 1;
            s.rate.push(d.now);
            s.last_seen = d.now;
            let wxyz = [xyzw[3], xyzw[0], xyzw[1], xyzw[2]];
            s.last_wxyz = Some(wxyz);
            out.event(SlimeEvent::Sample(SlimeSample {
                sensor: SlimeSensorId { mac, imu },
                host_time: d.now,
                packet: d.number,
                sample: DecodedSample {
                    sensor: SensorId(imu),
                    sequence: None,
                    device_time_us: None,
                    payload: Payload::Orientation(q.normalize()),
                },
                wxyz,
            }));
        }
        Message::Accel { sensor: imu, xyz } if fresh => {
            if xyz.iter().any(|v| !v.is_finite()) {
                return t.errors.add(SlimeErrorKind::NonFinite);
            }
            let mac = t.mac;
            if let Some(s) = sensor(t, imu, max_sensors, d.now) {
                s.last_accel = Some(xyz);
                out.event(SlimeEvent::Tracker(TrackerEvent::Acceleration {
                    sensor: SlimeSensorId { mac, imu },
                    host_time: d.now,
                    accel: Vec3::from_array(xyz),
                }));
            }
        }
        Message::Battery { voltage, level } if fresh => {
            t.battery_voltage = voltage.filter(|v| v.is_finite());
            t.battery_level = Some(level).filter(|v| v.is_finite());
        }
        Message::Signal { rssi, .. } if fresh => t.rssi = Some(rssi),
        Message::Temperature {
            sensor: imu,
            celsius,
        } if fresh => {
            if let Some(s) = t.sensors.iter_mut().find(|s| s.imu == imu) {
                s.temperature = Some(celsius).filter(|v| v.is_finite());
            }
        }
        Message::SensorInfo(info) => {
            if let Some(s) = sensor(t, info.sensor, max_sensors, d.now) {
                s.status = Some(info.status);
                s.imu_type = info.imu_type;
            }
            let to = t.addr;
            out.reply(to, |b| {
                wire::encode_sensor_info_ack(b, info.sensor, info.status)
            });
        }
        Message::FeatureFlags(_) => {
            let to = t.addr;
            let bits = if bundles { FEATURE_BUNDLES } else { 0 };
            out.reply(to, |b| wire::encode_feature_flags(b, bits));
        }
        Message::Ping { id } => {
            if let Some((pending, sent)) = t.pending_ping
                && pending == id
            {
                t.ping = Some(d.now.saturating_duration_since(sent));
                t.pending_ping = None;
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slimevr::wire::TrackerPacket;

    fn core() -> (ServerCore, crossbeam_channel::Receiver<SlimeEvent>) {
        let (tx, rx) = crossbeam_channel::bounded(1024);
        let addr = SocketAddr::from(([127, 0, 0, 1], 6969));
        (ServerCore::new(SlimeConfig::default(), addr, tx), rx)
    }

    fn handshake(core: &mut ServerCore, from: SocketAddr, mac: u8, now: Instant) {
        let mut b = Vec::new();
        TrackerPacket::Handshake {
            board: 0,
            imu: 0,
            mcu: 0,
            firmware: "t",
            mac: Mac([2, 0, 0, 0, 0, mac]),
        }
        .encode(0, &mut b);
        let mut r = Vec::new();
        core.handle(from, &b, now, &mut r);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].bytes[0], 3);
    }

    #[test]
    fn lost_bundles_count_for_every_sensor_in_them() {
        let (mut c, rx) = core();
        let from = SocketAddr::from(([127, 0, 0, 1], 40000));
        let now = Instant::now();
        handshake(&mut c, from, 1, now);
        let mut r = Vec::new();
        for n in 1..=100u64 {
            if (40..45).contains(&n) {
                continue;
            }
            let mut b = Vec::new();
            let q = [0.0, 0.0, 0.0, 1.0];
            wire::encode_bundle(
                n,
                &[
                    TrackerPacket::Rotation { sensor: 0, xyzw: q },
                    TrackerPacket::Rotation { sensor: 1, xyzw: q },
                ],
                &mut b,
            );
            c.handle(from, &b, now, &mut r);
        }
        let s = c.stats(now);
        let t = &s.trackers[0];
        assert_eq!(t.lost, 5);
        assert_eq!(t.sensors.len(), 2);
        for s in &t.sensors {
            assert_eq!((s.samples, s.missed), (95, 5));
        }
        assert_eq!(
            rx.try_iter()
                .filter(|e| matches!(e, SlimeEvent::Sample(_)))
                .count(),
            190
        );
    }

    #[test]
    fn data_from_strangers_and_garbage_is_counted() {
        let (mut c, _rx) = core();
        let from = SocketAddr::from(([127, 0, 0, 1], 40001));
        let now = Instant::now();
        let mut r = Vec::new();
        let mut b = Vec::new();
        TrackerPacket::Rotation {
            sensor: 0,
            xyzw: [0.0, 0.0, 0.0, 1.0],
        }
        .encode(1, &mut b);
        c.handle(from, &b, now, &mut r);
        c.handle(from, &[1, 2, 3], now, &mut r);
        c.handle(from, &[0u8; 3000], now, &mut r);
        let s = c.stats(now);
        assert_eq!(s.errors.get(SlimeErrorKind::UnknownSender), 1);
        assert_eq!(s.errors.get(SlimeErrorKind::TooShort), 1);
        assert_eq!(s.errors.get(SlimeErrorKind::Oversized), 1);
        assert!(s.trackers.is_empty());
    }

    #[test]
    fn a_quiet_tracker_goes_stale_and_returns() {
        let (mut c, rx) = core();
        let from = SocketAddr::from(([127, 0, 0, 1], 40002));
        let t0 = Instant::now();
        handshake(&mut c, from, 2, t0);
        let mut r = Vec::new();
        c.tick(t0 + Duration::from_millis(1500), &mut r);
        assert!(c.stats(t0).trackers[0].stale);
        let mut b = Vec::new();
        TrackerPacket::Heartbeat.encode(1, &mut b);
        c.handle(from, &b, t0 + Duration::from_secs(2), &mut r);
        assert!(!c.stats(t0).trackers[0].stale);
        let kinds: Vec<_> = rx
            .try_iter()
            .map(|e| match e {
                SlimeEvent::Tracker(TrackerEvent::Stale { .. }) => "stale",
                SlimeEvent::Tracker(TrackerEvent::Returned { .. }) => "returned",
                SlimeEvent::Tracker(TrackerEvent::Connected { .. }) => "connected",
                _ => "other",
            })
            .collect();
        assert_eq!(kinds, ["connected", "stale", "returned"]);
        // Heartbeats and pings went out.
        assert!(r.iter().any(|x| x.bytes[3] == 1) && r.iter().any(|x| x.bytes[3] == 10));
    }

    #[test]
    fn mutated_datagrams_from_a_known_tracker_never_panic_and_stay_bounded() {
        let (tx, _rx) = crossbeam_channel::bounded(64);
        let addr = SocketAddr::from(([127, 0, 0, 1], 6969));
        let config = SlimeConfig {
            max_sensors_per_tracker: 4,
            ..SlimeConfig::default()
        };
        let mut c = ServerCore::new(config, addr, tx);
        let from = SocketAddr::from(([127, 0, 0, 1], 40003));
        let now = Instant::now();
        handshake(&mut c, from, 3, now);
        let mut valid = Vec::new();
        let packets = [
            TrackerPacket::Rotation {
                sensor: 0,
                xyzw: [0.0, 0.0, 0.6, 0.8],
            },
            TrackerPacket::Accel {
                sensor: 0,
                xyz: [1.0, 2.0, 3.0],
            },
            TrackerPacket::SensorInfo {
                sensor: 1,
                status: 1,
                imu_type: 3,
            },
            TrackerPacket::Battery {
                voltage: 4.0,
                level: 0.5,
            },
        ];
        wire::encode_bundle(7, &packets, &mut valid);
        let mut r = Vec::new();
        let mut x = 0x1234_5678u32;
        let mut rand = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x
        };
        for i in 0..50_000u32 {
            let mut d = valid.clone();
            // Flip a few bits, sometimes cut or extend.
            for _ in 0..1 + rand() % 4 {
                let at = rand() as usize % d.len();
                d[at] ^= 1 << (rand() % 8);
            }
            match i % 3 {
                0 => d.truncate(rand() as usize % (d.len() + 1)),
                1 => d.extend((0..rand() % 16).map(|_| rand() as u8)),
                _ => {}
            }
            c.handle(from, &d, now, &mut r);
            r.clear();
        }
        let s = c.stats(now);
        assert_eq!(s.trackers.len(), 1);
        assert!(s.trackers[0].sensors.len() <= 4);
        assert!(s.trackers[0].errors.total() > 0);
    }
}
