//! The files a take reads and writes, handled so that nothing the user did not ask to
//! replace is ever lost.
//!
//! - **Paths are compared as files, not as spellings.** `take.bvh`, `./take.bvh`,
//!   `dir/../take.bvh`, a symbolic link to it and a hard link of it are all the same file:
//!   [`FileId`] is the canonical parent directory plus the file name, and for a file that
//!   exists also its device and inode. [`check_paths`] refuses two outputs that are one
//!   file, an output that is one of the inputs, and an existing output unless it may be
//!   replaced ([`Existing::Replace`], the CLI's `--force`).
//! - **Outputs appear whole or not at all.** [`AtomicFile`] writes to a new temporary file
//!   beside the target (created with `O_CREAT | O_EXCL`, so a file or symbolic link planted
//!   under that name is never followed or truncated), syncs it, gives it the mode of the
//!   file it replaces, renames it into place and syncs the directory. Without permission to
//!   replace, the rename is a hard link that fails if the target appeared meanwhile, so
//!   even a file created during a long take is not overwritten.
//! - **A symbolic link to a file is written through:** the file it names is replaced
//!   (atomically, as above) and the link stays, so `--force` onto `/dev/stdout` of a
//!   command whose output goes to a file never replaces `/dev/stdout` itself.
//! - **This process's standard output is written through**, by whatever name it is given
//!   (`/dev/stdout`, or the file a shell redirected it to): a duplicate of its descriptor,
//!   so what the shell and other commands write before and after stays, and a file opened
//!   to append is appended to. Not atomic either.
//! - **Pipes, terminals and character devices are written in place.** An existing output
//!   that is one (`/dev/null`, `/dev/stdout`, a fifo, a terminal) is opened and written as
//!   it is, never renamed over: `--force` onto `/dev/null` must not replace the device
//!   with a file. Such an output is not atomic: a take that fails half-way has sent half
//!   of itself down the pipe. A block device (a disk) or a directory is refused.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What to do when an output file already exists.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Existing {
    /// Refuse: the file is left as it is and the operation fails before it starts.
    #[default]
    Refuse,
    /// Replace the file (atomically, keeping its permissions).
    Replace,
}

/// Why a set of input and output paths cannot be used.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PathError {
    /// Two roles name the same file.
    #[error("{first_role} `{}` and {second_role} `{}` are the same file", first.display(), second.display())]
    SameFile {
        /// What the first path is for (e.g. "the BVH").
        first_role: String,
        /// The first path as given.
        first: PathBuf,
        /// What the second path is for.
        second_role: String,
        /// The second path as given.
        second: PathBuf,
    },
    /// An output exists and may not be replaced.
    #[error("{role} `{}` already exists; choose another name or allow replacing it (--force)", path.display())]
    Exists {
        /// What the path is for.
        role: String,
        /// The path as given.
        path: PathBuf,
    },
    /// The path cannot name a file to write.
    #[error("{role} `{}`: {reason}", path.display())]
    Unusable {
        /// What the path is for.
        role: String,
        /// The path as given.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// A file's identity: its canonical location and, when it exists, its device and inode.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileId {
    /// Canonical parent directory joined with the file name.
    pub location: PathBuf,
    /// Device and inode of the file (following symbolic links), if it exists.
    pub inode: Option<(u64, u64)>,
}

impl FileId {
    /// The identity of `path`; its directory must exist.
    pub fn of(path: &Path) -> io::Result<FileId> {
        let name = path
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let dir = parent.canonicalize()?;
        Ok(FileId {
            location: dir.join(name),
            inode: std::fs::metadata(path).ok().and_then(|m| inode(&m)),
        })
    }

    /// Whether both name the same file.
    pub fn same_file(&self, other: &FileId) -> bool {
        match (self.inode, other.inode) {
            (Some(a), Some(b)) => a == b,
            _ => self.location == other.location,
        }
    }
}

#[cfg(unix)]
fn inode(m: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((m.dev(), m.ino()))
}

/// Elsewhere files are told apart by their canonical location only (a `(0, 0)` for every
/// file made any two existing files "the same file").
#[cfg(not(unix))]
fn inode(_: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// One output path for [`check_paths`].
#[derive(Clone, Copy, Debug)]
pub struct Output<'a> {
    /// What it is for, as the user knows it (`"--out"`, `"the journal"`).
    pub role: &'a str,
    /// The path.
    pub path: &'a Path,
    /// Whether an existing file there may be replaced. `None`: existence is checked by
    /// whoever creates it (a journal, which is never replaced).
    pub existing: Option<Existing>,
}

