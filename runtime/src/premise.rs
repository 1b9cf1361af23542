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
    /// Whether some timing keeps every set of the law for every admissible
    /// plant ([`some_timing_verified`]): without it, and without a `tau*`
    /// the theorem makes sufficient, no guarantee is known for the law, and
    /// the timing cannot be blamed for a set it left.
    pub region_nonempty: bool,
}

impl Premise {
    /// The premises of `scn`.
    pub fn of(scn: &Scenario) -> Premise {
        Premise {
            region: verifier(scn),
            theorem_sufficient: theorem_sufficient(scn) != Some(false),
            region_nonempty: some_timing_verified(scn),
        }
    }

    /// No verified region, the theorem taken as stated (tests, benches, a
    /// user's law: its declared `tau*`, if any, is its guarantee).
    pub fn theorem_only() -> Premise {
        Premise {
            region: None,
            theorem_sufficient: true,
            region_nonempty: false,
        }
    }

    /// Whether a guarantee is known for `scn`'s law: a `tau*` the theorem
    /// makes sufficient (or a declared one), or a timing that keeps every
    /// set for every admissible plant.
    pub fn guarantee_known(&self, scn: &Scenario) -> bool {
        (scn.tau_star().is_some() && self.theorem_sufficient) || self.region_nonempty
    }
}

/// Whether some timing keeps every set (Div 4, Div 3 u Div 4, the barrier)
/// of `scn`'s law for every admissible plant of its bounds: each exact
/// zero-delay limit (every `x_0` of Assumption 4, closed form, cheap) is
/// above zero. A saturated linear law whose `|u|` at a set's bound is below
/// `dbar` keeps it under no timing at all (samg1's bounds with `k = 300`:
/// `|u| = 3 < 4.4` at `|x| = eps`), so a set it leaves is the law's doing.
pub fn some_timing_verified(scn: &Scenario) -> bool {
    let Some(c1) = scn.c1 else {
        return false;
    };
    let b = scn.bounds;
    let Ok(p) = Problem::new(scn.law, scn.eps, c1, b.g1, b.g2, b.dbar, scn.safe_command) else {
        return false;
    };
    tauguard_verify::period_limits(&p).is_ok_and(|limits| limits.iter().all(|l| l.lower > 0.0))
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

/// `timing.csv` rows that do not agree with one another: the file was cut
/// or edited, and what it measured cannot be judged.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("timing.csv, the row of sample {k}: {what}: the records were cut or edited")]
pub struct Inconsistent {
    /// The sample index of the row.
    pub k: u64,
    /// What disagrees.
    pub what: String,
}

/// Measure a run's timing from its `timing.csv` rows: each command's
/// delay, hold and period recomputed from the steps (`effect - sample`,
/// the next command's effect and sample), never read from the columns
/// that state them, and the rows checked against one another: the
/// sample indices rise, each hold ends where the next command took effect
/// (a missing row breaks that chain), the stated delay, hold, period and
/// age are the recomputed ones, and the last command is the one the run
/// ended with.
pub fn measure(rows: &[crate::rows::TimingRow]) -> Result<Measured, Inconsistent> {
    use crate::rows::Status;
    use tauguard_core::monitor::{Applied, Interval};
    let cmds: Vec<&crate::rows::TimingRow> = rows
        .iter()
        .filter(|r| matches!(r.status, Status::Applied | Status::Final))
        .collect();
    let bad = |k: u64, what: String| Err(Inconsistent { k, what });
    let mut intervals = Vec::with_capacity(cmds.len());
    for (i, r) in cmds.iter().enumerate() {
        let next = cmds.get(i + 1);
        let Some(delay) = r.effect_step.checked_sub(r.state_step) else {
            return bad(
                r.k,
                format!(
                    "effect_step {} is before state_step {}",
                    r.effect_step, r.state_step
                ),
            );
        };
        if r.actuation_steps != delay {
            return bad(
                r.k,
                format!(
                    "the delay columns say {} steps, effect_step - state_step = {delay}",
                    r.actuation_steps
                ),
            );
        }
        match (r.status, next) {
            (Status::Final, Some(n)) => {
                return bad(r.k, format!("a final row followed by sample {}'s", n.k))
            }
            (Status::Applied, None) => {
                return bad(r.k, "the last command's row is not `final`".into())
            }
            (_, Some(n)) if n.k <= r.k => {
                return bad(n.k, format!("sample {} follows sample {}", n.k, r.k))
            }
            _ => {}
        }
        let end = next.map_or(r.effect_step.saturating_add(r.hold_steps), |n| {
            n.effect_step
        });
        let iv = Interval {
            cmd: Applied {
                k: Some(r.k),
                sample_step: r.state_step,
                effect_step: r.effect_step,
            },
            end_step: end,
            next_sample_step: next.map(|n| n.state_step),
        };
        if end < r.effect_step || iv.hold() != r.hold_steps {
            return bad(
                r.k,
                format!(
                    "hold_steps {} but the next command took effect {} steps later",
                    r.hold_steps,
                    end as i128 - r.effect_step as i128
                ),
            );
        }
        // Schema 1 wrote neither period nor age.
        let schema2 = r.period_steps != 0 || r.age_steps != 0;
        if schema2 && (iv.period() != r.period_steps || iv.age() != r.age_steps) {
            return bad(
                r.k,
                format!(
                    "period_steps {} and age_steps {}, the steps say {} and {}",
                    r.period_steps,
                    r.age_steps,
                    iv.period(),
                    iv.age()
                ),
            );
        }
        intervals.push(iv);
    }
    let mut timing_box: Option<TimingBox> = None;
    for iv in &intervals {
        match &mut timing_box {
            None => timing_box = Some(TimingBox::first(iv)),
            Some(b) => {
                b.add(iv);
            }
        }
    }
    let mut periods: Vec<u64> = intervals
        .iter()
        .filter(|i| !i.cut())
        .map(Interval::period)
        .collect();
    let mut delays: Vec<u64> = intervals.iter().map(Interval::delay).collect();
    periods.sort_unstable();
    delays.sort_unstable();
    Ok(Measured {
        commands: intervals.len() as u64,
        timing_box,
        period_p50_p99: (pct(&periods, 0.5), pct(&periods, 0.99)),
        delay_p50_p99: (pct(&delays, 0.5), pct(&delays, 0.99)),
        hold_max: intervals.iter().map(Interval::hold).max().unwrap_or(0),
    })
}

/// What a scenario's guarantee says of a measured timing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Judged {
    /// The theorem's bound, when `c1` is known.
    pub tau_star: Option<f64>,
    /// Every hold below `tau*` and no delay (whether or not `tau*` is
    /// sufficient: see `theorem_sufficient`).
    pub inside_theorem: bool,
    /// Whether `tau*` keeps the sets for the scenario's law and bounds:
    /// the theorem counts only where it does.
    pub theorem_sufficient: bool,
    /// The box inside the verified region (`None`: no region known).
    pub inside_verified: Option<bool>,
}

