//! Errors a link reports while opening or reading its port.

use std::io;

/// Why a link could not be opened or stopped reading.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// The device node does not exist (unplugged, Bluetooth not bound, wrong path).
    #[error(
        "{port}: no such port (unplugged? for Bluetooth: `rfcomm bind` it first; `mocap ports` lists what exists)"
    )]
    NotFound {
        /// The path that was tried.
        port: String,
    },
    /// The device exists but this user may not open it.
    #[error(
        "{port}: permission denied (add yourself to the `dialout` group: `sudo usermod -aG dialout $USER`, then log in again)"
    )]
    PermissionDenied {
        /// The path that was tried.
        port: String,
    },
    /// Another process holds the port open exclusively.
    #[error("{port}: port busy (is another `mocap` or a serial monitor using it?)")]
    Busy {
        /// The path that was tried.
        port: String,
    },
    /// Any other failure to open or configure the port.
    #[error("{port}: cannot open: {message}")]
    Open {
        /// The path that was tried.
        port: String,
        /// The operating system's message.
        message: String,
    },
    /// Reading failed or the device hung up (unplugged, Bluetooth dropped, pty closed).
    #[error("{port}: link lost: {message}")]
    Lost {
        /// The port that was being read.
        port: String,
        /// What the read reported.
        message: String,
    },
    /// The port stayed open but delivered nothing for too long.
    #[error(
        "{port}: link silent for {:.1} s (sensor off or reset, Bluetooth peer out of range?): reopening",
        seconds(.millis)
    )]
    Silent {
        /// The port that was being read.
        port: String,
        /// How long nothing arrived, milliseconds.
        millis: u64,
    },
    /// The link's reader thread panicked (a bug); the link is restarted after a backoff.
    #[error("{port}: reader thread panicked: {message} (restarting the link; please report this)")]
    Panicked {
        /// The port of the link.
        port: String,
        /// The panic message.
        message: String,
    },
}

fn seconds(millis: &u64) -> f64 {
    *millis as f64 / 1000.0
}

impl LinkError {
    /// Classifies a `serialport` open error.
    pub(crate) fn from_open(port: &str, err: serialport::Error) -> Self {
        let port = port.to_owned();
        match err.kind {
            _ if err.description.contains("exclusive lock") => LinkError::Busy { port },
            serialport::ErrorKind::NoDevice => LinkError::NotFound { port },
            serialport::ErrorKind::Io(io::ErrorKind::NotFound) => LinkError::NotFound { port },
            serialport::ErrorKind::Io(io::ErrorKind::PermissionDenied) => {
                LinkError::PermissionDenied { port }
            }
            serialport::ErrorKind::Io(io::ErrorKind::ResourceBusy) => LinkError::Busy { port },
            _ if err.description.contains("ermission denied") => {
                LinkError::PermissionDenied { port }
            }
            _ if err.description.contains("No such file") => LinkError::NotFound { port },
            _ if err.description.contains("busy") => LinkError::Busy { port },
            // ENOTTY: a regular file, /dev/null, a device that is no terminal.
            _ if err.description.contains("typewriter")
                || err.description.contains("ioctl for device") =>
            {
                LinkError::Open {
                    port,
                    message: "not a serial port (no terminal device: a file, /dev/null?); `mocap ports` lists the serial ports"
                        .into(),
                }
            }
            _ => LinkError::Open {
                port,
                message: err.description,
            },
        }
    }
}
