//! Plausibility gates: is a decoded orientation something a body-worn sensor can have
//! reported, given what the same sensor reported just before?
//!
//! A flipped bit in a text line that still parses and still has a unit norm (a `1` that
//! became `0` in `0.10`, an `8` that became `0`) moves a sensor by up to 12°; the thesis'
//! chained SoftwareSerial links corrupt most lines that way or worse. The decoder's norm
//! check ([`crate::protocol::NORM_SLACK`]) removes what the printed precision cannot carry;
//! this gate removes what a human body cannot do. Every sample is accepted or rejected when
//! it arrives (no look-ahead, no added lag). Per sensor id, against the last *accepted*
//! sample:
//!
//! 1. **Rate of turn** ([`DecodeErrorKind::TooFast`]): the turn since the last accepted
//!    sample must be at most `max_rate_dps · Δt` plus twice the per-sample error (its
//!    rounding and the sensor's noise). Δt is the sensor's own time when the wire carries
//!    it (binary device clock), else the larger of the sample slots × the measured period
//!    and the host time between arrivals; so after a gap or an outage the allowed turn
//!    grows with the time that passed, and after ~45 ms anything goes.
//! 2. **Path** ([`DecodeErrorKind::OffPath`]): when the last two accepted samples are close
//!    in time, the sensor's angular velocity predicts this sample; it must lie within
//!    `max_accel_dps2 · Δt · (Δt + Δt_velocity) / 2` (what the largest human angular
//!    acceleration changes in that time) plus the per-sample errors. This is what catches
//!    the small flips: at rest or in smooth motion, a 6–12° jump for one sample is no
//!    motion a limb makes. Skipped when the slots since the last sample are uncertain
//!    (text lines lost without their sensor letter show only as extra host time).
//! 3. **Confirmation** ([`DecodeErrorKind::Unconfirmed`]): a sensor id's first samples are
//!    withheld until three in a row agree with each other (rate gate between them, at most
//!    [`GateSettings::max_candidate_age`] apart); the two withheld ones are not counted.
//!    A letter flipped into another letter (`m` → `l`) therefore never creates a phantom
//!    sensor; its samples are counted as unconfirmed once the next one shows they never
//!    formed a stream.
//!
//! **Recovery.** A gate that compares with its last accepted sample must never get stuck
//! on a bad reference (a corrupted sample accepted after an outage) or on a real turn
//! faster than the gate expects. A rejected sample is kept as a *candidate*; the next
//! sample that the path rejects too but that agrees with the candidate (rate gate, soon
//! after it) restarts the sensor's gate from itself: two consecutive samples telling the
//! same story outvote the reference. Corruption practically never does that (two
//! consecutive corrupted samples of one sensor that also agree with each other), real
//! motion always does, at the cost of one sample. After
//! [`GateSettings::restart_after`] consecutive rejections the gate restarts unconditionally.
//!
//! What is not detected: a flip that moves the sample by less than the allowances (about
//! 5° at 100 Hz for two-decimal text: the property test `tests/gate_props.rs` bounds an
//! accepted flipped sample at 6° from the truth; less at higher rates and in binary), a
//! flip right after a loss the gate could not time (no path check then), and a flipped id
//! letter that names another sensor on the same link. Binary frames carry a CRC that
//! catches every single-bit flip before the gate sees them; the gates there catch what the
//! sensor itself got wrong.

use super::{DecodeError, DecodeErrorKind, ErrorCounts, Protocol, StreamDecoder};
use crate::sample::{DecodedSample, Payload, SensorId};
use glam::{Quat, Vec3};

