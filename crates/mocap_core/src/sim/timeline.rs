//! What the simulated actor does over time: a calibration prelude, then the clip.
//!
//! The prelude, all facing +Z (the canonical facing, see [`crate::skeleton`]):
//!
//! 1. **T-pose**, standing still ([`Prelude::t_pose_hold`], default 3 s);
//! 2. a smooth move into the **ski pose** ([`Prelude::to_ski`], 1.5 s);
//! 3. the ski pose, held still ([`Prelude::ski_hold`], 3 s): arms straight down at the
//!    sides, knees bent forward (thighs 40° forward of vertical, shins 30° the other way),
//!    pelvis tilted 15° and chest 25° forward, head 35° forward, heels raised 10°;
//! 4. a smooth move into the clip's first frame ([`Prelude::to_clip`], 1.5 s);
//!
//! then the clip plays, optionally looping ([`looped_clip_pose`]: each repeat starts
//! where the previous one ended, blended over [`LOOP_BLEND`] s, so a looping take has no
//! jump a raw gyroscope would see as a 10 000 °/s spike). Between the T-pose and the ski pose every
//! segment a preset instruments turns about a horizontal axis (arms about the facing
//! axis, everything else about the left–right axis), which is what lets calibration pin
//! each sensor's mounting yaw. Moves use a quintic ease profile, so velocity and
//! acceleration are continuous at both ends; the move into the clip arrives
//! with the clip's own initial velocity.

use crate::skeleton::{Joint, Pose, PoseClip, Skeleton};
use glam::Quat;

/// Durations of the calibration prelude, seconds. All may be zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prelude {
    /// Standing still in T-pose.
    pub t_pose_hold: f64,
    /// Moving from T-pose to the ski pose.
    pub to_ski: f64,
    /// Holding the ski pose still.
    pub ski_hold: f64,
    /// Moving from the ski pose to the clip's first frame.
    pub to_clip: f64,
}

impl Default for Prelude {
    fn default() -> Self {
        Prelude {
            t_pose_hold: 3.0,
            to_ski: 1.5,
            ski_hold: 3.0,
            to_clip: 1.5,
        }
    }
}

impl Prelude {
    /// No prelude: the clip starts at time 0.
    pub const NONE: Prelude = Prelude {
        t_pose_hold: 0.0,
        to_ski: 0.0,
        ski_hold: 0.0,
        to_clip: 0.0,
    };

    /// Total duration.
    pub fn duration(&self) -> f64 {
        self.t_pose_hold + self.to_ski + self.ski_hold + self.to_clip
    }

    /// When the T-pose hold ends.
    pub fn t_pose_end(&self) -> f64 {
        self.t_pose_hold
    }

    /// When the ski-pose hold starts and ends.
    pub fn ski_hold_span(&self) -> (f64, f64) {
        let start = self.t_pose_hold + self.to_ski;
        (start, start + self.ski_hold)
    }

    fn is_valid(&self) -> bool {
        [self.t_pose_hold, self.to_ski, self.ski_hold, self.to_clip]
            .iter()
            .all(|d| d.is_finite() && *d >= 0.0)
    }
}

/// World rotations (`bone_to_world`) of the ski pose, for the joints that differ from
/// the T-pose; the rest follow their parent.
fn ski_world_rotations() -> Vec<(Joint, Quat)> {
    let fwd = |deg: f32| Quat::from_rotation_x(deg.to_radians()); // +: top of the bone toward +Z
    let arm_down = 90f32.to_radians();
    vec![
        (Joint::Hips, fwd(15.0)),
        (Joint::Spine, fwd(20.0)),
        (Joint::Chest, fwd(25.0)),
        (Joint::UpperChest, fwd(25.0)),
        (Joint::Neck, fwd(30.0)),
        (Joint::Head, fwd(35.0)),
        (
            Joint::LeftShoulder,
            Quat::from_rotation_z(-10f32.to_radians()),
        ),
        (Joint::LeftUpperArm, Quat::from_rotation_z(-arm_down)),
        (
            Joint::RightShoulder,
            Quat::from_rotation_z(10f32.to_radians()),
        ),
        (Joint::RightUpperArm, Quat::from_rotation_z(arm_down)),
        (Joint::LeftUpperLeg, fwd(-40.0)),
        (Joint::RightUpperLeg, fwd(-40.0)),
        (Joint::LeftLowerLeg, fwd(30.0)),
        (Joint::RightLowerLeg, fwd(30.0)),
        (Joint::LeftFoot, fwd(10.0)),
        (Joint::RightFoot, fwd(10.0)),
        (Joint::LeftToes, Quat::IDENTITY),
        (Joint::RightToes, Quat::IDENTITY),
    ]
}

