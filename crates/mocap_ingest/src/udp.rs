//! What the UDP sources (the SlimeVR server, the VMC receiver) share: a socket bound with
//! a read timeout, so their thread can notice it should stop, and that thread, stopped
//! and joined when its owner is dropped.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// Why [`bind`] failed.
#[derive(Debug)]
pub(crate) enum BindFailure {
    /// The address could not be bound (in use, not ours, …).
    Bind(io::Error),
    /// The bound socket could not be configured.
    Setup(io::Error),
}

/// A socket bound to `addr` whose receives time out after `read_timeout` (at least 1 ms),
/// and the address it got (the actual port when 0 was asked for).
pub(crate) fn bind(
    addr: SocketAddr,
    read_timeout: Duration,
) -> Result<(UdpSocket, SocketAddr), BindFailure> {
    let socket = UdpSocket::bind(addr).map_err(BindFailure::Bind)?;
    let local = socket.local_addr().map_err(BindFailure::Setup)?;
    socket
        .set_read_timeout(Some(read_timeout.max(Duration::from_millis(1))))
        .map_err(BindFailure::Setup)?;
    Ok((socket, local))
}

/// A thread that runs until its stop flag is set; dropping the `Worker` sets it and joins
/// the thread.
#[derive(Debug)]
pub(crate) struct Worker {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts `body` (given the stop flag to poll) on a thread made by `builder`.
    pub(crate) fn spawn(
        builder: std::thread::Builder,
        body: impl FnOnce(&AtomicBool) + Send + 'static,
    ) -> io::Result<Worker> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = builder.spawn(move || body(&flag))?;
        Ok(Worker {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
