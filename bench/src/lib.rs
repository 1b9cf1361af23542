//! tauguard's benchmarks (`tauguard bench ...`): measurements printed as
//! ratios against a baseline measured in the same run on the same machine,
//! and the baselines themselves. One file per bench.

pub mod baseline;
pub mod board;
pub mod engine;
pub mod stress;
// The one module that needs `unsafe` (mapping a page another process
// writes); the rest of the crate denies it.
#[allow(unsafe_code)]
pub mod floor;
pub mod transport;
pub mod wakeup;

use std::path::{Path, PathBuf};

use clap::Subcommand;

/// `tauguard bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Plant steps/s: in-process engine and two-process lockstep vs a naive libm loop.
    Engine(BenchEngineArgs),
    /// Wake-up latency and period error: a bare wake-up loop per strategy (with and
    /// without SCHED_FIFO) beside the realtime controller, plus the machine's facts.
    Wakeup(BenchWakeupArgs),
    /// One-way plant-state latency: tauguard's link vs raw iceoryx2, Unix socket, UDP, pipes.
    Transport(crate::transport::BenchTransportArgs),
    /// (internal) The echoing peer process of `bench transport`.
    #[command(hide = true)]
    TransportPeer(crate::transport::TransportPeerArgs),
    /// (internal) The plant side of the link's stress test (tests/link.rs).
    #[command(hide = true)]
    LinkStress(crate::stress::LinkStressArgs),
}

/// `tauguard bench wakeup`.
#[derive(Debug, clap::Args)]
pub struct BenchWakeupArgs {
    /// Scenario file or built-in name whose tau, controller core and rt knobs are used.
    #[arg(long, default_value = "samg1")]
    pub scenario: PathBuf,
    /// Seconds per loop and per controller run.
    #[arg(long, default_value_t = 2.0)]
    pub seconds: f64,
    /// Interleaved rounds.
    #[arg(long, default_value_t = 1)]
    pub rounds: u32,
    /// Wait strategies, comma separated.
    #[arg(long, default_value = "sleep,hybrid,spin")]
    pub strategies: String,
    /// Only the bare loops (no controller runs).
    #[arg(long)]
    pub no_controller: bool,
    /// Bench folder (default: bench-out/wakeup-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `tauguard bench engine`.
#[derive(Debug, clap::Args)]
pub struct BenchEngineArgs {
    /// Scenario file or built-in name (default: the built-in samg1).
    #[arg(long, default_value = "samg1")]
    pub scenario: PathBuf,
    /// Interleaved rounds; the best of each loop is kept.
    #[arg(long, default_value_t = 5)]
    pub reps: u32,
    /// Skip the two-process lockstep run.
    #[arg(long)]
    pub no_lockstep: bool,
    /// Bench folder (default: bench-out/engine-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Dispatch one bench.
pub fn run(b: BenchCommand) -> anyhow::Result<u8> {
    match b {
        BenchCommand::Engine(a) => engine::run(a)?,
        BenchCommand::Wakeup(a) => wakeup::run(a)?,
        BenchCommand::Transport(a) => transport::run(a)?,
        BenchCommand::TransportPeer(a) => return transport::peer(a),
        BenchCommand::LinkStress(a) => return stress::run(a),
    }
    Ok(tauguard::exit::OK)
}

/// A fresh bench folder: `bench-out/<name>-<unix seconds>` unless given;
/// claimed by the run folder rule (tauguard::run_folder: new or empty, held
/// until this process exits), so a bench never writes into your folder.
pub fn out_dir(name: &str, given: Option<PathBuf>) -> anyhow::Result<PathBuf> {
    let d = given.unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from("bench-out").join(format!("{name}-{secs}"))
    });
    tauguard::run_folder::claim(&d, false)
        .map_err(|e| anyhow::anyhow!("--out {e}"))?
        .hold_until_exit();
    Ok(d)
}

/// Write the bench's table as JSON.
pub fn write_table(dir: &Path, name: &str, value: &serde_json::Value) -> std::io::Result<()> {
    tauguard::records::write_json(&dir.join(format!("{name}.json")), value)
}
