//! What users expect of a run (issue 15), through the real binary: the
//! live view on a terminal, interval .hlog files an independent reader
//! agrees with, provenance, --set and --duration, --out that never mixes
//! runs, --json, --check, diff, a partial folder on SIGINT, plots that read
//! at a glance, and the README's verdicts and exit codes.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use nix::sys::signal::Signal;

use crate::util::*;

const T: Duration = Duration::from_secs(120);

fn stdout_json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}):\n{}", output_text(out)))
}

/// `tauguard ARGS` under a pseudo-terminal (`script`), all it printed.
fn on_a_terminal(args: &[&str]) -> (i32, String) {
    let cmd = std::iter::once(tauguard().display().to_string())
        .chain(args.iter().map(|a| a.to_string()))
        .collect::<Vec<_>>()
        .join(" ");
    let out = run_script(&cmd);
    (out.0, out.1)
}

fn run_script(cmd: &str) -> (i32, String) {
    let mut child = Command::new("script")
        .args(["-qfec", cmd, "/dev/null"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .stdin(std::process::Stdio::null())
        .spawn()
        .expect("script(1) runs a command under a pseudo-terminal");
    let mut so = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = std::io::Read::read_to_end(&mut so, &mut v);
        v
    });
    let st = wait_with_watchdog(&mut child, T, cmd);
    let text = String::from_utf8_lossy(&reader.join().unwrap()).into_owned();
    (st.code().unwrap_or(-1), text)
}

/// Why: the live view showed `max|x| 4.9e0` against eps = 0.01 with no
/// alarm; a set left must be seen as it happens, and the last frame must
/// stay on the terminal with the verdict after it.
#[test]
fn the_live_view_raises_an_alarm_when_a_set_is_left_and_ends_with_the_verdict() {
    let _g = process_lock();
    let dir = fresh_dir("ux-alarm");
    let out = dir.join("a");
    // A law too weak for samg1's disturbance (tests/verdict.rs).
    let (code, text) = on_a_terminal(&[
        "run",
        "samg1",
        "--duration",
        "1",
        "--set",
        "controller.law=linear",
        "--set",
        "controller.k=300",
        "--out",
        out.to_str().unwrap(),
        "--no-plot",
    ]);
    assert_eq!(code, 0, "{text}");
    let last = text
        .split('\r')
        .rfind(|f| f.contains("max|x|"))
        .unwrap_or_else(|| panic!("no live view:\n{text}"));
    assert!(last.contains("!! LEFT"), "no alarm in {last:?}");
    let after = &text[text.rfind("max|x|").unwrap()..];
    assert!(
        after.contains("VIOLATED"),
        "no verdict after the last frame:\n{after}"
    );
}

