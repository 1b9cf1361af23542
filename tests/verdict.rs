//! The verdict blames the party the evidence points to (the timing, the
//! controller, the plant), never says HELD of what it could not read, and
//! `check --from` judges only records that agree with one another: through
//! the real processes (`tauguard sim`, `run --mode lockstep|realtime`, a
//! controller played by the test over the real shared memory).

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

use tauguard::timing::mono_ns;
use tauguard::transport::{msg, ControlCommand, ControllerLink, RunId};

use crate::fake;
use crate::util::*;

/// `tauguard ARGS --out DIR/NAME --no-plot`: its output and `summary.json`.
fn in_folder(dir: &Path, name: &str, args: &[&str]) -> (Output, serde_json::Value, PathBuf) {
    let out = dir.join(name);
    let mut a: Vec<&str> = args.to_vec();
    a.extend(["--out", out.to_str().unwrap(), "--no-plot"]);
    let o = run_tauguard(&a, Duration::from_secs(180));
    let s = json(&out.join("summary.json"));
    (o, s, out)
}

fn line(s: &serde_json::Value) -> &str {
    s["verdict_line"].as_str().unwrap()
}

const WEAK: [&str; 4] = [
    "--set",
    "controller.law=linear",
    "--set",
    "controller.k=300",
];

/// Issue 25: the built-in saturated linear law at k = 300 has |u| = 3 <
/// dbar = 4.4 at |x| = eps; against tauguard's own plant in lockstep (the
/// timing perfect) it said "fix the timing, not the controller".
#[test]
fn a_weak_law_against_tauguards_own_plant_is_the_controllers_failure() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-weak-lockstep");
    let mut args = vec!["run", "samg1", "--mode", "lockstep", "--duration", "0.2"];
    args.extend(WEAK);
    let (o, s, out) = in_folder(&dir, "weak", &args);
    assert_code(&o, 0);
    let l = line(&s);
    assert_eq!(s["verdict"]["kind"], "violated_controller", "{l}");
    assert!(l.starts_with("VIOLATED (controller): "), "{l}");
    assert!(l.contains("law linear"), "the law is named: {l}");
    assert!(l.contains("no guarantee known for this law"), "{l}");
    assert!(
        l.contains("the plant stayed inside its declared bounds"),
        "{l}"
    );
    for blame in ["fix the timing", "the plant breaks"] {
        assert!(!l.contains(blame), "{blame}: {l}");
    }
    // The observer of the wire says the same word, and every excursion is
    // classified the controller's.
    assert_eq!(s["observer"]["verdict"], "violated_controller");
    assert_eq!(s["observer"]["agrees"], true);
    let e = Csv::read(&out.join("excursions.csv"));
    assert!(!e.rows.is_empty());
    assert_eq!(
        e.rows_where("classification", "controller").len(),
        e.rows.len()
    );
    assert_eq!(s["excursion_classes"]["assumption_broken"], 0);
    // `report` prints the same line, `--check` fails it.
    let r = run_tauguard(&["report", out.to_str().unwrap()], Duration::from_secs(60));
    assert_code(&r, 0);
    assert!(output_text(&r).contains(l), "{}", output_text(&r));
    let mut args = vec!["sim", "samg1", "--duration", "0.2", "--check"];
    args.extend(WEAK);
    let (o, s, _) = in_folder(&dir, "weak-sim", &args);
    assert_code(&o, 1);
    assert_eq!(s["verdict"]["kind"], "violated_controller", "{}", line(&s));
}

/// Issue 25: the same law with a gain that keeps the sets (|u| = c1 = 5 >
/// dbar at the bounds) holds.
#[test]
fn a_strong_enough_linear_law_holds_in_lockstep() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-strong-lockstep");
    let (o, s, _) = in_folder(
        &dir,
        "strong",
        &[
            "run",
            "samg1",
            "--mode",
            "lockstep",
            "--duration",
            "0.2",
            "--set",
            "controller.law=linear",
            "--set",
            "controller.k=2000",
        ],
    );
    assert_code(&o, 0);
    let kind = s["verdict"]["kind"].as_str().unwrap();
    assert!(
        kind == "held" || kind == "held_verified",
        "{kind}: {}",
        line(&s)
    );
}

