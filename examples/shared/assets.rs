//! Where the examples find the repository's assets, and a glTF character given by path.

use bevy::asset::io::AssetSourceBuilder;
use bevy::prelude::*;
use std::path::{Path, PathBuf};

/// The repository's `assets/` (also when started from elsewhere by cargo, or with
/// `BEVY_ASSET_ROOT` set to the repository).
pub fn assets_dir() -> PathBuf {
    if let Ok(root) = std::env::var("BEVY_ASSET_ROOT") {
        return PathBuf::from(root).join("assets");
    }
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    if here.is_dir() {
        here
    } else {
        PathBuf::from("assets")
    }
}

/// Registers the `character://` asset source at the folder of a character file given on
/// the command line (before the asset plugin is added) and returns the asset path of its
/// first scene, `character://FILE#Scene0`.
#[allow(
    dead_code,
    reason = "each example includes this file; `layered` has no --character"
)]
pub fn character_source(app: &mut App, character: &Path) -> String {
    let dir = character
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    app.register_asset_source(
        "character",
        AssetSourceBuilder::platform_default(&dir.to_string_lossy(), None),
    );
    let file = character
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!("character://{file}#Scene0")
}
