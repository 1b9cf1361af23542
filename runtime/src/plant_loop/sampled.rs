//! Sampled schedules, where the plant is the time master: it takes sample
//! `k` at a planned step and gets `u_k` before it goes on, either computed
//! at once ([`InProcess`]: the engine, replay) or asked of the controller
//! process ([`crate::shell`]'s link source: lockstep). The plan is periodic
//! (`tau/h` steps, with the scenario's injected faults) or recorded (a
//! realtime run's `timing.csv`, for replay).

use super::{Pending, PlantLoop};
use crate::control::{Controller, Law, Sample};
use crate::outcome::End;
use crate::plant::{Device, Tick};
use crate::records::Records;
use crate::rows::{Status, TimingRow};
use crate::stop::StopFlag;
use tauguard_core::observe::SincePublished;
use tauguard_core::state::StateVec;

/// Where `u_k` comes from.
pub trait CommandSource {
    /// Sample `k` was taken at `step`: the sliding variable `sigma` of the
    /// state `x`. Compute `u_k` or ask for it (the plant evaluates its
    /// forcing after this, while it waits).
    fn request(&mut self, k: u64, step: Tick, sigma: f64, x: &StateVec) -> Result<(), End>;
    /// What the sliding variable did since the previous sample, and the
    /// effect step of the command in force (a source that publishes states
    /// reports them; default: nothing).
    fn since(&mut self, since: SincePublished, effect_step: Option<Tick>) {
        let _ = (since, effect_step);
    }
    /// The command `u_k`.
    fn receive(&mut self, k: u64) -> Result<f64, End>;
}

/// A controller in the plant's own process (the paper's law by default).
#[derive(Debug, Clone)]
pub struct InProcess<C: Controller = Law> {
    ctrl: C,
    safe: f64,
    h: f64,
    u: f64,
    /// States that were not finite: the controller was not run on them.
    pub non_finite_states: u64,
}

impl<C: Controller> InProcess<C> {
    /// The controller, the plant step `h` (for `t_k`), and the command to
    /// send instead of running it on a non-finite state (as the controller
    /// process does).
    pub fn new(ctrl: C, h: f64, safe: f64) -> Self {
        InProcess {
            ctrl,
            safe,
            h,
            u: safe,
            non_finite_states: 0,
        }
    }

    /// `u_k` for sample `k` taken at `step`.
    #[inline]
    pub fn compute(&mut self, k: u64, step: Tick, sigma: f64, x: &StateVec) -> f64 {
        if sigma.is_finite() && x.is_finite() {
            self.ctrl.step(&Sample {
                k,
                t: step as f64 * self.h,
                sigma,
                state: x,
            })
        } else {
            self.non_finite_states += 1;
            self.safe
        }
    }
}

impl<C: Controller> CommandSource for InProcess<C> {
    #[inline]
    fn request(&mut self, k: u64, step: Tick, sigma: f64, x: &StateVec) -> Result<(), End> {
        self.u = self.compute(k, step, sigma, x);
        Ok(())
    }
    #[inline]
    fn receive(&mut self, _k: u64) -> Result<f64, End> {
        Ok(self.u)
    }
}

/// Run the periodic plan to the scenario's end: sample every `tau/h` steps
/// (plus an injected stretch), the command due `delay` steps after its
/// sample (commands queue in order when the delay is longer than a period),
/// dropped ones never applied. `progress(fraction)` is called about a
/// hundred times.
pub fn run_periodic<D: Device, R: Records, C: CommandSource>(
    lp: &mut PlantLoop<'_, D, R>,
    src: &mut C,
    stop: &StopFlag,
    mut progress: impl FnMut(f64),
) -> End {
    let scn = lp.scn;
    let (m, total) = (scn.steps_per_sample, scn.total_steps);
    let every = (scn.samples / 100).max(1);
    let offset = scn.actuation.offset_steps();
    let mut k = 0u64;
    loop {
        let n = lp.n();
        if n >= total {
            progress(1.0);
            return End::Completed;
        }
        if stop.requested() {
            return End::interrupted(stop, false, lp.command().1, n);
        }
        let x = lp.x();
        let f = lp.plan().at(k);
        let len = (m + f.stretch_steps).min(total - n);
        lp.note_faults(k, n, f);
        lp.on_sample(k, lp.x_tick(), x);
        let state = *lp.state();
        src.since(lp.since_published(), lp.effect_step());
        if let Err(e) = src.request(k, n, x, &state) {
            return e;
        }
        lp.dev.prepare(n, len, x);
        lp.rec.idle();
        let u = match src.receive(k) {
            Ok(u) => u,
            Err(e) => return e,
        };
        if f.drop {
            lp.counters.dropped_by_faults += 1;
        } else {
            lp.queue(Pending {
                k,
                // The step the value belongs to: a lagging sensor's lag is
                // input delay too.
                sample_step: lp.x_tick(),
                effect_step: n + offset + f.delay_steps,
                u,
                x_sampled: x,
                pick_ns: 0,
                transport_ns: 0,
            });
        }
        if let Err(e) = lp.run_until(n + len, 0) {
            return End::Failed(e);
        }
        if k.is_multiple_of(every) {
            progress(k as f64 / scn.samples.max(1) as f64);
        }
        k += 1;
    }
}

/// Re-run a realtime run's recorded timing over `total_steps`: each applied
/// command computed in process from the state at the step the controller
/// sampled, applied at the step it took effect; the watchdog's safe command
/// where it engaged. Superseded commands never drove a step and are skipped.
pub fn run_recorded<D: Device, R: Records, C: Controller>(
    lp: &mut PlantLoop<'_, D, R>,
    law: &mut InProcess<C>,
    timing: &[TimingRow],
    total_steps: Tick,
) -> End {
    let mut cmds: Vec<&TimingRow> = timing
        .iter()
        .filter(|r| matches!(r.status, Status::Applied | Status::Final))
        .collect();
    cmds.sort_by_key(|r| (r.effect_step, r.k));
    let mut safe: Vec<Tick> = timing
        .iter()
        .filter(|r| r.status == Status::Watchdog)
        .map(|r| r.effect_step)
        .collect();
    safe.sort_unstable();
    // Ticks at which the loop must stop: samples to latch, safe commands.
    let mut stops: Vec<(Tick, u8)> = cmds
        .iter()
        .map(|r| (r.state_step, 0u8))
        .chain(safe.iter().map(|&s| (s, 1u8)))
        .collect();
    stops.sort_unstable();
    stops.dedup();
    let mut ci = 0;
    for (tick, what) in stops {
        if tick > total_steps {
            break;
        }
        if let Err(e) = lp.run_until(tick, 0) {
            return End::Failed(e);
        }
        if what == 1 {
            // The realtime loop engages after applying what was due.
            if let Err(e) = lp.engage_safe(0) {
                return End::Failed(e);
            }
            continue;
        }
        let x = lp.x();
        // Every command sampled here, in the order it took effect.
        while ci < cmds.len() && cmds[ci].state_step <= tick {
            let r = cmds[ci];
            ci += 1;
            if r.state_step < tick {
                continue;
            }
            lp.on_sample(r.k, tick, x);
            let state = *lp.state();
            let u = law.compute(r.k, tick, x, &state);
            lp.queue(Pending {
                k: r.k,
                sample_step: tick,
                effect_step: r.effect_step,
                u,
                x_sampled: x,
                pick_ns: 0,
                transport_ns: 0,
            });
        }
    }
    match lp.run_until(total_steps, 0) {
        Ok(()) => End::Completed,
        Err(e) => End::Failed(e),
    }
}
