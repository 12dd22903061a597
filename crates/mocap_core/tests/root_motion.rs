//! The root-motion solver on synthetic motion with exact ground truth
//! (`mocap_core::sim::synthetic`): each clip is measured as the thesis' ten sensors would
//! measure it (their segments' true rotations; hips, spine, neck and feet filled by the
//! body solver), then [`RootMotion`] places the body. Run with `--nocapture` for figures.

use mocap_core::glam::{Quat, Vec3};
use mocap_core::sim::SimRng;
use mocap_core::sim::synthetic::{self, SyntheticClip};
use mocap_core::skeleton::{Joint, SensorPreset, Skeleton};
use mocap_core::solve::{
    BodyAcceleration, RootMotion, RootMotionMode, RootMotionSettings, Support, fill_body,
};

fn body() -> Skeleton {
    Skeleton::humanoid(1.75).unwrap()
}

/// Root positions the solver gives for `clip` at its frame rate (default settings), each
/// measured segment turned by `noise_deg` of random error per frame (0 for none).
fn solve(skeleton: &Skeleton, clip: &SyntheticClip, noise_deg: f32, seed: u64) -> Vec<Vec3> {
    solve_poses(
        skeleton,
        clip,
        RootMotionSettings::default(),
        noise_deg,
        seed,
    )
    .iter()
    .map(|p| p.root_position)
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

/// The thesis' ten segments of `clip` measured exactly, each frame through `root` with
/// what `accel(k)` says the accelerometers feel; the solved root positions and the
/// lowest point's height of each frame.
fn fly(
    s: &Skeleton,
    clip: &SyntheticClip,
    accel: impl Fn(usize) -> BodyAcceleration,
) -> (Vec<Vec3>, Vec<f32>) {
    let mut root = RootMotion::new(s, RootMotionSettings::default());
    let (mut roots, mut lows) = (Vec::new(), Vec::new());
    for (k, p) in clip.clip.poses().iter().enumerate() {
        let world = s.forward_kinematics(p);
        let mut m = [None; Joint::COUNT];
        for site in SensorPreset::Thesis10.sites() {
            m[site.joint.index()] = world.rotation(site.joint);
        }
        let mut solved = fill_body(s, m);
        root.apply_with(k as f64 * clip.clip.frame_time(), &mut solved, accel(k));
        roots.push(solved.pose.root_position);
        let low = mocap_core::solve::lowest_point_height(s, &s.forward_kinematics(&solved.pose));
        lows.push(low.unwrap());
    }
    (roots, lows)
}

#[test]
fn with_accelerometers_a_vertical_jump_flies_under_gravity_and_lands_where_it_took_off() {
    let s = body();
    let clip = synthetic::vertical_jump(&s, 0.3).unwrap();
    let poses = clip.clip.poses();
    let dt = clip.clip.frame_time() as f32;
    // Accelerometers that feel free fall exactly while nothing rests on the floor, and
    // the hips' own vertical acceleration (central differences of the clip's root).
    let accel = |k: usize| {
        let y = |i: usize| poses[i.min(poses.len() - 1)].root_position.y;
        let vertical = (k > 0).then(|| (y(k + 1) - 2.0 * y(k) + y(k - 1)) / (dt * dt));
        BodyAcceleration {
            support: if clip.is_supported(k) {
                Support::Loaded
            } else {
                Support::FreeFall
            },
            vertical,
        }
    };
    let (roots, lows) = fly(&s, &clip, accel);
    let take_off = (0..poses.len())
        .find(|&k| !clip.is_supported(k))
        .expect("the clip flies")
        - 1;
    let landing = (take_off + 1..poses.len())
        .find(|&k| clip.is_supported(k))
        .expect("the clip lands");
    let apex = roots.iter().map(|r| r.y).fold(f32::MIN, f32::max);
    let rise = apex - roots[take_off].y;
    let truth_rise = poses
        .iter()
        .map(|p| p.root_position.y)
        .fold(f32::MIN, f32::max)
        - poses[take_off].root_position.y;
    // In the air the whole time the clip is, and on the floor again once it lands.
    let airborne = (take_off + 2..landing - 1).all(|k| lows[k] > 0.0);
    let down = lows[landing + 5].abs();
    let below = lows.iter().fold(0.0f32, |m, &l| m.max(-l));
    let drift = horizontal(*roots.last().unwrap() - roots[0]).length();
    // Without accelerometers the same readings keep the body on the floor.
    let (grounded, grounded_lows) = fly(&s, &clip, |_| BodyAcceleration::default());
    let grounded_rise =
        grounded.iter().map(|r| r.y).fold(f32::MIN, f32::max) - grounded[take_off].y;
    println!(
        "jump 0.3 m with accelerometers: rises {:.1} mm above take-off (truth {:.1} mm, \
         without accelerometers {:.1} mm), lowest point {:.2} mm off the floor 5 frames \
         after landing, at most {:.2} mm below it, lands {:.1} mm from its start",
        rise * 1e3,
        truth_rise * 1e3,
        grounded_rise * 1e3,
        down * 1e3,
        below * 1e3,
        drift * 1e3
    );
    // The take-off velocity blends the legs' (which rise less than the truth's: the
    // sensorless feet follow their shanks) into the accelerometers' over 1 s, so the
    // rise comes out a little short.
    assert!(
        rise > 0.85 * truth_rise && rise < 1.02 * truth_rise,
        "{rise} against {truth_rise}"
    );
    // Without them the lowest point stays on the floor throughout. The hips are highest
    // standing straight after the landing, 2 cm above the take-off frame, where the legs
    // still lean over feet that stand on their balls (turned up by the ankle's 10°).
    assert!(grounded_lows.iter().all(|l| l.abs() < 1e-4));
    assert!(grounded_rise < 0.1 * truth_rise);
    assert!(airborne, "the body touched the floor during the flight");
    assert!(down < 1e-3);
    assert!(below < 1e-4);
    assert!(drift < 0.01);
}

#[test]
fn a_free_fall_the_legs_do_not_rise_into_does_not_lift_a_standing_body() {
    // Accelerometers reporting free fall while the body stands still (a glitch, a
    // dropped sensor rack): nothing took off, so nothing flies.
    let s = body();
    let clip = synthetic::stand(&s, 2.0).unwrap();
    let accel = |k: usize| BodyAcceleration {
        support: if (60..90).contains(&k) {
            Support::FreeFall
        } else {
            Support::Loaded
        },
        vertical: Some(0.0),
    };
    let (roots, lows) = fly(&s, &clip, accel);
    let (grounded, _) = fly(&s, &clip, |_| BodyAcceleration::default());
    let moved = roots
        .iter()
        .zip(&grounded)
        .map(|(r, g)| (*r - *g).length())
        .fold(0.0f32, f32::max);
    let off_floor = lows.iter().fold(0.0f32, |m, &l| m.max(l.abs()));
    assert!(moved < 1e-4, "{moved}");
    assert!(off_floor < 1e-4, "{off_floor}");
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

/// Poses the solver gives for `clip` with `settings`, each measured segment turned by
/// `noise_deg` (RMS angle) of white noise per frame.
fn solve_poses(
    skeleton: &Skeleton,
    clip: &SyntheticClip,
    settings: RootMotionSettings,
    noise_deg: f32,
    seed: u64,
) -> Vec<mocap_core::skeleton::Pose> {
    let mut rng = SimRng::new(seed);
    let mut root = RootMotion::new(skeleton, settings);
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
            solved.pose
        })
        .collect()
}