/// Limits of the gates. `Default` is for a human wearing the suit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GateSettings {
    /// Gates on or off (off: every decoded sample passes, as before the gates existed).
    pub enabled: bool,
    /// Fastest turn of a body segment accepted, °/s. Default 4000: twice the MPU-6050's
    /// largest gyro range (±2000 °/s), faster than any limb but a pitcher's arm.
    pub max_rate_dps: f32,
    /// Largest angular acceleration accepted, °/s², for the path gate. Default 10 000:
    /// together with the allowance for rounding and noise, a two-decimal text sensor at
    /// 100 Hz passes 30 000 °/s² (a punch, a kick); a harder jerk costs one sample (see
    /// the recovery in the module docs): 9 of the 17 280 samples of the CMU clip at 100 Hz.
    /// Raising it lets bigger flips through.
    pub max_accel_dps2: f32,
    /// The sensor's own orientation noise, degrees: the standard deviation per axis of
    /// its white noise, on top of the rounding of the wire format. Default 0.3 (an
    /// MPU-6050 DMP jitters by a few tenths; the simulated one by 0.3° per axis). The
    /// gates allow [`NOISE_BOUND`] standard deviations of whatever their comparison
    /// combines: two samples for the rate gate (added to the rounding), three for the
    /// path gate (added to the rounding in quadrature).
    pub noise_deg: f32,
    /// Consecutive rejections of one sensor after which its gate restarts from the newest
    /// sample whatever it is. Default 4.
    pub restart_after: u32,
    /// Longest time between a held candidate and the sample that confirms it, seconds.
    /// Default 0.1 (ten samples at 100 Hz).
    pub max_candidate_age: f64,
    /// Sample period assumed until a sensor's own is measured, seconds. Default 0.01
    /// (the DMP's 100 Hz).
    pub nominal_period: f64,
}

impl Default for GateSettings {
    fn default() -> Self {
        GateSettings {
            enabled: true,
            max_rate_dps: 4000.0,
            max_accel_dps2: 10_000.0,
            noise_deg: 0.3,
            restart_after: 4,
            max_candidate_age: 0.1,
            nominal_period: 0.01,
        }
    }
}

impl GateSettings {
    /// Every sample passes.
    pub fn disabled() -> Self {
        GateSettings {
            enabled: false,
            ..GateSettings::default()
        }
    }
}

/// Where one sample sits on its sensor's clock.
#[derive(Clone, Copy, Debug)]
struct Stamp {
    /// Host time of arrival, seconds.
    host: f64,
    device_us: Option<u32>,
    sequence: Option<u8>,
    /// Index of the sample slot on this track (every line of the sensor counts one).
    slot: u64,
}

#[derive(Clone, Copy, Debug)]
struct Observation {
    q: Quat,
    at: Stamp,
}

/// Slots counted before the period estimate is refreshed.
const PERIOD_BLOCK: u64 = 50;
/// Shortest and longest plausible sample periods, seconds.
const PERIOD_RANGE: (f64, f64) = (2e-4, 1.0);
/// Velocities are only trusted (and predicted from) over at most this many slots.
const MAX_VELOCITY_SLOTS: u64 = 3;

/// The gate's memory of one sensor id.
#[derive(Clone, Debug)]
struct Track {
    id: SensorId,
    /// Last accepted sample.
    last: Option<Observation>,
    /// Angular velocity (world frame, rotation vector per slot) and the slots it was
    /// measured over, from the last two accepted samples.
    velocity: Option<(Vec3, u64)>,
    /// The most recent rejected or held sample.
    candidate: Option<Candidate>,
    rejected_run: u32,
    /// Slots seen on this track (samples and lines rejected by the decoder).
    slots: u64,
    period: f64,
    block: Option<(f64, u64)>,
}

impl Track {
    fn new(id: SensorId, period: f64) -> Self {
        Track {
            id,
            last: None,
            velocity: None,
            candidate: None,
            rejected_run: 0,
            slots: 0,
            period,
            block: None,
        }
    }

    /// Counts one slot at `host` time and refreshes the period estimate every block.
    fn tick(&mut self, host: f64) {
        self.slots += 1;
        match self.block {
            None => self.block = Some((host, self.slots)),
            Some((t0, s0)) if self.slots - s0 >= PERIOD_BLOCK => {
                let p = (host - t0) / (self.slots - s0) as f64;
                // A block with an outage in it says nothing about the period.
                if (PERIOD_RANGE.0..=PERIOD_RANGE.1).contains(&p) && host - t0 < 2.0 {
                    self.period = p;
                }
                self.block = Some((host, self.slots));
            }
            Some(_) => {}
        }
    }

