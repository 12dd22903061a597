//! # layered: mocap over a character's own animation
//!
//! The bundled RiggedFigure plays its authored "Wave" clip with Bevy's `AnimationPlayer`
//! while the simulated suit's mocap drives its upper body through a `MocapLayer`
//! (`JointMask::UPPER_BODY`): the slider fades mocap from 0 (the clip alone) to 1 (the
//! upper body is pure mocap, the legs and hips stay the clip's). **K** calibrates again.
//!
//! ```sh
//! cargo run --example layered
//! ```

#[path = "shared/assets.rs"]
mod assets;
#[path = "shared/automation.rs"]
mod automation;

use bevy::prelude::*;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_mocap::prelude::*;
use clap::Parser;

#[derive(Parser, Clone)]
struct Args {
    /// The mocap layer's weight at start, 0 (animation only) to 1.
    #[arg(long, default_value_t = 1.0)]
    weight: f32,
    #[command(flatten)]
    automation: automation::AutomationArgs,
}

const FIGURE: &str = "characters/RiggedFigure.glb";

fn main() {
    let args = Args::parse();
    let clip = assets::assets_dir().join("clips/cmu_131_01.bvh");
    App::new()
        .add_plugins(DefaultPlugins.set(AssetPlugin {
            file_path: assets::assets_dir().to_string_lossy().into_owned(),
            ..default()
        }))
        .add_plugins(
            MocapPlugin::new().with_source(MocapSource::Simulated(SimulatedSuit::new(
                ClipSource::File(clip),
            ))),
        )
        .add_plugins(EguiPlugin::default())
        .add_plugins(automation::AutomationPlugin {
            args: args.automation.clone(),
            simulated: true,
            name: "layered",
        })
        .insert_resource(StartWeight(args.weight.clamp(0.0, 1.0)))
        .add_systems(Startup, setup)
        .add_systems(Update, calibrate_key)
        .add_systems(EguiPrimaryContextPass, weight_slider)
        .run();
}

#[derive(Resource)]
struct StartWeight(f32);

fn setup(mut commands: Commands, assets: Res<AssetServer>, weight: Res<StartWeight>) {
    let actor = commands
        .spawn((
            MocapActor::ten_sensor_suit(1.75),
            MocapLayer::masked(weight.0, JointMask::UPPER_BODY),
            Transform::default(),
            Visibility::default(),
        ))
        .id();
    commands
        .spawn((
            WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset(FIGURE))),
            SceneRig::detect(),
            ChildOf(actor),
        ))
        .observe(play_wave);
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.0, 1.3, 3.5).looking_at(Vec3::new(0.0, 0.8, 0.0), Vec3::Y),
    ));
    commands.spawn((
        DirectionalLight::default(),
        Transform::from_xyz(2.0, 4.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
}

/// Once the figure exists, its own clip plays on the player Bevy's glTF loader gave it.
fn play_wave(
    ready: On<WorldInstanceReady>,
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
    children: Query<&Children>,
    mut players: Query<&mut AnimationPlayer>,
) {
    let (graph, node) =
        AnimationGraph::from_clip(assets.load(GltfAssetLabel::Animation(0).from_asset(FIGURE)));
    let graph = graphs.add(graph);
    for entity in children.iter_descendants(ready.entity) {
        if let Ok(mut player) = players.get_mut(entity) {
            player.play(node).repeat();
            commands
                .entity(entity)
                .insert(AnimationGraphHandle(graph.clone()));
        }
    }
}

fn calibrate_key(
    keys: Res<ButtonInput<KeyCode>>,
    actor: Single<Entity, With<MocapActor>>,
    mut commands: Commands,
) {
    if keys.just_pressed(KeyCode::KeyK) {
        commands.write_message(StartCalibration { actor: *actor });
    }
}

fn weight_slider(mut contexts: EguiContexts, mut layer: Single<&mut MocapLayer>) -> Result {
    egui::Window::new("mocap layer").show(contexts.ctx_mut()?, |ui| {
        ui.add(egui::Slider::new(&mut layer.weight, 0.0..=1.0).text("upper-body weight"));
        ui.label("0: the figure's own animation · 1: mocap on the upper body");
    });
    Ok(())
}