/// The ski pose on `skeleton`, root lowered so the ankles stay at T-pose height.
pub fn ski_pose(skeleton: &Skeleton) -> Pose {
    let targets = ski_world_rotations();
    let mut world = [Quat::IDENTITY; Joint::COUNT];
    let mut pose = skeleton.rest_pose();
    for bone in skeleton.bones() {
        let j = bone.joint;
        let parent_world = skeleton
            .parent(j)
            .map_or(Quat::IDENTITY, |p| world[p.index()]);
        let w = targets
            .iter()
            .find(|(t, _)| *t == j)
            .map_or(parent_world, |&(_, q)| q);
        world[j.index()] = w;
        pose.set_rotation(j, parent_world.inverse() * w);
    }
    let ankle_y = |p: &Pose| {
        let w = skeleton.forward_kinematics(p);
        [Joint::LeftFoot, Joint::RightFoot]
            .iter()
            .filter_map(|&j| w.position(j))
            .map(|v| v.y)
            .fold(f32::INFINITY, f32::min)
    };
    let rest = skeleton.rest_pose();
    let (a, b) = (ankle_y(&rest), ankle_y(&pose));
    if a.is_finite() && b.is_finite() {
        pose.root_position.y -= b - a;
    }
    pose
}

/// Quintic ease (0 → 1) with zero first and second derivatives at both ends, so the
/// simulated accelerometers see no jerk spikes where a move starts or stops.
fn ease(x: f64) -> f32 {
    let x = x.clamp(0.0, 1.0);
    (x * x * x * (10.0 + x * (-15.0 + 6.0 * x))) as f32
}

/// How long each repeat of a looping clip blends out of the previous repeat's end, seconds
/// (at most a quarter of the clip).
pub const LOOP_BLEND: f64 = 0.5;

/// The pose at time `c ≥ 0` of `clip` played over and over the way a person repeats a
/// move: the first play runs to `P = D − B` (clip duration `D`, blend `B` =
/// [`LOOP_BLEND`], at most `D / 4`); repeat `k ≥ 1` covers `[kP, (k + 1)P)` and during its
/// first `B` seconds turns (quintic ease, so velocity stays continuous) from the previous
/// repeat's tail (`clip(P + u)`) into the clip's start (`clip(u)`). Repeat `k` is moved
/// horizontally by `k · Δ`, `Δ` being the root's horizontal travel from `clip(0)` to
/// `clip(P)`, so the actor carries on from where it stopped instead of jumping back.
/// Negative `c` gives the first frame. The simulated suit and the truth report
/// (`mocap_record::truth`) both play loops through this.
pub fn looped_clip_pose(clip: &PoseClip, c: f64) -> Pose {
    let d = clip.duration();
    if !(d > 0.0 && c.is_finite()) || c <= 0.0 {
        return clip.sample(c.max(0.0));
    }
    let b = LOOP_BLEND.min(d / 4.0);
    let period = d - b;
    let repeat = (c / period).floor();
    let u = (c - repeat * period).clamp(0.0, period);
    let travel = {
        let (a, e) = (
            clip.sample(0.0).root_position,
            clip.sample(period).root_position,
        );
        glam::Vec3::new(e.x - a.x, 0.0, e.z - a.z)
    };
    let shifted = |mut p: Pose, k: f64| {
        p.root_position += travel * k as f32;
        p
    };
    let head = shifted(clip.sample(u), repeat);
    if repeat >= 1.0 && u < b {
        let tail = shifted(clip.sample(period + u), repeat - 1.0);
        tail.interpolate(&head, ease(u / b))
    } else {
        head
    }
}

/// How far the clip is run backwards in time ahead of its first frame while blending in
/// (seconds of clip motion at most), see [`Timeline::pose_at`].
const LEAD_IN: f64 = 0.2;

/// The actor's motion: prelude then clip.
#[derive(Clone, Debug)]
pub struct Timeline {
    prelude: Prelude,
    t_pose: Pose,
    ski: Pose,
    clip: PoseClip,
    looping: bool,
    /// The latest calls for the calibration poses ([`Timeline::recall`]), oldest first:
    /// at most the last two (the one before is needed while the last one's move lasts).
    recalls: Vec<Recall>,
}

