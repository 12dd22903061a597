//! Every actor gets a root-motion solver for its own skeleton, and `ResetActorPosition`
//! puts its hips above the chosen spot of actor space (metres) before the frame is
//! solved; bad requests are ignored, never a panic.

mod common;

use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::glam::Vec3;
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{RootMotionMode, RootMotionSettings};

fn root(app: &bevy_app::App, actor: bevy_ecs::entity::Entity) -> Vec3 {
    app.world().get::<ActorRootMotion>(actor).unwrap().0.root()
}

#[test]
fn each_actor_stands_on_its_own_legs_and_a_reset_puts_it_where_asked() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.update();
    let tall = app
        .world_mut()
        .spawn((MocapActor::ten_sensor_suit(1.95), Transform::default()))
        .id();
    let short = app
        .world_mut()
        .spawn((MocapActor::ten_sensor_suit(1.55), Transform::default()))
        .id();
    app.update();
    // Built for each skeleton: the hips stand at their own rest height above the centre.
    for (actor, height) in [(tall, 1.95f32), (short, 1.55)] {
        let hips = Skeleton::humanoid(height)
            .unwrap()
            .rest_pose()
            .root_position;
        let at = root(&app, actor);
        assert!(at.distance(Vec3::new(0.0, hips.y, 0.0)) < 1e-6, "{at}");
    }

    app.world_mut().write_message(ResetActorPosition {
        actor: tall,
        x: 1.5,
        z: -0.75,
    });
    app.update();
    let at = root(&app, tall);
    assert!(
        (at.x - 1.5).abs() < 1e-6 && (at.z + 0.75).abs() < 1e-6,
        "{at}"
    );
    // The other actor stays where it was.
    assert_eq!(root(&app, short).x, 0.0);

    // Requests that make no sense are ignored: a non-finite spot, an entity that is not
    // an actor, a despawned one.
    let stranger = app.world_mut().spawn(Transform::default()).id();
    let gone = app.world_mut().spawn(MocapActor::ten_sensor_suit(1.7)).id();
    app.world_mut().despawn(gone);
    for (actor, x, z) in [
        (tall, f32::NAN, 0.0),
        (tall, 0.0, f32::INFINITY),
        (stranger, 0.0, 0.0),
        (gone, 0.0, 0.0),
    ] {
        app.world_mut()
            .write_message(ResetActorPosition { actor, x, z });
    }
    app.update();
    let after = root(&app, tall);
    assert!(after.distance(at) < 1e-6, "{after}");
    assert!(after.is_finite());

    // A new MocapActor (another height) rebuilds the solver for its skeleton, where the
    // actor stands and with the settings it had.
    let off = RootMotionSettings {
        mode: RootMotionMode::Off,
        ..RootMotionSettings::default()
    };
    app.world_mut()
        .get_mut::<ActorRootMotion>(tall)
        .unwrap()
        .0
        .set_settings(off);
    app.world_mut()
        .entity_mut(tall)
        .insert(MocapActor::ten_sensor_suit(1.65));
    app.update();
    let rebuilt = app.world().get::<ActorRootMotion>(tall).unwrap();
    let hips = Skeleton::humanoid(1.65).unwrap().rest_pose().root_position;
    let at = rebuilt.0.root();
    assert!(
        at.distance(Vec3::new(1.5, hips.y, -0.75)) < 1e-6,
        "rebuilt at {at}"
    );
    assert_eq!(rebuilt.0.settings().mode, RootMotionMode::Off);
}
