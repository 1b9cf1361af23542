//! The clap definitions of `tauguard-bridge`: their doc comments are the
//! help text; turning them into [`crate::bridge::Options`] checks every value.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::bridge::Options;
use crate::config::{self, ConfigError, Overrides};
use crate::Side;

/// tauguard-bridge: carries one run's state and command channels between
/// two hosts over Zenoh (mutual TLS), the plant and controller unchanged.
#[derive(Debug, Parser)]
#[command(name = "tauguard-bridge", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Bridge one run: start one on each host, then the plant and the controller.
    Run(RunArgs),
    /// Try a bridge's endpoint as another peer would: connect, read states, publish commands.
    Probe(crate::probe::ProbeArgs),
    /// Cross-host latency on a veth pair between two network namespaces: raw Zenoh, the bridge path, iceoryx2 on one host.
    Bench(crate::bench::BenchArgs),
    /// (internal) The echoing side of `bench`.
    #[command(hide = true)]
    BenchPeer(crate::bench::PeerArgs),
}

/// `tauguard-bridge run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Which process this host runs: the bridge stands in for the other one.
    #[arg(long, value_enum)]
    pub side: Side,
    /// The run id both processes and both bridges were given.
    #[arg(long)]
    pub run_id: String,
    /// Configuration file: endpoints and the [tls] certificates (docs/CROSS_HOST.md).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Listen on this endpoint, e.g. quic/0.0.0.0:7447 (repeatable; replaces the file's).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Connect to this endpoint, e.g. quic/rig.example:7447 (repeatable; replaces the file's).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Plain TCP, no authentication, no encryption: only on a network you trust.
    #[arg(long)]
    pub insecure: bool,
    /// Hold every state or command received from the network this many
    /// microseconds before delivering it: rehearse a slower network.
    #[arg(long, default_value_t = 0)]
    pub delay_us: u64,
    /// Seconds without anything from the other bridge after which the link
    /// counts as lost and the bridge ends (its process then sees its peer
    /// leave). Below the processes' --peer-timeout (2 s), so they end as
    /// "peer lost"; above QUIC's recovery after a short outage (~0.5 s).
    #[arg(long, default_value_t = 1.5)]
    pub link_timeout: f64,
    /// Seconds within which the other bridge and the local process must be there.
    #[arg(long, default_value_t = 60.0)]
    pub connect_timeout: f64,
    /// Poll the local process every this many microseconds (0: spin a core).
    #[arg(long, default_value_t = 20)]
    pub poll_us: u64,
    /// After delivering a message to the local process, poll it without
    /// sleeping for this many microseconds (lockstep answers come within
    /// microseconds: set it to ~50 there; it costs CPU).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Forward the plant's newest state at most every this many microseconds
    /// (0: every new one the poll finds).
    #[arg(long, default_value_t = 50)]
    pub state_period_us: u64,
    /// Zenoh's link lease, ms (a silent TCP link is closed after it).
    #[arg(long, default_value_t = 10_000)]
    pub lease_ms: u64,
    /// Pin the bridge (its loop and Zenoh's threads) to this core: keep it
    /// off the spinning plant's core.
    #[arg(long)]
    pub core: Option<usize>,
    /// Write the bridge's counts here (JSON) when it ends.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// (bench) Write every message's hop timestamps here.
    #[arg(long, hide = true)]
    pub trace: Option<PathBuf>,
}

fn secs(field: &str, s: f64, min: f64, max: f64) -> Result<u64, ConfigError> {
    if !(s >= min && s <= max) {
        return Err(ConfigError {
            field: field.to_string(),
            value: s.to_string(),
            rule: format!("must be {min}..={max} seconds"),
        });
    }
    Ok((s * 1e9) as u64)
}

impl RunArgs {
    /// The checked options.
    pub fn options(&self) -> Result<Options, ConfigError> {
        let run_id = tauguard::transport::RunId::new(&self.run_id).map_err(|e| ConfigError {
            field: "--run-id".into(),
            value: self.run_id.clone(),
            rule: e.to_string(),
        })?;
        let link = config::load(
            &Overrides {
                file: self.config.clone(),
                listen: self.listen.clone(),
                connect: self.connect.clone(),
                insecure: self.insecure,
            },
            self.lease_ms,
        )?;
        if self.delay_us > 1_000_000 {
            return Err(ConfigError {
                field: "--delay-us".into(),
                value: self.delay_us.to_string(),
                rule: "must be at most 1000000 (1 s)".into(),
            });
        }
        if self.poll_us > 10_000 || self.state_period_us > 1_000_000 {
            return Err(ConfigError {
                field: "--poll-us/--state-period-us".into(),
                value: format!("{}/{}", self.poll_us, self.state_period_us),
                rule: "--poll-us at most 10000, --state-period-us at most 1000000".into(),
            });
        }
        Ok(Options {
            side: self.side,
            run_id,
            link,
            delay_ns: self.delay_us * 1000,
            link_timeout_ns: secs("--link-timeout", self.link_timeout, 0.05, 3600.0)?,
            connect_timeout_ns: secs("--connect-timeout", self.connect_timeout, 0.1, 86400.0)?,
            poll_ns: self.poll_us * 1000,
            state_period_ns: self.state_period_us * 1000,
            spin_ns: self.spin_us.min(100_000) * 1000,
            report: self.report.clone(),
            core: self.core,
            trace: self.trace.clone(),
        })
    }
}