/// A call for the calibration poses again: from `at`, the actor moves into the T-pose
/// over [`RECALL_MOVE`] seconds, then performs `prelude` and the clip from its start, all
/// moved horizontally by `shift` (to where the actor was).
#[derive(Clone, Copy, Debug)]
struct Recall {
    at: f64,
    shift: glam::Vec3,
    prelude: Prelude,
}

/// Calls in the first this many seconds are the host starting the actor (one start byte
/// per link, the first of which started it), not a call to do the poses again.
pub const RECALL_GRACE: f64 = 0.5;
/// Seconds a recalled actor takes to move from where it is into the T-pose.
pub const RECALL_MOVE: f64 = 1.0;
/// Seconds a recalled actor holds the T-pose at least: a host's calibration counts down
/// 3 s (the CLI's and the plugin's default) and then captures 1 s from when it called,
/// which this covers with a second to spare after the move.
pub const RECALL_T_POSE: f64 = 5.0;

impl Timeline {
    /// Prelude, then `clip`, on `skeleton`. The prelude stands where the clip starts
    /// (its first frame's horizontal root position). Invalid (negative or non-finite)
    /// prelude durations are replaced by the defaults.
    pub fn new(skeleton: &Skeleton, clip: PoseClip, prelude: Prelude, looping: bool) -> Self {
        let prelude = if prelude.is_valid() {
            prelude
        } else {
            Prelude::default()
        };
        let start = clip.sample(0.0).root_position;
        let mut t_pose = skeleton.rest_pose();
        t_pose.root_position.x = start.x;
        t_pose.root_position.z = start.z;
        let mut ski = ski_pose(skeleton);
        ski.root_position.x = start.x;
        ski.root_position.z = start.z;
        Timeline {
            prelude,
            t_pose,
            ski,
            clip,
            looping,
            recalls: Vec::new(),
        }
    }

    /// Calls the actor to the calibration poses again at time `at` (seconds from the
    /// start, not before the previous call): as a person does when the host starts a
    /// calibration, it moves from wherever it is into the T-pose over [`RECALL_MOVE`]
    /// seconds (blending out of its motion, so velocity stays continuous), holds it for
    /// the prelude's T-pose time but at least [`RECALL_T_POSE`], does the rest of the
    /// prelude, and plays the clip again from its start, where it now stands. A call is
    /// not needed, and ignored, while the actor holds the T-pose with at least
    /// `RECALL_T_POSE − RECALL_MOVE` seconds of it left; one in the first
    /// [`RECALL_GRACE`] seconds (the host starting the actor), within [`RECALL_MOVE`] of
    /// the previous call, or before it, is ignored too. Returns whether this one was taken.
    pub fn recall(&mut self, at: f64) -> bool {
        if !at.is_finite() || self.recalls.last().is_some_and(|r| at < r.at + RECALL_MOVE) {
            return false;
        }
        let (since, hold) = match self.recalls.last() {
            Some(r) => (at - r.at - RECALL_MOVE, r.prelude.t_pose_hold),
            None if at < RECALL_GRACE => return false,
            None => (at, self.prelude.t_pose_hold),
        };
        if (0.0..hold).contains(&since) && hold - since >= RECALL_T_POSE - RECALL_MOVE {
            return false;
        }
        let here = self.pose_at(at).root_position;
        let start = self.clip.sample(0.0).root_position;
        let shift = glam::Vec3::new(here.x - start.x, 0.0, here.z - start.z);
        let prelude = Prelude {
            t_pose_hold: self.prelude.t_pose_hold.max(RECALL_T_POSE),
            ..self.prelude
        };
        self.recalls.push(Recall { at, shift, prelude });
        if self.recalls.len() > 2 {
            self.recalls.remove(0);
        }
        true
    }

    /// When the latest call for the calibration poses was made, if any.
    pub fn last_recall(&self) -> Option<f64> {
        self.recalls.last().map(|r| r.at)
    }

    /// The prelude's timings.
    pub fn prelude(&self) -> &Prelude {
        &self.prelude
    }

    /// When the clip's first frame is reached after the first prelude (a call for the
    /// calibration poses plays it again later: [`Timeline::current_clip_start`]).
    pub fn clip_start(&self) -> f64 {
        self.prelude.duration()
    }

