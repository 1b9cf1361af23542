//! Reliability through the real processes: kill -9 in realtime (the survivor
//! reaches its safe state, within one peer poll), a run id reused after a
//! kill, SIGINT/SIGTERM (orderly stop, data flushed), the watchdog to the
//! step, a NaN command, a non-finite state, k gaps and duplicates, a
//! layout-version mismatch.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;

use crate::fake;
use crate::util::*;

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

/// A samg1 run that the test ends early: a day in realtime (nothing of a
/// run may size itself by its length: the launcher's observer once
/// reserved room for every row of the run at its start, 30 GB for a day of
/// samg1, an abort before the first sample), a minute in lockstep (whose
/// trajectory, decimated over the whole duration, must have points by the
/// time the test ends it).
fn long_samg1(dir: &Path, mode: &str) -> std::path::PathBuf {
    let duration = if mode == "realtime" {
        "duration = 86400.0"
    } else {
        "duration = 60.0"
    };
    scenario_variant(dir, "samg1", "long", &[("duration = 5.0", duration)])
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
    let (mut child, procs) = start_run(&long_samg1(&dir, "realtime"), &run, "realtime");
    let ctl = procs["controller_pid"].as_u64().unwrap();
    signal(ctl, Signal::SIGKILL);
    // When the controller is gone, on the plant's clock: every thread
    // exited (its leader a zombie, or reaped), so its files, and its
    // iceoryx2 node's lock, are released. Under load a killed process's
    // threads take milliseconds to get a core and exit.
    let died_ns = {
        let start = Instant::now();
        loop {
            let tasks = std::fs::read_dir(format!("/proc/{ctl}/task")).map(|d| d.count());
            let zombie = std::fs::read_to_string(format!("/proc/{ctl}/stat"))
                .map(|st| st.rsplit(')').next().unwrap().trim_start().starts_with('Z'));
            match (tasks, zombie) {
                (Err(_), _) | (_, Err(_)) | (Ok(1), Ok(true)) => break tauguard::timing::mono_ns(),
                _ => {}
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "the controller did not die"
            );
            std::thread::sleep(Duration::from_micros(200));
        }
    };
    let st = wait_with_watchdog(&mut child, Duration::from_secs(30), "launcher");
    assert_eq!(st.code(), Some(3), "{}", stderr_of(&mut child));
    let s = json(&run.join("summary.json"));
    assert_eq!(s["processes"]["first_failure"], "controller");
    assert_eq!(s["processes"]["plant"]["code"], 3);
    assert_eq!(s["processes"]["plant"]["killed_by_launcher"], false);
    assert!(
        s["ending"]["ended"] == "failed"
            && s["verdict_line"].as_str().unwrap().contains("WATCHDOG"),
        "{}",
        s["verdict_line"]
    );
    // The plant held its safe command from exactly watchdog_periods x tau
    // after the last command it applied (engagements before the kill, after
    // VM stalls, are checked the same way), and wrote its whole report.
    let engaged = watchdog_rows_agree(&run, &s, 10);
    let t = Csv::read(&run.join("timing.csv"));
    let last = t.rows.last().unwrap();
    assert_eq!(
        last[t.col("status")],
        "final",
        "the killed controller's last command"
    );
    let last_effect: u64 = t.get(last, "effect_step");
    let after_kill = *engaged.last().expect("an engagement after the kill");
    assert_eq!(after_kill, last_effect + 10 * 138);
    // While safe, the plant polls the controller's node every 20 ms (the
    // first poll at the safe state): the poll that finds the controller dead
    // starts within one period of both the safe state and the death. That
    // poll is at the last step; a step is never run before it is due
    // (t0 + n h), so its due time bounds the poll's start from below
    // whatever the VM's stalls (which only make the plant later). What the
    // check then costs (the node list, the dead node's cleanup) is after.
    let wd = t.rows_where("status", "watchdog");
    let wd_wall: u64 = t.get(wd.last().unwrap(), "hold_wall_ns");
    let end_wall: u64 = t.get(last, "hold_wall_ns");
    let t0 = s["plant"]["t0_ns"].as_u64().unwrap();
    let end_ns = t0 + (s["wall_seconds"].as_f64().unwrap() * 1e9).round() as u64;
    let engaged_ns = end_ns - (end_wall - wd_wall);
    let found_due = t0 + s["plant_steps"].as_u64().unwrap() * 1000;
    let bound = engaged_ns.max(died_ns) + 20_000_000 + 1_000_000;
    assert!(
        found_due <= bound,
        "the poll that found the controller dead started {} ns after its safe state and \
         {} ns after its death",
        found_due as i64 - engaged_ns as i64,
        found_due as i64 - died_ns as i64
    );
    assert_csvs_end_at_a_row_boundary(&run);
    read_samples(&run.join("samples.csv")).expect("parseable");
    rerun_on_run_id(&dir, procs["run_id"].as_str().unwrap());
}

