//! The calibration procedure as a state machine, driven by sample timestamps, so the
//! plugin, the headless recorder and tests run exactly the same steps.
//!
//! 1. **Countdown** ([`CalibrationSettings::countdown`], default 3 s): the person gets into
//!    the T-pose.
//! 2. **T-pose capture** (`capture`, 1 s): every sensor's orientation is averaged robustly
//!    (median centre, stray samples dropped: see [`super::capture`]); if one really moved
//!    more than `max_motion_deg`, the calibration fails and says which.
//! 3. With a second pose: **move** — waiting until most sensors have turned more than
//!    `moved_deg` from their T-pose (the person moves into the ski pose), then **settle** —
//!    waiting until every sensor has stayed within `still_deg` for `settle` seconds;
//!    fails after `second_pose_timeout`.
//! 4. **Second-pose capture** (`capture`), then the solve ([`super::calibrate`]).
//!
//! The "moved" and "still" checks of steps 3 use the same robust statistics over recent
//! samples, so one corrupted sample neither starts the second pose nor keeps it unsettled.
//!
//! Feed every sample with [`CalibrationSession::push`] in time order and call
//! [`CalibrationSession::update`] with the current time; it returns the result once.

use super::CalibrationError;
use super::calibrate::{Calibration, calibrate_t_pose_only, calibrate_two_pose};
use super::capture::{PoseCapture, RobustPose, median_rotation};
use super::map::{BodyMap, SensorKey};
use crate::frames::angle_between;
use crate::skeleton::{Skeleton, WorldPose};
use glam::Quat;
use std::collections::VecDeque;

/// Timings and thresholds of the procedure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationSettings {
    /// Seconds from the start to the T-pose capture.
    pub countdown: f64,
    /// Length of each capture, seconds.
    pub capture: f64,
    /// Largest deviation from the mean allowed during a capture, degrees.
    pub max_motion_deg: f32,
    /// Calibrate with the second pose (mounting yaw solved) or T-pose only.
    pub second_pose: bool,
    /// A sensor has "moved into the second pose" once it turned this far, degrees.
    pub moved_deg: f32,
    /// Fraction of sensors that must have moved.
    pub moved_fraction: f32,
    /// A sensor is still when it stays within this many degrees...
    pub still_deg: f32,
    /// ...for this many seconds.
    pub settle: f64,
    /// Give up waiting for the second pose after this many seconds.
    pub second_pose_timeout: f64,
    /// Fewest samples per sensor in a capture.
    pub min_samples: usize,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            countdown: 3.0,
            capture: 1.0,
            max_motion_deg: 4.0,
            second_pose: true,
            moved_deg: 20.0,
            moved_fraction: 0.6,
            still_deg: 2.0,
            settle: 0.5,
            second_pose_timeout: 15.0,
            min_samples: 10,
        }
    }
}

/// Where the procedure is, for a UI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CalibrationPhase {
    /// Get into the T-pose; `remaining` seconds until the capture.
    Countdown {
        /// Seconds left.
        remaining: f64,
    },
    /// Hold the T-pose.
    CaptureTPose {
        /// Seconds left.
        remaining: f64,
    },
    /// Move into the second pose.
    MoveToSecondPose,
    /// Hold the second pose still (waiting for every sensor to settle).
    Settle,
    /// Hold the second pose.
    CaptureSecondPose {
        /// Seconds left.
        remaining: f64,
    },
    /// Done (the result was returned).
    Done,
}

#[derive(Clone, Debug)]
enum State {
    Countdown,
    CaptureT { until: f64 },
    Move { since: f64 },
    Settle { since: f64 },
    CaptureSecond { until: f64 },
    Done,
}

