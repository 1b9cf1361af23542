//! The realtime schedule: the plant ticks at `h` against a clock on its own
//! core and nobody waits for anybody. Each tick it takes the commands that
//! arrived (effective on arrival, or at their deadline with deadline
//! actuation), applies what is due, runs the watchdog, advances one step and
//! publishes its state.
//!
//! Catch-up policy: a step is due at `t0 + (n+1) h`. When the plant is
//! behind (the VM stalled it), it runs the overdue steps back to back, each
//! with the command current when that step runs, until it is on time again;
//! every step that ran more than one h late is counted, with the largest
//! deficit. Simulated time never skips. While behind, the state is
//! published every 32 steps instead of every step.
//!
//! Deadline actuation (logical execution time): the plant latches the state
//! of step `k m` as sample `k` and publishes only those; it applies `u_k`
//! exactly at step `k m + D`. A command that arrives after that is applied
//! on arrival and counted late.

use super::{Pending, PlantLoop};
use crate::histo::NsHistogram;
use crate::outcome::End;
use crate::plant::{Device, Tick};
use crate::records::Records;
use crate::report::{CatchUp, CostTables};
use crate::scenario::Actuation;
use crate::stop::StopFlag;
use crate::timing::Clock;
use crate::transport::{msg, PlantLink, PlantState};

/// Delay between the handshake and plant step 0, so the controller can
/// read the start time and sleep until it.
pub const START_DELAY_NS: u64 = 50_000_000;
/// How often the plant looks for the controller's warm-up before it
/// rehearses.
const WARM_UP_POLL_NS: u64 = 100_000;
/// How long before step 0 the plant rehearses its publication.
const REHEARSAL_NS: u64 = 2_000_000;
/// A rehearsal publication every this often; the last one comes at least
/// two of these before step 0, so none is left for the controller's
/// first tick (it stops draining one of these before step 0).
const REHEARSAL_PUBLISH_NS: u64 = 100_000;
/// While catching up, publish the state every this many steps.
const CATCH_UP_PUBLISH: u64 = 32;
/// Measure the cost of one publication every this many steps.
const PUBLISH_COST_EVERY: u64 = 256;
/// Look at a silent controller's liveness every this many ns.
const PEER_CHECK_NS: u64 = 20_000_000;
/// A tick this much later than the one before is the plant's own stall
/// (descheduled, the VM paused): a time it could not hear the controller,
/// which does not count as the controller's silence.
const OWN_STALL_NS: u64 = 10_000_000;

/// What a tick heard from the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Heard {
    /// Nothing.
    Nothing,
    /// That it is alive (a warm-up, a heartbeat), no command.
    Alive,
    /// At least one command.
    Command,
}

/// What the realtime schedule measured of itself.
#[derive(Debug, Clone, Default)]
pub struct RealtimeCosts {
    /// Catch-up accounting.
    pub catch_up: CatchUp,
    /// One plant step (command check, integration, watch, publish), ns.
    pub step_cost_ns: NsHistogram,
    /// The steps that applied a command, ns.
    pub command_step_cost_ns: NsHistogram,
    /// One publication of the state, ns (every 256 steps).
    pub publish_cost_ns: NsHistogram,
    /// The controller said it ended.
    pub controller_done: bool,
    /// CLOCK_MONOTONIC of step 0.
    pub t0_ns: u64,
    /// Publications.
    pub published: u64,
    /// The controller's warm-up command came before step 0.
    pub warmed_up: bool,
}

impl RealtimeCosts {
    /// The tables, for step `h_ns`.
    pub fn tables(&self, h_ns: u64) -> CostTables {
        let sc = self.step_cost_ns.percentiles();
        CostTables {
            catch_up: self.catch_up,
            step_cost_ns: sc,
            step_budget_use: (
                sc.p50 as f64 / h_ns.max(1) as f64,
                sc.p99 as f64 / h_ns.max(1) as f64,
            ),
            command_step_cost_ns: self.command_step_cost_ns.percentiles(),
            publish_cost_ns: self.publish_cost_ns.percentiles(),
            warmed_up: self.warmed_up,
        }
    }
}

/// The plant's realtime schedule over its link.
pub struct Realtime<'a, K: Clock> {
    /// The link.
    pub link: &'a mut PlantLink,
    /// The clock (monotonic; a simulated one runs unpaced).
    pub clock: K,
    /// SIGINT/SIGTERM.
    pub stop: StopFlag,
    /// Seconds of controller silence before it is declared hung.
    pub peer_timeout: f64,
    /// Costs.
    pub costs: RealtimeCosts,
    /// Publication counter.
    pub seq: u64,
    /// The run's tag: commands carrying another are refused.
    pub run_tag: u64,
    /// The latest step whose state was published: a command echoing a
    /// later one is refused (its delay would be counted from a sample that
    /// never was, and would saturate to 0).
    pub published_step: Tick,
}

