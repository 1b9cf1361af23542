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
    /// Compare two run folders: verdicts, counts, percentiles side by side;
    /// exit 1 when RUN_B regresses past --threshold.
    Diff(DiffArgs),
    /// The timing for which each set is invariant for every admissible plant
    /// (Assumption 3): exact limits with zero delay, the largest delay for a
    /// period, a contract box, the verified region.
    Verify(VerifyArgs),
    /// A design-space map: a grid over two knobs (tau, stretch, delay, c1,
    /// eps, dbar, x0), each cell a run in process, on every core; which
    /// sets each cell keeps, as CSV, JSON and a heatmap with tau*.
    Map(MapArgs),
    /// Can this machine hold this scenario? A realtime run of its own
    /// processes and knobs, every command judged against the verified
    /// region: the slack, the episodes outside, the chance a run stays
    /// inside, and advice (--plan: the contract this machine holds best).
    Qualify(QualifyArgs),
    /// `qualify --plan`: search the period and deadline offset this
    /// machine holds best inside the verified region, and measure it.
    Plan(QualifyArgs),
}

/// `tauguard qualify` and `tauguard plan`.
#[derive(Debug, clap::Args)]
pub struct QualifyArgs {
    /// Scenario file or built-in name.
    #[arg(default_value = "samg1-rt")]
    pub scenario: PathBuf,
    /// Override one field of the scenario (as `sim --set`).
    #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_set)]
    pub set: Vec<(String, String)>,
    /// Seconds of realtime measurement (each, with --plan).
    #[arg(long, default_value_t = 10.0, value_parser = parse_duration)]
    pub seconds: f64,
    /// Also search the contract this machine holds best, and measure it.
    #[arg(long)]
    pub plan: bool,
    /// The folder of the measurements.
    #[command(flatten)]
    pub out: OutArgs,
    /// Print one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

impl Command {
    /// Whether the command was asked for JSON (`--json`): its stdout is
    /// then one JSON document, whatever happens (`crate::json`).
    pub fn json(&self) -> bool {
        match self {
            Command::Sim(a) => a.json,
            Command::Check(a) => a.json,
            Command::Run(a) => a.json,
            Command::Report(a) => a.json,
            Command::Sweep(a) => a.json,
            Command::Tune(a) => a.json,
            Command::Diff(a) => a.json,
            Command::Verify(a) => a.json,
            Command::Qualify(a) | Command::Plan(a) => a.json,
            Command::Plant(_)
            | Command::Controller(_)
            | Command::Replay(_)
            | Command::Soak(_)
            | Command::Bench(_)
            | Command::Map(_) => false,
        }
    }

    /// The command's name, as typed.
    pub fn name(&self) -> &'static str {
        match self {
            Command::Sim(_) => "sim",
            Command::Check(_) => "check",
            Command::Run(_) => "run",
            Command::Plant(_) => "plant",
            Command::Controller(_) => "controller",
            Command::Report(_) => "report",
            Command::Sweep(_) => "sweep",
            Command::Replay(_) => "replay",
            Command::Soak(_) => "soak",
            Command::Bench(_) => "bench",
            Command::Tune(_) => "tune",
            Command::Diff(_) => "diff",
            Command::Verify(_) => "verify",
            Command::Map(_) => "map",
            Command::Qualify(_) => "qualify",
            Command::Plan(_) => "plan",
        }
    }
}

/// `tauguard map`.
#[derive(Debug, clap::Args)]
pub struct MapArgs {
    /// Scenario file or built-in name.
    #[arg(default_value = "samg1")]
    pub scenario: PathBuf,
    /// Override one field of the scenario (as `sim --set`).
    #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_set)]
    pub set: Vec<(String, String)>,
    /// The x axis, KNOB=LO..HI:N (stretch and delay in fractions of tau*).
    #[arg(long, default_value = "tau=50e-6..300e-6:26")]
    pub x: tauguard::map::Axis,
    /// The y axis, KNOB=LO..HI:N.
    #[arg(long, default_value = "delay=0..1:21")]
    pub y: tauguard::map::Axis,
    /// Simulated seconds per cell (default: the scenario's duration).
    #[arg(long, value_parser = parse_duration)]
    pub duration: Option<f64>,
    /// Threads (default: every core; at most this machine's cores).
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<usize>,
    /// Folder for map.csv, map.json and map.svg (default: a fresh folder
    /// under runs/). It must not exist or be empty, unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Clear a non-empty --out folder first: only what tauguard wrote there
    /// (anything else in it is refused, and nothing removed).
    #[arg(long)]
    pub force: bool,
}

/// A scenario and its overrides (sim, run, soak, sweep, check).
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML), or a built-in name: samg1, samg1-rt, pert, lvb-bfa, lvb-linear, ic-0.201, ic-201, tau-star-insufficient.
    pub scenario: PathBuf,
    /// Override one field of the scenario: `--set controller.tau=1e-4`
    /// (any dotted path; the value is TOML, or a string). Repeat for
    /// several; validated like the file.
    #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_set)]
    pub set: Vec<(String, String)>,
    /// Override the scenario's duration, seconds (`--set duration=S`).
    #[arg(long, value_parser = parse_duration)]
    pub duration: Option<f64>,
}

