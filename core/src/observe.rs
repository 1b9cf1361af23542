//! What the plant loop does at every plant step, whatever the plant: the
//! invariance watch of the sliding variable and the min/max envelope of the
//! trajectory. A device advances through its steps handing each one to a
//! [`StepObserver`], which tells it to stop when something needs the loop
//! (a trajectory point is ready, or a set was left).

use crate::invariance::InvarianceWatch;
use crate::Tick;

/// One point of the decimated trajectory: the state at the end of a stride
/// of plant steps, with the stride's extremes so no peak is lost.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TrajectoryPoint {
    /// Time at the end of the stride.
    pub t: f64,
    /// State at the end of the stride.
    pub x: f64,
    /// Smallest state in the stride.
    pub x_min: f64,
    /// Largest state in the stride.
    pub x_max: f64,
    /// Command held at the end of the stride.
    pub u: f64,
}

impl TrajectoryPoint {
    /// The first trajectory point: the initial state.
    pub fn initial(x0: f64) -> Self {
        TrajectoryPoint {
            t: 0.0,
            x: x0,
            x_min: x0,
            x_max: x0,
            u: 0.0,
        }
    }
}

/// Min/max envelope decimation of the per-step trajectory: one point per
/// stride of plant steps, carrying the stride's extremes.
#[derive(Debug, Clone)]
pub struct Decimator {
    stride: u64,
    count: u64,
    lo: f64,
    hi: f64,
}

impl Decimator {
    /// A decimator giving about `points` points over `total_steps` steps.
    pub fn new(total_steps: u64, points: u64) -> Self {
        Decimator {
            stride: total_steps.div_ceil(points.max(1)).max(1),
            count: 0,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    /// Add one step's state; returns a point at the end of each stride.
    #[inline(always)]
    pub fn push(&mut self, t_of: impl FnOnce() -> f64, x: f64, u: f64) -> Option<TrajectoryPoint> {
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x);
        self.count += 1;
        if self.count == self.stride {
            Some(self.emit(t_of(), x, u))
        } else {
            None
        }
    }

    /// Steps until the next point (at least 1).
    #[inline(always)]
    pub fn room(&self) -> u64 {
        self.stride - self.count
    }

    /// Add `count` steps (at most [`Decimator::room`]) whose extremes are
    /// `lo`, `hi` and whose last state is `x`: the same as pushing them one
    /// by one.
    #[inline]
    pub fn push_block(
        &mut self,
        count: u64,
        lo: f64,
        hi: f64,
        t_of: impl FnOnce() -> f64,
        x: f64,
        u: f64,
    ) -> Option<TrajectoryPoint> {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
        self.count += count;
        if self.count == self.stride {
            Some(self.emit(t_of(), x, u))
        } else {
            None
        }
    }

    /// The point of a partial stride, if steps are pending.
    pub fn flush(&mut self, t: f64, x: f64, u: f64) -> Option<TrajectoryPoint> {
        (self.count > 0).then(|| self.emit(t, x, u))
    }

    fn emit(&mut self, t: f64, x: f64, u: f64) -> TrajectoryPoint {
        let p = TrajectoryPoint {
            t,
            x,
            x_min: self.lo,
            x_max: self.hi,
            u,
        };
        self.count = 0;
        self.lo = f64::INFINITY;
        self.hi = f64::NEG_INFINITY;
        p
    }
}

/// What happened to the sliding variable since the last publication of the
/// state: its extremes and the first step each set was left (what the wire
/// carries so that an observer reading only some states loses no excursion).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SincePublished {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// First step each level (`Level::ALL` order) was left, `u64::MAX` none.
    pub first_exit: [Tick; 3],
    /// The sliding variable at each first exit (0 none).
    pub exit_x: [f64; 3],
    /// Excursions of each level that started (saturating).
    pub exits: [u32; 3],
    /// Steps whose sliding variable was NaN or infinite (saturating).
    pub non_finite: u32,
}

impl SincePublished {
    fn empty() -> Self {
        SincePublished {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            first_exit: [u64::MAX; 3],
            exit_x: [0.0; 3],
            exits: [0; 3],
            non_finite: 0,
        }
    }
}

/// The per-step body of every plant loop.
#[derive(Debug, Clone)]
pub struct StepObserver {
    /// The invariance watch.
    pub watch: InvarianceWatch,
    dec: Decimator,
    h: f64,
    u: f64,
    point: Option<TrajectoryPoint>,
    left: u8,
    left_at: Tick,
    since: SincePublished,
    interval: SincePublished,
}