/// Checks that every output is a file name (not ending in a separator, `.` or `..`) in an
/// existing directory that takes new files (unless the output is an existing pipe,
/// terminal or device, which is written in place), that no two paths (inputs and outputs)
/// name the same file, and that no existing output is replaced without permission.
/// Whether a directory takes new files is tried with a probe file, removed at once.
pub fn check_paths(inputs: &[(&str, &Path)], outputs: &[Output<'_>]) -> Result<(), PathError> {
    let unusable = |role: &str, path: &Path, reason: String| PathError::Unusable {
        role: role.to_owned(),
        path: path.to_owned(),
        reason,
    };
    let mut seen: Vec<(&str, &Path, FileId)> = Vec::new();
    for &(role, path) in inputs {
        // An input that cannot be identified is reported by whoever opens it.
        if let Ok(id) = FileId::of(path) {
            seen.push((role, path, id));
        }
    }
    let inputs_seen = seen.len();
    for out in outputs {
        if ends_in_separator(out.path) {
            return Err(unusable(
                out.role,
                out.path,
                "ends in a separator (or `.`, `..`), so it names a directory, not a file".into(),
            ));
        }
        let id = FileId::of(out.path).map_err(|e| {
            let reason = match e.kind() {
                io::ErrorKind::NotFound => "its directory does not exist".to_owned(),
                io::ErrorKind::InvalidInput => "the path names no file".to_owned(),
                _ => e.to_string(),
            };
            unusable(out.role, out.path, reason)
        })?;
        if out.path.is_dir() {
            return Err(unusable(out.role, out.path, "is a directory".into()));
        }
        if let Some((i, (role, path, _))) = seen
            .iter()
            .enumerate()
            .find(|(_, (_, _, other))| other.same_file(&id))
        {
            let first_role = if i < inputs_seen {
                format!("the input {role}")
            } else {
                (*role).to_owned()
            };
            return Err(PathError::SameFile {
                first_role,
                first: path.to_path_buf(),
                second_role: out.role.to_owned(),
                second: out.path.to_owned(),
            });
        }
        // A link that leads nowhere has no file to write, with or without permission to
        // replace one; its directory is not the matter.
        if std::fs::symlink_metadata(out.path).is_ok_and(|m| m.file_type().is_symlink())
            && std::fs::metadata(out.path).is_err()
        {
            return Err(unusable(
                out.role,
                out.path,
                "is a symbolic link that leads nowhere".into(),
            ));
        }
        if out.existing == Some(Existing::Refuse) && std::fs::symlink_metadata(out.path).is_ok() {
            return Err(PathError::Exists {
                role: out.role.to_owned(),
                path: out.path.to_owned(),
            });
        }
        // Pipes, terminals and devices are written in place, not through a new file.
        let special = std::fs::metadata(out.path).is_ok_and(|m| !m.is_file());
        let probed = if special {
            Ok(())
        } else {
            probe_directory(out.path)
        };
        if let Err(e) = probed {
            let reason = if e.kind() == io::ErrorKind::NotADirectory {
                "its directory is a file, not a directory".to_owned()
            } else {
                format!("its directory does not take new files ({e})")
            };
            return Err(unusable(out.role, out.path, reason));
        }
        seen.push((out.role, out.path, id));
    }
    Ok(())
}

/// Whether `path` ends in a separator (`take.bvh/`) or names a directory by `.` or `..`
/// (`out/.`), which `Path::file_name` and `Path::components` hide.
fn ends_in_separator(path: &Path) -> bool {
    let s = path.as_os_str().to_string_lossy();
    let s = if cfg!(windows) {
        s.replace('\\', "/")
    } else {
        s.into_owned()
    };
    s.ends_with('/') || s == "." || s == ".." || s.ends_with("/.") || s.ends_with("/..")
}

/// Creates and removes the temporary file an [`AtomicFile`] would write `target`
/// through: what every output is written through (an atomic file, the journal) needs its
/// directory to take new files.
fn probe_directory(target: &Path) -> io::Result<()> {
    AtomicFile::create(target, Existing::Replace)?.discard()
}

/// A new file beside `target` that becomes `target` on [`AtomicFile::commit`] and is
/// removed if dropped uncommitted.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    file: Option<File>,
    existing: Existing,
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary files of the [`AtomicFile`]s open now, for [`remove_temporary_files`].
static OPEN_TEMPS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn open_temps() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    OPEN_TEMPS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Removes every temporary file an [`AtomicFile`] of this process has open: none of them
/// will become its target. For an application about to end without unwinding (on
/// Ctrl-C, from its signal handler), so no hidden `.NAME.PID.N.tmp` is left behind.
pub fn remove_temporary_files() {
    for temp in open_temps().drain(..) {
        let _ = std::fs::remove_file(temp);
    }
}

fn forget_temporary(temp: &Path) {
    open_temps().retain(|t| t != temp);
}

impl AtomicFile {
    /// Creates the temporary file (exclusively: never through a planted link). With
    /// [`Existing::Refuse`] an existing `target` is an error now (and again at commit).
    pub fn create(target: &Path, existing: Existing) -> io::Result<AtomicFile> {
        let name = target
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
        if existing == Existing::Refuse && std::fs::symlink_metadata(target).is_ok() {
            return Err(already_exists());
        }
        // This process's standard output, by any name (`/dev/stdout`, or the file it was
        // redirected to): written in place through it, as a shell redirect expects. The
        // shell opened it, maybe to append, and commands before and after this one may
        // write to it too: replacing the file behind it would lose what they wrote.
        #[cfg(unix)]
        if let Some(file) = standard_output_if(target) {
            return Ok(AtomicFile {
                target: target.to_owned(),
                temp: target.to_owned(),
                file: Some(file),
                existing,
            });
        }
        // A symbolic link to a file is written through: the file it names is replaced,
        // the link stays (`/dev/stdout` of a command whose output goes to a file is such a
        // link; replacing the link itself put a regular file in /dev).
        let resolved;
        let is_link = std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_symlink());
        let target = match std::fs::metadata(target) {
            Ok(m) if is_link && m.is_file() => {
                resolved = std::fs::canonicalize(target)?;
                resolved.as_path()
            }
            // A link that leads nowhere (`/dev/stdout` of a command whose stdout is
            // closed) is not replaced either: there is no file to write.
            Err(_) if is_link => {
                return Err(io::Error::new(
                    io::ErrorKind::NotFound,
                    "the path is a symbolic link that leads nowhere",
                ));
            }
            _ => target,
        };
        let name = target.file_name().unwrap_or(name);
        let replaced = std::fs::metadata(target).ok();
        if let Some(m) = &replaced
            && !m.is_file()
        {
            if m.is_dir() {
                return Err(io::Error::new(
                    io::ErrorKind::IsADirectory,
                    "the path names a directory",
                ));
            }
            #[cfg(unix)]
            if std::os::unix::fs::FileTypeExt::is_block_device(&m.file_type()) {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "the path names a block device (a disk): a take is written to a file, a pipe or a terminal",
                ));
            }
            // A pipe, terminal or character device: written in place.
            let file = OpenOptions::new().write(true).open(target)?;
            return Ok(AtomicFile {
                target: target.to_owned(),
                temp: target.to_owned(),
                file: Some(file),
                existing,
            });
        }
        for _ in 0..64 {
            let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
            let temp = target.with_file_name(format!(
                ".{}.{}.{n}.tmp",
                name.to_string_lossy(),
                std::process::id()
            ));
            // Listed before it exists, so an interrupt in between still removes it.
            open_temps().push(temp.clone());
            match OpenOptions::new().write(true).create_new(true).open(&temp) {
                Ok(file) => {
                    if let Some(m) = &replaced
                        && let Err(e) = file.set_permissions(m.permissions())
                    {
                        drop(file);
                        let _ = std::fs::remove_file(&temp);
                        forget_temporary(&temp);
                        return Err(e);
                    }
                    return Ok(AtomicFile {
                        target: target.to_owned(),
                        temp,
                        file: Some(file),
                        existing,
                    });
                }
                Err(e) => {
                    forget_temporary(&temp);
                    if e.kind() == io::ErrorKind::AlreadyExists {
                        continue;
                    }
                    return Err(e);
                }
            }
        }
        Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            "no free temporary file name beside the target",
        ))
    }

    /// Whether the target is a device, pipe or terminal, written directly: its "temporary
    /// file" is the target itself.
    fn in_place(&self) -> bool {
        self.temp == self.target
    }

    /// Removes the temporary file, leaving the target as it was; says if it could not. An
    /// output written in place keeps what was written to it.
    pub fn discard(mut self) -> io::Result<()> {
        self.file = None;
        if self.in_place() {
            return Ok(());
        }
        let removed = std::fs::remove_file(&self.temp);
        forget_temporary(&self.temp);
        removed
    }

    /// The open temporary file.
    pub fn file(&mut self) -> &mut File {
        self.file.as_mut().expect("the file is open until commit")
    }

    /// The temporary file's path (the target itself for an output written in place: a
    /// pipe, terminal or character device, which must not be removed).
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    /// Syncs the data, moves the file into place (see the module docs) and syncs the
    /// directory. On failure the temporary file is removed and the target left as it was
    /// (an output written in place is only flushed).
    pub fn commit(mut self) -> io::Result<()> {
        let mut file = self.file.take().expect("committed once");
        if self.in_place() {
            // A pipe or terminal cannot be synced; a device takes what it is given.
            return file.flush();
        }
        file.sync_all()?;
        drop(file);
        match self.existing {
            Existing::Replace => std::fs::rename(&self.temp, &self.target)?,
            Existing::Refuse => match std::fs::hard_link(&self.temp, &self.target) {
                Ok(()) => {
                    let _ = std::fs::remove_file(&self.temp);
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => return Err(already_exists()),
                // File systems without hard links: check, then rename (a small window).
                Err(_) => {
                    if std::fs::symlink_metadata(&self.target).is_ok() {
                        return Err(already_exists());
                    }
                    std::fs::rename(&self.temp, &self.target)?;
                }
            },
        }
        forget_temporary(&self.temp);
        sync_dir(&self.target);
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file().write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file().flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.in_place() {
            return;
        }
        if self.file.is_some() || std::fs::symlink_metadata(&self.temp).is_ok() {
            self.file = None;
            let _ = std::fs::remove_file(&self.temp);
        }
        forget_temporary(&self.temp);
    }
}

