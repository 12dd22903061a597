//! The simulated suit: virtual sensors strapped on a skeleton that plays a [`Timeline`].
//!
//! Each tick (at [`SuitConfig::rate_hz`]) every sensor yields a [`SimSample`]: what the
//! sensor would send (a [`DecodedSample`] in physical units, with sequence number and
//! device time) plus its ground truth.
//!
//! ## Frames
//! - The body moves in the Bevy world (Y up). A segment's orientation is its bone's
//!   `bone_to_world`; a sensor's is `sensor_to_world = bone_to_world · sensor_to_bone`, with
//!   `sensor_to_bone` the random mounting rotation.
//! - **Fused mode** reports what an MPU-6050 DMP reports: `sensor → sensor-world`, a Z-up
//!   frame whose heading is the sensor's own random offset plus drift:
//!   `q = Rz(heading + drift·t) · ZUP_TO_YUP⁻¹ · sensor_to_world · noise`.
//! - **Raw mode** reports, in sensor axes: the gyro as the mean angular velocity over the
//!   sample interval (what a gyro band-limited to the output rate measures), so
//!   `sensor_to_world(t_k) = sensor_to_world(t_{k−1}) · exp(ω_k · dt)`; the accelerometer as
//!   specific force `R⁻¹ (a + g·Ŷ)` with `a` the mounting point's acceleration from forward
//!   kinematics (central second difference over the longer of the sample period and the
//!   clip's frame time); the optional magnetometer as `R⁻¹ B`.

use super::imu_model::{ImuErrors, MagneticField};
use super::rng::SimRng;
use super::timeline::{Prelude, Timeline};
use crate::frames::{GRAVITY, ZUP_TO_YUP};
use crate::sample::{DecodedSample, Payload, RawImu, SensorId};
use crate::skeleton::{Pose, PoseClip, SensorPreset, SensorSite, Skeleton, WorldPose};
use glam::{Quat, Vec3};

/// What the sensors send.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SuitMode {
    /// On-sensor fusion (the thesis' DMP): orientation quaternions.
    #[default]
    Fused,
    /// Raw gyro + accel for host fusion; `magnetometer` adds a field reading (9-axis).
    Raw {
        /// Whether the sensors carry a magnetometer.
        magnetometer: bool,
    },
}

/// Everything that shapes a simulation. `Default` is the thesis suit at realistic
/// MPU-6050 error levels.
#[derive(Clone, Debug, PartialEq)]
pub struct SuitConfig {
    /// Which sensors, on which segments.
    pub preset: SensorPreset,
    /// Fused or raw output.
    pub mode: SuitMode,
    /// Samples per second per sensor (100–285 realistic; the DMP runs at 100).
    pub rate_hz: f64,
    /// Actor stature, metres.
    pub body_height: f32,
    /// Mounting rotation: uniform in ± this about each sensor axis, degrees.
    pub mounting_error_deg: f32,
    /// Distance of the sensor from the bone axis (strap on the skin), metres.
    pub mounting_offset_m: f32,
    /// Sensor error model.
    pub errors: ImuErrors,
    /// Magnetic field for 9-axis raw mode.
    pub field: MagneticField,
    /// Calibration prelude before the clip.
    pub prelude: Prelude,
    /// Repeat the clip forever.
    pub looping: bool,
    /// Random seed: the same seed gives the same simulation.
    pub seed: u64,
}

impl Default for SuitConfig {
    fn default() -> Self {
        SuitConfig {
            preset: SensorPreset::Thesis10,
            mode: SuitMode::Fused,
            rate_hz: 100.0,
            body_height: 1.75,
            mounting_error_deg: 30.0,
            mounting_offset_m: 0.04,
            errors: ImuErrors::default(),
            field: MagneticField::default(),
            prelude: Prelude::default(),
            looping: false,
            seed: 1,
        }
    }
}

/// A configuration the simulator cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The sample rate is not a positive number up to 1000 Hz.
    #[error("sample rate must be in (0, 1000] Hz, got {0}")]
    BadRate(f64),
    /// Body height outside 0.5–2.5 m.
    #[error("body height must be between 0.5 and 2.5 m, got {0}")]
    BadHeight(f32),
    /// A clip's skeleton problem.
    #[error("skeleton: {0}")]
    Skeleton(String),
    /// The text protocol carries only quaternions.
    #[error(
        "the text protocol carries only fused orientations; use --protocol binary for raw mode"
    )]
    TextNeedsFused,
}

/// Ground truth of one sensor at one tick, in the Bevy world (Y up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorTruth {
    /// The segment's `bone_to_world`.
    pub segment_to_world: Quat,
    /// The sensor's `sensor_to_world` (segment · mounting).
    pub sensor_to_world: Quat,
    /// Where the sensor is, metres.
    pub position: Vec3,
}

