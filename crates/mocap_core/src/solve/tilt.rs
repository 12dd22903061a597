//! The body's own acceleration, taken back out of host-fused sensors' inclination.
//!
//! A 6-axis filter finds "up" from its accelerometer, which feels gravity *and* the
//! sensor's own acceleration. The VQF-class filter ([`crate::fusion::vqf`]) low-passes the
//! accelerometer (second-order Butterworth, time constant `tau_acc`) in a frame that
//! turns with the gyro, and every sample turns its estimate so that the filtered vector
//! points straight up. What a stepping body or a swinging limb adds to that vector over
//! the low-pass's seconds — about the site's change of velocity over that time, divided
//! by it — tilts the estimate: on the simulated suit it is most of a walk's error with raw
//! sensors (docs/FUSION.md, "Where raw sensors' error comes from").
//!
//! The solved body knows where each sensor is, so it knows that acceleration.
//! [`AccelerationTilt`] follows each tracked segment's sensor site (half-way along the
//! segment, [`Skeleton::segment`], as the sensors are strapped) through the solved frames
//! (root motion included), low-passes its acceleration with the filter's own low-pass,
//! and turns the segment's next measured orientation back by the tilt that makes:
//!
//! `q_filter = T · q_true`, `T = arc(ĝ, Y)`, `ĝ = normalise(g·Y + LP(a))`, so the
//! measurement is corrected to `T⁻¹ · q`.
//!
//! Frames: actor space (Bevy world, Y up); the filter's own Z-up frame differs from it by
//! the calibration's turn, with which a low-pass commutes. A drifted heading turns the
//! filter's frame about the vertical, and its tilt with it: a measurement is
//! `D · T · q_true` with `D` the heading error the heading corrector takes out next by
//! its turn `Ry(θ) ≈ D⁻¹`, so the correction is `Ry(−θ) · T⁻¹ · Ry(θ)`, which that turn
//! then leaves as `T⁻¹ · Ry(θ) · q` ([`AccelerationTilt::correct`]). The correction is a
//! turn about a horizontal axis (to first order it changes no heading) and is zero while
//! the body rests, so a calibration taken at rest is not affected. It uses frames up to
//! the previous one: the low-pass changes little within a frame.
//!
//! Only for sensors fused on the host by a filter whose low-pass it knows
//! ([`crate::fusion::FilterKind::accelerometer_time_constant`]): a DMP's quaternions have
//! the same problem inside the sensor, with a filter nobody publishes.
//!
//! ```
//! use mocap_core::glam::{Quat, Vec3};
//! use mocap_core::skeleton::{Joint, Skeleton};
//! use mocap_core::solve::{AccelerationTilt, fill_body};
//!
//! let skeleton = Skeleton::humanoid(1.75).unwrap();
//! let mut tilt = AccelerationTilt::new(&skeleton, 3.0);
//! tilt.track(Joint::Chest);
//! // A body standing still: nothing to correct.
//! let mut measured = [None; Joint::COUNT];
//! measured[Joint::Chest.index()] = Some(Quat::IDENTITY);
//! for k in 0..100 {
//!     let body = fill_body(&skeleton, measured);
//!     tilt.observe(k as f64 * 0.01, &body);
//! }
//! tilt.correct(&mut measured, |_| Some(0.0));
//! assert!(measured[Joint::Chest.index()].unwrap().angle_between(Quat::IDENTITY) < 1e-6);
//! ```

use super::body::SolvedBody;
use crate::frames::GRAVITY;
use crate::fusion::FilterKind;
use crate::skeleton::{Joint, Skeleton};
use glam::{DVec3, Quat, Vec3};

/// Longest step between observed frames over which a site's acceleration is taken,
/// seconds (a take at 1 frame per second still steps within it). After a longer gap the
/// site's positions start over (its velocity across the gap is unknown) and its low-pass
/// decays over the gap as it would with no acceleration, the best guess of what the
/// filter, fed all along, averaged meanwhile.
const MAX_STEP: f64 = 1.0;

