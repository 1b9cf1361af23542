//! Lockstep mode through the real processes: bit-identical to the in-process
//! engine, parallel runs, and a peer killed mid-run.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::*;

const SHIPPED: [&str; 6] = [
    "samg1",
    "pert",
    "lvb-bfa",
    "lvb-linear",
    "ic-0.201",
    "ic-201",
];

/// The summary fields that describe the loop (not the machine).
fn loop_fields(v: &serde_json::Value) -> serde_json::Value {
    let mut v = v.clone();
    let o = v.as_object_mut().expect("summary object");
    for k in [
        "mode",
        "wall_seconds",
        "steps_per_second",
        "realtime_factor",
    ] {
        o.remove(k);
    }
    o.retain(|k, _| {
        ![
            "complete",
            "run_id",
            "processes",
            "plant",
            "controller",
            "verdict",
            "interrupted",
            "recorded",
            "provenance",
            "observer",
        ]
        .contains(&k.as_str())
    });
    v
}

fn sim(dir: &Path, name: &str) {
    let out = run_tauguard(
        &[
            "sim",
            scenario(name).to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
}

fn lockstep(dir: &Path, scn: &Path) -> std::process::Output {
    run_mode(scn, "lockstep", dir)
}

#[test]
fn every_shipped_scenario_is_bit_identical_to_the_engine() {
    let _g = process_lock();
    let base = fresh_dir("bit-identical");
    for name in SHIPPED {
        let a = base.join(format!("{name}-sim"));
        let b = base.join(format!("{name}-lockstep"));
        sim(&a, name);
        let out = lockstep(&b, &scenario(name));
        assert_code(&out, 0);
        assert_matches_engine(name, &a, &b);
    }
}

/// The lockstep run in `b` against the engine's in `a`: the same records
/// byte for byte, the same summary, and the observer agreeing.
fn assert_matches_engine(name: &str, a: &Path, b: &Path) {
    let sa = std::fs::read(a.join("samples.csv")).unwrap();
    let sb = std::fs::read(b.join("samples.csv")).unwrap();
    assert!(sa.len() > 100, "{name}: samples.csv too short");
    assert!(
        sa == sb,
        "{name}: lockstep samples.csv differs from the in-process engine's"
    );
    let ta = std::fs::read(a.join("trajectory.csv")).unwrap();
    let tb = std::fs::read(b.join("trajectory.csv")).unwrap();
    assert!(ta == tb, "{name}: trajectory.csv differs");
    let ja = json(&a.join("summary.json"));
    let jb = json(&b.join("summary.json"));
    assert_eq!(
        loop_fields(&ja),
        loop_fields(&jb),
        "{name}: summaries disagree"
    );
    assert_eq!(jb["mode"], "lockstep");
    assert_eq!(jb["complete"], true);
    // the controller answered every sample the plant published
    assert_eq!(jb["controller"]["samples"], jb["samples"], "{name}");
    let rows = std::fs::read_to_string(b.join("controller.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1;
    assert_eq!(
        Some(rows),
        jb["samples"].as_u64(),
        "{name}: controller.csv rows"
    );
    // tauguard's observer, from the wire alone (the plant's feed and
    // the commands), judged the run as the plant loop did.
    let o = &jb["observer"];
    assert_eq!(o["judged"], false, "{name}");
    // The feed and the commands are rings the launcher's observer drains
    // between sleeps: a lockstep run publishes tens of thousands of
    // messages a second, so a descheduled observer can lose some (ic-201:
    // 2 gaps, one command of 325473 missed, once on a clean clone's
    // .ci/run), and it counts them. With none lost its judgement is the
    // plant loop's exactly.
    assert_eq!(o["feed"]["foreign"], 0, "{name}");
    assert_eq!(o["feed"]["foreign_commands"], 0, "{name}");
    if o["feed"]["gaps"] != 0 {
        eprintln!("{name}: the observer's wire lost messages: {o}");
        return;
    }
    assert_eq!(o["agrees"], true, "{name}: observer {o}");
    assert_eq!(o["verdict"], jb["verdict"]["kind"], "{name}");
    // The safe command's interval from step 0, then one per command.
    assert_eq!(
        o["feed"]["reports"].as_u64(),
        jb["samples"].as_u64().map(|n| n + 1),
        "{name}: one report per interval"
    );
    assert_eq!(
        o["feed"]["commands"], jb["samples"],
        "{name}: every command seen"
    );
}

#[test]
fn the_state_on_a_blackboard_is_bit_identical_to_the_engine_too() {
    let _g = process_lock();
    let base = fresh_dir("bit-identical-board");
    for name in ["samg1", "pert"] {
        let a = base.join(format!("{name}-sim"));
        let b = base.join(format!("{name}-lockstep"));
        sim(&a, name);
        let mut text = std::fs::read_to_string(scenario(name)).unwrap();
        text.push_str("\n[link]\nstate = \"blackboard\"\n");
        let scn = base.join(format!("{name}-board.toml"));
        std::fs::write(&scn, text).unwrap();
        let out = lockstep(&b, &scn);
        assert_code(&out, 0);
        let written = std::fs::read_to_string(b.join("scenario.toml")).unwrap();
        assert!(written.contains("blackboard"), "{name}: {written}");
        assert_matches_engine(name, &a, &b);
    }
}

#[test]
fn two_lockstep_runs_at_once_do_not_interfere() {
    let _g = process_lock();
    let base = fresh_dir("parallel");
    sim(&base.join("ref"), "samg1");
    let spawn = |d: &Path| {
        Command::new(tauguard())
            .args([
                "run",
                scenario("samg1").to_str().unwrap(),
                "--out",
                d.to_str().unwrap(),
                "--no-plot",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn")
    };
    let (da, db) = (base.join("a"), base.join("b"));
    let mut a = spawn(&da);
    let mut b = spawn(&db);
    let sa = wait_with_watchdog(&mut a, Duration::from_secs(120), "run a");
    let sb = wait_with_watchdog(&mut b, Duration::from_secs(120), "run b");
    assert!(sa.success() && sb.success(), "{sa:?} {sb:?}");
    let reference = std::fs::read(base.join("ref/samples.csv")).unwrap();
    for d in [&da, &db] {
        assert!(
            std::fs::read(d.join("samples.csv")).unwrap() == reference,
            "{}",
            d.display()
        );
    }
    let (ja, jb) = (
        json(&da.join("summary.json")),
        json(&db.join("summary.json")),
    );
    assert_ne!(ja["run_id"], jb["run_id"], "each run has its own services");
}

/// Start a long lockstep run, wait until it is well under way, `kill -9`
/// one side, and check the survivor's exit, the launcher's report and the
/// data left behind.
/// `extra` is appended to the scenario.
fn kill_mid_run(victim: &str, extra: &str) {
    let _g = process_lock();
    let tag = if extra.is_empty() { "" } else { "-variant" };
    let dir = fresh_dir(&format!("kill-{victim}{tag}"));
    let scn = scenario_variant(
        &dir,
        "samg1",
        "long",
        &[("duration = 5.0", "duration = 600.0")],
    );
    std::fs::write(&scn, std::fs::read_to_string(&scn).unwrap() + extra).unwrap();
    let run_dir = dir.join("run");
    let mut launcher = Command::new(tauguard())
        .args([
            "run",
            scn.to_str().unwrap(),
            "--out",
            run_dir.to_str().unwrap(),
            "--no-plot",
            "--peer-timeout",
            "2",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // Wait for the run to be under way: processes.json written and samples flowing.
    let start = Instant::now();
    let samples = run_dir.join("samples.csv");
    loop {
        let len = std::fs::metadata(&samples).map(|m| m.len()).unwrap_or(0);
        if len > 200_000 && run_dir.join("processes.json").exists() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "run did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let procs = json(&run_dir.join("processes.json"));
    let pid = procs[format!("{victim}_pid")].as_u64().unwrap() as i32;
    let killed_at = Instant::now();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    let st = wait_with_watchdog(
        &mut launcher,
        Duration::from_secs(30),
        "launcher after kill",
    );
    let took = killed_at.elapsed();
    assert!(!st.success(), "the launcher must report the failure");
    let mut err = String::new();
    std::io::Read::read_to_string(launcher.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(err.contains(&format!("first to fail: {victim}")), "{err}");
    assert!(err.contains("killed by signal 9"), "{err}");

    let summary = json(&run_dir.join("summary.json"));
    assert_eq!(summary["complete"], false);
    let survivor = if victim == "plant" {
        "controller"
    } else {
        "plant"
    };
    let s = &summary["processes"][survivor];
    assert_eq!(s["code"], 3, "survivor exits with 'peer lost': {s}");
    assert_eq!(
        s["killed_by_launcher"], false,
        "survivor noticed by itself: {s}"
    );
    // Stated bound for a dead peer: one peer poll (20 ms) plus reading the
    // node list; asserted with slack for the VM's stalls of tens of ms.
    let gap = s["wall_seconds"].as_f64().unwrap()
        - summary["processes"][victim]["wall_seconds"]
            .as_f64()
            .unwrap();
    assert!(gap < 1.0, "survivor exited {gap} s after the victim died");
    assert!(
        took < Duration::from_secs(10),
        "launcher returned after {took:?}"
    );
    assert_eq!(summary["processes"]["first_failure"], victim);

    // samples.csv holds complete, consecutive rows up to the crash.
    assert_csvs_end_at_a_row_boundary(&run_dir);
    let recs = read_samples(&samples).expect("parseable after a crash");
    assert!(recs.len() > 1000);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(r.k, i as u64);
    }

    // A run on the very run id of the crash starts cleanly: the victim's
    // ports (one publisher per service) are gone.
    let run_id = procs["run_id"].as_str().unwrap().to_string();
    rerun_on_run_id_with(&dir, &run_id, extra);
}

const ON_A_BLACKBOARD: &str = "\n[link]\nstate = \"blackboard\"\n";

#[test]
fn controller_killed_mid_run_on_a_blackboard() {
    kill_mid_run("controller", ON_A_BLACKBOARD);
}

#[test]
fn plant_killed_mid_run_on_a_blackboard() {
    // The killed plant created the board: the next run on its run id must
    // find the stale board removed, not "already exists".
    kill_mid_run("plant", ON_A_BLACKBOARD);
}

#[test]
fn controller_killed_mid_run() {
    kill_mid_run("controller", "");
}

#[test]
fn plant_killed_mid_run() {
    kill_mid_run("plant", "");
}
