//! Splits BVH bytes into tokens with line numbers.
//!
//! Whitespace is spaces, tabs, vertical tabs, form feeds and line ends; LF, CR and CRLF
//! each end one line and may be mixed in one file. `{` and `}` are tokens of their own
//! even when glued to a word. A UTF-8 byte-order mark at the start is skipped.

use super::error::BvhError;

/// A token and the line it starts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Token<'a> {
    pub text: &'a str,
    pub line: usize,
}

pub(crate) struct Lexer<'a> {
    src: &'a [u8],
    pos: usize,
    line: usize,
}

fn is_blank(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | 0x0b | 0x0c)
}

fn is_break(b: u8) -> bool {
    matches!(b, b'\n' | b'\r')
}

fn is_brace(b: u8) -> bool {
    matches!(b, b'{' | b'}')
}

impl<'a> Lexer<'a> {
    pub fn new(src: &'a [u8]) -> Lexer<'a> {
        let pos = if src.starts_with(b"\xEF\xBB\xBF") {
            3
        } else {
            0
        };
        Lexer { src, pos, line: 1 }
    }

    /// Current line (of the next unread byte).
    pub fn line(&self) -> usize {
        self.line
    }

    /// The last line holding any byte: where a truncated file ends.
    pub fn eof_line(&self) -> usize {
        match self.src.last() {
            Some(&b) if is_break(b) && self.line > 1 => self.line - 1,
            _ => self.line,
        }
    }

    /// Consumes one line break at `pos` (CRLF counts once).
    fn eat_break(&mut self) {
        if self.src[self.pos] == b'\r' && self.src.get(self.pos + 1) == Some(&b'\n') {
            self.pos += 1;
        }
        self.pos += 1;
        self.line += 1;
    }

    fn skip_blanks(&mut self) {
        while self.pos < self.src.len() && is_blank(self.src[self.pos]) {
            self.pos += 1;
        }
    }

    /// Reads a token starting at `pos` (which is not whitespace).
    fn word(&mut self) -> Result<Token<'a>, BvhError> {
        let start = self.pos;
        if is_brace(self.src[start]) {
            self.pos += 1;
        } else {
            while self.pos < self.src.len() {
                let b = self.src[self.pos];
                if is_blank(b) || is_break(b) || is_brace(b) {
                    break;
                }
                self.pos += 1;
            }
        }
        let text = std::str::from_utf8(&self.src[start..self.pos])
            .map_err(|_| BvhError::NotText { line: self.line })?;
        Ok(Token {
            text,
            line: self.line,
        })
    }

    /// The next token anywhere; `None` at the end of the input.
    pub fn next(&mut self) -> Result<Option<Token<'a>>, BvhError> {
        loop {
            self.skip_blanks();
            match self.src.get(self.pos) {
                None => return Ok(None),
                Some(&b) if is_break(b) => self.eat_break(),
                Some(_) => return self.word().map(Some),
            }
        }
    }

    /// The next token if it is on the current line; `None` at a line end or the end.
    pub fn next_on_line(&mut self) -> Result<Option<Token<'a>>, BvhError> {
        self.skip_blanks();
        match self.src.get(self.pos) {
            None => Ok(None),
            Some(&b) if is_break(b) => Ok(None),
            Some(_) => self.word().map(Some),
        }
    }

    /// Reads the rest of the current line (after the last token) and returns each
    /// following line with its number; the current line must hold nothing more.
    pub fn remaining_lines(mut self) -> Result<Lines<'a>, BvhError> {
        if let Some(t) = self.next_on_line()? {
            return Err(BvhError::Unexpected {
                line: t.line,
                expected: "the end of the line",
                found: t.text.to_string(),
            });
        }
        if self.pos < self.src.len() {
            self.eat_break();
        }
        Ok(Lines {
            src: self.src,
            pos: self.pos,
            line: self.line,
        })
    }
}

/// Lines of the motion section.
pub(crate) struct Lines<'a> {
    src: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    /// Line number the next line will have (after the end: the last line + 1).
    pub fn line(&self) -> usize {
        self.line
    }

    /// Line-break bytes (CR and LF each count) from here to the end.
    pub fn breaks_left(&self) -> usize {
        self.src[self.pos.min(self.src.len())..]
            .iter()
            .filter(|&&b| is_break(b))
            .count()
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.src.len() {
            return None;
        }
        let start = self.pos;
        let mut end = start;
        while end < self.src.len() && !is_break(self.src[end]) {
            end += 1;
        }
        let number = self.line;
        self.pos = end;
        if end < self.src.len() {
            if self.src[end] == b'\r' && self.src.get(end + 1) == Some(&b'\n') {
                self.pos += 1;
            }
            self.pos += 1;
            self.line += 1;
        }
        Some((number, &self.src[start..end]))
    }
}

/// Whitespace-separated fields of one motion line.
pub(crate) fn fields(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|&b| is_blank(b)).filter(|f| !f.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tokens(src: &str) -> Vec<(String, usize)> {
        let mut lx = Lexer::new(src.as_bytes());
        let mut out = vec![];
        while let Some(t) = lx.next().unwrap() {
            out.push((t.text.to_string(), t.line));
        }
        out
    }

    #[test]
    fn mixed_line_ends_count_once_each() {
        let t = tokens("a\r\nb\rc\nd\r\n\r\ne{f}\tg");
        let want = [
            ("a", 1),
            ("b", 2),
            ("c", 3),
            ("d", 4),
            ("e", 6),
            ("{", 6),
            ("f", 6),
            ("}", 6),
            ("g", 6),
        ];
        assert_eq!(t, want.map(|(s, l)| (s.to_string(), l)));
    }

    #[test]
    fn motion_lines_follow_the_header() {
        let mut lx = Lexer::new(b"\xEF\xBB\xBFTime: 0.1\r\n1 2\n\n3\t4\r5");
        assert_eq!(lx.next().unwrap().unwrap().text, "Time:");
        assert_eq!(lx.next_on_line().unwrap().unwrap().text, "0.1");
        assert_eq!(lx.next_on_line().unwrap(), None);
        let lines: Vec<_> = lx.remaining_lines().unwrap().collect();
        assert_eq!(
            lines,
            vec![(2, &b"1 2"[..]), (3, b""), (4, b"3\t4"), (5, b"5")]
        );
        assert_eq!(fields(b" 3\t\t4 ").collect::<Vec<_>>(), vec![b"3", b"4"]);
    }
}
