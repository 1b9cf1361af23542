//! `tauguard sweep SCENARIO [--axis stretch|delay]`: how much timing error
//! the scenario's own disturbance tolerates. Every period is stretched by
//! `s tau*`, or every command delayed by `s tau*` after its sample
//! (lockstep, in-process, deterministic); the sweep finds, for the final set
//! Div 4, for Div 3 u Div 4 and for the barrier, the largest `s` that still
//! keeps the state inside at every plant step. Empirical, for this
//! disturbance; `tauguard verify` gives the limits for every admissible one.

use anyhow::Result;
use serde_json::json;
use tauguard::engine::run_in_process;
use tauguard::faults::{FaultRule, FaultsSection};
use tauguard::Scenario;

use crate::cli::{SweepArgs, SweepAxis};

/// The most coarse probes a sweep runs (`--max / --step`).
const MAX_SCAN_STEPS: f64 = 10_000.0;

/// The levels a sweep holds the state in.
const LEVELS: [&str; 3] = ["div4", "div34", "barrier"];

/// Which levels hold with every period stretched, or every command
/// delayed, by `s tau*`.
fn probe(base: &Scenario, axis: SweepAxis, s: f64) -> Result<[bool; 3]> {
    let scn = probe_scenario(base, axis, s)?;
    let r = run_in_process(&scn, |_| {});
    // In LEVELS' order: Div 4, Div 3 u Div 4, the barrier.
    Ok(tauguard::map::kept(r.summary()))
}

/// The scenario of the probe at `s`, validated.
fn probe_scenario(
    base: &Scenario,
    axis: SweepAxis,
    s: f64,
) -> Result<Scenario, tauguard::scenario::ScenarioError> {
    let mut file = base.file.clone();
    let rule = Some(FaultRule {
        every: Some(1),
        by: Some(s),
        ..Default::default()
    });
    file.faults = match axis {
        SweepAxis::Stretch => FaultsSection {
            seed: Some(1),
            stretch: rule,
            ..Default::default()
        },
        SweepAxis::Delay => FaultsSection {
            seed: Some(1),
            delay: rule,
            ..Default::default()
        },
    };
    file.validate()
        .map_err(|errors| tauguard::scenario::ScenarioError::Invalid {
            path: format!("the sweep's probe at s = {s}"),
            errors,
        })
}

/// The sweep's result for one level.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Tolerance {
    /// Largest stretch that held, as a fraction of tau*.
    pub stretch: f64,
    /// The resulting hold interval, seconds (tau + stretch tau*).
    pub hold: f64,
    /// That hold over tau*.
    pub hold_over_tau_star: f64,
    /// Whether even the unstretched run failed.
    pub failed_unstretched: bool,
}

