//! The launcher: start the plant and controller processes of one run, watch
//! both, stop the survivor when one fails, and gather what they recorded
//! into the run's `summary.json`.

use std::ffi::OsString;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::{json, Value};

use crate::transport::RunId;
use crate::{exit, Mode, Scenario};

/// Which process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The plant side (or the hardware driver that replaces it).
    Plant,
    /// The controller side.
    Controller,
}

impl Role {
    /// Its name in file names and messages.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }
}

/// How to start one side: a program and the arguments before tauguard's own
/// (`--scenario F --run-id ID --out DIR --mode M --peer-timeout S`).
#[derive(Debug, Clone)]
pub struct ProcessCommand {
    /// The program.
    pub program: PathBuf,
    /// Leading arguments, e.g. `["plant"]` for `tauguard plant`.
    pub args: Vec<OsString>,
}

/// What to launch.
#[derive(Debug, Clone)]
pub struct LaunchSpec {
    /// The run folder (created; receives `scenario.toml` and each log).
    pub dir: PathBuf,
    /// Time mode.
    pub mode: Mode,
    /// Plant side.
    pub plant: ProcessCommand,
    /// Controller side.
    pub controller: ProcessCommand,
    /// Seconds of silence after which a side declares its peer hung.
    pub peer_timeout: f64,
}

/// How a process ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessOutcome {
    /// Its role.
    pub role: Role,
    /// Process id.
    pub pid: u32,
    /// Exit code, when it exited.
    pub code: Option<i32>,
    /// Signal that ended it, when one did.
    pub signal: Option<i32>,
    /// Whether the launcher had to kill it (it outlived its peer's failure
    /// by more than the bound).
    pub killed_by_launcher: bool,
    /// Wall seconds from start to end.
    pub wall_seconds: f64,
    /// One line: how it ended.
    pub how: String,
}

impl ProcessOutcome {
    /// Exited with code 0.
    pub fn ok(&self) -> bool {
        self.code == Some(0)
    }
}

/// The outcome of a launch.
#[derive(Debug, Clone, Serialize)]
pub struct LaunchOutcome {
    /// Run id of the services.
    pub run_id: String,
    /// The plant side.
    pub plant: ProcessOutcome,
    /// The controller side.
    pub controller: ProcessOutcome,
    /// The process that failed first, if one did.
    pub first_failure: Option<Role>,
    /// The run was interrupted (a signal to the launcher or to a process).
    pub interrupted: bool,
}

impl LaunchOutcome {
    /// Both processes exited 0.
    pub fn ok(&self) -> bool {
        self.plant.ok() && self.controller.ok()
    }

    /// The launcher's exit code: 0, 130 when interrupted, else the first
    /// non-zero exit code of a process (3 when one was killed by a signal).
    pub fn exit_code(&self) -> u8 {
        if self.ok() {
            exit::OK
        } else if self.interrupted {
            exit::INTERRUPTED
        } else {
            let first = match self.first_failure {
                Some(Role::Controller) => [&self.controller, &self.plant],
                _ => [&self.plant, &self.controller],
            };
            first
                .iter()
                .find_map(|p| p.code.filter(|c| *c != 0))
                .map_or(exit::PEER_LOST, |c| c.clamp(1, 255) as u8)
        }
    }
}

fn describe(role: Role, status: &ExitStatus, killed: bool) -> String {
    use std::os::unix::process::ExitStatusExt;
    let who = role.name();
    if let Some(c) = status.code() {
        format!("{who} exited with code {c} ({})", exit::describe(c))
    } else if let Some(s) = status.signal() {
        let name = nix::sys::signal::Signal::try_from(s)
            .map(|s| s.as_str())
            .unwrap_or("?");
        if killed {
            format!("{who} killed by the launcher ({name}) after its peer failed")
        } else {
            format!("{who} was killed by signal {s} ({name})")
        }
    } else {
        format!("{who} ended in an unknown way")
    }
}

fn spawn(
    role: Role,
    cmd: &ProcessCommand,
    scenario: &Path,
    run: &RunId,
    spec: &LaunchSpec,
) -> io::Result<Child> {
    let log = fs::File::create(spec.dir.join(format!("{}.log", role.name())))?;
    let err = log.try_clone()?;
    Command::new(&cmd.program)
        .args(&cmd.args)
        .arg("--scenario")
        .arg(scenario)
        .arg("--run-id")
        .arg(run.as_str())
        .arg("--out")
        .arg(&spec.dir)
        .arg("--mode")
        .arg(spec.mode.to_string())
        .arg("--peer-timeout")
        .arg(spec.peer_timeout.to_string())
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .spawn()
}

/// The bound within which a survivor must exit after its peer failed:
/// its own detection (peer poll + timeout) plus a margin.
pub fn survivor_bound(peer_timeout: f64) -> Duration {
    Duration::from_secs_f64(peer_timeout.max(0.0) + 1.0) + crate::transport::PEER_POLL
}

