//! Ingest over real pseudo-terminals: a writer thread plays a master+slave sensor pair the
//! way the thesis firmware does (waits for the start byte, then interleaves both sensors'
//! samples on one link), and the ingest must see both at the right rate, survive the link
//! vanishing and coming back at the same path, bound its memory, and name bad ports.

use glam::Quat;
use mocap_core::protocol::{Protocol, binary, text};
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use mocap_ingest::pty::{PtyLink, spawn_paced_writer};
use mocap_ingest::{
    CALIBRATION_CALL_BYTE, CALL_LIFETIME, DEFAULT_START_BYTE, Ingest, IngestConfig, IngestEvent,
    LinkConfig, LinkError, LinkEvent, LinkState, LinkStats,
};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Plays a master (`m`) and slave (`s`) at `rate_hz` each until `stop`; every
/// `drop_every`-th binary sample is skipped (its sequence number still advances).
fn sensor_pair(
    pty: PtyLink,
    protocol: Protocol,
    rate_hz: f64,
    drop_every: Option<u64>,
    stop: Arc<AtomicBool>,
) -> JoinHandle<PtyLink> {
    let t0 = Instant::now();
    spawn_paced_writer(pty, rate_hz, stop, move |n, wire| {
        let q = Quat::from_rotation_y(n as f32 * 0.01);
        for id in [b'm', b's'] {
            let sample = DecodedSample {
                sensor: SensorId(id),
                sequence: Some(n as u8),
                device_time_us: Some(t0.elapsed().as_micros() as u32),
                payload: Payload::Orientation(q),
            };
            match protocol {
                Protocol::Text => text::encode_line(sample.sensor, q, 2, wire),
                Protocol::Binary if drop_every.is_some_and(|k| n % k == k - 1) => {}
                Protocol::Binary => binary::encode_frame(&sample, wire),
            }
        }
        true
    })
}

fn stats_of(ingest: &Ingest) -> LinkStats {
    ingest.stats().remove(0).1
}

fn drain(ingest: &Ingest, events: &mut Vec<LinkEvent>) -> usize {
    let mut samples = 0;
    for e in ingest.receiver().try_iter() {
        match e {
            IngestEvent::Sample(_) => samples += 1,
            IngestEvent::Link(l) => events.push(l),
        }
    }
    samples
}

fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

fn temp_link_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mocap-ingest-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("link0")
}

#[test]
fn master_and_slave_at_200_hz_then_the_link_vanishes_and_returns() {
    let link_path = temp_link_path("reconnect");
    let pty = PtyLink::open().unwrap();
    pty.symlink_at(&link_path, &[]).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = sensor_pair(pty, Protocol::Text, 200.0, None, stop.clone());

    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(link_path.to_string_lossy()));
    let mut events = Vec::new();
    let mut received = 0;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(2500) {
        received += drain(&ingest, &mut events);
        std::thread::sleep(Duration::from_millis(10));
    }
    let stats = stats_of(&ingest);
    assert_eq!(stats.state, LinkState::Connected);
    assert_eq!(stats.sensors.len(), 2, "{stats:?}");
    for s in &stats.sensors {
        assert!(
            (s.rate_hz - 200.0).abs() < 20.0,
            "sensor {} at {:.1} Hz",
            s.id,
            s.rate_hz
        );
    }
    assert_eq!(stats.errors.total(), 0);
    // Every counted sample reaches the channel (stats are updated just before the send).
    let total = |stats: &LinkStats| stats.sensors.iter().map(|s| s.samples).sum::<u64>();
    received += drain(&ingest, &mut events);
    assert!(total(&stats) <= received as u64 && received as u64 <= total(&stats_of(&ingest)));
    let expected_bytes_per_s = 2.0 * 200.0 * 22.0; // "m0.99;0.00;0.10;0.00\r\n" is 22 bytes
    assert!(
        (stats.bytes_per_s / expected_bytes_per_s - 1.0).abs() < 0.15,
        "{} B/s",
        stats.bytes_per_s
    );

    // The sensors vanish: writer stops, the pty closes.
    stop.store(true, Ordering::Relaxed);
    drop(writer.join().unwrap());
    assert!(
        wait_until(Duration::from_secs(3), || matches!(
            stats_of(&ingest).state,
            LinkState::Disconnected(_)
        )),
        "loss not noticed"
    );
    let samples_before = stats_of(&ingest).sensors[0].samples;
    std::thread::sleep(Duration::from_millis(700));

    // They come back on a new pty behind the same path.
    let pty = PtyLink::open().unwrap();
    pty.symlink_at(&link_path, &[]).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = sensor_pair(pty, Protocol::Text, 200.0, None, stop.clone());
    assert!(
        wait_until(Duration::from_secs(5), || stats_of(&ingest).sensors[0]
            .samples
            > samples_before + 100),
        "samples did not flow again: {:?}",
        stats_of(&ingest)
    );
    drain(&ingest, &mut events);
    let stats = stats_of(&ingest);
    assert_eq!(stats.state, LinkState::Connected);
    assert_eq!(stats.reconnects, 1);
    let outage = stats.last_outage.expect("the outage is in the stats");
    assert!(outage >= Duration::from_millis(600), "{outage:?}");
    assert!(
        events.iter().any(|e| matches!(e, LinkEvent::Lost { .. })),
        "{events:?}"
    );
    assert_eq!(
        events
            .iter()
            .filter(|e| matches!(e, LinkEvent::Connected { .. }))
            .count(),
        2,
        "{events:?}"
    );
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
}

