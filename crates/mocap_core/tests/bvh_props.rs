//! Property tests for the BVH reader and writer:
//!
//! - random hierarchies with random channel sets and orders round-trip through the
//!   writer (in their own orders and re-encoded in any order) to 1e-4°;
//! - the same clips printed in a deliberately messy way (mixed line ends, tabs and
//!   spaces, exponents, lower-case keywords) read back to the exact same numbers;
//! - random, truncated and mutated input never panics the reader.

use std::fmt::Write as _;

use glam::{DQuat, DVec3};
use mocap_core::bvh::{Bvh, BvhJoint, Channel, EulerOrder, WriteOptions};
use proptest::prelude::*;

fn angle_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.inverse() * b;
    2.0 * DVec3::new(d.x, d.y, d.z)
        .length()
        .atan2(d.w.abs())
        .to_degrees()
}

/// A joint before its clip is assembled: depth in the tree, channels, offset, end site.
#[derive(Clone, Debug)]
struct JointSpec {
    depth_step: usize,
    channels: Vec<Channel>,
    offset: [f64; 3],
    end_site: Option<[f64; 3]>,
    spaced_name: bool,
}

fn channel_set() -> impl Strategy<Value = Vec<Channel>> {
    (Just(Channel::ALL.to_vec()).prop_shuffle(), 0usize..=6).prop_map(|(all, n)| all[..n].to_vec())
}

fn coord() -> impl Strategy<Value = f64> {
    -100.0f64..100.0
}

fn joint_spec() -> impl Strategy<Value = JointSpec> {
    (
        0usize..4,
        channel_set(),
        [coord(), coord(), coord()],
        proptest::option::of([coord(), coord(), coord()]),
        proptest::bool::weighted(0.2),
    )
        .prop_map(
            |(depth_step, channels, offset, end_site, spaced_name)| JointSpec {
                depth_step,
                channels,
                offset,
                end_site,
                spaced_name,
            },
        )
}

/// A valid clip: depth-first joints, values in range for their channel kind.
fn clip() -> impl Strategy<Value = Bvh> {
    (
        proptest::collection::vec(joint_spec(), 1..10),
        0usize..5,
        1e-4f64..1.0,
    )
        .prop_flat_map(|(specs, frames, frame_time)| {
            let kinds: Vec<bool> = specs
                .iter()
                .flat_map(|s| s.channels.iter().map(|c| c.is_rotation()))
                .collect();
            let values = kinds
                .iter()
                .map(|&rot| {
                    if rot {
                        -400.0f64..400.0
                    } else {
                        -1000.0f64..1000.0
                    }
                })
                .collect::<Vec<_>>();
            let all = proptest::collection::vec(values, frames);
            (Just(specs), Just(frame_time), all)
        })
        .prop_map(|(specs, frame_time, frames)| {
            let mut joints: Vec<BvhJoint> = Vec::new();
            let mut depth: Vec<usize> = Vec::new();
            for (i, s) in specs.iter().enumerate() {
                let (parent, d) = if i == 0 {
                    (None, 0)
                } else {
                    // Depth 1 ..= previous depth + 1; parent is the latest joint one level up.
                    let d = 1 + s.depth_step.min(depth[i - 1]);
                    let p = (0..i).rev().find(|&k| depth[k] == d - 1).unwrap_or(0);
                    (Some(p), d)
                };
                depth.push(d);
                joints.push(BvhJoint {
                    name: if s.spaced_name {
                        format!("Joint {i}")
                    } else {
                        format!("j{i}")
                    },
                    parent,
                    offset: DVec3::from_array(s.offset),
                    channels: s.channels.clone(),
                    end_site: s.end_site.map(DVec3::from_array),
                });
            }
            let n = frames.len();
            let values = frames.into_iter().flatten().collect();
            Bvh::new(joints, frame_time, n, values).expect("the strategy builds valid clips")
        })
}

