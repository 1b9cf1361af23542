//! A driver whose device fails on purpose, for the tests of exit code 9
//! (docs/HARDWARE.md): the simulated plant behind tauguard's traits, with a
//! fault of a chosen `PlantErrorKind` injected into `read` or `write` from
//! a chosen tick on.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use tauguard::plant::io::infallible;
use tauguard::plant::{
    Actuator, Device, Measurement, PlantError, PlantErrorKind, Sensor, SimDevice, SimPlant, Tick,
};
use tauguard::plant_process;
use tauguard::shell::ProcessArgs;
use tauguard::{exit, Mode, Scenario};

/// The fault to inject, then the arguments every plant-side process takes.
#[derive(Debug, Parser)]
#[command(
    name = "failing-driver",
    about = "tauguard test driver: a device that fails"
)]
struct Args {
    /// timeout, out-of-range, disconnected or other.
    #[arg(long)]
    fail_kind: String,
    /// Where the fault strikes: read or write.
    #[arg(long, default_value = "read")]
    fail_in: String,
    /// The first tick at which it strikes.
    #[arg(long, default_value_t = 20_000)]
    fail_at: Tick,
    /// Milliseconds to linger after the loop failed before exiting (a
    /// driver that shuts its hardware down slowly: its peer exits first).
    #[arg(long, default_value_t = 0)]
    linger_ms: u64,
    #[arg(long)]
    scenario: PathBuf,
    #[arg(long)]
    run_id: String,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value = "lockstep")]
    mode: Mode,
    #[arg(long, default_value_t = 10.0)]
    connect_timeout: f64,
    #[arg(long, default_value_t = 2.0)]
    peer_timeout: f64,
}

/// The injected fault.
#[derive(Debug)]
struct Fault {
    kind: PlantErrorKind,
    op: &'static str,
    tick: Tick,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "injected {:?} fault in {} at tick {}",
            self.kind, self.op, self.tick
        )
    }
}
impl std::error::Error for Fault {}
impl PlantError for Fault {
    fn kind(&self) -> PlantErrorKind {
        self.kind
    }
}

/// The simulated plant with the fault.
struct Failing {
    dev: SimDevice,
    kind: PlantErrorKind,
    in_write: bool,
    at: Tick,
}

impl Failing {
    fn strikes(&self, write: bool, now: Tick) -> Result<(), Fault> {
        if write == self.in_write && now >= self.at {
            return Err(Fault {
                kind: self.kind,
                op: if write { "write" } else { "read" },
                tick: now,
            });
        }
        Ok(())
    }
}

impl Sensor for Failing {
    type Error = Fault;
    fn read(&mut self, now: Tick) -> Result<Measurement, Fault> {
        self.strikes(false, now)?;
        Ok(infallible(self.dev.read(now)))
    }
}

/// Read once per tick (the default): every read can fail.
impl Device for Failing {}

impl Actuator for Failing {
    type Error = Fault;
    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Fault> {
        self.strikes(true, now)?;
        Ok(infallible(self.dev.write(u, x_sampled, now)))
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Fault> {
        Ok(infallible(self.dev.hold_safe(u_safe, now)))
    }
}

fn run(a: Args) -> Result<(), exit::Failure> {
    let bad = |e: String| exit::Failure::new(exit::BAD_INPUT, e);
    let kind = match a.fail_kind.as_str() {
        "timeout" => PlantErrorKind::Timeout,
        "out-of-range" => PlantErrorKind::OutOfRange,
        "disconnected" => PlantErrorKind::Disconnected,
        "other" => PlantErrorKind::Other,
        k => {
            return Err(bad(format!(
                "--fail-kind {k}: timeout, out-of-range, disconnected or other"
            )))
        }
    };
    let in_write = match a.fail_in.as_str() {
        "read" => false,
        "write" => true,
        w => return Err(bad(format!("--fail-in {w}: read or write"))),
    };
    let scenario = Scenario::load(&a.scenario).map_err(|e| bad(e.to_string()))?;
    let dev = Failing {
        dev: SimDevice::new(SimPlant::new(scenario.plant), scenario.safe_command),
        kind,
        in_write,
        at: a.fail_at,
    };
    let p = ProcessArgs {
        scenario,
        run_id: a.run_id,
        out: a.out,
        connect_timeout: a.connect_timeout,
        peer_timeout: a.peer_timeout,
    };
    plant_process::run(dev, &p, a.mode)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let linger = std::time::Duration::from_millis(args.linger_ms);
    let r = run(args);
    if r.is_err() {
        std::thread::sleep(linger);
    }
    tauguard::exit::process_exit("failing-driver", r)
}
