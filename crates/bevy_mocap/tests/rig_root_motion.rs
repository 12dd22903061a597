//! Rigs move with the actor's root: the canonical rig and the RiggedFigure (a glTF whose
//! rig space is Z-up under its own root node, with other proportions) are given solved
//! poses with known roots (actor space, metres), and their joints' `GlobalTransform`s
//! are compared with where the body must be: the hips move by the root's offset times the
//! rig's scale (its leg length over the canonical one), and in a crouch whose root is
//! lowered onto the floor the feet stay on each rig's own floor (where they are when the
//! actor stands at rest).

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_mocap::rig::RigNode;
use bevy_transform::components::{GlobalTransform, Transform};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Pose, Skeleton};
use mocap_core::solve::{SolvedBody, lowest_point_height};

/// The solved body a sensor solve would give for a pose.
fn solved(skeleton: &Skeleton, pose: Pose) -> SolvedBody {
    let world = skeleton.forward_kinematics(&pose);
    SolvedBody {
        world: core::array::from_fn(|i| {
            Joint::from_index(i)
                .and_then(|j| world.rotation(j))
                .unwrap_or(Quat::IDENTITY)
        }),
        measured: [false; Joint::COUNT],
        pose,
    }
}

struct Scene {
    app: App,
    skeleton: Skeleton,
    canonical: Entity,
    figure: Entity,
    nodes: Vec<RigNode>,
}

impl Scene {
    fn new() -> Scene {
        let mut app = common::app(MocapPlugin::new(), 60.0);
        app.update();
        // Never calibrated: the plugin's live solve leaves the poses set here alone.
        let actor = MocapActor::ten_sensor_suit(1.75);
        let skeleton = actor.skeleton.clone();
        let canonical = app.world_mut().spawn((actor, Transform::default())).id();
        let figure = app
            .world_mut()
            .spawn((MocapActor::ten_sensor_suit(1.75), Transform::default()))
            .id();
        let mut commands = app.world_mut().commands();
        let rig = spawn_canonical_rig(&mut commands, canonical, &skeleton);
        commands.entity(canonical).insert(rig);
        app.world_mut().flush();
        let nodes =
            common::spawn_gltf_nodes(app.world_mut(), figure, &common::rigged_figure_gltf());
        common::bind_rigged_figure(app.world_mut(), figure);
        app.update();
        Scene {
            app,
            skeleton,
            canonical,
            figure,
            nodes,
        }
    }

    fn show(&mut self, pose: Pose) {
        let body = solved(&self.skeleton, pose);
        for actor in [self.canonical, self.figure] {
            self.app
                .world_mut()
                .get_mut::<ActorPose>(actor)
                .unwrap()
                .solved = Some(body.clone());
        }
        self.app.update();
    }

    fn at(&self, e: Entity) -> Vec3 {
        self.app
            .world()
            .get::<GlobalTransform>(e)
            .unwrap()
            .translation()
    }

    fn canonical_joint(&mut self, joint: Joint) -> Entity {
        let mut q = self.app.world_mut().query::<(Entity, &MocapJoint)>();
        let canonical = self.canonical;
        q.iter(self.app.world())
            .find(|(_, m)| m.joint == joint && m.actor == canonical)
            .map(|(e, _)| e)
            .unwrap()
    }

    fn figure_node(&self, name: &str) -> Entity {
        self.nodes.iter().find(|n| n.name == name).unwrap().entity
    }

    /// The figure's leg joints (hips to toes, both sides).
    fn figure_legs(&self) -> Vec<Entity> {
        ["L", "R"]
            .iter()
            .flat_map(|s| (1..=5).map(move |k| format!("leg_joint_{s}_{k}")))
            .filter_map(|n| self.nodes.iter().find(|x| x.name == n).map(|x| x.entity))
            .collect()
    }

    fn figure_scale(&self) -> f32 {
        self.app
            .world()
            .get::<MocapRig>(self.figure)
            .unwrap()
            .root_scale
    }
}

