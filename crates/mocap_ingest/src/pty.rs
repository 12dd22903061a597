//! Pseudo-terminal links: the host side of a virtual serial cable, so the simulated suit,
//! firmware running in simavr and tests can feed the real ingest path byte for byte.
//!
//! A [`PtyLink`] owns the master end; readers open [`PtyLink::path`] (or a stable symlink to
//! it) exactly as they would open `/dev/rfcomm0`.

use serialport::SerialPort;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long a write may wait for a reader that has stopped reading.
const WRITE_TIMEOUT: Duration = Duration::from_millis(100);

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

    /// Points `link` at this pty, so readers can use a stable name across pty
    /// generations. An existing `link` is replaced (atomically) only if it is a symbolic
    /// link to this pty or to one of `ours` (the caller's other ptys: a left-over link
    /// whose pty number the system gave out again), or to a pty that is gone (left by a
    /// simulator that was killed); anything else there (a file, a directory, a link to
    /// a pty that is open, maybe another simulator's, or to anything else) is an
    /// `AlreadyExists` error saying what it is, and is left as it is.
    pub fn symlink_at(&self, link: &Path, ours: &[&Path]) -> io::Result<()> {
        if let Ok(m) = std::fs::symlink_metadata(link) {
            let target = m
                .file_type()
                .is_symlink()
                .then(|| std::fs::read_link(link).ok())
                .flatten();
            let is_pty = |t: &Path| t.starts_with("/dev/pts");
            let exists = std::fs::metadata(link).is_ok();
            let replaceable = target
                .as_deref()
                .is_some_and(|t| t == self.path || ours.contains(&t) || (is_pty(t) && !exists));
            if !replaceable {
                let what = match &target {
                    Some(t) if is_pty(t) => format!(
                        "links to {}, which is open (another simulator's link?)",
                        t.display()
                    ),
                    Some(t) if exists => format!("links to {}", t.display()),
                    Some(t) => format!("links to {}, which does not exist", t.display()),
                    None if m.is_dir() => "is a directory".to_owned(),
                    None if m.is_file() => "is a file".to_owned(),
                    None => "is a device, pipe or socket".to_owned(),
                };
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!("it already exists and {what}: remove it or choose another directory"),
                ));
            }
        }
        // Made under a name of its own (a symbolic link is created exclusively), then
        // renamed into place.
        let name = link
            .file_name()
            .map_or_else(Default::default, |n| n.to_string_lossy().into_owned());
        for n in 0..64u32 {
            let tmp = link.with_file_name(format!(".{name}.{}.{n}.tmp-link", std::process::id()));
            match std::os::unix::fs::symlink(&self.path, &tmp) {
                Ok(()) => {
                    return std::fs::rename(&tmp, link).inspect_err(|_| {
                        let _ = std::fs::remove_file(&tmp);
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
        Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            "no free temporary name beside the link",
        ))
    }

    /// Waits until the reader sends a byte (the start command); returns it, or `None` on
    /// timeout. A zero timeout checks once without blocking.
    pub fn wait_for_start(&mut self, timeout: Duration) -> Option<u8> {
        let end = Instant::now() + timeout;
        let mut b = [0u8; 1];
        let found = loop {
            let left = end.saturating_duration_since(Instant::now());
            let _ = self
                .master
                .set_timeout(left.min(Duration::from_millis(100)));
            match self.master.read(&mut b) {
                Ok(1) => break Some(b[0]),
                Ok(_) | Err(_) if Instant::now() >= end => break None,
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                Err(_) => std::thread::sleep(left.min(Duration::from_millis(20))),
            }
        };
        let _ = self.master.set_timeout(WRITE_TIMEOUT);
        found
    }

    /// Writes all of `bytes` to the reader.
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.master.write_all(bytes)
    }
}

/// Streams over `pty` from another thread, the way sensor firmware does: waits (up to 10 s)
/// for the host's start byte, then every `1 / rate_hz` seconds (absolute deadlines, so no
/// drift) calls `tick(n, &mut bytes)` and writes what it appended. Stops when `stop` is set,
/// the reader goes away, or `tick` returns `false`; returns the pty so the caller decides
/// when it closes.
pub fn spawn_paced_writer(
    mut pty: PtyLink,
    rate_hz: f64,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    mut tick: impl FnMut(u64, &mut Vec<u8>) -> bool + Send + 'static,
) -> std::thread::JoinHandle<PtyLink> {
    use std::sync::atomic::Ordering;
    std::thread::spawn(move || {
        if pty.wait_for_start(Duration::from_secs(10)).is_none() {
            return pty;
        }
        let t0 = Instant::now();
        let period = Duration::from_secs_f64(1.0 / rate_hz.max(1e-3));
        let mut bytes = Vec::new();
        let mut n: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            let due = t0 + period.mul_f64(n as f64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            bytes.clear();
            if !tick(n, &mut bytes) || pty.write_all(&bytes).is_err() {
                break;
            }
            n += 1;
        }
        pty
    })
}
