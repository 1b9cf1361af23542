//! What is verified: the law, the declared bounds of Assumption 3, the
//! command before the first one and the initial states; the three sets; the
//! timing (period, delay, contract box) and the validation of all of them.
//!
//! Every number here is taken as the exact real its `f64` denotes; derived
//! quantities (the set bounds, `alpha`, ...) are enclosed, never rounded.

use crate::interval::{pt, Interval};
use tauguard_core::control::LawConfig;
use tauguard_core::theory::{self, AssumptionError};

/// The sampled loop `xdot = g(t,x)(delta(t,x) + u)`, `g in [g1, g2]`,
/// `|delta| <= dbar`, with `u_k = law(x_k)` held, for every admissible `g`
/// and `delta` (measurable signals; Assumption 3 of the paper).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Problem {
    /// The control law (its `eps` and `c1` must equal the fields below).
    pub law: LawConfig,
    /// Barrier half-width.
    pub eps: f64,
    /// Actuator capacity (it defines Div 3 u Div 4: `|x| < c1/(c1+1) eps`).
    pub c1: f64,
    /// Lower input-gain bound.
    pub g1: f64,
    /// Upper input-gain bound.
    pub g2: f64,
    /// Disturbance bound.
    pub dbar: f64,
    /// The command in force before the first command takes effect (the
    /// plant's safe command; with a delay `D` it drives `[t_0, t_0 + D)`).
    pub u_safe: f64,
    /// Where trajectories start.
    pub initial: Initial,
}

/// The initial states `x_0` (with `u_{-1} = u_safe`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Initial {
    /// Every `x_0` in Div 3 u Div 4, `|x_0| < c1/(c1+1) eps` (Assumption 4).
    Assumption4,
    /// Every `x_0` in `[lo, hi]` (inside Div 3 u Div 4); `lo = hi` is one
    /// scenario's start.
    Interval {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
}

/// One of the three sets the runtime watches. Boundaries belong to the
/// outer division (as `Divisions::classify`): a set is *left* at the first
/// instant, between samples included, with `|x| >= bound`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Set {
    /// Div 4, the final set: `|x| < dbar/(1+dbar) eps`. Kept means: once a
    /// sample is inside, no later instant is outside.
    FinalSet,
    /// Div 3 u Div 4: `|x| < c1/(c1+1) eps` (contains every `x_0`).
    Div34,
    /// The barrier: `|x| < eps`.
    Barrier,
}

impl Set {
    /// The three sets, innermost first.
    pub const ALL: [Set; 3] = [Set::FinalSet, Set::Div34, Set::Barrier];

    /// Index in [`Set::ALL`].
    pub fn index(self) -> usize {
        match self {
            Set::FinalSet => 0,
            Set::Div34 => 1,
            Set::Barrier => 2,
        }
    }

    /// A short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Set::FinalSet => "Div 4",
            Set::Div34 => "Div 3 u Div 4",
            Set::Barrier => "the barrier",
        }
    }
}

impl core::fmt::Display for Set {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A rejected problem: the field, its value and the rule it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// One value breaks one rule.
    #[error("{field} = {value}: {rule}")]
    Field {
        /// The field, as in [`Problem`] (`law.eps` for the law's own).
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule (and the paper's assumption, where it is the source).
        rule: String,
    },
}

fn field(field: &'static str, value: f64, rule: impl Into<String>) -> ProblemError {
    ProblemError::Field {
        field,
        value,
        rule: rule.into(),
    }
}

/// A rejected timing: period, delay or contract box.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimingError {
    /// One value breaks one rule.
    #[error("{field} = {value}: {rule}")]
    Field {
        /// `period`, `delay`, `period_min`, ...
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        rule: String,
    },
    /// The delay can exceed the period: commands would queue.
    #[error("delay = {delay} exceeds period = {period}: a command would take effect after the next sample and commands would queue; tauguard-verify supports delays up to one period (D <= T, the state of the question is then (x_k, u_(k-1))); shorten the delay or lengthen the period")]
    DelayAbovePeriod {
        /// The largest delay.
        delay: f64,
        /// The smallest period.
        period: f64,
    },
}

/// Any error of an analysis: a bad problem or a bad timing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VerifyError {
    /// The problem is rejected.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The timing is rejected.
    #[error(transparent)]
    Timing(#[from] TimingError),
}

const A3: &str = "(Assumption 3)";

