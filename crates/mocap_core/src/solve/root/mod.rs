//! Root motion from body-worn orientation sensors: where the body is in the room.
//!
//! IMUs measure how segments are turned, not where the body is. The solver recovers the
//! root (the `Hips` position) from the one thing a standing, walking or kneeling person
//! always has: something resting on the floor that does not slide.
//!
//! Per frame, on the solved segment rotations (actor space, see [`super`]):
//!
//! 1. **Shape.** Forward kinematics with the root at the origin gives every
//!    [`ContactPoint`] relative to the hips.
//! 2. **Feet.** A foot without its own sensor follows its lower leg; while both its
//!    heel and ball are near the floor, it is turned (by their contact weight) so its
//!    sole is level (see [`RootMotionSettings::level_feet`]): the sole rests on the
//!    floor. A foot standing on its ball under a forward-leaning shank is turned up
//!    towards level by at most [`RootMotionSettings::ankle_dorsiflexion_deg`] (10°, by
//!    the ball's contact weight): the ankle bends and the heel comes down as far as an
//!    ankle allows, where a foot fixed to its shank would stand the body on tiptoe.
//!    A foot on its heel (toes up, its shank leaning back) under a deeply bent knee is
//!    turned down towards level, by at most
//!    [`RootMotionSettings::deep_knee_plantarflexion_deg`] (35°) as the knee bends from
//!    [`DEEP_KNEE_FROM_DEG`] (70°) to [`DEEP_KNEE_FULL_DEG`] (110°): a body sitting on
//!    the floor with its knees up rests its soles flat (with the knee straighter a foot
//!    on its heel keeps its toes up: a heel strike).
//!    Under a kneeling leg (its knee in contact) the foot is turned at the ankle about
//!    its lateral axis, by at most [`RootMotionSettings::kneeling_foot_deg`] (30°), until
//!    its lowest point reaches the floor: it rests on its tucked toes or its instep
//!    instead of hanging in the air behind the knee. The turn comes in with the knee's
//!    contact weight over 0.1 s, follows the leg smoothed over 0.1 s (near the bottom of
//!    its arc about the ankle a point hardly rises as the foot turns, so the exact
//!    touching turn would swing with the sensors' noise), and fades over 0.15 s once the
//!    knee rises.
//! 3. **Floor.** The lowest point is on the floor (`y = 0` of actor space): the root
//!    height is minus its height. Kneeling and crouching lower the pelvis by themselves
//!    (the knees or the seat become the lowest points).
//! 4. **Contacts.** Each point within [`RootMotionSettings::contact_band`] of the lowest
//!    has a weight, 1 at the lowest, falling smoothly to 0 at the band's edge. A point
//!    that enters contact is *pinned* where it is in the room; the root's horizontal
//!    position is the weighted mean of what the pins imply (`pin − point`). A pin is
//!    dragged along with its point while it comes down (a landing foot still moving does
//!    not pull the body back), held firmly once it has carried nearly full weight, and
//!    released when the point leaves the band. A point moving fast across the floor
//!    relative to the anchor (see below) has no weight. Steps move the body because the stance foot stays pinned while the
//!    body moves over it, and the next foot is pinned where it lands.
//! 5. **Held feet** ([`RootMotionSettings::hold_feet`]). Sensor noise shakes the leg
//!    shape: 0.3° of white noise per segment and frame (a DMP's) moves a foot by
//!    ≈ 0.9 m · 0.3° ≈ 5 mm relative to the hips, every frame, independently per leg.
//!    The root alone cannot absorb that for two planted feet (it is their mean; each
//!    still slides by half their disagreement), so after the root is placed the feet are
//!    held where they were planted:
//!    - a foot with a point on a settled pin in the last frame keeps the heading (about
//!      +Y) it had when it settled: it is turned about its ankle's vertical by its
//!      largest contact weight times the difference, at most
//!      [`RootMotionSettings::hold_heading_deg`] (1°, about three times the heading
//!      noise a shank passes on to its foot); a foot turning farther turns its held
//!      heading along with it;
//!    - then a leg whose foot rests on pins (settled, or still dragged along while it
//!      comes down) is turned about its hip (the smallest turn taking the ankle where it
//!      must go), its foot keeping its world rotation, so the foot's points move back
//!      onto their pins (the mean offset, weighted by contact; for the part of it along
//!      the leg, which a turn cannot give, its knee first bends or straightens by at
//!      most [`RootMotionSettings::hold_knee_deg`], 1°: a leg reaching forward, as when
//!      sitting, is held mostly so): by the foot's largest
//!      contact weight, and by at most [`RootMotionSettings::hold_reach`] (1 cm: about
//!      three times the ≈ 3 mm a foot is off its pins per frame under 0.3° noise;
//!      farther is a leg shape that really disagrees with the pins, and bending the leg
//!      for it would cost segment accuracy);
//!    - a foot resting behind a kneeling leg (step 2) is held instead by turning it
//!      about its ankle's vertical, so its most firmly pinned point moves back towards
//!      its pin (across the foot's direction from the ankle, by the same reach, weighted
//!      by how much it rests so; a turn about the vertical keeps the point's height): the
//!      knee rests on the floor too, and a turn of the leg would move it, while the foot
//!      has no sensor and no measured segment moves. The leg's turn is scaled down by as
//!      much.
//!
//!    Holding does not change where the body goes: the root is placed, and pins are made
//!    and dragged, from the shape before the feet are held. The noise then moves the
//!    hips a few millimetres instead of sliding the planted feet. The carried foot does
//!    not tilt, so its heel and ball move exactly with the ankle; what remains at a held
//!    foot is of second order in the noise (the ankle moves on a sphere about the hip:
//!    |Δ|² / 2L ≈ 0.01 mm vertically for Δ = 5 mm), plus the part of the offset the
//!    weights spread between heel and ball. It costs no lag: nothing is filtered, every
//!    frame is held on its own readings. The measured leg segments are turned by the
//!    hold (by about the noise: Δ / L ≈ 0.3°).
//!
//! 6. **Flights** ([`RootMotionSettings::flights`], with [`RootMotion::apply_with`]).
//!    While the accelerometers report free fall ([`Support::FreeFall`], see
//!    [`super::flight`]) the body flies ballistically from the velocity it took off with:
//!    upwards the accelerometers' vertical acceleration integrated and blended over 1 s
//!    into the legs' climb rate, across the floor its mean over the last 0.3 s (below
//!    0.3 m/s, none: the hips sway over the feet while pushing off). Nothing is pinned in
//!    flight and the body never goes below the floor; it lands when the falling body
//!    meets the height its legs put it at, or when the accelerometers feel support again
//!    (then settling onto the floor over 50 ms).
//!
//! ## Limits
//! - With orientation-only (fused) sensors the body never leaves the floor: in a jump the
//!   lowest point stays on it, so the body does not rise (the legs still tuck). With raw
//!   sensors it rises, a little short (the legs' climb blended into the take-off speed
//!   rises less than a real push-off).
//! - Position comes from steps, so its error grows with distance walked (each step adds
//!   the error of the leg shape at that step); nothing here drifts while standing, since
//!   the pins do not move. [`RootMotion::reset`] puts the body back at a chosen spot.
//! - The floor is flat and level.
//! - Only feet in contact are held: a foot the sensors show off the floor (more than
//!   [`RootMotionSettings::contact_band`] above the lowest point) still moves with the
//!   noise and with its leg. A foot without a sensor follows its shank (within the
//!   ankle's 10° when it stands on its ball, up to 35° down on its heel under a deeply
//!   bent knee, 30° under a kneeling leg), so at heel strike, at toe-off, in a crouch
//!   deeper than those 10° (it stands on its ball where a real one keeps its heel down)
//!   and behind a leg that is going down to kneel or
//!   getting up (on its ball behind the body, the knee not yet on the floor) it is not
//!   where a real foot would be, and often not in contact when a real foot would be. A
//!   landing foot is held to pins that are still being dragged with it, so it is held
//!   only partly.
//!
//! Deterministic and allocation-free per frame after the first.
//!
//! ## Code
//! This module places the root from the contacts (steps 3 and 4). `feet` turns the feet
//! (steps 2 and 5: levelled, bent at the ankle, resting under a kneeling leg, held on
//! their pins); `takeoff` decides when the body flies and where it goes meanwhile
//! (step 6).

