//! Root motion through the plugin does not depend on the app's frame rate: the simulated
//! suit performs the bundled CMU clip (it travels about 2.8 m) and the actor's root, after
//! the clip, must have travelled as the clip did, at 60 app frames per second and at 10
//! (a slow machine), within a quarter of the clip's displacement, and the two frame rates within 5 cm of
//! each other.

mod common;

use bevy_mocap::prelude::*;
use mocap_core::glam::Vec3;
use mocap_core::sim::SuitConfig;

/// (actor's horizontal travel, the clip's) from the clip's first frame to its last.
fn travel(app_fps: f64) -> Option<(Vec3, Vec3)> {
    let clip = common::clip();
    let sim = SimulatedSuit {
        suit: SuitConfig {
            looping: false,
            ..SuitConfig::default()
        },
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        app_fps,
    );
    app.update();
    let entity = common::calibrating_actor(&mut app);
    let (clip_start, end) = common::suit_span(&app);
    let mut start: Option<(Vec3, Vec3)> = None;
    // Twice the app frames the whole timeline needs, so a stalled suit fails, not hangs.
    let frames = (2.0 * end * app_fps) as usize + 100;
    for _ in 0..frames {
        app.update();
        let pose = app.world().get::<ActorPose>(entity)?.clone();
        let Some(solved) = pose.solved else { continue };
        let root = solved.pose.root_position;
        if start.is_none() && pose.time >= clip_start {
            start = Some((root, common::truth_root(&app, pose.time)));
        }
        if pose.time >= end - 0.02 {
            let (r0, t0) = start?;
            let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
            return Some((
                flat(root - r0),
                flat(common::truth_root(&app, pose.time) - t0),
            ));
        }
    }
    panic!("the clip did not finish within {frames} app frames at {app_fps} fps");
}

#[test]
fn the_body_travels_as_the_clip_does_at_any_app_frame_rate() {
    let mut results = Vec::new();
    for fps in [60.0, 10.0] {
        let (actor, clip) = travel(fps).expect("the bundled clip plays");
        println!(
            "app at {fps} fps: actor travelled {:.2} m ({:.2}, {:.2}), the clip {:.2} m ({:.2}, {:.2}); off by {:.2} m",
            actor.length(),
            actor.x,
            actor.z,
            clip.length(),
            clip.x,
            clip.z,
            (actor - clip).length()
        );
        assert!(clip.length() > 2.0, "the clip travels");
        assert!(
            (actor - clip).length() < 0.25 * clip.length(),
            "at {fps} fps the actor ended {:.2} m from where the clip did",
            (actor - clip).length()
        );
        results.push(actor);
    }
    assert!((results[0] - results[1]).length() < 0.05, "{results:?}");
}
