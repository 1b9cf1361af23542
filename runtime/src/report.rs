//! The run's report: the loop summary every mode computes the same way, the
//! verdict in one vocabulary for every mode, and the typed `summary.json`
//! ([`RunReport`]) that `report`, `replay`, `check --from` and the printer
//! read back as structs.

use serde::{Deserialize, Serialize};

use crate::control::{Law, LawConfig};
use crate::invariance::{InvarianceWatch, Level};
use crate::rows::{Classification, Component, SampleRecord};
use crate::scenario::{LawKind, Scenario};
use tauguard_core::monitor::{HoldCounts, TheoremBreak, TimingBox};

/// Statistics that may leave the floats (a command of 1e300 squares to
/// inf, a state that diverged is inf or NaN), in a form that reads back:
/// JSON has no inf or NaN, and serde_json writes them as `null`, which a
/// float cannot read; the report of such a run was unreadable and its
/// launcher judged what it could not read. A finite value is a number as
/// before; `inf`, `-inf` and `NaN` are those strings; `null` (an older
/// file's) reads as NaN.
pub mod nonfinite {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Text {
        Number(f64),
        Word(String),
        Null(()),
    }

    fn from_text<E: serde::de::Error>(t: Text) -> Result<f64, E> {
        match t {
            Text::Number(x) => Ok(x),
            Text::Null(()) => Ok(f64::NAN),
            Text::Word(w) => match w.as_str() {
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                "NaN" => Ok(f64::NAN),
                _ => Err(E::custom(format!(
                    "{w:?} is not a number, inf, -inf or NaN"
                ))),
            },
        }
    }

    /// Write `x`: a number, or its name when it is not finite.
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if *x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    /// Read what [`serialize`] wrote.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        from_text(Text::deserialize(d)?)
    }

    /// The same for an optional value (`null` is none).
    pub mod option {
        use super::{from_text, Text};
        use serde::{Deserialize, Deserializer, Serializer};

        /// Write `x`: none as `null`, else as [`super::serialize`].
        pub fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
            match x {
                None => s.serialize_none(),
                Some(v) => super::serialize(v, s),
            }
        }

        /// Read what [`serialize`] wrote.
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
            match Option::<Text>::deserialize(d)? {
                None | Some(Text::Null(())) => Ok(None),
                Some(t) => from_text(t).map(Some),
            }
        }
    }
}

/// How a run was executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunMode {
    /// The in-process engine (`tauguard sim`).
    Sim,
    /// Two processes, the plant as time master.
    Lockstep,
    /// Two free-running processes.
    Realtime,
    /// A realtime run's recorded timing re-run in process.
    Replay,
}

impl RunMode {
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            RunMode::Sim => "sim",
            RunMode::Lockstep => "lockstep",
            RunMode::Realtime => "realtime",
            RunMode::Replay => "replay",
        }
    }
}

impl std::fmt::Display for RunMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `{k, t}` of an event at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleEvent {
    /// Sample index.
    pub k: u64,
    /// Time, seconds.
    pub t: f64,
}

/// `{step, t}` of an event at a plant step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepEvent {
    /// Plant step.
    pub step: u64,
    /// Time, seconds.
    pub t: f64,
}

/// Excursion counts per level.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Excursions {
    /// Out of the barrier.
    pub barrier: u64,
    /// Out of Div 3 u Div 4.
    pub div34: Option<u64>,
    /// Out of Div 4.
    pub final_set: Option<u64>,
}

/// What the control loop did, the same fields in every mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// How the loop was run.
    pub mode: RunMode,
    /// The control law the controller ran: a built-in law's name, or
    /// `external (undeclared)` for a controller process of the user's
    /// (`--controller-command`, `[controller] command`), which tauguard
    /// cannot see computing the scenario's law.
    pub law: RunLaw,
    /// Barrier half-width.
    pub eps: f64,
    /// Sampling period.
    pub tau: f64,
    /// `tau*`, when `c1` is known.
    pub tau_star: Option<f64>,
    /// `tau / tau*`.
    pub tau_over_tau_star: Option<f64>,
    /// `c1/(c1+1) eps`.
    pub div34_bound: Option<f64>,
    /// `dbar/(1+dbar) eps`.
    pub final_set_bound: Option<f64>,
    /// Largest `|x|` over every plant step.
    #[serde(with = "nonfinite")]
    pub max_abs_x: f64,
    /// Largest `|u_k|`.
    #[serde(with = "nonfinite")]
    pub max_abs_u: f64,
    /// Time average of `|u(t)|` (the held signal).
    #[serde(with = "nonfinite")]
    pub mean_abs_u: f64,
    /// Root mean square of `u(t)` (the held signal).
    #[serde(with = "nonfinite")]
    pub rms_u: f64,
    /// Largest law gain `k(x_k)` (BFA: `1/(eps - |x_k|)`) over samples.
    #[serde(with = "nonfinite::option", default)]
    pub max_gain: Option<f64>,
    /// First sample inside Div 3 u Div 4.
    pub first_entry_div34: Option<SampleEvent>,
    /// A plant step after that entry left Div 3 u Div 4.
    pub left_div34_after_entry: bool,
    /// First sample inside Div 4.
    pub first_entry_final_set: Option<SampleEvent>,
    /// A plant step after that entry left Div 4.
    pub left_final_set_after_entry: bool,
    /// First plant step with `|x| >= eps` after the state was inside.
    pub left_barrier: Option<StepEvent>,
    /// Excursions (entries into the outside) per level after entry.
    pub excursions: Excursions,
    /// Hold intervals against tau*, 1.1 tau and 2 tau, and the delays.
    pub holds: HoldCounts,
    /// Samples per division (Div 1..4), when the divisions are known.
    pub samples_per_division: Option<[u64; 4]>,
    /// Plant steps with a NaN or infinite state.
    pub non_finite_steps: u64,
    /// Final state.
    #[serde(with = "nonfinite")]
    pub final_x: f64,
    /// Commands applied (rows of `samples.csv`).
    pub samples: u64,
    /// Plant steps integrated.
    pub plant_steps: u64,
    /// Wall-clock time of the loop, seconds.
    pub wall_seconds: f64,
    /// Plant steps per wall second.
    pub steps_per_second: f64,
    /// Simulated time covered, seconds.
    pub simulated_seconds: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// The scenario's warnings.
    pub warnings: Vec<String>,
}

impl Summary {
    /// Whether no set the state had entered was left at any plant step.
    pub fn sets_kept(&self) -> bool {
        self.left_barrier.is_none()
            && !self.left_div34_after_entry
            && !self.left_final_set_after_entry
    }
}

