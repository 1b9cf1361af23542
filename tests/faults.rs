//! Timing-fault injection: each kind of fault shows up in the monitor's
//! records where and as often as it was injected; the sweep finds how much
//! stretch the guarantee tolerates.

use std::collections::BTreeSet;
use std::path::Path;
use std::time::Duration;

use crate::util::*;

fn with_faults(dir: &Path, name: &str, faults: &str) -> std::path::PathBuf {
    let p = scenario_variant(dir, "samg1", name, &[("duration = 5.0", "duration = 1.0")]);
    let text = std::fs::read_to_string(&p).unwrap() + "\n[faults]\nseed = 5\n" + faults + "\n";
    std::fs::write(&p, text).unwrap();
    p
}

fn rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn ks(rows: &[Vec<String>], pred: impl Fn(&Vec<String>) -> bool) -> BTreeSet<u64> {
    rows.iter()
        .filter(|r| pred(r))
        .map(|r| r[0].parse().unwrap())
        .collect()
}

fn sim(scn: &Path, out: &Path) {
    let o = run_tauguard(
        &[
            "sim",
            scn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&o, 0);
}

#[test]
fn stretched_periods_are_the_holds_flagged() {
    let _g = process_lock();
    let dir = fresh_dir("fault-stretch");
    let scn = with_faults(&dir, "st", "stretch = { every = 50, by = 0.5 }");
    let out = dir.join("run");
    sim(&scn, &out);
    let faults = rows(&out.join("faults.csv"));
    let stretched = ks(&faults, |r| r[2] != "0");
    assert_eq!(stretched.len(), faults.len());
    assert!(stretched.iter().all(|k| (k + 1) % 50 == 0), "every 50th");
    // tau + 0.5 tau* = 138 + 69 steps, above tau* and 1.1 tau, below 2 tau
    let samples = read_samples(&out.join("samples.csv")).unwrap();
    for r in &samples {
        let want = if stretched.contains(&r.k) { 207 } else { 138 };
        if r.steps != want && r.k + 1 != samples.len() as u64 {
            panic!("k={} held {} steps, want {want}", r.k, r.steps);
        }
    }
    let v = rows(&out.join("violations.csv"));
    assert_eq!(
        ks(&v, |_| true),
        stretched,
        "the violations are the stretched holds"
    );
    assert!(
        v.iter().all(|r| r[5] == "true" && r[6] == "false"),
        "over 1.1 tau, not over 2 tau"
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(
        s["holds"]["over_tau_star"].as_u64(),
        Some(stretched.len() as u64)
    );
}

#[test]
fn delayed_and_dropped_samples_lengthen_the_hold_before_them() {
    let _g = process_lock();
    let dir = fresh_dir("fault-delay-drop");
    let scn = with_faults(
        &dir,
        "dd",
        "delay = { every = 20, by = 0.2 }\ndrop = { every = 33 }",
    );
    let out = dir.join("run");
    sim(&scn, &out);
    let faults = rows(&out.join("faults.csv"));
    let delayed = ks(&faults, |r| r[3] != "0" && r[4] == "false");
    let dropped = ks(&faults, |r| r[4] == "true");
    assert!(!delayed.is_empty() && !dropped.is_empty());
    // A delay of 0.2 tau* at k keeps u_{k-1} 28 steps longer: its hold is
    // above tau*. A drop at k keeps u_{k-1} a whole period more (2 tau).
    let v = rows(&out.join("violations.csv"));
    let flagged = ks(&v, |_| true);
    // the command held longer is the last one applied before k
    let last_applied = |k: u64| {
        let mut j = k - 1;
        while dropped.contains(&j) {
            j -= 1;
        }
        j
    };
    let expected: BTreeSet<u64> = delayed
        .iter()
        .chain(dropped.iter())
        .map(|&k| last_applied(k))
        .collect();
    assert_eq!(
        flagged, expected,
        "violations where the faults were injected, as often"
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(
        s["holds"]["over_tau_star"].as_u64(),
        Some(expected.len() as u64)
    );
    assert!(s["holds"]["over_1_1_tau"].as_u64().unwrap() >= dropped.len() as u64);
}

#[test]
fn duplicated_and_reordered_commands_are_counted_and_never_applied() {
    let _g = process_lock();
    let dir = fresh_dir("fault-dup-reorder");
    let scn = with_faults(
        &dir,
        "dr",
        "duplicate = { every = 25 }\nreorder = { every = 40 }",
    );
    let out = dir.join("run");
    let o = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            "lockstep",
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&o, 0);
    let faults = rows(&out.join("faults.csv"));
    let dups = ks(&faults, |r| r[5] == "true").len() as u64;
    let reorders = ks(&faults, |r| r[6] == "true").len() as u64;
    let p = json(&out.join("plant.json"));
    assert_eq!(p["commands"]["duplicate_commands"].as_u64(), Some(dups));
    assert_eq!(
        p["commands"]["out_of_order_commands"].as_u64(),
        Some(reorders)
    );
    assert_eq!(p["commands"]["unexpected_commands"], 0);
    // ... and the plant never applied them: the trajectory is the fault-free one.
    let clean = dir.join("clean");
    sim(
        &scenario_variant(
            &dir,
            "samg1",
            "clean",
            &[("duration = 5.0", "duration = 1.0")],
        ),
        &clean,
    );
    assert!(
        std::fs::read(out.join("samples.csv")).unwrap()
            == std::fs::read(clean.join("samples.csv")).unwrap()
    );
}

#[test]
fn the_same_seed_gives_the_same_faults_in_the_engine_and_the_processes() {
    let _g = process_lock();
    let dir = fresh_dir("fault-seed");
    let scn = with_faults(&dir, "mix", "stretch = { probability = 0.02, by = 0.2, by_max = 1.0 }\ndelay = { probability = 0.02, by = 0.1 }\ndrop = { probability = 0.01 }");
    sim(&scn, &dir.join("a"));
    let o = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            "lockstep",
            "--out",
            dir.join("b").to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&o, 0);
    for f in ["faults.csv", "samples.csv", "violations.csv"] {
        assert!(
            std::fs::read(dir.join("a").join(f)).unwrap()
                == std::fs::read(dir.join("b").join(f)).unwrap(),
            "{f}"
        );
    }
}

/// samg1 integrated the naive way, independently of the engine: explicit
/// Euler with libm's sin/cos of the paper's g(t) and delta(t) at every step,
/// BFA sampled every `138 + stretch` steps (the last hold cut by the end).
/// The largest |x| over every step, or the first one at or above `stop`.
fn naive_samg1_max_abs_x(stretch: u64, total: u64, stop: f64) -> f64 {
    use std::f64::consts::{PI, SQRT_2};
    let (h, eps, g1, g2, dbar) = (1e-6, 0.01, 1.0, 1.5, 4.4);
    let sign = |v: f64| {
        if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        }
    };
    let (mut x, mut n, mut max) = (0.005f64, 0u64, 0.005f64);
    while n < total {
        let u = -x / (eps - x.abs());
        for _ in 0..(138 + stretch).min(total - n) {
            let t = n as f64 * h;
            let g = g1 + (g2 - g1) * (1.0 + sign((3.0 * PI * t).sin())) * 0.5;
            let d = dbar * (0.7 * (10.0 * t).cos() + 0.3 * sign((SQRT_2 * t).cos()));
            x += h * (g * (d + u));
            n += 1;
            max = max.max(x.abs());
            if max >= stop {
                return max;
            }
        }
    }
    max
}

