//! Timing with input delay: the verdict for a contract box, the largest
//! delay for a given period, the verified region of the (period, delay)
//! plane, and the zero-delay limit for initial states other than all of
//! Div 3 u Div 4. All from the partition of [`crate::pairs`], with the
//! witnesses of [`crate::witness`] as the other side of each bracket.

use crate::limit::{AtLimit, Limit, Method};
use crate::pairs::{self, Grid, Obstacle, Resolution};
use crate::problem::{Problem, Set, TimingBox, VerifyError};
use crate::witness::{self, Witness};

/// The verdict of one set for one timing box.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "verdict", rename_all = "snake_case"))]
pub enum Verdict {
    /// Kept by every admissible plant, for every timing in the box (varying
    /// from sample to sample), from every initial state.
    Verified,
    /// Left by an admissible plant at a timing of the box.
    NotVerified {
        /// The exit.
        witness: Witness,
    },
    /// Neither shown: the timing lies in the gap between what the partition
    /// verifies and what a witness shows.
    Undecided {
        /// What the partition could not exclude.
        reason: String,
    },
}

impl Verdict {
    /// Is it [`Verdict::Verified`]?
    pub fn is_verified(&self) -> bool {
        matches!(self, Verdict::Verified)
    }

    /// Is it [`Verdict::NotVerified`]?
    pub fn is_not_verified(&self) -> bool {
        matches!(self, Verdict::NotVerified { .. })
    }
}

/// The verdicts for one box, per set in [`Set::ALL`] order.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct BoxReport {
    /// The box.
    pub timing: TimingBox,
    /// `(set, verdict)` in [`Set::ALL`] order.
    pub verdicts: [(Set, Verdict); 3],
    /// Cells of the partition.
    pub cells: usize,
    /// The cone slope `K` used at the Div 4 corner, if any.
    pub cone: Option<f64>,
}

impl BoxReport {
    /// The verdict of `set`.
    pub fn verdict(&self, set: Set) -> &Verdict {
        &self.verdicts[set.index()].1
    }
}

/// Samples simulated per witness trajectory.
const WITNESS_SAMPLES: u64 = 1500;

/// Verify a contract box: every timing in it, varying per sample, for every
/// admissible plant and initial state of the problem.
pub fn verify_box(
    problem: &Problem,
    timing: &TimingBox,
    res: Resolution,
) -> Result<BoxReport, VerifyError> {
    problem.validate()?;
    let tb = TimingBox::new(
        timing.period_min,
        timing.period_max,
        timing.delay_min,
        timing.delay_max,
    )?;
    let grid = Grid::new(problem, res);
    Ok(verify_on(problem, &grid, &tb))
}

fn verify_on(p: &Problem, grid: &Grid, tb: &TimingBox) -> BoxReport {
    let out = pairs::run(p, grid, tb);
    let mut found: [Option<Witness>; 3] = [None, None, None];
    if out.obstacles.iter().any(|o| o.is_some()) {
        for (t, d) in tb.corners() {
            for ((f, o), set) in found.iter_mut().zip(&out.obstacles).zip(Set::ALL) {
                if f.is_none() && o.is_some() {
                    *f = witness_at(p, grid, t, d, set);
                }
            }
        }
    }
    let verdicts = core::array::from_fn(|s| {
        let set = Set::ALL[s];
        let v = match (&out.obstacles[s], found[s].take()) {
            (None, _) => Verdict::Verified,
            (Some(_), Some(w)) => Verdict::NotVerified { witness: w },
            (Some(o), None) => Verdict::Undecided {
                reason: describe(o),
            },
        };
        (set, v)
    });
    BoxReport {
        timing: *tb,
        verdicts,
        cells: out.cells,
        cone: out.cone,
    }
}

