//! Zero delay, every `x_0` in Div 3 u Div 4: the exact largest period per
//! set and law, in closed form, and whether `tau*` is sufficient for Div 4.
//!
//! Derivation (docs/THEORY.md, "Worst case over every admissible plant"):
//! while `u` is held the rate lies in `[rate_min(u), rate_max(u)]` and every
//! value between is realised, so from `x_k` the states reachable at time `s`
//! are exactly `x_k + s [rate_min, rate_max]`. With `phi_T(x) = x + T
//! rate_max(kappa(x))` (and its mirror, equal by symmetry), a set `|x| < b`
//! that contains every `x_0` is kept iff `phi_T(x) < b` for every `|x| < b`,
//! i.e. `T < inf (b - x)/rate_max(kappa(x))`; the barrier, which contains
//! states no `x_0` is, is kept iff some interval `[-a, a]`, `c <= a < eps`,
//! is mapped into itself. Each law's `phi_T` is concave or convex piecewise,
//! so the infimum is at an end or at a stationary point, in closed form.

use crate::interval::{pt, Interval};
use crate::limit::{AtLimit, Limit, Method};
use crate::problem::{Initial, Problem, Set, VerifyError};
use tauguard_core::control::LawConfig;
use tauguard_core::theory;

/// One condition `T < value` (or `<=`).
struct Candidate {
    value: Interval,
    at: AtLimit,
    formula: String,
    binding: String,
}

fn cand(value: Interval, at: AtLimit, formula: &str, binding: &str) -> Candidate {
    Candidate {
        value,
        at,
        formula: formula.into(),
        binding: binding.into(),
    }
}

/// The smallest of the conditions, as a limit.
fn smallest(set: Set, cands: Vec<Candidate>) -> Limit {
    let min_hi = cands
        .iter()
        .map(|c| c.value.hi)
        .fold(f64::INFINITY, f64::min);
    let min_lo = cands
        .iter()
        .map(|c| c.value.lo)
        .fold(f64::INFINITY, f64::min);
    // The ones that may bind: their enclosure reaches below the smallest hi.
    let binding: Vec<&Candidate> = cands.iter().filter(|c| c.value.lo <= min_hi).collect();
    let best = cands
        .iter()
        .min_by(|a, b| a.value.hi.total_cmp(&b.value.hi))
        .expect("at least one condition");
    let at = if binding.iter().all(|c| c.at == best.at) {
        best.at
    } else {
        AtLimit::Unknown
    };
    let names: Vec<String> = binding.iter().map(|c| c.binding.clone()).collect();
    let formulas: Vec<String> = binding.iter().map(|c| c.formula.clone()).collect();
    Limit {
        set,
        value: best.value.mid(),
        lower: min_lo,
        upper: min_hi,
        at_limit: at,
        method: Method::ClosedForm {
            formula: formulas.join(" = "),
        },
        binding: names.join("; "),
    }
}

fn unbounded(set: Set, why: &str) -> Limit {
    Limit {
        set,
        value: f64::INFINITY,
        lower: f64::INFINITY,
        upper: f64::INFINITY,
        at_limit: AtLimit::Kept,
        method: Method::ClosedForm {
            formula: "none".into(),
        },
        binding: why.into(),
    }
}

fn never(set: Set, formula: &str, why: &str) -> Limit {
    Limit {
        set,
        value: 0.0,
        lower: 0.0,
        upper: 0.0,
        at_limit: AtLimit::Left,
        method: Method::ClosedForm {
            formula: formula.into(),
        },
        binding: why.into(),
    }
}

/// The exact largest period with zero delay for `set`, for every `x_0` in
/// Div 3 u Div 4 ([`Initial::Assumption4`]); for other initial states it is
/// computed by the partition instead (see [`period_limit_at`]).
pub fn period_limit(problem: &Problem, set: Set) -> Result<Limit, VerifyError> {
    period_limit_at(problem, set, crate::Resolution::default())
}

