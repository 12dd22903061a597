//! A finished canonical take written again on the skeleton of a driven rig (e.g. a glTF
//! character's own bones), so the character's take can be used without our skeleton.
//!
//! [`write_rig_take`] reads the canonical BVH, turns every frame into the rig's joint
//! rotations ([`RigSkeleton::bvh_from_poses`]) and writes the result (BVH, or glTF for a
//! `.glb` output: the rig's own skeleton in its own units, no mesh) through an
//! [`AtomicFile`]: nothing appears at the output until it is complete, and an existing
//! file there is replaced only with [`Existing::Replace`]. [`RigTakeJob`] does the same on
//! its own thread, so an application's frame never waits for the disk; a thread that
//! panics, or vanishes, is reported as an error, never silently.

use crate::files::{AtomicFile, Existing};
use mocap_core::bvh::{Bvh, BvhError, EulerOrder, WriteOptions};
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{RigSkeleton, canonical_poses};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a take on the rig's skeleton was not written.
#[derive(Debug, thiserror::Error)]
pub enum RigTakeError {
    /// The take could not be made into a glTF binary.
    #[error("{}: {error}", path.display())]
    Glb {
        /// The output.
        path: PathBuf,
        /// Why.
        error: crate::gltf_out::GlbError,
    },
    /// The canonical take could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The canonical take.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The canonical take is not a BVH we read.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The canonical take.
        path: PathBuf,
        /// What is wrong with it.
        source: BvhError,
    },
    /// The output could not be written (or exists and may not be replaced).
    #[error("{}: {source}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The worker thread could not be started.
    #[error("cannot start the conversion thread: {0}")]
    Spawn(std::io::Error),
    /// The worker thread panicked.
    #[error("the conversion thread failed: {0}")]
    Panicked(String),
    /// The worker thread ended without a result.
    #[error("the conversion thread ended without a result")]
    Gone,
}

/// A written take on the rig's skeleton.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RigTake {
    /// The BVH.
    pub path: PathBuf,
    /// Frames in it.
    pub frames: u64,
}

/// Converts the canonical take at `canonical` (on `skeleton`) to `rig`'s skeleton and
/// writes it to `out` atomically; an existing `out` is replaced only with
/// [`Existing::Replace`]. Returns the number of frames written.
pub fn write_rig_take(
    canonical: &Path,
    skeleton: &Skeleton,
    rig: &RigSkeleton,
    out: &Path,
    existing: Existing,
) -> Result<u64, RigTakeError> {
    let text = std::fs::read(canonical).map_err(|source| RigTakeError::Read {
        path: canonical.to_owned(),
        source,
    })?;
    let bvh = Bvh::parse(text).map_err(|source| RigTakeError::Parse {
        path: canonical.to_owned(),
        source,
    })?;
    let poses = canonical_poses(&bvh, skeleton);
    let rig_bvh = rig.bvh_from_poses(skeleton, &poses, bvh.frame_time(), EulerOrder::ZXY);
    // A `.glb` output is the character's own skeleton as glTF (in the rig's units, no
    // mesh: the character has its own); anything else is BVH.
    let bytes = if crate::gltf_out::is_glb_path(out) {
        crate::gltf_out::bvh_to_glb(
            &rig_bvh,
            &crate::gltf_out::GlbOptions {
                metres_per_unit: 1.0,
                mesh: false,
            },
        )
        .map_err(|error| RigTakeError::Glb {
            path: out.to_owned(),
            error,
        })?
    } else {
        rig_bvh.to_bvh_string(&WriteOptions::default()).into_bytes()
    };
    let write = |path: &Path| -> std::io::Result<()> {
        let mut file = AtomicFile::create(path, existing)?;
        file.write_all(&bytes)?;
        file.commit()
    };
    write(out).map_err(|source| RigTakeError::Write {
        path: out.to_owned(),
        source,
    })?;
    Ok(poses.len() as u64)
}

/// [`write_rig_take`] running on its own thread.
pub struct RigTakeJob(crossbeam_channel::Receiver<Result<RigTake, RigTakeError>>);