use super::body::SolvedBody;
use super::contact::{ContactPoint, ContactPoints};
use super::flight::{BodyAcceleration, Support};
use crate::frames::GRAVITY;
use crate::skeleton::{Joint, Skeleton, WorldPose};
use core::fmt;
use core::str::FromStr;
use feet::{FootHold, KNEELING_RELEASE, KNEELING_SMOOTHING, move_leg, simple_leg, turn_foot};
use glam::{Quat, Vec2, Vec3, Vec3Swizzles};
use std::collections::VecDeque;
use takeoff::{CLIMB_BLEND, Flight, SETTLE_TIME, TAKE_OFF_RUN};

mod feet;
mod takeoff;

/// Whether the root moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RootMotionMode {
    /// Floor contact: the body stands on `y = 0` and moves with its steps.
    #[default]
    Contact,
    /// The root stays at its rest position (the hips pinned in the air).
    Off,
}

impl RootMotionMode {
    /// The name used on the command line (`contact`, `off`).
    pub fn name(self) -> &'static str {
        match self {
            RootMotionMode::Contact => "contact",
            RootMotionMode::Off => "off",
        }
    }
}

impl fmt::Display for RootMotionMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown root-motion mode name.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown root motion `{0}` (one of: contact, off)")]
pub struct UnknownRootMotion(pub String);

