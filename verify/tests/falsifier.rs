//! The falsifier against verify: a fine-step Euler simulation of the
//! adversarial plant (every plant step watched, the law as the controller
//! computes it) must keep each set at 0.99x of verify's verified limit, for
//! every adversary policy from the worst starts and for verify's own
//! witness plan, and must leave it at 1.01x of the witnessed limit with
//! verify's witness plan; with zero delay for the four shipped laws and
//! with delay for each set. If they disagree the test says which is wrong.

mod util;

use tauguard_verify::adversary::{Policy, Push};
use tauguard_verify::witness::Plan;
use tauguard_verify::{
    delay_limit, period_limit, verify_box, Limit, Problem, Resolution, Set, TimingBox, Verdict,
    Witness,
};
use util::*;

fn res() -> Resolution {
    Resolution {
        cells: 2000,
        ..Default::default()
    }
}

/// Verify's witness at a timing beyond its own limit: the plan and start.
fn witness_for(p: &Problem, set: Set, period: f64, delay: f64) -> (Plan, f64) {
    let r = verify_box(p, &TimingBox::point(period, delay).unwrap(), res()).unwrap();
    match r.verdict(set) {
        Verdict::NotVerified {
            witness: Witness::Trajectory(t),
        } => (t.plan.clone(), t.x0),
        Verdict::NotVerified {
            witness: Witness::Corner { x0, push, .. },
        } => (
            Plan::Policy(if *push == Push::Up {
                Policy::Up
            } else {
                Policy::Down
            }),
            *x0,
        ),
        v => panic!(
            "verify gives no witness for {set} at period {period:e}, delay {delay:e}, beyond its own witnessed limit: {v:?}"
        ),
    }
}

/// The worst starts to try the policies from.
fn starts(p: &Problem, witness_x0: f64) -> Vec<f64> {
    match p.initial {
        tauguard_verify::Initial::Interval { lo, hi } => vec![lo, 0.5 * (lo + hi), hi],
        tauguard_verify::Initial::Assumption4 => {
            let c = 0.999_999 * p.div34_bound().lo;
            let b4 = 0.999_999 * p.final_set_bound().lo;
            vec![-c, -b4, 0.0, b4, c, witness_x0]
        }
    }
}

/// One limit: keep at 0.99x (every policy, the witness plan), leave at
/// 1.01x (the witness plan). `axis` is the period (`None`) or the delay at
/// the given period.
fn agree(name: &str, p: &Problem, l: &Limit, period: Option<f64>, steps: u64) {
    assert!(l.is_finite(), "{name} {}: {l:?}", l.set);
    let set = l.set;
    let unit = match period {
        None => l.lower / steps as f64,
        Some(t) => t / steps as f64,
    };
    let h = unit;
    // timing in plant steps
    let (keep, leave) = (
        (0.99 * l.lower / h).floor() as u64,
        (1.01 * l.upper / h).ceil() as u64,
    );
    let (m_keep, d_keep, m_leave, d_leave) = match period {
        None => (keep, 0, leave, 0),
        Some(_) => (steps, keep, steps, leave.min(steps)),
    };
    let (plan, x0) = witness_for(p, set, m_leave as f64 * h, d_leave as f64 * h);
    // Leave at 1.01x with verify's witness.
    let r = falsify(p, set, &plan, x0, m_leave, d_leave, h, 2000);
    assert!(
        r.left,
        "DISAGREEMENT {name} {set}: verify's witness ({plan:?} from x0 = {x0:e}) leaves at period {:e}, delay {:e} (1.01x its limit {:e}), but the fine-step replay keeps it (max excursion {:e}): verify's witness simulation or the falsifier is wrong",
        m_leave as f64 * h,
        d_leave as f64 * h,
        l.upper,
        r.max_excursion
    );
    // Keep at 0.99x: the witness plan and every policy from the worst starts.
    let mut plans: Vec<(Plan, f64)> = vec![(plan.clone(), x0)];
    for pol in Policy::ALL {
        for &s in &starts(p, x0) {
            plans.push((Plan::Policy(pol), s));
        }
    }
    for (pl, s) in &plans {
        let r = falsify(p, set, pl, *s, m_keep, d_keep, h, 300);
        assert!(
            !r.left,
            "VERIFY IS WRONG {name} {set}: verified up to {:e}, but the adversary {pl:?} from x0 = {s:e} leaves at period {:e}, delay {:e} (0.99x), at plant step {:?} by {:e}",
            l.lower,
            m_keep as f64 * h,
            d_keep as f64 * h,
            r.exit_step,
            r.max_excursion
        );
    }
}

