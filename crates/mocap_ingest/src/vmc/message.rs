//! VMC messages ↔ OSC, through [`rosc`]: the performer's bundle we send, and each
//! received message read into our axes ([`parse_message`]).

use super::error::VmcErrorKind;
use super::frame::BoneTransform;
use super::{BONE_POS, OK, ROOT_POS, TIME, axes};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Pose, Skeleton};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

/// How far from 1 a received rotation's norm may be before it is refused.
pub const ROTATION_NORM_TOLERANCE: f32 = 0.01;

/// The calibration state of `/VMC/Ext/OK` (VMC 2.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationState {
    /// Not calibrated.
    Uncalibrated = 0,
    /// Waiting for the calibration to start.
    WaitingForCalibration = 1,
    /// Calibrating (the pose is not meaningful yet).
    Calibrating = 2,
    /// Calibrated: the pose is the performer's.
    Calibrated = 3,
}

/// What `/VMC/Ext/OK` says about the performer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VmcStatus {
    /// Whether an avatar is loaded (we always have one: the canonical skeleton).
    pub loaded: bool,
    /// The calibration state.
    pub calibration: CalibrationState,
    /// Whether tracking is good (VMC 2.7 tracking status).
    pub tracking: bool,
}

impl VmcStatus {
    /// Loaded, calibrated, tracking: what a solved pose is sent with.
    pub const CALIBRATED: VmcStatus = VmcStatus {
        loaded: true,
        calibration: CalibrationState::Calibrated,
        tracking: true,
    };
    /// Loaded, calibrating, not tracking yet: what is sent before the calibration ends.
    pub const CALIBRATING: VmcStatus = VmcStatus {
        loaded: true,
        calibration: CalibrationState::Calibrating,
        tracking: false,
    };

    fn message(self) -> OscPacket {
        OscPacket::Message(OscMessage {
            addr: OK.into(),
            args: vec![
                OscType::Int(i32::from(self.loaded)),
                OscType::Int(self.calibration as i32),
                OscType::Int(0), // calibration mode: normal
                OscType::Int(i32::from(self.tracking)),
            ],
        })
    }
}

/// The OSC time tag meaning "immediately".
const IMMEDIATELY: OscTime = OscTime {
    seconds: 0,
    fractional: 1,
};

fn transform_message(addr: &str, name: &str, position: Vec3, rotation: Quat) -> OscPacket {
    let p = axes::position(position);
    let q = axes::rotation(rotation.normalize());
    OscPacket::Message(OscMessage {
        addr: addr.into(),
        args: vec![
            OscType::String(name.into()),
            OscType::Float(p.x),
            OscType::Float(p.y),
            OscType::Float(p.z),
            OscType::Float(q.x),
            OscType::Float(q.y),
            OscType::Float(q.z),
            OscType::Float(q.w),
        ],
    })
}

fn time_message(time: f64) -> OscPacket {
    OscPacket::Message(OscMessage {
        addr: TIME.into(),
        args: vec![OscType::Float(time as f32)],
    })
}

/// One frame of a performer, as one bundle: `/VMC/Ext/Root/Pos` (`root`, at the origin,
/// identity), then `/VMC/Ext/Bone/Pos` for every bone of `skeleton` in hierarchy order
/// (`Hips` at the pose's root position with its world rotation, the others at their rest
/// offsets with their local rotations), then `/VMC/Ext/OK` and `/VMC/Ext/T` (`time`,
/// seconds). Everything is converted to Unity's axes ([`axes`]).
pub fn performer_bundle(
    skeleton: &Skeleton,
    pose: &Pose,
    time: f64,
    status: VmcStatus,
) -> OscPacket {
    let mut content = Vec::with_capacity(skeleton.bones().len() + 3);
    content.push(transform_message(
        ROOT_POS,
        "root",
        Vec3::ZERO,
        Quat::IDENTITY,
    ));
    for bone in skeleton.bones() {
        let position = match skeleton.parent(bone.joint) {
            Some(_) => bone.offset,
            None => pose.root_position,
        };
        content.push(transform_message(
            BONE_POS,
            bone.joint.name(),
            position,
            pose.rotation(bone.joint),
        ));
    }
    content.push(status.message());
    content.push(time_message(time));
    OscPacket::Bundle(OscBundle {
        timetag: IMMEDIATELY,
        content,
    })
}

/// A bundle with only `/VMC/Ext/OK` and `/VMC/Ext/T`: the performer is there but has no
/// pose yet (while calibrating).
pub fn status_bundle(time: f64, status: VmcStatus) -> OscPacket {
    OscPacket::Bundle(OscBundle {
        timetag: IMMEDIATELY,
        content: vec![status.message(), time_message(time)],
    })
}