impl StepObserver {
    /// An observer for plant step `h`, keeping about `points` trajectory
    /// points over `total_steps`.
    pub fn new(watch: InvarianceWatch, h: f64, total_steps: u64, points: u64) -> Self {
        StepObserver {
            watch,
            dec: Decimator::new(total_steps, points),
            h,
            u: 0.0,
            point: None,
            left: 0,
            left_at: 0,
            since: SincePublished::empty(),
            interval: SincePublished::empty(),
        }
    }

    /// The command in force (recorded with trajectory points).
    #[inline]
    pub fn set_command(&mut self, u: f64) {
        self.u = u;
    }

    /// Observe the state `x` at tick `n`. Returns true when the loop must
    /// look ([`StepObserver::take_point`], [`StepObserver::take_left`])
    /// before the device goes on.
    #[inline(always)]
    pub fn observe(&mut self, n: Tick, x: f64) -> bool {
        let left = self.watch.observe(n, x);
        let h = self.h;
        if let Some(p) = self.dec.push(|| n as f64 * h, x, self.u) {
            self.point = Some(p);
        }
        self.since.min = self.since.min.min(x);
        self.since.max = self.since.max.max(x);
        self.interval.min = self.interval.min.min(x);
        self.interval.max = self.interval.max.max(x);
        if !x.is_finite() {
            self.since.non_finite = self.since.non_finite.saturating_add(1);
            self.interval.non_finite = self.interval.non_finite.saturating_add(1);
        }
        if left != 0 {
            self.left = left;
            self.left_at = n;
            for acc in [&mut self.since, &mut self.interval] {
                for (i, e) in acc.first_exit.iter_mut().enumerate() {
                    if left & (1 << i) != 0 && *e == u64::MAX {
                        *e = n;
                        acc.exit_x[i] = x;
                    }
                }
                for (i, c) in acc.exits.iter_mut().enumerate() {
                    if left & (1 << i) != 0 {
                        *c = c.saturating_add(1);
                    }
                }
            }
        }
        left != 0 || self.point.is_some()
    }

    /// Observe the states `xs[i]` of ticks `n0 + 1 + i`, with the same
    /// outcome as [`StepObserver::observe`] on each in turn: returns the
    /// index of the first step after which the loop must look (those
    /// after it are not observed), or `None`.
    ///
    /// Why a block: when every armed set is held with room and the states
    /// are finite, nothing but the extremes changes; they are taken in
    /// independent lanes (which vectorise), and a block that comes near a
    /// bound is watched step by step.
    #[inline]
    pub fn observe_block(&mut self, n0: Tick, xs: &[f64]) -> Option<usize> {
        let k = xs.len().min(self.dec.room() as usize);
        if let (Some(lim), true) = (self.watch.quiet_limit(), k > 0) {
            let (lo, hi, inside) = extremes(&xs[..k], lim);
            if inside {
                self.watch.take_quiet(lo.abs().max(hi.abs()));
                let h = self.h;
                let last = xs[k - 1];
                let p = self.dec.push_block(
                    k as u64,
                    lo,
                    hi,
                    || (n0 + k as u64) as f64 * h,
                    last,
                    self.u,
                );
                for acc in [&mut self.since, &mut self.interval] {
                    acc.min = acc.min.min(lo);
                    acc.max = acc.max.max(hi);
                }
                if p.is_some() {
                    self.point = p;
                    return Some(k - 1);
                }
                if k == xs.len() {
                    return None;
                }
            }
        }
        for (i, &x) in xs.iter().enumerate() {
            if self.observe(n0 + 1 + i as Tick, x) {
                return Some(i);
            }
        }
        None
    }

    /// What happened since the last call (the state is being published),
    /// the state `x` now included; starts over.
    #[inline]
    pub fn take_since_published(&mut self, x: f64) -> SincePublished {
        let mut s = core::mem::replace(&mut self.since, SincePublished::empty());
        s.min = s.min.min(x);
        s.max = s.max.max(x);
        s
    }

    /// The trajectory point that became ready, if any.
    #[inline]
    pub fn take_point(&mut self) -> Option<TrajectoryPoint> {
        self.point.take()
    }

    /// The levels (bit `i` for `Level::ALL[i]`) left at a step, and the
    /// step, if a set was left since the last call.
    #[inline]
    pub fn take_left(&mut self) -> Option<(u8, Tick)> {
        let l = core::mem::take(&mut self.left);
        (l != 0).then_some((l, self.left_at))
    }

    /// What happened since the last call (a command's interval closes);
    /// starts over. Empty extremes (`min > max`) when no step was observed.
    #[inline]
    pub fn take_interval(&mut self) -> SincePublished {
        core::mem::replace(&mut self.interval, SincePublished::empty())
    }

    /// The point of the partial last stride, at tick `n` with state `x`.
    pub fn flush(&mut self, n: Tick, x: f64) -> Option<TrajectoryPoint> {
        self.dec.flush(n as f64 * self.h, x, self.u)
    }
}

