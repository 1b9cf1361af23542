//! `tauguard check SCENARIO [--from RUN_DIR]`: validate a scenario and print
//! its theory (the same on every machine), then, apart and labelled, what
//! this machine makes of it; with `--from`, hold a finished run's measured
//! timing against the scenario's guarantee.

use anyhow::Result;
use tauguard::premise::{self, Measured};
use tauguard::{rows, Scenario};

use crate::cli::CheckArgs;
use crate::print;

/// Validate the scenario and print its theory (and judge a run's timing).
pub fn run(a: CheckArgs) -> Result<u8> {
    let scn = crate::command::load_with(&a.scn)?;
    print::warnings(&scn);
    let rt = scn.realtime_warnings();
    for w in &rt {
        eprintln!("WARNING (realtime runs): {w}");
    }
    let machine = tauguard::scenario::machine::check(&scn);
    // The program `run` would start for the plant side, when not our own.
    let driver = crate::command::run::driver_side(None, &[], &scn);
    let driver_error = driver
        .as_ref()
        .and_then(|d| tauguard::launch::check_program(d).err());
    // And for the controller side, when the scenario names its own.
    let controller = crate::command::run::external_controller(None, &scn)?;
    let controller_error = controller
        .as_ref()
        .and_then(|c| tauguard::launch::check_program(c).err());
    // The program `run` could not start makes the scenario unusable here:
    // an error (under --json the error document, nothing else).
    let refusal = driver_error
        .map(|e| format!("[driver] command: {e}; `tauguard run` could not start it"))
        .or_else(|| {
            controller_error
                .map(|e| format!("[controller] command: {e}; `tauguard run` could not start it"))
        })
        .map(|m| crate::command::coded(tauguard::exit::BAD_INPUT, m));
    if a.json {
        if let Some(e) = refusal {
            return Err(e);
        }
        let d = scn.divisions();
        let mut v = serde_json::json!({
            "scenario": scn.name,
            // An invalid one is the error document.
            "valid": true,
            "law": tauguard::report::law_kind(&scn.law).name(),
            "eps": scn.eps,
            "tau": scn.tau,
            "c1": scn.c1,
            "h": scn.plant.h,
            "steps_per_sample": scn.steps_per_sample,
            "samples": scn.samples,
            "duration": scn.duration,
            "bounds": scn.bounds,
            "tau_star": scn.tau_star(),
            "tau_over_tau_star": scn.tau_star().map(|t| scn.tau / t),
            "div34_bound": d.map(|d| d.div34_bound),
            "final_set_bound": d.map(|d| d.final_set_bound),
            "x0_division": d.map(|d| d.classify(scn.plant.x0).number()),
            "warnings": scn.warnings,
            "realtime_warnings": rt,
            // Not the file's: this machine's (the file part above is the
            // same on every machine).
            "machine": {
                "cores": machine.cores,
                "ok": machine.ok(),
                "refused": machine.refused.iter().map(ToString::to_string).collect::<Vec<_>>(),
                "warnings": machine.warnings,
            },
            "driver": driver.as_ref().map(|d| serde_json::json!({
                "command_line": tauguard::launch::command_line(d),
                "program": d.program,
            })),
            "controller": controller.as_ref().map(|c| serde_json::json!({
                "command_line": tauguard::launch::command_line(c),
                "program": c.program,
            })),
        });
        // With --from, the run's judgement is part of the one document.
        let code = match &a.from {
            None => tauguard::exit::OK,
            Some(dir) => {
                let (m, j, run_verdict) = judged_run(&scn, dir)?;
                let held = m.timing_box.is_some() && j.held();
                v["from"] = serde_json::json!({
                    "run_dir": dir,
                    // The plant step `measured` counts in.
                    "h": scn.plant.h,
                    "measured": m,
                    "judged": j,
                    "held": held,
                    "run_verdict": run_verdict,
                });
                if held {
                    tauguard::exit::OK
                } else {
                    tauguard::exit::VERDICT_FAILED
                }
            }
        };
        crate::json::print(&v)?;
        return Ok(code);
    }
    print::theory_of(&scn);
    print_verified(&scn);
    if let Some(d) = &driver {
        println!(
            "  run starts the plant side as: {} --scenario ... --run-id ... --out ... --mode ... --peer-timeout ...",
            tauguard::launch::command_line(d)
        );
    }
    if let Some(c) = &controller {
        println!(
            "  run starts the controller side as: {} --scenario ... --run-id ... --out ... --mode ... --peer-timeout ...",
            tauguard::launch::command_line(c)
        );
    }
    if let Some(e) = refusal {
        return Err(e);
    }
    println!("ok: {} is a valid scenario", a.scn.scenario.display());
    print_machine(&machine);
    match &a.from {
        None => Ok(tauguard::exit::OK),
        Some(dir) => from_run(&scn, dir),
    }
}