/// Same joints (names sanitised by the writer) and same motion, to 1e-4° and 1e-5 units.
fn assert_same_motion(a: &Bvh, b: &Bvh) -> Result<(), TestCaseError> {
    prop_assert_eq!(a.joints().len(), b.joints().len());
    prop_assert_eq!(a.frame_count(), b.frame_count());
    prop_assert_eq!(a.frame_time(), b.frame_time());
    for (x, y) in a.joints().iter().zip(b.joints()) {
        prop_assert_eq!(x.name.replace(' ', "_"), y.name.clone());
        prop_assert_eq!(x.parent, y.parent);
        prop_assert!(x.offset.abs_diff_eq(y.offset, 1e-6));
        prop_assert_eq!(x.end_site.is_some(), y.end_site.is_some());
        if let (Some(e), Some(f)) = (x.end_site, y.end_site) {
            prop_assert!(e.abs_diff_eq(f, 1e-6));
        }
    }
    for f in 0..a.frame_count() {
        for j in 0..a.joints().len() {
            let e = angle_deg(a.local_rotation(f, j), b.local_rotation(f, j));
            prop_assert!(e < 1e-4, "frame {} joint {}: {}°", f, j, e);
            let d = (a.local_translation(f, j) - b.local_translation(f, j))
                .abs()
                .max_element();
            prop_assert!(d < 1e-5, "frame {} joint {}: {}", f, j, d);
        }
    }
    Ok(())
}

/// Prints a clip the messy way real files do, with numbers that read back exactly.
fn messy_text(b: &Bvh, style: &[u8]) -> String {
    let mut k = 0usize;
    let mut pick = |n: u8| {
        k += 1;
        style[k % style.len()] % n
    };
    let mut out = String::new();
    let eol = |out: &mut String, pick: &mut dyn FnMut(u8) -> u8| {
        out.push_str(["\n", "\r\n", "\r"][pick(3) as usize]);
    };
    let num = |x: f64, p: u8| match p {
        0 => format!("{x}"),
        1 => format!("{x:e}"),
        _ => format!("{x:E}"),
    };
    out.push_str(if pick(2) == 0 {
        "HIERARCHY"
    } else {
        "hierarchy"
    });
    eol(&mut out, &mut pick);
    let joints = b.joints();
    let depth = |mut j: usize| {
        let mut d = 0;
        while let Some(p) = joints[j].parent {
            d += 1;
            j = p;
        }
        d
    };
    let mut open: Vec<usize> = Vec::new();
    for (i, j) in joints.iter().enumerate() {
        while open.last().is_some_and(|&t| Some(t) != j.parent) {
            open.pop();
            out.push('}');
            eol(&mut out, &mut pick);
        }
        let indent = |out: &mut String, d: usize, p: u8| {
            for _ in 0..d {
                out.push_str(if p == 0 { "\t" } else { "  " });
            }
        };
        let p = pick(2);
        indent(&mut out, depth(i), p);
        let _ = write!(out, "{} {}", if i == 0 { "ROOT" } else { "JOINT" }, j.name);
        eol(&mut out, &mut pick);
        out.push('{');
        eol(&mut out, &mut pick);
        let channels: Vec<&str> = j.channels.iter().map(|c| c.name()).collect();
        let offset = format!(
            "OFFSET {} {} {}",
            num(j.offset.x, pick(3)),
            num(j.offset.y, pick(3)),
            num(j.offset.z, pick(3))
        );
        let chans = format!(
            "CHANNELS {} {}",
            channels.len(),
            channels.join(if pick(2) == 0 { " " } else { "\t" })
        );
        // OFFSET and CHANNELS in either order.
        let (first, second) = if pick(2) == 0 {
            (offset, chans)
        } else {
            (chans, offset)
        };
        for l in [first, second] {
            indent(&mut out, depth(i) + 1, p);
            out.push_str(&l);
            eol(&mut out, &mut pick);
        }
        if let Some(e) = j.end_site {
            let _ = write!(
                out,
                "End Site {{ OFFSET {} {} {} }}",
                num(e.x, 0),
                num(e.y, 1),
                num(e.z, 2)
            );
            eol(&mut out, &mut pick);
        }
        open.push(i);
    }
    for _ in open {
        out.push('}');
        eol(&mut out, &mut pick);
    }
    let _ = write!(out, "MOTION");
    eol(&mut out, &mut pick);
    let _ = write!(out, "Frames: {}", b.frame_count());
    eol(&mut out, &mut pick);
    let _ = write!(out, "Frame Time: {}", num(b.frame_time(), pick(3)));
    // A clip without channels has empty frame lines, each only a line break: there a lone
    // CR followed by an LF would be one CRLF break, a file with a frame fewer. Plain LF
    // keeps every empty line a line.
    let motion_eol = |out: &mut String, pick: &mut dyn FnMut(u8) -> u8| {
        if b.channel_count() == 0 {
            out.push('\n');
        } else {
            eol(out, pick);
        }
    };
    motion_eol(&mut out, &mut pick);
    for f in 0..b.frame_count() {
        let fields: Vec<String> = b
            .frame(f)
            .unwrap()
            .iter()
            .map(|v| num(*v, pick(3)))
            .collect();
        out.push_str(&fields.join(if pick(2) == 0 { " " } else { "\t " }));
        motion_eol(&mut out, &mut pick);
    }
    out
}