#[test]
fn run_shows_a_live_view_on_a_terminal_and_not_with_quiet() {
    let _g = process_lock();
    let dir = fresh_dir("ux-live");
    let out = dir.join("a");
    let (code, text) = on_a_terminal(&[
        "run",
        "samg1",
        "--duration",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--no-plot",
    ]);
    assert_eq!(code, 0, "{text}");
    // Redrawn in place: several frames, each with every count.
    let frames: Vec<&str> = text
        .split('\r')
        .filter(|f| f.contains("samples "))
        .collect();
    assert!(frames.len() >= 2, "no live view:\n{text}");
    let last = frames.iter().rev().find(|f| f.contains("max|x|")).unwrap();
    for want in [
        "samg1 lockstep",
        " s  t ",
        "holds>=tau* 0",
        // Arrival actuation: "delayed" (any input delay), the summary's
        // word; "late" is for deadline actuation (after the deadline).
        "delayed 0",
        "watchdog 0",
        "max|x| ",
    ] {
        assert!(last.contains(want), "{want:?} not in {last:?}");
    }
    // The largest |x| so far: from x0 = 0.005 up to (at most) the run's own.
    // No alarm: every set kept, no watchdog.
    assert!(!last.contains("!!"), "{last:?}");
    let shown: f64 = last
        .split("max|x| ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    let max = json(&out.join("summary.json"))["max_abs_x"]
        .as_f64()
        .unwrap();
    assert!(shown >= 0.005 && shown <= max, "{shown} vs the run's {max}");
    let n: u64 = last
        .split("samples ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!(n > 0, "{last}");
    let out = dir.join("b");
    let (code, text) = on_a_terminal(&[
        "run",
        "samg1",
        "--duration",
        "0.5",
        "--out",
        out.to_str().unwrap(),
        "--no-plot",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(!text.contains("holds>=tau*"), "--quiet showed it:\n{text}");
    // soak shows it too.
    let out = dir.join("soak");
    let (code, text) = on_a_terminal(&[
        "soak",
        "samg1",
        "--duration",
        "1.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{text}");
    assert!(
        text.split('\r')
            .any(|f| f.contains("soak samg1") && f.contains("samples ")),
        "no live view of the soak:\n{text}"
    );
    // Not a terminal: nothing of it either.
    let r = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.3",
            "--out",
            dir.join("c").to_str().unwrap(),
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    assert!(!output_text(&r).contains("holds>=tau*"));
}

const READ_INTERVALS: &str = r#"
import json, sys
from hdrh.histogram import HdrHistogram
from hdrh.log import HistogramLogReader
reader = HistogramLogReader(sys.argv[1], HdrHistogram(1, 2**40, 3))
out = []
while True:
    h = reader.get_next_interval_histogram()
    if h is None:
        break
    out.append({"tag": h.get_tag(), "count": h.get_total_count(), "max": h.get_max_value(),
                "p50": h.get_value_at_percentile(50), "p99": h.get_value_at_percentile(99)})
# The whole run per tag: the intervals added up, with its recorded buckets
# (lowest and highest equivalent value, count) and this reader's own
# percentiles.
whole = {}
reader = HistogramLogReader(sys.argv[1], HdrHistogram(1, 2**40, 3))
while True:
    h = reader.get_next_interval_histogram()
    if h is None:
        break
    whole.setdefault(h.get_tag(), HdrHistogram(1, 2**40, 3)).add(h)
merged = {}
for tag, h in whole.items():
    merged[tag] = {
        "count": h.get_total_count(),
        "p": {str(q): h.get_value_at_percentile(q) for q in (50, 90, 99, 99.9)},
        "buckets": [
            [h.get_lowest_equivalent_value(i.value_iterated_to),
             h.get_highest_equivalent_value(i.value_iterated_to),
             i.count_added_in_this_iter_step]
            for i in h.get_recorded_iterator()
        ],
    }
print(json.dumps({"intervals": out, "whole": merged}))
"#;

/// The highest equivalent value of the bucket holding the `rank`-th value.
fn value_at_rank(buckets: &[serde_json::Value], rank: u64) -> u64 {
    let mut seen = 0;
    for b in buckets {
        seen += b[2].as_u64().unwrap();
        if seen >= rank {
            return b[1].as_u64().unwrap();
        }
    }
    panic!("rank {rank} past the {seen} recorded values");
}

#[test]
fn the_hlog_is_an_interval_log_that_hdrhistogram_py_reads_as_report_does() {
    let _g = process_lock();
    let python = python_hdrhistogram();
    let dir = fresh_dir("ux-intervals");
    let run = dir.join("run");
    let r = run_tauguard(
        &[
            "run",
            "samg1",
            "--mode",
            "realtime",
            "--duration",
            "2.5",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    let hlog = run.join("plant.hlog");
    let out = Command::new(&python)
        .args(["-c", READ_INTERVALS, hlog.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", output_text(&out));
    let all: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let py: Vec<serde_json::Value> = all["intervals"].as_array().unwrap().clone();
    let holds: Vec<&serde_json::Value> = py.iter().filter(|i| i["tag"] == "hold_ns").collect();
    // One interval per second of a 2.5 s run.
    assert_eq!(holds.len(), 3, "{py:?}");
    // The file's own lines: start, length 1 s, Interval_Max in ms.
    let text = std::fs::read_to_string(&hlog).unwrap();
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("Tag=hold_ns,"))
        .collect();
    assert_eq!(lines.len(), 3);
    for (i, (l, h)) in lines.iter().zip(&holds).enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        let start: f64 = f[1].parse().unwrap();
        let len: f64 = f[2].parse().unwrap();
        let max_ms: f64 = f[3].parse().unwrap();
        assert!((start - i as f64).abs() < 1e-6, "{l}");
        assert!((len - 1.0).abs() < 1e-6, "{l}");
        let max_ns = h["max"].as_f64().unwrap();
        // Written with 3 decimals: within half a microsecond.
        assert!(
            (max_ms - max_ns / 1e6).abs() <= 0.0005 + 1e-9,
            "{l} vs max {max_ns} ns"
        );
    }
    // Their sum is what report reads (summary.json's tables).
    let rep = run_tauguard(&["report", run.to_str().unwrap(), "--json"], T);
    assert_code(&rep, 0);
    let s = stdout_json(&rep);
    let count: u64 = holds.iter().map(|h| h["count"].as_u64().unwrap()).sum();
    assert_eq!(count, s["timing"]["hold_ns"]["count"].as_u64().unwrap());
    let max = holds
        .iter()
        .map(|h| h["max"].as_u64().unwrap())
        .max()
        .unwrap();
    // In whole plant steps (1000 ns), the same maximum.
    let steps = |ns: u64| (ns as f64 / 1000.0).round() as u64;
    assert_eq!(
        steps(max),
        steps(s["timing"]["hold_ns"]["max"].as_u64().unwrap())
    );
    // The percentiles of the intervals added up (decoded by hdrhistogram.py)
    // are report's. report's convention is the value of rank ceil(q n);
    // hdrhistogram.py rounds the rank (floor(q n + 0.5)): both are checked
    // against the independently decoded buckets, so the two agree exactly
    // where the ranks fall in one bucket.
    for tag in ["hold_ns", "age_ns", "delay_ns", "period_ns"] {
        let w = &all["whole"][tag];
        let ours = &s["timing"][tag];
        let n = w["count"].as_u64().unwrap();
        assert_eq!(n, ours["count"].as_u64().unwrap(), "{tag}");
        let buckets = w["buckets"].as_array().unwrap();
        for (q, key) in [(50.0, "p50"), (90.0, "p90"), (99.0, "p99"), (99.9, "p999")] {
            let exact = q / 100.0 * n as f64;
            let ceil_rank = (exact.ceil() as u64).max(1);
            let round_rank = ((exact + 0.5).floor() as u64).max(1);
            let report_p = ours[key].as_u64().unwrap();
            assert_eq!(
                report_p,
                value_at_rank(buckets, ceil_rank),
                "{tag} {key}: report vs the decoded buckets"
            );
            let qkey = if q == 99.9 {
                "99.9".to_string()
            } else {
                format!("{}", q as u64)
            };
            assert_eq!(
                w["p"][qkey.as_str()].as_u64().unwrap(),
                value_at_rank(buckets, round_rank),
                "{tag} {key}: hdrhistogram.py's own percentile"
            );
            if value_at_rank(buckets, ceil_rank) == value_at_rank(buckets, round_rank) {
                assert_eq!(
                    report_p,
                    w["p"][qkey.as_str()].as_u64().unwrap(),
                    "{tag} {key}"
                );
            }
        }
    }
    // report prints whole steps, and states its percentile convention.
    let rep = run_tauguard(&["report", run.to_str().unwrap()], T);
    let t = output_text(&rep);
    let row = t
        .lines()
        .find(|l| l.contains("plant hold interval"))
        .unwrap();
    for v in row.split_whitespace().skip(4) {
        let us: f64 = v.trim_start_matches('~').parse().unwrap();
        if !v.starts_with('~') {
            assert!(
                (us * 1e3 - (us * 1e3).round()).abs() < 1e-6 && (us * 1e3).round() % 1000.0 == 0.0,
                "{v} in {row}"
            );
        }
    }
    assert!(
        t.contains("(pN: the smallest recorded value that at least N% of the values do not exceed"),
        "{t}"
    );
}

#[test]
fn summary_json_has_the_provenance() {
    let _g = process_lock();
    let dir = fresh_dir("ux-provenance");
    let run = dir.join("run");
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--set",
            "controller.tau=1e-4",
            "--duration",
            "0.05",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    let p = &json(&run.join("summary.json"))["provenance"];
    assert_eq!(p["schema"], 3, "{p}");
    assert_eq!(p["tool_version"], env!("CARGO_PKG_VERSION"));
    let head = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(root())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let commit = p["git_commit"].as_str().unwrap();
    match head {
        Some(h) => assert!(commit == h || commit.len() == 40, "{commit} vs HEAD {h}"),
        None => assert_eq!(commit, "unknown"),
    }
    for k in ["host", "kernel", "cpu_model", "preemption"] {
        assert!(!p[k].as_str().unwrap().is_empty(), "{k}: {p}");
    }
    let started = p["started_utc"].as_str().unwrap();
    assert!(
        started.len() == 24 && started.ends_with('Z') && started.as_bytes()[10] == b'T',
        "{started}"
    );
    let cl: Vec<&str> = p["command_line"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        cl.contains(&"--set") && cl.contains(&"controller.tau=1e-4"),
        "{cl:?}"
    );
    assert_eq!(p["scenario"]["controller"]["tau"], 1e-4);
    assert_eq!(p["scenario"]["duration"], 0.05);
}

#[test]
fn set_and_duration_override_the_scenario_and_are_validated_like_the_file() {
    let _g = process_lock();
    let dir = fresh_dir("ux-set");
    let run = dir.join("run");
    let r = run_tauguard(
        &[
            "run",
            "samg1",
            "--set",
            "controller.tau=1e-4",
            "--set",
            "bounds.dbar=4.5",
            "--duration",
            "0.1",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    let scn = tauguard::Scenario::load(&run.join("scenario.toml")).unwrap();
    assert_eq!((scn.tau, scn.bounds.dbar, scn.duration), (1e-4, 4.5, 0.1));
    let s = json(&run.join("summary.json"));
    assert_eq!(s["plant_steps"], 100_000);
    for (set, want) in [
        (
            "controller.tau=1.385e-4",
            "controller.tau = 0.0001385: must be a whole number of plant steps",
        ),
        (
            "controller.eps=-1",
            "controller.eps = -1: must be a finite number > 0",
        ),
        ("controller.taux=1", "taux"),
        ("plant.x0=hello", "x0"),
        ("controller.tau.x=1", "not a table"),
    ] {
        let r = run_tauguard(
            &[
                "sim",
                "samg1",
                "--set",
                set,
                "--out",
                dir.join("no").to_str().unwrap(),
            ],
            T,
        );
        assert_code(&r, 2);
        let t = output_text(&r);
        assert!(
            t.contains(want) && t.contains(&format!("--set {set}")),
            "{set}: {t}"
        );
    }
    let r = run_tauguard(
        &[
            "sweep",
            "samg1",
            "--duration",
            "0.01",
            "--max",
            "0.2",
            "--json",
        ],
        T,
    );
    assert_code(&r, 0);
    assert_eq!(stdout_json(&r)["axis"], "stretch");
}

#[test]
fn json_on_check_tune_sim_run_report_sweep() {
    let _g = process_lock();
    let dir = fresh_dir("ux-json");
    let r = run_tauguard(&["check", "samg1", "--json"], T);
    assert_code(&r, 0);
    let v = stdout_json(&r);
    assert_eq!(v["steps_per_sample"], 138);
    assert_eq!(v["x0_division"], 4);
    assert!((v["tau_star"].as_f64().unwrap() - 1.384083e-4).abs() < 1e-9);
    let r = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--c1", "5", "--g2", "1.5", "--json",
        ],
        T,
    );
    assert_code(&r, 0);
    let v = stdout_json(&r);
    assert_eq!(v["solved"], "tau");
    assert!((v["tau_max"].as_f64().unwrap() - 1.384083e-4).abs() < 1e-9);
    let sim = dir.join("sim");
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.05",
            "--out",
            sim.to_str().unwrap(),
            "--json",
        ],
        T,
    );
    assert_code(&r, 0);
    let v = stdout_json(&r);
    assert_eq!(v["verdict"]["kind"], "held");
    assert_eq!(v["run_dir"], sim.display().to_string());
    let run = dir.join("run");
    let r = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--out",
            run.to_str().unwrap(),
            "--json",
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    let v = stdout_json(&r);
    assert_eq!(v["mode"], "lockstep");
    assert_eq!(v["samples"], json(&run.join("summary.json"))["samples"]);
    let r = run_tauguard(&["report", run.to_str().unwrap(), "--json"], T);
    assert_code(&r, 0);
    assert_eq!(stdout_json(&r)["samples"], v["samples"]);
}

#[test]
fn check_passes_held_and_held_verified_only() {
    let _g = process_lock();
    let dir = fresh_dir("ux-check");
    let mut kinds = Vec::new();
    for (name, extra) in [
        ("samg1", vec![]),
        ("samg1-rt", vec![]),
        (
            "samg1",
            vec![
                "--set",
                "plant.actuation={ at = \"deadline\", offset = 1e-4 }",
            ],
        ),
        ("pert", vec![]),
    ] {
        let out = dir.join(format!("{name}-{}", kinds.len()));
        let mut args = vec![
            "sim",
            name,
            "--duration",
            "0.5",
            "--no-plot",
            "--check",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let r = run_tauguard(&args, T);
        let s = json(&out.join("summary.json"));
        let kind = s["verdict"]["kind"].as_str().unwrap().to_string();
        let passes = kind == "held" || kind == "held_verified";
        assert_eq!(
            r.status.code(),
            Some(if passes { 0 } else { 1 }),
            "{name} {kind}: {}",
            output_text(&r)
        );
        kinds.push(kind);
    }
    assert!(kinds.contains(&"held_verified".to_string()), "{kinds:?}");
    assert!(
        kinds.iter().any(|k| k != "held" && k != "held_verified"),
        "{kinds:?}"
    );
}

#[test]
fn diff_puts_two_runs_side_by_side_and_gates_a_regression() {
    let _g = process_lock();
    let dir = fresh_dir("ux-diff");
    let a = dir.join("a");
    let b = dir.join("b");
    assert_code(
        &run_tauguard(
            &[
                "sim",
                "samg1",
                "--duration",
                "0.5",
                "--no-plot",
                "--out",
                a.to_str().unwrap(),
            ],
            T,
        ),
        0,
    );
    assert_code(
        &run_tauguard(
            &["sim", "pert", "--no-plot", "--out", b.to_str().unwrap()],
            T,
        ),
        0,
    );
    let r = run_tauguard(&["diff", a.to_str().unwrap(), a.to_str().unwrap()], T);
    assert_code(&r, 0);
    assert!(
        output_text(&r).contains("no regression (threshold 10.0%)"),
        "{}",
        output_text(&r)
    );
    let r = run_tauguard(&["diff", a.to_str().unwrap(), b.to_str().unwrap()], T);
    assert_code(&r, 1);
    let t = output_text(&r);
    assert!(
        t.contains("REGRESSED") && t.contains("max |x|") && t.contains("B/A"),
        "{t}"
    );
    let r = run_tauguard(
        &["diff", a.to_str().unwrap(), b.to_str().unwrap(), "--json"],
        T,
    );
    assert_code(&r, 1);
    let v = stdout_json(&r);
    assert_eq!(v["regressed"], true);
    assert_eq!(v["passes_a"], true);
    assert_eq!(v["passes_b"], false);
    let row = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "max |x|")
        .unwrap();
    assert_eq!(row["regressed"], true);
    // The other way round B improves: nothing to gate.
    let r = run_tauguard(&["diff", b.to_str().unwrap(), a.to_str().unwrap()], T);
    assert_code(&r, 0);
}

#[test]
fn sigint_on_sim_writes_its_partial_run_folder() {
    let _g = process_lock();
    let dir = fresh_dir("ux-sim-int");
    let run = dir.join("run");
    // An hour: the engine simulates 600 s of samg1 in about a second here,
    // so a shorter run could end before the signal (and a day is sized
    // whole at its start: 30 GB).
    let mut child = spawn_tauguard(&[
        "sim",
        "samg1",
        "--duration",
        "3600",
        "--no-plot",
        "--out",
        run.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_millis(1500));
    signal(child.id() as u64, Signal::SIGINT);
    let st = wait_with_watchdog(&mut child, Duration::from_secs(60), "sim after SIGINT");
    assert_eq!(st.code(), Some(130), "{}", stderr_text(&mut child));
    let s = json(&run.join("summary.json"));
    assert_eq!(s["interrupted"], true);
    let n = read_samples(&run.join("samples.csv")).unwrap().len() as u64;
    assert!(
        n > 0 && n == s["samples"].as_u64().unwrap(),
        "{n} vs {}",
        s["samples"]
    );
}

fn texts(svg: &str) -> Vec<(f64, String)> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let x: f64 = t.split("x=\"").nth(1)?.split('"').next()?.parse().ok()?;
            let body = t.split('>').nth(1)?.split('<').next()?.trim().to_string();
            Some((x, body))
        })
        .collect()
}

#[test]
fn plots_read_at_a_glance() {
    let _g = process_lock();
    let dir = fresh_dir("ux-plots");
    let run = dir.join("run");
    // Stretched periods: holds above tau*, and a state that leaves Div 4.
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "1",
            "--out",
            run.to_str().unwrap(),
            "--set",
            "faults.seed=3",
            "--set",
            "faults.stretch={ every = 20, by = 3.0 }",
        ],
        T,
    );
    assert_code(&r, 0);
    let s = json(&run.join("summary.json"));
    let x = std::fs::read_to_string(run.join("x.svg")).unwrap();
    let t = texts(&x);
    assert!(
        t.iter().any(|(_, s)| s.starts_with("samg1 (sim): x(t)")),
        "title: {t:?}"
    );
    assert!(t.iter().any(|(_, s)| s == "t [s]"), "units");
    // The legend is right of the data (the plot area ends at 1200 - 260).
    for label in [
        "barrier +-eps",
        "x(t) min/max",
        "Div 4 (final set)",
        "hold above tau* (open)",
    ] {
        let (lx, _) = t
            .iter()
            .find(|(_, s)| s == label)
            .unwrap_or_else(|| panic!("no {label}: {t:?}"));
        assert!(*lx > 940.0, "{label} at x = {lx}: inside the data");
    }
    if s["excursions"]["final_set"].as_u64().unwrap_or(0) > 0 {
        assert!(
            t.iter()
                .any(|(_, s)| s.starts_with("first exit: Div 4, t = ")),
            "{t:?}"
        );
    }
    for (_, label) in &t {
        assert!(
            !label.contains("e-17") && !label.contains("e-16"),
            "tick {label:?}"
        );
    }
    let u = std::fs::read_to_string(run.join("u.svg")).unwrap();
    assert!(texts(&u).iter().any(|(_, s)| s == "u [command]"));
}

/// The plots of a realtime run whose watchdog engaged (its controller was
/// killed; abuse::failed_run_folders_stay_readable draws them): every title
/// names the scenario, the mode and the run id; u(t) shades the watchdog's
/// safe command; the hold and age zooms have one bin per plant step with tau
/// and tau* as two lines and count what lies off the axis; the latency
/// percentiles have the tau* line.
pub fn assert_realtime_plots_read_at_a_glance(run: &Path) {
    let s = json(&run.join("summary.json"));
    assert!(
        s["watchdog"]["engaged"].as_u64().unwrap() > 0,
        "{}",
        s["watchdog"]
    );
    let head = format!("samg1 (realtime, run {}): ", s["run_id"].as_str().unwrap());
    let read = |f: &str| {
        let svg = std::fs::read_to_string(run.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        texts(&svg)
    };
    for f in [
        "x.svg",
        "u.svg",
        "hold-histogram.svg",
        "hold-histogram-zoom.svg",
        "age-histogram-zoom.svg",
        "latency-percentiles.svg",
    ] {
        let t = read(f);
        assert!(
            t.iter().any(|(_, l)| l.starts_with(&head)),
            "{f}: no {head:?} in {t:?}"
        );
    }
    let u = read("u.svg");
    assert!(u.iter().any(|(_, l)| l == "watchdog: safe u = 0"), "{u:?}");
    for f in ["hold-histogram-zoom.svg", "age-histogram-zoom.svg"] {
        let t = read(f);
        assert!(
            t.iter().any(|(_, l)| l.ends_with("one bin per plant step")),
            "{f}: {t:?}"
        );
        for m in ["tau = 138.00 us", "tau* = 138.41 us"] {
            assert!(t.iter().any(|(_, l)| l == m), "{f}: no {m:?} in {t:?}");
        }
        // The axis is tau +- 6 steps: ticks on whole microseconds (steps).
        let ticks: Vec<f64> = t
            .iter()
            .filter_map(|(_, l)| l.parse::<f64>().ok())
            .filter(|v| (130.0..=146.0).contains(v))
            .collect();
        assert!(ticks.len() >= 3, "{f}: {t:?}");
        assert!(ticks.iter().all(|v| v.fract() == 0.0), "{f}: {ticks:?}");
    }
    // The hold zoom ends at 144.5 us: a longer hold is counted off scale.
    if s["timing"]["hold_ns"]["max"].as_u64().unwrap() > 145_000 {
        let t = read("hold-histogram-zoom.svg");
        assert!(
            t.iter()
                .any(|(_, l)| l.ends_with("above the axis (off scale)")),
            "{t:?}"
        );
    }
    let t = read("latency-percentiles.svg");
    assert!(t.iter().any(|(_, l)| l == "tau* = 138.41 us"), "{t:?}");
}

#[test]
fn the_readme_lists_every_verdict_and_exit_code() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    for k in tauguard::report::VerdictKind::ALL {
        assert!(
            readme.contains(&format!("`{}`", k.label())),
            "README lacks {}",
            k.label()
        );
        let passes = if k.passes() { "passes" } else { "fails" };
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", k.label())))
            .unwrap_or_else(|| panic!("README's verdict table lacks `{}`", k.label()));
        assert!(
            row.ends_with(&format!("| {passes} |")),
            "{row}: --check {passes}"
        );
    }
    for code in [0u8, 1, 2, 3, 4, 5, 6, 7, 8, 9, 130] {
        assert!(
            readme.contains(&format!("\n| {code} |")),
            "README's exit codes lack {code}"
        );
    }
    let _ = Path::new("");
}
