//! Scripting hooks shared by the examples, so tests can run them under Xvfb:
//! `--calibrate-at SECS`, `--screenshot-at SECS=PATH` (repeatable), `--screenshot PATH` +
//! `--exit-after SECS`. Calibration of the example's actor is started with the same
//! message a key or button sends. At exit the example prints its frame-time statistics.

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};
use bevy_mocap::prelude::*;
use std::path::PathBuf;

/// The automation flags (flatten them into an example's own arguments).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct AutomationArgs {
    /// Quit after this many seconds.
    #[arg(long)]
    pub exit_after: Option<f64>,
    /// Save a screenshot here just before exiting (needs --exit-after).
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Save another screenshot at a time: SECS=PATH (repeatable).
    #[arg(long, value_parser = parse_timed_path)]
    pub screenshot_at: Vec<(f64, PathBuf)>,
    /// Start calibration at this time, as the UI does (default with the simulated suit: at
    /// start, so its prelude calibrates it).
    #[arg(long)]
    pub calibrate_at: Option<f64>,
}

/// Runs the script of [`AutomationArgs`] on the app's (first) actor.
pub struct AutomationPlugin {
    /// The flags.
    pub args: AutomationArgs,
    /// Whether the simulated suit runs (then calibration starts by itself at 0.3 s).
    pub simulated: bool,
    /// Printed before the frame-time statistics.
    pub name: &'static str,
}

#[derive(Resource)]
struct Script {
    args: AutomationArgs,
    simulated: bool,
    name: &'static str,
    calibrated: bool,
    shots_taken: Vec<PathBuf>,
    final_shot: Option<f64>,
    frame_times: Vec<f64>,
}

impl Plugin for AutomationPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Script {
            args: self.args.clone(),
            simulated: self.simulated,
            name: self.name,
            calibrated: false,
            shots_taken: Vec::new(),
            final_shot: None,
            frame_times: Vec::new(),
        })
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

/// Old files at the screenshot paths would look like finished screenshots: remove them.
fn clear_old_screenshots(script: Res<Script>) {
    let args = &script.args;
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
    time: Res<Time<Real>>,
    mut script: ResMut<Script>,
    mut actors: Query<(Entity, &mut MocapActor)>,
    mut exit: MessageWriter<AppExit>,
) {
    let t = time.elapsed_secs_f64();
    script.frame_times.push(time.delta_secs_f64());
    // With the simulated suit, calibrate during its prelude (T-pose hold 0–3 s) unless
    // the user chose a time; real sensors wait for the user.
    let calibrate_at = script.args.calibrate_at.or(script.simulated.then_some(0.3));
    if !script.calibrated
        && calibrate_at.is_some_and(|c| t >= c)
        && let Some((actor, mut settings)) = actors.iter_mut().next()
    {
        script.calibrated = true;
        if script.simulated {
            settings.calibration_settings.countdown = 1.0;
        }
        commands.write_message(StartCalibration { actor });
    }
    let shots: Vec<(f64, PathBuf)> = script.args.screenshot_at.clone();
    for (at, path) in shots {
        if t >= at && !script.shots_taken.contains(&path) {
            script.shots_taken.push(path.clone());
            commands
                .spawn(Screenshot::primary_window())
                .observe(save_to_disk(path));
        }
    }
    let Some(exit_after) = script.args.exit_after else {
        return;
    };
    if t < exit_after {
        return;
    }
    match (script.args.screenshot.clone(), script.final_shot) {
        (Some(path), None) => {
            script.final_shot = Some(t);
            commands
                .spawn(Screenshot::primary_window())
                .observe(save_to_disk(path));
        }
        // Wait (a few seconds at most) until every screenshot is on disk.
        (Some(_), Some(asked)) if t - asked < 5.0 && !all_saved(&script.args) => {}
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
                    "{}: {} frames, mean frame time {mean:.1} ms, p95 {p95:.1} ms",
                    script.name,
                    ms.len()
                );
            }
            exit.write(AppExit::Success);
        }
    }
}

fn all_saved(args: &AutomationArgs) -> bool {
    let saved = |p: &PathBuf| std::fs::metadata(p).is_ok_and(|m| m.len() > 0);
    args.screenshot.iter().all(saved) && args.screenshot_at.iter().all(|(_, p)| saved(p))
}
