//! The CLI's contract: exit codes, error messages that name the field, the
//! tuning tasks.

use std::time::Duration;

use crate::util::*;

fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn check_flag_turns_a_failed_verdict_into_exit_1() {
    let _g = process_lock();
    let dir = fresh_dir("cli-check");
    let d = dir.join("pert");
    let pert = scenario("pert");
    let args = [
        "sim",
        pert.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
        "--no-plot",
    ];
    assert_code(&run_tauguard(&args, Duration::from_secs(60)), 0);
    let mut strict = args.to_vec();
    strict.push("--check");
    let out = run_tauguard(&strict, Duration::from_secs(60));
    assert_code(&out, 1);
    assert!(text(&out).contains("LEFT THE BARRIER"), "{}", text(&out));
    let d = dir.join("samg1");
    let out = run_tauguard(
        &[
            "sim",
            scenario("samg1").to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
            "--no-plot",
            "--check",
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 0);
    for f in [
        "summary.json",
        "samples.csv",
        "trajectory.csv",
        "scenario.toml",
    ] {
        assert!(d.join(f).exists(), "{f}");
    }
}

#[test]
fn sim_draws_its_plots() {
    let _g = process_lock();
    let dir = fresh_dir("cli-plots");
    let out = run_tauguard(
        &[
            "sim",
            scenario("ic-0.201").to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 0);
    for f in ["x.svg", "u.svg"] {
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<text") && svg.contains("<polyline"),
            "{f}"
        );
    }
}

#[test]
fn a_bad_scenario_is_rejected_with_field_value_and_rule() {
    let dir = fresh_dir("cli-bad");
    let scn = scenario_variant(&dir, "samg1", "bad", &[("dbar = 4.4", "dbar = 6.0")]);
    let out = run_tauguard(&["check", scn.to_str().unwrap()], Duration::from_secs(30));
    assert_code(&out, 2);
    let t = text(&out);
    assert!(
        t.contains("6")
            && t.contains("dbar")
            && t.contains("Assumption 3")
            && t.contains("dbar < c1"),
        "{t}"
    );
}

#[test]
fn tune_solves_each_task() {
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--c1", "5", "--g2", "1.5", "--dbar", "4.4",
        ],
        Duration::from_secs(30),
    );
    assert_code(&out, 0);
    let t = text(&out);
    assert!(t.contains("tau < 1.384083e-4"), "{t}");
    assert!(t.contains("admissible c1 in (4.4, 5.000000)"), "{t}");
    let out = run_tauguard(
        &["tune", "--tau", "1.38e-4", "--c1", "5", "--g2", "1.5"],
        Duration::from_secs(30),
    );
    assert!(text(&out).contains("eps > 9.970500e-3"), "{}", text(&out));
    // all three given: a check, exit 1 when tau >= tau*
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--tau", "1e-3", "--c1", "5", "--g2", "1.5",
        ],
        Duration::from_secs(30),
    );
    assert_code(&out, 1);
    assert!(text(&out).contains("GUARANTEE IS VOID"));
    let out = run_tauguard(
        &["tune", "--eps", "0.01", "--g2", "1.5"],
        Duration::from_secs(30),
    );
    assert_code(&out, 2);
}
