//! VMC in: the decoder ([`VmcDecoder`], no I/O) and the receiver thread around it
//! ([`VmcReceiver`]).
//!
//! One UDP socket, bound before [`VmcReceiver::start`] returns (a port in use is an error
//! the caller sees at once), a blocking receive with a short timeout, the decoder behind a
//! mutex (so [`VmcReceiver::stats`] can snapshot it). Each datagram is decoded whole by
//! `rosc`; its messages update the performer's state; a datagram that changed a bone or
//! the root is delivered as a [`VmcFrame`] on a bounded channel (when it is full the frame
//! is dropped and counted). State is fixed-size, so a flood of garbage costs CPU, not
//! memory. A panic while handling a datagram (a bug: decoding never panics on input) is
//! caught and the loop goes on.

use super::error::{VmcError, VmcErrorCounts, VmcErrorKind};
use super::frame::{BoneTransform, VmcFrame};
use super::message::{ParsedMessage, parse_message};
use crate::udp::{self, BindFailure, Worker};
use crossbeam_channel::{Receiver, Sender, TrySendError};
use mocap_core::skeleton::Joint;
use rosc::OscPacket;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The largest UDP payload (IPv4): every datagram fits the receive buffer.
const RECV_BUFFER: usize = 65_536;
/// The receiver thread's stack: rosc decodes nested bundles recursively, and a 64 KiB
/// datagram can nest about 3 000 deep.
const THREAD_STACK: usize = 16 << 20;

/// How a [`VmcReceiver`] listens.
#[derive(Clone, Debug)]
pub struct VmcReceiverConfig {
    /// Address to bind; default `0.0.0.0:39539`.
    pub bind: SocketAddr,
    /// Frames the channel holds before new ones are dropped (and counted). Default 1024.
    pub queue_capacity: usize,
    /// How long a receive blocks before the thread checks whether to stop. Default 100 ms.
    pub read_timeout: Duration,
}

impl VmcReceiverConfig {
    /// Listen on `port` on every IPv4 interface.
    pub fn on_port(port: u16) -> Self {
        VmcReceiverConfig {
            bind: SocketAddr::from((Ipv4Addr::UNSPECIFIED, port)),
            queue_capacity: 1024,
            read_timeout: Duration::from_millis(100),
        }
    }
}

impl Default for VmcReceiverConfig {
    fn default() -> Self {
        VmcReceiverConfig::on_port(super::DEFAULT_PORT)
    }
}

/// What a receiver has seen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VmcStats {
    /// Datagrams received.
    pub datagrams: u64,
    /// Frames made (datagrams that changed a bone or the root).
    pub frames: u64,
    /// Accepted `/VMC/Ext/Bone/Pos` messages of bones we model.
    pub bone_messages: u64,
    /// Accepted `/VMC/Ext/Root/Pos` messages.
    pub root_messages: u64,
    /// Well-formed `/VMC/Ext/Bone/Pos` messages of bones we do not model (fingers, eyes…).
    pub ignored_bones: u64,
    /// Messages of other addresses (blend shapes, cameras, devices…).
    pub ignored_messages: u64,
    /// Frames dropped because the channel was full.
    pub queue_dropped: u64,
    /// Dropped datagrams and messages by kind.
    pub errors: VmcErrorCounts,
    /// The newest `/VMC/Ext/OK`: loaded, calibration state.
    pub last_ok: Option<(i32, Option<i32>)>,
    /// Who sent the newest datagram.
    pub last_sender: Option<SocketAddr>,
    /// How many of our joints the sender has sent so far.
    pub bones_seen: usize,
}

/// The performer's state and the counters, fed datagram by datagram (no I/O).
#[derive(Clone, Debug)]
pub struct VmcDecoder {
    root: BoneTransform,
    bones: [Option<BoneTransform>; Joint::COUNT],
    stats: VmcStats,
}

impl Default for VmcDecoder {
    fn default() -> Self {
        VmcDecoder::new()
    }
}

