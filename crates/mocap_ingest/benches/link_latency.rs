//! Wire to application: how long after a sensor's line reaches the host's end of a link
//! the decoded, gated, stamped sample can be taken from the ingest's channel. Goal: median
//! ≤ 0.5 ms with the thesis suit's five links streaming (one line of the thesis' text
//! protocol takes 1.9 ms on a 115 200-baud wire, one app frame at 90 Hz 11 ms).
//!
//! The thesis reports lag that grew with the number of sensors. Here one link is measured
//! while others stream beside it, each carrying a master and its slave (two sensors), at
//! the suit's 100 Hz and at 200 Hz:
//! - `baseline`: a bare reader thread on a pseudo-terminal (blocking read, bytes into a
//!   crossbeam channel, no decoding): what any reader of a link pays for the kernel's
//!   terminal layer and a thread waking up. The figures are printed as multiples of it;
//! - `1 link`, `5 links` (the thesis suit's five links), `16 links at 200 Hz` (31 sensors,
//!   6 000 samples/s besides the measured one: six times a thesis suit's 1 000): [`Ingest`]
//!   with the measured link (one sensor, `m`) among them.
//!
//! Each timed round writes one line on the measured link's pseudo-terminal and waits for
//! its sample on the channel (the other links' samples are taken from the channel on the
//! way, as an app drains them). Criterion times rounds back to back; after it, each
//! scenario's percentiles are measured over rounds 2 ms apart, so the reader thread is
//! asleep in its read when the line comes, as between a real sensor's lines.

use criterion::Criterion;
use crossbeam_channel::{Receiver, bounded};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::protocol::text::encode_line;
use mocap_core::sample::SensorId;
use mocap_ingest::pty::{PtyLink, spawn_paced_writer};
use mocap_ingest::{Ingest, IngestConfig, IngestEvent, LinkConfig, LinkId};
use serialport::SerialPort;
use std::io::Read;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The goal for the median with five links streaming, seconds.
const GOAL_MEDIAN_S: f64 = 0.0005;
/// Rounds per scenario in the percentile run.
const ROUNDS: usize = 2000;
/// Time between the percentile run's rounds.
const SPACING: Duration = Duration::from_millis(2);

/// The measured sensor's line: `m` at rest, two decimals as the thesis firmware prints.
fn marker_line() -> Vec<u8> {
    let mut line = Vec::new();
    encode_line(SensorId(b'm'), Quat::IDENTITY, 2, &mut line);
    line
}

/// One end of a measurement: write the line, return once its data is in the app's hands.
trait Round {
    fn round(&mut self) -> Duration;
}

/// A bare reader thread: bytes of a line in a channel once its newline is read.
struct Bare {
    pty: PtyLink,
    lines: Receiver<()>,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    line: Vec<u8>,
}

impl Bare {
    fn new() -> Bare {
        let pty = PtyLink::open().expect("open a pseudo-terminal");
        let mut port = serialport::new(pty.path().to_string_lossy(), 115_200)
            .timeout(Duration::from_millis(100))
            .open_native()
            .expect("open the pseudo-terminal's reader end");
        let (tx, lines) = bounded(1024);
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            while !stopped.load(Ordering::Relaxed) {
                if let Ok(n) = port.read(&mut buf) {
                    for _ in buf[..n].iter().filter(|&&b| b == b'\n') {
                        let _ = tx.send(());
                    }
                }
            }
            let _ = port.clear(serialport::ClearBuffer::All);
        });
        Bare {
            pty,
            lines,
            stop,
            reader: Some(reader),
            line: marker_line(),
        }
    }
}

impl Round for Bare {
    fn round(&mut self) -> Duration {
        let t0 = Instant::now();
        self.pty.write_all(&self.line).expect("write the line");
        self.lines.recv().expect("the reader thread stopped");
        t0.elapsed()
    }
}

impl Drop for Bare {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
    }
}

/// The ingest with the measured link and `others` links streaming two sensors each.
struct Suit {
    ingest: Ingest,
    measured: LinkId,
    pty: PtyLink,
    line: Vec<u8>,
    stop: Arc<AtomicBool>,
    writers: Vec<JoinHandle<PtyLink>>,
    /// Samples of the other links taken from the channel on the way.
    others_received: u64,
}

