//! Re-encoding a clip into the writer's conventional channel layout, and the encoder that
//! turns per-joint rotations and translations back into channel values.
//!
//! Conventional layout: the root has `Xposition Yposition Zposition` then three rotation
//! channels; every other joint with channels has three rotation channels, preceded by the
//! three position channels only if it had a position channel in the source (so animated
//! translations are not lost). A joint other than the root without channels (it never
//! moves) keeps `CHANNELS 0`, so the output grows with the input's channels, not with
//! frames × joints. The rotation order is the one asked for, else the joint's own (its
//! listed rotation axes, completed with the missing ones in X, Y, Z order).
//!
//! A joint whose channels already match is copied value for value. Otherwise rotations
//! are decomposed again ([`EulerOrder::angles_near`]) close to the source's angles when
//! the rotation axes are listed in the same order, else close to the previous frame's
//! output, so curves stay continuous.

use glam::{DQuat, DVec3};

use super::euler::{Axis, EulerOrder};
use super::model::{Bvh, BvhJoint, Channel};

/// The rotation order of a joint's channels: its rotation axes in listed order,
/// completed with missing axes in X, Y, Z order.
pub fn own_order(channels: &[Channel]) -> EulerOrder {
    let mut axes: Vec<Axis> = channels
        .iter()
        .filter(|c| c.is_rotation())
        .map(|c| c.axis())
        .collect();
    for a in [Axis::X, Axis::Y, Axis::Z] {
        if !axes.contains(&a) {
            axes.push(a);
        }
    }
    EulerOrder::from_axes([axes[0], axes[1], axes[2]]).unwrap_or(EulerOrder::ZXY)
}

/// The exact rotation order of a joint, if it has exactly three rotation channels.
pub(crate) fn exact_order(channels: &[Channel]) -> Option<EulerOrder> {
    let axes: Vec<Axis> = channels
        .iter()
        .filter(|c| c.is_rotation())
        .map(|c| c.axis())
        .collect();
    match axes.as_slice() {
        &[a, b, c] => EulerOrder::from_axes([a, b, c]),
        _ => None,
    }
}

/// The conventional channels for a joint.
pub(crate) fn conventional_channels(with_position: bool, order: EulerOrder) -> Vec<Channel> {
    let mut out = Vec::with_capacity(6);
    if with_position {
        out.extend([Channel::Xposition, Channel::Yposition, Channel::Zposition]);
    }
    out.extend(order.axes().map(Channel::rotation));
    out
}

/// Turns per-frame joint rotations and translations into channel values for a fixed
/// set of joints (their `channels` must be conventional).
/// Joints without channels are skipped (they have no values).
pub(crate) struct Encoder {
    joints: Vec<BvhJoint>,
    /// The joints that have channels, in order: the only ones visited per frame.
    animated: Vec<usize>,
    orders: Vec<EulerOrder>,
    previous: Vec<Option<[f64; 3]>>,
    values: Vec<f64>,
    frames: usize,
}

impl Encoder {
    pub fn new(joints: Vec<BvhJoint>) -> Encoder {
        let orders = joints.iter().map(|j| own_order(&j.channels)).collect();
        let previous = vec![None; joints.len()];
        let animated = (0..joints.len())
            .filter(|&j| !joints[j].channels.is_empty())
            .collect();
        Encoder {
            joints,
            animated,
            orders,
            previous,
            values: Vec::new(),
            frames: 0,
        }
    }

    /// Appends one frame. `pose(j)` gives joint `j`'s translation and rotation;
    /// `hint(j)` optionally gives angles (in the joint's order) the output should stay
    /// close to. Called only for joints with channels.
    pub fn push(
        &mut self,
        mut pose: impl FnMut(usize) -> (DVec3, DQuat),
        mut hint: impl FnMut(usize) -> Option<[f64; 3]>,
    ) {
        for &j in &self.animated {
            let (t, q) = pose(j);
            let order = self.orders[j];
            let angles = match hint(j).or(self.previous[j]) {
                Some(reference) => order.angles_near(q, reference),
                None => order.angles(q),
            };
            self.previous[j] = Some(angles);
            for c in &self.joints[j].channels {
                if !c.is_rotation() {
                    self.values.push(t[c.axis().index()]);
                }
            }
            self.values.extend(angles);
        }
        self.frames += 1;
    }

