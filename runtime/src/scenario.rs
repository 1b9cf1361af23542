//! Scenario files: the TOML format (serde), and its validation into a
//! [`Scenario`] whose every value obeys its rule. Each rejected value gets a
//! [`FieldError`] naming the field, the value, the rule and, where the paper
//! is the source, the assumption it breaks.

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::control::LawConfig;
use crate::plant::{DisturbanceModel, GainModel, Integrator, PaperModel};
use crate::theory::{self, Divisions};
use crate::timing::rt::RtKnobs;
use crate::timing::wait::WaitKind;

/// The shipped scenarios (`scenarios/*.toml`), built in.
pub const BUILTIN: [(&str, &str); 8] = [
    ("samg1", include_str!("../../scenarios/samg1.toml")),
    ("samg1-rt", include_str!("../../scenarios/samg1-rt.toml")),
    (
        "tau-star-insufficient",
        include_str!("../../scenarios/tau-star-insufficient.toml"),
    ),
    ("pert", include_str!("../../scenarios/pert.toml")),
    ("lvb-bfa", include_str!("../../scenarios/lvb-bfa.toml")),
    (
        "lvb-linear",
        include_str!("../../scenarios/lvb-linear.toml"),
    ),
    ("ic-0.201", include_str!("../../scenarios/ic-0.201.toml")),
    ("ic-201", include_str!("../../scenarios/ic-201.toml")),
];

/// The longest scenario name: run folders are `<name>-<time>-<pid>` and
/// run ids keep 24 characters of it; 64 keeps every file name far below
/// the file system's 255.
pub const MAX_NAME_LEN: usize = 64;

/// The most plant steps a duration (and `tau*`) may span.
pub const MAX_STEPS: f64 = 1e13;

/// Default plant step: the paper's 1 us.
pub const DEFAULT_H: f64 = 1e-6;
/// Default number of points kept in `trajectory.csv`.
pub const DEFAULT_TRAJECTORY_POINTS: u64 = 20_000;

/// The scenario file as written (TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name, used in run folder names.
    pub name: String,
    /// One line on what the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Simulated duration, seconds.
    pub duration: f64,
    /// The controller side.
    pub controller: ControllerSection,
    /// The plant side.
    pub plant: PlantSection,
    /// Declared bounds for the theory; default: the plant model's own.
    #[serde(default)]
    pub bounds: BoundsSection,
    /// What the run writes.
    #[serde(default)]
    pub output: OutputSection,
    /// Injected timing faults (lockstep), seeded.
    #[serde(default)]
    pub faults: crate::faults::FaultsSection,
    /// An external plant-side process (a hardware driver) and its own
    /// settings: `command` (program) and `args`, the rest is the driver's
    /// to read and validate.
    #[serde(default)]
    pub driver: Option<toml::Table>,
}

/// Which control law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// `u = -x/(eps - |x|)`.
    Bfa,
    /// Saturated outside Div 3 u Div 4, BFA inside.
    Bfsat,
    /// `sat_c1(-k x)`.
    Linear,
}

impl LawKind {
    /// Its name as scenarios write it.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Bfa => "bfa",
            LawKind::Bfsat => "bfsat",
            LawKind::Linear => "linear",
        }
    }
}

impl fmt::Display for LawKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// Control law.
    pub law: LawKind,
    /// Barrier half-width `eps`.
    pub eps: f64,
    /// Sampling period `tau`, seconds.
    pub tau: f64,
    /// Actuator capacity `c1` (Assumption 3); needed by bfsat and linear,
    /// and for `tau*` and the divisions.
    #[serde(default)]
    pub c1: Option<f64>,
    /// Linear gain; default `(c1+1)/eps`, the paper's choice.
    #[serde(default)]
    pub k: Option<f64>,
    /// CPU core to pin the controller to.
    #[serde(default)]
    pub core: Option<usize>,
    /// Realtime: how to wait for each deadline (default hybrid).
    #[serde(default)]
    pub wait: WaitKind,
    /// Realtime, hybrid wait: spin margin before each deadline, us
    /// (default: calibrated at start from the machine's sleep overshoot).
    #[serde(default)]
    pub hybrid_margin_us: Option<f64>,
    /// Realtime: what to do after a missed period (default skip).
    #[serde(default)]
    pub overrun: OverrunPolicy,
    /// Realtime setup knobs of the controller process.
    #[serde(default)]
    pub rt: RtKnobs,
    /// An external controller process to start instead of the built-in one
    /// (its program; docs/CONTROLLER.md is its side of the wire).
    #[serde(default)]
    pub command: Option<String>,
    /// Its arguments (before tauguard's own).
    #[serde(default)]
    pub args: Vec<String>,
}

/// What the realtime controller does when it wakes after its next
/// deadline has already passed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OverrunPolicy {
    /// Skip the missed periods: the next sample is at the next deadline still
    /// ahead (the sample index jumps; the gap is counted).
    #[default]
    Skip,
    /// Catch up: take the missed samples back to back, immediately.
    Catchup,
}

