//! # live_avatar: the bevy_mocap demo
//!
//! A VR-style room with a live avatar: the built-in simulated suit plays a bundled CMU clip
//! (after its calibration prelude, so calibration happens as it would with real sensors),
//! or real sensors stream over `--port`. The avatar stands on the floor and walks around
//! the room with its root motion. A mirror shows it from the front; the camera toggles
//! between third person (following the avatar, orbit) and first person (at the head
//! joint). egui panels: sensor status, calibration (countdown, pose silhouette, result,
//! heading reset, position reset), recording, BVH playback, serial ports.
//!
//! ```sh
//! cargo run --release --example live_avatar                     # simulated suit
//! cargo run --release --example live_avatar -- --port /dev/rfcomm0 --port /dev/rfcomm1
//! cargo run --release --example live_avatar -- --character assets/characters/RiggedFigure.glb
//! cargo run --release --example live_avatar -- --slimevr                # SlimeVR trackers, UDP 6969
//! cargo run --release --example live_avatar -- --vmc-in 39539           # a VMC performer drives it
//! cargo run --release --example live_avatar -- --vmc-out 127.0.0.1:39540  # send it to a VMC app
//! ```
//!
//! **SlimeVR** (`--slimevr [PORT]`): each tracker that connects is one link; its IMUs are
//! assigned to the thesis layout's bones in the order they first send (head, chest, upper
//! arms, …) unless the map file (`--slimevr-map`, default `slimevr_map.toml`) names them.
//! The Sensors panel has a bone drop-down per SlimeVR sensor; every change is saved to
//! that file (`slimevr = "MAC/IMU"` entries) and needs a new calibration (K).
//! **VMC in** (`--vmc-in PORT`): the avatar follows the performer received there (no
//! sensors, no calibration; H turns it to face forward). **VMC out** (`--vmc-out
//! HOST:PORT`, repeatable): the avatar is sent as a VMC performer at 60 Hz.
//!
//! Automation (the smoke test uses it): `--exit-after SECS`, `--screenshot PATH` (saved
//! just before exit), `--screenshot-at SECS=PATH` (more screenshots), `--calibrate-at SECS`
//! (starts calibration with the same message the UI sends).

#[path = "../shared/assets.rs"]
mod assets;
#[path = "../shared/automation.rs"]
mod automation;
mod avatar;
mod scene;
mod ui;

use bevy::prelude::*;
use bevy::window::WindowResolution;
use bevy_egui::EguiPlugin;
use bevy_mocap::prelude::*;
use clap::Parser;
use mocap_core::protocol::Protocol;
use std::path::PathBuf;

/// Command-line options.
#[derive(Parser, Resource, Clone, Debug)]
#[command(name = "live_avatar", about = "bevy_mocap live avatar demo")]
pub struct Args {
    /// Serial port of a sensor link (repeat for more links); without any, the simulated suit runs.
    #[arg(long)]
    port: Vec<String>,
    /// Baud rate of the ports.
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// Wire protocol of the ports: text or binary.
    #[arg(long, default_value = "text")]
    protocol: Protocol,
    /// A glTF humanoid to drive instead of the built-in mannequin (RiggedFigure, Mixamo, VRM
    /// or canonical joint names).
    #[arg(long)]
    character: Option<PathBuf>,
    /// BVH clip the simulated suit performs (default: the bundled CMU clip).
    #[arg(long)]
    clip: Option<PathBuf>,
    #[command(flatten)]
    automation: automation::AutomationArgs,
    /// Where recordings go (default: ./recordings).
    #[arg(long, default_value = "recordings")]
    recordings: PathBuf,
    /// Listen for SlimeVR trackers on UDP (default port 6969) instead of running the
    /// simulated suit.
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "6969")]
    slimevr: Option<u16>,
    /// Which SlimeVR sensor is on which bone: read at start if it exists, written on every
    /// change in the Sensors panel.
    #[arg(long, default_value = "slimevr_map.toml")]
    slimevr_map: PathBuf,
    /// Drive the avatar from a VMC performer received on this UDP port.
    #[arg(long, value_name = "PORT")]
    vmc_in: Option<u16>,
    /// Send the avatar as a VMC performer to HOST:PORT (repeatable).
    #[arg(long, value_name = "HOST:PORT")]
    vmc_out: Vec<String>,
}

