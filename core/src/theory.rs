//! The paper's sampled-data theory as plain functions: the four state-space
//! divisions, the sampling bound `tau*` and its variants, the three tuning
//! tasks and the checks of Assumption 3. Pure maths, no I/O.

/// The paper's sign function with `sign(0) = 0` (the mathematical signum).
///
/// `f64::signum` returns `1.0` for `+0.0`, which would bias the paper's
/// switching gain `g(t)` to `g2` at every exact zero of `sin(3 pi t)` and
/// turn `u = -c1*sign(x)` into a push at `x = 0`; the paper's formulas mean
/// the three-valued sign.
#[inline(always)]
pub fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// One of the paper's four divisions of the state space (Fig. "div").
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub enum Division {
    /// `|x| > eps`: outside the barrier, where BFA changes sign.
    Div1,
    /// `c1/(c1+1) eps <= |x| <= eps`: BFA would exceed `c1`; saturation.
    Div2,
    /// `dbar/(1+dbar) eps <= |x| < c1/(c1+1) eps`: `|u| >= |delta|`, `|x|` decreases.
    Div3,
    /// `|x| < dbar/(1+dbar) eps`: the final set.
    Div4,
}

impl Division {
    /// The division's number, 1..=4, as the paper writes it.
    pub fn number(self) -> u8 {
        match self {
            Division::Div1 => 1,
            Division::Div2 => 2,
            Division::Div3 => 3,
            Division::Div4 => 4,
        }
    }
}

/// The boundaries of the divisions for one `(eps, c1, dbar)`.
///
/// Boundary convention (the paper writes both `<=` and `>=` on the Div 3 /
/// Div 4 edge, see docs/THEORY.md): each boundary value belongs to the
/// division further from the origin. So `|x| = eps` is Div 2,
/// `|x| = c1/(c1+1) eps` is Div 2 (where BFA equals exactly `c1`, the
/// saturated and unsaturated laws agree), and `|x| = dbar/(1+dbar) eps` is
/// Div 3.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Divisions {
    /// Barrier half-width `eps`.
    pub eps: f64,
    /// Div 2 / Div 3 edge: `c1/(c1+1) eps`, the bound of Div 3 u Div 4.
    pub div34_bound: f64,
    /// Div 3 / Div 4 edge: `dbar/(1+dbar) eps`, the final set bound.
    pub final_set_bound: f64,
}

impl Divisions {
    /// Boundaries for barrier `eps`, actuator capacity `c1` and disturbance
    /// bound `dbar`.
    pub fn new(eps: f64, c1: f64, dbar: f64) -> Self {
        Divisions {
            eps,
            div34_bound: c1 / (c1 + 1.0) * eps,
            final_set_bound: dbar / (1.0 + dbar) * eps,
        }
    }

    /// Classify a state. Symmetric in `x`. A NaN state is Div 1 (it is
    /// certainly not inside any guaranteed set).
    #[inline]
    pub fn classify(&self, x: f64) -> Division {
        let a = x.abs();
        if a < self.final_set_bound {
            Division::Div4
        } else if a < self.div34_bound {
            Division::Div3
        } else if a <= self.eps {
            Division::Div2
        } else {
            Division::Div1
        }
    }
}

/// The sampling bound of Proposition "sppp" and Theorem "sppp":
/// `tau* = eps / (g2*c1 + 1)^2`. The guarantee needs `tau < tau*` (strict).
pub fn tau_star(eps: f64, c1: f64, g2: f64) -> f64 {
    let d = g2 * c1 + 1.0;
    eps / (d * d)
}

/// The bound the proof of Proposition "sppp" (Case 1) imposes:
/// `g2*tau < eps/(c1+1)^2`, i.e. `tau < eps / (g2 (c1+1)^2)`.
pub fn tau_proof_case1_imposed(eps: f64, c1: f64, g2: f64) -> f64 {
    let d = c1 + 1.0;
    eps / (g2 * d * d)
}

/// The exact Case 1 condition before the proof simplifies it:
/// `eps (dbar/(1+dbar) + c1/(c1+1)) > g2 tau (dbar + c1)`.
pub fn tau_proof_case1_exact(eps: f64, c1: f64, g2: f64, dbar: f64) -> f64 {
    let reach = dbar / (1.0 + dbar) + c1 / (c1 + 1.0);
    eps * reach / (g2 * (dbar + c1))
}

