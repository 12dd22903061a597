//! Marks tests that need a system tool as ignored where it is missing (see ../../tests/tool_probe.rs).
include!("../../tests/tool_probe.rs");

fn main() {
    println!("cargo::rerun-if-changed=../../tests/tool_probe.rs");
    probe(Tool::PythonBvh);
    probe(Tool::PythonOsc);
}