    pub fn finish(self, frame_time: f64) -> Bvh {
        Bvh::from_valid_parts(self.joints, frame_time, self.frames, self.values)
    }
}

/// The joints of `bvh` with conventional channels.
/// Names with whitespace get `_` instead (other readers split names at spaces), made
/// unique with a numeric suffix if that collides.
/// Joints other than the root without channels keep none.
pub(crate) fn conventional_joints(bvh: &Bvh, order: Option<EulerOrder>) -> Vec<BvhJoint> {
    let mut taken: std::collections::HashSet<String> =
        bvh.joints().iter().map(|j| j.name.clone()).collect();
    // Next suffix to try per base name: each suffix is tried at most once per base, so
    // many names sharing a base (`a b_c`, `a_b c`) cost linear, not quadratic, time.
    let mut next_suffix: std::collections::HashMap<String, usize> = Default::default();
    bvh.joints()
        .iter()
        .map(|j| {
            let is_root = j.parent.is_none();
            let with_position = is_root || j.channels.iter().any(|c| !c.is_rotation());
            let order = order.unwrap_or_else(|| own_order(&j.channels));
            let mut name = j.name.clone();
            if name.chars().any(char::is_whitespace) {
                let base = name.split_whitespace().collect::<Vec<_>>().join("_");
                name = base.clone();
                if taken.contains(&name) {
                    let n = next_suffix.entry(base.clone()).or_insert(2);
                    loop {
                        name = format!("{base}_{n}");
                        *n += 1;
                        if !taken.contains(&name) {
                            break;
                        }
                    }
                }
                taken.insert(name.clone());
            }
            let channels = if is_root || !j.channels.is_empty() {
                conventional_channels(with_position, order)
            } else {
                Vec::new()
            };
            BvhJoint {
                channels,
                name,
                ..j.clone()
            }
        })
        .collect()
}

impl Bvh {
    /// The same motion in the conventional layout (see the module docs), every rotation
    /// in `order` if given, else in each joint's own order.
    pub fn to_conventional(&self, order: Option<EulerOrder>) -> Bvh {
        let joints = conventional_joints(self, order);
        let same: Vec<bool> = joints
            .iter()
            .zip(self.joints())
            .map(|(new, old)| new.channels == old.channels)
            .collect();
        if same.iter().all(|s| *s)
            && joints
                .iter()
                .zip(self.joints())
                .all(|(a, b)| a.name == b.name)
        {
            return self.clone();
        }
        let keeps_angles: Vec<bool> = joints
            .iter()
            .zip(self.joints())
            .map(|(new, old)| exact_order(&old.channels) == exact_order(&new.channels))
            .collect();
        let mut enc = Encoder::new(joints);
        for f in 0..self.frame_count() {
            enc.push(
                |j| (self.local_translation(f, j), self.local_rotation(f, j)),
                |j| keeps_angles[j].then(|| rotation_values(self, f, j)),
            );
        }
        enc.finish(self.frame_time())
    }
}

/// A joint's rotation channel values in listed order (exactly three expected).
fn rotation_values(bvh: &Bvh, frame: usize, joint: usize) -> [f64; 3] {
    let mut out = [0.0; 3];
    let channels = &bvh.joints()[joint].channels;
    let rotations = channels
        .iter()
        .zip(bvh.joint_values(frame, joint))
        .filter(|(c, _)| c.is_rotation())
        .map(|(_, v)| *v);
    for (o, v) in out.iter_mut().zip(rotations) {
        *o = v;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use Channel::*;

    #[test]
    fn own_order_completes_partial_sets() {
        assert_eq!(
            own_order(&[Zrotation, Xrotation, Yrotation]),
            EulerOrder::ZXY
        );
        assert_eq!(own_order(&[Xposition, Yrotation]), EulerOrder::YXZ);
        assert_eq!(own_order(&[]), EulerOrder::XYZ);
        assert_eq!(exact_order(&[Yrotation]), None);
    }
}