/// One run of the procedure.
#[derive(Clone, Debug)]
pub struct CalibrationSession {
    settings: CalibrationSettings,
    map: BodyMap,
    t_world: WorldPose,
    second_world: WorldPose,
    started: f64,
    state: State,
    t_capture: PoseCapture,
    second_capture: PoseCapture,
    t_means: Vec<(SensorKey, Quat)>,
    recent: Vec<(SensorKey, VecDeque<(f64, Quat)>)>,
    latest_time: f64,
}

/// The model's segment orientations in the two calibration poses of `skeleton`: the
/// T-pose (its rest pose) and the ski pose ([`crate::sim::ski_pose`]), world frame. The one
/// place these are built: the plugin, the CLI sessions and re-solving all start from here.
pub fn model_poses(skeleton: &Skeleton) -> (WorldPose, WorldPose) {
    (
        skeleton.forward_kinematics(&skeleton.rest_pose()),
        skeleton.forward_kinematics(&crate::sim::ski_pose(skeleton)),
    )
}

impl CalibrationSession {
    /// Starts at time `now` for an actor with `skeleton`, with the model poses of
    /// [`model_poses`].
    pub fn for_skeleton(
        map: BodyMap,
        settings: CalibrationSettings,
        skeleton: &Skeleton,
        now: f64,
    ) -> CalibrationSession {
        let (t_world, second_world) = model_poses(skeleton);
        CalibrationSession::new(map, settings, t_world, second_world, now)
    }

    /// Starts at time `now` (seconds, the same clock as the samples). `t_world` and
    /// `second_world` are the model's segment orientations in the two poses.
    pub fn new(
        map: BodyMap,
        settings: CalibrationSettings,
        t_world: WorldPose,
        second_world: WorldPose,
        now: f64,
    ) -> Self {
        CalibrationSession {
            settings,
            map,
            t_world,
            second_world,
            started: now,
            state: State::Countdown,
            t_capture: PoseCapture::new(),
            second_capture: PoseCapture::new(),
            t_means: Vec::new(),
            recent: Vec::new(),
            latest_time: now,
        }
    }

    /// The phase at time `now`.
    pub fn phase(&self, now: f64) -> CalibrationPhase {
        match self.state {
            State::Countdown => CalibrationPhase::Countdown {
                remaining: (self.started + self.settings.countdown - now).max(0.0),
            },
            State::CaptureT { until } => CalibrationPhase::CaptureTPose {
                remaining: (until - now).max(0.0),
            },
            State::Move { .. } => CalibrationPhase::MoveToSecondPose,
            State::Settle { .. } => CalibrationPhase::Settle,
            State::CaptureSecond { until } => CalibrationPhase::CaptureSecondPose {
                remaining: (until - now).max(0.0),
            },
            State::Done => CalibrationPhase::Done,
        }
    }

    /// Feeds one sample (`sensor → sensor-world`) taken at `time`.
    pub fn push(&mut self, key: SensorKey, q: Quat, time: f64) {
        if !q.is_finite() || self.map.binding(key).is_none() {
            return;
        }
        self.latest_time = self.latest_time.max(time);
        // The T-pose window is fixed from the start, so samples count by their own time
        // even when a slow frame delivers the whole window before `update` sees it.
        let t_start = self.started + self.settings.countdown;
        match self.state {
            State::Countdown | State::CaptureT { .. }
                if time >= t_start && time < t_start + self.settings.capture =>
            {
                self.t_capture.add(key, q)
            }
            State::CaptureSecond { until } if time < until => self.second_capture.add(key, q),
            _ => {}
        }
        let window = self.settings.settle;
        let recent = match self.recent.iter_mut().find(|(k, _)| *k == key) {
            Some((_, r)) => r,
            None => {
                self.recent.push((key, VecDeque::new()));
                &mut self.recent.last_mut().expect("just pushed").1
            }
        };
        recent.push_back((time, q));
        while recent.front().is_some_and(|&(t, _)| time - t > window) {
            recent.pop_front();
        }
    }

