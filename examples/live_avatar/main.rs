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
//! ```
//!
//! Automation (the smoke test uses it): `--exit-after SECS`, `--screenshot PATH` (saved
//! just before exit), `--screenshot-at SECS=PATH` (more screenshots), `--calibrate-at SECS`
//! (starts calibration with the same message the UI sends).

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
    /// Quit after this many seconds.
    #[arg(long)]
    exit_after: Option<f64>,
    /// Save a screenshot here just before exiting (needs --exit-after).
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// Save another screenshot at a time: SECS=PATH (repeatable).
    #[arg(long, value_parser = automation::parse_timed_path)]
    screenshot_at: Vec<(f64, PathBuf)>,
    /// Start calibration at this time, as the UI button does (default with the simulated
    /// suit: at start, so its prelude calibrates it).
    #[arg(long)]
    calibrate_at: Option<f64>,
    /// Where recordings go (default: ./recordings).
    #[arg(long, default_value = "recordings")]
    recordings: PathBuf,
}

/// The repository's `assets/` (also when started from elsewhere by cargo).
pub fn assets_dir() -> PathBuf {
    if let Ok(root) = std::env::var("BEVY_ASSET_ROOT") {
        return PathBuf::from(root).join("assets");
    }
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    if here.is_dir() {
        here
    } else {
        PathBuf::from("assets")
    }
}

fn main() {
    let args = Args::parse();
    let mut mocap = MocapPlugin::new().with_settings(MocapSettings {
        recordings_dir: Some(args.recordings.clone()),
        ..MocapSettings::default()
    });
    if args.port.is_empty() {
        let clip = args
            .clip
            .clone()
            .unwrap_or_else(|| assets_dir().join("clips/cmu_131_01.bvh"));
        mocap = mocap.with_source(MocapSource::Simulated(SimulatedSuit::new(
            ClipSource::File(clip),
        )));
    } else {
        for port in &args.port {
            mocap = mocap.with_source(MocapSource::Serial {
                port: port.clone(),
                baud: args.baud,
                protocol: args.protocol,
            });
        }
    }
    let mut app = App::new();
    if let Some(character) = &args.character {
        avatar::register_character_source(&mut app, character);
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
    .insert_resource(args)
    .add_plugins((
        scene::ScenePlugin,
        avatar::AvatarPlugin,
        ui::UiPlugin,
        automation::AutomationPlugin,
    ))
    .run();
}
