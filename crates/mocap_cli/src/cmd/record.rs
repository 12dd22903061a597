//! `mocap record (--port P [--port P]… | --simulate CLIP [--loop] | --slimevr [--udp-port P]
//! | --vmc PORT) --out take.bvh [--fps 100] [--duration SECS] [--raw take.raw]
//! [--root-motion contact|off] [--heading-correction body|off]`: a headless take.
//!
//! - `--slimevr`: SlimeVR trackers (the `slimevr` submodule): the same session as serial
//!   links; sensors (MAC, IMU id) take bones by `--assign`, by a sensor map (`--map
//!   FILE`, which learns the discovery order the first time), or in discovery order.
//! - `--vmc PORT`: what a VMC performer sends (the `vmc` submodule): already solved
//!   bones, no calibration; the take starts with the first data received.
//!
//! Both sources run the same [`TakeSession`]: host fusion for raw sensors, the timed
//! calibration (T-pose, then ski pose, with a countdown on the progress line), then the
//! recorder with its crash-safe journal (`OUT.journal` until the take is finished).
//! `--out TAKE.glb` (any case) writes the take as glTF binary instead of BVH
//! (`mocap_record::gltf_out`: skeleton, animation, the mannequin unless `--no-mesh`;
//! `--order` does not apply, `--truth-report` needs a BVH).
//!
//! - `--port`: real links through `mocap_ingest`, one per port, in order (thesis layout:
//!   link N carries sensors `m` and `s` of pair N). Frame 0 is when the calibration ends.
//! - `--simulate CLIP`: the simulated suit in-process, in real time (`--fast`: as fast as
//!   the machine goes, for tests). It performs the calibration prelude and the session
//!   calibrates on it (countdown 1.9 s, so the T-pose capture falls in the prelude's
//!   T-pose hold); frame 0 is the clip's first frame. Without `--duration` the take ends
//!   with the clip; with it the clip loops as needed; `--loop` repeats it until
//!   `--duration` or Ctrl-C (each repeat carries on from where the last ended, blended
//!   over half a second: `mocap_core::sim::looped_clip_pose`).
//!
//! `--truth-report REPORT` (with `--simulate` only): once the take is written, it is read
//! back and scored against the clip (`mocap_record::truth`): floor, hips height,
//! horizontal path, foot skate and segment direction errors, as JSON in REPORT and a
//! summary on stderr. REPORT is checked with the other outputs before anything starts.
//!
//! A progress line (elapsed, frames, per-sensor rate, dropped) is redrawn in place on a
//! terminal and printed once a second otherwise, on stderr. Ctrl-C ends the take
//! normally.

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use mocap_core::bvh::EulerOrder;
use mocap_core::fusion::FilterKind;
use mocap_core::fusion::smoothing::{SmoothingMode, SmoothingSettings};
use mocap_core::protocol::{GateSettings, Protocol};
use mocap_core::sim::{LinkFaults, ReceivedSuit, Suit, SuitConfig, SuitMode};
use mocap_core::skeleton::{SensorPreset, Skeleton};
use mocap_core::solve::{
    BodyMap, CalibrationPhase, CalibrationSettings, HeadingMode, HeadingSettings, RootMotionMode,
    RootMotionSettings, SensorKey,
};
use mocap_ingest::{Ingest, IngestConfig, IngestEvent, LinkConfig, LinkEvent};
use mocap_record::files::Output;
use mocap_record::{
    Recorder, RecorderEvent, RecorderSettings, SessionEvent, TakeInfo, TakeSession, TakeStart,
    TakeSummary, TruthReport,
};
use std::collections::{HashMap, VecDeque};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

mod slimevr;
mod vmc;

/// What the simulated sensors send.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SimMode {
    /// On-sensor fusion: orientation quaternions.
    Fused,
    /// Raw gyro + accelerometer, fused on the host (binary protocol only).
    Raw,
    /// Raw gyro + accelerometer + magnetometer, fused on the host with the field's
    /// heading (binary protocol only).
    Raw9,
}

