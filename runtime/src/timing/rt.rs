//! Real-time setup knobs of one process (core, SCHED_FIFO, mlockall, timer
//! slack, /dev/cpu_dma_latency) and the certificate of what each one did:
//! a run never runs silently without what it asked for.

use std::fs::File;
use std::io::Write;

use serde::{Deserialize, Serialize};

use super::PinOutcome;

/// The knobs a scenario may request for one process (`[plant.rt]`,
/// `[controller.rt]`). Nothing is requested by default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtKnobs {
    /// SCHED_FIFO priority, 1..=99.
    #[serde(default)]
    pub fifo_priority: Option<u8>,
    /// Lock all current and future pages in RAM.
    #[serde(default)]
    pub mlockall: bool,
    /// Timer slack, ns (the kernel default is 50 us; 1 asks for none).
    #[serde(default)]
    pub timer_slack_ns: Option<u64>,
    /// Hold /dev/cpu_dma_latency at 0 for the run (keeps CPUs out of deep
    /// idle states).
    #[serde(default)]
    pub cpu_dma_latency: bool,
    /// Fail the process instead of running on when a requested knob is refused.
    #[serde(default)]
    pub require: bool,
}

/// One knob's outcome.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KnobOutcome {
    /// Knob name: `core`, `sched_fifo`, `mlockall`, `timer_slack`, `cpu_dma_latency`.
    pub knob: String,
    /// What was asked, or `not requested`.
    pub requested: String,
    /// Whether the kernel accepted it (false when not requested).
    pub took_effect: bool,
    /// What happened, or why it was refused.
    pub detail: String,
}

/// The certificate of one process: every knob, requested or not.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Certificate {
    /// One entry per knob, in a fixed order.
    pub knobs: Vec<KnobOutcome>,
}

impl Certificate {
    /// Knobs that were requested and refused.
    pub fn refused(&self) -> Vec<&KnobOutcome> {
        self.knobs
            .iter()
            .filter(|k| k.requested != NOT_REQUESTED && !k.took_effect)
            .collect()
    }
}

const NOT_REQUESTED: &str = "not requested";

/// Keeps `/dev/cpu_dma_latency` at the requested value while alive (the
/// kernel drops the request when the file is closed).
#[derive(Debug)]
pub struct RtGuard {
    _dma: Option<File>,
}

fn outcome(knob: &str, requested: Option<String>, result: Result<String, String>) -> KnobOutcome {
    match requested {
        None => KnobOutcome {
            knob: knob.into(),
            requested: NOT_REQUESTED.into(),
            took_effect: false,
            detail: String::new(),
        },
        Some(r) => {
            let (took_effect, detail) = match result {
                Ok(d) => (true, d),
                Err(e) => (false, e),
            };
            KnobOutcome {
                knob: knob.into(),
                requested: r,
                took_effect,
                detail,
            }
        }
    }
}

fn set_fifo(prio: u8) -> Result<String, String> {
    use thread_priority::unix::{
        set_thread_priority_and_policy, thread_native_id, thread_schedule_policy,
        RealtimeThreadSchedulePolicy, ThreadSchedulePolicy,
    };
    use thread_priority::{ThreadPriority, ThreadPriorityValue};
    let value = ThreadPriorityValue::try_from(prio).map_err(|e| format!("priority {prio}: {e}"))?;
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        policy,
    )
    .map_err(|e| {
        format!("sched_setscheduler refused: {e} (needs CAP_SYS_NICE or an RLIMIT_RTPRIO)")
    })?;
    match thread_schedule_policy() {
        Ok(p) if p == policy => Ok(format!("SCHED_FIFO priority {prio} (read back)")),
        Ok(p) => Err(format!("set, but the thread reads back {p:?}")),
        Err(e) => Err(format!("set, but reading it back failed: {e}")),
    }
}

fn set_mlockall() -> Result<String, String> {
    use nix::sys::mman::{mlockall, MlockAllFlags};
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE)
        .map(|()| "MCL_CURRENT | MCL_FUTURE".to_string())
        .map_err(|e| {
            format!("mlockall refused: {e} (needs CAP_IPC_LOCK or a large RLIMIT_MEMLOCK)")
        })
}

fn set_slack(ns: u64) -> Result<String, String> {
    use nix::sys::prctl;
    prctl::set_timerslack(ns.max(1) as _)
        .map_err(|e| format!("prctl(PR_SET_TIMERSLACK) refused: {e}"))?;
    match prctl::get_timerslack() {
        Ok(v) if v as u64 == ns.max(1) => Ok(format!("{v} ns (read back)")),
        Ok(v) => Err(format!("set {ns} ns, reads back {v} ns")),
        Err(e) => Err(format!("set, but reading it back failed: {e}")),
    }
}

fn hold_dma_latency() -> Result<(String, File), String> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| format!("cannot open /dev/cpu_dma_latency: {e}"))?;
    f.write_all(&0i32.to_ne_bytes())
        .map_err(|e| format!("cannot write /dev/cpu_dma_latency: {e}"))?;
    Ok(("0 us, held open for the run".to_string(), f))
}

/// Apply `knobs` (and the core pin outcome) to the calling thread and
/// process; returns the certificate and the guard to keep alive.
pub fn apply(pin: Option<PinOutcome>, knobs: &RtKnobs) -> (Certificate, RtGuard) {
    let mut c = Certificate::default();
    c.knobs.push(match pin {
        None => outcome("core", None, Ok(String::new())),
        Some(p) => outcome(
            "core",
            Some(p.core.to_string()),
            if p.took_effect {
                Ok(format!("pinned to core {}", p.core))
            } else {
                Err(p.reason.unwrap_or_default())
            },
        ),
    });
    // mlockall first: page faults of later setup then happen now, not in the loop.
    c.knobs.push(outcome(
        "mlockall",
        knobs.mlockall.then(|| "MCL_CURRENT | MCL_FUTURE".into()),
        if knobs.mlockall {
            set_mlockall()
        } else {
            Ok(String::new())
        },
    ));
    c.knobs.push(outcome(
        "timer_slack",
        knobs.timer_slack_ns.map(|n| format!("{n} ns")),
        knobs.timer_slack_ns.map_or(Ok(String::new()), set_slack),
    ));
    let mut dma = None;
    c.knobs.push(outcome(
        "cpu_dma_latency",
        knobs.cpu_dma_latency.then(|| "0 us".into()),
        if knobs.cpu_dma_latency {
            hold_dma_latency().map(|(d, f)| {
                dma = Some(f);
                d
            })
        } else {
            Ok(String::new())
        },
    ));
    c.knobs.push(outcome(
        "sched_fifo",
        knobs.fifo_priority.map(|p| format!("priority {p}")),
        knobs.fifo_priority.map_or(Ok(String::new()), set_fifo),
    ));
    (c, RtGuard { _dma: dma })
}