impl FromStr for RootMotionMode {
    type Err = UnknownRootMotion;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "contact" => Ok(RootMotionMode::Contact),
            "off" => Ok(RootMotionMode::Off),
            _ => Err(UnknownRootMotion(s.to_owned())),
        }
    }
}

/// Tunables of the solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootMotionSettings {
    /// Contact or off.
    pub mode: RootMotionMode,
    /// Points within this height above the lowest one are in contact, metres.
    pub contact_band: f32,
    /// Level a foot whose heel and ball are both near the floor (its sole on it), turn a
    /// foot standing on its ball up towards level by up to
    /// [`RootMotionSettings::ankle_dorsiflexion_deg`], and one standing on its heel
    /// under a deeply bent knee down by up to
    /// [`RootMotionSettings::deep_knee_plantarflexion_deg`].
    pub level_feet: bool,
    /// How far, degrees, a foot without a sensor that stands on its ball (its lowest
    /// point in contact, its toes lower than its heel: its shank leans forward over it)
    /// is turned up towards level: the ankle's dorsiflexion, which lets the heel down as
    /// far as the ankle bends. 10° is about what an ankle allows with the knee straight,
    /// the least a walking person has. 0 keeps such a foot on its shank's line.
    pub ankle_dorsiflexion_deg: f32,
    /// How far, degrees, a foot without a sensor that stands on its heel (its lowest
    /// point in contact, its toes higher than its heel: its shank leans back over it) is
    /// turned down towards level when its knee is bent [`DEEP_KNEE_FULL_DEG`] or more;
    /// from [`DEEP_KNEE_FROM_DEG`] the limit rises smoothly from none. Sitting on the
    /// floor with the knees up, the soles rest flat, where a foot fixed to its shank
    /// would stand on its heel and hold the seat above the floor; with the knee
    /// straighter a foot on its heel keeps its toes up (a heel strike). 35° is well
    /// within how far an ankle bends down. 0 (or not a number) turns it off.
    pub deep_knee_plantarflexion_deg: f32,
    /// How far, degrees, a foot without a sensor under a kneeling leg (its knee in
    /// contact) is turned at the ankle, about its own lateral axis, to bring its lowest
    /// point down onto the floor: a kneeling person's foot rests on its tucked toes or
    /// its instep, where a foot fixed to its near-horizontal shank would hang in the air.
    /// Blended in by the knee's contact weight (within
    /// [`RootMotionSettings::contact_band`] of the lowest point). A foot that cannot
    /// reach the floor within this turn is turned as far as brings it lowest and rests
    /// by how close that comes (fully at the floor, not at all
    /// [`RootMotionSettings::level_band`] above it). 30° is about as far as an ankle
    /// bends up with the knee bent (down it bends farther). 0 turns it off.
    pub kneeling_foot_deg: f32,
    /// A foot is levelled fully when its heel and ball are at the lowest point's height,
    /// not at all once the higher of them is this far above it, metres.
    pub level_band: f32,
    /// How far a held contact may disagree with the anchor (the contact bearing the
    /// weight) before it is slid along, metres.
    pub slide: f32,
    /// A point moving faster than this across the floor, relative to the anchor, is not
    /// in contact (metres per second; its weight falls smoothly to 0 at this speed).
    pub contact_speed: f32,
    /// Hold planted feet where they were planted: a planted foot keeps its heading
    /// (within [`RootMotionSettings::hold_heading_deg`]) and its leg is turned about the
    /// hip, its knee first bent for the part of the way along the leg (within
    /// [`RootMotionSettings::hold_knee_deg`]; the foot carried along without tilting, by
    /// at most [`RootMotionSettings::hold_reach`]) so its points stay on their pins. See
    /// the module docs, step 5.
    pub hold_feet: bool,
    /// Farthest a held foot is moved horizontally to stay on its pins, metres; a foot
    /// farther off is moved this far (the rest is real disagreement, not noise).
    pub hold_reach: f32,
    /// How far, degrees about the vertical, a planted foot's heading may differ from the
    /// heading it was planted with before the held heading is turned along with it.
    pub hold_heading_deg: f32,
    /// How far, degrees, a held foot's knee may bend or straighten in a frame to move
    /// the foot along its leg, back onto its pins (a turn about the hip moves it only
    /// across the leg): a leg reaching forward, as when sitting on the floor, is held
    /// mostly so. 1° is about three times the bend the sensors' noise gives a knee; near
    /// straight, a knee would have to bend far for a little length, and this keeps it
    /// from doing so. 0 (or not a number) holds by the turn about the hip alone.
    pub hold_knee_deg: f32,
    /// Ballistic flights (see the module docs, step 6): while the accelerometers report
    /// free fall ([`Support::FreeFall`]) the body flies on under gravity from the
    /// velocity it took off with, instead of keeping its lowest point on the floor.
    pub flights: bool,
}