fn describe(o: &Obstacle) -> String {
    match o {
        Obstacle::Exit { x, prev, up, .. } => format!(
            "the partition cannot exclude an exit {} from x_k in [{:.9e}, {:.9e}] with x_(k-1) in {}",
            if *up { "upward" } else { "downward" },
            x.0,
            x.1,
            match prev {
                Some((a, b)) => format!("[{a:.9e}, {b:.9e}]"),
                None => "the initial history (u_safe)".into(),
            }
        ),
        Obstacle::NoCone { a, c } => format!(
            "no cone at the Div 4 corner for the box's largest timing (a = {a:.6}, c = {c:.6}: a <= 0 or a^2 < 4c)"
        ),
        Obstacle::ConeEntry { x, ratio, k } => format!(
            "a pair enters the Div 4 corner strip from x_(k-1) in [{:.9e}, {:.9e}] with e_(k-1)/e_k up to {ratio:.4} > K = {k:.4}",
            x.0, x.1
        ),
        Obstacle::BarrierFirst => "the barrier may be left first (outside it Assumption 3 does not bound the plant)".into(),
    }
}

/// Verdicts at constant timings `(period, d)`, cached per `d`.
struct Prober<'a> {
    p: &'a Problem,
    grid: Grid,
    period: f64,
}

impl Prober<'_> {
    /// Verified for every delay in `[d0, d1]`, varying per sample?
    fn verified_box(&self, d0: f64, d1: f64, set: Set) -> bool {
        let tb = TimingBox {
            period_min: self.period,
            period_max: self.period,
            delay_min: d0,
            delay_max: d1,
        };
        pairs::run(self.p, &self.grid, &tb).obstacles[set.index()].is_none()
    }

    /// Verified at the constant delay `d`?
    fn verified(&self, d: f64, set: Set) -> bool {
        self.verified_box(d, d, set)
    }

    /// The largest `D <= d` such that `[0, D]` is covered by verified
    /// boxes `[d_i, d_{i+1}]` (each varying per sample within it): then
    /// every constant delay up to `D` is verified, without assuming that
    /// the verified delays form an interval.
    fn covered(&self, d: f64, set: Set) -> f64 {
        let mut lo = 0.0;
        let pieces = COVER;
        let mut i = 0;
        while i < pieces {
            let a = d * i as f64 / pieces as f64;
            let b = d * (i + 1) as f64 / pieces as f64;
            if self.verified_box(a, b, set) {
                lo = b;
                i += 1;
                continue;
            }
            // split the failing piece a few times before giving up
            let (mut x, mut y) = (a, b);
            for _ in 0..6 {
                let m = 0.5 * (x + y);
                if self.verified_box(x, m, set) {
                    lo = m;
                    x = m;
                } else {
                    y = m;
                }
            }
            return lo;
        }
        lo
    }

    fn witness(&self, d: f64, set: Set) -> Option<Witness> {
        witness_at(self.p, &self.grid, self.period, d, set)
    }
}

/// A witness that `set` is left at the constant timing `(period, delay)`:
/// the corner theorem, a real trajectory along the partition's path to an
/// exit, or the adversary's search.
fn witness_at(p: &Problem, grid: &Grid, period: f64, delay: f64, set: Set) -> Option<Witness> {
    if set == Set::FinalSet {
        if let Some(w) = witness::corner(p, period, delay) {
            // the constant worst plant itself, when its exit is large
            // enough for double precision
            if let Witness::Corner { x0, push, .. } = &w {
                let pol = if *push == crate::adversary::Push::Up {
                    crate::adversary::Policy::Up
                } else {
                    crate::adversary::Policy::Down
                };
                let plan = witness::Plan::Policy(pol);
                if let Some(t) =
                    witness::simulate(p, &plan, *x0, period, delay, WITNESS_SAMPLES)[0].clone()
                {
                    return Some(Witness::Trajectory(t));
                }
            }
            return Some(w);
        }
    }
    let tb = TimingBox {
        period_min: period,
        period_max: period,
        delay_min: delay,
        delay_max: delay,
    };
    let out = pairs::run(p, grid, &tb);
    if let Some(path) = &out.paths[set.index()] {
        if let Some(t) = witness::follow(p, set.index(), period, delay, path) {
            return Some(Witness::Trajectory(t));
        }
    }
    // verified at this point: no exit to find
    out.obstacles[set.index()].as_ref()?;
    let mut wanted = [false; 3];
    wanted[set.index()] = true;
    witness::search(p, period, delay, WITNESS_SAMPLES, wanted)[set.index()]
        .clone()
        .map(Witness::Trajectory)
}

/// Bisection steps (each halves the bracket).
const STEPS: usize = 22;
/// Bisection steps for the witness side (each costs a search).
const WITNESS_STEPS: usize = 10;
/// Boxes covering `[0, D]` to certify every constant delay up to `D`.
const COVER: usize = 32;

