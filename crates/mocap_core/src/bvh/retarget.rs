//! Retargeting a BVH clip onto the canonical [`Skeleton`].
//!
//! Goal: every canonical segment keeps the world orientation it has *relative to each
//! skeleton's own T-pose*. A source clip's rest pose (all channels zero) need not be a
//! T-pose (CMU's arms hang down, its legs splay), so the source T-pose is derived from
//! the rest offsets:
//!
//! 1. **Bone directions.** For each mapped canonical joint `c` (source joint `s`), the
//!    source bone direction `d_src` points from `s` to the source joint playing the
//!    nearest canonical descendant along the limb (`LeftUpperArm → LeftLowerArm`, …) that
//!    sits at a distinct rest position; failing that (leaves, unmapped children) to the
//!    first descendant of `s` at a distinct position or its End Site. The canonical
//!    direction `d_can` is measured between the same two canonical joints (or along the
//!    canonical segment).
//! 2. **Facing.** `F` is the turn about +Y that carries the canonical left direction
//!    (+X: left hip minus right hip, else left minus right upper arm) onto the source's,
//!    so a source that faces −Z or +X stays facing that way.
//! 3. **T-pose swing.** `A_c` is the shortest rotation carrying `F⁻¹·d_src` onto
//!    `d_can` (no twist about the bone). For `Hips` the left direction is aligned too,
//!    which fixes the pelvis' twist. For a **foot** whose rest direction runs along the
//!    sole (ankle to ball within 45° of the horizontal, in both skeletons) `A_c` is only
//!    the turn about +Y between the two directions' headings: how steeply the ankle sits
//!    over the ball is each skeleton's own build (CMU's ankle-to-ball slope is 10°, the
//!    canonical 27°), and copying the direction would stand a flat source foot on its
//!    heel, 17° toe-up. A foot thus keeps its rotation relative to the rest pose, flat
//!    when the source's is flat, and points 17° lower than the source's bone.
//!
//! Then, per frame, with `S_s` the source bone's world rotation (`bone_to_world`):
//!
//! ```text
//! C_c = S_s · F · A_c⁻¹            canonical world rotation
//! local_c = C_parent⁻¹ · C_c       canonical bone_to_parent
//! ```
//!
//! At the source's T-pose every canonical bone gets the same world rotation `F` (the
//! canonical T-pose, turned to face where the source faces); in general each canonical
//! bone points exactly where its source bone points (`C_c·d_can ∥ S_s·d_src`), feet
//! excepted (above).
//! A canonical segment made of several source bones (CMU's `lowerneck` and `Neck` make
//! the neck: a joint with channels lies between the segment's source joint and the one
//! playing its canonical end) is then swung, by the shortest rotation, onto their chord as
//! it is in the frame, so the canonical end sits where the source's does.
//! Canonical joints without a source follow their parent (identity local rotation).
//! The root position is the source root's world position times
//! [`Retargeter::scale`]: canonical hip height over source hip height, both measured
//! above the lowest rest point (the soles), so feet meet the ground as in the source.
//! Both skeletons are taken as Y-up, which BVH files are by convention.
//!
//! ## Cost
//! Linear in the clip: preparing visits every joint a bounded number of times, and each
//! frame evaluates forward kinematics only on the joints that matter ([`Chains`]): the
//! mapped source joints and their ancestors that have channels. Joints without channels
//! in between are folded into a fixed offset, so a 20,000-joint chain of static joints
//! costs per frame what its few animated joints cost.

use glam::{DMat3, DQuat, DVec3, Quat, Vec3};

use super::model::{Bvh, WorldTransform};
use super::names::JointMap;
use crate::skeleton::{ClipError, Joint, Pose, PoseClip, Skeleton};

/// Why a clip could not be retargeted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RetargetError {
    /// No source joint plays `Hips`.
    #[error("no BVH joint is mapped to Hips; pick a name preset that matches the file")]
    NoHips,
    /// The clip has no frames.
    #[error("the clip has no frames")]
    NoFrames,
    /// The frame time does not make a clip.
    #[error(transparent)]
    Clip(#[from] ClipError),
}

const MIN_LENGTH: f64 = 1e-9;

/// Precomputed T-pose references for retargeting one clip onto one skeleton.
#[derive(Clone, Debug)]
pub struct Retargeter<'a> {
    bvh: &'a Bvh,
    map: JointMap,
    chains: Chains,
    skeleton: &'a Skeleton,
    facing: DQuat,
    swing: [DQuat; Joint::COUNT],
    /// Canonical joints whose segment spans several source bones (CMU's `lowerneck` and
    /// `Neck` make the canonical neck): (source joint, the source joint of the segment's
    /// canonical end, the canonical segment direction at rest, unit).
    chords: [Option<(usize, usize, DVec3)>; Joint::COUNT],
    scale: f64,
}

