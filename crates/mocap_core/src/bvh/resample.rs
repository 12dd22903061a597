//! Changing a clip's frame rate.
//!
//! New frame `k` is at `k / fps` seconds. Between the two neighbouring source frames each
//! joint's local rotation is slerped (the short way) and its translation interpolated
//! linearly; the result is encoded in the conventional layout
//! ([`Bvh::to_conventional`]) with continuous Euler angles. The clip keeps its span: it
//! ends on the last new frame at or before the source's last frame.

use glam::DQuat;

use super::layout::{Encoder, conventional_joints};
use super::model::Bvh;
use crate::skeleton::ClipError;

impl Bvh {
    /// The same motion at `fps` frames per second (see the module docs).
    pub fn resample(&self, fps: f64) -> Result<Bvh, ClipError> {
        let duration = self.frame_count().saturating_sub(1) as f64 * self.frame_time();
        let count = if self.frame_count() == 0 {
            crate::skeleton::resampled_frame_count(0.0, fps)?;
            0
        } else {
            crate::skeleton::resampled_frame_count(duration, fps)?
        };
        let joints = conventional_joints(self, None);
        let mut enc = Encoder::new(joints);
        let last = self.frame_count().saturating_sub(1);
        for k in 0..count {
            let x = (k as f64 / fps / self.frame_time()).clamp(0.0, last as f64);
            let i = (x.floor() as usize).min(last);
            let u = x - i as f64;
            let j = (i + 1).min(last);
            enc.push(
                |joint| {
                    let (ta, qa) = (
                        self.local_translation(i, joint),
                        self.local_rotation(i, joint),
                    );
                    if j == i || u == 0.0 {
                        return (ta, qa);
                    }
                    let (tb, qb) = (
                        self.local_translation(j, joint),
                        self.local_rotation(j, joint),
                    );
                    (ta.lerp(tb, u), slerp(qa, qb, u))
                },
                |_| None,
            );
        }
        Ok(enc.finish(1.0 / fps))
    }
}

fn slerp(a: DQuat, b: DQuat, u: f64) -> DQuat {
    a.slerp(b, u).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{BvhJoint, Channel, EulerOrder};
    use glam::DVec3;

    fn spinning(frames: usize, frame_time: f64, deg_per_frame: f64) -> Bvh {
        use Channel::*;
        let root = BvhJoint {
            name: "Hips".into(),
            parent: None,
            offset: DVec3::ZERO,
            channels: vec![
                Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation,
            ],
            end_site: Some(DVec3::Y),
        };
        let values = (0..frames)
            .flat_map(|f| {
                let f = f as f64;
                [f, 0.0, 0.0, 0.0, 0.0, f * deg_per_frame]
            })
            .collect();
        Bvh::new(vec![root], frame_time, frames, values).unwrap()
    }

    #[test]
    fn resampling_interpolates_rotation_and_position() {
        let b = spinning(5, 0.1, 60.0);
        let r = b.resample(20.0).unwrap();
        assert_eq!(r.frame_count(), 9);
        assert_eq!(r.frame_time(), 0.05);
        for k in 0..9 {
            let want = EulerOrder::ZXY.to_quat([0.0, 0.0, 30.0 * k as f64]);
            let got = r.local_rotation(k, 0);
            let d = got.inverse() * want;
            assert!(d.xyz().length() < 1e-9, "frame {k}");
            assert!((r.local_translation(k, 0).x - 0.5 * k as f64).abs() < 1e-12);
        }
        // Continuous angles: 30° steps up to 240°, not wrapping to −120°.
        assert!((r.joint_values(8, 0)[5] - 240.0).abs() < 1e-9);
    }

    #[test]
    fn same_rate_is_identity_and_bad_rates_fail() {
        let b = spinning(4, 0.25, 10.0);
        let r = b.resample(4.0).unwrap();
        assert_eq!(r.frame_count(), 4);
        for f in 0..4 {
            for (x, y) in r.frame(f).unwrap().iter().zip(b.frame(f).unwrap()) {
                assert!((x - y).abs() < 1e-9);
            }
        }
        assert!(b.resample(0.0).is_err());
        assert!(b.resample(f64::NAN).is_err());
        assert_eq!(
            spinning(0, 0.1, 1.0).resample(30.0).unwrap().frame_count(),
            0
        );
    }
}
