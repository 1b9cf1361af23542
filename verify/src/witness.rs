//! Witnesses that a set is left: a trajectory of the adversary, simulated
//! sample to sample in interval arithmetic (each sub-interval's extreme is
//! exact: the rate is constant while the choice and the command are), whose
//! enclosure certainly crosses the bound; or, at the Div 4 corner, the
//! theorem that the constant worst plant leaves when no cone exists.
//!
//! **Corner theorem.** BFA or BFSAT, `dbar > 0`, constant timing `(T, D)`,
//! `a = 1 - (T-D) alpha`, `c = D alpha`, `alpha = g2 (1+dbar)^2/eps`. If
//! `a <= 0` or `a^2 < 4c` (i.e. `sqrt(T) + sqrt(D) > sqrt(eps/(g2
//! (1+dbar)^2))`), the plant `delta = dbar`, `g = g2` (while `dbar + u > 0`)
//! started below `b4` leaves Div 4. Proof: while `x_{k-1}, x_k < b4` both
//! rates are positive, so `e_k = b4 - x_k` decreases; if it stayed positive
//! it would tend to 0, where `e_{k+1} = e_k - D r(e_{k-1}) - (T-D) r(e_k)`,
//! `r(e)/e -> alpha`; the ratios `rho_k = e_k/e_{k-1}` obey `rho_{k+1} = a_k -
//! c_k/rho_k` with `(a_k, c_k) -> (a, c)`, and `rho - (a - c/rho) >= (c -
//! a^2/4)/rho > 0` makes them fall by a fixed amount per step until
//! negative: a contradiction. The crossing can be far below what double
//! precision resolves in `x` (it is resolved in `e`; see the falsifier).

use crate::adversary::{Choice, Policy, Push};
use crate::interval::{pt, Interval};
use crate::problem::{Initial, Problem, Set};

/// A certified exit.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Witness {
    /// An adversarial trajectory that leaves the set.
    Trajectory(Trajectory),
    /// The corner theorem (module doc): the constant worst plant from `x0`
    /// leaves Div 4, possibly by less than `f64` resolves near `b4`.
    Corner {
        /// Period.
        period: f64,
        /// Delay.
        delay: f64,
        /// Where the constant worst plant starts.
        x0: f64,
        /// `Up` (towards `+b4`) or `Down` (the mirror).
        push: Push,
        /// `a = 1 - (T-D) alpha` (enclosure midpoint).
        a: f64,
        /// `c = D alpha`.
        c: f64,
        /// Why it leaves.
        explanation: String,
    },
}

impl Witness {
    /// The timing of the witness.
    pub fn timing(&self) -> (f64, f64) {
        match self {
            Witness::Trajectory(t) => (t.period, t.delay),
            Witness::Corner { period, delay, .. } => (*period, *delay),
        }
    }
}

/// How the adversary of a [`Trajectory`] chooses.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", content = "value", rename_all = "snake_case")
)]
pub enum Plan {
    /// A policy, a function of what the plant sees ([`crate::adversary::decide`]).
    Policy(Policy),
    /// One [`Choice`] per interval, `0..=sample` (found by the search).
    Schedule(Vec<Choice>),
}

impl Plan {
    /// The choice for interval `k` with sample `x_k`, `u_{k-1}`, `u_k`.
    #[allow(clippy::too_many_arguments)]
    pub fn choice(
        &self,
        p: &Problem,
        k: u64,
        x_k: f64,
        u_prev: f64,
        u_k: f64,
        period: f64,
        delay: f64,
    ) -> Choice {
        match self {
            Plan::Policy(pol) => Choice::of_policy(p, *pol, x_k, u_prev, u_k, period, delay),
            Plan::Schedule(v) => v.get(k as usize).copied().unwrap_or(Choice {
                delay_up: 1.0,
                fresh_up: 1.0,
            }),
        }
    }
}

/// A trajectory of the adversary that certainly leaves a set.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Trajectory {
    /// The set left.
    pub set: Set,
    /// How the adversary chooses.
    pub plan: Plan,
    /// Initial state (the command before the first one is `u_safe`).
    pub x0: f64,
    /// Period.
    pub period: f64,
    /// Delay.
    pub delay: f64,
    /// `k`: the set is left during `[t_k, t_{k+1})`.
    pub sample: u64,
    /// `x_k` (midpoint of its enclosure).
    pub x_k: f64,
    /// `u_{k-1}`, in force on `[t_k, t_k + D)` (`u_safe` for `k = 0`).
    pub u_prev: f64,
    /// `u_k = kappa(x_k)`.
    pub u_k: f64,
    /// Time after `t_k` at which `|x|` first reaches the bound (midpoint).
    pub exit_after: f64,
    /// Towards `+bound`?
    pub up: bool,
    /// Certified lower bound of how far the extreme of that stretch lies
    /// beyond the bound.
    pub excursion: f64,
}

