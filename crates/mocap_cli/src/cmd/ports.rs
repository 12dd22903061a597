//! `mocap ports [--json]`: list serial devices.

use clap::Args;
use mocap_ingest::discovery::list_ports;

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
                serde_json::json!({"path": p.path, "kind": p.kind.name(), "description": p.description})
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&list)?);
    } else if ports.is_empty() {
        println!("no serial ports found (Bluetooth sensors: pair, then `rfcomm bind 0 <MAC>`)");
    } else {
        println!("{:<24} {:<10} DESCRIPTION", "PORT", "KIND");
        for p in &ports {
            println!("{:<24} {:<10} {}", p.path, p.kind.name(), p.description);
        }
    }
    Ok(())
}
