//! [`Bvh`]: a BVH file in memory — the joint hierarchy and the raw channel values — and
//! what they mean (local rotations and translations, forward kinematics).
//!
//! Values are kept exactly as read (degrees, file units), so writing the file back
//! reproduces them. The meaning of a joint's channels for one frame:
//!
//! - rotation: the rotation channels composed in listed order ([`super::euler`]),
//!   `bone_to_parent`;
//! - translation from the parent joint: the OFFSET, except that a position channel
//!   *replaces* the OFFSET's component on its axis (the usual full set of three replaces
//!   it entirely).
//!
//! Forward kinematics: `world_rot = parent_rot * local_rot`,
//! `world_pos = parent_pos + parent_rot * translation`.

use core::fmt;

use glam::{DQuat, DVec3};

use super::euler::Axis;

/// Seconds per frame a clip may have, inclusive: from 100 000 frames per second to one
/// frame an hour. Anything outside is no motion capture (and `1e-300` s would make every
/// key time of a glTF take 0).
pub const FRAME_TIME_RANGE: (f64, f64) = (1e-5, 3600.0);

/// Whether `dt` lies in [`FRAME_TIME_RANGE`].
pub fn frame_time_is_usable(dt: f64) -> bool {
    (FRAME_TIME_RANGE.0..=FRAME_TIME_RANGE.1).contains(&dt)
}

/// One BVH channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// `Xposition`.
    Xposition,
    /// `Yposition`.
    Yposition,
    /// `Zposition`.
    Zposition,
    /// `Xrotation`, degrees.
    Xrotation,
    /// `Yrotation`, degrees.
    Yrotation,
    /// `Zrotation`, degrees.
    Zrotation,
}