/// Exits found by one simulation, per set.
pub(crate) type Exits = [Option<Trajectory>; 3];

/// One interval from `(x, v)` under `choice`: the path's corners (after
/// `x`) with their times, and the new sample.
fn interval_path(
    p: &Problem,
    x: Interval,
    v: Interval,
    u: Interval,
    ch: Choice,
    period: f64,
    delay: f64,
) -> [(Interval, f64); 4] {
    let d = pt(delay);
    let f = if period == delay {
        pt(0.0)
    } else {
        pt(period) - pt(delay)
    };
    let d1 = pt(ch.delay_up) * d;
    let d2 = d - d1;
    let f1 = pt(ch.fresh_up) * f;
    let f2 = f - f1;
    let a = x + d1 * p.rate_max(v);
    let m = a + d2 * p.rate_min(v);
    let b = m + f1 * p.rate_max(u);
    let e = b + f2 * p.rate_min(u);
    let t = |i: Interval| i.mid();
    [(a, t(d1)), (m, delay), (b, delay + t(f1)), (e, period)]
}

/// A certain exit of `bound` on the path from `x` through `path`:
/// `(up, excursion, time of the first crossing)`.
fn exit_on(x: Interval, path: &[(Interval, f64); 4], b: Interval) -> Option<(bool, f64, f64)> {
    let mut prev = (x, 0.0);
    for &(y, ty) in path {
        let hit = if y.lo >= b.hi {
            Some((true, y.lo - b.hi))
        } else if y.hi <= -b.hi {
            Some((false, -b.hi - y.hi))
        } else {
            None
        };
        if let Some((up, exc)) = hit {
            let target = if up { b.mid() } else { -b.mid() };
            let (y0, t0) = (prev.0.mid(), prev.1);
            let span = y.mid() - y0;
            let frac = if span != 0.0 {
                ((target - y0) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            return Some((up, exc, t0 + frac * (ty - t0)));
        }
        prev = (y, ty);
    }
    None
}

/// Simulate `plan` from `x0` at constant `(period, delay)` for at most
/// `samples` intervals; the first certain exit of each set (after it was
/// entered: a sample certainly inside).
pub(crate) fn simulate(
    p: &Problem,
    plan: &Plan,
    x0: f64,
    period: f64,
    delay: f64,
    samples: u64,
) -> Exits {
    let mut out: Exits = [None, None, None];
    let bounds = [
        p.bound(Set::FinalSet),
        p.bound(Set::Div34),
        p.bound(Set::Barrier),
    ];
    let mut armed = [false; 3];
    let mut x = pt(x0);
    let mut v = pt(p.u_safe);
    for k in 0..samples {
        for (s, b) in bounds.iter().enumerate() {
            if !armed[s] && x.hi < b.lo && x.lo > -b.lo {
                armed[s] = true;
            }
        }
        if x.lo <= -p.eps || x.hi >= p.eps || x.width() > 1e-6 * p.eps {
            break;
        }
        let u = p.kappa_over(x);
        let ch = plan.choice(p, k, x.mid(), v.mid(), u.mid(), period, delay);
        let path = interval_path(p, x, v, u, ch, period, delay);
        for s in 0..3 {
            if !armed[s] || out[s].is_some() {
                continue;
            }
            if let Some((up, exc, after)) = exit_on(x, &path, bounds[s]) {
                let plan = match plan {
                    Plan::Schedule(v) => {
                        Plan::Schedule(v[..=(k as usize).min(v.len() - 1)].to_vec())
                    }
                    other => other.clone(),
                };
                out[s] = Some(Trajectory {
                    set: Set::ALL[s],
                    plan,
                    x0,
                    period,
                    delay,
                    sample: k,
                    x_k: x.mid(),
                    u_prev: v.mid(),
                    u_k: u.mid(),
                    exit_after: after,
                    up,
                    excursion: exc,
                });
            }
        }
        if out.iter().all(|o| o.is_some()) {
            break;
        }
        v = u;
        x = path[3].0;
    }
    out
}

/// Starting points worth trying for `(period, delay)`.
pub(crate) fn candidates(p: &Problem, period: f64) -> Vec<f64> {
    let mut v = Vec::new();
    match p.initial {
        Initial::Interval { lo, hi } => {
            if lo == hi {
                v.push(lo);
            } else {
                for i in 0..=8 {
                    v.push(lo + (hi - lo) * i as f64 / 8.0);
                }
            }
        }
        Initial::Assumption4 => {
            let c = p.div34_bound().lo;
            let b4 = p.final_set_bound().lo;
            let n = 48;
            for i in 1..n {
                v.push(-c + 2.0 * c * i as f64 / n as f64);
            }
            for f in [1e-3, 1e-6, 1e-9, 1e-12] {
                v.push(c * (1.0 - f));
                v.push(-c * (1.0 - f));
                v.push(b4 * (1.0 - f));
                v.push(-b4 * (1.0 - f));
            }
            // BFA's overshoot top, x* = eps - sqrt(T g2 eps)
            let xs = p.eps - (period * p.g2 * p.eps).sqrt();
            if xs.abs() < c {
                v.push(xs);
                v.push(-xs);
            }
            v.push(0.0);
        }
    }
    v
}

fn keep_best(best: &mut Exits, found: Exits) {
    for (s, t) in found.into_iter().enumerate() {
        if let Some(t) = t {
            let better = match &best[s] {
                None => true,
                Some(b) => t.excursion > b.excursion,
            };
            if better {
                best[s] = Some(t);
            }
        }
    }
}

/// Search for exits at constant `(period, delay)`: the adversary's
/// policies from the candidate starts, then a beam search over scheduled
/// choices for the sets still kept; the exit with the largest excursion.
pub(crate) fn search(
    p: &Problem,
    period: f64,
    delay: f64,
    samples: u64,
    wanted: [bool; 3],
) -> Exits {
    let mut best: Exits = [None, None, None];
    let starts = candidates(p, period);
    for policy in Policy::ALL {
        for &x0 in &starts {
            keep_best(
                &mut best,
                simulate(p, &Plan::Policy(policy), x0, period, delay, samples),
            );
        }
    }
    for s in 0..3 {
        if wanted[s] && best[s].is_none() {
            if let Some(t) = beam(p, s, period, delay, &starts) {
                best[s] = Some(t);
            }
        }
    }
    best
}

/// Beam width and depth of the scheduled search.
const BEAM_WIDTH: usize = 48;
const BEAM_DEPTH: usize = 160;

/// A beam search over scheduled choices (fractions 0, 1/2, 1 of the delay
/// phase and 0, 1/4, ..., 1 of the fresh phase), ranked by how far the next
/// interval's extremes could reach beyond set `s`'s bound; the first
/// certain exit, replayed through [`simulate`] so that the witness is the
/// same computation as every other.
fn beam(p: &Problem, s: usize, period: f64, delay: f64, starts: &[f64]) -> Option<Trajectory> {
    #[derive(Clone)]
    struct Node {
        x: Interval,
        v: Interval,
        armed: bool,
        hist: usize,
        x0: f64,
    }
    let b = p.bound(Set::ALL[s]);
    // arena of (parent, choice) for the schedules
    let mut arena: Vec<(usize, Choice)> = vec![(
        usize::MAX,
        Choice {
            delay_up: 1.0,
            fresh_up: 1.0,
        },
    )];
    let inside = |x: Interval| x.hi < b.lo && x.lo > -b.lo;
    let mut nodes: Vec<Node> = starts
        .iter()
        .map(|&x0| Node {
            x: pt(x0),
            v: pt(p.u_safe),
            armed: inside(pt(x0)),
            hist: 0,
            x0,
        })
        .collect();
    let f1s: &[f64] = if delay > 0.0 {
        &[0.0, 0.5, 1.0]
    } else {
        &[1.0]
    };
    let f2s: &[f64] = if period > delay {
        &[0.0, 0.25, 0.5, 0.75, 1.0]
    } else {
        &[1.0]
    };
    let schedule = |arena: &Vec<(usize, Choice)>, mut h: usize, last: Choice| {
        let mut v = vec![last];
        while h != 0 && h != usize::MAX {
            v.push(arena[h].1);
            h = arena[h].0;
        }
        v.reverse();
        v
    };
    let width = BEAM_WIDTH;
    for _depth in 0..BEAM_DEPTH {
        let mut children: Vec<(f64, Node)> = Vec::new();
        for n in &nodes {
            let u = p.kappa_over(n.x);
            for &f1 in f1s {
                for &f2 in f2s {
                    let ch = Choice {
                        delay_up: f1,
                        fresh_up: f2,
                    };
                    let path = interval_path(p, n.x, n.v, u, ch, period, delay);
                    if n.armed && exit_on(n.x, &path, b).is_some() {
                        let plan = Plan::Schedule(schedule(&arena, n.hist, ch));
                        let t = simulate(p, &plan, n.x0, period, delay, BEAM_DEPTH as u64 + 1);
                        if let Some(t) = t[s].clone() {
                            return Some(t);
                        }
                        continue;
                    }
                    let x = path[3].0;
                    if x.lo <= -p.eps || x.hi >= p.eps || x.width() > 1e-6 * p.eps {
                        continue;
                    }
                    // how far the next interval's extremes could reach
                    let w = p.kappa_over(x);
                    let up = (x + pt(delay) * p.rate_max(u)).hi;
                    let up2 =
                        (x + pt(delay) * p.rate_max(u) + pt(period - delay) * p.rate_max(w)).hi;
                    let dn = (x + pt(delay) * p.rate_min(u)).lo;
                    let dn2 =
                        (x + pt(delay) * p.rate_min(u) + pt(period - delay) * p.rate_min(w)).lo;
                    let armed = n.armed || inside(x);
                    let score = if armed {
                        (up.max(up2) - b.lo).max(-b.lo - dn.min(dn2)) / b.lo
                    } else {
                        -x.mid().abs() / b.lo - 10.0
                    };
                    arena.push((n.hist, ch));
                    children.push((
                        score,
                        Node {
                            x,
                            v: u,
                            armed,
                            hist: arena.len() - 1,
                            x0: n.x0,
                        },
                    ));
                }
            }
        }
        if children.is_empty() {
            return None;
        }
        children.sort_by(|a, b| b.0.total_cmp(&a.0));
        // keep diverse states: one per bucket of (x, v)
        let mut seen = std::collections::HashSet::new();
        nodes.clear();
        for (_, n) in children {
            let key = (
                (n.x.mid() / p.eps * 4000.0).round() as i64,
                (n.v.mid() / (p.c1 + p.dbar) * 400.0).round() as i64,
            );
            if seen.insert(key) {
                nodes.push(n);
                if nodes.len() >= width {
                    break;
                }
            }
        }
    }
    None
}

/// The corner theorem at constant `(period, delay)`, when it applies with
/// certainty; `x0` from the initial states.
pub(crate) fn corner(p: &Problem, period: f64, delay: f64) -> Option<Witness> {
    use tauguard_core::control::LawConfig;
    if !matches!(p.law, LawConfig::Bfa { .. } | LawConfig::Bfsat { .. }) || !(p.dbar > 0.0) {
        return None;
    }
    let alpha = p.corner_alpha()?;
    let td = if period == delay {
        pt(0.0)
    } else {
        pt(period) - pt(delay)
    };
    let a = pt(1.0) - td * alpha;
    let c = pt(delay) * alpha;
    let no_cone = a.hi <= 0.0 || a.hi > 0.0 && a.lo > 0.0 && (a.sqr() - pt(4.0) * c).hi < 0.0;
    // With zero delay the ratio is a_k -> a <= 0 only if a < 0 strictly
    // (at a = 0 the sublinear rate keeps e_k > 0).
    let no_cone = if delay == 0.0 { a.hi < 0.0 } else { no_cone };
    if !no_cone {
        return None;
    }
    let b4 = p.final_set_bound().lo;
    // Start below b4 (certainly) and push up, or mirror.
    let (x0, push) = match p.initial {
        Initial::Assumption4 => (0.0, Push::Up),
        Initial::Interval { lo, hi } => {
            let x0 = 0.0f64.clamp(lo, hi);
            if x0 < b4 {
                (x0, Push::Up)
            } else {
                (x0, Push::Down)
            }
        }
    };
    let pol = if push == Push::Up {
        Policy::Up
    } else {
        Policy::Down
    };
    if !(x0.abs() < b4 || enters(p, pol, x0, period, delay)) {
        return None;
    }
    Some(Witness::Corner {
        period,
        delay,
        x0,
        push,
        a: a.mid(),
        c: c.mid(),
        explanation: format!(
            "no cone at the Div 4 boundary: {}; the constant plant delta = {}dbar, g = g2 converges on the boundary fixed point and its e_k = b4 - x_k cannot stay positive (corner theorem)",
            if a.hi <= 0.0 {
                "a = 1 - (T-D) alpha <= 0".to_string()
            } else {
                format!("a^2 < 4c (a = {:.6}, c = {:.6}): sqrt(T) + sqrt(D) > sqrt(eps/(g2 (1+dbar)^2))", a.mid(), c.mid())
            },
            if push == Push::Up { "+" } else { "-" }
        ),
    })
}

fn enters(p: &Problem, pol: Policy, x0: f64, period: f64, delay: f64) -> bool {
    // simulate until a sample is certainly inside Div 4
    let b4 = p.final_set_bound();
    let mut x = pt(x0);
    let mut v = pt(p.u_safe);
    for _ in 0..10_000 {
        if x.hi < b4.lo && x.lo > -b4.lo {
            return true;
        }
        let u = p.kappa_over(x);
        let (r1, r2) = match pol {
            Policy::Up => (p.rate_max(v), p.rate_max(u)),
            _ => (p.rate_min(v), p.rate_min(u)),
        };
        x = x + pt(delay) * r1 + (pt(period) - pt(delay)) * r2;
        v = u;
        if x.lo <= -p.eps || x.hi >= p.eps {
            return false;
        }
    }
    false
}

/// Follow a path of cells from the partition with a real trajectory: at
/// each interval aim for the next cell (the end of it that makes the
/// following command push hardest the way the path goes next), realised by
/// scheduled fractions; certify the exit by [`simulate`].
pub(crate) fn follow(
    p: &Problem,
    set: usize,
    period: f64,
    delay: f64,
    path: &crate::pairs::CellPath,
) -> Option<Trajectory> {
    let cells = &path.cells;
    if cells.is_empty() {
        return None;
    }
    let (ilo, ihi, open) = p.initial_range();
    let (a0, b0) = (cells[0].0.max(ilo), cells[0].1.min(ihi));
    if a0 > b0 {
        return None;
    }
    let shrink = |v: f64| if open { v * (1.0 - 1e-12) } else { v };
    let starts = [0.5 * (a0 + b0), shrink(a0), shrink(b0)];
    let f = period - delay;
    for &x0 in &starts {
        let mut x = x0;
        let mut v = p.u_safe;
        let mut choices = Vec::with_capacity(cells.len());
        for k in 0..cells.len() - 1 {
            let c = cells[k + 1];
            let u = p.kappa_at(x).mid();
            let (a1, b1) = (p.rate_max(pt(v)).mid(), p.rate_min(pt(v)).mid());
            let (a2, b2) = (p.rate_max(pt(u)).mid(), p.rate_min(pt(u)).mid());
            let base = x + delay * b1 + f * b2;
            let (c1, c2) = (delay * (a1 - b1), f * (a2 - b2));
            let (lo, hi) = (base, base + c1 + c2);
            // the move after this one: down wants a high x (a strongly
            // negative command), up a low one
            let next_up = if k + 2 < cells.len() {
                cells[k + 2].0 + cells[k + 2].1 > c.0 + c.1
            } else {
                path.up
            };
            let (ca, cb) = (c.0.max(lo), c.1.min(hi));
            let y = if ca <= cb {
                if next_up {
                    ca
                } else {
                    cb
                }
            } else if hi < c.0 {
                hi
            } else {
                lo
            };
            let need = (y - base).max(0.0);
            let f1 = if c1 > 0.0 { (need / c1).min(1.0) } else { 0.0 };
            let rest = need - f1 * c1;
            let f2 = if c2 > 0.0 {
                (rest / c2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            choices.push(Choice {
                delay_up: f1,
                fresh_up: f2,
            });
            x = base + f1 * c1 + f2 * c2;
            v = u;
        }
        let last = if path.up { 1.0 } else { 0.0 };
        choices.push(Choice {
            delay_up: last,
            fresh_up: last,
        });
        let n = choices.len() as u64;
        let plan = Plan::Schedule(choices);
        if let Some(t) = simulate(p, &plan, x0, period, delay, n)[set].clone() {
            return Some(t);
        }
    }
    None
}
