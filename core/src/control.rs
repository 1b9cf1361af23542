//! The controller side as a contract ([`Controller`]: `u_k` from a sample,
//! and what the monitor needs to know of it) and the paper's control laws
//! (BFA, BFSAT, linear saturated) as one implementation of it. Pure maths:
//! no allocation, no I/O, no clock.
//!
//! # For controller authors
//! Implement [`Controller`] for your law: `step` is the hot path (called
//! once per period inside the deadline); it must not allocate, log or make
//! syscalls. The same type runs in the in-process engine, in the controller
//! process, and on a microcontroller (this crate is `no_std`).

use crate::state::StateVec;
use crate::theory::sign;

/// A sample as a controller sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<'a> {
    /// Sample index.
    pub k: u64,
    /// Sampling instant `t_k` on the plant's clock, seconds.
    pub t: f64,
    /// The sliding variable `sigma_k = s(x_k)` (the state, for a scalar plant).
    pub sigma: f64,
    /// The full sampled state.
    pub state: &'a StateVec,
}

/// The sets a controller claims to keep the sliding variable in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Claim {
    /// None: the monitor watches no set.
    None,
    /// The barrier `|sigma| < eps`.
    Barrier {
        /// Barrier half-width.
        eps: f64,
    },
    /// The paper's divisions: the barrier, Div 3 u Div 4 and the final set
    /// Div 4, for actuator capacity `c1` (the final set's bound also needs
    /// the plant's disturbance bound, which the scenario declares).
    Divisions {
        /// Barrier half-width.
        eps: f64,
        /// Actuator capacity.
        c1: f64,
    },
}

/// What the monitor needs to know of a controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Declaration {
    /// The sets it claims to keep.
    pub claim: Claim,
    /// Its sampling bound, when it declares one (for the paper's laws the
    /// runtime derives `tau*` from the scenario's bounds instead).
    pub tau_star: Option<f64>,
}

/// A sampled controller: `u_k` from sample `k`, held by zero-order hold
/// until the next command takes effect.
pub trait Controller {
    /// Compute `u_k` from the sample (hot path: no allocation, logging or
    /// syscalls).
    fn step(&mut self, s: &Sample<'_>) -> f64;

    /// What it claims, for the monitor.
    fn declaration(&self) -> Declaration;
}

impl<C: Controller + ?Sized> Controller for &mut C {
    fn step(&mut self, s: &Sample<'_>) -> f64 {
        (**self).step(s)
    }
    fn declaration(&self) -> Declaration {
        (**self).declaration()
    }
}

/// Which law a scenario asks for, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "law", rename_all = "lowercase"))]
pub enum LawConfig {
    /// BFA, eq. (BFA): `u = -x/(eps - |x|)`.
    Bfa {
        /// Barrier half-width.
        eps: f64,
    },
    /// BFSAT, eq. (BFSAT): `-c1 sign(x)` in Div 1 u Div 2, BFA inside.
    Bfsat {
        /// Barrier half-width.
        eps: f64,
        /// Actuator capacity.
        c1: f64,
    },
    /// Linear saturated: `u = sat_c1(-k x)`.
    Linear {
        /// Gain.
        k: f64,
        /// Saturation level.
        c1: f64,
    },
}

/// Smallest denominator BFA divides by, relative to `eps`.
///
/// At `|x| = eps` the formula is `-x/0`. We return the inward limit with the
/// denominator floored at `eps * f64::EPSILON`: `u = -sign(x)/f64::EPSILON`
/// (about `-4.5e15 sign(x)`), finite and restoring, never NaN or infinite.
/// Beyond the barrier the formula is kept as the paper writes it
/// (`u = x/(|x| - eps)`, same sign as `x`: the sign change the paper warns
/// of), with the same floor on `| |x| - eps |` so it stays finite too.
pub const BFA_MIN_DENOMINATOR: f64 = f64::EPSILON;

/// BFA evaluated at `x` for barrier `eps` (see [`BFA_MIN_DENOMINATOR`] for
/// the value at and near `|x| = eps`).
#[inline]
pub fn bfa(x: f64, eps: f64) -> f64 {
    let floor = eps * BFA_MIN_DENOMINATOR;
    let den = eps - x.abs();
    let den = if den >= 0.0 {
        den.max(floor)
    } else {
        den.min(-floor)
    };
    -x / den
}

/// BFSAT at `x`: saturated where `|x| >= c1/(c1+1) eps`, BFA inside.
/// Outside the barrier it keeps pushing inward (`-c1 sign(x)`), unlike BFA.
#[inline]
pub fn bfsat(x: f64, eps: f64, c1: f64) -> f64 {
    if x.abs() >= c1 / (c1 + 1.0) * eps {
        -c1 * sign(x)
    } else {
        bfa(x, eps)
    }
}

/// Linear saturated law `sat_c1(-k x)`.
#[inline]
pub fn linear_sat(x: f64, k: f64, c1: f64) -> f64 {
    (-k * x).clamp(-c1, c1)
}

/// The paper's laws as a [`Controller`], dispatched without a vtable: `u`
/// from the sliding variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law(pub LawConfig);

impl Law {
    /// `u_k` for the sampled sliding variable `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        match self.0 {
            LawConfig::Bfa { eps } => bfa(x, eps),
            LawConfig::Bfsat { eps, c1 } => bfsat(x, eps, c1),
            LawConfig::Linear { k, c1 } => linear_sat(x, k, c1),
        }
    }

    /// The law's gain `k(x)` in `u = -k(x) x` at `x`, when it has one
    /// (for BFA `1/(eps - |x|)`; for the linear law `k`).
    pub fn gain(&self, x: f64) -> Option<f64> {
        match self.0 {
            LawConfig::Bfa { eps } => (x.abs() < eps).then(|| 1.0 / (eps - x.abs())),
            LawConfig::Bfsat { eps, c1 } => {
                (x.abs() < c1 / (c1 + 1.0) * eps).then(|| 1.0 / (eps - x.abs()))
            }
            LawConfig::Linear { k, .. } => Some(k),
        }
    }
}

