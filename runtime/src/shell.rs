//! The process shell, written once for both processes: the preamble (the
//! scenario's core checked on this machine, stop flag, stale-resource
//! cleanup, the run's link, waiting for the peer), the real-time setup with
//! its certificate, and how a run ends on the wire (the final-state
//! handshake).

use std::path::PathBuf;
use std::time::Duration;

use crate::exit::{self, secs, Failure};
use crate::outcome::End;
use crate::stop::StopFlag;
use crate::timing::rt::{self, Certificate, RtGuard, RtKnobs};
use crate::timing::{self, PinOutcome};
use crate::transport::{self, msg, ControllerLink, PlantLink, RunId, Versioned};
use crate::Scenario;

/// What a process of a run needs: the validated scenario and where to meet
/// its peer and record (what the `--scenario --run-id --out
/// --connect-timeout --peer-timeout` arguments carry).
#[derive(Debug, Clone)]
pub struct ProcessArgs {
    /// The scenario.
    pub scenario: Scenario,
    /// Run id (names the shared-memory services).
    pub run_id: String,
    /// Folder to record into.
    pub out: PathBuf,
    /// Seconds to wait for the peer to connect.
    pub connect_timeout: f64,
    /// Seconds of peer silence before it is declared hung.
    pub peer_timeout: f64,
}

/// An i/o failure of a process's records.
pub fn io(e: std::io::Error) -> Failure {
    Failure::new(exit::IO, e)
}

/// A process's end of the run: its link, its stop flag, what its start did.
pub struct Shell<L> {
    /// The link to the peer.
    pub link: L,
    /// SIGINT/SIGTERM.
    pub stop: StopFlag,
    /// Stale iceoryx2 nodes removed at start.
    pub stale_nodes_removed: usize,
}

fn preamble(args: &ProcessArgs) -> Result<(RunId, StopFlag, usize), Failure> {
    let run = RunId::new(&args.run_id)?;
    std::fs::create_dir_all(&args.out).map_err(io)?;
    let stop = StopFlag::install().map_err(io)?;
    // After the handler: the launcher's death then stops this run in order.
    crate::launch::die_with_launcher();
    transport::quiet_logs();
    let stale = transport::cleanup_dead_nodes();
    Ok((run, stop, stale))
}

fn connect<O: Versioned, I: Versioned>(
    mut link: transport::Link<O, I>,
    stop: StopFlag,
    stale: usize,
    args: &ProcessArgs,
) -> Result<Shell<transport::Link<O, I>>, Failure> {
    link.set_stop(stop.clone());
    link.wait_for_peer(secs(args.connect_timeout))
        .map_err(|e| match e {
            // Not hung: it never came (not started, or failed before it connected).
            transport::WaitError::Timeout(t) => Failure::new(
                exit::PEER_TIMEOUT,
                format!(
                    "the peer never connected within {t:?} (--connect-timeout): was it started?"
                ),
            ),
            e => e.into(),
        })?;
    Ok(Shell {
        link,
        stop,
        stale_nodes_removed: stale,
    })
}

/// Refuse, before anything opens, a scenario whose `field` asks for a core
/// this machine lacks (`validate` does not read the machine).
fn require_core(field: &str, core: Option<usize>) -> Result<(), Failure> {
    crate::scenario::machine::require_core(field, core).map_err(|e| {
        Failure::new(
            exit::BAD_INPUT,
            format!("the scenario cannot run on this machine: {e}"),
        )
    })
}

/// Open the plant side of the run and wait for the controller.
pub fn open_plant(args: &ProcessArgs) -> Result<Shell<PlantLink>, Failure> {
    require_core("plant.core", args.scenario.plant_core)?;
    let (run, stop, stale) = preamble(args)?;
    let link = PlantLink::open_plant_with(&run, args.scenario.state_link)?;
    connect(link, stop, stale, args)
}

/// Open the controller side of the run and wait for the plant.
pub fn open_controller(args: &ProcessArgs) -> Result<Shell<ControllerLink>, Failure> {
    require_core("controller.core", args.scenario.controller_core)?;
    let (run, stop, stale) = preamble(args)?;
    let link = ControllerLink::open_controller_with(&run, args.scenario.state_link)?;
    connect(link, stop, stale, args)
}

/// Pin the calling thread to `core` and apply the real-time `knobs`; with
/// `knobs.require`, a refused knob is a failure (exit 8).
pub fn realtime_setup(
    core: Option<usize>,
    knobs: &RtKnobs,
) -> Result<(Option<PinOutcome>, Certificate, RtGuard), Failure> {
    let pin = core.map(timing::pin_to_core);
    let (certificate, guard) = rt::apply(pin.clone(), knobs);
    if knobs.require && !certificate.refused().is_empty() {
        let refused: Vec<String> = certificate
            .refused()
            .iter()
            .map(|k| format!("{} ({})", k.knob, k.detail))
            .collect();
        return Err(Failure::new(
            exit::RT_REFUSED,
            format!("required real-time setup refused: {}", refused.join(", ")),
        ));
    }
    Ok((pin, certificate, guard))
}

impl Shell<PlantLink> {
    /// Tell the controller the run is over (or stopped) at `step` with state
    /// `x`, and give it `grace` to acknowledge (a state sent just before the
    /// publisher goes away can be lost otherwise). Nothing to say when the
    /// peer failed.
    pub fn say_final(&mut self, end: &End, seq: u64, step: u64, t: f64, x: f64, t0_ns: u64) {
        if matches!(end, End::Failed(_)) {
            return;
        }
        let mut fin = transport::PlantState::new();
        fin.flags = msg::STATE_FINAL;
        if matches!(end, End::Interrupted(_)) {
            fin.flags |= msg::STATE_STOP;
        }
        fin.seq = seq;
        fin.step = step;
        fin.t = t;
        fin.set_state(x, &tauguard_core::state::StateVec::scalar(x));
        fin.mono_ns = timing::mono_ns();
        fin.t0_ns = t0_ns;
        let _ = self.link.send(fin);
        if matches!(end, End::Completed) {
            let _ = self.link.recv_until(Duration::from_millis(500), |c| {
                c.flags & msg::CMD_FINAL != 0
            });
        }
    }
}

impl Shell<ControllerLink> {
    /// Acknowledge the plant's end of run, or tell it to stop when this side
    /// was interrupted; then give it a moment to read it.
    pub fn say_final(&mut self, end: &End, k: u64) {
        let mut c = transport::ControlCommand::new();
        c.k = k;
        match end {
            End::Completed => c.flags = msg::CMD_FINAL,
            End::Interrupted(i) if i.by != crate::outcome::Cause::Peer => {
                c.flags = msg::CMD_FINAL | msg::CMD_STOP
            }
            _ => return,
        }
        let _ = self.link.send(c);
        std::thread::sleep(Duration::from_millis(20));
    }
}