    /// Seconds and sample slots from `from` to `to` on this sensor's clock, and whether
    /// the slot count is certain (sequence numbers, or host time that agrees with it).
    fn elapsed(&self, from: &Stamp, to: &Stamp) -> (f64, u64, bool) {
        let mut slots = (to.slot - from.slot).max(1);
        let mut certain = true;
        if let (Some(a), Some(b)) = (from.sequence, to.sequence) {
            slots = match b.wrapping_sub(a) {
                0 => 256,
                n => u64::from(n),
            };
        }
        let by_slots = slots as f64 * self.period;
        let host = (to.host - from.host).max(0.0);
        let device = match (from.device_us, to.device_us) {
            // A frozen or jumping device clock is no clock: fall back to the host's.
            (Some(a), Some(b)) if (1..10_000_000).contains(&b.wrapping_sub(a)) => {
                Some(f64::from(b.wrapping_sub(a)) * 1e-6)
            }
            _ => None,
        };
        let seconds = device.unwrap_or(by_slots.max(host));
        // Text has no sequence numbers: lines lost with their sensor letter (two lines run
        // together, an outage) show only as more host time than the slots counted.
        if from.sequence.is_none() && host > by_slots + 0.6 * self.period + SLOT_JITTER {
            slots = slots.max((host / self.period).round() as u64);
            certain = false;
        }
        (seconds, slots, certain)
    }
}

/// Host-time jitter of a line's arrival allowed before a slot count is doubted, seconds.
const SLOT_JITTER: f64 = 0.002;

/// Angle between two orientations, radians (q and −q are the same orientation).
fn angle(a: Quat, b: Quat) -> f32 {
    2.0 * a.dot(b).abs().min(1.0).acos()
}

/// Whether `a` and `b` are at most `limit` radians apart. Same answer as
/// `angle(a, b) <= limit`, without the arc cosine in the common case (close orientations):
/// cos(h) ≤ 1 − h²/2 + h⁴/24 for every h.
fn within(a: Quat, b: Quat, limit: f32) -> bool {
    if limit >= core::f32::consts::PI {
        return true;
    }
    let d = a.dot(b).abs();
    let h = 0.5 * limit;
    let h2 = h * h;
    d >= 1.0 - 0.5 * h2 + h2 * h2 / 24.0 || angle(a, b) <= limit
}

/// The rotation taking `from` to `to` in the world frame, as a rotation vector.
fn world_turn(from: Quat, to: Quat) -> Vec3 {
    let d = to * from.conjugate();
    let d = if d.w < 0.0 { -d } else { d };
    d.to_scaled_axis()
}

/// What the gate decided about one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Plausible: pass it on.
    Accepted,
    /// Implausible, for this reason: counted, not passed on.
    Rejected(DecodeErrorKind),
    /// One of a new sensor id's first samples, withheld until enough agree. Not counted
    /// yet: if the sensor is confirmed they were its first samples, if not they are
    /// counted as [`DecodeErrorKind::Unconfirmed`] then (see [`Judgement::abandoned`]).
    Held,
}

/// The gate's answer for one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Judgement {
    /// About this sample.
    pub verdict: Verdict,
    /// Earlier held samples of the same id that this one showed to be implausible (they
    /// never got confirmed); counted as [`DecodeErrorKind::Unconfirmed`].
    pub abandoned: u32,
}

/// The gates of one link: a track per sensor id, and the rejections they counted.
#[derive(Clone, Debug)]
pub struct PlausibilityGate {
    settings: GateSettings,
    tracks: Vec<Track>,
    errors: ErrorCounts,
}

impl PlausibilityGate {
    /// A gate that has seen nothing yet.
    pub fn new(settings: GateSettings) -> Self {
        PlausibilityGate {
            settings,
            tracks: Vec::new(),
            errors: ErrorCounts::default(),
        }
    }

    /// Its limits.
    pub fn settings(&self) -> &GateSettings {
        &self.settings
    }

    /// Rejections so far, by kind.
    pub fn errors(&self) -> &ErrorCounts {
        &self.errors
    }

    fn track(&mut self, id: SensorId) -> &mut Track {
        let i = match self.tracks.iter().position(|t| t.id == id) {
            Some(i) => i,
            None => {
                self.tracks
                    .push(Track::new(id, self.settings.nominal_period));
                self.tracks.len() - 1
            }
        };
        &mut self.tracks[i]
    }

    /// A line of `sensor` that the decoder rejected arrived at `host_time`: it still took
    /// a sample slot (the next sample is one slot further on).
    pub fn note_lost(&mut self, sensor: SensorId, host_time: f64) {
        if self.settings.enabled
            && let Some(t) = self.tracks.iter_mut().find(|t| t.id == sensor)
        {
            t.tick(host_time);
        }
    }

