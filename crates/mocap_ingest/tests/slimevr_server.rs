//! The SlimeVR server against an independently written tracker emulator over real UDP
//! sockets: handshake and feature negotiation, samples bit-exact, loss and return,
//! reboots, duplicated and reordered datagrams, floods of garbage, and the calibration
//! call (a vibrate packet).

mod slimevr_emulator;

use mocap_core::sample::Payload;
use mocap_ingest::slimevr::{
    SlimeConfig, SlimeErrorKind, SlimeEvent, SlimeServer, SlimeStats, TrackerEvent,
};
use slimevr_emulator::{Quats, Tracker, header, mac_string};
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

fn server(config: SlimeConfig) -> (SlimeServer, SocketAddr) {
    let server = SlimeServer::start(SlimeConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..config
    })
    .expect("start the server");
    let addr = server.local_addr();
    (server, addr)
}

/// Polls `stats` until `done` holds (generous: the machine may be loaded).
fn wait_for(
    server: &SlimeServer,
    what: &str,
    mut done: impl FnMut(&SlimeStats) -> bool,
) -> SlimeStats {
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        let s = server.stats();
        if done(&s) {
            return s;
        }
        assert!(Instant::now() < end, "timed out waiting for {what}: {s:#?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn samples_of(s: &SlimeStats, imu: u8) -> u64 {
    s.trackers
        .iter()
        .flat_map(|t| &t.sensors)
        .filter(|x| x.id.imu == imu)
        .map(|x| x.samples)
        .sum()
}

#[test]
fn handshake_bundles_and_bit_exact_samples() {
    let (server, addr) = server(SlimeConfig::default());
    let mac = [0xAA, 0xBB, 0xCC, 0x00, 0x11, 0x22];
    let mut t = Tracker::new(addr, mac);
    assert!(t.connect(Duration::from_secs(10)), "no handshake reply");
    assert!(
        t.negotiate(Duration::from_secs(10)),
        "no feature flags reply"
    );
    assert!(t.bundles, "the server should announce bundle support");
    let mut q = Quats(7);
    let mut last = [[0f32; 4]; 2];
    for _ in 0..50 {
        last = [q.next_xyzw(), q.next_xyzw()];
        t.send_rotations(&[(0, last[0]), (1, last[1])]);
    }
    let s = wait_for(&server, "100 samples", |s| {
        samples_of(s, 0) == 50 && samples_of(s, 1) == 50
    });
    let tr = &s.trackers[0];
    assert_eq!(tr.mac.to_string(), mac_string(mac));
    assert_eq!(tr.protocol_version, 22);
    assert_eq!(tr.firmware, "test-fw 1.0");
    for (i, sensor) in tr.sensors.iter().enumerate() {
        let [x, y, z, w] = last[i];
        let sent = [w, x, y, z].map(f32::to_bits);
        assert_eq!(sensor.last_wxyz.map(|q| q.map(f32::to_bits)), Some(sent));
        assert_eq!(sensor.missed, 0);
    }
    // The channel carries the same samples; the payload is the orientation as sent
    // (sensor → Z-up sensor-world, our convention), renormalised.
    let events: Vec<_> = server
        .receiver()
        .try_iter()
        .filter_map(|e| match e {
            SlimeEvent::Sample(s) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(events.len(), 100);
    let e = events.last().unwrap();
    assert_eq!(e.sensor.imu, 1);
    let Payload::Orientation(p) = e.sample.payload else {
        panic!("{e:?}")
    };
    let [x, y, z, w] = last[1];
    assert!((p.x - x).abs() < 1e-6 && (p.y - y).abs() < 1e-6);
    assert!((p.z - z).abs() < 1e-6 && (p.w - w).abs() < 1e-6);
}

#[test]
fn sensor_info_and_pings_are_answered_and_battery_signal_read() {
    let (server, addr) = server(SlimeConfig {
        ping_interval: Duration::from_millis(200),
        ..SlimeConfig::default()
    });
    let mut t = Tracker::new(addr, [2, 0, 0, 0, 0, 9]);
    assert!(t.connect(Duration::from_secs(10)));
    // Sensor info: id 3, status ok, IMU type 8, config, calibrated, position, data type.
    let mut info = header(slimevr_emulator::SENSOR_INFO, t.next());
    info.extend_from_slice(&[3, 1, 8, 0, 0, 1, 0, 1]);
    t.send(&info);
    let mut acked = false;
    let mut pinged = false;
    let end = Instant::now() + Duration::from_secs(10);
    let mut buf = [0u8; 256];
    while Instant::now() < end && !(acked && pinged) {
        if let Ok((n, _)) = t.sock.recv_from(&mut buf) {
            let d = &buf[..n];
            if d.len() == 6 && d[..4] == 15u32.to_be_bytes() {
                assert_eq!(&d[4..6], &[3, 1]);
                acked = true;
            }
            if d.len() >= 16 && d[..4] == 10u32.to_be_bytes() {
                t.send(d);
                pinged = true;
            }
        }
    }
    assert!(acked && pinged, "acked {acked}, pinged {pinged}");
    let mut battery = header(slimevr_emulator::BATTERY, t.next());
    battery.extend_from_slice(&3.9f32.to_be_bytes());
    battery.extend_from_slice(&0.5f32.to_be_bytes());
    t.send(&battery);
    let mut signal = header(slimevr_emulator::SIGNAL, t.next());
    signal.extend_from_slice(&[255, (-61i8) as u8]);
    t.send(&signal);
    let mut accel = header(slimevr_emulator::ACCEL, t.next());
    for v in [0.5f32, -1.0, 9.0] {
        accel.extend_from_slice(&v.to_be_bytes());
    }
    accel.push(3);
    t.send(&accel);
    let s = wait_for(&server, "battery, signal, ping, accel", |s| {
        s.trackers.first().is_some_and(|t| {
            t.battery_level.is_some()
                && t.rssi_dbm.is_some()
                && t.ping.is_some()
                && t.sensors.first().is_some_and(|s| s.last_accel.is_some())
        })
    });
    let tr = &s.trackers[0];
    assert_eq!(tr.battery_voltage, Some(3.9));
    assert_eq!(tr.battery_level, Some(0.5));
    assert_eq!(tr.rssi_dbm, Some(-61));
    assert_eq!(tr.sensors[0].id.imu, 3);
    assert_eq!(tr.sensors[0].status, Some(1));
    assert_eq!(tr.sensors[0].imu_type, Some(8));
    assert_eq!(tr.sensors[0].last_accel, Some([0.5, -1.0, 9.0]));
}

#[test]
fn a_tracker_that_goes_quiet_turns_stale_and_comes_back_with_its_losses_counted() {
    let (server, addr) = server(SlimeConfig {
        stale_after: Duration::from_millis(500),
        ..SlimeConfig::default()
    });
    let mut t = Tracker::new(addr, [2, 0, 0, 0, 0, 1]);
    assert!(t.connect(Duration::from_secs(10)));
    let mut q = Quats(3);
    for _ in 0..100 {
        t.send_rotations(&[(0, q.next_xyzw())]);
    }
    wait_for(&server, "100 samples", |s| samples_of(s, 0) == 100);
    // Out of range: 150 datagrams lost on the way (their numbers are used up).
    t.number += 150;
    let s = wait_for(&server, "stale", |s| s.trackers[0].stale);
    assert_eq!(s.trackers[0].stale_count, 1);
    for _ in 0..100 {
        t.send_rotations(&[(0, q.next_xyzw())]);
    }
    let s = wait_for(&server, "200 samples", |s| samples_of(s, 0) == 200);
    let tr = &s.trackers[0];
    assert!(!tr.stale);
    assert_eq!(tr.lost, 150);
    assert_eq!(tr.sensors[0].missed, 150);
    let kinds: Vec<&str> = server
        .receiver()
        .try_iter()
        .filter_map(|e| match e {
            SlimeEvent::Tracker(TrackerEvent::Connected { .. }) => Some("connected"),
            SlimeEvent::Tracker(TrackerEvent::Stale { .. }) => Some("stale"),
            SlimeEvent::Tracker(TrackerEvent::Returned { .. }) => Some("returned"),
            _ => None,
        })
        .collect();
    assert_eq!(kinds, ["connected", "stale", "returned"]);

    // A reboot: new handshake, numbering starts again; nothing counted as missed.
    let mut rebooted = Tracker::new(addr, [2, 0, 0, 0, 0, 1]);
    assert!(rebooted.connect(Duration::from_secs(10)));
    for _ in 0..10 {
        rebooted.send_rotations(&[(0, q.next_xyzw())]);
    }
    let s = wait_for(&server, "210 samples", |s| samples_of(s, 0) == 210);
    let tr = &s.trackers[0];
    assert_eq!(s.trackers.len(), 1, "one tracker per MAC");
    assert_eq!(tr.reconnects, 1);
    assert_eq!(tr.addr, rebooted.sock.local_addr().unwrap());
    assert_eq!(tr.sensors[0].missed, 150);
}

#[test]
fn a_calibration_call_is_one_vibrate_packet_to_every_tracker_that_is_there() {
    let (server, addr) = server(SlimeConfig {
        stale_after: Duration::from_secs(2),
        ..SlimeConfig::default()
    });
    let mut here: Vec<Tracker> = (1..=2)
        .map(|i| Tracker::new(addr, [2, 0, 0, 0, 1, i]))
        .collect();
    let mut gone = Tracker::new(addr, [2, 0, 0, 0, 1, 9]);
    let mut q = Quats(5);
    for t in here.iter_mut().chain([&mut gone]) {
        assert!(t.connect(Duration::from_secs(10)));
        t.send_rotations(&[(0, q.next_xyzw())]);
    }
    wait_for(&server, "3 samples", |s| samples_of(s, 0) == 3);
    // One tracker goes quiet until it is stale; the others keep talking.
    let talk = |here: &mut Vec<Tracker>, q: &mut Quats, for_ms: u64| {
        let end = Instant::now() + Duration::from_millis(for_ms);
        while Instant::now() < end {
            for t in here.iter_mut() {
                t.send_rotations(&[(0, q.next_xyzw())]);
                t.answer();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    let stale = |s: &SlimeStats| s.trackers.iter().any(|t| t.stale);
    while !stale(&server.stats()) {
        talk(&mut here, &mut q, 50);
    }
    talk(&mut here, &mut q, 300);
    assert!(
        here.iter().all(|t| t.vibrations == 0),
        "no call before one is made"
    );
    server.call_for_calibration();
    // Talks until every tracker here has `n` calls (or 20 s, on a loaded machine).
    let talk_until = |here: &mut Vec<Tracker>, q: &mut Quats, n: u64| {
        let end = Instant::now() + Duration::from_secs(20);
        while here.iter().any(|t| t.vibrations < n) && Instant::now() < end {
            talk(here, q, 20);
        }
    };
    talk_until(&mut here, &mut q, 1);
    let calls =
        |s: &SlimeStats| -> Vec<u64> { s.trackers.iter().map(|t| t.calibration_calls).collect() };
    assert_eq!(
        here.iter().map(|t| t.vibrations).collect::<Vec<_>>(),
        [1, 1]
    );
    assert_eq!(
        calls(&server.stats()),
        [1, 1, 0],
        "the stale tracker is not called"
    );
    // Once per call, however long the calibration takes.
    talk(&mut here, &mut q, 500);
    assert_eq!(
        here.iter().map(|t| t.vibrations).collect::<Vec<_>>(),
        [1, 1]
    );
    server.call_for_calibration();
    talk_until(&mut here, &mut q, 2);
    talk(&mut here, &mut q, 300);
    assert_eq!(
        here.iter().map(|t| t.vibrations).collect::<Vec<_>>(),
        [2, 2]
    );
    assert_eq!(calls(&server.stats()), [2, 2, 0]);
    // What reached the quiet tracker (read without answering, which would wake it):
    // heartbeats and pings, no call.
    gone.sock.set_nonblocking(true).unwrap();
    let mut buf = [0u8; 256];
    let mut received = 0;
    while let Ok((n, _)) = gone.sock.recv_from(&mut buf) {
        received += 1;
        assert!(
            n < 4 || buf[..4] != 2u32.to_be_bytes(),
            "a vibrate reached the stale tracker"
        );
    }
    assert!(received > 0, "the stale tracker heard nothing at all");
}

#[test]
fn duplicated_and_reordered_datagrams_are_counted_and_not_delivered() {
    let (server, addr) = server(SlimeConfig::default());
    let mut t = Tracker::new(addr, [2, 0, 0, 0, 0, 2]);
    assert!(t.connect(Duration::from_secs(10)));
    let mut q = Quats(11);
    let quats: Vec<[f32; 4]> = (0..=60).map(|_| q.next_xyzw()).collect();
    let d = |n: u64| Tracker::rotation_datagram(n, 0, quats[n as usize]);
    for n in 1..=50 {
        t.send(&d(n));
    }
    wait_for(&server, "50 samples", |s| samples_of(s, 0) == 50);
    t.send(&d(50)); // duplicate
    t.send(&d(49)); // duplicate, older
    t.send(&d(53)); // 51 and 52 skipped...
    t.send(&d(52)); // ...52 comes late
    t.send(&d(54));
    t.send(&d(54)); // duplicate
    let s = wait_for(&server, "the late and duplicate datagrams", |s| {
        let tr = &s.trackers[0];
        tr.datagrams >= 56
    });
    let tr = &s.trackers[0];
    let sensor = &tr.sensors[0];
    assert_eq!(sensor.samples, 52, "1..=50, 53, 54");
    assert_eq!(sensor.duplicates, 3);
    assert_eq!(sensor.reordered, 1);
    assert_eq!(tr.duplicates, 3);
    assert_eq!(tr.reordered, 1);
    assert_eq!(tr.lost, 1, "51 never came");
    assert_eq!(sensor.missed, 1);
    let [x, y, z, w] = quats[54];
    assert_eq!(
        sensor.last_wxyz.map(|q| q.map(f32::to_bits)),
        Some([w, x, y, z].map(f32::to_bits)),
        "the late sample must not replace the newest"
    );
}

/// Resident memory of this process, kB.
fn rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn a_flood_of_garbage_is_counted_bounded_and_survived() {
    let (server, addr) = server(SlimeConfig {
        max_trackers: 8,
        max_sensors_per_tracker: 4,
        queue_capacity: 256,
        ..SlimeConfig::default()
    });
    let mut t = Tracker::new(addr, [2, 0, 0, 0, 0, 3]);
    assert!(t.connect(Duration::from_secs(10)));
    // Its IMU 0 is known before the flood (the flood's random IMU ids then fill the
    // remaining places of the tracker's sensor table).
    t.send(&Tracker::rotation_datagram(1, 0, [0.0, 0.0, 0.0, 1.0]));
    wait_for(&server, "the first sample", |s| samples_of(s, 0) == 1);
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let rss_before = rss_kb();
    let mut rng = Quats(99);
    let mut byte = || (rng.next_xyzw()[0].to_bits() >> 3) as u8;
    let mut sent = 0u64;
    for i in 0..30_000u64 {
        let d: Vec<u8> = match i % 6 {
            // Random bytes of random length, some longer than any datagram allowed.
            0 => {
                let len = usize::from(byte()) * 12;
                (0..len).map(|_| byte()).collect()
            }
            // A valid header with a random type and a random payload.
            1 => {
                let mut d = header(u32::from(byte()), i);
                d.extend((0..usize::from(byte() % 40)).map(|_| byte()));
                d
            }
            // Bundles with lying lengths.
            2 => {
                let mut d = header(100, i);
                d.extend_from_slice(&[byte(), byte(), 0, 0, 0, 17, 1, 1]);
                d
            }
            // Rotations of ever new IMU ids, some with NaN or zero quaternions.
            3 => {
                let q = match i % 4 {
                    0 => [f32::NAN, 0.0, 0.0, 1.0],
                    1 => [0.0; 4],
                    _ => [0.0, 0.0, 0.0, 1.0],
                };
                Tracker::rotation_datagram(i, byte(), q)
            }
            // Handshakes of ever new trackers.
            4 => slimevr_emulator::handshake_datagram([2, 1, byte(), byte(), byte(), 1]),
            _ => vec![0xff; 3000],
        };
        // Alternating blocks from the known tracker's socket and from a stranger; new
        // trackers' handshakes always from the stranger (a handshake with another MAC
        // from the known tracker's address would take the address over, as a reflashed
        // board would).
        let sock = if (i / 6) % 2 == 0 && i % 6 != 4 {
            &t.sock
        } else {
            &stranger
        };
        if sock.send_to(&d, addr).is_ok() {
            sent += 1;
        }
        if i % 2000 == 0 {
            // Let the kernel buffer drain now and then so most of the flood is read.
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    assert!(sent > 20_000);
    // And more valid samples than the channel holds, with nobody draining it (after the
    // flood has been read, paced so the socket buffer keeps them all).
    std::thread::sleep(Duration::from_millis(300));
    for k in 0..600 {
        t.send(&Tracker::rotation_datagram(
            500_000 + k,
            0,
            [0.0, 0.0, 0.0, 1.0],
        ));
        if k % 50 == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    // Still alive and serving: a valid sample from the known tracker gets through.
    std::thread::sleep(Duration::from_millis(300));
    let q = [0.0f32, 0.0, 0.6, 0.8];
    let mut n = 1_000_000;
    let s = wait_for(&server, "a valid sample after the flood", |s| {
        n += 1;
        t.send(&Tracker::rotation_datagram(n, 0, q));
        s.trackers
            .iter()
            .find(|tr| tr.mac.0 == [2, 0, 0, 0, 0, 3])
            .and_then(|tr| tr.sensors.iter().find(|x| x.id.imu == 0))
            .is_some_and(|x| x.last_wxyz == Some([0.8, 0.0, 0.0, 0.6]))
    });
    assert!(s.trackers.len() <= 8, "{} trackers", s.trackers.len());
    assert!(s.trackers.iter().all(|t| t.sensors.len() <= 4));
    let all = |k: SlimeErrorKind| {
        s.errors.get(k) + s.trackers.iter().map(|t| t.errors.get(k)).sum::<u64>()
    };
    let sensor_errors = |k: SlimeErrorKind| {
        s.trackers
            .iter()
            .flat_map(|t| &t.sensors)
            .map(|x| x.errors.get(k))
            .sum::<u64>()
    };
    for k in [
        SlimeErrorKind::Oversized,
        SlimeErrorKind::UnknownSender,
        SlimeErrorKind::UnknownType,
        SlimeErrorKind::BadBundle,
        SlimeErrorKind::TooManyTrackers,
        SlimeErrorKind::TooManySensors,
    ] {
        assert!(all(k) > 0, "no {} counted: {:#?}", k.name(), s);
    }
    assert!(sensor_errors(SlimeErrorKind::NonFinite) + sensor_errors(SlimeErrorKind::BadNorm) > 0);
    // Nobody drained the channel: it stayed bounded and the overflow was counted.
    assert!(server.receiver().len() <= 256);
    assert!(s.queue_dropped > 0, "{s:#?}");
    if let (Some(a), Some(b)) = (rss_before, rss_kb()) {
        assert!(
            b < a + 64 * 1024,
            "resident memory grew from {a} kB to {b} kB"
        );
    }
}

#[test]
fn a_port_in_use_is_a_clear_error() {
    let (_server, addr) = server(SlimeConfig::default());
    let err = SlimeServer::start(SlimeConfig {
        bind: addr,
        ..SlimeConfig::default()
    })
    .err()
    .expect("the second bind must fail");
    let msg = err.to_string();
    assert!(
        msg.contains(&addr.to_string()) && msg.contains("--udp-port"),
        "{msg}"
    );
}
