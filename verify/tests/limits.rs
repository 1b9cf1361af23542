//! The limits of tauguard-verify against values derived by hand (in the
//! comments), for samg1, lvb-bfa, lvb-linear, a BFSAT case (ic-0.201's
//! parameters) and the counterexample; the partition against the closed
//! forms; the delay corner; the issue's delay points; the errors.
//!
//! Notation: `b4 = dbar/(1+dbar) eps`, `c = c1/(c1+1) eps`,
//! `T2 = eps/(g2 (1+dbar)^2)`; `phi_T(x) = x + T rate_max(kappa(x))`.

mod util;

use tauguard_verify::{
    delay_limit, period_limit, period_limit_at, tau_star_check, verify_box, AtLimit, Initial,
    Limit, Method, Problem, Resolution, Set, Sufficiency, TimingBox, Verdict, Witness,
};
use util::*;

/// `v` is within `rel` of `want` and inside the limit's bracket.
fn near(l: &Limit, want: f64, rel: f64) {
    assert!(
        (l.value - want).abs() <= rel * want,
        "{}: {:e} vs hand {want:e}",
        l.set,
        l.value
    );
    assert!(
        l.lower <= want * (1.0 + 1e-15) && want <= l.upper * (1.0 + 1e-15),
        "{}: hand value {want:e} outside the bracket [{:e}, {:e}]",
        l.set,
        l.lower,
        l.upper
    );
    // closed forms: the enclosure is a few ulps
    if matches!(l.method, Method::ClosedForm { .. }) {
        assert!(l.relative_gap() < 1e-14, "{l:?}");
    }
}

#[test]
fn samg1_by_hand() {
    let p = samg1();
    // Div 4. On [0, b4): rate_max(kappa(x)) = g2 (dbar - x/(eps-x))
    // = g2 (1+dbar)(b4 - x)/(eps - x), so (b4 - x)/rate_max = (eps - x)/(g2
    // (1+dbar)), decreasing to (eps - b4)/(g2 (1+dbar)) = eps/(g2 (1+dbar)^2)
    // as x -> b4 (not attained: T2 itself keeps Div 4). On (-b4, 0] phi is
    // convex; its ends give eps/(g2 (1+dbar)) > T2.
    // T2 = 0.01/(1.5 * 5.4^2) = 0.01/43.74 = 2.2862368541e-4 (1.652 tau*).
    let l = period_limit(&p, Set::FinalSet).unwrap();
    near(&l, 0.01 / 43.74, 1e-13);
    assert!((l.value - 2.2862368541e-4).abs() < 1e-13);
    assert_eq!(l.at_limit, AtLimit::Kept);
    // Div 3 u Div 4. Three candidates: x = 0, c/(g2 dbar) = 1.2626e-3; x ->
    // -c, 2c/(g2 (dbar+c1)) = (1/60)/14.1 = 1.18203e-3 (approached); and the
    // top of the concave phi on [0, b4], at x* = eps - sqrt(T g2 eps), where
    // phi(x*) = eps (1 - 2 s + s^2 (1+dbar)), s = sqrt(T g2/eps), reaches c at
    // s_c = (1 + sqrt((c1-dbar)/(c1+1)))/(1+dbar) = (1 + sqrt(0.1))/5.4 =
    // 0.2437458822, T = s_c^2 eps/g2 = 3.960803685e-4 (attained: left at it).
    let l = period_limit(&p, Set::Div34).unwrap();
    let s = (1.0 + 0.1f64.sqrt()) / 5.4;
    near(&l, s * s * 0.01 / 1.5, 1e-13);
    assert!((l.value - 3.960803685e-4).abs() < 1e-12);
    assert_eq!(l.at_limit, AtLimit::Left);
    // The barrier: an invariant [-a, a], c <= a < eps, exists iff
    // max(top_T, T g2 dbar, psi_T(a)) <= a, psi_T(a) = -a + T g2 (dbar +
    // a/(eps-a)) (the far side, convex, pushed by the overshoot's command).
    // Here the top M = eps (1 - 2 s + 5.4 s^2) exceeds c and psi's minimum
    // lies below it, so the limit solves T g2 (dbar + M/(eps - M)) = 2 M:
    // solved below by plain bisection, 7.2297e-4 = 5.22 tau*.
    let l = period_limit(&p, Set::Barrier).unwrap();
    let f = |t: f64| {
        let s = (t * 1.5 / 0.01).sqrt();
        let m = 0.01 * (1.0 - 2.0 * s + 5.4 * s * s);
        t * 1.5 * (4.4 + m / (0.01 - m)) - 2.0 * m
    };
    let (mut a, mut b) = (4e-4, 9e-4);
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if f(m) <= 0.0 {
            a = m
        } else {
            b = m
        }
    }
    near(&l, a, 1e-9);
    assert!((l.value - 7.2297e-4).abs() < 1e-8);
    assert!(l.relative_gap() < 1e-12, "{l:?}");
    assert_eq!(l.at_limit, AtLimit::Kept);
    // tau* = 0.01/72.25 is below the Div 4 limit: sufficient.
    let c = tau_star_check(&p).unwrap();
    assert_eq!(c.sufficiency, Sufficiency::Sufficient);
    assert!(!c.paper_regime && c.warning.is_none());
}

