//! VMC in and out of the plugin, against an independent OSC peer written here from the
//! OSC 1.0 specification (big-endian, 4-byte aligned strings, `#bundle` elements with
//! their sizes) and the VMC conventions (Unity humanoid bone names, local transforms,
//! Unity's left-handed axes = ours with X mirrored), not from `mocap_ingest::vmc` or
//! `rosc`. The Unity-axes forward kinematics are the CLI tests' (`vmc_peer`).
//!
//! Every exchange is synchronised on counters (datagrams received by the plugin's
//! receiver, datagrams sent by its sender) rather than on sleeps, and every socket is on
//! an ephemeral port.

mod common;
#[path = "../../mocap_cli/tests/vmc_peer/mod.rs"]
mod vmc_peer;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_mocap::vmc::{VmcInput, VmcOutput};
use bevy_transform::components::Transform;
use mocap_core::frames::angle_between;
use mocap_core::glam::{DVec3, Quat, Vec3};
use mocap_core::skeleton::{Joint, Pose, Skeleton};
use std::collections::HashMap;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

// ---- An OSC encoder and decoder of our own -------------------------------------------

fn osc_string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(s.as_bytes());
    out.push(0);
    while !out.len().is_multiple_of(4) {
        out.push(0);
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Arg {
    S(String),
    F(f32),
    I(i32),
}

fn osc_message(addr: &str, args: &[Arg]) -> Vec<u8> {
    let mut out = Vec::new();
    osc_string(&mut out, addr);
    let tags: String = std::iter::once(',')
        .chain(args.iter().map(|a| match a {
            Arg::S(_) => 's',
            Arg::F(_) => 'f',
            Arg::I(_) => 'i',
        }))
        .collect();
    osc_string(&mut out, &tags);
    for a in args {
        match a {
            Arg::S(s) => osc_string(&mut out, s),
            Arg::F(f) => out.extend_from_slice(&f.to_be_bytes()),
            Arg::I(i) => out.extend_from_slice(&i.to_be_bytes()),
        }
    }
    out
}

fn osc_bundle(elements: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::new();
    osc_string(&mut out, "#bundle");
    out.extend_from_slice(&1u64.to_be_bytes()); // "immediately"
    for e in elements {
        out.extend_from_slice(&(e.len() as i32).to_be_bytes());
        out.extend_from_slice(e);
    }
    out
}

fn read_string(b: &[u8], at: &mut usize) -> Option<String> {
    let end = *at + b.get(*at..)?.iter().position(|&c| c == 0)?;
    let s = String::from_utf8(b[*at..end].to_vec()).ok()?;
    *at = (end + 4) & !3;
    Some(s)
}

fn read_u32(b: &[u8], at: &mut usize) -> Option<u32> {
    let v = u32::from_be_bytes(b.get(*at..*at + 4)?.try_into().ok()?);
    *at += 4;
    Some(v)
}

/// Every message of a packet (bundles flattened).
fn osc_decode(b: &[u8], out: &mut Vec<(String, Vec<Arg>)>) -> Option<()> {
    if b.starts_with(b"#bundle\0") {
        let mut at = 16;
        while at < b.len() {
            let len = read_u32(b, &mut at)? as usize;
            osc_decode(b.get(at..at + len)?, out)?;
            at += len;
        }
        return Some(());
    }
    let mut at = 0;
    let addr = read_string(b, &mut at)?;
    let tags = read_string(b, &mut at)?;
    let mut args = Vec::new();
    for t in tags.strip_prefix(',')?.chars() {
        args.push(match t {
            's' => Arg::S(read_string(b, &mut at)?),
            'f' => Arg::F(f32::from_bits(read_u32(b, &mut at)?)),
            'i' => Arg::I(read_u32(b, &mut at)? as i32),
            _ => return None,
        });
    }
    out.push((addr, args));
    Some(())
}

/// Ours → Unity's axes (mirror X).
fn unity_pos(v: Vec3) -> [f32; 3] {
    [-v.x, v.y, v.z]
}
fn unity_rot(q: Quat) -> [f32; 4] {
    [q.x, -q.y, -q.z, q.w]
}

fn transform_args(name: &str, p: Vec3, q: Quat) -> Vec<Arg> {
    let (p, q) = (unity_pos(p), unity_rot(q));
    let mut a = vec![Arg::S(name.into())];
    a.extend(p.iter().chain(q.iter()).map(|&f| Arg::F(f)));
    a
}

/// One VMC frame: root, every bone of `skeleton` (Hips at the pose's root position, the
/// others at their rest offsets), local rotations.
fn performer(skeleton: &Skeleton, pose: &Pose, root: (Vec3, Quat), t: f32) -> Vec<u8> {
    let mut elements = vec![osc_message(
        "/VMC/Ext/Root/Pos",
        &transform_args("root", root.0, root.1),
    )];
    for bone in skeleton.bones() {
        let p = match skeleton.parent(bone.joint) {
            Some(_) => bone.offset,
            None => pose.root_position,
        };
        elements.push(osc_message(
            "/VMC/Ext/Bone/Pos",
            &transform_args(bone.joint.name(), p, pose.rotation(bone.joint)),
        ));
    }
    elements.push(osc_message("/VMC/Ext/OK", &[Arg::I(1)]));
    elements.push(osc_message("/VMC/Ext/T", &[Arg::F(t)]));
    osc_bundle(&elements)
}

fn clip_on(skeleton: &Skeleton) -> BvhPlayback {
    BvhPlayback::load(std::path::Path::new(common::CLIP), skeleton).expect("the repo's clip")
}

/// An actor with a canonical rig.
fn spawn_actor(app: &mut bevy_app::App, extra: impl Bundle) -> (Entity, Skeleton) {
    let actor = MocapActor::ten_sensor_suit(1.75);
    let skeleton = actor.skeleton.clone();
    let entity = app
        .world_mut()
        .spawn((actor, Transform::default(), extra))
        .id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
    commands.entity(entity).insert(rig);
    app.update();
    (entity, skeleton)
}

// ---- VMC in --------------------------------------------------------------------------

/// An independent sender replays the clip, with the root turned 30° and moved (as
/// VMC apps that put the avatar's position in `/VMC/Ext/Root/Pos` do): every bone of the
/// actor within 1° of what was sent, its hips where root and hips put them; after a
/// heading reset it faces +Z.
#[test]
fn vmc_in_drives_an_actor_within_one_degree() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.update();
    let (entity, skeleton) = spawn_actor(&mut app, VmcPerformer { port: 0 });
    let port = app
        .world()
        .get::<VmcInput>(entity)
        .expect("the receiver started")
        .local_addr()
        .port();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let clip = clip_on(&skeleton).clip;
    let root = (
        Vec3::new(0.5, 0.0, -1.25),
        Quat::from_rotation_y(30f32.to_radians()),
    );
    let mut worst = 0f32;
    let mut worst_hips = 0f32;
    let frames = 120;
    for k in 0..frames {
        let t = k as f64 / 30.0 % clip.duration();
        let pose = clip.sample(t);
        socket
            .send_to(
                &performer(&skeleton, &pose, root, t as f32),
                ("127.0.0.1", port),
            )
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        while app
            .world()
            .get::<VmcInput>(entity)
            .unwrap()
            .stats()
            .datagrams
            < k + 1
        {
            assert!(Instant::now() < deadline, "datagram {k} not received");
            std::thread::sleep(Duration::from_micros(300));
        }
        // The frame is on the channel once the datagram is counted, or just after.
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            app.update();
            let got = app
                .world()
                .get::<VmcInput>(entity)
                .unwrap()
                .latest()
                .copied();
            if got.is_some_and(|f| f.sender_time == Some(t as f32 as f64)) {
                break;
            }
            assert!(Instant::now() < deadline, "frame {k} not delivered");
            std::thread::sleep(Duration::from_micros(300));
        }
        let solved = app
            .world()
            .get::<ActorPose>(entity)
            .unwrap()
            .solved
            .clone()
            .expect("driven by VMC");
        let truth = skeleton.forward_kinematics(&pose);
        for bone in skeleton.bones() {
            let want = root.1 * truth.rotation(bone.joint).unwrap();
            worst = worst.max(angle_between(solved.world[bone.joint.index()], want).to_degrees());
        }
        let hips = root.0 + root.1 * pose.root_position;
        worst_hips = worst_hips.max(solved.pose.root_position.distance(hips));
    }
    println!(
        "VMC in: worst bone error {worst:.4}°, hips {:.3} mm",
        worst_hips * 1e3
    );
    assert!(worst < 1.0, "worst bone {worst}°");
    assert!(worst_hips < 1e-3, "hips off by {worst_hips} m");
    // Our encoder wrote valid VMC: the receiver dropped nothing.
    let stats = app.world().get::<VmcInput>(entity).unwrap().stats();
    assert_eq!(stats.errors.total(), 0);

    // Heading reset: the performer faced 30° (plus the clip's own heading); now +Z.
    app.world_mut()
        .write_message(ResetVmcHeading { actor: entity });
    app.update();
    let solved = app
        .world()
        .get::<ActorPose>(entity)
        .unwrap()
        .solved
        .clone()
        .unwrap();
    let f = solved.world[Joint::Hips.index()] * Vec3::Z;
    let heading = f.x.atan2(f.z).to_degrees();
    assert!(heading.abs() < 0.01, "heading after reset {heading}°");
}

