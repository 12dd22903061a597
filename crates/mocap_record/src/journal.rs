//! The recording journal: every solved frame, appended as it is made, so a crash loses
//! at most the last flush interval. See docs/RECORDING.md for the byte layout.
//!
//! A journal is a [text header](crate::header) (`MOCAP-JOURNAL 1`, the skeleton, fps,
//! channel order and `take_start`) followed by one `F` [record] per frame:
//! `index: u32`, the root position (3 × f32, metres), then every skeleton bone's local
//! rotation `bone_to_parent` (x, y, z, w as f32), bones in the header's order.
//! [`JournalReader`] reads it back and stops quietly at a cut or damaged last record.

use crate::error::FormatError;
use crate::header::{self, HeaderWriter, TakeLayout};
use crate::record::{self, Fields, RecordReader, Tail, usable_rotation};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Pose};
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::Path;

/// First word of a journal.
pub const JOURNAL_MAGIC: &str = "MOCAP-JOURNAL";
const FRAME: u8 = b'F';

/// The journal's header bytes.
pub(crate) fn header_bytes(layout: &TakeLayout) -> Vec<u8> {
    let mut h = HeaderWriter::new(JOURNAL_MAGIC, 1);
    h.line(
        "writer",
        concat!("mocap_record ", env!("CARGO_PKG_VERSION")),
    );
    h.layout(layout);
    h.finish()
}

/// Bytes of one frame record on disk for this layout.
pub(crate) fn record_len(layout: &TakeLayout) -> u64 {
    (3 + 4 + 12 + 16 * layout.skeleton.bones().len() + 4) as u64
}

/// Encodes one frame record.
pub(crate) struct FrameRecords {
    joints: Vec<Joint>,
    body: Vec<u8>,
    out: Vec<u8>,
}

impl FrameRecords {
    pub fn new(layout: &TakeLayout) -> Self {
        FrameRecords {
            joints: layout.skeleton.bones().iter().map(|b| b.joint).collect(),
            body: Vec::new(),
            out: Vec::new(),
        }
    }

    /// Writes frame `index` to `w`.
    pub fn write(&mut self, index: u64, pose: &Pose, w: &mut impl Write) -> io::Result<()> {
        self.body.clear();
        self.body
            .extend_from_slice(&(index.min(u64::from(u32::MAX)) as u32).to_le_bytes());
        for v in pose.root_position.to_array() {
            self.body.extend_from_slice(&v.to_le_bytes());
        }
        for &j in &self.joints {
            for v in pose.rotation(j).to_array() {
                self.body.extend_from_slice(&v.to_le_bytes());
            }
        }
        self.out.clear();
        record::encode(FRAME, &self.body, &mut self.out);
        w.write_all(&self.out)
    }
}

/// Reads a journal: its layout, then its frames in order.
pub struct JournalReader {
    layout: TakeLayout,
    joints: Vec<Joint>,
    records: RecordReader<Box<dyn BufRead + Send>>,
    frames: u64,
    damaged: Option<Tail>,
}

impl JournalReader {
    /// Opens a journal and reads its header.
    pub fn open(path: &Path) -> Result<JournalReader, FormatError> {
        Self::from_reader(File::open(path)?)
    }

    /// Reads a journal's header from any byte stream (a file, a buffer); frames follow
    /// with [`JournalReader::next_frame`].
    pub fn from_reader(reader: impl Read + Send + 'static) -> Result<JournalReader, FormatError> {
        let mut r: Box<dyn BufRead + Send> = Box::new(BufReader::with_capacity(1 << 16, reader));
        let (_, lines) = header::read(&mut r, JOURNAL_MAGIC, "recording journal")?;
        let layout = header::parse_layout(&lines)?;
        let joints = layout.skeleton.bones().iter().map(|b| b.joint).collect();
        Ok(JournalReader {
            layout,
            joints,
            records: RecordReader::new(r),
            frames: 0,
            damaged: None,
        })
    }

