//! `record --slimevr [--udp-port 6969] [--map FILE | --assign MAC/IMU=BONE …]`: a take of SlimeVR
//! trackers, through the same [`TakeSession`] as serial links: host fusion does nothing
//! (trackers send fused orientations, `sensor → sensor-world`, Z up, exactly our
//! readings), the timed calibration (T-pose, then ski pose) solves mountings and
//! headings, then the recorder writes the take.
//!
//! **Which sensor is which bone.** A sensor is (tracker MAC, IMU id). With `--assign
//! aa:bb:cc:dd:ee:ff/0=Head` (IMU id optional, default 0; repeat per sensor) exactly the
//! assigned sensors are used and others are ignored. Without it, sensors take the thesis
//! layout's bones in the order their first orientation arrives (head, chest, left/right
//! upper arm, …, as `mocap_core::skeleton::SensorPreset::Thesis10` lists them): switch
//! trackers on one by one in that order. Each assignment is printed.
//!
//! **Keeping an assignment.** Discovery order only means something while trackers are
//! switched on one by one: trackers that are already on when a take starts come back in
//! any order. `--map FILE` keeps it: a sensor map (`mocap_record::sensor_map`, the format
//! the demo's sensor panel saves) whose `slimevr = "MAC/IMU"` entries assign exactly
//! like `--assign`; if FILE does not exist yet, sensors take bones in discovery order
//! and, once calibrated, that assignment is written to FILE (a new file, written whole or
//! not at all, never over one that appeared meanwhile), so the same command keeps it from
//! then on. A take in discovery order without `--map` says so once calibrated. With a map
//! or `--assign`, a sensor they do not name is ignored, and said so once.
//!
//! **The calibration call.** When the calibration starts, and again on each retry, every
//! tracker connected then gets a vibrate packet (`SlimeServer::call_for_calibration`):
//! real firmware ignores it, `mocap simulate --slimevr`'s actor does the poses again.
//!
//! The calibration countdown starts with the first orientation received (`--countdown`,
//! default 3 s); frame 0 is when the calibration ends.

use super::{
    Display, Ended, Rates, RecordArgs, calibration_settings, ended, finish, frames_for,
    note_frame0, on_session_event, overdue, recorder_events, recorder_settings, status_line,
};
use crate::cmd::UsageError;
use anyhow::bail;
use mocap_core::fusion::FilterKind;
use mocap_core::sample::SensorId;
use mocap_core::skeleton::{Joint, SensorPreset, Skeleton};
use mocap_core::solve::{BodyMap, SensorBinding, SensorKey};
use mocap_ingest::slimevr::Mac;
use mocap_ingest::slimevr::{SlimeConfig, SlimeEvent, SlimeSensorId, SlimeServer, TrackerEvent};
use mocap_record::files::Existing;
use mocap_record::sensor_map::{MapEntry, MapSensor, SlimeSensorName};
use mocap_record::{TakeSession, TakeStart};
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The SlimeVR server's port, where trackers look for a server.
const DEFAULT_UDP_PORT: u16 = 6969;

/// Reads `aa:bb:cc:dd:ee:ff[/imu]` (the parser sensor maps use too).
pub(crate) fn parse_sensor(s: &str) -> Result<SlimeSensorId, String> {
    s.parse::<SlimeSensorId>().map_err(|e| e.to_string())
}

/// One `--assign SENSOR=BONE`.
pub(crate) fn parse_assignment(s: &str) -> Result<(SlimeSensorId, Joint), String> {
    let (sensor, bone) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected MAC/IMU=BONE, e.g. 02:6d:6f:63:00:00/0=Head"))?;
    let joint = bone.parse::<Joint>().map_err(|e| e.to_string())?;
    Ok((parse_sensor(sensor)?, joint))
}

/// Sensor → key assignment, fixed (`--assign`) or in discovery order.
struct Assigner {
    map: BodyMap,
    keys: HashMap<SlimeSensorId, SensorKey>,
    fixed: bool,
    next: usize,
    full_warned: bool,
    /// Sensors a fixed assignment does not name, told once each (at most 64 remembered).
    unnamed: Vec<SlimeSensorId>,
}

impl Assigner {
    /// `assign`: each sensor's bone and name; empty: discovery order.
    fn new(assign: &[(SlimeSensorId, Joint, String)]) -> anyhow::Result<Assigner> {
        if assign.is_empty() {
            return Ok(Assigner {
                map: BodyMap::from_preset(SensorPreset::Thesis10),
                keys: HashMap::new(),
                fixed: false,
                next: 0,
                full_warned: false,
                unnamed: Vec::new(),
            });
        }
        let mut map = BodyMap::default();
        let mut keys = HashMap::new();
        for (i, (sensor, joint, name)) in assign.iter().enumerate() {
            let key = SensorKey {
                link: i as u16,
                id: SensorId(b'm'),
            };
            if keys.insert(*sensor, key).is_some() {
                return Err(UsageError(format!("{sensor} is assigned twice")).into());
            }
            map.bindings.push(SensorBinding {
                key,
                joint: *joint,
                name: name.clone(),
            });
        }
        map.validate().map_err(|e| UsageError(e.to_string()))?;
        Ok(Assigner {
            map,
            keys,
            fixed: true,
            next: 0,
            full_warned: false,
            unnamed: Vec::new(),
        })
    }

