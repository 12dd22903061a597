//! The plugin's cost per app frame, two ways.
//!
//! 1. **The plugin's own systems** (the goal figure, criterion): the `PreUpdate` and
//!    `PostUpdate` schedules of an app that holds nothing but the plugin (no transform
//!    propagation, no time plugin: the bench advances `Time` itself), run on the
//!    single-threaded executor, timed around those two schedules only. The bench checks
//!    that every system in them is one of the plugin's. Feeding the sensors and the
//!    message update in `First` happen outside the timed part.
//! 2. **Whole app frames**: `App::update` of a headless app (task pools, time on
//!    `TimeUpdateStrategy::ManualDuration`, transforms, the multi-threaded executor) with
//!    the plugin, against the same app whose rigs a trivial system animates instead, in
//!    the same run. Its difference is the plugin's cost as an app sees it, but it is the
//!    difference of two ~0.5 ms frames and moves by more than the goal between runs.
//!
//! Sensors: one deterministic simulated suit per actor (`mocap_core::sim`, fused mode,
//! 200 Hz, its own seed, the CMU clip looping, no calibration prelude), stepped on the
//! sensors' clock in step with the app's manual clock (90 Hz frames, 11.1 ms), its samples
//! injected with their sensor time (`MocapLinks::inject_at`). Actors are calibrated from
//! the suit's truth (mounting and heading offset of each sensor), so the solver, the
//! heading correction and root motion see a real performance; both are on, as on the
//! default actor. Scenarios from the plugin issue: 1 actor × 10 sensors (goal ≤ 30 µs)
//! and 12 actors × 17 sensors (goal ≤ 110 µs); and both again with a `MocapLayer`
//! blending mocap over the upper body (per-joint layering over the rig's animation).
//!
//! **Baseline, same run.** This shared machine's speed changes between sessions by more
//! than the code does (the same commit measured 82 µs and 123 µs for 12 × 17 on one day),
//! so the run also times a fixed piece of work that does not depend on the project's code
//! (a chain of quaternion products and normalisations, [`baseline_work`]) the same way,
//! and prints every figure also as a multiple of it: those ratios are what compares runs.

use bevy_app::{App, First, PostUpdate, PreUpdate, TaskPoolPlugin};
use bevy_ecs::schedule::{InternedScheduleLabel, ScheduleLabel, SingleThreadedExecutor};
use bevy_mocap::prelude::*;
use bevy_time::{Time, TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use criterion::Criterion;
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::Quat;
use mocap_core::sim::{Prelude, SimSample, Suit, SuitConfig, load_clip};
use mocap_core::skeleton::{PoseClip, SensorPreset, Skeleton};
use mocap_core::solve::{BodyMap, Calibration, CalibrationMethod, SensorCalibration};
use std::cell::RefCell;
use std::time::{Duration, Instant};

const FRAME_HZ: f64 = 90.0;
const SENSOR_HZ: f64 = 200.0;
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);
/// Frames run before anything is timed (heading corrector and root motion settle).
const WARM_UP_FRAMES: u64 = 200;

struct Scenario {
    name: &'static str,
    actors: usize,
    preset: SensorPreset,
    goal_us: f64,
    /// A per-joint layer blending the actor's mocap over whatever else animates its rig.
    layer: Option<MocapLayer>,
}

/// One simulated suit per actor, its links starting at `first_link`.
struct Performers {
    suits: Vec<(Suit, u16)>,
    scratch: Vec<SimSample>,
    /// Frames fed so far (the app's manual clock is `frames / FRAME_HZ`).
    frames: u64,
}