#[test]
fn realtime_kill_9_of_the_plant_makes_the_controller_stop_publishing() {
    let _g = process_lock();
    let dir = fresh_dir("rt-kill-plant");
    let run = dir.join("run");
    let (mut child, procs) = start_run(&long_samg1(&dir, "realtime"), &run, "realtime");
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
    assert_csvs_end_at_a_row_boundary(&run);
    let recs = read_samples(&run.join("samples.csv")).expect("parseable");
    assert_eq!(s["complete"], false);
    assert_eq!(s["recorded"]["samples"].as_u64(), Some(recs.len() as u64));
    // And a run on the same run id starts cleanly over what the plant left.
    rerun_on_run_id(&dir, procs["run_id"].as_str().unwrap());
}

#[test]
fn a_run_id_reused_after_kill_9_of_both_sides_starts_over_their_stale_resources() {
    let _g = process_lock();
    let dir = fresh_dir("stale");
    let run = dir.join("run");
    let (mut child, procs) = start_run(&long_samg1(&dir, "lockstep"), &run, "lockstep");
    let pids = [
        procs["plant_pid"].as_u64().unwrap(),
        procs["controller_pid"].as_u64().unwrap(),
    ];
    // Stopped first, so neither side can clean up after the other, nor the
    // launcher after both (its observer's node would remove them when it
    // leaves the run's services): all three are killed.
    let launcher = u64::from(child.id());
    for p in [launcher].iter().chain(&pids) {
        signal(*p, Signal::SIGSTOP);
    }
    for p in [launcher].iter().chain(&pids) {
        signal(*p, Signal::SIGKILL);
    }
    wait_with_watchdog(&mut child, Duration::from_secs(30), "launcher");
    let stale: Vec<PathBuf> = iceoryx2_nodes()
        .into_iter()
        .filter(|(_, pid)| pids.contains(&(*pid as u64)))
        .map(|(d, _)| d)
        .collect();
    // The plant's link and feed nodes and the controller's.
    assert_eq!(stale.len(), 3, "the killed nodes are left behind");
    let p = rerun_on_run_id(&dir, procs["run_id"].as_str().unwrap());
    assert!(
        p["plant"]["stale_nodes_removed"].as_u64().unwrap() >= 3,
        "stale_nodes_removed: {}",
        p["plant"]["stale_nodes_removed"]
    );
    for d in &stale {
        assert!(!d.exists(), "{} was not removed", d.display());
    }
}

#[test]
fn sigterm_to_the_launcher_stops_a_lockstep_run_in_order() {
    interrupt_run("lockstep", "launcher", Signal::SIGTERM);
}

