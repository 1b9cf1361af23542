//! The plant process: the simulated plant on the run's shared-memory loop.
//! In lockstep it is the time master; it records what it saw into the run
//! folder (`samples.csv`, `trajectory.csv`, `plant.json`).

mod lockstep;

use std::path::PathBuf;
use std::process::ExitCode;
use tauguard::exit;
use tauguard::hil::{realtime_plant, ProcessArgs};
use tauguard::plant::{SimDevice, SimPlant};
pub use tauguard::Mode;
use tauguard::Scenario;

/// Arguments of the plant process.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "tauguard-plant", version, about = "tauguard's plant process")]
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
    /// Give up when the controller has not connected within this many seconds.
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout: f64,
    /// Declare the controller hung when it is silent this many seconds.
    #[arg(long, default_value_t = 2.0)]
    pub peer_timeout: f64,
}

/// The plant's arguments as the runtime's loops take them.
pub fn process_args(args: &Args) -> Result<ProcessArgs, exit::Failure> {
    let scenario =
        Scenario::load(&args.scenario).map_err(|e| exit::Failure::new(exit::BAD_INPUT, e))?;
    Ok(ProcessArgs {
        scenario,
        run_id: args.run_id.clone(),
        out: args.out.clone(),
        connect_timeout: args.connect_timeout,
        peer_timeout: args.peer_timeout,
    })
}

fn realtime(args: &Args) -> Result<(), exit::Failure> {
    let p = process_args(args)?;
    let dev = SimDevice::new(SimPlant::new(p.scenario.plant), p.scenario.safe_command);
    realtime_plant::run(dev, &p)
}

/// Run the plant process; returns its exit code (documented in README.md).
pub fn main_with(args: Args) -> ExitCode {
    let r = match args.mode {
        Mode::Lockstep => lockstep::run(&args),
        Mode::Realtime => realtime(&args),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("tauguard-plant: error: {f}");
            ExitCode::from(f.code)
        }
    }
}
