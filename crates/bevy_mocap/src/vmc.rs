//! VMC (OSC over UDP, see `mocap_ingest::vmc`) in and out of the plugin.
//!
//! **In: [`VmcPerformer`]**, a bone-level source. Put it on an actor entity (a
//! [`MocapActor`], for its skeleton, and usually a rig) and the actor follows the
//! performer a VMC app sends to `port`: every frame, in [`crate::MocapSystems::Solve`]
//! after the sensor solve (and before a [`crate::playback::BvhPlayback`], which still
//! wins), the newest received [`VmcFrame`] becomes the actor's [`ActorPose`]. No sensors
//! and no calibration are involved: the sender's bones are already solved. Frames:
//! `mocap_ingest::vmc` converts Unity's left-handed axes to ours (a mirror of X; a Unity
//! humanoid faces +Z like our actors) and composes the sender's local rotations over the
//! full humanoid hierarchy, so each of the actor's bones gets the sender's world rotation
//! (`bone_to_world`, actor space, Y up) and `Hips` the sender's hips position with
//! `/VMC/Ext/Root/Pos` applied on top; the rig's root moves with it. Bones the sender
//! never sent keep the T-pose relative to their parent and are marked not measured. A
//! [`ResetVmcHeading`] message turns the performer about the vertical so that it faces
//! +Z from then on ([`VmcFrame::turned`]). `ActorPose::time` is seconds since the
//! receiver started, on the host's clock (arrival time of the frame).
//!
//! The port is bound when the component is added (0: any free port, see
//! [`VmcInput::local_addr`]; replacing the component in place keeps the receiver); a port
//! in use is logged with `error!` and triggers [`VmcFailed`] on the entity, never a panic.
//!
//! **Recording**: [`crate::recording::StartRecording`] records such an actor like any
//! other. Its take is what the sender sent (with the heading reset, if any, as the actor
//! shows it): each joint is a stand-in sensor reading its world rotation with an identity
//! calibration and heading correction off (`mocap_ingest::vmc::stand_in_readings`, the
//! same mapping as `mocap record --vmc`), every received frame pushed at its time on the
//! sender's clock (`/VMC/Ext/T`, or arrival when it sends none:
//! `mocap_ingest::vmc::Timeline`), frame 0 at the newest frame when recording starts. The
//! hips' position is not taken from the sender: the recorder makes poses from
//! orientations and places the hips by its root motion (from the feet).
//!
//! **Out: [`VmcOut`]**: put it on an actor and its solved pose ([`ActorPose::solved`],
//! whatever drives it: sensors, playback, VMC in) is sent as a VMC performer to every
//! target at `rate_hz` (at most once per app frame), with `mocap_ingest::vmc::VmcSender`:
//! one bundle per frame with `/VMC/Ext/Root/Pos`, a `/VMC/Ext/Bone/Pos` per bone of the
//! actor's skeleton, `/VMC/Ext/OK` (calibrated, tracking) and `/VMC/Ext/T` (the pose's
//! time). Before the actor has a pose only `/VMC/Ext/OK` (calibrating) and `/VMC/Ext/T`
//! are sent, so receivers know the performer is there. Targets are checked when the
//! component is added; a bad one is logged and triggers [`VmcFailed`].

use crate::actor::{ActorPose, MocapActor};
use bevy_ecs::prelude::*;
use bevy_log::{error, info};
use bevy_time::Time;
use mocap_core::glam::Quat;
use mocap_core::skeleton::Joint;
use mocap_core::solve::SolvedBody;
use mocap_ingest::vmc::{
    Timeline, VmcFrame, VmcReceiver, VmcReceiverConfig, VmcSender, VmcStats, VmcStatus,
    parse_target,
};
use std::net::SocketAddr;
use std::time::Instant;

/// Drives the actor it is on from a VMC performer received on UDP `port`.
#[derive(Component, Clone, Debug, PartialEq, Eq)]
pub struct VmcPerformer {
    /// UDP port to listen on, every IPv4 interface (VMC marionettes default to 39539;
    /// 0 for any free port).
    pub port: u16,
}

impl Default for VmcPerformer {
    fn default() -> Self {
        VmcPerformer {
            port: mocap_ingest::vmc::DEFAULT_PORT,
        }
    }
}

/// The running receiver of a [`VmcPerformer`] (inserted when its port is bound).
#[derive(Component)]
pub struct VmcInput {
    receiver: VmcReceiver,
    started: Instant,
    latest: Option<VmcFrame>,
    yaw: f32,
    /// Frames on one monotonic clock (the sender's `/VMC/Ext/T`, else arrival), seconds
    /// since `started`: the clock of recordings of this actor.
    timeline: Timeline,
    /// This app frame's frames, timed and with the heading reset applied (for the
    /// recorder; late datagrams left out).
    received: Vec<(f64, VmcFrame)>,
    /// The newest of them so far.
    newest: Option<(f64, VmcFrame)>,
}

