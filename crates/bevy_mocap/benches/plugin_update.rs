//! The plugin's cost per app frame, measured as the difference between an app with the
//! plugin (actors calibrated, sensors streaming) and the same app without it, in the same
//! run. Scenarios from the plugin issue: 1 actor × 10 sensors at 200 Hz, and 12 actors ×
//! 17 sensors at 200 Hz; frames at 90 Hz (11.1 ms). Goal: ≤ 30 µs and ≤ 110 µs.

use bevy_app::{App, TaskPoolPlugin};
use bevy_mocap::prelude::*;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use criterion::Criterion;
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::Quat;
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use mocap_core::skeleton::SensorPreset;
use mocap_core::solve::{BodyMap, Calibration, CalibrationMethod, SensorCalibration};
use std::time::{Duration, Instant};

const FRAME_HZ: f64 = 90.0;
const SENSOR_HZ: f64 = 200.0;

struct Scenario {
    name: &'static str,
    actors: usize,
    preset: SensorPreset,
    goal_us: f64,
}

/// An app with `actors` calibrated actors on canonical rigs, each on its own injected
/// links, or (`with_plugin = false`) the same app without the plugin.
fn build(s: &Scenario, with_plugin: bool) -> (App, Vec<(u16, u8)>) {
    let mut app = App::new();
    app.add_plugins((TaskPoolPlugin::default(), TimePlugin, TransformPlugin));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / FRAME_HZ,
    )));
    let mut sensors = Vec::new();
    if !with_plugin {
        // The same rigs exist in the baseline (any animated app has its skeletons); only
        // the plugin's work differs.
        app.update();
        for _ in 0..s.actors {
            let actor = MocapActor::with_preset(s.preset, 1.75);
            let entity = app.world_mut().spawn(Transform::default()).id();
            let mut commands = app.world_mut().commands();
            spawn_canonical_rig(&mut commands, entity, &actor.skeleton);
            app.world_mut().flush();
        }
        return (app, sensors);
    }
    app.add_plugins(MocapPlugin::new());
    app.update();
    for _ in 0..s.actors {
        let template = BodyMap::from_preset(s.preset);
        let links_needed = template
            .bindings
            .iter()
            .map(|b| b.key.link + 1)
            .max()
            .unwrap_or(0);
        let first = app.world().resource::<MocapLinks>().link_count() as u16;
        let mut world = app.world_mut();
        let mut links = world.resource_mut::<MocapLinks>();
        for l in 0..links_needed {
            links.add_injected_link(format!("bench{}", first + l));
        }
        let map = BodyMap {
            bindings: template
                .bindings
                .into_iter()
                .map(|mut b| {
                    b.key.link += first;
                    b
                })
                .collect(),
        };
        let mut actor = MocapActor::with_preset(s.preset, 1.75).with_map(map.clone());
        actor.calibration = Some(Calibration {
            method: CalibrationMethod::TwoPose,
            sensors: map
                .bindings
                .iter()
                .map(|b| SensorCalibration {
                    key: b.key,
                    joint: b.joint,
                    world_from_sensor_world: ZUP_TO_YUP,
                    sensor_to_bone: Quat::from_rotation_x(0.2),
                })
                .collect(),
        });
        sensors.extend(map.bindings.iter().map(|b| (b.key.link, b.key.id.0)));
        let skeleton = actor.skeleton.clone();
        world = app.world_mut();
        let entity = world.spawn((actor, Transform::default())).id();
        let mut commands = world.commands();
        let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
        commands.entity(entity).insert(rig);
        world.flush();
    }
    (app, sensors)
}

/// One frame: inject the samples that arrived since the last frame, then update.
fn frame(app: &mut App, sensors: &[(u16, u8)], k: u64) {
    let per_frame = SENSOR_HZ / FRAME_HZ;
    let n = ((k + 1) as f64 * per_frame) as u64 - (k as f64 * per_frame) as u64;
    if !sensors.is_empty() {
        let mut links = app.world_mut().resource_mut::<MocapLinks>();
        for i in 0..n {
            let angle = (k * 3 + i) as f32 * 0.01;
            for &(link, id) in sensors {
                let q = Quat::from_rotation_y(angle + f32::from(id) * 0.1)
                    * Quat::from_rotation_x(0.3 * angle.sin());
                links.inject(
                    link,
                    DecodedSample {
                        sensor: SensorId(id),
                        sequence: None,
                        device_time_us: None,
                        payload: Payload::Orientation(q),
                    },
                );
            }
        }
    }
    app.update();
}

fn mean_frame_us(app: &mut App, sensors: &[(u16, u8)], frames: u64) -> f64 {
    for k in 0..200 {
        frame(app, sensors, k);
    }
    let start = Instant::now();
    for k in 0..frames {
        frame(app, sensors, 200 + k);
    }
    start.elapsed().as_secs_f64() * 1e6 / frames as f64
}

fn main() {
    let scenarios = [
        Scenario {
            name: "1 actor x 10 sensors",
            actors: 1,
            preset: SensorPreset::Thesis10,
            goal_us: 30.0,
        },
        Scenario {
            name: "12 actors x 17 sensors",
            actors: 12,
            preset: SensorPreset::Full17,
            goal_us: 110.0,
        },
    ];
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(3));
    for s in &scenarios {
        let (mut app, sensors) = build(s, true);
        let mut k = 0;
        c.bench_function(&format!("plugin frame: {}", s.name), |b| {
            b.iter(|| {
                frame(&mut app, &sensors, k);
                k += 1;
            })
        });
    }
    c.final_summary();
    println!("\nadded cost per frame (app with plugin minus the same app without, same run):");
    for s in &scenarios {
        let (mut base, none) = build(s, false);
        let (mut app, sensors) = build(s, true);
        let frames = 3000;
        // Interleave to share the machine's state fairly.
        let (mut with, mut without) = (0.0, 0.0);
        for _ in 0..3 {
            without += mean_frame_us(&mut base, &none, frames) / 3.0;
            with += mean_frame_us(&mut app, &sensors, frames) / 3.0;
        }
        let added = with - without;
        println!(
            "  {:<24} {:>8.1} µs with, {:>6.1} µs without, added {:>7.1} µs = {:.2}% of an 11.1 ms frame (goal <= {} µs: {})",
            s.name,
            with,
            without,
            added,
            added / 11_111.0 * 100.0,
            s.goal_us,
            if added <= s.goal_us { "met" } else { "NOT met" }
        );
    }
}
