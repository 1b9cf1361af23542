//! The plant process: the simulated plant on the run's shared-memory loop.
//! In lockstep it is the time master; it records what it saw into the run
//! folder (`samples.csv`, `trajectory.csv`, `plant.json`).

mod lockstep;
mod realtime;

use std::path::PathBuf;
use std::process::ExitCode;
pub use tauguard::Mode;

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

/// Run the plant process; returns its exit code (documented in README.md).
pub fn main_with(args: Args) -> ExitCode {
    let r = match args.mode {
        Mode::Lockstep => lockstep::run(&args),
        Mode::Realtime => realtime::run(&args),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("tauguard-plant: error: {f}");
            ExitCode::from(f.code)
        }
    }
}