impl Channel {
    /// All six channels.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// Name as written in files, e.g. `"Zrotation"`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// The channel with this name, ignoring ASCII case.
    pub fn from_name(name: &str) -> Option<Channel> {
        Self::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// Whether it is a rotation channel.
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The axis it moves or turns about.
    pub fn axis(self) -> Axis {
        match self {
            Channel::Xposition | Channel::Xrotation => Axis::X,
            Channel::Yposition | Channel::Yrotation => Axis::Y,
            Channel::Zposition | Channel::Zrotation => Axis::Z,
        }
    }

    /// The position channel along an axis.
    pub fn position(axis: Axis) -> Channel {
        [Channel::Xposition, Channel::Yposition, Channel::Zposition][axis.index()]
    }

    /// The rotation channel about an axis.
    pub fn rotation(axis: Axis) -> Channel {
        [Channel::Xrotation, Channel::Yrotation, Channel::Zrotation][axis.index()]
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A `ROOT` or `JOINT` of the hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// The joint's name.
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`]; `None` for the root.
    pub parent: Option<usize>,
    /// Rest offset from the parent joint, in the parent's frame (file units).
    pub offset: DVec3,
    /// The channels in file order.
    pub channels: Vec<Channel>,
    /// The `End Site` offset, if the joint has one.
    pub end_site: Option<DVec3>,
}

/// A joint's world position and rotation (`bone_to_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTransform {
    /// World position, file units.
    pub position: DVec3,
    /// `bone_to_world`.
    pub rotation: DQuat,
}

/// Why [`Bvh::new`] rejected its parts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidBvh {
    /// No joints at all.
    #[error("a BVH clip needs at least one joint")]
    NoJoints,
    /// The first joint has a parent, or a later one has none.
    #[error("joint `{0}`: only the first joint may be (and must be) the root")]
    BadRoot(String),
    /// Joints are not listed depth-first, parents before children.
    #[error("joint `{0}` is not listed depth-first after its parent")]
    NotDepthFirst(String),
    /// Two joints share a name.
    #[error("joint name `{0}` is used twice")]
    DuplicateName(String),
    /// A joint name is empty.
    #[error("joint {0} has an empty name")]
    EmptyName(usize),
    /// A joint lists a channel twice.
    #[error("joint `{joint}` lists {channel} twice")]
    DuplicateChannel {
        /// The joint.
        joint: String,
        /// The channel.
        channel: Channel,
    },
    /// An OFFSET or End Site is NaN or infinite.
    #[error("joint `{0}` has a non-finite offset")]
    NonFiniteOffset(String),
    /// The frame time is not within [`FRAME_TIME_RANGE`] seconds.
    #[error("frame time must be between 0.00001 and 3600 seconds, got {0}")]
    BadFrameTime(f64),
    /// `values.len()` is not `frame_count × channel count`.
    #[error("expected {expected} channel values, got {found}")]
    ValueCount {
        /// Frames times channels.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A channel value is NaN or infinite.
    #[error("frame {frame}: channel value {channel} is not finite")]
    NonFiniteValue {
        /// The frame.
        frame: usize,
        /// Index among the frame's values.
        channel: usize,
    },
}

/// A BVH clip: hierarchy plus motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    joints: Vec<BvhJoint>,
    first_channel: Vec<usize>,
    channel_count: usize,
    frame_time: f64,
    frame_count: usize,
    values: Vec<f64>,
}

impl Bvh {
    /// A clip from its parts, checked: joints depth-first (each joint's parent is the
    /// previous joint or one of its ancestors), the root first, unique non-empty names,
    /// no repeated channel, finite numbers, `frame_time > 0` seconds, and
    /// `values.len() == frame_count × total channels` (frame-major).
    pub fn new(
        joints: Vec<BvhJoint>,
        frame_time: f64,
        frame_count: usize,
        values: Vec<f64>,
    ) -> Result<Bvh, InvalidBvh> {
        if joints.is_empty() {
            return Err(InvalidBvh::NoJoints);
        }
        let mut names = std::collections::HashSet::new();
        let mut path: Vec<usize> = Vec::new();
        for (i, j) in joints.iter().enumerate() {
            match (i, j.parent) {
                (0, None) => {}
                (0, Some(_)) | (_, None) => return Err(InvalidBvh::BadRoot(j.name.clone())),
                (_, Some(p)) => {
                    while path.last().is_some_and(|&top| top != p) {
                        path.pop();
                    }
                    if path.is_empty() {
                        return Err(InvalidBvh::NotDepthFirst(j.name.clone()));
                    }
                }
            }
            path.push(i);
            if j.name.trim().is_empty() {
                return Err(InvalidBvh::EmptyName(i));
            }
            if !names.insert(j.name.as_str()) {
                return Err(InvalidBvh::DuplicateName(j.name.clone()));
            }
            for (k, c) in j.channels.iter().enumerate() {
                if j.channels[..k].contains(c) {
                    return Err(InvalidBvh::DuplicateChannel {
                        joint: j.name.clone(),
                        channel: *c,
                    });
                }
            }
            if !j.offset.is_finite() || j.end_site.is_some_and(|e| !e.is_finite()) {
                return Err(InvalidBvh::NonFiniteOffset(j.name.clone()));
            }
        }
        if !frame_time_is_usable(frame_time) {
            return Err(InvalidBvh::BadFrameTime(frame_time));
        }
        let mut first_channel = Vec::with_capacity(joints.len());
        let mut channel_count = 0;
        for j in &joints {
            first_channel.push(channel_count);
            channel_count += j.channels.len();
        }
        let expected = frame_count.checked_mul(channel_count);
        if expected != Some(values.len()) {
            return Err(InvalidBvh::ValueCount {
                expected: expected.unwrap_or(usize::MAX),
                found: values.len(),
            });
        }
        if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
            return Err(InvalidBvh::NonFiniteValue {
                frame: bad / channel_count,
                channel: bad % channel_count,
            });
        }
        Ok(Bvh {
            joints,
            first_channel,
            channel_count,
            frame_time,
            frame_count,
            values,
        })
    }

    /// Assembles parts already known to satisfy [`Bvh::new`]'s checks (they come from
    /// another valid clip or a skeleton); debug builds check anyway.
    pub(crate) fn from_valid_parts(
        joints: Vec<BvhJoint>,
        frame_time: f64,
        frame_count: usize,
        values: Vec<f64>,
    ) -> Bvh {
        debug_assert_eq!(
            Bvh::new(joints.clone(), frame_time, frame_count, values.clone()).err(),
            None
        );
        let mut first_channel = Vec::with_capacity(joints.len());
        let mut channel_count = 0;
        for j in &joints {
            first_channel.push(channel_count);
            channel_count += j.channels.len();
        }
        Bvh {
            joints,
            first_channel,
            channel_count,
            frame_time,
            frame_count,
            values,
        }
    }

    /// The joints, depth-first; `joints()[0]` is the root.
    pub fn joints(&self) -> &[BvhJoint] {
        &self.joints
    }

    /// Index of the joint with exactly this name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Indices of a joint's children.
    pub fn children(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints
            .iter()
            .enumerate()
            .filter(move |(_, j)| j.parent == Some(joint))
            .map(|(i, _)| i)
    }

    /// Seconds per frame (`Frame Time`).
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Frames per second, `1 / frame_time`.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frame_count
    }

    /// Channels per frame (all joints).
    pub fn channel_count(&self) -> usize {
        self.channel_count
    }

    /// All values, frame-major.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// One frame's values, in hierarchy channel order.
    pub fn frame(&self, frame: usize) -> Option<&[f64]> {
        (frame < self.frame_count)
            .then(|| &self.values[frame * self.channel_count..(frame + 1) * self.channel_count])
    }

    /// One joint's channel values in one frame, in its channel order.
    ///
    /// # Panics
    /// If `frame` or `joint` is out of range.
    pub fn joint_values(&self, frame: usize, joint: usize) -> &[f64] {
        assert!(frame < self.frame_count, "frame {frame} out of range");
        let start = frame * self.channel_count + self.first_channel[joint];
        &self.values[start..start + self.joints[joint].channels.len()]
    }

