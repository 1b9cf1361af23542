//! `tauguard bench ...`: measurements printed as ratios against a baseline
//! measured in the same run on the same machine. One file per bench.

pub mod engine;
pub mod transport;
pub mod wakeup;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::cli::BenchCommand;

/// Dispatch one bench.
pub fn run(b: BenchCommand) -> anyhow::Result<ExitCode> {
    match b {
        BenchCommand::Engine(a) => engine::run(a)?,
        BenchCommand::Wakeup(a) => wakeup::run(a)?,
        BenchCommand::Transport(a) => transport::run(a)?,
        BenchCommand::TransportPeer(a) => return transport::peer(a),
    }
    Ok(ExitCode::SUCCESS)
}

/// A fresh bench folder: `bench-out/<name>-<unix seconds>` unless given.
pub fn out_dir(name: &str, given: Option<PathBuf>) -> std::io::Result<PathBuf> {
    let d = given.unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from("bench-out").join(format!("{name}-{secs}"))
    });
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

/// Write the bench's table as JSON.
pub fn write_table(dir: &Path, name: &str, value: &serde_json::Value) -> std::io::Result<()> {
    tauguard::records::write_json(&dir.join(format!("{name}.json")), value)
}
