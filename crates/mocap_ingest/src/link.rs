//! The reader thread of one link: open, send the start byte, read with a timeout, decode,
//! gate, stamp, send; on loss, report and reopen with exponential backoff until removed.
//!
//! A link is lost when the port fails or hangs up, and also when it stays open but silent
//! for [`LinkConfig::silence_timeout`] (a Bluetooth peer gone without hanging up): the port
//! is closed and reopened, which also resends the start byte. A panic inside the thread
//! (a bug) is caught, reported as [`LinkError::Panicked`] through [`LinkEvent::Lost`], and
//! the link restarts after a growing backoff; other links never notice.

use crate::config::LinkConfig;
use crate::error::LinkError;
use crate::stats::LinkAccumulator;
use crate::{IngestEvent, LinkEvent, LinkId, ReceivedSample};
use crossbeam_channel::{Sender, TrySendError};
use mocap_core::panic_message::panic_message;
use mocap_core::protocol::GatedDecoder;
use std::cell::Cell;
use std::io::{self, Read, Write};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub(crate) struct LinkWorker {
    pub(crate) id: LinkId,
    pub(crate) config: LinkConfig,
    pub(crate) stats: Arc<Mutex<LinkAccumulator>>,
    pub(crate) stop: Arc<AtomicBool>,
    pub(crate) tx: Sender<IngestEvent>,
    /// [`crate::Ingest::call_for_calibration`]'s calls…
    pub(crate) calls: Arc<Calls>,
    /// … and how many of them this link has sent (or had no call byte for), across
    /// reconnects and restarts.
    pub(crate) calls_sent: Cell<u64>,
}

/// How long a calibration call stays worth sending to a link that was not connected when
/// it was made: a calibration captures its T-pose 3 s after it starts (the default
/// countdown), so a later call could only pull the simulated actor out of its take.
pub const CALL_LIFETIME: Duration = Duration::from_secs(2);

/// The calibration calls made ([`crate::Ingest::call_for_calibration`]) and when the last
/// one was.
pub(crate) struct Calls {
    count: AtomicU64,
    /// Milliseconds since `epoch` of the last call.
    last_ms: AtomicU64,
    epoch: Instant,
}

impl Calls {
    pub(crate) fn new() -> Self {
        Calls {
            count: AtomicU64::new(0),
            last_ms: AtomicU64::new(0),
            epoch: Instant::now(),
        }
    }

    pub(crate) fn call(&self) {
        let ms = self.epoch.elapsed().as_millis() as u64;
        self.last_ms.store(ms, Ordering::Relaxed);
        self.count.fetch_add(1, Ordering::Relaxed);
    }

    pub(crate) fn count(&self) -> u64 {
        self.count.load(Ordering::Relaxed)
    }

    /// Whether the last call is still worth sending.
    fn fresh(&self) -> bool {
        let since = self
            .epoch
            .elapsed()
            .as_millis()
            .saturating_sub(u128::from(self.last_ms.load(Ordering::Relaxed)));
        since <= CALL_LIFETIME.as_millis()
    }
}

/// Locks a stats mutex, recovering it if a panicking holder poisoned it (stats stay usable).
pub(crate) fn lock(stats: &Mutex<LinkAccumulator>) -> MutexGuard<'_, LinkAccumulator> {
    stats
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// What one connection attempt carries over to the next.
struct Reconnect {
    decoder: GatedDecoder,
    backoff: Duration,
    last_reported: Option<LinkError>,
    /// Silence allowed before the next reopen: doubles while a reopened link stays silent.
    silence: Option<Duration>,
    /// The latency timer last reported with [`LinkEvent::Buffered`] (reconnects to the
    /// same adapter do not repeat it).
    buffered_reported: Option<Duration>,
    /// Each sensor's clock, for when its samples were taken (new on every connection:
    /// the link's delivery may differ).
    clocks: crate::device_clock::SensorClocks<mocap_core::sample::SensorId>,
}

/// The longest silence timeout a link backs off to while it stays silent.
const MAX_SILENCE_BACKOFF: Duration = Duration::from_secs(30);

