//! The plant process: the simulated plant on the run's shared-memory loop
//! (the place a hardware driver replaces). The loop, its records and its
//! report are the runtime's (`tauguard::plant_process`), over any device.

use std::path::PathBuf;
use std::process::ExitCode;
use tauguard::exit;
use tauguard::plant_process;
use tauguard::shell::ProcessArgs;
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
    #[arg(long, default_value_t = 10.0, value_parser = tauguard::exit::parse_seconds)]
    pub connect_timeout: f64,
    /// Declare the controller hung when it is silent this many seconds.
    #[arg(long, default_value_t = 2.0, value_parser = tauguard::exit::parse_seconds)]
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

/// Run the plant process; returns its exit code (documented in README.md).
pub fn main_with(args: Args) -> ExitCode {
    let r = process_args(&args).and_then(|p| {
        let dev = tauguard::engine::sim_device(&p.scenario);
        plant_process::run(dev, &p, args.mode)
    });
    exit::process_exit("tauguard-plant", r)
}
