//! Rest-based heading hold: a sensor that rests while its heading creeps is drifting, and
//! the creep is cancelled in its calibration.
//!
//! Per sensor, readings (`sensor → sensor-world`, Z-up) are smoothed with an exponential
//! average (weight [`SMOOTHING`] per new reading, so sample noise does not look like
//! motion). While the smoothed orientation stays within [`REST_DEG`] of a reference —
//! ignoring turns about the vertical — for at least [`REST_SECONDS`], any turn about the
//! vertical slower than [`MAX_DRIFT_DEG_PER_S`] is drift: it is taken out of the sensor's
//! `W` (`world_from_sensor_world`), so the solved segment holds its heading. A sensor that
//! moves gets a new reference; a faster turn is a person turning on purpose and is kept.

use crate::frames::angle_between;
use crate::solve::{Calibration, SensorKey};
use glam::Quat;

/// How far (degrees, turns about the vertical aside) a sensor may move and still rest.
pub const REST_DEG: f32 = 1.0;
/// How long a sensor must rest before its heading is held, seconds.
pub const REST_SECONDS: f64 = 1.0;
/// Smoothing weight of a new reading.
pub const SMOOTHING: f32 = 0.1;
/// Turns about the vertical faster than this (deg/s, averaged over the rest so far) are
/// never treated as drift (DMP drift is well under 0.1 °/s; a person turning on purpose is
/// far above this).
pub const MAX_DRIFT_DEG_PER_S: f32 = 0.5;

#[derive(Clone, Copy, Debug)]
struct RestTracker {
    smoothed: Quat,
    last_time: f64,
    reference: Quat,
    since: f64,
    held_twist: f32,
}

/// The heading hold of one body's sensors.
#[derive(Clone, Debug, Default)]
pub struct YawHold {
    sensors: Vec<(SensorKey, RestTracker)>,
}

/// The turn about the sensor-world vertical (+Z) of `q`, radians in (−π, π].
fn zup_twist(q: Quat) -> f32 {
    let q = if q.w < 0.0 { -q } else { q };
    2.0 * q.z.atan2(q.w)
}

impl YawHold {
    /// No sensor seen yet.
    pub fn new() -> Self {
        YawHold::default()
    }

    /// Feeds `key`'s latest reading `orientation` taken at `time` seconds (a reading no
    /// newer than the last one fed is ignored) and cancels the drift found so far in
    /// `calibration`'s entry for `key` (if it has one).
    pub fn update(
        &mut self,
        calibration: &mut Calibration,
        key: SensorKey,
        orientation: Quat,
        time: f64,
    ) {
        let Some(delta) = self.drift(key, orientation, time) else {
            return;
        };
        if let Some(s) = calibration.sensors.iter_mut().find(|s| s.key == key) {
            s.world_from_sensor_world =
                (s.world_from_sensor_world * Quat::from_rotation_z(-delta)).normalize();
        }
    }

    /// The drift about the vertical (radians) to cancel since the last call for `key`,
    /// if the sensor rests.
    fn drift(&mut self, key: SensorKey, q: Quat, t: f64) -> Option<f32> {
        let tracker = match self.sensors.iter_mut().find(|(k, _)| *k == key) {
            Some((_, tr)) => tr,
            None => {
                self.sensors.push((
                    key,
                    RestTracker {
                        smoothed: q,
                        last_time: t,
                        reference: q,
                        since: t,
                        held_twist: 0.0,
                    },
                ));
                return None;
            }
        };
        if t <= tracker.last_time {
            return None;
        }
        tracker.last_time = t;
        tracker.smoothed = tracker.smoothed.slerp(q, SMOOTHING).normalize();
        let q = tracker.smoothed;
        // Compare without the vertical part: drift is exactly a turn about it.
        let twist = zup_twist(q * tracker.reference.inverse());
        let untwisted = Quat::from_rotation_z(-twist) * q;
        if angle_between(untwisted, tracker.reference) > REST_DEG.to_radians() {
            *tracker = RestTracker {
                reference: q,
                since: t,
                held_twist: 0.0,
                ..*tracker
            };
            return None;
        }
        let rested = t - tracker.since;
        if rested < REST_SECONDS || twist.abs().to_degrees() > MAX_DRIFT_DEG_PER_S * rested as f32 {
            return None;
        }
        let delta = twist - tracker.held_twist;
        tracker.held_twist = twist;
        Some(delta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::ZUP_TO_YUP;
    use crate::sample::SensorId;
    use crate::skeleton::Joint;
    use crate::solve::{CalibrationMethod, SensorCalibration};

    const KEY: SensorKey = SensorKey {
        link: 0,
        id: SensorId(b'm'),
    };

    fn calibration() -> Calibration {
        Calibration {
            method: CalibrationMethod::TwoPose,
            sensors: vec![SensorCalibration {
                key: KEY,
                joint: Joint::Chest,
                world_from_sensor_world: ZUP_TO_YUP,
                sensor_to_bone: Quat::IDENTITY,
            }],
        }
    }

    /// Feeds 100 Hz readings of a sensor tilted 20° whose heading turns at `deg_per_s`
    /// for `seconds`; returns the solved world orientation's heading change, degrees.
    fn solved_turn(deg_per_s: f32, seconds: f64) -> f32 {
        let mut hold = YawHold::new();
        let mut cal = calibration();
        let tilt = Quat::from_rotation_x(20f32.to_radians());
        let reading = |t: f64| Quat::from_rotation_z((deg_per_s * t as f32).to_radians()) * tilt;
        let world = |cal: &Calibration, t: f64| cal.sensors[0].segment_to_world(reading(t));
        let start = world(&cal, 0.0);
        let n = (seconds * 100.0) as usize;
        for k in 0..=n {
            let t = k as f64 / 100.0;
            hold.update(&mut cal, KEY, reading(t), t);
        }
        let end = world(&cal, seconds);
        // Heading in the Bevy world: the turn about +Y.
        let turn = end * start.inverse();
        let turn = if turn.w < 0.0 { -turn } else { turn };
        (2.0 * turn.y.atan2(turn.w)).to_degrees()
    }

    #[test]
    fn slow_drift_of_a_resting_sensor_is_cancelled() {
        // 0.1 °/s for 20 s: 2° of drift, of which only the first rest second's stays.
        let turn = solved_turn(0.1, 20.0);
        assert!(turn.abs() < 0.3, "{turn}°");
    }

    #[test]
    fn a_person_turning_is_not_drift() {
        // 20 °/s for 3 s is a real turn: all 60° stay.
        let turn = solved_turn(20.0, 3.0);
        assert!((turn - 60.0).abs() < 1.0, "{turn}°");
    }

    #[test]
    fn old_readings_and_unknown_sensors_change_nothing() {
        let mut hold = YawHold::new();
        let mut cal = calibration();
        let before = cal.clone();
        let other = SensorKey {
            link: 1,
            id: SensorId(b's'),
        };
        for k in 0..300 {
            let t = f64::from(k) / 100.0;
            let q = Quat::from_rotation_z((0.2 * t as f32).to_radians());
            hold.update(&mut cal, other, q, t);
            // The same time again, with a different reading: ignored.
            hold.update(&mut cal, other, Quat::from_rotation_z(1.0), t);
        }
        assert_eq!(cal, before);
    }
}
