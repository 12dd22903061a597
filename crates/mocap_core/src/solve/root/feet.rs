//! The feet on the floor: levelled, bent at the ankle, resting under a kneeling leg,
//! and held on their pins against the sensors' noise (steps 2 and 5 of the
//! [parent module](super)).

use super::*;

/// What the hold keeps for one foot: its held heading, the turns it was given (reapplied
/// to a repeated frame) and its kneeling state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub(super) struct FootHold {
    pub(super) heading: Option<f32>,
    pub(super) foot_turn: f32,
    pub(super) leg_turn: Option<Quat>,
    /// The bend of its knee (world frame, about the knee) that came before the leg's
    /// turn (see [`RootMotion::hold_legs`]).
    pub(super) knee_bend: Option<Quat>,
    /// The turn about the ankle (world frame) that holds a foot resting behind a
    /// kneeling leg on its pin.
    pub(super) ankle_turn: Option<Quat>,
    /// How much the foot rested on the floor under a kneeling leg in the last frame
    /// (see [`RootMotion::kneeling_foot`]).
    pub(super) kneeling: f32,
    /// How much it rested on the floor so (that weight, less for a foot the turn could
    /// not bring all the way down): how much the hold turns it about the ankle instead
    /// of turning its leg.
    pub(super) resting: f32,
    /// The turn it was given then, radians (`None` when it was not kneeling).
    pub(super) kneeling_turn: Option<f32>,
    /// Both as they entered this frame (kept for a repeated frame).
    pub(super) kneeling_before: f32,
    pub(super) kneeling_turn_before: Option<f32>,
}

/// A foot under a kneeling leg ([`RootMotion::kneeling_foot`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Kneeling {
    /// The foot's world rotation resting on the floor.
    pub(super) rotation: Quat,
    /// How much its leg kneels (the knee's contact weight, smoothed in, faded out).
    pub(super) weight: f32,
    /// How much of `rotation` to use: `weight`, less for a foot the turn cannot bring
    /// all the way down to the floor.
    pub(super) resting: f32,
    /// The turn about the foot's lateral axis, radians.
    pub(super) turn: f32,
}

impl Kneeling {
    /// Not kneeling.
    const NONE: Kneeling = Kneeling {
        rotation: Quat::IDENTITY,
        weight: 0.0,
        resting: 0.0,
        turn: 0.0,
    };
}

impl RootMotion {
    /// Turns `foot` by `turn` (world frame) about its ankle at `ankle` (relative to the
    /// hips), and its points with it (no new forward pass).
    fn turn_foot_with_points(
        &mut self,
        body: &mut SolvedBody,
        foot: Joint,
        ankle: Vec3,
        turn: Quat,
    ) {
        turn_foot(&self.skeleton, body, foot, turn);
        for ((p, _, _), r) in self.points.points().iter().zip(&mut self.relative) {
            if p.foot() == Some(foot) {
                *r = ankle + turn * (*r - ankle);
            }
        }
    }

    /// Keeps the heading of each planted foot (a point on a settled pin in the last
    /// frame) at the heading it settled with, turning it about the ankle's vertical by at
    /// most [`RootMotionSettings::hold_heading_deg`] (scaled by its largest contact
    /// weight); beyond that the held heading turns with the foot. Whether any foot was
    /// turned.
    pub(super) fn hold_headings(&mut self, body: &mut SolvedBody) -> bool {
        let band = self.settings.hold_heading_deg.to_radians().max(0.0);
        let mut turned = false;
        for (f, &(foot, _)) in FEET.iter().enumerate() {
            let hold = &mut self.feet[f];
            hold.foot_turn = 0.0;
            if !self.settings.hold_feet
                || body.measured[foot.index()]
                || !self.skeleton.contains(foot)
            {
                hold.heading = None;
                continue;
            }
            let mut weight: f32 = 0.0;
            for (i, (p, _, _)) in self.points.points().iter().enumerate() {
                if p.foot() == Some(foot) && self.pins[i].is_some_and(|pin| pin.settled) {
                    weight = weight.max(self.weights[i]);
                }
            }
            let forward = body.world[foot.index()] * Vec3::Z;
            if weight <= 0.0 || forward.xz().length() < MIN_FORWARD {
                hold.heading = None;
                continue;
            }
            let now = forward.x.atan2(forward.z);
            let held = *hold.heading.get_or_insert(now);
            let off = wrap_angle(held - now);
            let kept = off.clamp(-band, band);
            hold.heading = Some(wrap_angle(now + kept));
            let turn = weight * kept;
            if turn != 0.0 {
                hold.foot_turn = turn;
                turned = true;
                let ankle = self.frame.position(foot).unwrap_or(Vec3::ZERO);
                self.turn_foot_with_points(body, foot, ankle, Quat::from_rotation_y(turn));
            }
        }
        turned
    }

