//! Realtime controller: pinned to its core, wakes at absolute deadlines
//! `t0 + k tau` (with the scenario's wait strategy), samples the newest
//! plant state (with deadline actuation: waits for the plant's latched
//! sample `k`), computes `u_k`, publishes it; the plant holds it until
//! `u_{k+1}` takes effect. An injected stretch delays that one wake-up; the
//! grid stays absolute. Records period, wake-up latency, staleness and
//! compute time; rows go to a writer thread.

use std::ops::ControlFlow;
use std::time::Duration;

use tauguard::exit::{secs, Failure};
use tauguard::histo;
use tauguard::monitor::TickMonitor;
use tauguard::outcome::End;
use tauguard::records::write_json;
use tauguard::records::writer::{Overflow, Recorder};
use tauguard::report::ControllerSide;
use tauguard::rows::TickRow;
use tauguard::scenario::{Actuation, OverrunPolicy};
use tauguard::shell::{self, io, ProcessArgs, Shell};
use tauguard::timing::rt::Certificate;
use tauguard::timing::wait::{self, WaitKind, WaitStrategy};
use tauguard::timing::{mono_ns, PinOutcome};
use tauguard::transport::{msg, ControlCommand, ControllerLink, PlantState};

use crate::{Control, TransportFaults};
use tauguard::control::Controller;

/// Ticks without a new plant state after which the state counts as stale:
/// the controller then publishes nothing and checks the plant's liveness.
const STALE_TICKS: u64 = 10;
/// While the plant's state is not moving, look at its liveness at most
/// this often (a look costs ~150 us).
const PEER_CHECK_NS: u64 = 20_000_000;
/// How long before step 0 the controller stops sleeping and rehearses.
const REHEARSAL_NS: u64 = 2_000_000;
/// A warm-up command every this often while rehearsing.
const REHEARSAL_SEND_NS: u64 = 100_000;
/// A gap between two wake-ups longer than a period and this is the
/// controller's own stall (descheduled, the VM paused): a time it could not
/// watch the plant, which does not count as the plant's silence.
const OWN_STALL_NS: u64 = 10_000_000;
/// After its last tick, while it waits for a plant behind real time: a
/// heartbeat ([`msg::CMD_ALIVE`]) every this often, and a look at the
/// plant's state every millisecond.
const HEARTBEAT_NS: u64 = 100_000_000;

/// Run the realtime controller with the scenario's law.
pub fn run(args: &ProcessArgs) -> Result<(), Failure> {
    run_with(args, Control::of(&args.scenario))
}

/// Run the realtime controller with `law`.
pub fn run_with<C: Controller>(args: &ProcessArgs, law: Control<C>) -> Result<(), Failure> {
    let scn = &args.scenario;
    std::fs::create_dir_all(&args.out).map_err(io)?;
    let rec = Recorder::<TickRow>::spawn(
        &args.out.join("controller.csv"),
        1 << 16,
        scn.housekeeping_core(),
        Overflow::Drop,
    )
    .map_err(io)?;
    let (pin, certificate, _rt_guard) =
        shell::realtime_setup(scn.controller_core, &scn.controller_rt)?;
    let (strategy, calibrated) = wait_strategy(scn);
    let sh = shell::open_controller(args)?;
    let mut t = Ticker::connect(args, sh, law, rec, strategy)?;
    if t.rehearse().is_continue() {
        while t.tick().is_continue() {}
    }
    t.finish(pin, certificate, calibrated)
}

/// The scenario's wait strategy; with a hybrid wait and no margin given,
/// the margin is calibrated here, pinned and with the knobs in force, and
/// before connecting (the plant's clock starts once both are connected).
fn wait_strategy(scn: &tauguard::Scenario) -> (WaitStrategy, bool) {
    let tau_ns = scn.tau_ns();
    let (margin_ns, calibrated) = match (scn.wait, scn.hybrid_margin_ns) {
        (WaitKind::Hybrid, None) => (
            wait::calibrate_margin(tau_ns.min(500_000), 100).min(tau_ns / 2),
            true,
        ),
        (_, Some(m)) => (m, false),
        _ => (0, false),
    };
    let strategy = WaitStrategy {
        kind: scn.wait,
        margin_ns,
    };
    (strategy, calibrated)
}