/// Longest step of the low-pass's integration, seconds: longer frame steps are split
/// (`ω·h` stays under 0.03 for τ = 3 s).
const MAX_SUBSTEP: f64 = 0.05;

/// Shortest step between the frames a site's acceleration is taken over, seconds: a
/// frame sooner than this after the last one taken is left out (two of the plugin's
/// live frames can be a millisecond apart, and a second difference over such a step is
/// mostly the positions' noise).
const MIN_STEP: f64 = 0.005;

/// Largest acceleration taken for a site's own, m/s² (200 g: the CMU clip's glitching
/// wrist, spinning at 7761 °/s, gives the solved hand more than 100 g for a frame, and
/// a limit of 100 g cost that take's hand 1° over the clip), and largest speed, m/s (a
/// throwing hand reaches about 20). More is the body put somewhere else within a frame
/// (a position reset): the site starts over from there, keeping what its low-pass had,
/// instead of reading the jump as a kick. A jump too small to be caught (under 0.2 m in
/// a 10 ms frame, under 1.2 m in a 40 ms one) leaves the low-pass at most its `ω²`
/// times the jump (0.04 and 0.27 m/s², 0.25° and 1.6°), fading over seconds; the plugin
/// also starts the sites over on a position reset. (Holding each acceleration to an
/// accelerometer's range instead biases the low-pass: a second difference of solved
/// positions is noisy, and clipping a noisy signal is not linear.)
const MAX_ACCELERATION: f64 = 2000.0;
const MAX_SPEED: f64 = 30.0;

/// Largest tilt taken out, radians (20°: a low-passed acceleration of 3.6 m/s² held for
/// seconds, beyond what a body does; more is a broken estimate, not a filter's lean).
const MAX_TILT: f32 = 0.35;

/// One tracked sensor site.
#[derive(Clone, Debug)]
struct Site {
    /// The last two positions (older first) and their times.
    positions: [DVec3; 2],
    times: [f64; 2],
    /// How many of them are filled (0–2).
    filled: u8,
    /// The low-passed acceleration, m/s².
    lowpass: Butterworth,
}

/// The VQF's accelerometer low-pass (second-order Butterworth, corner `√2 / τ` rad/s) in
/// continuous time, integrated over whatever steps the frames come at (the plugin's
/// steps are not evenly spaced): `ÿ + √2·ω·ẏ + ω²·y = ω²·x`, semi-implicit Euler in
/// steps of at most [`MAX_SUBSTEP`]. Starts at rest, at 0.
#[derive(Clone, Copy, Debug)]
struct Butterworth {
    omega: f64,
    y: DVec3,
    rate: DVec3,
}

impl Butterworth {
    fn new(tau: f64) -> Self {
        Butterworth {
            omega: core::f64::consts::SQRT_2 / tau,
            y: DVec3::ZERO,
            rate: DVec3::ZERO,
        }
    }

    fn step(&mut self, x: DVec3, dt: f64) {
        let w = self.omega;
        let mut left = dt;
        while left > 0.0 {
            let h = left.min(MAX_SUBSTEP);
            self.rate += h * (w * w * (x - self.y) - core::f64::consts::SQRT_2 * w * self.rate);
            self.y += h * self.rate;
            left -= h;
        }
    }
}

/// Follows tracked segments' sensor sites and undoes the tilt their acceleration gives a
/// host filter (see the [module docs](self)). One per actor.
#[derive(Clone, Debug)]
pub struct AccelerationTilt {
    skeleton: Skeleton,
    /// Each joint's sensor site in its bone frame (half its segment).
    sites_in_bone: [Vec3; Joint::COUNT],
    tau: f64,
    sites: [Option<Site>; Joint::COUNT],
    last: Option<f64>,
}