/// Arguments of `mocap record`.
#[derive(Args, Debug)]
#[command(group(
    // Where the take comes from: exactly one (a missing one lists all four).
    clap::ArgGroup::new("source")
        .required(true)
        .args(["ports", "simulate", "slimevr", "vmc"])
))]
pub struct RecordArgs {
    /// Serial port of a sensor link (repeat for each link, in the body map's order).
    #[arg(long = "port")]
    ports: Vec<String>,
    /// Record the simulated suit performing this BVH clip instead of real sensors.
    #[arg(long)]
    simulate: Option<PathBuf>,
    /// Record SlimeVR trackers (UDP) instead of serial links: calibrated like the suit.
    #[arg(long)]
    slimevr: bool,
    /// UDP port to listen on with --slimevr [default: 6969, where trackers look for a
    /// server].
    #[arg(long)]
    udp_port: Option<u16>,
    /// With --slimevr: the bone of a sensor, MAC/IMU=BONE (e.g.
    /// 02:6d:6f:63:00:00/0=Head; repeat per sensor). Default: the thesis layout's bones
    /// in the order the sensors are discovered.
    #[arg(long, value_name = "MAC/IMU=BONE")]
    assign: Vec<String>,
    /// With --slimevr: a sensor map (TOML with `slimevr = "MAC/IMU"` entries, as the
    /// demo's sensor panel saves) saying which tracker is which bone. If FILE does not
    /// exist yet, the trackers take bones in discovery order and, once calibrated, that
    /// assignment is written to FILE: record with the same --map again to keep it
    /// (trackers that are already on come back in any order).
    #[arg(long, value_name = "FILE", conflicts_with = "assign")]
    map: Option<PathBuf>,
    /// Record what a VMC performer (OSC over UDP) sends to this port: already solved
    /// bones, no calibration; the take starts with the first data received.
    #[arg(long, value_name = "PORT")]
    vmc: Option<u16>,
    /// The take to write: BVH, or glTF binary (skeleton, animation and the mannequin
    /// mesh) when it ends in `.glb`; `-` writes the BVH to standard output when the take
    /// ends (give --journal then: nothing can be kept beside standard output)
    #[arg(long)]
    out: PathBuf,
    /// For a `.glb` take: leave the mannequin mesh out (skeleton and animation only).
    #[arg(long)]
    no_mesh: bool,
    /// Output frame rate, frames per second (up to 240).
    #[arg(long, default_value_t = mocap_record::DEFAULT_FPS, value_parser = crate::cmd::values::fps)]
    fps: f64,
    /// Length of the take, seconds (default: until Ctrl-C; simulated: the clip's length,
    /// or until Ctrl-C with --loop). It counts from the take's first frame: waiting for
    /// sensors, trackers or a VMC sender to appear and calibrating come before it (Ctrl-C
    /// ends a wait).
    #[arg(long, value_parser = crate::cmd::values::seconds)]
    duration: Option<f64>,
    /// With --simulate: the clip repeats after the calibration prelude, each repeat
    /// carrying on from where the last one ended (a --duration longer than the clip
    /// loops it too).
    #[arg(long = "loop")]
    loop_clip: bool,
    /// Also write the raw sensor stream (from the first sample, calibration included).
    #[arg(long)]
    raw: Option<PathBuf>,
    /// Rotation channel order of every joint (BVH only: a `.glb` stores quaternions)
    /// [default: ZXY].
    #[arg(long)]
    order: Option<EulerOrder>,
    /// Journal path (default: OUT.journal; needed when OUT is `-`, a pipe, a terminal or a
    /// device, which have no directory of their own).
    #[arg(long)]
    journal: Option<PathBuf>,
    /// Actor stature, metres (scales the recorded skeleton).
    #[arg(long, default_value_t = 1.75, value_parser = crate::cmd::values::stature)]
    height: f32,
    /// Wire protocol of the links (or of the simulated suit's links: text lines with four
    /// decimals, where the thesis firmware and `simulate --pty` send two).
    #[arg(long, default_value = "text")]
    protocol: Protocol,
    /// Baud rate of every port.
    #[arg(long, default_value_t = 115_200, value_parser = crate::cmd::values::baud)]
    baud: u32,
    /// Seconds from the start to the T-pose capture (default 3; simulated: 1.9).
    #[arg(long, value_parser = crate::cmd::values::non_negative_seconds)]
    countdown: Option<f64>,
    /// Calibrate from the T-pose alone (sensors strapped aligned with their segments).
    #[arg(long)]
    t_pose_only: bool,
    /// Host filter for raw IMU sensors.
    #[arg(long, default_value = "vqf")]
    filter: String,
    /// Simulated suit: what the sensors send.
    #[arg(long, value_enum, default_value_t = SimMode::Fused)]
    mode: SimMode,
    /// Simulated suit: samples per second per sensor.
    #[arg(long, default_value_t = 100.0, value_parser = crate::cmd::values::sample_rate)]
    rate: f64,
    /// Simulated suit: random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated suit: sensor layout, thesis10 (head, chest, upper/lower arms and legs;
    /// the default), sparse6 or full17 (adds the pelvis, both shoulders, hands and feet).
    #[arg(long)]
    preset: Option<SensorPreset>,
    /// Simulated suit: run as fast as possible instead of in real time.
    #[arg(long)]
    fast: bool,
    /// Simulated suit: each link delivers its samples up to this many milliseconds late,
    /// in order and bunched as a Bluetooth serial link does (default 0: on time). Text
    /// samples are timed by their arrival; binary ones by their sensor's clock
    /// (docs/PROTOCOL.md, "Drops and timing").
    #[arg(long, value_name = "MS", value_parser = crate::cmd::values::delay_ms)]
    link_jitter_ms: Option<f64>,
    /// Root motion: `contact` (the body stands on the floor and moves with its steps) or
    /// `off` (the hips stay at their rest position).
    #[arg(long, default_value = "contact")]
    root_motion: RootMotionMode,
    /// Heading correction: `body` (each sensor's heading kept consistent with the body's
    /// hinges, posture and rest, against 6-axis drift) or `off`.
    #[arg(long, default_value = "body")]
    heading_correction: HeadingMode,
    /// Raw sensors: `body` (the tilt the body's own acceleration gives their host filter
    /// is taken back out, from the solved body's motion) or `off`.
    #[arg(long, default_value = "body")]
    acceleration_tilt: crate::cmd::AccelerationTilt,
    /// Smoothing of fused sensors' orientations: `adaptive` (steadies their noise, no lag
    /// in fast motion) or `off`.
    #[arg(long, default_value = "adaptive")]
    smoothing: SmoothingMode,
    /// With --simulate: score the take against the clip it performed and write the truth
    /// report (JSON) here (definitions in docs/RECORDING.md, "Truth report").
    #[arg(long, value_name = "REPORT")]
    truth_report: Option<PathBuf>,
    /// Replace the take, raw take and truth report if they exist (by default an existing
    /// file is never overwritten).
    #[arg(long)]
    force: bool,
}

