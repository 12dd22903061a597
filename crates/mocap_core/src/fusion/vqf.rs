//! A VQF-class filter: our own implementation of the method of D. Laidig and T. Seel, "VQF:
//! Highly accurate IMU orientation estimation with bias estimation and magnetic disturbance
//! rejection", Information Fusion 91, 2023.
//!
//! ## The idea
//! The orientation is split into three factors, `sensor → earth = Rz(δ) · C · G`:
//! * `G`, **strapdown integration** of the bias-corrected gyroscope: sensor → a quasi-inertial
//!   frame that drifts only slowly (with the residual bias).
//! * `C`, the **inclination correction** (quasi-inertial → 6D earth). The accelerometer reading is
//!   rotated into the quasi-inertial frame with `G` and low-pass filtered there (second-order
//!   Butterworth, time constant `tau_acc`). In that frame gravity is constant while the sensor
//!   moves, so the filter removes the sensor's own accelerations without lagging behind its
//!   rotation. Each sample, `C` is updated so the filtered vector points straight up.
//! * `Rz(δ)`, the **heading correction** (6D earth → ENU): the magnetometer reading is rotated into
//!   the 6D earth frame and its horizontal direction pulls δ towards north with a first-order
//!   filter of time constant `tau_mag`. Because it only ever turns about the vertical, the
//!   magnetometer can never disturb the inclination, and 6D and 9D outputs come from one filter.
//!
//! **Gyro bias** is a three-state Kalman filter. *At rest* (detected when the gyroscope and the
//! accelerometer stay within small thresholds of their own low-passed values for
//! `rest_min_time`), the low-passed gyroscope reading is a direct measurement of the bias.
//! *In motion*, the inclination correction itself is the measurement: a horizontal bias error
//! makes `G` drift, which `C` then has to undo, so the correction rate (low-passed like the
//! accelerometer) equals the low-passed rotation `R` times the bias error. The vertical component
//! is unobservable without the magnetometer and is pulled weakly to zero.
//!
//! **Magnetic disturbances** are detected from the field's norm and dip angle in the earth frame,
//! compared with a slowly adapted reference. While disturbed, the heading follows the gyroscope
//! alone (up to `mag_max_rejection_time`, then with a slowed correction); a different but
//! homogeneous field seen long enough while moving becomes the new reference.
//!
//! Frames and units: see [`crate::fusion`]; `orientation_9d` is sensor → ENU, `orientation_6d`
//! sensor → a Z-up frame of arbitrary heading. Internally everything is `f64`.

use super::fastmath;
use super::lowpass::Lowpass;
use super::{CheckedSample, FusionError, FusionMode, OrientationFilter};
use glam::{DMat3, DQuat, DVec3};

/// Tuning of [`Vqf`]. Angles in degrees and rates in °/s, as they are easiest to think about.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VqfParams {
    /// Time constant (s) of the accelerometer low-pass in the quasi-inertial frame.
    pub tau_acc: f64,
    /// Time constant (s) of the magnetometer heading correction.
    pub tau_mag: f64,
    /// Estimate gyro bias from the inclination correction during motion.
    pub motion_bias: bool,
    /// Detect rest and estimate gyro bias from the resting gyroscope.
    pub rest_bias: bool,
    /// Detect magnetic disturbances and suspend the heading correction during them.
    pub mag_rejection: bool,
    /// Initial bias uncertainty (standard deviation), °/s.
    pub bias_sigma_init: f64,
    /// Time (s) in which the bias uncertainty grows by 0.1 °/s without measurements.
    pub bias_forgetting_time: f64,
    /// Largest bias believed possible, °/s: limits the estimate and each measurement error.
    pub bias_clip: f64,
    /// Converged bias uncertainty during motion, °/s (smaller: trusts motion updates more).
    pub bias_sigma_motion: f64,
    /// How far, per axis, the bias the integration removes may be from what the last
    /// rest measured, °/s (a rest that brought the estimate's standard deviation within
    /// the reach, or within twice `bias_sigma_rest`; infinite: no limit, only
    /// `bias_clip`). What motion learns beyond it is kept aside
    /// ([`Vqf::learned_bias`]), and the next rest is detected near it too, so a bias that
    /// really moved is found again. Before the first rest, and with `rest_bias` off,
    /// nothing limits it: motion is then all there is to learn from. A negative reach is
    /// 0: the bias stays what the last rest measured while the sensor moves.
    pub motion_bias_reach: f64,
    /// Relative weight of the pull of the unobservable vertical bias to zero during motion.
    pub bias_vertical_forgetting: f64,
    /// Interval (s) between bias-estimator updates. The estimator works on signals low-passed
    /// with `tau_acc` (seconds), so updating it every few samples from block averages loses
    /// nothing measurable and saves most of its cost; 0 updates every sample.
    pub bias_update_interval: f64,
    /// Converged bias uncertainty at rest, °/s.
    pub bias_sigma_rest: f64,
    /// How long (s) the signals must be steady before rest is detected.
    pub rest_min_time: f64,
    /// Time constant (s) of the low-passes rest detection compares against.
    pub rest_filter_tau: f64,
    /// Gyroscope deviation allowed at rest, °/s.
    pub rest_gyro_threshold: f64,
    /// At rest the low-passed gyroscope must also be within three standard deviations (per
    /// axis) of the bias estimate, and at least within this, °/s.
    pub rest_bias_floor: f64,
    /// Accelerometer deviation allowed at rest, m/s².
    pub rest_accel_threshold: f64,
    /// Time constant (s) smoothing the field norm and dip before disturbance checks (≤ 0: off).
    pub mag_current_tau: f64,
    /// Time constant (s) of the adaptation of the undisturbed-field reference.
    pub mag_ref_tau: f64,
    /// Allowed relative deviation of the field norm from the reference.
    pub mag_norm_threshold: f64,
    /// Allowed deviation of the dip angle from the reference, degrees.
    pub mag_dip_threshold: f64,
    /// Time (s) of steady, moving observation after which a new field is accepted.
    pub mag_new_time: f64,
    /// As `mag_new_time`, for the very first reference.
    pub mag_new_first_time: f64,
    /// Minimum turn rate (°/s) for time to count towards accepting a new field.
    pub mag_new_min_gyro: f64,
    /// Time (s) within thresholds before the field counts as undisturbed again.
    pub mag_min_undisturbed_time: f64,
    /// Longest (s) the heading correction is fully suspended during a disturbance.
    pub mag_max_rejection_time: f64,
    /// Factor by which the heading correction is slowed after `mag_max_rejection_time`.
    pub mag_rejection_factor: f64,
}

