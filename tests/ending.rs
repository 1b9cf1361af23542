//! How a run ends, through the real processes: a signal to either side in
//! either mode ends it INTERRUPTED at its sample, a peer silent at the end
//! is exit 4, a signal after the loop is 130 in any phase, a side's own
//! children end with it (each side is a process group), a starved rig is
//! waited for and ends with its verdict, and a run by hand reads back
//! complete, with its provenance.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;

use crate::util::*;

/// Exit codes of README's table (`tauguard::exit::TABLE`).
fn in_readmes_table(code: Option<i32>) -> bool {
    code.is_some_and(|c| {
        tauguard::exit::TABLE
            .iter()
            .any(|(t, _)| i32::from(*t) == c)
    })
}

/// `tauguard run SCN --mode MODE --out DIR --no-plot EXTRA`, its stdout and
/// stderr piped.
fn spawn_run(scn: &Path, mode: &str, dir: &Path, extra: &[&str]) -> Child {
    Command::new(tauguard())
        .args(["run", scn.to_str().unwrap(), "--mode", mode])
        .args(["--out", dir.to_str().unwrap(), "--no-plot"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn tauguard run")
}

/// Both of a finished child's outputs, read in threads (neither pipe may
/// fill while it runs), and its status under a watchdog.
fn finish(
    mut child: Child,
    limit: Duration,
    what: &str,
) -> (std::process::ExitStatus, String, String) {
    let mut so = child.stdout.take().expect("stdout");
    let mut se = child.stderr.take().expect("stderr");
    let t1 = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut so, &mut s);
        s
    });
    let t2 = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut se, &mut s);
        s
    });
    let st = wait_with_watchdog(&mut child, limit, what);
    (st, t1.join().unwrap(), t2.join().unwrap())
}

/// Wait until the run in `dir` is under way: its processes up and
/// `bytes` of samples recorded.
fn under_way(dir: &Path, bytes: u64) -> serde_json::Value {
    wait_until(Duration::from_secs(60), "samples flowing", || {
        dir.join("processes.json").exists()
            && std::fs::metadata(dir.join("samples.csv")).is_ok_and(|m| m.len() > bytes)
    });
    json(&dir.join("processes.json"))
}

fn pid_of(procs: &serde_json::Value, role: &str) -> u64 {
    procs[format!("{role}_pid")].as_u64().unwrap()
}

/// A signal to the lockstep controller: its stop reaches the plant on the
/// wire (the controller's goodbye used to be dropped as another run's
/// command, the plant then exiting 3, "peer lost"), and the run ends
/// INTERRUPTED at the plant's last applied sample, exit 130.
fn signal_the_lockstep_controller(sig: Signal) {
    let _g = process_lock();
    let dir = fresh_dir(&format!("ending-ls-ctl-{sig}"));
    let scn = scenario_variant(
        &dir,
        "samg1",
        "long",
        &[("duration = 5.0", "duration = 60.0")],
    );
    let run = dir.join("run");
    let child = spawn_run(&scn, "lockstep", &run, &[]);
    let procs = under_way(&run, 50_000);
    signal(pid_of(&procs, "controller"), sig);
    let (st, out, err) = finish(child, Duration::from_secs(60), "launcher");
    assert_eq!(st.code(), Some(130), "{out}{err}");
    let s = json(&run.join("summary.json"));
    for who in ["plant", "controller"] {
        assert_eq!(
            s["processes"][who]["code"], 130,
            "{who}: {}",
            s["processes"][who]
        );
    }
    assert_eq!(s["interrupted"], true);
    let at = s["ending"]["interrupted"]["at_sample"]
        .as_u64()
        .expect("the sample it stopped at");
    let v = s["verdict_line"].as_str().unwrap();
    assert!(
        v.starts_with("INTERRUPTED") && v.contains(&format!("at sample {at}")),
        "{v}"
    );
    assert!(!v.contains("peer lost"), "{v}");
    // The controller says which signal stopped it.
    assert_eq!(
        s["controller"]["interrupted"]["by"],
        sig.as_str(),
        "{}",
        s["controller"]
    );
    let recs = read_samples(&run.join("samples.csv")).expect("whole records");
    assert_eq!(
        recs.last().unwrap().k,
        at,
        "the last sample is the last applied"
    );
    assert!(
        out.contains("VERDICT") && out.contains("INTERRUPTED"),
        "{out}"
    );
}