/// Start both sides of `scn`, wait for both, and return how they ended.
/// When one fails, the other gets [`survivor_bound`] to notice and exit on
/// its own before the launcher kills it. A stop request on `stop` (the
/// launcher's SIGINT/SIGTERM) is forwarded to both as SIGTERM.
pub fn launch(scn: &Scenario, spec: &LaunchSpec) -> io::Result<LaunchOutcome> {
    launch_with_stop(scn, spec, &crate::stop::StopFlag::never())
}

/// [`launch`] with a stop flag to forward.
pub fn launch_with_stop(
    scn: &Scenario,
    spec: &LaunchSpec,
    stop: &crate::stop::StopFlag,
) -> io::Result<LaunchOutcome> {
    fs::create_dir_all(&spec.dir)?;
    let scenario = spec.dir.join("scenario.toml");
    crate::record::write_atomic(&scenario, scn.to_toml().as_bytes())?;
    let run = RunId::fresh(&scn.name);
    let start = Instant::now();
    let mut plant = spawn(Role::Plant, &spec.plant, &scenario, &run, spec)?;
    let mut controller = match spawn(Role::Controller, &spec.controller, &scenario, &run, spec) {
        Ok(c) => c,
        Err(e) => {
            let _ = plant.kill();
            let _ = plant.wait();
            return Err(e);
        }
    };
    crate::record::write_json(
        &spec.dir.join("processes.json"),
        &json!({"run_id": run.as_str(), "plant_pid": plant.id(), "controller_pid": controller.id()}),
    )?;

    // Supervise from a thread of its own pinned off the plant's core (the
    // launcher's wake-ups must not preempt the plant; the caller's thread
    // keeps its affinity).
    let bound = survivor_bound(spec.peer_timeout);
    let core = scn.housekeeping_core();
    let (done, first_failure) = std::thread::scope(|s| {
        s.spawn(|| {
            if let Some(c) = core {
                crate::timing::pin_to_core(c);
            }
            supervise(&mut plant, &mut controller, bound, start, stop)
        })
        .join()
        .unwrap_or_else(|_| Err(io::Error::other("launcher supervisor panicked")))
    })?;
    let outcome = |role: Role, child: &Child, d: (ExitStatus, f64, bool)| {
        use std::os::unix::process::ExitStatusExt;
        ProcessOutcome {
            role,
            pid: child.id(),
            code: d.0.code(),
            signal: d.0.signal(),
            killed_by_launcher: d.2,
            wall_seconds: d.1,
            how: describe(role, &d.0, d.2),
        }
    };
    let first_failure = blame(first_failure, &done);
    let p = outcome(Role::Plant, &plant, done[0]);
    let c = outcome(Role::Controller, &controller, done[1]);
    let interrupted = stop.requested()
        || [&p, &c]
            .iter()
            .any(|o| o.code == Some(exit::INTERRUPTED as i32));
    Ok(LaunchOutcome {
        run_id: run.as_str().to_string(),
        plant: p,
        controller: c,
        first_failure,
        interrupted,
    })
}

type Ended = (ExitStatus, f64, bool);

/// Which side failed first, given the one seen first. "Peer lost" (exit 3)
/// is how a side reacts to its peer's failure: when that peer failed too,
/// it was first, though the supervisor may have seen the reaction first (a
/// failing side writing its records takes longer to exit than its peer
/// takes to notice, and a killed one is seen at the same poll).
fn blame(seen_first: Option<Role>, done: &[Ended; 2]) -> Option<Role> {
    let (i, other, other_role) = match seen_first? {
        Role::Plant => (0, 1, Role::Controller),
        Role::Controller => (1, 0, Role::Plant),
    };
    let (st, _, killed_by_launcher) = done[other];
    let other_failed = !st.success()
        && !killed_by_launcher
        && st.code() != Some(exit::INTERRUPTED as i32)
        && st.code() != Some(exit::PEER_LOST as i32);
    if done[i].0.code() == Some(exit::PEER_LOST as i32) && other_failed {
        Some(other_role)
    } else {
        seen_first
    }
}

