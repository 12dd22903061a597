//! Binding an existing hierarchy (a glTF character) as a rig, by its joint names.
//!
//! [`bind_rig`] is the one way in: it takes the hierarchy's nodes (parent-first, at rest),
//! a [`RigNaming`] (detect the preset, name one, or give an explicit joint → node map) and
//! the actor's canonical skeleton, and gives the [`MocapRig`] with a [`BindReport`]. The
//! declarative [`super::SceneRig`] calls it when a scene is ready; call it yourself only
//! for hierarchies that are not scenes.
//!
//! Each played bone's T-pose is its rest rotation turned (shortest arc) so that the bone
//! points along the canonical T-pose direction of its joint; the bone direction runs from
//! the joint to the node playing the next joint along the limb (or its first child). The
//! rig space is the frame of the hips' parent: the top node's parent frame (`above`, seen
//! from the actor) times the rest rotations of the hips' ancestors in the list.

use super::{MocapRig, RigBone};
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::bvh::NamePreset;
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Skeleton};

/// How a hierarchy's node names map onto canonical joints.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum RigNaming {
    /// The preset that maps the most nodes ([`NamePreset::detect_names`]).
    #[default]
    Detect,
    /// This preset.
    Preset(NamePreset),
    /// Explicit node names (compared like preset names: case, `prefix:` and side-suffix
    /// style ignored); joints not listed are not played.
    Map(Vec<(Joint, String)>),
}

impl RigNaming {
    fn matches(&self, preset: Option<NamePreset>, joint: Joint, name: &str) -> bool {
        match (self, preset) {
            (RigNaming::Map(map), _) => map
                .iter()
                .any(|(j, n)| *j == joint && mocap_core::bvh::names_match(name, n)),
            (_, Some(p)) => p.matches(joint, name),
            (_, None) => false,
        }
    }
}

/// A node of an existing hierarchy, as [`bind_rig`] needs it.
#[derive(Clone, Debug)]
pub struct RigNode {
    /// The entity.
    pub entity: Entity,
    /// Its name.
    pub name: String,
    /// Parent index in the list (`None` for the top node given).
    pub parent: Option<usize>,
    /// Its rest local transform.
    pub rest: Transform,
}

/// What [`bind_rig`] did with the names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BindReport {
    /// The preset used (`None` for an explicit map).
    pub preset: Option<NamePreset>,
    /// Each played canonical joint and the node playing it.
    pub mapped: Vec<(Joint, String)>,
    /// Canonical joints no node plays (their segment follows its parent's bone).
    pub unmapped: Vec<Joint>,
    /// Joints more than one node could play, with every candidate; the first (nearest
    /// the top of the hierarchy) was taken.
    pub ambiguous: Vec<(Joint, Vec<String>)>,
    /// Nodes under the hips that play no joint (they follow their parents).
    pub unplayed: Vec<String>,
    /// Nodes whose rest transform was not a transform (a rotation that is not a finite,
    /// non-zero quaternion, a translation or scale that is not finite): bound at
    /// identity rotation, zero translation or unit scale instead. A rotation that is
    /// merely not unit length is normalised and not listed.
    pub repaired: Vec<String>,
}

/// A bound rig and its report.
#[derive(Clone, Debug)]
pub struct RigBinding {
    /// Insert it on the actor.
    pub rig: MocapRig,
    /// What was mapped.
    pub report: BindReport,
}

/// Why a hierarchy could not be bound as a rig.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RigError {
    /// No preset maps `Hips` and eight other joints.
    #[error(
        "no joint-name preset matches this hierarchy ({nodes} nodes; tried {}); give the names explicitly",
        tried()
    )]
    NoPreset {
        /// How many nodes the hierarchy has.
        nodes: usize,
    },
    /// No node plays `Hips`.
    #[error("no node plays Hips ({0}); is this the right name preset?")]
    NoHips(String),
    /// The hierarchy given is empty.
    #[error("the hierarchy has no nodes")]
    Empty,
}

fn tried() -> String {
    NamePreset::ALL.map(|p| p.name()).join(", ")
}