/// Sample statistics, fed in sample order.
#[derive(Debug, Clone)]
pub struct SampleStats {
    law: Law,
    divisions: Option<crate::theory::Divisions>,
    tau: f64,
    max_abs_u: f64,
    sum_abs_u: f64,
    sum_u2: f64,
    steps: u64,
    max_gain: Option<f64>,
    per_div: [u64; 4],
    samples: u64,
}

impl SampleStats {
    /// Statistics for `scn`.
    pub fn new(scn: &Scenario) -> Self {
        SampleStats {
            law: Law(scn.law),
            divisions: scn.divisions(),
            tau: scn.tau,
            max_abs_u: 0.0,
            sum_abs_u: 0.0,
            sum_u2: 0.0,
            steps: 0,
            max_gain: None,
            per_div: [0; 4],
            samples: 0,
        }
    }

    /// Add one sample.
    pub fn add(&mut self, r: &SampleRecord) {
        let w = r.steps as f64;
        self.max_abs_u = self.max_abs_u.max(r.u.abs());
        self.sum_abs_u += r.u.abs() * w;
        self.sum_u2 += r.u * r.u * w;
        self.steps += r.steps;
        if let Some(g) = self.law.gain(r.x) {
            self.max_gain = Some(self.max_gain.map_or(g, |m: f64| m.max(g)));
        }
        if let Some(d) = self.divisions {
            self.per_div[d.classify(r.x).number() as usize - 1] += 1;
        }
        self.samples += 1;
    }

    /// Build the summary from these statistics and the per-step watch.
    #[allow(clippy::too_many_arguments)]
    pub fn summarize(
        &self,
        scn: &Scenario,
        mode: RunMode,
        watch: &InvarianceWatch,
        holds: HoldCounts,
        final_x: f64,
        plant_steps: u64,
        wall_seconds: f64,
    ) -> Summary {
        let steps = self.steps.max(1) as f64;
        let at = |l: &crate::invariance::LevelWatch| {
            l.entered_at_sample.map(|k| SampleEvent {
                k,
                t: l.entered_at_time.unwrap_or(k as f64 * self.tau),
            })
        };
        let level = |l| watch.level(l);
        let tau_star = scn.tau_star();
        Summary {
            scenario: scn.name.clone(),
            mode,
            law: if scn.controller_command.is_some() {
                RunLaw::External
            } else {
                RunLaw::Builtin(law_kind(&self.law.0))
            },
            eps: scn.eps,
            tau: scn.tau,
            tau_star,
            tau_over_tau_star: tau_star.map(|ts| scn.tau / ts),
            div34_bound: self.divisions.map(|d| d.div34_bound),
            final_set_bound: self.divisions.map(|d| d.final_set_bound),
            max_abs_x: watch.max_abs_x,
            max_abs_u: self.max_abs_u,
            mean_abs_u: self.sum_abs_u / steps,
            rms_u: (self.sum_u2 / steps).sqrt(),
            // The built-in law's gain at the samples says nothing of what
            // an external controller computed.
            max_gain: self.max_gain.filter(|_| scn.controller_command.is_none()),
            first_entry_div34: level(Level::Div34).and_then(at),
            left_div34_after_entry: level(Level::Div34).is_some_and(|l| l.excursions > 0),
            first_entry_final_set: level(Level::FinalSet).and_then(at),
            left_final_set_after_entry: level(Level::FinalSet).is_some_and(|l| l.excursions > 0),
            left_barrier: level(Level::Barrier)
                .and_then(|l| l.first_exit_step)
                .map(|n| StepEvent {
                    step: n,
                    t: n as f64 * scn.plant.h,
                }),
            excursions: Excursions {
                barrier: level(Level::Barrier).map_or(0, |l| l.excursions),
                div34: level(Level::Div34).map(|l| l.excursions),
                final_set: level(Level::FinalSet).map(|l| l.excursions),
            },
            holds,
            samples_per_division: self.divisions.map(|_| self.per_div),
            non_finite_steps: watch.non_finite_steps,
            final_x,
            samples: self.samples,
            plant_steps,
            wall_seconds,
            steps_per_second: plant_steps as f64 / wall_seconds.max(1e-9),
            simulated_seconds: plant_steps as f64 * scn.plant.h,
            realtime_factor: plant_steps as f64 * scn.plant.h / wall_seconds.max(1e-9),
            warnings: scn.warnings.clone(),
        }
    }
}

/// The law a run's controller ran, as far as tauguard knows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunLaw {
    /// One of tauguard's laws, computed by tauguard's controller.
    Builtin(LawKind),
    /// A controller process of the user's: the law it computes is its own
    /// (it declared none), whatever `controller.law` says.
    External,
}

impl RunLaw {
    /// Its name in `summary.json` and the verdict line.
    pub fn name(self) -> &'static str {
        match self {
            RunLaw::Builtin(k) => k.name(),
            RunLaw::External => "external (undeclared)",
        }
    }
}

impl std::fmt::Display for RunLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for RunLaw {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for RunLaw {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        [LawKind::Bfa, LawKind::Bfsat, LawKind::Linear]
            .into_iter()
            .find(|k| k.name() == name)
            .map(RunLaw::Builtin)
            .or((name == RunLaw::External.name()).then_some(RunLaw::External))
            .ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "law {name:?}: not bfa, bfsat, linear or {:?}",
                    RunLaw::External.name()
                ))
            })
    }
}

/// The kind of a law's configuration.
pub fn law_kind(law: &LawConfig) -> LawKind {
    match law {
        LawConfig::Bfa { .. } => LawKind::Bfa,
        LawConfig::Bfsat { .. } => LawKind::Bfsat,
        LawConfig::Linear { .. } => LawKind::Linear,
    }
}

/// The verdicts a run can get (see README, "What a run tells you").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerdictKind {
    /// Every set was kept, and the timing was inside the theorem (every
    /// hold below `tau*`, no input delay, `tau*` sufficient for the law).
    Held,
    /// The sets were kept; the timing was outside the theorem but inside
    /// the region verified for every admissible plant.
    HeldVerified,
    /// The sets were kept, but the timing was outside both, or no
    /// guarantee is known for the law: no guarantee covered the run.
    HeldNoGuarantee,
    /// A set was left after the timing had left the theorem and the
    /// verified region (or while the safe command held before a delayed
    /// first command): fix the timing.
    ViolatedAssumptionBroken,
    /// A set was left by tauguard's own simulated plant, whose `g` and
    /// `delta` stay inside the declared bounds by construction, with the
    /// timing inside a premise or a law with no known guarantee; or the
    /// controller sent commands the plant could not apply (not finite, an
    /// echo of a step never published): the controller's failure.
    ViolatedController,
    /// A set was left by a plant side whose bounds tauguard cannot see (a
    /// driver, another program, hardware) with the timing inside a premise
    /// or a law with no known guarantee: the plant breaks the scenario's
    /// bounds, or (where the line says so) the cause is undecided.
    ViolatedModelError,
    /// The run's own report could not be read (the plant died, or wrote
    /// what does not read back): what its records hold is told, nothing
    /// is judged.
    NotJudged,
}