impl ScenarioArgs {
    /// Every override, `--duration` last.
    pub fn overrides(&self) -> Vec<(String, String)> {
        let mut v = self.set.clone();
        if let Some(d) = self.duration {
            v.push(("duration".into(), format!("{d:e}")));
        }
        v
    }
}

fn parse_set(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
        _ => Err(format!(
            "{s:?}: expected PATH=VALUE, e.g. controller.tau=1e-4"
        )),
    }
}

/// A duration flag: finite, > 0, at most a day, as every duration flag
/// (README, exit code 2).
fn parse_duration(s: &str) -> Result<f64, String> {
    tauguard::exit::parse_seconds(s)
}

/// `soak --minutes`: a duration flag in minutes, so at most a day too.
fn parse_minutes(s: &str) -> Result<f64, String> {
    let v = parse_positive(s)?;
    let most = tauguard::exit::MAX_FLAG_SECONDS / 60.0;
    if v > most {
        return Err(format!("{s} min: must be at most {most} (a day)"));
    }
    Ok(v)
}

/// The cores this machine gives the process (1 when it cannot tell).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `map --threads`: 1 up to the machine's cores (more only take turns on
/// them; 2^64 - 1 spawned threads until the machine gave up).
fn parse_threads(s: &str) -> Result<usize, String> {
    let most = cores();
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=most).contains(&n) => Ok(n),
        _ => Err(format!(
            "{s}: must be a whole number of threads in 1..={most} (this machine's cores)"
        )),
    }
}

/// The most periods of `verify --plot`'s grid: each is a delay search per
/// set, 0.7 s for samg1 on this project's 2-core VM with nothing else
/// running (grid 12: 11.2 s, grid 40: 30.8 s), so the largest grid draws in
/// about a minute (README's table of bounds).
pub const MAX_GRID: usize = 80;

/// `verify --grid`: 2..=[`MAX_GRID`] periods.
fn parse_grid(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (2..=MAX_GRID).contains(&n) => Ok(n),
        _ => Err(format!(
            "{s}: must be a whole number of periods in 2..={MAX_GRID} (each is a delay search per set)"
        )),
    }
}

/// A positive finite number (sweep steps, minutes).
fn parse_positive(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{s}: must be a finite number > 0"));
    }
    Ok(v)
}

/// Where a command writes its run folder.
#[derive(Debug, Clone, clap::Args)]
pub struct OutArgs {
    /// Run folder (default: a fresh folder under runs/). It must not exist
    /// or be empty, unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Clear a non-empty --out folder first: only what tauguard wrote there,
    /// as its .tauguard-run lists (anything else in it is refused, and
    /// nothing removed).
    #[arg(long)]
    pub force: bool,
}