impl VmcInput {
    /// Where the receiver listens (the actual port when 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.receiver.local_addr()
    }

    /// What the receiver has seen (datagrams, bones, errors by kind).
    pub fn stats(&self) -> VmcStats {
        self.receiver.stats()
    }

    /// The newest frame received, in our axes, before the heading reset.
    pub fn latest(&self) -> Option<&VmcFrame> {
        self.latest.as_ref()
    }

    /// The frames received this app frame, on the recording clock, as the actor shows
    /// them (heading reset applied), oldest first.
    pub(crate) fn received(&self) -> &[(f64, VmcFrame)] {
        &self.received
    }

    /// The newest frame on the recording clock (what a take starts with).
    pub(crate) fn newest(&self) -> Option<&(f64, VmcFrame)> {
        self.newest.as_ref()
    }
}

/// Sends the actor it is on as a VMC performer.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct VmcOut {
    /// `host:port` targets (a port alone is not enough: `127.0.0.1:39539`).
    pub targets: Vec<String>,
    /// Frames per second sent (at most one per app frame).
    pub rate_hz: f64,
}

impl Default for VmcOut {
    /// `127.0.0.1:39539` at 60 Hz.
    fn default() -> Self {
        VmcOut {
            targets: vec![format!("127.0.0.1:{}", mocap_ingest::vmc::DEFAULT_PORT)],
            rate_hz: 60.0,
        }
    }
}

/// The running sender of a [`VmcOut`].
#[derive(Component)]
pub struct VmcOutput {
    sender: VmcSender,
    next: f64,
}

impl VmcOutput {
    /// Where it sends.
    pub fn targets(&self) -> &[SocketAddr] {
        self.sender.targets()
    }

    /// Datagrams sent (one per target per frame) and sends that failed.
    pub fn counts(&self) -> (u64, u64) {
        (self.sender.sent(), self.sender.failed())
    }
}

/// Triggered on an entity (and written as a message) whose [`VmcPerformer`] or
/// [`VmcOut`] could not start.
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct VmcFailed {
    /// The entity.
    pub entity: Entity,
    /// What went wrong.
    pub error: VmcStartError,
}

/// Why VMC in or out did not start.
#[derive(Clone, Debug, thiserror::Error)]
pub enum VmcStartError {
    /// The receiving port could not be bound.
    #[error("VMC in on port {port}: {error}")]
    In {
        /// The UDP port asked for.
        port: u16,
        /// What the socket said.
        error: std::sync::Arc<mocap_ingest::vmc::VmcError>,
    },
    /// A target is not `HOST:PORT` or the sending socket could not be opened.
    #[error("VMC out not started: {0}")]
    Out(std::sync::Arc<mocap_ingest::vmc::VmcError>),
    /// The send rate is not a positive number of frames per second.
    #[error("VMC out not started: rate {0} Hz")]
    Rate(f64),
}

/// Makes a [`VmcPerformer`] actor face +Z from now on: the performer's current heading
/// (its hips' forward about the vertical) becomes forward.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct ResetVmcHeading {
    /// The actor.
    pub actor: Entity,
}

/// Observer: binds the port of a new [`VmcPerformer`]. (Only when added: replacing the
/// component in place keeps the running receiver; to listen elsewhere remove the
/// component, let the frame end, and add it again, so the old socket is closed first.)
pub(crate) fn start_performer(
    insert: On<Add, VmcPerformer>,
    performers: Query<&VmcPerformer>,
    mut commands: Commands,
) {
    let entity = insert.entity;
    let Ok(performer) = performers.get(entity) else {
        return;
    };
    match VmcReceiver::start(VmcReceiverConfig::on_port(performer.port)) {
        Ok(receiver) => {
            info!(
                "mocap: actor {entity} follows the VMC performer sent to UDP {}",
                receiver.local_addr()
            );
            let started = Instant::now();
            commands.entity(entity).insert(VmcInput {
                receiver,
                started,
                latest: None,
                yaw: 0.0,
                timeline: Timeline::new(started),
                received: Vec::new(),
                newest: None,
            });
        }
        Err(e) => {
            let error = VmcStartError::In {
                port: performer.port,
                error: e.into(),
            };
            error!("mocap: {error}");
            commands.entity(entity).remove::<VmcInput>();
            crate::announce(&mut commands, VmcFailed { entity, error });
        }
    }
}

/// Observer: stops the receiver when the performer component goes.
pub(crate) fn stop_performer(remove: On<Remove, VmcPerformer>, mut commands: Commands) {
    if let Ok(mut e) = commands.get_entity(remove.entity) {
        e.try_remove::<VmcInput>();
    }
}

