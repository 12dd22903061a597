//! Port discovery: lists serial devices the ingest can open, Bluetooth rfcomm included.
//!
//! `serialport` is built without libudev, so on Linux it scans `/sys/class/tty`; rfcomm
//! devices (`/dev/rfcommN`, bound with `rfcomm bind`) appear there like any tty. We add
//! `/dev/rfcomm*` nodes explicitly in case the sysfs scan misses them.

use std::path::Path;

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
                });
            }
        }
    }
    ports.sort_by(|a, b| a.path.cmp(&b.path));
    ports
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
    fn listing_never_panics_and_is_sorted() {
        let ports = list_ports();
        assert!(ports.windows(2).all(|w| w[0].path <= w[1].path));
    }
}