/// Mean horizontal speed (m/s) of the foot points over the frames where the clip's truth
/// has them resting on the floor (`SyntheticClip::in_contact` at frames k − 1 and k).
fn planted_foot_speed(
    skeleton: &Skeleton,
    clip: &SyntheticClip,
    poses: &[mocap_core::skeleton::Pose],
) -> f32 {
    use mocap_core::solve::{ContactPoint, ContactPoints};
    let points = ContactPoints::new(skeleton);
    let (mut at, mut before) = (Vec::new(), Vec::new());
    let (mut sum, mut count) = (0.0f32, 0usize);
    for k in 1..poses.len() {
        points.positions(&skeleton.forward_kinematics(&poses[k]), &mut at);
        points.positions(&skeleton.forward_kinematics(&poses[k - 1]), &mut before);
        for (i, &(p, _, _)) in points.points().iter().enumerate() {
            let foot = matches!(
                p,
                ContactPoint::LeftHeel
                    | ContactPoint::LeftBall
                    | ContactPoint::RightHeel
                    | ContactPoint::RightBall
            );
            if foot && clip.in_contact(k, p) && clip.in_contact(k - 1, p) {
                sum += horizontal(at[i] - before[i]).length();
                count += 1;
            }
        }
    }
    assert!(count > 0, "the clip plants its feet");
    sum / count as f32 / clip.clip.frame_time() as f32
}

