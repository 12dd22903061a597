//! A BVH plays on an actor's rig: joints follow the clip at the playback time, speed and
//! looping apply, and a broken file is a clear error.

mod common;

use bevy_mocap::playback::BvhPlayback;
use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::frames::angle_between;

#[test]
fn the_rig_follows_the_clip_at_the_playback_time() {
    if common::clip().is_none() {
        return;
    }
    let mut app = common::app(MocapPlugin::new(), 50.0);
    app.update();
    let actor = MocapActor::thesis(1.75);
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

#[test]
fn a_truncated_bvh_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("bevy-mocap-playback-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cut.bvh");
    std::fs::write(&path, "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n").unwrap();
    let skeleton = MocapActor::thesis(1.75).skeleton;
    let err = BvhPlayback::load(&path, &skeleton).unwrap_err().to_string();
    assert!(err.contains("line"), "{err}");
    assert!(BvhPlayback::load(&dir.join("missing.bvh"), &skeleton).is_err());
}
