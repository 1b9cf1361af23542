//! `tauguard run SCENARIO`: launch the plant and controller processes over
//! iceoryx2 shared memory, wait for both, gather and print the run folder.

use std::process::ExitCode;

use anyhow::{Context, Result};
use tauguard::launch::{self, LaunchSpec, ProcessCommand};
use tauguard::{records, rows};

use crate::cli::RunArgs;
use crate::print;
use tauguard_plot as plot;

/// This executable in a role (`tauguard plant` / `tauguard controller`).
pub fn self_role(role: &str) -> Result<ProcessCommand> {
    Ok(launch::this_executable(role)?)
}

/// Find a driver program: a path as given, else next to this executable or
/// in its `examples/` folder (where cargo puts the example drivers), else
/// the PATH.
fn resolve(program: &std::path::Path) -> std::path::PathBuf {
    if program.components().count() > 1 || program.exists() {
        return program.to_path_buf();
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|p| p.to_path_buf()))
    {
        for cand in [dir.join(program), dir.join("examples").join(program)] {
            if cand.exists() {
                return cand;
            }
        }
    }
    program.to_path_buf()
}

/// The plant side to start: --plant-command, the scenario's [driver], or
/// this executable's built-in plant.
fn plant_side(a: &RunArgs, scn: &tauguard::Scenario) -> Result<ProcessCommand> {
    if let Some(p) = &a.plant_command {
        return Ok(ProcessCommand {
            program: resolve(p),
            args: a.plant_arg.iter().map(Into::into).collect(),
        });
    }
    if let Some(cmd) = &scn.driver_command {
        return Ok(ProcessCommand {
            program: resolve(std::path::Path::new(&cmd[0])),
            args: cmd[1..].iter().map(Into::into).collect(),
        });
    }
    self_role("plant")
}

/// The controller side to start: --controller-command, the scenario's
/// [controller] command, or this executable's built-in controller.
fn controller_side(a: &RunArgs, scn: &tauguard::Scenario) -> Result<ProcessCommand> {
    let words: Option<Vec<String>> = match &a.controller_command {
        Some(c) => Some(c.split_whitespace().map(str::to_string).collect()),
        None => scn.controller_command.clone(),
    };
    match words {
        Some(w) if !w.is_empty() => Ok(ProcessCommand {
            program: resolve(std::path::Path::new(&w[0])),
            args: w[1..].iter().map(Into::into).collect(),
        }),
        Some(_) => anyhow::bail!("--controller-command: empty (give the program to start)"),
        None => self_role("controller"),
    }
}

/// Launch, gather, plot, print.
pub fn run(a: RunArgs) -> Result<ExitCode> {
    let scn = crate::command::load_scenario(&a.scenario)?;
    print::warnings(&scn);
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| records::default_run_dir(&scn.name));
    let spec = LaunchSpec {
        dir: dir.clone(),
        mode: a.mode,
        plant: plant_side(&a, &scn)?,
        controller: controller_side(&a, &scn)?,
        peer_timeout: a.peer_timeout,
    };
    let stop = tauguard::stop::StopFlag::install().context("installing the signal handlers")?;
    let outcome =
        launch::launch_with_stop(&scn, &spec, &stop).context("launching the processes")?;
    let report =
        launch::gather(&scn, &dir, a.mode, &outcome).context("gathering the run folder")?;
    if outcome.interrupted {
        eprintln!("run INTERRUPTED: {}", report.verdict_line());
        eprintln!("  {} / {}", outcome.plant.how, outcome.controller.how);
        eprintln!(
            "run folder    {} (records up to the interruption)",
            dir.display()
        );
        return Ok(ExitCode::from(outcome.exit_code()));
    }
    if !outcome.ok() {
        eprintln!("run FAILED:");
        for p in [&outcome.plant, &outcome.controller] {
            eprintln!("  {} (pid {}, after {:.3} s)", p.how, p.pid, p.wall_seconds);
        }
        if let Some(r) = outcome.first_failure {
            eprintln!(
                "  first to fail: {}; see {}",
                r.name(),
                dir.join(format!("{}.log", r.name())).display()
            );
        }
        eprintln!(
            "run folder    {} (records up to the failure)",
            dir.display()
        );
        // The first to fail's code (README: "the launcher exits with the
        // failing process's code").
        return Ok(ExitCode::from(outcome.exit_code()));
    }
    if !a.no_plot {
        let samples = rows::read_samples(&dir.join("samples.csv"))?;
        let traj = rows::read_trajectory(&dir.join("trajectory.csv"))?;
        plot::run_plots(&dir, &scn, &samples, &traj)?;
    }
    print::summary(&report);
    if a.mode == tauguard::Mode::Realtime {
        print::timing_tables(&report);
    }
    if let Some(rtt) = report.plant.as_ref().and_then(|p| p.handshake_rtt_ns) {
        println!(
            "handshake     round trip p50 {} ns  p99 {} ns  p99.9 {} ns  max {} ns",
            rtt.p50, rtt.p99, rtt.p999, rtt.max
        );
    }
    print::verdict(&report);
    println!("run folder    {}", dir.display());
    Ok(if report.passes() || !a.check {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
