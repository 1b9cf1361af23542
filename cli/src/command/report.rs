//! `tauguard report RUN_DIR [--plot]`: the tables of a finished run, read
//! back from its files (summary.json and the .hlog histograms), and its
//! plots. A failed run's folder is read from whatever it holds.

use anyhow::Result;
use tauguard::histo::{read_interval_log, NsHistogram};
use tauguard::{rows, Scenario};

use super::coded;
use crate::cli::ReportArgs;
use crate::print;
use tauguard_plot::{self as plot, Marker, RGBColor, RED};

fn tag(log: &[(String, NsHistogram)], name: &str) -> Option<NsHistogram> {
    log.iter().find(|(t, _)| t == name).map(|(_, h)| h.clone())
}

/// Print (and plot) a run.
pub fn run(a: ReportArgs) -> Result<u8> {
    let dir = &a.run_dir;
    // The plots go into the run folder: one tauguard wrote, not in use.
    if a.plot && dir.is_dir() {
        super::reopen("report --plot", dir)?;
    }
    let (r, note) = super::load_report(dir)?;
    if let Some(n) = &note {
        eprintln!("NOTE: {n}");
    }
    // The records must be whole: a cut or edited samples.csv is an error,
    // not a run.
    let samples_path = dir.join("samples.csv");
    let samples = match rows::read_samples(&samples_path) {
        Ok(s) => Some(s),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            eprintln!("NOTE: {} is missing", samples_path.display());
            None
        }
        Err(e) => return Err(coded(2, format!("reading {}: {e}", samples_path.display()))),
    };
    if let Some(s) = &samples {
        let dropped = r.plant.as_ref().map_or(0, |p| {
            p.recorders
                .iter()
                .filter(|(f, _)| f == "samples.csv")
                .map(|(_, st)| st.dropped)
                .sum::<u64>()
        });
        if r.complete && dropped == 0 && s.len() as u64 != r.summary.samples {
            return Err(coded(
                2,
                format!(
                    "{} holds {} samples, its summary counts {}: the records were changed after the run",
                    samples_path.display(),
                    s.len(),
                    r.summary.samples
                ),
            ));
        }
    }
    if !a.json {
        print::summary(&r);
    }
    let realtime = r.summary.mode == tauguard::report::RunMode::Realtime;
    if realtime && !a.json {
        print::timing_tables(&r);
    }
    if !a.json {
        print::verdict(&r);
    }
    if a.plot {
        let scn_path = dir.join("scenario.toml");
        let scn = Scenario::load(&scn_path)?;
        let samples = match samples {
            Some(s) => s,
            None => {
                return Err(coded(
                    2,
                    format!("no plots: {} is missing", samples_path.display()),
                ))
            }
        };
        let traj_path = dir.join("trajectory.csv");
        let traj = rows::read_trajectory(&traj_path)
            .map_err(|e| coded(2, format!("reading {}: {e}", traj_path.display())))?;
        let ctx = plot::Context::of_run(dir, &scn, &r);
        let mut warnings = plot::run_plots(dir, &scn, &samples, &traj, &ctx);
        if realtime {
            let read = |name: &str| {
                let p = dir.join(name);
                match read_interval_log(&p) {
                    Ok(l) => l,
                    Err(e) => {
                        eprintln!("NOTE: {e}: its plots are not drawn");
                        Vec::new()
                    }
                }
            };
            let plant = read("plant.hlog");
            let ctl = read("controller.hlog");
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
            let h_ns = scn.plant.h * 1e9;
            for (name, file, what) in [
                ("hold_ns", "hold-histogram.svg", "plant hold intervals"),
                (
                    "age_ns",
                    "age-histogram.svg",
                    "age of the command's sample at replacement",
                ),
            ] {
                if let Some(h) = tag(&plant, name) {
                    let title = ctx.title(what);
                    warnings
                        .extend(plot::histogram(&dir.join(file), &title, &h, &marks, None).err());
                    let zoom = file.replace(".svg", "-zoom.svg");
                    warnings.extend(
                        plot::histogram(
                            &dir.join(&zoom),
                            &format!("{title}, one bin per plant step"),
                            &h,
                            &marks,
                            Some(h_ns),
                        )
                        .err(),
                    );
                }
            }
            if let Some(h) = tag(&ctl, "period_ns") {
                warnings.extend(
                    plot::histogram(
                        &dir.join("period-histogram.svg"),
                        &ctx.title("controller periods"),
                        &h,
                        &marks,
                        None,
                    )
                    .err(),
                );
            }
            let named: Vec<(&str, NsHistogram)> = [
                ("wake latency", tag(&ctl, "wake_latency_ns")),
                ("staleness", tag(&ctl, "staleness_ns")),
                ("sample-to-actuation", tag(&plant, "delay_ns")),
                ("transport", tag(&plant, "transport_ns")),
            ]
            .into_iter()
            .filter_map(|(n, h)| h.map(|h| (n, h)))
            .collect();
            let refs: Vec<(&str, &NsHistogram)> = named.iter().map(|(n, h)| (*n, h)).collect();
            if !refs.is_empty() {
                warnings.extend(
                    plot::percentiles_with(
                        &dir.join("latency-percentiles.svg"),
                        &ctx.title("latencies"),
                        &refs,
                        scn.tau_star().map(|t| t * 1e9),
                    )
                    .err(),
                );
            }
        }
        for w in warnings {
            eprintln!("WARNING: {w}");
        }
        if !a.json {
            println!("plots         {}", dir.display());
        }
    }
    // Last: the plots may still fail, and the document is the outcome.
    if a.json {
        super::print_json(&r, Some(dir), None)?;
    }
    Ok(tauguard::exit::OK)
}
