//! The reachable pairs `(x_{k-1}, x_k)` of the delayed loop, over-approximated
//! on a partition of the state with interval arithmetic, for one timing box;
//! and the cone argument at the Div 4 corner, where BFA's fixed point sits on
//! the boundary and no partition can decide.
//!
//! With delay `D <= T` the interval `[t_k, t_k + D)` is driven by
//! `u_{k-1} = kappa(x_{k-1})` and `[t_k + D, t_{k+1})` by `u_k = kappa(x_k)`;
//! each sub-interval's reachable states are a segment, so
//! `x_{k+1} in x_k + D [rmin(u_{k-1}), rmax(u_{k-1})] + (T-D) [rmin(u_k), rmax(u_k)]`
//! and the extremes of the path are at `t_k`, `t_k + D` and `t_{k+1}`. Both
//! ends are monotone in `x_{k-1}` (every law is non-increasing, the rates
//! non-decreasing in `u`), so for each cell of `x_k` only the smallest and
//! largest `x_{k-1}` matter: the abstraction keeps, per cell (and per band
//! of `x_{k-1}`, [`Resolution::bands`]), whether it is reachable and the
//! hull `[L, U]` of the cells its predecessors lie in.
//! A fixpoint over the cells is an over-approximation of every reachable
//! pair, for every timing in the box, varying from sample to sample.
//!
//! **The corner.** For BFA (and BFSAT) `rmax(kappa(x)) = alpha e/(1 + beta e)`
//! with `e = b4 - x`, `b4 = dbar/(1+dbar) eps`, `alpha = g2 (1+dbar)^2/eps`:
//! the Div 4 boundary is a fixed point where the rate vanishes, trajectories
//! converge to it, and a cell touching it always seems to leave (its image
//! reaches `b4 + D alpha h`). What decides is the ratio `e_{k-1}/e_k` near the
//! corner. With `a = 1 - (T-D) alpha`, `c = D alpha` and `K` in `[kappa_-,
//! kappa_+]`, the roots of `c K^2 - a K + 1 = 0`, the cone
//! `{e_{k-1} <= K e_k}` is invariant in the strip `0 < e < delta` (since
//! `e_{k+1} >= e_k - D alpha e_{k-1} - (T-D) alpha e_k >= e_k (a - cK) >=
//! e_k/K`) and keeps both the end of the delay phase (`e (1 - cK) > 0`) and
//! the next sample inside. So Div 4 is verified near its boundary if every
//! pair that enters the strip from outside it is in the cone; that is what
//! is checked. When `a <= 0` or `a^2 < 4c` (equivalently `sqrt(T) + sqrt(D) >
//! sqrt(eps/(g2 (1+dbar)^2))`) no cone exists and the constant worst plant
//! leaves (see [`crate::witness`]).

use crate::interval::{pt, Interval};
use crate::problem::{Problem, Set, TimingBox};

/// How finely the state is partitioned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Resolution {
    /// Uniform cells across the barrier `[-eps, eps]` (special points such
    /// as the set bounds are added as further breakpoints).
    pub cells: usize,
    /// Width of the corner strip at the Div 4 boundary, in cells.
    pub strip_cells: usize,
    /// Bands of the previous sample: per cell of `x_k` one hull of
    /// `x_{k-1}` per band (1: a single hull; more bands separate clusters
    /// of predecessors that a single hull would merge, at a cost linear in
    /// the bands; on the shipped cases they changed no limit).
    pub bands: usize,
}

impl Default for Resolution {
    fn default() -> Self {
        Resolution {
            cells: 4000,
            strip_cells: 40,
            bands: 1,
        }
    }
}