impl Performers {
    /// `actors` suits of `preset` playing the clip, each with its own seed.
    fn new(s: &Scenario, skeleton: &Skeleton, clip: &PoseClip) -> Performers {
        let mut first = 0u16;
        let suits = (0..s.actors)
            .map(|i| {
                let config = SuitConfig {
                    preset: s.preset,
                    rate_hz: SENSOR_HZ,
                    prelude: Prelude::NONE,
                    looping: true,
                    seed: 1 + i as u64,
                    ..SuitConfig::default()
                };
                let suit = Suit::new(config, skeleton.clone(), clip.clone())
                    .unwrap_or_else(|e| panic!("simulated suit: {e}"));
                let links = suit.link_count() as u16;
                first += links;
                (suit, first - links)
            })
            .collect();
        Performers {
            suits,
            scratch: Vec::new(),
            frames: 0,
        }
    }

    /// Injects every sample each suit takes up to the next frame's time on the sensors'
    /// clock (which is the app's clock: both start at 0).
    fn feed(&mut self, links: &mut MocapLinks) {
        self.frames += 1;
        let until = self.frames as f64 / FRAME_HZ;
        for (suit, first) in &mut self.suits {
            while suit.time() <= until + 1e-9 {
                self.scratch.clear();
                suit.step(&mut self.scratch);
                for s in &self.scratch {
                    let link = *first + suit.sensors()[s.sensor].link as u16;
                    links.inject_at(link, s.time, s.sample);
                }
            }
        }
    }
}

/// The actor a suit's wearer is: its sensors on the suit's links, calibrated from the
/// suit's truth (`W = ZUP_TO_YUP · Rz(−heading offset)`, `M` = the mounting).
fn actor_for(s: &Scenario, suit: &Suit, first_link: u16) -> MocapActor {
    let template = BodyMap::from_preset(s.preset);
    let map = BodyMap {
        bindings: template
            .bindings
            .into_iter()
            .map(|mut b| {
                b.key.link += first_link;
                b
            })
            .collect(),
    };
    let sensors = suit
        .sensors()
        .iter()
        .map(|v| SensorCalibration {
            key: mocap_core::solve::SensorKey {
                link: first_link + v.link as u16,
                id: v.id,
            },
            joint: v.site.joint,
            world_from_sensor_world: ZUP_TO_YUP * Quat::from_rotation_z(-v.heading_offset),
            sensor_to_bone: v.sensor_to_bone,
        })
        .collect();
    let mut actor = MocapActor::with_preset(s.preset, 1.75).with_map(map);
    actor.calibration = Some(Calibration {
        method: CalibrationMethod::TwoPose,
        sensors,
    });
    actor
}

/// Spawns one actor per suit, each with its canonical rig.
fn spawn_actors(app: &mut App, s: &Scenario, performers: &Performers) {
    let first = app.world().resource::<MocapLinks>().link_count() as u16;
    assert_eq!(first, 0, "the bench app has no other sources");
    for (suit, first_link) in &performers.suits {
        {
            let mut links = app.world_mut().resource_mut::<MocapLinks>();
            for l in 0..suit.link_count() {
                links.add_injected_link(format!("bench{}", first_link + l as u16));
            }
        }
        let actor = actor_for(s, suit, *first_link);
        let skeleton = actor.skeleton.clone();
        let world = app.world_mut();
        let entity = world.spawn((actor, Transform::default())).id();
        if let Some(layer) = &s.layer {
            // Nothing else animates the bench's rigs, so the layer blends over the rest
            // pose: the same work as over a playing clip.
            world.entity_mut(entity).insert(layer.clone());
        }
        let mut commands = world.commands();
        let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
        commands.entity(entity).insert(rig);
        world.flush();
    }
}

/// The plugin alone: its systems in `PreUpdate` and `PostUpdate` on the single-threaded
/// executor, `Time` advanced by [`plugin_frame`].
fn plugin_only_app(s: &Scenario, performers: &Performers) -> App {
    let mut app = App::new();
    app.add_plugins(MocapPlugin::new());
    app.init_resource::<Time>();
    for label in [PreUpdate.intern(), PostUpdate.intern()] {
        app.edit_schedule(label, |schedule| {
            schedule.set_executor(SingleThreadedExecutor::new());
        });
    }
    app.update();
    spawn_actors(&mut app, s, performers);
    check_only_plugin_systems(&mut app, &[PreUpdate.intern(), PostUpdate.intern()]);
    app
}