impl VerdictKind {
    /// Its name as the verdict line starts.
    pub fn label(self) -> &'static str {
        match self {
            VerdictKind::Held => "HELD",
            VerdictKind::HeldVerified => "HELD (verified)",
            VerdictKind::HeldNoGuarantee => "HELD (no guarantee)",
            VerdictKind::ViolatedAssumptionBroken => "VIOLATED (assumption broken)",
            VerdictKind::ViolatedController => "VIOLATED (controller)",
            VerdictKind::ViolatedModelError => "VIOLATED (model error)",
            VerdictKind::NotJudged => "NOT JUDGED",
        }
    }

    /// Whether `--check` passes it.
    pub fn passes(self) -> bool {
        matches!(self, VerdictKind::Held | VerdictKind::HeldVerified)
    }

    /// Every verdict, for the README's list and its test.
    pub const ALL: [VerdictKind; 7] = [
        VerdictKind::Held,
        VerdictKind::HeldVerified,
        VerdictKind::HeldNoGuarantee,
        VerdictKind::ViolatedAssumptionBroken,
        VerdictKind::ViolatedController,
        VerdictKind::ViolatedModelError,
        VerdictKind::NotJudged,
    ];
}

/// Whether tauguard can see the plant side keep its declared bounds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantBounds {
    /// tauguard's own simulated plant: its `g` and `delta` stay inside the
    /// scenario's declared bounds by construction (validation holds the
    /// model's inside them), so a set left where a guarantee covered the
    /// timing is not the plant's doing.
    Kept,
    /// A plant side whose bounds tauguard cannot see: a `[driver]`,
    /// `--plant-command`, a Python plant, a user's model, hardware.
    #[default]
    Unseen,
}

/// The first time the state left a set it had entered.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SetExit {
    /// The set (the outermost one left).
    pub level: Level,
    /// Plant step.
    pub step: u64,
    /// Time, s.
    pub t: f64,
}

/// Against what a premise broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Against {
    /// The theorem: zero delay and every hold below `tau*`.
    Theorem,
    /// The region verified for every admissible plant.
    VerifiedRegion,
}

/// A sample whose timing broke a premise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PremiseBreak {
    /// Which premise.
    pub against: Against,
    /// Sample index (`None`: the safe command held from the start).
    pub k: Option<u64>,
    /// Period (hold, with zero delay) or delay.
    pub component: Component,
    /// Its value, plant steps.
    pub steps: u64,
    /// Its value, seconds.
    pub seconds: f64,
}

impl PremiseBreak {
    /// The theorem break the monitor found, in seconds of plant `h`.
    pub fn theorem(b: TheoremBreak, h: f64) -> Self {
        PremiseBreak {
            against: Against::Theorem,
            k: b.k,
            component: b.component,
            steps: b.steps,
            seconds: b.steps as f64 * h,
        }
    }

    fn describe(&self) -> String {
        let who = self.k.map_or(
            "the safe command before the first sample".to_string(),
            |k| format!("sample {k}"),
        );
        let what = match self.component {
            Component::Delay => "input delay",
            Component::Period => match self.against {
                Against::Theorem => "hold",
                Against::VerifiedRegion => "period",
            },
        };
        format!(
            "{who}: {what} {} steps ({:.2} us)",
            self.steps,
            self.seconds * 1e6
        )
    }
}

/// The verdict of a run, the same vocabulary in every mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Which of the seven.
    pub kind: VerdictKind,
    /// The first exit from a set (for the VIOLATED kinds).
    pub first_exit: Option<SetExit>,
    /// The first sample that broke the theorem's premise, if any.
    pub theorem: Option<PremiseBreak>,
    /// The first sample that took the timing out of the verified region,
    /// if a region was verified and the timing left it.
    pub verified_region: Option<PremiseBreak>,
    /// Whether a verified region was available to judge the timing.
    pub region_known: bool,
    /// The run's timing box, steps (periods and delays of every command).
    pub timing_box: Option<TimingBox>,
    /// Whether the plant side's bounds were tauguard's to see.
    #[serde(default)]
    pub plant: PlantBounds,
    /// Whether a guarantee is known for the law (a sufficient `tau*`, or a
    /// timing verified to keep every set).
    #[serde(default)]
    pub guarantee_known: bool,
    /// The one line a user reads.
    pub line: String,
}

/// How the first exit from a set is classified (the excursions' own
/// classification, [`Classification`]), and where it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstExit {
    /// The exit.
    pub exit: SetExit,
    /// Its classification.
    pub class: Classification,
    /// It came while the safe command held before the first command took
    /// effect (`[0, e_0)`).
    pub before_first_command: bool,
}

/// What the verdict is made of.
#[derive(Debug, Clone, Copy)]
pub struct VerdictInputs<'a> {
    /// The loop summary.
    pub summary: &'a Summary,
    /// The first exit from a set, if any, classified.
    pub first_exit: Option<FirstExit>,
    /// The first theorem break.
    pub theorem: Option<PremiseBreak>,
    /// The first verified-region break (when a region is known).
    pub verified_region: Option<PremiseBreak>,
    /// Whether a verified region is known.
    pub region_known: bool,
    /// Whether the theorem's `tau*` keeps Div 4 for the scenario's bounds.
    pub theorem_sufficient: bool,
    /// Whether a guarantee is known for the law
    /// ([`crate::premise::Premise::guarantee_known`]).
    pub guarantee_known: bool,
    /// Whether the plant side's bounds are tauguard's to see.
    pub plant: PlantBounds,
    /// What the plant did with the commands (the non-finite ones and the
    /// echoes of steps never published are the controller's faults).
    pub commands: Counters,
    /// The run's timing box.
    pub timing_box: Option<TimingBox>,
    /// Plant step `h`.
    pub h: f64,
}

/// The verdict's account of the timing against the theorem.
fn theorem_text(v: &VerdictInputs<'_>) -> String {
    match (&v.theorem, v.summary.tau_star) {
        (_, None) => "no tau* (no c1): no theorem to hold the timing against".to_string(),
        (None, Some(ts)) if v.theorem_sufficient => format!(
            "timing inside the theorem: every hold below tau* = {:.2} us, no input delay",
            ts * 1e6
        ),
        (None, Some(ts)) => format!(
            "every hold below tau* = {:.2} us with no input delay, but tau* does not keep Div 4 for this law and these bounds (the theorem counts only where it does: docs/THEORY.md)",
            ts * 1e6
        ),
        (Some(b), Some(ts)) => format!(
            "timing outside the theorem (tau* = {:.2} us, zero delay) from {}",
            ts * 1e6,
            b.describe()
        ),
    }
}

