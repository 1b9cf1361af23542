//! The launcher: start the plant and controller processes of one run, watch
//! both, stop the survivor when one fails, and gather what they recorded
//! into the run's `summary.json`.

pub use crate::report::{ProcessOutcome, Role};
use std::ffi::OsString;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::json;

use crate::report::{ControllerSide, Processes, Recorded, RunReport};

use crate::transport::RunId;
use crate::{exit, Mode, Scenario};

/// How to start one side: a program and the arguments before tauguard's own
/// (`--scenario F --run-id ID --out DIR --mode M --peer-timeout S`).
#[derive(Debug, Clone)]
pub struct ProcessCommand {
    /// The program.
    pub program: PathBuf,
    /// Leading arguments, e.g. `["plant"]` for `tauguard plant`.
    pub args: Vec<OsString>,
}

/// This executable in a role: `tauguard plant ...` / `tauguard controller
/// ...` (so one binary carries both processes of a run).
pub fn this_executable(role: &str) -> io::Result<ProcessCommand> {
    Ok(ProcessCommand {
        program: std::env::current_exe()
            .map_err(|e| io::Error::new(e.kind(), format!("locating this executable: {e}")))?,
        args: vec![role.into()],
    })
}

impl ProcessCommand {
    /// Whether it is this executable in `role` ([`this_executable`]):
    /// tauguard's own process, which writes its own records.
    pub fn is_this_executable_as(&self, role: &str) -> bool {
        std::env::current_exe().is_ok_and(|p| p == self.program)
            && self.args.first().is_some_and(|a| a == role)
    }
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
    /// What each process printed (plant, controller), kept by the launcher
    /// in memory as well as in `<role>.log`, so it can be reported when the
    /// log could not be written (a full disk).
    #[serde(skip)]
    pub output: [Captured; 2],
    /// The run as tauguard's observer of the wire judged it (none when its
    /// ports could not open: `observer_error` says why).
    #[serde(skip)]
    pub observed: Option<std::sync::Arc<crate::observer::Observed>>,
    /// Why there is no observation.
    pub observer_error: Option<String>,
}

/// A process's output as the launcher kept it: the last
/// [`CAPTURE_BYTES`] of it, and whether writing its log file failed.
#[derive(Debug, Clone, Default)]
pub struct Captured {
    /// The text (the tail when it was longer).
    pub text: String,
    /// The error writing `<role>.log`, if one happened.
    pub log_error: Option<String>,
}

impl Captured {
    /// The last `n` non-empty lines.
    pub fn last_lines(&self, n: usize) -> Vec<&str> {
        let v: Vec<&str> = self.text.lines().filter(|l| !l.trim().is_empty()).collect();
        v[v.len().saturating_sub(n)..].to_vec()
    }
}

/// How much of a process's output the launcher keeps in memory.
pub const CAPTURE_BYTES: usize = 64 * 1024;

/// The environment variable a launched process finds its launcher's pid
/// in ([`die_with_launcher`]).
pub const LAUNCHER_PID_ENV: &str = "TAUGUARD_LAUNCHER_PID";

/// In a process the launcher started: ask the kernel for SIGTERM when the
/// launcher dies (`prctl(PR_SET_PDEATHSIG)`), so a `kill -9` of the
/// launcher stops the run in order (records flushed) instead of leaving it
/// unsupervised; and stop at once when the launcher already died before
/// the request. Call it after the SIGTERM handler is installed. Outside a
/// launch (no [`LAUNCHER_PID_ENV`]) it does nothing.
pub fn die_with_launcher() {
    let Some(launcher) = std::env::var(LAUNCHER_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<i32>().ok())
    else {
        return;
    };
    let _ = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM);
    if nix::unistd::getppid().as_raw() != launcher {
        let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGTERM);
    }
}

impl LaunchOutcome {
    /// Both processes exited 0.
    pub fn ok(&self) -> bool {
        self.plant.ok() && self.controller.ok()
    }

    /// The launcher's exit code: 130 when interrupted, 0, else the first
    /// failure's own code: the exit code of the process that failed first
    /// when it is one of tauguard's, 4 when it is one the launcher killed
    /// because it was still running past the bound after its peer ended
    /// (silent), else 3 (it died: killed by a signal, a driver's exit 1, a
    /// panic's 101).
    pub fn exit_code(&self) -> u8 {
        // Interrupted first: a signal to the launcher as its processes
        // ended cleanly is still a stop (README: 130 in any phase).
        if self.interrupted {
            exit::INTERRUPTED
        } else if self.ok() {
            exit::OK
        } else {
            let first = match self.first_failure {
                Some(Role::Controller) => [&self.controller, &self.plant],
                _ => [&self.plant, &self.controller],
            };
            if first[0].killed_by_launcher {
                return exit::PEER_TIMEOUT;
            }
            first
                .iter()
                .find_map(|p| p.code.filter(|c| *c != 0))
                .map_or(exit::PEER_LOST, exit::launcher_code)
        }
    }
}

