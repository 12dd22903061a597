//! Keeping every sensor's heading true from the body's own constraints.
//!
//! A 6-axis sensor (the thesis' MPU-6050 DMP, or raw gyro + accelerometer fused on the
//! host) senses gravity but not north: its heading reference drifts (DMP: about 1–2 °/min
//! per sensor; host fusion: whatever part of the gyro bias lies along the vertical).
//! Each sensor drifts its own way, so the body drifts *apart*: a forearm slowly turns
//! out of its elbow's bending plane, a thigh twists against the hips. No single heading
//! reset fixes that. The [`HeadingCorrector`] turns each measured segment about the
//! vertical by its own correction angle, continuously and smoothly, using what the
//! skeleton knows and a sensor does not:
//!
//! - **Hinges** (knees, elbows). The lower segment's long axis stays in the plane the
//!   joint bends in, i.e. perpendicular to the joint's flexion axis fixed in the upper
//!   segment. A heading error between the two turns the lower segment out of that plane
//!   whenever the plane is not horizontal, so the relative heading is observed directly.
//!   The axis is learned per joint from the motion itself (the bending plane's normal,
//!   from the scatter of the lower segment's direction in the upper one's frame, while the
//!   joint bends), since it depends on how the actor stood in the T-pose.
//! - **Posture** (hips, shoulders, neck: ball joints with no fixed plane). Their twist
//!   (rotation of the child about its own long axis against the parent) wanders with
//!   the motion but does not creep: over minutes it keeps the mean it had at the start.
//!   A heading error between two segments adds to that twist in proportion to its
//!   sensitivity (`twist_sensitivity`: for a small swing, how vertical the child is; for
//!   a large one, such as a thigh swung up to sit with the knees up, up to the opposite
//!   sign). So the mean twist, learned over the first
//!   [`HeadingSettings::learn_time`] seconds, is held over the fit's window: one mean
//!   for each sign of the sensitivity (a hanging arm, a standing or a sitting thigh;
//!   an arm raised sideways above the shoulder), each once that sign was seen for about
//!   3 s. The twist differs between the two, and a heading error adds to it with
//!   opposite signs, so one mean over both would cancel. This is a
//!   statistical prior, weaker than a
//!   hinge: a person who sits cross-legged for minutes after standing teaches it a
//!   wrong mean (see the limits).
//! - **Rest.** A segment that is still, or only sways about a fixed mean (a standing
//!   person's trunk twisting a degree or two, a hanging arm), does not turn apart from
//!   a slow turn about the vertical, which is its drift: its corrected heading is held
//!   where it came to rest, whatever the drift does meanwhile, and the turn measures
//!   its drift rate directly — the only absolute heading information the body has.
//!   Two detectors run on every sensor: *still* (every reading within 3°, smoothed over
//!   0.5 s within 1°, for 3 s) and *quiet* (every reading within 8° of the first while a
//!   two-stage 6 s low-pass settles for 36 s, the mean heading of the second half of
//!   that time within 5° of the first half's; then smoothed within 1.5° and every
//!   reading within 8°, for 3 s), both taking no turn faster than 15 °/min for drift.
//!   What is held is the smoothed corrected heading; the correction runs ahead of its
//!   smoothed value by the smoothing's delay times its rate, and eases onto the hold
//!   over 1 s. After a gap in the frames (or with the corrector off meanwhile) rests
//!   start over.
//!
//! Each sensor's heading error is modelled as `a + b·t` (an offset and a steady drift
//! rate, `t` seconds since the corrector started). Every frame, each constraint adds a
//! linear observation of the errors it sees — hinges and posture of a child's error
//! minus its parent's, rest of a sensor's own rate — weighted by how well it sees them
//! (a hinge in its bending plane's normal direction, a posture by its twist's
//! sensitivity, at most as much as for a vertical child), to a weighted least-squares fit whose old observations fade over
//! [`HeadingSettings::window`]. The fit is solved ten times a second (its normal
//! equations by sparse elimination: the constraints join the sensors in a tree); each
//! sensor's applied correction then runs at minus the fitted rate and eases towards
//! minus the fitted error over [`HeadingSettings::follow_time`], so it never jumps and
//! keeps running through moments the constraints cannot see.
//! Relative observations cannot move the body's mean heading, and weak priors keep
//! whatever nothing observes at zero.
//!
//! ## What it cannot do
//! The heading of the body as a whole in the room is not observable from gravity-only
//! sensors: if every sensor drifted the same way, nothing on the body would show it. The
//! mean of the sensors' drifts remains (about `1/√n` of one sensor's when they drift
//! independently) except while the actor stands still; a heading reset (or a
//! magnetometer) removes it. The posture prior assumes the actor's habits over minutes
//! stay the same.
//!
//! ## Frames
//! Segment orientations are `bone_to_world` in the Bevy world (Y up); corrections are
//! turns about world +Y, applied on the left: `q' = Ry(angle) · q`. Axes of the canonical
//! skeleton (see [`crate::skeleton`]): a knee bends about its thigh's local X; an elbow
//! about its upper arm's local Y (palms down in the T-pose), until learned.
//!
//! ## Code
//! This module holds the corrector: its constraints, the hand-over of a lost heading and
//! the corrections it applies. `hinge` learns a hinge's flexion axis, `rest` detects a
//! still or quietly swaying segment, `fit` keeps and solves the fit's normal equations.
//!
//! ```
//! use mocap_core::glam::Quat;
//! use mocap_core::skeleton::{Joint, Skeleton};
//! use mocap_core::solve::{HeadingCorrector, HeadingSettings};
//!
//! let skeleton = Skeleton::humanoid(1.75).unwrap();
//! let mut corrector = HeadingCorrector::new(&skeleton, HeadingSettings::default());
//! // Measured segments of one frame (None: no sensor), corrected in place.
//! let mut measured = [None; Joint::COUNT];
//! measured[Joint::Chest.index()] = Some(Quat::IDENTITY);
//! corrector.apply(0.0, &mut measured);
//! assert!(corrector.correction(Joint::Chest).is_some());
//! ```