    /// Turns each leg whose foot rests on pins about its hip, its foot keeping its
    /// world rotation, so that the foot's points come back onto their pins (the mean
    /// offset weighted by contact) for the root at `horizontal`: by at most
    /// [`RootMotionSettings::hold_reach`], scaled by the foot's largest contact weight.
    /// For the part of the way along the leg, which a turn cannot give, the knee first
    /// bends or straightens by at most [`RootMotionSettings::hold_knee_deg`].
    /// Whether any leg was turned.
    pub(super) fn hold_legs(
        &mut self,
        horizontal: Vec2,
        lowest: f32,
        body: &mut SolvedBody,
    ) -> bool {
        let reach = self.settings.hold_reach.max(0.0);
        let mut turned = false;
        for (f, &(foot, hip)) in FEET.iter().enumerate() {
            self.feet[f].leg_turn = None;
            self.feet[f].knee_bend = None;
            self.feet[f].ankle_turn = None;
            if !self.settings.hold_feet || !self.skeleton.contains(hip) {
                continue;
            }
            let (mut off, mut total, mut most) = (Vec2::ZERO, 0.0, 0.0f32);
            for (i, (p, _, _)) in self.points.points().iter().enumerate() {
                let w = self.weights[i];
                let Some(pin) = self.pins[i].filter(|_| w > 0.0) else {
                    continue;
                };
                if p.foot() != Some(foot) {
                    continue;
                }
                let r = self.relative[i];
                off += w * (pin.at - (horizontal + r.xz()));
                total += w;
                most = most.max(w);
            }
            if total <= 0.0 {
                continue;
            }
            // A foot resting behind a kneeling leg is held by turning it about its ankle
            // (it has no sensor: no measured segment moves) rather than by turning its leg
            // (the knee rests on the floor too, and the leg's turn would move it).
            let kneeling = self.feet[f].resting;
            if kneeling > 0.0
                && let Some(ankle) = self.frame.position(foot)
                && let Some(turn) = self.hold_on_ankle(foot, ankle, horizontal, reach, lowest)
            {
                let turn = Quat::IDENTITY.slerp(turn, kneeling).normalize();
                self.feet[f].ankle_turn = Some(turn);
                turned = true;
                self.turn_foot_with_points(body, foot, ankle, turn);
            }
            let most = most * (1.0 - kneeling);
            let off = (off / total).clamp_length_max(reach) * most;
            let (Some(at_hip), Some(ankle)) = (self.frame.position(hip), self.frame.position(foot))
            else {
                continue;
            };
            let from = ankle - at_hip;
            let to = from + Vec3::new(off.x, 0.0, off.y);
            if off.length_squared() < 1e-12 || from.length() < MIN_LEG {
                continue;
            }
            // A turn about the hip moves the ankle only across the leg; the knee bends
            // for the part along it, by at most `hold_knee_deg` (a leg reaching forward,
            // as when sitting, is held mostly so; near straight, a knee would have to bend
            // far for a little length). Standing, the way is across the leg and the bend
            // is of second order.
            let most = self.settings.hold_knee_deg.to_radians();
            // (the knee, the bend about it)
            let bent_knee = self
                .frame
                .position(SHANKS[f])
                .filter(|_| most > 0.0)
                .and_then(|knee| {
                    knee_bend(at_hip, knee, ankle, to.length(), most).map(|bend| (knee, bend))
                });
            // Where a point of the shank goes with the bend.
            let about_knee = |r: Vec3| bent_knee.map_or(r, |(knee, bend)| knee + bend * (r - knee));
            let bend = bent_knee.map(|(_, bend)| bend);
            let bent = about_knee(ankle) - at_hip;
            let turn = Quat::from_rotation_arc(bent.normalize(), to.normalize());
            move_leg(&self.skeleton, self.chains[f], body, f, bend, turn);
            self.feet[f].knee_bend = bend;
            self.feet[f].leg_turn = Some(turn);
            turned = true;
            // The foot is carried with its ankle, the knee points turn with the shank
            // about the knee, then with the leg about the hip (no new forward pass).
            let carried = turn * bent - from;
            for ((p, j, _), r) in self.points.points().iter().zip(&mut self.relative) {
                if p.foot() == Some(foot) {
                    *r += carried;
                } else if *j == SHANKS[f] {
                    *r = at_hip + turn * (about_knee(*r) - at_hip);
                }
            }
        }
        turned
    }