/// [`period_limit`] with the partition's resolution for initial states
/// other than all of Div 3 u Div 4 (the closed forms ignore it).
pub fn period_limit_at(
    problem: &Problem,
    set: Set,
    res: crate::Resolution,
) -> Result<Limit, VerifyError> {
    problem.validate()?;
    if problem.initial != Initial::Assumption4 {
        return crate::delay::period_limit_partition(problem, set, res);
    }
    Ok(closed_form(problem, set))
}

/// [`period_limit`] for the three sets, in [`Set::ALL`] order.
pub fn period_limits(problem: &Problem) -> Result<[Limit; 3], VerifyError> {
    Ok([
        period_limit(problem, Set::FinalSet)?,
        period_limit(problem, Set::Div34)?,
        period_limit(problem, Set::Barrier)?,
    ])
}

pub(crate) fn closed_form(p: &Problem, set: Set) -> Limit {
    match (p.law, set) {
        (LawConfig::Bfa { .. } | LawConfig::Bfsat { .. }, Set::FinalSet) => bfa_final(p),
        (LawConfig::Bfa { .. } | LawConfig::Bfsat { .. }, Set::Div34) => bfa_div34(p),
        (LawConfig::Bfa { .. }, Set::Barrier) => bfa_barrier(p),
        (LawConfig::Bfsat { .. }, Set::Barrier) => bfsat_barrier(p),
        (LawConfig::Linear { k, .. }, Set::FinalSet | Set::Div34) => linear_inner(p, k, set),
        (LawConfig::Linear { k, .. }, Set::Barrier) => linear_barrier(p, k),
    }
}

fn i(v: f64) -> Interval {
    pt(v)
}

/// `eps/(g2 (1+dbar)^2)`: the proof's Case 2 form, exact for BFA's Div 4.
pub(crate) fn t2(p: &Problem) -> Interval {
    i(p.eps) / (i(p.g2) * (i(1.0) + i(p.dbar)).sqr())
}

fn bfa_final(p: &Problem) -> Limit {
    if !(p.dbar > 0.0) {
        return unbounded(Set::FinalSet, "Div 4 is empty (dbar = 0)");
    }
    let d1 = i(1.0) + i(p.dbar);
    let cands = vec![
        // x in [0, b4): (b4 - x)/rate_max = (eps - x)/(g2 (1+dbar)), whose
        // infimum is at x -> b4, not attained.
        cand(
            t2(p),
            AtLimit::Kept,
            "eps/(g2 (1+dbar)^2)",
            "x -> dbar/(1+dbar) eps from inside, where BFA cancels the worst disturbance (the proof's Case 2)",
        ),
        // x in (-b4, 0]: phi is convex there; its ends x = 0 (attained) and
        // x -> -b4 give the same bound.
        cand(
            i(p.eps) / (i(p.g2) * d1),
            AtLimit::Left,
            "eps/(g2 (1+dbar))",
            "x = 0 pushed by g2 dbar",
        ),
    ];
    smallest(Set::FinalSet, cands)
}

