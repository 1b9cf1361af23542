//! The adversary as a plant device: a [`Device`] that integrates
//! `x' = g (delta + u)` with the admissible `(g, delta)` the adversary
//! chooses from what a plant sees, so the real plant loop can be falsified.
//!
//! The device knows the loop's timing (plant step `h`, period `m` steps,
//! delay `d` steps): sample `k` is the state at tick `k m`, and the command
//! computed from it is due at tick `k m + d`. What it sees of the controller
//! is what any plant sees: the commands written to it (with the sample each
//! was computed from) and the safe command. Per interval and per delayed
//! sub-interval it realises the extreme the [`Plan`] asks for under the
//! command **in force** (`u_{k-1}` until `u_k` is written), so it stays an
//! admissible plant whatever the loop does; whether the loop did what the
//! timing says (samples at `k m`, commands written at `k m + d`, the sample
//! each command names) is counted in [`Seen`], for the tests to assert.
//!
//! While the push and the command are constant the rate is, and the state
//! at tick `n` of such a piece is computed from the piece's start as
//! `x_start + ((n - start) h) rate`: the Euler path of the exact solution,
//! rounded once per tick instead of accumulated step by step (near a fixed
//! point an increment `h rate` below half an ulp of `x` would otherwise be
//! lost at every step and freeze the state short of the boundary).

use crate::adversary::{decide, realise, Choice, Push};
use crate::problem::Problem;
use crate::witness::Plan;
use tauguard_core::observe::StepObserver;
use tauguard_core::plant::io::Never;
use tauguard_core::plant::{Actuator, Device, Measurement, Sensor, Tick};

/// The loop's timing as the device knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopTiming {
    /// Plant step, s.
    pub h: f64,
    /// Period, plant steps (at least one).
    pub period_steps: u64,
    /// Delay from a sample to its command's effect, plant steps (`<=` the
    /// period).
    pub delay_steps: u64,
}

/// What the device saw of the loop: everything a test needs to know that
/// the loop's timing was the one the adversary was built for.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Seen {
    /// Intervals started (samples latched at `k m`).
    pub samples: u64,
    /// Commands written.
    pub writes: u64,
    /// Commands written at another tick than `k m + d` of their interval.
    pub off_schedule_writes: u64,
    /// Commands whose sample is not the device's state at `k m`.
    pub foreign_samples: u64,
    /// Intervals announced ([`Device::prepare`]) at another tick than `k m`
    /// or with another state.
    pub misannounced: u64,
    /// The safe command put in force (at the start, by the watchdog).
    pub safe_holds: u64,
    /// Largest `|x|` over every tick.
    pub max_abs_x: f64,
}

/// An admissible plant driven by the adversary (module doc).
#[derive(Debug, Clone)]
pub struct AdversarialPlant {
    p: Problem,
    plan: Plan,
    t: LoopTiming,
    period: f64,
    delay: f64,
    /// Current tick and state.
    n: Tick,
    x: f64,
    /// The interval in progress: its index, sample and `u_{k-1}`.
    k: Option<u64>,
    x_k: f64,
    u_prev: f64,
    choice: Choice,
    /// The command in force.
    u: f64,
    /// The piece in progress: start tick and state, push, rate.
    start: Tick,
    x_start: f64,
    push: Option<Push>,
    rate: f64,
    seen: Seen,
}

impl AdversarialPlant {
    /// A plant at `x0` holding `u_safe` (the problem's), the adversary
    /// following `plan` for the loop timing `t`.
    pub fn new(p: Problem, plan: Plan, x0: f64, t: LoopTiming) -> AdversarialPlant {
        assert!(t.period_steps >= 1, "a period of at least one plant step");
        assert!(
            t.delay_steps <= t.period_steps,
            "delay {} steps > period {} steps: commands would queue",
            t.delay_steps,
            t.period_steps
        );
        AdversarialPlant {
            p,
            plan,
            t,
            period: t.period_steps as f64 * t.h,
            delay: t.delay_steps as f64 * t.h,
            n: 0,
            x: x0,
            k: None,
            x_k: x0,
            u_prev: p.u_safe,
            choice: Choice {
                delay_up: 1.0,
                fresh_up: 1.0,
            },
            u: p.u_safe,
            start: 0,
            x_start: x0,
            push: None,
            rate: 0.0,
            seen: Seen {
                max_abs_x: x0.abs(),
                ..Seen::default()
            },
        }
    }

    /// What the device saw so far.
    pub fn seen(&self) -> Seen {
        self.seen
    }

    /// The state now.
    pub fn x(&self) -> f64 {
        self.x
    }

    /// Start interval `k` when tick `n` is its sample `k m`.
    fn latch(&mut self) {
        if !self.n.is_multiple_of(self.t.period_steps) {
            return;
        }
        let k = self.n / self.t.period_steps;
        if self.k == Some(k) {
            return;
        }
        self.k = Some(k);
        self.x_k = self.x;
        self.u_prev = self.u;
        self.seen.samples += 1;
        if let Plan::Schedule(v) = &self.plan {
            self.choice = v.get(k as usize).copied().unwrap_or(Choice {
                delay_up: 1.0,
                fresh_up: 1.0,
            });
        }
        self.new_piece(None);
    }

    /// The push for the step from the current tick, decided from what the
    /// device has seen: the sample, the command in force, the time since
    /// the sample.
    fn decide_push(&self) -> Push {
        let i = self.n - self.k.map_or(0, |k| k * self.t.period_steps);
        let s = i as f64 * self.t.h;
        match &self.plan {
            // The command in force is u_{k-1} during the delay and u_k after
            // it; `decide` selects by `s`, so both arguments are the one in
            // force (a late command leaves u_{k-1} in force after D).
            Plan::Policy(pol) => decide(
                &self.p,
                *pol,
                self.x_k,
                self.u,
                self.u,
                s,
                self.period,
                self.delay,
            ),
            Plan::Schedule(_) => self.choice.push_at(s, self.period, self.delay),
        }
    }