/// The warm-up command (see [`msg::CMD_WARMUP`]).
fn warm_up() -> ControlCommand {
    ControlCommand {
        flags: msg::CMD_WARMUP,
        k: msg::NO_COMMAND,
        u: f64::NAN,
        run_tag: 0,
        ..ControlCommand::new()
    }
}

/// The heartbeat after the last tick (see [`msg::CMD_ALIVE`]).
fn heartbeat() -> ControlCommand {
    ControlCommand {
        flags: msg::CMD_WARMUP | msg::CMD_ALIVE,
        ..warm_up()
    }
}

/// What a latched tick found: the sample to answer, the plant's end of
/// run, or nothing this period.
enum Latched {
    Sample(PlantState),
    Final(PlantState),
    Missed,
}

/// The realtime controller between ticks: the link, the law, the clock
/// grid and what the loop carries from one tick to the next.
struct Ticker<'a, C: Controller> {
    args: &'a ProcessArgs,
    sh: Shell<ControllerLink>,
    law: Control<C>,
    rec: Recorder<TickRow>,
    mon: TickMonitor,
    faults: TransportFaults,
    strategy: WaitStrategy,
    /// CLOCK_MONOTONIC of plant step 0, from the plant's first message.
    t0: u64,
    tau_ns: u64,
    h_ns: u64,
    end_ns: u64,
    /// Sample indices of the run: deadlines `t0 + k tau` before the end.
    k_end: u64,
    silence_ns: u64,
    /// How long a latched tick waits for its own sample (see `take_latched`).
    grace_ns: u64,
    latched: bool,
    tag: u64,
    k: u64,
    latest: PlantState,
    last_answered: Option<u64>,
    last_step: u64,
    stale_ticks: u64,
    stale_skipped: u64,
    samples_missed: u64,
    next_peer_check: u64,
    /// Progress of the plant: when its state last moved (this side's
    /// clock), and how long this side itself stalled since (not watching).
    last_progress_ns: u64,
    own_stall_ns: u64,
    prev_wake: u64,
    completed: bool,
    end: End,
}

impl<'a, C: Controller> Ticker<'a, C> {
    /// Wait for the plant's first message, which carries `t0`.
    fn connect(
        args: &'a ProcessArgs,
        mut sh: Shell<ControllerLink>,
        law: Control<C>,
        rec: Recorder<TickRow>,
        strategy: WaitStrategy,
    ) -> Result<Self, Failure> {
        let scn = &args.scenario;
        let first = sh
            .link
            .recv_until(secs(args.connect_timeout), |s| s.t0_ns != 0)?;
        // Before step 0, so that the plant maps this side's segment now.
        sh.link.send(warm_up())?;
        let tau_ns = scn.tau_ns();
        let h_ns = scn.h_ns();
        let t0 = first.t0_ns;
        let end_ns = t0.saturating_add(scn.duration_ns());
        Ok(Ticker {
            args,
            sh,
            law,
            rec,
            mon: TickMonitor::new(tau_ns),
            faults: TransportFaults::new(scn),
            strategy,
            t0,
            tau_ns,
            h_ns,
            end_ns,
            k_end: (end_ns - t0).div_ceil(tau_ns),
            silence_ns: (args.peer_timeout * 1e9) as u64,
            grace_ns: (scn.actuation.offset_steps().saturating_mul(h_ns) / 2).min(tau_ns / 2),
            latched: matches!(scn.actuation, Actuation::Deadline { .. }),
            tag: msg::run_tag(&args.run_id),
            k: 0,
            latest: first,
            last_answered: None,
            last_step: u64::MAX,
            stale_ticks: 0,
            stale_skipped: 0,
            samples_missed: 0,
            next_peer_check: 0,
            last_progress_ns: t0,
            own_stall_ns: 0,
            prev_wake: 0,
            completed: false,
            end: End::Completed,
        })
    }