fn bfa_div34(p: &Problem) -> Limit {
    let c = p.div34_bound();
    let g2 = i(p.g2);
    let mut cands = vec![cand(
        i(2.0) * c / (g2 * (i(p.dbar) + i(p.c1))),
        AtLimit::Kept,
        "2 c1/(c1+1) eps/(g2 (dbar+c1))",
        "x -> -c1/(c1+1) eps, pushed by g2 (dbar + c1) (approached, not attained)",
    )];
    if p.dbar > 0.0 {
        cands.push(cand(
            c / (g2 * i(p.dbar)),
            AtLimit::Left,
            "c1/(c1+1) eps/(g2 dbar)",
            "x = 0 pushed by g2 dbar",
        ));
    }
    // On [0, b4] phi is concave with its top at x* = eps - sqrt(T g2 eps);
    // phi(x*) = eps (1 - 2 sigma + sigma^2 (1+dbar)), sigma = sqrt(T g2/eps),
    // reaches c at sigma_c; valid while x* >= 0 (sigma_c <= 1).
    let d1 = i(1.0) + i(p.dbar);
    let root = ((i(p.c1) - i(p.dbar)) / (i(p.c1) + i(1.0))).sqrt();
    let sigma = (i(1.0) + root) / d1;
    if sigma.lo <= 1.0 {
        cands.push(cand(
            sigma.sqr() * i(p.eps) / g2,
            if sigma.hi <= 1.0 {
                AtLimit::Left
            } else {
                AtLimit::Unknown
            },
            "sigma_c^2 eps/g2, sigma_c = (1 + sqrt((c1-dbar)/(c1+1)))/(1+dbar)",
            "x* = eps - sqrt(T g2 eps) in Div 4, the top of the concave overshoot, reaches c1/(c1+1) eps",
        ));
    }
    smallest(Set::Div34, cands)
}

/// BFA's overshoot top over `[0, b4]`, `sup phi_T` there.
fn bfa_top(p: &Problem, t: Interval) -> Interval {
    let sigma = (t * i(p.g2) / i(p.eps)).sqrt();
    let d1 = i(1.0) + i(p.dbar);
    let s0 = i(1.0) / d1;
    let inner = p.final_set_bound();
    let at_zero = t * i(p.g2) * i(p.dbar);
    let stationary = || i(p.eps) * (i(1.0) - i(2.0) * sigma + sigma.sqr() * d1);
    if sigma.hi < s0.lo {
        inner
    } else if sigma.lo > 1.0 {
        at_zero
    } else if sigma.lo >= s0.hi && sigma.hi <= 1.0 {
        stationary()
    } else {
        inner.hull(at_zero).hull(stationary())
    }
}

/// `h_T(a) = psi_T(a) - a = T g2 (dbar + a/(eps - a)) - 2a`: the far side's
/// growth of the reachable half-width `a`.
fn bfa_growth(p: &Problem, t: Interval, a: Interval) -> Interval {
    let den = i(p.eps) - a;
    if den.lo <= 0.0 {
        return Interval::ENTIRE;
    }
    t * i(p.g2) * (i(p.dbar) + a / den) - i(2.0) * a
}

/// BFA barrier: certainly kept at `t` (an invariant `[-a, a]` exists)?
fn bfa_barrier_kept(p: &Problem, t: f64) -> bool {
    let t = i(t);
    let a0 = p
        .div34_bound()
        .max(bfa_top(p, t))
        .max(t * i(p.g2) * i(p.dbar));
    let am = i(p.eps) - (t * i(p.g2) * i(p.eps) / i(2.0)).sqrt();
    let a = a0.max(am).hi;
    a < p.eps && bfa_growth(p, t, i(a)).hi <= 0.0
}

/// BFA barrier: certainly left at `t` (no invariant `[-a, a]`)?
fn bfa_barrier_left(p: &Problem, t: f64) -> bool {
    let t = i(t);
    let a0 = p
        .div34_bound()
        .max(bfa_top(p, t))
        .max(t * i(p.g2) * i(p.dbar));
    if a0.lo >= p.eps {
        return true;
    }
    let am = i(p.eps) - (t * i(p.g2) * i(p.eps) / i(2.0)).sqrt();
    let at_a0 = bfa_growth(p, t, i(a0.lo)).lo;
    let lb = if am.hi < a0.lo {
        at_a0
    } else {
        let m = Interval::new(am.lo.max(a0.lo), am.hi.max(a0.lo));
        bfa_growth(p, t, m).lo.min(at_a0)
    };
    lb > 0.0
}

