//! The judgement of a run from what its monitor saw: every excursion
//! classified against the theorem and the verified region, and the verdict.
//! Written once, for the plant loop and for the observer of the wire.

use crate::invariance::Level;
use crate::premise::Premise;
use crate::report::{
    Against, Counters, ExcursionCounts, FirstExit, PlantBounds, PremiseBreak, SetExit, Summary,
    Verdict, VerdictInputs,
};
use crate::rows::{Classification, Component, ExcursionRow};
use crate::Scenario;
use tauguard_core::monitor::{TimingBox, TimingMonitor};

/// At most this many excursions are kept for `excursions.csv`; the counts
/// go on.
pub const EXCURSIONS_KEPT: usize = 100_000;

/// An excursion as the monitor saw it when it started; classified when the
/// run is judged.
#[derive(Debug, Clone, Copy)]
pub struct Seen {
    /// The row, not yet classified.
    pub row: ExcursionRow,
    /// The timing box then, the interval in force included.
    pub timing_box: Option<TimingBox>,
    /// The safe command was in force since step 0: no command had taken
    /// effect yet.
    pub before_first_command: bool,
}

impl Seen {
    /// The excursion of `level` starting at `step` with sliding variable
    /// `x`, as `mon` stands at that step.
    pub fn at(mon: &TimingMonitor, h: f64, step: u64, level: Level, x: f64) -> Seen {
        let b = mon.timing_box();
        Seen {
            row: ExcursionRow {
                step,
                t: step as f64 * h,
                level,
                x,
                classification: Classification::AssumptionBroken,
                open_hold_steps: mon.open_hold(step),
                open_age_steps: mon.open_age(step),
                theorem_break: mon.theorem_break().map(|t| (t.k, t.component)),
                period_max_steps: b.map_or(0, |b| b.period_max),
                delay_max_steps: b.map_or(0, |b| b.delay_max),
            },
            timing_box: mon.open_box(step),
            before_first_command: mon.current().k.is_none(),
        }
    }
}

/// Whether box `a` lies inside box `b`.
fn inside(a: &TimingBox, b: &TimingBox) -> bool {
    a.period_min >= b.period_min
        && a.period_max <= b.period_max
        && a.delay_min >= b.delay_min
        && a.delay_max <= b.delay_max
}

/// What the judgement gives.
pub struct Judgement {
    /// The excursions, classified.
    pub excursions: Vec<ExcursionRow>,
    /// Their counts by classification.
    pub counts: ExcursionCounts,
    /// The verdict.
    pub verdict: Verdict,
}

/// The verified region over a run's timing boxes. The box only grows, so
/// the first box of the history the region does not contain splits it in
/// two; a box inside the last verified one is verified, one holding the
/// first unverified one is not (the region is a down-set of boxes), and
/// only the rest is asked.
struct Region<'a> {
    verifier: Option<&'a dyn Fn(&TimingBox) -> bool>,
    box_history: &'a [(u64, TimingBox)],
    split: Option<usize>,
    last_ok: Option<TimingBox>,
    first_bad: Option<TimingBox>,
}

impl<'a> Region<'a> {
    fn new(
        verifier: Option<&'a dyn Fn(&TimingBox) -> bool>,
        box_history: &'a [(u64, TimingBox)],
        final_box: Option<TimingBox>,
    ) -> Self {
        let split = match (verifier, final_box) {
            (Some(v), Some(b)) if !v(&b) => Some(box_history.partition_point(|(_, b)| v(b))),
            _ => None,
        };
        let last_ok = split
            .and_then(|i| i.checked_sub(1))
            .map(|i| box_history[i].1);
        let first_bad = split.and_then(|i| box_history.get(i)).map(|e| e.1);
        Region {
            verifier,
            box_history,
            split,
            last_ok,
            first_bad,
        }
    }

    /// Whether the region holds the box `b`.
    fn verified(&self, b: &Option<TimingBox>) -> bool {
        match (self.verifier, b) {
            (Some(v), Some(b)) => {
                if self.split.is_none() || self.last_ok.is_some_and(|ok| inside(b, &ok)) {
                    true
                } else if self.first_bad.is_some_and(|bad| inside(&bad, b)) {
                    false
                } else {
                    v(b)
                }
            }
            _ => false,
        }
    }

    /// Where the run left the region, and by which component: the delay
    /// broke it when the same periods with the delays before it (none, at
    /// first) are verified.
    fn left(&self, h: f64) -> Option<PremiseBreak> {
        let (v, i) = (self.verifier?, self.split?);
        let &(k, b) = self.box_history.get(i)?;
        let before = self.last_ok.map_or((0, 0), |p| (p.delay_min, p.delay_max));
        let same_periods = TimingBox {
            delay_min: before.0.min(b.delay_min),
            delay_max: before.1.min(b.delay_max),
            ..b
        };
        let (component, steps) = if v(&same_periods) {
            (Component::Delay, b.delay_max)
        } else {
            (Component::Period, b.period_max)
        };
        Some(PremiseBreak {
            against: Against::VerifiedRegion,
            k: Some(k),
            component,
            steps,
            seconds: steps as f64 * h,
        })
    }
}

