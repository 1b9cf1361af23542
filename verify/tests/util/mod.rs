//! Shared by the verify tests: the paper's parameter sets and the
//! falsifier, a fine-step Euler simulation of the adversarial plant with
//! every plant step watched.

#![allow(dead_code)]

use tauguard_core::control::LawConfig;
use tauguard_verify::adversary::{decide, Choice, Push};
use tauguard_verify::witness::Plan;
use tauguard_verify::{Initial, Problem, Set};

/// samg1: BFA, eps 0.01, c1 5, g in [1, 1.5], dbar 4.4.
pub fn samg1() -> Problem {
    Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4, 0.0).unwrap()
}

/// lvb-bfa: BFA, eps 0.5, c1 7.5, g = 1, dbar 3.
pub fn lvb_bfa() -> Problem {
    Problem::new(LawConfig::Bfa { eps: 0.5 }, 0.5, 7.5, 1.0, 1.0, 3.0, 0.0).unwrap()
}

/// lvb-linear: sat(-17 x), eps 0.5, c1 7.5, g = 1, dbar 3.
pub fn lvb_linear() -> Problem {
    Problem::new(
        LawConfig::Linear { k: 17.0, c1: 7.5 },
        0.5,
        7.5,
        1.0,
        1.0,
        3.0,
        0.0,
    )
    .unwrap()
}

/// ic-0.201's parameters: BFSAT, eps 0.01, c1 5, g in [1, 1.5], dbar 4.4.
pub fn bfsat() -> Problem {
    Problem::new(
        LawConfig::Bfsat { eps: 0.01, c1: 5.0 },
        0.01,
        5.0,
        1.0,
        1.5,
        4.4,
        0.0,
    )
    .unwrap()
}

/// The counterexample of "Verify the premise": BFA, eps 0.01, g = 2,
/// dbar 0.5, c1 0.51.
pub fn cex() -> Problem {
    Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 0.51, 2.0, 2.0, 0.5, 0.0).unwrap()
}

/// `p` started at the single state `x0`.
pub fn from(p: Problem, x0: f64) -> Problem {
    p.with_initial(Initial::Interval { lo: x0, hi: x0 })
        .unwrap()
}

/// The bound of `set` as the runtime's `Divisions` computes it.
pub fn bound_f64(p: &Problem, set: Set) -> f64 {
    let d = tauguard_core::theory::Divisions::new(p.eps, p.c1, p.dbar);
    match set {
        Set::FinalSet => d.final_set_bound,
        Set::Div34 => d.div34_bound,
        Set::Barrier => d.eps,
    }
}

/// What one falsifier run saw of one set.
#[derive(Debug, Clone, Copy)]
pub struct Run {
    /// A plant step with `|x| >= bound` after a sample inside.
    pub left: bool,
    /// The first such step (plant steps from the start).
    pub exit_step: Option<u64>,
    /// Largest `|x| - bound` after entry (in the boundary's own coordinate
    /// for Div 4 near BFA's fixed point).
    pub max_excursion: f64,
    /// The state converged on the Div 4 boundary to below what `f64`
    /// represents and the run stopped (kept so far).
    pub converged: bool,
}

/// The state: `x` itself, or, for Div 4 with BFA/BFSAT, `x = side (b4 - e)`
/// with `b4 = dbar/(1+dbar) eps` the exact real and `side` the sign of `x`.
/// Near the boundary the state converges on BFA's fixed point, where double
/// precision in `x` cannot tell a crossing by 1e-25 (the size of the exits
/// at 1.01x of the corner limit) from rounding, and reports crossings by
/// rounding (1e-16) where there are none (the "false alarms"); in
/// `e` both are resolved: `dbar + kappa(x) = (1+dbar) e/(eps/(1+dbar) + e)`
/// for `x >= 0` (and the mirror) has no cancellation.
#[derive(Clone, Copy)]
enum State {
    X(f64),
    E { side: f64, e: f64 },
}

/// The command in force, with `dbar + u` and `u - dbar` computed without
/// cancellation (one of them vanishes at a corner).
#[derive(Clone, Copy)]
struct Cmd {
    u: f64,
    plus: f64,
    minus: f64,
}

struct Sim<'a> {
    p: &'a Problem,
    b4: f64,
}

