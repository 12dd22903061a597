//! The procedural mannequin's geometry: a skinned body made from the canonical
//! [`Skeleton`] alone, as plain arrays, so the Bevy plugin (`bevy_mocap`'s `mannequin`
//! feature) and file writers (`mocap_record`'s glTF export) show the same body.
//!
//! Every bone gets a tapered prism (ten sides) from its joint to the next joint along the
//! limb, an elliptical cross-section on the torso, a sphere for the head and small spheres
//! at elbows and knees; each part is skinned rigidly to its bone (weight 1), which gives
//! the jointed look of an artist's mannequin and needs no weight painting. The mesh is in
//! the T-pose (bind pose); inverse bind matrices are the inverse rest transforms of the
//! joints (translations only: rest rotations are identity). Sizes scale with stature.
//!
//! Shading is flat: every triangle has its own three vertices carrying the face normal,
//! so [`MannequinMesh::indices`] simply lists them in order (`0, 1, 2, 3, …`). Triangles
//! of zero area (the poles of a sphere) are left out, so every normal is a unit vector.
//! Positions are metres in the actor's frame (Y up, the body facing +Z, soles on
//! `y = 0`); joint indices are positions in [`Skeleton::bones`].

use glam::{Mat4, Vec3};

use crate::skeleton::{Joint, Skeleton};

/// Sides of every limb prism.
const SIDES: usize = 10;

/// The mannequin of one skeleton: vertex attributes (one entry per vertex), the triangle
/// list and one inverse bind matrix per bone.
#[derive(Clone, Debug, PartialEq)]
pub struct MannequinMesh {
    /// Vertex positions in the bind pose, metres.
    pub positions: Vec<[f32; 3]>,
    /// Unit face normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
    /// Joint indices (into [`Skeleton::bones`]) per vertex; only the first is used.
    pub joints: Vec<[u16; 4]>,
    /// Skin weights per vertex: `[1, 0, 0, 0]` (rigid parts).
    pub weights: Vec<[f32; 4]>,
    /// Triangles, three vertex indices each, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
    /// Per bone (in [`Skeleton::bones`] order): the inverse of its rest world transform.
    pub inverse_bind: Vec<Mat4>,
}

impl MannequinMesh {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
}

/// Triangles with their bone.
#[derive(Default)]
struct Builder {
    mesh: Vec<([f32; 3], [f32; 3], u16)>,
}

impl Builder {
    fn tri(&mut self, bone: u16, a: Vec3, b: Vec3, c: Vec3) {
        // Zero-area triangles (a sphere's poles) have no normal and show nothing.
        let Some(n) = (b - a).cross(c - a).try_normalize() else {
            return;
        };
        for p in [a, b, c] {
            self.mesh.push((p.to_array(), n.to_array(), bone));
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
            self.tri(bone, a0, b1, b0);
            self.tri(bone, a0, a1, b1);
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

/// The mannequin of `skeleton` in its T-pose, skinned to its bones.
pub fn mannequin(skeleton: &Skeleton) -> MannequinMesh {
    let h = skeleton.height();
    let mut b = Builder::default();
    let mut inverse_bind = Vec::with_capacity(skeleton.bones().len());
    for (i, bone) in skeleton.bones().iter().enumerate() {
        let j = bone.joint;
        let p0 = skeleton.rest_position(j).unwrap_or(Vec3::ZERO);
        inverse_bind.push(Mat4::from_translation(-p0));
        let seg = skeleton.segment(j).unwrap_or(Vec3::Y * 0.05);
        let p1 = p0 + seg;
        let (r0, r1, width) = part(j);
        // A skeleton has far fewer than 65 536 bones (one per canonical joint).
        let i = i as u16;
        match j {
            Joint::Head => b.sphere(i, p0 + seg * 0.45, 0.062 * h),
            _ => {
                // Torso, legs and feet are wide left–right; hands wide across the palm.
                let side = match j {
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
    let n = b.mesh.len();
    MannequinMesh {
        positions: b.mesh.iter().map(|v| v.0).collect(),
        normals: b.mesh.iter().map(|v| v.1).collect(),
        joints: b.mesh.iter().map(|v| [v.2, 0, 0, 0]).collect(),
        weights: vec![[1.0, 0.0, 0.0, 0.0]; n],
        indices: (0..n as u32).collect(),
        inverse_bind,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bone_has_a_closed_outward_part_with_unit_normals() {
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let m = mannequin(&skeleton);
        let n = m.vertex_count();
        assert!(n > 1000 && n.is_multiple_of(3), "{n} vertices");
        assert_eq!(m.normals.len(), n);
        assert_eq!(m.joints.len(), n);
        assert_eq!(m.weights.len(), n);
        assert_eq!(m.indices.len(), n);
        assert!(m.indices.iter().all(|&i| (i as usize) < n));
        assert_eq!(m.inverse_bind.len(), skeleton.bones().len());
        for (k, nrm) in m.normals.iter().enumerate() {
            let len = Vec3::from(*nrm).length();
            assert!((len - 1.0).abs() < 1e-4, "vertex {k}: normal length {len}");
        }
        for w in &m.weights {
            assert_eq!(w.iter().sum::<f32>(), 1.0);
        }
        // Every part is a closed shell wound outward: each edge is used once in each
        // direction (positions compared to 10 µm), and each bone's enclosed volume is
        // positive.
        let key = |p: [f32; 3]| p.map(|v| (v * 1e5).round() as i64);
        for bone in 0..skeleton.bones().len() as u16 {
            let mut edges = std::collections::HashMap::new();
            let mut volume = 0.0f64;
            let mut triangles = 0;
            for tri in m.indices.chunks(3) {
                let [a, b, c] = [0, 1, 2].map(|k| tri[k] as usize);
                if m.joints[a][0] != bone {
                    continue;
                }
                triangles += 1;
                let [pa, pb, pc] = [a, b, c].map(|k| Vec3::from(m.positions[k]));
                volume += f64::from(pa.dot(pb.cross(pc))) / 6.0;
                // The stored normal is the winding's normal.
                let n = (pb - pa).cross(pc - pa).normalize();
                assert!(n.dot(Vec3::from(m.normals[a])) > 0.999);
                for (x, y) in [(a, b), (b, c), (c, a)] {
                    *edges
                        .entry((key(m.positions[x]), key(m.positions[y])))
                        .or_insert(0i32) += 1;
                    *edges
                        .entry((key(m.positions[y]), key(m.positions[x])))
                        .or_insert(0i32) -= 1;
                }
            }
            assert!(triangles > 0, "bone {bone} has no triangles");
            assert!(
                edges.values().all(|&n| n == 0),
                "bone {bone}: open or inconsistently wound"
            );
            assert!(
                volume > 1e-5,
                "bone {bone}: volume {volume} (wound inward?)"
            );
        }
        // The inverse bind matrices bring each joint's rest position to the origin.
        for (i, bone) in skeleton.bones().iter().enumerate() {
            let rest = skeleton.rest_position(bone.joint).unwrap();
            assert!(m.inverse_bind[i].transform_point3(rest).length() < 1e-5);
        }
        // Stature: from the soles to the top of the head.
        let (lo, hi) = m
            .positions
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), v| {
                (lo.min(v[1]), hi.max(v[1]))
            });
        assert!((hi - lo - 1.75).abs() < 0.12, "height {}", hi - lo);
    }
}
