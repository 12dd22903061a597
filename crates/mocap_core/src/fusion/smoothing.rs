//! Adaptive smoothing of a fused sensor's orientation stream: steady where the sensor is
//! still or slow, no lag where it moves fast.
//!
//! A fused sensor (the MPU-6050's DMP) reports orientations with sample-to-sample noise
//! (the simulated suit's 0.3° per axis, white). Through the chain of a leg that noise
//! shakes a foot by millimetres every sample: a planted foot jitters on the floor and a
//! hanging one trembles. A fixed low-pass would steady it and make every fast movement
//! lag. [`OrientationSmoother`] does what the "1 € filter" of Casiez, Roussel and Vogel
//! (CHI 2012) does for positions, on the rotation group: its cutoff frequency rises with
//! how fast the sensor turns, so slow motion is smoothed hard and fast motion passes.
//! And it smooths only as hard as the sensor is noisy:
//!
//! 1. **Noise.** White noise of σ per axis changes the turn from one reading to the next
//!    by `3√2·σ` (RMS) every step, smooth motion only by its angular acceleration times
//!    Δt²; the running mean square of that change
//!    ([`SmoothingSettings::noise_cutoff_hz`], about half a second) measures σ
//!    ([`OrientationSmoother::noise_deg`]). It starts at 0: the first readings pass as
//!    they are.
//! 2. **Rate.** The sensor's turning rate `r` (rad/s) is how fast a lightly low-passed
//!    copy of the stream ([`SmoothingSettings::motion_cutoff_hz`], 5 Hz) turns, itself
//!    low-passed at [`SmoothingSettings::rate_cutoff_hz`]: measured on the readings
//!    themselves, 0.3° of noise alone would read as 0.9 rad/s and keep the cutoff high;
//!    on the copy it reads as 0.2 rad/s.
//! 3. **Cutoff** `f = f_min + speed_gain · max(0, r − floor)`, rising by 120 Hz per
//!    rad/s. For noise at [`SmoothingSettings::reference_noise_deg`] (0.3°) the minimum
//!    `f_min` is [`SmoothingSettings::min_cutoff_hz`] (1 Hz) and the floor
//!    [`SmoothingSettings::rate_floor`] (0.2 rad/s, what that noise shows, so a still
//!    sensor's cutoff stays within a few hertz of its minimum); for a
//!    quieter sensor, `n` times the reference (`n < 1`), the minimum is divided and the
//!    floor multiplied by `n`, so a quiet sensor is barely smoothed and a noiseless one
//!    not at all. A noisier measure leaves them as they are: jerky motion and glitches
//!    raise it too, and smoothing them harder would make them lag.
//! 4. **Output.** It moves from the last output towards the reading by the first-order
//!    low-pass gain `α = 1 / (1 + 1 / (2π f Δt))` (a normalised lerp, which for these
//!    steps is a slerp without its trigonometry).
//!
//! Frames: the stream's own (`sensor → sensor-world`). Blending two orientations
//! commutes with turning both by the same rotation on either side, so smoothing the
//! sensor's orientation smooths its segment's world rotation (actor space) the same way,
//! whatever the mounting and calibration.
//!
//! A gap in the stream (more than [`MAX_STEP_S`] since the last reading, or a clock that
//! went back) starts afresh from the next reading; readings that arrive together (a
//! link's burst, the same time) each count as one sample period; readings that are not
//! finite unit quaternions are passed on unchanged (whoever consumes them refuses them)
//! and leave the state untouched.
//!
//! ```
//! use mocap_core::fusion::smoothing::{OrientationSmoother, SmoothingSettings};
//! use mocap_core::glam::Quat;
//!
//! // A still sensor whose readings jitter by ±0.4° about x, 100 times a second.
//! let mut s = OrientationSmoother::new(SmoothingSettings::default());
//! let jitter = |k: u32| Quat::from_rotation_x(0.4f32.to_radians() * if k.is_multiple_of(2) { 1.0 } else { -1.0 });
//! let mut out = Quat::IDENTITY;
//! for k in 0..200 {
//!     out = s.smooth(f64::from(k) * 0.01, jitter(k));
//! }
//! // It has measured the jitter and holds still.
//! assert!(s.noise_deg() > 0.3);
//! assert!(out.angle_between(Quat::IDENTITY) < 0.05f32.to_radians());
//!
//! // A sensor without noise turning steadily passes (to within 2 % of one step's turn).
//! let mut s = OrientationSmoother::new(SmoothingSettings::default());
//! let turning = |k: u32| Quat::from_rotation_y(0.01 * k as f32);
//! for k in 0..200 {
//!     out = s.smooth(f64::from(k) * 0.01, turning(k));
//! }
//! assert!(out.angle_between(turning(199)) < 0.1f32.to_radians());
//! ```