/// The partition and what does not depend on the timing.
pub(crate) struct Grid {
    /// Breakpoints, `n + 1` of them, from `-eps` to `eps`.
    pub xs: Vec<f64>,
    /// `rate_max(kappa)` / `rate_min(kappa)` at each cell's ends, and the
    /// slope enclosures of `rate_max(kappa(x))` / `rate_min(kappa(x))` over
    /// it (for the mean-value form of the image).
    pub ends_max: Vec<(Interval, Interval)>,
    pub ends_min: Vec<(Interval, Interval)>,
    pub slope_max: Vec<Interval>,
    pub slope_min: Vec<Interval>,
    /// `rate_max`/`rate_min` of `kappa` over each cell.
    pub rmax: Vec<Interval>,
    pub rmin: Vec<Interval>,
    /// Upper bound of `rate_max(kappa(p))` for `p >= xs[i]`.
    pub rmax_from: Vec<f64>,
    /// Lower bound of `rate_min(kappa(p))` for `p <= xs[i + 1]`.
    pub rmin_upto: Vec<f64>,
    /// Does cell `j` meet set `s` (by [`Set::index`])?
    pub scope: Vec<[bool; 3]>,
    /// `+1`: in the strip below `+b4`; `-1`: above `-b4`; `0`: neither.
    pub strip: Vec<i8>,
    /// The strip width and `alpha` when the corner argument applies.
    pub corner: Option<(f64, Interval)>,
    /// The rate is exactly `alpha e` near the corner (the linear law), not
    /// below it: with zero delay `T alpha = 1` then lands on the boundary.
    pub corner_linear: bool,
    /// The set bounds (enclosures), by [`Set::index`].
    pub bounds: [Interval; 3],
    /// Bands of `x_{k-1}`: `band[j]` of cell `j`, `bands` of them.
    pub band: Vec<usize>,
    pub bands: usize,
}

impl Grid {
    pub fn new(p: &Problem, res: Resolution) -> Grid {
        let eps = p.eps;
        let n = res.cells.max(16);
        let h = 2.0 * eps / n as f64;
        // BFA's command is unbounded at the barrier: there the cells shrink
        // with the distance to it (2% of it), so that the command varies
        // little across a cell; the other laws are Lipschitz: uniform cells.
        let bfa = matches!(p.law, tauguard_core::control::LawConfig::Bfa { .. });
        let mut half = vec![0.0];
        let mut x: f64 = 0.0;
        let h_min = 1e-7 * eps;
        while x < eps {
            let step = if bfa {
                h.min(0.02 * (eps - x)).max(h_min)
            } else {
                h
            };
            x += step;
            if eps - x < 0.5 * step.max(h_min) {
                x = eps;
            }
            half.push(x.min(eps));
        }
        let mut xs: Vec<f64> = half.iter().rev().map(|v| -v).collect();
        xs.extend(half.iter().skip(1));
        let bounds = [
            p.bound(Set::FinalSet),
            p.bound(Set::Div34),
            p.bound(Set::Barrier),
        ];
        for b in &bounds[..2] {
            for v in [b.lo, b.hi] {
                xs.push(v);
                xs.push(-v);
            }
        }
        xs.push(0.0);
        let (lo, hi, _) = p.initial_range();
        xs.push(lo);
        xs.push(hi);
        let b4 = bounds[0];
        let corner = p.corner_alpha().and_then(|alpha| {
            let delta = (res.strip_cells as f64 * h).min(0.25 * b4.lo);
            (delta > 0.0 && b4.lo - delta > 0.0).then(|| {
                xs.push(b4.lo - delta);
                xs.push(-(b4.lo - delta));
                (delta, alpha)
            })
        });
        xs.retain(|v| v.abs() <= eps);
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        let cells = xs.len() - 1;
        let mut rmax = Vec::with_capacity(cells);
        let mut rmin = Vec::with_capacity(cells);
        let mut ends_max = Vec::with_capacity(cells);
        let mut ends_min = Vec::with_capacity(cells);
        let mut slope_max = Vec::with_capacity(cells);
        let mut slope_min = Vec::with_capacity(cells);
        let mut rmax_from = Vec::with_capacity(cells);
        let mut rmin_upto = Vec::with_capacity(cells);
        let mut scope = Vec::with_capacity(cells);
        let mut strip = Vec::with_capacity(cells);
        for j in 0..cells {
            let (a, b) = (xs[j], xs[j + 1]);
            let k = p.kappa_over(Interval::new(a, b));
            rmax.push(p.rate_max(k));
            rmin.push(p.rate_min(k));
            let (ka, kb) = (p.kappa_at(a), p.kappa_at(b));
            ends_max.push((p.rate_max(ka), p.rate_max(kb)));
            ends_min.push((p.rate_min(ka), p.rate_min(kb)));
            let ks = p.kappa_slope_over(Interval::new(a, b));
            slope_max.push(p.rate_max_slope(k) * ks);
            slope_min.push(p.rate_min_slope(k) * ks);
            rmax_from.push(p.rate_max(ka).hi);
            rmin_upto.push(p.rate_min(kb).lo);
            let meets = |bd: Interval| a < bd.hi && b > -bd.hi;
            scope.push([meets(bounds[0]), meets(bounds[1]), true]);
            let s = match corner {
                Some((delta, _)) if a >= b4.lo - delta && b <= b4.hi => 1,
                Some((delta, _)) if b <= -(b4.lo - delta) && a >= -b4.hi => -1,
                _ => 0,
            };
            strip.push(s);
        }
        let bands = res.bands.max(1);
        // equal numbers of cells per band (narrow where the cells are)
        let band = (0..cells)
            .map(|j| (j * bands / cells).min(bands - 1))
            .collect();
        Grid {
            band,
            bands,
            corner_linear: matches!(p.law, tauguard_core::control::LawConfig::Linear { .. }),
            xs,
            ends_max,
            ends_min,
            slope_max,
            slope_min,
            rmax,
            rmin,
            rmax_from,
            rmin_upto,
            scope,
            strip,
            corner,
            bounds,
        }
    }

