//! The bad-input table: every row is a distinct bad scenario, rejected with
//! an error that names the field, the value and the rule. (A core the
//! machine lacks is not bad input for the file: it is valid everywhere and
//! refused at process start, see `a_core_this_machine_lacks_is_valid_...`.)

use tauguard::scenario::{Scenario, ScenarioError, BUILTIN};

fn samg1() -> String {
    BUILTIN[0].1.to_string()
}

/// (what, the scenario text, strings the error must contain: field, value, rule)
fn table() -> Vec<(&'static str, String, Vec<&'static str>)> {
    let base = samg1();
    let with = |from: &str, to: &str| {
        assert!(base.contains(from), "samg1 has no {from:?}");
        base.replacen(from, to, 1)
    };
    vec![
        (
            "missing field",
            with("eps = 0.01\n", ""),
            vec!["eps", "missing field"],
        ),
        (
            "missing section",
            {
                let i = base.find("[plant]").unwrap();
                let j = base.find("[plant.rt]").unwrap();
                format!("{}{}", &base[..i], &base[j..]).replace("[plant.rt]", "[junk]")
            },
            vec!["junk"],
        ),
        (
            "wrong type: string for a number",
            with("eps = 0.01", "eps = \"fast\""),
            vec!["eps", "\"fast\"", "expected f64"],
        ),
        (
            "wrong type: bool for a number",
            with("duration = 5.0", "duration = true"),
            vec!["duration", "true", "expected f64"],
        ),
        (
            "NaN",
            with("eps = 0.01", "eps = nan"),
            vec!["controller.eps", "NaN", "finite number > 0"],
        ),
        (
            "infinity",
            with("tau = 1.38e-4", "tau = inf"),
            vec!["controller.tau", "inf", "finite number > 0"],
        ),
        (
            "zero eps",
            with("eps = 0.01", "eps = 0.0"),
            vec!["controller.eps", "= 0", "> 0"],
        ),
        (
            "negative eps",
            with("eps = 0.01", "eps = -0.01"),
            vec!["controller.eps", "-0.01", "> 0"],
        ),
        (
            "zero tau",
            with("tau = 1.38e-4", "tau = 0.0"),
            vec!["controller.tau", "= 0", "> 0"],
        ),
        (
            "negative tau",
            with("tau = 1.38e-4", "tau = -1.38e-4"),
            vec!["controller.tau", "-0.000138", "> 0"],
        ),
        (
            "zero h",
            with("h = 1e-6", "h = 0.0"),
            vec!["plant.h", "= 0", "> 0"],
        ),
        (
            "negative h",
            with("h = 1e-6", "h = -1e-6"),
            vec!["plant.h", "-0.000001", "> 0"],
        ),
        (
            "tau not a multiple of h",
            with("tau = 1.38e-4", "tau = 1.385e-4"),
            vec!["controller.tau", "0.0001385", "whole number of plant steps"],
        ),
        (
            "g1 > g2",
            with("g1 = 1.0, g2 = 1.5", "g1 = 2.0, g2 = 1.5"),
            vec!["plant.gain.g1", "2", "<= plant.gain.g2", "Assumption 3"],
        ),
        (
            "dbar >= c1",
            with("dbar = 4.4", "dbar = 5.0"),
            vec!["dbar", "5", "dbar < c1", "Assumption 3"],
        ),
        (
            "c1 = 0",
            with("c1 = 5.0", "c1 = 0.0"),
            vec!["controller.c1", "= 0", "> 0", "Assumption 3"],
        ),
        (
            "negative c1",
            with("c1 = 5.0", "c1 = -5.0"),
            vec!["controller.c1", "-5", "> 0"],
        ),
        (
            "x0 outside the barrier for BFA",
            with("x0 = 0.005", "x0 = 0.02"),
            vec!["plant.x0", "0.02", "|x0| < eps", "Assumption 4"],
        ),
        (
            "NaN x0",
            with("x0 = 0.005", "x0 = nan"),
            vec!["plant.x0", "NaN", "finite"],
        ),
        (
            "unknown law",
            with("law = \"bfa\"", "law = \"pid\""),
            vec!["law", "pid", "bfa", "bfsat", "linear"],
        ),
        (
            "unknown disturbance",
            with("kind = \"paper\"", "kind = \"gust\""),
            vec!["gust", "paper", "worst"],
        ),
        (
            "priority out of range",
            with("fifo_priority = 80", "fifo_priority = 0"),
            vec!["controller.rt.fifo_priority", "0", "1..=99"],
        ),
        (
            "priority beyond u8",
            with("fifo_priority = 80", "fifo_priority = 300"),
            vec!["fifo_priority", "300", "u8"],
        ),
        (
            "zero duration",
            with("duration = 5.0", "duration = 0.0"),
            vec!["duration", "0", "> 0"],
        ),
        (
            "unknown field (typo)",
            with("x0 = 0.005", "x0 = 0.005\nxo = 1.0"),
            vec!["xo", "unknown field"],
        ),
        (
            "linear law without c1",
            with("law = \"bfa\"", "law = \"linear\"").replace("c1 = 5.0\n", ""),
            vec!["controller.c1", "missing", "required"],
        ),
        (
            "safe command beyond c1",
            with("x0 = 0.005", "x0 = 0.005\nsafe_command = 7.0"),
            vec!["plant.safe_command", "7", "<= c1"],
        ),
        (
            "zero timer slack",
            with("timer_slack_ns = 1\n", "timer_slack_ns = 0\n"),
            vec!["controller.rt.timer_slack_ns", "0", "1..=1e9"],
        ),
        (
            "hybrid margin longer than tau",
            with("law = \"bfa\"", "law = \"bfa\"\nhybrid_margin_us = 500.0"),
            vec!["controller.hybrid_margin_us", "500", "shorter than tau"],
        ),
        (
            "declared dbar below the disturbance",
            format!("{base}\n[bounds]\ndbar = 1.0\n"),
            vec!["bounds.dbar", "1", "supremum 4.4"],
        ),
        (
            "name with a path in it",
            with("name = \"samg1\"", "name = \"../x\""),
            vec!["name", "../x", "ASCII letters"],
        ),
    ]
}