/// The verdict's account of the timing against the verified region.
fn region_text(v: &VerdictInputs<'_>) -> String {
    let box_text = v.timing_box.map_or(String::new(), |b| {
        let us = |steps: u64| steps as f64 * v.h * 1e6;
        format!(
            " (period {:.2}..{:.2} us, delay {:.2}..{:.2} us)",
            us(b.period_min.min(b.period_max)),
            us(b.period_max),
            us(b.delay_min),
            us(b.delay_max)
        )
    });
    if !v.region_known {
        "no verified region for this scenario".to_string()
    } else if let Some(b) = &v.verified_region {
        format!("timing outside the verified region from {}", b.describe())
    } else {
        format!("timing inside the verified region{box_text}")
    }
}

/// The premise the timing was inside at the first exit, as a clause.
fn inside_text(v: &VerdictInputs<'_>) -> String {
    let inside_theorem =
        v.theorem.is_none() && v.summary.tau_star.is_some() && v.theorem_sufficient;
    if inside_theorem {
        theorem_text(v)
    } else {
        let b = v.timing_box.map_or(String::new(), |b| {
            let us = |steps: u64| steps as f64 * v.h * 1e6;
            format!(
                " (period up to {:.2} us, delay up to {:.2} us)",
                us(b.period_max),
                us(b.delay_max)
            )
        });
        format!("timing inside the verified region until then{b}")
    }
}

/// The law, as the line names it.
fn law_text(s: &Summary) -> String {
    format!("law {}", s.law.name())
}

/// The controller's faults the plant counted, as a clause (empty: none).
fn faults_text(c: &Counters) -> Option<String> {
    let mut parts = Vec::new();
    if c.non_finite_commands > 0 {
        parts.push(format!(
            "{} commands that were not finite (never applied: the safe command held instead)",
            c.non_finite_commands
        ));
    }
    if c.unpublished_echoes > 0 {
        parts.push(format!(
            "{} commands echoing a plant step the plant never published (refused)",
            c.unpublished_echoes
        ));
    }
    (!parts.is_empty()).then(|| format!("the controller sent {}", parts.join(" and ")))
}

/// The verdict's account of the first set left.
fn exit_text(e: SetExit) -> String {
    let what = if e.level == Level::Barrier {
        "LEFT THE BARRIER |x| < eps".to_string()
    } else {
        format!("left {}", level_text(e.level))
    };
    format!("the state {what} at t = {:.6} s (step {})", e.t, e.step)
}

/// The verdict's account of the sets kept.
fn kept_text(s: &Summary) -> String {
    match (s.first_entry_final_set, s.first_entry_div34) {
        (Some(e), _) if e.k == 0 => {
            "the state stayed in the final set (Div 4) at every plant step".to_string()
        }
        (Some(e), _) => format!(
            "the state entered the final set (Div 4) at t = {:.6} s and stayed, at every plant step",
            e.t
        ),
        (None, Some(e)) => format!(
            "the state entered Div 3 u Div 4 at t = {:.6} s and stayed, at every plant step",
            e.t
        ),
        (None, None) if s.div34_bound.is_some() => {
            "the state never reached Div 3 u Div 4 and left no set it had entered".to_string()
        }
        (None, None) => "the state stayed inside the barrier at every plant step".to_string(),
    }
}

fn level_text(l: Level) -> &'static str {
    match l {
        Level::Barrier => "the barrier |x| < eps",
        Level::Div34 => "Div 3 u Div 4",
        Level::FinalSet => "the final set Div 4",
    }
}

/// How to tell the law from the plant side when both remain possible.
const DECIDE: &str = "to decide, run the same controller against tauguard's simulated plant with these bounds (`tauguard sim`, or `tauguard run` without the [driver] or --plant-command): a set left there is the controller's, a set kept there points at this plant side";

