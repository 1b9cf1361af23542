//! The falsifier in the loop: tauguard-verify's adversary as a plant device
//! (`AdversarialPlant`), driven by the one plant loop (`PlantLoop`, the
//! periodic schedule, the scenario's law computed in process, deadline
//! actuation so the delay is exact), watched at every plant step by the
//! loop's own invariance watch. At 0.99x of each finite verified limit no
//! adversary leaves the set; at 1.01x verify's witness does, with and
//! without delay, for samg1, lvb-bfa, lvb-linear and BFSAT. When they
//! disagree the test says which is wrong.

use tauguard::control::Law;
use tauguard::invariance::Level;
use tauguard::plant_loop::sampled::{run_periodic, InProcess};
use tauguard::plant_loop::PlantLoop;
use tauguard::premise::Premise;
use tauguard::records::MemoryRecords;
use tauguard::report::{Against, RunMode, Verdict, VerdictKind};
use tauguard::rows::Component;
use tauguard::stop::StopFlag;
use tauguard::Scenario;
use tauguard_verify::adversary::{Policy, Push};
use tauguard_verify::witness::Plan;
use tauguard_verify::{
    delay_limit, period_limit, verify_box, AdversarialPlant, Initial, Law as LawConfig, Limit,
    LoopTiming, Problem, Resolution, Set, TimingBox, Verdict as SetVerdict, Witness,
};

use crate::util::process_lock;

/// One of the four parameter sets, with its scenario's own start.
struct Case {
    name: &'static str,
    p: Problem,
    x0: f64,
}

fn cases() -> [Case; 4] {
    let p = |law, eps, c1, g1, g2, dbar| Problem::new(law, eps, c1, g1, g2, dbar, 0.0).unwrap();
    [
        Case {
            name: "samg1",
            p: p(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4),
            x0: 0.005,
        },
        Case {
            name: "lvb-bfa",
            p: p(LawConfig::Bfa { eps: 0.5 }, 0.5, 7.5, 1.0, 1.0, 3.0),
            x0: 0.25,
        },
        Case {
            name: "lvb-linear",
            p: p(
                LawConfig::Linear { k: 17.0, c1: 7.5 },
                0.5,
                7.5,
                1.0,
                1.0,
                3.0,
            ),
            x0: 0.25,
        },
        // ic-0.201's law and bounds, started inside Div 3 u Div 4 (its own
        // x0 = 0.201 is outside the barrier, where no set is watched yet).
        Case {
            name: "bfsat",
            p: p(
                LawConfig::Bfsat { eps: 0.01, c1: 5.0 },
                0.01,
                5.0,
                1.0,
                1.5,
                4.4,
            ),
            x0: 0.005,
        },
    ]
}

fn res() -> Resolution {
    Resolution {
        cells: 2000,
        ..Default::default()
    }
}

/// The scenario the loop runs: `p`'s law and bounds, from `x0`, plant step
/// `h`, period `m` steps, deadline actuation `d` steps after each sample
/// (on arrival, i.e. at the sample, when `d = 0`), for `periods` periods.
fn scenario(p: &Problem, x0: f64, h: f64, m: u64, d: u64, periods: u64) -> Scenario {
    let law = match p.law {
        LawConfig::Bfa { .. } => "law = \"bfa\"".to_string(),
        LawConfig::Bfsat { .. } => "law = \"bfsat\"".to_string(),
        LawConfig::Linear { k, .. } => format!("law = \"linear\"\nk = {k:?}"),
    };
    let gain = if p.g1 == p.g2 {
        format!("{{ kind = \"constant\", g = {:?} }}", p.g1)
    } else {
        format!(
            "{{ kind = \"switching\", g1 = {:?}, g2 = {:?} }}",
            p.g1, p.g2
        )
    };
    let actuation = if d > 0 {
        format!(
            "actuation = {{ at = \"deadline\", offset = {:?} }}",
            d as f64 * h
        )
    } else {
        String::new()
    };
    let text = format!(
        "name = \"falsify\"\nduration = {:?}\n[output]\ntrajectory_points = {periods}\n[controller]\n{law}\neps = {:?}\nc1 = {:?}\ntau = {:?}\n[plant]\nx0 = {x0:?}\nh = {h:?}\ngain = {gain}\ndisturbance = {{ kind = \"paper\", dbar = {:?} }}\n{actuation}\n",
        (periods * m) as f64 * h,
        p.eps,
        p.c1,
        m as f64 * h,
        p.dbar,
    );
    let scn = Scenario::parse(&text, "falsify").unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(
        (
            scn.steps_per_sample,
            scn.total_steps,
            scn.actuation.offset_steps()
        ),
        (m, periods * m, d)
    );
    scn
}