    /// Advances to time `now`; returns the outcome once, when the procedure ends.
    pub fn update(&mut self, now: f64) -> Option<Result<Calibration, CalibrationError>> {
        let s = self.settings;
        let outcome = self.step(now, s);
        if outcome.is_some() {
            self.state = State::Done;
        }
        outcome
    }

    fn step(
        &mut self,
        now: f64,
        s: CalibrationSettings,
    ) -> Option<Result<Calibration, CalibrationError>> {
        match self.state {
            State::Countdown if now >= self.started + s.countdown => {
                self.state = State::CaptureT {
                    until: self.started + s.countdown + s.capture,
                };
                None
            }
            State::CaptureT { until } if now >= until => {
                let means = match self.t_capture.finish(
                    &self.map,
                    s.min_samples,
                    s.max_motion_deg.to_radians(),
                ) {
                    Ok(m) => m,
                    Err(e) => return Some(Err(e)),
                };
                if !s.second_pose {
                    return Some(calibrate_t_pose_only(&self.map, &means, &self.t_world));
                }
                self.t_means = means;
                self.state = State::Move { since: now };
                None
            }
            State::Move { since } => {
                if now - since > s.second_pose_timeout {
                    return Some(Err(CalibrationError::SecondPoseTimeout {
                        seconds: s.second_pose_timeout as f32,
                    }));
                }
                let moved = self
                    .t_means
                    .iter()
                    .filter(|(k, t)| {
                        self.current(*k)
                            .is_some_and(|q| angle_between(q, *t) > s.moved_deg.to_radians())
                    })
                    .count();
                if moved as f32 >= s.moved_fraction * self.t_means.len() as f32 {
                    self.state = State::Settle { since: now };
                }
                None
            }
            State::Settle { since } => {
                if now - since > s.second_pose_timeout {
                    return Some(Err(CalibrationError::SecondPoseTimeout {
                        seconds: s.second_pose_timeout as f32,
                    }));
                }
                let still = now - since >= s.settle
                    && self.map.bindings.iter().all(|b| self.still(b.key, now, s));
                if still {
                    self.state = State::CaptureSecond {
                        until: now + s.capture,
                    };
                }
                None
            }
            State::CaptureSecond { until } if now >= until => {
                let second = match self.second_capture.finish(
                    &self.map,
                    s.min_samples,
                    s.max_motion_deg.to_radians(),
                ) {
                    Ok(m) => m,
                    Err(e) => return Some(Err(e)),
                };
                Some(calibrate_two_pose(
                    &self.map,
                    &self.t_means,
                    &second,
                    &self.t_world,
                    &self.second_world,
                ))
            }
            _ => None,
        }
    }

    /// Where a sensor is now: the median of its samples of the last
    /// [`CURRENT_WINDOW`] seconds (one stray sample cannot say it moved).
    fn current(&self, key: SensorKey) -> Option<Quat> {
        let (_, r) = self.recent.iter().find(|(k, _)| *k == key)?;
        let &(newest, _) = r.back()?;
        let qs: Vec<Quat> = r
            .iter()
            .filter(|&&(t, _)| newest - t <= CURRENT_WINDOW)
            .map(|&(_, q)| q)
            .collect();
        Some(median_rotation(&qs))
    }

    /// Whether a sensor stayed within `still_deg` of its recent median over the settle
    /// window (90 % of its samples: stray samples do not count).
    fn still(&self, key: SensorKey, now: f64, s: CalibrationSettings) -> bool {
        let Some((_, r)) = self.recent.iter().find(|(k, _)| *k == key) else {
            return false;
        };
        let Some(&(oldest, _)) = r.front() else {
            return false;
        };
        if now - oldest < 0.8 * s.settle {
            return false;
        }
        let qs: Vec<Quat> = r.iter().map(|&(_, q)| q).collect();
        RobustPose::of(&qs, s.still_deg.to_radians()).spread < s.still_deg.to_radians()
    }
}