#[test]
fn binary_sequence_gaps_are_counted_as_missed_samples() {
    let pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = sensor_pair(pty, Protocol::Binary, 200.0, Some(10), stop.clone());
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(path).with_protocol(Protocol::Binary));
    let mut events = Vec::new();
    // The receive rate is read while the sensors stream: read after they stop, its window
    // would also hold the silence since (at least the 100 ms below, more on a busy machine).
    let mut streaming_rates = Vec::new();
    assert!(wait_until(Duration::from_secs(5), || {
        drain(&ingest, &mut events);
        let stats = stats_of(&ingest);
        streaming_rates = stats.sensors.iter().map(|s| s.rate_hz).collect();
        stats.sensors.iter().all(|s| s.samples >= 180) && stats.sensors.len() == 2
    }));
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    for rate in streaming_rates {
        assert!((rate - 180.0).abs() < 20.0, "{rate} Hz");
    }
    for s in stats_of(&ingest).sensors {
        // One in ten dropped: missed ≈ samples / 9 (the first gap may fall before the first sample).
        let expected = s.samples as f64 / 9.0;
        assert!(
            (s.missed as f64 - expected).abs() <= 2.0,
            "sensor {}: {} missed of {}",
            s.id,
            s.missed,
            s.samples
        );
    }
}

#[test]
fn memory_stays_bounded_when_nobody_drains() {
    let pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = sensor_pair(pty, Protocol::Text, 400.0, None, stop.clone());
    let mut ingest = Ingest::new(IngestConfig {
        queue_capacity: 64,
        ..IngestConfig::default()
    });
    ingest.add_link(LinkConfig::new(path));
    assert!(wait_until(Duration::from_secs(5), || stats_of(&ingest)
        .queue_dropped
        > 100));
    assert!(ingest.receiver().len() <= 64);
    let stats = stats_of(&ingest);
    let samples: u64 = stats.sensors.iter().map(|s| s.samples).sum();
    // Everything decoded is either queued or counted as dropped (link events may take slots).
    let queued = ingest
        .receiver()
        .try_iter()
        .filter(|e| matches!(e, IngestEvent::Sample(_)))
        .count() as u64;
    assert!(
        queued + stats_of(&ingest).queue_dropped >= samples,
        "{queued} + {} < {samples}",
        stats.queue_dropped
    );
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
}