impl Suit {
    fn new(others: usize, rate_hz: f64) -> Suit {
        let mut ingest = Ingest::new(IngestConfig::default());
        let stop = Arc::new(AtomicBool::new(false));
        let mut writers = Vec::new();
        for link in 0..others {
            let pty = PtyLink::open().expect("open a pseudo-terminal");
            ingest.add_link(LinkConfig::new(pty.path().to_string_lossy()));
            // Two sensors per link, letters a, b, c, … (never the measured `m`: another
            // link's letters are its own anyway), turning slowly about different axes.
            let master = SensorId(b'a' + (link % 12) as u8);
            let slave = SensorId(b'A' + (link % 26) as u8);
            let axis = Vec3::new(0.3, 1.0, 0.2 * link as f32).normalize();
            writers.push(spawn_paced_writer(
                pty,
                rate_hz,
                stop.clone(),
                move |n, bytes| {
                    let angle = n as f32 * 0.5 / rate_hz as f32;
                    let q = Quat::from_axis_angle(axis, angle);
                    encode_line(master, q, 2, bytes);
                    encode_line(slave, q.inverse(), 2, bytes);
                    true
                },
            ));
        }
        let mut pty = PtyLink::open().expect("open a pseudo-terminal");
        // Silent between criterion's phases: never reopened for that.
        let measured = ingest
            .add_link(LinkConfig::new(pty.path().to_string_lossy()).with_silence_timeout(None));
        pty.wait_for_start(Duration::from_secs(10))
            .expect("the ingest sent no start byte");
        let mut suit = Suit {
            ingest,
            measured,
            pty,
            line: marker_line(),
            stop,
            writers,
            others_received: 0,
        };
        // A new sensor's first two samples are withheld until a third confirms them.
        for _ in 0..2 {
            suit.pty.write_all(&suit.line).expect("write the line");
        }
        suit.round();
        suit
    }
}

impl Round for Suit {
    fn round(&mut self) -> Duration {
        let t0 = Instant::now();
        self.pty.write_all(&self.line).expect("write the line");
        loop {
            match self.ingest.receiver().recv() {
                Ok(IngestEvent::Sample(s)) if s.link == self.measured => return t0.elapsed(),
                Ok(IngestEvent::Sample(_)) => self.others_received += 1,
                Ok(IngestEvent::Link(_)) => {}
                Err(_) => panic!("the ingest's channel closed"),
            }
        }
    }
}

impl Drop for Suit {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for w in self.writers.drain(..) {
            let _ = w.join();
        }
    }
}

/// Median, 90th and 99th percentile and largest of `rounds` rounds `SPACING` apart.
fn percentiles(r: &mut dyn Round) -> [f64; 4] {
    let mut times: Vec<f64> = (0..ROUNDS)
        .map(|_| {
            std::thread::sleep(SPACING);
            r.round().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.9), at(0.99), at(1.0)]
}

fn main() {
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(3));
    let scenarios: [(&str, usize, f64); 3] = [
        ("1 link", 0, 100.0),
        ("5 links", 4, 100.0),
        ("16 links at 200 Hz", 15, 200.0),
    ];
    let mut g = c.benchmark_group("link_latency");
    {
        let mut bare = Bare::new();
        g.bench_function("baseline", |b| {
            b.iter_custom(|iters| (0..iters).map(|_| bare.round()).sum())
        });
    }
    for &(name, others, rate) in &scenarios {
        let mut suit = Suit::new(others, rate);
        g.bench_function(name, |b| {
            b.iter_custom(|iters| (0..iters).map(|_| suit.round()).sum())
        });
    }
    g.finish();
    c.final_summary();

    // Percentiles, rounds 2 ms apart; the baseline again right before each scenario, so a
    // burst of load elsewhere on the machine shows in both.
    let us = |s: f64| s * 1e6;
    let mut five_median = f64::NAN;
    for &(name, others, rate) in &scenarios {
        let base = percentiles(&mut Bare::new());
        let mut suit = Suit::new(others, rate);
        let p = percentiles(&mut suit);
        if others > 0 {
            assert!(
                suit.others_received > 0,
                "{name}: the other links delivered nothing"
            );
        }
        println!(
            "link latency, {name}: median {:.0} µs [x{:.2}], p90 {:.0} µs, p99 {:.0} µs [x{:.2}], max {:.0} µs; \
             baseline median {:.0} µs, p99 {:.0} µs ({} rounds {} ms apart; {} other samples on the way)",
            us(p[0]),
            p[0] / base[0],
            us(p[1]),
            us(p[2]),
            p[2] / base[2],
            us(p[3]),
            us(base[0]),
            us(base[2]),
            ROUNDS,
            SPACING.as_millis(),
            suit.others_received,
        );
        if others == 4 {
            five_median = p[0];
        }
    }
    println!(
        "link latency goal (median with five links <= {:.0} µs): {} ({:.0} µs)",
        us(GOAL_MEDIAN_S),
        if five_median <= GOAL_MEDIAN_S {
            "met"
        } else {
            "NOT met"
        },
        us(five_median)
    );
}
