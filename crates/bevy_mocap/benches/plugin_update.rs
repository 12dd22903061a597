//! The plugin's cost per app frame, measured as the difference between an app with the
//! plugin (actors calibrated, sensors streaming) and the same app without it, in the same
//! run. The goal compares with a baseline whose rigs are animated by a trivial system
//! (any animated character pays Bevy's transform propagation); the difference to still
//! rigs, which includes that propagation, is printed too. Scenarios from the plugin issue: 1 actor × 10 sensors at 200 Hz, and 12 actors ×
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

/// Marks the baseline's joints, which a trivial system animates.
#[derive(bevy_ecs::component::Component)]
struct Animated;

/// A stand-in for any animation system: writes every joint's rotation each frame, so
/// the baseline pays the same transform propagation as the plugin's rigs.
fn animate(
    time: bevy_ecs::system::Res<bevy_time::Time>,
    mut joints: bevy_ecs::system::Query<&mut Transform, bevy_ecs::query::With<Animated>>,
) {
    let a = time.elapsed_secs();
    for mut t in &mut joints {
        t.rotation = Quat::from_rotation_y(a.sin() * 0.1);
    }
}

/// What the plugin is compared with.
#[derive(Clone, Copy, PartialEq)]
enum Baseline {
    /// The same rigs, never moving.
    Static,
    /// The same rigs, moved every frame by a trivial system.
    Animated,
}

/// An app with `actors` calibrated actors on canonical rigs, each on its own injected
/// links, or (`baseline = Some(..)`) the same app without the plugin.
fn build(s: &Scenario, baseline: Option<Baseline>) -> (App, Vec<(u16, u8)>) {
    let mut app = App::new();
    app.add_plugins((TaskPoolPlugin::default(), TimePlugin, TransformPlugin));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / FRAME_HZ,
    )));
    let mut sensors = Vec::new();
    if let Some(kind) = baseline {
        // The same rigs exist in the baseline (any animated app has its skeletons); only
        // the plugin's work differs.
        app.update();
        for _ in 0..s.actors {
            let actor = MocapActor::with_preset(s.preset, 1.75);
            let entity = app.world_mut().spawn(Transform::default()).id();
            let mut commands = app.world_mut().commands();
            let rig = spawn_canonical_rig(&mut commands, entity, &actor.skeleton);
            app.world_mut().flush();
            if kind == Baseline::Animated {
                for b in &rig.bones {
                    app.world_mut().entity_mut(b.entity).insert(Animated);
                }
            }
        }
        if kind == Baseline::Animated {
            app.add_systems(bevy_app::Update, animate);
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
        let (mut app, sensors) = build(s, None);
        let mut k = 0;
        c.bench_function(&format!("plugin frame: {}", s.name), |b| {
            b.iter(|| {
                frame(&mut app, &sensors, k);
                k += 1;
            })
        });
    }
    c.final_summary();
    println!(
        "\nadded cost per frame, same run (goal: against the animated baseline, which pays the same transform propagation):"
    );
    for s in &scenarios {
        let (mut still, none) = build(s, Some(Baseline::Static));
        let (mut moving, _) = build(s, Some(Baseline::Animated));
        let (mut app, sensors) = build(s, None);
        let frames = 3000;
        // Interleave to share the machine's state fairly.
        let (mut with, mut base_still, mut base_moving) = (0.0, 0.0, 0.0);
        for _ in 0..3 {
            base_still += mean_frame_us(&mut still, &none, frames) / 3.0;
            base_moving += mean_frame_us(&mut moving, &none, frames) / 3.0;
            with += mean_frame_us(&mut app, &sensors, frames) / 3.0;
        }
        let added = with - base_moving;
        println!(
            "  {:<24} {:>7.1} µs with the plugin; added {:>6.1} µs vs animated rigs ({:.2}% of an 11.1 ms frame, goal <= {} µs: {}), {:>6.1} µs vs still rigs",
            s.name,
            with,
            added,
            added / 11_111.0 * 100.0,
            s.goal_us,
            if added <= s.goal_us { "met" } else { "NOT met" },
            with - base_still,
        );
    }
}