    /// Begin a piece at the current tick with `push` (`None`: decided at
    /// the next step).
    fn new_piece(&mut self, push: Option<Push>) {
        self.start = self.n;
        self.x_start = self.x;
        self.push = push;
        if let Some(push) = push {
            let r = realise(&self.p, self.u, push);
            self.rate = r.g * (r.delta + self.u);
        }
    }

    /// One plant step, from tick `n` to `n + 1`.
    #[inline]
    fn step(&mut self) {
        self.latch();
        let push = self.decide_push();
        if self.push != Some(push) {
            self.new_piece(Some(push));
        }
        self.n += 1;
        self.x = self.x_start + ((self.n - self.start) as f64 * self.t.h) * self.rate;
        let a = self.x.abs();
        if a > self.seen.max_abs_x {
            self.seen.max_abs_x = a;
        }
    }
}

impl Sensor for AdversarialPlant {
    type Error = Never;

    fn read(&mut self, now: Tick) -> Result<Measurement, Never> {
        while self.n < now {
            self.step();
        }
        Ok(Measurement::scalar(self.n, self.x))
    }
}

impl Actuator for AdversarialPlant {
    type Error = Never;

    fn write(&mut self, u: f64, x_sampled: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.latch();
        self.seen.writes += 1;
        let due = self.k.map_or(0, |k| k * self.t.period_steps) + self.t.delay_steps;
        if now != due {
            self.seen.off_schedule_writes += 1;
        }
        if x_sampled.to_bits() != self.x_k.to_bits() {
            self.seen.foreign_samples += 1;
        }
        self.u = u;
        self.new_piece(None);
        Ok(now)
    }

    fn hold_safe(&mut self, u_safe: f64, now: Tick) -> Result<Tick, Never> {
        self.read(now)?;
        self.seen.safe_holds += 1;
        self.u = u_safe;
        self.new_piece(None);
        Ok(now)
    }
}

impl Device for AdversarialPlant {
    fn prepare(&mut self, from: Tick, steps: u64, x_k: f64) {
        let _ = steps;
        if from != self.n
            || !from.is_multiple_of(self.t.period_steps)
            || x_k.to_bits() != self.x.to_bits()
        {
            self.seen.misannounced += 1;
        }
    }

    fn advance(
        &mut self,
        from: Tick,
        to: Tick,
        obs: &mut StepObserver,
    ) -> Result<(Tick, Measurement), Never> {
        self.read(from)?;
        while self.n < to {
            self.step();
            if obs.observe(self.n, self.x) {
                break;
            }
        }
        Ok((self.n, Measurement::scalar(self.n, self.x)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adversary::Policy;
    use tauguard_core::control::LawConfig;

    fn samg1() -> Problem {
        Problem::new(LawConfig::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4, 0.0).unwrap()
    }

    #[test]
    fn the_delay_phase_is_driven_by_the_command_in_force() {
        // Policy Along, T = 10 steps, D = 4: u_{-1} = 0 (safe) pushes Up
        // (outward from x0 > 0, u = 0) at g2 (dbar + 0) = 6.6; after the
        // write of u_0 = -1 (along it: Down) g2 (-1 - 4.4) = -8.1.
        let t = LoopTiming {
            h: 1e-6,
            period_steps: 10,
            delay_steps: 4,
        };
        let mut d = AdversarialPlant::new(samg1(), Plan::Policy(Policy::Along), 0.001, t);
        d.hold_safe(0.0, 0).unwrap();
        let x4 = d.read(4).unwrap().x;
        assert!((x4 - (0.001 + 4e-6 * 6.6)).abs() < 1e-18, "{x4}");
        d.write(-1.0, 0.001, 4).unwrap();
        let x10 = d.read(10).unwrap().x;
        assert!((x10 - (x4 - 6e-6 * 8.1)).abs() < 1e-18, "{x10}");
        let s = d.seen();
        assert_eq!((s.samples, s.writes, s.off_schedule_writes), (1, 1, 0));
        assert_eq!(s.foreign_samples, 0);
        // a late write and a foreign sample are counted
        d.write(-1.0, 0.5, 15).unwrap();
        let s = d.seen();
        assert_eq!(
            (s.samples, s.off_schedule_writes, s.foreign_samples),
            (2, 1, 1)
        );
    }

    #[test]
    fn a_piece_does_not_freeze_below_half_an_ulp_per_step() {
        // Up from just below b4 with u = -4.4 + 1e-13: rate 1.5e-13, so
        // h rate = 1.5e-19 per step, below half an ulp of x (8.7e-19):
        // step by step the state would not move; per piece it
        // moves by 1.5e-16 in 1000 steps.
        let t = LoopTiming {
            h: 1e-6,
            period_steps: 1000,
            delay_steps: 1000,
        };
        let x0 = 0.008;
        let mut d = AdversarialPlant::new(samg1(), Plan::Policy(Policy::Up), x0, t);
        d.hold_safe(-4.4 + 1e-13, 0).unwrap();
        let x = d.read(1000).unwrap().x;
        let want = x0 + 1e-3 * 1.5 * (4.4 + (-4.4 + 1e-13));
        assert_eq!(x, want);
        assert!(x - x0 > 1e-16);
        // the same steps accumulated one at a time do not move at all
        let mut y = x0;
        for _ in 0..1000 {
            y += 1e-6 * (1.5 * (4.4 + (-4.4 + 1e-13)));
        }
        assert_eq!(y, x0);
    }
}