/// Runs `mocap record`.
pub fn run(mut args: RecordArgs) -> anyhow::Result<()> {
    // `-` is standard output (crate::cmd::OutputTarget). A take written in place keeps
    // nothing beside it and cannot be read back.
    let target = crate::cmd::OutputTarget::of(&args.out);
    args.out = target.path.clone();
    // Only the take can go to standard output: the others are files of their own.
    for (option, path) in [("--raw", &args.raw), ("--journal", &args.journal)] {
        if path.as_deref().is_some_and(|p| p.as_os_str() == "-") {
            return Err(crate::cmd::UsageError(format!(
                "{option} - would make a file named `-`: give it a file name (only --out - is standard output)"
            ))
            .into());
        }
    }
    if target.in_place() {
        let name = target.name();
        if args.journal.is_none() {
            return Err(crate::cmd::UsageError(format!(
                "the take goes to {name}, written in place, so its journal (OUT.journal) has nowhere to go beside it: give --journal PATH"
            ))
            .into());
        }
        if args.truth_report.is_some() {
            return Err(crate::cmd::UsageError(format!(
                "--truth-report reads the take back from its file, and {name} cannot be read back: record to a file"
            ))
            .into());
        }
    }
    // `-` is permission to write standard output, and with it the take's outputs may be
    // replaced (`--force`): the only other one that could exist, the raw take, is checked
    // here first (a journal that exists is refused by the recorder either way, and a
    // truth report cannot go with standard output).
    if target.dash && !args.force {
        if let Some(raw) = args.raw.as_deref() {
            mocap_record::files::check_paths(
                &[],
                &[Output {
                    role: "the raw take",
                    path: raw,
                    existing: Some(mocap_record::files::Existing::Refuse),
                }],
            )?;
        }
        args.force = true;
    }
    // Paths first: a take must not start (nor a person calibrate) only to be refused or
    // lost at the end.
    // A sensor map that exists is read; one that does not is written once calibrated.
    let map_exists = args
        .map
        .as_deref()
        .is_some_and(|m| std::fs::symlink_metadata(m).is_ok());
    if let Some(m) = args.map.as_deref()
        && map_exists
        && std::fs::metadata(m).is_err()
    {
        return Err(crate::cmd::UsageError(format!(
            "--map {}: a symbolic link to nothing (remove it to have the map written there)",
            m.display()
        ))
        .into());
    }
    let inputs: Vec<(&str, &std::path::Path)> = args
        .simulate
        .iter()
        .map(|clip| ("clip", clip.as_path()))
        .chain(
            args.map
                .iter()
                .filter(|_| map_exists)
                .map(|m| ("sensor map", m.as_path())),
        )
        .collect();
    if args.udp_port.is_some() && !args.slimevr {
        return Err(crate::cmd::UsageError(
            "--udp-port is the port of --slimevr: pass --slimevr too (--vmc takes its port itself)"
                .into(),
        )
        .into());
    }
    if !args.assign.is_empty() && !args.slimevr {
        return Err(crate::cmd::UsageError(
            "--assign names SlimeVR sensors: pass --slimevr too".into(),
        )
        .into());
    }
    if args.map.is_some() && !args.slimevr {
        return Err(crate::cmd::UsageError(
            "--map names SlimeVR trackers' bones: pass --slimevr too (serial links follow the thesis ten-sensor map)"
                .into(),
        )
        .into());
    }
    if args.simulate.is_none() {
        // Options only a simulated suit has.
        for (given, option, why) in [
            (
                args.preset.is_some(),
                "--preset",
                "it chooses the simulated suit's sensors (real links follow the thesis \
                 ten-sensor map)",
            ),
            (args.loop_clip, "--loop", "it repeats the simulated clip"),
            (
                args.link_jitter_ms.is_some(),
                "--link-jitter-ms",
                "it delays the simulated suit's links (real links bring their own delays)",
            ),
            (
                args.fast,
                "--fast",
                "it runs the simulated suit faster than real time",
            ),
            (
                args.truth_report.is_some(),
                "--truth-report",
                "only a simulated take has a truth to score against",
            ),
        ] {
            if given {
                return Err(crate::cmd::UsageError(format!(
                    "{option} needs --simulate CLIP: {why}"
                ))
                .into());
            }
        }
    }
    if args.order.is_some() && mocap_record::gltf_out::is_glb_path(&args.out) {
        return Err(crate::cmd::UsageError(
            "--order sets BVH rotation channels; a .glb stores quaternions: leave --order out"
                .into(),
        )
        .into());
    }
    if args.no_mesh && !mocap_record::gltf_out::is_glb_path(&args.out) {
        return Err(crate::cmd::UsageError(
            "--no-mesh does nothing here: it is for a .glb take; leave it out".into(),
        )
        .into());
    }
    if args.truth_report.is_some() && mocap_record::gltf_out::is_glb_path(&args.out) {
        return Err(crate::cmd::UsageError(
            "--truth-report scores a BVH take: record with --out TAKE.bvh (convert it to .glb afterwards with `mocap convert`)"
                .into(),
        )
        .into());
    }
    let report: Vec<Output<'_>> = args
        .truth_report
        .iter()
        .map(|path| Output {
            role: "the truth report",
            path,
            existing: Some(crate::cmd::existing(args.force)),
        })
        .chain(args.map.iter().filter(|_| !map_exists).map(|path| Output {
            role: "the sensor map",
            path,
            existing: Some(mocap_record::files::Existing::Refuse),
        }))
        .collect();
    if args.simulate.is_none() && args.vmc.is_none() && !args.slimevr {
        check_ports(&args.ports)?;
    }
    recorder_settings(&args, Skeleton::humanoid(args.height)?, None)
        .check_paths(&inputs, &report)?;
    let filter = FilterKind::from_name(&args.filter).ok_or_else(|| {
        crate::cmd::UsageError(format!(
            "unknown filter `{}` (one of: complementary, kalman, madgwick, mahony, vqf)",
            args.filter
        ))
    })?;
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let summary = match (&args.simulate, args.vmc) {
        (Some(clip), _) => Ended::Done(simulate(&args, clip, filter, &interrupted)?),
        (None, Some(port)) => vmc::run(&args, port, &interrupted)?,
        (None, None) if args.slimevr => slimevr::run(&args, map_exists, filter, &interrupted)?,
        (None, None) => ports(&args, filter, &interrupted)?,
    };
    let summary = match summary {
        Ended::Done(summary) => summary,
        Ended::Silent(summary) => {
            tell_written(&summary);
            let asked = args.duration.unwrap_or(0.0);
            bail!(
                "the sensors stopped sending {:.2} s into the take, so it ends there: {:.2} s of the {asked} s --duration asked (no reading for {SILENT_END_GRACE} s once its end had passed)",
                summary.frames as f64 / summary.fps,
                summary.frames.saturating_sub(1) as f64 / summary.fps,
            );
        }
    };
    tell_written(&summary);
    if summary.dropped_readings > 0 {
        eprintln!(
            "warning: {} readings were dropped because the writer fell behind",
            summary.dropped_readings
        );
    }
    if let (Some(clip), Some(report)) = (&args.simulate, &args.truth_report) {
        truth_report(&args, clip, report, &summary)?;
    }
    Ok(())
}

