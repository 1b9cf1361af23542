//! Your own controller and your own plant, in Rust, at engine speed: a
//! crate on tauguard's library needs only a `Controller` (the no_std
//! core's trait), a `PlantModel` (its ODE), and `engine::run_custom`.
//! This one runs a boundary-layer law on a time-varying plant once (a run
//! folder as `tauguard sim` writes it), then sweeps the sampling period.
//!
//!     cargo run --release --example own-law -- --out runs/own-law

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use tauguard::control::{Claim, Controller, Declaration, Sample};
use tauguard::engine::{run_custom, write_run};
use tauguard::plant::{Integrator, ModelDevice, PlantModel};
use tauguard::state::StateVec;
use tauguard::stop::StopFlag;
use tauguard::Scenario;

/// A boundary-layer sign law: `u = -c1 sat(sigma / phi)`.
#[derive(Debug, Clone, Copy)]
pub struct BoundaryLayer {
    /// Actuator capacity.
    pub c1: f64,
    /// Boundary layer width.
    pub phi: f64,
    /// The barrier the user claims to keep.
    pub eps: f64,
}

impl Controller for BoundaryLayer {
    fn step(&mut self, s: &Sample<'_>) -> f64 {
        -self.c1 * (s.sigma / self.phi).clamp(-1.0, 1.0)
    }
    fn declaration(&self) -> Declaration {
        Declaration {
            claim: Claim::Divisions {
                eps: self.eps,
                c1: self.c1,
            },
            // The user's own analysis of their law: the bound the monitor
            // holds every hold against.
            tau_star: Some(2e-4),
        }
    }
}

/// A scalar plant with a time-varying gain and disturbance:
/// `x' = g(t) (delta(t) + u)`.
#[derive(Debug, Clone, Copy)]
pub struct Wobbly {
    x0: f64,
}

impl PlantModel for Wobbly {
    fn dim(&self) -> usize {
        1
    }
    fn initial(&self) -> StateVec {
        StateVec::scalar(self.x0)
    }
    fn f(&self, t: f64, x: &[f64], u: f64, dx: &mut [f64]) {
        let _ = x;
        let g = 1.2 + 0.3 * (3.0 * t).sin();
        let delta = 2.0 * (20.0 * t).sin();
        dx[0] = g * (delta + u);
    }
    fn sigma(&self, x: &[f64]) -> f64 {
        x[0]
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "own-law",
    about = "tauguard example: your own law and plant, in process"
)]
struct Args {
    /// Run folder of the single run; the sweep's table goes there too.
    #[arg(long, default_value = "runs/own-law")]
    out: PathBuf,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let scn = match Scenario::parse(include_str!("own-law.toml"), "own-law.toml") {
        Ok(s) => s,
        Err(e) => {
            eprintln!("own-law: {e}");
            return tauguard::exit::exit_code(tauguard::exit::BAD_INPUT);
        }
    };
    let law = BoundaryLayer {
        c1: 5.0,
        phi: 0.004,
        eps: scn.eps,
    };
    let device = |s: &Scenario| {
        ModelDevice::new(
            Wobbly { x0: s.plant.x0 },
            Integrator::Euler,
            s.plant.h,
            s.safe_command,
        )
    };
    let stop = StopFlag::never();
    let r = match run_custom(&scn, law, device(&scn), &stop) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("own-law: {e}");
            return tauguard::exit::exit_code(e.code);
        }
    };
    match write_run(&a.out, &scn.declared_by(law.declaration()), &r) {
        Ok(report) => println!(
            "{}\nrun folder    {}",
            report.verdict_line(),
            a.out.display()
        ),
        Err(e) => {
            eprintln!("own-law: writing {}: {e}", a.out.display());
            return tauguard::exit::exit_code(tauguard::exit::IO);
        }
    }
    // The sweep: the period in quarters of the declared bound, each probe
    // a whole run at engine speed; Div 4 kept at every plant step?
    let mut rows = Vec::new();
    for quarter in (1..=40u32).step_by(3) {
        let mut f = scn.file.clone();
        f.controller.tau = f64::from(quarter) * 0.25 * 2e-4;
        let Ok(s) = f.validate() else { continue };
        let Ok(r) = run_custom(&s, law, device(&s), &stop) else {
            continue;
        };
        let m = r.summary();
        let kept = m.first_entry_final_set.is_some() && !m.left_final_set_after_entry;
        println!(
            "tau = {:.2} declared tau*   Div 4 kept: {kept}   max |x| = {:.4e}",
            f64::from(quarter) * 0.25,
            m.max_abs_x
        );
        rows.push(serde_json::json!({"tau": s.tau, "div4_kept": kept, "max_abs_x": m.max_abs_x}));
    }
    if let Err(e) = tauguard::records::write_json(&a.out.join("sweep.json"), &rows) {
        eprintln!("own-law: {e}");
        return tauguard::exit::exit_code(tauguard::exit::IO);
    }
    tauguard::exit::exit_code(tauguard::exit::OK)
}