fn bisect(
    kept: impl Fn(f64) -> bool,
    left: impl Fn(f64) -> bool,
    mut lo: f64,
    mut hi: f64,
) -> (f64, f64) {
    debug_assert!(kept(lo) && left(hi));
    let (mut klo, mut lhi) = (lo, hi);
    for _ in 0..200 {
        let mid = lo + 0.5 * (hi - lo);
        if mid <= lo || mid >= hi {
            break;
        }
        if kept(mid) {
            klo = mid;
            lo = mid;
        } else if left(mid) {
            lhi = mid;
            hi = mid;
        } else {
            // undecided within rounding: shrink from both sides separately
            let (mut a, mut b) = (lo, mid);
            for _ in 0..100 {
                let m = a + 0.5 * (b - a);
                if m <= a || m >= b {
                    break;
                }
                if kept(m) {
                    a = m;
                } else {
                    b = m;
                }
            }
            klo = a;
            let (mut a, mut b) = (mid, hi);
            for _ in 0..100 {
                let m = a + 0.5 * (b - a);
                if m <= a || m >= b {
                    break;
                }
                if left(m) {
                    b = m;
                } else {
                    a = m;
                }
            }
            lhi = b;
            break;
        }
    }
    (klo, lhi)
}

fn bfa_barrier(p: &Problem) -> Limit {
    // Kept below the Div 3 u Div 4 limit (the reachable set is then
    // Div 3 u Div 4 itself); the far side's growth is infinite near eps.
    let mut lo = bfa_div34(p).lower * 0.5;
    while !bfa_barrier_kept(p, lo) {
        lo *= 0.5;
    }
    let mut hi = lo * 2.0;
    while !bfa_barrier_left(p, hi) {
        hi *= 2.0;
    }
    let (a, b) = bisect(
        |t| bfa_barrier_kept(p, t),
        |t| bfa_barrier_left(p, t),
        lo,
        hi,
    );
    Limit {
        set: Set::Barrier,
        value: a,
        lower: a,
        upper: b,
        at_limit: AtLimit::Kept,
        method: Method::ClosedFormBisection {
            condition: "some a in [c1/(c1+1) eps, eps) has max(top_T, T g2 dbar, psi_T(a)) <= a, psi_T(a) = -a + T g2 (dbar + a/(eps-a)) (an invariant [-a, a])".into(),
        },
        binding: "the reachable half-width grows by alternating overshoots (x -> -a pushed by g2 (dbar + a/(eps-a))) until it reaches the barrier".into(),
    }
}

fn bfsat_barrier(p: &Problem) -> Limit {
    let c = p.div34_bound();
    let g2 = i(p.g2);
    let mut cands = vec![cand(
        (i(p.eps) + c) / (g2 * (i(p.dbar) + i(p.c1))),
        AtLimit::Left,
        "(eps + c1/(c1+1) eps)/(g2 (dbar+c1))",
        "x = -c1/(c1+1) eps, saturated at c1, pushed by g2 (dbar + c1) to eps",
    )];
    if p.dbar > 0.0 {
        cands.push(cand(
            i(p.eps) / (g2 * i(p.dbar)),
            AtLimit::Left,
            "eps/(g2 dbar)",
            "x = 0 pushed by g2 dbar",
        ));
    }
    if p.dbar >= 1.0 {
        cands.push(cand(
            i(4.0) * t2(p),
            AtLimit::Left,
            "4 eps/(g2 (1+dbar)^2)",
            "x* = eps (dbar-1)/(dbar+1) in Div 4, the top of the concave overshoot, reaches eps",
        ));
    }
    smallest(Set::Barrier, cands)
}

/// Exact sign of `sum(prod) - sum(prod)`.
fn sgn(pos: &[&[f64]], neg: &[&[f64]]) -> i32 {
    crate::exact::sign_of(pos, neg)
}