#[test]
fn a_calibration_call_is_sent_once_on_every_link_and_never_again_on_reconnect() {
    let read = |pty: &mut PtyLink, wait: u64| pty.wait_for_start(Duration::from_millis(wait));
    // Links that nothing is written to: without a silence timeout they stay connected.
    let quiet = |pty: &PtyLink| {
        LinkConfig::new(pty.path().to_string_lossy().into_owned()).with_silence_timeout(None)
    };
    let mut a = PtyLink::open().unwrap();
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(quiet(&a));
    assert_eq!(read(&mut a, 5000), Some(DEFAULT_START_BYTE));
    // Nothing more until a calibration starts.
    assert_eq!(read(&mut a, 300), None);
    ingest.call_for_calibration();
    // A link added after the call does not answer it.
    let mut b = PtyLink::open().unwrap();
    ingest.add_link(quiet(&b));
    assert_eq!(read(&mut a, 2000), Some(CALIBRATION_CALL_BYTE));
    assert_eq!(read(&mut b, 5000), Some(DEFAULT_START_BYTE));
    assert_eq!(read(&mut b, 300), None);
    // A link without a call byte sends none.
    let mut c = PtyLink::open().unwrap();
    let mut silent = quiet(&c);
    silent.call_byte = None;
    ingest.add_link(silent);
    assert_eq!(read(&mut c, 5000), Some(DEFAULT_START_BYTE));
    // A link that reconnects after 1 s of silence: the call once, then on each
    // reconnect the start byte alone.
    let mut d = PtyLink::open().unwrap();
    let d_path = d.path().to_string_lossy().into_owned();
    ingest.add_link(LinkConfig::new(d_path).with_silence_timeout(Some(Duration::from_secs(1))));
    assert_eq!(read(&mut d, 5000), Some(DEFAULT_START_BYTE));
    ingest.call_for_calibration();
    for pty in [&mut a, &mut b, &mut d] {
        assert_eq!(read(pty, 2000), Some(CALIBRATION_CALL_BYTE));
    }
    assert_eq!(read(&mut c, 500), None);
    for pty in [&mut a, &mut b] {
        assert_eq!(read(pty, 300), None);
    }
    assert_eq!(read(&mut d, 3000), Some(DEFAULT_START_BYTE));
    assert_eq!(read(&mut d, 4000), Some(DEFAULT_START_BYTE));
    // Links whose ports appear only after a call: the one that connects soon after it
    // sends it after its start byte; the one that connects after CALL_LIFETIME does not
    // (the call was for a calibration long begun).
    let (soon, later) = (temp_link_path("call-soon"), temp_link_path("call-later"));
    for path in [&soon, &later] {
        let _ = std::fs::remove_file(path);
        ingest.add_link(
            LinkConfig::new(path.to_string_lossy().into_owned()).with_silence_timeout(None),
        );
    }
    ingest.call_for_calibration();
    let mut f = PtyLink::open().unwrap();
    f.symlink_at(&soon, &[]).unwrap();
    assert_eq!(read(&mut f, 5000), Some(DEFAULT_START_BYTE));
    assert_eq!(read(&mut f, 1000), Some(CALIBRATION_CALL_BYTE));
    std::thread::sleep(CALL_LIFETIME + Duration::from_millis(300));
    let mut g = PtyLink::open().unwrap();
    g.symlink_at(&later, &[]).unwrap();
    assert_eq!(read(&mut g, 5000), Some(DEFAULT_START_BYTE));
    assert_eq!(read(&mut g, 500), None);
    for path in [&soon, &later] {
        let _ = std::fs::remove_file(path);
    }
}

#[test]
fn garbage_at_the_wrong_baud_rate_is_reported() {
    let mut pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(path));
    assert!(pty.wait_for_start(Duration::from_secs(5)).is_some());
    // What 115200-baud text looks like when read at the wrong rate: high-bit noise, no newlines.
    let noise: Vec<u8> = (0..2000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8 | 0x80)
        .collect();
    pty.write_all(&noise).unwrap();
    let mut events = Vec::new();
    assert!(wait_until(Duration::from_secs(3), || {
        drain(&ingest, &mut events);
        events
            .iter()
            .any(|e| matches!(e, LinkEvent::GarbageOnly { .. }))
    }));
    let LinkEvent::GarbageOnly { hint, .. } = events
        .iter()
        .find(|e| matches!(e, LinkEvent::GarbageOnly { .. }))
        .unwrap()
    else {
        unreachable!()
    };
    assert!(hint.contains("wrong baud rate"), "{hint}");
    assert!(stats_of(&ingest).garbage_only);
}