/// One received VMC message, read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParsedMessage {
    /// `/VMC/Ext/Root/Pos`, in our axes.
    Root(BoneTransform),
    /// `/VMC/Ext/Bone/Pos` of a bone we model, in our axes, local to its parent.
    Bone(Joint, BoneTransform),
    /// `/VMC/Ext/Bone/Pos` of a bone we do not model (fingers, eyes, jaw, …).
    IgnoredBone,
    /// `/VMC/Ext/OK`: loaded, and (VMC 2.5+) calibration state and mode.
    Ok {
        /// 1 when an avatar is loaded.
        loaded: i32,
        /// Calibration state, if sent.
        calibration_state: Option<i32>,
    },
    /// `/VMC/Ext/T`: the sender's time, seconds.
    Time(f64),
    /// Another address (blend shapes, cameras, devices, …): not read.
    Other,
}

fn number(arg: &OscType) -> Option<f32> {
    match *arg {
        OscType::Float(v) => Some(v),
        OscType::Double(v) => Some(v as f32),
        _ => None,
    }
}

fn int(arg: &OscType) -> Option<i32> {
    match *arg {
        OscType::Int(v) => Some(v),
        OscType::Long(v) => i32::try_from(v).ok(),
        _ => None,
    }
}

/// Name and transform (Unity axes in, ours out) of a Root/Bone message.
fn transform(args: &[OscType]) -> Result<(&str, BoneTransform), VmcErrorKind> {
    let Some(OscType::String(name)) = args.first() else {
        return Err(VmcErrorKind::BadArguments);
    };
    if args.len() < 8 {
        return Err(VmcErrorKind::BadArguments);
    }
    let mut v = [0f32; 7];
    for (slot, arg) in v.iter_mut().zip(&args[1..8]) {
        *slot = number(arg).ok_or(VmcErrorKind::BadArguments)?;
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(VmcErrorKind::NonFinite);
    }
    let q = Quat::from_xyzw(v[3], v[4], v[5], v[6]);
    if (q.length() - 1.0).abs() > ROTATION_NORM_TOLERANCE {
        return Err(VmcErrorKind::BadRotation);
    }
    Ok((
        name,
        BoneTransform {
            position: axes::position(Vec3::new(v[0], v[1], v[2])),
            rotation: axes::rotation(q.normalize()),
        },
    ))
}