    /// The turn about `ankle` (relative positions) that brings `foot`'s most firmly
    /// pinned point back towards its pin, by at most `reach` (weighted by the point's
    /// contact), keeping its distance from the ankle (a rigid foot: the point moves by
    /// the part of the way across the line from the ankle). A turn that would take a
    /// point of the foot below `lowest` (the floor) is shortened so it goes no lower than
    /// the floor: a foot pushed into it would lift the body. `None` when no point of the
    /// foot is on a pin, or the point is within `2 · reach` (at least 1 cm) of the ankle
    /// (where a small way would take a large turn).
    fn hold_on_ankle(
        &self,
        foot: Joint,
        ankle: Vec3,
        horizontal: Vec2,
        reach: f32,
        lowest: f32,
    ) -> Option<Quat> {
        let (i, pin) = self
            .foot_points(foot)
            .filter(|&(i, _)| self.weights[i] > 0.0)
            .filter_map(|(i, _)| self.pins[i].map(|pin| (i, pin)))
            .max_by(|a, b| self.weights[a.0].total_cmp(&self.weights[b.0]))?;
        let r = self.relative[i];
        let off = ((pin.at - horizontal) - r.xz()).clamp_length_max(reach) * self.weights[i];
        let from = r - ankle;
        let to = from + Vec3::new(off.x, 0.0, off.y);
        let span = from.length();
        if span.is_nan() || span < 2.0 * reach.max(0.005) || !to.is_finite() || off == Vec2::ZERO {
            return None;
        }
        let turn = Quat::from_rotation_arc(from.normalize(), to.normalize());
        // The foot's lowest point before and after the turn.
        let offsets = self.foot_points(foot).map(|(_, r)| r - ankle);
        let before = offsets.clone().map(|o| o.y).fold(f32::INFINITY, f32::min) + ankle.y;
        let after = offsets.map(|o| (turn * o).y).fold(f32::INFINITY, f32::min) + ankle.y;
        if after < lowest && after < before {
            let share = ((before - lowest) / (before - after)).clamp(0.0, 1.0);
            return (share > 0.0).then(|| Quat::IDENTITY.slerp(turn, share).normalize());
        }
        Some(turn)
    }

