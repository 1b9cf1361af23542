//! An external controller (a program started by `--controller-command`)
//! that crashes, hangs or sends garbage ends a run as the built-in one
//! would: the watchdog engages, the exit codes are README's, the records
//! are whole. The misbehaving controller is the Python example with a
//! fault (tests/python/bad_controller.py).

use std::path::PathBuf;
use std::time::Duration;

use crate::util::*;

fn bad_controller(fault: &str, at: u64) -> String {
    let py = python_iceoryx2();
    let prog = root()
        .join("tests/python/bad_controller.py")
        .canonicalize()
        .unwrap();
    format!(
        "{} {} --fault={fault} --at={at}",
        py.display(),
        prog.display()
    )
}

/// Run `scn` in `mode` with the bad controller; the launcher's output and
/// the run folder.
fn run(scn: &std::path::Path, mode: &str, fault: &str, at: u64) -> (std::process::Output, PathBuf) {
    let out = scn.parent().unwrap().join(format!("run-{fault}"));
    let o = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--controller-command",
            &bad_controller(fault, at),
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(120),
    );
    (o, out)
}

fn records_whole(out: &std::path::Path) {
    assert_csvs_end_at_a_row_boundary(out);
    read_samples(&out.join("samples.csv")).expect("samples.csv parses");
    let s = json(&out.join("summary.json"));
    assert!(s["verdict_line"].as_str().is_some_and(|l| !l.is_empty()));
}

#[test]
fn a_crashing_external_controller_leaves_the_plant_safe_and_the_records_whole() {
    let _g = process_lock();
    let dir = fresh_dir("ext-crash");
    let scn = scenario_variant(
        &dir,
        "lvb-bfa",
        "ext",
        &[("duration = 5.0", "duration = 2.0")],
    );
    let (o, out) = run(&scn, "realtime", "crash", 50);
    assert_code(&o, 3);
    let s = json(&out.join("summary.json"));
    assert_eq!(
        s["processes"]["first_failure"],
        "controller",
        "{}",
        output_text(&o)
    );
    assert_eq!(s["processes"]["controller"]["signal"], 9);
    assert_eq!(s["processes"]["plant"]["code"], 3);
    assert_eq!(s["complete"], false);
    assert!(
        s["watchdog"]["engaged"].as_u64().unwrap() >= 1,
        "{}",
        s["watchdog"]
    );
    assert!(s["verdict_line"].as_str().unwrap().contains("WATCHDOG"));
    // The last command the plant applied is the one before the crash.
    let t = Csv::read(&out.join("timing.csv"));
    let last = t.rows.last().unwrap();
    assert_eq!(last[t.col("status")], "final");
    assert!(t.get::<u64>(last, "k") < 50);
    records_whole(&out);
}

#[test]
fn a_hung_external_controller_gets_the_watchdog_then_exit_4() {
    let _g = process_lock();
    let dir = fresh_dir("ext-hang");
    let scn = scenario_variant(&dir, "lvb-bfa", "ext", &[]);
    let (o, out) = run(&scn, "realtime", "hang", 50);
    assert_code(&o, 4);
    let s = json(&out.join("summary.json"));
    assert_eq!(s["processes"]["plant"]["code"], 4, "{}", output_text(&o));
    assert_eq!(s["processes"]["controller"]["killed_by_launcher"], true);
    assert!(
        s["watchdog"]["engaged"].as_u64().unwrap() >= 1,
        "{}",
        s["watchdog"]
    );
    // Held safe from 10 periods after the last command until the timeout.
    assert!(s["watchdog"]["steps_in_safe_state"].as_u64().unwrap() > 0);
    records_whole(&out);
}

#[test]
fn a_nan_from_an_external_controller_is_never_applied() {
    let _g = process_lock();
    let dir = fresh_dir("ext-nan");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "ext",
        &[
            ("duration = 5.0", "duration = 0.05"),
            ("x0 = 0.005", "x0 = 0.005\nsafe_command = 0.5"),
        ],
    );
    let (o, out) = run(&scn, "lockstep", "nan", 3);
    assert_code(&o, 0);
    let s = json(&out.join("summary.json"));
    assert_eq!(s["commands"]["non_finite_commands"], 1);
    assert_eq!(s["observer"]["feed"]["non_finite_commands"], 1);
    assert_eq!(s["observer"]["agrees"], true);
    let recs = read_samples(&out.join("samples.csv")).unwrap();
    assert_eq!(recs[3].u, 0.5, "the safe command replaced the NaN");
    assert!(recs
        .iter()
        .filter(|r| r.k != 3)
        .all(|r| r.u == tauguard::control::bfa(r.x, 0.01)));
    records_whole(&out);
}

#[test]
fn an_external_controller_of_another_layout_is_refused_with_exit_6() {
    let _g = process_lock();
    let dir = fresh_dir("ext-layout");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "ext",
        &[("duration = 5.0", "duration = 0.05")],
    );
    let (o, out) = run(&scn, "lockstep", "layout", 2);
    assert_code(&o, 6);
    let s = json(&out.join("summary.json"));
    assert_eq!(
        s["processes"]["first_failure"],
        "plant",
        "{}",
        output_text(&o)
    );
    let log = std::fs::read_to_string(out.join("plant.log")).unwrap();
    assert!(
        log.contains("layout version 99") && log.contains("refusing"),
        "{log}"
    );
    // The two commands before it were applied and recorded.
    assert_eq!(read_samples(&out.join("samples.csv")).unwrap().len(), 2);
    records_whole(&out);
}