#[test]
fn a_missing_port_is_named_once_and_other_links_keep_running() {
    let pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    let writer = sensor_pair(pty, Protocol::Text, 100.0, None, stop.clone());
    let mut ingest = Ingest::new(IngestConfig::default());
    let missing = ingest.add_link(LinkConfig::new("/dev/does-not-exist-mocap"));
    ingest.add_link(LinkConfig::new(path));
    let mut events = Vec::new();
    std::thread::sleep(Duration::from_millis(1500));
    let samples = drain(&ingest, &mut events);
    assert!(samples > 100, "the good link must keep running: {samples}");
    let failures: Vec<_> = events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Failed { link, .. } if *link == missing))
        .collect();
    assert_eq!(
        failures.len(),
        1,
        "reported once despite retries: {events:?}"
    );
    let LinkEvent::Failed { error, .. } = failures[0] else {
        unreachable!()
    };
    assert!(matches!(error, LinkError::NotFound { .. }), "{error:?}");
    assert!(error.to_string().contains("no such port"), "{error}");
    assert!(ingest.remove_link(missing));
    // A path that is no serial port (the OS says "Not a typewriter") is named so.
    let file = std::env::temp_dir().join(format!("mocap-not-a-port-{}", std::process::id()));
    std::fs::write(&file, "").unwrap();
    let plain = ingest.add_link(LinkConfig::new(file.to_string_lossy()));
    assert!(wait_until(Duration::from_secs(3), || {
        drain(&ingest, &mut events);
        events
            .iter()
            .any(|e| matches!(e, LinkEvent::Failed { link, .. } if *link == plain))
    }));
    let Some(LinkEvent::Failed { error, .. }) = events
        .iter()
        .find(|e| matches!(e, LinkEvent::Failed { link, .. } if *link == plain))
    else {
        unreachable!()
    };
    assert!(error.to_string().contains("not a serial port"), "{error}");
    assert!(ingest.remove_link(plain));
    std::fs::remove_file(&file).unwrap();
    assert_eq!(ingest.stats().len(), 1);
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
}

#[test]
fn a_link_that_stays_open_but_goes_silent_is_reported_and_reopened() {
    // A Bluetooth peer gone without hanging up: the port stays open, nothing arrives.
    let mut pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(path)); // default: reopen after 2 s of silence
    assert_eq!(
        pty.wait_for_start(Duration::from_secs(5)),
        Some(mocap_ingest::DEFAULT_START_BYTE)
    );
    let line = |n: u32, wire: &mut Vec<u8>| {
        text::encode_line(
            SensorId(b'm'),
            Quat::from_rotation_y(n as f32 * 0.01),
            2,
            wire,
        )
    };
    let mut wire = Vec::new();
    for n in 0..50 {
        wire.clear();
        line(n, &mut wire);
        pty.write_all(&wire).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    // Silence. The host must notice, say why, reopen the port and send the start byte again.
    let silent_since = Instant::now();
    assert!(
        pty.wait_for_start(Duration::from_secs(5)).is_some(),
        "no start byte after the silence"
    );
    let noticed = silent_since.elapsed();
    assert!(
        noticed >= Duration::from_millis(1900) && noticed < Duration::from_millis(3000),
        "reopened after {noticed:?} of silence"
    );
    for n in 50..100 {
        wire.clear();
        line(n, &mut wire);
        pty.write_all(&wire).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut events = Vec::new();
    assert!(wait_until(Duration::from_secs(2), || {
        drain(&ingest, &mut events);
        stats_of(&ingest)
            .sensors
            .first()
            .is_some_and(|s| s.samples >= 95)
    }));
    let stats = stats_of(&ingest);
    assert_eq!(stats.state, LinkState::Connected);
    assert_eq!(stats.reconnects, 1);
    let lost: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Lost { error, .. } => Some(error),
            _ => None,
        })
        .collect();
    assert_eq!(lost.len(), 1, "{events:?}");
    assert!(matches!(lost[0], LinkError::Silent { .. }), "{lost:?}");
    assert!(lost[0].to_string().contains("silent for 2."), "{}", lost[0]);
    let connected = events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Connected { .. }))
        .count();
    assert_eq!(connected, 2, "{events:?}");
}

