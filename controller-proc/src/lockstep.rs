//! Lockstep controller: for each `x_k` the plant publishes, compute `u_k`
//! and publish it; every k must arrive, in order. On SIGINT/SIGTERM it
//! tells the plant to stop; however it ends, its records are written.

use tauguard::exit::{self, secs, Failure};
use tauguard::histo::NsHistogram;
use tauguard::outcome::End;
use tauguard::records::{write_json, CsvStream};
use tauguard::report::ControllerSide;
use tauguard::shell::{self, io, ProcessArgs};
use tauguard::timing;
use tauguard::transport::{msg, ControlCommand, WaitError};

use crate::{Control, TransportFaults};
use tauguard::control::Controller;

/// Header of `controller.csv`.
pub const CONTROLLER_HEADER: &str = "k,t_k,x_k,u_k,compute_ns";

fn row(log: &mut CsvStream, r: (u64, f64, f64, f64, u64)) {
    let (k, t, x, u, ns) = r;
    tauguard::decimal::Line::new(log.row())
        .u(k)
        .f(t)
        .f(x)
        .f(u)
        .u(ns)
        .end();
}

/// The wait for sample `expect` failed: a silent plant is named as what
/// happened (where it stopped), any other failure as it is.
fn failed_waiting(e: WaitError, expect: u64) -> Failure {
    match e {
        WaitError::Timeout(t) if expect > 0 => Failure::new(
            exit::PEER_TIMEOUT,
            format!(
                "the plant stopped answering after sample {}: no state for {:.1} s (--peer-timeout) while its process is alive (hung or stopped)",
                expect - 1,
                t.as_secs_f64()
            ),
        ),
        e => e.into(),
    }
}

/// Run the lockstep controller with the scenario's law.
pub fn run(args: &ProcessArgs) -> Result<(), Failure> {
    run_with(args, Control::of(&args.scenario))
}

/// Run the lockstep controller with `law`.
pub fn run_with<C: Controller>(args: &ProcessArgs, mut law: Control<C>) -> Result<(), Failure> {
    let scn = &args.scenario;
    let pin = scn.controller_core.map(timing::pin_to_core);
    let mut sh = shell::open_controller(args)?;
    let timeout = secs(args.peer_timeout);
    let mut log =
        CsvStream::create(&args.out.join("controller.csv"), CONTROLLER_HEADER).map_err(io)?;
    let tag = tauguard::transport::msg::run_tag(&args.run_id);
    let mut faults = TransportFaults::new(scn);
    let mut compute = NsHistogram::new();
    let mut expect = 0u64;
    let mut pending: Option<(u64, f64, f64, f64, u64)> = None;
    let mut completed = false;
    let end = loop {
        let st = match sh.link.recv_until(timeout, |_| true) {
            Ok(s) => s,
            Err(WaitError::Stopped) => {
                break End::interrupted(&sh.stop, false, expect.checked_sub(1), 0)
            }
            Err(e) => break End::Failed(failed_waiting(e, expect)),
        };
        if st.flags & msg::STATE_FINAL != 0 {
            if st.flags & msg::STATE_STOP != 0 {
                break End::interrupted(&sh.stop, true, expect.checked_sub(1), 0);
            }
            completed = true;
            break End::Completed;
        }
        let got = timing::mono_ns();
        if st.seq != expect {
            break End::Failed(Failure::new(
                exit::PROTOCOL,
                format!(
                    "lockstep sample gap: expected k = {expect}, received k = {}",
                    st.seq
                ),
            ));
        }
        let u = law.compute(st.seq, &st);
        let c = ControlCommand::answering(st.seq, u, &st, got, timing::mono_ns(), tag);
        if let Err(e) = faults.send(&mut sh.link, c) {
            break End::Failed(e.into());
        }
        let took = c.publish_ns.saturating_sub(got);
        compute.record(took);
        // The plant is integrating now: record the previous sample.
        if let Some(r) = pending.take() {
            row(&mut log, r);
            if let Err(e) = log.maybe_flush() {
                break End::Failed(io(e));
            }
        }
        pending = Some((st.seq, st.t, st.sigma, u, took));
        expect += 1;
        if sh.stop.requested() {
            break End::interrupted(&sh.stop, false, expect.checked_sub(1), 0);
        }
    };
    sh.say_final(&end, expect);
    if let Some(r) = pending.take() {
        row(&mut log, r);
    }
    log.finish().map_err(io)?;
    let report = ControllerSide {
        samples: expect,
        completed,
        ending: Some(end.ending()),
        non_finite_states: law.non_finite_states,
        compute_ns: Some(compute.percentiles()),
        pin,
        pid: std::process::id(),
        ..ControllerSide::default()
    };
    write_json(&args.out.join("controller.json"), &report).map_err(io)?;
    end.into_result()
}
