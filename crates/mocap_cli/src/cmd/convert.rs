//! `mocap convert IN.bvh OUT.bvh [--skeleton canonical|source] [--order ZXY] [--fps N]`:
//! read a BVH clip, optionally retarget it onto the canonical humanoid and/or resample it,
//! and write it back as conventional BVH (tabs, LF, fixed decimals).
//!
//! - `--skeleton source` (default) keeps the file's hierarchy; `--order` re-encodes every
//!   joint's rotation in one order, otherwise each joint keeps its own.
//! - `--skeleton canonical` maps the joints by name (`--names`, else detected), retargets
//!   the motion so every segment keeps its world orientation relative to the T-pose, and
//!   writes the canonical skeleton (`--height` metres tall, rotations in `--order`, ZXY by
//!   default).
//! - `--fps N` resamples by slerp between neighbouring frames.
//! - An output ending in `.glb` (any case) is written as glTF binary
//!   (`mocap_record::gltf_out`) after the options above: nodes named as the joints,
//!   rest offsets times `--metres-per-unit`, one animation; with the mannequin mesh when
//!   the hierarchy is canonical (`--skeleton canonical`), unless `--no-mesh`. `--order`
//!   and `--decimals` are refused for a `.glb` (it stores quaternions as binary floats),
//!   as are options that would do nothing elsewhere (`--names` and `--height` without
//!   `--skeleton canonical`, `--metres-per-unit` and `--no-mesh` for a BVH).

use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::{Args, ValueEnum};
use mocap_core::bvh::{self, Bvh, EulerOrder, NamePreset, WriteOptions};
use mocap_core::skeleton::{Joint, Skeleton};
use mocap_record::gltf_out::{self, GlbOptions};

/// Which hierarchy the output has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SkeletonChoice {
    /// The input file's own joints.
    Source,
    /// The canonical humanoid (Hips, Spine, …, LeftUpperArm, …), retargeted.
    Canonical,
}

/// Arguments of `mocap convert`.
#[derive(Args)]
pub struct ConvertArgs {
    /// BVH file to read.
    input: PathBuf,
    /// File to write: BVH, or glTF binary when it ends in `.glb`.
    output: PathBuf,
    /// Output hierarchy: the input's own (`source`) or the canonical humanoid.
    #[arg(long, value_enum, default_value_t = SkeletonChoice::Source)]
    skeleton: SkeletonChoice,
    /// Rotation order written for every joint: XYZ, XZY, YXZ, YZX, ZXY or ZYX [default:
    /// each joint's own for `source`, ZXY for `canonical`]. BVH output only (refused
    /// for a `.glb`, which stores quaternions).
    #[arg(long)]
    order: Option<EulerOrder>,
    /// Resample to this many frames per second (slerp between neighbouring frames).
    #[arg(long, value_parser = crate::cmd::values::fps)]
    fps: Option<f64>,
    /// Joint-name preset for `--skeleton canonical`: cmu-joints, cmu-segments, mixamo,
    /// vrm, blender, unreal or rigged-figure [default: detected from the names].
    #[arg(long)]
    names: Option<NamePreset>,
    /// Stature of the canonical skeleton, metres (`--skeleton canonical`) [default: 1.75].
    #[arg(long, value_parser = crate::cmd::values::stature)]
    height: Option<f32>,
    /// Digits after the decimal point of the motion's values (BVH only; the skeleton's
    /// offsets keep at least 6) [default: 6].
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=15))]
    decimals: Option<u8>,
    /// Replace the output if it exists (by default an existing file is never overwritten).
    #[arg(long)]
    force: bool,
    /// For a `.glb`: metres per length unit of the written hierarchy (1 for bevy_mocap's
    /// BVH files and `--skeleton canonical`; about 0.0564 for CMU files with `source`)
    /// [default: 1].
    #[arg(long, value_parser = metres_per_unit)]
    metres_per_unit: Option<f64>,
    /// For a `.glb`: leave the mannequin mesh out (skeleton and animation only).
    #[arg(long)]
    no_mesh: bool,
}

fn metres_per_unit(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of metres")),
    }
}