use super::calibrate::vertical_twist;
use crate::frames::same_hemisphere;
use crate::skeleton::{Joint, Skeleton};
use core::fmt;
use core::str::FromStr;
use fit::{Normal, UNKNOWNS};
use glam::{Quat, Vec3};
use hinge::HingeAxis;
use rest::{Rest, RestRule};

mod fit;
mod hinge;
mod rest;
#[cfg(test)]
mod tests;

/// Whether headings are corrected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum HeadingMode {
    /// From the body's constraints (hinges, posture, rest).
    #[default]
    Body,
    /// Not at all: each sensor keeps the heading reference of its calibration.
    Off,
}

impl HeadingMode {
    /// The name used on the command line (`body`, `off`).
    pub fn name(self) -> &'static str {
        match self {
            HeadingMode::Body => "body",
            HeadingMode::Off => "off",
        }
    }
}

impl fmt::Display for HeadingMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A heading mode name that is not `body` or `off`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown heading correction `{0}` (one of: body, off)")]
pub struct UnknownHeadingMode(pub String);

impl FromStr for HeadingMode {
    type Err = UnknownHeadingMode;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "body" => Ok(HeadingMode::Body),
            "off" => Ok(HeadingMode::Off),
            other => Err(UnknownHeadingMode(other.to_owned())),
        }
    }
}

/// Tuning of the [`HeadingCorrector`]. Times in seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingSettings {
    /// On or off.
    pub mode: HeadingMode,
    /// How long the fit remembers (observations fade with this time constant): the drift
    /// model (each sensor's heading error growing at a steady rate) has to hold over it.
    pub window: f32,
    /// Time constant with which the applied corrections follow the fit (its rates are
    /// followed at once), so an update never shows as a jump.
    pub follow_time: f32,
    /// Seconds from the first frame over which hinge axes and posture means are learned
    /// before they are used (hinge axes keep learning slowly afterwards).
    pub learn_time: f32,
    /// Largest drift rate believed, degrees per minute: the prior on the fitted rates.
    pub max_rate_deg_per_min: f32,
}

impl Default for HeadingSettings {
    fn default() -> Self {
        HeadingSettings {
            mode: HeadingMode::Body,
            window: 120.0,
            follow_time: 10.0,
            learn_time: 30.0,
            max_rate_deg_per_min: 6.0,
        }
    }
}

/// One sensor's current correction, for display and logs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingCorrection {
    /// The segment the sensor drives.
    pub joint: Joint,
    /// Turn applied about world +Y, radians (counter-clockwise seen from above).
    pub angle: f32,
    /// Learned drift rate being cancelled, radians per second.
    pub rate: f32,
    /// How much the constraints have seen of this sensor lately, 0 (nothing: the
    /// correction runs on its learned rate alone) to 1.
    pub confidence: f32,
    /// Whether the segment is at rest (its heading is being held).
    pub at_rest: bool,
    /// Whether its heading, lost (a raw sensor's gyro clipped), is being found again from
    /// its neighbours ([`HeadingCorrector::heading_lost`]).
    pub reanchoring: bool,
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    Hinge(HingeAxis),
    Posture {
        /// Child long axis (child frame).
        axis: Vec3,
        /// The twist learned while its sensitivity was negative (`[0]`: the child pointing
        /// down, or swung far up in front) and positive (`[1]`).
        sides: [PostureSide; 2],
    },
}

/// The mean twist of a posture constraint's child for one sign of the twist's
/// sensitivity to a heading error ([`twist_sensitivity`]): negative for a child pointing
/// down (a hanging arm, a standing thigh) and for one swung far up in front of its
/// parent (the thigh of a body sitting with its knees up), positive for an arm raised
/// sideways above the shoulder. A child's twist differs between the two, and a heading
/// error adds to it with opposite signs.
#[derive(Clone, Copy, Debug, Default)]
struct PostureSide {
    /// First twist seen on this side (radians): the mean is learned relative to it.
    anchor: Option<f32>,
    /// Sums over the learning time of `c · dt` and `c · (twist − anchor) · dt`, with
    /// `c = min(|s|, 1 / |s|)` (`s`: the twist's sensitivity; the observation's weight,
    /// `min(s², 1)`, over `|s|`): the mean the fit holds is the one for which the
    /// observations balance without drift.
    weight: f32,
    weighted_twist: f32,
}

