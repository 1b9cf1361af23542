//! A vector plant behind the unchanged controller: a DC motor position
//! loop, state `x = (angle, speed)`, written as a `PlantModel` (its ODE)
//! and run by tauguard's one plant loop (`ModelDevice`), so the monitor
//! watches its sliding variable at every plant step and the records carry
//! the whole state.
//!
//! Motor: `theta' = w`, `J w' = Kt (V - Ke w)/R - b w - T_load(t)`, the
//! command `u = V`. Sliding variable `sigma = lambda theta + w`:
//! `sigma' = lambda w + w' = g (u + delta)` with `g = Kt/(J R)` and, for
//! `lambda = (Kt Ke/R + b)/J` (the speed terms cancel),
//! `delta = -T_load(t) R/Kt`, so `|delta| <= max|T_load| R/Kt` (the
//! scenario's `dbar`). On `sigma = 0` the angle decays as `exp(-lambda t)`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use tauguard::plant::{Integrator, ModelDevice, PlantModel};
use tauguard::plant_process;
use tauguard::shell::ProcessArgs;
use tauguard::state::StateVec;
use tauguard::{exit, Mode, Scenario};

/// The motor's constants (the scenario's `[driver]` table).
#[derive(Debug, Clone, Copy, serde::Deserialize)]
struct Motor {
    j: f64,
    kt: f64,
    ke: f64,
    r: f64,
    b: f64,
    theta0: f64,
    w0: f64,
    load_amplitude: f64,
    load_hz: f64,
}

impl Motor {
    /// The surface's slope that cancels the speed terms of `sigma'`.
    fn lambda(&self) -> f64 {
        (self.kt * self.ke / self.r + self.b) / self.j
    }
}

impl PlantModel for Motor {
    fn dim(&self) -> usize {
        2
    }
    fn initial(&self) -> StateVec {
        StateVec::from_slice(&[self.theta0, self.w0]).expect("two components")
    }
    fn f(&self, t: f64, x: &[f64], u: f64, dx: &mut [f64]) {
        let load = self.load_amplitude * (2.0 * std::f64::consts::PI * self.load_hz * t).sin();
        let i = (u - self.ke * x[1]) / self.r;
        dx[0] = x[1];
        dx[1] = (self.kt * i - self.b * x[1] - load) / self.j;
    }
    fn sigma(&self, x: &[f64]) -> f64 {
        self.lambda() * x[0] + x[1]
    }
}

/// The arguments every plant-side process takes (the launcher passes them).
#[derive(Debug, Parser)]
#[command(
    name = "motor-position",
    about = "tauguard example: a vector plant (DC motor position loop)"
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
    let motor: Motor = toml::Value::Table(table)
        .try_into()
        .map_err(|e| bad(format!("[driver] of {}: {e}", a.scenario.display())))?;
    let device = ModelDevice::new(
        motor,
        Integrator::Euler,
        scenario.plant.h,
        scenario.safe_command,
    );
    let p = ProcessArgs {
        scenario,
        run_id: a.run_id,
        out: a.out,
        connect_timeout: a.connect_timeout,
        peer_timeout: a.peer_timeout,
    };
    plant_process::run(device, &p, a.mode)
}

fn main() -> ExitCode {
    tauguard::exit::process_exit("motor-position", run(Args::parse()))
}
