//! A user's plant as an ODE `x' = f(t, x, u)` of a state vector, with the
//! sliding variable `sigma = s(x)` the monitor watches, integrated by the
//! same fixed-step Euler or RK4 as the paper's plant ([`ModelDevice`]).
//!
//! # For model authors
//! Implement [`PlantModel`]; `sigma` is the relative-degree-one output the
//! paper's theory is about (`sigma' = g (delta + u)`, with `g` and `delta`
//! within the bounds the scenario declares). A DC motor position loop, for
//! instance, has `x = (angle, speed)` and `sigma = lambda angle + speed`.

use super::io::{Actuator, Device, Measurement, Never, Sensor, Tick};
use super::sim::Integrator;
use crate::state::{StateVec, MAX_DIM};

/// A plant's dynamics.
pub trait PlantModel {
    /// The state's dimension, `1..=MAX_DIM`.
    fn dim(&self) -> usize;
    /// The initial state.
    fn initial(&self) -> StateVec;
    /// `dx = f(t, x, u)` (`x` and `dx` have [`PlantModel::dim`] components).
    fn f(&self, t: f64, x: &[f64], u: f64, dx: &mut [f64]);
    /// The sliding variable `s(x)`.
    fn sigma(&self, x: &[f64]) -> f64;
    /// A new sample `x_k` was taken (a model whose disturbance depends on
    /// the held sample, like the paper's worst case, latches it). Default:
    /// nothing.
    fn hold_sample(&mut self, x_k: &[f64]) {
        let _ = x_k;
    }
}

impl<M: PlantModel + ?Sized> PlantModel for &mut M {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn initial(&self) -> StateVec {
        (**self).initial()
    }
    fn f(&self, t: f64, x: &[f64], u: f64, dx: &mut [f64]) {
        (**self).f(t, x, u, dx)
    }
    fn sigma(&self, x: &[f64]) -> f64 {
        (**self).sigma(x)
    }
    fn hold_sample(&mut self, x_k: &[f64]) {
        (**self).hold_sample(x_k)
    }
}

/// A [`PlantModel`] as a device: one integration step per tick of `h`.
#[derive(Debug, Clone)]
pub struct ModelDevice<M: PlantModel> {
    model: M,
    integrator: Integrator,
    h: f64,
    x: StateVec,
    n: Tick,
    u: f64,
}

impl<M: PlantModel> ModelDevice<M> {
    /// The model at its initial state, step 0, holding `u0`.
    pub fn new(model: M, integrator: Integrator, h: f64, u0: f64) -> Self {
        let x = model.initial();
        ModelDevice {
            model,
            integrator,
            h,
            x,
            n: 0,
            u: u0,
        }
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The state now.
    pub fn state(&self) -> StateVec {
        self.x
    }

    fn step(&mut self) {
        let d = self.x.dim();
        let t = self.n as f64 * self.h;
        let h = self.h;
        let u = self.u;
        let mut k1 = [0.0; MAX_DIM];
        let x = self.x;
        self.model.f(t, x.as_slice(), u, &mut k1[..d]);
        match self.integrator {
            Integrator::Euler => {
                for (xi, ki) in self.x.as_mut_slice().iter_mut().zip(&k1[..d]) {
                    *xi += h * ki;
                }
            }
            Integrator::Rk4 => {
                // tmp = x + c k, component by component
                let shifted = |c: f64, k: &[f64; MAX_DIM]| {
                    let mut tmp = x;
                    for (t, (xi, ki)) in tmp
                        .as_mut_slice()
                        .iter_mut()
                        .zip(x.as_slice().iter().zip(k))
                    {
                        *t = xi + c * ki;
                    }
                    tmp
                };
                let (mut k2, mut k3, mut k4) = ([0.0; MAX_DIM], [0.0; MAX_DIM], [0.0; MAX_DIM]);
                self.model.f(
                    t + 0.5 * h,
                    shifted(0.5 * h, &k1).as_slice(),
                    u,
                    &mut k2[..d],
                );
                self.model.f(
                    t + 0.5 * h,
                    shifted(0.5 * h, &k2).as_slice(),
                    u,
                    &mut k3[..d],
                );
                self.model
                    .f(t + h, shifted(h, &k3).as_slice(), u, &mut k4[..d]);
                let ks = k1.iter().zip(&k2).zip(&k3).zip(&k4);
                for (xi, (((a, b), c), e)) in self.x.as_mut_slice().iter_mut().zip(ks) {
                    *xi += h / 6.0 * (a + 2.0 * b + 2.0 * c + e);
                }
            }
        }
        self.n += 1;
    }

    fn measure(&self) -> Measurement {
        Measurement::vector(self.n, self.model.sigma(self.x.as_slice()), self.x)
    }
}

impl<M: PlantModel> Sensor for ModelDevice<M> {
    type Error = Never;
    fn read(&mut self, now: Tick) -> Result<Measurement, Never> {
        while self.n < now {
            self.step();
        }
        Ok(self.measure())
    }
}

impl<M: PlantModel> Actuator for ModelDevice<M> {
    type Error = Never;
    fn write(&mut self, u: f64, _sigma_sampled: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u;
        Ok(now)
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u_safe;
        Ok(now)
    }
}

impl<M: PlantModel> Device for ModelDevice<M> {
    fn prepare(&mut self, from: Tick, steps: u64, x_k: f64) {
        let _ = (from, steps, x_k);
        let x = self.x;
        self.model.hold_sample(x.as_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A double integrator `angle' = speed, speed' = b u` with the sliding
    /// variable `lambda angle + speed`, whose closed form under a constant
    /// `u` is known.
    struct Double {
        b: f64,
        lambda: f64,
    }

    impl PlantModel for Double {
        fn dim(&self) -> usize {
            2
        }
        fn initial(&self) -> StateVec {
            StateVec::from_slice(&[0.1, -0.2]).unwrap()
        }
        fn f(&self, _t: f64, x: &[f64], u: f64, dx: &mut [f64]) {
            dx[0] = x[1];
            dx[1] = self.b * u;
        }
        fn sigma(&self, x: &[f64]) -> f64 {
            self.lambda * x[0] + x[1]
        }
    }

    #[test]
    fn rk4_integrates_a_double_integrator_exactly_and_euler_to_first_order() {
        let m = Double {
            b: 2.0,
            lambda: 3.0,
        };
        // angle(t) = 0.1 - 0.2 t + b u t^2 / 2, speed(t) = -0.2 + b u t
        let exact = |t: f64, u: f64| [0.1 - 0.2 * t + 0.5 * 2.0 * u * t * t, -0.2 + 2.0 * u * t];
        let mut d = ModelDevice::new(m, Integrator::Rk4, 1e-3, 0.0);
        d.write(0.5, 0.0, 0).unwrap();
        let r = d.read(1000).unwrap();
        let e = exact(1.0, 0.5);
        assert!((r.state.as_slice()[0] - e[0]).abs() < 1e-12);
        assert!((r.state.as_slice()[1] - e[1]).abs() < 1e-12);
        assert!((r.x - (3.0 * e[0] + e[1])).abs() < 1e-12, "sigma");
        let err = |h: f64| {
            let mut d = ModelDevice::new(
                Double {
                    b: 2.0,
                    lambda: 3.0,
                },
                Integrator::Euler,
                h,
                0.5,
            );
            let r = d.read((1.0 / h).round() as u64).unwrap();
            (r.state.as_slice()[0] - e[0]).abs()
        };
        let ratio = err(1e-3) / err(5e-4);
        assert!((1.8..2.2).contains(&ratio), "Euler order: {ratio}");
    }
}
