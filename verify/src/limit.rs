//! The answer to "how long may the period (or the delay) be": a value with a
//! rigorous bracket, what happens exactly at the limit, which condition
//! binds and how it was obtained.

use crate::problem::Set;

/// How a limit was obtained.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Method {
    /// A closed form, evaluated in interval arithmetic (the bracket is its
    /// enclosure, a few ulps wide).
    ClosedForm {
        /// The formula, e.g. `eps/(g2 (1+dbar)^2)`.
        formula: String,
    },
    /// A closed-form condition on the period, solved by bisection with
    /// interval arithmetic (both ends certified).
    ClosedFormBisection {
        /// The condition.
        condition: String,
    },
    /// Interval arithmetic over a partition of the reachable pairs
    /// `(x_{k-1}, x_k)` (the lower end certified by it), and an upper end
    /// certified by a witness (a trajectory, or the corner theorem).
    Partition {
        /// Cells of the partition.
        cells: usize,
    },
}

/// What happens at exactly the limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AtLimit {
    /// Kept at the limit itself (the worst case is approached, not
    /// attained): the condition is `<=`.
    Kept,
    /// Left at the limit (attained): the condition is `<`.
    Left,
    /// Not decided.
    Unknown,
}

/// The largest period (zero delay) or the largest delay (given period) for
/// which a set is kept by every admissible plant.
///
/// The true limit `L` lies in `[lower, upper]`. Every timing strictly below
/// `lower` keeps the set; every timing strictly above `upper` leaves it (for
/// some admissible plant). Unless the method is [`Method::ClosedForm`]
/// (whose bracket is the formula's enclosure), `lower` itself is verified
/// and `upper` itself is left.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Limit {
    /// The set.
    pub set: Set,
    /// The best estimate (for closed forms the double nearest the formula;
    /// otherwise `lower`, the largest verified timing).
    pub value: f64,
    /// Rigorous lower end.
    pub lower: f64,
    /// Rigorous upper end (`inf` when no timing leaves).
    pub upper: f64,
    /// Exactly at the limit.
    pub at_limit: AtLimit,
    /// How it was obtained.
    pub method: Method,
    /// Which condition binds (where the worst case is).
    pub binding: String,
}

impl Limit {
    /// `upper - lower`.
    pub fn gap(&self) -> f64 {
        self.upper - self.lower
    }

    /// `(upper - lower) / lower` (`inf` when `lower` is 0).
    pub fn relative_gap(&self) -> f64 {
        if self.lower > 0.0 {
            self.gap() / self.lower
        } else if self.gap() == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }

    /// Is some timing left (the limit finite)?
    pub fn is_finite(&self) -> bool {
        self.upper.is_finite()
    }

    /// Is `timing` certainly kept?
    pub fn keeps(&self, timing: f64) -> bool {
        match self.method {
            Method::ClosedForm { .. } => {
                timing < self.lower || timing == self.lower && self.at_limit == AtLimit::Kept
            }
            // `lower` itself is verified, unless nothing is (then the limit
            // is 0, left at it)
            _ => timing < self.lower || timing == self.lower && self.at_limit != AtLimit::Left,
        }
    }

    /// Is `timing` certainly left (for some admissible plant)?
    pub fn leaves(&self, timing: f64) -> bool {
        match self.method {
            Method::ClosedForm { .. } => {
                timing > self.upper || timing == self.upper && self.at_limit == AtLimit::Left
            }
            // `upper` itself is witnessed
            _ => timing >= self.upper,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim(lower: f64, upper: f64, at: AtLimit, method: Method) -> Limit {
        Limit {
            set: Set::FinalSet,
            value: lower,
            lower,
            upper,
            at_limit: at,
            method,
            binding: String::new(),
        }
    }

    #[test]
    fn keeps_and_leaves_respect_the_ends() {
        let cf = || Method::ClosedForm {
            formula: "f".into(),
        };
        let l = lim(1.0, 1.0 + 1e-15, AtLimit::Kept, cf());
        assert!(l.keeps(1.0) && !l.keeps(1.0 + 1e-15) && !l.leaves(1.0 + 1e-15));
        let l = lim(1.0, 1.0 + 1e-15, AtLimit::Left, cf());
        assert!(!l.keeps(1.0) && l.keeps(0.999) && l.leaves(1.0 + 1e-15));
        let part = || Method::Partition { cells: 10 };
        let l = lim(1.0, 1.1, AtLimit::Unknown, part());
        assert!(l.keeps(1.0) && !l.keeps(1.05) && !l.leaves(1.05) && l.leaves(1.1));
        assert!((l.relative_gap() - 0.1).abs() < 1e-12 && l.is_finite());
        // nothing verified: zero itself is left
        let l = lim(0.0, 0.0, AtLimit::Left, part());
        assert!(!l.keeps(0.0) && l.leaves(0.0));
        let l = lim(2.0, f64::INFINITY, AtLimit::Unknown, part());
        assert!(!l.is_finite() && !l.leaves(1e300) && l.keeps(2.0));
    }
}
