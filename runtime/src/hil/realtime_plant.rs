//! The realtime plant loop, generic over the device ([`Sensor`] +
//! [`Actuator`]): ticks at h against CLOCK_MONOTONIC on its own core
//! (simulated time = elapsed wall time), reads the device every tick and
//! publishes its latest state, applies each command from the first tick
//! after it arrives, runs the watchdog, and monitors every hold interval and
//! every tick. Records go to writer threads. The built-in plant runs it with
//! a [`crate::plant::SimDevice`]; a hardware driver with its own device.
//!
//! Catch-up policy: a step is due at `t0 + (n+1) h`. When the plant is
//! behind (the VM stalled it), it runs the overdue steps back to back, each
//! with the command current when that step runs, until it is on time again;
//! every step that ran more than one h late is counted, with the largest
//! deficit. Simulated time never skips. While behind, the state is
//! published every 32 steps instead of every step.

use std::fs;
use std::time::Duration;

use super::{device, io, ProcessArgs};
use crate::engine::{initial_point, Decimator, SampleStats, Summary};
use crate::exit::{self, secs, Failure};
use crate::histo::{self, NsHistogram, Percentiles};
use crate::invariance::{InvarianceWatch, Level};
use crate::monitor::{
    realtime_verdict, Classification, Effect, ExcursionRow, HoldMonitor, HoldTables, SampleRow,
    TimingRow, TrajectoryRow, ViolationRow,
};
use crate::plant::{Actuator, Sensor};
use crate::record;
use crate::recorder::{Recorder, RecorderStats};
use crate::stop::{End, Ending, StopFlag};
use crate::timing::rt::{self, Certificate};
use crate::timing::{self, mono_ns};
use crate::transport::{self, msg, PlantLink, PlantState, RunId};
use serde::Serialize;

/// Delay between the handshake and plant step 0, so the controller can
/// read the start time and sleep until it.
const START_DELAY_NS: u64 = 50_000_000;
/// While catching up, publish the state every this many steps.
const CATCH_UP_PUBLISH: u64 = 32;
/// Measure the cost of one publication every this many steps.
const PUBLISH_COST_EVERY: u64 = 256;

/// Catch-up accounting.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct CatchUp {
    /// Steps that ran more than one h after they were due.
    pub late_steps: u64,
    /// Largest lateness of a step, ns.
    pub max_deficit_ns: u64,
    /// Separate episodes of lateness.
    pub episodes: u64,
}

/// Excursions by classification.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ExcursionCounts {
    /// Preceded by a hold above tau*.
    pub assumption_broken: u64,
    /// Timing held, state left anyway.
    pub model_error: u64,
}

/// The watchdog's record.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Watchdog {
    /// Periods without a command after which the safe command is applied.
    pub periods: u64,
    /// The safe command.
    pub safe_command: f64,
    /// Times it engaged.
    pub engaged: u64,
    /// Times a command arrived again after it had engaged.
    pub resumed: u64,
    /// Plant step of the first engagement.
    pub first_engaged_step: Option<u64>,
    /// Plant steps spent under the safe command.
    pub steps_in_safe_state: u64,
}

/// What the realtime plant writes to `plant.json`.
#[derive(Debug, Serialize)]
pub struct RealtimeReport {
    /// The loop's summary (samples = the commands as applied).
    pub summary: Summary,
    /// The one-line verdict.
    pub verdict: String,
    /// How the loop ended.
    #[serde(flatten)]
    pub ending: Ending,
    /// The watchdog.
    pub watchdog: Watchdog,
    /// Commands with the same k as the one before (dropped).
    pub duplicate_commands: u64,
    /// Hold, actuation and transport tables with the threshold counts.
    pub monitor: HoldTables,
    /// Excursions by classification.
    pub excursions: ExcursionCounts,
    /// Catch-up accounting.
    pub catch_up: CatchUp,
    /// Time one plant step took (command check, integration, watch, publish), ns.
    pub step_cost_ns: Percentiles,
    /// Share of the step budget h a median / p99 step used.
    pub step_budget_use: (f64, f64),
    /// Time of the steps that picked up a command, ns.
    pub command_step_cost_ns: Percentiles,
    /// One publication of the state, ns (sampled every 256 steps).
    pub publish_cost_ns: Percentiles,
    /// Commands that were not finite: never applied; 0 held instead.
    pub non_finite_commands: u64,
    /// Commands whose k was not the previous one + 1.
    pub k_gaps: u64,
    /// Recorders: rows written and rows dropped.
    pub recorders: Vec<(String, RecorderStats)>,
    /// The real-time setup certificate.
    pub certificate: Certificate,
    /// Stale iceoryx2 nodes removed at start.
    pub stale_nodes_removed: usize,
    /// CLOCK_MONOTONIC of step 0, ns.
    pub t0_ns: u64,
    /// Process id.
    pub pid: u32,
}