impl PostureSide {
    /// The mean twist, once the side was seen for long enough.
    fn mean(&self) -> Option<f32> {
        (self.weight >= POSTURE_SIDE_EVIDENCE)
            .then(|| self.anchor.unwrap_or(0.0) + self.weighted_twist / self.weight)
    }
}

#[derive(Clone, Copy, Debug)]
struct Constraint {
    parent: Joint,
    child: Joint,
    kind: Kind,
    /// The child's orientation in the parent's frame (corrected orientations), summed
    /// over time with its old part fading over the fit's window, seeded with
    /// [`RELATIVE_PRIOR`] seconds of the calibration pose: normalised, it is where the
    /// child usually is relative to the parent. A sensor whose heading was lost finds it
    /// again from it ([`HeadingCorrector::heading_lost`]).
    relative: Quat,
}

#[derive(Clone, Copy, Debug)]
struct SensorState {
    joint: Joint,
    /// Correction applied now (radians about +Y).
    angle: f32,
    /// `Ry(angle)`, kept with it (every constraint the sensor is in uses it).
    turn: Quat,
    /// The still and quiet rest detectors (see [`RestRule`]).
    rest: Option<Rest>,
    quiet: Option<Rest>,
    /// While a rest holds the heading: which detector (0 still, 1 quiet) and how far the
    /// applied correction still is from the one it holds (eased out over [`HOLD_EASE`],
    /// measured afresh whenever the holding detector changes, so no switch jumps).
    hold: Option<(u8, f32)>,
    /// Since its heading was lost ([`HeadingCorrector::heading_lost`]): the heading
    /// estimates from its neighbours gathered so far.
    lost: Option<Lost>,
}

/// A sensor whose heading is being found again: the circular mean of the corrections
/// its neighbours ask for (each from where the sensor usually is relative to it),
/// weighted by time.
#[derive(Clone, Copy, Debug)]
struct Lost {
    /// Time of the first step after the loss, seconds…
    began: Option<f64>,
    /// … and of the first step a neighbour told where the sensor is.
    since: Option<f64>,
    /// `Σ dt · (cos, sin)` of the estimates.
    cos: f32,
    sin: f32,
}

/// Keeps each measured segment's heading consistent with the body (see the
/// [module docs](self)). One per actor; feed it every solved frame in time order.
#[derive(Clone, Debug)]
pub struct HeadingCorrector {
    settings: HeadingSettings,
    segments: [Option<Vec3>; Joint::COUNT],
    parents: [Option<Joint>; Joint::COUNT],
    sensors: Vec<SensorState>,
    constraints: Vec<Constraint>,
    normal: Normal,
    start: Option<f64>,
    last: Option<f64>,
    since_solve: f32,
    /// Unknowns being solved (the sensors' joints), reused between solves.
    active: Vec<usize>,
    /// Joints told [`HeadingCorrector::heading_lost`] before their sensor was seen.
    pending_lost: u32,
    /// Each joint's index in `sensors`.
    slots: [Option<u8>; Joint::COUNT],
    /// Joints `build` has seen measured (a bit per joint index): it has nothing to add
    /// while the measured set stays within them.
    built: u32,
    /// The still and quiet rest rules ([`RestRule::still`], [`RestRule::quiet`]).
    rules: [RestRule; 2],
}

/// Time constant with which a resting sensor's correction eases onto the one that holds
/// its heading, seconds.
const HOLD_EASE: f32 = 1.0;
/// Largest twist deviation a posture observation counts with, radians (a larger one is
/// a deliberate twist, not drift).
const POSTURE_CLAMP: f32 = 1.0;
/// How long (seconds, times `min(|s|, 1 / |s|)` for the twist's sensitivity `s`) a
/// posture constraint's child must have been seen with one sign of it while learning
/// before the mean twist of that sign is held: 2 s for a vertical child, about 3 s
/// with `|s|` at 0.65 or 1.5 (a sign seen for a moment has no mean worth holding).
const POSTURE_SIDE_EVIDENCE: f32 = 2.0;
/// Longest frame step integrated, seconds (a gap is not extrapolated).
const MAX_STEP: f64 = 0.1;