impl Verdict {
    /// Judge a run.
    ///
    /// | sets | evidence | verdict |
    /// |---|---|---|
    /// | kept | timing inside the theorem (`tau*` sufficient) | `HELD` |
    /// | kept | inside the verified region | `HELD (verified)` |
    /// | kept | outside both, or no guarantee known for the law | `HELD (no guarantee)` |
    /// | left | the controller sent non-finite commands or unpublished echoes | `VIOLATED (controller)` |
    /// | left | the timing had left every premise of a law with a guarantee (or a delayed first command) | `VIOLATED (assumption broken)` |
    /// | left | inside a premise, or no guarantee known; tauguard's simulated plant | `VIOLATED (controller)` |
    /// | left | inside a premise, or no guarantee known; a plant side whose bounds are unseen | `VIOLATED (model error)` |
    pub fn judge(v: VerdictInputs<'_>) -> Verdict {
        let s = v.summary;
        let inside_theorem = v.theorem.is_none() && s.tau_star.is_some() && v.theorem_sufficient;
        let inside_region = v.region_known && v.verified_region.is_none();
        // The timing did what the theorem asks, but its tau* is not
        // sufficient for this law and these bounds, and no verified region
        // covers the timing: the law's claim is what failed.
        let claim_failed =
            v.theorem.is_none() && s.tau_star.is_some() && !v.theorem_sufficient && !inside_region;
        let faults = faults_text(&v.commands);
        let kind = match (s.sets_kept(), v.first_exit) {
            (true, _) if !v.guarantee_known => VerdictKind::HeldNoGuarantee,
            (true, _) if inside_theorem => VerdictKind::Held,
            (true, _) if inside_region => VerdictKind::HeldVerified,
            (true, _) => VerdictKind::HeldNoGuarantee,
            (false, _) if faults.is_some() => VerdictKind::ViolatedController,
            (false, Some(e)) => match e.class {
                Classification::AssumptionBroken => VerdictKind::ViolatedAssumptionBroken,
                Classification::Controller => VerdictKind::ViolatedController,
                Classification::ModelError => VerdictKind::ViolatedModelError,
            },
            // A set left with no excursion classified (a report that lost
            // them): the party as the evidence of the plant side points.
            (false, None) => match v.plant {
                PlantBounds::Kept => VerdictKind::ViolatedController,
                PlantBounds::Unseen => VerdictKind::ViolatedModelError,
            },
        };
        let (theorem_text, region_text) = (theorem_text(&v), region_text(&v));
        let exit = v
            .first_exit
            .map(|e| exit_text(e.exit))
            .unwrap_or_else(|| "the state left a set it had entered".to_string());
        let kept = kept_text(s);
        let law = law_text(s);
        let no_guarantee = format!(
            "no guarantee known for this law ({law}: tau* does not cover it and no timing keeps every set for every admissible plant)"
        );
        let label = kind.label();
        let mut line = match kind {
            VerdictKind::Held => format!("{label}: {kept}; {theorem_text}"),
            VerdictKind::HeldVerified => {
                format!("{label}: {kept}; {theorem_text}, but {region_text}")
            }
            VerdictKind::HeldNoGuarantee if !v.guarantee_known => format!(
                "{label}: {kept}, but {no_guarantee}: judged on its sets alone; {theorem_text}; {region_text}"
            ),
            VerdictKind::HeldNoGuarantee => format!(
                "{label}: {kept}, but no guarantee covered the run: {theorem_text}; {region_text}: cut the delay and jitter (rt knobs, cores, actuation) or tau"
            ),
            VerdictKind::ViolatedAssumptionBroken
                if v.first_exit.is_some_and(|e| e.before_first_command) =>
            {
                format!(
                    "{label}: {exit}, while the safe command held before the first command took effect: the input delay's doing (the theorem's u_0 acts from t = 0); {theorem_text}; {region_text}: cut the delay, or start from a state the safe command keeps inside for that long (tauguard verify)"
                )
            }
            VerdictKind::ViolatedAssumptionBroken => format!(
                "{label}: {exit}; before it, {theorem_text}; {region_text}: fix the timing (tau, delay, rt setup), not the controller"
            ),
            VerdictKind::ViolatedController => match &faults {
                Some(f) => format!("{label}: {exit}; {f}: fix the controller ({law})"),
                None if !v.guarantee_known => format!(
                    "{label}: {exit}; {no_guarantee}: the plant stayed inside its declared bounds (tauguard's simulated plant), so the law did not keep the set under this timing ({theorem_text}; {region_text})"
                ),
                None if claim_failed => format!(
                    "{label}: {exit}; the plant stayed inside its declared bounds (tauguard's simulated plant), and {theorem_text}: the {law}'s claim tau < tau* does not keep the set here (choose tau below the exact limit: tauguard check, tauguard verify)"
                ),
                None => format!(
                    "{label}: {exit}; the plant stayed inside its declared bounds (tauguard's simulated plant), and the {}: the commands did not keep a set the {law}'s guarantee covers (a controller that does not compute the declared law)",
                    inside_text(&v)
                ),
            },
            VerdictKind::ViolatedModelError if claim_failed => format!(
                "{label}: {exit}; cause undecided: {theorem_text}, and this plant side's bounds (dbar, g1, g2) are not tauguard's to see, so either the {law}'s claim tau < tau* fails for these bounds or the plant breaks them; {DECIDE}"
            ),
            VerdictKind::ViolatedModelError if !v.guarantee_known => format!(
                "{label}: {exit}; cause undecided: {no_guarantee}, and this plant side's bounds (dbar, g1, g2) are not tauguard's to see, so either the law does not keep the set or the plant breaks the bounds; {DECIDE}"
            ),
            VerdictKind::ViolatedModelError => format!(
                "{label}: {exit} although the {}: the {law}'s guarantee covers every plant inside the scenario's bounds, so this plant side (whose bounds tauguard cannot see) breaks them (dbar, g1, g2), unless the controller does not compute the declared law; {DECIDE}",
                inside_text(&v)
            ),
            VerdictKind::NotJudged => format!("{label}: {kept}"),
        };
        if kind != VerdictKind::ViolatedController {
            if let Some(f) = faults {
                line = format!("{line}; note: {f}");
            }
        }
        Verdict {
            kind,
            first_exit: v.first_exit.map(|e| e.exit),
            theorem: v.theorem,
            verified_region: v.verified_region,
            region_known: v.region_known,
            timing_box: v.timing_box,
            plant: v.plant,
            guarantee_known: v.guarantee_known,
            line,
        }
    }

    /// The verdict of a run whose own report could not be read: never a
    /// HELD; the line tells `why` and what the recorded samples show.
    pub fn not_judged(s: &Summary, why: &str) -> Verdict {
        let shown = if s.sets_kept() {
            format!(
                "the recorded samples stayed inside every set they had entered (max |x_k| = {:e}), but no plant step between them was watched",
                s.max_abs_x
            )
        } else {
            let at = s.left_barrier.map_or(String::new(), |e| {
                format!(" (it LEFT THE BARRIER |x| < eps by t = {:.6} s)", e.t)
            });
            format!(
                "the recorded samples show the state left a set it had entered{at}, max |x_k| = {:e}",
                s.max_abs_x
            )
        };
        Verdict {
            kind: VerdictKind::NotJudged,
            first_exit: None,
            theorem: None,
            verified_region: None,
            region_known: false,
            timing_box: None,
            plant: PlantBounds::Unseen,
            guarantee_known: false,
            line: format!("{}: {why}: {shown}", VerdictKind::NotJudged.label()),
        }
    }
}

/// Counts of what the plant did with the commands it received.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Commands that were not finite: never applied; the safe command instead.
    pub non_finite_commands: u64,
    /// Commands repeating the sample index of one already received (dropped).
    pub duplicate_commands: u64,
    /// Commands older than one already received (dropped).
    pub out_of_order_commands: u64,
    /// Commands with a sample index the lockstep plant did not ask for.
    pub unexpected_commands: u64,
    /// Commands that arrived together with a newer one and never drove a step.
    pub superseded: u64,
    /// Commands whose k was not the previous one + 1.
    pub k_gaps: u64,
    /// Deadline actuation: commands that arrived after their effect step and
    /// were applied on arrival.
    pub late_commands: u64,
    /// Commands discarded by an injected drop fault.
    pub dropped_by_faults: u64,
    /// Samples with an injected fault.
    pub faults_injected: u64,
    /// Commands carrying another run's tag (not this run's controller):
    /// refused, never applied.
    #[serde(default)]
    pub foreign_commands: u64,
    /// Commands echoing a plant step later than any the plant had
    /// published (realtime): refused, never applied; their delay would
    /// have been computed from a sample that never was.
    #[serde(default)]
    pub unpublished_echoes: u64,
}

/// The watchdog's record (realtime).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Watchdog {
    /// Periods without a command after which the safe command is applied.
    pub periods: u64,
    /// The safe command.
    pub safe_command: f64,
    /// Times it engaged.
    pub engaged: u64,
    /// Times a command arrived again after it had engaged.
    pub resumed: u64,
    /// Plant step of the first engagement.
    pub first_engaged_step: Option<u64>,
    /// Plant steps spent under the safe command.
    pub steps_in_safe_state: u64,
}

/// Excursions by classification.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExcursionCounts {
    /// After the timing had left the premises.
    pub assumption_broken: u64,
    /// With the timing inside a premise (or a law without a known
    /// guarantee), on a plant side whose bounds tauguard cannot see.
    pub model_error: u64,
    /// The same on tauguard's own simulated plant: the controller's.
    #[serde(default)]
    pub controller: u64,
}

