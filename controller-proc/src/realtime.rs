//! Realtime controller: pinned to its core, wakes at absolute deadlines
//! `t0 + k tau` (with the scenario's wait strategy), samples the newest
//! plant state, computes `u_k`, publishes it; the plant holds it until
//! `u_{k+1}` arrives. Records period, wake-up latency, staleness and
//! compute time; rows go to a writer thread.

use std::fs;
use std::time::Duration;

use serde::Serialize;
use tauguard::control::Law;
use tauguard::exit::{self, secs, Failure};
use tauguard::histo;
use tauguard::monitor::{TickMonitor, TickRow, TickTables};
use tauguard::record;
use tauguard::recorder::{Recorder, RecorderStats};
use tauguard::scenario::OverrunPolicy;
use tauguard::stop::{End, Ending, StopFlag};
use tauguard::timing::rt::{self, Certificate};
use tauguard::timing::wait::{self, WaitKind, WaitStrategy};
use tauguard::timing::{self, mono_ns};
use tauguard::transport::{self, msg, ControlCommand, ControllerLink, RunId, WaitError};
use tauguard::Scenario;

/// Ticks without a new plant state after which the state counts as stale:
/// the controller then publishes nothing and checks the plant's liveness.
const STALE_TICKS: u64 = 10;

use crate::{law_or_safe, Args};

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
    /// How the loop ended.
    #[serde(flatten)]
    pub ending: Ending,
    /// Ticks that published nothing because the plant's state was stale.
    pub stale_skipped: u64,
    /// States that were not finite: the safe command was sent instead.
    pub non_finite_states: u64,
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
    let stop = StopFlag::install().map_err(io)?;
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
    link.set_stop(stop.clone());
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
    let mut stale_ticks = 0u64;
    let mut stale_skipped = 0u64;
    let mut non_finite = 0u64;
    let mut next_peer_check = 0u64;
    let mut end = End::Completed;
    loop {
        let deadline = t0 + k * tau_ns;
        if deadline >= end_ns {
            break;
        }
        if stop.requested() {
            end = End::interrupted(&stop, false, k.checked_sub(1), 0);
            break;
        }
        let wake = strategy.wait_until(deadline);
        let mut fresh = false;
        loop {
            match link.try_recv() {
                Ok(Some(s)) => {
                    if s.flags & msg::STATE_FINAL != 0 {
                        if s.flags & msg::STATE_STOP != 0 {
                            end = End::interrupted(&stop, true, k.checked_sub(1), 0);
                        } else {
                            completed = true;
                        }
                    }
                    latest = s;
                    fresh = true;
                }
                Ok(None) => break,
                Err(e) => {
                    end = End::Failed(e.into());
                    break;
                }
            }
        }
        if completed || !matches!(end, End::Completed) {
            break;
        }
        if !fresh || latest.step == last_step {
            mon.no_new_state += 1;
            stale_ticks += 1;
        } else {
            stale_ticks = 0;
        }
        last_step = latest.step;
        let state_time = t0 + latest.step * h_ns;
        if stale_ticks >= STALE_TICKS {
            // The plant's state is stale: publish nothing on it, and find out
            // whether the plant is gone (the plant holds its safe command
            // meanwhile, by its watchdog).
            stale_skipped += 1;
            if wake >= next_peer_check {
                next_peer_check = wake + 20_000_000;
                if let Err(e) = link.check_peer() {
                    end = End::Failed(e.into());
                    break;
                }
            }
            if wake.saturating_sub(state_time) > silence_ns {
                end = End::Failed(WaitError::Timeout(Duration::from_nanos(silence_ns)).into());
                break;
            }
            rec.push(mon.on_missed(k, deadline));
            k += 1;
            continue;
        }
        let u = law_or_safe(&mut law, latest.x, scn.safe_command, &mut non_finite);
        let c = ControlCommand::answering(k, u, &latest, wake, mono_ns());
        if let Err(e) = link.send(c) {
            end = End::Failed(e.into());
            break;
        }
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
    match &end {
        End::Completed => {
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
            let _ = link.send(ack);
        }
        End::Interrupted(i) if i.by != "peer" => {
            let mut bye = ControlCommand::new();
            bye.flags = msg::CMD_FINAL | msg::CMD_STOP;
            bye.k = k;
            let _ = link.send(bye);
        }
        _ => {}
    }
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
        ending: end.ending(),
        stale_skipped,
        non_finite_states: non_finite,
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
    match end {
        End::Completed if !completed => Err(Failure::new(
            exit::PEER_LOST,
            "the plant never sent its end-of-run message",
        )),
        other => other.into_result(),
    }
}
