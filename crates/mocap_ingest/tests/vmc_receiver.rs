//! The VMC receiver under a flood of malformed, garbage and over-capacity datagrams: every
//! kind is counted as documented, nothing panics, the channel stays bounded (overflow
//! counted) and a good frame afterwards is read exactly. Datagrams are built here with
//! rosc's types (the test's own VMC messages, not the crate's encoder) and sent in small
//! batches, each waited for, so the kernel's socket buffer never decides a count.

use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Skeleton};
use mocap_ingest::vmc::{VmcErrorKind, VmcReceiver, VmcReceiverConfig, VmcStats};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

const CAPACITY: usize = 64;

fn bone(name: &str, v: [f32; 7]) -> OscPacket {
    let mut args = vec![OscType::String(name.into())];
    args.extend(v.into_iter().map(OscType::Float));
    OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Bone/Pos".into(),
        args,
    })
}

fn bundle(content: Vec<OscPacket>) -> Vec<u8> {
    rosc::encoder::encode(&OscPacket::Bundle(OscBundle {
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content,
    }))
    .unwrap()
}

/// A full good frame: the head turned `deg` about Unity's +Y.
fn good_frame(deg: f32) -> Vec<u8> {
    let (s, c) = (deg.to_radians() / 2.0).sin_cos();
    let mut content = vec![];
    for j in Joint::ALL {
        let q = if j == Joint::Head {
            [0.0, s, 0.0, c]
        } else {
            [0.0, 0.0, 0.0, 1.0]
        };
        content.push(bone(j.name(), [0.0, 0.1, 0.0, q[0], q[1], q[2], q[3]]));
    }
    bundle(content)
}

struct Rig {
    receiver: VmcReceiver,
    socket: UdpSocket,
    to: SocketAddr,
    sent: u64,
}

impl Rig {
    fn new() -> Rig {
        let receiver = VmcReceiver::start(VmcReceiverConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            queue_capacity: CAPACITY,
            ..VmcReceiverConfig::default()
        })
        .unwrap();
        let to = receiver.local_addr();
        Rig {
            receiver,
            socket: UdpSocket::bind("127.0.0.1:0").unwrap(),
            to,
            sent: 0,
        }
    }

    /// Sends `datagrams` in batches of 16, waiting for each batch to be read.
    fn send(&mut self, datagrams: impl IntoIterator<Item = Vec<u8>>) -> VmcStats {
        let mut batch = 0;
        for d in datagrams {
            self.socket.send_to(&d, self.to).unwrap();
            self.sent += 1;
            batch += 1;
            if batch == 16 {
                self.wait();
                batch = 0;
            }
        }
        self.wait()
    }

    fn wait(&self) -> VmcStats {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let s = self.receiver.stats();
            if s.datagrams >= self.sent {
                assert_eq!(s.datagrams, self.sent);
                return s;
            }
            assert!(Instant::now() < deadline, "receiver stalled at {s:?}");
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

#[test]
fn a_flood_is_counted_bounded_and_survived() {
    let mut rig = Rig::new();
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };

    // Not OSC at all (neither '/' nor '#' first): undecodable, every one.
    let garbage: Vec<Vec<u8>> = (0..2000)
        .map(|i| {
            let mut d: Vec<u8> = (0..1 + i % 300).map(|_| next() as u8).collect();
            d[0] = b'A' + (i % 26) as u8;
            d
        })
        .collect();
    let s = rig.send(garbage);
    assert_eq!(s.errors.get(VmcErrorKind::Undecodable), 2000);
    assert_eq!(s.frames, 0);
    // Empty datagrams too.
    let s = rig.send((0..100).map(|_| Vec::new()));
    assert_eq!(s.errors.get(VmcErrorKind::Undecodable), 2100);

    // Well-formed OSC, bad VMC: each message counted under its kind, no frame.
    let nan = bundle(vec![bone("Head", [f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])]);
    let zero = bundle(vec![bone("Head", [0.0; 7])]);
    let short = bundle(vec![OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Root/Pos".into(),
        args: vec![OscType::String("root".into()), OscType::Float(1.0)],
    })]);
    let typed = bundle(vec![OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Bone/Pos".into(),
        args: vec![OscType::Int(7); 8],
    })]);
    let finger = bundle(vec![bone(
        "LeftIndexProximal",
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    )]);
    let blend = bundle(vec![OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Blend/Val".into(),
        args: vec![OscType::String("A".into()), OscType::Float(1.0)],
    })]);
    let mut all = Vec::new();
    for _ in 0..300 {
        all.extend([
            nan.clone(),
            zero.clone(),
            short.clone(),
            typed.clone(),
            finger.clone(),
            blend.clone(),
        ]);
    }
    let s = rig.send(all);
    assert_eq!(s.errors.get(VmcErrorKind::NonFinite), 300);
    assert_eq!(s.errors.get(VmcErrorKind::BadRotation), 300);
    assert_eq!(s.errors.get(VmcErrorKind::BadArguments), 600);
    assert_eq!(s.ignored_bones, 300);
    assert_eq!(s.ignored_messages, 300);
    assert_eq!(s.frames, 0);

    // Good frames cut short and bit-flipped: never a panic; whatever decodes is counted.
    let good = good_frame(10.0);
    let mangled: Vec<Vec<u8>> = (0..6000)
        .map(|i| {
            let mut d = good.clone();
            if i % 2 == 0 {
                d.truncate(next() as usize % d.len());
            } else {
                for _ in 0..1 + i % 5 {
                    let at = next() as usize % d.len();
                    d[at] ^= 1 << (next() % 8);
                }
            }
            d
        })
        .collect();
    let errors_before = rig.receiver.stats().errors.total();
    let s = rig.send(mangled);
    // rosc reads a cut bundle up to its last whole element, and a flipped bit mostly
    // lands in a float: many still make frames. The rest is counted.
    assert!(s.frames > 0 && s.errors.total() > errors_before, "{s:?}");

    // More good frames than the channel holds, nobody draining: bounded, overflow counted.
    let before = rig.receiver.stats();
    let s = rig.send((0..CAPACITY * 3).map(|_| good_frame(10.0)));
    let made = s.frames - before.frames;
    assert_eq!(made, CAPACITY as u64 * 3);
    assert!(rig.receiver.receiver().len() <= CAPACITY);
    assert_eq!(
        s.queue_dropped,
        s.frames - rig.receiver.receiver().len() as u64,
        "every frame made is queued or counted as dropped"
    );

    // Still serving, exactly: drain, then one known frame.
    while rig.receiver.receiver().try_recv().is_ok() {}
    rig.send([good_frame(30.0)]);
    let frame = rig
        .receiver
        .receiver()
        .recv_timeout(Duration::from_secs(10))
        .unwrap();
    let body = Skeleton::humanoid(1.75).unwrap();
    let pose = frame.pose(&body);
    // Unity +30° about +Y is −30° about +Y here (mirrored X).
    let want = Quat::from_rotation_y(-30f32.to_radians());
    let got = body
        .forward_kinematics(&pose)
        .rotation(Joint::Head)
        .unwrap();
    assert!(
        mocap_core::frames::angle_between(got, want) < 1e-4,
        "{got:?}"
    );
    assert!(
        pose.root_position
            .abs_diff_eq(Vec3::new(0.0, 0.1, 0.0), 1e-6)
    );
    assert_eq!(rig.receiver.stats().bones_seen, Joint::COUNT);
}