/// Binds a hierarchy (parent-first `nodes`, all at rest, the top node's parent frame
/// turned by `above` from the actor: identity when the top node is a child of the actor
/// entity) as the rig of an actor with `skeleton`.
pub fn bind_rig(
    nodes: &[RigNode],
    naming: &RigNaming,
    skeleton: &Skeleton,
    above: Quat,
) -> Result<RigBinding, RigError> {
    if nodes.is_empty() {
        return Err(RigError::Empty);
    }
    let mut repaired = Vec::new();
    let repaired_nodes: Vec<RigNode> = nodes
        .iter()
        .map(|n| {
            let (rest, ok) = repaired_rest(n.rest);
            if !ok {
                repaired.push(n.name.clone());
            }
            RigNode { rest, ..n.clone() }
        })
        .collect();
    let nodes = &repaired_nodes[..];
    let preset = match naming {
        RigNaming::Detect => Some(
            NamePreset::detect_names(nodes.iter().map(|n| n.name.as_str()))
                .ok_or(RigError::NoPreset { nodes: nodes.len() })?,
        ),
        RigNaming::Preset(p) => Some(*p),
        RigNaming::Map(_) => None,
    };
    let describe = || preset.map_or("explicit map".to_owned(), |p| format!("{p} names"));
    let candidates = |j: Joint| -> Vec<usize> {
        (0..nodes.len())
            .filter(|&i| naming.matches(preset, j, &nodes[i].name))
            .collect()
    };
    let Some(&root) = candidates(Joint::Hips).first() else {
        return Err(RigError::NoHips(describe()));
    };
    // Keep the hips' subtree only, parent-first.
    let mut keep = vec![false; nodes.len()];
    keep[root] = true;
    for i in root + 1..nodes.len() {
        keep[i] = nodes[i].parent.is_some_and(|p| p < i && keep[p]);
    }
    let mut report = BindReport {
        preset,
        repaired,
        ..BindReport::default()
    };
    let mut plays: Vec<Option<Joint>> = vec![None; nodes.len()];
    for joint in Joint::ALL {
        let found: Vec<usize> = candidates(joint).into_iter().filter(|&i| keep[i]).collect();
        match found.first() {
            Some(&i) if plays[i].is_none() => {
                plays[i] = Some(joint);
                report.mapped.push((joint, nodes[i].name.clone()));
            }
            _ => report.unmapped.push(joint),
        }
        if found.len() > 1 {
            report.ambiguous.push((
                joint,
                found.iter().map(|&i| nodes[i].name.clone()).collect(),
            ));
        }
    }
    report.unplayed = (0..nodes.len())
        .filter(|&i| keep[i] && plays[i].is_none())
        .map(|i| nodes[i].name.clone())
        .collect();
    // Rig space: the hips' parent frame, as seen from the actor.
    let mut rig_space = Quat::IDENTITY;
    let mut up = nodes[root].parent;
    while let Some(i) = up {
        rig_space = nodes[i].rest.rotation * rig_space;
        up = nodes[i].parent;
    }
    let rig = build(nodes, &keep, &plays, root, skeleton, above * rig_space);
    Ok(RigBinding { rig, report })
}

/// `rest` made a transform the rig's math can use, and whether it already was one (a
/// rotation of any finite, non-zero length is normalised without counting as a repair).
pub(crate) fn repaired_rest(rest: Transform) -> (Transform, bool) {
    let q = rest.rotation;
    let rotation_ok = q.is_finite() && q.length_squared() > 1e-12;
    let translation_ok = rest.translation.is_finite();
    let scale_ok = rest.scale.is_finite();
    let fixed = Transform {
        rotation: if rotation_ok {
            q.normalize()
        } else {
            Quat::IDENTITY
        },
        translation: if translation_ok {
            rest.translation
        } else {
            Vec3::ZERO
        },
        scale: if scale_ok { rest.scale } else { Vec3::ONE },
    };
    (fixed, rotation_ok && translation_ok && scale_ok)
}