/// Issue 25: the weak law against a plant side whose bounds tauguard cannot
/// see (the example DC motor driver): the law and the plant both remain
/// possible, and the line says so and what would decide.
#[test]
fn a_weak_law_against_a_driver_leaves_the_cause_undecided_and_says_why() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-weak-driver");
    // |u| = k |x| = 0.005 V at |x| = eps, far below dbar = 0.8: no timing
    // keeps Div 4 for every admissible plant; the motor's load (up to
    // |delta| = R/Kt 0.04 = 0.8) pushes the speed error out of it.
    let scn = scenario_variant(
        &dir,
        "dc-motor",
        "weak",
        &[
            ("duration = 2.0", "duration = 1.0"),
            ("law = \"bfa\"", "law = \"linear\"\nk = 0.01"),
            ("load_amplitude = 0.02", "load_amplitude = 0.04"),
        ],
    );
    let (o, s, _) = in_folder(
        &dir,
        "run",
        &["run", scn.to_str().unwrap(), "--mode", "lockstep"],
    );
    assert_code(&o, 0);
    let l = line(&s);
    assert_eq!(s["verdict"]["kind"], "violated_model_error", "{l}");
    assert!(l.contains("cause undecided"), "{l}");
    assert!(l.contains("no guarantee known for this law"), "{l}");
    assert!(l.contains("not tauguard's to see"), "{l}");
    assert!(
        l.contains("against tauguard's simulated plant"),
        "what would decide: {l}"
    );
    assert!(!l.contains("fix the timing"), "{l}");
    assert_eq!(s["verdict"]["plant"], "unseen");
    assert_eq!(s["observer"]["verdict"], "violated_model_error");
}

/// Issue 25: an exit during the first interval [0, D), while the safe
/// command holds before the first command takes effect, is the delay's
/// doing; it was called a model error in a garbled sentence.
#[test]
fn an_exit_before_the_first_command_takes_effect_is_the_delays_doing() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-first-interval");
    let (o, s, _) = in_folder(
        &dir,
        "x0",
        &[
            "sim",
            "samg1-rt",
            "--duration",
            "0.01",
            "--set",
            "plant.x0=0.0081",
        ],
    );
    assert_code(&o, 0);
    let l = line(&s);
    assert_eq!(s["verdict"]["kind"], "violated_assumption_broken", "{l}");
    assert!(
        l.contains("while the safe command held before the first command took effect"),
        "{l}"
    );
    assert!(l.contains("input delay"), "{l}");
    assert!(s["verdict"]["first_exit"]["step"].as_u64().unwrap() < 20);
    assert!(
        !l.contains("the outside") && !l.contains("model error"),
        "{l}"
    );
}

/// Issue 25: `--duration 0.999919` cuts samg1-rt 119 steps after its last
/// applied command's sample (every command 100 + 20 us): the cut interval's
/// `end - sample` is not a period, and the run is HELD (verified) as the
/// whole second is.
#[test]
fn a_run_cut_at_its_end_is_judged_by_its_periods_not_by_the_cut() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-cut");
    for d in ["0.999919", "1.0"] {
        let (o, s, _) = in_folder(&dir, d, &["sim", "samg1-rt", "--duration", d]);
        assert_code(&o, 0);
        assert_eq!(s["verdict"]["kind"], "held_verified", "{d}: {}", line(&s));
        let b = &s["verdict"]["timing_box"];
        assert_eq!(b["period_max"], 100, "{d}: {b}");
        assert_eq!(b["delay_max"], 20, "{d}: {b}");
    }
}

