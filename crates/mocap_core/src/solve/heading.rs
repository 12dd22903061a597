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
//!   A heading error between two segments adds to that twist in proportion to how
//!   vertical the child is. So the mean twist, learned over the first
//!   [`HeadingSettings::learn_time`] seconds, is held over the fit's window. This is a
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
//! (a hinge in its bending plane's normal direction, a posture by how vertical the child
//! is), to a weighted least-squares fit whose old observations fade over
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
use glam::{Quat, Vec3};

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

/// A hinge's flexion axis, learned from the scatter of the child's direction in the
/// parent's frame, projected on the plane perpendicular to the child's rest direction.
#[derive(Clone, Copy, Debug)]
struct HingeAxis {
    /// Child rest direction (unit, child frame = parent frame at rest).
    rest: Vec3,
    /// Two unit vectors spanning the plane perpendicular to `rest`.
    u: Vec3,
    v: Vec3,
    /// Weighted second moments of the child direction's (u, v) components.
    suu: f32,
    suv: f32,
    svv: f32,
    /// The axis before anything is learned (parent frame).
    default: Vec3,
}

impl HingeAxis {
    fn new(rest: Vec3, default: Vec3) -> Self {
        let rest = rest.normalize_or(Vec3::NEG_Y);
        let u = (default - rest * default.dot(rest)).normalize_or(rest.any_orthonormal_vector());
        let v = rest.cross(u);
        HingeAxis {
            rest,
            u,
            v,
            suu: 0.0,
            suv: 0.0,
            svv: 0.0,
            default: u,
        }
    }

    fn learn(&mut self, d_parent: Vec3, weight: f32) {
        let (a, b) = (d_parent.dot(self.u), d_parent.dot(self.v));
        // Weight by how far the joint bends: a straight joint says nothing.
        let w = weight * (a * a + b * b);
        self.suu += w * a * a;
        self.suv += w * a * b;
        self.svv += w * b * b;
    }

    fn forget(&mut self, keep: f32) {
        self.suu *= keep;
        self.suv *= keep;
        self.svv *= keep;
    }

    /// The axis (parent frame) and how sure it is (0..1).
    fn axis(&self) -> (Vec3, f32) {
        let total = self.suu + self.svv;
        if total <= 1e-6 {
            return (self.default, 0.0);
        }
        // The bending direction is the scatter's major axis; the flexion axis is
        // perpendicular to it and to the rest direction.
        let angle = 0.5 * (2.0 * self.suv).atan2(self.suu - self.svv);
        let major = self.u * angle.cos() + self.v * angle.sin();
        let axis = self.rest.cross(major).normalize_or(self.default);
        // Eigenvalues of the 2×2 scatter: planarity = 1 − minor / major.
        let mean = 0.5 * total;
        let spread = (0.25 * (self.suu - self.svv).powi(2) + self.suv * self.suv).sqrt();
        let (hi, lo) = (mean + spread, (mean - spread).max(0.0));
        let planar = if hi > 0.0 { 1.0 - lo / hi } else { 0.0 };
        // Enough bending seen: ~ a few seconds of a 45° bend.
        let amount = total / (total + 0.5);
        (axis, planar * amount)
    }
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    Hinge(HingeAxis),
    Posture {
        /// Child long axis (child frame).
        axis: Vec3,
        /// First twist seen (radians): the mean is learned relative to it.
        anchor: Option<f32>,
        /// Sums over the learning time of `up · dt`, `|up| · dt` and
        /// `up · (twist − anchor) · dt` (`up`: the vertical component of the child's long
        /// axis): the mean the fit holds is `Σ up·twist / Σ up`, the one for which the
        /// observations below balance without drift.
        up: f32,
        up_abs: f32,
        up_twist: f32,
    },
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

/// One rest detector's state for one sensor (see [`RestRule`]).
#[derive(Clone, Copy, Debug)]
struct Rest {
    /// Smoothed uncorrected orientation: the low-pass's output…
    smoothed: Quat,
    /// … and its first stage, for a two-stage rule (else equal to it).
    stage: Quat,
    /// While settling, the reading the rest began with; once settled, where it came to
    /// rest (the smoothed orientation then).
    reference: Quat,
    /// When the rest began, then (once settled) when the reference was taken.
    since: f64,
    /// Whether the smoothing has settled and `reference` is taken.
    settled: bool,
    /// While settling: the time integral of the readings' heading from `reference` and the
    /// time, over the first and the second half of the settling.
    halves: [(f32, f32); 2],
    /// The turn about the vertical at the last whole second of the rest (time, radians):
    /// each second may add no more than drift can.
    checkpoint: (f64, f32),
    /// The applied correction (radians about +Y) smoothed as the orientation is (both
    /// stages), and its smoothed value when the reference was taken: the corrected
    /// heading smoothed is the smoothed heading plus it.
    angle_stage: f32,
    angle_smoothed: f32,
    angle_ref: f32,
    /// When the smoothing last started afresh.
    smooth_start: f64,
    /// When it was last updated.
    updated: f64,
    /// The smoothed orientation's turn about the vertical since the reference (since the
    /// first reading while settling) at the last update, and how fast it grows (smoothed
    /// over [`RATE_SMOOTHING`] times the rule's smoothing), radians and radians/s.
    last_turn: f32,
    rate: f32,
    /// While holding: the correction that keeps the corrected heading where it came to
    /// rest (the sensor eases onto it, [`SensorState::hold`]).
    held: Option<f32>,
}

/// What counts as rest for one detector. Two run on every sensor: *still* (a segment
/// that does not move, within its noise) and *quiet* (one that only sways about a fixed
/// mean: a hanging arm, a standing trunk twisting a degree or two), whose orientation is
/// smoothed over seconds, so the sway averages out of it. Angles are kept as cosines of
/// their halves (see [`within`]).
#[derive(Clone, Copy, Debug)]
struct RestRule {
    /// Time constant of the orientation low-pass, seconds…
    smoothing: f32,
    /// … applied twice (a second-order low-pass: a sway is attenuated by the square).
    two_stage: bool,
    /// The smoothed orientation, apart from a turn about the vertical, stays within this
    /// of the reference…
    smoothed_cos: f32,
    /// … each reading, apart from its turn about the vertical, within this…
    reading_cos: f32,
    /// … and, if given, each reading as a whole within this of the first one while the
    /// smoothing settles and of the smoothed orientation afterwards (the sway's turns
    /// about the vertical stay small).
    heading_cos: Option<f32>,
    /// Seconds the low-pass settles before the reference is taken.
    settle: f64,
    /// Seconds from the reference until the rest holds.
    seconds: f64,
    /// Information (1/rad²·s) of its rate observation per second.
    weight: f64,
    /// Seconds between updates (0: every frame; a detector working over seconds needs
    /// no more than ten a second).
    step: f64,
}

/// `cos(deg / 2)`, the form [`within`] takes an angle in.
fn half_cos(deg: f32) -> f32 {
    (0.5 * deg.to_radians()).cos()
}

impl RestRule {
    /// A still segment: its smoothed orientation (0.5 s) within 1° of where it came to
    /// rest and every reading within 3° (sensor noise and two-decimal quantisation stay
    /// under it), apart from turns about the vertical, for 3 s.
    fn still() -> RestRule {
        RestRule {
            smoothing: 0.5,
            two_stage: false,
            smoothed_cos: half_cos(1.0),
            reading_cos: half_cos(3.0),
            heading_cos: None,
            settle: 0.0,
            seconds: 3.0,
            weight: 1.0 / (0.01 * 0.01),
            step: 0.0,
        }
    }

