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
    // The same folder again: --force clears the first run's records.
    strict.push("--force");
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

#[test]
fn check_prints_what_the_theory_says_of_a_valid_scenario() {
    let out = run_tauguard(&["check", "samg1"], Duration::from_secs(30));
    assert_code(&out, 0);
    let t = text(&out);
    let (eps, c1, g2, dbar) = (0.01f64, 5.0f64, 1.5f64, 4.4f64);
    for want in [
        format!(
            "tau* = eps/(g2 c1+1)^2 = {:.6e}",
            eps / ((g2 * c1 + 1.0) * (g2 * c1 + 1.0))
        ),
        format!(
            "Div 3 u Div 4: |x| < {:.6e}   Div 4 (final set): |x| < {:.6e}",
            c1 / (c1 + 1.0) * eps,
            dbar / (1.0 + dbar) * eps
        ),
        "x0 = 0.005 is in Div 4".to_string(),
        "138 plant steps".to_string(),
        "ok: samg1 is a valid scenario".to_string(),
    ] {
        assert!(t.contains(&want), "lacks {want:?}:\n{t}");
    }
    assert!(!t.contains("WARNING"), "{t}");
}

#[test]
fn bfa_from_div_2_is_warned_about_assumption_4() {
    let dir = fresh_dir("cli-div2");
    let scn = scenario_variant(&dir, "samg1", "div2", &[("x0 = 0.005", "x0 = 0.009")]);
    let out = run_tauguard(&["check", scn.to_str().unwrap()], Duration::from_secs(30));
    assert_code(&out, 0);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("WARNING: plant.x0 = 0.009 is in Div 2")
            && err.contains("BFA starts saturated")
            && err.contains("Assumption 4"),
        "{err}"
    );
    assert!(text(&out).contains("x0 = 0.009 is in Div 2"));
    // x0 in Div 3: no warning
    let scn = scenario_variant(&dir, "samg1", "div3", &[("x0 = 0.005", "x0 = 0.0082")]);
    let out = run_tauguard(&["check", scn.to_str().unwrap()], Duration::from_secs(30));
    assert_code(&out, 0);
    assert!(!text(&out).contains("WARNING"), "{}", text(&out));
}

#[test]
fn run_check_turns_a_failed_verdict_into_exit_1() {
    let _g = process_lock();
    let dir = fresh_dir("cli-run-check");
    let run = |scn: &std::path::Path, out: &str, check: bool| {
        let d = dir.join(out);
        let mut args = vec![
            "run",
            scn.to_str().unwrap(),
            "--mode",
            "lockstep",
            "--out",
            d.to_str().unwrap(),
            "--no-plot",
        ];
        if check {
            args.push("--check");
        }
        run_tauguard(&args, Duration::from_secs(60))
    };
    let pert = scenario("pert");
    assert_code(&run(&pert, "pert", false), 0);
    let out = run(&pert, "pert-check", true);
    assert_code(&out, 1);
    assert!(text(&out).contains("LEFT THE BARRIER"), "{}", text(&out));
    let samg1 = scenario_variant(&dir, "samg1", "s", &[("duration = 5.0", "duration = 0.5")]);
    assert_code(&run(&samg1, "samg1-check", true), 0);
}

#[test]
fn tune_gives_c1_from_eps_and_tau() {
    let (eps, tau, g2) = (0.01f64, 1.38e-4f64, 1.5f64);
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--tau", "1.38e-4", "--g2", "1.5", "--dbar", "4.4",
        ],
        Duration::from_secs(30),
    );
    assert_code(&out, 0);
    let t = text(&out);
    // tau < eps/(g2 c1 + 1)^2  <=>  c1 < (sqrt(eps/tau) - 1)/g2
    let c1_max = ((eps / tau).sqrt() - 1.0) / g2;
    assert!(t.contains("solved for c1"), "{t}");
    assert!(t.contains(&format!("c1 < {c1_max:.6}")), "{c1_max}:\n{t}");
    assert!(
        t.contains(&format!("admissible c1 in (4.4, {c1_max:.6})")),
        "{t}"
    );
    // dbar above the supremum: no admissible c1, an infeasible design (exit 1)
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--tau", "1.38e-4", "--g2", "1.5", "--dbar", "6",
        ],
        Duration::from_secs(30),
    );
    assert_code(&out, 1);
    assert!(text(&out).contains("NO admissible c1"), "{}", text(&out));
}