/// The machine check, apart from the file's: it does not make the file
/// invalid (the exit code is the file's), but `run` here refuses what it
/// refuses, and so do the processes at their start.
fn print_machine(m: &tauguard::scenario::machine::MachineCheck) {
    let cores = if m.cores.is_empty() {
        "cores unknown".to_string()
    } else {
        format!("cores {:?}", m.cores)
    };
    if m.ok() {
        println!("machine check (this machine, not the file): {cores}: ok");
    }
    for e in &m.refused {
        println!(
            "machine check (this machine, not the file): {cores}: REFUSED {e}; `tauguard run` here exits {} before it starts a process",
            tauguard::exit::BAD_INPUT
        );
    }
    for w in &m.warnings {
        eprintln!("WARNING (this machine): {w}");
    }
}

/// The zero-delay limits verified for every admissible plant, beside tau*.
fn print_verified(scn: &Scenario) {
    let (Some(p), Some(ts)) = (premise::problem(scn), scn.tau_star()) else {
        return;
    };
    match tauguard_verify::period_limits(&p) {
        Ok(limits) => {
            let parts: Vec<String> = limits
                .iter()
                .map(|l| {
                    format!(
                        "{} {:.4e} s ({:.3} tau*)",
                        l.set.name(),
                        l.value,
                        l.value / ts
                    )
                })
                .collect();
            println!(
                "  verified for every admissible plant from x0, zero delay: {} (tauguard verify: with delay)",
                parts.join(", ")
            );
        }
        Err(e) => println!("  no verified limits: {e}"),
    }
}

/// The run in `dir` must be one of `scn`: another scenario's steps and
/// bounds are not this one's (refused, exit 2); the same scenario with
/// other values (`--set`) is judged, with a warning.
fn same_scenario(scn: &Scenario, dir: &std::path::Path) -> Result<()> {
    let path = dir.join("scenario.toml");
    let run = match Scenario::load(&path) {
        Ok(r) => r,
        Err(e) => {
            eprintln!(
                "WARNING: {}: {e}: the run's scenario is unknown; judged as {}",
                path.display(),
                scn.name
            );
            return Ok(());
        }
    };
    if run.name != scn.name || run.plant.h != scn.plant.h {
        return Err(crate::command::coded(
            tauguard::exit::BAD_INPUT,
            format!(
                "{} is a run of scenario {} (h = {}), not of {} (h = {}): its steps are not this scenario's; judge it with `tauguard check {} --from {}`",
                dir.display(),
                run.name,
                run.plant.h,
                scn.name,
                scn.plant.h,
                path.display(),
                dir.display()
            ),
        ));
    }
    if run.to_toml() != scn.to_toml() {
        eprintln!(
            "WARNING: {} was run with other values than the scenario given here ({}): its timing is judged against the one given",
            dir.display(),
            scn.name
        );
    }
    Ok(())
}

/// What the run's own report says, held against the rows: the same
/// number of commands and plant steps (a row deleted from both ends of
/// `timing.csv` leaves its chain whole, not its count).
fn same_count(dir: &std::path::Path, m: &Measured, end: Option<u64>) -> Result<Option<String>> {
    let Ok((r, _)) = crate::command::load_report(dir) else {
        return Ok(None);
    };
    let s = &r.summary;
    let edited = |what: String| {
        Err(crate::command::coded(
            tauguard::exit::BAD_INPUT,
            format!(
                "{}: {what}: the records were cut or edited",
                dir.join("timing.csv").display()
            ),
        ))
    };
    if m.commands != s.samples {
        return edited(format!(
            "{} commands took effect, the run's report counts {}",
            m.commands, s.samples
        ));
    }
    if let Some(end) = end.filter(|&e| e != s.plant_steps) {
        return edited(format!(
            "the last command was in force until step {end}, the run's report ends at {}",
            s.plant_steps
        ));
    }
    Ok(Some(r.verdict_line().to_string()))
}

