//! Flight phases from accelerometers: whether anything carries the body.
//!
//! An accelerometer measures specific force, its acceleration minus gravity, in its own
//! frame. While something carries the body (feet, knees or a seat pushing it up against
//! gravity), the sensors feel about 1 g (9.8 m/s²) on average, more at a heel strike,
//! less as the body drops into a crouch. In a flight nothing carries it: the body falls
//! freely and a sensor feels only its segment's motion relative to the body's centre of
//! mass (a limb swinging, the body turning), near 0 on the torso.
//!
//! [`FreeFallDetector`] keeps each sensor's specific force over the last
//! [`FreeFallDetector::WINDOW`], turned into the sensor-world frame (Z up) by the
//! sensor's fused orientation. At a frame time it takes medians over the sensors that
//! reported in that window, so a few swinging limbs do not decide:
//! - of the magnitude |f| (it does not depend on the orientation or the mounting): the
//!   body is in free fall once the median falls below [`FreeFallDetector::FREE_FALL`]
//!   (0.3 g) and carried again once it rises above [`FreeFallDetector::SUPPORTED`]
//!   (0.5 g);
//! - and, weighted by the share of the body's mass each sensor's segment carries
//!   ([`mass_share`]), the mean of the vertical components minus gravity: about the
//!   acceleration of the body's centre of mass, which the root-motion solver integrates
//!   into the velocity a jump takes off with.
//!
//! The root-motion solver ([`super::RootMotion::apply_with`]) flies the body
//! ballistically while it falls freely.
//!
//! Units: m/s², seconds on the samples' clock.
//!
//! ```
//! use mocap_core::glam::Vec3;
//! use mocap_core::solve::flight::{FreeFallDetector, Support};
//! use mocap_core::sample::SensorId;
//! use mocap_core::solve::SensorKey;
//!
//! let mut d = FreeFallDetector::new();
//! let chest = SensorKey { link: 0, id: SensorId(b'c') };
//! d.push(chest, 0.00, Vec3::new(0.0, 0.0, 9.8), 0.3); // standing: 1 g up
//! assert_eq!(d.support(0.00), Support::Loaded);
//! d.push(chest, 0.01, Vec3::new(0.1, 0.0, 0.2), 0.3); // off the floor
//! d.push(chest, 0.02, Vec3::new(0.0, 0.1, 0.1), 0.3);
//! d.push(chest, 0.03, Vec3::new(0.0, 0.0, 0.3), 0.3);
//! assert_eq!(d.support(0.03), Support::FreeFall);
//! ```

use super::map::SensorKey;
use crate::skeleton::Joint;
use glam::Vec3;
use std::collections::VecDeque;

/// What the accelerometers say about the body's support at one time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Support {
    /// No accelerometer data (orientation-only sensors): the root-motion solver decides
    /// from the legs alone.
    #[default]
    Unmeasured,
    /// Something carries the body (the sensors feel gravity's push).
    Loaded,
    /// Nothing carries it: the body is in flight.
    FreeFall,
}

/// What the accelerometers say about the body at one frame time.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BodyAcceleration {
    /// Whether something carries the body.
    pub support: Support,
    /// The body's vertical acceleration (the sensors' mean weighted by [`mass_share`]),
    /// m/s², up positive; `None` without accelerometer data.
    pub vertical: Option<f32>,
}

/// One sensor's mass share and its recent specific forces (time, sensor-world vector).
type SensorForces = (SensorKey, f32, VecDeque<(f64, Vec3)>);

/// Free-fall detection from the accelerometers of one actor's sensors. See the
/// [module docs](self).
#[derive(Clone, Debug, Default)]
pub struct FreeFallDetector {
    sensors: Vec<SensorForces>,
    means: Vec<f32>,
    free_fall: bool,
}

impl FreeFallDetector {
    /// Samples of a sensor within this many seconds before a frame decide it.
    pub const WINDOW: f64 = 0.03;
    /// Median specific force below which the body is in free fall, m/s² (0.3 g).
    pub const FREE_FALL: f32 = 0.3 * crate::frames::GRAVITY;
    /// Median specific force above which a falling body is carried again, m/s² (0.5 g).
    pub const SUPPORTED: f32 = 0.5 * crate::frames::GRAVITY;
    /// Samples kept per sensor, seconds before its newest (frames lag the newest sample
    /// by at most the recorder's latency, well under this).
    const HISTORY: f64 = 1.0;

