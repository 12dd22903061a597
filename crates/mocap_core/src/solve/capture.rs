//! Capturing a held pose: averaging each sensor's orientation over a window and rejecting
//! the capture if a sensor moved.
//!
//! Robust to stray samples: the centre is the component-wise median of the sign-aligned
//! quaternions (half the samples could be wild without moving it), the "moved" check uses
//! the 90th percentile of the samples' distances from that centre (real motion moves most
//! samples, a corrupted sample only itself), and the result is the mean of the samples
//! near the centre, outliers dropped. A few bad samples never fail a capture, and a
//! sensor that really turned is still named.

use super::CalibrationError;
use super::map::{BodyMap, SensorKey};
use crate::frames::angle_between;
use glam::{Quat, Vec4};

/// Samples of one pose, per sensor, as `sensor → sensor-world` quaternions.
#[derive(Clone, Debug, Default)]
pub struct PoseCapture {
    samples: Vec<(SensorKey, Vec<Quat>)>,
}

impl PoseCapture {
    /// An empty capture.
    pub fn new() -> Self {
        PoseCapture::default()
    }

    /// Adds one sample; non-finite quaternions are ignored.
    pub fn add(&mut self, key: SensorKey, q: Quat) {
        if !q.is_finite() {
            return;
        }
        match self.samples.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(q),
            None => self.samples.push((key, vec![q])),
        }
    }

    /// Samples collected for a sensor.
    pub fn count(&self, key: SensorKey) -> usize {
        self.samples
            .iter()
            .find(|(k, _)| *k == key)
            .map_or(0, |(_, v)| v.len())
    }

    /// The mean orientation of every mapped sensor. Fails if a mapped sensor has fewer
    /// than `min_samples`, or strayed more than `max_motion` radians from its mean.
    pub fn finish(
        &self,
        map: &BodyMap,
        min_samples: usize,
        max_motion: f32,
    ) -> Result<Vec<(SensorKey, Quat)>, CalibrationError> {
        let mut out = Vec::with_capacity(map.bindings.len());
        for b in &map.bindings {
            let samples = self
                .samples
                .iter()
                .find(|(k, _)| *k == b.key)
                .map_or(&[][..], |(_, v)| v.as_slice());
            if samples.len() < min_samples.max(1) {
                return Err(CalibrationError::MissingSensor {
                    name: b.name.clone(),
                    key: b.key,
                    samples: samples.len(),
                    needed: min_samples.max(1),
                });
            }
            let held = RobustPose::of(samples, max_motion);
            if held.spread > max_motion {
                return Err(CalibrationError::Moved {
                    name: b.name.clone(),
                    degrees: held.spread.to_degrees(),
                });
            }
            out.push((b.key, held.mean));
        }
        Ok(out)
    }
}

/// A held orientation estimated robustly from samples (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustPose {
    /// Mean of the samples near the median (outliers dropped).
    pub mean: Quat,
    /// 90th percentile of the samples' angles from the median, radians: how far the
    /// sensor really moved.
    pub spread: f32,
    /// Samples averaged into `mean`.
    pub inliers: usize,
}

impl RobustPose {
    /// Estimates the held orientation of `samples` (none: identity, spread 0). Samples
    /// further than `max_distance` radians from the median are never averaged.
    pub fn of(samples: &[Quat], max_distance: f32) -> Self {
        if samples.is_empty() {
            return RobustPose {
                mean: Quat::IDENTITY,
                spread: 0.0,
                inliers: 0,
            };
        }
        let center = median_rotation(samples);
        let mut distances: Vec<f32> = samples.iter().map(|&q| angle_between(q, center)).collect();
        distances.sort_by(f32::total_cmp);
        let at = |p: f32| distances[((distances.len() - 1) as f32 * p) as usize];
        let spread = at(0.9);
        // Noise stays within a few times the median distance; further is a stray sample.
        let limit = spread
            .max(3.0 * at(0.5))
            .max(0.5f32.to_radians())
            .min(max_distance.max(0.5f32.to_radians()));
        let near: Vec<Quat> = samples
            .iter()
            .copied()
            .filter(|&q| angle_between(q, center) <= limit)
            .collect();
        RobustPose {
            mean: if near.is_empty() {
                center
            } else {
                mean_rotation(&near)
            },
            spread,
            inliers: near.len(),
        }
    }
}

/// Component-wise median of rotations, sign-aligned to the middle sample, normalised: a
/// centre that stray samples cannot pull.
pub fn median_rotation(samples: &[Quat]) -> Quat {
    let Some(&reference) = samples.get(samples.len() / 2) else {
        return Quat::IDENTITY;
    };
    let reference = Vec4::from(reference);
    let aligned: Vec<Vec4> = samples
        .iter()
        .map(|&q| {
            let v = Vec4::from(q);
            if v.dot(reference) < 0.0 { -v } else { v }
        })
        .collect();
    let mut column = vec![0.0f32; aligned.len()];
    let mut median = [0.0f32; 4];
    for (c, m) in median.iter_mut().enumerate() {
        for (slot, v) in column.iter_mut().zip(&aligned) {
            *slot = v[c];
        }
        column.sort_by(f32::total_cmp);
        let n = column.len();
        *m = if n % 2 == 1 {
            column[n / 2]
        } else {
            0.5 * (column[n / 2 - 1] + column[n / 2])
        };
    }
    let v = Vec4::from_array(median);
    if v.length_squared() < 1e-12 {
        Quat::from_vec4(reference).normalize()
    } else {
        Quat::from_vec4(v).normalize()
    }
}

