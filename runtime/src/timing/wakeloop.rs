//! A cyclictest-style wake-up loop: absolute deadlines every period with a
//! given wait strategy, on a given core, with or without SCHED_FIFO. It is
//! the physical floor the controller's own timing is compared with.

use serde::Serialize;

use super::rt::{self, Certificate, RtKnobs};
use super::wait::WaitStrategy;
use super::{mono_ns, pin_to_core};
use crate::histo::NsHistogram;

/// What one wake-up loop measured.
#[derive(Debug, Clone)]
pub struct WakeLoop {
    /// Wake-up minus deadline, ns.
    pub latency_ns: NsHistogram,
    /// `|period - nominal|` between consecutive wake-ups, ns.
    pub period_error_ns: NsHistogram,
    /// What the loop's thread got of its knobs.
    pub certificate: Certificate,
}

/// The loop's settings.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct WakeLoopSpec {
    /// Wait strategy.
    pub strategy: WaitStrategy,
    /// Period, ns.
    pub period_ns: u64,
    /// Number of wake-ups.
    pub iterations: u64,
    /// Core to pin to.
    pub core: Option<usize>,
    /// The real-time knobs of the loop's thread (`timer_slack_ns` defaults
    /// to 1 ns when not given, as a wake-up loop should).
    pub knobs: RtKnobs,
}

/// Run the loop in a fresh thread (so its pin and policy do not leak to
/// the caller) and return what it measured.
pub fn run(spec: WakeLoopSpec) -> WakeLoop {
    std::thread::spawn(move || {
        let pin = spec.core.map(pin_to_core);
        let knobs = RtKnobs {
            timer_slack_ns: spec.knobs.timer_slack_ns.or(Some(1)),
            ..spec.knobs
        };
        let (certificate, _guard) = rt::apply(pin, &knobs);
        let mut latency = NsHistogram::new();
        let mut perr = NsHistogram::new();
        let t0 = mono_ns() + 1_000_000;
        let mut last: Option<u64> = None;
        let mut k = 0u64;
        while k < spec.iterations {
            let deadline = t0 + k * spec.period_ns;
            let wake = spec.strategy.wait_until(deadline);
            latency.record(wake.saturating_sub(deadline));
            if let Some(l) = last {
                perr.record((wake - l).abs_diff(spec.period_ns));
            }
            last = Some(wake);
            // Like the controller's skip policy: never queue up missed deadlines.
            let now = mono_ns();
            k = if now >= deadline + spec.period_ns {
                (now - t0) / spec.period_ns + 1
            } else {
                k + 1
            };
        }
        WakeLoop {
            latency_ns: latency,
            period_error_ns: perr,
            certificate,
        }
    })
    .join()
    .expect("wake-up loop thread")
}