#[test]
fn planted_feet_stay_put_under_sensor_noise_and_steps_still_move_the_body() {
    // 0.3° of white noise per sensor per frame (the simulated DMP's) shakes the leg shape
    // by L·θ ≈ 0.9 m · 0.3° ≈ 5 mm per frame. Unheld, two planted feet split that
    // disagreement (the root is their mean) and slide at a few tenths of a m/s. Held,
    // each leg is turned about its hip so its foot, carried without tilting and with
    // its heading held, is back on its pins; what is left is of second order in the
    // noise (the ankle moves on a sphere about the hip, |Δ|² / 2L ≈ 0.01 mm for
    // Δ = 5 mm) plus heel and ball disagreeing with their pins by the heading noise the
    // hold lets through: far below 0.05 m/s (0.4 mm per frame at 120 fps).
    let s = body();
    let off = RootMotionSettings {
        hold_feet: false,
        ..RootMotionSettings::default()
    };
    let stand = synthetic::stand(&s, 10.0).unwrap();
    let held = solve_poses(&s, &stand, RootMotionSettings::default(), 0.3, 3);
    let free = solve_poses(&s, &stand, off, 0.3, 3);
    let (v_held, v_free) = (
        planted_foot_speed(&s, &stand, &held),
        planted_foot_speed(&s, &stand, &free),
    );
    println!(
        "stand 10 s, 0.3° noise: planted feet slide at {v_held:.4} m/s held, {v_free:.4} m/s unheld"
    );
    assert!(v_free > 0.2, "the noise shakes unheld feet ({v_free} m/s)");
    assert!(v_held < 0.05, "held feet slide at {v_held} m/s");

    // Walking, the solver slides a planted point even on exact readings (a foot without
    // a sensor follows its shank, so a heel lifting off a still ball, or coming down
    // behind it, moves the point it rolls on): that is the floor. Held, the noise adds
    // little to it: at most 0.3 mm per frame (0.036 m/s at 120 fps), a sixteenth of the
    // 5 mm it shakes a leg by (a foot the readings lift off the floor is not held).
    let walk = synthetic::walk(&s, 5.0, 0.6, 1.8).unwrap();
    let exact = solve_poses(&s, &walk, RootMotionSettings::default(), 0.0, 3);
    let held = solve_poses(&s, &walk, RootMotionSettings::default(), 0.3, 3);
    let free = solve_poses(&s, &walk, off, 0.3, 3);
    let (v_exact, v_held, v_free) = (
        planted_foot_speed(&s, &walk, &exact),
        planted_foot_speed(&s, &walk, &held),
        planted_foot_speed(&s, &walk, &free),
    );
    println!(
        "walk 5 m: planted feet slide at {v_exact:.4} m/s on exact readings; with 0.3° noise \
         {v_held:.4} m/s held, {v_free:.4} m/s unheld"
    );
    assert!(
        v_free > v_exact + 0.1,
        "the noise shakes unheld feet ({v_free} m/s)"
    );
    assert!(v_held < v_exact + 0.036, "held feet slide at {v_held} m/s");

    // Real steps still move the body: the noisy walk travels its length (within the 5 %
    // of the exact walks) and stays on its line.
    let truth = walk.clip.poses();
    let travelled = horizontal(held.last().unwrap().root_position - held[0].root_position);
    let want = horizontal(truth.last().unwrap().root_position - truth[0].root_position);
    let error = (travelled - want).length() / want.length();
    println!(
        "walk 5 m, 0.3° noise, feet held: travelled {:.3} m, error {:.1} %",
        travelled.length(),
        error * 100.0
    );
    assert!(error <= 0.05, "{:.1} % off", error * 100.0);
    assert!(travelled.x.abs() < 0.25, "veered {} m", travelled.x);
}