impl VmcDecoder {
    /// No bones yet, root at identity.
    pub fn new() -> Self {
        VmcDecoder {
            root: BoneTransform::IDENTITY,
            bones: [None; Joint::COUNT],
            stats: VmcStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> &VmcStats {
        &self.stats
    }

    /// Reads one datagram received at `now` from `from`; the new state if it changed a
    /// bone or the root.
    pub fn datagram(&mut self, bytes: &[u8], from: SocketAddr, now: Instant) -> Option<VmcFrame> {
        self.stats.datagrams = self.stats.datagrams.saturating_add(1);
        self.stats.last_sender = Some(from);
        let packet = match rosc::decoder::decode_udp(bytes) {
            Ok((_, packet)) => packet,
            Err(_) => {
                self.stats.errors.add(VmcErrorKind::Undecodable);
                return None;
            }
        };
        let mut changed = false;
        let mut sender_time = None;
        // Depth-first over nested bundles without recursion.
        let mut todo = vec![packet];
        while let Some(p) = todo.pop() {
            match p {
                OscPacket::Bundle(b) => todo.extend(b.content.into_iter().rev()),
                OscPacket::Message(m) => match parse_message(&m) {
                    Err(kind) => self.stats.errors.add(kind),
                    Ok(ParsedMessage::Root(t)) => {
                        self.root = t;
                        self.stats.root_messages += 1;
                        changed = true;
                    }
                    Ok(ParsedMessage::Bone(joint, t)) => {
                        if self.bones[joint.index()].replace(t).is_none() {
                            self.stats.bones_seen += 1;
                        }
                        self.stats.bone_messages += 1;
                        changed = true;
                    }
                    Ok(ParsedMessage::IgnoredBone) => self.stats.ignored_bones += 1,
                    Ok(ParsedMessage::Ok {
                        loaded,
                        calibration_state,
                    }) => self.stats.last_ok = Some((loaded, calibration_state)),
                    Ok(ParsedMessage::Time(t)) => sender_time = Some(t),
                    Ok(ParsedMessage::Other) => self.stats.ignored_messages += 1,
                },
            }
        }
        if !changed {
            return None;
        }
        self.stats.frames += 1;
        Some(VmcFrame {
            host_time: now,
            sender_time,
            from,
            root: self.root,
            bones: self.bones,
        })
    }
}

/// A running VMC receiver. Dropping it stops the thread and closes the socket.
pub struct VmcReceiver {
    decoder: Arc<Mutex<VmcDecoder>>,
    rx: Receiver<VmcFrame>,
    local_addr: SocketAddr,
    _worker: Worker,
}

fn lock(d: &Mutex<VmcDecoder>) -> MutexGuard<'_, VmcDecoder> {
    d.lock().unwrap_or_else(|p| p.into_inner())
}

impl VmcReceiver {
    /// Binds `config.bind` and starts the thread.
    pub fn start(config: VmcReceiverConfig) -> Result<VmcReceiver, VmcError> {
        let addr = config.bind;
        let start = |source| VmcError::Start { addr, source };
        let (socket, local_addr) = udp::bind(addr, config.read_timeout).map_err(|e| match e {
            BindFailure::Bind(source) => VmcError::Bind { addr, source },
            BindFailure::Setup(source) => start(source),
        })?;
        let (tx, rx) = crossbeam_channel::bounded(config.queue_capacity.max(1));
        let decoder = Arc::new(Mutex::new(VmcDecoder::new()));
        let worker = {
            let decoder = decoder.clone();
            Worker::spawn(
                std::thread::Builder::new()
                    .name("mocap-vmc-in".into())
                    .stack_size(THREAD_STACK),
                move |stop| run(socket, decoder, tx, stop),
            )
            .map_err(start)?
        };
        Ok(VmcReceiver {
            decoder,
            rx,
            local_addr,
            _worker: worker,
        })
    }

    /// The bound address (the port actually used when binding port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The frames, in arrival order. Drain it regularly.
    pub fn receiver(&self) -> &Receiver<VmcFrame> {
        &self.rx
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> VmcStats {
        lock(&self.decoder).stats().clone()
    }
}

fn run(
    socket: UdpSocket,
    decoder: Arc<Mutex<VmcDecoder>>,
    tx: Sender<VmcFrame>,
    stop: &AtomicBool,
) {
    let mut buf = vec![0u8; RECV_BUFFER];
    while !stop.load(Ordering::Relaxed) {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(r) => r,
            // Timeouts, and ICMP errors some systems report on a UDP socket: go on.
            Err(_) => continue,
        };
        let now = Instant::now();
        let frame = catch_unwind(AssertUnwindSafe(|| {
            lock(&decoder).datagram(&buf[..n], from, now)
        }))
        .unwrap_or(None);
        if let Some(frame) = frame {
            match tx.try_send(frame) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    let mut d = lock(&decoder);
                    d.stats.queue_dropped = d.stats.queue_dropped.saturating_add(1);
                }
                Err(TrySendError::Disconnected(_)) => break,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from() -> SocketAddr {
        "127.0.0.1:9".parse().unwrap()
    }

    /// The deepest nesting a datagram can carry decodes (or is refused) without
    /// exhausting the receiver thread's stack.
    #[test]
    fn deeply_nested_bundles_are_survived() {
        let handle = std::thread::Builder::new()
            .stack_size(THREAD_STACK)
            .spawn(|| {
                // Innermost: an empty bundle; each level: "#bundle\0", time tag, size.
                let mut inner: Vec<u8> = b"#bundle\0".to_vec();
                inner.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 1]);
                while inner.len() + 20 <= 65_507 {
                    let mut outer: Vec<u8> = b"#bundle\0".to_vec();
                    outer.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 1]);
                    outer.extend_from_slice(&(inner.len() as u32).to_be_bytes());
                    outer.extend_from_slice(&inner);
                    inner = outer;
                }
                let mut d = VmcDecoder::new();
                assert!(d.datagram(&inner, from(), Instant::now()).is_none());
                d.stats().datagrams
            })
            .unwrap();
        assert_eq!(handle.join().unwrap(), 1);
    }

    #[test]
    fn garbage_is_counted_and_changes_nothing() {
        let mut d = VmcDecoder::new();
        let mut s = 1u32;
        for len in 0..2000usize {
            let bytes: Vec<u8> = (0..len % 300)
                .map(|_| {
                    s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (s >> 24) as u8
                })
                .collect();
            let _ = d.datagram(&bytes, from(), Instant::now());
        }
        assert_eq!(d.stats().datagrams, 2000);
        assert_eq!(d.stats().frames, 0);
        assert!(d.stats().errors.get(VmcErrorKind::Undecodable) > 1900);
    }
}