/// Whether `path` names the file this process's standard output writes to (the same
/// file as `/dev/stdout`, by any name).
pub fn is_standard_output(path: &Path) -> bool {
    FileId::of(Path::new("/dev/stdout")).is_ok_and(|out| is_file(path, &out))
}

/// Whether `path` names the file `id` identifies.
fn is_file(path: &Path, id: &FileId) -> bool {
    FileId::of(path).is_ok_and(|p| p.same_file(id))
}

/// How messages name this process's standard output (`-` on the command line is
/// `/dev/stdout`, which no user typed).
pub const STANDARD_OUTPUT: &str = "standard output";

/// How messages name `path`: [`STANDARD_OUTPUT`] when it is this process's, else the
/// path.
pub fn message_name(path: &Path) -> String {
    if is_standard_output(path) {
        STANDARD_OUTPUT.to_owned()
    } else {
        path.display().to_string()
    }
}

/// This process's standard output as a file of its own (a duplicate of its descriptor,
/// sharing its offset and append mode), if `target` is the file it writes to.
#[cfg(unix)]
fn standard_output_if(target: &Path) -> Option<File> {
    use std::os::fd::AsFd;
    // Only a standard output that is a file (not a link that leads nowhere).
    let out = FileId::of(Path::new("/dev/stdout")).ok()?;
    if out.inode.is_none() || !is_file(target, &out) {
        return None;
    }
    let fd = io::stdout().as_fd().try_clone_to_owned().ok()?;
    Some(File::from(fd))
}

