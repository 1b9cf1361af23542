//! `tauguard sim SCENARIO [--out DIR]`: the in-process lockstep engine.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tauguard::engine;

use crate::cli::SimArgs;
use crate::print;
use tauguard_plot as plot;

/// A progress bar that stays hidden for the first second, so short runs
/// print nothing but their result.
pub struct LateBar {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
}

impl LateBar {
    /// A hidden bar over `0..=1000` (never shown when `quiet`).
    pub fn new(label: &str, quiet: bool) -> Self {
        let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({elapsed}, eta {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_message(label.to_string());
        LateBar {
            bar,
            start: Instant::now(),
            // Quiet: as if already shown, so it never is.
            shown: quiet,
        }
    }

    /// Report progress as a fraction in `[0, 1]`.
    pub fn set(&mut self, fraction: f64) {
        if !self.shown && self.start.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_position((fraction * 1000.0) as u64);
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// Simulate, write the run folder, print the summary and the verdict.
pub fn run(a: SimArgs) -> Result<u8> {
    let scn = crate::command::load_with(&a.scn)?;
    print::warnings(&scn);
    let dir = crate::command::out_dir(&a.out, &scn.name)?;
    let start = std::time::SystemTime::now();
    let mut bar = LateBar::new(&scn.name, a.quiet || a.json);
    let stop = tauguard::stop::StopFlag::install().context("installing the signal handlers")?;
    let premise = tauguard::premise::Premise::of(&scn);
    let result = engine::run_with(&scn, &stop, &premise, |f| bar.set(f));
    bar.finish();
    // The loop ended (a signal ends it early): what follows must end too.
    crate::guard::after_stop_exit_within(&stop, &dir, crate::guard::GRACE);
    let mut report = engine::write_run(&dir, &scn, &result).map_err(|e| {
        crate::command::coded(
            tauguard::exit::IO,
            format!("writing run folder {}: {e}", dir.display()),
        )
    })?;
    report.provenance = Some(crate::command::provenance(&scn, start));
    tauguard::records::write_json(&dir.join("summary.json"), &report)
        .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    if !a.no_plot && !report.interrupted && !stop.requested() {
        let samples = result.samples();
        let ctx = plot::Context::of_run(&dir, &scn, &report);
        for w in plot::run_plots(&dir, &scn, &samples, &result.records().trajectory, &ctx) {
            eprintln!("WARNING: {w}");
        }
    }
    if a.json {
        let failure = report.interrupted.then(|| {
            crate::json::failure(
                "sim",
                tauguard::exit::INTERRUPTED,
                "interrupted (SIGINT or SIGTERM): the run folder holds the run up to it".into(),
            )
        });
        crate::command::print_json(&report, Some(&dir), failure)?;
    } else {
        print::summary(&report);
        print::verdict(&report);
        println!("run folder    {}", dir.display());
    }
    if report.interrupted {
        return Ok(tauguard::exit::INTERRUPTED);
    }
    if let Some(code) = crate::guard::interrupted(&stop) {
        return Ok(code);
    }
    Ok(if report.passes() || !a.check {
        tauguard::exit::OK
    } else {
        tauguard::exit::VERDICT_FAILED
    })
}