/// What the loop saw of one run.
#[derive(Debug)]
struct Run {
    /// The first plant step outside each set after entry ([`Set::ALL`]
    /// order), from the loop's excursions.
    exit: [Option<u64>; 3],
    /// Largest `|x| - bound` over the plant steps after each set's entry
    /// (its first sample strictly inside), from the loop's trajectory
    /// envelope (one point per period).
    excess: [f64; 3],
    /// The loop's verdict (judged against the verified region when asked).
    verdict: Verdict,
}

impl Run {
    fn left(&self, set: Set) -> bool {
        self.exit[set.index()].is_some()
    }
}

fn level(set: Set) -> Level {
    match set {
        Set::FinalSet => Level::FinalSet,
        Set::Div34 => Level::Div34,
        Set::Barrier => Level::Barrier,
    }
}

/// The bound of `set` as the loop's watch holds it (f64).
fn watch_bound(p: &Problem, set: Set) -> f64 {
    let d = tauguard::theory::Divisions::new(p.eps, p.c1, p.dbar);
    match set {
        Set::FinalSet => d.final_set_bound,
        Set::Div34 => d.div34_bound,
        Set::Barrier => p.eps,
    }
}

/// Run the adversary `plan` from `x0` through the one plant loop: period
/// `m` steps of `h`, delay `d` steps, `periods` periods. The device checks
/// that the loop sampled at `k m` and wrote each command at `k m + d` with
/// its own sample; `judged`: the verdict uses the verified region.
#[allow(clippy::too_many_arguments)]
fn in_loop(
    p: &Problem,
    plan: &Plan,
    x0: f64,
    h: f64,
    m: u64,
    d: u64,
    periods: u64,
    judged: bool,
) -> Run {
    let scn = scenario(p, x0, h, m, d, periods);
    let t = LoopTiming {
        h,
        period_steps: m,
        delay_steps: d,
    };
    let dev = AdversarialPlant::new(*p, plan.clone(), x0, t);
    let mut lp = PlantLoop::new(&scn, dev, MemoryRecords::default()).expect("the loop starts");
    let mut src = InProcess::new(Law(scn.law), scn.plant.h, scn.safe_command);
    let end = run_periodic(&mut lp, &mut src, &StopFlag::never(), |_| {});
    assert!(matches!(end, tauguard::outcome::End::Completed), "{end:?}");
    let seen = lp.dev.seen();
    assert_eq!(seen.samples, periods, "{seen:?}");
    assert_eq!(seen.writes, periods, "every command written: {seen:?}");
    assert_eq!(
        (
            seen.off_schedule_writes,
            seen.foreign_samples,
            seen.misannounced
        ),
        (0, 0, 0),
        "the loop's timing is the one the adversary was built for: {seen:?}"
    );
    assert_eq!(seen.safe_holds, 1, "{seen:?}");
    let premise = if judged {
        Premise::of(&scn)
    } else {
        Premise::theorem_only()
    };
    let r = lp.finish(RunMode::Sim, 0.0, &premise);
    assert_eq!(r.summary.max_abs_x, seen.max_abs_x);
    let s = &r.summary;
    let entry = [
        s.first_entry_final_set.map(|e| e.k),
        s.first_entry_div34.map(|e| e.k),
        (x0.abs() < p.eps).then_some(0),
    ];
    let traj = &r.rec.trajectory;
    assert_eq!(traj.len() as u64, periods + 1, "one point per period");
    let mut exit = [None; 3];
    let mut excess = [f64::NEG_INFINITY; 3];
    for set in Set::ALL {
        let i = set.index();
        exit[i] = r
            .excursions
            .iter()
            .filter(|e| e.level == level(set))
            .map(|e| e.step)
            .min();
        if let Some(k) = entry[i] {
            // point j covers the steps ((j-1) m, j m]: after sample k from j = k + 1
            for pt in &traj[k as usize + 1..] {
                let a = pt.x_max.abs().max(pt.x_min.abs());
                excess[i] = excess[i].max(a - watch_bound(p, set));
            }
        }
    }
    Run {
        exit,
        excess,
        verdict: r.verdict,
    }
}

