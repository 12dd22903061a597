//! `mocap simulate --clip FILE --pty`: the simulated suit on pseudo-terminals, so anything
//! that reads serial ports (`mocap monitor`, the plugin, other tools) can be used without
//! hardware.
//!
//! One pseudo-terminal per link (two sensors per link, master `m` and slave `s`, like the
//! thesis' HC-05 pairs). `link N: /dev/pts/X` is printed per link (`--json`: one JSON line
//! with links and sensors) before streaming starts. Each link streams after its reader
//! sends a start byte, as the firmware does; the actor starts moving (calibration prelude,
//! then the clip) when the first link is started. Streaming ends at `--duration`, at the
//! end of the clip (unless `--loop`), or on Ctrl-C. `--link-jitter-ms MS` makes each link
//! deliver up to MS late, in order and bunched, as a Bluetooth serial link does
//! (`mocap_core::sim::LinkDelivery`).
//!
//! `mocap simulate --clip FILE --slimevr HOST:PORT` plays the suit as SlimeVR trackers
//! instead (fused mode only), one tracker per sensor, each with its own UDP socket and a
//! MAC address `02:6d:6f:63:00:NN` (NN the sensor's index), doing the handshake like the
//! firmware (`mocap_ingest::slimevr::emulator`). HOST:PORT is the server (a broadcast
//! address works, as trackers use it). The actor starts moving when the first tracker is
//! answered; `tracker N: MAC site` (`--json`: one JSON line) is printed first. `--drop P`
//! loses datagrams on the way (their packet numbers are used up, as on Wi-Fi).
//!
//! `mocap simulate --clip FILE --vmc HOST:PORT [--vmc HOST:PORT …] [--vmc-rate 60]`
//! calibrates the suit on its prelude, solves it and sends the actor as a VMC performer
//! (OSC over UDP, Unity's axes; see the `vmc` submodule and docs/PROTOCOL.md).

use crate::cmd::UsageError;
use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use mocap_core::protocol::Protocol;
use mocap_core::sim::{ImuErrors, LinkFaults, Prelude, Suit, SuitConfig, SuitMode, SuitStream};
use mocap_core::skeleton::SensorPreset;
use mocap_ingest::CALIBRATION_CALL_BYTE;
use mocap_ingest::pty::PtyLink;
use serde_json::json;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

mod vmc;

/// What the simulated sensors send.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// On-sensor fusion: orientation quaternions with a per-sensor heading offset and drift.
    Fused,
    /// Raw gyro + accelerometer (binary protocol only).
    Raw,
    /// Raw gyro + accelerometer + magnetometer (binary protocol only).
    Raw9,
}

/// The `--link-dir` names, removed when the simulator ends (on Ctrl-C, at `--duration`
/// or on an error; not when it is killed outright) if they still point at its
/// pseudo-terminals: the next terminal opened reuses a pty's number, and a stale name
/// would lead a reader into someone else's terminal. The directory goes too if the
/// simulator made it and it is left empty. A name that is already taken is never
/// replaced, unless it is a link to a pty that is gone or is the simulator's own
/// ([`PtyLink::symlink_at`]).
struct LinkNames {
    links: Vec<(PathBuf, PathBuf)>,
    made_dir: Option<PathBuf>,
}

