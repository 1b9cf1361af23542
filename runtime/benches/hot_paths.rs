//! Micro-benchmarks of tauguard's hot paths, so a regression in them shows
//! up: the control laws (one evaluation per sample), the plant step (one per
//! `h`, 138 per sample in samg1), the naive libm step it replaces, and one
//! hold interval of the whole lockstep loop.
//!
//! Run with `cargo bench -p tauguard --bench hot_paths`; each benchmark
//! reports time per iteration and a throughput in elements (law
//! evaluations or plant steps) per second. The numbers are for comparing
//! runs on one machine, not across machines.
//!
//! Parameters are the paper's samg1 case: BFA with `eps = 0.01`, `c1 = 5`,
//! switching gain `g in [1, 1.5]`, paper disturbance `dbar = 4.4`,
//! `h = 1e-6`, `tau = 1.38e-4` (138 plant steps per hold interval).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_main, Criterion, Throughput};
use tauguard::control::{bfa, bfsat, linear_sat, Law, LawConfig};
use tauguard::plant::{DisturbanceModel, GainModel, Integrator, PaperModel, SimPlant};
use tauguard::theory::sign;
use tauguard::Scenario;

/// scenarios/samg1.toml without its `core =` lines and `[*.rt]` sections
/// (validation checks that the cores exist on the machine; the realtime
/// knobs do not matter in lockstep).
const SAMG1_TOML: &str = r#"
# The paper's "Behavior of sampled BFA" case (Fig. samg1): BFA under
# sampling with tau just below tau* = eps/(g2 c1 + 1)^2 = 1.3841e-4.
name = "samg1"
description = "BFA, eps=0.01, c1=5, g in [1,1.5], dbar=4.4, tau=1.38e-4: stays in Div 4 with |u| < c1"
duration = 5.0

[controller]
law = "bfa"
eps = 0.01
c1 = 5.0
tau = 1.38e-4

[plant]
x0 = 0.005
h = 1e-6
integrator = "euler"
gain = { kind = "switching", g1 = 1.0, g2 = 1.5 }
disturbance = { kind = "paper", dbar = 4.4 }
"#;

/// Barrier half-width of samg1.
const EPS: f64 = 0.01;
/// Actuator capacity of samg1.
const C1: f64 = 5.0;
/// The paper's linear gain `(c1 + 1)/eps`.
const K_LINEAR: f64 = (C1 + 1.0) / EPS;
/// Plant step, seconds.
const H: f64 = 1e-6;
/// Initial state of samg1.
const X0: f64 = 0.005;
/// Plant steps per hold interval: `tau/h = 1.38e-4/1e-6`.
const HOLD_STEPS: u64 = 138;
/// The paper's switching gain.
const GAIN: GainModel = GainModel::Switching { g1: 1.0, g2: 1.5 };
/// The paper's disturbance.
const DIST: DisturbanceModel = DisturbanceModel::Paper { dbar: 4.4 };
/// How many inputs each law benchmark evaluates per iteration.
const N_INPUTS: usize = 64;

/// A fixed, deterministic spread of states over `[-1.2 eps, 1.2 eps]`:
/// every division of samg1, the barrier itself and beyond it, in an order a
/// branch predictor cannot learn from one step to the next.
fn law_inputs() -> [f64; N_INPUTS] {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut xs = [0.0; N_INPUTS];
    for x in &mut xs {
        // 64-bit LCG (Knuth's MMIX constants); top 53 bits as a fraction
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let unit = (state >> 11) as f64 / (1u64 << 53) as f64;
        *x = (2.0 * unit - 1.0) * 1.2 * EPS;
    }
    xs[0] = EPS;
    xs[1] = -EPS;
    xs[2] = 0.0;
    xs
}

/// The samg1 plant model with `integrator`.
fn samg1_model(integrator: Integrator) -> PaperModel {
    PaperModel {
        gain: GAIN,
        disturbance: DIST,
        integrator,
        h: H,
        x0: X0,
    }
}

/// The samg1 scenario with `integrator`, parsed and validated.
fn samg1_scenario(integrator: &str) -> Scenario {
    let text = SAMG1_TOML.replace(
        "integrator = \"euler\"",
        &format!("integrator = \"{integrator}\""),
    );
    let scn = Scenario::parse(&text, "bench").expect("bench scenario is valid");
    assert_eq!(scn.steps_per_sample, HOLD_STEPS, "tau/h of samg1");
    scn
}

/// Control laws: one evaluation per input of a fixed array. Every input,
/// parameter and result goes through `black_box`, so each evaluation is a
/// separate scalar call (no constant folding, no hoisting of `c1/(c1+1) eps`,
/// no vectorizing across inputs), as the controller makes once per period.
fn control_laws(c: &mut Criterion) {
    let xs = law_inputs();
    let mut group = c.benchmark_group("control_law");
    group.throughput(Throughput::Elements(N_INPUTS as u64));

    group.bench_function("bfa", |b| {
        b.iter(|| {
            for &x in &xs {
                black_box(bfa(black_box(x), black_box(EPS)));
            }
        })
    });
    group.bench_function("bfsat", |b| {
        b.iter(|| {
            for &x in &xs {
                black_box(bfsat(black_box(x), black_box(EPS), black_box(C1)));
            }
        })
    });
    group.bench_function("linear_sat", |b| {
        b.iter(|| {
            for &x in &xs {
                black_box(linear_sat(black_box(x), black_box(K_LINEAR), black_box(C1)));
            }
        })
    });

    // `Law::step`: the dispatch the controller runs, with the law opaque to
    // the optimizer at every call so the `match` is not hoisted.
    let laws = [
        ("law_step/bfa", LawConfig::Bfa { eps: EPS }),
        ("law_step/bfsat", LawConfig::Bfsat { eps: EPS, c1: C1 }),
        (
            "law_step/linear",
            LawConfig::Linear {
                k: K_LINEAR,
                c1: C1,
            },
        ),
    ];
    for (name, config) in laws {
        let mut law = Law(config);
        group.bench_function(name, |b| {
            b.iter(|| {
                for &x in &xs {
                    black_box(black_box(&mut law).eval(black_box(x)));
                }
            })
        });
    }
    group.finish();
}

