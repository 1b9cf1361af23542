//! The simulated plant as a [`Device`]: what the loops drive when no
//! hardware is attached, with a fast path for blocks of steps.
//!
//! Two ways through the steps, chosen by the loop, both with the same
//! arithmetic as [`SimPlant::step`]:
//! - a hold interval announced by [`Device::prepare`] re-anchors the forcing
//!   at its first step and evaluates it a chunk at a time into a grid
//!   (the lockstep loops, whose intervals start at samples);
//! - without announcements (the realtime loop) each step evaluates its
//!   forcing as it goes, re-anchored every [`REANCHOR_EVERY`] steps (six
//!   libm calls, kept off the command steps, which are the busiest).

use super::io::{Actuator, Device, Measurement, Never, Sensor, Tick};
use super::sim::{Integrator, SimPlant};
use crate::observe::StepObserver;

/// Re-anchor the forcing every this many steps when no hold was announced.
pub const REANCHOR_EVERY: u64 = 1 << 12;

/// Steps of forcing evaluated at a time in a prepared hold.
const CHUNK: usize = 512;
/// Grid points of a chunk (RK4 uses two per step plus the shared end).
const GRID: usize = 2 * CHUNK + 1;

/// The simulated plant as a device.
#[derive(Debug, Clone)]
pub struct SimDevice {
    plant: SimPlant,
    u: f64,
    last_anchor: Tick,
    /// End (exclusive) of the announced hold, when one is in force.
    prepared_end: Option<Tick>,
    grid: [(f64, f64); GRID],
    /// Steps the grid holds, and the next one to take.
    grid_steps: usize,
    grid_next: usize,
}

impl SimDevice {
    /// A device at the model's `x0`, holding `u0` (the safe command).
    pub fn new(plant: SimPlant, u0: f64) -> Self {
        let mut plant = plant;
        let x0 = plant.x();
        plant.begin_hold(x0);
        SimDevice {
            plant,
            u: u0,
            last_anchor: 0,
            prepared_end: None,
            grid: [(0.0, 0.0); GRID],
            grid_steps: 0,
            grid_next: 0,
        }
    }

    /// The plant inside.
    pub fn plant(&self) -> &SimPlant {
        &self.plant
    }

    /// Evaluate the next chunk of the announced hold's forcing.
    fn refill(&mut self, first: bool) {
        let end = self.prepared_end.unwrap_or(0);
        let steps = (end - self.plant.steps()).min(CHUNK as u64) as usize;
        let rk4 = self.plant.model().integrator == Integrator::Rk4;
        let mut i = 0;
        if rk4 && !first {
            // RK4 steps share their end points: the last point of the chunk
            // before is the first of this one.
            self.grid[0] = self.grid[2 * self.grid_steps];
            i = 1;
        }
        let count = self.plant.grid_points(steps as u64) - i;
        let grid = &mut self.grid;
        self.plant.forcing_points(count, first, |p| {
            grid[i] = p;
            i += 1;
        });
        self.grid_steps = steps;
        self.grid_next = 0;
    }

    /// One plant step with the command in force.
    #[inline(always)]
    fn step_once(&mut self) -> f64 {
        if let Some(end) = self.prepared_end {
            if self.plant.steps() < end {
                if self.grid_next == self.grid_steps {
                    self.refill(false);
                }
                let j = self.grid_next;
                self.grid_next += 1;
                return self.plant.step_on(self.u, &self.grid, j);
            }
            // The hold ran out without a new one: go on step by step from
            // a fresh anchor.
            self.prepared_end = None;
            self.plant.reanchor();
            self.last_anchor = self.plant.steps();
        }
        if self.plant.steps() - self.last_anchor >= REANCHOR_EVERY {
            self.plant.reanchor();
            self.last_anchor = self.plant.steps();
        }
        self.plant.step(self.u)
    }
}

impl Sensor for SimDevice {
    type Error = Never;
    #[inline]
    fn read(&mut self, now: Tick) -> Result<Measurement, Never> {
        while self.plant.steps() < now {
            self.step_once();
        }
        Ok(Measurement::scalar(self.plant.steps(), self.plant.x()))
    }
}

impl Actuator for SimDevice {
    type Error = Never;
    #[inline]
    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u;
        self.plant.hold_sample(x_sampled);
        Ok(now)
    }
    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.u = u_safe;
        Ok(now)
    }
}

impl Device for SimDevice {
    fn prepare(&mut self, from: Tick, steps: u64, x_k: f64) {
        debug_assert_eq!(from, self.plant.steps(), "prepare at the current step");
        self.plant.begin_hold(x_k);
        self.last_anchor = from;
        self.prepared_end = Some(from + steps);
        self.refill(true);
    }

    #[inline]
    fn advance(
        &mut self,
        from: Tick,
        to: Tick,
        obs: &mut StepObserver,
    ) -> Result<(Tick, Measurement), Never> {
        debug_assert_eq!(from, self.plant.steps());
        let mut n = from;
        let mut x = self.plant.x();
        while n < to {
            x = self.step_once();
            n += 1;
            if obs.observe(n, x) {
                break;
            }
        }
        Ok((n, Measurement::scalar(n, x)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::invariance::InvarianceWatch;
    use crate::plant::{DisturbanceModel, GainModel, PaperModel};

    fn model(integrator: Integrator) -> PaperModel {
        PaperModel {
            gain: GainModel::Switching { g1: 1.0, g2: 1.5 },
            disturbance: DisturbanceModel::Paper { dbar: 4.4 },
            integrator,
            h: 1e-6,
            x0: 0.005,
        }
    }

    /// A prepared hold longer than a chunk gives the bits of a whole-hold
    /// grid (the interval of lvb is 6200 steps; chunks are 512).
    #[test]
    fn chunked_holds_give_the_bits_of_a_whole_grid() {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            for steps in [138u64, 512, 513, 6200] {
                let mut a = SimPlant::new(model(integrator));
                let mut dev = SimDevice::new(SimPlant::new(model(integrator)), 0.0);
                let mut obs = StepObserver::new(InvarianceWatch::new(1.0, None), 1e-6, 1, 1);
                let mut grid = Vec::new();
                for k in 0..5u64 {
                    let u = -0.3 * k as f64;
                    grid.clear();
                    a.prepare_hold(a.x(), steps, |p| grid.push(p));
                    for j in 0..steps as usize {
                        a.step_on(u, &grid, j);
                    }
                    let from = k * steps;
                    dev.prepare(from, steps, dev.plant().x());
                    dev.write(u, 0.0, from).unwrap();
                    let mut n = from;
                    while n < from + steps {
                        n = dev.advance(n, from + steps, &mut obs).unwrap().0;
                    }
                    assert_eq!(
                        a.x().to_bits(),
                        dev.plant().x().to_bits(),
                        "{integrator:?} {steps} k={k}"
                    );
                }
            }
        }
    }

    /// Without announced holds the device steps as the realtime plant did:
    /// re-anchored every REANCHOR_EVERY steps, the same bits as stepping.
    #[test]
    fn unprepared_steps_reanchor_on_their_own_cadence() {
        let mut a = SimPlant::new(model(Integrator::Euler));
        a.begin_hold(a.x());
        let mut dev = SimDevice::new(SimPlant::new(model(Integrator::Euler)), 0.7);
        for n in 0..3 * REANCHOR_EVERY {
            if n > 0 && n % REANCHOR_EVERY == 0 {
                a.reanchor();
            }
            a.step(0.7);
        }
        let m = dev.read(3 * REANCHOR_EVERY).unwrap();
        assert_eq!(m.x.to_bits(), a.x().to_bits());
    }
}