    /// When the clip's first frame is reached in the performance under way: after the
    /// latest call for the calibration poses ([`Timeline::recall`]), else
    /// [`Timeline::clip_start`].
    pub fn current_clip_start(&self) -> f64 {
        self.recalls.last().map_or(self.clip_start(), |r| {
            r.at + RECALL_MOVE + r.prelude.duration()
        })
    }

    /// The clip.
    pub fn clip(&self) -> &PoseClip {
        &self.clip
    }

    /// Total duration (the first prelude + one play of the clip, calls for the
    /// calibration poses left out); a looping timeline goes on after.
    pub fn duration(&self) -> f64 {
        self.clip_start() + self.clip.duration()
    }

    /// `true` once a non-looping timeline has played its clip to the end (after the
    /// latest call for the calibration poses, if any).
    pub fn finished(&self, t: f64) -> bool {
        !self.looping && t > self.current_clip_start() + self.clip.duration()
    }

    /// The clip extended before its first frame (`before < 0`) with its initial velocity,
    /// tapering off (`LEAD_IN · tanh(before / LEAD_IN)`): blending the ski pose into this
    /// instead of into a frozen first frame makes the actor arrive at frame 0 already
    /// moving the way the clip moves, so velocity is continuous there.
    fn lead_in(&self, before: f64) -> Pose {
        let first = self.clip.sample(0.0);
        let ft = self.clip.frame_time();
        if self.clip.poses().len() < 2 || ft <= 0.0 {
            return first;
        }
        let second = self.clip.poses()[1];
        let g = (LEAD_IN * (before / LEAD_IN).tanh() / ft) as f32;
        let mut pose = first;
        pose.root_position = first.root_position + (second.root_position - first.root_position) * g;
        for j in Joint::ALL {
            let (a, b) = (first.rotation(j), second.rotation(j));
            let step = (a.inverse() * b).to_scaled_axis();
            pose.set_rotation(j, a * Quat::from_scaled_axis(step * g));
        }
        pose
    }

    /// The pose at time `t` (seconds from the start of the prelude). After three calls
    /// or more ([`Timeline::recall`]), times before the last call but one are answered as
    /// if the calls before it had not been made (a simulation only asks about the time it
    /// is at).
    pub fn pose_at(&self, t: f64) -> Pose {
        self.pose_with(&self.recalls, t)
    }

    /// The pose at `t` with only the calls `recalls` made.
    fn pose_with(&self, recalls: &[Recall], t: f64) -> Pose {
        match recalls.split_last() {
            Some((r, earlier)) if t >= r.at => {
                let u = t - r.at;
                if u < RECALL_MOVE {
                    let mut t_pose = self.t_pose;
                    t_pose.root_position += r.shift;
                    self.pose_with(earlier, t)
                        .interpolate(&t_pose, ease(u / RECALL_MOVE))
                } else {
                    self.performed(&r.prelude, r.shift, u - RECALL_MOVE)
                }
            }
            Some((_, earlier)) => self.pose_with(earlier, t),
            None => self.performed(&self.prelude, glam::Vec3::ZERO, t),
        }
    }

