//! The controller process: evaluates the scenario's control law on each
//! sample it receives over shared memory and publishes `u_k`, pinned to the
//! scenario's core. It records what it computed (`controller.csv`,
//! `controller.json`).

mod lockstep;
mod realtime;

use std::path::PathBuf;
use std::process::ExitCode;

use tauguard::control::{Controller, Sample};
use tauguard::transport::PlantState;

pub use tauguard::Mode;

/// A controller as the controller process runs it: never on a non-finite
/// sample (the safe command is sent instead, and counted). Any
/// [`Controller`] goes here; the process's default is the scenario's law.
pub struct Control<C: Controller = tauguard::control::Law> {
    ctrl: C,
    safe: f64,
    h: f64,
    /// Samples that were not finite.
    pub non_finite_states: u64,
}

impl Control {
    /// The scenario's law.
    pub fn of(scn: &tauguard::Scenario) -> Self {
        Control::new(tauguard::control::Law(scn.law), scn)
    }
}

impl<C: Controller> Control<C> {
    /// `ctrl`, with `scn`'s safe command and plant step.
    pub fn new(ctrl: C, scn: &tauguard::Scenario) -> Self {
        Control {
            ctrl,
            safe: scn.safe_command,
            h: scn.plant.h,
            non_finite_states: 0,
        }
    }

    /// `u_k` for sample `k`, the state `st`.
    #[inline]
    pub fn compute(&mut self, k: u64, st: &PlantState) -> f64 {
        match st.state() {
            Some(x) if st.sigma.is_finite() && x.is_finite() => self.ctrl.step(&Sample {
                k,
                t: st.step as f64 * self.h,
                sigma: st.sigma,
                state: &x,
            }),
            _ => {
                self.non_finite_states += 1;
                self.safe
            }
        }
    }
}

/// The transport faults of the scenario's plan, which are the
/// controller's to inject (the plant injects delays and drops): a
/// duplicated command is sent twice, a reordered one is preceded by a stale
/// one. The same seeded plan on both sides.
pub struct TransportFaults {
    plan: tauguard::faults::FaultPlan,
    /// The last two commands sent: a reordered one is the older of them.
    previous: [Option<tauguard::transport::ControlCommand>; 2],
}

impl TransportFaults {
    /// The faults of `scn`.
    pub fn new(scn: &tauguard::Scenario) -> Self {
        TransportFaults {
            plan: scn.fault_plan(),
            previous: [None, None],
        }
    }

    /// The plan.
    pub fn plan(&self) -> &tauguard::faults::FaultPlan {
        &self.plan
    }

    /// Send `c` with the faults of its sample.
    pub fn send(
        &mut self,
        link: &mut tauguard::transport::ControllerLink,
        c: tauguard::transport::ControlCommand,
    ) -> Result<(), tauguard::transport::ChannelError> {
        let f = self.plan.at(c.k);
        if let (true, Some(p)) = (f.reorder, self.previous[0]) {
            link.send(p)?;
        }
        link.send(c)?;
        if f.duplicate {
            link.send(c)?;
        }
        self.previous = [self.previous[1], Some(c)];
        Ok(())
    }
}

/// Arguments of the controller process.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "tauguard-controller",
    version,
    about = "tauguard's controller process"
)]
pub struct Args {
    /// Scenario file.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Run id (names the shared-memory services).
    #[arg(long)]
    pub run_id: String,
    /// Folder to record into.
    #[arg(long)]
    pub out: PathBuf,
    /// Time mode.
    #[arg(long, default_value = "lockstep")]
    pub mode: Mode,
    /// Give up when the plant has not connected within this many seconds.
    #[arg(long, default_value_t = 10.0, value_parser = tauguard::exit::parse_seconds)]
    pub connect_timeout: f64,
    /// Declare the plant stale when no state arrives for this many seconds.
    #[arg(long, default_value_t = 2.0, value_parser = tauguard::exit::parse_seconds)]
    pub peer_timeout: f64,
}

/// The controller's arguments as the runtime's shell takes them.
pub fn process_args(args: &Args) -> Result<tauguard::shell::ProcessArgs, tauguard::exit::Failure> {
    use tauguard::exit;
    let scenario = tauguard::Scenario::load(&args.scenario)
        .map_err(|e| exit::Failure::new(exit::BAD_INPUT, e))?;
    Ok(tauguard::shell::ProcessArgs {
        scenario,
        run_id: args.run_id.clone(),
        out: args.out.clone(),
        connect_timeout: args.connect_timeout,
        peer_timeout: args.peer_timeout,
    })
}

/// Run the controller process; returns its exit code (documented in README.md).
pub fn main_with(args: Args) -> ExitCode {
    let r = process_args(&args).and_then(|p| match args.mode {
        Mode::Lockstep => lockstep::run(&p),
        Mode::Realtime => realtime::run(&p),
    });
    tauguard::exit::process_exit("tauguard-controller", r)
}
