//! One JSON contract: every command that takes `--json` (check, tune, run,
//! sim, sweep, report, diff, verify) prints exactly one JSON document on
//! stdout, its result or an error document (exit code, message, every
//! rejected field with its value and rule), clap's parse errors included.

use std::process::Output;
use std::time::Duration;

use crate::util::*;

const T: Duration = Duration::from_secs(240);

/// Every command of `tauguard` that takes `--json`, as `cli/src/cli.rs`
/// declares them: a test below fails when one is added without its cases.
const JSON_COMMANDS: [&str; 10] = [
    "check", "tune", "run", "sim", "sweep", "report", "diff", "verify", "qualify", "plan",
];

/// Stdout as exactly one JSON document (serde_json refuses anything after
/// the first but whitespace).
fn one_document(out: &Output, what: &str) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{what}: stdout is not exactly one JSON document ({e}):\n{}",
            output_text(out)
        )
    })
}

/// The error document of a command that exited `code`: its exit code, a
/// message, and the list of rejected values.
fn error_document(out: &Output, code: i32, what: &str) -> serde_json::Value {
    assert_code(out, code);
    let v = one_document(out, what);
    let e = &v["error"];
    assert_eq!(e["exit_code"], code, "{what}: {v}");
    assert!(
        e["exit"].as_str().is_some_and(|s| !s.is_empty()),
        "{what}: {v}"
    );
    assert!(
        e["message"].as_str().is_some_and(|s| !s.is_empty()),
        "{what}: {v}"
    );
    assert!(e["invalid"].is_array(), "{what}: {v}");
    v
}

/// The one rejected value an error document names.
fn rejected(v: &serde_json::Value, field: &str) -> serde_json::Value {
    v["error"]["invalid"]
        .as_array()
        .and_then(|a| a.iter().find(|i| i["field"] == field))
        .cloned()
        .unwrap_or_else(|| panic!("no rejected {field} in {v}"))
}

/// The commands `cli.rs` gives a `--json` flag, read from the help of each.
fn commands_with_json() -> Vec<String> {
    let help = run_tauguard(&["--help"], T);
    let text = String::from_utf8_lossy(&help.stdout).into_owned();
    let names: Vec<String> = text
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|n| n != "help")
        .collect();
    assert!(names.len() >= 8, "{text}");
    names
        .into_iter()
        .filter(|n| {
            let h = run_tauguard(&[n, "--help"], T);
            String::from_utf8_lossy(&h.stdout).contains("--json")
        })
        .collect()
}

/// The cases below cover every command that takes `--json`.
#[test]
fn the_contract_covers_every_command_that_takes_json() {
    let mut found = commands_with_json();
    found.sort();
    let mut ours: Vec<String> = JSON_COMMANDS.iter().map(|s| s.to_string()).collect();
    ours.sort();
    assert_eq!(found, ours);
}