/// Verify's witness at a timing beyond its limit.
struct Found {
    plan: Plan,
    x0: f64,
    /// The certified excursion (a trajectory witness).
    excursion: Option<f64>,
    /// The interval in which it leaves (a trajectory witness).
    sample: Option<u64>,
    /// When, after that interval's sample.
    exit_after: Option<f64>,
}

fn witness_for(p: &Problem, set: Set, period: f64, delay: f64) -> Found {
    let r = verify_box(p, &TimingBox::point(period, delay).unwrap(), res()).unwrap();
    match r.verdict(set) {
        SetVerdict::NotVerified {
            witness: Witness::Trajectory(t),
        } => Found {
            plan: t.plan.clone(),
            x0: t.x0,
            excursion: Some(t.excursion),
            sample: Some(t.sample),
            exit_after: Some(t.exit_after),
        },
        SetVerdict::NotVerified {
            witness: Witness::Corner { x0, push, .. },
        } => Found {
            plan: Plan::Policy(if *push == Push::Up {
                Policy::Up
            } else {
                Policy::Down
            }),
            x0: *x0,
            excursion: None,
            sample: None,
            exit_after: None,
        },
        v => panic!(
            "verify gives no witness for {set} at period {period:e}, delay {delay:e}, beyond its own witnessed limit: {v:?}"
        ),
    }
}

/// The starts the adversary's policies are tried from: the extremes of
/// Assumption 4 and the witness's, or the problem's own start.
fn starts(p: &Problem, witness_x0: f64) -> Vec<f64> {
    match p.initial {
        Initial::Interval { lo, hi } => {
            let mut v = vec![lo];
            if hi != lo {
                v.push(hi);
            }
            v
        }
        Initial::Assumption4 => {
            let c = 0.999_999 * p.div34_bound().lo;
            let b4 = 0.999_999 * p.final_set_bound().lo;
            vec![-c, -b4, 0.0, b4, c, witness_x0]
        }
    }
}

/// Whether the boundary of `set` is a fixed point of the worst plant: BFA's
/// command (BFSAT's too, BFA inside Div 3 u Div 4) cancels the worst
/// disturbance at `|x| = b4`, so the worst plant converges on it and an
/// exit can be smaller than the rounding of `x`.
fn fixed_point(p: &Problem, set: Set) -> bool {
    set == Set::FinalSet
        && matches!(p.law, LawConfig::Bfa { .. } | LawConfig::Bfsat { .. })
        && p.dbar > 0.0
}

/// The constant worst plant of verify's corner theorem (`delta = dbar`,
/// `g = g2`, towards `+b4` from `0 <= x0 < b4`, `u_safe` before the first
/// command) in `e = b4 - x`, where BFA's rate has no cancellation:
/// `dbar + kappa(x) = (1+dbar) e/(eps/(1+dbar) + e)`. The first interval
/// `k` whose end lies beyond `b4`, and the largest `x - b4` it leads to
/// (at `t_(k+1) + D`: the delay keeps `u_k`, computed inside, pushing out).
fn corner_exit(p: &Problem, x0: f64, period: f64, delay: f64, periods: u64) -> Option<(u64, f64)> {
    assert!(fixed_point(p, Set::FinalSet) && x0 >= 0.0);
    let (eps, g2, dbar) = (p.eps, p.g2, p.dbar);
    let rate = |e: f64| g2 * (1.0 + dbar) * e / (eps / (1.0 + dbar) + e);
    let mut e = dbar / (1.0 + dbar) * eps - x0;
    let mut r_prev = g2 * (dbar + p.u_safe);
    for k in 0..periods {
        let r = rate(e);
        let next = e - delay * r_prev - (period - delay) * r;
        if next < 0.0 {
            return Some((k, delay * r - next));
        }
        (e, r_prev) = (next, r);
    }
    None
}

/// An ulp of the bound, the watch's resolution.
fn ulp(b: f64) -> f64 {
    f64::from_bits(b.to_bits() + 1) - b
}

/// What one limit's cross-check counted.
#[derive(Debug, Default)]
struct Tally {
    /// Loop runs at 0.99x.
    keeps: usize,
    /// Of them, runs that converged onto a fixed-point boundary and met it
    /// in f64 (`|x| = b4` to within an ulp, which the watch counts as
    /// outside): below what the loop resolves.
    keeps_at_the_boundary: usize,
    /// The factor at which the loop saw the exit (1.01 unless the exit at
    /// 1.01x is below an ulp).
    left_at: f64,
}