#[test]
fn sigint_to_the_lockstep_controller_ends_the_run_interrupted_at_its_sample() {
    signal_the_lockstep_controller(Signal::SIGINT);
}

#[test]
fn sigterm_to_the_lockstep_controller_ends_the_run_interrupted_at_its_sample() {
    signal_the_lockstep_controller(Signal::SIGTERM);
}

#[test]
fn a_controller_silent_at_the_end_of_a_realtime_run_is_exit_4_with_the_verdict_in_json_too() {
    let _g = process_lock();
    let dir = fresh_dir("ending-silent-end");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "short",
        &[("duration = 5.0", "duration = 1.0")],
    );
    let run = dir.join("run");
    let child = spawn_run(&scn, "realtime", &run, &["--json"]);
    let procs = under_way(&run, 1_000);
    let ctl = pid_of(&procs, "controller");
    // Alive but silent from here to the run's end (less than
    // --peer-timeout on the plant's clock, unless the plant is starved:
    // then the plant says so itself, exit 4 too).
    signal(ctl, Signal::SIGSTOP);
    let (st, out, err) = finish(child, Duration::from_secs(120), "launcher");
    assert_eq!(st.code(), Some(4), "{out}{err}");
    let s = json(&run.join("summary.json"));
    let c = &s["processes"]["controller"];
    assert_eq!(c["killed_by_launcher"], true, "{c}");
    let plant = s["processes"]["plant"]["code"].as_i64();
    assert!(matches!(plant, Some(0) | Some(4)), "{}", s["processes"]);
    if plant == Some(0) {
        assert_eq!(s["processes"]["first_failure"], "controller");
        let how = c["how"].as_str().unwrap();
        assert!(
            how.contains("ended the run cleanly") && !how.contains("failed"),
            "{how}"
        );
    }
    // --json: one document on stdout, with the verdict; the line on stderr too.
    let doc: serde_json::Value = serde_json::from_str(&out).expect("one JSON document");
    let v = doc["verdict_line"].as_str().unwrap();
    assert!(v.starts_with("INCOMPLETE"), "{v}");
    assert!(err.contains(&format!("VERDICT       {v}")), "{err}");
}

#[test]
fn a_signal_after_the_run_ended_is_exit_130_even_when_the_rest_finishes_in_time() {
    let _g = process_lock();
    let dir = fresh_dir("ending-after-loop");
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        let run = dir.join(format!("run-{sig}"));
        // Plots drawn: the work after the loop finishes well inside the
        // stop guard's grace, which used to leave the command's exit 0.
        let child = Command::new(tauguard())
            .args(["run", "samg1", "--duration", "0.02"])
            .args(["--out", run.to_str().unwrap()])
            .env("TAUGUARD_PAUSE_BEFORE_GATHER_MS", "1500")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id() as u64;
        // Both processes ended and reaped: the launcher is past its loop.
        wait_until(Duration::from_secs(60), "the run's processes", || {
            run.join("processes.json").exists()
        });
        let procs = json(&run.join("processes.json"));
        wait_until(Duration::from_secs(60), "both processes reaped", || {
            ["plant", "controller"]
                .iter()
                .all(|r| !Path::new(&format!("/proc/{}", pid_of(&procs, r))).exists())
        });
        signal(pid, sig);
        let (st, out, err) = finish(child, Duration::from_secs(60), "launcher");
        assert_eq!(st.code(), Some(130), "{sig}: {out}{err}");
        assert!(err.contains("stopped by a signal"), "{err}");
        // The run itself was complete: its summary says so.
        let s = json(&run.join("summary.json"));
        assert_eq!(s["complete"], true, "{}", s["verdict_line"]);
    }
}

#[test]
fn a_drivers_own_children_end_with_the_run() {
    let _g = process_lock();
    let dir = fresh_dir("ending-group");
    // A plant side that starts a child of its own and then becomes
    // tauguard's plant (the shell's pid is the plant's).
    let pidfile = dir.join("child.pid");
    let script = dir.join("forking-driver.sh");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\nsleep 1000 &\necho $! > '{}'\nexec '{}' plant \"$@\"\n",
            pidfile.display(),
            tauguard().display()
        ),
    )
    .unwrap();
    let mut perms = std::fs::metadata(&script).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(&script, perms).unwrap();
    let run = dir.join("run");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
            "--plant-command",
            script.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let child: u32 = std::fs::read_to_string(&pidfile)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    // Ended: gone, or a zombie its new parent has not reaped yet.
    let gone = || match std::fs::read_to_string(format!("/proc/{child}/stat")) {
        Err(_) => true,
        Ok(st) => {
            let state = st.rsplit(')').next().unwrap().trim_start();
            state.starts_with('Z') || !st.contains("(sleep)")
        }
    };
    let t = Instant::now();
    while !gone() && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    if !gone() {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(child as i32), Signal::SIGKILL);
        panic!("the plant side's child {child} outlived the run");
    }
}

