//! The Euler kernel of the simulated plant: within a segment of constant
//! `u` the update is linear in `u`, `x_n = x_s + (B_n + u A_n)`, with `A`
//! and `B` the running sums of `h g` and `h g delta` since the segment's
//! start `x_s`.
//!
//! Why: the sums do not depend on `u` or `x`. In a hold announced ahead
//! (the engine, `sim`, the lockstep plant) a chunk's sums are taken before
//! `u` is known ([`prefix_sums`]), its states are then independent
//! expressions ([`ChunkSegment`]) and the per-step watch runs over the
//! block at once ([`crate::observe::StepObserver::observe_block`]). Step by
//! step (the realtime plant and the replay of its runs) the same sums run
//! as they go ([`EulerSegment`]). Each way always evaluates the same
//! expressions in the same order, so the runs of one way are bit for bit
//! the same; the two ways agree to rounding.

/// One segment of constant command: its start state, its command and the
/// running sums since its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerSegment {
    x_s: f64,
    u: f64,
    a: f64,
    b: f64,
}

impl EulerSegment {
    /// A segment starting at state `x` with command `u`.
    #[inline]
    pub fn start(x: f64, u: f64) -> Self {
        EulerSegment {
            x_s: x,
            u,
            a: 0.0,
            b: 0.0,
        }
    }

    /// Whether this segment's command is `u` (bit for bit: a command that
    /// changes starts a new segment).
    #[inline(always)]
    pub fn holds(&self, u: f64) -> bool {
        self.u.to_bits() == u.to_bits()
    }

    /// The forcing of one step, `(h g, h g delta)`, from `g` and `delta`.
    #[inline(always)]
    pub fn forcing(h: f64, g: f64, d: f64) -> (f64, f64) {
        let hg = h * g;
        (hg, hg * d)
    }

    /// One step with forcing `(hg, hgd)`; returns the new state.
    #[inline(always)]
    pub fn step(&mut self, hg: f64, hgd: f64) -> f64 {
        self.a += hg;
        self.b += hgd;
        self.x_s + (self.b + self.u * self.a)
    }
}

/// The running sums of a chunk of forcings, in place: `v[j]` becomes
/// `v[0] + ... + v[j]`, scanned in four contiguous parts at once (the last
/// one takes the remainder), each part then carried by the totals before
/// it.
///
/// Why parts: one running sum is a chain of dependent additions (four
/// cycles each here); four independent chains overlap. The order of the
/// additions is this function's, the same wherever a chunk is summed.
#[inline]
pub fn prefix_sums(v: &mut [f64]) {
    let part = v.len() / 4;
    let (p0, rest) = v.split_at_mut(part);
    let (p1, rest) = rest.split_at_mut(part);
    let (p2, p3) = rest.split_at_mut(part);
    let (mut a0, mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..part {
        a0 += p0[i];
        p0[i] = a0;
        a1 += p1[i];
        p1[i] = a1;
        a2 += p2[i];
        p2[i] = a2;
        a3 += p3[i];
        p3[i] = a3;
    }
    for x in &mut p3[part..] {
        a3 += *x;
        *x = a3;
    }
    let mut carry = a0;
    p1.iter_mut().for_each(|x| *x += carry);
    carry += a1;
    p2.iter_mut().for_each(|x| *x += carry);
    carry += a2;
    p3.iter_mut().for_each(|x| *x += carry);
}

/// A segment of constant command inside a chunk of prefix sums `A`, `B`
/// ([`prefix_sums`] of `h g` and `h g delta`): `x_j = x_s + ((B_j - B_s) +
/// u (A_j - A_s))`, with `A_s`, `B_s` the sums before its first step.
/// A segment starts at each chunk and where the command changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChunkSegment {
    x_s: f64,
    u: f64,
    a_s: f64,
    b_s: f64,
}

