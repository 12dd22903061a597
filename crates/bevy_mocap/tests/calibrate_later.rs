//! A calibration started while the simulated actor dances (the demo's K key after the
//! prelude): the actor, called as a person would be, moves into the T-pose and does the
//! calibration poses again, and the calibration succeeds with the default 3 s countdown.

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::sim::{ImuErrors, SuitConfig};
use mocap_core::solve::AccuracyReport;

#[derive(Resource, Default)]
struct Outcomes(Vec<String>);

#[test]
fn calibrating_while_the_simulated_actor_dances_calls_it_into_the_poses() {
    let sim = SimulatedSuit {
        suit: SuitConfig {
            errors: ImuErrors::default().without_drift(),
            mounting_error_deg: 30.0,
            looping: true,
            seed: 5,
            ..SuitConfig::default()
        },
        ..SimulatedSuit::new(common::clip())
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        30.0,
    );
    app.init_resource::<Outcomes>();
    app.add_observer(|e: On<CalibrationFinished>, mut o: ResMut<Outcomes>| {
        o.0.push(format!("finished {:?}", e.method))
    });
    app.add_observer(|e: On<CalibrationFailed>, mut o: ResMut<Outcomes>| {
        o.0.push(format!("failed: {}", e.error))
    });
    app.update();
    let actor = MocapActor::ten_sensor_suit(1.75);
    let map = actor.map.clone();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    // The prelude passes uncalibrated; the actor dances.
    let (clip_start, _) = common::suit_span(&app);
    // The suit's clock (an actor's pose has no time before its calibration); every loop
    // is bounded in frames too.
    let clock = |app: &App| {
        app.world()
            .resource::<MocapLinks>()
            .simulated_suit()
            .expect("the simulated suit runs")
            .time()
    };
    let run_until = |app: &mut App, t: f64| {
        for _ in 0..10_000 {
            if clock(app) >= t {
                return;
            }
            app.update();
        }
        panic!("the suit's clock stopped at {}", clock(app));
    };
    run_until(&mut app, clip_start + 3.0);
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let called = clock(&app);
    // 1 s into the T-pose, a 5 s hold, the ski pose: done well within 15 s.
    run_until(&mut app, called + 15.0);
    assert_eq!(
        app.world().resource::<Outcomes>().0,
        vec!["finished TwoPose".to_string()]
    );
    // And it is a good calibration: the dance that follows, against the truth.
    let mut report = AccuracyReport::new();
    for _ in 0..300 {
        app.update();
        let pose = app.world().get::<ActorPose>(entity).unwrap();
        let solved = pose.solved.clone().expect("calibrated");
        let truth = common::truth_at(&app, pose.time);
        report.add(&map, |j| truth.rotation(j), &solved.world);
    }
    report
        .print_and_check("calibrated while dancing, ±30° mountings", 2.0, 3.0)
        .unwrap();
}