/// One sensor's output at one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimSample {
    /// Index of the sensor in the suit (its preset order).
    pub sensor: usize,
    /// Simulation time, seconds.
    pub time: f64,
    /// What the sensor sends (physical values, before wire quantisation).
    pub sample: DecodedSample,
    /// What really happened.
    pub truth: SensorTruth,
}

/// One virtual sensor: where it is and how it errs.
#[derive(Clone, Debug)]
pub struct VirtualSensor {
    /// Segment it is strapped on.
    pub site: SensorSite,
    /// Link it is sent on (two sensors per link: master and slave).
    pub link: usize,
    /// Its id on that link (`m` master, `s` slave).
    pub id: SensorId,
    /// Mounting rotation, `sensor_to_bone`.
    pub sensor_to_bone: Quat,
    /// Mounting point in the bone frame, metres.
    pub position_in_bone: Vec3,
    /// Fused mode: initial heading of its sensor-world frame, radians.
    pub heading_offset: f32,
    /// Fused mode: heading drift, rad/s.
    pub yaw_drift: f32,
    /// Raw mode: current gyro bias, rad/s (random-walks).
    pub gyro_bias: Vec3,
    /// Raw mode: gyro scale error per axis (0.01 = +1 %).
    pub gyro_scale: Vec3,
    /// Raw mode: accelerometer bias, m/s².
    pub accel_bias: Vec3,
    /// Device clock offset of its link, µs.
    pub clock_offset_us: u32,
    rng: SimRng,
}

/// The simulated suit.
#[derive(Clone, Debug)]
pub struct Suit {
    config: SuitConfig,
    skeleton: Skeleton,
    timeline: Timeline,
    sensors: Vec<VirtualSensor>,
    tick: u64,
    /// World poses at the previous and the current tick (for the gyro).
    window: [WorldPose; 2],
    /// Step of the central difference behind accelerations: the sample period or the
    /// clip's frame time, whichever is longer (finer steps only see interpolation kinks).
    accel_step: f64,
}

/// Sensor links of a preset: sensor `i` rides on link `i / 2`, as master (`m`) when `i`
/// is even and slave (`s`) when odd, like the thesis' five pairs.
pub fn link_of(sensor: usize) -> (usize, SensorId) {
    (
        sensor / 2,
        SensorId(if sensor.is_multiple_of(2) { b'm' } else { b's' }),
    )
}

