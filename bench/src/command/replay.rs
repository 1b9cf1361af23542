//! `tauguard replay RUN_DIR [--out DIR]`: re-run a recorded realtime run in
//! lockstep with exactly its measured hold intervals, and check that the
//! recorded sample sequence comes out bit for bit.

use std::process::ExitCode;

use anyhow::{Context, Result};
use tauguard::engine::SampleRecord;
use tauguard::{record, replay, Scenario};

use crate::cli::ReplayArgs;
use crate::{plot, print};

/// The first sample where two sequences differ (by bits), if any.
fn first_difference(a: &[SampleRecord], b: &[SampleRecord]) -> Option<usize> {
    let same = |x: &SampleRecord, y: &SampleRecord| {
        x.k == y.k
            && x.t.to_bits() == y.t.to_bits()
            && x.x.to_bits() == y.x.to_bits()
            && x.u.to_bits() == y.u.to_bits()
            && x.steps == y.steps
    };
    (0..a.len().max(b.len())).find(|&i| match (a.get(i), b.get(i)) {
        (Some(x), Some(y)) => !same(x, y),
        _ => true,
    })
}

/// Replay and compare.
pub fn run(a: ReplayArgs) -> Result<ExitCode> {
    let src = &a.run_dir;
    let scn = Scenario::load(&src.join("scenario.toml"))?;
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(src.join("summary.json")).context("reading summary.json")?,
    )?;
    anyhow::ensure!(
        summary["mode"] == "realtime",
        "{} is not a realtime run (mode {})",
        src.display(),
        summary["mode"]
    );
    let steps = summary["plant_steps"]
        .as_u64()
        .context("summary.json has no plant_steps")?;
    let events = replay::read_timing(&src.join("timing.csv")).context("reading timing.csv")?;
    let recorded =
        record::read_samples_csv(&src.join("samples.csv")).context("reading samples.csv")?;
    let result = replay::replay(&scn, &events, steps);
    let dir = a.out.unwrap_or_else(|| src.join("replay"));
    record::write_run(&dir, &scn, &result)?;
    if !a.no_plot {
        plot::run_plots(&dir, &scn, &result.samples, &result.trajectory)?;
    }
    print::summary(&result.summary);
    println!(
        "replayed      {} commands over {} plant steps from {}",
        events.len(),
        steps,
        src.join("timing.csv").display()
    );
    println!("run folder    {}", dir.display());
    match first_difference(&recorded, &result.samples) {
        None => {
            println!(
                "REPRODUCED    all {} recorded samples, bit for bit",
                recorded.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        Some(i) => {
            println!(
                "DIFFERS       at sample {i}: recorded {:?}, replayed {:?}",
                recorded.get(i),
                result.samples.get(i)
            );
            Ok(ExitCode::from(1))
        }
    }
}
