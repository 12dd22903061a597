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
        let truth = Quat::from_rotation_y((0.5f32 * t as f32).to_radians()) * swaying_arm(t, 0.0);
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

/// A thigh and shank drifting apart, each at `rate` °/min the opposite way, for
/// `minutes`, while the knee bends 0–70° every 2 s and the thigh swings forward and back
/// (so the bending plane is not horizontal). Per minute, the mean error of the corrected
/// relative heading (shank against thigh) and the largest error of the raw one, degrees;
/// and the corrector at the end.
fn knee_drifting_apart(rate: f32, minutes: usize) -> (Vec<(f32, f32)>, HeadingCorrector) {
    let skeleton = body();
    let mut c = HeadingCorrector::new(&skeleton, HeadingSettings::default());
    let (dt, dp) = ((rate / 60.0).to_radians(), (-rate / 60.0).to_radians());
    let mut per_minute = vec![(0.0f32, 0.0f32); minutes];
    let rel = |a: Quat, b: Quat| wrap(heading_of(b, Vec3::X) - heading_of(a, Vec3::X));
    for k in 0..(minutes * 6000) {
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
        let truth = rel(thigh, shank);
        let error = |m: &[Option<Quat>; Joint::COUNT]| {
            let (thigh, shank) = (
                m[Joint::LeftUpperLeg.index()],
                m[Joint::LeftLowerLeg.index()],
            );
            wrap(rel(thigh.unwrap(), shank.unwrap()) - truth)
                .abs()
                .to_degrees()
        };
        let minute = &mut per_minute[k / 6000];
        minute.0 += error(&m) / 6000.0;
        minute.1 = minute.1.max(error(&raw));
    }
    (per_minute, c)
}

#[test]
fn a_bending_knee_keeps_its_shank_in_the_thighs_plane() {
    // Thigh and shank drift apart at 3 °/min.
    let (per_minute, c) = knee_drifting_apart(1.5, 10);
    let (last_err, off_err) = per_minute[9];
    assert!(off_err > 25.0, "the drift is {off_err}°");
    // Mean over the last minute.
    assert!(last_err < 1.0, "left {last_err}°");
    let shank = c.correction(Joint::LeftLowerLeg).unwrap();
    let thigh = c.correction(Joint::LeftUpperLeg).unwrap();
    // The relative rate is learned: 3 °/min between them.
    let rel_rate = (thigh.rate - shank.rate).to_degrees() * 60.0;
    assert!((rel_rate - 3.0).abs() < 0.2, "{rel_rate} °/min");
    assert!(shank.confidence > 0.5, "{}", shank.confidence);
}

/// Two sensors whose headings drift apart by more than half a turn over a long session
/// (here 12 °/min for 17 minutes: raw sensors' residual gyro biases, or two DMPs at
/// 2 °/min each way over 45 minutes): the fit's errors grow past ±180° while the
/// corrections it applies are angles, so each observation is taken as the turn nearest
/// the fit's own, and the knee stays together through the wrap and after it. (Until
/// 2026-12-17 the observation was the wrapped angle: at the wrap it jumped by a full
/// turn against the fit, which then came apart.)
#[test]
fn headings_that_drift_apart_by_more_than_half_a_turn_stay_together() {
    let (per_minute, _) = knee_drifting_apart(6.0, 17);
    let report = format!("{per_minute:?}");
    // The raw relative heading passes half a turn in the sixteenth minute.
    assert!(per_minute[15].1 > 179.0, "{report}");
    // Before the wrap the corrections lag the fast drift a little (2.6–3.9°: twice the
    // rate prior, 6 °/min per sensor); through and after it they do as well as before.
    let before = per_minute[2..15].iter().map(|m| m.0).fold(0.0, f32::max);
    assert!(before < 4.0, "{report}");
    for (minute, &(corrected, _)) in per_minute.iter().enumerate().skip(15) {
        assert!(
            corrected <= before,
            "minute {minute}: {corrected}°, {report}"
        );
    }
}