/// The thesis' ten segments of `pose` as its sensors measure them, each turned by 0.3°
/// of random error (the suit's noise).
fn noisy_thesis10(
    skeleton: &Skeleton,
    pose: &mocap_core::skeleton::Pose,
    rng: &mut SimRng,
) -> [Option<Quat>; Joint::COUNT] {
    let world = skeleton.forward_kinematics(pose);
    let mut m = [None; Joint::COUNT];
    for site in SensorPreset::Thesis10.sites() {
        let e = rng.normal_vec3(0.3f32.to_radians() / 3f32.sqrt());
        m[site.joint.index()] =
            Some(Quat::from_scaled_axis(e) * world.rotation(site.joint).unwrap());
    }
    m
}

#[test]
fn a_repeated_frame_gives_the_same_pose_with_its_feet_held() {
    let s = body();
    // Walking the legs are held mostly by turns about the hips, sitting on the floor
    // mostly by bending the knees.
    for clip in [
        synthetic::walk(&s, 2.0, 0.6, 1.8).unwrap(),
        synthetic::sit(&s).unwrap(),
    ] {
        same_pose_for_each_frame_repeated(&s, &clip);
    }
}

fn same_pose_for_each_frame_repeated(s: &Skeleton, clip: &SyntheticClip) {
    let mut rng = SimRng::new(5);
    let mut root = RootMotion::new(s, RootMotionSettings::default());
    for (k, p) in clip.clip.poses().iter().enumerate() {
        let m = noisy_thesis10(s, p, &mut rng);
        let t = k as f64 * clip.clip.frame_time();
        let mut first = fill_body(s, m);
        root.apply(t, &mut first);
        let mut again = fill_body(s, m);
        root.apply(t, &mut again);
        assert_eq!(
            again.pose.root_position, first.pose.root_position,
            "{} frame {k}",
            clip.name
        );
        for j in Joint::ALL {
            let (a, b) = (first.pose.rotation(j), again.pose.rotation(j));
            assert!(
                a.abs_diff_eq(b, 1e-6) || a.abs_diff_eq(-b, 1e-6),
                "{} frame {k} {j:?}: {a} vs {b}",
                clip.name
            );
        }
    }
}

/// A standing body whose legs lean forward from the hips by `lean` (about the body's left,
/// so the feet swing back and each sensorless foot, following its shank, points its
/// toes down by `lean`), the right leg optionally lifted off the floor instead (thigh
/// forward 60°, shank hanging back by `lean`). Returns the feet's toe-down pitch after
/// root motion, degrees.
fn feet_pitch_after_root_motion(
    lean_deg: f32,
    lift_right: bool,
    settings: RootMotionSettings,
) -> [f32; 2] {
    let s = body();
    let lean = Quat::from_rotation_x(lean_deg.to_radians());
    let mut measured: [Option<Quat>; Joint::COUNT] = [None; Joint::COUNT];
    measured[Joint::Chest.index()] = Some(Quat::IDENTITY);
    measured[Joint::Head.index()] = Some(Quat::IDENTITY);
    for j in [
        Joint::LeftUpperLeg,
        Joint::LeftLowerLeg,
        Joint::RightUpperLeg,
        Joint::RightLowerLeg,
    ] {
        measured[j.index()] = Some(lean);
    }
    if lift_right {
        measured[Joint::RightUpperLeg.index()] = Some(Quat::from_rotation_x(-60f32.to_radians()));
    }
    let mut solved = fill_body(&s, measured);
    let mut root = RootMotion::new(&s, settings);
    root.apply(0.0, &mut solved);
    [Joint::LeftFoot, Joint::RightFoot].map(|foot| {
        let toes = solved.world[foot.index()] * Vec3::Z;
        (-toes.y)
            .atan2(Vec3::new(toes.x, 0.0, toes.z).length())
            .to_degrees()
    })
}

