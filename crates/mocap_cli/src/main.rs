//! `mocap`: the command-line face of bevy_mocap. One module per subcommand in [`cmd`].

/// `println!` for a command's output: through [`cmd::write_stdout`], so a reader that
/// went away (`mocap ports | head -1`) is not a panic.
macro_rules! outln {
    () => {
        $crate::cmd::write_stdout(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cmd::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` through [`cmd::write_stdout`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cmd::write_stdout(format_args!($($arg)*))
    };
}

mod cmd;

use clap::{Parser, Subcommand};

/// Real-time IMU motion capture: list ports, monitor sensors, convert and record BVH.
#[derive(Parser)]
#[command(name = "mocap", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List serial ports (USB adapters, Bluetooth rfcomm links).
    Ports(cmd::ports::PortsArgs),
    /// Convert BVH: retarget onto the canonical skeleton, change rotation order or frame rate.
    Convert(cmd::convert::ConvertArgs),
    /// Watch live sensors: rates, errors, last samples.
    Monitor(cmd::monitor::MonitorArgs),
    /// Stream the simulated sensor suit over pseudo-terminals, as SlimeVR trackers or as a VMC performer (no hardware needed).
    Simulate(Box<cmd::simulate::SimulateArgs>),
    /// Accuracy of the orientation filters on the BROAD benchmark trials.
    EvalBroad(cmd::eval_broad::EvalBroadArgs),
    /// Record a BVH take from serial links, SlimeVR trackers, a VMC sender or the simulated
    /// suit (calibration included).
    Record(Box<cmd::record::RecordArgs>),
    /// Turn the journal of an interrupted recording into a BVH (or a glTF binary).
    Recover(cmd::recover::RecoverArgs),
    /// Solve a raw take again (other frame rate, calibration or filter) into a BVH (or a glTF binary).
    Resolve(cmd::resolve::ResolveArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Ports(args) => cmd::ports::run(args),
        Command::Convert(args) => cmd::convert::run(args),
        Command::Monitor(args) => cmd::monitor::run(args),
        Command::Simulate(args) => cmd::simulate::run(*args),
        Command::EvalBroad(args) => cmd::eval_broad::run(args),
        Command::Record(args) => cmd::record::run(*args),
        Command::Recover(args) => cmd::recover::run(args),
        Command::Resolve(args) => cmd::resolve::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            // An output still being written when the command gives up (a writer that
            // stalled, detached) will never be its file: no hidden temporary is left.
            mocap_record::files::remove_temporary_files();
            eprintln!("error: {err:#}");
            if cmd::is_usage_error(&err) {
                std::process::ExitCode::from(2)
            } else if err.downcast_ref::<cmd::Interrupted>().is_some() {
                std::process::ExitCode::from(130)
            } else {
                std::process::ExitCode::FAILURE
            }
        }
    }
}
