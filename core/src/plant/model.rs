//! Plant models `xdot = g(t) (delta(t) + u)`: the paper's input gains and
//! disturbances as plain configuration data, and the fast evaluation of them
//! on a uniform time grid.

use crate::math::{cos, sin};
use crate::theory::sign;

/// The input gain `g(t)`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)
)]
pub enum GainModel {
    /// `g(t) = g`.
    Constant {
        /// The gain.
        g: f64,
    },
    /// The paper's `g(t) = g1 + (g2 - g1)(1 + sign(sin(3 pi t)))/2`.
    Switching {
        /// Lower gain.
        g1: f64,
        /// Upper gain.
        g2: f64,
    },
}

impl GainModel {
    /// The bounds `(g1, g2)` with `g1 <= g(t) <= g2` for all `t`.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            GainModel::Constant { g } => (g, g),
            GainModel::Switching { g1, g2 } => (g1, g2),
        }
    }

    /// `g(t)` evaluated directly with libm (the reference the fast path is
    /// tested against).
    pub fn eval(&self, t: f64) -> f64 {
        match *self {
            GainModel::Constant { g } => g,
            GainModel::Switching { g1, g2 } => switching(g1, g2, sin(SWITCH_OMEGA * t)),
        }
    }
}

/// The disturbance `delta(t)`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)
)]
pub enum DisturbanceModel {
    /// `delta = 0`.
    Zero,
    /// `delta = value`.
    Constant {
        /// The constant value.
        value: f64,
    },
    /// `delta = amplitude sin(omega t + phase)`.
    Sine {
        /// Amplitude.
        amplitude: f64,
        /// Angular frequency, rad/s.
        omega: f64,
        /// Phase, rad.
        #[cfg_attr(feature = "serde", serde(default))]
        phase: f64,
    },
    /// The paper's `dbar (0.7 cos(10 t) + 0.3 sign(cos(sqrt(2) t)))`.
    Paper {
        /// Amplitude `dbar` (also its supremum).
        dbar: f64,
    },
    /// Proposition "del"'s worst case: `varpi sign(x_k)` on `[t_k, t_{k+1})`,
    /// the sign of the sample the held command was computed from.
    Worst {
        /// Magnitude `varpi`.
        varpi: f64,
    },
}

impl DisturbanceModel {
    /// `sup_t |delta(t)|`: the smallest `dbar` this disturbance satisfies.
    pub fn sup(&self) -> f64 {
        match *self {
            DisturbanceModel::Zero => 0.0,
            DisturbanceModel::Constant { value } => value.abs(),
            DisturbanceModel::Sine { amplitude, .. } => amplitude.abs(),
            DisturbanceModel::Paper { dbar } => dbar.abs(),
            DisturbanceModel::Worst { varpi } => varpi.abs(),
        }
    }

    /// `delta(t)` evaluated directly with libm; `held_sign` is `sign(x_k)`
    /// of the current sample (used only by [`DisturbanceModel::Worst`]).
    pub fn eval(&self, t: f64, held_sign: f64) -> f64 {
        match *self {
            DisturbanceModel::Zero => 0.0,
            DisturbanceModel::Constant { value } => value,
            DisturbanceModel::Sine {
                amplitude,
                omega,
                phase,
            } => amplitude * sin(omega * t + phase),
            DisturbanceModel::Paper { dbar } => paper_delta(dbar, cos(10.0 * t), cos(SQRT2 * t)),
            DisturbanceModel::Worst { varpi } => varpi * held_sign,
        }
    }
}

const SWITCH_OMEGA: f64 = 3.0 * core::f64::consts::PI;

/// `(omega, phase)` of the disturbance's first phasor: the sine's own, or
/// the paper's cos(10 t).
fn first_phasor(dist: DisturbanceModel) -> (f64, f64) {
    match dist {
        DisturbanceModel::Sine { omega, phase, .. } => (omega, phase),
        _ => (10.0, 0.0),
    }
}
const SQRT2: f64 = core::f64::consts::SQRT_2;

#[inline(always)]
fn switching(g1: f64, g2: f64, sin3pit: f64) -> f64 {
    g1 + (g2 - g1) * (1.0 + sign(sin3pit)) * 0.5
}