impl Drop for LinkNames {
    fn drop(&mut self) {
        for (name, pty) in &self.links {
            if std::fs::read_link(name).is_ok_and(|t| t == *pty) {
                let _ = std::fs::remove_file(name);
            }
        }
        if let Some(dir) = &self.made_dir {
            // Only if empty: anything else put there stays.
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// Arguments of `mocap simulate`. Defaults model the thesis suit with MPU-6050-level errors.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// BVH clip the actor performs after the calibration prelude (CMU, Mixamo, VRM or canonical names).
    #[arg(long)]
    clip: PathBuf,
    /// Stream over pseudo-terminals, one per link.
    #[arg(long)]
    pty: bool,
    /// Stream as SlimeVR trackers over UDP to this server (HOST:PORT, e.g. 127.0.0.1:6969),
    /// one tracker per sensor (fused mode only).
    #[arg(long, value_name = "HOST:PORT", conflicts_with_all = ["pty", "link_dir"])]
    slimevr: Option<String>,
    /// Calibrate on the prelude, solve, and send the actor as a VMC performer (OSC over
    /// UDP) to this target: HOST:PORT or HOST (port 39539); repeat for more targets.
    #[arg(long, value_name = "HOST:PORT", conflicts_with_all = ["pty", "link_dir", "slimevr"])]
    vmc: Vec<String>,
    /// With --vmc: frames per second sent (solved at exact times on the sensor clock).
    #[arg(long, default_value_t = 60.0, value_parser = crate::cmd::values::fps)]
    vmc_rate: f64,
    /// Print link paths (and the final summary) as JSON lines.
    #[arg(long)]
    json: bool,
    /// Stop after this many seconds from launch at the latest (without --loop the
    /// simulator also ends with the clip; the suit's clock, prelude first, starts when a
    /// host sends a link its start byte).
    #[arg(long, value_parser = crate::cmd::values::seconds)]
    duration: Option<f64>,
    /// Repeat the clip forever (the prelude plays once).
    #[arg(long = "loop")]
    looping: bool,
    /// Also create symlinks DIR/link0, DIR/link1, ... to the pseudo-terminals (stable
    /// names; removed again when the simulator ends).
    #[arg(long)]
    link_dir: Option<PathBuf>,
    /// With --pty: each link delivers its samples up to this many milliseconds late, in
    /// order and bunched as a Bluetooth serial link does (default 0: on time; see
    /// docs/SIMULATOR.md).
    #[arg(long, value_name = "MS", value_parser = crate::cmd::values::delay_ms)]
    link_jitter_ms: Option<f64>,
    /// Wire protocol.
    #[arg(long, default_value = "text")]
    protocol: Protocol,
    /// Sensor output: fused quaternions, or raw samples for host fusion.
    #[arg(long, value_enum, default_value_t = ModeArg::Fused)]
    mode: ModeArg,
    /// Decimals of text-protocol numbers (Arduino's Serial.print default is 2).
    #[arg(long, default_value_t = 2)]
    decimals: u8,
    /// Samples per second per sensor (the MPU-6050 DMP runs at 100; raw 100–285).
    #[arg(long, default_value_t = 100.0, value_parser = crate::cmd::values::sample_rate)]
    rate: f64,
    /// Sensor layout: thesis10 (head, chest, upper/lower arms and legs), sparse6, full17.
    #[arg(long, default_value = "thesis10")]
    preset: SensorPreset,
    /// Random seed (same seed, same mountings, noise and faults).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Actor stature, metres.
    #[arg(long, default_value_t = 1.75, value_parser = crate::cmd::values::stature)]
    height: f32,
    /// Mounting rotation error, uniform in ± this about each sensor axis, degrees.
    #[arg(long, default_value_t = 30.0, value_parser = crate::cmd::values::degrees)]
    mounting_error: f32,
    /// Fused mode: heading drift, degrees per minute (each sensor 0.5–1x, random sign).
    #[arg(long, default_value_t = 2.0, value_parser = crate::cmd::values::degrees_per_minute)]
    drift: f32,
    /// Fused mode: orientation noise, degrees.
    #[arg(long, default_value_t = 0.3, value_parser = crate::cmd::values::degrees)]
    fused_noise: f32,
    /// Turn every sensor error off (noise, bias, scale, drift, heading offsets); quantisation stays.
    #[arg(long)]
    ideal: bool,
    /// Probability that a sample is dropped.
    #[arg(long, default_value_t = 0.0, value_parser = crate::cmd::values::probability)]
    drop: f64,
    /// Probability that one bit of a sample is flipped.
    #[arg(long, default_value_t = 0.0, value_parser = crate::cmd::values::probability)]
    corrupt: f64,
    /// Probability that a burst of garbage bytes precedes a sample.
    #[arg(long, default_value_t = 0.0, value_parser = crate::cmd::values::probability)]
    burst: f64,
    /// Outages per second per link.
    #[arg(long, default_value_t = 0.0, value_parser = crate::cmd::values::per_second)]
    outage_rate: f64,
    /// Length of an outage, seconds.
    #[arg(long, default_value_t = 1.0, value_parser = crate::cmd::values::non_negative_seconds)]
    outage_duration: f64,
    /// Prelude: seconds standing still in T-pose (the default covers a host's 3-s
    /// countdown and 1-s capture counted from when it connects). A host that calibrates
    /// later sends its calibration call (`c`), and the actor does the poses again.
    #[arg(long, default_value_t = 5.0, value_parser = crate::cmd::values::non_negative_seconds)]
    t_pose: f64,
    /// Prelude: seconds moving from T-pose to the ski pose.
    #[arg(long, default_value_t = 1.5, value_parser = crate::cmd::values::non_negative_seconds)]
    to_ski: f64,
    /// Prelude: seconds holding the ski pose (arms down, knees bent, leaning forward).
    #[arg(long, default_value_t = 3.0, value_parser = crate::cmd::values::non_negative_seconds)]
    ski: f64,
    /// Prelude: seconds moving from the ski pose into the clip's first frame.
    #[arg(long, default_value_t = 1.5, value_parser = crate::cmd::values::non_negative_seconds)]
    to_clip: f64,
}

impl SimulateArgs {
    fn config(&self) -> anyhow::Result<SuitConfig> {
        let prelude = Prelude {
            t_pose_hold: self.t_pose,
            to_ski: self.to_ski,
            ski_hold: self.ski,
            to_clip: self.to_clip,
        };
        if [
            prelude.t_pose_hold,
            prelude.to_ski,
            prelude.ski_hold,
            prelude.to_clip,
            self.outage_duration,
        ]
        .iter()
        .any(|d| !(d.is_finite() && *d >= 0.0))
        {
            bail!("prelude and outage durations must be non-negative seconds");
        }
        for (name, p) in [
            ("--drop", self.drop),
            ("--corrupt", self.corrupt),
            ("--burst", self.burst),
        ] {
            if !(0.0..=1.0).contains(&p) {
                bail!("{name} is a probability between 0 and 1, got {p}");
            }
        }
        let errors = if self.ideal {
            ImuErrors::none()
        } else {
            ImuErrors {
                yaw_drift_deg_per_min: self.drift,
                fused_noise_deg: self.fused_noise,
                ..ImuErrors::default()
            }
        };
        let mode = match self.mode {
            ModeArg::Fused => SuitMode::Fused,
            ModeArg::Raw => SuitMode::Raw {
                magnetometer: false,
            },
            ModeArg::Raw9 => SuitMode::Raw { magnetometer: true },
        };
        Ok(SuitConfig {
            preset: self.preset,
            mode,
            rate_hz: self.rate,
            body_height: self.height,
            mounting_error_deg: self.mounting_error,
            errors,
            prelude,
            looping: self.looping,
            seed: self.seed,
            ..SuitConfig::default()
        })
    }

    fn faults(&self) -> LinkFaults {
        LinkFaults {
            drop_probability: self.drop,
            corrupt_probability: self.corrupt,
            burst_probability: self.burst,
            outage_per_second: self.outage_rate,
            outage_duration: self.outage_duration,
        }
    }
}

/// Runs `mocap simulate`.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    if !args.pty && args.slimevr.is_none() && args.vmc.is_empty() {
        return Err(UsageError(
            "nothing to stream to: pass --pty, --slimevr HOST:PORT or --vmc HOST:PORT (the in-process suit is used by the plugin and tests)".into(),
        )
        .into());
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    if args.link_jitter_ms.is_some() && !args.pty {
        return Err(UsageError(
            "--link-jitter-ms delays the serial links of --pty (SlimeVR and VMC senders have none)"
                .into(),
        )
        .into());
    }
    if let Some(server) = &args.slimevr {
        return slimevr::run(&args, server);
    }
    if !args.vmc.is_empty() {
        return vmc::run(&args);
    }
    let config = args.config()?;
    let (skeleton, clip) = crate::cmd::read_clip(&args.clip, config.body_height)?;
    let suit = Suit::new(config, skeleton, clip)?;
    let mut stream = SuitStream::new(suit, args.protocol, args.decimals, args.faults())?;

    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));

    let links = (0..stream.link_count())
        .map(|_| PtyLink::open().map(Link::new))
        .collect::<Result<Vec<_>, _>>()
        .context("cannot open a pseudo-terminal")?;
    let mut names = LinkNames {
        links: Vec::new(),
        made_dir: None,
    };
    if let Some(dir) = &args.link_dir {
        if std::fs::symlink_metadata(dir).is_err() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("--link-dir: cannot create {}", dir.display()))?;
            names.made_dir = Some(dir.clone());
        }
        let ours: Vec<&std::path::Path> = links.iter().map(|l| l.pty.path()).collect();
        for (l, link) in links.iter().enumerate() {
            let name = dir.join(format!("link{l}"));
            link.pty
                .symlink_at(&name, &ours)
                .with_context(|| format!("--link-dir: cannot make {}", name.display()))?;
            names.links.push((name, link.pty.path().to_owned()));
        }
    }
    let mut links = links;
    announce(&args, &stream, &links)?;

    let launched = Instant::now();
    let end = args.duration.map(|d| launched + Duration::from_secs_f64(d));
    let mut pacer = Pacer::new(stream.suit().period());
    let mut bytes: Vec<Vec<u8>> = Vec::new();
    let mut written = vec![0u64; links.len()];
    // `--link-jitter-ms`: each tick's bytes of a link wait for their arrival
    // (`sim::LateLinks`: late by up to the limit, in order, bunched; times on the
    // pacer's clock), then go out on its pseudo-terminal.
    let mut late = mocap_core::sim::LateLinks::<Vec<u8>>::new(
        links.len(),
        args.link_jitter_ms.unwrap_or(0.0) / 1000.0,
        args.seed ^ (0x1a7e_u64 << 16),
    );
    loop {
        if interrupted.load(Ordering::Relaxed)
            || end.is_some_and(|e| Instant::now() >= e)
            || stream.suit().finished()
        {
            break;
        }
        let mut called = None;
        for (i, link) in links.iter_mut().enumerate() {
            if link.poll_start() == Some(CALIBRATION_CALL_BYTE) && called.is_none() {
                called = Some(i);
            }
        }
        // A host's calibration call (`Ingest::call_for_calibration`): the actor does the
        // calibration poses, as a person would, unless it is in them already
        // (`Timeline::recall`: in the first half second, and in a T-pose held 4 s more);
        // the calls of one calibration, one per link, make one call. Any other byte only
        // starts a link (a reconnect sends the start byte alone).
        if let Some(i) = called
            && stream.recall_prelude()
        {
            tell_called(args.json, ("link", json!(i)), "the host", stream.suit());
        }
        if let Some(t0) = pacer.clock_start() {
            late.deliver(t0.elapsed().as_secs_f64(), |i, _, chunk| {
                write_link(&mut links[i], &mut written[i], &chunk);
            });
            // A reader that went away: what it was still owed is not its successor's.
            for (i, link) in links.iter().enumerate() {
                if !link.streaming {
                    late.forget(i);
                }
            }
        }
        let wake = pacer
            .clock_start()
            .zip(late.next_arrival())
            .map(|(t0, at)| t0 + Duration::from_secs_f64(at));
        if !pacer.due(links.iter().any(|l| l.streaming), wake) {
            continue;
        }
        bytes.iter_mut().for_each(Vec::clear);
        stream.tick(&mut bytes);
        let sent_at = pacer.last_tick();
        for (i, link) in links.iter_mut().enumerate() {
            if link.streaming && !bytes[i].is_empty() {
                if late.is_on_time() {
                    write_link(link, &mut written[i], &bytes[i]);
                } else {
                    late.send(i, sent_at, bytes[i].clone());
                }
            }
            if !link.streaming {
                late.forget(i);
            }
        }
    }
    // What the links still hold arrives (the clip's end, `--duration`, Ctrl-C).
    late.deliver(f64::INFINITY, |i, _, chunk| {
        write_link(&mut links[i], &mut written[i], &chunk);
    });
    let counts = stream.fault_counts();
    let t = stream.suit().time();
    if args.json {
        let links: Vec<_> = counts
            .iter()
            .zip(&written)
            .enumerate()
            .map(|(i, (c, w))| {
                json!({"link": i, "bytes": w, "sent": c.sent, "dropped": c.dropped, "corrupted": c.corrupted, "bursts": c.bursts, "outage_lost": c.outage_lost})
            })
            .collect();
        outln!("{}", json!({"summary": {"sim_time_s": t, "links": links}}));
    } else {
        eprintln!("simulated {t:.1} s");
        for (i, c) in counts.iter().enumerate() {
            eprintln!(
                "link {i}: {} bytes, {} samples sent, {} dropped, {} corrupted, {} bursts, {} lost in outages",
                written[i], c.sent, c.dropped, c.corrupted, c.bursts, c.outage_lost
            );
        }
    }
    Ok(())
}