impl AccelerationTilt {
    /// Undoes the tilt of a filter whose accelerometer low-pass has time constant `tau`
    /// seconds (the VQF's `tau_acc`), on `skeleton`. Tracks no segment until told.
    pub fn new(skeleton: &Skeleton, tau: f64) -> Self {
        let mut sites_in_bone = [Vec3::ZERO; Joint::COUNT];
        for bone in skeleton.bones() {
            sites_in_bone[bone.joint.index()] =
                0.5 * skeleton.segment(bone.joint).unwrap_or(Vec3::ZERO);
        }
        AccelerationTilt {
            skeleton: skeleton.clone(),
            sites_in_bone,
            tau: if tau.is_finite() && tau > 0.0 {
                tau
            } else {
                3.0
            },
            sites: core::array::from_fn(|_| None),
            last: None,
        }
    }

    /// Tracks `joint`'s segment (its sensor is fused on the host); from its next observed
    /// frames on.
    pub fn track(&mut self, joint: Joint) {
        let i = joint.index();
        if self.skeleton.contains(joint) && self.sites[i].is_none() {
            self.sites[i] = Some(Site {
                positions: [DVec3::ZERO; 2],
                times: [0.0; 2],
                filled: 0,
                lowpass: Butterworth::new(self.tau),
            });
        }
    }

    /// Whether it models the tilt of a sensor fused by `kind` (a filter whose
    /// accelerometer low-pass has its time constant,
    /// [`FilterKind::accelerometer_time_constant`]).
    pub fn models(&self, kind: FilterKind) -> bool {
        kind.accelerometer_time_constant() == Some(self.tau)
    }

    /// Whether `joint`'s segment is tracked.
    pub fn tracks(&self, joint: Joint) -> bool {
        self.sites[joint.index()].is_some()
    }

    /// Forgets everything (a new calibration: the sites start over, still tracked).
    pub fn reset(&mut self) {
        for site in self.sites.iter_mut().flatten() {
            site.filled = 0;
            site.lowpass = Butterworth::new(self.tau);
        }
        self.last = None;
    }

    /// Learns the tracked sites' accelerations from the body solved at `time` seconds
    /// (after root motion: its root position is where the body is). Frames must come in
    /// time order; a repeated or earlier time is ignored.
    pub fn observe(&mut self, time: f64, body: &SolvedBody) {
        if !time.is_finite() || self.last.is_some_and(|t| time <= t) {
            return;
        }
        self.last = Some(time);
        if self.sites.iter().all(Option::is_none) {
            return;
        }
        let frame = self.skeleton.forward_kinematics(&body.pose);
        for joint in Joint::ALL {
            let i = joint.index();
            let Some(site) = &mut self.sites[i] else {
                continue;
            };
            let (Some(at), Some(turn)) = (frame.position(joint), frame.rotation(joint)) else {
                continue;
            };
            let p = (at + turn * self.sites_in_bone[i]).as_dvec3();
            if !p.is_finite() {
                continue;
            }
            if site.filled > 0 {
                let step = time - site.times[1];
                if step < MIN_STEP {
                    continue;
                }
                if step > MAX_STEP {
                    site.filled = 0;
                    // At most ten time constants: by then nothing is left anyway.
                    site.lowpass.step(DVec3::ZERO, step.min(10.0 * self.tau));
                }
            }
            match site.filled {
                0 | 1 => {
                    site.positions = [site.positions[1], p];
                    site.times = [site.times[1], time];
                    site.filled += 1;
                }
                _ => {
                    let [p0, p1] = site.positions;
                    let [t0, t1] = site.times;
                    let (h1, h2) = (t1 - t0, time - t1);
                    let a = 2.0 * ((p - p1) / h2 - (p1 - p0) / h1) / (h1 + h2);
                    if a.length() > MAX_ACCELERATION || (p - p1).length() > MAX_SPEED * h2 {
                        // Moved, not accelerated: carry on from here.
                        site.positions[1] = p;
                        site.times[1] = time;
                        site.filled = 1;
                        continue;
                    }
                    site.lowpass.step(a, h2);
                    site.positions = [p1, p];
                    site.times = [t1, time];
                }
            }
        }
    }