#[inline(always)]
fn paper_delta(dbar: f64, cos10t: f64, cos_r2t: f64) -> f64 {
    dbar * (0.7 * cos10t + 0.3 * sign(cos_r2t))
}

/// `(cos(w t + p), sin(w t + p))` advanced along a uniform grid by one
/// rotation per grid point, re-anchored with libm by [`Forcing::anchor`].
///
/// Why: three libm trig calls per plant step cost more than the rest of the
/// step together; a rotation is four multiplies. Re-anchoring at every sample
/// keeps the drift at a few ulps (tested against libm in this module).
#[derive(Debug, Clone, Copy)]
struct Phasor {
    omega: f64,
    phase: f64,
    cos: f64,
    sin: f64,
    rot_cos: f64,
    rot_sin: f64,
}

impl Phasor {
    fn new(omega: f64, phase: f64, spacing: f64) -> Self {
        let mut p = Phasor {
            omega,
            phase,
            cos: 1.0,
            sin: 0.0,
            rot_cos: cos(omega * spacing),
            rot_sin: sin(omega * spacing),
        };
        p.anchor(0.0);
        p
    }

    fn anchor(&mut self, t: f64) {
        let a = self.omega * t + self.phase;
        self.cos = cos(a);
        self.sin = sin(a);
    }

    #[inline(always)]
    fn advance(&mut self) {
        let c = self.cos * self.rot_cos - self.sin * self.rot_sin;
        self.sin = self.sin * self.rot_cos + self.cos * self.rot_sin;
        self.cos = c;
    }
}

/// Evaluates `g(t)` and `delta(t)` on the grid `t_j = t_anchor + j*spacing`.
#[derive(Debug, Clone)]
pub struct Forcing {
    gain: GainModel,
    dist: DisturbanceModel,
    /// sin(3 pi t) for the switching gain
    p_gain: Phasor,
    /// cos(10 t) of the paper's disturbance, or the sine disturbance
    p_a: Phasor,
    /// cos(sqrt2 t) of the paper's disturbance
    p_b: Phasor,
    held_sign: f64,
}

impl Forcing {
    /// A forcing for grid spacing `spacing` (h for Euler, h/2 for RK4),
    /// anchored at `t = 0`.
    pub fn new(gain: GainModel, dist: DisturbanceModel, spacing: f64) -> Self {
        let (wa, pa) = first_phasor(dist);
        Forcing {
            gain,
            dist,
            p_gain: Phasor::new(SWITCH_OMEGA, 0.0, spacing),
            p_a: Phasor::new(wa, pa, spacing),
            p_b: Phasor::new(SQRT2, 0.0, spacing),
            held_sign: 0.0,
        }
    }

    /// Re-anchor the grid at time `t` (exact libm values there).
    pub fn anchor(&mut self, t: f64) {
        if matches!(self.gain, GainModel::Switching { .. }) {
            self.p_gain.anchor(t);
        }
        match self.dist {
            DisturbanceModel::Sine { .. } => self.p_a.anchor(t),
            DisturbanceModel::Paper { .. } => {
                self.p_a.anchor(t);
                self.p_b.anchor(t);
            }
            _ => {}
        }
    }

    /// Set `sign(x_k)` for the worst-case disturbance of this hold interval.
    pub fn hold_sample(&mut self, x_k: f64) {
        self.held_sign = sign(x_k);
    }

    /// `sign(x_k)` of the worst-case disturbance, as last set.
    pub fn held_sign(&self) -> f64 {
        self.held_sign
    }

    /// `(g, delta)` at the current grid point.
    #[inline(always)]
    pub fn current(&self) -> (f64, f64) {
        let g = match self.gain {
            GainModel::Constant { g } => g,
            GainModel::Switching { g1, g2 } => switching(g1, g2, self.p_gain.sin),
        };
        let d = match self.dist {
            DisturbanceModel::Zero => 0.0,
            DisturbanceModel::Constant { value } => value,
            DisturbanceModel::Sine { amplitude, .. } => amplitude * self.p_a.sin,
            DisturbanceModel::Paper { dbar } => paper_delta(dbar, self.p_a.cos, self.p_b.cos),
            DisturbanceModel::Worst { varpi } => varpi * self.held_sign,
        };
        (g, d)
    }