/// Issue 25: `check tau-star-insufficient --from RUN` printed the WARNING,
/// then "theorem ... HELD", exit 0: the theorem counts only where tau* is
/// sufficient. The run itself is the law's claim failing on tauguard's
/// own plant.
#[test]
fn check_from_counts_the_theorem_only_where_tau_star_is_sufficient() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-insufficient");
    let (o, s, out) = in_folder(&dir, "run", &["sim", "tau-star-insufficient"]);
    assert_code(&o, 0);
    let l = line(&s);
    assert_eq!(s["verdict"]["kind"], "violated_controller", "{l}");
    assert!(l.contains("claim tau < tau*"), "{l}");
    let c = run_tauguard(
        &[
            "check",
            "tau-star-insufficient",
            "--from",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    let text = output_text(&c);
    assert_code(&c, 1);
    let theorem = text.lines().find(|l| l.starts_with("theorem")).unwrap();
    assert!(!theorem.ends_with("HELD"), "{theorem}");
    assert!(theorem.contains("does not count"), "{theorem}");
    assert!(text.contains("did NOT hold"), "{text}");
    assert!(
        text.contains(&format!("run verdict   {l}")),
        "check --from says the run's own words: {text}"
    );
}

/// Issue 24 item 5: NaN commands are never applied and are counted, and
/// they are the controller's fault, not "the plant breaks the bounds".
#[test]
fn non_finite_commands_are_the_controllers_fault() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-nan");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "nan",
        &[("duration = 5.0", "duration = 0.2")],
    );
    let r = fake::lockstep_controller("verdict-nan", &scn, true, |k, c| {
        if k >= 3 {
            c.u = f64::NAN;
        }
    });
    assert!(r.status.success(), "{}", r.stderr);
    let p = json(&r.out.join("plant.json"));
    let l = line(&p);
    assert!(p["commands"]["non_finite_commands"].as_u64().unwrap() > 1000);
    assert_eq!(p["verdict"]["kind"], "violated_controller", "{l}");
    assert!(l.contains("commands that were not finite"), "{l}");
    assert!(!l.contains("the plant breaks"), "{l}");
}

/// Issue 24 item 4: a command of 1e300 squared to an inf `rms_u` that was
/// written as `null`: plant.json did not read back, and the launcher judged
/// the run HELD from what it could not read. The statistics now read back,
/// and the run is the controller's failure.
#[test]
fn a_huge_command_is_judged_and_its_report_reads_back() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-huge");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "huge",
        &[("duration = 5.0", "duration = 0.01")],
    );
    for u in [1e300, -1e300] {
        let r = fake::lockstep_controller("verdict-huge", &scn, true, |k, c| {
            if k >= 1 {
                c.u = u;
            }
        });
        assert!(r.status.success(), "{}", r.stderr);
        let text = std::fs::read_to_string(r.out.join("plant.json")).unwrap();
        let back: tauguard::report::RunReport =
            serde_json::from_str(&text).expect("plant.json reads back");
        assert_eq!(back.summary.rms_u, f64::INFINITY);
        let p: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(p["rms_u"], "inf");
        assert_eq!(p["verdict"]["kind"], "violated_controller", "{}", line(&p));
        assert!(line(&p).contains("LEFT THE BARRIER"), "{}", line(&p));
        // `report` reads the folder (no summary.json: from plant.json).
        let o = run_tauguard(
            &["report", r.out.to_str().unwrap()],
            Duration::from_secs(60),
        );
        assert_code(&o, 0);
        assert!(output_text(&o).contains("VIOLATED (controller)"));
        std::fs::remove_dir_all(&r.out).unwrap();
    }
}