#[test]
fn the_sweep_of_samg1_finds_the_limits_a_naive_integration_finds() {
    let _g = process_lock();
    let dir = fresh_dir("sweep");
    let (duration, resolution) = (2.0, 0.02);
    let o = run_tauguard(
        &[
            "sweep",
            "samg1",
            "--duration",
            "2",
            "--step",
            "0.25",
            "--resolution",
            &resolution.to_string(),
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&o, 0);
    let t = json(&dir.join("sweep.json"));
    let total = (duration / 1e-6) as u64;
    let tau_star = 0.01 / 72.25;
    assert_eq!(t["tau_star"].as_f64(), Some(tau_star));
    let steps = |s: f64| (s * tau_star / 1e-6).round() as u64;
    // The reference agrees with the engine on the unstretched run.
    let clean = dir.join("clean");
    sim(
        &scenario_variant(
            &dir,
            "samg1",
            "clean",
            &[("duration = 5.0", "duration = 2.0")],
        ),
        &clean,
    );
    let engine = json(&clean.join("summary.json"))["max_abs_x"]
        .as_f64()
        .unwrap();
    let naive = naive_samg1_max_abs_x(0, total, f64::INFINITY);
    assert!(
        (engine - naive).abs() < 1e-12,
        "engine {engine} vs naive {naive}"
    );
    // Each limit holds by the naive integration, and one resolution step
    // more does not; the levels nest.
    let mut last = 0.0;
    for (level, bound) in [
        ("div4", 4.4 / 5.4 * 0.01),
        ("div34", 5.0 / 6.0 * 0.01),
        ("barrier", 0.01),
    ] {
        assert_eq!(t[level]["failed_unstretched"], false);
        let s = t[level]["stretch"].as_f64().unwrap();
        // The engine's block kernel and this step-by-step integration
        // agree to rounding (runtime/tests/kernel_agreement.rs), and at a
        // limit the state passes within rounding of the bound, where BFA's
        // u = -x/(eps - |x|) amplifies it without bound: the two may fall
        // on either side there, so the naive one is held to the sweep's
        // limit within one resolution step.
        let kept = naive_samg1_max_abs_x(steps(s - resolution), total, bound);
        let lost = naive_samg1_max_abs_x(steps(s + 2.0 * resolution), total, bound);
        assert!(
            kept < bound && lost >= bound,
            "{level}: the sweep says {s} tau* of stretch; naively max |x| = {kept} there and {lost} at +{resolution} (bound {bound})"
        );
        let r = t[level]["hold_over_tau_star"].as_f64().unwrap();
        // the hold the stretch stands for: tau plus whole plant steps
        assert!((r - (1.38e-4 + steps(s) as f64 * 1e-6) / tau_star).abs() < 1e-12);
        assert!(r >= 1.0, "{level}: largest tolerated hold {r} tau* < tau*");
        assert!(r > last, "the levels nest: {level} {r} <= {last}");
        last = r;
    }
}