impl ChunkSegment {
    /// A segment starting at state `x` with command `u` before step `j` of
    /// a chunk whose sums are `a`, `b`.
    #[inline]
    pub fn start(x: f64, u: f64, j: usize, a: &[f64], b: &[f64]) -> Self {
        let (a_s, b_s) = if j == 0 {
            (0.0, 0.0)
        } else {
            (a[j - 1], b[j - 1])
        };
        ChunkSegment {
            x_s: x,
            u,
            a_s,
            b_s,
        }
    }

    /// Whether this segment's command is `u`, bit for bit.
    #[inline(always)]
    pub fn holds(&self, u: f64) -> bool {
        self.u.to_bits() == u.to_bits()
    }

    /// The states of the steps whose sums are `a[i]`, `b[i]` into `x[i]`,
    /// independent of each other.
    #[inline]
    pub fn states(&self, a: &[f64], b: &[f64], x: &mut [f64]) {
        let n = a.len();
        let (b, x) = (&b[..n], &mut x[..n]);
        let (x_s, u, a_s, b_s) = (self.x_s, self.u, self.a_s, self.b_s);
        for i in 0..n {
            x[i] = x_s + ((b[i] - b_s) + u * (a[i] - a_s));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_sums_are_running_sums_for_every_length() {
        for n in [0usize, 1, 2, 3, 4, 5, 7, 138, 512, 513] {
            let v: [f64; 600] = core::array::from_fn(|i| 1e-6 * (1.0 + (i % 7) as f64 * 0.1));
            let mut p = [0.0; 600];
            p[..n].copy_from_slice(&v[..n]);
            prefix_sums(&mut p[..n]);
            let mut run = 0.0;
            for j in 0..n {
                run += v[j];
                assert!(
                    (p[j] - run).abs() <= 1e-13 * run,
                    "n={n} j={j}: {} vs {run}",
                    p[j]
                );
            }
        }
    }

    #[test]
    fn a_chunk_segment_is_the_euler_update() {
        // x += h g (delta + u) step by step, against the sums of the chunk,
        // with the command changing at step 50 (a second segment).
        let h = 1e-6;
        let g: [f64; 138] = core::array::from_fn(|i| 1.0 + 0.5 * ((i / 40) % 2) as f64);
        let d: [f64; 138] = core::array::from_fn(|i| 4.4 * (i as f64 * 0.03).cos());
        let mut a: [f64; 138] = core::array::from_fn(|i| h * g[i]);
        let mut b: [f64; 138] = core::array::from_fn(|i| a[i] * d[i]);
        prefix_sums(&mut a);
        prefix_sums(&mut b);
        let mut x = 0.003;
        let mut xs = [0.0; 138];
        let first = ChunkSegment::start(x, 2.0, 0, &a, &b);
        first.states(&a[..50], &b[..50], &mut xs[..50]);
        let second = ChunkSegment::start(xs[49], -1.5, 50, &a, &b);
        second.states(&a[50..], &b[50..], &mut xs[50..]);
        assert!(first.holds(2.0) && !first.holds(-1.5));
        for j in 0..138 {
            let u = if j < 50 { 2.0 } else { -1.5 };
            x += h * (g[j] * (d[j] + u));
            assert!((x - xs[j]).abs() <= 1e-15, "step {j}: {x} vs {}", xs[j]);
        }
    }

    #[test]
    fn the_segment_agrees_with_the_stepwise_euler_update() {
        // x += h g (delta + u), step by step, against the linear form.
        let (h, u) = (1e-6, 3.1);
        let mut x = 0.02;
        let mut seg = EulerSegment::start(x, u);
        let mut y = x;
        for i in 0..100_000 {
            let (g, d) = (
                1.0 + 0.5 * ((i / 700) % 2) as f64,
                4.4 * (i as f64 * 1e-4).cos(),
            );
            x += h * (g * (d + u));
            let (hg, hgd) = EulerSegment::forcing(h, g, d);
            y = seg.step(hg, hgd);
        }
        assert!((x - y).abs() <= 1e-12 * x.abs().max(1e-3), "{x} vs {y}");
        assert!(seg.holds(3.1) && !seg.holds(3.1000000000000005));
    }
}
