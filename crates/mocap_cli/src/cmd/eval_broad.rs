//! `mocap eval-broad DIR [--filter NAME|all] [--json]`: accuracy of the orientation filters on
//! the BROAD benchmark trials in DIR (the dataset's `.mat` files).
//!
//! Errors are RMS degrees over each trial's movement phase, with BROAD's definitions (see
//! [`mocap_broad`]); every filter starts from the trial's first sample.
//!
//! `--json` prints one object:
//! ```text
//! {"filters": {NAME: {"6d": {"total": …, "heading": …, "inclination": …}, "9d": {…}}},
//!  "trials":  {TRIAL: {NAME: {"6d": {…}, "9d": {…}}}}}
//! ```
//! `filters` holds the means over all trials, `trials` the same numbers for each trial (keyed by
//! file stem). For 6D only `inclination` is meaningful (6D heading is arbitrary).

use anyhow::{Context, bail};
use clap::Args;
use mocap_broad::{ModeErrors, Rmse, Trial, evaluate_trial, trial_files};
use mocap_core::fusion::FilterKind;
use serde_json::{Map, Value, json};
use std::path::PathBuf;

/// Arguments of `mocap eval-broad`.
#[derive(Args)]
pub struct EvalBroadArgs {
    /// Directory with the BROAD `.mat` trial files.
    dir: PathBuf,
    /// Filter to evaluate (complementary, kalman, madgwick, mahony, vqf) or `all`.
    #[arg(long, default_value = "all")]
    filter: String,
    /// Print JSON instead of tables.
    #[arg(long)]
    json: bool,
}

/// Runs `mocap eval-broad`.
pub fn run(args: EvalBroadArgs) -> anyhow::Result<()> {
    let kinds: Vec<FilterKind> = if args.filter.eq_ignore_ascii_case("all") {
        FilterKind::ALL.to_vec()
    } else {
        match FilterKind::from_name(&args.filter) {
            Some(k) => vec![k],
            None => {
                let names: Vec<_> = FilterKind::ALL.iter().map(|k| k.name()).collect();
                bail!(
                    "unknown filter `{}`; expected one of {} or all",
                    args.filter,
                    names.join(", ")
                );
            }
        }
    };
    if !args.dir.is_dir() {
        bail!(
            "{} is not a directory (does it exist?): give the directory that holds the BROAD `.mat` trials",
            args.dir.display()
        );
    }
    let files = trial_files(&args.dir)?;
    if files.is_empty() {
        bail!("no .mat files in {}", args.dir.display());
    }
    let mut results: Vec<(String, Vec<ModeErrors>)> = Vec::new();
    if !args.json {
        outln!(
            "{:<44} {:<14} {:>8} {:>9} {:>10} {:>8}",
            "TRIAL",
            "FILTER",
            "6D INCL",
            "9D TOTAL",
            "9D HEADING",
            "9D INCL"
        );
    }
    for file in &files {
        let trial = Trial::load(file).with_context(|| format!("loading {}", file.display()))?;
        let errors: Vec<ModeErrors> = kinds
            .iter()
            .map(|k| evaluate_trial(&trial, &|mode| k.build(mode)))
            .collect();
        if !args.json {
            for (k, e) in kinds.iter().zip(&errors) {
                print_row(&trial.name, k.name(), e);
            }
        }
        results.push((trial.name, errors));
    }
    let means: Vec<ModeErrors> = (0..kinds.len())
        .map(|i| ModeErrors::mean(results.iter().map(|(_, e)| &e[i])))
        .collect();
    if args.json {
        let mut filters = Map::new();
        for (k, m) in kinds.iter().zip(&means) {
            filters.insert(k.name().into(), modes_json(m));
        }
        let mut trials = Map::new();
        for (name, errors) in &results {
            let per: Map<String, Value> = kinds
                .iter()
                .zip(errors)
                .map(|(k, e)| (k.name().to_string(), modes_json(e)))
                .collect();
            trials.insert(name.clone(), Value::Object(per));
        }
        outln!(
            "{}",
            serde_json::to_string_pretty(&json!({"filters": filters, "trials": trials}))?
        );
    } else {
        outln!();
        outln!(
            "mean over {} trials (degrees, RMSE over the movement phase):",
            results.len()
        );
        for (k, m) in kinds.iter().zip(&means) {
            print_row("", k.name(), m);
        }
    }
    Ok(())
}

fn print_row(trial: &str, filter: &str, e: &ModeErrors) {
    outln!(
        "{:<44} {:<14} {:>8.3} {:>9.3} {:>10.3} {:>8.3}",
        trial,
        filter,
        e.six.inclination,
        e.nine.total,
        e.nine.heading,
        e.nine.inclination
    );
}

fn rmse_json(r: &Rmse) -> Value {
    json!({"total": r.total, "heading": r.heading, "inclination": r.inclination})
}

fn modes_json(e: &ModeErrors) -> Value {
    json!({"6d": rmse_json(&e.six), "9d": rmse_json(&e.nine)})
}
