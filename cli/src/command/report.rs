//! `tauguard report RUN_DIR [--plot]`: the tables of a finished run, read
//! back from its files (summary.json and the .hlog histograms), and its
//! plots.

use std::process::ExitCode;

use anyhow::{Context, Result};
use tauguard::histo::{read_interval_log, NsHistogram};
use tauguard::report::RunReport;
use tauguard::{rows, Scenario};

use crate::cli::ReportArgs;
use crate::print;
use tauguard_plot::{self as plot, Marker, RGBColor, RED};

fn tag(log: &[(String, NsHistogram)], name: &str) -> Option<NsHistogram> {
    log.iter().find(|(t, _)| t == name).map(|(_, h)| h.clone())
}

/// Print (and plot) a finished run.
pub fn run(a: ReportArgs) -> Result<ExitCode> {
    let dir = &a.run_dir;
    let path = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let r: RunReport = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a tauguard run report", path.display()))?;
    print::summary(&r);
    let realtime = r.summary.mode == tauguard::report::RunMode::Realtime;
    if realtime {
        print::timing_tables(&r);
    }
    print::verdict(&r);
    if a.plot {
        let scn = Scenario::load(&dir.join("scenario.toml"))?;
        let samples = rows::read_samples(&dir.join("samples.csv"))?;
        let traj = rows::read_trajectory(&dir.join("trajectory.csv"))?;
        plot::run_plots(dir, &scn, &samples, &traj)?;
        if realtime {
            let plant = read_interval_log(&dir.join("plant.hlog"))?;
            let ctl = read_interval_log(&dir.join("controller.hlog"))?;
            let tau = scn.tau * 1e9;
            let mut marks = vec![Marker {
                label: format!("tau = {:.2} us", tau / 1e3),
                ns: tau,
                color: RGBColor(0, 150, 0),
            }];
            if let Some(ts) = scn.tau_star() {
                marks.push(Marker {
                    label: format!("tau* = {:.2} us", ts * 1e6),
                    ns: ts * 1e9,
                    color: RED,
                });
            }
            if let Some(h) = tag(&plant, "hold_ns") {
                plot::histogram(
                    &dir.join("hold-histogram.svg"),
                    &format!("{}: plant hold intervals", scn.name),
                    &h,
                    &marks,
                )?;
            }
            if let Some(h) = tag(&ctl, "period_ns") {
                plot::histogram(
                    &dir.join("period-histogram.svg"),
                    &format!("{}: controller periods", scn.name),
                    &h,
                    &marks,
                )?;
            }
            let named: Vec<(&str, NsHistogram)> = [
                ("wake latency", tag(&ctl, "wake_latency_ns")),
                ("staleness", tag(&ctl, "staleness_ns")),
                ("sample-to-actuation", tag(&plant, "actuation_ns")),
                ("transport", tag(&plant, "transport_ns")),
            ]
            .into_iter()
            .filter_map(|(n, h)| h.map(|h| (n, h)))
            .collect();
            let refs: Vec<(&str, &NsHistogram)> = named.iter().map(|(n, h)| (*n, h)).collect();
            plot::percentiles(
                &dir.join("latency-percentiles.svg"),
                &format!("{}: latencies", scn.name),
                &refs,
            )?;
        }
        println!("plots         {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
