//! Writing a take as BVH frame by frame, in constant memory, and atomically.
//!
//! The output is exactly what `mocap_core`'s writer makes of
//! [`from_pose_clip`](mocap_core::bvh::from_pose_clip) (the canonical hierarchy, position +
//! three rotations on `Hips`, three rotations elsewhere, continuous Euler angles, six
//! decimals), so every BVH bevy_mocap writes looks the same, but frames stream from the
//! journal instead of sitting in memory. [`write_atomically`] writes through an
//! [`AtomicFile`]: a reader sees either no file or the whole take, never half of one, and
//! an existing file is replaced only when the caller allows it.

use crate::files::{AtomicFile, Existing};
use mocap_core::bvh::{Bvh, EulerOrder, WriteOptions, skeleton_joints};
use mocap_core::skeleton::{Pose, Skeleton};
use std::fmt::Write as _;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Encodes poses of one skeleton as BVH frame lines.
pub(crate) struct FrameEncoder {
    joints: Vec<mocap_core::skeleton::Joint>,
    order: EulerOrder,
    previous: Vec<Option<[f64; 3]>>,
    line: String,
}

impl FrameEncoder {
    pub fn new(skeleton: &Skeleton, order: EulerOrder) -> Self {
        let joints: Vec<_> = skeleton.bones().iter().map(|b| b.joint).collect();
        FrameEncoder {
            previous: vec![None; joints.len()],
            joints,
            order,
            line: String::new(),
        }
    }

    /// One frame's line (with its LF).
    pub fn line(&mut self, pose: &Pose) -> &str {
        self.line.clear();
        for (i, &joint) in self.joints.iter().enumerate() {
            if i == 0 {
                for v in pose.root_position.as_dvec3().to_array() {
                    push_number(&mut self.line, v);
                    self.line.push(' ');
                }
            }
            let q = pose.rotation(joint).as_dquat().normalize();
            let angles = match self.previous[i] {
                Some(reference) => self.order.angles_near(q, reference),
                None => self.order.angles(q),
            };
            self.previous[i] = Some(angles);
            for (k, v) in angles.into_iter().enumerate() {
                push_number(&mut self.line, v);
                if k < 2 || i + 1 < self.joints.len() {
                    self.line.push(' ');
                }
            }
        }
        self.line.push('\n');
        &self.line
    }
}

/// Fixed point with six decimals, `0.000000` rather than `-0.000000` (as the core writer).
fn push_number(out: &mut String, v: f64) {
    let start = out.len();
    let _ = write!(out, "{v:.6}");
    if out[start..].starts_with('-') && out[start + 1..].bytes().all(|b| b == b'0' || b == b'.') {
        out.remove(start);
    }
}

/// The hierarchy and motion header for `frame_count` frames.
pub(crate) fn header(
    skeleton: &Skeleton,
    order: EulerOrder,
    frame_count: u64,
    frame_time: f64,
) -> String {
    let joints = skeleton_joints(skeleton, order);
    let hierarchy = match Bvh::new(joints, frame_time, 0, Vec::new()) {
        Ok(empty) => empty.to_bvh_string(&WriteOptions::default()),
        // A skeleton always makes a valid hierarchy and the frame time was checked.
        Err(e) => unreachable!("canonical hierarchy rejected: {e}"),
    };
    let cut = hierarchy.rfind("MOTION\n").unwrap_or(hierarchy.len());
    let mut out = hierarchy[..cut].to_owned();
    let _ = write!(
        out,
        "MOTION\nFrames: {frame_count}\nFrame Time: {frame_time}\n"
    );
    out
}