    /// The key of `sensor`, assigning the next free bone to a new one (discovery order).
    fn key(&mut self, sensor: SlimeSensorId, display: &mut Display) -> Option<SensorKey> {
        if let Some(k) = self.keys.get(&sensor) {
            return Some(*k);
        }
        if self.fixed {
            if self.unnamed.len() < 64 && !self.unnamed.contains(&sensor) {
                self.unnamed.push(sensor);
                display.event(&format!(
                    "warning: {sensor} sends, but no bone is assigned to it: ignored"
                ));
            }
            return None;
        }
        let Some(binding) = self.map.bindings.get(self.next) else {
            if !self.full_warned {
                self.full_warned = true;
                display.event(&format!(
                    "warning: every bone has a sensor; {sensor} (and any further one) is ignored"
                ));
            }
            return None;
        };
        self.next += 1;
        self.keys.insert(sensor, binding.key);
        display.event(&format!("{sensor} → {} ({})", binding.joint, binding.name));
        Some(binding.key)
    }

    /// The assignment as sensor-map entries, in the bones' order (bones without a sensor
    /// yet are left out).
    fn entries(&self) -> Vec<MapEntry> {
        self.map
            .bindings
            .iter()
            .filter_map(|b| {
                let (sensor, _) = self.keys.iter().find(|(_, k)| **k == b.key)?;
                Some(MapEntry {
                    sensor: MapSensor::SlimeVr(SlimeSensorName {
                        mac: sensor.mac.0,
                        imu: sensor.imu,
                    }),
                    joint: b.joint,
                    name: b.name.clone(),
                })
            })
            .collect()
    }
}

/// The assignments of the sensor map at `path` (each entry must name a tracker).
fn map_assignments(path: &Path) -> anyhow::Result<Vec<(SlimeSensorId, Joint, String)>> {
    let entries = mocap_record::sensor_map::load_sensor_map_entries(path)
        .map_err(|e| UsageError(format!("--map {e}")))?;
    if entries.is_empty() {
        return Err(UsageError(format!(
            "--map {}: the sensor map names no sensor",
            path.display()
        ))
        .into());
    }
    entries
        .into_iter()
        .map(|e| match e.sensor {
            MapSensor::SlimeVr(s) => Ok((
                SlimeSensorId {
                    mac: Mac(s.mac),
                    imu: s.imu,
                },
                e.joint,
                e.name,
            )),
            MapSensor::Key(k) => Err(UsageError(format!(
                "--map {}: its {} entry names {k} (a link and a sensor letter); with --slimevr each entry names a tracker, slimevr = \"MAC/IMU\"",
                path.display(),
                e.joint
            ))
            .into()),
        })
        .collect()
}

/// Writes the learnt assignment to `path`: whole or not at all, and never over a file
/// that appeared meanwhile; a failure is told and the take goes on.
fn save_map(path: &Path, entries: &[MapEntry], display: &mut Display) {
    let text = mocap_record::sensor_map::sensor_map_entries_to_toml(entries);
    let written = mocap_record::files::write_atomically(path, Existing::Refuse, text.as_bytes());
    match written {
        Ok(()) => display.event(&format!(
            "saved which tracker is which bone to {}: record with --map {} again to keep it",
            path.display(),
            path.display()
        )),
        Err(e) => display.event(&format!(
            "warning: could not write the sensor map {}: {e} (the take goes on)",
            path.display()
        )),
    }
}