/// A forearm and its hand, the hand moving about its usual pose relative to the
/// forearm (flexing and deviating by up to 25°), the forearm swinging and turning. At
/// `loss` the hand's reading turns 40° about the vertical, as a clipped gyro leaves it.
/// The forearm's reading drifts at `-drift` and the hand's at `drift` °/min. Returns the
/// mean error of the hand's corrected heading relative to its forearm's (against the
/// true relative heading, degrees) over [loss + 8 s, loss + 10 s] and over the last 10 s
/// of `end`, the forearm's largest correction after the loss (degrees; with a drift,
/// mostly that drift turned back) and the hand's fitted drift rate at the end (degrees
/// per minute).
fn hand_after_a_heading_loss(loss: f64, told: bool, end: f64, drift: f32) -> (f32, f32, f32, f32) {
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
        let drifted = (drift / 60.0).to_radians() * tf;
        let mut m = [None; Joint::COUNT];
        m[Joint::RightLowerArm.index()] = Some(Quat::from_rotation_y(-drifted) * forearm);
        m[Joint::RightHand.index()] = Some(Quat::from_rotation_y(step + drifted) * hand);
        if told && t >= loss && !lost_told {
            c.heading_lost(Joint::RightHand);
            lost_told = true;
        }
        c.apply(t, &mut m);
        let turned =
            |j: Joint, truth: Quat| vertical_twist(m[j.index()].unwrap() * truth.inverse());
        let error = wrap(turned(Joint::RightHand, hand) - turned(Joint::RightLowerArm, forearm))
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
        let (gathered, after, forearm, rate) = hand_after_a_heading_loss(loss, true, end, 0.0);
        let (untold, untold_after, _, _) = hand_after_a_heading_loss(loss, false, end, 0.0);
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
        // the loss (−1.0, −0.6 and −0.35 °/min here; −0.85, −0.8 and −0.34 before the
        // posture took the twist's true sensitivity, the hand's swing on its forearm
        // reaching 0.45 rad); clearing the rate with the offset gave it the whole
        // offset over the take's age (about 50 °/min).
        assert!(rate.abs() < 1.5, "loss at {loss} s: hand rate {rate} °/min");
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

/// A hand and forearm drifting apart at 9 °/min each way for 21 minutes, so that each
/// fit's error is past half a turn when the hand's heading is lost: the gathered heading
/// is handed to the fit as the turn nearest its own error, and five and a half minutes
/// later the hand is still within 4° of its forearm. (Handed over as the wrapped angle, a full turn
/// against the fit, it pulled the hand's fitted rate to +2.4 °/min and the hand 19.8°
/// off its forearm by the end.)
#[test]
fn a_heading_lost_after_half_a_turn_of_drift_is_handed_over_as_the_nearest_turn() {
    let (loss, end) = (1260.0, 1600.0);
    let (gathered, after, _, rate) = hand_after_a_heading_loss(loss, true, end, 9.0);
    let report = format!(
        "{gathered:.2}° after gathering, {after:.2}° at the end, hand rate {rate:.2} °/min"
    );
    // (The corrections lag a drift this fast by 2–4°, as in the knee's test.)
    assert!(gathered < 5.0, "{report}");
    assert!(after < 4.0, "{report}");
    // The hand's correction turns back 9 °/min: half of the 18 °/min between the two
    // (the fit cannot tell which of them drifts), which here is the hand's own.
    assert!((rate + 9.0).abs() < 1.5, "{report}");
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

/// A limb on the chest, its sensor drifting 2 °/min and the chest's −1 °/min, for
/// `minutes`; `pose(t)` gives the true (chest, limb) world rotations. Per minute, the
/// mean error of the limb's corrected heading relative to the chest's, degrees; and the
/// relative drift rate the fit learned, °/min.
fn limb_on_the_chest(
    minutes: usize,
    limb: Joint,
    pose: impl Fn(f64) -> (Quat, Quat),
) -> (Vec<f32>, f32) {
    let skeleton = body();
    let mut c = HeadingCorrector::new(&skeleton, HeadingSettings::default());
    let (d_limb, d_chest) = (2f32.to_radians() / 60.0, -1f32.to_radians() / 60.0);
    let mut per_minute = vec![0.0f32; minutes];
    for k in 0..(minutes * 6000) {
        let t = k as f64 * 0.01;
        let (chest, truth) = pose(t);
        let mut m = [None; Joint::COUNT];
        m[Joint::Chest.index()] = Some(Quat::from_rotation_y(d_chest * t as f32) * chest);
        m[limb.index()] = Some(Quat::from_rotation_y(d_limb * t as f32) * truth);
        c.apply(t, &mut m);
        let (Some(a), Some(b)) = (c.correction(limb), c.correction(Joint::Chest)) else {
            continue;
        };
        // The corrections cancel the drifts: what is left of their difference.
        let error = wrap(a.angle - b.angle + (d_limb - d_chest) * t as f32);
        per_minute[k / 6000] += error.abs().to_degrees() / 6000.0;
    }
    let rate = |j: Joint| {
        c.correction(j)
            .map_or(f32::NAN, |h| h.rate.to_degrees() * 60.0)
    };
    (per_minute, rate(limb) - rate(Joint::Chest))
}

/// What [`limb_on_the_chest`] gave for ten minutes shows the limb held on the chest:
/// the relative drift (3 °/min) learned within 0.3 °/min, the error under 2° from the
/// third minute on and under 1.5° in the last.
fn held_on_the_chest(limb: &str, (per_minute, rate): (Vec<f32>, f32)) {
    println!("{limb} against chest, per minute: {per_minute:.2?}°; relative rate {rate:.2} °/min");
    assert!(
        (rate + 3.0).abs() < 0.3,
        "{limb}: relative rate {rate} °/min"
    );
    assert!(
        per_minute[2..].iter().all(|&e| e < 2.0),
        "{limb}: {per_minute:?}"
    );
    assert!(per_minute[9] < 1.5, "{limb}: {per_minute:?}");
}

/// 0 → 1 over `[from, from + 1]` with zero slope at both ends.
fn smooth_rise(x: f32, from: f32) -> f32 {
    let x = (x - from).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// A thigh (no pelvis sensor: the chest stands in) that stands for 2 s, comes up for 2 s
/// to a body sitting with its knee up (thigh 40° above horizontal, the hip turned out
/// 0.4 rad), sits 2 s and goes down again, for ten minutes (see [`limb_on_the_chest`]).
fn thigh_standing_and_sitting(minutes: usize) -> (Vec<f32>, f32) {
    limb_on_the_chest(minutes, Joint::LeftUpperLeg, |t| {
        let cycle = (t % 8.0) as f32;
        let up = if cycle < 4.0 {
            smooth_rise(cycle / 2.0, 1.0)
        } else {
            1.0 - smooth_rise(cycle / 2.0, 3.0)
        };
        let sway = 0.05 * (1.3 * t as f32).sin();
        let chest = Quat::from_rotation_y(sway) * Quat::from_rotation_x(0.1 * up);
        // Flexed 130° at the hip, turned out about its own (vertical, while standing)
        // axis, with a little wander either way.
        let twist = 0.1 - 0.4 * up + 0.05 * (0.7 * t as f32).sin();
        let thigh = Quat::from_rotation_y(0.5 * sway)
            * Quat::from_rotation_x(-130f32.to_radians() * up)
            * Quat::from_rotation_y(twist);
        (chest, thigh)
    })
}

#[test]
fn a_thigh_that_stands_and_sits_keeps_its_heading_on_the_trunk() {
    // Held with the twist's true sensitivity to a heading error: sitting with the knee
    // up, the thigh swung 130° against the trunk twists by −1.24° per degree it turns
    // (its axis points 0.64 up), where the vertical component of its axis had been taken
    // for it. (So it was before: the fit took the thigh to drift 3.7 °/min against the
    // chest instead of 3, and the error wandered 0.7–4.2°.) Standing and sitting both
    // twist with a negative sensitivity, so both are on one side of the learned means.
    held_on_the_chest("thigh", thigh_standing_and_sitting(10));
}

#[test]
fn the_twist_sensitivity_is_the_derivative_of_the_twist_under_a_turn_about_the_vertical() {
    // Against a central difference, for random parents and children: small swings,
    // where it is the child axis' vertical component, and large ones, where it is not.
    let mut rng = SimRng::new(7);
    let axis = Vec3::NEG_Y;
    let (mut worst, mut far_from_up) = (0.0f32, 0.0f32);
    for _ in 0..2000 {
        let p = Quat::from_scaled_axis(rng.normal_vec3(0.6));
        let q = Quat::from_scaled_axis(rng.normal_vec3(1.5));
        let r = p.inverse() * q;
        let s = twist_sensitivity(r, axis, p.inverse() * Vec3::Y);
        let h = 1e-3f32;
        let twist = |d: f32| twist_about(p.inverse() * Quat::from_rotation_y(d) * q, axis);
        let numeric = wrap(twist(h) - twist(-h)) / (2.0 * h);
        // Near a swing of half a turn the twist is not defined and moves fast.
        if s.abs() > 20.0 || numeric.abs() > 20.0 {
            continue;
        }
        worst = worst.max((s - numeric).abs());
        far_from_up = far_from_up.max((s - (q * axis).y).abs());
    }
    assert!(worst < 0.02, "off by {worst}");
    assert!(
        far_from_up > 0.5,
        "the axis' vertical component would do ({far_from_up})"
    );
    // For a small swing it is the child axis' vertical component.
    for _ in 0..200 {
        let p = Quat::from_scaled_axis(rng.normal_vec3(0.6));
        let q = p * Quat::from_scaled_axis(rng.normal_vec3(0.02));
        let s = twist_sensitivity(p.inverse() * q, axis, p.inverse() * Vec3::Y);
        assert!((s - (q * axis).y).abs() < 0.05, "{s} vs {}", (q * axis).y);
    }
    // Identity: the child's axis is the parent's, pointing down.
    assert!((twist_sensitivity(Quat::IDENTITY, axis, Vec3::Y) + 1.0).abs() < 1e-6);
}

/// An upper arm (on the chest) that hangs for 3 s, rises in 1 s to 45° above the
/// shoulder out to the side, stays 3 s and comes down again, twisted differently up there
/// (0.5 rad), for ten minutes (see [`limb_on_the_chest`]).
fn arm_hanging_and_raised(minutes: usize) -> (Vec<f32>, f32) {
    limb_on_the_chest(minutes, Joint::LeftUpperArm, |t| {
        let cycle = (t % 8.0) as f32;
        let up = if cycle < 4.0 {
            smooth_rise(cycle, 3.0)
        } else {
            1.0 - smooth_rise(cycle, 7.0)
        };
        let chest = Quat::from_rotation_y(0.05 * (1.3 * t as f32).sin());
        // The left arm's rest axis is +X (T-pose): hanging is −90° about +Z, raised 45°
        // above the shoulder +45°; the twist is about its own axis.
        let lift = (-90f32 + 135.0 * up).to_radians();
        let twist = 0.5 * up + 0.05 * (0.7 * t as f32).sin();
        (
            chest,
            chest * Quat::from_rotation_z(lift) * Quat::from_rotation_x(twist),
        )
    })
}

#[test]
fn an_arm_that_hangs_and_is_raised_keeps_its_heading_on_the_trunk() {
    // Hanging and raised above the shoulder its twist changes with opposite signs under
    // a heading error, and differs: one mean twist per sign is held. (With one mean for
    // both, the error grew to 16° and ended at 8.9°.)
    held_on_the_chest("arm", arm_hanging_and_raised(10));
}
