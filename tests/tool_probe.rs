// Detects, at build time, the system tools that some tests need, so that a test which cannot
// run here is marked ignored (and shows as such in `cargo test`'s summary) instead of
// passing silently. Included by the build scripts of the crates that have such tests:
// `include!("../../tests/tool_probe.rs");`, then `probe(Tool::…)` for each tool.
//
// Each tool sets a cfg (`has_simavr`, `has_xvfb`, `has_python_bvh`, `has_python_osc`,
// `has_tmpfs_mount`) that
// the tests use as `#[cfg_attr(not(has_simavr), ignore = "needs …")]`. Under `CI=true` every
// cfg is set whatever is installed: there a missing tool makes its tests fail, never skip.
// The build script reruns when `CI` or `PATH` change or something is installed into
// /usr/bin or Python's site-packages.

use std::path::Path;
use std::process::{Command, Stdio};

#[allow(dead_code)]
enum Tool {
    /// avr-gcc, Debian's Arduino core and simavr (the firmware simulation test).
    Simavr,
    /// xvfb-run (the demo's smoke test; Mesa's software Vulkan comes with it in .ci/run).
    Xvfb,
    /// python3 with the `bvh` package from PyPI (the independent BVH reader).
    PythonBvh,
    /// python3 with the `python-osc` package from PyPI (the independent VMC/OSC peer).
    PythonOsc,
    /// Mounting a tmpfs (root): the full-disk recording test.
    TmpfsMount,
}

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

fn succeeds(program: &str, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn python_output(code: &str) -> Option<String> {
    let out = Command::new("python3").args(["-c", code]).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
}

fn probe(tool: Tool) {
    let (cfg, missing) = match tool {
        Tool::Simavr => {
            let missing = if !succeeds("avr-gcc", &["--version"]) {
                Some("avr-gcc (apt-get install gcc-avr avr-libc arduino-core-avr)")
            } else if !Path::new("/usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h")
                .exists()
            {
                Some("the Arduino core (apt-get install arduino-core-avr)")
            } else if !Path::new("/usr/include/simavr/sim_avr.h").exists() {
                Some("simavr (apt-get install simavr libsimavr-dev libelf-dev)")
            } else {
                None
            };
            ("has_simavr", missing)
        }
        Tool::Xvfb => (
            "has_xvfb",
            (!succeeds("sh", &["-c", "command -v xvfb-run"]))
                .then_some("xvfb-run (apt-get install xvfb xauth mesa-vulkan-drivers)"),
        ),
        Tool::PythonBvh => {
            for dir in python_output("import site; print('\\n'.join(site.getsitepackages() + [site.getusersitepackages()]))")
                .unwrap_or_default()
                .lines()
                .filter(|d| Path::new(d).is_dir())
            {
                println!("cargo::rerun-if-changed={dir}");
            }
            (
                "has_python_bvh",
                python_output("import bvh")
                    .is_none()
                    .then_some("python3 with the bvh package (python3 -m pip install bvh==0.3)"),
            )
        }
        Tool::PythonOsc => {
            for dir in python_output("import site; print('\\n'.join(site.getsitepackages() + [site.getusersitepackages()]))")
                .unwrap_or_default()
                .lines()
                .filter(|d| Path::new(d).is_dir())
            {
                println!("cargo::rerun-if-changed={dir}");
            }
            (
                "has_python_osc",
                python_output("import pythonosc.osc_packet, pythonosc.udp_client")
                    .is_none()
                    .then_some("python3 with the python-osc package (python3 -m pip install python-osc==1.10.2)"),
            )
        }
        Tool::TmpfsMount => {
            let root = Command::new("id")
                .arg("-u")
                .output()
                .ok()
                .is_some_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
            (
                "has_tmpfs_mount",
                (!root).then_some("root, to mount a small tmpfs"),
            )
        }
    };
    println!("cargo::rustc-check-cfg=cfg({cfg})");
    println!("cargo::rerun-if-env-changed=CI");
    println!("cargo::rerun-if-env-changed=PATH");
    println!("cargo::rerun-if-changed=build.rs");
    if Path::new("/usr/bin").is_dir() {
        println!("cargo::rerun-if-changed=/usr/bin");
    }
    match missing {
        None => println!("cargo::rustc-cfg={cfg}"),
        Some(_) if in_ci() => println!("cargo::rustc-cfg={cfg}"),
        Some(what) => {
            println!("cargo::warning=tests that need {what} are marked ignored on this machine")
        }
    }
}