/// Run the sweep.
pub fn run(a: SweepArgs) -> Result<u8> {
    let mut overrides = a.set.clone();
    if let Some(d) = a.duration {
        overrides.push(("duration".into(), format!("{d:e}")));
    }
    let scn = tauguard::Scenario::from_arg_with(&a.scenario, &overrides)?;
    if let Some(dir) = &a.out {
        crate::command::prepare_out("--out", dir, a.force)?;
    }
    let tau_star = scn.tau_star().ok_or_else(|| {
        crate::json::rejected("controller.c1", "none", "the sweep needs tau*: give it")
    })?;
    // Every probe is a whole run: their number must stay small.
    let scans = a.max / a.step;
    if scans > MAX_SCAN_STEPS {
        return Err(crate::json::rejected(
            "--step",
            a.step,
            format!(
                "with --max {}: {scans:.0} probes; at most {MAX_SCAN_STEPS} (take a larger --step or a smaller --max)",
                a.max
            ),
        ));
    }
    // The largest probe must be a scenario the run can count: --max 1e300
    // made stretches past u64::MAX steps, which wrapped, and every probe
    // "held".
    if let Err(e) = probe_scenario(&scn, a.axis, a.max) {
        return Err(crate::command::coded(
            tauguard::exit::BAD_INPUT,
            format!("--max {}: the largest probe is refused: {e}", a.max),
        ));
    }
    // Below one plant step the probes cannot differ: the bisection stops there.
    let one_step = scn.plant.h / tau_star;
    let resolution = a.resolution.max(one_step);
    // Scan up in coarse steps until each level fails, then bisect.
    let base = probe(&scn, a.axis, 0.0)?;
    let mut lo = [0.0f64; 3]; // largest stretch known to hold
    let mut hi = [f64::INFINITY; 3]; // smallest known to fail
    let mut n = 1.0;
    let mut s = a.step;
    while s <= a.max && hi.iter().any(|h| h.is_infinite()) {
        let r = probe(&scn, a.axis, s)?;
        for i in 0..3 {
            if hi[i].is_infinite() {
                if r[i] {
                    lo[i] = s;
                } else {
                    hi[i] = s;
                }
            }
        }
        n += 1.0;
        // Multiplied, not summed: no drift, and no end that never comes.
        s = n * a.step;
    }
    for i in 0..3 {
        if !base[i] || hi[i].is_infinite() {
            continue;
        }
        while hi[i] - lo[i] > resolution {
            let mid = 0.5 * (lo[i] + hi[i]);
            if probe(&scn, a.axis, mid)?[i] {
                lo[i] = mid;
            } else {
                hi[i] = mid;
            }
        }
    }
    let what = match a.axis {
        SweepAxis::Stretch => "every period stretched by s tau*",
        SweepAxis::Delay => "every command delayed by s tau* after its sample",
    };
    let say = |line: String| {
        if !a.json {
            println!("{line}");
        }
    };
    say(format!(
        "sweep of {}: {what}; tau = {:.4e} s, tau* = {:.4e} s ({:.4} tau*), {} s simulated per probe",
        scn.name,
        scn.tau,
        tau_star,
        scn.tau / tau_star,
        scn.duration
    ));
    let col = match a.axis {
        SweepAxis::Stretch => ("hold (s)", "hold/tau*"),
        SweepAxis::Delay => ("delay (s)", "delay/tau*"),
    };
    say(format!(
        "{:<26} {:>14} {:>16} {:>12}",
        "level kept at every step", "largest s", col.0, col.1
    ));
    let mut out = serde_json::Map::new();
    for (i, level) in LEVELS.iter().enumerate() {
        let name = match *level {
            "div4" => "final set (Div 4)",
            "div34" => "Div 3 u Div 4",
            _ => "barrier |x| < eps",
        };
        // The timing the largest s stands for: a whole number of plant steps.
        let steps = (lo[i] * tau_star / scn.plant.h).round();
        let value = match a.axis {
            SweepAxis::Stretch => scn.tau + steps * scn.plant.h,
            SweepAxis::Delay => steps * scn.plant.h,
        };
        let over = value / tau_star;
        if !base[i] {
            say(format!(
                "{name:<26} {:>14} {:>16} {:>12}",
                "fails at s=0", "-", "-"
            ));
        } else if hi[i].is_infinite() {
            say(format!(
                "{name:<26} {:>13.4}+ {:>16.4e} {:>11.3}+  (held up to --max)",
                lo[i], value, over
            ));
        } else {
            say(format!(
                "{name:<26} {:>14.4} {:>16.4e} {:>12.3}",
                lo[i], value, over
            ));
        }
        let entry = match a.axis {
            SweepAxis::Stretch => json!(Tolerance {
                stretch: lo[i],
                hold: value,
                hold_over_tau_star: over,
                failed_unstretched: !base[i],
            }),
            SweepAxis::Delay => json!({
                "delay_fraction": lo[i],
                "delay": value,
                "delay_steps": steps as u64,
                "delay_over_tau_star": over,
                "held_to_max": hi[i].is_infinite(),
                "failed_undelayed": !base[i],
            }),
        };
        out.insert(level.to_string(), entry);
    }
    out.insert("axis".into(), json!(a.axis));
    out.insert("tau_star".into(), json!(tau_star));
    out.insert("tau".into(), json!(scn.tau));
    let out = serde_json::Value::Object(out);
    if let Some(dir) = &a.out {
        tauguard::records::write_json(&dir.join("sweep.json"), &out)
            .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
        say(format!(
            "sweep table   {}",
            dir.join("sweep.json").display()
        ));
    }
    if a.json {
        crate::json::print(&out)?;
    }
    Ok(tauguard::exit::OK)
}