fn linear_inner(p: &Problem, k: f64, set: Set) -> Limit {
    if set == Set::FinalSet && !(p.dbar > 0.0) {
        return unbounded(Set::FinalSet, "Div 4 is empty (dbar = 0)");
    }
    let (eps, c1, dbar) = (p.eps, p.c1, p.dbar);
    // q = dbar/k (the law's fixed point), s = c1/k (its saturation point),
    // b the set's bound; q vs b and b vs s decided exactly.
    let (q_vs_b, b_vs_s) = match set {
        // q < b4 <=> k eps > 1 + dbar;  b4 <= s <=> k dbar eps <= c1 (1+dbar)
        Set::FinalSet => (
            -sgn(&[&[k, eps]], &[&[1.0], &[dbar]]),
            sgn(&[&[k, dbar, eps]], &[&[c1], &[c1, dbar]]),
        ),
        // q < c <=> dbar (c1+1) < k c1 eps;  c <= s <=> k eps <= c1 + 1
        _ => (
            -sgn(&[&[k, c1, eps]], &[&[dbar, c1], &[dbar]]),
            sgn(&[&[k, eps]], &[&[c1], &[1.0]]),
        ),
    };
    let b = p.bound(set);
    let g2 = i(p.g2);
    if q_vs_b > 0 {
        return never(
            set,
            "0",
            "the law's fixed point dbar/k lies outside the set: just inside its edge the rate can push out, for any period",
        );
    }
    let mut cands = Vec::new();
    if q_vs_b == 0 {
        // dbar = k b: (b - x)/rate_max = 1/(g2 k) on [0, b), and on the far
        // side (b + y)/(g2 (dbar + k y)) = 1/(g2 k) too (up to saturation,
        // and (b + s)/(g2 (dbar + c1)) = 1/(g2 k) beyond): attained
        // everywhere.
        return smallest(
            set,
            vec![cand(
                i(1.0) / (g2 * i(k)),
                AtLimit::Left,
                "1/(g2 k)",
                "every x in (-b, b): the fixed point dbar/k is on the boundary",
            )],
        );
    } else if dbar > 0.0 {
        cands.push(cand(
            b / (g2 * i(dbar)),
            AtLimit::Left,
            "b/(g2 dbar)",
            "x = 0 pushed by g2 dbar",
        ));
    }
    if b_vs_s <= 0 {
        cands.push(cand(
            i(2.0) * b / (g2 * (i(dbar) + i(k) * b)),
            AtLimit::Kept,
            "2b/(g2 (dbar + k b))",
            "x -> -b (unsaturated), pushed by g2 (dbar + k b) (approached, not attained)",
        ));
    } else {
        let s = i(c1) / i(k);
        cands.push(cand(
            (b + s) / (g2 * (i(dbar) + i(c1))),
            AtLimit::Left,
            "(b + c1/k)/(g2 (dbar + c1))",
            "x = -c1/k (the saturation point) pushed by g2 (dbar + c1)",
        ));
    }
    smallest(set, cands)
}

fn linear_barrier(p: &Problem, k: f64) -> Limit {
    let (eps, c1, dbar) = (p.eps, p.c1, p.dbar);
    // q = dbar/k < eps <=> k eps > dbar
    if sgn(&[&[k, eps]], &[&[dbar]]) <= 0 {
        return never(
            Set::Barrier,
            "0",
            "the law's fixed point dbar/k is not inside the barrier",
        );
    }
    let g2 = i(p.g2);
    let mut cands = Vec::new();
    if dbar > 0.0 {
        cands.push(cand(
            i(eps) / (g2 * i(dbar)),
            AtLimit::Left,
            "eps/(g2 dbar)",
            "x = 0 pushed by g2 dbar",
        ));
    }
    // s = c1/k < eps <=> c1 < k eps
    if sgn(&[&[c1]], &[&[k, eps]]) < 0 {
        cands.push(cand(
            (i(eps) + i(c1) / i(k)) / (g2 * (i(dbar) + i(c1))),
            AtLimit::Left,
            "(eps + c1/k)/(g2 (dbar + c1))",
            "x = -c1/k (the saturation point) pushed by g2 (dbar + c1) to eps",
        ));
    } else {
        cands.push(cand(
            i(2.0) * i(eps) / (g2 * (i(dbar) + i(k) * i(eps))),
            AtLimit::Unknown,
            "2 eps/(g2 (dbar + k eps))",
            "x -> -eps (unsaturated): the reachable half-width grows to the barrier",
        ));
    }
    smallest(Set::Barrier, cands)
}

