//! One module per subcommand, and what they share: loading a scenario with
//! its overrides, preparing an `--out` folder, the run's provenance,
//! reading a run folder back (whatever a failed run left), and exit codes
//! carried by errors.

pub mod check;
pub mod diff;
pub mod map;
pub mod qualify;
pub mod replay;
pub mod report;
pub mod run;
pub mod sim;
pub mod soak;
pub mod sweep;
pub mod tune;
pub mod verify;

use std::path::{Path, PathBuf};

use anyhow::Result;
use tauguard::report::{Provenance, RunReport};
use tauguard::Scenario;

use crate::cli::ScenarioArgs;

/// An error with the exit code it must end the command with (README's
/// table); any other error exits 2.
#[derive(Debug)]
pub struct Coded {
    /// The exit code.
    pub code: u8,
    /// What happened.
    pub message: String,
}

impl std::fmt::Display for Coded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Coded {}

/// An error that exits with `code`.
pub fn coded(code: u8, message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Coded {
        code,
        message: message.into(),
    })
}

/// The tool's version and the git commit it was built from.
pub fn tool() -> (&'static str, &'static str) {
    (env!("CARGO_PKG_VERSION"), env!("TAUGUARD_GIT_COMMIT"))
}

/// The provenance of a run of `scn` started now by this command line.
pub fn provenance(scn: &Scenario, start: std::time::SystemTime) -> Provenance {
    let (version, commit) = tool();
    Provenance::collect(version, commit, scn, start)
}

/// A scenario argument: a file, or the name of a built-in scenario.
pub fn load_scenario(arg: &Path) -> Result<Scenario> {
    Ok(Scenario::from_arg(arg)?)
}

/// The launcher's machine check before it starts any process: a core the
/// scenario pins to that this machine lacks is bad input (exit 2), named
/// by its field (each process checks its own again at its start).
pub fn refuse_on_this_machine(scn: &Scenario) -> Result<()> {
    let m = tauguard::scenario::machine::check(scn);
    if m.ok() {
        return Ok(());
    }
    let refused: Vec<String> = m.refused.iter().map(|e| format!("  - {e}")).collect();
    Err(coded(
        tauguard::exit::BAD_INPUT,
        format!(
            "scenario {} cannot run on this machine:\n{}",
            scn.name,
            refused.join("\n")
        ),
    ))
}

/// A scenario argument with its `--set` and `--duration` overrides.
pub fn load_with(a: &ScenarioArgs) -> Result<Scenario> {
    Ok(Scenario::from_arg_with(&a.scenario, &a.overrides())?)
}

/// Make `dir` ready for a new run of this command, by the one rule of
/// `tauguard::run_folder` (README, "A run folder"): created when missing;
/// refused when it holds anything, unless `force`, which removes only what
/// tauguard wrote there; refused when a live command holds it. Its lock is
/// held until this process exits. `flag` names the option in the message.
pub fn prepare_out(flag: &str, dir: &Path, force: bool) -> Result<()> {
    tauguard::run_folder::claim(dir, force)
        .map_err(|e| coded(e.exit_code(), format!("{flag} {e}")))?
        .hold_until_exit();
    Ok(())
}

/// Hold a folder tauguard wrote to add to it (`report --plot`), until this
/// process exits: refused when it has no marker or a live command holds it.
pub fn reopen(flag: &str, dir: &Path) -> Result<()> {
    tauguard::run_folder::reopen(dir)
        .map_err(|e| coded(e.exit_code(), format!("{flag} {e}")))?
        .hold_until_exit();
    Ok(())
}

/// The run folder of a command: `--out` prepared, or a fresh default.
pub fn out_dir(out: &crate::cli::OutArgs, name: &str) -> Result<PathBuf> {
    let dir = out
        .out
        .clone()
        .unwrap_or_else(|| tauguard::records::default_run_dir(name));
    prepare_out("--out", &dir, out.force)?;
    Ok(dir)
}

/// A run folder's report, from whatever the run left: `summary.json`;
/// else the plant's own `plant.json` (the launcher died before it gathered);
/// else what `samples.csv` holds under `scenario.toml`. The second value
/// says which, when it is not `summary.json`.
pub fn load_report(dir: &Path) -> Result<(RunReport, Option<String>)> {
    let read = |name: &str| -> Result<Option<RunReport>> {
        let path = dir.join(name);
        match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(coded(2, format!("reading {}: {e}", path.display()))),
            Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
                coded(
                    2,
                    format!("{} is not a tauguard run report: {e}", path.display()),
                )
            }),
        }
    };
    if !dir.is_dir() {
        return Err(coded(2, format!("{} is not a run folder", dir.display())));
    }
    if let Some(r) = read("summary.json")? {
        return Ok((r, None));
    }
    if let Some(mut r) = read("plant.json")? {
        if let Ok(t) = std::fs::read_to_string(dir.join("controller.json")) {
            r.controller = serde_json::from_str(&t).ok();
        }
        // A run started by hand (or one host of a cross-host run) has no
        // launcher to gather it: it is complete when the plant's loop went
        // to its end and the controller, where its report is here, too.
        r.complete = r.complete
            && r.controller.as_ref().is_none_or(|c| {
                c.completed && c.ending.as_ref().is_none_or(|e| e.failure.is_none())
            });
        r.compose_line();
        return Ok((
            r,
            Some(format!(
                "{} has no summary.json (no launcher gathered it: a run by hand, or its launcher died): read from plant.json",
                dir.display()
            )),
        ));
    }
    let scn_path = dir.join("scenario.toml");
    if !scn_path.exists() {
        return Err(coded(
            2,
            format!(
                "{} holds no summary.json, plant.json or scenario.toml: not a run folder",
                dir.display()
            ),
        ));
    }
    let scn = Scenario::load(&scn_path)?;
    // Realtime records the wall time of every hold; lockstep none.
    let realtime = tauguard::rows::read_timing(&dir.join("timing.csv"))
        .map(|t| t.iter().any(|r| r.hold_wall_ns > 0))
        .unwrap_or(false);
    let mode = if realtime {
        tauguard::Mode::Realtime
    } else {
        tauguard::Mode::Lockstep
    };
    let r = tauguard::launch::partial_report(&scn, dir, mode);
    Ok((
        r,
        Some(format!(
            "{} has neither summary.json nor plant.json (the run was killed): the summary of what samples.csv holds",
            dir.display()
        )),
    ))
}

/// Print `value` as the command's JSON document on stdout, with the run
/// folder beside it and, for a run that failed, its `error` member
/// ([`crate::json::failure`]).
pub fn print_json(
    value: &impl serde::Serialize,
    run_dir: Option<&Path>,
    failure: Option<serde_json::Value>,
) -> Result<()> {
    let mut v = serde_json::to_value(value)?;
    if let serde_json::Value::Object(m) = &mut v {
        if let Some(d) = run_dir {
            m.insert("run_dir".into(), d.display().to_string().into());
        }
        if let Some(f) = failure {
            m.insert("error".into(), f);
        }
    }
    crate::json::print(&v)
}
