//! Lockstep controller: for each `x_k` the plant publishes, compute `u_k`
//! and publish it; every k must arrive, in order.

use std::fs;

use serde::Serialize;
use tauguard::control::{ControlLaw, Law};
use tauguard::exit::{self, secs, Failure};
use tauguard::histo::{NsHistogram, Percentiles};
use tauguard::record::{self, CsvStream};
use tauguard::timing::{self, PinOutcome};
use tauguard::transport::{self, msg, ControlCommand, ControllerLink, RunId};
use tauguard::Scenario;

use crate::Args;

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
    /// Core pinning.
    pub pin: Option<PinOutcome>,
    /// Process id.
    pub pid: u32,
}

fn io(e: std::io::Error) -> Failure {
    Failure::new(exit::IO, e)
}

/// Run the lockstep controller.
pub fn run(args: &Args) -> Result<(), Failure> {
    let scn = Scenario::load(&args.scenario).map_err(|e| Failure::new(exit::BAD_INPUT, e))?;
    let run = RunId::new(&args.run_id)?;
    fs::create_dir_all(&args.out).map_err(io)?;
    transport::quiet_logs();
    transport::cleanup_dead_nodes();
    let pin = scn.controller_core.map(timing::pin_to_core);
    let mut link = ControllerLink::open_controller(&run)?;
    link.wait_for_peer(secs(args.connect_timeout))?;
    let timeout = secs(args.peer_timeout);

    let mut log =
        CsvStream::create(&args.out.join("controller.csv"), CONTROLLER_HEADER).map_err(io)?;
    let mut law = Law(scn.law);
    let mut compute = NsHistogram::new();
    let mut expect = 0u64;
    let mut pending: Option<(u64, f64, f64, f64, u64)> = None;
    let completed;
    loop {
        let st = link.recv_until(timeout, |_| true)?;
        if st.flags & msg::STATE_FINAL != 0 {
            let mut ack = ControlCommand::new();
            ack.flags = msg::CMD_FINAL;
            ack.k = st.seq;
            link.send(ack)?;
            completed = true;
            break;
        }
        let got = timing::mono_ns();
        if st.seq != expect {
            return Err(Failure::new(
                exit::PROTOCOL,
                format!(
                    "lockstep sample gap: expected k = {expect}, received k = {}",
                    st.seq
                ),
            ));
        }
        let u = law.step(st.x);
        let mut c = ControlCommand::new();
        c.k = st.seq;
        c.u = u;
        c.state_seq = st.seq;
        c.state_step = st.step;
        c.x_sampled = st.x;
        c.wake_ns = got;
        c.publish_ns = timing::mono_ns();
        link.send(c)?;
        let took = c.publish_ns.saturating_sub(got);
        compute.record(took);
        // The plant is integrating now: record the previous sample.
        if let Some((k, t, x, u, ns)) = pending.take() {
            use std::fmt::Write;
            let _ = writeln!(log.row(), "{k},{t},{x},{u},{ns}");
            log.maybe_flush().map_err(io)?;
        }
        pending = Some((st.seq, st.t, st.x, u, took));
        expect += 1;
    }
    if let Some((k, t, x, u, ns)) = pending.take() {
        use std::fmt::Write;
        let _ = writeln!(log.row(), "{k},{t},{x},{u},{ns}");
    }
    log.finish().map_err(io)?;
    let report = ControllerReport {
        samples: expect,
        compute_ns: compute.percentiles(),
        completed,
        pin,
        pid: std::process::id(),
    };
    record::write_json(&args.out.join("controller.json"), &report).map_err(io)?;
    Ok(())
}