/// How a take ended.
pub(crate) enum Ended {
    /// By itself (its frame count), on Ctrl-C, or as the source ended.
    Done(TakeSummary),
    /// Its `--duration` passed with frames still missing: every sensor had stopped
    /// sending (frames are made from readings, so such a take would wait forever). It was
    /// written up to its last reading.
    Silent(TakeSummary),
}

/// Seconds without any reading after which a take past the end `--duration` sets
/// ends with what it has (its sensors went silent; links that come back sooner are
/// waited for).
pub(crate) const SILENT_END_GRACE: f64 = 3.0;

/// Whether a take whose frame 0 was at `frame0`, and whose last reading arrived at
/// `last_reading` (seconds on the clock of `now`), is silent past the end `--duration`
/// sets for it.
pub(crate) fn overdue(args: &RecordArgs, frame0: f64, last_reading: f64, now: f64) -> bool {
    args.duration
        .is_some_and(|d| now > frame0 + d && now - last_reading > SILENT_END_GRACE)
}

/// How a take ended that stopped on Ctrl-C or at its source's end, or (`silent`) because
/// [`overdue`] said so: then silent if it holds fewer frames than `--duration` asked (the
/// writer may have caught up meanwhile).
pub(crate) fn ended(args: &RecordArgs, silent: bool, summary: TakeSummary) -> Ended {
    match args.duration {
        Some(d) if silent && summary.frames < frames_for(d, args.fps) => Ended::Silent(summary),
        _ => Ended::Done(summary),
    }
}

fn tell_written(summary: &TakeSummary) {
    eprintln!(
        "wrote {}: {} frames at {} fps ({:.2} s){}",
        crate::cmd::OutputTarget::of(&summary.bvh).name(),
        summary.frames,
        summary.fps,
        summary.frames.saturating_sub(1) as f64 / summary.fps,
        summary
            .raw
            .as_ref()
            .map(|r| format!(", raw take {}", r.display()))
            .unwrap_or_default()
    );
}

/// The serial links `--port` names: as many as the thesis layout has links, none twice
/// (refused before anyone calibrates: a missing link's sensors would fail every
/// calibration, and a port named twice is busy).
fn check_ports(ports: &[String]) -> anyhow::Result<()> {
    let links = BodyMap::from_preset(SensorPreset::Thesis10)
        .bindings
        .iter()
        .map(|b| usize::from(b.key.link) + 1)
        .max()
        .unwrap_or(0);
    if ports.len() != links {
        return Err(crate::cmd::UsageError(format!(
            "the thesis ten-sensor layout has {links} links (head + chest, then each arm and leg), {} --port given: name each link's port once, in that order",
            ports.len()
        ))
        .into());
    }
    // Compared as files, as every path of the take is (a link's symlink names its pty).
    let id = |p: &str| mocap_record::files::FileId::of(std::path::Path::new(p)).ok();
    for (i, a) in ports.iter().enumerate() {
        for b in &ports[i + 1..] {
            let same = a == b || id(a).zip(id(b)).is_some_and(|(x, y)| x.same_file(&y));
            if same {
                return Err(crate::cmd::UsageError(format!(
                    "--port {a} and --port {b} are the same port: name each link once"
                ))
                .into());
            }
        }
    }
    Ok(())
}

