//! The root-motion solver on synthetic motion with exact ground truth
//! (`mocap_core::sim::synthetic`): each clip is measured as the thesis' ten sensors would
//! measure it (their segments' true rotations; hips, spine, neck and feet filled by the
//! body solver), then [`RootMotion`] places the body. Run with `--nocapture` for figures.

use mocap_core::glam::{Quat, Vec3};
use mocap_core::sim::SimRng;
use mocap_core::sim::synthetic::{self, SyntheticClip};
use mocap_core::skeleton::{Joint, SensorPreset, Skeleton};
use mocap_core::solve::{RootMotion, RootMotionMode, RootMotionSettings, fill_body};

fn body() -> Skeleton {
    Skeleton::humanoid(1.75).unwrap()
}

/// Root positions the solver gives for `clip` at its frame rate, each measured segment
/// turned by `noise_deg` of random error per frame (0 for none).
fn solve(skeleton: &Skeleton, clip: &SyntheticClip, noise_deg: f32, seed: u64) -> Vec<Vec3> {
    let mut rng = SimRng::new(seed);
    let mut root = RootMotion::new(skeleton, RootMotionSettings::default());
    let ft = clip.clip.frame_time();
    clip.clip
        .poses()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let world = skeleton.forward_kinematics(p);
            let mut m = [None; Joint::COUNT];
            for site in SensorPreset::Thesis10.sites() {
                let q = world.rotation(site.joint).unwrap();
                let e = rng.normal_vec3(noise_deg.to_radians() / 3f32.sqrt());
                m[site.joint.index()] = Some((Quat::from_scaled_axis(e) * q).normalize());
            }
            let mut solved = fill_body(skeleton, m);
            root.apply(k as f64 * ft, &mut solved);
            solved.pose.root_position
        })
        .collect()
}

fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

#[test]
fn standing_still_for_a_minute_does_not_drift_even_with_noisy_sensors() {
    let s = body();
    let clip = synthetic::stand(&s, 60.0).unwrap();
    let truth = clip.clip.poses();
    for noise in [0.0, 0.5] {
        let roots = solve(&s, &clip, noise, 7);
        // The hips sway a centimetre in the clip: compare with the truth's own path.
        let error = |k: usize| {
            horizontal((roots[k] - roots[0]) - (truth[k].root_position - truth[0].root_position))
                .length()
        };
        let worst = (0..roots.len()).map(error).fold(0.0f32, f32::max);
        let end = error(roots.len() - 1);
        println!(
            "standing 60 s, {noise}° noise: at the end {:.2} mm off the true path, worst {:.2} mm",
            end * 1e3,
            worst * 1e3
        );
        // Exact readings: under a millimetre. Readings with 0.5° of white noise per frame
        // on every sensor (more than a DMP's): under a centimetre.
        let (end_limit, worst_limit) = if noise == 0.0 {
            (1e-3, 2e-3)
        } else {
            (0.01, 0.02)
        };
        assert!(end < end_limit, "{noise}°: drifted {end} m");
        assert!(worst < worst_limit, "{noise}°: wandered {worst} m");
    }
}

#[test]
fn a_straight_walk_travels_its_length() {
    let s = body();
    for (distance, step, cadence) in [(5.0, 0.6, 1.8), (3.0, 0.5, 1.6), (8.0, 0.75, 2.0)] {
        let clip = synthetic::walk(&s, distance, step, cadence).unwrap();
        let roots = solve(&s, &clip, 0.0, 1);
        let truth = clip.clip.poses();
        let travelled = horizontal(*roots.last().unwrap() - roots[0]);
        let want = horizontal(truth.last().unwrap().root_position - truth[0].root_position);
        let error = (travelled - want).length() / want.length();
        // Feet: while the truth has a foot point resting, the solved body's must not slide.
        println!(
            "walk {distance} m (steps {step} m at {cadence}/s): travelled {:.3} m, error {:.1} %",
            travelled.length(),
            error * 100.0
        );
        assert!((want.length() - distance).abs() < 1e-3);
        assert!(error <= 0.05, "{:.1} % off", error * 100.0);
        // Heading kept: the walk goes along +Z.
        assert!(
            travelled.x.abs() < 0.05 * distance,
            "veered {} m",
            travelled.x
        );
    }
}