impl Default for RootMotionSettings {
    fn default() -> Self {
        RootMotionSettings {
            mode: RootMotionMode::Contact,
            contact_band: 0.03,
            level_feet: true,
            ankle_dorsiflexion_deg: 10.0,
            deep_knee_plantarflexion_deg: 35.0,
            kneeling_foot_deg: 30.0,
            level_band: 0.06,
            slide: 0.02,
            contact_speed: 0.5,
            hold_feet: true,
            hold_reach: 0.01,
            hold_heading_deg: 1.0,
            hold_knee_deg: 1.0,
            flights: true,
        }
    }
}

/// One contact point's state.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pin {
    /// Where it is held in the room (x, z).
    at: Vec2,
    /// How long it has been held, seconds (weighted by its contact weight).
    held: f32,
    /// Whether it has carried (nearly) full weight since it was pinned: from then on it
    /// is held firmly (only the anchor agreement can slide it).
    settled: bool,
}

/// The root-motion solver of one actor. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct RootMotion {
    skeleton: Skeleton,
    /// Per leg, whether it is a simple chain (see [`feet::simple_leg`]).
    chains: [bool; 2],
    points: ContactPoints,
    settings: RootMotionSettings,
    rest_root: Vec3,
    root: Vec3,
    pins: Vec<Option<Pin>>,
    weights: Vec<f32>,
    /// The last shape: forward kinematics with the root at the origin.
    frame: WorldPose,
    relative: Vec<Vec3>,
    previous: Vec<Vec3>,
    velocity: Vec<Vec2>,
    started: bool,
    last_time: Option<f64>,
    /// Per foot (left, right): the heading it is held at while planted (radians about
    /// +Y, of its +Z axis), the turns the last frame gave it (about the ankle's vertical,
    /// radians, for the heading and for a kneeling leg's foot) and its leg (about the
    /// hip), re-applied to a repeated frame, and how it rests under a kneeling leg.
    feet: [FootHold; 2],
    /// This frame's (fade, blend) of the kneeling feet's weight and turn: how much of the
    /// last frame's weight is left after a fade over [`KNEELING_RELEASE`], and how far
    /// this frame's target pulls the rising weight and the turn over
    /// [`KNEELING_SMOOTHING`] (kept for a repeated frame).
    kneeling_step: (f32, f32),
    /// Recent roots on the floor (time, root), oldest first, for the take-off velocity.
    track: VecDeque<(f64, Vec3)>,
    /// The flight in progress.
    flight: Option<Flight>,
    /// A flight the accelerometers still report has ended on the floor: no new one
    /// starts until they feel support again.
    landed_in_free_fall: bool,
    /// A landing the accelerometers felt while the ballistic body was still above the
    /// floor: (time, that height), eased out over [`SETTLE_TIME`].
    settle: Option<(f64, f32)>,
    /// The root's vertical velocity from the accelerometers' vertical acceleration,
    /// blended with the legs' over [`CLIMB_BLEND`] (m/s; `None` without accelerometers).
    climb: Option<f32>,
}