impl LinkWorker {
    pub(crate) fn run(self) {
        let epoch = Instant::now();
        let mut state: Option<Reconnect> = None;
        self.supervise(|worker, after_panic| {
            // After a panic the decoder and gates may be half-updated: start them afresh.
            let state = if after_panic {
                state.insert(worker.fresh_state())
            } else {
                state.get_or_insert_with(|| worker.fresh_state())
            };
            worker.connect_once(state, epoch);
        });
        lock(&self.stats).state = crate::LinkState::Removed;
    }

    fn fresh_state(&self) -> Reconnect {
        Reconnect {
            decoder: GatedDecoder::new(self.config.protocol, self.config.gate),
            backoff: self.config.min_backoff,
            last_reported: None,
            silence: self.config.silence_timeout,
            buffered_reported: None,
            clocks: Default::default(),
        }
    }

    /// Runs `attempt` until the link is removed. A panic in it is reported as a lost link
    /// with the panic's message; the next attempt is told so (`true`: reset what the
    /// panicking one may have left half-done) and waits a backoff that doubles with every
    /// panic in a row.
    fn supervise(&self, mut attempt: impl FnMut(&Self, bool)) {
        let mut panic_backoff = self.config.min_backoff;
        let mut after_panic = false;
        while !self.stopped() {
            match catch_unwind(AssertUnwindSafe(|| attempt(self, after_panic))) {
                Ok(()) => {
                    panic_backoff = self.config.min_backoff;
                    after_panic = false;
                }
                Err(payload) => {
                    let err = LinkError::Panicked {
                        port: self.config.port.clone(),
                        message: panic_message(payload.as_ref()),
                    };
                    after_panic = true;
                    self.lose(err);
                    self.sleep(panic_backoff);
                    panic_backoff = (panic_backoff * 2).min(self.config.max_backoff);
                }
            }
        }
    }

    /// One attempt: open the port, start the sensors, read until the link is lost (or
    /// wait the backoff when it cannot be opened).
    fn connect_once(&self, state: &mut Reconnect, epoch: Instant) {
        let opened = serialport::new(&self.config.port, self.config.baud)
            .timeout(self.config.read_timeout)
            .open_native();
        let mut port = match opened {
            Ok(port) => port,
            Err(err) => {
                let err = LinkError::from_open(&self.config.port, err);
                lock(&self.stats).on_lost(Instant::now(), err.to_string());
                // Report each distinct failure once, not every retry.
                if state.last_reported.as_ref() != Some(&err) {
                    self.event(LinkEvent::Failed {
                        link: self.id,
                        error: err.clone(),
                    });
                    state.last_reported = Some(err);
                }
                self.sleep(state.backoff);
                state.backoff = (state.backoff * 2).min(self.config.max_backoff);
                return;
            }
        };
        state.backoff = self.config.min_backoff;
        state.last_reported = None;
        // What the port holds from before (a sensor that kept streaming to a host that
        // left, a reader that went away from the simulator's pty) is old: thrown away, so
        // a new connection starts with what comes after its start byte, not with seconds
        // of stale samples arriving at once.
        let _ = serialport::SerialPort::clear(&port, serialport::ClearBuffer::Input);
        state.decoder.reset_partial();
        state.clocks.clear();
        lock(&self.stats).on_connected(Instant::now());
        self.event(LinkEvent::Connected { link: self.id });
        let timer = crate::discovery::latency_timer(&self.config.port)
            .filter(|&t| t > crate::discovery::LATENCY_TIMER_LIMIT);
        if let Some(t) = timer
            && state.buffered_reported != Some(t)
        {
            self.event(LinkEvent::Buffered {
                link: self.id,
                latency_timer: t,
                hint: crate::discovery::latency_timer_hint(&self.config.port, t),
            });
        }
        state.buffered_reported = timer;
        // The start byte, then a call for a calibration that has not been sent yet (one
        // made before the link connected; a reconnect sends none again).
        if let Err(err) = self
            .send(&mut port, self.config.start_byte, "the start byte")
            .and_then(|()| self.send_calls(&mut port))
        {
            self.lose(err);
            return;
        }
        match self.read_until_lost(&mut port, state, epoch) {
            Some(err @ LinkError::Silent { .. }) => {
                // Still silent after the next reopen: wait longer before the one after.
                state.silence = state.silence.map(|d| (d * 2).min(MAX_SILENCE_BACKOFF));
                self.lose(err);
            }
            Some(err) => self.lose(err),
            None => {}
        }
    }

