//! Closed real intervals with outward rounding: every operation returns an
//! interval that contains the exact result for every point of its operands.
//!
//! Why one ulp per operation: IEEE 754 `+ - * / sqrt` are correctly rounded
//! (round to nearest), so the exact result lies within one ulp of the
//! computed one; widening each computed endpoint by one ulp outward
//! (`next_down`/`next_up`) encloses it without switching the FPU's rounding
//! mode, which stable Rust cannot do. Infinite endpoints stand for unbounded
//! sets; a NaN endpoint (from `inf - inf`) is widened to the whole line, so
//! an enclosure is never lost, only made useless.

use core::ops::{Add, Div, Mul, Neg, Sub};

/// A closed interval `[lo, hi]` of reals (`lo <= hi`), possibly unbounded.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

#[inline]
fn down(v: f64) -> f64 {
    if v.is_nan() {
        f64::NEG_INFINITY
    } else {
        v.next_down()
    }
}

#[inline]
fn up(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v.next_up()
    }
}

// Directed roundings from the exact error of each operation (two-sum, fused
// multiply-add): the result is widened only when it is inexact, and only
// on the side where the exact value lies, so exact results (0, sums of
// representable numbers) stay exact. Non-finite results fall back to the
// one-ulp widening.

#[inline]
fn two_sum_err(a: f64, b: f64, s: f64) -> f64 {
    let bb = s - a;
    (a - (s - bb)) + (b - bb)
}

#[inline]
fn add_dn(a: f64, b: f64) -> f64 {
    let s = a + b;
    if !s.is_finite() || !a.is_finite() || !b.is_finite() {
        return down(s);
    }
    if two_sum_err(a, b, s) < 0.0 {
        s.next_down()
    } else {
        s
    }
}

#[inline]
fn add_up(a: f64, b: f64) -> f64 {
    let s = a + b;
    if !s.is_finite() || !a.is_finite() || !b.is_finite() {
        return up(s);
    }
    if two_sum_err(a, b, s) > 0.0 {
        s.next_up()
    } else {
        s
    }
}

#[inline]
fn mul_dn(a: f64, b: f64) -> f64 {
    let p = mul0(a, b);
    if !p.is_finite() || p == 0.0 && a != 0.0 && b != 0.0 {
        return down(p);
    }
    if a == 0.0 || b == 0.0 {
        return 0.0;
    }
    if a.mul_add(b, -p) < 0.0 {
        p.next_down()
    } else {
        p
    }
}

#[inline]
fn mul_up(a: f64, b: f64) -> f64 {
    let p = mul0(a, b);
    if !p.is_finite() || p == 0.0 && a != 0.0 && b != 0.0 {
        return up(p);
    }
    if a == 0.0 || b == 0.0 {
        return 0.0;
    }
    if a.mul_add(b, -p) > 0.0 {
        p.next_up()
    } else {
        p
    }
}

/// Sign of `a/b - q` from the exact remainder `a - q b`.
#[inline]
fn div_err_sign(a: f64, b: f64, q: f64) -> f64 {
    let r = (-q).mul_add(b, a);
    if b > 0.0 {
        r
    } else {
        -r
    }
}

#[inline]
fn div_dn(a: f64, b: f64) -> f64 {
    let q = a / b;
    if !q.is_finite() || !a.is_finite() || q == 0.0 && a != 0.0 || q.abs() < f64::MIN_POSITIVE {
        return down(q);
    }
    if div_err_sign(a, b, q) < 0.0 {
        q.next_down()
    } else {
        q
    }
}

#[inline]
fn div_up(a: f64, b: f64) -> f64 {
    let q = a / b;
    if !q.is_finite() || !a.is_finite() || q == 0.0 && a != 0.0 || q.abs() < f64::MIN_POSITIVE {
        return up(q);
    }
    if div_err_sign(a, b, q) > 0.0 {
        q.next_up()
    } else {
        q
    }
}

/// `a * b` with `0 * inf = 0` (an unbounded factor times an exact zero is
/// zero), so `[0, 0] * [1, inf]` stays `[0, 0]`.
#[inline]
fn mul0(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 {
        0.0
    } else {
        a * b
    }
}

impl Interval {
    /// The whole real line.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// `[lo, hi]`; the ends are taken as given (exact).
    #[inline]
    pub fn new(lo: f64, hi: f64) -> Self {
        debug_assert!(lo <= hi || lo.is_nan() || hi.is_nan(), "[{lo}, {hi}]");
        Interval { lo, hi }
    }