#[test]
fn a_foot_standing_on_its_ball_bends_at_the_ankle_and_a_lifted_one_does_not() {
    let default = RootMotionSettings::default();
    assert_eq!(default.ankle_dorsiflexion_deg, 10.0);
    // Shanks leaning 25° forward over both feet: each foot stands on its ball, its heel
    // higher than the levelling band (below: unbent, it stays at 25°), and turns up by
    // the ankle's 10°.
    let both = feet_pitch_after_root_motion(25.0, false, default);
    println!("both feet loaded, shanks 25° forward: feet {both:?}° toes down");
    for pitch in both {
        assert!(
            (pitch - 15.0).abs() < 0.01,
            "toes down {pitch}°, want 25 − 10"
        );
    }
    // Without the ankle's bend the feet stay on their shanks' line.
    let stiff = feet_pitch_after_root_motion(
        25.0,
        false,
        RootMotionSettings {
            ankle_dorsiflexion_deg: 0.0,
            ..default
        },
    );
    for pitch in stiff {
        assert!((pitch - 25.0).abs() < 0.01, "toes down {pitch}°, want 25");
    }
    // An absurd setting does not break the solve: NaN or a negative bend is none, an
    // endless one levels the foot.
    for (bend, want) in [(f32::NAN, 25.0), (-10.0, 25.0), (f32::INFINITY, 0.0)] {
        let feet = feet_pitch_after_root_motion(
            25.0,
            false,
            RootMotionSettings {
                ankle_dorsiflexion_deg: bend,
                ..default
            },
        );
        for pitch in feet {
            assert!(
                (pitch - want).abs() < 0.01,
                "bend {bend}: toes down {pitch}°"
            );
        }
    }
    // A lean within the ankle's 10° is levelled completely.
    for pitch in feet_pitch_after_root_motion(6.0, false, default) {
        assert!(pitch.abs() < 0.01, "toes down {pitch}°, want level");
    }
    // A foot in the air keeps its shank's line; the standing one still bends.
    let [left, right] = feet_pitch_after_root_motion(25.0, true, default);
    println!("right leg lifted: left {left:.2}°, right {right:.2}° toes down");
    assert!((left - 15.0).abs() < 0.01, "standing foot {left}°");
    assert!((right - 25.0).abs() < 0.01, "lifted foot {right}°");
}

/// For the kneel clip solved with `settings` (exact sensors, or `noise_deg` of noise):
/// the highest any foot's lowest point rises above the floor while both knees rest on it
/// (metres), the largest turn of a foot between frames anywhere in the clip (degrees),
/// the planted feet's mean speed (m/s), and theirs while both knees rest on the floor.
fn kneeling_feet(settings: RootMotionSettings, noise_deg: f32) -> (f32, f32, f32, f32) {
    use mocap_core::solve::{ContactPoint, ContactPoints};
    let s = body();
    let clip = synthetic::kneel(&s).unwrap();
    let poses = solve_poses(&s, &clip, settings, noise_deg, 3);
    let points = ContactPoints::new(&s);
    let mut at = Vec::new();
    let (mut hover, mut turn) = (0.0f32, 0.0f32);
    let mut before: Option<[Quat; 2]> = None;
    let (mut last, mut slide, mut slides) = (Vec::new(), 0.0f32, 0usize);
    for (k, pose) in poses.iter().enumerate() {
        let world = s.forward_kinematics(pose);
        let feet = [Joint::LeftFoot, Joint::RightFoot].map(|f| world.rotation(f).unwrap());
        if let Some(b) = before {
            for (a, b) in feet.iter().zip(b) {
                turn = turn.max(a.angle_between(b).to_degrees());
            }
        }
        before = Some(feet);
        points.positions(&world, &mut at);
        let both = |k: usize| {
            clip.in_contact(k, ContactPoint::LeftKnee)
                && clip.in_contact(k, ContactPoint::RightKnee)
        };
        if both(k) {
            for foot in [Joint::LeftFoot, Joint::RightFoot] {
                let low = points
                    .points()
                    .iter()
                    .zip(&at)
                    .filter(|((p, _, _), _)| p.foot() == Some(foot))
                    .map(|(_, q)| q.y)
                    .fold(f32::INFINITY, f32::min);
                hover = hover.max(low);
            }
            if k > 0 && both(k - 1) {
                for (i, &(p, _, _)) in points.points().iter().enumerate() {
                    if p.is_foot() && clip.in_contact(k, p) && clip.in_contact(k - 1, p) {
                        slide += horizontal(at[i] - last[i]).length();
                        slides += 1;
                    }
                }
            }
        }
        std::mem::swap(&mut last, &mut at);
    }
    let kneeling_slide = slide / slides.max(1) as f32 / clip.clip.frame_time() as f32;
    assert!(slides > 100, "the clip rests its feet while kneeling");
    (
        hover,
        turn,
        planted_foot_speed(&s, &clip, &poses),
        kneeling_slide,
    )
}