/// What an excursion is judged with besides the timing.
#[derive(Debug, Clone, Copy)]
struct Blame {
    /// Whether there is a theorem to hold the timing against (`tau*`
    /// known). Where its `tau*` is not sufficient, timing inside its
    /// premise that still leaves a set is the law's claim failing, not the
    /// timing: the excursion is judged as one inside a premise.
    tau_star_known: bool,
    /// Whether any guarantee is known for the law.
    guarantee_known: bool,
    /// Whether the plant side keeps its bounds where tauguard sees it.
    plant: PlantBounds,
}

/// Classify the excursions `seen`. Outside every premise of a law that has
/// a guarantee: the timing's (assumption broken). Inside one, or for a law
/// with no known guarantee: the controller's on tauguard's own simulated
/// plant, a model error on a plant side whose bounds tauguard cannot see.
/// Inside the theorem's premise (every hold below `tau*`, no delay) counts
/// even where `tau*` is not sufficient: the timing then did what the law's
/// claim asks, and the claim is what failed.
///
/// An excursion while the safe command held from step 0 (before the first
/// command took effect) is never inside the theorem, whose `u_0` acts from
/// `t = 0`: the first command's delay is then the premise that broke,
/// unless the region verified the first command's own timing box (which
/// covers the safe command's interval from this `x0`).
fn classify(
    seen: &[Seen],
    blame: Blame,
    region: &Region<'_>,
    first_box: Option<TimingBox>,
) -> (Vec<ExcursionRow>, ExcursionCounts) {
    let mut counts = ExcursionCounts::default();
    let mut excursions = Vec::with_capacity(seen.len());
    let inside_class = match blame.plant {
        PlantBounds::Kept => Classification::Controller,
        PlantBounds::Unseen => Classification::ModelError,
    };
    for s in seen {
        let mut row = s.row;
        let inside = if s.before_first_command {
            region.verified(&first_box)
        } else {
            (blame.tau_star_known && row.theorem_break.is_none()) || region.verified(&s.timing_box)
        };
        row.classification = if inside || !blame.guarantee_known {
            inside_class
        } else {
            Classification::AssumptionBroken
        };
        match row.classification {
            Classification::AssumptionBroken => counts.assumption_broken += 1,
            Classification::ModelError => counts.model_error += 1,
            Classification::Controller => counts.controller += 1,
        }
        excursions.push(row);
    }
    (excursions, counts)
}

/// What the plant side showed besides the timing: whether its bounds are
/// tauguard's to see, and what it did with the commands.
#[derive(Debug, Clone, Copy)]
pub struct Evidence {
    /// The plant side.
    pub plant: PlantBounds,
    /// The commands (non-finite ones, echoes of steps never published).
    pub commands: Counters,
}

/// Judge a finished run: `mon` closed its last interval, `box_history` is
/// (k, box) each time the timing box grew, `seen` the excursions in order.
pub fn judge(
    scn: &Scenario,
    premise: &Premise,
    mon: &TimingMonitor,
    box_history: &[(u64, TimingBox)],
    seen: &[Seen],
    summary: &Summary,
    evidence: Evidence,
) -> Judgement {
    let verifier = premise.region.as_deref();
    let h = scn.plant.h;
    let final_box = mon.timing_box();
    let region = Region::new(verifier, box_history, final_box);
    let guarantee_known = premise.guarantee_known(scn);
    let blame = Blame {
        tau_star_known: scn.tau_star().is_some(),
        guarantee_known,
        plant: evidence.plant,
    };
    let first_box = box_history.first().map(|e| e.1);
    let (excursions, counts) = classify(seen, blame, &region, first_box);
    // The first exit: the outermost set left, at its first exit step
    // (`excursions` is `seen` classified, in the same order).
    let first =
        (0..excursions.len()).min_by_key(|&i| (excursions[i].level as u8, excursions[i].step));
    let verdict = Verdict::judge(VerdictInputs {
        summary,
        first_exit: first.map(|i| {
            let e = &excursions[i];
            FirstExit {
                exit: SetExit {
                    level: e.level,
                    step: e.step,
                    t: e.t,
                },
                class: e.classification,
                before_first_command: seen[i].before_first_command,
            }
        }),
        theorem: mon.theorem_break().map(|b| PremiseBreak::theorem(b, h)),
        verified_region: region.left(h),
        region_known: verifier.is_some(),
        theorem_sufficient: premise.theorem_sufficient,
        guarantee_known,
        plant: evidence.plant,
        commands: evidence.commands,
        timing_box: final_box,
        h,
    });
    Judgement {
        excursions,
        counts,
        verdict,
    }
}