/// Seconds after a heading loss over which the sensor's heading is gathered from its
/// neighbours before the fit takes it over again.
const REANCHOR_TIME: f64 = 10.0;
/// Time constant with which a lost sensor's correction follows the gathered estimate,
/// seconds (the first estimates are the noisiest).
const REANCHOR_EASE: f32 = 0.25;
/// How sure the gathered heading is when the fit takes it over, radians (1σ): about what
/// a limb's usual pose relative to its neighbour tells (docs/DRIFT.md).
const REANCHORED_SIGMA: f64 = 0.15;
/// Seconds of the calibration pose each constraint's usual relative pose starts with.
const RELATIVE_PRIOR: f32 = 0.5;
/// Seconds between solves of the fit.
const SOLVE_INTERVAL: f32 = 0.1;
/// Information (1/rad²·s) per second of observation: hinge, posture (rest: in
/// [`RestRule`]).
const HINGE_WEIGHT: f64 = 1.0 / (0.035 * 0.035);
const POSTURE_WEIGHT: f64 = 1.0 / (0.3 * 0.3);
/// Prior spread of each sensor's heading offset (rad) and drift rate (rad/s): what the
/// fit falls back to where nothing is observed.
const PRIOR_OFFSET: f64 = 0.5;
/// How well the calibration sets each heading, radians.
const CALIBRATED_OFFSET: f64 = 0.02;

fn wrap(a: f32) -> f32 {
    use core::f32::consts::PI;
    // Most angles are already in range: skip the division then.
    if (-PI..PI).contains(&a) {
        return a;
    }
    (a + PI).rem_euclid(core::f32::consts::TAU) - PI
}

/// [`wrap`] in double precision (the fit's errors are f64).
fn wrap_f64(a: f64) -> f64 {
    use core::f64::consts::PI;
    if (-PI..PI).contains(&a) {
        return a;
    }
    (a + PI).rem_euclid(core::f64::consts::TAU) - PI
}

/// `q` without its turn about world +Y (`Ry(-vertical_twist(q)) · q`), without trig.
fn untwisted(q: Quat) -> Quat {
    let (y, w) = if q.w < 0.0 { (-q.y, -q.w) } else { (q.y, q.w) };
    let n = (y * y + w * w).sqrt();
    if n <= 1e-9 {
        // Turned upside down about a horizontal axis: no turn to take off.
        return q;
    }
    Quat::from_xyzw(0.0, -y / n, 0.0, w / n) * q
}

/// Whether the rotation between two unit quaternions is smaller than `angle` radians
/// (`a.angle_between(b) < angle` for `cos_half = cos(angle / 2)`, without the arc cosine).
fn within(a: Quat, b: Quat, cos_half: f32) -> bool {
    a.dot(b).abs() > cos_half
}

/// Rotation of `q` about `axis` (unit), radians (swing–twist).
fn twist_about(q: Quat, axis: Vec3) -> f32 {
    let v = Vec3::new(q.x, q.y, q.z);
    wrap(2.0 * v.dot(axis).atan2(q.w))
}

/// How fast [`twist_about`]`(r, axis)` changes as the child (`r`: its orientation in
/// the parent's frame) turns about the world's vertical, which is `up` in the parent's
/// frame (radians per radian). For a small swing it is `up · (r · axis)`, the vertical
/// component of the child's long axis; for a large one the swing–twist split turns much
/// of a turn about the vertical into twist, up to the opposite sign (a thigh swung up
/// 130° against the trunk, sitting with the knees up, twists by −0.8° for each degree
/// it turns, while its axis points +0.9 up). 0 where the twist is not defined (a swing
/// of half a turn).
fn twist_sensitivity(r: Quat, axis: Vec3, up: Vec3) -> f32 {
    let (w, v) = (r.w, Vec3::new(r.x, r.y, r.z));
    let t = v.dot(axis);
    let n = t * t + w * w;
    if n.is_nan() || n < 1e-4 {
        return 0.0;
    }
    // d/dδ of 2·atan2(t, w) for r → (1 + δ/2 · (0, up)) · r.
    (w * axis.dot(w * up + up.cross(v)) + t * up.dot(v)) / n
}

impl HeadingCorrector {
    /// A corrector for an actor of `skeleton`.
    pub fn new(skeleton: &Skeleton, settings: HeadingSettings) -> Self {
        let segments = core::array::from_fn(|i| {
            skeleton
                .segment(Joint::ALL[i])
                .and_then(|s| s.try_normalize())
        });
        let parents = core::array::from_fn(|i| skeleton.parent(Joint::ALL[i]));
        HeadingCorrector {
            settings,
            segments,
            parents,
            sensors: Vec::new(),
            constraints: Vec::new(),
            normal: Normal::new(),
            start: None,
            last: None,
            since_solve: 0.0,
            active: Vec::with_capacity(UNKNOWNS),
            pending_lost: 0,
            slots: [None; Joint::COUNT],
            built: 0,
            rules: [RestRule::still(), RestRule::quiet()],
        }
    }

    /// The settings.
    pub fn settings(&self) -> &HeadingSettings {
        &self.settings
    }

    /// Changes the settings (the learned state is kept).
    pub fn set_settings(&mut self, settings: HeadingSettings) {
        self.settings = settings;
    }

    /// Forgets everything learned (after a new calibration or a heading reset).
    pub fn reset(&mut self) {
        self.sensors.clear();
        self.constraints.clear();
        self.normal = Normal::new();
        self.start = None;
        self.last = None;
        self.since_solve = 0.0;
        self.slots = [None; Joint::COUNT];
        self.built = 0;
        self.pending_lost = 0;
    }

