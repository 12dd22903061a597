//! The room: floor with a grid, walls, lights, a mirror in front of the actor (a camera
//! rendering into a texture shown on a quad, flipped like a mirror), and the viewer's
//! camera with two modes: third person (follows the avatar; orbit with the right mouse
//! button and the wheel) and first person (at the avatar's head joint).
//!
//! World = actor space: Y up, floor `y = 0`, metres; the room is 8 m × 8 m around the
//! origin. The actor starts at the centre facing +Z (the canonical facing) and walks
//! around with its root motion; the mirror hangs on the +Z wall, 3.85 m in front of the
//! centre (the bundled clip walks about 2.9 m toward it), and stays fixed.

use crate::avatar::AvatarRoot;
use bevy::camera::visibility::RenderLayers;
use bevy::camera::{RenderTarget, Viewport};
use bevy::image::Image;
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;
use bevy::render::render_resource::TextureFormat;
use bevy_egui::PrimaryEguiContext;
use bevy_mocap::prelude::*;

pub struct ScenePlugin;

impl Plugin for ScenePlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(ClearColor(Color::srgb(0.08, 0.09, 0.11)))
            .insert_resource(GlobalAmbientLight {
                color: Color::WHITE,
                brightness: 250.0,
                ..default()
            })
            .insert_resource(bevy_egui::EguiGlobalSettings {
                auto_create_primary_context: false,
                ..default()
            })
            .init_resource::<ViewMode>()
            .add_systems(Startup, (setup, keep_real_time))
            .add_systems(Update, (draw_grid, orbit_controls, fit_viewer_viewport))
            .add_systems(PostUpdate, follow_head.after(TransformSystems::Propagate));
    }
}

/// Which camera the viewer looks through.
#[derive(Resource, Default, Clone, Copy, PartialEq, Eq, Debug)]
pub enum ViewMode {
    /// Behind and above the avatar, looking into the mirror.
    #[default]
    ThirdPerson,
    /// At the head joint, looking where the head looks.
    FirstPerson,
}

#[derive(Component)]
pub struct ViewerCamera {
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
    /// The point the third-person camera looks at: the avatar's hips, smoothed
    /// ([`FOLLOW_SECONDS`]); `None` until the hips have been seen.
    pub focus: Option<Vec3>,
}