/// Scores the written take against the clip the simulated suit performed and writes the
/// truth report (see `mocap_record::truth`).
fn truth_report(
    args: &RecordArgs,
    clip: &std::path::Path,
    report: &std::path::Path,
    summary: &TakeSummary,
) -> anyhow::Result<()> {
    let take = std::fs::read(&summary.bvh)
        .with_context(|| format!("cannot read the take {} back", summary.bvh.display()))?;
    let clip_bytes =
        std::fs::read(clip).with_context(|| format!("cannot read clip {}", clip.display()))?;
    // The simulated suit's preset decides the scored segments.
    let preset = args.sensor_preset();
    let looping = args.looping();
    let scores = mocap_record::score_take(
        &take,
        &clip_bytes,
        args.height,
        looping,
        &BodyMap::from_preset(preset),
    )
    .with_context(|| {
        format!(
            "scoring {} against {}",
            summary.bvh.display(),
            clip.display()
        )
    })?;
    eprintln!("{}", scores.summary());
    let full = TruthReport {
        take: TakeInfo {
            clip: clip.display().to_string(),
            take: summary.bvh.display().to_string(),
            height_m: args.height,
            preset: preset.name().to_owned(),
            sensors: format!("{:?}", args.mode).to_lowercase(),
            root_motion: args.root_motion.name().to_owned(),
            smoothing: args.smoothing.name().to_owned(),
            acceleration_tilt: args.acceleration_tilt.name().to_owned(),
            looping,
            seed: args.seed,
            rate_hz: args.rate,
        },
        scores,
    };
    let mut json = serde_json::to_string_pretty(&full).context("encoding the truth report")?;
    json.push('\n');
    mocap_record::files::write_atomically(
        report,
        crate::cmd::existing(args.force),
        json.as_bytes(),
    )
    .with_context(|| format!("cannot write the truth report {}", report.display()))?;
    eprintln!("wrote the truth report {}", report.display());
    Ok(())
}

fn recorder_settings(
    args: &RecordArgs,
    skeleton: Skeleton,
    frames: Option<u64>,
) -> RecorderSettings {
    let mut s = RecorderSettings::new(&args.out, skeleton, 0.0);
    s.fps = args.fps;
    s.order = args.order.unwrap_or(EulerOrder::ZXY);
    s.glb.mesh = !args.no_mesh;
    s.raw = args.raw.clone();
    s.journal = args.journal.clone();
    s.frame_limit = frames;
    s.existing = crate::cmd::existing(args.force);
    s.root_motion = RootMotionSettings {
        mode: args.root_motion,
        ..RootMotionSettings::default()
    };
    s.heading = HeadingSettings {
        mode: args.heading_correction,
        ..HeadingSettings::default()
    };
    s.acceleration_tilt = args.acceleration_tilt.on();
    s
}

impl RecordArgs {
    /// Smoothing of fused sensors' orientations (`--smoothing`).
    pub(crate) fn smoothing(&self) -> SmoothingSettings {
        SmoothingSettings {
            mode: self.smoothing,
            ..SmoothingSettings::default()
        }
    }

    /// Whether the simulated clip repeats.
    fn looping(&self) -> bool {
        self.loop_clip || self.duration.is_some()
    }

    /// The simulated suit's sensors (`--preset`, by default the thesis ten).
    fn sensor_preset(&self) -> SensorPreset {
        self.preset.unwrap_or(SensorPreset::Thesis10)
    }
}

/// Frames of a take of `seconds`: frame times in `[0, seconds)`.
fn frames_for(seconds: f64, fps: f64) -> u64 {
    ((seconds * fps - 1e-9).ceil() as u64).max(1)
}

fn calibration_settings(args: &RecordArgs, default_countdown: f64) -> CalibrationSettings {
    CalibrationSettings {
        countdown: args.countdown.unwrap_or(default_countdown),
        second_pose: !args.t_pose_only,
        ..CalibrationSettings::default()
    }
}