    pub fn cells(&self) -> usize {
        self.xs.len() - 1
    }

    /// Cells meeting `[lo, hi]`.
    fn range(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let n = self.cells();
        if hi < self.xs[0] || lo > self.xs[n] || lo.is_nan() || hi.is_nan() {
            return None;
        }
        // first j with xs[j+1] >= lo
        let first = self.xs[1..].partition_point(|v| *v < lo).min(n - 1);
        // last j with xs[j] <= hi
        let last = self.xs[..n].partition_point(|v| *v <= hi).saturating_sub(1);
        (first <= last).then_some((first, last))
    }
}

/// Why a set could not be verified by the partition.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Obstacle {
    /// A reachable cell's interval can reach the bound.
    Exit {
        /// The abstract state (None: an initial source).
        state: Option<usize>,
        /// The cell `[lo, hi]` of `x_k`.
        x: (f64, f64),
        /// The cell of the smallest/largest `x_{k-1}` (None: the initial
        /// command `u_safe`).
        prev: Option<(f64, f64)>,
        /// `true`: towards `+bound`.
        up: bool,
    },
    /// No cone at the Div 4 corner for this box.
    NoCone { a: f64, c: f64 },
    /// A pair enters the corner strip outside the cone.
    ConeEntry { x: (f64, f64), ratio: f64, k: f64 },
    /// The barrier may be left first (outside it Assumption 3 does not
    /// bound the plant, so what follows is not known).
    BarrierFirst,
}

/// What the partition found, per set.
pub(crate) struct Outcome {
    pub obstacles: [Option<Obstacle>; 3],
    pub cells: usize,
    /// The cone slope used at the corner.
    pub cone: Option<f64>,
    /// A path of cells back from each exit found.
    pub paths: [Option<CellPath>; 3],
}

/// The delay phase's rate bounds of a source, and its `x` cell.
#[derive(Clone, Copy)]
struct Source {
    j: usize,
    x: (f64, f64),
    r1_up: f64,
    r1_dn: f64,
    prev: Option<(f64, f64)>,
    initial: bool,
    /// The abstract state (`j * bands + band`), for the path back.
    state: Option<usize>,
}