    /// The exact point `v` (an `f64` is an exact real).
    #[inline]
    pub fn point(v: f64) -> Self {
        Interval { lo: v, hi: v }
    }

    /// Width `hi - lo`, rounded up.
    #[inline]
    pub fn width(self) -> f64 {
        up(self.hi - self.lo)
    }

    /// The midpoint (not rounded outward: a representative, not a bound).
    #[inline]
    pub fn mid(self) -> f64 {
        if self.lo.is_infinite() || self.hi.is_infinite() {
            if self.lo.is_infinite() && self.hi.is_infinite() {
                0.0
            } else if self.lo.is_infinite() {
                self.hi
            } else {
                self.lo
            }
        } else {
            self.lo + 0.5 * (self.hi - self.lo)
        }
    }

    /// Does the interval contain `v`?
    #[inline]
    pub fn contains(self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }

    /// The smallest interval containing both.
    #[inline]
    pub fn hull(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// `{max(a, b)}` over both intervals (exact: no rounding involved).
    #[inline]
    pub fn max(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.max(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// `{min(a, b)}` over both intervals (exact).
    #[inline]
    pub fn min(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.min(o.hi),
        }
    }

    /// `{|a|}`.
    #[inline]
    pub fn abs(self) -> Interval {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Interval {
                lo: 0.0,
                hi: (-self.lo).max(self.hi),
            }
        }
    }

    /// `{sqrt(a)}` of the non-negative part (a negative part is dropped: the
    /// callers take square roots of quantities they have shown to be >= 0).
    #[inline]
    pub fn sqrt(self) -> Interval {
        let root = |v: f64, upward: bool| {
            let r = v.sqrt();
            if !r.is_finite() {
                return if upward { up(r) } else { down(r) };
            }
            // sign of v - r^2, exactly
            let e = (-r).mul_add(r, v);
            match (upward, e > 0.0, e < 0.0) {
                (true, true, _) => r.next_up(),
                (false, _, true) => r.next_down(),
                _ => r,
            }
        };
        let lo = if self.lo <= 0.0 {
            0.0
        } else {
            root(self.lo, false).max(0.0)
        };
        let hi = if self.hi <= 0.0 {
            0.0
        } else {
            root(self.hi, true)
        };
        Interval { lo, hi }
    }

    /// `{a^2}`.
    #[inline]
    pub fn sqr(self) -> Interval {
        let a = self.abs();
        Interval {
            lo: mul_dn(a.lo, a.lo).max(0.0),
            hi: mul_up(a.hi, a.hi),
        }
    }

    /// The positive part `{max(a, 0)}`.
    #[inline]
    pub fn pos(self) -> Interval {
        Interval {
            lo: self.lo.max(0.0),
            hi: self.hi.max(0.0),
        }
    }

    /// The negative part `{min(a, 0)}`.
    #[inline]
    pub fn neg_part(self) -> Interval {
        Interval {
            lo: self.lo.min(0.0),
            hi: self.hi.min(0.0),
        }
    }

    /// Is every point strictly below `v`?
    #[inline]
    pub fn certainly_lt(self, v: f64) -> bool {
        self.hi < v
    }

    /// Is every point strictly above `v`?
    #[inline]
    pub fn certainly_gt(self, v: f64) -> bool {
        self.lo > v
    }
}

impl Neg for Interval {
    type Output = Interval;
    #[inline]
    fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

impl Add for Interval {
    type Output = Interval;
    #[inline]
    fn add(self, o: Interval) -> Interval {
        Interval {
            lo: add_dn(self.lo, o.lo),
            hi: add_up(self.hi, o.hi),
        }
    }
}

impl Sub for Interval {
    type Output = Interval;
    #[inline]
    fn sub(self, o: Interval) -> Interval {
        Interval {
            lo: add_dn(self.lo, -o.hi),
            hi: add_up(self.hi, -o.lo),
        }
    }
}

impl Mul for Interval {
    type Output = Interval;
    #[inline]
    fn mul(self, o: Interval) -> Interval {
        let pairs = [
            (self.lo, o.lo),
            (self.lo, o.hi),
            (self.hi, o.lo),
            (self.hi, o.hi),
        ];
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for (a, b) in pairs {
            let (l, h) = (mul_dn(a, b), mul_up(a, b));
            if l.is_nan() || h.is_nan() {
                return Interval::ENTIRE;
            }
            lo = lo.min(l);
            hi = hi.max(h);
        }
        Interval { lo, hi }
    }
}

impl Div for Interval {
    type Output = Interval;
    /// `{a / b}`; the whole line when `b` contains zero.
    #[inline]
    fn div(self, o: Interval) -> Interval {
        if o.lo <= 0.0 && o.hi >= 0.0 {
            return Interval::ENTIRE;
        }
        let pairs = [
            (self.lo, o.lo),
            (self.lo, o.hi),
            (self.hi, o.lo),
            (self.hi, o.hi),
        ];
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for (a, b) in pairs {
            let (l, h) = (div_dn(a, b), div_up(a, b));
            if l.is_nan() || h.is_nan() {
                return Interval::ENTIRE;
            }
            lo = lo.min(l);
            hi = hi.max(h);
        }
        Interval { lo, hi }
    }
}

impl Add<f64> for Interval {
    type Output = Interval;
    #[inline]
    fn add(self, o: f64) -> Interval {
        self + Interval::point(o)
    }
}

impl Sub<f64> for Interval {
    type Output = Interval;
    #[inline]
    fn sub(self, o: f64) -> Interval {
        self - Interval::point(o)
    }
}

impl Mul<f64> for Interval {
    type Output = Interval;
    #[inline]
    fn mul(self, o: f64) -> Interval {
        self * Interval::point(o)
    }
}

impl Div<f64> for Interval {
    type Output = Interval;
    #[inline]
    fn div(self, o: f64) -> Interval {
        self / Interval::point(o)
    }
}

/// `Interval::point(v)`, short.
#[inline]
pub fn pt(v: f64) -> Interval {
    Interval::point(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encloses_inexact_results() {
        // 0.1 + 0.2 is not 0.3 in binary; the enclosure of the exact sum of
        // the two doubles must contain the double nearest to it and be tight.
        let s = pt(0.1) + pt(0.2);
        assert!(s.lo < s.hi);
        // exact results stay exact
        assert_eq!(pt(0.5) + pt(0.25), pt(0.75));
        assert_eq!(pt(0.3) - pt(0.3), pt(0.0));
        assert_eq!(pt(1.5) * pt(4.0), pt(6.0));
        assert_eq!(pt(3.0) / pt(4.0), pt(0.75));
        assert_eq!(pt(2.25).sqrt(), pt(1.5));
        // inexact ones are one ulp wide, around the exact value
        let q = pt(1.0) / pt(10.0);
        assert_eq!(q.hi, q.lo.next_up());
        assert!(s.contains(0.1 + 0.2));
        assert!(s.width() < 1e-15);
        // 1/3 is enclosed by its neighbours.
        let t = pt(1.0) / pt(3.0);
        assert!(t.lo <= 1.0 / 3.0 && 1.0 / 3.0 <= t.hi && t.lo < t.hi);
        // (1/3)*3 encloses 1
        assert!((t * 3.0).contains(1.0));
    }

    #[test]
    fn signs_and_division_by_zero() {
        let a = Interval::new(-2.0, 3.0);
        let b = Interval::new(-1.0, 4.0);
        let p = a * b;
        assert!(p.lo <= -8.0 && p.hi >= 12.0 && p.lo > -8.1 && p.hi < 12.1);
        assert_eq!(a / b, Interval::ENTIRE);
        let q = pt(1.0) / Interval::new(2.0, 4.0);
        assert!(q.lo <= 0.25 && q.hi >= 0.5);
        assert_eq!(a.abs().lo, 0.0);
        assert_eq!(a.abs().hi, 3.0);
        assert!((-a).contains(-3.0) && (-a).contains(2.0));
    }

    #[test]
    fn infinities_never_give_nan() {
        let inf = Interval::new(1.0, f64::INFINITY);
        let s = inf - inf;
        assert!(s.lo == f64::NEG_INFINITY && s.hi == f64::INFINITY);
        assert_eq!(pt(0.0) * inf, pt(0.0));
        let m = Interval::ENTIRE * pt(2.0);
        assert!(m.lo.is_infinite() && m.hi.is_infinite());
    }

    #[test]
    fn sqrt_and_sqr() {
        let s = pt(2.0).sqrt();
        assert!(
            s.lo <= std::f64::consts::SQRT_2 && std::f64::consts::SQRT_2 <= s.hi && s.lo < s.hi
        );
        let q = Interval::new(-3.0, 2.0).sqr();
        assert_eq!(q.lo, 0.0);
        assert!(q.hi >= 9.0 && q.hi < 9.0001);
    }
}
