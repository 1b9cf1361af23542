//! Waiting for an absolute CLOCK_MONOTONIC deadline: sleep
//! (`clock_nanosleep(TIMER_ABSTIME)`), busy spin, or hybrid (sleep until a
//! margin before the deadline, then spin).

use nix::time::{clock_nanosleep, ClockId, ClockNanosleepFlags};
use serde::{Deserialize, Serialize};

use super::mono_ns;

/// How the controller waits for its next deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum WaitKind {
    /// Absolute `clock_nanosleep`: cheapest, as late as the kernel wakes.
    Sleep,
    /// Spin on the clock: most precise, burns the core.
    Spin,
    /// Sleep until `margin` before the deadline, then spin (the default).
    #[default]
    Hybrid,
}

/// A wait strategy with its parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WaitStrategy {
    /// The kind.
    pub kind: WaitKind,
    /// Hybrid: how long before the deadline the sleep ends, ns.
    pub margin_ns: u64,
}

fn ts(ns: u64) -> nix::sys::time::TimeSpec {
    nix::sys::time::TimeSpec::new((ns / 1_000_000_000) as _, (ns % 1_000_000_000) as _)
}

/// Sleep until `deadline_ns` (CLOCK_MONOTONIC), absolute, retrying on EINTR.
pub fn sleep_until(deadline_ns: u64) {
    let t = ts(deadline_ns);
    while let Err(nix::errno::Errno::EINTR) = clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &t,
    ) {}
}

/// Spin until `deadline_ns`.
#[inline]
pub fn spin_until(deadline_ns: u64) {
    while mono_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

impl WaitStrategy {
    /// Wait until `deadline_ns`; returns the wake-up time.
    #[inline]
    pub fn wait_until(&self, deadline_ns: u64) -> u64 {
        match self.kind {
            WaitKind::Sleep => sleep_until(deadline_ns),
            WaitKind::Spin => spin_until(deadline_ns),
            WaitKind::Hybrid => {
                let early = deadline_ns.saturating_sub(self.margin_ns);
                if mono_ns() < early {
                    sleep_until(early);
                }
                spin_until(deadline_ns);
            }
        }
        mono_ns()
    }
}

/// Calibrate the hybrid margin: sleep `n` times for `period_ns` and return
/// the 99th percentile of the oversleep plus 10 us (at least 20 us), so
/// the sleep almost always ends before the deadline and the spin absorbs
/// the rest. (The 99th, not the maximum: a hypervisor stall of tens of ms
/// during calibration would otherwise turn the hybrid into a spin.)
pub fn calibrate_margin(period_ns: u64, n: usize) -> u64 {
    let mut late = Vec::with_capacity(n);
    let mut d = mono_ns() + period_ns;
    for _ in 0..n {
        sleep_until(d);
        late.push(mono_ns().saturating_sub(d));
        d += period_ns;
    }
    late.sort_unstable();
    let p = late.get(late.len() * 99 / 100).copied().unwrap_or(0);
    (p + 10_000).max(20_000)
}