/// Each command's success is one document, with what it computed: check
/// (and `check --from`, whose judgement is in the same document, no text
/// after it), tune, sim, run, report, diff, sweep, verify.
#[test]
fn every_json_command_prints_one_document_when_it_succeeds() {
    let _g = process_lock();
    let dir = fresh_dir("json-ok");
    let v = one_document(&run_tauguard(&["check", "samg1", "--json"], T), "check");
    assert_eq!(v["steps_per_sample"], 138);
    assert!(v.get("from").is_none());
    let v = one_document(
        &run_tauguard(
            &[
                "tune", "--eps", "0.01", "--c1", "5", "--g2", "1.5", "--json",
            ],
            T,
        ),
        "tune",
    );
    assert_eq!(v["solved"], "tau");
    let sim = dir.join("sim");
    let out = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.05",
            "--no-plot",
            "--out",
            sim.to_str().unwrap(),
            "--json",
        ],
        T,
    );
    assert_code(&out, 0);
    assert_eq!(one_document(&out, "sim")["verdict"]["kind"], "held");
    // check --from: the run's judgement in the document, and nothing else.
    let out = run_tauguard(
        &["check", "samg1", "--from", sim.to_str().unwrap(), "--json"],
        T,
    );
    assert_code(&out, 0);
    let v = one_document(&out, "check --from");
    let from = &v["from"];
    assert_eq!(from["held"], true, "{v}");
    assert_eq!(from["judged"]["inside_theorem"], true, "{v}");
    let samples = json(&sim.join("summary.json"))["samples"].as_u64().unwrap();
    assert_eq!(from["measured"]["commands"], samples, "{v}");
    assert_eq!(from["measured"]["timing_box"]["delay_max"], 0, "{v}");
    let run = dir.join("run");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--no-plot",
            "--quiet",
            "--out",
            run.to_str().unwrap(),
            "--json",
        ],
        T,
    );
    assert_code(&out, 0);
    assert_eq!(one_document(&out, "run")["mode"], "lockstep");
    let out = run_tauguard(&["report", run.to_str().unwrap(), "--json"], T);
    assert_code(&out, 0);
    assert_eq!(one_document(&out, "report")["samples"], samples);
    let out = run_tauguard(
        &[
            "diff",
            sim.to_str().unwrap(),
            run.to_str().unwrap(),
            "--json",
        ],
        T,
    );
    assert_code(&out, 0);
    assert_eq!(one_document(&out, "diff")["regressed"], false);
    let out = run_tauguard(
        &[
            "sweep",
            "samg1",
            "--duration",
            "0.02",
            "--step",
            "2",
            "--max",
            "4",
            "--resolution",
            "1",
            "--json",
        ],
        T,
    );
    assert_code(&out, 0);
    assert_eq!(one_document(&out, "sweep")["axis"], "stretch");
    let out = run_tauguard(&["verify", "samg1", "--json"], T);
    assert_code(&out, 0);
    assert_eq!(one_document(&out, "verify")["verified"], true);
}

/// A scenario field that breaks its rule, under each command that reads a
/// scenario: one error document, exit 2, naming the field, its value and
/// its rule (scenario/error.rs carries them).
#[test]
fn a_bad_scenario_field_is_one_error_document_naming_field_value_and_rule() {
    let _g = process_lock();
    let dir = fresh_dir("json-field");
    let bad = scenario_variant(&dir, "samg1", "bad", &[("tau = 1.38e-4", "tau = -1.0")]);
    let bad = bad.to_str().unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    for args in [
        vec!["check", "samg1", "--set", "controller.tau=-1", "--json"],
        vec![
            "sim",
            "samg1",
            "--set",
            "controller.tau=-1",
            "--out",
            out,
            "--json",
        ],
        vec![
            "run",
            "samg1",
            "--set",
            "controller.tau=-1",
            "--out",
            out,
            "--json",
        ],
        vec!["sweep", "samg1", "--set", "controller.tau=-1", "--json"],
        vec!["verify", bad, "--json"],
        // qualify's success is one document too (tests/qualify.rs).
        vec![
            "qualify",
            "samg1-rt",
            "--set",
            "controller.tau=-1",
            "--out",
            out,
            "--json",
        ],
    ] {
        let what = args.join(" ");
        let v = error_document(&run_tauguard(&args, T), 2, &what);
        assert_eq!(v["error"]["command"], args[0], "{what}: {v}");
        let r = rejected(&v, "controller.tau");
        assert_eq!(r["value"], "-1", "{what}: {v}");
        assert!(r["rule"].as_str().is_some_and(|s| !s.is_empty()), "{v}");
    }
}