/// The largest constant delay for `period` that keeps `set` (a bracket:
/// every constant delay in `[0, lower]` is verified, by boxes that each let
/// the delay vary per sample over a thirty-second of it; `upper` is left by
/// a witness at that constant delay). For delays varying per sample over
/// all of `[0, D]` use [`verify_box`] (a smaller limit in general: the
/// jitter is then part of the adversary).
///
/// Delays are supported up to the period; when `D = period` is verified the
/// upper end is `inf`. When even `D = 0` is not verified, `lower = 0` and
/// `at_limit` is `Left` if a witness leaves at `D = 0`.
pub fn delay_limit(
    problem: &Problem,
    period: f64,
    set: Set,
    res: Resolution,
) -> Result<Limit, VerifyError> {
    problem.validate()?;
    TimingBox::point(period, 0.0)?;
    let pr = Prober {
        p: problem,
        grid: Grid::new(problem, res),
        period,
    };
    Ok(delay_limit_on(&pr, set))
}

fn delay_limit_on(pr: &Prober, set: Set) -> Limit {
    let period = pr.period;
    let cells = pr.grid.cells();
    let lim = |lower: f64, upper: f64, at: AtLimit, binding: String| Limit {
        set,
        value: lower,
        lower,
        upper,
        at_limit: at,
        method: Method::Partition { cells },
        binding,
    };
    if !pr.verified(0.0, set) {
        let w = pr.witness(0.0, set);
        return lim(
            0.0,
            if w.is_some() { 0.0 } else { f64::INFINITY },
            if w.is_some() {
                AtLimit::Left
            } else {
                AtLimit::Unknown
            },
            match w {
                Some(_) => "the period alone (zero delay) already leaves the set".into(),
                None => "zero delay is not verified, and no witness was found".into(),
            },
        );
    }
    // Bisection on the constant delay proposes a limit; covering [0, D]
    // by small verified boxes certifies it.
    let (mut lo, mut hi) = (0.0, period);
    if pr.verified(period, set) {
        lo = period;
    } else {
        for _ in 0..STEPS {
            let mid = 0.5 * (lo + hi);
            if pr.verified(mid, set) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    let lo = pr.covered(lo, set);
    if lo == period {
        return lim(
            period,
            f64::INFINITY,
            AtLimit::Unknown,
            "verified up to the largest supported delay, the period".into(),
        );
    }
    let (upper, binding) = witness_above(lo, period, |d| pr.witness(d, set));
    lim(lo, upper, AtLimit::Unknown, binding)
}

/// [`delay_limit`] for the three sets.
pub fn delay_limits(
    problem: &Problem,
    period: f64,
    res: Resolution,
) -> Result<[Limit; 3], VerifyError> {
    problem.validate()?;
    TimingBox::point(period, 0.0)?;
    let pr = Prober {
        p: problem,
        grid: Grid::new(problem, res),
        period,
    };
    Ok(core::array::from_fn(|s| delay_limit_on(&pr, Set::ALL[s])))
}

/// One period of the verified region: the largest delay per set.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct RegionPoint {
    /// The period.
    pub period: f64,
    /// The largest delay per set, in [`Set::ALL`] order.
    pub delay: [Limit; 3],
}

/// The verified region in the (period, delay) plane: for each period of a
/// grid, the boundary `D_max(T)` per set (below `lower`: verified; above
/// `upper`: left).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Region {
    /// The periods, increasing.
    pub points: Vec<RegionPoint>,
}

/// The verified region on the given periods.
pub fn region(problem: &Problem, periods: &[f64], res: Resolution) -> Result<Region, VerifyError> {
    problem.validate()?;
    let grid = Grid::new(problem, res);
    let mut ps: Vec<f64> = periods.to_vec();
    ps.sort_by(f64::total_cmp);
    let mut points = Vec::with_capacity(ps.len());
    // The grid does not depend on the timing: share it.
    let mut pr = Prober {
        p: problem,
        grid,
        period: 0.0,
    };
    for t in ps {
        TimingBox::point(t, 0.0)?;
        pr.period = t;
        points.push(RegionPoint {
            period: t,
            delay: core::array::from_fn(|s| delay_limit_on(&pr, Set::ALL[s])),
        });
    }
    Ok(Region { points })
}