#[test]
fn the_hips_move_by_the_root_offset_times_the_rigs_scale() {
    let mut scene = Scene::new();
    let rest = scene.skeleton.rest_pose();
    scene.show(rest);
    let c_hips = scene.canonical_joint(Joint::Hips);
    let f_hips = scene.figure_node("torso_joint_1");
    let c_toe = scene.canonical_joint(Joint::LeftToes);
    let f_toe = scene.figure_node("leg_joint_L_5");
    let (c0, f0, ct0, ft0) = (
        scene.at(c_hips),
        scene.at(f_hips),
        scene.at(c_toe),
        scene.at(f_toe),
    );
    // At the rest root, the canonical hips are at the rest root and the figure where it
    // was spawned.
    assert!(c0.distance(rest.root_position) < 1e-5, "{c0}");
    // The figure's scale is its leg length (thigh + shank) over the canonical one,
    // measured here on the spawned joints in the Bevy world.
    let leg = |scene: &Scene, joints: [Entity; 3]| {
        let [h, k, a] = joints.map(|e| scene.at(e));
        h.distance(k) + k.distance(a)
    };
    let mut figure_leg = 0.0;
    let mut canonical_leg = 0.0;
    for side in ["L", "R"] {
        let f = [1, 2, 3].map(|k| scene.figure_node(&format!("leg_joint_{side}_{k}")));
        figure_leg += leg(&scene, f) / 2.0;
    }
    for joints in [
        [Joint::LeftUpperLeg, Joint::LeftLowerLeg, Joint::LeftFoot],
        [Joint::RightUpperLeg, Joint::RightLowerLeg, Joint::RightFoot],
    ] {
        let c = joints.map(|j| scene.canonical_joint(j));
        canonical_leg += leg(&scene, c) / 2.0;
    }
    let expected_scale = figure_leg / canonical_leg;
    let scale = scene.figure_scale();
    assert!(
        (scale - expected_scale).abs() < 1e-4,
        "figure scale {scale}, measured {expected_scale}"
    );
    assert!((0.5..1.0).contains(&scale), "{scale}");

    let offset = Vec3::new(0.4, 0.0, -0.7);
    let mut moved = rest;
    moved.root_position += offset;
    scene.show(moved);
    let (c1, f1) = (scene.at(c_hips), scene.at(f_hips));
    assert!(
        (c1 - c0 - offset).length() < 1e-5,
        "canonical hips moved {}",
        c1 - c0
    );
    assert!(
        (f1 - f0 - offset * scale).length() < 1e-4,
        "figure hips moved {} (want {})",
        f1 - f0,
        offset * scale
    );
    // The whole body comes along: the toes move the same way, still on the floor.
    assert!((scene.at(c_toe) - ct0 - offset).length() < 1e-5);
    assert!((scene.at(f_toe) - ft0 - offset * scale).length() < 1e-4);
    println!(
        "RiggedFigure root scale {scale:.4}: hips moved {:.4} m for a {:.4} m root offset",
        (f1 - f0).length(),
        offset.length()
    );

    // A root that is not finite leaves the rigs where they are.
    let mut broken = moved;
    broken.root_position = Vec3::new(f32::NAN, 1.0, 0.0);
    scene.show(broken);
    assert!(scene.at(c_hips).distance(c1) < 1e-6);
    assert!(scene.at(f_hips).distance(f1) < 1e-6);
}

#[test]
fn in_a_crouch_on_the_floor_both_rigs_keep_their_feet_on_their_floor() {
    let mut scene = Scene::new();
    let rest = scene.skeleton.rest_pose();
    scene.show(rest);
    let legs = scene.figure_legs();
    let figure_floor = legs
        .iter()
        .map(|&e| scene.at(e).y)
        .fold(f32::INFINITY, f32::min);
    let f_hips = scene.figure_node("torso_joint_1");
    let f_hips0 = scene.at(f_hips);
    let c_hips = scene.canonical_joint(Joint::Hips);
    let c_toes = [
        scene.canonical_joint(Joint::LeftToes),
        scene.canonical_joint(Joint::RightToes),
    ];
    let f_toes = [
        scene.figure_node("leg_joint_L_5"),
        scene.figure_node("leg_joint_R_5"),
    ];
    let scale = scene.figure_scale();
    let mut worst = 0f32;
    for depth in [0.3f32, 0.6, 0.9, 1.2] {
        // Thighs forward by `depth`, knees bent twice as much, feet kept flat.
        let mut pose = rest;
        for (upper, lower, foot) in [
            (Joint::LeftUpperLeg, Joint::LeftLowerLeg, Joint::LeftFoot),
            (Joint::RightUpperLeg, Joint::RightLowerLeg, Joint::RightFoot),
        ] {
            pose.set_rotation(upper, Quat::from_rotation_x(-depth));
            pose.set_rotation(lower, Quat::from_rotation_x(2.0 * depth));
            pose.set_rotation(foot, Quat::from_rotation_x(-depth));
        }
        // The root goes down until the body's lowest point is on the floor.
        let world = scene.skeleton.forward_kinematics(&pose);
        let drop = lowest_point_height(&scene.skeleton, &world).unwrap();
        pose.root_position.y -= drop;
        scene.show(pose);
        let c_drop = rest.root_position.y - scene.at(c_hips).y;
        assert!(
            (c_drop - drop).abs() < 1e-4,
            "canonical hips dropped {c_drop}"
        );
        for &t in &c_toes {
            assert!(
                scene.at(t).y.abs() < 1e-4,
                "canonical toes at {}",
                scene.at(t)
            );
        }
        // The figure's hips go down by the drop times its scale; its feet stay on its
        // floor. (Scaled by hips heights instead of leg lengths, its toes would sink
        // 3.6 cm into it at the deepest crouch.)
        let f_drop = f_hips0.y - scene.at(f_hips).y;
        assert!(
            (f_drop - drop * scale).abs() < 1e-4,
            "figure hips dropped {f_drop}, want {}",
            drop * scale
        );
        let low = legs
            .iter()
            .map(|&e| scene.at(e).y)
            .fold(f32::INFINITY, f32::min);
        let toes = f_toes.map(|t| scene.at(t).y - figure_floor);
        println!(
            "crouch {depth}: canonical root down {drop:.3} m; figure hips down {f_drop:.3} m, \
             toes {:.4} / {:.4} m above its floor, lowest leg joint {:.4} m",
            toes[0],
            toes[1],
            low - figure_floor
        );
        for h in toes {
            worst = worst.max(h.abs());
            assert!(
                h.abs() < 0.03,
                "crouch {depth}: figure toes {h} m off its floor"
            );
        }
        assert!(
            low - figure_floor > -0.002,
            "crouch {depth}: a figure leg joint {} m below its floor",
            low - figure_floor
        );
    }
    println!("worst figure toe height in a crouch: {worst:.4} m");
}