    /// A quietly swaying segment: every reading within 8° of the first for 36 s, six
    /// time constants of its two-stage 6 s smoothing (which leaves 2 % of the first
    /// reading's offset from the mean sway, and passes 4 % of a 0.13 Hz sway: 0.1° of a
    /// 2.3° trunk twist); then the smoothed orientation within 1.5° of where it was and
    /// every reading within 8° of it, for 3 s.
    fn quiet() -> RestRule {
        RestRule {
            smoothing: 6.0,
            two_stage: true,
            smoothed_cos: half_cos(1.5),
            reading_cos: half_cos(8.0),
            heading_cos: Some(half_cos(8.0)),
            settle: 36.0,
            seconds: 3.0,
            weight: 1.0 / (0.03 * 0.03),
            step: 0.1,
        }
    }
}

impl Rest {
    fn new(q: Quat, now: f64, angle: f32, rule: &RestRule) -> Rest {
        Rest {
            smoothed: q,
            stage: q,
            reference: q,
            since: now,
            settled: rule.settle <= 0.0,
            halves: [(0.0, 0.0); 2],
            checkpoint: (now, 0.0),
            angle_stage: angle,
            angle_smoothed: angle,
            angle_ref: angle,
            smooth_start: now,
            updated: now,
            last_turn: 0.0,
            rate: 0.0,
            held: None,
        }
    }

    /// Whether the rest has lasted long enough to count (its heading is held).
    fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// Starts over at reading `q`. A rule that settles smooths afresh from it (a smoothed
    /// orientation still catching up with a turn would read as drift once settled); the
    /// still rule keeps its smoothing, with the smoothed orientation as the new
    /// reference (in place: a moving segment starts over every frame).
    fn restart(&mut self, q: Quat, now: f64, angle: f32, rule: &RestRule) {
        if rule.settle > 0.0 {
            *self = Rest::new(q, now, angle, rule);
            return;
        }
        self.reference = self.smoothed;
        self.angle_ref = self.angle_smoothed;
        self.since = now;
        self.checkpoint = (now, 0.0);
        self.last_turn = 0.0;
        self.rate = 0.0;
        self.held = None;
    }

    /// Follows how fast the smoothed turn grows, smoothed over [`RATE_SMOOTHING`] times
    /// the rule's smoothing (what is left of a sway in the smoothed orientation shows in
    /// its rate, and the held correction carries the rate on over the smoothing's delay).
    fn track(&mut self, turn: f32, dt: f64, rule: &RestRule) {
        if dt > 0.0 {
            let beta = (dt as f32 / (RATE_SMOOTHING * rule.smoothing)).min(1.0);
            self.rate += beta * ((turn - self.last_turn) / dt as f32 - self.rate);
        }
        self.last_turn = turn;
    }