impl Controller for Law {
    #[inline]
    fn step(&mut self, s: &Sample<'_>) -> f64 {
        self.eval(s.sigma)
    }

    fn declaration(&self) -> Declaration {
        let claim = match self.0 {
            LawConfig::Bfa { eps } => Claim::Barrier { eps },
            LawConfig::Bfsat { eps, c1 } => Claim::Divisions { eps, c1 },
            // The linear law has no barrier of its own: the scenario's eps
            // and c1 give the sets it is judged by.
            LawConfig::Linear { .. } => Claim::None,
        };
        Declaration {
            claim,
            tau_star: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bfa_hand_values() {
        assert_eq!(bfa(0.0, 0.01), 0.0);
        assert!((bfa(0.005, 0.01) + 1.0).abs() < 1e-12);
        assert!((bfa(-0.005, 0.01) - 1.0).abs() < 1e-12);
        // lvb: x = 0.25, eps = 0.5 -> -1
        assert!((bfa(0.25, 0.5) + 1.0).abs() < 1e-12);
        // at the Div 2 edge BFA equals c1
        let edge = 5.0 / 6.0 * 0.01;
        assert!((bfa(edge, 0.01) + 5.0).abs() < 1e-9);
    }

    #[test]
    fn bfa_at_and_beyond_barrier_is_finite() {
        let eps = 0.01;
        let at = bfa(eps, eps);
        assert!(at.is_finite());
        assert!(at < -1e15, "inward and huge at +eps: {at}");
        assert!(bfa(-eps, eps) > 1e15);
        // beyond the barrier: sign flips (pushes outward), as the paper warns
        let out = bfa(0.02, eps);
        assert!(out.is_finite() && out > 0.0);
        assert!((out - 2.0).abs() < 1e-12);
        assert!(bfa(-0.02, eps) < 0.0);
        // one ulp outside: still finite
        let just_out = f64::from_bits(eps.to_bits() + 1);
        assert!(bfa(just_out, eps).is_finite() && bfa(just_out, eps) > 0.0);
        for x in [1e300, -1e300, f64::MAX] {
            assert!(bfa(x, eps).is_finite());
        }
    }

    #[test]
    fn bfsat_saturates_outside_div34() {
        let (eps, c1) = (0.01, 5.0);
        let edge = c1 / (c1 + 1.0) * eps;
        assert_eq!(bfsat(edge, eps, c1), -c1);
        assert_eq!(bfsat(-edge, eps, c1), c1);
        assert_eq!(bfsat(201.0, eps, c1), -c1);
        assert_eq!(bfsat(-201.0, eps, c1), c1);
        assert_eq!(bfsat(eps, eps, c1), -c1);
        // inside: BFA, and continuous at the edge
        assert_eq!(bfsat(0.005, eps, c1), bfa(0.005, eps));
        let below = f64::from_bits(edge.to_bits() - 1);
        assert!((bfsat(below, eps, c1) + c1).abs() < 1e-9);
        assert!(bfsat(below, eps, c1).abs() <= c1 + 1e-9);
    }

    #[test]
    fn linear_saturates() {
        assert_eq!(linear_sat(0.1, 17.0, 7.5), -1.7000000000000002);
        assert_eq!(linear_sat(1.0, 17.0, 7.5), -7.5);
        assert_eq!(linear_sat(-1.0, 17.0, 7.5), 7.5);
        assert_eq!(linear_sat(0.0, 17.0, 7.5), 0.0);
    }

    #[test]
    fn law_dispatch_and_gain() {
        let l = Law(LawConfig::Bfa { eps: 0.5 });
        assert_eq!(l.eval(0.25), bfa(0.25, 0.5));
        assert_eq!(l.gain(0.25), Some(4.0));
        assert_eq!(l.gain(0.6), None);
        let mut l = Law(LawConfig::Linear { k: 17.0, c1: 7.5 });
        let state = StateVec::scalar(0.25);
        let s = Sample {
            k: 0,
            t: 0.0,
            sigma: 0.25,
            state: &state,
        };
        assert_eq!(l.step(&s), -4.25, "the trait evaluates the law on sigma");
        assert_eq!(l.gain(0.25), Some(17.0));
        let l = Law(LawConfig::Bfsat { eps: 0.01, c1: 5.0 });
        assert_eq!(l.gain(0.009), None);
        assert_eq!(l.gain(0.005), Some(200.0));
    }
}
