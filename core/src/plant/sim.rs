//! The simulated plant: state, step counter and a fixed-step integrator
//! (explicit Euler as the paper uses, or RK4) over a [`Forcing`].

use super::kernel::EulerSegment;
use super::model::{DisturbanceModel, Forcing, GainModel};

/// Fixed-step integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Integrator {
    /// Explicit Euler, the paper's scheme: `x += h g(t)(delta(t) + u)`,
    /// evaluated as `x_s + (B + u A)` over each segment of constant `u`
    /// (see [`super::kernel`]).
    #[default]
    Euler,
    /// Classic fourth-order Runge-Kutta.
    Rk4,
}

/// Everything that defines a simulated plant.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PaperModel {
    /// Input gain `g(t)`.
    pub gain: GainModel,
    /// Disturbance `delta(t)`.
    pub disturbance: DisturbanceModel,
    /// Integration scheme.
    pub integrator: Integrator,
    /// Plant step `h`, seconds.
    pub h: f64,
    /// Initial state `x(0)`.
    pub x0: f64,
}

/// A simulated plant advancing in steps of `h`.
///
/// Time is `n * h` for step counter `n` (never accumulated, so it does not
/// drift and both processes of a lockstep run compute the same bits).
#[derive(Debug, Clone)]
pub struct SimPlant {
    model: PaperModel,
    forcing: Forcing,
    x: f64,
    n: u64,
    /// Euler: the segment of constant command in force.
    seg: EulerSegment,
}

impl SimPlant {
    /// A plant at `x0`, step 0.
    pub fn new(model: PaperModel) -> Self {
        let spacing = match model.integrator {
            Integrator::Euler => model.h,
            Integrator::Rk4 => model.h * 0.5,
        };
        SimPlant {
            forcing: Forcing::new(model.gain, model.disturbance, spacing),
            x: model.x0,
            n: 0,
            // No command yet: the first step starts a segment.
            seg: EulerSegment::start(model.x0, f64::NAN),
            model,
        }
    }

    /// Current state.
    #[inline]
    pub fn x(&self) -> f64 {
        self.x
    }

    /// Steps taken so far.
    #[inline]
    pub fn steps(&self) -> u64 {
        self.n
    }

    /// Current simulated time `n h`.
    #[inline]
    pub fn time(&self) -> f64 {
        self.n as f64 * self.model.h
    }

    /// The model this plant integrates.
    pub fn model(&self) -> &PaperModel {
        &self.model
    }

    /// Start a hold interval: re-anchor the forcing at the current time and
    /// latch `sign(x_k)` for the worst-case disturbance.
    pub fn begin_hold(&mut self, x_k: f64) {
        self.reanchor();
        self.forcing.hold_sample(x_k);
    }

    /// `sign(x_k)` of the worst-case disturbance in force.
    pub fn held_sign(&self) -> f64 {
        self.forcing.held_sign()
    }

    /// Latch `sign(x_k)` for the worst-case disturbance without
    /// re-anchoring (the realtime plant re-anchors on its own cadence).
    pub fn hold_sample(&mut self, x_k: f64) {
        self.forcing.hold_sample(x_k);
    }

    /// Re-anchor the forcing at the current time (bounds the rotation
    /// drift when no hold starts for a long while).
    pub fn reanchor(&mut self) {
        self.forcing.anchor(self.time());
        // A fresh anchor starts a fresh segment (bounds the running sums).
        self.seg = EulerSegment::start(self.x, f64::NAN);
    }

    /// The Euler segment for command `u`: a new one from the current state
    /// when `u` is not the one in force.
    #[inline(always)]
    fn segment(&mut self, u: f64) -> &mut EulerSegment {
        if !self.seg.holds(u) {
            self.seg = EulerSegment::start(self.x, u);
        }
        &mut self.seg
    }

    /// Move the plant `steps` steps on, to state `x` (computed by the
    /// caller's kernel, [`super::kernel::ChunkSegment`]).
    #[inline]
    pub fn euler_take(&mut self, steps: u64, x: f64) {
        self.x = x;
        self.n += steps;
    }

    /// Start a hold interval of `steps` plant steps and evaluate its forcing
    /// in advance, handing each `(g, delta)` grid value to `push` in the
    /// order [`SimPlant::step_on`] consumes them. The values do not depend
    /// on the command, so a plant process can compute them while it waits
    /// for `u_k`.
    pub fn prepare_hold(&mut self, x_k: f64, steps: u64, push: impl FnMut((f64, f64))) {
        self.begin_hold(x_k);
        self.forcing_points(self.grid_points(steps), true, push);
    }

    /// Grid points a hold of `steps` steps consumes (`steps` for Euler,
    /// `2 steps + 1` for RK4, whose steps share their end points).
    pub fn grid_points(&self, steps: u64) -> usize {
        match self.model.integrator {
            Integrator::Euler => steps as usize,
            Integrator::Rk4 => 2 * steps as usize + 1,
        }
    }

    /// The next `count` forcing grid points of the current hold, continuing
    /// where the last call stopped (`first`: the hold's first point, at the
    /// anchor, with no advance before it).
    pub fn forcing_points(&mut self, count: usize, first: bool, mut push: impl FnMut((f64, f64))) {
        for i in 0..count {
            if !(first && i == 0) {
                self.forcing.advance();
            }
            push(self.forcing.current());
        }
    }