/// One hold interval (138 plant steps) of the samg1 plant, per iteration:
/// the fast path (`begin_hold` + `SimPlant::step`, and `prepare_hold` +
/// `step_on` as the lockstep plant runs it) against the naive libm
/// evaluation of `g(t)` and `delta(t)` at every step. The command is BFA of
/// the sample, so the state stays in samg1's final set however long the
/// benchmark runs. The state is not passed through `black_box` at every step
/// (that would force the integrator's state to memory and time the store):
/// each interval starts from the state the previous one left, so no step
/// can be optimised away. `lockstep_interval` times the watched loop.
fn plant_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("plant_step");
    group.throughput(Throughput::Elements(HOLD_STEPS));

    for (name, integrator) in [("euler", Integrator::Euler), ("rk4", Integrator::Rk4)] {
        let mut plant = black_box(SimPlant::new(samg1_model(integrator)));
        group.bench_function(format!("step/{name}"), |b| {
            b.iter(|| {
                let x_k = plant.x();
                let u = bfa(x_k, EPS);
                plant.begin_hold(x_k);
                for _ in 0..HOLD_STEPS {
                    plant.step(u);
                }
                plant.x()
            })
        });

        let mut plant = black_box(SimPlant::new(samg1_model(integrator)));
        let mut grid = Vec::with_capacity(2 * HOLD_STEPS as usize + 1);
        group.bench_function(format!("prepare_hold+step_on/{name}"), |b| {
            b.iter(|| {
                let x_k = plant.x();
                let u = bfa(x_k, EPS);
                grid.clear();
                plant.prepare_hold(x_k, HOLD_STEPS, |p| grid.push(p));
                for j in 0..HOLD_STEPS as usize {
                    plant.step_on(u, &grid, j);
                }
                plant.x()
            })
        });
    }

    // The baseline: `GainModel::eval` + `DisturbanceModel::eval` (libm trig)
    // at every point the integrator needs, time `n h` from the step counter.
    let (gain, dist) = black_box((GAIN, DIST));
    let (mut x, mut n) = (X0, 0u64);
    group.bench_function("naive_libm/euler", |b| {
        b.iter(|| {
            let u = bfa(x, EPS);
            let s = sign(x);
            for _ in 0..HOLD_STEPS {
                let t = n as f64 * H;
                let (g, d) = (gain.eval(t), dist.eval(t, s));
                x += H * (g * (d + u));
                n += 1;
            }
            x
        })
    });
    let (mut x, mut n) = (X0, 0u64);
    group.bench_function("naive_libm/rk4", |b| {
        b.iter(|| {
            let u = bfa(x, EPS);
            let s = sign(x);
            for _ in 0..HOLD_STEPS {
                let t = n as f64 * H;
                let (tm, t1) = (t + 0.5 * H, (n + 1) as f64 * H);
                let k1 = gain.eval(t) * (dist.eval(t, s) + u);
                let k2 = gain.eval(tm) * (dist.eval(tm, s) + u);
                let k4 = gain.eval(t1) * (dist.eval(t1, s) + u);
                x += H / 6.0 * (k1 + 4.0 * k2 + k4);
                n += 1;
            }
            x
        })
    });
    group.finish();
}

/// The whole in-process loop (the one plant loop with the law called
/// directly: forcing chunks, 138-step holds, invariance watch, timing
/// monitor, trajectory decimation, records in memory) over 0.5 s of samg1.
/// Throughput counts plant steps.
fn lockstep_interval(c: &mut Criterion) {
    let mut group = c.benchmark_group("engine_run");
    for integrator in ["euler", "rk4"] {
        let mut scn = samg1_scenario(integrator);
        scn.total_steps = 500_000;
        scn.samples = scn.total_steps.div_ceil(scn.steps_per_sample);
        group.throughput(Throughput::Elements(scn.total_steps));
        group.bench_function(integrator, |b| {
            b.iter(|| {
                black_box(
                    tauguard::engine::run_in_process(&scn, |_| {})
                        .summary()
                        .max_abs_x,
                )
            })
        });
    }
    group.finish();
}

/// Short runs: the whole bench takes about a minute on two cores.
fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
}

/// The group `criterion_main!` runs (in a module: `criterion_group!`
/// defines a `pub fn` it gives no doc comment).
#[allow(missing_docs)]
mod group {
    criterion::criterion_group! {
        name = benches;
        config = super::config();
        targets = super::control_laws, super::plant_step, super::lockstep_interval
    }
}
criterion_main!(group::benches);