/// One limit through the loop: keep at 0.99x (verify's witness plan and
/// every adversary policy from the worst starts), leave at 1.01x (verify's
/// witness). `period`: the limit is the largest delay at that period
/// (`None`: the largest period with zero delay); `steps`: the limit's
/// timing in plant steps (its resolution).
fn agree(name: &str, p: &Problem, l: &Limit, period: Option<f64>, steps: u64) -> Tally {
    let set = l.set;
    assert!(l.is_finite() && l.lower > 0.0, "{name} {set}: {l:?}");
    let h = match period {
        None => l.lower / steps as f64,
        Some(t) => t / steps as f64,
    };
    // (period, delay) in plant steps at `f` times the limit
    let at = |f: f64, end: f64| {
        let n = if f < 1.0 {
            (f * end / h).floor() as u64
        } else {
            (f * end / h).ceil() as u64
        };
        match period {
            None => (n, 0),
            Some(_) => (steps, n.min(steps)),
        }
    };
    let b = watch_bound(p, set);
    let mut tally = Tally::default();

    // Leave at 1.01x with verify's witness.
    let (m, d) = at(1.01, l.upper);
    let w = witness_for(p, set, m as f64 * h, d as f64 * h);
    let periods = w.sample.map_or(400, |k| k + 3);
    let r = in_loop(p, &w.plan, w.x0, h, m, d, periods, false);
    let timing = |m: u64, d: u64| format!("period {:e}, delay {:e}", m as f64 * h, d as f64 * h);
    // verify's corner theorem: the constant worst plant leaves, by how much
    // it does not say; the recurrence in e does
    let corner = (fixed_point(p, set) && w.excursion.is_none())
        .then(|| corner_exit(p, w.x0, m as f64 * h, d as f64 * h, 10_000));
    match corner {
        // The exit verify certifies is below an ulp of b4: the loop can
        // only meet the boundary (and the watch may count |x| = b4 as an
        // exit, or not); say so, then find the factor it resolves.
        Some(Some((_, exc))) if exc < ulp(b) => {
            let ex = r.excess[set.index()];
            assert!(
                ex.abs() <= 2.0 * ulp(b),
                "{name} {set}: verify's constant worst plant leaves at {} by {exc:e} (< an ulp of b4, {:e}); the loop should meet the boundary to f64 resolution, but |x| - b4 = {ex:e}",
                timing(m, d),
                ulp(b)
            );
            tally.left_at = resolve_corner(name, p, l, w.x0, h, steps, period);
        }
        _ => {
            assert!(
                r.left(set),
                "DISAGREEMENT {name} {set}: verify's witness ({:?} from x0 = {:e}) leaves at {} (1.01x its limit {:e}), but the loop keeps it (|x| - bound <= {:e}): verify certifies the exit in interval arithmetic, so the loop is wrong (the device does not realise the plan, or the watch misses the exit)",
                w.plan,
                w.x0,
                timing(m, d),
                l.upper,
                r.excess[set.index()]
            );
            // and at the plant step verify's witness crosses (its crossing
            // time is interpolated: within a step)
            if let (Some(k), Some(after)) = (w.sample, w.exit_after) {
                let want = k * m + (after / h).ceil() as u64;
                let got = r.exit[set.index()].unwrap();
                assert!(
                    got.abs_diff(want) <= 1,
                    "DISAGREEMENT {name} {set}: verify's witness crosses in interval {k}, {after:e} s after its sample (plant step {want}), the loop at step {got}"
                );
            }
            if let Some(c) = w.excursion {
                assert!(
                    r.excess[set.index()] >= 0.999 * c - 4.0 * ulp(b),
                    "{name} {set}: verify certifies an excursion of {c:e} at {}, the loop saw {:e}",
                    timing(m, d),
                    r.excess[set.index()]
                );
            }
            tally.left_at = 1.01;
        }
    }

    // Keep at 0.99x: the witness plan and every policy from the worst starts.
    let (m, d) = at(0.99, l.lower);
    let mut plans: Vec<(Plan, f64)> = vec![(w.plan.clone(), w.x0)];
    for pol in Policy::ALL {
        for &s in &starts(p, w.x0) {
            plans.push((Plan::Policy(pol), s));
        }
    }
    for (pl, s) in &plans {
        let r = in_loop(p, pl, *s, h, m, d, 300, false);
        tally.keeps += 1;
        if !r.left(set) {
            continue;
        }
        let ex = r.excess[set.index()];
        if fixed_point(p, set) && ex <= ulp(b) {
            // converged onto b4 and rounded onto it: not resolved in f64
            tally.keeps_at_the_boundary += 1;
            continue;
        }
        panic!(
            "VERIFY IS WRONG {name} {set}: verified up to {:e}, but the adversary {pl:?} from x0 = {s:e} leaves in the loop at {} (0.99x), at plant step {:?} by {ex:e}",
            l.lower,
            timing(m, d),
            r.exit[set.index()]
        );
    }
    eprintln!(
        "{name} {set}: limit [{:e}, {:e}] {}; kept at 0.99x by {} runs ({} met the fixed-point boundary in f64), left at {}x",
        l.lower,
        l.upper,
        period.map_or("(period, zero delay)".into(), |t| format!("(delay at period {t:e})")),
        tally.keeps,
        tally.keeps_at_the_boundary,
        tally.left_at
    );
    tally
}