/// The feet and the joint at the top of their legs, left then right.
const FEET: [(Joint, Joint); 2] = [
    (Joint::LeftFoot, Joint::LeftUpperLeg),
    (Joint::RightFoot, Joint::RightUpperLeg),
];

/// Knee flexion (degrees between the thigh's and the shank's long axes) above which a
/// foot standing on its heel is turned down towards level
/// ([`RootMotionSettings::deep_knee_plantarflexion_deg`]).
pub const DEEP_KNEE_FROM_DEG: f32 = 70.0;

/// Knee flexion (degrees) at which it turns as far as
/// [`RootMotionSettings::deep_knee_plantarflexion_deg`].
pub const DEEP_KNEE_FULL_DEG: f32 = 110.0;

/// The lower legs, left then right (the knee points turn with the leg).
const SHANKS: [Joint; 2] = [Joint::LeftLowerLeg, Joint::RightLowerLeg];

/// The knees' contact points, left then right.
const KNEES: [ContactPoint; 2] = [ContactPoint::LeftKnee, ContactPoint::RightKnee];

impl RootMotion {
    /// A solver for `skeleton`, the body standing with its hips above the origin.
    pub fn new(skeleton: &Skeleton, settings: RootMotionSettings) -> RootMotion {
        let points = ContactPoints::new(skeleton);
        let n = points.len();
        let rest_root = skeleton.rest_pose().root_position;
        RootMotion {
            skeleton: skeleton.clone(),
            chains: [simple_leg(skeleton, 0), simple_leg(skeleton, 1)],
            points,
            settings,
            rest_root,
            root: Vec3::new(0.0, rest_root.y, 0.0),
            pins: vec![None; n],
            weights: vec![0.0; n],
            frame: skeleton.forward_kinematics(&skeleton.rest_pose()),
            relative: Vec::with_capacity(n),
            previous: Vec::with_capacity(n),
            velocity: vec![Vec2::ZERO; n],
            started: false,
            last_time: None,
            feet: [FootHold::default(); 2],
            kneeling_step: (0.0, 1.0),
            track: VecDeque::with_capacity(32),
            flight: None,
            landed_in_free_fall: false,
            settle: None,
            climb: None,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &RootMotionSettings {
        &self.settings
    }

    /// Changes the settings (takes effect on the next frame).
    pub fn set_settings(&mut self, settings: RootMotionSettings) {
        self.settings = settings;
    }

    /// Time of the last frame solved, seconds (`None` before the first).
    pub fn time(&self) -> Option<f64> {
        self.last_time
    }

    /// The root position of the last frame (actor space, metres).
    pub fn root(&self) -> Vec3 {
        self.root
    }

    /// The contact points and their weights in the last frame (0: free, 1: on the floor).
    pub fn contacts(&self) -> impl Iterator<Item = (ContactPoint, f32)> + '_ {
        self.points
            .points()
            .iter()
            .zip(&self.weights)
            .map(|(&(p, _, _), &w)| (p, w))
    }

    /// Puts the body's hips above `(x, z)` of actor space, keeping its contacts (their
    /// pins move with it).
    pub fn reset(&mut self, x: f32, z: f32) {
        let shift = Vec2::new(x - self.root.x, z - self.root.z);
        for pin in self.pins.iter_mut().flatten() {
            pin.at += shift;
        }
        self.root.x = x;
        self.root.z = z;
        let shift = Vec3::new(shift.x, 0.0, shift.y);
        if let Some(f) = &mut self.flight {
            f.from += shift;
        }
        for (_, r) in &mut self.track {
            *r += shift;
        }
    }

    /// Solves one frame: sets `body.pose.root_position`, and with
    /// [`RootMotionSettings::level_feet`] turns feet in contact level (updating
    /// `body.world` and `body.pose`). `time` is the frame's time in seconds; frames must
    /// come in time order. A frame at the time of the last one (or earlier) is taken as
    /// that frame again: same root, no pin moves.
    ///
    /// Without accelerometers ([`Support::Unmeasured`]); see [`RootMotion::apply_with`].
    pub fn apply(&mut self, time: f64, body: &mut SolvedBody) {
        self.apply_with(time, body, BodyAcceleration::default());
    }

    /// [`RootMotion::apply`] with what the accelerometers say about the body at `time`
    /// (see [`super::flight::FreeFallDetector`]): [`Support::FreeFall`] starts a flight
    /// (taking off with the vertical velocity the body's vertical acceleration gives),
    /// [`Support::Loaded`] ends one.
    pub fn apply_with(&mut self, time: f64, body: &mut SolvedBody, accel: BodyAcceleration) {
        let support = accel.support;
        if self.settings.mode == RootMotionMode::Off {
            body.pose.root_position = self.rest_root;
            self.root = self.rest_root;
            self.pins.iter_mut().for_each(|p| *p = None);
            self.weights.iter_mut().for_each(|w| *w = 0.0);
            self.started = false;
            self.last_time = None;
            self.feet = [FootHold::default(); 2];
            self.track.clear();
            self.flight = None;
            self.landed_in_free_fall = false;
            self.settle = None;
            self.climb = None;
            return;
        }
        let band = self.settings.contact_band.max(1e-4);
        if self.started && self.last_time.is_some_and(|t| time <= t) {
            // The same frame again (an application frame without a new sample): the
            // same feet and root, without moving any pin.
            if self.settings.level_feet && self.flight.is_none() {
                self.shape(body);
                self.level_feet(body);
            }
            for (f, (hold, &(foot, _))) in self.feet.iter().zip(&FEET).enumerate() {
                if hold.foot_turn != 0.0 {
                    turn_foot(
                        &self.skeleton,
                        body,
                        foot,
                        Quat::from_rotation_y(hold.foot_turn),
                    );
                }
                if let Some(turn) = hold.leg_turn {
                    move_leg(
                        &self.skeleton,
                        self.chains[f],
                        body,
                        f,
                        hold.knee_bend,
                        turn,
                    );
                }
                if let Some(turn) = hold.ankle_turn {
                    turn_foot(&self.skeleton, body, foot, turn);
                }
            }
            body.pose.root_position = self.root;
            return;
        }
        self.shape(body);
        if support != Support::FreeFall {
            self.landed_in_free_fall = false;
        }
        if self.settings.flights
            && let Some(root) = self.airborne(time, support)
        {
            // Nothing rests on the floor: no pins, the feet follow their legs.
            self.pins.iter_mut().for_each(|p| *p = None);
            self.weights.iter_mut().for_each(|w| *w = 0.0);
            self.feet = [FootHold::default(); 2];
            self.previous.clone_from(&self.relative);
            self.root = root;
            self.last_time = Some(time);
            body.pose.root_position = root;
            return;
        }
        // Seconds since the last frame (0 for the first, or for a time that is not a
        // number), at most 1.
        let dt = self
            .last_time
            .map_or(0.0, |t| (time - t).clamp(0.0, 1.0))
            .max(0.0) as f32;
        if self.settings.level_feet {
            let fade = (-dt / KNEELING_RELEASE).exp();
            // The first frame starts at what the leg asks for.
            let blend = if self.started {
                1.0 - (-dt / KNEELING_SMOOTHING).exp()
            } else {
                1.0
            };
            self.kneeling_step = (fade, blend);
            for hold in &mut self.feet {
                hold.kneeling_before = hold.kneeling;
                hold.kneeling_turn_before = hold.kneeling_turn;
            }
            let (turned, kneeling) = self.level_feet(body);
            for (hold, k) in self.feet.iter_mut().zip(kneeling) {
                hold.kneeling = k.weight;
                hold.resting = k.resting;
                hold.kneeling_turn = (k.weight > 0.0).then_some(k.turn);
            }
            if turned {
                self.shape(body);
            }
        } else {
            for hold in &mut self.feet {
                hold.kneeling = 0.0;
                hold.resting = 0.0;
                hold.kneeling_turn = None;
            }
        }
        let lowest = self
            .relative
            .iter()
            .map(|p| p.y)
            .reduce(f32::min)
            .unwrap_or(-self.rest_root.y);
        for (w, p) in self.weights.iter_mut().zip(&self.relative) {
            *w = contact_weight(p.y - lowest, band);
        }
        // Horizontal. The anchor is the held pin closest to the floor (the longest held on
        // a tie): the foot bearing the weight. Other held pins must agree with it within
        // `slide` (a foot dragged along the floor, or sensor error); one that does not is
        // slid along so it does.
        let slide = self.settings.slide;
        let anchor = self
            .pins
            .iter()
            .zip(&self.weights)
            .enumerate()
            .filter_map(|(i, (pin, &w))| pin.filter(|_| w > 0.0).map(|p| (i, w, p.held)))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)))
            .map(|(i, _, _)| i);
        // A point moving across the floor relative to the anchor (a swinging foot passing
        // low) does not start a contact, however low it is. Velocities are smoothed over
        // `VELOCITY_SMOOTHING` seconds so sensor noise does not look like motion; a pin
        // already held firmly is kept (the anchor agreement slides it if it must move).
        if dt > 0.0 && self.previous.len() == self.relative.len() {
            let blend = 1.0 - (-dt / VELOCITY_SMOOTHING).exp();
            for ((v, p), q) in self
                .velocity
                .iter_mut()
                .zip(&self.relative)
                .zip(&self.previous)
            {
                *v += blend * ((*p - *q).xz() / dt - *v);
            }
        }
        if let Some(a) = anchor
            && dt > 0.0
        {
            let anchor_velocity = self.velocity[a];
            let max_speed = self.settings.contact_speed.max(1e-3);
            for (i, w) in self.weights.iter_mut().enumerate() {
                if i == a || self.pins[i].is_some_and(|p| p.settled) {
                    continue;
                }
                let speed = (self.velocity[i] - anchor_velocity).length();
                *w *= contact_weight(speed, max_speed);
            }
        }
        let horizontal = match anchor {
            Some(a) if self.started => {
                let implied = |pin: &Pin, p: &Vec3| pin.at - p.xz();
                let qa = implied(&self.pins[a].expect("anchor is held"), &self.relative[a]);
                let mut sum = Vec2::ZERO;
                let mut total = 0.0;
                for ((pin, &w), p) in self.pins.iter_mut().zip(&self.weights).zip(&self.relative) {
                    let Some(pin) = pin.as_mut().filter(|_| w > 0.0) else {
                        continue;
                    };
                    let off = implied(pin, p) - qa;
                    if off.length() > slide {
                        pin.at -= off - off.normalize() * slide;
                    }
                    sum += w * implied(pin, p);
                    total += w;
                }
                sum / total
            }
            _ => self.root.xz(),
        };
        // Velocities and pins are of the shape the sensors give (before the feet are held).
        self.previous.clone_from(&self.relative);
        self.hold_headings(body);
        let lowest = if self.hold_legs(horizontal, lowest, body) {
            self.relative
                .iter()
                .map(|p| p.y)
                .reduce(f32::min)
                .unwrap_or(lowest)
        } else {
            lowest
        };
        let mut height = -lowest;
        if let Some((landed, above)) = self.settle {
            let left = above * (-((time - landed).max(0.0) as f32) / SETTLE_TIME).exp();
            if left > 1e-4 {
                height += left;
            } else {
                self.settle = None;
            }
        }
        let before = self.last_time.map(|t| (t, self.root.y));
        self.root = Vec3::new(horizontal.x, height, horizontal.y);
        self.climb = match (accel.vertical, before) {
            (Some(up), Some((t, y))) if self.started && time > t => {
                let dt = (time - t) as f32;
                let legs = (self.root.y - y) / dt;
                let v = self.climb.unwrap_or(legs) + up * dt;
                Some(v + (legs - v) * (dt / CLIMB_BLEND).min(1.0))
            }
            (Some(_), _) => Some(0.0),
            (None, _) => None,
        };
        if self.settings.flights {
            while self
                .track
                .front()
                .is_some_and(|&(t, _)| t < time - TAKE_OFF_RUN)
            {
                self.track.pop_front();
            }
            self.track.push_back((time, self.root));
        }
        // Pins: new contacts are pinned where the sensors put them (before the feet are
        // held, so holding never moves where the body goes); loose ones are dragged along.
        self.last_time = Some(time);
        for ((pin, &w), p) in self.pins.iter_mut().zip(&self.weights).zip(&self.previous) {
            let here = horizontal + p.xz();
            *pin = match *pin {
                _ if w <= 0.0 => None,
                None => Some(Pin {
                    at: here,
                    held: 0.0,
                    settled: w >= SETTLED_WEIGHT,
                }),
                Some(Pin { at, held, settled }) => {
                    let drag = if settled { 0.0 } else { (1.0 - w) * (1.0 - w) };
                    Some(Pin {
                        at: at + drag * (here - at),
                        held: held + w * dt,
                        settled: settled || w >= SETTLED_WEIGHT,
                    })
                }
            };
        }
        self.started = true;
        body.pose.root_position = self.root;
    }

    /// Contact points relative to the root, from the pose's rotations.
    fn shape(&mut self, body: &SolvedBody) {
        let mut pose = body.pose;
        pose.root_position = Vec3::ZERO;
        self.frame = self.skeleton.forward_kinematics(&pose);
        self.points.positions(&self.frame, &mut self.relative);
    }

    /// The contact points of `foot` (heel, ball): their indices and positions relative
    /// to the hips in this frame's shape.
    fn foot_points(&self, foot: Joint) -> impl Iterator<Item = (usize, Vec3)> + Clone + '_ {
        self.points
            .points()
            .iter()
            .zip(&self.relative)
            .enumerate()
            .filter(move |(_, ((p, _, _), _))| p.foot() == Some(foot))
            .map(|(i, (_, r))| (i, *r))
    }
}