impl Default for VqfParams {
    /// Values tuned on the 20 BROAD trials (see docs/FUSION.md).
    fn default() -> Self {
        VqfParams {
            tau_acc: 3.0,
            tau_mag: 15.0,
            motion_bias: true,
            rest_bias: true,
            mag_rejection: true,
            bias_sigma_init: 0.5,
            bias_forgetting_time: 100.0,
            bias_clip: 2.0,
            bias_sigma_motion: 0.05,
            motion_bias_reach: f64::INFINITY,
            bias_vertical_forgetting: 1e-4,
            bias_update_interval: 0.02,
            bias_sigma_rest: 0.03,
            rest_min_time: 1.5,
            rest_filter_tau: 0.5,
            rest_gyro_threshold: 2.0,
            rest_bias_floor: 0.2,
            rest_accel_threshold: 0.5,
            mag_current_tau: 0.05,
            mag_ref_tau: 20.0,
            mag_norm_threshold: 0.1,
            mag_dip_threshold: 10.0,
            mag_new_time: 20.0,
            mag_new_first_time: 5.0,
            mag_new_min_gyro: 20.0,
            mag_min_undisturbed_time: 0.5,
            mag_max_rejection_time: 60.0,
            mag_rejection_factor: 2.0,
        }
    }
}

impl VqfParams {
    /// The parameters host fusion uses for a body-worn suit: the defaults, with the
    /// motion bias estimate trusting the inclination correction less
    /// (`bias_sigma_motion` 0.2 °/s instead of 0.05), and the bias it removes kept within
    /// 0.1 °/s per axis of what the last rest measured (`motion_bias_reach`). Limbs in sustained dynamic
    /// motion (a dance) keep accelerations in the low-passed accelerometer that the
    /// motion update reads as bias: on the simulated suit looping a CMU dance the default
    /// parameters let the bias estimates wander 0.5–1 °/s within three minutes (heading
    /// errors of 20–45°); the weaker trust keeps them within 0.06 °/s for ten minutes,
    /// but over an hour they wander off again and take the body apart (docs/DRIFT.md), which
    /// the reach stops. On BROAD (hand-held, slow) the weaker trust costs 0.03° of
    /// inclination (see docs/FUSION.md).
    pub fn body_worn() -> Self {
        VqfParams {
            bias_sigma_motion: 0.2,
            motion_bias_reach: 0.1,
            ..VqfParams::default()
        }
    }
}

/// A rest anchors [`VqfParams::motion_bias_reach`] once the bias estimate's standard
/// deviation is within the reach or within this many times `bias_sigma_rest` (what a
/// long rest converges to).
const ANCHORING_SIGMAS: f64 = 2.0;

/// Quantities derived from the parameters for one sampling interval.
#[derive(Clone, Copy, Debug)]
struct Gains {
    /// Sampling interval they were computed for, s.
    dt: f64,
    /// Heading correction gain per sample.
    k_mag: f64,
    /// Field reference adaptation gain per sample.
    k_mag_ref: f64,
    /// Bias covariance growth per sample, (rad/s)².
    bias_v: f64,
    /// Bias covariance ceiling, (rad/s)².
    bias_p0: f64,
    /// Samples per bias-estimator update.
    block_samples: u32,
    /// Measurement variances, (rad/s)², for one sample.
    w_motion: f64,
    w_vertical: f64,
    w_rest: f64,
}

/// First-order low-pass gain for time constant `tau` at interval `dt`.
fn gain_from_tau(tau: f64, dt: f64) -> f64 {
    if tau <= 0.0 {
        1.0
    } else {
        1.0 - (-dt / tau).exp()
    }
}