/// Sends frame `k` of the clip (30 Hz, sender time `k / 30`) and updates the app until
/// the performer's receiver has it.
fn send_clip_frame(
    app: &mut bevy_app::App,
    entity: Entity,
    socket: &UdpSocket,
    skeleton: &Skeleton,
    clip: &mocap_core::skeleton::PoseClip,
    root: (Vec3, Quat),
    k: u64,
) {
    let port = app
        .world()
        .get::<VmcInput>(entity)
        .unwrap()
        .local_addr()
        .port();
    let t = k as f64 / 30.0;
    let before = app
        .world()
        .get::<VmcInput>(entity)
        .unwrap()
        .stats()
        .datagrams;
    socket
        .send_to(
            &performer(skeleton, &clip.sample(t), root, t as f32),
            ("127.0.0.1", port),
        )
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while app
        .world()
        .get::<VmcInput>(entity)
        .unwrap()
        .stats()
        .datagrams
        <= before
    {
        assert!(Instant::now() < deadline, "datagram {k} not received");
        std::thread::sleep(Duration::from_micros(300));
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        app.update();
        let got = app
            .world()
            .get::<VmcInput>(entity)
            .unwrap()
            .latest()
            .copied();
        if got.is_some_and(|f| f.sender_time == Some(t as f32 as f64)) {
            break;
        }
        assert!(Instant::now() < deadline, "frame {k} not delivered");
        std::thread::sleep(Duration::from_micros(300));
    }
}

