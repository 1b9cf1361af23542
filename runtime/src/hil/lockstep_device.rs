//! The lockstep plant loop for any device ([`Sensor`] + [`Actuator`]): the
//! plant side is the time master; it reads `x_k` at `t_k`, publishes it,
//! waits for `u_k`, writes it to the device and reads the device at every
//! tick of the interval (the invariance watch sees each one). It records
//! what the built-in lockstep plant records. (The built-in simulated plant
//! runs its own faster loop, bit-identical to the in-process engine.)

use std::fs;
use std::time::Duration;

use serde::Serialize;

use super::{device, io, ProcessArgs};
use crate::engine::{initial_point, Decimator, SampleRecord, SampleStats, Summary};
use crate::exit::{secs, Failure};
use crate::invariance::InvarianceWatch;
use crate::monitor::{Effect, HoldMonitor, HoldTables};
use crate::plant::{Actuator, Sensor};
use crate::record::{self, CsvStream};
use crate::stop::{End, Ending, StopFlag};
use crate::transport::{self, msg, PlantLink, PlantState, RunId, WaitError};

/// What the lockstep device loop writes to `plant.json`.
#[derive(Debug, Serialize)]
pub struct DeviceReport {
    /// The loop's summary.
    pub summary: Summary,
    /// The one-line verdict.
    pub verdict: String,
    /// How the loop ended.
    #[serde(flatten)]
    pub ending: Ending,
    /// Hold intervals against tau*, 1.1 tau and 2 tau.
    pub monitor: HoldTables,
    /// Commands that were not finite (the safe command was applied).
    pub non_finite_commands: u64,
    /// Commands with another sample index than the one awaited (dropped).
    pub unexpected_commands: u64,
    /// Process id.
    pub pid: u32,
}

/// Run the lockstep loop over `dev`.
pub fn run<D: Sensor + Actuator>(mut dev: D, args: &ProcessArgs) -> Result<(), Failure> {
    let scn = &args.scenario;
    let run = RunId::new(&args.run_id)?;
    fs::create_dir_all(&args.out).map_err(io)?;
    let stop = StopFlag::install().map_err(io)?;
    transport::quiet_logs();
    transport::cleanup_dead_nodes();
    let mut link = PlantLink::open_plant(&run)?;
    link.set_stop(stop.clone());
    link.wait_for_peer(secs(args.connect_timeout))?;
    let timeout = secs(args.peer_timeout);

    let h = scn.plant.h;
    let div = scn.divisions();
    let mut samples =
        CsvStream::create(&args.out.join("samples.csv"), record::SAMPLES_HEADER).map_err(io)?;
    let mut stats = SampleStats::new(scn);
    let mut watch = InvarianceWatch::new(scn.eps, div);
    let mut mon = HoldMonitor::new(h, scn.tau, scn.tau_star());
    let mut dec = Decimator::new(scn.total_steps, scn.trajectory_points);
    let mut x = dev.read(0).map_err(device)?.x;
    dev.hold_safe(scn.safe_command, 0).map_err(device)?;
    let mut trajectory = vec![initial_point(x)];
    let (mut non_finite, mut unexpected) = (0u64, 0u64);
    let mut applied: Option<u64> = None;
    let start = std::time::Instant::now();
    let mut t = 0u64;
    let mut k = 0u64;
    let end = loop {
        if t >= scn.total_steps {
            break End::Completed;
        }
        if stop.requested() {
            break End::interrupted(&stop, false, applied, t);
        }
        let x_k = x;
        watch.on_sample(k, t as f64 * h, x_k);
        let mut m = PlantState::new();
        m.seq = k;
        m.step = t;
        m.t = t as f64 * h;
        m.x = x_k;
        m.mono_ns = crate::timing::mono_ns();
        if let Err(e) = link.send(m) {
            break End::Failed(e.into());
        }
        let cmd = match link.recv_until(timeout, |c| {
            let ok = c.k == k || c.flags & msg::CMD_FINAL != 0;
            unexpected += u64::from(!ok);
            ok
        }) {
            Ok(c) => c,
            Err(WaitError::Stopped) => break End::interrupted(&stop, false, applied, t),
            Err(e) => break End::Failed(e.into()),
        };
        if cmd.flags & msg::CMD_FINAL != 0 {
            break End::interrupted(&stop, true, applied, t);
        }
        let u = if cmd.u.is_finite() {
            cmd.u
        } else {
            non_finite += 1;
            scn.safe_command
        };
        let eff = match dev.write(u, x_k, t) {
            Ok(e) => e,
            Err(e) => break End::Failed(device(e)),
        };
        let e = Effect {
            k,
            u,
            x_sampled: x_k,
            state_step: t,
            effect_step: eff,
            effect_ns: 0,
            publish_ns: 0,
        };
        let _ = mon.on_effect(e, x);
        let steps = scn.steps_per_sample.min(scn.total_steps - t);
        let mut failed = None;
        for n in t + 1..=t + steps {
            match dev.read(n) {
                Ok(r) => x = r.x,
                Err(e) => {
                    failed = Some(device(e));
                    break;
                }
            }
            watch.observe(n, x);
            if let Some(p) = dec.push(|| n as f64 * h, x, u) {
                trajectory.push(p);
            }
        }
        if let Some(f) = failed {
            break End::Failed(f);
        }
        let r = SampleRecord {
            k,
            t: t as f64 * h,
            x: x_k,
            u,
            steps,
        };
        stats.add(&r);
        record::sample_row(samples.row(), &r, div.map(|d| d.classify(r.x).number()));
        samples.maybe_flush().map_err(io)?;
        applied = Some(k);
        t += steps;
        k += 1;
    };
    samples.finish().map_err(io)?;
    if !matches!(end, End::Failed(_)) {
        let mut fin = PlantState::new();
        fin.flags = msg::STATE_FINAL;
        if matches!(end, End::Interrupted(_)) {
            fin.flags |= msg::STATE_STOP;
        }
        fin.seq = k;
        fin.step = t;
        fin.x = x;
        let _ = link.send(fin);
        if matches!(end, End::Completed) {
            let _ = link.recv_until(Duration::from_millis(500), |c| {
                c.flags & msg::CMD_FINAL != 0
            });
        }
    }
    if let Some(p) = dec.flush(t as f64 * h, x, trajectory.last().map_or(0.0, |p| p.u)) {
        trajectory.push(p);
    }
    record::write_atomic(
        &args.out.join("trajectory.csv"),
        record::trajectory_csv(&trajectory).as_bytes(),
    )
    .map_err(io)?;
    let _ = mon.on_end(t, 0, x);
    let tables = mon.tables();
    let mut summary = stats.summarize(scn, "lockstep", &watch, x, t, start.elapsed().as_secs_f64());
    summary.holds = Some(tables.counts);
    let verdict = end.verdict(summary.verdict());
    let report = DeviceReport {
        summary,
        verdict,
        ending: end.ending(),
        monitor: tables,
        non_finite_commands: non_finite,
        unexpected_commands: unexpected,
        pid: std::process::id(),
    };
    record::write_json(&args.out.join("plant.json"), &report).map_err(io)?;
    end.into_result()
}