impl Gains {
    fn new(p: &VqfParams, dt: f64) -> Self {
        let dps = |v: f64| v.to_radians();
        let bias_v = dps(0.1).powi(2) * dt / p.bias_forgetting_time;
        // Measurement variance that makes a scalar Kalman filter with process noise `bias_v`
        // converge to posterior variance `s²`: W = s⁴/V + s².
        let converged = |sigma: f64| {
            let s2 = dps(sigma).powi(2);
            s2 * s2 / bias_v + s2
        };
        let w_motion = converged(p.bias_sigma_motion);
        Gains {
            dt,
            block_samples: ((p.bias_update_interval / dt).round() as u32).max(1),
            k_mag: gain_from_tau(p.tau_mag, dt),
            k_mag_ref: gain_from_tau(p.mag_ref_tau, dt),
            bias_v,
            bias_p0: dps(p.bias_sigma_init).powi(2),
            w_motion,
            w_vertical: w_motion / p.bias_vertical_forgetting.max(1e-10),
            w_rest: converged(p.bias_sigma_rest),
        }
    }
}

/// Rest detection from the deviation of gyro and accelerometer from their own low-passes.
#[derive(Clone, Copy, Debug)]
struct RestDetector {
    gyro_lp: Lowpass<3>,
    accel_lp: Lowpass<3>,
    steady_time: f64,
    at_rest: bool,
}

/// Accelerometer samples gathered since the last bias-estimator update.
#[derive(Clone, Copy, Debug, Default)]
struct BiasBlock {
    samples: u32,
    time: f64,
    /// Sum of the per-sample inclination corrections (earth x, y; rad), with the sign that
    /// makes `sum / time` the drift rate the gyro bias error causes.
    drift: [f64; 2],
}

/// Magnetic field monitor: reference and candidate norm/dip, disturbance timers.
#[derive(Clone, Copy, Debug)]
struct MagMonitor {
    norm_dip_lp: Lowpass<2>,
    /// Reference field norm (0 until the first one is accepted) and dip angle (rad).
    ref_norm: f64,
    ref_dip: f64,
    /// A candidate for a new reference and how long (moving) it has held.
    cand_norm: f64,
    cand_dip: f64,
    cand_time: f64,
    undisturbed_time: f64,
    reject_time: f64,
    disturbed: bool,
}

/// The VQF-class orientation filter. See the [module documentation](self).
#[derive(Clone, Debug)]
pub struct Vqf {
    mode: FusionMode,
    params: VqfParams,
    gains: Gains,
    /// Running mean of the time step, to notice a changed sampling rate.
    dt_mean: f64,
    initialised: bool,
    /// Strapdown integration, sensor → quasi-inertial.
    gyro_quat: DQuat,
    /// Inclination correction, quasi-inertial → 6D earth.
    incl_quat: DQuat,
    /// Heading offset δ, 6D earth → ENU, rad.
    delta: f64,
    accel_lp: Lowpass<3>,
    /// The gyro bias the integration removes: the estimator's state, kept within
    /// `motion_bias_reach` of the last rest's estimate after each motion update.
    bias: DVec3,
    /// The same updates (the same gains, from `bias_p`) without the reach: what motion
    /// alone learned. A rest is detected near it too, and goes on from whichever of the
    /// two the still gyro agrees with.
    learned_bias: DVec3,
    /// The estimate after the last rest update that measured the bias well (`None`
    /// before the first): `bias` stays within `motion_bias_reach` of it.
    rest_anchor: Option<DVec3>,
    bias_p: DMat3,
    block: BiasBlock,
    /// Low-passed rotation matrix (column-major) and low-passed horizontal `R·bias`, both
    /// sampled once per bias update.
    rot_lp: Lowpass<9>,
    rot_bias_lp: Lowpass<2>,
    rest: RestDetector,
    mag: MagMonitor,
    /// Heading gain floor 1/N for the first samples (fast start), 0 once past `tau_mag`.
    k_mag_start: f64,
}

/// Nominal interval used until the first sample tells the real one.
const DEFAULT_DT: f64 = 0.01;

impl Vqf {
    /// A filter with default parameters.
    pub fn new(mode: FusionMode) -> Self {
        Self::with_params(mode, VqfParams::default())
    }

    /// A filter with the given parameters.
    pub fn with_params(mode: FusionMode, params: VqfParams) -> Self {
        Self::fresh(mode, params, DEFAULT_DT)
    }