/// `tauguard verify`.
#[derive(Debug, clap::Args)]
pub struct VerifyArgs {
    /// Scenario file or built-in name.
    pub scenario: PathBuf,
    /// The period to give the largest delay for, seconds (default: tau;
    /// finite, at least one plant step h).
    #[arg(long, value_parser = parse_positive)]
    pub period: Option<f64>,
    /// A constant delay to check at the period, seconds (default: the
    /// scenario's deadline offset, or 0; finite, >= 0).
    #[arg(long, conflicts_with = "contract", value_parser = parse_nonnegative)]
    pub delay: Option<f64>,
    /// A contract box `T_MIN,T_MAX,D_MIN,D_MAX` (seconds; the timing may vary
    /// from sample to sample inside it) to check instead.
    #[arg(long, value_name = "T_MIN,T_MAX,D_MIN,D_MAX")]
    pub contract: Option<String>,
    /// From every x0 of Assumption 4 (Div 3 u Div 4) instead of the
    /// scenario's own x0.
    #[arg(long)]
    pub every_x0: bool,
    /// Draw the verified region (region.svg) into this folder. It must not
    /// exist or be empty, unless --force.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Clear a non-empty --plot folder first: only what tauguard wrote there.
    #[arg(long, requires = "plot")]
    pub force: bool,
    /// Periods of the region's grid (2..=80: the largest draws in about a
    /// minute).
    #[arg(long, default_value_t = 12, value_parser = parse_grid)]
    pub grid: usize,
    /// Print JSON instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// `tauguard sim`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    /// The scenario.
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// The run folder.
    #[command(flatten)]
    pub out: OutArgs,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plot: bool,
    /// Exit 1 unless the verdict is HELD or HELD (verified) and the run complete.
    #[arg(long)]
    pub check: bool,
    /// Print the run's report as JSON on stdout (the tables go nowhere).
    #[arg(long)]
    pub json: bool,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `tauguard run`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// The scenario.
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Time mode.
    #[arg(long, default_value = "lockstep")]
    pub mode: tauguard::Mode,
    /// The run folder.
    #[command(flatten)]
    pub out: OutArgs,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plot: bool,
    /// Seconds a process may stay silent before its peer declares it hung
    /// (finite, > 0, at most a day).
    #[arg(long, default_value_t = 2.0, value_parser = tauguard::exit::parse_seconds)]
    pub peer_timeout: f64,
    /// Exit 1 unless the verdict is HELD or HELD (verified) and the run complete.
    #[arg(long)]
    pub check: bool,
    /// Print the run's report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No live view (it shows on a terminal only).
    #[arg(long, short)]
    pub quiet: bool,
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
#[command(allow_negative_numbers = true)]
pub struct SweepArgs {
    /// Scenario file or built-in name.
    #[arg(default_value = "samg1")]
    pub scenario: PathBuf,
    /// Override one field of the scenario (as `sim --set`).
    #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_set)]
    pub set: Vec<(String, String)>,
    /// What to grow: `stretch` (every period lasts tau + s tau*) or `delay`
    /// (every command takes effect s tau* after its sample).
    #[arg(long, default_value = "stretch")]
    pub axis: SweepAxis,
    /// Coarse scan step of the stretch, fraction of tau* (finite, > 0; at
    /// most 10000 steps up to --max).
    #[arg(long, default_value_t = 0.1, value_parser = parse_positive)]
    pub step: f64,
    /// Largest stretch scanned, fraction of tau* (finite, > 0).
    #[arg(long, default_value_t = 10.0, value_parser = parse_positive)]
    pub max: f64,
    /// Bisection resolution, fraction of tau* (finite, > 0; the bisection
    /// also stops at one plant step).
    #[arg(long, default_value_t = 0.002, value_parser = parse_positive)]
    pub resolution: f64,
    /// Simulated seconds per probe (default: the scenario's duration).
    #[arg(long, value_parser = parse_duration)]
    pub duration: Option<f64>,
    /// Folder for sweep.json. It must not exist or be empty, unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Clear a non-empty --out folder first: only what tauguard wrote there.
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Print the sweep's table as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `tauguard replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The realtime run folder to replay.
    pub run_dir: PathBuf,
    /// Where to write the replay (default: RUN_DIR/replay, rewritten each
    /// time). It must not exist or be empty, unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Clear a non-empty --out folder first: only what tauguard wrote there.
    #[arg(long)]
    pub force: bool,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plot: bool,
}

/// `tauguard soak`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct SoakArgs {
    /// Scenario file or built-in name (its duration is replaced).
    #[arg(default_value = "samg1")]
    pub scenario: PathBuf,
    /// Override one field of the scenario (as `sim --set`).
    #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_set)]
    pub set: Vec<(String, String)>,
    /// Minutes to run (finite, > 0, at most a day).
    #[arg(long, default_value_t = 10.0, value_parser = parse_minutes)]
    pub minutes: f64,
    /// Seconds to run instead of --minutes.
    #[arg(long, value_parser = parse_duration, conflicts_with = "minutes")]
    pub duration: Option<f64>,
    /// Seconds between memory samples (finite, > 0, at most a day).
    #[arg(long, default_value_t = 5.0, value_parser = parse_duration)]
    pub sample_seconds: f64,
    /// The run folder.
    #[command(flatten)]
    pub out: OutArgs,
    /// Exit 1 unless the verdict is HELD or HELD (verified) and the run complete.
    #[arg(long)]
    pub check: bool,
    /// No live view.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `tauguard report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The run folder.
    pub run_dir: PathBuf,
    /// Draw the plots (x(t), u(t); realtime: hold and period histograms, latency percentiles).
    #[arg(long)]
    pub plot: bool,
    /// Print the run's report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `tauguard diff`.
#[derive(Debug, clap::Args)]
pub struct DiffArgs {
    /// The baseline run folder.
    pub run_a: PathBuf,
    /// The run folder compared with it.
    pub run_b: PathBuf,
    /// Relative growth of a gated quantity that counts as a regression
    /// (0.1: B more than 10% above A).
    #[arg(long, default_value_t = 0.1, value_parser = parse_nonnegative)]
    pub threshold: f64,
    /// Print the comparison as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

fn parse_nonnegative(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !(v.is_finite() && v >= 0.0) {
        return Err(format!("{s}: must be a finite number >= 0"));
    }
    Ok(v)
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
#[command(allow_negative_numbers = true)]
pub struct CheckArgs {
    /// The scenario.
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Print what check finds as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// A finished run: compare its measured maximum period and delay (from
    /// its timing.csv) with the theorem and the verified region, and exit 1
    /// when this machine did not hold the scenario's timing.
    #[arg(long, value_name = "RUN_DIR")]
    pub from: Option<PathBuf>,
}

/// `tauguard tune`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct TuneArgs {
    /// Print the tasks as JSON on stdout.
    #[arg(long)]
    pub json: bool,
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
