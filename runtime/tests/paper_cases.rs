//! The paper's claims, checked through the in-process engine on the shipped
//! scenario files (every plant step is watched, not only the samples).

use std::path::PathBuf;

use tauguard::engine::{run_in_process, RunResult};
use tauguard::Scenario;

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn run(name: &str) -> (Scenario, RunResult) {
    let s = scenario(name);
    let r = run_in_process(&s, |_| {});
    (s, r)
}

#[test]
fn samg1_stays_in_div4_at_every_step_with_u_below_c1() {
    let (s, r) = run("samg1");
    let m = &r.summary();
    assert_eq!(m.plant_steps, 5_000_000);
    assert_eq!(m.samples, s.samples);
    let fsb = m.final_set_bound.unwrap();
    assert!(
        m.max_abs_x < fsb,
        "max|x| {} vs Div 4 bound {fsb}",
        m.max_abs_x
    );
    assert_eq!(m.excursions.final_set, Some(0));
    assert!(!m.left_final_set_after_entry && !m.left_div34_after_entry);
    assert!(m.left_barrier.is_none());
    assert!(m.max_abs_u < 5.0, "max|u| {}", m.max_abs_u);
    assert_eq!(m.samples_per_division, Some([0, 0, 0, s.samples]));
    // the loop did something: the disturbance pushed x well away from x0
    assert!(m.max_abs_x > 0.008 && m.mean_abs_u > 1.0);
}

#[test]
fn lvb_both_laws_keep_div4_and_bfa_uses_less() {
    let (_, bfa) = run("lvb-bfa");
    let (_, lin) = run("lvb-linear");
    for m in [&bfa.summary(), &lin.summary()] {
        assert!(
            m.max_abs_x < m.final_set_bound.unwrap(),
            "{}: {}",
            m.law,
            m.max_abs_x
        );
        assert_eq!(m.excursions.final_set, Some(0));
        assert!(m.max_abs_u < 7.5);
    }
    // The gains the laws used, read off the samples (u_k = -gain x_k), not
    // the configuration: BFA's adaptive 1/(eps - |x_k|) at its largest, and
    // the linear law's 17 wherever it did not saturate.
    let g = bfa.summary().max_gain.unwrap();
    let used = bfa
        .samples()
        .iter()
        .filter(|r| r.x != 0.0)
        .map(|r| -r.u / r.x)
        .fold(0.0, f64::max);
    assert!(
        (used - g).abs() <= 1e-9 * g,
        "BFA's largest gain on the samples {used} vs summary {g}"
    );
    assert!(g < 17.0 / 2.0, "BFA gain {g} must stay below half of 17");
    let unsaturated: Vec<f64> = lin
        .samples()
        .iter()
        .filter(|r| r.x != 0.0 && r.u.abs() < 5.0)
        .map(|r| -r.u / r.x)
        .collect();
    assert!(
        unsaturated.len() * 2 > lin.samples().len(),
        "linear mostly unsaturated"
    );
    assert!(
        unsaturated.iter().all(|k| (k - 17.0).abs() <= 1e-12 * 17.0),
        "the linear law's gain on the samples is 17"
    );
    assert_eq!(lin.summary().max_gain, Some(17.0));
    assert!(
        bfa.summary().mean_abs_u < lin.summary().mean_abs_u,
        "mean|u| bfa {} vs linear {}",
        bfa.summary().mean_abs_u,
        lin.summary().mean_abs_u
    );
    // the linear law is the more precise one (the paper's trade-off)
    assert!(lin.summary().max_abs_x < bfa.summary().max_abs_x);
}

