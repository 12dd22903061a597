//! The built-in avatar: a procedural, skinned mannequin generated from the canonical
//! skeleton, so the plugin can show a body with no asset at all.
//!
//! The geometry (tapered prisms per bone, a sphere for the head, spheres at elbows and
//! knees, each part skinned rigidly to its bone, flat normals, T-pose bind pose) is
//! Bevy-free in [`mocap_core::mannequin`], shared with the glTF export of
//! `mocap_record`; this module turns it into a Bevy [`Mesh`] and spawns it. No material
//! (the app chooses one). Positions are in metres in the actor entity's frame (Y up, the
//! body facing +Z, soles on `y = 0`).
//!
//! The body walks with the rig (its root bone follows the actor's root, see
//! [`crate::rig`]), so the mesh carries skinned-mesh bounds: give the mesh entity Bevy's
//! `DynamicSkinnedMeshBounds` (`bevy_camera`) and frustum culling follows the body
//! instead of the bind pose at the actor's origin.

use crate::rig::MocapRig;
use bevy_asset::{Assets, RenderAssetUsages};
use bevy_ecs::prelude::*;
use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy_mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use bevy_transform::components::Transform;
use mocap_core::glam::Mat4;
use mocap_core::mannequin::mannequin;
use mocap_core::skeleton::Skeleton;

/// The mannequin's mesh (T-pose) and inverse bind matrices, joints in
/// `skeleton.bones()` order: [`mocap_core::mannequin::mannequin`]'s geometry as a Bevy
/// [`Mesh`], with skinned-mesh bounds.
pub fn mannequin_mesh(skeleton: &Skeleton) -> (Mesh, Vec<Mat4>) {
    let m = mannequin(skeleton);
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, m.positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, m.normals)
    .with_inserted_attribute(
        Mesh::ATTRIBUTE_JOINT_INDEX,
        VertexAttributeValues::Uint16x4(m.joints),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, m.weights)
    .with_inserted_indices(Indices::U32(m.indices));
    if let Err(e) = mesh.generate_skinned_mesh_bounds() {
        bevy_log::warn!("mocap: mannequin without skinned-mesh bounds: {e}");
    }
    (mesh, m.inverse_bind)
}

/// Spawns the mannequin for an actor whose rig came from
/// [`crate::rig::spawn_canonical_rig`] on `skeleton`; returns the mesh entity (add a
/// material to it).
pub fn spawn_mannequin(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    bindposes: &mut Assets<SkinnedMeshInverseBindposes>,
    actor: Entity,
    skeleton: &Skeleton,
    rig: &MocapRig,
) -> Entity {
    let (mesh, inverse) = mannequin_mesh(skeleton);
    let joints = rig.bones.iter().map(|b| b.entity).collect();
    commands
        .spawn((
            Mesh3d(meshes.add(mesh)),
            SkinnedMesh {
                inverse_bindposes: bindposes.add(SkinnedMeshInverseBindposes::from(inverse)),
                joints,
            },
            Transform::default(),
            ChildOf(actor),
        ))
        .id()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mannequin_covers_the_body_and_is_skinned_to_every_bone() {
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let (mesh, inverse) = mannequin_mesh(&skeleton);
        assert_eq!(inverse.len(), skeleton.bones().len());
        let Some(VertexAttributeValues::Float32x3(p)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION)
        else {
            panic!()
        };
        let Some(VertexAttributeValues::Uint16x4(j)) = mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX)
        else {
            panic!()
        };
        assert!(mesh.attribute(Mesh::ATTRIBUTE_NORMAL).is_some());
        // Bounds per joint, so culling can follow the body as it walks.
        assert!(mesh.skinned_mesh_bounds().is_some());
        assert!(p.iter().flatten().all(|v| v.is_finite()));
        let (lo, hi) = p.iter().fold((f32::MAX, f32::MIN), |(lo, hi), v| {
            (lo.min(v[1]), hi.max(v[1]))
        });
        assert!((hi - lo - 1.75).abs() < 0.12, "height {}", hi - lo);
        let span = p.iter().fold((f32::MAX, f32::MIN), |(lo, hi), v| {
            (lo.min(v[0]), hi.max(v[0]))
        });
        assert!(
            span.1 - span.0 > 1.5,
            "arms out in T-pose: span {}",
            span.1 - span.0
        );
        for i in 0..skeleton.bones().len() as u16 {
            assert!(j.iter().any(|x| x[0] == i), "bone {i} has no vertices");
        }
        // Inverse bind matrices bring each joint's rest position to the origin.
        for (i, bone) in skeleton.bones().iter().enumerate() {
            let rest = skeleton.rest_position(bone.joint).unwrap();
            assert!(inverse[i].transform_point3(rest).length() < 1e-5);
        }
    }
}