/// A flag value refused, by clap before the command runs (it never sees
/// the command's `--json`) or by the command itself: one error document,
/// exit 2, naming the flag, the value and the rule; one case per command.
#[test]
fn a_bad_flag_value_is_one_error_document_naming_flag_value_and_rule() {
    let dir = fresh_dir("json-flag");
    let run = dir.join("none");
    let run = run.to_str().unwrap();
    for (args, flag, value) in [
        // clap's value parsers.
        (
            vec!["check", "samg1", "--duration", "abc", "--json"],
            "--duration",
            "abc",
        ),
        (
            vec!["sim", "samg1", "--json", "--duration", "-1"],
            "--duration",
            "-1",
        ),
        (
            vec!["run", "samg1", "--peer-timeout", "nan", "--json"],
            "--peer-timeout",
            "nan",
        ),
        (
            vec!["sweep", "samg1", "--step", "0", "--json"],
            "--step",
            "0",
        ),
        (
            vec!["diff", run, run, "--threshold=-1", "--json"],
            "--threshold",
            "-1",
        ),
        (vec!["report", run, "--json", "--plot=yes"], "--plot", "yes"),
        (
            vec!["plan", "samg1-rt", "--seconds", "abc", "--json"],
            "--seconds",
            "abc",
        ),
        // The commands' own checks.
        (
            vec![
                "tune", "--eps", "-0.01", "--c1", "5", "--g2", "1.5", "--json",
            ],
            "--eps",
            "-0.01",
        ),
        (
            vec!["verify", "samg1", "--contract", "1e-4,2e-4", "--json"],
            "--contract",
            "1e-4,2e-4",
        ),
    ] {
        let what = args.join(" ");
        let v = error_document(&run_tauguard(&args, T), 2, &what);
        assert_eq!(v["error"]["command"], args[0], "{what}: {v}");
        let r = rejected(&v, flag);
        assert_eq!(r["value"], value, "{what}: {v}");
        assert!(r["rule"].as_str().is_some_and(|s| !s.is_empty()), "{v}");
    }
    // A command line clap cannot read at all: still one document, exit 2.
    for args in [
        vec!["sim", "samg1", "--json", "--no-such-flag"],
        vec!["tune", "--json"],
        vec!["no-such-command", "--json"],
    ] {
        let what = args.join(" ");
        error_document(&run_tauguard(&args, T), 2, &what);
    }
    // Without --json an error prints nothing on stdout.
    let out = run_tauguard(&["sim", "samg1", "--duration", "abc"], T);
    assert_code(&out, 2);
    assert!(out.stdout.is_empty(), "{}", output_text(&out));
}

/// Failures that are not a field: a missing run folder (report, diff,
/// check --from) and a program a run cannot start; one document each,
/// with the command's exit code and its message.
#[test]
fn a_failure_that_names_no_field_is_one_error_document_with_its_message() {
    let dir = fresh_dir("json-fail");
    let none = dir.join("none");
    let none = none.to_str().unwrap();
    for args in [
        vec!["report", none, "--json"],
        vec!["diff", none, none, "--json"],
        vec!["check", "samg1", "--from", none, "--json"],
        vec![
            "check",
            "samg1",
            "--set",
            "controller.command=/nonexistent/controller",
            "--json",
        ],
    ] {
        let what = args.join(" ");
        let v = error_document(&run_tauguard(&args, T), 2, &what);
        assert_eq!(v["error"]["command"], args[0], "{what}: {v}");
    }
}

/// A run whose controller dies (here `/bin/false`, exit 1: counted as
/// died, exit 3) still prints one document: its report, with the same
/// `error` member an error document has, naming the process that failed.
#[test]
fn a_run_whose_process_fails_prints_its_report_with_the_error_member() {
    let _g = process_lock();
    let dir = fresh_dir("json-run-fails");
    let run = dir.join("run");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--no-plot",
            "--quiet",
            "--controller-command",
            "/bin/false",
            "--out",
            run.to_str().unwrap(),
            "--json",
        ],
        T,
    );
    assert_code(&out, 3);
    let v = one_document(&out, "run with a dying controller");
    assert_eq!(v["complete"], false, "{v}");
    let e = &v["error"];
    assert_eq!(e["exit_code"], 3, "{v}");
    assert_eq!(e["command"], "run", "{v}");
    assert!(
        e["message"]
            .as_str()
            .is_some_and(|m| m.contains("controller")),
        "{v}"
    );
}
