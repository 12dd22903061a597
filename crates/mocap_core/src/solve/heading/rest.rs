//! Rest detection: a segment that is still or only sways shows its sensor's drift.

use super::*;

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
/// How much the smoothed heading may wander by noise within a second at rest, radians.
const REST_TURN_NOISE: f32 = 0.003;

/// One rest detector's state for one sensor (see [`RestRule`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct Rest {
    /// Smoothed uncorrected orientation: the low-pass's output…
    pub(super) smoothed: Quat,
    /// … and its first stage, for a two-stage rule (else equal to it).
    pub(super) stage: Quat,
    /// While settling, the reading the rest began with; once settled, where it came to
    /// rest (the smoothed orientation then).
    pub(super) reference: Quat,
    /// When the rest began, then (once settled) when the reference was taken.
    pub(super) since: f64,
    /// Whether the smoothing has settled and `reference` is taken.
    pub(super) settled: bool,
    /// While settling: the time integral of the readings' heading from `reference` and the
    /// time, over the first and the second half of the settling.
    pub(super) halves: [(f32, f32); 2],
    /// The turn about the vertical at the last whole second of the rest (time, radians):
    /// each second may add no more than drift can.
    pub(super) checkpoint: (f64, f32),
    /// The applied correction (radians about +Y) smoothed as the orientation is (both
    /// stages), and its smoothed value when the reference was taken: the corrected
    /// heading smoothed is the smoothed heading plus it.
    pub(super) angle_stage: f32,
    pub(super) angle_smoothed: f32,
    pub(super) angle_ref: f32,
    /// When the smoothing last started afresh.
    pub(super) smooth_start: f64,
    /// When it was last updated.
    pub(super) updated: f64,
    /// The smoothed orientation's turn about the vertical since the reference (since the
    /// first reading while settling) at the last update, and how fast it grows (smoothed
    /// over [`RATE_SMOOTHING`] times the rule's smoothing), radians and radians/s.
    pub(super) last_turn: f32,
    pub(super) rate: f32,
    /// While holding: the correction that keeps the corrected heading where it came to
    /// rest (the sensor eases onto it, [`SensorState::hold`]).
    pub(super) held: Option<f32>,
}

/// What counts as rest for one detector. Two run on every sensor: *still* (a segment
/// that does not move, within its noise) and *quiet* (one that only sways about a fixed
/// mean: a hanging arm, a standing trunk twisting a degree or two), whose orientation is
/// smoothed over seconds, so the sway averages out of it. Angles are kept as cosines of
/// their halves (see [`within`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct RestRule {
    /// Time constant of the orientation low-pass, seconds…
    pub(super) smoothing: f32,
    /// … applied twice (a second-order low-pass: a sway is attenuated by the square).
    pub(super) two_stage: bool,
    /// The smoothed orientation, apart from a turn about the vertical, stays within this
    /// of the reference…
    pub(super) smoothed_cos: f32,
    /// … each reading, apart from its turn about the vertical, within this…
    pub(super) reading_cos: f32,
    /// … and, if given, each reading as a whole within this of the first one while the
    /// smoothing settles and of the smoothed orientation afterwards (the sway's turns
    /// about the vertical stay small).
    pub(super) heading_cos: Option<f32>,
    /// Seconds the low-pass settles before the reference is taken.
    pub(super) settle: f64,
    /// Seconds from the reference until the rest holds.
    pub(super) seconds: f64,
    /// Information (1/rad²·s) of its rate observation per second.
    pub(super) weight: f64,
    /// Seconds between updates (0: every frame; a detector working over seconds needs
    /// no more than ten a second).
    pub(super) step: f64,
}

/// `cos(deg / 2)`, the form [`within`] takes an angle in.
fn half_cos(deg: f32) -> f32 {
    (0.5 * deg.to_radians()).cos()
}

impl RestRule {
    /// A still segment: its smoothed orientation (0.5 s) within 1° of where it came to
    /// rest and every reading within 3° (sensor noise and two-decimal quantisation stay
    /// under it), apart from turns about the vertical, for 3 s.
    pub(super) fn still() -> RestRule {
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
    pub(super) fn quiet() -> RestRule {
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
    pub(super) fn new(q: Quat, now: f64, angle: f32, rule: &RestRule) -> Rest {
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
    pub(super) fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// Starts over at reading `q`. A rule that settles smooths afresh from it (a smoothed
    /// orientation still catching up with a turn would read as drift once settled); the
    /// still rule keeps its smoothing, with the smoothed orientation as the new
    /// reference (in place: a moving segment starts over every frame).
    pub(super) fn restart(&mut self, q: Quat, now: f64, angle: f32, rule: &RestRule) {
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
    pub(super) fn track(&mut self, turn: f32, dt: f64, rule: &RestRule) {
        if dt > 0.0 {
            let beta = (dt as f32 / (RATE_SMOOTHING * rule.smoothing)).min(1.0);
            self.rate += beta * ((turn - self.last_turn) / dt as f32 - self.rate);
        }
        self.last_turn = turn;
    }

    /// One reading `q` (uncorrected) at `now`, `dt` after the last, with the correction
    /// `angle` applied now. Returns the turn about the vertical since the reference and
    /// how long the rest has held, while it holds.
    pub(super) fn update(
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