/// The extremes of one interval from a source, over the box.
struct Reach {
    max_up: f64,
    min_dn: f64,
    end_up: f64,
    end_dn: f64,
}

fn diff(t: f64, d: f64) -> Interval {
    if t == d {
        pt(0.0)
    } else {
        pt(t) - pt(d)
    }
}

/// Upper bound of `max x + td r(x)` over `[xl, xh]` (`r = rate_max o
/// kappa` when `up`, else the lower bound of `min x + td rate_min(kappa(x))`):
/// by monotonicity when the slope `1 + td r'` has one sign, else the
/// mean-value form, else the plain interval bound, whichever is tightest.
fn extreme(g: &Grid, j: usize, x: (f64, f64), td: Interval, up: bool) -> f64 {
    let (xl, xh) = x;
    let (ends, slope, whole) = if up {
        (g.ends_max[j], g.slope_max[j], g.rmax[j])
    } else {
        (g.ends_min[j], g.slope_min[j], g.rmin[j])
    };
    // The cell may be clipped (initial sources): the end values are then
    // not at xl/xh; fall back to the plain bound.
    let clipped = xl != g.xs[j] || xh != g.xs[j + 1];
    let plain = if up {
        (pt(xh) + td * pt(whole.hi)).hi
    } else {
        (pt(xl) + td * pt(whole.lo)).lo
    };
    if clipped || td.hi == 0.0 {
        return plain;
    }
    let fl = pt(xl) + td * ends.0;
    let fh = pt(xh) + td * ends.1;
    let d = pt(1.0) + td * slope;
    let mono = if d.lo >= 0.0 {
        Some(if up { fh.hi } else { fl.lo })
    } else if d.hi <= 0.0 {
        Some(if up { fl.hi } else { fh.lo })
    } else {
        None
    };
    let mv = {
        let m = xl + 0.5 * (xh - xl);
        let em = m;
        // f(m) is not precomputed: bound it from the nearer end
        let from_l = fl + d * (pt(em) - pt(xl));
        let from_h = fh + d * (pt(em) - pt(xh));
        let fm = from_l.min(from_h).hull(from_l.max(from_h));
        let half = (pt(xh) - pt(xl)) * pt(0.5);
        let spread = d * Interval::new(-half.hi, half.hi);
        let v = fm + spread;
        if up {
            v.hi
        } else {
            v.lo
        }
    };
    let best = if up { plain.min(mv) } else { plain.max(mv) };
    match mono {
        Some(v) => {
            if up {
                v.min(best)
            } else {
                v.max(best)
            }
        }
        None => best,
    }
}

/// The box's distinct corners `(T, D)`.
fn corners(tb: &TimingBox) -> Vec<(f64, f64)> {
    let mut v = tb.corners().to_vec();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    v.dedup();
    v
}

/// Per cell and corner, the bounds of `x + (T-D) rate(kappa(x))` over the
/// cell (independent of the hulls, so computed once per run).
fn extremes(g: &Grid, corners: &[(f64, f64)]) -> Vec<[(f64, f64); 4]> {
    (0..g.cells())
        .map(|j| {
            let x = (g.xs[j], g.xs[j + 1]);
            let mut e = [(0.0, 0.0); 4];
            for (c, &(t, d)) in corners.iter().enumerate() {
                let td = diff(t, d);
                e[c] = (extreme(g, j, x, td, true), extreme(g, j, x, td, false));
            }
            e
        })
        .collect()
}