/// A Bluetooth-like link: samples taken every 10 ms reach the pseudo-terminal up to 20 ms
/// late and several at once (each waits for the one before it). Their arrival times are
/// off by that much; the times they were taken at, from the binary frames' device clock,
/// keep the sensor's 10 ms spacing.
#[test]
fn a_jittery_bursty_link_keeps_the_times_its_samples_were_taken() {
    let mut pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(path).with_protocol(Protocol::Binary));
    let writer = std::thread::spawn(move || {
        assert!(pty.wait_for_start(Duration::from_secs(10)).is_some());
        let t0 = Instant::now();
        let mut seed = 99u64;
        let mut last = Duration::ZERO;
        for k in 0..300u32 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let late = Duration::from_micros((seed >> 33) % 20_000);
            let taken = Duration::from_millis(u64::from(k) * 10);
            let arrival = (taken + late).max(last);
            last = arrival;
            if let Some(wait) = (t0 + arrival).checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            let mut frame = Vec::new();
            binary::encode_frame(
                &DecodedSample {
                    sensor: SensorId(b'm'),
                    sequence: Some(k as u8),
                    device_time_us: Some(1_000_000 + k * 10_000),
                    payload: Payload::Orientation(Quat::from_rotation_y(k as f32 * 0.01)),
                },
                &mut frame,
            );
            pty.write_all(&frame).unwrap();
        }
        pty
    });
    let mut samples = Vec::new();
    let end = Instant::now() + Duration::from_secs(10);
    while samples.len() < 298 && Instant::now() < end {
        if let Ok(IngestEvent::Sample(s)) =
            ingest.receiver().recv_timeout(Duration::from_millis(100))
        {
            samples.push(s);
        }
    }
    drop(writer.join().unwrap());
    // The first two are withheld until a third confirms the new sensor id.
    assert!(samples.len() >= 290, "{} samples", samples.len());
    let device =
        |s: &mocap_ingest::ReceivedSample| f64::from(s.sample.device_time_us.unwrap()) * 1e-6;
    // How far each time is from the sensor's clock, against the first sample's; the
    // spread of that over the samples after the first second (the window has seen the
    // link's fastest delivery by then).
    let first = &samples[0];
    let spread = |time: &dyn Fn(&mocap_ingest::ReceivedSample) -> Instant| {
        let offsets: Vec<f64> = samples
            .iter()
            .filter(|s| device(s) - device(first) >= 1.0)
            .map(|s| {
                time(s).duration_since(time(first)).as_secs_f64() - (device(s) - device(first))
            })
            .collect();
        let max = offsets.iter().copied().fold(f64::MIN, f64::max);
        let min = offsets.iter().copied().fold(f64::MAX, f64::min);
        max - min
    };
    let worst_arrival = spread(&|s| s.host_time);
    let worst_taken = spread(&|s| s.sample_time);
    assert!(samples.iter().all(|s| s.sample_time <= s.host_time));
    println!(
        "arrivals spread {worst_arrival:.4} s about the sensor's clock, taken times {worst_taken:.4} s"
    );
    assert!(
        worst_arrival > 0.01,
        "the link was not jittery: arrivals spread {worst_arrival} s"
    );
    assert!(
        worst_taken < 0.003,
        "taken times spread {worst_taken} s about the sensor's clock (arrivals {worst_arrival} s)"
    );
}

/// What a port holds from before a connection (a sensor that kept streaming to a host
/// that left) is thrown away when the link opens: a new host starts with the lines after
/// its start byte, not with a burst of stale samples.
#[test]
fn lines_left_from_before_the_connection_are_not_taken() {
    let mut pty = PtyLink::open().unwrap();
    let mut stale = Vec::new();
    for _ in 0..200 {
        text::encode_line(SensorId(b'x'), Quat::IDENTITY, 2, &mut stale);
    }
    pty.write_all(&stale).unwrap();
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(pty.path().to_string_lossy()));
    // The sensor answers the start byte, as the firmware does, with lines of its own.
    assert_eq!(
        pty.wait_for_start(Duration::from_secs(5)),
        Some(DEFAULT_START_BYTE)
    );
    let mut fresh = Vec::new();
    for _ in 0..20 {
        text::encode_line(SensorId(b'm'), Quat::IDENTITY, 2, &mut fresh);
    }
    pty.write_all(&fresh).unwrap();
    let mut ids = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) && ids.len() < 18 {
        for e in ingest.receiver().try_iter() {
            if let IngestEvent::Sample(s) = e {
                ids.push(s.sample.sensor.0);
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        ids.iter().all(|&id| id == b'm'),
        "{} stale lines taken",
        ids.iter().filter(|&&id| id == b'x').count()
    );
    // The first two wait for a third to confirm a new sensor id, and are dropped.
    assert_eq!(ids.len(), 18, "{ids:?}");
}