    /// Judges one decoded sample that arrived at `host_time` (seconds, any monotonic
    /// origin). `precision` is its rounding half-width (see
    /// [`StreamDecoder::feed_with_precision`]). Samples without an orientation pass.
    pub fn check(&mut self, sample: &DecodedSample, precision: f32, host_time: f64) -> Judgement {
        let pass = Judgement {
            verdict: Verdict::Accepted,
            abandoned: 0,
        };
        let Payload::Orientation(q) = sample.payload else {
            return pass;
        };
        if !self.settings.enabled {
            return pass;
        }
        let s = self.settings;
        let track = self.track(sample.sensor);
        track.tick(host_time);
        let now = Observation {
            q,
            at: Stamp {
                host: host_time,
                device_us: sample.device_time_us,
                sequence: sample.sequence,
                slot: track.slots,
            },
        };
        let judgement = judge(track, now, precision, &s);
        if let Verdict::Rejected(kind) = judgement.verdict {
            self.errors.add(kind);
        }
        for _ in 0..judgement.abandoned {
            self.errors.add(DecodeErrorKind::Unconfirmed);
        }
        judgement
    }
}

/// A rejected or held sample kept to see whether the next ones agree with it.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    held: Observation,
    /// Samples before it that agreed, one after the other.
    agreeing: u32,
    /// Samples of this chain withheld without being counted (a new sensor's first ones).
    uncounted: u32,
}

/// How many standard deviations of the sensors' white noise the gates allow: the 3-D
/// noise of a comparison exceeds it about once in 7000 (a chi distribution with three
/// degrees of freedom), so a clean stream loses about that to noise alone.
pub const NOISE_BOUND: f32 = 4.5;

/// The three gates and the recovery for one sample of `track`.
fn judge(track: &mut Track, now: Observation, precision: f32, s: &GateSettings) -> Judgement {
    // A bound on one sample's rounding (4 components, each ± half a unit: at most
    // 2·‖e‖ ≤ 4·precision radians) and the noise's standard deviation per axis.
    let rounding = 4.0 * precision;
    let sigma = s.noise_deg.max(0.0).to_radians();
    // Half the allowance between two samples (the rate gate and the candidates' chain
    // allow twice this): one rounding, and half of NOISE_BOUND times their difference's
    // noise, √2 σ per axis.
    let per_sample = rounding + NOISE_BOUND * core::f32::consts::FRAC_1_SQRT_2 * sigma;
    let max_rate = s.max_rate_dps.to_radians();
    let max_accel = s.max_accel_dps2.to_radians();
    let Some(last) = track.last else {
        // A new sensor id: three in a row must agree before any is passed on.
        let (confirmed, abandoned) = chain(track, now, per_sample, max_rate, s, 2, true);
        return Judgement {
            verdict: if confirmed {
                Verdict::Accepted
            } else {
                Verdict::Held
            },
            abandoned,
        };
    };
    let (dt, slots, certain) = track.elapsed(&last.at, &now.at);
    let verdict = if !within(now.q, last.q, 2.0 * per_sample + max_rate * dt as f32) {
        Err(DecodeErrorKind::TooFast)
    } else {
        match track.velocity {
            Some((v, v_slots)) if certain && slots <= MAX_VELOCITY_SLOTS => {
                let predicted = Quat::from_scaled_axis(v * slots as f32) * last.q;
                let r = slots as f32 / v_slots as f32;
                let dt_v = v_slots as f64 * track.period;
                let motion = max_accel * (dt * (dt + dt_v) / 2.0) as f32;
                // The prediction extrapolates two samples: `now − (1 + r)·last + r·prev`
                // carries three samples' rounding with those weights (at worst
                // (2 + 2r) times one sample's bound, all at their limit and aligned;
                // allowed here: (1 + r) times, the same 4.0° at r = 1 that two-decimal
                // text had before, 4.1°) and noise of σ·√(1 + (1 + r)² + r²) per axis.
                let rounding = rounding * (1.0 + r);
                let noise = NOISE_BOUND * sigma * (1.0 + (1.0 + r).powi(2) + r * r).sqrt();
                if !within(now.q, predicted, rounding.hypot(noise) + motion) {
                    Err(DecodeErrorKind::OffPath)
                } else {
                    Ok(())
                }
            }
            _ => Ok(()),
        }
    };
    let verdict = match verdict {
        Ok(()) => {
            accept(track, now, certain.then_some((last, slots)));
            Verdict::Accepted
        }
        // Two rejected samples in a row that agree with each other outvote the reference.
        Err(_) if chain(track, now, per_sample, max_rate, s, 1, false).0 => Verdict::Accepted,
        Err(kind) => {
            track.rejected_run += 1;
            if track.rejected_run >= s.restart_after {
                accept(track, now, None);
                Verdict::Accepted
            } else {
                Verdict::Rejected(kind)
            }
        }
    };
    Judgement {
        verdict,
        abandoned: 0,
    }
}

