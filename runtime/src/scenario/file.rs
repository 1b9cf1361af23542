//! The scenario file as written: the TOML sections (serde), before any rule
//! is checked ([`super::validate`] turns them into a [`super::Scenario`]).

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::plant::{DisturbanceModel, GainModel, Integrator};
use crate::timing::rt::RtKnobs;
use crate::timing::wait::WaitKind;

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
    /// How the two processes' samples travel.
    #[serde(default, skip_serializing_if = "LinkSection::is_default")]
    pub link: LinkSection,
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
    Arrival {
        /// Refused when given: only a deadline has an offset (read so that
        /// a file giving one is told so, not silently ignored).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset: Option<f64>,
    },
    /// Exactly `offset` seconds after its sample: the plant latches the
    /// state of step `k tau/h` as sample `k` and applies `u_k` at step
    /// `k tau/h + offset/h` (a rig whose ADC and DAC run on the sample clock).
    Deadline {
        /// Seconds from the sample to the effect: a whole number of plant
        /// steps, at least one.
        offset: f64,
    },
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

/// `[link]`: the transport of the run's samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSection {
    /// How the state travels (default `publish-subscribe`; `blackboard`:
    /// one blackboard entry, for tauguard's own two processes on one
    /// machine).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<crate::transport::StateLink>,
}

impl LinkSection {
    /// Whether nothing is set (the section is then not written back).
    pub fn is_default(&self) -> bool {
        *self == LinkSection::default()
    }
}

/// `[output]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Points kept in `trajectory.csv` (min/max envelope per point).
    pub trajectory_points: Option<u64>,
}