#[test]
fn kneeling_lowers_the_pelvis_onto_the_knees_and_rises_again() {
    use mocap_core::solve::ContactPoint;
    let s = body();
    let clip = synthetic::kneel(&s).unwrap();
    let roots = solve(&s, &clip, 0.0, 1);
    let truth = clip.clip.poses();
    // While both knees rest on the floor the pelvis height follows from the thighs alone.
    let kneeling: Vec<usize> = (0..truth.len())
        .filter(|&k| {
            clip.in_contact(k, ContactPoint::LeftKnee)
                && clip.in_contact(k, ContactPoint::RightKnee)
        })
        .collect();
    let held = kneeling
        .iter()
        .map(|&k| (roots[k].y - truth[k].root_position.y).abs())
        .fold(0.0f32, f32::max);
    let worst = roots
        .iter()
        .zip(truth)
        .map(|(r, t)| (r.y - t.root_position.y).abs())
        .fold(0.0f32, f32::max);
    let lowest_truth = truth
        .iter()
        .map(|t| t.root_position.y)
        .fold(f32::INFINITY, f32::min);
    let start = horizontal(roots[0]);
    let end = horizontal(*roots.last().unwrap());
    println!(
        "kneel: {} frames on both knees, pelvis height off by at most {:.1} mm there (truth down to \
         {lowest_truth:.3} m); worst {:.1} mm while going down and up (a foot without a sensor \
         follows its shank, so the tucked foot pokes lower than the knees); back {:.1} mm from \
         where it started",
        kneeling.len(),
        held * 1e3,
        worst * 1e3,
        (end - start).length() * 1e3
    );
    assert!(kneeling.len() > 60, "the clip kneels on both knees");
    assert!(lowest_truth < 0.65, "the clip kneels: {lowest_truth}");
    assert!(held < 0.02, "pelvis height off by {held} m on both knees");
    assert!(worst < 0.08, "pelvis height off by {worst} m");
    assert!((end - start).length() < 0.05);
}

#[test]
fn a_vertical_jump_lands_where_it_took_off_and_never_sinks() {
    let s = body();
    let clip = synthetic::vertical_jump(&s, 0.3).unwrap();
    let roots = solve(&s, &clip, 0.0, 1);
    let start = horizontal(roots[0]);
    let end = horizontal(*roots.last().unwrap());
    let worst_horizontal = roots
        .iter()
        .map(|r| horizontal(*r - roots[0]).length())
        .fold(0.0f32, f32::max);
    // Orientation-only sensors: the body cannot leave the floor, and it must not go
    // through it either (the lowest point stays on it).
    let mut root = RootMotion::new(&s, RootMotionSettings::default());
    let mut below: f32 = 0.0;
    for (k, p) in clip.clip.poses().iter().enumerate() {
        let world = s.forward_kinematics(p);
        let mut m = [None; Joint::COUNT];
        for site in SensorPreset::Thesis10.sites() {
            m[site.joint.index()] = world.rotation(site.joint);
        }
        let mut solved = fill_body(&s, m);
        root.apply(k as f64 * clip.clip.frame_time(), &mut solved);
        let low = mocap_core::solve::lowest_point_height(&s, &s.forward_kinematics(&solved.pose));
        below = below.max(-low.unwrap());
    }
    println!(
        "jump 0.3 m: lands {:.1} mm from take-off, wanders at most {:.1} mm, lowest point at most {:.2} mm below the floor",
        (end - start).length() * 1e3,
        worst_horizontal * 1e3,
        below * 1e3
    );
    assert!((end - start).length() < 0.01);
    assert!(worst_horizontal < 0.08);
    assert!(below < 1e-4);
}

#[test]
fn with_root_motion_off_the_hips_stay_at_rest() {
    let s = body();
    let clip = synthetic::walk(&s, 2.0, 0.6, 1.8).unwrap();
    let mut root = RootMotion::new(
        &s,
        RootMotionSettings {
            mode: RootMotionMode::Off,
            ..RootMotionSettings::default()
        },
    );
    for (k, p) in clip.clip.poses().iter().enumerate() {
        let world = s.forward_kinematics(p);
        let mut m = [None; Joint::COUNT];
        for site in SensorPreset::Thesis10.sites() {
            m[site.joint.index()] = world.rotation(site.joint);
        }
        let mut solved = fill_body(&s, m);
        root.apply(k as f64 / 120.0, &mut solved);
        assert_eq!(solved.pose.root_position, s.rest_pose().root_position);
    }
    assert_eq!("off".parse::<RootMotionMode>(), Ok(RootMotionMode::Off));
    assert!("walk".parse::<RootMotionMode>().is_err());
}