impl Problem {
    /// A validated problem with [`Initial::Assumption4`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        law: LawConfig,
        eps: f64,
        c1: f64,
        g1: f64,
        g2: f64,
        dbar: f64,
        u_safe: f64,
    ) -> Result<Problem, ProblemError> {
        let p = Problem {
            law,
            eps,
            c1,
            g1,
            g2,
            dbar,
            u_safe,
            initial: Initial::Assumption4,
        };
        p.validate()?;
        Ok(p)
    }

    /// The same problem with other initial states (validated).
    pub fn with_initial(mut self, initial: Initial) -> Result<Problem, ProblemError> {
        self.initial = initial;
        self.validate()?;
        Ok(self)
    }

    /// Check every rule; the first broken one is returned.
    pub fn validate(&self) -> Result<(), ProblemError> {
        for (name, v) in [
            ("eps", self.eps),
            ("c1", self.c1),
            ("g1", self.g1),
            ("g2", self.g2),
            ("dbar", self.dbar),
            ("u_safe", self.u_safe),
        ] {
            if !v.is_finite() {
                return Err(field(name, v, "must be a finite number"));
            }
        }
        theory::check_assumption3(self.eps, self.c1, self.g1, self.g2, self.dbar).map_err(
            |e| match e {
                AssumptionError::EpsNotPositive(v) => field("eps", v, "must satisfy eps > 0"),
                AssumptionError::G1NotPositive(v) => {
                    field("g1", v, format!("must satisfy 0 < g1 {A3}"))
                }
                AssumptionError::G1AboveG2 { g1, g2 } => {
                    field("g1", g1, format!("must satisfy g1 <= g2 = {g2} {A3}"))
                }
                AssumptionError::C1NotPositive(v) => {
                    field("c1", v, format!("must satisfy c1 > 0 {A3}"))
                }
                AssumptionError::DbarNegative(v) => {
                    field("dbar", v, format!("must satisfy dbar >= 0 {A3}"))
                }
                AssumptionError::DbarNotBelowC1 { dbar, c1 } => field(
                    "dbar",
                    dbar,
                    format!("must satisfy dbar < c1 = {c1}: the actuator must dominate the disturbance {A3}"),
                ),
            },
        )?;
        if self.u_safe.abs() > self.c1 {
            return Err(field(
                "u_safe",
                self.u_safe,
                format!(
                    "must satisfy |u_safe| <= c1 = {} (the actuator's capacity)",
                    self.c1
                ),
            ));
        }
        match self.law {
            LawConfig::Bfa { eps } => self.same("law.eps", eps, self.eps)?,
            LawConfig::Bfsat { eps, c1 } => {
                self.same("law.eps", eps, self.eps)?;
                self.same("law.c1", c1, self.c1)?;
            }
            LawConfig::Linear { k, c1 } => {
                if !(k.is_finite() && k > 0.0) {
                    return Err(field("law.k", k, "must be a finite number > 0"));
                }
                self.same("law.c1", c1, self.c1)?;
            }
        }
        if let Initial::Interval { lo, hi } = self.initial {
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(field("initial.lo", lo, "the initial states must be finite"));
            }
            if !(lo <= hi) {
                return Err(field(
                    "initial.lo",
                    lo,
                    format!("must satisfy lo <= initial.hi = {hi}"),
                ));
            }
            let c = self.div34_bound();
            for (name, v) in [("initial.lo", lo), ("initial.hi", hi)] {
                if !c.certainly_gt(v.abs()) {
                    return Err(field(
                        name,
                        v,
                        format!(
                            "must lie inside Div 3 u Div 4, |x0| < c1/(c1+1) eps = {} (Assumption 4)",
                            c.lo
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn same(&self, name: &'static str, law: f64, problem: f64) -> Result<(), ProblemError> {
        if law == problem {
            Ok(())
        } else {
            let what = if name == "law.eps" { "eps" } else { "c1" };
            Err(field(
                name,
                law,
                format!("must equal the problem's {what} = {problem}"),
            ))
        }
    }

    /// Enclosure of the final-set bound `dbar/(1+dbar) eps` (the exact real).
    pub fn final_set_bound(&self) -> Interval {
        pt(self.dbar) * pt(self.eps) / (pt(1.0) + pt(self.dbar))
    }

    /// Enclosure of the Div 3 u Div 4 bound `c1/(c1+1) eps`.
    pub fn div34_bound(&self) -> Interval {
        pt(self.c1) * pt(self.eps) / (pt(1.0) + pt(self.c1))
    }

    /// Enclosure of a set's bound.
    pub fn bound(&self, set: Set) -> Interval {
        match set {
            Set::FinalSet => self.final_set_bound(),
            Set::Div34 => self.div34_bound(),
            Set::Barrier => pt(self.eps),
        }
    }

    /// The initial states as an interval (`Assumption4`: the open
    /// `(-c, c)` is represented by its closure's enclosure; callers treat
    /// its ends as not attained).
    pub(crate) fn initial_range(&self) -> (f64, f64, bool) {
        match self.initial {
            Initial::Assumption4 => {
                let c = self.div34_bound();
                (-c.hi, c.hi, true)
            }
            Initial::Interval { lo, hi } => (lo, hi, false),
        }
    }

    /// The law at `x` in `f64` (core's implementation, as the controller
    /// computes it).
    pub fn law_f64(&self, x: f64) -> f64 {
        match self.law {
            LawConfig::Bfa { eps } => tauguard_core::control::bfa(x, eps),
            LawConfig::Bfsat { eps, c1 } => tauguard_core::control::bfsat(x, eps, c1),
            LawConfig::Linear { k, c1 } => tauguard_core::control::linear_sat(x, k, c1),
        }
    }

    /// Enclosure of the exact law `kappa(x)` at the exact point `x`,
    /// `|x| <= eps` (the whole line where BFA's denominator can vanish).
    pub fn kappa_at(&self, x: f64) -> Interval {
        match self.law {
            LawConfig::Bfa { .. } => self.bfa_at(x),
            LawConfig::Bfsat { .. } => {
                let c = self.div34_bound();
                let a = x.abs();
                let sat = pt(-self.c1 * tauguard_core::theory::sign(x));
                if c.certainly_lt(a) || c.lo == a && c.hi == a {
                    sat
                } else if c.certainly_gt(a) {
                    self.bfa_at(x)
                } else {
                    // On the threshold's enclosure both branches agree to
                    // rounding (BFA equals c1 at c1/(c1+1) eps).
                    sat.hull(self.bfa_at(x))
                }
            }
            LawConfig::Linear { k, c1 } => {
                let v = pt(-k) * pt(x);
                Interval::new(v.lo.clamp(-c1, c1), v.hi.clamp(-c1, c1))
            }
        }
    }

    fn bfa_at(&self, x: f64) -> Interval {
        let den = pt(self.eps) - pt(x.abs());
        if den.lo <= 0.0 {
            return Interval::ENTIRE;
        }
        pt(-x) / den
    }

    /// Enclosure of `kappa` over `[x.lo, x.hi]` inside the barrier. Every
    /// law is non-increasing in `x` there.
    pub fn kappa_over(&self, x: Interval) -> Interval {
        let a = self.kappa_at(x.hi);
        let b = self.kappa_at(x.lo);
        Interval::new(a.lo.min(b.lo), b.hi.max(a.hi))
    }

    /// Enclosure of the slopes of `kappa` over `[x.lo, x.hi]` (a Lipschitz
    /// enclosure: `kappa(y) - kappa(z)` lies in it times `y - z`).
    pub fn kappa_slope_over(&self, x: Interval) -> Interval {
        let bfa = |x: Interval| {
            let den = pt(self.eps) - x.abs();
            if den.lo <= 0.0 {
                return Interval::ENTIRE;
            }
            -(pt(self.eps) / den.sqr())
        };
        match self.law {
            LawConfig::Bfa { .. } => bfa(x),
            LawConfig::Bfsat { .. } => {
                let c = self.div34_bound();
                if x.hi < c.lo && x.lo > -c.lo {
                    bfa(x)
                } else if x.lo >= c.hi || x.hi <= -c.hi {
                    pt(0.0)
                } else {
                    bfa(Interval::new(x.lo.max(-c.hi), x.hi.min(c.hi))).hull(pt(0.0))
                }
            }
            LawConfig::Linear { k, c1 } => {
                let v = pt(k) * x.abs();
                if v.hi < c1 {
                    pt(-k)
                } else if v.lo > c1 {
                    pt(0.0)
                } else {
                    Interval::new(-k, 0.0)
                }
            }
        }
    }

    /// Slope enclosure of `rate_max` over the commands `u` (`g2` where
    /// `dbar + u > 0`, `g1` where below).
    pub fn rate_max_slope(&self, u: Interval) -> Interval {
        let w = u + pt(self.dbar);
        slope_of(w, self.g1, self.g2)
    }

    /// Slope enclosure of `rate_min` over `u` (`g2` where `u - dbar < 0`,
    /// `g1` where above).
    pub fn rate_min_slope(&self, u: Interval) -> Interval {
        let w = u - pt(self.dbar);
        slope_of(w, self.g2, self.g1)
    }

    /// Largest rate `g (delta + u)` over the admissible `(g, delta)` while
    /// `u` is held: `g2 (dbar + u)` if `dbar + u > 0`, else `g1 (dbar + u)`;
    /// non-decreasing in `u`, enclosed over `u`.
    pub fn rate_max(&self, u: Interval) -> Interval {
        let w = u + pt(self.dbar);
        w.pos() * pt(self.g2) + w.neg_part() * pt(self.g1)
    }

    /// Smallest rate: `g2 (u - dbar)` if `u - dbar < 0`, else `g1 (u - dbar)`.
    pub fn rate_min(&self, u: Interval) -> Interval {
        let w = u - pt(self.dbar);
        w.neg_part() * pt(self.g2) + w.pos() * pt(self.g1)
    }

    /// When the Div 4 boundary is a fixed point where the largest rate
    /// vanishes (BFA and BFSAT: the command cancels the worst disturbance
    /// there; the linear law when `k eps = 1 + dbar` puts its fixed point
    /// `dbar/k` exactly on it): `Some(alpha)` with `rate_max(kappa(x)) <= alpha (b - x)`
    /// for `0 <= x < b`, enclosed.
    pub(crate) fn corner_alpha(&self) -> Option<Interval> {
        if !(self.dbar > 0.0) {
            return None;
        }
        match self.law {
            // g2 (1+dbar)^2/eps: rate_max = g2 (1+dbar)(b4 - x)/(eps - x)
            // and eps - x >= eps - b4 = eps/(1+dbar).
            LawConfig::Bfa { .. } | LawConfig::Bfsat { .. } => {
                let d = pt(1.0) + pt(self.dbar);
                Some(pt(self.g2) * d.sqr() / pt(self.eps))
            }
            LawConfig::Linear { k, .. } => {
                // fixed point dbar/k on the boundary iff k eps = 1 + dbar
                (crate::exact::sign_of(&[&[k, self.eps]], &[&[1.0], &[self.dbar]]) == 0)
                    .then(|| pt(self.g2) * pt(k))
            }
        }
    }
}

/// `neg` where `w < 0`, `pos` where `w > 0`, both where `w` straddles 0.
fn slope_of(w: Interval, neg: f64, pos: f64) -> Interval {
    if w.lo > 0.0 {
        pt(pos)
    } else if w.hi < 0.0 {
        pt(neg)
    } else {
        Interval::new(neg.min(pos), neg.max(pos))
    }
}

/// A timing contract: periods in `[period_min, period_max]` and delays in
/// `[delay_min, delay_max]`, each sample's own (they may vary from sample
/// to sample inside the box). A point `(T, D)` is the box `[T,T] x [D,D]`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct TimingBox {
    /// Smallest period, s.
    pub period_min: f64,
    /// Largest period, s.
    pub period_max: f64,
    /// Smallest input delay, s.
    pub delay_min: f64,
    /// Largest input delay, s.
    pub delay_max: f64,
}

impl TimingBox {
    /// The box, validated: `0 < T_min <= T_max`, `0 <= D_min <= D_max <= T_min`.
    pub fn new(
        period_min: f64,
        period_max: f64,
        delay_min: f64,
        delay_max: f64,
    ) -> Result<TimingBox, TimingError> {
        let f = |field: &'static str, value: f64, rule: String| {
            Err(TimingError::Field { field, value, rule })
        };
        if !(period_min.is_finite() && period_min > 0.0) {
            return f(
                "period_min",
                period_min,
                "must be a finite number > 0".into(),
            );
        }
        if !(period_max.is_finite() && period_max >= period_min) {
            return f(
                "period_max",
                period_max,
                format!("must be finite and >= period_min = {period_min}"),
            );
        }
        if !(delay_min.is_finite() && delay_min >= 0.0) {
            return f(
                "delay_min",
                delay_min,
                "must be a finite number >= 0".into(),
            );
        }
        if !(delay_max.is_finite() && delay_max >= delay_min) {
            return f(
                "delay_max",
                delay_max,
                format!("must be finite and >= delay_min = {delay_min}"),
            );
        }
        if delay_max > period_min {
            return Err(TimingError::DelayAbovePeriod {
                delay: delay_max,
                period: period_min,
            });
        }
        Ok(TimingBox {
            period_min,
            period_max,
            delay_min,
            delay_max,
        })
    }

    /// The constant timing `(period, delay)`.
    pub fn point(period: f64, delay: f64) -> Result<TimingBox, TimingError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(TimingError::Field {
                field: "period",
                value: period,
                rule: "must be a finite number > 0".into(),
            });
        }
        if !(delay.is_finite() && delay >= 0.0) {
            return Err(TimingError::Field {
                field: "delay",
                value: delay,
                rule: "must be a finite number >= 0".into(),
            });
        }
        TimingBox::new(period, period, delay, delay)
    }

    /// The four corners `(T, D)`.
    pub(crate) fn corners(&self) -> [(f64, f64); 4] {
        [
            (self.period_min, self.delay_min),
            (self.period_min, self.delay_max),
            (self.period_max, self.delay_min),
            (self.period_max, self.delay_max),
        ]
    }

    /// Is every delay zero?
    pub fn zero_delay(&self) -> bool {
        self.delay_max == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samg1() -> Problem {
        Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4, 0.0).unwrap()
    }

    #[test]
    fn rejections_name_field_value_and_rule() {
        let e = Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 5.0, 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dbar = 5") && e.contains("dbar < c1") && e.contains("Assumption 3"),
            "{e}"
        );
        let e = Problem::new(LawConfig::Bfa { eps: 0.02 }, 0.01, 5.0, 1.0, 1.5, 4.4, 0.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("law.eps = 0.02") && e.contains("0.01"), "{e}");
        let e = Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4, 6.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("u_safe = 6") && e.contains("c1 = 5"), "{e}");
        let e = samg1()
            .with_initial(Initial::Interval { lo: 0.0, hi: 0.009 })
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("initial.hi = 0.009") && e.contains("Assumption 4"),
            "{e}"
        );
        let e = Problem::new(
            LawConfig::Linear { k: -1.0, c1: 5.0 },
            0.01,
            5.0,
            1.0,
            1.5,
            4.4,
            0.0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("law.k = -1"), "{e}");
        assert!(Problem::new(
            LawConfig::Bfa { eps: f64::NAN },
            f64::NAN,
            5.0,
            1.0,
            1.5,
            4.4,
            0.0
        )
        .is_err());
    }

    #[test]
    fn timing_rejections() {
        let e = TimingBox::point(1e-4, 2e-4).unwrap_err().to_string();
        assert!(e.contains("queue") && e.contains("D <= T"), "{e}");
        assert!(TimingBox::point(0.0, 0.0).is_err());
        assert!(TimingBox::new(1e-4, 0.5e-4, 0.0, 0.0).is_err());
        assert!(TimingBox::new(1e-4, 2e-4, 0.0, 1e-4).is_ok());
        assert!(TimingBox::new(1e-4, 2e-4, 0.0, 1.5e-4).is_err());
    }

    #[test]
    fn bounds_enclose_core_divisions() {
        let p = samg1();
        let d = tauguard_core::theory::Divisions::new(0.01, 5.0, 4.4);
        let b4 = p.final_set_bound();
        assert!(b4.width() < 1e-17 && (b4.mid() - d.final_set_bound).abs() < 4e-18);
        let c = p.div34_bound();
        assert!(c.width() < 1e-17 && (c.mid() - d.div34_bound).abs() < 4e-18);
    }

    #[test]
    fn rates_at_the_div4_boundary_cancel() {
        // BFA at dbar/(1+dbar) eps gives u = -dbar: the largest rate is 0.
        let p = samg1();
        let b4 = p.final_set_bound().mid();
        let r = p.rate_max(p.kappa_at(b4));
        assert!(r.contains(0.0) || r.hi.abs() < 1e-12, "{r:?}");
        // inside: g2 (dbar + u) > 0, rate_min: g2 (u - dbar) < 0
        let u = p.kappa_at(0.0);
        assert!(p.rate_max(u).contains(1.5 * 4.4));
        assert!(p.rate_min(u).contains(-1.5 * 4.4));
        // u = -5 (Div 2 edge): rate_max = g1 (4.4 - 5) (exact in binary:
        // -0.5999999999999996..., the double 4.4 being above 4.4)
        assert_eq!(p.rate_max(pt(-5.0)), pt(4.4 - 5.0));
        assert_eq!(p.rate_min(pt(5.0)), pt(5.0 - 4.4));
        // BFA is unbounded at the barrier
        assert_eq!(p.kappa_at(0.01), Interval::ENTIRE);
    }
}
