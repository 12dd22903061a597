//! Running the built `mocap` binary from the CLI tests.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The binary cargo built for these tests.
pub const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");

/// A fresh, empty folder `mocap_cli_<kind>_<name>_<pid>` in the system's temporary folder.
pub fn temp_dir(kind: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_cli_{kind}_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `mocap ARGS` to the end.
pub fn mocap(args: &[&str]) -> Output {
    Command::new(MOCAP).args(args).output().unwrap()
}

/// What a run printed, stdout then stderr.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