fn simulate(
    args: &RecordArgs,
    clip_path: &std::path::Path,
    filter: FilterKind,
    interrupted: &AtomicBool,
) -> anyhow::Result<TakeSummary> {
    let (skeleton, clip) = crate::cmd::read_clip(clip_path, args.height)?;
    let config = SuitConfig {
        mode: match args.mode {
            SimMode::Fused => SuitMode::Fused,
            SimMode::Raw => SuitMode::Raw {
                magnetometer: false,
            },
            SimMode::Raw9 => SuitMode::Raw { magnetometer: true },
        },
        rate_hz: args.rate,
        body_height: args.height,
        looping: args.looping(),
        seed: args.seed,
        preset: args.sensor_preset(),
        ..SuitConfig::default()
    };
    let preset = config.preset;
    let frames = match (args.duration, args.loop_clip) {
        (Some(d), _) => Some(frames_for(d, args.fps)),
        (None, true) => None,
        (None, false) => Some((clip.duration() * args.fps + 1e-6).floor() as u64 + 1),
    };
    let suit = Suit::new(config, skeleton.clone(), clip)?;
    let clip_start = suit.timeline().clip_start();
    let last_frame = frames.map_or(f64::INFINITY, |n| clip_start + (n - 1) as f64 / args.fps);
    // Decoder + plausibility gates, exactly as the serial link threads run them; text
    // lines carry four decimals, so the suit's own noise, not the rounding, is what the
    // take shows (docs/PROTOCOL.md).
    let mut stream = ReceivedSuit::new(
        suit,
        args.protocol,
        4,
        LinkFaults::default(),
        GateSettings::default(),
    )?;
    let mut session = TakeSession::new(
        BodyMap::from_preset(preset),
        calibration_settings(args, 1.9),
        filter,
        recorder_settings(args, skeleton, frames),
        TakeStart::At(clip_start),
        0.0,
    )
    .with_smoothing(args.smoothing());
    eprintln!(
        "simulated suit: {} sensors on {} links at {} Hz; the clip starts at {clip_start:.1} s",
        stream.suit().sensors().len(),
        stream.stream().link_count(),
        args.rate
    );
    let mut display = Display::new();
    let mut rates = Rates::default();
    let mut decode_errors = 0u64;
    let mut delivery = Delivery::new(
        stream.stream().link_count(),
        args.link_jitter_ms.unwrap_or(0.0) / 1000.0,
        args.seed,
    );
    let started = Instant::now();
    let period = stream.suit().period();
    let mut announced_frame0 = false;
    loop {
        if interrupted.load(Ordering::Relaxed) {
            break;
        }
        let t = stream.suit().time();
        if !args.fast {
            let due = started + Duration::from_secs_f64(t);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait.min(Duration::from_millis(20)));
                continue;
            }
        }
        stream.tick(|link, r| match r {
            Ok(s) => {
                let key = SensorKey { link, id: s.sensor };
                rates.add(key, t);
                if args.link_jitter_ms.is_some_and(|ms| ms > 0.0) {
                    delivery.send(link, t, key, s);
                } else {
                    session.push(key, t, &s);
                }
            }
            Err(_) => decode_errors += 1,
        });
        delivery.deliver(t, |key, time, s| session.push(key, time, s));
        on_session_event(session.update(t)?, &mut display, false)?;
        session.end_frame();
        // As fast as possible, but never faster than the writer: a full queue would
        // drop readings and the take would not be what the suit performed.
        if args.fast {
            while session
                .recorder()
                .is_some_and(|r| r.queued() > FAST_BACKLOG && !r.progress().stopped)
            {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        if !announced_frame0 && t >= clip_start && session.recorder().is_some() {
            announced_frame0 = true;
            display.event(&format!(
                "recording: frame 0 (the clip's first frame) at {clip_start:.3} s"
            ));
        }
        if let Some(r) = session.recorder()
            && let Some(outcome) = recorder_events(r, &mut display)?
        {
            display.finish();
            note_refused(decode_errors);
            return Ok(outcome);
        }
        let line = status_line(
            &session,
            t,
            args.fps,
            &rates,
            decode_errors,
            Some(clip_start),
        );
        display.progress(&line);
        if t > last_frame + 1.0 + period {
            if session.recorder().is_none() {
                display.finish();
                bail!(
                    "the simulated suit's clip ended at {t:.1} s before the calibration finished: nothing was recorded (the T-pose capture is timed {:.1} s after the start, --countdown; the default 1.9 s falls inside the prelude's T-pose hold)",
                    args.countdown.unwrap_or(1.9)
                );
            }
            break;
        }
    }
    note_refused(decode_errors);
    finish(session, &mut display)
}

/// After a simulated take: the progress line's "dropped" on a suit without link faults
/// are the plausibility gates' refusals; say so.
fn note_refused(decode_errors: u64) {
    if decode_errors > 0 {
        eprintln!(
            "note: the plausibility gates refused {decode_errors} readings (the suit has no link faults: the clip's hardest jerks; docs/PROTOCOL.md)"
        );
    }
}

/// Batches `--fast` lets wait for the writer before it pauses the simulation.
const FAST_BACKLOG: usize = 64;

fn ports(args: &RecordArgs, filter: FilterKind, interrupted: &AtomicBool) -> anyhow::Result<Ended> {
    let mut ingest = Ingest::new(IngestConfig::default());
    for port in &args.ports {
        ingest.add_link(
            LinkConfig::new(port.clone())
                .with_baud(args.baud)
                .with_protocol(args.protocol),
        );
    }
    // The calibration starts now: each link calls for it when it connects.
    ingest.call_for_calibration();
    let skeleton = Skeleton::humanoid(args.height)?;
    let frames = args.duration.map(|d| frames_for(d, args.fps));
    let start = Instant::now();
    let mut session = TakeSession::new(
        BodyMap::from_preset(SensorPreset::Thesis10),
        calibration_settings(args, 3.0),
        filter,
        recorder_settings(args, skeleton, frames),
        TakeStart::AfterCalibration,
        0.0,
    )
    .with_smoothing(args.smoothing());
    eprintln!(
        "{} links; stand in a T-pose (arms out to the sides, palms down, feet together) and hold still",
        args.ports.len()
    );
    let mut display = Display::new();
    let mut failures = 0;
    let (mut frame0, mut last_reading) = (None, 0.0f64);
    loop {
        if interrupted.load(Ordering::Relaxed) {
            break;
        }
        let handle = |event: IngestEvent,
                      session: &mut TakeSession,
                      display: &mut Display,
                      last: &mut f64| match event {
            IngestEvent::Sample(s) => {
                let key = SensorKey {
                    link: s.link.0,
                    id: s.sample.sensor,
                };
                // When it was taken (a binary sensor's clock takes the link's jitter
                // out: mocap_ingest::device_clock).
                let t = s.sample_time.saturating_duration_since(start).as_secs_f64();
                *last = last.max(t);
                session.push(key, t, &s.sample);
            }
            IngestEvent::Link(e) => display.event(&describe(&args.ports, &e)),
        };
        if let Ok(e) = ingest.receiver().recv_timeout(Duration::from_millis(50)) {
            handle(e, &mut session, &mut display, &mut last_reading);
        }
        while let Ok(e) = ingest.receiver().try_recv() {
            handle(e, &mut session, &mut display, &mut last_reading);
        }
        let now = start.elapsed().as_secs_f64();
        let event = session.update(now)?;
        note_frame0(&event, &mut frame0);
        if on_session_event(event, &mut display, true)? {
            failures += 1;
            if failures >= 3 {
                bail!("calibration failed three times; check the sensors and the poses");
            }
            // A new attempt: the call again (sensors that stream leave it unread; the
            // simulated suit does the poses again).
            ingest.call_for_calibration();
        }
        session.end_frame();
        if let Some(r) = session.recorder()
            && let Some(outcome) = recorder_events(r, &mut display)?
        {
            display.finish();
            return Ok(Ended::Done(outcome));
        }
        if frame0.is_some_and(|t0| overdue(args, t0, last_reading, now)) {
            return finish(session, &mut display).map(|s| ended(args, true, s));
        }
        let stats = ingest.stats();
        let mut rates = Rates::default();
        let mut dropped = 0;
        for (id, link) in &stats {
            dropped += link.queue_dropped + link.errors.total();
            for s in &link.sensors {
                dropped += s.missed;
                rates.fixed.push((
                    SensorKey {
                        link: id.0,
                        id: s.id,
                    },
                    s.rate_hz,
                ));
            }
        }
        display.progress(&status_line(&session, now, args.fps, &rates, dropped, None));
    }
    finish(session, &mut display).map(Ended::Done)
}