/// Wait for both children; when one ends, give the other `bound` to follow
/// before killing it.
fn supervise(
    plant: &mut Child,
    controller: &mut Child,
    bound: Duration,
    start: Instant,
    stop: &crate::stop::StopFlag,
) -> io::Result<([Ended; 2], Option<Role>)> {
    let mut done: [Option<Ended>; 2] = [None, None];
    let mut first_failure = None;
    let mut failed_at: Option<Instant> = None;
    let mut forwarded = false;
    loop {
        if stop.requested() && !forwarded {
            forwarded = true;
            for (i, child) in [&mut *plant, &mut *controller].into_iter().enumerate() {
                if done[i].is_none() {
                    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
                    let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
                }
            }
            failed_at.get_or_insert_with(Instant::now);
        }
        for (i, child) in [&mut *plant, &mut *controller].into_iter().enumerate() {
            if done[i].is_none() {
                if let Some(st) = child.try_wait()? {
                    done[i] = Some((st, start.elapsed().as_secs_f64(), false));
                    let interrupted = st.code() == Some(exit::INTERRUPTED as i32);
                    if !st.success() && !interrupted && first_failure.is_none() {
                        first_failure = Some(if i == 0 {
                            Role::Plant
                        } else {
                            Role::Controller
                        });
                    }
                    // Failed or clean, the other side must follow within the bound.
                    failed_at.get_or_insert_with(Instant::now);
                }
            }
        }
        if done.iter().all(Option::is_some) {
            break;
        }
        if failed_at.is_some_and(|t| t.elapsed() > bound) {
            for (i, child) in [&mut *plant, &mut *controller].into_iter().enumerate() {
                if done[i].is_none() {
                    let _ = child.kill();
                    let st = child.wait()?;
                    done[i] = Some((st, start.elapsed().as_secs_f64(), true));
                }
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok((done.map(|d| d.expect("both ended")), first_failure))
}

fn read_json(path: &Path) -> Option<Value> {
    fs::read_to_string(path)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
}

/// Gather the processes' reports into the run's `summary.json` and return
/// it. The plant's loop summary comes first (the same fields as
/// `tauguard sim`), then `verdict`, `complete` (false when a process
/// failed; the CSV files then hold the records up to the failure),
/// `processes`, `plant` (the plant's monitor, certificate, costs) and
/// `controller` (likewise).
pub fn gather(dir: &Path, outcome: &LaunchOutcome) -> io::Result<Value> {
    let plant = read_json(&dir.join("plant.json"));
    let controller = read_json(&dir.join("controller.json"));
    let mut summary = plant
        .as_ref()
        .and_then(|p| p.get("summary").cloned())
        .unwrap_or_else(|| json!({}));
    let obj = summary
        .as_object_mut()
        .ok_or_else(|| io::Error::other("plant summary is not an object"))?;
    let plant_verdict = plant
        .as_ref()
        .and_then(|p| p.get("verdict"))
        .and_then(|v| v.as_str())
        .map(str::to_string);
    let verdict = match (plant_verdict, outcome.ok()) {
        (Some(v), true) => v,
        // The plant's own verdict already says INTERRUPTED / INCOMPLETE.
        (Some(v), false) if v.starts_with("INTERRUPTED") || v.starts_with("INCOMPLETE") => v,
        (Some(v), false) => format!("INCOMPLETE ({}): {v}", outcome.controller.how),
        (None, _) => format!(
            "INCOMPLETE: {}; {}",
            outcome.plant.how, outcome.controller.how
        ),
    };
    obj.insert("verdict".into(), json!(verdict));
    obj.insert("complete".into(), json!(outcome.ok() && plant.is_some()));
    obj.insert("interrupted".into(), json!(outcome.interrupted));
    if plant.is_none() {
        // The plant died before its report: say what its records hold.
        if let Ok(recs) = crate::record::read_samples_csv(&dir.join("samples.csv")) {
            obj.insert(
                "recorded".into(),
                json!({
                    "samples": recs.len(),
                    "last_k": recs.last().map(|r| r.k),
                    "last_t": recs.last().map(|r| r.t),
                    "max_abs_x_at_samples": recs.iter().map(|r| r.x.abs()).fold(0.0, f64::max),
                }),
            );
        }
    }
    obj.insert("run_id".into(), json!(outcome.run_id));
    obj.insert(
        "processes".into(),
        json!({
            "plant": outcome.plant,
            "controller": outcome.controller,
            "first_failure": outcome.first_failure,
        }),
    );
    if let Some(mut p) = plant {
        if let Some(o) = p.as_object_mut() {
            o.remove("summary");
            o.remove("verdict");
        }
        obj.insert("plant".into(), p);
    }
    if let Some(c) = controller {
        obj.insert("controller".into(), c);
    }
    crate::record::write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    fn ended(code: Option<i32>, killed_by_launcher: bool) -> Ended {
        let raw = match code {
            Some(c) => c << 8,
            None => 9, // SIGKILL
        };
        (ExitStatus::from_raw(raw), 0.0, killed_by_launcher)
    }

    #[test]
    fn a_peer_lost_exit_seen_first_does_not_take_the_blame() {
        use Role::{Controller, Plant};
        // The controller's "peer lost" was seen before the failing plant's exit 9.
        let d = [ended(Some(9), false), ended(Some(3), false)];
        assert_eq!(blame(Some(Controller), &d), Some(Plant));
        // A killed controller reaped at the same poll as its surviving plant.
        let d = [ended(Some(3), false), ended(None, false)];
        assert_eq!(blame(Some(Plant), &d), Some(Controller));
        // The other only followed (peer lost, killed by the launcher,
        // interrupted) or succeeded: the first seen stays first.
        for other in [
            ended(Some(3), false),
            ended(None, true),
            ended(Some(130), false),
            ended(Some(0), false),
        ] {
            assert_eq!(
                blame(Some(Plant), &[ended(Some(3), false), other]),
                Some(Plant)
            );
        }
        // A failure other than peer lost keeps the blame.
        let d = [ended(Some(7), false), ended(Some(9), false)];
        assert_eq!(blame(Some(Plant), &d), Some(Plant));
        assert_eq!(blame(None, &d), None);
    }
}