    /// Move to the next grid point.
    #[inline(always)]
    pub fn advance(&mut self) {
        if matches!(self.gain, GainModel::Switching { .. }) {
            self.p_gain.advance();
        }
        match self.dist {
            DisturbanceModel::Sine { .. } => self.p_a.advance(),
            DisturbanceModel::Paper { .. } => {
                self.p_a.advance();
                self.p_b.advance();
            }
            _ => {}
        }
    }
}

/// Closer to zero than this, a value of the tables may round to the other
/// sign than libm's evaluation of the same point: such points take libm's.
const ZERO_CLEAR: f64 = 1e-12;

/// Grid points of one forcing table: the most steps of an Euler block,
/// and the spacing of the exact anchors.
pub const TABLE_POINTS: usize = 512;

/// `cos(omega j h)` and `sin(omega j h)` for `j < TABLE_POINTS`, and the
/// exact value at the last anchor used.
#[derive(Debug, Clone)]
struct PhasorTable {
    omega: f64,
    phase: f64,
    h: f64,
    cos: [f64; TABLE_POINTS],
    sin: [f64; TABLE_POINTS],
    /// Anchor index `q` (step `q TABLE_POINTS`) and its `(cos, sin)`.
    anchor: (u64, (f64, f64)),
}

impl PhasorTable {
    fn new(omega: f64, phase: f64, h: f64) -> Self {
        let mut t = PhasorTable {
            omega,
            phase,
            h,
            cos: [0.0; TABLE_POINTS],
            sin: [0.0; TABLE_POINTS],
            anchor: (0, (cos(phase), sin(phase))),
        };
        for j in 0..TABLE_POINTS {
            let a = omega * (j as f64 * h);
            t.cos[j] = cos(a);
            t.sin[j] = sin(a);
        }
        t
    }

    /// `(cos, sin)` of `omega t + phase` at anchor `q`'s step, exact
    /// (libm, once per anchor).
    #[inline]
    fn anchor(&mut self, q: u64) -> (f64, f64) {
        if self.anchor.0 != q {
            let t = (q * TABLE_POINTS as u64) as f64 * self.h;
            let a = self.omega * t + self.phase;
            self.anchor = (q, (cos(a), sin(a)));
        }
        self.anchor.1
    }

    /// The cosine `r` steps after the anchor `(c, s)`.
    #[inline(always)]
    fn cos_at(&self, (c, s): (f64, f64), r: usize) -> f64 {
        c * self.cos[r] - s * self.sin[r]
    }

    /// The sine `r` steps after the anchor `(c, s)`.
    #[inline(always)]
    fn sin_at(&self, (c, s): (f64, f64), r: usize) -> f64 {
        s * self.cos[r] + c * self.sin[r]
    }

    /// `v`, this table's value at plant step `n`, or libm's there when `v`
    /// is within [`ZERO_CLEAR`] of zero (where the two may round to
    /// opposite signs, and the model's `eval` is libm's).
    #[inline]
    fn or_exact_at_zero(&self, v: f64, n: u64, of_sin: bool) -> f64 {
        if v.abs() >= ZERO_CLEAR {
            return v;
        }
        let a = self.omega * (n as f64 * self.h) + self.phase;
        if of_sin {
            sin(a)
        } else {
            cos(a)
        }
    }

    /// The sign every one of the points `r0..r1` after the anchor `at`
    /// has, when it is sure without evaluating them: the run spans less
    /// than a half period (so no two zeros) and both its ends are clear of
    /// zero by more than the evaluation's error. Between them the true
    /// function has no zero and its magnitude is concave, so it is no
    /// smaller inside than at the ends; every point has the ends' sign.
    #[inline]
    fn run_sign(&self, at: (f64, f64), r0: usize, r1: usize, of_sin: bool) -> Option<f64> {
        if r1 <= r0 || self.omega.abs() * ((r1 - r0) as f64 * self.h) >= 3.0 {
            return None;
        }
        let v = |r| {
            if of_sin {
                self.sin_at(at, r)
            } else {
                self.cos_at(at, r)
            }
        };
        match (v(r0), v(r1 - 1)) {
            (a, b) if a > ZERO_CLEAR && b > ZERO_CLEAR => Some(1.0),
            (a, b) if a < -ZERO_CLEAR && b < -ZERO_CLEAR => Some(-1.0),
            _ => None,
        }
    }
}