impl Args {
    /// Whether the in-process simulated suit runs (no other source given).
    pub fn simulated(&self) -> bool {
        self.port.is_empty() && self.slimevr.is_none() && self.vmc_in.is_none()
    }
}

pub use assets::assets_dir;

fn main() {
    let args = Args::parse();
    let mut mocap = MocapPlugin::new().with_recordings_dir(&args.recordings);
    if args.simulated() {
        let clip = args
            .clip
            .clone()
            .unwrap_or_else(|| assets_dir().join("clips/cmu_131_01.bvh"));
        mocap = mocap.with_source(MocapSource::Simulated(SimulatedSuit::new(
            ClipSource::File(clip),
        )));
    } else {
        if let Some(port) = args.slimevr {
            mocap = mocap.with_source(MocapSource::slimevr(port));
        }
        for port in &args.port {
            mocap = mocap.with_source(
                SerialSource::new(port)
                    .with_baud(args.baud)
                    .with_protocol(args.protocol),
            );
        }
    }
    let mut app = App::new();
    if let Some(character) = &args.character {
        assets::character_source(&mut app, character);
    }
    app.add_plugins(
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: Some(Window {
                    title: "bevy_mocap — live avatar".into(),
                    resolution: WindowResolution::from((1280u32, 720u32)),
                    ..default()
                }),
                ..default()
            })
            .set(AssetPlugin {
                file_path: assets_dir().to_string_lossy().into_owned(),
                ..default()
            }),
    )
    .add_plugins(mocap)
    .add_plugins(EguiPlugin::default())
    .insert_resource(args.clone())
    .add_plugins((
        scene::ScenePlugin,
        avatar::AvatarPlugin,
        ui::UiPlugin,
        automation::AutomationPlugin {
            args: args.automation.clone(),
            simulated: args.simulated(),
            name: "live_avatar",
        },
        live_sources::LiveSourcesPlugin,
    ))
    .run();
}

/// `--slimevr`, `--vmc-in` and `--vmc-out` on the avatar.
pub mod live_sources {
    use bevy::prelude::*;
    use bevy_mocap::prelude::*;
    use mocap_core::skeleton::{Joint, SensorPreset};
    use mocap_core::solve::{BodyMap, SensorBinding};
    use mocap_ingest::slimevr::{Mac, SlimeSensorId};
    use mocap_record::sensor_map::{
        MapEntry, MapSensor, SlimeSensorName, load_sensor_map_entries, sensor_map_entries_to_toml,
    };

    /// Attaches VMC in/out to the avatar and keeps the SlimeVR sensor map.
    pub struct LiveSourcesPlugin;

    impl Plugin for LiveSourcesPlugin {
        fn build(&self, app: &mut App) {
            app.add_observer(attach_vmc)
                .add_systems(Startup, load_slimevr_map)
                .add_systems(Update, (assign_slimevr_sensors, vmc_heading_reset));
        }
    }

    /// Which SlimeVR sensor is on which bone (the demo's map, saved to `--slimevr-map`).
    #[derive(Resource, Default)]
    pub struct SlimeAssignments {
        /// Sensor → bone, in assignment order.
        pub bones: Vec<(SlimeSensorId, Joint)>,
        /// Every sensor assigned at some point (by the file, discovery or the panel): only
        /// sensors not in it are assigned automatically.
        pub known: Vec<SlimeSensorId>,
        /// Changed since the actor's map was rebuilt.
        pub changed: bool,
        /// What happened to the map file, for the panel.
        pub status: String,
    }

    impl SlimeAssignments {
        /// The bone of `sensor`, if assigned.
        pub fn bone(&self, sensor: SlimeSensorId) -> Option<Joint> {
            self.bones
                .iter()
                .find(|(s, _)| *s == sensor)
                .map(|&(_, j)| j)
        }

        /// Puts `sensor` on `joint` (`None`: on no bone); a sensor already on that bone
        /// leaves it.
        pub fn assign(&mut self, sensor: SlimeSensorId, joint: Option<Joint>) {
            self.bones.retain(|&(s, j)| s != sensor && Some(j) != joint);
            if let Some(j) = joint {
                self.bones.push((sensor, j));
            }
            if !self.known.contains(&sensor) {
                self.known.push(sensor);
            }
            self.changed = true;
        }
    }