/// Makes `now` the reference; the velocity comes from `previous` when it is recent.
fn accept(track: &mut Track, now: Observation, previous: Option<(Observation, u64)>) {
    track.velocity = previous
        .filter(|&(_, slots)| slots <= MAX_VELOCITY_SLOTS)
        .map(|(p, slots)| (world_turn(p.q, now.q) / slots as f32, slots));
    track.last = Some(now);
    track.candidate = None;
    track.rejected_run = 0;
}

/// Does `now` agree with the held candidate (rate gate between them, soon after it)? With
/// `needed` agreements in a row the track restarts from `now` (returns `true`); otherwise
/// `now` becomes the candidate (`uncounted`: it is withheld, not counted). Also returns how
/// many withheld samples of a broken chain are now known to be implausible.
fn chain(
    track: &mut Track,
    now: Observation,
    per_sample: f32,
    max_rate: f32,
    s: &GateSettings,
    needed: u32,
    uncounted: bool,
) -> (bool, u32) {
    let mut abandoned = 0;
    let mut agreeing = 0;
    if let Some(c) = track.candidate {
        let (dt, slots, certain) = track.elapsed(&c.held.at, &now.at);
        let agrees = dt <= s.max_candidate_age
            && within(now.q, c.held.q, 2.0 * per_sample + max_rate * dt as f32);
        if agrees && c.agreeing + 1 >= needed {
            accept(track, now, certain.then_some((c.held, slots)));
            return (true, 0);
        }
        if agrees {
            agreeing = c.agreeing + 1;
        } else {
            abandoned = c.uncounted;
        }
    }
    let carried = match track.candidate {
        Some(c) if agreeing > 0 => c.uncounted,
        _ => 0,
    };
    track.candidate = Some(Candidate {
        held: now,
        agreeing,
        uncounted: carried + u32::from(uncounted),
    });
    (false, abandoned)
}

/// A decoder and the gates behind it: what a live link runs. Decoder rejections and gate
/// rejections reach the sink as errors alike, each with its kind.
#[derive(Debug)]
pub struct GatedDecoder {
    decoder: StreamDecoder,
    gate: PlausibilityGate,
}

impl GatedDecoder {
    /// A decoder for `protocol` with gates set by `settings`.
    pub fn new(protocol: Protocol, settings: GateSettings) -> Self {
        GatedDecoder {
            decoder: StreamDecoder::new(protocol),
            gate: PlausibilityGate::new(settings),
        }
    }

    /// Feeds bytes that arrived at `host_time` (seconds, any monotonic origin); `sink` gets
    /// every accepted sample and every rejection, in order. A new sensor's first samples
    /// are withheld until confirmed (see [`Verdict::Held`]).
    pub fn feed(
        &mut self,
        bytes: &[u8],
        host_time: f64,
        mut sink: impl FnMut(Result<DecodedSample, DecodeError>),
    ) {
        let gate = &mut self.gate;
        self.decoder
            .feed_with_precision(bytes, |result| match result {
                Ok((sample, precision)) => {
                    let judgement = gate.check(&sample, precision, host_time);
                    let rejected = |kind| DecodeError {
                        kind,
                        sensor: Some(sample.sensor),
                    };
                    for _ in 0..judgement.abandoned {
                        sink(Err(rejected(DecodeErrorKind::Unconfirmed)));
                    }
                    match judgement.verdict {
                        Verdict::Accepted => sink(Ok(sample)),
                        Verdict::Rejected(kind) => sink(Err(rejected(kind))),
                        Verdict::Held => {}
                    }
                }
                Err(e) => {
                    if let Some(id) = e.sensor {
                        gate.note_lost(id, host_time);
                    }
                    sink(Err(e))
                }
            });
    }

