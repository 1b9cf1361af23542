//! tauguard: a hardware-in-the-loop runtime for sampled-data controllers,
//! built around the sampling bound `tau < tau* = eps/(g2 c1 + 1)^2` of
//! barrier-function adaptive sliding-mode control under zero-order hold.
//!
//! Layers, depending downward only: the maths come from the no_std core
//! (`tauguard-core`: [`theory`], [`control`], [`plant`], [`invariance`]);
//! [`scenario`] reads and validates scenario files; [`rows`] and [`report`]
//! are the run's vocabulary; [`plant_loop`] is the one plant loop, run by
//! [`engine`] (in process), [`replay`] and [`plant_process`]; [`transport`]
//! is the only module that names iceoryx2; [`records`] writes run folders;
//! [`launch`] starts and watches the two processes.

pub mod decimal;
pub mod engine;
pub mod exit;
pub mod faults;
pub mod files;
pub mod histo;
pub mod judge;
pub mod launch;
pub mod map;
pub mod monitor;
pub mod observer;
pub mod outcome;
pub mod plant_loop;
pub mod plant_process;
pub mod premise;
pub mod qualify;
pub mod records;
pub mod replay;
pub mod report;
pub mod rows;
pub mod run_folder;
pub mod scenario;
pub mod shell;
pub mod stop;
pub mod timing;
pub mod transport;

pub use scenario::Scenario;
pub use tauguard_core::{control, invariance, plant, state, theory};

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
