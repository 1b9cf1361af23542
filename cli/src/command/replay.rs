//! `tauguard replay RUN_DIR [--out DIR]`: re-run a recorded realtime run in
//! lockstep with exactly its measured hold intervals, and check that the
//! recorded sample sequence comes out bit for bit.

use std::process::ExitCode;

use anyhow::{Context, Result};
use tauguard::report::{RunMode, RunReport};
use tauguard::rows::{self, SampleRecord};
use tauguard::{engine, replay, Scenario};

use crate::cli::ReplayArgs;
use crate::print;
use tauguard_plot as plot;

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
    let path = src.join("summary.json");
    let recorded_report: RunReport = serde_json::from_str(
        &std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("{} is not a tauguard run report", path.display()))?;
    anyhow::ensure!(
        recorded_report.summary.mode == RunMode::Realtime,
        "{} is not a realtime run (mode {})",
        src.display(),
        recorded_report.summary.mode
    );
    let steps = recorded_report.summary.plant_steps;
    let timing = rows::read_timing(&src.join("timing.csv")).context("reading timing.csv")?;
    let recorded = rows::read_samples(&src.join("samples.csv")).context("reading samples.csv")?;
    let result = replay::replay(&scn, &timing, steps);
    let dir = a.out.unwrap_or_else(|| src.join("replay"));
    let report = engine::write_run(&dir, &scn, &result)?;
    let samples = result.samples();
    if !a.no_plot {
        plot::run_plots(&dir, &scn, &samples, &result.records().trajectory)?;
    }
    print::summary(&report);
    print::verdict(&report);
    println!(
        "replayed      {} timing rows over {} plant steps from {}",
        timing.len(),
        steps,
        src.join("timing.csv").display()
    );
    println!("run folder    {}", dir.display());
    match first_difference(&recorded, &samples) {
        None => {
            println!(
                "REPRODUCED    all {} recorded samples, bit for bit",
                recorded.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        Some(i) => {
            let show = |r: Option<&SampleRecord>| {
                r.map_or("(none)".to_string(), |r| {
                    format!(
                        "k {} t_k {} x_k {} u_k {} steps {}",
                        r.k, r.t, r.x, r.u, r.steps
                    )
                })
            };
            println!(
                "DIFFERS       at sample {i}: recorded {}, replayed {}",
                show(recorded.get(i)),
                show(samples.get(i))
            );
            Ok(ExitCode::from(1))
        }
    }
}
