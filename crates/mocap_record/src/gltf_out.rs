//! Takes as glTF 2.0 binary (`.glb`): a skeleton of nodes, a skin and one animation, so
//! a take opens in Blender, three.js, Bevy or any glTF viewer without a BVH importer.
//!
//! ## Layout
//! - **Nodes.** One node per BVH joint, named as the joint, in the BVH's depth-first
//!   order (node `i` is joint `i`), the root joint first. A node's rest translation is
//!   the joint's OFFSET times [`GlbOptions::metres_per_unit`] and its rest rotation is
//!   identity (a BVH's rest pose has no rotations). Every `End Site` becomes a leaf node
//!   named `<joint>_end` (another `_` appended while that name is taken), so the last
//!   bone of every chain has a length and a direction in viewers. The frame is the BVH's,
//!   which for every BVH bevy_mocap writes is Bevy's: right-handed, Y up, metres, the
//!   body facing +Z in the rest pose, which is also glTF's convention.
//! - **Skin.** All joint and end-site nodes, with inverse bind matrices that invert each
//!   node's rest world transform (a translation), `skeleton` the root joint.
//! - **Animation** (`"take"`, when there is at least one frame). Key `k` at `k / fps`
//!   seconds; LINEAR samplers; per joint a `rotation` channel (its BVH rotation channels
//!   composed in the file's order, normalised, and each key's sign chosen to be in the
//!   same hemisphere as the previous key, so interpolating between keys never takes the
//!   long way round); a `translation` channel on every joint with position channels (the
//!   root; other joints only when the BVH animates them), the OFFSET with the position
//!   channels replacing its components, in metres.
//! - **Mesh** (optional, [`GlbOptions::mesh`]). When every joint is a canonical joint
//!   (`Hips`, `Spine`, …, in the canonical hierarchy, which is what recorded takes and
//!   `mocap convert --skeleton canonical` have), the procedural mannequin
//!   ([`mocap_core::mannequin`]) built from the file's own rest offsets, skinned to the
//!   joints (rigid parts, weight 1), on a node of its own at the scene root. Other
//!   hierarchies get the skeleton only.
//!
//! ## Container
//! Written by hand around `gltf-json`'s document model: the 12-byte header (`glTF`,
//! version 2, total length), the JSON chunk padded with spaces and the BIN chunk padded
//! with zeros to 4 bytes; every buffer view starts 4-byte aligned. Accessors carry the
//! `min`/`max` the specification requires (`POSITION` and animation input, times
//! exactly as stored in f32). Numbers that do not fit an f32 are an error, never `null`
//! in the JSON.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use gltf_json as json;
use json::validation::{Checked, USize64};
use mocap_core::bvh::Bvh;
use mocap_core::glam::{DQuat, DVec3, Mat4, Quat, Vec3};
use mocap_core::mannequin::{MannequinMesh, mannequin};
use mocap_core::skeleton::{Bone, Joint, Pose, Skeleton};

/// How a take becomes a `.glb`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlbOptions {
    /// Metres per BVH length unit: 1 for every BVH bevy_mocap writes (metres already),
    /// about 0.0564 for the CMU files (inches × 1/0.45). Must be positive and finite.
    pub metres_per_unit: f64,
    /// Include the mannequin mesh when the hierarchy is the canonical skeleton.
    pub mesh: bool,
}

impl Default for GlbOptions {
    /// Metres, with the mannequin.
    fn default() -> Self {
        GlbOptions {
            metres_per_unit: 1.0,
            mesh: true,
        }
    }
}

/// Why a take could not be turned into a `.glb`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GlbError {
    /// [`GlbOptions::metres_per_unit`] is not a positive finite number.
    #[error("metres per unit must be a positive finite number, got {0}")]
    BadScale(f64),
    /// A length or time does not fit a 32-bit float (glTF's number type).
    #[error("{what} is too large for a glTF file ({value:e}; its 32-bit floats end at 3.4e38)")]
    OutOfRange {
        /// What it is (`"joint `Hips` offset"`).
        what: String,
        /// The value, in metres or seconds.
        value: f64,
    },
    /// The file would exceed glTF binary's 4 GiB limit.
    #[error("the take needs {bytes} bytes, more than a glTF binary can hold (4 GiB)")]
    TooLarge {
        /// Bytes needed.
        bytes: u64,
    },
    /// The frame rate is not positive and finite.
    #[error("the frame rate must be a positive number of frames per second, got {0}")]
    BadFps(f64),
    /// Serialising the JSON chunk failed (a bug).
    #[error("cannot serialise the glTF document: {0}")]
    Json(String),
}