#[test]
fn zero_delay_every_law_and_set() {
    for (name, p) in [
        ("samg1", samg1()),
        ("lvb-bfa", lvb_bfa()),
        ("lvb-linear", lvb_linear()),
        ("bfsat", bfsat()),
    ] {
        for set in Set::ALL {
            let l = period_limit(&p, set).unwrap();
            agree(name, &p, &l, None, 1000);
        }
    }
}

#[test]
fn the_counterexample_leaves_div4_as_the_issue_says() {
    // eps 0.01, g = 2, delta = 0.5 constant, c1 0.51, BFA, x0 0.002, tau =
    // 2.401e-3 (2401 plant steps of 1 us): the state leaves Div 4 by 7.9e-6
    // at plant step 4668.
    let p = cex();
    let r = falsify(
        &p,
        Set::FinalSet,
        &Plan::Policy(Policy::Up),
        0.002,
        2401,
        0,
        1e-6,
        20,
    );
    assert!(r.left);
    assert_eq!(r.exit_step, Some(4668));
    assert!((r.max_excursion - 7.9e-6).abs() < 0.05e-6, "{r:?}");
    // and at the verified limit's 0.99x it keeps
    let l = period_limit(&p, Set::FinalSet).unwrap();
    agree("cex", &p, &l, None, 1000);
}

#[test]
fn the_issue_11_delay_points_in_fine_steps() {
    // samg1's bounds, delta = dbar and g = g2 held, plant step 1 us, from
    // samg1's x0 = 0.005 with u_safe = 0 before the first command:
    // period 90 + delay 40 leaves Div 4 (by 5.3e-8 at most); 120 + 10 keeps.
    let p = from(samg1(), 0.005);
    let up = Plan::Policy(Policy::Up);
    let r = falsify(&p, Set::FinalSet, &up, 0.005, 90, 40, 1e-6, 3000);
    assert!(r.left, "{r:?}");
    assert!((r.max_excursion - 5.28e-8).abs() < 0.05e-8, "{r:?}");
    assert_eq!(r.exit_step, Some(1543));
    let r = falsify(&p, Set::FinalSet, &up, 0.005, 120, 10, 1e-6, 3000);
    assert!(!r.left && r.max_excursion < 0.0, "{r:?}");
}

#[test]
fn with_delay_div4_at_the_corner() {
    // samg1 from x0 = 0.005 at T = 1.1e-4: D_max = (sqrt(T2) - sqrt(T))^2.
    // The exits at 1.01x are ~1e-25 below b4: the falsifier resolves them in
    // e = b4 - x; in x they would be lost in rounding.
    let p = from(samg1(), 0.005);
    let t = 1.1e-4;
    let l = delay_limit(&p, t, Set::FinalSet, res()).unwrap();
    agree("samg1 from 0.005", &p, &l, Some(t), 4400);
}

#[test]
fn with_delay_div34() {
    let p = from(samg1(), 0.005);
    let t = 2e-4;
    let l = delay_limit(&p, t, Set::Div34, res()).unwrap();
    assert!(l.relative_gap() < 0.1, "{l:?}");
    agree("samg1 from 0.005", &p, &l, Some(t), 4000);
}

#[test]
fn with_delay_barrier() {
    // every x0 of Assumption 4, u_safe = 0 during the first delay
    for (name, p, t) in [
        ("samg1", samg1(), 5e-4),
        ("bfsat", bfsat(), 5e-4),
        ("lvb-linear", lvb_linear(), 0.08),
    ] {
        let l = delay_limit(&p, t, Set::Barrier, res()).unwrap();
        assert!(l.relative_gap() < 0.02, "{name}: {l:?}");
        agree(name, &p, &l, Some(t), 5000);
    }
}
