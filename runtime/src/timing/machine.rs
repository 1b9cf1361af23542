//! The machine facts that decide timing numbers: kernel and preemption
//! model, PREEMPT_RT, clocksource, isolated cores, hypervisor, RT
//! throttling, and whether SCHED_FIFO and mlockall can be had here.

use serde::{Deserialize, Serialize};

/// What this machine is, as far as timing goes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MachineFacts {
    /// `uname -r`.
    pub kernel_release: String,
    /// `uname -v` (names PREEMPT, PREEMPT_DYNAMIC or PREEMPT_RT).
    pub kernel_version: String,
    /// The preemption model, from debugfs when readable, else from `uname -v`.
    pub preemption: String,
    /// `/sys/kernel/realtime` reads 1 (a PREEMPT_RT kernel).
    pub preempt_rt: bool,
    /// The current clocksource.
    pub clocksource: String,
    /// `/sys/devices/system/cpu/isolated` (empty: none).
    pub isolated_cpus: String,
    /// `/sys/devices/system/cpu/nohz_full` (empty: none).
    pub nohz_full: String,
    /// Cores this process may use.
    pub cores: Vec<usize>,
    /// CPU model.
    pub cpu_model: String,
    /// The CPU reports running under a hypervisor.
    pub hypervisor: bool,
    /// `/proc/sys/kernel/sched_rt_runtime_us` (950000: RT tasks throttled
    /// to 95% of each second; -1: no throttling).
    pub rt_runtime_us: String,
    /// SCHED_FIFO could be set on a thread here.
    pub sched_fifo_available: bool,
    /// mlockall could be called here.
    pub mlockall_available: bool,
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// Read the machine facts. Probes SCHED_FIFO and mlockall in a scratch
/// thread (undone afterwards: the thread exits; munlockall is called).
pub fn facts() -> MachineFacts {
    let version = read("/proc/sys/kernel/version");
    let debug = read("/sys/kernel/debug/sched/preempt");
    let preemption = if !debug.is_empty() {
        // e.g. "none voluntary (full) lazy": the parenthesised one is active
        debug
            .split_whitespace()
            .find(|w| w.starts_with('('))
            .map(|w| w.trim_matches(|c| c == '(' || c == ')').to_string())
            .unwrap_or(debug)
    } else if version.contains("PREEMPT_RT") {
        "PREEMPT_RT".into()
    } else if version.contains("PREEMPT_DYNAMIC") {
        "PREEMPT_DYNAMIC (model not readable without debugfs)".into()
    } else if version.contains("PREEMPT") {
        "PREEMPT".into()
    } else {
        "none/voluntary".into()
    };
    let cpuinfo = read("/proc/cpuinfo");
    let cpu_model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let hypervisor = cpuinfo
        .lines()
        .find(|l| l.starts_with("flags"))
        .is_some_and(|l| l.split_whitespace().any(|f| f == "hypervisor"));
    let fifo = std::thread::spawn(|| {
        let knobs = super::rt::RtKnobs {
            fifo_priority: Some(1),
            ..Default::default()
        };
        let (c, _g) = super::rt::apply(None, &knobs);
        c.knobs
            .iter()
            .any(|k| k.knob == "sched_fifo" && k.took_effect)
    })
    .join()
    .unwrap_or(false);
    let mlock = {
        use nix::sys::mman::{mlockall, munlockall, MlockAllFlags};
        let ok = mlockall(MlockAllFlags::MCL_CURRENT).is_ok();
        let _ = munlockall();
        ok
    };
    MachineFacts {
        kernel_release: read("/proc/sys/kernel/osrelease"),
        kernel_version: version.clone(),
        preemption,
        preempt_rt: read("/sys/kernel/realtime") == "1",
        clocksource: read("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
        isolated_cpus: read("/sys/devices/system/cpu/isolated"),
        nohz_full: read("/sys/devices/system/cpu/nohz_full"),
        cores: super::available_cores(),
        cpu_model,
        hypervisor,
        rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us"),
        sched_fifo_available: fifo,
        mlockall_available: mlock,
    }
}