/// Run the realtime plant loop over `dev`.
pub fn run<D: Sensor + Actuator>(mut dev: D, args: &ProcessArgs) -> Result<(), Failure> {
    let scn = &args.scenario;
    let h_ns_f = scn.plant.h * 1e9;
    let h_ns = h_ns_f.round() as u64;
    if h_ns < 100 || (h_ns_f - h_ns as f64).abs() > 1e-6 {
        return Err(Failure::new(
            exit::BAD_INPUT,
            format!(
                "plant.h = {}: realtime needs a whole number of nanoseconds >= 100",
                scn.plant.h
            ),
        ));
    }
    let run = RunId::new(&args.run_id)?;
    let out = &args.out;
    fs::create_dir_all(out).map_err(io)?;
    let stop = StopFlag::install().map_err(io)?;
    transport::quiet_logs();
    let stale = transport::cleanup_dead_nodes();
    let mut link = PlantLink::open_plant(&run)?;
    link.set_stop(stop.clone());
    link.wait_for_peer(secs(args.connect_timeout))?;

    // Writer threads first: they must not inherit SCHED_FIFO or the pin.
    let avoid = scn.housekeeping_core();
    let mut rec_samples =
        Recorder::<SampleRow>::spawn(&out.join("samples.csv"), 1 << 16, avoid).map_err(io)?;
    let mut rec_timing =
        Recorder::<TimingRow>::spawn(&out.join("timing.csv"), 1 << 16, avoid).map_err(io)?;
    let mut rec_viol =
        Recorder::<ViolationRow>::spawn(&out.join("violations.csv"), 1 << 14, avoid).map_err(io)?;
    let mut rec_exc =
        Recorder::<ExcursionRow>::spawn(&out.join("excursions.csv"), 1 << 14, avoid).map_err(io)?;
    let mut rec_traj =
        Recorder::<TrajectoryRow>::spawn(&out.join("trajectory.csv"), 1 << 15, avoid)
            .map_err(io)?;

    let pin = scn.plant_core.map(timing::pin_to_core);
    let (certificate, _rt_guard) = rt::apply(pin, &scn.plant_rt);
    if scn.plant_rt.require && !certificate.refused().is_empty() {
        return Err(Failure::new(
            exit::RT_REFUSED,
            format!(
                "required real-time setup refused: {:?}",
                certificate.refused()
            ),
        ));
    }

    let div = scn.divisions();
    let division = |x: f64| div.map(|d| d.classify(x).number());
    let total = scn.total_steps;
    let h = scn.plant.h;
    let x0 = dev.read(0).map_err(device)?.x;
    dev.hold_safe(scn.safe_command, 0).map_err(device)?;
    let t0 = mono_ns() + START_DELAY_NS;
    let mut st = PlantState::new();
    st.x = x0;
    st.mono_ns = t0;
    st.t0_ns = t0;
    link.send(st)?;
    timing::wait::spin_until(t0);

    let mut x = x0;
    let mut watch = InvarianceWatch::new(scn.eps, div);
    // The initial state arms the levels it is inside, as sample 0 does in lockstep.
    watch.on_sample(0, 0.0, x0);
    let mut mon = HoldMonitor::new(h, scn.tau, scn.tau_star());
    let mut stats = SampleStats::new(scn);
    let mut dec = Decimator::new(total, scn.trajectory_points);
    rec_traj.push(TrajectoryRow(initial_point(x0)));
    let mut step_cost = NsHistogram::new();
    let mut cmd_step_cost = NsHistogram::new();
    let mut publish_cost = NsHistogram::new();
    let mut catch = CatchUp::default();
    let mut exc = ExcursionCounts::default();
    let (mut u, mut u_k) = (scn.safe_command, msg::NO_COMMAND);
    let (mut non_finite, mut k_gaps, mut duplicates) = (0u64, 0u64, 0u64);
    let mut dog = Watchdog {
        periods: scn.watchdog_periods,
        safe_command: scn.safe_command,
        ..Default::default()
    };
    let watchdog_steps = scn.watchdog_periods * scn.steps_per_sample;
    let mut last_effect_step = 0u64;
    let mut safe = false;
    let mut last_k: Option<u64> = None;
    let mut last_cmd_ns = t0;
    let mut next_peer_check = t0;
    let silence_ns = (args.peer_timeout * 1e9) as u64;
    let mut was_late = false;
    let mut seq = 1u64;
    let mut n = 0u64;
    let mut controller_done = false;
    let mut end = End::Completed;

    while n < total {
        if stop.requested() {
            end = End::interrupted(&stop, false, last_k, n);
            break;
        }
        let due = t0 + (n + 1) * h_ns;
        let mut now = mono_ns();
        if now < due {
            was_late = false;
            while now < due {
                std::hint::spin_loop();
                now = mono_ns();
            }
        } else {
            let deficit = now - due;
            if deficit > h_ns {
                catch.late_steps += 1;
                if !was_late {
                    catch.episodes += 1;
                    was_late = true;
                }
            }
            catch.max_deficit_ns = catch.max_deficit_ns.max(deficit);
        }

        // Commands that arrived since the last step: the newest takes effect now.
        let mut newest: Option<msg::ControlCommand> = None;
        let mut had_cmd = false;
        loop {
            let c = match link.try_recv() {
                Ok(Some(c)) => c,
                Ok(None) => break,
                Err(e) => {
                    end = End::Failed(e.into());
                    break;
                }
            };
            if c.flags & msg::CMD_FINAL != 0 {
                controller_done = true;
                if c.flags & msg::CMD_STOP != 0 {
                    end = End::interrupted(&stop, true, last_k, n);
                }
                continue;
            }
            if last_k == Some(c.k) || newest.is_some_and(|o| o.k == c.k) {
                duplicates += 1;
                continue;
            }
            if let Some(old) = newest.replace(c) {
                let e = effect(&old, n, now);
                rec_timing.push(mon.on_superseded(&e));
            }
        }
        if !matches!(end, End::Completed) {
            break;
        }
        if let Some(c) = newest {
            let uc = if c.u.is_finite() {
                c.u
            } else {
                non_finite += 1;
                scn.safe_command
            };
            if last_k.is_some_and(|l| c.k != l + 1) {
                k_gaps += 1;
            }
            last_k = Some(c.k);
            let eff = match dev.write(uc, c.x_sampled, n) {
                Ok(t) => t,
                Err(e) => {
                    end = End::Failed(device(e));
                    break;
                }
            };
            let mut e = effect(&c, eff, now);
            e.u = uc;
            let ended = mon.on_effect(e, x);
            if let Some(v) = mon.initial_violation.take() {
                rec_viol.push(v);
            }
            if let Some(end) = ended {
                stats.add(&end.sample);
                rec_samples.push(SampleRow(end.sample, division(end.sample.x)));
                rec_timing.push(end.timing);
                if let Some(v) = end.violation {
                    rec_viol.push(v);
                }
            }
            watch.on_sample(c.k, c.state_step as f64 * h, c.x_sampled);
            u = uc;
            u_k = c.k;
            last_cmd_ns = now;
            last_effect_step = n;
            had_cmd = true;
            if safe {
                safe = false;
                dog.resumed += 1;
            }
        } else if !safe && n - last_effect_step >= watchdog_steps {
            // The controller fell silent: hold the safe command until it is back.
            safe = true;
            u = scn.safe_command;
            if let Err(e) = dev.hold_safe(u, n) {
                end = End::Failed(device(e));
                break;
            }
            rec_timing.push(mon.on_safe(n, now));
            dog.engaged += 1;
            dog.first_engaged_step.get_or_insert(n);
        }
        if safe {
            dog.steps_in_safe_state += 1;
        }
        let m = match dev.read(n + 1) {
            Ok(m) => m,
            Err(e) => {
                end = End::Failed(device(e));
                break;
            }
        };
        x = m.x;
        let m_tick = m.tick;
        n += 1;
        let started = watch.observe(n, x);
        if started != 0 {
            let (class, open, recent) = mon.classify(n);
            for (i, level) in Level::ALL.iter().enumerate() {
                if started & (1 << i) != 0 {
                    match class {
                        Classification::AssumptionBroken => exc.assumption_broken += 1,
                        Classification::ModelError => exc.model_error += 1,
                    }
                    rec_exc.push(ExcursionRow {
                        step: n,
                        t: n as f64 * h,
                        level: *level,
                        x,
                        classification: class,
                        open_hold_steps: open,
                        recent_hold_steps: recent,
                    });
                }
            }
        }
        if let Some(p) = dec.push(|| n as f64 * h, x, u) {
            rec_traj.push(TrajectoryRow(p));
        }
        // Catching up, publish every CATCH_UP_PUBLISH steps only: the channel
        // keeps just the newest state anyway, and the plant gets back on
        // time sooner.
        let every = if was_late {
            CATCH_UP_PUBLISH.max(scn.publish_every)
        } else {
            scn.publish_every
        };
        if n.is_multiple_of(every) || n == total {
            let measure = n.is_multiple_of(PUBLISH_COST_EVERY);
            let before = if measure { mono_ns() } else { 0 };
            let mut m = PlantState::new();
            if safe {
                m.flags = msg::STATE_SAFE;
            }
            m.seq = seq;
            m.step = m_tick;
            m.t = m_tick as f64 * h;
            m.x = x;
            m.u_applied = u;
            m.u_k = u_k;
            m.mono_ns = now;
            m.t0_ns = t0;
            if let Err(e) = link.send(m) {
                end = End::Failed(e.into());
                break;
            }
            seq += 1;
            if measure {
                publish_cost.record(mono_ns() - before);
            }
        }
        let done = mono_ns();
        step_cost.record(done - now);
        if had_cmd {
            cmd_step_cost.record(done - now);
        }

        // A silent controller (the watchdog holds the safe command by now):
        // look at its liveness, which costs ~150 us, so only then.
        if safe && done >= next_peer_check {
            next_peer_check = done + 20_000_000;
            if let Err(e) = link.check_peer() {
                end = End::Failed(e.into());
                break;
            }
            if done.saturating_sub(last_cmd_ns) > silence_ns && !controller_done {
                end = End::Failed(
                    transport::WaitError::Timeout(Duration::from_nanos(silence_ns)).into(),
                );
                break;
            }
        }
    }
    let end_ns = mono_ns();
    let wall = (end_ns - t0) as f64 * 1e-9;
    if let Some(end) = mon.on_end(n, end_ns, x) {
        stats.add(&end.sample);
        rec_samples.push(SampleRow(end.sample, division(end.sample.x)));
        rec_timing.push(end.timing);
    }
    if let Some(p) = dec.flush(n as f64 * h, x, u) {
        rec_traj.push(TrajectoryRow(p));
    }

    // Tell the controller the run is over (or stopped); wait for its last word.
    if !matches!(end, End::Failed(_)) {
        let mut fin = PlantState::new();
        fin.flags = msg::STATE_FINAL;
        if matches!(end, End::Interrupted(_)) {
            fin.flags |= msg::STATE_STOP;
        }
        fin.seq = seq;
        fin.step = n;
        fin.t = n as f64 * h;
        fin.x = x;
        fin.mono_ns = mono_ns();
        fin.t0_ns = t0;
        let _ = link.send(fin);
        if !controller_done {
            let _ = link.recv_until(Duration::from_millis(1000), |c| {
                c.flags & msg::CMD_FINAL != 0
            });
        }
    }

    let recorders = vec![
        ("samples.csv".to_string(), rec_samples.finish().map_err(io)?),
        ("timing.csv".to_string(), rec_timing.finish().map_err(io)?),
        ("violations.csv".to_string(), rec_viol.finish().map_err(io)?),
        ("excursions.csv".to_string(), rec_exc.finish().map_err(io)?),
        ("trajectory.csv".to_string(), rec_traj.finish().map_err(io)?),
    ];
    histo::write_interval_log(
        &out.join("plant.hlog"),
        std::time::SystemTime::now() - Duration::from_secs_f64(wall),
        Duration::from_secs_f64(wall),
        &[
            ("hold_ns", &mon.hold_ns),
            ("hold_wall_ns", &mon.hold_wall_ns),
            ("actuation_ns", &mon.actuation_ns),
            ("transport_ns", &mon.transport_ns),
            ("step_cost_ns", &step_cost),
        ],
    )
    .map_err(io)?;
    let summary = stats.summarize(scn, "realtime", &watch, x, n, wall);
    let sc = step_cost.percentiles();
    let tables = mon.tables();
    let mut verdict = realtime_verdict(&summary, &tables, exc.assumption_broken, exc.model_error);
    if dog.engaged > 0 {
        verdict = format!(
            "{verdict}; WATCHDOG engaged {} time(s): the safe command u = {} was held for {} steps",
            dog.engaged, dog.safe_command, dog.steps_in_safe_state
        );
    }
    let verdict = end.verdict(verdict);
    let report = RealtimeReport {
        verdict,
        ending: end.ending(),
        watchdog: dog,
        duplicate_commands: duplicates,
        summary,
        monitor: tables,
        excursions: exc,
        catch_up: catch,
        step_cost_ns: sc,
        step_budget_use: (sc.p50 as f64 / h_ns as f64, sc.p99 as f64 / h_ns as f64),
        command_step_cost_ns: cmd_step_cost.percentiles(),
        publish_cost_ns: publish_cost.percentiles(),
        non_finite_commands: non_finite,
        k_gaps,
        recorders,
        certificate,
        stale_nodes_removed: stale,
        t0_ns: t0,
        pid: std::process::id(),
    };
    record::write_json(&out.join("plant.json"), &report).map_err(io)?;
    end.into_result()
}

fn effect(c: &msg::ControlCommand, n: u64, now: u64) -> Effect {
    Effect {
        k: c.k,
        u: c.u,
        x_sampled: c.x_sampled,
        state_step: c.state_step,
        effect_step: n,
        effect_ns: now,
        publish_ns: c.publish_ns,
    }
}
