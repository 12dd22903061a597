//! `mocap ports [--json]`: list serial devices.

use clap::Args;
use mocap_ingest::discovery::{LATENCY_TIMER_LIMIT, latency_timer_hint, list_ports};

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
        let list: Vec<_> = ports
            .iter()
            .map(|p| {
                serde_json::json!({
                    "path": p.path,
                    "kind": p.kind.name(),
                    "description": p.description,
                    "latency_timer_ms": p.latency_timer.map(|t| t.as_millis() as u64),
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&list)?);
    } else if ports.is_empty() {
        println!("no serial ports found (Bluetooth sensors: pair, then `rfcomm bind 0 <MAC>`)");
    } else {
        println!("{:<24} {:<10} DESCRIPTION", "PORT", "KIND");
        for p in &ports {
            let timer = p.latency_timer.map_or(String::new(), |t| {
                format!(" (latency timer {} ms)", t.as_millis())
            });
            println!(
                "{:<24} {:<10} {}{timer}",
                p.path,
                p.kind.name(),
                p.description
            );
        }
        for p in &ports {
            if let Some(t) = p.latency_timer.filter(|&t| t > LATENCY_TIMER_LIMIT) {
                println!("note: {}", latency_timer_hint(&p.path, t));
            }
        }
    }
    Ok(())
}
