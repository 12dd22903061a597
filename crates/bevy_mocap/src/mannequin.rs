//! The built-in avatar: a procedural, skinned mannequin generated from the canonical
//! skeleton, so the plugin can show a body with no asset at all.
//!
//! Every bone gets a tapered prism (ten sides) from its joint to the next joint along the
//! limb, an elliptical cross-section on the torso, a sphere for the head and small spheres
//! at elbows and knees; each part is skinned rigidly to its bone (weight 1), which gives
//! the jointed look of an artist's mannequin and needs no weight painting. The mesh is in
//! the T-pose (bind pose); inverse bind matrices are the inverse rest transforms of the
//! joints (translations only: rest rotations are identity). Sizes scale with stature.
//! Flat normals; no material (the app chooses one). Positions are in metres in the actor
//! entity's frame (Y up, the body facing +Z, soles on `y = 0`).
//!
//! The body walks with the rig (its root bone follows the actor's root, see
//! [`crate::rig`]), so the mesh carries skinned-mesh bounds: give the mesh entity Bevy's
//! `DynamicSkinnedMeshBounds` (`bevy_camera`) and frustum culling follows the body
//! instead of the bind pose at the actor's origin.

use crate::rig::MocapRig;
use bevy_asset::{Assets, RenderAssetUsages};
use bevy_ecs::prelude::*;
use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy_mesh::{Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use bevy_transform::components::Transform;
use mocap_core::glam::{Mat4, Vec3};
use mocap_core::skeleton::{Joint, Skeleton};

const SIDES: usize = 10;

/// Triangles with their bone.
#[derive(Default)]
struct Builder {
    positions: Vec<[f32; 3]>,
    joints: Vec<[u16; 4]>,
}

impl Builder {
    fn tri(&mut self, bone: u16, a: Vec3, b: Vec3, c: Vec3) {
        for p in [a, b, c] {
            self.positions.push(p.to_array());
            self.joints.push([bone, 0, 0, 0]);
        }
    }

    /// A tapered prism from `p0` (radius `r0`) to `p1` (radius `r1`); `width` stretches
    /// the cross-section along `side` (1 = round).
    fn prism(
        &mut self,
        bone: u16,
        (p0, p1): (Vec3, Vec3),
        (r0, r1): (f32, f32),
        side: Vec3,
        width: f32,
    ) {
        let axis = (p1 - p0).normalize_or(Vec3::Y);
        let u = (side - axis * side.dot(axis))
            .try_normalize()
            .unwrap_or_else(|| axis.any_orthonormal_vector());
        let v = axis.cross(u);
        let ring = |c: Vec3, r: f32, k: usize| {
            let a = k as f32 / SIDES as f32 * core::f32::consts::TAU;
            c + (u * a.cos() * width + v * a.sin()) * r
        };
        for k in 0..SIDES {
            let (a0, a1) = (ring(p0, r0, k), ring(p0, r0, k + 1));
            let (b0, b1) = (ring(p1, r1, k), ring(p1, r1, k + 1));
            self.tri(bone, a0, b0, b1);
            self.tri(bone, a0, b1, a1);
            self.tri(bone, p0, a1, a0);
            self.tri(bone, p1, b0, b1);
        }
    }

    fn sphere(&mut self, bone: u16, c: Vec3, r: f32) {
        let (stacks, slices) = (8, 12);
        let point = |i: usize, j: usize| {
            let theta = i as f32 / stacks as f32 * core::f32::consts::PI;
            let phi = j as f32 / slices as f32 * core::f32::consts::TAU;
            c + Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ) * r
        };
        for i in 0..stacks {
            for j in 0..slices {
                let (a, b, cc, d) = (
                    point(i, j),
                    point(i + 1, j),
                    point(i + 1, j + 1),
                    point(i, j + 1),
                );
                self.tri(bone, a, cc, b);
                self.tri(bone, a, d, cc);
            }
        }
    }
}

/// Radii (start, end) and cross-section width of a bone's part, as fractions of stature.
fn part(joint: Joint) -> (f32, f32, f32) {
    use Joint::*;
    match joint {
        Hips => (0.068, 0.064, 1.5),
        Spine => (0.064, 0.068, 1.45),
        Chest | UpperChest => (0.072, 0.062, 1.45),
        Neck => (0.025, 0.024, 1.0),
        Head => (0.0, 0.0, 1.0),
        LeftShoulder | RightShoulder => (0.026, 0.028, 1.0),
        LeftUpperArm | RightUpperArm => (0.028, 0.022, 1.0),
        LeftLowerArm | RightLowerArm => (0.022, 0.017, 1.0),
        LeftHand | RightHand => (0.017, 0.012, 1.8),
        LeftUpperLeg | RightUpperLeg => (0.042, 0.030, 1.0),
        LeftLowerLeg | RightLowerLeg => (0.029, 0.020, 1.0),
        LeftFoot | RightFoot => (0.022, 0.018, 1.5),
        LeftToes | RightToes => (0.017, 0.012, 1.6),
    }
}

/// The mannequin's mesh (T-pose) and inverse bind matrices, joints in
/// `skeleton.bones()` order.
pub fn mannequin_mesh(skeleton: &Skeleton) -> (Mesh, Vec<Mat4>) {
    let h = skeleton.height();
    let mut b = Builder::default();
    let mut inverse_bind = Vec::new();
    for (i, bone) in skeleton.bones().iter().enumerate() {
        let j = bone.joint;
        let p0 = skeleton.rest_position(j).unwrap_or(Vec3::ZERO);
        inverse_bind.push(Mat4::from_translation(-p0));
        let seg = skeleton.segment(j).unwrap_or(Vec3::Y * 0.05);
        let p1 = p0 + seg;
        let (r0, r1, width) = part(j);
        let i = i as u16;
        match j {
            Joint::Head => b.sphere(i, p0 + seg * 0.45, 0.062 * h),
            _ => {
                // Torso parts are wide left–right; feet and hands wide across the sole/palm.
                let side = match j {
                    Joint::LeftFoot | Joint::RightFoot | Joint::LeftToes | Joint::RightToes => {
                        Vec3::X
                    }
                    Joint::LeftHand | Joint::RightHand => Vec3::Z,
                    _ => Vec3::X,
                };
                b.prism(i, (p0, p1), (r0 * h, r1 * h), side, width);
            }
        }
        if matches!(
            j,
            Joint::LeftLowerArm | Joint::RightLowerArm | Joint::LeftLowerLeg | Joint::RightLowerLeg
        ) {
            b.sphere(i, p0, r0 * h * 1.1);
        }
    }
    let n = b.positions.len();
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, b.positions)
    .with_inserted_attribute(
        Mesh::ATTRIBUTE_JOINT_INDEX,
        VertexAttributeValues::Uint16x4(b.joints),
    )
    .with_inserted_attribute(
        Mesh::ATTRIBUTE_JOINT_WEIGHT,
        vec![[1.0f32, 0.0, 0.0, 0.0]; n],
    );
    mesh.compute_flat_normals();
    if let Err(e) = mesh.generate_skinned_mesh_bounds() {
        bevy_log::warn!("mocap: mannequin without skinned-mesh bounds: {e}");
    }
    (mesh, inverse_bind)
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
