//! `simulate --vmc HOST:PORT`: the simulated suit, calibrated by its prelude and solved,
//! sent as a VMC performer.
//!
//! The suit streams into the same decoders and plausibility gates as a serial link
//! (`--protocol`, `--decimals` and the link faults apply), raw sensors are fused on the
//! host (VQF), and `mocap_core::solve::CalibrationSession` calibrates on the prelude's
//! T-pose and ski pose exactly as `mocap record --simulate` does (the T-pose capture ends
//! 0.1 s before the prelude's T-pose hold). From then on `mocap_record::FrameSampler`
//! (the recorder's own sampler: heading correction and root motion included) solves
//! frames at exact times `clip start + k / --vmc-rate` on the sensor clock, and each is
//! sent as one bundle to every target (`mocap_ingest::vmc`): root, every bone, `/VMC/Ext/OK
//! 1 3 0 1` and `/VMC/Ext/T` = the frame's time in seconds since the suit started. Before
//! the calibration ends only `/VMC/Ext/OK 1 2 0 0` (calibrating) and the time are sent, at
//! the same rate.

use super::SimulateArgs;
use anyhow::{Context, bail};
use mocap_core::fusion::{FilterKind, HostFusion};
use mocap_core::protocol::GateSettings;
use mocap_core::sim::{ReceivedSuit, Suit};
use mocap_core::solve::{BodyMap, CalibrationSession, CalibrationSettings, SensorKey};
use mocap_ingest::vmc::{VmcSender, VmcStatus, parse_target};
use mocap_record::FrameSampler;
use serde_json::json;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How long a frame waits for a lagging sensor, seconds (the recorder's default).
const MAX_LATENCY: f64 = 0.25;

pub(super) fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    let targets = args
        .vmc
        .iter()
        .map(|t| parse_target(t))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| crate::cmd::UsageError(format!("--vmc: {e}")))?;
    let rate = args.vmc_rate;
    let config = args.config()?;
    let (skeleton, clip) = crate::cmd::read_clip(&args.clip, config.body_height)?;
    let preset = config.preset;
    let t_pose_hold = config.prelude.t_pose_hold;
    let suit = Suit::new(config, skeleton.clone(), clip)?;
    let clip_start = suit.timeline().clip_start();
    let mut stream = ReceivedSuit::new(
        suit,
        args.protocol,
        args.decimals,
        args.faults(),
        GateSettings::default(),
    )?;
    let mut fusion = HostFusion::new(FilterKind::Vqf);
    let map = BodyMap::from_preset(preset);
    let settings = CalibrationSettings {
        // The capture (1 s) ends 0.1 s before the T-pose hold does, as `record --simulate`.
        countdown: (t_pose_hold - 1.1).max(0.0),
        ..CalibrationSettings::default()
    };
    let mut calibration = CalibrationSession::for_skeleton(map, settings, &skeleton, 0.0);
    let mut sender = VmcSender::new(targets).context("cannot open the VMC socket")?;

    if args.json {
        let list: Vec<_> = sender.targets().iter().map(|t| t.to_string()).collect();
        outln!(
            "{}",
            json!({
                "vmc": list,
                "fps": rate,
                "bones": skeleton.bones().iter().map(|b| b.joint.name()).collect::<Vec<_>>(),
                "rate_hz": stream.suit().config().rate_hz,
                "clip_start_s": clip_start,
                "duration_s": stream.suit().timeline().duration(),
            })
        );
    } else {
        for t in sender.targets() {
            outln!("vmc: sending to {t} at {rate} frames per second");
        }
    }
    crate::cmd::flush_stdout();

    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let launched = Instant::now();
    let end = args.duration.map(|d| launched + Duration::from_secs_f64(d));
    let period = stream.suit().period();
    let mut sampler: Option<FrameSampler> = None;
    let mut calibrated_at = None;
    let mut first_frame = None;
    let mut frames = 0u64;
    let mut next_status = 0.0f64;
    let mut ticks = 0u64;
    loop {
        if interrupted.load(Ordering::Relaxed)
            || end.is_some_and(|e| Instant::now() >= e)
            || stream.suit().finished()
        {
            break;
        }
        let due = launched + Duration::from_secs_f64(period * ticks as f64);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait.min(Duration::from_millis(20)));
            continue;
        }
        ticks += 1;
        let t = stream.suit().time();
        stream.tick(|link, r| {
            let Ok(s) = r else { return };
            let key = SensorKey { link, id: s.sensor };
            if let Some(q) = fusion.orientation(key, t, &s) {
                match &mut sampler {
                    Some(sm) => sm.push(key, t, q),
                    None => calibration.push(key, q, t),
                }
            }
        });
        match &mut sampler {
            None => {
                match calibration.update(t) {
                    None => {}
                    Some(Err(e)) => bail!("calibration on the simulated prelude failed: {e}"),
                    Some(Ok(cal)) => {
                        // Frames on the grid of the clip's own frame times.
                        let k0 = ((t - clip_start) * rate).ceil();
                        let start = clip_start + k0 / rate;
                        let mut s = FrameSampler::new(skeleton.clone(), rate, start, MAX_LATENCY);
                        s.set_calibration(cal, start);
                        sampler = Some(s);
                        calibrated_at = Some(t);
                        if !args.json {
                            eprintln!("calibrated at {t:.2} s; first VMC frame at {start:.3} s");
                        }
                    }
                }
                if t >= next_status {
                    sender.send_status(t, VmcStatus::CALIBRATING)?;
                    next_status = t + 1.0 / rate;
                }
            }
            Some(s) => {
                let mut out = Vec::new();
                s.drain_ready(|k, pose| out.push((k, *pose)));
                for (k, pose) in out {
                    let time = s.frame_time(k);
                    first_frame.get_or_insert(time);
                    sender.send_pose(&skeleton, &pose, time, VmcStatus::CALIBRATED)?;
                    frames += 1;
                }
            }
        }
    }
    let t = stream.suit().time();
    if args.json {
        outln!(
            "{}",
            json!({"summary": {
                "sim_time_s": t,
                "calibrated_at_s": calibrated_at,
                "first_frame_s": first_frame,
                "frames": frames,
                "sent": sender.sent(),
                "failed": sender.failed(),
            }})
        );
    } else {
        eprintln!(
            "simulated {t:.1} s: {frames} VMC frames, {} datagrams sent, {} failed",
            sender.sent(),
            sender.failed()
        );
    }
    if calibrated_at.is_none() && t > clip_start {
        bail!("the simulated suit never calibrated");
    }
    Ok(())
}