/// `[plant]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Initial state.
    pub x0: f64,
    /// Plant step, seconds (default 1e-6).
    #[serde(default)]
    pub h: Option<f64>,
    /// Integration scheme (default euler).
    #[serde(default)]
    pub integrator: Integrator,
    /// Input gain model.
    pub gain: GainModel,
    /// Disturbance model.
    pub disturbance: DisturbanceModel,
    /// CPU core to pin the plant to.
    #[serde(default)]
    pub core: Option<usize>,
    /// Realtime: publish the state every this many plant steps (default 1).
    #[serde(default)]
    pub publish_every: Option<u64>,
    /// The command the plant applies when the controller falls silent or
    /// sends a non-finite command (default 0: no actuation).
    #[serde(default)]
    pub safe_command: Option<f64>,
    /// Realtime: apply the safe command after this many periods without a
    /// command (default 10).
    #[serde(default)]
    pub watchdog_periods: Option<u64>,
    /// When a command takes effect: on arrival (default), or at a fixed
    /// offset after its sample (deadline actuation, logical execution time).
    #[serde(default)]
    pub actuation: Option<ActuationSpec>,
    /// Realtime setup knobs of the plant process.
    #[serde(default)]
    pub rt: RtKnobs,
}

/// `[plant] actuation`: when a command takes effect, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "at", rename_all = "lowercase", deny_unknown_fields)]
pub enum ActuationSpec {
    /// From the first plant step after it arrives.
    Arrival,
    /// Exactly `offset` seconds after its sample: the plant latches the
    /// state of step `k tau/h` as sample `k` and applies `u_k` at step
    /// `k tau/h + offset/h` (a rig whose ADC and DAC run on the sample clock).
    Deadline {
        /// Seconds from the sample to the effect: a whole number of plant
        /// steps, at least one.
        offset: f64,
    },
}

/// When a command takes effect, validated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(tag = "at", rename_all = "lowercase")]
pub enum Actuation {
    /// On arrival (lockstep: at its sample, plus any injected delay).
    #[default]
    Arrival,
    /// At `offset_steps` plant steps after its sample.
    Deadline {
        /// The offset `D`, plant steps.
        offset_steps: u64,
    },
}

impl Actuation {
    /// The fixed delay it adds to every command, plant steps.
    pub fn offset_steps(&self) -> u64 {
        match *self {
            Actuation::Arrival => 0,
            Actuation::Deadline { offset_steps } => offset_steps,
        }
    }
}

/// `[bounds]`: what the designer declares; the theory uses these.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsSection {
    /// Lower input-gain bound.
    pub g1: Option<f64>,
    /// Upper input-gain bound.
    pub g2: Option<f64>,
    /// Disturbance bound.
    pub dbar: Option<f64>,
}

/// `[output]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Points kept in `trajectory.csv` (min/max envelope per point).
    pub trajectory_points: Option<u64>,
}

/// One rejected value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the field, e.g. `controller.tau`.
    pub field: String,
    /// The value as given.
    pub value: String,
    /// The rule it breaks.
    pub rule: String,
    /// The paper's assumption behind the rule, if any.
    pub assumption: Option<String>,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.rule)?;
        if let Some(a) = &self.assumption {
            write!(f, " (breaks {a})")?;
        }
        Ok(())
    }
}

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {cause}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error (in the message; not chained, so it prints once).
        cause: std::io::Error,
    },
    /// The TOML is malformed, a field is missing, unknown or has the wrong type.
    #[error("scenario {path} is not valid TOML for a scenario: {message}")]
    Parse {
        /// The path (or `<string>`).
        path: String,
        /// toml's message, which names the field and line.
        message: String,
    },
    /// Values break their rules.
    #[error("scenario {path} has {} invalid value(s):\n{}", .errors.len(), list(.errors))]
    Invalid {
        /// The path (or `<string>`).
        path: String,
        /// Every broken rule.
        errors: Vec<FieldError>,
    },
}

