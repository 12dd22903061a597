//! The BVH writer: conventional output any reader accepts.
//!
//! - the channel layout of [`Bvh::to_conventional`]: position + three rotations on the
//!   root, three rotations on every other joint;
//! - one tab per nesting level up to [`MAX_INDENT`] tabs (deeper levels stay at that
//!   indentation, so the output stays linear in the clip's size however deep it nests;
//!   readers ignore indentation), LF line ends, a final LF, one frame per line with values
//!   separated by single spaces;
//! - numbers in fixed-point with [`WriteOptions::decimals`] digits (6 by default:
//!   1e-6° and 1e-6 file units), never exponents, no negative zero; offsets with at least
//!   [`OFFSET_DECIMALS`] (the skeleton is a few lines: rounding it to save space would
//!   only bend it, `--decimals 0` in metres to a body of zero-length bones);
//! - `Frame Time` as the shortest decimal that reads back to the same f64, so
//!   `1 / fps` round-trips exactly (Rust prints floats without exponents).

use std::fmt::Write as _;
use std::io;

use super::euler::EulerOrder;
use super::model::Bvh;

/// The fewest digits after the decimal point an OFFSET is written with, whatever
/// [`WriteOptions::decimals`] says.
pub const OFFSET_DECIMALS: usize = 6;

/// The most tabs a line is indented by.
pub const MAX_INDENT: usize = 32;

/// How [`write`] formats a clip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WriteOptions {
    /// Re-encode every joint's rotation in this order; `None` keeps each joint's own.
    pub order: Option<EulerOrder>,
    /// Digits after the decimal point for channel values (at most 15); offsets get at
    /// least [`OFFSET_DECIMALS`].
    pub decimals: usize,
}

impl Default for WriteOptions {
    /// Each joint's own order, 6 decimals.
    fn default() -> Self {
        WriteOptions {
            order: None,
            decimals: 6,
        }
    }
}

/// The clip as BVH text.
pub fn to_string(bvh: &Bvh, options: &WriteOptions) -> String {
    let bvh = bvh.to_conventional(options.order);
    let decimals = options.decimals.min(15);
    let offset_decimals = decimals.max(OFFSET_DECIMALS);
    let mut out = String::with_capacity(64 * bvh.joints().len() + 12 * bvh.values().len());
    out.push_str("HIERARCHY\n");
    let mut depth = 0usize;
    let joints = bvh.joints();
    // Nesting depth of every joint (0 for the root), in one pass: parents come first.
    let mut depths: Vec<usize> = Vec::with_capacity(joints.len());
    for (i, j) in joints.iter().enumerate() {
        let own_depth = j.parent.map_or(0, |p| depths[p] + 1);
        depths.push(own_depth);
        // Close the joints that are not ancestors of this one.
        while depth > own_depth {
            depth -= 1;
            line(&mut out, depth, "}");
        }
        let keyword = if i == 0 { "ROOT" } else { "JOINT" };
        line(&mut out, depth, &format!("{keyword} {}", j.name));
        line(&mut out, depth, "{");
        depth += 1;
        line(
            &mut out,
            depth,
            &format!("OFFSET {}", vector(j.offset.to_array(), offset_decimals)),
        );
        let names: Vec<&str> = j.channels.iter().map(|c| c.name()).collect();
        line(
            &mut out,
            depth,
            &format!("CHANNELS {} {}", j.channels.len(), names.join(" ")),
        );
        if let Some(end) = j.end_site {
            line(&mut out, depth, "End Site");
            line(&mut out, depth, "{");
            line(
                &mut out,
                depth + 1,
                &format!("OFFSET {}", vector(end.to_array(), offset_decimals)),
            );
            line(&mut out, depth, "}");
        }
    }
    while depth > 0 {
        depth -= 1;
        line(&mut out, depth, "}");
    }
    out.push_str("MOTION\n");
    let _ = writeln!(out, "Frames: {}", bvh.frame_count());
    let _ = writeln!(out, "Frame Time: {}", bvh.frame_time());
    for f in 0..bvh.frame_count() {
        for (k, v) in bvh.frame(f).unwrap_or(&[]).iter().enumerate() {
            if k > 0 {
                out.push(' ');
            }
            push_number(&mut out, *v, decimals);
        }
        out.push('\n');
    }
    out
}

/// Writes the clip as BVH text.
pub fn write(bvh: &Bvh, options: &WriteOptions, mut w: impl io::Write) -> io::Result<()> {
    w.write_all(to_string(bvh, options).as_bytes())
}

fn line(out: &mut String, depth: usize, text: &str) {
    for _ in 0..depth.min(MAX_INDENT) {
        out.push('\t');
    }
    out.push_str(text);
    out.push('\n');
}

fn vector(v: [f64; 3], decimals: usize) -> String {
    let mut s = String::new();
    for (k, x) in v.iter().enumerate() {
        if k > 0 {
            s.push(' ');
        }
        push_number(&mut s, *x, decimals);
    }
    s
}

/// Fixed-point, no exponent, and `0.000` rather than `-0.000`.
fn push_number(out: &mut String, v: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[start..].starts_with('-') && out[start + 1..].bytes().all(|b| b == b'0' || b == b'.') {
        out.remove(start);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn few_decimals_round_the_motion_but_not_the_skeleton() {
        let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0.954321 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 0.123456 0.01\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 0.25 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n0.4 0.96 0 12.6 0 0 30.4 0 0\n";
        let bvh = crate::bvh::parse::parse(text.as_bytes()).unwrap();
        let out = to_string(
            &bvh,
            &WriteOptions {
                order: None,
                decimals: 0,
            },
        );
        let back = crate::bvh::parse::parse(out.as_bytes()).unwrap();
        for (a, b) in bvh.joints().iter().zip(back.joints()) {
            assert_eq!(a.offset, b.offset, "{out}");
            assert_eq!(a.end_site, b.end_site, "{out}");
        }
        assert!(out.contains("OFFSET 0.000000 0.954321 0.000000"), "{out}");
        assert!(out.ends_with("0 1 0 13 0 0 30 0 0\n"), "{out}");
    }

    #[test]
    fn numbers_are_fixed_point() {
        let mut s = String::new();
        push_number(&mut s, -0.0000001, 6);
        s.push(' ');
        push_number(&mut s, 1e-20, 6);
        s.push(' ');
        push_number(&mut s, -12345678.9, 3);
        s.push(' ');
        push_number(&mut s, 1e21, 2);
        assert_eq!(
            s,
            "0.000000 0.000000 -12345678.900 1000000000000000000000.00"
        );
        assert_eq!(format!("{}", 1.0f64 / 120.0), "0.008333333333333333");
        assert_eq!(format!("{}", 1e-7f64), "0.0000001");
    }
}
