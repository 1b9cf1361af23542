//! The controller process: evaluates the scenario's control law on each
//! sample it receives over shared memory and publishes `u_k`, pinned to the
//! scenario's core. It records what it computed (`controller.csv`,
//! `controller.json`).

mod lockstep;
mod realtime;

use std::path::PathBuf;
use std::process::ExitCode;

pub use tauguard::Mode;

/// `u_k` for the sampled state `x`: the law, or the safe command when `x`
/// is not finite (counted in `non_finite`; the law is never evaluated on it).
pub(crate) fn law_or_safe(
    law: &mut tauguard::control::Law,
    x: f64,
    safe: f64,
    non_finite: &mut u64,
) -> f64 {
    use tauguard::control::ControlLaw;
    if x.is_finite() {
        law.step(x)
    } else {
        *non_finite += 1;
        safe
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
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout: f64,
    /// Declare the plant stale when no state arrives for this many seconds.
    #[arg(long, default_value_t = 2.0)]
    pub peer_timeout: f64,
}

/// Run the controller process; returns its exit code (documented in README.md).
pub fn main_with(args: Args) -> ExitCode {
    let r = match args.mode {
        Mode::Lockstep => lockstep::run(&args),
        Mode::Realtime => realtime::run(&args),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("tauguard-controller: error: {f}");
            ExitCode::from(f.code)
        }
    }
}