/// The rig for the kept subtree under `root`, with `plays` deciding each node's joint.
fn build(
    nodes: &[RigNode],
    keep: &[bool],
    plays: &[Option<Joint>],
    root: usize,
    skeleton: &Skeleton,
    rig_space_in_actor: Quat,
) -> MocapRig {
    // Rest world transforms in rig space (the frame of the hips' parent).
    let mut world: Vec<Transform> = vec![Transform::IDENTITY; nodes.len()];
    for i in root..nodes.len() {
        if keep[i] {
            let parent = if i == root {
                Transform::IDENTITY
            } else {
                nodes[i].parent.map_or(Transform::IDENTITY, |p| world[p])
            };
            world[i] = parent.mul_transform(nodes[i].rest);
        }
    }
    let f = rig_space_in_actor.inverse();
    let index_of = |j: Joint| (0..nodes.len()).find(|&i| keep[i] && plays[i] == Some(j));
    let mut bones = Vec::new();
    let mut new_index = vec![usize::MAX; nodes.len()];
    for i in (root..nodes.len()).filter(|&i| keep[i]) {
        let parent = if i == root {
            None
        } else {
            nodes[i].parent.map(|p| new_index[p])
        };
        let t_pose = plays[i].map(|joint| {
            let mut child = joint.primary_child();
            let mut tip = None;
            while let Some(c) = child {
                if let Some(ci) = index_of(c) {
                    tip = Some(world[ci].translation);
                    break;
                }
                child = c.primary_child();
            }
            let tip = tip.or_else(|| {
                (i + 1..nodes.len())
                    .find(|&c| nodes[c].parent == Some(i))
                    .map(|c| world[c].translation)
            });
            let rest_rot = world[i].rotation;
            let swing = match (
                tip.map(|t| (t - world[i].translation).normalize_or_zero()),
                skeleton.segment(joint),
            ) {
                (Some(d_rig), Some(seg)) if d_rig != Vec3::ZERO => {
                    Quat::from_rotation_arc(d_rig, (f * seg.normalize()).normalize())
                }
                _ => Quat::IDENTITY,
            };
            (joint, (swing * rest_rot).normalize())
        });
        new_index[i] = bones.len();
        bones.push(RigBone {
            entity: nodes[i].entity,
            parent,
            rest_local: nodes[i].rest.rotation,
            plays: t_pose,
        });
    }
    // Root motion scale: the rig's leg length over the canonical one (else hips heights
    // along the actor's up in rig space).
    let rest_positions: Vec<Vec3> = (root..nodes.len())
        .filter(|&i| keep[i])
        .map(|i| world[i].translation)
        .collect();
    let rig_leg = mocap_core::solve::rig::leg_length(|j| index_of(j).map(|i| world[i].translation));
    MocapRig {
        bones,
        actor_to_rig: f,
        root_rest: nodes[root].rest.translation,
        rest_root: skeleton.rest_pose().root_position,
        root_scale: mocap_core::solve::rig::root_scale(
            rig_leg,
            &rest_positions,
            f * Vec3::Y,
            skeleton,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nodes(names: &[(&str, Option<usize>)]) -> Vec<RigNode> {
        names
            .iter()
            .enumerate()
            .map(|(i, &(name, parent))| RigNode {
                entity: Entity::from_raw_u32(i as u32 + 1).unwrap(),
                name: name.to_owned(),
                parent,
                rest: Transform::from_xyz(0.0, 0.1, 0.0),
            })
            .collect()
    }

    #[test]
    fn reports_unmapped_ambiguous_and_unplayed() {
        // Mixamo names, twice a LeftArm (a twist helper copied with the same name), and a
        // prop bone; no toes.
        let list = nodes(&[
            ("Armature", None),
            ("mixamorig:Hips", Some(0)),
            ("mixamorig:Spine", Some(1)),
            ("mixamorig:Spine1", Some(2)),
            ("mixamorig:Spine2", Some(3)),
            ("mixamorig:Neck", Some(4)),
            ("mixamorig:Head", Some(5)),
            ("mixamorig:LeftShoulder", Some(4)),
            ("mixamorig:LeftArm", Some(7)),
            ("mixamorig:LeftForeArm", Some(8)),
            ("mixamorig:LeftHand", Some(9)),
            ("mixamorig:LeftUpLeg", Some(1)),
            ("mixamorig:LeftLeg", Some(11)),
            ("mixamorig:LeftFoot", Some(12)),
            ("Sword", Some(10)),
            ("LeftArm", Some(7)),
        ]);
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let b = bind_rig(&list, &RigNaming::Detect, &skeleton, Quat::IDENTITY).unwrap();
        assert_eq!(b.report.preset, Some(NamePreset::Mixamo));
        assert_eq!(b.report.mapped.len(), 13);
        assert!(b.report.unmapped.contains(&Joint::LeftToes));
        assert!(b.report.unmapped.contains(&Joint::RightUpperArm));
        assert_eq!(
            b.report.ambiguous,
            vec![(
                Joint::LeftUpperArm,
                vec!["mixamorig:LeftArm".to_owned(), "LeftArm".to_owned()]
            )]
        );
        assert_eq!(
            b.report.unplayed,
            vec!["Sword".to_owned(), "LeftArm".to_owned()]
        );
        // Armature is above the hips: not a bone.
        assert_eq!(b.rig.bones.len(), 15);
        assert_eq!(b.rig.bone(Joint::Hips), Some(list[1].entity));
    }

    #[test]
    fn explicit_maps_and_failures() {
        let list = nodes(&[("root", None), ("body", Some(0)), ("upperarm.L", Some(1))]);
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        assert_eq!(
            bind_rig(&list, &RigNaming::Detect, &skeleton, Quat::IDENTITY).unwrap_err(),
            RigError::NoPreset { nodes: 3 }
        );
        assert!(matches!(
            bind_rig(
                &list,
                &RigNaming::Preset(NamePreset::Vrm),
                &skeleton,
                Quat::IDENTITY
            ),
            Err(RigError::NoHips(_))
        ));
        assert_eq!(
            bind_rig(&[], &RigNaming::Detect, &skeleton, Quat::IDENTITY).unwrap_err(),
            RigError::Empty
        );
        let map = RigNaming::Map(vec![
            (Joint::Hips, "body".into()),
            (Joint::LeftUpperArm, "UPPERARM_L".into()),
        ]);
        let b = bind_rig(&list, &map, &skeleton, Quat::IDENTITY).unwrap();
        assert_eq!(b.report.preset, None);
        assert_eq!(b.rig.bones.len(), 2);
        assert_eq!(b.rig.bone(Joint::LeftUpperArm), Some(list[2].entity));
        assert_eq!(b.report.unmapped.len(), Joint::COUNT - 2);
    }
}