    /// `prelude` then the clip, moved horizontally by `shift`, at `t` seconds from the
    /// prelude's start.
    fn performed(&self, p: &Prelude, shift: glam::Vec3, t: f64) -> Pose {
        let t1 = p.t_pose_hold;
        let t2 = t1 + p.to_ski;
        let t3 = t2 + p.ski_hold;
        let t4 = t3 + p.to_clip;
        let mut pose = if t < t1 {
            self.t_pose
        } else if t < t2 {
            self.t_pose
                .interpolate(&self.ski, ease((t - t1) / p.to_ski))
        } else if t < t3 {
            self.ski
        } else if t < t4 {
            self.ski
                .interpolate(&self.lead_in(t - t4), ease((t - t3) / p.to_clip))
        } else if self.looping {
            looped_clip_pose(&self.clip, t - t4)
        } else {
            self.clip.sample(t - t4)
        };
        if shift != glam::Vec3::ZERO {
            pose.root_position += shift;
        }
        pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::angle_between;
    use glam::Vec3;

    #[test]
    fn every_instrumented_segment_turns_about_a_horizontal_axis_between_the_poses() {
        let body = Skeleton::humanoid(1.75).unwrap();
        let t = body.forward_kinematics(&body.rest_pose());
        let s = body.forward_kinematics(&ski_pose(&body));
        for site in crate::skeleton::SensorPreset::Full17.sites() {
            let (a, b) = (
                t.rotation(site.joint).unwrap(),
                s.rotation(site.joint).unwrap(),
            );
            let turn = b * a.inverse();
            let (axis, angle) = turn.to_axis_angle();
            assert!(
                angle > 9f32.to_radians(),
                "{} turns only {angle}",
                site.name
            );
            assert!(
                axis.y.abs() < 1e-3,
                "{} turns about a tilted axis {axis}",
                site.name
            );
        }
        // Arms hang straight down, ankles stay at their height.
        let dir =
            s.position(Joint::LeftLowerArm).unwrap() - s.position(Joint::LeftUpperArm).unwrap();
        assert!(dir.normalize().abs_diff_eq(-Vec3::Y, 1e-4), "{dir}");
        let ankle = |w: &crate::skeleton::WorldPose| w.position(Joint::LeftFoot).unwrap().y;
        assert!((ankle(&t) - ankle(&s)).abs() < 1e-4);
    }

    #[test]
    fn a_looping_clip_carries_on_without_jumps() {
        let body = Skeleton::humanoid(1.75).unwrap();
        // Two seconds of a forearm swinging 90° while the root walks 1 m along +X.
        let poses: Vec<Pose> = (0..=20)
            .map(|i| {
                let mut p = body.rest_pose();
                p.root_position.x = i as f32 * 0.05;
                p.set_rotation(
                    Joint::LeftLowerArm,
                    Quat::from_rotation_y(i as f32 * 0.0785),
                );
                p
            })
            .collect();
        let clip = PoseClip::new(0.1, poses).unwrap();
        let period = 2.0 - LOOP_BLEND;
        let (mut t, dt) = (0.0, 0.01);
        let mut largest = 0f32;
        while t < 10.0 {
            let (a, b) = (looped_clip_pose(&clip, t), looped_clip_pose(&clip, t + dt));
            largest = largest.max(angle_between(
                a.rotation(Joint::LeftLowerArm),
                b.rotation(Joint::LeftLowerArm),
            ));
            assert!(
                (b.root_position - a.root_position).length() < 0.02,
                "root jumps at {t}"
            );
            t += dt;
        }
        // Without the blend the forearm would jump back 67.5°; closing that gap over
        // 0.5 s with the quintic ease (peak slope 1.875 / B) turns it ≤ 2.6° per 10 ms.
        assert!(largest.to_degrees() < 2.7, "{largest}");
        // Repeat k starts k · 0.75 m further on, exactly at the clip's pose after the blend.
        let p = looped_clip_pose(&clip, 3.0 * period + LOOP_BLEND);
        let q = clip.sample(LOOP_BLEND);
        assert!((p.root_position.x - (q.root_position.x + 3.0 * 0.05 * 15.0)).abs() < 1e-5);
        assert!(
            angle_between(
                p.rotation(Joint::LeftLowerArm),
                q.rotation(Joint::LeftLowerArm)
            ) < 1e-5
        );
        // The first play is the clip itself.
        assert_eq!(looped_clip_pose(&clip, 1.2), clip.sample(1.2));
    }

    #[test]
    fn timeline_is_continuous_and_holds_still_in_the_holds() {
        let body = Skeleton::humanoid(1.75).unwrap();
        let mut moving = body.rest_pose();
        moving.set_rotation(Joint::LeftLowerArm, Quat::from_rotation_y(1.0));
        let clip = PoseClip::new(0.5, vec![moving, body.rest_pose()]).unwrap();
        let tl = Timeline::new(&body, clip, Prelude::default(), false);
        assert_eq!(tl.pose_at(0.5), tl.pose_at(2.9));
        assert_eq!(tl.pose_at(4.6), tl.pose_at(7.4));
        let mut t = 0.0;
        while t < tl.duration() {
            let (a, b) = (tl.pose_at(t), tl.pose_at(t + 0.01));
            for j in Joint::ALL {
                assert!(
                    angle_between(a.rotation(j), b.rotation(j)) < 0.05,
                    "jump at {t} in {j}"
                );
            }
            t += 0.01;
        }
        assert!(
            angle_between(
                tl.pose_at(tl.clip_start()).rotation(Joint::LeftLowerArm),
                Quat::from_rotation_y(1.0)
            ) < 1e-4
        );
        assert!(tl.finished(tl.duration() + 0.1));
    }

    #[test]
    fn a_recalled_actor_moves_smoothly_into_the_t_pose_does_the_poses_and_dances_again() {
        let body = Skeleton::humanoid(1.75).unwrap();
        // A clip that walks 1 m along +X with a swinging forearm.
        let poses: Vec<Pose> = (0..40)
            .map(|k| {
                let mut p = body.rest_pose();
                p.root_position.x += k as f32 * 0.025;
                p.set_rotation(
                    Joint::LeftLowerArm,
                    Quat::from_rotation_y((k as f32 * 0.1).sin()),
                );
                p
            })
            .collect();
        let clip = PoseClip::new(0.05, poses).unwrap();
        let plain = Timeline::new(&body, clip.clone(), Prelude::default(), true);
        let mut tl = plain.clone();
        // In its first T-pose hold with 2 s left (< 4 s): the call is taken…
        assert!(tl.clone().recall(1.0));
        // … but not in the first half second (the host starting the suit's links).
        assert!(!tl.clone().recall(0.2));
        // … but not while it holds a T-pose for more than 4 s yet.
        let long = Prelude {
            t_pose_hold: 5.0,
            ..Prelude::default()
        };
        let mut fresh = Timeline::new(&body, clip.clone(), long, true);
        assert!(!fresh.recall(0.5));
        assert!(fresh.recall(1.5));
        // Dancing at 10.2 s (the clip started at 9 s): called.
        let at = 10.2;
        assert!(tl.recall(at));
        assert_eq!(tl.last_recall(), Some(at));
        // The calls of one request (one start byte per link) make one.
        assert!(!tl.recall(at + 0.1));
        // Before the call nothing changed.
        for t in [0.0, 4.0, 9.5, 10.19] {
            assert_eq!(tl.pose_at(t), plain.pose_at(t));
        }
        // Smooth through the call and the move: no jump, and velocity continuous at the
        // call (the move blends out of the motion).
        let mut t = at - 0.5;
        while t < at + RECALL_MOVE + 1.0 {
            let (a, b) = (tl.pose_at(t), tl.pose_at(t + 0.01));
            assert!((a.root_position - b.root_position).length() < 0.01, "{t}");
            for j in Joint::ALL {
                assert!(
                    angle_between(a.rotation(j), b.rotation(j)) < 0.05,
                    "jump at {t} in {j}"
                );
            }
            t += 0.01;
        }
        let h = 1e-3;
        let speed = |tl: &Timeline, t: f64| {
            (tl.pose_at(t + h).root_position - tl.pose_at(t - h).root_position) / (2.0 * h as f32)
        };
        assert!((speed(&tl, at + h) - speed(&plain, at - h)).length() < 0.02);
        // In the T-pose where it stood, for at least RECALL_T_POSE.
        let here = plain.pose_at(at).root_position;
        let held = tl.pose_at(at + RECALL_MOVE + 0.01);
        assert_eq!(held, tl.pose_at(at + RECALL_MOVE + RECALL_T_POSE - 0.01));
        assert!((held.root_position.x - here.x).abs() < 1e-5);
        assert!((held.root_position.z - here.z).abs() < 1e-5);
        for j in Joint::ALL {
            assert!(angle_between(held.rotation(j), body.rest_pose().rotation(j)) < 1e-6);
        }
        // Then the ski pose, and the clip from its start, carried on from there.
        let p = tl.prelude;
        let ski_at = at + RECALL_MOVE + RECALL_T_POSE + p.to_ski + 0.5 * p.ski_hold;
        assert_eq!(
            tl.pose_at(ski_at).rotations(),
            plain.pose_at(5.0).rotations()
        );
        let clip_at = at + RECALL_MOVE + RECALL_T_POSE + p.to_ski + p.ski_hold + p.to_clip;
        assert_eq!(plain.current_clip_start(), plain.clip_start());
        assert!((tl.current_clip_start() - clip_at).abs() < 1e-9);
        let again = tl.pose_at(clip_at + 0.3);
        assert_eq!(again.rotations(), plain.pose_at(9.3).rotations());
        let moved = again.root_position - plain.pose_at(9.3).root_position;
        assert!((moved.x - (here.x - plain.pose_at(9.0).root_position.x)).abs() < 1e-5);
        // A second call during the recalled dance is taken too.
        assert!(tl.recall(clip_at + 2.0));
        let ended = Timeline::new(&body, clip, Prelude::default(), false);
        let mut called = ended.clone();
        assert!(called.recall(9.5));
        assert!(ended.finished(12.0) && !called.finished(12.0));
        assert!(called.finished(9.5 + RECALL_MOVE + 5.0 + 1.5 + 3.0 + 1.5 + 2.0 + 0.1));
    }
}
