//! The BVH reader.
//!
//! Accepts what real files contain: keywords in any letter case, tabs or spaces, LF / CR /
//! CRLF line ends mixed in one file, OFFSET and CHANNELS in either order, 0 to 6 channels
//! in any order on any joint, `End Site` blocks, joint names with spaces (joined by one
//! space), numbers in any notation Rust reads (`.0083333`, `1e-3`, `+2`). One frame per
//! motion line; blank lines are skipped. It never panics: every problem is a
//! [`BvhError`] with its line number. The hierarchy is read with an explicit stack, so
//! deep nesting cannot overflow the call stack.
//!
//! ## Limits
//! The work a file causes is bounded by its size: joints may nest at most
//! [`MAX_DEPTH`] levels deep, every frame is a line of the file (a clip without channels
//! still needs one line break per frame, so `Frames: 1000000000000` in a 200-byte file
//! is refused), and no memory is reserved from a count the file declares before the
//! values are read.

use std::collections::HashSet;

use glam::DVec3;

use super::error::BvhError;
use super::lexer::{Lexer, Token, fields};
use super::model::{Bvh, BvhJoint, Channel};

/// How deep joints may nest: the root is level 1, so a chain of `MAX_DEPTH` joints is
/// the deepest hierarchy read. Real skeletons are 10 to 20 levels deep; the limit only
/// keeps deep-recursing consumers (scene graphs, other tools) safe from crafted files.
pub const MAX_DEPTH: usize = 1024;

/// Reads a BVH file from its bytes.
pub fn parse(input: &[u8]) -> Result<Bvh, BvhError> {
    if input.iter().all(|b| b.is_ascii_whitespace() || *b == 0x0b) {
        return Err(BvhError::Empty);
    }
    let mut p = Parser {
        lx: Lexer::new(input),
        joints: Vec::new(),
        names: HashSet::new(),
    };
    p.hierarchy()?;
    let (frame_count, frame_time) = p.motion_header()?;
    let Parser { lx, joints, .. } = p;
    let channel_count: usize = joints.iter().map(|j| j.channels.len()).sum();
    let values = motion_values(lx, channel_count, frame_count)?;
    Bvh::new(joints, frame_time, frame_count, values).map_err(BvhError::Invalid)
}

struct Parser<'a> {
    lx: Lexer<'a>,
    joints: Vec<BvhJoint>,
    names: HashSet<String>,
}

/// What is known about a joint while its braces are open.
struct Open {
    index: usize,
    has_offset: bool,
    has_channels: bool,
    has_end_site: bool,
}

fn is(token: &Token, keyword: &str) -> bool {
    token.text.eq_ignore_ascii_case(keyword)
}

fn is_keyword(token: &Token) -> bool {
    [
        "{",
        "}",
        "ROOT",
        "JOINT",
        "End",
        "OFFSET",
        "CHANNELS",
        "MOTION",
        "HIERARCHY",
    ]
    .iter()
    .any(|k| is(token, k))
}