    /// The sensor on `joint` lost its heading: its gyro reached its full-scale range, so
    /// the turn it did not measure is unknown (the host filter recovers the inclination,
    /// not the heading). For the next ten seconds its correction comes
    /// from its neighbours instead of the fit: each constraint it shares with a sensor
    /// whose heading is known asks for the turn about the vertical that puts it where it
    /// usually is relative to that neighbour (the mean relative pose seen so far, which
    /// starts from the calibration pose), and the correction eases onto the time-weighted
    /// circular mean of those (the ten seconds count from the first such estimate). Then
    /// the fit takes the gathered heading over, having forgotten what it knew of this
    /// sensor's heading offset (not of its drift rate) before the loss. Calling it again
    /// (the next clipped sample of a burst) starts the gathering again. A sensor that no
    /// known neighbour tells about within ten seconds carries on as it was. A joint not
    /// seen yet (the first frame after a calibration) is told at its first frame;
    /// nothing happens with the corrector off.
    pub fn heading_lost(&mut self, joint: Joint) {
        if self.settings.mode == HeadingMode::Off {
            return;
        }
        let Some(k) = self.slots[joint.index()] else {
            // Not seen yet (the first frame after a calibration): at its first frame.
            self.pending_lost |= 1 << joint.index();
            return;
        };
        let s = &mut self.sensors[usize::from(k)];
        s.lost = Some(Lost {
            began: None,
            since: None,
            cos: 0.0,
            sin: 0.0,
        });
        (s.rest, s.quiet, s.hold) = (None, None, None);
        // The offset is unknown now; its drift rate (the gyro's bias) is not.
        self.normal.marginalise(2 * joint.index());
    }

    /// The current correction of the sensor on `joint`.
    pub fn correction(&self, joint: Joint) -> Option<HeadingCorrection> {
        self.sensor(joint).map(|s| self.describe(s))
    }