struct Link {
    pty: PtyLink,
    streaming: bool,
}

/// Writes `bytes` to a streaming link, counting them; a reader that went away (or stopped
/// reading) stops the link until it sends a new start byte.
fn write_link(link: &mut Link, written: &mut u64, bytes: &[u8]) {
    if !link.streaming {
        return;
    }
    if link.pty.write_all(bytes).is_ok() {
        *written += bytes.len() as u64;
    } else {
        link.streaming = false;
    }
}

impl Link {
    fn new(pty: PtyLink) -> Self {
        Link {
            pty,
            streaming: false,
        }
    }

    /// Non-blocking check for a byte from the host: any byte starts streaming, as the
    /// firmware's start byte does; returns it.
    fn poll_start(&mut self) -> Option<u8> {
        let byte = self.pty.wait_for_start(Duration::ZERO);
        self.streaming |= byte.is_some();
        byte
    }
}

fn announce(args: &SimulateArgs, stream: &SuitStream, links: &[Link]) -> anyhow::Result<()> {
    let suit = stream.suit();
    if args.json {
        let list: Vec<_> = links
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let sensors: Vec<_> = suit
                    .sensors()
                    .iter()
                    .filter(|s| s.link == i)
                    .map(|s| json!({"id": s.id.to_string(), "site": s.site.name, "joint": s.site.joint.name()}))
                    .collect();
                json!({"link": i, "path": l.pty.path(), "sensors": sensors})
            })
            .collect();
        let info = json!({
            "links": list,
            "protocol": args.protocol.name(),
            "rate_hz": suit.config().rate_hz,
            "clip_start_s": suit.timeline().clip_start(),
            "duration_s": suit.timeline().duration(),
        });
        outln!("{info}");
    } else {
        for (i, l) in links.iter().enumerate() {
            outln!("link {i}: {}", l.pty.path().display());
        }
    }
    crate::cmd::flush_stdout();
    Ok(())
}