fn order() -> impl Strategy<Value = Option<EulerOrder>> {
    proptest::option::of(proptest::sample::select(EulerOrder::ALL.to_vec()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn written_clips_read_back(b in clip(), order in order()) {
        let opts = WriteOptions { order, ..Default::default() };
        let text = b.to_bvh_string(&opts);
        let back = Bvh::parse(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        assert_same_motion(&b, &back)?;
        // Conventional layout (a joint other than the root without channels keeps none).
        for (i, j) in back.joints().iter().enumerate() {
            if i > 0 && b.joints()[i].channels.is_empty() {
                prop_assert!(j.channels.is_empty());
                continue;
            }
            let rot: Vec<_> = j.channels.iter().filter(|c| c.is_rotation()).collect();
            prop_assert_eq!(rot.len(), 3);
            if let Some(o) = order {
                prop_assert_eq!(&rot.iter().map(|c| c.axis()).collect::<Vec<_>>()[..], &o.axes()[..]);
            }
            if i == 0 {
                prop_assert_eq!(&j.channels[..3], &[Channel::Xposition, Channel::Yposition, Channel::Zposition][..]);
            }
        }
        // Writing what was read changes nothing.
        prop_assert_eq!(back.to_bvh_string(&WriteOptions::default()), back.to_bvh_string(&opts));
    }

    #[test]
    fn messy_text_reads_exactly(b in clip(), style in proptest::collection::vec(any::<u8>(), 1..64)) {
        let text = messy_text(&b, &style);
        let back = Bvh::parse(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text:?}")))?;
        prop_assert_eq!(back, b);
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = Bvh::parse(&bytes);
    }

    #[test]
    fn truncated_and_mutated_files_never_panic(
        b in clip(),
        cut in any::<prop::sample::Index>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..4),
        junk in proptest::sample::select(vec!["{", "}", "-", "e", "nan", " 1", "\n", "\r", "JOINT", "End Site", ":", "\u{ff}", "CHANNELS 9"]),
    ) {
        let text = b.to_bvh_string(&WriteOptions::default()).into_bytes();
        let truncated = &text[..cut.index(text.len() + 1)];
        if let Ok(read) = Bvh::parse(truncated) {
            let _ = read.to_bvh_string(&WriteOptions::default());
        }
        let mut mutated = text.clone();
        for (at, byte) in &edits {
            let i = at.index(mutated.len());
            match byte % 3 {
                0 => mutated[i] = *byte,
                1 => { mutated.remove(i); }
                _ => { mutated.splice(i..i, junk.bytes()); }
            }
            if mutated.is_empty() { break; }
        }
        if let Ok(read) = Bvh::parse(&mutated) {
            let again = Bvh::parse(read.to_bvh_string(&WriteOptions::default()));
            prop_assert!(again.is_ok(), "{:?}", again);
        }
    }
}

#[test]
fn frame_time_round_trips_every_integer_rate() {
    let root = BvhJoint {
        name: "Hips".into(),
        parent: None,
        offset: DVec3::ZERO,
        channels: vec![],
        end_site: None,
    };
    for fps in 1..=1000u32 {
        let b = Bvh::new(vec![root.clone()], 1.0 / fps as f64, 0, vec![]).unwrap();
        let back = Bvh::parse(b.to_bvh_string(&WriteOptions::default())).unwrap();
        assert_eq!(back.frame_time(), 1.0 / fps as f64);
        assert_eq!(back.fps().round() as u32, fps);
    }
}
