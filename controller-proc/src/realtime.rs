//! Realtime controller: pinned to its core, wakes at absolute deadlines
//! `t0 + k tau` (with the scenario's wait strategy), samples the newest
//! plant state, computes `u_k`, publishes it; the plant holds it until
//! `u_{k+1}` arrives. Records period, wake-up latency, staleness and
//! compute time; rows go to a writer thread.

use std::fs;
use std::time::Duration;

use serde::Serialize;
use tauguard::control::{ControlLaw, Law};
use tauguard::exit::{self, secs, Failure};
use tauguard::histo;
use tauguard::monitor::{TickMonitor, TickRow, TickTables};
use tauguard::record;
use tauguard::recorder::{Recorder, RecorderStats};
use tauguard::scenario::OverrunPolicy;
use tauguard::timing::rt::{self, Certificate};
use tauguard::timing::wait::{self, WaitKind, WaitStrategy};
use tauguard::timing::{self, mono_ns};
use tauguard::transport::{self, msg, ControlCommand, ControllerLink, RunId, WaitError};
use tauguard::Scenario;

use crate::Args;

/// What the realtime controller writes to `controller.json`.
#[derive(Debug, Serialize)]
pub struct RealtimeControllerReport {
    /// Samples sent.
    pub samples: u64,
    /// Period, wake-up latency, staleness, compute; overruns and misses.
    pub monitor: TickTables,
    /// The wait strategy used (with the margin, calibrated or given).
    pub wait: WaitStrategy,
    /// Whether the margin was calibrated at start.
    pub margin_calibrated: bool,
    /// The overrun policy.
    pub overrun: OverrunPolicy,
    /// Whether the run ended by the plant's final message.
    pub completed: bool,
    /// The controller.csv recorder.
    pub recorder: RecorderStats,
    /// The real-time setup certificate.
    pub certificate: Certificate,
    /// Process id.
    pub pid: u32,
}

fn io(e: std::io::Error) -> Failure {
    Failure::new(exit::IO, e)
}