/// Writes `frame_count` frames from `frames` as BVH to `target` atomically (see
/// [`AtomicFile`]); an existing `target` is replaced only with [`Existing::Replace`]. The
/// temporary file is removed on failure. `frames` must yield exactly `frame_count` poses.
pub(crate) fn write_atomically<E>(
    target: &Path,
    existing: Existing,
    skeleton: &Skeleton,
    order: EulerOrder,
    fps: f64,
    frame_count: u64,
    frames: impl Iterator<Item = Result<Pose, E>>,
) -> Result<(), AtomicWriteError<E>> {
    (|| {
        let file = AtomicFile::create(target, existing).map_err(AtomicWriteError::Io)?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        out.write_all(header(skeleton, order, frame_count, 1.0 / fps).as_bytes())
            .map_err(AtomicWriteError::Io)?;
        let mut encoder = FrameEncoder::new(skeleton, order);
        let mut written = 0u64;
        for pose in frames {
            let pose = pose.map_err(AtomicWriteError::Source)?;
            out.write_all(encoder.line(&pose).as_bytes())
                .map_err(AtomicWriteError::Io)?;
            written += 1;
        }
        if written != frame_count {
            return Err(AtomicWriteError::Io(io::Error::other(format!(
                "expected {frame_count} frames, got {written}"
            ))));
        }
        let file = out
            .into_inner()
            .map_err(|e| AtomicWriteError::Io(e.into_error()))?;
        file.commit().map_err(AtomicWriteError::Io)
    })()
}

/// Why [`write_atomically`] failed.
#[derive(Debug)]
pub(crate) enum AtomicWriteError<E> {
    /// Writing the file failed.
    Io(io::Error),
    /// The frame source failed.
    Source(E),
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::bvh::from_pose_clip;
    use mocap_core::glam::{EulerRot, Quat, Vec3};
    use mocap_core::skeleton::{Joint, PoseClip};

    fn wild_poses(n: usize) -> Vec<Pose> {
        (0..n)
            .map(|f| {
                let t = f as f32 * 0.37;
                let mut p = Pose::identity(Vec3::new(0.1 * t, 0.95, -0.2 * t));
                for (k, j) in Joint::ALL.iter().enumerate() {
                    let a = t * (1.0 + k as f32 * 0.13);
                    p.set_rotation(*j, Quat::from_euler(EulerRot::YXZ, a, 0.7 * a.sin(), -a));
                }
                p
            })
            .collect()
    }

    #[test]
    fn streamed_output_is_byte_identical_to_the_core_writer() {
        let body = Skeleton::humanoid(1.81).unwrap();
        let poses = wild_poses(40);
        for order in EulerOrder::ALL {
            for fps in [100.0, 240.0, 60.0] {
                let clip = PoseClip::new(1.0 / fps, poses.clone()).unwrap();
                let expected =
                    from_pose_clip(&body, &clip, order).to_bvh_string(&WriteOptions::default());
                let mut got = header(&body, order, poses.len() as u64, 1.0 / fps);
                let mut enc = FrameEncoder::new(&body, order);
                for p in &poses {
                    got.push_str(enc.line(p));
                }
                assert_eq!(got, expected, "{order} at {fps} fps");
            }
        }
    }

    #[test]
    fn atomic_write_leaves_no_temp_file_and_fails_cleanly() {
        let dir = std::env::temp_dir().join(format!("mocap_bvh_out_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("t.bvh");
        let body = Skeleton::humanoid(1.7).unwrap();
        let poses = wild_poses(3);
        let no_temp = || {
            std::fs::read_dir(&dir)
                .unwrap()
                .all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
        };
        write_atomically::<()>(
            &target,
            Existing::Refuse,
            &body,
            EulerOrder::ZXY,
            100.0,
            3,
            poses.iter().copied().map(Ok),
        )
        .unwrap();
        let back = Bvh::parse(std::fs::read(&target).unwrap()).unwrap();
        assert_eq!(back.frame_count(), 3);
        assert!(no_temp());
        // A failing source leaves the old file untouched and no temporary file.
        let r = write_atomically(
            &target,
            Existing::Replace,
            &body,
            EulerOrder::ZXY,
            100.0,
            3,
            [Ok(poses[0]), Err("boom")].into_iter(),
        );
        assert!(matches!(r, Err(AtomicWriteError::Source("boom"))));
        assert!(no_temp());
        assert_eq!(
            Bvh::parse(std::fs::read(&target).unwrap())
                .unwrap()
                .frame_count(),
            3
        );
        // Without permission to replace, the existing take stays.
        let r = write_atomically::<()>(
            &target,
            Existing::Refuse,
            &body,
            EulerOrder::ZXY,
            100.0,
            1,
            [Ok(poses[0])].into_iter(),
        );
        assert!(
            matches!(r, Err(AtomicWriteError::Io(e)) if e.kind() == io::ErrorKind::AlreadyExists)
        );
        assert_eq!(
            Bvh::parse(std::fs::read(&target).unwrap())
                .unwrap()
                .frame_count(),
            3
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
