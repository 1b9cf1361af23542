//! tauguard across hosts: a bridge that carries one run's state and command
//! channels between two machines over Zenoh, while the plant and the
//! controller stay unchanged and talk iceoryx2 on their own hosts.
//!
//! One bridge runs on each host: `--side plant` beside the plant (it is the
//! plant's controller on that host's shared memory), `--side controller`
//! beside the controller (it is the controller's plant). Between them, a
//! mutual-TLS Zenoh link with explicit endpoints and no scouting. The state
//! keeps its latest-value semantics (a bridge may drop a stale state, never
//! tear one); every command is delivered in order and counted. The verdict
//! needs no clock synchronisation: the controller echoes the `state_step`
//! it sampled and the plant measures every delay and age in its own steps.
//! See docs/CROSS_HOST.md.

pub mod bench;
pub mod bridge;
pub mod cli;
pub mod clock;
pub mod config;
pub mod envelope;
pub mod exit;
pub mod local;
pub mod net;
pub mod netns;
pub mod probe;
pub mod report;
pub mod trace;

/// Which host a bridge serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Beside the plant: forwards its states, delivers the commands.
    Plant,
    /// Beside the controller: forwards its commands, delivers the states.
    Controller,
}

impl Side {
    /// `plant` or `controller`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Plant => "plant",
            Side::Controller => "controller",
        }
    }

    /// The side on the other host.
    pub fn other(self) -> Side {
        match self {
            Side::Plant => Side::Controller,
            Side::Controller => Side::Plant,
        }
    }
}