impl<'a> Retargeter<'a> {
    /// Prepares retargeting of `bvh` onto `skeleton` with a joint map (see
    /// [`super::NamePreset::map`]).
    pub fn new(bvh: &'a Bvh, map: JointMap, skeleton: &'a Skeleton) -> Result<Self, RetargetError> {
        if map.get(Joint::Hips).is_none() {
            return Err(RetargetError::NoHips);
        }
        let src_rest = bvh.rest_positions();
        let can_rest = |j: Joint| skeleton.rest_position(j).map(Vec3::as_dvec3);
        let geometry = Geometry {
            bvh,
            map: &map,
            skeleton,
            src_rest: &src_rest,
            first_child: first_children(bvh),
        };

        let left_pairs = [
            (Joint::LeftUpperLeg, Joint::RightUpperLeg),
            (Joint::LeftUpperArm, Joint::RightUpperArm),
        ];
        let left = left_pairs.iter().find_map(|&(l, r)| {
            let src = src_rest[map.get(l)?] - src_rest[map.get(r)?];
            let can = can_rest(l)? - can_rest(r)?;
            (horizontal(src).length() > MIN_LENGTH && horizontal(can).length() > MIN_LENGTH)
                .then_some((src, can))
        });
        // A turn about +Y even when the two are opposite (a source facing −Z).
        let facing = left.map_or(DQuat::IDENTITY, |(src, can)| heading_between(can, src));

        let mut swing = [DQuat::IDENTITY; Joint::COUNT];
        for bone in skeleton.bones() {
            let c = bone.joint;
            if map.get(c).is_none() {
                continue;
            }
            let Some((d_src, d_can)) = geometry.directions(c) else {
                continue;
            };
            let d_src = facing.inverse() * d_src;
            swing[c.index()] = match (c, left) {
                (Joint::Hips, Some((l_src, l_can))) => {
                    align_frames(d_src, facing.inverse() * l_src, d_can, l_can)
                }
                (Joint::LeftFoot | Joint::RightFoot, _) if is_sole(d_src) && is_sole(d_can) => {
                    heading_between(d_src, d_can)
                }
                _ => DQuat::from_rotation_arc(d_src.normalize(), d_can.normalize()),
            };
        }

        let mut chords = [None; Joint::COUNT];
        for bone in skeleton.bones() {
            let c = bone.joint;
            // (A foot keeps its rotation from the rest pose, above, whatever lies between
            // its source joints.)
            if matches!(c, Joint::LeftFoot | Joint::RightFoot) {
                continue;
            }
            let (Some(s), Some(end)) = (map.get(c), c.primary_child()) else {
                continue;
            };
            let (Some(sk), Some(ck), Some(cc)) = (map.get(end), can_rest(end), can_rest(c)) else {
                continue;
            };
            let d_can = ck - cc;
            if (src_rest[sk] - src_rest[s]).length() > MIN_LENGTH
                && d_can.length() > MIN_LENGTH
                && geometry.bends_between(s, sk)
            {
                chords[c.index()] = Some((s, sk, d_can.normalize()));
            }
        }
        let hips = map.get(Joint::Hips).unwrap_or(0);
        let scale = scale(bvh, &src_rest, src_rest[hips], skeleton);
        let chains = Chains::new(bvh, &map);
        Ok(Retargeter {
            bvh,
            map,
            chains,
            skeleton,
            facing,
            swing,
            chords,
            scale,
        })
    }

    /// Canonical length per source length unit.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The turn about +Y from the canonical facing (+Z) to the source's.
    pub fn facing(&self) -> DQuat {
        self.facing
    }

    /// World rotation (`bone_to_world`) of the source bone playing `joint` when the
    /// source skeleton stands in its own T-pose, `F · A · F⁻¹` (identity when the source
    /// rest pose already is a T-pose facing +Z). `None` if the joint is unmapped.
    pub fn source_t_pose(&self, joint: Joint) -> Option<DQuat> {
        self.map.get(joint)?;
        Some(self.facing * self.swing[joint.index()] * self.facing.inverse())
    }

