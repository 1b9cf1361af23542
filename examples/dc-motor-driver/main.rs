//! An example hardware driver, written only against tauguard's public
//! contract: an emulated DC motor speed loop with its own dynamics and its
//! own timing, reduced to the paper's relative-degree-one form through an
//! output function, run against the unchanged controller process.
//!
//! Motor (inductance neglected): `J w' = Kt i - b w - T_load(t)`,
//! `i = (V - Ke w) / R`. Output `x = w - w_ref` (a sliding variable): with
//! the command `u = V - V_nom` (the driver adds the nominal voltage
//! `V_nom = (b R/Kt + Ke) w_ref`),
//! `x' = g (u + delta)` with `g = Kt/(J R)` and
//! `delta = -(R/Kt)((b + Kt Ke/R) x + T_load(t))`, bounded by the scenario's
//! declared `dbar`. Its own timing: the encoder measures the speed every
//! `encoder_period_us` with a resolution of `encoder_resolution` rad/s; the
//! PWM stage applies a new voltage `pwm_latency_us` after the command.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use tauguard::plant_process;
use tauguard::shell::ProcessArgs;
use tauguard::{exit, Mode, Scenario};

mod motor;
use motor::{DcMotor, MotorParams};

/// The arguments every plant-side process takes (the launcher passes them).
#[derive(Debug, Parser)]
#[command(
    name = "dc-motor-driver",
    about = "tauguard example driver: an emulated DC motor speed loop"
)]
struct Args {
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

fn run(a: Args) -> Result<(), exit::Failure> {
    let bad = |e: String| exit::Failure::new(exit::BAD_INPUT, e);
    let scenario = Scenario::load(&a.scenario).map_err(|e| bad(e.to_string()))?;
    let table = scenario
        .file
        .driver
        .clone()
        .ok_or_else(|| bad("the scenario has no [driver] table".into()))?;
    let params: MotorParams = toml::Value::Table(table)
        .try_into()
        .map_err(|e| bad(format!("[driver] of {}: {e}", a.scenario.display())))?;
    let motor = DcMotor::new(params, scenario.plant.h, scenario.plant.x0);
    let p = ProcessArgs {
        scenario,
        run_id: a.run_id,
        out: a.out,
        connect_timeout: a.connect_timeout,
        peer_timeout: a.peer_timeout,
    };
    plant_process::run(motor, &p, a.mode)
}

fn main() -> ExitCode {
    tauguard::exit::process_exit("dc-motor-driver", run(Args::parse()))
}