fn number(token: Token) -> Result<f64, BvhError> {
    let v: f64 = token.text.parse().map_err(|_| BvhError::BadNumber {
        line: token.line,
        token: token.text.to_string(),
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(BvhError::NotFinite {
            line: token.line,
            token: token.text.to_string(),
        })
    }
}

impl<'a> Parser<'a> {
    fn next_or(&mut self, expected: &'static str) -> Result<Token<'a>, BvhError> {
        self.lx.next()?.ok_or(BvhError::Truncated {
            line: self.lx.eof_line(),
            expected,
        })
    }

    fn expect(&mut self, keyword: &'static str, expected: &'static str) -> Result<(), BvhError> {
        let t = self.next_or(expected)?;
        if is(&t, keyword) {
            Ok(())
        } else {
            Err(BvhError::Unexpected {
                line: t.line,
                expected,
                found: t.text.to_string(),
            })
        }
    }

    fn vector(&mut self, expected: &'static str) -> Result<DVec3, BvhError> {
        let mut v = [0.0; 3];
        for c in &mut v {
            let t = self.next_or(expected)?;
            if is_keyword(&t) {
                return Err(BvhError::Unexpected {
                    line: t.line,
                    expected,
                    found: t.text.to_string(),
                });
            }
            *c = number(t)?;
        }
        Ok(DVec3::from_array(v))
    }

    /// `name {` after ROOT / JOINT; pushes the joint.
    fn joint_head(&mut self, keyword_line: usize, parent: Option<usize>) -> Result<Open, BvhError> {
        let mut words: Vec<&str> = Vec::new();
        let mut brace = false;
        while let Some(t) = self.lx.next_on_line()? {
            if t.text == "{" {
                brace = true;
                break;
            }
            if t.text == "}" {
                return Err(BvhError::Unexpected {
                    line: t.line,
                    expected: "a joint name",
                    found: t.text.to_string(),
                });
            }
            words.push(t.text);
        }
        if words.is_empty() {
            let found = match self.lx.next()? {
                Some(t) => t.text.to_string(),
                None => "the end of the file".to_string(),
            };
            return Err(BvhError::Unexpected {
                line: keyword_line,
                expected: "a joint name after ROOT / JOINT",
                found,
            });
        }
        let name = words.join(" ");
        if !self.names.insert(name.clone()) {
            return Err(BvhError::DuplicateJointName {
                line: keyword_line,
                name,
            });
        }
        if !brace {
            self.expect("{", "`{` after the joint name")?;
        }
        self.joints.push(BvhJoint {
            name,
            parent,
            offset: DVec3::ZERO,
            channels: Vec::new(),
            end_site: None,
        });
        Ok(Open {
            index: self.joints.len() - 1,
            has_offset: false,
            has_channels: false,
            has_end_site: false,
        })
    }

    fn channels(&mut self, line: usize, joint: usize) -> Result<(), BvhError> {
        let t = self.next_or("the number of channels")?;
        let declared = match t.text.parse::<usize>() {
            Ok(n) if n <= 6 => n,
            _ => {
                return Err(BvhError::BadChannelCount {
                    line: t.line,
                    found: t.text.to_string(),
                });
            }
        };
        let mut channels = Vec::with_capacity(declared);
        for found in 0..declared {
            let t = self.next_or("a channel name")?;
            if is_keyword(&t) {
                return Err(BvhError::ChannelCountMismatch {
                    line,
                    declared,
                    found,
                });
            }
            let c = Channel::from_name(t.text).ok_or_else(|| BvhError::UnknownChannel {
                line: t.line,
                name: t.text.to_string(),
            })?;
            if channels.contains(&c) {
                return Err(BvhError::DuplicateChannel {
                    line: t.line,
                    channel: c.name(),
                });
            }
            channels.push(c);
        }
        self.joints[joint].channels = channels;
        Ok(())
    }

    fn end_site(&mut self) -> Result<DVec3, BvhError> {
        self.expect("Site", "`Site` after `End`")?;
        self.expect("{", "`{` after End Site")?;
        self.expect("OFFSET", "OFFSET inside End Site")?;
        let v = self.vector("three OFFSET numbers")?;
        self.expect("}", "`}` closing End Site")?;
        Ok(v)
    }

    fn hierarchy(&mut self) -> Result<(), BvhError> {
        self.expect("HIERARCHY", "HIERARCHY")?;
        let root = self.next_or("ROOT")?;
        if !is(&root, "ROOT") {
            return Err(BvhError::Unexpected {
                line: root.line,
                expected: "ROOT",
                found: root.text.to_string(),
            });
        }
        let mut stack = vec![self.joint_head(root.line, None)?];
        while let Some(top) = stack.last_mut() {
            let joint = top.index;
            let t = self.lx.next()?.ok_or(BvhError::Truncated {
                line: self.lx.eof_line(),
                expected: "`}` closing the open joints",
            })?;
            if is(&t, "OFFSET") {
                if top.has_offset {
                    return Err(self.repeated(t.line, "OFFSET", joint));
                }
                top.has_offset = true;
                self.joints[joint].offset = self.vector("three OFFSET numbers")?;
            } else if is(&t, "CHANNELS") {
                if top.has_channels {
                    return Err(self.repeated(t.line, "CHANNELS", joint));
                }
                top.has_channels = true;
                self.channels(t.line, joint)?;
            } else if is(&t, "End") {
                if top.has_end_site {
                    return Err(self.repeated(t.line, "End Site", joint));
                }
                top.has_end_site = true;
                self.joints[joint].end_site = Some(self.end_site()?);
            } else if is(&t, "JOINT") {
                if stack.len() >= MAX_DEPTH {
                    return Err(BvhError::TooDeep {
                        line: t.line,
                        limit: MAX_DEPTH,
                    });
                }
                let open = self.joint_head(t.line, Some(joint))?;
                stack.push(open);
            } else if t.text == "}" {
                if !top.has_offset {
                    return Err(BvhError::MissingOffset {
                        line: t.line,
                        joint: self.joints[joint].name.clone(),
                    });
                }
                stack.pop();
            } else if is(&t, "MOTION") {
                return Err(BvhError::UnbalancedBraces {
                    line: t.line,
                    open: stack.len(),
                });
            } else {
                return Err(BvhError::Unexpected {
                    line: t.line,
                    expected: "OFFSET, CHANNELS, JOINT, End Site or `}`",
                    found: t.text.to_string(),
                });
            }
        }
        let t = self.next_or("MOTION")?;
        if is(&t, "MOTION") {
            Ok(())
        } else if is(&t, "ROOT") {
            Err(BvhError::MultipleRoots { line: t.line })
        } else if t.text == "}" {
            Err(BvhError::UnbalancedBraces {
                line: t.line,
                open: 0,
            })
        } else {
            Err(BvhError::Unexpected {
                line: t.line,
                expected: "MOTION",
                found: t.text.to_string(),
            })
        }
    }

    fn repeated(&self, line: usize, what: &'static str, joint: usize) -> BvhError {
        BvhError::Repeated {
            line,
            what,
            joint: self.joints[joint].name.clone(),
        }
    }

    /// Reads `label: value` where the label is one or more words (`Frame Time`), the
    /// colon may be glued to either side, and the value may be glued to the colon.
    fn labelled(
        &mut self,
        label: &'static str,
        expected: &'static str,
    ) -> Result<Token<'a>, BvhError> {
        let mut seen = String::new();
        let mut first_line = None;
        for _ in 0..4 {
            let t = self.next_or(expected)?;
            first_line.get_or_insert(t.line);
            if let Some(colon) = t.text.find(':') {
                seen.push_str(&t.text[..colon]);
                if !seen.eq_ignore_ascii_case(label) {
                    break;
                }
                let after = &t.text[colon + 1..];
                if !after.is_empty() {
                    return Ok(Token {
                        text: after,
                        line: t.line,
                    });
                }
                return self.lx.next_on_line()?.ok_or(BvhError::Unexpected {
                    line: t.line,
                    expected,
                    found: "the end of the line".to_string(),
                });
            }
            seen.push_str(t.text);
        }
        Err(BvhError::Unexpected {
            line: first_line.unwrap_or(self.lx.line()),
            expected,
            found: seen,
        })
    }

    fn motion_header(&mut self) -> Result<(usize, f64), BvhError> {
        let t = self.labelled("Frames", "`Frames:` and the number of frames")?;
        let frames = t
            .text
            .parse::<usize>()
            .map_err(|_| BvhError::BadFrameCount {
                line: t.line,
                token: t.text.to_string(),
            })?;
        let t = self.labelled("FrameTime", "`Frame Time:` and the seconds per frame")?;
        let bad = || BvhError::BadFrameTime {
            line: t.line,
            token: t.text.to_string(),
        };
        let dt: f64 = t.text.parse().map_err(|_| bad())?;
        if !super::model::frame_time_is_usable(dt) {
            return Err(bad());
        }
        Ok((frames, dt))
    }
}

/// Reads the motion lines after `Frame Time:`.
fn motion_values(lx: Lexer, channels: usize, declared: usize) -> Result<Vec<f64>, BvhError> {
    let mut lines = lx.remaining_lines()?;
    // Without channels every frame is an empty line, so the frame count cannot be checked
    // against lines of values; it must still be backed by the file: at least one line
    // break (CR or LF, each counted) per frame after the `Frame Time:` line.
    let breaks = lines.breaks_left();
    // Never trust the declared count for memory: cap the reservation.
    let mut values = Vec::with_capacity(declared.saturating_mul(channels).min(1 << 16));
    let mut found = 0usize;
    // Where missing frames are reported: the last frame line (or the Frame Time line).
    let mut last_line = lines.line().saturating_sub(1).max(1);
    for (line, text) in lines.by_ref() {
        let mut fields = fields(text).peekable();
        if fields.peek().is_none() {
            continue;
        }
        last_line = line;
        found += 1;
        if found > declared {
            return Err(BvhError::FrameCountMismatch {
                line,
                declared,
                found,
            });
        }
        let mut n = 0usize;
        for f in fields {
            n += 1;
            if n > channels {
                continue;
            }
            let text = std::str::from_utf8(f).map_err(|_| BvhError::NotText { line })?;
            values.push(number(Token { text, line })?);
        }
        if n != channels {
            return Err(BvhError::WrongValueCount {
                line,
                expected: channels,
                found: n,
            });
        }
    }
    if channels == 0 && declared > breaks {
        return Err(BvhError::FrameCountMismatch {
            line: last_line,
            declared,
            found: breaks,
        });
    }
    if found < declared && channels > 0 {
        return Err(BvhError::FrameCountMismatch {
            line: last_line,
            declared,
            found,
        });
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Spine\n\t{\n\t\tOFFSET 0 1 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 1 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 10 20 30 0 0 90\n4 5 6 0 0 0 1 2 3\n";

    #[test]
    fn reads_a_small_file() {
        let b = parse(SMALL.as_bytes()).unwrap();
        assert_eq!(b.joints().len(), 2);
        assert_eq!(b.joints()[1].name, "Spine");
        assert_eq!(b.joints()[1].end_site, Some(DVec3::Y));
        assert_eq!(b.frame_count(), 2);
        assert_eq!(b.frame_time(), 0.5);
        assert_eq!(
            b.frame(1).unwrap(),
            &[4.0, 5.0, 6.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
        );
    }

    #[test]
    fn labels_may_be_glued_or_spaced() {
        for header in [
            "Frames: 2\nFrame Time: 0.5",
            "Frames:2\nFrame Time:0.5",
            "frames : 2\nFRAME TIME : .5",
            "Frames:\t2\r\nFrame  Time:\t5e-1",
        ] {
            let text = SMALL.replace("Frames: 2\nFrame Time: 0.5", header);
            let b = parse(text.as_bytes()).unwrap_or_else(|e| panic!("{header:?}: {e}"));
            assert_eq!((b.frame_count(), b.frame_time()), (2, 0.5));
        }
    }

    #[test]
    fn frame_times_outside_the_usable_range_are_refused_with_their_line() {
        for (dt, ok) in [
            ("1e-300", false),
            ("1e300", false),
            ("0.000009", false),
            ("3601", false),
            ("0.00001", true),
            ("3600", true),
        ] {
            let text = SMALL.replace("Frame Time: 0.5", &format!("Frame Time: {dt}"));
            match parse(text.as_bytes()) {
                Ok(b) => assert!(ok, "{dt} accepted as {}", b.frame_time()),
                Err(e) => {
                    assert!(!ok, "{dt}: {e}");
                    assert!(
                        matches!(e, BvhError::BadFrameTime { line: 18, .. }),
                        "{dt}: {e}"
                    );
                    assert!(e.to_string().contains("between 0.00001 and 3600"), "{e}");
                }
            }
        }
    }

    #[test]
    fn names_with_spaces_and_glued_braces() {
        let text = SMALL
            .replace("ROOT Hips\n{", "ROOT My Hips{")
            .replace("End Site\n\t\t{", "End Site{");
        let b = parse(text.as_bytes()).unwrap();
        assert_eq!(b.joints()[0].name, "My Hips");
    }

    #[test]
    fn errors_carry_lines() {
        let text = SMALL.replace(
            "Xrotation Yrotation\n\tJOINT",
            "Xrotation Wrotation\n\tJOINT",
        );
        assert_eq!(
            parse(text.as_bytes()),
            Err(BvhError::UnknownChannel {
                line: 5,
                name: "Wrotation".into()
            })
        );
        assert_eq!(parse(b" \r\n\t"), Err(BvhError::Empty));
        let cut = &SMALL[..SMALL.find("End Site").unwrap()];
        assert!(matches!(
            parse(cut.as_bytes()),
            Err(BvhError::Truncated { line: 10, .. })
        ));
    }
}
