//! `tauguard run SCENARIO`: launch the plant and controller processes over
//! iceoryx2 shared memory, wait for both, gather and print the run folder.

use std::process::ExitCode;

use anyhow::{Context, Result};
use tauguard::engine::Summary;
use tauguard::launch::{self, LaunchSpec, ProcessCommand};
use tauguard::record;

use crate::cli::RunArgs;
use crate::{plot, print};

/// This executable in a role: `tauguard plant ...` / `tauguard controller ...`
/// (so a fresh `cargo run --bin tauguard` has everything it starts).
pub fn self_role(role: &str) -> Result<ProcessCommand> {
    Ok(ProcessCommand {
        program: std::env::current_exe().context("locating the tauguard executable")?,
        args: vec![role.into()],
    })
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

/// Launch, gather, plot, print.
pub fn run(a: RunArgs) -> Result<ExitCode> {
    let scn = crate::command::load_scenario(&a.scenario)?;
    print::warnings(&scn);
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| record::default_run_dir(&scn.name));
    let spec = LaunchSpec {
        dir: dir.clone(),
        mode: a.mode,
        plant: plant_side(&a, &scn)?,
        controller: self_role("controller")?,
        peer_timeout: a.peer_timeout,
    };
    let stop = tauguard::stop::StopFlag::install().context("installing the signal handlers")?;
    let outcome =
        launch::launch_with_stop(&scn, &spec, &stop).context("launching the processes")?;
    let summary = launch::gather(&dir, &outcome).context("gathering the run folder")?;
    if outcome.interrupted {
        eprintln!(
            "run INTERRUPTED: {}",
            summary["verdict"].as_str().unwrap_or("")
        );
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
    let s: Summary =
        serde_json::from_value(summary.clone()).context("reading the plant's summary")?;
    if !a.no_plot {
        let samples = record::read_samples_csv(&dir.join("samples.csv"))?;
        let traj = record::read_trajectory_csv(&dir.join("trajectory.csv"))?;
        plot::run_plots(&dir, &scn, &samples, &traj)?;
    }
    print::summary(&s);
    if a.mode == tauguard::Mode::Realtime {
        print::timing_tables(&summary);
        if let Some(v) = summary["verdict"].as_str() {
            println!("VERDICT       {v}");
        }
    }
    if let Some(rtt) = summary.pointer("/plant/handshake_rtt_ns") {
        let g = |k: &str| rtt.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        println!(
            "handshake     round trip p50 {} ns  p99 {} ns  p99.9 {} ns  max {} ns",
            g("p50"),
            g("p99"),
            g("p999"),
            g("max")
        );
    }
    println!("run folder    {}", dir.display());
    Ok(if s.held() || !a.check {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
