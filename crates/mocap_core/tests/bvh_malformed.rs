//! Every malformed-BVH fixture gives its expected error at its line; the quirky but
//! valid fixture reads with the right numbers.

use std::path::PathBuf;

use glam::DVec3;
use mocap_core::bvh::{Bvh, BvhError, Channel};

fn fixture(name: &str) -> Vec<u8> {
    let path: PathBuf = [env!("CARGO_MANIFEST_DIR"), "tests", "fixtures", "bvh", name]
        .iter()
        .collect();
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn s(x: &str) -> String {
    x.to_string()
}

#[test]
fn each_malformed_fixture_gives_its_error_and_line() {
    use BvhError::*;
    let cases: Vec<(&str, BvhError)> = vec![
        ("empty.bvh", Empty),
        ("whitespace_only.bvh", Empty),
        (
            "no_hierarchy_keyword.bvh",
            Unexpected {
                line: 1,
                expected: "HIERARCHY",
                found: s("ROOT"),
            },
        ),
        (
            "unknown_channel.bvh",
            UnknownChannel {
                line: 18,
                name: s("Wrotation"),
            },
        ),
        (
            "bad_channel_count.bvh",
            BadChannelCount {
                line: 5,
                found: s("7"),
            },
        ),
        (
            "channel_count_mismatch.bvh",
            ChannelCountMismatch {
                line: 9,
                declared: 3,
                found: 2,
            },
        ),
        (
            "duplicate_channel.bvh",
            DuplicateChannel {
                line: 18,
                channel: "Zrotation",
            },
        ),
        (
            "missing_close_brace.bvh",
            UnbalancedBraces { line: 24, open: 1 },
        ),
        (
            "extra_close_brace.bvh",
            UnbalancedBraces { line: 25, open: 0 },
        ),
        (
            "truncated_hierarchy.bvh",
            Truncated {
                line: 18,
                expected: "`}` closing the open joints",
            },
        ),
        (
            "truncated_motion_line.bvh",
            WrongValueCount {
                line: 29,
                expected: 12,
                found: 10,
            },
        ),
        (
            "missing_frames.bvh",
            FrameCountMismatch {
                line: 29,
                declared: 3,
                found: 2,
            },
        ),
        (
            "extra_frames.bvh",
            FrameCountMismatch {
                line: 29,
                declared: 1,
                found: 2,
            },
        ),
        (
            "wrong_value_count.bvh",
            WrongValueCount {
                line: 28,
                expected: 12,
                found: 13,
            },
        ),
        (
            "nan_value.bvh",
            NotFinite {
                line: 29,
                token: s("NaN"),
            },
        ),
        (
            "infinite_offset.bvh",
            NotFinite {
                line: 17,
                token: s("inf"),
            },
        ),
        (
            "bad_number.bvh",
            BadNumber {
                line: 29,
                token: s("-4.4.0"),
            },
        ),
        (
            "zero_frame_time.bvh",
            BadFrameTime {
                line: 27,
                token: s("0"),
            },
        ),
        (
            "negative_frame_count.bvh",
            BadFrameCount {
                line: 26,
                token: s("-2"),
            },
        ),
        (
            "missing_motion.bvh",
            Truncated {
                line: 24,
                expected: "MOTION",
            },
        ),
        (
            "missing_offset.bvh",
            MissingOffset {
                line: 13,
                joint: s("Chest"),
            },
        ),
        (
            "duplicate_joint_name.bvh",
            DuplicateJointName {
                line: 15,
                name: s("Chest"),
            },
        ),
        ("second_root.bvh", MultipleRoots { line: 25 }),
        (
            "repeated_offset.bvh",
            Repeated {
                line: 9,
                what: "OFFSET",
                joint: s("Chest"),
            },
        ),
        (
            "end_site_with_channels.bvh",
            Unexpected {
                line: 21,
                expected: "OFFSET inside End Site",
                found: s("CHANNELS"),
            },
        ),
        (
            "missing_joint_name.bvh",
            Unexpected {
                line: 15,
                expected: "a joint name after ROOT / JOINT",
                found: s("{"),
            },
        ),
        ("not_utf8.bvh", NotText { line: 15 }),
    ];
    for (name, want) in cases {
        let got = Bvh::parse(fixture(name));
        assert_eq!(got.as_ref().err(), Some(&want), "{name}");
        // What the user reads names the line.
        if let Some(line) = want.line() {
            let message = want.to_string();
            assert!(
                message.starts_with(&format!("line {line}: ")),
                "{name}: {message}"
            );
        }
    }
}

#[test]
fn the_valid_base_of_the_fixtures_reads() {
    let b = Bvh::parse(fixture("valid_minimal.bvh")).unwrap();
    assert_eq!(b.joints().len(), 3);
    assert_eq!(b.frame_count(), 2);
    assert_eq!(b.channel_count(), 12);
}

#[test]
fn quirky_but_valid_file_reads_exactly() {
    let b = Bvh::parse(fixture("quirks_ok.bvh")).unwrap();
    use Channel::*;
    let j = b.joints();
    assert_eq!(j.len(), 2);
    assert_eq!(j[0].offset, DVec3::new(1.0, 2.0, 3.0));
    assert_eq!(
        j[0].channels,
        vec![
            Zrotation, Xposition, Yrotation, Yposition, Xrotation, Zposition
        ]
    );
    assert_eq!(j[1].name, "Upper Body");
    assert_eq!(j[1].parent, Some(0));
    assert_eq!(j[1].offset, DVec3::new(0.0, 15.0, 0.0));
    assert_eq!(j[1].end_site, Some(DVec3::new(0.0, 0.5, 0.0)));
    assert_eq!(j[1].channels.len(), 6);
    assert_eq!(b.frame_count(), 2);
    assert_eq!(b.frame_time(), 8.3333e-3);
    assert_eq!(
        b.frame(0).unwrap(),
        &[
            90.0, 10.0, 0.0, 20.0, 0.0, 30.0, 45.0, 0.0, 0.0, 4.0, 5.0, 6.0
        ]
    );
    assert_eq!(
        b.frame(1).unwrap(),
        &[
            -90.0, -1.0, 0.5, -2.0, 1e-3, 3.0, 0.0, 0.0, 0.0, 0.25, -0.5, 7.0
        ]
    );
    // Position channels replace the OFFSET, interleaved or not.
    assert_eq!(b.local_translation(0, 0), DVec3::new(10.0, 20.0, 30.0));
    assert_eq!(b.local_translation(1, 1), DVec3::new(0.25, -0.5, 7.0));
}
