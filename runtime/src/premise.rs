//! The verified region of the paper's premise for a scenario: whether a
//! measured timing box (periods and input delays of every command) lies
//! where invariance was verified for every admissible plant
//! (`tauguard-verify`), and what a finished run measured.

use std::cell::RefCell;
use std::collections::HashMap;

use crate::Scenario;
use tauguard_core::monitor::TimingBox;
use tauguard_verify::{Initial, Problem, Resolution, Set};

/// A check of timing boxes (plant steps) against the verified region.
pub type BoxCheck = Box<dyn Fn(&TimingBox) -> bool>;

/// What a run's timing is judged against.
pub struct Premise {
    /// The region verified for every admissible plant, when one is known.
    pub region: Option<BoxCheck>,
    /// Whether the theorem's `tau*` keeps Div 4 for the scenario's bounds
    /// (false in the regime where the statement drops the proof's Case 2).
    pub theorem_sufficient: bool,
}

impl Premise {
    /// The premises of `scn`.
    pub fn of(scn: &Scenario) -> Premise {
        Premise {
            region: verifier(scn),
            theorem_sufficient: theorem_sufficient(scn) != Some(false),
        }
    }

    /// No verified region, the theorem taken as stated (tests, benches).
    pub fn theorem_only() -> Premise {
        Premise {
            region: None,
            theorem_sufficient: true,
        }
    }
}

/// The verification problem of `scn`: its law and declared bounds, its
/// safe command (in force until the first command), and its own initial
/// state. `None` without `c1`, or when the scenario breaks Assumption 3 or
/// 4 (then no region is verified).
///
/// Why the run's own `x0` and not every `x0` of Assumption 4: with any
/// input delay the first interval is driven by the safe command, so an
/// `x0` just below a set's bound is pushed out before the first command
/// acts; with delay, Div 4 and Div 3 u Div 4 are verified from no `x0` set
/// that reaches their bounds (see docs/THEORY.md).
pub fn problem(scn: &Scenario) -> Option<Problem> {
    let c1 = scn.c1?;
    let b = scn.bounds;
    let p = Problem::new(scn.law, scn.eps, c1, b.g1, b.g2, b.dbar, scn.safe_command).ok()?;
    p.with_initial(Initial::Interval {
        lo: scn.plant.x0,
        hi: scn.plant.x0,
    })
    .ok()
}

/// Whether the theorem's `tau*` keeps Div 4 for every admissible plant of
/// `scn`'s bounds (zero delay, every `x0` of Assumption 4). It does not in
/// the regime `g2 c1 + 1 < sqrt(g2) (dbar + 1)` (docs/THEORY.md); `None`
/// without `c1` or when undecided.
pub fn theorem_sufficient(scn: &Scenario) -> Option<bool> {
    let c1 = scn.c1?;
    let b = scn.bounds;
    let p = Problem::new(scn.law, scn.eps, c1, b.g1, b.g2, b.dbar, scn.safe_command).ok()?;
    match tauguard_verify::tau_star_check(&p).ok()?.sufficiency {
        tauguard_verify::Sufficiency::Sufficient => Some(true),
        tauguard_verify::Sufficiency::Insufficient => Some(false),
        tauguard_verify::Sufficiency::Undecided => None,
    }
}

pub use crate::scenario::tau_star_warning;

/// Whether every set (Div 4, Div 3 u Div 4, the barrier) is verified for
/// every timing in `b` (seconds), for every admissible plant of `p`.
pub fn verified(p: &Problem, b: &tauguard_verify::TimingBox) -> bool {
    match tauguard_verify::verify_box(p, b, Resolution::default()) {
        Ok(report) => Set::ALL.iter().all(|s| report.verdict(*s).is_verified()),
        // A box the analysis refuses (delays longer than the shortest
        // period: commands queue) is not verified.
        Err(_) => false,
    }
}

/// The verified-region check of `scn`, when one can be computed for its
/// law and bounds. Results are cached per box: the loop asks about the
/// run's growing box, which repeats.
pub fn verifier(scn: &Scenario) -> Option<BoxCheck> {
    let p = problem(scn)?;
    let h = scn.plant.h;
    let cache: RefCell<HashMap<TimingBox, bool>> = RefCell::new(HashMap::new());
    Some(Box::new(move |b: &TimingBox| {
        if let Some(&v) = cache.borrow().get(b) {
            return v;
        }
        let s = |steps: u64| steps as f64 * h;
        let period_min = if b.period_min == u64::MAX {
            b.period_max
        } else {
            b.period_min
        };
        let v = match tauguard_verify::TimingBox::new(
            s(period_min),
            s(b.period_max),
            s(b.delay_min),
            s(b.delay_max),
        ) {
            Ok(tb) => verified(&p, &tb),
            Err(_) => false,
        };
        cache.borrow_mut().insert(*b, v);
        v
    }))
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