const MIRROR_Z: f32 = 3.85;
/// Time constant of the third-person camera following the hips, seconds: it keeps up
/// with walking without passing on every sway of the pelvis.
const FOLLOW_SECONDS: f32 = 0.4;
/// Where the camera looks before the avatar's hips exist: their rest height above the
/// centre.
const REST_FOCUS: Vec3 = Vec3::new(0.0, 0.95, 0.0);

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut images: ResMut<Assets<Image>>,
) {
    // Floor and walls.
    let floor = materials.add(StandardMaterial {
        base_color: Color::srgb(0.32, 0.33, 0.36),
        perceptual_roughness: 0.9,
        ..default()
    });
    let wall = materials.add(StandardMaterial {
        base_color: Color::srgb(0.55, 0.57, 0.62),
        perceptual_roughness: 0.95,
        ..default()
    });
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(8.0, 8.0))),
        MeshMaterial3d(floor),
    ));
    for (pos, rot) in [
        (Vec3::new(0.0, 1.5, -4.0), Quat::IDENTITY),
        (
            Vec3::new(-4.0, 1.5, 0.0),
            Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
        ),
        (
            Vec3::new(4.0, 1.5, 0.0),
            Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2),
        ),
        (
            Vec3::new(0.0, 1.5, 4.0),
            Quat::from_rotation_y(std::f32::consts::PI),
        ),
    ] {
        commands.spawn((
            Mesh3d(meshes.add(Cuboid::new(8.0, 3.0, 0.1))),
            MeshMaterial3d(wall.clone()),
            Transform::from_translation(pos).with_rotation(rot),
        ));
    }
    commands.spawn((
        // Shadows off: the demo must stay usable on software rendering.
        DirectionalLight {
            illuminance: 6000.0,
            shadow_maps_enabled: false,
            ..default()
        },
        Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.spawn((
        PointLight {
            intensity: 400_000.0,
            range: 12.0,
            shadow_maps_enabled: false,
            ..default()
        },
        Transform::from_xyz(-1.5, 2.8, 1.0),
    ));

    // Mirror: a camera on the mirror plane looking at the actor renders into a texture;
    // the quad shows it flipped left-right, as a mirror does.
    let target = images.add(Image::new_target_texture(
        400,
        440,
        TextureFormat::Bgra8UnormSrgb,
        None,
    ));
    commands.spawn((
        Camera3d::default(),
        Camera {
            order: -1,
            clear_color: ClearColorConfig::Custom(Color::srgb(0.12, 0.13, 0.16)),
            ..default()
        },
        Msaa::Off,
        RenderTarget::Image(target.clone().into()),
        Transform::from_xyz(0.0, 1.2, MIRROR_Z - 0.05)
            .looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
        // Narrower than the default 45°: the room's centre is far from the wall.
        Projection::Perspective(PerspectiveProjection {
            fov: 36f32.to_radians(),
            ..default()
        }),
    ));
    // No culling: the quad's x is mirrored (scale −1), which turns its winding around.
    let glass = materials.add(StandardMaterial {
        base_color_texture: Some(target),
        unlit: true,
        cull_mode: None,
        ..default()
    });
    let frame = materials.add(StandardMaterial {
        base_color: Color::srgb(0.15, 0.12, 0.1),
        ..default()
    });
    commands.spawn((
        Mesh3d(meshes.add(Rectangle::new(2.0, 2.2))),
        MeshMaterial3d(glass),
        // The quad faces -Z (toward the actor); x flipped for the mirror image.
        Transform::from_xyz(0.0, 1.2, MIRROR_Z)
            .with_rotation(Quat::from_rotation_y(std::f32::consts::PI))
            .with_scale(Vec3::new(-1.0, 1.0, 1.0)),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Cuboid::new(2.1, 2.3, 0.04))),
        MeshMaterial3d(frame),
        Transform::from_xyz(0.0, 1.2, MIRROR_Z + 0.03),
    ));

    // The panels: a camera of their own over the whole window, drawing nothing of the
    // scene, so the viewer's view can be fitted between them.
    commands.spawn((
        Camera2d,
        Camera {
            order: 1,
            clear_color: ClearColorConfig::None,
            ..default()
        },
        Msaa::Off,
        PrimaryEguiContext,
        RenderLayers::none(),
    ));
    // The viewer.
    commands.spawn((
        Camera3d::default(),
        Camera {
            order: 0,
            ..default()
        },
        Msaa::Off,
        ViewerCamera {
            yaw: 0.45,
            pitch: 0.3,
            distance: 3.6,
            focus: None,
        },
        Transform::default(),
    ));
}

/// On slow (software) rendering, frames can take most of a second; let the app clock,
/// which steps the simulated suit, follow the wall clock anyway.
fn keep_real_time(mut time: ResMut<Time<Virtual>>) {
    time.set_max_delta(std::time::Duration::from_secs(2));
}

fn draw_grid(mut gizmos: Gizmos) {
    gizmos.grid(
        Isometry3d::new(
            Vec3::new(0.0, 0.002, 0.0),
            Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
        ),
        UVec2::new(16, 16),
        Vec2::splat(0.5),
        Color::srgba(0.8, 0.85, 0.9, 0.25),
    );
}