    /// A filter that has seen no sample, designed for interval `dt`.
    fn fresh(mode: FusionMode, p: VqfParams, dt: f64) -> Self {
        let gains = Gains::new(&p, dt);
        let block_dt = dt * f64::from(gains.block_samples);
        Vqf {
            mode,
            params: p,
            gains,
            dt_mean: dt,
            initialised: false,
            gyro_quat: DQuat::IDENTITY,
            incl_quat: DQuat::IDENTITY,
            delta: 0.0,
            accel_lp: Lowpass::new(p.tau_acc, dt),
            bias: DVec3::ZERO,
            learned_bias: DVec3::ZERO,
            rest_anchor: None,
            bias_p: DMat3::from_diagonal(DVec3::splat(p.bias_sigma_init.to_radians().powi(2))),
            block: BiasBlock::default(),
            rot_lp: Lowpass::new(p.tau_acc, block_dt),
            rot_bias_lp: Lowpass::new(p.tau_acc, block_dt),
            rest: RestDetector {
                gyro_lp: Lowpass::new(p.rest_filter_tau, dt),
                accel_lp: Lowpass::new(p.rest_filter_tau, dt),
                steady_time: 0.0,
                at_rest: false,
            },
            mag: MagMonitor {
                norm_dip_lp: Lowpass::new(p.mag_current_tau.max(1e-9), dt),
                ref_norm: 0.0,
                ref_dip: 0.0,
                cand_norm: -1.0,
                cand_dip: 0.0,
                cand_time: 0.0,
                undisturbed_time: 0.0,
                reject_time: 0.0,
                disturbed: false,
            },
            k_mag_start: 1.0,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &VqfParams {
        &self.params
    }

    /// Sensor → Z-up earth of arbitrary heading (gyroscope + accelerometer only).
    pub fn orientation_6d(&self) -> DQuat {
        self.incl_quat * self.gyro_quat
    }

    /// Sensor → ENU (all three sensors); equals the 6D output turned by δ about the vertical.
    pub fn orientation_9d(&self) -> DQuat {
        DQuat::from_rotation_z(self.delta) * self.orientation_6d()
    }

    /// Heading offset δ (rad) between the 6D earth frame and ENU.
    pub fn heading_offset(&self) -> f64 {
        self.delta
    }

    /// The gyroscope bias the integration removes, rad/s, sensor frame: the estimate,
    /// held within [`VqfParams::motion_bias_reach`] of the last rest's while moving.
    pub fn bias(&self) -> DVec3 {
        self.bias
    }

    /// What the bias estimator learned without the reach, rad/s, sensor frame; the same
    /// as [`Self::bias`] until the reach holds that back, and again after a rest.
    pub fn learned_bias(&self) -> DVec3 {
        self.learned_bias
    }

    /// Standard deviation (rad/s) of the bias estimate in its least certain direction (bounded
    /// above by the largest row sum of the covariance).
    pub fn bias_sigma(&self) -> f64 {
        let p = self.bias_p;
        let row = |i: usize| p.row(i).abs().element_sum();
        row(0).max(row(1)).max(row(2)).sqrt()
    }

    /// Whether the sensor is currently detected to be at rest.
    pub fn at_rest(&self) -> bool {
        self.rest.at_rest
    }

    /// Whether the magnetic field is currently regarded as disturbed.
    pub fn mag_disturbed(&self) -> bool {
        self.mag.disturbed
    }

    /// Redesigns every rate-dependent part when the mean time step drifted by more than 2 %.
    fn track_rate(&mut self, dt: f64) {
        self.dt_mean += 0.02 * (dt - self.dt_mean);
        if (self.dt_mean - self.gains.dt).abs() > 0.02 * self.gains.dt {
            self.retune(self.dt_mean);
        }
    }

    fn retune(&mut self, dt: f64) {
        self.gains = Gains::new(&self.params, dt);
        self.accel_lp.set_dt(dt);
        let block_dt = dt * f64::from(self.gains.block_samples);
        self.rot_lp.set_dt(block_dt);
        self.rot_bias_lp.set_dt(block_dt);
        self.rest.gyro_lp.set_dt(dt);
        self.rest.accel_lp.set_dt(dt);
        self.mag.norm_dip_lp.set_dt(dt);
    }

    /// Rest detection on the raw readings (before bias removal).
    fn detect_rest(&mut self, gyro: DVec3, accel: Option<DVec3>, dt: f64) {
        // Three standard deviations per axis, as a vector: 3·√3·σ.
        let allowed =
            (3.0 * 3f64.sqrt() * self.bias_sigma()).max(self.params.rest_bias_floor.to_radians());
        let (bias, learned) = (self.bias, self.learned_bias);
        let p = &self.params;
        let rest = &mut self.rest;
        let gyro_lp = DVec3::from_array(rest.gyro_lp.step(gyro.to_array(), dt));
        if !p.rest_bias {
            return;
        }
        let clip = p.bias_clip.to_radians();
        // A still gyroscope reads its bias: the low-passed reading must also be near the
        // current estimate, within what the estimate is still unsure of (three standard
        // deviations on each axis, at least `rest_bias_floor`). Without this a slow periodic sway (a
        // person standing) passes the steadiness test in one phase of every cycle, and its
        // rate there is taken for bias. Near the estimate the integration uses, or near
        // what the estimator learned beyond its reach: a bias that really moved while the
        // sensor never rested is found again at the next rest.
        let near = |b: DVec3| gyro_lp.distance_squared(b) < allowed * allowed;
        let mut steady = gyro.distance_squared(gyro_lp)
            < p.rest_gyro_threshold.to_radians().powi(2)
            && gyro_lp.abs().max_element() <= clip
            && (near(bias) || near(learned));
        if let Some(a) = accel {
            let accel_lp = DVec3::from_array(rest.accel_lp.step(a.to_array(), dt));
            steady &= a.distance_squared(accel_lp) < p.rest_accel_threshold.powi(2);
        }
        if steady {
            rest.steady_time += dt;
            rest.at_rest |= rest.steady_time >= p.rest_min_time;
        } else {
            rest.steady_time = 0.0;
            rest.at_rest = false;
        }
    }

    /// Inclination correction from one accelerometer sample; returns the normalised low-passed
    /// accelerometer direction in the 6D earth frame *before* this correction.
    fn correct_inclination(&mut self, accel: DVec3, dt: f64) -> DVec3 {
        let in_inertial = self.gyro_quat * accel;
        let filtered = DVec3::from_array(self.accel_lp.step(in_inertial.to_array(), dt));
        let up = (self.incl_quat * filtered).normalize_or(DVec3::Z);
        // Smallest rotation taking `up` to +Z: axis up × Z = (up.y, −up.x, 0), half-angle form.
        let w = ((up.z + 1.0) * 0.5).sqrt();
        let correction = if w > 1e-6 {
            DQuat::from_xyzw(0.5 * up.y / w, -0.5 * up.x / w, 0.0, w)
        } else {
            // Upside down: any half turn about a horizontal axis.
            DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0)
        };
        self.incl_quat = renormalise(correction * self.incl_quat);
        up
    }

    /// Collects one sample for the bias estimator and runs a Kalman step once per block;
    /// `up` is what [`Self::correct_inclination`] returned.
    fn estimate_bias(&mut self, up: Option<DVec3>, dt: f64) {
        let p = &self.params;
        let g = self.gains;
        if !(p.motion_bias || p.rest_bias) {
            return;
        }
        let Some(up) = up else { return };
        let b = &mut self.block;
        b.samples += 1;
        b.time += dt;
        // The correction turned the earth frame by ≈ (up.y, −up.x, 0) rad; the bias error
        // caused the opposite drift.
        b.drift[0] -= up.y;
        b.drift[1] += up.x;
        if b.samples < g.block_samples {
            return;
        }
        let BiasBlock {
            samples,
            time,
            drift,
        } = core::mem::take(b);
        let n = f64::from(samples);
        let clip = p.bias_clip.to_radians();
        // Low-pass the rotation and the rotated bias estimate like the accelerometer, so the
        // measurement and its model share the same delay.
        let rot = DMat3::from_quat(self.orientation_6d());
        let rb = rot * self.bias;
        let mut cols = [0.0; 9];
        rot.write_cols_to_slice(&mut cols);
        let rot_lp = DMat3::from_cols_slice(&self.rot_lp.step(cols, time));
        let [rbx, rby] = self.rot_bias_lp.step([rb.x, rb.y], time);
        // (measurement matrix, measurement, variance for the whole block)
        let at_rest = self.rest.at_rest && p.rest_bias;
        let (h, z, w) = if at_rest {
            let gyro_lp = DVec3::from_array(self.rest.gyro_lp.output());
            (DMat3::IDENTITY, gyro_lp, DVec3::splat(g.w_rest / n))
        } else if p.motion_bias {
            // Drift rate (earth frame, low-passed) = R_lp · (true bias − the bias
            // removed), to which the removed bias is added back: R_lp · true bias.
            let measured = DVec3::new(drift[0] / time + rbx, drift[1] / time + rby, 0.0);
            let w = DVec3::new(g.w_motion, g.w_motion, g.w_vertical) / n;
            (rot_lp, measured, w)
        } else {
            (DMat3::ZERO, DVec3::ZERO, DVec3::ZERO)
        };
        // Covariance grows with time (up to its ceiling), measured or not.
        for i in 0..3 {
            if self.bias_p.col(i)[i] < g.bias_p0 {
                self.bias_p.col_mut(i)[i] += n * g.bias_v;
            }
        }
        if w == DVec3::ZERO {
            return;
        }
        let pht = self.bias_p * h.transpose();
        let s = h * pht + DMat3::from_diagonal(w);
        let det = s.determinant();
        if !(det.is_finite() && det.abs() > 1e-300) {
            return;
        }
        let k = pht * s.inverse();
        self.bias_p -= k * pht.transpose();
        let limit = DVec3::splat(clip);
        let step = |b: DVec3| (b + k * (z - h * b).clamp(-limit, limit)).clamp(-limit, limit);
        let removed = step(self.bias);
        // (The same until the reach first holds the bias back.)
        let learned = if self.learned_bias == self.bias {
            removed
        } else {
            step(self.learned_bias)
        };
        // (A reach that is not a number limits nothing, as an infinite one.)
        let reach = p.motion_bias_reach.max(0.0).to_radians();
        if at_rest {
            // A rest measures the bias itself: of the bias removed and what motion learned
            // beyond the reach, the one the still gyro agrees with goes on as both.
            let nearer = if removed.distance(z) <= learned.distance(z) {
                removed
            } else {
                learned
            };
            (self.bias, self.learned_bias) = (nearer, nearer);
            // It anchors the reach once it knows the bias to within the reach, or as well
            // as a long rest does (its first moments, or a rest right after motion, do
            // not).
            let known = reach.max(ANCHORING_SIGMAS * p.bias_sigma_rest.to_radians());
            if self.bias_sigma() <= known {
                self.rest_anchor = Some(self.bias);
            }
        } else {
            (self.bias, self.learned_bias) = (removed, learned);
            if let Some(rest) = self.rest_anchor
                && p.motion_bias_reach < f64::INFINITY
            {
                let reach = DVec3::splat(reach);
                self.bias = self.bias.clamp(rest - reach, rest + reach);
            }
        }
    }

    /// Heading correction from one magnetometer sample.
    fn correct_heading(&mut self, mag: DVec3, dt: f64) {
        let m = self.orientation_6d() * mag;
        let p = &self.params;
        let g = self.gains;
        let mut k = g.k_mag;
        if p.mag_rejection {
            let norm = m.length();
            let mut nd = [norm, -fastmath::asin(m.z / norm)];
            if p.mag_current_tau > 0.0 {
                nd = self.mag.norm_dip_lp.step(nd, dt);
            }
            let [norm, dip] = nd;
            let gyro_lp = DVec3::from_array(self.rest.gyro_lp.output());
            let mm = &mut self.mag;
            let dip_th = p.mag_dip_threshold.to_radians();
            let near = |rn: f64, rd: f64| {
                (norm - rn).abs() < p.mag_norm_threshold * rn && (dip - rd).abs() < dip_th
            };
            if near(mm.ref_norm, mm.ref_dip) {
                mm.undisturbed_time += dt;
                if mm.undisturbed_time >= p.mag_min_undisturbed_time {
                    mm.disturbed = false;
                    mm.ref_norm += g.k_mag_ref * (norm - mm.ref_norm);
                    mm.ref_dip += g.k_mag_ref * (dip - mm.ref_dip);
                }
            } else {
                mm.undisturbed_time = 0.0;
                mm.disturbed = true;
            }
            // A steady field that differs from the reference may be a new homogeneous field.
            if near(mm.cand_norm, mm.cand_dip) {
                if gyro_lp.length() >= p.mag_new_min_gyro.to_radians() {
                    mm.cand_time += dt;
                }
                mm.cand_norm += g.k_mag_ref * (norm - mm.cand_norm);
                mm.cand_dip += g.k_mag_ref * (dip - mm.cand_dip);
                let needed = if mm.ref_norm == 0.0 {
                    p.mag_new_first_time
                } else {
                    p.mag_new_time
                };
                if mm.disturbed && mm.cand_time >= needed {
                    mm.ref_norm = mm.cand_norm;
                    mm.ref_dip = mm.cand_dip;
                    mm.disturbed = false;
                    mm.undisturbed_time = p.mag_min_undisturbed_time;
                }
            } else {
                mm.cand_time = 0.0;
                mm.cand_norm = norm;
                mm.cand_dip = dip;
            }
            if mm.disturbed {
                if mm.reject_time <= p.mag_max_rejection_time {
                    mm.reject_time += dt;
                    k = 0.0;
                } else {
                    k /= p.mag_rejection_factor;
                }
            } else {
                mm.reject_time = (mm.reject_time - p.mag_rejection_factor * dt).max(0.0);
            }
        }
        // Fast start: at least 1/N for the N-th sample until tau_mag has passed.
        if self.k_mag_start > 0.0 {
            k = k.max(self.k_mag_start);
            self.k_mag_start /= self.k_mag_start + 1.0;
            if self.k_mag_start * p.tau_mag < dt {
                self.k_mag_start = 0.0;
            }
        }
        // Heading of the field in the 6D frame, measured from north (+y) towards east (+x).
        let disagreement = wrap_pi(fastmath::atan2(m.x, m.y) - self.delta);
        self.delta = wrap_pi(self.delta + k * disagreement);
    }
}

/// `exp(ω·dt/2)`: the rotation by angle |ω|·dt about ω. Small steps (all but the most violent
/// motion) use a series that needs neither trigonometry nor a square root.
#[inline]
fn rotation_step(omega: DVec3, dt: f64) -> DQuat {
    let t2 = omega.length_squared() * dt * dt; // squared rotation angle θ²
    let (c, s) = if t2 < 0.01 {
        // cos(θ/2) and sin(θ/2)/θ to O(θ⁸): error about 1e-15 at θ = 0.1 rad.
        let c = 1.0 - t2 / 8.0 * (1.0 - t2 / 48.0 * (1.0 - t2 / 120.0));
        let s = 0.5 * (1.0 - t2 / 24.0 * (1.0 - t2 / 80.0 * (1.0 - t2 / 168.0)));
        (c, s * dt)
    } else {
        let t = t2.sqrt();
        let (sin, cos) = (0.5 * t).sin_cos();
        (cos, sin / t * dt)
    };
    DQuat::from_xyzw(omega.x * s, omega.y * s, omega.z * s, c)
}

/// Pulls an almost-unit quaternion back to unit length (first-order, no square root); exact
/// enough for the rounding drift of one product of unit quaternions.
#[inline]
fn renormalise(q: DQuat) -> DQuat {
    q * (1.5 - 0.5 * q.length_squared())
}

/// Wraps an angle to [−π, π].
fn wrap_pi(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    if a > PI {
        a - TAU
    } else if a < -PI {
        a + TAU
    } else {
        a
    }
}

impl OrientationFilter for Vqf {
    fn name(&self) -> &'static str {
        "vqf"
    }

