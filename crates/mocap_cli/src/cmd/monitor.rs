//! `mocap monitor <PORT>... [--baud 115200] [--protocol text|binary] [--duration SECS] [--json]`
//! or `mocap monitor --slimevr [--udp-port 6969] [--duration SECS] [--json]`: watch live
//! sensors. A table (sensor, link, rate, unreadable lines, rejected samples, last
//! sample) refreshes in place; `--json` prints one summary at the end instead. Link
//! problems (missing port, permission, garbage from a wrong baud rate, a link gone silent)
//! are reported on stderr as they happen.
//!
//! REJECTED counts samples that decoded but failed a plausibility gate (norm, rate of
//! turn, off the sensor's path, unconfirmed id: see `mocap_core::protocol::gate`); ERRORS
//! counts lines or frames that could not be read. Both are broken down by kind in the
//! per-link ERRORS BY KIND column and in the JSON `errors` objects.
//!
//! With `--slimevr` the sensors are SlimeVR trackers' IMUs on UDP (see
//! `mocap_ingest::slimevr`): one row per (tracker MAC, IMU id), then one per tracker
//! (address, state, lost/duplicated/late datagrams, battery, signal, ping). In the JSON
//! each sensor also has `mac`, `sensor` (the IMU id) and `quat`, the last orientation
//! exactly as the tracker sent it, `[w, x, y, z]`.

use anyhow::bail;
use clap::Args;
use mocap_core::protocol::{ErrorCounts, Protocol};
use mocap_core::sample::Payload;
use mocap_ingest::{Ingest, IngestConfig, IngestEvent, LinkConfig, LinkEvent, LinkStats};
use serde_json::{Map, Value, json};
use std::io::{IsTerminal, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Arguments of `mocap monitor`.
#[derive(Args)]
pub struct MonitorArgs {
    /// Serial ports to read, e.g. /dev/rfcomm0 /dev/rfcomm1 (one per master/slave pair).
    #[arg(required_unless_present = "slimevr", conflicts_with = "slimevr")]
    ports: Vec<String>,
    /// Listen for SlimeVR trackers on UDP instead of reading serial ports.
    #[arg(long)]
    slimevr: bool,
    /// UDP port to listen on with --slimevr [default: 6969, the SlimeVR server's port,
    /// where trackers look for a server].
    #[arg(long)]
    udp_port: Option<u16>,
    /// Baud rate of every port.
    #[arg(long, default_value_t = 115_200, value_parser = crate::cmd::values::baud)]
    baud: u32,
    /// Wire protocol: `text` (the thesis' lines) or `binary` (framed, raw or fused).
    #[arg(long, default_value = "text")]
    protocol: Protocol,
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long, value_parser = crate::cmd::values::seconds)]
    duration: Option<f64>,
    /// Print one JSON summary at the end instead of the live table.
    #[arg(long)]
    json: bool,
}

