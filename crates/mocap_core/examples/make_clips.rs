//! Writes the synthetic clips of `mocap_core::sim::synthetic::library` as canonical-skeleton
//! BVH into `assets/clips/synthetic/` (`<name>.bvh`), replacing what is there:
//!
//! ```sh
//! cargo run -p mocap_core --example make_clips
//! ```
//!
//! A unit test in `mocap_core::sim::synthetic` regenerates them in memory and fails if the
//! committed files differ, so run this after changing a motion.

use mocap_core::sim::synthetic::{LIBRARY_HEIGHT, library, library_bvh};
use mocap_core::skeleton::Skeleton;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/synthetic");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let skeleton = Skeleton::humanoid(LIBRARY_HEIGHT)?;
    for clip in library(&skeleton)? {
        let path = dir.join(format!("{}.bvh", clip.name));
        let text = library_bvh(&skeleton, &clip);
        std::fs::write(&path, &text)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        println!(
            "{}: {} frames ({:.2} s), {} KiB",
            path.display(),
            clip.clip.poses().len(),
            clip.clip.duration(),
            text.len() / 1024
        );
    }
    Ok(())
}