    /// Levels each foot by how close it is to the floor and rests a kneeling leg's foot
    /// on it: whether any foot was turned, and per foot how it kneels
    /// ([`Kneeling::NONE`] when it does not; see [`RootMotion::kneeling_foot`]).
    pub(super) fn level_feet(&self, body: &mut SolvedBody) -> (bool, [Kneeling; 2]) {
        let lowest = self
            .relative
            .iter()
            .map(|p| p.y)
            .reduce(f32::min)
            .unwrap_or(0.0);
        let mut turned = false;
        let mut kneeling = [Kneeling::NONE; 2];
        for (f, foot) in [Joint::LeftFoot, Joint::RightFoot].into_iter().enumerate() {
            if body.measured[foot.index()] || !self.skeleton.contains(foot) {
                continue;
            }
            // Level only a foot whose heel and ball both come near the floor (a sole
            // nearly flat on it); a foot rolling on its heel or its ball keeps its pitch,
            // so the point it rolls on stays where it is.
            // The foot's lowest and highest point (heel, ball).
            let Some((foot_low, foot_high)) = self
                .foot_points(foot)
                .map(|(_, r)| (r.y, r.y))
                .reduce(|(lo, hi), (y, _)| (lo.min(y), hi.max(y)))
            else {
                continue;
            };
            let current = body.world[foot.index()];
            let level = Quat::from_rotation_arc(current * Vec3::Y, Vec3::Y) * current;
            let mut w = contact_weight(foot_high - lowest, self.settings.level_band.max(1e-4));
            // A foot on its ball (toes down) bends at the ankle towards level, as far as
            // the ankle allows, by how firmly its lowest point is in contact; toes up
            // (rolling on its heel) it turns down only under a deeply bent knee.
            let toes_down = (current * Vec3::Z).y < 0.0;
            let limit = self.ankle_limit(body, f, toes_down);
            if limit > 0.0 {
                let load = contact_weight(foot_low - lowest, self.settings.contact_band.max(1e-4));
                let need = current.angle_between(level);
                let reach = if need > limit { limit / need } else { 1.0 };
                w = w.max(load * reach);
            }
            let standing = current.slerp(level, w.max(0.0)).normalize();
            // Not kneeling: no turn away from where it stands.
            let kneel = self.kneeling_foot(f, current, lowest).unwrap_or(Kneeling {
                rotation: current,
                ..Kneeling::NONE
            });
            kneeling[f] = kneel;
            if w <= 0.0 && kneel.resting <= 0.0 {
                continue;
            }
            let turned_to = standing.slerp(kneel.rotation, kneel.resting).normalize();
            set_world(&self.skeleton, body, foot, turned_to);
            turned = true;
        }
        (turned, kneeling)
    }