impl RigTakeJob {
    /// Starts converting `canonical` to `rig`'s skeleton, written to `out` (see
    /// [`write_rig_take`]). A thread that cannot start is reported by [`RigTakeJob::poll`].
    pub fn spawn(
        canonical: PathBuf,
        skeleton: Skeleton,
        rig: RigSkeleton,
        out: PathBuf,
        existing: Existing,
    ) -> RigTakeJob {
        let (tx, rx) = crossbeam_channel::bounded(1);
        let sender = tx.clone();
        let spawned = std::thread::Builder::new()
            .name("mocap-rig-take".into())
            .spawn(move || {
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    write_rig_take(&canonical, &skeleton, &rig, &out, existing)
                }))
                .unwrap_or_else(|panic| {
                    Err(RigTakeError::Panicked(
                        mocap_core::panic_message::panic_message(&*panic),
                    ))
                });
                let _ = sender.send(result.map(|frames| RigTake { path: out, frames }));
            });
        if let Err(e) = spawned {
            let _ = tx.send(Err(RigTakeError::Spawn(e)));
        }
        RigTakeJob(rx)
    }

    /// The outcome, once the thread has one (`None` while it works). A thread that ended
    /// without sending is [`RigTakeError::Gone`]. Call until it returns `Some`.
    pub fn poll(&self) -> Option<Result<RigTake, RigTakeError>> {
        match self.0.try_recv() {
            Ok(result) => Some(result),
            Err(crossbeam_channel::TryRecvError::Empty) => None,
            Err(crossbeam_channel::TryRecvError::Disconnected) => Some(Err(RigTakeError::Gone)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::glam::Quat;
    use mocap_core::skeleton::{Joint, PoseClip};
    use mocap_core::solve::RigBoneSpec;

    fn wait(job: &RigTakeJob) -> Result<RigTake, RigTakeError> {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
        loop {
            if let Some(r) = job.poll() {
                return r;
            }
            assert!(std::time::Instant::now() < deadline, "no outcome in 20 s");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rig-take-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_thread_that_vanishes_is_reported() {
        let (tx, rx) = crossbeam_channel::bounded(1);
        drop(tx);
        let job = RigTakeJob(rx);
        assert!(matches!(job.poll(), Some(Err(RigTakeError::Gone))));
    }

    #[test]
    fn a_missing_canonical_take_is_a_read_error_naming_it() {
        let d = dir("missing");
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let rig = rig_of(&skeleton);
        let job = RigTakeJob::spawn(
            d.join("absent.bvh"),
            skeleton,
            rig,
            d.join("out.bvh"),
            Existing::Refuse,
        );
        let e = wait(&job).unwrap_err();
        assert!(matches!(e, RigTakeError::Read { .. }), "{e}");
        assert!(e.to_string().contains("absent.bvh"), "{e}");
        assert!(!d.join("out.bvh").exists());
    }

    /// A canonical take of five rest-pose frames, `take.bvh` in `d`.
    fn rest_take(d: &Path, skeleton: &Skeleton) -> PathBuf {
        let canonical = d.join("take.bvh");
        let clip = PoseClip::new(0.01, vec![skeleton.rest_pose(); 5]).unwrap();
        let bvh = mocap_core::bvh::from_pose_clip(skeleton, &clip, EulerOrder::ZXY);
        std::fs::write(&canonical, bvh.to_bvh_string(&WriteOptions::default())).unwrap();
        canonical
    }

    /// The canonical skeleton itself as a rig: every joint one bone, same space.
    fn rig_of(skeleton: &Skeleton) -> RigSkeleton {
        let bones = skeleton.bones();
        let index = |j: Joint| bones.iter().position(|b| b.joint == j);
        RigSkeleton {
            bones: bones
                .iter()
                .enumerate()
                .map(|(i, b)| RigBoneSpec {
                    name: format!("rig_{}", b.joint.name()),
                    parent: skeleton.parent(b.joint).and_then(index),
                    rest_translation: if i == 0 {
                        skeleton.rest_position(b.joint).unwrap()
                    } else {
                        b.offset
                    },
                    rest_local: Quat::IDENTITY,
                    plays: Some((b.joint, Quat::IDENTITY)),
                })
                .collect(),
            actor_to_rig: Quat::IDENTITY,
            rest_root: skeleton.rest_pose().root_position,
            root_scale: 1.0,
        }
    }

    #[test]
    fn a_take_is_written_and_an_existing_output_is_kept_unless_replacing() {
        let d = dir("write");
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let canonical = rest_take(&d, &skeleton);
        let out = d.join("rig.bvh");
        let rig = rig_of(&skeleton);
        let job = RigTakeJob::spawn(
            canonical.clone(),
            skeleton.clone(),
            rig.clone(),
            out.clone(),
            Existing::Refuse,
        );
        let written = wait(&job).unwrap();
        assert_eq!(
            written,
            RigTake {
                path: out.clone(),
                frames: 5
            }
        );
        let back = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
        assert_eq!(back.frame_count(), 5);
        // Again without permission: refused, the file as it was.
        let before = std::fs::read(&out).unwrap();
        std::fs::write(&out, b"keep me").unwrap();
        let e = write_rig_take(&canonical, &skeleton, &rig, &out, Existing::Refuse).unwrap_err();
        assert!(matches!(e, RigTakeError::Write { .. }), "{e}");
        assert_eq!(std::fs::read(&out).unwrap(), b"keep me");
        assert_eq!(
            write_rig_take(&canonical, &skeleton, &rig, &out, Existing::Replace).unwrap(),
            5
        );
        assert_eq!(std::fs::read(&out).unwrap(), before);
    }

    #[test]
    fn a_glb_output_is_the_rigs_own_skeleton_as_gltf() {
        let d = dir("glb");
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let canonical = rest_take(&d, &skeleton);
        let out = d.join("rig.GLB");
        let rig = rig_of(&skeleton);
        assert_eq!(
            write_rig_take(&canonical, &skeleton, &rig, &out, Existing::Refuse).unwrap(),
            5
        );
        let gltf = gltf::Gltf::from_slice(&std::fs::read(&out).unwrap()).expect("a glTF binary");
        let names: Vec<String> = gltf
            .nodes()
            .filter_map(|n| n.name().map(str::to_owned))
            .collect();
        for b in skeleton.bones() {
            let name = format!("rig_{}", b.joint.name());
            assert!(names.contains(&name), "{name} in {names:?}");
        }
        assert_eq!(gltf.meshes().count(), 0, "the character has its own mesh");
        let animation = gltf.animations().next().expect("an animation");
        let rotations = animation
            .channels()
            .filter(|c| c.target().property() == gltf::animation::Property::Rotation)
            .count();
        assert_eq!(rotations, skeleton.bones().len());
        assert!(animation.samplers().all(|s| s.input().count() == 5));
    }
}
