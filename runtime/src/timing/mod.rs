//! Time and CPU placement: CLOCK_MONOTONIC in nanoseconds (the clock both
//! processes stamp messages with), pinning a thread to a core, the
//! real-time knobs and the wait strategies.

pub mod machine;
pub mod rt;
pub mod wait;
pub mod wakeloop;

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

/// A clock the realtime plant paces itself against.
pub trait Clock {
    /// Now, ns.
    fn now_ns(&self) -> u64;
    /// Wait until `deadline_ns`; returns the time it returned at.
    fn wait_until(&mut self, deadline_ns: u64) -> u64;
}

/// CLOCK_MONOTONIC, waited on by spinning (the plant owns its core).
#[derive(Debug, Clone, Copy, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    #[inline]
    fn now_ns(&self) -> u64 {
        mono_ns()
    }
    #[inline]
    fn wait_until(&mut self, deadline_ns: u64) -> u64 {
        let mut now = mono_ns();
        while now < deadline_ns {
            std::hint::spin_loop();
            now = mono_ns();
        }
        now
    }
}

/// Simulated time: every wait returns at once, exactly at its deadline (a
/// realtime schedule run as fast as the machine goes, for tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct Simulated {
    now: u64,
}

impl Clock for Simulated {
    fn now_ns(&self) -> u64 {
        self.now
    }
    fn wait_until(&mut self, deadline_ns: u64) -> u64 {
        self.now = self.now.max(deadline_ns);
        self.now
    }
}

/// Outcome of pinning to a core.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PinOutcome {
    /// The core asked for.
    pub core: usize,
    /// Whether the kernel accepted it.
    pub took_effect: bool,
    /// Why not, when it did not.
    pub reason: Option<String>,
}

/// The cores this machine has online (`/sys/devices/system/cpu/online`),
/// whatever the calling thread is pinned to; falls back to the calling
/// thread's affinity mask.
pub fn available_cores() -> Vec<usize> {
    if let Ok(s) = std::fs::read_to_string("/sys/devices/system/cpu/online") {
        let mut v = Vec::new();
        for part in s.trim().split(',') {
            let mut ends = part.splitn(2, '-').map(|n| n.parse::<usize>());
            match (ends.next(), ends.next()) {
                (Some(Ok(a)), Some(Ok(b))) => v.extend(a..=b),
                (Some(Ok(a)), None) => v.push(a),
                _ => {}
            }
        }
        if !v.is_empty() {
            return v;
        }
    }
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