    /// How far, radians, foot `f` (0 left, 1 right) may turn at its ankle towards level
    /// for the shape of its leg: standing on its ball (`toes_down`),
    /// [`RootMotionSettings::ankle_dorsiflexion_deg`]; on its heel, nothing while the
    /// knee bends less than [`DEEP_KNEE_FROM_DEG`] (a heel strike's toes stay up),
    /// rising smoothly (a smoothstep of the knee's flexion) to
    /// [`RootMotionSettings::deep_knee_plantarflexion_deg`] at [`DEEP_KNEE_FULL_DEG`].
    /// The flexion is the angle between the thigh's and the shank's long axes; a leg
    /// without both segments turns no foot on its heel.
    fn ankle_limit(&self, body: &SolvedBody, f: usize, toes_down: bool) -> f32 {
        if toes_down {
            return self.settings.ankle_dorsiflexion_deg.to_radians();
        }
        let deep = self.settings.deep_knee_plantarflexion_deg.to_radians();
        // Also so for a setting that is not a number.
        if deep.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return 0.0;
        }
        let (thigh, shank) = (FEET[f].1, SHANKS[f]);
        let (Some(along_thigh), Some(along_shank)) =
            (self.skeleton.segment(thigh), self.skeleton.segment(shank))
        else {
            return 0.0;
        };
        let flexion = (body.world[thigh.index()] * along_thigh)
            .angle_between(body.world[shank.index()] * along_shank);
        let (from, full) = (
            DEEP_KNEE_FROM_DEG.to_radians(),
            DEEP_KNEE_FULL_DEG.to_radians(),
        );
        let share = smoothstep((flexion - from) / (full - from));
        if !share.is_finite() {
            return 0.0;
        }
        deep * share
    }

    /// Foot `f` (0 left, 1 right; world rotation `current`) resting on the floor under a
    /// kneeling leg (`None` when the leg is not kneeling or the setting is off).
    ///
    /// The weight follows the leg's knee contact weight: up over [`KNEELING_SMOOTHING`]
    /// as the knee comes down, and once the knee rises, down no faster than a fade over
    /// [`KNEELING_RELEASE`] (a foot does not flick down as its knee lands, nor up as it
    /// leaves the floor; below a thousandth it is over). The foot is turned about its
    /// own lateral axis through the ankle towards the side on which its lowest point
    /// comes down, to the first turn (searched in steps of at most 5°, then bisected)
    /// that brings it to `lowest` (the floor), at most
    /// [`RootMotionSettings::kneeling_foot_deg`] (short of the floor, the step that
    /// brings it lowest, resting by how close that comes), smoothed over
    /// [`KNEELING_SMOOTHING`]: near the bottom of its arc about the ankle a point hardly
    /// rises as the foot turns, so the turn that just touches the floor swings with the
    /// sensors' noise.
    fn kneeling_foot(&self, f: usize, current: Quat, lowest: f32) -> Option<Kneeling> {
        let limit = self.settings.kneeling_foot_deg.to_radians();
        if limit.is_nan() || limit <= 0.0 {
            return None;
        }
        let limit = limit.min(core::f32::consts::PI);
        let (foot, knee) = (FEET[f].0, KNEES[f]);
        let knee_y = self
            .points
            .points()
            .iter()
            .zip(&self.relative)
            .find(|((p, _, _), _)| *p == knee)
            .map(|(_, r)| r.y)?;
        let hold = &self.feet[f];
        let knee = contact_weight(knee_y - lowest, self.settings.contact_band.max(1e-4));
        let before = hold.kneeling_before;
        let (fade, blend) = self.kneeling_step;
        let weight = if knee > before {
            before + (knee - before) * blend
        } else {
            knee.max(before * fade)
        };
        let ankle = self.frame.position(foot)?;
        // (A fade below a thousandth is over.)
        if weight.is_nan() || weight < 1e-3 {
            return None;
        }
        let axis = (current * Vec3::X).normalize();
        let offsets = self.foot_points(foot).map(|(_, r)| r - ankle);
        // Height of the foot's lowest point above the floor once turned by `angle`.
        let above = |angle: f32| {
            let turn = Quat::from_axis_angle(axis, angle);
            offsets
                .clone()
                .map(|o| ankle.y + (turn * o).y)
                .fold(f32::INFINITY, f32::min)
                - lowest
        };
        let now = above(0.0);
        if !now.is_finite() {
            return None;
        }
        // The turn, and how far above the floor it leaves the foot.
        let (target, left) = if now <= 0.0 {
            (0.0, 0.0)
        } else {
            // Towards the floor: the side where the lowest point comes down first.
            let step = 1e-3;
            let side = if above(step) < above(-step) {
                1.0
            } else {
                -1.0
            };
            // Walk out in steps of at most 5° to the first turn that touches (then bisect
            // between it and the step before); touching nowhere within the limit, the turn
            // that brings the foot lowest.
            let steps = (limit / 5f32.to_radians()).ceil().max(1.0);
            let (mut from, mut best) = (0.0, (now, 0.0));
            let mut touch = None;
            for i in 1..=steps as usize {
                let to = limit * i as f32 / steps;
                let h = above(side * to);
                if h <= 0.0 {
                    touch = Some((from, to));
                    break;
                }
                if h < best.0 {
                    best = (h, to);
                }
                from = to;
            }
            match touch {
                Some((mut lo, mut hi)) => {
                    for _ in 0..20 {
                        let mid = 0.5 * (lo + hi);
                        if above(side * mid) > 0.0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    (side * hi, 0.0)
                }
                None => (side * best.1, best.0),
            }
        };
        let angle = hold
            .kneeling_turn_before
            .map_or(target, |b| b + (target - b) * blend);
        // A foot the turn cannot bring down to the floor rests by how close it comes.
        let resting = weight * contact_weight(left, self.settings.level_band.max(1e-4));
        Some(Kneeling {
            rotation: (Quat::from_axis_angle(axis, angle) * current).normalize(),
            weight,
            resting,
            turn: angle,
        })
    }
}

/// Shortest horizontal extent of a foot's forward axis for it to have a heading.
const MIN_FORWARD: f32 = 0.3;

/// Shortest hip → foot distance for a leg to be held, metres (any real leg is longer;
/// below it the turn's direction is ill-defined).
const MIN_LEG: f32 = 0.1;

/// An angle in radians brought into `-π..=π`.
fn wrap_angle(a: f32) -> f32 {
    let t = core::f32::consts::TAU;
    a - t * (a / t).round()
}

/// Time constant, seconds, over which a foot rested on the floor under a kneeling leg
/// returns to its shank's line once the knee has left the floor.
pub(super) const KNEELING_RELEASE: f32 = 0.15;