/// Runs `mocap monitor`.
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    if args.udp_port.is_some() && !args.slimevr {
        return Err(crate::cmd::UsageError(
            "--udp-port is the port of --slimevr: pass --slimevr too (serial ports take no UDP port)".into(),
        )
        .into());
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    // Without a handler (e.g. inside a sandbox) Ctrl-C still ends the process, just without summary.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    if args.slimevr {
        return slimevr::run(&args, &interrupted);
    }

    let mut ingest = Ingest::new(IngestConfig::default());
    for port in &args.ports {
        ingest.add_link(
            LinkConfig::new(port.clone())
                .with_baud(args.baud)
                .with_protocol(args.protocol),
        );
    }
    let start = Instant::now();
    let end = args.duration.map(|d| start + Duration::from_secs_f64(d));
    let live = !args.json && std::io::stdout().is_terminal();
    let mut last_draw = start;
    let mut drawn_lines = 0;
    let mut samples = 0u64;
    while !interrupted.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        let wait = end.map_or(Duration::from_millis(100), |e| {
            e.saturating_duration_since(Instant::now())
                .min(Duration::from_millis(100))
        });
        match ingest.receiver().recv_timeout(wait) {
            Ok(IngestEvent::Sample(_)) => samples += 1,
            Ok(IngestEvent::Link(event)) => report(&args.ports, &event),
            Err(_) => {}
        }
        samples += ingest
            .receiver()
            .try_iter()
            .filter(|e| match e {
                IngestEvent::Sample(_) => true,
                IngestEvent::Link(event) => {
                    report(&args.ports, event);
                    false
                }
            })
            .count() as u64;
        let refresh = if live {
            Duration::from_millis(250)
        } else {
            Duration::from_secs(1)
        };
        if !args.json && last_draw.elapsed() >= refresh {
            last_draw = Instant::now();
            let table = render_table(
                &ingest
                    .stats()
                    .into_iter()
                    .map(|(_, s)| s)
                    .collect::<Vec<_>>(),
                start.elapsed(),
            );
            let mut out = std::io::stdout().lock();
            if live && drawn_lines > 0 {
                // Move up over the previous table and clear to the end of the screen.
                write!(out, "\x1b[{drawn_lines}A\x1b[J")?;
            }
            write!(out, "{table}")?;
            out.flush()?;
            drawn_lines = table.lines().count();
        }
    }
    let stats: Vec<LinkStats> = ingest.stats().into_iter().map(|(_, s)| s).collect();
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&summary_json(&stats, start.elapsed()))?
        );
    } else {
        if !live || drawn_lines == 0 {
            out!("{}", render_table(&stats, start.elapsed()));
        }
        outln!(
            "{samples} samples in {:.1} s",
            start.elapsed().as_secs_f64()
        );
    }
    if samples == 0 {
        let reasons: Vec<String> = stats
            .iter()
            .map(|s| {
                s.last_error
                    .clone()
                    .unwrap_or_else(|| format!("{}: connected but no valid sample arrived", s.port))
            })
            .collect();
        bail!("no samples received\n  {}", reasons.join("\n  "));
    }
    Ok(())
}

fn report(ports: &[String], event: &LinkEvent) {
    match event {
        LinkEvent::Connected { link } => {
            eprintln!(
                "connected: {}",
                ports.get(usize::from(link.0)).map_or("?", String::as_str)
            )
        }
        LinkEvent::Failed { error, .. } => eprintln!("warning: {error} (retrying)"),
        LinkEvent::Lost { error, .. } => eprintln!("warning: {error} (reconnecting)"),
        LinkEvent::GarbageOnly { hint, .. } | LinkEvent::Buffered { hint, .. } => {
            eprintln!("warning: {hint}")
        }
    }
}

fn errors_json(errors: &ErrorCounts) -> Value {
    Value::Object(
        errors
            .nonzero()
            .map(|(k, n)| (k.name().to_owned(), json!(n)))
            .collect::<Map<_, _>>(),
    )
}

/// The `--json` summary: per sensor `id`, `link`, `samples`, `rate_hz`, `missed`, `errors`
/// by kind (gate rejections too: `bad_norm`, `too_fast`, `off_path`, `unconfirmed`),
/// `rejected` (their total); per link `port`, `state`, `bytes`, `reconnects`, `errors` by
/// kind, `rejected`, `queue_dropped`.
fn summary_json(stats: &[LinkStats], elapsed: Duration) -> Value {
    let sensors: Vec<Value> = stats
        .iter()
        .flat_map(|link| {
            link.sensors.iter().map(move |s| {
                json!({
                    "id": s.id.to_string(),
                    "link": link.port,
                    "samples": s.samples,
                    "rate_hz": (s.rate_hz * 100.0).round() / 100.0,
                    "missed": s.missed,
                    "errors": errors_json(&s.errors),
                    "rejected": s.errors.implausible(),
                    "last_seen_ms": s.last_seen_age.as_millis() as u64,
                })
            })
        })
        .collect();
    let links: Vec<Value> = stats
        .iter()
        .map(|l| {
            json!({
                "port": l.port,
                "state": l.state.name(),
                "bytes": l.bytes,
                "reconnects": l.reconnects,
                "errors": errors_json(&l.errors),
                "rejected": l.errors.implausible(),
                "queue_dropped": l.queue_dropped,
                "last_error": l.last_error,
            })
        })
        .collect();
    json!({ "duration_s": elapsed.as_secs_f64(), "sensors": sensors, "links": links })
}

