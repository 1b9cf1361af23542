//! The runtime's side of timing-fault injection: the scenario's
//! `[faults]` rules checked field by field, and the `faults.csv` row of
//! every fault injected. The plan itself (a pure function of seed and k)
//! is in the core crate.

pub use tauguard_core::faults::{FaultPlan, FaultRule, FaultsSection, SampleFaults};

/// The rules' problems, as (field, value, rule).
pub fn check(faults: &FaultsSection) -> Vec<(String, String, String)> {
    let mut bad = Vec::new();
    let rules = [
        ("stretch", faults.stretch, true),
        ("delay", faults.delay, true),
        ("drop", faults.drop, false),
        ("duplicate", faults.duplicate, false),
        ("reorder", faults.reorder, false),
    ];
    for (name, rule, sized) in rules {
        let Some(r) = rule else { continue };
        let f = |x: &str| format!("faults.{name}.{x}");
        match (r.probability, r.every) {
            (Some(_), Some(_)) => bad.push((
                f("every"),
                format!("{:?}", r.every),
                "give either probability or every, not both".into(),
            )),
            (None, None) => bad.push((
                format!("faults.{name}"),
                "{}".into(),
                "needs probability (0..=1) or every (>= 1)".into(),
            )),
            (Some(p), None) if !(0.0..=1.0).contains(&p) => {
                bad.push((f("probability"), p.to_string(), "must be in 0..=1".into()))
            }
            (None, Some(0)) => bad.push((f("every"), "0".into(), "must be >= 1".into())),
            _ => {}
        }
        match (sized, r.by) {
            (true, None) => bad.push((
                f("by"),
                "(missing)".into(),
                "is required: the size as a fraction of tau*".into(),
            )),
            (true, Some(b)) if !(b.is_finite() && b >= 0.0) => bad.push((
                f("by"),
                b.to_string(),
                "must be a finite number >= 0 (a fraction of tau*)".into(),
            )),
            (false, Some(b)) => bad.push((f("by"), b.to_string(), format!("{name} has no size"))),
            _ => {}
        }
        if let (Some(lo), Some(hi)) = (r.by, r.by_max) {
            if !(hi.is_finite() && hi >= lo) {
                bad.push((
                    f("by_max"),
                    hi.to_string(),
                    format!("must be a finite number >= by = {lo}"),
                ));
            }
        }
    }
    bad
}

/// One `faults.csv` row: a fault injected at sample k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRow {
    /// Sample index.
    pub k: u64,
    /// Plant step of the sample.
    pub step: u64,
    /// The faults.
    pub faults: SampleFaults,
}

/// Header of `faults.csv`.
pub const FAULTS_HEADER: &str = "k,step,stretch_steps,delay_steps,drop,duplicate,reorder";

impl FaultRow {
    /// Append the row.
    pub fn write_row(&self, out: &mut String) {
        use std::fmt::Write;
        let f = &self.faults;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{}",
            self.k, self.step, f.stretch_steps, f.delay_steps, f.drop, f.duplicate, f.reorder
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_are_checked_by_field() {
        let good = FaultsSection {
            stretch: Some(FaultRule {
                every: Some(10),
                by: Some(0.5),
                ..Default::default()
            }),
            ..Default::default()
        };
        assert!(check(&good).is_empty());
        let bad = FaultsSection {
            drop: Some(FaultRule {
                probability: Some(1.5),
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(check(&bad)[0].0, "faults.drop.probability");
    }
}