/// How many systems each of `labels` holds in `app` (initialising the schedules).
fn system_counts(app: &mut App, labels: &[InternedScheduleLabel]) -> Vec<usize> {
    labels
        .iter()
        .map(|&label| {
            let world = app.world_mut();
            if !world
                .resource::<bevy_ecs::schedule::Schedules>()
                .contains(label)
            {
                return 0;
            }
            world.schedule_scope(label, |world, schedule| {
                schedule
                    .initialize(world)
                    .unwrap_or_else(|e| panic!("{label:?}: {e}"));
                schedule.systems_len()
            })
        })
        .collect()
}

/// Panics (a bench set-up error) unless the timed schedules hold the plugin's systems
/// only: the same app without the plugin has none in them. Prints how many are timed.
fn check_only_plugin_systems(app: &mut App, labels: &[InternedScheduleLabel]) {
    let mut bare = App::new();
    bare.init_resource::<Time>();
    bare.update();
    let foreign = system_counts(&mut bare, labels);
    assert!(
        foreign.iter().all(|&n| n == 0),
        "the timed schedules {labels:?} hold {foreign:?} systems without the plugin"
    );
    let counts = system_counts(app, labels);
    println!("timed: {labels:?} with {counts:?} systems, all the plugin's");
}

/// Panics (a bench set-up error) unless every sensor streams and every actor is solved,
/// so what is timed is the plugin at work.
fn check_solving(app: &mut App, s: &Scenario) {
    let sensors = s.preset.sites().len() * s.actors;
    let streaming = app
        .world()
        .resource::<SensorReadings>()
        .iter()
        .filter(|(_, state)| state.latest.is_some() && !state.stale)
        .count();
    assert_eq!(streaming, sensors, "sensors streaming");
    let world = app.world_mut();
    let mut poses = world.query::<&ActorPose>();
    let solved = poses.iter(world).filter(|p| p.solved.is_some()).count();
    assert_eq!(solved, s.actors, "actors solved");
}

/// One frame of the plugin-only app: feed, advance the clock, update messages (untimed),
/// then the plugin's `PreUpdate` and `PostUpdate` (timed).
fn plugin_frame(app: &mut App, performers: &mut Performers) -> Duration {
    performers.feed(&mut app.world_mut().resource_mut::<MocapLinks>());
    let world = app.world_mut();
    world
        .resource_mut::<Time>()
        .advance_by(Duration::from_secs_f64(1.0 / FRAME_HZ));
    world.run_schedule(First);
    let start = Instant::now();
    world.run_schedule(PreUpdate);
    world.run_schedule(PostUpdate);
    let spent = start.elapsed();
    world.clear_trackers();
    spent
}

/// Marks the baseline's joints, which a trivial system animates.
#[derive(bevy_ecs::component::Component)]
struct Animated;

/// A stand-in for any animation system: writes every joint's rotation each frame, so
/// the baseline pays the same transform propagation as the plugin's rigs.
fn animate(
    time: bevy_ecs::system::Res<Time>,
    mut joints: bevy_ecs::system::Query<&mut Transform, bevy_ecs::query::With<Animated>>,
) {
    let a = time.elapsed_secs();
    for mut t in &mut joints {
        t.rotation = Quat::from_rotation_y(a.sin() * 0.1);
    }
}