fn list(errors: &[FieldError]) -> String {
    errors
        .iter()
        .map(|e| format!("  - {e}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The theory's constants of a scenario (declared or derived from the model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    /// Lower input-gain bound.
    pub g1: f64,
    /// Upper input-gain bound.
    pub g2: f64,
    /// Disturbance bound.
    pub dbar: f64,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Simulated duration, seconds.
    pub duration: f64,
    /// Law and its parameters.
    pub law: LawConfig,
    /// Barrier half-width.
    pub eps: f64,
    /// Actuator capacity, if given.
    pub c1: Option<f64>,
    /// Sampling period, seconds.
    pub tau: f64,
    /// The plant model.
    pub plant: PaperModel,
    /// The theory's bounds.
    pub bounds: Bounds,
    /// `tau / h`, exact.
    pub steps_per_sample: u64,
    /// `round(duration / h)`.
    pub total_steps: u64,
    /// Number of samples: `ceil(total_steps / steps_per_sample)`.
    pub samples: u64,
    /// Points kept in `trajectory.csv`.
    pub trajectory_points: u64,
    /// Core for the controller process.
    pub controller_core: Option<usize>,
    /// Core for the plant process.
    pub plant_core: Option<usize>,
    /// Realtime knobs of the controller.
    pub controller_rt: RtKnobs,
    /// Realtime knobs of the plant.
    pub plant_rt: RtKnobs,
    /// Realtime wait strategy of the controller.
    pub wait: WaitKind,
    /// Hybrid spin margin, ns (None: calibrate).
    pub hybrid_margin_ns: Option<u64>,
    /// Realtime overrun policy.
    pub overrun: OverrunPolicy,
    /// Realtime: plant publishes every this many steps.
    pub publish_every: u64,
    /// The safe command.
    pub safe_command: f64,
    /// Realtime watchdog: periods without a command before the safe command.
    pub watchdog_periods: u64,
    /// When commands take effect.
    pub actuation: Actuation,
    /// Injected timing faults.
    pub faults: crate::faults::FaultsSection,
    /// The external driver's command line, when the scenario names one.
    pub driver_command: Option<Vec<String>>,
    /// The external controller's command line, when the scenario names one.
    pub controller_command: Option<Vec<String>>,
    /// Warnings: the run is allowed but a guarantee is void.
    pub warnings: Vec<String>,
    /// A user's controller's own sampling bound ([`Scenario::declared_by`]),
    /// in place of the paper's `tau*`.
    pub declared_tau_star: Option<f64>,
    /// The file as given, for the run folder's copy.
    #[serde(skip)]
    pub file: ScenarioFile,
}

impl Scenario {
    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ScenarioError::Read {
            path: path.display().to_string(),
            cause,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate scenario TOML; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        file.validate().map_err(|errors| ScenarioError::Invalid {
            path: origin.to_string(),
            errors,
        })
    }

    /// A scenario argument: a file, or the name of a shipped scenario
    /// (`samg1`, `pert`, ...).
    pub fn from_arg(arg: &Path) -> Result<Scenario, ScenarioError> {
        if !arg.exists() {
            if let Some(name) = arg.to_str() {
                if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name) {
                    return Scenario::parse(text, &format!("built-in {name}"));
                }
            }
            if arg.extension().is_none() {
                let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                return Err(ScenarioError::Read {
                    path: arg.display().to_string(),
                    cause: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        format!(
                            "no such file and no built-in scenario of that name (built in: {})",
                            names.join(", ")
                        ),
                    ),
                });
            }
        }
        Scenario::load(arg)
    }

    /// A scenario argument (as [`Scenario::from_arg`]) with `overrides`
    /// applied to its TOML before validation: each `(dotted.path, value)`
    /// sets one field (tables on the path are created), the value read as
    /// TOML (`1e-4`, `true`, `"bfa"`, `{ kind = "zero" }`) or, when it is
    /// not TOML, as a string. The result is validated like a file; errors
    /// name the overrides.
    pub fn from_arg_with(
        arg: &Path,
        overrides: &[(String, String)],
    ) -> Result<Scenario, ScenarioError> {
        if overrides.is_empty() {
            return Self::from_arg(arg);
        }
        let (text, origin) = Self::text_of(arg)?;
        let shown: Vec<String> = overrides
            .iter()
            .map(|(k, v)| format!("--set {k}={v}"))
            .collect();
        let origin = format!("{origin} with {}", shown.join(" "));
        let parse_err = |message: String| ScenarioError::Parse {
            path: origin.clone(),
            message,
        };
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| parse_err(e.to_string()))?;
        for (path, value) in overrides {
            set_dotted(&mut table, path, value).map_err(parse_err)?;
        }
        let file: ScenarioFile = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
        file.validate().map_err(|errors| ScenarioError::Invalid {
            path: origin.clone(),
            errors,
        })
    }

    /// The TOML of a scenario argument and how to name it.
    fn text_of(arg: &Path) -> Result<(String, String), ScenarioError> {
        if !arg.exists() {
            if let Some((n, text)) = arg
                .to_str()
                .and_then(|name| BUILTIN.iter().find(|(n, _)| *n == name))
            {
                return Ok((text.to_string(), format!("built-in {n}")));
            }
        }
        // A file, or the error from_arg gives for neither.
        match std::fs::read_to_string(arg) {
            Ok(t) => Ok((t, arg.display().to_string())),
            Err(_) => Self::from_arg(arg).map(|s| (s.to_toml(), arg.display().to_string())),
        }
    }

    /// The realtime concerns of this scenario: what a realtime run of it
    /// will lose or share (printed by `run --mode realtime`, `soak` and
    /// `check`; none of them make the run invalid).
    pub fn realtime_warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if let (Some(p), Some(c)) = (self.plant_core, self.controller_core) {
            if p == c {
                w.push(format!(
                    "plant.core = controller.core = {p}: both processes on one core; the plant spins, so the controller runs only when the scheduler preempts it and most periods will be missed"
                ));
            }
        }
        let cores = crate::timing::available_cores();
        if !cores.is_empty() && cores.len() < 2 {
            w.push(format!(
                "this machine gives the run {} core: the spinning plant and the controller share it",
                cores.len()
            ));
        }
        let rate = 1.0 / self.tau;
        if rate > REALTIME_ROWS_PER_SECOND {
            w.push(format!(
                "controller.tau = {} s is {:.0} samples/s, each a row of samples.csv and timing.csv written by a thread on the controller's core; above about {REALTIME_ROWS_PER_SECOND:.0} rows/s (tau < {:.0} us) the writers fall behind and realtime drops most rows (counted in recorders), and the controller's wake-ups alone take much of each period",
                self.tau,
                rate,
                1e6 / REALTIME_ROWS_PER_SECOND
            ));
        }
        w
    }

    /// A scenario shipped in `scenarios/`, built into the binary.
    pub fn builtin(name: &str) -> Option<Scenario> {
        let text = BUILTIN.iter().find(|(n, _)| *n == name)?.1;
        Scenario::parse(text, &format!("built-in {name}")).ok()
    }

    /// The divisions, when `c1` is known.
    pub fn divisions(&self) -> Option<Divisions> {
        self.c1
            .map(|c1| Divisions::new(self.eps, c1, self.bounds.dbar))
    }

    /// `tau* = eps/(g2 c1 + 1)^2`, when `c1` is known; a user's
    /// controller's declared bound instead, when it declared one.
    pub fn tau_star(&self) -> Option<f64> {
        self.declared_tau_star.or_else(|| {
            self.c1
                .map(|c1| theory::tau_star(self.eps, c1, self.bounds.g2))
        })
    }

    /// This scenario as a user's controller declares it: its sets (the
    /// barrier's `eps`, and the paper's divisions for its `c1`) are the
    /// ones watched, its sampling bound the `tau*` the timing is held
    /// against (none declared: the scenario's own, if any).
    pub fn declared_by(&self, d: tauguard_core::control::Declaration) -> Scenario {
        use tauguard_core::control::Claim;
        let mut s = self.clone();
        match d.claim {
            Claim::None => {}
            Claim::Barrier { eps } => {
                s.eps = eps;
                s.c1 = None;
            }
            Claim::Divisions { eps, c1 } => {
                s.eps = eps;
                s.c1 = Some(c1);
            }
        }
        s.declared_tau_star = d.tau_star.or(s.declared_tau_star);
        s
    }

    /// The scenario as TOML, for the run folder.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.file).unwrap_or_default()
    }

    /// The seeded fault plan (sizes relative to `tau*`).
    pub fn fault_plan(&self) -> crate::faults::FaultPlan {
        match self.tau_star() {
            Some(ts) if self.faults.any() => {
                crate::faults::FaultPlan::new(self.faults, ts / self.plant.h)
            }
            _ => crate::faults::FaultPlan::none(),
        }
    }

    /// The core for housekeeping threads (recorders) of both processes:
    /// the controller's core (the controller sleeps most of each period),
    /// else any core but the plant's.
    pub fn housekeeping_core(&self) -> Option<usize> {
        self.controller_core.or_else(|| {
            let plant = self.plant_core?;
            crate::timing::available_cores()
                .into_iter()
                .find(|&c| c != plant)
        })
    }

    /// Plant steps held by sample `k` (the last one may be short).
    pub fn steps_in_sample(&self, k: u64) -> u64 {
        let start = k * self.steps_per_sample;
        self.steps_per_sample
            .min(self.total_steps.saturating_sub(start))
    }
}

