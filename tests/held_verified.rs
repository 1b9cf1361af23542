//! HELD (verified) through the real processes: a realtime run whose every
//! command is delayed (outside the theorem, which assumes none) but whose
//! measured timing box lies inside the region tauguard-verify verified for
//! every admissible plant reports HELD (verified), and what it records
//! (the verdict, its timing box, `check --from`) agrees.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::util::*;

/// lvb-bfa (BFA, eps 0.5, c1 7.5, dbar 3) with the gain ten times smaller,
/// g = 0.1, so that every time constant is ten times longer: tau* =
/// eps/(g2 c1 + 1)^2 = 0.5/1.75^2 = 163.3 ms and the Div 4 corner
/// sqrt(T) + sqrt(D) <= sqrt(eps/(g2 (1+dbar)^2)) = sqrt(312.5 ms). This VM
/// stalls a process for tens of ms now and then; at lvb-bfa's own scale
/// (tau* = 6.9 ms) one stall takes a command beyond its period, where no
/// box is verified (commands would queue), while here it is a fraction of
/// one. Period 60 ms (< tau*: only the delay breaks the theorem), deadline
/// actuation 5 ms after each sample, plant step 10 us (6000 per period).
/// `tauguard verify` (below) verifies every set for the period 60 ms with
/// any delay from 5 to 55 ms, and for periods 60..120 ms (one sample
/// missed) with delays up to 40 ms: a command up to 50 ms late keeps the
/// run inside.
fn slow_lvb_bfa(dir: &Path) -> PathBuf {
    scenario_variant(
        dir,
        "lvb-bfa",
        "lvb-bfa-slow",
        &[
            ("name = \"lvb-bfa\"", "name = \"lvb-bfa-slow\""),
            (
                "description = \"BFA, eps=0.5, c1=7.5, dbar=3, tau=0.0062: stays in Div 4\"",
                "description = \"lvb-bfa with g = 0.1 (ten times slower), tau = 60 ms, u_k applied 5 ms after its sample\"",
            ),
            ("duration = 5.0", "duration = 1.0"),
            ("\ntau = 0.0062", "\ntau = 0.06"),
            ("h = 1e-6", "h = 1e-5"),
            ("g = 1.0 }", "g = 0.1 }"),
            (
                "[plant]",
                "[plant]\nactuation = { at = \"deadline\", offset = 5e-3 }",
            ),
        ],
    )
}

/// The first number after `prefix` on the line of `text` that starts with
/// `key`.
fn number_after(text: &str, key: &str, prefix: &str) -> u64 {
    let line = text
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no line {key:?} in\n{text}"));
    let rest = &line[line.find(prefix).unwrap_or_else(|| panic!("{line}")) + prefix.len()..];
    rest.split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number after {prefix:?} in {line:?}"))
}

#[test]
fn a_delayed_realtime_run_inside_the_verified_region_is_held_verified() {
    let _g = process_lock();
    let dir = fresh_dir("held-verified");
    let scn = slow_lvb_bfa(&dir);
    let s = scn.to_str().unwrap();
    // Ahead of the run (as `tauguard verify --contract` reports it): the
    // timing the deadline gives, with commands up to 50 ms late, and with
    // one sample missed, is verified for every set from the run's x0.
    let p = tauguard::premise::problem(&tauguard::Scenario::load(&scn).unwrap()).unwrap();
    for (t_min, t_max, d_min, d_max) in [(0.06, 0.06, 5e-3, 5.5e-2), (0.06, 0.12, 5e-3, 4e-2)] {
        let b = tauguard_verify::TimingBox::new(t_min, t_max, d_min, d_max).unwrap();
        assert!(tauguard::premise::verified(&p, &b), "{b:?}");
    }
    // A stall of more than 55 ms (the period less the deadline) can still
    // take a command beyond its period and the run out of the region; the
    // records must then say so (HELD (no guarantee)), and the run is tried
    // again, at most ATTEMPTS times in all. On this VM under a load of 12
    // (other agents' builds) the first attempt was inside in 3 runs of 3.
    const ATTEMPTS: usize = 3;
    let mut outside = Vec::new();
    for attempt in 1..=ATTEMPTS {
        let run = dir.join(format!("run{attempt}"));
        assert_code(&run_mode(&scn, "realtime", &run), 0);
        let summary = json(&run.join("summary.json"));
        assert_realtime_verdict_agrees(&run, &summary);
        let v = &summary["verdict"];
        let kind = v["kind"].as_str().unwrap();
        // Every command is delayed: the theorem is broken by the delay of
        // the first one, at least the deadline's 500 steps.
        assert_eq!(v["theorem"]["component"], "delay", "{v}");
        assert_eq!(v["theorem"]["k"], 0, "{v}");
        assert!(v["theorem"]["steps"].as_u64().unwrap() >= 500, "{v}");
        // The box: samples latched every 6000 steps, effects no earlier
        // than the deadline.
        let b = &v["timing_box"];
        let (pmin, pmax) = (
            b["period_min"].as_u64().unwrap(),
            b["period_max"].as_u64().unwrap(),
        );
        let (dmin, dmax) = (
            b["delay_min"].as_u64().unwrap(),
            b["delay_max"].as_u64().unwrap(),
        );
        assert!(pmin % 6000 == 0 && pmax % 6000 == 0 && pmin >= 6000, "{b}");
        assert!(dmin >= 500 && dmax >= dmin, "{b}");
        // `check --from` reads the same box from timing.csv and judges it
        // against the same region.
        let out = run_tauguard(
            &["check", s, "--from", run.to_str().unwrap()],
            Duration::from_secs(120),
        );
        let text = output_text(&out);
        assert_eq!(number_after(&text, "period ", "max "), pmax, "{text}");
        assert_eq!(number_after(&text, "delay ", "max "), dmax, "{text}");
        assert_eq!(number_after(&text, "delay ", "min "), dmin, "{text}");
        let inside = text.contains("is INSIDE the region");
        eprintln!("attempt {attempt}: box {b}, {kind}, inside: {inside}");
        assert!(inside || text.contains("is OUTSIDE the region"), "{text}");
        // No delay is inside the theorem, so `check` holds the machine to
        // the scenario exactly when the box is inside the region.
        assert_code(&out, if inside { 0 } else { 1 });
        if inside {
            assert_eq!(kind, "held_verified", "{}", summary["verdict_line"]);
            assert!(v["verified_region"].is_null(), "{v}");
            let line = summary["verdict_line"].as_str().unwrap();
            assert!(
                line.starts_with("HELD (verified)") && line.contains("input delay"),
                "{line}"
            );
            if attempt > 1 {
                eprintln!("before: {outside:?}");
            }
            return;
        }
        // Outside: not verified, and the region break is named.
        assert_ne!(kind, "held_verified", "{}", summary["verdict_line"]);
        assert!(!v["verified_region"].is_null(), "{v}");
        outside.push(format!("attempt {attempt}: box {b}, verdict {kind}"));
    }
    panic!("no realtime run inside the verified region in {ATTEMPTS} attempts (stalls beyond 55 ms each time?): {outside:?}");
}