/// Catch-up accounting.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CatchUp {
    /// Steps that ran more than one h after they were due.
    pub late_steps: u64,
    /// Largest lateness of a step, ns.
    pub max_deficit_ns: u64,
    /// Separate episodes of lateness.
    pub episodes: u64,
}

/// The costs as percentile tables.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CostTables {
    /// Catch-up accounting.
    pub catch_up: CatchUp,
    /// One plant step, ns.
    pub step_cost_ns: crate::histo::Percentiles,
    /// Share of the step budget h a median / p99 step used.
    pub step_budget_use: (f64, f64),
    /// The steps that applied a command, ns.
    pub command_step_cost_ns: crate::histo::Percentiles,
    /// One publication, ns.
    pub publish_cost_ns: crate::histo::Percentiles,
    /// The controller's warm-up command came (see `msg::CMD_WARMUP`).
    #[serde(default)]
    pub warmed_up: bool,
}

/// What the plant process adds to its report: its costs, its real-time
/// setup and how its records went.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct PlantSide {
    /// Lockstep: publish of `x_k` to receipt of `u_k`.
    pub handshake_rtt_ns: Option<crate::histo::Percentiles>,
    /// Realtime: catch-up and the costs of a step.
    pub costs: Option<CostTables>,
    /// Realtime: the controller said it ended before the plant did.
    #[serde(default)]
    pub controller_done: bool,
    /// Each record file's writer: rows written and dropped.
    pub recorders: crate::records::WriterStats,
    /// The real-time setup certificate (realtime).
    pub certificate: Option<crate::timing::rt::Certificate>,
    /// Core pinning.
    pub pin: Option<crate::timing::PinOutcome>,
    /// Stale iceoryx2 nodes removed at start.
    pub stale_nodes_removed: usize,
    /// CLOCK_MONOTONIC of step 0, ns (realtime).
    pub t0_ns: u64,
    /// Process id.
    pub pid: u32,
    /// Extra histograms for `plant.hlog` (not in the JSON).
    #[serde(skip)]
    pub hlog: Vec<(String, crate::histo::NsHistogram)>,
}

/// What the controller process reports (`controller.json`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ControllerSide {
    /// Samples answered (lockstep) or sent (realtime).
    pub samples: u64,
    /// Whether the run ended by the plant's final message.
    pub completed: bool,
    /// How its loop ended.
    #[serde(flatten)]
    pub ending: Option<crate::outcome::Ending>,
    /// States that were not finite: the law was not evaluated; the safe
    /// command was sent.
    pub non_finite_states: u64,
    /// Lockstep: receipt of `x_k` to publication of `u_k`.
    pub compute_ns: Option<crate::histo::Percentiles>,
    /// Realtime: period, wake-up latency, staleness, compute; overruns.
    pub monitor: Option<crate::monitor::TickTables>,
    /// Realtime: the wait strategy (with its margin).
    pub wait: Option<crate::timing::wait::WaitStrategy>,
    /// Realtime: whether the margin was calibrated at start.
    #[serde(default)]
    pub margin_calibrated: bool,
    /// Realtime: the overrun policy.
    pub overrun: Option<crate::scenario::OverrunPolicy>,
    /// Realtime: ticks that published nothing (the plant's state was stale).
    #[serde(default)]
    pub stale_skipped: u64,
    /// Realtime: deadline actuation samples that arrived too late to act on.
    #[serde(default)]
    pub samples_missed: u64,
    /// Realtime: the `controller.csv` writer.
    pub recorder: Option<crate::records::writer::RecorderStats>,
    /// Realtime: the real-time setup certificate.
    pub certificate: Option<crate::timing::rt::Certificate>,
    /// Core pinning.
    pub pin: Option<crate::timing::PinOutcome>,
    /// Process id.
    pub pid: u32,
}

/// How the two processes of a launched run ended (the launcher's view).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Processes {
    /// The plant side.
    pub plant: ProcessOutcome,
    /// The controller side.
    pub controller: ProcessOutcome,
    /// The process that failed first, if one did.
    pub first_failure: Option<Role>,
}

/// What the records of a run hold when its plant died before reporting.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Recorded {
    /// Rows of `samples.csv`.
    pub samples: u64,
    /// The last sample index.
    pub last_k: Option<u64>,
    /// Its time.
    pub last_t: Option<f64>,
    /// Largest `|x_k|` at the samples.
    #[serde(with = "nonfinite")]
    pub max_abs_x_at_samples: f64,
}

/// `summary.json`: the same shape in every mode. `plant.json` is the plant
/// process's own, without `processes` and `controller`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunReport {
    /// Records schema ([`crate::rows::RECORDS_SCHEMA`]).
    pub schema: u32,
    /// The loop summary.
    #[serde(flatten)]
    pub summary: Summary,
    /// The verdict.
    pub verdict: Verdict,
    /// The verdict line as printed: with how the run fell short of its end
    /// and the watchdog's engagements ([`RunReport::compose_line`]).
    #[serde(default)]
    pub verdict_line: String,
    /// How the plant's loop ended.
    pub ending: crate::outcome::Ending,
    /// Whether the run went to its end with every process and report.
    pub complete: bool,
    /// Whether the run was interrupted (a signal, or a peer that stopped it).
    pub interrupted: bool,
    /// The timing of every command (percentiles and counts).
    pub timing: crate::monitor::TimingTables,
    /// What the plant did with the commands.
    pub commands: Counters,
    /// Excursions by classification.
    pub excursion_classes: ExcursionCounts,
    /// The watchdog.
    pub watchdog: Watchdog,
    /// The run id of a launched run.
    pub run_id: Option<String>,
    /// How the processes ended.
    pub processes: Option<Processes>,
    /// The plant process's costs and setup.
    pub plant: Option<PlantSide>,
    /// The controller process's report.
    pub controller: Option<ControllerSide>,
    /// When the plant died before its report: what its records hold.
    pub recorded: Option<Recorded>,
    /// Where, when, by what and from what the run was made (the command a
    /// user typed writes it; a plant process writes its own).
    #[serde(default)]
    pub provenance: Option<Provenance>,
    /// What tauguard's observer of the wire judged (launched runs).
    #[serde(default)]
    pub observer: Option<ObserverSide>,
}

