//! Pseudo-terminal links: the host side of a virtual serial cable, so the simulated suit,
//! firmware running in simavr and tests can feed the real ingest path byte for byte.
//!
//! A [`PtyLink`] owns the master end; readers open [`PtyLink::path`] (or a stable symlink to
//! it) exactly as they would open `/dev/rfcomm0`.

use serialport::SerialPort;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The writing end of a pseudo-terminal pair.
pub struct PtyLink {
    master: serialport::TTYPort,
    // Held open so the pty exists (and keeps its path) before any reader opens it.
    _slave: serialport::TTYPort,
    path: PathBuf,
}

impl PtyLink {
    /// Opens a new pseudo-terminal pair.
    pub fn open() -> io::Result<Self> {
        // The pair holds no lock on the slave, so a reader can open its path exclusively.
        let (master, slave) = serialport::TTYPort::pair().map_err(io::Error::from)?;
        let path = slave
            .name()
            .map(PathBuf::from)
            .ok_or_else(|| io::Error::other("pseudo-terminal has no name"))?;
        Ok(PtyLink {
            master,
            _slave: slave,
            path,
        })
    }

    /// The device path a reader opens (`/dev/pts/N`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Points `link` at this pty (atomically replacing an existing symlink), so readers can
    /// use a stable name across pty generations.
    pub fn symlink_at(&self, link: &Path) -> io::Result<()> {
        let tmp = link.with_extension("tmp-link");
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&self.path, &tmp)?;
        std::fs::rename(&tmp, link)
    }

    /// Waits until the reader sends a byte (the start command); returns it, or `None` on
    /// timeout.
    pub fn wait_for_start(&mut self, timeout: Duration) -> Option<u8> {
        let end = Instant::now() + timeout;
        let mut b = [0u8; 1];
        while Instant::now() < end {
            match self.master.read(&mut b) {
                Ok(1) => return Some(b[0]),
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
        None
    }

    /// Writes all of `bytes` to the reader.
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.master.write_all(bytes)
    }
}
