//! [`BvhError`]: everything that can be wrong with a BVH file, with its line number.
//!
//! Lines count from 1; a line ends at LF, CR or CRLF.

use super::model::InvalidBvh;

/// Why a BVH file could not be read. Every variant except [`BvhError::Empty`] and
/// [`BvhError::Invalid`] names the line where the problem was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BvhError {
    /// The file is empty or only whitespace.
    #[error("the file is empty")]
    Empty,
    /// The bytes of a token are not UTF-8 text.
    #[error("line {line}: not UTF-8 text")]
    NotText {
        /// Line number.
        line: usize,
    },
    /// A keyword, name or number was expected and something else was found.
    #[error("line {line}: expected {expected}, found `{found}`")]
    Unexpected {
        /// Line number.
        line: usize,
        /// What the reader was looking for.
        expected: &'static str,
        /// What it found.
        found: String,
    },
    /// The file ends before it is complete.
    #[error("line {line}: the file ends early (truncated?): expected {expected}")]
    Truncated {
        /// Last line of the file.
        line: usize,
        /// What the reader was looking for.
        expected: &'static str,
    },
    /// `MOTION` while joints are still open, or a `}` with nothing open.
    #[error("line {line}: unbalanced braces: {}", brace_detail(*open))]
    UnbalancedBraces {
        /// Line number.
        line: usize,
        /// How many `{` were still open (0: a `}` too many).
        open: usize,
    },
    /// A channel name that is not one of the six BVH channels.
    #[error(
        "line {line}: unknown channel `{name}` (expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)"
    )]
    UnknownChannel {
        /// Line number.
        line: usize,
        /// The name found.
        name: String,
    },
    /// The number after `CHANNELS` is not a count from 0 to 6.
    #[error("line {line}: CHANNELS count must be 0 to 6, found `{found}`")]
    BadChannelCount {
        /// Line number.
        line: usize,
        /// The token found.
        found: String,
    },
    /// Fewer channel names follow `CHANNELS n` than `n`.
    #[error("line {line}: CHANNELS declares {declared} channels but lists {found}")]
    ChannelCountMismatch {
        /// Line number.
        line: usize,
        /// The declared count.
        declared: usize,
        /// Names actually listed.
        found: usize,
    },
    /// A joint lists the same channel twice.
    #[error("line {line}: channel {channel} listed twice")]
    DuplicateChannel {
        /// Line number.
        line: usize,
        /// The channel's name.
        channel: &'static str,
    },
    /// A second `OFFSET`, `CHANNELS` or `End Site` in one joint.
    #[error("line {line}: a second {what} in joint `{joint}`")]
    Repeated {
        /// Line number.
        line: usize,
        /// `"OFFSET"`, `"CHANNELS"` or `"End Site"`.
        what: &'static str,
        /// The joint.
        joint: String,
    },
    /// A joint closes without an `OFFSET`.
    #[error("line {line}: joint `{joint}` has no OFFSET")]
    MissingOffset {
        /// Line of the closing brace.
        line: usize,
        /// The joint.
        joint: String,
    },
    /// A token that should be a number is not one.
    #[error("line {line}: `{token}` is not a number")]
    BadNumber {
        /// Line number.
        line: usize,
        /// The token.
        token: String,
    },
    /// A number is NaN or infinite.
    #[error("line {line}: `{token}` is not a finite number")]
    NotFinite {
        /// Line number.
        line: usize,
        /// The token.
        token: String,
    },
    /// Two joints share a name.
    #[error("line {line}: joint name `{name}` is used twice")]
    DuplicateJointName {
        /// Line number.
        line: usize,
        /// The name.
        name: String,
    },
    /// A second `ROOT`: only one skeleton per file is supported.
    #[error("line {line}: a second ROOT (only one skeleton per file is supported)")]
    MultipleRoots {
        /// Line number.
        line: usize,
    },
    /// `Frames:` is not followed by a whole number.
    #[error("line {line}: `Frames:` needs a whole number, found `{token}`")]
    BadFrameCount {
        /// Line number.
        line: usize,
        /// The token.
        token: String,
    },
    /// `Frame Time:` is not a number of seconds within
    /// [`FRAME_TIME_RANGE`](super::model::FRAME_TIME_RANGE).
    #[error("line {line}: `Frame Time:` needs seconds between 0.00001 and 3600, found `{token}`")]
    BadFrameTime {
        /// Line number.
        line: usize,
        /// The token.
        token: String,
    },
    /// A motion line holds the wrong number of values.
    #[error(
        "line {line}: a frame has {found} values but the hierarchy declares {expected} channels"
    )]
    WrongValueCount {
        /// Line number.
        line: usize,
        /// Channels declared by the hierarchy.
        expected: usize,
        /// Values on the line.
        found: usize,
    },
    /// The number of motion lines differs from `Frames:`.
    #[error(
        "line {line}: `Frames: {declared}` but the file holds {}",
        frames_found(*found, *declared)
    )]
    FrameCountMismatch {
        /// First extra frame line, or the last line when frames are missing.
        line: usize,
        /// Count given by `Frames:`.
        declared: usize,
        /// Frame lines found (when there are too many: at least this many).
        found: usize,
    },
    /// Joints nested deeper than [`MAX_DEPTH`](super::MAX_DEPTH) levels.
    #[error("line {line}: joints nested more than {limit} levels deep")]
    TooDeep {
        /// Line of the joint that goes one level too deep.
        line: usize,
        /// The limit, [`MAX_DEPTH`](super::MAX_DEPTH).
        limit: usize,
    },
    /// The parts are consistent syntax but not a valid clip (should not happen for
    /// parsed files; kept so the reader never has to panic).
    #[error("invalid clip: {0}")]
    Invalid(InvalidBvh),
}

