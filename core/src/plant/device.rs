//! The simulated plant as a [`Device`]: what the loops drive when no
//! hardware is attached, with a fast path for blocks of steps.
//!
//! Two ways through the steps, chosen by the loop, both with the same
//! arithmetic as [`SimPlant::step`]:
//! - a hold interval announced by [`Device::prepare`] re-anchors the forcing
//!   at its first step and evaluates it a chunk at a time into a grid
//!   (the lockstep loops, whose intervals start at samples); Euler then
//!   advances a block of steps at a time ([`super::kernel`]) and the
//!   observer watches the block at once;
//! - without announcements (the realtime loop) each step evaluates its
//!   forcing as it goes, re-anchored every [`REANCHOR_EVERY`] steps (six
//!   libm calls, kept off the command steps, which are the busiest).

use super::io::{Actuator, Device, Measurement, Never, Sensor, Tick};
use super::kernel::{prefix_sums, ChunkSegment};
use super::model::{ForcingTables, TABLE_POINTS};
use super::sim::{Integrator, SimPlant};
use crate::observe::StepObserver;

/// Re-anchor the forcing every this many steps when no hold was announced.
pub const REANCHOR_EVERY: u64 = 1 << 12;

/// Steps of forcing evaluated at a time in a prepared hold.
const CHUNK: usize = TABLE_POINTS;
/// `1.0, 2.0, ..., CHUNK`: how many steps a running sum has taken.
const COUNTS: [f64; CHUNK] = {
    let mut k = [0.0; CHUNK];
    let mut j = 0;
    while j < CHUNK {
        k[j] = (j + 1) as f64;
        j += 1;
    }
    k
};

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
    /// RK4's grid of `(g, delta)`.
    grid: [(f64, f64); GRID],
    /// Euler: the chunk's running sums of `h g` and `h g delta`, the
    /// segment in force and the states of a block.
    sum_a: [f64; CHUNK],
    sum_b: [f64; CHUNK],
    seg: ChunkSegment,
    xs: [f64; CHUNK],
    /// Steps the grid holds, and the next one to take.
    grid_steps: usize,
    grid_next: usize,
    /// Euler's forcing, a chunk at a time (built at the first announced
    /// hold: the realtime plant never announces one).
    tables: Option<ForcingTables>,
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
            sum_a: [0.0; CHUNK],
            sum_b: [0.0; CHUNK],
            seg: ChunkSegment::start(x0, f64::NAN, 0, &[], &[]),
            xs: [0.0; CHUNK],
            grid_steps: 0,
            grid_next: 0,
            tables: None,
        }
    }

    /// Whether the plant integrates with Euler (the block kernel's).
    #[inline(always)]
    fn euler(&self) -> bool {
        self.plant.model().integrator == Integrator::Euler
    }

    /// The plant inside.
    pub fn plant(&self) -> &SimPlant {
        &self.plant
    }

    /// Evaluate the next chunk of the announced hold's forcing.
    fn refill(&mut self, first: bool) {
        let end = self.prepared_end.unwrap_or(0);
        let steps = (end - self.plant.steps()).min(CHUNK as u64) as usize;
        let before = core::mem::replace(&mut self.grid_steps, steps);
        self.grid_next = 0;
        if self.euler() {
            let m = *self.plant.model();
            let tables = self
                .tables
                .get_or_insert_with(|| ForcingTables::new(m.gain, m.disturbance, m.h));
            // Each chunk anchored exactly at its first step.
            let (a, b) = (&mut self.sum_a[..steps], &mut self.sum_b[..steps]);
            let step = tables.euler_grid(self.plant.steps(), self.plant.held_sign(), a, b);
            match step {
                // The running sums of one value are its multiples.
                Some(c) => a.iter_mut().zip(&COUNTS).for_each(|(v, k)| *v = c * k),
                None => prefix_sums(a),
            }
            prefix_sums(b);
            self.seg = ChunkSegment::start(self.plant.x(), self.u, 0, a, b);
            return;
        }
        let mut i = 0;
        if !first {
            // RK4 steps share their end points: the last point of the chunk
            // before is the first of this one.
            self.grid[0] = self.grid[2 * before];
            i = 1;
        }
        let count = self.plant.grid_points(steps as u64) - i;
        let grid = &mut self.grid;
        self.plant.forcing_points(count, first, |p| {
            grid[i] = p;
            i += 1;
        });
    }

    /// Whether the next step is one of an announced hold (its forcing in
    /// the grid, or to be evaluated into it).
    #[inline(always)]
    fn in_prepared_hold(&self) -> bool {
        self.prepared_end
            .is_some_and(|end| self.plant.steps() < end)
    }

    /// Euler in an announced hold: the states of the `len` steps from
    /// chunk index `j` into `xs` (a new segment first when the command
    /// changed).
    #[inline(always)]
    fn euler_states(&mut self, j: usize, len: usize) {
        if !self.seg.holds(self.u) {
            self.seg = ChunkSegment::start(self.plant.x(), self.u, j, &self.sum_a, &self.sum_b);
        }
        let r = j..j + len;
        self.seg
            .states(&self.sum_a[r.clone()], &self.sum_b[r], &mut self.xs[..len]);
    }

    /// Euler in an announced hold: up to `to - from` steps (at most the
    /// rest of the grid's chunk) as one block, watched at once. Returns the
    /// tick reached and whether the observer asked to stop there.
    #[inline]
    fn euler_block(&mut self, from: Tick, to: Tick, obs: &mut StepObserver) -> (Tick, bool) {
        if self.grid_next == self.grid_steps {
            self.refill(false);
        }
        let j = self.grid_next;
        let len = ((to - from) as usize).min(self.grid_steps - j);
        self.euler_states(j, len);
        let stop = obs.observe_block(from, &self.xs[..len]);
        let used = stop.map_or(len, |i| i + 1);
        self.plant.euler_take(used as u64, self.xs[used - 1]);
        self.grid_next += used;
        (from + used as u64, stop.is_some())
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
                if self.euler() {
                    self.euler_states(j, 1);
                    self.plant.euler_take(1, self.xs[0]);
                    return self.xs[0];
                }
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
    /// The paper's plant: `g` and `delta` of the scenario's model, which
    /// validation holds inside the declared bounds.
    fn keeps_declared_bounds(&self) -> bool {
        true
    }

    fn prepare(&mut self, from: Tick, steps: u64, x_k: f64) {
        debug_assert_eq!(from, self.plant.steps(), "prepare at the current step");
        if self.euler() {
            // The tables anchor each chunk themselves, and each chunk starts
            // its own segment; the step-by-step forcing re-anchors when a
            // hold runs out.
            self.plant.hold_sample(x_k);
        } else {
            self.plant.begin_hold(x_k);
        }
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
        while n < to {
            if self.euler() && self.in_prepared_hold() {
                let (reached, stop) = self.euler_block(n, to, obs);
                n = reached;
                if stop {
                    break;
                }
                continue;
            }
            let x = self.step_once();
            n += 1;
            if obs.observe(n, x) {
                break;
            }
        }
        Ok((n, Measurement::scalar(n, self.plant.x())))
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
        for integrator in [Integrator::Rk4] {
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

    /// Euler in prepared holds (blocks from the tables, any hold length,
    /// chunked at 512) agrees with libm's Euler step by step to 1e-12
    /// relative, and a hold read step by step gives the bits of the
    /// blocks the observer saw.
    #[test]
    fn euler_blocks_agree_with_libm_and_with_single_steps() {
        let m = model(Integrator::Euler);
        for steps in [138u64, 512, 513, 6200] {
            let mut dev = SimDevice::new(SimPlant::new(m), 0.0);
            let mut single = SimDevice::new(SimPlant::new(m), 0.0);
            let mut obs = StepObserver::new(InvarianceWatch::new(1.0, None), 1e-6, 1, 1);
            let mut x = m.x0;
            for k in 0..20u64 {
                let u = -0.3 * k as f64 + 2.0;
                let from = k * steps;
                let held = crate::theory::sign(x);
                for n in from..from + steps {
                    let t = n as f64 * m.h;
                    x += m.h * (m.gain.eval(t) * (m.disturbance.eval(t, held) + u));
                }
                dev.prepare(from, steps, dev.plant().x());
                dev.write(u, 0.0, from).unwrap();
                let mut n = from;
                while n < from + steps {
                    n = dev.advance(n, from + steps, &mut obs).unwrap().0;
                }
                single.prepare(from, steps, single.plant().x());
                single.write(u, 0.0, from).unwrap();
                let r = single.read(from + steps).unwrap();
                let y = dev.plant().x();
                assert_eq!(r.x.to_bits(), y.to_bits(), "{steps} k={k}");
                assert!(
                    (x - y).abs() <= 1e-12 * x.abs(),
                    "{steps} k={k}: {x} vs {y}"
                );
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