/// A side the launcher killed: how its peer had ended, and the bound it
/// was given to follow.
#[derive(Debug, Clone, Copy)]
struct Killed {
    peer_code: Option<i32>,
    bound: Duration,
}

fn describe(role: Role, status: &ExitStatus, killed: Option<Killed>) -> String {
    use std::os::unix::process::ExitStatusExt;
    let who = role.name();
    if let Some(c) = status.code() {
        if c != 0 && !exit::is_process_code(c) {
            return format!(
                "{who} exited with code {c} (not a tauguard exit code: it died, exit {})",
                exit::PEER_LOST
            );
        }
        format!("{who} exited with code {c} ({})", exit::describe(c))
    } else if let Some(s) = status.signal() {
        let name = nix::sys::signal::Signal::try_from(s)
            .map(|s| s.as_str())
            .unwrap_or("?");
        if let Some(k) = killed {
            let after = match k.peer_code {
                Some(0) => "its peer ended the run cleanly".to_string(),
                Some(c) if c == i32::from(exit::INTERRUPTED) => {
                    "its peer was interrupted".to_string()
                }
                Some(c) => format!("its peer failed (exit {c})"),
                None => "its peer died".to_string(),
            };
            format!(
                "{who} killed by the launcher ({name}): still running after {after}, with nothing written for {:.1} s or past {:.0} s in all (hung or stopped: exit {})",
                k.bound.as_secs_f64(),
                survivor_cap(k.bound).as_secs_f64(),
                exit::PEER_TIMEOUT
            )
        } else {
            format!("{who} was killed by signal {s} ({name})")
        }
    } else {
        format!("{who} ended in an unknown way")
    }
}

/// A started process and the thread that keeps its output.
struct Started {
    child: Child,
    output: std::sync::Arc<std::sync::Mutex<Captured>>,
    reader: std::thread::JoinHandle<()>,
}

fn spawn(
    role: Role,
    cmd: &ProcessCommand,
    scenario: &Path,
    run: &RunId,
    spec: &LaunchSpec,
) -> io::Result<Started> {
    let log_path = spec.dir.join(format!("{}.log", role.name()));
    let log = crate::files::create(&log_path).map_err(|e| named(&log_path, "creating", e))?;
    // One pipe for stdout and stderr: the launcher writes what comes to the
    // log and keeps the tail, which survives a log that cannot be written.
    let (rx, tx) = io::pipe()?;
    let tx2 = tx.try_clone()?;
    let mut command = Command::new(&cmd.program);
    // Its own process group (the group id is its pid): whatever it starts
    // (a driver's helpers, a shell's children) is in it, and the launcher
    // ends the whole group ([`end_group`]), not only its direct child.
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    let child = command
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
        .env(LAUNCHER_PID_ENV, std::process::id().to_string())
        .stdin(Stdio::null())
        .stdout(tx)
        .stderr(tx2)
        .spawn()
        .map_err(|e| {
            io::Error::new(
                e.kind(),
                format!(
                    "cannot start the {} side {}: {e}",
                    role.name(),
                    command_line(cmd)
                ),
            )
        })?;
    let output = std::sync::Arc::new(std::sync::Mutex::new(Captured::default()));
    let out = std::sync::Arc::clone(&output);
    let reader = std::thread::Builder::new()
        .name(format!("tauguard-{}-log", role.name()))
        .spawn(move || keep_output(rx, log, &log_path, &out))?;
    Ok(Started {
        child,
        output,
        reader,
    })
}

/// Copy a process's output to its log and keep its tail in memory.
fn keep_output(
    mut rx: io::PipeReader,
    mut log: fs::File,
    log_path: &Path,
    out: &std::sync::Mutex<Captured>,
) {
    use io::{Read, Write};
    let mut buf = [0u8; 8192];
    let mut log_ok = true;
    loop {
        let n = match rx.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        let mut c = out.lock().unwrap_or_else(|p| p.into_inner());
        if log_ok {
            if let Err(e) = log.write_all(&buf[..n]) {
                log_ok = false;
                c.log_error = Some(format!("writing {}: {e}", log_path.display()));
            }
        }
        c.text.push_str(&String::from_utf8_lossy(&buf[..n]));
        if c.text.len() > 2 * CAPTURE_BYTES {
            let mut cut = c.text.len() - CAPTURE_BYTES;
            while !c.text.is_char_boundary(cut) {
                cut += 1;
            }
            c.text.drain(..cut);
        }
    }
}

