//! `mocap resolve RAW --out take.bvh|take.glb [--fps N] [--root-motion contact|off]
//! [--heading-correction body|off] [--smoothing adaptive|off]`: solve a raw take again,
//! with the recorded calibration (default), a fresh calibration from the poses at the
//! start of the raw stream (`--recalibrate`), another host filter for raw IMU sensors
//! (`--filter`), or other smoothing of fused sensors' readings (`--smoothing`).

use clap::Args;
use mocap_core::bvh::EulerOrder;
use mocap_core::fusion::FilterKind;
use mocap_core::fusion::smoothing::{SmoothingMode, SmoothingSettings};
use mocap_core::solve::{
    CalibrationSettings, HeadingMode, HeadingSettings, RootMotionMode, RootMotionSettings,
};
use mocap_record::{CalibrationChoice, ResolveOptions, Tail, resolve};
use std::path::PathBuf;

/// Arguments of `mocap resolve`.
#[derive(Args, Debug)]
pub struct ResolveArgs {
    /// The raw take (`mocap record --raw`).
    raw: PathBuf,
    /// The take to write: BVH, or glTF binary (skeleton, animation and the mannequin
    /// mesh) when it ends in `.glb`; `-` writes the BVH to standard output.
    #[arg(long)]
    out: PathBuf,
    /// Frame rate (default: the recorded one).
    #[arg(long, value_parser = crate::cmd::values::fps)]
    fps: Option<f64>,
    /// Rotation channel order (default: the recorded one).
    #[arg(long)]
    order: Option<EulerOrder>,
    /// Re-run this host filter on raw IMU samples (fused sensors are not affected).
    #[arg(long)]
    filter: Option<String>,
    /// Smooth fused sensors' readings again: `adaptive` or `off` (default: the
    /// orientations as they were smoothed live; raw sensors are not affected).
    #[arg(long)]
    smoothing: Option<SmoothingMode>,
    /// Calibrate again from the T-pose / ski pose at the start of the raw stream.
    #[arg(long)]
    recalibrate: bool,
    /// With --recalibrate: seconds from the first sample to the T-pose capture.
    #[arg(long, default_value_t = 3.0, requires = "recalibrate", value_parser = crate::cmd::values::non_negative_seconds)]
    countdown: f64,
    /// With --recalibrate: from the T-pose alone.
    #[arg(long, requires = "recalibrate")]
    t_pose_only: bool,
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
    /// Replace the output if it exists (by default an existing file is never overwritten).
    #[arg(long)]
    force: bool,
}

/// Runs `mocap resolve`.
pub fn run(args: ResolveArgs) -> anyhow::Result<()> {
    crate::cmd::end_cleanly_on_interrupt();
    // `-` is standard output (crate::cmd::OutputTarget).
    let target = crate::cmd::OutputTarget::of(&args.out);
    if args.order.is_some() && mocap_record::gltf_out::is_glb_path(&args.out) {
        return Err(crate::cmd::UsageError(
            "--order sets BVH rotation channels; a .glb stores quaternions: leave --order out"
                .into(),
        )
        .into());
    }
    let filter = args
        .filter
        .as_deref()
        .map(|name| {
            FilterKind::from_name(name).ok_or_else(|| {
                crate::cmd::UsageError(format!(
                    "unknown filter `{name}` (one of: complementary, kalman, madgwick, mahony, vqf)"
                ))
            })
        })
        .transpose()?;
    let calibration = if args.recalibrate {
        CalibrationChoice::Recalibrate(CalibrationSettings {
            countdown: args.countdown,
            second_pose: !args.t_pose_only,
            ..CalibrationSettings::default()
        })
    } else {
        CalibrationChoice::Recorded
    };
    let options = ResolveOptions {
        fps: args.fps,
        order: args.order,
        calibration,
        filter,
        smoothing: args.smoothing.map(|mode| SmoothingSettings {
            mode,
            ..SmoothingSettings::default()
        }),
        existing: target.existing(args.force),
        root_motion: RootMotionSettings {
            mode: args.root_motion,
            ..RootMotionSettings::default()
        },
        heading: HeadingSettings {
            mode: args.heading_correction,
            ..HeadingSettings::default()
        },
        acceleration_tilt: args.acceleration_tilt.on(),
        ..ResolveOptions::default()
    };
    let r = resolve(&args.raw, &target.path, &options)?;
    target.say(format_args!(
        "solved {} frames at {} fps ({:.2} s) into {}",
        r.frames,
        r.fps,
        r.frames.saturating_sub(1) as f64 / r.fps,
        target.name()
    ));
    for (key, joint, bursts) in &r.gyro_clipped {
        let who = joint.map_or_else(|| key.to_string(), |j| format!("{} ({key})", j.name()));
        eprintln!(
            "warning: {who}: the gyro reached its range {bursts} time(s) (the sensor turned \
             faster than it measures); each time its orientation was off for a few seconds, \
             until the filter levelled it and the heading correction found its heading from \
             the body (with --heading-correction off the heading stays off)"
        );
    }
    match r.tail {
        Some(Tail::Damaged { offset }) => eprintln!(
            "warning: the raw take is damaged at byte {offset} of its records; solved up to the last sample before it (nothing after the damage is read)"
        ),
        Some(Tail::Truncated { bytes }) => eprintln!(
            "note: the raw take's last record was cut short ({bytes} bytes ignored): the recording stopped mid-write; solved up to its last sample"
        ),
        None if !r.complete => eprintln!(
            "note: the raw take has no end record (the recording was cut short); solved up to its last sample"
        ),
        None => {}
    }
    Ok(())
}
