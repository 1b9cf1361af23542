//! The engine's block Euler kernel (forcing from tables, running sums,
//! the watch over blocks) against the kernel it replaced, on every shipped
//! scenario of the simulated plant: the same loop, the same law, the same
//! faults, and a device that integrates step by step the old way,
//! `x += h g(t) (delta(t) + u)` with libm's g and delta at every step.

use std::path::PathBuf;

use tauguard::control::Law;
use tauguard::engine::{run_custom, sim_device, RunResult};
use tauguard::plant::io::Never;
use tauguard::plant::{Actuator, Device, Measurement, PaperModel, Sensor, Tick};
use tauguard::stop::StopFlag;
use tauguard::theory::sign;
use tauguard::Scenario;

/// The old kernel: explicit Euler a step at a time, libm at every step.
struct StepByStep {
    m: PaperModel,
    x: f64,
    n: Tick,
    u: f64,
    held: f64,
}

impl Sensor for StepByStep {
    type Error = Never;
    fn read(&mut self, now: Tick) -> Result<Measurement, Never> {
        while self.n < now {
            let t = self.n as f64 * self.m.h;
            let g = self.m.gain.eval(t);
            let d = self.m.disturbance.eval(t, self.held);
            self.x += self.m.h * (g * (d + self.u));
            self.n += 1;
        }
        Ok(Measurement::scalar(self.n, self.x))
    }
}

impl Actuator for StepByStep {
    type Error = Never;
    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u;
        self.held = sign(x_sampled);
        Ok(now)
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u_safe;
        Ok(now)
    }
}

impl Device for StepByStep {
    fn prepare(&mut self, _from: Tick, _steps: u64, x_k: f64) {
        self.held = sign(x_k);
    }
    /// The paper's plant, as the simulated one: inside the declared bounds.
    fn keeps_declared_bounds(&self) -> bool {
        true
    }
}

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn run<D: Device>(s: &Scenario, dev: D) -> RunResult {
    run_custom(s, Law(s.law), dev, &StopFlag::never()).unwrap_or_else(|e| panic!("{e}"))
}

/// The largest difference over the run, relative to the largest magnitude.
fn relative_gap(a: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut gap, mut scale) = (0.0f64, 0.0f64);
    for (p, q) in a {
        gap = gap.max((p - q).abs());
        scale = scale.max(p.abs()).max(q.abs());
    }
    gap / scale.max(f64::MIN_POSITIVE)
}

#[test]
fn the_block_kernel_agrees_with_the_step_by_step_kernel_on_every_shipped_scenario() {
    for name in [
        "samg1",
        "samg1-rt",
        "ic-0.201",
        "ic-201",
        "lvb-bfa",
        "lvb-linear",
        "pert",
        "tau-star-insufficient",
    ] {
        let s = scenario(name);
        let old = StepByStep {
            m: s.plant,
            x: s.plant.x0,
            n: 0,
            u: s.safe_command,
            held: sign(s.plant.x0),
        };
        let (a, b) = (run(&s, sim_device(&s)), run(&s, old));
        let (sa, sb) = (a.samples(), b.samples());
        assert_eq!(sa.len(), sb.len(), "{name}: samples");
        assert!(sa.len() as u64 >= s.samples.min(2), "{name}: ran");
        // Past the barrier BFA's command changes sign (pert goes there by
        // design): what follows is a runaway whose details any rounding
        // decides, so the trajectories are compared up to the first exit.
        let barrier = |r: &RunResult| {
            r.result
                .excursions
                .iter()
                .find(|e| e.level == tauguard::invariance::Level::Barrier)
                .map_or(f64::INFINITY, |e| e.t)
        };
        let cut = barrier(&a).min(barrier(&b));
        let pairs = || sa.iter().zip(&sb).take_while(|(p, _)| p.t < cut);
        assert!(pairs().count() >= 1, "{name}: compared");
        let gx = relative_gap(pairs().map(|(p, q)| (p.x, q.x)));
        let gu = relative_gap(pairs().map(|(p, q)| (p.u, q.u)));
        // The states agree to 1e-12. The commands are the law's of those
        // states and carry its conditioning: BFA's u = -x/(eps - |x|) has
        // a relative sensitivity of eps/(eps - |x|), unbounded at the
        // barrier (measured: ic-0.201 1.6e-12 for 1.9e-14 in x, ic-201,
        // which comes in from 201, 6.5e-9 for 1.1e-13).
        assert!(gx <= 1e-12 && gu <= 1e-7, "{name}: x {gx:e}, u {gu:e}");
        let (ma, mb) = (a.summary().max_abs_x, b.summary().max_abs_x);
        if cut.is_infinite() {
            assert!((ma - mb).abs() <= 1e-12 * mb, "{name}: max|x| {ma} vs {mb}");
        }
        let steps = |r: &RunResult| -> Vec<_> {
            r.result
                .excursions
                .iter()
                .map(|e| (e.step, e.level))
                .collect()
        };
        if name == "tau-star-insufficient" || cut.is_finite() {
            // tau-star-insufficient's state converges onto the Div 4 bound:
            // after the first few excursions it sits within an ulp of it,
            // and which steps round across is rounding's (as the runaway's
            // past the barrier is). The first exit of each set is not.
            for level in tauguard::invariance::Level::ALL {
                let first = |r: &RunResult| steps(r).into_iter().find(|e| e.1 == level);
                assert_eq!(first(&a), first(&b), "{name}: first exit of {level:?}");
            }
        } else {
            assert_eq!(a.summary().excursions, b.summary().excursions, "{name}");
            assert_eq!(steps(&a), steps(&b), "{name}: every excursion at its step");
        }
        assert_eq!(a.result.verdict, b.result.verdict, "{name}: verdict");
    }
}