    /// Step `j` of a hold interval prepared by [`SimPlant::prepare_hold`],
    /// with command `u`. The same arithmetic as [`SimPlant::step`], so the
    /// same bits.
    #[inline(always)]
    pub fn step_on(&mut self, u: f64, grid: &[(f64, f64)], j: usize) -> f64 {
        let h = self.model.h;
        match self.model.integrator {
            Integrator::Euler => {
                let (hg, hgd) = EulerSegment::forcing(h, grid[j].0, grid[j].1);
                self.x = self.segment(u).step(hg, hgd);
            }
            Integrator::Rk4 => {
                let (g0, d0) = grid[2 * j];
                let (gm, dm) = grid[2 * j + 1];
                let (g1, d1) = grid[2 * j + 2];
                let k1 = g0 * (d0 + u);
                let k2 = gm * (dm + u);
                let k4 = g1 * (d1 + u);
                self.x += h / 6.0 * (k1 + 4.0 * k2 + k4);
            }
        }
        self.n += 1;
        self.x
    }

    /// One plant step of `h` with command `u` held. Returns the new state.
    #[inline(always)]
    pub fn step(&mut self, u: f64) -> f64 {
        let h = self.model.h;
        match self.model.integrator {
            Integrator::Euler => {
                let (g, d) = self.forcing.current();
                let (hg, hgd) = EulerSegment::forcing(h, g, d);
                self.x = self.segment(u).step(hg, hgd);
                self.forcing.advance();
            }
            Integrator::Rk4 => {
                // The right-hand side does not depend on x, so k2 = k3 and
                // RK4 reduces to Simpson's rule on [t, t+h].
                let (g0, d0) = self.forcing.current();
                self.forcing.advance();
                let (gm, dm) = self.forcing.current();
                self.forcing.advance();
                let (g1, d1) = self.forcing.current();
                let k1 = g0 * (d0 + u);
                let k2 = gm * (dm + u);
                let k4 = g1 * (d1 + u);
                self.x += h / 6.0 * (k1 + 4.0 * k2 + k4);
            }
        }
        self.n += 1;
        self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `xdot = g (A sin(w t + p) + u)` with constant g and u has the closed
    /// form `x0 + g (u t + A/w (cos p - cos(w t + p)))`.
    fn error_at_one_second(integrator: Integrator, h: f64) -> f64 {
        let (g, a, w, p, u, x0) = (1.5, 2.0, 5.0, 0.4, -0.7, 0.1);
        let model = PaperModel {
            gain: GainModel::Constant { g },
            disturbance: DisturbanceModel::Sine {
                amplitude: a,
                omega: w,
                phase: p,
            },
            integrator,
            h,
            x0,
        };
        let mut plant = SimPlant::new(model);
        let n = (1.0 / h).round() as u64;
        plant.begin_hold(x0);
        for _ in 0..n {
            plant.step(u);
        }
        let t = plant.time();
        let exact = x0 + g * (u * t + a / w * (p.cos() - (w * t + p).cos()));
        (plant.x() - exact).abs()
    }

    #[test]
    fn euler_is_first_order() {
        let e1 = error_at_one_second(Integrator::Euler, 1e-3);
        let e2 = error_at_one_second(Integrator::Euler, 5e-4);
        let ratio = e1 / e2;
        assert!(
            (1.8..2.2).contains(&ratio),
            "Euler ratio {ratio} ({e1}, {e2})"
        );
    }

    #[test]
    fn rk4_is_fourth_order_and_beats_euler() {
        let e1 = error_at_one_second(Integrator::Rk4, 4e-2);
        let e2 = error_at_one_second(Integrator::Rk4, 2e-2);
        let ratio = e1 / e2;
        assert!(
            (14.0..18.0).contains(&ratio),
            "RK4 ratio {ratio} ({e1}, {e2})"
        );
        assert!(e2 < 1e-3 * error_at_one_second(Integrator::Euler, 2e-2));
    }

    #[test]
    fn prepared_hold_gives_the_same_bits_as_stepping() {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let model = PaperModel {
                gain: GainModel::Switching { g1: 1.0, g2: 1.5 },
                disturbance: DisturbanceModel::Paper { dbar: 4.4 },
                integrator,
                h: 1e-6,
                x0: 0.005,
            };
            let (mut a, mut b) = (SimPlant::new(model), SimPlant::new(model));
            let mut grid = Vec::new();
            for k in 0..50 {
                let u = -0.3 * k as f64;
                a.begin_hold(a.x());
                for _ in 0..138 {
                    a.step(u);
                }
                grid.clear();
                b.prepare_hold(b.x(), 138, |p| grid.push(p));
                for j in 0..138 {
                    b.step_on(u, &grid, j);
                }
                assert_eq!(a.x().to_bits(), b.x().to_bits(), "{integrator:?} k={k}");
                assert_eq!(a.steps(), b.steps());
            }
        }
    }

    #[test]
    fn time_is_step_count_times_h() {
        let model = PaperModel {
            gain: GainModel::Constant { g: 1.0 },
            disturbance: DisturbanceModel::Zero,
            integrator: Integrator::Euler,
            h: 1e-6,
            x0: 0.0,
        };
        let mut p = SimPlant::new(model);
        for _ in 0..1000 {
            p.step(1.0);
        }
        assert_eq!(p.steps(), 1000);
        assert_eq!(p.time(), 1000.0 * 1e-6);
        assert!((p.x() - 1e-3).abs() < 1e-15);
    }
}
