//! The server's thread: one UDP socket, a blocking receive with a short timeout, the
//! [`ServerCore`] behind a mutex (so [`SlimeServer::stats`] can snapshot it), replies sent
//! right after each datagram and each periodic tick.
//!
//! The socket is bound before [`SlimeServer::start`] returns, so a port in use is an
//! error the caller sees at once. A panic while handling a datagram (a bug: decoding
//! never panics on input) is caught and the loop goes on with the next datagram.

use super::config::SlimeConfig;
use super::core::{Reply, ServerCore};
use super::error::SlimeError;
use super::events::SlimeEvent;
use super::stats::SlimeStats;
use crate::udp::{self, BindFailure, Worker};
use crossbeam_channel::Receiver;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Receive buffer: larger than [`super::wire::MAX_DATAGRAM`], so an oversized datagram is
/// seen as such (the kernel truncates it to the buffer) and counted.
const RECV_BUFFER: usize = 2048;
/// How often the periodic work (heartbeats, pings, stale detection) runs.
const TICK: Duration = Duration::from_millis(20);

/// A running SlimeVR tracker server. Dropping it stops the thread and closes the socket.
pub struct SlimeServer {
    core: Arc<Mutex<ServerCore>>,
    rx: Receiver<SlimeEvent>,
    local_addr: SocketAddr,
    _worker: Worker,
}

fn lock(core: &Mutex<ServerCore>) -> MutexGuard<'_, ServerCore> {
    core.lock().unwrap_or_else(|p| p.into_inner())
}

impl SlimeServer {
    /// Binds `config.bind` and starts the thread.
    pub fn start(config: SlimeConfig) -> Result<SlimeServer, SlimeError> {
        let addr = config.bind;
        let start = |source| SlimeError::Start { addr, source };
        let (socket, local_addr) = udp::bind(addr, config.read_timeout).map_err(|e| match e {
            BindFailure::Bind(source) => SlimeError::Bind { addr, source },
            BindFailure::Setup(source) => start(source),
        })?;
        // Trackers find a server by broadcasting; answering needs nothing special, but
        // some systems refuse sends to broadcast sources without it.
        let _ = socket.set_broadcast(true);
        let (tx, rx) = crossbeam_channel::bounded(config.queue_capacity.max(1));
        let core = Arc::new(Mutex::new(ServerCore::new(config, local_addr, tx)));
        let worker = {
            let core = core.clone();
            Worker::spawn(
                std::thread::Builder::new().name("mocap-slimevr".into()),
                move |stop| run(&socket, &core, stop),
            )
            .map_err(start)?
        };
        Ok(SlimeServer {
            core,
            rx,
            local_addr,
            _worker: worker,
        })
    }

    /// The address the socket is bound to (with the actual port when 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The channel of samples and tracker events. Drain it regularly.
    pub fn receiver(&self) -> &Receiver<SlimeEvent> {
        &self.rx
    }

    /// Calls the wearer into the calibration poses: within one tick (20 ms) every
    /// tracker connected and not stale gets one vibrate packet. Real firmware ignores it
    /// (a tracker with a buzzer could buzz); `mocap simulate --slimevr`'s actor walks
    /// into its T-pose and does the calibration poses again (docs/PROTOCOL.md).
    pub fn call_for_calibration(&self) {
        lock(&self.core).call_for_calibration();
    }

    /// A snapshot of every tracker's and sensor's statistics.
    pub fn stats(&self) -> SlimeStats {
        lock(&self.core).stats(Instant::now())
    }
}

fn run(socket: &UdpSocket, core: &Mutex<ServerCore>, stop: &AtomicBool) {
    let mut buf = vec![0u8; RECV_BUFFER];
    let mut replies: Vec<Reply> = Vec::new();
    let mut next_tick = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                let now = Instant::now();
                let datagram = &buf[..n];
                let _ = catch_unwind(AssertUnwindSafe(|| {
                    lock(core).handle(from, datagram, now, &mut replies)
                }));
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) => {}
            // ICMP errors of earlier sends and the like: nothing to do but go on, without
            // spinning if they repeat.
            Err(_) => std::thread::sleep(Duration::from_millis(1)),
        }
        let now = Instant::now();
        if now >= next_tick {
            next_tick = now + TICK;
            let _ = catch_unwind(AssertUnwindSafe(|| lock(core).tick(now, &mut replies)));
        }
        for r in replies.drain(..) {
            let _ = socket.send_to(&r.bytes, r.to);
        }
    }
}