impl BvhError {
    /// The line the error refers to, if any.
    pub fn line(&self) -> Option<usize> {
        use BvhError::*;
        match self {
            Empty | Invalid(_) => None,
            NotText { line }
            | Unexpected { line, .. }
            | Truncated { line, .. }
            | UnbalancedBraces { line, .. }
            | UnknownChannel { line, .. }
            | BadChannelCount { line, .. }
            | ChannelCountMismatch { line, .. }
            | DuplicateChannel { line, .. }
            | Repeated { line, .. }
            | MissingOffset { line, .. }
            | BadNumber { line, .. }
            | NotFinite { line, .. }
            | DuplicateJointName { line, .. }
            | MultipleRoots { line }
            | BadFrameCount { line, .. }
            | BadFrameTime { line, .. }
            | WrongValueCount { line, .. }
            | FrameCountMismatch { line, .. }
            | TooDeep { line, .. } => Some(*line),
        }
    }
}

fn brace_detail(open: usize) -> String {
    match open {
        0 => "a `}` with no joint open".to_string(),
        1 => "MOTION while 1 joint is still open (missing `}`)".to_string(),
        n => format!("MOTION while {n} joints are still open (missing `}}`)"),
    }
}

fn frames_found(found: usize, declared: usize) -> String {
    if found > declared {
        format!("more frames (this line is frame {found})")
    } else {
        format!("only {found}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_line() {
        let e = BvhError::UnbalancedBraces { line: 7, open: 2 };
        assert_eq!(
            e.to_string(),
            "line 7: unbalanced braces: MOTION while 2 joints are still open (missing `}`)"
        );
        assert_eq!(e.line(), Some(7));
        let e = BvhError::FrameCountMismatch {
            line: 12,
            declared: 3,
            found: 2,
        };
        assert_eq!(
            e.to_string(),
            "line 12: `Frames: 3` but the file holds only 2"
        );
        assert_eq!(BvhError::Empty.line(), None);
    }
}