/// Reads one message. Errors name what was wrong; addresses that are not VMC's bone,
/// root, OK or time messages are [`ParsedMessage::Other`].
pub fn parse_message(msg: &OscMessage) -> Result<ParsedMessage, VmcErrorKind> {
    match msg.addr.as_str() {
        ROOT_POS => transform(&msg.args).map(|(_, t)| ParsedMessage::Root(t)),
        BONE_POS => {
            let (name, t) = transform(&msg.args)?;
            Ok(match Joint::from_name(name) {
                Some(joint) => ParsedMessage::Bone(joint, t),
                None => ParsedMessage::IgnoredBone,
            })
        }
        OK => {
            let loaded = msg
                .args
                .first()
                .and_then(int)
                .ok_or(VmcErrorKind::BadArguments)?;
            Ok(ParsedMessage::Ok {
                loaded,
                calibration_state: msg.args.get(1).and_then(int),
            })
        }
        TIME => {
            let t = msg
                .args
                .first()
                .and_then(number)
                .ok_or(VmcErrorKind::BadArguments)?;
            if !t.is_finite() {
                return Err(VmcErrorKind::NonFinite);
            }
            Ok(ParsedMessage::Time(f64::from(t)))
        }
        _ => Ok(ParsedMessage::Other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vmc::frame::VmcFrame;
    use mocap_core::frames::angle_between;
    use std::time::Instant;

    /// A pose through the bundle (encoded and decoded by rosc) and back into a pose of the
    /// same skeleton: every world rotation and the hips position survive.
    #[test]
    fn a_pose_round_trips_through_the_bundle() {
        let body = Skeleton::humanoid(1.75).unwrap();
        let mut pose = body.rest_pose();
        pose.root_position = mocap_core::glam::Vec3::new(0.3, 0.95, -1.2);
        for (i, j) in Joint::ALL.into_iter().enumerate() {
            let axis = Vec3::new(1.0, (i as f32 * 0.7).sin(), (i as f32 * 1.3).cos()).normalize();
            pose.set_rotation(j, Quat::from_axis_angle(axis, 0.1 + i as f32 * 0.13));
        }
        let bytes =
            rosc::encoder::encode(&performer_bundle(&body, &pose, 12.5, VmcStatus::CALIBRATED))
                .unwrap();
        let (_, packet) = rosc::decoder::decode_udp(&bytes).unwrap();
        let OscPacket::Bundle(b) = packet else {
            panic!("not a bundle")
        };
        let mut frame = VmcFrame {
            host_time: Instant::now(),
            sender_time: None,
            from: "127.0.0.1:1".parse().unwrap(),
            root: BoneTransform::IDENTITY,
            bones: [None; Joint::COUNT],
        };
        let mut ok = None;
        for p in &b.content {
            let OscPacket::Message(m) = p else {
                panic!("nested bundle")
            };
            match parse_message(m).unwrap() {
                ParsedMessage::Root(t) => frame.root = t,
                ParsedMessage::Bone(j, t) => frame.bones[j.index()] = Some(t),
                ParsedMessage::Time(t) => frame.sender_time = Some(t),
                ParsedMessage::Ok {
                    loaded,
                    calibration_state,
                } => ok = Some((loaded, calibration_state)),
                other => panic!("unexpected {other:?}"),
            }
        }
        assert_eq!(ok, Some((1, Some(3))));
        assert_eq!(frame.sender_time, Some(12.5));
        let back = frame.pose(&body);
        assert!(back.root_position.abs_diff_eq(pose.root_position, 1e-6));
        let a = body.forward_kinematics(&pose);
        let b = body.forward_kinematics(&back);
        for j in Joint::ALL {
            assert!(angle_between(a.rotation(j).unwrap(), b.rotation(j).unwrap()) < 1e-5);
            assert!(
                a.position(j)
                    .unwrap()
                    .abs_diff_eq(b.position(j).unwrap(), 1e-5)
            );
        }
    }

    /// On the wire the bone is in Unity's axes: a left upper arm lowered to the side
    /// (ours: −90° about +Z) points down in both frames, and its rest offset (towards the
    /// actor's left, +X here) is at −X in Unity.
    #[test]
    fn the_wire_is_in_unity_axes() {
        let body = Skeleton::humanoid(1.75).unwrap();
        let mut pose = body.rest_pose();
        let lowered = Quat::from_rotation_z(-90f32.to_radians());
        pose.set_rotation(Joint::LeftUpperArm, lowered);
        let OscPacket::Bundle(b) = performer_bundle(&body, &pose, 0.0, VmcStatus::CALIBRATED)
        else {
            panic!()
        };
        let msg = b
            .content
            .iter()
            .find_map(|p| match p {
                OscPacket::Message(m)
                    if m.args.first() == Some(&OscType::String("LeftUpperArm".into())) =>
                {
                    Some(m.clone())
                }
                _ => None,
            })
            .unwrap();
        let f: Vec<f32> = msg.args[1..].iter().map(|a| number(a).unwrap()).collect();
        assert!(f[0] < 0.0, "offset towards the actor's left is −X in Unity");
        let unity = Quat::from_xyzw(f[3], f[4], f[5], f[6]);
        // In Unity the upper arm's rest direction is the actor's left, −X; lowered, down.
        assert!((unity * -Vec3::X).abs_diff_eq(-Vec3::Y, 1e-5));
    }

    #[test]
    fn bad_messages_are_named() {
        let msg = |addr: &str, args: Vec<OscType>| OscMessage {
            addr: addr.into(),
            args,
        };
        let floats = |v: [f32; 7]| v.into_iter().map(OscType::Float);
        let bone = |v: [f32; 7]| {
            let mut a = vec![OscType::String("Head".into())];
            a.extend(floats(v));
            a
        };
        assert_eq!(
            parse_message(&msg(BONE_POS, bone([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))),
            Ok(ParsedMessage::Bone(Joint::Head, BoneTransform::IDENTITY))
        );
        assert_eq!(
            parse_message(&msg(
                BONE_POS,
                bone([0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0, 1.0])
            )),
            Err(VmcErrorKind::NonFinite)
        );
        assert_eq!(
            parse_message(&msg(BONE_POS, bone([0.0; 7]))),
            Err(VmcErrorKind::BadRotation)
        );
        assert_eq!(
            parse_message(&msg(BONE_POS, vec![OscType::Int(3)])),
            Err(VmcErrorKind::BadArguments)
        );
        assert_eq!(
            parse_message(&msg(ROOT_POS, floats([0.0; 7]).collect())),
            Err(VmcErrorKind::BadArguments)
        );
        assert_eq!(
            parse_message(&msg(TIME, vec![OscType::String("x".into())])),
            Err(VmcErrorKind::BadArguments)
        );
        let mut finger = bone([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        finger[0] = OscType::String("LeftIndexProximal".into());
        assert_eq!(
            parse_message(&msg(BONE_POS, finger)),
            Ok(ParsedMessage::IgnoredBone)
        );
        assert_eq!(
            parse_message(&msg("/VMC/Ext/Blend/Val", vec![])),
            Ok(ParsedMessage::Other)
        );
    }
}