impl Suit {
    /// A suit on `skeleton` (which `clip` must be retargeted to) playing the prelude and
    /// then `clip`.
    pub fn new(config: SuitConfig, skeleton: Skeleton, clip: PoseClip) -> Result<Suit, SimError> {
        if !(config.rate_hz.is_finite() && config.rate_hz > 0.0 && config.rate_hz <= 1000.0) {
            return Err(SimError::BadRate(config.rate_hz));
        }
        let timeline = Timeline::new(&skeleton, clip, config.prelude, config.looping);
        let e = &config.errors;
        let sensors = config
            .preset
            .sites()
            .iter()
            .enumerate()
            .filter(|(_, site)| skeleton.contains(site.joint))
            .map(|(i, site)| {
                let mut rng = SimRng::fork(config.seed, i as u64);
                let (link, id) = link_of(i);
                let segment = skeleton.segment(site.joint).unwrap_or(Vec3::Y * 0.1);
                let side = segment.any_orthonormal_vector();
                let spin = Quat::from_axis_angle(
                    segment.normalize_or(Vec3::Y),
                    rng.symmetric(core::f64::consts::PI) as f32,
                );
                let drift_scale =
                    (0.5 + 0.5 * rng.unit()) * if rng.chance(0.5) { 1.0 } else { -1.0 };
                let uniform3 = |rng: &mut SimRng, l: f32| {
                    Vec3::new(
                        rng.symmetric(l.into()) as f32,
                        rng.symmetric(l.into()) as f32,
                        rng.symmetric(l.into()) as f32,
                    )
                };
                VirtualSensor {
                    site: *site,
                    link,
                    id,
                    sensor_to_bone: rng.rotation_within(config.mounting_error_deg.to_radians()),
                    position_in_bone: 0.5 * segment + spin * side * config.mounting_offset_m,
                    heading_offset: rng.symmetric(f64::from(e.heading_offset_deg.to_radians()))
                        as f32,
                    yaw_drift: (drift_scale as f32) * e.yaw_drift_deg_per_min.to_radians() / 60.0,
                    gyro_bias: uniform3(&mut rng, e.gyro_bias_dps.to_radians()),
                    gyro_scale: uniform3(&mut rng, e.gyro_scale_error),
                    accel_bias: uniform3(&mut rng, e.accel_bias),
                    clock_offset_us: SimRng::fork(config.seed, 1000 + link as u64).next_u64()
                        as u32,
                    rng,
                }
            })
            .collect();
        let dt = 1.0 / config.rate_hz;
        let accel_step = dt.max(timeline.clip().frame_time());
        let fk = |t: f64| skeleton.forward_kinematics(&timeline.pose_at(t));
        let window = [fk(-dt), fk(0.0)];
        Ok(Suit {
            config,
            skeleton,
            timeline,
            sensors,
            tick: 0,
            window,
            accel_step,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SuitConfig {
        &self.config
    }

    /// The skeleton the actor has.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// The motion.
    pub fn timeline(&self) -> &Timeline {
        &self.timeline
    }

    /// The sensors, in preset order (sensors on segments the skeleton lacks are left out).
    pub fn sensors(&self) -> &[VirtualSensor] {
        &self.sensors
    }

    /// How many links carry the sensors.
    pub fn link_count(&self) -> usize {
        self.sensors.iter().map(|s| s.link + 1).max().unwrap_or(0)
    }

    /// Time of the next tick, seconds.
    pub fn time(&self) -> f64 {
        self.tick as f64 / self.config.rate_hz
    }

    /// Sample period, seconds.
    pub fn period(&self) -> f64 {
        1.0 / self.config.rate_hz
    }

    /// Calls the actor to the calibration poses again, now (the host started a
    /// calibration: [`Timeline::recall`]); returns whether the call was taken.
    pub fn recall_prelude(&mut self) -> bool {
        let t = self.time();
        self.timeline.recall(t)
    }

    /// `true` once a non-looping clip has ended.
    pub fn finished(&self) -> bool {
        self.timeline.finished(self.time())
    }

    /// The actor's pose and its forward kinematics at time `t`.
    pub fn truth_at(&self, t: f64) -> (Pose, WorldPose) {
        let pose = self.timeline.pose_at(t);
        (pose, self.skeleton.forward_kinematics(&pose))
    }

    /// Produces every sensor's sample for the current tick and advances one tick.
    pub fn step(&mut self, out: &mut Vec<SimSample>) {
        let dt = self.period() as f32;
        let t = self.time();
        let [prev, now] = &self.window;
        let h = self.accel_step;
        let (before, after) = (self.truth_at(t - h).1, self.truth_at(t + h).1);
        let h = h as f32;
        let e = self.config.errors;
        let rate = self.config.rate_hz as f32;
        let gyro_sigma = e.gyro_noise_density_dps.to_radians() * (rate / 2.0).sqrt();
        let accel_sigma = e.accel_noise_density * (rate / 2.0).sqrt();
        let field = self.config.field.world_vector();
        for (index, s) in self.sensors.iter_mut().enumerate() {
            let joint = s.site.joint;
            let (Some(seg), Some(seg_prev)) = (now.rotation(joint), prev.rotation(joint)) else {
                continue;
            };
            let sensor_to_world = (seg * s.sensor_to_bone).normalize();
            let sensor_to_world_prev = (seg_prev * s.sensor_to_bone).normalize();
            let point = |w: &WorldPose| w.point(joint, s.position_in_bone).unwrap_or(Vec3::ZERO);
            let position = point(now);
            let payload = match self.config.mode {
                SuitMode::Fused => {
                    let heading = s.heading_offset + s.yaw_drift * t as f32;
                    let noise = s.rng.small_rotation(e.fused_noise_deg.to_radians());
                    let q = Quat::from_rotation_z(heading)
                        * ZUP_TO_YUP.inverse()
                        * sensor_to_world
                        * noise;
                    Payload::Orientation(q.normalize())
                }
                SuitMode::Raw { magnetometer } => {
                    let delta = sensor_to_world_prev.inverse() * sensor_to_world;
                    let omega = delta.to_scaled_axis() / dt;
                    let gyro = omega * (Vec3::ONE + s.gyro_scale)
                        + s.gyro_bias
                        + s.rng.normal_vec3(gyro_sigma);
                    s.gyro_bias += s
                        .rng
                        .normal_vec3(e.gyro_bias_walk_dps.to_radians() * dt.sqrt());
                    let accel_world = (point(&after) - 2.0 * position + point(&before)) / (h * h);
                    let specific_force =
                        sensor_to_world.inverse() * (accel_world + Vec3::Y * GRAVITY);
                    let accel = specific_force + s.accel_bias + s.rng.normal_vec3(accel_sigma);
                    let mag = magnetometer.then(|| {
                        sensor_to_world.inverse() * field + s.rng.normal_vec3(e.mag_noise_ut)
                    });
                    Payload::Raw(RawImu {
                        gyro,
                        accel,
                        mag,
                        gyro_range: e.gyro_range,
                        accel_range: e.accel_range,
                    })
                }
            };
            out.push(SimSample {
                sensor: index,
                time: t,
                sample: DecodedSample {
                    sensor: s.id,
                    sequence: Some(self.tick as u8),
                    device_time_us: Some(((t * 1e6) as u64 as u32).wrapping_add(s.clock_offset_us)),
                    payload,
                },
                truth: SensorTruth {
                    segment_to_world: seg,
                    sensor_to_world,
                    position,
                },
            });
        }
        self.tick += 1;
        let newest = self.truth_at(self.time()).1;
        self.window = [self.window[1], newest];
    }
}