fn describe_payload(p: &Payload) -> String {
    match p {
        Payload::Orientation(q) => format!("q {:+.3} {:+.3} {:+.3} {:+.3}", q.w, q.x, q.y, q.z),
        Payload::Raw(r) => format!(
            "gyro {:+.2} {:+.2} {:+.2} rad/s  acc {:+.2} {:+.2} {:+.2} m/s²{}",
            r.gyro.x,
            r.gyro.y,
            r.gyro.z,
            r.accel.x,
            r.accel.y,
            r.accel.z,
            if r.mag.is_some() { "  +mag" } else { "" }
        ),
        Payload::Status(s) => format!("battery {} mV flags {:#04x}", s.battery_mv, s.flags),
    }
}

fn render_table(stats: &[LinkStats], elapsed: Duration) -> String {
    let mut t = format!("mocap monitor — {:.1} s\n", elapsed.as_secs_f64());
    // The port column is as wide as the longest port name (at least 22), so a long path
    // does not push its row's figures out from under their headings.
    let w = stats
        .iter()
        .map(|l| l.port.chars().count())
        .max()
        .unwrap_or(0)
        .max(22);
    t += &format!(
        "{:<6} {:<w$} {:>8} {:>9} {:>7} {:>7} {:>8} {:>8}  LAST\n",
        "SENSOR", "LINK", "RATE Hz", "SAMPLES", "MISSED", "ERRORS", "REJECTED", "AGE ms"
    );
    for link in stats {
        for s in &link.sensors {
            t += &format!(
                "{:<6} {:<w$} {:>8.1} {:>9} {:>7} {:>7} {:>8} {:>8}  {}\n",
                s.id.to_string(),
                link.port,
                s.rate_hz,
                s.samples,
                s.missed,
                s.errors.unreadable(),
                s.errors.implausible(),
                s.last_seen_age.as_millis(),
                describe_payload(&s.last.payload)
            );
        }
    }
    t += &format!(
        "{:<w$} {:<13} {:>9} {:>10} {:>7} {:>8}  ERRORS BY KIND\n",
        "PORT", "STATE", "B/s", "RECONNECTS", "ERRORS", "REJECTED"
    );
    for l in stats {
        let kinds: Vec<String> = l
            .errors
            .nonzero()
            .map(|(k, n)| format!("{}={n}", k.name()))
            .collect();
        t += &format!(
            "{:<w$} {:<13} {:>9.0} {:>10} {:>7} {:>8}  {}\n",
            l.port,
            l.state.name(),
            l.bytes_per_s,
            l.reconnects,
            l.errors.unreadable(),
            l.errors.implausible(),
            kinds.join(" ")
        );
    }
    t
}

