//! Scripting hooks: `--calibrate-at`, `--screenshot-at`, `--screenshot` + `--exit-after`.
//! Calibration is started with the same message the UI button sends. At exit the demo
//! prints its frame-time statistics (used for the README's software-rendering figure).

use crate::avatar::AvatarRoot;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy_mocap::prelude::*;
use std::path::PathBuf;

pub struct AutomationPlugin;

impl Plugin for AutomationPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Script>()
            .add_systems(Startup, clear_old_screenshots)
            .add_systems(Update, run_script);
    }
}

/// `SECS=PATH`.
pub fn parse_timed_path(s: &str) -> Result<(f64, PathBuf), String> {
    let (t, p) = s
        .split_once('=')
        .ok_or_else(|| format!("expected SECS=PATH, got `{s}`"))?;
    let t: f64 = t
        .parse()
        .map_err(|_| format!("`{t}` is not a number of seconds"))?;
    if !(t.is_finite() && t >= 0.0) || p.is_empty() {
        return Err(format!("expected SECS=PATH, got `{s}`"));
    }
    Ok((t, PathBuf::from(p)))
}

#[derive(Resource, Default)]
struct Script {
    calibrated: bool,
    shots_taken: Vec<PathBuf>,
    final_shot: Option<f64>,
    frame_times: Vec<f64>,
}

/// Old files at the screenshot paths would look like finished screenshots: remove them.
fn clear_old_screenshots(args: Res<crate::Args>) {
    for path in args
        .screenshot
        .iter()
        .chain(args.screenshot_at.iter().map(|(_, p)| p))
    {
        let _ = std::fs::remove_file(path);
    }
}

fn run_script(
    mut commands: Commands,
    args: Res<crate::Args>,
    time: Res<Time<Real>>,
    mut script: ResMut<Script>,
    mut actors: Query<(&AvatarRoot, &mut MocapActor)>,
    mut exit: MessageWriter<AppExit>,
) {
    let t = time.elapsed_secs_f64();
    script.frame_times.push(time.delta_secs_f64());
    let Ok((root, mut actor)) = actors.single_mut() else {
        return;
    };
    // With the simulated suit, calibrate during its prelude (T-pose hold 0–3 s) unless
    // the user chose a time; real sensors (serial, SlimeVR, a VMC sender) wait for the user.
    let calibrate_at = args.calibrate_at.or(args.simulated().then_some(0.3));
    if !script.calibrated && calibrate_at.is_some_and(|c| t >= c) {
        script.calibrated = true;
        if args.simulated() {
            actor.calibration_settings.countdown = 1.0;
        }
        commands.write_message(StartCalibration { actor: root.actor });
    }
    for (at, path) in &args.screenshot_at {
        if t >= *at && !script.shots_taken.contains(path) {
            script.shots_taken.push(path.clone());
            commands
                .spawn(Screenshot::primary_window())
                .observe(save_to_disk(path.clone()));
        }
    }
    let Some(exit_after) = args.exit_after else {
        return;
    };
    if t < exit_after {
        return;
    }
    match (&args.screenshot, script.final_shot) {
        (Some(path), None) => {
            script.final_shot = Some(t);
            commands
                .spawn(Screenshot::primary_window())
                .observe(save_to_disk(path.clone()));
        }
        // Wait (a few seconds at most) until every screenshot is on disk.
        (Some(_), Some(asked)) if t - asked < 5.0 && !all_saved(&args) => {}
        _ => {
            let mut ms: Vec<f64> = script
                .frame_times
                .iter()
                .skip(10)
                .map(|d| d * 1000.0)
                .collect();
            ms.sort_by(f64::total_cmp);
            if !ms.is_empty() {
                let mean = ms.iter().sum::<f64>() / ms.len() as f64;
                let p95 = ms[(ms.len() as f64 * 0.95) as usize - usize::from(ms.len() > 1)];
                println!(
                    "live_avatar: {} frames, mean frame time {mean:.1} ms, p95 {p95:.1} ms",
                    ms.len()
                );
            }
            exit.write(AppExit::Success);
        }
    }
}

fn all_saved(args: &crate::Args) -> bool {
    let saved = |p: &PathBuf| std::fs::metadata(p).is_ok_and(|m| m.len() > 0);
    args.screenshot.iter().all(saved) && args.screenshot_at.iter().all(|(_, p)| saved(p))
}
