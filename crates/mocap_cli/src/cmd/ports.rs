//! `mocap ports [--json]`: list serial devices.

use clap::Args;
use mocap_ingest::discovery::{LATENCY_TIMER_LIMIT, PortInfo, latency_timer_hint, list_ports};

/// Arguments of `mocap ports`.
#[derive(Args)]
pub struct PortsArgs {
    /// Print a JSON array instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `mocap ports`.
pub fn run(args: PortsArgs) -> anyhow::Result<()> {
    let ports = list_ports();
    if args.json {
        let list: Vec<_> = ports.iter().map(port_json).collect();
        outln!("{}", serde_json::to_string_pretty(&list)?);
    } else if ports.is_empty() {
        outln!("no serial ports found (Bluetooth sensors: pair, then `rfcomm bind 0 <MAC>`)");
    } else {
        outln!("{:<24} {:<10} DESCRIPTION", "PORT", "KIND");
        for p in &ports {
            let timer = p.latency_timer.map_or(String::new(), |t| {
                format!(" (latency timer {} ms)", t.as_millis())
            });
            outln!(
                "{:<24} {:<10} {}{timer}",
                p.path,
                p.kind.name(),
                p.description
            );
        }
        for p in &ports {
            if let Some(t) = p.latency_timer.filter(|&t| t > LATENCY_TIMER_LIMIT) {
                outln!("note: {}", latency_timer_hint(&p.path, t));
            }
        }
    }
    Ok(())
}

/// One port as `--json` prints it.
fn port_json(p: &PortInfo) -> serde_json::Value {
    serde_json::json!({
        "path": p.path,
        "kind": p.kind.name(),
        "description": p.description,
        "latency_timer_ms": p.latency_timer.map(|t| t.as_millis() as u64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_ingest::discovery::PortKind;
    use std::time::Duration;

    #[test]
    fn json_carries_the_latency_timer_or_null() {
        let ftdi = PortInfo {
            path: "/dev/ttyUSB0".into(),
            kind: PortKind::Usb,
            description: "FTDI FT232R USB UART".into(),
            latency_timer: Some(Duration::from_millis(16)),
        };
        let rfcomm = PortInfo {
            path: "/dev/rfcomm0".into(),
            kind: PortKind::Bluetooth,
            description: "Bluetooth serial (rfcomm)".into(),
            latency_timer: None,
        };
        assert_eq!(
            port_json(&ftdi),
            serde_json::json!({"path": "/dev/ttyUSB0", "kind": "usb", "description": "FTDI FT232R USB UART", "latency_timer_ms": 16})
        );
        let json = port_json(&rfcomm);
        assert!(json.as_object().unwrap().contains_key("latency_timer_ms"));
        assert!(json["latency_timer_ms"].is_null());
    }
}