/// A headless app (task pools, manual time, transforms); with the plugin and the actors,
/// or (`plugin == false`) the same rigs animated by [`animate`].
fn whole_app(s: &Scenario, performers: &Performers, plugin: bool) -> App {
    let mut app = App::new();
    app.add_plugins((TaskPoolPlugin::default(), TimePlugin, TransformPlugin));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / FRAME_HZ,
    )));
    if plugin {
        app.add_plugins(MocapPlugin::new());
        app.update();
        spawn_actors(&mut app, s, performers);
        return app;
    }
    app.update();
    for _ in 0..s.actors {
        let actor = MocapActor::with_preset(s.preset, 1.75);
        let entity = app.world_mut().spawn(Transform::default()).id();
        let mut commands = app.world_mut().commands();
        let rig = spawn_canonical_rig(&mut commands, entity, &actor.skeleton);
        app.world_mut().flush();
        for b in &rig.bones {
            app.world_mut().entity_mut(b.entity).insert(Animated);
        }
    }
    app.add_systems(bevy_app::Update, animate);
    app
}

/// Mean `App::update` time over `frames` frames, µs (feeding untimed).
fn mean_update_us(app: &mut App, performers: Option<&mut Performers>, frames: u64) -> f64 {
    let mut spent = Duration::ZERO;
    let mut performers = performers;
    for _ in 0..frames {
        if let Some(p) = performers.as_deref_mut() {
            p.feed(&mut app.world_mut().resource_mut::<MocapLinks>());
        }
        let start = Instant::now();
        app.update();
        spent += start.elapsed();
    }
    spent.as_secs_f64() * 1e6 / frames as f64
}

/// Per-frame times of one scenario. Frames differ in work (two or three samples per
/// sensor, one or two root-motion steps), so the cost is a mean; but a frame another
/// process preempted (more than three times the median: the plugin never has that much
/// more to do in one frame) carries that process's time, and a busy machine (the others'
/// builds) makes many of them. The goal is checked against the mean without those
/// (`kept_mean_us`); the plain mean and the median are shown too.
struct Summary {
    frames: usize,
    median_us: f64,
    mean_us: f64,
    kept_mean_us: f64,
    slow_share: f64,
}

impl Summary {
    fn of(mut frames: Vec<Duration>) -> Summary {
        frames.sort_unstable();
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        let n = frames.len().max(1);
        let median = frames.get(frames.len() / 2).copied().map_or(0.0, us);
        let kept: Vec<f64> = frames
            .iter()
            .copied()
            .map(us)
            .filter(|&t| t <= 3.0 * median)
            .collect();
        let slow = frames.len() - kept.len();
        Summary {
            frames: frames.len(),
            median_us: median,
            mean_us: frames.iter().copied().map(us).sum::<f64>() / n as f64,
            kept_mean_us: kept.iter().sum::<f64>() / kept.len().max(1) as f64,
            slow_share: slow as f64 / n as f64,
        }
    }
}

/// A fixed amount of work that no change to the project alters: 20 000 quaternion
/// products with normalisation, the kind of arithmetic the solver does.
fn baseline_work(seed: f32) -> Quat {
    let step = Quat::from_euler(mocap_core::glam::EulerRot::YXZ, 0.011 + seed, 0.007, 0.003);
    let mut q = Quat::IDENTITY;
    for _ in 0..20_000 {
        q = (q * step).normalize();
    }
    q
}

fn load_uptime() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|e| format!("unknown ({e})"))
}

