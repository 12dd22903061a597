//! `record --vmc PORT`: a take of what a VMC performer sends.
//!
//! A VMC sender delivers an already solved skeleton (`mocap_ingest::vmc`), so there is no
//! calibration: each of our joints becomes a stand-in sensor whose reading is the joint's
//! world rotation (`bone_to_world`, our axes, composed over the sender's hierarchy), and
//! the recorder solves with an identity calibration (`segment = reading`); the mapping is
//! `mocap_ingest::vmc`'s stand-ins, shared with the Bevy plugin. Everything
//! else is the recorder's: frames at exact times from the first data received
//! (`--fps`), slerp between the frames around each, root motion (`--root-motion`), the
//! journal, `--raw`, `--duration`, `--force`. Heading correction is off: the sender's
//! heading is its own. Frames are timed by the sender's `/VMC/Ext/T` when it sends one
//! (so network jitter does not move them), otherwise by arrival
//! (`mocap_ingest::vmc::Timeline`).
//!
//! Not carried over: the sender's root translation. The recorder makes poses from
//! orientations, so the hips are placed by root motion from the feet (`contact`) or at
//! their rest position (`off`).
//!
//! `--raw` keeps the stand-in sensor stream with its identity calibration, so `mocap
//! resolve RAW --heading-correction off` solves it again (at another rate, say); without
//! `--heading-correction off` resolve would "correct" the sender's headings.

use super::{
    Display, Ended, RecordArgs, ended, frames_for, overdue, recorder_events, recorder_settings,
};
use anyhow::Context;
use mocap_core::skeleton::{Joint, Skeleton};
use mocap_ingest::vmc::{
    Timeline, VmcFrame, VmcReceiver, VmcReceiverConfig, VmcStats, stand_in_calibration,
    stand_in_heading, stand_in_readings, stand_in_root_motion,
};
use mocap_record::Recorder;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Every joint's world rotation as its stand-in's reading (also into the raw take, as an
/// orientation sample, so `resolve` can solve it again).
fn push(recorder: &mut Recorder, skeleton: &Skeleton, frame: &VmcFrame, time: f64) {
    for r in stand_in_readings(skeleton, frame) {
        recorder.push_sample(r.key, time, r.orientation, &r.sample);
    }
}

pub(super) fn run(args: &RecordArgs, port: u16, interrupted: &AtomicBool) -> anyhow::Result<Ended> {
    let receiver = VmcReceiver::start(VmcReceiverConfig::on_port(port))?;
    let skeleton = Skeleton::humanoid(args.height)?;
    let epoch = Instant::now();
    let mut timeline = Timeline::new(epoch);
    eprintln!(
        "listening for a VMC performer on UDP {}; the take starts with the first bone data",
        receiver.local_addr()
    );
    let mut display = Display::new();
    // The first frame decides frame 0.
    let (first, t0) = loop {
        if interrupted.load(Ordering::Relaxed) {
            display.finish();
            return Err(crate::cmd::Interrupted(
                "stopped before any VMC data arrived: nothing was recorded",
            )
            .into());
        }
        match receiver.receiver().recv_timeout(Duration::from_millis(50)) {
            Ok(f) => {
                if let Some(t) = timeline.time(f.host_time, f.sender_time) {
                    break (f, t);
                }
            }
            Err(e) if e.is_timeout() => {
                display.progress(&format!(
                    "waiting for VMC data | {}",
                    stats_text(&receiver.stats())
                ));
            }
            Err(_) => {
                anyhow::bail!("the VMC receiver stopped")
            }
        }
    };
    let frames = args.duration.map(|d| frames_for(d, args.fps));
    let mut settings = recorder_settings(args, skeleton.clone(), frames);
    settings.take_start = t0;
    settings.calibration = Some(stand_in_calibration(&skeleton));
    settings.heading = stand_in_heading();
    settings.root_motion = stand_in_root_motion(settings.root_motion);
    let mut recorder = Recorder::start(settings).context("cannot start the recorder")?;
    display.event(&format!(
        "recording: frame 0 is the first VMC frame from {} ({} of our bones sent)",
        first.from,
        Joint::ALL.iter().filter(|j| first.has(**j)).count()
    ));
    push(&mut recorder, &skeleton, &first, t0);
    recorder.end_frame();
    // Frame 0 is now, on the wall clock that decides whether a silent sender overran
    // `--duration`.
    let began = std::time::Instant::now();
    let (mut last_reading, mut silent) = (0.0f64, false);
    loop {
        if interrupted.load(Ordering::Relaxed) {
            break;
        }
        if overdue(args, 0.0, last_reading, began.elapsed().as_secs_f64()) {
            silent = true;
            break;
        }
        if let Ok(f) = receiver.receiver().recv_timeout(Duration::from_millis(50)) {
            last_reading = began.elapsed().as_secs_f64();
            if let Some(t) = timeline.time(f.host_time, f.sender_time) {
                push(&mut recorder, &skeleton, &f, t);
            }
            while let Ok(f) = receiver.receiver().try_recv() {
                if let Some(t) = timeline.time(f.host_time, f.sender_time) {
                    push(&mut recorder, &skeleton, &f, t);
                }
            }
        }
        recorder.end_frame();
        if let Some(outcome) = recorder_events(&mut recorder, &mut display)? {
            display.finish();
            report(&receiver.stats());
            return Ok(Ended::Done(outcome));
        }
        let p = recorder.progress();
        display.progress(&format!(
            "REC | {:.2} s | {} frames ({} on disk) | {}",
            p.frames as f64 / args.fps,
            p.frames,
            p.frames_safe,
            stats_text(&receiver.stats())
        ));
    }
    display.finish();
    report(&receiver.stats());
    let summary = recorder.finish()?;
    Ok(ended(args, silent, summary))
}

fn stats_text(s: &VmcStats) -> String {
    format!(
        "{} datagrams, {} frames, {} bones, errors {}, dropped {}",
        s.datagrams,
        s.frames,
        s.bones_seen,
        s.errors.total(),
        s.queue_dropped
    )
}

fn report(s: &VmcStats) {
    let errors: Vec<String> = s
        .errors
        .nonzero()
        .map(|(k, n)| format!("{} {n}", k.name()))
        .collect();
    eprintln!(
        "VMC: {} datagrams, {} frames, {} bone and {} root messages, {} bones we do not model, {} other messages, {} frames dropped{}",
        s.datagrams,
        s.frames,
        s.bone_messages,
        s.root_messages,
        s.ignored_bones,
        s.ignored_messages,
        s.queue_dropped,
        if errors.is_empty() {
            String::new()
        } else {
            format!("; rejected: {}", errors.join(", "))
        }
    );
}