#[test]
fn a_kneeling_legs_foot_rests_on_the_floor_and_leaves_it_smoothly() {
    let default = RootMotionSettings::default();
    assert_eq!(default.kneeling_foot_deg, 30.0);
    let off = RootMotionSettings {
        kneeling_foot_deg: 0.0,
        ..default
    };
    let (hover, turn, speed, _) = kneeling_feet(default, 0.0);
    let (hover_off, turn_off, speed_off, _) = kneeling_feet(off, 0.0);
    println!(
        "kneeling on both knees, exact sensors: feet up to {:.1} mm above the floor ({:.1} mm \
         following their shanks); largest turn of a foot between frames {turn:.2}° \
         ({turn_off:.2}°); planted feet {speed:.3} m/s ({speed_off:.3})",
        hover * 1e3,
        hover_off * 1e3
    );
    // Following their near-horizontal shanks, the tucked feet hang 4 cm in the air; turned
    // at the ankle they rest on the floor (the clip's tucked toes ask for a little more
    // than 30°, so they stay 4 mm up; 7 mm while the second knee's foot comes down).
    assert!(
        hover_off > 0.035,
        "the clip's feet hang {hover_off} m without the turn"
    );
    assert!(hover < 0.008, "kneeling feet {hover} m above the floor");
    // The turn comes and goes smoothly: no foot turns between two frames by much more
    // than the most its shank turns it (levelled and bent at the ankle as a standing
    // foot is; the hold about the ankle adds a little); and the feet slide no more than
    // without it.
    assert!(turn <= turn_off + 0.5, "a foot turned {turn}° in one frame");
    assert!(
        speed < speed_off + 0.005,
        "planted feet {speed} m/s, {speed_off} without"
    );

    // Under 0.3° of noise per segment the turn (smoothed over 0.1 s) does not shake the
    // feet: they slide less than hanging in the air, where nothing holds them.
    let (hover, _, speed, kneeling) = kneeling_feet(default, 0.3);
    let (_, _, speed_off, _) = kneeling_feet(off, 0.3);
    // Held about the ankle: without the hold the resting feet move with the shanks' noise.
    let (_, _, _, unheld) = kneeling_feet(
        RootMotionSettings {
            hold_feet: false,
            ..default
        },
        0.3,
    );
    println!(
        "0.3° noise: feet up to {:.1} mm above the floor; planted feet {speed:.3} m/s \
         ({speed_off:.3} following their shanks), on both knees {kneeling:.3} m/s \
         ({unheld:.3} unheld)",
        hover * 1e3
    );
    assert!(hover < 0.012, "kneeling feet {hover} m above the floor");
    assert!(speed < 0.85 * speed_off, "{speed} m/s against {speed_off}");
    assert!(
        kneeling < 0.8 * unheld,
        "{kneeling} m/s on both knees, {unheld} unheld"
    );

    // An absurd setting does not break the solve: NaN or a negative limit is none (the
    // feet hang as without the turn), an endless one is half a turn (they rest on the
    // floor, the first turn that touches it, not a flip).
    for (limit, rests) in [(f32::NAN, false), (-30.0, false), (f32::INFINITY, true)] {
        let (hover, turn, _, _) = kneeling_feet(
            RootMotionSettings {
                kneeling_foot_deg: limit,
                ..default
            },
            0.0,
        );
        println!(
            "limit {limit}: feet up to {:.1} mm, turn up to {turn:.2}°",
            hover * 1e3
        );
        // Unlimited, the foot turns a little farther than 30° (onto the floor), so a
        // little faster, but never flips over.
        assert!(
            turn <= turn_off + 1.5,
            "limit {limit}: turned {turn}° in one frame"
        );
        if rests {
            assert!(hover < 0.012, "limit {limit}: feet {hover} m up");
        } else {
            assert_eq!(hover, hover_off, "limit {limit}");
        }
    }
}

