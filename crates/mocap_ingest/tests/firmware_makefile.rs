//! The firmware Makefile only ever makes files under `firmware/build/`: `make -B` once
//! "remade" the Arduino core's installed header `new` from `new.cpp` with make's built-in
//! rules (the header was a prerequisite in a dependency file), failed and deleted it,
//! breaking every later firmware build. Needs the Arduino core (the same tools as the
//! firmware simulation test).

use std::path::{Path, PathBuf};
use std::process::Command;

const CORE: &str = "/usr/share/arduino/hardware/arduino/avr/cores/arduino";

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware")
}

fn make(args: &[&str]) -> String {
    let out = Command::new("make")
        .arg("-C")
        .arg(firmware_dir())
        .args(args)
        .output()
        .expect("make runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "make {args:?} failed:\n{text}");
    text
}

/// The commands `make` prints, without its own `make: …` lines.
fn commands(text: &str) -> Vec<&str> {
    text.lines()
        .filter(|l| !l.starts_with("make:") && !l.starts_with("make["))
        .collect()
}

#[test]
#[cfg_attr(
    not(has_simavr),
    ignore = "needs avr-gcc and arduino-core-avr (apt-get install gcc-avr avr-libc arduino-core-avr)"
)]
fn make_never_treats_installed_files_as_targets() {
    // Build once so that dependency files exist, as after any real build.
    make(&["sim"]);
    // No rule can make an installed header, even when asked to and with -B.
    let new_header = format!("{CORE}/new");
    let asked = make(&["-n", "-B", &new_header]);
    assert!(
        commands(&asked).is_empty(),
        "make would run commands to make {new_header}:\n{asked}"
    );
    // Every output of a full forced rebuild lies under build/.
    let all = make(&["-n", "-B", "all", "sim"]);
    let mut outputs = 0;
    for line in commands(&all) {
        let words: Vec<&str> = line.split_whitespace().collect();
        for pair in words.windows(2) {
            if pair[0] == "-o" || pair[0] == "rcs" {
                outputs += 1;
                assert!(
                    pair[1].starts_with("build/"),
                    "`make -B` would write {} outside firmware/build: {line}",
                    pair[1]
                );
            }
        }
    }
    assert!(outputs > 20, "only {outputs} outputs in:\n{all}");
    // Dependency files name only files inside firmware/.
    let mut stack = vec![firmware_dir().join("build")];
    let mut dep_files = 0;
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "d") {
                dep_files += 1;
                let text = std::fs::read_to_string(&path).unwrap();
                for word in text.split_whitespace() {
                    let word = word.trim_end_matches(':');
                    assert!(
                        !word.starts_with('/') && !word.starts_with(".."),
                        "{} names {word}, outside firmware/",
                        path.display()
                    );
                }
            }
        }
    }
    assert!(dep_files > 10, "only {dep_files} dependency files");
}
