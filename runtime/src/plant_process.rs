//! The plant process over any device (the simulated plant or a hardware
//! driver): the shell, the one plant loop on the schedule of the run's mode,
//! and the plant's report (`plant.json`, `plant.hlog`) however the run ends.

use std::time::{Duration, Instant};

use crate::exit::{self, secs, Failure};
use crate::histo;
use crate::outcome::End;
use crate::plant::Device;
use crate::plant_loop::lockstep::LinkSource;
use crate::plant_loop::realtime::{Realtime, RealtimeCosts};
use crate::plant_loop::sampled::run_periodic;
use crate::plant_loop::{LoopResult, PlantLoop};
use crate::records::writer::Overflow;
use crate::records::{write_json, FileRecords};
use crate::report::{PlantSide, RunMode};
use crate::shell::{self, io, ProcessArgs};
use crate::timing::Monotonic;
use crate::transport::PlantLink;
use crate::Mode;

/// Run the plant side of a run over `dev`; returns the process's result
/// (its exit code on failure).
pub fn run<D: Device>(dev: D, args: &ProcessArgs, mode: Mode) -> Result<(), Failure> {
    let scn = &args.scenario;
    if mode == Mode::Realtime {
        realtime_step_in_ns(scn.plant.h)?;
    }
    let mut sh = shell::open_plant(args)?;
    // Writer threads first: they must not inherit SCHED_FIFO or the pin.
    let rec = open_records(args, mode)?;
    let (pin, certificate, _rt_guard) = match mode {
        Mode::Realtime => {
            let (p, c, g) = shell::realtime_setup(scn.plant_core, &scn.plant_rt)?;
            (p, Some(c), Some(g))
        }
        Mode::Lockstep => (scn.plant_core.map(crate::timing::pin_to_core), None, None),
    };
    let mut lp = PlantLoop::new(scn, dev, rec)?;
    lp.set_run_tag(crate::transport::msg::run_tag(&args.run_id));
    let start = Instant::now();
    let started = std::time::SystemTime::now();
    let mut side = PlantSide {
        pin,
        certificate,
        stale_nodes_removed: sh.stale_nodes_removed,
        pid: std::process::id(),
        ..PlantSide::default()
    };
    let (end, seq, t0) = match mode {
        Mode::Lockstep => drive_lockstep(&mut lp, &mut sh, args, &mut side),
        Mode::Realtime => drive_realtime(&mut lp, &mut sh, args, &mut side),
    };
    let wall = start.elapsed().as_secs_f64();
    let (n, x) = (lp.n(), lp.x());
    let t = n as f64 * scn.plant.h;
    if !side.controller_done {
        sh.say_final(&end, seq, n, t, x, t0);
    }
    let run_mode = match mode {
        Mode::Lockstep => RunMode::Lockstep,
        Mode::Realtime => RunMode::Realtime,
    };
    let result = lp.finish(run_mode, wall, &crate::premise::Premise::of(scn));
    let provenance = crate::report::Provenance::of_this_process(scn, started);
    write_report(args, result, side, &end, wall, provenance)?;
    end.into_result()
}

/// Realtime counts the plant step in whole nanoseconds on the monotonic
/// clock: `h` must be one, and at least 100.
fn realtime_step_in_ns(h: f64) -> Result<(), Failure> {
    let h_ns_f = h * 1e9;
    let h_ns = h_ns_f.round();
    if h_ns < 100.0 || (h_ns_f - h_ns).abs() > 1e-6 {
        return Err(Failure::new(
            exit::BAD_INPUT,
            format!("plant.h = {h}: realtime needs a whole number of nanoseconds >= 100"),
        ));
    }
    Ok(())
}

/// The plant's records: lockstep blocks on a full writer (nothing is
/// lost), realtime drops (and counts) rather than stall the plant.
fn open_records(args: &ProcessArgs, mode: Mode) -> Result<FileRecords, Failure> {
    let scn = &args.scenario;
    let overflow = match mode {
        Mode::Lockstep => Overflow::Block,
        Mode::Realtime => Overflow::Drop,
    };
    let rec = FileRecords::create(
        &args.out,
        scn.housekeeping_core(),
        overflow,
        scn.faults.any(),
    )
    .map_err(io)?
    .with_intervals(crate::records::Intervals::new(
        scn.plant.h,
        scn.duration,
        mode == Mode::Realtime,
    ))
    .with_feed(crate::transport::feed::FeedPublisher::open(
        &crate::transport::RunId::new(&args.run_id)?,
    )?);
    Ok(match mode {
        // The feed's reports go out, and the rows are formatted, while the
        // plant waits for u_k.
        Mode::Lockstep => rec.working_while_waiting(),
        Mode::Realtime => rec,
    })
}

