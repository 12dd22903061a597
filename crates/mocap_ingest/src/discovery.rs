//! Port discovery: lists serial devices the ingest can open, Bluetooth rfcomm included.
//!
//! `serialport` is built without libudev, so on Linux it scans `/sys/class/tty`; rfcomm
//! devices (`/dev/rfcommN`, bound with `rfcomm bind`) appear there like any tty. We add
//! `/dev/rfcomm*` nodes explicitly in case the sysfs scan misses them.
//!
//! **Latency timers.** A USB serial adapter with an FTDI chip (Linux driver `ftdi_sio`)
//! holds the bytes it receives until its buffer fills or its *latency timer* runs out,
//! 16 ms by default: every reading would wait up to 16 ms, more than the rest of the way
//! from the sensor to the screen (docs/PERFORMANCE.md). [`latency_timer`] reads it from
//! sysfs; [`PortInfo::latency_timer`] carries it, and a link that connects to an adapter
//! whose timer is above [`LATENCY_TIMER_LIMIT`] reports [`crate::LinkEvent::Buffered`].
//! Adapters without one (CH340, CP210x, CDC-ACM) and Bluetooth links have none.

use std::path::Path;
use std::time::Duration;

/// A latency timer above this holds readings back noticeably: 1 ms, the smallest an
/// FTDI adapter takes.
pub const LATENCY_TIMER_LIMIT: Duration = Duration::from_millis(1);

/// What kind of device a port is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PortKind {
    /// USB serial adapter (FTDI, CH340, CDC-ACM...).
    Usb,
    /// Bluetooth serial (rfcomm / SPP), like the thesis' HC-05 links.
    Bluetooth,
    /// PCI/on-board UART.
    Pci,
    /// Anything else (pseudo-terminals passed by path, unknown).
    Other,
}

impl PortKind {
    /// Lower-case name used in CLI output and JSON.
    pub fn name(self) -> &'static str {
        match self {
            PortKind::Usb => "usb",
            PortKind::Bluetooth => "bluetooth",
            PortKind::Pci => "pci",
            PortKind::Other => "other",
        }
    }
}

/// One port found on this machine.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PortInfo {
    /// Path to open, e.g. `/dev/ttyUSB0` or `/dev/rfcomm0`.
    pub path: String,
    /// Device kind.
    pub kind: PortKind,
    /// Human-readable description (USB product/manufacturer when known).
    pub description: String,
    /// The adapter's latency timer, for adapters that have one ([`latency_timer`]).
    pub latency_timer: Option<Duration>,
}

/// Lists serial ports, sorted by path. Never fails: an unreadable sysfs gives an empty list
/// plus whatever `/dev/rfcomm*` nodes exist.
pub fn list_ports() -> Vec<PortInfo> {
    let mut ports: Vec<PortInfo> = serialport::available_ports()
        .unwrap_or_default()
        .into_iter()
        .map(|p| {
            let (kind, description) = match p.port_type {
                serialport::SerialPortType::UsbPort(usb) => (
                    PortKind::Usb,
                    [usb.manufacturer, usb.product]
                        .into_iter()
                        .flatten()
                        .collect::<Vec<_>>()
                        .join(" "),
                ),
                serialport::SerialPortType::BluetoothPort => {
                    (PortKind::Bluetooth, "Bluetooth serial".to_owned())
                }
                serialport::SerialPortType::PciPort => (PortKind::Pci, "PCI serial".to_owned()),
                serialport::SerialPortType::Unknown => (PortKind::Other, String::new()),
            };
            let kind = if is_rfcomm(&p.port_name) {
                PortKind::Bluetooth
            } else {
                kind
            };
            PortInfo {
                latency_timer: latency_timer(&p.port_name),
                path: p.port_name,
                kind,
                description,
            }
        })
        .collect();
    if let Ok(dir) = std::fs::read_dir("/dev") {
        for entry in dir.flatten() {
            let path = Path::new("/dev").join(entry.file_name());
            let path = path.to_string_lossy().into_owned();
            if is_rfcomm(&path) && !ports.iter().any(|p| p.path == path) {
                ports.push(PortInfo {
                    path,
                    kind: PortKind::Bluetooth,
                    description: "Bluetooth serial (rfcomm)".to_owned(),
                    latency_timer: None,
                });
            }
        }
    }
    ports.sort_by(|a, b| a.path.cmp(&b.path));
    ports
}