/// The Case 2 (Div 4) condition of the proof: `tau < eps / (g2 (dbar+1)^2)`.
pub fn tau_proof_case2(eps: f64, g2: f64, dbar: f64) -> f64 {
    let d = dbar + 1.0;
    eps / (g2 * d * d)
}

/// The proof's closing sentence: `tau < eps/(c1+1)^2`, with no `g2` at all.
pub fn tau_proof_closing(eps: f64, c1: f64) -> f64 {
    let d = c1 + 1.0;
    eps / (d * d)
}

/// Every form of the sampling bound the paper writes, for comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct BoundForms {
    /// Theorem / Proposition statement `eps/(g2 c1+1)^2` (the one enforced).
    pub theorem: f64,
    /// Proof, Case 1 as imposed: `eps/(g2 (c1+1)^2)`.
    pub proof_case1_imposed: f64,
    /// Proof, Case 1 before simplification (needs `dbar`).
    pub proof_case1_exact: Option<f64>,
    /// Proof, Case 2: `eps/(g2 (dbar+1)^2)` (needs `dbar`).
    pub proof_case2: Option<f64>,
    /// Proof, closing sentence: `eps/(c1+1)^2`.
    pub proof_closing: f64,
}

/// All bound forms for one parameter set.
pub fn bound_forms(eps: f64, c1: f64, g2: f64, dbar: Option<f64>) -> BoundForms {
    BoundForms {
        theorem: tau_star(eps, c1, g2),
        proof_case1_imposed: tau_proof_case1_imposed(eps, c1, g2),
        proof_case1_exact: dbar.map(|d| tau_proof_case1_exact(eps, c1, g2, d)),
        proof_case2: dbar.map(|d| tau_proof_case2(eps, g2, d)),
        proof_closing: tau_proof_closing(eps, c1),
    }
}

/// Task 1 of Remark "tasks", discretization: the supremum of admissible
/// sampling periods for `(eps, c1, g2)`; any `tau` strictly below works.
pub fn task_discretization(eps: f64, c1: f64, g2: f64) -> f64 {
    tau_star(eps, c1, g2)
}

/// Task 2, design: the infimum of admissible barrier widths for
/// `(tau, c1, g2)`; any `eps` strictly above works: `tau (g2 c1 + 1)^2`.
pub fn task_design(tau: f64, c1: f64, g2: f64) -> f64 {
    let d = g2 * c1 + 1.0;
    tau * d * d
}

/// Result of task 3 (feasibility).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Feasibility {
    /// Supremum of actuator capacities the relation allows:
    /// `c1 < (sqrt(eps/tau) - 1)/g2`. Non-positive means no `c1` works.
    pub c1_max: f64,
    /// With `dbar` given: the open interval `(dbar, c1_max)` of admissible
    /// `c1` (Assumption 3 needs `c1 > dbar`), or `None` when it is empty.
    pub admissible: Option<(f64, f64)>,
}

/// Task 3, feasibility: for `(eps, tau, g2)` the relation bounds `c1` from
/// **above** (the paper says "minimal acceptable c1"; see docs/THEORY.md);
/// Assumption 3 bounds it from below by `dbar`.
pub fn task_feasibility(eps: f64, tau: f64, g2: f64, dbar: Option<f64>) -> Feasibility {
    let c1_max = (crate::math::sqrt(eps / tau) - 1.0) / g2;
    let admissible = match dbar {
        Some(d) if d < c1_max => Some((d, c1_max)),
        Some(_) => None,
        None if c1_max > 0.0 => Some((0.0, c1_max)),
        None => None,
    };
    Feasibility { c1_max, admissible }
}

/// A broken premise of the paper's Assumption 3 (or of `eps > 0`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum AssumptionError {
    /// `g1 > 0` fails.
    #[error("g1 = {0} breaks Assumption 3: the input gain's lower bound must satisfy 0 < g1")]
    G1NotPositive(f64),
    /// `g1 <= g2` fails.
    #[error("g1 = {g1} > g2 = {g2} breaks Assumption 3: the gain bounds must satisfy g1 <= g2")]
    G1AboveG2 {
        /// Lower gain bound.
        g1: f64,
        /// Upper gain bound.
        g2: f64,
    },
    /// `dbar >= 0` fails.
    #[error("dbar = {0} breaks Assumption 3: the disturbance bound must satisfy dbar >= 0")]
    DbarNegative(f64),
    /// `dbar < c1` fails.
    #[error("dbar = {dbar} >= c1 = {c1} breaks Assumption 3: the actuator must dominate the disturbance, dbar < c1")]
    DbarNotBelowC1 {
        /// Disturbance bound.
        dbar: f64,
        /// Actuator capacity.
        c1: f64,
    },
    /// `c1 > 0` fails.
    #[error("c1 = {0} breaks Assumption 3: the actuator capacity must satisfy c1 > 0")]
    C1NotPositive(f64),
    /// `eps > 0` fails.
    #[error("eps = {0} is not a barrier width: the rule is eps > 0")]
    EpsNotPositive(f64),
}

