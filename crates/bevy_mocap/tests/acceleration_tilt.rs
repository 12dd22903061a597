//! The plugin takes the tilt the body's own acceleration gives raw sensors' host filter
//! back out (`ActorAccelerationTilt`): the simulated suit with raw sensors walks the
//! synthetic walk; with the compensation on (the default) every segment's orientation is
//! nearer the truth than with it off.

mod common;

use bevy_mocap::prelude::*;
use mocap_core::protocol::Protocol;
use mocap_core::sim::{SuitConfig, SuitMode};
use mocap_core::skeleton::Joint;
use mocap_core::solve::AccuracyReport;

const WALK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/synthetic/walk.bvh"
);

/// Mean over the segments of their RMS error against the truth while the clip plays, and
/// the largest tilt the compensation took out of the left shank's sensor, degrees.
fn walk(enabled: bool) -> (f32, f32) {
    let sim = SimulatedSuit {
        suit: SuitConfig {
            mode: SuitMode::Raw {
                magnetometer: false,
            },
            rate_hz: 200.0,
            looping: false,
            seed: 5,
            ..SuitConfig::default()
        },
        protocol: Protocol::Binary,
        ..SimulatedSuit::new(common::clip_at(WALK))
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    app.update();
    let entity = common::calibrating_actor(&mut app);
    app.world_mut()
        .get_mut::<ActorAccelerationTilt>(entity)
        .expect("required by MocapActor")
        .enabled = enabled;
    let map = app.world().get::<MocapActor>(entity).unwrap().map.clone();
    let mut report = AccuracyReport::new();
    let mut largest: f32 = 0.0;
    common::each_clip_frame(&mut app, entity, |app, solved, truth| {
        report.add(&map, |j| truth.rotation(j), &solved.world);
        let tilt = app.world().get::<ActorAccelerationTilt>(entity).unwrap();
        largest = largest.max(
            tilt.tilt(Joint::LeftLowerLeg)
                .angle_between(Default::default()),
        );
    });
    if enabled {
        // A position reset moves every sensor's spot metres within a frame: the sites
        // start over instead of reading that as an acceleration.
        let before = app.world().get::<ActorAccelerationTilt>(entity).unwrap();
        assert!(
            before
                .tilt(Joint::LeftLowerLeg)
                .angle_between(Default::default())
                > 0.0
        );
        app.world_mut().write_message(ResetActorPosition {
            actor: entity,
            x: 4.0,
            z: -3.0,
        });
        app.update();
        let after = app.world().get::<ActorAccelerationTilt>(entity).unwrap();
        let left = after
            .tilt(Joint::LeftLowerLeg)
            .angle_between(Default::default());
        assert!(left < 0.05f32.to_radians(), "{}", left.to_degrees());
    }
    let rmse = report.segment_rmse();
    assert_eq!(rmse.len(), 10, "every mapped segment was compared");
    let mean = rmse.iter().map(|(_, e)| e).sum::<f32>() / rmse.len() as f32;
    (mean, largest.to_degrees())
}

#[test]
fn raw_sensors_lose_the_tilt_the_bodys_acceleration_gives_their_filter() {
    let (on, tilt_on) = walk(true);
    let (off, tilt_off) = walk(false);
    println!(
        "raw walk through the plugin: segments {on:.3}° with the tilt taken out (largest \
         shank tilt {tilt_on:.2}°), {off:.3}° without"
    );
    // Measured: 0.83° against 1.26° (the CLI's recorder, seeds 1-3: 0.70° against 1.21°).
    assert!(on < 0.8 * off, "{on} against {off}");
    // What it took out is what a walk's shank feels over seconds: a degree or two.
    assert!((0.3..5.0).contains(&tilt_on), "{tilt_on}");
    // Off, it follows nothing.
    assert_eq!(tilt_off, 0.0);
}
