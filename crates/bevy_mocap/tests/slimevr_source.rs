//! `MocapSource::slimevr` beyond accuracy: link numbering (named by a map before the
//! tracker is heard from, or discovered), stale and return in `SensorReadings` like a
//! serial sensor, and a busy port reported without a panic. Emulated trackers
//! (`mocap_ingest::slimevr::emulator`) on ephemeral ports; every step waits for the
//! server's counters, not for time.

mod common;

use bevy_mocap::prelude::*;
use mocap_core::sample::SensorId;
use mocap_core::skeleton::Joint;
use mocap_core::solve::SensorKey;
use mocap_ingest::slimevr::emulator::{EmulatedTracker, simulated_mac};
use mocap_record::sensor_map::parse_sensor_map_entries;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

fn received(app: &bevy_app::App) -> u64 {
    app.world()
        .resource::<MocapLinks>()
        .slimevr_stats()
        .map_or(0, |s| {
            s.trackers
                .iter()
                .flat_map(|t| &t.sensors)
                .map(|x| x.samples)
                .sum()
        })
}

fn connect(trackers: &mut [EmulatedTracker]) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !trackers.iter().all(EmulatedTracker::is_connected) {
        assert!(Instant::now() < deadline, "trackers did not connect");
        for t in trackers.iter_mut() {
            t.poll(Instant::now()).unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Sends one orientation from each of `trackers` and updates the app once they are in.
fn send_and_update(app: &mut bevy_app::App, trackers: &mut [EmulatedTracker], sent: &mut u64) {
    let q = [0.0, 0.0, 0.0, 1.0];
    for t in trackers.iter_mut() {
        t.poll(Instant::now()).unwrap();
        t.send_rotations(&[(0, q)]).unwrap();
        *sent += 1;
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    while received(app) < *sent {
        assert!(Instant::now() < deadline, "samples not received");
        std::thread::sleep(Duration::from_micros(300));
    }
    // A counted sample is on the channel at once or just after: update until the
    // readings have it.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        app.update();
        let readings = app.world().resource::<SensorReadings>();
        let total: u64 = readings.iter().map(|(_, s)| s.samples).sum();
        if total >= *sent {
            break;
        }
        assert!(Instant::now() < deadline, "samples not drained");
        std::thread::sleep(Duration::from_micros(300));
    }
}

#[test]
fn trackers_get_links_by_map_then_discovery_and_turn_stale_and_back() {
    // The SlimeVR source is the only one: its trackers are numbered from link 0.
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::slimevr(0)),
        60.0,
    );
    app.update();
    let (a, b) = (simulated_mac(0), simulated_mac(1));
    // A map names tracker B first: it gets link 0 before it is heard from.
    let text = format!(
        "[[sensor]]\nslimevr = \"{b}/0\"\nbone = \"Head\"\n\
         [[sensor]]\nslimevr = \"{a}\"\nbone = \"Chest\"\n"
    );
    let entries = parse_sensor_map_entries(&text, "map.toml").unwrap();
    let map = app
        .world_mut()
        .resource_mut::<MocapLinks>()
        .resolve_sensor_map(entries, "map.toml")
        .unwrap();
    let key = |link| SensorKey {
        link,
        id: SensorId(0),
    };
    assert_eq!(map.bindings[0].key, key(0));
    assert_eq!(map.bindings[0].joint, Joint::Head);
    assert_eq!(map.bindings[1].key, key(1));
    let port = app
        .world()
        .resource::<MocapLinks>()
        .slimevr_addr()
        .unwrap()
        .port();
    let server = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
    // A third tracker nobody named: discovered, link 2.
    let c = simulated_mac(2);
    let mut trackers: Vec<_> = [a, b, c]
        .iter()
        .map(|&m| EmulatedTracker::new(m, &[0], server).unwrap())
        .collect();
    connect(&mut trackers);
    let mut sent = 0;
    send_and_update(&mut app, &mut trackers, &mut sent);
    {
        let links = app.world().resource::<MocapLinks>();
        assert_eq!(links.slimevr_trackers(), &[(b, 0), (a, 1), (c, 2)]);
        assert_eq!(links.link_name(2), Some(format!("slimevr/{c}").as_str()));
        let s = links.slimevr_sensor(key(2)).unwrap();
        assert_eq!((s.mac, s.imu), (c, 0));
    }
    let readings = app.world().resource::<SensorReadings>();
    for l in 0..3 {
        assert!(!readings.get(key(l)).unwrap().stale, "link {l}");
    }

    // Tracker C goes quiet for 40 frames (0.67 s of app time, past `stale_after`).
    let (mut live, mut quiet) = (trackers, Vec::new());
    quiet.push(live.pop().unwrap());
    for _ in 0..40 {
        send_and_update(&mut app, &mut live, &mut sent);
    }
    let readings = app.world().resource::<SensorReadings>();
    assert!(
        readings.get(key(2)).unwrap().stale,
        "a silent tracker is stale"
    );
    assert!(!readings.get(key(0)).unwrap().stale);
    // It comes back, on the same link.
    live.append(&mut quiet);
    send_and_update(&mut app, &mut live, &mut sent);
    let readings = app.world().resource::<SensorReadings>();
    assert!(!readings.get(key(2)).unwrap().stale, "back when it sends");
    assert_eq!(
        app.world()
            .resource::<MocapLinks>()
            .slimevr_trackers()
            .len(),
        3
    );
}

#[test]
fn a_busy_port_is_reported_and_the_app_runs() {
    let busy = UdpSocket::bind("0.0.0.0:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::slimevr(port)),
        60.0,
    );
    app.update();
    app.update();
    let links = app.world().resource::<MocapLinks>();
    assert!(links.slimevr_addr().is_none());
    let errors = links.source_errors();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains(&port.to_string()), "{}", errors[0]);
    // Maps naming trackers still resolve (the source is configured, just not listening).
    let mut app_links = app.world_mut().resource_mut::<MocapLinks>();
    let entries = parse_sensor_map_entries(
        "[[sensor]]\nslimevr = \"02:00:00:00:00:01\"\nbone = \"Head\"\n",
        "m",
    )
    .unwrap();
    assert!(app_links.resolve_sensor_map(entries, "m").is_ok());
}

#[test]
fn a_map_naming_slimevr_sensors_without_a_slimevr_source_is_refused() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.update();
    let entries = parse_sensor_map_entries(
        "[[sensor]]\nslimevr = \"02:00:00:00:00:01/1\"\nbone = \"Head\"\n",
        "m.toml",
    )
    .unwrap();
    let err = app
        .world_mut()
        .resource_mut::<MocapLinks>()
        .resolve_sensor_map(entries, "m.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("m.toml: sensor #1: no SlimeVR source"),
        "{err}"
    );
}