/// Observer: opens the sender of a new (or replaced) [`VmcOut`].
pub(crate) fn start_output(
    insert: On<Insert, VmcOut>,
    outs: Query<&VmcOut>,
    mut commands: Commands,
) {
    let entity = insert.entity;
    let Ok(out) = outs.get(entity) else {
        return;
    };
    let sender = out
        .targets
        .iter()
        .map(|t| parse_target(t))
        .collect::<Result<Vec<_>, _>>()
        .and_then(VmcSender::new);
    let rate_ok = out.rate_hz.is_finite() && out.rate_hz > 0.0;
    match sender {
        Ok(sender) if rate_ok => {
            info!(
                "mocap: sending actor {entity} over VMC to {} at {} Hz",
                out.targets.join(", "),
                out.rate_hz
            );
            commands
                .entity(entity)
                .insert(VmcOutput { sender, next: 0.0 });
        }
        Ok(_) => fail_output(&mut commands, entity, VmcStartError::Rate(out.rate_hz)),
        Err(e) => fail_output(&mut commands, entity, VmcStartError::Out(e.into())),
    }
}

fn fail_output(commands: &mut Commands, entity: Entity, error: VmcStartError) {
    error!("mocap: {error}");
    commands.entity(entity).remove::<VmcOutput>();
    crate::announce(commands, VmcFailed { entity, error });
}

/// Observer: closes the sender when the component goes.
pub(crate) fn stop_output(remove: On<Remove, VmcOut>, mut commands: Commands) {
    if let Ok(mut e) = commands.get_entity(remove.entity) {
        e.try_remove::<VmcOutput>();
    }
}

/// `PostUpdate` ([`crate::MocapSystems::Solve`], after the sensor solve): the newest
/// received frame of each performer becomes its actor's pose.
pub(crate) fn drive_performers(
    mut resets: MessageReader<ResetVmcHeading>,
    mut actors: Query<(Entity, &MocapActor, &mut ActorPose, &mut VmcInput)>,
) {
    let resets: Vec<Entity> = resets.read().map(|r| r.actor).collect();
    for (entity, actor, mut pose, mut input) in &mut actors {
        let input = &mut *input;
        let mut fresh = false;
        input.received.clear();
        for frame in input.receiver.receiver().try_iter() {
            input.latest = Some(frame);
            fresh = true;
            if let Some(t) = input.timeline.time(frame.host_time, frame.sender_time) {
                let shown = if input.yaw != 0.0 {
                    frame.turned(input.yaw)
                } else {
                    frame
                };
                input.received.push((t, shown));
                input.newest = Some((t, shown));
            }
        }
        let Some(frame) = input.latest else { continue };
        if resets.contains(&entity) {
            input.yaw = -frame.heading();
            fresh = true;
        }
        if !fresh {
            continue;
        }
        let frame = if input.yaw != 0.0 {
            frame.turned(input.yaw)
        } else {
            frame
        };
        let local = frame.pose(&actor.skeleton);
        let world = actor.skeleton.forward_kinematics(&local);
        let rotations: [Quat; Joint::COUNT] = core::array::from_fn(|i| {
            Joint::from_index(i)
                .and_then(|j| world.rotation(j))
                .unwrap_or(Quat::IDENTITY)
        });
        let measured: [bool; Joint::COUNT] = core::array::from_fn(|i| {
            Joint::from_index(i).is_some_and(|j| frame.has(j) && actor.skeleton.contains(j))
        });
        pose.solved = Some(SolvedBody {
            world: rotations,
            measured,
            pose: local,
        });
        pose.time = frame
            .host_time
            .saturating_duration_since(input.started)
            .as_secs_f64();
    }
}

/// `PostUpdate`, after [`crate::MocapSystems::Solve`]: sends each [`VmcOut`] actor's pose
/// when its next frame is due.
pub(crate) fn send_outputs(
    time: Res<Time>,
    mut actors: Query<(&MocapActor, &ActorPose, &VmcOut, &mut VmcOutput)>,
) {
    let now = time.elapsed_secs_f64();
    for (actor, pose, out, mut output) in &mut actors {
        // Half a millisecond of slack: a 60 Hz output on a 60 fps app sends every frame.
        if now + 5e-4 < output.next {
            continue;
        }
        let period = 1.0 / out.rate_hz;
        let next = output.next + period;
        output.next = if next < now { now + period } else { next };
        // Send failures are counted by the sender (a target that is not up yet refuses
        // datagrams on some systems); encoding cannot fail for finite poses.
        let result = match &pose.solved {
            Some(solved) => output.sender.send_pose(
                &actor.skeleton,
                &solved.pose,
                pose.time,
                VmcStatus::CALIBRATED,
            ),
            None => output.sender.send_status(pose.time, VmcStatus::CALIBRATING),
        };
        if let Err(e) = result {
            error!("mocap: VMC out: {e}");
        }
    }
}