/// `simulate --slimevr`: the suit's sensors as SlimeVR trackers.
mod slimevr {
    use super::{ModeArg, SimulateArgs};
    use crate::cmd::UsageError;
    use anyhow::{Context, bail};
    use mocap_core::sample::Payload;
    use mocap_core::sim::{SimRng, Suit};
    use mocap_ingest::slimevr::emulator::EmulatedTracker;
    use serde_json::json;
    use std::net::{SocketAddr, ToSocketAddrs};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};

    /// The MAC address of the simulated tracker of sensor `index` (shared with the
    /// plugin's tests).
    pub(super) use mocap_ingest::slimevr::emulator::simulated_mac as mac_of;

    pub(super) fn run(args: &SimulateArgs, server: &str) -> anyhow::Result<()> {
        if args.mode != ModeArg::Fused {
            return Err(UsageError(
                "--slimevr sends fused orientations, as SlimeVR trackers do: use --mode fused"
                    .into(),
            )
            .into());
        }
        if args.corrupt > 0.0 || args.burst > 0.0 || args.outage_rate > 0.0 {
            return Err(UsageError(
                "--slimevr simulates datagram loss with --drop; --corrupt, --burst and --outage-rate are serial-link faults".into(),
            )
            .into());
        }
        let target: SocketAddr = server
            .to_socket_addrs()
            .with_context(|| format!("--slimevr {server}: not a HOST:PORT"))?
            .next()
            .with_context(|| format!("--slimevr {server}: no address"))?;
        let config = args.config()?;
        let (skeleton, clip) = crate::cmd::read_clip(&args.clip, config.body_height)?;
        let seed = config.seed;
        let mut suit = Suit::new(config, skeleton, clip)?;
        let mut trackers = (0..suit.sensors().len())
            .map(|i| EmulatedTracker::new(mac_of(i), &[0], target))
            .collect::<Result<Vec<_>, _>>()
            .context("cannot open a UDP socket for a simulated tracker")?;
        announce(args, &suit, &trackers, target)?;

        let interrupted = Arc::new(AtomicBool::new(false));
        let flag = interrupted.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
        let launched = Instant::now();
        let end = args.duration.map(|d| launched + Duration::from_secs_f64(d));
        let mut pacer = super::Pacer::new(suit.period());
        let mut rng = SimRng::fork(seed, 0x51_1e);
        let mut samples = Vec::new();
        let mut dropped = 0u64;
        loop {
            let now = Instant::now();
            if interrupted.load(Ordering::Relaxed)
                || end.is_some_and(|e| now >= e)
                || suit.finished()
            {
                break;
            }
            let mut called = None;
            for (i, t) in trackers.iter_mut().enumerate() {
                let before = t.vibrations();
                t.poll(now).context("simulated tracker")?;
                if t.vibrations() > before && called.is_none() {
                    called = Some(i);
                }
            }
            // A server's call for the calibration poses (a vibrate packet to every
            // tracker, `SlimeServer::call_for_calibration`): the actor does them, as with
            // a serial host's call byte; the trackers' calls of one calibration make one.
            if let Some(i) = called
                && suit.recall_prelude()
            {
                let mac = json!(trackers[i].mac().to_string());
                super::tell_called(args.json, ("tracker", mac), "the server", &suit);
            }
            if !pacer.due(trackers.iter().any(EmulatedTracker::is_connected), None) {
                continue;
            }
            samples.clear();
            suit.step(&mut samples);
            for s in &samples {
                let Payload::Orientation(q) = s.sample.payload else {
                    continue;
                };
                if args.drop > 0.0 && rng.chance(args.drop) {
                    // Lost on the way: the packet number is used up, as on Wi-Fi.
                    if let Some(t) = trackers.get_mut(s.sensor)
                        && t.is_connected()
                    {
                        t.lose_rotations(1);
                        dropped += 1;
                    }
                    continue;
                }
                if let Some(t) = trackers.get_mut(s.sensor) {
                    t.send_rotations(&[(0, [q.x, q.y, q.z, q.w])])
                        .context("simulated tracker")?;
                }
            }
        }
        let t = suit.time();
        if args.json {
            let list: Vec<_> = trackers
                .iter()
                .map(|tr| json!({"mac": tr.mac().to_string(), "sent": tr.sent(), "connects": tr.connects()}))
                .collect();
            outln!(
                "{}",
                json!({"summary": {"sim_time_s": t, "dropped": dropped, "trackers": list}})
            );
        } else {
            eprintln!("simulated {t:.1} s, {dropped} samples dropped");
            for tr in &trackers {
                eprintln!(
                    "tracker {}: {} datagrams of orientations, connected {} time(s)",
                    tr.mac(),
                    tr.sent(),
                    tr.connects()
                );
            }
        }
        if !pacer.started() {
            bail!("no SlimeVR server answered at {target}");
        }
        Ok(())
    }

    fn announce(
        args: &SimulateArgs,
        suit: &Suit,
        trackers: &[EmulatedTracker],
        target: SocketAddr,
    ) -> anyhow::Result<()> {
        if args.json {
            let list: Vec<_> = suit
                .sensors()
                .iter()
                .zip(trackers)
                .map(|(s, t)| {
                    json!({"mac": t.mac().to_string(), "sensor": 0, "site": s.site.name, "joint": s.site.joint.name()})
                })
                .collect();
            outln!(
                "{}",
                json!({
                    "slimevr": target.to_string(),
                    "trackers": list,
                    "rate_hz": suit.config().rate_hz,
                    "clip_start_s": suit.timeline().clip_start(),
                    "duration_s": suit.timeline().duration(),
                })
            );
        } else {
            for (i, (s, t)) in suit.sensors().iter().zip(trackers).enumerate() {
                outln!("tracker {i}: {} {}", t.mac(), s.site.name);
            }
        }
        crate::cmd::flush_stdout();
        Ok(())
    }
}