#[test]
fn lvb_bfa_by_hand() {
    let p = lvb_bfa();
    // Div 4: T2 = 0.5/(1 * 16) = 0.03125 (4.52 tau*).
    let l = period_limit(&p, Set::FinalSet).unwrap();
    near(&l, 0.03125, 1e-14);
    // Div 3 u Div 4: x -> -c binds: 2c/(g2 (dbar+c1)) = (7.5/8.5)/10.5 =
    // 0.0840336134; the concave top would need s_c = (1 + sqrt(4.5/8.5))/4
    // = 0.4319 -> 0.09327, larger. Approached, not attained: kept at it.
    let c = 7.5 / 8.5 * 0.5;
    let l = period_limit(&p, Set::Div34).unwrap();
    near(&l, 2.0 * c / 10.5, 1e-13);
    assert!((l.value - 0.0840336134).abs() < 1e-10);
    assert_eq!(l.at_limit, AtLimit::Kept);
    // The barrier: at T = 2c/(dbar+c1) the top is eps(1 - 2 s + 4 s^2) =
    // 0.426 < c (s = 0.41) and the far side's growth h(a) = T (dbar +
    // a/(eps-a)) - 2a is 0 at a = c with slope -2 + T eps/(eps-c)^2 = 10.1 >
    // 0: the barrier is kept exactly up to the same period, and lost above.
    let l = period_limit(&p, Set::Barrier).unwrap();
    near(&l, 2.0 * c / 10.5, 1e-12);
}

#[test]
fn lvb_linear_by_hand() {
    let p = lvb_linear();
    // u = sat(-17 x): fixed point q = dbar/k = 3/17, saturation s = c1/k =
    // 7.5/17 = c exactly (k = (c1+1)/eps). For |x| < b <= s: x = 0 gives
    // b/(g2 dbar); x -> -b gives 2b/(g2 (dbar + k b)) (approached: kept).
    // Div 4: b = 0.375: 0.75/(3 + 6.375) = 0.08 (11.56 tau*) vs 0.125.
    let l = period_limit(&p, Set::FinalSet).unwrap();
    near(&l, 0.08, 1e-14);
    assert_eq!(l.at_limit, AtLimit::Kept);
    // Div 3 u Div 4: b = c = s (decided exactly: k eps = 8.5 = c1 + 1):
    // 2c/(dbar + c1) = 0.0840336134, kept at it.
    let l = period_limit(&p, Set::Div34).unwrap();
    near(&l, 2.0 * (7.5 / 8.5 * 0.5) / 10.5, 1e-13);
    assert_eq!(l.at_limit, AtLimit::Kept);
    // The barrier: the saturation point -s pushed by g2 (dbar + c1) reaches
    // eps at T = (eps + s)/(dbar + c1) = (0.5 + 0.441176)/10.5 = 0.0896358543
    // (attained), before x = 0's eps/dbar = 0.1667.
    let l = period_limit(&p, Set::Barrier).unwrap();
    near(&l, (0.5 + 7.5 / 17.0) / 10.5, 1e-13);
    assert!((l.value - 0.0896358543).abs() < 1e-10);
    assert_eq!(l.at_limit, AtLimit::Left);
}

