//! `tauguard replay RUN_DIR [--out DIR]`: re-run a recorded realtime run in
//! lockstep with exactly its measured hold intervals, and check that the
//! recorded sample sequence comes out bit for bit.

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
pub fn run(a: ReplayArgs) -> Result<u8> {
    let src = &a.run_dir;
    let (recorded_report, note): (RunReport, _) = crate::command::load_report(src)?;
    if let Some(n) = note {
        eprintln!("NOTE: {n}");
    }
    let scn = Scenario::load(&src.join("scenario.toml"))?;
    anyhow::ensure!(
        recorded_report.summary.mode == RunMode::Realtime,
        "{} is not a realtime run (it is a {} run): replay re-runs a realtime run's measured timing",
        src.display(),
        recorded_report.summary.mode
    );
    let timing_path = src.join("timing.csv");
    let timing = rows::read_timing(&timing_path)
        .with_context(|| format!("reading {}", timing_path.display()))?;
    let samples_path = src.join("samples.csv");
    let recorded = rows::read_samples(&samples_path)
        .with_context(|| format!("reading {}", samples_path.display()))?;
    let steps = replay::length(&scn, recorded_report.summary.plant_steps, &recorded);
    if steps != recorded_report.summary.plant_steps {
        eprintln!(
            "NOTE: summary.json says plant_steps = {}, which the scenario ({} steps) and samples.csv (through step {}) do not allow; replaying {steps} steps",
            recorded_report.summary.plant_steps,
            scn.total_steps,
            replay::recorded_end(&scn, &recorded).min(scn.total_steps)
        );
    }
    let dir = match &a.out {
        Some(d) => {
            crate::command::prepare_out("--out", d, a.force)?;
            d.clone()
        }
        // The default folder is the replay's own: each replay rewrites what
        // the last one wrote there (and nothing else).
        None => {
            let d = src.join("replay");
            crate::command::prepare_out("the replay folder", &d, true)?;
            d
        }
    };
    let start = std::time::SystemTime::now();
    let result = replay::replay(&scn, &timing, steps);
    let mut report = engine::write_run(&dir, &scn, &result)
        .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    report.provenance = Some(crate::command::provenance(&scn, start));
    tauguard::records::write_json(&dir.join("summary.json"), &report)
        .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    let samples = result.samples();
    if !a.no_plot {
        let ctx = plot::Context::of_run(&dir, &scn, &report);
        for w in plot::run_plots(&dir, &scn, &samples, &result.records().trajectory, &ctx) {
            eprintln!("WARNING: {w}");
        }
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
            Ok(tauguard::exit::OK)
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
                "DIFFERS       at sample {i}: recorded {}, replayed {} (exit 1)",
                show(recorded.get(i)),
                show(samples.get(i))
            );
            Ok(tauguard::exit::VERDICT_FAILED)
        }
    }
}
