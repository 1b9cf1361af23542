//! `tauguard qualify` and `tauguard plan` through the real processes: what
//! they count is what the run recorded, judged by the same verified region
//! as the verdict; the plan's contract is inside that region and is the
//! one its measured run used. Nothing here asserts that the machine was
//! fast: how often it holds is what the commands print, not what a test
//! may demand.

use std::path::Path;
use std::time::Duration;

use crate::util::*;

/// The records a qualification was computed from, recounted: commands
/// (applied or final), late ones, and those outside the verified region
/// by the box spanning the contract and the command.
fn recount(run: &Path, period: u64, delay: u64) -> (u64, u64, u64) {
    let scn = tauguard::Scenario::load(&run.join("scenario.toml")).expect("scenario.toml");
    let v = tauguard::premise::verifier(&scn).expect("a verified region for lvb-rt");
    let rows = tauguard::rows::read_timing(&run.join("timing.csv")).expect("timing.csv");
    let (mut n, mut late, mut out) = (0, 0, 0);
    for r in &rows {
        use tauguard::rows::Status;
        if !matches!(r.status, Status::Applied | Status::Final) {
            continue;
        }
        n += 1;
        let d = r.delay_steps();
        let p = if r.status == Status::Final {
            period
        } else {
            r.period_steps
        };
        late += u64::from(d > delay);
        let b = tauguard::qualify::TimingBox {
            period_min: p.min(period),
            period_max: p.max(period),
            delay_min: d.min(delay),
            delay_max: d.max(delay),
        };
        out += u64::from(!v(&b));
    }
    (n, late, out)
}

/// Why: qualify's numbers are only worth printing if they are the run's
/// own records judged by the verdict's region; a stub or a second
/// accounting would drift from them.
#[test]
fn qualify_counts_the_commands_the_run_recorded_against_the_verified_region() {
    let _g = process_lock();
    let dir = fresh_dir("qualify");
    let out = dir.join("q");
    let o = run_tauguard(
        &[
            "qualify",
            "lvb-rt",
            "--seconds",
            "1.5",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&o, 0);
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    let q = &doc["qualification"];
    // lvb-rt: 60 ms periods, 5 ms deadline, 1 us steps.
    assert_eq!(q["contract"]["period_steps"], 60_000);
    assert_eq!(q["contract"]["delay_steps"], 5_000);
    assert_eq!(q["slack"]["contract_verified"], true);
    // `tauguard verify`: any delay from 5 to 55 ms at this period.
    let late = q["slack"]["late_steps"].as_u64().unwrap();
    assert!((49_000..=55_000).contains(&late), "{}", q["slack"]);
    let (n, late_n, outside) = recount(&out.join("own"), 60_000, 5_000);
    assert!(n >= 5, "{n} commands in 1.5 s of 60 ms periods");
    assert_eq!(q["commands"].as_u64(), Some(n), "{q}");
    assert_eq!(q["late"].as_u64(), Some(late_n), "{q}");
    assert_eq!(q["outside"].as_u64(), Some(outside), "{q}");
    let episodes = q["episodes"].as_array().unwrap();
    assert!(episodes.len() as u64 <= outside);
    assert_eq!(
        episodes
            .iter()
            .map(|e| e["commands"].as_u64().unwrap())
            .sum::<u64>(),
        outside
    );
    let p = &q["estimate"]["p_inside"];
    let (pe, lo, hi) = (
        p[0].as_f64().unwrap(),
        p[1].as_f64().unwrap(),
        p[2].as_f64().unwrap(),
    );
    assert!(0.0 <= lo && lo <= pe && pe <= hi && hi <= 1.0, "{p}");
    // Judged for runs of the scenario's own length, not the measurement's.
    assert_eq!(q["estimate"]["horizon_s"], 6.0);
    let advice = doc["advice"].as_array().unwrap();
    assert!(
        advice
            .iter()
            .all(|a| a["basis"].as_str().is_some_and(|b| !b.is_empty())),
        "{advice:?}"
    );
    assert!(out.join("qualify.json").exists());
    // Everything in the folder is tauguard's own: --force may clear it
    // (a short run; the plan test below measures for longer).
    let o = run_tauguard(
        &[
            "qualify",
            "lvb-rt",
            "--seconds",
            "0.5",
            "--force",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert_code(&o, 0);
}

/// Why: qualify writes a folder like every other command, so it follows
/// the one rule: a folder holding a user's file is refused, the file kept.
#[test]
fn qualify_refuses_a_folder_holding_a_users_file_and_keeps_it() {
    let dir = fresh_dir("qualify-user");
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    for force in [false, true] {
        let mut args = vec!["qualify", "lvb-rt", "--seconds", "0.5", "--out"];
        args.push(dir.to_str().unwrap());
        if force {
            args.push("--force");
        }
        let o = run_tauguard(&args, Duration::from_secs(30));
        assert_code(&o, 2);
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("notes.txt"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
}

/// Why: a plan is only useful if the contract it prints is inside the
/// verified region and is the one its confirming run really used.
#[test]
fn plan_prints_a_contract_inside_the_verified_region_and_measures_that_contract() {
    let _g = process_lock();
    let dir = fresh_dir("plan");
    let out = dir.join("p");
    let o = run_tauguard(
        &[
            "plan",
            "lvb-rt",
            "--seconds",
            "1",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(180),
    );
    assert_code(&o, 0);
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    let best = &doc["plan"]["best"];
    assert_eq!(best["slack"]["contract_verified"], true, "{best}");
    let (t, d) = (
        best["contract"]["period_steps"].as_u64().unwrap(),
        best["contract"]["delay_steps"].as_u64().unwrap(),
    );
    // The contract is inside the region by tauguard-verify itself.
    let scn = tauguard::Scenario::builtin("lvb-rt").unwrap();
    let p = tauguard::premise::problem(&scn).unwrap();
    let b = tauguard_verify::TimingBox::new(
        t as f64 * 1e-6,
        t as f64 * 1e-6,
        d as f64 * 1e-6,
        d as f64 * 1e-6,
    )
    .unwrap();
    assert!(tauguard::premise::verified(&p, &b), "{best}");
    // The confirming run used it.
    let planned = tauguard::Scenario::load(&out.join("planned").join("scenario.toml")).unwrap();
    assert_eq!(planned.steps_per_sample, t);
    assert_eq!(planned.actuation.offset_steps(), d);
    assert_eq!(doc["plan"]["best_measured"]["contract"], best["contract"]);
    let o = best["override"].as_str().unwrap_or("");
    assert!(
        o.contains("controller.tau=") && o.contains("plant.actuation="),
        "{o}"
    );
}