#[test]
fn bfsat_by_hand() {
    let p = bfsat();
    // Inside Div 3 u Div 4 BFSAT is BFA: the same two limits as samg1.
    near(
        &period_limit(&p, Set::FinalSet).unwrap(),
        0.01 / 43.74,
        1e-13,
    );
    let s = (1.0 + 0.1f64.sqrt()) / 5.4;
    near(
        &period_limit(&p, Set::Div34).unwrap(),
        s * s * 0.01 / 1.5,
        1e-13,
    );
    // The barrier: saturated at -c1 outside, so the reachable half-width is
    // max(top_T, T g2 dbar, -c + T g2 (dbar+c1)); the top reaches eps at s =
    // 2/(1+dbar), T = 4 T2 = 9.144947417e-4 (from x* = eps (dbar-1)/(dbar+1)
    // = 6.296e-3, in Div 4), before (eps + c)/(g2 (dbar+c1)) = 1.3002e-3.
    let l = period_limit(&p, Set::Barrier).unwrap();
    near(&l, 4.0 * 0.01 / 43.74, 1e-13);
    assert_eq!(l.at_limit, AtLimit::Left);
}

#[test]
fn the_counterexample_is_not_verified_at_its_tau() {
    let p = cex();
    // tau* = 0.01/(2*0.51 + 1)^2 = 2.450740e-3; the Div 4 limit is
    // T2 = 0.01/(2 * 1.5^2) = 2.222222e-3 = 0.9068 tau*:
    // g2 c1 + 1 = 2.02 < sqrt(2) 1.5 = 2.1213 (the paper's regime).
    let l = period_limit(&p, Set::FinalSet).unwrap();
    near(&l, 0.01 / 4.5, 1e-14);
    let c = tau_star_check(&p).unwrap();
    assert!(c.paper_regime);
    assert_eq!(c.sufficiency, Sufficiency::Insufficient);
    let w = c.warning.unwrap();
    assert!(
        w.contains("does not keep Div 4") && w.contains("Case 2") && w.contains("2.222222e-3"),
        "{w}"
    );
    // tau = 2.401e-3 = 0.98 tau*: Div 4 is not verified, with a witness.
    let tau = 2.401e-3;
    assert!((tau / c.tau_star - 0.98).abs() < 1e-3);
    let r = verify_box(
        &p,
        &TimingBox::point(tau, 0.0).unwrap(),
        Resolution::default(),
    )
    .unwrap();
    assert!(r.verdict(Set::FinalSet).is_not_verified(), "{r:?}");
    // the barrier and Div 3 u Div 4 are kept there (their limits are
    // 3.43e-3 and 2.60e-3)
    assert!(r.verdict(Set::Barrier).is_verified());
    assert!(r.verdict(Set::Div34).is_verified());
}

#[test]
fn the_partition_brackets_every_closed_form() {
    // Two independent methods: the zero-delay partition (from every x0 in
    // Div 3 u Div 4, spelled as an interval so that the closed form is not
    // used) must bracket each closed form.
    // The fourth linear case puts the law's fixed point dbar/k exactly on
    // the Div 4 boundary (k eps = 1 + dbar = 4): every x of [0, b4) then
    // gives 1/(g2 k) = 0.125, left at it, and the partition's corner strip
    // handles a rate that is exactly alpha e there.
    let neutral = Problem::new(
        tauguard_core::control::LawConfig::Linear { k: 8.0, c1: 7.5 },
        0.5,
        7.5,
        1.0,
        1.0,
        3.0,
        0.0,
    )
    .unwrap();
    let l = period_limit(&neutral, Set::FinalSet).unwrap();
    near(&l, 0.125, 1e-14);
    assert_eq!(l.at_limit, AtLimit::Left);
    for p in [samg1(), lvb_bfa(), lvb_linear(), bfsat(), neutral] {
        let c = (1.0 - 1e-12) * p.div34_bound().lo;
        let q = p.with_initial(Initial::Interval { lo: -c, hi: c }).unwrap();
        for set in Set::ALL {
            let exact = period_limit(&p, set).unwrap();
            let res = Resolution {
                cells: 2000,
                ..Default::default()
            };
            let num = period_limit_at(&q, set, res).unwrap();
            assert!(matches!(num.method, Method::Partition { .. }));
            assert!(
                num.lower <= exact.upper && exact.lower <= num.upper * (1.0 + 1e-12),
                "{:?} {set}: closed form [{:e}, {:e}] vs partition [{:e}, {:e}]",
                p.law,
                exact.lower,
                exact.upper,
                num.lower,
                num.upper
            );
            assert!(num.relative_gap() < 0.02, "{set}: {num:?}");
        }
    }
}

