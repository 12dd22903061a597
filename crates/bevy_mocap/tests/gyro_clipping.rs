//! A sensor whose gyro reaches its range, through the plugin: the simulated full suit
//! (`full17`, raw sensors) performs the bundled CMU clip, whose right wrist glitches at
//! 7761 °/s 1.97 s in (a flaw of the CMU data). The plugin sends one [`GyroClipped`]
//! for that burst (and logs a warning), that sensor's [`SensorState`] counts it, and no
//! other sensor clips. A full-suit actor's heading corrector then finds that sensor's
//! heading again from the body ([`HeadingCorrection::reanchoring`]).

mod common;

use bevy_ecs::message::Messages;
use bevy_mocap::prelude::*;
use mocap_core::protocol::Protocol;
use mocap_core::sim::{SuitConfig, SuitMode};
use mocap_core::skeleton::SensorPreset;

#[test]
fn the_sensor_that_clipped_counts_it_and_no_other_does() {
    let sim = SimulatedSuit {
        suit: SuitConfig {
            preset: SensorPreset::Full17,
            mode: SuitMode::Raw {
                magnetometer: false,
            },
            looping: false,
            ..SuitConfig::default()
        },
        protocol: Protocol::Binary,
        ..SimulatedSuit::new(common::clip())
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    let entity = common::calibrating_actor_with(
        &mut app,
        MocapActor::with_preset(SensorPreset::Full17, 1.75),
    );
    app.update();
    let (clip_start, _) = common::suit_span(&app);
    // 3 s into the clip (past the glitch), at 60 app frames per second.
    let frames = ((clip_start + 3.0) * 60.0) as usize;
    let mut messages = Vec::new();
    for _ in 0..frames {
        app.update();
        let sent = app.world().resource::<Messages<GyroClipped>>();
        messages.extend(sent.iter_current_update_messages().copied());
    }
    let map = mocap_core::solve::BodyMap::from_preset(SensorPreset::Full17);
    let readings = app.world().resource::<SensorReadings>();
    let mut clipped = Vec::new();
    for (key, state) in readings.iter() {
        assert!(state.raw, "{key} sends raw samples");
        assert!(state.samples > 0, "{key} was heard");
        let name = map.binding(key).map_or("?", |b| b.name.as_str());
        if state.gyro_clipped > 0 {
            clipped.push((name.to_owned(), state.gyro_clipped));
        }
    }
    assert_eq!(readings.iter().count(), 17);
    assert_eq!(clipped, [("right_hand".to_owned(), 1)]);
    assert_eq!(messages.len(), 1, "{messages:?}");
    let m = messages[0];
    assert_eq!(
        map.binding(m.key).map(|b| b.name.as_str()),
        Some("right_hand")
    );
    assert_eq!((m.range_dps, m.bursts), (2000.0, 1));
    // About a second after the burst: the right hand's heading is being found again,
    // no other sensor's is.
    let heading = app.world().get::<ActorHeading>(entity).unwrap();
    let reanchoring: Vec<_> = heading
        .corrections()
        .filter(|c| c.reanchoring)
        .map(|c| c.joint)
        .collect();
    assert_eq!(reanchoring, [mocap_core::skeleton::Joint::RightHand]);
}