/// Third person: follows the avatar's hips smoothly, keeping its offset (right mouse
/// drag orbits, the wheel zooms), looking at the hips.
#[allow(clippy::too_many_arguments)] // a Bevy system: each argument is a query or resource
fn orbit_controls(
    mode: Res<ViewMode>,
    time: Res<Time>,
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    avatar: Query<&AvatarRoot>,
    globals: Query<&GlobalTransform>,
    mut cams: Query<(&mut ViewerCamera, &mut Transform)>,
) {
    let hips = avatar
        .single()
        .ok()
        .and_then(|root| root.hips)
        .and_then(|h| globals.get(h).ok())
        .map(GlobalTransform::translation)
        .filter(|p| p.is_finite());
    let follow = 1.0 - (-time.delta_secs() / FOLLOW_SECONDS).exp();
    for (mut cam, mut tf) in &mut cams {
        // Follow in both modes, so coming back to third person finds the avatar.
        cam.focus = match (cam.focus, hips) {
            (Some(f), Some(h)) => Some(f.lerp(h, follow)),
            (None, h) => h,
            (f, None) => f,
        };
        if *mode != ViewMode::ThirdPerson {
            continue;
        }
        if buttons.pressed(MouseButton::Right) {
            cam.yaw -= motion.delta.x * 0.005;
            cam.pitch = (cam.pitch + motion.delta.y * 0.005).clamp(-0.2, 1.2);
        }
        cam.distance = (cam.distance - scroll.delta.y * 0.2).clamp(1.0, 7.0);
        let target = cam.focus.unwrap_or(REST_FOCUS);
        // Behind the actor (−Z side), so the mirror in front (+Z) is in view.
        let offset = Vec3::new(
            cam.yaw.sin() * cam.pitch.cos(),
            cam.pitch.sin(),
            -cam.yaw.cos() * cam.pitch.cos(),
        ) * cam.distance;
        *tf = Transform::from_translation(target + offset).looking_at(target, Vec3::Y);
    }
}

/// Fits the viewer's view into the part of the window the panels leave free (the
/// panels draw over the whole window from their own camera), so the camera's centre, where
/// the avatar is followed to, is the middle of what can be seen.
fn fit_viewer_viewport(
    ui_state: Res<crate::ui::UiState>,
    windows: Query<&Window, With<bevy::window::PrimaryWindow>>,
    mut cams: Query<&mut Camera, With<ViewerCamera>>,
) {
    let (Some((rect, points)), Ok(window)) = (ui_state.free_rect, windows.single()) else {
        return;
    };
    let size = UVec2::new(window.physical_width(), window.physical_height());
    if size.x == 0 || size.y == 0 || !(points.is_finite() && points > 0.0) {
        return;
    }
    let px = |v: f32, max: u32| ((v * points).round().max(0.0) as u32).min(max);
    let min = UVec2::new(px(rect.min.x, size.x - 1), px(rect.min.y, size.y - 1));
    let max = UVec2::new(px(rect.max.x, size.x), px(rect.max.y, size.y));
    let viewport = Viewport {
        physical_position: min,
        physical_size: max.saturating_sub(min).max(UVec2::ONE),
        ..default()
    };
    for mut camera in &mut cams {
        let same = camera.viewport.as_ref().is_some_and(|v| {
            v.physical_position == viewport.physical_position
                && v.physical_size == viewport.physical_size
        });
        if !same {
            camera.viewport = Some(viewport.clone());
        }
    }
}

/// First person: the viewer sits at the head joint, looking along the head's forward.
/// (The head's orientation comes from the canonical solve, so it is right whatever the
/// character's bone axes are; its position from the head bone.)
fn follow_head(
    mode: Res<ViewMode>,
    avatar: Query<(&AvatarRoot, &ActorPose, &GlobalTransform)>,
    globals: Query<&GlobalTransform>,
    mut cams: Query<&mut Transform, With<ViewerCamera>>,
) {
    if *mode != ViewMode::FirstPerson {
        return;
    }
    let Ok((root, pose, actor_global)) = avatar.single() else {
        return;
    };
    let Some(head_pos) = root
        .head
        .and_then(|h| globals.get(h).ok())
        .map(GlobalTransform::translation)
    else {
        return;
    };
    let head_rot = actor_global.rotation()
        * pose.solved.as_ref().map_or(Quat::IDENTITY, |s| {
            s.world[mocap_core::skeleton::Joint::Head.index()]
        });
    for mut tf in &mut cams {
        let eye = head_pos + head_rot * Vec3::new(0.0, 0.09, 0.1);
        *tf = Transform::from_translation(eye).looking_to(head_rot * Vec3::Z, head_rot * Vec3::Y);
    }
}