fn reach(g: &Grid, corners: &[(f64, f64)], ext: Option<&[(f64, f64); 4]>, s: &Source) -> Reach {
    let (xl, xh) = s.x;
    let (mut mid_up, mut mid_dn) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut end_up, mut end_dn) = (f64::NEG_INFINITY, f64::INFINITY);
    for (c, &(t, d)) in corners.iter().enumerate() {
        let dd = pt(d);
        let push_up = dd * pt(s.r1_up);
        let push_dn = dd * pt(s.r1_dn);
        // The delay phase moves away from x_k only if its rate does; x_k
        // itself is inside (the cell is in the set's scope).
        if d > 0.0 && s.r1_up > 0.0 {
            mid_up = mid_up.max((pt(xh) + push_up).hi);
        }
        if d > 0.0 && s.r1_dn < 0.0 {
            mid_dn = mid_dn.min((pt(xl) + push_dn).lo);
        }
        let (eu, ed) = match ext {
            Some(e) => e[c],
            None => {
                let td = diff(t, d);
                (
                    extreme(g, s.j, s.x, td, true),
                    extreme(g, s.j, s.x, td, false),
                )
            }
        };
        end_up = end_up.max((pt(eu) + push_up).hi);
        end_dn = end_dn.min((pt(ed) + push_dn).lo);
    }
    Reach {
        max_up: mid_up.max(end_up),
        min_dn: mid_dn.min(end_dn),
        end_up,
        end_dn,
    }
}

/// The cone at the corner for the box: the slope `K`, or why there is none.
fn cone(g: &Grid, tb: &TimingBox) -> Result<Option<f64>, Obstacle> {
    let Some((delta, alpha)) = g.corner else {
        return Ok(None);
    };
    let b4 = g.bounds[0];
    if tb.zero_delay() {
        // e' = e - T r(e) > e (1 - T alpha) >= 0 (BFA: r(e) < alpha e; the
        // linear law has r(e) = alpha e and needs T alpha < 1): no pairs
        // needed.
        let ta = (pt(tb.period_max) * alpha).hi;
        return if ta < 1.0 || ta == 1.0 && !g.corner_linear {
            Ok(None)
        } else {
            let a = 1.0 - tb.period_max * alpha.mid();
            Err(Obstacle::NoCone { a, c: 0.0 })
        };
    }
    let am = alpha.mid();
    let a = 1.0 - (tb.period_max - tb.delay_max) * am;
    let c = tb.delay_max * am;
    let disc = a * a - 4.0 * c;
    if !(a > 0.0 && disc >= 0.0) {
        return Err(Obstacle::NoCone { a, c });
    }
    let kp = (a + disc.sqrt()) / (2.0 * c);
    let km = (a - disc.sqrt()) / (2.0 * c);
    let kgeo = b4.lo / delta;
    let mut tries: Vec<f64> = [1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 1e-2]
        .iter()
        .map(|f| kp * (1.0 - f))
        .collect();
    tries.push((km * kp).sqrt());
    tries.push(0.5 * (km + kp));
    for k in tries {
        let k = k.min(kgeo * (1.0 - 1e-12));
        if !(k >= 1.0) {
            continue;
        }
        if ok_cone(g, tb, k, alpha, delta) {
            return Ok(Some(k));
        }
    }
    Err(Obstacle::NoCone { a, c })
}

fn ok_cone(g: &Grid, tb: &TimingBox, k: f64, alpha: Interval, delta: f64) -> bool {
    let kk = pt(k);
    if (kk * pt(delta)).hi > g.bounds[0].lo {
        return false;
    }
    tb.corners().iter().all(|&(t, d)| {
        let load = (diff(t, d) + pt(d) * kk) * alpha;
        let q = kk * (pt(1.0) - load);
        let cd = pt(d) * alpha * kk;
        q.lo >= 1.0 && cd.hi < 1.0
    })
}

fn note(obs: &mut [Option<Obstacle>; 3], set: usize, o: Obstacle) {
    if obs[set].is_none() {
        obs[set] = Some(o);
    }
}

/// The exit checks of one source, and the cone entries at the corner.
struct Checker<'a> {
    g: &'a Grid,
    tb: &'a TimingBox,
    cone_k: Option<f64>,
    corner_on: bool,
    entries_on: bool,
}

