//! Time and CPU placement: CLOCK_MONOTONIC in nanoseconds (the clock both
//! processes stamp messages with), pinning a thread to a core, the
//! real-time knobs and the wait strategies.

pub mod rt;
pub mod wait;

use nix::time::{clock_gettime, ClockId};

/// CLOCK_MONOTONIC now, in nanoseconds. Comparable across processes on one
/// machine (unlike `std::time::Instant`, whose origin is opaque).
#[inline]
pub fn mono_ns() -> u64 {
    match clock_gettime(ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64,
        // CLOCK_MONOTONIC cannot fail on Linux; keep the hot path panic-free.
        Err(_) => 0,
    }
}

/// Outcome of pinning to a core.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PinOutcome {
    /// The core asked for.
    pub core: usize,
    /// Whether the kernel accepted it.
    pub took_effect: bool,
    /// Why not, when it did not.
    pub reason: Option<String>,
}

/// The cores this process may run on.
pub fn available_cores() -> Vec<usize> {
    core_affinity::get_core_ids()
        .unwrap_or_default()
        .into_iter()
        .map(|c| c.id)
        .collect()
}

/// Pin the calling thread to `core`.
pub fn pin_to_core(core: usize) -> PinOutcome {
    let cores = available_cores();
    if !cores.contains(&core) {
        return PinOutcome {
            core,
            took_effect: false,
            reason: Some(format!(
                "core {core} does not exist or is not allowed (available: {cores:?})"
            )),
        };
    }
    let ok = core_affinity::set_for_current(core_affinity::CoreId { id: core });
    PinOutcome {
        core,
        took_effect: ok,
        reason: (!ok).then(|| "sched_setaffinity refused".to_string()),
    }
}
