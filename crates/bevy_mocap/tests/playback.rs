//! A BVH plays on an actor's rig: joints follow the clip at the playback time, speed and
//! looping apply, the body walks where the clip walks and stands on the floor, and a
//! broken file is a clear error.

mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::playback::BvhPlayback;
use bevy_mocap::prelude::*;
use bevy_transform::components::{GlobalTransform, Transform};
use mocap_core::bvh::{Bvh, NamePreset, retarget};
use mocap_core::frames::angle_between;
use mocap_core::glam::{Vec3, Vec3Swizzles};
use mocap_core::skeleton::Joint;
use mocap_core::solve::ContactPoints;

#[test]
fn the_rig_follows_the_clip_at_the_playback_time() {
    let mut app = common::app(MocapPlugin::new(), 50.0);
    app.update();
    let actor = MocapActor::ten_sensor_suit(1.75);
    let skeleton = actor.skeleton.clone();
    let mut playback = BvhPlayback::load(std::path::Path::new(common::CLIP), &skeleton).unwrap();
    playback.speed = 2.0;
    let duration = playback.duration();
    let entity = app
        .world_mut()
        .spawn((actor, Transform::default(), playback))
        .id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
    commands.entity(entity).insert(rig);
    app.world_mut().flush();
    let mut checked = 0;
    for _ in 0..250 {
        app.update();
        let t = app.world().get::<BvhPlayback>(entity).unwrap().time;
        assert!((0.0..=duration).contains(&t));
        let expected = app
            .world()
            .get::<BvhPlayback>(entity)
            .unwrap()
            .clip
            .sample(t);
        let mut joints = app.world_mut().query::<(&MocapJoint, &Transform)>();
        for (j, tf) in joints.iter(app.world()) {
            assert!(
                angle_between(tf.rotation, expected.rotation(j.joint)) < 1e-3,
                "{} at {t}",
                j.joint
            );
            checked += 1;
        }
    }
    // 250 frames at 50 fps, double speed: 10 s of a 8.3 s clip, so it looped.
    assert!(checked > 250 * 20);
    let t = app.world().get::<BvhPlayback>(entity).unwrap().time;
    assert!((t - (10.0 % duration)).abs() < 0.05, "{t}");
}

/// The 2nd percentile of `v`.
fn p2(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v[(v.len() - 1) * 2 / 100]
}

#[test]
fn the_body_walks_where_the_clip_walks_and_stands_on_the_floor() {
    let mut app = common::app(MocapPlugin::new(), 50.0);
    app.update();
    let actor = MocapActor::ten_sensor_suit(1.75);
    let skeleton = actor.skeleton.clone();
    let mut playback = BvhPlayback::load(std::path::Path::new(common::CLIP), &skeleton).unwrap();
    playback.looping = false;
    let duration = playback.duration();
    // The clip as retargeted, before it is put on the floor, and its own floor.
    let bvh = Bvh::parse(std::fs::read(common::CLIP).unwrap()).unwrap();
    let raw = retarget(&bvh, NamePreset::detect(&bvh).unwrap().map(&bvh), &skeleton).unwrap();
    let points = ContactPoints::new(&skeleton);
    let raw_floor = p2(raw
        .poses()
        .iter()
        .map(|p| points.lowest(&skeleton.forward_kinematics(p)).unwrap())
        .collect());
    let entity = app
        .world_mut()
        .spawn((actor, Transform::default(), playback))
        .id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
    commands.entity(entity).insert(rig);
    app.world_mut().flush();
    let mut joints = app.world_mut().query::<(Entity, &MocapJoint)>();
    let joint_entities: Vec<(Joint, Entity)> = joints
        .iter(app.world())
        .map(|(e, j)| (j.joint, e))
        .collect();
    let of = |j: Joint| joint_entities.iter().find(|(x, _)| *x == j).unwrap().1;
    let hips = of(Joint::Hips);
    let mut lowest = Vec::new();
    let mut path = 0.0;
    let (mut first, mut last) = (None, Vec3::ZERO);
    let frames = (duration * 50.0) as usize;
    for _ in 0..frames {
        app.update();
        let t = app.world().get::<BvhPlayback>(entity).unwrap().time;
        let at = app
            .world()
            .get::<GlobalTransform>(hips)
            .unwrap()
            .translation();
        // The rig's hips are at the clip's root, shifted down by the clip's floor.
        let want = raw.sample(t).root_position - Vec3::Y * raw_floor;
        assert!(
            at.distance(want) < 1e-4,
            "hips at {at}, clip root {want} (t {t})"
        );
        match first {
            Some(_) => path += (at - last).xz().length(),
            None => first = Some(at),
        }
        last = at;
        // The body's lowest contact point, from the rig's joints as Bevy placed them.
        let low = points
            .points()
            .iter()
            .map(|&(_, j, offset)| {
                let g = app.world().get::<GlobalTransform>(of(j)).unwrap();
                g.transform_point(offset).y
            })
            .fold(f32::INFINITY, f32::min);
        lowest.push(low);
    }
    let first = first.unwrap();
    let moved = (last - first).xz().length();
    let floor = p2(lowest.clone());
    let mean_low = lowest.iter().sum::<f32>() / lowest.len() as f32;
    println!(
        "clip floor {raw_floor:.4} m moved to 0: played floor {floor:.5} m, mean lowest point \
         {mean_low:.4} m; hips travelled {path:.2} m, {moved:.2} m from the start"
    );
    assert!(
        raw_floor.abs() > 0.01,
        "the CMU clip's floor is not at 0: {raw_floor}"
    );
    assert!(floor.abs() < 1e-3, "played floor {floor}");
    assert!(mean_low > -1e-3 && mean_low < 0.07, "{mean_low}");
    // CMU 131_01 walks a couple of metres: the body goes with it.
    assert!(moved > 2.0, "the hips moved {moved} m");
}

#[test]
fn a_truncated_bvh_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("bevy-mocap-playback-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cut.bvh");
    std::fs::write(&path, "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n").unwrap();
    let skeleton = MocapActor::ten_sensor_suit(1.75).skeleton;
    let err = BvhPlayback::load(&path, &skeleton).unwrap_err().to_string();
    assert!(err.contains("line"), "{err}");
    assert!(BvhPlayback::load(&dir.join("missing.bvh"), &skeleton).is_err());
}