/// `monitor --slimevr`: the same loop, table and JSON over a SlimeVR tracker server.
mod slimevr {
    use super::MonitorArgs;
    use anyhow::{Context, bail};
    use mocap_ingest::slimevr::{
        SlimeConfig, SlimeErrorCounts, SlimeEvent, SlimeServer, SlimeStats, TrackerEvent,
    };
    use serde_json::{Map, Value, json};
    use std::io::{IsTerminal, Write};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};

    pub(super) fn run(args: &MonitorArgs, interrupted: &AtomicBool) -> anyhow::Result<()> {
        let server = SlimeServer::start(SlimeConfig::on_port(
            args.udp_port
                .unwrap_or(mocap_ingest::slimevr::wire::DEFAULT_PORT),
        ))
        .context("cannot start the SlimeVR tracker server")?;
        eprintln!(
            "listening for SlimeVR trackers on UDP {}",
            server.local_addr()
        );
        let start = Instant::now();
        let end = args.duration.map(|d| start + Duration::from_secs_f64(d));
        let live = !args.json && std::io::stdout().is_terminal();
        let refresh = if live {
            Duration::from_millis(250)
        } else {
            Duration::from_secs(1)
        };
        let mut last_draw = start;
        let mut drawn_lines = 0;
        let mut samples = 0u64;
        while !interrupted.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
            let wait = end.map_or(Duration::from_millis(100), |e| {
                e.saturating_duration_since(Instant::now())
                    .min(Duration::from_millis(100))
            });
            if let Ok(e) = server.receiver().recv_timeout(wait) {
                samples += count(&e);
            }
            samples += server.receiver().try_iter().map(|e| count(&e)).sum::<u64>();
            if !args.json && last_draw.elapsed() >= refresh {
                last_draw = Instant::now();
                let table = render_table(&server.stats(), start.elapsed());
                let mut out = std::io::stdout().lock();
                if live && drawn_lines > 0 {
                    write!(out, "\x1b[{drawn_lines}A\x1b[J")?;
                }
                write!(out, "{table}")?;
                out.flush()?;
                drawn_lines = table.lines().count();
            }
        }
        let stats = server.stats();
        if args.json {
            outln!(
                "{}",
                serde_json::to_string_pretty(&summary_json(&stats, start.elapsed()))?
            );
        } else {
            if !live || drawn_lines == 0 {
                out!("{}", render_table(&stats, start.elapsed()));
            }
            outln!(
                "{samples} samples in {:.1} s",
                start.elapsed().as_secs_f64()
            );
        }
        if samples == 0 {
            if stats.trackers.is_empty() {
                bail!(
                    "no samples received: no SlimeVR tracker connected to UDP port {} (is it on this network? is the SlimeVR server running and holding the trackers?)",
                    stats.local_addr.port()
                );
            }
            bail!(
                "no samples received: {} tracker(s) connected but sent no orientation",
                stats.trackers.len()
            );
        }
        Ok(())
    }

    /// Reports tracker events on stderr; returns 1 for a sample.
    fn count(e: &SlimeEvent) -> u64 {
        match e {
            SlimeEvent::Sample(_) => 1,
            SlimeEvent::Tracker(TrackerEvent::Connected { mac, addr, again }) => {
                let again = if *again { " again" } else { "" };
                eprintln!("tracker {mac} connected{again} from {addr}");
                0
            }
            SlimeEvent::Tracker(TrackerEvent::Stale { mac }) => {
                eprintln!("warning: tracker {mac} silent (stale)");
                0
            }
            SlimeEvent::Tracker(TrackerEvent::Returned { mac }) => {
                eprintln!("tracker {mac} is back");
                0
            }
            SlimeEvent::Tracker(TrackerEvent::Acceleration { .. }) => 0,
        }
    }

    fn errors_json(errors: &SlimeErrorCounts) -> Value {
        Value::Object(
            errors
                .nonzero()
                .map(|(k, n)| (k.name().to_owned(), json!(n)))
                .collect::<Map<_, _>>(),
        )
    }

    fn kinds(errors: &SlimeErrorCounts) -> String {
        errors
            .nonzero()
            .map(|(k, n)| format!("{}={n}", k.name()))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The `--json` summary. Per sensor: `id` (`MAC/IMU`), `link` (`slimevr`), `mac`,
    /// `sensor`, `samples`, `rate_hz`, `missed`, `duplicates`, `reordered`, `errors` by
    /// kind, `rejected` (their total), `quat` (`[w, x, y, z]` as sent; the floats convert
    /// back to the same f32 bits), `last_seen_ms`, `stale`. Per tracker: `mac`, `address`,
    /// `state`, `firmware`, `protocol_version`, `datagrams`, `bytes`, `lost`, `duplicates`,
    /// `reordered`, `reconnects`, `stale_count`, `errors`, `battery_v`, `battery_level`,
    /// `rssi_dbm`, `ping_ms`. `links` has the UDP socket, as serial links have ports.
    fn summary_json(stats: &SlimeStats, elapsed: Duration) -> Value {
        let sensors: Vec<Value> = stats
            .trackers
            .iter()
            .flat_map(|t| {
                t.sensors.iter().map(move |s| {
                    json!({
                        "id": s.id.to_string(),
                        "link": "slimevr",
                        "mac": t.mac.to_string(),
                        "sensor": s.id.imu,
                        "samples": s.samples,
                        "rate_hz": (s.rate_hz * 100.0).round() / 100.0,
                        "missed": s.missed,
                        "duplicates": s.duplicates,
                        "reordered": s.reordered,
                        "errors": errors_json(&s.errors),
                        "rejected": s.errors.total(),
                        "quat": s.last_wxyz.map(|q| q.map(f64::from)),
                        "last_seen_ms": s.last_seen_age.as_millis() as u64,
                        "stale": t.stale,
                    })
                })
            })
            .collect();
        let trackers: Vec<Value> = stats
            .trackers
            .iter()
            .map(|t| {
                json!({
                    "mac": t.mac.to_string(),
                    "address": t.addr.to_string(),
                    "state": if t.stale { "stale" } else { "connected" },
                    "firmware": t.firmware,
                    "protocol_version": t.protocol_version,
                    "datagrams": t.datagrams,
                    "bytes": t.bytes,
                    "lost": t.lost,
                    "duplicates": t.duplicates,
                    "reordered": t.reordered,
                    "reconnects": t.reconnects,
                    "stale_count": t.stale_count,
                    "errors": errors_json(&t.errors),
                    "battery_v": t.battery_voltage,
                    "battery_level": t.battery_level,
                    "rssi_dbm": t.rssi_dbm,
                    "ping_ms": t.ping.map(|p| p.as_secs_f64() * 1000.0),
                    "last_seen_ms": t.last_seen_age.as_millis() as u64,
                })
            })
            .collect();
        let link = json!({
            "port": format!("udp:{}", stats.local_addr),
            "state": "listening",
            "bytes": stats.bytes,
            "datagrams": stats.datagrams,
            "reconnects": stats.trackers.iter().map(|t| t.reconnects).sum::<u64>(),
            "errors": errors_json(&stats.errors),
            "queue_dropped": stats.queue_dropped,
        });
        json!({
            "duration_s": elapsed.as_secs_f64(),
            "sensors": sensors,
            "trackers": trackers,
            "links": [link],
        })
    }

    fn render_table(stats: &SlimeStats, elapsed: Duration) -> String {
        let mut t = format!(
            "mocap monitor --slimevr (UDP {}) — {:.1} s\n",
            stats.local_addr,
            elapsed.as_secs_f64()
        );
        t += &format!(
            "{:<20} {:<8} {:>8} {:>9} {:>7} {:>7} {:>5} {:>5} {:>8}  LAST\n",
            "SENSOR", "LINK", "RATE Hz", "SAMPLES", "MISSED", "ERRORS", "DUP", "LATE", "AGE ms"
        );
        for tr in &stats.trackers {
            for s in &tr.sensors {
                let last = s.last_wxyz.map_or_else(
                    || "-".to_owned(),
                    |q| format!("q {:+.3} {:+.3} {:+.3} {:+.3}", q[0], q[1], q[2], q[3]),
                );
                t += &format!(
                    "{:<20} {:<8} {:>8.1} {:>9} {:>7} {:>7} {:>5} {:>5} {:>8}  {}\n",
                    s.id.to_string(),
                    "slimevr",
                    s.rate_hz,
                    s.samples,
                    s.missed,
                    s.errors.total(),
                    s.duplicates,
                    s.reordered,
                    s.last_seen_age.as_millis(),
                    last
                );
            }
        }
        t += &format!(
            "{:<17} {:<21} {:<9} {:>6} {:>5} {:>5} {:>8} {:>5} {:>7}  ERRORS BY KIND\n",
            "TRACKER", "ADDRESS", "STATE", "LOST", "DUP", "LATE", "BATTERY", "RSSI", "PING ms"
        );
        for tr in &stats.trackers {
            t += &format!(
                "{:<17} {:<21} {:<9} {:>6} {:>5} {:>5} {:>8} {:>5} {:>7}  {}\n",
                tr.mac.to_string(),
                tr.addr.to_string(),
                if tr.stale { "stale" } else { "connected" },
                tr.lost,
                tr.duplicates,
                tr.reordered,
                tr.battery_level
                    .map_or_else(|| "-".to_owned(), |l| format!("{:.0} %", l * 100.0)),
                tr.rssi_dbm
                    .map_or_else(|| "-".to_owned(), |r| r.to_string()),
                tr.ping.map_or_else(
                    || "-".to_owned(),
                    |p| format!("{:.1}", p.as_secs_f64() * 1e3)
                ),
                kinds(&tr.errors)
            );
        }
        let server = kinds(&stats.errors);
        if !server.is_empty() || stats.queue_dropped > 0 {
            t += &format!(
                "dropped before any tracker: {server}; queue full: {}\n",
                stats.queue_dropped
            );
        }
        t
    }
}