    /// The canonical pose for one source frame.
    ///
    /// # Panics
    /// If `frame` is out of range.
    pub fn pose(&self, frame: usize) -> Pose {
        let world = self.chains.world_transforms(self.bvh, frame);
        let mut canonical_world = [DQuat::IDENTITY; Joint::COUNT];
        // Mapped joints are nodes by construction, so `of` finds them.
        let at = |s: usize| {
            self.chains.of(&world, s).unwrap_or(WorldTransform {
                position: DVec3::ZERO,
                rotation: DQuat::IDENTITY,
            })
        };
        let hips_source = self.map.get(Joint::Hips).unwrap_or(0);
        let mut pose = Pose::identity((at(hips_source).position * self.scale).as_vec3());
        for bone in self.skeleton.bones() {
            let c = bone.joint;
            let parent = self.skeleton.parent(c);
            let parent_world = parent.map_or(DQuat::IDENTITY, |p| canonical_world[p.index()]);
            let mut w = match self.map.get(c) {
                Some(s) => {
                    (at(s).rotation * self.facing * self.swing[c.index()].inverse()).normalize()
                }
                None => parent_world,
            };
            // A segment made of several source bones points along their chord as it is now
            // (its twist from the first bone), so the next joint sits where the source's
            // does, however the bones between bend.
            if let Some((s, sk, d_can)) = self.chords[c.index()] {
                let chord = at(sk).position - at(s).position;
                if chord.length() > MIN_LENGTH {
                    let swing =
                        DQuat::from_rotation_arc((w * d_can).normalize(), chord.normalize());
                    w = (swing * w).normalize();
                }
            }
            canonical_world[c.index()] = w;
            let local: Quat = (parent_world.inverse() * w).normalize().as_quat();
            pose.set_rotation(c, local);
        }
        pose
    }

    /// Every frame as a canonical [`PoseClip`] at the source frame rate.
    pub fn clip(&self) -> Result<PoseClip, RetargetError> {
        if self.bvh.frame_count() == 0 {
            return Err(RetargetError::NoFrames);
        }
        let poses = (0..self.bvh.frame_count()).map(|f| self.pose(f)).collect();
        Ok(PoseClip::new(self.bvh.frame_time(), poses)?)
    }
}

/// Retargets a whole clip (see the module docs).
pub fn retarget(bvh: &Bvh, map: JointMap, skeleton: &Skeleton) -> Result<PoseClip, RetargetError> {
    Retargeter::new(bvh, map, skeleton)?.clip()
}

/// Forward kinematics restricted to the joints retargeting reads: the mapped source joints
/// and their ancestors with channels ("nodes"). Every other ancestor has no channels, so
/// its local rotation is the identity and its translation its OFFSET: a run of them
/// between two nodes is one fixed translation.
#[derive(Clone, Debug)]
struct Chains {
    nodes: Vec<Node>,
    /// For each source joint, its index in `nodes` (only for nodes).
    node_of: Vec<Option<usize>>,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    joint: usize,
    /// The nearest ancestor that is a node (index into `nodes`); `None`: the world.
    parent: Option<usize>,
    /// Sum of the OFFSETs of the channel-less joints between the parent node and this one
    /// (in the parent node's frame).
    fixed: DVec3,
}

impl Chains {
    fn new(bvh: &Bvh, map: &JointMap) -> Chains {
        let joints = bvh.joints();
        let mut is_node = vec![false; joints.len()];
        let mut visited = vec![false; joints.len()];
        for c in Joint::ALL {
            let Some(s) = map.get(c) else { continue };
            is_node[s] = true;
            // Walk up until a joint already walked: every joint is walked at most once.
            let mut j = s;
            while !visited[j] {
                visited[j] = true;
                if !joints[j].channels.is_empty() {
                    is_node[j] = true;
                }
                match joints[j].parent {
                    Some(p) => j = p,
                    None => break,
                }
            }
        }
        // Parents come before children, so one pass finds each joint's nearest node at or
        // above it and the offset accumulated since.
        let mut nodes = Vec::new();
        let mut node_of = vec![None; joints.len()];
        let mut above: Vec<(Option<usize>, DVec3)> = Vec::with_capacity(joints.len());
        for (i, j) in joints.iter().enumerate() {
            let (parent, fixed) = match j.parent {
                None => (None, DVec3::ZERO),
                Some(p) => match node_of[p] {
                    Some(n) => (Some(n), DVec3::ZERO),
                    None => above[p],
                },
            };
            if is_node[i] {
                node_of[i] = Some(nodes.len());
                nodes.push(Node {
                    joint: i,
                    parent,
                    fixed,
                });
                above.push((None, DVec3::ZERO));
            } else {
                // Only meaningful for channel-less joints, which are the only non-nodes
                // between nodes.
                above.push((parent, fixed + j.offset));
            }
        }
        Chains { nodes, node_of }
    }