    /// Every sensor's current correction.
    pub fn corrections(&self) -> impl Iterator<Item = HeadingCorrection> + '_ {
        self.sensors.iter().map(|s| self.describe(s))
    }

    fn describe(&self, s: &SensorState) -> HeadingCorrection {
        let i = s.joint.index();
        let info = self.normal.m[(2 * i) * UNKNOWNS + 2 * i];
        // Information beyond the prior, as a share.
        let seen = (info - 1.0 / (PRIOR_OFFSET * PRIOR_OFFSET)).max(0.0);
        HeadingCorrection {
            joint: s.joint,
            angle: s.angle,
            rate: -self.normal.solution[2 * i + 1] as f32,
            confidence: (seen / (seen + 100.0)) as f32,
            at_rest: [s.rest, s.quiet].iter().flatten().any(Rest::holding),
            reanchoring: s.lost.is_some(),
        }
    }

    fn hinge_default(parent: Joint, child: Joint) -> Option<Vec3> {
        use Joint::*;
        match (parent, child) {
            (LeftUpperLeg, LeftLowerLeg) | (RightUpperLeg, RightLowerLeg) => Some(Vec3::X),
            (LeftUpperArm, LeftLowerArm) | (RightUpperArm, RightLowerArm) => Some(Vec3::Y),
            _ => None,
        }
    }

    /// The state of the sensor on `joint`, if it has one.
    fn sensor(&self, joint: Joint) -> Option<&SensorState> {
        self.slots[joint.index()].map(|k| &self.sensors[usize::from(k)])
    }

    /// Builds constraints for the measured set: each measured joint against its nearest
    /// measured ancestor.
    fn build(&mut self, measured: &[Option<Quat>; Joint::COUNT]) {
        const _: () = assert!(Joint::COUNT <= 32);
        let seen = measured
            .iter()
            .enumerate()
            .filter(|(_, m)| m.is_some())
            .fold(0u32, |bits, (i, _)| bits | 1 << i);
        if seen & !self.built == 0 {
            return;
        }
        self.built |= seen;
        for j in Joint::ALL {
            if measured[j.index()].is_none()
                || self.slots[j.index()].is_some()
                || self.segments[j.index()].is_none()
            {
                continue;
            }
            self.slots[j.index()] = Some(self.sensors.len() as u8);
            self.sensors.push(SensorState {
                joint: j,
                angle: 0.0,
                turn: Quat::IDENTITY,
                rest: None,
                quiet: None,
                hold: None,
                lost: None,
            });
        }
        for j in Joint::ALL {
            if measured[j.index()].is_none() || self.constraints.iter().any(|c| c.child == j) {
                continue;
            }
            let Some(axis) = self.segments[j.index()] else {
                continue;
            };
            let mut up = self.parents[j.index()];
            while let Some(p) = up {
                if measured[p.index()].is_some() {
                    break;
                }
                up = self.parents[p.index()];
            }
            // Legs hang from the hips: without a pelvis sensor, the torso stands in.
            let up = up.or_else(|| {
                [Joint::Hips, Joint::Spine, Joint::Chest, Joint::UpperChest]
                    .into_iter()
                    .filter(|&t| t != j)
                    .find(|t| measured[t.index()].is_some())
                    .filter(|_| self.parents[j.index()].is_some())
            });
            let Some(parent) = up else { continue };
            let direct = self.parents[j.index()] == Some(parent);
            let kind = match Self::hinge_default(parent, j).filter(|_| direct) {
                Some(default) => Kind::Hinge(HingeAxis::new(axis, default)),
                None => Kind::Posture {
                    axis,
                    sides: [PostureSide::default(); 2],
                },
            };
            self.constraints.push(Constraint {
                parent,
                child: j,
                kind,
                relative: Quat::IDENTITY * RELATIVE_PRIOR,
            });
        }
    }

    /// Time of the newest frame [`HeadingCorrector::apply`] learned from, seconds.
    pub fn last_time(&self) -> Option<f64> {
        self.last
    }

    /// Applies the current corrections, carried on to `t` with the learned rates, without
    /// learning from this frame: for frames in between the steps [`HeadingCorrector::apply`]
    /// is given at a steady rate (the plugin learns every 10 ms of sensor time and only
    /// corrects the frames between). Non-finite readings are dropped as in `apply`.
    pub fn correct(&self, t: f64, measured: &mut [Option<Quat>; Joint::COUNT]) {
        for m in measured.iter_mut() {
            if m.is_some_and(|q| !q.is_finite()) {
                *m = None;
            }
        }
        if self.settings.mode == HeadingMode::Off {
            return;
        }
        let ahead = match self.last {
            Some(last) if t.is_finite() && t > last => (t - last).min(MAX_STEP) as f32,
            _ => 0.0,
        };
        for s in &self.sensors {
            if let Some(q) = measured[s.joint.index()].as_mut() {
                let rate = -self.normal.solution[2 * s.joint.index() + 1] as f32;
                *q = (Quat::from_rotation_y(s.angle + rate * ahead) * *q).normalize();
            }
        }
    }

    /// Corrects one frame's measured segment orientations (`bone_to_world`, `None`
    /// where no sensor is) at time `t` seconds, in place. Frames must come in time
    /// order; a repeated (or earlier) time applies the current corrections again.
    pub fn apply(&mut self, t: f64, measured: &mut [Option<Quat>; Joint::COUNT]) {
        for m in measured.iter_mut() {
            if m.is_some_and(|q| !q.is_finite()) {
                *m = None;
            }
        }
        if self.settings.mode == HeadingMode::Off || !t.is_finite() {
            return;
        }
        self.build(measured);
        if self.pending_lost != 0 {
            let pending = core::mem::take(&mut self.pending_lost);
            for j in Joint::ALL {
                if pending & (1 << j.index()) != 0 && self.slots[j.index()].is_some() {
                    self.heading_lost(j);
                }
            }
        }
        let start = *self.start.get_or_insert(t);
        let dt = match self.last {
            Some(last) if t > last => (t - last).min(MAX_STEP),
            _ => 0.0,
        };
        // A gap (frames missing, or the corrector off meanwhile): what turned during it is
        // not known to be drift, so rests start over.
        let gap = self.last.is_some_and(|last| t - last > MAX_STEP);
        if self.last.is_none_or(|last| t > last) {
            self.last = Some(t);
        }
        if gap {
            for s in &mut self.sensors {
                (s.rest, s.quiet, s.hold) = (None, None, None);
            }
        }
        if dt > 0.0 {
            self.step(t, t - start, dt, measured);
        }
        for s in &self.sensors {
            if let Some(q) = measured[s.joint.index()].as_mut() {
                *q = (s.turn * *q).normalize();
            }
        }
    }

    /// The correction the fit asks for now on `joint`: minus its heading error.
    fn target(&self, joint: Joint, age: f64) -> f32 {
        wrap(-self.normal.error(joint.index(), age) as f32)
    }

    fn step(&mut self, now: f64, age: f64, dt: f64, measured: &[Option<Quat>; Joint::COUNT]) {
        let st = self.settings;
        // Old observations fade: the drift model (constant rate) only has to hold over
        // the window.
        let window = f64::from(st.window).max(1.0);
        // Priors, topped up so that they stay at their value under forgetting.
        let max_rate = f64::from(st.max_rate_deg_per_min.to_radians()) / 60.0;
        for i in self.sensors.iter().map(|s| s.joint.index()) {
            let top = dt / window;
            // At the first frame the calibration has just set every heading: the offset
            // is known to within a degree then (a prior that fades with the window, so a
            // drift that is not steady can move it later).
            if self.normal.fresh && CALIBRATED_OFFSET > 0.0 {
                self.normal.add(
                    &[(2 * i, 1.0)],
                    0.0,
                    1.0 / (CALIBRATED_OFFSET * CALIBRATED_OFFSET),
                );
            }
            self.normal
                .add(&[(2 * i, 1.0)], 0.0, top / (PRIOR_OFFSET * PRIOR_OFFSET));
            // The rate prior is on the error at the window's scale: b · window.
            self.normal
                .add(&[(2 * i + 1, 1.0)], 0.0, top / (max_rate * max_rate));
        }
        self.normal.fresh = false;
        let learning = age < f64::from(st.learn_time);
        let (sensors, slots) = (&self.sensors, &self.slots);
        let current = |j: Joint| -> Option<(Quat, f32)> {
            let q = measured[j.index()]?;
            let s = &sensors[usize::from(slots[j.index()]?)];
            Some((s.turn * q, s.angle))
        };
        let lost =
            |j: Joint| slots[j.index()].is_some_and(|k| sensors[usize::from(k)].lost.is_some());
        // Per joint, the sum of (cos, sin) of the corrections its neighbours ask for while
        // its heading is lost, and how many asked.
        let mut asked = [(0.0f32, 0.0f32, 0u8); Joint::COUNT];
        let keep = (1.0 - dt / window).max(0.0) as f32;
        for c in &mut self.constraints {
            let (Some((p, xp)), Some((q, xc))) = (current(c.parent), current(c.child)) else {
                continue;
            };
            let (lost_parent, lost_child) = (lost(c.parent), lost(c.child));
            if lost_parent || lost_child {
                // Nothing is learned or observed across a lost heading; a known neighbour
                // tells where the lost one usually is.
                if lost_parent != lost_child {
                    let usual = c.relative.normalize();
                    let (j, want) = if lost_child {
                        (c.child, p * usual)
                    } else {
                        (c.parent, q * usual.inverse())
                    };
                    if let Some(raw) = measured[j.index()] {
                        let e = vertical_twist(want * raw.inverse());
                        if e.is_finite() {
                            let a = &mut asked[j.index()];
                            (a.0, a.1, a.2) = (a.0 + e.cos(), a.1 + e.sin(), a.2 + 1);
                        }
                    }
                }
                continue;
            }
            let r = same_hemisphere(p.inverse() * q, c.relative);
            c.relative = c.relative * keep + r * dt as f32;
            let (ci, pi) = (c.child.index(), c.parent.index());
            // The applied corrections' difference, which the observations below take off
            // the corrected residual: minus the raw relative error the fit models. That
            // error is a number that may grow past ±π over a long session, the corrections
            // are angles: it is taken as the turn nearest minus the fit's own error, not
            // the wrapped one (which jumped by a full turn against the fit when two
            // sensors' headings drifted half a turn apart, and the body came apart).
            let predicted = self.normal.error(ci, age) - self.normal.error(pi, age);
            let x_rel = -predicted + wrap_f64(f64::from(xc - xp) + predicted);
            // Observation of the raw relative error `(a_c + b_c t) − (a_p + b_p t)`.
            let observe = |normal: &mut Normal, value: f64, w: f64| {
                normal.add(
                    &[
                        (2 * ci, 1.0),
                        (2 * ci + 1, age),
                        (2 * pi, -1.0),
                        (2 * pi + 1, -age),
                    ],
                    value,
                    w,
                );
            };
            match &mut c.kind {
                Kind::Hinge(h) => {
                    let d = q * h.rest;
                    let d_parent = p.inverse() * d;
                    if learning {
                        h.learn(d_parent, dt as f32);
                        continue;
                    }
                    h.forget(1.0 - dt as f32 / 600.0);
                    h.learn(d_parent, dt as f32 * 0.05);
                    let (axis, sure) = h.axis();
                    let a = p * axis;
                    let f = d.dot(a);
                    let g = Vec3::Y.cross(d).dot(a);
                    if g.abs() < 0.05 || sure <= 0.0 {
                        continue;
                    }
                    // Corrected residual f ≈ g · (raw error + applied correction).
                    let residual = f64::from((f / g).clamp(-0.3, 0.3));
                    observe(
                        &mut self.normal,
                        residual - x_rel,
                        HINGE_WEIGHT * f64::from(g * g * sure) * dt,
                    );
                }
                Kind::Posture { axis, sides } => {
                    let r = p.inverse() * q;
                    let twist = twist_about(r, *axis);
                    let up = twist_sensitivity(r, *axis, p.inverse() * Vec3::Y);
                    // Weighted by the sensitivity's square, but no more than a vertical
                    // child: a sensitivity above 1 comes from a swing far from the
                    // parent's axis, where the twist is least defined and wanders most.
                    let w = (up * up).min(1.0);
                    // Where the twist is not defined there is nothing to learn either.
                    if up == 0.0 {
                        continue;
                    }
                    let side = &mut sides[usize::from(up > 0.0)];
                    if learning {
                        // The observations below balance, Σ (w / s)·(twist − mean) = 0,
                        // for this mean.
                        let a = *side.anchor.get_or_insert(twist);
                        let c = w / up.abs() * dt as f32;
                        side.weight += c;
                        side.weighted_twist += c * wrap(twist - a);
                        continue;
                    }
                    if w < 0.05 {
                        continue;
                    }
                    let Some(target) = side.mean() else { continue };
                    let dev = wrap(twist - target).clamp(-POSTURE_CLAMP, POSTURE_CLAMP);
                    // Corrected twist deviation ≈ sensitivity · (raw error + applied
                    // correction).
                    observe(
                        &mut self.normal,
                        f64::from(dev / up) - x_rel,
                        POSTURE_WEIGHT * f64::from(w) * dt,
                    );
                }
            }
        }
        // Rest: a still (or quietly swaying) segment's raw heading changes only by its
        // drift: that measures its rate, and the segment's corrected heading is held.
        for s in &mut self.sensors {
            let Some(q) = measured[s.joint.index()].filter(|_| s.lost.is_none()) else {
                (s.rest, s.quiet, s.hold) = (None, None, None);
                continue;
            };
            let i = s.joint.index();
            let mut still_holds = false;
            for (rest, rule) in [
                (&mut s.rest, &self.rules[0]),
                (&mut s.quiet, &self.rules[1]),
            ] {
                let state = rest.get_or_insert_with(|| Rest::new(q, now, s.angle, rule));
                // A detector with a step takes the time since its last update as its step
                // (a gap longer than a frame's longest has restarted it).
                let dt = if rule.step > 0.0 {
                    let since = now - state.updated;
                    if since < rule.step {
                        continue;
                    }
                    since.min(rule.step + MAX_STEP)
                } else {
                    dt
                };
                state.updated = now;
                // While the still rest holds, the quiet one (seeing the same drift) adds
                // no observation of its own.
                if let Some((turn, rested)) = state.update(rule, q, now, dt, s.angle)
                    && !still_holds
                {
                    self.normal
                        .add(&[(2 * i + 1, rested)], f64::from(turn), rule.weight * dt);
                }
                still_holds |= state.holding();
            }
        }
        self.since_solve += dt as f32;
        if self.since_solve >= SOLVE_INTERVAL {
            // Old observations fade (all at once per solve: at most 0.1 s of the window
            // late, which changes nothing measurable and saves a pass over the matrix
            // every frame).
            self.normal
                .forget((-f64::from(self.since_solve) / window).exp());
            self.since_solve = 0.0;
            self.active.clear();
            self.active.extend(
                self.sensors
                    .iter()
                    .flat_map(|s| [2 * s.joint.index(), 2 * s.joint.index() + 1]),
            );
            self.normal.solve(&self.active);
        }
        // Follow the fit smoothly: its rate at once, its offset over `follow_time`.
        let follow = (dt / f64::from(st.follow_time).max(dt)) as f32;
        let ease = 1.0 - (-(dt as f32) / REANCHOR_EASE).exp();
        for k in 0..self.sensors.len() {
            let joint = self.sensors[k].joint;
            let target = self.target(joint, age);
            let rate = -self.normal.solution[2 * joint.index() + 1] as f32;
            let s = &mut self.sensors[k];
            if let Some(lost) = &mut s.lost {
                let began = *lost.began.get_or_insert(now);
                let (cos, sin, n) = asked[joint.index()];
                if n > 0 {
                    lost.since.get_or_insert(now);
                    let w = dt as f32 / f32::from(n);
                    (lost.cos, lost.sin) = (lost.cos + w * cos, lost.sin + w * sin);
                }
                if lost.since.is_some() && (lost.cos != 0.0 || lost.sin != 0.0) {
                    let gathered = lost.sin.atan2(lost.cos);
                    s.angle = wrap(s.angle + ease * wrap(gathered - s.angle));
                }
                s.turn = Quat::from_rotation_y(s.angle);
                match lost.since {
                    // The fit takes over what was gathered (error = −correction now).
                    Some(since) if now - since >= REANCHOR_TIME => {
                        s.lost = None;
                        let i = joint.index();
                        // As a turn nearest the fit's own error (which may be past ±π).
                        let predicted = self.normal.error(i, age);
                        let error = predicted + wrap_f64(-f64::from(s.angle) - predicted);
                        self.normal.add(
                            &[(2 * i, 1.0), (2 * i + 1, age)],
                            error,
                            1.0 / (REANCHORED_SIGMA * REANCHORED_SIGMA),
                        );
                        // Solved at the next step, so the fit's target is the new heading.
                        self.since_solve = SOLVE_INTERVAL;
                    }
                    // No neighbour ever told (all lost, or none measured): nothing was
                    // found, and the fit carries on from what it has.
                    None if now - began >= REANCHOR_TIME => s.lost = None,
                    _ => {}
                }
                continue;
            }
            let held = (s.rest.and_then(|r| r.held).map(|h| (0, h)))
                .or(s.quiet.and_then(|r| r.held).map(|h| (1, h)));
            match held {
                Some((by, held)) => {
                    let gap = match s.hold {
                        Some((was, gap)) if was == by => gap * (-(dt as f32) / HOLD_EASE).exp(),
                        _ => wrap(s.angle - held),
                    };
                    s.hold = Some((by, gap));
                    s.angle = wrap(held + gap);
                }
                None => {
                    s.hold = None;
                    s.angle = wrap(s.angle + rate * dt as f32);
                    s.angle = wrap(s.angle + follow * wrap(target - s.angle));
                }
            }
            s.turn = Quat::from_rotation_y(s.angle);
        }
    }
}
