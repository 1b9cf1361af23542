//! Realtime controller: pinned to its core, wakes at absolute deadlines
//! `t0 + k tau` (with the scenario's wait strategy), samples the newest
//! plant state (with deadline actuation: waits for the plant's latched
//! sample `k`), computes `u_k`, publishes it; the plant holds it until
//! `u_{k+1}` takes effect. An injected stretch delays that one wake-up; the
//! grid stays absolute. Records period, wake-up latency, staleness and
//! compute time; rows go to a writer thread.

use std::time::Duration;

use tauguard::exit::{secs, Failure};
use tauguard::histo;
use tauguard::monitor::TickMonitor;
use tauguard::outcome::End;
use tauguard::records::write_json;
use tauguard::records::writer::{Overflow, Recorder};
use tauguard::report::ControllerSide;
use tauguard::rows::TickRow;
use tauguard::scenario::{Actuation, OverrunPolicy};
use tauguard::shell::{self, io, ProcessArgs};
use tauguard::timing::mono_ns;
use tauguard::timing::wait::{self, WaitKind, WaitStrategy};
use tauguard::transport::{msg, ControlCommand, WaitError};

use crate::{Control, TransportFaults};
use tauguard::control::Controller;

/// Ticks without a new plant state after which the state counts as stale:
/// the controller then publishes nothing and checks the plant's liveness.
const STALE_TICKS: u64 = 10;

/// Run the realtime controller with the scenario's law.
pub fn run(args: &ProcessArgs) -> Result<(), Failure> {
    run_with(args, Control::of(&args.scenario))
}

/// Run the realtime controller with `law`.
pub fn run_with<C: Controller>(args: &ProcessArgs, mut law: Control<C>) -> Result<(), Failure> {
    let scn = &args.scenario;
    std::fs::create_dir_all(&args.out).map_err(io)?;
    let mut rec = Recorder::<TickRow>::spawn(
        &args.out.join("controller.csv"),
        1 << 16,
        scn.housekeeping_core(),
        Overflow::Drop,
    )
    .map_err(io)?;
    let (pin, certificate, _rt_guard) =
        shell::realtime_setup(scn.controller_core, &scn.controller_rt)?;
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

    let mut sh = shell::open_controller(args)?;
    let stop = sh.stop.clone();
    // The plant's first message carries t0, the CLOCK_MONOTONIC of step 0.
    let first = sh
        .link
        .recv_until(secs(args.connect_timeout), |s| s.t0_ns != 0)?;
    let latched = matches!(scn.actuation, Actuation::Deadline { .. });
    let mut faults = TransportFaults::new(scn);
    let mut samples_missed = 0u64;
    let mut last_answered: Option<u64> = None;
    let t0 = first.t0_ns;
    let end_ns = t0 + (scn.duration * 1e9).round() as u64;
    // Sample indices of the run: deadlines t0 + k tau before the end.
    let k_end = (end_ns - t0).div_ceil(tau_ns);
    let silence_ns = (args.peer_timeout * 1e9) as u64;
    let tag = tauguard::transport::msg::run_tag(&args.run_id);
    let mut mon = TickMonitor::new(tau_ns);
    let mut latest = first;
    let mut k = 0u64;
    let mut completed = false;
    let mut last_step = u64::MAX;
    let mut stale_ticks = 0u64;
    let mut stale_skipped = 0u64;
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
        // An injected stretch delays this one wake-up.
        let stretch = faults.plan().at(k).stretch_steps * h_ns;
        let wake = strategy.wait_until(deadline + stretch);
        let mut fresh = false;
        // The sample index this tick answers: the tick's own, or with
        // deadline actuation the plant's latched sample.
        let mut answer = k;
        if latched {
            // Deadline actuation: the plant latches sample k m at about this
            // instant. Wait for a sample newer than the last one answered,
            // up to the next deadline; the plant's index is the one that
            // counts (a plant behind wall time latches older indices).
            match sh.link.poll_until(deadline + tau_ns, |s| {
                last_answered.is_none_or(|a| s.seq > a) || s.flags & msg::STATE_FINAL != 0
            }) {
                Ok(Some(s)) => {
                    if s.flags & msg::STATE_FINAL != 0 {
                        completed = s.flags & msg::STATE_STOP == 0;
                        if !completed {
                            end = End::interrupted(&stop, true, last_answered, 0);
                        }
                        break;
                    }
                    if let Some(a) = last_answered {
                        samples_missed += s.seq - a - 1;
                    }
                    latest = s;
                    fresh = true;
                    answer = s.seq;
                }
                Ok(None) => {
                    // No new sample this period: nothing to answer.
                    rec.push(mon.on_missed(k, deadline));
                    k += 1;
                    if sh.stop.requested() {
                        end = End::interrupted(&stop, false, last_answered, 0);
                        break;
                    }
                    if wake >= next_peer_check {
                        next_peer_check = wake + 20_000_000;
                        if let Err(e) = sh.link.check_peer() {
                            end = End::Failed(e.into());
                            break;
                        }
                    }
                    if wake.saturating_sub(t0 + latest.step * h_ns) > silence_ns {
                        end = End::Failed(
                            WaitError::Timeout(Duration::from_nanos(silence_ns)).into(),
                        );
                        break;
                    }
                    continue;
                }
                Err(e) => {
                    end = End::Failed(e.into());
                    break;
                }
            }
        }
        loop {
            match sh.link.try_recv() {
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
        if latched {
            // A newer sample may have come while this one was read.
            answer = latest.seq;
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
                if let Err(e) = sh.link.check_peer() {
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
        let u = law.compute(answer, &latest);
        let c = ControlCommand::answering(answer, u, &latest, wake, mono_ns(), tag);
        if let Err(e) = faults.send(&mut sh.link, c) {
            end = End::Failed(e.into());
            break;
        }
        last_answered = Some(answer);
        rec.push(mon.on_sent(
            answer,
            deadline,
            wake,
            c.publish_ns,
            state_time,
            latest.step,
            latest.sigma,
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
    if end.is_completed() && !completed {
        // Wait for the plant's end of run (it integrates up to the duration).
        let r = sh.link.recv_until(
            Duration::from_secs_f64(args.peer_timeout.max(0.5) + 1.0),
            |s| s.flags & msg::STATE_FINAL != 0,
        );
        completed = r.is_ok();
    }
    sh.say_final(&end, k);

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
    let report = ControllerSide {
        samples: mon.sent,
        completed,
        ending: Some(end.ending()),
        non_finite_states: law.non_finite_states,
        monitor: Some(mon.tables()),
        wait: Some(strategy),
        margin_calibrated: calibrated,
        overrun: Some(scn.overrun),
        stale_skipped,
        samples_missed,
        recorder: Some(recorder),
        certificate: Some(certificate),
        pin,
        pid: std::process::id(),
        ..ControllerSide::default()
    };
    write_json(&args.out.join("controller.json"), &report).map_err(io)?;
    match end {
        End::Completed if !completed => Err(Failure::new(
            tauguard::exit::PEER_LOST,
            "the plant never sent its end-of-run message",
        )),
        other => other.into_result(),
    }
}