/// Issue 24 item 6: a command echoing `state_step = step + 1e12` was
/// accepted; every delay saturated to 0 and the line was garbled. An echo
/// of a step the plant never published is refused and counted.
#[test]
fn an_echo_of_a_step_never_published_is_refused_and_counted() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-future-echo");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "echo",
        &[("duration = 5.0", "duration = 0.1")],
    );
    let future = [40u64, 41, 300, 555];
    let (status, err, out) = realtime_controller_echoing(&scn, |k, c| {
        if future.contains(&k) {
            c.state_step += 1_000_000_000_000;
        }
    });
    assert!(status.success(), "{err}");
    let p = json(&out.join("plant.json"));
    assert_eq!(
        p["commands"]["unpublished_echoes"].as_u64(),
        Some(future.len() as u64),
        "{}",
        p["commands"]
    );
    let t = Csv::read(&out.join("timing.csv"));
    for r in &t.rows {
        let s: u64 = t.get(r, "state_step");
        assert!(s < 1_000_000_000, "an unpublished echo took effect: {r:?}");
        assert!(
            !future.contains(&t.get::<u64>(r, "k")) || r[t.col("status")] == "watchdog",
            "{r:?}"
        );
    }
    let l = line(&p);
    assert!(!l.contains("although the outside"), "{l}");
    if p["verdict"]["kind"]
        .as_str()
        .unwrap()
        .starts_with("violated")
    {
        assert_eq!(p["verdict"]["kind"], "violated_controller", "{l}");
    }
}

/// The realtime controller (BFA of samg1, tau = 138 us) played by the test,
/// with `change` applied to each command before it is sent.
fn realtime_controller_echoing(
    scn: &Path,
    change: impl Fn(u64, &mut ControlCommand),
) -> (std::process::ExitStatus, String, PathBuf) {
    let run = RunId::fresh("verdict-echo");
    let out = scn.parent().unwrap().join("run");
    let mut plant = fake::spawn_side("plant", scn, &run, &out, "realtime");
    tauguard::transport::quiet_logs();
    let mut link = ControllerLink::open_controller(&run).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    let first = link
        .recv_until(Duration::from_secs(10), |s| s.t0_ns != 0)
        .unwrap();
    let (t0, tau_ns) = (first.t0_ns, 138_000);
    let mut latest = first;
    let mut k = 0u64;
    loop {
        let deadline = t0 + k * tau_ns;
        let now = mono_ns();
        if deadline > now {
            std::thread::sleep(Duration::from_nanos(deadline - now));
        }
        while let Ok(Some(s)) = link.try_recv() {
            latest = s;
        }
        if latest.flags & msg::STATE_FINAL != 0 {
            break;
        }
        let mut c = ControlCommand::answering(
            k,
            -latest.sigma / (0.01 - latest.sigma.abs()),
            &latest,
            now,
            mono_ns(),
            msg::run_tag(run.as_str()),
        );
        change(k, &mut c);
        link.send(c).unwrap();
        k += 1;
        assert!(k < 1_000_000, "the plant never ended its run");
    }
    let mut ack = ControlCommand::new();
    ack.flags = msg::CMD_FINAL;
    ack.k = k;
    let _ = link.send(ack);
    std::thread::sleep(Duration::from_millis(20));
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "plant");
    (status, stderr_text(&mut plant), out)
}

/// A samg1-rt run folder of 0.05 s made by `tauguard sim`, copied to `name`
/// for each edit.
fn sim_run(dir: &Path) -> PathBuf {
    let (o, _, out) = in_folder(dir, "orig", &["sim", "samg1-rt", "--duration", "0.05"]);
    assert_code(&o, 0);
    out
}