#[test]
fn div4_with_delay_is_the_corner_condition() {
    // Near b4 the sampled pair dynamics is e_{k+1} = a e_k - c e_{k-1}
    // (e = b4 - x, a = 1 - (T-D) alpha, c = D alpha, alpha = 1/T2); it keeps
    // e > 0 iff its roots are real and positive: (1 - (T-D)/T2)^2 >= 4 D/T2,
    // i.e. sqrt(T) + sqrt(D) <= sqrt(T2). For samg1 from x0 = 0.005 at
    // T = 1.1e-4 that is D = (0.0151203 - 0.0104881)^2 = 2.1457e-5, and the
    // partition verifies right up to it.
    let p = from(samg1(), 0.005);
    let t2: f64 = 0.01 / 43.74;
    let t: f64 = 1.1e-4;
    let d = (t2.sqrt() - t.sqrt()).powi(2);
    let l = delay_limit(
        &p,
        t,
        Set::FinalSet,
        Resolution {
            cells: 2000,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        l.lower <= d && d <= l.upper * (1.0 + 1e-12),
        "{l:?} vs {d:e}"
    );
    assert!(l.relative_gap() < 1e-4, "{l:?}");
    assert!((d - 2.1457e-5).abs() < 1e-9);
}

#[test]
fn the_issue_11_delay_points() {
    // samg1's bounds, plant step 1 us: period 90 + delay 40 = 0.94 tau*
    // leaves Div 4 (sqrt(90) + sqrt(40) = 15.81 > sqrt(228.6) = 15.12);
    // period 120 + delay 10 (the same sum) keeps it (14.12 < 15.12).
    let p = from(samg1(), 0.005);
    let res = Resolution::default();
    let r = verify_box(&p, &TimingBox::point(90e-6, 40e-6).unwrap(), res).unwrap();
    match r.verdict(Set::FinalSet) {
        Verdict::NotVerified {
            witness: Witness::Trajectory(t),
        } => {
            // the constant worst plant from the scenario's start
            assert_eq!(t.x0, 0.005);
            assert!(t.up && t.excursion > 4e-8, "{t:?}");
        }
        v => panic!("{v:?}"),
    }
    let r = verify_box(&p, &TimingBox::point(120e-6, 10e-6).unwrap(), res).unwrap();
    assert!(r.verdict(Set::FinalSet).is_verified(), "{r:?}");
    // From every x0 of Assumption 4 with u_safe = 0 no delay keeps Div 4:
    // x0 just below b4 is pushed out by g2 dbar during the first delay.
    let r = verify_box(&samg1(), &TimingBox::point(120e-6, 10e-6).unwrap(), res).unwrap();
    assert!(r.verdict(Set::FinalSet).is_not_verified(), "{r:?}");
    assert!(r.verdict(Set::Barrier).is_verified(), "{r:?}");
}

#[test]
fn a_contract_box_is_stronger_than_its_corners() {
    // samg1 barrier at T = 5e-4: constant delays keep it up to ~1.71e-4;
    // a box whose delay jitters over [0, 1.6e-4] per sample is the larger
    // adversary (the jitter chooses too) and is not verified, while the box
    // [1.5e-4, 1.6e-4] is.
    let p = samg1();
    let res = Resolution {
        cells: 2000,
        ..Default::default()
    };
    let jitter = TimingBox::new(5e-4, 5e-4, 0.0, 1.6e-4).unwrap();
    let narrow = TimingBox::new(5e-4, 5e-4, 1.5e-4, 1.6e-4).unwrap();
    let r = verify_box(&p, &narrow, res).unwrap();
    assert!(r.verdict(Set::Barrier).is_verified(), "{r:?}");
    let r = verify_box(&p, &jitter, res).unwrap();
    assert!(!r.verdict(Set::Barrier).is_verified(), "{r:?}");
}

#[test]
fn errors_name_the_field() {
    let p = samg1();
    let e = verify_box(
        &p,
        &TimingBox {
            period_min: 1e-4,
            period_max: 1e-4,
            delay_min: 0.0,
            delay_max: 2e-4,
        },
        Resolution::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("delay = 0.0002") && e.contains("queue"), "{e}");
    let e = delay_limit(&p, -1.0, Set::Barrier, Resolution::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("period = -1"), "{e}");
    let mut bad = p;
    bad.g1 = 2.0;
    let e = period_limit(&bad, Set::FinalSet).unwrap_err().to_string();
    assert!(e.contains("g1 = 2") && e.contains("g2 = 1.5"), "{e}");
    let _ = Problem::validate(&p);
}

#[test]
fn the_region_follows_the_corner_curve() {
    // The region is data for a picture: per period, D_max per set. For Div 4
    // (samg1 from x0 = 0.005) it must follow (sqrt(T2) - sqrt(T))^2, be 0
    // beyond T2, and decrease with the period.
    let p = from(samg1(), 0.005);
    let t2: f64 = 0.01 / 43.74;
    let periods = [1.5e-4, 0.6e-4, 2.5e-4];
    let r = tauguard_verify::region(
        &p,
        &periods,
        Resolution {
            cells: 1500,
            ..Default::default()
        },
    )
    .unwrap();
    let ts: Vec<f64> = r.points.iter().map(|q| q.period).collect();
    assert_eq!(ts, vec![0.6e-4, 1.5e-4, 2.5e-4]);
    for q in &r.points {
        let l = &q.delay[Set::FinalSet.index()];
        let corner = if q.period < t2 {
            (t2.sqrt() - q.period.sqrt()).powi(2).min(q.period)
        } else {
            0.0
        };
        assert!(
            l.lower <= corner * (1.0 + 1e-9) && corner <= l.upper * (1.0 + 1e-9),
            "T = {:e}: {l:?} vs {corner:e}",
            q.period
        );
        // every set's bracket is ordered
        for l in &q.delay {
            assert!(l.lower <= l.upper, "{l:?}");
        }
    }
    let d4: Vec<f64> = r.points.iter().map(|q| q.delay[0].lower).collect();
    assert!(d4[0] >= d4[1] && d4[1] >= d4[2] && d4[2] == 0.0, "{d4:?}");
}

#[test]
fn bands_refine_without_changing_the_verdicts() {
    // More bands of the previous sample only split hulls: a box verified
    // with one band is verified with four, and a witnessed one stays left.
    let p = samg1();
    let one = Resolution {
        cells: 1500,
        ..Default::default()
    };
    let four = Resolution { bands: 4, ..one };
    for d in [1.5e-4, 1.8e-4] {
        let tb = TimingBox::point(5e-4, d).unwrap();
        let a = verify_box(&p, &tb, one).unwrap();
        let b = verify_box(&p, &tb, four).unwrap();
        let (va, vb) = (a.verdict(Set::Barrier), b.verdict(Set::Barrier));
        assert!(
            !va.is_verified() || vb.is_verified(),
            "{d:e}: {va:?} vs {vb:?}"
        );
        assert_eq!(va.is_not_verified(), vb.is_not_verified(), "{d:e}");
    }
    // at 1.5e-4 verified, at 1.8e-4 (above the constant-delay limit) left
    let tb = TimingBox::point(5e-4, 1.5e-4).unwrap();
    assert!(verify_box(&p, &tb, one)
        .unwrap()
        .verdict(Set::Barrier)
        .is_verified());
    assert!(verify_box(&p, &tb, four)
        .unwrap()
        .verdict(Set::Barrier)
        .is_verified());
    let tb = TimingBox::point(5e-4, 1.8e-4).unwrap();
    assert!(verify_box(&p, &tb, four)
        .unwrap()
        .verdict(Set::Barrier)
        .is_not_verified());
}