/// Time constant, seconds, over which the turn of a foot resting on the floor under a
/// kneeling leg follows what its leg's pose asks for.
pub(super) const KNEELING_SMOOTHING: f32 = 0.1;

/// The turn of the shank about the knee (world frame, about the knee's hinge: the normal
/// of the plane of hip, knee and ankle) that makes the hip-to-ankle distance `span`
/// (clamped to what the two segments reach), by at most `most` radians; `None` for a
/// leg too straight or too folded to have a hinge, or a span that is not a number.
fn knee_bend(hip: Vec3, knee: Vec3, ankle: Vec3, span: f32, most: f32) -> Option<Quat> {
    let (thigh, shank) = (knee - hip, ankle - knee);
    let hinge = thigh.cross(shank);
    let (a, b) = (thigh.length(), shank.length());
    // About 1° of flexion for unit segments.
    if hinge.length().is_nan() || hinge.length() <= 0.02 * a * b || !span.is_finite() {
        return None;
    }
    let interior = |d: f32| {
        ((a * a + b * b - d * d) / (2.0 * a * b))
            .clamp(-1.0, 1.0)
            .acos()
    };
    let (now, wanted) = (interior((ankle - hip).length()), interior(span));
    // Turning the shank about thigh × shank by a positive angle bends the knee farther.
    let by = (now - wanted).clamp(-most, most);
    (by != 0.0 && by.is_finite()).then(|| Quat::from_axis_angle(hinge.normalize(), by))
}

/// Turns `foot` by `turn` (world frame, on the left of its world rotation), its children
/// following it.
pub(super) fn turn_foot(skeleton: &Skeleton, body: &mut SolvedBody, foot: Joint, turn: Quat) {
    let turned = turn * body.world[foot.index()];
    set_world(skeleton, body, foot, turned.normalize());
}

/// Bends leg `f`'s knee by `bend` (world frame, about the knee), if any, then turns the
/// leg from its hip by `turn` (world frame, about the hip joint), while its foot keeps
/// its world rotation (level, held heading, or measured): the ankle moves with the leg
/// and the whole foot is carried along without tilting. `chain`: whether thigh, shank
/// and foot form a chain with no other children (then only their own rotations change;
/// otherwise every descendant is updated through [`set_world`]).
pub(super) fn move_leg(
    skeleton: &Skeleton,
    chain: bool,
    body: &mut SolvedBody,
    f: usize,
    bend: Option<Quat>,
    turn: Quat,
) {
    let (foot, hip) = FEET[f];
    let shank = SHANKS[f];
    let kept = body.world[foot.index()];
    let thigh = (turn * body.world[hip.index()]).normalize();
    let lower = (turn * bend.unwrap_or(Quat::IDENTITY) * body.world[shank.index()]).normalize();
    if chain {
        let parent = skeleton
            .parent(hip)
            .map_or(Quat::IDENTITY, |p| body.world[p.index()]);
        body.world[hip.index()] = thigh;
        body.pose.set_rotation(hip, parent.inverse() * thigh);
        body.world[shank.index()] = lower;
        body.pose.set_rotation(shank, thigh.inverse() * lower);
        // The foot's world rotation, and so its children's, is unchanged.
        body.pose.set_rotation(foot, lower.inverse() * kept);
        return;
    }
    set_world(skeleton, body, hip, thigh);
    if skeleton.contains(shank) {
        set_world(skeleton, body, shank, lower);
    }
    if skeleton.contains(foot) {
        set_world(skeleton, body, foot, kept);
    }
}

/// Whether leg `f`'s thigh, shank and foot are a chain of parent and child in which
/// the thigh and the shank have no other child (what [`move_leg`] may take a short cut
/// for).
pub(super) fn simple_leg(skeleton: &Skeleton, f: usize) -> bool {
    let (foot, hip) = FEET[f];
    let shank = SHANKS[f];
    skeleton.contains(hip)
        && skeleton.parent(shank) == Some(hip)
        && skeleton.parent(foot) == Some(shank)
        && skeleton.bones().iter().all(|b| {
            let p = skeleton.parent(b.joint);
            (p != Some(hip) || b.joint == shank) && (p != Some(shank) || b.joint == foot)
        })
}