/// The sample rate above which a realtime run's writers fall behind on a
/// small machine (a 2-core VM; `tau = h` drops most rows there).
pub const REALTIME_ROWS_PER_SECOND: f64 = 50_000.0;

/// Set `path` (dotted) in `table` to `value` read as TOML, or as a string
/// when it is not TOML.
fn set_dotted(table: &mut toml::Table, path: &str, value: &str) -> Result<(), String> {
    let keys: Vec<&str> = path.split('.').collect();
    if path.is_empty() || keys.iter().any(|k| k.trim().is_empty()) {
        return Err(format!(
            "--set {path}={value}: the path must be dotted field names, e.g. controller.tau"
        ));
    }
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let mut t = table;
    for (i, k) in keys[..keys.len() - 1].iter().enumerate() {
        let entry = t
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            other => {
                return Err(format!(
                    "--set {path}={value}: {} is {other}, not a table",
                    keys[..=i].join(".")
                ))
            }
        };
    }
    t.insert(keys[keys.len() - 1].to_string(), parsed);
    Ok(())
}

struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    fn fail(
        &mut self,
        field: &str,
        value: impl fmt::Display,
        rule: &str,
        assumption: Option<&str>,
    ) {
        self.errors.push(FieldError {
            field: field.to_string(),
            value: value.to_string(),
            rule: rule.to_string(),
            assumption: assumption.map(str::to_string),
        });
    }

    fn positive(&mut self, field: &str, v: f64, assumption: Option<&str>) -> bool {
        if v.is_finite() && v > 0.0 {
            true
        } else {
            self.fail(field, v, "must be a finite number > 0", assumption);
            false
        }
    }

    fn finite(&mut self, field: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.fail(field, v, "must be a finite number", None);
            false
        }
    }
}

const ASSUMPTION3: &str = "the paper's Assumption 3";
const ASSUMPTION4: &str = "the paper's Assumption 4 (x0 in Div 3 u Div 4)";