/// Where, when and by what a run was made, and from which scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Records schema ([`crate::rows::RECORDS_SCHEMA`]).
    pub schema: u32,
    /// The tool's version (Cargo package version).
    pub tool_version: String,
    /// The git commit the tool was built from (`unknown` outside a checkout).
    pub git_commit: String,
    /// Host name.
    pub host: String,
    /// Kernel release and version string (`uname -r`, `uname -v`).
    pub kernel: String,
    /// CPU model (`/proc/cpuinfo`).
    pub cpu_model: String,
    /// The kernel's preemption model: `PREEMPT_RT`, `PREEMPT_DYNAMIC`
    /// (with the mode in force when readable), `PREEMPT`, or `none`.
    pub preemption: String,
    /// Start of the run, UTC, RFC 3339.
    pub started_utc: String,
    /// The full command line.
    pub command_line: Vec<String>,
    /// The effective scenario (after `--set` and `--duration`), as the
    /// TOML table `scenario.toml` holds.
    pub scenario: serde_json::Value,
}

fn first_line(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}

/// RFC 3339 UTC of a time since the epoch (civil-from-days, proleptic
/// Gregorian).
pub fn utc_rfc3339(t: std::time::SystemTime) -> String {
    let d = t.duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs() as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60,
        d.subsec_millis()
    )
}

/// The tool (version, commit) this process names in its provenance
/// ([`Provenance::set_tool`]).
static TOOL: std::sync::OnceLock<(&'static str, &'static str)> = std::sync::OnceLock::new();

impl Provenance {
    /// Name the tool this process is (its version and the git commit it
    /// was built from), for [`Provenance::of_this_process`]: the binary's
    /// edge calls it once (the runtime does not know the commit).
    pub fn set_tool(version: &'static str, git_commit: &'static str) {
        let _ = TOOL.set((version, git_commit));
    }

    /// [`Provenance::collect`] with the tool [`Provenance::set_tool`]
    /// named (else the runtime's version and an `unknown` commit): what a
    /// process of a run writes in its own report, so a folder of a run
    /// started by hand, or of one host of a cross-host run, says where,
    /// when and by what it was made.
    pub fn of_this_process(scn: &Scenario, start: std::time::SystemTime) -> Provenance {
        let (v, c) = TOOL
            .get()
            .copied()
            .unwrap_or((env!("CARGO_PKG_VERSION"), "unknown"));
        Provenance::collect(v, c, scn, start)
    }

    /// The provenance of a run of `scn` started at `start` by this process,
    /// built from `tool_version` and `git_commit` (the binary's).
    pub fn collect(
        tool_version: &str,
        git_commit: &str,
        scn: &Scenario,
        start: std::time::SystemTime,
    ) -> Provenance {
        let version = first_line("/proc/sys/kernel/version").unwrap_or_default();
        let release = first_line("/proc/sys/kernel/osrelease").unwrap_or_else(|| "unknown".into());
        let preemption = if first_line("/sys/kernel/realtime").as_deref() == Some("1")
            || version.contains("PREEMPT_RT")
        {
            "PREEMPT_RT".to_string()
        } else if version.contains("PREEMPT_DYNAMIC") {
            // The mode in force, where debugfs shows it: "none voluntary (full)".
            match first_line("/sys/kernel/debug/sched/preempt").and_then(|m| {
                m.split('(')
                    .nth(1)
                    .and_then(|r| r.split(')').next())
                    .map(str::to_string)
            }) {
                Some(mode) => format!("PREEMPT_DYNAMIC ({mode})"),
                None => "PREEMPT_DYNAMIC".to_string(),
            }
        } else if version.contains("PREEMPT") {
            "PREEMPT".to_string()
        } else {
            "none".to_string()
        };
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Provenance {
            schema: crate::rows::RECORDS_SCHEMA,
            tool_version: tool_version.to_string(),
            git_commit: git_commit.to_string(),
            host: first_line("/proc/sys/kernel/hostname").unwrap_or_else(|| "unknown".into()),
            kernel: format!("{release} {version}").trim().to_string(),
            cpu_model,
            preemption,
            started_utc: utc_rfc3339(start),
            command_line: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
            scenario: serde_json::to_value(&scn.file).unwrap_or(serde_json::Value::Null),
        }
    }
}

/// Which process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The plant side (or the hardware driver that replaces it).
    Plant,
    /// The controller side.
    Controller,
}

impl Role {
    /// Its name in file names and messages.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }
}

/// How a process ended.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ProcessOutcome {
    /// Its role.
    pub role: Role,
    /// Process id.
    pub pid: u32,
    /// Exit code, when it exited.
    pub code: Option<i32>,
    /// Signal that ended it, when one did.
    pub signal: Option<i32>,
    /// Whether the launcher had to kill it (it outlived its peer's failure
    /// by more than the bound).
    pub killed_by_launcher: bool,
    /// Wall seconds from start to end.
    pub wall_seconds: f64,
    /// One line: how it ended.
    pub how: String,
}

impl ProcessOutcome {
    /// Exited with code 0.
    pub fn ok(&self) -> bool {
        self.code == Some(0)
    }
}

/// What the observer counted of the wire itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeedCounts {
    /// Interval reports of this run taken.
    pub reports: u64,
    /// Reports that did not start where the previous one ended (reports
    /// lost on the feed, or a plant side that does not report every
    /// command's interval).
    pub gaps: u64,
    /// Reports of another run, refused.
    pub foreign: u64,
    /// Reports after the last one (the plant side said the run ended).
    pub after_end: u64,
    /// Commands of this run seen on the command service.
    pub commands: u64,
    /// Commands of another run seen there.
    pub foreign_commands: u64,
    /// Commands that were not finite.
    pub non_finite_commands: u64,
    /// Intervals in which the watchdog's safe command took over.
    pub watchdog_intervals: u64,
}

/// What tauguard's observer judged from the plant side's feed and the
/// commands, whoever wrote the plant side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObserverSide {
    /// Its verdict.
    pub verdict: VerdictKind,
    /// Whether the run's report is the observer's (the plant side wrote
    /// none, as a driver that records nothing).
    pub judged: bool,
    /// Whether it agrees with the plant side's own verdict (kind, first
    /// exit, premise breaks and timing box); none when there was none.
    pub agrees: Option<bool>,
    /// What it counted of the wire.
    pub feed: FeedCounts,
}

impl RunReport {
    /// The verdict line as printed.
    pub fn verdict_line(&self) -> &str {
        &self.verdict_line
    }

    /// Set [`RunReport::verdict_line`] from the verdict, the ending and the
    /// watchdog (after any of them changed).
    pub fn compose_line(&mut self) {
        self.verdict_line = self.composed();
    }

    fn composed(&self) -> String {
        let mut line = self.verdict.line.clone();
        if self.watchdog.engaged > 0 {
            line = format!(
                "{line}; WATCHDOG engaged {} time(s): the safe command u = {} was held for {} steps",
                self.watchdog.engaged, self.watchdog.safe_command, self.watchdog.steps_in_safe_state
            );
        }
        match (&self.ending.interrupted, &self.ending.failure) {
            (Some(i), _) => format!(
                "INTERRUPTED ({}) at sample {} (step {}): {line}",
                i.by.name(),
                i.at_sample.map_or("-".into(), |k| k.to_string()),
                i.at_step
            ),
            (None, Some(f)) => format!("INCOMPLETE ({f}): {line}"),
            (None, None) if !self.complete => format!("INCOMPLETE: {line}"),
            _ => line,
        }
    }