#[test]
fn ic_both_initial_states_enter_div34_in_finite_time_and_stay() {
    for name in ["ic-0.201", "ic-201"] {
        let (s, r) = run(name);
        let m = &r.summary();
        let e = m
            .first_entry_div34
            .unwrap_or_else(|| panic!("{name} never entered"));
        assert!(e.k > 0, "{name} starts outside");
        assert!(!m.left_div34_after_entry, "{name} left Div 3 u Div 4");
        assert_eq!(m.excursions.div34, Some(0));
        // after entry every sample is in Div 3 or Div 4
        for rec in &r.samples()[e.k as usize..] {
            assert!(
                rec.x.abs() < m.div34_bound.unwrap(),
                "{name} k={} x={}",
                rec.k,
                rec.x
            );
        }
        // and entry leaves a good part of the run to show it stays
        assert!(
            e.t < 0.75 * s.duration,
            "{name}: entry at {} of {}",
            e.t,
            s.duration
        );
        assert!(m.max_abs_u <= 5.0);
    }
}

#[test]
fn pert_reaches_the_barrier_by_t_tau() {
    let (s, r) = run("pert");
    let m = &r.summary();
    let left = m.left_barrier.expect("pert must leave the barrier");
    assert!(
        left.t <= s.tau + 1e-12,
        "left at {} > tau {}",
        left.t,
        s.tau
    );
    // sample 1 (at t = tau) sits on the barrier: x_1 = x0 + tau (varpi - 1)
    let x1 = r.samples()[1].x;
    assert!((x1 - 0.01).abs() < 1e-12, "x_1 = {x1}");
    assert!(m.max_abs_x >= s.eps);
    assert!(r.samples().iter().all(|r| r.u.is_finite()));
}

/// README: `sign(0) = 0`: the switching gain is `(g1+g2)/2` where `sin(3 pi
/// t)` evaluates to exactly 0, and elsewhere follows the sign of the value
/// the plant's `sin` gives. The exact zeros on a grid of h = 1 ms are t = 0,
/// 1, 2 s. On that grid,
/// with a constant disturbance and a negligible control, each
/// step's gain is read off `x_{k+1} - x_k = h g(t_k) (1 + u_k)`.
#[test]
fn the_switching_gain_follows_the_sign_of_sin_as_evaluated() {
    let text = r#"
name = "gain-zeros"
duration = 2.5
[controller]
law = "linear"
eps = 0.01
c1 = 5.0
k = 1e-9
tau = 1e-3
[plant]
x0 = 0.0
h = 1e-3
gain = { kind = "switching", g1 = 1.0, g2 = 1.5 }
disturbance = { kind = "constant", value = 1.0 }
"#;
    let s = Scenario::parse(text, "gain-zeros").unwrap();
    let r = run_in_process(&s, |_| {});
    let gain = |k: usize| {
        let samples = r.samples();
        let (a, b) = (&samples[k], &samples[k + 1]);
        (b.x - a.x) / (1e-3 * (1.0 + a.u))
    };
    // t = 0: sin(0) is exactly 0 and sign(0) = 0 gives the mean.
    assert!((gain(0) - 1.25).abs() < 1e-9, "g(0) = {}", gain(0));
    assert!((gain(1) - 1.5).abs() < 1e-9);
    // t = 1 s and 2 s: the exact zeros of sin(3 pi t), where the plant's
    // sin evaluates to about 3.7e-16 (as libm's does, which the naive
    // reference uses too): g takes the sign of that value, g2 just before
    // the half period that starts there and g1 inside it (README, "sign(0)
    // = 0": the mean only where the value is exactly 0).
    let reference = |t: f64| {
        let v = tauguard::plant::GainModel::Switching { g1: 1.0, g2: 1.5 }.eval(t);
        assert!(
            v == 1.0 || v == 1.5,
            "libm's sin(3 pi t) is not 0 at t = {t}"
        );
        v
    };
    for k in [1000usize, 2000] {
        let t = k as f64 * 1e-3;
        assert!(
            (gain(k) - reference(t)).abs() < 1e-9,
            "g at t = {t} s is {}, libm says {}",
            gain(k),
            reference(t)
        );
        assert!((gain(k + 1) - if k == 2000 { 1.5 } else { 1.0 }).abs() < 1e-9);
    }
}