    /// Reads until the port fails or stays silent (returns why) or the link is removed
    /// (returns `None`).
    fn read_until_lost(
        &self,
        port: &mut serialport::TTYPort,
        state: &mut Reconnect,
        epoch: Instant,
    ) -> Option<LinkError> {
        let mut buf = [0u8; 4096];
        let mut warned_garbage = false;
        let mut batch: Vec<ReceivedSample> = Vec::with_capacity(64);
        let mut last_byte = Instant::now();
        while !self.stopped() {
            if let Err(err) = self.send_calls(port) {
                return Some(err);
            }
            let n = match port.read(&mut buf) {
                Ok(0) => return Some(self.lost("device hung up")),
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut
                            | io::ErrorKind::Interrupted
                            | io::ErrorKind::WouldBlock
                    ) =>
                {
                    let silent = last_byte.elapsed();
                    if state.silence.is_some_and(|limit| silent >= limit) {
                        return Some(LinkError::Silent {
                            port: self.config.port.clone(),
                            millis: silent.as_millis() as u64,
                        });
                    }
                    continue;
                }
                Err(e) => return Some(self.lost(&e.to_string())),
            };
            let now = Instant::now();
            last_byte = now;
            state.silence = self.config.silence_timeout;
            let host_time = now.saturating_duration_since(epoch).as_secs_f64();
            let mut stats = lock(&self.stats);
            stats.on_bytes(now, n);
            let clocks = &mut state.clocks;
            state
                .decoder
                .feed(&buf[..n], host_time, |result| match result {
                    Ok(sample) => {
                        stats.on_sample(now, &sample);
                        let late = clocks.lateness(sample.sensor, host_time, sample.device_time_us);
                        batch.push(ReceivedSample {
                            link: self.id,
                            host_time: now,
                            sample_time: Duration::try_from_secs_f64(late)
                                .ok()
                                .and_then(|d| now.checked_sub(d))
                                .unwrap_or(now),
                            sample,
                        });
                    }
                    Err(err) => stats.on_error(&err),
                });
            for sample in batch.drain(..) {
                match self.tx.try_send(IngestEvent::Sample(sample)) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_)) => stats.queue_dropped += 1,
                    Err(TrySendError::Disconnected(_)) => return None,
                }
            }
            let garbage = stats.garbage_only();
            drop(stats);
            if garbage && !warned_garbage {
                warned_garbage = true;
                self.event(LinkEvent::GarbageOnly {
                    link: self.id,
                    hint: format!(
                        "{}: bytes arrive but nothing decodes as the {} protocol at {} baud: wrong baud rate or protocol?",
                        self.config.port,
                        self.config.protocol.name(),
                        self.config.baud
                    ),
                });
            }
        }
        None
    }

    /// Sends `byte`, if any (`what` names it in the error).
    fn send(
        &self,
        port: &mut serialport::TTYPort,
        byte: Option<u8>,
        what: &str,
    ) -> Result<(), LinkError> {
        let Some(b) = byte else {
            return Ok(());
        };
        port.write_all(&[b])
            .and_then(|()| port.flush())
            .map_err(|e| LinkError::Lost {
                port: self.config.port.clone(),
                message: format!("sending {what}: {e}"),
            })
    }

    /// Sends the call byte once if calibration calls came since the last one sent and the
    /// last is still fresh ([`CALL_LIFETIME`]); a stale one is dropped unsent. A call is
    /// counted as sent once it is written (a failed write leaves it for the reconnect).
    fn send_calls(&self, port: &mut serialport::TTYPort) -> Result<(), LinkError> {
        let calls = self.calls.count();
        if calls == self.calls_sent.get() {
            return Ok(());
        }
        if self.calls.fresh() {
            self.send(port, self.config.call_byte, "the calibration call")?;
        }
        self.calls_sent.set(calls);
        Ok(())
    }

    fn lost(&self, message: &str) -> LinkError {
        LinkError::Lost {
            port: self.config.port.clone(),
            message: message.to_owned(),
        }
    }

    fn lose(&self, err: LinkError) {
        lock(&self.stats).on_lost(Instant::now(), err.to_string());
        self.event(LinkEvent::Lost {
            link: self.id,
            error: err,
        });
        self.sleep(self.config.min_backoff);
    }

    fn event(&self, event: LinkEvent) {
        // Link events are rare; if the queue is full the state is still in the stats.
        let _ = self.tx.try_send(IngestEvent::Link(event));
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Sleeps up to `d`, waking early when the link is removed.
    fn sleep(&self, d: Duration) {
        let end = Instant::now() + d;
        while !self.stopped() {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(Duration::from_millis(20)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pty::PtyLink;
    use crate::stats::LinkAccumulator;
    use mocap_core::glam::Quat;
    use mocap_core::protocol::text;
    use mocap_core::sample::SensorId;

    fn worker(port: &str, tx: Sender<IngestEvent>, id: u16) -> LinkWorker {
        LinkWorker {
            id: LinkId(id),
            config: LinkConfig::new(port),
            stats: Arc::new(Mutex::new(LinkAccumulator::new(
                port.to_owned(),
                Duration::from_secs(2),
            ))),
            stop: Arc::new(AtomicBool::new(false)),
            tx,
            calls: Arc::new(Calls::new()),
            calls_sent: Cell::new(0),
        }
    }

    #[test]
    fn a_panicking_link_says_why_restarts_and_other_links_keep_running() {
        let (tx, rx) = crossbeam_channel::bounded(10_000);
        // A healthy link on a pty, run by the real reader thread.
        let mut pty = PtyLink::open().unwrap();
        let healthy = worker(&pty.path().to_string_lossy(), tx.clone(), 0);
        let healthy_stop = healthy.stop.clone();
        let healthy_thread = std::thread::spawn(move || healthy.run());
        // A link whose attempts panic three times (a bug), then behaves.
        let mut broken = worker("/dev/mocap-test-broken", tx, 1);
        broken.config.min_backoff = Duration::from_millis(10);
        broken.config.max_backoff = Duration::from_millis(40);
        let broken_stats = broken.stats.clone();
        let broken_stop = broken.stop.clone();
        let broken_thread = std::thread::spawn(move || {
            let mut calls = Vec::new();
            broken.supervise(|w, after_panic| {
                calls.push(after_panic);
                if calls.len() <= 3 {
                    panic!("decoder bug #{}", calls.len());
                }
                w.sleep(Duration::from_millis(20));
            });
            calls
        });
        assert!(pty.wait_for_start(Duration::from_secs(5)).is_some());
        let mut wire = Vec::new();
        for n in 0..100 {
            wire.clear();
            text::encode_line(
                SensorId(b'm'),
                Quat::from_rotation_z(n as f32 * 0.01),
                2,
                &mut wire,
            );
            pty.write_all(&wire).unwrap();
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_millis(200));
        broken_stop.store(true, Ordering::Relaxed);
        let calls = broken_thread
            .join()
            .expect("the supervisor itself never dies");
        healthy_stop.store(true, Ordering::Relaxed);
        healthy_thread.join().unwrap();

        // Restarted after each panic, told so, and carried on.
        assert!(calls.len() >= 4, "{calls:?}");
        assert_eq!(&calls[..4], &[false, true, true, true]);
        let events: Vec<IngestEvent> = rx.try_iter().collect();
        let panics: Vec<String> = events
            .iter()
            .filter_map(|e| match e {
                IngestEvent::Link(LinkEvent::Lost {
                    link: LinkId(1),
                    error: err @ LinkError::Panicked { .. },
                }) => Some(err.to_string()),
                _ => None,
            })
            .collect();
        assert_eq!(panics.len(), 3, "{events:?}");
        assert!(
            panics[0].contains("panicked: decoder bug #1"),
            "{}",
            panics[0]
        );
        assert!(
            lock(&broken_stats)
                .last_error
                .as_deref()
                .is_some_and(|e| e.contains("decoder bug #3"))
        );
        // The healthy link delivered every sample meanwhile (two withheld until confirmed).
        let samples = events
            .iter()
            .filter(|e| matches!(e, IngestEvent::Sample(s) if s.link == LinkId(0)))
            .count();
        assert_eq!(samples, 98);
    }
}
