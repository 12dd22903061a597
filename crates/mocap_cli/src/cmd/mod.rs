//! The subcommands, one module each.

pub mod convert;
pub mod eval_broad;
pub mod monitor;
pub mod ports;
pub mod record;
pub mod recover;
pub mod resolve;
pub mod simulate;
pub mod values;

/// A mistake in how a command was called (exit code 2, like clap's own usage errors).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Ctrl-C (or a termination request) ended the command before it had anything to
/// write, as the message says: exit code 130, as for an interrupted `convert`.
#[derive(Debug)]
pub struct Interrupted(pub &'static str);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::error::Error for Interrupted {}

/// `--acceleration-tilt`: whether raw sensors' tilt from the body's own acceleration is
/// taken back out of their host-fused orientations (docs/FUSION.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AccelerationTilt {
    /// From the solved body's motion (the default).
    Body,
    /// Not at all: the host filter's orientations as they are.
    Off,
}

impl AccelerationTilt {
    /// Whether it is on.
    pub fn on(self) -> bool {
        self == AccelerationTilt::Body
    }

    /// Its name on the command line (`body`, `off`).
    pub fn name(self) -> &'static str {
        match self {
            AccelerationTilt::Body => "body",
            AccelerationTilt::Off => "off",
        }
    }
}

/// `--force` as the library's choice for existing outputs.
pub fn existing(force: bool) -> mocap_record::Existing {
    if force {
        mocap_record::Existing::Replace
    } else {
        mocap_record::Existing::Refuse
    }
}

/// Where a command writes its file (`convert`'s output, the take of `record`, `resolve`
/// and `recover`). `-` stands for standard output, written in place through it whatever it
/// is (a pipe, a terminal, a file a shell redirected it to: never replaced,
/// `mocap_record::files::AtomicFile`), and counts as permission to write there; while the file goes to standard output (by
/// that or another name) the command's own lines go to stderr, so the file is all a pipe
/// receives.
pub struct OutputTarget {
    /// The path to write (`/dev/stdout` for `-`).
    pub path: std::path::PathBuf,
    /// Given as `-`.
    pub dash: bool,
    /// It is this process's standard output.
    pub stdout: bool,
}

impl OutputTarget {
    /// The target named `given` on the command line.
    pub fn of(given: &std::path::Path) -> OutputTarget {
        let dash = given.as_os_str() == "-";
        let path = if dash {
            std::path::PathBuf::from("/dev/stdout")
        } else {
            given.to_owned()
        };
        let stdout = dash || mocap_record::files::is_standard_output(&path);
        OutputTarget { path, dash, stdout }
    }

    /// Whether it is written in place rather than as a new file: standard output, or an
    /// existing pipe, terminal or device (`mocap_record::files`). Nothing can be kept
    /// beside it (a journal) or read back from it.
    pub fn in_place(&self) -> bool {
        self.stdout || std::fs::metadata(&self.path).is_ok_and(|m| !m.is_file() && !m.is_dir())
    }

    /// How messages name it.
    pub fn name(&self) -> String {
        if self.stdout {
            mocap_record::files::STANDARD_OUTPUT.to_owned()
        } else {
            self.path.display().to_string()
        }
    }

    /// What may happen to an existing file there: `--force`, or `-`.
    pub fn existing(&self, force: bool) -> mocap_record::Existing {
        existing(force || self.dash)
    }

    /// Says a line where it does not mix with the file: stdout, or stderr while the file
    /// goes to stdout.
    pub fn say(&self, line: std::fmt::Arguments<'_>) {
        if self.stdout {
            eprintln!("{line}");
        } else {
            outln!("{line}");
        }
    }
}

/// Ctrl-C ends the command at once, first removing the temporary file of the output it
/// is writing (outputs appear only when complete; without this the partial one stayed as
/// a hidden `.NAME.PID.N.tmp`). For commands that write one file and need no clean-up
/// of their own (`convert`, `recover`, `resolve`).
pub fn end_cleanly_on_interrupt() {
    let _ = ctrlc::set_handler(|| {
        mocap_record::files::remove_temporary_files();
        eprintln!("interrupted: nothing was written");
        std::process::exit(130);
    });
}

/// Writes a command's output to stdout (the `outln!` and `out!` macros). A reader that
/// went away (`mocap ports | head -1`, a closed pipe) is not an error: the rest of the
/// output is dropped and the command goes on (a simulator keeps streaming to its links, a
/// recording keeps recording). Any other failure to write is said once on stderr.
pub fn write_stdout(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let written = std::io::stdout().lock().write_fmt(args);
    stdout_failed(written);
}

/// Flushes stdout, as [`write_stdout`] writes it.
pub fn flush_stdout() {
    use std::io::Write;
    stdout_failed(std::io::stdout().flush());
}

fn stdout_failed(result: std::io::Result<()>) {
    static SAID: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if let Err(e) = result
        && e.kind() != std::io::ErrorKind::BrokenPipe
        && !SAID.swap(true, std::sync::atomic::Ordering::Relaxed)
    {
        eprintln!("warning: cannot write to stdout: {e}");
    }
}

/// Whether `err` is a usage error: wrong paths (one file named twice, an existing output
/// without `--force`) or settings that cannot work.
pub fn is_usage_error(err: &anyhow::Error) -> bool {
    err.downcast_ref::<UsageError>().is_some()
        || err.downcast_ref::<mocap_record::PathError>().is_some()
        // Raw sensors asked for over the text protocol (`--mode raw` without
        // `--protocol binary`), found where the simulated suit is made.
        || matches!(
            err.downcast_ref::<mocap_core::sim::SimError>(),
            Some(mocap_core::sim::SimError::TextNeedsFused)
        )
        || matches!(
            err.downcast_ref::<mocap_record::RecordError>(),
            Some(mocap_record::RecordError::Paths(_) | mocap_record::RecordError::Settings(_))
        )
}

/// Reads the BVH clip at `path` and retargets it onto the canonical skeleton of `height`
/// metres (what the simulated suit performs), with errors that name the file.
pub fn read_clip(
    path: &std::path::Path,
    height: f32,
) -> anyhow::Result<(
    mocap_core::skeleton::Skeleton,
    mocap_core::skeleton::PoseClip,
)> {
    use anyhow::Context;
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read clip {}", path.display()))?;
    mocap_core::sim::load_clip(&bytes, height).with_context(|| format!("clip {}", path.display()))
}