    /// Every rejection so far, decoder and gates, by kind.
    pub fn errors(&self) -> ErrorCounts {
        let mut all = *self.decoder.errors();
        all.merge(self.gate.errors());
        all
    }

    /// Forgets a partial line or frame (after a reconnect); the gates keep their tracks
    /// (the first samples after an outage are judged with the time that passed).
    pub fn reset_partial(&mut self) {
        self.decoder.reset_partial();
    }

    /// The gates.
    pub fn gate(&self) -> &PlausibilityGate {
        &self.gate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{binary, text};
    use glam::EulerRot;

    const M: SensorId = SensorId(b'm');

    /// What a link delivered: accepted orientations (with their index) and rejections.
    #[derive(Default)]
    struct Seen {
        accepted: Vec<(usize, Quat)>,
        rejected: Vec<(usize, DecodeErrorKind)>,
    }

    /// Feeds one text line per orientation at `times`, to one gated decoder.
    fn run_text(lines: &[(SensorId, Quat, f64)]) -> (Seen, ErrorCounts) {
        let mut d = GatedDecoder::new(Protocol::Text, GateSettings::default());
        let mut seen = Seen::default();
        for (i, &(id, q, t)) in lines.iter().enumerate() {
            let mut wire = Vec::new();
            text::encode_line(id, q, 2, &mut wire);
            d.feed(&wire, t, |r| match r {
                Ok(s) => {
                    let Payload::Orientation(q) = s.payload else {
                        panic!()
                    };
                    seen.accepted.push((i, q))
                }
                Err(e) => seen.rejected.push((i, e.kind)),
            });
        }
        (seen, d.errors())
    }

    /// A sensor turning about a tilted axis: angle(t) in radians.
    fn motion(rate_hz: f64, n: usize, angle: impl Fn(f64) -> f64) -> Vec<(SensorId, Quat, f64)> {
        let start = Quat::from_euler(EulerRot::YXZ, 0.4, -0.3, 0.2);
        let axis = glam::Vec3::new(0.3, 1.0, -0.2).normalize();
        (0..n)
            .map(|k| {
                let t = k as f64 / rate_hz;
                (M, Quat::from_axis_angle(axis, angle(t) as f32) * start, t)
            })
            .collect()
    }

    #[test]
    fn the_fastest_human_turns_are_accepted_after_two_held_samples() {
        for rate in [100.0, 200.0] {
            // 3500 °/s, steady: a pitcher's forearm; faster than the gyro's full scale.
            let lines = motion(rate, 300, |t| 3500f64.to_radians() * t);
            let (seen, errors) = run_text(&lines);
            assert_eq!(errors.total(), 0, "{rate} Hz: {:?}", seen.rejected);
            assert_eq!(seen.accepted.len(), 298, "{rate} Hz");
            assert_eq!(seen.accepted[0].0, 2, "the first two are withheld");
        }
    }

    #[test]
    fn speeding_up_and_stopping_at_human_accelerations_is_accepted() {
        // 30 000 °/s² up to 2500 °/s (83 ms), hold, then stop as hard: a punch or kick.
        let a = 30_000f64.to_radians();
        let v = 2500f64.to_radians();
        let ramp = v / a;
        let angle = move |t: f64| {
            let t = t - 0.2;
            if t < 0.0 {
                0.0
            } else if t < ramp {
                0.5 * a * t * t
            } else if t < ramp + 0.1 {
                0.5 * a * ramp * ramp + v * (t - ramp)
            } else {
                let u = (t - ramp - 0.1).min(ramp);
                0.5 * a * ramp * ramp + v * 0.1 + v * u - 0.5 * a * u * u
            }
        };
        for rate in [100.0, 200.0] {
            let (seen, errors) = run_text(&motion(rate, (rate * 0.8) as usize, angle));
            assert_eq!(errors.total(), 0, "{rate} Hz: {:?}", seen.rejected);
        }
    }

    #[test]
    fn flipped_digits_that_keep_the_norm_are_rejected_at_rest() {
        // At rest, components small enough that `0.1x` → `0.0x` keeps a unit norm.
        let q = Quat::from_xyzw(0.10, 0.05, 0.98, 0.15).normalize();
        let mut wire = Vec::new();
        text::encode_line(M, q, 2, &mut wire);
        assert_eq!(
            String::from_utf8(wire.clone()).unwrap(),
            "m0.15;0.10;0.05;0.98\r\n"
        );
        let mut d = GatedDecoder::new(Protocol::Text, GateSettings::default());
        let mut out = Vec::new();
        for k in 0..40 {
            let t = k as f64 * 0.01;
            let bytes: &[u8] = match k {
                // One bit each: `1`→`0` in x (0.10 → 0.00: 11.5°), `5`→`1` in w (4.6°),
                // `0`→`8` in x (9.2°, after a good line in the same read).
                20 => b"m0.15;0.00;0.05;0.98\r\n",
                25 => b"m0.11;0.10;0.05;0.98\r\n",
                30 => b"m0.15;0.10;0.05;0.98\r\nm0.15;0.18;0.05;0.98\r\n",
                _ => &wire,
            };
            d.feed(bytes, t, |r| out.push((k, r)));
        }
        let rejected: Vec<_> = out
            .iter()
            .filter_map(|(k, r)| r.err().map(|e| (*k, e.kind)))
            .collect();
        use DecodeErrorKind::OffPath;
        // The 11.5° and 9.2° flips are rejected and the next sample passes. The 4.6° flip
        // is within what the gate must allow for noise and acceleration at 100 Hz: it
        // passes, 4.6° off, and the velocity it implies costs the next sample; the one
        // after agrees with that and restarts the gate.
        assert_eq!(rejected, vec![(20, OffPath), (26, OffPath), (30, OffPath)]);
        let (_, passed) = out.iter().find(|(k, _)| *k == 25).unwrap();
        let Payload::Orientation(got) = passed.unwrap().payload else {
            panic!()
        };
        assert!((angle(got, q).to_degrees() - 4.6).abs() < 0.3);
        // The first two lines were withheld until confirmed, everything else passed.
        assert_eq!(out.len(), 41 - 2);
        assert_eq!(d.errors().get(OffPath), 3);
        assert_eq!(d.errors().total(), 3);
    }

    #[test]
    fn a_jump_no_segment_can_make_is_too_fast_but_after_an_outage_it_is_motion() {
        let at_rest = Quat::from_rotation_y(0.3);
        let turned = Quat::from_rotation_x(1.2) * at_rest; // 69° away
        let mut lines: Vec<_> = (0..10).map(|k| (M, at_rest, k as f64 * 0.01)).collect();
        lines.push((M, turned, 0.10)); // 69° in 10 ms: 6900 °/s
        lines.extend((11..20).map(|k| (M, at_rest, k as f64 * 0.01)));
        // Silent for half a second (an outage), then turned: 69° in 0.5 s is a normal turn.
        lines.extend((0..10).map(|k| (M, turned, 0.69 + k as f64 * 0.01)));
        let (seen, errors) = run_text(&lines);
        assert_eq!(seen.rejected, vec![(10, DecodeErrorKind::TooFast)]);
        assert_eq!(errors.total(), 1);
        assert_eq!(seen.accepted.len(), lines.len() - 3);
    }

    #[test]
    fn a_sensor_is_never_stuck_on_a_bad_reference_or_a_real_jump() {
        // The sensor is re-strapped (a real 90° step, no outage): the first sample after
        // the step is rejected, the second agrees with it and restarts the gate.
        let a = Quat::from_rotation_z(0.2);
        let b = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2) * a;
        let mut lines: Vec<_> = (0..20).map(|k| (M, a, k as f64 * 0.01)).collect();
        lines.extend((20..40).map(|k| (M, b, k as f64 * 0.01)));
        let (seen, _) = run_text(&lines);
        assert_eq!(seen.rejected, vec![(20, DecodeErrorKind::TooFast)]);
        assert_eq!(seen.accepted.len(), 40 - 2 - 1);
        // Garbage that never agrees with itself (131° between consecutive samples, 115°
        // from the reference): the gate restarts on the fourth.
        let mut lines: Vec<_> = (0..10).map(|k| (M, a, k as f64 * 0.01)).collect();
        for k in 10..14 {
            let wild = Quat::from_rotation_x(if k % 2 == 0 { 2.0 } else { -2.0 });
            lines.push((M, wild, k as f64 * 0.01));
        }
        let (seen, _) = run_text(&lines);
        assert_eq!(seen.rejected.len(), 3);
        assert_eq!(seen.accepted.last().unwrap().0, 13, "restarted on the 4th");
    }