/// Mean of nearby rotations: sign-aligned component average, normalised (accurate to
/// second order for spreads of a few degrees).
pub fn mean_rotation(samples: &[Quat]) -> Quat {
    let Some(&first) = samples.first() else {
        return Quat::IDENTITY;
    };
    let reference = Vec4::from(first);
    let sum: Vec4 = samples
        .iter()
        .map(|&q| {
            let v = Vec4::from(q);
            if v.dot(reference) < 0.0 { -v } else { v }
        })
        .sum();
    Quat::from_vec4(sum).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::SensorId;
    use crate::skeleton::Joint;
    use crate::solve::SensorBinding;

    fn map() -> (BodyMap, SensorKey) {
        let key = SensorKey {
            link: 0,
            id: SensorId(b'm'),
        };
        let map = BodyMap {
            bindings: vec![SensorBinding {
                key,
                joint: Joint::LeftUpperArm,
                name: "left_upper_arm".into(),
            }],
        };
        (map, key)
    }

    /// A held pose with ±0.3° jitter (deterministic), 100 samples.
    fn held(truth: Quat) -> Vec<Quat> {
        (0..100)
            .map(|i| {
                let a = (i as f32 * 2.399).sin() * 0.3f32.to_radians();
                let b = (i as f32 * 1.713).cos() * 0.3f32.to_radians();
                truth * Quat::from_rotation_x(a) * Quat::from_rotation_z(b)
            })
            .collect()
    }

    #[test]
    fn a_sensor_short_of_samples_is_told_how_many_it_sent_and_needs() {
        let (map, key) = map();
        let mut capture = PoseCapture::new();
        let err = capture.finish(&map, 10, 0.1).unwrap_err().to_string();
        assert_eq!(
            err,
            "sensor left_upper_arm (link 0 sensor m) sent nothing during the capture: is it connected?"
        );
        for q in &held(Quat::IDENTITY)[..9] {
            capture.add(key, *q);
        }
        let err = capture.finish(&map, 10, 0.1).unwrap_err().to_string();
        assert!(
            err.contains("sent only 9 samples during the capture, of the 10 it needs"),
            "{err}"
        );
        capture.add(key, Quat::IDENTITY);
        assert!(capture.finish(&map, 10, 0.1).is_ok());
    }

    #[test]
    fn stray_samples_neither_fail_the_capture_nor_move_its_mean() {
        let (map, key) = map();
        let truth = Quat::from_euler(glam::EulerRot::YXZ, 1.0, 0.4, -0.2);
        let mut samples = held(truth);
        // Eight corrupted samples: 12° jumps (the largest a surviving bit flip makes) and
        // two wild ones.
        for (k, i) in [3usize, 17, 29, 41, 55, 68].into_iter().enumerate() {
            samples[i] = truth * Quat::from_rotation_y(if k % 2 == 0 { 0.21 } else { 0.18 });
        }
        samples[80] = Quat::from_rotation_x(2.5);
        samples[90] = -Quat::from_rotation_z(1.0);
        let mut capture = PoseCapture::new();
        for &q in &samples {
            capture.add(key, q);
        }
        let means = capture.finish(&map, 10, 4f32.to_radians()).unwrap();
        let error = angle_between(means[0].1, truth).to_degrees();
        assert!(error < 0.1, "mean off by {error}°");
        // The plain mean of the same samples is pulled by the strays.
        let plain = angle_between(mean_rotation(&samples), truth).to_degrees();
        assert!(plain > 1.0, "{plain}");
    }

    #[test]
    fn a_sensor_that_really_turned_is_named_with_how_far() {
        let (map, key) = map();
        // Turning steadily through 12° during the capture: ±6° around the middle.
        let mut capture = PoseCapture::new();
        for i in 0..100 {
            let a = (i as f32 / 99.0 - 0.5) * 12f32.to_radians();
            capture.add(key, Quat::from_rotation_x(a));
        }
        let err = capture.finish(&map, 10, 4f32.to_radians()).unwrap_err();
        let CalibrationError::Moved { name, degrees } = err else {
            panic!("{err}")
        };
        assert_eq!(name, "left_upper_arm");
        // 90 % of the samples lie within 5.4° of the median.
        assert!((degrees - 5.4).abs() < 0.2, "{degrees}");
    }

    #[test]
    fn the_median_ignores_a_minority_and_sign_flips() {
        let truth = Quat::from_rotation_y(0.7);
        let mut samples = vec![truth; 7];
        samples[1] = -truth;
        samples[2] = Quat::from_rotation_x(3.0);
        samples[5] = Quat::from_rotation_z(-2.0);
        assert!(angle_between(median_rotation(&samples), truth) < 0.05);
        let pose = RobustPose::of(&samples, 0.1);
        assert!(angle_between(pose.mean, truth) < 1e-5);
        assert_eq!(pose.inliers, 5);
    }
}