/// Whether `path` names a glTF binary: its extension is `glb`, in any case.
pub fn is_glb_path(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("glb"))
}

/// Whether a BVH's hierarchy is a canonical skeleton, so its `.glb` gets the mannequin
/// (see the module docs).
pub fn is_canonical_hierarchy(bvh: &Bvh) -> bool {
    let joints = bvh.joints();
    let rig = Rig {
        names: joints.iter().map(|j| j.name.clone()).collect(),
        parents: joints.iter().map(|j| j.parent).collect(),
        rest: joints.iter().map(|j| j.offset.as_vec3()).collect(),
        end_sites: joints
            .iter()
            .map(|j| j.end_site.map(|e| e.as_vec3()))
            .collect(),
    };
    canonical_skeleton(&rig).is_some()
}

/// The `.glb` of a BVH clip of any hierarchy and channel order (see the module docs).
pub fn bvh_to_glb(bvh: &Bvh, options: &GlbOptions) -> Result<Vec<u8>, GlbError> {
    let scale = checked_scale(options.metres_per_unit)?;
    let joints = bvh.joints();
    let rig = Rig {
        names: joints.iter().map(|j| j.name.clone()).collect(),
        parents: joints.iter().map(|j| j.parent).collect(),
        rest: joints
            .iter()
            .map(|j| metres(j.offset * scale, || format!("joint `{}` offset", j.name)))
            .collect::<Result<_, _>>()?,
        end_sites: joints
            .iter()
            .map(|j| {
                j.end_site
                    .map(|e| metres(e * scale, || format!("joint `{}` end site", j.name)))
                    .transpose()
            })
            .collect::<Result<_, _>>()?,
    };
    let frames = bvh.frame_count();
    let n = joints.len();
    let mut rotations = Vec::with_capacity(frames * n);
    for f in 0..frames {
        rotations.extend((0..n).map(|j| bvh.local_rotation(f, j)));
    }
    let mut translations = Vec::new();
    for (j, joint) in joints.iter().enumerate() {
        if joint.channels.iter().any(|c| !c.is_rotation()) {
            let keys = (0..frames)
                .map(|f| {
                    metres(bvh.local_translation(f, j) * scale, || {
                        format!("joint `{}` position in frame {f}", joint.name)
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            translations.push((j, keys));
        }
    }
    let mesh = if options.mesh {
        canonical_skeleton(&rig).map(|s| mannequin(&s))
    } else {
        None
    };
    let motion = Motion {
        fps: bvh.fps(),
        frames,
        rotations,
        translations,
    };
    assemble(&rig, &motion, mesh.as_ref())
}

/// The `.glb` of poses of a canonical skeleton at `fps` frames per second (a recorded
/// take), with the mannequin unless `options.mesh` is off. The same file as
/// [`bvh_to_glb`] of the take's BVH, without going through Euler angles.
pub fn poses_to_glb(
    skeleton: &Skeleton,
    fps: f64,
    poses: &[Pose],
    options: &GlbOptions,
) -> Result<Vec<u8>, GlbError> {
    let scale = checked_scale(options.metres_per_unit)?;
    let bones = skeleton.bones();
    let rig = Rig {
        names: bones.iter().map(|b| b.joint.name().to_owned()).collect(),
        parents: (0..bones.len()).map(|i| skeleton.parent_index(i)).collect(),
        rest: bones
            .iter()
            .map(|b| {
                metres(b.offset.as_dvec3() * scale, || {
                    format!("joint `{}` offset", b.joint.name())
                })
            })
            .collect::<Result<_, _>>()?,
        end_sites: (0..bones.len())
            .map(|i| {
                let leaf = !(0..bones.len()).any(|k| skeleton.parent_index(k) == Some(i));
                leaf.then(|| {
                    metres(bones[i].tip.as_dvec3() * scale, || {
                        format!("joint `{}` tip", bones[i].joint.name())
                    })
                })
                .transpose()
            })
            .collect::<Result<_, _>>()?,
    };
    let mut rotations = Vec::with_capacity(poses.len() * bones.len());
    let mut root = Vec::with_capacity(poses.len());
    for (f, p) in poses.iter().enumerate() {
        rotations.extend(bones.iter().map(|b| p.rotation(b.joint).as_dquat()));
        root.push(metres(p.root_position.as_dvec3() * scale, || {
            format!("the root position in frame {f}")
        })?);
    }
    let mesh = options.mesh.then(|| mannequin(&scaled(skeleton, scale)));
    let motion = Motion {
        fps,
        frames: poses.len(),
        rotations,
        translations: vec![(0, root)],
    };
    assemble(&rig, &motion, mesh.as_ref())
}

/// The hierarchy: names, parents (depth-first, root first), rest offsets in metres and
/// end sites.
struct Rig {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    rest: Vec<Vec3>,
    end_sites: Vec<Option<Vec3>>,
}

/// Keys: `rotations[frame * joints + joint]` (`bone_to_parent`), translations of the
/// joints that have them.
struct Motion {
    fps: f64,
    frames: usize,
    rotations: Vec<DQuat>,
    translations: Vec<(usize, Vec<Vec3>)>,
}

fn checked_scale(s: f64) -> Result<f64, GlbError> {
    if s.is_finite() && s > 0.0 {
        Ok(s)
    } else {
        Err(GlbError::BadScale(s))
    }
}

/// `v` as f32 metres, or an error naming `what`.
fn metres(v: DVec3, what: impl FnOnce() -> String) -> Result<Vec3, GlbError> {
    let f = v.as_vec3();
    if f.is_finite() {
        Ok(f)
    } else {
        let value = [v.x, v.y, v.z]
            .into_iter()
            .fold(0.0f64, |m, c| m.max(c.abs()));
        Err(GlbError::OutOfRange {
            what: what(),
            value,
        })
    }
}

/// The skeleton scaled by `scale` (for the mannequin of a take written in other units).
fn scaled(skeleton: &Skeleton, scale: f64) -> Skeleton {
    let s = scale as f32;
    let bones = skeleton.bones().iter().map(|b| Bone {
        offset: b.offset * s,
        tip: b.tip * s,
        ..*b
    });
    // Scaling finite offsets by a finite factor that kept them finite (checked by the
    // caller through `metres`) cannot fail; fall back to the unscaled body if it does.
    Skeleton::new(bones).unwrap_or_else(|_| skeleton.clone())
}

/// The canonical skeleton a hierarchy is, if it is one: every name a canonical joint's,
/// no joint twice, parents as the canonical hierarchy has them (nearest present
/// ancestor), listed as [`Skeleton::bones`] lists them.
fn canonical_skeleton(rig: &Rig) -> Option<Skeleton> {
    let mut bones = Vec::with_capacity(rig.names.len());
    for (i, name) in rig.names.iter().enumerate() {
        let joint = Joint::ALL.iter().copied().find(|j| j.name() == name)?;
        bones.push(Bone {
            joint,
            offset: rig.rest[i],
            tip: rig.end_sites[i].unwrap_or(Vec3::ZERO),
        });
    }
    let skeleton = Skeleton::new(bones).ok()?;
    let same = skeleton.bones().len() == rig.names.len()
        && skeleton.bones().iter().enumerate().all(|(i, b)| {
            b.joint.name() == rig.names[i] && skeleton.parent_index(i) == rig.parents[i]
        });
    same.then_some(skeleton)
}

/// The BIN chunk and the document being built.
struct Builder {
    root: json::Root,
    bin: Vec<u8>,
}

impl Builder {
    /// Appends `bytes` as a buffer view (4-byte aligned).
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            name: None,
            target: target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    /// An accessor over a whole new view of `bytes`.
    fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        (component, kind): (json::accessor::ComponentType, json::accessor::Type),
        target: Option<json::buffer::Target>,
        min_max: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        let view = self.view(bytes, target);
        let (min, max) = match min_max {
            Some((lo, hi)) => (Some(json::Value::from(lo)), Some(json::Value::from(hi))),
            None => (None, None),
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(count as u64),
            component_type: Checked::Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }
}

fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

/// Unit quaternions in f32, each in the hemisphere of the one before it.
fn continuous(keys: impl Iterator<Item = DQuat>) -> Vec<Quat> {
    let mut out: Vec<Quat> = Vec::new();
    for q in keys {
        let mut q = q.normalize().as_quat().normalize();
        if !q.is_finite() {
            q = Quat::IDENTITY;
        }
        if let Some(prev) = out.last()
            && prev.dot(q) < 0.0
        {
            q = -q;
        }
        out.push(q);
    }
    out
}

const FLOAT: json::accessor::ComponentType = json::accessor::ComponentType::F32;

fn assemble(rig: &Rig, motion: &Motion, mesh: Option<&MannequinMesh>) -> Result<Vec<u8>, GlbError> {
    if !(motion.fps.is_finite() && motion.fps > 0.0) {
        return Err(GlbError::BadFps(motion.fps));
    }
    // Size first: refuse before allocating what cannot be written.
    let joints = rig.names.len();
    let per_frame = 4 + joints as u64 * 16 + motion.translations.len() as u64 * 12;
    let estimate = motion.frames as u64 * per_frame
        + mesh.map_or(0, |m| m.vertex_count() as u64 * 60)
        + joints as u64 * 200;
    if estimate > u64::from(u32::MAX) {
        return Err(GlbError::TooLarge { bytes: estimate });
    }
    let mut b = Builder {
        root: json::Root {
            asset: json::Asset {
                generator: Some(format!("bevy_mocap {}", env!("CARGO_PKG_VERSION"))),
                ..Default::default()
            },
            ..Default::default()
        },
        bin: Vec::new(),
    };

    // Nodes: joints, then end sites, then the mesh node.
    let mut taken: HashSet<String> = rig.names.iter().cloned().collect();
    let mut nodes: Vec<json::Node> = rig
        .names
        .iter()
        .zip(&rig.rest)
        .map(|(name, rest)| json::Node {
            name: Some(name.clone()),
            translation: Some(rest.to_array()),
            ..Default::default()
        })
        .collect();
    let mut parents: Vec<Option<usize>> = rig.parents.clone();
    let mut rest: Vec<Vec3> = rig.rest.clone();
    for (j, end) in rig.end_sites.iter().enumerate() {
        if let Some(end) = end {
            let mut name = format!("{}_end", rig.names[j]);
            while taken.contains(&name) {
                name.push('_');
            }
            taken.insert(name.clone());
            nodes.push(json::Node {
                name: Some(name),
                translation: Some(end.to_array()),
                ..Default::default()
            });
            parents.push(Some(j));
            rest.push(*end);
        }
    }
    let skin_nodes = nodes.len();
    let mut children: Vec<Vec<json::Index<json::Node>>> = vec![Vec::new(); skin_nodes];
    for (i, p) in parents.iter().enumerate() {
        if let Some(p) = p {
            children[*p].push(json::Index::new(i as u32));
        }
    }
    for (node, c) in nodes.iter_mut().zip(children) {
        node.children = (!c.is_empty()).then_some(c);
    }
    // Rest world positions (rest rotations are identity); parents come first.
    let mut world = vec![Vec3::ZERO; skin_nodes];
    for i in 0..skin_nodes {
        world[i] = parents[i].map_or(Vec3::ZERO, |p| world[p]) + rest[i];
    }

    // Skin.
    let ibm = f32_bytes(
        world
            .iter()
            .flat_map(|w| Mat4::from_translation(-*w).to_cols_array()),
    );
    let ibm = b.accessor(
        &ibm,
        skin_nodes,
        (FLOAT, json::accessor::Type::Mat4),
        None,
        None,
    );
    let skin = b.root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(ibm),
        joints: (0..skin_nodes)
            .map(|i| json::Index::new(i as u32))
            .collect(),
        name: Some("skeleton".into()),
        skeleton: Some(json::Index::new(0)),
    });

    // Animation.
    if motion.frames > 0 {
        let times: Vec<f32> = (0..motion.frames)
            .map(|k| (k as f64 / motion.fps) as f32)
            .collect();
        let last = times[times.len() - 1];
        if !last.is_finite() {
            return Err(GlbError::OutOfRange {
                what: "the take's duration".into(),
                value: (motion.frames - 1) as f64 / motion.fps,
            });
        }
        let input = b.accessor(
            &f32_bytes(times.iter().copied()),
            motion.frames,
            (FLOAT, json::accessor::Type::Scalar),
            None,
            Some((vec![times[0]], vec![last])),
        );
        let mut channels = Vec::new();
        let mut samplers = Vec::new();
        let mut channel = |node: usize, path, output| {
            let sampler = json::Index::push(
                &mut samplers,
                json::animation::Sampler {
                    extensions: None,
                    extras: Default::default(),
                    input,
                    interpolation: Checked::Valid(json::animation::Interpolation::Linear),
                    output,
                },
            );
            channels.push(json::animation::Channel {
                sampler,
                target: json::animation::Target {
                    extensions: None,
                    extras: Default::default(),
                    node: json::Index::new(node as u32),
                    path: Checked::Valid(path),
                },
                extensions: None,
                extras: Default::default(),
            });
        };
        for j in 0..joints {
            let keys = continuous((0..motion.frames).map(|f| motion.rotations[f * joints + j]));
            let output = b.accessor(
                &f32_bytes(keys.iter().flat_map(|q| q.to_array())),
                motion.frames,
                (FLOAT, json::accessor::Type::Vec4),
                None,
                None,
            );
            channel(j, json::animation::Property::Rotation, output);
        }
        for (j, keys) in &motion.translations {
            let output = b.accessor(
                &f32_bytes(keys.iter().flat_map(|t| t.to_array())),
                motion.frames,
                (FLOAT, json::accessor::Type::Vec3),
                None,
                None,
            );
            channel(*j, json::animation::Property::Translation, output);
        }
        b.root.push(json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some("take".into()),
            samplers,
        });
    }

    // Mesh.
    let mut scene_nodes = vec![json::Index::new(0)];
    if let Some(m) = mesh {
        let n = m.vertex_count();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in &m.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let array = Some(json::buffer::Target::ArrayBuffer);
        let positions = b.accessor(
            &f32_bytes(m.positions.iter().flatten().copied()),
            n,
            (FLOAT, json::accessor::Type::Vec3),
            array,
            Some((lo.to_vec(), hi.to_vec())),
        );
        let normals = b.accessor(
            &f32_bytes(m.normals.iter().flatten().copied()),
            n,
            (FLOAT, json::accessor::Type::Vec3),
            array,
            None,
        );
        let joint_bytes: Vec<u8> = m
            .joints
            .iter()
            .flatten()
            .flat_map(|j| j.to_le_bytes())
            .collect();
        let joints_acc = b.accessor(
            &joint_bytes,
            n,
            (
                json::accessor::ComponentType::U16,
                json::accessor::Type::Vec4,
            ),
            array,
            None,
        );
        let weights = b.accessor(
            &f32_bytes(m.weights.iter().flatten().copied()),
            n,
            (FLOAT, json::accessor::Type::Vec4),
            array,
            None,
        );
        let index_bytes: Vec<u8> = m.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let indices = b.accessor(
            &index_bytes,
            m.indices.len(),
            (
                json::accessor::ComponentType::U32,
                json::accessor::Type::Scalar,
            ),
            Some(json::buffer::Target::ElementArrayBuffer),
            None,
        );
        let attributes = BTreeMap::from([
            (Checked::Valid(json::mesh::Semantic::Positions), positions),
            (Checked::Valid(json::mesh::Semantic::Normals), normals),
            (Checked::Valid(json::mesh::Semantic::Joints(0)), joints_acc),
            (Checked::Valid(json::mesh::Semantic::Weights(0)), weights),
        ]);
        let mesh = b.root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some("mannequin".into()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(indices),
                material: None,
                mode: Checked::Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        nodes.push(json::Node {
            name: Some("mannequin".into()),
            mesh: Some(mesh),
            skin: Some(skin),
            ..Default::default()
        });
        scene_nodes.push(json::Index::new((nodes.len() - 1) as u32));
    }
    b.root.nodes = nodes;
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("take".into()),
        nodes: scene_nodes,
    });
    b.root.scene = Some(scene);
    b.root.buffers.push(json::Buffer {
        byte_length: USize64(b.bin.len() as u64),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let json = json::serialize::to_vec(&b.root).map_err(|e| GlbError::Json(e.to_string()))?;
    container(json, b.bin)
}

/// The GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded).
fn container(mut json: Vec<u8>, mut bin: Vec<u8>) -> Result<Vec<u8>, GlbError> {
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() as u64 + 8 + bin.len() as u64;
    let total32 = u32::try_from(total).map_err(|_| GlbError::TooLarge { bytes: total })?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    // Both chunk lengths are below `total`, which fits a u32.
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}