/// Says that `suit`'s actor took a calibration call that came through `via` (`("link",
/// 0)`, `("tracker", "02:…")`) from `caller`: a `called` JSON line with `--json`, else a
/// line on stderr; both give the time and when the clip starts again.
fn tell_called(json: bool, via: (&str, serde_json::Value), caller: &str, suit: &Suit) {
    let (at, clip) = (suit.time(), suit.timeline().current_clip_start());
    let (kind, id) = via;
    if json {
        let mut called = serde_json::Map::new();
        called.insert(kind.to_owned(), id);
        called.insert("at_s".to_owned(), json!(at));
        called.insert("clip_start_s".to_owned(), json!(clip));
        outln!("{}", json!({ "called": called }));
    } else {
        let id = id.as_str().map_or_else(|| id.to_string(), str::to_owned);
        eprintln!(
            "{kind} {id}: {caller} called for a calibration; the actor moves into the T-pose \
             (at {at:.1} s; the clip starts again at {clip:.1} s)"
        );
    }
}

/// Real-time pacing of the simulated suit: its clock starts once something listens, then
/// ticks follow the wall clock at the suit's rate.
struct Pacer {
    period: Duration,
    /// When the clock started and the ticks made since.
    clock: Option<(Instant, u64)>,
}

impl Pacer {
    fn new(period_seconds: f64) -> Self {
        Pacer {
            period: Duration::from_secs_f64(period_seconds),
            clock: None,
        }
    }