/// Lanes of the block reductions (independent chains the compiler keeps
/// in vector registers).
const LANES: usize = 4;

/// The smallest and largest of `xs` (not empty), and whether every one
/// is finite with `|x| < lim`.
#[inline]
fn extremes(xs: &[f64], lim: f64) -> (f64, f64, bool) {
    let mut lo = [f64::INFINITY; LANES];
    let mut hi = [f64::NEG_INFINITY; LANES];
    let mut out = [false; LANES];
    let mut take = |l: usize, x: f64| {
        lo[l] = if x < lo[l] { x } else { lo[l] };
        hi[l] = if x > hi[l] { x } else { hi[l] };
        // NaN compares false: it is outside.
        out[l] |= !(x.abs() < lim);
    };
    let chunks = xs.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for (l, &x) in c.iter().enumerate() {
            take(l, x);
        }
    }
    for &x in rest {
        take(0, x);
    }
    let lo = lo
        .iter()
        .fold(f64::INFINITY, |a, &b| if b < a { b } else { a });
    let hi = hi
        .iter()
        .fold(f64::NEG_INFINITY, |a, &b| if b > a { b } else { a });
    (lo, hi, !out.iter().any(|&o| o))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::Divisions;

    /// A block watched at once gives what watching its steps one by one
    /// gives: the same stops (a set left, a trajectory point), at the same
    /// steps, and the same watch, envelope and accounts afterwards, over
    /// states that wander in and out of every set, with NaN and infinity.
    #[test]
    fn a_block_is_watched_as_its_steps_are() {
        let d = Divisions::new(0.01, 5.0, 4.4);
        let new = || {
            let mut o = StepObserver::new(InvarianceWatch::new(0.01, Some(d)), 1e-6, 100_000, 700);
            o.watch.on_sample(0, 0.0, 0.001);
            o
        };
        let (mut a, mut b) = (new(), new());
        // A deterministic walk: long quiet stretches, then excursions.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut xs = [0.0; 100_000];
        let mut x = 0.001f64;
        for (i, v) in xs.iter_mut().enumerate() {
            let phase = (i / 5000) % 4;
            let amp = [0.002, 0.0085, 0.0101, 0.0003][phase];
            x = (x + (next() - 0.5) * 4e-4).clamp(-amp, amp);
            *v = match i {
                77_777 => f64::NAN,
                88_888 => f64::INFINITY,
                _ => x,
            };
        }
        let mut stops_a = StopLog::default();
        let mut stops_b = StopLog::default();
        for (n, &x) in xs.iter().enumerate() {
            if a.observe(n as Tick + 1, x) {
                stops_a.push(n as Tick + 1, a.take_left(), a.take_point());
            }
        }
        let mut n = 0usize;
        while n < xs.len() {
            let len = (xs.len() - n).min(1 + (next() * 600.0) as usize);
            match b.observe_block(n as Tick, &xs[n..n + len]) {
                Some(i) => {
                    n += i + 1;
                    stops_b.push(n as Tick, b.take_left(), b.take_point());
                }
                None => n += len,
            }
        }
        assert!(stops_a.count > 100 && stops_a.lefts > 10, "{stops_a:?}");
        assert_eq!(stops_a, stops_b);
        assert_eq!(a.watch.max_abs_x, b.watch.max_abs_x);
        assert_eq!(a.watch.non_finite_steps, b.watch.non_finite_steps);
        for (la, lb) in a.watch.levels().iter().zip(b.watch.levels()) {
            assert_eq!(la, lb);
        }
        assert_eq!(a.take_interval(), b.take_interval());
        assert_eq!(a.take_since_published(0.0), b.take_since_published(0.0));
    }

    /// The stops of an observer, folded into a few numbers (no allocation
    /// in the core).
    #[derive(Debug, Default, PartialEq)]
    struct StopLog {
        count: u64,
        lefts: u64,
        hash: u64,
    }

    impl StopLog {
        fn push(&mut self, n: Tick, left: Option<(u8, Tick)>, p: Option<TrajectoryPoint>) {
            self.count += 1;
            let mut v = n;
            if let Some((l, at)) = left {
                self.lefts += 1;
                v = v
                    .wrapping_mul(31)
                    .wrapping_add(u64::from(l) * 1_000_003 + at);
            }
            if let Some(p) = p {
                v = v.wrapping_mul(31)
                    ^ p.x.to_bits()
                    ^ p.x_min.to_bits().rotate_left(7)
                    ^ p.x_max.to_bits().rotate_left(13)
                    ^ p.t.to_bits().rotate_left(19);
            }
            self.hash = self.hash.wrapping_mul(0x100_0000_01b3).wrapping_add(v);
        }
    }
}
