//! Realtime mode through the real processes for about a second. This
//! machine is a VM that stalls for tens of ms: the tests assert what is
//! counted and recorded, never that stalls did not happen.

use std::collections::BTreeSet;
use std::path::Path;

use crate::util::*;

const KNOBS: [&str; 5] = [
    "core",
    "mlockall",
    "timer_slack",
    "cpu_dma_latency",
    "sched_fifo",
];

/// samg1 (which requests the controller's and the plant's rt knobs) with
/// another tau and duration.
fn rt_scenario(dir: &Path, name: &str, tau: &str, duration: &str) -> std::path::PathBuf {
    scenario_variant(
        dir,
        "samg1",
        name,
        &[
            ("tau = 1.38e-4", &format!("tau = {tau}")),
            ("duration = 5.0", &format!("duration = {duration}")),
        ],
    )
}

fn realtime(dir: &Path, scn: &Path) -> std::process::Output {
    let out = run_mode(scn, "realtime", dir);
    // Without --check a failed verdict still exits 0: anything else failed.
    assert_code(&out, 0);
    out
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// `hdr` is HdrHistogram's value at quantile `q` of the sorted `values`:
/// within its bucket (3 significant digits) of the exact order statistic.
fn agrees_with_hdr(what: &str, hdr: u64, values: &[u64], q: f64) {
    let n = values.len();
    let i = ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
    let (lo, hi) = (values[i.saturating_sub(1)], values[(i + 1).min(n - 1)]);
    assert!(
        lo <= hdr && hdr as f64 <= hi as f64 * 1.001 + 1.0,
        "{what}: histogram {hdr} vs records {} (neighbours {lo}..{hi})",
        values[i]
    );
}

fn hlog(path: &Path, tag: &str) -> tauguard::histo::Percentiles {
    read_hlog(path)
        .unwrap()
        .into_iter()
        .find(|(t, _)| t == tag)
        .unwrap_or_else(|| panic!("{}: no tag {tag}", path.display()))
        .1
        .percentiles()
}

#[test]
fn a_second_of_realtime_is_fully_accounted_for() {
    let _g = process_lock();
    let dir = fresh_dir("rt-counts");
    let scn = rt_scenario(&dir, "rt1s", "1.38e-4", "1.0");
    let run = dir.join("run");
    realtime(&run, &scn);
    let s = json(&run.join("summary.json"));
    assert_eq!(s["complete"], true);
    assert_eq!(s["mode"], "realtime");

    // Controller: one row per sample index 0..K, K = ceil(duration / tau), none missing.
    let k_end = (1.0f64 / 1.38e-4).ceil() as u64;
    let (h, rows) = csv(&run.join("controller.csv"));
    let ks: Vec<u64> = rows
        .iter()
        .map(|r| r[col(&h, "k")].parse().unwrap())
        .collect();
    assert_eq!(
        ks,
        (0..k_end).collect::<Vec<_>>(),
        "every k accounted for, in order"
    );
    let sent: BTreeSet<u64> = rows
        .iter()
        .filter(|r| r[col(&h, "status")] == "sent")
        .map(|r| r[col(&h, "k")].parse().unwrap())
        .collect();
    let missed = rows.len() - sent.len();
    let cm = &s["controller"]["monitor"];
    assert_eq!(cm["sent"].as_u64(), Some(sent.len() as u64));
    assert_eq!(cm["missed"].as_u64(), Some(missed as u64));

    // Plant: every command it saw was sent, and it saw all but the last few
    // (published after its last step).
    let (th, trows) = csv(&run.join("timing.csv"));
    let seen: BTreeSet<u64> = trows
        .iter()
        .map(|r| r[col(&th, "k")].parse().unwrap())
        .collect();
    assert!(
        seen.is_subset(&sent),
        "the plant saw only commands the controller sent"
    );
    let unseen: Vec<_> = sent.difference(&seen).collect();
    assert!(
        unseen.len() <= 3 && unseen.iter().all(|k| **k + 3 >= k_end),
        "commands lost in transit: {unseen:?}"
    );
    let applied = trows
        .iter()
        .filter(|r| r[col(&th, "status")] == "applied")
        .count() as u64;
    let finals = trows
        .iter()
        .filter(|r| r[col(&th, "status")] == "final")
        .count() as u64;
    let superseded = trows
        .iter()
        .filter(|r| r[col(&th, "status")] == "superseded")
        .count() as u64;
    assert_eq!(finals, 1);
    let pm = &s["timing"];
    assert_eq!(pm["superseded"].as_u64(), Some(superseded));

    // samples.csv: one row per applied command, consistent with the summary.
    let (sh, srows) = csv(&run.join("samples.csv"));
    assert_eq!(srows.len() as u64, applied + finals);
    assert_eq!(s["samples"].as_u64(), Some(applied + finals));
    let steps: u64 = srows
        .iter()
        .map(|r| r[col(&sh, "steps")].parse::<u64>().unwrap())
        .sum();
    assert!(steps <= s["plant_steps"].as_u64().unwrap());
    assert_eq!(s["plant_steps"].as_u64(), Some(1_000_000));

    // Histograms: non-empty, and their counts and extremes agree with the CSV records.
    let holds = pm["counts"]["holds"].as_u64().unwrap();
    let tau_star_steps = s["tau_star"].as_f64().unwrap() / 1e-6;
    let final_over = trows
        .iter()
        .filter(|r| r[col(&th, "status")] == "final")
        .filter(|r| r[col(&th, "hold_steps")].parse::<f64>().unwrap() > tau_star_steps)
        .count() as u64;
    assert_eq!(
        holds,
        applied + 1 + final_over,
        "every applied hold, the initial one, and the last one if it broke the premise"
    );
    let hold = hlog(&run.join("plant.hlog"), "hold_ns");
    assert_eq!(hold.count, applied + finals, "every command's hold");
    let max_hold_csv = trows
        .iter()
        .filter(|r| ["applied", "final"].contains(&r[col(&th, "status")].as_str()))
        .map(|r| r[col(&th, "hold_ns")].parse::<u64>().unwrap())
        .max()
        .unwrap();
    assert!(
        hold.max >= max_hold_csv && (hold.max as f64) <= max_hold_csv as f64 * 1.001 + 1000.0,
        "hlog max {} vs csv max {max_hold_csv}",
        hold.max
    );
    assert_eq!(
        hlog(&run.join("plant.hlog"), "delay_ns").count,
        applied + finals
    );
    // The controller's histograms hold exactly its sent rows' values (to
    // HdrHistogram's 3 significant digits).
    let c = Csv::read(&run.join("controller.csv"));
    let sent_rows = c.rows_where("status", "sent");
    let mut periods: Vec<u64> = sent_rows[1..]
        .iter()
        .map(|r| c.get(r, "period_ns"))
        .collect();
    periods.sort_unstable();
    let period = hlog(&run.join("controller.hlog"), "period_ns");
    assert_eq!(period.count, sent.len() as u64 - 1);
    agrees_with_hdr("period p50", period.p50, &periods, 0.5);
    agrees_with_hdr("period max", period.max, &periods, 1.0);
    let mut lat: Vec<u64> = sent_rows
        .iter()
        .map(|r| c.get(r, "wake_latency_ns"))
        .collect();
    lat.sort_unstable();
    let wake = hlog(&run.join("controller.hlog"), "wake_latency_ns");
    assert_eq!(wake.count, sent.len() as u64);
    agrees_with_hdr("wake latency p99", wake.p99, &lat, 0.99);
    agrees_with_hdr("wake latency max", wake.max, &lat, 1.0);
    // k gaps: the applied commands, in effect order, whose k is not the one
    // before + 1 (the missed indices and the superseded commands).
    let t = Csv::read(&run.join("timing.csv"));
    let mut applied_k: Vec<(u64, u64)> = t
        .rows
        .iter()
        .filter(|r| r[t.col("status")] == "applied" || r[t.col("status")] == "final")
        .map(|r| (t.get(r, "effect_step"), t.get(r, "k")))
        .collect();
    applied_k.sort_unstable();
    let gaps = applied_k
        .windows(2)
        .filter(|w| w[1].1 != w[0].1 + 1)
        .count();
    assert_eq!(s["commands"]["k_gaps"].as_u64(), Some(gaps as u64));
    // The trajectory's min/max envelope keeps the largest |x| of every step.
    let traj = read_trajectory(&run.join("trajectory.csv")).unwrap();
    let env = traj
        .iter()
        .map(|p| p.x_min.abs().max(p.x_max.abs()))
        .fold(0.0, f64::max);
    assert_eq!(env, s["max_abs_x"].as_f64().unwrap(), "trajectory envelope");
    // violations.csv holds exactly the holds counted above tau*
    let (_, vrows) = csv(&run.join("violations.csv"));
    assert_eq!(
        vrows.len() as u64,
        pm["counts"]["over_tau_star"].as_u64().unwrap()
    );

    // The certificate reports every knob of both processes; a requested knob
    // either took effect or says why not.
    for who in ["plant", "controller"] {
        let knobs = s[who]["certificate"]["knobs"].as_array().unwrap();
        let names: Vec<&str> = knobs.iter().map(|k| k["knob"].as_str().unwrap()).collect();
        assert_eq!(names, KNOBS, "{who}");
        for k in knobs {
            if k["requested"] != "not requested" && k["took_effect"] != true {
                assert!(
                    !k["detail"].as_str().unwrap().is_empty(),
                    "{who}: refused without a reason: {k}"
                );
            }
        }
    }
    assert_eq!(
        s["controller"]["certificate"]["knobs"][4]["requested"],
        "priority 80"
    );
    assert_eq!(
        s["plant"]["certificate"]["knobs"][4]["requested"],
        "not requested"
    );
    // Recorders lost nothing without saying so.
    for r in s["plant"]["recorders"].as_array().unwrap() {
        assert_eq!(r[1]["dropped"], 0, "{r}");
    }
    assert_realtime_verdict_agrees(&run, &s);

    // `tauguard report` reads the finished run back from its files and plots
    // it, each plot renamed into place.
    let plots = [
        "hold-histogram.svg",
        "period-histogram.svg",
        "latency-percentiles.svg",
        "x.svg",
        "u.svg",
    ];
    // Drawn once first, so that tauguard knows them for its own (it never
    // draws over a file it did not write, tests/run_folder.rs).
    assert_code(
        &run_tauguard(
            &["report", run.to_str().unwrap(), "--plot"],
            std::time::Duration::from_secs(60),
        ),
        0,
    );
    for p in plots {
        std::fs::remove_file(run.join(p)).ok();
    }
    link_before_writing(&run, &plots);
    let out = run_tauguard(
        &["report", run.to_str().unwrap(), "--plot"],
        std::time::Duration::from_secs(60),
    );
    assert_code(&out, 0);
    let text = String::from_utf8_lossy(&out.stdout);
    for line in [
        "controller period",
        "plant hold interval",
        "input delay",
        "VERDICT",
        "rt controller",
    ] {
        assert!(text.contains(line), "report lacks {line:?}:\n{text}");
    }
    for f in [
        "hold-histogram.svg",
        "period-histogram.svg",
        "latency-percentiles.svg",
        "x.svg",
        "u.svg",
    ] {
        let svg = std::fs::read_to_string(run.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(svg.contains("<text"), "{f}");
    }
    assert_renamed_into_place(&run, &plots);
    let hold_svg = std::fs::read_to_string(run.join("hold-histogram.svg")).unwrap();
    assert!(hold_svg.contains("tau* = 138.41 us") && hold_svg.contains("tau = 138.00 us"));
}

#[test]
fn tau_of_seven_tau_star_is_flagged_and_the_excursion_blamed_on_timing() {
    let _g = process_lock();
    let dir = fresh_dir("rt-slow");
    // samg1 with tau = 1 ms = 7.2 tau*
    let scn = rt_scenario(&dir, "rt-1ms", "1e-3", "0.5");
    let run = dir.join("run");
    let out = realtime(&run, &scn);
    assert!(String::from_utf8_lossy(&out.stderr).contains("GUARANTEE IS VOID"));
    let s = json(&run.join("summary.json"));
    let c = &s["timing"]["counts"];
    let (holds, over) = (
        c["holds"].as_u64().unwrap(),
        c["over_tau_star"].as_u64().unwrap(),
    );
    assert!(holds > 100 && over >= 1, "{c}");
    // How many holds a VM stall shortens is the machine's business; what
    // must hold exactly is that the flags agree with the records.
    let (_, vrows) = csv(&run.join("violations.csv"));
    assert_eq!(vrows.len() as u64, over);
    let tau_star_steps = s["tau_star"].as_f64().unwrap() / 1e-6;
    let (th, trows) = csv(&run.join("timing.csv"));
    // Applied holds, and the last one (cut by the end) when it passed tau*.
    let long = trows
        .iter()
        .filter(|r| ["applied", "final"].contains(&r[col(&th, "status")].as_str()))
        .filter(|r| r[col(&th, "hold_steps")].parse::<f64>().unwrap() > tau_star_steps)
        .count();
    let flagged_commands = vrows.iter().filter(|r| !r[0].is_empty()).count();
    assert_eq!(
        flagged_commands, long,
        "every hold above tau* is flagged, and only those"
    );
    let initial = vrows.iter().filter(|r| r[0].is_empty()).count() as u64;
    assert!(initial <= 1, "only the initial hold has no k");
    assert_eq!(long as u64 + initial, over);
    let commands = trows
        .iter()
        .filter(|r| ["applied", "final"].contains(&r[col(&th, "status")].as_str()))
        .count() as u64;
    let hold = hlog(&run.join("plant.hlog"), "hold_ns");
    assert_eq!(hold.count, commands, "every command's hold");
    // The state leaves (the barrier, within the first millisecond), and
    // every excursion is classified as the broken timing assumption.
    assert!(!s["left_barrier"].is_null(), "{}", s["verdict"]);
    let (eh, erows) = csv(&run.join("excursions.csv"));
    assert!(!erows.is_empty());
    for r in &erows {
        assert_eq!(r[col(&eh, "classification")], "assumption_broken", "{r:?}");
    }
    assert!(erows.iter().any(|r| r[col(&eh, "level")] == "barrier"));
    assert_eq!(s["excursion_classes"]["model_error"], 0);
    let v = s["verdict_line"].as_str().unwrap();
    assert!(v.contains("assumption broken"), "{v}");
    assert_realtime_verdict_agrees(&run, &s);
}

#[test]
fn realtime_with_the_state_on_a_blackboard_accounts_for_every_sample_and_command() {
    let _g = process_lock();
    let dir = fresh_dir("rt-board");
    let scn = rt_scenario(&dir, "rt-board", "1.38e-4", "0.5");
    let mut text = std::fs::read_to_string(&scn).unwrap();
    text.push_str("\n[link]\nstate = \"blackboard\"\n");
    std::fs::write(&scn, text).unwrap();
    let run = dir.join("run");
    realtime(&run, &scn);
    let s = json(&run.join("summary.json"));
    assert_eq!(s["complete"], true);
    assert_eq!(s["plant_steps"].as_u64(), Some(500_000));
    // Every tick's row, in order: the controller read a state each tick.
    let k_end = (0.5f64 / 1.38e-4).ceil() as u64;
    let c = Csv::read(&run.join("controller.csv"));
    let ks: Vec<u64> = c.rows.iter().map(|r| c.get(r, "k")).collect();
    assert_eq!(ks, (0..k_end).collect::<Vec<_>>());
    let sent: BTreeSet<u64> = c
        .rows_where("status", "sent")
        .iter()
        .map(|r| c.get(r, "k"))
        .collect();
    // How many ticks found a new state is the machine's speed (1259 of
    // 3624 at load 8); that every tick is a row, sent or missed, is not.
    assert!(!sent.is_empty());
    assert_eq!(
        sent.len() + c.rows_where("status", "missed").len(),
        k_end as usize
    );
    // The plant saw only commands the controller sent, all but the last few.
    let t = Csv::read(&run.join("timing.csv"));
    let seen: BTreeSet<u64> = t.rows.iter().map(|r| t.get(r, "k")).collect();
    assert!(seen.is_subset(&sent));
    let unseen: Vec<_> = sent.difference(&seen).collect();
    assert!(
        unseen.len() <= 3 && unseen.iter().all(|k| **k + 3 >= k_end),
        "commands lost in transit: {unseen:?}"
    );
    // The state the controller sampled is the plant's own, whole: each
    // sample's state step is one the plant stepped through, at or before
    // the command's effect.
    for r in t.rows_where("status", "applied") {
        assert!(t.get::<u64>(r, "state_step") <= t.get::<u64>(r, "effect_step"));
    }
    assert_realtime_verdict_agrees(&run, &s);
}