/// The simulated suit's links delivering late (`--link-jitter-ms`): samples wait per link
/// until their arrival, then reach the take timed as a link thread times them, by their
/// arrival or, with a sensor clock on the wire, by when they were taken
/// ([`mocap_ingest::device_clock`]).
struct Delivery {
    late: mocap_core::sim::LateLinks<(SensorKey, mocap_core::sample::DecodedSample)>,
    clocks: mocap_ingest::device_clock::SensorClocks<SensorKey>,
}

impl Delivery {
    fn new(links: usize, max_delay: f64, seed: u64) -> Self {
        Delivery {
            late: mocap_core::sim::LateLinks::new(links, max_delay, seed ^ (0xD1E1_u64 << 16)),
            clocks: Default::default(),
        }
    }

    /// A sample sent on `link` at `t`.
    fn send(
        &mut self,
        link: u16,
        t: f64,
        key: SensorKey,
        sample: mocap_core::sample::DecodedSample,
    ) {
        self.late.send(usize::from(link), t, (key, sample));
    }

    /// Hands `push` every sample that has arrived by `now`, with its time.
    fn deliver(
        &mut self,
        now: f64,
        mut push: impl FnMut(SensorKey, f64, &mocap_core::sample::DecodedSample),
    ) {
        let clocks = &mut self.clocks;
        self.late.deliver(now, |_, at, (key, sample)| {
            let late = clocks.lateness(key, at, sample.device_time_us);
            push(key, at - late, &sample);
        });
    }
}

/// Keeps the time of frame 0 a calibration sets (the latest, after a recalibration).
pub(crate) fn note_frame0(event: &Option<SessionEvent>, frame0: &mut Option<f64>) {
    if let Some(SessionEvent::Calibrated { take_start, .. }) = event {
        *frame0 = Some(*take_start);
    }
}

fn describe(ports: &[String], e: &LinkEvent) -> String {
    let port = |l: &mocap_ingest::LinkId| ports.get(usize::from(l.0)).map_or("?", String::as_str);
    match e {
        LinkEvent::Connected { link } => format!("connected: {}", port(link)),
        LinkEvent::Failed { error, .. } => format!("warning: {error} (retrying)"),
        LinkEvent::Lost { error, .. } => format!("warning: {error} (reconnecting)"),
        LinkEvent::GarbageOnly { hint, .. } | LinkEvent::Buffered { hint, .. } => {
            format!("warning: {hint}")
        }
    }
}

/// Prints a session event; returns whether it was a failed calibration.
fn on_session_event(
    e: Option<SessionEvent>,
    display: &mut Display,
    retry: bool,
) -> anyhow::Result<bool> {
    match e {
        None => Ok(false),
        Some(SessionEvent::Calibrated {
            calibration,
            take_start,
        }) => {
            display.event(&format!(
                "calibrated ({} sensors, {:?}); frame 0 at {take_start:.3} s",
                calibration.sensors.len(),
                calibration.method
            ));
            Ok(false)
        }
        Some(SessionEvent::GyroClipped {
            key,
            name,
            range_dps,
            time,
            bursts,
        }) => {
            if mocap_core::fusion::host::clip_burst_worth_telling(bursts) {
                let who = name.map_or_else(|| key.to_string(), |n| format!("{n} ({key})"));
                let again = match bursts {
                    1 => String::new(),
                    2 => ", the 2nd time".into(),
                    3 => ", the 3rd time; from here on only the 10th, 100th, ... are told".into(),
                    n => format!(", the {n}th time"),
                };
                display.event(&format!(
                    "warning: {who}: the gyro reached its ±{range_dps:.0} °/s range at {time:.2} s \
                     (the sensor turned faster than it measures{again}); its orientation is off \
                     for a few seconds, while the filter levels it again and the heading \
                     correction finds its heading from the body (with --heading-correction off \
                     the heading stays off until a new calibration)"
                ));
            }
            Ok(false)
        }
        Some(SessionEvent::CalibrationFailed { error, .. }) => {
            if !retry {
                bail!("calibration failed: {error}");
            }
            // Messages that end in a question ("… is it connected?") take no full stop.
            let error = error.to_string();
            let stop = if error.ends_with(['?', '.', '!']) {
                ""
            } else {
                "."
            };
            display.event(&format!(
                "calibration failed: {error}{stop} Again: stand in the T-pose and hold still"
            ));
            Ok(true)
        }
    }
}

