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
        let (wa, pa) = match dist {
            DisturbanceModel::Sine { omega, phase, .. } => (omega, phase),
            _ => (10.0, 0.0),
        };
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
