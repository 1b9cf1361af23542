//! The clap definitions of `tauguard`: their doc comments are the help text.
//! Nothing here does work; `command/` does.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// tauguard: a hardware-in-the-loop runtime for sampled-data controllers,
/// holding the real sampling against the bound tau* = eps/(g2 c1 + 1)^2.
#[derive(Debug, Parser)]
#[command(name = "tauguard", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a scenario in-process (lockstep, deterministic) and write a run folder.
    Sim(SimArgs),
    /// Validate a scenario file and print what the theory says of it.
    Check(CheckArgs),
    /// Launch the plant and controller processes over shared memory, wait, gather the run folder.
    Run(RunArgs),
    /// (internal) Run as the plant process; what `tauguard-plant` runs.
    #[command(hide = true)]
    Plant(plant_proc::Args),
    /// (internal) Run as the controller process; what `tauguard-controller` runs.
    #[command(hide = true)]
    Controller(controller_proc::Args),
    /// Print the tables of a finished run from its files (and --plot them).
    Report(ReportArgs),
    /// Find the largest period stretch (as a fraction of tau*) that still keeps the state in Div 4, Div 3 u Div 4, the barrier.
    Sweep(SweepArgs),
    /// Re-run a recorded realtime run in lockstep with exactly its measured timing.
    Replay(ReplayArgs),
    /// Run a realtime scenario for minutes: memory growth, every anomaly, samples lost.
    Soak(SoakArgs),
    /// Benchmarks, printed as ratios against baselines measured in the same run.
    #[command(subcommand)]
    Bench(tauguard_bench::BenchCommand),
    /// Solve the paper's three tuning tasks: give two of --eps/--tau/--c1, plus --g2.
    Tune(TuneArgs),
    /// The timing for which each set is invariant for every admissible plant
    /// (Assumption 3): exact limits with zero delay, the largest delay for a
    /// period, a contract box, the verified region.
    Verify(VerifyArgs),
}

/// `tauguard verify`.
#[derive(Debug, clap::Args)]
pub struct VerifyArgs {
    /// Scenario file or built-in name.
    pub scenario: PathBuf,
    /// The period to give the largest delay for, seconds (default: tau).
    #[arg(long)]
    pub period: Option<f64>,
    /// A constant delay to check at the period, seconds (default: the
    /// scenario's deadline offset, or 0).
    #[arg(long, conflicts_with = "contract")]
    pub delay: Option<f64>,
    /// A contract box `T_MIN,T_MAX,D_MIN,D_MAX` (seconds; the timing may vary
    /// from sample to sample inside it) to check instead.
    #[arg(long, value_name = "T_MIN,T_MAX,D_MIN,D_MAX")]
    pub contract: Option<String>,
    /// From every x0 of Assumption 4 (Div 3 u Div 4) instead of the
    /// scenario's own x0.
    #[arg(long)]
    pub every_x0: bool,
    /// Draw the verified region (region.svg) into this folder.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Periods of the region's grid.
    #[arg(long, default_value_t = 12)]
    pub grid: usize,
    /// Print JSON instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// `tauguard sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Scenario file (TOML), or a built-in name: samg1, pert, lvb-bfa, lvb-linear, ic-0.201, ic-201.
    pub scenario: PathBuf,
    /// Run folder (default: a fresh folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plot: bool,
    /// Exit 1 when the verdict failed (the state left a set it had entered).
    #[arg(long)]
    pub check: bool,
}

/// `tauguard run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML), or a built-in name: samg1, pert, lvb-bfa, lvb-linear, ic-0.201, ic-201.
    pub scenario: PathBuf,
    /// Time mode.
    #[arg(long, default_value = "lockstep")]
    pub mode: tauguard::Mode,
    /// Run folder (default: a fresh folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plot: bool,
    /// Seconds a process may stay silent before its peer declares it hung.
    #[arg(long, default_value_t = 2.0)]
    pub peer_timeout: f64,
    /// Exit 1 when the verdict failed (the state left a set it had entered).
    #[arg(long)]
    pub check: bool,
    /// Start this program as the plant side (a hardware driver) instead of
    /// the built-in plant; overrides the scenario's [driver] command.
    #[arg(long)]
    pub plant_command: Option<PathBuf>,
    /// An argument for --plant-command (repeat for several).
    #[arg(long)]
    pub plant_arg: Vec<String>,
    /// Start this program as the controller side (a user's controller in
    /// any language, docs/CONTROLLER.md) instead of the built-in one; words
    /// separated by spaces are its arguments (`"python3 my_law.py"`);
    /// overrides the scenario's [controller] command.
    #[arg(long)]
    pub controller_command: Option<String>,
}

/// `tauguard sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Scenario file or built-in name.
    #[arg(default_value = "samg1")]
    pub scenario: PathBuf,
    /// What to grow: `stretch` (every period lasts tau + s tau*) or `delay`
    /// (every command takes effect s tau* after its sample).
    #[arg(long, default_value = "stretch")]
    pub axis: SweepAxis,
    /// Coarse scan step of the stretch, fraction of tau*.
    #[arg(long, default_value_t = 0.1)]
    pub step: f64,
    /// Largest stretch scanned, fraction of tau*.
    #[arg(long, default_value_t = 10.0)]
    pub max: f64,
    /// Bisection resolution, fraction of tau*.
    #[arg(long, default_value_t = 0.002)]
    pub resolution: f64,
    /// Simulated seconds per probe (default: the scenario's duration).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Folder for sweep.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `tauguard replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The realtime run folder to replay.
    pub run_dir: PathBuf,
    /// Where to write the replay (default: RUN_DIR/replay).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plot: bool,
}

/// `tauguard soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Scenario file or built-in name (its duration is replaced).
    #[arg(default_value = "samg1")]
    pub scenario: PathBuf,
    /// Minutes to run.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Seconds between memory samples.
    #[arg(long, default_value_t = 5.0)]
    pub sample_seconds: f64,
    /// Run folder (default: a fresh folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `tauguard report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The run folder.
    pub run_dir: PathBuf,
    /// Draw the plots (x(t), u(t); realtime: hold and period histograms, latency percentiles).
    #[arg(long)]
    pub plot: bool,
}

/// The timing a sweep grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepAxis {
    /// Every period stretched by s tau*.
    Stretch,
    /// Every command delayed by s tau* after its sample.
    Delay,
}

/// `tauguard check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scenario file (TOML), or a built-in name: samg1, pert, lvb-bfa, lvb-linear, ic-0.201, ic-201.
    pub scenario: PathBuf,
    /// A finished run: compare its measured maximum period and delay (from
    /// its timing.csv) with the theorem and the verified region, and exit 1
    /// when this machine did not hold the scenario's timing.
    #[arg(long, value_name = "RUN_DIR")]
    pub from: Option<PathBuf>,
}

/// `tauguard tune`.
#[derive(Debug, clap::Args)]
pub struct TuneArgs {
    /// Barrier half-width eps.
    #[arg(long)]
    pub eps: Option<f64>,
    /// Sampling period tau, seconds.
    #[arg(long)]
    pub tau: Option<f64>,
    /// Actuator capacity c1.
    #[arg(long)]
    pub c1: Option<f64>,
    /// Upper bound g2 of the input gain.
    #[arg(long)]
    pub g2: f64,
    /// Disturbance bound dbar (optional: gives the admissible c1 interval).
    #[arg(long)]
    pub dbar: Option<f64>,
}