    /// The last [`REHEARSAL_NS`] before step 0: spin through the tick's
    /// receive and publish paths (a poll, and a warm-up command every
    /// [`REHEARSAL_SEND_NS`]) instead of sleeping, so that sample 0 meets
    /// warm caches. Measured here: after sleeping up to step 0 (the vCPU
    /// idle), the first tick took 16-19 us to receive sample 0, 3 us to
    /// compute and 15-18 us to publish (1-2 us each afterwards), which put
    /// `u_0` past samg1-rt's 20 us offset. `Break`: the plant ended first.
    fn rehearse(&mut self) -> ControlFlow<()> {
        self.strategy
            .wait_until(self.t0.saturating_sub(REHEARSAL_NS));
        let mut next_send = 0;
        loop {
            let now = mono_ns();
            if now + REHEARSAL_SEND_NS >= self.t0 {
                return ControlFlow::Continue(());
            }
            match self.sh.link.try_recv() {
                // Before step 0 the plant sends nothing but its end.
                Ok(Some(s)) if s.flags & msg::STATE_FINAL != 0 => {
                    let e = End::interrupted(&self.sh.stop, true, None, 0);
                    return self.stop_with(e);
                }
                Ok(_) => {}
                Err(e) => return self.stop_with(End::Failed(e.into())),
            }
            if now >= next_send {
                next_send = now + REHEARSAL_SEND_NS;
                if let Err(e) = self.sh.link.send(warm_up()) {
                    return self.stop_with(End::Failed(e.into()));
                }
            }
        }
    }

    /// Stop the loop with `end`.
    fn stop_with(&mut self, end: End) -> ControlFlow<()> {
        self.end = end;
        ControlFlow::Break(())
    }

    /// One tick: wake at the deadline, take the sample, answer it.
    fn tick(&mut self) -> ControlFlow<()> {
        let deadline = self.t0 + self.k * self.tau_ns;
        if deadline >= self.end_ns {
            return ControlFlow::Break(());
        }
        if self.sh.stop.requested() {
            let e = End::interrupted(&self.sh.stop, false, self.k.checked_sub(1), 0);
            return self.stop_with(e);
        }
        // An injected stretch delays this one wake-up.
        let stretch = (self.faults.plan().at(self.k).stretch_steps).saturating_mul(self.h_ns);
        let wake = self.strategy.wait_until(deadline + stretch);
        self.note_own_stall(wake);
        let mut fresh = false;
        // The sample index this tick answers: the tick's own, or with
        // deadline actuation the plant's latched sample.
        let mut answer = self.k;
        if self.latched {
            match self.take_latched(deadline) {
                Ok(Latched::Sample(s)) => {
                    if let Some(a) = self.last_answered {
                        self.samples_missed += s.seq - a - 1;
                    }
                    self.latest = s;
                    fresh = true;
                    answer = s.seq;
                }
                Ok(Latched::Final(s)) => {
                    self.completed = s.flags & msg::STATE_STOP == 0;
                    if !self.completed {
                        let e = End::interrupted(&self.sh.stop, true, self.last_answered, 0);
                        return self.stop_with(e);
                    }
                    return ControlFlow::Break(());
                }
                Ok(Latched::Missed) => return self.on_missed(deadline, wake),
                Err(e) => return self.stop_with(End::Failed(e.into())),
            }
        }
        fresh |= self.drain()?;
        if self.latched {
            // A newer sample may have come while this one was read.
            answer = self.latest.seq;
        }
        if !fresh || self.latest.step == self.last_step {
            self.mon.no_new_state += 1;
            self.stale_ticks += 1;
        } else {
            self.stale_ticks = 0;
            self.progressed(wake);
        }
        self.last_step = self.latest.step;
        if self.stale_ticks >= STALE_TICKS {
            // The plant's state is stale: publish nothing on it, and find out
            // whether the plant is gone (the plant holds its safe command
            // meanwhile, by its watchdog).
            self.stale_skipped += 1;
            self.peer_alive(wake)?;
            self.rec.push(self.mon.on_missed(self.k, deadline));
            self.k += 1;
            return ControlFlow::Continue(());
        }
        self.answer(answer, deadline, wake)?;
        self.advance(deadline);
        ControlFlow::Continue(())
    }

