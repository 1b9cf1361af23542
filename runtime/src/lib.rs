//! tauguard: a hardware-in-the-loop runtime for sampled-data controllers,
//! built around the sampling bound `tau < tau* = eps/(g2 c1 + 1)^2` of
//! barrier-function adaptive sliding-mode control under zero-order hold.
//!
//! Layers, depending downward only: [`theory`] and [`control`] are pure
//! maths; [`plant`] models and integrates the plant; [`scenario`] reads and
//! validates scenario files; [`invariance`] and [`engine`] run and watch the
//! loop; [`record`] writes a run folder.

pub mod engine;
pub mod exit;
pub mod faults;
pub mod hil;
pub mod histo;
pub mod launch;
pub mod monitor;
pub mod record;
pub mod recorder;
pub mod replay;
pub mod scenario;
pub mod stop;
pub mod timing;
pub mod transport;

pub use scenario::Scenario;
pub use tauguard_core::{control, invariance, plant, theory};

/// Time mode of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Deterministic: the plant is the time master and waits for `u_k`
    /// before integrating `[t_k, t_{k+1})`.
    Lockstep,
    /// Free-running: the plant integrates against CLOCK_MONOTONIC and the
    /// controller wakes at absolute deadlines.
    Realtime,
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            other => Err(format!("mode {other:?}: must be lockstep or realtime")),
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        })
    }
}
