//! Orderly stop on SIGINT and SIGTERM: the signal only sets a flag (via
//! signal-hook, async-signal-safe), and the loops poll it, stop, flush
//! their recorders and say the run was interrupted and where.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

/// A stop request flag shared with the signal handler.
#[derive(Debug, Clone)]
pub struct StopFlag(Arc<AtomicUsize>);

impl StopFlag {
    /// Install handlers for SIGINT and SIGTERM that set the flag (to the
    /// signal's number). Installing twice is harmless.
    pub fn install() -> std::io::Result<StopFlag> {
        let f = Arc::new(AtomicUsize::new(0));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register_usize(sig, Arc::clone(&f), sig as usize)?;
        }
        Ok(StopFlag(f))
    }

    /// A flag no signal sets (tests, benches).
    pub fn never() -> StopFlag {
        StopFlag(Arc::new(AtomicUsize::new(0)))
    }

    /// Whether a stop was requested. One relaxed load: cheap enough for a
    /// 1 us loop.
    #[inline(always)]
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed) != 0
    }

    /// The signal that requested the stop.
    pub fn signal(&self) -> Option<i32> {
        match self.0.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }

    /// Request a stop from code (as if `signal` had arrived).
    pub fn request(&self, signal: i32) {
        self.0.store(signal.max(1) as usize, Ordering::Relaxed);
    }
}

/// How a run was interrupted, for the reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Interrupted {
    /// `SIGINT`, `SIGTERM`, or `peer` (the other process stopped the run).
    pub by: String,
    /// The last sample index whose command was applied (plant) or sent
    /// (controller).
    pub at_sample: Option<u64>,
    /// The plant step reached.
    pub at_step: u64,
}

/// The name of a signal number.
pub fn signal_name(sig: i32) -> String {
    nix::sys::signal::Signal::try_from(sig)
        .map(|s| s.as_str().to_string())
        .unwrap_or_else(|_| format!("signal {sig}"))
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

/// An ending as the reports write it (flattened into them).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ending {
    /// `completed`, `interrupted` or `failed`.
    pub ended: String,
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
                "peer".into()
            } else {
                stop.signal().map_or("signal".into(), signal_name)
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
                ended: "completed".into(),
                interrupted: None,
                failure: None,
            },
            End::Interrupted(i) => Ending {
                ended: "interrupted".into(),
                interrupted: Some(i.clone()),
                failure: None,
            },
            End::Failed(f) => Ending {
                ended: "failed".into(),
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
                i.by,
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
                    "interrupted by {} after sample {:?} (step {})",
                    i.by, i.at_sample, i.at_step
                ),
            )),
            End::Failed(f) => Err(f),
        }
    }
}