/// Two normal-priority busy loops, ended when dropped.
struct Hogs(Vec<Child>);

impl Hogs {
    fn start(n: usize) -> Hogs {
        Hogs(
            (0..n)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .stdin(Stdio::null())
                        .spawn()
                        .expect("start a CPU hog")
                })
                .collect(),
        )
    }
}

impl Drop for Hogs {
    fn drop(&mut self) {
        for h in &mut self.0 {
            let _ = h.kill();
            let _ = h.wait();
        }
    }
}

#[test]
fn a_realtime_run_beside_two_cpu_hogs_ends_with_its_verdict_and_never_calls_a_progressing_peer_hung(
) {
    let _g = process_lock();
    let dir = fresh_dir("ending-hogs");
    let scn = scenario_variant(
        &dir,
        "samg1-rt",
        "short",
        &[("duration = 5.0", "duration = 1.0")],
    );
    let run = dir.join("run");
    let hogs = Hogs::start(2);
    let child = spawn_run(&scn, "realtime", &run, &[]);
    let (st, out, err) = finish(child, Duration::from_secs(300), "launcher beside two hogs");
    drop(hogs);
    let text = format!("{out}{err}");
    assert!(in_readmes_table(st.code()), "{st:?}: {text}");
    // The verdict is on the terminal, whatever happened.
    assert!(text.contains("VERDICT       "), "{text}");
    let s = json(&run.join("summary.json"));
    let line = s["verdict_line"].as_str().unwrap();
    assert!(text.contains(line), "{text}");
    // What the plant recorded: its step counter advanced to the end of
    // the run (it was starved, not hung) or to where the run stopped.
    let steps = s["plant_steps"].as_u64().unwrap();
    assert!(steps > 0, "{s}");
    assert!(
        !text.contains("hung"),
        "a progressing peer called hung: {text}"
    );
    if st.code() == Some(0) {
        assert_eq!(s["complete"], true);
        assert_eq!(steps, 1_000_000, "every step of the 1 s run at h = 1 us");
    }
}

#[test]
fn a_run_by_hand_reads_back_complete_with_its_provenance() {
    let _g = process_lock();
    let dir = fresh_dir("ending-by-hand");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "hand",
        &[("duration = 5.0", "duration = 0.05")],
    );
    let out = dir.join("run");
    let id = tauguard::transport::RunId::fresh("by-hand");
    let side = |role: &str| -> Child {
        spawn_tauguard(&[
            role,
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            id.as_str(),
            "--out",
            out.to_str().unwrap(),
            "--mode",
            "lockstep",
        ])
    };
    let mut plant = side("plant");
    let mut controller = side("controller");
    let sp = wait_with_watchdog(&mut plant, Duration::from_secs(60), "plant by hand");
    let sc = wait_with_watchdog(
        &mut controller,
        Duration::from_secs(60),
        "controller by hand",
    );
    assert!(
        sp.success() && sc.success(),
        "plant {sp:?}: {}\ncontroller {sc:?}: {}",
        stderr_text(&mut plant),
        stderr_text(&mut controller)
    );
    let p = json(&out.join("plant.json"));
    let prov = &p["provenance"];
    assert!(prov.is_object(), "plant.json has its provenance: {prov}");
    assert!(
        prov["command_line"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a == "plant"),
        "{prov}"
    );
    assert!(!prov["tool_version"].as_str().unwrap().is_empty());
    let r = run_tauguard(
        &["report", out.to_str().unwrap(), "--json"],
        Duration::from_secs(60),
    );
    assert_code(&r, 0);
    let doc: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON document");
    assert_eq!(doc["complete"], true, "{doc}");
    let v = doc["verdict_line"].as_str().unwrap();
    assert!(!v.starts_with("INCOMPLETE"), "{v}");
    let text = run_tauguard(&["report", out.to_str().unwrap()], Duration::from_secs(60));
    assert_code(&text, 0);
    assert!(
        String::from_utf8_lossy(&text.stdout).contains(&format!("VERDICT       {v}")),
        "{}",
        output_text(&text)
    );
}
