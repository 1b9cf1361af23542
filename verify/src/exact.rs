//! Exact signs of small sums of products of doubles (error-free
//! transformations and Shewchuk's expansions), for the structural decisions
//! that must not be left to rounding, such as "is the linear law's fixed
//! point `dbar/k` exactly on the Div 4 boundary" (the paper's own `k`
//! places its saturation point exactly on the Div 3 u Div 4 boundary).
//!
//! Overflow and underflow of the partial products are not handled: the
//! callers pass the problem's parameters, which are moderate numbers.

/// `a + b = s + e` exactly (Knuth).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// `a * b = p + e` exactly (one fused multiply-add).
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// Add `b` to the expansion `e` (Shewchuk's Grow-Expansion, zero components
/// dropped): the result is exact, non-overlapping, increasing in magnitude.
fn grow(e: &mut Vec<f64>, b: f64) {
    let mut q = b;
    let mut out = Vec::with_capacity(e.len() + 1);
    for &x in e.iter() {
        let (s, err) = two_sum(q, x);
        if err != 0.0 {
            out.push(err);
        }
        q = s;
    }
    if q != 0.0 || out.is_empty() {
        out.push(q);
    }
    *e = out;
}

/// The expansion of a product of factors.
fn product(factors: &[f64]) -> Vec<f64> {
    let mut e = vec![1.0];
    for &f in factors {
        let mut r = Vec::new();
        for &x in &e {
            let (p, err) = two_prod(x, f);
            grow(&mut r, err);
            grow(&mut r, p);
        }
        e = r;
    }
    e
}

/// The exact sign (-1, 0, 1) of `sum(prod(pos_i)) - sum(prod(neg_j))`.
pub(crate) fn sign_of(pos: &[&[f64]], neg: &[&[f64]]) -> i32 {
    let mut total = vec![0.0];
    for t in pos {
        for x in product(t) {
            grow(&mut total, x);
        }
    }
    for t in neg {
        for x in product(t) {
            grow(&mut total, -x);
        }
    }
    match total.iter().rev().find(|v| **v != 0.0) {
        Some(v) if *v > 0.0 => 1,
        Some(_) => -1,
        None => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_ties_and_near_ties() {
        // 0.5 * 17 = 7.5 + 1 exactly
        assert_eq!(sign_of(&[&[0.5, 17.0]], &[&[7.5], &[1.0]]), 0);
        // The double 0.1 is 0.1000000000000000055..., times 3 is
        // 0.3000000000000000166...; the double 0.3 is 0.2999999999999999888...
        assert_eq!(sign_of(&[&[0.1, 3.0]], &[&[0.3]]), 1);
        // a product of three: 0.01 * 5 * 2 vs 0.1
        assert_eq!(sign_of(&[&[0.25, 4.0, 3.0]], &[&[3.0]]), 0);
        assert_eq!(sign_of(&[&[1e-20]], &[]), 1);
        assert_eq!(sign_of(&[], &[&[1e-20]]), -1);
        // 1 + 1e-30 - 1 > 0 although 1 + 1e-30 rounds to 1
        assert_eq!(sign_of(&[&[1.0], &[1e-30]], &[&[1.0]]), 1);
    }
}