impl Checker<'_> {
    fn check(&self, s: &Source, r: &Reach, obs: &mut [Option<Obstacle>; 3]) {
        let g = self.g;
        let strip = g.strip[s.j];
        for set in 0..3 {
            if !g.scope[s.j][set] || obs[set].is_some() {
                continue;
            }
            let b = g.bounds[set].lo;
            // In the corner strips the cone replaces the outward check.
            let up_ok = r.max_up < b || set == 0 && strip == 1 && self.corner_on;
            let dn_ok = r.min_dn > -b || set == 0 && strip == -1 && self.corner_on;
            if !(up_ok && dn_ok) {
                note(
                    obs,
                    set,
                    Obstacle::Exit {
                        state: s.state,
                        x: s.x,
                        prev: s.prev,
                        up: !up_ok,
                    },
                );
            }
        }
        if self.entries_on && obs[0].is_none() {
            self.entries(s, r, obs);
        }
    }

    /// Pairs entering a corner strip from outside it must be in the cone
    /// `e_{k-1} <= K e_k`.
    fn entries(&self, s: &Source, r: &Reach, obs: &mut [Option<Obstacle>; 3]) {
        let g = self.g;
        let k = self.cone_k.expect("cone");
        let (delta, _) = g.corner.expect("corner");
        let b4 = g.bounds[0];
        let s0 = b4.lo - delta;
        for side in [1i8, -1] {
            // mirror: y = side * x, the strip below +b4
            let yl = if side == 1 { s.x.0 } else { -s.x.1 };
            let (y_end, y_far) = if side == 1 {
                (r.end_up, r.end_dn)
            } else {
                (-r.end_dn, -r.end_up)
            };
            if y_end <= s0 || y_far >= b4.hi {
                continue; // the image misses the strip
            }
            if yl >= b4.hi {
                continue; // from Div 3: the delayed command pushes inward
            }
            let e_prev = (b4 - pt(yl)).hi; // largest e of the new x_{k-1}
            let from_strip = g.strip[s.j] == side;
            if from_strip && !s.initial {
                continue; // the cone lemma
            }
            let e_new = (b4 - pt(y_end)).lo;
            let ok = if from_strip {
                // x_0 in the strip under u_safe: fine if that cannot push
                // outward, since then e_1 >= e_0 (1 - (T-D) alpha) >= e_0/K.
                let push = if side == 1 { s.r1_up } else { -s.r1_dn };
                push <= 0.0 || self.tb.delay_max == 0.0
            } else {
                e_new > 0.0 && (pt(k) * pt(e_new)).lo >= e_prev
            };
            if !ok {
                note(
                    obs,
                    0,
                    Obstacle::ConeEntry {
                        x: s.x,
                        ratio: e_prev / e_new,
                        k,
                    },
                );
            }
        }
    }
}

/// Smallest unassigned index `>= i` (union-find with path halving).
fn next_free(next: &mut [usize], mut i: usize) -> usize {
    while next[i] != i {
        next[i] = next[next[i]];
        i = next[i];
    }
    i
}