/// At a fixed-point Div 4 boundary whose exit at 1.01x is below an ulp:
/// the smallest factor of a grid at which the corner plant's exit is at
/// least 64 ulps of b4 (so that neither the rounding of `x` nor the f64
/// law's, about 0.1 ulp per interval, can hide it), where the loop must
/// leave by what the recurrence predicts. Returns that factor.
#[allow(clippy::too_many_arguments)]
fn resolve_corner(
    name: &str,
    p: &Problem,
    l: &Limit,
    x0: f64,
    h: f64,
    steps: u64,
    period: Option<f64>,
) -> f64 {
    let b = watch_bound(p, Set::FinalSet);
    for f in [1.01, 1.02, 1.03, 1.05, 1.1] {
        let n = (f * l.upper / h).ceil() as u64;
        let (m, d) = match period {
            None => (n, 0),
            Some(_) => (steps, n.min(steps)),
        };
        let (k, exc) = corner_exit(p, x0, m as f64 * h, d as f64 * h, 10_000)
            .unwrap_or_else(|| panic!("{name}: the corner plant does not leave at {f}x"));
        eprintln!(
            "{name} Div 4 at {f}x ({m} + {d} steps): the corner plant leaves in interval {k} by {exc:e} = {:.3e} ulps of b4",
            exc / ulp(b)
        );
        if exc < 64.0 * ulp(b) {
            continue;
        }
        let r = in_loop(p, &Plan::Policy(Policy::Up), x0, h, m, d, k + 3, false);
        let ex = r.excess[0];
        assert!(
            r.left(Set::FinalSet) && (ex - exc).abs() <= 1e-3 * exc + 4.0 * ulp(b),
            "DISAGREEMENT {name} Div 4 at {f}x: the corner plant leaves by {exc:e} ({:.0} ulps), the loop saw |x| - b4 = {ex:e} (left: {})",
            exc / ulp(b),
            r.left(Set::FinalSet)
        );
        return f;
    }
    panic!("{name}: no factor up to 1.1x resolves the Div 4 corner exit in f64");
}

#[test]
fn zero_delay_every_set_is_kept_at_099x_and_left_at_101x_in_the_loop() {
    let _g = process_lock();
    for c in cases() {
        for set in Set::ALL {
            let l = period_limit(&c.p, set).unwrap();
            let t = agree(c.name, &c.p, &l, None, 1000);
            assert_eq!(t.left_at, 1.01, "{} {set}", c.name);
        }
    }
}

/// The period of each case and set where its delay limit is strictly
/// between 0 and the period (from the scenario's own x0, as the runtime's
/// verdict asks).
fn delay_periods(name: &str) -> [f64; 3] {
    match name {
        "samg1" => [1.1e-4, 2e-4, 5e-4],
        "bfsat" => [1.1e-4, 2e-4, 4e-4],
        "lvb-bfa" => [0.01, 0.05, 0.05],
        "lvb-linear" => [0.05, 0.05, 0.05],
        other => unreachable!("{other}"),
    }
}