/// The forcing of an Euler block, `(h g, h g delta)` on the steps from
/// `n`, from tables: each point is one angle sum of an exact anchor (every
/// [`TABLE_POINTS`] steps) and the table's `omega r h`, independent of the
/// others.
///
/// Why: a rotation per point (what [`Forcing`] does step by step) is a
/// chain the processor cannot overlap, and an anchor per block costs six
/// libm calls; the angle sums of a block are independent and vectorise,
/// the anchors are shared by every block between them, and nothing drifts.
#[derive(Debug, Clone)]
pub struct ForcingTables {
    gain: GainModel,
    dist: DisturbanceModel,
    h: f64,
    /// sin(3 pi t) of the switching gain.
    t_gain: PhasorTable,
    /// cos(10 t) of the paper's disturbance, or the sine disturbance.
    t_a: PhasorTable,
    /// cos(sqrt2 t) of the paper's disturbance.
    t_b: PhasorTable,
}

impl ForcingTables {
    /// The tables of `gain` and `dist` on a grid of spacing `h`.
    pub fn new(gain: GainModel, dist: DisturbanceModel, h: f64) -> Self {
        let (wa, pa) = first_phasor(dist);
        ForcingTables {
            gain,
            dist,
            h,
            t_gain: PhasorTable::new(SWITCH_OMEGA, 0.0, h),
            t_a: PhasorTable::new(wa, pa, h),
            t_b: PhasorTable::new(SQRT2, 0.0, h),
        }
    }

    /// `(h g, h g delta)` of steps `n + j` into `hg[j]`, `hgd[j]` for `j <
    /// hg.len()`; `held_sign` is `sign(x_k)` of the worst-case disturbance.
    /// Returns `h g` when it is one value over the whole block (a constant
    /// gain, or a switching gain that does not switch in it).
    pub fn euler_grid(
        &mut self,
        n: u64,
        held_sign: f64,
        hg: &mut [f64],
        hgd: &mut [f64],
    ) -> Option<f64> {
        let len = hg.len().min(hgd.len());
        // Some(c) while every run so far had the one value c.
        let mut constant = None;
        let mut off = 0;
        while off < len {
            let m = n + off as u64;
            let q = m / TABLE_POINTS as u64;
            let r = (m % TABLE_POINTS as u64) as usize;
            let count = (len - off).min(TABLE_POINTS - r);
            let run = off..off + count;
            let fill = self.fill_run(q, r, held_sign, &mut hg[run.clone()], &mut hgd[run]);
            constant = match (off, fill, constant) {
                (0, v, _) => v,
                (_, Some(v), Some(c)) if v.to_bits() == c.to_bits() => Some(c),
                _ => None,
            };
            off += count;
        }
        constant
    }

    /// One run of points `r..r + hg.len()` after anchor `q`; returns `h g`
    /// when it is one value over the run.
    fn fill_run(
        &mut self,
        q: u64,
        r: usize,
        held_sign: f64,
        hg: &mut [f64],
        hgd: &mut [f64],
    ) -> Option<f64> {
        let constant = self.fill_gain(q, r, hg);
        self.fill_delta(q, r, held_sign, hg, hgd);
        constant
    }

    /// `h g` of the run into `hg`; returns it when it is one value.
    fn fill_gain(&mut self, q: u64, r: usize, hg: &mut [f64]) -> Option<f64> {
        let h = self.h;
        let r1 = r + hg.len();
        let constant = match self.gain {
            GainModel::Constant { g } => Some(h * g),
            GainModel::Switching { g1, g2 } => {
                let at = self.t_gain.anchor(q);
                let tg = &self.t_gain;
                // sign() of +-1 is itself: the same bits as point by point.
                let c = tg
                    .run_sign(at, r, r1, true)
                    .map(|sg| h * switching(g1, g2, sg));
                if c.is_none() {
                    let n0 = q * TABLE_POINTS as u64 + r as u64;
                    for (j, v) in hg.iter_mut().enumerate() {
                        let s = tg.or_exact_at_zero(tg.sin_at(at, r + j), n0 + j as u64, true);
                        *v = h * switching(g1, g2, s);
                    }
                }
                c
            }
        };
        if let Some(c) = constant {
            hg.fill(c);
        }
        constant
    }