/// Run the partition for one box.
///
/// Rounds: every reachable cell is a source (its `x_{k-1}` hull gives the
/// delay phase's rates); each target cell takes the smallest and largest
/// source cell covering it (two sweeps with a union-find over the targets,
/// so a round costs O(cells)); until nothing changes. The hulls only grow
/// and take cell indices, so this terminates.
pub(crate) fn run(p: &Problem, g: &Grid, tb: &TimingBox) -> Outcome {
    let n = g.cells();
    let nb = g.bands;
    // State (j, b): x_k in cell j with x_{k-1} in band b; its hull of
    // x_{k-1} cells is [lo, hi].
    let ns = n * nb;
    let mut reach_st = vec![false; ns];
    let mut lo_prev = vec![usize::MAX; ns];
    let mut hi_prev = vec![0usize; ns];
    // Which source state set each end of the hull (`ns + j`: the initial
    // source in cell j), for a path back from an exit.
    let mut lo_src = vec![usize::MAX; ns];
    let mut hi_src = vec![usize::MAX; ns];
    let mut obstacles: [Option<Obstacle>; 3] = [None, None, None];

    let cone_k = match cone(g, tb) {
        Ok(k) => k,
        Err(o) => {
            obstacles[0] = Some(o);
            None
        }
    };
    let corner_on = g.corner.is_some();
    // pairs are irrelevant with zero delay: no entry checks then
    let chk = Checker {
        g,
        tb,
        cone_k,
        corner_on,
        entries_on: corner_on && !tb.zero_delay() && cone_k.is_some(),
    };

    let corners = corners(tb);
    let ext = extremes(g, &corners);

    // Initial sources: x_0 in the initial range, u_{-1} = u_safe.
    let (ilo, ihi, open) = p.initial_range();
    let us = pt(p.u_safe);
    let (r1u, r1d) = (p.rate_max(us).hi, p.rate_min(us).lo);
    if let Some((f, l)) = g.range(ilo, ihi) {
        for j in f..=l {
            let (a, b) = (g.xs[j].max(ilo), g.xs[j + 1].min(ihi));
            if a > b || open && (b <= ilo || a >= ihi) {
                continue;
            }
            let s = Source {
                j,
                x: (a, b),
                r1_up: r1u,
                r1_dn: r1d,
                prev: None,
                initial: true,
                state: None,
            };
            let r = reach(g, &corners, None, &s);
            chk.check(&s, &r, &mut obstacles);
            if let Some((f, l)) = g.range(r.end_dn, r.end_up) {
                let band = g.band[j];
                for m in f..=l {
                    let t = m * nb + band;
                    reach_st[t] = true;
                    if j < lo_prev[t] {
                        lo_prev[t] = j;
                        lo_src[t] = ns + j;
                    }
                    if j >= hi_prev[t] {
                        hi_prev[t] = j;
                        hi_src[t] = ns + j;
                    }
                }
            }
        }
    }

    // Per round: each state's target range; the sweeps assign each target
    // state the first covering source cell (ascending for the hull's lower
    // end, descending for its upper end), one union-find per band.
    let mut ranges: Vec<Option<(usize, usize)>> = vec![None; ns];
    let mut seen: Vec<(usize, usize)> = vec![(usize::MAX, 0); ns];
    let mut next = vec![0usize; nb * (n + 1)];
    let mut new_lo = vec![usize::MAX; ns];
    let mut new_hi = vec![0usize; ns];
    let mut new_lo_src = vec![usize::MAX; ns];
    let mut new_hi_src = vec![usize::MAX; ns];
    let reset = |next: &mut Vec<usize>| {
        for b in 0..nb {
            for i in 0..=n {
                next[b * (n + 1) + i] = i;
            }
        }
    };
    loop {
        if obstacles.iter().all(|o| o.is_some()) {
            break;
        }
        for (j, ext_j) in ext.iter().enumerate() {
            for b in 0..nb {
                let st = j * nb + b;
                if !reach_st[st] {
                    continue;
                }
                let (lp, hp) = (lo_prev[st], hi_prev[st]);
                if seen[st] == (lp, hp) {
                    continue; // unchanged since its range was computed
                }
                seen[st] = (lp, hp);
                let s = Source {
                    j,
                    x: (g.xs[j], g.xs[j + 1]),
                    r1_up: g.rmax_from[lp],
                    r1_dn: g.rmin_upto[hp],
                    prev: Some((g.xs[lp], g.xs[hp + 1])),
                    initial: false,
                    state: Some(st),
                };
                let r = reach(g, &corners, Some(ext_j), &s);
                chk.check(&s, &r, &mut obstacles);
                ranges[st] = g.range(r.end_dn, r.end_up);
            }
        }
        for pass in 0..2 {
            reset(&mut next);
            let order: Box<dyn Iterator<Item = usize>> = if pass == 0 {
                Box::new(0..n)
            } else {
                Box::new((0..n).rev())
            };
            for j in order {
                let band = g.band[j];
                let dsu = &mut next[band * (n + 1)..(band + 1) * (n + 1)];
                for b in 0..nb {
                    let st = j * nb + b;
                    if let (true, Some((f, l))) = (reach_st[st], ranges[st]) {
                        let mut m = next_free(dsu, f);
                        while m <= l {
                            if pass == 0 {
                                new_lo[m * nb + band] = j;
                                new_lo_src[m * nb + band] = st;
                            } else {
                                new_hi[m * nb + band] = j;
                                new_hi_src[m * nb + band] = st;
                            }
                            dsu[m] = m + 1;
                            m = next_free(dsu, m + 1);
                        }
                    }
                }
            }
        }
        let mut changed = false;
        for t in 0..ns {
            if new_lo[t] == usize::MAX {
                continue;
            }
            if !reach_st[t] || new_lo[t] < lo_prev[t] || new_hi[t] > hi_prev[t] {
                changed = true;
                reach_st[t] = true;
                if new_lo[t] < lo_prev[t] {
                    lo_prev[t] = new_lo[t];
                    lo_src[t] = new_lo_src[t];
                }
                if new_hi[t] > hi_prev[t] || hi_src[t] == usize::MAX {
                    hi_prev[t] = hi_prev[t].max(new_hi[t]);
                    hi_src[t] = new_hi_src[t];
                }
            }
            new_lo[t] = usize::MAX;
            new_hi[t] = 0;
        }
        if !changed {
            break;
        }
    }
    // Outside the barrier the plant is unbounded: nothing inner is known.
    if obstacles[2].is_some() {
        for o in obstacles.iter_mut().take(2) {
            if o.is_none() {
                *o = Some(Obstacle::BarrierFirst);
            }
        }
    }
    let paths = core::array::from_fn(|set| match &obstacles[set] {
        Some(Obstacle::Exit { state, up, .. }) => Some(path_back(
            g, *state, *up, &lo_prev, &hi_prev, &lo_src, &hi_src, ns,
        )),
        _ => None,
    });
    Outcome {
        obstacles,
        cells: n,
        cone: cone_k,
        paths,
    }
}