    /// World transforms of the nodes for one frame, in node order (read them with
    /// [`Chains::of`]).
    fn world_transforms(&self, bvh: &Bvh, frame: usize) -> Vec<WorldTransform> {
        let mut world: Vec<WorldTransform> = Vec::with_capacity(self.nodes.len());
        for node in &self.nodes {
            let local = bvh.local_rotation(frame, node.joint);
            let t = node.fixed + bvh.local_translation(frame, node.joint);
            world.push(match node.parent {
                None => WorldTransform {
                    position: t,
                    rotation: local,
                },
                Some(p) => {
                    let parent = world[p];
                    WorldTransform {
                        position: parent.position + parent.rotation * t,
                        rotation: (parent.rotation * local).normalize(),
                    }
                }
            });
        }
        world
    }

    /// The world transform of source joint `s` in `world` (from
    /// [`Chains::world_transforms`]); `None` if `s` is not a node.
    fn of(&self, world: &[WorldTransform], s: usize) -> Option<WorldTransform> {
        self.node_of.get(s).copied().flatten().map(|n| world[n])
    }
}

/// The first child of every joint, in one pass.
fn first_children(bvh: &Bvh) -> Vec<Option<usize>> {
    let mut first = vec![None; bvh.joints().len()];
    for (i, j) in bvh.joints().iter().enumerate().rev() {
        if let Some(p) = j.parent {
            first[p] = Some(i);
        }
    }
    first
}

struct Geometry<'g> {
    bvh: &'g Bvh,
    map: &'g JointMap,
    skeleton: &'g Skeleton,
    src_rest: &'g [DVec3],
    first_child: Vec<Option<usize>>,
}

impl Geometry<'_> {
    /// Whether `descendant` lies below `ancestor` with a joint between them that has
    /// channels (so the chord from one to the other bends with the motion).
    fn bends_between(&self, ancestor: usize, descendant: usize) -> bool {
        let joints = self.bvh.joints();
        let mut j = descendant;
        let mut bends = false;
        while let Some(p) = joints[j].parent {
            if p == ancestor {
                return bends;
            }
            bends |= !joints[p].channels.is_empty();
            j = p;
        }
        false
    }

    fn is_ancestor(&self, ancestor: usize, mut joint: usize) -> bool {
        while let Some(p) = self.bvh.joints()[joint].parent {
            if p == ancestor {
                return true;
            }
            joint = p;
        }
        false
    }

    /// `(d_src, d_can)` for a mapped canonical joint.
    fn directions(&self, c: Joint) -> Option<(DVec3, DVec3)> {
        let s = self.map.get(c)?;
        let can = |j: Joint| self.skeleton.rest_position(j).map(Vec3::as_dvec3);
        let mut k = c.primary_child();
        while let Some(kj) = k {
            if let (Some(sk), Some(ck), Some(cc)) = (self.map.get(kj), can(kj), can(c)) {
                let d_src = self.src_rest[sk] - self.src_rest[s];
                let d_can = ck - cc;
                if self.is_ancestor(s, sk)
                    && d_src.length() > MIN_LENGTH
                    && d_can.length() > MIN_LENGTH
                {
                    return Some((d_src, d_can));
                }
            }
            k = kj.primary_child();
        }
        let d_can = self.skeleton.segment(c)?.as_dvec3();
        let d_src = self.source_tip(s)?;
        (d_can.length() > MIN_LENGTH).then_some((d_src, d_can))
    }

    /// Direction from source joint `s` to the first descendant (first-child chain) at a
    /// distinct rest position, or to an End Site on the way.
    fn source_tip(&self, s: usize) -> Option<DVec3> {
        let mut j = s;
        loop {
            if let Some(end) = self.bvh.joints()[j].end_site {
                let d = self.src_rest[j] + end - self.src_rest[s];
                if d.length() > MIN_LENGTH {
                    return Some(d);
                }
            }
            let child = self.first_child[j]?;
            let d = self.src_rest[child] - self.src_rest[s];
            if d.length() > MIN_LENGTH {
                return Some(d);
            }
            j = child;
        }
    }
}

