//! The adversary: which admissible `(g, delta)` realises the largest or the
//! smallest rate under the command in force, and the policies that decide,
//! per interval and per delayed sub-interval, which extreme to push for.
//! Plain functions of the problem and of what a plant model sees.
//!
//! While `u` is held the rate `g (delta + u)` ranges over `[rate_min(u),
//! rate_max(u)]`; its ends are realised by `delta = +-dbar` with `g = g2` or
//! `g1` depending on the sign of `delta + u`. Pushing for an end during a
//! whole sub-interval realises the corresponding end of the reachable
//! segment, so a trajectory of these choices is an admissible plant's
//! trajectory (constant `g` and `delta` between switches: measurable).

use crate::problem::Problem;

/// Which end of the rate interval to realise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Push {
    /// The largest rate (towards `+bound`).
    Up,
    /// The smallest rate (towards `-bound`).
    Down,
}

/// An admissible input gain and disturbance.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Realisation {
    /// `g in [g1, g2]`.
    pub g: f64,
    /// `|delta| <= dbar`.
    pub delta: f64,
}

/// The admissible `(g, delta)` that realises `push` under the command `u`
/// in force: `Up` is `delta = dbar`, `g = g2` if `dbar + u > 0` else `g1`;
/// `Down` is `delta = -dbar`, `g = g2` if `u - dbar < 0` else `g1`.
pub fn realise(problem: &Problem, u: f64, push: Push) -> Realisation {
    let p = problem;
    match push {
        Push::Up => Realisation {
            g: if p.dbar + u > 0.0 { p.g2 } else { p.g1 },
            delta: p.dbar,
        },
        Push::Down => Realisation {
            g: if u - p.dbar < 0.0 { p.g2 } else { p.g1 },
            delta: -p.dbar,
        },
    }
}

/// A rule deciding, from what the plant model knows, which extreme to push
/// for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Policy {
    /// Always the largest rate (`delta = dbar`, `g` maximal): the constant
    /// worst plant that converges on the Div 4 boundary from inside and,
    /// beyond the limit, overshoots it.
    Up,
    /// Always the smallest rate (the mirror of `Up`).
    Down,
    /// Away from the origin, by the sign of the last sample (Proposition
    /// "del"'s worst case, `delta = varpi sign(x_k)`).
    Outward,
    /// Along the command in force (amplifies each correction into an
    /// overshoot; during a delay that is the stale command).
    Along,
    /// `Outward` while the last sample is inside Div 3 u Div 4, `Along`
    /// outside it: climb out, then amplify the overshoots.
    Amplify,
}

impl Policy {
    /// Every policy.
    pub const ALL: [Policy; 5] = [
        Policy::Up,
        Policy::Down,
        Policy::Outward,
        Policy::Along,
        Policy::Amplify,
    ];
}

/// The decision at time `s` after the sample `x_k` (`0 <= s < period`): the
/// command in force is `u_prev` (`u_{k-1}`) for `s < delay`, else `u_k`.
#[allow(clippy::too_many_arguments)]
pub fn decide(
    problem: &Problem,
    policy: Policy,
    x_k: f64,
    u_prev: f64,
    u_k: f64,
    s: f64,
    period: f64,
    delay: f64,
) -> Push {
    let _ = period;
    let u = if s < delay { u_prev } else { u_k };
    let outward = if x_k >= 0.0 { Push::Up } else { Push::Down };
    let along = if u > 0.0 {
        Push::Up
    } else if u < 0.0 {
        Push::Down
    } else {
        outward
    };
    match policy {
        Policy::Up => Push::Up,
        Policy::Down => Push::Down,
        Policy::Outward => outward,
        Policy::Along => along,
        Policy::Amplify => {
            let c = problem.c1 / (problem.c1 + 1.0) * problem.eps;
            if x_k.abs() < c {
                outward
            } else {
                along
            }
        }
    }
}

/// One interval of a scheduled adversary: each sub-interval pushes `Up` for
/// the first fraction of it, then `Down` (so any state of the reachable
/// segment can be targeted; fractions 0 and 1 are the plain extremes).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Choice {
    /// Fraction of the delayed sub-interval `[t_k, t_k + D)` pushing `Up`.
    pub delay_up: f64,
    /// Fraction of the fresh sub-interval `[t_k + D, t_{k+1})` pushing `Up`.
    pub fresh_up: f64,
}