    /// Skeleton, frame rate, channel order and start time of the take.
    pub fn layout(&self) -> &TakeLayout {
        &self.layout
    }

    /// Why reading stopped before the end of the file (a cut or damaged last record),
    /// once [`JournalReader::next_frame`] returned `None`.
    pub fn tail(&self) -> Option<Tail> {
        self.damaged.or(self.records.tail())
    }

    /// The next frame, `None` at the end (or at a cut or damaged record, see
    /// [`JournalReader::tail`]).
    pub fn next_frame(&mut self) -> Result<Option<Pose>, FormatError> {
        if self.damaged.is_some() {
            return Ok(None);
        }
        let offset_before = self.frames;
        let Some(rec) = self.records.next_record()? else {
            return Ok(None);
        };
        let pose = (rec.tag == FRAME).then(|| self.decode(&rec.body)).flatten();
        match pose {
            Some((index, pose)) if u64::from(index) == self.frames => {
                self.frames += 1;
                Ok(Some(pose))
            }
            // A record that passed its checksum but is not the next frame: treat it as
            // the end of the good part, like damage.
            _ => {
                self.damaged = Some(Tail::Damaged {
                    offset: offset_before,
                });
                Ok(None)
            }
        }
    }

    fn decode(&self, body: &[u8]) -> Option<(u32, Pose)> {
        let mut f = Fields::new(body);
        let index = f.u32()?;
        let root = Vec3::new(f.f32()?, f.f32()?, f.f32()?);
        let mut pose = Pose::identity(root);
        for &j in &self.joints {
            let q = Quat::from_xyzw(f.f32()?, f.f32()?, f.f32()?, f.f32()?);
            // A huge but finite quaternion passes `is_finite` yet normalises to NaN.
            if !(usable_rotation(q) && root.is_finite()) {
                return None;
            }
            pose.set_rotation(j, q);
        }
        f.is_empty().then_some((index, pose))
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::bvh::EulerOrder;
    use mocap_core::skeleton::Skeleton;

    #[test]
    fn frames_come_back_exactly_and_a_cut_tail_is_dropped() {
        let layout = TakeLayout {
            skeleton: Skeleton::humanoid(1.7).unwrap(),
            fps: 120.0,
            order: EulerOrder::ZXY,
            take_start: 3.25,
        };
        let mut bytes = header_bytes(&layout);
        let mut rec = FrameRecords::new(&layout);
        let poses: Vec<Pose> = (0..5)
            .map(|i| {
                let mut p = Pose::identity(Vec3::new(0.0, 1.0, i as f32));
                p.set_rotation(Joint::LeftFoot, Quat::from_rotation_z(0.1 * i as f32));
                p
            })
            .collect();
        let header_len = bytes.len() as u64;
        for (i, p) in poses.iter().enumerate() {
            rec.write(i as u64, p, &mut bytes).unwrap();
        }
        assert_eq!(bytes.len() as u64, header_len + 5 * record_len(&layout));
        let dir = std::env::temp_dir().join(format!("mocap_journal_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.journal");
        // Whole, then cut mid-record.
        for (cut, expect) in [(0usize, 5usize), (7, 4)] {
            std::fs::write(&path, &bytes[..bytes.len() - cut]).unwrap();
            let mut r = JournalReader::open(&path).unwrap();
            assert_eq!(r.layout(), &layout);
            let mut back = Vec::new();
            while let Some(p) = r.next_frame().unwrap() {
                back.push(p);
            }
            assert_eq!(back.len(), expect);
            for (a, b) in back.iter().zip(&poses) {
                assert_eq!(a.root_position, b.root_position);
                for j in Joint::ALL {
                    let e = mocap_core::frames::angle_between(a.rotation(j), b.rotation(j));
                    assert!(e < 1e-6, "{j}: {e}");
                }
            }
            assert_eq!(r.tail().is_some(), cut > 0);
        }
        std::fs::write(&path, b"HIERARCHY\nROOT Hips\n").unwrap();
        assert!(matches!(
            JournalReader::open(&path),
            Err(FormatError::NotThisKind { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