/// `map_exists`: whether `--map` names a file to read (checked as an input with the other
/// paths) or one to write once calibrated (checked as an output).
pub(super) fn run(
    args: &RecordArgs,
    map_exists: bool,
    filter: FilterKind,
    interrupted: &AtomicBool,
) -> anyhow::Result<Ended> {
    let (assign, learn_map) = match args.map.as_deref() {
        Some(path) if map_exists => (map_assignments(path)?, None),
        Some(path) => (Vec::new(), Some(path)),
        None => (
            args.assign
                .iter()
                .map(|a| parse_assignment(a).map(|(s, j)| (s, j, s.to_string())))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| UsageError(format!("--assign {e}")))?,
            None,
        ),
    };
    let mut assigner = Assigner::new(&assign).map_err(|e| {
        anyhow::Error::from(UsageError(match &args.map {
            Some(path) => format!("--map {}: {e}", path.display()),
            None => format!("--assign: {e}"),
        }))
    })?;
    if let Some(path) = args.map.as_deref().filter(|_| learn_map.is_none()) {
        eprintln!("trackers' bones from {}:", path.display());
        for e in assigner.entries() {
            if let MapSensor::SlimeVr(s) = e.sensor {
                eprintln!("  {s} = {} ({})", e.joint, e.name);
            }
        }
    }
    let mut calibrated = false;
    let server = SlimeServer::start(SlimeConfig::on_port(
        args.udp_port.unwrap_or(DEFAULT_UDP_PORT),
    ))?;
    let skeleton = Skeleton::humanoid(args.height)?;
    let frames = args.duration.map(|d| frames_for(d, args.fps));
    let mut display = Display::new();
    eprintln!(
        "listening for SlimeVR trackers on UDP {} ({} bones to fill); the calibration starts with the first orientation",
        server.local_addr(),
        assigner.map.bindings.len()
    );
    let mut pending_settings = Some(recorder_settings(args, skeleton, frames));
    let mut session: Option<(TakeSession, Instant)> = None;
    let mut failures = 0;
    let mut rates = Rates::default();
    let (mut frame0, mut last_reading, mut silent) = (None, 0.0f64, false);
    loop {
        if interrupted.load(Ordering::Relaxed) {
            break;
        }
        let mut events = Vec::new();
        if let Ok(e) = server.receiver().recv_timeout(Duration::from_millis(50)) {
            events.push(e);
            events.extend(server.receiver().try_iter());
        }
        for e in events {
            match e {
                SlimeEvent::Sample(s) => {
                    let Some(key) = assigner.key(s.sensor, &mut display) else {
                        continue;
                    };
                    if session.is_none()
                        && let Some(settings) = pending_settings.take()
                    {
                        display.event(
                            "stand in a T-pose (arms out to the sides, palms down, feet together) and hold still",
                        );
                        session = Some((
                            TakeSession::new(
                                assigner.map.clone(),
                                calibration_settings(args, 3.0),
                                filter,
                                settings,
                                TakeStart::AfterCalibration,
                                0.0,
                            )
                            .with_smoothing(args.smoothing()),
                            s.host_time,
                        ));
                        // Trackers that are already on may find a wearer in the middle
                        // of something: call for the poses (a vibrate to every tracker).
                        server.call_for_calibration();
                    }
                    if let Some((session, start)) = &mut session {
                        let t = s.host_time.saturating_duration_since(*start).as_secs_f64();
                        last_reading = last_reading.max(t);
                        rates.add(key, t);
                        session.push(key, t, &s.sample);
                    }
                }
                SlimeEvent::Tracker(TrackerEvent::Connected { mac, addr, again }) => {
                    display.event(&format!(
                        "tracker {mac} {} from {addr}",
                        if again { "reconnected" } else { "connected" }
                    ))
                }
                SlimeEvent::Tracker(TrackerEvent::Stale { mac }) => {
                    display.event(&format!("warning: tracker {mac} went silent"))
                }
                SlimeEvent::Tracker(TrackerEvent::Returned { mac }) => {
                    display.event(&format!("tracker {mac} is back"))
                }
                SlimeEvent::Tracker(TrackerEvent::Acceleration { .. }) => {}
            }
        }
        let Some((session, start)) = &mut session else {
            continue;
        };
        let now = start.elapsed().as_secs_f64();
        let event = session.update(now)?;
        note_frame0(&event, &mut frame0);
        if on_session_event(event, &mut display, true)? {
            failures += 1;
            if failures >= 3 {
                bail!("calibration failed three times; check the trackers and the poses");
            }
            server.call_for_calibration();
        }
        session.end_frame();
        if !calibrated && session.recorder().is_some() {
            calibrated = true;
            match learn_map {
                Some(path) => save_map(path, &assigner.entries(), &mut display),
                None if !assigner.fixed => display.event(
                    "the trackers took their bones in the order they were discovered; to keep this assignment, record with --map FILE (it is saved there the first time)",
                ),
                None => {}
            }
        }
        if let Some(r) = session.recorder()
            && let Some(outcome) = recorder_events(r, &mut display)?
        {
            display.finish();
            return Ok(Ended::Done(outcome));
        }
        if frame0.is_some_and(|t0| overdue(args, t0, last_reading, now)) {
            silent = true;
            break;
        }
        let stats = server.stats();
        let dropped = stats.errors.total()
            + stats.queue_dropped
            + stats
                .trackers
                .iter()
                .map(|t| t.lost + t.errors.total())
                .sum::<u64>();
        display.progress(&status_line(session, now, args.fps, &rates, dropped, None));
    }
    match session {
        Some((session, _)) => finish(session, &mut display).map(|s| ended(args, silent, s)),
        None => {
            display.finish();
            Err(crate::cmd::Interrupted(
                "stopped before any tracker sent an orientation: nothing was recorded",
            )
            .into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignments_parse() {
        let (s, j) = parse_assignment("02:6D:6f:63:00:0a/1=LeftUpperArm").unwrap();
        assert_eq!(s.to_string(), "02:6d:6f:63:00:0a/1");
        assert_eq!(j, Joint::LeftUpperArm);
        assert_eq!(parse_assignment("02:6d:6f:63:00:0a=head").unwrap().0.imu, 0);
        assert!(parse_assignment("02:6d:6f:63:00=Head").is_err());
        assert!(parse_assignment("02:6d:6f:63:00:0a/x=Head").is_err());
        assert!(parse_assignment("02:6d:6f:63:00:0a/0=Tail").is_err());
        assert!(parse_assignment("02:6d:6f:63:00:0a").is_err());
    }
}