impl Choice {
    /// What `policy` decides for this interval, as fractions.
    #[allow(clippy::too_many_arguments)]
    pub fn of_policy(
        problem: &Problem,
        policy: Policy,
        x_k: f64,
        u_prev: f64,
        u_k: f64,
        period: f64,
        delay: f64,
    ) -> Choice {
        let f = |push| if push == Push::Up { 1.0 } else { 0.0 };
        Choice {
            delay_up: f(decide(
                problem, policy, x_k, u_prev, u_k, 0.0, period, delay,
            )),
            fresh_up: f(decide(
                problem, policy, x_k, u_prev, u_k, delay, period, delay,
            )),
        }
    }

    /// The push at time `s` after the sample.
    pub fn push_at(&self, s: f64, period: f64, delay: f64) -> Push {
        if s < delay {
            if s < self.delay_up * delay {
                Push::Up
            } else {
                Push::Down
            }
        } else if s - delay < self.fresh_up * (period - delay) {
            Push::Up
        } else {
            Push::Down
        }
    }
}

/// The `(g, delta)` a scheduled adversary applies at time `s` after the
/// sample (`u_prev` in force before `delay`, `u_k` after).
pub fn scheduled(
    problem: &Problem,
    choice: Choice,
    u_prev: f64,
    u_k: f64,
    s: f64,
    period: f64,
    delay: f64,
) -> Realisation {
    let u = if s < delay { u_prev } else { u_k };
    realise(problem, u, choice.push_at(s, period, delay))
}

/// [`decide`] then [`realise`]: the `(g, delta)` the adversarial plant
/// applies at time `s` after sample `x_k`.
#[allow(clippy::too_many_arguments)]
pub fn adversary(
    problem: &Problem,
    policy: Policy,
    x_k: f64,
    u_prev: f64,
    u_k: f64,
    s: f64,
    period: f64,
    delay: f64,
) -> Realisation {
    let push = decide(problem, policy, x_k, u_prev, u_k, s, period, delay);
    let u = if s < delay { u_prev } else { u_k };
    realise(problem, u, push)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tauguard_core::control::LawConfig;

    fn samg1() -> Problem {
        Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4, 0.0).unwrap()
    }

    #[test]
    fn realisations_are_admissible_and_extreme() {
        let p = samg1();
        for u in [-6.0, -4.4, -2.0, 0.0, 2.0, 4.4, 6.0] {
            for push in [Push::Up, Push::Down] {
                let r = realise(&p, u, push);
                assert!(r.g >= p.g1 && r.g <= p.g2 && r.delta.abs() <= p.dbar);
                let rate = r.g * (r.delta + u);
                // no admissible pair does better (grid over the box)
                for gi in 0..=10 {
                    for di in 0..=10 {
                        let g = p.g1 + (p.g2 - p.g1) * gi as f64 / 10.0;
                        let d = -p.dbar + 2.0 * p.dbar * di as f64 / 10.0;
                        let other = g * (d + u);
                        match push {
                            Push::Up => assert!(other <= rate + 1e-12, "{u} {other} {rate}"),
                            Push::Down => assert!(other >= rate - 1e-12, "{u} {other} {rate}"),
                        }
                    }
                }
            }
        }
        // u = -2 (inside Div 4): up is g2 (4.4 - 2) = 3.6
        let r = realise(&p, -2.0, Push::Up);
        assert_eq!((r.g, r.delta), (1.5, 4.4));
        // u = -5 (Div 2): up is g1 (4.4 - 5) = -0.6, the least negative
        let r = realise(&p, -5.0, Push::Up);
        assert_eq!((r.g, r.delta), (1.0, 4.4));
    }

    #[test]
    fn the_delay_selects_the_stale_command() {
        let p = samg1();
        // along the command: stale u_prev > 0 during the delay, u_k < 0 after
        let d = |s| decide(&p, Policy::Along, 0.001, 1.0, -1.0, s, 1e-4, 4e-5);
        assert_eq!(d(0.0), Push::Up);
        assert_eq!(d(3.9e-5), Push::Up);
        assert_eq!(d(4e-5), Push::Down);
        let a = adversary(&p, Policy::Along, 0.001, 1.0, -1.0, 1e-5, 1e-4, 4e-5);
        assert_eq!((a.g, a.delta), (1.5, 4.4));
        // amplify: outward inside Div 3 u Div 4, along outside
        assert_eq!(
            decide(&p, Policy::Amplify, 0.008, 0.0, -4.0, 0.0, 1e-4, 0.0),
            Push::Up
        );
        assert_eq!(
            decide(&p, Policy::Amplify, 0.0085, 0.0, -6.0, 0.0, 1e-4, 0.0),
            Push::Down
        );
    }
}