/// Span of samples whose median says where a sensor is now, seconds.
const CURRENT_WINDOW: f64 = 0.1;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::SensorId;
    use crate::skeleton::{Joint, Skeleton};
    use crate::solve::{SensorBinding, calibrate::vertical_twist};

    fn setup() -> (BodyMap, WorldPose, WorldPose) {
        let body = Skeleton::humanoid(1.75).unwrap();
        let map = BodyMap {
            bindings: vec![SensorBinding {
                key: SensorKey {
                    link: 0,
                    id: SensorId(b'm'),
                },
                joint: Joint::LeftUpperArm,
                name: "left_upper_arm".into(),
            }],
        };
        let t = body.forward_kinematics(&body.rest_pose());
        let ski = body.forward_kinematics(&crate::sim::ski_pose(&body));
        (map, t, ski)
    }

    /// A sensor on the left upper arm, mounted with `mount`, heading reference `psi`;
    /// the arm is at `arm` (bone_to_world).
    fn reading(arm: Quat, mount: Quat, psi: f32) -> Quat {
        let w = Quat::from_rotation_y(psi) * crate::frames::ZUP_TO_YUP;
        w.inverse() * arm * mount
    }

    #[test]
    fn the_procedure_follows_the_person_and_solves_mounting_and_heading() {
        let (map, t, ski) = setup();
        let key = map.bindings[0].key;
        let mount = Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.4, 0.5);
        let psi = 2.0;
        let settings = CalibrationSettings {
            countdown: 1.0,
            ..CalibrationSettings::default()
        };
        let mut session = CalibrationSession::new(map, settings, t, ski, 0.0);
        let arm_t = t.rotation(Joint::LeftUpperArm).unwrap();
        let arm_ski = ski.rotation(Joint::LeftUpperArm).unwrap();
        let mut result = None;
        let mut phases = Vec::new();
        for k in 0..1000 {
            let time = k as f64 * 0.01;
            // T-pose until 3 s, lowering the arm until 4 s, then held.
            let s = ((time - 3.0).clamp(0.0, 1.0)) as f32;
            session.push(key, reading(arm_t.slerp(arm_ski, s), mount, psi), time);
            phases.push(std::mem::discriminant(&session.phase(time)));
            if let Some(r) = session.update(time) {
                phases.push(std::mem::discriminant(&session.phase(time)));
                result = Some((time, r));
                break;
            }
        }
        let (done_at, result) = result.expect("finishes");
        let cal = result.unwrap();
        assert!((4.5..6.0).contains(&done_at), "{done_at}");
        let s = cal.sensors[0];
        assert!(angle_between(s.sensor_to_bone, mount) < 1e-3);
        assert!(angle_between(s.segment_to_world(reading(arm_ski, mount, psi)), arm_ski) < 1e-3);
        phases.dedup();
        assert_eq!(
            phases.len(),
            6,
            "countdown, capture, move, settle, capture, done"
        );
        assert!(vertical_twist(Quat::IDENTITY).abs() < 1e-6);
    }

    #[test]
    fn stray_samples_in_every_phase_neither_fail_nor_bend_the_calibration() {
        let (map, t, ski) = setup();
        let key = map.bindings[0].key;
        let mount = Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.4, 0.5);
        let psi = 2.0;
        let settings = CalibrationSettings {
            countdown: 1.0,
            ..CalibrationSettings::default()
        };
        let mut session = CalibrationSession::new(map, settings, t, ski, 0.0);
        let arm_t = t.rotation(Joint::LeftUpperArm).unwrap();
        let arm_ski = ski.rotation(Joint::LeftUpperArm).unwrap();
        let mut outcome = None;
        for k in 0..1000 {
            let time = k as f64 * 0.01;
            let s = ((time - 3.0).clamp(0.0, 1.0)) as f32;
            let mut q = reading(arm_t.slerp(arm_ski, s), mount, psi);
            // Every 13th sample is corrupted: a 12° jump, every 39th a wild orientation.
            if k % 13 == 5 {
                q *= Quat::from_rotation_x(0.21);
            }
            if k % 39 == 7 {
                q = Quat::from_rotation_z(2.0 + k as f32);
            }
            session.push(key, q, time);
            if let Some(r) = session.update(time) {
                outcome = Some((time, r));
                break;
            }
        }
        let (done_at, result) = outcome.expect("finishes");
        let cal = result.unwrap();
        // No spurious start of the second pose, no stall in the settle phase.
        assert!((4.5..6.0).contains(&done_at), "{done_at}");
        let error = angle_between(cal.sensors[0].sensor_to_bone, mount).to_degrees();
        assert!(error < 0.2, "mounting off by {error}°");
    }

    #[test]
    fn slow_frames_that_deliver_a_whole_capture_at_once_still_calibrate() {
        let (map, t, ski) = setup();
        let key = map.bindings[0].key;
        let mount = Quat::from_rotation_y(0.4);
        let settings = CalibrationSettings {
            countdown: 1.0,
            ..CalibrationSettings::default()
        };
        let mut session = CalibrationSession::new(map, settings, t, ski, 0.0);
        let arm_t = t.rotation(Joint::LeftUpperArm).unwrap();
        let arm_ski = ski.rotation(Joint::LeftUpperArm).unwrap();
        // Samples at 100 Hz, but `update` only every 2.5 s (stalls of software rendering,
        // longer than the whole capture).
        let mut outcome = None;
        for k in 0..1500 {
            let time = k as f64 * 0.01;
            let s = ((time - 3.0).clamp(0.0, 1.0)) as f32;
            session.push(key, reading(arm_t.slerp(arm_ski, s), mount, 0.7), time);
            if k % 250 == 249
                && let Some(r) = session.update(time)
            {
                outcome = Some(r);
                break;
            }
        }
        let cal = outcome.expect("finishes").unwrap();
        assert!(angle_between(cal.sensors[0].sensor_to_bone, mount) < 1e-3);
    }

    #[test]
    fn moving_during_the_t_pose_fails_with_the_sensor_named() {
        let (map, t, ski) = setup();
        let key = map.bindings[0].key;
        let mut session = CalibrationSession::new(map, CalibrationSettings::default(), t, ski, 0.0);
        for k in 0..500 {
            let time = k as f64 * 0.01;
            session.push(key, Quat::from_rotation_x(time as f32 * 0.5), time);
            if let Some(r) = session.update(time) {
                let err = r.unwrap_err();
                assert!(matches!(err, CalibrationError::Moved { .. }), "{err}");
                assert!(err.to_string().contains("left_upper_arm"));
                return;
            }
        }
        panic!("no outcome");
    }

    #[test]
    fn a_silent_sensor_and_a_missing_second_pose_fail_clearly() {
        let (map, t, ski) = setup();
        let mut session =
            CalibrationSession::new(map.clone(), CalibrationSettings::default(), t, ski, 0.0);
        let err = (0..600)
            .find_map(|k| session.update(k as f64 * 0.01))
            .unwrap()
            .unwrap_err();
        assert!(
            matches!(err, CalibrationError::MissingSensor { samples: 0, .. }),
            "{err}"
        );
        let key = map.bindings[0].key;
        let settings = CalibrationSettings {
            second_pose_timeout: 2.0,
            ..CalibrationSettings::default()
        };
        let mut session = CalibrationSession::new(map, settings, t, ski, 0.0);
        let err = (0..1000)
            .find_map(|k| {
                let time = k as f64 * 0.01;
                session.push(key, Quat::IDENTITY, time);
                session.update(time)
            })
            .unwrap()
            .unwrap_err();
        assert!(
            matches!(err, CalibrationError::SecondPoseTimeout { .. }),
            "{err}"
        );
    }
}
