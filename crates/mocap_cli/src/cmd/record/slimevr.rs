//! `record --slimevr [--udp-port 6969] [--assign MAC/IMU=BONE …]`: a take of SlimeVR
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
//! The calibration countdown starts with the first orientation received (`--countdown`,
//! default 3 s); frame 0 is when the calibration ends.

use super::{
    Display, Rates, RecordArgs, calibration_settings, finish, frames_for, on_session_event,
    recorder_events, recorder_settings, status_line,
};
use crate::cmd::UsageError;
use anyhow::bail;
use mocap_core::fusion::FilterKind;
use mocap_core::sample::SensorId;
use mocap_core::skeleton::{Joint, SensorPreset, Skeleton};
use mocap_core::solve::{BodyMap, SensorBinding, SensorKey};
use mocap_ingest::slimevr::{SlimeConfig, SlimeEvent, SlimeSensorId, SlimeServer, TrackerEvent};
use mocap_record::{TakeSession, TakeStart, TakeSummary};
use std::collections::HashMap;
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
}

impl Assigner {
    fn new(assign: &[(SlimeSensorId, Joint)]) -> anyhow::Result<Assigner> {
        if assign.is_empty() {
            return Ok(Assigner {
                map: BodyMap::from_preset(SensorPreset::Thesis10),
                keys: HashMap::new(),
                fixed: false,
                next: 0,
                full_warned: false,
            });
        }
        let mut map = BodyMap::default();
        let mut keys = HashMap::new();
        for (i, (sensor, joint)) in assign.iter().enumerate() {
            let key = SensorKey {
                link: i as u16,
                id: SensorId(b'm'),
            };
            if keys.insert(*sensor, key).is_some() {
                return Err(UsageError(format!("--assign names {sensor} twice")).into());
            }
            map.bindings.push(SensorBinding {
                key,
                joint: *joint,
                name: sensor.to_string(),
            });
        }
        map.validate()
            .map_err(|e| UsageError(format!("--assign: {e}")))?;
        Ok(Assigner {
            map,
            keys,
            fixed: true,
            next: 0,
            full_warned: false,
        })
    }

    /// The key of `sensor`, assigning the next free bone to a new one (discovery order).
    fn key(&mut self, sensor: SlimeSensorId, display: &mut Display) -> Option<SensorKey> {
        if let Some(k) = self.keys.get(&sensor) {
            return Some(*k);
        }
        if self.fixed {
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
}

pub(super) fn run(
    args: &RecordArgs,
    filter: FilterKind,
    interrupted: &AtomicBool,
) -> anyhow::Result<TakeSummary> {
    let assign = args
        .assign
        .iter()
        .map(|a| parse_assignment(a))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| UsageError(format!("--assign {e}")))?;
    let mut assigner = Assigner::new(&assign)?;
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
                    }
                    if let Some((session, start)) = &mut session {
                        let t = s.host_time.saturating_duration_since(*start).as_secs_f64();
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
        if on_session_event(session.update(now)?, &mut display, true)? {
            failures += 1;
            if failures >= 3 {
                bail!("calibration failed three times; check the trackers and the poses");
            }
        }
        session.end_frame();
        if let Some(r) = session.recorder()
            && let Some(outcome) = recorder_events(r, &mut display)?
        {
            display.finish();
            return Ok(outcome);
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
        Some((session, _)) => finish(session, &mut display),
        None => bail!("stopped before any tracker sent an orientation: nothing was recorded"),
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