/// Check Assumption 3 (`0 < g1 <= g2`, `c1 > 0`, `0 <= dbar < c1`) and `eps > 0`.
/// Returns the first broken premise.
pub fn check_assumption3(
    eps: f64,
    c1: f64,
    g1: f64,
    g2: f64,
    dbar: f64,
) -> Result<(), AssumptionError> {
    // `!(a > b)` rather than `a <= b` so that NaN fails every check.
    if !(eps > 0.0) {
        return Err(AssumptionError::EpsNotPositive(eps));
    }
    if !(g1 > 0.0) {
        return Err(AssumptionError::G1NotPositive(g1));
    }
    if !(g1 <= g2) {
        return Err(AssumptionError::G1AboveG2 { g1, g2 });
    }
    if !(c1 > 0.0) {
        return Err(AssumptionError::C1NotPositive(c1));
    }
    if !(dbar >= 0.0) {
        return Err(AssumptionError::DbarNegative(dbar));
    }
    if !(dbar < c1) {
        return Err(AssumptionError::DbarNotBelowC1 { dbar, c1 });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn sign_is_three_valued() {
        assert_eq!(sign(2.0), 1.0);
        assert_eq!(sign(-0.1), -1.0);
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-0.0), 0.0);
    }

    #[test]
    fn tau_star_samg1_and_lvb() {
        // samg1: 0.01 / (1.5*5 + 1)^2 = 0.01 / 72.25
        let t = tau_star(0.01, 5.0, 1.5);
        assert!(close(t, 1.3841e-4, 1e-4), "{t}");
        assert!(close(t, 0.01 / 72.25, 1e-15));
        // lvb: 0.5 / (7.5 + 1)^2 = 0.5 / 72.25
        let t = tau_star(0.5, 7.5, 1.0);
        assert!(close(t, 6.9204e-3, 1e-4), "{t}");
        // the paper's chosen tau satisfies the theorem in both cases
        assert!(1.38e-4 < tau_star(0.01, 5.0, 1.5));
        assert!(0.0062 < tau_star(0.5, 7.5, 1.0));
    }

    #[test]
    fn bound_forms_hand_values() {
        let f = bound_forms(0.01, 5.0, 1.5, Some(4.4));
        assert!(close(f.proof_case1_imposed, 0.01 / (1.5 * 36.0), 1e-15));
        assert!(close(f.proof_closing, 0.01 / 36.0, 1e-15));
        assert!(close(
            f.proof_case2.unwrap(),
            0.01 / (1.5 * 5.4 * 5.4),
            1e-15
        ));
        // (4.4/5.4 + 5/6) * 0.01 / (1.5 * 9.4)
        let exact = (4.4 / 5.4 + 5.0 / 6.0) * 0.01 / (1.5 * 9.4);
        assert!(close(f.proof_case1_exact.unwrap(), exact, 1e-15));
        // the theorem form is the tightest of those without dbar
        assert!(f.theorem < f.proof_case1_imposed && f.theorem < f.proof_closing);
        // The paper's red-text form of Case 1 equals the direct one.
        let (db, c1, eps, g2) = (4.4f64, 5.0f64, 0.01f64, 1.5f64);
        let th = c1 / db;
        let red = eps / ((db + 1.0) * (th * db + 1.0)) * (1.0 + 2.0 * db * th / (th + 1.0)) / g2;
        assert!(close(red, f.proof_case1_exact.unwrap(), 1e-12));
        assert_eq!(bound_forms(0.01, 5.0, 1.5, None).proof_case2, None);
    }

    #[test]
    fn tasks_invert_each_other() {
        let (eps, c1, g2) = (0.01, 5.0, 1.5);
        let tau = task_discretization(eps, c1, g2);
        assert!(close(task_design(tau, c1, g2), eps, 1e-12));
        let f = task_feasibility(eps, tau, g2, Some(4.4));
        assert!(close(f.c1_max, c1, 1e-12));
        assert_eq!(f.admissible, Some((4.4, f.c1_max)));
        // hand values: design for tau = 1.38e-4 -> 1.38e-4 * 72.25
        assert!(close(task_design(1.38e-4, 5.0, 1.5), 9.9705e-3, 1e-9));
        // feasibility for samg1's tau: (sqrt(0.01/1.38e-4) - 1)/1.5 = 5.00833...
        let f = task_feasibility(0.01, 1.38e-4, 1.5, Some(4.4));
        assert!(close(
            f.c1_max,
            ((0.01f64 / 1.38e-4).sqrt() - 1.0) / 1.5,
            1e-15
        ));
        assert!(close(f.c1_max, 5.008377, 1e-6), "{}", f.c1_max);
    }

    #[test]
    fn feasibility_empty_intervals() {
        // dbar above the largest allowed c1: nothing admissible
        let f = task_feasibility(0.01, 1.38e-4, 1.5, Some(6.0));
        assert_eq!(f.admissible, None);
        // tau >= eps: even c1 -> 0 fails
        let f = task_feasibility(0.01, 0.02, 1.5, None);
        assert!(f.c1_max < 0.0);
        assert_eq!(f.admissible, None);
    }

    #[test]
    fn divisions_interiors() {
        let d = Divisions::new(0.01, 5.0, 4.4);
        assert!(close(d.div34_bound, 0.01 * 5.0 / 6.0, 1e-15));
        assert!(close(d.final_set_bound, 0.01 * 4.4 / 5.4, 1e-15));
        assert_eq!(d.classify(0.0), Division::Div4);
        assert_eq!(d.classify(0.005), Division::Div4);
        assert_eq!(d.classify(0.0082), Division::Div3);
        assert_eq!(d.classify(-0.0082), Division::Div3);
        assert_eq!(d.classify(0.009), Division::Div2);
        assert_eq!(d.classify(0.011), Division::Div1);
        assert_eq!(d.classify(-0.011), Division::Div1);
        assert_eq!(d.classify(f64::NAN), Division::Div1);
    }

    #[test]
    fn divisions_exact_boundaries() {
        let d = Divisions::new(0.01, 5.0, 4.4);
        for s in [1.0, -1.0] {
            assert_eq!(d.classify(s * d.eps), Division::Div2);
            assert_eq!(d.classify(s * d.div34_bound), Division::Div2);
            assert_eq!(d.classify(s * d.final_set_bound), Division::Div3);
            // one ulp inside each boundary falls to the inner division
            let inner = |b: f64| s * f64::from_bits(b.to_bits() - 1);
            assert_eq!(d.classify(inner(d.eps)), Division::Div2);
            assert_eq!(d.classify(inner(d.div34_bound)), Division::Div3);
            assert_eq!(d.classify(inner(d.final_set_bound)), Division::Div4);
            let outer = |b: f64| s * f64::from_bits(b.to_bits() + 1);
            assert_eq!(d.classify(outer(d.eps)), Division::Div1);
        }
    }

    #[test]
    fn assumption3_checks() {
        assert_eq!(check_assumption3(0.01, 5.0, 1.0, 1.5, 4.4), Ok(()));
        assert_eq!(check_assumption3(0.01, 5.0, 1.0, 1.0, 0.0), Ok(()));
        assert_eq!(
            check_assumption3(0.0, 5.0, 1.0, 1.5, 4.4),
            Err(AssumptionError::EpsNotPositive(0.0))
        );
        assert_eq!(
            check_assumption3(0.01, 5.0, 0.0, 1.5, 4.4),
            Err(AssumptionError::G1NotPositive(0.0))
        );
        assert_eq!(
            check_assumption3(0.01, 5.0, 2.0, 1.5, 4.4),
            Err(AssumptionError::G1AboveG2 { g1: 2.0, g2: 1.5 })
        );
        assert_eq!(
            check_assumption3(0.01, 5.0, 1.0, 1.5, 5.0),
            Err(AssumptionError::DbarNotBelowC1 { dbar: 5.0, c1: 5.0 })
        );
        assert_eq!(
            check_assumption3(0.01, 5.0, 1.0, 1.5, -1.0),
            Err(AssumptionError::DbarNegative(-1.0))
        );
        assert_eq!(
            check_assumption3(0.01, -1.0, 1.0, 1.5, 0.0),
            Err(AssumptionError::C1NotPositive(-1.0))
        );
        assert!(check_assumption3(f64::NAN, 5.0, 1.0, 1.5, 4.4).is_err());
        let msg = check_assumption3(0.01, 5.0, 1.0, 1.5, 5.0)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("Assumption 3") && msg.contains("dbar < c1"),
            "{msg}"
        );
    }
}