    fn attach_vmc(add: On<Add, MocapActor>, args: Res<crate::Args>, mut commands: Commands) {
        let mut e = commands.entity(add.entity);
        if let Some(port) = args.vmc_in {
            e.insert(VmcPerformer { port });
        }
        if !args.vmc_out.is_empty() {
            e.insert(VmcOut {
                targets: args.vmc_out.clone(),
                rate_hz: 60.0,
            });
        }
    }

    /// The heading reset (H, the panel's button) of an actor driven over VMC turns the
    /// performer to face forward.
    fn vmc_heading_reset(
        mut resets: MessageReader<ResetHeading>,
        performers: Query<(), With<VmcPerformer>>,
        mut vmc: MessageWriter<ResetVmcHeading>,
    ) {
        for r in resets.read() {
            if performers.contains(r.actor) {
                vmc.write(ResetVmcHeading { actor: r.actor });
            }
        }
    }

    fn load_slimevr_map(args: Res<crate::Args>, mut commands: Commands) {
        if args.slimevr.is_none() {
            return;
        }
        let mut assignments = SlimeAssignments::default();
        let path = &args.slimevr_map;
        if path.exists() {
            match load_sensor_map_entries(path) {
                Ok(entries) => {
                    for e in entries {
                        if let MapSensor::SlimeVr(s) = e.sensor {
                            let id = SlimeSensorId {
                                mac: Mac(s.mac),
                                imu: s.imu,
                            };
                            assignments.assign(id, Some(e.joint));
                        }
                    }
                    assignments.status = format!("read {}", path.display());
                }
                Err(e) => {
                    error!("{e}");
                    assignments.status = format!("not read: {e}");
                }
            }
        }
        assignments.changed = true;
        commands.insert_resource(assignments);
    }

    /// New SlimeVR sensors take the next free bone of the thesis layout; any change
    /// rebuilds the avatar's map (keys from `MocapLinks`) and is saved.
    fn assign_slimevr_sensors(
        args: Res<crate::Args>,
        assignments: Option<ResMut<SlimeAssignments>>,
        readings: Res<SensorReadings>,
        mut links: ResMut<MocapLinks>,
        mut actors: Query<&mut MocapActor>,
    ) {
        let Some(mut assignments) = assignments else {
            return;
        };
        let layout = BodyMap::from_preset(SensorPreset::Thesis10);
        let fresh: Vec<SlimeSensorId> = readings
            .iter()
            .filter_map(|(k, _)| links.slimevr_sensor(k))
            .filter(|s| !assignments.known.contains(s))
            .collect();
        for sensor in fresh {
            // Discovery order, like `mocap record --slimevr`; a sensor the user took off
            // every bone stays off.
            let free = layout
                .bindings
                .iter()
                .map(|b| b.joint)
                .find(|j| assignments.bones.iter().all(|(_, k)| k != j));
            if let Some(j) = free {
                info!("SlimeVR sensor {sensor} → {j}");
                assignments.assign(sensor, Some(j));
            }
        }
        if !assignments.changed {
            return;
        }
        assignments.changed = false;
        let mut map = BodyMap::default();
        let mut entries = Vec::new();
        for &(sensor, joint) in &assignments.bones {
            let Some(key) = links.slimevr_key(sensor) else {
                continue;
            };
            map.bindings.push(SensorBinding {
                key,
                joint,
                name: format!("{joint} ({sensor})"),
            });
            entries.push(MapEntry {
                sensor: MapSensor::SlimeVr(SlimeSensorName {
                    mac: sensor.mac.0,
                    imu: sensor.imu,
                }),
                joint,
                name: format!("{joint} ({sensor})"),
            });
        }
        for mut actor in &mut actors {
            actor.map = map.clone();
        }
        if !entries.is_empty() {
            let path = &args.slimevr_map;
            assignments.status = match std::fs::write(path, sensor_map_entries_to_toml(&entries)) {
                Ok(()) => format!("saved {}", path.display()),
                Err(e) => format!("not saved to {}: {e}", path.display()),
            };
        }
    }
}