impl Sim<'_> {
    fn x(&self, s: State) -> f64 {
        match s {
            State::X(x) => x,
            State::E { side, e } => side * (self.b4 - e),
        }
    }

    fn plain(&self, u: f64) -> Cmd {
        Cmd {
            u,
            plus: self.p.dbar + u,
            minus: u - self.p.dbar,
        }
    }

    /// The controller's command at sample `s`.
    fn command(&self, s: State) -> Cmd {
        let p = self.p;
        match s {
            State::X(x) => self.plain(p.law_f64(x)),
            State::E { side, e } => {
                let x = self.x(s);
                let c = p.c1 / (p.c1 + 1.0) * p.eps;
                if x.abs() < c {
                    // BFA on |x| < c: dbar + side u = (1+dbar) e/(eps - |x|)
                    let w = (1.0 + p.dbar) * e / (p.eps / (1.0 + p.dbar) + e);
                    let u = side * (w - p.dbar);
                    if side > 0.0 {
                        Cmd {
                            u,
                            plus: w,
                            minus: w - 2.0 * p.dbar,
                        }
                    } else {
                        Cmd {
                            u,
                            plus: 2.0 * p.dbar - w,
                            minus: -w,
                        }
                    }
                } else {
                    self.plain(p.law_f64(x))
                }
            }
        }
    }

    /// The rate the adversary realises under `c` (the rule of
    /// `adversary::realise`, on `dbar + u` and `u - dbar` computed without
    /// cancellation).
    fn rate(&self, c: Cmd, push: Push) -> f64 {
        let p = self.p;
        match push {
            Push::Up => (if c.plus > 0.0 { p.g2 } else { p.g1 }) * c.plus,
            Push::Down => (if c.minus < 0.0 { p.g2 } else { p.g1 }) * c.minus,
        }
    }

    fn step(&self, s: State, h: f64, rate: f64) -> State {
        match s {
            State::X(x) => State::X(x + h * rate),
            State::E { side, e } => {
                let e = e - side * h * rate;
                if e > self.b4 {
                    // crossed zero: measure from the other corner
                    let x = side * (self.b4 - e);
                    State::E {
                        side: -side,
                        e: self.b4 + side * x,
                    }
                } else {
                    State::E { side, e }
                }
            }
        }
    }

    /// `|x| - bound` for `set`, with the Div 4 boundary exact in `e`.
    fn excess(&self, s: State, set: Set, b: f64) -> f64 {
        match (s, set) {
            (State::E { e, .. }, Set::FinalSet) => -e,
            _ => self.x(s).abs() - b,
        }
    }
}

/// Run the adversary `plan` from `x0` with period `m` plant steps of `h`
/// and delay `d` steps, for `periods` intervals, watching `set` at every
/// plant step (armed by the first sample strictly inside, as the runtime's
/// watch). `u_{-1}` is the problem's `u_safe`.
#[allow(clippy::too_many_arguments)]
pub fn falsify(
    p: &Problem,
    set: Set,
    plan: &Plan,
    x0: f64,
    m: u64,
    d: u64,
    h: f64,
    periods: u64,
) -> Run {
    assert!(d <= m, "delay steps {d} > period steps {m}");
    let rel = set == Set::FinalSet
        && matches!(p.law, LawConfig::Bfa { .. } | LawConfig::Bfsat { .. })
        && p.dbar > 0.0;
    let b4 = p.dbar / (1.0 + p.dbar) * p.eps;
    let sim = Sim { p, b4 };
    let b = bound_f64(p, set);
    let (period, delay) = (m as f64 * h, d as f64 * h);
    let mut s = if rel {
        let side = if x0 < 0.0 { -1.0 } else { 1.0 };
        State::E {
            side,
            e: b4 - x0.abs(),
        }
    } else {
        State::X(x0)
    };
    let mut prev = sim.plain(p.u_safe);
    let mut armed = false;
    let mut run = Run {
        left: false,
        exit_step: None,
        max_excursion: f64::NEG_INFINITY,
        converged: false,
    };
    for k in 0..periods {
        let xk = sim.x(s);
        if !armed && sim.excess(s, set, b) < 0.0 {
            armed = true;
        }
        let cur = sim.command(s);
        let choice: Option<Choice> = match plan {
            Plan::Policy(_) => None,
            Plan::Schedule(v) => Some(*v.get(k as usize).unwrap_or(&Choice {
                delay_up: 1.0,
                fresh_up: 1.0,
            })),
        };
        for i in 0..m {
            let t = i as f64 * h;
            let push = match (plan, choice) {
                (Plan::Policy(pol), _) => decide(p, *pol, xk, prev.u, cur.u, t, period, delay),
                (_, Some(c)) => c.push_at(t, period, delay),
                _ => unreachable!(),
            };
            let cmd = if i < d { prev } else { cur };
            s = sim.step(s, h, sim.rate(cmd, push));
            if armed {
                let ex = sim.excess(s, set, b);
                if ex > run.max_excursion {
                    run.max_excursion = ex;
                }
                if ex >= 0.0 && !run.left {
                    run.left = true;
                    run.exit_step = Some(k * m + i + 1);
                }
            }
        }
        prev = cur;
        if let State::E { e, .. } = s {
            if e > 0.0 && e < 1e-250 {
                run.converged = true;
                break;
            }
        }
        if sim.x(s).abs() >= p.eps * 1.5 {
            break; // far outside the barrier: nothing more to learn
        }
    }
    run
}