use crate::frames::same_hemisphere;
use core::f32::consts::TAU;
use core::fmt;
use core::str::FromStr;
use glam::Quat;

/// Longest time step between two readings that is still smoothed across, seconds; a
/// longer gap (an outage) starts afresh.
pub const MAX_STEP_S: f64 = 0.5;

/// Whether fused orientations are smoothed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SmoothingMode {
    /// The adaptive low-pass of the [module docs](self).
    #[default]
    Adaptive,
    /// Readings pass unchanged.
    Off,
}

impl SmoothingMode {
    /// The name used on the command line (`adaptive`, `off`).
    pub fn name(self) -> &'static str {
        match self {
            SmoothingMode::Adaptive => "adaptive",
            SmoothingMode::Off => "off",
        }
    }
}

impl fmt::Display for SmoothingMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A smoothing mode name that is not `adaptive` or `off`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown smoothing `{0}` (one of: adaptive, off)")]
pub struct UnknownSmoothingMode(pub String);

impl FromStr for SmoothingMode {
    type Err = UnknownSmoothingMode;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "adaptive" => Ok(SmoothingMode::Adaptive),
            "off" => Ok(SmoothingMode::Off),
            other => Err(UnknownSmoothingMode(other.to_owned())),
        }
    }
}

/// Tuning of the [`OrientationSmoother`]: the minimum cutoff and the rate floor are for
/// readings with [`SmoothingSettings::reference_noise_deg`] of noise (the simulated DMP's
/// 0.3° at 100 Hz) and scale with the noise measured; see docs/FUSION.md for what they
/// were measured on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothingSettings {
    /// Adaptive or off.
    pub mode: SmoothingMode,
    /// Cutoff while the sensor is still or slow, Hz, for readings with the reference
    /// noise.
    pub min_cutoff_hz: f32,
    /// How much the cutoff rises with the turning rate above the floor, Hz per rad/s.
    pub speed_gain: f32,
    /// Turning rate the reference noise alone shows (on the low-passed copy), rad/s:
    /// below it the cutoff stays at its minimum.
    pub rate_floor: f32,
    /// Cutoff of the low-passed copy of the stream whose turning is the rate, Hz.
    pub motion_cutoff_hz: f32,
    /// Cutoff of the turning-rate estimate, Hz.
    pub rate_cutoff_hz: f32,
    /// The readings' noise that `min_cutoff_hz` and `rate_floor` are for, degrees (σ per
    /// axis): with the noise measured at `n < 1` times this, the minimum cutoff is
    /// divided and the floor multiplied by `n` (above it they stay).
    pub reference_noise_deg: f32,
    /// Cutoff of the running noise measurement, Hz.
    pub noise_cutoff_hz: f32,
}

impl Default for SmoothingSettings {
    fn default() -> Self {
        SmoothingSettings::ADAPTIVE
    }
}

impl SmoothingSettings {
    /// The defaults: adaptive, tuned for a DMP's readings at 100 Hz.
    pub const ADAPTIVE: SmoothingSettings = SmoothingSettings {
        mode: SmoothingMode::Adaptive,
        min_cutoff_hz: 1.0,
        speed_gain: 120.0,
        rate_floor: 0.2,
        motion_cutoff_hz: 5.0,
        rate_cutoff_hz: 5.0,
        reference_noise_deg: 0.3,
        noise_cutoff_hz: 0.3,
    };