    #[test]
    fn a_flipped_id_letter_never_becomes_a_sensor() {
        let q = Quat::from_rotation_y(0.5);
        let mut lines = Vec::new();
        for k in 0..300 {
            let t = k as f64 * 0.01;
            // Every 50th line of `m` arrives as `l` (0x6D → 0x6C).
            let id = if k % 50 == 25 { SensorId(b'l') } else { M };
            lines.push((id, q, t));
        }
        let (seen, errors) = run_text(&lines);
        assert!(seen.accepted.iter().all(|&(i, _)| lines[i].0 == M));
        // Six phantom lines: five proven unconfirmed by the next one, the last still held.
        assert_eq!(errors.get(DecodeErrorKind::Unconfirmed), 5);
        assert_eq!(seen.accepted.len(), 300 - 6 - 2);
    }

    #[test]
    fn bunched_arrivals_do_not_look_like_fast_turns() {
        // Bluetooth delivers 5 lines at once every 50 ms; the sensor turns at 1500 °/s.
        let mut lines = motion(100.0, 200, |t| 1500f64.to_radians() * t);
        for (k, l) in lines.iter_mut().enumerate() {
            l.2 = (k / 5) as f64 * 0.05 + 0.05;
        }
        let (seen, errors) = run_text(&lines);
        assert_eq!(errors.total(), 0, "{:?}", seen.rejected);
    }