/// `StartRecording` on a `VmcPerformer` actor (no calibration): the take read back with
/// `Bvh::parse` is what the sender sent, root turn included (heading correction off):
/// every bone's direction within 0.1° of the sent clip's, frame by frame.
#[test]
fn a_vmc_performer_is_recorded_as_sent() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    common::log_recording_outcomes(&mut app);
    app.update();
    let (entity, skeleton) = spawn_actor(&mut app, VmcPerformer { port: 0 });
    let dir = std::env::temp_dir().join(format!("bevy-mocap-vmc-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("vmc.bvh");
    let start = StartRecording {
        actor: entity,
        path: path.clone(),
        fps: 30.0,
        raw: None,
        rig_bvh: None,
        overwrite: true,
    };
    // Before any frame: refused with a reason.
    app.world_mut().write_message(start.clone());
    app.update();
    assert_eq!(
        app.world().resource::<common::RecordingLog>().0,
        ["failed no VMC frame has arrived for this actor"]
    );
    app.world_mut()
        .resource_mut::<common::RecordingLog>()
        .0
        .clear();

    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let clip = clip_on(&skeleton).clip;
    let (first, last) = (9u64, 99u64);
    assert!(clip.duration() > last as f64 / 30.0);
    let root = (Vec3::ZERO, Quat::from_rotation_y(30f32.to_radians()));
    for k in 0..=first {
        send_clip_frame(&mut app, entity, &socket, &skeleton, &clip, root, k);
    }
    // Frame 0 of the take is the newest frame: clip frame `first`.
    app.world_mut().write_message(start);
    app.update();
    for k in first + 1..=last {
        send_clip_frame(&mut app, entity, &socket, &skeleton, &clip, root, k);
    }
    app.world_mut()
        .write_message(StopRecording { actor: entity });
    let deadline = Instant::now() + Duration::from_secs(30);
    while !app
        .world()
        .resource::<common::RecordingLog>()
        .0
        .iter()
        .any(|l| l.starts_with("finished") || l.starts_with("failed"))
    {
        assert!(Instant::now() < deadline, "the take was not finished");
        std::thread::sleep(Duration::from_millis(10));
        app.update();
    }
    let log = app.world().resource::<common::RecordingLog>().0.clone();
    assert!(log[0].starts_with("finished"), "{log:?}");

    let bvh = mocap_core::bvh::Bvh::parse(std::fs::read(&path).unwrap()).unwrap();
    assert!((bvh.frame_time() - 1.0 / 30.0).abs() < 1e-9);
    let poses = mocap_core::solve::canonical_poses(&bvh, &skeleton);
    let expected = (last - first + 1) as usize;
    assert!(
        poses.len() + 1 >= expected && poses.len() <= expected,
        "{} frames for {expected} sent",
        poses.len()
    );
    let mut worst = 0f64;
    for (i, pose) in poses.iter().enumerate() {
        let taken = skeleton.forward_kinematics(pose);
        let sent = skeleton.forward_kinematics(&clip.sample((first + i as u64) as f64 / 30.0));
        for bone in skeleton.bones() {
            let Some(parent) = skeleton.parent(bone.joint) else {
                continue;
            };
            let dir = |w: &mocap_core::skeleton::WorldPose| {
                (w.position(bone.joint).unwrap() - w.position(parent).unwrap()).as_dvec3()
            };
            let want = (root.1
                * (sent.position(bone.joint).unwrap() - sent.position(parent).unwrap()))
            .as_dvec3();
            worst = worst.max(vmc_peer::angle_deg(dir(&taken), want));
        }
    }
    println!(
        "VMC take: {} frames at 30 fps, worst bone direction {worst:.4}°",
        poses.len()
    );
    assert!(worst < 0.1, "worst bone direction {worst}°");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A port in use: the failure is reported on the entity, nothing panics, no receiver.
#[test]
fn vmc_in_on_a_busy_port_reports_it() {
    let busy = UdpSocket::bind("0.0.0.0:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.update();
    #[derive(Resource, Default)]
    struct Failures(Vec<String>);
    app.init_resource::<Failures>();
    app.add_observer(|f: On<VmcFailed>, mut failures: ResMut<Failures>| {
        failures.0.push(f.error.to_string())
    });
    let (entity, _) = spawn_actor(&mut app, VmcPerformer { port });
    app.update();
    assert!(app.world().get::<VmcInput>(entity).is_none());
    let failures = &app.world().resource::<Failures>().0;
    assert_eq!(failures.len(), 1, "{failures:?}");
    assert!(failures[0].contains(&port.to_string()), "{}", failures[0]);
    let out = VmcOut {
        targets: vec!["no-port".into()],
        rate_hz: 60.0,
    };
    app.world_mut().entity_mut(entity).insert(out);
    app.update();
    assert!(app.world().get::<VmcOutput>(entity).is_none());
    assert_eq!(app.world().resource::<Failures>().0.len(), 2);
}

// ---- VMC out -------------------------------------------------------------------------

/// An actor playing the clip, sent at 30 Hz from a 60 fps app: one datagram every other
/// frame; decoded here and rebuilt in Unity's axes, limb directions and hips match the
/// actor's pose of that frame.
#[test]
fn vmc_out_sends_the_actor_as_an_independent_decoder_sees_it() {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let target = format!("127.0.0.1:{}", peer.local_addr().unwrap().port());
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.update();
    let (entity, skeleton) = spawn_actor(
        &mut app,
        VmcOut {
            targets: vec![target],
            rate_hz: 30.0,
        },
    );
    let playback = clip_on(&skeleton);
    app.world_mut().entity_mut(entity).insert(playback);
    let limbs = [
        (Joint::LeftUpperArm, Joint::LeftLowerArm),
        (Joint::LeftLowerArm, Joint::LeftHand),
        (Joint::RightUpperArm, Joint::RightLowerArm),
        (Joint::RightLowerArm, Joint::RightHand),
        (Joint::LeftUpperLeg, Joint::LeftLowerLeg),
        (Joint::LeftLowerLeg, Joint::LeftFoot),
        (Joint::RightUpperLeg, Joint::RightLowerLeg),
        (Joint::RightLowerLeg, Joint::RightFoot),
        (Joint::Neck, Joint::Head),
    ];
    let mut buf = vec![0u8; 65536];
    let (mut received, mut worst, mut worst_hips) = (0u64, 0f64, 0f64);
    let mut last_sent = app.world().get::<VmcOutput>(entity).unwrap().counts().0;
    // Before the playback, the actor had no pose: status only, "calibrating".
    for _ in 0..last_sent {
        let n = peer.recv(&mut buf).expect("the status datagram arrives");
        let mut messages = Vec::new();
        osc_decode(&buf[..n], &mut messages).expect("valid OSC");
        let addrs: Vec<&str> = messages.iter().map(|m| m.0.as_str()).collect();
        assert_eq!(addrs, ["/VMC/Ext/OK", "/VMC/Ext/T"]);
        assert_eq!(messages[0].1[..2], [Arg::I(1), Arg::I(2)]);
    }
    let frames = 120;
    for _ in 0..frames {
        app.update();
        let sent = app.world().get::<VmcOutput>(entity).unwrap().counts().0;
        assert!(sent <= last_sent + 1, "one datagram per frame at most");
        if sent == last_sent {
            continue;
        }
        last_sent = sent;
        let n = peer.recv(&mut buf).expect("the frame's datagram arrives");
        received += 1;
        let mut messages = Vec::new();
        osc_decode(&buf[..n], &mut messages).expect("valid OSC");
        let seven = |a: &[Arg]| -> Option<(String, [f64; 7])> {
            let Arg::S(name) = a.first()? else {
                return None;
            };
            let mut v = [0f64; 7];
            for (i, x) in a.get(1..8)?.iter().enumerate() {
                let Arg::F(f) = x else { return None };
                v[i] = f64::from(*f);
            }
            Some((name.clone(), v))
        };
        let mut bones = HashMap::new();
        let mut root = None;
        let mut ok = None;
        for (addr, args) in &messages {
            match addr.as_str() {
                "/VMC/Ext/Bone/Pos" => {
                    let (n, v) = seven(args).expect("bone args");
                    bones.insert(n, v);
                }
                "/VMC/Ext/Root/Pos" => root = seven(args).map(|x| x.1),
                "/VMC/Ext/OK" => ok = Some(args.clone()),
                _ => {}
            }
        }
        assert_eq!(ok.as_ref().and_then(|a| a.first()), Some(&Arg::I(1)));
        assert_eq!(bones.len(), skeleton.bones().len(), "every bone sent");
        let world = vmc_peer::unity_fk(&bones, root);
        let solved = app
            .world()
            .get::<ActorPose>(entity)
            .unwrap()
            .solved
            .clone()
            .expect("playing");
        let ours = skeleton.forward_kinematics(&solved.pose);
        let pos = |j: Joint| ours.position(j).unwrap().as_dvec3();
        for (a, b) in limbs {
            let sent = vmc_peer::from_unity(world[b.name()] - world[a.name()]);
            worst = worst.max(vmc_peer::angle_deg(sent, pos(b) - pos(a)));
        }
        let hips: DVec3 = vmc_peer::from_unity(world["Hips"]);
        worst_hips = worst_hips.max(hips.distance(pos(Joint::Hips)));
    }
    println!(
        "VMC out: {received} datagrams in {frames} frames, worst limb {worst:.4}°, hips {:.3} mm",
        worst_hips * 1e3
    );
    assert!(
        (received as i64 - frames / 2).abs() <= 1,
        "{received} at 30 Hz"
    );
    assert!(worst < 0.05, "worst limb {worst}°");
    assert!(worst_hips < 1e-3, "hips {worst_hips} m");
}