/// The latency timer of the USB serial adapter behind `port` (a device path, or a symlink
/// to one such as `/dev/serial/by-id/…`), from `/sys/class/tty/NAME/device/latency_timer`;
/// `None` when the port has none or it cannot be read.
pub fn latency_timer(port: &str) -> Option<Duration> {
    latency_timer_in(Path::new("/sys/class/tty"), port)
}

/// [`latency_timer`] with the sysfs tty class at `class_tty`.
fn latency_timer_in(class_tty: &Path, port: &str) -> Option<Duration> {
    let port = Path::new(port);
    let device = std::fs::canonicalize(port).unwrap_or_else(|_| port.to_path_buf());
    let name = device.file_name()?;
    let text = std::fs::read_to_string(class_tty.join(name).join("device/latency_timer")).ok()?;
    // The driver takes 1–255 ms; anything else is not a timer this code knows.
    let ms: u16 = text.trim().parse().ok()?;
    (1..=255)
        .contains(&ms)
        .then(|| Duration::from_millis(u64::from(ms)))
}

/// What to tell a user whose adapter holds readings back by `timer`.
pub fn latency_timer_hint(port: &str, timer: Duration) -> String {
    let name = std::fs::canonicalize(port)
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| {
            Path::new(port)
                .file_name()
                .map_or_else(|| port.to_owned(), |n| n.to_string_lossy().into_owned())
        });
    format!(
        "{port}: the USB serial adapter holds received bytes for up to {} ms (its latency timer), so every reading waits up to that long; set it to 1 ms with `echo 1 | sudo tee /sys/class/tty/{name}/device/latency_timer` (docs/HARDWARE.md has a udev rule that keeps it)",
        timer.as_millis()
    )
}

fn is_rfcomm(path: &str) -> bool {
    path.strip_prefix("/dev/rfcomm")
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfcomm_names_are_recognised() {
        assert!(is_rfcomm("/dev/rfcomm0"));
        assert!(is_rfcomm("/dev/rfcomm12"));
        assert!(!is_rfcomm("/dev/rfcomm"));
        assert!(!is_rfcomm("/dev/ttyUSB0"));
    }

    #[test]
    fn latency_timers_are_read_through_symlinks_and_checked() {
        let dir = std::env::temp_dir().join(format!("mocap-latency-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let class = dir.join("class");
        let dev = dir.join("dev");
        std::fs::create_dir_all(&dev).unwrap();
        let timer = |name: &str, text: &str| {
            let d = class.join(name).join("device");
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("latency_timer"), text).unwrap();
            std::fs::write(dev.join(name), b"").unwrap();
            dev.join(name).to_string_lossy().into_owned()
        };
        let ftdi = timer("ttyUSB0", "16\n");
        let tuned = timer("ttyUSB1", "1\n");
        let garbage = timer("ttyUSB2", "fast\n");
        let absurd = timer("ttyUSB3", "70000\n");
        let too_long = timer("ttyUSB4", "300\n");
        let zero = timer("ttyUSB5", "0\n");
        std::fs::write(dev.join("ttyACM0"), b"").unwrap();
        let by_id = dir.join("usb-FTDI_FT232R-if00-port0");
        std::os::unix::fs::symlink(dev.join("ttyUSB0"), &by_id).unwrap();

        let at = |port: &str| latency_timer_in(&class, port);
        assert_eq!(at(&ftdi), Some(Duration::from_millis(16)));
        assert_eq!(
            at(&by_id.to_string_lossy()),
            Some(Duration::from_millis(16))
        );
        assert_eq!(at(&tuned), Some(Duration::from_millis(1)));
        assert_eq!(at(&garbage), None);
        assert_eq!(at(&absurd), None);
        assert_eq!(at(&too_long), None);
        assert_eq!(at(&zero), None);
        assert_eq!(at(&dev.join("ttyACM0").to_string_lossy()), None);
        assert_eq!(at("/dev/no-such-port"), None);
        assert_eq!(at(""), None);
        let hint = latency_timer_hint(&by_id.to_string_lossy(), Duration::from_millis(16));
        assert!(hint.contains("up to 16 ms"), "{hint}");
        assert!(
            hint.contains("/sys/class/tty/ttyUSB0/device/latency_timer"),
            "{hint}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn listing_never_panics_and_is_sorted() {
        let ports = list_ports();
        assert!(ports.windows(2).all(|w| w[0].path <= w[1].path));
    }
}
