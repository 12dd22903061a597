//! The reader thread of one link: open, send the start byte, read with a timeout, decode,
//! stamp, send; on loss, report and reopen with exponential backoff until removed.

use crate::config::LinkConfig;
use crate::error::LinkError;
use crate::stats::LinkAccumulator;
use crate::{IngestEvent, LinkEvent, LinkId, ReceivedSample};
use crossbeam_channel::{Sender, TrySendError};
use mocap_core::protocol::StreamDecoder;
use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub(crate) struct LinkWorker {
    pub(crate) id: LinkId,
    pub(crate) config: LinkConfig,
    pub(crate) stats: Arc<Mutex<LinkAccumulator>>,
    pub(crate) stop: Arc<AtomicBool>,
    pub(crate) tx: Sender<IngestEvent>,
}

/// Locks a stats mutex, recovering it if a panicking holder poisoned it (stats stay usable).
pub(crate) fn lock(stats: &Mutex<LinkAccumulator>) -> MutexGuard<'_, LinkAccumulator> {
    stats
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl LinkWorker {
    pub(crate) fn run(self) {
        let mut decoder = StreamDecoder::new(self.config.protocol);
        let mut backoff = self.config.min_backoff;
        let mut last_reported: Option<LinkError> = None;
        while !self.stopped() {
            let opened = serialport::new(&self.config.port, self.config.baud)
                .timeout(self.config.read_timeout)
                .open_native();
            let mut port = match opened {
                Ok(port) => port,
                Err(err) => {
                    let err = LinkError::from_open(&self.config.port, err);
                    lock(&self.stats).on_lost(Instant::now(), err.to_string());
                    // Report each distinct failure once, not every retry.
                    if last_reported.as_ref() != Some(&err) {
                        self.event(LinkEvent::Failed {
                            link: self.id,
                            error: err.clone(),
                        });
                        last_reported = Some(err);
                    }
                    self.sleep(backoff);
                    backoff = (backoff * 2).min(self.config.max_backoff);
                    continue;
                }
            };
            backoff = self.config.min_backoff;
            last_reported = None;
            decoder.reset_partial();
            lock(&self.stats).on_connected(Instant::now());
            self.event(LinkEvent::Connected { link: self.id });
            if let Some(b) = self.config.start_byte
                && let Err(e) = port.write_all(&[b]).and_then(|()| port.flush())
            {
                let err = LinkError::Lost {
                    port: self.config.port.clone(),
                    message: format!("sending the start byte: {e}"),
                };
                self.lose(err);
                continue;
            }
            if let Some(err) = self.read_until_lost(&mut port, &mut decoder) {
                self.lose(err);
            }
        }
        lock(&self.stats).state = crate::LinkState::Removed;
    }

    /// Reads until the port fails (returns why) or the link is removed (returns `None`).
    fn read_until_lost(
        &self,
        port: &mut serialport::TTYPort,
        decoder: &mut StreamDecoder,
    ) -> Option<LinkError> {
        let mut buf = [0u8; 4096];
        let mut warned_garbage = false;
        let mut batch: Vec<ReceivedSample> = Vec::with_capacity(64);
        while !self.stopped() {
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
                    continue;
                }
                Err(e) => return Some(self.lost(&e.to_string())),
            };
            let now = Instant::now();
            let mut stats = lock(&self.stats);
            stats.on_bytes(now, n);
            decoder.feed(&buf[..n], |result| match result {
                Ok(sample) => {
                    stats.on_sample(now, &sample);
                    batch.push(ReceivedSample {
                        link: self.id,
                        host_time: now,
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
