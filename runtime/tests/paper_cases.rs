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
            m.law as u8,
            m.max_abs_x
        );
        assert_eq!(m.excursions.final_set, Some(0));
        assert!(m.max_abs_u < 7.5);
    }
    let g = bfa.summary().max_gain.unwrap();
    assert!(g < 17.0 / 2.0, "BFA gain {g} must stay below half of 17");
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