    /// Deadline actuation: the plant latches sample `k` at this tick's
    /// deadline and publishes it one plant step later. Take the tick's own
    /// sample (index >= k), waiting up to half the actuation offset for it:
    /// a sample of an earlier tick that came after its own window is
    /// superseded by this one, and answering it would put the loop one
    /// period behind for good (every later command a period late; measured:
    /// 16% of samg1-rt's commands, from a start transient on). Without the
    /// tick's own sample by then, answer the newest unanswered one (a plant
    /// behind wall time latches older indices); without any, wait for one
    /// up to the next deadline. The plant's index is the one that counts.
    fn take_latched(
        &mut self,
        deadline: u64,
    ) -> Result<Latched, tauguard::transport::ChannelError> {
        let k = self.k;
        let last = self.last_answered;
        let unanswered = move |s: &PlantState| last.is_none_or(|a| s.seq > a);
        let is_final = |s: &PlantState| s.flags & msg::STATE_FINAL != 0;
        let mut newest = None;
        let own = self.sh.link.poll_until(deadline + self.grace_ns, |s| {
            if s.flags & msg::STATE_WARMUP != 0 {
                return false;
            }
            if is_final(s) || s.seq >= k {
                return true;
            }
            if unanswered(s) {
                newest = Some(*s);
            }
            false
        })?;
        let got = match own.or(newest) {
            Some(s) => Some(s),
            None => self.sh.link.poll_until(deadline + self.tau_ns, |s| {
                s.flags & msg::STATE_WARMUP == 0 && (unanswered(s) || is_final(s))
            })?,
        };
        Ok(match got {
            Some(s) if is_final(&s) => Latched::Final(s),
            Some(s) => Latched::Sample(s),
            None => Latched::Missed,
        })
    }

    /// No new sample this period: nothing to answer; is the plant alive?
    fn on_missed(&mut self, deadline: u64, wake: u64) -> ControlFlow<()> {
        self.rec.push(self.mon.on_missed(self.k, deadline));
        self.k += 1;
        if self.sh.stop.requested() {
            let e = End::interrupted(&self.sh.stop, false, self.last_answered, 0);
            return self.stop_with(e);
        }
        self.peer_alive(wake)
    }

    /// A wake-up at `wake`: a gap since the one before that is longer
    /// than a period by [`OWN_STALL_NS`] was this side's own stall.
    #[inline]
    fn note_own_stall(&mut self, wake: u64) {
        let gap = wake.saturating_sub(self.prev_wake);
        if self.prev_wake != 0 && gap > self.tau_ns + OWN_STALL_NS {
            self.own_stall_ns += gap - self.tau_ns;
        }
        self.prev_wake = wake;
    }

    /// The plant's state moved: it is progressing, however slowly.
    #[inline]
    fn progressed(&mut self, now: u64) {
        self.last_progress_ns = now;
        self.own_stall_ns = 0;
    }

    /// How long the plant's state has not moved while this side watched.
    fn silent_for(&self, now: u64) -> u64 {
        now.saturating_sub(self.last_progress_ns)
            .saturating_sub(self.own_stall_ns)
    }