    /// Whether `--check` passes the run: complete, and HELD or HELD (verified).
    pub fn passes(&self) -> bool {
        self.complete && self.verdict.kind.passes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// samg1 cut to 0.01 s, run in process: a real summary to judge.
    fn summary() -> Summary {
        let text = crate::scenario::BUILTIN
            .iter()
            .find(|(n, _)| *n == "samg1")
            .unwrap()
            .1
            .replace("duration = 5.0", "duration = 0.01");
        let scn = Scenario::parse(&text, "samg1").unwrap();
        crate::engine::run_in_process(&scn, |_| {})
            .result
            .summary
            .clone()
    }

    fn inputs(s: &Summary) -> VerdictInputs<'_> {
        VerdictInputs {
            summary: s,
            first_exit: None,
            theorem: None,
            verified_region: None,
            region_known: true,
            theorem_sufficient: true,
            guarantee_known: true,
            plant: PlantBounds::Kept,
            commands: Counters::default(),
            timing_box: None,
            h: 1e-6,
        }
    }

    fn left(s: &mut Summary) -> FirstExit {
        let exit = SetExit {
            level: Level::Barrier,
            step: 1569,
            t: 1.569e-3,
        };
        s.left_barrier = Some(StepEvent {
            step: exit.step,
            t: exit.t,
        });
        FirstExit {
            exit,
            class: Classification::Controller,
            before_first_command: false,
        }
    }

    #[test]
    fn the_party_blamed_is_the_one_the_evidence_points_to() {
        let mut s = summary();
        assert_eq!(Verdict::judge(inputs(&s)).kind, VerdictKind::Held);
        let e = left(&mut s);
        let judge = |class, plant, guarantee_known, commands| {
            Verdict::judge(VerdictInputs {
                first_exit: Some(FirstExit { class, ..e }),
                plant,
                guarantee_known,
                commands,
                ..inputs(&s)
            })
        };
        let none = Counters::default();
        let v = judge(Classification::Controller, PlantBounds::Kept, true, none);
        assert_eq!(v.kind, VerdictKind::ViolatedController);
        assert!(v
            .line
            .contains("the plant stayed inside its declared bounds"));
        assert!(v.line.contains("law bfa"), "{}", v.line);
        let v = judge(Classification::ModelError, PlantBounds::Unseen, true, none);
        assert_eq!(v.kind, VerdictKind::ViolatedModelError);
        assert!(v.line.contains("breaks them"), "{}", v.line);
        assert!(!v.line.contains("although the outside"), "{}", v.line);
        // No guarantee: never "fix the timing", never the plant without
        // evidence.
        let v = judge(Classification::ModelError, PlantBounds::Unseen, false, none);
        assert_eq!(v.kind, VerdictKind::ViolatedModelError);
        assert!(v.line.contains("cause undecided"), "{}", v.line);
        assert!(v.line.contains("no guarantee known for this law"));
        let v = judge(Classification::Controller, PlantBounds::Kept, false, none);
        assert!(v.line.contains("no guarantee known for this law"));
        assert!(!v.line.contains("fix the timing") && !v.line.contains("breaks"));
        // Commands the plant could not apply are the controller's, whatever
        // the plant side and the timing.
        let nan = Counters {
            non_finite_commands: 362,
            ..Counters::default()
        };
        for class in [Classification::AssumptionBroken, Classification::ModelError] {
            let v = judge(class, PlantBounds::Unseen, true, nan);
            assert_eq!(v.kind, VerdictKind::ViolatedController, "{}", v.line);
            assert!(v.line.contains("362 commands that were not finite"));
        }
        let v = judge(
            Classification::AssumptionBroken,
            PlantBounds::Kept,
            true,
            none,
        );
        assert_eq!(v.kind, VerdictKind::ViolatedAssumptionBroken);
        assert!(v.line.contains("fix the timing"));
    }

    #[test]
    fn a_law_without_a_known_guarantee_that_kept_its_sets_is_held_with_no_guarantee() {
        let s = summary();
        let v = Verdict::judge(VerdictInputs {
            guarantee_known: false,
            ..inputs(&s)
        });
        assert_eq!(v.kind, VerdictKind::HeldNoGuarantee);
        assert!(v.line.contains("no guarantee known for this law"));
        assert!(!v.line.contains("cut the delay"), "{}", v.line);
    }

    #[test]
    fn a_report_that_could_not_be_read_is_never_held() {
        let mut s = summary();
        let v = Verdict::not_judged(&s, "the plant's report could not be read");
        assert_eq!(v.kind, VerdictKind::NotJudged);
        assert!(!v.kind.passes());
        assert!(v.line.starts_with("NOT JUDGED: "), "{}", v.line);
        left(&mut s);
        s.max_abs_x = 6.7e299;
        let v = Verdict::not_judged(&s, "why");
        assert!(v.line.contains("LEFT THE BARRIER"), "{}", v.line);
        assert!(!v.line.contains("HELD"), "{}", v.line);
    }

    #[test]
    fn non_finite_statistics_read_back() {
        #[derive(Serialize, Deserialize)]
        struct T {
            #[serde(with = "nonfinite")]
            x: f64,
            #[serde(with = "nonfinite::option", default)]
            o: Option<f64>,
        }
        for x in [
            f64::INFINITY,
            f64::NEG_INFINITY,
            1.5,
            0.1 + 0.2,
            -0.0,
            6.7e299,
        ] {
            let text = serde_json::to_string(&T { x, o: Some(x) }).unwrap();
            let back: T = serde_json::from_str(&text).unwrap();
            assert_eq!(back.x.to_bits(), x.to_bits(), "{text}");
            assert_eq!(back.o.map(f64::to_bits), Some(x.to_bits()), "{text}");
        }
        let text = serde_json::to_string(&T {
            x: f64::NAN,
            o: None,
        })
        .unwrap();
        assert_eq!(text, r#"{"x":"NaN","o":null}"#);
        let back: T = serde_json::from_str(&text).unwrap();
        assert!(back.x.is_nan() && back.o.is_none());
        // What serde_json wrote before for inf reads as NaN, not an error.
        let back: T = serde_json::from_str(r#"{"x":null,"o":3}"#).unwrap();
        assert!(back.x.is_nan());
        assert_eq!(back.o, Some(3.0));
        assert!(serde_json::from_str::<T>(r#"{"x":"lots"}"#).is_err());
    }
}