    fn mode(&self) -> FusionMode {
        self.mode
    }

    fn update(
        &mut self,
        gyro: DVec3,
        accel: DVec3,
        mag: Option<DVec3>,
        dt: f64,
    ) -> Result<(), FusionError> {
        let s = CheckedSample::new(gyro, accel, mag, dt, self.mode.uses_mag())?;
        if !self.initialised {
            // The first interval sets the filter design; the first accelerometer sample then
            // aligns the inclination at once (the low-pass starts at its input).
            if s.accel.is_none() {
                return Ok(());
            }
            self.dt_mean = s.dt;
            self.retune(s.dt);
            self.initialised = true;
        } else {
            self.track_rate(s.dt);
        }
        self.detect_rest(s.gyro, s.accel, s.dt);
        self.gyro_quat = renormalise(self.gyro_quat * rotation_step(s.gyro - self.bias, s.dt));
        let up = s.accel.map(|a| self.correct_inclination(a, s.dt));
        self.estimate_bias(up, s.dt);
        if let Some(m) = s.mag {
            self.correct_heading(m, s.dt);
        }
        Ok(())
    }

    fn orientation_f64(&self) -> DQuat {
        match self.mode {
            FusionMode::SixAxis => self.orientation_6d(),
            FusionMode::NineAxis => self.orientation_9d(),
        }
    }