    /// One reading `q` (uncorrected) at `now`, `dt` after the last, with the correction
    /// `angle` applied now. Returns the turn about the vertical since the reference and
    /// how long the rest has held, while it holds.
    fn update(
        &mut self,
        rule: &RestRule,
        q: Quat,
        now: f64,
        dt: f64,
        angle: f32,
    ) -> Option<(f32, f64)> {
        let q = same_hemisphere(q, self.smoothed);
        // First-order low-passes (normalised lerps: their steps are small), which
        // average everything since they started until that is longer than their time
        // constant (so a fresh start on one reading of a sway does not leave its phase
        // in them for long).
        let elapsed = (now - self.smooth_start).max(dt);
        let alpha = (dt / elapsed).max(dt / f64::from(rule.smoothing)).min(1.0) as f32;
        let angle_step = |from: f32, to: f32| wrap(from + alpha * wrap(to - from));
        if rule.two_stage {
            self.stage = self.stage.lerp(q, alpha).normalize();
            self.smoothed = self.smoothed.lerp(self.stage, alpha).normalize();
            self.angle_stage = angle_step(self.angle_stage, angle);
            self.angle_smoothed = angle_step(self.angle_smoothed, self.angle_stage);
        } else {
            self.smoothed = self.smoothed.lerp(q, alpha).normalize();
            self.angle_smoothed = angle_step(self.angle_smoothed, angle);
        }
        self.held = None;
        let untwisted_near =
            |a: Quat, b: Quat, cos: f32| within(untwisted(a * b.inverse()) * b, b, cos);
        if !self.settled {
            let steady = untwisted_near(q, self.reference, rule.reading_cos)
                && rule
                    .heading_cos
                    .is_none_or(|c| within(q, self.reference, c));
            // The mean heading (from the first reading) over each half of the settling:
            // a swaying segment's agree, a segment turning slowly on purpose moves on.
            let half = usize::from(now - self.since >= 0.5 * rule.settle);
            let (sum, weight) = &mut self.halves[half];
            *sum += vertical_twist(q * self.reference.inverse()) * dt as f32;
            *weight += dt as f32;
            self.track(
                vertical_twist(self.smoothed * self.reference.inverse()),
                dt,
                rule,
            );
            if !steady {
                self.restart(q, now, angle, rule);
            } else if now - self.since >= rule.settle {
                let [(a, wa), (b, wb)] = self.halves;
                if (b / wb.max(1e-6) - a / wa.max(1e-6)).abs() > QUIET_TURN_DEG.to_radians() {
                    self.restart(q, now, angle, rule);
                } else {
                    self.settled = true;
                    self.reference = self.smoothed;
                    self.angle_ref = self.angle_smoothed;
                    self.since = now;
                    self.checkpoint = (now, 0.0);
                    self.last_turn = 0.0;
                }
            }
            return None;
        }
        // The smoothed orientation without its turn about the vertical must stay near the
        // reference, and each reading without its own too (a moving limb's smoothed
        // orientation can look still while it swings to and fro). The reading first: a
        // moving segment fails there, every frame.
        let still = untwisted_near(q, self.reference, rule.reading_cos)
            && untwisted_near(self.smoothed, self.reference, rule.smoothed_cos)
            && rule.heading_cos.is_none_or(|c| within(q, self.smoothed, c));
        if !still {
            self.restart(q, now, angle, rule);
            return None;
        }
        let turn = vertical_twist(self.smoothed * self.reference.inverse());
        let rested = now - self.since;
        // Within the last second as well as since the rest began: a turn that starts
        // after a long rest (a pivot) is not drift, however little it has turned yet.
        let (t0, turn0) = self.checkpoint;
        let recent = (turn - turn0).abs();
        let max_turn = REST_MAX_TURN_DEG_PER_S.to_radians();
        let recent_allowed = max_turn * ((now - t0) as f32).max(1.0) + REST_TURN_NOISE;
        self.track(turn, dt, rule);
        if turn.abs() > max_turn * (rested as f32).max(1.0) || recent > recent_allowed {
            self.restart(q, now, angle, rule);
            return None;
        }
        if now - t0 >= 1.0 {
            self.checkpoint = (now, turn);
        }
        if rested < rule.seconds {
            return None;
        }
        // Hold the corrected heading where it came to rest: whatever the drift does
        // meanwhile (a steady rate or a wandering one), the correction cancels it. What
        // is held is the smoothed corrected heading (the smoothed heading plus the
        // smoothed correction: `angle_ref − turn` is what the smoothed correction must
        // be); the correction itself runs ahead of its smoothed value by the low-pass's
        // delay (one time constant per stage) times the rate it turns at.
        let delay = rule.smoothing * if rule.two_stage { 2.0 } else { 1.0 };
        self.held = Some(wrap(self.angle_ref - turn - self.rate * delay));
        Some((turn, rested))
    }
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

/// Unknowns: per joint, the heading error's offset `a` and rate `b`
/// (`error(t) = a + b·t`, `t` seconds since the first frame).
const UNKNOWNS: usize = 2 * Joint::COUNT;

/// Normal equations of the weighted least-squares fit, with exponential forgetting.
#[derive(Clone, Debug)]
struct Normal {
    m: Vec<f64>,
    v: Vec<f64>,
    solution: Vec<f64>,
    scratch: Vec<f64>,
    /// No step taken yet.
    fresh: bool,
}

impl Normal {
    fn new() -> Self {
        Normal {
            m: vec![0.0; UNKNOWNS * UNKNOWNS],
            v: vec![0.0; UNKNOWNS],
            solution: vec![0.0; UNKNOWNS],
            scratch: vec![0.0; UNKNOWNS * UNKNOWNS],
            fresh: true,
        }
    }

    /// One observation `Σ h_k · x_k ≈ y` with weight `w`.
    fn add(&mut self, row: &[(usize, f64)], y: f64, w: f64) {
        if !(y.is_finite() && w.is_finite() && w > 0.0) {
            return;
        }
        for &(i, hi) in row {
            self.v[i] += w * hi * y;
            for &(j, hj) in row {
                self.m[i * UNKNOWNS + j] += w * hi * hj;
            }
        }
    }

    /// Forgets what was observed of unknown `c` without biasing the others: the system
    /// becomes what it is with `c` free (its Schur complement), then `c`'s row and
    /// column are cleared. Clearing them alone would leave each relative observation
    /// `x_c − x_p ≈ y` on the neighbour as `x_p ≈ −y`.
    fn marginalise(&mut self, c: usize) {
        let d = self.m[c * UNKNOWNS + c];
        if d > 0.0 && d.is_finite() {
            let column: [f64; UNKNOWNS] = core::array::from_fn(|i| self.m[i * UNKNOWNS + c]);
            let vc = self.v[c];
            for (i, &mi) in column.iter().enumerate() {
                if mi == 0.0 || i == c {
                    continue;
                }
                self.v[i] -= mi * vc / d;
                for (j, &mj) in column.iter().enumerate() {
                    if mj != 0.0 && j != c {
                        self.m[i * UNKNOWNS + j] -= mi * mj / d;
                    }
                }
            }
        }
        self.v[c] = 0.0;
        for j in 0..UNKNOWNS {
            self.m[c * UNKNOWNS + j] = 0.0;
            self.m[j * UNKNOWNS + c] = 0.0;
        }
    }

    fn forget(&mut self, keep: f64) {
        self.m.iter_mut().for_each(|x| *x *= keep);
        self.v.iter_mut().for_each(|x| *x *= keep);
    }