fn interrupt_run(mode: &str, target: &str, sig: Signal) {
    let _g = process_lock();
    let dir = fresh_dir(&format!("int-{mode}-{target}"));
    let run = dir.join("run");
    let (mut child, procs) = start_run(&long_samg1(&dir, mode), &run, mode);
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
    let recs = read_samples(&run.join("samples.csv")).expect("parseable");
    assert_eq!(s["samples"].as_u64(), Some(recs.len() as u64));
    assert!(recs.len() > 100);
    if mode == "lockstep" {
        assert_eq!(
            recs.last().unwrap().k,
            at,
            "the last sample recorded is the last applied"
        );
        let traj = read_trajectory(&run.join("trajectory.csv")).unwrap();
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
    watchdog_rows_agree(&run, &s, 10);
    assert!(s["verdict_line"].as_str().unwrap().contains("WATCHDOG"));
}

fn short_samg1(dir: &Path, extra: &[(&str, &str)]) -> PathBuf {
    let mut r = vec![("duration = 5.0", "duration = 0.01")];
    r.extend_from_slice(extra);
    scenario_variant(dir, "samg1", "short", &r)
}

#[test]
fn a_nan_command_is_never_applied() {
    let _g = process_lock();
    let dir = fresh_dir("nan");
    let scn = short_samg1(&dir, &[("x0 = 0.005", "x0 = 0.005\nsafe_command = 0.5")]);
    let r = fake::lockstep_controller("nan", &scn, true, |k, c| {
        if k == 3 {
            c.u = f64::NAN;
        }
    });
    assert!(r.status.success(), "{}", r.stderr);
    let p = json(&r.out.join("plant.json"));
    assert_eq!(p["commands"]["non_finite_commands"], 1);
    let recs = read_samples(&r.out.join("samples.csv")).unwrap();
    assert_eq!(recs[3].u, 0.5, "the safe command replaced the NaN");
    assert!(recs
        .iter()
        .filter(|r| r.k != 3)
        .all(|r| r.u == tauguard::control::bfa(r.x, 0.01)));
    assert!(recs.iter().all(|r| r.x.is_finite() && r.u.is_finite()));
    assert_eq!(p["non_finite_steps"], 0);
}

#[test]
fn a_non_finite_state_gets_the_safe_command_not_the_law() {
    let _g = process_lock();
    let dir = fresh_dir("nan-state");
    let scn = short_samg1(&dir, &[("x0 = 0.005", "x0 = 0.005\nsafe_command = -0.75")]);
    let bad = |k: u64| match k {
        3 => f64::NAN,
        5 => f64::INFINITY,
        6 => f64::NEG_INFINITY,
        _ => 0.001 * k as f64,
    };
    let (status, err, out, cmds) = fake::lockstep_plant("nan-state", &scn, 10, bad);
    assert!(status.success(), "{err}");
    for c in &cmds {
        let want = if bad(c.k).is_finite() {
            tauguard::control::bfa(bad(c.k), 0.01)
        } else {
            -0.75
        };
        assert_eq!(c.u, want, "k = {}", c.k);
    }
    let ctl = json(&out.join("controller.json"));
    assert_eq!(ctl["non_finite_states"], 3, "{ctl}");
    assert_eq!(ctl["samples"], 10);
    let csv = Csv::read(&out.join("controller.csv"));
    assert_eq!(csv.rows.len(), 10);
    assert_eq!(csv.get::<f64>(&csv.rows[5], "u_k"), -0.75);
}

#[test]
fn a_peer_with_another_layout_version_is_refused() {
    let _g = process_lock();
    let dir = fresh_dir("layout");
    let r = fake::lockstep_controller("layout", &short_samg1(&dir, &[]), true, |k, c| {
        if k == 2 {
            c.layout_version = 99;
        }
    });
    assert_eq!(r.status.code(), Some(6), "{}", r.stderr);
    assert!(
        r.stderr.contains("layout version 99") && r.stderr.contains("refusing"),
        "{}",
        r.stderr
    );
}

#[test]
fn k_gaps_and_duplicates_are_counted_exactly() {
    let _g = process_lock();
    let dir = fresh_dir("k-gaps");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "gaps",
        &[("duration = 5.0", "duration = 0.1")],
    );
    // 7 indices never sent (none adjacent, none near the end), 5 sent twice.
    let skipped = [20u64, 50, 90, 200, 310, 420, 555];
    let doubled = [33u64, 100, 250, 400, 600];
    let (status, err, out, _) = fake::realtime_controller(
        "k-gaps",
        &scn,
        |k| skipped.contains(&k),
        |k| doubled.contains(&k),
    );
    assert!(status.success(), "{err}");
    let p = json(&out.join("plant.json"));
    assert_eq!(
        p["commands"]["duplicate_commands"],
        doubled.len() as u64,
        "{p}"
    );
    // Every applied command whose k is not the one before + 1 is a gap: the
    // skipped indices, and any the plant superseded (two in one step).
    let t = Csv::read(&out.join("timing.csv"));
    let mut applied: Vec<(u64, u64)> = t
        .rows
        .iter()
        .filter(|r| r[t.col("status")] == "applied" || r[t.col("status")] == "final")
        .map(|r| (t.get(r, "effect_step"), t.get(r, "k")))
        .collect();
    applied.sort_unstable();
    let gaps = applied.windows(2).filter(|w| w[1].1 != w[0].1 + 1).count() as u64;
    assert_eq!(p["commands"]["k_gaps"].as_u64(), Some(gaps), "{p}");
    // A skipped index never reaches the plant; when both its neighbours were
    // applied they are a gap (a VM stall that bunched commands may instead
    // have superseded a neighbour: then the bunch is the gap).
    let ks: BTreeSet<u64> = t.rows.iter().map(|r| t.get(r, "k")).collect();
    assert!(
        skipped.iter().all(|k| !ks.contains(k)),
        "a skipped index arrived"
    );
    for k in skipped {
        let around = applied
            .windows(2)
            .any(|w| w[0].1 == k - 1 && w[1].1 == k + 1);
        let neighbours = [k - 1, k + 1].map(|j| applied.iter().any(|a| a.1 == j));
        assert_eq!(around, neighbours == [true, true], "k = {k}");
    }
    let superseded = t.rows_where("status", "superseded").len() as u64;
    assert_eq!(p["timing"]["superseded"].as_u64(), Some(superseded));
    if superseded == 0 {
        assert_eq!(gaps, skipped.len() as u64);
    }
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
    // What was sent is what the controller's records say it sent (how many
    // a loaded VM lets it send in 1.8 s is not asserted).
    let sent = Csv::read(&dir.join("controller.csv"))
        .rows_where("status", "sent")
        .len() as u64;
    assert!(sent > 0);
    assert_eq!(r["samples_sent"].as_u64(), Some(sent));
    assert!(
        r["memory"]["plant"]["growth_kib"].is_i64()
            && r["memory"]["controller"]["end_kib"].as_u64().unwrap() > 0
            && r["memory"]["launcher"]["end_kib"].as_u64().unwrap() > 0,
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