#[test]
fn every_bad_input_is_rejected_naming_field_value_and_rule() {
    let rows = table();
    assert!(rows.len() >= 20);
    let mut seen = std::collections::BTreeSet::new();
    for (what, text, must) in rows {
        assert!(seen.insert(text.clone()), "{what}: duplicate row");
        let err = match Scenario::parse(&text, "bad.toml") {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => e.to_string(),
        };
        for m in must {
            assert!(err.contains(m), "{what}: error lacks {m:?}:\n{err}");
        }
    }
}

#[test]
fn an_unreadable_file_is_named() {
    for path in ["/nonexistent/tauguard.toml", "/"] {
        let e = Scenario::load(std::path::Path::new(path)).unwrap_err();
        assert!(matches!(e, ScenarioError::Read { .. }), "{e}");
        let m = e.to_string();
        assert!(m.contains(path) && m.contains("cannot read"), "{m}");
    }
}

#[test]
fn every_broken_rule_is_reported_at_once() {
    let text = samg1()
        .replacen("eps = 0.01", "eps = -1.0", 1)
        .replacen("h = 1e-6", "h = 0.0", 1);
    match Scenario::parse(&text, "t") {
        Err(ScenarioError::Invalid { errors, .. }) => {
            let fields: Vec<&str> = errors.iter().map(|e| e.field.as_str()).collect();
            assert!(
                fields.contains(&"controller.eps") && fields.contains(&"plant.h"),
                "{fields:?}"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_core_this_machine_lacks_is_valid_on_every_machine() {
    // Far beyond any machine: validation never reads the machine, so the
    // file is valid here as on a machine that has the core.
    let text = samg1().replacen("core = 1\n", "core = 100000\n", 1);
    let s = Scenario::parse(&text, "t").expect("valid whatever the machine");
    assert_eq!(s.controller_core, Some(100000));
    let m = tauguard::scenario::machine::check(&s);
    assert!(!m.ok(), "no machine here has core 100000: {m:?}");
    assert!(
        m.refused[0]
            .to_string()
            .starts_with("controller.core = 100000: must be a core this machine has (available: "),
        "{}",
        m.refused[0]
    );
}
