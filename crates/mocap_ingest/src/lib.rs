//! # mocap_ingest
//!
//! Reads sensor links (serial ports, Bluetooth rfcomm devices, pseudo-terminals) on one
//! thread each, decodes them with [`mocap_core::protocol`], stamps every sample with a
//! monotonic host receive time ([`Instant`]) and hands it to the application over one
//! bounded crossbeam channel. Not tied to Bevy: the CLI uses it directly, the plugin
//! drains the same channel once per frame.
//!
//! ```no_run
//! use mocap_ingest::{Ingest, IngestConfig, IngestEvent, LinkConfig};
//! let mut ingest = Ingest::new(IngestConfig::default());
//! ingest.add_link(LinkConfig::new("/dev/rfcomm0"));
//! for event in ingest.receiver().iter() {
//!     if let IngestEvent::Sample(s) = event {
//!         println!("{} {:?}", s.sample.sensor, s.sample.payload);
//!     }
//! }
//! ```
//!
//! ## Threads and failure
//! Each link's thread blocks in `read` with a timeout (no busy polling). A link whose port
//! vanishes (unplugged, Bluetooth drop, pty closed) is reported with [`LinkEvent::Lost`]
//! and reopened with exponential backoff until it returns or is removed; other links are
//! unaffected. So is a port that stays open but delivers nothing for
//! [`LinkConfig::silence_timeout`] (default [`DEFAULT_SILENCE_TIMEOUT`], 2 s:
//! [`LinkError::Silent`]), and a reader thread that panics ([`LinkError::Panicked`]: the
//! link restarts, the panic's message is in the event and the stats). When the channel is
//! full, new samples are dropped and counted per link ([`LinkStats::queue_dropped`]), so
//! memory stays bounded when nobody drains it.
//!
//! ## Plausibility gates
//! Every decoded sample passes [`mocap_core::protocol::gate`] before it is sent
//! ([`LinkConfig::gate`]): samples whose norm, rate of turn or path no human segment can
//! have are counted per sensor under their own kind in [`SensorStats::errors`] and never
//! reach the channel; a new sensor id's first two samples are withheld until confirmed.

mod config;
pub mod device_clock;
pub mod discovery;
mod error;
mod link;
pub mod pty;
pub mod slimevr;
mod stats;
mod udp;
pub mod vmc;

pub use config::{
    CALIBRATION_CALL_BYTE, DEFAULT_SILENCE_TIMEOUT, DEFAULT_START_BYTE, IngestConfig, LinkConfig,
};
pub use error::LinkError;
pub use link::CALL_LIFETIME;
pub use slimevr::{SlimeConfig, SlimeEvent, SlimeServer};
pub use stats::{LinkState, LinkStats, SensorStats};
pub use vmc::{VmcReceiver, VmcSender};

use crossbeam_channel::{Receiver, Sender};
use mocap_core::sample::DecodedSample;
use stats::LinkAccumulator;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// Identifies a link within one [`Ingest`] (its index of addition).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub u16);

/// A decoded sample stamped with the host's monotonic receive time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReceivedSample {
    /// The link it arrived on.
    pub link: LinkId,
    /// When the read that delivered it returned.
    pub host_time: Instant,
    /// When it was taken, on the host's clock (with the link's fastest delivery): from
    /// the sensor's own clock where the wire carries it (binary protocol; see
    /// [`device_clock`]), so the link's jitter does not move it; `host_time` otherwise.
    /// Never after `host_time`, and never before the sensor's previous sample.
    pub sample_time: Instant,
    /// The sample.
    pub sample: DecodedSample,
}

/// Something a link reports besides samples.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkEvent {
    /// The port is open and the start byte was sent.
    Connected {
        /// Which link.
        link: LinkId,
    },
    /// The port could not be opened; retries continue (reported once per distinct error).
    Failed {
        /// Which link.
        link: LinkId,
        /// Why.
        error: LinkError,
    },
    /// The open port failed or hung up; reopening starts.
    Lost {
        /// Which link.
        link: LinkId,
        /// Why.
        error: LinkError,
    },
    /// The link is a USB serial adapter whose latency timer holds received bytes back
    /// for more than [`discovery::LATENCY_TIMER_LIMIT`] (an FTDI chip's default is
    /// 16 ms), so every reading waits up to that long. Reported when the link connects,
    /// once per value.
    Buffered {
        /// Which link.
        link: LinkId,
        /// The adapter's latency timer.
        latency_timer: std::time::Duration,
        /// What to do about it ([`discovery::latency_timer_hint`]).
        hint: String,
    },
    /// Bytes arrive but nothing decodes (reported once per connection).
    GarbageOnly {
        /// Which link.
        link: LinkId,
        /// What to check.
        hint: String,
    },
}