    /// Solves for the unknowns `active` (the others have no observations and stay 0: the
    /// system is block-diagonal between them); keeps the previous solution if the system
    /// is not positive definite.
    ///
    /// Symmetric Gaussian elimination (LDLᵀ) that visits only non-zero entries, in an
    /// order of least fill (each step eliminates the unknown with the fewest remaining
    /// neighbours). The constraints join each segment to one parent, so the system is a
    /// tree: leaves go first, nothing fills in, and a solve costs about as many products
    /// as the matrix has non-zeros (seventeen sensors: a few hundred, where a dense
    /// Cholesky took about 6500). Stale couplings from an earlier sensor layout are
    /// solved exactly all the same, with whatever fill they need. Every pivot is positive
    /// exactly when the system is positive definite, whatever the order.
    fn solve(&mut self, active: &[usize]) {
        let n = active.len();
        if n == 0 || n > 64 {
            return;
        }
        let a = &mut self.scratch[..n * n];
        // Which entries are non-zero, per row, as bits over `active`'s positions.
        let mut pattern = [0u64; 64];
        for (r, &i) in active.iter().enumerate() {
            for (c, &j) in active.iter().enumerate() {
                let x = self.m[i * UNKNOWNS + j];
                a[r * n + c] = x;
                if x != 0.0 && r != c {
                    pattern[r] |= 1 << c;
                }
            }
        }
        let mut y: [f64; 64] = [0.0; 64];
        for (r, &i) in active.iter().enumerate() {
            y[r] = self.v[i];
        }
        let mut remaining: u64 = if n == 64 { u64::MAX } else { (1 << n) - 1 };
        let mut order = [0usize; 64];
        for slot in order.iter_mut().take(n) {
            // The remaining unknown with the fewest remaining neighbours (lowest first).
            let mut k = 0;
            let mut fewest = u32::MAX;
            let mut left = remaining;
            while left != 0 {
                let r = left.trailing_zeros() as usize;
                left &= left - 1;
                let degree = (pattern[r] & remaining).count_ones();
                if degree < fewest {
                    (k, fewest) = (r, degree);
                }
            }
            *slot = k;
            remaining &= !(1 << k);
            let d = a[k * n + k];
            if !(d > 0.0 && d.is_finite()) {
                return;
            }
            let neighbours = pattern[k] & remaining;
            let mut rows = neighbours;
            while rows != 0 {
                let i = rows.trailing_zeros() as usize;
                rows &= rows - 1;
                let f = a[i * n + k] / d;
                y[i] -= f * y[k];
                let mut cols = neighbours;
                while cols != 0 {
                    let j = cols.trailing_zeros() as usize;
                    cols &= cols - 1;
                    a[i * n + j] -= f * a[k * n + j];
                }
                // Fill: the neighbours of an eliminated unknown are now each other's.
                pattern[i] |= neighbours & !(1 << i);
            }
        }
        // Back substitution, last eliminated first: each unknown depends only on the
        // neighbours it had when it was eliminated, which were eliminated after it.
        let mut x = [0.0f64; 64];
        let mut done: u64 = 0;
        for &k in order[..n].iter().rev() {
            let mut sum = y[k];
            let mut cols = pattern[k] & done;
            while cols != 0 {
                let j = cols.trailing_zeros() as usize;
                cols &= cols - 1;
                sum -= a[k * n + j] * x[j];
            }
            x[k] = sum / a[k * n + k];
            done |= 1 << k;
        }
        if x[..n].iter().all(|x| x.is_finite()) {
            for (&i, &x) in active.iter().zip(&x[..n]) {
                self.solution[i] = x;
            }
        }
    }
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

/// A quiet segment's mean heading over the second half of its settling may differ from
/// the first half's by this much, degrees: what drift can turn in half the settling
/// ([`REST_MAX_TURN_DEG_PER_S`] × 18 s = 4.5°) and a 2.3° sway at 0.13 Hz leaves in
/// the means (up to 0.6°). A turn made on purpose is faster.
const QUIET_TURN_DEG: f32 = 5.0;
/// At rest, turns about the vertical are slower than this, degrees per second (15 °/min:
/// above any drift, below a person turning on purpose).
const REST_MAX_TURN_DEG_PER_S: f32 = 0.25;
/// A rest's drift rate is smoothed over this many of its smoothing time constants.
const RATE_SMOOTHING: f32 = 2.0;
/// Time constant with which a resting sensor's correction eases onto the one that holds
/// its heading, seconds.
const HOLD_EASE: f32 = 1.0;
/// How much the smoothed heading may wander by noise within a second at rest, radians.
const REST_TURN_NOISE: f32 = 0.003;
/// Largest twist deviation a posture observation counts with, radians (a larger one is
/// a deliberate twist, not drift).
const POSTURE_CLAMP: f32 = 1.0;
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
                    anchor: None,
                    up: 0.0,
                    up_abs: 0.0,
                    up_twist: 0.0,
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
        let i = joint.index();
        let (a, b) = (self.normal.solution[2 * i], self.normal.solution[2 * i + 1]);
        wrap(-(a + b * age) as f32)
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
            let x_rel = f64::from(wrap(xc - xp));
            let (ci, pi) = (c.child.index(), c.parent.index());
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
                Kind::Posture {
                    axis,
                    anchor,
                    up: sum_up,
                    up_abs,
                    up_twist,
                } => {
                    let r = p.inverse() * q;
                    let twist = twist_about(r, *axis);
                    let up = (q * *axis).y;
                    let w = up * up;
                    if learning {
                        let a = *anchor.get_or_insert(twist);
                        let dt = dt as f32;
                        *sum_up += up * dt;
                        *up_abs += up.abs() * dt;
                        *up_twist += up * wrap(twist - a) * dt;
                        continue;
                    }
                    // A child that pointed up as much as down while learning has no
                    // twist mean this can hold.
                    if sum_up.abs() < 0.3 * *up_abs || w < 0.05 {
                        continue;
                    }
                    let target = anchor.unwrap_or(0.0) + *up_twist / *sum_up;
                    let dev = wrap(twist - target).clamp(-POSTURE_CLAMP, POSTURE_CLAMP);
                    // Corrected twist deviation ≈ up · (raw error + applied correction).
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
                        self.normal.add(
                            &[(2 * i, 1.0), (2 * i + 1, age)],
                            -f64::from(s.angle),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SimRng;

    fn body() -> Skeleton {
        Skeleton::humanoid(1.75).unwrap()
    }

    /// The sparse elimination solves the fit's normal equations exactly: for a tree of
    /// couplings (what the constraints make), for couplings that close loops (stale ones
    /// from an earlier sensor layout, which need fill) and for a dense system; a system
    /// that is not positive definite keeps the previous solution.
    #[test]
    fn the_fits_normal_equations_are_solved_exactly_in_any_coupling_layout() {
        let mut rng = SimRng::new(11);
        // Eleven joints spread over the skeleton's numbering.
        let joints: Vec<usize> = (0..Joint::COUNT)
            .filter(|j| j % 2 == 0 || j % 3 == 0)
            .take(11)
            .collect();
        assert_eq!(joints.len(), 11);
        let active: Vec<usize> = joints.iter().flat_map(|&j| [2 * j, 2 * j + 1]).collect();
        let pair = |rng: &mut SimRng, normal: &mut Normal, a: usize, b: usize| {
            let age = rng.unit() * 100.0;
            normal.add(
                &[
                    (2 * a, 1.0),
                    (2 * a + 1, age),
                    (2 * b, -1.0),
                    (2 * b + 1, -age),
                ],
                rng.symmetric(0.3),
                0.5 + rng.unit(),
            );
        };
        let layouts: [&[(usize, usize)]; 3] = [
            // A tree: each joint on the one before it in the list, a few on the first.
            &[
                (1, 0),
                (2, 1),
                (3, 2),
                (4, 0),
                (5, 4),
                (6, 0),
                (7, 6),
                (8, 3),
                (9, 8),
                (10, 0),
            ],
            // The same with loops closed.
            &[
                (1, 0),
                (2, 1),
                (3, 2),
                (4, 0),
                (5, 4),
                (3, 5),
                (9, 1),
                (9, 7),
                (7, 2),
                (8, 6),
            ],
            // Everything with everything.
            &[],
        ];
        for (n, layout) in layouts.iter().enumerate() {
            let mut normal = Normal::new();
            let links: Vec<(usize, usize)> = if layout.is_empty() {
                (0..joints.len())
                    .flat_map(|a| (0..a).map(move |b| (a, b)))
                    .collect()
            } else {
                layout.to_vec()
            };
            for _ in 0..40 {
                for &(a, b) in &links {
                    pair(&mut rng, &mut normal, joints[a], joints[b]);
                }
            }
            for &j in &joints {
                normal.add(&[(2 * j, 1.0)], rng.symmetric(0.1), 2.0);
                normal.add(&[(2 * j + 1, 1.0)], rng.symmetric(0.01), 50.0);
            }
            normal.solve(&active);
            let mut worst: f64 = 0.0;
            for &i in &active {
                let row: f64 = active
                    .iter()
                    .map(|&j| normal.m[i * UNKNOWNS + j] * normal.solution[j])
                    .sum();
                let scale = normal.v[i].abs().max(1e-3);
                worst = worst.max((row - normal.v[i]).abs() / scale);
            }
            assert!(worst < 1e-9, "layout {n}: residual {worst:e}");
            assert!(normal.solution.iter().any(|&x| x != 0.0), "layout {n}");
            // Not positive definite: an unknown whose diagonal is negative.
            let before = normal.solution.clone();
            let k = active[5];
            normal.m[k * UNKNOWNS + k] = -1.0;
            normal.v.iter_mut().for_each(|v| *v += 1.0);
            normal.solve(&active);
            assert_eq!(normal.solution, before, "layout {n}");
        }
    }

    fn heading_of(q: Quat, axis: Vec3) -> f32 {
        let v = q * axis;
        v.x.atan2(v.z)
    }

    /// Two-decimal text quaternions, as the thesis firmware sends them.
    fn quantised(q: Quat) -> Quat {
        let r = |x: f32| (x * 100.0).round() / 100.0;
        Quat::from_xyzw(r(q.x), r(q.y), r(q.z), r(q.w)).normalize()
    }

    #[test]
    fn off_leaves_every_segment_alone_and_bad_readings_are_dropped() {
        let settings = HeadingSettings {
            mode: HeadingMode::Off,
            ..HeadingSettings::default()
        };
        let mut c = HeadingCorrector::new(&body(), settings);
        let q = Quat::from_rotation_x(0.3);
        let mut m = [None; Joint::COUNT];
        m[Joint::Chest.index()] = Some(q);
        m[Joint::Head.index()] = Some(Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0));
        for k in 0..1000 {
            let mut f = m;
            c.apply(k as f64 * 0.01, &mut f);
            assert_eq!(f[Joint::Chest.index()], Some(q));
            assert_eq!(f[Joint::Head.index()], None);
        }
    }

    #[test]
    fn a_still_body_does_not_creep_for_ten_minutes() {
        // Ten thesis segments standing still, each drifting 1–2 °/min either way, with
        // 0.3° noise and two-decimal quantisation.
        let joints = crate::skeleton::SensorPreset::Thesis10
            .sites()
            .iter()
            .map(|s| s.joint)
            .collect::<Vec<_>>();
        let mut rng = SimRng::fork(7, 0);
        let drifts: Vec<f32> = joints
            .iter()
            .map(|_| {
                let r = (1.0 + rng.unit() as f32) * if rng.chance(0.5) { 1.0 } else { -1.0 };
                (r / 60.0).to_radians()
            })
            .collect();
        let skeleton = body();
        let rest = skeleton.forward_kinematics(&crate::sim::ski_pose(&skeleton));
        let mut c = HeadingCorrector::new(&skeleton, HeadingSettings::default());
        let mut first: Option<Vec<f32>> = None;
        let mut last = Vec::new();
        let mut worst = 0f32;
        let mut sums = vec![glam::Vec2::ZERO; joints.len()];
        for k in 0..60_000 {
            let t = k as f64 * 0.01;
            let mut m = [None; Joint::COUNT];
            for (j, d) in joints.iter().zip(&drifts) {
                let noise = rng.small_rotation(0.3f32.to_radians());
                let q = Quat::from_rotation_y(d * t as f32) * rest.rotation(*j).unwrap() * noise;
                m[j.index()] = Some(quantised(q));
            }
            c.apply(t, &mut m);
            // Headings of each segment's most horizontal local axis, summed as unit
            // vectors over each second (one reading is as noisy as the sensor: 0.3° and
            // two decimals).
            for (n, j) in joints.iter().enumerate() {
                let q = rest.rotation(*j).unwrap();
                let axis = [Vec3::X, Vec3::Z]
                    .into_iter()
                    .min_by(|a, b| (q * *a).y.abs().total_cmp(&(q * *b).y.abs()))
                    .unwrap();
                let v = m[j.index()].unwrap() * axis;
                sums[n] += glam::Vec2::new(v.x, v.z).normalize_or_zero();
            }
            if k % 100 == 99 {
                let h: Vec<f32> = sums.iter().map(|s| s.x.atan2(s.y)).collect();
                sums.iter_mut().for_each(|s| *s = glam::Vec2::ZERO);
                match &first {
                    None if k > 200 => first = Some(h),
                    None => {}
                    Some(f) => {
                        for (a, b) in h.iter().zip(f) {
                            worst = worst.max(wrap(a - b).abs());
                        }
                        last = h;
                    }
                }
            }
        }
        // Where each heading ends after ten minutes (the last second) against where it
        // was at 3 s; without correction they would have turned 11–19°.
        let f = first.as_ref().unwrap();
        let end: f32 = last
            .iter()
            .zip(f)
            .map(|(a, b)| wrap(a - b).abs())
            .fold(0.0, f32::max);
        assert!(end.to_degrees() < 0.5, "crept {}°", end.to_degrees());
        assert!(worst.to_degrees() < 0.5, "moved {}°", worst.to_degrees());
        for corr in c.corrections() {
            assert!(corr.at_rest, "{:?} not at rest", corr.joint);
        }
    }

    /// A hanging upper arm swaying as a standing person's does: turned about the
    /// vertical by the trunk's twist (2.3° at 0.13 Hz) and swinging 2.9° at 0.21 Hz,
    /// after `turn` radians about the vertical (made between 5 s and 15 s).
    fn swaying_arm(t: f64, turn: f32) -> Quat {
        let tf = t as f32;
        let tau = core::f32::consts::TAU;
        let made = turn * ((tf - 5.0) / 10.0).clamp(0.0, 1.0);
        let twist = 0.04 * (tau * 0.13 * tf).sin();
        let swing = 0.05 * (tau * 0.21 * tf).sin();
        Quat::from_rotation_y(made + twist) * Quat::from_rotation_x(swing)
    }

    /// One swaying arm run for `seconds`: per 5 s window, the corrected heading's mean
    /// error against the truth's (degrees); when its heading first became held; whether
    /// it is held at the end.
    struct Sway {
        errors: Vec<f32>,
        held_from: Option<f64>,
        held_at_end: bool,
    }

    impl Sway {
        /// From 2 s after the hold began (it eases on over 1 s): how far the error's
        /// mean over the last 30 s is from its mean over the first 30 s, the largest
        /// distance of a 5 s window from that first mean (the sway's residue), and the
        /// first mean.
        fn creep(&self) -> (f32, f32, f32) {
            let from = ((self.held_from.expect("held") + 2.0) / 5.0).ceil() as usize;
            let held = &self.errors[from..];
            let mean = |w: &[f32]| w.iter().sum::<f32>() / w.len() as f32;
            let first = mean(&held[..6]);
            let creep = (mean(&held[held.len() - 6..]) - first).abs();
            let wobble = held.iter().fold(0f32, |a, e| a.max((e - first).abs()));
            (creep, wobble, first)
        }
    }

    /// Runs one swaying arm turned by `turn(t)` about the vertical on top of its sway,
    /// its sensor drifting by `drift(t)` (radians).
    fn sway(seconds: f64, turn: impl Fn(f64) -> f32, drift: impl Fn(f64) -> f32) -> Sway {
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        let j = Joint::LeftUpperArm;
        let mut rng = SimRng::fork(3, 1);
        let (mut sum, mut errors, mut held_from) = (0.0f32, Vec::new(), None);
        for k in 0..(seconds * 100.0) as usize {
            let t = k as f64 * 0.01;
            let truth = Quat::from_rotation_y(turn(t)) * swaying_arm(t, 0.0);
            let noise = rng.small_rotation(0.3f32.to_radians());
            let mut m = [None; Joint::COUNT];
            m[j.index()] = Some(Quat::from_rotation_y(drift(t)) * truth * noise);
            c.apply(t, &mut m);
            let held = c.correction(j).is_some_and(|h| h.at_rest);
            if held && held_from.is_none() {
                held_from = Some(t);
            }
            sum += wrap(heading_of(m[j.index()].unwrap(), Vec3::Z) - heading_of(truth, Vec3::Z));
            if k % 500 == 499 {
                errors.push((sum / 500.0).to_degrees());
                sum = 0.0;
            }
        }
        let held_at_end = c.correction(j).is_some_and(|h| h.at_rest);
        Sway {
            errors,
            held_from,
            held_at_end,
        }
    }

    #[test]
    fn a_swaying_segment_with_a_wandering_drift_keeps_its_heading() {
        // The drift rate wanders between 1 and 5 °/min (a raw gyro's bias walking): 27°
        // in ten minutes, more than a steady rate fits. The arm is never still (the
        // still rest never holds it), but it only sways about a fixed mean: once its
        // quiet rest holds (after 39 s, with the drift of that time in it: 2°), its
        // heading stays put to within a fraction of a degree.
        let rate = |t: f64| (3.0 + 2.0 * (core::f64::consts::TAU * t / 300.0).sin()) / 60.0;
        let drift = |t: f64| {
            let w = core::f64::consts::TAU / 300.0;
            ((3.0 * t - 2.0 / w * ((w * t).cos() - 1.0)) / 60.0).to_radians() as f32
        };
        assert!((rate(75.0) - 5.0 / 60.0).abs() < 1e-9);
        assert!(drift(600.0).to_degrees() > 25.0);
        let run = sway(600.0, |_| 0.0, drift);
        let (creep, wobble, at_hold) = run.creep();
        assert!(run.held_from.unwrap() < 45.0, "{:?}", run.held_from);
        assert!(at_hold.abs() < 2.5, "{:?}", run.errors);
        assert!(
            creep < 0.15 && wobble < 0.4,
            "{creep} {wobble} {:?}",
            run.errors
        );
        assert!(run.held_at_end);
    }

    #[test]
    fn a_steadily_drifting_swaying_segment_is_held_where_its_rest_began() {
        // 5 °/min, steady: the smoothed orientation lags the readings by 0.5° and the
        // reference was taken with that lag, so the hold must not add it again.
        let run = sway(300.0, |_| 0.0, |t| (5.0 / 60.0 * t).to_radians() as f32);
        let (creep, wobble, _) = run.creep();
        assert!(
            creep < 0.1 && wobble < 0.3,
            "{creep} {wobble} {:?}",
            run.errors
        );
    }

    #[test]
    fn a_segment_that_turned_and_then_sways_is_held_where_it_now_faces() {
        // Without drift: a 30° turn between 5 s and 15 s, then swaying. The rest settles
        // after the turn and holds the new heading, not one the smoothing lagged behind.
        let turn = |t: f64| 30f32.to_radians() * ((t as f32 - 5.0) / 10.0).clamp(0.0, 1.0);
        let run = sway(180.0, turn, |_| 0.0);
        let held = &run.errors[20..];
        let worst = held.iter().fold(0f32, |a, e| a.max(e.abs()));
        let mean = held.iter().sum::<f32>() / held.len() as f32;
        assert!(mean.abs() < 0.15 && worst < 0.3, "{:?}", run.errors);
        assert!(run.held_at_end);
    }

    #[test]
    fn a_turn_made_while_the_quiet_rest_settles_is_not_taken_for_drift() {
        // 6° at 20 s, within the 8° every reading must stay in but not a sway: the two
        // halves of the settling disagree, so it settles again after the turn and holds
        // the new heading (taking the settling's reference would have left the part of
        // the turn the smoothing had not caught up with: 1.5°).
        let turn = |t: f64| if t >= 20.0 { 6f32.to_radians() } else { 0.0 };
        let run = sway(180.0, turn, |_| 0.0);
        assert!(run.held_from.unwrap() > 50.0, "{:?}", run.held_from);
        let worst = run.errors[12..].iter().fold(0f32, |a, e| a.max(e.abs()));
        assert!(worst < 0.3, "{:?}", run.errors);
    }

    #[test]
    fn a_turn_made_during_a_gap_in_the_frames_is_not_taken_for_drift() {
        // A resting segment, then no frames for 30 s, during which it turned 10° about the
        // vertical (slower than drift can over that time): the rest starts over instead
        // of holding the old heading against the turn.
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        let j = Joint::Head;
        let mut rng = SimRng::fork(5, 2);
        let (mut worst_after, mut sum, mut n) = (0f32, 0f32, 0);
        for k in 0..11000usize {
            let t = k as f64 * 0.01;
            if (60.0..90.0).contains(&t) {
                continue;
            }
            let turn = if t >= 90.0 { 10f32.to_radians() } else { 0.0 };
            let truth = Quat::from_rotation_y(turn);
            let mut m = [None; Joint::COUNT];
            m[j.index()] = Some(truth * rng.small_rotation(0.3f32.to_radians()));
            c.apply(t, &mut m);
            if t >= 90.0 {
                // Each second's mean (one reading is as noisy as the sensor).
                sum += wrap(heading_of(m[j.index()].unwrap(), Vec3::Z) - turn);
                n += 1;
                if n == 100 {
                    worst_after = worst_after.max((sum / 100.0).abs());
                    (sum, n) = (0.0, 0);
                }
            }
        }
        assert!(
            worst_after.to_degrees() < 0.3,
            "{}°",
            worst_after.to_degrees()
        );
    }

    #[test]
    fn a_segment_turning_slowly_on_purpose_is_not_held() {
        // 0.5 °/s (30 °/min: twice the fastest turn rest takes for drift) about the
        // vertical while swaying: never at rest, and its heading follows the turn.
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        let j = Joint::LeftUpperArm;
        let mut held = false;
        let mut worst = 0f32;
        for k in 0..(300 * 100) {
            let t = k as f64 * 0.01;
            let truth =
                Quat::from_rotation_y((0.5f32 * t as f32).to_radians()) * swaying_arm(t, 0.0);
            let mut m = [None; Joint::COUNT];
            m[j.index()] = Some(truth);
            c.apply(t, &mut m);
            held |= c.correction(j).is_some_and(|h| h.at_rest);
            worst = worst.max(
                wrap(heading_of(m[j.index()].unwrap(), Vec3::Z) - heading_of(truth, Vec3::Z)).abs(),
            );
        }
        assert!(!held);
        assert!(worst.to_degrees() < 0.5, "{}°", worst.to_degrees());
    }

    #[test]
    fn a_bending_knee_keeps_its_shank_in_the_thighs_plane() {
        // Thigh and shank drift apart at 3 °/min while the knee bends 0–70° every 2 s,
        // the thigh swinging forward and back so the bending plane is not horizontal.
        let skeleton = body();
        let mut c = HeadingCorrector::new(&skeleton, HeadingSettings::default());
        let (dt, dp) = ((1.5f32 / 60.0).to_radians(), (-1.5f32 / 60.0).to_radians());
        let (mut last_err, mut frames) = (0.0, 0);
        let mut off_err = 0.0;
        for k in 0..(600 * 100) {
            let t = k as f64 * 0.01;
            let phase = (t * core::f64::consts::PI) as f32;
            let hip = Quat::from_rotation_x(-0.5 * phase.sin().abs());
            let knee = Quat::from_rotation_x(1.2 * (0.5 - 0.5 * phase.cos()));
            let turn = Quat::from_rotation_y(0.3 * (0.1 * phase).sin());
            let thigh = turn * hip;
            let shank = thigh * knee;
            let mut m = [None; Joint::COUNT];
            m[Joint::LeftUpperLeg.index()] = Some(Quat::from_rotation_y(dp * t as f32) * thigh);
            m[Joint::LeftLowerLeg.index()] = Some(Quat::from_rotation_y(dt * t as f32) * shank);
            let raw = m;
            c.apply(t, &mut m);
            if t > 540.0 {
                let rel = |a: Quat, b: Quat| wrap(heading_of(b, Vec3::X) - heading_of(a, Vec3::X));
                let truth = rel(thigh, shank);
                last_err += wrap(
                    rel(
                        m[Joint::LeftUpperLeg.index()].unwrap(),
                        m[Joint::LeftLowerLeg.index()].unwrap(),
                    ) - truth,
                )
                .abs();
                frames += 1;
                off_err = f32::max(
                    off_err,
                    wrap(
                        rel(
                            raw[Joint::LeftUpperLeg.index()].unwrap(),
                            raw[Joint::LeftLowerLeg.index()].unwrap(),
                        ) - truth,
                    )
                    .abs(),
                );
            }
        }
        assert!(
            off_err.to_degrees() > 25.0,
            "the drift is {}°",
            off_err.to_degrees()
        );
        // Mean over the last minute.
        let last_err = last_err / frames as f32;
        assert!(
            last_err.to_degrees() < 1.0,
            "left {}°",
            last_err.to_degrees()
        );
        let shank = c.correction(Joint::LeftLowerLeg).unwrap();
        let thigh = c.correction(Joint::LeftUpperLeg).unwrap();
        // The relative rate is learned: 3 °/min between them.
        let rel_rate = (thigh.rate - shank.rate).to_degrees() * 60.0;
        assert!((rel_rate - 3.0).abs() < 0.2, "{rel_rate} °/min");
        assert!(shank.confidence > 0.5, "{}", shank.confidence);
    }

    /// A forearm and its hand, the hand moving about its usual pose relative to the
    /// forearm (flexing and deviating by up to 25°), the forearm swinging and turning. At
    /// `loss` the hand's reading turns 40° about the vertical, as a clipped gyro leaves it.
    /// Returns the hand's mean heading error (corrected against true, degrees) over
    /// [loss + 8 s, loss + 10 s] and over the last 10 s of `end`, the forearm's largest
    /// correction after the loss (degrees) and the hand's fitted drift rate at the end
    /// (degrees per minute; neither drifts).
    fn hand_after_a_heading_loss(loss: f64, told: bool, end: f64) -> (f32, f32, f32, f32) {
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        let (mut gathered, mut n_gathered, mut last, mut n_last) = (0.0, 0, 0.0, 0);
        let mut lost_told = false;
        let mut forearm_moved: f32 = 0.0;
        for k in 0..(end * 100.0) as usize {
            let t = k as f64 * 0.01;
            let tf = t as f32;
            let forearm = Quat::from_rotation_y(0.8 * (0.21 * tf).sin())
                * Quat::from_rotation_z(0.6 * (0.7 * tf).sin());
            let hand = forearm
                * Quat::from_rotation_z(0.15 + 0.3 * (1.9 * tf).sin())
                * Quat::from_rotation_y(0.25 * (1.3 * tf + 0.4).sin());
            let step = if t >= loss { 40f32.to_radians() } else { 0.0 };
            let mut m = [None; Joint::COUNT];
            m[Joint::RightLowerArm.index()] = Some(forearm);
            m[Joint::RightHand.index()] = Some(Quat::from_rotation_y(step) * hand);
            if told && t >= loss && !lost_told {
                c.heading_lost(Joint::RightHand);
                lost_told = true;
            }
            c.apply(t, &mut m);
            let error = wrap(vertical_twist(
                m[Joint::RightHand.index()].unwrap() * hand.inverse(),
            ))
            .to_degrees()
            .abs();
            if (loss + 8.0..loss + 10.0).contains(&t) {
                (gathered, n_gathered) = (gathered + error, n_gathered + 1);
            }
            if t >= end - 10.0 {
                (last, n_last) = (last + error, n_last + 1);
            }
            if t >= loss {
                let forearm = c.correction(Joint::RightLowerArm).unwrap().angle;
                forearm_moved = forearm_moved.max(forearm.to_degrees().abs());
            }
        }
        let rate = c.correction(Joint::RightHand).unwrap().rate.to_degrees() * 60.0;
        (
            gathered / n_gathered.max(1) as f32,
            last / n_last.max(1) as f32,
            forearm_moved,
            rate,
        )
    }

    #[test]
    fn a_hand_whose_heading_was_lost_finds_it_again_from_its_forearm() {
        // After the learning time, during it (the usual pose is then what was seen before
        // the loss, on top of the calibration pose), and late in a long take (where the
        // fit has learned much: forgetting the hand must not move its forearm, nor turn
        // the new offset into a drift rate).
        for (loss, end) in [(45.0, 90.0), (6.0, 90.0), (400.0, 460.0)] {
            let (gathered, after, forearm, rate) = hand_after_a_heading_loss(loss, true, end);
            let (untold, untold_after, _, _) = hand_after_a_heading_loss(loss, false, end);
            println!(
                "loss at {loss} s: {gathered:.2}° after gathering, {after:.2}° at the end \
                 (forearm moved {forearm:.2}°, hand rate {rate:.2} °/min); not told: \
                 {untold:.2}°, {untold_after:.2}°"
            );
            assert!(
                gathered < 4.0,
                "loss at {loss} s: {gathered}° after gathering"
            );
            assert!(after < 4.0, "loss at {loss} s: {after}° at the end");
            assert!(
                untold > 20.0,
                "loss at {loss} s: the loss is only {untold}° untold"
            );
            // (Not told, the fit pulls the forearm 12–19° towards the hand.)
            assert!(
                forearm < 2.0,
                "loss at {loss} s: the forearm moved {forearm}°"
            );
            // The new offset is fitted with the rate from fewer observations than before
            // the loss (−0.85 and −0.34 °/min here, −0.07 without a loss); clearing the
            // rate with the offset gave it the whole offset over the take's age.
            assert!(rate.abs() < 1.0, "loss at {loss} s: hand rate {rate} °/min");
        }
        // Told before its sensor's first frame (the first frame after a calibration), a
        // hand with no measured neighbour: it is flagged while it waits, nothing is
        // gathered, and after ten seconds it carries on as it was, not re-anchored.
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        c.heading_lost(Joint::RightHand);
        let mut first = None;
        for k in 0..1500 {
            let t = k as f64 * 0.01;
            let mut m = [None; Joint::COUNT];
            m[Joint::RightHand.index()] = Some(Quat::from_rotation_z(0.3 * (t as f32).sin()));
            c.apply(t, &mut m);
            let h = c.correction(Joint::RightHand).unwrap();
            first.get_or_insert(h.reanchoring);
            assert!(h.angle.abs() < 1e-6, "{t} s: {}", h.angle);
            // (Gathering starts at the first step, 0.01 s in.)
            if !(10.0..10.02).contains(&t) {
                assert_eq!(h.reanchoring, t < 10.0, "{t} s");
            }
        }
        assert_eq!(first, Some(true));
        // Off: nothing to re-anchor.
        let mut off = HeadingCorrector::new(
            &body(),
            HeadingSettings {
                mode: HeadingMode::Off,
                ..HeadingSettings::default()
            },
        );
        off.heading_lost(Joint::RightHand);
        let mut m = [None; Joint::COUNT];
        m[Joint::RightHand.index()] = Some(Quat::IDENTITY);
        off.apply(0.0, &mut m);
        assert!(off.corrections().all(|h| !h.reanchoring));
    }

    #[test]
    fn correcting_without_learning_matches_apply_at_the_same_time() {
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        let mut m = [None; Joint::COUNT];
        for k in 0..4000 {
            let mut f = m;
            f[Joint::Chest.index()] = Some(Quat::from_rotation_y(0.0005 * k as f32));
            c.apply(k as f64 * 0.01, &mut f);
        }
        m[Joint::Chest.index()] = Some(Quat::from_rotation_y(2.0));
        let (mut a, mut b) = (m, m);
        let before = c.clone();
        c.correct(39.99, &mut a);
        c.apply(39.99, &mut b);
        assert_eq!(a, b);
        // Carried on with the learned rate, without changing what was learned.
        let mut later = m;
        c.correct(40.04, &mut later);
        assert_eq!(c.last_time(), before.last_time());
        assert!(later[Joint::Chest.index()].is_some());
    }

    #[test]
    fn repeated_times_apply_the_same_correction() {
        let mut c = HeadingCorrector::new(&body(), HeadingSettings::default());
        let mut m = [None; Joint::COUNT];
        m[Joint::Chest.index()] = Some(Quat::IDENTITY);
        for k in 0..500 {
            let mut f = m;
            c.apply(k as f64 * 0.01, &mut f);
        }
        let (mut a, mut b) = (m, m);
        c.apply(5.0, &mut a);
        c.apply(5.0, &mut b);
        c.apply(4.0, &mut b);
        assert_eq!(a, b);
        assert_eq!("off".parse::<HeadingMode>(), Ok(HeadingMode::Off));
        assert!("maybe".parse::<HeadingMode>().is_err());
    }
}
