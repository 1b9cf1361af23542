//! Lockstep plant: publish `x_k`, wait for `u_k` with the same k, integrate
//! `tau/h` steps with it held, repeat. While waiting it evaluates the next
//! interval's forcing and writes the previous sample's record, so recording
//! costs the loop nothing. However the loop ends (completed, interrupted,
//! peer lost) the records are written out whole.

use std::fs;
use std::time::Duration;

use anyhow::Context;
use serde::Serialize;
use tauguard::engine::{LockstepPlant, SampleRecord, SampleStats, Summary};
use tauguard::exit::{self, secs, Failure};
use tauguard::histo::{NsHistogram, Percentiles};
use tauguard::record::{self, CsvStream};
use tauguard::stop::{End, Ending, StopFlag};
use tauguard::timing::{self, PinOutcome};
use tauguard::transport::{self, msg, PlantLink, PlantState, RunId, WaitError};
use tauguard::Scenario;

use crate::Args;

/// What the plant process writes to `plant.json`.
#[derive(Debug, Serialize)]
pub struct PlantReport {
    /// The loop's summary, as `tauguard sim` computes it (up to where the
    /// loop ended).
    pub summary: Summary,
    /// The summary's one-line verdict.
    pub verdict: String,
    /// How the loop ended.
    #[serde(flatten)]
    pub ending: Ending,
    /// Publish of `x_k` to receipt of `u_k`, per sample.
    pub handshake_rtt_ns: Percentiles,
    /// Commands that were not finite: never applied; the safe command was held instead.
    pub non_finite_commands: u64,
    /// Commands with another sample index than the one awaited (dropped).
    pub unexpected_commands: u64,
    /// Commands repeating the sample index just applied (dropped).
    pub duplicate_commands: u64,
    /// Commands older than the one applied before (dropped).
    pub out_of_order_commands: u64,
    /// Hold intervals against tau*, 1.1 tau and 2 tau.
    pub monitor: tauguard::monitor::HoldTables,
    /// Faults injected (`faults.csv` lists them).
    pub faults_injected: usize,
    /// Stale iceoryx2 nodes removed at start.
    pub stale_nodes_removed: usize,
    /// Core pinning.
    pub pin: Option<PinOutcome>,
    /// Process id.
    pub pid: u32,
}

fn io(e: anyhow::Error) -> Failure {
    Failure::new(exit::IO, format!("{e:#}"))
}