/// A sequence of cells of `x_0, x_1, ..., x_k` the partition says may lead
/// to an exit during interval `k` (`up`: towards `+bound`); the witness
/// search tries to follow it with a real trajectory.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CellPath {
    pub cells: Vec<(f64, f64)>,
    pub up: bool,
}

/// Walk back from an exit through the recorded sources: at each step the
/// end of the hull that pushes hardest in the direction of the move that
/// follows (the smallest previous sample drives the largest stale rate).
#[allow(clippy::too_many_arguments)]
fn path_back(
    g: &Grid,
    state: Option<usize>,
    up: bool,
    lo_prev: &[usize],
    hi_prev: &[usize],
    lo_src: &[usize],
    hi_src: &[usize],
    ns: usize,
) -> CellPath {
    let nb = g.bands;
    let cell = |j: usize| (g.xs[j], g.xs[j + 1]);
    let Some(mut t) = state else {
        return CellPath { cells: vec![], up };
    };
    let mut cells = vec![t / nb];
    let mut towards_up = up;
    for _ in 0..100_000 {
        let (src, prev_cell) = if towards_up {
            (lo_src[t], lo_prev[t])
        } else {
            (hi_src[t], hi_prev[t])
        };
        if src == usize::MAX {
            break;
        }
        let here = *cells.last().expect("cell");
        cells.push(prev_cell);
        if src >= ns {
            break; // an initial source: prev_cell is x_0's cell
        }
        // the move from prev_cell to here decides which push came before
        towards_up = g.xs[here] > g.xs[prev_cell];
        t = src;
    }
    cells.reverse();
    CellPath {
        cells: cells.into_iter().map(cell).collect(),
        up,
    }
}