    #[test]
    fn binary_frames_are_gated_on_the_device_clock() {
        let mut d = GatedDecoder::new(Protocol::Binary, GateSettings::default());
        let mut out = Vec::new();
        let q0 = Quat::from_rotation_z(0.4);
        let mut feed = |seq: u8, t_us: u32, q: Quat, host: f64| {
            let mut wire = Vec::new();
            binary::encode_frame(
                &DecodedSample {
                    sensor: M,
                    sequence: Some(seq),
                    device_time_us: Some(t_us),
                    payload: Payload::Orientation(q),
                },
                &mut wire,
            );
            d.feed(&wire, host, |r| {
                out.push((seq, r.map(|_| ()).map_err(|e| e.kind)))
            });
        };
        // 200 Hz at rest; a frame that passed the CRC with a 20° glitch; a 300 ms outage
        // (sequence and device clock jump) after which the sensor is 60° further on. The
        // host reads everything in one burst (same host time): only the device clock tells.
        for k in 0..20u8 {
            let q = if k == 12 {
                Quat::from_rotation_x(0.35) * q0
            } else {
                q0
            };
            feed(k, u32::from(k) * 5000, q, 1.0);
        }
        let q1 = Quat::from_rotation_x(1.05) * q0;
        for k in 80..90u8 {
            feed(k, u32::from(k) * 5000, q1, 1.0);
        }
        let rejected: Vec<_> = out.iter().filter(|(_, r)| r.is_err()).collect();
        assert_eq!(rejected, vec![&(12, Err(DecodeErrorKind::OffPath))]);
        assert_eq!(out.iter().filter(|(_, r)| r.is_ok()).count(), 30 - 2 - 1);
    }

    #[test]
    fn the_quick_closeness_test_agrees_with_the_angle() {
        let a = Quat::from_euler(EulerRot::YXZ, 0.3, -1.1, 2.0);
        for i in 0..2000 {
            let turn = i as f32 * 0.0017;
            let b = Quat::from_axis_angle(glam::Vec3::new(0.6, -0.8, 0.0), turn) * a;
            for limit in [0.01f32, 0.05, 0.2, 0.7, 1.5, 3.0, 3.2] {
                assert_eq!(within(a, b, limit), angle(a, b) <= limit, "{turn} {limit}");
                assert_eq!(within(a, -b, limit), angle(a, b) <= limit);
            }
        }
    }

    #[test]
    fn disabled_gates_pass_everything_decoded() {
        let mut d = GatedDecoder::new(Protocol::Text, GateSettings::disabled());
        let mut n = 0;
        d.feed(
            b"m1.00;0.00;0.00;0.00\nm0.00;1.00;0.00;0.00\nl0.00;0.00;1.00;0.00\n",
            0.0,
            |r| n += usize::from(r.is_ok()),
        );
        assert_eq!(n, 3);
    }
}