/// Run the realtime controller.
pub fn run(args: &Args) -> Result<(), Failure> {
    let scn = Scenario::load(&args.scenario).map_err(|e| Failure::new(exit::BAD_INPUT, e))?;
    let run = RunId::new(&args.run_id)?;
    fs::create_dir_all(&args.out).map_err(io)?;
    transport::quiet_logs();
    transport::cleanup_dead_nodes();
    let mut rec = Recorder::<TickRow>::spawn(
        &args.out.join("controller.csv"),
        1 << 16,
        scn.housekeeping_core(),
    )
    .map_err(io)?;

    let pin = scn.controller_core.map(timing::pin_to_core);
    let (certificate, _rt_guard) = rt::apply(pin, &scn.controller_rt);
    if scn.controller_rt.require && !certificate.refused().is_empty() {
        return Err(Failure::new(
            exit::RT_REFUSED,
            format!(
                "required real-time setup refused: {:?}",
                certificate.refused()
            ),
        ));
    }
    let tau_ns = (scn.tau * 1e9).round() as u64;
    let h_ns = (scn.plant.h * 1e9).round() as u64;
    // Calibrate the hybrid margin pinned and with the knobs in force, and
    // before connecting: the plant's clock starts once both are connected.
    let (margin_ns, calibrated) = match (scn.wait, scn.hybrid_margin_ns) {
        (WaitKind::Hybrid, None) => (
            wait::calibrate_margin(tau_ns.min(500_000), 100).min(tau_ns / 2),
            true,
        ),
        (_, Some(m)) => (m, false),
        _ => (0, false),
    };
    let strategy = WaitStrategy {
        kind: scn.wait,
        margin_ns,
    };

    let mut link = ControllerLink::open_controller(&run)?;
    link.wait_for_peer(secs(args.connect_timeout))?;
    // The plant's first message carries t0, the CLOCK_MONOTONIC of step 0.
    let first = link.recv_until(secs(args.connect_timeout), |s| s.t0_ns != 0)?;
    let t0 = first.t0_ns;
    let end_ns = t0 + (scn.duration * 1e9).round() as u64;
    // Sample indices of the run: deadlines t0 + k tau before the end.
    let k_end = (end_ns - t0).div_ceil(tau_ns);
    let silence_ns = (args.peer_timeout * 1e9) as u64;
    let mut law = Law(scn.law);
    let mut mon = TickMonitor::new(tau_ns);
    let mut latest = first;
    let mut k = 0u64;
    let mut completed = false;
    let mut last_step = u64::MAX;
    loop {
        let deadline = t0 + k * tau_ns;
        if deadline >= end_ns {
            break;
        }
        let wake = strategy.wait_until(deadline);
        let mut fresh = false;
        while let Some(s) = link.try_recv()? {
            if s.flags & msg::STATE_FINAL != 0 {
                completed = true;
            }
            latest = s;
            fresh = true;
        }
        if completed {
            break;
        }
        if !fresh || latest.step == last_step {
            mon.no_new_state += 1;
        }
        last_step = latest.step;
        let state_time = t0 + latest.step * h_ns;
        if wake.saturating_sub(state_time) > silence_ns {
            // The plant's state is stale: stop publishing (issue: the plant
            // then holds its safe command) and say why.
            let e = match link.check_peer() {
                Err(e) => e,
                Ok(()) => WaitError::Timeout(Duration::from_nanos(silence_ns)),
            };
            rec.finish().map_err(io)?;
            return Err(e.into());
        }
        let u = law.step(latest.x);
        let mut c = ControlCommand::new();
        c.k = k;
        c.u = u;
        c.x_sampled = latest.x;
        c.state_seq = latest.seq;
        c.state_step = latest.step;
        c.wake_ns = wake;
        c.publish_ns = mono_ns();
        link.send(c)?;
        rec.push(mon.on_sent(
            k,
            deadline,
            wake,
            c.publish_ns,
            state_time,
            latest.step,
            latest.x,
            u,
        ));

        let now = mono_ns();
        let next = deadline + tau_ns;
        if now >= next {
            mon.overruns += 1;
            match scn.overrun {
                OverrunPolicy::Catchup => k += 1,
                OverrunPolicy::Skip => {
                    // The next deadline still ahead; the ones in between are missed.
                    let ahead = (now - t0) / tau_ns + 1;
                    for m in k + 1..ahead.min(k_end) {
                        rec.push(mon.on_missed(m, t0 + m * tau_ns));
                    }
                    k = ahead;
                }
            }
        } else {
            k += 1;
        }
    }
    // Wait for the plant's end of run (it integrates up to the duration).
    if !completed {
        let r = link.recv_until(
            Duration::from_secs_f64(args.peer_timeout.max(0.5) + 1.0),
            |s| s.flags & msg::STATE_FINAL != 0,
        );
        completed = r.is_ok();
    }
    let mut ack = ControlCommand::new();
    ack.flags = msg::CMD_FINAL;
    ack.k = k;
    link.send(ack)?;
    // Give the plant a moment to read it before the publisher goes away.
    std::thread::sleep(Duration::from_millis(20));

    let recorder = rec.finish().map_err(io)?;
    let wall = Duration::from_nanos(mono_ns().saturating_sub(t0));
    histo::write_interval_log(
        &args.out.join("controller.hlog"),
        std::time::SystemTime::now() - wall,
        wall,
        &[
            ("period_ns", &mon.period_ns),
            ("period_error_ns", &mon.period_error_ns),
            ("wake_latency_ns", &mon.wake_latency_ns),
            ("staleness_ns", &mon.staleness_ns),
            ("compute_ns", &mon.compute_ns),
        ],
    )
    .map_err(io)?;
    let report = RealtimeControllerReport {
        samples: mon.sent,
        monitor: mon.tables(),
        wait: strategy,
        margin_calibrated: calibrated,
        overrun: scn.overrun,
        completed,
        recorder,
        certificate,
        pid: std::process::id(),
    };
    record::write_json(&args.out.join("controller.json"), &report).map_err(io)?;
    if !completed {
        return Err(Failure::new(
            exit::PEER_LOST,
            "the plant never sent its end-of-run message",
        ));
    }
    Ok(())
}
