//! README's exit codes, each provoked through the real processes: 2 for a
//! bad run id and for a core this machine lacks, 4 for a hung peer (and a connection that never comes), 5 for
//! a transport error, 7 for records that cannot be written, 8 for a required
//! real-time knob that was refused. (3, 6, 9 and 130 are in reliability.rs
//! and hardware.rs; 1 in cli.rs and replay.rs.)

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use tauguard::transport::RunId;

use crate::util::*;

fn side(
    role: &str,
    scn: &Path,
    run_id: &str,
    out: &Path,
    mode: &str,
    extra: &[&str],
) -> Vec<String> {
    let mut v: Vec<String> = [
        role,
        "--scenario",
        scn.to_str().unwrap(),
        "--run-id",
        run_id,
        "--out",
        out.to_str().unwrap(),
        "--mode",
        mode,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn run(args: &[String]) -> std::process::Output {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    run_tauguard(&a, Duration::from_secs(60))
}

#[test]
fn a_bad_run_id_is_exit_2() {
    let dir = fresh_dir("bad-run-id");
    let scn = scenario_variant(&dir, "samg1", "b", &[]);
    for role in ["plant", "controller"] {
        for mode in ["lockstep", "realtime"] {
            for id in ["bad/id", "", &"x".repeat(65)] {
                let out = run(&side(role, &scn, id, &dir.join("o"), mode, &[]));
                assert_code(&out, 2);
                let t = output_text(&out);
                assert!(
                    t.contains("run id must be 1..=64 characters of [A-Za-z0-9._-]"),
                    "{role} {mode} {id:?}: {t}"
                );
            }
        }
    }
}

#[test]
fn a_connection_that_never_comes_ends_after_connect_timeout_with_exit_4() {
    let _g = process_lock();
    let dir = fresh_dir("connect-timeout");
    let scn = scenario_variant(&dir, "samg1", "c", &[]);
    for role in ["plant", "controller"] {
        let id = RunId::fresh("connect");
        let start = Instant::now();
        let out = run(&side(
            role,
            &scn,
            id.as_str(),
            &dir.join(role),
            "lockstep",
            &["--connect-timeout", "0.4"],
        ));
        let took = start.elapsed();
        assert_code(&out, 4);
        assert!(
            output_text(&out).contains("within 400ms"),
            "{}",
            output_text(&out)
        );
        // Not before the timeout, and not the default 10 s.
        assert!(
            took >= Duration::from_millis(400) && took < Duration::from_secs(8),
            "{role} gave up after {took:?}"
        );
    }
}

#[test]
fn a_hung_peer_is_exit_4_after_peer_timeout() {
    let _g = process_lock();
    let dir = fresh_dir("hung");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "long",
        &[("duration = 5.0", "duration = 600.0")],
    );
    let run_dir = dir.join("run");
    let mut launcher = spawn_tauguard(&[
        "run",
        scn.to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
        "--no-plot",
        "--peer-timeout",
        "0.5",
    ]);
    wait_until(Duration::from_secs(30), "samples flowing", || {
        std::fs::metadata(run_dir.join("samples.csv")).is_ok_and(|m| m.len() > 100_000)
            && run_dir.join("processes.json").exists()
    });
    let procs = json(&run_dir.join("processes.json"));
    // Alive but silent: stopped, not killed.
    signal(procs["controller_pid"].as_u64().unwrap(), Signal::SIGSTOP);
    let st = wait_with_watchdog(&mut launcher, Duration::from_secs(30), "launcher");
    let err = stderr_text(&mut launcher);
    assert_eq!(st.code(), Some(4), "{err}");
    let s = json(&run_dir.join("summary.json"));
    let p = &s["processes"];
    assert_eq!(p["first_failure"], "plant", "{p}");
    assert_eq!(p["plant"]["code"], 4, "{p}");
    // The stopped controller could not follow: the launcher killed it after
    // --peer-timeout + 1 s.
    assert_eq!(p["controller"]["killed_by_launcher"], true, "{p}");
    let plant = json(&run_dir.join("plant.json"));
    assert!(
        plant["ending"]["failure"]
            .as_str()
            .unwrap()
            .contains("the controller stopped answering at sample"),
        "{}",
        plant["ending"]["failure"]
    );
    assert_csvs_end_at_a_row_boundary(&run_dir);
}

#[test]
fn a_second_plant_on_a_run_id_is_a_transport_error_exit_5() {
    let _g = process_lock();
    let dir = fresh_dir("two-plants");
    let scn = scenario_variant(&dir, "samg1", "t", &[]);
    let id = RunId::fresh("two-plants");
    let args = side(
        "plant",
        &scn,
        id.as_str(),
        &dir.join("a"),
        "lockstep",
        &["--connect-timeout", "20"],
    );
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut first = spawn_tauguard(&a);
    let pid = first.id();
    wait_until(Duration::from_secs(10), "the first plant's node", || {
        iceoryx2_nodes().iter().any(|(_, p)| *p == pid)
    });
    std::thread::sleep(Duration::from_millis(100));
    let out = run(&side(
        "plant",
        &scn,
        id.as_str(),
        &dir.join("b"),
        "lockstep",
        &[],
    ));
    signal(pid as u64, Signal::SIGTERM);
    wait_with_watchdog(&mut first, Duration::from_secs(10), "first plant");
    assert_code(&out, 5);
    let t = output_text(&out);
    assert!(
        t.contains("cannot create a port on the state service") && t.contains("transport error"),
        "{t}"
    );
}

#[test]
fn records_that_cannot_be_written_are_exit_7() {
    let _g = process_lock();
    let dir = fresh_dir("io-error");
    let scn = scenario_variant(&dir, "samg1", "io", &[("duration = 5.0", "duration = 0.2")]);
    for mode in ["lockstep", "realtime"] {
        // samples.csv cannot be created: a folder has its name (root may
        // write anywhere, so permissions would not stop it). `tauguard run`
        // takes only an empty --out folder, so the processes are started by
        // hand (the launcher's exit 7 on a full disk is in abuse.rs).
        let run_dir = dir.join(mode);
        std::fs::create_dir_all(run_dir.join("samples.csv")).unwrap();
        let id = RunId::fresh("io");
        let ctl = side(
            "controller",
            &scn,
            id.as_str(),
            &run_dir,
            mode,
            &["--peer-timeout", "0.5"],
        );
        let c: Vec<&str> = ctl.iter().map(String::as_str).collect();
        let mut controller = spawn_tauguard(&c);
        let out = run(&side("plant", &scn, id.as_str(), &run_dir, mode, &[]));
        wait_with_watchdog(&mut controller, Duration::from_secs(30), "controller");
        assert_code(&out, 7);
        let log = output_text(&out);
        assert!(
            log.contains("samples.csv") && log.contains("Is a directory"),
            "{mode}: {log}"
        );
        assert!(log.contains("exit 7"), "{mode}: {log}");
    }
}

#[test]
fn a_required_realtime_knob_that_is_refused_is_exit_8() {
    let _g = process_lock();
    let dir = fresh_dir("rt-require");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let scn = scenario_variant(
        &dir,
        "samg1",
        "req",
        &[("fifo_priority = 80", "fifo_priority = 80\nrequire = true")],
    );
    std::fs::set_permissions(&scn, std::fs::Permissions::from_mode(0o644)).unwrap();
    let id = RunId::fresh("req");
    let args = side(
        "controller",
        &scn,
        id.as_str(),
        &dir.join("c"),
        "realtime",
        &["--connect-timeout", "2"],
    );
    // SCHED_FIFO needs CAP_SYS_NICE or an RLIMIT_RTPRIO: as root, run it as
    // nobody, who has neither.
    let mut cmd = Command::new(tauguard());
    cmd.args(&args).stdout(Stdio::null()).stderr(Stdio::piped());
    if nix::unistd::geteuid().is_root() {
        cmd.uid(65534).gid(65534);
    }
    let out = cmd.output().unwrap();
    assert_eq!(out.status.code(), Some(8), "{}", output_text(&out));
    let t = output_text(&out);
    assert!(
        t.contains("required real-time setup refused") && t.contains("sched_fifo"),
        "{t}"
    );
}

#[test]
fn a_core_this_machine_lacks_is_valid_but_refused_at_process_start_with_exit_2() {
    let dir = fresh_dir("no-such-core");
    let missing = tauguard::timing::available_cores()
        .into_iter()
        .max()
        .map_or(64, |m| m + 1);
    let rule = format!("= {missing}: must be a core this machine has (available: ");
    let asks = |field: &str| {
        let (section_core, name) = match field {
            "controller.core" => ("core = 1\n", "ctl-core"),
            _ => ("core = 0\n", "plant-core"),
        };
        scenario_variant(
            &dir,
            "samg1",
            name,
            &[(section_core, &format!("core = {missing}\n"))],
        )
    };
    for (field, role) in [("controller.core", "controller"), ("plant.core", "plant")] {
        let scn = asks(field);
        // Valid: validation does not read the machine...
        tauguard::Scenario::load(&scn).expect("valid on every machine");
        // ...so check's file part passes, and its machine check, labelled
        // apart, names the field.
        let out = run(&["check".to_string(), scn.display().to_string()]);
        assert_code(&out, 0);
        let t = output_text(&out);
        assert!(t.contains("is a valid scenario"), "{t}");
        assert!(
            t.contains("machine check (this machine, not the file)")
                && t.contains(&format!("REFUSED {field} {rule}")),
            "{t}"
        );
        // The process refuses it at its start, naming field, value and rule,
        // before it opens anything (not a connection timeout).
        for mode in ["lockstep", "realtime"] {
            let id = RunId::fresh("no-core");
            let out = run(&side(
                role,
                &scn,
                id.as_str(),
                &dir.join(format!("{role}-{mode}")),
                mode,
                &["--connect-timeout", "5"],
            ));
            assert_code(&out, 2);
            let t = output_text(&out);
            assert!(
                t.contains(&format!("{field} {rule}")) && t.contains("(exit 2: bad input)"),
                "{role} {mode}: {t}"
            );
            assert!(!t.contains("never connected"), "{role} {mode}: {t}");
        }
        // The launcher refuses it before it starts a process.
        let run_dir = dir.join(format!("run-{role}"));
        let out = run(&[
            "run".to_string(),
            scn.display().to_string(),
            "--out".to_string(),
            run_dir.display().to_string(),
        ]);
        assert_code(&out, 2);
        let t = output_text(&out);
        assert!(
            t.contains("cannot run on this machine") && t.contains(&format!("{field} {rule}")),
            "{t}"
        );
        assert!(
            !run_dir.exists(),
            "no run folder for a run that never started"
        );
    }
}