/// The zero-delay period limit by the partition (any initial states).
pub(crate) fn period_limit_partition(
    p: &Problem,
    set: Set,
    res: Resolution,
) -> Result<Limit, VerifyError> {
    let grid = Grid::new(p, res);
    let cells = grid.cells();
    // Verified for every period in [t 2^-40, t], varying per sample: with
    // zero delay each step's segment is a sub-segment of the longest one,
    // so this is no harder than the constant period t, and it certifies
    // every shorter period too (no monotonicity assumed).
    let verified = |t: f64| {
        let tb = TimingBox {
            period_min: t * 2f64.powi(-40),
            period_max: t,
            delay_min: 0.0,
            delay_max: 0.0,
        };
        pairs::run(p, &grid, &tb).obstacles[set.index()].is_none()
    };
    let witness = |t: f64| witness_at(p, &grid, t, 0.0, set);
    let lim = |lower: f64, upper: f64, binding: String| Limit {
        set,
        value: lower,
        lower,
        upper,
        at_limit: AtLimit::Unknown,
        method: Method::Partition { cells },
        binding,
    };
    // Bracket: from a quarter of tau*, halving or doubling.
    let mut lo = tauguard_core::theory::tau_star(p.eps, p.c1, p.g2) * 0.25;
    let mut guard = 0;
    while !verified(lo) {
        lo *= 0.5;
        guard += 1;
        if guard > 60 {
            return Ok(lim(0.0, lo, "no period verified".into()));
        }
    }
    let mut hi = lo * 2.0;
    guard = 0;
    while verified(hi) {
        lo = hi;
        hi *= 2.0;
        guard += 1;
        if guard > 60 {
            return Ok(lim(
                lo,
                f64::INFINITY,
                "every period tried is verified".into(),
            ));
        }
    }
    for _ in 0..STEPS {
        let mid = 0.5 * (lo + hi);
        if verified(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (upper, binding) = witness_above(lo, f64::INFINITY, witness);
    Ok(lim(lo, upper, binding))
}

/// The smallest timing above the verified `lo` (up to `cap`) at which a
/// witness leaves: geometric steps up, then bisection. `(inf, ...)` when
/// none is found.
fn witness_above(lo: f64, cap: f64, witness: impl Fn(f64) -> Option<Witness>) -> (f64, String) {
    let mut found: Option<(f64, Witness)> = None;
    let mut wlo = lo;
    let tries: Vec<f64> = if lo > 0.0 {
        [1e-5, 1e-4, 1e-3, 4e-3, 1.6e-2, 6.4e-2, 0.25, 1.0, 3.0, 15.0]
            .iter()
            .map(|f| (lo * (1.0 + f)).min(cap))
            .chain(cap.is_finite().then_some(cap))
            .collect()
    } else {
        // nothing verified above zero: come down from the cap
        (0..24).rev().map(|k| cap / 4f64.powi(k)).collect()
    };
    for d in tries {
        if d <= wlo {
            continue;
        }
        if let Some(w) = witness(d) {
            found = Some((d, w));
            break;
        }
        wlo = d;
    }
    let Some((mut whi, mut w)) = found else {
        return (f64::INFINITY, "no witness found".into());
    };
    for _ in 0..WITNESS_STEPS {
        let mid = 0.5 * (wlo + whi);
        if mid <= wlo || mid >= whi {
            break;
        }
        match witness(mid) {
            Some(x) => {
                whi = mid;
                w = x;
            }
            None => wlo = mid,
        }
    }
    (whi, describe_witness(&w))
}

fn describe_witness(w: &Witness) -> String {
    match w {
        Witness::Corner { .. } => {
            "the Div 4 corner: sqrt(T) + sqrt(D) reaches sqrt(eps/(g2 (1+dbar)^2)) (corner theorem)"
                .into()
        }
        Witness::Trajectory(t) => format!(
            "the adversary ({}) from x0 = {:.6e} leaves at sample {}",
            match &t.plan {
                crate::witness::Plan::Policy(p) => format!("{p:?}"),
                crate::witness::Plan::Schedule(_) => "scheduled".into(),
            },
            t.x0,
            t.sample
        ),
    }
}