    /// A detector that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sensor's accelerometer sample taken at `time`: specific force, m/s², in
    /// the sensor-world frame (Z up: the sensor's fused orientation applied to the
    /// sample). `weight` is the share of the body's mass the sensor's segment stands for
    /// ([`mass_share`]; the newest given counts). Non-finite values and samples older than
    /// the sensor's newest are ignored.
    pub fn push(&mut self, key: SensorKey, time: f64, specific_force: Vec3, weight: f32) {
        if !(time.is_finite() && specific_force.is_finite()) {
            return;
        }
        let weight = if weight.is_finite() {
            weight.max(0.0)
        } else {
            0.0
        };
        let (_, w, history) = match self.sensors.iter().position(|(k, _, _)| *k == key) {
            Some(i) => &mut self.sensors[i],
            None => {
                self.sensors
                    .push((key, weight, VecDeque::with_capacity(128)));
                self.sensors.last_mut().expect("just pushed")
            }
        };
        *w = weight;
        if history.back().is_some_and(|&(t, _)| time < t) {
            return;
        }
        history.push_back((time, specific_force));
        while history
            .front()
            .is_some_and(|&(t, _)| t < time - Self::HISTORY)
        {
            history.pop_front();
        }
    }

    /// The body's support at `time` (frames in time order: the answer has hysteresis).
    /// [`Support::Unmeasured`] when no sensor reported within [`Self::WINDOW`] before it.
    pub fn support(&mut self, time: f64) -> Support {
        self.at(time).support
    }

    /// The body's support and vertical acceleration at `time` (frames in time order).
    pub fn at(&mut self, time: f64) -> BodyAcceleration {
        self.means.clear();
        let (mut up, mut mass) = (0.0f32, 0.0f32);
        for (_, weight, history) in &self.sensors {
            let (sum, vertical, n) = history
                .iter()
                .filter(|&&(t, _)| t <= time && t > time - Self::WINDOW)
                .fold((0.0f32, 0.0f32, 0u32), |(s, v, n), &(_, f)| {
                    (s + f.length(), v + f.z, n + 1)
                });
            if n > 0 {
                self.means.push(sum / n as f32);
                up += weight * (vertical / n as f32 - crate::frames::GRAVITY);
                mass += weight;
            }
        }
        let Some(magnitude) = median(&mut self.means) else {
            self.free_fall = false;
            return BodyAcceleration::default();
        };
        let vertical = (mass > 0.0).then(|| up / mass);
        self.free_fall = if self.free_fall {
            magnitude < Self::SUPPORTED
        } else {
            magnitude < Self::FREE_FALL
        };
        BodyAcceleration {
            support: if self.free_fall {
                Support::FreeFall
            } else {
                Support::Loaded
            },
            vertical,
        }
    }

    /// Forgets every sample (a new calibration, a gap in the stream).
    pub fn reset(&mut self) {
        self.sensors.clear();
        self.free_fall = false;
    }
}

/// The share of an adult body's mass that a sensor on `joint`'s segment stands for: the
/// segment's own, with the unmeasured parts that move with it (the hand with the
/// forearm, the foot with the shank, the neck with the head). Approximate segment mass
/// fractions after de Leva (1996), averaged over women and men; the chest and spine
/// segments share the trunk above the pelvis.
pub fn mass_share(joint: Joint) -> f32 {
    use Joint::*;
    match joint {
        Hips => 0.13,
        Spine | Chest | UpperChest => 0.30,
        Neck | Head => 0.07,
        LeftShoulder | RightShoulder => 0.01,
        LeftUpperArm | RightUpperArm => 0.026,
        LeftLowerArm | RightLowerArm => 0.022,
        LeftHand | RightHand => 0.006,
        LeftUpperLeg | RightUpperLeg => 0.145,
        LeftLowerLeg | RightLowerLeg => 0.057,
        LeftFoot | RightFoot | LeftToes | RightToes => 0.014,
    }
}

