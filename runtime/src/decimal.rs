//! Numbers as CSV text, byte for byte Rust's `Display` form (shortest
//! round-trip digits, never an exponent), written without `core::fmt`.
//!
//! A lockstep run formats ~130 000 rows in a few tenths of a second, on the
//! two cores its spinning processes occupy: `core::fmt`'s float formatting
//! was most of the recorders' time, and every microsecond of it stalled the
//! handshake. `zmij` finds the same shortest digits several times faster;
//! this module lays them out as `Display` does, so the files do not change.

/// Append `x` to `out` exactly as `write!(out, "{x}")` would.
#[inline]
pub fn push_f64(out: &mut String, x: f64) {
    if !x.is_finite() {
        out.push_str(if x.is_nan() {
            "NaN"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        });
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(x);
    // Most values' exact decimal is far longer than 19 digits (no tie is
    // possible) and zmij's text has neither exponent nor a zero fraction:
    // it is `Display`'s already.
    let exact = exact_digits(x);
    let b = s.as_bytes();
    if exact.is_none() && !b.contains(&b'e') && !s.ends_with(".0") {
        out.push_str(s);
        return;
    }
    let d = Digits::of(b);
    if exact == Some(d.n + 1) {
        // Midway between two shortest candidates, zmij and core pick
        // different ones: let core decide (rare: the value's exact decimal
        // is one digit longer than its shortest form and ends in 5).
        use std::fmt::Write as _;
        let _ = write!(out, "{x}");
        return;
    }
    d.write(out, x.is_sign_negative());
}

/// The significant digits of a number and where its decimal point goes.
struct Digits {
    /// The digits, the first and last nonzero.
    d: [u8; 24],
    /// How many.
    n: usize,
    /// The point's position counted in digits from the first (may be
    /// negative or past the last).
    point: i64,
}

impl Digits {
    /// Read zmij's "d.ddd", "ddd" or "d.ddde[+-]N" (sign dropped).
    fn of(s: &[u8]) -> Digits {
        let s = s.strip_prefix(b"-").unwrap_or(s);
        let (mantissa, exp) = match s.iter().rposition(|&c| c == b'e') {
            Some(i) => {
                let e = &s[i + 1..];
                let (neg, e) = match e.first() {
                    Some(b'-') => (true, &e[1..]),
                    Some(b'+') => (false, &e[1..]),
                    _ => (false, e),
                };
                let v = e
                    .iter()
                    .fold(0i64, |v, &c| v * 10 + i64::from(c.wrapping_sub(b'0')));
                (&s[..i], if neg { -v } else { v })
            }
            None => (s, 0),
        };
        let int_len = mantissa
            .iter()
            .position(|&c| c == b'.')
            .unwrap_or(mantissa.len());
        let mut d = [0u8; 24];
        let mut n = 0;
        let mut point = int_len as i64 + exp;
        for &c in mantissa.iter().filter(|&&c| c != b'.') {
            if n == 0 && c == b'0' {
                point -= 1;
            } else if n < d.len() {
                d[n] = c;
                n += 1;
            }
        }
        while n > 0 && d[n - 1] == b'0' {
            n -= 1;
        }
        Digits { d, n, point }
    }

    /// Write them in plain positional notation, as `Display` does.
    fn write(&self, out: &mut String, neg: bool) {
        if neg {
            out.push('-');
        }
        let digits =
            |out: &mut String, d: &[u8]| out.push_str(std::str::from_utf8(d).unwrap_or(""));
        let (d, n, point) = (&self.d[..self.n], self.n as i64, self.point);
        if n == 0 {
            out.push('0');
        } else if point <= 0 {
            out.push_str("0.");
            out.extend(std::iter::repeat_n('0', (-point) as usize));
            digits(out, d);
        } else if point >= n {
            digits(out, d);
            out.extend(std::iter::repeat_n('0', (point - n) as usize));
        } else {
            let (a, b) = d.split_at(point as usize);
            digits(out, a);
            out.push('.');
            digits(out, b);
        }
    }
}

/// The number of significant digits of `x`'s exact decimal value when it
/// has at most 19 (`None` for most values: a tie between two shortest
/// forms needs an exact value one digit longer than they are). Values past
/// 2^64 answer `Some(usize::MAX)`, so that they never take the fast path.
fn exact_digits(x: f64) -> Option<usize> {
    let bits = x.to_bits() & !(1u64 << 63);
    let (e, f) = ((bits >> 52) as i64, bits & ((1u64 << 52) - 1));
    let (mut m, mut q) = if e == 0 {
        (f, -1074)
    } else {
        (f | (1u64 << 52), e - 1075)
    };
    if m == 0 {
        return Some(1);
    }
    let tz = m.trailing_zeros();
    m >>= tz;
    q += i64::from(tz);
    let exact = if q >= 0 {
        if q > 10 {
            return Some(usize::MAX);
        }
        m << q
    } else {
        // m 2^q = m 5^-q / 10^-q: as many significant digits as m 5^-q.
        u32::try_from(-q)
            .ok()
            .and_then(|k| 5u64.checked_pow(k))
            .and_then(|p| p.checked_mul(m))?
    };
    let mut v = exact;
    while v % 10 == 0 {
        v /= 10;
    }
    Some(v.checked_ilog10().map_or(1, |l| l as usize + 1))
}

/// Append `n` to `out` exactly as `write!(out, "{n}")` would.
#[inline]
pub fn push_u64(out: &mut String, n: u64) {
    out.push_str(itoa::Buffer::new().format(n));
}

/// A CSV line under construction: fields separated by commas.
pub struct Line<'a> {
    out: &'a mut String,
    first: bool,
}