    /// Readings pass unchanged.
    pub const OFF: SmoothingSettings = SmoothingSettings {
        mode: SmoothingMode::Off,
        ..SmoothingSettings::ADAPTIVE
    };
}

/// The adaptive smoother of one sensor's orientation stream. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientationSmoother {
    settings: SmoothingSettings,
    /// Time of the last valid reading, seconds, and the last output.
    last: Option<(f64, Quat)>,
    /// Low-passed turning rate, rad/s.
    rate: f32,
    /// Running mean of the intervals between readings, seconds.
    period: Option<f64>,
    /// The lightly low-passed stream the turning rate is measured on.
    motion: Option<Quat>,
    /// The last reading and the one before it (each in the hemisphere of the next).
    reading: Option<(Quat, Option<Quat>)>,
    /// The readings' noise variance per axis, rad²: the running mean of the squared
    /// second difference of the readings, over 18.
    noise_sq: f32,
    /// Whether `noise_sq` has been updated since the smoother started.
    noise_measured: bool,
    /// The sample period the fixed gains below were computed for, and those gains (the
    /// motion copy's, the rate's, the noise measurement's).
    gains: (f32, [f32; 3]),
}

/// First-order low-pass gain for cutoff `hz` over a step of `dt` seconds.
fn gain(hz: f32, dt: f32) -> f32 {
    let x = TAU * hz.max(0.0) * dt;
    x / (1.0 + x)
}