/// What the channel carries.
#[derive(Clone, Debug, PartialEq)]
pub enum IngestEvent {
    /// A decoded, stamped sample.
    Sample(ReceivedSample),
    /// A link changed state.
    Link(LinkEvent),
}

struct LinkHandle {
    id: LinkId,
    stats: Arc<Mutex<LinkAccumulator>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// Owns the reader threads and the channel they feed. Dropping it stops every thread.
pub struct Ingest {
    config: IngestConfig,
    tx: Sender<IngestEvent>,
    rx: Receiver<IngestEvent>,
    links: Vec<LinkHandle>,
    next_id: u16,
    /// [`Ingest::call_for_calibration`]'s calls, which every link thread answers once.
    calls: Arc<link::Calls>,
}

impl Ingest {
    /// An ingest with no links yet.
    pub fn new(config: IngestConfig) -> Self {
        let (tx, rx) = crossbeam_channel::bounded(config.queue_capacity.max(1));
        Ingest {
            config,
            tx,
            rx,
            links: Vec::new(),
            next_id: 0,
            calls: Arc::new(link::Calls::new()),
        }
    }

    /// A calibration starts: every link sends its call byte ([`LinkConfig::call_byte`],
    /// [`CALIBRATION_CALL_BYTE`]) within one read timeout, or, if it is not connected yet,
    /// right after its start byte when it connects within [`CALL_LIFETIME`] of the call
    /// (a call is for the calibration starting now: one that comes later is dropped, so a
    /// link that reconnects mid-take calls nothing; a link added after the call does not
    /// send it). A streaming sensor leaves it unread (the thesis firmware and ours read
    /// the host only before they stream); the simulated suit (`mocap simulate --pty`)
    /// takes it as the host's call to calibrate and performs the calibration poses. The
    /// CLI's and the plugin's calibrations send it when they start.
    pub fn call_for_calibration(&self) {
        self.calls.call();
    }

    /// Starts a reader thread for `link`.
    pub fn add_link(&mut self, link: LinkConfig) -> LinkId {
        let id = LinkId(self.next_id);
        self.next_id = self.next_id.wrapping_add(1);
        let stats = Arc::new(Mutex::new(LinkAccumulator::new(
            link.port.clone(),
            self.config.rate_window,
        )));
        let stop = Arc::new(AtomicBool::new(false));
        let worker = link::LinkWorker {
            id,
            config: link,
            stats: stats.clone(),
            stop: stop.clone(),
            tx: self.tx.clone(),
            calls: self.calls.clone(),
            // Calls made before the link was added are not its to answer.
            calls_sent: std::cell::Cell::new(self.calls.count()),
        };
        let thread = match std::thread::Builder::new()
            .name(format!("mocap-link-{}", id.0))
            .spawn(move || worker.run())
        {
            Ok(t) => Some(t),
            Err(e) => {
                link::lock(&stats).state =
                    LinkState::Disconnected(format!("cannot start reader thread: {e}"));
                None
            }
        };
        self.links.push(LinkHandle {
            id,
            stats,
            stop,
            thread,
        });
        id
    }

    /// Stops and forgets a link; returns `false` if it was not there. Blocks at most one
    /// read timeout while the thread finishes.
    pub fn remove_link(&mut self, id: LinkId) -> bool {
        let Some(i) = self.links.iter().position(|l| l.id == id) else {
            return false;
        };
        let mut handle = self.links.remove(i);
        stop(&mut handle);
        true
    }

    /// The channel of samples and link events. Drain it regularly.
    pub fn receiver(&self) -> &Receiver<IngestEvent> {
        &self.rx
    }

    /// A sender into the same channel, for in-process sources (the simulated suit) that
    /// should look like links to the consumer.
    pub fn sender(&self) -> Sender<IngestEvent> {
        self.tx.clone()
    }

    /// A snapshot of every link's statistics, in the order the links were added.
    pub fn stats(&self) -> Vec<(LinkId, LinkStats)> {
        let now = Instant::now();
        self.links
            .iter()
            .map(|l| (l.id, link::lock(&l.stats).snapshot(now)))
            .collect()
    }
}

fn stop(handle: &mut LinkHandle) {
    handle.stop.store(true, Ordering::Relaxed);
    if let Some(t) = handle.thread.take() {
        let _ = t.join();
    }
}

impl Drop for Ingest {
    fn drop(&mut self) {
        for l in &self.links {
            l.stop.store(true, Ordering::Relaxed);
        }
        for l in &mut self.links {
            stop(l);
        }
    }
}