/// The program and arguments of a side, as a shell would show them.
pub fn command_line(cmd: &ProcessCommand) -> String {
    let mut v = vec![cmd.program.display().to_string()];
    v.extend(cmd.args.iter().map(|a| a.to_string_lossy().into_owned()));
    v.iter()
        .map(|a| {
            if a.is_empty() || a.contains(|c: char| c.is_whitespace() || "'\"$`\\".contains(c)) {
                format!("'{}'", a.replace('\'', "'\\''"))
            } else {
                a.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Whether `cmd`'s program can be started: it exists and is executable.
pub fn check_program(cmd: &ProcessCommand) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    let p = &cmd.program;
    let found = if p.components().count() > 1 {
        Some(p.clone())
    } else {
        std::env::var_os("PATH").and_then(|path| {
            std::env::split_paths(&path)
                .map(|d| d.join(p))
                .find(|c| c.is_file())
        })
    };
    let Some(f) = found else {
        return Err(format!(
            "program {} not found (neither a path nor on the PATH)",
            p.display()
        ));
    };
    match fs::metadata(&f) {
        Err(e) => Err(format!("program {}: {e}", f.display())),
        Ok(m) if !m.is_file() => Err(format!("program {} is not a file", f.display())),
        Ok(m) if m.permissions().mode() & 0o111 == 0 => {
            Err(format!("program {} is not executable", f.display()))
        }
        Ok(_) => crate::files::program_format(&f),
    }
}

/// An i/o error that names its file (the OS's own does not).
fn named(path: &Path, doing: &str, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{doing} {}: {e}", path.display()))
}

/// The bound within which a survivor must exit after its peer ended, or
/// write something: its own detection (peer poll + timeout) plus a margin.
/// A survivor that keeps writing (its records, its log: a starved process
/// finishing slowly) is waited for, up to [`survivor_cap`].
/// A `peer_timeout` that is not a finite number of seconds in
/// `0..=MAX_FLAG_SECONDS` is taken at that range's nearest end (the CLI
/// refuses such values; this keeps the bound representable whatever a
/// caller passes).
pub fn survivor_bound(peer_timeout: f64) -> Duration {
    let t = if peer_timeout.is_nan() {
        exit::MAX_FLAG_SECONDS
    } else {
        peer_timeout.clamp(0.0, exit::MAX_FLAG_SECONDS)
    };
    Duration::from_secs_f64(t + 1.0) + crate::transport::PEER_POLL
}

/// The longest a survivor that keeps writing is waited for after its peer
/// ended: ten times [`survivor_bound`], at least a minute.
pub fn survivor_cap(bound: Duration) -> Duration {
    (bound * 10).max(Duration::from_secs(60))
}

/// The bytes a process wrote so far (`wchar` of `/proc/PID/io`: files and
/// pipes, every thread), its progress once its peer ended; `None` where
/// it cannot be read.
fn bytes_written(pid: u32) -> Option<u64> {
    let io = fs::read_to_string(format!("/proc/{pid}/io")).ok()?;
    io.lines()
        .find_map(|l| l.strip_prefix("wchar:"))
        .and_then(|v| v.trim().parse().ok())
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
    let scenario = prepare_folder(scn, spec)?;
    let run = RunId::fresh(&scn.name);
    // The observer's ports open before the processes start, so that
    // nothing they publish is missed.
    let observer_done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let observer = start_observer(scn, spec, &run, observer_done.clone());
    let _observer_stops = SetOnDrop(observer_done.clone());
    let start = Instant::now();
    let (p, c) = spawn_both(spec, &scenario, &run)?;
    let (mut plant, mut controller) = (p.child, c.child);
    let kept = [(p.output, p.reader), (c.output, c.reader)];
    write_processes(spec, &run, &plant, &controller);
    let (done, first_failure, forwarded) =
        supervise_off_the_plant(scn, spec, &mut plant, &mut controller, start, stop)?;
    observer_done.store(true, std::sync::atomic::Ordering::Release);
    let (observed, observer_error) = join_observer(observer);
    let first_failure = blame(first_failure, &done).or_else(|| silent_one(&done));
    let bound = survivor_bound(spec.peer_timeout);
    let p = process_outcome(Role::Plant, &plant, done[0], &done[1], bound);
    let c = process_outcome(Role::Controller, &controller, done[1], &done[0], bound);
    // A stop that came while the processes ran (one after both ended
    // leaves the run complete: the command still ends 130).
    let interrupted = forwarded
        || [&p, &c]
            .iter()
            .any(|o| o.code == Some(exit::INTERRUPTED as i32));
    Ok(LaunchOutcome {
        run_id: run.as_str().to_string(),
        plant: p,
        controller: c,
        first_failure,
        interrupted,
        output: kept_output(kept),
        observed,
        observer_error,
    })
}

/// Create the run folder with the scenario the processes read; returns
/// that file's path.
fn prepare_folder(scn: &Scenario, spec: &LaunchSpec) -> io::Result<PathBuf> {
    crate::files::create_dir(&spec.dir)
        .map_err(|e| named(&spec.dir, "creating the run folder", e))?;
    let scenario = spec.dir.join("scenario.toml");
    crate::records::write_atomic(&scenario, scn.to_toml().as_bytes())?;
    Ok(scenario)
}

type ObserverHandle = Result<
    std::thread::JoinHandle<Option<crate::observer::Observed>>,
    crate::transport::ChannelError,
>;

/// tauguard's observer of the run's wire, off the plant's core (a wake-up
/// there is a late step of the plant), until `done`.
fn start_observer(
    scn: &Scenario,
    spec: &LaunchSpec,
    run: &RunId,
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> ObserverHandle {
    let mode = spec.mode;
    crate::observer::spawn(
        scn.clone(),
        run.clone(),
        match mode {
            Mode::Lockstep => crate::report::RunMode::Lockstep,
            Mode::Realtime => crate::report::RunMode::Realtime,
        },
        scn.housekeeping_core(),
        done,
        // Lockstep outpaces real time: poll often; realtime sleeps longer
        // on a core it shares with the controller.
        match mode {
            Mode::Lockstep => Duration::from_millis(2),
            Mode::Realtime => Duration::from_millis(50),
        },
        // Another plant side (a `[driver]`, `--plant-command`) may record
        // nothing: the observer's rows are then the run's, streamed into a
        // folder of their own meanwhile.
        (!spec.plant.is_this_executable_as("plant")).then(|| spec.dir.join(OBSERVED_ROWS)),
    )
}

/// The run folder's sub-folder where the observer streams its rows (for a
/// plant side other than tauguard's own); moved into the run folder when
/// the run is judged by the observer alone, removed otherwise.
pub const OBSERVED_ROWS: &str = ".observed";

/// The observer's streamed rows become the run's: each file moved from
/// `from` into `dir`, then `from` removed.
fn adopt_rows(from: &Path, dir: &Path) -> io::Result<()> {
    for e in fs::read_dir(from).map_err(|e| named(from, "reading the observer's rows", e))? {
        let e = e?;
        let to = dir.join(e.file_name());
        crate::files::note(&to);
        fs::rename(e.path(), &to).map_err(|err| named(&to, "moving the observer's rows", err))?;
    }
    fs::remove_dir(from).map_err(|e| named(from, "removing", e))
}

/// What the observer saw, or why there is nothing.
fn join_observer(
    observer: ObserverHandle,
) -> (
    Option<std::sync::Arc<crate::observer::Observed>>,
    Option<String>,
) {
    match observer {
        Ok(h) => match h.join() {
            Ok(Some(o)) => (Some(std::sync::Arc::new(o)), None),
            Ok(None) => (None, Some("the observer's ports closed".to_string())),
            Err(_) => (None, Some("the observer panicked".to_string())),
        },
        Err(e) => (None, Some(e.to_string())),
    }
}

/// Start the plant side, then the controller side; when the controller
/// cannot start, the plant is stopped again.
fn spawn_both(spec: &LaunchSpec, scenario: &Path, run: &RunId) -> io::Result<(Started, Started)> {
    let p = spawn(Role::Plant, &spec.plant, scenario, run, spec)?;
    match spawn(Role::Controller, &spec.controller, scenario, run, spec) {
        Ok(c) => Ok((p, c)),
        Err(e) => {
            let mut p = p;
            let _ = p.child.kill();
            let _ = p.child.wait();
            Err(e)
        }
    }
}

/// `processes.json`: the run id and both pids, for whoever watches the run.
fn write_processes(spec: &LaunchSpec, run: &RunId, plant: &Child, controller: &Child) {
    if let Err(e) = crate::records::write_json(
        &spec.dir.join("processes.json"),
        &json!({"run_id": run.as_str(), "plant_pid": plant.id(), "controller_pid": controller.id()}),
    ) {
        // Without it the run can go on; the failure is the records', which
        // the plant reports (exit 7) when its own files fail too.
        eprintln!("tauguard: warning: {e}");
    }
}

/// [`supervise`] from a thread of its own pinned off the plant's core (the
/// launcher's wake-ups must not preempt the plant; the caller's thread
/// keeps its affinity).
fn supervise_off_the_plant(
    scn: &Scenario,
    spec: &LaunchSpec,
    plant: &mut Child,
    controller: &mut Child,
    start: Instant,
    stop: &crate::stop::StopFlag,
) -> io::Result<Supervised> {
    let bound = survivor_bound(spec.peer_timeout);
    let core = scn.housekeeping_core();
    std::thread::scope(|s| {
        s.spawn(|| {
            if let Some(c) = core {
                crate::timing::pin_to_core(c);
            }
            supervise(plant, controller, bound, start, stop)
        })
        .join()
        .unwrap_or_else(|_| Err(io::Error::other("launcher supervisor panicked")))
    })
}

/// How one side ended, from what the supervisor saw of it and of its peer.
fn process_outcome(
    role: Role,
    child: &Child,
    d: Ended,
    peer: &Ended,
    bound: Duration,
) -> ProcessOutcome {
    use std::os::unix::process::ExitStatusExt;
    let killed = d.2.then(|| Killed {
        peer_code: peer.0.code(),
        bound,
    });
    ProcessOutcome {
        role,
        pid: child.id(),
        code: d.0.code(),
        signal: d.0.signal(),
        killed_by_launcher: d.2,
        wall_seconds: d.1,
        how: describe(role, &d.0, killed),
    }
}

/// With no side failing by itself, the one the launcher killed: it was
/// still running past the bound after its peer ended (silent, or not
/// stopping), so it takes the blame (and the run exit 4, not 3).
fn silent_one(done: &[Ended; 2]) -> Option<Role> {
    match (done[0].2, done[1].2) {
        (true, false) => Some(Role::Plant),
        (false, true) => Some(Role::Controller),
        _ => None,
    }
}

/// What each side printed. The readers end when the processes' ends of the
/// pipe close; a grandchild holding it open must not hold up the launcher.
fn kept_output(
    kept: [(
        std::sync::Arc<std::sync::Mutex<Captured>>,
        std::thread::JoinHandle<()>,
    ); 2],
) -> [Captured; 2] {
    let until = Instant::now() + Duration::from_millis(500);
    kept.map(|(out, reader)| {
        while !reader.is_finished() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(5));
        }
        let c = out.lock().unwrap_or_else(|p| p.into_inner()).clone();
        c
    })
}

/// Sets its flag when dropped: the observer stops on every way out.
struct SetOnDrop(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Drop for SetOnDrop {
    fn drop(&mut self) {
        self.0.store(true, std::sync::atomic::Ordering::Release);
    }
}

type Ended = (ExitStatus, f64, bool);

/// How both sides ended, the one seen failing first, and whether a stop
/// was forwarded to them.
type Supervised = ([Ended; 2], Option<Role>, bool);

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
/// before killing it, counted from what it last wrote (a survivor writing
/// its records, however slowly, is not hung), up to [`survivor_cap`]
/// after the end. Each side is the leader of its own process group
/// ([`spawn`]): a stop is forwarded to the whole group, the kill at the
/// bound is the group's, and whatever a side left running when it ended
/// (a driver's own children) is ended with it ([`end_group`]).
fn supervise(
    plant: &mut Child,
    controller: &mut Child,
    bound: Duration,
    start: Instant,
    stop: &crate::stop::StopFlag,
) -> io::Result<Supervised> {
    use nix::sys::signal::Signal;
    let mut done: [Option<Ended>; 2] = [None, None];
    let mut first_failure = None;
    let mut failed_at: Option<Instant> = None;
    let mut forwarded = false;
    // What each side had written, and when that last changed.
    let mut written: [(Option<u64>, Instant); 2] = [(None, start); 2];
    loop {
        if stop.requested() && !forwarded {
            forwarded = true;
            // The signal the launcher got (a Ctrl-C reaches only the
            // terminal's foreground group, the launcher's).
            let sig = stop
                .signal()
                .and_then(|s| Signal::try_from(s).ok())
                .filter(|s| matches!(s, Signal::SIGINT | Signal::SIGTERM))
                .unwrap_or(Signal::SIGTERM);
            for (i, child) in [&mut *plant, &mut *controller].into_iter().enumerate() {
                if done[i].is_none() {
                    signal_group(child, sig);
                }
            }
            failed_at.get_or_insert_with(Instant::now);
        }
        for (i, child) in [&mut *plant, &mut *controller].into_iter().enumerate() {
            if done[i].is_none() {
                if let Some(st) = child.try_wait()? {
                    done[i] = Some((st, start.elapsed().as_secs_f64(), false));
                    end_group(child);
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
        if let Some(at) = failed_at {
            let now = Instant::now();
            for (i, child) in [&mut *plant, &mut *controller].into_iter().enumerate() {
                if done[i].is_some() {
                    continue;
                }
                let w = bytes_written(child.id());
                if w.is_some() && w != written[i].0 {
                    written[i] = (w, now);
                }
                let quiet_since = written[i].1.max(at);
                if now - quiet_since > bound || now - at > survivor_cap(bound) {
                    signal_group(child, Signal::SIGKILL);
                    let _ = child.kill();
                    let st = child.wait()?;
                    done[i] = Some((st, start.elapsed().as_secs_f64(), true));
                }
            }
            if done.iter().all(Option::is_some) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok((
        done.map(|d| d.expect("both ended")),
        first_failure,
        forwarded,
    ))
}

/// How long what a side left running in its group gets to end on SIGTERM
/// before it is killed.
const GROUP_GRACE: Duration = Duration::from_millis(300);

/// Send `sig` to `child`'s process group (its pid: [`spawn`] makes each
/// side the leader of its own).
fn signal_group(child: &Child, sig: nix::sys::signal::Signal) {
    let _ = nix::sys::signal::killpg(nix::unistd::Pid::from_raw(child.id() as i32), sig);
}

/// End what is left of a reaped side's process group: SIGTERM, then
/// SIGKILL past [`GROUP_GRACE`]. Right after the reap, so the group id
/// cannot have been taken by another group yet: while a member lives the
/// kernel gives no process that id, and once none does, the signal finds
/// no one (`ESRCH`), which is the common case (tauguard's own processes
/// start none).
fn end_group(child: &Child) {
    use nix::sys::signal::{killpg, Signal};
    let group = nix::unistd::Pid::from_raw(child.id() as i32);
    if killpg(group, Signal::SIGTERM).is_err() {
        return;
    }
    let until = Instant::now() + GROUP_GRACE;
    while Instant::now() < until {
        // A member that ended but is not reaped yet (its new parent, the
        // init process, reaps it) still counts: the grace bounds the wait.
        if killpg(group, None).is_err() {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = killpg(group, Signal::SIGKILL);
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Option<T>, String> {
    match fs::read_to_string(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("{}: {e}", path.display())),
        Ok(s) => serde_json::from_str(&s)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display())),
    }
}

/// The report of a run whose plant died before it wrote its own: the
/// summary of what `samples.csv` holds.
pub fn partial_report(scn: &Scenario, dir: &Path, mode: Mode) -> RunReport {
    use crate::report::{RunMode, SampleStats, Verdict};
    let samples = crate::rows::read_samples(&dir.join("samples.csv")).unwrap_or_default();
    let mut stats = SampleStats::new(scn);
    let mut watch = crate::invariance::InvarianceWatch::new(scn.eps, scn.divisions());
    let mut step = 0u64;
    for r in &samples {
        stats.add(r);
        watch.on_sample(r.k, r.t, r.x);
        // The samples are the only plant steps seen: a set they left shows.
        watch.observe(step, r.x);
        step = step.saturating_add(r.steps);
    }
    let mode = match mode {
        Mode::Lockstep => RunMode::Lockstep,
        Mode::Realtime => RunMode::Realtime,
    };
    let steps = samples.iter().map(|r| r.steps).sum();
    // The last sampled state stands for the final one (NaN would not read
    // back from JSON: the folder must stay reportable).
    let final_x = samples.last().map_or(scn.plant.x0, |r| r.x);
    let summary = stats.summarize(scn, mode, &watch, Default::default(), final_x, steps, 0.0);
    // Never a HELD for a run whose report could not be read.
    let verdict = Verdict::not_judged(&summary, "the plant's report could not be read");
    let mut r = RunReport {
        schema: crate::rows::RECORDS_SCHEMA,
        verdict_line: String::new(),
        recorded: Some(Recorded {
            samples: samples.len() as u64,
            last_k: samples.last().map(|r| r.k),
            last_t: samples.last().map(|r| r.t),
            max_abs_x_at_samples: samples.iter().map(|r| r.x.abs()).fold(0.0, f64::max),
        }),
        summary,
        verdict,
        ending: crate::outcome::Ending {
            ended: crate::outcome::Ended::Failed,
            interrupted: None,
            failure: Some("the plant process wrote no report".into()),
        },
        complete: false,
        interrupted: false,
        timing: crate::monitor::TimingHistograms::default().tables(Default::default(), 0),
        commands: Default::default(),
        excursion_classes: Default::default(),
        watchdog: Default::default(),
        run_id: None,
        processes: None,
        plant: None,
        controller: None,
        provenance: None,
        observer: None,
    };
    r.compose_line();
    r
}

/// Whether the observer's verdict is the plant side's: kind, first exit,
/// premise breaks and timing box (the line may differ in wall timings).
fn agrees(plant: &crate::report::Verdict, observer: &crate::report::Verdict) -> bool {
    plant.kind == observer.kind
        && plant.first_exit == observer.first_exit
        && plant.theorem == observer.theorem
        && plant.verified_region == observer.verified_region
        && plant.timing_box == observer.timing_box
}

/// Gather the processes' reports into the run's `summary.json` and return
/// it: the plant's report (the same fields as `tauguard sim`), completed by
/// how the processes ended and the controller's report. When the plant died
/// before its report, the summary says what its records hold.
pub fn gather(
    scn: &Scenario,
    dir: &Path,
    mode: Mode,
    outcome: &LaunchOutcome,
) -> io::Result<RunReport> {
    gather_with(scn, dir, mode, outcome, None)
}

/// The report [`gather`] writes, with the run's provenance; when
/// `summary.json` cannot be written, the error (which names the file)
/// comes with the report, so the caller can still print it.
pub fn gather_report(
    scn: &Scenario,
    dir: &Path,
    mode: Mode,
    outcome: &LaunchOutcome,
    provenance: Option<crate::report::Provenance>,
) -> (RunReport, io::Result<()>) {
    let mut notes = Vec::new();
    let plant: Option<RunReport> = read_json(&dir.join("plant.json")).unwrap_or_else(|e| {
        notes.push(e);
        None
    });
    let controller: Option<ControllerSide> = read_json(&dir.join("controller.json"))
        .unwrap_or_else(|e| {
            notes.push(e);
            None
        });
    let had_plant = plant.is_some();
    let observed = outcome.observed.as_deref().filter(|o| o.feed.reports > 0);
    // A plant side that records nothing (a driver in any language) is
    // judged by the observer alone: its records become the run's.
    let judged = !had_plant && observed.is_some() && !dir.join("samples.csv").exists();
    // Records that cannot be written still leave a report to print (and
    // summary.json is still tried): the first error is the command's.
    let mut records_error = None;
    let mut r = match (plant, observed) {
        (Some(p), _) => p,
        (None, Some(o)) if judged => {
            records_error = match &o.streamed {
                // Whatever was written is moved, a failure named after it.
                Some(st) => adopt_rows(&st.dir, dir).err().or_else(|| {
                    st.error.as_ref().map(|e| {
                        io::Error::other(format!("the observer's rows ({}): {e}", st.dir.display()))
                    })
                }),
                None if o.kept_rows => o.result.rec.write(dir, &o.result.excursions).err(),
                // Never header-only files for rows nobody kept.
                None => Some(io::Error::other(
                    "the plant side recorded nothing and the observer kept no rows (it expected tauguard's own plant)",
                )),
            };
            let end = if o.ended {
                crate::outcome::End::Completed
            } else {
                crate::outcome::End::Failed(crate::exit::Failure::new(
                    exit::PEER_LOST,
                    "the plant side's feed stopped before the run's end",
                ))
            };
            o.result.report(&end, None)
        }
        (None, _) => partial_report(scn, dir, mode),
    };
    // The plant side wrote its own rows: the observer's copy goes.
    if !judged {
        if let Some(Some(st)) = outcome.observed.as_deref().map(|o| &o.streamed) {
            let _ = fs::remove_dir_all(&st.dir);
        }
    }
    if let Some(o) = outcome.observed.as_deref() {
        r.summary.warnings.extend(o.warnings.iter().cloned());
    }
    r.observer = observed.map(|o| crate::report::ObserverSide {
        verdict: o.result.verdict.kind,
        judged,
        agrees: (had_plant).then(|| agrees(&r.verdict, &o.result.verdict)),
        feed: o.feed,
    });
    if let Some(e) = &outcome.observer_error {
        r.summary.warnings.push(format!("no observer: {e}"));
    }
    if !outcome.ok() && r.ending.failure.is_none() && r.ending.interrupted.is_none() {
        r.ending.failure = Some(format!("{}; {}", outcome.plant.how, outcome.controller.how));
    }
    for n in notes {
        r.summary.warnings.push(format!("unreadable report: {n}"));
    }
    r.complete = outcome.ok() && (had_plant || judged) && r.complete;
    r.interrupted = r.interrupted || outcome.interrupted;
    r.run_id = Some(outcome.run_id.clone());
    r.processes = Some(Processes {
        plant: outcome.plant.clone(),
        controller: outcome.controller.clone(),
        first_failure: outcome.first_failure,
    });
    r.controller = controller;
    r.provenance = provenance;
    r.compose_line();
    let written = crate::records::write_json(&dir.join("summary.json"), &r);
    let written = match records_error {
        Some(e) => Err(e),
        None => written,
    };
    (r, written)
}

/// [`gather`] with the run's provenance.
pub fn gather_with(
    scn: &Scenario,
    dir: &Path,
    mode: Mode,
    outcome: &LaunchOutcome,
    provenance: Option<crate::report::Provenance>,
) -> io::Result<RunReport> {
    let (r, written) = gather_report(scn, dir, mode, outcome, provenance);
    written.map(|()| r)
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
    fn the_survivor_bound_is_representable_for_any_peer_timeout() {
        for t in [f64::INFINITY, f64::NAN, 1e30, -1.0, f64::NEG_INFINITY] {
            let b = survivor_bound(t);
            assert!(
                b <= Duration::from_secs_f64(exit::MAX_FLAG_SECONDS + 2.0),
                "{t}: {b:?}"
            );
        }
        assert_eq!(
            survivor_bound(2.0),
            Duration::from_secs(3) + crate::transport::PEER_POLL
        );
    }

    #[test]
    fn a_code_outside_tauguards_table_counts_as_died() {
        let o = |code: Option<i32>, role| ProcessOutcome {
            role,
            pid: 1,
            code,
            signal: None,
            killed_by_launcher: false,
            wall_seconds: 0.0,
            how: String::new(),
        };
        let outcome = |p, c, first| LaunchOutcome {
            run_id: "r".into(),
            plant: o(p, Role::Plant),
            controller: o(c, Role::Controller),
            first_failure: first,
            interrupted: false,
            output: Default::default(),
            observed: None,
            observer_error: None,
        };
        assert_eq!(
            outcome(Some(1), None, Some(Role::Plant)).exit_code(),
            exit::PEER_LOST
        );
        assert_eq!(
            outcome(Some(101), Some(3), Some(Role::Plant)).exit_code(),
            exit::PEER_LOST
        );
        assert_eq!(
            outcome(Some(9), Some(3), Some(Role::Plant)).exit_code(),
            exit::DEVICE
        );
        // The controller first: its own code, not the plant's.
        assert_eq!(
            outcome(None, Some(4), Some(Role::Controller)).exit_code(),
            exit::PEER_TIMEOUT
        );
    }

    #[test]
    fn a_survivor_killed_after_its_peer_ended_cleanly_is_the_silent_one_exit_4() {
        use Role::{Controller, Plant};
        // The plant completed (0); the controller, stopped, was killed.
        let d = [ended(Some(0), false), ended(None, true)];
        assert_eq!(blame(None, &d), None);
        assert_eq!(silent_one(&d), Some(Controller));
        let d = [ended(None, true), ended(Some(0), false)];
        assert_eq!(silent_one(&d), Some(Plant));
        // Both killed (a stop nobody followed): nobody in particular.
        assert_eq!(silent_one(&[ended(None, true), ended(None, true)]), None);
        let o = |role, code, killed| ProcessOutcome {
            role,
            pid: 1,
            code,
            signal: code.is_none().then_some(9),
            killed_by_launcher: killed,
            wall_seconds: 0.0,
            how: String::new(),
        };
        let outcome = LaunchOutcome {
            run_id: "r".into(),
            plant: o(Plant, Some(0), false),
            controller: o(Controller, None, true),
            first_failure: Some(Controller),
            interrupted: false,
            output: Default::default(),
            observed: None,
            observer_error: None,
        };
        assert_eq!(outcome.exit_code(), exit::PEER_TIMEOUT);
        let how = describe(
            Controller,
            &ExitStatus::from_raw(9),
            Some(Killed {
                peer_code: Some(0),
                bound: Duration::from_secs(3),
            }),
        );
        assert!(
            how.contains("ended the run cleanly") && !how.contains("failed"),
            "{how}"
        );
    }

    #[test]
    fn a_survivor_that_keeps_writing_is_waited_for_up_to_a_stated_cap() {
        let b = survivor_bound(2.0);
        assert_eq!(survivor_cap(b), Duration::from_secs(60));
        assert_eq!(
            survivor_cap(Duration::from_secs(10)),
            Duration::from_secs(100)
        );
        // This process has written something (the test harness's output
        // at least): its progress is readable.
        assert!(bytes_written(std::process::id()).is_some());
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