impl OrientationSmoother {
    /// A smoother that has seen nothing yet.
    pub fn new(settings: SmoothingSettings) -> OrientationSmoother {
        OrientationSmoother {
            settings,
            last: None,
            rate: 0.0,
            period: None,
            motion: None,
            reading: None,
            noise_sq: 0.0,
            noise_measured: false,
            gains: (0.0, [0.0; 3]),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &SmoothingSettings {
        &self.settings
    }

    /// The low-passed turning rate the cutoff follows, rad/s.
    pub fn rate(&self) -> f32 {
        self.rate
    }

    /// The readings' noise as measured so far, degrees (σ per axis); 0 before three
    /// readings.
    pub fn noise_deg(&self) -> f32 {
        self.noise_sq.sqrt().to_degrees()
    }

    /// Whether the noise has been measured yet (three readings in a row, no gap).
    pub fn noise_measured(&self) -> bool {
        self.noise_measured
    }

    /// Forgets the stream: the next reading passes as it is.
    pub fn reset(&mut self) {
        self.last = None;
        self.rate = 0.0;
        self.period = None;
        self.motion = None;
        self.reading = None;
        self.noise_sq = 0.0;
        self.noise_measured = false;
        self.gains = (0.0, [0.0; 3]);
    }

    /// The smoothed orientation for `reading` taken at `time` seconds (the stream's own
    /// clock; readings in time order). Every call is one new reading: readings that
    /// arrive together (the same time, a link's burst) each count as one sample period.
    pub fn smooth(&mut self, time: f64, reading: Quat) -> Quat {
        if self.settings.mode == SmoothingMode::Off {
            return reading;
        }
        if !(time.is_finite()
            && reading.is_finite()
            && (reading.length_squared() - 1.0).abs() < 0.1)
        {
            return reading;
        }
        let reading = unit(reading);
        let Some((t, previous)) = self
            .last
            .filter(|&(t, _)| (0.0..=MAX_STEP_S).contains(&(time - t)))
        else {
            // The first reading, or one after a gap or a clock jump back: start here.
            self.last = Some((time, reading));
            self.rate = 0.0;
            self.motion = None;
            self.reading = Some((reading, None));
            return reading;
        };
        // The sample period: the running mean of the intervals, zeros of a burst included,
        // so a burst's readings are spread over the time their sensor took them in.
        let interval = time - t;
        self.period = match self.period {
            None if interval > 0.0 => Some(interval),
            None => None,
            Some(p) => Some(p + PERIOD_SMOOTHING * (interval - p)),
        };
        let dt = self.period.unwrap_or(DEFAULT_PERIOD_S).max(1e-4) as f32;
        let s = &self.settings;
        // The fixed cutoffs' gains, computed again only when the period moves by 1 %.
        if (dt - self.gains.0).abs() > 0.01 * dt {
            let fixed = [s.motion_cutoff_hz, s.rate_cutoff_hz, s.noise_cutoff_hz];
            self.gains = (dt, fixed.map(|hz| gain(hz, dt)));
        }
        let [motion_gain, rate_gain, noise_gain] = self.gains.1;
        let reading = same_hemisphere(reading, previous);
        // The readings' noise: white noise of σ per axis makes the turn from one reading to
        // the next change by 3√2·σ (RMS) every step; smooth motion changes it by its
        // angular acceleration times Δt², far less. For these small turns that change is
        // twice the second difference of the readings as 4-vectors.
        if let Some((last, before)) = self.reading {
            let last = same_hemisphere(last, reading);
            if let Some(before) = before {
                let before = same_hemisphere(before, last);
                let change_sq = 4.0 * (reading - last * 2.0 + before).length_squared();
                self.noise_sq += noise_gain * (change_sq / 18.0 - self.noise_sq);
                self.noise_measured = true;
            }
            self.reading = Some((reading, Some(last)));
        }
        // The floor and the minimum cutoff are for the reference noise: scaled to the
        // noise measured, a quieter sensor is smoothed less (not at all without noise).
        // None is smoothed harder: what raises the measure above the reference is as
        // likely motion (a jerk, a glitch in the readings) as noise.
        let reference = s.reference_noise_deg.max(1e-3).to_radians();
        let ratio = if self.noise_sq >= reference * reference {
            1.0
        } else {
            self.noise_sq.sqrt() / reference
        };
        let floor = s.rate_floor * ratio;
        let min_cutoff = (s.min_cutoff_hz / ratio.max(1e-3)).min(MAX_CUTOFF_HZ);
        // The turning rate, from a lightly low-passed copy of the stream (the noise
        // moves it a quarter as much per step as it moves the readings).
        let motion = same_hemisphere(self.motion.unwrap_or(previous), reading);
        let moved = blend(motion, reading, motion_gain);
        self.motion = Some(moved);
        let step_rate = turn(motion, moved) / dt;
        self.rate += rate_gain * (step_rate - self.rate);
        let cutoff = min_cutoff + s.speed_gain.max(0.0) * (self.rate - floor).max(0.0);
        let out = blend(previous, reading, gain(cutoff, dt));
        self.last = Some((time, out));
        out
    }
}

/// From `a` towards `b` (same hemisphere) by `t`: a normalised lerp. The steps are small
/// (a fraction of one sample's turn), where it is a slerp to within a part in a thousand
/// of the angle, without its trigonometry.
fn blend(a: Quat, b: Quat, t: f32) -> Quat {
    unit(a * (1.0 - t) + b * t)
}

/// `q` scaled to unit length. Nearly unit (a small blend's result, a reading with four
/// decimals): one Newton step of the inverse square root, `q · (3 − |q|²) / 2`, which
/// leaves `|q|²` within 1e-6 of 1 there; otherwise a true normalisation.
fn unit(q: Quat) -> Quat {
    let n = q.length_squared();
    if (n - 1.0).abs() < 1e-3 {
        q * (1.5 - 0.5 * n)
    } else {
        q.normalize()
    }
}

/// The angle from `a` to `b` (same hemisphere) from the chord between them as 4-vectors,
/// `4·sin(θ/4)`, radians: within 0.3 % of the angle below 0.5 rad, which is more than the
/// copy turns in one step.
fn turn(a: Quat, b: Quat) -> f32 {
    2.0 * (b - a).length()
}

/// Highest cutoff the minimum is raised to for a quiet sensor, Hz: far above any sample
/// rate, so the output is the reading to within 2 % of one step at 100 Hz.
const MAX_CUTOFF_HZ: f32 = 1000.0;

/// Weight of each new interval in the running mean sample period.
const PERIOD_SMOOTHING: f64 = 0.05;

/// Sample period assumed until two readings at different times were seen, seconds.
const DEFAULT_PERIOD_S: f64 = 0.01;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SimRng;
    use glam::Vec3;

    const DT: f64 = 0.01;

    /// Mean angle (degrees) between `f(k)` and what the smoother makes of it with
    /// `noise_deg` of white noise per axis added, over `n` readings after the first
    /// second (the smoother and the noise settled).
    fn mean_error(
        settings: SmoothingSettings,
        noise_deg: f32,
        n: usize,
        f: impl Fn(f64) -> Quat,
    ) -> f32 {
        let mut s = OrientationSmoother::new(settings);
        let mut rng = SimRng::new(5);
        let mut sum = 0.0;
        let mut count = 0;
        for k in 0..n {
            let t = k as f64 * DT;
            let truth = f(t);
            let noise = Quat::from_scaled_axis(rng.normal_vec3(noise_deg.to_radians()));
            let out = s.smooth(t, truth * noise);
            if t >= 1.0 {
                sum += out.angle_between(truth).to_degrees();
                count += 1;
            }
        }
        sum / count as f32
    }

    #[test]
    fn a_still_sensor_is_steadied_and_a_fast_one_does_not_lag() {
        let still = |_: f64| Quat::from_rotation_y(0.3);
        // 0.3° of white noise per axis: a reading is 0.48° off on average. Smoothed, a
        // still sensor is about a third of that (0.17°).
        let raw = mean_error(SmoothingSettings::OFF, 0.3, 1000, still);
        let smoothed = mean_error(SmoothingSettings::default(), 0.3, 1000, still);
        assert!((0.4..0.55).contains(&raw), "{raw}");
        assert!(smoothed < 0.4 * raw, "still: {smoothed}° against {raw}°");
        // An arm swinging at 1 Hz through ±60° (peak 6.6 rad/s) with that noise: the
        // cutoff rises with the rate, so it is no worse off than unsmoothed...
        let swing = |t: f64| Quat::from_rotation_x(60f32.to_radians() * (TAU * t as f32).sin());
        let raw = mean_error(SmoothingSettings::OFF, 0.3, 500, swing);
        let smoothed = mean_error(SmoothingSettings::default(), 0.3, 500, swing);
        assert!(smoothed < raw + 0.3, "swing: {smoothed}° against {raw}°");
        // ...where a fixed low-pass (the minimum cutoff alone) trails by tens of degrees.
        let fixed = SmoothingSettings {
            speed_gain: 0.0,
            ..SmoothingSettings::default()
        };
        let fixed_lag = mean_error(fixed, 0.3, 500, swing);
        assert!(
            fixed_lag > 10.0,
            "fixed low-pass: {fixed_lag}°, adaptive {smoothed}°"
        );
    }

    #[test]
    fn the_smoothing_follows_the_noise_measured() {
        let still = |_: f64| Quat::from_rotation_y(0.3);
        let swing = |t: f64| Quat::from_rotation_x(60f32.to_radians() * (TAU * t as f32).sin());
        // The measured noise is the readings' σ per axis.
        for sigma in [0.05f32, 0.3, 1.0] {
            let mut s = OrientationSmoother::new(SmoothingSettings::default());
            let mut rng = SimRng::new(9);
            for k in 0..500 {
                let noise = Quat::from_scaled_axis(rng.normal_vec3(sigma.to_radians()));
                s.smooth(k as f64 * DT, still(0.0) * noise);
            }
            let measured = s.noise_deg();
            assert!(
                (measured / sigma - 1.0).abs() < 0.15,
                "{sigma}°: measured {measured}°"
            );
        }
        // Exact readings are barely smoothed (the swing's own angular acceleration reads
        // as 0.05° of noise at its ends): the swinging arm lags by under a tenth of a
        // degree.
        let lag = mean_error(SmoothingSettings::default(), 0.0, 500, swing);
        assert!(lag < 0.15, "exact swing: {lag}°");
        // A quiet sensor (0.05°) is smoothed, but less than a noisy one: it stays within
        // a fraction of its noise of the truth, and a fraction of a degree when moving.
        let raw = mean_error(SmoothingSettings::OFF, 0.05, 1000, still);
        let smoothed = mean_error(SmoothingSettings::default(), 0.05, 1000, still);
        assert!(
            smoothed < 0.6 * raw,
            "quiet, still: {smoothed}° against {raw}°"
        );
        let moving = mean_error(SmoothingSettings::default(), 0.05, 500, swing);
        assert!(moving < 0.2, "quiet, swinging: {moving}°");
    }

    /// `s` after 2 s of a still sensor whose readings jitter by ±0.4° about x (readings at
    /// 0, 0.01, … 1.99 s).
    fn jittered(mut s: OrientationSmoother) -> OrientationSmoother {
        for k in 0..200u32 {
            let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
            s.smooth(
                f64::from(k) * DT,
                Quat::from_rotation_x(0.4f32.to_radians() * sign),
            );
        }
        s
    }

    #[test]
    fn off_passes_readings_and_gaps_and_bad_readings_start_afresh() {
        let mut off = OrientationSmoother::new(SmoothingSettings::OFF);
        let q = Quat::from_rotation_z(1.0);
        assert_eq!(off.smooth(0.0, Quat::IDENTITY), Quat::IDENTITY);
        assert_eq!(off.smooth(0.01, q), q);

        // A smoother that has seen 2 s of a still sensor jittering by ±0.4°: a small
        // step is followed only partly.
        let mut s = jittered(OrientationSmoother::new(SmoothingSettings::default()));
        let q = Quat::from_rotation_z(0.02);
        let partly = s.smooth(2.0, q);
        assert!(partly.angle_between(q) > 0.005, "{partly}");
        // Readings that arrive together each count as one sample period: a burst of
        // the same reading moves the output as far as readings 10 ms apart would.
        let mut burst = s;
        let mut spaced = s;
        let (a, b) = (spaced.smooth(2.01, q), burst.smooth(2.0, q));
        let (a2, b2) = (spaced.smooth(2.02, q), burst.smooth(2.0, q));
        assert!(
            a.angle_between(b) < 1e-3 && a2.angle_between(b2) < 1e-3,
            "{a2} {b2}"
        );
        assert!(b2.angle_between(q) < b.angle_between(q));
        // A NaN reading passes through for the consumer to refuse and changes nothing.
        let nan = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
        assert!(s.smooth(0.02, nan).is_nan());
        let next = s.smooth(2.01, q);
        assert!(next.angle_between(q) < partly.angle_between(q));
        // After a gap longer than MAX_STEP_S the reading is taken as it is.
        assert_eq!(s.smooth(2.01 + MAX_STEP_S + 0.01, q), q);
        s.reset();
        assert_eq!(s.smooth(1.0, Quat::IDENTITY), Quat::IDENTITY);
        // Earlier than the last reading (a clock jump back): also afresh.
        let r = Quat::from_axis_angle(Vec3::X, 0.5);
        assert_eq!(s.smooth(0.5, r), r);
        // The sign of a reading does not matter (q and −q are one orientation).
        let mut a = OrientationSmoother::new(SmoothingSettings::default());
        let mut b = a;
        a.smooth(0.0, Quat::IDENTITY);
        b.smooth(0.0, Quat::IDENTITY);
        let x = a.smooth(0.01, q);
        let y = b.smooth(0.01, -q);
        assert!(x.dot(y).abs() > 1.0 - 1e-6, "{x} {y}");
        assert_eq!("adaptive".parse(), Ok(SmoothingMode::Adaptive));
        assert_eq!("off".parse(), Ok(SmoothingMode::Off));
        assert!("lowpass".parse::<SmoothingMode>().is_err());
    }
}