/// Every set of case `name` with delay, from its own x0.
fn with_delay(name: &str) {
    let _g = process_lock();
    let c = cases().into_iter().find(|c| c.name == name).unwrap();
    let p =
        c.p.with_initial(Initial::Interval { lo: c.x0, hi: c.x0 })
            .unwrap();
    for (set, t) in Set::ALL.into_iter().zip(delay_periods(c.name)) {
        let l = delay_limit(&p, t, set, res()).unwrap();
        assert!(l.relative_gap() < 0.12, "{} {set}: {l:?}", c.name);
        // at least 400 plant steps of delay: 1% is 4 steps
        let steps = ((400.0 * t / l.lower).ceil() as u64).max(1000);
        let r = agree(c.name, &p, &l, Some(t), steps);
        if !fixed_point(&p, set) {
            assert_eq!(r.left_at, 1.01, "{} {set}", c.name);
        }
    }
}

#[test]
fn with_delay_samg1_keeps_each_set_at_099x_and_leaves_at_101x_in_the_loop() {
    with_delay("samg1");
}

#[test]
fn with_delay_lvb_bfa_keeps_each_set_at_099x_and_leaves_at_101x_in_the_loop() {
    with_delay("lvb-bfa");
}

#[test]
fn with_delay_lvb_linear_keeps_each_set_at_099x_and_leaves_at_101x_in_the_loop() {
    with_delay("lvb-linear");
}

#[test]
fn with_delay_bfsat_keeps_each_set_at_099x_and_leaves_at_101x_in_the_loop() {
    with_delay("bfsat");
}

#[test]
fn the_issue_11_delay_counterexample_leaves_div4_in_the_loop_outside_the_region() {
    let _g = process_lock();
    // samg1's bounds from its x0 = 0.005, plant step 1 us, u_safe = 0 before
    // the first command. Period 90 steps, delay 40: at the Div 4 corner
    // sqrt(90) + sqrt(40) = 15.81 > sqrt(eps/(g2 (1+dbar)^2)) = 15.12
    // (sqrt(us)): not verified. Period 120, delay 10 (the same sum):
    // 10.95 + 3.16 = 14.12, verified.
    let p = cases()[0]
        .p
        .with_initial(Initial::Interval {
            lo: 0.005,
            hi: 0.005,
        })
        .unwrap();
    let v = |t: f64, d: f64| {
        verify_box(&p, &TimingBox::point(t, d).unwrap(), Resolution::default()).unwrap()
    };
    let r = v(90e-6, 40e-6);
    assert!(!r.verdict(Set::FinalSet).is_verified(), "{r:?}");
    assert!(r.verdict(Set::Div34).is_verified() && r.verdict(Set::Barrier).is_verified());
    assert!(Set::ALL
        .iter()
        .all(|&s| v(120e-6, 10e-6).verdict(s).is_verified()));
    // The loop, judged against the region: the constant worst plant
    // (delta = dbar, g = g2) leaves Div 4 by 5.3e-8 at step 1543, and the
    // verdict blames the delay of the first command.
    let run = in_loop(
        &p,
        &Plan::Policy(Policy::Up),
        0.005,
        1e-6,
        90,
        40,
        100,
        true,
    );
    assert_eq!(run.exit[0], Some(1543), "{run:?}");
    assert!((run.excess[0] - 5.28e-8).abs() < 0.05e-8, "{run:?}");
    let v = &run.verdict;
    assert_eq!(v.kind, VerdictKind::ViolatedAssumptionBroken, "{}", v.line);
    let t = v.theorem.expect("a delay is outside the theorem");
    assert_eq!((t.k, t.component), (Some(0), Component::Delay));
    let b = v.verified_region.expect("outside the verified region");
    assert_eq!(
        (b.against, b.k, b.component, b.steps),
        (Against::VerifiedRegion, Some(0), Component::Delay, 40),
        "{}",
        v.line
    );
    // 120 + 10: the same plant converges onto b4 and stops an ulp short of
    // it in f64 (the corner's cone keeps e_k > 0); HELD (verified).
    let run = in_loop(
        &p,
        &Plan::Policy(Policy::Up),
        0.005,
        1e-6,
        120,
        10,
        100,
        true,
    );
    assert_eq!(run.exit, [None; 3], "{run:?}");
    let b4 = watch_bound(&p, Set::FinalSet);
    assert!((-2.0 * ulp(b4)..0.0).contains(&run.excess[0]), "{run:?}");
    let v = &run.verdict;
    assert_eq!(v.kind, VerdictKind::HeldVerified, "{}", v.line);
    assert_eq!(v.theorem.map(|t| t.component), Some(Component::Delay));
}