    /// A joint's local rotation (`bone_to_parent`) in one frame: its rotation channels
    /// composed in listed order. Identity without rotation channels.
    ///
    /// # Panics
    /// If `frame` or `joint` is out of range.
    pub fn local_rotation(&self, frame: usize, joint: usize) -> DQuat {
        let values = self.joint_values(frame, joint);
        let mut q = DQuat::IDENTITY;
        for (c, v) in self.joints[joint].channels.iter().zip(values) {
            if c.is_rotation() {
                q *= c.axis().rotation(*v);
            }
        }
        q.normalize()
    }

    /// A joint's translation from its parent (parent frame) in one frame: the OFFSET with
    /// each position channel replacing its component.
    ///
    /// # Panics
    /// If `frame` or `joint` is out of range.
    pub fn local_translation(&self, frame: usize, joint: usize) -> DVec3 {
        let values = self.joint_values(frame, joint);
        let mut t = self.joints[joint].offset;
        for (c, v) in self.joints[joint].channels.iter().zip(values) {
            if !c.is_rotation() {
                t[c.axis().index()] = *v;
            }
        }
        t
    }

    /// Forward kinematics for one frame: every joint's world transform, in joint order.
    ///
    /// # Panics
    /// If `frame` is out of range.
    pub fn world_transforms(&self, frame: usize) -> Vec<WorldTransform> {
        let mut out: Vec<WorldTransform> = Vec::with_capacity(self.joints.len());
        for (i, j) in self.joints.iter().enumerate() {
            let local = self.local_rotation(frame, i);
            let t = self.local_translation(frame, i);
            out.push(match j.parent {
                None => WorldTransform {
                    position: t,
                    rotation: local,
                },
                Some(p) => {
                    let parent = out[p];
                    WorldTransform {
                        position: parent.position + parent.rotation * t,
                        rotation: (parent.rotation * local).normalize(),
                    }
                }
            });
        }
        out
    }

    /// World positions of the joints in the rest pose (OFFSETs only, no channels).
    pub fn rest_positions(&self) -> Vec<DVec3> {
        let mut out: Vec<DVec3> = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let base = j.parent.map(|p| out[p]).unwrap_or(DVec3::ZERO);
            out.push(base + j.offset);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<usize>, channels: Vec<Channel>) -> BvhJoint {
        BvhJoint {
            name: name.into(),
            parent,
            offset: DVec3::new(0.0, 1.0, 0.0),
            channels,
            end_site: None,
        }
    }

    #[test]
    fn construction_checks_its_invariants() {
        use Channel::*;
        let ok = vec![
            joint("a", None, vec![Xposition, Zrotation]),
            joint("b", Some(0), vec![Yrotation]),
            joint("c", Some(1), vec![]),
            joint("d", Some(0), vec![Xrotation]),
        ];
        let bvh = Bvh::new(
            ok.clone(),
            0.5,
            2,
            vec![1.0, 90.0, 0.0, 5.0, 1.0, 2.0, 3.0, 4.0],
        )
        .unwrap();
        assert_eq!(bvh.channel_count(), 4);
        assert_eq!(bvh.frame(1), Some(&[1.0, 2.0, 3.0, 4.0][..]));
        assert_eq!(bvh.joint_values(1, 3), &[4.0]);
        assert_eq!(bvh.children(0).collect::<Vec<_>>(), vec![1, 3]);
        assert_eq!(bvh.fps(), 2.0);
        // Position channel replaces only its own component.
        assert_eq!(bvh.local_translation(0, 0), DVec3::new(1.0, 1.0, 0.0));
        let w = bvh.world_transforms(0);
        // Root turned 90° about Z: child b's offset +Y points along −X.
        assert!(w[1].position.abs_diff_eq(DVec3::new(0.0, 1.0, 0.0), 1e-12));
        assert!(w[3].position.abs_diff_eq(DVec3::new(0.0, 1.0, 0.0), 1e-12));

        // d's parent b is not on the current path a → c: not depth-first.
        let mut bad = ok.clone();
        bad[2].parent = Some(0);
        bad[3].parent = Some(1);
        assert_eq!(
            Bvh::new(bad, 0.5, 0, vec![]),
            Err(InvalidBvh::NotDepthFirst("d".into()))
        );
        let mut dup = ok.clone();
        dup[2].name = "a".into();
        assert_eq!(
            Bvh::new(dup, 0.5, 0, vec![]),
            Err(InvalidBvh::DuplicateName("a".into()))
        );
        assert!(matches!(
            Bvh::new(ok.clone(), 0.5, 1, vec![1.0]),
            Err(InvalidBvh::ValueCount {
                expected: 4,
                found: 1
            })
        ));
        assert!(matches!(
            Bvh::new(ok.clone(), 0.5, 1, vec![1.0, f64::NAN, 0.0, 0.0]),
            Err(InvalidBvh::NonFiniteValue {
                frame: 0,
                channel: 1
            })
        ));
        assert!(Bvh::new(ok.clone(), 0.0, 0, vec![]).is_err());
        assert!(Bvh::new(vec![], 0.1, 0, vec![]).is_err());
    }
}