#[test]
fn a_repeated_frame_gives_the_same_pose_while_kneeling() {
    let s = body();
    let clip = synthetic::kneel(&s).unwrap();
    let mut rng = SimRng::new(9);
    // One solver sees every frame twice, the other once: a repeated frame gives exactly
    // the same body and changes nothing the next frames depend on.
    let mut root = RootMotion::new(&s, RootMotionSettings::default());
    let mut once = RootMotion::new(&s, RootMotionSettings::default());
    let mut rested = 0;
    for (k, p) in clip.clip.poses().iter().enumerate() {
        let m = noisy_thesis10(&s, p, &mut rng);
        let t = k as f64 * clip.clip.frame_time();
        let filled = fill_body(&s, m);
        let mut first = filled.clone();
        root.apply(t, &mut first);
        let mut again = filled.clone();
        root.apply(t, &mut again);
        assert_eq!(again, first, "frame {k}");
        let mut single = filled.clone();
        once.apply(t, &mut single);
        assert_eq!(single, first, "frame {k}");
        // Count the frames where a foot was turned off its shank's line by more than
        // levelling could (the kneeling feet).
        for foot in [Joint::LeftFoot, Joint::RightFoot] {
            let turn = first.world[foot.index()].angle_between(filled.world[foot.index()]);
            if turn > 12f32.to_radians() {
                rested += 1;
            }
        }
    }
    assert!(
        rested > 200,
        "the kneeling feet rested on {rested} foot-frames"
    );
}

#[test]
fn a_kneeling_foot_follows_its_shank_again_once_feet_are_no_longer_levelled() {
    use mocap_core::solve::ContactPoint;
    let s = body();
    let clip = synthetic::kneel(&s).unwrap();
    let mut root = RootMotion::new(&s, RootMotionSettings::default());
    let kneeling: Vec<usize> = (0..clip.clip.poses().len())
        .filter(|&k| {
            clip.in_contact(k, ContactPoint::LeftKnee)
                && clip.in_contact(k, ContactPoint::RightKnee)
        })
        .collect();
    let switch = kneeling[kneeling.len() / 2];
    let (mut turned_before, mut turned_after) = (0.0f32, 0.0f32);
    for (k, p) in clip.clip.poses().iter().enumerate() {
        if k == switch {
            root.set_settings(RootMotionSettings {
                level_feet: false,
                ..RootMotionSettings::default()
            });
        }
        let world = s.forward_kinematics(p);
        let mut m = [None; Joint::COUNT];
        for site in SensorPreset::Thesis10.sites() {
            m[site.joint.index()] = world.rotation(site.joint);
        }
        let filled = fill_body(&s, m);
        let mut solved = filled.clone();
        root.apply(k as f64 * clip.clip.frame_time(), &mut solved);
        if kneeling.contains(&k) {
            let foot = Joint::RightFoot.index();
            let turn = solved.world[foot]
                .angle_between(filled.world[foot])
                .to_degrees();
            if k < switch {
                turned_before = turned_before.max(turn);
            } else {
                turned_after = turned_after.max(turn);
            }
        }
    }
    println!(
        "kneeling right foot turned off its shank's line by up to {turned_before:.1}°,          {turned_after:.3}° once feet are no longer levelled"
    );
    assert!(turned_before > 25.0, "{turned_before}°");
    // Nothing of the kneeling state stays: no ankle turn, no hold (the foot hangs off the
    // floor), not even the heading hold's 1°.
    assert!(turned_after < 0.01, "{turned_after}°");
}