impl ScenarioFile {
    /// Check every rule; return the validated scenario or every broken rule.
    pub fn validate(&self) -> Result<Scenario, Vec<FieldError>> {
        let mut c = Checker { errors: Vec::new() };
        let mut warnings = Vec::new();
        let ctl = &self.controller;
        let pl = &self.plant;

        let bad: Vec<String> = self
            .name
            .chars()
            .filter(|ch| !(ch.is_ascii_alphanumeric() || "-_.".contains(*ch)))
            .map(|ch| {
                if ch.is_control() || ch.is_whitespace() {
                    format!("U+{:04X}", ch as u32)
                } else {
                    format!("'{ch}' (U+{:04X})", ch as u32)
                }
            })
            .collect();
        let shown = |name: &str| {
            let n = name.chars().count();
            if n > 40 {
                format!(
                    "\"{}...\" ({n} characters)",
                    name.chars().take(32).collect::<String>()
                )
            } else {
                format!("\"{name}\"")
            }
        };
        if self.name.trim().is_empty() {
            c.fail("name", "\"\"", "must not be empty", None);
        } else if !bad.is_empty() {
            let mut uniq = bad.clone();
            uniq.dedup();
            c.fail(
                "name",
                shown(&self.name.replace(|ch: char| ch.is_control(), "?")),
                &format!(
                    "may hold only ASCII letters, digits, '-', '_' and '.' (it names folders and services); found {}",
                    uniq.join(", ")
                ),
                None,
            );
        } else if self.name.len() > MAX_NAME_LEN {
            c.fail(
                "name",
                shown(&self.name),
                &format!("must be at most {MAX_NAME_LEN} characters (it names the run folder and the run's shared-memory services)"),
                None,
            );
        }
        let duration_ok = c.positive("duration", self.duration, None);
        let eps_ok = c.positive("controller.eps", ctl.eps, Some(ASSUMPTION3));
        let tau_ok = c.positive("controller.tau", ctl.tau, None);
        let h = pl.h.unwrap_or(DEFAULT_H);
        let h_ok = c.positive("plant.h", h, None);
        let c1_ok = match ctl.c1 {
            Some(c1) => c.positive("controller.c1", c1, Some(ASSUMPTION3)),
            None => {
                if ctl.law != LawKind::Bfa {
                    c.fail(
                        "controller.c1",
                        "(missing)",
                        "is required by the bfsat and linear laws",
                        None,
                    );
                }
                false
            }
        };
        if let Some(k) = ctl.k {
            if ctl.law != LawKind::Linear {
                c.fail("controller.k", k, "is used only by law = \"linear\"", None);
            } else {
                c.positive("controller.k", k, None);
            }
        }
        c.finite("plant.x0", pl.x0);

        let mut steps_per_sample = 0;
        let mut total_steps = 0;
        if tau_ok && h_ok {
            let ratio = ctl.tau / h;
            let n = ratio.round();
            if n < 1.0 {
                c.fail(
                    "controller.tau",
                    ctl.tau,
                    &format!("must be at least one plant step h = {h}"),
                    None,
                );
            } else if (ratio - n).abs() > 1e-9 * n {
                c.fail(
                    "controller.tau",
                    ctl.tau,
                    &format!(
                        "must be a whole number of plant steps h = {h} (tau/h = {ratio}; nearest: tau = {})",
                        n * h
                    ),
                    None,
                );
            } else {
                steps_per_sample = n as u64;
            }
        }
        if duration_ok && h_ok {
            let n = (self.duration / h).round();
            if n < 1.0 {
                c.fail(
                    "duration",
                    self.duration,
                    &format!("must be at least one plant step h = {h}"),
                    None,
                );
            } else if n > MAX_STEPS {
                c.fail(
                    "duration",
                    self.duration,
                    &format!("must be at most {MAX_STEPS:e} plant steps h = {h}"),
                    None,
                );
            } else {
                total_steps = n as u64;
            }
        }

        // Plant models.
        let (mg1, mg2) = match pl.gain {
            GainModel::Constant { g } => {
                c.positive("plant.gain.g", g, Some(ASSUMPTION3));
                (g, g)
            }
            GainModel::Switching { g1, g2 } => {
                let a = c.positive("plant.gain.g1", g1, Some(ASSUMPTION3));
                let b = c.positive("plant.gain.g2", g2, Some(ASSUMPTION3));
                if a && b && g1 > g2 {
                    c.fail(
                        "plant.gain.g1",
                        g1,
                        &format!("must be <= plant.gain.g2 = {g2}"),
                        Some(ASSUMPTION3),
                    );
                }
                (g1, g2)
            }
        };
        match pl.disturbance {
            DisturbanceModel::Zero => {}
            DisturbanceModel::Constant { value } => {
                c.finite("plant.disturbance.value", value);
            }
            DisturbanceModel::Sine {
                amplitude,
                omega,
                phase,
            } => {
                c.finite("plant.disturbance.amplitude", amplitude);
                c.finite("plant.disturbance.omega", omega);
                c.finite("plant.disturbance.phase", phase);
            }
            DisturbanceModel::Paper { dbar } => {
                if !(dbar.is_finite() && dbar >= 0.0) {
                    c.fail(
                        "plant.disturbance.dbar",
                        dbar,
                        "must be a finite number >= 0",
                        Some(ASSUMPTION3),
                    );
                }
            }
            DisturbanceModel::Worst { varpi } => {
                if !(varpi.is_finite() && varpi >= 0.0) {
                    c.fail(
                        "plant.disturbance.varpi",
                        varpi,
                        "must be a finite number >= 0",
                        None,
                    );
                }
            }
        }
        let msup = pl.disturbance.sup();

        // Declared bounds must contain the model's.
        let g1 = self.bounds.g1.unwrap_or(mg1);
        let g2 = self.bounds.g2.unwrap_or(mg2);
        let dbar = self.bounds.dbar.unwrap_or(msup);
        if let Some(v) = self.bounds.g1 {
            if !(v <= mg1) {
                c.fail(
                    "bounds.g1",
                    v,
                    &format!("must be <= the plant gain's minimum {mg1}"),
                    Some(ASSUMPTION3),
                );
            }
        }
        if let Some(v) = self.bounds.g2 {
            if !(v >= mg2) {
                c.fail(
                    "bounds.g2",
                    v,
                    &format!("must be >= the plant gain's maximum {mg2}"),
                    Some(ASSUMPTION3),
                );
            }
        }
        if let Some(v) = self.bounds.dbar {
            if !(v >= msup) {
                c.fail(
                    "bounds.dbar",
                    v,
                    &format!("must be >= the disturbance's supremum {msup}"),
                    Some(ASSUMPTION3),
                );
            }
        }

        // Assumption 3 as a whole, once the single values are sane.
        if let (Some(c1), true, true) = (ctl.c1, c1_ok, eps_ok) {
            if c.errors.is_empty() {
                if let Err(e) = theory::check_assumption3(ctl.eps, c1, g1, g2, dbar) {
                    let (field, value) = match e {
                        theory::AssumptionError::DbarNotBelowC1 { dbar, .. } => {
                            ("bounds.dbar (or the disturbance's supremum)", dbar)
                        }
                        theory::AssumptionError::G1AboveG2 { g1, .. } => ("bounds.g1", g1),
                        theory::AssumptionError::G1NotPositive(v) => ("bounds.g1", v),
                        theory::AssumptionError::DbarNegative(v) => ("bounds.dbar", v),
                        theory::AssumptionError::C1NotPositive(v) => ("controller.c1", v),
                        theory::AssumptionError::EpsNotPositive(v) => ("controller.eps", v),
                    };
                    c.fail(field, value, &e.to_string(), Some(ASSUMPTION3));
                }
            }
        }

        // Initial state against the law.
        if eps_ok && pl.x0.is_finite() {
            let a = pl.x0.abs();
            if ctl.law == LawKind::Bfa && a >= ctl.eps {
                c.fail(
                    "plant.x0",
                    pl.x0,
                    &format!("must satisfy |x0| < eps = {} for law = \"bfa\" (outside the barrier BFA pushes outward); use law = \"bfsat\" to start outside", ctl.eps),
                    Some(ASSUMPTION4),
                );
            } else if let (Some(c1), true) = (ctl.c1, c1_ok) {
                let edge = c1 / (c1 + 1.0) * ctl.eps;
                if ctl.law == LawKind::Bfa && a >= edge {
                    warnings.push(format!(
                        "plant.x0 = {} is in Div 2 (|x0| >= c1/(c1+1) eps = {edge}): BFA starts saturated and Assumption 4 of the paper does not hold",
                        pl.x0
                    ));
                }
            }
        }

        let law = match (ctl.law, ctl.c1) {
            (LawKind::Bfa, _) => LawConfig::Bfa { eps: ctl.eps },
            (LawKind::Bfsat, Some(c1)) => LawConfig::Bfsat { eps: ctl.eps, c1 },
            (LawKind::Linear, Some(c1)) => LawConfig::Linear {
                k: ctl.k.unwrap_or((c1 + 1.0) / ctl.eps),
                c1,
            },
            _ => LawConfig::Bfa { eps: ctl.eps },
        };

        // Cores and realtime knobs.
        let cores = crate::timing::available_cores();
        for (field, core) in [("controller.core", ctl.core), ("plant.core", pl.core)] {
            if let Some(core) = core {
                if !cores.is_empty() && !cores.contains(&core) {
                    c.fail(
                        field,
                        core,
                        &format!("must be a core this machine has (available: {cores:?})"),
                        None,
                    );
                }
            }
        }
        for (field, knobs) in [("controller.rt", &ctl.rt), ("plant.rt", &pl.rt)] {
            if let Some(p) = knobs.fifo_priority {
                if !(1..=99).contains(&p) {
                    c.fail(
                        &format!("{field}.fifo_priority"),
                        p,
                        "must be a SCHED_FIFO priority in 1..=99",
                        None,
                    );
                }
            }
            if let Some(ns) = knobs.timer_slack_ns {
                if ns == 0 || ns > 1_000_000_000 {
                    c.fail(
                        &format!("{field}.timer_slack_ns"),
                        ns,
                        "must be in 1..=1e9 ns (0 would restore the default slack)",
                        None,
                    );
                }
            }
        }
        if let Some(m) = ctl.hybrid_margin_us {
            if !(m.is_finite() && m >= 0.0 && m * 1e-6 < ctl.tau.max(0.0)) {
                c.fail(
                    "controller.hybrid_margin_us",
                    m,
                    "must be >= 0 and shorter than tau",
                    None,
                );
            }
        }
        let safe_command = pl.safe_command.unwrap_or(0.0);
        if !safe_command.is_finite() {
            c.fail(
                "plant.safe_command",
                safe_command,
                "must be a finite number",
                None,
            );
        } else if let Some(c1) = ctl.c1 {
            if safe_command.abs() > c1 {
                c.fail(
                    "plant.safe_command",
                    safe_command,
                    &format!("must satisfy |safe_command| <= c1 = {c1} (the actuator's capacity)"),
                    Some(ASSUMPTION3),
                );
            }
        }
        if ctl.command.as_ref().is_some_and(|c| c.trim().is_empty()) {
            c.fail(
                "controller.command",
                "\"\"",
                "must be a non-empty string (the controller's program)",
                None,
            );
        }
        if ctl.command.is_none() && !ctl.args.is_empty() {
            c.fail(
                "controller.args",
                format!("{:?}", ctl.args),
                "needs controller.command (the program they are for)",
                None,
            );
        }
        let watchdog_periods = pl.watchdog_periods.unwrap_or(10);
        if watchdog_periods == 0 {
            c.fail("plant.watchdog_periods", 0, "must be >= 1", None);
        }
        let actuation = match pl.actuation {
            None | Some(ActuationSpec::Arrival) => Actuation::Arrival,
            Some(ActuationSpec::Deadline { offset }) => {
                let steps = offset / h;
                let n = steps.round();
                if !(offset.is_finite() && n >= 1.0) {
                    c.fail(
                        "plant.actuation.offset",
                        offset,
                        &format!("must be at least one plant step h = {h} (a command cannot act at the step it was sampled at)"),
                        None,
                    );
                    Actuation::Arrival
                } else if (steps - n).abs() > 1e-9 * n {
                    c.fail(
                        "plant.actuation.offset",
                        offset,
                        &format!(
                            "must be a whole number of plant steps h = {h} (offset/h = {steps}; nearest: {})",
                            n * h
                        ),
                        None,
                    );
                    Actuation::Arrival
                } else {
                    Actuation::Deadline {
                        offset_steps: n as u64,
                    }
                }
            }
        };
        let mut driver_command = None;
        if let Some(d) = &self.driver {
            match d.get("command") {
                Some(toml::Value::String(cmd)) if !cmd.trim().is_empty() => {
                    let mut v = vec![cmd.clone()];
                    match d.get("args") {
                        None => {}
                        Some(toml::Value::Array(a)) if a.iter().all(|x| x.is_str()) => {
                            v.extend(a.iter().filter_map(|x| x.as_str().map(str::to_string)));
                        }
                        Some(other) => {
                            c.fail("driver.args", other, "must be an array of strings", None)
                        }
                    }
                    driver_command = Some(v);
                }
                Some(other) => c.fail(
                    "driver.command",
                    other,
                    "must be a non-empty string (the driver's program)",
                    None,
                ),
                None => c.fail(
                    "driver.command",
                    "(missing)",
                    "is required in [driver]: the program that replaces the plant process",
                    None,
                ),
            }
        }
        for (field, value, rule) in crate::faults::check(&self.faults) {
            c.fail(&field, value, &rule, None);
        }
        if self.faults.any() && ctl.c1.is_none() {
            c.fail(
                "faults",
                "(set)",
                "sizes are fractions of tau*, which needs controller.c1",
                None,
            );
        }
        let publish_every = pl.publish_every.unwrap_or(1);
        if publish_every == 0 || (steps_per_sample > 0 && publish_every > steps_per_sample) {
            c.fail(
                "plant.publish_every",
                publish_every,
                "must be in 1..=tau/h",
                None,
            );
        }

        let trajectory_points = self
            .output
            .trajectory_points
            .unwrap_or(DEFAULT_TRAJECTORY_POINTS);
        if trajectory_points == 0 {
            c.fail("output.trajectory_points", 0, "must be >= 1", None);
        }

        // tau* counts plant steps in the monitor: it must be a number of
        // steps the records can hold, like the duration.
        if let (Some(c1), true, true, true) = (ctl.c1, c1_ok, eps_ok, h_ok) {
            let ts = theory::tau_star(ctl.eps, c1, g2);
            if !(ts.is_finite() && ts / h <= MAX_STEPS) {
                c.fail(
                    "controller.eps",
                    ctl.eps,
                    &format!(
                        "gives tau* = eps/(g2 c1 + 1)^2 = {ts:e} s = {:e} plant steps; must be at most {MAX_STEPS:e} steps",
                        ts / h
                    ),
                    None,
                );
            }
        }
        if !(ctl.eps.abs() <= 1e100) && eps_ok {
            c.fail("controller.eps", ctl.eps, "must be at most 1e100", None);
        }

        if !c.errors.is_empty() {
            return Err(c.errors);
        }

        if let Some(c1) = ctl.c1 {
            let ts = theory::tau_star(ctl.eps, c1, g2);
            if ctl.tau >= ts {
                warnings.push(format!(
                    "controller.tau = {} >= tau* = eps/(g2 c1 + 1)^2 = {ts:.6e} ({:.2}x): THE INVARIANCE GUARANTEE IS VOID for this run",
                    ctl.tau,
                    ctl.tau / ts
                ));
            }
            if let Some(w) = crate::premise::tau_star_warning(law, ctl.eps, c1, g1, g2, dbar) {
                warnings.push(w);
            }
        } else {
            warnings.push(
                "controller.c1 is not given: no actuator bound, so no tau*, no divisions and no guarantee (the paper's PPP setting)".to_string(),
            );
        }

        if driver_command.is_some() {
            warnings.push("the plant side is an external driver ([driver]): `tauguard run` starts it; `tauguard sim` integrates the [plant] model instead, which stands for the device only in its bounds".to_string());
        }
        let samples = total_steps.div_ceil(steps_per_sample);
        Ok(Scenario {
            name: self.name.clone(),
            description: self.description.clone(),
            duration: self.duration,
            law,
            eps: ctl.eps,
            c1: ctl.c1,
            tau: ctl.tau,
            plant: PaperModel {
                gain: pl.gain,
                disturbance: pl.disturbance,
                integrator: pl.integrator,
                h,
                x0: pl.x0,
            },
            bounds: Bounds { g1, g2, dbar },
            steps_per_sample,
            total_steps,
            samples,
            trajectory_points,
            controller_core: ctl.core,
            plant_core: pl.core,
            controller_rt: ctl.rt,
            plant_rt: pl.rt,
            wait: ctl.wait,
            hybrid_margin_ns: ctl.hybrid_margin_us.map(|m| (m * 1e3).round() as u64),
            overrun: ctl.overrun,
            publish_every,
            safe_command,
            watchdog_periods,
            actuation,
            faults: self.faults,
            driver_command,
            controller_command: ctl.command.as_ref().map(|c| {
                std::iter::once(c.clone())
                    .chain(ctl.args.iter().cloned())
                    .collect()
            }),
            warnings,
            declared_tau_star: None,
            file: self.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMG1: &str = r#"
name = "samg1"
duration = 5.0
[controller]
law = "bfa"
eps = 0.01
c1 = 5.0
tau = 1.38e-4
[plant]
x0 = 0.005
gain = { kind = "switching", g1 = 1.0, g2 = 1.5 }
disturbance = { kind = "paper", dbar = 4.4 }
"#;

    fn invalid(text: &str) -> Vec<FieldError> {
        match Scenario::parse(text, "t") {
            Err(ScenarioError::Invalid { errors, .. }) => errors,
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    #[test]
    fn samg1_parses() {
        let s = Scenario::parse(SAMG1, "t").unwrap();
        assert_eq!(s.steps_per_sample, 138);
        assert_eq!(s.total_steps, 5_000_000);
        assert_eq!(s.samples, 5_000_000u64.div_ceil(138));
        assert_eq!(
            s.bounds,
            Bounds {
                g1: 1.0,
                g2: 1.5,
                dbar: 4.4
            }
        );
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        assert!((s.tau_star().unwrap() - 1.3841e-4).abs() < 1e-8);
        assert_eq!(s.steps_in_sample(s.samples - 1), 5_000_000 % 138);
    }

    #[test]
    fn every_builtin_scenario_is_valid() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(s.name, name);
        }
        assert!(Scenario::builtin("nope").is_none());
    }

    #[test]
    fn tau_not_multiple_of_h() {
        let e = invalid(&SAMG1.replace("1.38e-4", "1.385e-4"));
        assert_eq!(e[0].field, "controller.tau");
        assert!(
            e[0].rule.contains("whole number of plant steps"),
            "{}",
            e[0].rule
        );
    }

    #[test]
    fn dbar_above_c1_names_assumption() {
        let e = invalid(&SAMG1.replace("dbar = 4.4", "dbar = 5.5"));
        assert!(e[0].to_string().contains("Assumption 3"), "{}", e[0]);
        assert!(e[0].to_string().contains("5.5"));
    }

    #[test]
    fn tau_above_tau_star_is_a_loud_warning() {
        let s = Scenario::parse(&SAMG1.replace("1.38e-4", "1e-3"), "t").unwrap();
        assert!(s.warnings.iter().any(|w| w.contains("GUARANTEE IS VOID")));
    }

    #[test]
    fn unknown_field_is_a_parse_error() {
        let r = Scenario::parse(&SAMG1.replace("x0 = 0.005", "x0 = 0.005\nxo = 1"), "t");
        match r {
            Err(ScenarioError::Parse { message, .. }) => {
                assert!(message.contains("xo"), "{message}")
            }
            other => panic!("{other:?}"),
        }
    }
}