    fn reset(&mut self) {
        *self = Self::fresh(self.mode, self.params, self.gains.dt);
    }

    fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// The low-passed accelerometer (in the gyro-integrated frame, which the missed turn
    /// just tilted) starts again from the mean of the samples after the clip, so the
    /// inclination follows where gravity now is instead of sliding there over `tau_acc`.
    fn gyro_clipped(&mut self) {
        self.accel_lp.restart();
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support as ts;
    use super::*;

    fn make(mode: FusionMode) -> Box<dyn OrientationFilter> {
        Box::new(Vqf::new(mode))
    }

    #[test]
    fn static_sensor_converges() {
        ts::static_sensor_converges(make, 120.0);
    }

    #[test]
    fn constant_rotation_is_tracked() {
        ts::constant_rotation_is_tracked(make, 0.5);
    }

    #[test]
    fn heading_integrates_gyro() {
        ts::heading_integrates_gyro(make);
    }

    #[test]
    fn bad_samples_do_not_poison() {
        ts::bad_samples_do_not_poison(make);
    }

    #[test]
    fn rest_bias_converges_on_a_biased_gyro() {
        let bias = DVec3::new(0.5, -1.0, 0.8) * 1f64.to_radians(); // °/s-level bias
        let q = DQuat::from_rotation_x(0.6) * DQuat::from_rotation_z(1.0);
        let (_, a, m) = ts::readings(q, DVec3::ZERO);
        let mut f = Vqf::new(FusionMode::NineAxis);
        let dt = 0.005;
        for _ in 0..(20.0 / dt) as usize {
            f.update(bias, a, m, dt).unwrap();
        }
        assert!(f.at_rest());
        let err = (f.bias() - bias).length().to_degrees();
        assert!(err < 0.02, "bias error {err} °/s");
        // With the bias removed the 6D heading stops drifting.
        let before = f.orientation_6d();
        for _ in 0..(10.0 / dt) as usize {
            f.update(bias, a, m, dt).unwrap();
        }
        let drift = ts::total_deg(f.orientation_6d(), before);
        assert!(drift < 0.2, "heading drift {drift}° in 10 s");
    }

    /// Still for 5 s (the bias is learned at rest), then a slow sway like a person
    /// standing: about a horizontal axis, 2.5 s leaning at 1.5 °/s, 1 s back at 3.75 °/s.
    /// The slow phase is steady enough to pass the steadiness test; its rate must not be
    /// taken for bias.
    fn sway_bias_error(params: VqfParams) -> f64 {
        let bias = DVec3::new(0.7, -0.4, 0.3).to_array().map(f64::to_radians);
        let bias = DVec3::from_array(bias);
        let mut f = Vqf::with_params(FusionMode::SixAxis, params);
        let dt = 0.01;
        let at = |t: f64| {
            let phase = (t - 5.0).max(0.0) % 3.5;
            let lean = if phase < 2.5 {
                1.5 * phase
            } else {
                3.75 - 3.75 * (phase - 2.5)
            };
            DQuat::from_rotation_x(0.2) * DQuat::from_rotation_y(lean.to_radians())
        };
        for i in 0..(65.0 / dt) as usize {
            let t = i as f64 * dt;
            let rate = (at(t).inverse() * at(t + dt)).to_scaled_axis() / dt;
            let (_, a, _) = ts::readings(at(t), rate);
            f.update(rate + bias, a, None, dt).unwrap();
        }
        // The horizontal part in the earth frame (the vertical one cannot be seen).
        let err = f.orientation_6d() * (f.bias() - bias);
        err.truncate().length().to_degrees()
    }

    #[test]
    fn a_slow_sway_is_not_taken_for_bias() {
        let err = sway_bias_error(VqfParams::default());
        // Without the check against the bias estimate (a floor so wide it never
        // binds) the sway's rate leaks into the estimate.
        let loose = sway_bias_error(VqfParams {
            rest_bias_floor: 100.0,
            ..VqfParams::default()
        });
        println!(
            "horizontal bias error after the sway: {err:.3} °/s (without the check {loose:.3} °/s)"
        );
        assert!(err < 0.05, "bias error {err} °/s");
        assert!(loose > 2.0 * err, "{loose} vs {err}");
    }

    /// Turns the sensor about all three axes for `seconds` (200 Hz) from level, its gyro
    /// reading `bias` (rad/s) too much; where it ends up.
    fn turn_with_bias(f: &mut Vqf, bias: DVec3, seconds: f64) -> DQuat {
        let dt = 0.005;
        let mut truth = DQuat::IDENTITY;
        for i in 0..(seconds / dt) as usize {
            let t = i as f64 * dt;
            let rate = DVec3::new(0.3 * (0.7 * t).sin(), 0.4 * (0.5 * t).cos(), 0.6);
            let (g, a, _) = ts::readings(truth, rate);
            f.update(g + bias, a, None, dt).unwrap();
            truth = (truth * DQuat::from_scaled_axis(rate * dt)).normalize();
        }
        truth
    }

    /// Holds the sensor still at `q` for `seconds` (200 Hz), its gyro reading `bias`.
    fn rest_with_bias(f: &mut Vqf, q: DQuat, bias: DVec3, seconds: f64) {
        let (g, a, _) = ts::readings(q, DVec3::ZERO);
        for _ in 0..(seconds / 0.005) as usize {
            f.update(g + bias, a, None, 0.005).unwrap();
        }
    }

    #[test]
    fn motion_bias_is_learned_while_turning() {
        // Turning continuously (never at rest) with a horizontal bias: the inclination
        // correction must teach the bias estimator.
        let bias = DVec3::new(1.0, -0.7, 0.0).to_array().map(f64::to_radians);
        let bias = DVec3::from_array(bias);
        let mut f = Vqf::new(FusionMode::SixAxis);
        turn_with_bias(&mut f, bias, 120.0);
        assert!(!f.at_rest());
        let err = (f.bias() - bias).length().to_degrees();
        assert!(err < 0.3, "bias error {err} °/s, estimate {}", f.bias());
    }

    #[test]
    fn motion_moves_the_bias_only_within_its_reach_of_the_last_rest() {
        // A horizontal bias appears after a rest that measured none (or is there from
        // the start, with no rest before the turning): the motion update learns it, as
        // far as the reach allows once a rest has been seen.
        let bias = DVec3::from_array([1.0, -0.7, 0.0].map(f64::to_radians));
        let turned = |reach: f64, rest_first: bool| {
            let params = VqfParams {
                motion_bias_reach: reach,
                ..VqfParams::default()
            };
            let mut f = Vqf::with_params(FusionMode::SixAxis, params);
            if rest_first {
                rest_with_bias(&mut f, DQuat::IDENTITY, DVec3::ZERO, 10.0);
                assert!(f.at_rest());
            }
            let end = turn_with_bias(&mut f, bias, 120.0);
            (f, end)
        };
        let learned = |reach: f64, rest_first: bool| {
            turned(reach, rest_first)
                .0
                .bias()
                .to_array()
                .map(f64::to_degrees)
        };
        let free = learned(f64::INFINITY, true);
        assert!(
            (free[0] - 1.0).abs() < 0.3 && (free[1] + 0.7).abs() < 0.3,
            "{free:?}"
        );
        let held = learned(0.1, true);
        assert!(held.iter().all(|b| b.abs() <= 0.1 + 1e-9), "{held:?}");
        assert!(held[0] > 0.09 && held[1] < -0.09, "{held:?}");
        let unrested = learned(0.1, false);
        assert!((unrested[0] - 1.0).abs() < 0.3, "{unrested:?}");
        // A reach that is not a number limits nothing; a negative one is 0.
        assert_eq!(learned(f64::NAN, true), free);
        let pinned = learned(0.0, true);
        assert!(pinned.iter().all(|b| b.abs() < 0.02), "{pinned:?}");
        assert_eq!(learned(-1.0, true), pinned);
        // The next rest finds the bias that moved, though the bias removed is farther from
        // it than a rest's gyro may be (what motion learned beyond the reach is near it).
        let (mut f, end) = turned(0.1, true);
        let allowed = (3.0 * 3f64.sqrt() * f.bias_sigma()).max(0.2f64.to_radians());
        let gap = (f.bias() - bias).length();
        assert!(
            gap > allowed,
            "{gap} rad/s is within the rest test's {allowed}"
        );
        assert!((f.learned_bias() - bias).length() < allowed);
        rest_with_bias(&mut f, end, bias, 10.0);
        assert!(f.at_rest(), "the second rest is not seen");
        let found = (f.bias() - bias).abs().max_element().to_degrees();
        assert!(
            found < 0.05,
            "{found} °/s off the bias after the second rest"
        );
    }

    #[test]
    fn magnetic_disturbance_is_rejected() {
        let q = DQuat::from_rotation_z(0.7);
        let (_, a, m) = ts::readings(q, DVec3::ZERO);
        let mut f = Vqf::new(FusionMode::NineAxis);
        let dt = 0.01;
        for _ in 0..3000 {
            f.update(DVec3::ZERO, a, m, dt).unwrap();
        }
        // A magnet doubles the field and turns it by 60° for 20 s.
        let disturbed = DQuat::from_rotation_z(1.0) * (m.unwrap() * 2.0);
        for _ in 0..2000 {
            f.update(DVec3::ZERO, a, Some(disturbed), dt).unwrap();
        }
        assert!(f.mag_disturbed());
        let err = ts::total_deg(f.orientation_9d(), q);
        assert!(err < 1.0, "heading pulled by the magnet: {err}°");
    }

    #[test]
    fn rate_change_is_followed() {
        let mut f = Vqf::new(FusionMode::SixAxis);
        let (_, a, _) = ts::readings(DQuat::IDENTITY, DVec3::ZERO);
        f.update(DVec3::ZERO, a, None, 0.01).unwrap();
        for _ in 0..2000 {
            f.update(DVec3::ZERO, a, None, 0.002).unwrap();
        }
        assert!((f.gains.dt - 0.002).abs() < 0.0001);
    }
}