#[test]
fn a_port_in_use_is_an_error_at_start() {
    let first = VmcReceiver::start(VmcReceiverConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..VmcReceiverConfig::default()
    })
    .unwrap();
    let again = VmcReceiver::start(VmcReceiverConfig {
        bind: first.local_addr(),
        ..VmcReceiverConfig::default()
    });
    let err = again.err().expect("the port is taken");
    assert!(err.to_string().contains("cannot listen for VMC"), "{err}");
}

/// One sender, two targets: each gets every frame, and the pose comes back.
#[test]
fn a_sender_reaches_every_target() {
    use mocap_ingest::vmc::{VmcSender, VmcStatus};
    let start = || {
        VmcReceiver::start(VmcReceiverConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            ..VmcReceiverConfig::default()
        })
        .unwrap()
    };
    let (a, b) = (start(), start());
    let mut sender = VmcSender::new(vec![a.local_addr(), b.local_addr()]).unwrap();
    let body = Skeleton::humanoid(1.6).unwrap();
    let mut pose = body.rest_pose();
    pose.root_position = Vec3::new(0.5, 0.9, -0.25);
    pose.set_rotation(Joint::LeftLowerArm, Quat::from_rotation_y(1.0));
    for k in 0..10 {
        sender
            .send_pose(&body, &pose, k as f64 / 60.0, VmcStatus::CALIBRATED)
            .unwrap();
    }
    assert_eq!(sender.sent(), 20);
    for r in [&a, &b] {
        let mut last = None;
        for _ in 0..10 {
            last = Some(r.receiver().recv_timeout(Duration::from_secs(10)).unwrap());
        }
        let frame = last.unwrap();
        assert_eq!(frame.sender_time, Some(f64::from((9.0f64 / 60.0) as f32)));
        let back = frame.pose(&body);
        assert!(back.root_position.abs_diff_eq(pose.root_position, 1e-6));
        let (w0, w1) = (
            body.forward_kinematics(&pose),
            body.forward_kinematics(&back),
        );
        for j in Joint::ALL {
            let e =
                mocap_core::frames::angle_between(w0.rotation(j).unwrap(), w1.rotation(j).unwrap());
            assert!(e < 1e-5, "{j}: {e}");
        }
        assert_eq!(r.stats().last_ok, Some((1, Some(3))));
    }
}
