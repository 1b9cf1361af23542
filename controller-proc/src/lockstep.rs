//! Lockstep controller: for each `x_k` the plant publishes, compute `u_k`
//! and publish it; every k must arrive, in order. On SIGINT/SIGTERM it
//! tells the plant to stop; however it ends, its records are written.

use std::fs;

use serde::Serialize;
use tauguard::control::Law;
use tauguard::exit::{self, secs, Failure};
use tauguard::histo::{NsHistogram, Percentiles};
use tauguard::record::{self, CsvStream};
use tauguard::stop::{End, Ending, StopFlag};
use tauguard::timing::{self, PinOutcome};
use tauguard::transport::{self, msg, ControlCommand, ControllerLink, RunId, WaitError};
use tauguard::Scenario;

use crate::{law_or_safe, Args};

/// Header of `controller.csv`.
pub const CONTROLLER_HEADER: &str = "k,t_k,x_k,u_k,compute_ns";

/// What the controller process writes to `controller.json`.
#[derive(Debug, Serialize)]
pub struct ControllerReport {
    /// Samples received and answered.
    pub samples: u64,
    /// Time from receiving `x_k` to publishing `u_k`.
    pub compute_ns: Percentiles,
    /// Whether the run ended by the plant's final message.
    pub completed: bool,
    /// How the loop ended.
    #[serde(flatten)]
    pub ending: Ending,
    /// States that were not finite: the law was not evaluated; the safe
    /// command was sent.
    pub non_finite_states: u64,
    /// Core pinning.
    pub pin: Option<PinOutcome>,
    /// Process id.
    pub pid: u32,
}

fn io(e: std::io::Error) -> Failure {
    Failure::new(exit::IO, e)
}

fn row(log: &mut CsvStream, r: (u64, f64, f64, f64, u64)) {
    use std::fmt::Write;
    let (k, t, x, u, ns) = r;
    let _ = writeln!(log.row(), "{k},{t},{x},{u},{ns}");
}

/// Run the lockstep controller.
pub fn run(args: &Args) -> Result<(), Failure> {
    let scn = Scenario::load(&args.scenario).map_err(|e| Failure::new(exit::BAD_INPUT, e))?;
    let run = RunId::new(&args.run_id)?;
    fs::create_dir_all(&args.out).map_err(io)?;
    let stop = StopFlag::install().map_err(io)?;
    transport::quiet_logs();
    transport::cleanup_dead_nodes();
    let pin = scn.controller_core.map(timing::pin_to_core);
    let mut link = ControllerLink::open_controller(&run)?;
    link.set_stop(stop.clone());
    link.wait_for_peer(secs(args.connect_timeout))?;
    let timeout = secs(args.peer_timeout);

    let mut log =
        CsvStream::create(&args.out.join("controller.csv"), CONTROLLER_HEADER).map_err(io)?;
    let mut law = Law(scn.law);
    // Transport faults are the controller's to inject (the plant injects
    // the timing ones): the same seeded plan on both sides.
    let plan = scn.fault_plan();
    // The last two commands sent: a reordered one is the older of them (the
    // one before the last is a plain duplicate to the plant).
    let mut previous: [Option<ControlCommand>; 2] = [None, None];
    let mut compute = NsHistogram::new();
    let mut expect = 0u64;
    let mut non_finite = 0u64;
    let mut pending: Option<(u64, f64, f64, f64, u64)> = None;
    let mut completed = false;
    let mut end = End::Completed;
    loop {
        let st = match link.recv_until(timeout, |_| true) {
            Ok(s) => s,
            Err(WaitError::Stopped) => {
                end = End::interrupted(&stop, false, expect.checked_sub(1), 0);
                break;
            }
            Err(e) => {
                end = End::Failed(e.into());
                break;
            }
        };
        if st.flags & msg::STATE_FINAL != 0 {
            if st.flags & msg::STATE_STOP != 0 {
                end = End::interrupted(&stop, true, expect.checked_sub(1), 0);
            } else {
                let mut ack = ControlCommand::new();
                ack.flags = msg::CMD_FINAL;
                ack.k = st.seq;
                let _ = link.send(ack);
                completed = true;
            }
            break;
        }
        let got = timing::mono_ns();
        if st.seq != expect {
            end = End::Failed(Failure::new(
                exit::PROTOCOL,
                format!(
                    "lockstep sample gap: expected k = {expect}, received k = {}",
                    st.seq
                ),
            ));
            break;
        }
        let u = law_or_safe(&mut law, st.x, scn.safe_command, &mut non_finite);
        let c = ControlCommand::answering(st.seq, u, &st, got, timing::mono_ns());
        let f = plan.at(st.seq);
        let mut sends = Vec::with_capacity(3);
        if let (true, Some(p)) = (f.reorder, previous[0]) {
            sends.push(p);
        }
        sends.push(c);
        if f.duplicate {
            sends.push(c);
        }
        if let Some(e) = sends.into_iter().find_map(|m| link.send(m).err()) {
            end = End::Failed(e.into());
            break;
        }
        previous = [previous[1], Some(c)];
        let took = c.publish_ns.saturating_sub(got);
        compute.record(took);
        // The plant is integrating now: record the previous sample.
        if let Some(r) = pending.take() {
            row(&mut log, r);
            log.maybe_flush().map_err(io)?;
        }
        pending = Some((st.seq, st.t, st.x, u, took));
        expect += 1;
        if stop.requested() {
            end = End::interrupted(&stop, false, expect.checked_sub(1), 0);
            break;
        }
    }
    if matches!(&end, End::Interrupted(i) if i.by != "peer") {
        // Tell the plant to stop the run too.
        let mut bye = ControlCommand::new();
        bye.flags = msg::CMD_FINAL | msg::CMD_STOP;
        bye.k = expect;
        let _ = link.send(bye);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    if let Some(r) = pending.take() {
        row(&mut log, r);
    }
    log.finish().map_err(io)?;
    let report = ControllerReport {
        samples: expect,
        compute_ns: compute.percentiles(),
        completed,
        ending: end.ending(),
        non_finite_states: non_finite,
        pin,
        pid: std::process::id(),
    };
    record::write_json(&args.out.join("controller.json"), &report).map_err(io)?;
    end.into_result()
}
