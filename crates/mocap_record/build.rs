//! Marks tests that need a system tool as ignored where it is missing (see ../../tests/tool_probe.rs).
include!("../../tests/tool_probe.rs");

fn main() {
    println!("cargo::rerun-if-changed=../../tests/tool_probe.rs");
    probe(Tool::PythonBvh);
    probe(Tool::TmpfsMount);
    probe_python_gltf();
    probe_blender();
}

/// `has_python_gltf`: python3 with `pygltflib` (tests/read_glb.py, the independent .glb
/// check), decided exactly as `probe` decides the shared tools (set under CI=true).
fn probe_python_gltf() {
    let missing = python_output("import pygltflib")
        .is_none()
        .then_some("python3 with the pygltflib package (python3 -m pip install pygltflib==1.16.5)");
    println!("cargo::rustc-check-cfg=cfg(has_python_gltf)");
    println!("cargo::rerun-if-changed=tests/read_glb.py");
    match missing {
        None => println!("cargo::rustc-cfg=has_python_gltf"),
        Some(_) if in_ci() => println!("cargo::rustc-cfg=has_python_gltf"),
        Some(what) => {
            println!("cargo::warning=tests that need {what} are marked ignored on this machine")
        }
    }
}

/// `has_blender`: Blender with its glTF importer and numpy, headless
/// (tests/blender_glb.py), decided as `probe` decides the shared tools.
fn probe_blender() {
    let works = succeeds(
        "blender",
        &[
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python-expr",
            "import numpy, io_scene_gltf2",
        ],
    );
    let missing = (!works).then_some("Blender (apt-get install blender python3-numpy)");
    println!("cargo::rustc-check-cfg=cfg(has_blender)");
    println!("cargo::rerun-if-changed=tests/blender_glb.py");
    match missing {
        None => println!("cargo::rustc-cfg=has_blender"),
        Some(_) if in_ci() => println!("cargo::rustc-cfg=has_blender"),
        Some(what) => {
            println!("cargo::warning=tests that need {what} are marked ignored on this machine")
        }
    }
}