fn main() {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP}: {e}"));
    let (skeleton, clip) = load_clip(&bytes, 1.75).unwrap_or_else(|e| panic!("{CLIP}: {e}"));
    let scenarios = [
        Scenario {
            name: "1 actor x 10 sensors",
            actors: 1,
            preset: SensorPreset::Thesis10,
            goal_us: 30.0,
            layer: None,
        },
        Scenario {
            name: "12 actors x 17 sensors",
            actors: 12,
            preset: SensorPreset::Full17,
            goal_us: 110.0,
            layer: None,
        },
        Scenario {
            name: "1 actor x 10, upper-body layer",
            actors: 1,
            preset: SensorPreset::Thesis10,
            goal_us: 30.0,
            layer: Some(MocapLayer::masked(1.0, JointMask::UPPER_BODY)),
        },
        Scenario {
            name: "12 actors x 17, upper-body layer",
            actors: 12,
            preset: SensorPreset::Full17,
            goal_us: 110.0,
            layer: Some(MocapLayer::masked(1.0, JointMask::UPPER_BODY)),
        },
    ];
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(3));
    // The machine's speed in this run (see the module docs).
    let baseline = {
        let times = RefCell::new(Vec::new());
        c.bench_function("baseline: 20000 quaternion products", |b| {
            b.iter_custom(|iters| {
                let mut spent = Duration::ZERO;
                let mut times = times.borrow_mut();
                for i in 0..iters {
                    let start = Instant::now();
                    std::hint::black_box(baseline_work(std::hint::black_box(i as f32 * 1e-9)));
                    let t = start.elapsed();
                    times.push(t);
                    spent += t;
                }
                spent
            })
        });
        Summary::of(times.into_inner())
    };
    let mut summaries = Vec::new();
    for s in &scenarios {
        let mut performers = Performers::new(s, &skeleton, &clip);
        let mut app = plugin_only_app(s, &performers);
        for _ in 0..WARM_UP_FRAMES {
            plugin_frame(&mut app, &mut performers);
        }
        check_solving(&mut app, s);
        // Every timed frame, criterion's warm-up included, for the summary below.
        let frames = RefCell::new(Vec::new());
        c.bench_function(&format!("plugin systems per frame: {}", s.name), |b| {
            b.iter_custom(|iters| {
                let mut spent = Duration::ZERO;
                let mut frames = frames.borrow_mut();
                for _ in 0..iters {
                    let frame = plugin_frame(&mut app, &mut performers);
                    frames.push(frame);
                    spent += frame;
                }
                spent
            })
        });
        summaries.push(Summary::of(frames.into_inner()));
    }
    c.final_summary();
    println!(
        "\nthe plugin's systems per frame (load average {}; baseline {:.1} µs, figures in \
         brackets are multiples of it):",
        load_uptime(),
        baseline.kept_mean_us
    );
    for (s, f) in scenarios.iter().zip(&summaries) {
        // A scenario left out by a name filter on the command line timed nothing.
        if f.frames == 0 {
            println!("  {:<30} not run", s.name);
            continue;
        }
        println!(
            "  {:<30} {:>6.1} µs [x{:.3}] (goal <= {} µs: {}); median {:.1} µs, mean of all {:.1} µs; \
             {} frames, {:.2}% of them over 3x the median (preempted, left out)",
            s.name,
            f.kept_mean_us,
            f.kept_mean_us / baseline.kept_mean_us.max(1e-9),
            s.goal_us,
            if f.kept_mean_us <= s.goal_us {
                "met"
            } else {
                "NOT met"
            },
            f.median_us,
            f.mean_us,
            f.frames,
            f.slow_share * 100.0,
        );
    }
    println!(
        "\nwhole app frames, same run (multi-threaded executor, transform propagation; \
         the difference of two frames, noisy):"
    );
    for s in &scenarios {
        let mut performers = Performers::new(s, &skeleton, &clip);
        let mut with = whole_app(s, &performers, true);
        let mut animated = whole_app(s, &performers, false);
        let frames = 3000;
        let (mut with_us, mut base_us) = (0.0, 0.0);
        mean_update_us(&mut with, Some(&mut performers), WARM_UP_FRAMES);
        mean_update_us(&mut animated, None, WARM_UP_FRAMES);
        // Interleaved, to share the machine's state fairly.
        for _ in 0..3 {
            base_us += mean_update_us(&mut animated, None, frames) / 3.0;
            with_us += mean_update_us(&mut with, Some(&mut performers), frames) / 3.0;
        }
        println!(
            "  {:<30} {:>7.1} µs with the plugin, {:>7.1} µs with animated rigs: added {:>6.1} µs",
            s.name,
            with_us,
            base_us,
            with_us - base_us,
        );
    }
    println!("(load average {})", load_uptime());
}