/// Whether a rest foot direction (ankle to ball) runs forward along the sole rather than
/// down the leg: within [`MAX_SOLE_SLOPE_DEG`] of the horizontal.
fn is_sole(d: DVec3) -> bool {
    let flat = horizontal(d).length();
    flat > MIN_LENGTH && d.y.abs().atan2(flat) < MAX_SOLE_SLOPE_DEG.to_radians()
}

/// The steepest rest ankle-to-ball direction still taken for a foot standing on its sole.
const MAX_SOLE_SLOPE_DEG: f64 = 45.0;

/// The turn about +Y carrying `from`'s horizontal direction onto `to`'s.
fn heading_between(from: DVec3, to: DVec3) -> DQuat {
    let (a, b) = (horizontal(from), horizontal(to));
    DQuat::from_rotation_y(a.cross(b).y.atan2(a.dot(b)))
}

fn horizontal(v: DVec3) -> DVec3 {
    DVec3::new(v.x, 0.0, v.z)
}

/// Rotation taking the frame spanned by (`p_src`, `s_src`) onto the one spanned by
/// (`p_can`, `s_can`): primaries exactly, secondaries as close as possible.
fn align_frames(p_src: DVec3, s_src: DVec3, p_can: DVec3, s_can: DVec3) -> DQuat {
    let frame = |p: DVec3, s: DVec3| -> Option<DMat3> {
        let x = p.normalize();
        let z = x.cross(s);
        if z.length() < MIN_LENGTH {
            return None;
        }
        let z = z.normalize();
        Some(DMat3::from_cols(x, z.cross(x), z))
    };
    match (frame(p_src, s_src), frame(p_can, s_can)) {
        (Some(src), Some(can)) => DQuat::from_mat3(&(can * src.transpose())).normalize(),
        _ => DQuat::from_rotation_arc(p_src.normalize(), p_can.normalize()),
    }
}