/// For the sit clip solved with `settings` (`noise_deg` of sensor noise): the highest a
/// heel rises above the floor while the truth squats deepest (both feet flat, 1.9–2.3 s),
/// the largest hips height error while the truth sits on the floor, the planted feet's
/// mean speed, and how far the root ends from where it started (metres, m/s).
fn sitting(settings: RootMotionSettings, noise_deg: f32) -> (f32, f32, f32, f32) {
    use mocap_core::solve::{ContactPoint, ContactPoints};
    let s = body();
    let clip = synthetic::sit(&s).unwrap();
    let poses = solve_poses(&s, &clip, settings, noise_deg, 5);
    let points = ContactPoints::new(&s);
    let heels: Vec<usize> = points
        .points()
        .iter()
        .enumerate()
        .filter(|(_, (p, _, _))| matches!(p, ContactPoint::LeftHeel | ContactPoint::RightHeel))
        .map(|(i, _)| i)
        .collect();
    let (mut heel_up, mut hips_off) = (0.0f32, 0.0f32);
    let mut at = Vec::new();
    for (k, (pose, truth)) in poses.iter().zip(clip.clip.poses()).enumerate() {
        let t = k as f64 * clip.clip.frame_time();
        if (1.9..=2.3).contains(&t) {
            points.positions(&s.forward_kinematics(pose), &mut at);
            heel_up = heels.iter().map(|&i| at[i].y).fold(heel_up, f32::max);
        }
        if clip.in_contact(k, ContactPoint::Seat) {
            hips_off = hips_off.max((pose.root_position.y - truth.root_position.y).abs());
        }
    }
    let moved = horizontal(poses.last().unwrap().root_position - poses[0].root_position).length();
    (
        heel_up,
        hips_off,
        planted_foot_speed(&s, &clip, &poses),
        moved,
    )
}

#[test]
fn sitting_on_the_floor_rests_the_soles_and_the_seat_on_it_and_holds_the_feet() {
    let default = RootMotionSettings::default();
    assert_eq!(default.deep_knee_plantarflexion_deg, 35.0);
    assert_eq!(default.hold_knee_deg, 1.0);
    for noise in [0.0, 0.3] {
        let (heel_up, hips_off, skate, moved) = sitting(default, noise);
        // Feet fixed to shanks that lean back stand on their heels, toes up, and hold
        // the seat above the floor: the measurement can fail.
        let on_heels = RootMotionSettings {
            deep_knee_plantarflexion_deg: 0.0,
            ..default
        };
        let (_, heels_hips_off, ..) = sitting(on_heels, noise);
        // Held only by turns about the hips, the feet of the forward-reaching legs slide
        // with the noise (a turn moves an ankle only across its leg).
        let turned_only = RootMotionSettings {
            hold_knee_deg: 0.0,
            ..default
        };
        let (.., turned_skate, _) = sitting(turned_only, noise);
        println!(
            "sit, {noise}° noise: sitting, hips at most {hips_off:.3} m off ({heels_hips_off:.3} \
             m on the heels); planted feet {skate:.4} m/s ({turned_skate:.4} m/s held without \
             the knees); ends {moved:.3} m from its start; heels up to {heel_up:.3} m in the \
             deepest squat (the ankle's 10°: a limit, docs/ROOT_MOTION.md)"
        );
        // (`heel_up` is only reported: the squat's heels up is a documented limit.)
        assert!(heels_hips_off > 0.02, "on the heels {heels_hips_off} m off");
        // Seat and soles on the floor: what is left is the pelvis' roll, which the
        // thesis' sensors do not measure.
        assert!(hips_off < 0.015, "hips {hips_off} m off while sitting");
        assert!(skate < 0.025, "planted feet slide at {skate} m/s");
        if noise > 0.0 {
            assert!(
                turned_skate > 0.05,
                "{turned_skate} m/s held by the hips alone"
            );
        }
        assert!(moved < 0.01, "stood up {moved} m from where it sat down");
    }
}

#[test]
fn absurd_sitting_settings_do_not_break_the_solve() {
    // A heel turn or a knee bend that is not a number, or negative, is none (the same
    // take as 0); an endless one is as far as the pose asks. Every take stays finite.
    let default = RootMotionSettings::default();
    let with = |plantar: f32, knee: f32| {
        sitting(
            RootMotionSettings {
                deep_knee_plantarflexion_deg: plantar,
                hold_knee_deg: knee,
                ..default
            },
            0.3,
        )
    };
    let none = with(0.0, 0.0);
    for bad in [f32::NAN, -10.0] {
        assert_eq!(with(bad, bad), none, "{bad}");
    }
    let endless = with(f32::INFINITY, f32::INFINITY);
    let (heel, hips, skate, moved) = endless;
    assert!(
        [heel, hips, skate, moved].iter().all(|v| v.is_finite()),
        "{endless:?}"
    );
    // Seat and soles on the floor as with the defaults.
    assert!(hips < 0.015, "hips {hips} m off while sitting");
}