    /// The tilt the filter of `joint`'s sensor has from its site's acceleration now
    /// (`T` of the module docs, actor space); identity for an untracked segment.
    pub fn tilt(&self, joint: Joint) -> Quat {
        let Some(site) = &self.sites[joint.index()] else {
            return Quat::IDENTITY;
        };
        let a = site.lowpass.y.as_vec3();
        let seen = Vec3::new(a.x, a.y + GRAVITY, a.z);
        if !seen.is_finite() || seen.y <= 0.0 {
            // Falling faster than gravity, or a broken estimate: leave it.
            return Quat::IDENTITY;
        }
        let tilt = Quat::from_rotation_arc(seen.normalize(), Vec3::Y);
        let (axis, angle) = tilt.to_axis_angle();
        if angle > MAX_TILT {
            return Quat::from_axis_angle(axis, MAX_TILT);
        }
        tilt
    }

    /// Turns each segment in `measured` (`bone_to_world`, actor space) that `heading`
    /// gives a turn for back by its filter's tilt; `heading(joint)` is the turn about +Y
    /// (radians) the heading corrector applies to that segment next (0 without one),
    /// `None` to leave the segment as it is (its sensor is not host-fused by a filter this
    /// models). The tilt is in the room's frame, and the reading's heading is still off by
    /// what the corrector will take out, so the reading is turned by
    /// `Ry(−θ) · T⁻¹ · Ry(θ)`: after the corrector's `Ry(θ)` it has lost `T` exactly.
    pub fn correct(
        &self,
        measured: &mut [Option<Quat>; Joint::COUNT],
        heading: impl Fn(Joint) -> Option<f32>,
    ) {
        for joint in Joint::ALL {
            let i = joint.index();
            let (Some(q), Some(_)) = (measured[i].as_mut(), &self.sites[i]) else {
                continue;
            };
            let Some(theta) = heading(joint).filter(|t| t.is_finite()) else {
                continue;
            };
            let turn = Quat::from_rotation_y(theta);
            *q = (turn.inverse() * self.tilt(joint).inverse() * turn * *q).normalize();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solve::fill_body;

    fn skeleton() -> Skeleton {
        Skeleton::humanoid(1.75).unwrap()
    }

    /// An upright body (every measured segment at rest orientation) with its root at
    /// `root`.
    fn upright_at(skeleton: &Skeleton, root: Vec3) -> SolvedBody {
        let mut measured = [None; Joint::COUNT];
        measured[Joint::Chest.index()] = Some(Quat::IDENTITY);
        let mut body = fill_body(skeleton, measured);
        body.pose.root_position = root;
        body
    }

    /// A body accelerating steadily across the floor at `a` m/s² (the root at ½·a·t²):
    /// once the low-pass has settled, the filter's "up" leans `atan(a/g)` towards the
    /// acceleration, and the correction turns a reading leaning that way upright again.
    #[test]
    fn a_steady_acceleration_is_the_lean_it_gives_the_filter() {
        let skeleton = skeleton();
        let mut tilt = AccelerationTilt::new(&skeleton, 3.0);
        tilt.track(Joint::Chest);
        let a = Vec3::new(1.0, 0.0, 0.0);
        let dt = 0.01;
        for k in 0..3000 {
            let t = k as f64 * dt;
            let root = Vec3::new(0.0, 1.0, 0.0) + 0.5 * a * (t * t) as f32;
            tilt.observe(t, &upright_at(&skeleton, root));
        }
        let lean = tilt.tilt(Joint::Chest);
        let expected = (1.0f32 / GRAVITY).atan();
        // It turns "up as the filter sees it" (leaning towards +X) back to +Y.
        let seen_up = lean.inverse() * Vec3::Y;
        let angle = seen_up.angle_between(Vec3::Y);
        assert!(
            (angle - expected).abs() < 0.01f32.to_radians(),
            "{} against {}",
            angle.to_degrees(),
            expected.to_degrees()
        );
        assert!(seen_up.x > 0.0, "leans towards the acceleration: {seen_up}");
        // A reading the filter tilted so is turned upright again; untracked ones are not.
        let mut measured = [None; Joint::COUNT];
        measured[Joint::Chest.index()] = Some(lean);
        measured[Joint::Head.index()] = Some(lean);
        tilt.correct(&mut measured, |_| Some(0.0));
        let chest = measured[Joint::Chest.index()].unwrap();
        assert!(chest.angle_between(Quat::IDENTITY) < 1e-5, "{chest}");
        assert_eq!(measured[Joint::Head.index()], Some(lean));
        assert!(!tilt.tracks(Joint::Head));
        // Left alone when told so.
        let mut measured = [None; Joint::COUNT];
        measured[Joint::Chest.index()] = Some(lean);
        tilt.correct(&mut measured, |_| None);
        assert_eq!(measured[Joint::Chest.index()], Some(lean));
        // A reading whose heading has drifted 40° (the filter's frame turned with it) and
        // that the heading corrector will turn back: after that turn the tilt is gone
        // too, where taking it out in the room's frame alone leaves it turned by 40°.
        let drift = Quat::from_rotation_y(40f32.to_radians());
        let truth = Quat::from_rotation_x(0.3);
        let reading = drift * lean * truth;
        let theta = -40f32.to_radians();
        let mut measured = [None; Joint::COUNT];
        measured[Joint::Chest.index()] = Some(reading);
        tilt.correct(&mut measured, |_| Some(theta));
        let solved = Quat::from_rotation_y(theta) * measured[Joint::Chest.index()].unwrap();
        assert!(
            solved.angle_between(truth) < 1e-5,
            "{}",
            solved.angle_between(truth)
        );
        let mut measured = [None; Joint::COUNT];
        measured[Joint::Chest.index()] = Some(reading);
        tilt.correct(&mut measured, |_| Some(0.0));
        let naive = Quat::from_rotation_y(theta) * measured[Joint::Chest.index()].unwrap();
        assert!(naive.angle_between(truth) > 2f32.to_radians());
    }

    /// The model against the filter itself: a sensor that does not turn, carried back and
    /// forth along +X (1 m/s² peak, a 10 s period: what a swaying trunk or a stepping
    /// body does to it over the low-pass's seconds). The body-worn VQF, fed its
    /// accelerometer, leans its "up" towards the acceleration; the tilt predicted from the
    /// sensor's path alone is that lean, to within 2 % of its swing (measured: 0.8 %).
    #[test]
    fn the_predicted_tilt_is_the_one_the_vqf_gets() {
        use crate::fusion::vqf::{Vqf, VqfParams};
        use crate::fusion::{FusionMode, OrientationFilter};
        let skeleton = skeleton();
        let mut tilt = AccelerationTilt::new(&skeleton, VqfParams::body_worn().tau_acc);
        tilt.track(Joint::Chest);
        let mut vqf = Vqf::with_params(FusionMode::SixAxis, VqfParams::body_worn());
        let (peak, w) = (1.0f64, core::f64::consts::TAU / 10.0);
        let dt = 0.01;
        let (mut worst, mut swing) = (0.0f32, 0.0f32);
        for k in 0..12_000 {
            let t = k as f64 * dt;
            // Actor space is Y up; the sensor's frame is the filter's Z-up world (X the
            // same in both): it is carried along X, upright.
            let x = -peak / (w * w) * (w * t).sin();
            let a = (peak * (w * t).sin()) as f32;
            vqf.update_f32(Vec3::ZERO, Vec3::new(a, 0.0, GRAVITY), None, dt as f32)
                .unwrap();
            tilt.observe(t, &upright_at(&skeleton, Vec3::new(x as f32, 1.0, 0.0)));
            if t < 60.0 {
                continue;
            }
            // The filter's "up" in the sensor frame, and the model's, as leans towards X.
            let up = vqf.orientation().inverse() * Vec3::Z;
            let filter = up.x.atan2(up.z);
            let seen = tilt.tilt(Joint::Chest).inverse() * Vec3::Y;
            let model = seen.x.atan2(seen.y);
            worst = worst.max((filter - model).abs());
            swing = swing.max(filter.abs());
        }
        println!(
            "lean of the VQF's up: {:.2}° at most; the model within {:.3}°",
            swing.to_degrees(),
            worst.to_degrees()
        );
        assert!(swing > 1.0f32.to_radians(), "{}", swing.to_degrees());
        assert!(
            worst < 0.02 * swing,
            "{} of {}",
            worst.to_degrees(),
            swing.to_degrees()
        );
    }

    /// Standing still, moving at a steady speed, or after a reset: no tilt. A repeated or
    /// earlier frame, a time that is not a number and a position that is not finite are
    /// ignored; a gap in the frames, or the body put elsewhere within a frame, starts the
    /// site over instead of reading the jump as an acceleration.
    #[test]
    fn steady_motion_gaps_and_bad_frames_give_no_tilt() {
        let skeleton = skeleton();
        let mut tilt = AccelerationTilt::new(&skeleton, 3.0);
        tilt.track(Joint::Chest);
        let v = Vec3::new(0.0, 0.0, 1.2);
        let mut t = 0.0;
        for _ in 0..1000 {
            t += 0.01;
            tilt.observe(t, &upright_at(&skeleton, Vec3::Y + v * t as f32));
        }
        let small = 1e-3f32.to_radians();
        assert!(tilt.tilt(Joint::Chest).angle_between(Quat::IDENTITY) < small);
        // Garbage changes nothing.
        let before = tilt.tilt(Joint::Chest);
        tilt.observe(t, &upright_at(&skeleton, Vec3::splat(5.0)));
        tilt.observe(t - 1.0, &upright_at(&skeleton, Vec3::splat(5.0)));
        tilt.observe(f64::NAN, &upright_at(&skeleton, Vec3::splat(5.0)));
        t += 0.01;
        tilt.observe(t, &upright_at(&skeleton, Vec3::splat(f32::NAN)));
        assert_eq!(tilt.tilt(Joint::Chest), before);
        // The body is carried 3 m during a 1 s gap: a new start, not a 600 m/s² kick.
        t += 1.0;
        for _ in 0..200 {
            t += 0.01;
            tilt.observe(
                t,
                &upright_at(&skeleton, Vec3::new(3.0, 1.0, 0.0) + v * t as f32),
            );
        }
        assert!(tilt.tilt(Joint::Chest).angle_between(Quat::IDENTITY) < small);
        // The body put 3 m away within one frame (a position reset): a new start, not a
        // kick.
        for k in 0..200 {
            t += 0.01;
            let jump = if k >= 100 { 3.0 } else { 0.0 };
            tilt.observe(
                t,
                &upright_at(&skeleton, Vec3::new(jump, 1.0, 0.0) + v * t as f32),
            );
        }
        assert!(tilt.tilt(Joint::Chest).angle_between(Quat::IDENTITY) < small);
        // A kick, then a reset: nothing left of it.
        for k in 0..20 {
            t += 0.01;
            let x = 0.5 * 20.0 * (k as f32 * 0.01).powi(2);
            tilt.observe(t, &upright_at(&skeleton, Vec3::new(x, 1.0, 0.0)));
        }
        assert!(tilt.tilt(Joint::Chest).angle_between(Quat::IDENTITY) > 0.1f32.to_radians());
        tilt.reset();
        assert_eq!(tilt.tilt(Joint::Chest), Quat::IDENTITY);
        assert!(tilt.tracks(Joint::Chest));
    }
}