impl Judged {
    /// Whether the machine held the scenario's timing (inside a premise
    /// that counts: the theorem where `tau*` is sufficient, or the region).
    pub fn held(&self) -> bool {
        (self.inside_theorem && self.theorem_sufficient) || self.inside_verified == Some(true)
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
        theorem_sufficient: theorem_sufficient(scn) != Some(false),
        inside_verified,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rows::{Status, TimingRow};

    /// The rows a plant writes for commands sampled at `states`, taking
    /// effect at `effects`, the last cut by the end at `end`.
    fn rows(states: &[u64], effects: &[u64], end: u64) -> Vec<TimingRow> {
        use tauguard_core::monitor::{Applied, Interval};
        (0..states.len())
            .map(|i| {
                let last = i + 1 == states.len();
                let iv = Interval {
                    cmd: Applied {
                        k: Some(i as u64),
                        sample_step: states[i],
                        effect_step: effects[i],
                    },
                    end_step: if last { end } else { effects[i + 1] },
                    next_sample_step: (!last).then(|| states[i + 1]),
                };
                TimingRow::of(&iv, 1e-6, 0, 0)
            })
            .collect()
    }

    #[test]
    fn measured_timing_is_recomputed_from_the_steps_and_edits_are_refused() {
        let good = rows(&[0, 100, 200, 300], &[20, 120, 220, 320], 399);
        let m = measure(&good).unwrap();
        let b = m.timing_box.unwrap();
        // The cut last interval (age 99) is explained by the delays.
        assert_eq!((b.period_min, b.period_max, b.delay_max), (100, 100, 20));
        assert_eq!((m.commands, m.hold_max), (4, 100));
        // Both delay columns zeroed.
        let mut r = good.clone();
        r.iter_mut().for_each(|r| r.actuation_steps = 0);
        let e = measure(&r).unwrap_err();
        assert!(e.what.contains("effect_step - state_step = 20"), "{e}");
        // A row deleted from the middle, or from the end.
        for drop in [1, 3] {
            let mut r = good.clone();
            r.remove(drop);
            assert!(measure(&r).is_err(), "row {drop} deleted");
        }
        // Indices out of order.
        let mut r = good.clone();
        r[2].k = 0;
        assert!(measure(&r).is_err());
        // Superseded and watchdog rows are not commands in force.
        let mut r = good.clone();
        r.insert(
            2,
            TimingRow {
                status: Status::Watchdog,
                ..good[2]
            },
        );
        assert_eq!(measure(&r).unwrap(), m);
    }

    #[test]
    fn a_weak_linear_law_keeps_no_set_under_any_timing() {
        let scn = |k: &str| {
            let text = crate::scenario::BUILTIN
                .iter()
                .find(|(n, _)| *n == "samg1")
                .unwrap()
                .1
                .replace("law = \"bfa\"", &format!("law = \"linear\"\nk = {k}"));
            Scenario::parse(&text, "samg1").unwrap()
        };
        // |u| = 300 eps = 3 < dbar = 4.4 at the barrier: no guarantee.
        assert!(!some_timing_verified(&scn("300.0")));
        assert!(!Premise::of(&scn("300.0")).guarantee_known(&scn("300.0")));
        // Saturated at c1 = 5 > dbar at every bound: some timing keeps all.
        assert!(some_timing_verified(&scn("2000.0")));
    }
}