fn already_exists() -> io::Error {
    io::Error::new(
        io::ErrorKind::AlreadyExists,
        "the file already exists and may not be replaced",
    )
}

/// Writes `bytes` to `target` through an [`AtomicFile`].
pub fn write_atomically(target: &Path, existing: Existing, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(target, existing)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Makes a rename durable (best effort: not every file system lets a directory be synced).
pub(crate) fn sync_dir(file: &Path) {
    let dir = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mocap_files_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn out<'a>(role: &'a str, path: &'a Path) -> Output<'a> {
        Output {
            role,
            path,
            existing: Some(Existing::Refuse),
        }
    }

    #[test]
    fn spellings_of_one_file_are_one_file() {
        let d = scratch("spellings");
        let a = d.join("take.bvh");
        let b = d.join("sub/../take.bvh");
        std::fs::create_dir_all(d.join("sub")).unwrap();
        let dot = d.join("./take.bvh");
        for other in [&b, &dot] {
            let e = check_paths(&[], &[out("--out", &a), out("--journal", other)]).unwrap_err();
            assert!(matches!(e, PathError::SameFile { .. }), "{e}");
        }
        // A symbolic link and a hard link of an existing input.
        std::fs::write(&a, b"x").unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(&a, d.join("link.bvh")).unwrap();
        std::fs::hard_link(&a, d.join("hard.bvh")).unwrap();
        for alias in ["hard.bvh", "link.bvh"] {
            let alias = d.join(alias);
            let e = check_paths(
                &[("raw take", &a)],
                &[Output {
                    existing: Some(Existing::Replace),
                    ..out("--out", &alias)
                }],
            )
            .unwrap_err();
            assert!(
                e.to_string().contains("the input raw take") && e.to_string().contains("same file"),
                "{e}"
            );
        }
        // Different names are fine; an existing output needs permission.
        assert!(check_paths(&[("in", &a)], &[out("--out", &d.join("new.bvh"))]).is_ok());
        let e = check_paths(&[], &[out("--out", &a)]).unwrap_err();
        assert!(e.to_string().contains("already exists"), "{e}");
        let e = check_paths(&[], &[out("--out", &d.join("missing/x.bvh"))]).unwrap_err();
        assert!(e.to_string().contains("directory does not exist"), "{e}");
        let e = check_paths(&[], &[out("--out", &d.join("sub"))]).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        // Names that end in a directory: refused, however the path hides it.
        for tail in ["x.bvh/", "sub/.", "sub/..", "."] {
            let p = PathBuf::from(format!("{}/{tail}", d.display()));
            let e = check_paths(&[], &[out("--out", &p)]).unwrap_err();
            assert!(e.to_string().contains("ends in a separator"), "{tail}: {e}");
        }
        // The probe leaves nothing behind; a device is written in place, not probed.
        assert!(check_paths(&[], &[out("--out", &d.join("fresh.bvh"))]).is_ok());
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        #[cfg(unix)]
        assert!(
            check_paths(
                &[],
                &[Output {
                    existing: Some(Existing::Replace),
                    ..out("--raw", Path::new("/dev/null"))
                }]
            )
            .is_ok()
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_a_file_is_written_through_and_stays_a_link() {
        let d = std::env::temp_dir().join(format!("mocap-through-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("takes")).unwrap();
        let file = d.join("takes/real.bvh");
        std::fs::write(&file, b"old").unwrap();
        let link = d.join("take.bvh");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        write_atomically(&link, Existing::Replace, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&file).unwrap(), b"new");
        // No temporary file left beside either.
        for dir in [&d, &d.join("takes")] {
            let left: Vec<_> = std::fs::read_dir(dir)
                .unwrap()
                .filter_map(Result::ok)
                .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
                .collect();
            assert!(left.is_empty(), "{left:?}");
        }
        // Without permission it is refused, and nothing changes.
        assert!(write_atomically(&link, Existing::Refuse, b"newer").is_err());
        assert_eq!(std::fs::read(&file).unwrap(), b"new");
        // A link that leads nowhere is refused even with permission, and stays.
        let nowhere = d.join("nowhere.bvh");
        std::os::unix::fs::symlink(d.join("gone.bvh"), &nowhere).unwrap();
        let e = write_atomically(&nowhere, Existing::Replace, b"x").unwrap_err();
        assert!(e.to_string().contains("leads nowhere"), "{e}");
        // … and the path check, run before a take starts, says so (not that its
        // directory takes no new files).
        let e = check_paths(
            &[],
            &[Output {
                role: "the raw take",
                path: &nowhere,
                existing: Some(Existing::Replace),
            }],
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("is a symbolic link that leads nowhere"),
            "{e}"
        );
        assert!(!e.to_string().contains("directory"), "{e}");
        assert!(
            std::fs::symlink_metadata(&nowhere)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_device_or_pipe_is_written_in_place_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        // `--force` onto /dev/null: written, and still the device.
        write_atomically(Path::new("/dev/null"), Existing::Replace, b"take").unwrap();
        assert!(
            std::fs::metadata("/dev/null")
                .unwrap()
                .file_type()
                .is_char_device()
        );
        let mut f = AtomicFile::create(Path::new("/dev/null"), Existing::Replace).unwrap();
        f.write_all(b"x").unwrap();
        f.discard().unwrap();
        assert!(
            std::fs::metadata("/dev/null")
                .unwrap()
                .file_type()
                .is_char_device()
        );
        // Without permission it is refused like any existing output.
        assert_eq!(
            AtomicFile::create(Path::new("/dev/null"), Existing::Refuse)
                .err()
                .map(|e| e.kind()),
            Some(io::ErrorKind::AlreadyExists)
        );
        // A fifo: its reader gets the bytes, and it stays a fifo.
        let d = std::env::temp_dir().join(format!("mocap-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let fifo = d.join("take.bvh");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let path = fifo.clone();
            let reader = std::thread::spawn(move || std::fs::read(path).unwrap());
            write_atomically(&fifo, Existing::Replace, b"HIERARCHY").unwrap();
            assert_eq!(reader.join().unwrap(), b"HIERARCHY");
            assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        } else {
            assert!(std::env::var_os("CI").is_none(), "mkfifo is missing");
            eprintln!("SKIPPED: the fifo half (no mkfifo here)");
        }
        // A block device (a disk) is refused, whatever --force says: one of the machine's,
        // else one made here (a loop device's numbers; needs the right to make devices).
        let made = d.join("disk");
        let disk = ["/dev/loop0", "/dev/sda", "/dev/vda", "/dev/nvme0n1"]
            .into_iter()
            .map(PathBuf::from)
            .find(|p| std::fs::metadata(p).is_ok_and(|m| m.file_type().is_block_device()))
            .or_else(|| {
                let ok = std::process::Command::new("mknod")
                    .arg(&made)
                    .args(["b", "7", "0"])
                    .status()
                    .is_ok_and(|s| s.success());
                ok.then(|| made.clone())
            });
        if let Some(disk) = disk {
            let e = AtomicFile::create(&disk, Existing::Replace).err().unwrap();
            assert!(e.to_string().contains("block device"), "{e}");
            assert!(
                std::fs::metadata(&disk)
                    .unwrap()
                    .file_type()
                    .is_block_device()
            );
        } else {
            assert!(std::env::var_os("CI").is_none(), "no block device to try");
            eprintln!("SKIPPED: the block-device half (none here, and none can be made)");
        }
        // A directory is refused, not written.
        let e = AtomicFile::create(&d, Existing::Replace).err().unwrap();
        assert_eq!(e.kind(), io::ErrorKind::IsADirectory);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn atomic_files_never_follow_planted_links_and_keep_the_mode() {
        let d = scratch("atomic");
        let target = d.join("take.bvh");
        // Refuse: an existing file stays untouched, at create and at commit.
        std::fs::write(&target, b"old").unwrap();
        assert!(AtomicFile::create(&target, Existing::Refuse).is_err());
        let new = d.join("new.bvh");
        let mut f = AtomicFile::create(&new, Existing::Refuse).unwrap();
        f.write_all(b"take").unwrap();
        std::fs::write(&new, b"appeared meanwhile").unwrap();
        let temp = f.temp_path().to_owned();
        assert_eq!(f.commit().unwrap_err().kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(std::fs::read(&new).unwrap(), b"appeared meanwhile");
        assert!(!temp.exists(), "the temporary file is removed");
        // Replace keeps the replaced file's permissions.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
            write_atomically(&target, Existing::Replace, b"new").unwrap();
            assert_eq!(std::fs::read(&target).unwrap(), b"new");
            let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
            // A symbolic link planted under the next temporary name is not followed.
            let victim = d.join("victim");
            std::fs::write(&victim, b"precious").unwrap();
            let next = TEMP_COUNTER.load(Ordering::Relaxed);
            for n in next..next + 4 {
                let planted = d.join(format!(".take.bvh.{}.{n}.tmp", std::process::id()));
                std::os::unix::fs::symlink(&victim, planted).unwrap();
            }
            write_atomically(&target, Existing::Replace, b"newer").unwrap();
            assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
            assert_eq!(std::fs::read(&target).unwrap(), b"newer");
        }
        // Dropped uncommitted: no temporary file left, target unchanged.
        let f = AtomicFile::create(&target, Existing::Replace).unwrap();
        let temp = f.temp_path().to_owned();
        drop(f);
        assert!(!temp.exists());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
