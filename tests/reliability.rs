//! Reliability through the real processes: kill -9 in realtime (the survivor
//! reaches its safe state), SIGINT/SIGTERM (orderly stop, data flushed), the
//! watchdog, a NaN command, a layout-version mismatch.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tauguard::transport::{msg, ControlCommand, ControllerLink, RunId};

use crate::util::*;

fn signal(pid: u64, s: Signal) {
    kill(Pid::from_raw(pid as i32), s).expect("signal");
}

/// Start `tauguard run` in the background on `scn` and wait until its
/// processes are up and samples are flowing.
fn start_run(scn: &Path, dir: &Path, mode: &str) -> (Child, serde_json::Value) {
    let child = Command::new(tauguard())
        .args([
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--out",
            dir.to_str().unwrap(),
            "--no-plot",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let start = Instant::now();
    loop {
        let len = std::fs::metadata(dir.join("samples.csv"))
            .map(|m| m.len())
            .unwrap_or(0);
        if len > 50_000 && dir.join("processes.json").exists() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "run did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    (child, json(&dir.join("processes.json")))
}

fn long_samg1(dir: &Path) -> std::path::PathBuf {
    scenario_variant(
        dir,
        "samg1",
        "long",
        &[("duration = 5.0", "duration = 60.0")],
    )
}

fn stderr_of(child: &mut Child) -> String {
    let mut s = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut s).unwrap();
    s
}

#[test]
fn realtime_kill_9_of_the_controller_leaves_the_plant_in_its_safe_state() {
    let _g = process_lock();
    let dir = fresh_dir("rt-kill-controller");
    let run = dir.join("run");
    let (mut child, procs) = start_run(&long_samg1(&dir), &run, "realtime");
    signal(procs["controller_pid"].as_u64().unwrap(), Signal::SIGKILL);
    let st = wait_with_watchdog(&mut child, Duration::from_secs(30), "launcher");
    assert_eq!(st.code(), Some(3), "{}", stderr_of(&mut child));
    let s = json(&run.join("summary.json"));
    assert_eq!(s["processes"]["first_failure"], "controller");
    assert_eq!(s["processes"]["plant"]["code"], 3);
    assert_eq!(s["processes"]["plant"]["killed_by_launcher"], false);
    // The plant held its safe command from watchdog_periods * tau after the
    // last command it applied (the stated bound), and wrote its whole report.
    let dog = &s["watchdog"];
    assert!(dog["engaged"].as_u64().unwrap() >= 1, "{dog}");
    assert!(dog["steps_in_safe_state"].as_u64().unwrap() > 0);
    let (_, rows) = {
        let text = std::fs::read_to_string(run.join("timing.csv")).unwrap();
        let mut l = text.lines();
        let h: Vec<String> = l.next().unwrap().split(',').map(str::to_string).collect();
        (
            h,
            l.map(|r| r.split(',').map(str::to_string).collect::<Vec<_>>())
                .collect::<Vec<_>>(),
        )
    };
    let last_effect: u64 = rows
        .iter()
        .filter(|r| r[1] == "applied" || r[1] == "final")
        .map(|r| r[3].parse().unwrap())
        .max()
        .unwrap();
    let engaged_last = dog["first_engaged_step"].as_u64().unwrap();
    // Engagements before the kill (VM stalls) are possible; the last
    // command's hold must end in the safe state exactly 10 periods later.
    assert!(
        engaged_last <= last_effect + 10 * 138,
        "{engaged_last} vs {last_effect}"
    );
    assert!(
        s["ending"]["ended"] == "failed"
            && s["verdict_line"].as_str().unwrap().contains("WATCHDOG"),
        "{}",
        s["verdict_line"]
    );
    tauguard::rows::read_samples(&run.join("samples.csv")).expect("parseable");
}

#[test]
fn realtime_kill_9_of_the_plant_makes_the_controller_stop_publishing() {
    let _g = process_lock();
    let dir = fresh_dir("rt-kill-plant");
    let run = dir.join("run");
    let (mut child, procs) = start_run(&long_samg1(&dir), &run, "realtime");
    signal(procs["plant_pid"].as_u64().unwrap(), Signal::SIGKILL);
    let st = wait_with_watchdog(&mut child, Duration::from_secs(30), "launcher");
    assert_eq!(st.code(), Some(3), "{}", stderr_of(&mut child));
    let s = json(&run.join("summary.json"));
    let c = &s["processes"]["controller"];
    assert_eq!(c["code"], 3, "the controller exits 'peer lost': {c}");
    assert_eq!(c["killed_by_launcher"], false);
    let gap = c["wall_seconds"].as_f64().unwrap()
        - s["processes"]["plant"]["wall_seconds"].as_f64().unwrap();
    assert!(gap < 1.0, "controller exited {gap} s after the plant died");
    // Its report is there, and says it stopped publishing on a stale state.
    let ctl = json(&run.join("controller.json"));
    assert!(ctl["stale_skipped"].as_u64().unwrap() >= 1, "{ctl}");
    assert!(
        ctl["failure"].as_str().unwrap().contains("died"),
        "{}",
        ctl["failure"]
    );
    // What the plant recorded before dying is parseable, and the launcher says so.
    let recs = tauguard::rows::read_samples(&run.join("samples.csv")).expect("parseable");
    assert_eq!(s["complete"], false);
    assert_eq!(s["recorded"]["samples"].as_u64(), Some(recs.len() as u64));
    // And the next run starts cleanly over the stale resources.
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--mode",
            "lockstep",
            "--out",
            dir.join("next").to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 0);
}

fn interrupt_run(mode: &str, target: &str, sig: Signal) {
    let _g = process_lock();
    let dir = fresh_dir(&format!("int-{mode}-{target}"));
    let run = dir.join("run");
    let (mut child, procs) = start_run(&long_samg1(&dir), &run, mode);
    let pid = match target {
        "launcher" => child.id() as u64,
        other => procs[format!("{other}_pid")].as_u64().unwrap(),
    };
    signal(pid, sig);
    let st = wait_with_watchdog(&mut child, Duration::from_secs(30), "launcher");
    assert_eq!(st.code(), Some(130), "{}", stderr_of(&mut child));
    let s = json(&run.join("summary.json"));
    assert_eq!(s["interrupted"], true);
    for who in ["plant", "controller"] {
        assert_eq!(
            s["processes"][who]["code"], 130,
            "{who} stopped in order: {}",
            s["processes"][who]
        );
        let ending = if who == "plant" {
            &s["ending"]
        } else {
            &s["controller"]
        };
        assert!(
            !ending["interrupted"].is_null(),
            "{who} says it was interrupted"
        );
    }
    let at = s["ending"]["interrupted"]["at_sample"]
        .as_u64()
        .expect("at which sample");
    let v = s["verdict_line"].as_str().unwrap();
    assert!(
        v.starts_with("INTERRUPTED") && v.contains(&format!("at sample {at}")),
        "{v}"
    );
    // Every recorder flushed: the files are whole and agree with the summary.
    let recs = tauguard::rows::read_samples(&run.join("samples.csv")).expect("parseable");
    assert_eq!(s["samples"].as_u64(), Some(recs.len() as u64));
    assert!(recs.len() > 100);
    if mode == "lockstep" {
        assert_eq!(
            recs.last().unwrap().k,
            at,
            "the last sample recorded is the last applied"
        );
        let traj = tauguard::rows::read_trajectory(&run.join("trajectory.csv")).unwrap();
        assert!(traj.len() > 2);
    }
}

#[test]
fn sigint_to_the_launcher_stops_a_realtime_run_in_order() {
    interrupt_run("realtime", "launcher", Signal::SIGINT);
}

#[test]
fn sigterm_to_the_controller_stops_a_realtime_run_in_order() {
    interrupt_run("realtime", "controller", Signal::SIGTERM);
}

#[test]
fn sigint_to_the_plant_stops_a_lockstep_run_in_order() {
    interrupt_run("lockstep", "plant", Signal::SIGINT);
}

#[test]
fn the_watchdog_engages_while_the_controller_is_frozen_and_releases_after() {
    let _g = process_lock();
    let dir = fresh_dir("watchdog");
    let run = dir.join("run");
    let scn = scenario_variant(&dir, "samg1", "wd", &[("duration = 5.0", "duration = 2.0")]);
    let (mut child, procs) = start_run(&scn, &run, "realtime");
    let ctl = procs["controller_pid"].as_u64().unwrap();
    signal(ctl, Signal::SIGSTOP);
    std::thread::sleep(Duration::from_millis(100));
    signal(ctl, Signal::SIGCONT);
    let st = wait_with_watchdog(&mut child, Duration::from_secs(30), "launcher");
    assert_eq!(st.code(), Some(0), "{}", stderr_of(&mut child));
    let s = json(&run.join("summary.json"));
    let dog = &s["watchdog"];
    assert!(
        dog["engaged"].as_u64().unwrap() >= 1 && dog["resumed"].as_u64().unwrap() >= 1,
        "{dog}"
    );
    // 100 ms frozen minus the 10-period bound: tens of thousands of steps in the safe state
    assert!(
        dog["steps_in_safe_state"].as_u64().unwrap() > 50_000,
        "{dog}"
    );
    assert!(s["verdict_line"].as_str().unwrap().contains("WATCHDOG"));
}

/// Play the controller in this test process (real shared memory, real plant
/// process) and misbehave on purpose.
fn fake_controller(
    name: &str,
    misbehave: impl Fn(u64, &mut ControlCommand),
) -> (std::process::ExitStatus, String, std::path::PathBuf) {
    let dir = fresh_dir(name);
    let scn = scenario_variant(
        &dir,
        "samg1",
        "short",
        &[("duration = 5.0", "duration = 0.01")],
    );
    let run = RunId::fresh(name);
    let out = dir.join("run");
    let mut plant = Command::new(tauguard())
        .args([
            "plant",
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            run.as_str(),
            "--out",
            out.to_str().unwrap(),
            "--mode",
            "lockstep",
            "--peer-timeout",
            "2",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    tauguard::transport::quiet_logs();
    let mut link = ControllerLink::open_controller(&run).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    while let Ok(st) = link.recv_until(Duration::from_secs(5), |_| true) {
        if st.flags & msg::STATE_FINAL != 0 {
            let mut ack = ControlCommand::new();
            ack.flags = msg::CMD_FINAL;
            let _ = link.send(ack);
            break;
        }
        let mut c = ControlCommand::new();
        c.k = st.seq;
        c.u = -st.x / (0.01 - st.x.abs());
        c.x_sampled = st.x;
        misbehave(st.seq, &mut c);
        if link.send(c).is_err() {
            break;
        }
    }
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "plant");
    let err = stderr_of(&mut plant);
    (status, err, out)
}

#[test]
fn a_nan_command_is_never_applied() {
    let _g = process_lock();
    let (status, err, out) = fake_controller("nan", |k, c| {
        if k == 3 {
            c.u = f64::NAN;
        }
    });
    assert!(status.success(), "{err}");
    let p = json(&out.join("plant.json"));
    assert_eq!(p["commands"]["non_finite_commands"], 1);
    let recs = tauguard::rows::read_samples(&out.join("samples.csv")).unwrap();
    assert_eq!(recs[3].u, 0.0, "the safe command replaced the NaN");
    assert!(recs.iter().all(|r| r.x.is_finite() && r.u.is_finite()));
    assert_eq!(p["non_finite_steps"], 0);
}

#[test]
fn a_peer_with_another_layout_version_is_refused() {
    let _g = process_lock();
    let (status, err, _) = fake_controller("layout", |k, c| {
        if k == 2 {
            c.layout_version = 99;
        }
    });
    assert_eq!(status.code(), Some(6), "{err}");
    assert!(
        err.contains("layout version 99") && err.contains("refusing"),
        "{err}"
    );
}

#[test]
fn soak_reports_memory_anomalies_and_lost_samples() {
    let _g = process_lock();
    let dir = fresh_dir("soak");
    let out = run_tauguard(
        &[
            "soak",
            "samg1",
            "--minutes",
            "0.03",
            "--sample-seconds",
            "0.5",
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 0);
    let r = json(&dir.join("soak.json"));
    assert_eq!(r["complete"], true);
    assert_eq!(r["samples_lost"], 0);
    assert_eq!(r["samples_sent"], r["samples_seen_by_plant"]);
    assert!(r["samples_sent"].as_u64().unwrap() > 5000);
    assert!(
        r["memory"]["plant"]["growth_kib"].is_i64()
            && r["memory"]["controller"]["end_kib"].as_u64().unwrap() > 0,
        "{}",
        r["memory"]
    );
    for k in [
        "holds_over_tau_star",
        "late_plant_steps",
        "watchdog_engaged",
        "records_dropped",
        "controller_missed_samples",
    ] {
        assert!(r["anomalies"][k].is_u64(), "{k}: {}", r["anomalies"][k]);
    }
}
