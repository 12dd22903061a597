//! Capturing a held pose: averaging each sensor's orientation over a window and rejecting
//! the capture if a sensor moved.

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
                });
            }
            let mean = mean_rotation(samples);
            let moved = samples
                .iter()
                .map(|&q| angle_between(q, mean))
                .fold(0.0, f32::max);
            if moved > max_motion {
                return Err(CalibrationError::Moved {
                    name: b.name.clone(),
                    degrees: moved.to_degrees(),
                });
            }
            out.push((b.key, mean));
        }
        Ok(out)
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
