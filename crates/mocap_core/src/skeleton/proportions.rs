//! Rest-pose offsets of the canonical humanoid, scaled from body height.
//!
//! Every length is a fraction of stature `H`. The landmark heights and segment lengths
//! are the classic anthropometric averages of Drillis and Contini (1966), as tabulated in
//! D. A. Winter, *Biomechanics and Motor Control of Human Movement*: hip (greater
//! trochanter) 0.530 H, knee 0.285 H, ankle 0.039 H, shoulder (acromion) 0.818 H, chin
//! 0.870 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, foot length 0.152 H,
//! shoulder breadth 0.259 H, hip breadth 0.191 H. Joint *centres* lie inside those
//! surface landmarks, so we place the shoulder joints ±0.110 H from the midline and the
//! hip joints ±0.050 H, and split the trunk between the hip and shoulder heights into
//! the four spine segments at roughly equal steps. These are a plausible average adult,
//! not a measurement of anyone; real avatars bring their own offsets.
//!
//! Frame: right-handed, +Y up, the character faces +Z, its left is +X; the feet stand on
//! `y = 0`; metres when `H` is in metres. Arms lie along ±X (T-pose).

use glam::Vec3;

use super::joint::Joint;

/// Height of the pelvis joint (`Hips`), fraction of stature.
pub const HIPS_HEIGHT: f32 = 0.545;
/// Height of the hip joint centres (greater trochanter level).
pub const HIP_JOINT_HEIGHT: f32 = 0.530;
/// Lateral distance of each hip joint centre from the midline.
pub const HIP_JOINT_HALF_WIDTH: f32 = 0.050;
/// Knee height.
pub const KNEE_HEIGHT: f32 = 0.285;
/// Ankle height.
pub const ANKLE_HEIGHT: f32 = 0.039;
/// Foot length, heel to toe tip; the ankle sits a quarter of it in front of the heel
/// and the ball of the foot (the `Toes` joint) three quarters.
pub const FOOT_LENGTH: f32 = 0.152;
/// Heights of `Spine`, `Chest`, `UpperChest` (lower thorax to upper thorax).
pub const SPINE_HEIGHTS: [f32; 3] = [0.595, 0.670, 0.740];
/// Neck base height (acromion level).
pub const NECK_HEIGHT: f32 = 0.818;
/// Head joint height (chin level, the top of the neck).
pub const HEAD_HEIGHT: f32 = 0.870;
/// Clavicle root: height and lateral distance from the midline.
pub const CLAVICLE_ROOT: (f32, f32) = (0.800, 0.020);
/// Shoulder joint centre: height and lateral distance from the midline.
pub const SHOULDER_JOINT: (f32, f32) = (0.810, 0.110);
/// Upper arm length (shoulder joint to elbow).
pub const UPPER_ARM: f32 = 0.186;
/// Forearm length (elbow to wrist).
pub const FOREARM: f32 = 0.146;
/// Hand length (wrist to fingertip).
pub const HAND: f32 = 0.108;

/// World position of a joint of the full canonical skeleton in the rest pose, as a
/// fraction of stature (multiply by the height).
pub fn rest_position(joint: Joint) -> Vec3 {
    use Joint::*;
    let ball_of_foot = 0.75 * FOOT_LENGTH - 0.25 * FOOT_LENGTH;
    let (clav_y, clav_x) = CLAVICLE_ROOT;
    let (sh_y, sh_x) = SHOULDER_JOINT;
    let left = match joint {
        Hips => return Vec3::new(0.0, HIPS_HEIGHT, 0.0),
        Spine => return Vec3::new(0.0, SPINE_HEIGHTS[0], 0.0),
        Chest => return Vec3::new(0.0, SPINE_HEIGHTS[1], 0.0),
        UpperChest => return Vec3::new(0.0, SPINE_HEIGHTS[2], 0.0),
        Neck => return Vec3::new(0.0, NECK_HEIGHT, 0.0),
        Head => return Vec3::new(0.0, HEAD_HEIGHT, 0.0),
        LeftShoulder | RightShoulder => Vec3::new(clav_x, clav_y, 0.0),
        LeftUpperArm | RightUpperArm => Vec3::new(sh_x, sh_y, 0.0),
        LeftLowerArm | RightLowerArm => Vec3::new(sh_x + UPPER_ARM, sh_y, 0.0),
        LeftHand | RightHand => Vec3::new(sh_x + UPPER_ARM + FOREARM, sh_y, 0.0),
        LeftUpperLeg | RightUpperLeg => Vec3::new(HIP_JOINT_HALF_WIDTH, HIP_JOINT_HEIGHT, 0.0),
        LeftLowerLeg | RightLowerLeg => Vec3::new(HIP_JOINT_HALF_WIDTH, KNEE_HEIGHT, 0.0),
        LeftFoot | RightFoot => Vec3::new(HIP_JOINT_HALF_WIDTH, ANKLE_HEIGHT, 0.0),
        LeftToes | RightToes => Vec3::new(HIP_JOINT_HALF_WIDTH, 0.0, ball_of_foot),
    };
    match joint.side() {
        super::joint::Side::Right => Vec3::new(-left.x, left.y, left.z),
        _ => left,
    }
}

/// Where the bone of a leaf joint ends, relative to the joint, in the rest pose, as a
/// fraction of stature: top of the head, fingertips, toe tips. Zero for other joints
/// (their bone ends at their primary child).
pub fn leaf_tip(joint: Joint) -> Vec3 {
    use Joint::*;
    match joint {
        Head => Vec3::new(0.0, 1.0 - HEAD_HEIGHT, 0.0),
        LeftHand => Vec3::new(HAND, 0.0, 0.0),
        RightHand => Vec3::new(-HAND, 0.0, 0.0),
        LeftToes | RightToes => Vec3::new(0.0, 0.0, 0.25 * FOOT_LENGTH),
        _ => Vec3::ZERO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_lengths_match_the_table() {
        let len = |a: Joint, b: Joint| rest_position(a).distance(rest_position(b));
        assert!((len(Joint::LeftUpperArm, Joint::LeftLowerArm) - UPPER_ARM).abs() < 1e-6);
        assert!((len(Joint::RightLowerArm, Joint::RightHand) - FOREARM).abs() < 1e-6);
        assert!((len(Joint::LeftUpperLeg, Joint::LeftLowerLeg) - 0.245).abs() < 1e-6);
        assert!((len(Joint::LeftLowerLeg, Joint::LeftFoot) - 0.246).abs() < 1e-6);
        // Head top at full stature, toes on the ground.
        let top = rest_position(Joint::Head) + leaf_tip(Joint::Head);
        assert!((top.y - 1.0).abs() < 1e-6);
        assert_eq!(rest_position(Joint::LeftToes).y, 0.0);
        // Heel-to-tip foot length: heel a quarter foot behind the ankle.
        let tip = rest_position(Joint::LeftToes) + leaf_tip(Joint::LeftToes);
        assert!((tip.z + 0.25 * FOOT_LENGTH - FOOT_LENGTH).abs() < 1e-6);
    }
}
