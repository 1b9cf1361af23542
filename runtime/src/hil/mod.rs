//! The plant-side loops of a run over shared memory, generic over the
//! device (simulated plant or hardware driver), and their arguments.

pub mod lockstep_device;
pub mod realtime_plant;

use std::path::PathBuf;

use crate::exit::{self, Failure};
use crate::Scenario;

/// An i/o failure of a loop's records.
pub(crate) fn io(e: std::io::Error) -> Failure {
    Failure::new(exit::IO, e)
}

/// A failure the device reported.
pub(crate) fn device<E: std::fmt::Display>(e: E) -> Failure {
    Failure::new(exit::DEVICE, format!("plant device: {e}"))
}

/// What a plant-side process needs to run: the validated scenario and where
/// to meet its controller and record (what the `--scenario --run-id --out
/// --connect-timeout --peer-timeout` arguments carry).
#[derive(Debug, Clone)]
pub struct ProcessArgs {
    /// The scenario.
    pub scenario: Scenario,
    /// Run id (names the shared-memory services).
    pub run_id: String,
    /// Folder to record into.
    pub out: PathBuf,
    /// Seconds to wait for the peer to connect.
    pub connect_timeout: f64,
    /// Seconds of peer silence before it is declared hung.
    pub peer_timeout: f64,
}
