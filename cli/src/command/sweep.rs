//! `tauguard sweep SCENARIO`: how much timing error the guarantee really
//! tolerates. Every period is stretched by `s tau*` (lockstep, in-process,
//! deterministic); the sweep finds, for the final set Div 4, for Div 3 u
//! Div 4 and for the barrier, the largest stretch that still keeps the state
//! inside at every plant step, and prints the resulting hold next to tau*.

use std::process::ExitCode;

use anyhow::Result;
use serde_json::json;
use tauguard::engine::{run_in_process, Summary};
use tauguard::faults::{FaultRule, FaultsSection};
use tauguard::Scenario;

use crate::cli::SweepArgs;

/// The levels a sweep holds the state in.
const LEVELS: [&str; 3] = ["div4", "div34", "barrier"];

fn held(s: &Summary, level: &str) -> bool {
    match level {
        "div4" => {
            s.first_entry_final_set.is_some()
                && !s.left_final_set_after_entry
                && s.left_barrier.is_none()
                && !s.left_div34_after_entry
        }
        "div34" => {
            s.first_entry_div34.is_some() && !s.left_div34_after_entry && s.left_barrier.is_none()
        }
        _ => s.left_barrier.is_none(),
    }
}

/// Which levels hold with every period stretched by `s tau*`.
fn probe(base: &Scenario, s: f64) -> Result<[bool; 3]> {
    let mut file = base.file.clone();
    file.faults = FaultsSection {
        seed: Some(1),
        stretch: Some(FaultRule {
            every: Some(1),
            by: Some(s),
            ..Default::default()
        }),
        ..Default::default()
    };
    let scn = file
        .validate()
        .map_err(|e| anyhow::anyhow!("sweep scenario: {e:?}"))?;
    let r = run_in_process(&scn, |_| {});
    Ok(LEVELS.map(|l| held(r.summary(), l)))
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
pub fn run(a: SweepArgs) -> Result<ExitCode> {
    let mut scn = crate::command::load_scenario(&a.scenario)?;
    if let Some(d) = a.duration {
        let mut f = scn.file.clone();
        f.duration = d;
        scn = f
            .validate()
            .map_err(|e| anyhow::anyhow!("--duration {d}: {e:?}"))?;
    }
    let tau_star = scn
        .tau_star()
        .ok_or_else(|| anyhow::anyhow!("the sweep needs tau*: give controller.c1"))?;
    // Scan up in coarse steps until each level fails, then bisect.
    let base = probe(&scn, 0.0)?;
    let mut lo = [0.0f64; 3]; // largest stretch known to hold
    let mut hi = [f64::INFINITY; 3]; // smallest known to fail
    let mut s = a.step;
    while s <= a.max && hi.iter().any(|h| h.is_infinite()) {
        let r = probe(&scn, s)?;
        for i in 0..3 {
            if hi[i].is_infinite() {
                if r[i] {
                    lo[i] = s;
                } else {
                    hi[i] = s;
                }
            }
        }
        s += a.step;
    }
    for i in 0..3 {
        if !base[i] || hi[i].is_infinite() {
            continue;
        }
        while hi[i] - lo[i] > a.resolution {
            let mid = 0.5 * (lo[i] + hi[i]);
            if probe(&scn, mid)?[i] {
                lo[i] = mid;
            } else {
                hi[i] = mid;
            }
        }
    }
    println!(
        "sweep of {}: every period stretched by s tau*; tau = {:.4e} s, tau* = {:.4e} s ({:.4} tau*), {} s simulated per probe",
        scn.name,
        scn.tau,
        tau_star,
        scn.tau / tau_star,
        scn.duration
    );
    println!(
        "{:<26} {:>14} {:>16} {:>12}",
        "level kept at every step", "largest s", "hold (s)", "hold/tau*"
    );
    let mut out = serde_json::Map::new();
    for (i, level) in LEVELS.iter().enumerate() {
        let name = match *level {
            "div4" => "final set (Div 4)",
            "div34" => "Div 3 u Div 4",
            _ => "barrier |x| < eps",
        };
        let t = Tolerance {
            stretch: lo[i],
            hold: scn.tau + lo[i] * tau_star,
            hold_over_tau_star: (scn.tau + lo[i] * tau_star) / tau_star,
            failed_unstretched: !base[i],
        };
        if !base[i] {
            println!("{name:<26} {:>14} {:>16} {:>12}", "fails at s=0", "-", "-");
        } else if hi[i].is_infinite() {
            println!(
                "{name:<26} {:>13.4}+ {:>16.4e} {:>11.3}+  (held up to --max)",
                t.stretch, t.hold, t.hold_over_tau_star
            );
        } else {
            println!(
                "{name:<26} {:>14.4} {:>16.4e} {:>12.3}",
                t.stretch, t.hold, t.hold_over_tau_star
            );
        }
        out.insert(level.to_string(), json!(t));
    }
    out.insert("tau_star".into(), json!(tau_star));
    out.insert("tau".into(), json!(scn.tau));
    if let Some(dir) = a.out {
        std::fs::create_dir_all(&dir)?;
        tauguard::records::write_json(&dir.join("sweep.json"), &serde_json::Value::Object(out))?;
        println!("sweep table   {}", dir.join("sweep.json").display());
    }
    Ok(ExitCode::SUCCESS)
}