    /// Look at the plant's liveness (at most every [`PEER_CHECK_NS`]) and
    /// how long its state has not moved: a dead plant, or one whose state
    /// stood still past the peer timeout while this side watched, ends the
    /// run. A plant behind real time (starved) is not silent: its state
    /// moves, however slowly, and is waited for.
    fn peer_alive(&mut self, wake: u64) -> ControlFlow<()> {
        if wake >= self.next_peer_check {
            self.next_peer_check = wake + PEER_CHECK_NS;
            if let Err(e) = self.sh.link.check_peer() {
                return self.stop_with(End::Failed(e.into()));
            }
        }
        if self.silent_for(wake) > self.silence_ns {
            let f = plant_stopped(self.latest.step, self.silence_ns);
            return self.stop_with(End::Failed(f));
        }
        ControlFlow::Continue(())
    }

    /// Read every state that came; `Break` at the plant's end of run.
    /// `Continue(true)` when there was at least one.
    fn drain(&mut self) -> ControlFlow<(), bool> {
        let mut fresh = false;
        loop {
            match self.sh.link.try_recv() {
                Ok(Some(s)) if s.flags & msg::STATE_WARMUP != 0 => {}
                Ok(Some(s)) => {
                    if s.flags & msg::STATE_FINAL != 0 {
                        if s.flags & msg::STATE_STOP != 0 {
                            self.end =
                                End::interrupted(&self.sh.stop, true, self.k.checked_sub(1), 0);
                        } else {
                            self.completed = true;
                        }
                    }
                    self.latest = s;
                    fresh = true;
                }
                Ok(None) => break,
                Err(e) => {
                    self.end = End::Failed(e.into());
                    return ControlFlow::Break(());
                }
            }
        }
        if self.completed || !matches!(self.end, End::Completed) {
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(fresh)
    }

    /// Compute `u` for sample `answer` from the latest state and publish it.
    fn answer(&mut self, answer: u64, deadline: u64, wake: u64) -> ControlFlow<()> {
        let latest = self.latest;
        let u = self.law.compute(answer, &latest);
        let c = ControlCommand::answering(answer, u, &latest, wake, mono_ns(), self.tag);
        if let Err(e) = self.faults.send(&mut self.sh.link, c) {
            return self.stop_with(End::Failed(e.into()));
        }
        self.last_answered = Some(answer);
        let state_time = self
            .t0
            .saturating_add(latest.step.saturating_mul(self.h_ns));
        self.rec.push(self.mon.on_sent(
            answer,
            deadline,
            wake,
            c.publish_ns,
            state_time,
            latest.step,
            latest.sigma,
            u,
        ));
        ControlFlow::Continue(())
    }

    /// The next tick; after an overrun, by the scenario's policy.
    fn advance(&mut self, deadline: u64) {
        let now = mono_ns();
        let next = deadline + self.tau_ns;
        if now < next {
            self.k += 1;
            return;
        }
        self.mon.overruns += 1;
        match self.args.scenario.overrun {
            OverrunPolicy::Catchup => self.k += 1,
            OverrunPolicy::Skip => {
                // The next deadline still ahead; the ones in between are missed.
                let ahead = (now - self.t0) / self.tau_ns + 1;
                for m in self.k + 1..ahead.min(self.k_end) {
                    self.rec
                        .push(self.mon.on_missed(m, self.t0 + m * self.tau_ns));
                }
                self.k = ahead;
            }
        }
    }

    /// After the last tick: wait for the plant's end of run (it
    /// integrates up to the duration, later than the wall clock's end when
    /// it is behind real time), as long as its state moves and its process
    /// lives, saying this side is alive meanwhile ([`msg::CMD_ALIVE`], so
    /// the plant holds its safe command without taking this side for hung).
    fn await_the_plant_end(&mut self) {
        let mut next_beat = 0;
        let mut next_check = 0;
        let mut prev = mono_ns();
        // From here the plant's progress is measured from now.
        self.progressed(prev);
        loop {
            let now = mono_ns();
            // A gap far longer than the 1 ms sleep: this side stalled.
            if now.saturating_sub(prev) > OWN_STALL_NS {
                self.own_stall_ns += now - prev;
            }
            prev = now;
            loop {
                match self.sh.link.try_recv() {
                    Ok(Some(s)) if s.flags & msg::STATE_WARMUP != 0 => {}
                    Ok(Some(s)) if s.flags & msg::STATE_FINAL != 0 => {
                        if s.flags & msg::STATE_STOP != 0 {
                            self.end = End::interrupted(&self.sh.stop, true, self.last_answered, 0);
                        } else {
                            self.completed = true;
                        }
                        return;
                    }
                    Ok(Some(s)) => {
                        if s.step != self.latest.step {
                            self.progressed(now);
                        }
                        self.latest = s;
                    }
                    Ok(None) => break,
                    Err(e) => {
                        self.end = End::Failed(e.into());
                        return;
                    }
                }
            }
            if self.sh.stop.requested() {
                self.end = End::interrupted(&self.sh.stop, false, self.last_answered, 0);
                return;
            }
            if now >= next_check {
                next_check = now + PEER_CHECK_NS;
                if let Err(e) = self.sh.link.check_peer() {
                    self.end = End::Failed(e.into());
                    return;
                }
            }
            if self.silent_for(now) > self.silence_ns {
                self.end = End::Failed(if self.latest.step >= self.args.scenario.total_steps {
                    // At its last step, and nothing more: not slow, mute.
                    Failure::new(
                        tauguard::exit::PEER_LOST,
                        format!(
                            "the plant never sent its end-of-run message (its last state is step {}, the run's end)",
                            self.latest.step
                        ),
                    )
                } else {
                    plant_stopped(self.latest.step, self.silence_ns)
                });
                return;
            }
            if now >= next_beat {
                next_beat = now + HEARTBEAT_NS;
                if let Err(e) = self.sh.link.send(heartbeat()) {
                    self.end = End::Failed(e.into());
                    return;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Wait for the plant's end of run, say ours, write the records.
    fn finish(
        mut self,
        pin: Option<PinOutcome>,
        certificate: Certificate,
        calibrated: bool,
    ) -> Result<(), Failure> {
        let args = self.args;
        if self.end.is_completed() && !self.completed {
            self.await_the_plant_end();
        }
        self.sh.say_final(&self.end, self.k);
        let recorder = self.rec.finish().map_err(io)?;
        let mon = &self.mon;
        let wall = Duration::from_nanos(mono_ns().saturating_sub(self.t0));
        histo::write_interval_log(
            &args.out.join("controller.hlog"),
            std::time::SystemTime::now() - wall,
            wall,
            &[
                ("period_ns", &mon.period_ns),
                ("period_error_ns", &mon.period_error_ns),
                ("wake_latency_ns", &mon.wake_latency_ns),
                ("staleness_ns", &mon.staleness_ns),
                ("compute_ns", &mon.compute_ns),
            ],
        )
        .map_err(io)?;
        let report = ControllerSide {
            samples: mon.sent,
            completed: self.completed,
            ending: Some(self.end.ending()),
            non_finite_states: self.law.non_finite_states,
            monitor: Some(mon.tables()),
            wait: Some(self.strategy),
            margin_calibrated: calibrated,
            overrun: Some(args.scenario.overrun),
            stale_skipped: self.stale_skipped,
            samples_missed: self.samples_missed,
            recorder: Some(recorder),
            certificate: Some(certificate),
            pin,
            pid: std::process::id(),
            ..ControllerSide::default()
        };
        write_json(&args.out.join("controller.json"), &report).map_err(io)?;
        match self.end {
            End::Completed if !self.completed => Err(Failure::new(
                tauguard::exit::PEER_LOST,
                "the plant never sent its end-of-run message",
            )),
            other => other.into_result(),
        }
    }
}

/// The plant's state stood still at `step` for `silence_ns` while its
/// process lived: what the run ends with (exit 4), said as what happened.
fn plant_stopped(step: u64, silence_ns: u64) -> Failure {
    Failure::new(
        tauguard::exit::PEER_TIMEOUT,
        format!(
            "the plant stopped advancing at step {step}: no new state for {:.1} s (--peer-timeout) while its process is alive (hung or stopped)",
            silence_ns as f64 * 1e-9
        ),
    )
}