/// Is `tau*` sufficient for Div 4 (zero delay)?
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Sufficiency {
    /// Every `tau < tau*` keeps Div 4.
    Sufficient,
    /// Some `tau < tau*` leaves Div 4 (for some admissible plant).
    Insufficient,
    /// `tau*` is within the limit's enclosure.
    Undecided,
}

/// What `tauguard check` and `tune` print about `tau*`.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct TauStarCheck {
    /// `tau* = eps/(g2 c1 + 1)^2` (Proposition "sppp").
    pub tau_star: f64,
    /// The proof's Case 2 condition `eps/(g2 (dbar+1)^2)`.
    pub proof_case2: f64,
    /// `g2 c1 + 1 < sqrt(g2) (dbar + 1)`: the proof's Case 2 is smaller than
    /// `tau*` (the statement drops it).
    pub paper_regime: bool,
    /// The exact zero-delay limit of Div 4 for this law (every `x_0`).
    pub div4_limit: Limit,
    /// Does every `tau < tau*` keep Div 4?
    pub sufficiency: Sufficiency,
    /// A warning for `check`/`tune`, when `tau*` is not (known to be)
    /// sufficient.
    pub warning: Option<String>,
}

/// Whether `tau*` is sufficient for Div 4 (zero delay, every `x_0` in
/// Div 3 u Div 4, every admissible plant).
pub fn tau_star_check(problem: &Problem) -> Result<TauStarCheck, VerifyError> {
    problem.validate()?;
    let p = problem;
    let ts = theory::tau_star(p.eps, p.c1, p.g2);
    let ts_iv = i(p.eps) / (i(p.g2) * i(p.c1) + i(1.0)).sqr();
    let case2 = theory::tau_proof_case2(p.eps, p.g2, p.dbar);
    let lhs = i(p.g2) * i(p.c1) + i(1.0);
    let rhs = i(p.g2).sqrt() * (i(p.dbar) + i(1.0));
    let paper_regime = lhs.hi < rhs.lo || (lhs.lo < rhs.hi && case2 < ts);
    let lim = closed_form(
        &Problem {
            initial: Initial::Assumption4,
            ..*p
        },
        Set::FinalSet,
    );
    let sufficiency = if ts_iv.hi <= lim.lower {
        Sufficiency::Sufficient
    } else if ts_iv.lo > lim.upper {
        Sufficiency::Insufficient
    } else {
        Sufficiency::Undecided
    };
    let warning = match sufficiency {
        Sufficiency::Sufficient => None,
        Sufficiency::Insufficient => Some(format!(
            "tau* = {ts:.6e} does not keep Div 4 for every admissible plant: the exact limit is {:.6e} ({}), {:.4} tau*{}; choose tau <= {:.6e}",
            lim.value,
            lim.binding,
            lim.value / ts,
            if paper_regime {
                " (g2 c1 + 1 < sqrt(g2) (dbar + 1): the proof's Case 2 condition tau < eps/(g2 (dbar+1)^2) is the smaller one and the statement drops it)"
            } else {
                ""
            },
            lim.lower
        )),
        Sufficiency::Undecided => Some(format!(
            "tau* = {ts:.6e} is within the enclosure [{:.6e}, {:.6e}] of the exact Div 4 limit: undecided",
            lim.lower, lim.upper
        )),
    };
    Ok(TauStarCheck {
        tau_star: ts,
        proof_case2: case2,
        paper_regime,
        div4_limit: lim,
        sufficiency,
        warning,
    })
}
