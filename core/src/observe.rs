//! What the plant loop does at every plant step, whatever the plant: the
//! invariance watch of the sliding variable and the min/max envelope of the
//! trajectory. A device advances through its steps handing each one to a
//! [`StepObserver`], which tells it to stop when something needs the loop
//! (a trajectory point is ready, or a set was left).

use crate::invariance::InvarianceWatch;
use crate::plant::Tick;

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
