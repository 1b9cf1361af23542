//! How a process's loop ended (completed, interrupted and by what, failed
//! and why), as the loops return it and the reports write it.

use serde::{Deserialize, Serialize};

use crate::stop::StopFlag;

/// What interrupted a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Cause {
    /// SIGINT (Ctrl-C).
    #[serde(rename = "SIGINT")]
    Sigint,
    /// SIGTERM.
    #[serde(rename = "SIGTERM")]
    Sigterm,
    /// The other process stopped the run.
    #[serde(rename = "peer")]
    Peer,
    /// A stop requested some other way.
    #[serde(rename = "signal")]
    Other,
}

impl Cause {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Cause::Sigint => "SIGINT",
            Cause::Sigterm => "SIGTERM",
            Cause::Peer => "peer",
            Cause::Other => "signal",
        }
    }

    /// The cause of a signal number.
    pub fn of_signal(sig: Option<i32>) -> Cause {
        match sig {
            Some(s) if s == nix::sys::signal::Signal::SIGINT as i32 => Cause::Sigint,
            Some(s) if s == nix::sys::signal::Signal::SIGTERM as i32 => Cause::Sigterm,
            _ => Cause::Other,
        }
    }
}

/// How a run was interrupted, for the reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Interrupted {
    /// What stopped it.
    pub by: Cause,
    /// The last sample index whose command was applied (plant) or sent
    /// (controller).
    pub at_sample: Option<u64>,
    /// The plant step reached.
    pub at_step: u64,
}

/// How a process's loop ended.
#[derive(Debug)]
pub enum End {
    /// The run went to its end.
    Completed,
    /// A signal or the peer stopped it.
    Interrupted(Interrupted),
    /// It failed (peer lost, transport, device, i/o).
    Failed(crate::exit::Failure),
}

/// The three ways a loop ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ended {
    /// To its end.
    Completed,
    /// Stopped by a signal or the peer.
    Interrupted,
    /// Failed.
    Failed,
}

/// An ending as the reports write it (flattened into them).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ending {
    /// How it ended.
    pub ended: Ended,
    /// When interrupted: by what, and where.
    pub interrupted: Option<Interrupted>,
    /// When failed: why.
    pub failure: Option<String>,
}

impl End {
    /// Interrupted by the signal `stop` holds (or by the peer, when `peer`).
    pub fn interrupted(stop: &StopFlag, peer: bool, at_sample: Option<u64>, at_step: u64) -> End {
        End::Interrupted(Interrupted {
            by: if peer {
                Cause::Peer
            } else {
                Cause::of_signal(stop.signal())
            },
            at_sample,
            at_step,
        })
    }

    /// The run went to its end.
    pub fn is_completed(&self) -> bool {
        matches!(self, End::Completed)
    }

    /// The peer may still be listening (nothing failed).
    pub fn peer_alive(&self) -> bool {
        !matches!(self, End::Failed(_))
    }

    /// The report fields.
    pub fn ending(&self) -> Ending {
        match self {
            End::Completed => Ending {
                ended: Ended::Completed,
                interrupted: None,
                failure: None,
            },
            End::Interrupted(i) => Ending {
                ended: Ended::Interrupted,
                interrupted: Some(i.clone()),
                failure: None,
            },
            End::Failed(f) => Ending {
                ended: Ended::Failed,
                interrupted: None,
                failure: Some(f.to_string()),
            },
        }
    }

    /// `verdict`, prefixed with how the run fell short of its end.
    pub fn verdict(&self, verdict: String) -> String {
        match self {
            End::Completed => verdict,
            End::Interrupted(i) => format!(
                "INTERRUPTED ({}) at sample {} (step {}): {verdict}",
                i.by.name(),
                i.at_sample.map_or("-".into(), |k| k.to_string()),
                i.at_step
            ),
            End::Failed(f) => format!("INCOMPLETE ({f}): {verdict}"),
        }
    }

    /// The process's result: interrupted exits 130.
    pub fn into_result(self) -> Result<(), crate::exit::Failure> {
        match self {
            End::Completed => Ok(()),
            End::Interrupted(i) => Err(crate::exit::Failure::new(
                crate::exit::INTERRUPTED,
                format!(
                    "interrupted by {} after sample {} (step {})",
                    i.by.name(),
                    i.at_sample.map_or("-".into(), |k| k.to_string()),
                    i.at_step
                ),
            )),
            End::Failed(f) => Err(f),
        }
    }
}
