//! `tauguard run SCENARIO`: launch the plant and controller processes over
//! iceoryx2 shared memory, wait for both, gather and print the run folder.

use anyhow::{Context, Result};
use tauguard::launch::{self, LaunchOutcome, LaunchSpec, ProcessCommand};
use tauguard::{exit, rows};

use super::coded;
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
pub fn resolve(program: &std::path::Path) -> std::path::PathBuf {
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

/// The external plant side a scenario or `--plant-command` names, if any.
pub fn driver_side(
    plant_command: Option<&std::path::Path>,
    plant_args: &[String],
    scn: &tauguard::Scenario,
) -> Option<ProcessCommand> {
    if let Some(p) = plant_command {
        return Some(ProcessCommand {
            program: resolve(p),
            args: plant_args.iter().map(Into::into).collect(),
        });
    }
    scn.driver_command.as_ref().map(|cmd| ProcessCommand {
        program: resolve(std::path::Path::new(&cmd[0])),
        args: cmd[1..].iter().map(Into::into).collect(),
    })
}

/// The plant side to start: --plant-command, the scenario's [driver], or
/// this executable's built-in plant.
fn plant_side(a: &RunArgs, scn: &tauguard::Scenario) -> Result<ProcessCommand> {
    match driver_side(a.plant_command.as_deref(), &a.plant_arg, scn) {
        Some(d) => Ok(d),
        None => self_role("plant"),
    }
}

/// Print how the processes failed, with the last lines each printed (kept
/// by the launcher, so they are there even when the logs could not be
/// written).
pub fn print_failure(outcome: &LaunchOutcome, dir: &std::path::Path) {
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
    for (role, out) in ["plant", "controller"].iter().zip(&outcome.output) {
        if let Some(e) = &out.log_error {
            eprintln!("  {role}'s log was not written whole: {e}");
        }
        for l in out.last_lines(4) {
            eprintln!("  {role}> {l}");
        }
    }
}

/// The run's verdict line, however the run ended: on stdout, or with
/// `--json` (stdout holds the one JSON document, which has it too) on
/// stderr.
fn say_verdict(report: &tauguard::report::RunReport, json: bool) {
    if json {
        eprintln!("VERDICT       {}", report.verdict_line());
    } else {
        print::verdict(report);
    }
}

/// How the run failed, in one line: the first process to fail, and the
/// last line it printed.
fn failure_line(outcome: &LaunchOutcome) -> String {
    let first = usize::from(outcome.first_failure == Some(tauguard::report::Role::Controller));
    let p = [&outcome.plant, &outcome.controller][first];
    match outcome.output[first].last_lines(1).first() {
        Some(line) => format!("{}: {line}", p.how),
        None => p.how.clone(),
    }
}

/// The external controller a scenario's [controller] command or
/// `--controller-command` names, if any.
pub fn external_controller(
    controller_command: Option<&str>,
    scn: &tauguard::Scenario,
) -> Result<Option<ProcessCommand>> {
    let words: Option<Vec<String>> = match controller_command {
        Some(c) => Some(c.split_whitespace().map(str::to_string).collect()),
        None => scn.controller_command.clone(),
    };
    match words {
        Some(w) if !w.is_empty() => Ok(Some(ProcessCommand {
            program: resolve(std::path::Path::new(&w[0])),
            args: w[1..].iter().map(Into::into).collect(),
        })),
        Some(_) => Err(coded(
            exit::BAD_INPUT,
            "--controller-command: empty (give the program to start)".to_string(),
        )),
        None => Ok(None),
    }
}

/// The controller side to start: --controller-command, the scenario's
/// [controller] command, or this executable's built-in controller.
fn controller_side(a: &RunArgs, scn: &tauguard::Scenario) -> Result<ProcessCommand> {
    match external_controller(a.controller_command.as_deref(), scn)? {
        Some(c) => Ok(c),
        None => self_role("controller"),
    }
}

/// The scenario with `--controller-command` as its `[controller] command`,
/// so that the processes and the run's report know the controller is not
/// tauguard's (its law is the user's, not `controller.law`).
fn with_controller_command(
    scn: tauguard::Scenario,
    cmd: Option<&str>,
) -> Result<tauguard::Scenario> {
    let words: Vec<String> = cmd.map_or_else(Vec::new, |c| {
        c.split_whitespace().map(str::to_string).collect()
    });
    // None, or empty (refused by `external_controller`, naming the flag).
    let Some((program, args)) = words.split_first() else {
        return Ok(scn);
    };
    let mut f = scn.file.clone();
    f.controller.command = Some(program.clone());
    f.controller.args = args.to_vec();
    f.validate().map_err(|errors| {
        let e: Vec<String> = errors.iter().map(ToString::to_string).collect();
        coded(
            exit::BAD_INPUT,
            format!("--controller-command {}: {}", words.join(" "), e.join("; ")),
        )
    })
}

/// Launch, gather, plot, print.
pub fn run(a: RunArgs) -> Result<u8> {
    let scn = with_controller_command(super::load_with(&a.scn)?, a.controller_command.as_deref())?;
    print::warnings(&scn);
    if a.mode == tauguard::Mode::Realtime {
        print::realtime_warnings(&scn);
    }
    super::refuse_on_this_machine(&scn)?;
    let plant = plant_side(&a, &scn)?;
    if let Err(e) = launch::check_program(&plant) {
        return Err(coded(
            exit::BAD_INPUT,
            format!("the plant side cannot be started: {e}"),
        ));
    }
    let controller = controller_side(&a, &scn)?;
    if let Err(e) = launch::check_program(&controller) {
        return Err(coded(
            exit::BAD_INPUT,
            format!("the controller side cannot be started: {e}"),
        ));
    }
    let dir = super::out_dir(&a.out, &scn.name)?;
    let spec = LaunchSpec {
        dir: dir.clone(),
        mode: a.mode,
        plant,
        controller,
        peer_timeout: a.peer_timeout,
    };
    eprintln!("starting      plant: {}", launch::command_line(&spec.plant));
    eprintln!(
        "              controller: {}",
        launch::command_line(&spec.controller)
    );
    let start = std::time::SystemTime::now();
    let stop = tauguard::stop::StopFlag::install().context("installing the signal handlers")?;
    let live = crate::live::Live::start(&dir, &scn, &format!("{} {}", scn.name, a.mode), a.quiet);
    let launched = launch::launch_with_stop(&scn, &spec, &stop);
    if let Some(l) = live {
        l.finish();
    }
    let outcome = launched.map_err(|e| {
        let code = if e.kind() == std::io::ErrorKind::NotFound
            || e.kind() == std::io::ErrorKind::PermissionDenied
        {
            exit::BAD_INPUT
        } else {
            exit::IO
        };
        coded(code, format!("launching the processes: {e}"))
    })?;
    // From here a signal ends the command within the grace, whatever it does.
    crate::guard::after_stop_exit_within(&stop, &dir, crate::guard::GRACE);
    // A test hook: a slow phase after the loop, to signal the launcher in.
    if let Some(ms) = std::env::var("TAUGUARD_PAUSE_BEFORE_GATHER_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
    let (report, written) = launch::gather_report(
        &scn,
        &dir,
        a.mode,
        &outcome,
        Some(super::provenance(&scn, start)),
    );
    if let Err(e) = &written {
        eprintln!("tauguard: error: {e} (exit {}: i/o error)", exit::IO);
    }
    let code = outcome.exit_code();
    if a.json {
        let failure = if outcome.interrupted {
            Some((
                code,
                "interrupted (SIGINT or SIGTERM): records up to the interruption".into(),
            ))
        } else if !outcome.ok() {
            Some((code, failure_line(&outcome)))
        } else {
            written.as_ref().err().map(|e| (exit::IO, e.to_string()))
        };
        let failure = failure.map(|(code, m)| crate::json::failure("run", code, m));
        super::print_json(&report, Some(&dir), failure)?;
    }
    if outcome.interrupted {
        eprintln!("run INTERRUPTED:");
        eprintln!("  {} / {}", outcome.plant.how, outcome.controller.how);
        say_verdict(&report, a.json);
        eprintln!(
            "run folder    {} (records up to the interruption)",
            dir.display()
        );
        return Ok(code);
    }
    if !outcome.ok() {
        print_failure(&outcome, &dir);
        // However it failed, the run's verdict is on the terminal (what
        // the records up to the failure show), not only in summary.json.
        say_verdict(&report, a.json);
        eprintln!(
            "run folder    {} (records up to the failure)",
            dir.display()
        );
        // The first to fail's own code (README: "the launcher exits with the
        // failing process's code").
        return Ok(code);
    }
    if written.is_err() {
        return Ok(exit::IO);
    }
    if !a.no_plot && !stop.requested() {
        match (
            rows::read_samples(&dir.join("samples.csv")),
            rows::read_trajectory(&dir.join("trajectory.csv")),
        ) {
            (Ok(samples), Ok(traj)) => {
                let ctx = plot::Context::of_run(&dir, &scn, &report);
                for w in plot::run_plots(&dir, &scn, &samples, &traj, &ctx) {
                    eprintln!("WARNING: {w}");
                }
            }
            (Err(e), _) | (_, Err(e)) => eprintln!("WARNING: no plots: {e}"),
        }
    }
    if !a.json {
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
    } else {
        say_verdict(&report, true);
    }
    // A signal after the run ended (while plotting or printing) still
    // ends the command as interrupted, whatever the grace left undone.
    if let Some(code) = crate::guard::interrupted(&stop) {
        return Ok(code);
    }
    Ok(if report.passes() || !a.check {
        tauguard::exit::OK
    } else {
        exit::VERDICT_FAILED
    })
}
