//! [`PoseClip`]: poses of the canonical skeleton at a fixed frame rate, sampled at any
//! time by slerp.
//!
//! Time is seconds from the first frame (f64, so long clips do not drift); frame `i` is at
//! `i * frame_time`.

use super::pose::Pose;

/// Why a clip could not be built or resampled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClipError {
    /// The frame time is not within [`crate::bvh::FRAME_TIME_RANGE`] seconds.
    #[error("frame time must be between 0.00001 and 3600 seconds, got {0}")]
    BadFrameTime(f64),
    /// A clip needs at least one pose.
    #[error("a clip needs at least one pose")]
    Empty,
    /// The requested frame rate is not a positive finite number whose frame time lies in
    /// [`crate::bvh::FRAME_TIME_RANGE`].
    #[error("frame rate must be between 1/3600 and 100000 frames per second, got {0}")]
    BadFrameRate(f64),
    /// Resampling would make more than [`MAX_FRAMES`] frames.
    #[error("resampling would make {0} frames, more than the limit of {MAX_FRAMES}")]
    TooManyFrames(f64),
    /// A pose holds a NaN or infinite rotation or root position.
    #[error(
        "pose {0} holds a rotation or root position that is not a finite number (NaN, infinite, or beyond the ±3.4e38 of single precision)"
    )]
    NonFinite(usize),
}

/// The most frames resampling will make (about 2.3 hours at 120 fps).
pub const MAX_FRAMES: usize = 1_000_000;

/// Poses at a fixed frame rate.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseClip {
    frame_time: f64,
    poses: Vec<Pose>,
}

impl PoseClip {
    /// A clip from at least one pose, `frame_time` seconds apart; every rotation and
    /// root position must be finite.
    pub fn new(frame_time: f64, poses: Vec<Pose>) -> Result<PoseClip, ClipError> {
        if !crate::bvh::frame_time_is_usable(frame_time) {
            return Err(ClipError::BadFrameTime(frame_time));
        }
        if poses.is_empty() {
            return Err(ClipError::Empty);
        }
        let finite =
            |p: &Pose| p.root_position.is_finite() && p.rotations().iter().all(|q| q.is_finite());
        if let Some(bad) = poses.iter().position(|p| !finite(p)) {
            return Err(ClipError::NonFinite(bad));
        }
        Ok(PoseClip { frame_time, poses })
    }

    /// Seconds between frames.
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// The poses, one per frame.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Time of the last frame, seconds (0 for a one-frame clip).
    pub fn duration(&self) -> f64 {
        (self.poses.len() - 1) as f64 * self.frame_time
    }

    /// The pose at `time` seconds: slerp between the two neighbouring frames, clamped to
    /// the first and last frame outside the clip.
    pub fn sample(&self, time: f64) -> Pose {
        let last = self.poses.len() - 1;
        let x = if time.is_nan() {
            0.0
        } else {
            (time / self.frame_time).clamp(0.0, last as f64)
        };
        let i = (x.floor() as usize).min(last);
        let t = (x - i as f64) as f32;
        if i == last || t == 0.0 {
            return self.poses[i];
        }
        self.poses[i].interpolate(&self.poses[i + 1], t)
    }

    /// The same motion at `fps` frames per second, from time 0 to the last frame that
    /// fits in [`PoseClip::duration`].
    pub fn resample(&self, fps: f64) -> Result<PoseClip, ClipError> {
        let count = resampled_frame_count(self.duration(), fps)?;
        let frame_time = 1.0 / fps;
        let poses = (0..count)
            .map(|k| self.sample(k as f64 * frame_time))
            .collect();
        PoseClip::new(frame_time, poses)
    }
}

/// Number of frames at `fps` covering `[0, duration]`: one at time 0 plus one per full
/// frame period (with a little slack so 120 → 30 fps keeps the last frame).
pub(crate) fn resampled_frame_count(duration: f64, fps: f64) -> Result<usize, ClipError> {
    // Also refuses 0, negative, infinite and NaN rates: their frame times are not usable.
    if !crate::bvh::frame_time_is_usable(1.0 / fps) {
        return Err(ClipError::BadFrameRate(fps));
    }
    let frames = (duration * fps + 1e-6).floor() + 1.0;
    if !(frames.is_finite() && frames <= MAX_FRAMES as f64) {
        return Err(ClipError::TooManyFrames(frames));
    }
    Ok(frames as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;
    use glam::{Quat, Vec3};

    fn clip() -> PoseClip {
        let poses = (0..5)
            .map(|i| {
                let mut p = Pose::identity(Vec3::new(i as f32, 0.0, 0.0));
                p.set_rotation(Joint::Neck, Quat::from_rotation_x(0.1 * i as f32));
                p
            })
            .collect();
        PoseClip::new(0.25, poses).unwrap()
    }

    #[test]
    fn sampling_interpolates_and_clamps() {
        let c = clip();
        assert_eq!(c.duration(), 1.0);
        let p = c.sample(0.375);
        assert!((p.root_position.x - 1.5).abs() < 1e-6);
        let want = Quat::from_rotation_x(0.15);
        assert!(crate::frames::angle_between(p.rotation(Joint::Neck), want) < 1e-5);
        assert_eq!(c.sample(-3.0), c.poses()[0]);
        assert_eq!(c.sample(99.0), c.poses()[4]);
        assert_eq!(c.sample(f64::NAN), c.poses()[0]);
    }

    #[test]
    fn resampling_keeps_the_span() {
        let c = clip();
        let r = c.resample(10.0).unwrap();
        assert_eq!(r.poses().len(), 11);
        assert!((r.poses()[10].root_position.x - 4.0).abs() < 1e-5);
        assert!(c.resample(0.0).is_err());
        assert!(c.resample(f64::INFINITY).is_err());
        assert_eq!(PoseClip::new(0.1, vec![]), Err(ClipError::Empty));
        // A frame time outside FRAME_TIME_RANGE, and a valid rate making too many frames.
        assert!(matches!(c.resample(1e9), Err(ClipError::BadFrameRate(_))));
        assert!(matches!(c.resample(1e-4), Err(ClipError::BadFrameRate(_))));
        let long = PoseClip::new(3600.0, c.poses().to_vec()).unwrap();
        assert!(matches!(
            long.resample(1e5),
            Err(ClipError::TooManyFrames(_))
        ));
        let mut bad = c.poses().to_vec();
        bad[3].set_rotation(Joint::Head, Quat::from_xyzw(0.0, 0.0, 0.0, 0.0));
        assert_eq!(PoseClip::new(0.1, bad), Err(ClipError::NonFinite(3)));
        assert!(PoseClip::new(-1.0, c.poses().to_vec()).is_err());
    }
}
