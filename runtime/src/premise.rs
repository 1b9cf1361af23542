//! The verified region of the paper's premise for a scenario: whether a
//! measured timing box (periods and input delays of every command) lies
//! where invariance was verified for every admissible plant.

use crate::Scenario;
use tauguard_core::monitor::TimingBox;

/// A check of timing boxes against the verified region.
pub type BoxCheck = Box<dyn Fn(&TimingBox) -> bool>;

/// The verified-region check of `scn`, when one can be computed for its
/// law and bounds.
pub fn verifier(scn: &Scenario) -> Option<BoxCheck> {
    let _ = scn;
    None
}

/// The timing a finished run measured, from its `timing.csv`: every command
/// that took effect (applied, or in force at the end).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Measured {
    /// Commands counted.
    pub commands: u64,
    /// The box of periods and delays, plant steps (the maxima back a
    /// guarantee; percentiles cannot).
    pub timing_box: Option<TimingBox>,
    /// Median and 99th percentile period, steps (information only).
    pub period_p50_p99: (u64, u64),
    /// Median and 99th percentile delay, steps (information only).
    pub delay_p50_p99: (u64, u64),
    /// The longest hold, steps.
    pub hold_max: u64,
}

fn pct(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    // Nearest rank: the smallest value with at least q of the values at or
    // below it.
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Measure a run's timing from its `timing.csv` rows.
pub fn measure(rows: &[crate::rows::TimingRow]) -> Measured {
    use crate::rows::Status;
    let cmds: Vec<&crate::rows::TimingRow> = rows
        .iter()
        .filter(|r| matches!(r.status, Status::Applied | Status::Final))
        .collect();
    let mut periods: Vec<u64> = cmds
        .iter()
        .filter(|r| r.status == Status::Applied)
        .map(|r| r.period_steps)
        .collect();
    let mut delays: Vec<u64> = cmds.iter().map(|r| r.delay_steps()).collect();
    periods.sort_unstable();
    delays.sort_unstable();
    let cut_period = cmds
        .iter()
        .filter(|r| r.status == Status::Final)
        .map(|r| r.period_steps)
        .max()
        .unwrap_or(0);
    let timing_box = (!delays.is_empty()).then(|| TimingBox {
        period_min: periods.first().copied().unwrap_or(u64::MAX),
        period_max: periods.last().copied().unwrap_or(0).max(cut_period),
        delay_min: delays[0],
        delay_max: delays[delays.len() - 1],
    });
    Measured {
        commands: cmds.len() as u64,
        timing_box,
        period_p50_p99: (pct(&periods, 0.5), pct(&periods, 0.99)),
        delay_p50_p99: (pct(&delays, 0.5), pct(&delays, 0.99)),
        hold_max: cmds.iter().map(|r| r.hold_steps).max().unwrap_or(0),
    }
}

/// What a scenario's guarantee says of a measured timing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Judged {
    /// The theorem's bound, when `c1` is known.
    pub tau_star: Option<f64>,
    /// Every hold below `tau*` and no delay.
    pub inside_theorem: bool,
    /// The box inside the verified region (`None`: no region known).
    pub inside_verified: Option<bool>,
}

impl Judged {
    /// Whether the machine held the scenario's timing (inside a premise).
    pub fn held(&self) -> bool {
        self.inside_theorem || self.inside_verified == Some(true)
    }
}

/// Judge a measured timing against the theorem and the verified region.
pub fn judge(scn: &Scenario, m: &Measured) -> Judged {
    let tau_star = scn.tau_star();
    let h = scn.plant.h;
    let inside_theorem = match (tau_star, m.timing_box) {
        (Some(ts), Some(b)) => b.delay_max == 0 && (m.hold_max as f64) * h < ts,
        _ => false,
    };
    let inside_verified = verifier(scn).map(|v| m.timing_box.is_some_and(|b| v(&b)));
    Judged {
        tau_star,
        inside_theorem,
        inside_verified,
    }
}
