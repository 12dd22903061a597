//! Checksummed binary records, the body of journals and raw takes.
//!
//! A record is `tag: u8`, `length: u16` (little-endian, bytes of body), the body, then
//! `crc: u32` (little-endian CRC-32 of tag, length and body). Readers stop cleanly at the
//! end of the file and report, instead of failing, a last record cut short (the process
//! died mid-write) or one whose checksum does not match (a torn or damaged write), so
//! everything before it is kept.

use crate::crc32;
use mocap_core::glam::Quat;
use std::io::{self, Read};

/// Largest record body.
pub const MAX_BODY: usize = u16::MAX as usize;

/// Appends one record to `out`.
pub(crate) fn encode(tag: u8, body: &[u8], out: &mut Vec<u8>) {
    debug_assert!(body.len() <= MAX_BODY);
    let start = out.len();
    out.push(tag);
    out.extend_from_slice(&(body.len() as u16).to_le_bytes());
    out.extend_from_slice(body);
    let crc = crc32::checksum(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// Why reading stopped before the end of the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tail {
    /// The last record is incomplete: `bytes` were left after the last whole record.
    Truncated {
        /// Bytes ignored.
        bytes: u64,
    },
    /// A record's checksum did not match; reading stopped there.
    Damaged {
        /// Offset of the damaged record from the start of the records.
        offset: u64,
    },
}

/// One record read back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Record {
    pub tag: u8,
    pub body: Vec<u8>,
}

/// Reads records one by one from a stream positioned after the header.
pub(crate) struct RecordReader<R> {
    inner: R,
    offset: u64,
    tail: Option<Tail>,
}

impl<R: Read> RecordReader<R> {
    pub fn new(inner: R) -> Self {
        RecordReader {
            inner,
            offset: 0,
            tail: None,
        }
    }

    /// Why reading stopped early, once [`RecordReader::next_record`] returned `None`.
    pub fn tail(&self) -> Option<Tail> {
        self.tail
    }

    /// The next whole, intact record; `None` at the end or at a cut or damaged record.
    pub fn next_record(&mut self) -> io::Result<Option<Record>> {
        if self.tail.is_some() {
            return Ok(None);
        }
        let mut head = [0u8; 3];
        let got = read_up_to(&mut self.inner, &mut head)?;
        if got == 0 {
            return Ok(None);
        }
        if got < head.len() {
            self.tail = Some(Tail::Truncated { bytes: got as u64 });
            return Ok(None);
        }
        let len = usize::from(u16::from_le_bytes([head[1], head[2]]));
        let mut rest = vec![0u8; len + 4];
        let got_rest = read_up_to(&mut self.inner, &mut rest)?;
        if got_rest < rest.len() {
            self.tail = Some(Tail::Truncated {
                bytes: (head.len() + got_rest) as u64,
            });
            return Ok(None);
        }
        let crc = u32::from_le_bytes([rest[len], rest[len + 1], rest[len + 2], rest[len + 3]]);
        let mut framed = Vec::with_capacity(3 + len);
        framed.extend_from_slice(&head);
        framed.extend_from_slice(&rest[..len]);
        if crc32::checksum(&framed) != crc {
            self.tail = Some(Tail::Damaged {
                offset: self.offset,
            });
            return Ok(None);
        }
        self.offset += (3 + len + 4) as u64;
        rest.truncate(len);
        Ok(Some(Record {
            tag: head[0],
            body: rest,
        }))
    }
}

/// Whether a stored rotation can be used: finite, with a norm between 0.5 and 2 (the
/// writers store unit quaternions; anything far from that is damage). The norm is
/// computed in f64 so a huge but finite f32 quaternion cannot overflow to infinity and
/// normalise to zero or NaN.
pub(crate) fn usable_rotation(q: Quat) -> bool {
    q.is_finite() && (0.25..=4.0).contains(&q.as_dquat().length_squared())
}

/// Reads until `buf` is full or the stream ends; returns the bytes read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Little-endian field reader over a record body; every read is bounds-checked.
pub(crate) struct Fields<'a> {
    bytes: &'a [u8],
}

impl<'a> Fields<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Fields { bytes }
    }

    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.bytes.split_first_chunk::<N>()?;
        self.bytes = rest;
        Some(*head)
    }

    pub fn u8(&mut self) -> Option<u8> {
        self.take::<1>().map(|b| b[0])
    }

    pub fn u16(&mut self) -> Option<u16> {
        self.take().map(u16::from_le_bytes)
    }

    pub fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }

    pub fn u64(&mut self) -> Option<u64> {
        self.take().map(u64::from_le_bytes)
    }

    pub fn f32(&mut self) -> Option<f32> {
        self.take().map(f32::from_le_bytes)
    }

    pub fn f64(&mut self) -> Option<f64> {
        self.take().map(f64::from_le_bytes)
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_and_cut_or_damaged_tails_are_reported() {
        let mut bytes = Vec::new();
        encode(b'F', b"hello", &mut bytes);
        encode(b'G', &[7u8; 300], &mut bytes);
        let whole = bytes.clone();
        let mut r = RecordReader::new(&whole[..]);
        assert_eq!(r.next_record().unwrap().unwrap().body, b"hello");
        assert_eq!(r.next_record().unwrap().unwrap().tag, b'G');
        assert_eq!(r.next_record().unwrap(), None);
        assert_eq!(r.tail(), None);

        for cut in [1, 2, 3, 10, 306] {
            let short = &whole[..whole.len() - cut];
            let mut r = RecordReader::new(short);
            assert!(r.next_record().unwrap().is_some());
            assert_eq!(r.next_record().unwrap(), None, "cut {cut}");
            assert_eq!(
                r.tail(),
                Some(Tail::Truncated {
                    bytes: (whole.len() - cut - 12) as u64
                })
            );
        }
        let mut damaged = whole.clone();
        damaged[20] ^= 0x10;
        let mut r = RecordReader::new(&damaged[..]);
        assert!(r.next_record().unwrap().is_some());
        assert_eq!(r.next_record().unwrap(), None);
        assert_eq!(r.tail(), Some(Tail::Damaged { offset: 12 }));
    }

    #[test]
    fn huge_or_tiny_rotations_are_not_usable() {
        assert!(usable_rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 1.0)));
        assert!(usable_rotation(Quat::from_xyzw(0.6, 0.0, 0.0, 1.0)));
        // Finite, but its f32 norm overflows: normalising gave 0 0 0 0, then NaN.
        let huge = Quat::from_xyzw(1e20, 0.0, 0.0, 1e20);
        assert!(huge.is_finite() && !huge.length().is_finite());
        assert!(!usable_rotation(huge));
        assert!(!usable_rotation(Quat::from_xyzw(3.0, 0.0, 0.0, 0.0)));
        assert!(!usable_rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.1)));
        assert!(!usable_rotation(Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)));
    }

    #[test]
    fn fields_are_bounds_checked() {
        let mut f = Fields::new(&[1, 0, 2]);
        assert_eq!(f.u16(), Some(1));
        assert_eq!(f.u16(), None);
        assert_eq!(f.u8(), Some(2));
        assert!(f.is_empty());
    }
}