/// A finished run's timing, measured from its `timing.csv` (checked
/// against the run's scenario and its own report), what the scenario's
/// guarantee says of it, and the run's own verdict line.
fn judged_run(
    scn: &Scenario,
    dir: &std::path::Path,
) -> Result<(Measured, premise::Judged, Option<String>)> {
    same_scenario(scn, dir)?;
    let path = dir.join("timing.csv");
    let timing = rows::read_timing(&path).map_err(|e| {
        crate::command::coded(
            tauguard::exit::BAD_INPUT,
            format!("reading {}: {e}", path.display()),
        )
    })?;
    let m = premise::measure(&timing).map_err(|e| {
        crate::command::coded(tauguard::exit::BAD_INPUT, format!("{}: {e}", dir.display()))
    })?;
    let end = timing
        .iter()
        .rfind(|r| r.status == rows::Status::Final)
        .map(|r| r.effect_step + r.hold_steps);
    let run_verdict = same_count(dir, &m, end)?;
    let j = premise::judge(scn, &m);
    Ok((m, j, run_verdict))
}

fn from_run(scn: &Scenario, dir: &std::path::Path) -> Result<u8> {
    let (m, j, run_verdict) = judged_run(scn, dir)?;
    let h = scn.plant.h;
    let us = |steps: u64| steps as f64 * h * 1e6;
    println!(
        "run           {}: {} commands took effect",
        dir.display(),
        m.commands
    );
    let Some(b) = m.timing_box else {
        println!("timing        no command took effect: nothing to judge");
        return Ok(tauguard::exit::VERDICT_FAILED);
    };
    let show = |what: &str, lo: u64, hi: u64, p: (u64, u64)| {
        println!(
            "{what:<13} max {hi} steps ({:.2} us), min {lo} steps ({:.2} us); p50 {} p99 {} steps (percentiles are information, maxima decide)",
            us(hi),
            us(lo.min(hi)),
            p.0,
            p.1
        );
    };
    show(
        "period",
        b.period_min.min(b.period_max),
        b.period_max,
        m.period_p50_p99,
    );
    show("delay", b.delay_min, b.delay_max, m.delay_p50_p99);
    println!(
        "hold          max {} steps ({:.2} us)",
        m.hold_max,
        us(m.hold_max)
    );
    match j.tau_star {
        None => println!("theorem       no tau* (no c1): no theorem to hold the timing against"),
        Some(ts) => println!(
            "theorem       needs every hold < tau* = {:.2} us and zero delay: {}",
            ts * 1e6,
            if j.inside_theorem && !j.theorem_sufficient {
                "inside its premise, but tau* does not keep Div 4 for this law and these bounds: the theorem does not count here (see the WARNING)".to_string()
            } else if j.inside_theorem {
                "HELD".to_string()
            } else if b.delay_max > 0 {
                format!("NOT HELD (delays up to {:.2} us)", us(b.delay_max))
            } else {
                format!("NOT HELD (holds up to {:.2} us)", us(m.hold_max))
            }
        ),
    }
    match j.inside_verified {
        None => println!("verified      no verified region for this scenario's law and bounds"),
        Some(v) => println!(
            "verified      the box period {:.2}..{:.2} us x delay {:.2}..{:.2} us is {} the region verified for every admissible plant",
            us(b.period_min.min(b.period_max)),
            us(b.period_max),
            us(b.delay_min),
            us(b.delay_max),
            if v { "INSIDE" } else { "OUTSIDE" }
        ),
    }
    print_can_hold(&m);
    if let Some(line) = run_verdict {
        println!("run verdict   {line}");
    }
    if j.held() {
        println!("this machine  HELD the scenario's timing");
        Ok(tauguard::exit::OK)
    } else {
        println!("this machine  did NOT hold the scenario's timing");
        Ok(tauguard::exit::VERDICT_FAILED)
    }
}

fn print_can_hold(m: &Measured) {
    if let Some(b) = m.timing_box {
        println!(
            "can hold      periods up to {} steps with delays up to {} steps, as measured here",
            b.period_max, b.delay_max
        );
    }
}