    /// `h g delta` of the run into `hgd`, from its `h g` in `hg`.
    fn fill_delta(&mut self, q: u64, r: usize, held_sign: f64, hg: &[f64], hgd: &mut [f64]) {
        let r1 = r + hg.len();
        let pairs = hg.iter().zip(hgd.iter_mut());
        match self.dist {
            DisturbanceModel::Zero => pairs.for_each(|(a, b)| *b = a * 0.0),
            DisturbanceModel::Constant { value } => pairs.for_each(|(a, b)| *b = a * value),
            DisturbanceModel::Worst { varpi } => {
                let d = varpi * held_sign;
                pairs.for_each(|(a, b)| *b = a * d)
            }
            DisturbanceModel::Sine { amplitude, .. } => {
                let at = self.t_a.anchor(q);
                let ta = &self.t_a;
                for (j, (a, b)) in pairs.enumerate() {
                    *b = a * (amplitude * ta.sin_at(at, r + j));
                }
            }
            DisturbanceModel::Paper { dbar } => {
                let (at_a, at_b) = (self.t_a.anchor(q), self.t_b.anchor(q));
                let (ta, tb) = (&self.t_a, &self.t_b);
                match tb.run_sign(at_b, r, r1, false) {
                    Some(sb) => {
                        for (j, (a, b)) in pairs.enumerate() {
                            *b = a * paper_delta(dbar, ta.cos_at(at_a, r + j), sb);
                        }
                    }
                    None => {
                        let n0 = q * TABLE_POINTS as u64 + r as u64;
                        for (j, (a, b)) in pairs.enumerate() {
                            let ca = ta.cos_at(at_a, r + j);
                            let cb = tb.cos_at(at_b, r + j);
                            let cb = tb.or_exact_at_zero(cb, n0 + j as u64, false);
                            *b = a * paper_delta(dbar, ca, cb);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_models_hand_values() {
        let g = GainModel::Switching { g1: 1.0, g2: 1.5 };
        assert_eq!(g.eval(0.0), 1.25, "sign(0) = 0 gives the midpoint");
        assert_eq!(g.eval(0.1), 1.5);
        assert_eq!(g.eval(0.5), 1.0);
        assert_eq!(g.bounds(), (1.0, 1.5));
        let d = DisturbanceModel::Paper { dbar: 4.4 };
        assert!((d.eval(0.0, 0.0) - 4.4).abs() < 1e-12);
        // t = pi/20: cos(10t) = 0, cos(sqrt2 t) > 0
        let t = core::f64::consts::PI / 20.0;
        assert!((d.eval(t, 0.0) - 4.4 * 0.3).abs() < 1e-12);
        assert_eq!(d.sup(), 4.4);
        let w = DisturbanceModel::Worst { varpi: 1.5 };
        assert_eq!(w.eval(3.0, -1.0), -1.5);
        assert_eq!(w.sup(), 1.5);
    }

    #[test]
    fn forcing_tracks_libm_between_anchors() {
        let gain = GainModel::Switching { g1: 1.0, g2: 1.5 };
        let dist = DisturbanceModel::Paper { dbar: 4.4 };
        let h = 1e-6;
        let mut f = Forcing::new(gain, dist, h);
        let mut worst = 0.0f64;
        let mut sign_mismatch = 0;
        for n in 0..2_000_000u64 {
            if n % 10_000 == 0 {
                f.anchor(n as f64 * h);
            }
            let t = n as f64 * h;
            let (g, d) = f.current();
            let (gr, dr) = (gain.eval(t), dist.eval(t, 0.0));
            if g != gr || (d - dr).abs() > 1.0 {
                // only possible within a few ulps of a zero crossing of a sign()
                sign_mismatch += 1;
            } else {
                worst = worst.max((d - dr).abs());
            }
            f.advance();
        }
        assert!(worst < 1e-11, "drift {worst}");
        assert!(
            sign_mismatch <= 2,
            "{sign_mismatch} sign flips differ from libm"
        );
    }

    #[test]
    fn tables_track_libm_over_a_block() {
        let h = 1e-6;
        for (gain, dist) in [
            (
                GainModel::Switching { g1: 1.0, g2: 1.5 },
                DisturbanceModel::Paper { dbar: 4.4 },
            ),
            (
                GainModel::Constant { g: 2.0 },
                DisturbanceModel::Sine {
                    amplitude: 2.0,
                    omega: 7.0,
                    phase: 0.3,
                },
            ),
            (
                GainModel::Constant { g: 0.5 },
                DisturbanceModel::Worst { varpi: 1.5 },
            ),
        ] {
            let mut tables = ForcingTables::new(gain, dist, h);
            let (mut hg, mut hgd) = ([0.0; 700], [0.0; 700]);
            let mut sign_mismatch = 0;
            for start in [0u64, 138, 500, 1_234_567, 4_999_862] {
                tables.euler_grid(start, -1.0, &mut hg, &mut hgd);
                for j in 0..700 {
                    let t = (start + j as u64) as f64 * h;
                    let (g, d) = (gain.eval(t), dist.eval(t, -1.0));
                    if (hg[j] - h * g).abs() > 1e-18 || (hgd[j] - h * g * d).abs() > 1e-6 * h {
                        sign_mismatch += 1;
                    } else {
                        assert!((hgd[j] - h * g * d).abs() < 1e-11 * h, "{dist:?} {t}");
                    }
                }
            }
            assert!(
                sign_mismatch <= 2,
                "{sign_mismatch} sign flips differ from libm"
            );
        }
    }

    /// A run whose sign is taken from its ends gives the bits of the run
    /// evaluated point by point, at and around the zeros of both signs
    /// (the gain's at t = m/3, the paper's cos(sqrt2 t) at pi/(2 sqrt2)),
    /// for blocks of every length and across anchors.
    #[test]
    fn block_signs_give_the_bits_of_point_by_point() {
        let h = 1e-6;
        let (g1, g2, dbar) = (1.0, 1.5, 4.4);
        let mut tables = ForcingTables::new(
            GainModel::Switching { g1, g2 },
            DisturbanceModel::Paper { dbar },
            h,
        );
        let mut exact = tables.clone();
        let zero_b = (core::f64::consts::PI / (2.0 * SQRT2) / h) as i64;
        let offsets = [-600i64, -513, -512, -300, -138, -1, 0, 1, 5];
        let starts = [333_333i64, 666_667, zero_b]
            .into_iter()
            .flat_map(|z| offsets.iter().map(move |o| z + o));
        for start in starts {
            for n in [1usize, 2, 138, 512, 700] {
                let (mut hg, mut hgd) = ([0.0; 700], [0.0; 700]);
                tables.euler_grid(start as u64, 0.0, &mut hg[..n], &mut hgd[..n]);
                for j in 0..n {
                    let m = start as u64 + j as u64;
                    let (q, r) = (m / TABLE_POINTS as u64, (m % TABLE_POINTS as u64) as usize);
                    let (at_g, at_a, at_b) = (
                        exact.t_gain.anchor(q),
                        exact.t_a.anchor(q),
                        exact.t_b.anchor(q),
                    );
                    let t = m as f64 * h;
                    let near = |v: f64, exact: f64| if v.abs() < ZERO_CLEAR { exact } else { v };
                    let sg = near(exact.t_gain.sin_at(at_g, r), sin(SWITCH_OMEGA * t));
                    let cb = near(exact.t_b.cos_at(at_b, r), cos(SQRT2 * t));
                    let g = h * switching(g1, g2, sg);
                    let d = paper_delta(dbar, exact.t_a.cos_at(at_a, r), cb);
                    assert_eq!(hg[j].to_bits(), g.to_bits(), "gain {start} {n} {j}");
                    assert_eq!(hgd[j].to_bits(), (g * d).to_bits(), "delta {start} {n} {j}");
                }
            }
        }
    }

    #[test]
    fn sine_forcing_matches() {
        let dist = DisturbanceModel::Sine {
            amplitude: 2.0,
            omega: 7.0,
            phase: 0.3,
        };
        let mut f = Forcing::new(GainModel::Constant { g: 2.0 }, dist, 1e-5);
        for n in 0..100_000u64 {
            let t = n as f64 * 1e-5;
            let (g, d) = f.current();
            assert_eq!(g, 2.0);
            assert!((d - dist.eval(t, 0.0)).abs() < 1e-10);
            f.advance();
        }
    }
}