/// The median (sorts `values`); `None` when empty.
fn median(values: &mut [f32]) -> Option<f32> {
    values.sort_by(f32::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(sensor: u8) -> SensorKey {
        SensorKey {
            link: 0,
            id: crate::sample::SensorId(sensor),
        }
    }

    #[test]
    fn the_median_decides_so_swinging_limbs_do_not() {
        let mut d = FreeFallDetector::new();
        for k in 0..5 {
            let t = f64::from(k) * 0.01;
            // Torso and head fall freely; two limbs whirl at 2 g.
            d.push(key(b'c'), t, Vec3::new(0.0, 0.2, 0.0), 0.1);
            d.push(key(b'h'), t, Vec3::new(0.3, 0.0, 0.0), 0.1);
            d.push(key(b'p'), t, Vec3::new(0.0, 0.0, 0.1), 0.1);
            d.push(key(b'a'), t, Vec3::new(19.6, 0.0, 0.0), 0.1);
            d.push(key(b'b'), t, Vec3::new(0.0, -19.6, 0.0), 0.1);
        }
        assert_eq!(d.support(0.04), Support::FreeFall);
    }

    #[test]
    fn support_returns_only_above_the_higher_threshold() {
        let mut d = FreeFallDetector::new();
        let mut t = 0.0;
        let mut feel = |d: &mut FreeFallDetector, g: f32| {
            for _ in 0..3 {
                t += 0.01;
                d.push(
                    key(b'c'),
                    t,
                    Vec3::new(0.0, g * crate::frames::GRAVITY, 0.0),
                    0.1,
                );
            }
            d.support(t)
        };
        assert_eq!(feel(&mut d, 1.0), Support::Loaded);
        assert_eq!(
            feel(&mut d, 0.4),
            Support::Loaded,
            "0.4 g does not start a flight"
        );
        assert_eq!(feel(&mut d, 0.1), Support::FreeFall);
        assert_eq!(
            feel(&mut d, 0.4),
            Support::FreeFall,
            "0.4 g does not end one"
        );
        assert_eq!(feel(&mut d, 2.0), Support::Loaded);
    }

    #[test]
    fn the_vertical_acceleration_is_the_mass_weighted_mean_minus_gravity() {
        let mut d = FreeFallDetector::new();
        let g = crate::frames::GRAVITY;
        // Pushing off: the chest feels 2 g upwards (Z of the sensor world), a thigh
        // 1.5 g, a forearm swings sideways at 1.5 g with no vertical part.
        let (chest, thigh, arm) = (
            mass_share(Joint::Chest),
            mass_share(Joint::LeftUpperLeg),
            mass_share(Joint::LeftLowerArm),
        );
        d.push(key(b'c'), 0.0, Vec3::new(0.0, 0.0, 2.0 * g), chest);
        d.push(key(b't'), 0.0, Vec3::new(0.0, 0.0, 1.5 * g), thigh);
        d.push(key(b'a'), 0.0, Vec3::new(1.5 * g, 0.0, 0.0), arm);
        let a = d.at(0.0);
        assert_eq!(a.support, Support::Loaded);
        let expected = (chest * g + thigh * 0.5 * g - arm * g) / (chest + thigh + arm);
        let up = a.vertical.unwrap();
        assert!((up - expected).abs() < 1e-4, "{up} against {expected}");
    }

    #[test]
    fn silence_and_bad_samples_are_unmeasured() {
        let mut d = FreeFallDetector::new();
        assert_eq!(d.support(1.0), Support::Unmeasured);
        assert_eq!(d.at(1.0).vertical, None);
        d.push(key(b'c'), 0.5, Vec3::new(f32::NAN, 0.0, 0.0), 0.1);
        d.push(key(b'c'), f64::INFINITY, Vec3::ZERO, 0.1);
        assert_eq!(d.support(0.5), Support::Unmeasured);
        d.push(key(b'c'), 0.5, Vec3::ZERO, 0.1);
        assert_eq!(d.support(0.5), Support::FreeFall);
        // A stale sensor (nothing in the window before the frame) does not count.
        assert_eq!(d.support(0.6), Support::Unmeasured);
        d.reset();
        assert_eq!(d.support(0.5), Support::Unmeasured);
    }
}
