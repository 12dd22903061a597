//! Running the built `mocap` binary from the CLI tests.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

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

/// `mocap simulate --pty --link-dir DIR ARGS…` (stdout and stderr piped), once it has
/// announced its five links (`link N: …`); returns the process and the links' paths in
/// link order (`DIR/link0`, …).
pub fn simulated_links(dir: &Path, args: &[&str]) -> (Child, Vec<String>) {
    let mut sim = Command::new(MOCAP)
        .args(["simulate", "--pty", "--link-dir", dir.to_str().unwrap()])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(sim.stdout.take().unwrap());
    let mut line = String::new();
    for _ in 0..5 {
        line.clear();
        stdout.read_line(&mut line).unwrap();
        assert!(line.starts_with("link "), "{line}");
    }
    let links = (0..5)
        .map(|l| dir.join(format!("link{l}")).to_string_lossy().into_owned())
        .collect();
    (sim, links)
}

/// `--port P` for each of `links`.
pub fn port_args(links: &[String]) -> Vec<String> {
    links
        .iter()
        .flat_map(|l| ["--port".to_string(), l.clone()])
        .collect()
}

/// The lines `child` writes to its stderr (piped), as they come, on a thread of their
/// own; the channel ends when the child closes it.
pub fn lines_of(child: &mut Child) -> std::sync::mpsc::Receiver<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().expect("stderr is piped");
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    rx
}