impl<K: Clock> Realtime<'_, K> {
    /// Publish the state as `seq` of `step`, with `flags` (a latched
    /// sample, a rehearsal) besides the safe state's.
    fn publish<D: Device, R: Records>(
        &mut self,
        lp: &mut PlantLoop<'_, D, R>,
        seq: u64,
        step: Tick,
        flags: u32,
        now: u64,
    ) -> Result<(), End> {
        let (u, k) = lp.command();
        let mut m = PlantState::new();
        m.flags = flags;
        if lp.safe() {
            m.flags |= msg::STATE_SAFE;
        }
        m.seq = seq;
        m.step = step;
        m.t = step as f64 * lp.scn.plant.h;
        let state = *lp.state();
        m.set_state(lp.x(), &state);
        let since = lp.since_published();
        m.sigma_min = since.min;
        m.sigma_max = since.max;
        m.first_exit = since.first_exit;
        m.u_applied = u;
        m.u_k = k.unwrap_or(msg::NO_COMMAND);
        m.u_effect_step = lp.effect_step().unwrap_or(msg::NO_COMMAND);
        m.mono_ns = now;
        m.t0_ns = self.costs.t0_ns;
        self.costs.published += 1;
        self.published_step = self.published_step.max(step);
        self.link.send(m).map_err(|e| End::Failed(e.into()))
    }

    /// Until shortly before step 0 at `t0`: take the controller's warm-up
    /// commands (see [`msg::CMD_WARMUP`]), and in the last
    /// [`REHEARSAL_NS`] publish the t0 message again every
    /// [`REHEARSAL_PUBLISH_NS`] as a rehearsal ([`msg::STATE_WARMUP`]).
    /// Measured here: with the publish path cold, sample 0 reached the
    /// controller 20 us after step 0 (1-2 us afterwards). A controller that
    /// stops before the start is heard too; one that sends no warm-up
    /// costs nothing.
    fn warm_up<D: Device, R: Records>(
        &mut self,
        lp: &mut PlantLoop<'_, D, R>,
        t0: u64,
    ) -> Result<(), End> {
        let until = t0.saturating_sub(REHEARSAL_PUBLISH_NS * 2);
        let rehearse_from = t0.saturating_sub(REHEARSAL_NS);
        let mut next_publish = rehearse_from;
        loop {
            let now = self.clock.now_ns();
            if now >= until {
                return Ok(());
            }
            match self.link.try_recv() {
                Ok(Some(c)) if c.flags & msg::CMD_WARMUP != 0 => self.costs.warmed_up = true,
                Ok(Some(c)) if c.flags & msg::CMD_FINAL != 0 => {
                    self.costs.controller_done = true;
                    if c.flags & msg::CMD_STOP != 0 {
                        return Err(End::interrupted(&self.stop, true, None, lp.n()));
                    }
                }
                Ok(Some(_)) => lp.counters.foreign_commands += 1,
                Ok(None) if now < rehearse_from => {
                    self.clock.wait_until(now + WARM_UP_POLL_NS);
                }
                Ok(None) => {}
                Err(e) => return Err(End::Failed(e.into())),
            }
            if now >= next_publish {
                next_publish = now + REHEARSAL_PUBLISH_NS;
                self.publish(lp, 0, 0, msg::STATE_WARMUP, now)?;
            }
        }
    }

    /// Take the commands that arrived; returns what was heard.
    fn receive<D: Device, R: Records>(
        &mut self,
        lp: &mut PlantLoop<'_, D, R>,
        last_k: &mut Option<u64>,
        now: u64,
    ) -> Result<Heard, End> {
        let n = lp.n();
        let mut got = Heard::Nothing;
        loop {
            let c = match self.link.try_recv() {
                Ok(Some(c)) => c,
                Ok(None) => return Ok(got),
                Err(e) => return Err(End::Failed(e.into())),
            };
            if c.flags & msg::CMD_FINAL != 0 {
                self.costs.controller_done = true;
                if c.flags & msg::CMD_STOP != 0 {
                    return Err(End::interrupted(&self.stop, true, lp.command().1, n));
                }
                continue;
            }
            if c.flags & msg::CMD_WARMUP != 0 {
                // A heartbeat is no warm-up: the controller is past its
                // last tick, alive, waiting for this side's end.
                if c.flags & msg::CMD_ALIVE == 0 {
                    self.costs.warmed_up = true;
                }
                if got == Heard::Nothing {
                    got = Heard::Alive;
                }
                continue;
            }
            if c.run_tag != self.run_tag {
                lp.counters.foreign_commands += 1;
                continue;
            }
            if c.state_step > self.published_step {
                lp.counters.unpublished_echoes += 1;
                continue;
            }
            if last_k.is_some_and(|l| c.k <= l) {
                if Some(c.k) == *last_k {
                    lp.counters.duplicate_commands += 1;
                } else {
                    lp.counters.out_of_order_commands += 1;
                }
                continue;
            }
            *last_k = Some(c.k);
            let f = lp.plan().at(c.k);
            lp.note_faults(c.k, c.state_step, f);
            if f.drop {
                lp.counters.dropped_by_faults += 1;
                continue;
            }
            let mut effect = n + f.delay_steps;
            if let Actuation::Deadline { offset_steps } = lp.scn.actuation {
                let due = c.state_step + offset_steps;
                if due < n {
                    lp.counters.late_commands += 1;
                }
                effect = effect.max(due);
            }
            lp.on_sample(c.k, c.state_step, c.sigma_sampled);
            lp.queue(Pending {
                k: c.k,
                sample_step: c.state_step,
                effect_step: effect,
                u: c.u,
                x_sampled: c.sigma_sampled,
                pick_ns: now,
                transport_ns: now.saturating_sub(c.publish_ns),
            });
            got = Heard::Command;
        }
    }

    /// Run the plant from the handshake to the scenario's end.
    pub fn run<D: Device, R: Records>(&mut self, lp: &mut PlantLoop<'_, D, R>) -> End {
        let mut pace = match self.start(lp) {
            Ok(p) => p,
            Err(e) => return e,
        };
        while lp.n() < lp.scn.total_steps {
            if self.stop.requested() {
                return End::interrupted(&self.stop, false, lp.command().1, lp.n());
            }
            let now = self.pace(&mut pace, lp.n());
            if let Err(e) = self.tick(lp, &mut pace, now) {
                return e;
            }
        }
        End::Completed
    }

    /// Publish the t0 state, take the warm-up and wait for step 0.
    fn start<D: Device, R: Records>(&mut self, lp: &mut PlantLoop<'_, D, R>) -> Result<Pace, End> {
        let scn = lp.scn;
        let t0 = self.clock.now_ns() + START_DELAY_NS;
        self.costs.t0_ns = t0;
        // The first state tells the controller when step 0 is.
        self.publish(lp, 0, 0, 0, t0)?;
        self.seq = 1;
        self.warm_up(lp, t0)?;
        self.clock.wait_until(t0);
        Ok(Pace {
            t0,
            h_ns: scn.h_ns(),
            latch: matches!(scn.actuation, Actuation::Deadline { .. }),
            watchdog_steps: scn.watchdog_steps(),
            silence_ns: (self.peer_timeout * 1e9) as u64,
            last_k: None,
            last_heard_ns: t0,
            prev_tick_ns: t0,
            next_peer_check: t0,
            was_late: false,
        })
    }

    /// Wait until step `n` is due, or count it late; returns the time.
    #[inline]
    fn pace(&mut self, p: &mut Pace, n: Tick) -> u64 {
        let due = p.t0 + (n + 1) * p.h_ns;
        match self.clock.now_ns() {
            t if t < due => {
                p.was_late = false;
                self.clock.wait_until(due)
            }
            t => {
                let deficit = t - due;
                let c = &mut self.costs.catch_up;
                if deficit > p.h_ns {
                    c.late_steps += 1;
                    if !p.was_late {
                        c.episodes += 1;
                        p.was_late = true;
                    }
                }
                c.max_deficit_ns = c.max_deficit_ns.max(deficit);
                t
            }
        }
    }

    /// One tick at `now`: latch the sample, take and apply the commands,
    /// run the watchdog, advance one step, publish, account.
    #[inline]
    fn tick<D: Device, R: Records>(
        &mut self,
        lp: &mut PlantLoop<'_, D, R>,
        p: &mut Pace,
        now: u64,
    ) -> Result<(), End> {
        let n = lp.n();
        let m = lp.scn.steps_per_sample;
        if p.latch && n.is_multiple_of(m) {
            // Deadline actuation: sample k is the state of step k m.
            self.publish(lp, n / m, n, msg::STATE_SAMPLE, now)?;
        }
        let gap = now.saturating_sub(p.prev_tick_ns);
        if gap > OWN_STALL_NS {
            // This side stalled: the controller's silence does not grow
            // while nobody listened.
            p.last_heard_ns += gap;
        }
        p.prev_tick_ns = now;
        if self.receive(lp, &mut p.last_k, now)? != Heard::Nothing {
            p.last_heard_ns = now;
        }
        let before = lp.monitor().commands();
        lp.apply_due(now).map_err(End::Failed)?;
        let applied = lp.monitor().commands() > before;
        let since = n.saturating_sub(lp.monitor().current().effect_step);
        if !applied && !lp.safe() && lp.pending() == 0 && since >= p.watchdog_steps {
            // The controller fell silent: hold the safe command until it is back.
            lp.engage_safe(now).map_err(End::Failed)?;
        }
        lp.run_until(n + 1, now).map_err(End::Failed)?;
        if !p.latch {
            self.publish_step(lp, p.was_late, now)?;
        }
        let done = self.clock.now_ns();
        self.costs.step_cost_ns.record(done.saturating_sub(now));
        if applied {
            self.costs
                .command_step_cost_ns
                .record(done.saturating_sub(now));
        }
        self.watch_peer(lp, p, done)
    }

    /// Publish the state of the step just taken when it is due (every
    /// `publish_every` steps, every [`CATCH_UP_PUBLISH`] while behind, and
    /// the last), measuring one publication in [`PUBLISH_COST_EVERY`].
    #[inline]
    fn publish_step<D: Device, R: Records>(
        &mut self,
        lp: &mut PlantLoop<'_, D, R>,
        was_late: bool,
        now: u64,
    ) -> Result<(), End> {
        let scn = lp.scn;
        let n = lp.n();
        let every = if was_late {
            CATCH_UP_PUBLISH.max(scn.publish_every)
        } else {
            scn.publish_every
        };
        if !(n.is_multiple_of(every) || n == scn.total_steps) {
            return Ok(());
        }
        let measure = n.is_multiple_of(PUBLISH_COST_EVERY);
        let b = if measure { self.clock.now_ns() } else { 0 };
        let seq = self.seq;
        let step = lp.x_tick();
        self.publish(lp, seq, step, 0, now)?;
        self.seq += 1;
        if measure {
            self.costs
                .publish_cost_ns
                .record(self.clock.now_ns().saturating_sub(b));
        }
        Ok(())
    }

    /// A silent controller (the watchdog holds the safe command by now):
    /// look at its liveness, which costs ~150 us, so only then, and end
    /// the run when nothing came from it past the peer timeout while this
    /// side listened (its own stalls do not count). A controller that
    /// answers, however late, or says it is alive, is waited for.
    #[inline]
    fn watch_peer<D: Device, R: Records>(
        &mut self,
        lp: &PlantLoop<'_, D, R>,
        p: &mut Pace,
        done: u64,
    ) -> Result<(), End> {
        if !lp.safe() || done < p.next_peer_check {
            return Ok(());
        }
        p.next_peer_check = done + PEER_CHECK_NS;
        self.link.check_peer().map_err(|e| End::Failed(e.into()))?;
        if done.saturating_sub(p.last_heard_ns) > p.silence_ns && !self.costs.controller_done {
            let after = lp
                .command()
                .1
                .map_or("before its first command".into(), |k| {
                    format!("after sample {k}")
                });
            return Err(End::Failed(crate::exit::Failure::new(
                crate::exit::PEER_TIMEOUT,
                format!(
                    "the controller stopped answering {after}: nothing from it for {:.1} s (--peer-timeout) while its process is alive (hung or stopped)",
                    p.silence_ns as f64 * 1e-9
                ),
            )));
        }
        Ok(())
    }
}

/// What the realtime schedule carries from tick to tick.
struct Pace {
    /// CLOCK_MONOTONIC of step 0, and the step, ns.
    t0: u64,
    h_ns: u64,
    /// Deadline actuation: the plant latches and publishes the samples.
    latch: bool,
    /// Steps without a command before the watchdog engages.
    watchdog_steps: u64,
    /// Controller silence that ends the run, ns.
    silence_ns: u64,
    /// The newest command's sample index.
    last_k: Option<u64>,
    /// When the controller was last heard (a command, a heartbeat), the
    /// previous tick (a long gap is this side's own stall), and when to
    /// look at the peer next.
    last_heard_ns: u64,
    prev_tick_ns: u64,
    next_peer_check: u64,
    /// The step before was late (the plant is catching up).
    was_late: bool,
}