/// Run the lockstep plant.
pub fn run(args: &Args) -> Result<(), Failure> {
    let scn = Scenario::load(&args.scenario).map_err(|e| Failure::new(exit::BAD_INPUT, e))?;
    let run = RunId::new(&args.run_id)?;
    fs::create_dir_all(&args.out).map_err(|e| io(e.into()))?;
    let stop = StopFlag::install().map_err(|e| io(e.into()))?;
    transport::quiet_logs();
    let stale = transport::cleanup_dead_nodes();
    let pin = scn.plant_core.map(timing::pin_to_core);
    let mut link = PlantLink::open_plant(&run)?;
    link.set_stop(stop.clone());
    link.wait_for_peer(secs(args.connect_timeout))?;
    let timeout = secs(args.peer_timeout);

    let div = scn.divisions();
    let mut samples = CsvStream::create(&args.out.join("samples.csv"), record::SAMPLES_HEADER)
        .context("creating samples.csv")
        .map_err(io)?;
    let mut lp = LockstepPlant::new(&scn);
    let mut stats = SampleStats::new(&scn);
    let mut rtt = NsHistogram::new();
    let mut pending: Option<SampleRecord> = None;
    let (mut last_u, mut last_k) = (scn.safe_command, msg::NO_COMMAND);
    let (mut non_finite, mut unexpected, mut duplicates, mut out_of_order) =
        (0u64, 0u64, 0u64, 0u64);
    let start = std::time::Instant::now();
    // The last sample taken, and the last one whose command was applied.
    let mut taken: Option<u64> = None;
    let mut applied: Option<u64> = None;

    let end = loop {
        if stop.requested() {
            break End::interrupted(&stop, false, applied, lp.steps());
        }
        let Some(s) = lp.sample() else {
            break End::Completed;
        };
        taken = Some(s.k);
        let sent = timing::mono_ns();
        let mut m = PlantState::new();
        m.seq = s.k;
        m.step = s.step;
        m.t = s.t;
        m.x = s.x;
        m.u_applied = last_u;
        m.u_k = last_k;
        m.mono_ns = sent;
        if let Err(e) = link.send(m) {
            break End::Failed(e.into());
        }
        // The controller is computing u_k now: evaluate this interval's
        // forcing and record the previous sample meanwhile.
        lp.prepare();
        if let Some(r) = pending.take() {
            record::sample_row(samples.row(), &r, div.map(|d| d.classify(r.x).number()));
            if let Err(e) = samples.maybe_flush() {
                break End::Failed(io(e.into()));
            }
        }
        let k = s.k;
        let cmd = match link.recv_until(timeout, |c| {
            let ok = c.k == k || c.flags & msg::CMD_FINAL != 0;
            if !ok {
                if Some(c.k) == applied {
                    duplicates += 1;
                } else if c.k < k {
                    out_of_order += 1;
                } else {
                    unexpected += 1;
                }
            }
            ok
        }) {
            Ok(c) => c,
            Err(WaitError::Stopped) => break End::interrupted(&stop, false, applied, lp.steps()),
            Err(e) => break End::Failed(e.into()),
        };
        if cmd.flags & msg::CMD_FINAL != 0 {
            // The controller stopped before the run's end: it was interrupted.
            break End::interrupted(&stop, true, applied, lp.steps());
        }
        rtt.record(timing::mono_ns().saturating_sub(sent));
        let u = if cmd.u.is_finite() {
            cmd.u
        } else {
            non_finite += 1;
            scn.safe_command
        };
        let r = lp.apply(u);
        applied = Some(k);
        stats.add(&r);
        last_u = u;
        last_k = k;
        pending = Some(r);
    };
    if let Some(r) = pending.take() {
        record::sample_row(samples.row(), &r, div.map(|d| d.classify(r.x).number()));
    }
    let wall = start.elapsed().as_secs_f64();
    samples
        .finish()
        .context("writing samples.csv")
        .map_err(io)?;

    // Tell the controller the run is over (or stopped) and give it a moment
    // to read it (a sample sent just before its publisher goes away can be lost).
    let peer_alive = !matches!(end, End::Failed(_));
    if peer_alive {
        let mut fin = PlantState::new();
        fin.flags = msg::STATE_FINAL;
        if matches!(end, End::Interrupted(_)) {
            fin.flags |= msg::STATE_STOP;
        }
        fin.seq = taken.map_or(0, |k| k + 1);
        fin.step = lp.steps();
        fin.t = lp.steps() as f64 * scn.plant.h;
        fin.x = lp.final_state();
        fin.mono_ns = timing::mono_ns();
        let _ = link.send(fin);
        if matches!(end, End::Completed) {
            let _ = link.recv_until(Duration::from_millis(500), |c| {
                c.flags & msg::CMD_FINAL != 0
            });
        }
    }

    let final_x = lp.final_state();
    let steps = lp.steps();
    let holds = lp.holds();
    record::write_atomic(
        &args.out.join("violations.csv"),
        record::violations_csv(lp.violations()).as_bytes(),
    )
    .map_err(|e| io(e.into()))?;
    let faults_injected = lp.faults().len();
    if faults_injected > 0 {
        record::write_atomic(
            &args.out.join("faults.csv"),
            record::faults_csv(lp.faults()).as_bytes(),
        )
        .map_err(|e| io(e.into()))?;
    }
    let (watch, trajectory) = lp.finish();
    record::write_atomic(
        &args.out.join("trajectory.csv"),
        record::trajectory_csv(&trajectory).as_bytes(),
    )
    .map_err(|e| io(e.into()))?;
    let mut summary = stats.summarize(&scn, "lockstep", &watch, final_x, steps, wall);
    summary.holds = Some(holds.counts);
    let verdict = end.verdict(summary.verdict());
    let report = PlantReport {
        verdict,
        summary,
        ending: end.ending(),
        handshake_rtt_ns: rtt.percentiles(),
        non_finite_commands: non_finite,
        unexpected_commands: unexpected,
        duplicate_commands: duplicates,
        out_of_order_commands: out_of_order,
        monitor: holds,
        faults_injected,
        stale_nodes_removed: stale,
        pin,
        pid: std::process::id(),
    };
    record::write_json(&args.out.join("plant.json"), &report).map_err(|e| io(e.into()))?;
    tauguard::histo::write_interval_log(
        &args.out.join("plant.hlog"),
        std::time::SystemTime::now() - Duration::from_secs_f64(wall),
        Duration::from_secs_f64(wall),
        &[("handshake_rtt_ns", &rtt)],
    )
    .map_err(|e| io(e.into()))?;
    end.into_result()
}