fn copy_run(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

fn check_from(scn: &str, run: &Path) -> Output {
    run_tauguard(
        &["check", scn, "--from", run.to_str().unwrap()],
        Duration::from_secs(60),
    )
}

/// Issue 24 item 7: timing.csv's delay columns set to 0 while its steps say
/// otherwise gave "this machine HELD the scenario's timing", exit 0; a
/// deleted row went unnoticed; a run of another scenario said nothing.
#[test]
fn check_from_refuses_edited_cut_or_foreign_records() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-edited");
    let orig = sim_run(&dir);
    let ok = check_from("samg1-rt", &orig);
    assert_code(&ok, 0);
    assert!(output_text(&ok).contains("this machine  HELD"));
    let t = Csv::read(&orig.join("timing.csv"));
    let header = t.header.join(",");
    let write = |to: &Path, rows: &[Vec<String>]| {
        copy_run(&orig, to);
        let mut text = header.clone() + "\n";
        for r in rows {
            text += &(r.join(",") + "\n");
        }
        std::fs::write(to.join("timing.csv"), text).unwrap();
    };
    // Both delay columns zeroed.
    let zeroed: Vec<Vec<String>> = t
        .rows
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r[t.col("actuation_steps")] = "0".into();
            r[t.col("delay_steps")] = "0".into();
            r
        })
        .collect();
    let edited = dir.join("zeroed");
    write(&edited, &zeroed);
    let o = check_from("samg1-rt", &edited);
    assert_code(&o, 2);
    assert!(
        output_text(&o).contains("effect_step - state_step = 20"),
        "{}",
        output_text(&o)
    );
    // One delay column only.
    let mut one = t.rows.clone();
    one[5][t.col("delay_steps")] = "0".into();
    let edited = dir.join("one-column");
    write(&edited, &one);
    assert_code(&check_from("samg1-rt", &edited), 2);
    // A row deleted from the middle, and the last row.
    for (name, drop) in [("mid", 100usize), ("last", t.rows.len() - 1)] {
        let mut rows = t.rows.clone();
        rows.remove(drop);
        let edited = dir.join(name);
        write(&edited, &rows);
        let o = check_from("samg1-rt", &edited);
        assert_code(&o, 2);
        assert!(
            output_text(&o).contains("cut or edited"),
            "{name}: {}",
            output_text(&o)
        );
    }
    // A run of another scenario.
    let o = check_from("lvb-bfa", &orig);
    assert_code(&o, 2);
    assert!(
        output_text(&o).contains("is a run of scenario samg1-rt"),
        "{}",
        output_text(&o)
    );
    // `diff` of runs of different scenarios says so.
    let (o, _, other) = in_folder(&dir, "samg1", &["sim", "samg1", "--duration", "0.05"]);
    assert_code(&o, 0);
    let d = run_tauguard(
        &[
            "diff",
            orig.to_str().unwrap(),
            other.to_str().unwrap(),
            "--json",
        ],
        Duration::from_secs(60),
    );
    let v: serde_json::Value = serde_json::from_slice(&d.stdout).unwrap();
    let w = v["warnings"].as_array().unwrap();
    assert!(
        w.iter().any(|w| w
            .as_str()
            .unwrap()
            .contains("scenario samg1-rt, B of samg1")),
        "{v}"
    );
    assert!(String::from_utf8_lossy(&d.stderr).contains("WARNING"));
}

/// Issue 25 section 4: `summary.json` of an external controller's run said
/// `law: bfa` (the scenario's), with BFA's gain, for a law tauguard never
/// saw run. Without a declaration the law is "external (undeclared)". (The
/// external controller here is tauguard's own controller process, started
/// as a program of the user's would be.)
#[test]
fn an_external_controllers_law_is_not_the_scenarios() {
    let _g = process_lock();
    let dir = fresh_dir("verdict-external-law");
    let ctl = format!("{} controller", tauguard().display());
    let (o, s, out) = in_folder(
        &dir,
        "ext",
        &[
            "run",
            "samg1",
            "--mode",
            "lockstep",
            "--duration",
            "0.05",
            "--controller-command",
            &ctl,
        ],
    );
    assert_code(&o, 0);
    assert_eq!(s["law"], "external (undeclared)", "{}", line(&s));
    assert!(s["max_gain"].is_null(), "{}", s["max_gain"]);
    assert!(!line(&s).contains("law bfa"), "{}", line(&s));
    assert_eq!(s["verdict"]["kind"], "held", "{}", line(&s));
    // The processes read the controller the run started from the scenario.
    let scn = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(scn.contains("command = "), "{scn}");
    // The built-in controller's run names its law.
    let (o, s, _) = in_folder(
        &dir,
        "own",
        &["run", "samg1", "--mode", "lockstep", "--duration", "0.05"],
    );
    assert_code(&o, 0);
    assert_eq!(s["law"], "bfa");
    assert!(s["max_gain"].as_f64().is_some());
}