/// Time constant of the contact points' smoothed velocities, seconds.
const VELOCITY_SMOOTHING: f32 = 0.05;

/// Contact weight from which a pin is held firmly.
const SETTLED_WEIGHT: f32 = 0.9;

/// 1 at the lowest point, falling smoothly to 0 at `band` above it.
fn contact_weight(above_lowest: f32, band: f32) -> f32 {
    smoothstep(1.0 - above_lowest / band)
}

/// 0 below 0, 1 above 1, and in between `3x² − 2x³` (zero slope at both ends).
fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Sets a joint's world rotation, keeping its children's world rotations as they follow
/// it (their local rotations unchanged) and updating the local pose.
fn set_world(skeleton: &Skeleton, body: &mut SolvedBody, joint: Joint, world: Quat) {
    let parent = skeleton
        .parent(joint)
        .map_or(Quat::IDENTITY, |p| body.world[p.index()]);
    body.world[joint.index()] = world;
    body.pose.set_rotation(joint, parent.inverse() * world);
    for bone in skeleton.bones() {
        let j = bone.joint;
        if j == joint || !descends_from(skeleton, j, joint) {
            continue;
        }
        let p = skeleton
            .parent(j)
            .map_or(Quat::IDENTITY, |p| body.world[p.index()]);
        body.world[j.index()] = (p * body.pose.rotation(j)).normalize();
    }
}

fn descends_from(skeleton: &Skeleton, mut j: Joint, ancestor: Joint) -> bool {
    while let Some(p) = skeleton.parent(j) {
        if p == ancestor {
            return true;
        }
        j = p;
    }
    false
}