/// Handles the recorder's events; `Some` once the take is finished.
fn recorder_events(r: &mut Recorder, display: &mut Display) -> anyhow::Result<Option<TakeSummary>> {
    while let Some(e) = r.poll_event() {
        match e {
            RecorderEvent::Started { journal } => {
                display.event(&format!("journal: {}", journal.display()))
            }
            RecorderEvent::Failed(err) => {
                display.finish();
                return Err(err.into());
            }
            RecorderEvent::Finished(s) => return Ok(Some(s)),
        }
    }
    Ok(None)
}

/// Ends the take (Ctrl-C, end of the source) and waits for the BVH.
fn finish(session: TakeSession, display: &mut Display) -> anyhow::Result<TakeSummary> {
    display.finish();
    match session.into_recorder() {
        Some(r) => Ok(r.finish()?),
        None => Err(crate::cmd::Interrupted(
            "stopped before the calibration finished: nothing was recorded",
        )
        .into()),
    }
}

/// Per-sensor sample rates over the last two seconds of sample time.
#[derive(Default)]
struct Rates {
    times: HashMap<SensorKey, VecDeque<f64>>,
    fixed: Vec<(SensorKey, f64)>,
}

impl Rates {
    fn add(&mut self, key: SensorKey, t: f64) {
        let q = self.times.entry(key).or_default();
        q.push_back(t);
        while q.front().is_some_and(|&f| t - f > 2.0) {
            q.pop_front();
        }
    }

    fn all(&self) -> Vec<(SensorKey, f64)> {
        let mut v: Vec<(SensorKey, f64)> = self
            .times
            .iter()
            .map(|(k, q)| {
                let span = q.back().zip(q.front()).map_or(0.0, |(b, f)| b - f);
                (
                    *k,
                    if span > 0.0 {
                        (q.len() - 1) as f64 / span
                    } else {
                        0.0
                    },
                )
            })
            .chain(self.fixed.iter().copied())
            .collect();
        v.sort_by_key(|r| r.0);
        v
    }
}

fn phase_text(phase: CalibrationPhase) -> String {
    match phase {
        CalibrationPhase::Countdown { remaining } => {
            format!("T-pose: arms out to the sides, hold still — capture in {remaining:.1} s")
        }
        CalibrationPhase::CaptureTPose { remaining } => {
            format!("hold the T-pose still ({remaining:.1} s)")
        }
        CalibrationPhase::MoveToSecondPose => {
            "now the ski pose: arms down, knees bent, lean forward".into()
        }
        CalibrationPhase::Settle => "hold the ski pose still".into(),
        CalibrationPhase::CaptureSecondPose { remaining } => {
            format!("hold the ski pose still ({remaining:.1} s)")
        }
        CalibrationPhase::Done => "calibrated".into(),
    }
}

fn status_line(
    session: &TakeSession,
    now: f64,
    fps: f64,
    rates: &Rates,
    dropped: u64,
    clip_start: Option<f64>,
) -> String {
    let all = rates.all();
    let rate = match (
        all.iter().map(|r| r.1).reduce(f64::min),
        all.iter().map(|r| r.1).reduce(f64::max),
    ) {
        (Some(lo), Some(hi)) => {
            // Name the slowest sensor only when the rates differ noticeably.
            let slowest = all
                .iter()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|_| hi - lo >= 1.0)
                .map(|(k, _)| format!(" (slowest: link {} sensor {})", k.link, k.id))
                .unwrap_or_default();
            format!("{} sensors {lo:.0}–{hi:.0} Hz{slowest}", all.len())
        }
        _ => "no sensor yet".into(),
    };
    let phase = session.phase(now);
    let head = if phase != CalibrationPhase::Done {
        format!("calibrating: {}", phase_text(phase))
    } else {
        match clip_start {
            Some(c) if now < c => format!("calibrated; recording starts in {:.1} s", c - now),
            _ => "REC".into(),
        }
    };
    let progress = session_progress(session);
    let (frames, safe, lost) = progress.unwrap_or((0, 0, 0));
    format!(
        "{head} | {:.2} s | {frames} frames ({safe} on disk) | {rate} | dropped {}",
        frames as f64 / fps,
        dropped + lost
    )
}

fn session_progress(session: &TakeSession) -> Option<(u64, u64, u64)> {
    session
        .recorder_progress()
        .map(|p| (p.frames, p.frames_safe, p.dropped_readings))
}

/// The progress line: redrawn in place on a terminal, once a second otherwise.
struct Display {
    tty: bool,
    last: Option<Instant>,
    drawn: bool,
}

impl Display {
    fn new() -> Self {
        Display {
            tty: std::io::stderr().is_terminal(),
            last: None,
            drawn: false,
        }
    }

    fn progress(&mut self, line: &str) {
        let every = if self.tty {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(1)
        };
        if self.last.is_some_and(|l| l.elapsed() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[K{line}");
            self.drawn = true;
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }

    /// A line that stays (events), printed above the progress line.
    fn event(&mut self, text: &str) {
        let mut err = std::io::stderr().lock();
        if self.tty && self.drawn {
            let _ = write!(err, "\r\x1b[K");
            self.drawn = false;
        }
        let _ = writeln!(err, "{text}");
        let _ = err.flush();
        self.last = None;
    }

    fn finish(&mut self) {
        if self.tty && self.drawn {
            let _ = writeln!(std::io::stderr());
            self.drawn = false;
        }
    }
}
