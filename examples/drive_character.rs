//! # drive_character: your own glTF humanoid, driven by mocap
//!
//! Loads a humanoid `.glb` (the path on the command line, or the bundled RiggedFigure),
//! binds it by its joint names once its scene is ready (`SceneRig`: Mixamo, VRM/Unity,
//! CMU, Blender, `_l/_r` or RiggedFigure names are detected), and drives it from the
//! simulated suit (or `--port` serial links). **K** calibrates (hold a T-pose, then the
//! ski pose when told), **R** starts and stops a recording (`recordings/take-N.bvh`).
//!
//! ```sh
//! cargo run --example drive_character                      # bundled figure, simulated suit
//! cargo run --example drive_character -- my_character.glb --port /dev/rfcomm0
//! ```

#[path = "shared/assets.rs"]
mod assets;
#[path = "shared/automation.rs"]
mod automation;

use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;
use bevy_mocap::prelude::*;
use bevy_mocap::recording::ActiveRecording;
use clap::Parser;
use std::path::PathBuf;

#[derive(Parser, Clone)]
struct Args {
    /// A humanoid glTF binary (default: assets/characters/RiggedFigure.glb).
    character: Option<PathBuf>,
    /// Serial port of a sensor link (repeat for more); without any, the simulated suit runs.
    #[arg(long)]
    port: Vec<String>,
    #[command(flatten)]
    automation: automation::AutomationArgs,
}

#[derive(Resource)]
struct Character(String);

fn main() {
    let args = Args::parse();
    let character = args
        .character
        .clone()
        .unwrap_or_else(|| assets::assets_dir().join("characters/RiggedFigure.glb"));
    let mut mocap = MocapPlugin::new();
    for port in &args.port {
        mocap = mocap.with_source(MocapSource::serial(port));
    }
    if args.port.is_empty() {
        let clip = assets::assets_dir().join("clips/cmu_131_01.bvh");
        mocap = mocap.with_source(MocapSource::Simulated(SimulatedSuit::new(
            ClipSource::File(clip),
        )));
    }
    let mut app = App::new();
    let scene = assets::character_source(&mut app, &character);
    app.add_plugins(DefaultPlugins)
        .add_plugins(mocap)
        .add_plugins(automation::AutomationPlugin {
            args: args.automation.clone(),
            simulated: args.port.is_empty(),
            name: "drive_character",
        })
        .insert_resource(Character(scene))
        .add_systems(Startup, setup)
        .add_systems(Update, keys)
        .run();
}

fn setup(mut commands: Commands, assets: Res<AssetServer>, character: Res<Character>) {
    let actor = commands
        .spawn((
            MocapActor::ten_sensor_suit(1.75),
            Transform::default(),
            Visibility::default(),
        ))
        .id();
    commands.spawn((
        WorldAssetRoot(assets.load(&character.0)),
        SceneRig::detect(),
        ChildOf(actor),
    ));
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.0, 1.4, 4.0).looking_at(Vec3::new(0.0, 0.9, 0.0), Vec3::Y),
    ));
    commands.spawn((
        DirectionalLight::default(),
        Transform::from_xyz(2.0, 4.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
}

fn keys(
    keys: Res<ButtonInput<KeyCode>>,
    actor: Single<(Entity, Has<ActiveRecording>), With<MocapActor>>,
    mut commands: Commands,
    mut takes: Local<u32>,
) {
    let (actor, recording) = *actor;
    if keys.just_pressed(KeyCode::KeyK) {
        commands.write_message(StartCalibration { actor });
    }
    if keys.just_pressed(KeyCode::KeyR) {
        if recording {
            commands.write_message(StopRecording { actor });
        } else {
            // The next take number not on disk, nor left as an unfinished take's journal
            // (the recorder never replaces either).
            let _ = std::fs::create_dir_all("recordings");
            let path = loop {
                *takes += 1;
                let path = PathBuf::from(format!("recordings/take-{}.bvh", *takes));
                let journal = PathBuf::from(format!("recordings/take-{}.bvh.journal", *takes));
                if !path.exists() && !journal.exists() {
                    break path;
                }
            };
            info!("recording to {}", path.display());
            commands.write_message(StartRecording::new(actor, path));
        }
    }
}