/// Runs `mocap convert`.
pub fn run(mut args: ConvertArgs) -> anyhow::Result<()> {
    crate::cmd::end_cleanly_on_interrupt();
    // `-` is stdout (crate::cmd::OutputTarget).
    let target = crate::cmd::OutputTarget::of(&args.output);
    args.output = target.path.clone();
    let info = |line: std::fmt::Arguments<'_>| target.say(line);
    let existing = target.existing(args.force);
    let glb = mocap_record::gltf_out::is_glb_path(&args.output);
    if glb && args.order.is_some() {
        return Err(crate::cmd::UsageError(
            "--order sets BVH rotation channels; a .glb stores quaternions: leave --order out"
                .into(),
        )
        .into());
    }
    // Options that would do nothing here are refused, not ignored.
    let source = args.skeleton == SkeletonChoice::Source;
    for (given, option, why) in [
        (
            source && args.names.is_some(),
            "--names",
            "it maps joints onto --skeleton canonical",
        ),
        (
            source && args.height.is_some(),
            "--height",
            "it sizes --skeleton canonical",
        ),
        (
            !glb && args.metres_per_unit.is_some(),
            "--metres-per-unit",
            "it scales a .glb output",
        ),
        (!glb && args.no_mesh, "--no-mesh", "it is for a .glb output"),
        (
            glb && args.decimals.is_some(),
            "--decimals",
            "it rounds BVH text; a .glb stores binary floats",
        ),
    ] {
        if given {
            return Err(crate::cmd::UsageError(format!(
                "{option} does nothing here: {why}; leave it out"
            ))
            .into());
        }
    }
    mocap_record::files::check_paths(
        &[("BVH", &args.input)],
        &[mocap_record::files::Output {
            role: "the output",
            path: &args.output,
            existing: Some(existing),
        }],
    )?;
    let input = args.input.display();
    let bytes = std::fs::read(&args.input).with_context(|| format!("cannot read {input}"))?;
    let source = Bvh::parse(&bytes).with_context(|| format!("{input} is not a valid BVH file"))?;
    info(format_args!(
        "read {input}: {} joints, {} frames at {:.3} fps",
        source.joints().len(),
        source.frame_count(),
        source.fps()
    ));
    let decimals = usize::from(args.decimals.unwrap_or(6));
    let (clip, order) = match args.skeleton {
        SkeletonChoice::Source => {
            let clip = match args.fps {
                Some(fps) => source.resample(fps)?,
                None => source,
            };
            (clip, args.order)
        }
        SkeletonChoice::Canonical => (canonical(&args, &source, &info)?, None),
    };
    let (bytes, note) = if glb {
        let options = GlbOptions {
            metres_per_unit: args.metres_per_unit.unwrap_or(1.0),
            mesh: !args.no_mesh,
        };
        let bytes = gltf_out::bvh_to_glb(&clip, &options)
            .with_context(|| format!("cannot write {}", target.name()))?;
        let mesh = options.mesh && gltf_out::is_canonical_hierarchy(&clip);
        let note = if mesh {
            " (glTF binary, with the mannequin mesh)"
        } else {
            " (glTF binary, skeleton only)"
        };
        (bytes, note)
    } else {
        let text = clip.to_bvh_string(&WriteOptions { order, decimals });
        (text.into_bytes(), "")
    };
    mocap_record::files::write_atomically(&args.output, existing, &bytes)
        .with_context(|| format!("cannot write {}", target.name()))?;
    info(format_args!(
        "wrote {}: {} joints, {} frames at {:.3} fps{note}",
        target.name(),
        clip.joints().len(),
        clip.frame_count(),
        clip.fps()
    ));
    Ok(())
}

/// Retargets (and resamples) onto the canonical skeleton.
fn canonical(
    args: &ConvertArgs,
    source: &Bvh,
    info: &dyn Fn(std::fmt::Arguments<'_>),
) -> anyhow::Result<Bvh> {
    let preset = match args.names {
        Some(p) => p,
        None => NamePreset::detect(source).ok_or_else(|| {
            anyhow!(
                "cannot tell which naming {} uses; pass --names cmu-joints, cmu-segments, mixamo, vrm, blender, unreal or rigged-figure",
                args.input.display()
            )
        })?,
    };
    let map = preset.map(source);
    let unmapped: Vec<&str> = Joint::ALL
        .iter()
        .filter(|j| map.get(**j).is_none())
        .map(|j| j.name())
        .collect();
    info(format_args!(
        "joint names: {preset}, {} of {} canonical joints found",
        map.mapped_count(),
        Joint::COUNT
    ));
    if !unmapped.is_empty() {
        eprintln!(
            "warning: no source joint for {} (they follow their parents)",
            unmapped.join(", ")
        );
    }
    let body = Skeleton::humanoid(args.height.unwrap_or(1.75))?;
    let mut clip = bvh::retarget(source, map, &body)?;
    if let Some(fps) = args.fps {
        clip = clip.resample(fps)?;
    }
    Ok(bvh::from_pose_clip(
        &body,
        &clip,
        args.order.unwrap_or(EulerOrder::ZXY),
    ))
}
