//! Shared helpers: a headless app (MinimalPlugins' task pool and time, plus transforms)
//! on manual time.

#![allow(dead_code)]

use bevy_app::{App, TaskPoolPlugin};
use bevy_mocap::prelude::*;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use std::time::Duration;

pub const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/bvh/cmu_131_01.bvh"
);

/// A headless app stepping `1 / fps` seconds per update.
pub fn app(plugin: MocapPlugin, fps: f64) -> App {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        TimePlugin,
        TransformPlugin,
        plugin,
    ));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / fps,
    )));
    app
}

/// The shared CMU clip, or `None` (with a message) when it is absent.
pub fn clip() -> Option<ClipSource> {
    match std::fs::read(CLIP) {
        Ok(bytes) => Some(ClipSource::Bytes(bytes.into())),
        Err(_) => {
            eprintln!("SKIPPED: {CLIP} is absent (the shared CMU clip)");
            None
        }
    }
}
