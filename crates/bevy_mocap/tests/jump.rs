//! A jump through the plugin: the simulated suit performs the synthetic 0.3 m vertical
//! jump (`assets/clips/synthetic/vertical_jump.bvh`). With raw sensors their
//! accelerometers feel the flight (`ActorFreeFall`) and the actor's hips rise most of the
//! way the clip's do; with fused sensors nothing tells the flight apart from standing on
//! the balls of the feet, and the hips stay near standing height.

mod common;

use bevy_mocap::prelude::*;
use mocap_core::protocol::Protocol;
use mocap_core::sim::{SuitConfig, SuitMode};

const JUMP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/synthetic/vertical_jump.bvh"
);

/// (how far the actor's hips rise above where they stood when the clip began, the
/// clip's own rise), metres.
fn rise(mode: SuitMode, protocol: Protocol) -> (f32, f32) {
    let sim = SimulatedSuit {
        suit: SuitConfig {
            mode,
            looping: false,
            ..SuitConfig::default()
        },
        protocol,
        ..SimulatedSuit::new(common::clip_at(JUMP))
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    app.update();
    let entity = common::calibrating_actor(&mut app);
    let (clip_start, end) = common::suit_span(&app);
    let (mut stood, mut top, mut truth_stood, mut truth_top) = (None, f32::MIN, None, f32::MIN);
    // Twice the app frames the whole timeline needs, so a stalled suit fails, not hangs.
    let frames = (2.0 * end * 60.0) as usize + 100;
    for _ in 0..frames {
        app.update();
        let pose = app.world().get::<ActorPose>(entity).unwrap().clone();
        let Some(solved) = pose.solved else { continue };
        if pose.time < clip_start {
            continue;
        }
        let y = solved.pose.root_position.y;
        let t = common::truth_root(&app, pose.time).y;
        stood.get_or_insert(y);
        truth_stood.get_or_insert(t);
        top = top.max(y);
        truth_top = truth_top.max(t);
        if pose.time >= end - 0.02 {
            return (top - stood.unwrap(), truth_top - truth_stood.unwrap());
        }
    }
    panic!("the clip did not finish within {frames} app frames");
}

#[test]
fn raw_sensors_fly_the_actor_fused_ones_keep_it_on_the_floor() {
    let (raw, truth) = rise(
        SuitMode::Raw {
            magnetometer: false,
        },
        Protocol::Binary,
    );
    let (fused, _) = rise(SuitMode::Fused, Protocol::Text);
    println!(
        "hips rise above standing: clip {:.0} mm, raw sensors {:.0} mm, fused {:.0} mm",
        truth * 1e3,
        raw * 1e3,
        fused * 1e3
    );
    assert!(truth > 0.3, "the clip jumps ({truth} m)");
    // Short of the clip: the take-off blends in the legs' climb, and the sensorless feet,
    // within the ankle's bend, push off from a shallower crouch and lower toes.
    assert!(
        raw > 0.55 * truth,
        "raw sensors rose {raw} m of the clip's {truth} m"
    );
    assert!(fused < 0.2 * truth, "fused sensors rose {fused} m");
}