/// Canonical hip height over source hip height (above the lowest rest point); falls
/// back to the ratio of statures, then to 1.
fn scale(bvh: &Bvh, src_rest: &[DVec3], src_hips: DVec3, skeleton: &Skeleton) -> f64 {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (j, p) in bvh.joints().iter().zip(src_rest) {
        for q in [Some(*p), j.end_site.map(|e| *p + e)].into_iter().flatten() {
            lo = lo.min(q.y);
            hi = hi.max(q.y);
        }
    }
    let src_hip = src_hips.y - lo;
    let mut can_lo = f64::INFINITY;
    for b in skeleton.bones() {
        if let Some(p) = skeleton.rest_position(b.joint) {
            can_lo = can_lo.min(p.y as f64).min((p + b.tip).y as f64);
        }
    }
    let can_hip = skeleton.bones()[0].offset.y as f64 - can_lo;
    if src_hip > MIN_LENGTH && can_hip > MIN_LENGTH {
        can_hip / src_hip
    } else if hi - lo > MIN_LENGTH {
        skeleton.height() as f64 / (hi - lo)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{EulerOrder, NamePreset, from_pose_clip};
    use crate::frames::angle_between;

    fn body() -> Skeleton {
        Skeleton::humanoid(1.7).unwrap()
    }

    /// The canonical skeleton written as BVH with every rest offset turned by `turn`
    /// and the arms' rest offsets swung down by `arms_down` (like CMU), zero motion.
    fn source(turn: DQuat, arms_down: bool) -> Bvh {
        let b = body();
        let clip = PoseClip::new(0.1, vec![b.rest_pose()]).unwrap();
        let bvh = from_pose_clip(&b, &clip, EulerOrder::ZXY);
        let mut joints = bvh.joints().to_vec();
        for j in &mut joints {
            let arm = ["LeftLowerArm", "LeftHand", "RightLowerArm", "RightHand"]
                .contains(&j.name.as_str());
            let down = |v: DVec3| DVec3::new(0.0, -v.x.abs(), v.z);
            if arms_down && arm {
                j.offset = down(j.offset);
            }
            if arms_down && j.name.ends_with("Hand") {
                j.end_site = j.end_site.map(down);
            }
            j.offset = turn * j.offset;
            j.end_site = j.end_site.map(|e| turn * e);
        }
        let values = vec![0.0; bvh.channel_count()];
        Bvh::new(joints, 0.1, 1, values).unwrap()
    }

    #[test]
    fn a_t_pose_source_gives_the_t_pose() {
        let src = source(DQuat::IDENTITY, false);
        let b = body();
        let pose = Retargeter::new(&src, NamePreset::Vrm.map(&src), &b)
            .unwrap()
            .pose(0);
        for j in Joint::ALL {
            assert!(
                angle_between(pose.rotation(j), Quat::IDENTITY) < 1e-5,
                "{j}"
            );
        }
    }

    #[test]
    fn a_source_facing_minus_z_keeps_facing_minus_z() {
        let turn = DQuat::from_rotation_y(core::f64::consts::PI);
        let src = source(turn, false);
        let b = body();
        let rt = Retargeter::new(&src, NamePreset::Vrm.map(&src), &b).unwrap();
        assert!(rt.facing().abs_diff_eq(turn, 1e-9) || rt.facing().abs_diff_eq(-turn, 1e-9));
        let pose = rt.pose(0);
        // The whole body turns at the hips; every other joint stays in its T-pose.
        assert!(angle_between(pose.rotation(Joint::Hips), turn.as_quat()) < 1e-5);
        for j in Joint::ALL.into_iter().skip(1) {
            assert!(
                angle_between(pose.rotation(j), Quat::IDENTITY) < 1e-5,
                "{j}"
            );
        }
    }

    #[test]
    fn an_arms_down_rest_is_lifted_into_the_t_pose_reference() {
        let src = source(DQuat::from_rotation_y(0.7), true);
        let b = body();
        let rt = Retargeter::new(&src, NamePreset::Vrm.map(&src), &b).unwrap();
        let world = b.forward_kinematics(&rt.pose(0));
        // The source stands in its rest pose with the arms hanging: so does the result.
        for (upper, lower) in [
            (Joint::LeftUpperArm, Joint::LeftLowerArm),
            (Joint::RightLowerArm, Joint::RightHand),
        ] {
            let d = world.position(lower).unwrap() - world.position(upper).unwrap();
            assert!(d.normalize().abs_diff_eq(-Vec3::Y, 1e-5), "{upper}: {d}");
        }
        // The legs and spine are untouched.
        let leg = world.position(Joint::LeftLowerLeg).unwrap()
            - world.position(Joint::LeftUpperLeg).unwrap();
        assert!(leg.normalize().abs_diff_eq(-Vec3::Y, 1e-5));
    }

    #[test]
    fn a_foot_with_a_lower_ankle_stands_flat_and_pitches_with_the_source() {
        // The source's ankle sits a third as high over its ball as the canonical one (as
        // CMU's does): its rest foot is flat, so the canonical foot is flat too (not
        // pitched toe-up to copy the source's shallower ankle-to-ball direction), and a
        // source foot pitched 20° toe-down gives a canonical foot pitched 20° toe-down.
        let b = body();
        let rest = source(DQuat::IDENTITY, false);
        let mut joints = rest.joints().to_vec();
        for j in &mut joints {
            if j.name.ends_with("Toes") {
                j.offset.y /= 3.0;
            }
        }
        let channels = rest.channel_count();
        let mut values = vec![0.0; 2 * channels];
        let foot = joints
            .iter()
            .position(|j| j.name.eq_ignore_ascii_case("leftfoot"))
            .unwrap();
        let offset = joints[..foot]
            .iter()
            .map(|j| j.channels.len())
            .sum::<usize>();
        for (c, ch) in joints[foot].channels.iter().enumerate() {
            if *ch == crate::bvh::Channel::Xrotation {
                // About the left axis (+X): toe-down.
                values[channels + offset + c] = 20.0;
            }
        }
        let src = Bvh::new(joints, 0.1, 2, values).unwrap();
        let rt = Retargeter::new(&src, NamePreset::Vrm.map(&src), &b).unwrap();
        let pitch = |frame: usize| {
            let w = b.forward_kinematics(&rt.pose(frame));
            let heel_to_ball =
                w.position(Joint::LeftToes).unwrap() - w.position(Joint::LeftFoot).unwrap();
            let rest = b.rest_position(Joint::LeftToes).unwrap()
                - b.rest_position(Joint::LeftFoot).unwrap();
            let slope = |d: Vec3| d.y.atan2(d.x.hypot(d.z)).to_degrees();
            slope(heel_to_ball) - slope(rest)
        };
        assert!(pitch(0).abs() < 1e-3, "{}", pitch(0));
        assert!((pitch(1) + 20.0).abs() < 0.05, "{}", pitch(1));
    }

    #[test]
    fn unmapped_hips_is_an_error() {
        let src = source(DQuat::IDENTITY, false);
        let mut map = NamePreset::Vrm.map(&src);
        map.set(Joint::Hips, None);
        assert_eq!(
            retarget(&src, map, &body()).unwrap_err(),
            RetargetError::NoHips
        );
    }
}