/// The loop in lockstep, each sample's command awaited over the link;
/// returns how it ended, the next sequence number and `t0` (none).
fn drive_lockstep<D: Device>(
    lp: &mut PlantLoop<'_, D, FileRecords>,
    sh: &mut shell::Shell<PlantLink>,
    args: &ProcessArgs,
    side: &mut PlantSide,
) -> (End, u64, u64) {
    let scn = &args.scenario;
    let mut src = LinkSource::new(
        &mut sh.link,
        sh.stop.clone(),
        secs(args.peer_timeout),
        scn.plant.h,
        scn.safe_command,
        crate::transport::msg::run_tag(&args.run_id),
    );
    let end = run_periodic(lp, &mut src, &sh.stop, |_| {});
    side.handshake_rtt_ns = Some(src.rtt.percentiles());
    lp.counters.duplicate_commands += src.dropped.duplicate;
    lp.counters.out_of_order_commands += src.dropped.out_of_order;
    lp.counters.unexpected_commands += src.dropped.unexpected;
    lp.counters.foreign_commands += src.foreign;
    let hist = src.rtt.clone();
    side.hlog.push(("handshake_rtt_ns".into(), hist));
    let seq = lp.command().1.map_or(0, |k| k + 1);
    (end, seq, 0)
}

/// The loop in realtime, against the monotonic clock; returns how it
/// ended, the next sequence number and the run's `t0`.
fn drive_realtime<D: Device>(
    lp: &mut PlantLoop<'_, D, FileRecords>,
    sh: &mut shell::Shell<PlantLink>,
    args: &ProcessArgs,
    side: &mut PlantSide,
) -> (End, u64, u64) {
    let mut rt = Realtime {
        link: &mut sh.link,
        clock: Monotonic,
        stop: sh.stop.clone(),
        peer_timeout: args.peer_timeout,
        costs: RealtimeCosts::default(),
        seq: 0,
        run_tag: crate::transport::msg::run_tag(&args.run_id),
        published_step: 0,
    };
    let end = rt.run(lp);
    let h_ns = args.scenario.h_ns();
    side.costs = Some(rt.costs.tables(h_ns));
    side.hlog
        .push(("step_cost_ns".into(), rt.costs.step_cost_ns.clone()));
    side.t0_ns = rt.costs.t0_ns;
    side.controller_done = rt.costs.controller_done;
    (end, rt.seq, rt.costs.t0_ns)
}

/// Write `plant.json` and `plant.hlog` from a finished loop.
fn write_report(
    args: &ProcessArgs,
    result: LoopResult<FileRecords>,
    mut side: PlantSide,
    end: &End,
    wall: f64,
    provenance: crate::report::Provenance,
) -> Result<(), Failure> {
    let out = &args.out;
    let (mut rec, result) = result.split();
    // The timing histograms one interval per second (the whole-run ones
    // are their sum); the costs' as one interval of the whole run.
    let intervals = rec.take_intervals();
    side.recorders = rec.finish(out, &result.excursions).map_err(io)?;
    let wall = Duration::from_secs_f64(if wall.is_finite() { wall.max(0.0) } else { 0.0 });
    let mut logs: Vec<histo::Interval<'_>> = intervals
        .iter()
        .map(|(tag, start, len, h)| histo::Interval {
            tag,
            start: Duration::from_secs_f64(*start),
            length: Duration::from_secs_f64(*len),
            histogram: h,
        })
        .collect();
    for (name, h) in side.hlog.iter().filter(|(_, h)| !h.is_empty()) {
        logs.push(histo::Interval {
            tag: name,
            start: Duration::ZERO,
            length: wall,
            histogram: h,
        });
    }
    histo::write_intervals(
        &out.join("plant.hlog"),
        std::time::SystemTime::now() - wall,
        &logs,
    )
    .map_err(io)?;
    let mut report = result.report(end, Some(side));
    // Its own, whoever started it: the launcher's summary replaces it
    // with the command's.
    report.provenance = Some(provenance);
    write_json(&out.join("plant.json"), &report).map_err(io)
}