impl<'a> Line<'a> {
    /// Start a line at the end of `out`.
    #[inline]
    pub fn new(out: &'a mut String) -> Self {
        Line { out, first: true }
    }

    #[inline]
    fn sep(&mut self) {
        if !self.first {
            self.out.push(',');
        }
        self.first = false;
    }

    /// A float field.
    #[inline]
    pub fn f(&mut self, x: f64) -> &mut Self {
        self.sep();
        push_f64(self.out, x);
        self
    }

    /// An integer field.
    #[inline]
    pub fn u(&mut self, n: u64) -> &mut Self {
        self.sep();
        push_u64(self.out, n);
        self
    }

    /// A text field (written as it is: no quoting).
    #[inline]
    pub fn s(&mut self, s: &str) -> &mut Self {
        self.sep();
        self.out.push_str(s);
        self
    }

    /// End the line.
    #[inline]
    pub fn end(&mut self) {
        self.out.push('\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(x: f64) {
        let mut s = String::new();
        push_f64(&mut s, x);
        assert_eq!(s, format!("{x}"), "bits {:#018x}", x.to_bits());
    }

    #[test]
    fn floats_read_as_display_writes_them() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.000138,
            1e-5,
            1e-7,
            123456789.0,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1e23,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            -5e-324,
            0.1 + 0.2,
            2f64.powi(53),
            2f64.powi(-1074),
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            // A tie: ...562.25 is midway between ...562.2 and ...562.3.
            f64::from_bits(0x4317_9085_685d_83c9),
        ] {
            check(x);
        }
        for e in -330..330 {
            check(10f64.powi(e));
            check(1.5 * 10f64.powi(e));
            check(-(7.25 * 10f64.powi(e)));
        }
    }

    #[test]
    fn random_bit_patterns_read_as_display_writes_them() {
        // xorshift: every exponent and mantissa alike, subnormals included.
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..2_000_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            check(f64::from_bits(s));
            // And values of the magnitudes the records hold.
            check((s >> 11) as f64 * 2f64.powi(-60));
        }
    }

    #[test]
    fn integers_and_lines() {
        for n in [0u64, 1, 9, 10, 138, u64::MAX] {
            let mut s = String::new();
            push_u64(&mut s, n);
            assert_eq!(s, n.to_string());
        }
        let mut s = String::new();
        Line::new(&mut s).u(3).s("applied").f(0.5).f(-0.0).end();
        assert_eq!(s, "3,applied,0.5,-0\n");
    }
}