    /// Whether the clock has started (something listened).
    fn started(&self) -> bool {
        self.clock.is_some()
    }

    /// When the clock started.
    fn clock_start(&self) -> Option<Instant> {
        self.clock.map(|(t0, _)| t0)
    }

    /// When the last tick counted was due, seconds of the clock (0 before any).
    fn last_tick(&self) -> f64 {
        self.clock.map_or(0.0, |(_, ticks)| {
            self.period.as_secs_f64() * ticks.saturating_sub(1) as f64
        })
    }

    /// Whether a tick is due now (and counts it). When none is, it waits a little: 5 ms
    /// while nothing `listening` yet (the clock starts with the first call that is), at
    /// most 20 ms towards the next tick otherwise, and never past `wake`.
    fn due(&mut self, listening: bool, wake: Option<Instant>) -> bool {
        let Some((t0, ticks)) = &mut self.clock else {
            if listening {
                self.clock = Some((Instant::now(), 0));
            } else {
                std::thread::sleep(Duration::from_millis(5));
            }
            return false;
        };
        let due = *t0 + self.period.mul_f64(*ticks as f64);
        let now = Instant::now();
        if let Some(wait) = due.checked_duration_since(now) {
            let until_wake = wake.map_or(wait, |w| w.saturating_duration_since(now));
            std::thread::sleep(wait.min(until_wake).min(Duration::from_millis(20)));
            return false;
        }
        *ticks += 1;
        true
    }
}
