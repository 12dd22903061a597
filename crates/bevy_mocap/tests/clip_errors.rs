//! Clip recordings asked for wrongly fail with their typed error and leave nothing behind:
//! an actor without a rig, a stop without a start, a second start, a take with no solved
//! frame, and an app without Bevy's animation assets.

mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_mocap::take_clip::{
    ClipRecordError, ClipRecording, ClipRecordingFailed, StartClipRecording, StopClipRecording,
};
use bevy_transform::components::Transform;

#[derive(Resource, Default)]
struct Failures(Vec<ClipRecordError>);

#[test]
fn wrong_clip_recordings_fail_with_their_reason() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.init_resource::<Failures>();
    app.add_observer(|e: On<ClipRecordingFailed>, mut f: ResMut<Failures>| {
        f.0.push(e.error.clone())
    });
    app.update();
    let bare = app
        .world_mut()
        .spawn((MocapActor::ten_sensor_suit(1.75), Transform::default()))
        .id();
    let rigged = app
        .world_mut()
        .spawn((
            MocapActor::ten_sensor_suit(1.75),
            CanonicalRig,
            Transform::default(),
        ))
        .id();
    let step =
        |app: &mut bevy_app::App, message: Option<StartClipRecording>, stop: Option<Entity>| {
            if let Some(m) = message {
                app.world_mut().write_message(m);
            }
            if let Some(actor) = stop {
                app.world_mut().write_message(StopClipRecording { actor });
            }
            app.update();
            std::mem::take(&mut app.world_mut().resource_mut::<Failures>().0)
        };
    assert_eq!(
        step(&mut app, Some(StartClipRecording { actor: bare }), None),
        vec![ClipRecordError::NoRig(bare)]
    );
    assert_eq!(
        step(&mut app, None, Some(rigged)),
        vec![ClipRecordError::NotRecording(rigged)]
    );
    assert!(step(&mut app, Some(StartClipRecording { actor: rigged }), None).is_empty());
    assert!(app.world().get::<ClipRecording>(rigged).is_some());
    assert_eq!(
        step(&mut app, Some(StartClipRecording { actor: rigged }), None),
        vec![ClipRecordError::AlreadyRecording(rigged)]
    );
    // Never calibrated, so never solved; and this app has no AnimationPlugin.
    assert_eq!(
        step(&mut app, None, Some(rigged)),
        vec![ClipRecordError::NoAnimationAssets]
    );
    assert!(app.world().get::<ClipRecording>(rigged).is_none());
    // With the clip assets but no solved frame: too short.
    app.init_resource::<bevy_asset::Assets<bevy_animation::AnimationClip>>();
    assert!(step(&mut app, Some(StartClipRecording { actor: rigged }), None).is_empty());
    assert_eq!(
        step(&mut app, None, Some(rigged)),
        vec![ClipRecordError::TooShort(0)]
    );
}
